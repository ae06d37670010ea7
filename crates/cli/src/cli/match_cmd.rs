//! `cv2x-loca match`: stage 1 of CV2X-LOCA (the paper's §III-B, Eq. 3) on files.
//!
//! Reads the RSU table and the logs (formats in `docs/formats.md`) with `data-match`,
//! writes `snapshots.csv`, and prints the matching report — every input record used,
//! merged or rejected with its file, line and reason — as text or, with `--json`, as
//! JSON on stdout. The exit code is non-zero on an error (unreadable file, missing
//! column, bad RSU table, bad option) and, with `--strict`, when any record was
//! rejected. The output is written to `<out>.partial` and renamed when complete, so a
//! failed run never leaves a truncated `snapshots.csv` behind.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use cv2x_data_match::{LogKind, MatchConfig, Matcher, RsuTable, SnapshotWriter};

/// Arguments of `cv2x-loca match`.
#[derive(Debug, clap::Args)]
pub struct MatchArgs {
    /// The RSU table and the logs.
    #[command(flatten)]
    pub inputs: super::inputs::LogInputs,
    /// Where to write the snapshots (`snapshots.csv` format).
    #[arg(long, value_name = "CSV")]
    pub out: PathBuf,
    /// Matching tolerance (ms): readings of a vehicle within it of an instant's first
    /// reading form one snapshot.
    #[arg(long, value_name = "MS", default_value_t = 50.0, allow_hyphen_values = true)]
    pub tolerance_ms: f64,
    /// Lowest accepted RSSI (dBm).
    #[arg(long, value_name = "DBM", default_value_t = -150.0, allow_hyphen_values = true)]
    pub rssi_min: f64,
    /// Highest accepted RSSI (dBm).
    #[arg(long, value_name = "DBM", default_value_t = 0.0, allow_hyphen_values = true)]
    pub rssi_max: f64,
    /// Do not estimate and correct the RSU clock offsets.
    #[arg(long)]
    pub no_clock_correction: bool,
    /// Write every rejection (`file,line,reason,detail`) to this CSV file; the report
    /// lists at most `--max-listed` of them.
    #[arg(long, value_name = "CSV")]
    pub rejections: Option<PathBuf>,
    /// How many rejections the report lists one by one (all are counted).
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub max_listed: usize,
    /// Records sorted in memory before a run is spilled to the temporary directory
    /// (40 bytes each).
    #[arg(long, value_name = "RECORDS", default_value_t = 1 << 20)]
    pub sort_buffer: usize,
    /// Directory for the temporary sort runs (default: the system's).
    #[arg(long, value_name = "DIR")]
    pub tmp_dir: Option<PathBuf>,
    /// Exit with a non-zero status if any record was rejected.
    #[arg(long)]
    pub strict: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `cv2x-loca match`.
///
/// # Errors
/// Unreadable or malformed input files, an unwritable output, invalid options, or —
/// with `--strict` — any rejected record (after the output and report are written).
pub fn run(args: MatchArgs) -> anyhow::Result<()> {
    let config = MatchConfig {
        tolerance_s: args.tolerance_ms / 1e3,
        rssi_range_dbm: (args.rssi_min, args.rssi_max),
        sort_buffer_records: args.sort_buffer,
        temp_dir: args.tmp_dir.clone(),
        max_listed_rejections: args.max_listed,
        correct_rsu_clocks: !args.no_clock_correction,
    };
    let rsus = RsuTable::from_path(&args.inputs.rsus)?;
    let mut matcher = Matcher::new(&rsus, config)?;
    if let Some(path) = &args.rejections {
        let f = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        matcher.log_rejections_to(BufWriter::new(f), &path.display().to_string())?;
    }
    for (kind, paths) in [
        (LogKind::VehicleLog, &args.inputs.log),
        (LogKind::RsuLog, &args.inputs.rsu_log),
        (LogKind::Beacons, &args.inputs.beacons),
    ] {
        for p in paths {
            matcher.add_path(kind, p)?;
        }
    }

    let partial = partial_path(&args.out);
    let result = write_snapshots(matcher, &partial);
    let done = match result {
        Ok(done) => done,
        Err(e) => {
            // Best effort: the partial file is useless after an error.
            let _ = std::fs::remove_file(&partial);
            return Err(e);
        }
    };
    std::fs::rename(&partial, &args.out)
        .with_context(|| format!("renaming {} to {}", partial.display(), args.out.display()))?;

    let report = &done.report;
    if args.json {
        println!("{}", report.to_json());
    } else {
        print!("{report}");
        println!("  snapshots written to {}", args.out.display());
    }
    if args.strict && !report.is_clean() {
        anyhow::bail!("--strict: {} of {} records were rejected (see the report)", report.rejected(), report.records());
    }
    Ok(())
}

/// Matches and streams the snapshots into `path`.
fn write_snapshots(matcher: Matcher, path: &Path) -> anyhow::Result<cv2x_data_match::Finished> {
    let name = path.display().to_string();
    let file = File::create(path).with_context(|| format!("creating {name}"))?;
    let io_err = |source| cv2x_data_match::Error::Io { path: name.clone(), source };
    let mut writer = SnapshotWriter::new(BufWriter::with_capacity(1 << 16, file)).map_err(io_err)?;
    let done = matcher.finish(|s| writer.write(&s).map_err(io_err))?;
    let inner = writer.into_inner().map_err(io_err)?;
    inner.into_inner().map_err(|e| io_err(e.into_error()))?;
    Ok(done)
}

/// `<out>.partial`, beside the output.
fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().map(std::ffi::OsStr::to_os_string).unwrap_or_default();
    name.push(".partial");
    out.with_file_name(name)
}
