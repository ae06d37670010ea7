//! Numerics shared by the range-based methods: range extraction (Eq. 19), the geometry
//! check, a centred and scaled local frame, and the two trilateration cores every
//! LS-type method is built from (the linearised LLS solve and the line-searched
//! Taylor-series / Gauss–Newton refinement).
//!
//! Everything here works in a *local frame*: coordinates centred on the RSUs' centroid
//! and divided by their RMS spread. Real logs carry UTM-sized coordinates (10⁵–10⁶ m),
//! and LLS subtracts squares of them (‖φᵢ‖² − ‖φ_r‖²), which would lose most of the
//! significant digits; in the local frame every quantity is O(1).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Observation, Position, RsuId, Snapshot};
use nalgebra::{Matrix2, Vector2};

use crate::error::{Error, Result};

/// Relative size of the smaller principal axis of the RSU cloud below which the RSUs
/// count as collinear: the smaller eigenvalue of their scatter matrix must exceed
/// `COLLINEARITY_TOL` times the larger one (a width ratio of 10⁻⁴: three RSUs 60 m apart
/// with a 6 mm offset from a line are, for these methods, on it).
pub const COLLINEARITY_TOL: f64 = 1e-8;

/// The readings of one epoch as range measurements: RSU ids, positions and ranges (m).
#[derive(Debug, Clone)]
pub(crate) struct Ranging {
    /// The RSUs, in the epoch's order.
    pub rsus: Vec<RsuId>,
    /// Their positions (m).
    pub points: Vec<Position>,
    /// The range estimates d̂ᵢ (m).
    pub ranges: Vec<f64>,
}

impl Ranging {
    /// Checks the epoch (≥ 3 finite readings) and converts every reading to a range with
    /// `range`, rejecting ranges that are not positive and finite.
    pub fn from_epoch(epoch: &Epoch, range: impl Fn(&Observation) -> f64) -> Result<Self> {
        epoch.require(Snapshot::MIN_READINGS_FOR_FIX)?;
        let mut out = Ranging {
            rsus: Vec::with_capacity(epoch.observations.len()),
            points: Vec::with_capacity(epoch.observations.len()),
            ranges: Vec::with_capacity(epoch.observations.len()),
        };
        for o in &epoch.observations {
            let d = range(o);
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::InvalidRange { rsu: o.rsu, value: d });
            }
            out.rsus.push(o.rsu);
            out.points.push(o.rsu_position);
            out.ranges.push(d);
        }
        Ok(out)
    }

    /// Eq. 19 with each observation's own path-loss model.
    pub fn eq19(epoch: &Epoch) -> Result<Self> {
        Self::from_epoch(epoch, Observation::range_m)
    }

    /// The index of the smallest range (the strongest, hence most precise, reading).
    pub fn nearest(&self) -> usize {
        let mut best = 0;
        for (i, d) in self.ranges.iter().enumerate() {
            if *d < self.ranges[best] {
                best = i;
            }
        }
        best
    }
}

/// Eigenvalues (smaller, larger) of a symmetric 2×2 matrix, in closed form.
pub(crate) fn sym2_eigenvalues(m: &Matrix2<f64>) -> (f64, f64) {
    let mean = 0.5 * (m[(0, 0)] + m[(1, 1)]);
    let half_diff = 0.5 * (m[(0, 0)] - m[(1, 1)]);
    let radius = half_diff.hypot(m[(0, 1)]);
    (mean - radius, mean + radius)
}

/// The RSUs' centroid and the 2×2 scatter matrix about it (m, m²).
fn scatter(points: &[Position]) -> (Vector2<f64>, Matrix2<f64>) {
    let n = points.len().max(1) as f64;
    let c = points.iter().fold(Vector2::zeros(), |acc, p| acc + p.coords) / n;
    let s = points.iter().fold(Matrix2::zeros(), |acc, p| {
        let v = p.coords - c;
        acc + v * v.transpose()
    }) / n;
    (c, s)
}

/// Rejects RSU sets that are coincident or collinear (see [`COLLINEARITY_TOL`]): the
/// methods that call this need the RSUs to span the plane.
pub(crate) fn check_spread(method: MethodId, points: &[Position]) -> Result<()> {
    let (_, s) = scatter(points);
    let (lo, hi) = sym2_eigenvalues(&s);
    if hi.is_nan() || hi <= 0.0 {
        return Err(Error::DegenerateGeometry { method, reason: "all RSUs are at the same position" });
    }
    if lo <= COLLINEARITY_TOL * hi {
        return Err(Error::DegenerateGeometry { method, reason: "the RSUs are collinear" });
    }
    Ok(())
}

