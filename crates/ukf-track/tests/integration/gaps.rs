//! Issue 11 for `Filtered`: time gaps restart the track, predict-only output ends at the
//! horizon, a covariance that stops being positive definite never reaches the output,
//! implausible fixes are treated as missing, and the `paper` preset's gate keeps good
//! fixes.

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, MethodId, Position, PositionEstimator, Tracker};
use cv2x_ukf_track::{Coarse, Error, Filtered, TrackerConfig};
use rand_chacha::ChaCha8Rng;

use crate::common::{gauss, rng};
use crate::tracker::epoch;

/// An estimator reporting `path(t)` plus a deterministic ±`wiggle` m pattern.
#[derive(Debug, Clone, Copy)]
struct Path {
    path: fn(f64) -> Position,
    wiggle: f64,
}

impl PositionEstimator for Path {
    type Error = std::convert::Infallible;
    fn method(&self) -> MethodId {
        MethodId::Sdp
    }
    fn estimate(&self, e: &Epoch) -> Result<Estimate, Self::Error> {
        let k = (e.time_s * 10.0).round() as i64;
        let w = if k % 2 == 0 { self.wiggle } else { -self.wiggle };
        let p = (self.path)(e.time_s);
        Ok(Estimate::fix(e.time_s, Position::new(p.x + w, p.y - w), MethodId::Sdp))
    }
}

/// Before the gap: 7 m/s along the road from x = 10 m; after it (t ≥ 10¹² s): back from
/// x = 100 m at 7 m/s, a lane over. Both near the RSUs of [`epoch`] (x = 0, 60, 120).
fn two_drives(t: f64) -> Position {
    const AFTER: f64 = 1e12;
    if t < AFTER { Position::new(10.0 + 7.0 * t, 2.0) } else { Position::new(100.0 - 7.0 * (t - AFTER), 5.5) }
}

fn presets() -> [(&'static str, TrackerConfig); 4] {
    [
        ("paper", TrackerConfig::paper()),
        ("cvlc", TrackerConfig::cvlc()),
        ("linear_cv", TrackerConfig::linear_cv()),
        ("authors", TrackerConfig::authors()),
    ]
}

/// A reported covariance is finite and positive definite.
fn assert_pd(name: &str, e: &Estimate) {
    let c = e.covariance.expect("a tracker reports a covariance");
    let det = c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)];
    assert!(c.iter().all(|v| v.is_finite()) && c[(0, 0)] > 0.0 && det > 0.0, "{name} at {}: {c}", e.time_s);
}

#[test]
fn a_1e12_second_gap_restarts_the_track_from_the_next_fix() {
    for (name, config) in presets() {
        let mut tr = Filtered::new(Path { path: two_drives, wiggle: 0.2 }, config, MethodId::SdpUkf).unwrap();
        for k in 0..50 {
            tr.step(&epoch(0.1 * f64::from(k), 3)).unwrap();
        }
        for k in 0..20 {
            let t = 1e12 + 0.1 * f64::from(k);
            let e = tr.step(&epoch(t, 3)).unwrap();
            if k == 0 {
                assert!(
                    e.flags.contains(EstimateFlags::RESTARTED | EstimateFlags::INITIALISED),
                    "{name}: {:?}",
                    e.flags
                );
            } else {
                assert!(!e.flags.contains(EstimateFlags::RESTARTED), "{name} step {k}: {:?}", e.flags);
            }
            assert_pd(name, &e);
            let err = nalgebra::distance(&e.position, &two_drives(t));
            assert!(err < 10.0, "{name} step {k}: {} is {err} m from the truth", e.position);
            let c = e.covariance.unwrap();
            assert!(c[(0, 0)] < 100.0 && c[(1, 1)] < 100.0, "{name} step {k}: {c}");
        }
    }
}

#[test]
fn without_a_gap_limit_a_covariance_that_is_not_positive_definite_is_never_reported() {
    // max_gap_s = ∞ predicts across 10¹² s: whatever the arithmetic gives, a covariance
    // that is not positive definite resets the track (restart from the fix), and every
    // reported covariance is positive definite.
    for (name, config) in presets() {
        let config = config.with_gaps(f64::INFINITY, f64::INFINITY);
        let mut tr = Filtered::new(Path { path: two_drives, wiggle: 0.2 }, config, MethodId::SdpUkf).unwrap();
        for k in 0..50 {
            tr.step(&epoch(0.1 * f64::from(k), 3)).unwrap();
        }
        for k in 0..20 {
            let t = 1e12 + 0.1 * f64::from(k);
            match tr.step(&epoch(t, 3)) {
                Ok(e) => assert_pd(name, &e),
                Err(e) => panic!("{name} step {k}: {e} (the track must recover)"),
            }
        }
        let last = tr.step(&epoch(1e12 + 2.0, 3)).unwrap();
        let err = nalgebra::distance(&last.position, &two_drives(1e12 + 2.0));
        assert!(err < 10.0, "{name}: {err} m after the gap");
    }
}

