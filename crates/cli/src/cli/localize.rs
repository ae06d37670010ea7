//! `cv2x-loca localize`: the whole chain on real or simulated logs — match the logs
//! (stage 1), then localize every vehicle with CV2X-LOCA (stages 2–4) or any other
//! method, and write one track row per vehicle per instant (`docs/formats.md`).
//!
//! Settings come from, in order of precedence: the command-line flags, the
//! `--config pipeline.toml` file, the defaults. Unknown keys in the file are an error
//! that names their line.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use cv2x_data_match::{MatchConfig, RsuTable};
use cv2x_loca::methods::{self, Method, MethodContext};
use cv2x_loca::{Fallback, Localization, PipelineConfig};
use cv2x_rss_model::LogDistance;

/// Arguments of `cv2x-loca localize`.
#[derive(Debug, clap::Args)]
pub struct LocalizeArgs {
    /// The RSU table and the logs.
    #[command(flatten)]
    pub inputs: super::inputs::LogInputs,
    /// The method (`cv2x-loca methods` lists them). Default CV2X-LOCA.
    #[arg(long, value_name = "NAME")]
    pub method: Option<String>,
    /// Nominal P0 at d0 = 1 m (dBm), for RSUs whose row has no `p0_dbm`.
    #[arg(long, value_name = "DBM", allow_hyphen_values = true)]
    pub p0: Option<f64>,
    /// Nominal path-loss exponent γ, for RSUs whose row has no `gamma`.
    #[arg(long, value_name = "G")]
    pub gamma: Option<f64>,
    /// Shadowing σ (dB) assumed by the estimators that use it. Default 2 dB (Table II).
    #[arg(long, value_name = "DB")]
    pub sigma: Option<f64>,
    /// Matching tolerance (ms). Default 50 ms.
    #[arg(long, value_name = "MS")]
    #[arg(allow_hyphen_values = true)]
    pub tolerance_ms: Option<f64>,
    /// Pipeline settings (TOML); see `docs/pipeline.md`.
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// The true track (`mac`, `timestamp`, `x`, `y`): needed by the oracle ML-True only.
    #[arg(long, value_name = "CSV")]
    pub truth: Option<PathBuf>,
    /// Calibration pairs (`rssi`, `distance`) from a reference environment: needed by
    /// GRNN-UKF and CF-LS-UKF only.
    #[arg(long, value_name = "CSV")]
    pub calibration: Option<PathBuf>,
    /// Fail (non-zero exit) if any input record was rejected.
    #[arg(long)]
    pub strict: bool,
    /// The output track.
    #[arg(long, value_name = "CSV")]
    pub out: PathBuf,
}

/// The `--config` file. Every key is optional; flags win over it.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    method: Option<String>,
    p0_dbm: Option<f64>,
    gamma: Option<f64>,
    sigma_db: Option<f64>,
    tolerance_ms: Option<f64>,
    #[serde(default)]
    pipeline: PipelineSection,
}

/// The `[pipeline]` table of the `--config` file.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PipelineSection {
    /// `paper` (default) or `tuned`: the starting point the other keys modify.
    preset: Option<String>,
    /// Stage 3 on or off.
    correction: Option<bool>,
    /// `least_squares` or `paper_average` (Eq. 21).
    correction_method: Option<cv2x_crsu_correct::Method>,
    /// `linf` (default), `l2` or `l1`.
    penalty: Option<String>,
    /// Stage 4 on or off.
    tracking: Option<bool>,
    /// `paper`, `cvlc` or `linear_cv`.
    tracker: Option<String>,
    /// A χ² innovation gate probability (e.g. 0.999); absent: no gate.
    gate_probability: Option<f64>,
    /// `predict_only` or `weighted_centroid`.
    fallback: Option<String>,
}

