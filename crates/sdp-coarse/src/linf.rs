//! The fixed-shape interior-point solver of the ℓ∞ program of Eq. 14/15 (the default
//! configuration): the method of `ipm`, step for step, specialised to the one shape the
//! ℓ∞ program and its tie-break program have, with every array on the stack.
//!
//! # The shape
//! After the exact rewritings of `socp` the ℓ∞ program has NV = 5 variables
//! x = (θ₁, θ₂, τ, t, m) (NV = 6 for the tie-break program, plus the gap g) and, in row
//! order,
//!
//! - 2N (+1) nonnegative rows `b_r − a_rᵀx ≥ 0`: t − uᵢ, uᵢ − m (and f̄ − t), each with
//!   at most four nonzeros, uᵢ = (τ − 2φᵢᵀθ + kᵢ)/βᵢ² (Eq. 14, affine part, μᵢ = t);
//! - one SOC(3) block (m + t, m − t, 2): m·t ≥ 1 (Eq. 15 for every reading at once);
//! - one SOC(4) block ((τ − g + 1)/2, (τ − g − 1)/2, θ₁, θ₂): τ − g ≥ ‖θ‖² (Eq. 14, the
//!   3×3 LMI).
//!
//! Whatever N, the normal matrix H = AᵀW⁻²A is NV × NV. It is formed directly: a
//! nonnegative row contributes (z_r/s_r)·a_r a_rᵀ (its W is the scalar √(s_r/z_r)), the
//! two SOC blocks B_kᵀB_k with B_k = W_k⁻¹A_k (3 and 4 rows; forming W_k⁻² instead would
//! lose its small eigenvalues to cancellation near the optimum, see `ipm::factor`). H is
//! factored by an unrolled Cholesky; the corrector's Newton solve gets one step of
//! iterative refinement (against B applied as two products, as in `ipm`), the
//! predictor's none (its direction only sets the centring σ and the second-order term of
//! the corrector, so its accuracy does not reach the iterate).
//!
//! # Exact answers
//! Before any iteration, [`solve_instance`] tries the exact methods: [`three_planes`]
//! (three readings, value 1), then `active_set::solve` (the first program) or
//! `active_set::tie_break` (the tie-break program), which solve the program without
//! iterations and certify their answer; the interior-point method runs only when they
//! return None. Inside it, two shortcuts still return the exact optimum instead of an
//! iterate, each only after checking the optimality conditions on the computed point:
//! `exact_from_slacks` (a vertex of four rows or a zero-gap point of three or two rows,
//! from the smallest slacks, from the first iteration of the first program) and
//! [`gap_maximizer`] (the tie-break program, from the second iteration).
//!
//! # Memory
//! A [`Program`] holds at most [`MAX_READINGS`] readings in fixed arrays (≈ 4 KB on the
//! stack); a solve allocates nothing. Larger snapshots go to the general `ipm` solver
//! (see `dedicated::solve`).

// Dense linear algebra over several arrays at once reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use clarabel::solver::SolverStatus;

use crate::instance::Instance;
use crate::ipm::{Outcome, Settings};

/// The largest snapshot the fixed-shape solver takes (RSUs heard at one instant; the
/// paper's scenarios have 3–10).
pub(crate) const MAX_READINGS: usize = 16;
/// Nonnegative rows: 2N plus the tie-break program's bound row.
const MAX_NN: usize = 2 * MAX_READINGS + 1;
/// All rows: the nonnegative ones, SOC(3), SOC(4).
const MAX_ROWS: usize = MAX_NN + 7;

const THETA1: usize = 0;
const THETA2: usize = 1;
const TAU: usize = 2;
const T: usize = 3;
const M: usize = 4;
/// The gap variable of the tie-break program.
const G: usize = 5;

/// Clarabel's reduced tolerances, the `AlmostSolved` criterion (as `ipm`).
const REDUCED_GAP: f64 = 5e-5;
const REDUCED_FEAS: f64 = 1e-4;
/// Fraction of the step to the cone boundary taken (Clarabel's `max_step_fraction`).
const STEP_FRACTION: f64 = 0.99;

/// The ℓ∞ program (NV = 5) or its tie-break program (NV = 6) in fixed arrays, by its
/// structure rather than as a dense A: rows `0..n` are t − uᵢ ≥ 0, rows `n..2n` are
/// uᵢ − m ≥ 0 with uᵢ = ρᵢᵀ(θ₁, θ₂, τ) + κᵢ, row `2n` (tie-break program only) is
/// f̄ − t ≥ 0; then the SOC(3) and SOC(4) blocks as dense rows `b_r − a_rᵀx`; objective
/// cᵀx. `Program::dense` (tests only) writes the dense A and b (the tests compare them with the
/// general builder's).
#[derive(Debug, Clone)]
pub(crate) struct Program<const NV: usize> {
    /// The number of readings n.
    pub n: usize,
    /// The number of nonnegative rows, 2n or 2n + 1.
    pub nn: usize,
    /// ρᵢ = (−2φᵢ, 1)/βᵢ².
    pub rho: [[f64; 3]; MAX_READINGS],
    /// κᵢ = ‖φᵢ‖²/βᵢ².
    pub kappa: [f64; MAX_READINGS],
    /// φᵢ' (for the closed forms of `zero_gap`, which evaluate uᵢ without cancellation).
    pub phi: [[f64; 2]; MAX_READINGS],
    /// βᵢ'².
    pub beta2: [f64; MAX_READINGS],
    /// f̄ of the tie-break program's bound row.
    pub bound: f64,
    /// The SOC(3) then SOC(4) rows of A.
    pub asoc: [[f64; NV]; 7],
    /// Their b.
    pub bsoc: [f64; 7],
    /// c.
    pub c: [f64; NV],
}

impl<const NV: usize> Program<NV> {
    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.nn + 7
    }

    /// b.
    fn b(&self) -> [f64; MAX_ROWS] {
        let mut b = [0.0; MAX_ROWS];
        let n = self.n;
        for i in 0..n {
            b[i] = -self.kappa[i];
            b[n + i] = self.kappa[i];
        }
        if self.nn > 2 * n {
            b[2 * n] = self.bound;
        }
        b[self.nn..self.nn + 7].copy_from_slice(&self.bsoc);
        b
    }

    /// Rows `0..nn` of A x.
    #[inline(always)]
    fn nn_ax(&self, x: &[f64; NV], out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let r = self.rho[i][0] * x[THETA1] + self.rho[i][1] * x[THETA2] + self.rho[i][2] * x[TAU];
            out[i] = r - x[T];
            out[n + i] = x[M] - r;
        }
        if self.nn > 2 * n {
            out[2 * n] = x[T];
        }
    }

    /// A x, all rows.
    #[inline(always)]
    fn ax(&self, x: &[f64; NV], out: &mut [f64]) {
        self.nn_ax(x, out);
        for (o, a) in out[self.nn..self.nn + 7].iter_mut().zip(&self.asoc) {
            *o = dot(a, x);
        }
    }

    /// Σ over rows `0..nn` of a_r·(f_r v_r) (f = 1 if `scale` is None).
    #[inline(always)]
    fn nn_atv(&self, v: &[f64], scale: Option<&[f64]>) -> [f64; NV] {
        let n = self.n;
        let mut y = [0.0; NV];
        let f = |r: usize| scale.map_or(v[r], |s| v[r] * s[r]);
        let (mut st, mut sm) = (0.0, 0.0);
        for i in 0..n {
            let (up, lo) = (f(i), f(n + i));
            let w = up - lo;
            y[THETA1] += self.rho[i][0] * w;
            y[THETA2] += self.rho[i][1] * w;
            y[TAU] += self.rho[i][2] * w;
            st -= up;
            sm += lo;
        }
        if self.nn > 2 * n {
            st += f(2 * n);
        }
        y[T] += st;
        y[M] += sm;
        y
    }

    /// Aᵀ v, all rows.
    #[inline(always)]
    fn atv(&self, v: &[f64]) -> [f64; NV] {
        let mut y = self.nn_atv(v, None);
        for (a, &vi) in self.asoc.iter().zip(&v[self.nn..self.nn + 7]) {
            for c in 0..NV {
                y[c] += a[c] * vi;
            }
        }
        y
    }

    /// The dense A (row-major, rows × NV) and b of this program.
    #[cfg(test)]
    fn dense(&self) -> (Vec<f64>, Vec<f64>) {
        let m = self.rows();
        let mut a = vec![0.0; m * NV];
        for c in 0..NV {
            let mut e = [0.0; NV];
            e[c] = 1.0;
            let mut col = [0.0; MAX_ROWS];
            self.ax(&e, &mut col);
            for r in 0..m {
                a[r * NV + c] = col[r];
            }
        }
        (a, self.b()[..m].to_vec())
    }
}

