//! `Localizer::with_known_starts`: a vehicle's track started from its true initial
//! state beats the cold start where the cold start is weakest (a drive that begins
//! outside the RSUs' hull), every other method refuses the starts, and the starts'
//! errors (a duplicate, a prior the tracker refuses, a start after the first epoch, a
//! vehicle the log never names) are typed and name the vehicle.

mod common;

use std::collections::BTreeMap;
use std::sync::Arc;

use cv2x_loca::model::{Localization, MethodId, Position, TruthPoint, VehicleId};
use cv2x_loca::{Error, Localizer, MethodContext, TrackPrior};
use cv2x_scenario::{Scenario, Simulation, simulate};
use nalgebra::{Matrix4, Vector2, Vector4};

/// The elevated road's straight drive at 25 km/h: it starts at x = 0, beside the first
/// RSU, outside the RSUs' hull (docs/tracker.md: the cold start's worst case).
fn simulation(seed: u64) -> Simulation {
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap();
    simulate(&scenario, seed).unwrap()
}

fn context(sim: &Simulation) -> MethodContext {
    MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default())
}

/// The true state at the vehicle's first instant, with σ = 2 m on each coordinate and
/// 1 m/s on each velocity component; the velocity is the truth's first difference.
fn true_start(truth: &[TruthPoint], sigma_m: f64, sigma_mps: f64) -> TrackPrior {
    let (a, b) = (&truth[0], &truth[1]);
    let velocity = (b.position - a.position) / (b.time_s - a.time_s);
    let (p, v) = (sigma_m * sigma_m, sigma_mps * sigma_mps);
    TrackPrior {
        time_s: a.time_s,
        position: a.position,
        velocity: Vector2::new(velocity.x, velocity.y),
        covariance: Matrix4::from_diagonal(&Vector4::new(p, v, p, v)),
        offset_db: None,
    }
}

/// The largest error of the track's estimates in its first `seconds` of truth, and how
/// many estimates that window holds.
fn max_error_over(track: &Localization, truth: &[TruthPoint], seconds: f64) -> (f64, usize) {
    let by_ms: BTreeMap<i64, Position> =
        truth.iter().map(|t| ((t.time_s * 1000.0).round() as i64, t.position)).collect();
    let end = truth[0].time_s + seconds;
    let errors: Vec<f64> = track
        .points
        .iter()
        .filter(|p| p.estimate.time_s < end)
        .map(|p| {
            let t = by_ms[&((p.estimate.time_s * 1000.0).round() as i64)];
            (p.estimate.position - t).norm()
        })
        .collect();
    (errors.iter().copied().fold(0.0, f64::max), errors.len())
}

#[test]
fn a_known_start_beats_the_cold_start_outside_the_hull() {
    for seed in [3, 5, 11] {
        let sim = simulation(seed);
        let vehicle = sim.vehicles[0];
        let truth = sim.truth_of(vehicle);
        let start = true_start(truth, 2.0, 1.0);
        let cold_localizer = Localizer::new(MethodId::Cv2xLocaRss).unwrap();
        let known_localizer = cold_localizer.clone().with_known_starts([(vehicle, start)]).unwrap();
        assert_eq!(known_localizer.known_starts().len(), 1);
        let cold = cold_localizer.prepare(&context(&sim)).unwrap().localize(&sim.snapshots).unwrap();
        let known = known_localizer.prepare(&context(&sim)).unwrap().localize(&sim.snapshots).unwrap();
        let (cold_max, cold_n) = max_error_over(&cold, truth, 3.0);
        let (known_max, known_n) = max_error_over(&known, truth, 3.0);
        // The known start tracks from the first instant; the cold one waits for its fix.
        assert!(known_n >= cold_n, "seed {seed}: {known_n} estimates with the known start, {cold_n} cold");
        assert!(
            known_max < cold_max,
            "seed {seed}: max error over the first 3 s {known_max:.2} m with the known start, {cold_max:.2} m cold"
        );
        // Started at the truth with σ = 2 m, the track stays within a few σ.
        assert!(known_max < 6.0, "seed {seed}: {known_max:.2} m");
        // Deterministic: the same track on a second run.
        let again = known_localizer.prepare(&context(&sim)).unwrap().localize(&sim.snapshots).unwrap();
        assert_eq!(again, known, "seed {seed}");
    }
}

#[test]
fn the_known_start_also_applies_with_the_road_and_with_smoothing() {
    let sim = simulation(5);
    let vehicle = sim.vehicles[0];
    let truth = sim.truth_of(vehicle);
    let start = true_start(truth, 2.0, 1.0);
    let road = cv2x_loca::Road::straight(0.0, 300.0, 0.0, 14.0);
    for localizer in [
        Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_road(road.clone()).unwrap(),
        Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_smoothing(true).unwrap(),
    ] {
        let method = localizer.method();
        let cold = localizer.prepare(&context(&sim)).unwrap().localize(&sim.snapshots).unwrap();
        let known = localizer
            .with_known_starts([(vehicle, start)])
            .unwrap()
            .prepare(&context(&sim))
            .unwrap()
            .localize(&sim.snapshots)
            .unwrap();
        assert_ne!(known, cold, "{method}: the known start changed nothing");
        let (known_max, _) = max_error_over(&known, truth, 3.0);
        assert!(known_max < 6.0, "{method}: {known_max:.2} m");
    }
}

