//! Property tests: exact recovery from noise-free beacons for any geometry, invariance
//! to beacon order, and complete accounting of every beacon.

use std::collections::BTreeMap;

use cv2x_crsu_correct::{CalibrationConfig, CalibrationFlags, Calibrator, FitMethod, P0Mode};
use cv2x_rss_model::{Beacon, Deployment, LogDistance, Position, Rsu, RsuId};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// 3–8 RSUs anywhere in a 1 km square, each with a true γ in the plausible range.
fn world() -> impl Strategy<Value = (Vec<(f64, f64, f64)>, f64)> {
    (prop::collection::vec((-500.0f64..500.0, -500.0f64..500.0, 1.6f64..7.9), 3..8), -60.0f64..-20.0)
}

fn deployment(rsus: &[(f64, f64, f64)]) -> Deployment {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    Deployment::new(
        rsus.iter().enumerate().map(|(i, &(x, y, _))| Rsu { id: RsuId::from(i as u32), position: Position::new(x, y) }),
        model,
    )
    .unwrap()
}

/// Noise-free beacons between every ordered pair, `copies` of each, P0 `p0`.
fn exact_beacons(rsus: &[(f64, f64, f64)], p0: f64, copies: usize) -> Vec<Beacon> {
    let mut out = Vec::new();
    for (i, a) in rsus.iter().enumerate() {
        for (l, b) in rsus.iter().enumerate() {
            let d = (a.0 - b.0).hypot(a.1 - b.1);
            if i != l {
                for _ in 0..copies {
                    out.push(Beacon {
                        receiver: RsuId::from(i as u32),
                        sender: RsuId::from(l as u32),
                        time_s: 0.0,
                        rssi_dbm: p0 - 10.0 * a.2 * d.max(1.0).log10(),
                    });
                }
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn noise_free_beacons_recover_every_gamma_exactly_for_any_geometry(
        (rsus, _) in world(),
        copies in 1usize..4,
    ) {
        let d = deployment(&rsus);
        let beacons = exact_beacons(&rsus, -40.0, copies);
        for method in [FitMethod::LeastSquares, FitMethod::PaperAverage] {
            let cal = Calibrator::new(CalibrationConfig { method, ..Default::default() }).unwrap().calibrate(&d, &beacons);
            for e in &cal.rsus {
                let truth = rsus[e.rsu.as_number().unwrap() as usize].2;
                if e.is_fallback() {
                    // Only when every other RSU is within the 5 m minimum distance.
                    prop_assert!(e.beacons_too_close == copies * (rsus.len() - 1));
                } else {
                    prop_assert!((e.gamma - truth).abs() <= 1e-9 * truth, "{method:?}: {} vs {truth}", e.gamma);
                    prop_assert_eq!(e.beacons_trimmed, 0);
                }
            }
        }
    }

    #[test]
    fn noise_free_beacons_recover_p0_and_gamma_jointly_when_distances_vary(
        (rsus, p0) in world(),
    ) {
        let d = deployment(&rsus);
        let beacons = exact_beacons(&rsus, p0, 1);
        let c = CalibrationConfig { p0: P0Mode::FitJointly, ..Default::default() };
        let cal = Calibrator::new(c).unwrap().calibrate(&d, &beacons);
        for e in cal.rsus.iter().filter(|e| e.flags.contains(CalibrationFlags::P0_FITTED)) {
            let truth = rsus[e.rsu.as_number().unwrap() as usize].2;
            // The spread condition (≥ 0.1 decade) bounds the conditioning of the fit.
            prop_assert!((e.gamma - truth).abs() <= 1e-8 * truth, "{} vs {truth}", e.gamma);
            prop_assert!((e.p0_dbm - p0).abs() <= 1e-7, "{} vs {p0}", e.p0_dbm);
        }
    }

    #[test]
    fn the_result_does_not_depend_on_beacon_order(
        (rsus, _) in world(),
        seed in any::<u64>(),
        joint in any::<bool>(),
    ) {
        let d = deployment(&rsus);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = rand_distr::Normal::new(0.0, 2.0).unwrap();
        let mut beacons = exact_beacons(&rsus, -40.0, 3);
        for (k, b) in beacons.iter_mut().enumerate() {
            b.rssi_dbm += rand_distr::Distribution::sample(&noise, &mut rng);
            b.time_s = k as f64;
            if k % 17 == 0 {
                b.rssi_dbm = f64::NAN;
            }
        }
        let p0 = if joint { P0Mode::FitJointly } else { P0Mode::Given };
        let calibrator = Calibrator::new(CalibrationConfig { p0, ..Default::default() }).unwrap();
        let reference = calibrator.calibrate(&d, &beacons);
        beacons.shuffle(&mut rng);
        // Bit-identical, not merely close: the crate sorts before summing.
        prop_assert_eq!(calibrator.calibrate(&d, &beacons), reference);
    }

    #[test]
    fn every_beacon_is_accounted_for_and_every_output_is_finite(
        (rsus, _) in world(),
        raw in prop::collection::vec((0u32..10, 0u32..10, prop_oneof![
            -120.0f64..-20.0,
            Just(f64::NAN),
            Just(f64::INFINITY),
            -1e6f64..1e6,
        ]), 0..200),
    ) {
        let d = deployment(&rsus);
        let beacons: Vec<Beacon> = raw
            .iter()
            .map(|&(r, s, p)| Beacon { receiver: RsuId::from(r), sender: RsuId::from(s), time_s: 0.0, rssi_dbm: p })
            .collect();
        for method in [FitMethod::LeastSquares, FitMethod::PaperAverage] {
            let cal = Calibrator::new(CalibrationConfig { method, ..Default::default() }).unwrap().calibrate(&d, &beacons);
            let b = cal.beacons;
            prop_assert_eq!(b.total, beacons.len());
            prop_assert_eq!(
                b.total,
                b.used + b.trimmed + b.too_close + b.non_finite_rssi + b.self_addressed + b.unknown_rsu + b.unused
            );
            let mut per_rsu: BTreeMap<RsuId, usize> = BTreeMap::new();
            for e in &cal.rsus {
                prop_assert!(e.gamma.is_finite() && e.gamma >= 1.5 && e.gamma <= 8.0 || e.is_fallback());
                prop_assert!(e.std_error.is_none_or(|s| s.is_finite() && s >= 0.0));
                prop_assert!(e.link_std_error.is_none_or(|s| s.is_finite() && s >= 0.0));
                prop_assert!(e.p0_dbm.is_finite());
                let anchors: usize = e.anchors.iter().map(|a| a.beacons_used + a.beacons_trimmed).sum();
                prop_assert_eq!(anchors, e.beacons_used + e.beacons_trimmed);
                per_rsu.insert(e.rsu, e.beacons_used + e.beacons_trimmed + e.beacons_too_close + e.beacons_non_finite + e.beacons_unused);
            }
            prop_assert_eq!(per_rsu.values().sum::<usize>(), b.total - b.self_addressed - b.unknown_rsu);
        }
    }
}
