//! Matching rules on small hand-built logs, each expectation worked out by hand from
//! the rules in `cv2x_data_match::matcher`.

use std::io::Write;
use std::sync::{Arc, Mutex};

use cv2x_data_match::{
    Error, LogKind, MatchConfig, MatchedSnapshot, Matcher, RejectReason, Report, RsuTable, SnapshotWriter, Sources,
};
use cv2x_formats::Error as F;
use cv2x_rss_model::{RsuId, VehicleId};

const V1: &str = "02:00:00:00:00:01";
const V2: &str = "02:00:00:00:00:02";

fn rsus() -> RsuTable {
    RsuTable::from_reader("rsu,x,y\n1,0,0\n2,60,0\n3,30,16\n4,90,16\n".as_bytes(), "rsus.csv").unwrap()
}

/// Runs the matcher on (kind, name, text) logs.
fn run(config: MatchConfig, logs: &[(LogKind, &str, &str)]) -> (Vec<MatchedSnapshot>, Report) {
    let mut m = Matcher::new(&rsus(), config).unwrap();
    for (kind, name, text) in logs {
        match kind {
            LogKind::VehicleLog => m.add_vehicle_log(text.as_bytes(), name).unwrap(),
            LogKind::RsuLog => m.add_rsu_log(text.as_bytes(), name).unwrap(),
            LogKind::Beacons => m.add_beacon_log(text.as_bytes(), name).unwrap(),
        }
    }
    let (snaps, done) = m.finish_collect().unwrap();
    assert!(done.report.accounts_for_every_record(), "{}", done.report);
    (snaps, done.report)
}

fn vehicle(rows: &[(&str, &str, u32, &str)]) -> String {
    let mut s = String::from("mac,timestamp,rsu,rssi\n");
    for (mac, t, rsu, rssi) in rows {
        s.push_str(&format!("{mac},{t},{rsu},{rssi}\n"));
    }
    s
}

fn rsu_log(rows: &[(u32, &str, &str, &str)]) -> String {
    let mut s = String::from("rsu,mac,timestamp,rssi\n");
    for (rsu, mac, t, rssi) in rows {
        s.push_str(&format!("{rsu},{mac},{t},{rssi}\n"));
    }
    s
}

/// (time, [(rsu, rssi)]) of each snapshot, for compact assertions.
fn summary(snaps: &[MatchedSnapshot]) -> Vec<(f64, Vec<(u32, f64)>)> {
    snaps
        .iter()
        .map(|s| {
            (s.snapshot.time_s, s.snapshot.readings.iter().map(|r| (r.rsu.as_number().unwrap(), r.rssi_dbm)).collect())
        })
        .collect()
}

fn no_clock_correction() -> MatchConfig {
    MatchConfig { correct_rsu_clocks: false, ..MatchConfig::default() }
}

#[test]
fn a_window_opens_at_its_first_reading_and_spans_the_tolerance() {
    // Times on a 1/64 s grid so that every sum is exact; tolerance 4/64 s.
    let t = |k: u32| format!("{}", f64::from(k) / 64.0);
    let (t0, t2, t4, t5) = (t(0), t(2), t(4), t(5));
    let log = vehicle(&[(V1, &t0, 1, "-60"), (V1, &t2, 2, "-61"), (V1, &t4, 3, "-62"), (V1, &t5, 1, "-63")]);
    let config = MatchConfig { tolerance_s: 4.0 / 64.0, ..MatchConfig::default() };
    let (snaps, _) = run(config, &[(LogKind::VehicleLog, "v.csv", &log)]);
    // [0, 4/64] holds the first three readings (4/64 ≤ end); 5/64 opens a new window.
    assert_eq!(summary(&snaps), vec![(0.0, vec![(1, -60.0), (2, -61.0), (3, -62.0)]), (5.0 / 64.0, vec![(1, -63.0)])]);
    assert!(snaps[0].snapshot.is_locatable());
    assert!(!snaps[1].snapshot.is_locatable(), "kept, but not locatable on its own");
}

