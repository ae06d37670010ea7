//! The per-RSU health monitor: a two-sided CUSUM on each RSU's normalised residuals,
//! pooled over every vehicle that hears it.
//!
//! A fault of RSU i (displacement, power bias, spoofer) shifts the mean of its
//! normalised residuals $z$ (N(0, 1) fault-free) away from 0, with a sign fixed by the
//! fault; geometry changes from vehicle to vehicle and instant to instant, so the shift
//! follows the faulty RSU while the neighbours it pulls see it only on the epochs they
//! share. The statistics $S^+_k = \max(0, S^+_{k-1} + z_k - k - a_k)$ and
//! $S^-_k = \max(0, S^-_{k-1} - z_k - k - a_k)$ alarm at h; the onset estimate is the
//! time of the statistic's last zero before the alarm (Page 1954; Basseville &
//! Nikiforov, *Detection of Abrupt Changes*, 1993, §2.2). $a_k \ge 0$ is the sample's
//! γ̂ allowance (below; 0 when the exponents are known).
//!
//! # Threshold
//! [`CusumConfig::for_false_alarm_rate`] sets h from the wanted false alarms per
//! RSU-hour and the samples one RSU receives per hour, with Siegmund's approximation of
//! the in-control average run length of a one-sided CUSUM with N(μ, 1) increments and
//! reference k ([`siegmund_arl_with_mean`]): with $\kappa = k - \mu$ and
//! $b = h + 1.166$, $ARL \approx (e^{2\kappa b} - 2\kappa b - 1)/(2\kappa^2)$ ($b^2$ at
//! κ = 0); the threshold is set at μ = 0, where the two sides halve it.
//! It assumes independent samples: with shadowing correlated along the road (the
//! `decorrelation_m` scenarios) consecutive samples of one link are not, and the rate
//! is higher than stated.
//!
//! # The γ̂ allowance
//! The readings are resolved with estimated exponents γ̂ⱼ = γⱼ + εⱼ (C-RSU). The error
//! εⱼ is fixed for a deployment's calibration, so it is a *bias* of every residual the
//! RSU's readings produce, not noise: to first order the in-control mean of sample k
//! of RSU i is $\mu_k = \sum_j G_{k,ij}\,\varepsilon_j$ with
//! $G_{ij} = \partial z_i/\partial\hat\gamma_j$ at the fix ([`crate::MlFix::gamma_gain`]:
//! the fix absorbs the position part of the shift and spreads the rest over all its
//! readings). The CUSUM's drift k is then eaten into by μ: one side has κ = k − μ, and
//! since the ARL grows like $e^{2\kappa b}$, a mean of 0.05 at b ≈ 9.3 almost triples
//! the false-alarm rate of a threshold set for μ = 0.
//!
//! The monitor does not estimate μ (a fault is exactly a nonzero mean); it raises each
//! sample's reference by an allowance a, which takes one of two forms
//! ([`AllowanceForm`]).
//!
//! **Expected rate (the default).** With $se_j$ the standard error of γ̂ⱼ and the errors
//! independent, $\mu_k \sim N(0, s_k^2)$, $s_k^2 = \sum_j G_{k,ij}^2 se_j^2$. Dropping
//! the terms of Siegmund's formula that are negligible at κb ≈ 9, the rate of one side
//! is $1/ARL \approx 2\kappa^2 e^{-2\kappa b}$ with κ = k + a − μ. Its mean over μ
//! (the Gaussian's moment generating function, $E[e^{2b\mu}] = e^{2b^2 s^2}$, and the
//! tilted mean 2bs²) is $2\,((k + a - 2bs^2)^2 + s^2)\,e^{-2(k+a)b + 2b^2s^2}$. With
//! $a = b\,s^2$ the exponent is the design's, −2kb, and the prefactor
//! $(k - bs^2)^2 + s^2 \le k^2$ whenever $b^2s^2 \le 2kb - 1$ (s ≤ 0.45 at b = 9.3): the
//! false-alarm rate averaged over calibrations is at most the design's. A mean that
//! changes from sample to sample only helps: the CUSUM then sees the mean of μ over an
//! excursion, whose variance is at most the samples' mean s².
//!
//! **Per deployment (quantile).** With q the two-sided normal quantile at a risk α, take
//! the event E: $|\varepsilon_j| \le q\,se_j$
//! for every RSU j. On E, $|\mu_k| \le a_k = q\sum_j |G_{k,ij}|\,se_j$ for every sample
//! at once (the box's worst corner; no further union over samples is needed). With the
//! sample's reference raised to $k + a_k$, the increment of $S^+$ is
//! $z_k - k - a_k = (z_k - \mu_k) - k - (a_k - \mu_k) \le (z_k - \mu_k) - k$, so on E
//! $S^+$ (and likewise $S^-$) is at every sample at most the CUSUM of the zero-mean
//! residuals $z_k - \mu_k$ with reference k: it alarms no earlier, and the design rate of
//! h holds on E whatever μ is. For RSU i's samples only the RSUs that share a fix with
//! it matter, so E fails there with probability at most m·α for m such RSUs (a union
//! bound; m is 3–7 on the table's road).
//!
//! In both forms h is not changed. The price is detection: a fault of mean δ is
//! detected after about $b/(\delta - k - a)$ samples instead of $b/(\delta - k)$. On the
//! integrity table's road the expected-rate allowance is about 0.02 and the quantile
//! one (α = 10⁻³) about 0.2, which costs the 99 % detection target at N = 3
//! (`docs/integrity.md` §3, §5): hence the default. [`GammaAllowance`] holds the form
//! and the $se_j$; [`MonitorGate::samples_allowing`] gives each sample its $a_k$;
//! [`RsuMonitor::observe_allowing`] applies it.

