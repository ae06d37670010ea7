//! The `Filtered` adapter: initialisation, predict-only steps, updates checked against
//! hand-computed Kalman formulas, the `paper` preset's differenced observation, the
//! two-point initialisation, the gate, flags, the coarse fix, errors and reset.

#![allow(non_snake_case)]

use std::collections::BTreeMap;

use approx::assert_relative_eq;
use cv2x_rss_model::{
    Epoch, Estimate, EstimateFlags, LogDistance, MethodId, Observation, Position, PositionEstimator, RsuId, Tracker,
    VehicleId,
};
use cv2x_ukf_track::{
    Coarse, Error, FilterKind, Filtered, InitialCovariance, InitialVelocity, MeasurementNoise, ObservationConfig,
    ProcessNoise, TrackerConfig,
};
use nalgebra::{Matrix2, Matrix4};

/// What the scripted estimator returns at an instant (keyed by milliseconds).
#[derive(Debug, Clone)]
pub(crate) enum Out {
    Fix(f64, f64),
    FixWith(f64, f64, Option<Matrix2<f64>>, EstimateFlags),
}

#[derive(Debug, thiserror::Error)]
#[error("scripted failure")]
pub(crate) struct Failure;

/// An estimator that replays a script; any instant without an entry fails.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scripted(BTreeMap<i64, Out>);

impl Scripted {
    pub(crate) fn with(mut self, t: f64, o: Out) -> Self {
        self.0.insert((t * 1000.0).round() as i64, o);
        self
    }
}

impl PositionEstimator for Scripted {
    type Error = Failure;
    fn method(&self) -> MethodId {
        MethodId::Sdp
    }
    fn estimate(&self, e: &Epoch) -> Result<Estimate, Failure> {
        match self.0.get(&((e.time_s * 1000.0).round() as i64)) {
            Some(Out::Fix(x, y)) => Ok(Estimate::fix(e.time_s, Position::new(*x, *y), MethodId::Sdp)),
            Some(Out::FixWith(x, y, c, f)) => Ok(Estimate {
                time_s: e.time_s,
                position: Position::new(*x, *y),
                covariance: *c,
                method: MethodId::Sdp,
                flags: *f,
            }),
            _ => Err(Failure),
        }
    }
}

