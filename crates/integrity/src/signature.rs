//! The fault-signature monitor: per RSU, a block-wise generalized likelihood-ratio test
//! of a power bias *and a displacement*, pooled over every vehicle that hears the RSU.
//!
//! # Why a second monitor
//! The CUSUM of [`crate::RsuMonitor`] tests the *mean* of an RSU's normalised residuals.
//! A power bias has a fixed sign, so that mean moves. A displaced RSU does not: its
//! readings are too strong where the vehicle is nearer the true position than the
//! surveyed one and too weak on the other side, so over a pass the residuals change sign
//! and their mean stays near 0. At N = 3 the displaced RSU's own mean z over a run is
//! −0.00 to +0.16 σ (`docs/integrity.md` §7): the CUSUM cannot see it, and its
//! neighbours alarm instead. The sign pattern is not noise, though: it is the fault's
//! *signature*, known up to the fault's parameters, and a likelihood-ratio test against
//! that signature sees it.
//!
//! # The test
//! A fault of RSU i with parameters β = (b, δx, δy) — a power bias b (dB) and a
//! displacement δ (m) of the RSU from its surveyed position — shifts the mean of reading
//! i by $x_i^\top\beta$ with $x_i = (1, \partial\mu_i/\partial\varphi_i)$ to first order.
//! In the whitened residual vector of the fix ($\tilde r = S\varepsilon$, S the residual
//! projection of [`crate::MlFix`]) the shift is $S e_i\,x_i^\top\beta/\sigma_i$, and the
//! log-likelihood ratio of one fix (S is idempotent, so $S^+ = S$) is
//! $\tilde r_i\,f - \tfrac12 S_{ii} f^2$ with $f = x_i^\top\beta/\sigma_i$: only reading
//! i's own residual enters. In terms of the normalised residual $z_i = \tilde r_i/\sqrt{S_{ii}}$
//! and the signature $w_i = \sqrt{S_{ii}}\,x_i/\sigma_i$ ([`crate::MlFix::fault_signatures`])
//! it is $z_i\,w_i^\top\beta - \tfrac12 (w_i^\top\beta)^2$. Summed over a block of n
//! samples of one RSU (independent fixes) with $B = \sum w z$ and $A = \sum w w^\top$,
//! the ratio is maximised by $\hat\beta = A^{-1}B$, and twice its maximum is
//!
//! $$T = B^\top A^{-1} B \sim \chi^2_{\mathrm{rank}\,A}\ \text{fault-free},$$
//!
//! exactly for Gaussian residuals of a linear model (Kay, *Fundamentals of Statistical
//! Signal Processing II: Detection Theory*, 1998, §6.5, the GLRT of a linear model with
//! unknown amplitudes; the parity-space form is that of RAIM fault identification,
//! Brown 1992). Under a fault, E\[B\] = Aβ, so β̂ also *estimates* the fault: the
//! health report says by how much and in which direction the RSU is off.
//!
//! A displacement is identifiable because vehicles hear the RSU from many bearings: the
//! columns of A that belong to δ are the bearings' directions, and over a block they
//! span the plane. A pass along one line, which sees the RSU from a fan of bearings on
//! one side, does; a block of readings from one place does not, and then A has lower
//! rank, and the test uses the χ² of that rank (the pseudo-inverse over A's non-zero
//! eigenvalues).
//!
//! # Blocks and the threshold
//! Each RSU's samples are cut into blocks of [`SignatureConfig::block_samples`]; at the
//! end of each block T is compared with the χ² quantile at the block's false-alarm
//! probability, $p = \text{alarms per hour} \cdot n / \text{samples per hour}$
//! ([`SignatureConfig::for_false_alarm_rate`]): the blocks are disjoint sets of
//! independent samples, so their tests are independent and the rate per RSU-hour is
//! exactly the one asked for. Why blocks and not a sequential GLR over a growing window:
//! the growing window's repeated tests are dependent and have no closed-form threshold;
//! disjoint blocks do, at the price of a delay of up to two blocks. Blocks are cut by
//! count, not time, so the rate does not depend on the order of the samples either
//! (`localize` feeds them vehicle by vehicle). The last, incomplete block of a stream is
//! not tested (its statistic is in the report).
//!
//! # The model-error allowance
//! Without a fault the samples' mean is 0 only to first order. At N = 3 the ML fix is
//! strongly nonlinear (a position spread of ~8 m against RSUs 3–30 m away), and after the
//! curvature correction the residuals of the RSUs a vehicle passes close by still carry
//! a mean that the signature picks up: measured on the integrity table's fault-free
//! runs, an estimated bias of about +1 dB on every near-side RSU, a noncentrality of
//! ~21 over ~320 samples, i.e. a projected mean of RMS ≈ 0.26 σ per sample
//! (`docs/integrity.md` §3). A χ² threshold alone alarms on it (26 false alarms per
//! 100 RSU-hours at N = 3 before this allowance). The CUSUM is immune to such means by
//! its reference k; the GLR needs the same. Let m be the samples' in-control means and
//! P the projection on the block's signature columns. Then
//! $\sqrt T = \lVert P(m + e)\rVert \le \lVert Pm\rVert + \lVert Pe\rVert$ with
//! $\lVert Pe\rVert^2 \sim \chi^2_r$, so if $\lVert Pm\rVert \le \sqrt n\,\varepsilon$
//! (a projected RMS of at most ε per sample),
//!
//! $$P\big(\sqrt T > \sqrt n\,\varepsilon + \sqrt{\chi^2_r(p)}\big) \le p:$$
//!
//! the threshold $(\sqrt n\,\varepsilon + \sqrt{\chi^2_r(p)})^2$
//! ([`SignatureConfig::threshold`]) keeps the stated rate for *any* model error within ε
//! (an overbound, as GNSS integrity overbounds its nominal errors from fault-free
//! data). ε = [`SignatureConfig::DEFAULT_MODEL_ERROR`] is twice the error measured; a
//! fault is detected when its own projected shift exceeds that margin, which a 20 m
//! displacement or a 6 dB bias does by a wide margin (a block T of ~200 against a
//! threshold of 106 at N = 3).
//!
//! # What it assumes
//! Independent samples with N(0, 1) normalised residuals: i.i.d. shadowing, the fix's
//! curvature bias removed ([`crate::MonitorGate::signature_samples`] takes the same
//! corrected, clipped z as the CUSUM), and the exponents known. C-RSU's γ̂ error gives
//! every block a small in-control mean, a non-centrality of about n·s² (s ≈ 0.04 σ on the
//! integrity table's road, `docs/integrity.md` §3), which the test does not allow for;
//! its effect is measured in the table's fault-free rows. It is first order in β: a 20 m
//! displacement seen from 5 m is not a small perturbation, and then β̂ is biased, but
//! the test is still a valid fault-free test (it is the null distribution that matters).