use std::collections::BTreeMap;

use cv2x_rss_model::RsuId;

use crate::error::{Error, Result};
use crate::fix::MlFix;
use crate::raim::FixIntegrity;

/// CUSUM settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CusumConfig {
    /// Reference value k (σ units; half the smallest shift to detect fast). Default 0.5.
    pub drift: f64,
    /// Decision threshold h (σ units). Default 15.
    pub threshold: f64,
}

impl Default for CusumConfig {
    fn default() -> Self {
        CusumConfig { drift: 0.5, threshold: 15.0 }
    }
}

/// Siegmund's in-control ARL of a one-sided CUSUM with N(0, 1) samples
/// ([`siegmund_arl_with_mean`] at mean 0).
pub fn siegmund_arl(drift: f64, threshold: f64) -> f64 {
    siegmund_arl_with_mean(drift, threshold, 0.0)
}

/// Siegmund's ARL of the one-sided CUSUM $S^+$ with reference `drift` k and threshold h
/// when the samples are N(`mean`, 1): with κ = k − μ and b = h + 1.166,
/// $(e^{2\kappa b} - 2\kappa b - 1)/(2\kappa^2)$, and $b^2$ at κ = 0. One formula for
/// κ > 0 (in control: the run length to a false alarm) and κ < 0 (a shift larger than
/// k: the detection delay). $S^-$ with mean μ is $S^+$ with mean −μ.
///
/// # Reference
/// D. Siegmund, *Sequential Analysis*, Springer 1985 (the corrected diffusion
/// approximation, b = h + 1.166); tested against the two-sided values of Montgomery,
/// *Introduction to Statistical Quality Control*, Table 9.3, and a Monte-Carlo.
pub fn siegmund_arl_with_mean(drift: f64, threshold: f64, mean: f64) -> f64 {
    let b = threshold + 1.166;
    let kappa = drift - mean;
    let x = 2.0 * kappa * b;
    // Below |x| ≈ 1e-4 the formula cancels catastrophically; its limit is b² (the
    // series e^x − x − 1 = x²/2 + x³/6 + …, kept to first order in x).
    if x.abs() < 1e-4 { b * b * (1.0 + x / 3.0) } else { (x.exp() - x - 1.0) / (2.0 * kappa * kappa) }
}

/// The two-sided CUSUM's ARL with N(`mean`, 1) samples: the sides alarm independently
/// to first order, so the rates add, $1/ARL = 1/ARL^+(k - \mu) + 1/ARL^-(k + \mu)$.
pub fn two_sided_arl(drift: f64, threshold: f64, mean: f64) -> f64 {
    1.0 / (1.0 / siegmund_arl_with_mean(drift, threshold, mean) + 1.0 / siegmund_arl_with_mean(drift, threshold, -mean))
}

impl CusumConfig {
    /// The threshold that gives `alarms_per_hour` false alarms of one RSU (both sides)
    /// when it receives `samples_per_hour` independent N(0, 1) residuals.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a non-positive or non-finite
    /// argument.
    ///
    /// # Example
    /// ```
    /// let c = cv2x_integrity::CusumConfig::for_false_alarm_rate(0.5, 3600.0, 0.01)?;
    /// // ARL₀ per side = 2 · 3600 / 0.01 samples.
    /// assert!((cv2x_integrity::siegmund_arl(0.5, c.threshold) - 7.2e5).abs() < 1.0);
    /// # Ok::<(), cv2x_integrity::Error>(())
    /// ```
    pub fn for_false_alarm_rate(drift: f64, samples_per_hour: f64, alarms_per_hour: f64) -> Result<Self> {
        for (name, v) in
            [("drift", drift), ("samples_per_hour", samples_per_hour), ("alarms_per_hour", alarms_per_hour)]
        {
            cv2x_rss_model::param::positive(name, v)?;
        }
        let target = 2.0 * samples_per_hour / alarms_per_hour;
        let (mut lo, mut hi) = (0.0, 1.0);
        while siegmund_arl(drift, hi) < target {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if siegmund_arl(drift, mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(CusumConfig { drift, threshold: 0.5 * (lo + hi) })
    }
}

/// One RSU's state and, once suspected, the evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuHealth {
    /// The RSU.
    pub rsu: RsuId,
    /// Samples seen.
    pub samples: u64,
    /// Mean normalised residual so far.
    pub mean_z: f64,
    /// Current S⁺ and S⁻.
    pub statistic: (f64, f64),
    /// Time of the first alarm (s); `None` while healthy.
    pub alarm_s: Option<f64>,
    /// Onset estimate: the time of the alarming statistic's last zero (s).
    pub since_s: Option<f64>,
    /// Sign of the shift that alarmed: +1 (readings stronger than the model) or −1.
    pub direction: i8,
    /// Mean γ̂ allowance a added to the reference k over the samples (σ units; 0 without
    /// a [`GammaAllowance`]).
    pub mean_allowance: f64,
}

impl RsuHealth {
    /// The RSU has alarmed.
    pub fn suspected(&self) -> bool {
        self.alarm_s.is_some()
    }
}

/// Which residuals feed the monitor: only those of fixes whose fault-free protection
/// level is at most [`MonitorGate::max_fault_free_pl_m`], each clipped to
/// ±[`MonitorGate::z_clip`]. The integrity table (`cargo xtask reproduce-tables --only
/// integrity`) and `cv2x-loca localize --integrity` feed their monitors through this
/// one gate.
///
/// Why a gate: a poorly conditioned fix (the road's ends, a mirror-image minimum)
/// carries a nonlinear bias in its residuals that repeats for every vehicle at that
/// place, and the CUSUM adds it up like a fault; without the gate the monitor raised
/// 5–13 false alarms per handful of clean runs, whatever its drift. Why a clip: one
/// wild fix must not raise an alarm alone. The default 40 m was chosen on 6–8 simulated
/// runs (15 m loses detection; 25 and 40 m give no clean alarms): tuning on the
/// simulator, to be read as such (`docs/integrity.md` §3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorGate {
    /// The largest fault-free protection level (m) of a fix whose residuals are fed.
    /// Default 40 m.
    pub max_fault_free_pl_m: f64,
    /// Normalised residuals are clipped to ±this (σ units). Default 4.
    pub z_clip: f64,
}

