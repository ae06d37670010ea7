//! `cv2x-loca localize`: the whole chain on real or simulated logs — match the logs
//! (stage 1), then localize every vehicle with CV2X-LOCA (stages 2–4) or any other
//! method, and write one track row per vehicle per instant (`docs/formats.md`).
//!
//! Settings come from, in order of precedence: the command-line flags, the
//! `--config pipeline.toml` file, the defaults. Unknown keys in the file are an error
//! that names their line.
//!
//! `--integrity` runs the integrity layer on every row (the facade's
//! `localize_logs_checked`): two more track columns, an RSU health summary on stderr
//! (per suspected RSU, which test alarmed — the CUSUM, the fault-signature test or both
//! — and the signature test's estimate of the fault), and with `--health` the health of
//! every RSU as CSV (docs/integrity.md §6, docs/formats.md).
//!
//! `--known-start` starts the tracks of the vehicles it lists from a known state (the
//! facade's `Localizer::with_known_starts`); a listed vehicle the logs never name is
//! reported on stderr (an error with `--strict`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use cv2x_data_match::MatchConfig;
use cv2x_formats::{IntegrityStatus, TrackIntegrity, TrackWriter};
use cv2x_loca::integrity::{
    AllowanceChoice, AllowanceForm, FaultEstimate, FixStatus, IntegrityConfig, RsuHealth, SignatureConfig,
};
use cv2x_loca::{
    CheckedRow, Fallback, IntegrityOptions, IntegrityReport, Localizer, NominalPathLoss, PipelineConfig, Preset,
    ReadingSelection, RsuVerdict, TrackRow, localize_logs_checked, localize_logs_with,
};
use cv2x_rss_model::{MethodId, VehicleId};

use crate::output::{Output, refuse_inputs_as_outputs};

