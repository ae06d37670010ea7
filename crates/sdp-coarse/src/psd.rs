//! The literal SDP of Eq. 14/15 with Clarabel's PSD cone (feature `psd-cone`).
//!
//! This form exists to check the default second-order-cone form against the paper's
//! program as written: it keeps X ∈ 𝕊², every μᵢ, and the 2×2 and 3×3 LMIs.
//!
//! # Encoding
//! A `PSDTriangleConeT(n)` block holds the upper triangle of an n×n slack matrix
//! **column by column** — (0,0), (0,1), (1,1), (0,2), (1,2), (2,2) for n = 3 — with every
//! off-diagonal entry multiplied by √2, so that the Euclidean inner product of two such
//! vectors is the trace inner product of the matrices ([`svec`]). An affine matrix
//! function $M(x) = M_0 + \sum_j x_j M_j$ is therefore posed as `b = svec(M₀)` and
//! column j of A = `−svec(Mⱼ)`. Forgetting the √2 is silent: Clarabel still reports
//! `Solved` but for a different problem (notes/clarabel.md measured a 0.89 m error), so
//! every entry goes through `svec_entry`, which the unit tests pin down.
//!
//! # Layout
//! Variables `x = [θ₁, θ₂, X₁₁, X₁₂, X₂₂, μ₁ … μ_N, t]` (t for ℓ∞ and ℓ2). Blocks:
//!
//! | block | rows | slack |
//! |---|---|---|
//! | nonnegative (N, + N for ℓ∞) | βᵢ²μᵢ − sᵢ (Eq. 14, affine); t − μᵢ (ℓ∞) |
//! | PSD triangle (2) per reading | svec [[sᵢ, βᵢ], [βᵢ, μᵢ]] (Eq. 15) |
//! | PSD triangle (3) | svec [[X, θ], [θᵀ, 1]] (Eq. 14) |
//! | SOC(N+1) (ℓ2) | t, μ₁ … μ_N |
//!
//! with $s_i = X_{11} + X_{22} - 2\phi_i^T\theta + k_i$; q = e_t (ℓ∞, ℓ2) or Σᵢ e_μᵢ (ℓ1).

use clarabel::solver::SupportedConeT::{NonnegativeConeT, PSDTriangleConeT, SecondOrderConeT};
#[cfg(test)]
use nalgebra::DMatrix;

use crate::config::Penalty;
use crate::conic::{ConicProblem, Triplets};
use crate::instance::Instance;

const THETA1: usize = 0;
const THETA2: usize = 1;
const X11: usize = 2;
const X12: usize = 3;
const X22: usize = 4;
const MU0: usize = 5;

/// The position in a PSD-triangle block of the symmetric entry (i, j), and the factor
/// its value is multiplied by: the upper triangle column by column, √2 off the diagonal.
pub(crate) fn svec_entry(i: usize, j: usize) -> (usize, f64) {
    let (r, c) = if i <= j { (i, j) } else { (j, i) };
    let index = c * (c + 1) / 2 + r;
    (index, if r == c { 1.0 } else { std::f64::consts::SQRT_2 })
}

/// svec of a symmetric matrix (only its upper triangle is read). Built on
/// [`svec_entry`] exactly as the problem builder is, so that the tests of this pair
/// (inner product and round trip) pin down the encoding the solver sees.
#[cfg(test)]
pub(crate) fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let mut v = vec![0.0; n * (n + 1) / 2];
    for c in 0..n {
        for r in 0..=c {
            let (k, f) = svec_entry(r, c);
            v[k] = f * m[(r, c)];
        }
    }
    v
}

/// The n×n symmetric matrix of an svec vector (the inverse of [`svec`]).
#[cfg(test)]
pub(crate) fn mat_from_svec(v: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    for c in 0..n {
        for r in 0..=c {
            let (k, f) = svec_entry(r, c);
            m[(r, c)] = v[k] / f;
            m[(c, r)] = v[k] / f;
        }
    }
    m
}

/// An LMI block M(x) ⪰ 0 under construction: entries of M₀ and of the Mⱼ.
struct Lmi {
    n: usize,
    /// svec(M₀).
    constant: Vec<f64>,
    /// (svec index, variable, coefficient of the variable in the svec entry).
    terms: Vec<(usize, usize, f64)>,
}

