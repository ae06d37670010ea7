//! End-to-end tests of `cv2x-loca localize --integrity` (issue 15): a fault injected
//! through the scenario's `[faults]` table is named by the RSU health report, a
//! fault-free log of the same seed suspects no RSU, the fault-signature test names a
//! displaced RSU first with an estimate that points the right way, its flags reach the
//! monitor without changing the track, the protection level covers the error, the plain
//! track is unchanged, and bad settings are clear errors.

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

mod common;
use common::*;

/// The integrity table's setup (docs/integrity.md §5): environment (i) on a 600 m
/// road, 15 vehicles one every 2 s, Δt = 0.5 s, N = 3; `faults` is appended as TOML.
fn scenario(faults: &str) -> String {
    let preset = include_str!("../../scenario/presets/elevated.toml");
    let mut text: String = preset
        .lines()
        .map(|l| {
            let key = l.split('=').next().unwrap_or("").trim();
            match key {
                "length_m" => "length_m = 600.0".to_owned(),
                "dt_s" => "dt_s = 0.5".to_owned(),
                "count" => "count = 15".to_owned(),
                _ => l.to_owned(),
            }
        })
        .map(|l| l + "\n")
        .collect();
    text.push_str(faults);
    text
}

/// RSU 5 at (150 m, 15 m), displaced 20 m along the road from t = 0 (the table's case).
const DISPLACED: &str = "\n[[faults.displaced]]\nrsu = 5\ndx_m = 20.0\ndy_m = 0.0\nonset_s = 0.0\n";

/// Simulates `faults` with seed 15001 into a fresh directory.
fn simulated(name: &str, faults: &str) -> PathBuf {
    let dir = temp_dir("integrity", name);
    let toml = dir.join("scenario_in.toml");
    std::fs::write(&toml, scenario(faults)).unwrap();
    let sim = dir.join("sim");
    let out =
        run(&["simulate", "--scenario", toml.to_str().unwrap(), "--seed", "15001", "--out", sim.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    sim
}

fn localize(dir: &Path, extra: &[&str]) -> Output {
    localize_files(dir, SIMULATED_INPUTS, extra)
}

fn ok(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    err
}

/// The health file's header (docs/formats.md): the CUSUM's nine columns of before, then
/// the new ones at the end.
const HEALTH_HEADER: &str = "rsu,suspected,alarm_s,since_s,direction,s_plus,s_minus,mean_z,samples,\
mean_allowance,tests,sig_alarm_s,sig_since_s,bias_db,bias_se_db,dx_m,dx_se_m,dy_m,dy_se_m,\
worst_block_ratio,blocks,alarmed_blocks";

/// The health file's rows, each a map column → cell, checked against the header.
fn health_rows(path: &Path) -> Vec<std::collections::BTreeMap<&'static str, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEALTH_HEADER));
    let columns: Vec<&'static str> = HEALTH_HEADER.split(',').collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), columns.len(), "{l}");
            columns.iter().zip(f).map(|(&c, v)| (c, v.to_owned())).collect()
        })
        .collect()
}

/// The health file's rows: (rsu, suspected).
fn health(path: &Path) -> Vec<(String, bool)> {
    health_rows(path).into_iter().map(|r| (r["rsu"].clone(), r["suspected"] == "true")).collect()
}

/// A number cell of a health row.
fn cell(row: &std::collections::BTreeMap<&'static str, String>, column: &str) -> f64 {
    row[column].parse().unwrap_or_else(|_| panic!("{column} = `{}` is not a number: {row:?}", row[column]))
}

