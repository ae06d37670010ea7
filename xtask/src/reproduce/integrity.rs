//! The integrity table of issue 15 (`--only integrity`): fault-free traffic and the
//! single-fault cases of the simulator's `[faults]` table, checked per fix
//! ([`Integrity::check_from`]) and per RSU ([`RsuMonitor`]), written as
//! `integrity.md` and `integrity.csv` (the CSV is compared by `--check`).
//!
//! Setup (stated in `docs/integrity.md` §5): environment (i) `elevated` on a 600 m
//! road, 15 vehicles one every 2 s (30 s of traffic), Δt = 0.5 s, 25 km/h, N = 3 (the
//! preset) and N = 5 nearest RSUs. The readings are resolved with **C-RSU's γ̂** — the
//! default `calibrate` of the run's own beacons applied to the nominal deployment — not
//! with the true exponents. The faulty RSU is the one nearest (in L1) to (150 m, 0):
//! RSU 5 at (150, 15), on the far side of the road; faulty from t = 0.
//!
//! The monitor gives each sample the expected-rate γ̂ allowance of
//! `cv2x_integrity::GammaAllowance` (C-RSU's standard errors of γ̂, propagated through
//! the fix: a = b·s²); the same samples also feed, for reference, a monitor with the
//! per-deployment (quantile) allowance at the risk [`GAMMA_RISK`] and one without any
//! (k = 1 everywhere, the monitor before), whose alarms the markdown reports.
//! `CV2X_INTEGRITY_GAMMA=true` resolves the readings with the true exponents instead
//! (no γ̂ error, no allowance): the reference of the false-alarm rate.
//!
//! The same gated samples feed the fault-signature test ([`SignatureMonitor`]: per RSU,
//! the likelihood-ratio test of a bias and a displacement on blocks of 100 samples),
//! whose detections, alarms and fault estimates are the markdown's third block and the
//! CSV's `sig_*` and `either_*` columns ("either": an alarm of the CUSUM or of the
//! signature test).
//!
//! Seeds: run r of every case uses simulation seed `SEED_BASE + r` (common random
//! numbers: the cases differ by their fault only, so their differences are not seed
//! noise). The CUSUM threshold and the signature test's block probability of each N
//! are set from the sample rate of a fault-free run with seed `SEED_BASE` (not one of
//! the table's runs). Runs go through rayon and
//! are summed in seed order, so the table does not depend on the thread count.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rayon::prelude::*;

use cv2x_integrity::{
    AllowanceForm, CusumConfig, FixStatus, GammaAllowance, Integrity, IntegrityConfig, MonitorGate, RsuMonitor,
    SignatureConfig, SignatureMonitor,
};
use cv2x_loca::coarse::SdpEstimator;
use cv2x_loca::correction::{CalibrationConfig, CalibrationFlags, Calibrator};
use cv2x_rss_model::{Epoch, Position, RsuId, VehicleId};
use cv2x_scenario::{BiasedRsu, DisplacedRsu, FaultConfig, ForgedBeacons, Scenario, Simulation, Spoofer, simulate};

/// The experiment's name, as `--only` takes it.
pub const NAME: &str = "integrity";

/// The seed of the threshold run; table run r uses `SEED_BASE + r` (r = 1, 2, …).
const SEED_BASE: u64 = 15_000;

/// Runs per case: the 100, or 4 in `--quick`.
pub fn runs(quick: bool, runs: Option<u32>) -> u32 {
    runs.unwrap_or(if quick { 4 } else { 100 })
}

/// Which fixes feed the monitor, and the clip of their residuals: the integrity crate's
/// default gate (fault-free PL ≤ 40 m, z clipped to ±4; `docs/integrity.md` §3), the
/// same one `cv2x-loca localize --integrity` uses.
const MONITOR_GATE: MonitorGate = MonitorGate::DEFAULT;

/// The monitor's design false-alarm rate (per RSU-hour), ten times below the target of
/// 1 per 100 RSU-hours.
const DESIGN_ALARMS_PER_HOUR: f64 = 1e-3;

/// The alert limit of the availability column (m): a fix is available when its
/// protection level is at most this. 50 m is a lane-agnostic, road-level limit chosen
/// for this table (the issue sets none).
const ALERT_LIMIT_M: f64 = 50.0;

/// The CUSUM's reference value k (in σ of the normalised residual).
const CUSUM_DRIFT: f64 = 1.0;

/// The risk of the reference per-deployment (quantile) γ̂ allowance: the probability
/// that one RSU's |γ̂ − γ| exceeds q of its standard errors (q = 3.29). The same 10⁻³ as
/// the per-fix p_fa and the integrity risk (`docs/integrity.md` §3).
const GAMMA_RISK: f64 = GammaAllowance::DEFAULT_RISK;

/// Which exponents resolve the readings (`CV2X_INTEGRITY_GAMMA`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Gamma {
    /// C-RSU's γ̂ of the run's own beacons, with the monitor's expected-rate γ̂ allowance
    /// (the default).
    Estimated,
    /// The simulation's true exponents: no γ̂ error, so no allowance.
    True,
}

