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
}

impl Default for GrnnConfig {
    fn default() -> Self {
        GrnnConfig { bandwidths_db: vec![0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0] }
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
    /// Calibration RSSI, ascending.
    rssi: Vec<f64>,
    /// The matching distances.
    distance: Vec<f64>,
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
        let mut g = Grnn {
            rssi: pairs.iter().map(|p| p.0).collect(),
            distance: pairs.iter().map(|p| p.1).collect(),
            bandwidth_db: config.bandwidths_db[0],
            cv_rmse_m: f64::INFINITY,
        };
        let mut best = (f64::INFINITY, config.bandwidths_db[0]);
        for &h in &config.bandwidths_db {
            g.bandwidth_db = h;
            let rmse = g.loo_rmse();
            if rmse < best.0 {
                best = (rmse, h);
            }
        }
        g.bandwidth_db = best.1;
        g.cv_rmse_m = best.0;
        Ok(g)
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

    fn loo_rmse(&self) -> f64 {
        let n = self.rssi.len();
        let se: f64 = (0..n)
            .map(|k| {
                let e = self.kernel_mean(self.rssi[k], Some(k)) - self.distance[k];
                e * e
            })
            .sum();
        (se / n as f64).sqrt()
    }

    /// The Nadaraya–Watson mean at `q`, leaving out index `skip`.
    fn kernel_mean(&self, q: f64, skip: Option<usize>) -> f64 {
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
                return self.distance[i];
            }
            let base = *nearest_u2.get_or_insert(u2);
            if u2 - base > CUTOFF {
                break;
            }
            let w = (base - u2).exp();
            num += w * self.distance[i];
            den += w;
            if Some(i) == left {
                left = i.checked_sub(1);
            } else {
                right = Some(i + 1).filter(|j| *j < n);
            }
        }
        // den ≥ 1 (the nearest pair has weight 1) whenever another pair exists, which the
        // calibration's minimum of 2 pairs guarantees.
        if den > 0.0 { num / den } else { f64::NAN }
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
        let g = Grnn::fit(&cal, &GrnnConfig { bandwidths_db: vec![5.0] }).unwrap();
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
        let one = GrnnConfig { bandwidths_db: vec![8.0] };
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
    fn an_empty_or_invalid_grid_is_rejected() {
        let cal = exact_calibration(3.0);
        assert!(matches!(
            Grnn::fit(&cal, &GrnnConfig { bandwidths_db: vec![] }),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { .. }))
        ));
        assert!(matches!(
            Grnn::fit(&cal, &GrnnConfig { bandwidths_db: vec![1.0, -1.0] }),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { .. }))
        ));
    }
}
