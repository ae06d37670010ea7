//! The exact solver of the ℓ2 program (SDP-ML-KF's coarse stage, Eq. 14/15 with
//! f(μ) = ‖μ‖₂): an active-set Newton method in the three variables (θ, τ), accepted
//! only once the KKT conditions certify its point; the interior-point method of `ipm`
//! runs only when they do not.
//!
//! # The program in three variables
//! With x = (θ₁, θ₂, τ), the ratio uᵢ(x) = sᵢ/βᵢ² = αᵢᵀx + bᵢ is affine
//! (αᵢ = (−2φᵢ, 1)/βᵢ², bᵢ = ‖φᵢ‖²/βᵢ²), and for a given x the smallest μᵢ allowed by
//! uᵢ ≤ μᵢ, uᵢμᵢ ≥ 1 is max(uᵢ, 1/uᵢ). Minimizing ‖μ‖₂ is minimizing its square, so the
//! ℓ2 program is
//!
//! $$\min_x\ G(x) = \sum_i h(u_i(x)),\quad h(u) = \max(u^2, u^{-2}),
//!   \quad\text{s.t.}\quad c(x) = \tau - \|\theta\|^2 \ge 0.$$
//!
//! h is convex with a kink at u = 1 (one-sided slopes −2 and +2, subdifferential
//! [−2, 2]); G is strictly convex when the RSUs are not collinear (the αᵢ span ℝ³). So the
//! optimum is unique, and x is optimal if and only if, for some multipliers,
//!
//! $$\sum_{u_i \ne 1} h'(u_i)\,\alpha_i + \sum_{u_i = 1}\lambda_i\alpha_i = \nu\,\nabla c(x),
//!   \quad |\lambda_i| \le 2,\quad \nu \ge 0,\quad \nu\,c(x) = 0.$$
//!
//! # The method
//! A pattern is the set W of readings held at their kink (uᵢ = 1), the side (uᵢ > 1 or
//! < 1) of every other reading, and whether the paraboloid c = 0 is active. On a pattern
//! G is smooth (uᵢ² or uᵢ⁻²), and Newton's method on its KKT system (≤ 7 × 7, dense)
//! converges fast. Steps are cut where a reading would cross its kink or the iterate
//! would leave the paraboloid; that reading (or the paraboloid) joins the pattern. Once
//! the pattern's Newton step vanishes, a kink multiplier outside [−2, 2] (or ν < 0)
//! releases its reading to the side its sign asks for, as in any primal active-set
//! method. The start is the least-squares point of uᵢ = 1 (the ratio residuals' natural
//! centre). The point found is returned only if an independent check of the conditions
//! above holds at rounding level (`certify`); otherwise `None`, and the caller runs the
//! interior-point method.
//!
//! # The tie-break program
//! With a bound f̄ the estimator asks for the point of {‖μ‖₂ ≤ f̄} with the largest gap
//! c(x) (`dedicated`, "The tie-break"). Its KKT conditions are ∇c(x) = κ·g with g ∈ ∂G(x),
//! κ > 0 and G(x) = f̄². The set is a small neighbourhood of the first program's optimum
//! x*, so its maximizer has x*'s pattern, or x*'s with one kink released (at a vertex of
//! three kinks, G grows linearly off each and the maximizer of the concave c lies on an
//! edge). Each candidate pattern gets a start on the ray x* + t·y (y the direction of
//! steepest gap ascent for the pattern's quadratic model, t from G = f̄² by bisection) and
//! Newton's method on the system above; the first candidate that certifies itself is the
//! maximizer (a KKT point of a convex program), else `None`.
//!
//! # Memory
//! Fixed arrays of at most [`MAX_READINGS`] readings on the stack: nothing allocated.

// Dense linear algebra over several arrays at once reads best with explicit indices.
#![allow(clippy::needless_range_loop)]
// `!(v > 0.0)` is meant: a NaN must fail these tests and send the snapshot to the
// fallback.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::instance::Instance;

/// The largest snapshot this solver takes (larger go to `ipm`). Twice the ℓ∞ solver's:
/// Fig. 8b's 300 m range hears up to ≈ 20 RSUs, and the arrays here are small (≈ 1 KB).
pub(crate) const MAX_READINGS: usize = 32;
/// The largest KKT system: 3 variables, 3 kink or paraboloid multipliers, κ.
const MAX_DIM: usize = 8;
/// Newton steps over all patterns of one program before giving up.
const MAX_STEPS: usize = 80;
/// Relative size of a converged Newton step.
const STEP_TOL: f64 = 1e-12;
/// Relative slack of the certificate's inequalities and residuals.
const CERT_TOL: f64 = 1e-9;

/// The readings of one snapshot in the (θ, τ) variables.
struct Data {
    n: usize,
    /// αᵢ = (−2φᵢ, 1)/βᵢ².
    alpha: [[f64; 3]; MAX_READINGS],
    /// bᵢ = ‖φᵢ‖²/βᵢ².
    b: [f64; MAX_READINGS],
}