impl Default for MonitorGate {
    fn default() -> Self {
        MonitorGate::DEFAULT
    }
}

impl MonitorGate {
    /// The default gate: fault-free PL ≤ 40 m, z clipped to ±4.
    pub const DEFAULT: MonitorGate = MonitorGate { max_fault_free_pl_m: 40.0, z_clip: 4.0 };

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a non-positive or non-finite
    /// value.
    pub fn validate(&self) -> Result<()> {
        cv2x_rss_model::param::positive("max_fault_free_pl_m", self.max_fault_free_pl_m)?;
        cv2x_rss_model::param::positive("z_clip", self.z_clip)?;
        Ok(())
    }

    /// Whether the residuals of `check` feed the monitor.
    pub fn admits(&self, check: &FixIntegrity) -> bool {
        check.fault_free_pl_m <= self.max_fault_free_pl_m
    }

    /// The monitor's samples of one checked fix: (RSU, clipped normalised residual) of
    /// the full fix's readings, in their order, or none when the fix is not admitted.
    /// Each residual is taken less its second-order expected value at the fix
    /// ([`crate::MlFix::curvature_bias`]): without a fault the sample then has mean 0 to
    /// second order, as the CUSUM's run length assumes, instead of the up to +0.8 σ the
    /// ML fix's nonlinearity gives the readings of an RSU a vehicle passes close by.
    pub fn samples<'a>(&self, check: &'a FixIntegrity) -> impl Iterator<Item = (RsuId, f64)> + 'a {
        let clip = self.z_clip;
        let admitted = self.admits(check);
        let full = &check.full;
        full.rsus
            .iter()
            .zip(full.normalized.iter().zip(&full.curvature_bias))
            .filter(move |_| admitted)
            .map(move |(&r, (&z, &bias))| (r, (z - bias).clamp(-clip, clip)))
    }

    /// [`MonitorGate::samples`] with each reading's fault signature: (RSU, clipped
    /// corrected normalised residual, [`crate::MlFix::fault_signatures`] entry), for
    /// [`crate::SignatureMonitor::observe`]. The same z as the CUSUM's, so both monitors
    /// see the same gate, correction and clip.
    pub fn signature_samples<'a>(&self, check: &'a FixIntegrity) -> impl Iterator<Item = (RsuId, f64, [f64; 3])> + 'a {
        let full = &check.full;
        // `samples` keeps every reading of the fix or none, so its index is the reading's.
        self.samples(check).zip(&full.fault_signatures).map(|((r, z), &w)| (r, z, w))
    }

    /// [`MonitorGate::samples`] with each sample's γ̂ allowance: (RSU, clipped normalised
    /// residual, allowance a), for [`RsuMonitor::observe_allowing`]. The allowance is
    /// computed on the full fix, like z.
    pub fn samples_allowing<'a>(
        &self,
        check: &'a FixIntegrity,
        allowance: &'a GammaAllowance,
    ) -> impl Iterator<Item = (RsuId, f64, f64)> + 'a {
        let full = &check.full;
        // `samples` keeps every reading of the fix or none, so its index is the reading's.
        self.samples(check).enumerate().map(move |(i, (r, z))| (r, z, allowance.allowance(full, i)))
    }
}

/// How [`GammaAllowance`] turns the standard errors into a sample's allowance (module
/// docs, "The γ̂ allowance").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AllowanceForm {
    /// $a = b\,s^2$, $s^2 = \sum_j G_{ij}^2 se_j^2$ the variance of the sample's
    /// in-control mean over the calibration's errors and b = h + 1.166: the false-alarm
    /// rate *averaged over calibrations* is the design rate (the integrity table's
    /// target is such an average, per 100 RSU-hours).
    ExpectedRate {
        /// b = h + 1.166 of the monitor's threshold h.
        b: f64,
    },
    /// $a = q\sum_j |G_{ij}|\,se_j$: the design rate holds for *every* calibration with
    /// all $|\hat\gamma_j - \gamma_j| \le q\,se_j$ (a per-deployment guarantee; about
    /// ten times the expected-rate allowance on the table's road, and it costs
    /// detection).
    Quantile {
        /// q, in standard errors.
        q: f64,
    },
}

