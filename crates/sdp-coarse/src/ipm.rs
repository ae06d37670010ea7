//! A small dense primal–dual interior-point method for the cone programs of this crate.
//!
//! It solves `minimize cᵀx  s.t.  Ax + s = b, s ∈ K` — Clarabel's standard form with
//! P = 0 — for K a nonnegative orthant followed by second-order cones, the only cones
//! of the exact SOC form of Eq. 14/15 (see `socp`). Every problem of this crate has at
//! most a few dozen rows and variables, so the matrices are dense and the Newton system
//! is reduced to the normal equations $A^T W^{-2} A\,\Delta x = r$ (n × n, n = 5 for
//! ℓ∞) and factored by Cholesky.
//!
//! # Method
//! The infeasible-start path-following method with Nesterov–Todd scaling and Mehrotra's
//! predictor–corrector, as in CVXOPT's `conelp` (L. Vandenberghe, "The CVXOPT linear and
//! quadratic cone program solvers", 2010, §§ 4–6), without the homogeneous embedding:
//! the programs this crate poses always have a strictly feasible primal and a finite
//! attained optimum (see `dedicated`), so no infeasibility certificate is ever needed.
//!
//! - Start: x minimizes ‖Ax − b‖, z minimizes ‖z‖ subject to Aᵀz + c = 0, and both
//!   slacks are shifted into the cone interior (CVXOPT's default start).
//! - Scaling: per nonnegative row $w = \sqrt{s/z}$; per SOC block
//!   $W = \eta\begin{bmatrix}\bar w_0 & \bar w_1^T\\ \bar w_1 & I + \bar w_1\bar w_1^T/(1+\bar w_0)\end{bmatrix}$
//!   with $\eta = (s^TJs/z^TJz)^{1/4}$ and $\bar w = (\bar s + J\bar z)/(2\gamma)$ (the
//!   form of ECOS and Clarabel), so that $Wz = W^{-1}s = \lambda$.
//! - Stopping: the rules of Clarabel's defaults — relative primal and dual residuals at
//!   most `tol_feas`, and the duality gap sᵀz at most `tol_gap_abs` or, relative to the
//!   smaller of |cᵀx| and |bᵀz|, at most `tol_gap_rel`. If the iteration cap is hit or
//!   the method stalls, Clarabel's reduced tolerances (5·10⁻⁵ on the gap, 10⁻⁴ on the
//!   residuals) decide between `AlmostSolved` and a failure status.
//!
//! # Memory
//! All vectors live in a [`Workspace`] that each thread keeps (see `dedicated`): after
//! the first solve of a shape nothing is allocated.

// Dense linear algebra over several vectors at once reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use clarabel::solver::SolverStatus;

/// The data of one cone program, dense.
#[derive(Debug, Clone, Default)]
pub(crate) struct Problem {
    /// Variables.
    pub n: usize,
    /// Rows.
    pub m: usize,
    /// A, row-major (m × n).
    pub a: Vec<f64>,
    /// b (m).
    pub b: Vec<f64>,
    /// c (n).
    pub c: Vec<f64>,
    /// The number of nonnegative rows (the first rows).
    pub nonneg: usize,
    /// The dimensions of the second-order cones that follow, in row order.
    pub soc: Vec<usize>,
}

impl Problem {
    /// Clears the problem to an `m × n` zero program with `nonneg` nonnegative rows and no
    /// SOC block, keeping the allocations.
    pub fn reset(&mut self, m: usize, n: usize, nonneg: usize) {
        self.n = n;
        self.m = m;
        self.a.clear();
        self.a.resize(m * n, 0.0);
        self.b.clear();
        self.b.resize(m, 0.0);
        self.c.clear();
        self.c.resize(n, 0.0);
        self.nonneg = nonneg;
        self.soc.clear();
    }

    /// Sets A[row, col].
    #[inline]
    pub fn set(&mut self, row: usize, col: usize, value: f64) {
        self.a[row * self.n + col] = value;
    }
}