/// A local frame: `local = (world − origin) / scale`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub origin: Vector2<f64>,
    pub scale: f64,
}

impl Frame {
    /// Centred on the RSUs' centroid and scaled by their RMS distance from it; a set of
    /// coincident RSUs gets scale 1 m (only the methods that tolerate it reach here).
    pub fn fit(points: &[Position]) -> Self {
        let (c, s) = scatter(points);
        let rms = s.trace().sqrt();
        Frame { origin: c, scale: if rms.is_finite() && rms > 0.0 { rms } else { 1.0 } }
    }

    pub fn to_local(self, p: &Position) -> Vector2<f64> {
        (p.coords - self.origin) / self.scale
    }

    pub fn to_world(self, v: &Vector2<f64>) -> Position {
        Position::from(self.origin + v * self.scale)
    }
}

/// How LLS picks the reference RSU r whose circle equation is subtracted from the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReferenceRsu {
    /// The RSU with the smallest range estimate (the strongest reading): its squared
    /// range has the smallest absolute error, and it enters every row. The default.
    #[default]
    Nearest,
    /// The first observation of the epoch (lowest RSU id).
    First,
    /// The last observation of the epoch (highest RSU id), the textbook choice.
    Last,
}

impl ReferenceRsu {
    pub(crate) fn index(self, ranging: &Ranging) -> usize {
        match self {
            ReferenceRsu::Nearest => ranging.nearest(),
            ReferenceRsu::First => 0,
            ReferenceRsu::Last => ranging.ranges.len() - 1,
        }
    }
}

/// The linearised least-squares solve (LLS, WLLS):
/// $2(\phi_i-\phi_r)^T\theta = \|\phi_i\|^2-\|\phi_r\|^2-\hat d_i^2+\hat d_r^2$, $i \ne r$,
/// solved by (weighted) normal equations in the local frame.
///
/// `weights[i]` is the weight of row i (ignored for i = r); `None` means unit weights.
/// The caller has checked the geometry; a singular normal matrix is still reported.
pub(crate) fn linearised_ls(
    method: MethodId,
    ranging: &Ranging,
    frame: &Frame,
    reference: usize,
    weights: Option<&[f64]>,
) -> Result<Vector2<f64>> {
    let pr = frame.to_local(&ranging.points[reference]);
    let dr = ranging.ranges[reference] / frame.scale;
    let mut ata = Matrix2::zeros();
    let mut atb = Vector2::zeros();
    for (i, p) in ranging.points.iter().enumerate() {
        if i == reference {
            continue;
        }
        let pi = frame.to_local(p);
        let di = ranging.ranges[i] / frame.scale;
        let a = 2.0 * (pi - pr);
        let b = pi.norm_squared() - pr.norm_squared() - di * di + dr * dr;
        let w = weights.map_or(1.0, |w| w[i]);
        ata += w * a * a.transpose();
        atb += w * b * a;
    }
    solve_sym2(method, &ata, &atb)
}

/// Solves a symmetric positive (semi)definite 2×2 system, rejecting a numerically
/// singular matrix (condition number above 10¹²) instead of returning a huge or NaN
/// solution.
pub(crate) fn solve_sym2(method: MethodId, m: &Matrix2<f64>, rhs: &Vector2<f64>) -> Result<Vector2<f64>> {
    let (lo, hi) = sym2_eigenvalues(m);
    if !(hi.is_finite() && hi > 0.0 && lo > 1e-12 * hi) {
        return Err(Error::DegenerateGeometry { method, reason: "the normal equations are singular" });
    }
    let x = m.try_inverse().map(|inv| inv * rhs);
    match x {
        Some(x) if x.iter().all(|v| v.is_finite()) => Ok(x),
        _ => Err(Error::Numerical { method, reason: "the normal equations could not be solved" }),
    }
}

/// Outcome of an iterative refinement.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Refined {
    /// The last iterate (local frame).
    pub position: Vector2<f64>,
    /// Whether the step tolerance was met before the iteration cap (and the line search
    /// never failed).
    pub converged: bool,
}

/// Sufficient-decrease constant c₁ of the Armijo condition
/// S(θ + αp) ≤ S(θ) + c₁α∇S(θ)ᵀp: the value Nocedal & Wright recommend ("quite small, say
/// c₁ = 10⁻⁴", *Numerical Optimization*, 2nd ed., §3.1). It only has to exclude steps that
/// decrease the cost by a vanishing fraction of what the linear model predicts.
pub(crate) const ARMIJO_C1: f64 = 1e-4;

/// Backtracking contraction factor ρ (α ← ρα after a rejected trial step;
/// Nocedal & Wright, Algorithm 3.1). One half: each rejection halves the step.
pub(crate) const BACKTRACK_RHO: f64 = 0.5;

