//! The adversarial suite of issue 11: the command line as a hostile new user drives it —
//! outputs that are inputs, outputs that are directories or devices, failed runs over
//! earlier results, closed pipes, absurd sizes and parameters, timestamps in the wrong
//! unit, runs where every record is rejected. Each case of [`CASES`] is one command line
//! with its expected exit status, a fragment its stderr (or stdout) must contain, and
//! the files that must come out byte for byte unchanged; every case runs in a fresh copy
//! of one small fixture, so the whole table takes well under a second or two.
//!
//! The large-input cases (logs of 10⁷ records, spilling sorts, Ctrl-C during a spill)
//! are a documented harness, not part of `cargo test`: see `docs/reliability.md`,
//! section "Inputs and outputs".

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

mod common;
use common::*;

/// The fixture every case starts from (paths relative to the case's directory).
const FIXTURE: &[(&str, &str)] = &[
    ("rsus.csv", "rsu,x,y\n1,0,0\n2,60,0\n3,30,16\n"),
    (
        "vehicle_log.csv",
        "mac,timestamp,rsu,rssi\n\
         02:00:00:00:00:01,0.100,1,-60.00\n\
         02:00:00:00:00:01,0.100,2,-70.00\n\
         02:00:00:00:00:01,0.100,3,-65.50\n\
         02:00:00:00:00:01,1.100,1,-61.00\n\
         02:00:00:00:00:01,1.100,2,-69.00\n\
         02:00:00:00:00:01,1.100,3,-66.00\n",
    ),
    ("rsu_log.csv", "rsu,mac,timestamp,rssi\n2,02:00:00:00:00:01,0.102,-72.00\n"),
    // The same readings in Unix milliseconds.
    (
        "log_ms.csv",
        "mac,timestamp,rsu,rssi\n\
         02:00:00:00:00:01,1680000000100,1,-60.00\n\
         02:00:00:00:00:01,1680000000100,2,-70.00\n\
         02:00:00:00:00:01,1680000000100,3,-65.50\n\
         02:00:00:00:00:01,1680000001100,1,-61.00\n\
         02:00:00:00:00:01,1680000001100,2,-69.00\n\
         02:00:00:00:00:01,1680000001100,3,-66.00\n",
    ),
    // Every record names an RSU that is not in the table.
    ("log_unknown.csv", "mac,timestamp,rsu,rssi\n02:00:00:00:00:01,0.1,9,-60\n02:00:00:00:00:01,0.2,8,-60\n"),
    // No `rssi` column: the run stops after the outputs would have been opened.
    ("log_no_rssi.csv", "mac,timestamp,rsu\n02:00:00:00:00:01,0.1,1\n"),
    ("rsus_p0.csv", "rsu,x,y,p0_dbm\n1,0,0,1e308\n2,60,0,\n3,30,16,\n"),
    ("rsus_far.csv", "rsu,x,y\n1,0,0\n2,1e308,0\n3,30,16\n"),
    ("rsus_gamma.csv", "rsu,x,y,gamma\n1,0,0,1e9\n2,60,0,\n3,30,16,\n"),
    ("beacons.csv", "receiver,sender,timestamp,rssi\n1,2,0.5,-80\n2,1,0.5,-80\n3,1,0.5,-75\n1,3,0.5,-75\n"),
    // Results of an earlier run, which a failed run must leave as they are.
    ("earlier_snapshots.csv", "earlier snapshots\n"),
    ("earlier_rejections.csv", "earlier rejections\n"),
    ("truth.csv", "mac,timestamp,x,y\n02:00:00:00:00:01,0.1,10,5\n02:00:00:00:00:01,1.1,20,5\n"),
    // The second row is flagged implausible and 10 km off: it must not enter the metrics.
    (
        "track_flagged.csv",
        "mac,timestamp,x,y,flags\n02:00:00:00:00:01,0.1,11,5,\n02:00:00:00:00:01,1.1,10000,5,implausible\n",
    ),
    ("scenario_dir/keep.txt", "a directory, not a scenario\n"),
];

/// What a case expects.
struct Case {
    /// Names the case in failures.
    name: &'static str,
    /// The arguments (`{d}` is replaced by the case's directory).
    args: &'static [&'static str],
    /// The exit status.
    status: i32,
    /// Fragments stderr (or, for a successful run, stdout or stderr) must contain.
    expect: &'static [&'static str],
    /// Fixture files that must be unchanged afterwards.
    unchanged: &'static [&'static str],
    /// Files that must not exist afterwards.
    absent: &'static [&'static str],
}