/// An epoch at `t` hearing `n` RSUs.
pub(crate) fn epoch(t: f64, n: u32) -> Epoch {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    let observations = (0..n)
        .map(|i| Observation {
            rsu: RsuId::from(i),
            rsu_position: Position::new(60.0 * f64::from(i), 0.0),
            rssi_dbm: -70.0,
            path_loss: model,
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations }
}

/// The DWNA 2×2 block σ²[[Δt⁴/4, Δt³/2], [Δt³/2, Δt²]].
fn dwna(s: f64, dt: f64) -> Matrix2<f64> {
    let s2 = s * s;
    Matrix2::new(s2 * dt.powi(4) / 4.0, s2 * dt.powi(3) / 2.0, s2 * dt.powi(3) / 2.0, s2 * dt * dt)
}

/// One axis of a linear Kalman step, by hand: prior (p, v) with covariance C over Δt,
/// then a position measurement z with variance r. Returns (position, position variance).
fn axis_by_hand(p: f64, v: f64, C: Matrix2<f64>, Q: Matrix2<f64>, dt: f64, z: f64, r: f64) -> (f64, f64) {
    let F = Matrix2::new(1.0, dt, 0.0, 1.0);
    let Pm = F * C * F.transpose() + Q;
    let xm = p + v * dt;
    let k = Pm[(0, 0)] / (Pm[(0, 0)] + r);
    (xm + k * (z - xm), (1.0 - k) * Pm[(0, 0)])
}

#[test]
fn first_fix_initialises_and_later_fixes_update_as_the_kalman_formula_says() {
    let script = Scripted::default().with(0.0, Out::Fix(10.0, 2.0)).with(0.1, Out::Fix(11.0, 2.5));
    for config in [TrackerConfig::cvlc(), TrackerConfig::linear_cv()] {
        let mut tr = Filtered::new(script.clone(), config, MethodId::SdpUkf).unwrap();
        let e0 = tr.step(&epoch(0.0, 3)).unwrap();
        assert_eq!(e0.position, Position::new(10.0, 2.0));
        assert_eq!(e0.flags, EstimateFlags::INITIALISED);
        // cvlc: P0's position block is R = 9 I.
        assert_relative_eq!(e0.covariance.unwrap(), Matrix2::identity() * 9.0, epsilon = 1e-12);
        let e1 = tr.step(&epoch(0.1, 3)).unwrap();
        assert_eq!(e1.flags, EstimateFlags::empty());
        // Per axis: P0 = diag(9, σᵥ²) with σᵥ = 15 (x) and 1 (y); DWNA 0.5 and 1.0; r = 9.
        let (x, pxx) = axis_by_hand(10.0, 0.0, Matrix2::new(9.0, 0.0, 0.0, 225.0), dwna(0.5, 0.1), 0.1, 11.0, 9.0);
        let (y, pyy) = axis_by_hand(2.0, 0.0, Matrix2::new(9.0, 0.0, 0.0, 1.0), dwna(1.0, 0.1), 0.1, 2.5, 9.0);
        assert_relative_eq!(e1.position.x, x, max_relative = 1e-12);
        assert_relative_eq!(e1.position.y, y, max_relative = 1e-12);
        assert_relative_eq!(e1.covariance.unwrap()[(0, 0)], pxx, max_relative = 1e-12);
        assert_relative_eq!(e1.covariance.unwrap()[(1, 1)], pyy, max_relative = 1e-12);
        let u = tr.last_update().unwrap();
        assert!(u.accepted && u.dof == 2 && u.nis > 0.0 && u.log_likelihood.is_finite());
    }
}

#[test]
fn missing_or_failed_fixes_are_flagged_predict_only_steps() {
    let script = Scripted::default().with(0.0, Out::Fix(10.0, 2.0)).with(0.3, Out::Fix(12.0, 2.0));
    let mut tr = Filtered::new(script, TrackerConfig::cvlc(), MethodId::SdpUkf).unwrap();
    tr.step(&epoch(0.0, 3)).unwrap();
    // Two RSUs only: not locatable, the estimator is not even run.
    let e = tr.step(&epoch(0.1, 2)).unwrap();
    assert_eq!(e.flags, EstimateFlags::PREDICT_ONLY);
    assert!(matches!(tr.coarse_outcome(), Coarse::NotLocatable));
    assert!(tr.last_update().is_none());
    // Hand formula of the predicted variance: 9 + Δt²·225 + DWNA.
    assert_relative_eq!(
        e.covariance.unwrap()[(0, 0)],
        9.0 + 0.01 * 225.0 + dwna(0.5, 0.1)[(0, 0)],
        max_relative = 1e-12
    );
    // Locatable, but the estimator fails.
    let e = tr.step(&epoch(0.2, 3)).unwrap();
    assert_eq!(e.flags, EstimateFlags::PREDICT_ONLY);
    assert!(matches!(tr.coarse_outcome(), Coarse::Failed(Failure)));
    // Two DWNA steps of 0.1 s (not one of 0.2 s): P₂ = F P₁ Fᵀ + Q, written out.
    let q = dwna(0.5, 0.1);
    let (p1, c1, v1) = (9.0 + 0.01 * 225.0 + q[(0, 0)], 0.1 * 225.0 + q[(0, 1)], 225.0 + q[(1, 1)]);
    let p2 = p1 + 2.0 * 0.1 * c1 + 0.01 * v1 + q[(0, 0)];
    assert_relative_eq!(e.covariance.unwrap()[(0, 0)], p2, max_relative = 1e-12);
    // A fix again.
    let e = tr.step(&epoch(0.3, 3)).unwrap();
    assert!(!e.flags.contains(EstimateFlags::PREDICT_ONLY));
    assert_eq!(tr.coarse_outcome().fix().unwrap().position, Position::new(12.0, 2.0));
}

#[test]
fn a_track_needs_a_first_fix_and_time_must_not_go_backwards() {
    let script = Scripted::default().with(0.2, Out::Fix(10.0, 2.0));
    let mut tr = Filtered::new(script, TrackerConfig::cvlc(), MethodId::SdpUkf).unwrap();
    assert_eq!(tr.step(&epoch(0.0, 2)), Err(Error::NoFixYet { time_s: 0.0 }));
    assert_eq!(tr.step(&epoch(0.1, 3)), Err(Error::NoFixYet { time_s: 0.1 }));
    assert!(matches!(tr.coarse_outcome(), Coarse::Failed(_)));
    assert!(tr.step(&epoch(0.2, 3)).is_ok());
    assert_eq!(
        tr.step(&epoch(0.15, 3)),
        Err(Error::Model(cv2x_rss_model::Error::TimeReversed { previous_s: 0.2, time_s: 0.15 }))
    );
    assert_eq!(tr.step(&epoch(f64::NAN, 3)), Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "time_s" })));
    // After a reset a new track may start anywhere in time.
    tr.reset();
    assert!(matches!(tr.coarse_outcome(), Coarse::None));
    assert_eq!(tr.step(&epoch(0.0, 2)), Err(Error::NoFixYet { time_s: 0.0 }));
    assert!(tr.filter().is_none());
}