/// Arguments of `cv2x-loca localize`.
#[derive(Debug, clap::Args)]
pub struct LocalizeArgs {
    /// The RSU table and the logs.
    #[command(flatten)]
    pub inputs: super::inputs::LogInputs,
    /// The method (`cv2x-loca methods` lists them). Default CV2X-LOCA-RSS, the most
    /// accurate of the reproduction; `CV2X-LOCA` is the paper's method.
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
    /// Keep at most this many readings per instant, the strongest; 0 keeps all.
    /// Default: all for the methods that weight each reading by its information
    /// (CV2X-LOCA-RSS, ML-True), the 4 strongest for the others (far RSUs carry little
    /// information and drag fix-based methods away; docs/pipeline.md).
    #[arg(long, value_name = "N")]
    pub max_rsus: Option<usize>,
    /// Drop readings at or below this RSSI (dBm), the receivers' noise floor; counted
    /// in the report.
    #[arg(long, value_name = "DBM", allow_hyphen_values = true)]
    pub rssi_min: Option<f64>,
    /// The road the vehicles drive on, as CV2X-LOCA-RSS's lateral prior: its centre line
    /// as CSV (`x,y` in metres, or `lat,lon`) or GeoJSON (a `LineString`, `[lon, lat]`);
    /// degrees need an RSU table in `lat`,`lon`. Needs `--road-width-m`. The rows are then
    /// named CV2X-LOCA-RSS-road (a map was used); that method needs a road.
    #[arg(long, value_name = "ROAD", requires = "road_width_m")]
    pub road: Option<PathBuf>,
    /// The full width of the drivable road (m): every lane of both directions.
    #[arg(long, value_name = "M", requires = "road")]
    pub road_width_m: Option<f64>,
    /// Smooth every vehicle's track over all its readings (fixed-interval RTS) when its
    /// log ends: for offline logs; each estimate then uses later readings and is flagged
    /// `smoothed`. CV2X-LOCA-RSS only.
    #[arg(long)]
    pub smooth: bool,
    /// Start (and restart) every track with a particle filter (1000 particles, the
    /// power offset marginalised) instead of the Gaussian-sum bank: it resolves the cold
    /// start outside the RSUs' hull and the power offset's lag mode, at about 250 µs per
    /// start step, and does worse in a tunnel at 25 km/h (docs/tracker.md). Its draws are
    /// seeded per vehicle: the output is the same on every run. CV2X-LOCA-RSS only.
    #[arg(long)]
    pub particle_start: bool,
    /// Carry, beside every decided track, its mirror image across the line of two heard
    /// RSUs the readings can least tell apart (without a map: the near RSU row) as a
    /// second weighted hypothesis, so that a track settled on the wrong side of the row
    /// can cross back. Opt-in: without --road it lowers the error at 100 km/h, but in
    /// the measured cases it adds a run above 10 m in three of 16, so by the rule fixed
    /// before measuring it is not the default (docs/tracker.md, "Without a map: the
    /// mirror across the near RSU row"). Deterministic. CV2X-LOCA-RSS only.
    #[arg(long)]
    pub mirror_hypothesis: bool,
    /// Test every decided track against the epochs' snapshot fixes (χ² 0.9999, the SDP
    /// fix with its Cramér–Rao bound, the power offset a nuisance) and restart it, with
    /// the power offset's prior, when it fails on every epoch for 1 s: catches a track
    /// that lags the vehicle while its offset estimate absorbs the range error. Opt-in:
    /// it also restarts a few good tracks from a fix that was itself off, so by the rule
    /// fixed before measuring it is not the default (docs/tracker.md, "Testing the track
    /// against the snapshot fix"). Deterministic. CV2X-LOCA-RSS only.
    #[arg(long)]
    pub fix_test: bool,
    /// Start the tracks of the vehicles this file lists from a known state instead of
    /// the cold start (the last GNSS fix and velocity before a tunnel): CSV, one row per
    /// vehicle, `vehicle,time_s,x_m,y_m,vx_mps,vy_mps,position_sigma_m,velocity_sigma_mps`
    /// and optionally `offset_db,offset_sigma_db`; `lat,lon` instead of `x_m,y_m` with an
    /// RSU table in `lat`,`lon` (the velocity is then east and north). The covariance is
    /// diagonal: position σ² on x and y, velocity σ² on vx and vy. Each start holds at or
    /// before its vehicle's first snapshot (a later one is an error); a vehicle the logs
    /// never name is reported (an error with --strict). docs/formats.md. CV2X-LOCA-RSS only.
    #[arg(long, value_name = "CSV")]
    pub known_start: Option<PathBuf>,
    /// Check every fix and the health of every RSU (issue 15, docs/integrity.md). Adds
    /// two columns to the track: `pl_m`, the protection level (m) of the integrity
    /// layer's own ML snapshot fix of the row's readings — not of the track's `x`, `y`,
    /// which stay the method's — empty below 3 readings or for a singular geometry; and
    /// `integrity`: `ok`, `alarm` (a test failed and no exclusion repairs it: at 3
    /// readings an alarm is never repaired) or `excluded:<rsu>`. Two tests per RSU over all
    /// vehicles — a CUSUM of its residuals and a fault-signature test of a power bias and
    /// a displacement, which also estimates them — name the suspected RSUs on stderr,
    /// most likely faulty first (and every RSU in --health).
    #[arg(long)]
    pub integrity: bool,
    /// False-alarm probability of each fix's residual test, in (0, 1). Default 1e-3.
    #[arg(long, value_name = "P", requires = "integrity")]
    pub pfa: Option<f64>,
    /// Integrity risk: the probability that the fix's error exceeds `pl_m`, in (0, 1).
    /// Default 1e-3.
    #[arg(long, value_name = "P", requires = "integrity")]
    pub pl_risk: Option<f64>,
    /// Noise (dB, ≥ 0) added in quadrature to the model's σ in the integrity checks, for
    /// noise the localization's σ leaves out: a snapshot that averages the vehicle's and
    /// the RSU's readings carries their receivers' noise σ_n/√2 beside the shadowing (the
    /// integrity table uses 0.5 dB, docs/integrity.md §5). Default 0. It changes the
    /// checks, the levels and the monitors, not the track.
    #[arg(long, value_name = "DB", requires = "integrity", allow_hyphen_values = true)]
    pub extra_noise_db: Option<f64>,
    /// The RSU health monitor's CUSUM threshold h (σ units, > 0). Default ≈ 8.2: 1e-3
    /// false alarms per RSU-hour at 36 000 samples per RSU-hour (k = 1).
    #[arg(long, value_name = "H", requires = "integrity")]
    pub cusum_h: Option<f64>,
    /// The per-deployment form of the monitor's γ̂ allowance, at this risk in (0, 1): the
    /// probability that one RSU's C-RSU exponent is off by more than q standard errors.
    /// By default each sample's CUSUM reference is raised by b·s² (s the C-RSU standard
    /// errors of γ̂ propagated through the fix), which keeps the false-alarm rate averaged
    /// over calibrations; with this flag by q·Σ|∂z/∂γ̂|·se, which keeps it for every
    /// calibration within q standard errors and detects later (docs/integrity.md §3).
    /// Without a C-RSU calibration (no beacons, a method without stage 3) there is
    /// nothing to allow for.
    #[arg(long, value_name = "P", requires = "integrity", conflicts_with = "no_gamma_allowance")]
    pub cusum_gamma_risk: Option<f64>,
    /// No γ̂ allowance: the monitor's reference is k for every sample (the monitor before
    /// the allowance). Needs --integrity.
    #[arg(long, requires = "integrity")]
    pub no_gamma_allowance: bool,
    /// Samples per block of the fault-signature test (≥ 3). Default 100: each block's
    /// threshold is set for 1e-3 false alarms per RSU-hour at 36 000 samples per RSU-hour,
    /// the CUSUM's assumed rates; a shorter block alarms sooner on a larger fault, a
    /// longer one sees a smaller fault (docs/integrity.md §6).
    #[arg(long, value_name = "N", requires = "integrity", conflicts_with = "no_signature")]
    #[arg(allow_hyphen_values = true)]
    pub signature_block: Option<usize>,
    /// The fault-signature test's model-error allowance ε (σ units per sample, ≥ 0): its
    /// false-alarm rate holds for any fault-free mean of the residuals, projected on the
    /// signatures, of RMS at most ε. Default 0.5.
    #[arg(long, value_name = "EPS", requires = "integrity", conflicts_with = "no_signature")]
    #[arg(allow_hyphen_values = true)]
    pub signature_model_error: Option<f64>,
    /// No fault-signature test: the CUSUM alone suspects RSUs (the monitor before the
    /// test). Needs --integrity.
    #[arg(long, requires = "integrity")]
    pub no_signature: bool,
    /// Write the health of every RSU seen (CSV: rsu, suspected, alarm_s, since_s,
    /// direction, s_plus, s_minus, mean_z, samples, mean_allowance, tests, sig_alarm_s,
    /// sig_since_s, bias_db, bias_se_db, dx_m, dx_se_m, dy_m, dy_se_m, worst_block_ratio,
    /// blocks, alarmed_blocks; docs/formats.md) to this file (`-`: standard output).
    /// Needs --integrity; never one of the inputs.
    #[arg(long, value_name = "CSV", requires = "integrity")]
    pub health: Option<PathBuf>,
    /// Succeed even if no instant got a position (by default such a run fails).
    #[arg(long)]
    pub allow_empty: bool,
    /// The output track (`-`: standard output). Never one of the inputs.
    #[arg(long, value_name = "CSV")]
    pub out: PathBuf,
}

