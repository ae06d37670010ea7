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
    /// Whether the program is first solved exactly (default `true`): the free minimizer
    /// of the quadratic, or, when it violates the cone, the root of the one-dimensional
    /// secular equation of the cone's multiplier (see [`SdpLsre`], "Solver"), accepted
    /// once its KKT conditions check out. Clarabel (with the settings above) solves the
    /// program only when that certificate fails; `false` sends every fix to Clarabel,
    /// the cross-check reference.
    pub exact: bool,
}

impl Default for SdpLsreConfig {
    fn default() -> Self {
        SdpLsreConfig { max_iterations: 200, tolerance: 1e-9, accept_almost_solved: true, exact: true }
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
/// # Solver
/// With A = MᵀM (positive definite for non-collinear RSUs) and b = Mᵀc the objective is
/// xᵀAx + 2bᵀx + cᵀc, strictly convex, so the optimum is unique and the KKT conditions
/// of the single constraint g(x) = τ − ‖θ‖² ≥ 0 characterize it: either the free
/// minimizer x₀ = −A⁻¹b has g(x₀) ≥ 0, or g = 0 and, with a multiplier ν > 0,
/// $(A + \nu D)x = -b + \tfrac{\nu}{2}e_3$, D = diag(1, 1, 0). The dual function's
/// derivative is −g(x(ν)), so g(x(ν)) is nondecreasing in ν; it is negative at ν = 0 and
/// tends to +∞ (τ grows like ν/(2A₃₃)), so its root is found by Newton's method inside a
/// bracket that bisection keeps. The point is accepted when ν ≥ 0, |g| and the
/// stationarity residual are at rounding level; otherwise (not seen in the tests) Clarabel
/// solves the program. Clarabel's own answer is within its tolerance of this one
/// (`tests`: objective within 10⁻⁷ relative, the same point).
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
        if self.config.exact
            && let Some(x) = exact(&mtm, &mtc)
        {
            return Ok(LsreSolution { x, status: SolverStatus::Solved });
        }
        self.solve_clarabel(&mtm, &mtc)
    }