use std::collections::BTreeMap;

use cv2x_rss_model::RsuId;
use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};

use crate::chi2::chi2_quantile;
use crate::error::{Error, Result};

/// Settings of the [`SignatureMonitor`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignatureConfig {
    /// Samples per block (n). Default [`SignatureConfig::DEFAULT_BLOCK_SAMPLES`].
    pub block_samples: usize,
    /// The false-alarm probability of one block's test.
    pub block_false_alarm: f64,
    /// The model-error allowance ε (σ units of z): the test stays at its false-alarm
    /// probability when the in-control mean of the samples, projected on the block's
    /// signatures, has an RMS of at most ε per sample (module docs, "The model-error
    /// allowance"). Default [`SignatureConfig::DEFAULT_MODEL_ERROR`].
    pub model_error: f64,
}

impl SignatureConfig {
    /// 100 samples per block: on the integrity table's road an RSU gets 7–11 samples a
    /// second, so a block is 9–14 s of traffic, two blocks fit in the 30 s the detection
    /// target allows, and a block holds several vehicles' passes (bearings on both sides
    /// of the RSU). Chosen from these rates before measuring, not tuned on the table.
    pub const DEFAULT_BLOCK_SAMPLES: usize = 100;

    /// ε = 0.5 σ: twice the largest projected model error measured without a fault at
    /// N = 3 (0.26 σ per sample on the near-side RSUs of the integrity table's road,
    /// where the ML fix is most nonlinear; `docs/integrity.md` §3), and half the CUSUM's
    /// reference k = 1 of the same table.
    pub const DEFAULT_MODEL_ERROR: f64 = 0.5;