/// Writes the ℓ∞ program of `socp::build(inst, LInf, bound)` into fixed arrays; `NV`
/// must be 5 without a bound and 6 with one (the tests compare the two builders entry for
/// entry). None if the snapshot has more than [`MAX_READINGS`] readings.
pub(crate) fn build<const NV: usize>(inst: &Instance, bound: Option<f64>) -> Option<Program<NV>> {
    let n = inst.len();
    if n > MAX_READINGS || NV != 5 + usize::from(bound.is_some()) {
        return None;
    }
    let nn = 2 * n + usize::from(bound.is_some());
    let mut p = Program {
        n,
        nn,
        rho: [[0.0; 3]; MAX_READINGS],
        kappa: [0.0; MAX_READINGS],
        phi: [[0.0; 2]; MAX_READINGS],
        beta2: [0.0; MAX_READINGS],
        bound: bound.unwrap_or(0.0),
        asoc: [[0.0; NV]; 7],
        bsoc: [0.0; 7],
        c: [0.0; NV],
    };
    for (i, (phi, &b2)) in inst.phi.iter().zip(&inst.beta2).enumerate() {
        // uᵢ = ρᵢᵀ(θ, τ) + κᵢ (`socp::push_ratio`): t − uᵢ has A row (ρᵢ, −1 at t) and
        // b = −κᵢ; uᵢ − m has A row (−ρᵢ, +1 at m) and b = κᵢ.
        p.rho[i] = [-2.0 * phi[0] / b2, -2.0 * phi[1] / b2, 1.0 / b2];
        p.kappa[i] = (phi[0] * phi[0] + phi[1] * phi[1]) / b2;
        p.phi[i] = *phi;
        p.beta2[i] = b2;
    }
    // SOC(3): (m + t, m − t, 2).
    (p.asoc[0][M], p.asoc[0][T]) = (-1.0, -1.0);
    (p.asoc[1][M], p.asoc[1][T]) = (-1.0, 1.0);
    p.bsoc[2] = 2.0;
    // SOC(4): ((τ − g + 1)/2, (τ − g − 1)/2, θ₁, θ₂).
    p.asoc[3][TAU] = -0.5;
    p.asoc[4][TAU] = -0.5;
    p.asoc[5][THETA1] = -1.0;
    p.asoc[6][THETA2] = -1.0;
    (p.bsoc[3], p.bsoc[4]) = (0.5, -0.5);
    if bound.is_some() {
        p.asoc[3][G] = 0.5;
        p.asoc[4][G] = 0.5;
        p.c[G] = -1.0;
    } else {
        p.c[T] = 1.0;
    }
    Some(p)
}

#[inline(always)]
fn dot<const K: usize>(a: &[f64; K], b: &[f64; K]) -> f64 {
    let mut s = 0.0;
    for i in 0..K {
        s += a[i] * b[i];
    }
    s
}

/// The Nesterov–Todd scaling of one SOC(K) block: W and W⁻¹ (dense, symmetric).
#[derive(Debug, Clone, Copy)]
struct SocScaling<const K: usize> {
    w: [[f64; K]; K],
    winv: [[f64; K]; K],
}

impl<const K: usize> SocScaling<K> {
    const IDENTITY: Self = {
        let mut w = [[0.0; K]; K];
        let mut i = 0;
        while i < K {
            w[i][i] = 1.0;
            i += 1;
        }
        SocScaling { w, winv: w }
    };

    /// W at (s, z), both in the cone's interior (else None); λ = W z into `lam`.
    #[inline(always)]
    fn new(s: &[f64; K], z: &[f64; K], lam: &mut [f64; K]) -> Option<Self> {
        let mut sres = s[0] * s[0];
        let mut zres = z[0] * z[0];
        for j in 1..K {
            sres -= s[j] * s[j];
            zres -= z[j] * z[j];
        }
        if !(sres > 0.0 && zres > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
            return None;
        }
        let (sn, zn) = (sres.sqrt(), zres.sqrt());
        let eta = (sn / zn).sqrt();
        let gamma = ((1.0 + dot(s, z) / (sn * zn)) / 2.0).sqrt();
        // w̄ = (s̄ + J z̄)/(2γ), s̄ = s/√(sᵀJs), z̄ = z/√(zᵀJz).
        let mut wbar = [0.0; K];
        wbar[0] = (s[0] / sn + z[0] / zn) / (2.0 * gamma);
        for j in 1..K {
            wbar[j] = (s[j] / sn - z[j] / zn) / (2.0 * gamma);
        }
        // W = η [[w̄₀, w̄₁ᵀ], [w̄₁, I + w̄₁w̄₁ᵀ/(1 + w̄₀)]]; W⁻¹ the same with −w̄₁ and 1/η.
        let mut out = SocScaling { w: [[0.0; K]; K], winv: [[0.0; K]; K] };
        let inv1 = 1.0 / (1.0 + wbar[0]);
        let inv_eta = 1.0 / eta;
        for i in 0..K {
            for j in 0..K {
                let (v, sign) = match (i, j) {
                    (0, 0) => (wbar[0], 1.0),
                    (0, _) => (wbar[j], -1.0),
                    (_, 0) => (wbar[i], -1.0),
                    _ => (f64::from(u8::from(i == j)) + wbar[i] * wbar[j] * inv1, 1.0),
                };
                out.w[i][j] = eta * v;
                out.winv[i][j] = sign * v * inv_eta;
            }
        }
        for i in 0..K {
            lam[i] = dot(&out.w[i], z);
        }
        Some(out)
    }

    #[inline(always)]
    fn apply(m: &[[f64; K]; K], v: &[f64; K]) -> [f64; K] {
        let mut out = [0.0; K];
        for i in 0..K {
            out[i] = dot(&m[i], v);
        }
        out
    }
}

/// A fixed-size block of a row vector.
#[inline(always)]
fn block<const K: usize>(v: &[f64], at: usize) -> &[f64; K] {
    // `at + K ≤ MAX_ROWS` for both blocks of every program (rows() ≤ MAX_ROWS).
    v[at..at + K].try_into().unwrap_or(&[0.0; K])
}

#[inline(always)]
fn set_block<const K: usize>(v: &mut [f64], at: usize, x: &[f64; K]) {
    v[at..at + K].copy_from_slice(x);
}

/// The scaling of the whole cone: per nonnegative row w = √(s/z) (stored as 1/w), the
/// two SOC blocks, and B = W⁻¹A of the SOC rows.
struct Scaling<const NV: usize> {
    winv_nn: [f64; MAX_NN],
    soc3: SocScaling<3>,
    soc4: SocScaling<4>,
    /// B rows of the SOC(3) then SOC(4) block.
    bsoc: [[f64; NV]; 7],
}

/// The iterate and the work vectors of one solve.
struct State<const NV: usize> {
    x: [f64; NV],
    s: [f64; MAX_ROWS],
    z: [f64; MAX_ROWS],
    lam: [f64; MAX_ROWS],
    rx: [f64; NV],
    rz: [f64; MAX_ROWS],
    /// The Cholesky factor of H (lower, row-major).
    l: [[f64; NV]; NV],
}