/// The `--config` file. Every key is optional; flags win over it.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    method: Option<MethodId>,
    p0_dbm: Option<f64>,
    gamma: Option<f64>,
    sigma_db: Option<f64>,
    tolerance_ms: Option<f64>,
    pipeline: Option<PipelineSection>,
}

/// The `[pipeline]` table of the `--config` file: custom settings of the pipeline.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PipelineSection {
    /// The starting point the other keys modify (default: the preset of `method`, else
    /// `paper`).
    preset: Option<Preset>,
    /// Stage 3 on or off.
    correction: Option<bool>,
    /// `least_squares` or `paper_average` (Eq. 21).
    correction_method: Option<cv2x_crsu_correct::FitMethod>,
    /// The C-RSU fit's bounds on γ̂ (clamped outside, reported).
    gamma_min: Option<f64>,
    /// See `gamma_min`.
    gamma_max: Option<f64>,
    /// `linf` (default), `l2` or `l1`.
    penalty: Option<PenaltyName>,
    /// Stage 4 on or off.
    tracking: Option<bool>,
    /// The filter preset.
    tracker: Option<TrackerPreset>,
    /// A χ² innovation gate probability (e.g. 0.999); absent: no gate.
    gate_probability: Option<f64>,
    /// What replaces a failed coarse fix.
    fallback: Option<Fallback>,
}

/// The coarse SDP's penalty on the μᵢ of Eq. 14, as written in the config file.
#[derive(Debug, Clone, Copy, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
enum PenaltyName {
    Linf,
    L2,
    L1,
}

/// The filter presets of `cv2x-ukf-track`, as written in the config file.
#[derive(Debug, Clone, Copy, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
enum TrackerPreset {
    Paper,
    Cvlc,
    LinearCv,
    Authors,
}

fn read_config(path: &Path) -> anyhow::Result<ConfigFile> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    // toml's message names the line and column of an unknown key or a bad value.
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// The settings of a `[pipeline]` section, starting from `base` (the preset of the
/// method asked for). Every key changes the settings it names.
fn pipeline_config(s: &PipelineSection, base: PipelineConfig) -> PipelineConfig {
    let mut c = s.preset.map_or(base, Preset::config);
    if let Some(m) = s.correction_method {
        c.correction = Some(cv2x_crsu_correct::CalibrationConfig { method: m, ..c.correction.unwrap_or_default() });
    }
    if s.gamma_min.is_some() || s.gamma_max.is_some() {
        let mut corr = c.correction.unwrap_or_default();
        corr.gamma_min = s.gamma_min.unwrap_or(corr.gamma_min);
        corr.gamma_max = s.gamma_max.unwrap_or(corr.gamma_max);
        c.correction = Some(corr);
    }
    if let Some(p) = s.penalty {
        c.coarse.penalty = match p {
            PenaltyName::Linf => cv2x_sdp_coarse::Penalty::LInf,
            PenaltyName::L2 => cv2x_sdp_coarse::Penalty::L2,
            PenaltyName::L1 => cv2x_sdp_coarse::Penalty::L1,
        };
    }
    if let Some(t) = s.tracker {
        c.tracking = Some(match t {
            TrackerPreset::Paper => cv2x_ukf_track::TrackerConfig::paper(),
            TrackerPreset::Cvlc => cv2x_ukf_track::TrackerConfig::cvlc(),
            TrackerPreset::LinearCv => cv2x_ukf_track::TrackerConfig::linear_cv(),
            TrackerPreset::Authors => cv2x_ukf_track::TrackerConfig::authors(),
        });
    }
    let correction = s.correction.unwrap_or(c.correction.is_some());
    let tracking = s.tracking.unwrap_or(c.tracking.is_some());
    c = c.with_stages(correction, tracking);
    if let (Some(p), Some(t)) = (s.gate_probability, c.tracking.as_mut()) {
        *t = t.clone().with_gate(p);
    }
    if let Some(f) = s.fallback {
        c.fallback = f;
    }
    c
}

/// The method `localize` runs without `--method` or a `method` key: the most accurate
/// non-oracle method of the reproduction (docs/tracker.md: CV2X-LOCA-RSS has the lowest
/// RMSE of every method in all eight Table III cases, 1.6–2.7 × below CV2X-LOCA-tuned).
/// The paper's method keeps its name, `CV2X-LOCA`, and its preset.
pub const DEFAULT_METHOD: MethodId = MethodId::Cv2xLocaRss;

/// The readings per instant a method gets without `--max-rsus`: all for the methods that
/// weight each reading by its Fisher information (the raw-RSS tracker, the ML oracle),
/// which only gain from more; the 4 strongest for every fix-based method, whose
/// far-RSU readings (range error ∝ range, Eq. 19) cost more than they bring. Measured
/// with every RSU within 300 m heard (docs/pipeline.md, "Reading selection").
pub fn default_max_rsus(method: MethodId) -> Option<usize> {
    match method {
        MethodId::Cv2xLocaRss | MethodId::Cv2xLocaRssRoad | MethodId::MlTrue => None,
        _ => Some(4),
    }
}