impl Data {
    fn new(inst: &Instance) -> Option<Data> {
        let n = inst.len();
        if n > MAX_READINGS {
            return None;
        }
        let mut d = Data { n, alpha: [[0.0; 3]; MAX_READINGS], b: [0.0; MAX_READINGS] };
        for (i, (p, &b2)) in inst.phi.iter().zip(&inst.beta2).enumerate() {
            d.alpha[i] = [-2.0 * p[0] / b2, -2.0 * p[1] / b2, 1.0 / b2];
            d.b[i] = (p[0] * p[0] + p[1] * p[1]) / b2;
        }
        Some(d)
    }

    fn u(&self, i: usize, x: &[f64; 3]) -> f64 {
        let a = &self.alpha[i];
        a[0] * x[0] + a[1] * x[1] + a[2] * x[2] + self.b[i]
    }

    /// G(x) = Σ max(uᵢ², uᵢ⁻²), +∞ if some uᵢ ≤ 0.
    fn objective(&self, x: &[f64; 3]) -> f64 {
        let mut g = 0.0;
        for i in 0..self.n {
            let u = self.u(i, x);
            if u <= 0.0 {
                return f64::INFINITY;
            }
            g += h(u);
        }
        g
    }
}

fn h(u: f64) -> f64 {
    if u >= 1.0 { u * u } else { 1.0 / (u * u) }
}

/// h′ on a side (`plus`: u², else u⁻²).
fn h1(u: f64, plus: bool) -> f64 {
    if plus { 2.0 * u } else { -2.0 / (u * u * u) }
}

/// h″ on a side.
fn h2(u: f64, plus: bool) -> f64 {
    if plus { 2.0 } else { 6.0 / (u * u * u * u) }
}

/// The relaxation gap c(x) = τ − ‖θ‖².
fn gap(x: &[f64; 3]) -> f64 {
    x[2] - (x[0] * x[0] + x[1] * x[1])
}

fn grad_c(x: &[f64; 3]) -> [f64; 3] {
    [-2.0 * x[0], -2.0 * x[1], 1.0]
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Solves the dense n × n system `a`·y = `r` in place (`r` becomes y) by Gaussian
/// elimination with partial pivoting; false if a pivot vanishes.
fn solve_dense(a: &mut [[f64; MAX_DIM]; MAX_DIM], r: &mut [f64; MAX_DIM], n: usize) -> bool {
    for k in 0..n {
        let mut p = k;
        for i in k + 1..n {
            if a[i][k].abs() > a[p][k].abs() {
                p = i;
            }
        }
        if !(a[p][k].abs() > 1e-300) {
            return false;
        }
        a.swap(k, p);
        r.swap(k, p);
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            if f != 0.0 {
                for j in k..n {
                    a[i][j] -= f * a[k][j];
                }
                r[i] -= f * r[k];
            }
        }
    }
    for k in (0..n).rev() {
        let mut s = r[k];
        for j in k + 1..n {
            s -= a[k][j] * r[j];
        }
        r[k] = s / a[k][k];
    }
    r.iter().take(n).all(|v| v.is_finite())
}

/// A pattern and its multipliers: the state of the active-set method.
#[derive(Clone, Copy)]
struct Pattern {
    /// Readings held at their kink.
    kink: [bool; MAX_READINGS],
    /// The side of each other reading (`true`: u > 1).
    plus: [bool; MAX_READINGS],
    /// Whether c(x) = 0 is imposed.
    on_paraboloid: bool,
    /// λᵢ of the kinks (the subgradient of h they carry).
    lambda: [f64; MAX_READINGS],
    /// ν of the paraboloid.
    nu: f64,
}

impl Pattern {
    fn kinks(&self, n: usize) -> usize {
        self.kink[..n].iter().filter(|k| **k).count()
    }
}

/// The optimum of the first program with its pattern.
#[derive(Clone, Copy)]
pub(crate) struct Optimum {
    /// (θ₁, θ₂, τ).
    pub x: [f64; 3],
    pattern: Pattern,
}

/// The least-squares point of uᵢ(x) = 1 (3 × 3 normal equations).
fn start(d: &Data) -> Option<[f64; 3]> {
    let mut a = [[0.0; MAX_DIM]; MAX_DIM];
    let mut r = [0.0; MAX_DIM];
    for i in 0..d.n {
        let al = &d.alpha[i];
        for p in 0..3 {
            for q in 0..3 {
                a[p][q] += al[p] * al[q];
            }
            r[p] += al[p] * (1.0 - d.b[i]);
        }
    }
    solve_dense(&mut a, &mut r, 3).then_some([r[0], r[1], r[2]])
}