#[test]
fn every_other_method_refuses_known_starts() {
    let sim = simulation(5);
    let start = (sim.vehicles[0], true_start(sim.truth_of(sim.vehicles[0]), 2.0, 1.0));
    // No starts (`on` false) is fine for every method.
    common::only_the_raw_rss_methods_accept(
        "--known-start",
        |l, on| l.with_known_starts(on.then_some(start)),
        |e| match e {
            Error::KnownStartNotSupported(m) => Some(*m),
            _ => None,
        },
    );
}

#[test]
fn bad_known_starts_are_typed_errors_naming_the_vehicle() {
    let sim = simulation(5);
    let vehicle = sim.vehicles[0];
    let good = true_start(sim.truth_of(vehicle), 2.0, 1.0);
    let rss = || Localizer::new(MethodId::Cv2xLocaRss).unwrap();
    // A vehicle given twice.
    let err = rss().with_known_starts([(vehicle, good), (vehicle, good)]).err();
    assert!(matches!(err, Some(Error::DuplicateKnownStart(v)) if v == vehicle), "{err:?}");
    // Priors the tracker refuses, checked before any run.
    let mut not_pd = good;
    not_pd.covariance[(0, 0)] = -4.0;
    let mut zero_offset_sigma = good;
    zero_offset_sigma.offset_db = Some((0.0, 0.0));
    let mut nan = good;
    nan.position.x = f64::NAN;
    for bad in [not_pd, zero_offset_sigma, nan] {
        let err = rss().with_known_starts([(vehicle, bad)]).err();
        assert!(matches!(&err, Some(Error::InvalidKnownStart { vehicle: v, .. }) if *v == vehicle), "{err:?}");
        let text = err.map(|e| e.to_string()).unwrap_or_default();
        assert!(text.contains(&vehicle.to_string()), "{text}");
    }
    // A start after the vehicle's first snapshot: an error of the run, naming it.
    let first = sim.snapshots_of(vehicle)[0].time_s;
    let late = TrackPrior { time_s: first + 0.05, ..good };
    let prepared = rss().with_known_starts([(vehicle, late)]).unwrap().prepare(&context(&sim)).unwrap();
    let err = prepared.localize(&sim.snapshots).err();
    assert!(
        matches!(err, Some(Error::KnownStartAfterFirstEpoch { vehicle: v, start_s, first_epoch_s })
            if v == vehicle && start_s > first_epoch_s),
        "{err:?}"
    );
    // At the first snapshot itself is fine.
    let at_first = TrackPrior { time_s: first, ..good };
    let prepared = rss().with_known_starts([(vehicle, at_first)]).unwrap().prepare(&context(&sim)).unwrap();
    assert!(prepared.localize(&sim.snapshots).is_ok());
}

#[test]
fn a_known_start_for_a_vehicle_the_log_never_names_is_reported() {
    let sim = simulation(5);
    let vehicle = sim.vehicles[0];
    let good = true_start(sim.truth_of(vehicle), 2.0, 1.0);
    let stranger = VehicleId::new("obu-404").unwrap();
    let localizer =
        Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_known_starts([(vehicle, good), (stranger, good)]);
    let localizer = localizer.unwrap();
    // In memory: the prepared method names the starts the snapshots' vehicles leave.
    let prepared = localizer.prepare(&context(&sim)).unwrap();
    assert_eq!(prepared.unused_known_starts(sim.vehicles.iter().copied()), [stranger]);
    // From the log files: the run's summary names it, and the run itself succeeds.
    let dir = std::env::temp_dir().join(format!("cv2x-loca-known-start-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    sim.write_dir(&dir).unwrap();
    let inputs = cv2x_loca::matching::Inputs {
        rsus: dir.join("rsus.csv"),
        vehicle_logs: vec![dir.join("vehicle_log.csv")],
        rsu_logs: vec![dir.join("rsu_log.csv")],
        beacon_logs: vec![dir.join("beacons.csv")],
    };
    let nominal = cv2x_loca::NominalPathLoss { gamma: Some(2.7), ..Default::default() };
    let run = cv2x_loca::localize_logs(&inputs, Default::default(), &localizer, &nominal, Default::default()).unwrap();
    assert_eq!(run.summary.unused_known_starts, [stranger]);
    assert!(run.summary.points > 0);
    // Without the stranger nothing is reported.
    let only = Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_known_starts([(vehicle, good)]).unwrap();
    let run = cv2x_loca::localize_logs(&inputs, Default::default(), &only, &nominal, Default::default()).unwrap();
    assert!(run.summary.unused_known_starts.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
