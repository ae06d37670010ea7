//! End-to-end tests of `cv2x-loca match`: the built binary on real files — the
//! simulator's clean logs under `--strict`, a hand-built log with garbage lines (text
//! and JSON report, `--rejections`, `--strict` exit code), and bad input.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes the hand-built inputs: three RSUs, a vehicle log with two instants of one
/// vehicle (the second heard by one RSU only) and two garbage lines (5 and 7), and an
/// RSU log whose RSU 2 row pairs with the vehicle log's.
fn write_inputs(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let rsus = dir.join("rsus.csv");
    std::fs::write(&rsus, "rsu,x,y\n1,0,0\n2,60,0\n3,30,16\n").unwrap();
    let log = dir.join("vehicle_log.csv");
    std::fs::write(
        &log,
        "mac,timestamp,rsu,rssi\n\
         02:00:00:00:00:01,0.100,1,-60.00\n\
         02:00:00:00:00:01,0.100,2,-70.00\n\
         02:00:00:00:00:01,0.100,3,-65.50\n\
         this is not a record\n\
         02:00:00:00:00:01,0.200,1,-61.00\n\
         02:00:00:00:00:01,0.200,7,-61.00\n",
    )
    .unwrap();
    let rsu_log = dir.join("rsu_log.csv");
    std::fs::write(&rsu_log, "rsu,mac,timestamp,rssi\n2,02:00:00:00:00:01,0.102,-72.00\n").unwrap();
    (rsus, log, rsu_log)
}

#[test]
fn match_writes_snapshots_and_reports_every_rejected_line() {
    let dir = temp_dir("match", "garbage");
    let (rsus, log, rsu_log) = write_inputs(&dir);
    let out = dir.join("snapshots.csv");
    let rejections = dir.join("rejections.csv");
    let o = run(&[
        "match",
        "--rsus",
        s(&rsus),
        "--log",
        s(&log),
        "--rsu-log",
        s(&rsu_log),
        "--out",
        s(&out),
        "--rejections",
        s(&rejections),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("6 records: 4 used, 0 merged, 2 rejected"), "{text}");
    assert!(text.contains("vehicle_log.csv:5: malformed line"), "{text}");
    assert!(text.contains("vehicle_log.csv:7: unknown RSU"), "{text}");
    assert!(text.contains("2 +2.000 ms (1 pairs)"), "the RSU 2 clock offset: {text}");
    // RSU 2: (−70 − 72)/2 = −71 from both logs; the 0.2 s instant has one RSU.
    let csv = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        csv,
        "mac,timestamp,rsu,rssi,sources,locatable\n\
         02:00:00:00:00:01,0.100,1,-60.00,vehicle,true\n\
         02:00:00:00:00:01,0.100,2,-71.00,both,true\n\
         02:00:00:00:00:01,0.100,3,-65.50,vehicle,true\n\
         02:00:00:00:00:01,0.200,1,-61.00,vehicle,false\n"
    );
    let rej = std::fs::read_to_string(&rejections).unwrap();
    assert_eq!(rej.lines().count(), 3, "{rej}");
    assert!(!dir.join("snapshots.csv.partial").exists());

    // --json --strict: the same report as JSON on stdout, and a failing exit status.
    let o = run(&["match", "--json", "--strict", "--rsus", s(&rsus), "--log", s(&log), "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--strict: 2 of 6 records were rejected"));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["rejected_by_reason"]["malformed_line"], 1);
    assert_eq!(json["rejected_by_reason"]["unknown_rsu"], 1);
    assert_eq!(json["rejections"][1]["line"], 7);
    assert_eq!(json["snapshots"], 2);
    assert!(out.exists(), "the snapshots are written even when --strict fails");
}

#[test]
fn the_simulators_logs_match_cleanly_under_strict() {
    let dir = temp_dir("match", "simulated");
    let sim = run(&["simulate", "--scenario", "elevated", "--seed", "7", "--road-length-m", "240", "--out", s(&dir)]);
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let out = dir.join("snapshots.csv");
    let o = run(&[
        "match",
        "--strict",
        "--json",
        "--rsus",
        s(&dir.join("rsus.csv")),
        "--log",
        s(&dir.join("vehicle_log.csv")),
        "--rsu-log",
        s(&dir.join("rsu_log.csv")),
        "--beacons",
        s(&dir.join("beacons.csv")),
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = json["snapshots"].as_u64().unwrap();
    assert!(n > 0);
    assert!(json["beacons"].as_u64().unwrap() > 0);
    // One row per reading.
    let rows = std::fs::read_to_string(&out).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows, json["readings"].as_u64().unwrap());
}

#[test]
fn bad_input_gets_a_clear_message_and_a_non_zero_exit() {
    let dir = temp_dir("match", "bad");
    let (rsus, log, _) = write_inputs(&dir);
    let out = dir.join("snapshots.csv");
    let fails_with = |o: Output, needle: &str| {
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(needle), "expected `{needle}` in: {e}");
    };
    fails_with(run(&["match", "--rsus", s(&rsus), "--log", s(&dir.join("none.csv")), "--out", s(&out)]), "none.csv");
    let no_rssi = dir.join("no_rssi.csv");
    std::fs::write(&no_rssi, "mac,timestamp,rsu\n").unwrap();
    fails_with(run(&["match", "--rsus", s(&rsus), "--log", s(&no_rssi), "--out", s(&out)]), "rssi");
    let bad_rsus = dir.join("bad_rsus.csv");
    std::fs::write(&bad_rsus, "rsu,x,y\n1,0,0\n1,5,5\n").unwrap();
    fails_with(run(&["match", "--rsus", s(&bad_rsus), "--log", s(&log), "--out", s(&out)]), "bad_rsus.csv:3");
    fails_with(
        run(&["match", "--rsus", s(&rsus), "--log", s(&log), "--out", s(&out), "--tolerance-ms", "-1"]),
        "tolerance",
    );
    assert!(!out.exists(), "no output after errors");
}
