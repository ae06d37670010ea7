//! `Localizer::with_mirror_hypothesis`: the switch reaches CV2X-LOCA-RSS's tracker (its
//! prepared settings carry it and the track on a simulated no-road drive changes), is
//! the same on every run, and every other method refuses it rather than ignore it.

mod common;

use std::sync::Arc;

use cv2x_loca::model::{Localization, MethodId};
use cv2x_loca::{Error, Localizer, MethodContext, MirrorEstimate, MirrorHypothesis, PreparedKind, Road};
use cv2x_scenario::{Scenario, Simulation, simulate};

fn simulation() -> Simulation {
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap();
    simulate(&scenario, 11).unwrap()
}

fn context(sim: &Simulation) -> MethodContext {
    MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default())
}

fn track(sim: &Simulation, mirror: Option<MirrorHypothesis>) -> Localization {
    let localizer = Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_mirror_hypothesis(mirror).unwrap();
    let prepared = localizer.prepare(&context(sim)).unwrap();
    // The prepared tracker settings carry the switch as given.
    match prepared.kind() {
        PreparedKind::RawRss { config, .. } => assert_eq!(config.mirror, mirror),
        other => panic!("CV2X-LOCA-RSS prepared as {other:?}"),
    }
    prepared.localize(&sim.snapshots).unwrap()
}

#[test]
fn the_mirror_hypothesis_reaches_the_tracker_and_changes_the_no_road_track() {
    let sim = simulation();
    let default = track(&sim, None);
    let mixture = MirrorHypothesis::default();
    let heavier = MirrorHypothesis { estimate: MirrorEstimate::HeavierComponent, ..mixture };
    for mirror in [mixture, heavier] {
        let with = track(&sim, Some(mirror));
        // The same instants, and the same track on a second run (no randomness).
        assert_eq!(with.points.len(), default.points.len());
        assert_eq!(with, track(&sim, Some(mirror)), "{mirror:?} twice");
        // Beside the near RSU row a mirror pair is spawned at every new line of heard
        // RSUs, so some estimates move (the mixture's by the image's weight times the
        // 5.5 m across, the heavier component's by its own update): a switch that did
        // not reach the tracker would leave every one where it was.
        let moved = with
            .points
            .iter()
            .zip(&default.points)
            .filter(|(a, b)| (a.estimate.position - b.estimate.position).norm() > 1e-6)
            .count();
        assert!(moved > 0, "{mirror:?}: no estimate moved");
        assert!(with.points.iter().all(|p| p.estimate.method == MethodId::Cv2xLocaRss));
    }
    // With the road too (CV2X-LOCA-RSS-road): accepted, and carried.
    let road = Localizer::new(MethodId::Cv2xLocaRss)
        .unwrap()
        .with_road(Road::straight(0.0, 300.0, 0.0, 14.0))
        .unwrap()
        .with_mirror_hypothesis(Some(mixture))
        .unwrap()
        .prepare(&context(&sim))
        .unwrap();
    assert!(matches!(road.kind(), PreparedKind::RawRss { config, .. } if config.mirror == Some(mixture)));
}

#[test]
fn every_other_method_refuses_the_mirror_hypothesis() {
    common::only_the_raw_rss_methods_accept(
        "--mirror-hypothesis",
        |l, on| l.with_mirror_hypothesis(on.then(MirrorHypothesis::default)),
        |e| match e {
            Error::MirrorHypothesisNotSupported(m) => Some(*m),
            _ => None,
        },
    );
    // Invalid settings are refused before any run.
    let bad = MirrorHypothesis { spawn_weight: 0.7, ..MirrorHypothesis::default() };
    let err = Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_mirror_hypothesis(Some(bad)).err();
    assert!(err.is_some_and(|e| e.to_string().contains("mirror.spawn_weight")));
}
