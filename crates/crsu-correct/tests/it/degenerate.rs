//! Degenerate and hostile inputs: no anchors, one anchor, coincident RSUs, non-finite
//! RSSI, unknown ids, implausible exponents. Each gives a flagged fallback or a
//! counted rejection — never a panic — and the expected values are worked out by hand.

use approx::assert_relative_eq;
use cv2x_crsu_correct::{CalibrationConfig, CalibrationFlags, Calibrator, Error, P0Mode, calibrate};
use cv2x_rss_model::{Beacon, Deployment, EstimateFlags, LogDistance, Position, Rsu, RsuId};

use crate::common::nominal;

fn deployment(points: &[(u32, f64, f64)]) -> Deployment {
    Deployment::new(
        points.iter().map(|&(id, x, y)| Rsu { id: RsuId::from(id), position: Position::new(x, y) }),
        nominal(),
    )
    .unwrap()
}

/// A noise-free beacon from `tx` to `rx` at distance `d` for exponent γ and P0 −40.
fn beacon(rx: u32, tx: u32, d: f64, gamma: f64) -> Beacon {
    Beacon {
        receiver: RsuId::from(rx),
        sender: RsuId::from(tx),
        time_s: 0.0,
        rssi_dbm: -40.0 - 10.0 * gamma * d.log10(),
    }
}

#[test]
fn no_beacons_gives_flagged_nominal_fallbacks_and_apply_changes_nothing() {
    let mut d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0)]);
    let before = d.clone();
    let cal = calibrate(&d, &[]);
    assert_eq!(cal.rsus.len(), 2);
    for e in &cal.rsus {
        assert_eq!(e.flags, CalibrationFlags::NOMINAL_GAMMA);
        assert_relative_eq!(e.gamma, 3.0);
        assert_eq!((e.std_error, e.beacons_used, e.anchors.len()), (None, 0, 0));
        assert_eq!(e.estimate_flags(), EstimateFlags::NOMINAL_GAMMA);
    }
    assert_eq!(cal.beacons.total, 0);
    assert_eq!(cal.fallback_rsus().collect::<Vec<_>>(), vec![RsuId::from(0), RsuId::from(1)]);
    assert_eq!(cal.apply(&mut d), Ok(0));
    assert_eq!(d, before);
}

#[test]
fn one_anchor_and_one_beacon_give_the_exact_gamma_with_a_nominal_sigma_standard_error() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 100.0, 0.0)]);
    let cal = calibrate(&d, &[beacon(0, 1, 100.0, 3.5)]);
    let e = cal.get(RsuId::from(0)).unwrap();
    assert_relative_eq!(e.gamma, 3.5, epsilon = 1e-12);
    assert_eq!(e.flags, CalibrationFlags::NOMINAL_SIGMA_SE);
    // No residual dof: SE = σ_nominal / x = 2 / (10·log10 100) = 0.1.
    assert_relative_eq!(e.std_error.unwrap(), 0.1, epsilon = 1e-12);
    assert_eq!((e.residual_sigma_db, e.link_std_error), (None, None));
    assert_eq!(e.anchors_used(), 1);
}

#[test]
fn one_anchor_heard_twice_has_a_residual_standard_error_but_no_link_one() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 100.0, 0.0)]);
    // y = 40 + 10·γ·2 ± 1 with γ = 3: y = 99 and 101 → γ̂ = 3, residuals ±1, s = √2.
    let mut a = beacon(0, 1, 100.0, 3.0);
    let mut b = a;
    a.rssi_dbm += 1.0;
    b.rssi_dbm -= 1.0;
    let e = calibrate(&d, &[a, b]).rsus[0].clone();
    assert_relative_eq!(e.gamma, 3.0, epsilon = 1e-12);
    assert_relative_eq!(e.residual_sigma_db.unwrap(), 2f64.sqrt(), epsilon = 1e-12);
    assert_relative_eq!(e.std_error.unwrap(), 2f64.sqrt() / (2.0 * 400.0f64).sqrt(), epsilon = 1e-12);
    assert_eq!(e.link_std_error, None);
    assert!(e.flags.is_empty());
}

