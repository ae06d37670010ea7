//! The χ² innovation gate: off by default; when on, it rejects a 100σ outlier (leaving
//! the estimate untouched) and accepts ordinary measurements.

#![allow(non_snake_case)]

use cv2x_ukf_track::{
    Cvlc, Filter, Gate, KalmanFilter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance, Ukf,
};
use nalgebra::{Vector2, Vector4};

use crate::common::{diag4, gauss, rng, truth_step};

fn run_gated<F: Filter>(mut f: F) {
    let obs = PositionObservation::with_std(2.0, 1.5).unwrap();
    let mut r = rng(99, 0);
    let mut truth = Vector4::new(0.0, 7.0, 1.75, 0.0);
    let mut rejected = 0;
    for k in 1..=400 {
        let t = 0.1 * f64::from(k);
        truth = truth_step(&truth, 0.1, 0.5, 1.0, &mut r);
        f.predict_to(t).unwrap();
        let z = Vector2::new(truth[0] + 2.0 * gauss(&mut r), truth[2] + 1.5 * gauss(&mut r));
        if !f.update(&obs, &z).unwrap().accepted {
            rejected += 1;
        }
    }
    // A 0.999 gate rejects 0.1% of good measurements: 0.4 expected of 400; 3 or more
    // has probability below 1%.
    assert!(rejected <= 2, "{rejected} of 400 ordinary measurements rejected");

    f.predict_to(40.1).unwrap();
    let before = *f.estimate();
    // 100 standard deviations of the innovation away along x.
    let s = obs_prediction_std(&f);
    let outlier = Vector2::new(before.position().x + 100.0 * s, before.position().y);
    let inn = f.update(&obs, &outlier).unwrap();
    assert!(!inn.accepted);
    assert!(inn.nis > 9_000.0, "NIS {} of a 100σ outlier", inn.nis);
    assert_eq!(*f.estimate(), before, "a gated measurement must not change the estimate");
}

/// √S_xx = √(P_xx + R_xx) for the position observation.
fn obs_prediction_std<F: Filter>(f: &F) -> f64 {
    (f.estimate().covariance()[(0, 0)] + 4.0).sqrt()
}

fn prior() -> StateAndCovariance {
    StateAndCovariance::new(Vector4::new(0.0, 7.0, 1.75, 0.0), diag4(4.0, 1.0, 2.25, 0.25))
}

#[test]
fn gate_rejects_a_100_sigma_outlier_and_accepts_normal_fixes() {
    let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 }).unwrap();
    let gate = Gate::new(0.999).unwrap();
    run_gated(Ukf::new(cv, MerweScaled::default(), prior(), 0.0).unwrap().with_gate(gate));
    run_gated(KalmanFilter::new(cv, prior(), 0.0).unwrap().with_gate(gate));
}

#[test]
fn without_a_gate_the_outlier_is_applied() {
    let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 }).unwrap();
    let mut f = Ukf::new(cv, MerweScaled::default(), prior(), 0.0).unwrap();
    assert!(f.gate().is_none());
    let obs = PositionObservation::with_std(2.0, 1.5).unwrap();
    let inn = f.update(&obs, &Vector2::new(1000.0, 1.75)).unwrap();
    assert!(inn.accepted);
    // K = P/(P+R) = 4/8 along x: the estimate moves half-way.
    assert!((f.estimate().position().x - 500.0).abs() < 1e-9);
}