/// The certified (θ, τ) of the first program (`bound` `None`) or of the tie-break
/// program, or `None` (the caller then runs the interior-point method).
pub(crate) fn solve_instance(inst: &Instance, bound: Option<f64>) -> Option<([f64; 2], f64)> {
    let first = solve_first(inst)?;
    let x = match bound {
        None => first.x,
        Some(b) => solve_tie_break(inst, &first, b)?,
    };
    Some(([x[0], x[1]], x[2]))
}

/// Solves the first program (module docs); `None` when the certificate fails.
pub(crate) fn solve_first(inst: &Instance) -> Option<Optimum> {
    let d = Data::new(inst)?;
    let n = d.n;
    let mut x = start(&d)?;
    let mut pat = Pattern {
        kink: [false; MAX_READINGS],
        plus: [false; MAX_READINGS],
        on_paraboloid: false,
        lambda: [0.0; MAX_READINGS],
        nu: 0.0,
    };
    if gap(&x) < 0.0 {
        // Onto the paraboloid: then every uᵢ = ‖θ − φᵢ‖²/βᵢ² is positive.
        x[2] = x[0] * x[0] + x[1] * x[1];
        pat.on_paraboloid = true;
    }
    for i in 0..n {
        let u = d.u(i, &x);
        if !(u > 0.0) {
            return None;
        }
        pat.plus[i] = u >= 1.0;
    }
    for _ in 0..MAX_STEPS {
        let kinks = pat.kinks(n);
        let gc = grad_c(&x);
        let (dx, nu) = newton_step(&d, &x, &mut pat, kinks)?;
        if pat.on_paraboloid {
            pat.nu = nu;
        }
        let size = 1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if dx.iter().all(|v| v.abs() <= STEP_TOL * size) {
            // The pattern's optimum: release the worst multiplier, or stop.
            let mut worst: Option<(f64, Option<usize>)> = None;
            for i in 0..n {
                if pat.kink[i] {
                    let v = pat.lambda[i].abs() - 2.0;
                    if v > CERT_TOL && worst.is_none_or(|w| v > w.0) {
                        worst = Some((v, Some(i)));
                    }
                }
            }
            if pat.on_paraboloid && -pat.nu > CERT_TOL && worst.is_none_or(|w| -pat.nu > w.0) {
                worst = Some((-pat.nu, None));
            }
            match worst {
                None => {
                    return certify(&d, &x, &pat).then_some(Optimum { x, pattern: pat });
                }
                Some((_, Some(i))) => {
                    pat.kink[i] = false;
                    pat.plus[i] = pat.lambda[i] > 0.0;
                }
                Some((_, None)) => pat.on_paraboloid = false,
            }
            continue;
        }
        // The step, cut at the first kink crossed, at the paraboloid, and short of uᵢ = 0.
        let mut t = 1.0;
        let mut block: Option<Option<usize>> = None;
        for i in 0..n {
            if pat.kink[i] {
                continue;
            }
            let du = dot(&d.alpha[i], &dx);
            let u = d.u(i, &x);
            if pat.on_paraboloid {
                // On the paraboloid the path is θ + tΔθ, τ = ‖θ + tΔθ‖² (see `trial`), so
                // uᵢ(t) − 1 = A t² + B t + C; the first positive root is the crossing.
                let al = &d.alpha[i];
                let qa = al[2] * (dx[0] * dx[0] + dx[1] * dx[1]);
                let qb = al[0] * dx[0] + al[1] * dx[1] + 2.0 * al[2] * (x[0] * dx[0] + x[1] * dx[1]);
                let qc = u - 1.0;
                let leaving_wrong_way = qc == 0.0 && if pat.plus[i] { qb < 0.0 } else { qb > 0.0 };
                let root = if leaving_wrong_way { Some(0.0) } else { first_root(qa, qb, qc, t) };
                if let Some(ti) = root
                    && ti < t
                {
                    t = ti;
                    block = Some(Some(i));
                }
                continue;
            }
            let towards_kink = if pat.plus[i] { du < 0.0 } else { du > 0.0 };
            if towards_kink {
                let ti = ((1.0 - u) / du).max(0.0);
                if ti < t {
                    t = ti;
                    block = Some(Some(i));
                }
            }
            if du < 0.0 {
                let tz = 0.9 * (-u / du);
                if tz < t {
                    t = tz;
                    block = None;
                }
            }
        }
        if !pat.on_paraboloid {
            // c(x + t·Δx) = c + t·∇cᵀΔx − t²‖Δθ‖² ≥ 0 up to its first positive root.
            let (c0, c1, c2) = (gap(&x).max(0.0), dot(&gc, &dx), dx[0] * dx[0] + dx[1] * dx[1]);
            if c0 + t * c1 - t * t * c2 < 0.0 {
                let root = if c2 > 0.0 { (c1 + (c1 * c1 + 4.0 * c2 * c0).sqrt()) / (2.0 * c2) } else { -c0 / c1 };
                let root = root.max(0.0);
                if root < t {
                    t = root;
                    block = Some(None);
                }
            }
        }
        // Damping: Armijo's rule on the pattern's objective, the trial point put back on
        // the paraboloid when it is active (the step is linearized there).
        let trial = |t: f64| -> [f64; 3] {
            let mut y = [x[0] + t * dx[0], x[1] + t * dx[1], x[2] + t * dx[2]];
            if pat.on_paraboloid {
                y[2] = y[0] * y[0] + y[1] * y[1];
            }
            y
        };
        let piece = |y: &[f64; 3]| -> f64 {
            (0..n)
                .filter(|&i| !pat.kink[i])
                .map(|i| {
                    let u = d.u(i, y);
                    if !(u > 0.0) {
                        f64::INFINITY
                    } else if pat.plus[i] {
                        u * u
                    } else {
                        1.0 / (u * u)
                    }
                })
                .sum()
        };
        let slope: f64 = -(0..3).map(|p| r_grad(&d, &x, &pat, p) * dx[p]).sum::<f64>();
        if slope < 0.0 {
            let f0 = piece(&x);
            let mut halvings = 0;
            while halvings < 40 && piece(&trial(t)) > f0 + 1e-4 * t * slope {
                t *= 0.5;
                block = None;
                halvings += 1;
            }
        }
        x = trial(t);
        match block {
            Some(Some(i)) if kinks + usize::from(pat.on_paraboloid) < 3 => {
                pat.kink[i] = true;
                pat.lambda[i] = h1(1.0, pat.plus[i]);
            }
            Some(None) if kinks < 3 => {
                pat.on_paraboloid = true;
                pat.nu = 0.0;
            }
            _ => {}
        }
    }
    None
}

