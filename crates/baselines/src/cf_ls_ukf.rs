//! CF-LS-UKF: one global least-squares curve fit of (P0, γ) on calibration pairs, LS
//! trilateration with the fitted model, and the UKF with the CVLC model over the fixes
//! (Huang et al. 2020).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, LogDistance, PositionEstimator};
use cv2x_ukf_track::{Filtered, TrackerConfig};

use crate::calibration::RangeCalibration;
use crate::error::{Error, Result};
use crate::geometry::Ranging;
use crate::ls_ts::{LsTs, LsTsConfig};

/// The global curve fit: (P0, γ) of Eq. 1 by ordinary least squares on the calibration
/// pairs (d0 = 1 m),
///
/// $$\min_{P_0,\gamma}\sum_k\big(P_k - P_0 + 10\gamma\log_{10}(d_k/d_0)\big)^2,$$
///
/// a straight-line regression of Pₖ on xₖ = log10(dₖ/d0): slope b = −10γ,
/// intercept P0:
/// $b = \sum_k (x_k-\bar x)(P_k-\bar P) / \sum_k (x_k-\bar x)^2$, $P_0 = \bar P - b\bar x$.
/// The residual standard deviation (n − 2 degrees of freedom) becomes the model's σ.
///
/// # Units
/// dBm, metres.
///
/// # Examples
/// ```
/// use cv2x_baselines::{CalibrationPair, CurveFit, RangeCalibration};
/// let pairs = [1.0, 10.0, 100.0].map(|d: f64| CalibrationPair { rssi_dbm: -40.0 - 25.0 * d.log10(), distance_m: d });
/// let fit = CurveFit::fit(&RangeCalibration::new(pairs.to_vec())?)?;
/// assert!((fit.model().exponent() - 2.5).abs() < 1e-12 && (fit.model().p0_dbm() + 40.0).abs() < 1e-12);
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveFit {
    model: LogDistance,
}

impl CurveFit {
    /// Fits (P0, γ).
    ///
    /// # Errors
    /// [`Error::InvalidCalibration`] if all pairs share one distance (the slope is
    /// undetermined) or the fitted γ is not positive (power not falling with distance).
    pub fn fit(calibration: &RangeCalibration) -> Result<Self> {
        let d0 = LogDistance::D0_M;
        let n = calibration.len() as f64;
        let xs: Vec<f64> = calibration.pairs().iter().map(|p| (p.distance_m / d0).log10()).collect();
        let ps: Vec<f64> = calibration.pairs().iter().map(|p| p.rssi_dbm).collect();
        let xm = xs.iter().sum::<f64>() / n;
        let pm = ps.iter().sum::<f64>() / n;
        let sxx: f64 = xs.iter().map(|x| (x - xm).powi(2)).sum();
        let sxp: f64 = xs.iter().zip(&ps).map(|(x, p)| (x - xm) * (p - pm)).sum();
        if sxx.is_nan() || sxx <= 1e-12 * n {
            return Err(Error::InvalidCalibration {
                index: None,
                reason: "all pairs are at (nearly) the same distance",
            });
        }
        let slope = sxp / sxx;
        let p0 = pm - slope * xm;
        let exponent = -slope / 10.0;
        if !(exponent > 0.0 && exponent.is_finite() && p0.is_finite()) {
            return Err(Error::InvalidCalibration {
                index: None,
                reason: "the fitted path-loss exponent is not positive",
            });
        }
        let ssr: f64 = xs.iter().zip(&ps).map(|(x, p)| (p - p0 - slope * x).powi(2)).sum();
        let sigma = if calibration.len() > 2 { (ssr / (n - 2.0)).sqrt() } else { 0.0 };
        Ok(CurveFit { model: LogDistance::new(p0, exponent, d0, sigma)? })
    }

    /// The fitted model (P0, γ, d0 = 1 m, σ = residual standard deviation).
    pub fn model(&self) -> &LogDistance {
        &self.model
    }
}

/// Curve-fitted ranges followed by LS-TS: the per-snapshot half of CF-LS-UKF (name
/// `"CF-LS"`).
///
/// Ranges from Eq. 19 with the *fitted* (P0, γ) for every RSU (the epoch's models are
/// ignored), then the Gauss–Newton LS of [`LsTs`] started from LLS.
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// As [`LsTs`].
///
/// # Reference
/// The positioning stage of Huang et al. 2020 (`[huang2020multi]`), see [`CfLsUkf`].
#[derive(Debug, Clone, Copy)]
pub struct CfLs {
    fit: CurveFit,
    ls: LsTs,
}

impl CfLs {
    /// The estimator's name (not a Table III row: CF-LS-UKF filters its fixes).
    pub const ID: MethodId = MethodId::CfLs;