#[test]
fn a_dense_stream_is_cut_into_tolerance_wide_windows_not_chained() {
    // One reading every 1/64 s for 100 readings, tolerance 4/64 s: each window holds
    // the 5 readings k..k+4, so 20 snapshots (gap-based clustering would give one).
    let mut rows = Vec::new();
    let times: Vec<String> = (0..100).map(|k| format!("{}", f64::from(k) / 64.0)).collect();
    for (k, t) in times.iter().enumerate() {
        rows.push((V1, t.as_str(), 1 + (k % 4) as u32, "-70"));
    }
    let config = MatchConfig { tolerance_s: 4.0 / 64.0, ..MatchConfig::default() };
    let (snaps, report) = run(config, &[(LogKind::VehicleLog, "v.csv", &vehicle(&rows))]);
    assert_eq!(snaps.len(), 20);
    for (i, s) in snaps.iter().enumerate() {
        assert_eq!(s.snapshot.time_s.to_bits(), ((5 * i) as f64 / 64.0).to_bits());
    }
    // Reading k+4 hits the same RSU as reading k: merged, not a second reading.
    assert_eq!((report.used(), report.merged()), (80, 20));
}

#[test]
fn an_early_rsu_reading_does_not_take_the_instant_from_the_vehicle_clock() {
    // Without clock correction: the RSU-log reading at 0.097 opens the window, the
    // vehicle reading at 0.100 becomes the instant and moves the end to 0.150.
    let v = vehicle(&[(V1, "0.100", 1, "-60"), (V1, "0.149", 2, "-70"), (V1, "0.151", 3, "-80")]);
    let r = rsu_log(&[(1, V1, "0.097", "-62")]);
    let (snaps, _) = run(no_clock_correction(), &[(LogKind::VehicleLog, "v", &v), (LogKind::RsuLog, "r", &r)]);
    assert_eq!(summary(&snaps), vec![(0.1, vec![(1, -61.0), (2, -70.0)]), (0.151, vec![(3, -80.0)])]);
    assert_eq!(snaps[0].sources, vec![Sources::Both, Sources::Vehicle]);
}

#[test]
fn readings_of_one_link_are_averaged_per_log_then_across_logs() {
    // G_j: −60 and −62 → −61 (one merged); G_i: −64 → (−61 − 64)/2 = −62.5.
    let v = vehicle(&[(V1, "1.000", 2, "-60"), (V1, "1.010", 2, "-62")]);
    let r = rsu_log(&[(2, V1, "1.002", "-64")]);
    let (snaps, report) = run(no_clock_correction(), &[(LogKind::VehicleLog, "v", &v), (LogKind::RsuLog, "r", &r)]);
    assert_eq!(summary(&snaps), vec![(1.0, vec![(2, -62.5)])]);
    assert_eq!(snaps[0].sources, vec![Sources::Both]);
    assert_eq!((report.files[0].used, report.files[0].merged, report.files[1].used), (1, 1, 1));
}

#[test]
fn the_two_log_mean_is_the_simulators_f64_expression() {
    // Values whose mean is not a short decimal: the reading must be exactly
    // (g_vehicle + g_rsu) / 2 evaluated in f64.
    let v = vehicle(&[(V1, "5.000", 3, "-61.37")]);
    let r = rsu_log(&[(3, V1, "5.003", "-62.91")]);
    let (snaps, _) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v", &v), (LogKind::RsuLog, "r", &r)]);
    let want: f64 = (-61.37 + -62.91) / 2.0;
    assert_eq!(snaps[0].snapshot.readings[0].rssi_dbm.to_bits(), want.to_bits());
}