/// Which γ̂ allowance a monitor applies, chosen before the standard errors are known
/// (a command line's or a library user's setting). Default
/// [`AllowanceChoice::ExpectedRate`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AllowanceChoice {
    /// No allowance: the reference is k for every sample (the monitor before it).
    Off,
    /// [`AllowanceForm::ExpectedRate`], b from the monitor's threshold.
    #[default]
    ExpectedRate,
    /// [`AllowanceForm::Quantile`] at this risk ([`GammaAllowance::for_risk`]).
    Quantile {
        /// The probability that one RSU's γ̂ error exceeds q standard errors.
        risk: f64,
    },
}

impl AllowanceChoice {
    /// The allowance, with no RSU yet, of a monitor with the settings `cusum`; `None` for
    /// [`AllowanceChoice::Off`].
    ///
    /// # Errors
    /// [`Error::Model`] naming `risk` or `threshold` when out of range.
    pub fn allowance(&self, cusum: &CusumConfig) -> Result<Option<GammaAllowance>> {
        match *self {
            AllowanceChoice::Off => Ok(None),
            AllowanceChoice::ExpectedRate => GammaAllowance::for_expected_rate(cusum).map(Some),
            AllowanceChoice::Quantile { risk } => GammaAllowance::for_risk(risk).map(Some),
        }
    }
}

/// The monitor's allowance for the error of the path-loss exponents γ̂ the readings
/// were resolved with (module docs, "The γ̂ allowance"): the standard error $se_j$ of
/// each RSU's γ̂ and the [`AllowanceForm`]. A sample of RSU i from fix F gets an
/// allowance a from the gains $G_{ij}$ of F's readings j ([`MlFix::gamma_gain`]) and
/// their standard errors, and the CUSUM's reference for that sample is k + a.
///
/// An RSU without a standard error contributes none: its exponent is taken as known
/// (given, or the true one of a simulation). A C-RSU fallback to the nominal γ has no
/// standard error either, and its error is not covered.
///
/// # Example
/// ```
/// use cv2x_integrity::{AllowanceForm, CusumConfig, GammaAllowance};
/// let cusum = CusumConfig { drift: 1.0, threshold: 8.1 };
/// let mut a = GammaAllowance::for_expected_rate(&cusum)?;
/// assert_eq!(a.form(), AllowanceForm::ExpectedRate { b: 8.1 + 1.166 });
/// a.insert(cv2x_rss_model::RsuId::from(5), 0.004)?;
/// assert!(a.insert(cv2x_rss_model::RsuId::from(6), -1.0).unwrap_err().to_string().contains("std_error"));
/// // The per-deployment form: q the two-sided normal quantile at the risk.
/// let q = GammaAllowance::for_risk(1e-3)?;
/// assert!(matches!(q.form(), AllowanceForm::Quantile { q } if (q - 3.2905).abs() < 1e-3));
/// # Ok::<(), cv2x_integrity::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct GammaAllowance {
    form: AllowanceForm,
    std_errors: BTreeMap<RsuId, f64>,
}

impl GammaAllowance {
    /// The risk of [`GammaAllowance::for_risk`] used by the integrity table's reference
    /// rows and by `localize --cusum-gamma-risk` by default: 10⁻³, the table's per-fix
    /// false-alarm probability and integrity risk.
    pub const DEFAULT_RISK: f64 = 1e-3;

    /// The expected-rate allowance ([`AllowanceForm::ExpectedRate`]) of a monitor with
    /// these settings, with no RSU yet.
    ///
    /// # Errors
    /// [`Error::Model`] naming `threshold` if it is not positive and finite.
    pub fn for_expected_rate(cusum: &CusumConfig) -> Result<Self> {
        cv2x_rss_model::param::positive("threshold", cusum.threshold)?;
        Ok(GammaAllowance {
            form: AllowanceForm::ExpectedRate { b: cusum.threshold + 1.166 },
            std_errors: BTreeMap::new(),
        })
    }

    /// The per-deployment allowance ([`AllowanceForm::Quantile`]) with q the two-sided
    /// normal quantile at `risk`, $q = \sqrt{\chi^2_1(\text{risk})}$ (3.29 at 10⁻³),
    /// with no RSU yet.
    ///
    /// # Errors
    /// [`Error::Model`] naming `risk` outside (0, 1).
    pub fn for_risk(risk: f64) -> Result<Self> {
        let q = crate::chi2::chi2_quantile(1, crate::error::probability("risk", risk)?)?.sqrt();
        Self::with_quantile(q)
    }

    /// The per-deployment allowance with a given quantile q (standard errors).
    ///
    /// # Errors
    /// [`Error::Model`] naming `quantile` if it is negative or not finite.
    pub fn with_quantile(quantile: f64) -> Result<Self> {
        cv2x_rss_model::param::non_negative("quantile", quantile)?;
        Ok(GammaAllowance { form: AllowanceForm::Quantile { q: quantile }, std_errors: BTreeMap::new() })
    }