/// The method to run: `--method`, else the file's `method`, else [`DEFAULT_METHOD`]; with a
/// `[pipeline]` section, a pipeline method's settings modified by it (without a method
/// named anywhere, the section configures CV2X-LOCA: it asks for the pipeline).
fn localizer(args: &LocalizeArgs, file: &ConfigFile) -> anyhow::Result<Localizer> {
    let method = match (&args.method, file.method, &file.pipeline) {
        (Some(name), _, _) => MethodId::from_name(name)?,
        (None, Some(m), _) => m,
        (None, None, Some(_)) => MethodId::Cv2xLoca,
        (None, None, None) => DEFAULT_METHOD,
    };
    match (&file.pipeline, PipelineConfig::of(method)) {
        (Some(section), Some(base)) => Ok(Localizer::pipeline(pipeline_config(section, base))?),
        (Some(_), None) => anyhow::bail!(
            "{}: a [pipeline] section sets CV2X-LOCA's stages, but the method is {method}, which has none",
            args.config.as_deref().map_or_else(String::new, |p| p.display().to_string())
        ),
        (None, _) => Ok(Localizer::new(method)?),
    }
}

/// Runs `cv2x-loca localize`.
///
/// # Errors
/// Unreadable or malformed inputs or configuration, a method whose inputs are missing,
/// any rejected record with `--strict`.
pub fn run(args: LocalizeArgs) -> anyhow::Result<()> {
    let mut outputs: Vec<(&str, &Path)> = vec![("--out", &args.out)];
    outputs.extend(args.health.as_deref().map(|p| ("--health", p)));
    refuse_inputs_as_outputs(&outputs, &input_files(&args))?;
    if args.health.as_deref() == Some(Path::new("-")) && args.out == Path::new("-") {
        anyhow::bail!("--out - and --health - would both write to standard output: give one of them a file");
    }
    let integrity = integrity_options(&args)?;
    let file = args.config.as_deref().map(read_config).transpose()?.unwrap_or_default();
    let mut localizer = localizer(&args, &file)?
        .with_smoothing(args.smooth)
        .context("--smooth")?
        .with_particle_start(args.particle_start.then(cv2x_loca::ParticleStart::default))
        .context("--particle-start")?
        .with_mirror_hypothesis(args.mirror_hypothesis.then(cv2x_loca::MirrorHypothesis::default))
        .context("--mirror-hypothesis")?
        .with_fix_test(args.fix_test.then(cv2x_loca::Divergence::default))
        .context("--fix-test")?;
    let tolerance_s = super::match_cmd::tolerance_s(args.tolerance_ms.or(file.tolerance_ms).unwrap_or(50.0))?;
    let nominal = NominalPathLoss {
        p0_dbm: args.p0.or(file.p0_dbm),
        gamma: args.gamma.or(file.gamma),
        sigma_db: args.sigma.or(file.sigma_db).unwrap_or(2.0),
    };
    let inputs = args.inputs.to_inputs();
    // An input the method needs and the flags do not give is named before any file is
    // read (the truth and the calibration pairs are read below, after the RSU table).
    let missing = match localizer.method().info().needs {
        cv2x_rss_model::Needs::Truth => args.truth.is_none(),
        cv2x_rss_model::Needs::Calibration => args.calibration.is_none() && inputs.beacon_logs.is_empty(),
        cv2x_rss_model::Needs::Road => args.road.is_none(),
        cv2x_rss_model::Needs::Nothing => false,
    };
    if missing {
        localizer.check_inputs(&cv2x_baselines::MethodInputs::default())?;
    }
    // The coordinate kind decides the track's columns before the first row, and puts a
    // truth in lat/lon in metres; the table is small, and read again by the run.
    let kind = super::inputs::read_rsu_table(&inputs.rsus)?.coordinate_kind();
    let frame = match kind {
        cv2x_formats::CoordinateKind::Geodetic(f) => Some(f),
        cv2x_formats::CoordinateKind::Metric => None,
    };
    if let (Some(path), Some(width)) = (&args.road, args.road_width_m) {
        cv2x_rss_model::param::positive("--road-width-m", width)?;
        let name = path.display().to_string();
        let centre = cv2x_formats::read_road_path(path)?.into_local(frame.as_ref(), &name)?;
        let road = cv2x_loca::Road { centre, half_width_m: width / 2.0, softness_m: 0.5 };
        localizer = localizer.with_road(road).with_context(|| format!("--road {name}"))?;
    }
    // The file line of each vehicle's known start, for the errors found later, when the
    // log reaches the vehicle.
    let mut known_lines: BTreeMap<VehicleId, u64> = BTreeMap::new();
    if let Some(path) = &args.known_start {
        let name = path.display().to_string();
        // Refused before the file is read, so that even an empty file is not ignored.
        if localizer.method().info().family != cv2x_rss_model::Family::RawRss {
            return Err(anyhow::Error::new(cv2x_loca::Error::KnownStartNotSupported(localizer.method()))
                .context(format!("--known-start {name}")));
        }
        let mut starts = Vec::new();
        for row in cv2x_formats::read_known_starts_path(path)? {
            let position = row.local_position(frame.as_ref(), &name)?;
            starts.push((row.vehicle, track_prior(&row, position)));
            known_lines.insert(row.vehicle, row.line);
        }
        localizer = localizer.with_known_starts(starts).map_err(|e| known_start_error(e, &name, &known_lines))?;
    }
    let name_known_start = |e: cv2x_loca::Error| match &args.known_start {
        Some(path) => known_start_error(e, &path.display().to_string(), &known_lines),
        None => anyhow::Error::new(e),
    };
    let truth = args
        .truth
        .as_deref()
        .map(|p| -> anyhow::Result<_> {
            let rows = cv2x_formats::read_truth_rows_path(p)?.into_local(frame.as_ref(), &p.display().to_string())?;
            Ok(Arc::new(cv2x_baselines::GroundTruth::from_samples(
                rows.iter().map(|t| (t.vehicle, t.time_s, t.position)),
                1e-3,
            )?))
        })
        .transpose()?;
    let calibration = args
        .calibration
        .as_deref()
        .map(|p| -> anyhow::Result<_> {
            let pairs = cv2x_formats::read_calibration_path(p)?;
            Ok(Arc::new(cv2x_baselines::RangeCalibration::new(pairs).with_context(|| format!("{}", p.display()))?))
        })
        .transpose()?;
    let config = MatchConfig { tolerance_s, time_unit: args.inputs.time_unit.into(), ..MatchConfig::default() };
    let method_inputs = cv2x_baselines::MethodInputs { truth, calibration };
    // What the method needs is checked before any log is read (calibration pairs may
    // come from the beacons instead).
    if !cv2x_loca::calibrates_from_beacons(&localizer, &method_inputs, &inputs) {
        localizer.check_inputs(&method_inputs)?;
    }
    let mut out = Output::create(&args.out)?;
    let health_out = args.health.as_deref().map(Output::create).transpose()?;
    let mut writer = if integrity.is_some() {
        TrackWriter::with_integrity(&mut out, kind)
    } else {
        TrackWriter::new(&mut out, kind)
    }
    .with_context(|| format!("writing {}", args.out.display()))?;
    let written =
        |e: std::io::Error| cv2x_loca::Error::from(cv2x_formats::Error::io(args.out.display().to_string(), e));
    let max_rsus = match args.max_rsus {
        Some(0) => None,
        Some(n) => Some(n),
        None => default_max_rsus(localizer.method()),
    };
    let selection = ReadingSelection { max_rsus, rssi_floor_dbm: args.rssi_min };
    let (run, report) = match &integrity {
        None => {
            let run =
                localize_logs_with(&inputs, config, &localizer, &nominal, method_inputs, selection, |row| match row {
                    TrackRow::Point(p) => writer.write_point(&p).map_err(written),
                    TrackRow::Skipped(s) => writer.write_skipped(&s).map_err(written),
                })
                .map_err(name_known_start)?;
            (run, None)
        }
        Some(options) => {
            let checked =
                localize_logs_checked(&inputs, config, &localizer, &nominal, method_inputs, selection, options, |c| {
                    match &c.row {
                        TrackRow::Point(p) => writer.write_checked_point(p, &cells(&c)).map_err(written),
                        TrackRow::Skipped(s) => writer.write_skipped(s).map_err(written),
                    }
                })
                .map_err(name_known_start)?;
            (checked.summary, Some(checked.integrity))
        }
    };
    writer.into_inner().with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!("{}", run.report);
    if let Some(calibration) = run.prepared.calibration() {
        super::calibrate::report_clamped(calibration);
    }
    if let Some(f) = &run.nominal_fit {
        let p0 = f.p0_dbm.map_or_else(String::new, |p| format!(" and P0 = {p:.2} dBm"));
        eprintln!("  nominal γ = {:.3}{p0} fitted on {} beacon pairs (no --gamma given)", f.gamma, f.pairs);
    }
    if let Some(n) = run.calibration_pairs_from_beacons {
        eprintln!(
            "  {}: no --calibration given: calibrated on {n} beacon pairs (RSSI at the RSU-to-RSU distance)",
            localizer.method()
        );
    }
    if !selection.keeps_all() {
        eprintln!(
            "  readings dropped: {} at or below --rssi-min, {} beyond the --max-rsus strongest",
            run.dropped_readings.0, run.dropped_readings.1
        );
    }
    if let (Some(path), false) = (&args.known_start, run.unused_known_starts.is_empty()) {
        let listed = run
            .unused_known_starts
            .iter()
            .map(|v| known_lines.get(v).map_or_else(|| v.to_string(), |line| format!("{v} (line {line})")))
            .collect::<Vec<_>>()
            .join(", ");
        eprintln!(
            "  --known-start {}: {} known start(s) not applied, the logs never name the vehicle: {listed}",
            path.display(),
            run.unused_known_starts.len()
        );
        if args.strict {
            anyhow::bail!(
                "--strict: {} known start(s) in {} for vehicles the logs never name",
                run.unused_known_starts.len(),
                path.display()
            );
        }
    }
    if args.strict && !run.report.is_clean() {
        // The output is not committed: a previous file of that name is untouched.
        anyhow::bail!("--strict: {} input record(s) rejected", run.report.rejected());
    }
    out.commit()?;
    // After the track: a health report to a closed pipe (`--health - | head`) ends the
    // run quietly with the track already in place.
    if let (Some(report), Some(mut h)) = (&report, health_out) {
        write_health(&mut h, report).with_context(|| format!("writing {}", h.path().display()))?;
        h.commit()?;
    }
    let skipped = run.snapshots - run.points;
    eprintln!(
        "{}: {} positions for {} instants ({skipped} without a position) written to {}",
        localizer.method(),
        run.points,
        run.snapshots,
        args.out.display()
    );
    if let Some(f) = frame {
        eprintln!(
            "  x, y are metres east and north of lat {:.8}, lon {:.8} (the centroid of the RSU table's RSUs); \
             lat, lon are written beside them",
            f.origin_lat_deg, f.origin_lon_deg
        );
    }
    if let Some(first) = &run.first_skipped {
        eprintln!("  e.g. {} at {:.3} s: {} ({})", first.vehicle, first.time_s, first.detail, first.reason.name());
    }
    if let (Some(report), Some(options)) = (&report, &integrity) {
        summarise_integrity(report, options, args.health.as_deref());
    }
    if run.points == 0 && !args.allow_empty {
        anyhow::bail!(
            "no position for any of the {} instants ({} input records, {} rejected); --allow-empty accepts such a run",
            run.snapshots,
            run.report.records(),
            run.report.rejected()
        );
    }
    Ok(())
}

