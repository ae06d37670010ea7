//! `cv2x-loca match`: stage 1 of CV2X-LOCA (the paper's §III-B, Eq. 3) on files.
//!
//! Reads the RSU table and the logs (formats in `docs/formats.md`) with `data-match`,
//! writes `snapshots.csv`, and prints the matching report — every input record used,
//! merged or rejected with its file, line and reason — as text or, with `--json`, as
//! JSON on stdout. The exit code is non-zero on an error (unreadable file, missing
//! column, bad RSU table, bad option), when no snapshot was formed (unless
//! `--allow-empty`) and, with `--strict`, when any record was rejected.
//!
//! Outputs go through [`crate::output`]: `--out` and `--rejections` are refused if
//! either is one of the inputs (or both are one file) before anything is opened; both
//! are written atomically, so a failed run leaves earlier files as they were and no
//! temporary file behind; a pipe or device is written directly; `-` is stdout. The
//! sort's spill files live in a scratch directory removed at the end and on Ctrl-C.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use anyhow::Context;
use cv2x_data_match::{LogKind, MatchConfig, Matcher, SnapshotWriter};

use crate::output::{Output, ScratchDir, refuse_inputs_as_outputs};

/// Arguments of `cv2x-loca match`.
#[derive(Debug, clap::Args)]
pub struct MatchArgs {
    /// The RSU table and the logs.
    #[command(flatten)]
    pub inputs: super::inputs::LogInputs,
    /// Where to write the snapshots (`snapshots.csv` format; `-`: standard output, the
    /// report then goes to stderr). Never one of the inputs.
    #[arg(long, value_name = "CSV")]
    pub out: PathBuf,
    /// Matching tolerance (ms, finite and > 0): readings of a vehicle within it of an
    /// instant's first reading form one snapshot.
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
    /// Succeed even if no snapshot was formed (by default such a run fails).
    #[arg(long)]
    pub allow_empty: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The matching tolerance from `--tolerance-ms`, in seconds: the one rule of every
/// command (finite and > 0; a zero tolerance never merges the two logs' readings).
///
/// # Errors
/// The message names the flag and the accepted range.
pub fn tolerance_s(tolerance_ms: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(
        tolerance_ms.is_finite() && tolerance_ms > 0.0,
        "--tolerance-ms must be a finite number > 0 (milliseconds), got {}",
        cv2x_rss_model::error::readable(tolerance_ms)
    );
    Ok(tolerance_ms / 1e3)
}

/// A writer shared with the matcher (which owns its rejection sink until it finishes),
/// so that the rejection file can be committed afterwards.
#[derive(Debug, Clone)]
struct Shared(Arc<Mutex<Output>>);

impl Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner).flush()
    }
}