/// Tolerances and the iteration cap.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    /// Absolute duality-gap tolerance.
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance.
    pub tol_gap_rel: f64,
    /// Relative primal and dual residual tolerance.
    pub tol_feas: f64,
    /// Iteration cap.
    pub max_iter: u32,
}

impl Settings {
    /// All three tolerances equal to `tol` (as [`crate::SdpConfig::tolerance`] sets them).
    pub fn new(tol: f64, max_iter: u32) -> Self {
        Settings { tol_gap_abs: tol, tol_gap_rel: tol, tol_feas: tol, max_iter }
    }
}

/// Clarabel's reduced tolerances, the `AlmostSolved` criterion.
const REDUCED_GAP: f64 = 5e-5;
const REDUCED_FEAS: f64 = 1e-4;
/// The largest number of variables whose Newton steps are refined (stack buffers).
const MAX_REFINE_N: usize = 64;
/// Refinement steps per Newton solve.
const REFINE_STEPS: usize = 1;
/// Fraction of the step to the cone boundary taken (Clarabel's `max_step_fraction`).
const STEP_FRACTION: f64 = 0.99;

/// The outcome of a solve: the status and the iterations (the last iterate is in the
/// workspace, `x`, `s`, `z`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outcome {
    /// Termination status, in Clarabel's vocabulary.
    pub status: SolverStatus,
    /// Newton steps taken.
    pub iterations: u32,
}

/// Reusable vectors of the method.
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    /// Primal variables.
    pub x: Vec<f64>,
    /// Primal slacks.
    pub s: Vec<f64>,
    /// Dual variables.
    pub z: Vec<f64>,
    rx: Vec<f64>,
    rz: Vec<f64>,
    lam: Vec<f64>,
    /// Per nonnegative row, w = √(s/z).
    wnn: Vec<f64>,
    /// Per SOC block, W then W⁻¹ (k × k each, row-major), concatenated.
    wsoc: Vec<f64>,
    /// B = W⁻¹A (m × n).
    bmat: Vec<f64>,
    h: Vec<f64>,
    dx: Vec<f64>,
    ds: Vec<f64>,
    dz: Vec<f64>,
    dsa: Vec<f64>,
    dza: Vec<f64>,
    v: Vec<f64>,
    v2: Vec<f64>,
    rhs: Vec<f64>,
    xn: Vec<f64>,
}

