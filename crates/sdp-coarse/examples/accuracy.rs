//! The measurements behind `docs/sdp-coarse.md`:
//! `cargo run --release -p cv2x-sdp-coarse --example accuracy`.
//!
//! 1. Noise-free error (the relaxation's optimum is the true position) on 1,000 random
//!    well-posed geometries per N (RSUs in a 200 m × 200 m square, RSUs not nearly
//!    collinear, vehicle ≥ 1 m from every RSU, anywhere in a 300 m × 300 m square, so
//!    often outside the hull), for each penalty and tolerance.
//! 2. Solver statuses on 3,000 noisy road snapshots per N (the paper's layout, the N
//!    nearest RSUs, σ = 2 dB), for each penalty and tolerance.

use std::collections::BTreeMap;

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use cv2x_sdp_coarse::{Error, Penalty, SdpConfig, SdpEstimator};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn spread_ratio(r: &[Position]) -> f64 {
    let n = r.len() as f64;
    let c = r.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords) / n;
    let m = r.iter().fold(nalgebra::Matrix2::zeros(), |m, p| m + (p.coords - c) * (p.coords - c).transpose());
    let e = m.symmetric_eigenvalues();
    (e.min().max(0.0) / e.max()).sqrt()
}

fn epoch(rsus: &[Position], v: Position, model: LogDistance, noise: &mut dyn FnMut() -> f64) -> Epoch {
    let observations = rsus
        .iter()
        .enumerate()
        .map(|(i, p)| Observation {
            rsu: RsuId::from(i as u32),
            rsu_position: *p,
            rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(p, &v)) + noise(),
            path_loss: model,
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
    let penalties = [Penalty::LInf, Penalty::L2, Penalty::L1];
    let tolerances = [1e-8, 1e-9, 1e-10];

    println!("## Noise-free position error (m), 1,000 geometries per N\n");
    println!("| penalty | tolerance | N | median | p99 | max | not solved |");
    println!("|---|---|---|---|---|---|---|");
    for penalty in penalties {
        for tol in tolerances {
            let est = SdpEstimator::new(SdpConfig { penalty, tolerance: tol, ..SdpConfig::default() })?;
            for n in [3usize, 4, 6, 10] {
                let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
                let (mut errors, mut failed) = (Vec::new(), 0);
                while errors.len() + failed < 1000 {
                    let rsus: Vec<Position> = (0..n)
                        .map(|_| Position::new(rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0)))
                        .collect();
                    let v = Position::new(rng.random_range(-150.0..150.0), rng.random_range(-150.0..150.0));
                    if spread_ratio(&rsus) < 0.2 || rsus.iter().any(|p| nalgebra::distance(p, &v) < 1.0) {
                        continue;
                    }
                    match est.solve(&epoch(&rsus, v, model, &mut || 0.0)) {
                        Ok(fix) => errors.push(nalgebra::distance(&fix.position, &v)),
                        Err(Error::NotSolved(_)) => failed += 1,
                        Err(e) => return Err(e.into()),
                    }
                }
                errors.sort_by(f64::total_cmp);
                println!(
                    "| {} | {tol:.0e} | {n} | {:.1e} | {:.1e} | {:.1e} | {failed} |",
                    penalty.name(),
                    quantile(&errors, 0.5),
                    quantile(&errors, 0.99),
                    errors[errors.len() - 1]
                );
            }
        }
    }

    println!("\n## Statuses on noisy road snapshots (σ = 2 dB), 3,000 per N\n");
    println!("| penalty | tolerance | N | Solved | AlmostSolved | not solved | mean iterations |");
    println!("|---|---|---|---|---|---|---|");
    let rsus: Vec<Position> = (0..40)
        .flat_map(|k| [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k) + 30.0, 15.0)])
        .collect();
    let shadowing = Normal::new(0.0, model.sigma_db())?;
    for penalty in penalties {
        for tol in tolerances {
            let est = SdpEstimator::new(SdpConfig { penalty, tolerance: tol, ..SdpConfig::default() })?;
            for n in [3usize, 4, 6, 8] {
                let mut rng = ChaCha8Rng::seed_from_u64(7);
                let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
                let mut iterations = 0u64;
                for _ in 0..3000 {
                    let v = Position::new(rng.random_range(200.0..2000.0), rng.random_range(0.5..13.5));
                    let mut near: Vec<Position> = rsus.clone();
                    near.sort_by(|a, b| nalgebra::distance(a, &v).total_cmp(&nalgebra::distance(b, &v)));
                    let e = epoch(&near[..n], v, model, &mut || shadowing.sample(&mut rng));
                    match est.solve(&e) {
                        Ok(fix) => {
                            iterations += u64::from(fix.iterations);
                            *counts.entry(if fix.flags.is_empty() { "solved" } else { "almost" }).or_default() += 1;
                        }
                        Err(Error::NotSolved(_)) => *counts.entry("failed").or_default() += 1,
                        Err(e) => return Err(e.into()),
                    }
                }
                let ok = counts.get("solved").copied().unwrap_or(0) + counts.get("almost").copied().unwrap_or(0);
                println!(
                    "| {} | {tol:.0e} | {n} | {} | {} | {} | {:.1} |",
                    penalty.name(),
                    counts.get("solved").copied().unwrap_or(0),
                    counts.get("almost").copied().unwrap_or(0),
                    counts.get("failed").copied().unwrap_or(0),
                    iterations as f64 / ok.max(1) as f64
                );
            }
        }
    }
    Ok(())
}