    /// The configuration that gives `alarms_per_hour` false alarms of one RSU when it
    /// receives `samples_per_hour` independent samples, with blocks of `block_samples`:
    /// each block's false-alarm probability is `alarms_per_hour · block_samples /
    /// samples_per_hour`.
    ///
    /// # Errors
    /// [`Error::Model`] naming the parameter for a non-positive or non-finite rate, a
    /// block of fewer than 3 samples (3 parameters), or a block probability not below 1.
    ///
    /// # Example
    /// ```
    /// let c = cv2x_integrity::SignatureConfig::for_false_alarm_rate(100, 36_000.0, 1e-3)?;
    /// // 360 blocks per RSU-hour, each at 1e-3 / 360.
    /// assert!((c.block_false_alarm - 1e-3 / 360.0).abs() < 1e-15);
    /// # Ok::<(), cv2x_integrity::Error>(())
    /// ```
    pub fn for_false_alarm_rate(block_samples: usize, samples_per_hour: f64, alarms_per_hour: f64) -> Result<Self> {
        cv2x_rss_model::param::at_least("block_samples", block_samples, 3)?;
        cv2x_rss_model::param::positive("samples_per_hour", samples_per_hour)?;
        cv2x_rss_model::param::positive("alarms_per_hour", alarms_per_hour)?;
        let p = alarms_per_hour * block_samples as f64 / samples_per_hour;
        let config = SignatureConfig { block_samples, block_false_alarm: p, model_error: Self::DEFAULT_MODEL_ERROR };
        config.validate()?;
        Ok(config)
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// As [`SignatureConfig::for_false_alarm_rate`].
    pub fn validate(&self) -> Result<()> {
        cv2x_rss_model::param::at_least("block_samples", self.block_samples, 3)?;
        crate::error::probability("block_false_alarm", self.block_false_alarm)?;
        cv2x_rss_model::param::non_negative("model_error", self.model_error)?;
        Ok(())
    }

    /// The threshold of T for a block of `samples` whose information A has `rank` (1 to
    /// 3): $(\sqrt{n}\,\varepsilon + \sqrt{\chi^2_{\mathrm{rank}}(p)})^2$ (module docs).
    ///
    /// # Errors
    /// [`Error::Model`] for a rank of 0.
    pub fn threshold(&self, rank: usize, samples: u64) -> Result<f64> {
        let root = (samples as f64).sqrt() * self.model_error + chi2_quantile(rank, self.block_false_alarm)?.sqrt();
        Ok(root * root)
    }
}

/// The estimate of an RSU's fault from a set of samples: β̂ = A⁺B and its covariance A⁺.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEstimate {
    /// The power bias b̂ (dB; + : readings stronger than the model).
    pub bias_db: f64,
    /// The displacement δ̂ (m): the RSU stands at surveyed + δ̂.
    pub displacement_m: Vector2<f64>,
    /// The covariance of (b̂, δ̂x, δ̂y), A⁺ (dB², dB·m, m²); directions A does not see
    /// have zero variance here and zero estimate (see `rank`).
    pub covariance: Matrix3<f64>,
    /// The test statistic T = BᵀA⁺B (χ² of `rank` degrees of freedom fault-free).
    pub statistic: f64,
    /// The rank of A (the parameters the samples determine).
    pub rank: usize,
    /// The samples behind it.
    pub samples: u64,
}