#[test]
fn rsu_clock_offsets_are_estimated_and_give_rsu_only_instants_the_vehicle_time() {
    // RSU 1's clock is 4 ms ahead. At 0.2 the vehicle heard nothing: without the
    // correction that instant would be 0.204, with it 0.200.
    let v = vehicle(&[(V1, "0.000", 1, "-60"), (V1, "0.100", 1, "-61"), (V1, "0.300", 1, "-63")]);
    let r =
        rsu_log(&[(1, V1, "0.004", "-60"), (1, V1, "0.104", "-61"), (1, V1, "0.204", "-62"), (1, V1, "0.304", "-63")]);
    let logs = [(LogKind::VehicleLog, "v", v.as_str()), (LogKind::RsuLog, "r", r.as_str())];
    let (snaps, report) = run(MatchConfig::default(), &logs);
    let times: Vec<f64> = snaps.iter().map(|s| s.snapshot.time_s).collect();
    assert_eq!(times, vec![0.0, 0.1, 0.2, 0.3]);
    assert_eq!(report.rsu_clock_offsets.len(), 1);
    assert_eq!(report.rsu_clock_offsets[0].rsu, RsuId::from(1));
    assert_eq!(report.rsu_clock_offsets[0].pairs, 3);
    assert!((report.rsu_clock_offsets[0].offset_s - 0.004).abs() < 1e-12);
    let (snaps, report) = run(no_clock_correction(), &logs);
    assert_eq!(snaps[2].snapshot.time_s.to_bits(), 0.204f64.to_bits());
    assert!(report.rsu_clock_offsets.is_empty());
}

#[test]
fn vehicles_are_matched_separately_and_come_out_sorted() {
    let v =
        vehicle(&[(V2, "0.000", 1, "-50"), (V1, "0.100", 2, "-51"), (V2, "0.010", 2, "-52"), (V1, "0.000", 3, "-53")]);
    let (snaps, _) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v", &v)]);
    let got: Vec<(VehicleId, f64, usize)> =
        snaps.iter().map(|s| (s.snapshot.vehicle, s.snapshot.time_s, s.snapshot.readings.len())).collect();
    let (m1, m2): (VehicleId, VehicleId) = (V1.parse().unwrap(), V2.parse().unwrap());
    assert_eq!(got, vec![(m1, 0.0, 1), (m1, 0.1, 1), (m2, 0.0, 2)]);
}

#[test]
fn every_reason_is_reported_with_its_line() {
    let v = "\
mac,timestamp,rsu,rssi
02:00:00:00:00:01,0.0,1,-60
02:00:00:00:00:01,0.0,1
00:00:zz:00:00:01,0.0,1,-60
02:00:00:00:00:01,yesterday,1,-60
02:00:00:00:00:01,0.0,r 1,-60
02:00:00:00:00:01,0.0,9,-60

02:00:00:00:00:01,0.0,2,
02:00:00:00:00:01,0.0,2,NaN
02:00:00:00:00:01,0.0,2,127
02-00-00-00-00-01,0.000,1,-60.0
\"02:00:00:00:00:01,0.0,3,-60
";
    let (snaps, report) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v.csv", v)]);
    let got: Vec<(u64, RejectReason)> = report.rejections.iter().map(|r| (r.line, r.reason)).collect();
    // Reading-phase rejections come first in file order, then duplicates found while
    // matching. Line 8 is blank: skipped, not a record.
    assert_eq!(
        got,
        vec![
            (3, RejectReason::MalformedLine),
            (4, RejectReason::UnparsableVehicleId),
            (5, RejectReason::UnparsableTimestamp),
            (6, RejectReason::UnparsableRsuId),
            (7, RejectReason::UnknownRsu),
            (9, RejectReason::UnparsableRssi),
            (10, RejectReason::NonFiniteRssi),
            (11, RejectReason::RssiOutOfRange),
            (13, RejectReason::MalformedLine),
            (12, RejectReason::ExactDuplicate),
        ]
    );
    assert!(report.rejections[9].detail.contains("v.csv:2"), "{}", report.rejections[9].detail);
    let f = &report.files[0];
    assert_eq!((f.records, f.blank_lines, f.used, f.merged, f.rejected), (11, 1, 1, 0, 10));
    assert_eq!(summary(&snaps), vec![(0.0, vec![(1, -60.0)])]);
    assert_eq!(report.rejected_by_reason[&RejectReason::MalformedLine], 2);
    let text = report.to_string();
    assert!(text.contains("v.csv:7: unknown RSU: rsu = 9 is not in the RSU table"), "{text}");
}

