//! LS-TS: Taylor-series least squares (Zhu et al. 2014).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, PositionEstimator};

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
    /// Stop when a Gauss–Newton step is shorter than this (m; default 1e-4 m, far below
    /// lane level); also the shortest trial step the line search tries.
    pub tolerance_m: f64,
    /// Iteration cap K (default 50 accepted steps); reaching it sets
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
    /// [`Error::Model`](crate::Error::Model) (an invalid parameter) naming `tolerance_m` (must be
    /// finite and > 0) or `max_iterations` (≥ 1).
    pub fn validate(&self) -> Result<()> {
        positive("tolerance_m", self.tolerance_m)?;
        at_least_one("max_iterations", self.max_iterations)
    }
}

/// Taylor-series least squares (Table III "LS-TS").
///
/// Gauss–Newton on the range residuals, i.e. the first-order Taylor expansion of
/// dᵢ(θ) = ‖θ − φᵢ‖ around the current iterate, with a backtracking (Armijo) line search
/// on the cost S(θ) = Σᵢ(d̂ᵢ − dᵢ(θ))²:
///
/// $$p = (J^TJ)^{-1}J^T(\hat d - d(\theta)),\qquad \theta \leftarrow \theta + \alpha p,\qquad
/// J_{i\cdot} = \frac{(\theta-\phi_i)^T}{d_i(\theta)},$$
///
/// α the first of 1, ½, ¼, … with S(θ + αp) ≤ S(θ) + 10⁻⁴ α ∇S(θ)ᵀp (Nocedal & Wright,
/// *Numerical Optimization*, 2nd ed., Algorithm 3.1 and §10.3), d̂ᵢ from Eq. 19, started
/// from the LLS fix (or the RSU centroid), stopped when the Gauss–Newton step is shorter
/// than [`LsTsConfig::tolerance_m`]. Reaching [`LsTsConfig::max_iterations`], or a line
/// search that finds no acceptable step longer than the tolerance, is flagged
/// [`EstimateFlags::NOT_CONVERGED`], never returned silently.
///
/// The line search makes it a descent method: every iterate has a lower cost than the one
/// before, so the fix never costs more than the start, and it lies within
///
/// $$\|\hat\theta - c\| \le \max_i\big(\|\phi_i - c\| + \hat d_i\big) + \sqrt{S(\theta_0)/N}$$
///
/// of the RSUs' centroid c (θ₀ the start, N the number of readings): beyond that radius
/// every residual is larger than the start's root-mean-square residual. The undamped
/// iteration of the papers had no such bound: on grossly inconsistent ranges (e.g. 2.8,
/// 16 and 98 m from RSUs 60 m apart) it walked off by kilometres. Where the full step
/// decreases the cost (near the solution, consistent ranges) α = 1 is accepted and the
/// iteration is the papers' undamped one. A start in the wrong basin can still lead to a
/// wrong local minimum (the mirror solution of a vehicle outside the RSUs' hull), which
/// Table III shows for WCL-TS; a line search cannot change which minimum is nearest.
///
/// Consistent: noise-free ranges give the true position (from a start in its basin).
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// [`Error::Model`](crate::Error::Model), [`Error::InvalidRange`](crate::Error::InvalidRange)
/// and [`Error::DegenerateGeometry`](crate::Error::DegenerateGeometry) as for
/// [`Lls`](crate::Lls); [`Error::Numerical`](crate::Error::Numerical) if the start lies on
/// an RSU or JᵀJ is numerically singular at an iterate (only for RSUs collinear to working
/// precision).
///
/// # Reference
/// Z. Jianyong, L. Haiyong, C. Zili, L. Zhaohui, "RSSI based Bluetooth low energy indoor
/// positioning", Proc. IEEE Int. Conf. Indoor Positioning Indoor Navigat. (IPIN),
/// 526–533, 2014 — the paper's `[jianyong2014rssi]` ("Zhu et al."); ranges from Eq. 19.
///
/// # Examples
/// ```
/// use cv2x_baselines::{LsTs, LsTsConfig};
/// assert!(LsTs::new(LsTsConfig { max_iterations: 0, ..LsTsConfig::default() }).is_err());
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct LsTs {
    config: LsTsConfig,
}

