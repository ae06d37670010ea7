//! GRNN-UKF: a generalized regression neural network (Nadaraya–Watson kernel regression)
//! maps RSS to distance, LLS turns the distances into a fix, and the UKF with the CVLC
//! model filters the fixes (Jondhale & Deshpande 2018).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, PositionEstimator};
use cv2x_ukf_track::{Filtered, TrackerConfig};

use crate::calibration::RangeCalibration;
use crate::error::{Error, Result, positive};
use crate::geometry::Ranging;
use crate::lls::{Lls, LlsConfig};

/// Configuration of [`Grnn`]: the bandwidth grid searched by leave-one-out
/// cross-validation.
#[derive(Debug, Clone, PartialEq)]
pub struct GrnnConfig {
    /// Candidate kernel bandwidths (dB), tried in order; the one with the smallest
    /// leave-one-out RMSE wins, ties going to the earlier. Default
    /// `[0.25, 0.5, 0.75, 1, 1.5, 2, 3, 4, 6, 8]` dB: from a quarter of a dB (finer than
    /// any RSSI quantisation worth modelling) to four times the σ = 2 dB of Table II.
    pub bandwidths_db: Vec<f64>,
    /// Up to this many calibration pairs the fit is exact (pairs of equal RSSI, which
    /// carry identical kernel weights, are merged); with more, the pairs are binned by
    /// RSSI for each bandwidth h, in bins [`BIN_FRACTION`]·h wide, each bin standing for
    /// its pairs at their mean RSSI with their count and mean distance (the binned
    /// kernel estimator of Fan & Marron 1994), so the fit costs O(n log n) plus
    /// O(bins · 9h/(h/20)) per bandwidth instead of O(n²). Default 4096 (the simulator's
    /// calibrations have 500 pairs; 4096 exact pairs fit in well under a second).
    pub max_exact_pairs: usize,
}

/// The width of a bin of a binned fit, as a fraction of the bandwidth (1/20): a pair
/// moves by at most h/20 within its bin (h/40 from the bin mean on average), which
/// changes its kernel exponent `(P − Pₖ)²/2h²` by at most `|P − Pₖ|/(20h)` — 5 % of the
/// weight of a pair one bandwidth away.
pub const BIN_FRACTION: f64 = 1.0 / 20.0;

impl Default for GrnnConfig {
    fn default() -> Self {
        GrnnConfig { bandwidths_db: vec![0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0], max_exact_pairs: 4096 }
    }
}

/// The GRNN regressor RSS → distance: Nadaraya–Watson kernel regression with a Gaussian
/// kernel,
///
/// $$\hat d(P) = \frac{\sum_k d_k\,\exp\!\big(-(P-P_k)^2/(2h^2)\big)}{\sum_k \exp\!\big(-(P-P_k)^2/(2h^2)\big)},$$
///
/// over the calibration pairs (Pₖ, dₖ), the bandwidth h chosen from
/// [`GrnnConfig::bandwidths_db`] by leave-one-out cross-validation (the RMSE, in metres,
/// of each dₖ predicted from the other pairs).
///
/// The prediction is a weighted mean of calibration distances, so it never leaves
/// [min dₖ, max dₖ]: a GRNN cannot extrapolate, and an RSSI outside the calibrated range
/// maps to the distance of the nearest calibrated RSSI. Weights are computed relative to
/// the nearest calibration RSSI (log-sum-exp shift), so far queries cannot underflow to
/// 0/0; pairs whose relative weight is below e⁻⁴⁰ are skipped (sorted by RSSI, the sum
/// walks outward from the query and stops there).
///
/// # Units
/// RSSI and bandwidth in dB(m), distances in metres.
///
/// # Examples
/// ```
/// use cv2x_baselines::{CalibrationPair, Grnn, GrnnConfig, RangeCalibration};
/// let pairs = (1..=100).map(|k| {
///     let d = f64::from(k);
///     CalibrationPair { rssi_dbm: -40.0 - 30.0 * d.log10(), distance_m: d }
/// });
/// let grnn = Grnn::fit(&RangeCalibration::new(pairs.collect())?, &GrnnConfig::default())?;
/// assert!((grnn.predict(-70.0) - 10.0).abs() < 1.0);
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Grnn {
    /// The RSSI of each bin (its pairs' mean), ascending.
    rssi: Vec<f64>,
    /// The mean distance of each bin's pairs.
    distance: Vec<f64>,
    /// The number of pairs of each bin.
    count: Vec<f64>,
    /// The sum of the squared distances of each bin's pairs (for the leave-one-out error).
    distance_sq: Vec<f64>,
    bandwidth_db: f64,
    cv_rmse_m: f64,
}

