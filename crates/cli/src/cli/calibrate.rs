//! `cv2x-loca calibrate`: per-RSU path-loss exponents from the RSU-to-RSU beacon log
//! (stage 3, the C-RSU correction of the paper's §III-D, Eq. 17–21).
//!
//! Reads `rsus.csv` and one or more `beacons.csv` (formats in `docs/formats.md`) with
//! `data-match`, calibrates with `crsu-correct`, and prints the per-RSU table — γ̂, its
//! standard errors, the P0 used, the residual σ, anchors and beacons used/trimmed, and
//! the flags — or the same as JSON. Records the reader rejects (bad ids, unparsable or
//! out-of-range RSSI, self-addressed beacons) are summarised on stderr with their file
//! and line; the table's own beacon line accounts for what reached the calibration.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use cv2x_crsu_correct::{CalibrationConfig, CalibrationFlags, Calibrator, FitMethod, P0Mode, ReceiverGain};
use cv2x_data_match::{LogKind, MatchConfig, Matcher};
use cv2x_rss_model::LogDistance;

/// Arguments of `cv2x-loca calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// The RSU table (`rsu`, `x`,`y` or `lat`,`lon`, optional `p0_dbm`, `gamma`).
    #[arg(long, value_name = "CSV")]
    pub rsus: PathBuf,
    /// A beacon log (`receiver`, `sender`, `timestamp`, `rssi`); repeat for several files.
    #[arg(long, value_name = "CSV", required = true)]
    pub beacons: Vec<PathBuf>,
    /// Nominal P0 at d0 = 1 m (dBm) for RSUs whose row has no `p0_dbm` (a row's value
    /// wins). Required unless every row has one.
    #[arg(long, value_name = "DBM", allow_hyphen_values = true)]
    pub p0: Option<f64>,
    /// Nominal path-loss exponent for RSUs whose row has no `gamma`: the value an RSU
    /// without a usable anchor keeps (flagged `nominal_gamma`). It does not enter any
    /// estimate.
    #[arg(long, value_name = "NOMINAL", default_value_t = 3.0, allow_hyphen_values = true)]
    pub gamma: f64,
    /// Shadowing σ (dB) used for the standard error of a fit without residual degrees
    /// of freedom (flagged `nominal_sigma_se`).
    #[arg(long, value_name = "DB", default_value_t = 2.0, allow_hyphen_values = true)]
    pub sigma: f64,
    /// Fit P0 jointly with γ for each RSU whose anchor distances spread over at least
    /// `--min-log-spread` decades (others use the given P0, flagged `p0_fit_fallback`).
    #[arg(long)]
    pub fit_p0: bool,
    /// The joint fit's spread condition: standard deviation of log10(d/d0) (decades).
    #[arg(long, value_name = "DECADES", default_value_t = 0.1, allow_hyphen_values = true)]
    pub min_log_spread: f64,
    /// Use the paper's Eq. 21 (mean over anchors of the per-anchor ratios) instead of
    /// least squares.
    #[arg(long, conflicts_with = "fit_p0")]
    pub paper_average: bool,
    /// Fit each receiving RSU's receive offset G (dB, the `rx_offset_db` column) jointly
    /// with its γ: the beacon model RSS = P0(sender) + G(receiver) − 10 γ log10 d, with
    /// the senders' P0 given. G is relative to those P0 (a common error of them moves
    /// every G alike) and needs anchors at different distances (else the RSU is flagged
    /// `receiver_gain_fallback`). With `--out-rsus` the table gets the fitted offsets.
    #[arg(long, conflicts_with_all = ["fit_p0", "paper_average"])]
    pub fit_rx_offset: bool,
    /// Anchors closer than this are skipped (m).
    #[arg(long, value_name = "M", default_value_t = 5.0, allow_hyphen_values = true)]
    pub min_distance: f64,
    /// Smallest accepted γ̂: smaller fits are clamped to it and flagged `clamped`.
    #[arg(long, value_name = "G", default_value_t = 1.5, allow_hyphen_values = true)]
    pub gamma_min: f64,
    /// Largest accepted γ̂: larger fits are clamped to it and flagged `clamped`.
    #[arg(long, value_name = "G", default_value_t = 8.0, allow_hyphen_values = true)]
    pub gamma_max: f64,
    /// Trim beacons whose residual is more than K robust σ (1.4826·MAD) from the median
    /// (finite, > 0; `--no-trim` disables trimming).
    #[arg(long, value_name = "K", default_value_t = 3.5, allow_hyphen_values = true)]
    pub trim_k: f64,
    /// Do not trim outliers.
    #[arg(long, conflicts_with = "trim_k")]
    pub no_trim: bool,
    /// Print JSON (the calibration and the reader's report) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the RSU table with each calibrated RSU's fitted `gamma` (and the P0
    /// it used) in its row, and with `--fit-rx-offset` its `rx_offset_db` (the input's
    /// offset plus the fitted G: the beacons were read with the input's offset
    /// removed), ready for `localize --rsus` (RSUs without a usable anchor keep their
    /// row). Never one of the inputs; written atomically.
    #[arg(long, value_name = "CSV")]
    pub out_rsus: Option<std::path::PathBuf>,
}