/// Runs `cv2x-loca match`.
///
/// # Errors
/// Unreadable or malformed input files, an unwritable output, invalid options, or —
/// with `--strict` — any rejected record (after the output and report are written).
pub fn run(args: MatchArgs) -> anyhow::Result<()> {
    let mut outputs: Vec<(&str, &Path)> = vec![("--out", args.out.as_path())];
    outputs.extend(args.rejections.as_deref().map(|p| ("--rejections", p)));
    refuse_inputs_as_outputs(&outputs, &args.inputs.files())?;
    anyhow::ensure!(
        !(args.out == Path::new("-") && args.rejections.as_deref() == Some(Path::new("-"))),
        "--out and --rejections cannot both be standard output (-)"
    );
    let tolerance_s = tolerance_s(args.tolerance_ms)?;
    for (flag, v) in [("--rssi-min", args.rssi_min), ("--rssi-max", args.rssi_max)] {
        anyhow::ensure!(v.is_finite(), "{flag} must be a finite number of dBm, got {v}");
    }
    anyhow::ensure!(
        args.rssi_min <= args.rssi_max,
        "--rssi-min ({}) must not exceed --rssi-max ({})",
        args.rssi_min,
        args.rssi_max
    );
    anyhow::ensure!(args.sort_buffer >= 1, "--sort-buffer must be at least 1 record");
    // The sort's spill files go into a scratch directory of their own, removed when the
    // run ends and when it is interrupted.
    let scratch = scratch_dir(args.tmp_dir.as_deref())?;
    let config = MatchConfig {
        tolerance_s,
        rssi_range_dbm: (args.rssi_min, args.rssi_max),
        sort_buffer_records: args.sort_buffer,
        temp_dir: Some(scratch.path().to_owned()),
        max_listed_rejections: args.max_listed,
        correct_rsu_clocks: !args.no_clock_correction,
        time_unit: args.inputs.time_unit.into(),
    };
    let rsus = super::inputs::read_rsu_table(&args.inputs.rsus)?;
    let mut matcher = Matcher::new(&rsus, config)?;
    let rejections = match &args.rejections {
        Some(path) => {
            let shared = Shared(Arc::new(Mutex::new(Output::create(path)?)));
            matcher.log_rejections_to(shared.clone(), &path.display().to_string())?;
            Some(shared)
        }
        None => None,
    };
    for (kind, paths) in [
        (LogKind::VehicleLog, &args.inputs.log),
        (LogKind::RsuLog, &args.inputs.rsu_log),
        (LogKind::Beacons, &args.inputs.beacons),
    ] {
        for p in paths {
            matcher.add_path(kind, p)?;
        }
    }

    // Until the commits below, an earlier `--out` or `--rejections` file is untouched.
    let mut out = Output::create(&args.out)?;
    let done = write_snapshots(matcher, &mut out)?;
    drop(scratch);
    let report = &done.report;
    if args.strict && !report.is_clean() {
        print_report(&args, report)?;
        anyhow::bail!(
            "--strict: {} of {} records were rejected (see the report); no file was written",
            report.rejected(),
            report.records()
        );
    }
    if report.snapshots == 0 && !args.allow_empty {
        print_report(&args, report)?;
        anyhow::bail!(
            "no snapshot was formed ({} input records, {} rejected): nothing written; --allow-empty accepts such a run",
            report.records(),
            report.rejected()
        );
    }
    out.commit()?;
    if let Some(Shared(shared)) = rejections {
        // The matcher, which held the other handle, is gone.
        let output = Arc::try_unwrap(shared)
            .map_err(|_| anyhow::anyhow!("internal: the rejection log is still shared"))?
            .into_inner()
            .unwrap_or_else(PoisonError::into_inner);
        output.commit()?;
    }
    print_report(&args, report)?;
    if !args.json {
        let mut w = report_sink(&args);
        writeln!(w, "  snapshots written to {}", args.out.display())?;
    }
    Ok(())
}

/// The scratch directory of the sort, in `--tmp-dir` if given, with the real reason
/// when it cannot be made there.
fn scratch_dir(tmp_dir: Option<&Path>) -> anyhow::Result<ScratchDir> {
    let Some(dir) = tmp_dir else { return ScratchDir::new(None) };
    let flag = format!("--tmp-dir {}", dir.display());
    match std::fs::metadata(dir) {
        Err(e) => anyhow::bail!("{flag}: {e}"),
        Ok(m) if !m.is_dir() => anyhow::bail!("{flag} is not a directory"),
        Ok(m) if m.permissions().readonly() => anyhow::bail!("{flag} is read-only"),
        Ok(_) => {}
    }
    ScratchDir::new(Some(dir)).map_err(|e| {
        let reason = e.root_cause().to_string();
        anyhow::anyhow!(
            "{flag} does not accept new files (a read-only or special file system such as /proc?): creating a \
             directory there failed: {reason}"
        )
    })
}

/// Where the report goes: stdout, or stderr when the snapshots go to stdout.
fn report_sink(args: &MatchArgs) -> Box<dyn Write> {
    if args.out == Path::new("-") { Box::new(std::io::stderr().lock()) } else { Box::new(crate::output::stdout()) }
}

/// Prints the report (text or JSON).
fn print_report(args: &MatchArgs, report: &cv2x_data_match::Report) -> anyhow::Result<()> {
    let mut w = report_sink(args);
    if args.json {
        writeln!(w, "{}", report.to_json())?;
    } else {
        write!(w, "{report}")?;
    }
    w.flush()?;
    Ok(())
}

/// Matches and streams the snapshots into `out`.
fn write_snapshots(matcher: Matcher, out: &mut Output) -> anyhow::Result<cv2x_data_match::Finished> {
    let name = out.path().display().to_string();
    let io_err = |error| cv2x_data_match::Error::Io { path: name.clone(), error };
    let mut writer = SnapshotWriter::new(out).map_err(io_err)?;
    let done = matcher.finish(|s| writer.write(&s).map_err(io_err))?;
    writer.into_inner().map_err(io_err)?.flush().with_context(|| format!("writing {name}"))?;
    Ok(done)
}
