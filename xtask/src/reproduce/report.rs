//! Tables (Markdown + CSV) and figures (SVG) from a [`State`].
//!
//! Everything here is a pure function of the state: a merged state gives the same bytes
//! as a single run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

use super::accum::Summary;
use super::experiments::{ENVIRONMENTS, Experiment};
use super::runner::State;

/// Methods the paper leaves out of its figures (after their failure in (iii)–(iv)).
const NOT_IN_FIGURES: [&str; 2] = ["GRNN-UKF", "CF-LS-UKF"];
/// The ablation rows: the first three are not Table III rows.
const ABLATIONS: [&str; 6] = ["SDP", "SDP+C-RSU", "SDP+UKF", "CV2X-LOCA", "CV2X-LOCA-tuned", "CV2X-LOCA-authors"];

fn f(v: f64) -> String {
    if v.is_finite() { format!("{v:.4}") } else { String::new() }
}

fn fo(v: Option<f64>) -> String {
    v.map(f).unwrap_or_default()
}

/// Markdown cell with 2 decimals, as the paper prints.
fn md(v: f64) -> String {
    if v.is_finite() { format!("{v:.2}") } else { "—".to_owned() }
}

fn mdo(v: Option<f64>) -> String {
    v.map(md).unwrap_or_else(|| "—".to_owned())
}

fn summary(state: &State, exp: &str, case: &str, method: &str) -> Option<Summary> {
    state.errors.get(&(exp.to_owned(), case.to_owned(), method.to_owned())).and_then(|e| e.metrics())
}

fn runs_of(state: &State, exp: &str, case: &str) -> usize {
    state.runs.get(&(exp.to_owned(), case.to_owned())).map_or(0, |r| r.len())
}

fn write(dir: &Path, name: &str, text: &str, written: &mut Vec<PathBuf>) -> Result<()> {
    let p = dir.join(name);
    std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    written.push(p);
    Ok(())
}

const CSV_HEADER: &str = "experiment,case,label,x,method,runs,n,missing,ale_m,rmse_m,mae_m,mape_percent,p90_m,longitudinal_mae_m,lateral_mae_m,paper_ale_m,paper_rmse_m,paper_mae_m,paper_mape";

fn csv_row(exp: &Experiment, state: &State, case_idx: usize, method: &str) -> Option<String> {
    let c = &exp.cases[case_idx];
    let s = summary(state, exp.name, &c.key, method)?;
    Some(format!(
        "{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        exp.name,
        c.key,
        c.label,
        c.x,
        method,
        runs_of(state, exp.name, &c.key),
        s.n,
        s.missing,
        f(s.standard.ale),
        f(s.standard.rmse),
        f(s.standard.mae),
        fo(s.standard.mape),
        f(s.p90),
        f(s.longitudinal_mae),
        f(s.lateral_mae),
        f(s.paper.ale),
        f(s.paper.rmse),
        f(s.paper.mae),
        fo(s.paper.mape)
    ))
}

/// Writes every table and figure of `experiments` into `dir`; returns the files.
pub fn write_all(dir: &Path, experiments: &[Experiment], state: &State) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    for exp in experiments.iter().filter(|e| e.runs > 0) {
        // The metrics CSV: every (case, method), plus the bounds.
        let mut csv = String::from(CSV_HEADER);
        csv.push('\n');
        for (i, c) in exp.cases.iter().enumerate() {
            for m in &exp.methods {
                if let Some(row) = csv_row(exp, state, i, m.name()) {
                    csv.push_str(&row);
                    csv.push('\n');
                }
            }
            for b in BOUND_ROWS {
                if let Some((std, paper)) =
                    state.bounds.get(&(exp.name.to_owned(), c.key.clone(), b.to_owned())).and_then(|s| s.rmse_bounds())
                {
                    let _ = writeln!(
                        csv,
                        "{},{},\"{}\",{},{b},{},,,,{},,,,,,,{},,",
                        exp.name,
                        c.key,
                        c.label,
                        c.x,
                        runs_of(state, exp.name, &c.key),
                        f(std),
                        f(paper)
                    );
                }
            }
        }
        write(dir, &format!("{}.csv", exp.name), &csv, &mut written)?;

        if exp.name == "table3" {
            write(dir, "trackers.csv", &trackers_csv(exp, state), &mut written)?;
            write(dir, "table3.md", &table3_markdown(exp, state), &mut written)?;
            write(dir, "ablation.md", &ablation_markdown(exp, state), &mut written)?;
            write(dir, "table3_vs_paper.md", &versus_paper_markdown(exp, state), &mut written)?;
            written.extend(along_road_figures(dir, exp, state)?);
            written.extend(cdf_figures(dir, exp, state)?);
        } else {
            write(dir, &format!("{}.md", exp.name), &sweep_markdown(exp, state), &mut written)?;
            written.push(sweep_figure(dir, exp, state)?);
        }
    }
    Ok(written)
}

