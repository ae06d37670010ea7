//! Per-fix integrity: the χ² residual test, exclusion by solution separation and the
//! protection level (RAIM on RSS).
//!
//! # Tests and thresholds
//! - **Residual test.** At the ML fix of N readings, $q = \sum r_i^2/\sigma_i^2$ is
//!   χ²(N − 2) without a fault; the fix is alarmed when q exceeds the χ²(N − 2) upper
//!   quantile at `p_fa`. The SDP fix is not the ML fix, so the fix is first refined by
//!   Gauss–Newton steps on Eq. 2 ([`crate::ml_fix`]); the test is then exactly the
//!   least-squares RAIM test, to first order in the noise.
//! - **Solution separation (N ≥ 4).** For each RSU i the subset fix $\hat\theta_{-i}$
//!   without it; $\Delta_i = \hat\theta_{-i} - \hat\theta$ has covariance
//!   $P_{\Delta,i} = P_{-i} - P$ (nested least squares). Leaving one reading out is a
//!   rank-one change of the information, so $P_{\Delta,i} = \lambda_i u_i u_i^\top$ and
//!   $s_i = (u_i^\top\Delta_i)^2/\lambda_i$ is χ²(1) fault-free. A separation beyond the
//!   χ²(1) quantile $T_\Delta$ at `p_fa / N` alarms too. When the fix is alarmed, the
//!   RSU whose subset fits best is excluded (least χ² among the subsets that pass
//!   their own residual test, χ²(N − 3) at `p_fa`; at N = 4 one degree of freedom); if
//!   none passes, the fix stays alarmed (detected, not excluded).
//! - **N = 3.** One degree of freedom: the three normalised residuals have equal
//!   magnitude (the residual space is one line), so a fault is *detectable* but not
//!   *identifiable* from one fix, and the two-reading subsets have no unique fix. The
//!   fix is alarmed or not, never repaired; identification is the job of the per-RSU
//!   monitor across vehicles ([`crate::RsuMonitor`]).
//!
//! # Protection level
//! With the fix covariance P and radial error e, $\lVert e\rVert^2 \le
//! \lambda_{\max}(P)\, e^\top P^{-1} e$ and $e^\top P^{-1} e \sim \chi^2(2)$, so the
//! fault-free level $PL_0 = \sqrt{\lambda_{\max}(P)\, \chi^2_2(\alpha)}$ (α = the
//! integrity risk, default 10⁻³; $\chi^2_2(\alpha) = -2\ln\alpha$) is exceeded with
//! probability at most α — for a linear model. Log-distance ranging is not linear near
//! an RSU (the covariance at the fix is then very thin in one direction), so $PL_0$ is
//! the larger of that Wald radius and the radius of the likelihood-ratio region
//! $\{\theta : C(\theta) - C(\hat\theta) \le \chi^2_2(\alpha)\}$ (C the cost of Eq. 2),
//! which follows the cost's real shape; the two fail on different fixes. Under a single fault on RSU i that the separation test did
//! not detect, $\lVert\Delta_i\rVert \le \sqrt{\lambda_{\max}(P_{\Delta,i}) T_\Delta}$ and
//! the fault-free subset's error is bounded like $PL_0$, so
//! $PL_i = \sqrt{\lambda_{\max}(P_{\Delta,i}) T_\Delta} + \sqrt{\lambda_{\max}(P_{-i})\chi^2_2(\alpha)}$;
//! the fix's level is $\max(PL_0, \max_i PL_i)$. After an exclusion, the level is the
//! larger of the subset's $PL_0$ and the full set's level: an exclusion never states a
//! smaller level than the full set did (a conservative rule covering a wrong
//! exclusion, not a derived bound; see `Integrity::excluded_level`).
//! A range-only fit can have a second minimum (the mirror image of the
//! fix across the line of two RSUs): when a reflected start converges to another
//! minimum that passes the residual test, $PL_0$ is widened to reach it plus its own
//! $PL_0$. At N = 3 only $PL_0$ exists: the single-fault hypothesis is covered
//! only by the alarm, not by a radius ([`FixIntegrity::single_fault_pl_m`] is `None`).

use cv2x_rss_model::{Epoch, Observation, Position, RsuId};
use nalgebra::Matrix2;

use crate::chi2::chi2_quantile;
use crate::error::{Error, Result, probability};
use crate::fix::{MlFix, likelihood_ratio_radius, ml_fix};