#[test]
fn predict_only_output_ends_at_the_horizon_and_the_track_restarts_after_the_gap_limit() {
    // 89 m/s along the road (the drift case), fixes for 3 s, then 12 s of epochs
    // with two RSUs (no fix), then fixes again.
    fn fast(t: f64) -> Position {
        Position::new(-60.0 + 89.0 * (t % 3.0), 2.0)
    }
    for (name, config) in presets() {
        let (horizon, gap) = (config.predict_horizon_s, config.max_gap_s);
        assert_eq!((horizon, gap), (2.0, 3.0), "{name}: documented defaults");
        let mut tr = Filtered::new(Path { path: fast, wiggle: 0.5 }, config, MethodId::SdpUkf).unwrap();
        for k in 0..30 {
            tr.step(&epoch(0.1 * f64::from(k), 3)).unwrap();
        }
        let last_fix = 2.9;
        for k in 30..150 {
            let t = 0.1 * f64::from(k);
            match tr.step(&epoch(t, 2)) {
                Ok(e) => {
                    assert!(
                        t - last_fix <= horizon + 1e-9,
                        "{name}: a prediction {} s after the last fix",
                        t - last_fix
                    );
                    assert!(e.flags.contains(EstimateFlags::PREDICT_ONLY));
                }
                Err(Error::PredictionHorizon { since_fix_s, horizon_s, .. }) => {
                    assert!(
                        since_fix_s > horizon && since_fix_s <= gap + 1e-9 && (horizon_s - horizon).abs() < 1e-12,
                        "{name} {t}"
                    );
                }
                Err(Error::NoFixYet { .. }) => assert!(t - last_fix > gap, "{name}: dropped at {t}"),
                Err(e) => panic!("{name}: {e}"),
            }
        }
        let e = tr.step(&epoch(15.0, 3)).unwrap();
        assert!(e.flags.contains(EstimateFlags::RESTARTED | EstimateFlags::INITIALISED), "{name}: {:?}", e.flags);
        assert!(nalgebra::distance(&e.position, &fast(15.0)) < 2.0, "{name}");
    }
}

#[test]
fn a_fix_within_the_gap_limit_updates_the_predicted_track() {
    // 2.5 s without a fix: longer than the horizon, shorter than the gap limit. The
    // track is kept (no restart) and updated by the next fix.
    fn slow(t: f64) -> Position {
        Position::new(10.0 + 7.0 * t, 2.0)
    }
    let mut tr = Filtered::new(Path { path: slow, wiggle: 0.5 }, TrackerConfig::cvlc(), MethodId::SdpUkf).unwrap();
    for k in 0..30 {
        tr.step(&epoch(0.1 * f64::from(k), 3)).unwrap();
    }
    assert!(matches!(tr.step(&epoch(5.2, 2)), Err(Error::PredictionHorizon { .. })));
    let e = tr.step(&epoch(5.4, 3)).unwrap();
    assert_eq!(e.flags, EstimateFlags::empty());
    assert!(nalgebra::distance(&e.position, &slow(5.4)) < 2.0);
}

/// A drive with one absurd fix: the LLS output (−5360.7, 10637.3) at t = 1 s.
#[derive(Debug, Clone, Copy)]
struct WithOutlier;

impl PositionEstimator for WithOutlier {
    type Error = std::convert::Infallible;
    fn method(&self) -> MethodId {
        MethodId::Lls
    }
    fn estimate(&self, e: &Epoch) -> Result<Estimate, Self::Error> {
        let p = if (e.time_s - 1.0).abs() < 1e-9 || e.time_s < 0.05 {
            Position::new(-5360.7, 10637.3)
        } else {
            Position::new(10.0 + 7.0 * e.time_s, 2.0)
        };
        Ok(Estimate::fix(e.time_s, p, MethodId::Lls))
    }
}

