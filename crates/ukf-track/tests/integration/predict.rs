//! Predict-only steps: through a gap the covariance grows exactly as the hand formula
//! of the CV model says, for any Δt, and time cannot go backwards.

#![allow(non_snake_case)]

use approx::{assert_abs_diff_eq, assert_relative_eq};
use cv2x_ukf_track::{Cvlc, Error, Filter, KalmanFilter, MerweScaled, ProcessNoise, StateAndCovariance, Ukf};
use nalgebra::{Matrix4, Vector4};

use crate::common::diag4;

const SL: f64 = 0.5;
const ST: f64 = 1.2;

/// The covariance after one predict of length T from diag(a, b, c, d), written out by
/// hand for one axis: P_pp = a + T²b + σ²T⁴/4, P_pv = Tb + σ²T³/2, P_vv = b + σ²T².
fn by_hand(a: f64, b: f64, c: f64, d: f64, T: f64) -> Matrix4<f64> {
    let axis = |p: f64, v: f64, s: f64| {
        let s2 = s * s;
        (p + T * T * v + s2 * T.powi(4) / 4.0, T * v + s2 * T.powi(3) / 2.0, v + s2 * T * T)
    };
    let (xx, xv, vv) = axis(a, b, SL);
    let (yy, yv, ww) = axis(c, d, ST);
    Matrix4::new(xx, xv, 0.0, 0.0, xv, vv, 0.0, 0.0, 0.0, 0.0, yy, yv, 0.0, 0.0, yv, ww)
}

fn filters() -> (Ukf<Cvlc, MerweScaled>, KalmanFilter<Cvlc>) {
    let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: SL, sigma_lat: ST }).unwrap();
    let prior = StateAndCovariance::new(Vector4::new(100.0, 8.0, 5.25, -0.3), diag4(4.0, 9.0, 1.0, 0.25));
    (Ukf::new(cv, MerweScaled::default(), prior, 3.0).unwrap(), KalmanFilter::new(cv, prior, 3.0).unwrap())
}

#[test]
fn a_gap_grows_the_covariance_as_the_hand_formula_says() {
    for T in [0.1, 0.37, 1.0, 5.0] {
        let (mut ukf, mut kf) = filters();
        ukf.predict_to(3.0 + T).unwrap();
        kf.predict_to(3.0 + T).unwrap();
        let expected = by_hand(4.0, 9.0, 1.0, 0.25, T);
        assert_relative_eq!(*ukf.estimate().covariance(), expected, max_relative = 1e-12, epsilon = 1e-12);
        assert_relative_eq!(*kf.estimate().covariance(), expected, max_relative = 1e-12, epsilon = 1e-12);
        // The mean moves with constant velocity: x + vₓT, y + v_yT.
        let m = Vector4::new(100.0 + 8.0 * T, 8.0, 5.25 - 0.3 * T, -0.3);
        assert_relative_eq!(*ukf.estimate().state(), m, max_relative = 1e-13);
        assert_abs_diff_eq!(ukf.time_s(), 3.0 + T);
    }
}

#[test]
fn successive_predict_only_steps_keep_growing_the_position_variance() {
    let (mut ukf, _) = filters();
    let mut last = ukf.estimate().position_covariance();
    for k in 1..=50 {
        ukf.predict_to(3.0 + 0.1 * f64::from(k)).unwrap();
        let now = ukf.estimate().position_covariance();
        assert!(now[(0, 0)] > last[(0, 0)] && now[(1, 1)] > last[(1, 1)]);
        // P_new − P_old is positive semi-definite.
        assert!((now - last).symmetric_eigenvalues().min() > -1e-12);
        last = now;
    }
}

#[test]
fn predicting_to_the_same_instant_is_a_no_op_and_backwards_is_an_error() {
    let (mut ukf, mut kf) = filters();
    let before = *ukf.estimate();
    ukf.predict_to(3.0).unwrap();
    assert_eq!(*ukf.estimate(), before);
    assert_eq!(
        ukf.predict_to(2.9),
        Err(Error::Model(cv2x_rss_model::Error::TimeReversed { previous_s: 3.0, time_s: 2.9 }))
    );
    assert_eq!(
        kf.predict_to(2.0),
        Err(Error::Model(cv2x_rss_model::Error::TimeReversed { previous_s: 3.0, time_s: 2.0 }))
    );
    assert_eq!(kf.predict_to(f64::INFINITY), Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "time_s" })));
    // The failed calls left the filters untouched.
    assert_eq!(*ukf.estimate(), before);
    assert_abs_diff_eq!(kf.time_s(), 3.0);
}

#[test]
fn bad_initial_conditions_are_typed_errors() {
    let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: SL, sigma_lat: ST }).unwrap();
    let x = Vector4::new(0.0, 0.0, 0.0, 0.0);
    let not_pd = StateAndCovariance::new(x, diag4(1.0, 0.0, 1.0, 1.0));
    assert!(matches!(
        Ukf::new(cv, MerweScaled::default(), not_pd, 0.0),
        Err(Error::NotPositiveDefinite { name: "P0", .. })
    ));
    let nan = StateAndCovariance::new(Vector4::new(f64::NAN, 0.0, 0.0, 0.0), Matrix4::identity());
    assert!(matches!(
        KalmanFilter::new(cv, nan, 0.0),
        Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "x0" }))
    ));
    let ok = StateAndCovariance::new(x, Matrix4::identity());
    assert!(matches!(
        KalmanFilter::new(cv, ok, f64::NAN),
        Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "time_s" }))
    ));
}
