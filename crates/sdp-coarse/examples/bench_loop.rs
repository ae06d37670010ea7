//! The benchmark's snapshots in a plain loop, for instruction counts (callgrind) and the
//! share of fixes each path takes:
//! `cargo run --release -p cv2x-sdp-coarse --example bench_loop -- N REPS [dedicated|clarabel]`.
//!
//! The snapshots are those of `benches/benches/sdp_coarse.rs` (the same generator and
//! seed): 256 noisy road snapshots with N readings, σ = 2 dB.

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use cv2x_sdp_coarse::{Formulation, SdpConfig, SdpEstimator};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// 256 snapshots with `n` readings each (as the benchmark).
fn snapshots(n: usize) -> Vec<Epoch> {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    let shadowing = Normal::new(0.0, model.sigma_db()).unwrap();
    let rsus: Vec<Position> = (0..40)
        .flat_map(|k| [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k) + 30.0, 15.0)])
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    (0..256)
        .map(|k| {
            let v = Position::new(rng.random_range(300.0..2000.0), rng.random_range(0.5..13.5));
            let mut near: Vec<(usize, f64)> = rsus.iter().map(|p| nalgebra::distance(p, &v)).enumerate().collect();
            near.sort_by(|a, b| a.1.total_cmp(&b.1));
            let observations = near[..n]
                .iter()
                .map(|&(i, d)| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: model.mean_rssi_dbm(d) + shadowing.sample(&mut rng),
                    path_loss: model,
                })
                .collect();
            Epoch { vehicle: VehicleId::simulated(1), time_s: 0.1 * f64::from(k), observations }
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(Ok(3), |s| s.parse())?;
    let reps: usize = args.get(1).map_or(Ok(10), |s| s.parse())?;
    let formulation = match args.get(2).map(String::as_str) {
        Some("clarabel") => Formulation::SecondOrderCone,
        _ => Formulation::Dedicated,
    };
    let est = SdpEstimator::new(SdpConfig { formulation, ..SdpConfig::default() })?;
    let epochs = snapshots(n);
    let (mut iterations, mut closed_form, mut fixes) = (0u64, 0u64, 0u64);
    let start = std::time::Instant::now();
    for _ in 0..reps {
        for e in &epochs {
            let fix = est.solve(std::hint::black_box(e))?;
            iterations += u64::from(fix.iterations);
            closed_form += u64::from(fix.iterations == 0);
            fixes += 1;
        }
    }
    println!(
        "N={n} {}: {:?} per fix, {:.2} iterations per fix, {:.1} % without iterations, {fixes} fixes",
        formulation.name(),
        start.elapsed() / fixes as u32,
        iterations as f64 / fixes as f64,
        100.0 * closed_form as f64 / fixes as f64
    );
    Ok(())
}
