//! WCL-TS: weighted centroid as the start of the Taylor-series LS (Magowe et al. 2019).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, PositionEstimator};

use crate::error::{Result, at_least_one, positive};
use crate::geometry::{Frame, Ranging, check_spread, taylor_refine};
use crate::wcl::{Wcl, WclConfig};

/// Configuration of [`WclTs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WclTsConfig {
    /// The weighted centroid of the start point (default exponent g = 1).
    pub wcl: WclConfig,
    /// Stop when a Gauss–Newton step is shorter than this (m; default 1e-4 m).
    pub tolerance_m: f64,
    /// Iteration cap (default 50); reaching it sets [`EstimateFlags::NOT_CONVERGED`].
    pub max_iterations: usize,
}

impl Default for WclTsConfig {
    fn default() -> Self {
        WclTsConfig { wcl: WclConfig::default(), tolerance_m: 1e-4, max_iterations: 50 }
    }
}

/// WCL followed by Taylor-series least squares (Table III "WCL-TS").
///
/// The [`Wcl`] estimate $\theta_0 = \sum_i \hat d_i^{-g}\phi_i / \sum_i \hat d_i^{-g}$ starts
/// the line-searched Gauss–Newton iteration of [`LsTs`](crate::LsTs),
/// $\theta \leftarrow \theta + \alpha(J^TJ)^{-1}J^T(\hat d - d(\theta))$ with α from the
/// Armijo backtracking, and the same stopping rule (step below
/// [`WclTsConfig::tolerance_m`], or [`EstimateFlags::NOT_CONVERGED`] at the cap or when the
/// line search stalls). Ranges from Eq. 19. As for LS-TS, the fix never costs more than
/// the WCL start and stays within the radius about the RSUs' centroid documented there.
///
/// Consistent when the centroid lies in the basin of the true position; because the WCL
/// start is biased toward the RSUs (and always inside their hull), a vehicle far outside
/// the hull may converge to the mirror solution — the failure the paper reports for
/// environments (ii)–(iv).
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// As [`LsTs`](crate::LsTs) (including
/// [`Error::DegenerateGeometry`](crate::Error::DegenerateGeometry) for collinear or
/// coincident RSUs, where the iteration started on their line cannot leave it).
///
/// # Reference
/// K. Magowe, A. Giorgetti, K. Sithamparanathan, "Closed-form approximation of weighted
/// centroid localization performance", IEEE Sensors Letters 3(12), 1–4, 2019 — the
/// paper's `[magowe2019closed]`; ranges from Eq. 19.
///
/// # Examples
/// ```
/// use cv2x_baselines::{WclTs, WclTsConfig};
/// assert!(WclTs::new(WclTsConfig::default()).is_ok());
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct WclTs {
    wcl: Wcl,
    config: WclTsConfig,
}

impl WclTs {
    /// The Table III name.
    pub const ID: MethodId = MethodId::WclTs;

    /// A WCL-TS estimator.
    ///
    /// # Errors
    /// [`Error::Model`](crate::Error::Model) (an invalid parameter) naming `exponent`,
    /// `tolerance_m` or `max_iterations`.
    pub fn new(config: WclTsConfig) -> Result<Self> {
        positive("tolerance_m", config.tolerance_m)?;
        at_least_one("max_iterations", config.max_iterations)?;
        Ok(WclTs { wcl: Wcl::new(config.wcl)?, config })
    }

    /// The configuration.
    pub fn config(&self) -> &WclTsConfig {
        &self.config
    }
}

impl PositionEstimator for WclTs {
    type Error = crate::Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        check_spread(Self::ID, &ranging.points)?;
        let frame = Frame::fit(&ranging.points);
        let start = frame.to_local(&self.wcl.centroid(&ranging));
        let out =
            taylor_refine(Self::ID, &ranging, &frame, start, self.config.tolerance_m, self.config.max_iterations)?;
        let mut e = Estimate::fix(epoch.time_s, frame.to_world(&out.position), Self::ID);
        if !out.converged {
            e.flags |= EstimateFlags::NOT_CONVERGED;
        }
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::noise_free_epoch;
    use approx::assert_relative_eq;
    use cv2x_rss_model::Position;

    #[test]
    fn noise_free_ranges_give_the_true_position_inside_the_hull() {
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)];
        let truth = Position::new(31.0, 6.0);
        let fix = WclTs::default().estimate(&noise_free_epoch(&rsus, truth, 3.0)).unwrap();
        assert_relative_eq!(fix.position.x, truth.x, epsilon = 1e-6);
        assert_relative_eq!(fix.position.y, truth.y, epsilon = 1e-6);
        assert!(!fix.flags.contains(EstimateFlags::NOT_CONVERGED));
    }

    #[test]
    fn it_refines_the_biased_wcl_start() {
        // The WCL start of this case is 9.2 m off (see the WCL bias test); the
        // iteration must remove that bias entirely.
        let epoch = noise_free_epoch(&[(0.0, 0.0), (60.0, 0.0), (30.0, 80.0)], Position::new(30.0, 40.0), 3.0);
        let start = Wcl::default().estimate(&epoch).unwrap();
        assert!(nalgebra::distance(&start.position, &Position::new(30.0, 40.0)) > 9.0);
        let fix = WclTs::default().estimate(&epoch).unwrap();
        assert!(nalgebra::distance(&fix.position, &Position::new(30.0, 40.0)) < 1e-6);
    }

    #[test]
    fn invalid_configuration_is_rejected_by_name() {
        let bad = WclTsConfig { wcl: WclConfig { exponent: -2.0 }, ..WclTsConfig::default() };
        assert!(matches!(
            WclTs::new(bad),
            Err(crate::Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "exponent", .. }))
        ));
        let bad = WclTsConfig { tolerance_m: f64::NAN, ..WclTsConfig::default() };
        assert!(matches!(
            WclTs::new(bad),
            Err(crate::Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "tolerance_m", .. }))
        ));
    }
}