fn read_config(path: &Path) -> anyhow::Result<ConfigFile> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    // toml's message names the line and column of an unknown key or a bad value.
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn pipeline_config(s: &PipelineSection) -> anyhow::Result<PipelineConfig> {
    let mut c = match s.preset.as_deref() {
        None | Some("paper") => PipelineConfig::paper(),
        Some("tuned") => PipelineConfig::tuned(),
        Some(other) => bail!("pipeline.preset: unknown preset `{other}` (paper, tuned)"),
    };
    if let Some(m) = s.correction_method {
        c.correction = Some(cv2x_crsu_correct::CalibrationConfig { method: m, ..c.correction.unwrap_or_default() });
    }
    if s.correction == Some(false) {
        c.correction = None;
    } else if s.correction == Some(true) && c.correction.is_none() {
        c.correction = Some(Default::default());
    }
    if let Some(p) = &s.penalty {
        c.coarse.penalty = match p.as_str() {
            "linf" => cv2x_sdp_coarse::Penalty::LInf,
            "l2" => cv2x_sdp_coarse::Penalty::L2,
            "l1" => cv2x_sdp_coarse::Penalty::L1,
            other => bail!("pipeline.penalty: unknown penalty `{other}` (linf, l2, l1)"),
        };
    }
    if let Some(t) = &s.tracker {
        c.tracking = Some(match t.as_str() {
            "paper" => cv2x_ukf_track::TrackerConfig::paper(),
            "cvlc" => cv2x_ukf_track::TrackerConfig::cvlc(),
            "linear_cv" => cv2x_ukf_track::TrackerConfig::linear_cv(),
            other => bail!("pipeline.tracker: unknown tracker `{other}` (paper, cvlc, linear_cv)"),
        });
    }
    if s.tracking == Some(false) {
        c.tracking = None;
        c.fallback = Fallback::WeightedCentroid;
    }
    if let (Some(p), Some(t)) = (s.gate_probability, c.tracking.as_mut()) {
        *t = t.clone().with_gate(p);
    }
    if let Some(f) = &s.fallback {
        c.fallback = match f.as_str() {
            "predict_only" => Fallback::PredictOnly,
            "weighted_centroid" => Fallback::WeightedCentroid,
            other => bail!("pipeline.fallback: unknown fallback `{other}` (predict_only, weighted_centroid)"),
        };
    }
    Ok(c)
}

fn read_calibration(path: &Path) -> anyhow::Result<cv2x_baselines::Calibration> {
    let mut rdr = csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let headers = rdr.headers()?.clone();
    let col = |name: &str| {
        headers.iter().position(|h| h.trim() == name).with_context(|| format!("{}: no `{name}` column", path.display()))
    };
    let (ri, di) = (col("rssi")?, col("distance")?);
    let mut pairs = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.with_context(|| format!("{}:{line}: malformed row", path.display()))?;
        let num = |j: usize, what: &str| -> anyhow::Result<f64> {
            rec.get(j)
                .and_then(|v| v.trim().parse().ok())
                .with_context(|| format!("{}:{line}: `{what}` is not a number", path.display()))
        };
        pairs.push(cv2x_baselines::CalibrationPair { rssi_dbm: num(ri, "rssi")?, distance_m: num(di, "distance")? });
    }
    cv2x_baselines::Calibration::new(pairs).with_context(|| format!("{}", path.display()))
}