/// The smallest root in (0, `limit`] of a t² + b t + c, when c and the value at `limit`
/// differ in sign or the parabola dips across zero in between; `None` if it keeps the
/// sign of c on the interval.
fn first_root(a: f64, b: f64, c: f64, limit: f64) -> Option<f64> {
    if c == 0.0 {
        // At the kink: the caller decides from the direction of the path.
        return None;
    }
    let mut best: Option<f64> = None;
    let mut consider = |t: f64| {
        if t > 0.0 && t <= limit && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    };
    if a == 0.0 {
        if b != 0.0 {
            consider(-c / b);
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            // The stable pair of roots (no cancellation).
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            if q != 0.0 {
                consider(q / a);
                consider(c / q);
            }
        }
    }
    best
}

/// The Newton step of the pattern at x (the kinks' λ updated in `pat`) and, on the
/// paraboloid, its multiplier ν.
///
/// Off the paraboloid the unknowns are Δx and the kinks' λ, Newton's method on
/// ∇G_piece + Σ λᵢαᵢ = 0, uᵢ = 1 (kinks): the constraints are linear, G_piece convex.
/// On it, the iterate is parametrized by θ alone (τ = ‖θ‖², so uᵢ = ‖θ − φᵢ‖²/βᵢ²,
/// ∇uᵢ = 2(θ − φᵢ)/βᵢ², ∇²uᵢ = 2I/βᵢ²) and the kinks are the circles uᵢ = 1; the
/// Lagrangian's curvature Σ gᵢ·2I/βᵢ² is ν·2I with ν = Σ gᵢ/βᵢ² (the τ row of the
/// stationarity of the three-variable problem), taken at max(ν, 0) so that the step
/// stays a descent step far from the optimum.
fn newton_step(d: &Data, x: &[f64; 3], pat: &mut Pattern, kinks: usize) -> Option<([f64; 3], f64)> {
    let n = d.n;
    let mut a = [[0.0; MAX_DIM]; MAX_DIM];
    let mut r = [0.0; MAX_DIM];
    let mut rows = [usize::MAX; MAX_DIM];
    if !pat.on_paraboloid {
        for i in 0..n {
            if pat.kink[i] {
                continue;
            }
            let u = d.u(i, x);
            let (g1, g2) = (h1(u, pat.plus[i]), h2(u, pat.plus[i]));
            let al = &d.alpha[i];
            for p in 0..3 {
                for q in 0..3 {
                    a[p][q] += g2 * al[p] * al[q];
                }
                r[p] -= g1 * al[p];
            }
        }
        let mut dim = 3;
        for i in 0..n {
            if pat.kink[i] {
                let al = &d.alpha[i];
                for p in 0..3 {
                    a[p][dim] = al[p];
                    a[dim][p] = al[p];
                }
                r[dim] = 1.0 - d.u(i, x);
                rows[dim] = i;
                dim += 1;
            }
        }
        if !solve_dense(&mut a, &mut r, dim) {
            return None;
        }
        for k in 3..3 + kinks {
            pat.lambda[rows[k]] = r[k];
        }
        return Some(([r[0], r[1], r[2]], 0.0));
    }
    let grad_u = |i: usize| -> [f64; 2] {
        let al = &d.alpha[i];
        [al[0] + 2.0 * al[2] * x[0], al[1] + 2.0 * al[2] * x[1]]
    };
    let mut nu = 0.0;
    for i in 0..n {
        let g = if pat.kink[i] { pat.lambda[i] } else { h1(d.u(i, x), pat.plus[i]) };
        nu += g * d.alpha[i][2];
    }
    for i in 0..n {
        if pat.kink[i] {
            continue;
        }
        let u = d.u(i, x);
        let (g1, g2) = (h1(u, pat.plus[i]), h2(u, pat.plus[i]));
        let gu = grad_u(i);
        for p in 0..2 {
            for q in 0..2 {
                a[p][q] += g2 * gu[p] * gu[q];
            }
            r[p] -= g1 * gu[p];
        }
    }
    a[0][0] += 2.0 * nu.max(0.0);
    a[1][1] += 2.0 * nu.max(0.0);
    let mut dim = 2;
    for i in 0..n {
        if pat.kink[i] {
            let gu = grad_u(i);
            for p in 0..2 {
                a[p][dim] = gu[p];
                a[dim][p] = gu[p];
            }
            r[dim] = 1.0 - d.u(i, x);
            rows[dim] = i;
            dim += 1;
        }
    }
    if !solve_dense(&mut a, &mut r, dim) {
        return None;
    }
    for k in 2..2 + kinks {
        pat.lambda[rows[k]] = r[k];
    }
    // ν with the new λ, and the step's τ along the paraboloid's tangent.
    let mut nu = 0.0;
    for i in 0..n {
        let g = if pat.kink[i] { pat.lambda[i] } else { h1(d.u(i, x), pat.plus[i]) };
        nu += g * d.alpha[i][2];
    }
    let dt = 2.0 * (x[0] * r[0] + x[1] * r[1]);
    Some(([r[0], r[1], dt], nu))
}