/// Runs `cv2x-loca calibrate`.
///
/// # Errors
/// Unreadable or malformed input files, an RSU without any P0 (no `p0_dbm` and no
/// `--p0`), or invalid settings.
pub fn run(args: CalibrateArgs) -> anyhow::Result<()> {
    check_flags(&args)?;
    // The reader's errors name the file (and the line of a bad row).
    if let Some(out) = &args.out_rsus {
        let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--rsus", args.rsus.as_path())];
        inputs.extend(args.beacons.iter().map(|b| ("--beacons", b.as_path())));
        crate::output::refuse_inputs_as_outputs(&[("--out-rsus", out.as_path())], &inputs)?;
    }
    let table = super::inputs::read_rsu_table(&args.rsus)?;
    let p0 = match args.p0 {
        Some(p0) => p0,
        None => match table.entries().find(|e| e.p0_dbm.is_none()) {
            Some(e) => anyhow::bail!(
                "RSU {} ({}, line {}) has no p0_dbm: give the nominal P0 with --p0",
                e.rsu.id,
                args.rsus.display(),
                e.line
            ),
            // Every row has its own P0; the nominal one is then never used.
            None => table.entries().find_map(|e| e.p0_dbm).unwrap_or(0.0),
        },
    };
    let nominal = LogDistance::new(p0, args.gamma, LogDistance::D0_M, args.sigma)
        .context("the nominal path-loss model (--p0, --gamma, --sigma)")?;
    let deployment = table.deployment(nominal).with_context(|| format!("{}", args.rsus.display()))?;

    let mut matcher = Matcher::new(&table, MatchConfig::default())?;
    for path in &args.beacons {
        matcher.add_path(LogKind::Beacons, path)?;
    }
    let done = matcher.finish(|_| Ok(()))?;

    let config = CalibrationConfig {
        method: if args.paper_average { FitMethod::PaperAverage } else { FitMethod::LeastSquares },
        p0: if args.fit_p0 { P0Mode::FitJointly } else { P0Mode::Given },
        min_distance_m: args.min_distance,
        min_log_spread: args.min_log_spread,
        trim_k: (!args.no_trim).then_some(args.trim_k),
        gamma_min: args.gamma_min,
        gamma_max: args.gamma_max,
        receiver_gain: if args.fit_rx_offset { ReceiverGain::Fit } else { ReceiverGain::Zero },
        ..CalibrationConfig::default()
    };
    let calibration = Calibrator::new(config)?.calibrate(&deployment, &done.beacons);
    report_clamped(&calibration);
    if args.fit_rx_offset {
        // Asked for and not fitted: said, not only flagged in the table.
        for e in calibration.rsus.iter().filter(|e| e.flags.contains(CalibrationFlags::RECEIVER_GAIN_FALLBACK)) {
            eprintln!(
                "warning: RSU {}: receive offset not fitted (its anchors' distances do not vary enough to separate \
                 it from γ; see --min-log-spread); its row keeps its rx_offset_db",
                e.rsu
            );
        }
    }
    if let Some(path) = &args.out_rsus {
        let mut fitted = table.clone();
        for e in calibration.rsus.iter().filter(|e| !e.is_fallback()) {
            fitted.set_model(e.rsu, Some(e.p0_dbm), Some(e.gamma));
            if let Some(gain) = e.receiver_gain_db.filter(|_| e.flags.contains(CalibrationFlags::RECEIVER_GAIN_FITTED))
            {
                // The matcher removed the input's offset from every beacon this RSU
                // received, so the fitted G is what remains on top of it.
                let offset = table.rx_offset_db(e.rsu) + gain;
                anyhow::ensure!(
                    offset.abs() <= cv2x_formats::RsuTable::MAX_RX_OFFSET_DB,
                    "RSU {}: the fitted receive offset {offset:.2} dB is beyond ±{} dB, the RSU table's range; \
                     check its beacons and the senders' p0_dbm (--fit-rx-offset is relative to them)",
                    e.rsu,
                    cv2x_formats::RsuTable::MAX_RX_OFFSET_DB
                );
                fitted.set_rx_offset(e.rsu, Some(offset));
            }
        }
        let mut out = crate::output::Output::create(path)?;
        fitted.write(&mut out).with_context(|| format!("writing {}", path.display()))?;
        out.commit()?;
    }

    let mut out = crate::output::stdout();
    if args.json {
        let report: serde_json::Value = serde_json::from_str(&done.report.to_json())?;
        let json = serde_json::json!({ "calibration": calibration, "input_report": report });
        writeln!(out, "{}", serde_json::to_string_pretty(&json)?)?;
    } else {
        writeln!(out, "{calibration}")?;
        if !done.report.is_clean() {
            eprintln!("{}", done.report);
        }
    }
    Ok(())
}