#[test]
fn the_fix_covariance_is_used_when_configured() {
    let cov = Matrix2::new(1.0, 0.0, 0.0, 4.0);
    let c = Some(cov);
    let script = Scripted::default()
        .with(0.0, Out::FixWith(0.0, 0.0, c, EstimateFlags::empty()))
        .with(0.1, Out::FixWith(2.0, 1.0, c, EstimateFlags::empty()))
        .with(0.2, Out::FixWith(2.0, 1.0, None, EstimateFlags::empty()));
    let fallback = Matrix2::identity() * 100.0;
    let config = TrackerConfig {
        observation: ObservationConfig::Position(MeasurementNoise::FromFix { fallback }),
        ..TrackerConfig::linear_cv()
    };
    let mut tr = Filtered::new(script, config, MethodId::SdpUkf).unwrap();
    let e0 = tr.step(&epoch(0.0, 3)).unwrap();
    assert_relative_eq!(e0.covariance.unwrap(), cov, epsilon = 1e-12);
    let e1 = tr.step(&epoch(0.1, 3)).unwrap();
    let (x, _) = axis_by_hand(0.0, 0.0, Matrix2::new(1.0, 0.0, 0.0, 225.0), dwna(0.5, 0.1), 0.1, 2.0, 1.0);
    let (y, _) = axis_by_hand(0.0, 0.0, Matrix2::new(4.0, 0.0, 0.0, 1.0), dwna(1.0, 0.1), 0.1, 1.0, 4.0);
    assert_relative_eq!(e1.position.x, x, max_relative = 1e-12);
    assert_relative_eq!(e1.position.y, y, max_relative = 1e-12);
    // Without a covariance the fallback R = 100 I applies. The axes stay decoupled, so
    // per axis x⁺ = x⁻ + P⁻/(P⁻ + 100)·(z − x⁻), with x⁻, P⁻ from a copy of the filter.
    let mut copy = tr.filter().unwrap().clone();
    cv2x_ukf_track::Filter::predict_to(&mut copy, 0.2).unwrap();
    let prior = *cv2x_ukf_track::Filter::estimate(&copy);
    let e2 = tr.step(&epoch(0.2, 3)).unwrap();
    for (i, s, z) in [(0, 0, 2.0), (1, 2, 1.0)] {
        let (xm, pm) = (prior.state()[s], prior.covariance()[(s, s)]);
        assert_relative_eq!(e2.position[i], xm + pm / (pm + 100.0) * (z - xm), max_relative = 1e-12);
    }
}

#[test]
fn the_paper_preset_observes_differenced_velocities() {
    let script = Scripted::default().with(0.0, Out::Fix(10.0, 2.0)).with(0.1, Out::Fix(10.8, 2.1));
    let mut tr = Filtered::new(script, TrackerConfig::paper(), MethodId::Cv2xLoca).unwrap();
    let e0 = tr.step(&epoch(0.0, 3)).unwrap();
    // Z0 position block.
    assert_relative_eq!(e0.covariance.unwrap(), Matrix2::new(0.25, 0.0, 0.0, 0.2), epsilon = 1e-15);
    tr.step(&epoch(0.1, 3)).unwrap();
    assert_eq!(tr.last_update().unwrap().dof, 4);
    // By hand, per axis (kalman_axis): P⁻ = F Z0 Fᵀ + I (Q = I per 0.1 s), H = I,
    // R diagonal, x⁺ = x⁻ + P⁻ (P⁻ + R)⁻¹ (z − x⁻), z = (fix, difference quotient).
    let f = tr.filter().unwrap();
    let s = cv2x_ukf_track::Filter::estimate(f);
    // x axis: prior mean (10, 0), z = (10.8, 8.0).
    let x_axis = kalman_axis(10.0, 0.25, 0.4, [10.8, 8.0], [2.2, 1.2]);
    let y_axis = kalman_axis(2.0, 0.2, 0.01, [2.1, 1.0], [0.9, 0.5]);
    assert_relative_eq!(s.state()[0], x_axis[0], max_relative = 1e-12);
    assert_relative_eq!(s.state()[1], x_axis[1], max_relative = 1e-12);
    assert_relative_eq!(s.state()[2], y_axis[0], max_relative = 1e-12);
    assert_relative_eq!(s.state()[3], y_axis[1], max_relative = 1e-12);
}