#[test]
fn line_numbers_count_crlf_and_blank_lines() {
    let v = "mac,timestamp,rsu,rssi\r\n\r\n02:00:00:00:00:01,0,1,-60\r\n\r\n\r\nbad\r\n";
    let (_, report) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v.csv", v)]);
    assert_eq!(report.rejections.iter().map(|r| r.line).collect::<Vec<_>>(), vec![6]);
    assert_eq!(report.files[0].blank_lines, 3);
}

#[test]
fn duplicates_across_files_of_one_kind_are_found_but_not_across_kinds() {
    let a = vehicle(&[(V1, "0.5", 1, "-60"), (V1, "0.5", 2, "-61")]);
    let b = vehicle(&[(V1, "0.5", 2, "-61")]);
    let r = rsu_log(&[(1, V1, "0.5", "-60")]);
    let (snaps, report) = run(
        MatchConfig::default(),
        &[(LogKind::VehicleLog, "a", &a), (LogKind::VehicleLog, "b", &b), (LogKind::RsuLog, "r", &r)],
    );
    assert_eq!(report.rejected(), 1);
    let dup = &report.rejections[0];
    assert_eq!((dup.path.as_str(), dup.line, dup.reason), ("b", 2, RejectReason::ExactDuplicate));
    assert_eq!(dup.detail, "same values as a:3");
    assert_eq!(summary(&snaps), vec![(0.5, vec![(1, -60.0), (2, -61.0)])]);
    assert_eq!(snaps[0].sources, vec![Sources::Both, Sources::Vehicle]);
}

#[test]
fn timestamps_in_iso_form_match_seconds() {
    let v = vehicle(&[(V1, "1970-01-01T00:00:10.000Z", 1, "-60"), (V1, "1970-01-01T08:00:10.020+08:00", 2, "-61")]);
    let (snaps, _) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v", &v)]);
    assert_eq!(summary(&snaps), vec![(10.0, vec![(1, -60.0), (2, -61.0)])]);
}

#[test]
fn beacons_are_checked_sorted_and_deduplicated() {
    let b = "\
sender,receiver,rssi,timestamp,extra
2,1,-70,5.0,x
1,2,-71,4.0,x
1,1,-70,4.0,x
1,9,-70,4.0,x
2,1,-70,5.0,y
1,2,-72,3.0,x
";
    let (_, report) = run(MatchConfig::default(), &[(LogKind::Beacons, "b.csv", b)]);
    let got: Vec<(u64, RejectReason)> = report.rejections.iter().map(|r| (r.line, r.reason)).collect();
    assert_eq!(
        got,
        vec![(4, RejectReason::SelfBeacon), (5, RejectReason::UnknownRsu), (6, RejectReason::ExactDuplicate)]
    );
    assert_eq!(report.files[0].ignored_columns, vec!["extra".to_owned()]);
    let mut m = Matcher::new(&rsus(), MatchConfig::default()).unwrap();
    m.add_beacon_log(b.as_bytes(), "b.csv").unwrap();
    let done = m.finish(|_| Ok(())).unwrap();
    let got: Vec<(u32, u32, f64)> = done
        .beacons
        .iter()
        .map(|b| (b.receiver.as_number().unwrap(), b.sender.as_number().unwrap(), b.time_s))
        .collect();
    assert_eq!(got, vec![(1, 2, 5.0), (2, 1, 3.0), (2, 1, 4.0)]);
    assert_eq!(done.report.beacons, 3);
}

#[test]
fn the_sort_buffer_size_does_not_change_the_result() {
    let mut rows = Vec::new();
    let times: Vec<String> = (0..60).map(|k| format!("{:.3}", (k * 37 % 60) as f64 * 0.05)).collect();
    for (k, t) in times.iter().enumerate() {
        rows.push((if k % 3 == 0 { V2 } else { V1 }, t.as_str(), 1 + (k % 4) as u32, "-65.5"));
    }
    let log = vehicle(&rows);
    let (want, want_report) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v", &log)]);
    for cap in [1, 2, 7, 59] {
        let (got, report) = run(
            MatchConfig { sort_buffer_records: cap, ..MatchConfig::default() },
            &[(LogKind::VehicleLog, "v", &log)],
        );
        assert_eq!(got, want, "buffer of {cap}");
        assert_eq!(report, want_report);
    }
}