/// The bound rows of the tables: the single-fix CRLB, the track's PCRB, and the PCRB
/// matching CV2X-LOCA-RSS's information.
const BOUND_ROWS: [&str; 3] = ["CRLB", "PCRB", "PCRB-RSS"];

fn table3_markdown(exp: &Experiment, state: &State) -> String {
    let mut s = format!("# {}\n\n", exp.title);
    let runs = exp.cases.first().map_or(0, |c| runs_of(state, exp.name, &c.key));
    let _ = writeln!(
        s,
        "{runs} Monte-Carlo runs per case; errors pooled over every instant of every run. \
         CRLB: the Cramér–Rao bound of a single fix with the true per-RSU γ (an RMSE bound); \
         PCRB: the posterior CRB of a constant-velocity track (DWNA 0.5/1.0 m/s²). \
         PCRB-RSS: the posterior CRB matching CV2X-LOCA-RSS's information (its prior from its \
         start epoch, every epoch with a reading, the vehicle's power offset as a nuisance). \
         Methods marked * are oracles.\n"
    );
    for (convention, note) in [
        (
            "paper",
            "the paper's convention (its released code: ALE = mean of half the error, RMSE/MAE = mean of the per-axis values, MAPE a fraction) — compare with the paper's Table III",
        ),
        (
            "standard",
            "the standard convention (ALE = mean ‖e‖, RMSE = √mean ‖e‖², MAE = mean of the per-axis MAE, MAPE in %)",
        ),
    ] {
        let _ = writeln!(s, "## {} convention\n\n{note}.\n", if convention == "paper" { "Paper" } else { "Standard" });
        for speed in [25.0, 100.0] {
            let _ = writeln!(s, "### {speed} km/h\n");
            let mut header = String::from("| Model |");
            let mut rule = String::from("|---|");
            for (_, label) in ENVIRONMENTS {
                let _ = write!(header, " {label} ALE | RMSE | MAE | MAPE |");
                rule.push_str("---:|---:|---:|---:|");
            }
            let _ = writeln!(s, "{header}\n{rule}");
            let mut rows: Vec<String> = exp.methods.iter().map(|m| m.name().to_owned()).collect();
            rows.retain(|m| !ABLATIONS[..3].contains(&m.as_str()));
            rows.extend(BOUND_ROWS.map(str::to_owned));
            for m in rows {
                let oracle = if m == "ML-True" { "*" } else { "" };
                let _ = write!(s, "| {m}{oracle} |");
                for (env, _) in ENVIRONMENTS {
                    let key = format!("{env}@{speed}");
                    if BOUND_ROWS.contains(&m.as_str()) {
                        let b = state.bounds.get(&(exp.name.to_owned(), key, m.clone())).and_then(|b| b.rmse_bounds());
                        let v = b.map(|(std, paper)| if convention == "paper" { paper } else { std });
                        let _ = write!(s, " — | {} | — | — |", mdo(v));
                        continue;
                    }
                    match summary(state, exp.name, &key, &m) {
                        Some(x) => {
                            let c = if convention == "paper" { x.paper } else { x.standard };
                            let _ = write!(s, " {} | {} | {} | {} |", md(c.ale), md(c.rmse), md(c.mae), mdo(c.mape));
                        }
                        None => s.push_str(" — | — | — | — |"),
                    }
                }
                s.push('\n');
            }
            s.push('\n');
        }
    }
    // A method that returns no position for an instant (a failed or diverged fix before
    // its track starts) is not charged an error there: say how often that happened.
    let _ = writeln!(
        s,
        "## Instants without a position\n\nPercentage of the truth instants for which the method returned no \
         position (an error such as a diverged iteration, or no track yet); the metrics above leave them out.\n"
    );
    let mut header = String::from("| Model |");
    let mut rule = String::from("|---|");
    for c in &exp.cases {
        let _ = write!(header, " {} |", c.label);
        rule.push_str("---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for m in &exp.methods {
        let _ = write!(s, "| {} |", m.name());
        for c in &exp.cases {
            match state.errors.get(&(exp.name.to_owned(), c.key.clone(), m.name().to_owned())) {
                Some(e) if e.n + e.missing > 0 => {
                    let _ = write!(s, " {:.2} |", 100.0 * e.missing as f64 / (e.n + e.missing) as f64);
                }
                _ => s.push_str(" — |"),
            }
        }
        s.push('\n');
    }
    s.push('\n');
    s.push_str(&trackers_markdown(exp, state));
    s
}

/// Per (case, tracking method): the standard 2-D RMSE over PCRB-RSS, the p95 error, the
/// runs that leave the 10 m band after the start transient, and the mean NEES — issue
/// 14's targets, measured by the reproduction.
struct TrackerRow {
    ratio: Option<f64>,
    p95: Option<f64>,
    diverged: Option<(u64, u64)>,
    nees: Option<f64>,
}

/// One metric's cell of a [`TrackerRow`].
type CellOf = fn(&TrackerRow) -> String;

fn tracker_row(exp: &Experiment, state: &State, case: &str, method: &str) -> TrackerRow {
    let key = (exp.name.to_owned(), case.to_owned(), method.to_owned());
    let errors = state.errors.get(&key).filter(|e| e.n > 0);
    let bound = state.bounds.get(&(exp.name.to_owned(), case.to_owned(), "PCRB-RSS".to_owned()));
    let rmse = summary(state, exp.name, case, method).map(|s| s.standard.rmse);
    let track = state.tracks.get(&key);
    TrackerRow {
        ratio: rmse.zip(bound.and_then(|b| b.rmse_bounds())).map(|(r, (b, _))| r / b),
        p95: errors.map(|e| e.quantile(0.95)),
        diverged: track.map(|t| (t.diverged, t.runs)),
        nees: track.and_then(|t| t.mean_nees()),
    }
}

fn tracking_methods(exp: &Experiment) -> impl Iterator<Item = &'static str> + '_ {
    exp.methods.iter().filter(|m| m.info().tracker).map(|m| m.name())
}

fn trackers_csv(exp: &Experiment, state: &State) -> String {
    let mut s =
        String::from("experiment,case,method,runs,rmse_over_pcrb_rss,p95_m,runs_above_10m_after_2s,mean_nees\n");
    for c in &exp.cases {
        for m in tracking_methods(exp) {
            let r = tracker_row(exp, state, &c.key, m);
            let Some((diverged, runs)) = r.diverged else { continue };
            let _ = writeln!(
                s,
                "{},{},{m},{runs},{},{},{diverged},{}",
                exp.name,
                c.key,
                fo(r.ratio),
                fo(r.p95),
                fo(r.nees)
            );
        }
    }
    s
}

fn trackers_markdown(exp: &Experiment, state: &State) -> String {
    let mut s = format!(
        "## The tracking methods against issue 14's targets\n\nStandard convention. RMSE / PCRB-RSS: the 2-D RMSE over \
         the bound of CV2X-LOCA-RSS's information (the matching bound of CV2X-LOCA-RSS and CV2X-LOCA-RSS-road, for which \
         the target is ≤ 1.15; for the fix-based filters a reference only). p95: the 95th percentile of the error, to \
         0.05 m (target ≤ 3 m in (i)–(iii)). Runs above 10 m: runs with an error above {} m more than {} s after the \
         vehicle's first instant (target: none in (i)–(iii)). Mean NEES: the 2-D position NEES over the same instants \
         (2 for a consistent filter; below 2 a conservative one).\n",
        super::accum::DIVERGED_M,
        super::accum::SETTLED_S
    );
    let mut header = String::from("| Model | metric |");
    let mut rule = String::from("|---|---|");
    for c in &exp.cases {
        let _ = write!(header, " {} |", c.label);
        rule.push_str("---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for m in tracking_methods(exp) {
        let rows: Vec<TrackerRow> = exp.cases.iter().map(|c| tracker_row(exp, state, &c.key, m)).collect();
        let lines: [(&str, CellOf); 4] = [
            ("RMSE / PCRB-RSS", |r| mdo(r.ratio)),
            ("p95 (m)", |r| mdo(r.p95)),
            ("runs above 10 m", |r| r.diverged.map_or_else(|| "—".to_owned(), |(d, n)| format!("{d} / {n}"))),
            ("mean NEES", |r| mdo(r.nees)),
        ];
        for (metric, cell) in &lines {
            let _ = write!(s, "| {m} | {metric} |");
            for r in &rows {
                let _ = write!(s, " {} |", cell(r));
            }
            s.push('\n');
        }
    }
    s
}

/// Our Table III beside the paper's, cell by cell, in the paper's convention.
fn versus_paper_markdown(exp: &Experiment, state: &State) -> String {
    let mut s = String::from(
        "# Table III: the paper's numbers beside ours\n\nPaper's convention (ALE = mean of half the Euclidean error; \
         RMSE, MAE = mean of the per-axis values; MAPE a fraction). Each cell: paper / ours. The standard-convention \
         values are in table3.md.\n",
    );
    for speed in [25.0, 100.0] {
        for (i, (env, label)) in ENVIRONMENTS.iter().enumerate() {
            let key = format!("{env}@{speed}");
            let _ = writeln!(
                s,
                "\n## {label}, {speed} km/h\n\n| Model | ALE | RMSE | MAE | MAPE |\n|---|---:|---:|---:|---:|"
            );
            for m in exp.methods.iter().map(|m| m.name()).filter(|m| !ABLATIONS[..3].contains(m)) {
                // CV2X-LOCA-authors is set beside the paper's CV2X-LOCA row: the question
                // is whether the authors' own filter settings reproduce it.
                let paper = super::paper::table3(speed, if m == "CV2X-LOCA-authors" { "CV2X-LOCA" } else { m }, i);
                let ours = summary(state, exp.name, &key, m).map(|x| x.paper);
                let cell = |p: Option<f64>, o: Option<f64>| format!("{} / {}", mdo(p), mdo(o));
                let _ = writeln!(
                    s,
                    "| {m} | {} | {} | {} | {} |",
                    cell(paper.map(|p| p[0]), ours.map(|o| o.ale)),
                    cell(paper.map(|p| p[1]), ours.map(|o| o.rmse)),
                    cell(paper.map(|p| p[2]), ours.map(|o| o.mae)),
                    cell(paper.map(|p| p[3]), ours.and_then(|o| o.mape)),
                );
            }
        }
    }
    s
}

fn ablation_markdown(exp: &Experiment, state: &State) -> String {
    let mut s = String::from(
        "# Ablations: what each stage of CV2X-LOCA contributes\n\nStandard convention (ALE and RMSE in metres), same runs as Table III.\n\n| Variant |",
    );
    let mut rule = String::from("|---|");
    for c in &exp.cases {
        let _ = write!(s, " {} ALE | RMSE |", c.label);
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(s, "\n{rule}");
    for m in ABLATIONS {
        let _ = write!(s, "| {m} |");
        for c in &exp.cases {
            match summary(state, exp.name, &c.key, m) {
                Some(x) => {
                    let _ = write!(s, " {} | {} |", md(x.standard.ale), md(x.standard.rmse));
                }
                None => s.push_str(" — | — |"),
            }
        }
        s.push('\n');
    }
    s
}

fn sweep_markdown(exp: &Experiment, state: &State) -> String {
    let mut s =
        format!("# {}\n\nALE (m), standard convention; paper convention in parentheses.\n\n| Method |", exp.title);
    let mut rule = String::from("|---|");
    for c in &exp.cases {
        let _ = write!(s, " {} |", c.label);
        rule.push_str("---:|");
    }
    let _ = writeln!(s, "\n{rule}");
    for m in &exp.methods {
        let _ = write!(s, "| {} |", m.name());
        for c in &exp.cases {
            match summary(state, exp.name, &c.key, m.name()) {
                Some(x) => {
                    let _ = write!(s, " {} ({}) |", md(x.standard.ale), md(x.paper.ale));
                }
                None => s.push_str(" — |"),
            }
        }
        s.push('\n');
    }
    let runs = exp.cases.first().map_or(0, |c| runs_of(state, exp.name, &c.key));
    let _ = writeln!(s, "\n{runs} runs per case.");
    s
}

fn palette(i: usize) -> RGBColor {
    // Distinct colours for every series of a sweep (14 methods); Table III's charts of
    // every method wrap around.
    const C: [RGBColor; 16] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(0, 0, 0),
        RGBColor(255, 0, 255),
        RGBColor(0, 100, 0),
        RGBColor(0, 0, 139),
        RGBColor(184, 134, 11),
        RGBColor(128, 0, 0),
    ];
    C[i % C.len()]
}

/// A line chart of several named series; `log_y` puts the y axis on a log scale (errors
/// that span orders of magnitude between methods, as LLS's against the filters').
fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    log_y: bool,
) -> Result<()> {
    let pts = series.iter().flat_map(|(_, p)| p.iter().copied());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, 0.0f64);
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        if y.is_finite() && y > 0.0 {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() || x1 <= x0 {
        (x0, x1) = (x0.min(0.0), x0.max(0.0) + 1.0);
    }
    let y1 = if y1 > 0.0 { y1 * 1.05 } else { 1.0 };
    let y0 = if y0.is_finite() && y0 < y1 { y0 / 1.2 } else { y1 / 10.0 };
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    // The two axis types are different Rust types: one body, expanded for each.
    macro_rules! draw_on {
        ($y_range:expr) => {{
            let mut chart = ChartBuilder::on(&root)
                .caption(title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, $y_range)?;
            chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw()?;
            for (i, (name, p)) in series.iter().enumerate() {
                let color = palette(i);
                let visible = p.iter().copied().filter(|(_, y)| y.is_finite() && (!log_y || *y > 0.0));
                chart
                    .draw_series(LineSeries::new(visible, color.stroke_width(2)))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()?;
        }};
    }
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        if log_y {
            draw_on!((y0..y1).log_scale());
        } else {
            draw_on!(0.0..y1);
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))
}

fn figure_methods(exp: &Experiment) -> impl Iterator<Item = &'static str> + '_ {
    exp.methods.iter().map(|m| m.name()).filter(|n| !NOT_IN_FIGURES.contains(n) && !ABLATIONS[..3].contains(n))
}

fn along_road_figures(dir: &Path, exp: &Experiment, state: &State) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut csv = String::from("case,method,x_m,mean_error_m\n");
    for c in &exp.cases {
        let mut series = Vec::new();
        for m in figure_methods(exp) {
            if let Some(a) = state.along_road.get(&(exp.name.to_owned(), c.key.clone(), m.to_owned())) {
                let pts = a.points();
                for (x, e) in &pts {
                    let _ = writeln!(csv, "{},{m},{x},{}", c.key, f(*e));
                }
                series.push((m.to_owned(), pts));
            }
        }
        let p = dir.join(format!("fig4_{}.svg", c.key.replace('@', "_")));
        line_chart(
            &p,
            &format!("Fig. 4: error along the road, {}", c.label),
            "x along the road (m)",
            "mean error (m, log scale)",
            &series,
            true,
        )?;
        out.push(p);
    }
    let p = dir.join("fig4.csv");
    std::fs::write(&p, csv)?;
    out.push(p);
    Ok(out)
}