/// One axis of the paper preset's first update, by hand (explicit 2×2 inverse): prior
/// mean (p, 0) with covariance diag(cp, cv), Δt = 0.1 s, Q = I, H = I, R = diag(r).
fn kalman_axis(p: f64, cp: f64, cv: f64, z: [f64; 2], r: [f64; 2]) -> [f64; 2] {
    let dt = 0.1;
    // P⁻ = F diag(cp, cv) Fᵀ + I.
    let (a, b, d) = (cp + dt * dt * cv + 1.0, dt * cv, cv + 1.0);
    let (sa, sb, sd) = (a + r[0], b, d + r[1]);
    let det = sa * sd - sb * sb;
    // K = P⁻ S⁻¹ with S⁻¹ = [[sd, −sb], [−sb, sa]] / det.
    let k = [[(a * sd - b * sb) / det, (-a * sb + b * sa) / det], [(b * sd - d * sb) / det, (-b * sb + d * sa) / det]];
    let y = [z[0] - p, z[1] - 0.0];
    [p + k[0][0] * y[0] + k[0][1] * y[1], k[1][0] * y[0] + k[1][1] * y[1]]
}

#[test]
fn two_point_initialisation_uses_the_difference_quotient() {
    let script = Scripted::default().with(0.0, Out::Fix(10.0, 2.0)).with(0.2, Out::Fix(11.0, 1.8));
    let mut config = TrackerConfig::linear_cv();
    config.initialisation.velocity = InitialVelocity::TwoPoint;
    let mut tr = Filtered::new(script, config, MethodId::SdpUkf).unwrap();
    tr.step(&epoch(0.0, 3)).unwrap();
    tr.step(&epoch(0.1, 2)).unwrap();
    let e = tr.step(&epoch(0.2, 3)).unwrap();
    assert_eq!(e.flags, EstimateFlags::INITIALISED);
    let s = cv2x_ukf_track::Filter::estimate(tr.filter().unwrap());
    assert_relative_eq!(s.state()[0], 11.0);
    assert_relative_eq!(s.state()[1], 5.0, max_relative = 1e-12);
    assert_relative_eq!(s.state()[3], -1.0, max_relative = 1e-12);
    // R = 9: P_pp = 9, P_pv = 9/0.2 = 45, P_vv = 18/0.04 = 450.
    let P = s.covariance();
    assert_relative_eq!(P[(0, 0)], 9.0);
    assert_relative_eq!(P[(0, 1)], 45.0, max_relative = 1e-12);
    assert_relative_eq!(P[(1, 1)], 450.0, max_relative = 1e-12);
    assert_relative_eq!(P[(2, 3)], 45.0, max_relative = 1e-12);
    assert_relative_eq!(P[(0, 2)], 0.0);
}

#[test]
fn an_outlier_fix_is_gated_and_flagged() {
    let script = Scripted::default()
        .with(0.0, Out::Fix(10.0, 2.0))
        .with(0.1, Out::Fix(10.5, 2.0))
        // 240 m off, yet within the plausibility margin of the RSUs (x = 0 to 120 m):
        // the gate, not the plausibility check, rejects it.
        .with(0.2, Out::Fix(250.0, 2.0));
    let mut tr = Filtered::new(script.clone(), TrackerConfig::cvlc().with_gate(0.999), MethodId::SdpUkf).unwrap();
    tr.step(&epoch(0.0, 3)).unwrap();
    assert!(tr.step(&epoch(0.1, 3)).unwrap().flags.is_empty());
    let before = *cv2x_ukf_track::Filter::estimate(tr.filter().unwrap());
    let e = tr.step(&epoch(0.2, 3)).unwrap();
    assert_eq!(e.flags, EstimateFlags::GATED | EstimateFlags::PREDICT_ONLY);
    assert!(!tr.last_update().unwrap().accepted);
    // The position is the prediction x + vₓΔt.
    assert_relative_eq!(e.position.x, before.state()[0] + 0.1 * before.state()[1], max_relative = 1e-12);
    // The raw fix is still reported.
    assert_eq!(tr.coarse_outcome().fix().unwrap().position, Position::new(250.0, 2.0));
    // Without a gate (the default) the outlier is applied.
    let mut open = Filtered::new(script, TrackerConfig::cvlc(), MethodId::SdpUkf).unwrap();
    for t in [0.0, 0.1] {
        open.step(&epoch(t, 3)).unwrap();
    }
    assert!(open.step(&epoch(0.2, 3)).unwrap().position.x > 50.0);
}

