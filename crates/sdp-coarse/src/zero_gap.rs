//! Exact optima of the ℓ∞ program of Eq. 14/15 on the curved boundary τ' = ‖θ'‖² (a zero
//! relaxation gap), each certified by the program's KKT conditions before it is used.
//!
//! # The program and its optimality conditions
//! In x = (θ', τ') and t the ℓ∞ program is min t s.t. 1/t ≤ uᵢ(x) ≤ t (2N rows,
//! uᵢ = ρᵢᵀx + κᵢ, Eq. 14 with μᵢ = t) and ‖θ'‖² ≤ τ' (Eq. 14's 3 × 3 LMI). It is convex
//! (1/t is convex for t > 0) and strictly feasible, so the KKT conditions are necessary
//! and sufficient: with the gradients (ρⱼ, −1) of an active upper row, (−ρⱼ, −1/t²) of an
//! active lower row and (q, 0), q = (2θ', −1), of the active paraboloid,
//!
//! $$\sum_j \nu_j s_j \rho_j + \nu_p q = 0,\qquad
//!   \sum_{j\ \mathrm{upper}} \nu_j + \sum_{j\ \mathrm{lower}} \nu_j / t^2 = 1,\qquad
//!   \nu \ge 0$$
//!
//! (sⱼ = +1 upper, −1 lower). The second equation only fixes the scale of ν, so a point
//! is optimal when every row is feasible and the first has a solution with ν > 0.
//!
//! # The two shapes of a zero-gap optimum
//! When the optimum lies on the paraboloid (the vertex of `linf::vertex` has a negative
//! gap), four of the program's constraints are generically active, the paraboloid and
//! either
//!
//! - **three rows** of three readings ([`three_rows`]): for a given t the three rows are
//!   a 3 × 3 linear system R x = c(t) − κ with cⱼ(t) = t (upper) or 1/t (lower), so
//!   x(t) = x₀ + a t + b/t, and the paraboloid leaves the scalar equation
//!   h(t) = τ'(t) − ‖θ'(t)‖² = 0, solved by Newton's method; ν is the null vector of the
//!   3 × 4 matrix [s₁ρ₁, s₂ρ₂, s₃ρ₃, q] (its signed 3 × 3 minors), or
//! - **two rows** of two readings ([`two_rows`]): then q must lie in the span of ρ₁, ρ₂,
//!   which puts θ' on the line through the two RSUs, θ' = φ₁ + λ(φ₂ − φ₁); with the gap
//!   zero the rows read λ²L² = β₁²c₁(t), (1 − λ)²L² = β₂²c₂(t) (L the RSUs' distance),
//!   solved in closed form (the ratio or the product of the two eliminates t).
//!
//! (One active row is impossible: q ∥ ρⱼ puts θ' on the RSU, where uⱼ = 0 < 1/t.)
//!
//! # Uniqueness
//! Every accepted point has strictly positive multipliers (relative to their largest),
//! ν_p included, and linearly independent active gradients: then the second-order
//! sufficient condition holds on the (zero- or one-dimensional, θ'-moving) tangent space
//! of the active constraints, where the paraboloid's curvature 2ν_p I is positive, so the
//! optimum is strict, and the convex program has no other optimum. The tie-break program
//! of `TieBreak::MaxGap` is therefore not needed for these points (its maximizer lies
//! within about √δ·L of them), and the estimator skips it as for any first solution with
//! a gap ≤ δ. A flat optimal segment (collinear RSUs set the value) has dependent ρⱼ or a
//! zero ν_p and is never accepted here.

// Dense 3 × 3 algebra over several arrays at once reads best with explicit indices; and
// every `!(a <= b)` is deliberate: a NaN must fail the test, not pass it.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use crate::linf::Program;

/// Rows of every candidate must satisfy 1/t − ε ≤ uᵢ ≤ t + ε with ε = `FEAS`·t (as
/// `linf::vertex`).
const FEAS: f64 = 1e-12;
/// A multiplier counts as positive above this fraction of the largest.
const POSITIVE: f64 = 1e-9;
/// Newton steps on h(t) before a candidate is given up (from a good start it converges
/// quadratically in 4–6).
const NEWTON_STEPS: usize = 12;

/// Reading and sign of row r (r < n: the upper row t − uᵢ ≥ 0 of reading r; else the
/// lower row uᵢ − 1/t ≥ 0 of reading r − n).
#[inline(always)]
fn split(n: usize, r: usize) -> (usize, bool) {
    if r < n { (r, true) } else { (r - n, false) }
}

