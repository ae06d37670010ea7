//! `Localizer::with_fix_test`: the switch reaches CV2X-LOCA-RSS's tracker (its prepared
//! settings carry it), leaves a drive on which no track lags alone, and every other
//! method refuses it rather than ignore it.

mod common;

use std::sync::Arc;

use cv2x_loca::model::{Localization, MethodId};
use cv2x_loca::{Divergence, Error, Localizer, MethodContext, PreparedKind};
use cv2x_scenario::{Scenario, Simulation, simulate};

fn simulation() -> Simulation {
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap();
    simulate(&scenario, 11).unwrap()
}

fn track(sim: &Simulation, test: Option<Divergence>) -> Localization {
    let context = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default());
    let localizer = Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_fix_test(test).unwrap();
    let prepared = localizer.prepare(&context).unwrap();
    match prepared.kind() {
        PreparedKind::RawRss { config, .. } => assert_eq!(config.fix_divergence, test),
        other => panic!("CV2X-LOCA-RSS prepared as {other:?}"),
    }
    prepared.localize(&sim.snapshots).unwrap()
}

#[test]
fn the_fix_test_reaches_the_tracker_and_leaves_a_good_track_alone() {
    let sim = simulation();
    // Without an on-board offset the track follows the fixes: the test never fires
    // (docs/tracker.md: 0 restarts in every Table III case), so the track is the same.
    let default = track(&sim, None);
    let tested = track(&sim, Some(Divergence::default()));
    assert!(!default.points.is_empty());
    assert_eq!(tested, default);
}

#[test]
fn every_other_method_refuses_the_fix_test() {
    common::only_the_raw_rss_methods_accept(
        "--fix-test",
        |l, on| l.with_fix_test(on.then(Divergence::default)),
        |e| match e {
            Error::FixTestNotSupported(m) => Some(*m),
            _ => None,
        },
    );
    // Invalid settings are refused before any run, by name.
    let bad = Divergence { probability: 1.5, duration_s: 1.0 };
    let err = Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_fix_test(Some(bad)).err();
    assert!(err.is_some_and(|e| e.to_string().contains("fix_divergence.probability")));
}