#[test]
fn coincident_and_self_addressed_beacons_are_skipped_not_divided_by() {
    // RSUs 0 and 1 share a mast; 2 is 50 m away.
    let d = deployment(&[(0, 0.0, 0.0), (1, 0.0, 0.0), (2, 50.0, 0.0)]);
    let beacons = [
        beacon(0, 1, 1.0, 3.0), // coincident: distance 0
        beacon(0, 2, 50.0, 3.0),
        beacon(0, 0, 1.0, 3.0), // to itself
        beacon(1, 0, 1.0, 3.0), // RSU 1's only anchor is coincident
    ];
    let cal = calibrate(&d, &beacons);
    let e0 = cal.get(RsuId::from(0)).unwrap();
    assert_relative_eq!(e0.gamma, 3.0, epsilon = 1e-12);
    assert_eq!((e0.beacons_used, e0.beacons_too_close), (1, 1));
    assert_eq!(e0.anchors.iter().map(|a| a.rsu).collect::<Vec<_>>(), vec![RsuId::from(2)]);
    let e1 = cal.get(RsuId::from(1)).unwrap();
    assert!(e1.is_fallback());
    assert_eq!(e1.beacons_too_close, 1);
    assert_eq!((cal.beacons.too_close, cal.beacons.self_addressed, cal.beacons.used), (2, 1, 1));
}

#[test]
fn anchors_inside_the_minimum_distance_are_skipped() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 4.0, 0.0), (2, 80.0, 0.0)]);
    // The 4 m anchor carries a wrong exponent: were it used, γ̂ would move.
    let cal = calibrate(&d, &[beacon(0, 1, 4.0, 6.0), beacon(0, 2, 80.0, 2.8)]);
    assert_relative_eq!(cal.rsus[0].gamma, 2.8, epsilon = 1e-12);
    let closer = Calibrator::new(CalibrationConfig { min_distance_m: 3.0, ..Default::default() }).unwrap();
    assert!(closer.calibrate(&d, &[beacon(0, 1, 4.0, 6.0), beacon(0, 2, 80.0, 2.8)]).rsus[0].gamma > 2.9);
}

#[test]
fn non_finite_rssi_is_counted_and_the_finite_beacons_still_used() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0), (2, 0.0, 90.0)]);
    let mut bad = [beacon(0, 1, 60.0, 3.0); 3];
    for (b, v) in bad.iter_mut().zip([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]) {
        b.rssi_dbm = v;
    }
    let mut nan_only = beacon(1, 0, 60.0, 3.0);
    nan_only.rssi_dbm = f64::NAN;
    let mut beacons = bad.to_vec();
    beacons.extend([beacon(0, 2, 90.0, 4.1), nan_only]);
    let cal = calibrate(&d, &beacons);
    assert_relative_eq!(cal.rsus[0].gamma, 4.1, epsilon = 1e-12);
    assert_eq!(cal.rsus[0].beacons_non_finite, 3);
    assert!(cal.rsus[1].is_fallback());
    assert_eq!(cal.rsus[1].beacons_non_finite, 1);
    assert_eq!(cal.beacons.non_finite_rssi, 4);
    assert!(cal.rsus.iter().all(|e| e.gamma.is_finite()));
}

#[test]
fn beacons_naming_unknown_rsus_are_counted_and_listed() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0)]);
    let cal = calibrate(&d, &[beacon(0, 7, 60.0, 3.0), beacon(9, 1, 60.0, 3.0), beacon(0, 1, 60.0, 3.3)]);
    assert_eq!(cal.beacons.unknown_rsu, 2);
    assert_eq!(cal.unknown_rsus.iter().copied().collect::<Vec<_>>(), vec![RsuId::from(7), RsuId::from(9)]);
    assert_relative_eq!(cal.rsus[0].gamma, 3.3, epsilon = 1e-12);
    assert!(cal.to_string().contains("unknown RSU ids: 7, 9"));
}