/// Cholesky of the symmetric `h` (lower triangle read) into `l`; false if a pivot is not
/// positive and finite.
#[inline(always)]
fn cholesky<const NV: usize>(h: &[[f64; NV]; NV], l: &mut [[f64; NV]; NV]) -> bool {
    for j in 0..NV {
        let mut d = h[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        l[j][j] = d;
        let inv = 1.0 / d;
        for i in j + 1..NV {
            let mut v = h[i][j];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v * inv;
        }
    }
    true
}

/// Solves L Lᵀ y = r.
#[inline(always)]
fn chol_solve<const NV: usize>(l: &[[f64; NV]; NV], r: &[f64; NV]) -> [f64; NV] {
    let mut y = *r;
    for i in 0..NV {
        let mut v = y[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v / l[i][i];
    }
    for i in (0..NV).rev() {
        let mut v = y[i];
        for k in i + 1..NV {
            v -= l[k][i] * y[k];
        }
        y[i] = v / l[i][i];
    }
    y
}

/// H = Σ_nn a_r a_rᵀ/w_r² + Σ_soc BᵀB, plus `regularize`·max(diag H, 1) on the diagonal,
/// factored into `l`. The two nonnegative rows of reading i share ±ρᵢ, so they add
/// (d_up + d_lo)·ρᵢρᵢᵀ to the (θ, τ) block, −d_up·ρᵢ to the t column, −d_lo·ρᵢ to the m
/// column (d = 1/w²) and d_up, d_lo to the diagonal at t, m.
fn factor<const NV: usize>(p: &Program<NV>, sc: &Scaling<NV>, l: &mut [[f64; NV]; NV], regularize: f64) -> bool {
    let mut h = [[0.0; NV]; NV];
    let n = p.n;
    let (mut tt, mut mm) = (0.0, 0.0);
    for i in 0..n {
        let (du, dl) = (sc.winv_nn[i] * sc.winv_nn[i], sc.winv_nn[n + i] * sc.winv_nn[n + i]);
        let d = du + dl;
        let r = &p.rho[i];
        for c1 in 0..3 {
            let v = d * r[c1];
            for c2 in 0..=c1 {
                h[c1][c2] += v * r[c2];
            }
            h[T][c1] -= du * r[c1];
            h[M][c1] -= dl * r[c1];
        }
        tt += du;
        mm += dl;
    }
    if p.nn > 2 * n {
        tt += sc.winv_nn[2 * n] * sc.winv_nn[2 * n];
    }
    h[T][T] += tt;
    h[M][M] += mm;
    for b in &sc.bsoc {
        for c1 in 0..NV {
            for c2 in 0..=c1 {
                h[c1][c2] += b[c1] * b[c2];
            }
        }
    }
    if regularize > 0.0 {
        let scale = (0..NV).map(|i| h[i][i]).fold(1.0, f64::max);
        for i in 0..NV {
            h[i][i] += regularize * scale;
        }
    }
    cholesky(&h, l)
}

/// B = W⁻¹A of the SOC rows.
fn soc_b<const NV: usize>(p: &Program<NV>, sc: &mut Scaling<NV>) {
    for i in 0..3 {
        let mut row = [0.0; NV];
        for k in 0..3 {
            let w = sc.soc3.winv[i][k];
            for c in 0..NV {
                row[c] += w * p.asoc[k][c];
            }
        }
        sc.bsoc[i] = row;
    }
    for i in 0..4 {
        let mut row = [0.0; NV];
        for k in 0..4 {
            let w = sc.soc4.winv[i][k];
            for c in 0..NV {
                row[c] += w * p.asoc[3 + k][c];
            }
        }
        sc.bsoc[3 + i] = row;
    }
}

/// out = W⁻¹ v (`inverse`) or W v, blockwise.
fn apply_w<const NV: usize>(p: &Program<NV>, sc: &Scaling<NV>, v: &[f64], out: &mut [f64], inverse: bool) {
    let nn = p.nn;
    if inverse {
        for i in 0..nn {
            out[i] = v[i] * sc.winv_nn[i];
        }
    } else {
        for i in 0..nn {
            out[i] = v[i] / sc.winv_nn[i];
        }
    }
    let (m3, m4) = if inverse { (&sc.soc3.winv, &sc.soc4.winv) } else { (&sc.soc3.w, &sc.soc4.w) };
    set_block(out, nn, &SocScaling::<3>::apply(m3, block(v, nn)));
    set_block(out, nn + 3, &SocScaling::<4>::apply(m4, block(v, nn + 3)));
}

/// Bᵀ v.
#[inline(always)]
fn mul_bt<const NV: usize>(p: &Program<NV>, sc: &Scaling<NV>, v: &[f64]) -> [f64; NV] {
    let mut y = p.nn_atv(v, Some(&sc.winv_nn));
    for (b, &vi) in sc.bsoc.iter().zip(&v[p.nn..p.nn + 7]) {
        for c in 0..NV {
            y[c] += b[c] * vi;
        }
    }
    y
}

/// out = B x; `ax` receives A x on the nonnegative rows.
#[inline(always)]
fn mul_b<const NV: usize>(p: &Program<NV>, sc: &Scaling<NV>, x: &[f64; NV], out: &mut [f64], ax: &mut [f64]) {
    p.nn_ax(x, ax);
    for i in 0..p.nn {
        out[i] = ax[i] * sc.winv_nn[i];
    }
    for (b, o) in sc.bsoc.iter().zip(&mut out[p.nn..p.nn + 7]) {
        *o = dot(b, x);
    }
}

/// The Newton direction for the scaled complementarity right-hand side `rhs`
/// (W⁻¹Δs + WΔz = rhs) and the residuals of `st`: with B = W⁻¹A and t = rhs + W⁻¹r_z,
/// BᵀB Δx = −r_x − Bᵀt, WΔz = BΔx + t, Δs = −r_z − AΔx (as `ipm::newton`).
#[allow(clippy::too_many_arguments)]
fn newton<const NV: usize>(
    p: &Program<NV>,
    st: &State<NV>,
    sc: &Scaling<NV>,
    rhs: &[f64; MAX_ROWS],
    refine: bool,
    dx: &mut [f64; NV],
    ds: &mut [f64; MAX_ROWS],
    dz: &mut [f64; MAX_ROWS],
) {
    let m = p.rows();
    let mut t = [0.0; MAX_ROWS];
    apply_w(p, sc, &st.rz, &mut t, true);
    for i in 0..m {
        t[i] += rhs[i];
    }
    let btt = mul_bt(p, sc, &t);
    let mut r0 = [0.0; NV];
    for c in 0..NV {
        r0[c] = -st.rx[c] - btt[c];
    }
    *dx = chol_solve(&st.l, &r0);
    let mut u = [0.0; MAX_ROWS];
    let mut ax = [0.0; MAX_ROWS];
    if refine {
        mul_b(p, sc, dx, &mut u, &mut ax);
        let hx = mul_bt(p, sc, &u);
        let mut r = [0.0; NV];
        for c in 0..NV {
            r[c] = r0[c] - hx[c];
        }
        let corr = chol_solve(&st.l, &r);
        for c in 0..NV {
            dx[c] += corr[c];
        }
    }
    mul_b(p, sc, dx, &mut u, &mut ax);
    for i in 0..m {
        u[i] += t[i];
    }
    apply_w(p, sc, &u, dz, true);
    for i in 0..p.nn {
        ds[i] = -st.rz[i] - ax[i];
    }
    for (k, a) in p.asoc.iter().enumerate() {
        ds[p.nn + k] = -st.rz[p.nn + k] - dot(a, dx);
    }
}

/// min over the orthant of vᵢ, per SOC v₀ − ‖v₁‖.
fn min_eig<const NV: usize>(p: &Program<NV>, v: &[f64]) -> f64 {
    let nn = p.nn;
    let mut e = v[..nn].iter().copied().fold(f64::INFINITY, f64::min);
    let b3: &[f64; 3] = block(v, nn);
    let b4: &[f64; 4] = block(v, nn + 3);
    e = e.min(b3[0] - (b3[1] * b3[1] + b3[2] * b3[2]).sqrt());
    e.min(b4[0] - (b4[1] * b4[1] + b4[2] * b4[2] + b4[3] * b4[3]).sqrt())
}

/// v += a·e, e the identity of K.
fn add_identity<const NV: usize>(p: &Program<NV>, v: &mut [f64], a: f64) {
    v[..p.nn].iter_mut().for_each(|x| *x += a);
    v[p.nn] += a;
    v[p.nn + 3] += a;
}

/// The largest α ≤ `amax` with x + αy in SOC(K) (x in its interior), as `ipm::max_step`.
#[inline(always)]
fn soc_step<const K: usize>(x: &[f64; K], y: &[f64; K], mut a: f64) -> f64 {
    let jdot = |u: &[f64; K], w: &[f64; K]| {
        let mut s = u[0] * w[0];
        for j in 1..K {
            s -= u[j] * w[j];
        }
        s
    };
    let qa = jdot(y, y);
    let qb = 2.0 * jdot(x, y);
    let qc = jdot(x, x).max(0.0);
    if y[0] < 0.0 {
        a = a.min(-x[0] / y[0]);
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc >= 0.0 && !(qa >= 0.0 && qb >= 0.0) {
        let q = -0.5 * (qb + qb.signum() * disc.sqrt());
        for root in [if q != 0.0 { qc / q } else { f64::INFINITY }, if qa != 0.0 { q / qa } else { f64::INFINITY }] {
            if root >= 0.0 {
                a = a.min(root);
            }
        }
    }
    a
}

/// The largest α ≤ `amax` with v + αd ∈ K.
fn max_step<const NV: usize>(p: &Program<NV>, v: &[f64], d: &[f64], amax: f64) -> f64 {
    let nn = p.nn;
    let mut a = amax;
    for (vi, di) in v[..nn].iter().zip(&d[..nn]) {
        if *di < 0.0 {
            a = a.min(-vi / di);
        }
    }
    a = soc_step::<3>(block(v, nn), block(d, nn), a);
    soc_step::<4>(block(v, nn + 3), block(d, nn + 3), a).max(0.0)
}

/// u ∘ v of one SOC block.
#[inline(always)]
fn jordan_soc<const K: usize>(u: &[f64; K], v: &[f64; K]) -> [f64; K] {
    let mut out = [0.0; K];
    out[0] = dot(u, v);
    for j in 1..K {
        out[j] = u[0] * v[j] + v[0] * u[j];
    }
    out
}

/// Solves λ ∘ x = q for x, one SOC block.
#[inline(always)]
fn jordan_div_soc<const K: usize>(l: &[f64; K], q: &[f64; K]) -> [f64; K] {
    let mut det = l[0] * l[0];
    let mut lq = l[0] * q[0];
    for j in 1..K {
        det -= l[j] * l[j];
        lq -= l[j] * q[j];
    }
    let x0 = lq / det;
    let mut out = [0.0; K];
    out[0] = x0;
    for j in 1..K {
        out[j] = (q[j] - x0 * l[j]) / l[0];
    }
    out
}

/// NT scaling at the current (s, z) and λ = W z. None if a point left the cone.
fn scaling<const NV: usize>(p: &Program<NV>, st: &mut State<NV>) -> Option<Scaling<NV>> {
    let nn = p.nn;
    let mut winv_nn = [0.0; MAX_NN];
    for i in 0..nn {
        let (s, z) = (st.s[i], st.z[i]);
        if !(s > 0.0 && z > 0.0) {
            return None;
        }
        let w = (s / z).sqrt();
        winv_nn[i] = 1.0 / w;
        st.lam[i] = z * w;
    }
    let mut l3 = [0.0; 3];
    let mut l4 = [0.0; 4];
    let soc3 = SocScaling::new(block(&st.s, nn), block(&st.z, nn), &mut l3)?;
    let soc4 = SocScaling::new(block(&st.s, nn + 3), block(&st.z, nn + 3), &mut l4)?;
    set_block(&mut st.lam, nn, &l3);
    set_block(&mut st.lam, nn + 3, &l4);
    let mut sc = Scaling { winv_nn, soc3, soc4, bsoc: [[0.0; NV]; 7] };
    soc_b(p, &mut sc);
    Some(sc)
}

/// Solves `p` by the method of `ipm::solve` (infeasible start, NT scaling, Mehrotra
/// predictor–corrector, Clarabel's stopping rules): the status, the iterations and the
/// last iterate x.
#[cfg(test)]
pub(crate) fn solve<const NV: usize>(p: &Program<NV>, settings: &Settings) -> (Outcome, [f64; NV]) {
    let (outcome, x, _) = solve_flagged(p, settings);
    (outcome, x)
}

/// [`solve`], and whether the point is one of the exact shortcuts' certified optima
/// (`exact_from_slacks`, [`gap_maximizer`]) rather than the last iterate.
pub(crate) fn solve_flagged<const NV: usize>(p: &Program<NV>, settings: &Settings) -> (Outcome, [f64; NV], bool) {
    let nn = p.nn;
    let m = p.rows();
    let mut st = State::<NV> {
        x: [0.0; NV],
        s: [0.0; MAX_ROWS],
        z: [0.0; MAX_ROWS],
        lam: [0.0; MAX_ROWS],
        rx: [0.0; NV],
        rz: [0.0; MAX_ROWS],
        l: [[0.0; NV]; NV],
    };
    let done = |status, iterations, x| (Outcome { status, iterations }, x, false);

    // Start (W = I): x = argmin ‖Ax − b‖, s = b − Ax; z = argmin ‖z‖ s.t. Aᵀz = −c.
    let mut sc = Scaling::<NV> {
        winv_nn: [1.0; MAX_NN],
        soc3: SocScaling::IDENTITY,
        soc4: SocScaling::IDENTITY,
        bsoc: [[0.0; NV]; 7],
    };
    soc_b(p, &mut sc);
    if !factor(p, &sc, &mut st.l, 0.0) && !factor(p, &sc, &mut st.l, 1e-12) {
        return done(SolverStatus::NumericalError, 0, st.x);
    }
    let b = p.b();
    st.x = chol_solve(&st.l, &p.atv(&b));
    let xn = chol_solve(&st.l, &p.c);
    let mut ax = [0.0; MAX_ROWS];
    p.ax(&st.x, &mut ax);
    let mut axn = [0.0; MAX_ROWS];
    p.ax(&xn, &mut axn);
    for i in 0..m {
        st.s[i] = b[i] - ax[i];
        st.z[i] = -axn[i];
    }
    for v in [&mut st.s, &mut st.z] {
        let t = -min_eig(p, &v[..]);
        let nrm = v[..m].iter().map(|x| x * x).sum::<f64>().sqrt();
        if t >= -1e-8 * nrm.max(1.0) {
            add_identity(p, &mut v[..], 1.0 + t);
        }
    }

    let degree = (nn + 2) as f64;
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (bnorm, cnorm) = (norm(&b[..m]).max(1.0), norm(&p.c).max(1.0));
    let mut iterations = 0;
    let mut rhs = [0.0; MAX_ROWS];
    let (mut dx, mut ds, mut dz) = ([0.0; NV], [0.0; MAX_ROWS], [0.0; MAX_ROWS]);
    loop {
        // Residuals r_x = Aᵀz + c, r_z = Ax + s − b and the stopping quantities.
        let mut rx = p.atv(&st.z);
        for c in 0..NV {
            rx[c] += p.c[c];
        }
        p.ax(&st.x, &mut ax);
        let (mut gap, mut dcost, mut pres2) = (0.0, 0.0, 0.0);
        for i in 0..m {
            let zi = st.z[i];
            let r = ax[i] + st.s[i] - b[i];
            st.rz[i] = r;
            pres2 += r * r;
            gap += st.s[i] * zi;
            dcost -= b[i] * zi;
        }
        st.rx = rx;
        let pres = pres2.sqrt() / bnorm;
        let dres = norm(&rx) / cnorm;
        let pcost = dot(&p.c, &st.x);
        if !(pres.is_finite() && dres.is_finite() && gap.is_finite()) {
            return done(SolverStatus::NumericalError, iterations, st.x);
        }
        let meets = |gap_abs: f64, gap_rel: f64, feas: f64| {
            pres <= feas
                && dres <= feas
                && (gap <= gap_abs || gap <= gap_rel * pcost.abs().min(dcost.abs()) || (pcost - dcost).abs() <= gap_abs)
        };
        if meets(settings.tol_gap_abs, settings.tol_gap_rel, settings.tol_feas) {
            return done(SolverStatus::Solved, iterations, st.x);
        }
        let almost = meets(REDUCED_GAP, REDUCED_GAP, REDUCED_FEAS);
        // The first program (NV = 5, N ≥ 4): from the first iteration, try the exact
        // optimum on the active sets the smallest slacks suggest (`exact_from_slacks`),
        // which certifies itself. Not for three readings: `zero_gap::three_readings` and
        // `three_planes` have already tried every active set.
        if NV == 5
            && p.n >= 4
            && iterations >= EXACT_FROM
            && let Some(v) = exact_from_slacks(p, &st.s, st.x[T])
        {
            let mut x = [0.0; NV];
            x[..4].copy_from_slice(&v);
            x[M] = 1.0 / v[T];
            return (Outcome { status: SolverStatus::Solved, iterations }, x, true);
        }
        // The tie-break program (NV = 6): the same from the second iteration, with the
        // exact maximizer of the gap on the active set of the smallest slacks.
        if NV == 6
            && iterations >= 2
            && let Some(v) = gap_maximizer(p, &st.s)
        {
            let mut x = [0.0; NV];
            x[..3].copy_from_slice(&v[..3]);
            (x[T], x[M], x[NV - 1]) = (p.bound, 1.0 / p.bound, v[3]);
            return (Outcome { status: SolverStatus::Solved, iterations }, x, true);
        }
        let stop = |status| if almost { SolverStatus::AlmostSolved } else { status };
        if iterations >= settings.max_iter {
            return done(stop(SolverStatus::MaxIterations), iterations, st.x);
        }
        sc = match scaling(p, &mut st) {
            Some(sc) => sc,
            None => return done(stop(SolverStatus::NumericalError), iterations, st.x),
        };
        if !factor(p, &sc, &mut st.l, 0.0) && !factor(p, &sc, &mut st.l, 1e-13) {
            return done(stop(SolverStatus::NumericalError), iterations, st.x);
        }
        // Predictor: λ∘(W⁻¹Δs + WΔz) = −λ∘λ, i.e. the right-hand side −λ.
        for i in 0..m {
            rhs[i] = -st.lam[i];
        }
        newton(p, &st, &sc, &rhs, false, &mut dx, &mut ds, &mut dz);
        let a_aff = max_step(p, &st.s, &ds, 1.0).min(max_step(p, &st.z, &dz, 1.0));
        let mut gap_aff = 0.0;
        for i in 0..m {
            gap_aff += (st.s[i] + a_aff * ds[i]) * (st.z[i] + a_aff * dz[i]);
        }
        let sigma = (gap_aff.max(0.0) / gap).clamp(0.0, 1.0).powi(3);
        let mu = gap / degree;
        // Corrector: λ∘(W⁻¹Δs + WΔz) = σμe − λ∘λ − (W⁻¹Δs_a)∘(WΔz_a).
        let (mut dsa, mut dza) = ([0.0; MAX_ROWS], [0.0; MAX_ROWS]);
        apply_w(p, &sc, &ds, &mut dsa, true);
        apply_w(p, &sc, &dz, &mut dza, false);
        for i in 0..nn {
            rhs[i] = (sigma * mu - dsa[i] * dza[i] - st.lam[i] * st.lam[i]) / st.lam[i];
        }
        {
            let (l3, l4) = (block::<3>(&st.lam, nn), block::<4>(&st.lam, nn + 3));
            let mut q3 = jordan_soc(block::<3>(&dsa, nn), block(&dza, nn));
            let ll3 = jordan_soc(l3, l3);
            let mut q4 = jordan_soc(block::<4>(&dsa, nn + 3), block(&dza, nn + 3));
            let ll4 = jordan_soc(l4, l4);
            for j in 0..3 {
                q3[j] = -q3[j] - ll3[j];
            }
            for j in 0..4 {
                q4[j] = -q4[j] - ll4[j];
            }
            q3[0] += sigma * mu;
            q4[0] += sigma * mu;
            set_block(&mut rhs, nn, &jordan_div_soc(l3, &q3));
            set_block(&mut rhs, nn + 3, &jordan_div_soc(l4, &q4));
        }
        newton(p, &st, &sc, &rhs, true, &mut dx, &mut ds, &mut dz);
        let amax = max_step(p, &st.s, &ds, 1.0 / STEP_FRACTION).min(max_step(p, &st.z, &dz, 1.0 / STEP_FRACTION));
        let alpha = (STEP_FRACTION * amax).min(1.0);
        if alpha.is_nan() || alpha <= 1e-10 {
            return done(stop(SolverStatus::InsufficientProgress), iterations, st.x);
        }
        for c in 0..NV {
            st.x[c] += alpha * dx[c];
        }
        for i in 0..m {
            st.s[i] += alpha * ds[i];
            st.z[i] += alpha * dz[i];
        }
        iterations += 1;
    }
}

/// The first interior-point iteration that tries the exact shortcuts.
const EXACT_FROM: u32 = 1;

/// How many of the smallest-slack rows the exact shortcuts combine.
const CANDIDATE_ROWS: usize = 4;

/// The exact optimum of the first program from the [`CANDIDATE_ROWS`] rows of smallest
/// slack `s` of an interior-point iterate with value `t`: for each subset of them, in
/// order of their slacks, the vertex of four rows (`vertex_rows`), the zero-gap point of
/// three rows and of two rows with the paraboloid (`zero_gap`). Each candidate certifies
/// itself (KKT conditions and feasibility), so the subsets tried only decide how soon
/// the optimum is found, never what is returned.
fn exact_from_slacks<const NV: usize>(p: &Program<NV>, s: &[f64], t: f64) -> Option<[f64; 4]> {
    let mut best = [(usize::MAX, f64::INFINITY); CANDIDATE_ROWS];
    for (r, &sr) in s[..2 * p.n].iter().enumerate() {
        if sr < best[CANDIDATE_ROWS - 1].1 {
            best[CANDIDATE_ROWS - 1] = (r, sr);
            best.sort_by(|a, b| a.1.total_cmp(&b.1));
        }
    }
    let k = best.iter().take_while(|r| r.0 != usize::MAX).count();
    let r = best.map(|b| b.0);
    // Subsets by the sum of their slack ranks (the likeliest active sets first).
    const QUADS: [[usize; 4]; 1] = [[0, 1, 2, 3]];
    const TRIPLES: [[usize; 3]; 1] = [[0, 1, 2]];
    const PAIRS: [[usize; 2]; 1] = [[0, 1]];
    let fits = |c: &[usize]| c.iter().all(|&j| j < k);
    let t = if NV == 5 && p.n >= 4 { t } else { 1.0 };
    QUADS
        .iter()
        .filter(|c| p.n >= 4 && fits(&c[..]))
        .find_map(|c| vertex_rows(p, c.map(|j| r[j])))
        .or_else(|| {
            TRIPLES.iter().filter(|c| fits(&c[..])).find_map(|c| crate::zero_gap::three_rows(p, c.map(|j| r[j]), t))
        })
        .or_else(|| PAIRS.iter().filter(|c| fits(&c[..])).find_map(|c| crate::zero_gap::two_rows(p, c.map(|j| r[j]))))
}

/// The exact optimum of the first ℓ∞ program at a vertex of four of its 2N rows, chosen
/// by the smallest slacks `s` of an interior-point iterate: (θ', τ', t), or None.
///
/// Without τ ≥ ‖θ‖² the program min t s.t. 1/t ≤ uᵢ(x) ≤ t, x = (θ', τ'), is convex
/// (1/t is convex for t > 0). Four active rows, ρⱼᵀx = −κⱼ + t (upper) or −κⱼ + 1/t
/// (lower), with the null vector λ of [ρ₁ … ρ₄] (Σλⱼρⱼ = 0, its signed 3 × 3 minors) give
/// the scalar equation Σλⱼ(−κⱼ + αⱼt + βⱼ/t) = 0, a quadratic in t; x follows from three
/// of the rows. Its KKT conditions hold exactly when the outward normals sⱼρⱼ (s = +1
/// upper, −1 lower) positively span ℝ³, i.e. all sⱼλⱼ have one sign; with every row
/// feasible the vertex is then optimal for the program without τ ≥ ‖θ‖², and if its gap
/// τ' − ‖θ'‖² is non-negative it is feasible, hence optimal, for the full program.
/// Every check is made on the computed point; anything short of all of them is None.
#[cfg(test)]
fn vertex<const NV: usize>(p: &Program<NV>, s: &[f64]) -> Option<[f64; 4]> {
    let n = p.n;
    // The four rows (index < n: upper row of reading i; ≥ n: lower row of i − n).
    let mut four = [(usize::MAX, f64::INFINITY); 4];
    for (r, &sr) in s[..2 * n].iter().enumerate() {
        if sr < four[3].1 {
            four[3] = (r, sr);
            four.sort_by(|a, b| a.1.total_cmp(&b.1));
        }
    }
    if four[3].0 == usize::MAX {
        return None;
    }
    vertex_rows(p, four.map(|(r, _)| r))
}

/// The vertex of [`vertex`] for the four given rows (distinct), if it passes every check.
pub(crate) fn vertex_rows<const NV: usize>(p: &Program<NV>, rows: [usize; 4]) -> Option<[f64; 4]> {
    let n = p.n;
    let reading = |r: usize| if r < n { r } else { r - n };
    let rho = rows.map(|r| p.rho[reading(r)]);
    let det3 = |a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]| {
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    };
    let lam = [
        det3(&rho[1], &rho[2], &rho[3]),
        -det3(&rho[0], &rho[2], &rho[3]),
        det3(&rho[0], &rho[1], &rho[3]),
        -det3(&rho[0], &rho[1], &rho[2]),
    ];
    let sign = |r: usize| if r < n { 1.0 } else { -1.0 };
    // KKT: sⱼλⱼ of one sign, robustly (no row with a negligible multiplier).
    let sl: [f64; 4] = std::array::from_fn(|j| sign(rows[j]) * lam[j]);
    let scale = sl.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let pos = sl.iter().all(|&v| v > 1e-9 * scale);
    let neg = sl.iter().all(|&v| v < -1e-9 * scale);
    if !(pos || neg) {
        return None;
    }
    // A t² − K t + B = 0.
    let (mut qa, mut qb, mut qk) = (0.0, 0.0, 0.0);
    for j in 0..4 {
        let r = rows[j];
        if r < n {
            qa += lam[j];
        } else {
            qb += lam[j];
        }
        qk += lam[j] * p.kappa[reading(r)];
    }
    let t = if qa.abs() <= 1e-14 * scale {
        // Only lower rows (or upper ones cancelling): K t = B.
        if qk == 0.0 {
            return None;
        }
        qb / qk
    } else {
        let disc = qk * qk - 4.0 * qa * qb;
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        // Both roots, the smaller first: at most one passes every check (the optimum).
        let q = 0.5 * (qk + qk.signum() * disc.sqrt());
        let (r1, r2) = (q / qa, if q != 0.0 { qb / q } else { f64::NAN });
        let (lo, hi) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
        return [lo, hi].into_iter().find_map(|t| vertex_at(p, &rows, &rho, &lam, t));
    };
    vertex_at(p, &rows, &rho, &lam, t)
}

/// The point of [`vertex`] for one root t, if it passes every check.
fn vertex_at<const NV: usize>(
    p: &Program<NV>,
    rows: &[usize; 4],
    rho: &[[f64; 3]; 4],
    lam: &[f64; 4],
    t: f64,
) -> Option<[f64; 4]> {
    let n = p.n;
    if !(t.is_finite() && t >= 1.0) {
        return None;
    }
    // Solve with the three rows of the largest minor (drop the largest |λ|).
    let drop = (0..4).max_by(|&i, &j| lam[i].abs().total_cmp(&lam[j].abs()))?;
    let keep: [usize; 3] = {
        let mut k = [0; 3];
        let mut c = 0;
        for j in 0..4 {
            if j != drop {
                k[c] = j;
                c += 1;
            }
        }
        k
    };
    let m = keep.map(|j| rho[j]);
    let rhs = keep.map(|j| {
        let (r, i) = (rows[j], if rows[j] < n { rows[j] } else { rows[j] - n });
        (if r < n { t } else { 1.0 / t }) - p.kappa[i]
    });
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if det.is_nan() || det == 0.0 {
        return None;
    }
    let cross =
        |a: &[f64; 3], b: &[f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let cols = [cross(&m[1], &m[2]), cross(&m[2], &m[0]), cross(&m[0], &m[1])];
    let mut x = [0.0; 3];
    for (col, &r) in cols.iter().zip(&rhs) {
        for c in 0..3 {
            x[c] += col[c] * r / det;
        }
    }
    // Every row feasible (to rounding) and a non-negative gap.
    let slack = 1e-12 * t;
    for i in 0..n {
        let u = p.rho[i][0] * x[0] + p.rho[i][1] * x[1] + p.rho[i][2] * x[2] + p.kappa[i];
        if u.is_nan() || u > t + slack || u < 1.0 / t - slack {
            return None;
        }
    }
    let gap = x[2] - x[0] * x[0] - x[1] * x[1];
    if gap.is_nan() || gap < 0.0 {
        return None;
    }
    Some([x[0], x[1], x[2], t])
}

/// The exact maximizer of the tie-break program, (θ', τ', g), from the active set of the
/// rows with the smallest slacks `s` of an interior-point iterate, or None.
///
/// At its optimum t = f̄ and m = 1/f̄ (both only loosen the rows), so the program is the
/// concave QP max τ' − ‖θ'‖² s.t. 1/f̄ ≤ uᵢ(x) ≤ f̄. With k active rows aⱼᵀx = bⱼ
/// (outward normals aⱼ = ±ρᵢ) its KKT conditions (−2θ', 1) = Σνⱼaⱼ, ν ≥ 0, are linear in
/// (x, ν): a (3 + k) × (3 + k) system, solved for k = 3, 2, 1 (the k smallest slacks).
/// The first candidate with ν ≥ 0, every row feasible (to 10⁻¹²) and a non-negative gap
/// is the maximizer (KKT are sufficient for a concave program).
fn gap_maximizer<const NV: usize>(p: &Program<NV>, s: &[f64]) -> Option<[f64; 4]> {
    let n = p.n;
    let f = p.bound;
    if !(f.is_finite() && f >= 1.0) {
        return None;
    }
    let mut order = [(usize::MAX, f64::INFINITY); 3];
    for (r, &sr) in s[..2 * n].iter().enumerate() {
        if sr < order[2].1 {
            order[2] = (r, sr);
            order.sort_by(|a, b| a.1.total_cmp(&b.1));
        }
    }
    for k in (1..=3).rev() {
        if order[k - 1].0 == usize::MAX {
            continue;
        }
        let rows: [usize; 3] = std::array::from_fn(|j| order[j].0);
        let Some(x) = kkt_rows(p, &rows[..k]) else { continue };
        let slack = 1e-12 * f;
        let feasible = (0..n).all(|i| {
            let u = p.rho[i][0] * x[0] + p.rho[i][1] * x[1] + p.rho[i][2] * x[2] + p.kappa[i];
            !u.is_nan() && u <= f + slack && u >= 1.0 / f - slack
        });
        if feasible && x[3] >= 0.0 {
            return Some(x);
        }
    }
    None
}

/// The KKT point of the tie-break QP (see [`gap_maximizer`]) with the rows `rows` (one
/// to three) active, [θ'₁, θ'₂, τ', g]: the solution of the (3 + k) × (3 + k) system
/// (−2θ', 1) = Σνⱼaⱼ, aⱼᵀx = bⱼ, if it is regular and ν ≥ 0 (to 10⁻¹² of the largest).
/// The other rows are not checked.
pub(crate) fn kkt_rows<const NV: usize>(p: &Program<NV>, rows: &[usize]) -> Option<[f64; 4]> {
    let (n, f, k) = (p.n, p.bound, rows.len());
    if !(1..=3).contains(&k) {
        return None;
    }
    // Unknowns (θ₁, θ₂, τ, ν₁ … ν_k); rows: stationarity (3), active rows (k).
    let size = 3 + k;
    let mut a = [[0.0; 7]; 6];
    for (j, &r) in rows.iter().enumerate() {
        let (i, sign) = if r < n { (r, 1.0) } else { (r - n, -1.0) };
        let rho = p.rho[i];
        // Stationarity: (−2θ₁, −2θ₂, 1) − Σ νⱼ sⱼρⱼ = 0.
        for c in 0..3 {
            a[c][3 + j] = -sign * rho[c];
        }
        // Active row: ρᵢᵀx = (f̄ or 1/f̄) − κᵢ.
        a[3 + j][..3].copy_from_slice(&rho);
        a[3 + j][6] = if r < n { f } else { 1.0 / f } - p.kappa[i];
    }
    a[0][0] = -2.0;
    a[1][1] = -2.0;
    a[2][6] = -1.0;
    let sol = gauss(&mut a, size)?;
    let scale = sol[3..size].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if sol[3..size].iter().any(|&v| v.is_nan() || v < -1e-12 * scale) {
        return None;
    }
    let gap = sol[2] - sol[0] * sol[0] - sol[1] * sol[1];
    Some([sol[0], sol[1], sol[2], gap])
}

/// Solves A y = r, A the first `size` columns of the first `size` rows of `a` and r its
/// column 6, by Gaussian elimination with partial pivoting; None if singular.
fn gauss(a: &mut [[f64; 7]; 6], size: usize) -> Option<[f64; 6]> {
    for c in 0..size {
        let piv = (c..size).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[piv][c].abs() <= 1e-300 || a[piv][c].is_nan() {
            return None;
        }
        a.swap(c, piv);
        for r in c + 1..size {
            let f = a[r][c] / a[c][c];
            if f != 0.0 {
                for k in c..size {
                    a[r][k] -= f * a[c][k];
                }
                a[r][6] -= f * a[c][6];
            }
        }
    }
    let mut y = [0.0; 6];
    for c in (0..size).rev() {
        let mut v = a[c][6];
        for k in c + 1..size {
            v -= a[c][k] * y[k];
        }
        y[c] = v / a[c][c];
    }
    Some(y)
}

/// The exact solution of the ℓ∞ program for three readings whose ranges a
/// non-negative relaxation gap reconciles exactly: (θ', τ') with uᵢ = 1 for i = 1, 2, 3.
///
/// Every feasible point has t ≥ 1 (uᵢ ≤ t and uᵢ ≥ 1/t), so a point with τ' ≥ ‖θ'‖² and
/// u₁ = u₂ = u₃ = 1 is optimal with value 1. The three planes uᵢ = 1 meet in one point
/// when the RSUs are not collinear: subtracting the first equation from the others
/// eliminates τ', 2(φᵢ' − φ₁')ᵀθ' = kᵢ − k₁ − βᵢ'² + β₁'² (i = 2, 3), and the gap is
/// g = β₁'² − ‖θ' − φ₁'‖². A gap within rounding of zero (exact ranges) is clipped to
/// zero. The point is returned only if its value, recomputed from (θ', g) as the
/// estimator does, is within `0.01·tolerance` of 1 — else None and the interior-point
/// method solves the program (the case t̂ > 1, gap 0, or a system too ill-conditioned
/// for the check).
fn three_planes(inst: &Instance, tolerance: f64) -> Option<([f64; 2], f64)> {
    if inst.len() != 3 {
        return None;
    }
    let (p, b) = (&inst.phi, &inst.beta2);
    let k = |i: usize| p[i][0] * p[i][0] + p[i][1] * p[i][1];
    let row = |i: usize| ([2.0 * (p[i][0] - p[0][0]), 2.0 * (p[i][1] - p[0][1])], k(i) - k(0) - b[i] + b[0]);
    let ((a1, r1), (a2, r2)) = (row(1), row(2));
    let det = a1[0] * a2[1] - a1[1] * a2[0];
    // Collinear (or nearly) RSUs: no unique intersection worth trusting here.
    let scale = (a1[0].abs() + a1[1].abs()) * (a2[0].abs() + a2[1].abs());
    if det.is_nan() || det.abs() <= 1e-8 * scale {
        return None;
    }
    let theta = [(r1 * a2[1] - r2 * a1[1]) / det, (a1[0] * r2 - a2[0] * r1) / det];
    let gap = b[0] - (theta[0] - p[0][0]).powi(2) - (theta[1] - p[0][1]).powi(2);
    let gap_tol = 1e-12 * b.iter().copied().fold(0.0, f64::max);
    if gap.is_nan() || gap < -gap_tol {
        return None;
    }
    let gap = gap.max(0.0);
    let value = inst.bound_value(crate::config::Penalty::LInf, theta, gap).max(1.0);
    if value.is_nan() || value - 1.0 > 0.01 * tolerance {
        return None;
    }
    Some((theta, gap + theta[0] * theta[0] + theta[1] * theta[1]))
}

/// The normalized θ', τ' and the outcome of the ℓ∞ program (`bound` = None) or its
/// tie-break program on `inst`; None if the snapshot is too large for the fixed arrays.
///
/// Three readings whose planes uᵢ = 1 meet above the paraboloid are solved exactly, with
/// no iteration ([`three_planes`]), then the exact methods of `active_set` are tried;
/// every other program goes to the interior-point method. An exact answer reports
/// `Solved` with 0 iterations.
pub(crate) fn solve_instance(
    inst: &Instance,
    bound: Option<f64>,
    settings: &Settings,
) -> Option<([f64; 2], f64, Outcome, bool)> {
    let unpack = |x: &[f64]| ([x[THETA1], x[THETA2]], x[TAU]);
    match bound {
        None => {
            if let Some((theta, tau)) = three_planes(inst, settings.tol_gap_rel) {
                return Some((theta, tau, Outcome { status: SolverStatus::Solved, iterations: 0 }, true));
            }
            let p = build::<5>(inst, None)?;
            if let Some(v) = crate::active_set::solve(&p) {
                return Some(([v[0], v[1]], v[2], Outcome { status: SolverStatus::Solved, iterations: 0 }, true));
            }
            let (out, x, exact) = solve_flagged(&p, settings);
            let (theta, tau) = unpack(&x);
            Some((theta, tau, out, exact))
        }
        Some(_) => {
            let p = build::<6>(inst, bound)?;
            if let Some(v) = crate::active_set::tie_break(&p) {
                return Some(([v[0], v[1]], v[2], Outcome { status: SolverStatus::Solved, iterations: 0 }, true));
            }
            let (out, x, exact) = solve_flagged(&p, settings);
            let (theta, tau) = unpack(&x);
            Some((theta, tau, out, exact))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Penalty;
    use crate::ipm::{Problem, Workspace};
    use cv2x_rss_model::Position;

    fn instance(k: u64) -> Instance {
        // A small deterministic family: 3–10 readings on a jittered ring, ranges off by
        // up to ±30 %.
        let n = 3 + (k % 8) as usize;
        let mut r = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            (r >> 11) as f64 / (1u64 << 53) as f64
        };
        let v = [next() - 0.5, next() - 0.5];
        let phi: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * (i as f64 + 0.3 * next()) / n as f64;
                [a.cos() * (0.5 + next()), a.sin() * (0.5 + next())]
            })
            .collect();
        let beta2 = phi
            .iter()
            .map(|p| ((p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2)).max(1e-3) * (0.7 + 0.6 * next()))
            .collect();
        Instance { centre: Position::origin(), scale: 1.0, phi, beta2 }
    }

    fn dense<const NV: usize>(p: &Program<NV>) -> (Vec<f64>, Vec<f64>) {
        p.dense()
    }

    #[test]
    fn the_fixed_programs_are_the_general_programs_entry_for_entry() {
        // `dedicated::build` is itself compared with Clarabel's CSC program.
        let mut g = Problem::default();
        for k in 0..16 {
            let inst = instance(k);
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, None);
            let p = build::<5>(&inst, None).unwrap();
            assert_eq!(dense(&p), (g.a.clone(), g.b.clone()));
            assert_eq!((p.nn, p.c.to_vec()), (g.nonneg, g.c.clone()));
            assert_eq!(g.soc, vec![3, 4]);
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, Some(1.3));
            let p = build::<6>(&inst, Some(1.3)).unwrap();
            assert_eq!(dense(&p), (g.a.clone(), g.b.clone()));
            assert_eq!((p.nn, p.c.to_vec()), (g.nonneg, g.c.clone()));
        }
        // Wrong width or too many readings: no program.
        assert!(build::<6>(&instance(0), None).is_none());
        let mut big = instance(0);
        big.phi = vec![[0.0, 1.0]; MAX_READINGS + 1];
        big.beta2 = vec![1.0; MAX_READINGS + 1];
        assert!(build::<5>(&big, None).is_none());
    }

    #[test]
    fn the_fixed_solver_follows_the_general_solver() {
        // Same method, different code (stack arrays, H formed from the rows, no
        // refinement of the predictor): same status and optimum on every instance.
        let settings = Settings::new(1e-10, 200);
        let mut ws = Workspace::default();
        let mut g = Problem::default();
        for k in 0..300 {
            let inst = instance(k);
            let (theta, tau, out, _) = solve_instance(&inst, None, &settings).unwrap();
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, None);
            let general = crate::ipm::solve(&g, &mut ws, &settings);
            // Rounding differs, so a borderline instance may stop Solved on one and
            // AlmostSolved on the other; both must be fixes.
            let fix = |s: SolverStatus| matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved);
            assert!(fix(out.status) && fix(general.status), "instance {k}: {out:?} / {general:?}");
            let tol = if out.status == general.status { 1e-8 } else { 1e-6 };
            let d = ((theta[0] - ws.x[0]).powi(2) + (theta[1] - ws.x[1]).powi(2)).sqrt();
            assert!(d <= 1e-4 || out.status != general.status, "instance {k}: points {d} apart");
            let f = inst.ratio_bounds(theta, tau - theta[0] * theta[0] - theta[1] * theta[1]);
            let f = f.iter().copied().fold(1.0, f64::max);
            assert!((f - ws.x[T]).abs() <= tol * ws.x[T], "instance {k}: {f} vs {}", ws.x[T]);
            // The tie-break program from the same bound.
            let bound = ws.x[T] * (1.0 + 1e-9);
            let (t2, _, o2, _) = solve_instance(&inst, Some(bound), &settings).unwrap();
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, Some(bound));
            let general2 = crate::ipm::solve(&g, &mut ws, &settings);
            assert!(fix(o2.status) && fix(general2.status), "instance {k}: {o2:?} / {general2:?}");
            let d = ((t2[0] - ws.x[0]).powi(2) + (t2[1] - ws.x[1]).powi(2)).sqrt();
            assert!(d <= 1e-4, "instance {k}: tie-break points {d} apart");
        }
    }

    #[test]
    fn three_readings_reconciled_by_a_gap_match_clarabel() {
        // The independent reference: Clarabel on the same program, and on its tie-break
        // program (the closed form's point is the unique optimum).
        let tol: f64 = 1e-10;
        let key = |tie_break| crate::conic::ShapeKey {
            formulation: crate::Formulation::SecondOrderCone,
            penalty: Penalty::LInf,
            readings: 3,
            tie_break,
            tolerance_bits: tol.to_bits(),
            max_iterations: 200,
        };
        let (mut fired, mut declined) = (0, 0);
        for k in 0..400 {
            let mut inst = instance(8 * k); // three readings
            inst.beta2.iter_mut().for_each(|b| *b *= 1.0 + 0.3 * (k % 3) as f64);
            let Some((theta, tau)) = three_planes(&inst, tol) else {
                declined += 1;
                continue;
            };
            fired += 1;
            let c = crate::conic::solve_fresh(&crate::socp::build(&inst, Penalty::LInf, None), &key(false)).unwrap();
            assert!((c.x[T] - 1.0).abs() <= 1e-8, "instance {k}: Clarabel's value {}", c.x[T]);
            let bound = 1.0 + 1e-9;
            let c2 =
                crate::conic::solve_fresh(&crate::socp::build(&inst, Penalty::LInf, Some(bound)), &key(true)).unwrap();
            let d = ((c2.x[0] - theta[0]).powi(2) + (c2.x[1] - theta[1]).powi(2)).sqrt();
            assert!(d <= 1e-5, "instance {k}: {d} from Clarabel's tie-break point");
            let (g, g2) = (tau - theta[0].powi(2) - theta[1].powi(2), c2.x[2] - c2.x[0].powi(2) - c2.x[1].powi(2));
            assert!(g >= 0.0 && (g - g2).abs() <= 1e-5, "instance {k}: gap {g} vs {g2}");
        }
        assert!(fired >= 50 && declined >= 50, "closed form on {fired}, declined on {declined}");
    }

    #[test]
    fn a_certified_vertex_is_clarabels_optimum() {
        // The vertex from the slacks of the general solver's solution, against Clarabel's
        // value and against the general solver's point (independent code paths).
        let settings = Settings::new(1e-10, 200);
        let mut ws = Workspace::default();
        let mut g = Problem::default();
        let mut fired = 0;
        for k in 0..400 {
            let inst = instance(k);
            if inst.len() < 4 {
                continue;
            }
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, None);
            crate::ipm::solve(&g, &mut ws, &settings);
            let p = build::<5>(&inst, None).unwrap();
            let Some(v) = vertex(&p, &ws.s) else { continue };
            fired += 1;
            let key = crate::conic::ShapeKey {
                formulation: crate::Formulation::SecondOrderCone,
                penalty: Penalty::LInf,
                readings: inst.len(),
                tie_break: false,
                tolerance_bits: 1e-10f64.to_bits(),
                max_iterations: 200,
            };
            let c = crate::conic::solve_fresh(&crate::socp::build(&inst, Penalty::LInf, None), &key).unwrap();
            assert!(
                (v[T] - c.x[T]).abs() <= 1e-8 * c.x[T],
                "instance {k}: vertex value {} vs Clarabel {}",
                v[T],
                c.x[T]
            );
            // The vertex is feasible with the value it claims.
            let gap = v[TAU] - v[0] * v[0] - v[1] * v[1];
            let f = inst.ratio_bounds([v[0], v[1]], gap).into_iter().fold(1.0, f64::max);
            assert!(gap >= 0.0 && (f - v[T]).abs() <= 1e-12 * v[T], "instance {k}: gap {gap}, value {f} vs {}", v[T]);
            let d = ((v[0] - ws.x[0]).powi(2) + (v[1] - ws.x[1]).powi(2)).sqrt();
            assert!(d <= 1e-5, "instance {k}: vertex {d} from the interior-point solution");
        }
        assert!(fired >= 20, "the vertex was found on {fired} instances only");
    }

    #[test]
    fn a_certified_gap_maximizer_is_clarabels_tie_break_point() {
        // From the slacks of the general solver's tie-break solution; the reference is
        // Clarabel on the tie-break program.
        let settings = Settings::new(1e-10, 200);
        let mut ws = Workspace::default();
        let mut g = Problem::default();
        let mut fired = 0;
        for k in 0..300 {
            let inst = instance(k);
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, None);
            crate::ipm::solve(&g, &mut ws, &settings);
            let f = inst
                .ratio_bounds([ws.x[0], ws.x[1]], ws.x[2] - ws.x[0] * ws.x[0] - ws.x[1] * ws.x[1])
                .into_iter()
                .fold(1.0, f64::max);
            let bound = f * (1.0 + 1e-9);
            crate::dedicated::build(&mut g, &inst, Penalty::LInf, Some(bound));
            crate::ipm::solve(&g, &mut ws, &settings);
            let p = build::<6>(&inst, Some(bound)).unwrap();
            let Some(v) = gap_maximizer(&p, &ws.s) else { continue };
            fired += 1;
            let key = crate::conic::ShapeKey {
                formulation: crate::Formulation::SecondOrderCone,
                penalty: Penalty::LInf,
                readings: inst.len(),
                tie_break: true,
                tolerance_bits: 1e-10f64.to_bits(),
                max_iterations: 200,
            };
            let c = crate::conic::solve_fresh(&crate::socp::build(&inst, Penalty::LInf, Some(bound)), &key).unwrap();
            let d = ((v[0] - c.x[0]).powi(2) + (v[1] - c.x[1]).powi(2)).sqrt();
            assert!(d <= 1e-5, "instance {k}: maximizer {d} from Clarabel's tie-break point");
            assert!((v[3] - c.x[G]).abs() <= 1e-7, "instance {k}: gap {} vs Clarabel {}", v[3], c.x[G]);
        }
        assert!(fired >= 50, "the maximizer was found on {fired} instances only");
    }

    #[test]
    fn a_noise_free_snapshot_is_located_exactly() {
        // Exact squared ranges from θ* = (0.1, −0.2): the optimum is f = 1 at θ*, gap 0.
        let phi = vec![[1.0, 0.0], [-0.5, 0.8], [-0.4, -0.9], [0.7, 0.7]];
        let v = [0.1, -0.2];
        let beta2 = phi.iter().map(|p: &[f64; 2]| (p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2)).collect();
        let inst = Instance { centre: Position::origin(), scale: 1.0, phi, beta2 };
        let (theta, tau, out, _) = solve_instance(&inst, None, &Settings::new(1e-10, 100)).unwrap();
        assert_eq!(out.status, SolverStatus::Solved);
        assert!((theta[0] - v[0]).abs() < 1e-6 && (theta[1] - v[1]).abs() < 1e-6, "{theta:?}");
        assert!((tau - 0.05).abs() < 1e-6);
    }
}