/// Every numeric flag, checked with its name and accepted range before any file is read
/// (the library's messages name its own parameters, e.g. `trim_k … use None`).
fn check_flags(args: &CalibrateArgs) -> anyhow::Result<()> {
    let readable = cv2x_rss_model::error::readable;
    let (lo, hi) = LogDistance::P0_RANGE_DBM;
    if let Some(p0) = args.p0 {
        anyhow::ensure!(
            p0.is_finite() && (lo..=hi).contains(&p0),
            "--p0 {} is outside the accepted range [{}, {}] dBm",
            readable(p0),
            readable(lo),
            readable(hi)
        );
    }
    anyhow::ensure!(
        args.gamma.is_finite() && args.gamma > 0.0 && args.gamma <= LogDistance::EXPONENT_MAX,
        "--gamma {} is outside the accepted range (0, {}]",
        readable(args.gamma),
        readable(LogDistance::EXPONENT_MAX)
    );
    anyhow::ensure!(
        args.sigma.is_finite() && (0.0..=LogDistance::SIGMA_MAX_DB).contains(&args.sigma),
        "--sigma {} is outside the accepted range [0, {}] dB",
        readable(args.sigma),
        readable(LogDistance::SIGMA_MAX_DB)
    );
    anyhow::ensure!(
        args.min_distance.is_finite() && args.min_distance >= 0.0,
        "--min-distance must be a finite number ≥ 0 (m), got {}",
        readable(args.min_distance)
    );
    anyhow::ensure!(
        args.min_log_spread.is_finite() && args.min_log_spread >= 0.0,
        "--min-log-spread must be a finite number ≥ 0 (decades), got {}",
        readable(args.min_log_spread)
    );
    if !args.no_trim {
        anyhow::ensure!(
            args.trim_k.is_finite() && args.trim_k > 0.0,
            "--trim-k must be a finite number > 0, got {} (--no-trim disables trimming)",
            readable(args.trim_k)
        );
    }
    Ok(())
}

/// Names every RSU whose γ̂ was clamped to `[--gamma-min, --gamma-max]` on stderr (they
/// are flagged `clamped` in the table and the JSON too), so a bound that bites is never
/// silent.
pub fn report_clamped(calibration: &cv2x_crsu_correct::Calibration) {
    for e in calibration.rsus.iter().filter(|e| e.flags.contains(cv2x_crsu_correct::CalibrationFlags::CLAMPED)) {
        eprintln!(
            "warning: RSU {}: fitted γ = {} clamped to {} (see --gamma-min/--gamma-max)",
            e.rsu,
            e.unclamped_gamma.map_or_else(|| "?".to_owned(), |g| format!("{g:.3}")),
            e.gamma
        );
    }
}