/// The cost S(θ) = Σᵢ (d̂ᵢ − ‖θ − φᵢ‖)² the Taylor-series LS minimises (local frame), and a
/// bound on its rounding error, 8ε Σᵢ |rᵢ|(d̂ᵢ + dᵢ) (each residual rᵢ is a difference of
/// two lengths, each accurate to about ε times its size; the factor covers the squaring
/// and the sum). Not finite when θ is not.
pub(crate) fn range_cost(points: &[Vector2<f64>], ranges: &[f64], theta: &Vector2<f64>) -> (f64, f64) {
    let (mut cost, mut spread) = (0.0, 0.0);
    for (p, d_hat) in points.iter().zip(ranges) {
        let d = (theta - p).norm();
        let r = d_hat - d;
        cost += r * r;
        spread += r.abs() * (d_hat + d);
    }
    (cost, 8.0 * f64::EPSILON * spread)
}

/// The Taylor-series least-squares iteration of LS-TS, WCL-TS and CF-LS: Gauss–Newton on
/// the range residuals with a backtracking (Armijo) line search,
///
/// $$p = (J^TJ)^{-1}J^T(\hat d - d(\theta)),\qquad \theta \leftarrow \theta + \alpha p,$$
///
/// rows of $J$ $(\theta-\phi_i)^T/d_i(\theta)$, α the first of 1, ½, ¼, … with
/// $S(\theta+\alpha p) \le S(\theta) + c_1\alpha\nabla S^Tp$ ([`ARMIJO_C1`],
/// [`BACKTRACK_RHO`]), S = Σ(d̂ᵢ − dᵢ(θ))².
///
/// The Gauss–Newton step is always a descent direction of S
/// (∇Sᵀp = −2 (Jᵀr)ᵀ(JᵀJ)⁻¹Jᵀr < 0 unless the gradient vanishes), so a short enough α
/// always satisfies the condition, and every accepted iterate has a lower cost than the
/// last. Hence every iterate stays in the sublevel set {S ≤ S(θ₀)}, which is bounded:
///
/// $$S(\theta) \le S_0 \implies \|\theta - c\| \le \max_i\big(\|\phi_i - c\| + \hat d_i\big) + \sqrt{S_0/N}$$
///
/// for the RSUs' centroid c (proof: with R = ‖θ − c‖ and aᵢ = ‖φᵢ − c‖ + d̂ᵢ, if
/// R > maxᵢ aᵢ every residual has ‖θ − φᵢ‖ − d̂ᵢ ≥ R − aᵢ > 0, so
/// S(θ) ≥ Σᵢ(R − aᵢ)² ≥ N(R − max aᵢ)²). The iteration cannot walk off. α = 1 is tried
/// first, so where the full step decreases the cost enough (near the solution, small
/// residuals) this is the undamped iteration of the papers, unchanged. Global convergence to a stationary point
/// of S: Nocedal & Wright, *Numerical Optimization* (2nd ed.), §10.3 (Gauss–Newton with
/// a line search; J has full rank everywhere when the RSUs are not collinear, which the
/// callers check — JᵀJ = Σuᵢuᵢᵀ is singular only where θ and every φᵢ lie on one line).
///
/// Rounding: once the decrease the linear model predicts, −∇Sᵀp, is below the rounding
/// error of S itself (see [`range_cost`]), function values can no longer tell a better
/// point from a worse one, and the full step is accepted if it raises S by no more than
/// that rounding error (the steps are then tiny: the gradient has vanished to working
/// precision). The descent property holds up to those rounding errors, and this lets a
/// tight `tolerance_m` be met instead of stalling at the cost's noise floor.
///
/// Stops with `converged` when the Gauss–Newton step is shorter than `tolerance_m`
/// (taking it if it does not raise the cost beyond rounding); without, after
/// `max_iterations` accepted steps or when the line search finds no acceptable step longer
/// than the tolerance (which rounding can cause next to an RSU, where S is not
/// differentiable). Trial points that are not finite
/// or lie on an RSU are rejected like any other, so an accepted iterate never does.
///
/// # Errors
/// [`Error::Numerical`] if the start is not finite or lies on an RSU (the Jacobian is
/// undefined there) or JᵀJ is numerically singular (possible only for RSUs that are
/// collinear to working precision).
pub(crate) fn taylor_refine(
    method: MethodId,
    ranging: &Ranging,
    frame: &Frame,
    start: Vector2<f64>,
    tolerance_m: f64,
    max_iterations: usize,
) -> Result<Refined> {
    let points: Vec<Vector2<f64>> = ranging.points.iter().map(|p| frame.to_local(p)).collect();
    let ranges: Vec<f64> = ranging.ranges.iter().map(|d| d / frame.scale).collect();
    let tol = tolerance_m / frame.scale;
    // An iterate closer than this to an RSU (local units, i.e. ~1e-12 of the RSU spread)
    // counts as on it: the unit vector (θ − φᵢ)/dᵢ is then meaningless. A NaN distance
    // (a non-finite iterate) counts as on it too.
    let on_rsu = |theta: &Vector2<f64>| {
        points.iter().any(|p| (theta - p).norm().partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater))
    };
    if !(start.x.is_finite() && start.y.is_finite()) || on_rsu(&start) {
        return Err(Error::Numerical { method, reason: "the start point is not finite or lies on an RSU" });
    }
    let mut theta = start;
    let (mut cost, mut noise) = range_cost(&points, &ranges, &theta);
    for _ in 0..max_iterations {
        let mut jtj = Matrix2::zeros();
        let mut jtr = Vector2::zeros();
        for (p, d_hat) in points.iter().zip(&ranges) {
            let v = theta - p;
            let d = v.norm();
            let u = v / d;
            jtj += u * u.transpose();
            jtr += u * (d_hat - d);
        }
        let step = solve_sym2(method, &jtj, &jtr)
            .map_err(|_| Error::Numerical { method, reason: "JᵀJ is singular at an iterate" })?;
        // ∇S = −2Jᵀr, so the slope of S along the step is −2 (Jᵀr)ᵀp ≤ 0.
        let slope = -2.0 * jtr.dot(&step);
        let length = step.norm();
        if length <= tol {
            let trial = theta + step;
            if range_cost(&points, &ranges, &trial).0 <= cost + noise && !on_rsu(&trial) {
                theta = trial;
            }
            return Ok(Refined { position: theta, converged: true });
        }
        let at_noise_floor = -slope <= noise;
        let mut alpha = 1.0;
        let mut first_trial = true;
        loop {
            let trial = theta + step * alpha;
            let (trial_cost, trial_noise) = range_cost(&points, &ranges, &trial);
            // NaN (a non-finite trial) fails both comparisons and is rejected.
            let armijo = trial_cost <= cost + ARMIJO_C1 * alpha * slope;
            let within_rounding = at_noise_floor && first_trial && trial_cost <= cost + noise;
            if (armijo || within_rounding) && !on_rsu(&trial) {
                theta = trial;
                (cost, noise) = (trial_cost, trial_noise);
                break;
            }
            alpha *= BACKTRACK_RHO;
            first_trial = false;
            if alpha * length <= tol {
                // No acceptable step longer than the tolerance: stop here, unconverged.
                return Ok(Refined { position: theta, converged: false });
            }
        }
    }
    Ok(Refined { position: theta, converged: false })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn eigenvalues_of_a_known_symmetric_matrix() {
        // [[2, 1], [1, 2]] has eigenvalues 1 and 3.
        let (lo, hi) = sym2_eigenvalues(&Matrix2::new(2.0, 1.0, 1.0, 2.0));
        assert_relative_eq!(lo, 1.0, epsilon = 1e-12);
        assert_relative_eq!(hi, 3.0, epsilon = 1e-12);
    }

    #[test]
    fn collinear_and_coincident_rsus_are_detected() {
        let line = [Position::new(0.0, 0.0), Position::new(30.0, 15.0), Position::new(90.0, 45.0)];
        assert!(matches!(check_spread(MethodId::Lls, &line), Err(Error::DegenerateGeometry { .. })));
        let same = [Position::new(5.0, 5.0); 3];
        assert!(matches!(check_spread(MethodId::Lls, &same), Err(Error::DegenerateGeometry { .. })));
        let two_distinct = [Position::new(0.0, 0.0), Position::new(0.0, 0.0), Position::new(60.0, 14.0)];
        assert!(check_spread(MethodId::Lls, &two_distinct).is_err());
        let ok = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
        assert!(check_spread(MethodId::Lls, &ok).is_ok());
    }

    #[test]
    fn the_local_frame_round_trips_utm_sized_coordinates() {
        let pts = [Position::new(500_000.0, 4_000_000.0), Position::new(500_060.0, 4_000_000.0)];
        let f = Frame::fit(&pts);
        let p = Position::new(500_030.5, 4_000_007.25);
        let back = f.to_world(&f.to_local(&p));
        assert_relative_eq!(back.x, p.x, epsilon = 1e-9);
        assert_relative_eq!(back.y, p.y, epsilon = 1e-9);
        assert_relative_eq!(f.scale, 30.0, epsilon = 1e-9);
    }
}
