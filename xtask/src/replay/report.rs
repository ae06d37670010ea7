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
        line("powder", format!("{} ({}) intercept", r.name, r.index), e.value, e.std_error, r.train_readings);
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
    let _ = writeln!(s, "{}", intro(b, p));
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
        "| receiver (RSU id) | index in location_indexes.json | intercept a_i (dB) | offset a_i − P̄ (dB) | noise floor (dB) | train readings | test readings |\n|---|---:|---:|---:|---:|---:|---:|"
    );
    for (r, e) in p.receivers.iter().zip(&p.fit.intercepts) {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} ± {:.2} | {:+.2} | {} | {} | {} |",
            r.name,
            r.index,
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
                 best constant {} m, grid-search ML {} m; WCL {} m, CV2X-LOCA {} m, CV2X-LOCA-tuned {} m.",
                best.name,
                fmt_m(best.mean_m),
                fmt_m(mean_of(rows, set, "strongest RSU")),
                fmt_m(mean_of(rows, set, "centroid of 3 strongest")),
                fmt_m(mean_of(rows, set, "best constant (mean of the truth)")),
                fmt_m(mean_of(rows, set, "grid-search ML")),
                fmt_m(mean_of(rows, set, "WCL")),
                fmt_m(mean_of(rows, set, "CV2X-LOCA")),
                fmt_m(mean_of(rows, set, "CV2X-LOCA-tuned")),
            );
        }
    }
    let _ = writeln!(s, "\n{}", findings(b, p, ble_rows, powder_rows));
    s
}

/// A comparison in words: "beats" or "does not beat".
fn verdict(a: f64, b: f64) -> &'static str {
    if a < b { "beats" } else { "does not beat" }
}