#[test]
fn the_written_snapshots_match_back_to_themselves() {
    let v = vehicle(&[
        (V1, "0.000", 1, "-60.01"),
        (V1, "0.010", 2, "-61"),
        (V1, "0.100", 1, "-62"),
        (V2, "0.000", 4, "-63"),
    ]);
    let r = rsu_log(&[(1, V1, "0.003", "-60.02"), (3, V1, "0.203", "-64")]);
    let (snaps, _) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "v", &v), (LogKind::RsuLog, "r", &r)]);
    let mut w = SnapshotWriter::new(Vec::new()).unwrap();
    for s in &snaps {
        w.write(s).unwrap();
    }
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(
        text.starts_with("mac,timestamp,rsu,rssi,sources,locatable\n02:00:00:00:00:01,0.000,1,-60.015,both,false\n"),
        "{text}"
    );
    let (again, report) = run(MatchConfig::default(), &[(LogKind::VehicleLog, "snapshots.csv", &text)]);
    let plain = |v: &[MatchedSnapshot]| v.iter().map(|s| s.snapshot.clone()).collect::<Vec<_>>();
    assert_eq!(plain(&again), plain(&snaps));
    assert_eq!((report.merged(), report.rejected()), (0, 0));
    assert_eq!(report.files[0].ignored_columns, vec!["sources".to_owned(), "locatable".to_owned()]);
}

/// A `Write` into shared memory, for the rejection log.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);

impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_rejection_log_holds_every_rejection_beyond_the_listing_limit() {
    let mut rows = String::from("mac,timestamp,rsu,rssi\n");
    for k in 0..25 {
        rows.push_str(&format!("{V1},{k},99,-60\n"));
    }
    rows.push_str("\"quoted, with comma\",1,1,-60\n");
    let mut m = Matcher::new(&rsus(), MatchConfig { max_listed_rejections: 10, ..MatchConfig::default() }).unwrap();
    let log = Shared::default();
    m.log_rejections_to(log.clone(), "rejections.csv").unwrap();
    m.add_vehicle_log(rows.as_bytes(), "v.csv").unwrap();
    let done = m.finish(|_| Ok(())).unwrap();
    assert_eq!((done.report.rejections.len(), done.report.rejections_not_listed), (10, 16));
    assert!(done.report.accounts_for_every_record());
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 27);
    assert_eq!(lines[0], "file,line,reason,detail");
    assert_eq!(lines[1], "v.csv,2,unknown RSU,rsu = 99 is not in the RSU table");
    assert_eq!(lines[26], r#"v.csv,27,unparsable vehicle id,"mac = `quoted, with comma`""#);
}

#[test]
fn bad_headers_and_configurations_are_errors() {
    let mut m = Matcher::new(&rsus(), MatchConfig::default()).unwrap();
    assert!(matches!(m.add_vehicle_log("".as_bytes(), "v"), Err(Error::Format(F::MissingHeader { .. }))));
    assert!(matches!(m.add_vehicle_log("\n\n".as_bytes(), "v"), Err(Error::Format(F::MissingHeader { .. }))));
    assert!(matches!(
        m.add_vehicle_log("mac,timestamp,rsu\n".as_bytes(), "v"),
        Err(Error::Format(F::MissingColumn { column: "rssi", .. }))
    ));
    assert!(matches!(
        m.add_rsu_log("rsu,mac,timestamp,rssi,rsu\n".as_bytes(), "r"),
        Err(Error::Format(F::DuplicateColumn { .. }))
    ));
    assert!(matches!(
        m.add_beacon_log("\"receiver,sender\n".as_bytes(), "b"),
        Err(Error::Format(F::BadHeader { line: 1, .. }))
    ));
    for bad in [
        MatchConfig { tolerance_s: -0.1, ..MatchConfig::default() },
        MatchConfig { tolerance_s: f64::NAN, ..MatchConfig::default() },
        MatchConfig { rssi_range_dbm: (0.0, -10.0), ..MatchConfig::default() },
        MatchConfig { sort_buffer_records: 0, ..MatchConfig::default() },
    ] {
        assert!(matches!(
            Matcher::new(&rsus(), bad),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { .. }))
        ));
    }
}