fn fit(v: &mut Vec<f64>, len: usize) {
    v.clear();
    v.resize(len, 0.0);
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// y = A x.
fn mul_a(p: &Problem, x: &[f64], y: &mut [f64]) {
    for (r, yr) in y.iter_mut().enumerate().take(p.m) {
        *yr = dot(&p.a[r * p.n..(r + 1) * p.n], x);
    }
}

/// y = Aᵀ v.
fn mul_at(p: &Problem, v: &[f64], y: &mut [f64]) {
    y[..p.n].fill(0.0);
    for (r, &vr) in v.iter().enumerate().take(p.m) {
        if vr != 0.0 {
            for (yc, &a) in y.iter_mut().zip(&p.a[r * p.n..(r + 1) * p.n]) {
                *yc += a * vr;
            }
        }
    }
}

/// In-place Cholesky factor (lower, row-major) of the n × n matrix `h`; false if a pivot
/// is not positive.
fn cholesky(h: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = h[j * n + j];
        for k in 0..j {
            d -= h[j * n + k] * h[j * n + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        h[j * n + j] = d;
        for i in j + 1..n {
            let mut v = h[i * n + j];
            for k in 0..j {
                v -= h[i * n + k] * h[j * n + k];
            }
            h[i * n + j] = v / d;
        }
    }
    true
}

/// Solves L Lᵀ y = y in place.
fn chol_solve(l: &[f64], n: usize, y: &mut [f64]) {
    for i in 0..n {
        let mut v = y[i];
        for k in 0..i {
            v -= l[i * n + k] * y[k];
        }
        y[i] = v / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = y[i];
        for k in i + 1..n {
            v -= l[k * n + i] * y[k];
        }
        y[i] = v / l[i * n + i];
    }
}

/// The offsets of the SOC blocks' rows and of their matrices in `wsoc`.
fn blocks(p: &Problem) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    let mut row = p.nonneg;
    let mut off = 0;
    p.soc.iter().map(move |&k| {
        let out = (row, k, off);
        row += k;
        off += 2 * k * k;
        out
    })
}

/// The smallest "eigenvalue" of v in K: min vᵢ over the orthant, v₀ − ‖v₁‖ per SOC.
fn min_eig(p: &Problem, v: &[f64]) -> f64 {
    let mut e = v[..p.nonneg].iter().copied().fold(f64::INFINITY, f64::min);
    for (r, k, _) in blocks(p) {
        e = e.min(v[r] - norm(&v[r + 1..r + k]));
    }
    e
}

/// v += a·e, e the identity of K.
fn add_identity(p: &Problem, v: &mut [f64], a: f64) {
    v[..p.nonneg].iter_mut().for_each(|x| *x += a);
    for (r, _, _) in blocks(p) {
        v[r] += a;
    }
}

/// The largest α ≤ `amax` with v + αd ∈ K (v in its interior).
fn max_step(p: &Problem, v: &[f64], d: &[f64], amax: f64) -> f64 {
    let mut a = amax;
    for (vi, di) in v[..p.nonneg].iter().zip(&d[..p.nonneg]) {
        if *di < 0.0 {
            a = a.min(-vi / di);
        }
    }
    for (r, k, _) in blocks(p) {
        let (x, y) = (&v[r..r + k], &d[r..r + k]);
        // The smallest positive root of ⟨x + αy, J(x + αy)⟩ = 0, and of x₀ + αy₀ = 0.
        let jdot = |u: &[f64], w: &[f64]| u[0] * w[0] - dot(&u[1..], &w[1..]);
        let qa = jdot(y, y);
        let qb = 2.0 * jdot(x, y);
        let qc = jdot(x, x).max(0.0);
        if y[0] < 0.0 {
            a = a.min(-x[0] / y[0]);
        }
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 && !(qa >= 0.0 && qb >= 0.0) {
            let q = -0.5 * (qb + qb.signum() * disc.sqrt());
            for root in [if q != 0.0 { qc / q } else { f64::INFINITY }, if qa != 0.0 { q / qa } else { f64::INFINITY }]
            {
                if root >= 0.0 {
                    a = a.min(root);
                }
            }
        }
    }
    a.max(0.0)
}

/// u ∘ v (the Jordan product of K), into `out`.
fn jordan(p: &Problem, u: &[f64], v: &[f64], out: &mut [f64]) {
    for i in 0..p.nonneg {
        out[i] = u[i] * v[i];
    }
    for (r, k, _) in blocks(p) {
        out[r] = dot(&u[r..r + k], &v[r..r + k]);
        for j in r + 1..r + k {
            out[j] = u[r] * v[j] + v[r] * u[j];
        }
    }
}

/// Solves λ ∘ out = rhs for out.
fn jordan_div(p: &Problem, lam: &[f64], rhs: &[f64], out: &mut [f64]) {
    for i in 0..p.nonneg {
        out[i] = rhs[i] / lam[i];
    }
    for (r, k, _) in blocks(p) {
        let (l, q) = (&lam[r..r + k], &rhs[r..r + k]);
        let det = l[0] * l[0] - dot(&l[1..], &l[1..]);
        let x0 = (l[0] * q[0] - dot(&l[1..], &q[1..])) / det;
        out[r] = x0;
        for j in 1..k {
            out[r + j] = (q[j] - x0 * l[j]) / l[0];
        }
    }
}

/// out = W v (`inverse`: W⁻¹ v), blockwise.
fn apply_w(p: &Problem, ws: &Workspace, v: &[f64], out: &mut [f64], inverse: bool) {
    for i in 0..p.nonneg {
        out[i] = if inverse { v[i] / ws.wnn[i] } else { v[i] * ws.wnn[i] };
    }
    for (r, k, off) in blocks(p) {
        let m = &ws.wsoc[off + if inverse { k * k } else { 0 }..];
        for i in 0..k {
            out[r + i] = dot(&m[i * k..(i + 1) * k], &v[r..r + k]);
        }
    }
}

/// Computes the NT scaling at (s, z) and λ = W z. False if a point left the cone.
fn scaling(p: &Problem, ws: &mut Workspace) -> bool {
    for i in 0..p.nonneg {
        let (s, z) = (ws.s[i], ws.z[i]);
        if !(s > 0.0 && z > 0.0) {
            return false;
        }
        ws.wnn[i] = (s / z).sqrt();
        ws.lam[i] = (s * z).sqrt();
    }
    let mut wbar = [0.0f64; 64];
    for (r, k, off) in blocks(p) {
        let (s, z) = (&ws.s[r..r + k], &ws.z[r..r + k]);
        let sres = s[0] * s[0] - dot(&s[1..], &s[1..]);
        let zres = z[0] * z[0] - dot(&z[1..], &z[1..]);
        if !(sres > 0.0 && zres > 0.0 && s[0] > 0.0 && z[0] > 0.0) || k > wbar.len() {
            return false;
        }
        let (sn, zn) = (sres.sqrt(), zres.sqrt());
        let eta = (sn / zn).sqrt();
        let sz = dot(s, z) / (sn * zn);
        let gamma = ((1.0 + sz) / 2.0).sqrt();
        // w̄ = (s̄ + J z̄)/(2γ), s̄ = s/√(sᵀJs), z̄ = z/√(zᵀJz).
        wbar[0] = (s[0] / sn + z[0] / zn) / (2.0 * gamma);
        for j in 1..k {
            wbar[j] = (s[j] / sn - z[j] / zn) / (2.0 * gamma);
        }
        let (w, winv) = ws.wsoc[off..off + 2 * k * k].split_at_mut(k * k);
        // W = η [[w̄₀, w̄₁ᵀ], [w̄₁, I + w̄₁w̄₁ᵀ/(1 + w̄₀)]]; W⁻¹ the same with −w̄₁ and 1/η.
        for i in 0..k {
            for j in 0..k {
                let (v, sign) = match (i, j) {
                    (0, 0) => (wbar[0], 1.0),
                    (0, _) => (wbar[j], -1.0),
                    (_, 0) => (wbar[i], -1.0),
                    _ => (f64::from(u8::from(i == j)) + wbar[i] * wbar[j] / (1.0 + wbar[0]), 1.0),
                };
                w[i * k + j] = eta * v;
                winv[i * k + j] = sign * v / eta;
            }
        }
        for i in 0..k {
            ws.lam[r + i] = dot(&w[i * k..(i + 1) * k], &ws.z[r..r + k]);
        }
    }
    true
}

/// B = W⁻¹A (blockwise) and H = BᵀB = Aᵀ W⁻² A, factored in place. False if the
/// factorization fails.
///
/// Forming W⁻² itself would lose the small eigenvalues of the scaling to cancellation
/// near the optimum; BᵀB keeps them (CVXOPT's choice).
fn factor(p: &Problem, ws: &mut Workspace, regularize: f64) -> bool {
    let n = p.n;
    for i in 0..p.nonneg {
        let inv = 1.0 / ws.wnn[i];
        for c in 0..n {
            ws.bmat[i * n + c] = p.a[i * n + c] * inv;
        }
    }
    for (r, k, off) in blocks(p) {
        let winv = &ws.wsoc[off + k * k..off + 2 * k * k];
        for i in 0..k {
            for c in 0..n {
                ws.bmat[(r + i) * n + c] = (0..k).map(|l| winv[i * k + l] * p.a[(r + l) * n + c]).sum();
            }
        }
    }
    ws.h[..n * n].fill(0.0);
    for row in ws.bmat.chunks_exact(n).take(p.m) {
        for (c1, &a1) in row.iter().enumerate() {
            if a1 != 0.0 {
                for (c2, &a2) in row.iter().enumerate().take(c1 + 1) {
                    ws.h[c1 * n + c2] += a1 * a2;
                }
            }
        }
    }
    if regularize > 0.0 {
        let scale = (0..n).map(|i| ws.h[i * n + i]).fold(0.0, f64::max);
        for i in 0..n {
            ws.h[i * n + i] += regularize * scale.max(1.0);
        }
    }
    cholesky(&mut ws.h, n)
}

/// y = B x, B = W⁻¹A.
fn mul_b(p: &Problem, ws: &Workspace, x: &[f64], y: &mut [f64]) {
    for (r, yr) in y.iter_mut().enumerate().take(p.m) {
        *yr = dot(&ws.bmat[r * p.n..(r + 1) * p.n], x);
    }
}

/// y = Bᵀ v.
fn mul_bt(p: &Problem, ws: &Workspace, v: &[f64], y: &mut [f64]) {
    y[..p.n].fill(0.0);
    for (r, &vr) in v.iter().enumerate().take(p.m) {
        if vr != 0.0 {
            for (yc, &b) in y.iter_mut().zip(&ws.bmat[r * p.n..(r + 1) * p.n]) {
                *yc += b * vr;
            }
        }
    }
}

/// Solves the Newton system for the scaled complementarity right-hand side `ws.rhs`
/// (W⁻¹Δs + WΔz = rhs) with the residuals (rx, rz): Δx, Δs, Δz into dx, ds, dz.
///
/// With B = W⁻¹A and t = rhs + W⁻¹r_z: BᵀB Δx = −r_x − Bᵀt, WΔz = BΔx + t,
/// Δs = −r_z − AΔx.
fn newton(p: &Problem, ws: &mut Workspace) {
    let (n, m) = (p.n, p.m);
    let mut t = std::mem::take(&mut ws.v);
    let mut u = std::mem::take(&mut ws.v2);
    apply_w(p, ws, &ws.rz, &mut t, true);
    for i in 0..m {
        t[i] += ws.rhs[i];
    }
    let mut dx = std::mem::take(&mut ws.dx);
    let mut r0 = std::mem::take(&mut ws.xn);
    mul_bt(p, ws, &t, &mut r0);
    for i in 0..n {
        r0[i] = -ws.rx[i] - r0[i];
        dx[i] = r0[i];
    }
    chol_solve(&ws.h, n, &mut dx);
    // Iterative refinement against BᵀB applied as two products (the factor of the
    // explicitly formed BᵀB is the least accurate part near the optimum).
    let mut r = [0.0f64; MAX_REFINE_N];
    if n <= MAX_REFINE_N {
        for _ in 0..REFINE_STEPS {
            mul_b(p, ws, &dx, &mut u);
            mul_bt(p, ws, &u, &mut r[..n]);
            for i in 0..n {
                r[i] = r0[i] - r[i];
            }
            chol_solve(&ws.h, n, &mut r[..n]);
            for i in 0..n {
                dx[i] += r[i];
            }
        }
    }
    mul_b(p, ws, &dx, &mut u);
    for i in 0..m {
        u[i] += t[i];
    }
    let mut dz = std::mem::take(&mut ws.dz);
    apply_w(p, ws, &u, &mut dz, true);
    ws.dz = dz;
    mul_a(p, &dx, &mut u);
    for i in 0..m {
        ws.ds[i] = -ws.rz[i] - u[i];
    }
    ws.dx = dx;
    ws.xn = r0;
    ws.v = t;
    ws.v2 = u;
}

/// Residuals, costs and the stopping quantities at the current iterate.
struct Progress {
    pres: f64,
    dres: f64,
    gap: f64,
    pcost: f64,
    dcost: f64,
}

impl Progress {
    fn meets(&self, gap_abs: f64, gap_rel: f64, feas: f64) -> bool {
        let denom = self.pcost.abs().min(self.dcost.abs());
        self.pres <= feas
            && self.dres <= feas
            && (self.gap <= gap_abs || self.gap <= gap_rel * denom || (self.pcost - self.dcost).abs() <= gap_abs)
    }
}

fn progress(p: &Problem, ws: &mut Workspace, bnorm: f64, cnorm: f64) -> Progress {
    let (n, m) = (p.n, p.m);
    let mut rx = std::mem::take(&mut ws.rx);
    let mut rz = std::mem::take(&mut ws.rz);
    mul_at(p, &ws.z, &mut rx);
    for i in 0..n {
        rx[i] += p.c[i];
    }
    mul_a(p, &ws.x, &mut rz);
    for i in 0..m {
        rz[i] += ws.s[i] - p.b[i];
    }
    let out = Progress {
        pres: norm(&rz[..m]) / bnorm.max(1.0),
        dres: norm(&rx[..n]) / cnorm.max(1.0),
        gap: dot(&ws.s[..m], &ws.z[..m]),
        pcost: dot(&p.c, &ws.x[..n]),
        dcost: -dot(&p.b, &ws.z[..m]),
    };
    ws.rx = rx;
    ws.rz = rz;
    out
}

/// Solves `p`; the iterate is left in `ws.x`, `ws.s`, `ws.z`.
pub(crate) fn solve(p: &Problem, ws: &mut Workspace, settings: &Settings) -> Outcome {
    let (n, m) = (p.n, p.m);
    let wlen: usize = p.soc.iter().map(|k| 2 * k * k).sum();
    for v in [
        &mut ws.s,
        &mut ws.z,
        &mut ws.rz,
        &mut ws.lam,
        &mut ws.ds,
        &mut ws.dz,
        &mut ws.dsa,
        &mut ws.dza,
        &mut ws.v,
        &mut ws.v2,
        &mut ws.rhs,
    ] {
        fit(v, m);
    }
    for v in [&mut ws.x, &mut ws.rx, &mut ws.dx, &mut ws.xn] {
        fit(v, n);
    }
    fit(&mut ws.wnn, p.nonneg);
    fit(&mut ws.wsoc, wlen);
    fit(&mut ws.h, n * n);
    fit(&mut ws.bmat, m * n);
    let fail = |status, iterations| Outcome { status, iterations };

    // Start (W = I): x = argmin ‖Ax − b‖, s = b − Ax; z = argmin ‖z‖ s.t. Aᵀz = −c.
    ws.wnn.fill(1.0);
    for (_, k, off) in blocks(p) {
        for part in 0..2 {
            let blk = &mut ws.wsoc[off + part * k * k..off + (part + 1) * k * k];
            blk.fill(0.0);
            for i in 0..k {
                blk[i * k + i] = 1.0;
            }
        }
    }
    if !factor(p, ws, 0.0) && !factor(p, ws, 1e-12) {
        return fail(SolverStatus::NumericalError, 0);
    }
    mul_at(p, &p.b, &mut ws.x);
    chol_solve(&ws.h, n, &mut ws.x);
    mul_a(p, &ws.x, &mut ws.s);
    for i in 0..m {
        ws.s[i] = p.b[i] - ws.s[i];
    }
    ws.xn.copy_from_slice(&p.c);
    chol_solve(&ws.h, n, &mut ws.xn);
    mul_a(p, &ws.xn, &mut ws.z);
    ws.z.iter_mut().for_each(|v| *v = -*v);
    for which in 0..2 {
        let v = if which == 0 { &mut ws.s } else { &mut ws.z };
        let t = -min_eig(p, v);
        if t >= -1e-8 * norm(v).max(1.0) {
            add_identity(p, v, 1.0 + t);
        }
    }

    let degree = (p.nonneg + p.soc.len()) as f64;
    let (bnorm, cnorm) = (norm(&p.b), norm(&p.c));
    let mut iterations = 0;
    loop {
        let pr = progress(p, ws, bnorm, cnorm);
        #[cfg(test)]
        if std::env::var_os("IPM_TRACE").is_some() {
            eprintln!(
                "it {iterations}: pres {:.2e} dres {:.2e} gap {:.2e} pcost {:.10} dcost {:.10}",
                pr.pres, pr.dres, pr.gap, pr.pcost, pr.dcost
            );
        }
        if !(pr.pres.is_finite() && pr.dres.is_finite() && pr.gap.is_finite()) {
            return fail(SolverStatus::NumericalError, iterations);
        }
        if pr.meets(settings.tol_gap_abs, settings.tol_gap_rel, settings.tol_feas) {
            return Outcome { status: SolverStatus::Solved, iterations };
        }
        let almost = pr.meets(REDUCED_GAP, REDUCED_GAP, REDUCED_FEAS);
        let stop = |status| Outcome { status: if almost { SolverStatus::AlmostSolved } else { status }, iterations };
        if iterations >= settings.max_iter {
            return stop(SolverStatus::MaxIterations);
        }
        if !scaling(p, ws) {
            return stop(SolverStatus::NumericalError);
        }
        if !factor(p, ws, 0.0) && !factor(p, ws, 1e-13) {
            return stop(SolverStatus::NumericalError);
        }
        // Predictor: λ∘(W⁻¹Δs + WΔz) = −λ∘λ, i.e. the right-hand side −λ.
        for i in 0..m {
            ws.rhs[i] = -ws.lam[i];
        }
        newton(p, ws);
        let a_aff = max_step(p, &ws.s, &ws.ds, 1.0).min(max_step(p, &ws.z, &ws.dz, 1.0));
        let mut gap_aff = 0.0;
        for i in 0..m {
            gap_aff += (ws.s[i] + a_aff * ws.ds[i]) * (ws.z[i] + a_aff * ws.dz[i]);
        }
        let sigma = (gap_aff.max(0.0) / pr.gap).clamp(0.0, 1.0).powi(3);
        let mu = pr.gap / degree;
        // Corrector: λ∘(W⁻¹Δs + WΔz) = σμe − λ∘λ − (W⁻¹Δs_a)∘(WΔz_a).
        let (mut dsa, mut dza) = (std::mem::take(&mut ws.dsa), std::mem::take(&mut ws.dza));
        apply_w(p, ws, &ws.ds, &mut dsa, true);
        apply_w(p, ws, &ws.dz, &mut dza, false);
        let mut rhs = std::mem::take(&mut ws.rhs);
        jordan(p, &dsa, &dza, &mut rhs);
        jordan(p, &ws.lam, &ws.lam, &mut dsa);
        for i in 0..m {
            rhs[i] = -rhs[i] - dsa[i];
        }
        add_identity(p, &mut rhs, sigma * mu);
        jordan_div(p, &ws.lam, &rhs, &mut dza);
        rhs.copy_from_slice(&dza);
        ws.rhs = rhs;
        ws.dsa = dsa;
        ws.dza = dza;
        newton(p, ws);
        let amax = max_step(p, &ws.s, &ws.ds, 1.0 / STEP_FRACTION).min(max_step(p, &ws.z, &ws.dz, 1.0 / STEP_FRACTION));
        let alpha = (STEP_FRACTION * amax).min(1.0);
        if alpha.is_nan() || alpha <= 1e-10 {
            return stop(SolverStatus::InsufficientProgress);
        }
        for i in 0..n {
            ws.x[i] += alpha * ws.dx[i];
        }
        for i in 0..m {
            ws.s[i] += alpha * ws.ds[i];
            ws.z[i] += alpha * ws.dz[i];
        }
        iterations += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scaling_maps_z_and_s_to_the_same_point() {
        // One SOC(3) block and one nonnegative row.
        let mut p = Problem::default();
        p.reset(4, 1, 1);
        p.soc.push(3);
        let mut ws = Workspace::default();
        fit(&mut ws.s, 4);
        fit(&mut ws.z, 4);
        fit(&mut ws.lam, 4);
        fit(&mut ws.wnn, 1);
        fit(&mut ws.wsoc, 18);
        ws.s.copy_from_slice(&[2.0, 3.0, 1.0, -0.5]);
        ws.z.copy_from_slice(&[0.5, 1.5, 0.2, 1.0]);
        assert!(scaling(&p, &mut ws));
        let (mut wz, mut wis) = (vec![0.0; 4], vec![0.0; 4]);
        apply_w(&p, &ws, &ws.z, &mut wz, false);
        apply_w(&p, &ws, &ws.s, &mut wis, true);
        for i in 0..4 {
            assert!((wz[i] - wis[i]).abs() < 1e-12, "{wz:?} {wis:?}");
            assert!((wz[i] - ws.lam[i]).abs() < 1e-12);
        }
        // W² z = s: W (W z) = W λ = s.
        let mut wl = vec![0.0; 4];
        apply_w(&p, &ws, &ws.lam, &mut wl, false);
        for i in 0..4 {
            assert!((wl[i] - ws.s[i]).abs() < 1e-12, "{wl:?}");
        }
    }

    #[test]
    fn jordan_division_inverts_the_jordan_product() {
        let mut p = Problem::default();
        p.reset(5, 1, 2);
        p.soc.push(3);
        let lam = [1.0, 2.0, 3.0, 0.5, -1.0];
        let x = [0.3, -0.7, 1.1, 2.0, 0.4];
        let mut r = [0.0; 5];
        jordan(&p, &lam, &x, &mut r);
        let mut back = [0.0; 5];
        jordan_div(&p, &lam, &r, &mut back);
        for i in 0..5 {
            assert!((back[i] - x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_small_socp_reaches_its_known_optimum() {
        // minimize x₁ + x₂ s.t. ‖(x₁, x₂)‖ ≤ 1 (optimum −√2 at −(1, 1)/√2), x₁ ≥ −0.9.
        let mut p = Problem::default();
        p.reset(4, 2, 1);
        p.soc.push(3);
        p.c.copy_from_slice(&[1.0, 1.0]);
        // Row 0: x₁ ≥ −0.9 → b − Ax = 0.9 + x₁ ⇒ A = −1, b = 0.9.
        p.set(0, 0, -1.0);
        p.b[0] = 0.9;
        // SOC: (1, x₁, x₂) ⇒ rows b − Ax = (1, x₁, x₂).
        p.b[1] = 1.0;
        p.set(2, 0, -1.0);
        p.set(3, 1, -1.0);
        let mut ws = Workspace::default();
        let out = solve(&p, &mut ws, &Settings::new(1e-10, 50));
        assert_eq!(out.status, SolverStatus::Solved);
        let r = -(0.5f64).sqrt();
        assert!((ws.x[0] - r).abs() < 1e-7 && (ws.x[1] - r).abs() < 1e-7, "{:?}", ws.x);
        // The same with the orthant constraint active: x₁ ≥ −0.5.
        p.b[0] = 0.5;
        let out = solve(&p, &mut ws, &Settings::new(1e-10, 50));
        assert_eq!(out.status, SolverStatus::Solved);
        assert!((ws.x[0] + 0.5).abs() < 1e-7 && (ws.x[1] + 0.75f64.sqrt()).abs() < 1e-7, "{:?}", ws.x);
    }
}