/// One RSU's state in the [`SignatureMonitor`] and, once suspected, the evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignatureHealth {
    /// The RSU.
    pub rsu: RsuId,
    /// Samples seen.
    pub samples: u64,
    /// Blocks tested (complete blocks).
    pub blocks: u64,
    /// Blocks whose test alarmed.
    pub alarmed_blocks: u64,
    /// The end time of the first alarming block (the time of its last sample, s).
    pub alarm_s: Option<f64>,
    /// The onset estimate: the time of the first sample of the first alarming block (s).
    pub since_s: Option<f64>,
    /// The estimate of the first alarming block.
    pub at_alarm: Option<FaultEstimate>,
    /// The estimate over every sample seen (evidence, not the test: its T grows with
    /// the samples whatever the threshold).
    pub overall: Option<FaultEstimate>,
    /// The largest block statistic's ratio to its threshold so far (> 1: alarmed).
    pub worst_block_ratio: f64,
}

impl SignatureHealth {
    /// The RSU has alarmed.
    pub fn suspected(&self) -> bool {
        self.alarm_s.is_some()
    }
}

/// Sufficient statistics of a set of samples: B = Σ w z, A = Σ w wᵀ.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sums {
    b: Vector3<f64>,
    a: Matrix3<f64>,
    n: u64,
    first_s: f64,
}

impl Sums {
    fn new(first_s: f64) -> Self {
        Sums { b: Vector3::zeros(), a: Matrix3::zeros(), n: 0, first_s }
    }

    fn add(&mut self, z: f64, w: &Vector3<f64>) {
        self.b += w * z;
        self.a += w * w.transpose();
        self.n += 1;
    }

