//! The integrity layer on a localization run (issue 15): checking leaves the rows as
//! they are, is the same whatever the batch size, and the health monitor names an RSU
//! with a power fault injected by the simulator.

use std::path::PathBuf;
use std::sync::Arc;

use cv2x_loca::integrity::{FixStatus, Integrity};
use cv2x_loca::matching::{Inputs, MatchConfig};
use cv2x_loca::model::{MethodId, RsuId, Snapshot};
use cv2x_loca::{
    CheckedRow, IntegrityOptions, Localizer, MethodContext, NominalPathLoss, ReadingSelection, Streamer, TrackRow,
    localize_logs_checked, localize_logs_with,
};
use cv2x_scenario::{BiasedRsu, FaultConfig, Scenario, Simulation, simulate};

/// The integrity table's setup (600 m, 15 vehicles, Δt = 0.5 s, N = 3) with RSU 5
/// reading `bias_db` too strong from t = 0 (none without).
fn simulation(bias_db: Option<f64>, seed: u64) -> Simulation {
    let mut s = Scenario::preset("elevated")
        .unwrap()
        .with_road_length_m(600.0)
        .unwrap()
        .with_vehicles(15)
        .unwrap()
        .with_dt_s(0.5)
        .unwrap();
    if let Some(bias_db) = bias_db {
        s.faults = FaultConfig {
            biased: vec![BiasedRsu { rsu: RsuId::from(5), bias_db, onset_s: 0.0 }],
            ..Default::default()
        };
    }
    s.validate().unwrap();
    simulate(&s, seed).unwrap()
}

fn written(sim: &Simulation, name: &str) -> (PathBuf, Inputs) {
    let dir = std::env::temp_dir().join(format!("cv2x-loca-integrity-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    sim.write_dir(&dir).unwrap();
    let inputs = Inputs {
        rsus: dir.join("rsus.csv"),
        vehicle_logs: vec![dir.join("vehicle_log.csv")],
        rsu_logs: vec![dir.join("rsu_log.csv")],
        beacon_logs: vec![dir.join("beacons.csv")],
    };
    (dir, inputs)
}

#[test]
fn checking_keeps_the_rows_and_the_monitor_names_a_biased_rsu() {
    let sim = simulation(Some(6.0), 15_002);
    let (dir, inputs) = written(&sim, "biased");
    let localizer = Localizer::new(MethodId::Cv2xLocaRss).unwrap();
    let nominal = NominalPathLoss { gamma: Some(2.7), ..NominalPathLoss::default() };
    let options = IntegrityOptions::default();
    let selection = ReadingSelection::default();

    let mut plain: Vec<TrackRow> = Vec::new();
    let summary =
        localize_logs_with(&inputs, MatchConfig::default(), &localizer, &nominal, Default::default(), selection, |r| {
            plain.push(r);
            Ok(())
        })
        .unwrap();
    let mut checked: Vec<CheckedRow> = Vec::new();
    let run = localize_logs_checked(
        &inputs,
        MatchConfig::default(),
        &localizer,
        &nominal,
        Default::default(),
        selection,
        &options,
        |r| {
            checked.push(r);
            Ok(())
        },
    )
    .unwrap();
    // The rows are the method's, untouched by the check.
    assert_eq!(checked.iter().map(|c| c.row.clone()).collect::<Vec<_>>(), plain);
    assert_eq!(run.summary.points, summary.points);
    // Every row with a position and 3 readings has a level; rows without none.
    let r = &run.integrity;
    assert_eq!(r.checked + r.unchecked, run.summary.points as u64);
    for c in &checked {
        match &c.row {
            TrackRow::Skipped(_) => assert!(c.integrity.is_none()),
            TrackRow::Point(p) if p.rsus.len() >= 3 => {
                let pl = c.protection_level_m().unwrap_or_else(|| panic!("no level at {p:?}"));
                assert!(pl > 0.0);
            }
            TrackRow::Point(_) => assert!(c.protection_level_m().is_none()),
        }
    }
    // N = 3: a fix can alarm, never exclude.
    assert!(checked.iter().all(|c| !matches!(c.status(), Some(FixStatus::Excluded(_)))));
    assert_eq!(r.exclusions, 0);
    assert!(r.alarms > 0, "a 6 dB fault alarms some fixes");
    // The monitor names the biased RSU, with readings stronger than the model.
    let five = r.health.iter().find(|h| h.rsu == RsuId::from(5)).expect("RSU 5 heard");
    assert!(five.suspected() && five.direction == 1, "{five:?}");
    assert!(r.monitor_samples > 0 && r.monitor_samples <= 3 * r.checked);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn checks_do_not_depend_on_the_batch_size() {
    let sim = simulation(None, 7);
    let mut snapshots: Vec<Snapshot> = sim.snapshots.clone();
    snapshots.sort_by(|a, b| a.vehicle.cmp(&b.vehicle).then(a.time_s.total_cmp(&b.time_s)));
    snapshots.truncate(600);
    let context = MethodContext::new(sim.nominal_deployment.clone(), Arc::new(sim.beacons.clone()), Default::default());
    let prepared = Localizer::new(MethodId::Cv2xLocaRss).unwrap().prepare(&context).unwrap();
    let integrity = Integrity::new(IntegrityOptions::default().config).unwrap();
    let run = |batch: usize| {
        let mut out: Vec<CheckedRow> = Vec::new();
        let mut sink = |c: CheckedRow| -> cv2x_loca::Result<()> {
            out.push(c);
            Ok(())
        };
        let mut streamer = Streamer::new(&prepared, batch).with_integrity(&integrity);
        for s in &snapshots {
            streamer.push_checked(s.clone(), &mut sink).unwrap();
        }
        streamer.finish_checked(&mut sink).unwrap();
        out
    };
    let whole = run(100_000);
    assert_eq!(whole.len(), snapshots.len());
    assert!(whole.iter().filter(|c| c.integrity.is_some()).count() > snapshots.len() / 2);
    for batch in [1, 37] {
        assert_eq!(run(batch), whole, "batch {batch}");
    }
    // Without the check, the same rows and no integrity.
    let mut plain = Vec::new();
    let mut streamer = Streamer::new(&prepared, 64);
    let mut sink = |c: CheckedRow| -> cv2x_loca::Result<()> {
        plain.push(c);
        Ok(())
    };
    for s in &snapshots {
        streamer.push_checked(s.clone(), &mut sink).unwrap();
    }
    streamer.finish_checked(&mut sink).unwrap();
    assert!(plain.iter().all(|c| c.integrity.is_none()));
    assert_eq!(plain.iter().map(|c| &c.row).collect::<Vec<_>>(), whole.iter().map(|c| &c.row).collect::<Vec<_>>());
}