/// −∂G_piece/∂x_p at x (the residual's sign convention of the Newton system).
fn r_grad(d: &Data, x: &[f64; 3], pat: &Pattern, p: usize) -> f64 {
    -(0..d.n).filter(|&i| !pat.kink[i]).map(|i| h1(d.u(i, x), pat.plus[i]) * d.alpha[i][p]).sum::<f64>()
}

/// The KKT conditions of the first program at x with the pattern's multipliers, checked
/// from scratch: every uᵢ positive, off-kink readings on their side, kinks at 1, λ in
/// [−2, 2], ν ≥ 0 and c = 0 when on the paraboloid (else c ≥ 0), and stationarity.
fn certify(d: &Data, x: &[f64; 3], pat: &Pattern) -> bool {
    let gc = grad_c(x);
    let mut res = [0.0; 3];
    let mut scale = 1.0;
    for i in 0..d.n {
        let u = d.u(i, x);
        if !(u > 0.0) {
            return false;
        }
        let g = if pat.kink[i] {
            if (u - 1.0).abs() > CERT_TOL || pat.lambda[i].abs() > 2.0 + CERT_TOL {
                return false;
            }
            pat.lambda[i]
        } else {
            if (u - 1.0) * if pat.plus[i] { 1.0 } else { -1.0 } < -CERT_TOL {
                return false;
            }
            h1(u, pat.plus[i])
        };
        for p in 0..3 {
            res[p] += g * d.alpha[i][p];
            scale += (g * d.alpha[i][p]).abs();
        }
    }
    let c = gap(x);
    let cscale = 1.0 + x[2].abs();
    if pat.on_paraboloid {
        if pat.nu < -CERT_TOL * scale || c.abs() > CERT_TOL * cscale {
            return false;
        }
        for p in 0..3 {
            res[p] -= pat.nu * gc[p];
        }
    } else if c < -CERT_TOL * cscale {
        return false;
    }
    res.iter().all(|v| v.abs() <= CERT_TOL * scale) && x.iter().all(|v| v.is_finite())
}

/// Solves the tie-break program {max c(x) : G(x) ≤ f̄²} from the first program's optimum
/// (module docs); `None` when no candidate pattern certifies itself.
pub(crate) fn solve_tie_break(inst: &Instance, first: &Optimum, bound: f64) -> Option<[f64; 3]> {
    let d = Data::new(inst)?;
    let n = d.n;
    let level = bound * bound;
    let xs = first.x;
    if !(level > d.objective(&xs)) {
        return None;
    }
    let base = first.pattern;
    // Candidates: x*'s kinks, then x*'s kinks less one.
    let mut candidates = [[false; MAX_READINGS]; MAX_READINGS + 1];
    let mut count = 1;
    candidates[0] = base.kink;
    for i in 0..n {
        if base.kink[i] {
            candidates[count] = base.kink;
            candidates[count][i] = false;
            count += 1;
        }
    }
    let gc = grad_c(&xs);
    for kink in &candidates[..count] {
        let Some(x0) = ray_start(&d, &xs, kink, &base, &gc, level) else { continue };
        if let Some(x) = tie_break_newton(&d, x0, kink, level) {
            return Some(x);
        }
    }
    None
}