/// Runs `cv2x-loca localize`.
///
/// # Errors
/// Unreadable or malformed inputs or configuration, a method whose inputs are missing,
/// any rejected record with `--strict`.
pub fn run(args: LocalizeArgs) -> anyhow::Result<()> {
    let file = args.config.as_deref().map(read_config).transpose()?.unwrap_or_default();
    let method_name = args.method.clone().or(file.method.clone()).unwrap_or_else(|| "CV2X-LOCA".to_owned());
    let method = Method::from_name(&method_name)?;
    let pipeline = pipeline_config(&file.pipeline)?;
    let tolerance_ms = args.tolerance_ms.or(file.tolerance_ms).unwrap_or(50.0);
    anyhow::ensure!(
        tolerance_ms.is_finite() && tolerance_ms > 0.0,
        "--tolerance-ms must be positive, got {tolerance_ms}"
    );
    let sigma = args.sigma.or(file.sigma_db).unwrap_or(2.0);

    let table =
        RsuTable::from_path(&args.inputs.rsus).with_context(|| format!("reading {}", args.inputs.rsus.display()))?;
    let p0 = match args.p0.or(file.p0_dbm) {
        Some(p) => p,
        None => match table.entries().find(|e| e.p0_dbm.is_none()) {
            Some(e) => bail!(
                "RSU {} ({}:{}) has no p0_dbm: give the nominal P0 with --p0",
                e.rsu.id,
                args.inputs.rsus.display(),
                e.line
            ),
            None => table.entries().find_map(|e| e.p0_dbm).unwrap_or(0.0),
        },
    };
    let gamma = match args.gamma.or(file.gamma) {
        Some(g) => g,
        None => match table.entries().find(|e| e.gamma.is_none()) {
            Some(e) => bail!(
                "RSU {} ({}:{}) has no gamma: give the nominal path-loss exponent with --gamma",
                e.rsu.id,
                args.inputs.rsus.display(),
                e.line
            ),
            None => table.entries().find_map(|e| e.gamma).unwrap_or(3.0),
        },
    };
    let nominal = LogDistance::new(p0, gamma, LogDistance::D0_M, sigma)
        .context("nominal path-loss model (--p0, --gamma, --sigma)")?;

    let inputs = args.inputs.to_inputs();
    let config = MatchConfig { tolerance_s: tolerance_ms / 1000.0, ..MatchConfig::default() };
    let matched = cv2x_data_match::load(&inputs, config)?;
    eprintln!("{}", matched.report);
    if args.strict && !matched.report.is_clean() {
        bail!("--strict: {} input record(s) rejected", matched.report.rejected());
    }

    let truth = args
        .truth
        .as_deref()
        .map(|p| -> anyhow::Result<_> {
            let rows = cv2x_scenario::read_truth(p)?;
            Ok(Arc::new(cv2x_baselines::GroundTruth::from_samples(
                rows.iter().map(|t| (t.mac, t.time_s, t.position)),
                1e-3,
            )?))
        })
        .transpose()?;
    let calibration = args.calibration.as_deref().map(read_calibration).transpose()?.map(Arc::new);
    let context = MethodContext {
        nominal: table.deployment(nominal)?,
        beacons: Arc::new(matched.beacons.clone()),
        inputs: cv2x_baselines::MethodInputs { truth, calibration },
        pipeline,
    };
    let snapshots: Vec<cv2x_rss_model::Snapshot> = matched.snapshots().cloned().collect();
    let track = methods::localize(method, &context, &snapshots)?;
    write_track(&args.out, &table, &track)?;
    eprintln!(
        "{}: {} positions for {} instants ({} without a position) written to {}",
        method.name(),
        track.points.len(),
        snapshots.len(),
        track.skipped.len(),
        args.out.display()
    );
    if let Some(first) = track.skipped.first() {
        eprintln!("  e.g. {} at {:.3} s: {}", first.mac, first.time_s, first.reason);
    }
    Ok(())
}

/// Writes the track CSV of `docs/formats.md`; instants without a position get a row
/// with empty coordinates and the flag `no_position`. For a geodetic RSU table, `lat`
/// and `lon` columns follow `x` and `y` (local metres).
fn write_track(path: &Path, table: &RsuTable, track: &Localization) -> anyhow::Result<()> {
    let geodetic = matches!(table.coordinate_kind(), cv2x_data_match::CoordinateKind::Geodetic(_));
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let geo_header = if geodetic { ",lat,lon" } else { "" };
    writeln!(w, "mac,timestamp,x,y{geo_header},var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags")?;
    let opt = |v: Option<f64>, decimals: usize| v.map(|v| format!("{v:.decimals$}")).unwrap_or_default();
    let mut rows: Vec<(cv2x_rss_model::MacAddress, f64, String)> =
        Vec::with_capacity(track.points.len() + track.skipped.len());
    for p in &track.points {
        let e = &p.estimate;
        let geo = if geodetic {
            match table.to_output(&e.position) {
                Some(cv2x_data_match::OutputPosition::Geodetic { lat, lon }) => format!(",{lat:.8},{lon:.8}"),
                _ => ",,".to_owned(),
            }
        } else {
            String::new()
        };
        let cov = e.covariance;
        let rsus = p.rsus.iter().map(|r| r.to_string()).collect::<Vec<_>>().join(";");
        rows.push((
            p.mac,
            e.time_s,
            format!(
                "{},{:.3},{:.3},{:.3}{geo},{},{},{},{},{},{},{},{},{}",
                p.mac,
                e.time_s,
                e.position.x,
                e.position.y,
                opt(cov.map(|c| c[(0, 0)]), 4),
                opt(cov.map(|c| c[(0, 1)]), 4),
                opt(cov.map(|c| c[(1, 1)]), 4),
                opt(p.coarse.as_ref().map(|c| c.position.x), 3),
                opt(p.coarse.as_ref().map(|c| c.position.y), 3),
                e.method,
                p.coarse_status.name(),
                rsus,
                e.flags.names()
            ),
        ));
    }
    for s in &track.skipped {
        let geo = if geodetic { ",," } else { "" };
        rows.push((s.mac, s.time_s, format!("{},{:.3},,{geo},,,,,,,none,,no_position", s.mac, s.time_s)));
    }
    rows.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    for (_, _, r) in rows {
        writeln!(w, "{r}")?;
    }
    w.flush()?;
    Ok(())
}