impl Lmi {
    fn new(n: usize) -> Self {
        Lmi { n, constant: vec![0.0; n * (n + 1) / 2], terms: Vec::new() }
    }

    /// M₀[i, j] = M₀[j, i] = value.
    fn constant(&mut self, i: usize, j: usize, value: f64) {
        let (k, f) = svec_entry(i, j);
        self.constant[k] += f * value;
    }

    /// Mⱼ[i, j] = Mⱼ[j, i] = coefficient for variable `var`.
    fn term(&mut self, i: usize, j: usize, var: usize, coefficient: f64) {
        let (k, f) = svec_entry(i, j);
        self.terms.push((k, var, f * coefficient));
    }

    /// Appends the block: b = svec(M₀), A = −svec(Mⱼ) column by column.
    fn push(self, a: &mut Triplets, b: &mut Vec<f64>, cones: &mut Vec<clarabel::solver::SupportedConeT<f64>>) {
        let row0 = b.len();
        for (k, var, c) in self.terms {
            a.push(row0 + k, var, -c);
        }
        b.extend(self.constant);
        cones.push(PSDTriangleConeT(self.n));
    }
}

/// The number of variables.
pub(crate) fn num_variables(penalty: Penalty, n: usize) -> usize {
    MU0 + n + usize::from(penalty != Penalty::L1)
}

/// Builds the literal SDP for `inst`.
pub(crate) fn build(inst: &Instance, penalty: Penalty) -> ConicProblem {
    let n = inst.len();
    let nvar = num_variables(penalty, n);
    let t = MU0 + n;
    let mut a = Triplets::default();
    let mut b = Vec::new();
    let mut cones = Vec::new();

    // Eq. 14, affine part: b − Ax = βᵢ²μᵢ − (X₁₁ + X₂₂ − 2φᵢᵀθ + kᵢ).
    for (i, (p, &b2)) in inst.phi.iter().zip(&inst.beta2).enumerate() {
        let row = b.len();
        a.push(row, THETA1, -2.0 * p[0]);
        a.push(row, THETA2, -2.0 * p[1]);
        a.push(row, X11, 1.0);
        a.push(row, X22, 1.0);
        a.push(row, MU0 + i, -b2);
        b.push(-(p[0] * p[0] + p[1] * p[1]));
    }
    if penalty == Penalty::LInf {
        for i in 0..n {
            let row = b.len();
            a.push(row, MU0 + i, 1.0);
            a.push(row, t, -1.0);
            b.push(0.0);
        }
        cones.push(NonnegativeConeT(2 * n));
    } else {
        cones.push(NonnegativeConeT(n));
    }

    // Eq. 15: [[sᵢ, βᵢ], [βᵢ, μᵢ]] ⪰ 0.
    for (i, (p, &b2)) in inst.phi.iter().zip(&inst.beta2).enumerate() {
        let mut lmi = Lmi::new(2);
        lmi.constant(0, 0, p[0] * p[0] + p[1] * p[1]);
        lmi.term(0, 0, THETA1, -2.0 * p[0]);
        lmi.term(0, 0, THETA2, -2.0 * p[1]);
        lmi.term(0, 0, X11, 1.0);
        lmi.term(0, 0, X22, 1.0);
        lmi.constant(0, 1, b2.sqrt());
        lmi.term(1, 1, MU0 + i, 1.0);
        lmi.push(&mut a, &mut b, &mut cones);
    }

    // Eq. 14: [[X, θ], [θᵀ, 1]] ⪰ 0.
    let mut lmi = Lmi::new(3);
    lmi.term(0, 0, X11, 1.0);
    lmi.term(0, 1, X12, 1.0);
    lmi.term(1, 1, X22, 1.0);
    lmi.term(0, 2, THETA1, 1.0);
    lmi.term(1, 2, THETA2, 1.0);
    lmi.constant(2, 2, 1.0);
    lmi.push(&mut a, &mut b, &mut cones);

    let mut q = vec![0.0; nvar];
    match penalty {
        Penalty::LInf => q[t] = 1.0,
        Penalty::L1 => q[MU0..MU0 + n].fill(1.0),
        Penalty::L2 => {
            // ‖μ‖ ≤ t.
            let row = b.len();
            a.push(row, t, -1.0);
            for i in 0..n {
                a.push(row + 1 + i, MU0 + i, -1.0);
            }
            b.extend(std::iter::repeat_n(0.0, n + 1));
            cones.push(SecondOrderConeT(n + 1));
            q[t] = 1.0;
        }
    }
    let m = b.len();
    ConicProblem { p: Triplets::default().into_csc(nvar, nvar), a: a.into_csc(m, nvar), b, q, cones }
}

