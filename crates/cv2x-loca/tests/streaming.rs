//! Streaming a log (bounded memory) gives exactly the rows of localizing it whole, in
//! (vehicle, time) order, whatever the batch size, for a pipeline and for a baseline
//! tracker, with several vehicles whose snapshots cross batch boundaries.

use std::sync::Arc;

use cv2x_loca::model::{Localization, MethodId, Snapshot};
use cv2x_loca::{Error, Localizer, MethodContext, Streamer, TrackRow};
use cv2x_scenario::{Scenario, simulate};

fn streamed(prepared: &cv2x_loca::Prepared, snapshots: &[Snapshot], batch: usize) -> Localization {
    let mut out = Localization::default();
    let mut sink = |row: TrackRow| -> cv2x_loca::Result<()> {
        match row {
            TrackRow::Point(p) => out.points.push(p),
            TrackRow::Skipped(s) => out.skipped.push(s),
        }
        Ok(())
    };
    let mut streamer = Streamer::new(prepared, batch);
    for s in snapshots {
        streamer.push(s.clone(), &mut sink).unwrap();
    }
    streamer.finish(&mut sink).unwrap();
    out
}

#[test]
fn streaming_equals_the_whole_log_for_any_batch_size() {
    let scenario = Scenario::preset("tunnel").unwrap().with_road_length_m(200.0).unwrap().with_vehicles(3).unwrap();
    let sim = simulate(&scenario, 3).unwrap();
    // The matcher's order: by vehicle, then time.
    let mut snapshots = sim.snapshots.clone();
    snapshots.sort_by(|a, b| a.vehicle.cmp(&b.vehicle).then(a.time_s.total_cmp(&b.time_s)));
    let context = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default());
    for method in [MethodId::Cv2xLocaTuned, MethodId::LsEkf] {
        let prepared = Localizer::new(method).unwrap().prepare(&context).unwrap();
        let whole = prepared.localize(&snapshots).unwrap();
        assert_eq!(whole.instants(), snapshots.len());
        for batch in [1, 7, 100, 100_000] {
            assert_eq!(streamed(&prepared, &snapshots, batch), whole, "{method}, batch {batch}");
        }
    }
}

#[test]
fn a_stream_out_of_order_is_refused() {
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap();
    let sim = simulate(&scenario, 1).unwrap();
    let context = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(Vec::new()), Default::default());
    let prepared = Localizer::new(MethodId::Sdp).unwrap().prepare(&context).unwrap();
    let mut streamer = Streamer::new(&prepared, 10);
    let mut sink = |_: TrackRow| Ok(());
    streamer.push(sim.snapshots[5].clone(), &mut sink).unwrap();
    assert!(matches!(streamer.push(sim.snapshots[4].clone(), &mut sink), Err(Error::Unsorted { .. })));
}

#[test]
fn every_estimate_passes_the_plausibility_check_and_fails_it_visibly() {
    use cv2x_loca::model::{EstimateFlags, Plausibility};
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap();
    let sim = simulate(&scenario, 2).unwrap();
    let context = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default());
    let implausible =
        |l: &Localization| l.points.iter().filter(|p| p.estimate.flags.contains(EstimateFlags::IMPLAUSIBLE)).count();
    for method in [MethodId::Lls, MethodId::Cv2xLoca] {
        let prepared = Localizer::new(method).unwrap().prepare(&context).unwrap();
        // The default check passes a normal drive.
        let normal = prepared.localize(&sim.snapshots).unwrap();
        assert_eq!(implausible(&normal), 0, "{method}");
        // A check that no estimate passes in practice (within 1 µm of an RSU)
        // flags every estimate; no check flags none.
        let strict = Plausibility { max_range_m: 1e-6, hull_margin_m: 1.0 };
        let flagged = prepared.clone().with_plausibility(Some(strict)).unwrap().localize(&sim.snapshots).unwrap();
        assert_eq!(implausible(&flagged), flagged.points.len(), "{method}");
        assert!(!flagged.points.is_empty());
        let unchecked = prepared.clone().with_plausibility(None).unwrap().localize(&sim.snapshots).unwrap();
        assert_eq!(implausible(&unchecked), 0);
        assert!(prepared.with_plausibility(Some(Plausibility { max_range_m: -1.0, hull_margin_m: 1.0 })).is_err());
    }
}

#[test]
fn smoothed_streams_equal_the_whole_log_and_beat_the_causal_track() {
    use cv2x_loca::model::EstimateFlags;
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap().with_vehicles(3).unwrap();
    let sim = simulate(&scenario, 4).unwrap();
    let mut snapshots = sim.snapshots.clone();
    snapshots.sort_by(|a, b| a.vehicle.cmp(&b.vehicle).then(a.time_s.total_cmp(&b.time_s)));
    let context = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default());
    let causal = Localizer::new(MethodId::Cv2xLocaRss).unwrap().prepare(&context).unwrap();
    let smoothing =
        Localizer::new(MethodId::Cv2xLocaRss).unwrap().with_smoothing(true).unwrap().prepare(&context).unwrap();
    let (c, s) = (causal.localize(&snapshots).unwrap(), smoothing.localize(&snapshots).unwrap());
    // Every batch size holds each vehicle until it ends: the same rows as the whole log.
    for batch in [1, 7, 100, 100_000] {
        assert_eq!(streamed(&smoothing, &snapshots, batch), s, "batch {batch}");
    }
    // The same instants; every smoothed estimate flagged, none of the causal ones.
    assert_eq!(c.points.len(), s.points.len());
    assert!(s.points.iter().all(|p| p.estimate.flags.contains(EstimateFlags::SMOOTHED)));
    assert!(c.points.iter().all(|p| !p.estimate.flags.contains(EstimateFlags::SMOOTHED)));
    // The smoother uses every reading of the drive: its RMSE is below the filter's.
    let truth: std::collections::BTreeMap<(cv2x_loca::model::VehicleId, i64), cv2x_loca::model::Position> =
        sim.truth.iter().map(|t| ((t.vehicle, (t.time_s * 1e3).round() as i64), t.position)).collect();
    let rmse = |l: &Localization| {
        let e: Vec<f64> = l
            .points
            .iter()
            .map(|p| {
                (p.estimate.position - truth[&(p.vehicle, (p.estimate.time_s * 1e3).round() as i64)]).norm_squared()
            })
            .collect();
        (e.iter().sum::<f64>() / e.len() as f64).sqrt()
    };
    let (rc, rs) = (rmse(&c), rmse(&s));
    assert!(rs < 0.9 * rc, "smoothed RMSE {rs} m against causal {rc} m");
    // A method without a smoother refuses the request instead of ignoring it.
    assert!(matches!(
        Localizer::new(MethodId::Cv2xLoca).unwrap().with_smoothing(true),
        Err(Error::SmoothingNotSupported(MethodId::Cv2xLoca))
    ));
    assert!(Localizer::new(MethodId::Cv2xLoca).unwrap().with_smoothing(false).is_ok());
}