    /// β̂ = A⁺B over A's eigenvalues above a relative floor, T = BᵀA⁺B; `None` when A
    /// is zero.
    fn estimate(&self) -> Option<FaultEstimate> {
        let eig = SymmetricEigen::new(0.5 * (self.a + self.a.transpose()));
        let top = eig.eigenvalues.max();
        if !(top.is_finite() && top > 0.0) {
            return None;
        }
        // Relative floor: directions with 1e-10 of the strongest's information are not
        // determined by the samples (double precision leaves ~1e-16 of noise in them).
        let floor = 1e-10 * top;
        let mut pinv = Matrix3::zeros();
        let mut rank = 0;
        for (k, &l) in eig.eigenvalues.iter().enumerate() {
            if l > floor {
                let v = eig.eigenvectors.column(k);
                pinv += v * v.transpose() / l;
                rank += 1;
            }
        }
        let beta = pinv * self.b;
        Some(FaultEstimate {
            bias_db: beta[0],
            displacement_m: Vector2::new(beta[1], beta[2]),
            covariance: pinv,
            statistic: self.b.dot(&beta).max(0.0),
            rank,
            samples: self.n,
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    block: Sums,
    total: Sums,
    blocks: u64,
    alarmed_blocks: u64,
    alarm: Option<(f64, f64, FaultEstimate)>,
    worst_ratio: f64,
}

/// The fault-signature monitor of every RSU (module docs; deterministic: a `BTreeMap`
/// by id, no global state).
///
/// Blocks are complete at [`SignatureConfig::block_samples`], so every block test uses
/// the threshold of that n.
///
/// # Example
/// ```
/// use cv2x_integrity::{SignatureConfig, SignatureMonitor};
/// use cv2x_rss_model::RsuId;
///
/// let mut m = SignatureMonitor::new(SignatureConfig::for_false_alarm_rate(4, 3600.0, 1e-3)?)?;
/// // Four samples whose z follow the signature's displacement column: β̂ recovers δ.
/// let (delta_x, rsu) = (2.0, RsuId::from(7));
/// for (k, w) in [[0.5, 0.3, 0.0], [0.5, -0.3, 0.1], [0.4, 0.2, -0.2], [0.5, -0.1, 0.3]].iter().enumerate() {
///     m.observe(k as f64, rsu, w[1] * delta_x, *w)?;
/// }
/// let e = m.health(rsu).unwrap().overall.unwrap();
/// assert!((e.displacement_m.x - delta_x).abs() < 1e-9 && e.bias_db.abs() < 1e-9);
/// # Ok::<(), cv2x_integrity::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct SignatureMonitor {
    config: SignatureConfig,
    thresholds: [f64; 3],
    states: BTreeMap<RsuId, State>,
}

impl SignatureMonitor {
    /// A monitor with no RSU seen yet.
    ///
    /// # Errors
    /// As [`SignatureConfig::validate`].
    pub fn new(config: SignatureConfig) -> Result<Self> {
        config.validate()?;
        let n = config.block_samples as u64;
        let thresholds = [config.threshold(1, n)?, config.threshold(2, n)?, config.threshold(3, n)?];
        Ok(SignatureMonitor { config, thresholds, states: BTreeMap::new() })
    }

    /// The settings.
    pub fn config(&self) -> &SignatureConfig {
        &self.config
    }

    /// The block threshold at rank 3 (the usual one; ranks 1 and 2 use their own χ²).
    pub fn threshold(&self) -> f64 {
        self.thresholds[2]
    }

    /// Feeds one sample of `rsu`: its normalised residual `z` (corrected and clipped as
    /// [`crate::MonitorGate::signature_samples`] gives it) and the reading's fault
    /// signature `signature` ([`crate::MlFix::fault_signatures`]). Samples may come in
    /// any order; the times are recorded, not checked. Returns the RSU's health when
    /// this sample completes the first alarming block.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite time, residual or signature.
    pub fn observe(&mut self, time_s: f64, rsu: RsuId, z: f64, signature: [f64; 3]) -> Result<Option<SignatureHealth>> {
        if !time_s.is_finite() {
            return Err(Error::NonFinite { what: "time" });
        }
        if !z.is_finite() {
            return Err(Error::NonFinite { what: "residual" });
        }
        if !signature.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite { what: "fault signature" });
        }
        let w = Vector3::from(signature);
        let s = self.states.entry(rsu).or_insert(State {
            block: Sums::new(time_s),
            total: Sums::new(time_s),
            blocks: 0,
            alarmed_blocks: 0,
            alarm: None,
            worst_ratio: 0.0,
        });
        if s.block.n == 0 {
            s.block.first_s = time_s;
        }
        s.block.add(z, &w);
        s.total.add(z, &w);
        if s.block.n < self.config.block_samples as u64 {
            return Ok(None);
        }
        let estimate = s.block.estimate();
        let since = s.block.first_s;
        s.block = Sums::new(time_s);
        s.blocks += 1;
        let Some(e) = estimate else { return Ok(None) };
        let ratio = e.statistic / self.thresholds[e.rank - 1];
        s.worst_ratio = s.worst_ratio.max(ratio);
        if ratio <= 1.0 {
            return Ok(None);
        }
        s.alarmed_blocks += 1;
        if s.alarm.is_some() {
            return Ok(None);
        }
        s.alarm = Some((time_s, since, e));
        Ok(Some(health(rsu, s)))
    }

    /// The health of one RSU (`None` if never seen).
    pub fn health(&self, rsu: RsuId) -> Option<SignatureHealth> {
        self.states.get(&rsu).map(|s| health(rsu, s))
    }

    /// The health report: every RSU seen, by id.
    pub fn report(&self) -> Vec<SignatureHealth> {
        self.states.iter().map(|(&r, s)| health(r, s)).collect()
    }
}

