//! LS-TS: Taylor-series least squares (Zhu et al. 2014).

use rss_model::{Epoch, Estimate, EstimateFlags, PositionEstimator};

use crate::error::{Result, at_least_one, positive};
use crate::geometry::{Frame, Ranging, ReferenceRsu, check_spread, linearised_ls, taylor_refine};

/// Where the Taylor-series iteration of [`LsTs`] starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TaylorStart {
    /// The [`Lls`](crate::Lls) fix (default).
    #[default]
    Lls,
    /// The centroid of the heard RSUs.
    Centroid,
}

/// Configuration of [`LsTs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LsTsConfig {
    /// Start point of the iteration (default [`TaylorStart::Lls`]).
    pub start: TaylorStart,
    /// Stop when a step is shorter than this (m; default 1e-4 m, far below lane level).
    pub tolerance_m: f64,
    /// Iteration cap K (default 50); reaching it sets
    /// [`EstimateFlags::NOT_CONVERGED`].
    pub max_iterations: usize,
}

impl Default for LsTsConfig {
    fn default() -> Self {
        LsTsConfig { start: TaylorStart::Lls, tolerance_m: 1e-4, max_iterations: 50 }
    }
}

impl LsTsConfig {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`](crate::Error::InvalidConfig) naming `tolerance_m` (must be
    /// finite and > 0) or `max_iterations` (≥ 1).
    pub fn validate(&self) -> Result<()> {
        positive("tolerance_m", self.tolerance_m)?;
        at_least_one("max_iterations", self.max_iterations)
    }
}

/// Taylor-series least squares (Table III "LS-TS").
///
/// Gauss–Newton on the range residuals, i.e. the first-order Taylor expansion of
/// dᵢ(θ) = ‖θ − φᵢ‖ around the current iterate:
///
/// $$\theta \leftarrow \theta + (J^TJ)^{-1}J^T(\hat d - d(\theta)),\qquad
/// J_{i\cdot} = \frac{(\theta-\phi_i)^T}{d_i(\theta)},$$
///
/// with d̂ᵢ from Eq. 19, started from the LLS fix (or the RSU centroid), stopped when a
/// step is shorter than [`LsTsConfig::tolerance_m`] or after
/// [`LsTsConfig::max_iterations`] steps — the latter flagged
/// [`EstimateFlags::NOT_CONVERGED`], never returned silently. Undamped, as in the paper:
/// a poor start point can make it converge to a wrong local minimum, which Table III shows
/// (WCL-TS).
///
/// Consistent: noise-free ranges give the true position (from a start in its basin).
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// [`Error::Model`](crate::Error::Model), [`Error::InvalidRange`](crate::Error::InvalidRange)
/// and [`Error::DegenerateGeometry`](crate::Error::DegenerateGeometry) as for
/// [`Lls`](crate::Lls); [`Error::Numerical`](crate::Error::Numerical) if an iterate lands
/// on an RSU or JᵀJ is singular at the start; [`Error::Diverged`](crate::Error::Diverged)
/// if the iteration walks off to infinity, which undamped Gauss–Newton can do when the
/// ranges are grossly inconsistent (large residuals) — the sensitivity to the start
/// point and to bad ranges that Table III shows for the TS methods.
///
/// # Reference
/// Z. Jianyong, L. Haiyong, C. Zili, L. Zhaohui, "RSSI based Bluetooth low energy indoor
/// positioning", Proc. IEEE Int. Conf. Indoor Positioning Indoor Navigat. (IPIN),
/// 526–533, 2014 — the paper's `[jianyong2014rssi]` ("Zhu et al."); ranges from Eq. 19.
///
/// # Examples
/// ```
/// use baselines::{LsTs, LsTsConfig};
/// assert!(LsTs::new(LsTsConfig { max_iterations: 0, ..LsTsConfig::default() }).is_err());
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct LsTs {
    config: LsTsConfig,
}

impl LsTs {
    /// The Table III name.
    pub const NAME: &'static str = "LS-TS";

    /// An LS-TS estimator.
    ///
    /// # Errors
    /// As [`LsTsConfig::validate`].
    pub fn new(config: LsTsConfig) -> Result<Self> {
        config.validate()?;
        Ok(LsTs { config })
    }

    /// The configuration.
    pub fn config(&self) -> &LsTsConfig {
        &self.config
    }