/// The datasets, the conversion, the split and the references.
fn intro(b: &Ble, p: &Powder) -> String {
    let (all, train, test, _) = p.counts;
    format!(
        "Two public datasets replayed through the project: converted to its CSV formats, calibrated on data \
excluded from the evaluation, localized with every selectable method but the one that needs a road map (CV2X-LOCA-RSS-road: neither set has one) through the facade \
(`cv2x_loca::localize_logs` on the converted files), and scored with `cv2x-metrics` against the reference \
positions. The copied files, their licences and the attribution are in `data/real/README.md`; the code is \
`xtask/src/replay/`. Run it with `cargo xtask replay-real` (about 15 s in release on 2 cores); the \
converted sets are left in `target/replay-real/<set>/` (`rsus.csv`, `vehicle_log.csv`, `truth.csv`, \
`calibration.csv`, `ids.csv`).

## The datasets

- **BLE flat** (`data/real/ble-flat/`, M. Kolakowski, *Sensors* 21:6270, 2021, DOI 10.5281/zenodo.5457591, \
CC BY 4.0): six BLE anchors in a furnished flat of about 9 × 7 m (the dataset's `layout.csv`), a tag on a mobile robot at 1.3 m height, \
reference positions from LiDAR SLAM, about 3 readings per second. Test: the robot track \
`tests/test_robot_df.csv` ({robot} instants). Calibration: `calibration/calibration_df.csv`, a separate \
recording ({cal} robot positions, the same day about three hours earlier); no test row enters a fit. The \
walking-person test is not replayed (it has no per-sample reference position).
- **POWDER driving** (`data/real/powder-frs/`, University of Utah POWDER testbed, \
`mhrafi66/wireless_localization_frs_uofu`, MIT): a 1 W FRS/GMRS handheld transmitter at 462.7 MHz in a car \
on a campus about 2 km across, receivers on buildings, towers and poles, RSS uncalibrated per receiver, one \
sample every ~4 s with the transmitter's GPS position. {all} driving samples on two days.

## Conversion

| | BLE flat | POWDER driving |
|---|---|---|
| RSU | anchor k → RSU id k (`ids.csv`) | the receiver's name is its RSU id (`cbrssdr1-bes-comp`; RSU ids are opaque strings), its index in `location_indexes.json` is listed in the receiver table below; the moving receivers on shuttle buses (`bus-*`) are left out (an RSU has one position) |
| RSU table | `rsu,x,y,p0_dbm,gamma` in metres, the dataset's frame | `rsu,lat,lon,p0_dbm,gamma`: `cv2x-formats` puts it in a local east-north frame centred on the receivers; the truth is converted into the same frame |
| vehicle | the robot's tag, MAC `{robot_mac}` | the transmitter, MAC `{tx_mac}` |
| time | `ts` in ns since the Unix epoch → s (written with 1 ms) | keys are local times without a zone: read as MDT, UTC{utc} (Salt Lake City is on daylight time on both days); only time differences enter the methods |
| readings | every heard anchor (N = {ble_n}) | readings at least {margin} dB above the receiver's noise floor (its largest RSS in `no_tx.json`, no transmitter on), then the N = {powder_n} strongest (after the gain correction) per sample |
| split | calibration recording / robot test track | per day, samples in time order: first half train ({train}), second half test ({test}) |
| calibration | P0, γ by least squares on (log10 d, RSS) of the calibration recording, horizontal distances (the distance the 2-D methods use; readings closer than {min_d} m to their anchor left out): one common model and one per anchor — two variants of the table | an intercept aᵢ per receiver and one common γ on every kept train reading; the log carries RSS − aᵢ + P̄ (P̄ the mean intercept), so every method — also GRNN-UKF and CF-LS-UKF, which learn from pairs and ignore the table — sees receivers of one gain; receivers with fewer than {min_train} train readings are left out |
| calibration pairs (GRNN-UKF, CF-LS-UKF) | the calibration readings (every k-th, ≤ {ble_pairs}) | the gain-corrected train readings (every k-th, ≤ {powder_pairs}) |
| σ given to the methods | the fit's residual σ | the fit's residual σ |

The reading selection (keep the N strongest) is done in the converter, after its gain correction; a user gets \
the same from `localize --max-rsus N --rssi-min DBM` (the facade's `ReadingSelection`). Neither dataset has RSU-to-RSU beacons, so the C-RSU stage (stage 3) has nothing to fit: every \
RSU keeps the table's fitted model, and CV2X-LOCA equals SDP+UKF, SDP equals SDP+C-RSU.

## The tables

Per method: mean, RMSE and 90th percentile of the Euclidean error over the instants with a position \
(`count`), the test instants without a position, the positions the facade's plausibility check flagged, and \
— because trackers abstain at some instants — the strongest-RSU reference's mean error over the same \
instants. ML-True is an oracle (started at the true position) and listed apart. References, computed on the \
same snapshots:

- **strongest RSU**: the position of the receiver with the largest RSS;
- **centroid of 3 strongest**: the unweighted mean of the 3 strongest receivers' positions;
- **best constant**: the mean of the truth over the test set, at every instant — it knows the average answer, \
so it is an oracle-ish bound of a method that learned nothing from the RSS;
- **grid-search ML**: the least-squares fit of the RSS with the fitted per-RSU models (the ML position under \
Gaussian shadowing) by exhaustive search over a {cells} × {cells} grid covering the RSUs and the truth (5 % \
margin), refined on a grid of a tenth of the step around the best cell; ranges clamped at {grid_min} m.
",
        robot = b.test_rows,
        cal = b.calibration.rows,
        robot_mac = ble::ROBOT_MAC,
        tx_mac = powder::TX_MAC,
        utc = powder::UTC_OFFSET,
        ble_n = ble::STRONGEST_N,
        powder_n = powder::STRONGEST_N,
        margin = powder::FLOOR_MARGIN_DB,
        min_d = ble::MIN_CAL_DISTANCE_M,
        min_train = powder::MIN_TRAIN_READINGS,
        ble_pairs = ble::MAX_PAIRS,
        powder_pairs = powder::MAX_PAIRS,
        cells = super::evaluate::GRID_CELLS,
        grid_min = super::evaluate::GRID_MIN_RANGE_M,
    )
}

/// Where the methods fall short and why.
fn findings(b: &Ble, p: &Powder, ble_rows: &[Row], powder_rows: &[Row]) -> String {
    let ble_set = "ble-robot-per-anchor";
    let pw = p.set.name.as_str();
    let m = |rows: &[Row], set: &str, name: &str| mean_of(rows, set, name);
    let same = |rows: &[Row], set: &str, name: &str| find(rows, set, name).map_or(f64::NAN, |r| r.strongest_same_m);
    let missing = |rows: &[Row], set: &str, name: &str| find(rows, set, name).map_or(0, Row::missing);
    let c = &b.calibration;
    let (g_lo, g_hi) = c
        .per_anchor
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), f| (lo.min(f.gamma.value), hi.max(f.gamma.value)));
    format!(
        "Where the methods fall short, and why (nothing here was tuned to these data):

1. **BLE: the RSS says little more than the size of the flat.** The best constant position is off by \
{ble_const} m on average; the model's own limit — grid-search ML with the fitted models, {ble_grid} m, and \
the oracle ML-True, {ble_true} m — is only {gain:.0} % better. The calibration shows why: σ = {sig:.1} dB \
about a log-distance law with γ = {g_lo:.2}–{g_hi:.2} (per anchor) over 1–8 m, i.e. a 7 dB error moves a \
range by a factor 10^(7/(10·{gc:.1})) ≈ {factor:.1} — furniture, walls, multipath and the 0.5–1.3 m height \
difference between tag and anchors that the 2-D model ignores.
2. **BLE: the full pipeline and the weighted centroid.** With the per-anchor table CV2X-LOCA ({cv} m) \
{v1} WCL ({wcl} m); CV2X-LOCA-tuned ({tuned} m) {v2} it; CV2X-LOCA-authors ({auth} m) {v3} it. The \
pipeline's filter is the vehicle model (constant velocity with lane changes along x, process noise for road \
speeds), not a model of a robot turning in a flat; the stage that carries the pipeline here is the SDP fix \
(SDP-LSRE {lsre} m, SDP {sdp} m). The per-anchor table against the common one: CV2X-LOCA {cv} vs {cv_common} m, \
SDP-LSRE {lsre} vs {lsre_common} m, but LLS {lls} vs {lls_common} m — the range-based least squares do not profit.
3. **BLE: range-based least squares breaks.** LLS ({lls} m) and LS-TS ({lsts} m) turn RSS into ranges and \
difference range circles; with σ ≈ 7 dB and γ < 2 a range is off by a factor of two or more, and the \
linearised systems amplify it (rows flagged implausible). WLLS and WCL-TS are hurt less, the centroids and the \
RSS-domain estimators (SDP, EKF on RSS, grid ML) least.
4. **POWDER: the log-distance model limits everything to a few hundred metres.** One γ ({pg:.2} ± {pgse:.2}) \
with a gain per receiver leaves σ = {psig:.1} dB on the train split; on the test split the grid-search ML \
position of that model is off by {p_grid} m on average — worse than simply taking the strongest receiver \
({p_strong} m) — and ML-True, started at the truth, drifts to {p_true} m: the model's optimum is not near the \
transmitter. Buildings, terrain and the receivers' antennas (heights and patterns differ; the offsets span \
{off_lo:+.1} to {off_hi:+.1} dB) are not in the model.
5. **POWDER: the tool against the strongest receiver.** CV2X-LOCA-tuned is off by {p_tuned} m on the \
instants it positions, against {p_tuned_same} m for the strongest-receiver reference on the same instants \
(SDP-ML-KF {p_mlkf} vs {p_mlkf_same} m): the filtered pipeline {v_tuned} the reference where it gives a \
position, by tens of metres at most. The snapshot fix alone, SDP on every instant, gives {p_sdp} m against \
{p_strong} m: it {v_sdp} the strongest receiver.
6. **POWDER: the trackers lose instants.** The samples are ~4 s apart, longer than the filters' 2 s \
prediction horizon (the skip details say so): after such a gap a tracker restarts and waits for a fix to \
start from, and instants pass without a position ({miss_tuned} for CV2X-LOCA-tuned, {miss_ekf} for LS-EKF, \
{miss_cf} for CF-LS-UKF; reasons listed under the table). That the trackers refuse to start from the fixes the \
plausibility check flags (SDP: {sdp_flag} flagged) would explain the counts; it was not verified. The means of \
the trackers are thus over fewer, not the same, instants: compare them with the last column. The horizon is a \
setting of the trackers that `Localizer::new(MethodId)` does not expose; it was left at its default, as every \
other setting.
7. **POWDER: the raw-RSS tracker.** CV2X-LOCA-RSS positions every instant, at {p_rss} m, with {rss_flag} \
positions flagged implausible: it {v_rss} the strongest receiver. Why it does worse than the fix-based \
pipeline here (4 s steps, a 2-D drive, a model wrong by several dB at some receivers) was not investigated.
8. **What was left out.** {left} receivers heard in the test split had too few train readings for an offset \
and are not used; the shuttle-bus receivers (moving) are not RSUs in this project; the BLE walking test has no \
per-sample reference.
",
        ble_const = fmt_m(m(ble_rows, ble_set, "best constant (mean of the truth)")),
        ble_grid = fmt_m(m(ble_rows, ble_set, "grid-search ML")),
        ble_true = fmt_m(m(ble_rows, ble_set, "ML-True")),
        gain = 100.0
            * (1.0
                - m(ble_rows, ble_set, "grid-search ML") / m(ble_rows, ble_set, "best constant (mean of the truth)")),
        sig = c.common.sigma_db,
        gc = c.common.gamma.value,
        factor = 10f64.powf(7.0 / (10.0 * c.common.gamma.value)),
        cv = fmt_m(m(ble_rows, ble_set, "CV2X-LOCA")),
        v1 = verdict(m(ble_rows, ble_set, "CV2X-LOCA"), m(ble_rows, ble_set, "WCL")),
        wcl = fmt_m(m(ble_rows, ble_set, "WCL")),
        tuned = fmt_m(m(ble_rows, ble_set, "CV2X-LOCA-tuned")),
        v2 = verdict(m(ble_rows, ble_set, "CV2X-LOCA-tuned"), m(ble_rows, ble_set, "WCL")),
        auth = fmt_m(m(ble_rows, ble_set, "CV2X-LOCA-authors")),
        v3 = verdict(m(ble_rows, ble_set, "CV2X-LOCA-authors"), m(ble_rows, ble_set, "WCL")),
        lsre = fmt_m(m(ble_rows, ble_set, "SDP-LSRE")),
        sdp = fmt_m(m(ble_rows, ble_set, "SDP")),
        cv_common = fmt_m(m(ble_rows, "ble-robot-common", "CV2X-LOCA")),
        lsre_common = fmt_m(m(ble_rows, "ble-robot-common", "SDP-LSRE")),
        lls_common = fmt_m(m(ble_rows, "ble-robot-common", "LLS")),
        lls = fmt_m(m(ble_rows, ble_set, "LLS")),
        lsts = fmt_m(m(ble_rows, ble_set, "LS-TS")),
        pg = p.fit.gamma.value,
        pgse = p.fit.gamma.std_error,
        psig = p.fit.sigma_db,
        p_grid = fmt_m(m(powder_rows, pw, "grid-search ML")),
        p_strong = fmt_m(m(powder_rows, pw, "strongest RSU")),
        p_true = fmt_m(m(powder_rows, pw, "ML-True")),
        off_lo = p.fit.intercepts.iter().map(|e| e.value - p.p0_dbm).fold(f64::INFINITY, f64::min),
        off_hi = p.fit.intercepts.iter().map(|e| e.value - p.p0_dbm).fold(f64::NEG_INFINITY, f64::max),
        p_tuned = fmt_m(m(powder_rows, pw, "CV2X-LOCA-tuned")),
        p_tuned_same = fmt_m(same(powder_rows, pw, "CV2X-LOCA-tuned")),
        p_mlkf = fmt_m(m(powder_rows, pw, "SDP-ML-KF")),
        p_mlkf_same = fmt_m(same(powder_rows, pw, "SDP-ML-KF")),
        p_sdp = fmt_m(m(powder_rows, pw, "SDP")),
        v_tuned = verdict(m(powder_rows, pw, "CV2X-LOCA-tuned"), same(powder_rows, pw, "CV2X-LOCA-tuned")),
        v_sdp = verdict(m(powder_rows, pw, "SDP"), m(powder_rows, pw, "strongest RSU")),
        v_rss = verdict(m(powder_rows, pw, "CV2X-LOCA-RSS"), m(powder_rows, pw, "strongest RSU")),
        sdp_flag = find(powder_rows, pw, "SDP").map_or(0, |r| r.implausible),
        miss_tuned = missing(powder_rows, pw, "CV2X-LOCA-tuned"),
        miss_ekf = missing(powder_rows, pw, "LS-EKF"),
        miss_cf = missing(powder_rows, pw, "CF-LS-UKF"),
        p_rss = fmt_m(m(powder_rows, pw, "CV2X-LOCA-RSS")),
        rss_flag = find(powder_rows, pw, "CV2X-LOCA-RSS").map_or(0, |r| r.implausible),
        left = p.left_out.len(),
    )
}