    /// The form.
    pub fn form(&self) -> AllowanceForm {
        self.form
    }

    /// Sets the standard error of `rsu`'s γ̂ (replacing any earlier one).
    ///
    /// # Errors
    /// [`Error::Model`] naming `std_error` if it is negative or not finite.
    pub fn insert(&mut self, rsu: RsuId, std_error: f64) -> Result<()> {
        cv2x_rss_model::param::non_negative("std_error", std_error)?;
        self.std_errors.insert(rsu, std_error);
        Ok(())
    }

    /// The standard error of `rsu`'s γ̂, if known.
    pub fn std_error(&self, rsu: RsuId) -> Option<f64> {
        self.std_errors.get(&rsu).copied()
    }

    /// RSUs with a standard error.
    pub fn len(&self) -> usize {
        self.std_errors.len()
    }

    /// No RSU has a standard error (every allowance is 0).
    pub fn is_empty(&self) -> bool {
        self.std_errors.is_empty()
    }

    /// The standard deviation (σ units) of the in-control mean of reading `i` of `fix`
    /// over the calibration's errors, $s = \sqrt{\sum_j G_{ij}^2 se_j^2}$ (independent
    /// errors of the RSUs' γ̂); 0 for an index outside the readings.
    pub fn mean_std(&self, fix: &MlFix, i: usize) -> f64 {
        self.terms(fix, i).map(|t| t * t).sum::<f64>().sqrt()
    }

    /// The allowance (σ units) of reading `i` of `fix`, by [`GammaAllowance::form`]; 0 for
    /// an index outside the readings.
    pub fn allowance(&self, fix: &MlFix, i: usize) -> f64 {
        match self.form {
            AllowanceForm::ExpectedRate { b } => b * self.mean_std(fix, i).powi(2),
            AllowanceForm::Quantile { q } => q * self.terms(fix, i).sum::<f64>(),
        }
    }

    /// |G_ij|·se_j over the fix's readings j with a standard error.
    fn terms<'a>(&'a self, fix: &'a MlFix, i: usize) -> impl Iterator<Item = f64> + 'a {
        fix.rsus
            .iter()
            .enumerate()
            .filter_map(move |(j, r)| self.std_error(*r).map(|se| fix.gamma_gain(i, j).abs() * se))
    }
}

#[derive(Debug, Clone, Copy)]
struct State {
    hi: f64,
    lo: f64,
    hi_zero: f64,
    lo_zero: f64,
    last: f64,
    samples: u64,
    sum: f64,
    allowance_sum: f64,
    alarm: Option<(f64, f64, i8)>,
}

/// The monitor of every RSU (deterministic: a `BTreeMap` by id, no global state).
#[derive(Debug, Clone)]
pub struct RsuMonitor {
    config: CusumConfig,
    states: BTreeMap<RsuId, State>,
}

impl RsuMonitor {
    /// A monitor with no RSU seen yet.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a negative drift or a
    /// non-positive threshold.
    pub fn new(config: CusumConfig) -> Result<Self> {
        cv2x_rss_model::param::non_negative("drift", config.drift)?;
        cv2x_rss_model::param::positive("threshold", config.threshold)?;
        Ok(RsuMonitor { config, states: BTreeMap::new() })
    }

    /// Feeds one normalised residual `z` of `rsu` at `time_s`; returns the RSU's health
    /// when this sample raises its first alarm.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite time or residual; [`Error::TimeOrder`] for a
    /// sample older than the RSU's last one.
    pub fn observe(&mut self, time_s: f64, rsu: RsuId, z: f64) -> Result<Option<RsuHealth>> {
        self.step(time_s, rsu, z, 0.0, true)
    }

    /// [`RsuMonitor::observe`] with the sample's γ̂ allowance `allowance` (σ units, from
    /// [`MonitorGate::samples_allowing`]): the reference of this sample is k +
    /// `allowance` on both sides (module docs, "The γ̂ allowance").
    ///
    /// # Errors
    /// As [`RsuMonitor::observe`]; [`Error::Model`] naming `allowance` if it is negative
    /// or not finite.
    pub fn observe_allowing(&mut self, time_s: f64, rsu: RsuId, z: f64, allowance: f64) -> Result<Option<RsuHealth>> {
        cv2x_rss_model::param::non_negative("allowance", allowance)?;
        self.step(time_s, rsu, z, allowance, true)
    }

    /// [`RsuMonitor::observe`] for a stream that is not in time order per RSU: a log
    /// localized vehicle by vehicle (`cv2x-loca localize` streams its rows in (vehicle,
    /// time) order, so an RSU's samples go back in time at every new vehicle). The CUSUM
    /// runs over the samples in the order given; the times are recorded, not checked, so
    /// [`RsuHealth::alarm_s`] and [`RsuHealth::since_s`] are the times of the samples at
    /// which, *in that order*, the statistic crossed h and last left zero — not the
    /// earliest time the fault is visible. With independent samples the false-alarm
    /// rate per sample is that of [`CusumConfig::for_false_alarm_rate`] in any order.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite time or residual.
    pub fn observe_in_stream_order(&mut self, time_s: f64, rsu: RsuId, z: f64) -> Result<Option<RsuHealth>> {
        self.step(time_s, rsu, z, 0.0, false)
    }

