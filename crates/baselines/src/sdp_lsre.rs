//! SDP-LSRE: semidefinite relaxation of least-squares relative error (Wang et al. 2018).

use cv2x_rss_model::MethodId;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, PositionEstimator};
use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::geometry::{Frame, Ranging, check_spread};

/// Configuration of [`SdpLsre`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdpLsreConfig {
    /// Clarabel's interior-point iteration cap (default 200, Clarabel's own default).
    pub max_iterations: u32,
    /// Clarabel's duality-gap (absolute and relative) and feasibility tolerances
    /// (default 1e-9, ten times tighter than Clarabel's 1e-8).
    ///
    /// Why tighter: with exact ranges the optimum (zero cost) lies on the cone boundary
    /// with a zero multiplier, a degenerate point that an interior-point method
    /// approaches only at a rate of about √tolerance; 1e-8 leaves ≈1 mm of error in a
    /// noise-free fix, 1e-9 ≈0.5 mm. Tighter still (1e-12) makes most noisy solves end
    /// `AlmostSolved` (measured on 2,000 random epochs: 60 % at 1e-12, 0.2 % at 1e-10,
    /// none at 1e-9).
    pub tolerance: f64,
    /// Whether Clarabel's `AlmostSolved` (reduced accuracy) is returned as a fix flagged
    /// [`EstimateFlags::ALMOST_SOLVED`] (default `true`) or as an error.
    pub accept_almost_solved: bool,
}

impl Default for SdpLsreConfig {
    fn default() -> Self {
        SdpLsreConfig { max_iterations: 200, tolerance: 1e-9, accept_almost_solved: true }
    }
}

/// The SDP relaxation of least-squares relative error (Table III "SDP-LSRE").
///
/// With the squared-range estimates $\hat d_i^2$ (Eq. 19) and, as in the paper's §III-C,
/// $s_i = \operatorname{tr}X - 2\phi_i^T\theta + \|\phi_i\|^2$ (which equals
/// $\|\theta-\phi_i\|^2$ when $X = \theta\theta^T$), it solves
///
/// $$\min_{\theta, X}\ \sum_i\Big(\frac{s_i - \hat d_i^2}{\hat d_i^2}\Big)^2
/// \quad\text{s.t.}\quad \begin{bmatrix}X & \theta\\ \theta^T & 1\end{bmatrix}\succeq 0.$$
///
/// Since X enters only through τ = tr X, and the values tr X can take under the LMI for a
/// given θ are exactly [‖θ‖², ∞), the problem is the same as the convex QP-with-cone
///
/// $$\min_{\theta,\tau}\ \|M[\theta;\tau] + c\|^2 \quad\text{s.t.}\quad \tau \ge \|\theta\|^2,$$
///
/// rows $M_i = [-2\phi_i^T,\ 1]/\hat d_i^2$, $c_i = \|\phi_i\|^2/\hat d_i^2 - 1$. The
/// quadratic objective goes into Clarabel's P (no epigraph variable) and the constraint is
/// the rotated cone $\|(\theta_1,\theta_2,(\tau-1)/2)\| \le (\tau+1)/2$, a second-order
/// cone of dimension 4 — no PSD cone, no BLAS. Coordinates are centred on the RSUs'
/// centroid and scaled by their RMS spread first (notes/clarabel.md: unscaled UTM
/// coordinates make Clarabel report feasible problems infeasible).
///
/// Consistent: noise-free ranges from non-collinear RSUs make the residuals zero at the
/// truth with τ = ‖θ‖², the unique minimizer. With N = 3 the three residuals can be
/// zeroed by the linear system in (θ, τ) alone; the cone only matters when its solution
/// has τ < ‖θ‖².
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// [`Error::Model`], [`Error::InvalidRange`] and [`Error::DegenerateGeometry`] as for
/// [`Lls`](crate::Lls) (collinear RSUs leave the cross-line coordinate free);
/// [`Error::Solver`] if Clarabel rejects the data; [`Error::NotSolved`] for any status but
/// `Solved` (and `AlmostSolved`, when accepted).
///
/// # Reference
/// Z. Wang, H. Zhang, T. Lu, T. A. Gulliver, "Cooperative RSS-based localization in
/// wireless sensor networks using relative error estimation and semidefinite
/// programming", IEEE Trans. Veh. Technol. 68(1), 483–497, 2018 — the paper's
/// `[wang2018cooperative]`; the relaxation X ⪰ θθᵀ of the paper's Eq. 13–15.
///
/// # Examples
/// ```
/// use cv2x_baselines::SdpLsre;
/// use cv2x_rss_model::PositionEstimator;
/// assert_eq!(SdpLsre::default().method(), cv2x_rss_model::MethodId::SdpLsre);
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct SdpLsre {
    config: SdpLsreConfig,
}