impl LsTs {
    /// The Table III name.
    pub const ID: MethodId = MethodId::LsTs;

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
    pub(crate) fn solve(&self, method: MethodId, ranging: &Ranging) -> Result<(cv2x_rss_model::Position, bool)> {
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

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        let (position, converged) = self.solve(Self::ID, &ranging)?;
        let mut e = Estimate::fix(epoch.time_s, position, Self::ID);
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
    use cv2x_rss_model::Position;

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

    /// Σᵢ (d̂ᵢ − ‖θ − φᵢ‖)², written out independently of the solver.
    fn cost(rsus: &[((f64, f64), f64)], theta: &Position) -> f64 {
        rsus.iter().map(|&((x, y), d)| (d - nalgebra::distance(theta, &Position::new(x, y))).powi(2)).sum()
    }

    /// The documented radius about the RSUs' centroid c that a fix of start cost `s0`
    /// cannot leave: maxᵢ(‖φᵢ − c‖ + d̂ᵢ) + √(s0/N).
    fn radius(rsus: &[((f64, f64), f64)], s0: f64) -> (Position, f64) {
        let n = rsus.len() as f64;
        let c = Position::new(rsus.iter().map(|r| r.0.0).sum::<f64>() / n, rsus.iter().map(|r| r.0.1).sum::<f64>() / n);
        let far = rsus.iter().map(|&((x, y), d)| nalgebra::distance(&c, &Position::new(x, y)) + d).fold(0.0, f64::max);
        (c, far + (s0 / n).sqrt())
    }

    #[test]
    fn grossly_inconsistent_ranges_give_a_bounded_descent_fix() {
        // The tunnel preset's failure case: 2.8, 16 and 98 m from RSUs 60 m apart (the
        // staggered Table II layout). No point fits these ranges; the undamped iteration
        // walked off by kilometres. The line-searched one must return a finite fix that
        // costs no more than its start (the LLS fix, or the WCL fix for WCL-TS), inside
        // the documented radius, at a stationary point of the cost (it converged).
        let rsus = [((0.0, -1.0), 2.8), ((60.0, -1.0), 16.0), ((30.0, 15.0), 98.0)];
        let epoch = epoch_at(&rsus);
        let cases = [
            (LsTs::default().estimate(&epoch).unwrap(), crate::Lls::default().estimate(&epoch).unwrap()),
            (crate::WclTs::default().estimate(&epoch).unwrap(), crate::Wcl::default().estimate(&epoch).unwrap()),
        ];
        for (fix, start) in cases {
            let p = fix.position;
            assert!(p.x.is_finite() && p.y.is_finite(), "{}: {p}", fix.method);
            let (s, s0) = (cost(&rsus, &p), cost(&rsus, &start.position));
            assert!(s <= s0, "{}: cost {s} > start's {s0}", fix.method);
            let (c, r) = radius(&rsus, s0);
            assert!(
                nalgebra::distance(&p, &c) <= r,
                "{}: {p} is {} m from {c}, bound {r}",
                fix.method,
                nalgebra::distance(&p, &c)
            );
            assert!(!fix.flags.contains(EstimateFlags::NOT_CONVERGED), "{}", fix.method);
            let mut g = nalgebra::Vector2::zeros();
            for ((x, y), d_hat) in rsus {
                let v = p - Position::new(x, y);
                g += v / v.norm() * (d_hat - v.norm());
            }
            // ‖Σuᵢrᵢ‖ = ‖JᵀJ p‖ ≤ λmax(JᵀJ)·1e-4 m ≤ N·1e-4 m at the stopping step.
            assert!(g.norm() < 3e-4, "{}: gradient {g}", fix.method);
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]

        #[test]
        fn every_fix_is_finite_no_costlier_than_its_start_and_inside_the_radius(
            rsus in proptest::collection::vec(((-100.0f64..100.0, -100.0f64..100.0), 0.5f64..300.0), 3..7),
        ) {
            let epoch = epoch_at(&rsus);
            let points: Vec<Position> = rsus.iter().map(|r| Position::new(r.0.0, r.0.1)).collect();
            proptest::prop_assume!(crate::geometry::check_spread(MethodId::Lls, &points).is_ok());
            let n = rsus.len() as f64;
            let centroid = Position::from(points.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords) / n);
            let lls = crate::Lls::default().estimate(&epoch).unwrap().position;
            for (start, s0) in [(TaylorStart::Lls, cost(&rsus, &lls)), (TaylorStart::Centroid, cost(&rsus, &centroid))] {
                let fix = LsTs::new(LsTsConfig { start, ..LsTsConfig::default() }).unwrap().estimate(&epoch);
                // A start on an RSU is the one documented numerical error.
                let Ok(fix) = fix else { continue };
                let p = fix.position;
                proptest::prop_assert!(p.x.is_finite() && p.y.is_finite());
                let s = cost(&rsus, &p);
                // Descent up to rounding (relative 1e-9, far above the solver's rounding allowance
                // and far below any real increase).
                proptest::prop_assert!(s <= s0 * (1.0 + 1e-9) + 1e-12, "{start:?}: cost {s} > start's {s0}");
                let (c, r) = radius(&rsus, s0);
                proptest::prop_assert!(nalgebra::distance(&p, &c) <= r * (1.0 + 1e-9), "{start:?}: {p} outside {r} of {c}");
            }
        }
    }

    #[test]
    fn invalid_configuration_is_rejected_by_name() {
        let bad = LsTsConfig { tolerance_m: 0.0, ..LsTsConfig::default() };
        assert!(matches!(
            LsTs::new(bad),
            Err(crate::Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "tolerance_m", .. }))
        ));
        let bad = LsTsConfig { max_iterations: 0, ..LsTsConfig::default() };
        assert!(matches!(
            LsTs::new(bad),
            Err(crate::Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "max_iterations", .. }))
        ));
    }
}