/// Relative kernel weights below e^(−`CUTOFF`) are skipped.
const CUTOFF: f64 = 40.0;

impl Grnn {
    /// Fits the regressor: sorts the pairs and picks the bandwidth by leave-one-out
    /// cross-validation.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`bandwidths_db`) for an empty grid or a bandwidth that is
    /// not finite and > 0.
    pub fn fit(calibration: &RangeCalibration, config: &GrnnConfig) -> Result<Self> {
        if config.bandwidths_db.is_empty() {
            return Err(crate::error::invalid_text("bandwidths_db", "[]", "the grid is empty"));
        }
        for h in &config.bandwidths_db {
            positive("bandwidths_db", *h)?;
        }
        let mut pairs: Vec<(f64, f64)> = calibration.pairs().iter().map(|p| (p.rssi_dbm, p.distance_m)).collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let binned = pairs.len() > config.max_exact_pairs;
        let bins_for =
            |h: f64| if binned { Grnn::bins(&pairs, Some(h * BIN_FRACTION), h) } else { Grnn::bins(&pairs, None, h) };
        let mut best: Option<Grnn> = None;
        for &h in &config.bandwidths_db {
            let mut g = bins_for(h);
            g.cv_rmse_m = g.loo_rmse();
            if best
                .as_ref()
                .is_none_or(|b| g.cv_rmse_m < b.cv_rmse_m || (b.cv_rmse_m.is_nan() && !g.cv_rmse_m.is_nan()))
            {
                best = Some(g);
            }
        }
        // The grid is not empty, so `best` is set; an all-NaN score keeps the first.
        Ok(best.unwrap_or_else(|| bins_for(config.bandwidths_db[0])))
    }

    /// The sorted `pairs` grouped into bins: of equal RSSI (`width` `None`, exact), or
    /// of RSSI within `width` dB windows from the smallest RSSI.
    fn bins(pairs: &[(f64, f64)], width: Option<f64>, bandwidth_db: f64) -> Grnn {
        let mut g = Grnn {
            rssi: Vec::new(),
            distance: Vec::new(),
            count: Vec::new(),
            distance_sq: Vec::new(),
            bandwidth_db,
            cv_rmse_m: f64::INFINITY,
        };
        let lo = pairs.first().map_or(0.0, |p| p.0);
        let key = |p: f64| width.map_or(p, |w| ((p - lo) / w).floor());
        let mut i = 0;
        while i < pairs.len() {
            let k = key(pairs[i].0);
            let (mut n, mut sp, mut sd, mut sd2) = (0.0, 0.0, 0.0, 0.0);
            while i < pairs.len() && key(pairs[i].0).total_cmp(&k).is_eq() {
                let (p, d) = pairs[i];
                n += 1.0;
                sp += p;
                sd += d;
                sd2 += d * d;
                i += 1;
            }
            g.rssi.push(sp / n);
            g.distance.push(sd / n);
            g.count.push(n);
            g.distance_sq.push(sd2);
        }
        g
    }

    /// The chosen bandwidth h (dB).
    pub fn bandwidth_db(&self) -> f64 {
        self.bandwidth_db
    }

    /// The leave-one-out RMSE at the chosen bandwidth (m).
    pub fn cv_rmse_m(&self) -> f64 {
        self.cv_rmse_m
    }

    /// The distance (m) the regression assigns to `rssi_dbm` (a finite input gives a
    /// finite, positive output).
    pub fn predict(&self, rssi_dbm: f64) -> f64 {
        self.kernel_mean(rssi_dbm, None)
    }

