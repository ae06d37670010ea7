//! Numerical robustness: over 10⁵ steps with tiny (10⁻⁶) and huge (10⁶) process and
//! measurement noise, in every combination, the covariance stays exactly symmetric and
//! positive definite and the state finite.
//!
//! The measurements follow a bounded path on a 2 km road (a vehicle weaving between
//! lanes) rather than a truth drawn with the huge process noise: σₐ = 1000 m/s² would
//! carry the truth to 10⁷ m, where a 10⁻³ m standard deviation is below the resolution
//! of a double (see the precision note in `ukf.rs`).

#![allow(non_snake_case)]

use cv2x_ukf_track::linalg::is_symmetric_positive_definite;
use cv2x_ukf_track::{
    Cvlc, Filter, KalmanFilter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance, Ukf,
};
use nalgebra::{Matrix2, Vector2, Vector4};

use crate::common::{diag4, gauss, rng};

/// Runs `steps` predict+update steps of Δt = 0.1 s with process-noise variance `q` (per
/// axis, DWNA σₐ² in m²/s⁴) and measurement variance `r` (m²), and checks P after each.
fn run<F: Filter>(mut f: F, q: f64, r: f64, steps: usize, seed: u64) {
    let obs = PositionObservation::new(Matrix2::identity() * r).unwrap();
    let mut g = rng(seed, 0);
    for k in 1..=steps {
        let t = 0.1 * k as f64;
        let truth = Vector4::new(1000.0 + 1000.0 * (t / 150.0).sin(), 0.0, 3.5 + 1.75 * (t / 5.0).sin(), 0.0);
        f.predict_to(t).unwrap();
        let P = f.estimate().covariance();
        assert!(is_symmetric_positive_definite(P), "q={q:e} r={r:e}: predicted P not SPD at step {k}: {P}");
        let z = Vector2::new(truth[0] + r.sqrt() * gauss(&mut g), truth[2] + r.sqrt() * gauss(&mut g));
        f.update(&obs, &z).unwrap();
        let e = f.estimate();
        assert!(is_symmetric_positive_definite(e.covariance()), "q={q:e} r={r:e}: P not SPD at step {k}");
        assert!(e.state().iter().all(|v| v.is_finite()));
    }
}

fn prior(q: f64, r: f64) -> StateAndCovariance {
    StateAndCovariance::new(Vector4::new(1000.0, 0.0, 3.5, 0.0), diag4(r, q.max(1.0), r, q.max(1.0)))
}

#[test]
fn ukf_covariance_stays_spd_with_tiny_and_huge_noise_over_1e5_steps() {
    for (i, (q, r)) in [(1e-6f64, 1e-6), (1e6, 1e6)].into_iter().enumerate() {
        let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: q.sqrt(), sigma_lat: q.sqrt() }).unwrap();
        run(Ukf::new(cv, MerweScaled::default(), prior(q, r), 0.0).unwrap(), q, r, 100_000, i as u64);
    }
}

#[test]
fn ukf_covariance_stays_spd_with_mismatched_noise_scales() {
    // Tiny Q with huge R and vice versa: the update cancels almost all of P⁻ in one
    // direction, the hardest case for P⁻ − K S Kᵀ.
    for (i, (q, r)) in [(1e-6f64, 1e6), (1e6, 1e-6)].into_iter().enumerate() {
        let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: q.sqrt(), sigma_lat: q.sqrt() }).unwrap();
        run(Ukf::new(cv, MerweScaled::default(), prior(q, r), 0.0).unwrap(), q, r, 20_000, 10 + i as u64);
        let tiny_alpha = MerweScaled::new(1e-3, 2.0, 0.0).unwrap();
        run(Ukf::new(cv, tiny_alpha, prior(q, r), 0.0).unwrap(), q, r, 20_000, 20 + i as u64);
    }
}

#[test]
fn kalman_covariance_stays_spd_in_every_noise_combination() {
    for (i, (q, r)) in [(1e-6f64, 1e-6), (1e6, 1e6), (1e-6, 1e6), (1e6, 1e-6)].into_iter().enumerate() {
        let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: q.sqrt(), sigma_lat: q.sqrt() }).unwrap();
        run(KalmanFilter::new(cv, prior(q, r), 0.0).unwrap(), q, r, 100_000, 30 + i as u64);
    }
}