    /// [`RsuMonitor::observe_in_stream_order`] with the sample's γ̂ allowance, as
    /// [`RsuMonitor::observe_allowing`].
    ///
    /// # Errors
    /// As [`RsuMonitor::observe_in_stream_order`]; [`Error::Model`] naming `allowance`
    /// if it is negative or not finite.
    pub fn observe_in_stream_order_allowing(
        &mut self,
        time_s: f64,
        rsu: RsuId,
        z: f64,
        allowance: f64,
    ) -> Result<Option<RsuHealth>> {
        cv2x_rss_model::param::non_negative("allowance", allowance)?;
        self.step(time_s, rsu, z, allowance, false)
    }

    fn step(&mut self, time_s: f64, rsu: RsuId, z: f64, allowance: f64, ordered: bool) -> Result<Option<RsuHealth>> {
        if !time_s.is_finite() {
            return Err(Error::NonFinite { what: "time" });
        }
        if !z.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        let k = self.config.drift + allowance;
        let h = self.config.threshold;
        let s = self.states.entry(rsu).or_insert(State {
            hi: 0.0,
            lo: 0.0,
            hi_zero: time_s,
            lo_zero: time_s,
            last: time_s,
            samples: 0,
            sum: 0.0,
            allowance_sum: 0.0,
            alarm: None,
        });
        if ordered && time_s < s.last {
            return Err(Error::TimeOrder { rsu, time_s, last_s: s.last });
        }
        s.last = s.last.max(time_s);
        s.samples += 1;
        s.sum += z;
        s.allowance_sum += allowance;
        s.hi = (s.hi + z - k).max(0.0);
        s.lo = (s.lo - z - k).max(0.0);
        if s.hi <= 0.0 {
            s.hi_zero = time_s;
        }
        if s.lo <= 0.0 {
            s.lo_zero = time_s;
        }
        if s.alarm.is_none() {
            if s.hi > h {
                s.alarm = Some((time_s, s.hi_zero, 1));
            } else if s.lo > h {
                s.alarm = Some((time_s, s.lo_zero, -1));
            } else {
                return Ok(None);
            }
            return Ok(Some(health(rsu, s)));
        }
        Ok(None)
    }

    /// The health of one RSU (`None` if never seen).
    pub fn health(&self, rsu: RsuId) -> Option<RsuHealth> {
        self.states.get(&rsu).map(|s| health(rsu, s))
    }

    /// The health report: every RSU seen, by id.
    pub fn report(&self) -> Vec<RsuHealth> {
        self.states.iter().map(|(&r, s)| health(r, s)).collect()
    }
}