    /// The program solved by Clarabel (the fallback and the cross-check reference).
    fn solve_clarabel(&self, mtm: &Matrix3<f64>, mtc: &Vector3<f64>) -> Result<LsreSolution> {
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

/// The exact minimizer of xᵀAx + 2bᵀx subject to τ ≥ ‖θ‖² (x = (θ₁, θ₂, τ)), certified
/// by its KKT conditions; `None` when A is not positive definite or the certificate fails
/// (see [`SdpLsre`], "Solver").
fn exact(a: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    let gap = |x: &Vector3<f64>| x.z - (x.x * x.x + x.y * x.y);
    let free = a.cholesky()?.solve(&(-b));
    if gap(&free) >= 0.0 {
        // ν = 0: stationary and feasible, the unconstrained minimizer.
        return free.iter().all(|v| v.is_finite()).then_some(free);
    }
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
    let e3 = Vector3::new(0.0, 0.0, 1.0);
    // x(ν) and g(x(ν)) with its derivative g' = ∇g·x'(ν), x'(ν) = −(A + νD)⁻¹(Dx − e₃/2).
    let at = |nu: f64| -> Option<(Vector3<f64>, f64, f64)> {
        let k = (a + d * nu).cholesky()?;
        let x = k.solve(&(e3 * (0.5 * nu) - b));
        let dx = k.solve(&(e3 * 0.5 - d * x));
        let slope = dx.z - 2.0 * (x.x * dx.x + x.y * dx.y);
        Some((x, gap(&x), slope))
    };
    // Bracket the root: g(x(0)) < 0, and g(x(ν)) → +∞.
    let (mut lo, mut hi) = (0.0, a.trace().max(f64::MIN_POSITIVE));
    let mut guard = 0;
    while at(hi)?.1 < 0.0 {
        lo = hi;
        hi *= 4.0;
        guard += 1;
        if guard > 200 {
            return None;
        }
    }
    let mut nu = 0.5 * (lo + hi);
    let mut best = None;
    for _ in 0..100 {
        let (x, g, slope) = at(nu)?;
        if g < 0.0 {
            lo = nu;
        } else {
            hi = nu;
        }
        best = Some((x, nu));
        let scale = 1.0 + x.z.abs();
        if g.abs() <= 4.0 * f64::EPSILON * scale || hi - lo <= 4.0 * f64::EPSILON * hi {
            break;
        }
        // A Newton step inside the bracket, bisection otherwise (g is monotone, so the
        // bracket always holds the root).
        let newton = nu - g / slope;
        nu = if slope > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
    }
    let (x, nu) = best?;
    // The certificate: ν ≥ 0, g(x) = 0 and (A + νD)x + b − (ν/2)e₃ = 0, to rounding
    // relative to the data's size. g(x(ν)) can be so steep that adjacent floats of ν
    // give |g| ≈ 1e-12: the cone is met to 1e-10 of τ's size (Clarabel's own feasibility
    // tolerance here is 1e-9).
    let size = 1.0 + a.abs().max() * (1.0 + x.abs().max()) + b.abs().max() + nu;
    let stationary = ((a + d * nu) * x + b - e3 * (0.5 * nu)).abs().max() <= 1e-10 * size;
    let on_cone = gap(&x).abs() <= 1e-10 * (1.0 + x.z.abs());
    (nu >= 0.0 && stationary && on_cone && x.iter().all(|v| v.is_finite())).then_some(x)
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
    use cv2x_rss_model::{LogDistance, Position};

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

    /// Random road snapshots (3–8 RSUs on both sides of a road, σ = 2–6 dB).
    fn road_epochs(seed: u64, count: usize) -> Vec<Epoch> {
        use rand::RngExt;
        let mut r = rng(seed);
        (0..count)
            .map(|_| {
                let n = r.random_range(3..=8);
                let rsus: Vec<(f64, f64)> = (0..n)
                    .map(|i| (60.0 * i as f64 + r.random_range(-10.0..10.0), if i % 2 == 0 { -1.0 } else { 15.0 }))
                    .collect();
                let truth = Position::new(r.random_range(-20.0..60.0 * n as f64), r.random_range(0.0..14.0));
                let model = LogDistance::new(-40.0, 3.0, 1.0, r.random_range(2.0..6.0)).unwrap();
                noisy_epoch(&rsus, truth, &model, &mut r)
            })
            .collect()
    }

    #[test]
    fn the_exact_solver_agrees_with_clarabel_on_value_and_point() {
        let clarabel = SdpLsre::new(SdpLsreConfig { exact: false, ..SdpLsreConfig::default() }).unwrap();
        let (mut active, mut free) = (0, 0);
        for e in road_epochs(5, 2000) {
            let ranging = Ranging::eq19(&e).unwrap();
            let frame = Frame::fit(&ranging.points);
            let (mtm, mtc, ctc) = SdpLsre::objective(&ranging, &frame);
            let x = exact(&mtm, &mtc).expect("the certificate holds on road snapshots");
            let sol = clarabel.solve_local(&ranging, &frame).unwrap();
            if sol.status != SolverStatus::Solved {
                continue;
            }
            let y = sol.x;
            let (fx, fy) = (cost(&mtm, &mtc, ctc, &x), cost(&mtm, &mtc, ctc, &y));
            // Clarabel minimizes ½xᵀPx + qᵀx, the cost less cᵀc, and its 1e-9 relative
            // gap is relative to that: the cost is accurate to ~1e-9·max(cost, cᵀc).
            // Its point is feasible to its tolerance, so it may undercut the exact
            // optimum by about that much, never by more.
            let size = fy.abs().max(ctc).max(1e-3);
            assert!(fx <= fy + 1e-8 * size, "exact {fx} > Clarabel {fy}");
            assert!((fx - fy).abs() <= 1e-7 * size, "values {fx} vs {fy}");
            // The optimum is unique, and strong convexity bounds the distance of any
            // point to it by its excess cost: f(y) − f(x) ≥ λmin(A)·‖y − x‖², with
            // Clarabel's cost known to ~1e-9·size (above) added to the excess.
            let lmin = mtm.symmetric_eigenvalues().min();
            let bound = (((fy - fx).abs() + 1e-9 * size) / lmin).sqrt();
            assert!((x - y).norm() <= 1.01 * bound, "points {x} vs {y}: {} > {bound}", (x - y).norm());
            if x.z - (x.x * x.x + x.y * x.y) <= 1e-12 { active += 1 } else { free += 1 }
        }
        assert!(active > 100 && free > 100, "both cases must be exercised: {active} active, {free} free");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
        /// The exact point is feasible and satisfies the KKT conditions, and no feasible
        /// point nearby (interior or on the cone) is cheaper.
        #[test]
        fn the_exact_point_is_feasible_and_locally_unbeaten(seed in 0u64..1_000_000, dx in -1e-3f64..1e-3, dy in -1e-3f64..1e-3, dt in 0.0f64..1e-3) {
            let e = road_epochs(seed, 1).pop().unwrap();
            let ranging = Ranging::eq19(&e).unwrap();
            let frame = Frame::fit(&ranging.points);
            let (mtm, mtc, ctc) = SdpLsre::objective(&ranging, &frame);
            let x = exact(&mtm, &mtc).unwrap();
            let gap = x.z - (x.x * x.x + x.y * x.y);
            proptest::prop_assert!(gap >= -1e-10 * (1.0 + x.z.abs()));
            let c0 = cost(&mtm, &mtc, ctc, &x);
            let (tx, ty) = (x.x + dx, x.y + dy);
            // A feasible neighbour: the gap kept (or grown by dt).
            let y = Vector3::new(tx, ty, tx * tx + ty * ty + gap.max(0.0) + dt);
            proptest::prop_assert!(cost(&mtm, &mtc, ctc, &y) >= c0 - 1e-9 * (1.0 + c0.max(ctc)));
        }
    }

    #[test]
    fn collinear_rsus_are_a_typed_error() {
        let e = noise_free_epoch(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0)], Position::new(20.0, 5.0), 3.0);
        assert!(matches!(SdpLsre::default().estimate(&e), Err(Error::DegenerateGeometry { .. })));
    }
}
