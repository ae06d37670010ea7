//! On linear models the UKF must equal the linear Kalman filter (state and covariance)
//! to 1e-9, over many steps with variable Δt, gaps and both observation models.

#![allow(non_snake_case)]

use cv2x_ukf_track::{
    Cvlc, Filter, KalmanFilter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance, StateObservation,
    Ukf,
};
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use proptest::prelude::*;
use rand::RngExt;

use crate::common::{diag4, gauss, rel_diff, rng, truth_step};

/// Runs both filters over the same 2000 steps and returns the worst relative difference
/// of state, covariance, NIS and log-likelihood.
fn compare(sigma: MerweScaled, noise: ProcessNoise, seed: u64) -> f64 {
    let cv = Cvlc::new(noise).unwrap();
    let prior = StateAndCovariance::new(Vector4::new(1000.0, 5.0, 3.0, 0.0), diag4(9.0, 100.0, 9.0, 1.0));
    let mut ukf = Ukf::new(cv, sigma, prior, 10.0).unwrap();
    let mut kf = KalmanFilter::new(cv, prior, 10.0).unwrap();
    let pos = PositionObservation::new(Matrix2::new(4.0, 0.6, 0.6, 2.0)).unwrap();
    let full = StateObservation::new(diag4(2.2, 1.2, 0.9, 0.5)).unwrap();
    let mut r = rng(seed, 0);
    let mut truth = Vector4::new(1000.0, 7.0, 1.75, 0.0);
    let (mut t, mut worst) = (10.0, 0.0f64);
    for k in 0..2000 {
        // Variable steps, with an occasional gap of up to 2 s.
        let dt = if k % 97 == 0 { r.random_range(0.5..2.0) } else { r.random_range(0.05..0.15) };
        t += dt;
        truth = truth_step(&truth, dt, 0.5, 1.0, &mut r);
        ukf.predict_to(t).unwrap();
        kf.predict_to(t).unwrap();
        match k % 5 {
            // Every fifth step is predict-only.
            4 => {}
            // Every fourth of the rest uses the 4-D observation.
            3 => {
                let z = truth + Vector4::new(gauss(&mut r), gauss(&mut r), gauss(&mut r), gauss(&mut r));
                let (a, b) = (ukf.update(&full, &z).unwrap(), kf.update(&full, &z).unwrap());
                worst = worst.max((a.nis - b.nis).abs() / b.nis.max(1.0));
                worst = worst.max((a.log_likelihood - b.log_likelihood).abs() / b.log_likelihood.abs().max(1.0));
                worst = worst.max(rel_diff(&a.covariance, &b.covariance));
            }
            _ => {
                let z = Vector2::new(truth[0] + 2.0 * gauss(&mut r), truth[2] + 1.4 * gauss(&mut r));
                let (a, b) = (ukf.update(&pos, &z).unwrap(), kf.update(&pos, &z).unwrap());
                worst = worst.max((a.nis - b.nis).abs() / b.nis.max(1.0));
                worst = worst.max(rel_diff(&a.residual, &b.residual));
            }
        }
        worst = worst.max(rel_diff(ukf.estimate().state(), kf.estimate().state()));
        worst = worst.max(rel_diff(ukf.estimate().covariance(), kf.estimate().covariance()));
    }
    worst
}

#[test]
fn ukf_equals_the_kalman_filter_on_the_linear_cvlc_model() {
    let dwna = ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 };
    for (alpha, beta, kappa) in [(1.0, 2.0, 0.0), (0.5, 2.0, -1.0), (0.1, 2.0, 0.0), (1.0, 0.0, 2.0)] {
        let worst = compare(MerweScaled::new(alpha, beta, kappa).unwrap(), dwna, 1);
        assert!(worst < 1e-9, "α={alpha} β={beta} κ={kappa}: worst relative difference {worst:e}");
    }
    let cwna = ProcessNoise::Cwna { q_long: 0.2, q_lat: 0.7 };
    assert!(compare(MerweScaled::default(), cwna, 2) < 1e-9);
    let per_step = ProcessNoise::PerStep { Q: Matrix4::identity(), nominal_dt: 0.1 };
    assert!(compare(MerweScaled::default(), per_step, 3) < 1e-9);
}

#[test]
fn even_a_tiny_alpha_stays_close_to_the_kalman_filter() {
    // α = 1e-3 makes the weights ±1e6; the deviation-form means keep the UKF within a
    // looser but still tight tolerance of the KF.
    let worst =
        compare(MerweScaled::new(1e-3, 2.0, 0.0).unwrap(), ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 }, 4);
    assert!(worst < 1e-6, "worst relative difference {worst:e}");
}

fn spd4() -> impl Strategy<Value = Matrix4<f64>> {
    proptest::collection::vec(-2.0..2.0f64, 16).prop_map(|v| {
        let A = Matrix4::from_vec(v);
        A * A.transpose() + Matrix4::identity() * 0.05
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn one_step_of_ukf_and_kf_agree_for_any_prior(
        P in spd4(),
        x in proptest::collection::vec(-500.0..500.0f64, 4),
        dt in 0.001..3.0f64,
        z in proptest::collection::vec(-500.0..500.0f64, 2),
        r in 0.01..100.0f64,
    ) {
        let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.7, sigma_lat: 1.3 }).unwrap();
        let prior = StateAndCovariance::new(Vector4::from_vec(x), P);
        let mut ukf = Ukf::new(cv, MerweScaled::default(), prior, 0.0).unwrap();
        let mut kf = KalmanFilter::new(cv, prior, 0.0).unwrap();
        let obs = PositionObservation::with_std(r.sqrt(), (2.0 * r).sqrt()).unwrap();
        let z = Vector2::from_vec(z);
        ukf.predict_to(dt).unwrap();
        kf.predict_to(dt).unwrap();
        prop_assert!(rel_diff(ukf.estimate().covariance(), kf.estimate().covariance()) < 1e-9);
        ukf.update(&obs, &z).unwrap();
        kf.update(&obs, &z).unwrap();
        prop_assert!(rel_diff(ukf.estimate().state(), kf.estimate().state()) < 1e-9);
        prop_assert!(rel_diff(ukf.estimate().covariance(), kf.estimate().covariance()) < 1e-9);
        // An update never increases uncertainty: P⁻ − P⁺ is positive semi-definite.
        let mut pred = KalmanFilter::new(cv, prior, 0.0).unwrap();
        pred.predict_to(dt).unwrap();
        let gain = pred.estimate().covariance() - ukf.estimate().covariance();
        prop_assert!(gain.symmetric_eigenvalues().min() > -1e-9 * pred.estimate().covariance().amax());
    }
}