fn health(rsu: RsuId, s: &State) -> RsuHealth {
    RsuHealth {
        rsu,
        samples: s.samples,
        mean_z: if s.samples > 0 { s.sum / s.samples as f64 } else { 0.0 },
        statistic: (s.hi, s.lo),
        alarm_s: s.alarm.map(|a| a.0),
        since_s: s.alarm.map(|a| a.1),
        direction: s.alarm.map_or(0, |a| a.2),
        mean_allowance: if s.samples > 0 { s.allowance_sum / s.samples as f64 } else { 0.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// 2·10⁶ clean samples over 10 RSUs (2·10⁵ each) at a design ARL of 10⁷ samples per
    /// side: 0.4 alarms expected in all; a Poisson(0.4) exceeds 3 with probability 8e-4.
    #[test]
    fn clean_residuals_do_not_alarm_at_the_design_rate() {
        let c = CusumConfig::for_false_alarm_rate(0.5, 1e6, 0.2).unwrap();
        let mut m = RsuMonitor::new(c).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut alarms = 0;
        for k in 0..2_000_000_u64 {
            let z: f64 = StandardNormal.sample(&mut rng);
            alarms += usize::from(m.observe(k as f64 * 1e-3, RsuId::from((k % 10) as u32), z).unwrap().is_some());
        }
        assert!(alarms <= 3, "{alarms} alarms");
    }

    #[test]
    fn a_one_sigma_shift_is_detected_with_its_onset() {
        let mut m = RsuMonitor::new(CusumConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut alarm = None;
        for k in 0..2000 {
            let t = f64::from(k);
            let shift = if k >= 1000 { -1.0 } else { 0.0 };
            let z: f64 = StandardNormal.sample(&mut rng);
            if let Some(h) = m.observe(t, RsuId::from(4), z + shift).unwrap() {
                alarm = Some(h);
                break;
            }
        }
        let h = alarm.expect("the shift must alarm");
        assert_eq!(h.direction, -1);
        let since = h.since_s.unwrap();
        assert!((950.0..=1060.0).contains(&since), "onset estimate {since}");
        assert!(h.alarm_s.unwrap() - 1000.0 < 120.0);
    }

    #[test]
    fn samples_out_of_order_and_nan_are_refused() {
        let mut m = RsuMonitor::new(CusumConfig::default()).unwrap();
        m.observe(5.0, RsuId::from(1), 0.1).unwrap();
        assert!(matches!(m.observe(4.0, RsuId::from(1), 0.1), Err(Error::TimeOrder { .. })));
        assert!(m.observe(6.0, RsuId::from(1), f64::NAN).is_err());
        assert!(m.observe(4.0, RsuId::from(2), 0.1).is_ok());
    }

    #[test]
    fn samples_in_stream_order_may_go_back_in_time() {
        let mut m = RsuMonitor::new(CusumConfig { drift: 0.5, threshold: 3.0 }).unwrap();
        let mut alarm = None;
        // Two vehicles pass RSU 3 one after the other in the stream, the second earlier.
        for (k, t) in (0..10).chain(0..10).enumerate() {
            if let Some(h) =
                m.observe_in_stream_order(f64::from(t) + 0.5 * (k / 10) as f64, RsuId::from(3), 1.5).unwrap()
            {
                alarm = alarm.or(Some(h));
            }
        }
        let h = alarm.expect("a 1.5 σ shift alarms");
        assert_eq!((h.direction, h.samples, h.alarm_s), (1, 4, Some(3.0)));
        assert_eq!(m.health(RsuId::from(3)).unwrap().samples, 20);
        assert!(m.observe_in_stream_order(f64::NAN, RsuId::from(3), 0.0).is_err());
    }

    #[test]
    fn siegmund_matches_a_tabulated_arl() {
        // Montgomery, Introduction to Statistical Quality Control, Table 9.3: k = 0.5,
        // h = 4 gives ARL₀ = 168 (one-sided Siegmund value 336 ... two-sided 168).
        let two_sided = siegmund_arl(0.5, 4.0) / 2.0;
        assert!((two_sided - 168.0).abs() < 3.0, "{two_sided}");
    }

    #[test]
    fn siegmund_with_a_mean_matches_the_tabulated_arl_of_shifts() {
        // Montgomery, Table 9.3 (two-sided tabular CUSUM, k = 0.5, h = 4): the ARL for a
        // mean shift of 0.25, 0.5, 0.75 and 1 σ is 74.2, 26.6, 13.3 and 8.38.
        for (shift, table) in [(0.25, 74.2), (0.5, 26.6), (0.75, 13.3), (1.0, 8.38)] {
            let arl = two_sided_arl(0.5, 4.0, shift);
            assert!((arl / table - 1.0).abs() < 0.03, "shift {shift}: {arl} vs {table}");
        }
        // κ = 0 is the limit b², continuous from both sides.
        let b2 = (4.0_f64 + 1.166).powi(2);
        for m in [0.5 - 1e-7, 0.5, 0.5 + 1e-7] {
            assert!((siegmund_arl_with_mean(0.5, 4.0, m) / b2 - 1.0).abs() < 1e-5);
        }
    }

    /// Mean run length to the first alarm of `streams` RSUs fed N(`mean`, 1) samples with
    /// a constant `allowance` (a Monte-Carlo of the monitor itself).
    fn monte_carlo_arl(config: CusumConfig, mean: f64, allowance: f64, streams: u32, seed: u64) -> f64 {
        let mut m = RsuMonitor::new(config).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut total = 0_u64;
        for r in 0..streams {
            let rsu = RsuId::from(r);
            for k in 0.. {
                let z: f64 = StandardNormal.sample(&mut rng);
                if let Some(h) = m.observe_allowing(f64::from(k), rsu, mean + z, allowance).unwrap() {
                    total += h.samples;
                    break;
                }
            }
        }
        total as f64 / f64::from(streams)
    }

    /// The derivation's two claims checked against a Monte-Carlo of the monitor: a mean μ
    /// moves the ARL as Siegmund's formula with κ = k ∓ μ says (here 4.6 times shorter
    /// at μ = 0.25), and an allowance a = μ restores the zero-mean ARL of the side the
    /// mean pushes (the other side's alarms all but vanish). 1500 run lengths each: the
    /// standard error of a mean run length is about 1/√1500 = 2.6 % of it.
    #[test]
    fn an_allowance_equal_to_the_mean_restores_the_design_run_length() {
        let c = CusumConfig { drift: 1.0, threshold: 3.0 };
        let eaten = monte_carlo_arl(c, 0.25, 0.0, 1500, 11);
        let predicted = two_sided_arl(1.0, 3.0, 0.25);
        assert!((eaten / predicted - 1.0).abs() < 0.1, "μ = 0.25, a = 0: {eaten} vs {predicted}");
        let allowed = monte_carlo_arl(c, 0.25, 0.25, 1500, 12);
        // κ⁺ = k + a − μ = k, κ⁻ = k + a + μ = k + 2μ.
        let restored = 1.0 / (1.0 / siegmund_arl(1.0, 3.0) + 1.0 / siegmund_arl(1.5, 3.0));
        assert!((allowed / restored - 1.0).abs() < 0.1, "μ = a = 0.25: {allowed} vs {restored}");
        // It is at least the design (both sides at k, μ = 0) within the Monte-Carlo error.
        assert!(allowed > 0.92 * two_sided_arl(1.0, 3.0, 0.0));
        assert!(allowed > 4.0 * eaten);
    }

    #[test]
    fn the_allowance_is_the_quantile_times_the_absolute_gains_times_the_std_errors() {
        use cv2x_rss_model::{LogDistance, Observation, Position};
        let model = LogDistance::new(-40.0, 2.7, 1.0, 2.0).unwrap();
        let truth = Position::new(20.0, 4.0);
        let noise = [0.9, -1.4, 0.3];
        let obs: Vec<Observation> = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0)]
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let p = Position::new(x, y);
                Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: p,
                    path_loss: model,
                    rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)) + noise[i],
                }
            })
            .collect();
        let refs: Vec<&Observation> = obs.iter().collect();
        let fix = crate::ml_fix(&refs, truth, 0.0, 50).unwrap();
        let mut a = GammaAllowance::with_quantile(2.0).unwrap();
        let mut e = GammaAllowance::for_expected_rate(&CusumConfig { drift: 1.0, threshold: 8.0 }).unwrap();
        assert!(a.is_empty() && a.allowance(&fix, 0).abs() < f64::EPSILON);
        for (r, se) in [(0, 0.01), (2, 0.03)] {
            a.insert(RsuId::from(r), se).unwrap();
            e.insert(RsuId::from(r), se).unwrap();
        }
        assert_eq!(a.len(), 2);
        for i in 0..3 {
            let (g0, g2) = (fix.gamma_gain(i, 0).abs(), fix.gamma_gain(i, 2).abs());
            let by_hand = 2.0 * (g0 * 0.01 + g2 * 0.03);
            assert!((a.allowance(&fix, i) - by_hand).abs() < 1e-12);
            assert!(by_hand > 0.0);
            let var = (g0 * 0.01).powi(2) + (g2 * 0.03).powi(2);
            assert!((e.mean_std(&fix, i) - var.sqrt()).abs() < 1e-12);
            assert!((e.allowance(&fix, i) - 9.166 * var).abs() < 1e-12);
        }
        // N = 3: S = vvᵀ, so |G_ij| = |v_j|·lever_j whatever i, and the three readings get
        // the same allowance.
        assert!((a.allowance(&fix, 0) - a.allowance(&fix, 1)).abs() < 1e-9);
        assert!(GammaAllowance::with_quantile(f64::NAN).unwrap_err().to_string().contains("quantile"));
        assert!(GammaAllowance::for_risk(0.0).unwrap_err().to_string().contains("risk"));
        let bad = CusumConfig { drift: 1.0, threshold: 0.0 };
        assert!(GammaAllowance::for_expected_rate(&bad).unwrap_err().to_string().contains("threshold"));
        let mut m = RsuMonitor::new(CusumConfig::default()).unwrap();
        assert!(m.observe_allowing(0.0, RsuId::from(1), 0.0, -0.1).unwrap_err().to_string().contains("allowance"));
        m.observe_allowing(0.0, RsuId::from(1), 0.0, 0.2).unwrap();
        m.observe_allowing(1.0, RsuId::from(1), 0.0, 0.4).unwrap();
        assert!((m.health(RsuId::from(1)).unwrap().mean_allowance - 0.3).abs() < 1e-12);
    }

    /// The expected-rate form against a Monte-Carlo of the monitor. Each stream is one
    /// calibration: its in-control mean μ is fixed, drawn from N(0, s²) (stratified: the
    /// (i + ½)/n quantiles, so the mean over μ is not itself a Monte-Carlo), and it runs
    /// 2000 samples, restarting after each alarm (a renewal count of alarms per sample).
    /// s = 0.25, k = 1, h = 2.5 (short run lengths keep the test fast). Siegmund's rate
    /// averaged over the same μ predicts 2.05 times the design rate without the
    /// allowance and 0.67 times with a = b·s² = 0.229 (at so small an h the terms the
    /// derivation drops are not negligible, and they make it conservative); 4300 and
    /// 1400 alarms, so the Monte-Carlo's error is about 2–3 %.
    #[test]
    fn the_expected_rate_allowance_keeps_the_rate_averaged_over_calibrations() {
        let c = CusumConfig { drift: 1.0, threshold: 2.5 };
        let s = 0.25;
        let a = (c.threshold + 1.166) * s * s;
        let n = 400_u32;
        let mus: Vec<f64> = (0..n)
            .map(|i| {
                let u = (f64::from(i) + 0.5) / f64::from(n);
                let z = crate::chi2::chi2_quantile(1, 2.0 * u.min(1.0 - u)).unwrap().sqrt();
                if u < 0.5 { -s * z } else { s * z }
            })
            .collect();
        let rate = |allowance: f64, seed: u64| -> f64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (mut alarms, mut samples) = (0_u64, 0_u64);
            let mut m = RsuMonitor::new(c).unwrap();
            let mut id = 0_u32;
            for &mu in &mus {
                id += 1;
                for k in 0..2000 {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    samples += 1;
                    if m.observe_allowing(f64::from(k), RsuId::from(id), mu + z, allowance).unwrap().is_some() {
                        alarms += 1;
                        id += 1;
                    }
                }
            }
            alarms as f64 / samples as f64
        };
        let design = 1.0 / two_sided_arl(1.0, 2.5, 0.0);
        let predicted = |allowance: f64| {
            mus.iter().map(|&mu| 1.0 / two_sided_arl(1.0 + allowance, 2.5, mu)).sum::<f64>() / f64::from(n)
        };
        let (without, with) = (rate(0.0, 21), rate(a, 22));
        assert!((without / predicted(0.0) - 1.0).abs() < 0.1, "a = 0: {without} vs {}", predicted(0.0));
        assert!((with / predicted(a) - 1.0).abs() < 0.1, "a = {a}: {with} vs {}", predicted(a));
        assert!(without > 1.7 * design && with < design, "design {design}: {without} / {with}");
    }
}