#[test]
fn implausible_exponents_are_clamped_and_flagged() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 100.0, 0.0), (2, 0.0, 100.0)]);
    let cal = calibrate(&d, &[beacon(0, 1, 100.0, 12.0), beacon(1, 0, 100.0, 1.0), beacon(2, 0, 100.0, 5.0)]);
    let (hi, lo, ok) = (&cal.rsus[0], &cal.rsus[1], &cal.rsus[2]);
    assert_relative_eq!(hi.gamma, 8.0);
    assert_relative_eq!(hi.unclamped_gamma.unwrap(), 12.0, epsilon = 1e-12);
    assert_relative_eq!(lo.gamma, 1.5);
    assert!(hi.flags.contains(CalibrationFlags::CLAMPED) && lo.flags.contains(CalibrationFlags::CLAMPED));
    assert!(!ok.flags.contains(CalibrationFlags::CLAMPED));
    assert!(!hi.is_fallback(), "a clamped estimate is still an estimate");
}

#[test]
fn a_joint_fit_with_equidistant_anchors_falls_back_to_the_given_p0() {
    // Four anchors all 60 m away: P0 and γ are not separable.
    let d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0), (2, -60.0, 0.0), (3, 0.0, 60.0), (4, 0.0, -60.0)]);
    let beacons: Vec<Beacon> = (1..=4).map(|l| beacon(0, l, 60.0, 3.6)).collect();
    let joint = Calibrator::new(CalibrationConfig { p0: P0Mode::FitJointly, ..Default::default() }).unwrap();
    let e = joint.calibrate(&d, &beacons).rsus[0].clone();
    assert!(e.flags.contains(CalibrationFlags::P0_FIT_FALLBACK));
    assert!(!e.flags.contains(CalibrationFlags::P0_FITTED));
    assert_relative_eq!(e.gamma, 3.6, epsilon = 1e-12);
    assert_relative_eq!(e.p0_dbm, -40.0);
    assert_eq!(e.p0_std_error, None);
}

#[test]
fn the_joint_spread_threshold_decides_between_fit_and_fallback() {
    // Anchors at 50 and 70 m: sd of log10 d = log10(70/50)/2 = 0.0731 decades.
    let d = deployment(&[(0, 0.0, 0.0), (1, 50.0, 0.0), (2, 0.0, 70.0)]);
    let beacons = [beacon(0, 1, 50.0, 3.0), beacon(0, 2, 70.0, 3.0)];
    let with = |spread| {
        let c = CalibrationConfig { p0: P0Mode::FitJointly, min_log_spread: spread, ..Default::default() };
        Calibrator::new(c).unwrap().calibrate(&d, &beacons).rsus[0].flags
    };
    assert!(with(0.1).contains(CalibrationFlags::P0_FIT_FALLBACK));
    assert!(with(0.07).contains(CalibrationFlags::P0_FITTED));
}

#[test]
fn a_known_per_sender_p0_is_used_for_that_senders_beacons() {
    let mut d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0), (2, 0.0, 200.0)]);
    d.set_path_loss(RsuId::from(1), LogDistance::new(-30.0, 3.0, 1.0, 2.0).unwrap()).unwrap();
    d.set_path_loss(RsuId::from(2), LogDistance::new(-46.0, 3.0, 1.0, 2.0).unwrap()).unwrap();
    let gamma = 3.7;
    let b = |tx, p0: f64, dist: f64| Beacon {
        receiver: RsuId::from(0),
        sender: RsuId::from(tx),
        time_s: 0.0,
        rssi_dbm: p0 - 10.0 * gamma * dist.log10(),
    };
    let e = calibrate(&d, &[b(1, -30.0, 60.0), b(2, -46.0, 200.0)]).rsus[0].clone();
    assert_relative_eq!(e.gamma, gamma, epsilon = 1e-12);
    assert_relative_eq!(e.p0_dbm, -38.0, epsilon = 1e-12); // mean of the senders' P0
}