#[inline(always)]
fn det3(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> f64 {
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
}

#[inline(always)]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
fn signed(v: &[f64; 3], up: bool) -> [f64; 3] {
    if up { *v } else { [-v[0], -v[1], -v[2]] }
}

/// Whether every row holds at (θ', ‖θ'‖²) with value t (to `FEAS`), and t ≥ 1 is finite.
fn feasible<const NV: usize>(p: &Program<NV>, theta: [f64; 2], t: f64) -> bool {
    if !(t.is_finite() && t >= 1.0) {
        return false;
    }
    let slack = FEAS * t;
    let (hi, lo) = (t + slack, 1.0 / t - slack);
    (0..p.n).all(|i| {
        // uᵢ = ‖θ' − φᵢ'‖²/βᵢ'² at zero gap, without the cancellation of ρᵢᵀx + κᵢ.
        let u = ((theta[0] - p.phi[i][0]).powi(2) + (theta[1] - p.phi[i][1]).powi(2)) / p.beta2[i];
        u <= hi && u >= lo
    })
}

/// Whether all of `v` have one sign, each above `POSITIVE` times the largest.
fn one_sign<const K: usize>(v: &[f64; K]) -> bool {
    let scale = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return false;
    }
    v.iter().all(|&x| x > POSITIVE * scale) || v.iter().all(|&x| x < -POSITIVE * scale)
}