impl Gamma {
    /// From `CV2X_INTEGRITY_GAMMA`: unset or `estimated`, or `true`.
    fn from_env() -> Result<Gamma> {
        match std::env::var("CV2X_INTEGRITY_GAMMA").ok().as_deref().map(str::trim) {
            None | Some("estimated") => Ok(Gamma::Estimated),
            Some("true") => Ok(Gamma::True),
            Some(other) => anyhow::bail!("CV2X_INTEGRITY_GAMMA: `{other}` is neither `estimated` nor `true`"),
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Case {
    Clean,
    Displaced,
    Biased,
    Spoofed,
    Forged,
    /// The forged beacons through the fit without the anchor test (`anchor_k: None`,
    /// C-RSU before issue 15): what the anchor test buys.
    ForgedUnprotected,
}

impl Case {
    const ALL: [Case; 6] =
        [Case::Clean, Case::Displaced, Case::Biased, Case::Spoofed, Case::Forged, Case::ForgedUnprotected];

    fn key(self) -> &'static str {
        match self {
            Case::Clean => "fault-free",
            Case::Displaced => "displaced-20m",
            Case::Biased => "biased-6dB",
            Case::Spoofed => "spoofer-30m",
            Case::Forged => "forged-beacons",
            Case::ForgedUnprotected => "forged-beacons-no-anchor-test",
        }
    }

    fn label(self) -> &'static str {
        match self {
            Case::Clean => "fault-free",
            Case::Displaced => "displaced 20 m",
            Case::Biased => "biased +6 dB",
            Case::Spoofed => "spoofer 30 m away",
            Case::Forged => "forged beacons (all, +10 dB)",
            Case::ForgedUnprotected => "forged beacons, no anchor test",
        }
    }

    /// Whether the fault reaches the vehicles' readings (forged beacons reach C-RSU
    /// only, and so the fixes only through γ̂).
    fn on_readings(self) -> bool {
        matches!(self, Case::Displaced | Case::Biased | Case::Spoofed)
    }
}

/// What one run (or a sum of runs) measured.
#[derive(Debug, Default, Clone)]
struct Tally {
    runs: usize,
    fixes: usize,
    fix_alarms: usize,
    faulty_fixes: usize,
    faulty_fix_alarms: usize,
    excluded_right: usize,
    sq_raw: f64,
    sq_fde: f64,
    sq_mon: f64,
    pl_bounded: usize,
    /// Sum of the protection levels (m), over all fixes and over faulty fixes.
    pl_sum: f64,
    faulty_pl_sum: f64,
    /// Fixes whose level is within the alert limit [`ALERT_LIMIT_M`] (availability).
    available: usize,
    hmi: usize,
    faulty_pl_bounded: usize,
    faulty_hmi: usize,
    detected_30s: usize,
    delay_sum: f64,
    wrong_alarms: usize,
    first_right: usize,
    rsu_hours: f64,
    /// Sum over runs of the worst |γ̂ − γ| over the calibrated RSUs.
    gamma_worst_sum: f64,
    /// The forger's hearers (over runs), and how many of them rejected its beacons.
    hearers: usize,
    hearers_rejecting: usize,
    /// Monitor samples (for the sample rate of the threshold run).
    samples: usize,
    /// Sum of the monitor samples' γ̂ allowances (σ units): expected-rate, quantile.
    allowance_sum: f64,
    allowance_q_sum: f64,
    /// Other-RSU alarms of the monitor without the allowance (k = 1 for every sample).
    wrong_alarms_uniform: usize,
    /// The quantile-allowance monitor: other-RSU alarms, faulty RSU detected ≤ 30 s.
    wrong_alarms_quantile: usize,
    detected_30s_quantile: usize,
    /// Calibrated RSUs with a standard error, the sum of their ((γ̂ − γ)/se)², and how
    /// many lie beyond the allowance's quantile q.
    calibrated: usize,
    t2_sum: f64,
    beyond_q: usize,
    /// The fault-signature monitor: faulty RSU detected ≤ 30 s, the delays, runs where
    /// it is the first RSU to alarm, alarms on other RSUs.
    sig_detected_30s: usize,
    sig_delay_sum: f64,
    sig_first_right: usize,
    sig_wrong_alarms: usize,
    /// Either monitor (CUSUM or signature): faulty RSU detected ≤ 30 s, other RSUs
    /// alarmed by one of them.
    either_detected_30s: usize,
    either_wrong_alarms: usize,
    /// Sums of the signature monitor's overall estimate of the faulty RSU (bias dB,
    /// δx, δy m) over the runs that have one.
    sig_estimates: usize,
    sig_bias_sum: f64,
    sig_dx_sum: f64,
    sig_dy_sum: f64,
}

impl Tally {
    fn add(&mut self, o: &Tally) {
        self.runs += o.runs;
        self.fixes += o.fixes;
        self.fix_alarms += o.fix_alarms;
        self.faulty_fixes += o.faulty_fixes;
        self.faulty_fix_alarms += o.faulty_fix_alarms;
        self.excluded_right += o.excluded_right;
        self.sq_raw += o.sq_raw;
        self.sq_fde += o.sq_fde;
        self.sq_mon += o.sq_mon;
        self.pl_bounded += o.pl_bounded;
        self.pl_sum += o.pl_sum;
        self.faulty_pl_sum += o.faulty_pl_sum;
        self.available += o.available;
        self.hmi += o.hmi;
        self.faulty_pl_bounded += o.faulty_pl_bounded;
        self.faulty_hmi += o.faulty_hmi;
        self.detected_30s += o.detected_30s;
        self.delay_sum += o.delay_sum;
        self.wrong_alarms += o.wrong_alarms;
        self.first_right += o.first_right;
        self.rsu_hours += o.rsu_hours;
        self.gamma_worst_sum += o.gamma_worst_sum;
        self.hearers += o.hearers;
        self.hearers_rejecting += o.hearers_rejecting;
        self.samples += o.samples;
        self.allowance_sum += o.allowance_sum;
        self.allowance_q_sum += o.allowance_q_sum;
        self.wrong_alarms_uniform += o.wrong_alarms_uniform;
        self.wrong_alarms_quantile += o.wrong_alarms_quantile;
        self.detected_30s_quantile += o.detected_30s_quantile;
        self.calibrated += o.calibrated;
        self.t2_sum += o.t2_sum;
        self.beyond_q += o.beyond_q;
        self.sig_detected_30s += o.sig_detected_30s;
        self.sig_delay_sum += o.sig_delay_sum;
        self.sig_first_right += o.sig_first_right;
        self.sig_wrong_alarms += o.sig_wrong_alarms;
        self.either_detected_30s += o.either_detected_30s;
        self.either_wrong_alarms += o.either_wrong_alarms;
        self.sig_estimates += o.sig_estimates;
        self.sig_bias_sum += o.sig_bias_sum;
        self.sig_dx_sum += o.sig_dx_sum;
        self.sig_dy_sum += o.sig_dy_sum;
    }
}

/// The faulty RSU: the one nearest to (150 m, 0) in L1 distance.
fn faulty_rsu(base: &Scenario) -> Result<(RsuId, Position)> {
    let rsus = base.road.rsus();
    let r = rsus
        .iter()
        .min_by(|a, b| {
            let da = (a.position.x - 150.0).abs() + a.position.y.abs();
            let db = (b.position.x - 150.0).abs() + b.position.y.abs();
            da.total_cmp(&db)
        })
        .context("the road has no RSU")?;
    Ok((r.id, r.position))
}

fn base_scenario() -> Result<Scenario> {
    Ok(Scenario::preset("elevated")?.with_road_length_m(600.0)?)
}

fn scenario(n: u32, case: Case, faulty: RsuId, at: Position) -> Result<Scenario> {
    let mut s = base_scenario()?.with_vehicles(15)?.with_dt_s(0.5)?.with_hearing(Some(n), None)?;
    let id = faulty;
    s.faults = match case {
        Case::Clean => FaultConfig::default(),
        Case::Displaced => FaultConfig {
            displaced: vec![DisplacedRsu { rsu: id, dx_m: 20.0, dy_m: 0.0, onset_s: 0.0 }],
            ..Default::default()
        },
        Case::Biased => {
            FaultConfig { biased: vec![BiasedRsu { rsu: id, bias_db: 6.0, onset_s: 0.0 }], ..Default::default() }
        }
        Case::Spoofed => FaultConfig {
            spoofers: vec![Spoofer { rsu: id, x_m: at.x + 30.0, y_m: at.y, power_offset_db: 0.0, onset_s: 0.0 }],
            ..Default::default()
        },
        Case::Forged | Case::ForgedUnprotected => FaultConfig {
            forged_beacons: vec![ForgedBeacons { rsu: id, fraction: 1.0, shift_db: 10.0, onset_s: 0.0 }],
            ..Default::default()
        },
    };
    s.validate()?;
    Ok(s)
}

/// One checked fix.
struct Fix {
    time_s: f64,
    truth: Position,
    epoch: Epoch,
    raw: Position,
    fde: Position,
    status: FixStatus,
    pl: f64,
    rsus: Vec<RsuId>,
    /// The monitors' samples of this fix ([`MONITOR_GATE`]): (RSU, z, expected-rate and
    /// quantile γ̂ allowances, fault signature w), empty if not admitted.
    monitor: Vec<(RsuId, f64, f64, f64, [f64; 3])>,
}

fn truth_at(sim: &Simulation, epoch: &Epoch) -> Option<Position> {
    let rows = sim.truth_of(epoch.vehicle);
    let k = rows.partition_point(|r| r.time_s < epoch.time_s - 1e-6);
    rows.get(k).filter(|r| (r.time_s - epoch.time_s).abs() < 1e-6).map(|r| r.position)
}

/// The per-RSU monitors' settings.
#[derive(Debug, Clone, Copy)]
struct Monitors {
    cusum: CusumConfig,
    signature: SignatureConfig,
}

/// One run of one case.
fn run(case: Case, n: u32, seed: u64, integrity: &Integrity, monitors: Monitors, gamma: Gamma) -> Result<Tally> {
    let Monitors { cusum, signature } = monitors;
    let (faulty, at) = faulty_rsu(&base_scenario()?)?;
    let sim = simulate(&scenario(n, case, faulty, at)?, seed)?;
    let mut t = Tally { runs: 1, ..Default::default() };

    // C-RSU's γ̂ from the run's own beacons (forged ones included), as a deployment
    // would calibrate itself.
    let calibration = if case == Case::ForgedUnprotected {
        let config = CalibrationConfig { anchor_k: None, ..CalibrationConfig::default() };
        Calibrator::new(config)?.calibrate(&sim.nominal_deployment, &sim.beacons)
    } else {
        cv2x_loca::correction::calibrate(&sim.nominal_deployment, &sim.beacons)
    };
    let mut allowance = GammaAllowance::for_expected_rate(&cusum)?;
    let mut quantile = GammaAllowance::for_risk(GAMMA_RISK)?;
    let q = match quantile.form() {
        AllowanceForm::Quantile { q } => q,
        AllowanceForm::ExpectedRate { .. } => anyhow::bail!("for_risk gave an expected-rate allowance"),
    };
    let deployment = match gamma {
        Gamma::Estimated => {
            t.gamma_worst_sum = sim
                .rsu_truth
                .iter()
                .filter_map(|tr| {
                    calibration.get(tr.rsu).filter(|e| !e.is_fallback()).map(|e| (e.gamma - tr.gamma).abs())
                })
                .fold(0.0, f64::max);
            for tr in &sim.rsu_truth {
                if let Some(e) = calibration.get(tr.rsu)
                    && let Some(se) = e.std_error
                {
                    allowance.insert(tr.rsu, se)?;
                    quantile.insert(tr.rsu, se)?;
                    // How well the standard error describes the actual error: the
                    // allowance's guarantee rests on |γ̂ − γ| ≤ q·se.
                    let t_stat = (e.gamma - tr.gamma) / se.max(1e-12);
                    t.calibrated += 1;
                    t.t2_sum += t_stat * t_stat;
                    t.beyond_q += usize::from(t_stat.abs() > q);
                }
            }
            calibration.applied_to(&sim.nominal_deployment)?
        }
        Gamma::True => sim.true_deployment.clone(),
    };
    if matches!(case, Case::Forged | Case::ForgedUnprotected) {
        for e in &calibration.rsus {
            if let Some(a) = e.anchors.iter().find(|a| a.rsu == faulty) {
                t.hearers += 1;
                t.hearers_rejecting += usize::from(a.rejected && e.flags.contains(CalibrationFlags::ANCHOR_REJECTED));
            }
        }
    }

    let sdp = SdpEstimator::default();
    let mut fixes: Vec<Fix> = Vec::new();
    let mut last: Option<(VehicleId, Position)> = None;
    for snap in &sim.snapshots {
        let epoch = deployment.resolve(snap)?;
        if epoch.observations.len() < 3 {
            continue;
        }
        let Some(truth) = truth_at(&sim, &epoch) else { continue };
        // Two starts for the ML fix: the vehicle's previous ML fix and the SDP fix.
        let mut starts = Vec::with_capacity(2);
        if let Some((vehicle, p)) = last
            && vehicle == epoch.vehicle
        {
            starts.push(p);
        }
        if let Ok(f) = sdp.solve(&epoch) {
            starts.push(f.position);
        }
        let Ok(check) = integrity.check_from(&epoch, &starts) else {
            last = None;
            continue;
        };
        last = Some((epoch.vehicle, check.full.position));
        fixes.push(Fix {
            time_s: epoch.time_s,
            truth,
            raw: check.full.position,
            fde: check.position,
            status: check.status,
            pl: check.protection_level_m,
            rsus: check.full.rsus.clone(),
            monitor: MONITOR_GATE
                .samples_allowing(&check, &allowance)
                .zip(MONITOR_GATE.samples_allowing(&check, &quantile))
                .zip(MONITOR_GATE.signature_samples(&check))
                .map(|(((r, z, a), (_, _, aq)), (_, _, w))| (r, z, a, aq, w))
                .collect(),
            epoch,
        });
    }

    // The monitors see every residual in time order, over all vehicles.
    let mut samples: Vec<(f64, RsuId, f64, f64, f64, [f64; 3])> =
        fixes.iter().flat_map(|f| f.monitor.iter().map(move |&(r, z, a, aq, w)| (f.time_s, r, z, a, aq, w))).collect();
    samples.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    t.samples = samples.len();
    let mut monitor = RsuMonitor::new(cusum)?;
    // The same samples without the allowance (the monitor before) and with the
    // per-deployment one, for reference.
    let mut uniform = RsuMonitor::new(cusum)?;
    let mut by_quantile = RsuMonitor::new(cusum)?;
    // The fault-signature monitor over the same samples, in the same order.
    let mut by_signature = SignatureMonitor::new(signature)?;
    for &(time, r, z, a, aq, w) in &samples {
        monitor.observe_allowing(time, r, z, a)?;
        uniform.observe(time, r, z)?;
        by_quantile.observe_allowing(time, r, z, aq)?;
        by_signature.observe(time, r, z, w)?;
        t.allowance_sum += a;
        t.allowance_q_sum += aq;
    }
    let report = monitor.report();
    let faulty_case = case.on_readings();
    let sig_report = by_signature.report();
    let wrong =
        |m: &RsuMonitor| m.report().iter().filter(|h| h.suspected() && (!faulty_case || h.rsu != faulty)).count();
    t.wrong_alarms_uniform = wrong(&uniform);
    t.wrong_alarms_quantile = wrong(&by_quantile);
    // RSU-hours: each RSU from its first to its last sample.
    let mut span: BTreeMap<RsuId, (f64, f64)> = BTreeMap::new();
    for &(time, r, ..) in &samples {
        span.entry(r).or_insert((time, time)).1 = time;
    }
    t.rsu_hours = span.values().map(|(a, b)| (b - a) / 3600.0).sum();
    let first_heard = samples.iter().find(|s| s.1 == faulty).map(|s| s.0);
    if faulty_case
        && let (Some(h), Some(f)) = (by_quantile.health(faulty), first_heard)
        && h.alarm_s.is_some_and(|a| a - f <= 30.0)
    {
        t.detected_30s_quantile += 1;
    }
    for h in &report {
        if h.suspected() && (!faulty_case || h.rsu != faulty) {
            t.wrong_alarms += 1;
        }
        if faulty_case
            && h.rsu == faulty
            && let (Some(a), Some(f)) = (h.alarm_s, first_heard)
            && a - f <= 30.0
        {
            t.detected_30s += 1;
            t.delay_sum += a - f;
        }
    }
    let mut either: BTreeMap<RsuId, f64> = BTreeMap::new();
    for (r, a) in report
        .iter()
        .filter_map(|h| h.alarm_s.map(|a| (h.rsu, a)))
        .chain(sig_report.iter().filter_map(|h| h.alarm_s.map(|a| (h.rsu, a))))
    {
        let e = either.entry(r).or_insert(a);
        *e = e.min(a);
    }
    t.sig_wrong_alarms = sig_report.iter().filter(|h| h.suspected() && (!faulty_case || h.rsu != faulty)).count();
    t.either_wrong_alarms = either.keys().filter(|&&r| !faulty_case || r != faulty).count();
    if faulty_case && let Some(f) = first_heard {
        if let Some(a) = by_signature.health(faulty).and_then(|h| h.alarm_s)
            && a - f <= 30.0
        {
            t.sig_detected_30s += 1;
            t.sig_delay_sum += a - f;
        }
        t.either_detected_30s += usize::from(either.get(&faulty).is_some_and(|a| a - f <= 30.0));
        let first = sig_report.iter().filter_map(|h| h.alarm_s.map(|a| (h.rsu, a))).min_by(|a, b| a.1.total_cmp(&b.1));
        t.sig_first_right += usize::from(first.is_some_and(|s| s.0 == faulty));
        if let Some(e) = by_signature.health(faulty).and_then(|h| h.overall) {
            t.sig_estimates += 1;
            t.sig_bias_sum += e.bias_db;
            t.sig_dx_sum += e.displacement_m.x;
            t.sig_dy_sum += e.displacement_m.y;
        }
    }
    // Monitor exclusion leaves out the first RSU to alarm only: a fault pulls the fixes
    // and so the residuals of its neighbours, which alarm later.
    let suspected = report.iter().filter_map(|h| h.alarm_s.map(|a| (h.rsu, a))).min_by(|a, b| a.1.total_cmp(&b.1));
    if faulty_case && suspected.is_some_and(|s| s.0 == faulty) {
        t.first_right += 1;
    }
    for f in &fixes {
        let involves = faulty_case && f.rsus.contains(&faulty);
        let err = nalgebra::distance(&f.fde, &f.truth);
        t.fixes += 1;
        t.sq_raw += nalgebra::distance(&f.raw, &f.truth).powi(2);
        t.sq_fde += err * err;
        let alarm = f.status != FixStatus::Nominal;
        t.fix_alarms += usize::from(alarm);
        let bounded = err <= f.pl;
        t.pl_bounded += usize::from(bounded);
        t.pl_sum += f.pl;
        t.available += usize::from(f.pl <= ALERT_LIMIT_M);
        t.hmi += usize::from(!bounded && f.status != FixStatus::Alarm);
        if involves {
            t.faulty_fixes += 1;
            t.faulty_fix_alarms += usize::from(alarm);
            t.excluded_right += usize::from(f.status == FixStatus::Excluded(faulty));
            t.faulty_pl_bounded += usize::from(bounded);
            t.faulty_pl_sum += f.pl;
            t.faulty_hmi += usize::from(!bounded && f.status != FixStatus::Alarm);
        }
        // Monitor exclusion: the RSU suspected before this fix is left out when three
        // readings remain.
        let mut pos = f.fde;
        if let Some((r, a)) = suspected
            && a < f.time_s
            && f.rsus.contains(&r)
        {
            let mut e = f.epoch.clone();
            e.observations.retain(|o| o.rsu != r);
            if e.observations.len() >= 3
                && let Ok(c) = integrity.check(&e, f.raw)
            {
                pos = c.position;
            }
        }
        t.sq_mon += nalgebra::distance(&pos, &f.truth).powi(2);
    }
    Ok(t)
}

/// Sums runs `1..=runs` of a case (in seed order, whatever the thread count).
fn sum_runs(case: Case, n: u32, runs: u32, integrity: &Integrity, monitors: Monitors, gamma: Gamma) -> Result<Tally> {
    let tallies: Vec<Tally> = (1..=u64::from(runs))
        .into_par_iter()
        .map(|r| {
            run(case, n, SEED_BASE + r, integrity, monitors, gamma)
                .with_context(|| format!("{} N={n} run {r}", case.key()))
        })
        .collect::<Result<_>>()?;
    let mut t = Tally::default();
    for x in &tallies {
        t.add(x);
    }
    Ok(t)
}

/// One row of the table, as numbers.
struct Row {
    n: u32,
    case: Case,
    t: Tally,
    clean_rmse: f64,
    threshold: f64,
    /// The signature monitor's block threshold (rank 3).
    sig_threshold: f64,
}

impl Row {
    fn ratio(a: usize, b: usize) -> Option<f64> {
        (b > 0).then(|| a as f64 / b as f64)
    }
    fn rmse(&self, sq: f64) -> f64 {
        (sq / self.t.fixes.max(1) as f64).sqrt()
    }
    fn detected(&self) -> Option<f64> {
        self.case.on_readings().then(|| self.t.detected_30s as f64 / self.t.runs.max(1) as f64)
    }
    fn first_right(&self) -> Option<f64> {
        self.case.on_readings().then(|| self.t.first_right as f64 / self.t.runs.max(1) as f64)
    }
    fn delay(&self) -> Option<f64> {
        (self.t.detected_30s > 0).then(|| self.t.delay_sum / self.t.detected_30s as f64)
    }
    fn false_alarms_per_100h(&self) -> f64 {
        100.0 * self.t.wrong_alarms as f64 / self.t.rsu_hours.max(1e-9)
    }
    fn runs_share(&self, count: usize) -> Option<f64> {
        self.case.on_readings().then(|| count as f64 / self.t.runs.max(1) as f64)
    }
    fn sig_delay(&self) -> Option<f64> {
        (self.t.sig_detected_30s > 0).then(|| self.t.sig_delay_sum / self.t.sig_detected_30s as f64)
    }
    /// The mean overall estimate of the faulty RSU's fault (bias dB, δx, δy m).
    fn sig_estimate(&self) -> Option<[f64; 3]> {
        let t = &self.t;
        (t.sig_estimates > 0).then(|| {
            let k = t.sig_estimates as f64;
            [t.sig_bias_sum / k, t.sig_dx_sum / k, t.sig_dy_sum / k]
        })
    }
    fn per_100h(&self, alarms: usize) -> f64 {
        100.0 * alarms as f64 / self.t.rsu_hours.max(1e-9)
    }
}

/// Runs the table and writes `integrity.md` and `integrity.csv` into `out`.
///
/// # Errors
/// A simulation, calibration or check that fails, or a file that cannot be written.
pub fn write(out: &Path, quick: bool, runs_override: Option<u32>) -> Result<Vec<PathBuf>> {
    let runs = runs(quick, runs_override);
    let config = IntegrityConfig { extra_noise_db: 0.5, ..Default::default() };
    let integrity = Integrity::new(config)?;
    let gamma = Gamma::from_env()?;
    // A long fault-free run (the false-alarm rate needs hundreds of RSU-hours) need not
    // run the fault cases: `CV2X_INTEGRITY_CASES=fault-free` (keys of `Case::key`,
    // comma-separated) keeps only those rows. Unset: every case.
    let only = std::env::var("CV2X_INTEGRITY_CASES").ok();
    let cases: Vec<Case> = match &only {
        Some(keys) => {
            let keys: Vec<&str> = keys.split(',').map(str::trim).collect();
            if let Some(bad) = keys.iter().find(|k| !Case::ALL.iter().any(|c| c.key() == **k)) {
                anyhow::bail!(
                    "CV2X_INTEGRITY_CASES: unknown case `{bad}` (one of {})",
                    Case::ALL.map(Case::key).join(", ")
                );
            }
            Case::ALL.into_iter().filter(|c| keys.contains(&c.key())).collect()
        }
        None => Case::ALL.to_vec(),
    };
    let mut rows = Vec::new();
    for n in [3_u32, 5] {
        let probe_signature = SignatureConfig::for_false_alarm_rate(
            SignatureConfig::DEFAULT_BLOCK_SAMPLES,
            3.6e4,
            DESIGN_ALARMS_PER_HOUR,
        )?;
        let probe_monitors = Monitors { cusum: CusumConfig::default(), signature: probe_signature };
        let probe = run(Case::Clean, n, SEED_BASE, &integrity, probe_monitors, gamma)?;
        let rate = probe.samples as f64 / probe.rsu_hours.max(1e-9);
        let cusum = CusumConfig::for_false_alarm_rate(CUSUM_DRIFT, rate, DESIGN_ALARMS_PER_HOUR)?;
        let signature = SignatureConfig::for_false_alarm_rate(
            SignatureConfig::DEFAULT_BLOCK_SAMPLES,
            rate,
            DESIGN_ALARMS_PER_HOUR,
        )?;
        let monitors = Monitors { cusum, signature };
        let mut clean_rmse = f64::NAN;
        for &case in &cases {
            let t = sum_runs(case, n, runs, &integrity, monitors, gamma)?;
            let sig_threshold = SignatureMonitor::new(signature)?.threshold();
            let row = Row { n, case, t, clean_rmse, threshold: cusum.threshold, sig_threshold };
            if case == Case::Clean {
                clean_rmse = row.rmse(row.t.sq_raw);
            }
            rows.push(Row { clean_rmse, ..row });
        }
    }
    let csv_path = out.join("integrity.csv");
    let md_path = out.join("integrity.md");
    std::fs::write(&csv_path, csv(&rows))?;
    std::fs::write(&md_path, markdown(&rows, runs, &config, gamma))?;
    Ok(vec![md_path, csv_path])
}

/// A cell of 4 decimals, empty for "not applicable".
fn cell(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v:.4}"))
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "n,case,runs,fixes,fix_alarm_rate,faulty_fix_alarm_rate,right_exclusion_rate,detected_30s,first_alarm_right,\
         mean_delay_s,other_rsu_alarms,rsu_hours,false_alarms_per_100h,rmse_raw_m,rmse_fde_m,rmse_monitor_m,\
         rmse_ratio_to_clean,pl_bounds_all,pl_bounds_faulty,mean_pl_m,mean_pl_faulty_m,available_50m,hmi_all,hmi_faulty,gamma_worst_abs_err,forger_rejected,\
         cusum_h,sig_detected_30s,sig_first_alarm_right,sig_mean_delay_s,sig_other_rsu_alarms,sig_false_alarms_per_100h,\
         either_detected_30s,either_other_rsu_alarms,either_false_alarms_per_100h,sig_bias_db,sig_dx_m,sig_dy_m,sig_block_threshold\n",
    );
    for r in rows {
        let t = &r.t;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.n,
            r.case.key(),
            t.runs,
            t.fixes,
            cell(Row::ratio(t.fix_alarms, t.fixes)),
            cell(Row::ratio(t.faulty_fix_alarms, t.faulty_fixes)),
            cell(Row::ratio(t.excluded_right, t.faulty_fixes)),
            cell(r.detected()),
            cell(r.first_right()),
            cell(r.delay()),
            t.wrong_alarms,
            cell(Some(t.rsu_hours)),
            cell(Some(r.false_alarms_per_100h())),
            cell(Some(r.rmse(t.sq_raw))),
            cell(Some(r.rmse(t.sq_fde))),
            cell(Some(r.rmse(t.sq_mon))),
            cell(Some(r.rmse(t.sq_mon) / r.clean_rmse)),
            cell(Row::ratio(t.pl_bounded, t.fixes)),
            cell(Row::ratio(t.faulty_pl_bounded, t.faulty_fixes)),
            cell(Some(t.pl_sum / t.fixes.max(1) as f64)),
            cell((t.faulty_fixes > 0).then(|| t.faulty_pl_sum / t.faulty_fixes as f64)),
            cell(Row::ratio(t.available, t.fixes)),
            cell(Row::ratio(t.hmi, t.fixes)),
            cell(Row::ratio(t.faulty_hmi, t.faulty_fixes)),
            cell(Some(t.gamma_worst_sum / t.runs.max(1) as f64)),
            cell(Row::ratio(t.hearers_rejecting, t.hearers)),
            cell(Some(r.threshold)),
            cell(r.runs_share(t.sig_detected_30s)),
            cell(r.runs_share(t.sig_first_right)),
            cell(r.sig_delay()),
            t.sig_wrong_alarms,
            cell(Some(r.per_100h(t.sig_wrong_alarms))),
            cell(r.runs_share(t.either_detected_30s)),
            t.either_wrong_alarms,
            cell(Some(r.per_100h(t.either_wrong_alarms))),
            cell(r.sig_estimate().map(|e| e[0])),
            cell(r.sig_estimate().map(|e| e[1])),
            cell(r.sig_estimate().map(|e| e[2])),
            cell(Some(r.sig_threshold)),
        );
    }
    s
}