    /// The leave-one-out RMSE over every pair: a pair of a bin with others is predicted
    /// at the bin's RSSI from the kernel sums minus its own unit weight, a lone pair
    /// from the other bins.
    fn loo_rmse(&self) -> f64 {
        let (mut se, mut n) = (0.0, 0.0);
        for b in 0..self.rssi.len() {
            let c = self.count[b];
            if c > 1.0 {
                // Each pair k of the bin: (N − d_k)/(D − 1) with N, D the sums at the
                // bin's RSSI (its own weight is 1); the squared errors summed over the
                // bin from Σd and Σd².
                let (num, den) = self.kernel_sums(self.rssi[b], None);
                let (a, e) = (num / (den - 1.0), 1.0 / (den - 1.0));
                let sd = self.distance[b] * c;
                let f = 1.0 + e;
                se += c * a * a - 2.0 * a * f * sd + f * f * self.distance_sq[b];
            } else {
                let e = self.kernel_mean(self.rssi[b], Some(b)) - self.distance[b];
                se += e * e;
            }
            n += c;
        }
        (se.max(0.0) / n).sqrt()
    }

    /// The Nadaraya–Watson mean at `q`, leaving out bin `skip`.
    fn kernel_mean(&self, q: f64, skip: Option<usize>) -> f64 {
        let (num, den) = self.kernel_sums(q, skip);
        // den ≥ 1 (the nearest bin has weight ≥ 1) whenever another pair exists, which
        // the calibration's minimum of 2 pairs guarantees.
        if den > 0.0 { num / den } else { f64::NAN }
    }

    /// The kernel sums Σ cᵢ dᵢ wᵢ and Σ cᵢ wᵢ at `q` (weights relative to the nearest
    /// bin), leaving out bin `skip`.
    fn kernel_sums(&self, q: f64, skip: Option<usize>) -> (f64, f64) {
        let n = self.rssi.len();
        let inv2h2 = 0.5 / (self.bandwidth_db * self.bandwidth_db);
        let start = self.rssi.partition_point(|p| *p < q);
        // Two cursors walk outward from the query, always taking the closer pair, so the
        // first pair taken is the nearest and the walk can stop once weights are negligible.
        let (mut left, mut right) = (start.checked_sub(1), (start < n).then_some(start));
        let mut nearest_u2: Option<f64> = None;
        let (mut num, mut den) = (0.0, 0.0);
        loop {
            let skip_if = |i: Option<usize>| i.filter(|i| Some(*i) != skip);
            if left.is_some() && skip_if(left).is_none() {
                left = left.and_then(|i| i.checked_sub(1));
                continue;
            }
            if right.is_some() && skip_if(right).is_none() {
                right = right.map(|i| i + 1).filter(|i| *i < n);
                continue;
            }
            let dl = left.map(|i| q - self.rssi[i]);
            let dr = right.map(|i| self.rssi[i] - q);
            let (i, delta) = match (dl, dr) {
                (Some(a), Some(b)) if a <= b => (left.unwrap_or(0), a),
                (Some(a), None) => (left.unwrap_or(0), a),
                (_, Some(b)) => (right.unwrap_or(0), b),
                (None, None) => break,
            };
            let u2 = delta * delta * inv2h2;
            if nearest_u2.is_none() && u2.is_infinite() {
                // So far from every pair that the squared distance overflows: the limit
                // of the kernel mean is the nearest pair's distance.
                return (self.distance[i], 1.0);
            }
            let base = *nearest_u2.get_or_insert(u2);
            if u2 - base > CUTOFF {
                break;
            }
            let w = (base - u2).exp() * self.count[i];
            num += w * self.distance[i];
            den += w;
            if Some(i) == left {
                left = i.checked_sub(1);
            } else {
                right = Some(i + 1).filter(|j| *j < n);
            }
        }
        (num, den)
    }
}

