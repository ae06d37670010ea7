//! Instance generators shared by the integration tests.
//!
//! Noise-free readings are the mean power of Eq. 1 at the true distance, so every
//! squared range β² equals the true ‖θ − φᵢ‖² and the relaxation's optimum is the true
//! position (all ratio residuals 1): a reference that does not come from the code under
//! test.

#![allow(dead_code)]

pub mod crosscheck;

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The path-loss model of the tests: P0 = −40 dBm at 1 m, γ = 3, σ = 2 dB.
pub fn model() -> LogDistance {
    LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap()
}

/// An epoch in which each RSU of `rsus` hears the vehicle at `vehicle` with the mean
/// power of `models[i]` plus `noise_db[i]`.
pub fn epoch_with(rsus: &[Position], vehicle: Position, models: &[LogDistance], noise_db: &[f64]) -> Epoch {
    let observations = rsus
        .iter()
        .zip(models)
        .zip(noise_db)
        .enumerate()
        .map(|(i, ((p, m), e))| Observation {
            rsu: RsuId::from(i as u32),
            rsu_position: *p,
            rssi_dbm: m.mean_rssi_dbm(nalgebra::distance(p, &vehicle)) + e,
            path_loss: *m,
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: 12.5, observations }
}

/// A noise-free epoch with the common model.
pub fn noise_free(rsus: &[Position], vehicle: Position) -> Epoch {
    epoch_with(rsus, vehicle, &vec![model(); rsus.len()], &vec![0.0; rsus.len()])
}

/// A noisy epoch (σ = 2 dB shadowing) drawn from `rng`.
pub fn noisy(rsus: &[Position], vehicle: Position, rng: &mut ChaCha8Rng) -> Epoch {
    let n = Normal::new(0.0, model().sigma_db()).unwrap();
    let noise: Vec<f64> = rsus.iter().map(|_| n.sample(rng)).collect();
    epoch_with(rsus, vehicle, &vec![model(); rsus.len()], &noise)
}

/// √(λmin/λmax) of the RSUs' scatter matrix: 0 for collinear RSUs, 1 for an isotropic
/// layout. The position is determined (and the noise-free optimum unique) only when
/// the RSUs are not collinear.
pub fn spread_ratio(rsus: &[Position]) -> f64 {
    let n = rsus.len() as f64;
    let c = rsus.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords) / n;
    let m = rsus.iter().fold(nalgebra::Matrix2::zeros(), |m, p| {
        let d = p.coords - c;
        m + d * d.transpose()
    });
    let e = m.symmetric_eigenvalues();
    (e.min().max(0.0) / e.max()).sqrt()
}

/// Whether the geometry is one where the test's claims hold: RSUs not nearly collinear
/// and the vehicle at least d0 = 1 m from every RSU (Eq. 1 holds only beyond d0; the
/// model clamps closer distances, which makes the readings inconsistent).
pub fn well_posed(rsus: &[Position], vehicle: &Position) -> bool {
    spread_ratio(rsus) >= 0.2 && rsus.iter().all(|p| nalgebra::distance(p, vehicle) >= 1.0)
}

/// Whether `p` lies strictly inside the convex hull of `rsus`
/// (`cv2x_rss_model::hull`).
pub fn inside_hull(rsus: &[Position], p: &Position) -> bool {
    cv2x_rss_model::hull::strictly_inside(&cv2x_rss_model::hull::convex_hull(rsus), p)
}

/// `count` well-posed random instances (RSUs in a 120 m × 40 m road-like box, N in
/// 3..=8, the vehicle within 20 m beyond the box), seeded.
pub fn random_instances(seed: u64, count: usize) -> Vec<(Vec<Position>, Position)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let n = rng.random_range(3..=8usize);
        let rsus: Vec<Position> =
            (0..n).map(|_| Position::new(rng.random_range(-60.0..60.0), rng.random_range(-20.0..20.0))).collect();
        let v = Position::new(rng.random_range(-80.0..80.0), rng.random_range(-25.0..25.0));
        if well_posed(&rsus, &v) {
            out.push((rsus, v));
        }
    }
    out
}
