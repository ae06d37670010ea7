//! Monte-Carlo consistency of CV2X-LOCA-RSS, measured as the UKF's test measures it
//! (`crates/ukf-track/tests/integration/consistency.rs`; Bar-Shalom, Li & Kirubarajan
//! 2001, §5.4.2): with R = 100 runs, R times the run-averaged 2-D position NEES at a step
//! is χ²(2R) for a consistent filter, so the run average must lie in the two-sided 95 %
//! band `[χ²₀.₀₂₅(200), χ²₀.₉₇₅(200)] / 100` on (about) 95 % of the steps; issue 14 asks
//! for at least 90 %. A harness, not a test: the tracker does not reach the target yet
//! (`docs/tracker.md`, "Where the tracker still misses"), and a test that fails is not
//! committed; the figures it prints are the ones that document says.
//!
//! ```sh
//! cargo run --release -p cv2x-rss-track --example nees_band
//! ```
//!
//! The truth is drawn from the tracker's own models: the DWNA motion model with the
//! tracker's σₐ, each reading Eq. 1 plus N(0, σ²) with the tracker's σ, and the vehicle's
//! power offset b drawn from the tracker's prior N(0, 3²) dB and then walking with the
//! tracker's drift. The RSUs stand as in `tests/tracker.rs`: every 30 m, alternating sides
//! of a 14 m road, the three nearest heard. The same tracker told σ three times too small
//! (over-confident readings) is printed beside it: it must score lower.

use cv2x_rss_model::chi2::chi2_quantile;
use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, Tracker, VehicleId};
use cv2x_rss_track::{ParticleStart, RssTrackConfig, RssTracker};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const RUNS: usize = 100;
/// 15 s at Δt = 0.1 s (the UKF test's 150 steps).
const STEPS: usize = 150;
const DT: f64 = 0.1;
/// The reading noise the truth is drawn with (dB).
const SIGMA_DB: f64 = 2.0;
/// The start transient left out of the count: the first 3 s (30 steps), the cut of the
/// Monte-Carlo test in `tests/tracker.rs`, fixed before this test was run. Why one is
/// needed: the tracker's start prior is centred on the SDP fix of the first epoch
/// (±10 m, vₓ a Gaussian sum over ±24 m/s), and the truth's initial state is not a draw
/// from that prior (the fix's error is not N(0, 10²), and the truth has vₓ = 10 m/s);
/// the NEES is χ² only once the prior is forgotten. During the start the estimate is
/// a mixture's moments, whose NEES has no χ² law at all.
const TRANSIENT_STEPS: usize = 30;

fn rsus() -> Vec<Position> {
    (0..40).map(|i| Position::new(30.0 * f64::from(i), if i % 2 == 0 { -1.0 } else { 15.0 })).collect()
}

/// The epoch at `t` of a vehicle at `p` with power offset `b`: the three nearest RSUs,
/// each heard at Eq. 1's mean plus `b` plus N(0, `SIGMA_DB`²), and labelled with the
/// path-loss model `told` (whose σ is what the tracker believes).
fn epoch(t: f64, p: Position, b: f64, told: LogDistance, rng: &mut ChaCha8Rng) -> Epoch {
    let truth = LogDistance::new(-25.0, 2.7, 1.0, SIGMA_DB).unwrap();
    let noise = Normal::new(0.0, SIGMA_DB).unwrap();
    let mut near: Vec<(usize, Position)> = rsus().into_iter().enumerate().collect();
    near.sort_by(|a, b| nalgebra::distance(&a.1, &p).total_cmp(&nalgebra::distance(&b.1, &p)));
    let observations = near[..3]
        .iter()
        .map(|&(i, q)| Observation {
            rsu: RsuId::from(i as u32),
            rsu_position: q,
            rssi_dbm: truth.mean_rssi_dbm(nalgebra::distance(&p, &q)) + b + noise.sample(rng),
            path_loss: told,
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations }
}

/// The fraction of the steps after the transient whose run-averaged position NEES lies
/// in the 95 % band, for a tracker told the readings' σ is `told_sigma_db`, started by
/// the Gaussian-sum bank or (`particles`) by the particle filter.
fn fraction_inside(told_sigma_db: f64, particles: bool) -> f64 {
    // The tracker's own process noise (the Monte-Carlo test's: a truth that stays near
    // the road for 15 s) and its default offset model.
    let accel = [0.3, 0.1];
    let mut config = RssTrackConfig { accel_sigma_mps2: accel, ..Default::default() };
    if particles {
        config = config.with_particle_start(ParticleStart::default());
    }
    let offset = config.power_offset.unwrap_or_default();
    let told = LogDistance::new(-25.0, 2.7, 1.0, told_sigma_db).unwrap();
    let (ax, ay) = (Normal::new(0.0, accel[0]).unwrap(), Normal::new(0.0, accel[1]).unwrap());
    let prior_b = Normal::new(0.0, offset.prior_sigma_db).unwrap();
    let walk_b = Normal::new(0.0, offset.drift_db_per_sqrt_s * DT.sqrt()).unwrap();
    let mut sum = vec![0.0; STEPS];
    for run in 0..RUNS {
        let mut rng = ChaCha8Rng::seed_from_u64(1400 + run as u64);
        let mut tracker = RssTracker::new(config.clone()).unwrap();
        let (mut x, mut vx, mut y, mut vy) = (100.0, 10.0, 5.25, 0.0);
        let mut b = prior_b.sample(&mut rng);
        for (k, slot) in sum.iter_mut().enumerate() {
            let p = Position::new(x, y);
            let e = epoch(DT * k as f64, p, b, told, &mut rng);
            let est = tracker.step(&e).unwrap();
            let d = est.position - p;
            let c = est.covariance.unwrap().cholesky().unwrap();
            *slot += d.dot(&c.solve(&d));
            // The DWNA step (Eq. 22–24 with white acceleration held over Δt).
            let (a, c) = (ax.sample(&mut rng), ay.sample(&mut rng));
            x += vx * DT + 0.5 * a * DT * DT;
            vx += a * DT;
            y += vy * DT + 0.5 * c * DT * DT;
            vy += c * DT;
            b += walk_b.sample(&mut rng);
        }
    }
    let lo = chi2_quantile(0.025, 2 * RUNS).unwrap() / RUNS as f64;
    let hi = chi2_quantile(0.975, 2 * RUNS).unwrap() / RUNS as f64;
    let counted = &sum[TRANSIENT_STEPS..];
    let inside = counted.iter().map(|s| s / RUNS as f64).filter(|a| (lo..=hi).contains(a)).count();
    inside as f64 / counted.len() as f64
}

fn main() {
    let lo = chi2_quantile(0.025, 2 * RUNS).unwrap_or(f64::NAN) / RUNS as f64;
    let hi = chi2_quantile(0.975, 2 * RUNS).unwrap_or(f64::NAN) / RUNS as f64;
    println!("band [{lo:.3}, {hi:.3}] (the run-averaged 2-D NEES over {RUNS} runs), steps after the first 3 s:");
    for (label, told, particles) in [
        ("Gaussian-sum start (default)", SIGMA_DB, false),
        ("particle-filter start", SIGMA_DB, true),
        ("Gaussian-sum start, told sigma/3", SIGMA_DB / 3.0, false),
    ] {
        println!("{label}: {:.1} % of steps inside the band", 100.0 * fraction_inside(told, particles));
    }
}