#[test]
fn a_displaced_rsu_is_named_and_a_fault_free_log_suspects_none() {
    let faulty = simulated("displaced", DISPLACED);
    assert!(faulty.join("faults.csv").exists(), "the fault truth is written");
    let h = faulty.join("h.csv");
    let err = ok(&localize(
        &faulty,
        &["--integrity", "--health", h.to_str().unwrap(), "--out", faulty.join("t.csv").to_str().unwrap()],
    ));
    let rows = health(&h);
    assert!(rows.len() >= 5, "{rows:?}");
    assert!(rows.iter().any(|(r, s)| r == "5" && *s), "RSU 5 not suspected: {rows:?}\n{err}");
    assert!(err.contains("RSU 5 suspected"), "{err}");
    // The signature test suspects RSU 5 itself, and it is named first, with the order
    // stated; its estimate points along the displacement (+x) by many standard errors,
    // without overshooting the 20 m (a first-order estimate, biased towards 0).
    let five = health_rows(&h).into_iter().find(|r| r["rsu"] == "5").unwrap();
    assert!(five["tests"].contains("signature"), "{five:?}");
    assert!(cell(&five, "sig_alarm_s").is_finite() && cell(&five, "sig_since_s").is_finite(), "{five:?}");
    assert!(cell(&five, "worst_block_ratio") > 1.0 && cell(&five, "alarmed_blocks") >= 1.0, "{five:?}");
    let (dx, se) = (cell(&five, "dx_m"), cell(&five, "dx_se_m"));
    assert!(se > 0.0 && dx > 5.0 * se && dx < 20.0 + 3.0 * se, "δ̂x = {dx} ± {se}");
    assert!(cell(&five, "mean_allowance") > 0.0, "the γ̂ allowance column: {five:?}");
    assert!(err.contains("most likely faulty first"), "{err}");
    // The first line of the form "RSU <id> suspected (…".
    let is_suspect = |l: &&str| {
        l.strip_prefix("RSU ").and_then(|r| r.split_once(' ')).is_some_and(|(_, rest)| rest.starts_with("suspected ("))
    };
    let first = err.lines().map(str::trim_start).find(is_suspect).unwrap_or_else(|| panic!("{err}"));
    assert!(first.starts_with("RSU 5 suspected (signature test"), "{first}\n{err}");
    assert!(first.contains("displaced by (+") && first.contains(" dB") && first.contains("T = "), "{first}");

    let clean = simulated("clean", "");
    assert!(!clean.join("faults.csv").exists());
    let h = clean.join("h.csv");
    let err = ok(&localize(
        &clean,
        &["--integrity", "--health", h.to_str().unwrap(), "--out", clean.join("t.csv").to_str().unwrap()],
    ));
    let rows = health(&h);
    assert!(rows.iter().all(|(_, s)| !s), "a fault-free log suspects {rows:?}\n{err}");
    assert!(err.contains("0 of"), "{err}");
    // No signature alarm either: no test named, no alarm time, every block well below its
    // threshold; but blocks were tested.
    let rows = health_rows(&h);
    for r in &rows {
        assert!(r["tests"].is_empty() && r["sig_alarm_s"].is_empty(), "{r:?}");
        assert!(cell(r, "worst_block_ratio") < 0.5, "{r:?}");
    }
    assert!(rows.iter().any(|r| cell(r, "blocks") >= 1.0), "no block tested: {rows:?}");
    let _ = std::fs::remove_dir_all(faulty.parent().unwrap());
    let _ = std::fs::remove_dir_all(clean.parent().unwrap());
}

/// The health file's CUSUM statistics: rsu → (S+, S-).
fn statistics(path: &Path) -> std::collections::BTreeMap<String, (f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].to_owned(), (f[5].parse().unwrap(), f[6].parse().unwrap()))
        })
        .collect()
}

/// The number after `key` in `text` (up to the next space or comma).
fn number_after(text: &str, key: &str) -> f64 {
    let at = text.find(key).unwrap_or_else(|| panic!("`{key}` not in: {text}")) + key.len();
    let rest: String = text[at..].chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
    rest.parse().unwrap_or_else(|_| panic!("no number after `{key}` in: {text}"))
}

