//! End-to-end tests of `cv2x-loca localize` and `cv2x-loca methods`: simulate → localize
//! → evaluate with the README's commands, every method by name, configuration
//! precedence, and bad input.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::*;

fn simulated(name: &str) -> PathBuf {
    simulated_elevated("localize", name)
}

fn localize(dir: &Path, extra: &[&str]) -> Output {
    localize_files(dir, SIMULATED_INPUTS, extra)
}

/// [`localize`], which must succeed: its standard error.
fn localize_ok(dir: &Path, extra: &[&str]) -> String {
    let out = localize(dir, extra);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    stderr
}

fn ale(dir: &Path, track: &str) -> f64 {
    let out = run(&[
        "evaluate",
        "--track",
        dir.join(track).to_str().unwrap(),
        "--truth",
        dir.join("truth.csv").to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["standard"]["ale_m"].as_f64().unwrap_or_else(|| panic!("no standard.ale_m in {v}"))
}

#[test]
fn simulate_localize_evaluate_gives_a_track_better_than_the_coarse_fixes() {
    let dir = simulated("e2e");
    let out_path = dir.join("track.csv");
    let out = localize(&dir, &["--out", out_path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&out_path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "mac,timestamp,x,y,var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags"
    );
    let first: Vec<&str> = lines.next().unwrap().split(',').collect();
    // Without --method: the most accurate method of the reproduction.
    assert_eq!(first[9], "CV2X-LOCA-RSS");
    assert_eq!(first[11].split(';').count(), 3, "N = 3 RSUs heard");
    // One row per instant: 300 m at 25 km/h and 0.1 s.
    assert_eq!(text.lines().count() - 1, 433);

    // The coarse fixes alone (the SDP+C-RSU ablation) are clearly worse than the track.
    let coarse_path = dir.join("coarse.csv");
    assert!(localize(&dir, &["--method", "SDP+C-RSU", "--out", coarse_path.to_str().unwrap()]).status.success());
    let (track, coarse) = (ale(&dir, "track.csv"), ale(&dir, "coarse.csv"));
    assert!(track < coarse, "track {track} vs coarse {coarse}");
}

#[test]
fn every_listed_method_runs_from_the_cli() {
    let dir = simulated("methods");
    let listing = run(&["methods"]);
    assert!(listing.status.success());
    let names: Vec<String> = String::from_utf8_lossy(&listing.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
        .collect();
    // Table III's twelve, CV2X-LOCA-tuned, -authors, -RSS and -RSS-road, and the three
    // ablations.
    assert_eq!(names.len(), 19);
    // The simulated road (y from 0 to 14 m along x) for CV2X-LOCA-RSS-road; every other
    // method is run without one (a road given to a method that ignores it is an error).
    let road = dir.join("road.csv");
    std::fs::write(&road, "x,y\n0,7\n300,7\n").unwrap();
    // Calibration pairs for GRNN-UKF and CF-LS-UKF: the reference curve, noise-free.
    let calibration = dir.join("pairs.csv");
    let mut pairs = String::from("rssi,distance\n");
    for d in [1.0f64, 2.0, 5.0, 10.0, 20.0, 40.0, 70.0, 100.0] {
        pairs.push_str(&format!("{},{d}\n", -25.0 - 27.0 * d.log10()));
    }
    std::fs::write(&calibration, pairs).unwrap();
    for name in &names {
        let out_path = dir.join(format!("{name}.csv"));
        let truth = dir.join("truth.csv");
        let mut args = vec![
            "--method",
            name,
            "--truth",
            truth.to_str().unwrap(),
            "--calibration",
            calibration.to_str().unwrap(),
            "--out",
            out_path.to_str().unwrap(),
        ];
        if name == "CV2X-LOCA-RSS-road" {
            args.extend(["--road", road.to_str().unwrap(), "--road-width-m", "14"]);
        }
        let out = localize(&dir, &args);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&out_path).unwrap();
        assert_eq!(text.lines().count() - 1, 433, "{name}: one row per instant");
        let second = text.lines().nth(1).unwrap();
        assert!(
            second.contains(name.as_str()) || second.ends_with("no_position") || second.contains(",WCL,"),
            "{name}: {second}"
        );
    }
}

#[test]
fn flags_win_over_the_config_file_and_unknown_keys_name_their_line() {
    let dir = simulated("config");
    let config = dir.join("pipeline.toml");
    std::fs::write(&config, "method = \"WCL\"\n").unwrap();
    let out_path = dir.join("t.csv");
    let from_file = localize(&dir, &["--config", config.to_str().unwrap(), "--out", out_path.to_str().unwrap()]);
    assert!(from_file.status.success(), "{}", String::from_utf8_lossy(&from_file.stderr));
    assert!(std::fs::read_to_string(&out_path).unwrap().lines().nth(1).unwrap().contains(",WCL,"));
    let flag =
        localize(&dir, &["--config", config.to_str().unwrap(), "--method", "LLS", "--out", out_path.to_str().unwrap()]);
    assert!(flag.status.success());
    assert!(std::fs::read_to_string(&out_path).unwrap().lines().nth(1).unwrap().contains(",LLS,"));

    // A [pipeline] section with a method that has no pipeline stages would be ignored:
    // it is rejected instead.
    std::fs::write(&config, "method = \"WCL\"\n[pipeline]\npreset = \"tuned\"\n").unwrap();
    fails_with(
        &localize(&dir, &["--config", config.to_str().unwrap(), "--out", out_path.to_str().unwrap()]),
        &["[pipeline]", "WCL"],
    );

    // A preset's rows are named by the preset, and switching a stage off names the
    // ablation that ran.
    for (toml, method) in [
        ("[pipeline]\npreset = \"tuned\"\n", "CV2X-LOCA-tuned"),
        ("[pipeline]\npreset = \"tuned\"\ntracking = false\n", "SDP+C-RSU"),
        ("[pipeline]\ncorrection = false\n", "SDP+UKF"),
    ] {
        std::fs::write(&config, toml).unwrap();
        let out = localize(&dir, &["--config", config.to_str().unwrap(), "--out", out_path.to_str().unwrap()]);
        assert!(out.status.success(), "{toml}: {}", String::from_utf8_lossy(&out.stderr));
        let row = std::fs::read_to_string(&out_path).unwrap().lines().nth(1).unwrap().to_owned();
        assert_eq!(row.split(',').nth(9), Some(method), "{toml}: {row}");
    }

    std::fs::write(&config, "[pipeline]\npreset = \"tuned\"\nsmoothing = 3\n").unwrap();
    fails_with(
        &localize(&dir, &["--config", config.to_str().unwrap(), "--out", out_path.to_str().unwrap()]),
        &["line 3", "smoothing"],
    );
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let dir = simulated("bad");
    let out_path = dir.join("t.csv");
    let o = out_path.to_str().unwrap();
    fails_with(&localize(&dir, &["--method", "NOPE", "--out", o]), &["unknown method `NOPE`", "CV2X-LOCA"]);
    fails_with(&localize(&dir, &["--method", "ML-True", "--out", o]), &["truth"]);
    // GRNN-UKF without --calibration: the beacons calibrate it, and it says so …
    let from_beacons = localize(&dir, &["--method", "GRNN-UKF", "--out", o]);
    assert!(from_beacons.status.success(), "{}", String::from_utf8_lossy(&from_beacons.stderr));
    assert!(String::from_utf8_lossy(&from_beacons.stderr).contains("beacon pairs"));
    // … and without beacons either, it names the flag.
    let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let no_beacons = run(&[
        "localize",
        "--rsus",
        &p("rsus.csv"),
        "--log",
        &p("vehicle_log.csv"),
        "--gamma",
        "2.7",
        "--method",
        "GRNN-UKF",
        "--out",
        o,
    ]);
    fails_with(&no_beacons, &["--calibration"]);
    // A missing input of the method is found before any log is read.
    let before_logs =
        run(&["localize", "--rsus", "/nonexistent/rsus.csv", "--log", "x.csv", "--method", "ML-True", "--out", o]);
    fails_with(&before_logs, &["--truth"]);
    assert!(!String::from_utf8_lossy(&before_logs.stderr).contains("nonexistent"));
    fails_with(&localize(&dir, &["--tolerance-ms", "-5", "--out", o]), &["tolerance"]);
    let missing = run(&["localize", "--rsus", "/nonexistent/rsus.csv", "--log", "x.csv", "--gamma", "3", "--out", o]);
    fails_with(&missing, &["/nonexistent/rsus.csv"]);
    // RSUs without p0_dbm need --p0.
    let rsus = dir.join("rsus_nop0.csv");
    std::fs::write(&rsus, "rsu,x,y\n0,0,0\n1,30,16\n2,60,0\n").unwrap();
    let log = dir.join("vehicle_log.csv");
    let out = run(&[
        "localize",
        "--rsus",
        rsus.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
        "--gamma",
        "3",
        "--out",
        o,
    ]);
    fails_with(&out, &["--p0", "rsus_nop0.csv:2"]);
}

/// Every key of the `--config` file changes the track it names (or, for `fallback`,
/// which only acts on a failed coarse fix, is covered by the facade's unit tests):
/// each case runs the same logs with a configuration that differs from a reference one
/// in that key alone, and the track must differ.
#[test]
fn every_config_key_changes_the_output() {
    let dir = simulated("keys");
    // An RSU table without p0_dbm, so that the nominal P0 of the file is used.
    let table = std::fs::read_to_string(dir.join("rsus.csv")).unwrap();
    let stripped: String =
        table.lines().map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_owned() + "\n").collect();
    assert!(stripped.starts_with("rsu,x,y\n"), "{stripped}");
    std::fs::write(dir.join("rsus_nop0.csv"), stripped).unwrap();
    let track = |name: &str, config: &str| -> String {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, config).unwrap();
        let out_path = dir.join(format!("{name}.csv"));
        let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
        let out = run(&[
            "localize",
            "--rsus",
            &p("rsus_nop0.csv"),
            "--log",
            &p("vehicle_log.csv"),
            "--rsu-log",
            &p("rsu_log.csv"),
            "--beacons",
            &p("beacons.csv"),
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out_path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        std::fs::read_to_string(&out_path).unwrap()
    };
    let base = "p0_dbm = -25.0\ngamma = 2.7\n";
    let reference = track("reference", base);
    let ekf = format!("{base}method = \"LS-EKF\"\n");
    // CV2X-LOCA replaces the nominal γ of every RSU by its C-RSU estimate: the nominal
    // γ matters to the methods without stage 3.
    let lls = format!("{base}method = \"LLS\"\n");
    for (key, config, against) in [
        ("method", format!("{base}method = \"LLS\"\n"), None),
        ("p0_dbm", "p0_dbm = -30.0\ngamma = 2.7\n".to_owned(), None),
        ("gamma", "p0_dbm = -25.0\ngamma = 3.2\nmethod = \"LLS\"\n".to_owned(), Some(lls.clone())),
        ("sigma_db", format!("{ekf}sigma_db = 6.0\n"), Some(ekf.clone())),
        ("tolerance_ms", format!("{base}tolerance_ms = 0.5\n"), None),
        ("preset", format!("{base}[pipeline]\npreset = \"tuned\"\n"), None),
        ("correction", format!("{base}[pipeline]\ncorrection = false\n"), None),
        ("correction_method", format!("{base}[pipeline]\ncorrection_method = \"least_squares\"\n"), None),
        ("penalty", format!("{base}[pipeline]\npenalty = \"l2\"\n"), None),
        ("tracking", format!("{base}[pipeline]\ntracking = false\n"), None),
        ("tracker", format!("{base}[pipeline]\ntracker = \"cvlc\"\n"), None),
        ("gate_probability", format!("{base}[pipeline]\ngate_probability = 0.9\n"), None),
        // Bounds every fitted γ̂ (about 2.7 here) crosses: clamped, so the track moves.
        ("gamma_min", format!("{base}[pipeline]\ngamma_min = 4.0\n"), None),
        ("gamma_max", format!("{base}[pipeline]\ngamma_max = 2.0\n"), None),
    ] {
        let against = against.map_or_else(|| reference.clone(), |c| track(&format!("{key}-ref"), &c));
        // (Compared as a bool: the tracks are too long for an assertion message.)
        assert!(track(key, &config) != against, "`{key}` did not change the track");
    }
}

/// `--rssi-min` and `--max-rsus` drop readings, say how many, and change the track.
#[test]
fn reading_selection_drops_and_counts() {
    let dir = simulated("selection");
    let out_path = dir.join("t.csv");
    let o = out_path.to_str().unwrap();
    let plain = localize(&dir, &["--method", "LLS", "--out", o]);
    assert!(plain.status.success());
    let before = std::fs::read_to_string(&out_path).unwrap();
    // Two of the three readings per instant: LLS needs three, so every instant is
    // skipped — and the run fails unless asked otherwise.
    let two = localize(&dir, &["--method", "LLS", "--max-rsus", "2", "--out", o]);
    fails_with(&two, &["no position", "--allow-empty"]);
    let dropped = |out: &Output, what: &str| -> u64 {
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        let line = err.lines().find(|l| l.contains("readings dropped")).unwrap_or_else(|| panic!("{err}")).to_owned();
        let n: Vec<u64> = line.split_whitespace().filter_map(|w| w.parse().ok()).collect();
        if what == "floor" { n[0] } else { n[1] }
    };
    assert_eq!(dropped(&two, "max"), 433, "one reading of each of the 433 instants");
    // The default keeps the 4 strongest for LLS: with 3 heard, nothing is dropped.
    assert_eq!((dropped(&plain, "floor"), dropped(&plain, "max")), (0, 0));
    let floor = localize(&dir, &["--method", "LLS", "--rssi-min", "-75", "--allow-empty", "--out", o]);
    assert!(floor.status.success(), "{}", String::from_utf8_lossy(&floor.stderr));
    assert!(dropped(&floor, "floor") > 0);
    assert_ne!(std::fs::read_to_string(&out_path).unwrap(), before);
}

/// Either side's log alone is enough: the RSU log without the vehicle log.
#[test]
fn the_rsu_log_alone_localizes() {
    let dir = simulated("rsu-only");
    let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let out = run(&[
        "localize",
        "--rsus",
        &p("rsus.csv"),
        "--rsu-log",
        &p("rsu_log.csv"),
        "--gamma",
        "2.7",
        "--method",
        "CV2X-LOCA-tuned",
        "--out",
        &p("t.csv"),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(dir.join("t.csv")).unwrap().lines().count() - 1, 433);
    // Neither log: a usage error naming the flag.
    let none = run(&["localize", "--rsus", &p("rsus.csv"), "--gamma", "2.7", "--out", &p("u.csv")]);
    assert_eq!(none.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&none.stderr).contains("--log"));
}

/// Without `--gamma`, the nominal exponent is fitted on the beacons and the report says
/// so; GRNN-UKF, which learns RSS → distance from pairs, needs neither `--gamma` nor
/// `--p0`.
#[test]
fn the_nominal_gamma_comes_from_the_beacons_when_not_given() {
    let dir = simulated("fit-gamma");
    let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let base = ["--rsus", &p("rsus.csv"), "--log", &p("vehicle_log.csv"), "--beacons", &p("beacons.csv")];
    let out = run(&[&["localize", "--method", "SDP", "--out", &p("t.csv")][..], &base[..]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let line = err.lines().find(|l| l.contains("fitted on")).unwrap_or_else(|| panic!("{err}")).to_owned();
    // The elevated preset's γ is about 2.7 (its RSUs' exponents spread around it).
    let gamma: f64 =
        line.split("γ = ").nth(1).and_then(|r| r.split_whitespace().next()).and_then(|g| g.parse().ok()).unwrap();
    assert!((2.0..3.5).contains(&gamma), "{line}");
    let rsus_nop0 = dir.join("nop0.csv");
    let table = std::fs::read_to_string(dir.join("rsus.csv")).unwrap();
    let stripped: String = table.lines().map(|l| l.rsplit_once(',').map_or(l, |(h, _)| h).to_owned() + "\n").collect();
    std::fs::write(&rsus_nop0, stripped).unwrap();
    let grnn = run(&[
        "localize",
        "--method",
        "GRNN-UKF",
        "--rsus",
        rsus_nop0.to_str().unwrap(),
        "--log",
        &p("vehicle_log.csv"),
        "--beacons",
        &p("beacons.csv"),
        "--out",
        &p("g.csv"),
    ]);
    assert!(grnn.status.success(), "{}", String::from_utf8_lossy(&grnn.stderr));
}

#[test]
fn smooth_flags_every_row_and_is_refused_by_methods_without_a_smoother() {
    let dir = simulated("smooth");
    let (causal, smoothed) = (dir.join("causal.csv"), dir.join("smoothed.csv"));
    let out = localize(&dir, &["--out", causal.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = localize(&dir, &["--smooth", "--out", smoothed.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&smoothed).unwrap();
    assert!(
        text.lines().skip(1).all(|l| l.ends_with("smoothed") || l.contains("smoothed|") || l.contains("|smoothed"))
    );
    assert!(!std::fs::read_to_string(&causal).unwrap().contains("smoothed"));
    assert!(ale(&dir, "smoothed.csv") < ale(&dir, "causal.csv"));
    let out = localize(&dir, &["--method", "LLS", "--smooth", "--out", dir.join("x.csv").to_str().unwrap()]);
    fails_with(&out, &["--smooth", "LLS has no smoother"]);
}

#[test]
fn the_particle_start_is_an_option_of_the_raw_rss_tracker_and_reproducible() {
    let dir = simulated("particles");
    let path = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let ok = |extra: &[&str]| localize_ok(&dir, extra);
    ok(&["--out", &path("bank.csv")]);
    ok(&["--particle-start", "--out", &path("pf1.csv")]);
    ok(&["--particle-start", "--out", &path("pf2.csv")]);
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    // Seeded per vehicle: the same track on every run; another start than the bank's.
    assert_eq!(read("pf1.csv"), read("pf2.csv"));
    assert_ne!(read("pf1.csv"), read("bank.csv"));
    assert_eq!(read("pf1.csv").lines().count(), read("bank.csv").lines().count());
    // With the road (no lateral mirror, which either start may meet later by chance) the
    // two starts settle on the same track: the particle start is a start, not another
    // filter (measured when written: ALE 0.97 m against the bank's 0.94 m).
    std::fs::write(dir.join("road.csv"), "x,y\n0,7\n300,7\n").unwrap();
    let road = ["--road", &path("road.csv"), "--road-width-m", "14"];
    ok(&[&road[..], &["--out", &path("bank_road.csv")]].concat());
    ok(&[&road[..], &["--particle-start", "--out", &path("pf_road.csv")]].concat());
    let (bank, pf) = (ale(&dir, "bank_road.csv"), ale(&dir, "pf_road.csv"));
    assert!(pf < 1.3 * bank, "ALE {pf} m with the particle start, {bank} m with the bank");
    // Other methods refuse it rather than ignore it.
    let refused = localize(&dir, &["--method", "CV2X-LOCA", "--particle-start", "--out", &path("x.csv")]);
    fails_with(&refused, &["--particle-start", "CV2X-LOCA", "no particle-filter start"]);
    assert!(!dir.join("x.csv").exists());
}

#[test]
fn the_mirror_hypothesis_is_an_option_of_the_raw_rss_tracker_and_reproducible() {
    let dir = simulated("mirror");
    let path = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let ok = |extra: &[&str]| localize_ok(&dir, extra);
    ok(&["--out", &path("default.csv")]);
    ok(&["--mirror-hypothesis", "--out", &path("mirror1.csv")]);
    ok(&["--mirror-hypothesis", "--out", &path("mirror2.csv")]);
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    // No randomness: the same bytes on every run; the switch reaches the tracker (beside
    // the near RSU row a mirror pair lives now and then, and moves the estimate).
    assert_eq!(read("mirror1.csv"), read("mirror2.csv"));
    assert_ne!(read("mirror1.csv"), read("default.csv"));
    let lines = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap().lines().count();
    assert_eq!(lines("mirror1.csv"), lines("default.csv"));
    // Other methods refuse it rather than ignore it, before writing anything.
    let refused = localize(&dir, &["--method", "CV2X-LOCA-tuned", "--mirror-hypothesis", "--out", &path("x.csv")]);
    fails_with(&refused, &["--mirror-hypothesis", "CV2X-LOCA-tuned", "no mirror hypothesis"]);
    assert!(!dir.join("x.csv").exists());
    // The help says what it does, that it is opt-in, and where it is measured.
    let help = run(&["localize", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    for needle in ["--mirror-hypothesis", "Opt-in", "docs/tracker.md"] {
        assert!(text.contains(needle), "`{needle}` not in the help");
    }
}

#[test]
fn the_fix_test_is_an_option_of_the_raw_rss_tracker() {
    let dir = simulated("fix-test");
    let path = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let ok = |extra: &[&str]| localize_ok(&dir, extra);
    ok(&["--out", &path("default.csv")]);
    ok(&["--fix-test", "--out", &path("tested.csv")]);
    // A simulated drive without on-board offsets has no lagging track: the test never
    // fires and the output is the default's, byte for byte.
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    assert_eq!(read("tested.csv"), read("default.csv"));
    // Other methods refuse it rather than ignore it, before writing anything.
    let refused = localize(&dir, &["--method", "CV2X-LOCA-tuned", "--fix-test", "--out", &path("x.csv")]);
    fails_with(&refused, &["--fix-test", "CV2X-LOCA-tuned", "no test against the snapshot fixes"]);
    assert!(!dir.join("x.csv").exists());
    let help = run(&["localize", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    for needle in ["--fix-test", "snapshot fixes", "docs/tracker.md"] {
        assert!(text.contains(needle), "`{needle}` not in the help");
    }
}

/// The truth file's rows: (mac, time, x, y).
fn truth_rows(dir: &Path) -> Vec<(String, f64, f64, f64)> {
    let text = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].to_owned(), f[1].parse().unwrap(), f[2].parse().unwrap(), f[3].parse().unwrap())
        })
        .collect()
}

/// The largest error of a track file's positions over the truth's first `seconds`.
fn max_error_over(dir: &Path, track: &str, seconds: f64) -> f64 {
    let truth = truth_rows(dir);
    let at = |t: f64| truth.iter().find(|r| (r.1 - t).abs() < 1e-6).map(|r| (r.2, r.3)).unwrap();
    let end = truth[0].1 + seconds;
    let text = std::fs::read_to_string(dir.join(track)).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<&str>>())
        .filter(|f| !f[2].is_empty() && f[1].parse::<f64>().unwrap() < end)
        .map(|f| {
            let (x, y) = at(f[1].parse().unwrap());
            (f[2].parse::<f64>().unwrap() - x).hypot(f[3].parse::<f64>().unwrap() - y)
        })
        .fold(0.0, f64::max)
}

/// The header of a known-start file (docs/formats.md).
const KNOWN_START_HEADER: &str = "vehicle,time_s,x_m,y_m,vx_mps,vy_mps,position_sigma_m,velocity_sigma_mps";

/// A known-start row at the simulated vehicle's true first state (velocity from the
/// truth's first difference), σ 2 m and 1 m/s.
fn true_start_row(dir: &Path) -> String {
    let truth = truth_rows(dir);
    let (a, b) = (&truth[0], &truth[1]);
    let dt = b.1 - a.1;
    format!("{},{},{},{},{},{},2,1", a.0, a.1, a.2, a.3, (b.2 - a.2) / dt, (b.3 - a.3) / dt)
}

#[test]
fn a_known_start_improves_the_first_seconds_and_is_reproducible() {
    let dir = simulated("known");
    let path = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let ok = |extra: &[&str]| localize_ok(&dir, extra);
    std::fs::write(dir.join("starts.csv"), format!("{KNOWN_START_HEADER}\n{}\n", true_start_row(&dir))).unwrap();
    ok(&["--out", &path("cold.csv")]);
    let stderr = ok(&["--known-start", &path("starts.csv"), "--out", &path("known1.csv")]);
    assert!(!stderr.contains("not applied"), "{stderr}");
    ok(&["--known-start", &path("starts.csv"), "--out", &path("known2.csv")]);
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    // No randomness: the same bytes on every run.
    assert_eq!(read("known1.csv"), read("known2.csv"));
    // The vehicle starts beside the first RSU, outside the RSUs' hull: the cold start's
    // hard case. Started at the truth, the first 3 s are better.
    let (cold, known) = (max_error_over(&dir, "cold.csv", 3.0), max_error_over(&dir, "known1.csv", 3.0));
    assert!(known < cold, "max error over the first 3 s: {known:.2} m with the known start, {cold:.2} m cold");
    // The same instants, each row one vehicle instant.
    let lines = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap().lines().count();
    assert_eq!(lines("known1.csv"), lines("cold.csv"));
    // The help names the flag and its file.
    let help = run(&["localize", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    for needle in ["--known-start", "position_sigma_m", "docs/formats.md"] {
        assert!(text.contains(needle), "`{needle}` not in the help");
    }
}

#[test]
fn a_malformed_known_start_file_names_the_file_and_the_line() {
    let dir = simulated("known_bad");
    let path = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let good = true_start_row(&dir);
    let cases = [
        (
            "number.csv",
            format!("{KNOWN_START_HEADER}\n{good}\nobu-2,0,1,x,7,0,2,1\n"),
            ":3:",
            "`y_m` = `x`: not a number",
        ),
        (
            "column.csv",
            "vehicle,time_s,x_m,y_m,vx_mps,position_sigma_m,velocity_sigma_mps\n".to_owned(),
            "column.csv",
            "no `vy_mps` column",
        ),
        (
            "sigma.csv",
            format!("{KNOWN_START_HEADER}\nobu-2,0,1,2,7,0,0,1\n"),
            ":2:",
            "`position_sigma_m` = 0 must be > 0",
        ),
        ("vsigma.csv", format!("{KNOWN_START_HEADER}\nobu-2,0,1,2,7,0,2,-1\n"), ":2:", "must be > 0"),
        (
            "position.csv",
            "vehicle,time_s,vx_mps,vy_mps,position_sigma_m,velocity_sigma_mps\n".to_owned(),
            "position.csv",
            "x_m`,`y_m` or `lat`,`lon",
        ),
    ];
    for (file, text, at, why) in cases {
        std::fs::write(dir.join(file), text).unwrap();
        let out = localize(&dir, &["--known-start", &path(file), "--out", &path("x.csv")]);
        let named = if at.starts_with(':') { format!("{file}{at}") } else { at.to_owned() };
        fails_with(&out, &[&named, why]);
        assert!(!dir.join("x.csv").exists(), "{file}: an output was written");
    }
    // A start after the vehicle's first snapshot: found when the log reaches the vehicle,
    // and named by the file and the start's line.
    let truth = truth_rows(&dir);
    let late = format!("{},{},{},{},7,0,2,1", truth[0].0, truth[0].1 + 1.0, truth[0].2, truth[0].3);
    std::fs::write(dir.join("late.csv"), format!("{KNOWN_START_HEADER}\n\n{late}\n")).unwrap();
    let out = localize(&dir, &["--known-start", &path("late.csv"), "--out", &path("x.csv")]);
    fails_with(&out, &["late.csv:3", "after its first snapshot", &truth[0].0]);
    assert!(!dir.join("x.csv").exists());
}

#[test]
fn a_known_start_is_refused_by_other_methods_and_an_unknown_vehicle_is_reported() {
    let dir = simulated("known_other");
    let path = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    std::fs::write(dir.join("starts.csv"), format!("{KNOWN_START_HEADER}\n{}\n", true_start_row(&dir))).unwrap();
    for method in ["CV2X-LOCA", "CV2X-LOCA-tuned", "LLS"] {
        let out = localize(&dir, &["--method", method, "--known-start", &path("starts.csv"), "--out", &path("x.csv")]);
        fails_with(&out, &["--known-start", "starts.csv", method, "cannot start a track from a known state"]);
        assert!(!dir.join("x.csv").exists());
    }
    // Even a file without rows is refused, not ignored.
    std::fs::write(dir.join("empty.csv"), format!("{KNOWN_START_HEADER}\n")).unwrap();
    let out = localize(&dir, &["--method", "CV2X-LOCA", "--known-start", &path("empty.csv"), "--out", &path("x.csv")]);
    fails_with(&out, &["--known-start", "cannot start a track from a known state"]);
    // With the road (CV2X-LOCA-RSS-road) it is accepted.
    std::fs::write(dir.join("road.csv"), "x,y\n0,7\n300,7\n").unwrap();
    let road = ["--road", &path("road.csv"), "--road-width-m", "14"];
    let out = localize(&dir, &[&road[..], &["--known-start", &path("starts.csv"), "--out", &path("r.csv")]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // A vehicle the logs never name is reported with its line; the run succeeds…
    let text = format!("{KNOWN_START_HEADER}\n{}\nobu-404,0,1,2,7,0,2,1\n", true_start_row(&dir));
    std::fs::write(dir.join("stranger.csv"), text).unwrap();
    let out = localize(&dir, &["--known-start", &path("stranger.csv"), "--out", &path("s.csv")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    for needle in ["stranger.csv", "1 known start(s) not applied", "obu-404 (line 3)"] {
        assert!(stderr.contains(needle), "`{needle}` not in: {stderr}");
    }
    // … and fails with --strict, writing nothing.
    let out = localize(&dir, &["--strict", "--known-start", &path("stranger.csv"), "--out", &path("strict.csv")]);
    fails_with(&out, &["--strict", "stranger.csv", "never name"]);
    assert!(!dir.join("strict.csv").exists());
}
