//! The Monte-Carlo NEES test of CV2X-LOCA-RSS, shared by the test
//! `from_a_known_start_the_nees_is_in_the_band` (`tests/tracker.rs`) and the harness
//! `examples/nees_band.rs`, which prints every setup (docs/tracker.md, "Consistency").
//!
//! As the UKF's test (`crates/ukf-track/tests/integration/consistency.rs`; Bar-Shalom,
//! Li & Kirubarajan 2001, §5.4.2): with R = 100 runs, R times the run-averaged 2-D
//! position NEES at a step is χ²(2R) for a consistent filter, so the run average must lie
//! in the two-sided 95 % band `[χ²₀.₀₂₅(200), χ²₀.₉₇₅(200)] / 100` on (about) 95 % of the
//! steps; issue 14 asks for at least 90 %.
//!
//! The truth is drawn from the tracker's own models: the DWNA motion model with the
//! tracker's σₐ, each reading Eq. 1 plus N(0, σ²) with the tracker's σ, and the vehicle's
//! power offset b drawn from the tracker's prior N(0, 3²) dB and then walking with the
//! tracker's drift. The RSUs stand as in `tests/tracker.rs`: every 30 m, alternating sides
//! of a 14 m road, the three nearest heard.
#![allow(dead_code)]

use cv2x_rss_model::chi2::chi2_quantile;
use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, Tracker, VehicleId};
use cv2x_rss_track::bound::{matching_pcrb, matching_pcrb_from};
use cv2x_rss_track::{ParticleStart, Road, RssTrackConfig, RssTracker, TrackPrior};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Monte-Carlo runs per setup.
pub const RUNS: usize = 100;
/// 15 s at Δt = 0.1 s (the UKF test's 150 steps).
const STEPS: usize = 150;
const DT: f64 = 0.1;
/// The reading noise the truth is drawn with (dB).
pub const SIGMA_DB: f64 = 2.0;
/// The start transient left out of the count: the first 3 s (30 steps), the cut of the
/// Monte-Carlo test in `tests/tracker.rs`, fixed before this test was run. Why one is
/// needed: the tracker's start prior is centred on the SDP fix of the first epoch
/// (±10 m, vₓ a Gaussian sum over ±24 m/s), and the truth's initial state is not a draw
/// from that prior (the fix's error is not N(0, 10²), and the truth has vₓ = 10 m/s);
/// the NEES is χ² only once the prior is forgotten. During the start the estimate is
/// a mixture's moments, whose NEES has no χ² law at all.
const TRANSIENT_STEPS: usize = 30;
/// The known start's standard deviations of `[x, vₓ, y, v_y]` (m, m/s): a GNSS fix
/// under a degraded sky before the tunnel.
const PRIOR_SIGMA: [f64; 4] = [3.0, 1.0, 1.5, 0.3];

/// RSUs every 30 m, alternating sides of a 14 m road (the paper's staggered layout).
pub fn rsus() -> Vec<Position> {
    (0..40).map(|i| Position::new(30.0 * f64::from(i), if i % 2 == 0 { -1.0 } else { 15.0 })).collect()
}