    /// From a fit and the LS configuration.
    ///
    /// # Errors
    /// As [`LsTsConfig::validate`].
    pub fn new(fit: CurveFit, ls: LsTsConfig) -> Result<Self> {
        Ok(CfLs { fit, ls: LsTs::new(ls)? })
    }

    /// The curve fit.
    pub fn fit(&self) -> &CurveFit {
        &self.fit
    }
}

impl PositionEstimator for CfLs {
    type Error = Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::from_epoch(epoch, |o| self.fit.model.range_m(o.rssi_dbm))?;
        let (position, converged) = self.ls.solve(Self::ID, &ranging)?;
        let mut e = Estimate::fix(epoch.time_s, position, Self::ID);
        if !converged {
            e.flags |= EstimateFlags::NOT_CONVERGED;
        }
        Ok(e)
    }
}

/// Configuration of [`CfLsUkf`].
#[derive(Debug, Clone, PartialEq)]
pub struct CfLsUkfConfig {
    /// The LS step.
    pub ls: LsTsConfig,
    /// The UKF over the fixes (default [`TrackerConfig::cvlc`], as CV2X-LOCA's tuned preset).
    pub tracker: TrackerConfig,
}

impl Default for CfLsUkfConfig {
    fn default() -> Self {
        CfLsUkfConfig { ls: LsTsConfig::default(), tracker: TrackerConfig::cvlc() }
    }
}

/// Curve fit + LS + UKF (Table III "CF-LS-UKF"); a [`Tracker`](cv2x_rss_model::Tracker).
///
/// 1. [`CurveFit`]: one global (P0, γ) fitted on calibration pairs from a reference
///    environment;
/// 2. ranges $\hat d_i = d_0 10^{(P_0 - P_i)/(10\gamma)}$ (Eq. 19 with the fitted pair) and
///    the Gauss–Newton LS of [`LsTs`];
/// 3. the UKF with the CVLC model over the fixes (Eq. 22–27, `cv2x_ukf_track::Filtered`).
///
/// Consistent where the test environment matches the calibration (a noise-free
/// calibration recovers P0 and γ exactly). One global γ cannot follow the environment:
/// where the PLE differs from the calibration's, every range is biased — the failure
/// Table III shows in environments (iii) and (iv).
///
/// # Units
/// Metres, seconds, dBm.
///
/// # Errors
/// Construction: as [`CurveFit::fit`] and [`LsTsConfig::validate`], [`Error::Track`] for
/// an invalid tracker configuration. Steps: [`Error::Track`] for time going backwards or
/// no fix yet.
///
/// # Reference
/// Z. Huang, L. Xu, Y. Lin, "Multi-stage pedestrian positioning using filtered WiFi
/// scanner data in an urban road environment", Sensors 20(11), 3259, 2020 — the paper's
/// `[huang2020multi]`; the UKF of the paper's §III-E.
///
/// # Examples
/// ```
/// use cv2x_baselines::{CalibrationPair, CfLsUkf, CfLsUkfConfig, RangeCalibration};
/// use cv2x_rss_model::Tracker;
/// let pairs = [1.0, 10.0, 100.0].map(|d: f64| CalibrationPair { rssi_dbm: -40.0 - 30.0 * d.log10(), distance_m: d });
/// let tracker = CfLsUkf::new(&RangeCalibration::new(pairs.to_vec())?, CfLsUkfConfig::default())?;
/// assert_eq!(tracker.method(), cv2x_rss_model::MethodId::CfLsUkf);
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug)]
pub struct CfLsUkf {
    inner: Filtered<CfLs>,
}

impl CfLsUkf {
    /// The Table III name.
    pub const ID: MethodId = MethodId::CfLsUkf;

    /// Fits the curve on `calibration` and sets up the filter.
    ///
    /// # Errors
    /// As [`CurveFit::fit`], [`LsTsConfig::validate`]; [`Error::Track`] for an invalid
    /// tracker configuration.
    pub fn new(calibration: &RangeCalibration, config: CfLsUkfConfig) -> Result<Self> {
        let est = CfLs::new(CurveFit::fit(calibration)?, config.ls)?;
        Ok(CfLsUkf { inner: Filtered::new(est, config.tracker, Self::ID)? })
    }

    /// The filtering tracker (its `coarse_outcome` holds the CF-LS fix of the last step).
    pub fn filtered(&self) -> &Filtered<CfLs> {
        &self.inner
    }
}