/// Settings of the per-fix checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegrityConfig {
    /// False-alarm probability of one fix's test (default 10⁻³).
    pub p_fa: f64,
    /// Probability that the true error exceeds the protection level (default 10⁻³).
    pub integrity_risk: f64,
    /// Noise (dB) added in quadrature to each model's σ (default 0; the simulator's
    /// snapshots average two receivers' noise, σ_n/√2).
    pub extra_noise_db: f64,
    /// Gauss–Newton steps of each fix (default 20).
    pub max_iterations: u32,
}

impl Default for IntegrityConfig {
    fn default() -> Self {
        IntegrityConfig { p_fa: 1e-3, integrity_risk: 1e-3, extra_noise_db: 0.0, max_iterations: 20 }
    }
}

/// What the per-fix checks decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixStatus {
    /// No test alarmed.
    Nominal,
    /// An alarm, repaired by excluding this RSU.
    Excluded(RsuId),
    /// An alarm that could not be repaired (N = 3, or no subset passes): do not use.
    Alarm,
}

/// One subset of the solution separation.
#[derive(Debug, Clone, PartialEq)]
pub struct Separation {
    /// The RSU left out.
    pub rsu: RsuId,
    /// The subset fix.
    pub fix: MlFix,
    /// ‖θ̂₋ᵢ − θ̂‖ (m).
    pub distance_m: f64,
    /// (uᵀΔ)²/λ along P_Δ's top eigenvector (χ²(1) fault-free).
    pub statistic: f64,
    /// This hypothesis's protection level PL_i (m).
    pub protection_level_m: f64,
}

/// The integrity of one fix.
#[derive(Debug, Clone, PartialEq)]
pub struct FixIntegrity {
    /// The epoch's time (s).
    pub time_s: f64,
    /// The ML fix of all readings.
    pub full: MlFix,
    /// The residual test's threshold, χ²(N − 2) at p_fa.
    pub threshold: f64,
    /// The residual test alarmed.
    pub residual_alarm: bool,
    /// The subsets (empty below N = 4).
    pub separations: Vec<Separation>,
    /// A separation test alarmed.
    pub separation_alarm: bool,
    /// The decision.
    pub status: FixStatus,
    /// The position to use (the subset fix after an exclusion).
    pub position: Position,
    /// Its covariance (m²).
    pub covariance: Matrix2<f64>,
    /// PL₀ of the full fix (m), widened to reach a second minimum of the fit that passes
    /// the residual test (the mirror-image ambiguity of range-only fixes).
    pub fault_free_pl_m: f64,
    /// max_i PL_i (m); `None` below N = 4.
    pub single_fault_pl_m: Option<f64>,
    /// The protection level of [`FixIntegrity::position`] (m).
    pub protection_level_m: f64,
}

impl FixIntegrity {
    /// Either test alarmed.
    pub fn alarm(&self) -> bool {
        self.residual_alarm || self.separation_alarm
    }
}

/// The per-fix checks with their thresholds precomputed.
#[derive(Debug, Clone, PartialEq)]
pub struct Integrity {
    config: IntegrityConfig,
    /// χ²(dof) quantiles at p_fa, index dof (0 unused).
    residual: Vec<f64>,
    /// χ²(1) quantile at p_fa / n, index n.
    separation: Vec<f64>,
    /// χ²(2) at the integrity risk.
    k2_ir: f64,
}

/// Readings up to which thresholds are tabulated; above, they are computed per fix.
const TABULATED: usize = 32;

/// The largest eigenvalue of a symmetric 2×2 matrix and its unit eigenvector.
fn top_eigen(p: &Matrix2<f64>) -> (f64, nalgebra::Vector2<f64>) {
    let l = lambda_max(p);
    let (a, b, d) = (p[(0, 0)], 0.5 * (p[(0, 1)] + p[(1, 0)]), p[(1, 1)]);
    // (P − λI)v = 0: v = (b, λ − a) or (λ − d, b), whichever is longer.
    let v1 = nalgebra::Vector2::new(b, l - a);
    let v2 = nalgebra::Vector2::new(l - d, b);
    let v = if v1.norm() >= v2.norm() { v1 } else { v2 };
    let n = v.norm();
    if n > 0.0 { (l, v / n) } else { (l, nalgebra::Vector2::new(1.0, 0.0)) }
}

fn lambda_max(p: &Matrix2<f64>) -> f64 {
    let (a, b, d) = (p[(0, 0)], 0.5 * (p[(0, 1)] + p[(1, 0)]), p[(1, 1)]);
    0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt()
}