/// GRNN ranges followed by LLS: the per-snapshot half of GRNN-UKF (name `"GRNN-LLS"`).
///
/// Ranges d̂ᵢ = [`Grnn::predict`]`(Pᵢ)` replace Eq. 19 (the epoch's path-loss models are
/// ignored: the calibration *is* the model), then [`Lls`].
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// As [`Lls`].
///
/// # Reference
/// The regression stage of Jondhale & Deshpande 2018 (`[jondhale2018kalman]`), see
/// [`GrnnUkf`].
#[derive(Debug, Clone)]
pub struct GrnnLls {
    grnn: Grnn,
    lls: Lls,
}

impl GrnnLls {
    /// The estimator's name (not a Table III row: GRNN-UKF filters its fixes).
    pub const ID: MethodId = MethodId::GrnnLls;

    /// From a fitted regressor.
    pub fn new(grnn: Grnn, lls: LlsConfig) -> Self {
        GrnnLls { grnn, lls: Lls::new(lls) }
    }

    /// The regressor.
    pub fn grnn(&self) -> &Grnn {
        &self.grnn
    }
}

impl PositionEstimator for GrnnLls {
    type Error = Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::from_epoch(epoch, |o| self.grnn.predict(o.rssi_dbm))?;
        let position = self.lls.solve(Self::ID, &ranging)?;
        Ok(Estimate::fix(epoch.time_s, position, Self::ID))
    }
}

/// Configuration of [`GrnnUkf`].
#[derive(Debug, Clone, PartialEq)]
pub struct GrnnUkfConfig {
    /// The regressor's bandwidth grid.
    pub grnn: GrnnConfig,
    /// The LLS step.
    pub lls: LlsConfig,
    /// The UKF over the fixes (default [`TrackerConfig::cvlc`], the same filter as
    /// CV2X-LOCA's tuned preset, so the comparison isolates the coarse stage).
    pub tracker: TrackerConfig,
}

impl Default for GrnnUkfConfig {
    fn default() -> Self {
        GrnnUkfConfig { grnn: GrnnConfig::default(), lls: LlsConfig::default(), tracker: TrackerConfig::cvlc() }
    }
}

/// GRNN + LLS + UKF (Table III "GRNN-UKF"); a [`Tracker`](cv2x_rss_model::Tracker).
///
/// 1. [`Grnn`]: $\hat d_i = \sum_k d_k K_h(P_i - P_k) / \sum_k K_h(P_i - P_k)$, trained on
///    calibration pairs from a reference environment;
/// 2. [`Lls`]: $2(\phi_i-\phi_r)^T\theta = \|\phi_i\|^2-\|\phi_r\|^2-\hat d_i^2+\hat d_r^2$;
/// 3. the UKF with the CVLC model over the fixes (Eq. 22–27, `cv2x_ukf_track::Filtered`):
///    failed fixes and epochs with fewer than 3 readings are predict-only steps.
///
/// Consistent only where the test environment matches the calibration: with noise-free
/// calibration and test readings the ranges carry the kernel-smoothing bias alone. In a
/// different environment the learned relation is wrong, and cannot extrapolate outside the
/// calibrated RSSI range — the failure Table III shows in environments (iii) and (iv).
///
/// # Units
/// Metres, seconds, dBm.
///
/// # Errors
/// Construction: as [`Grnn::fit`] and an invalid tracker configuration
/// ([`Error::Track`]). Steps: [`Error::Track`] for time going backwards, non-finite time,
/// or no fix yet to start the track from (the reason is in the inner tracker's
/// `coarse_outcome`).
///
/// # Reference
/// S. R. Jondhale, R. S. Deshpande, "Kalman filtering framework-based real time target
/// tracking in wireless sensor networks using generalized regression neural networks",
/// IEEE Sensors J. 19(1), 224–233, 2018 — the paper's `[jondhale2018kalman]`; the UKF of
/// the paper's §III-E.
///
/// # Examples
/// ```
/// use cv2x_baselines::{CalibrationPair, GrnnUkf, GrnnUkfConfig, RangeCalibration};
/// use cv2x_rss_model::Tracker;
/// let pairs = (1..=50).map(|k| CalibrationPair { rssi_dbm: -40.0 - 30.0 * f64::from(k).log10(), distance_m: f64::from(k) });
/// let tracker = GrnnUkf::new(&RangeCalibration::new(pairs.collect())?, GrnnUkfConfig::default())?;
/// assert_eq!(tracker.method(), cv2x_rss_model::MethodId::GrnnUkf);
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug)]
pub struct GrnnUkf {
    inner: Filtered<GrnnLls>,
}

