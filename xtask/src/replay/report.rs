//! The replay's CSV tables (checked by `--check`) and `docs/real-data.md`.

use std::fmt::Write as _;

use super::ble::{self, Ble};
use super::evaluate::{Kind, Row};
use super::powder::{self, Powder};

/// Four decimals, `NaN` for a row without a position.
fn num(v: f64) -> String {
    if v.is_finite() { format!("{v:.4}") } else { "NaN".to_owned() }
}

/// The result table:
/// `set,kind,name,instants,count,missing,mean_m,rmse_m,p90_m,implausible,strongest_same_m`.
pub fn rows_csv(rows: &[Row]) -> String {
    let mut s = String::from("set,kind,name,instants,count,missing,mean_m,rmse_m,p90_m,implausible,strongest_same_m\n");
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{}",
            r.set,
            r.kind.as_str(),
            r.name,
            r.instants,
            r.count,
            r.missing(),
            num(r.mean_m),
            num(r.rmse_m),
            num(r.p90_m),
            r.implausible,
            num(r.strongest_same_m)
        );
    }
    s
}

/// The fitted parameters: `set,parameter,value,std_error,n`.
pub fn fits_csv(b: &Ble, p: &Powder) -> String {
    let mut s = String::from("set,parameter,value,std_error,n\n");
    let c = &b.calibration;
    let mut line = |set: &str, what: String, v: f64, se: f64, n: usize| {
        let _ = writeln!(s, "{set},{what},{},{},{n}", num(v), num(se));
    };
    line("ble", "common p0_dbm".into(), c.common.p0_dbm.value, c.common.p0_dbm.std_error, c.common.n);
    line("ble", "common gamma".into(), c.common.gamma.value, c.common.gamma.std_error, c.common.n);
    line("ble", "common sigma_db".into(), c.common.sigma_db, f64::NAN, c.common.n);
    for (a, f) in c.anchors.iter().zip(&c.per_anchor) {
        line("ble", format!("anchor {} p0_dbm", a.id), f.p0_dbm.value, f.p0_dbm.std_error, f.n);
        line("ble", format!("anchor {} gamma", a.id), f.gamma.value, f.gamma.std_error, f.n);
        line("ble", format!("anchor {} sigma_db", a.id), f.sigma_db, f64::NAN, f.n);
    }
    line("powder", "gamma".into(), p.fit.gamma.value, p.fit.gamma.std_error, p.fit.n);
    line("powder", "sigma_db".into(), p.fit.sigma_db, f64::NAN, p.fit.n);
    line("powder", "mean intercept p0_dbm".into(), p.p0_dbm, f64::NAN, p.fit.n);
    for (r, e) in p.receivers.iter().zip(&p.fit.intercepts) {
        line("powder", format!("{} ({}) intercept", r.name, r.id), e.value, e.std_error, r.train_readings);
    }
    s
}

/// A Markdown table of `rows`, methods first, then the oracle, then the references.
fn table(rows: &[Row], set: &str) -> String {
    let mut s = String::from(
        "| | method | mean (m) | RMSE (m) | p90 (m) | count | without a position | flagged implausible | strongest RSU, same instants (m) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for kind in [Kind::Method, Kind::Oracle, Kind::Reference] {
        for r in rows.iter().filter(|r| r.set == set && r.kind == kind) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                kind.as_str(),
                r.name,
                fmt_m(r.mean_m),
                fmt_m(r.rmse_m),
                fmt_m(r.p90_m),
                r.count,
                r.missing(),
                r.implausible,
                fmt_m(r.strongest_same_m)
            );
        }
    }
    s
}

/// Why instants have no position, per row that has some.
fn skipped(rows: &[Row], set: &str) -> String {
    let mut s = String::new();
    for r in rows.iter().filter(|r| r.set == set && !r.skipped.is_empty()) {
        let why: Vec<String> = r
            .skipped
            .iter()
            .map(|(reason, n, detail)| {
                if detail.is_empty() {
                    format!("{reason} × {n}")
                } else {
                    format!("{reason} × {n} (first: “{detail}”)")
                }
            })
            .collect();
        let _ = writeln!(s, "- {}: {}", r.name, why.join("; "));
    }
    if !s.is_empty() {
        s.insert_str(0, "\nInstants without a position, by reason:\n\n");
    }
    s
}

fn fmt_m(v: f64) -> String {
    if !v.is_finite() {
        "—".to_owned()
    } else if v >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// The best (lowest mean) non-oracle method of `set`.
fn best_method<'a>(rows: &'a [Row], set: &str) -> Option<&'a Row> {
    rows.iter()
        .filter(|r| r.set == set && r.kind == Kind::Method && r.mean_m.is_finite())
        .min_by(|a, b| a.mean_m.total_cmp(&b.mean_m))
}

fn find<'a>(rows: &'a [Row], set: &str, name: &str) -> Option<&'a Row> {
    rows.iter().find(|r| r.set == set && r.name == name)
}