/// The tracker's prior of one row of the `--known-start` file, at `position` (the row's,
/// in the RSU table's frame): the covariance of `[x, vx, y, vy]` is diagonal, the
/// position σ² on x and y and the velocity σ² on vx and vy.
fn track_prior(row: &cv2x_formats::KnownStartRow, position: cv2x_rss_model::Position) -> cv2x_loca::TrackPrior {
    let (p, v) = (row.position_sigma_m.powi(2), row.velocity_sigma_mps.powi(2));
    cv2x_loca::TrackPrior {
        time_s: row.time_s,
        position,
        velocity: nalgebra::Vector2::new(row.velocity_mps.0, row.velocity_mps.1),
        covariance: nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::new(p, v, p, v)),
        offset_db: row.offset_db,
    }
}

/// A facade error with the `--known-start` file named, and the line of the vehicle's
/// start when the error is about one vehicle's (a start after its first snapshot, one
/// the tracker refuses).
fn known_start_error(e: cv2x_loca::Error, path: &str, lines: &BTreeMap<VehicleId, u64>) -> anyhow::Error {
    use cv2x_loca::Error as E;
    let vehicle = match &e {
        E::KnownStartAfterFirstEpoch { vehicle, .. } | E::InvalidKnownStart { vehicle, .. } => Some(*vehicle),
        E::DuplicateKnownStart(vehicle) => Some(*vehicle),
        _ => None,
    };
    match vehicle.and_then(|v| lines.get(&v)) {
        Some(line) => anyhow::Error::new(e).context(format!("--known-start {path}:{line}")),
        None if vehicle.is_some() || matches!(e, E::KnownStartNotSupported(_)) => {
            anyhow::Error::new(e).context(format!("--known-start {path}"))
        }
        // Any other error of the run is not the file's.
        None => anyhow::Error::new(e),
    }
}

