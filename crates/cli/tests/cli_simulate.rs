//! End-to-end tests of `cv2x-loca simulate` and `cv2x-loca evaluate`: every preset at 25
//! and 100 km/h into a temporary directory, evaluation of the truth against itself and
//! of a track with a known error, and the exit code and message of each kind of bad input.

use std::path::Path;
use std::process::Output;

mod common;
use common::*;

fn simulate(preset: &str, speed: &str, dir: &Path) -> Output {
    let d = dir.to_str().unwrap();
    run(&["simulate", "--scenario", preset, "--speed-kmh", speed, "--seed", "3", "--road-length-m", "240", "--out", d])
}

fn evaluate_json(track: &Path, truth: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["evaluate", "--track", track.to_str().unwrap(), "--truth", truth.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    path.iter().fold(v, |v, k| &v[*k]).as_f64().unwrap_or_else(|| panic!("{path:?} missing in {v}"))
}

#[test]
fn every_preset_simulates_at_25_and_100_kmh_and_evaluates() {
    let root = temp_dir("simulate", "presets");
    for preset in ["elevated", "urban_forest", "skyscrapers", "tunnel"] {
        for speed in ["25", "100"] {
            let dir = root.join(format!("{preset}-{speed}"));
            let out = simulate(preset, speed, &dir);
            assert!(out.status.success(), "{preset} {speed}: {}", String::from_utf8_lossy(&out.stderr));
            for f in ["rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "truth.csv", "scenario.toml"] {
                assert!(dir.join(f).is_file(), "{preset} {speed}: no {f}");
            }
            let resolved = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
            assert!(resolved.contains(&format!("speed_kmh = {speed}.0")), "{resolved}");
            assert!(resolved.contains("length_m = 240.0"));
            // 240 m at 25 km/h is 34.56 s → 346 instants; at 100 km/h 8.64 s → 87.
            let truth_rows = std::fs::read_to_string(dir.join("truth.csv")).unwrap().lines().count() - 1;
            assert_eq!(truth_rows, if speed == "25" { 346 } else { 87 });

            let truth = dir.join("truth.csv");
            let zero = evaluate_json(&truth, &truth, &[]);
            assert_eq!(num(&zero, &["count"]) as usize, truth_rows);
            for path in [["standard", "ale_m"], ["standard", "rmse_m"], ["paper", "ale_m"], ["paper", "mae_m"]] {
                assert!(num(&zero, &path).abs() < 1e-12, "{preset} {speed} {path:?}");
            }
        }
    }
}

#[test]
fn a_track_off_by_3_and_4_metres_has_the_hand_computed_metrics() {
    let dir = temp_dir("simulate", "perturbed");
    assert!(simulate("tunnel", "100", &dir).status.success());
    let truth = dir.join("truth.csv");
    // Shift every truth row by (+3, −4): ‖e‖ = 5 everywhere; extra columns must be ignored.
    let text = std::fs::read_to_string(&truth).unwrap();
    let mut track = String::from("method,mac,timestamp,y,x\n");
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (x, y): (f64, f64) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        track.push_str(&format!("test,{},{},{:.3},{:.3}\n", f[0], f[1], y - 4.0, x + 3.0));
    }
    let track_path = dir.join("track.csv");
    std::fs::write(&track_path, track).unwrap();
    let m = evaluate_json(&track_path, &truth, &[]);
    let close = |path: &[&str], want: f64| {
        let got = num(&m, path);
        assert!((got - want).abs() < 1e-9, "{path:?}: {got} vs {want}");
    };
    close(&["standard", "ale_m"], 5.0);
    close(&["standard", "rmse_m"], 5.0);
    close(&["standard", "mae_m"], 3.5);
    close(&["standard", "p90_m"], 5.0);
    close(&["standard", "longitudinal", "bias_m"], 3.0);
    close(&["standard", "lateral", "bias_m"], -4.0);
    close(&["paper", "ale_m"], 2.5);
    close(&["paper", "rmse_m"], 3.5);
    close(&["paper", "mae_m"], 3.5);
    // The first instant is at x = 0: left out of MAPE (zero truth), and reported.
    assert_eq!(num(&m, &["mape_excluded_zero_truth", "x"]) as usize, 1);

    let paper_only = evaluate_json(&track_path, &truth, &["--convention", "paper"]);
    assert!(paper_only.get("standard").is_none() && paper_only.get("paper").is_some());
    // The text form labels both conventions.
    let out = run(&["evaluate", "--track", track_path.to_str().unwrap(), "--truth", truth.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("standard convention") && text.contains("paper convention"), "{text}");
    assert!(text.contains("mean of half the Euclidean error"));
}

#[test]
fn bad_input_gets_a_clear_message_and_a_non_zero_exit() {
    let dir = temp_dir("simulate", "bad");
    let out_dir = dir.join("out");
    let o = out_dir.to_str().unwrap();

    fails_with(&run(&["simulate", "--scenario", "moon", "--out", o]), &["moon", "elevated", "tunnel"]);
    fails_with(
        &run(&["simulate", "--scenario", "elevated", "--speed-kmh", "-5", "--out", o]),
        &["trajectory.speed_kmh"],
    );
    fails_with(&run(&["simulate", "--scenario", "missing.toml", "--out", o]), &["missing.toml"]);

    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_owned()
    };
    let base = "name = \"x\"\n[environment]\np0_dbm = -25.0\ngamma = 2.7\ngamma_spread = 0.1\nsigma_db = 2.0\npacket_loss = 0.0\n";
    let malformed = write("malformed.toml", &format!("{base}[road]\nlength_m = = 5\n"));
    fails_with(&run(&["simulate", "--scenario", &malformed, "--out", o]), &["malformed.toml", "line 9"]);
    let few = write("few.toml", &format!("{base}[hearing]\nnearest = 2\n"));
    fails_with(&run(&["simulate", "--scenario", &few, "--out", o]), &["hearing.nearest"]);
    let spacing = write("spacing.toml", &format!("{base}[road]\nrsu_spacing_m = -60.0\n"));
    fails_with(&run(&["simulate", "--scenario", &spacing, "--out", o]), &["road.rsu_spacing_m"]);
    let typo = write("typo.toml", &format!("{base}[road]\nlenght_m = 100.0\n"));
    fails_with(&run(&["simulate", "--scenario", &typo, "--out", o]), &["lenght_m"]);

    let truth = write("truth.csv", "mac,timestamp,x,y\n02:00:00:00:00:01,0.0,1.0,2.0\n");
    let missing = dir.join("nope.csv");
    fails_with(&run(&["evaluate", "--track", missing.to_str().unwrap(), "--truth", &truth]), &["nope.csv"]);
    let bad_row =
        write("bad_track.csv", "mac,timestamp,x,y\n02:00:00:00:00:01,0.0,1.0,2.0\n02:00:00:00:00:01,0.1,oops,2.0\n");
    fails_with(&run(&["evaluate", "--track", &bad_row, "--truth", &truth]), &["bad_track.csv:3", "oops"]);
    let no_col = write("no_col.csv", "mac,timestamp,x\n02:00:00:00:00:01,0.0,1.0\n");
    fails_with(&run(&["evaluate", "--track", &no_col, "--truth", &truth]), &["`y`"]);
    let elsewhere = write("elsewhere.csv", "mac,timestamp,x,y\n02:00:00:00:00:09,0.0,1.0,2.0\n");
    fails_with(&run(&["evaluate", "--track", &elsewhere, "--truth", &truth]), &["nothing to evaluate"]);
}

/// A scenario with a fault writes its truth, `faults.csv`, beside the other files; a
/// fault-free one does not.
#[test]
fn the_fault_truth_is_written_only_for_a_faulty_scenario() {
    let dir = temp_dir("simulate", "faults");
    let clean = dir.join("clean");
    let out = run(&["simulate", "--scenario", "elevated", "--road-length-m", "300", "--out", clean.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!clean.join("faults.csv").exists());
    let toml = std::fs::read_to_string(clean.join("scenario.toml")).unwrap()
        + "\n[[faults.biased]]\nrsu = 3\nbias_db = 6.0\nonset_s = 10.0\n";
    let scenario = dir.join("faulty.toml");
    std::fs::write(&scenario, toml).unwrap();
    let faulty = dir.join("faulty");
    let out = run(&["simulate", "--scenario", scenario.to_str().unwrap(), "--out", faulty.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let truth = std::fs::read_to_string(faulty.join("faults.csv")).unwrap();
    assert!(truth.lines().nth(1).is_some_and(|l| l.starts_with("biased,3,10.000,6.000")), "{truth}");
}