/// The solution of one SDP-LSRE problem, in the local frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LsreSolution {
    /// θ, τ.
    pub x: Vector3<f64>,
    /// Clarabel's status.
    pub status: SolverStatus,
}

impl SdpLsre {
    /// The Table III name.
    pub const ID: MethodId = MethodId::SdpLsre;

    /// An SDP-LSRE estimator.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming `max_iterations` (zero) or `tolerance` (not finite
    /// and > 0).
    pub fn new(config: SdpLsreConfig) -> Result<Self> {
        crate::error::positive("tolerance", config.tolerance)?;
        cv2x_rss_model::param::at_least("max_iterations", config.max_iterations as usize, 1)?;
        Ok(SdpLsre { config })
    }

    /// The configuration.
    pub fn config(&self) -> &SdpLsreConfig {
        &self.config
    }

    /// The objective ‖Mx + c‖² as (MᵀM, Mᵀc, cᵀc), in the local frame.
    pub(crate) fn objective(ranging: &Ranging, frame: &Frame) -> (Matrix3<f64>, Vector3<f64>, f64) {
        let mut mtm = Matrix3::zeros();
        let mut mtc = Vector3::zeros();
        let mut ctc = 0.0;
        for (p, d) in ranging.points.iter().zip(&ranging.ranges) {
            let phi = frame.to_local(p);
            let beta2 = (d / frame.scale).powi(2);
            let m = Vector3::new(-2.0 * phi.x, -2.0 * phi.y, 1.0) / beta2;
            let c = phi.norm_squared() / beta2 - 1.0;
            mtm += m * m.transpose();
            mtc += m * c;
            ctc += c * c;
        }
        (mtm, mtc, ctc)
    }

    pub(crate) fn solve_local(&self, ranging: &Ranging, frame: &Frame) -> Result<LsreSolution> {
        let (mtm, mtc, _) = Self::objective(ranging, frame);
        // ½xᵀPx + qᵀx with P = 2MᵀM, q = 2Mᵀc equals ‖Mx + c‖² − ‖c‖²; Clarabel wants
        // the upper triangle of P only.
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..3 {
            for i in 0..=j {
                rows.push(i);
                cols.push(j);
                vals.push(2.0 * mtm[(i, j)]);
            }
        }
        let p = CscMatrix::new_from_triplets(3, 3, rows, cols, vals);
        let q = [2.0 * mtc.x, 2.0 * mtc.y, 2.0 * mtc.z];
        // Rotated cone τ ≥ ‖θ‖² as the SOC s = b − Ax = ((τ+1)/2, θ₁, θ₂, (τ−1)/2).
        let a = CscMatrix::new_from_triplets(4, 3, vec![0, 1, 2, 3], vec![2, 0, 1, 2], vec![-0.5, -1.0, -1.0, -0.5]);
        let b = [0.5, 0.0, 0.0, -0.5];
        let cones = [SupportedConeT::SecondOrderConeT(4)];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(self.config.max_iterations)
            .tol_gap_abs(self.config.tolerance)
            .tol_gap_rel(self.config.tolerance)
            .tol_feas(self.config.tolerance)
            .build()
            .map_err(|_| {
                crate::error::invalid_text(
                    "max_iterations",
                    self.config.max_iterations.to_string(),
                    "rejected by Clarabel's settings builder",
                )
            })?;
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)?;
        solver.solve();
        let sol = &solver.solution;
        let x = Vector3::new(sol.x[0], sol.x[1], sol.x[2]);
        let status = sol.status;
        let usable = match status {
            SolverStatus::Solved => true,
            SolverStatus::AlmostSolved => self.config.accept_almost_solved,
            _ => false,
        };
        if !usable || !x.iter().all(|v| v.is_finite()) {
            return Err(Error::NotSolved { method: Self::ID, status });
        }
        Ok(LsreSolution { x, status })
    }
}