#[test]
fn load_reads_every_file_and_keeps_the_rsu_table() {
    let dir = std::env::temp_dir().join(format!("cv2x-dm-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let inputs = cv2x_data_match::Inputs {
        rsus: write("rsus.csv", "rsu,lat,lon\n1,31.2,121.5\n2,31.2,121.501\n3,31.201,121.5\n"),
        vehicle_logs: vec![write("v.csv", &vehicle(&[(V1, "0", 1, "-60"), (V1, "0", 2, "-61"), (V1, "0", 3, "-62")]))],
        rsu_logs: vec![write("r.csv", &rsu_log(&[(2, V1, "0.001", "-63")]))],
        beacon_logs: vec![write("b.csv", "receiver,sender,timestamp,rssi\n1,2,0,-70\n")],
    };
    let m = cv2x_data_match::load(&inputs, MatchConfig::default()).unwrap();
    assert_eq!(m.snapshots().count(), 1);
    assert!(m.snapshots[0].snapshot.is_locatable());
    assert_eq!(m.beacons.len(), 1);
    assert_eq!(m.report.files.len(), 3);
    assert!(matches!(m.rsus.coordinate_kind(), cv2x_data_match::CoordinateKind::Geodetic(_)));
    let missing = cv2x_data_match::Inputs { vehicle_logs: vec![dir.join("nope.csv")], ..inputs.clone() };
    assert!(matches!(cv2x_data_match::load(&missing, MatchConfig::default()), Err(Error::Format(F::Io { .. }))));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_rsus_receive_offset_comes_out_of_what_it_measures_only() {
    // RSU 2 reports 10 dB too strong, RSU 3 1.5 dB too weak; RSU 1 has no offset.
    let table = "rsu,x,y,rx_offset_db\n1,0,0,\n2,60,0,10\n3,30,16,-1.5\n";
    let rsus = RsuTable::from_reader(table.as_bytes(), "rsus.csv").unwrap();
    let mut m = Matcher::new(&rsus, MatchConfig::default()).unwrap();
    // What the vehicle heard from RSU 2 is the vehicle's measurement: unchanged.
    m.add_vehicle_log(vehicle(&[(V1, "0.000", 2, "-60"), (V1, "1.000", 1, "-61")]).as_bytes(), "v").unwrap();
    // What RSUs 2 and 3 heard from the vehicle: their offsets out.
    m.add_rsu_log(
        rsu_log(&[(2, V1, "1.000", "-50"), (3, V1, "1.000", "-70"), (1, V1, "2.000", "-65")]).as_bytes(),
        "r",
    )
    .unwrap();
    m.add_beacon_log("receiver,sender,timestamp,rssi\n2,1,0.5,-70\n1,2,0.5,-71\n3,2,0.5,-80\n".as_bytes(), "b")
        .unwrap();
    let (snaps, done) = m.finish_collect().unwrap();
    assert_eq!(
        summary(&snaps),
        vec![(0.0, vec![(2, -60.0)]), (1.0, vec![(1, -61.0), (2, -60.0), (3, -68.5)]), (2.0, vec![(1, -65.0)])]
    );
    let b: Vec<(u32, u32, f64)> = done
        .beacons
        .iter()
        .map(|b| (b.receiver.as_number().unwrap(), b.sender.as_number().unwrap(), b.rssi_dbm))
        .collect();
    assert_eq!(b, vec![(1, 2, -71.0), (2, 1, -80.0), (3, 2, -78.5)]);
    // An offset beyond ±60 dB is a unit mistake, not a receiver: refused with its line.
    let bad = RsuTable::from_reader("rsu,x,y,rx_offset_db\n1,0,0,0\n2,60,0,1000\n".as_bytes(), "rsus.csv");
    assert!(matches!(bad, Err(F::Row { line: 3, .. })), "{bad:?}");
}