impl Integrity {
    /// Validates `config` and precomputes the thresholds.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter, named) for a probability outside (0, 1),
    /// a negative or non-finite `extra_noise_db`, or zero iterations.
    pub fn new(config: IntegrityConfig) -> Result<Self> {
        probability("p_fa", config.p_fa)?;
        probability("integrity_risk", config.integrity_risk)?;
        cv2x_rss_model::param::non_negative("extra_noise_db", config.extra_noise_db)?;
        cv2x_rss_model::param::at_least("max_iterations", config.max_iterations as usize, 1)?;
        let mut residual = vec![f64::INFINITY];
        let mut separation = vec![f64::INFINITY];
        for n in 1..=TABULATED {
            residual.push(chi2_quantile(n, config.p_fa)?);
            separation.push(chi2_quantile(1, config.p_fa / n as f64)?);
        }
        Ok(Integrity { config, residual, separation, k2_ir: -2.0 * config.integrity_risk.ln() })
    }

    /// The configuration.
    pub fn config(&self) -> &IntegrityConfig {
        &self.config
    }

    fn residual_threshold(&self, dof: usize) -> Result<f64> {
        match self.residual.get(dof) {
            Some(&t) => Ok(t),
            None => chi2_quantile(dof, self.config.p_fa),
        }
    }

    fn separation_threshold(&self, n: usize) -> Result<f64> {
        match self.separation.get(n) {
            Some(&t) => Ok(t),
            None => chi2_quantile(1, self.config.p_fa / n as f64),
        }
    }

    /// The ML fix of a subset of readings, from `start`.
    ///
    /// # Errors
    /// As [`crate::ml_fix`].
    pub fn fix(&self, observations: &[&Observation], start: Position) -> Result<MlFix> {
        ml_fix(observations, start, self.config.extra_noise_db, self.config.max_iterations)
    }