tracker_via_filtered!(CfLsUkf);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::CalibrationPair;
    use crate::test_support::{model, noise_free_epoch, rng};
    use approx::assert_relative_eq;
    use cv2x_rss_model::Position;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn noise_free_calibration_recovers_p0_and_gamma_and_the_position() {
        let m = model(3.3);
        let pairs = (1..=30).map(|k| {
            let d = 2.0 * f64::from(k);
            CalibrationPair { rssi_dbm: m.mean_rssi_dbm(d), distance_m: d }
        });
        let fit = CurveFit::fit(&RangeCalibration::new(pairs.collect()).unwrap()).unwrap();
        assert_relative_eq!(fit.model().exponent(), 3.3, epsilon = 1e-10);
        assert_relative_eq!(fit.model().p0_dbm(), -40.0, epsilon = 1e-9);
        assert!(fit.model().sigma_db() < 1e-9);
        let truth = Position::new(35.0, 3.0);
        let est = CfLs::new(fit, LsTsConfig::default()).unwrap();
        let e = noise_free_epoch(&[(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)], truth, 3.3);
        assert!(nalgebra::distance(&est.estimate(&e).unwrap().position, &truth) < 1e-6);
    }

    #[test]
    fn noisy_calibration_gives_the_regression_estimates() {
        // A large noisy calibration set: the OLS slope is unbiased, so γ̂ must be close
        // to the truth (its standard error here is ≈ σ / (10 √(n var x)) ≈ 0.01).
        let m = model(2.7);
        let noise = Normal::new(0.0, 2.0).unwrap();
        let mut r = rng(9);
        let pairs = (0..2000).map(|k| {
            let d = 1.0 + 0.1 * f64::from(k);
            CalibrationPair { rssi_dbm: m.mean_rssi_dbm(d) + noise.sample(&mut r), distance_m: d }
        });
        let fit = CurveFit::fit(&RangeCalibration::new(pairs.collect()).unwrap()).unwrap();
        assert!((fit.model().exponent() - 2.7).abs() < 0.05, "γ̂ = {}", fit.model().exponent());
        assert!((fit.model().sigma_db() - 2.0).abs() < 0.15, "σ̂ = {}", fit.model().sigma_db());
    }

    #[test]
    fn the_fit_on_the_simulators_reference_pairs_matches_environment_i() {
        // Every preset calibrates in environment (i) (`elevated`: P0 = −25 dBm at 1 m,
        // γ = 2.7, shadowing σ = 2 dB plus 0.5 dB receiver noise, distances U(1, 100) m;
        // docs/scenario.md). The OLS estimates must match those values within 4 standard
        // errors, computed here from the pairs: SE(slope) = s/√Sxx, SE(P0) =
        // s·√(1/n + x̄²/Sxx) with x = log10 d and s the true noise sd √(2² + 0.5²) dB. Only
        // then can CF-LS-UKF be right in environment (i) and wrong elsewhere for the
        // reason Table III gives.
        for preset in ["elevated", "tunnel"] {
            let pairs = cv2x_scenario::Scenario::preset(preset).unwrap().calibration_pairs(5).unwrap();
            let fit = CurveFit::fit(&RangeCalibration::new(pairs.clone()).unwrap()).unwrap();
            let s = 2.0f64.hypot(0.5);
            let n = pairs.len() as f64;
            let xs: Vec<f64> = pairs.iter().map(|p| p.distance_m.log10()).collect();
            let xm = xs.iter().sum::<f64>() / n;
            let sxx: f64 = xs.iter().map(|x| (x - xm).powi(2)).sum();
            let se_gamma = s / sxx.sqrt() / 10.0;
            let se_p0 = s * (1.0 / n + xm * xm / sxx).sqrt();
            let m = fit.model();
            assert!((m.exponent() - 2.7).abs() < 4.0 * se_gamma, "{preset}: γ̂ = {} ± {se_gamma}", m.exponent());
            assert!((m.p0_dbm() + 25.0).abs() < 4.0 * se_p0, "{preset}: P̂0 = {} ± {se_p0}", m.p0_dbm());
            // σ̂ has a standard error of about s/√(2n).
            assert!((m.sigma_db() - s).abs() < 4.0 * s / (2.0 * n).sqrt(), "{preset}: σ̂ = {}", m.sigma_db());
        }
    }

    #[test]
    fn degenerate_calibrations_are_rejected() {
        let same = vec![CalibrationPair { rssi_dbm: -60.0, distance_m: 5.0 }; 4];
        assert!(matches!(CurveFit::fit(&RangeCalibration::new(same).unwrap()), Err(Error::InvalidCalibration { .. })));
        let rising = vec![
            CalibrationPair { rssi_dbm: -80.0, distance_m: 1.0 },
            CalibrationPair { rssi_dbm: -60.0, distance_m: 10.0 },
        ];
        assert!(matches!(
            CurveFit::fit(&RangeCalibration::new(rising).unwrap()),
            Err(Error::InvalidCalibration { .. })
        ));
    }
}