const LOGS: [&str; 4] = ["rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv"];

const CASES: &[Case] = &[
    // ---- An output that is an input is refused before anything is opened.
    Case {
        name: "match --out is the vehicle log",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/vehicle_log.csv", "--out", "{d}/vehicle_log.csv"],
        status: 1,
        expect: &["--out", "--log", "same file"],
        unchanged: &LOGS,
        absent: &[],
    },
    Case {
        name: "match --rejections is the RSU log",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--rsu-log",
            "{d}/rsu_log.csv",
            "--out",
            "{d}/s.csv",
            "--rejections",
            "{d}/rsu_log.csv",
        ],
        status: 1,
        expect: &["--rejections", "--rsu-log"],
        unchanged: &LOGS,
        absent: &["s.csv"],
    },
    Case {
        name: "match --out is the RSU table through a symbolic link",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/vehicle_log.csv", "--out", "{d}/link_to_rsus.csv"],
        status: 1,
        expect: &["--out", "--rsus"],
        unchanged: &LOGS,
        absent: &[],
    },
    Case {
        name: "match --out and --rejections are one file",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--out",
            "{d}/earlier_snapshots.csv",
            "--rejections",
            "{d}/earlier_snapshots.csv",
        ],
        status: 1,
        expect: &["--rejections", "--out"],
        unchanged: &["earlier_snapshots.csv"],
        absent: &[],
    },
    Case {
        name: "simulate over its own --scenario file",
        args: &["simulate", "--scenario", "{d}/out/scenario.toml", "--out", "{d}/out"],
        status: 1,
        expect: &["--scenario", "same file"],
        unchanged: &["out/scenario.toml"],
        absent: &[],
    },
    // ---- Atomic outputs: a failed run leaves earlier files and no temporary file.
    Case {
        name: "a failed match leaves earlier --out and --rejections files",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--log",
            "{d}/log_no_rssi.csv",
            "--out",
            "{d}/earlier_snapshots.csv",
            "--rejections",
            "{d}/earlier_rejections.csv",
        ],
        status: 1,
        expect: &["rssi"],
        unchanged: &["earlier_snapshots.csv", "earlier_rejections.csv"],
        absent: &[],
    },
    Case {
        name: "match --out a directory",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/vehicle_log.csv", "--out", "{d}/scenario_dir"],
        status: 1,
        expect: &["is a directory"],
        unchanged: &["scenario_dir/keep.txt"],
        absent: &["scenario_dir.partial"],
    },
    Case {
        name: "match --out /dev/full fails and leaves the device",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/vehicle_log.csv", "--out", "/dev/full"],
        status: 1,
        expect: &["/dev/full"],
        unchanged: &[],
        absent: &[],
    },
    Case {
        name: "match --out - writes standard output",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/vehicle_log.csv", "--out", "-"],
        status: 0,
        expect: &["mac,timestamp,rsu,rssi,sources,locatable", "matching report"],
        unchanged: &LOGS,
        absent: &["-"],
    },
    // ---- No result is not a success.
    Case {
        name: "match where every record is rejected",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/log_unknown.csv",
            "--out",
            "{d}/earlier_snapshots.csv",
        ],
        status: 1,
        expect: &["no snapshot", "--allow-empty"],
        unchanged: &["earlier_snapshots.csv"],
        absent: &[],
    },
    Case {
        name: "match --allow-empty accepts it",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/log_unknown.csv",
            "--out",
            "{d}/s.csv",
            "--allow-empty",
        ],
        status: 0,
        expect: &["unknown RSU: 2"],
        unchanged: &[],
        absent: &[],
    },
    Case {
        name: "match --strict with a rejection writes nothing",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--log",
            "{d}/log_unknown.csv",
            "--out",
            "{d}/earlier_snapshots.csv",
            "--strict",
        ],
        status: 1,
        expect: &["--strict"],
        unchanged: &["earlier_snapshots.csv"],
        absent: &[],
    },
    // ---- One tolerance rule.
    Case {
        name: "match --tolerance-ms 0",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--out",
            "{d}/s.csv",
            "--tolerance-ms",
            "0",
        ],
        status: 1,
        expect: &["--tolerance-ms", "> 0"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    Case {
        name: "match --tolerance-ms NaN",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--out",
            "{d}/s.csv",
            "--tolerance-ms",
            "NaN",
        ],
        status: 1,
        expect: &["--tolerance-ms"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    // ---- Timestamps that cannot be seconds.
    Case {
        name: "match of a log in Unix milliseconds",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/log_ms.csv", "--out", "{d}/s.csv"],
        status: 1,
        expect: &["log_ms.csv, line 2", "milliseconds", "--time-unit ms"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    Case {
        name: "match --time-unit ms reads it",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/log_ms.csv",
            "--out",
            "{d}/s.csv",
            "--time-unit",
            "ms",
        ],
        status: 0,
        expect: &["snapshots: 2 (2 locatable"],
        unchanged: &["log_ms.csv"],
        absent: &[],
    },
    // ---- --tmp-dir gets its real reason.
    Case {
        name: "match --tmp-dir /proc",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--out",
            "{d}/s.csv",
            "--tmp-dir",
            "/proc",
        ],
        status: 1,
        expect: &["--tmp-dir /proc"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    Case {
        name: "match --tmp-dir that does not exist",
        args: &[
            "match",
            "--rsus",
            "{d}/rsus.csv",
            "--log",
            "{d}/vehicle_log.csv",
            "--out",
            "{d}/s.csv",
            "--tmp-dir",
            "{d}/nope",
        ],
        status: 1,
        expect: &["--tmp-dir", "No such file"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    // ---- Implausible parameters are refused with the accepted range, file and line.
    Case {
        name: "an RSU table with p0_dbm = 1e308 (match)",
        args: &["match", "--rsus", "{d}/rsus_p0.csv", "--log", "{d}/vehicle_log.csv", "--out", "{d}/s.csv"],
        status: 1,
        expect: &["rsus_p0.csv:2", "p0_dbm", "1e308", "[-200, 100]"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    Case {
        name: "an RSU table with p0_dbm = 1e308 (calibrate)",
        args: &["calibrate", "--rsus", "{d}/rsus_p0.csv", "--beacons", "{d}/beacons.csv", "--p0", "-40"],
        status: 1,
        expect: &["rsus_p0.csv:2", "[-200, 100]"],
        unchanged: &[],
        absent: &[],
    },
    Case {
        name: "an RSU 1e308 m away",
        args: &["match", "--rsus", "{d}/rsus_far.csv", "--log", "{d}/vehicle_log.csv", "--out", "{d}/s.csv"],
        status: 1,
        expect: &["rsus_far.csv:3", "`x`", "1e308"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    Case {
        name: "an RSU table with gamma = 1e9",
        args: &["calibrate", "--rsus", "{d}/rsus_gamma.csv", "--beacons", "{d}/beacons.csv", "--p0", "-40"],
        status: 1,
        expect: &["rsus_gamma.csv:2", "gamma", "(0, 20]"],
        unchanged: &[],
        absent: &[],
    },
    Case {
        name: "calibrate --p0 1e308",
        args: &["calibrate", "--rsus", "{d}/rsus.csv", "--beacons", "{d}/beacons.csv", "--p0", "1e308"],
        status: 1,
        expect: &["--p0 1e308", "[-200, 100]"],
        unchanged: &[],
        absent: &[],
    },
    Case {
        name: "calibrate --trim-k 0 names --no-trim",
        args: &["calibrate", "--rsus", "{d}/rsus.csv", "--beacons", "{d}/beacons.csv", "--p0", "-40", "--trim-k", "0"],
        status: 1,
        expect: &["--trim-k", "--no-trim"],
        unchanged: &[],
        absent: &[],
    },
    Case {
        name: "calibrate --gamma -3",
        args: &["calibrate", "--rsus", "{d}/rsus.csv", "--beacons", "{d}/beacons.csv", "--p0", "-40", "--gamma", "-3"],
        status: 1,
        expect: &["--gamma -3", "(0, 20]"],
        unchanged: &[],
        absent: &[],
    },
    // ---- simulate refuses runs beyond its memory budget before allocating.
    Case {
        name: "simulate --road-length-m 1e9",
        args: &["simulate", "--scenario", "tunnel", "--road-length-m", "1e9", "--out", "{d}/sim"],
        status: 1,
        expect: &["memory", "budget"],
        unchanged: &[],
        absent: &["sim/vehicle_log.csv"],
    },
    Case {
        name: "simulate --vehicles 1000000",
        args: &["simulate", "--scenario", "tunnel", "--vehicles", "1000000", "--out", "{d}/sim"],
        status: 1,
        expect: &["memory", "1e6 vehicle(s)"],
        unchanged: &[],
        absent: &["sim/vehicle_log.csv"],
    },
    Case {
        name: "simulate --speed-kmh 1e-300",
        args: &["simulate", "--scenario", "tunnel", "--speed-kmh", "1e-300", "--out", "{d}/sim"],
        status: 1,
        expect: &["memory", "instants"],
        unchanged: &[],
        absent: &["sim/vehicle_log.csv"],
    },
    Case {
        name: "simulate --speed-kmh 1e300",
        args: &["simulate", "--scenario", "tunnel", "--speed-kmh", "1e300", "--out", "{d}/sim"],
        status: 1,
        expect: &["speed_kmh", "1e300", "(0, 500]"],
        unchanged: &[],
        absent: &["sim/vehicle_log.csv"],
    },
    Case {
        name: "simulate --scenario <directory>",
        args: &["simulate", "--scenario", "{d}/scenario_dir", "--out", "{d}/sim"],
        status: 1,
        expect: &["is a directory"],
        unchanged: &["scenario_dir/keep.txt"],
        absent: &["sim/vehicle_log.csv"],
    },
    // ---- Clear errors.
    Case {
        name: "a missing file says why once",
        args: &["match", "--rsus", "{d}/rsus.csv", "--log", "{d}/nope.csv", "--out", "{d}/s.csv"],
        status: 1,
        expect: &["nope.csv: No such file or directory (os error 2)"],
        unchanged: &[],
        absent: &["s.csv"],
    },
    // ---- evaluate keeps flagged rows out of the metrics.
    Case {
        name: "evaluate reports implausible rows apart",
        args: &["evaluate", "--track", "{d}/track_flagged.csv", "--truth", "{d}/truth.csv", "--convention", "standard"],
        status: 0,
        expect: &["paired 1 estimates", "1 track rows flagged implausible", "ALE       1.0000 m"],
        unchanged: &["track_flagged.csv"],
        absent: &[],
    },
];

/// A fresh copy of the fixture (with a symbolic link to the RSU table and an earlier
/// simulation whose `scenario.toml` serves as an input).
fn fixture(name: &str) -> PathBuf {
    let d = temp_dir("adversarial", name);
    for (path, text) in FIXTURE {
        let p = d.join(path);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).unwrap();
        }
        std::fs::write(p, text).unwrap();
    }
    std::os::unix::fs::symlink(d.join("rsus.csv"), d.join("link_to_rsus.csv")).unwrap();
    std::fs::create_dir_all(d.join("out")).unwrap();
    std::fs::write(d.join("out/scenario.toml"), "[road]\nlength_m = 200.0\n").unwrap();
    d
}

fn snapshot(d: &Path, files: &[&str]) -> Vec<(String, Vec<u8>)> {
    files.iter().map(|f| ((*f).to_owned(), std::fs::read(d.join(f)).unwrap())).collect()
}

/// Names of the temporary files our outputs use (`.cv2x-loca-*`), anywhere in `d`.
fn leftovers(d: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![d.to_owned()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(".cv2x-loca-") || name.ends_with(".partial") {
                out.push(e.path());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(e.path());
            }
        }
    }
    out
}

#[test]
fn every_hostile_case_gets_its_status_message_and_leaves_files_intact() {
    let mut failures = Vec::new();
    for (k, case) in CASES.iter().enumerate() {
        let d = fixture(&format!("case{k}"));
        let ds = d.to_str().unwrap();
        let args: Vec<String> = case.args.iter().map(|a| a.replace("{d}", ds)).collect();
        let before = snapshot(&d, case.unchanged);
        let out = cv2x_loca().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let stdout = String::from_utf8_lossy(&out.stdout);
        let both = format!("{stdout}{stderr}");
        let mut why = Vec::new();
        if out.status.code() != Some(case.status) {
            why.push(format!("exit {:?}, expected {}", out.status.code(), case.status));
        }
        if both.contains("panicked") {
            why.push("panicked".to_owned());
        }
        let haystack = if case.status == 0 { &both } else { &stderr.to_string() };
        for e in case.expect {
            if !haystack.contains(e) {
                why.push(format!("`{e}` missing"));
            }
        }
        // "… (os error 2): No such file …": a reason said twice.
        if stderr.matches("(os error").count() > 1 {
            why.push("an OS error is printed twice".to_owned());
        }
        for (f, bytes) in &before {
            if std::fs::read(d.join(f)).ok().as_ref() != Some(bytes) {
                why.push(format!("{f} changed"));
            }
        }
        for f in case.absent {
            if d.join(f).exists() {
                why.push(format!("{f} exists"));
            }
        }
        let left = leftovers(&d);
        if !left.is_empty() {
            why.push(format!("temporary files left: {left:?}"));
        }
        if !why.is_empty() {
            failures.push(format!("{}: {}\n  args: {args:?}\n  stderr: {stderr}", case.name, why.join("; ")));
        }
        let _ = std::fs::remove_dir_all(&d);
    }
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), CASES.len(), failures.join("\n"));
}

#[test]
fn a_device_output_stays_a_device() {
    let d = fixture("device");
    let _ = run(&[
        "match",
        "--rsus",
        d.join("rsus.csv").to_str().unwrap(),
        "--log",
        d.join("vehicle_log.csv").to_str().unwrap(),
        "--out",
        "/dev/null",
    ]);
    let _ = run(&[
        "match",
        "--rsus",
        d.join("rsus.csv").to_str().unwrap(),
        "--log",
        d.join("vehicle_log.csv").to_str().unwrap(),
        "--out",
        "/dev/full",
    ]);
    for dev in ["/dev/null", "/dev/full"] {
        assert!(!std::fs::metadata(dev).unwrap().is_file(), "{dev} became a regular file");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Runs `args` with standard output a pipe whose reader has already gone (`… | head`).
fn with_closed_stdout(args: &[String]) -> std::process::Output {
    let mut child = cv2x_loca().args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take()); // the reader closes before anything is written
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_standard_output_ends_quietly() {
    let d = fixture("pipe");
    let p = |f: &str| d.join(f).to_str().unwrap().to_owned();
    let commands: Vec<Vec<String>> = vec![
        vec!["methods".into()],
        vec![
            "calibrate".into(),
            "--rsus".into(),
            p("rsus.csv"),
            "--beacons".into(),
            p("beacons.csv"),
            "--p0".into(),
            "-40".into(),
        ],
        vec![
            "match".into(),
            "--rsus".into(),
            p("rsus.csv"),
            "--log".into(),
            p("vehicle_log.csv"),
            "--out".into(),
            p("s.csv"),
        ],
        vec![
            "match".into(),
            "--rsus".into(),
            p("rsus.csv"),
            "--log".into(),
            p("vehicle_log.csv"),
            "--out".into(),
            "-".into(),
        ],
        vec!["evaluate".into(), "--track".into(), p("track_flagged.csv"), "--truth".into(), p("truth.csv")],
        vec![
            "simulate".into(),
            "--scenario".into(),
            "tunnel".into(),
            "--road-length-m".into(),
            "200".into(),
            "--out".into(),
            p("sim"),
        ],
    ];
    for args in &commands {
        let out = with_closed_stdout(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{args:?}: {err}");
    }
    // Written before the report, the snapshots are complete.
    let snapshots = std::fs::read_to_string(d.join("s.csv")).unwrap();
    assert_eq!(snapshots.lines().count(), 1 + 6, "{snapshots}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_spill_files_of_a_match_are_removed_after_the_run() {
    // A one-record sort buffer spills a run file per record; none may remain in --tmp-dir.
    let d = fixture("spill");
    let tmp = d.join("tmp");
    std::fs::create_dir_all(&tmp).unwrap();
    let p = |f: &Path| f.to_str().unwrap().to_owned();
    let out = Command::new(env!("CARGO_BIN_EXE_cv2x-loca"))
        .args(["match", "--rsus", &p(&d.join("rsus.csv")), "--log", &p(&d.join("vehicle_log.csv")), "--out"])
        .arg(d.join("s.csv"))
        .args(["--sort-buffer", "1", "--tmp-dir", &p(&tmp)])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_dir(&tmp).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(&d);
}