/// The normalized θ' and τ' = tr(X') of a primal solution.
pub(crate) fn unpack(x: &[f64]) -> ([f64; 2], f64) {
    ([x[THETA1], x[THETA2]], x[X11] + x[X22])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn symmetric(n: usize, entries: &[f64]) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(n, n);
        let mut k = 0;
        for c in 0..n {
            for r in 0..=c {
                m[(r, c)] = entries[k];
                m[(c, r)] = entries[k];
                k += 1;
            }
        }
        m
    }

    #[test]
    fn svec_follows_clarabels_column_wise_upper_triangle_with_root_two() {
        // The order of notes/clarabel.md: M11, M12, M22, M13, M23, M33.
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 4.0, 2.0, 3.0, 5.0, 4.0, 5.0, 6.0]);
        let r2 = std::f64::consts::SQRT_2;
        let want = [1.0, 2.0 * r2, 3.0, 4.0 * r2, 5.0 * r2, 6.0];
        for (got, want) in svec(&m).iter().zip(want) {
            assert_relative_eq!(*got, want, epsilon = 1e-15);
        }
    }

    proptest! {
        #[test]
        fn svec_preserves_the_trace_inner_product_and_round_trips(
            n in 1usize..5,
            xs in proptest::collection::vec(-10.0f64..10.0, 10),
            ys in proptest::collection::vec(-10.0f64..10.0, 10),
        ) {
            let (x, y) = (symmetric(n, &xs), symmetric(n, &ys));
            // ⟨X, Y⟩ = tr(XY) = Σᵢⱼ XᵢⱼYᵢⱼ, computed from the full matrices.
            let trace = x.component_mul(&y).sum();
            let (sx, sy) = (svec(&x), svec(&y));
            let dot: f64 = sx.iter().zip(&sy).map(|(a, b)| a * b).sum();
            prop_assert!((dot - trace).abs() <= 1e-10 * (1.0 + trace.abs()));
            let back = mat_from_svec(&sx, n);
            prop_assert!((back - x).abs().max() <= 1e-12);
        }
    }

    #[test]
    fn the_three_by_three_block_is_the_svec_of_the_schur_matrix() {
        // At x with θ = (0.5, −1), X = [[2, 0.3], [0.3, 4]], the slack of the last PSD
        // block must be svec [[2, 0.3, 0.5], [0.3, 4, −1], [0.5, −1, 1]].
        let inst = Instance {
            centre: cv2x_rss_model::Position::origin(),
            scale: 1.0,
            phi: vec![[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]],
            beta2: vec![2.0, 0.5, 1.0],
        };
        let p = build(&inst, Penalty::L1);
        let x = [0.5, -1.0, 2.0, 0.3, 4.0, 1.0, 1.0, 1.0];
        let mut s = p.b.clone();
        for (c, xc) in x.iter().enumerate() {
            for k in p.a.colptr[c]..p.a.colptr[c + 1] {
                s[p.a.rowval[k]] -= p.a.nzval[k] * xc;
            }
        }
        let want = svec(&DMatrix::from_row_slice(3, 3, &[2.0, 0.3, 0.5, 0.3, 4.0, -1.0, 0.5, -1.0, 1.0]));
        let tail = &s[s.len() - 6..];
        for (got, want) in tail.iter().zip(want) {
            assert_relative_eq!(*got, want, epsilon = 1e-12);
        }
        // Reading 0's 2×2 block: [[s₀, β₀], [β₀, μ₀]] with s₀ = 6 − 1 + 1 = 6.
        let block0 = &s[3..6];
        let want0 = svec(&DMatrix::from_row_slice(2, 2, &[6.0, 2f64.sqrt(), 2f64.sqrt(), 1.0]));
        for (got, want) in block0.iter().zip(want0) {
            assert_relative_eq!(*got, want, epsilon = 1e-12);
        }
    }
}