/// The integrity layer's settings from `--integrity`, `--pfa`, `--pl-risk`, `--cusum-h`,
/// `--cusum-gamma-risk`, `--no-gamma-allowance`, `--signature-block`,
/// `--signature-model-error`, `--no-signature` (`None` without `--integrity`), each
/// value checked under its flag's name.
fn integrity_options(args: &LocalizeArgs) -> anyhow::Result<Option<IntegrityOptions>> {
    if !args.integrity {
        return Ok(None);
    }
    let mut o = IntegrityOptions::default();
    let defaults = IntegrityConfig::default();
    o.config.p_fa = cv2x_rss_model::param::open_probability("--pfa", args.pfa.unwrap_or(defaults.p_fa))?;
    o.config.integrity_risk =
        cv2x_rss_model::param::open_probability("--pl-risk", args.pl_risk.unwrap_or(defaults.integrity_risk))?;
    if let Some(db) = args.extra_noise_db {
        o.config.extra_noise_db = cv2x_rss_model::param::non_negative("--extra-noise-db", db)?;
    }
    if let Some(h) = args.cusum_h {
        o.cusum.threshold = cv2x_rss_model::param::positive("--cusum-h", h)?;
    }
    o.gamma_allowance = match (args.no_gamma_allowance, args.cusum_gamma_risk) {
        (true, _) => AllowanceChoice::Off,
        (false, None) => AllowanceChoice::ExpectedRate,
        (false, Some(risk)) => {
            AllowanceChoice::Quantile { risk: cv2x_rss_model::param::open_probability("--cusum-gamma-risk", risk)? }
        }
    };
    o.signature = if args.no_signature {
        None
    } else {
        let block = match args.signature_block {
            Some(n) => cv2x_rss_model::param::at_least("--signature-block", n, 3)?,
            None => SignatureConfig::DEFAULT_BLOCK_SAMPLES,
        };
        // A block so long that its false-alarm probability reaches 1 (over 36 million
        // samples) is refused here, under the flag's name.
        let mut s = IntegrityOptions::signature_with_block(block).with_context(|| {
            format!(
                "--signature-block {block}: a block's false-alarm probability, {:e} alarms per RSU-hour over the \
                 blocks of {} samples per RSU-hour, must be below 1",
                IntegrityOptions::DEFAULT_ALARMS_PER_RSU_HOUR,
                IntegrityOptions::DEFAULT_SAMPLES_PER_RSU_HOUR
            )
        })?;
        if let Some(e) = args.signature_model_error {
            s.model_error = cv2x_rss_model::param::non_negative("--signature-model-error", e)?;
        }
        Some(s)
    };
    o.validate()?;
    Ok(Some(o))
}