/// The epoch at `t` of a vehicle at `p` with power offset `b`: the three nearest RSUs,
/// each heard at Eq. 1's mean plus `b` plus N(0, `SIGMA_DB`²), and labelled with the
/// path-loss model `told` (whose σ is what the tracker believes).
fn epoch(t: f64, p: Position, b: f64, told: LogDistance, rng: &mut ChaCha8Rng) -> Epoch {
    let truth = LogDistance::new(-25.0, 2.7, 1.0, SIGMA_DB).unwrap();
    let noise = Normal::new(0.0, SIGMA_DB).unwrap();
    let observations = nearest(&rsus(), p, 3)
        .into_iter()
        .map(|(i, q)| Observation {
            rsu: RsuId::from(i as u32),
            rsu_position: q,
            rssi_dbm: truth.mean_rssi_dbm(nalgebra::distance(&p, &q)) + b + noise.sample(rng),
            path_loss: told,
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations }
}

/// The `n` RSUs of `layout` nearest to `p`, nearest first, with their index (their id).
pub fn nearest(layout: &[Position], p: Position, n: usize) -> Vec<(usize, Position)> {
    let mut near: Vec<(usize, Position)> = layout.iter().copied().enumerate().collect();
    near.sort_by(|a, b| nalgebra::distance(&a.1, &p).total_cmp(&nalgebra::distance(&b.1, &p)));
    near.truncate(n);
    near
}

/// One configuration of the test: how the tracker starts and what it is told.
#[derive(Debug, Clone, Copy)]
pub struct Setup {
    pub label: &'static str,
    /// The σ the tracker is told (dB); the truth's is [`SIGMA_DB`].
    pub told_sigma_db: f64,
    /// The particle-filter start instead of the Gaussian-sum bank (cold starts only).
    pub particles: bool,
    /// Started from a known prior, the truth drawn from it (the UKF test's protocol),
    /// instead of cold from the first epoch's SDP fix.
    pub known_start: bool,
    /// The tracker is given the road (y ∈ [0, 14] m) as its prior.
    pub road: bool,
}

/// What one setup measured.
pub struct Measured {
    /// The fraction of the counted steps whose run-averaged NEES is in the band.
    pub inside: f64,
    /// The run-averaged NEES over the counted steps, averaged.
    pub mean: f64,
    /// Runs whose 2-D NEES exceeds χ²₂(0.9999) = 18.4 at some counted step.
    pub wild_runs: usize,
    /// Runs whose truth leaves the road at some step (the road prior is then wrong).
    pub off_road_runs: usize,
    /// The RMSE over the counted steps of every run against the matching posterior
    /// CRB's (`matching_pcrb_from` for a known start, `matching_pcrb` for a cold one;
    /// the epochs carry the told σ, so the bound is the truth's only when told σ).
    pub rmse_over_bound: f64,
}

/// The run-averaged position NEES of `setup` against the 95 % band, on the steps after
/// the transient (a cold start) or on every step (a known start: its prior is correct),
/// run `r` drawn from ChaCha8 seeded `seed + r`.
pub fn measure(setup: Setup, seed: u64) -> Measured {
    // The tracker's own process noise (the Monte-Carlo test's: a truth that stays near
    // the road for 15 s) and its default offset model.
    let accel = [0.3, 0.1];
    let mut config = RssTrackConfig { accel_sigma_mps2: accel, ..Default::default() };
    if setup.particles {
        config = config.with_particle_start(ParticleStart::default());
    }
    if setup.road {
        config = config.with_road(Road::straight(-100.0, 1300.0, 0.0, 14.0));
    }
    let offset = config.power_offset.unwrap_or_default();
    let told = LogDistance::new(-25.0, 2.7, 1.0, setup.told_sigma_db).unwrap();
    let (ax, ay) = (Normal::new(0.0, accel[0]).unwrap(), Normal::new(0.0, accel[1]).unwrap());
    let prior_b = Normal::new(0.0, offset.prior_sigma_db).unwrap();
    let walk_b = Normal::new(0.0, offset.drift_db_per_sqrt_s * DT.sqrt()).unwrap();
    let unit = Normal::new(0.0, 1.0).unwrap();
    let first = if setup.known_start { 0 } else { TRANSIENT_STEPS };
    let wild = chi2_quantile(0.9999, 2).unwrap();
    let mut sum = vec![0.0; STEPS];
    let (mut wild_runs, mut off_road_runs) = (0, 0);
    let (mut squared, mut bound_squared) = (0.0, 0.0);
    for run in 0..RUNS {
        let mut rng = ChaCha8Rng::seed_from_u64(seed + run as u64);
        let mut tracker = RssTracker::new(config.clone()).unwrap();
        let (mut x, mut vx, mut y, mut vy) = (100.0, 10.0, 5.25, 0.0);
        let mut b = prior_b.sample(&mut rng);
        let mut known = None;
        if setup.known_start {
            // The tracker starts from the prior at −Δt, the truth from a draw of it (the
            // offset's from the tracker's default prior, drawn above), then one DWNA step.
            let sd = PRIOR_SIGMA;
            let covariance = nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::from(sd.map(|s| s * s)));
            let prior = TrackPrior {
                time_s: -DT,
                position: Position::new(x, y),
                velocity: nalgebra::Vector2::new(vx, vy),
                covariance,
                offset_db: None,
            };
            tracker.start_from(&prior).unwrap();
            known = Some(prior);
            let z: [f64; 4] = std::array::from_fn(|_| unit.sample(&mut rng));
            (x, vx, y, vy) = (x + sd[0] * z[0], vx + sd[1] * z[1], y + sd[2] * z[2], vy + sd[3] * z[3]);
            let (a, c) = (ax.sample(&mut rng), ay.sample(&mut rng));
            (x, vx) = (x + vx * DT + 0.5 * a * DT * DT, vx + a * DT);
            (y, vy) = (y + vy * DT + 0.5 * c * DT * DT, vy + c * DT);
        }
        let (mut is_wild, mut off_road) = (false, false);
        let (mut epochs, mut truth, mut errors) = (Vec::new(), Vec::new(), Vec::new());
        for (k, slot) in sum.iter_mut().enumerate() {
            let p = Position::new(x, y);
            off_road |= !(0.0..=14.0).contains(&y);
            let e = epoch(DT * k as f64, p, b, told, &mut rng);
            let est = tracker.step(&e).unwrap();
            let d = est.position - p;
            epochs.push(e);
            truth.push(p);
            errors.push(d.norm_squared());
            let c = est.covariance.unwrap().cholesky().unwrap();
            let nees = d.dot(&c.solve(&d));
            *slot += nees;
            is_wild |= k >= first && nees > wild;
            // The DWNA step (Eq. 22–24 with white acceleration held over Δt).
            let (a, c) = (ax.sample(&mut rng), ay.sample(&mut rng));
            (x, vx) = (x + vx * DT + 0.5 * a * DT * DT, vx + a * DT);
            (y, vy) = (y + vy * DT + 0.5 * c * DT * DT, vy + c * DT);
            b += walk_b.sample(&mut rng);
        }
        let bound = match &known {
            Some(prior) => matching_pcrb_from(&epochs, &truth, &config, prior),
            None => matching_pcrb(&epochs, &truth, &config),
        }
        .unwrap();
        for (e2, step) in errors.iter().zip(&bound).skip(first) {
            squared += e2;
            bound_squared += step.map_or(f64::NAN, |s| s.mse_m2());
        }
        wild_runs += usize::from(is_wild);
        off_road_runs += usize::from(off_road);
    }
    let lo = chi2_quantile(0.025, 2 * RUNS).unwrap() / RUNS as f64;
    let hi = chi2_quantile(0.975, 2 * RUNS).unwrap() / RUNS as f64;
    let counted: Vec<f64> = sum[first..].iter().map(|s| s / RUNS as f64).collect();
    let inside = counted.iter().filter(|a| (lo..=hi).contains(*a)).count();
    Measured {
        inside: inside as f64 / counted.len() as f64,
        mean: counted.iter().sum::<f64>() / counted.len() as f64,
        wild_runs,
        off_road_runs,
        rmse_over_bound: (squared / bound_squared).sqrt(),
    }
}