/// The γ̂ allowance (docs/integrity.md §3) reaches the CLI's monitor from the C-RSU
/// calibration of the beacons: with the per-deployment form at risk 1e-3 (q = 3.29,
/// the larger allowance) every RSU's CUSUM statistic is at most that of the default
/// expected-rate form, which is at most that without an allowance (a larger reference
/// can only lower S+ and S-), and strictly lower for most RSUs with a non-zero statistic; the faulty RSU is still
/// named by the default; the track is the same file in all three runs.
#[test]
fn the_gamma_allowance_comes_from_the_calibration_and_only_lowers_the_statistics() {
    let dir = simulated("allowance", DISPLACED);
    let runs =
        [("quantile", vec!["--cusum-gamma-risk", "1e-3"]), ("default", vec![]), ("none", vec!["--no-gamma-allowance"])];
    let mut stats = Vec::new();
    let mut tracks = Vec::new();
    for (name, extra) in &runs {
        let h = dir.join(format!("h_{name}.csv"));
        let t = dir.join(format!("t_{name}.csv"));
        let mut args = vec!["--integrity", "--health", h.to_str().unwrap(), "--out", t.to_str().unwrap()];
        args.extend(extra.iter().copied());
        let err = ok(&localize(&dir, &args));
        match *name {
            "quantile" => assert!((number_after(&err, "q = ") - 3.29).abs() < 0.005, "{err}"),
            "default" => {
                // b = h + 1.166 with the default h ≈ 8.2.
                assert!((number_after(&err, "b = ") - 9.4).abs() < 0.2, "{err}");
                assert!(number_after(&err, "standard errors of γ̂ of ") >= 5.0, "{err}");
                let mean = number_after(&err, "mean a = ");
                assert!(mean > 0.001 && mean < 0.2, "{err}");
                assert!(err.contains("RSU 5 suspected"), "{name}: {err}");
            }
            _ => {
                assert!(err.contains("γ̂ allowance: none"), "{err}");
                assert!(err.contains("RSU 5 suspected"), "{name}: {err}");
            }
        }
        stats.push(statistics(&h));
        tracks.push(std::fs::read(&t).unwrap());
    }
    let (with, half, without) = (&stats[0], &stats[1], &stats[2]);
    assert_eq!(with.len(), half.len());
    assert_eq!(with.len(), without.len());
    let (mut lower, mut active) = (0, 0);
    for (rsu, &(p, m)) in with {
        let (hp, hm) = half[rsu];
        let (np, nm) = without[rsu];
        assert!(p <= hp + 1e-9 && hp <= np + 1e-9, "RSU {rsu}: S+ {p} / {hp} / {np}");
        assert!(m <= hm + 1e-9 && hm <= nm + 1e-9, "RSU {rsu}: S- {m} / {hm} / {nm}");
        lower += usize::from(p + m < np + nm - 1e-6);
        active += usize::from(np + nm > 1e-6);
    }
    // An RSU whose statistic is 0 without an allowance (its CUSUM just reset) cannot be
    // lowered; of the others, most must be.
    assert!(active >= 3 && lower > active / 2, "only {lower} of the {active} RSUs with a statistic lowered");
    assert!(tracks[0] == tracks[1] && tracks[1] == tracks[2], "the allowance changed the track");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// `--signature-block` reaches the monitor (every RSU's blocks are its samples over the
/// block, cut by count), `--no-signature` leaves the CUSUM alone with the signature
/// columns empty and the CUSUM's columns as with the test; the track is the same file in
/// all three runs.
#[test]
fn the_signature_flags_reach_the_monitor_and_leave_the_track_alone() {
    let dir = simulated("signature-flags", DISPLACED);
    let runs = [("default", vec![]), ("block", vec!["--signature-block", "50"]), ("off", vec!["--no-signature"])];
    let (mut rows, mut tracks, mut errs) = (Vec::new(), Vec::new(), Vec::new());
    for (name, extra) in &runs {
        let h = dir.join(format!("h_{name}.csv"));
        let t = dir.join(format!("t_{name}.csv"));
        let mut args = vec!["--integrity", "--health", h.to_str().unwrap(), "--out", t.to_str().unwrap()];
        args.extend(extra.iter().copied());
        errs.push(ok(&localize(&dir, &args)));
        rows.push(health_rows(&h));
        tracks.push(std::fs::read(&t).unwrap());
    }
    assert!(tracks[0] == tracks[1] && tracks[1] == tracks[2], "a signature setting changed the track");
    for r in &rows[1] {
        let count = |c: &str| r[c].parse::<u64>().unwrap_or_else(|_| panic!("{c}: {r:?}"));
        assert_eq!(count("blocks"), count("samples") / 50, "{r:?}");
    }
    assert!(errs[1].contains("blocks of 50 samples"), "{}", errs[1]);
    assert!(errs[2].contains("no signature test (--no-signature)"), "{}", errs[2]);
    let cusum = ["rsu", "alarm_s", "since_s", "direction", "s_plus", "s_minus", "mean_z", "samples", "mean_allowance"];
    let signature = ["sig_alarm_s", "sig_since_s", "bias_db", "dx_m", "dy_m", "worst_block_ratio", "blocks"];
    assert_eq!(rows[0].len(), rows[2].len());
    for (with, off) in rows[0].iter().zip(&rows[2]) {
        for c in cusum {
            assert_eq!(with[c], off[c], "{c}");
        }
        for c in signature {
            assert!(off[c].is_empty(), "{c} with --no-signature: {off:?}");
        }
        assert!(!off["tests"].contains("signature"), "{off:?}");
        assert_eq!(off["suspected"] == "true", off["tests"] == "cusum", "{off:?}");
    }
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// `--extra-noise-db` widens every level by the larger σ and leaves the track alone. With
/// one σ for every reading (the simulated RSU table's 2 dB), σ² + 1² scales the fix's
/// covariance and the likelihood-ratio cost alike, so the level grows by about
/// √((4 + 1)/4) = 1.118 (a mirror minimum that now passes the residual test can only
/// widen it further).
#[test]
fn extra_noise_widens_the_levels_and_leaves_the_track_alone() {
    let dir = simulated("extra-noise", "");
    let (plain, noisy) = (dir.join("plain.csv"), dir.join("noisy.csv"));
    ok(&localize(&dir, &["--integrity", "--out", plain.to_str().unwrap()]));
    ok(&localize(&dir, &["--integrity", "--extra-noise-db", "1", "--out", noisy.to_str().unwrap()]));
    let rows = |p: &Path| -> Vec<Vec<String>> {
        std::fs::read_to_string(p).unwrap().lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect()
    };
    let (a, b) = (rows(&plain), rows(&noisy));
    assert_eq!(a.len(), b.len());
    let (mut sum, mut count) = (0.0, 0usize);
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra[..13], rb[..13], "the track moved");
        if let (Ok(pa), Ok(pb)) = (ra[13].parse::<f64>(), rb[13].parse::<f64>()) {
            assert!(pb >= pa * (1.0 - 1e-9), "a level shrank: {pa} → {pb}");
            sum += pb / pa;
            count += 1;
        }
    }
    assert!(count > 100, "{count} rows with levels");
    let mean = sum / count as f64;
    assert!((1.05..1.25).contains(&mean), "mean level ratio {mean}");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// A timestamp as whole milliseconds, the key that pairs track and truth rows.
fn ms(t: &str) -> i64 {
    (t.parse::<f64>().unwrap() * 1000.0).round() as i64
}

/// `(mac, ms) → (x, y)` of truth.csv.
fn truth(dir: &Path) -> std::collections::BTreeMap<(String, i64), (f64, f64)> {
    let text = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (m, t, x, y) = (col("mac"), col("timestamp"), col("x"), col("y"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            ((f[m].to_owned(), ms(f[t])), (f[x].parse().unwrap(), f[y].parse().unwrap()))
        })
        .collect()
}

#[test]
fn the_level_covers_the_error_and_the_plain_track_is_unchanged() {
    let dir = simulated("levels", "");
    let (plain, checked) = (dir.join("plain.csv"), dir.join("checked.csv"));
    ok(&localize(&dir, &["--out", plain.to_str().unwrap()]));
    ok(&localize(&dir, &["--integrity", "--out", checked.to_str().unwrap()]));
    let plain_text = std::fs::read_to_string(&plain).unwrap();
    let checked_text = std::fs::read_to_string(&checked).unwrap();
    // Without --integrity the columns are those of before; with it, two more at the end,
    // and the rest of every row byte for byte the same.
    assert!(
        plain_text.starts_with("mac,timestamp,x,y,var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags\n")
    );
    assert!(checked_text.starts_with(
        "mac,timestamp,x,y,var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags,pl_m,integrity\n"
    ));
    let stripped: String = checked_text
        .lines()
        .map(|l| {
            let (rest, _) = l.rsplit_once(',').unwrap();
            rest.rsplit_once(',').unwrap().0.to_owned() + "\n"
        })
        .collect();
    assert_eq!(stripped, plain_text);

    // The level bounds the error on nearly all fault-free fixes. It is the level of the
    // integrity layer's ML snapshot fix; the track's own error is checked here, what a
    // user of track.csv compares it with.
    let truth = truth(&dir);
    let (mut with_level, mut bounded, mut statuses) = (0usize, 0usize, std::collections::BTreeMap::new());
    for l in checked_text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let (pl, status) = (f[13], f[14]);
        *statuses.entry(status.split(':').next().unwrap().to_owned()).or_insert(0usize) += 1;
        if f[2].is_empty() {
            assert!(pl.is_empty() && status.is_empty(), "{l}");
            continue;
        }
        let Ok(pl) = pl.parse::<f64>() else { continue };
        let (tx, ty) = truth[&(f[0].to_owned(), ms(f[1]))];
        let err = (f[2].parse::<f64>().unwrap() - tx).hypot(f[3].parse::<f64>().unwrap() - ty);
        with_level += 1;
        bounded += usize::from(err <= pl);
    }
    let rows = checked_text.lines().count() - 1;
    assert!(with_level as f64 >= 0.95 * rows as f64, "{with_level} levels in {rows} rows");
    let rate = bounded as f64 / with_level as f64;
    assert!(rate >= 0.99, "pl_m bounds {bounded} of {with_level} fault-free errors ({rate:.4})");
    // Fault-free at p_fa = 1e-3 per fix: few alarms, and every status is a known one.
    assert!(statuses.keys().all(|k| ["ok", "alarm", "excluded", ""].contains(&k.as_str())), "{statuses:?}");
    let alarms = statuses.get("alarm").copied().unwrap_or(0);
    assert!(alarms * 50 < with_level, "{alarms} alarms in {with_level} fault-free fixes");

    // evaluate reads the checked track like the plain one.
    let eval = |t: &Path| {
        let truth = dir.join("truth.csv");
        let out = run(&["evaluate", "--track", t.to_str().unwrap(), "--truth", truth.to_str().unwrap(), "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["standard"].clone()
    };
    assert_eq!(eval(&checked), eval(&plain));
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// A clean failure with a non-zero exit and every needle in the message.
fn refused(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && out.status.code().is_some(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

#[test]
fn bad_integrity_settings_are_clear_errors() {
    let dir = temp_dir("integrity", "bad");
    // A tiny valid run, so that only the setting under test is wrong.
    let out = run(&["simulate", "--scenario", "elevated", "--road-length-m", "200", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let t = dir.join("t.csv");
    let t = t.to_str().unwrap();
    for (extra, needles) in [
        (vec!["--integrity", "--pfa", "0"], vec!["--pfa"]),
        (vec!["--integrity", "--pfa", "1.5"], vec!["--pfa"]),
        (vec!["--integrity", "--pfa", "nan"], vec!["--pfa"]),
        (vec!["--integrity", "--pl-risk", "1"], vec!["--pl-risk"]),
        (vec!["--integrity", "--cusum-h", "0"], vec!["--cusum-h"]),
        (vec!["--integrity", "--cusum-gamma-risk", "0"], vec!["--cusum-gamma-risk"]),
        (vec!["--integrity", "--cusum-gamma-risk", "1"], vec!["--cusum-gamma-risk"]),
        (vec!["--integrity", "--cusum-gamma-risk", "0.1", "--no-gamma-allowance"], vec!["--no-gamma-allowance"]),
        (vec!["--no-gamma-allowance"], vec!["--integrity"]),
        (vec!["--pfa", "0.01"], vec!["--integrity"]),
        (vec!["--health", "h.csv"], vec!["--integrity"]),
        (vec!["--integrity", "--signature-block", "2"], vec!["--signature-block"]),
        (vec!["--integrity", "--signature-block", "0"], vec!["--signature-block"]),
        (vec!["--integrity", "--signature-block", "-5"], vec!["--signature-block"]),
        (vec!["--integrity", "--signature-block", "40000000"], vec!["--signature-block", "block_false_alarm"]),
        (vec!["--integrity", "--signature-model-error", "-0.1"], vec!["--signature-model-error"]),
        (vec!["--integrity", "--signature-model-error", "nan"], vec!["--signature-model-error"]),
        (vec!["--integrity", "--signature-block", "50", "--no-signature"], vec!["--no-signature"]),
        (vec!["--signature-block", "100"], vec!["--integrity"]),
        (vec!["--signature-model-error", "0.5"], vec!["--integrity"]),
        (vec!["--no-signature"], vec!["--integrity"]),
        (vec!["--integrity", "--extra-noise-db", "-1"], vec!["--extra-noise-db"]),
        (vec!["--integrity", "--extra-noise-db", "nan"], vec!["--extra-noise-db"]),
        (vec!["--extra-noise-db", "0.5"], vec!["--integrity"]),
    ] {
        let mut args = extra.clone();
        args.extend(["--out", t]);
        refused(&localize(&dir, &args), &needles);
        assert!(!Path::new(t).exists(), "{extra:?} wrote a track");
    }
    // The health file may be neither an input nor the track.
    let log = dir.join("vehicle_log.csv");
    let before = std::fs::read(&log).unwrap();
    refused(
        &localize(&dir, &["--integrity", "--health", log.to_str().unwrap(), "--out", t]),
        &["--health", "--log", "refusing to overwrite an input"],
    );
    assert_eq!(std::fs::read(&log).unwrap(), before);
    refused(&localize(&dir, &["--integrity", "--health", t, "--out", t]), &["--health", "--out"]);
    refused(&localize(&dir, &["--integrity", "--health", "-", "--out", "-"]), &["standard output"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_closed_standard_output_ends_quietly_with_integrity() {
    let dir = temp_dir("integrity", "pipe");
    let out = run(&["simulate", "--scenario", "elevated", "--road-length-m", "300", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let base = ["localize", "--rsus", &p("rsus.csv"), "--log", &p("vehicle_log.csv"), "--gamma", "2.7", "--integrity"];
    let h = p("h.csv");
    let t = p("t.csv");
    for extra in [vec!["--out", "-"], vec!["--out", t.as_str(), "--health", "-"]] {
        let mut child = cv2x_loca()
            .args(base.iter().chain(extra.iter()))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take()); // the reader closes before anything is written
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{extra:?}: {err}");
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{extra:?}: {err}");
    }
    // With both to files, the health file lists every RSU heard.
    let mut args: Vec<&str> = base.to_vec();
    args.extend(["--out", &t, "--health", &h]);
    ok(&run(&args));
    assert!(health(Path::new(&h)).len() >= 3);
    let _ = std::fs::remove_dir_all(&dir);
}