/// The `pl_m` and `integrity` cells of a checked row.
fn cells(c: &CheckedRow) -> TrackIntegrity {
    TrackIntegrity {
        pl_m: c.protection_level_m(),
        status: c.status().map(|s| match s {
            FixStatus::Nominal => IntegrityStatus::Ok,
            FixStatus::Alarm => IntegrityStatus::Alarm,
            FixStatus::Excluded(r) => IntegrityStatus::Excluded(r),
        }),
    }
}

/// The header of the health file (docs/formats.md): the CUSUM's columns as before the
/// signature test, then the CUSUM's mean γ̂ allowance, which tests alarmed, and the
/// signature test's columns.
const HEALTH_HEADER: &str = "rsu,suspected,alarm_s,since_s,direction,s_plus,s_minus,mean_z,samples,\
mean_allowance,tests,sig_alarm_s,sig_since_s,bias_db,bias_se_db,dx_m,dx_se_m,dy_m,dy_se_m,\
worst_block_ratio,blocks,alarmed_blocks";

/// Which tests alarmed on an RSU: `cusum`, `signature`, `cusum+signature`, or empty.
fn alarmed_tests(v: &RsuVerdict) -> &'static str {
    match (v.cusum_alarmed(), v.signature_alarmed()) {
        (true, true) => "cusum+signature",
        (true, false) => "cusum",
        (false, true) => "signature",
        (false, false) => "",
    }
}

/// The standard errors of (b̂, δ̂x, δ̂y): the square roots of the covariance's diagonal.
fn standard_errors(e: &FaultEstimate) -> [f64; 3] {
    [0, 1, 2].map(|k| e.covariance[(k, k)].max(0.0).sqrt())
}

/// The health file: one row per RSU seen, by id (docs/formats.md).
fn write_health(out: &mut impl std::io::Write, report: &IntegrityReport) -> std::io::Result<()> {
    writeln!(out, "{HEALTH_HEADER}")?;
    let time = |t: Option<f64>| t.map(|t| format!("{t:.3}")).unwrap_or_default();
    for v in &report.health {
        let h = &v.cusum;
        let direction = match h.direction {
            1 => "+1",
            -1 => "-1",
            _ => "",
        };
        write!(
            out,
            "{},{},{},{},{direction},{:.4},{:.4},{:.4},{},{:.4},{},",
            h.rsu,
            v.suspected(),
            time(h.alarm_s),
            time(h.since_s),
            h.statistic.0,
            h.statistic.1,
            h.mean_z,
            h.samples,
            h.mean_allowance,
            alarmed_tests(v),
        )?;
        let Some(s) = &v.signature else {
            // The signature test is off: its eleven cells are empty.
            writeln!(out, ",,,,,,,,,,")?;
            continue;
        };
        let estimate = s.overall.map_or_else(
            || ",,,,,".to_owned(),
            |e| {
                let se = standard_errors(&e);
                format!(
                    "{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                    e.bias_db, se[0], e.displacement_m.x, se[1], e.displacement_m.y, se[2]
                )
            },
        );
        writeln!(
            out,
            "{},{},{estimate},{:.4},{},{}",
            time(s.alarm_s),
            time(s.since_s),
            s.worst_block_ratio,
            s.blocks,
            s.alarmed_blocks
        )?;
    }
    out.flush()
}

/// The integrity layer's lines on stderr: the per-fix counts, the monitors' settings,
/// then the suspected RSUs, most likely faulty first ([`IntegrityReport::suspected`]).
fn summarise_integrity(report: &IntegrityReport, options: &IntegrityOptions, health: Option<&Path>) {
    eprintln!(
        "  integrity: {} fixes checked (p_fa {:e}, integrity risk {:e}): {} alarms, {} exclusions; \
         {} positions without a level; pl_m bounds the integrity layer's ML snapshot fix, not the track",
        report.checked,
        options.config.p_fa,
        options.config.integrity_risk,
        report.alarms,
        report.exclusions,
        report.unchecked
    );
    let suspected = report.suspected();
    let signature = match &report.signature {
        Some(s) => format!(
            "; signature test: blocks of {} samples at p = {:.2e} each, model error {} σ, T over {:.1} at rank 3",
            s.block_samples,
            s.block_false_alarm,
            s.model_error,
            s.threshold(3, s.block_samples as u64).unwrap_or(f64::NAN)
        ),
        None => "; no signature test (--no-signature)".to_owned(),
    };
    let by = |f: fn(&RsuVerdict) -> bool| suspected.iter().filter(|v| f(v)).count();
    eprintln!(
        "  RSU health (CUSUM k = {}, h = {:.2}{signature}; {} samples in (vehicle, time) order): {} of {} RSUs \
         suspected ({} by the signature test, {} by the CUSUM){}",
        report.cusum.drift,
        report.cusum.threshold,
        report.monitor_samples,
        suspected.len(),
        report.health.len(),
        by(RsuVerdict::signature_alarmed),
        by(RsuVerdict::cusum_alarmed),
        health.map_or_else(String::new, |p| format!("; every RSU in {}", p.display()))
    );
    match &report.gamma_allowance {
        Some(a) => {
            // The mean over every sample of every RSU, weighted by its samples.
            let (sum, n) = report
                .health
                .iter()
                .map(|v| &v.cusum)
                .fold((0.0, 0_u64), |(s, n), h| (s + h.mean_allowance * h.samples as f64, n + h.samples));
            let largest = report.health.iter().map(|v| v.cusum.mean_allowance).fold(0.0, f64::max);
            let form = match a.form() {
                AllowanceForm::ExpectedRate { b } => format!("expected rate, a = b·s², b = {b:.2}"),
                AllowanceForm::Quantile { q } => format!("per deployment, a = q·Σ|G|·se, q = {q:.2}"),
            };
            eprintln!(
                "  γ̂ allowance of the CUSUM ({form}; the C-RSU standard errors of γ̂ of {} RSUs propagated through \
                 each fix): the reference is k + a per sample, mean a = {:.3}, largest RSU mean {:.3} \
                 (docs/integrity.md §3)",
                a.len(),
                if n > 0 { sum / n as f64 } else { 0.0 },
                largest
            );
        }
        None => eprintln!("  γ̂ allowance: none (--no-gamma-allowance): the CUSUM's reference is k for every sample"),
    }
    if suspected.len() > 1 {
        let order = if report.signature.is_some() {
            "most likely faulty first: those the signature test suspects, by their largest block statistic over its \
             threshold, then those only the CUSUM suspects, in the order they alarmed"
        } else {
            "in the order the CUSUM alarmed"
        };
        eprintln!("  {order}; a faulty RSU pulls the fixes, so its neighbours may alarm too (docs/integrity.md §6)");
    }
    for v in suspected {
        for line in suspicion(v, report) {
            eprintln!("  {line}");
        }
    }
}

