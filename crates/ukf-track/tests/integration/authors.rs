//! The `authors` preset (the filter of the authors' released MATLAB code): its numbers,
//! its first-difference initialisation and both carriages of `Q` to Δt = 0.1 s, checked
//! against a linear Kalman filter written out here by hand, one scalar per line.

#![allow(non_snake_case)]

use approx::assert_relative_eq;
use cv2x_rss_model::{EstimateFlags, MethodId, Tracker};
use cv2x_ukf_track::{
    AuthorsProcessNoise, Filter, FilterKind, Filtered, InitialCovariance, InitialVelocity, MeasurementNoise,
    ObservationConfig, ProcessNoise, TrackerConfig,
};
use nalgebra::{Matrix2, Matrix4, Vector4};

use crate::tracker::{Out, Scripted, epoch};

/// One axis of the authors' filter by hand: start at the first fix `z[0]` with velocity
/// `(z[1] − z[0])/dt` and covariance 10·I, then for each later fix predict over `dt`
/// (adding `q = (q_pos, q_vel)`) and update with R = 100. Returns the state and the
/// covariance `(P_pp, P_pv, P_vv)`.
fn authors_axis_by_hand(z: &[f64], dt: f64, q: (f64, f64)) -> ((f64, f64), (f64, f64, f64)) {
    let (mut p, mut v) = (z[0], (z[1] - z[0]) / dt);
    let (mut a, mut b, mut d) = (10.0, 0.0, 10.0);
    for &zk in &z[1..] {
        // Predict: x ← F x, P ← F P Fᵀ + Q with F = [[1, dt], [0, 1]].
        p += dt * v;
        let (a2, b2, d2) = (a + 2.0 * dt * b + dt * dt * d + q.0, b + dt * d, d + q.1);
        // Update with H = [1, 0], R = 100: S = P_pp + R, K = P[:, 0] / S.
        let s = a2 + 100.0;
        let (k0, k1) = (a2 / s, b2 / s);
        let y = zk - p;
        p += k0 * y;
        v += k1 * y;
        (a, b, d) = (a2 - k0 * k0 * s, b2 - k0 * k1 * s, d2 - k1 * k1 * s);
    }
    ((p, v), (a, b, d))
}

/// Three fixes 0.1 s apart: (0, 0), (0.7, 0.1), (2.0, −0.5).
fn three_fixes() -> Scripted {
    Scripted::default().with(0.0, Out::Fix(0.0, 0.0)).with(0.1, Out::Fix(0.7, 0.1)).with(0.2, Out::Fix(2.0, -0.5))
}

#[test]
fn the_preset_holds_the_released_codes_numbers() {
    let c = TrackerConfig::authors();
    let Q = Matrix4::from_diagonal(&Vector4::new(0.02, 0.025, 0.02, 0.025));
    assert_eq!(c.process_noise, ProcessNoise::HeldPerStep { Q });
    assert_eq!(
        c.observation,
        ObservationConfig::Position(MeasurementNoise::Fixed(Matrix2::new(100.0, 0.0, 0.0, 100.0)))
    );
    assert_eq!(c.initialisation.covariance, InitialCovariance::Fixed(Matrix4::identity() * 10.0));
    assert_eq!(c.initialisation.velocity, InitialVelocity::FirstDifference);
    match &c.filter {
        FilterKind::Ukf(s) => assert_eq!((s.alpha(), s.beta(), s.kappa()), (1.0, 2.0, 0.0)),
        FilterKind::Linear => panic!("the authors' preset runs the UKF"),
    }
    assert_eq!(c.gate_probability, None);
    assert_eq!(c.validate(), Ok(()));
    let scaled = TrackerConfig::authors_with(AuthorsProcessNoise::ScaledWithDt);
    assert_eq!(scaled.process_noise, ProcessNoise::PerStep { Q, nominal_dt: 1.0 });
    assert_eq!(TrackerConfig { process_noise: c.process_noise, ..scaled }, c);
}

#[test]
fn the_first_steps_equal_a_hand_computed_kalman_filter_for_both_carriages() {
    // Held per step: Q as printed at every 0.1 s step; scaled: a tenth of it.
    for (carry, q) in
        [(AuthorsProcessNoise::HeldPerStep, (0.02, 0.025)), (AuthorsProcessNoise::ScaledWithDt, (0.002, 0.0025))]
    {
        let mut tr =
            Filtered::new(three_fixes(), TrackerConfig::authors_with(carry), MethodId::Cv2xLocaAuthors).unwrap();
        // The first fix starts the track where it is.
        let first = tr.step(&epoch(0.0, 3)).unwrap();
        assert_eq!((first.position.x, first.position.y), (0.0, 0.0));
        assert!(first.flags.contains(EstimateFlags::INITIALISED));
        // The second: state [z₁, (z₂ − z₁)/Δt] at t₁ predicts exactly onto z₂, so the
        // update has a zero innovation and the position is z₂.
        let second = tr.step(&epoch(0.1, 3)).unwrap();
        assert!(second.flags.contains(EstimateFlags::INITIALISED));
        assert_relative_eq!(second.position.x, 0.7, epsilon = 1e-12);
        assert_relative_eq!(second.position.y, 0.1, epsilon = 1e-12);
        let third = tr.step(&epoch(0.2, 3)).unwrap();
        assert!(!third.flags.contains(EstimateFlags::INITIALISED));
        assert_eq!(third.method, MethodId::Cv2xLocaAuthors);
        let ((px, vx), (axx, _, vvx)) = authors_axis_by_hand(&[0.0, 0.7, 2.0], 0.1, q);
        let ((py, vy), (ayy, _, _)) = authors_axis_by_hand(&[0.0, 0.1, -0.5], 0.1, q);
        let e = tr.filter().unwrap().estimate();
        assert_relative_eq!(e.state(), &Vector4::new(px, vx, py, vy), max_relative = 1e-9);
        assert_relative_eq!(e.covariance()[(0, 0)], axx, max_relative = 1e-9);
        assert_relative_eq!(e.covariance()[(1, 1)], vvx, max_relative = 1e-9);
        assert_relative_eq!(e.covariance()[(2, 2)], ayy, max_relative = 1e-9);
        // No coupling between the axes: everything is diagonal per axis.
        assert_relative_eq!(e.covariance()[(0, 2)], 0.0, epsilon = 1e-12);
        let cov = third.covariance.unwrap();
        assert_relative_eq!(cov[(0, 0)], axx, max_relative = 1e-9);
    }
    // An anchor computed once with the same recursion, so that a shared mistake in the
    // two recursions above and in the filter would still be caught: x after three fixes.
    let ((px, _), (axx, _, _)) = authors_axis_by_hand(&[0.0, 0.7, 2.0], 0.1, (0.02, 0.025));
    assert_relative_eq!(px, 1.452_013_526_955_519, max_relative = 1e-12);
    assert_relative_eq!(axx, 8.668_921_159_253_173, max_relative = 1e-12);
}