impl GrnnUkf {
    /// The Table III name.
    pub const ID: MethodId = MethodId::GrnnUkf;

    /// Fits the GRNN on `calibration` (or reuses the fit cached in it, see
    /// [`RangeCalibration`]) and sets up the filter.
    ///
    /// # Errors
    /// As [`Grnn::fit`]; [`Error::Track`] for an invalid tracker configuration.
    pub fn new(calibration: &RangeCalibration, config: GrnnUkfConfig) -> Result<Self> {
        let grnn = calibration.grnn(&config.grnn)?;
        Self::from_estimator(GrnnLls::new(grnn, config.lls), config.tracker)
    }

    /// From an already fitted estimator (fit once, track many vehicles).
    ///
    /// # Errors
    /// [`Error::Track`] for an invalid tracker configuration.
    pub fn from_estimator(estimator: GrnnLls, tracker: TrackerConfig) -> Result<Self> {
        Ok(GrnnUkf { inner: Filtered::new(estimator, tracker, Self::ID)? })
    }

    /// The filtering tracker (its `coarse_outcome` holds the GRNN-LLS fix of the last step).
    pub fn filtered(&self) -> &Filtered<GrnnLls> {
        &self.inner
    }
}

tracker_via_filtered!(GrnnUkf);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::CalibrationPair;
    use crate::test_support::{model, noise_free_epoch, rng};
    use cv2x_rss_model::Position;
    use rand_distr::{Distribution, Normal};

    fn exact_calibration(gamma: f64) -> RangeCalibration {
        let m = model(gamma);
        let pairs = (0..400).map(|k| {
            let d = 1.0 + 0.5 * f64::from(k);
            CalibrationPair { rssi_dbm: m.mean_rssi_dbm(d), distance_m: d }
        });
        RangeCalibration::new(pairs.collect()).unwrap()
    }

    #[test]
    fn a_hand_worked_two_point_regression() {
        // Pairs (−60, 10) and (−70, 20) with h = 5 dB: at −62 the weights are
        // e^{−4/50} and e^{−64/50}, so d̂ = (10 e^{−0.08} + 20 e^{−1.28}) / (e^{−0.08} + e^{−1.28}).
        let cal = RangeCalibration::new(vec![
            CalibrationPair { rssi_dbm: -60.0, distance_m: 10.0 },
            CalibrationPair { rssi_dbm: -70.0, distance_m: 20.0 },
        ])
        .unwrap();
        let g = Grnn::fit(&cal, &GrnnConfig { bandwidths_db: vec![5.0], ..GrnnConfig::default() }).unwrap();
        let (a, b) = ((-0.08f64).exp(), (-1.28f64).exp());
        assert!((g.predict(-62.0) - (10.0 * a + 20.0 * b) / (a + b)).abs() < 1e-12);
        // Far outside the calibrated range it saturates at the nearest pair's distance,
        // even where the squared RSSI difference overflows.
        assert!((g.predict(-300.0) - 20.0).abs() < 1e-12);
        assert!((g.predict(100.0) - 10.0).abs() < 1e-12);
        assert!((g.predict(1e300) - 10.0).abs() < 1e-12);
        assert!((g.predict(-1e300) - 20.0).abs() < 1e-12);
    }

    /// Leave-one-out RMSE by the plain O(n²) formula, without the cutoff or the sorting.
    fn brute_force_loo(pairs: &[CalibrationPair], h: f64) -> f64 {
        let mut se = 0.0;
        for (k, pk) in pairs.iter().enumerate() {
            let (mut num, mut den) = (0.0, 0.0);
            for (j, pj) in pairs.iter().enumerate() {
                if j != k {
                    let w = (-(pk.rssi_dbm - pj.rssi_dbm).powi(2) / (2.0 * h * h)).exp();
                    num += w * pj.distance_m;
                    den += w;
                }
            }
            se += (num / den - pk.distance_m).powi(2);
        }
        (se / pairs.len() as f64).sqrt()
    }

    #[test]
    fn cross_validation_picks_the_grid_minimum_of_an_independent_loo() {
        // Noise-free calibration: the smallest bandwidth interpolates best.
        let g = Grnn::fit(&exact_calibration(3.0), &GrnnConfig::default()).unwrap();
        assert!((g.bandwidth_db() - 0.25).abs() < 1e-12);
        // Noisy calibration (σ = 2 dB): the chosen h minimises a brute-force LOO RMSE over
        // the grid, and the reported CV error is that minimum (the pairs the fit skips have
        // relative weights below e^−40, invisible at this tolerance).
        let m = model(3.0);
        let noise = Normal::new(0.0, 2.0).unwrap();
        let mut r = rng(4);
        let pairs: Vec<CalibrationPair> = (0..150)
            .map(|k| {
                let d = 1.0 + 0.7 * f64::from(k);
                CalibrationPair { rssi_dbm: m.mean_rssi_dbm(d) + noise.sample(&mut r), distance_m: d }
            })
            .collect();
        let config = GrnnConfig::default();
        let g = Grnn::fit(&RangeCalibration::new(pairs.clone()).unwrap(), &config).unwrap();
        let scores: Vec<f64> = config.bandwidths_db.iter().map(|h| brute_force_loo(&pairs, *h)).collect();
        let best = scores.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((g.cv_rmse_m() - best).abs() <= 1e-9 * best, "{} vs {best}", g.cv_rmse_m());
        let i = config.bandwidths_db.iter().position(|h| (h - g.bandwidth_db()).abs() < 1e-12).unwrap();
        assert!((scores[i] - best).abs() <= 1e-9 * best);
        // And the noisy fit smooths: its chosen h is not the interpolating 0.25 dB.
        assert!(g.bandwidth_db() > 0.25, "h = {}", g.bandwidth_db());
    }

    #[test]
    fn matched_noise_free_calibration_nearly_recovers_the_position() {
        let est =
            GrnnLls::new(Grnn::fit(&exact_calibration(3.0), &GrnnConfig::default()).unwrap(), LlsConfig::default());
        let truth = Position::new(27.0, 6.0);
        let fix = est.estimate(&noise_free_epoch(&[(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)], truth, 3.0)).unwrap();
        // Calibration every 0.5 m with h = 0.25 dB: the ranges are off by centimetres.
        assert!(nalgebra::distance(&fix.position, &truth) < 0.3, "{}", fix.position);
    }

    #[test]
    fn a_mismatched_environment_breaks_it() {
        // Calibrated at γ = 2.5, used at γ = 4: every range is badly wrong (the paper's
        // environments (iii)–(iv)); the error must be far above the matched case.
        let est =
            GrnnLls::new(Grnn::fit(&exact_calibration(2.5), &GrnnConfig::default()).unwrap(), LlsConfig::default());
        let truth = Position::new(27.0, 6.0);
        let fix = est.estimate(&noise_free_epoch(&[(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)], truth, 4.0)).unwrap();
        assert!(nalgebra::distance(&fix.position, &truth) > 5.0, "{}", fix.position);
    }

    #[test]
    fn trackers_built_from_one_calibration_share_its_fit_per_configuration() {
        // Noisy pairs, so that bandwidths differ in their leave-one-out error.
        let m = model(3.0);
        let noise = Normal::new(0.0, 2.0).unwrap();
        let mut r = rng(6);
        let pairs = (0..120).map(|k| {
            let d = 1.0 + 0.8 * f64::from(k);
            CalibrationPair { rssi_dbm: m.mean_rssi_dbm(d) + noise.sample(&mut r), distance_m: d }
        });
        let cal = RangeCalibration::new(pairs.collect()).unwrap();
        let fresh = Grnn::fit(&cal, &GrnnConfig::default()).unwrap();
        assert!(cal.cached_grnn().is_none());
        // The first build caches the default fit; a second build gets the same regressor.
        for _ in 0..2 {
            let t = GrnnUkf::new(&cal, GrnnUkfConfig::default()).unwrap();
            assert_eq!(t.filtered().estimator().grnn(), &fresh);
        }
        // Another configuration is fitted for itself, not served the cached fit.
        let one = GrnnConfig { bandwidths_db: vec![8.0], ..GrnnConfig::default() };
        let t = GrnnUkf::new(&cal, GrnnUkfConfig { grnn: one.clone(), ..GrnnUkfConfig::default() }).unwrap();
        assert_eq!(t.filtered().estimator().grnn(), &Grnn::fit(&cal, &one).unwrap());
        assert!((t.filtered().estimator().grnn().bandwidth_db() - 8.0).abs() < 1e-12);
        assert!((fresh.bandwidth_db() - 8.0).abs() > 1e-12, "the default grid must pick another h here");
        // The cache still holds the first (default) fit.
        assert_eq!(cal.cached_grnn(), Some(&(GrnnConfig::default(), fresh.clone())));
        // Equality of calibrations ignores the cache.
        assert_eq!(cal, RangeCalibration::new(cal.pairs().to_vec()).unwrap());
    }

    #[test]
    fn a_large_calibration_is_fitted_in_sub_quadratic_time_close_to_the_exact_fit() {
        let m = model(3.0);
        let noise = Normal::new(0.0, 2.0).unwrap();
        let mut r = rng(21);
        let mut pair = |k: u32, n: u32| {
            let d = 1.0 + 99.0 * f64::from(k) / f64::from(n);
            CalibrationPair {
                rssi_dbm: (100.0 * (m.mean_rssi_dbm(d) + noise.sample(&mut r))).round() / 100.0,
                distance_m: d,
            }
        };
        // 8,000 pairs: the binned fit (above max_exact_pairs) against the exact one.
        let cal = RangeCalibration::new((0..8000).map(|k| pair(k, 8000)).collect()).unwrap();
        let exact = Grnn::fit(&cal, &GrnnConfig { max_exact_pairs: usize::MAX, ..GrnnConfig::default() }).unwrap();
        let binned = Grnn::fit(&cal, &GrnnConfig::default()).unwrap();
        assert!(binned.rssi.len() < exact.rssi.len(), "{} bins", binned.rssi.len());
        assert!((binned.cv_rmse_m() - exact.cv_rmse_m()).abs() < 0.02 * exact.cv_rmse_m());
        for q in [-50.0, -60.0, -70.0, -80.0, -90.0] {
            let (a, b) = (binned.predict(q), exact.predict(q));
            assert!((a - b).abs() < 0.02 * b + 0.05, "{q} dBm: {a} vs {b}");
        }
        // 200,000 pairs (which ran past 120 s quadratically): seconds even unoptimised.
        let cal = RangeCalibration::new((0..200_000).map(|k| pair(k, 200_000)).collect()).unwrap();
        let start = std::time::Instant::now();
        let big = Grnn::fit(&cal, &GrnnConfig::default()).unwrap();
        let elapsed = start.elapsed().as_secs_f64();
        assert!(elapsed < 30.0, "{elapsed} s");
        assert!(big.rssi.len() < 20_000 && (big.predict(-70.0) - 10.0).abs() < 3.0, "{}", big.predict(-70.0));
    }

    #[test]
    fn an_empty_or_invalid_grid_is_rejected() {
        let cal = exact_calibration(3.0);
        assert!(matches!(
            Grnn::fit(&cal, &GrnnConfig { bandwidths_db: vec![], ..GrnnConfig::default() }),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { .. }))
        ));
        assert!(matches!(
            Grnn::fit(&cal, &GrnnConfig { bandwidths_db: vec![1.0, -1.0], ..GrnnConfig::default() }),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { .. }))
        ));
    }
}
