//! Numerics shared by the range-based methods: range extraction (Eq. 19), the geometry
//! check, a centred and scaled local frame, and the two trilateration cores every
//! LS-type method is built from (the linearised LLS solve and the Taylor-series /
//! Gauss–Newton refinement).
//!
//! Everything here works in a *local frame*: coordinates centred on the RSUs' centroid
//! and divided by their RMS spread. Real logs carry UTM-sized coordinates (10⁵–10⁶ m),
//! and LLS subtracts squares of them (‖φᵢ‖² − ‖φ_r‖²), which would lose most of the
//! significant digits; in the local frame every quantity is O(1).

use nalgebra::{Matrix2, Vector2};
use rss_model::{Epoch, Observation, Position, RsuId, Snapshot};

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
pub(crate) fn check_spread(method: &'static str, points: &[Position]) -> Result<()> {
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
    method: &'static str,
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
pub(crate) fn solve_sym2(method: &'static str, m: &Matrix2<f64>, rhs: &Vector2<f64>) -> Result<Vector2<f64>> {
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
    /// Whether the step tolerance was met before the iteration cap.
    pub converged: bool,
}

/// The Taylor-series least-squares iteration of LS-TS, WCL-TS and CF-LS (Gauss–Newton on
/// the range residuals):
/// $\theta \leftarrow \theta + (J^TJ)^{-1}J^T(\hat d - d(\theta))$, rows of $J$
/// $(\theta-\phi_i)^T/d_i(\theta)$.
///
/// Stops when a step is shorter than `tolerance_m` (converged) or after
/// `max_iterations` steps (not converged). Undamped on purpose: it is the method of the
/// papers, and its sensitivity to the start point is part of what Table III measures.
///
/// # Errors
/// [`Error::Numerical`] if an iterate lands on an RSU or JᵀJ is singular at the start;
/// [`Error::Diverged`] if an iterate is not finite or has walked so far away that every
/// RSU lies in one direction from it (JᵀJ singular): undamped Gauss–Newton can diverge
/// when the ranges are grossly inconsistent (large residuals).
pub(crate) fn taylor_refine(
    method: &'static str,
    ranging: &Ranging,
    frame: &Frame,
    start: Vector2<f64>,
    tolerance_m: f64,
    max_iterations: usize,
) -> Result<Refined> {
    let points: Vec<Vector2<f64>> = ranging.points.iter().map(|p| frame.to_local(p)).collect();
    let ranges: Vec<f64> = ranging.ranges.iter().map(|d| d / frame.scale).collect();
    let tol = tolerance_m / frame.scale;
    let mut theta = start;
    for it in 0..max_iterations {
        let mut jtj = Matrix2::zeros();
        let mut jtr = Vector2::zeros();
        for (p, d_hat) in points.iter().zip(&ranges) {
            let v = theta - p;
            let d = v.norm();
            if d.is_nan() || d <= 1e-12 {
                return Err(Error::Numerical { method, reason: "an iterate landed on an RSU" });
            }
            let u = v / d;
            jtj += u * u.transpose();
            jtr += u * (d_hat - d);
        }
        // A singular JᵀJ at the start means the start sees every RSU along one line;
        // later, it means the iterate has walked off towards infinity (all RSUs in one
        // direction). The range-LS cost is coercive, so a finite minimum exists, but
        // undamped Gauss–Newton can diverge on large-residual problems (grossly
        // inconsistent ranges): that is the method's failure, reported as such.
        let step = solve_sym2(method, &jtj, &jtr).map_err(|_| {
            if it == 0 {
                Error::Numerical { method, reason: "JᵀJ is singular at the start point" }
            } else {
                Error::Diverged { method, iterations: it }
            }
        })?;
        theta += step;
        if !(theta.x.is_finite() && theta.y.is_finite()) {
            return Err(Error::Diverged { method, iterations: it + 1 });
        }
        if step.norm() <= tol {
            return Ok(Refined { position: theta, converged: true });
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
        assert!(matches!(check_spread("T", &line), Err(Error::DegenerateGeometry { .. })));
        let same = [Position::new(5.0, 5.0); 3];
        assert!(matches!(check_spread("T", &same), Err(Error::DegenerateGeometry { .. })));
        let two_distinct = [Position::new(0.0, 0.0), Position::new(0.0, 0.0), Position::new(60.0, 14.0)];
        assert!(check_spread("T", &two_distinct).is_err());
        let ok = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
        assert!(check_spread("T", &ok).is_ok());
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