#[test]
fn a_predict_only_step_before_the_second_fix_changes_nothing() {
    // At 0.05 s only two RSUs are heard: a predict-only step while waiting for the
    // second fix. The track then restarts from the first fix, as without the gap.
    let script = three_fixes().with(0.05, Out::Fix(50.0, 50.0));
    let mut with_gap = Filtered::new(script, TrackerConfig::authors(), MethodId::Cv2xLocaAuthors).unwrap();
    let mut plain = Filtered::new(three_fixes(), TrackerConfig::authors(), MethodId::Cv2xLocaAuthors).unwrap();
    with_gap.step(&epoch(0.0, 3)).unwrap();
    let gap = with_gap.step(&epoch(0.05, 2)).unwrap();
    assert!(gap.flags.contains(EstimateFlags::PREDICT_ONLY));
    assert_eq!((gap.position.x, gap.position.y), (0.0, 0.0));
    plain.step(&epoch(0.0, 3)).unwrap();
    for t in [0.1, 0.2] {
        let a = with_gap.step(&epoch(t, 3)).unwrap();
        let b = plain.step(&epoch(t, 3)).unwrap();
        assert_relative_eq!(a.position.x, b.position.x, max_relative = 1e-12);
        assert_relative_eq!(a.position.y, b.position.y, max_relative = 1e-12);
    }
}

#[test]
fn held_and_scaled_noise_differ_only_through_q() {
    // One prediction over a gap of 0.3 s (two epochs lost) after three fixes: held adds
    // Q once, scaled adds 0.3·Q (Q given per 1 s).
    let script = three_fixes();
    let mut held = Filtered::new(script.clone(), TrackerConfig::authors(), MethodId::Cv2xLocaAuthors).unwrap();
    let scaled_config = TrackerConfig::authors_with(AuthorsProcessNoise::ScaledWithDt);
    let mut scaled = Filtered::new(script, scaled_config, MethodId::Cv2xLocaAuthors).unwrap();
    for t in [0.0, 0.1, 0.2] {
        held.step(&epoch(t, 3)).unwrap();
        scaled.step(&epoch(t, 3)).unwrap();
    }
    let before = |f: &Filtered<Scripted>| f.filter().unwrap().estimate().covariance()[(1, 1)];
    let (h0, s0) = (before(&held), before(&scaled));
    held.step(&epoch(0.5, 2)).unwrap();
    scaled.step(&epoch(0.5, 2)).unwrap();
    let (h1, s1) = (before(&held), before(&scaled));
    // P_vv grows by Q_vv alone in a CV prediction (F leaves the velocity unchanged).
    assert_relative_eq!(h1 - h0, 0.025, max_relative = 1e-9);
    assert_relative_eq!(s1 - s0, 0.3 * 0.025, max_relative = 1e-9);
}

#[test]
fn with_a_linear_observation_the_ukf_is_the_kalman_filter() {
    let script = three_fixes().with(0.3, Out::Fix(2.2, 0.4)).with(0.5, Out::Fix(3.9, -1.0));
    let mut ukf = Filtered::new(script.clone(), TrackerConfig::authors(), MethodId::Cv2xLocaAuthors).unwrap();
    let linear = TrackerConfig::authors().with_filter(FilterKind::Linear);
    let mut kf = Filtered::new(script, linear, MethodId::Cv2xLocaAuthors).unwrap();
    // The epoch at 0.4 s hears two RSUs only: a predict-only step.
    for (t, n) in [(0.0, 3), (0.1, 3), (0.2, 3), (0.3, 3), (0.4, 2), (0.5, 3)] {
        let a = ukf.step(&epoch(t, n)).unwrap();
        let b = kf.step(&epoch(t, n)).unwrap();
        assert_relative_eq!(a.position.x, b.position.x, max_relative = 1e-9);
        assert_relative_eq!(a.position.y, b.position.y, max_relative = 1e-9);
    }
    let (u, k) = (ukf.filter().unwrap().estimate(), kf.filter().unwrap().estimate());
    assert_relative_eq!(u.covariance(), k.covariance(), max_relative = 1e-9);
}
