//! `cv2x-loca evaluate`: compare a track with the truth and print ALE, RMSE, MAE, MAPE,
//! the 90th percentile and the longitudinal/lateral errors, in the standard convention,
//! the paper's (Table III, the authors' released code), or both; optionally draw the run
//! as an SVG ([`super::plot`]).
//!
//! A truth in `lat`,`lon` (a GNSS or survey reference) is compared with the track's
//! `lat`,`lon` columns, both put in one local east-north frame: the RSU table's (`--rsus`,
//! so that x and y are the track's own), or else one centred on the truth. The frame's
//! origin is printed, since MAPE and the split into x and y depend on it.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use cv2x_formats::geo::LocalFrame;
use cv2x_formats::{CoordinateKind, PositionColumns, RsuTable, TrackPositions, TruthRows};
use cv2x_metrics::Metrics;
use cv2x_rss_model::TruthPoint;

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
    /// The truth CSV: `mac`, `timestamp` and either `x`, `y` (metres, the RSU table's
    /// frame) or `lat`, `lon` (degrees; then the track's `lat`, `lon` are compared).
    #[arg(long, value_name = "truth.csv")]
    pub truth: PathBuf,
    /// The RSU table: its frame puts a truth in `lat`,`lon` in metres (default: a frame
    /// centred on the truth), and `--plot` draws its RSUs.
    #[arg(long, value_name = "rsus.csv")]
    pub rsus: Option<PathBuf>,
    /// Also draw the RSUs, the truth, the track and the error over time into this SVG.
    #[arg(long, value_name = "run.svg")]
    pub plot: Option<PathBuf>,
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
    let mut inputs: Vec<(&'static str, &Path)> = vec![("--track", &args.track), ("--truth", &args.truth)];
    inputs.extend(args.rsus.as_deref().map(|p| ("--rsus", p)));
    if let Some(plot) = &args.plot {
        crate::output::refuse_inputs_as_outputs(&[("--plot", plot)], &inputs)?;
    }
    let mut out = crate::output::stdout();
    let table = args.rsus.as_deref().map(RsuTable::from_path).transpose()?;
    let (track, truth, frame) = read_in_one_frame(&args, table.as_ref())?;
    let pairing = cv2x_metrics::pair_positions(track.points.iter().copied(), &truth);
    let m = cv2x_metrics::metrics(&pairing.pairs)?;
    if let Some(plot) = &args.plot {
        let rsus: Vec<_> = table.as_ref().map(|t| t.rsus().collect()).unwrap_or_default();
        super::plot::draw_run(plot, &rsus, &truth, &track, &pairing.pairs)
            .with_context(|| format!("drawing {}", plot.display()))?;
    }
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
        if let Some((f, source)) = frame {
            json["frame"] = serde_json::json!({
                "origin_lat_deg": f.origin_lat_deg,
                "origin_lon_deg": f.origin_lon_deg,
                "origin": source.name(),
                "axes": "x east, y north (m)",
            });
        }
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
    if let Some((f, source)) = frame {
        writeln!(
            out,
            "compared in lat/lon, in the local east-north frame at lat {:.8}, lon {:.8} ({}): x east, y north",
            f.origin_lat_deg,
            f.origin_lon_deg,
            source.describe()
        )?;
    }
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

/// Where the frame of a comparison in degrees comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FrameSource {
    /// The RSU table's frame (`--rsus`): x and y are the track's own.
    RsuTable,
    /// A frame centred on the truth (no geodetic `--rsus`).
    TruthCentroid,
}

impl FrameSource {
    fn name(self) -> &'static str {
        match self {
            FrameSource::RsuTable => "rsu-table",
            FrameSource::TruthCentroid => "truth-centroid",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            FrameSource::RsuTable => "the RSU table's frame, centred on its RSUs",
            FrameSource::TruthCentroid => "centred on the truth; give --rsus for the track's own frame",
        }
    }
}

/// The frame a comparison in degrees was made in, and where it comes from.
type DegreesFrame = Option<(LocalFrame, FrameSource)>;

/// The track and the truth in metres in one frame, and that frame when the truth is in
/// degrees.
fn read_in_one_frame(
    args: &EvaluateArgs,
    table: Option<&RsuTable>,
) -> anyhow::Result<(TrackPositions, Vec<TruthPoint>, DegreesFrame)> {
    let truth_name = args.truth.display().to_string();
    match cv2x_formats::read_truth_rows_path(&args.truth)? {
        TruthRows::Metric(rows) => Ok((cv2x_formats::read_positions_path(&args.track)?, rows, None)),
        TruthRows::Geodetic(rows) => {
            let (frame, source) = match table.map(RsuTable::coordinate_kind) {
                Some(CoordinateKind::Geodetic(f)) => (f, FrameSource::RsuTable),
                Some(CoordinateKind::Metric) => anyhow::bail!(
                    "{truth_name}: the truth is in lat/lon but the RSU table {} is in metres: \
                     there is no frame linking them (give a truth in x, y)",
                    table.map_or("", RsuTable::path)
                ),
                None => {
                    let pts: Vec<(f64, f64)> = rows.iter().map(|g| (g.lat_deg, g.lon_deg)).collect();
                    let f =
                        LocalFrame::centred_on(&pts).with_context(|| format!("{truth_name}: the truth has no row"))?;
                    (f, FrameSource::TruthCentroid)
                }
            };
            let file = std::fs::File::open(&args.track).with_context(|| format!("opening {}", args.track.display()))?;
            let track = cv2x_formats::read_positions_from(
                file,
                &args.track.display().to_string(),
                PositionColumns::Degrees(frame),
            )
            .with_context(|| format!("{truth_name} is in lat/lon, so the track's lat, lon columns are compared"))?;
            let truth = TruthRows::Geodetic(rows).into_local(Some(&frame), &truth_name)?;
            Ok((track, truth, Some((frame, source))))
        }
    }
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