fn markdown(rows: &[Row], runs: u32, config: &IntegrityConfig, gamma: Gamma) -> String {
    let dash = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or_else(|| "—".to_owned(), f);
    let resolved = match gamma {
        Gamma::Estimated => "readings resolved with C-RSU's γ̂ (default `calibrate` of the run's beacons), the \
                              monitor with the expected-rate γ̂ allowance"
            .to_owned(),
        Gamma::True => "readings resolved with the TRUE γ (`CV2X_INTEGRITY_GAMMA=true`), no γ̂ allowance".to_owned(),
    };
    let mut s = format!(
        "# Integrity: faulty and spoofed RSUs (issue 15)\n\n{runs} runs per case; environment (i) on a 600 m road, 15 \
         vehicles one every 2 s, Δt = 0.5 s; {resolved}; p_fa = {:.0e} per fix, integrity risk {:.0e}, extra noise {} dB; CUSUM k = {CUSUM_DRIFT}, h set \
         for {DESIGN_ALARMS_PER_HOUR:.0e} alarms per RSU-hour, fed by fixes with PL0 ≤ {} m. See \
         `docs/integrity.md`.\n\n",
        config.p_fa, config.integrity_risk, config.extra_noise_db, MONITOR_GATE.max_fault_free_pl_m
    );
    s.push_str(
        "| N | case | fixes | fix alarms | alarms on faulty fixes | right exclusions | RSU detected ≤ 30 s (first \
         alarm) | mean delay (s) | other-RSU alarms (per 100 RSU-h) | RMSE raw / FDE / +monitor (m) | PL bounds (all / \
         faulty fixes) | mean PL (all / faulty, m) | PL ≤ 50 m | HMI (all / faulty) | worst \\|γ̂ − γ\\| | forger rejected by its hearers |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    for r in rows {
        let t = &r.t;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} ({:.2}) | {:.2} / {:.2} / {:.2} ({:.2}× clean) | {} / {} | {} | \
             {} | {} / {} | {:.3} | {} |",
            r.n,
            r.case.label(),
            t.fixes,
            dash(Row::ratio(t.fix_alarms, t.fixes), &|v| format!("{v:.4}")),
            dash(Row::ratio(t.faulty_fix_alarms, t.faulty_fixes), &|v| format!("{v:.3}")),
            dash(Row::ratio(t.excluded_right, t.faulty_fixes), &|v| format!("{v:.3}")),
            match (r.detected(), r.first_right()) {
                (Some(d), Some(f)) => format!("{} ({})", pct(d), pct(f)),
                _ => "—".to_owned(),
            },
            dash(r.delay(), &|v| format!("{v:.1}")),
            t.wrong_alarms,
            r.false_alarms_per_100h(),
            r.rmse(t.sq_raw),
            r.rmse(t.sq_fde),
            r.rmse(t.sq_mon),
            r.rmse(t.sq_mon) / r.clean_rmse,
            dash(Row::ratio(t.pl_bounded, t.fixes), &|v| format!("{v:.4}")),
            dash(Row::ratio(t.faulty_pl_bounded, t.faulty_fixes), &|v| format!("{v:.4}")),
            if t.faulty_fixes > 0 {
                format!("{:.1} / {:.1}", t.pl_sum / t.fixes.max(1) as f64, t.faulty_pl_sum / t.faulty_fixes as f64)
            } else {
                format!("{:.1} / —", t.pl_sum / t.fixes.max(1) as f64)
            },
            dash(Row::ratio(t.available, t.fixes), &|v| format!("{v:.4}")),
            dash(Row::ratio(t.hmi, t.fixes), &|v| format!("{v:.4}")),
            dash(Row::ratio(t.faulty_hmi, t.faulty_fixes), &|v| format!("{v:.4}")),
            t.gamma_worst_sum / t.runs.max(1) as f64,
            dash(Row::ratio(t.hearers_rejecting, t.hearers), &|v| pct(v)),
        );
    }
    let hs: Vec<String> =
        rows.iter().filter(|r| r.case == Case::Clean).map(|r| format!("N = {}: h = {:.2}", r.n, r.threshold)).collect();
    let _ = writeln!(s, "\nCUSUM thresholds: {}.", hs.join(", "));
    s.push_str(
        "\nThe γ̂ allowance (`docs/integrity.md` §3): the mean allowance a of the table's expected-rate form; the \
         other-RSU alarms of the same samples without an allowance and with the per-deployment (quantile, risk \
         1e-3) form, with its detections; and the check of C-RSU's standard error.\n\n\
         | N | case | mean a, expected-rate / quantile (σ) | other-RSU alarms without allowance (per 100 RSU-h) | \
         quantile form: other-RSU alarms (per 100 RSU-h), detected ≤ 30 s | calibrated RSUs | mean ((γ̂ − γ)/se)² | \
         beyond q·se |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let t = &r.t;
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} / {:.4} | {} ({:.2}) | {} ({:.2}), {} | {} | {} | {} |",
            r.n,
            r.case.label(),
            t.allowance_sum / t.samples.max(1) as f64,
            t.allowance_q_sum / t.samples.max(1) as f64,
            t.wrong_alarms_uniform,
            r.per_100h(t.wrong_alarms_uniform),
            t.wrong_alarms_quantile,
            r.per_100h(t.wrong_alarms_quantile),
            if r.case.on_readings() { format!("{} / {}", t.detected_30s_quantile, t.runs) } else { "—".to_owned() },
            t.calibrated,
            dash(Row::ratio(1, t.calibrated).map(|x| x * t.t2_sum), &|v| format!("{v:.2}")),
            t.beyond_q,
        );
    }
    let ts: Vec<String> = rows
        .iter()
        .filter(|r| r.case == Case::Clean)
        .map(|r| format!("N = {}: T > {:.2}", r.n, r.sig_threshold))
        .collect();
    let _ = write!(
        s,
        "\nThe fault-signature monitor (`docs/integrity.md` §3): per RSU, the likelihood-ratio test of a power bias and \
         a displacement against their residual signature, on blocks of {} samples, threshold the χ²₃ quantile at \
         {DESIGN_ALARMS_PER_HOUR:.0e} alarms per RSU-hour ({}); the same gated samples as the CUSUM. \"Either\" is an \
         alarm of the CUSUM or of this monitor. The estimate is the mean over runs of its estimate of the faulty RSU's \
         fault over all its samples (the truth: displaced (+20, 0) m, biased +6 dB; the spoofer stands 30 m from the RSU \
         in +x).\n\n\
         | N | case | signature: detected ≤ 30 s (first alarm) | mean delay (s) | other-RSU alarms (per 100 RSU-h) | \
         either monitor: detected ≤ 30 s | either: other-RSU alarms (per 100 RSU-h) | estimate of the faulty RSU's fault: \
         bias (dB), δ (m) |\n|---|---|---|---|---|---|---|---|\n",
        SignatureConfig::DEFAULT_BLOCK_SAMPLES,
        ts.join(", ")
    );
    for r in rows {
        let t = &r.t;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} ({:.2}) | {} | {} ({:.2}) | {} |",
            r.n,
            r.case.label(),
            match (r.runs_share(t.sig_detected_30s), r.runs_share(t.sig_first_right)) {
                (Some(d), Some(f)) => format!("{} ({})", pct(d), pct(f)),
                _ => "—".to_owned(),
            },
            dash(r.sig_delay(), &|v| format!("{v:.1}")),
            t.sig_wrong_alarms,
            r.per_100h(t.sig_wrong_alarms),
            dash(r.runs_share(t.either_detected_30s), &|v| pct(v)),
            t.either_wrong_alarms,
            r.per_100h(t.either_wrong_alarms),
            r.sig_estimate()
                .map_or_else(|| "—".to_owned(), |e| format!("{:+.2} dB, ({:+.1}, {:+.1}) m", e[0], e[1], e[2])),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_faulty_rsu_is_rsu_5_at_x_150_as_the_doc_says() {
        // docs/integrity.md §5 names it: the 600 m road's RSUs alternate sides every
        // 30 m, so the one at x = 150 m is on the far side (y = 15 m).
        let (id, at) = faulty_rsu(&base_scenario().unwrap()).unwrap();
        assert_eq!(id, RsuId::from(5));
        assert!((at.x - 150.0).abs() < 1e-9 && (at.y - 15.0).abs() < 1e-9, "{id}: {at:?}");
        // Every case builds a valid scenario naming that RSU.
        for case in Case::ALL {
            let s = scenario(3, case, id, at).unwrap();
            assert_eq!(s.faults.is_empty(), case == Case::Clean);
        }
    }

    #[test]
    fn not_applicable_cells_are_empty_and_numbers_have_four_decimals() {
        assert_eq!(cell(None), "");
        assert_eq!(cell(Some(0.123_456)), "0.1235");
    }
}