/// The start of a tie-break candidate: the point x* + t·y with G = f̄², y the steepest
/// ascent of c for the candidate's quadratic model of G (released kinks weighted as a
/// u² side at u = 1).
fn ray_start(
    d: &Data,
    xs: &[f64; 3],
    kink: &[bool; MAX_READINGS],
    base: &Pattern,
    gc: &[f64; 3],
    level: f64,
) -> Option<[f64; 3]> {
    let mut a = [[0.0; MAX_DIM]; MAX_DIM];
    let mut r = [0.0; MAX_DIM];
    for i in 0..d.n {
        if kink[i] {
            continue;
        }
        let w = if base.kink[i] { 2.0 } else { h2(d.u(i, xs), base.plus[i]) };
        for p in 0..3 {
            for q in 0..3 {
                a[p][q] += w * d.alpha[i][p] * d.alpha[i][q];
            }
        }
    }
    // The curvature of c itself (−∇²c = diag(2, 2, 0)) keeps the model definite.
    a[0][0] += 2.0;
    a[1][1] += 2.0;
    r[..3].copy_from_slice(gc);
    let mut dim = 3;
    for i in 0..d.n {
        if kink[i] {
            for p in 0..3 {
                a[p][dim] = d.alpha[i][p];
                a[dim][p] = d.alpha[i][p];
            }
            dim += 1;
        }
    }
    if !solve_dense(&mut a, &mut r, dim) {
        return None;
    }
    let y = [r[0], r[1], r[2]];
    if !(dot(&y, gc) > 0.0) {
        return None;
    }
    let at = |t: f64| [xs[0] + t * y[0], xs[1] + t * y[1], xs[2] + t * y[2]];
    // G(x* + t·y) is convex in t with its minimum at t = 0: one root of G = f̄².
    let (mut lo, mut hi) = (0.0, 1e-6);
    let mut guard = 0;
    while d.objective(&at(hi)) < level {
        lo = hi;
        hi *= 4.0;
        guard += 1;
        if guard > 60 {
            return None;
        }
    }
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if d.objective(&at(mid)) < level {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(at(0.5 * (lo + hi)))
}

/// Newton's method on the tie-break KKT system with the kinks `kink` and the sides of
/// the start, then the certificate; the maximizer or `None`.
fn tie_break_newton(d: &Data, mut x: [f64; 3], kink: &[bool; MAX_READINGS], level: f64) -> Option<[f64; 3]> {
    let n = d.n;
    let mut plus = [false; MAX_READINGS];
    for i in 0..n {
        plus[i] = d.u(i, &x) >= 1.0;
    }
    let kinks = kink[..n].iter().filter(|k| **k).count();
    // κ from the start: ∇c ≈ κ·∇G along the ray.
    let mut kappa = 0.0;
    let mut eta = [0.0; MAX_READINGS];
    let mut converged = false;
    for step in 0..40 {
        let gc = grad_c(&x);
        let mut s = [0.0; 3];
        let mut hess = [[0.0; 3]; 3];
        let mut g = kinks as f64;
        for i in 0..n {
            if kink[i] {
                continue;
            }
            let u = d.u(i, &x);
            if !(u > 0.0) {
                return None;
            }
            g += if plus[i] { u * u } else { 1.0 / (u * u) };
            let (g1, g2) = (h1(u, plus[i]), h2(u, plus[i]));
            for p in 0..3 {
                s[p] += g1 * d.alpha[i][p];
                for q in 0..3 {
                    hess[p][q] += g2 * d.alpha[i][p] * d.alpha[i][q];
                }
            }
        }
        if step == 0 {
            let ss = dot(&s, &s);
            if !(ss > 0.0) {
                return None;
            }
            kappa = dot(&gc, &s) / ss;
        }
        // F1 = κ s + Σ ηᵢαᵢ − ∇c, F2 = uᵢ − 1 (kinks), F3 = G − f̄²; unknowns Δx, κ, η.
        let mut a = [[0.0; MAX_DIM]; MAX_DIM];
        let mut r = [0.0; MAX_DIM];
        for p in 0..3 {
            for q in 0..3 {
                a[p][q] = kappa * hess[p][q];
            }
            a[p][3] = s[p];
            a[3][p] = s[p];
            r[p] = -(kappa * s[p] - gc[p]);
        }
        a[0][0] += 2.0;
        a[1][1] += 2.0;
        r[3] = level - g;
        let mut dim = 4;
        let mut rows = [usize::MAX; MAX_DIM];
        for i in 0..n {
            if kink[i] {
                for p in 0..3 {
                    a[p][dim] = d.alpha[i][p];
                    a[dim][p] = d.alpha[i][p];
                    r[p] -= eta[i] * d.alpha[i][p];
                }
                r[dim] = 1.0 - d.u(i, &x);
                rows[dim] = i;
                dim += 1;
            }
        }
        if !solve_dense(&mut a, &mut r, dim) {
            return None;
        }
        for p in 0..3 {
            x[p] += r[p];
        }
        kappa += r[3];
        for k in 4..dim {
            eta[rows[k]] += r[k];
        }
        let size = 1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if r[..3].iter().all(|v| v.abs() <= STEP_TOL * size) {
            converged = true;
            break;
        }
    }
    if !converged || !(kappa > 0.0) {
        return None;
    }
    // The certificate, from scratch at x: sides kept, kinks at 1 with |ηᵢ| ≤ 2κ, G = f̄²,
    // and κ·g = ∇c.
    let gc = grad_c(&x);
    let mut res = [-gc[0], -gc[1], -gc[2]];
    let mut scale = 1.0 + gc[0].abs() + gc[1].abs();
    let mut g = 0.0;
    for i in 0..n {
        let u = d.u(i, &x);
        if !(u > 0.0) {
            return None;
        }
        g += h(u);
        let v = if kink[i] {
            if (u - 1.0).abs() > CERT_TOL || eta[i].abs() > (2.0 + CERT_TOL) * kappa {
                return None;
            }
            eta[i]
        } else {
            if (u - 1.0) * if plus[i] { 1.0 } else { -1.0 } < -CERT_TOL {
                return None;
            }
            kappa * h1(u, plus[i])
        };
        for p in 0..3 {
            res[p] += v * d.alpha[i][p];
            scale += (v * d.alpha[i][p]).abs();
        }
    }
    let ok = res.iter().all(|v| v.abs() <= CERT_TOL * scale)
        && (g - level).abs() <= 1e-13 * level
        && x.iter().all(|v| v.is_finite());
    ok.then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Formulation, Penalty};
    use crate::conic::{self, ShapeKey};
    use crate::ipm::Settings;
    use cv2x_rss_model::Position;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A road snapshot: 3–8 RSUs on both sides of a road (every fourth layout nearly
    /// collinear, all on one side), the vehicle on the road, β² the true squared range
    /// with 2–6 dB of log-normal shadowing (γ = 3: β² = d²·10^(−e/15)).
    fn instance(rng: &mut ChaCha8Rng) -> (Instance, bool) {
        let n = rng.random_range(3..=8usize);
        let one_side = rng.random_range(0..4) == 0;
        let rsus: Vec<Position> = (0..n)
            .map(|i| {
                let side = if one_side || i % 2 == 0 { -1.0 } else { 15.0 };
                Position::new(60.0 * i as f64 + rng.random_range(-10.0..10.0), side + rng.random_range(-0.5..0.5))
            })
            .collect();
        let truth = Position::new(rng.random_range(-20.0..60.0 * n as f64), rng.random_range(0.0..14.0));
        let sigma = rng.random_range(2.0..6.0);
        let readings: Vec<(Position, f64, f64)> = rsus
            .iter()
            .map(|p| {
                let e: f64 = sigma
                    * (rng.random_range(-1.0..1.0f64) + rng.random_range(-1.0..1.0) + rng.random_range(-1.0..1.0));
                (*p, -70.0, nalgebra::distance_squared(p, &truth).max(1.0) * 10f64.powf(-e / 15.0))
            })
            .collect();
        (Instance::from_readings(readings.into_iter()).unwrap(), one_side)
    }

    /// The interior-point method's point, if it reaches `Solved` at 1e-10.
    fn ipm(inst: &Instance, bound: Option<f64>) -> Option<[f64; 3]> {
        let p = crate::dedicated::solve_general(inst, Penalty::L2, bound, &Settings::new(1e-10, 200), false);
        matches!(p.outcome.status, clarabel::solver::SolverStatus::Solved).then_some([p.theta[0], p.theta[1], p.tau])
    }

    /// Clarabel's point, if it reaches `Solved` at 1e-10.
    fn clarabel(inst: &Instance, bound: Option<f64>) -> Option<[f64; 3]> {
        let key = ShapeKey {
            formulation: Formulation::SecondOrderCone,
            penalty: Penalty::L2,
            readings: inst.len(),
            tie_break: bound.is_some(),
            tolerance_bits: 1e-10f64.to_bits(),
            max_iterations: 200,
        };
        let raw = conic::solve_fresh(&crate::socp::build(inst, Penalty::L2, bound), &key).unwrap();
        let (theta, tau) = crate::socp::unpack(&raw.x);
        matches!(raw.status, clarabel::solver::SolverStatus::Solved).then_some([theta[0], theta[1], tau])
    }

    fn value(inst: &Instance, x: &[f64; 3]) -> f64 {
        Data::new(inst).unwrap().objective(x).sqrt()
    }

    #[test]
    fn the_exact_optimum_agrees_with_the_interior_point_method_and_clarabel() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (mut certified, mut total, mut on_paraboloid) = (0, 0, 0);
        for k in 0..1500 {
            let (inst, one_side) = instance(&mut rng);
            total += 1;
            let Some(opt) = solve_first(&inst) else { continue };
            certified += 1;
            on_paraboloid += usize::from(opt.pattern.on_paraboloid);
            let others = [("ipm", ipm(&inst, None)), ("clarabel", clarabel(&inst, None))];
            for (name, other) in others.into_iter().filter_map(|(n, o)| o.map(|o| (n, o))) {
                let (f, g) = (value(&inst, &opt.x), value(&inst, &other));
                // The other point is feasible to 1e-10, so it may undercut the optimum by
                // about that much; the values agree to 1e-7 relative (the target).
                assert!(
                    f <= g * (1.0 + 1e-8),
                    "instance {k}: exact {f} above {name} {g}, gaps {} {}",
                    gap(&opt.x),
                    gap(&other)
                );
                assert!((f - g).abs() <= 1e-7 * g, "instance {k}: exact {f} vs {name} {g}");
                // The optimum is unique off collinear layouts: the same point (normalized
                // units, ~ the interior-point method's √tolerance at a kink).
                let d = (0..2).map(|p| (opt.x[p] - other[p]).abs()).fold(0.0, f64::max);
                assert!(one_side || d < 1e-4, "instance {k}: points {:?} vs {name} {other:?}", opt.x);
            }
        }
        // Fallbacks are allowed, but they must stay rare for the solver to be worth it.
        eprintln!("first program: {certified} of {total} certified");
        // A quarter of this family is nearly collinear (the hardest case); on it and on
        // flat optima the method may give up, and the interior-point method answers.
        assert!(certified * 100 >= 85 * total, "{certified} of {total} certified");
        assert!(on_paraboloid > 50 && total - on_paraboloid > 50, "both kinds: {on_paraboloid} on the paraboloid");
    }

    #[test]
    fn the_tie_break_point_agrees_with_the_interior_point_method_and_clarabel() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (mut certified, mut asked) = (0, 0);
        for k in 0..1500 {
            let (inst, one_side) = instance(&mut rng);
            let Some(opt) = solve_first(&inst) else { continue };
            if gap(&opt.x) <= 1e-7 {
                continue;
            }
            asked += 1;
            let bound = value(&inst, &opt.x) * (1.0 + 1e-7);
            let Some(x) = solve_tie_break(&inst, &opt, bound) else { continue };
            certified += 1;
            let others = [("ipm", ipm(&inst, Some(bound))), ("clarabel", clarabel(&inst, Some(bound)))];
            for (name, other) in others.into_iter().filter_map(|(n, o)| o.map(|o| (n, o))) {
                let (f, g) = (gap(&x), gap(&other));
                // The maximum of the gap over {G ≤ f̄²}: no feasible reference beats it.
                // A reference may overstep the bound by its tolerance (G/f̄² − 1 up to
                // ~1e-11 seen), and on a set of radius ~√δ the gap moves ~100 times
                // faster than G/f̄² there, so the two-sided test is 1e-5 relative; the
                // position test below is the sharp one.
                let dd = Data::new(&inst).unwrap();
                if dd.objective(&other) <= bound * bound {
                    assert!(f >= g - 1e-12, "instance {k}: exact gap {f} below feasible {name} {g}");
                }
                assert!((f - g).abs() <= 1e-5 * g.abs().max(1e-3), "instance {k}: gaps {f} vs {name} {g}");
                let d = (0..2).map(|p| (x[p] - other[p]).abs()).fold(0.0, f64::max);
                assert!(one_side || d < 1e-4, "instance {k}: points {x:?} vs {name} {other:?}");
            }
        }
        eprintln!("tie-break: {certified} of {asked} certified");
        assert!(asked > 50, "too few tie-break programs ({asked})");
        assert!(certified * 100 >= 90 * asked, "{certified} of {asked} tie-break programs certified");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
        /// A certified point is feasible and no feasible neighbour is better: moving θ
        /// (keeping the gap, or adding to it) never lowers G.
        #[test]
        fn a_certified_optimum_is_feasible_and_locally_unbeaten(
            seed in 0u64..1_000_000, dx in -1e-3f64..1e-3, dy in -1e-3f64..1e-3, dt in -1e-3f64..1e-3,
        ) {
            let (inst, _) = instance(&mut ChaCha8Rng::seed_from_u64(seed));
            if let Some(opt) = solve_first(&inst) {
                let d = Data::new(&inst).unwrap();
                let x = opt.x;
                let c = gap(&x);
                proptest::prop_assert!(c >= -1e-12 * (1.0 + x[2].abs()));
                proptest::prop_assert!((0..d.n).all(|i| d.u(i, &x) > 0.0));
                let g0 = d.objective(&x);
                let (t1, t2) = (x[0] + dx, x[1] + dy);
                let y = [t1, t2, t1 * t1 + t2 * t2 + (c + dt).max(0.0)];
                proptest::prop_assert!(d.objective(&y) >= g0 * (1.0 - 1e-12), "{} < {g0}", d.objective(&y));
            }
        }
    }
}