#[test]
fn too_few_anchors_for_the_configured_minimum_fall_back_and_count_the_unused_beacons() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0)]);
    let c = Calibrator::new(CalibrationConfig { min_anchors: 2, ..Default::default() }).unwrap();
    let cal = c.calibrate(&d, &[beacon(0, 1, 60.0, 3.0), beacon(0, 1, 60.0, 3.1)]);
    assert!(cal.rsus[0].is_fallback());
    assert_eq!((cal.rsus[0].beacons_unused, cal.beacons.unused, cal.beacons.used), (2, 2, 0));
    assert_eq!(cal.rsus[0].anchors.len(), 1);
}

#[test]
fn apply_sets_gamma_and_a_fitted_p0_and_refuses_a_deployment_missing_an_rsu() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 10.0, 0.0), (2, 0.0, 300.0)]);
    // True P0 −33: the joint fit finds it from the 10 m and 300 m anchors.
    let b = |tx, dist: f64| Beacon {
        receiver: RsuId::from(0),
        sender: RsuId::from(tx),
        time_s: 0.0,
        rssi_dbm: -33.0 - 10.0 * 2.7 * dist.log10(),
    };
    let joint = Calibrator::new(CalibrationConfig { p0: P0Mode::FitJointly, ..Default::default() }).unwrap();
    let cal = joint.calibrate(&d, &[b(1, 10.0), b(2, 300.0)]);
    let mut applied = d.clone();
    assert_eq!(cal.apply(&mut applied), Ok(1));
    let m = applied.path_loss(RsuId::from(0));
    assert_relative_eq!(m.exponent(), 2.7, epsilon = 1e-12);
    assert_relative_eq!(m.p0_dbm(), -33.0, epsilon = 1e-9);
    assert_relative_eq!(m.sigma_db(), 2.0);
    assert!(!applied.has_own_path_loss(RsuId::from(1)));

    let mut smaller = deployment(&[(1, 10.0, 0.0), (2, 0.0, 300.0)]);
    let before = smaller.clone();
    assert_eq!(cal.apply(&mut smaller), Err(Error::UnknownRsu(RsuId::from(0))));
    assert_eq!(smaller, before);
}

#[test]
fn estimate_flags_mark_fixes_that_use_a_fallback_or_an_uncalibrated_rsu() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0)]);
    let cal = calibrate(&d, &[beacon(0, 1, 60.0, 3.0)]);
    assert_eq!(cal.estimate_flags([RsuId::from(0)]), EstimateFlags::empty());
    assert_eq!(cal.estimate_flags([RsuId::from(0), RsuId::from(1)]), EstimateFlags::NOMINAL_GAMMA);
    assert_eq!(cal.estimate_flags([RsuId::from(0), RsuId::from(42)]), EstimateFlags::NOMINAL_GAMMA);
}

#[test]
fn the_table_and_the_json_name_the_flags() {
    let d = deployment(&[(0, 0.0, 0.0), (1, 60.0, 0.0)]);
    let cal = calibrate(&d, &[beacon(0, 1, 60.0, 3.0)]);
    let table = cal.to_string();
    assert!(table.contains("nominal_gamma") && table.contains("nominal_sigma_se"), "{table}");
    let json = serde_json::to_value(&cal).unwrap();
    assert_eq!(json["rsus"][1]["flags"], "nominal_gamma");
    assert_eq!(json["rsus"][0]["flags"], "nominal_sigma_se");
    assert_eq!(json["rsus"][1]["std_error"], serde_json::Value::Null);
    assert_eq!(json["config"]["method"], "least_squares");
}

#[test]
fn results_and_calibrators_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<cv2x_crsu_correct::Calibration>();
    check::<Calibrator>();
    check::<Error>();
}
