//! A `MethodContext` computes each C-RSU calibration once and hands it to every method
//! with the same stage-3 settings; the result is the one a fresh context computes, and a
//! context whose beacons or deployment changed computes it again. CV2X-LOCA-RSS-road is
//! CV2X-LOCA-RSS with a road, and refuses to run without one.

use std::sync::Arc;

use cv2x_loca::model::MethodId;
use cv2x_loca::{Error, Localizer, MethodContext, Road};
use cv2x_scenario::{Scenario, Simulation, simulate};

fn simulation() -> Simulation {
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap();
    simulate(&scenario, 11).unwrap()
}

fn fresh(sim: &Simulation) -> MethodContext {
    MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default())
}

fn calibration(method: MethodId, context: &MethodContext) -> cv2x_loca::correction::Calibration {
    Localizer::new(method).unwrap().prepare(context).unwrap().calibration().unwrap().clone()
}

#[test]
fn a_shared_calibration_is_the_one_a_fresh_context_computes() {
    let sim = simulation();
    let shared = fresh(&sim);
    // CV2X-LOCA-tuned and CV2X-LOCA-RSS run the same C-RSU settings (least squares); the
    // paper preset, the authors' and the SDP+C-RSU ablation run another (Eq. 20–21
    // averaged).
    let tuned = calibration(MethodId::Cv2xLocaTuned, &shared);
    let paper = calibration(MethodId::Cv2xLoca, &shared);
    assert_ne!(tuned, paper, "the two settings must give different calibrations for this test to mean anything");
    for (method, expected) in [
        (MethodId::SdpCrsu, &paper),
        (MethodId::Cv2xLocaRss, &tuned),
        (MethodId::Cv2xLocaAuthors, &paper),
        (MethodId::Cv2xLoca, &paper),
    ] {
        assert_eq!(&calibration(method, &shared), expected, "{method} from the shared context");
        assert_eq!(&calibration(method, &fresh(&sim)), expected, "{method} from a fresh context");
    }
}

#[test]
fn changed_beacons_or_deployment_are_calibrated_again() {
    let sim = simulation();
    let mut context = fresh(&sim);
    let all = calibration(MethodId::Cv2xLocaTuned, &context);

    // Half the beacons (a new allocation): another calibration, the one a fresh context
    // computes from them.
    let half: Vec<_> = sim.beacons.iter().step_by(2).cloned().collect();
    context.beacons = Arc::new(half.clone());
    let from_half = calibration(MethodId::Cv2xLocaTuned, &context);
    assert_ne!(from_half, all);
    let expected = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(half), Default::default());
    assert_eq!(from_half, calibration(MethodId::Cv2xLocaTuned, &expected));

    // Back to every beacon, with one RSU moved in the nominal deployment: not the cached
    // result of the same beacons.
    context.beacons = Arc::new(sim.beacons.clone());
    assert_eq!(calibration(MethodId::Cv2xLocaTuned, &context), all);
    let mut rsus: Vec<_> = context.nominal.rsus().cloned().collect();
    rsus[0].position.x += 30.0;
    context.nominal = cv2x_loca::model::Deployment::new(rsus, *context.nominal.nominal()).unwrap();
    assert_ne!(calibration(MethodId::Cv2xLocaTuned, &context), all);
}

#[test]
fn the_road_variant_needs_a_road_and_names_its_estimates() {
    let sim = simulation();
    let context = fresh(&sim);
    let without = Localizer::new(MethodId::Cv2xLocaRssRoad).unwrap();
    assert!(matches!(without.prepare(&context), Err(Error::MissingRoad(MethodId::Cv2xLocaRssRoad))));
    assert!(matches!(without.check_inputs(&Default::default()), Err(Error::MissingRoad(_))));

    let road = Road::straight(0.0, 300.0, 0.0, 14.0);
    for base in [MethodId::Cv2xLocaRss, MethodId::Cv2xLocaRssRoad] {
        let localizer = Localizer::new(base).unwrap().with_road(road.clone()).unwrap();
        assert_eq!(localizer.method(), MethodId::Cv2xLocaRssRoad, "{base} with a road");
        let prepared = localizer.prepare(&context).unwrap();
        assert_eq!(prepared.method(), MethodId::Cv2xLocaRssRoad);
        let track = prepared.localize(&sim.snapshots).unwrap();
        assert!(!track.points.is_empty());
        assert!(track.points.iter().all(|p| p.estimate.method == MethodId::Cv2xLocaRssRoad));
        // Inside the corridor (with the soft edge's slack) wherever the track is out of
        // its start transient: the prior is used.
        let late = track.points.iter().filter(|p| p.estimate.time_s > 5.0);
        assert!(late.clone().count() > 0);
        assert!(late.clone().all(|p| road.excess(&p.estimate.position).is_none_or(|(e, _)| e < 2.0)));
    }
    // Without the road, the method keeps its name.
    let plain = Localizer::new(MethodId::Cv2xLocaRss).unwrap().prepare(&context).unwrap();
    assert!(plain.localize(&sim.snapshots).unwrap().points.iter().all(|p| p.estimate.method == MethodId::Cv2xLocaRss));
}
