//! Helpers shared by the command-line tests: temporary directories, running the built
//! binary, and asserting a clean failure.

#![allow(dead_code)] // Each test binary uses its own subset.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh directory under the system temp dir, unique to this test process, the test
/// file (`suite`) and `name`.
pub fn temp_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cv2x-loca-cli-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The built `cv2x-loca` binary.
pub fn cv2x_loca() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cv2x-loca"))
}

/// Runs the binary with `args`.
pub fn run(args: &[&str]) -> Output {
    cv2x_loca().args(args).output().unwrap()
}

/// Asserts a clean failure: exit code 1, a message containing every `needle`, no panic.
pub fn fails_with(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

/// `simulate --scenario elevated --seed 5 --road-length-m 300` into a fresh directory
/// (the small simulated log most command-line tests run on).
pub fn simulated_elevated(suite: &str, name: &str) -> PathBuf {
    let dir = temp_dir(suite, name);
    let out = run(&[
        "simulate",
        "--scenario",
        "elevated",
        "--seed",
        "5",
        "--road-length-m",
        "300",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    dir
}

/// The files `simulate` writes that `localize` reads: RSU table, vehicle log, RSU log,
/// beacons.
pub const SIMULATED_INPUTS: [&str; 4] = ["rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv"];

/// `localize --gamma 2.7` on the RSU table, vehicle log, RSU log and beacons named by
/// `files` in `dir`, with `extra` arguments.
pub fn localize_files(dir: &Path, files: [&str; 4], extra: &[&str]) -> Output {
    let [rsus, log, rsu_log, beacons] = files.map(|f| dir.join(f).to_str().unwrap().to_owned());
    let mut args = vec![
        "localize",
        "--rsus",
        &rsus,
        "--log",
        &log,
        "--rsu-log",
        &rsu_log,
        "--beacons",
        &beacons,
        "--gamma",
        "2.7",
    ];
    args.extend_from_slice(extra);
    run(&args)
}
