//! The instance family of the dedicated-versus-Clarabel cross-check, shared by the test
//! (`tests/crosscheck.rs`, a few thousand instances) and the harness
//! (`examples/crosscheck.rs`, 10⁵ and more).
//!
//! Each instance draws N in 3..=10, σ in [0, 6] dB, heterogeneous γᵢ in [2, 4.5], and
//! one of five geometries: RSUs scattered in a box with the vehicle inside their hull;
//! the vehicle outside (up to 150 m beyond the RSUs); nearly collinear RSUs (on a line
//! with ±0.5 m of jitter); the paper's road (RSUs on both sides every 60 m, the N nearest
//! heard); and any of these translated to UTM-sized coordinates (≈ (5·10⁵, 4·10⁶) m).

#![allow(dead_code)]

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// What kind of geometry an instance has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    /// RSUs in a 200 m × 60 m box, the vehicle a convex combination of them.
    InsideHull,
    /// RSUs in the box, the vehicle up to 150 m beyond it.
    OutsideHull,
    /// RSUs within ±0.5 m of a line.
    NearlyCollinear,
    /// The paper's road: RSUs at y = −1 and y = 15, 60 m apart on each side, N nearest.
    Road,
}

/// One instance.
#[derive(Debug, Clone)]
pub struct Case {
    /// The epoch.
    pub epoch: Epoch,
    /// The true position.
    pub truth: Position,
    /// Its geometry.
    pub kind: Kind,
    /// Whether it was translated to UTM-sized coordinates.
    pub utm: bool,
    /// N.
    pub n: usize,
    /// σ (dB).
    pub sigma_db: f64,
}

/// The `k`-th instance of the family seeded by `seed` (each instance has its own stream,
/// so instance k is the same whatever the count).
pub fn case(seed: u64, k: u64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k);
    let n = rng.random_range(3..=10usize);
    let sigma_db: f64 = if rng.random_bool(0.1) { 0.0 } else { rng.random_range(0.0..6.0) };
    let kind = [Kind::InsideHull, Kind::OutsideHull, Kind::NearlyCollinear, Kind::Road][rng.random_range(0..4usize)];
    let utm = rng.random_bool(0.25);
    let (rsus, truth) = loop {
        let (rsus, truth) = geometry(kind, n, &mut rng);
        // Eq. 1 holds only beyond d0 = 1 m: keep the vehicle off the RSUs.
        if rsus.iter().all(|p| nalgebra::distance(p, &truth) >= 1.0) {
            break (rsus, truth);
        }
    };
    let shift = if utm { (500_123.4, 4_000_567.8) } else { (0.0, 0.0) };
    let noise = Normal::new(0.0, sigma_db.max(1e-300)).expect("σ > 0");
    let observations = rsus
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let gamma = rng.random_range(2.0..4.5);
            let model = LogDistance::new(-40.0, gamma, 1.0, sigma_db.max(0.1)).unwrap();
            let e = if sigma_db > 0.0 { noise.sample(&mut rng) } else { 0.0 };
            Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: Position::new(p.x + shift.0, p.y + shift.1),
                rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(p, &truth)) + e,
                path_loss: model,
            }
        })
        .collect();
    let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: k as f64, observations };
    Case { epoch, truth: Position::new(truth.x + shift.0, truth.y + shift.1), kind, utm, n, sigma_db }
}

fn geometry(kind: Kind, n: usize, rng: &mut ChaCha8Rng) -> (Vec<Position>, Position) {
    let boxed = |rng: &mut ChaCha8Rng| -> Vec<Position> {
        (0..n).map(|_| Position::new(rng.random_range(-100.0..100.0), rng.random_range(-30.0..30.0))).collect()
    };
    match kind {
        Kind::InsideHull => {
            let rsus = boxed(rng);
            let w: Vec<f64> = (0..n).map(|_| rng.random_range(0.05..1.0)).collect();
            let total: f64 = w.iter().sum();
            let v = rsus.iter().zip(&w).fold(Position::origin(), |acc, (p, w)| acc + p.coords * (w / total));
            (rsus, v)
        }
        Kind::OutsideHull => {
            let rsus = boxed(rng);
            let xmax = rsus.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
            (rsus, Position::new(xmax + rng.random_range(5.0..150.0), rng.random_range(-60.0..60.0)))
        }
        Kind::NearlyCollinear => {
            let angle: f64 = rng.random_range(0.0..std::f64::consts::PI);
            let (s, c) = angle.sin_cos();
            let rsus = (0..n)
                .map(|_| {
                    let (t, j) = (rng.random_range(-100.0..100.0), rng.random_range(-0.5..0.5));
                    Position::new(c * t - s * j, s * t + c * j)
                })
                .collect();
            (rsus, Position::new(rng.random_range(-80.0..80.0), rng.random_range(-40.0..40.0)))
        }
        Kind::Road => {
            let all: Vec<Position> = (0..40)
                .flat_map(|k| {
                    [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k) + 30.0, 15.0)]
                })
                .collect();
            let v = Position::new(rng.random_range(300.0..2000.0), rng.random_range(0.5..13.5));
            let mut near: Vec<Position> = all.clone();
            near.sort_by(|a, b| nalgebra::distance(a, &v).total_cmp(&nalgebra::distance(b, &v)));
            near.truncate(n);
            (near, v)
        }
    }
}