#[test]
fn fix_flags_are_carried_and_the_method_name_is_configurable() {
    let flags = EstimateFlags::NOMINAL_GAMMA | EstimateFlags::ALMOST_SOLVED | EstimateFlags::PREDICT_ONLY;
    let script = Scripted::default()
        .with(0.0, Out::FixWith(0.0, 0.0, None, flags))
        .with(0.1, Out::FixWith(f64::NAN, 0.0, None, EstimateFlags::empty()));
    let mut tr = Filtered::new(script, TrackerConfig::cvlc(), MethodId::SdpMlKf).unwrap();
    assert_eq!(tr.method(), MethodId::SdpMlKf);
    let e = tr.step(&epoch(0.0, 3)).unwrap();
    assert_eq!(e.method, MethodId::SdpMlKf);
    // The fix's own PREDICT_ONLY is not the tracker's: it is dropped.
    assert_eq!(e.flags, EstimateFlags::INITIALISED | EstimateFlags::NOMINAL_GAMMA | EstimateFlags::ALMOST_SOLVED);
    assert_eq!(tr.coarse_outcome().fix().unwrap().flags, flags);
    // A NaN fix is unusable: predict-only, reported as such.
    let e = tr.step(&epoch(0.1, 3)).unwrap();
    assert_eq!(e.flags, EstimateFlags::PREDICT_ONLY);
    assert!(matches!(tr.coarse_outcome(), Coarse::Unusable(_)));
    assert!(e.position.x.is_finite());
}

#[test]
fn invalid_configurations_name_the_parameter() {
    let bad_r = TrackerConfig {
        observation: ObservationConfig::Position(MeasurementNoise::Fixed(Matrix2::new(1.0, 2.0, 2.0, 1.0))),
        ..TrackerConfig::cvlc()
    };
    assert!(matches!(
        Filtered::new(Scripted::default(), bad_r, MethodId::SdpUkf),
        Err(Error::NotPositiveDefinite { name: "R", .. })
    ));
    let mut bad_v = TrackerConfig::cvlc();
    bad_v.initialisation.covariance = InitialCovariance::FromFix { sigma_vx: -1.0, sigma_vy: 1.0 };
    assert!(matches!(
        bad_v.validate(),
        Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "sigma_vx", .. }))
    ));
    assert!(matches!(
        TrackerConfig::cvlc().with_gate(1.5).validate(),
        Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "p", .. }))
    ));
    let bad_q = TrackerConfig {
        process_noise: ProcessNoise::Dwna { sigma_long: f64::NAN, sigma_lat: 1.0 },
        ..TrackerConfig::cvlc()
    };
    assert_eq!(bad_q.validate(), Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "sigma_long" })));
    let bad_p0 = TrackerConfig {
        initialisation: cv2x_ukf_track::Initialisation {
            velocity: InitialVelocity::Zero,
            covariance: InitialCovariance::Fixed(-Matrix4::identity()),
        },
        ..TrackerConfig::paper()
    };
    assert!(matches!(bad_p0.validate(), Err(Error::NotPositiveDefinite { name: "P0", .. })));
    // The presets themselves are valid, and the linear preset differs only in the filter.
    for c in [TrackerConfig::paper(), TrackerConfig::cvlc(), TrackerConfig::linear_cv(), TrackerConfig::default()] {
        c.validate().unwrap();
    }
    assert_eq!(TrackerConfig::linear_cv().with_filter(TrackerConfig::cvlc().filter), TrackerConfig::cvlc());
    assert_eq!(TrackerConfig::linear_cv().filter, FilterKind::Linear);
}

#[test]
fn trackers_and_filters_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Filtered<Scripted>>();
    check::<cv2x_ukf_track::Ukf<cv2x_ukf_track::Cvlc>>();
    check::<cv2x_ukf_track::KalmanFilter<cv2x_ukf_track::Cvlc>>();
    check::<TrackerConfig>();
    check::<Error>();
}