impl PositionEstimator for SdpLsre {
    type Error = Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        check_spread(Self::ID, &ranging.points)?;
        let frame = Frame::fit(&ranging.points);
        let sol = self.solve_local(&ranging, &frame)?;
        let theta = nalgebra::Vector2::new(sol.x.x, sol.x.y);
        let mut e = Estimate::fix(epoch.time_s, frame.to_world(&theta), Self::ID);
        if sol.status == SolverStatus::AlmostSolved {
            e.flags |= EstimateFlags::ALMOST_SOLVED;
        }
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{epoch_at, noise_free_epoch, noisy_epoch, rng};
    use approx::assert_relative_eq;
    use cv2x_rss_model::Position;

    fn cost(mtm: &Matrix3<f64>, mtc: &Vector3<f64>, ctc: f64, x: &Vector3<f64>) -> f64 {
        (x.transpose() * mtm * x)[(0, 0)] + 2.0 * mtc.dot(x) + ctc
    }

    #[test]
    fn noise_free_ranges_give_the_true_position() {
        for rsus in [
            vec![(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)],
            vec![(0.0, -1.0), (60.0, -1.0), (30.0, 15.0), (90.0, 15.0), (120.0, -1.0)],
        ] {
            let truth = Position::new(44.0, 9.5);
            let fix = SdpLsre::default().estimate(&noise_free_epoch(&rsus, truth, 3.0)).unwrap();
            // 1 mm: the interior-point accuracy at a degenerate optimum (see `tolerance`).
            assert!(nalgebra::distance(&fix.position, &truth) < 1e-3, "{} vs {truth}", fix.position);
        }
    }

    #[test]
    fn an_inactive_cone_gives_the_exact_linear_solution() {
        // N = 3: when the 3×3 linear system M x = −c has τ ≥ ‖θ‖², that is the optimum
        // (zero cost). Solved here independently with nalgebra's LU.
        let model = crate::test_support::model(3.0);
        let mut r = rng(21);
        let mut checked = 0;
        for _ in 0..40 {
            let e = noisy_epoch(&[(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)], Position::new(20.0, 6.0), &model, &mut r);
            let ranging = Ranging::eq19(&e).unwrap();
            let frame = Frame::fit(&ranging.points);
            let (mtm, mtc, _) = SdpLsre::objective(&ranging, &frame);
            let x = mtm.lu().solve(&(-mtc)).unwrap();
            if x.z < x.x * x.x + x.y * x.y {
                continue;
            }
            checked += 1;
            let sol = SdpLsre::default().solve_local(&ranging, &frame).unwrap();
            assert_relative_eq!(sol.x, x, epsilon = 1e-5);
        }
        assert!(checked >= 5, "too few inactive cases ({checked})");
    }

    #[test]
    fn an_active_cone_puts_the_solution_on_its_boundary_at_a_local_minimum() {
        // Ranges shorter than the distances to the centre of the square push the linear
        // solution to τ < ‖θ‖²; the optimum then has τ = ‖θ‖², and no nearby boundary
        // point is cheaper.
        let e = epoch_at(&[((0.0, 0.0), 3.0), ((10.0, 0.0), 4.0), ((0.0, 10.0), 2.5), ((10.0, 10.0), 3.5)]);
        let ranging = Ranging::eq19(&e).unwrap();
        let frame = Frame::fit(&ranging.points);
        let (mtm, mtc, ctc) = SdpLsre::objective(&ranging, &frame);
        let free = mtm.lu().solve(&(-mtc)).unwrap();
        assert!(free.z < free.x * free.x + free.y * free.y, "the test needs the cone active");
        let sol = SdpLsre::default().solve_local(&ranging, &frame).unwrap().x;
        assert_relative_eq!(sol.z, sol.x * sol.x + sol.y * sol.y, epsilon = 1e-6);
        let c0 = cost(&mtm, &mtc, ctc, &sol);
        for (dx, dy) in [(1e-3, 0.0), (-1e-3, 0.0), (0.0, 1e-3), (0.0, -1e-3)] {
            let (tx, ty) = (sol.x + dx, sol.y + dy);
            let c = cost(&mtm, &mtc, ctc, &Vector3::new(tx, ty, tx * tx + ty * ty));
            assert!(c >= c0 - 1e-7, "a boundary neighbour is better: {c} < {c0}");
        }
    }

    #[test]
    fn collinear_rsus_are_a_typed_error() {
        let e = noise_free_epoch(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0)], Position::new(20.0, 5.0), 3.0);
        assert!(matches!(SdpLsre::default().estimate(&e), Err(Error::DegenerateGeometry { .. })));
    }
}