    /// The ambiguity term of the protection level: a range-only fix can have a second
    /// minimum (the mirror image of the fix across the line of two RSUs) that fits the
    /// readings as well. Each reflection of the fix across the line through two RSUs
    /// (at most 10 pairs) is refined; every distinct minimum (over 1 m away) that passes
    /// the residual test is a possible truth, so the level must reach it:
    /// max ‖θ̂ − θ̂_c‖ + PL₀(θ̂_c). 0 without a second minimum.
    fn ambiguity(&self, all: &[&Observation], full: &MlFix, threshold: f64) -> f64 {
        let mut worst: f64 = 0.0;
        let mut pairs = 0;
        'outer: for a in 0..all.len() {
            for b in a + 1..all.len() {
                if pairs == 10 {
                    break 'outer;
                }
                pairs += 1;
                let (p, q) = (all[a].rsu_position, all[b].rsu_position);
                let dir = q - p;
                let len2 = dir.norm_squared();
                if len2 <= 0.0 {
                    continue;
                }
                let v = full.position - p;
                let foot = p + dir * (v.dot(&dir) / len2);
                let mirror = foot + (foot - full.position);
                let Ok(alt) = self.fix(all, mirror) else { continue };
                let d = nalgebra::distance(&alt.position, &full.position);
                if d > 1.0 && alt.chi2 <= threshold {
                    worst = worst.max(d + (lambda_max(&alt.covariance) * self.k2_ir).sqrt());
                }
            }
        }
        worst
    }

    /// The `pl_m` cell of a track row: the protection level (m) of the epoch's ML fix
    /// started from `starts` (the track's position, the SDP fix, …), or `None` when the
    /// epoch has no checkable fix (fewer than 3 readings, a singular geometry, no
    /// start). A track writer calls it once per fix and writes an empty cell for `None`;
    /// it is [`Integrity::check_from`]'s
    /// [`protection_level_m`](FixIntegrity::protection_level_m), so an alarmed fix gets
    /// a level too (pair it with [`FixIntegrity::status`] from `check_from` when the
    /// alarm matters).
    ///
    /// The level bounds the error of the ML snapshot fix, not of a tracker's filtered
    /// position: a tracker's error is usually smaller, so the level is conservative for
    /// it, but a tracker that lags a manoeuvre is not covered.
    ///
    /// # Units
    /// Metres.
    ///
    /// # Example
    /// ```
    /// use cv2x_integrity::{Integrity, IntegrityConfig};
    /// use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
    ///
    /// let model = LogDistance::new(-40.0, 2.7, 1.0, 2.0)?;
    /// let truth = Position::new(20.0, 4.0);
    /// let obs = |id: u32, x: f64, y: f64| {
    ///     let p = Position::new(x, y);
    ///     Observation { rsu: RsuId::from(id), rsu_position: p, path_loss: model,
    ///                   rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)) }
    /// };
    /// let integrity = Integrity::new(IntegrityConfig::default())?;
    /// let mut epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0,
    ///                         observations: vec![obs(0, 0.0, -3.0), obs(1, 60.0, -3.0)] };
    /// assert_eq!(integrity.pl_m(&epoch, &[truth]), None); // two readings: no fix to check
    /// epoch.observations.push(obs(2, 30.0, 13.0));
    /// let pl = integrity.pl_m(&epoch, &[truth]).unwrap();
    /// assert!(pl > 0.0 && pl < 100.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn pl_m(&self, epoch: &Epoch, starts: &[Position]) -> Option<f64> {
        self.check_from(epoch, starts).ok().map(|c| c.protection_level_m).filter(|pl| pl.is_finite())
    }

    /// The protection level after excluding `best.rsu`: the larger of the subset's
    /// fault-free level and `full_level`, the level the full set stated before the
    /// exclusion. The subset's fault-free level alone assumes the exclusion was right;
    /// but the subsets' χ² are close when two readings' residuals are nearly collinear,
    /// so the wrong RSU is sometimes excluded and the subset still holds the faulty
    /// reading (with it, the level held on 98.9 % of the fixes under a 6 dB bias at
    /// N = 5). The subset's own single-fault levels would cover a wrong exclusion, but
    /// at N − 1 = 4 they average kilometres (three-reading sub-subsets), which makes
    /// the fix useless. The rule here — an exclusion never states a smaller level than
    /// the full set did — is conservative, not derived; `docs/integrity.md` gives its
    /// measured cost (at N = 5 the mean level grows by 0.2 % fault-free and by 6 % under
    /// a 6 dB bias).
    fn excluded_level(&self, best: &Separation, full_level: f64) -> f64 {
        (lambda_max(&best.fix.covariance) * self.k2_ir).sqrt().max(full_level)
    }

    /// Checks one epoch at a fix `start` (the SDP fix, a tracker's prediction): refines
    /// it to the ML fix, runs the residual test and, for N ≥ 4, the solution separation
    /// with exclusion of one RSU, and computes the protection level.
    ///
    /// # Errors
    /// As [`crate::ml_fix`] for the full set ([`Error::TooFewReadings`] below three
    /// readings); a subset that cannot be solved is skipped, not an error.
    ///
    /// # Units
    /// dBm, metres, m².
    ///
    /// # Example
    /// ```
    /// use cv2x_integrity::{FixStatus, Integrity, IntegrityConfig};
    /// use cv2x_rss_model::{Epoch, LogDistance, VehicleId, Observation, Position, RsuId};
    ///
    /// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
    /// let truth = Position::new(20.0, 4.0);
    /// let rsus = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0), (-10.0, 13.0), (90.0, 13.0)];
    /// let observations = rsus
    ///     .iter()
    ///     .enumerate()
    ///     .map(|(i, &(x, y))| {
    ///         let p = Position::new(x, y);
    ///         let bias = if i == 1 { 15.0 } else { 0.0 }; // RSU 1 is 15 dB off
    ///         Observation { rsu: RsuId::from(i as u32), rsu_position: p, rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)) + bias, path_loss: model }
    ///     })
    ///     .collect();
    /// let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations };
    /// let check = Integrity::new(IntegrityConfig::default())?.check(&epoch, Position::new(25.0, 5.0))?;
    /// assert!(check.alarm());
    /// assert_eq!(check.status, FixStatus::Excluded(RsuId::from(1)));
    /// assert!(nalgebra::distance(&check.position, &truth) < 1e-3);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn check(&self, epoch: &Epoch, start: Position) -> Result<FixIntegrity> {
        self.check_from(epoch, &[start])
    }

    /// [`Integrity::check`] from several starts (the SDP fix and a tracker's prediction,
    /// say): the ML fix is the refined start of least cost, which guards against the
    /// mirror-image local minimum of a range-only fix.
    ///
    /// # Errors
    /// As [`Integrity::check`]; [`Error::TooFewReadings`] with no start at all.
    pub fn check_from(&self, epoch: &Epoch, starts: &[Position]) -> Result<FixIntegrity> {
        let all: Vec<&Observation> = epoch.observations.iter().collect();
        let n = all.len();
        let mut full: Option<MlFix> = None;
        let mut last_err = Error::TooFewReadings { found: 0, needed: 1 };
        for &start in starts {
            match self.fix(&all, start) {
                Ok(f) if full.as_ref().is_none_or(|b| f.chi2 < b.chi2) => full = Some(f),
                Ok(_) => {}
                Err(e) => last_err = e,
            }
        }
        let full = full.ok_or(last_err)?;
        let threshold = self.residual_threshold(full.dof())?;
        let residual_alarm = full.chi2 > threshold;
        // The fault-free level: the larger of the Wald radius (the linearised ellipse),
        // the likelihood-ratio region's radius (the cost's real shape), and the mirror
        // minimum's reach. The first two fail on different fixes (near an RSU the
        // ellipse is too thin; where the cost is flat the LR region alone is short).
        let wald = (lambda_max(&full.covariance) * self.k2_ir).sqrt();
        let lr = likelihood_ratio_radius(&all, self.config.extra_noise_db, full.position, self.k2_ir);
        let ambiguity = self.ambiguity(&all, &full, threshold);
        let fault_free_pl_m = wald.max(lr).max(ambiguity);
        let mut separations = Vec::new();
        if n >= 4 {
            let t_sep = self.separation_threshold(n)?;
            for skip in 0..n {
                let subset: Vec<&Observation> =
                    all.iter().enumerate().filter(|&(i, _)| i != skip).map(|(_, o)| *o).collect();
                let Ok(fix) = self.fix(&subset, full.position) else { continue };
                let delta = fix.position - full.position;
                // Removing one reading changes the information by a rank-one term, so
                // P_Δ = P₋ᵢ − P has rank one (to first order): Δ lies along its top
                // eigenvector u and (uᵀΔ)²/λ is χ²(1) fault-free. The orthogonal part of Δ
                // is second-order (nonlinearity) and is not tested.
                let p_delta = fix.covariance - full.covariance;
                let (lambda, u) = top_eigen(&p_delta);
                let statistic = if lambda > 0.0 { u.dot(&delta).powi(2) / lambda } else { 0.0 };
                let pl = (lambda.max(0.0) * t_sep).sqrt() + (lambda_max(&fix.covariance) * self.k2_ir).sqrt();
                separations.push(Separation {
                    rsu: all[skip].rsu,
                    distance_m: delta.norm(),
                    fix,
                    statistic,
                    protection_level_m: pl,
                });
            }
            let separation_alarm = separations.iter().any(|s| s.statistic > t_sep);
            let single = separations.iter().map(|s| s.protection_level_m).fold(0.0, f64::max);
            let mut out = FixIntegrity {
                time_s: epoch.time_s,
                position: full.position,
                covariance: full.covariance,
                threshold,
                residual_alarm,
                separation_alarm,
                status: FixStatus::Nominal,
                fault_free_pl_m,
                single_fault_pl_m: Some(single),
                protection_level_m: fault_free_pl_m.max(single),
                separations,
                full,
            };
            if out.alarm() {
                out.status = FixStatus::Alarm;
                // Identification by subset testing: of the subsets that pass their own
                // residual test, the one that fits best (least χ²). Baarda's w-test (the
                // largest |zᵢ|) is ambiguous when two readings' residuals are nearly
                // collinear, which the road geometry often makes them.
                let mut best: Option<&Separation> = None;
                for s in &out.separations {
                    if s.fix.chi2 <= self.residual_threshold(s.fix.dof())?
                        && best.is_none_or(|b| s.fix.chi2 < b.fix.chi2)
                    {
                        best = Some(s);
                    }
                }
                if let Some(best) = best {
                    out.status = FixStatus::Excluded(best.rsu);
                    out.position = best.fix.position;
                    out.covariance = best.fix.covariance;
                    out.protection_level_m = self.excluded_level(best, fault_free_pl_m.max(single));
                }
            }
            return Ok(out);
        }
        Ok(FixIntegrity {
            time_s: epoch.time_s,
            position: full.position,
            covariance: full.covariance,
            threshold,
            residual_alarm,
            separation_alarm: false,
            status: if residual_alarm { FixStatus::Alarm } else { FixStatus::Nominal },
            fault_free_pl_m,
            single_fault_pl_m: None,
            protection_level_m: fault_free_pl_m,
            separations,
            full,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::{LogDistance, VehicleId};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    const RSUS: [(f64, f64); 5] = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0), (-30.0, 13.0), (90.0, 13.0)];

    fn epoch(truth: Position, n: usize, rng: &mut ChaCha8Rng, bias: (usize, f64)) -> Epoch {
        let model = LogDistance::new(-40.0, 2.7, 1.0, 2.0).unwrap();
        let observations = RSUS[..n]
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let p = Position::new(x, y);
                let z: f64 = StandardNormal.sample(rng);
                let b = if i == bias.0 { bias.1 } else { 0.0 };
                Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: p,
                    rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)) + 2.0 * z + b,
                    path_loss: model,
                }
            })
            .collect();
        Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
    }

    /// 4000 clean fixes at p_fa = 1 %: about 40 alarms; a binomial 5σ band is [10, 72].
    #[test]
    fn clean_fixes_alarm_at_the_stated_rate() {
        let check = Integrity::new(IntegrityConfig { p_fa: 0.01, ..Default::default() }).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [3, 5] {
            let mut alarms = 0;
            let mut bounded = 0;
            for k in 0..4000 {
                let truth = Position::new(10.0 + (k % 40) as f64, 5.0);
                let r = check.check(&epoch(truth, n, &mut rng, (9, 0.0)), truth).unwrap();
                alarms += usize::from(r.residual_alarm);
                bounded += usize::from(nalgebra::distance(&r.position, &truth) <= r.protection_level_m);
            }
            assert!((10..=72).contains(&alarms), "N = {n}: {alarms} alarms in 4000");
            assert!(bounded >= 3990, "N = {n}: PL bounds {bounded} of 4000");
        }
    }

    #[test]
    fn a_12_db_fault_is_detected_at_n_3_but_not_excluded() {
        let check = Integrity::new(IntegrityConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let truth = Position::new(30.0, 5.0);
        let mut detected = 0;
        for _ in 0..200 {
            let r = check.check(&epoch(truth, 3, &mut rng, (1, 12.0)), truth).unwrap();
            assert!(r.status != FixStatus::Excluded(RsuId::from(1)) && r.single_fault_pl_m.is_none());
            detected += usize::from(r.alarm());
        }
        assert!(detected > 100, "{detected} of 200");
    }

    #[test]
    fn a_15_db_fault_is_excluded_at_n_5() {
        let check = Integrity::new(IntegrityConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let truth = Position::new(30.0, 5.0);
        let mut excluded = 0;
        for _ in 0..200 {
            let r = check.check(&epoch(truth, 5, &mut rng, (1, 15.0)), truth).unwrap();
            excluded += usize::from(r.status == FixStatus::Excluded(RsuId::from(1)));
            // An exclusion never states a smaller level than the full set did, and the
            // level stays at least the subset's own fault-free one.
            if let FixStatus::Excluded(rsu) = r.status {
                let full = r.fault_free_pl_m.max(r.single_fault_pl_m.unwrap());
                assert!(r.protection_level_m >= full, "{} < {full}", r.protection_level_m);
                let sub = r.separations.iter().find(|s| s.rsu == rsu).unwrap();
                assert!(r.protection_level_m >= (lambda_max(&sub.fix.covariance) * check.k2_ir).sqrt());
            }
        }
        assert!(excluded > 150, "{excluded} of 200");
    }

    #[test]
    fn invalid_settings_are_refused() {
        assert!(Integrity::new(IntegrityConfig { p_fa: 0.0, ..Default::default() }).is_err());
        assert!(Integrity::new(IntegrityConfig { integrity_risk: 1.5, ..Default::default() }).is_err());
        assert!(Integrity::new(IntegrityConfig { extra_noise_db: -1.0, ..Default::default() }).is_err());
        // Each refusal names its parameter, in the workspace's shared error.
        for (config, field) in [
            (IntegrityConfig { p_fa: 1.0, ..Default::default() }, "p_fa"),
            (IntegrityConfig { extra_noise_db: f64::NAN, ..Default::default() }, "extra_noise_db"),
            (IntegrityConfig { max_iterations: 0, ..Default::default() }, "max_iterations"),
        ] {
            match Integrity::new(config) {
                Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name, .. })) => assert_eq!(name, field),
                Err(Error::Model(cv2x_rss_model::Error::NonFinite { name })) => assert_eq!(name, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    #[test]
    fn the_largest_eigenvalue_is_exact() {
        let p = Matrix2::new(4.0, 1.0, 1.0, 2.0);
        assert!((lambda_max(&p) - (3.0 + 2.0_f64.sqrt())).abs() < 1e-12);
    }
}