    /// LS-TS on already-computed ranges; returns the position and whether it converged.
    pub(crate) fn solve(&self, method: &'static str, ranging: &Ranging) -> Result<(rss_model::Position, bool)> {
        check_spread(method, &ranging.points)?;
        let frame = Frame::fit(&ranging.points);
        let start = match self.config.start {
            TaylorStart::Lls => {
                let r = ReferenceRsu::Nearest.index(ranging);
                linearised_ls(method, ranging, &frame, r, None)?
            }
            // The frame is centred on the RSUs' centroid.
            TaylorStart::Centroid => nalgebra::Vector2::zeros(),
        };
        let out = taylor_refine(method, ranging, &frame, start, self.config.tolerance_m, self.config.max_iterations)?;
        Ok((frame.to_world(&out.position), out.converged))
    }
}

impl PositionEstimator for LsTs {
    type Error = crate::Error;

    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        let (position, converged) = self.solve(Self::NAME, &ranging)?;
        let mut e = Estimate::fix(epoch.time_s, position, Self::NAME);
        if !converged {
            e.flags |= EstimateFlags::NOT_CONVERGED;
        }
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{epoch_at, noise_free_epoch};
    use approx::assert_relative_eq;
    use rss_model::Position;

    #[test]
    fn noise_free_ranges_give_the_true_position_from_either_start() {
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)];
        let truth = Position::new(22.0, 4.0);
        let epoch = noise_free_epoch(&rsus, truth, 3.0);
        for start in [TaylorStart::Lls, TaylorStart::Centroid] {
            let est = LsTs::new(LsTsConfig { start, ..LsTsConfig::default() }).unwrap();
            let fix = est.estimate(&epoch).unwrap();
            assert_relative_eq!(fix.position.x, truth.x, epsilon = 1e-6);
            assert_relative_eq!(fix.position.y, truth.y, epsilon = 1e-6);
            assert!(!fix.flags.contains(EstimateFlags::NOT_CONVERGED));
        }
    }

    #[test]
    fn the_fix_is_a_stationary_point_of_the_range_residuals() {
        // Inconsistent ranges (no exact solution): at the LS optimum the gradient
        // Σ uᵢ (d̂ᵢ − dᵢ) vanishes; checked here by an independent computation.
        let rsus = [((0.0, 0.0), 30.0), ((60.0, 0.0), 40.0), ((30.0, 40.0), 20.0), ((0.0, 40.0), 35.0)];
        let epoch = epoch_at(&rsus);
        let est = LsTs::new(LsTsConfig { tolerance_m: 1e-10, max_iterations: 500, ..LsTsConfig::default() }).unwrap();
        let fix = est.estimate(&epoch).unwrap();
        assert!(!fix.flags.contains(EstimateFlags::NOT_CONVERGED));
        let mut g = nalgebra::Vector2::zeros();
        for ((x, y), d_hat) in rsus {
            let v = fix.position - Position::new(x, y);
            g += v / v.norm() * (d_hat - v.norm());
        }
        assert!(g.norm() < 1e-7, "gradient {g}");
    }

    #[test]
    fn hitting_the_iteration_cap_is_flagged() {
        let rsus = [((0.0, 0.0), 30.0), ((60.0, 0.0), 40.0), ((30.0, 40.0), 20.0), ((0.0, 40.0), 35.0)];
        let est = LsTs::new(LsTsConfig { tolerance_m: 1e-14, max_iterations: 1, ..LsTsConfig::default() }).unwrap();
        let fix = est.estimate(&epoch_at(&rsus)).unwrap();
        assert!(fix.flags.contains(EstimateFlags::NOT_CONVERGED));
        assert!(fix.position.x.is_finite() && fix.position.y.is_finite());
    }

    #[test]
    fn invalid_configuration_is_rejected_by_name() {
        let bad = LsTsConfig { tolerance_m: 0.0, ..LsTsConfig::default() };
        assert!(matches!(LsTs::new(bad), Err(crate::Error::InvalidConfig { name: "tolerance_m", .. })));
        let bad = LsTsConfig { max_iterations: 0, ..LsTsConfig::default() };
        assert!(matches!(LsTs::new(bad), Err(crate::Error::InvalidConfig { name: "max_iterations", .. })));
    }
}