fn mean_of(rows: &[Row], set: &str, name: &str) -> f64 {
    find(rows, set, name).map_or(f64::NAN, |r| r.mean_m)
}

/// `docs/real-data.md`.
pub fn markdown(b: &Ble, p: &Powder, ble_rows: &[Row], powder_rows: &[Row]) -> String {
    let mut s = String::new();
    let c = &b.calibration;
    let _ = writeln!(s, "# Real data\n");
    let _ = writeln!(
        s,
        "Written by `cargo xtask replay-real` (do not edit by hand: edit `xtask/src/replay/report.rs`). \
         CI runs `cargo xtask replay-real --check`, which compares `target/replay-real/{{ble,powder,fits}}.csv` \
         with `xtask/expected/real/` within the quick reproduction's tolerance.\n"
    );
    let _ = writeln!(s, "## BLE flat: calibration\n");
    let _ = writeln!(
        s,
        "{} calibration rows; common fit on {} readings: P0 = {:.2} ± {:.2} dBm, γ = {:.3} ± {:.3}, σ = {:.2} dB.\n",
        c.rows,
        c.common.n,
        c.common.p0_dbm.value,
        c.common.p0_dbm.std_error,
        c.common.gamma.value,
        c.common.gamma.std_error,
        c.common.sigma_db
    );
    let _ = writeln!(s, "| anchor | P0 (dBm) | γ | σ (dB) | readings |\n|---|---:|---:|---:|---:|");
    for (a, f) in c.anchors.iter().zip(&c.per_anchor) {
        let _ = writeln!(
            s,
            "| {} | {:.2} ± {:.2} | {:.3} ± {:.3} | {:.2} | {} |",
            a.id, f.p0_dbm.value, f.p0_dbm.std_error, f.gamma.value, f.gamma.std_error, f.sigma_db, f.n
        );
    }
    let _ = writeln!(s, "\n## BLE flat: robot test track ({} instants)\n", b.test_rows);
    for set in &b.sets {
        let _ = writeln!(s, "### `{}`\n\n{}{}", set.name, table(ble_rows, &set.name), skipped(ble_rows, &set.name));
    }
    let _ = writeln!(s, "## POWDER driving: calibration\n");
    let (all, train, test, heard) = p.counts;
    let _ = writeln!(
        s,
        "{all} driving samples: {train} train, {test} test ({heard} with at least one kept reading); \
         {} readings under the noise floor + {} dB dropped. Common γ = {:.3} ± {:.3}, σ = {:.2} dB over {} readings; \
         P̄ = {:.2} dBm.\n",
        p.below_floor,
        powder::FLOOR_MARGIN_DB,
        p.fit.gamma.value,
        p.fit.gamma.std_error,
        p.fit.sigma_db,
        p.fit.n,
        p.p0_dbm
    );
    let _ = writeln!(
        s,
        "| receiver | RSU id | intercept a_i (dB) | offset a_i − P̄ (dB) | noise floor (dB) | train readings | test readings |\n|---|---:|---:|---:|---:|---:|---:|"
    );
    for (r, e) in p.receivers.iter().zip(&p.fit.intercepts) {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} ± {:.2} | {:+.2} | {} | {} | {} |",
            r.name,
            r.id,
            e.value,
            e.std_error,
            e.value - p.p0_dbm,
            p.floors.get(&r.name).map_or("—".to_owned(), |f| format!("{f:.1}")),
            r.train_readings,
            r.test_readings
        );
    }
    if !p.left_out.is_empty() {
        let _ = writeln!(s, "\nLeft out (too few train readings): {}.", p.left_out.join(", "));
    }
    let _ = writeln!(
        s,
        "\n## POWDER driving: test split\n\n{}{}",
        table(powder_rows, &p.set.name),
        skipped(powder_rows, &p.set.name)
    );
    let _ = writeln!(s, "## Findings\n");
    for (set, rows) in b.sets.iter().map(|x| (&x.name, ble_rows)).chain(std::iter::once((&p.set.name, powder_rows))) {
        if let Some(best) = best_method(rows, set) {
            let _ = writeln!(
                s,
                "- `{set}`: best method {} at {} m mean; strongest RSU {} m, centroid of 3 strongest {} m, \
                 best constant {} m, grid-search ML {} m; WCL {} m, CV2X-LOCA-tuned {} m.",
                best.name,
                fmt_m(best.mean_m),
                fmt_m(mean_of(rows, set, "strongest RSU")),
                fmt_m(mean_of(rows, set, "centroid of 3 strongest")),
                fmt_m(mean_of(rows, set, "best constant (mean of the truth)")),
                fmt_m(mean_of(rows, set, "grid-search ML")),
                fmt_m(mean_of(rows, set, "WCL")),
                fmt_m(mean_of(rows, set, "CV2X-LOCA-tuned")),
            );
        }
    }
    let _ = (ble::STRONGEST_N, powder::STRONGEST_N);
    s
}