fn health(rsu: RsuId, s: &State) -> SignatureHealth {
    SignatureHealth {
        rsu,
        samples: s.total.n,
        blocks: s.blocks,
        alarmed_blocks: s.alarmed_blocks,
        alarm_s: s.alarm.map(|a| a.0),
        since_s: s.alarm.map(|a| a.1),
        at_alarm: s.alarm.map(|a| a.2),
        overall: s.total.estimate(),
        worst_block_ratio: s.worst_ratio,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn config(block: usize, p: f64, eps: f64) -> SignatureConfig {
        SignatureConfig { block_samples: block, block_false_alarm: p, model_error: eps }
    }

    fn signature(rng: &mut ChaCha8Rng) -> [f64; 3] {
        // A bias column and a displacement column of varying bearing, like a pass.
        let bearing: f64 = rng.random::<f64>() * std::f64::consts::TAU;
        let scale = 0.1 + 0.4 * rng.random::<f64>();
        [0.4, scale * bearing.cos(), scale * bearing.sin()]
    }

    /// Fault-free N(0, 1) samples: the block test alarms at its stated probability.
    /// 20 000 blocks of 30 samples at p = 0.01: 200 alarms expected, σ ≈ 14; the band is
    /// ±5σ. T's mean is the rank, 3.
    #[test]
    fn clean_blocks_alarm_at_the_stated_probability() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (blocks, n) = (20_000_u64, 30);
        let mut m = SignatureMonitor::new(config(n, 0.01, 0.0)).unwrap();
        let rsus = 200_u32;
        let mut t_sum = 0.0;
        for k in 0..blocks * n as u64 {
            let rsu = RsuId::from((k % u64::from(rsus)) as u32);
            let z: f64 = StandardNormal.sample(&mut rng);
            m.observe(k as f64, rsu, z, signature(&mut rng)).unwrap();
        }
        let report = m.report();
        let tested: u64 = report.iter().map(|h| h.blocks).sum();
        let alarms: u64 = report.iter().map(|h| h.alarmed_blocks).sum();
        assert_eq!(tested, blocks);
        assert!((130..=270).contains(&alarms), "{alarms} alarms in {tested} blocks");
        for h in &report {
            t_sum += h.overall.unwrap().statistic;
        }
        // Each RSU's overall T over 3000 clean samples is χ²₃ too: mean 3 over 200 RSUs
        // (σ of the mean 0.17).
        let mean_t = t_sum / f64::from(rsus);
        assert!((mean_t - 3.0).abs() < 0.7, "mean T {mean_t}");
    }

    /// A fault z = wᵀβ + e is found and estimated: β̂ within 4 standard errors, and the
    /// first block alarms.
    #[test]
    fn a_displacement_and_a_bias_are_estimated_within_their_standard_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let beta = [1.5, 12.0, -4.0];
        let mut m = SignatureMonitor::new(config(100, 1e-6, 0.5)).unwrap();
        let rsu = RsuId::from(3);
        let mut first = None;
        for k in 0..400 {
            let w = signature(&mut rng);
            let e: f64 = StandardNormal.sample(&mut rng);
            let z = w[0] * beta[0] + w[1] * beta[1] + w[2] * beta[2] + e;
            if let Some(h) = m.observe(f64::from(k) * 0.1, rsu, z, w).unwrap() {
                first.get_or_insert(h);
            }
        }
        let first = first.expect("the fault alarms");
        assert_eq!(first.blocks, 1, "the first block alarms");
        assert_eq!(first.since_s, Some(0.0));
        let e = m.health(rsu).unwrap().overall.unwrap();
        assert_eq!(e.rank, 3);
        let got = [e.bias_db, e.displacement_m.x, e.displacement_m.y];
        for k in 0..3 {
            let se = e.covariance[(k, k)].sqrt();
            assert!((got[k] - beta[k]).abs() < 4.0 * se, "β{k}: {} vs {} (se {se})", got[k], beta[k]);
        }
    }

    /// Signatures that all point one way (one place, one bearing) determine one
    /// combination only: rank 1, and the χ²₁ threshold is used.
    #[test]
    fn collinear_signatures_are_tested_at_their_rank() {
        let c = config(10, 1e-3, 0.0);
        let mut m = SignatureMonitor::new(c).unwrap();
        let rsu = RsuId::from(0);
        let w = [0.5, 0.2, -0.1];
        // z = 1.2 for every sample: T = (Σ w z)ᵀ A⁺ (Σ w z) = n z² = 14.4 > χ²₁(1e-3) = 10.83,
        // below the rank-3 threshold 16.27: only a rank-1 test alarms.
        let mut alarm = None;
        for k in 0..10 {
            alarm = alarm.or(m.observe(f64::from(k), rsu, 1.2, w).unwrap());
        }
        let h = alarm.expect("rank-1 block alarms");
        let e = h.at_alarm.unwrap();
        assert_eq!(e.rank, 1);
        assert!((e.statistic - 14.4).abs() < 1e-9, "{}", e.statistic);
        assert!(c.threshold(1, 10).unwrap() < 14.4 && 14.4 < c.threshold(3, 10).unwrap());
    }

    /// The allowance's guarantee: samples with an in-control mean of projected RMS ε
    /// (the worst case: all of it along the signatures) alarm no more often than p with
    /// the allowance, and far more often without it.
    #[test]
    fn the_model_error_allowance_covers_a_mean_of_its_size() {
        let (n, p, eps) = (50_usize, 0.01, 0.3);
        let run = |allow: f64| {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let mut m = SignatureMonitor::new(config(n, p, allow)).unwrap();
            for k in 0..4000 * n as u64 {
                let rsu = RsuId::from((k % 40) as u32);
                let w = signature(&mut rng);
                // A mean of ±ε per sample (RMS ε), its sign that of Σw: mostly within
                // the span of the signatures, where the test sees it.
                let e: f64 = StandardNormal.sample(&mut rng);
                let z = eps * (w[0] + w[1] + w[2]).signum() + e;
                m.observe(k as f64, rsu, z, w).unwrap();
            }
            m.report().iter().map(|h| h.alarmed_blocks).sum::<u64>()
        };
        // 4000 blocks at p = 0.01: at most 40 expected with the allowance.
        let with = run(eps);
        let without = run(0.0);
        assert!(with <= 40 + 20, "{with} alarms with the allowance");
        assert!(without > 10 * 40, "{without} alarms without it");
    }

    #[test]
    fn bad_settings_and_inputs_are_refused_by_name() {
        let e = SignatureConfig::for_false_alarm_rate(2, 3600.0, 1e-3).unwrap_err();
        assert!(e.to_string().contains("block_samples"), "{e}");
        let e = SignatureConfig::for_false_alarm_rate(100, 0.0, 1e-3).unwrap_err();
        assert!(e.to_string().contains("samples_per_hour"), "{e}");
        // 100 samples per block, 50 samples per hour: a block probability above 1.
        let e = SignatureConfig::for_false_alarm_rate(100, 50.0, 1.0).unwrap_err();
        assert!(e.to_string().contains("block_false_alarm"), "{e}");
        let e = SignatureMonitor::new(config(10, 1e-3, -0.1)).unwrap_err();
        assert!(e.to_string().contains("model_error"), "{e}");
        let mut m = SignatureMonitor::new(config(10, 1e-3, 0.0)).unwrap();
        let r = RsuId::from(1);
        assert!(matches!(m.observe(f64::NAN, r, 0.0, [1.0; 3]), Err(Error::NonFinite { what: "time" })));
        assert!(matches!(m.observe(0.0, r, f64::INFINITY, [1.0; 3]), Err(Error::NonFinite { what: "residual" })));
        assert!(matches!(
            m.observe(0.0, r, 0.0, [1.0, f64::NAN, 0.0]),
            Err(Error::NonFinite { what: "fault signature" })
        ));
        // Nothing was recorded by the refused samples.
        assert!(m.health(r).is_none());
    }
}
