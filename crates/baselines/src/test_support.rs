//! Helpers for the unit tests: epochs built from RSU positions and a truth or from
//! explicit ranges, with ChaCha8-seeded shadowing.

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The test model: P0 = −40 dBm at 1 m, σ = 2 dB, exponent `gamma`.
pub fn model(gamma: f64) -> LogDistance {
    LogDistance::new(-40.0, gamma, 1.0, 2.0).unwrap()
}

/// A seeded generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// An epoch whose RSSI are the exact mean powers at `truth` (no shadowing).
pub fn noise_free_epoch(rsus: &[(f64, f64)], truth: Position, gamma: f64) -> Epoch {
    let m = model(gamma);
    epoch_with(rsus, |p| m.mean_rssi_dbm(nalgebra::distance(&truth, p)), m)
}

/// An epoch whose readings have exactly the given ranges under the γ = 3 test model.
pub fn epoch_at(rsus_and_ranges: &[((f64, f64), f64)]) -> Epoch {
    let m = model(3.0);
    let observations = rsus_and_ranges
        .iter()
        .enumerate()
        .map(|(i, &((x, y), d))| Observation {
            rsu: RsuId::from(i as u32),
            rsu_position: Position::new(x, y),
            rssi_dbm: m.mean_rssi_dbm(d),
            path_loss: m,
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
}

/// An epoch at `truth` with log-normal shadowing of `model.sigma_db`.
pub fn noisy_epoch(rsus: &[(f64, f64)], truth: Position, model: &LogDistance, rng: &mut ChaCha8Rng) -> Epoch {
    let noise = Normal::new(0.0, model.sigma_db()).unwrap();
    epoch_with(rsus, |p| model.mean_rssi_dbm(nalgebra::distance(&truth, p)) + noise.sample(rng), *model)
}

fn epoch_with(rsus: &[(f64, f64)], mut rssi: impl FnMut(&Position) -> f64, m: LogDistance) -> Epoch {
    let observations = rsus
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| {
            let p = Position::new(x, y);
            Observation { rsu: RsuId::from(i as u32), rsu_position: p, rssi_dbm: rssi(&p), path_loss: m }
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
}