#[test]
fn an_implausible_fix_is_not_used_to_start_or_update_the_track() {
    for (name, config) in presets() {
        let mut tr = Filtered::new(WithOutlier, config.clone(), MethodId::SdpUkf).unwrap();
        // The first fix is the absurd one: no track yet.
        assert!(matches!(tr.step(&epoch(0.0, 3)), Err(Error::NoFixYet { .. })), "{name}");
        match tr.coarse_outcome() {
            Coarse::Unusable(e) => assert!(e.flags.contains(EstimateFlags::IMPLAUSIBLE)),
            other => panic!("{name}: {other:?}"),
        }
        assert!(tr.last_coarse().is_some_and(|c| c.flags.contains(EstimateFlags::IMPLAUSIBLE)));
        for k in 1..=20 {
            let t = 0.1 * f64::from(k);
            let e = tr.step(&epoch(t, 3)).unwrap();
            let truth = Position::new(10.0 + 7.0 * t, 2.0);
            if k == 10 {
                assert!(e.flags.contains(EstimateFlags::PREDICT_ONLY), "{name}: {:?}", e.flags);
            }
            assert!(nalgebra::distance(&e.position, &truth) < 5.0, "{name} at {t}: {}", e.position);
        }
        // Switched off, the check lets the absurd fix start the track.
        let mut tr = Filtered::new(WithOutlier, config.with_plausibility(None), MethodId::SdpUkf).unwrap();
        let e = tr.step(&epoch(0.0, 3)).unwrap();
        assert!(e.position.x < -5000.0, "{name}");
    }
}

#[test]
fn gap_settings_are_validated() {
    for (field, config) in [
        ("max_gap_s", TrackerConfig::cvlc().with_gaps(0.0, 2.0)),
        ("max_gap_s", TrackerConfig::cvlc().with_gaps(f64::NAN, 2.0)),
        ("predict_horizon_s", TrackerConfig::cvlc().with_gaps(3.0, -1.0)),
    ] {
        match config.validate() {
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name, .. })) => assert_eq!(name, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    assert!(TrackerConfig::cvlc().with_gaps(f64::INFINITY, f64::INFINITY).validate().is_ok());
    let bad = cv2x_rss_model::Plausibility { max_range_m: 0.0, ..Default::default() };
    assert!(TrackerConfig::cvlc().with_plausibility(Some(bad)).validate().is_err());
}

/// Fixes with independent N(0, σ²) errors per axis around a 25 km/h drive.
#[derive(Debug, Clone)]
struct Noisy {
    errors: Vec<(f64, f64)>,
}

impl Noisy {
    fn new(n: usize, sigma: f64, r: &mut ChaCha8Rng) -> Self {
        Noisy { errors: (0..n).map(|_| (sigma * gauss(r), sigma * gauss(r))).collect() }
    }
}

impl PositionEstimator for Noisy {
    type Error = std::convert::Infallible;
    fn method(&self) -> MethodId {
        MethodId::Sdp
    }
    fn estimate(&self, e: &Epoch) -> Result<Estimate, Self::Error> {
        let k = (e.time_s * 10.0).round() as usize;
        let (ex, ey) = self.errors[k];
        Ok(Estimate::fix(e.time_s, Position::new(5.0 + 25.0 / 3.6 * e.time_s + ex, 2.0 + ey), MethodId::Sdp))
    }
}

#[test]
fn the_paper_preset_with_a_0999_gate_keeps_good_fixes() {
    // Fixes with σ = 1 m per axis, within the paper's R position entries (2.2, 0.9 m²):
    // a 0.999 gate must keep nearly all of them. A 4-dof gate on the differenced
    // velocities (noise √2·1 m/0.1 s ≈ 14 m/s against R's 1.1 m/s) rejected most.
    let mut r = rng(11, 0);
    let n = 300;
    let config = TrackerConfig::paper().with_gate(0.999);
    let mut tr = Filtered::new(Noisy::new(n, 1.0, &mut r), config, MethodId::Cv2xLoca).unwrap();
    let mut gated = 0;
    for k in 0..n {
        let e = tr.step(&epoch(0.1 * k as f64, 3)).unwrap();
        if e.flags.contains(EstimateFlags::GATED) {
            gated += 1;
        }
    }
    assert!(gated <= n / 50, "{gated} of {n} good fixes gated");
    // An outlier 60 m off across the road is still rejected.
    let mut tr = Filtered::new(WithJump, TrackerConfig::paper().with_gate(0.999), MethodId::Cv2xLoca).unwrap();
    for k in 0..=30 {
        let e = tr.step(&epoch(0.1 * f64::from(k), 3)).unwrap();
        assert_eq!(k == 30, e.flags.contains(EstimateFlags::GATED), "step {k}: {:?}", e.flags);
    }
}

/// A clean drive whose fix at t = 3 s jumps 60 m across the road.
#[derive(Debug, Clone, Copy)]
struct WithJump;

impl PositionEstimator for WithJump {
    type Error = std::convert::Infallible;
    fn method(&self) -> MethodId {
        MethodId::Sdp
    }
    fn estimate(&self, e: &Epoch) -> Result<Estimate, Self::Error> {
        let y = if (e.time_s - 3.0).abs() < 1e-9 { 62.0 } else { 2.0 };
        Ok(Estimate::fix(e.time_s, Position::new(10.0 + 7.0 * e.time_s, y), MethodId::Sdp))
    }
}