/// The estimate of a fault in words: "displaced by (+19.4 ± 2.1, -0.8 ± 1.9) m, power
/// +0.3 ± 0.4 dB".
fn estimate_in_words(e: &FaultEstimate) -> String {
    let se = standard_errors(e);
    let rank =
        if e.rank < 3 { format!(" (rank {}: only {} combinations determined)", e.rank, e.rank) } else { String::new() };
    format!(
        "displaced by ({:+.1} ± {:.1}, {:+.1} ± {:.1}) m, power {:+.1} ± {:.1} dB{rank}",
        e.displacement_m.x, se[1], e.displacement_m.y, se[2], e.bias_db, se[0]
    )
}

/// One suspected RSU in words, one line per test: which test alarmed, the signature
/// test's evidence and estimate, the CUSUM's evidence.
fn suspicion(v: &RsuVerdict, report: &IntegrityReport) -> Vec<String> {
    let t = |v: Option<f64>| v.map_or_else(|| "?".to_owned(), |v| format!("{v:.3} s"));
    let mut lines = Vec::new();
    match (&v.signature, &report.signature) {
        (Some(s), Some(config)) if v.signature_alarmed() => {
            let tests = if v.cusum_alarmed() { "signature test and CUSUM" } else { "signature test" };
            let block = s.at_alarm.map_or_else(String::new, |e| {
                let threshold = config.threshold(e.rank, config.block_samples as u64).unwrap_or(f64::NAN);
                format!(", T = {:.1} > {threshold:.1}", e.statistic)
            });
            let estimate = s.overall.map_or_else(String::new, |e| {
                format!(": {} (first-order estimate over its {} samples)", estimate_in_words(&e), e.samples)
            });
            lines.push(format!(
                "RSU {} suspected ({tests}; first alarming block of samples from {} to {}{block}; {} of {} blocks \
                 alarmed, the worst at {:.2} × its threshold){estimate}",
                v.rsu,
                t(s.since_s),
                t(s.alarm_s),
                s.alarmed_blocks,
                s.blocks,
                s.worst_block_ratio
            ));
        }
        (Some(s), Some(_)) => lines.push(format!(
            "RSU {} suspected (CUSUM only; signature test: worst block at {:.2} × its threshold over {} blocks{})",
            v.rsu,
            s.worst_block_ratio,
            s.blocks,
            s.overall.map_or_else(String::new, |e| format!(", estimate {}", estimate_in_words(&e)))
        )),
        _ => lines.push(format!("RSU {} suspected (CUSUM)", v.rsu)),
    }
    if v.cusum_alarmed() {
        lines.push(format!("  {}", cusum_suspicion(&v.cusum, report.cusum.threshold)));
    }
    lines
}

/// The CUSUM's evidence on one RSU it suspects, in words.
fn cusum_suspicion(h: &RsuHealth, threshold: f64) -> String {
    let how = if h.direction < 0 { "weaker" } else { "stronger" };
    let t = |v: Option<f64>| v.map_or_else(|| "?".to_owned(), |v| format!("{v:.3} s"));
    format!(
        "CUSUM: readings {how} than the model; over h = {threshold:.2} at {}, onset estimate {} \
         (times of samples in (vehicle, time) order); now S+ = {:.2}, S- = {:.2}, mean z {:+.2} over {} samples",
        t(h.alarm_s),
        t(h.since_s),
        h.statistic.0,
        h.statistic.1,
        h.mean_z,
        h.samples
    )
}

/// Every input file of the run, with the flag that names it.
fn input_files(args: &LocalizeArgs) -> Vec<(&'static str, &Path)> {
    let mut v: Vec<(&'static str, &Path)> = args.inputs.files();
    v.extend(args.config.as_deref().map(|p| ("--config", p)));
    v.extend(args.truth.as_deref().map(|p| ("--truth", p)));
    v.extend(args.calibration.as_deref().map(|p| ("--calibration", p)));
    v.extend(args.road.as_deref().map(|p| ("--road", p)));
    v.extend(args.known_start.as_deref().map(|p| ("--known-start", p)));
    v
}
