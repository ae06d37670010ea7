//! The integrity layer on a localization run (issue 15): checking leaves the rows as
//! they are, is the same whatever the batch size, the health monitors name an RSU with
//! a power fault injected by the simulator, the signature test names a displaced RSU
//! first and estimates its direction, and a fault-free log raises no signature alarm.

use std::path::PathBuf;
use std::sync::Arc;

use cv2x_loca::integrity::{FixStatus, Integrity};
use cv2x_loca::matching::{Inputs, MatchConfig};
use cv2x_loca::model::{MethodId, RsuId, Snapshot};
use cv2x_loca::{
    CheckedRow, IntegrityOptions, Localizer, MethodContext, NominalPathLoss, ReadingSelection, Streamer, TrackRow,
    localize_logs_checked, localize_logs_with,
};
use cv2x_scenario::{BiasedRsu, DisplacedRsu, FaultConfig, Scenario, Simulation, simulate};

/// The integrity table's setup (600 m, 15 vehicles, Δt = 0.5 s, N = 3) with RSU 5
/// reading `bias_db` too strong from t = 0 (none without).
fn simulation(bias_db: Option<f64>, seed: u64) -> Simulation {
    let faults = FaultConfig {
        biased: bias_db.map(|bias_db| BiasedRsu { rsu: RsuId::from(5), bias_db, onset_s: 0.0 }).into_iter().collect(),
        ..Default::default()
    };
    simulation_with(faults, seed)
}

/// The integrity table's setup with `faults`.
fn simulation_with(faults: FaultConfig, seed: u64) -> Simulation {
    let mut s = Scenario::preset("elevated")
        .unwrap()
        .with_road_length_m(600.0)
        .unwrap()
        .with_vehicles(15)
        .unwrap()
        .with_dt_s(0.5)
        .unwrap();
    s.faults = faults;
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
    let five = r.rsu(RsuId::from(5)).expect("RSU 5 heard");
    assert!(five.cusum_alarmed() && five.cusum.direction == 1, "{five:?}");
    // The signature test suspects it too and estimates a power fault: b̂ > 0 by many
    // standard errors (first order, so below the 6 dB), no displacement along the road.
    assert!(five.signature_alarmed(), "{five:?}");
    let e = five.estimate().unwrap();
    let se = |k: usize| e.covariance[(k, k)].sqrt();
    assert!(e.bias_db > 5.0 * se(0) && e.bias_db < 6.0 + 3.0 * se(0), "b̂ = {} ± {}", e.bias_db, se(0));
    assert!(e.displacement_m.x.abs() < 3.0 * se(1), "δ̂x = {} ± {}", e.displacement_m.x, se(1));
    assert_eq!(r.suspected().first().map(|v| v.rsu), Some(RsuId::from(5)));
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

/// The report of `localize_logs_checked` on `sim` with `options` (CV2X-LOCA-RSS, γ = 2.7,
/// the beacons' C-RSU calibration).
fn checked_report(sim: &Simulation, name: &str, options: &IntegrityOptions) -> cv2x_loca::IntegrityReport {
    let (dir, inputs) = written(sim, name);
    let localizer = Localizer::new(MethodId::Cv2xLocaRss).unwrap();
    let nominal = NominalPathLoss { gamma: Some(2.7), ..NominalPathLoss::default() };
    let run = localize_logs_checked(
        &inputs,
        MatchConfig::default(),
        &localizer,
        &nominal,
        Default::default(),
        ReadingSelection::default(),
        options,
        |_| Ok(()),
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    run.integrity
}

/// RSU 5 at (150 m, 15 m) displaced 20 m along the road from t = 0 (the table's case).
fn displaced() -> FaultConfig {
    FaultConfig {
        displaced: vec![DisplacedRsu { rsu: RsuId::from(5), dx_m: 20.0, dy_m: 0.0, onset_s: 0.0 }],
        ..Default::default()
    }
}

/// At N = 3 the signature test suspects the displaced RSU itself and ranks it first,
/// and its estimate points along the displacement: δ̂x > 0 by many standard errors,
/// without overshooting 20 m. (The first-order estimate is biased towards 0 — about 13
/// of the 20 m on this road, with a spurious δ̂y and bias — so the standard errors do
/// not cover the truth; `docs/integrity.md` §6.) The CUSUM is the same with the test
/// off, and then the suspects are the CUSUM's in its alarm order.
#[test]
fn the_signature_test_names_a_displaced_rsu_first_and_estimates_its_direction() {
    let sim = simulation_with(displaced(), 15_001);
    let r = checked_report(&sim, "displaced", &IntegrityOptions::default());
    assert!(r.signature.is_some());
    let suspected = r.suspected();
    let first = suspected.first().expect("a 20 m displacement is detected");
    assert_eq!(first.rsu, RsuId::from(5), "{suspected:?}");
    assert!(first.signature_alarmed(), "{first:?}");
    let s = first.signature.unwrap();
    assert!(s.blocks >= 2 && s.alarmed_blocks >= 1 && s.worst_block_ratio > 1.0, "{s:?}");
    let (alarm, since) = (s.alarm_s.unwrap(), s.since_s.unwrap());
    assert!(alarm.is_finite() && since.is_finite());
    let e = first.estimate().unwrap();
    assert_eq!(e.rank, 3);
    let se_x = e.covariance[(1, 1)].sqrt();
    assert!(se_x > 0.0 && se_x < 5.0, "{e:?}");
    let dx = e.displacement_m.x;
    assert!(dx > 5.0 * se_x && dx < 20.0 + 3.0 * se_x, "δ̂x = {dx} ± {se_x}");
    // Every RSU seen has both tests' health; the ratio is > 1 exactly when it alarmed.
    for v in &r.health {
        let h = v.signature.unwrap_or_else(|| panic!("no signature health: {v:?}"));
        assert_eq!(h.samples, v.cusum.samples, "{v:?}");
        assert_eq!(h.worst_block_ratio > 1.0, v.signature_alarmed(), "{v:?}");
    }

    let off = checked_report(&sim, "displaced-off", &IntegrityOptions { signature: None, ..Default::default() });
    assert!(off.signature.is_none() && off.health.iter().all(|v| v.signature.is_none()));
    assert_eq!(
        off.health.iter().map(|v| v.cusum).collect::<Vec<_>>(),
        r.health.iter().map(|v| v.cusum).collect::<Vec<_>>()
    );
    assert_eq!(off.suspected().iter().map(|v| v.rsu).collect::<Vec<_>>(), off.alarm_order);
}

/// The same seed without a fault: the signature test alarms on no RSU, and no block
/// comes within half its threshold.
#[test]
fn a_fault_free_log_raises_no_signature_alarm() {
    let r = checked_report(&simulation(None, 15_001), "clean", &IntegrityOptions::default());
    assert!(r.health.len() >= 5);
    for v in &r.health {
        let s = v.signature.unwrap();
        assert!(!v.signature_alarmed() && s.alarmed_blocks == 0, "{v:?}");
        assert!(s.worst_block_ratio < 0.5, "{v:?}");
    }
    assert!(r.health.iter().any(|v| v.signature.unwrap().blocks > 0), "no block tested");
    assert!(r.suspected().is_empty(), "{:?}", r.suspected());
}
