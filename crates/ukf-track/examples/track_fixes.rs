//! Filters the fixes of a simple RSS estimator along a simulated drive with a lane change,
//! and prints the error of the raw fixes next to the filtered track.
//!
//! Run with `cargo run -p cv2x-ukf-track --example track_fixes`.
//!
//! The vehicle drives at 25 km/h along a road with RSUs on both sides every 60 m, changes
//! lane between 20 s and 24 s, and hears its three nearest RSUs every 0.1 s with σ = 2 dB
//! shadowing; 10% of the snapshots are lost (predict-only steps). The coarse estimator is
//! a plain linear least-squares (LLS) fix from three ranges, written here so that the
//! example depends on this crate only; the real pipeline uses the SDP fix of `sdp-coarse`.

use cv2x_rss_model::{
    Epoch, Estimate, LogDistance, MethodId, Observation, Position, PositionEstimator, RsuId, Tracker, VehicleId,
};
use cv2x_ukf_track::{Filtered, TrackerConfig};
use nalgebra::{Matrix2, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Linear least squares from the range of each RSU (SPEC §7, LLS), for exactly-determined
/// or over-determined epochs.
struct Lls;

#[derive(Debug, thiserror::Error)]
#[error("the RSU geometry is degenerate")]
struct Degenerate;

impl PositionEstimator for Lls {
    type Error = Degenerate;

    fn method(&self) -> MethodId {
        MethodId::Lls
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate, Degenerate> {
        let obs = &epoch.observations;
        let (r, dr) = (obs[0].rsu_position, obs[0].range_m());
        // 2(φᵢ − φ_r)ᵀθ = ‖φᵢ‖² − ‖φ_r‖² − d̂ᵢ² + d̂_r², normal equations.
        let (mut ata, mut atb) = (Matrix2::zeros(), Vector2::zeros());
        for o in &obs[1..] {
            let (p, d) = (o.rsu_position, o.range_m());
            let a = 2.0 * (p - r);
            let b = p.coords.norm_squared() - r.coords.norm_squared() - d * d + dr * dr;
            ata += a * a.transpose();
            atb += a * b;
        }
        let theta = ata.try_inverse().ok_or(Degenerate)? * atb;
        Ok(Estimate::fix(epoch.time_s, Position::from(theta), MethodId::Lls))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
    // RSUs 1 m beyond both edges of a 14 m road, every 60 m.
    let rsus: Vec<(RsuId, Position)> = (0..20)
        .flat_map(|k| {
            let x = 60.0 * f64::from(k);
            [(RsuId::from(2 * k), Position::new(x, -1.0)), (RsuId::from(2 * k + 1), Position::new(x + 30.0, 15.0))]
        })
        .collect();
    let speed = 25.0 / 3.6;
    // Lane 1 (y = 1.75) to lane 2 (y = 5.25) between 20 and 24 s, sinusoidal.
    let truth = |t: f64| {
        let s = ((t - 20.0) / 4.0).clamp(0.0, 1.0);
        Position::new(speed * t, 1.75 + 3.5 * 0.5 * (1.0 - (std::f64::consts::PI * s).cos()))
    };

    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let shadowing = Normal::new(0.0, model.sigma_db())?;
    let mut epochs = Vec::new();
    for k in 0..600 {
        let t = 0.1 * f64::from(k);
        if rng.random_bool(0.1) {
            continue; // a lost snapshot: the tracker predicts through the gap
        }
        let here = truth(t);
        let mut near: Vec<_> = rsus.iter().map(|&(id, p)| (nalgebra::distance(&here, &p), id, p)).collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        let observations = near[..3]
            .iter()
            .map(|&(d, rsu, rsu_position)| Observation {
                rsu,
                rsu_position,
                rssi_dbm: model.mean_rssi_dbm(d) + shadowing.sample(&mut rng),
                path_loss: model,
            })
            .collect();
        epochs.push(Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations });
    }

    for (name, config) in [("cvlc (tuned)", TrackerConfig::cvlc()), ("paper (Eq. 28)", TrackerConfig::paper())] {
        let mut tracker = Filtered::new(Lls, config, MethodId::Lls)?;
        let (mut raw, mut filtered, mut n_raw, mut n) = (0.0, 0.0, 0, 0);
        for e in &epochs {
            let est = tracker.step(e)?;
            if let Some(fix) = tracker.coarse_outcome().fix() {
                raw += nalgebra::distance(&fix.position, &truth(e.time_s));
                n_raw += 1;
            }
            filtered += nalgebra::distance(&est.position, &truth(e.time_s));
            n += 1;
        }
        println!(
            "{name:>15}: mean error of the raw LLS fixes {:.2} m, of the filtered track {:.2} m ({n} epochs)",
            raw / f64::from(n_raw),
            filtered / f64::from(n)
        );
    }
    Ok(())
}