/// The certified zero-gap optimum with the three rows `rows` and the paraboloid active:
/// [θ'₁, θ'₂, τ', t] with τ' = ‖θ'‖², or None. Newton's method on h(t) starts from `t0`.
pub(crate) fn three_rows<const NV: usize>(p: &Program<NV>, rows: [usize; 3], t0: f64) -> Option<[f64; 4]> {
    let n = p.n;
    let sp = rows.map(|r| split(n, r));
    let (i, up) = (sp.map(|s| s.0), sp.map(|s| s.1));
    if i[0] == i[1] || i[0] == i[2] || i[1] == i[2] {
        return None;
    }
    let m = i.map(|k| p.rho[k]);
    let det = det3(&m[0], &m[1], &m[2]);
    // Nearly dependent rows (RSUs nearly collinear): the point would not be trustworthy,
    // and the optimum may be a flat segment; the interior-point method handles these.
    let size = m.iter().map(|r| r[0].abs() + r[1].abs() + r[2].abs()).product::<f64>();
    if !(det.is_finite() && det.abs() > 1e-10 * size) {
        return None;
    }
    // Column j of R⁻¹ is (row j+1 × row j+2)/det.
    let cols = [cross(&m[1], &m[2]), cross(&m[2], &m[0]), cross(&m[0], &m[1])];
    let (mut x0, mut a, mut b) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for j in 0..3 {
        for c in 0..3 {
            let v = cols[j][c] / det;
            x0[c] -= v * p.kappa[i[j]];
            if up[j] {
                a[c] += v;
            } else {
                b[c] += v;
            }
        }
    }
    let at = |t: f64| std::array::from_fn::<f64, 3, _>(|c| x0[c] + a[c] * t + b[c] / t);
    let mut t = if t0.is_finite() { t0.max(1.0) } else { 1.0 };
    let mut converged = false;
    for _ in 0..NEWTON_STEPS {
        let x = at(t);
        let dx: [f64; 3] = std::array::from_fn(|c| a[c] - b[c] / (t * t));
        let h = x[2] - x[0] * x[0] - x[1] * x[1];
        let dh = dx[2] - 2.0 * (x[0] * dx[0] + x[1] * dx[1]);
        let step = h / dh;
        if !step.is_finite() {
            return None;
        }
        let next = (t - step).max(1.0);
        let moved = (next - t).abs();
        t = next;
        if moved <= 4.0 * f64::EPSILON * t {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let x = at(t);
    let theta = [x[0], x[1]];
    // The paraboloid must be active: h(t) = 0 to rounding (Newton may stop at t = 1).
    let tau = theta[0] * theta[0] + theta[1] * theta[1];
    if !((x[2] - tau).abs() <= 1e-12 * (1.0 + tau.abs() + x[2].abs())) {
        return None;
    }
    let v = [signed(&m[0], up[0]), signed(&m[1], up[1]), signed(&m[2], up[2])];
    let q = [2.0 * theta[0], 2.0 * theta[1], -1.0];
    let nu = [det3(&v[1], &v[2], &q), -det3(&v[0], &v[2], &q), det3(&v[0], &v[1], &q), -det3(&v[0], &v[1], &v[2])];
    if !one_sign(&nu) || !feasible(p, theta, t) {
        return None;
    }
    Some([theta[0], theta[1], tau, t])
}

/// The certified zero-gap optimum with the two rows `rows` (of two readings) and the
/// paraboloid active, or None: every root of the closed form is tried.
pub(crate) fn two_rows<const NV: usize>(p: &Program<NV>, rows: [usize; 2]) -> Option<[f64; 4]> {
    let n = p.n;
    let ((i1, up1), (i2, up2)) = (split(n, rows[0]), split(n, rows[1]));
    if i1 == i2 {
        return None;
    }
    let (f1, f2) = (p.phi[i1], p.phi[i2]);
    let e = [f2[0] - f1[0], f2[1] - f1[1]];
    let l2 = e[0] * e[0] + e[1] * e[1];
    let (b1, b2) = (p.beta2[i1].sqrt(), p.beta2[i2].sqrt());
    if !(l2 > 0.0 && l2.is_finite()) {
        return None;
    }
    // λ: both rows of one kind ⇒ λ²/β₁² = (1 − λ)²/β₂² (t eliminated by the ratio);
    // one of each ⇒ λ²(1 − λ)²L⁴ = β₁²β₂² (by the product).
    let mut lam = [f64::NAN; 4];
    if up1 == up2 {
        lam[0] = b1 / (b1 + b2);
        lam[1] = b1 / (b1 - b2);
    } else {
        let k = b1 * b2 / l2;
        for (s, d) in [(0, 1.0 - 4.0 * k), (2, 1.0 + 4.0 * k)] {
            if d >= 0.0 {
                let r = d.sqrt();
                lam[s] = 0.5 * (1.0 - r);
                lam[s + 1] = 0.5 * (1.0 + r);
            }
        }
    }
    let v1 = signed(&p.rho[i1], up1);
    let v2 = signed(&p.rho[i2], up2);
    lam.into_iter().filter(|l| l.is_finite()).find_map(|l| {
        let d1 = l * l * l2;
        let t = if up1 { d1 / p.beta2[i1] } else { p.beta2[i1] / d1 };
        if !(t.is_finite() && t >= 1.0) {
            return None;
        }
        let theta = [f1[0] + l * e[0], f1[1] + l * e[1]];
        // The second row must be active too (the root may belong to another sign).
        let d2 = (1.0 - l) * (1.0 - l) * l2;
        let u2 = d2 / p.beta2[i2];
        let c2 = if up2 { t } else { 1.0 / t };
        if !((u2 - c2).abs() <= 1e-10 * t) {
            return None;
        }
        // ν₁v₁ + ν₂v₂ = −q by the 2 × 2 normal equations, then the residual.
        let q = [2.0 * theta[0], 2.0 * theta[1], -1.0];
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let (g11, g12, g22) = (dot(&v1, &v1), dot(&v1, &v2), dot(&v2, &v2));
        let (r1, r2) = (-dot(&q, &v1), -dot(&q, &v2));
        let gdet = g11 * g22 - g12 * g12;
        if !(gdet > 1e-12 * g11 * g22) {
            return None;
        }
        let nu = [(r1 * g22 - r2 * g12) / gdet, (g11 * r2 - g12 * r1) / gdet, 1.0];
        let res: [f64; 3] = std::array::from_fn(|c| nu[0] * v1[c] + nu[1] * v2[c] + q[c]);
        if !(dot(&res, &res).sqrt() <= 1e-9 * dot(&q, &q).sqrt()) || !one_sign(&nu) || !feasible(p, theta, t) {
            return None;
        }
        Some([theta[0], theta[1], theta[0] * theta[0] + theta[1] * theta[1], t])
    })
}

/// Three readings: every zero-gap candidate (three pairs × four sign patterns, then the
/// eight sign patterns of the three rows, Newton from t = 1), the first certified one.
/// For N = 3 with an optimal value above 1 the optimum has a zero gap (module docs of
/// `linf::three_planes`), so this finds it unless the data are degenerate.
pub(crate) fn three_readings<const NV: usize>(p: &Program<NV>) -> Option<[f64; 4]> {
    if p.n != 3 {
        return None;
    }
    let n = 3;
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        for (sa, sb) in [(0, 0), (0, n), (n, 0), (n, n)] {
            if let Some(v) = two_rows(p, [a + sa, b + sb]) {
                return Some(v);
            }
        }
    }
    for pattern in 0..8usize {
        let rows = std::array::from_fn(|j| j + if pattern >> j & 1 == 1 { n } else { 0 });
        if let Some(v) = three_rows(p, rows, 1.0) {
            return Some(v);
        }
    }
    None
}