fn cdf_figures(dir: &Path, exp: &Experiment, state: &State) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut csv = String::from("case,method,error_m,cdf\n");
    for c in &exp.cases {
        let mut series = Vec::new();
        for m in figure_methods(exp) {
            if let Some(e) = state.errors.get(&(exp.name.to_owned(), c.key.clone(), m.to_owned())) {
                // The figure's x axis stops at 30 m; the CSV keeps every bin.
                let pts = e.cdf_points();
                for (x, p) in &pts {
                    let _ = writeln!(csv, "{},{m},{x},{}", c.key, f(*p));
                }
                series.push((m.to_owned(), pts.into_iter().filter(|(x, _)| *x <= 30.0).collect()));
            }
        }
        let p = dir.join(format!("cdf_{}.svg", c.key.replace('@', "_")));
        line_chart(&p, &format!("Error CDF, {}", c.label), "error (m)", "fraction of instants", &series, false)?;
        out.push(p);
    }
    let p = dir.join("cdf.csv");
    std::fs::write(&p, csv)?;
    out.push(p);
    Ok(out)
}

fn sweep_figure(dir: &Path, exp: &Experiment, state: &State) -> Result<PathBuf> {
    let series: Vec<(String, Vec<(f64, f64)>)> = figure_methods(exp)
        .map(|m| {
            let pts = exp
                .cases
                .iter()
                .filter_map(|c| summary(state, exp.name, &c.key, m).map(|s| (c.x, s.standard.ale)))
                .collect();
            (m.to_owned(), pts)
        })
        .collect();
    let p = dir.join(format!("{}.svg", exp.name));
    line_chart(&p, exp.title, exp.x_label.unwrap_or("case"), "ALE (m, standard convention, log scale)", &series, true)?;
    Ok(p)
}
