//! `cv2x-loca evaluate`: compare a track with the truth and print ALE, RMSE, MAE, MAPE,
//! the 90th percentile and the longitudinal/lateral errors, in the standard convention,
//! the paper's (Table III, the authors' released code), or both.

use std::io::Write;
use std::path::PathBuf;

use cv2x_metrics::Metrics;

/// Which convention to print.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Convention {
    /// ALE = mean error, RMSE = sqrt(mean squared error), MAPE in percent.
    Standard,
    /// ALE = mean of half the error; RMSE, MAE, MAPE = means of the two per-axis values.
    Paper,
}

/// Arguments of `evaluate`.
#[derive(Debug, clap::Args)]
pub struct EvaluateArgs {
    /// The track CSV (needs `mac`, `timestamp`, `x`, `y`; rows whose `flags` name
    /// `implausible` are counted apart, not in the metrics; other columns are ignored).
    #[arg(long, value_name = "T.csv")]
    pub track: PathBuf,
    /// The truth CSV (`mac`, `timestamp`, `x`, `y`).
    #[arg(long, value_name = "truth.csv")]
    pub truth: PathBuf,
    /// Print only this convention (default: both).
    #[arg(long, value_enum)]
    pub convention: Option<Convention>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `evaluate`.
///
/// # Errors
/// A missing or malformed file (with the line), or no track row pairing with the truth.
pub fn run(args: EvaluateArgs) -> anyhow::Result<()> {
    let mut out = crate::output::stdout();
    let track = cv2x_formats::read_positions_path(&args.track)?;
    let truth = cv2x_formats::read_truth_path(&args.truth)?;
    let pairing = cv2x_metrics::pair_positions(track.points.iter().copied(), &truth);
    let m = cv2x_metrics::metrics(&pairing.pairs)?;
    let show = |c: Convention| args.convention.is_none_or(|x| x == c);
    if args.json {
        let mut json = serde_json::json!({
            "count": m.count,
            "track_rows_without_truth": pairing.unmatched_track,
            "duplicate_track_rows": pairing.duplicate_track,
            "truth_rows_without_estimate": pairing.unmatched_truth,
            "track_rows_without_position": track.without_position,
            "implausible_track_rows": track.implausible.len(),
            "mape_excluded_zero_truth": { "x": m.mape_excluded.0, "y": m.mape_excluded.1 },
        });
        if show(Convention::Standard) {
            json["standard"] = serde_json::to_value(m.standard)?;
        }
        if show(Convention::Paper) {
            json["paper"] = serde_json::to_value(m.paper)?;
        }
        writeln!(out, "{}", serde_json::to_string_pretty(&json)?)?;
        return Ok(());
    }
    writeln!(
        out,
        "paired {} estimates with the truth ({} track rows without truth, {} duplicate track rows, \
         {} truth instants without estimate, {} track rows without position)",
        m.count, pairing.unmatched_track, pairing.duplicate_track, pairing.unmatched_truth, track.without_position
    )?;
    if !track.implausible.is_empty() {
        writeln!(
            out,
            "{} track rows flagged implausible are left out of the metrics (they are not counted as estimates)",
            track.implausible.len()
        )?;
    }
    if show(Convention::Standard) {
        print_standard(&mut out, &m)?;
    }
    if show(Convention::Paper) {
        print_paper(&mut out, &m)?;
    }
    Ok(())
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "n/a (every truth component is zero)".to_owned(), |x| format!("{x:.4}{unit}"))
}

fn print_standard(out: &mut impl Write, m: &Metrics) -> std::io::Result<()> {
    let s = &m.standard;
    writeln!(out, "standard convention:")?;
    writeln!(out, "  ALE   {:>10.4} m   mean Euclidean error", s.ale_m)?;
    writeln!(out, "  RMSE  {:>10.4} m   sqrt of the mean squared Euclidean error", s.rmse_m)?;
    writeln!(out, "  MAE   {:>10.4} m   mean |error| over both coordinates", s.mae_m)?;
    writeln!(
        out,
        "  MAPE  {:>12}   mean |error|/|truth| over both coordinates (depends on where the frame's origin is)",
        opt(s.mape_percent, " %")
    )?;
    writeln!(out, "  P90   {:>10.4} m   90th percentile of the Euclidean error", s.p90_m)?;
    for (name, a) in [("longitudinal (x)", &s.longitudinal), ("lateral (y)", &s.lateral)] {
        writeln!(
            out,
            "  {name:<17} bias {:.4} m, MAE {:.4} m, RMSE {:.4} m, P90 |e| {:.4} m",
            a.bias_m, a.mae_m, a.rmse_m, a.p90_abs_m
        )?;
    }
    if m.mape_excluded != (0, 0) {
        writeln!(
            out,
            "  (MAPE leaves out {} x and {} y truth components equal to zero)",
            m.mape_excluded.0, m.mape_excluded.1
        )?;
    }
    Ok(())
}

fn print_paper(out: &mut impl Write, m: &Metrics) -> std::io::Result<()> {
    let p = &m.paper;
    writeln!(out, "paper convention (Table III, the authors' released code):")?;
    writeln!(out, "  ALE   {:>10.4} m   mean of half the Euclidean error", p.ale_m)?;
    writeln!(out, "  RMSE  {:>10.4} m   mean of the x and y RMSEs", p.rmse_m)?;
    writeln!(out, "  MAE   {:>10.4} m   mean of the x and y MAEs", p.mae_m)?;
    writeln!(
        out,
        "  MAPE  {:>12}   mean of the x and y mean |error|/|truth| (a fraction; depends on the frame's origin)",
        opt(p.mape, "")
    )?;
    Ok(())
}
