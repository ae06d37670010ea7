//! The exact second-order-cone form of the relaxation (Eq. 14/15): the default.
//!
//! With τ = tr(X) and $s_i = \tau - 2\phi_i^T\theta + k_i$:
//!
//! - the 2×2 LMI of Eq. 15, $\begin{bmatrix}s_i & \beta_i\\ \beta_i & \mu_i\end{bmatrix} \succeq 0$,
//!   is $s_i\mu_i \ge \beta_i^2,\ s_i, \mu_i \ge 0$, the rotated cone
//!   $\|(2\beta_i,\ s_i - \mu_i)\| \le s_i + \mu_i$ (a second-order cone of dimension 3);
//! - the 3×3 LMI of Eq. 14, $\begin{bmatrix}X & \theta\\ \theta^T & 1\end{bmatrix} \succeq 0$
//!   ⇔ $X \succeq \theta\theta^T$, enters the problem only through tr(X), and the values
//!   tr(X) can take under it for a given θ are exactly $[\|\theta\|^2, \infty)$; so it is
//!   the rotated cone $\tau \ge \|\theta\|^2$, i.e.
//!   $\|(\theta_1, \theta_2, (\tau-1)/2)\| \le (\tau+1)/2$ (dimension 4), with the same
//!   optimal θ, μ and value as the SDP.
//!
//! Three exact rewritings make the program smaller and better conditioned than the
//! literal SDP without changing its optimal θ, τ or value:
//!
//! - **Rows divided by βᵢ².** With the ratio $u_i = s_i/\beta_i^2$ (affine in θ, τ), the
//!   constraints of reading i read $u_i \le \mu_i$ and $u_i\mu_i \ge 1$: every datum is a
//!   ratio near 1 instead of a squared length.
//! - **μ eliminated for ℓ∞.** Both constraints on μᵢ only get easier as μᵢ grows, so with
//!   $f = \max_i \mu_i = t$ the choice μᵢ = t for every i is optimal, and the program is
//!   "minimize t s.t. uᵢ ≤ t, uᵢ t ≥ 1, τ ≥ ‖θ‖²".
//! - **One rotated cone for ℓ∞.** $u_i t \ge 1$ for all i ⇔ $(\min_i u_i)\,t \ge 1$ ⇔
//!   there is an m with m ≤ uᵢ for all i and m t ≥ 1. So the N rotated cones become N
//!   linear rows and a single rotated cone: three cone blocks whatever N, which is what
//!   makes the solve fast (Clarabel's cost per iteration grows with the number of cones).
//!
//! (ℓ2 could be posed as the quadratic objective ½‖μ‖² instead of the norm cone; on this
//! problem that took more iterations and was less accurate, so the norm cone stays.)
//!
//! # Layout
//! Variables: ℓ∞ `x = [θ₁, θ₂, τ, t, m]`; ℓ1 `x = [θ₁, θ₂, τ, μ₁ … μ_N]`; ℓ2 the same
//! plus t.
//! Rows, in cone order:
//!
//! | penalty | block | b − Ax |
//! |---|---|---|
//! | ℓ∞ | nonnegative (2N) | t − uᵢ (Eq. 14 affine part, μᵢ = t); uᵢ − m |
//! | ℓ∞ | SOC(3) | m + t, m − t, 2 (Eq. 15 for all i at once: m t ≥ 1) |
//! | ℓ1, ℓ2 | nonnegative (N) | μᵢ − uᵢ (Eq. 14, affine part) |
//! | ℓ1, ℓ2 | SOC(3) per reading | uᵢ + μᵢ, uᵢ − μᵢ, 2 (Eq. 15: uᵢμᵢ ≥ 1) |
//! | all | SOC(4) | (τ+1)/2, (τ−1)/2, θ₁, θ₂ (Eq. 14, the 3×3 LMI) |
//! | ℓ2 | SOC(N+1) | t, μ₁ … μ_N |
//!
//! Objective (P = 0): ℓ∞ and ℓ2 q = e_t; ℓ1 q = Σᵢ e_μᵢ. The solver's
//! μ is not reported as such: the estimator derives μ̂ᵢ = max(ûᵢ, 1/ûᵢ) from (θ̂, τ̂)
//! for every formulation (see `estimator`).

use clarabel::solver::SupportedConeT::{NonnegativeConeT, SecondOrderConeT};

use crate::config::Penalty;
use crate::conic::{ConicProblem, Triplets};
use crate::instance::Instance;

const THETA1: usize = 0;
const THETA2: usize = 1;
const TAU: usize = 2;
/// ℓ∞: t; ℓ1, ℓ2: μ₁.
const W0: usize = 3;
/// ℓ∞: m.
const M: usize = 4;

/// The number of variables.
pub(crate) fn num_variables(penalty: Penalty, n: usize) -> usize {
    match penalty {
        Penalty::LInf => 5,
        Penalty::L1 => W0 + n,
        Penalty::L2 => W0 + n + 1,
    }
}

/// Pushes the row `sign·uᵢ` of reading i: uᵢ = (τ − 2φᵢᵀθ + kᵢ)/βᵢ² contributes
/// `−sign·(−2φᵢ/βᵢ², 1/βᵢ²)` to A (b − Ax convention) and `sign·kᵢ/βᵢ²` to b.
fn push_ratio(a: &mut Triplets, b: &mut Vec<f64>, row: usize, sign: f64, p: [f64; 2], b2: f64) {
    a.push(row, THETA1, sign * 2.0 * p[0] / b2);
    a.push(row, THETA2, sign * 2.0 * p[1] / b2);
    a.push(row, TAU, -sign / b2);
    b.push(sign * (p[0] * p[0] + p[1] * p[1]) / b2);
}

/// Builds the conic program for `inst`: without `bound` the relaxation of Eq. 14/15;
/// with a bound f̄ on the objective the tie-break program of `dedicated` (maximize the
/// gap g subject to the same constraints, f(μ) ≤ f̄ as one more nonnegative row after the
/// others, and τ − g ≥ ‖θ‖² in place of τ ≥ ‖θ‖²; g is the last variable).
pub(crate) fn build(inst: &Instance, penalty: Penalty, bound: Option<f64>) -> ConicProblem {
    let n = inst.len();
    let nvar = num_variables(penalty, n) + usize::from(bound.is_some());
    let gap = num_variables(penalty, n);
    // The objective row f(μ) ≤ f̄ of the tie-break program, b − Ax = f̄ − f.
    let bound_row = |a: &mut Triplets, b: &mut Vec<f64>| {
        if let Some(f) = bound {
            let row = b.len();
            match penalty {
                Penalty::LInf => a.push(row, W0, 1.0),
                Penalty::L1 => (0..n).for_each(|i| a.push(row, W0 + i, 1.0)),
                Penalty::L2 => a.push(row, W0 + n, 1.0),
            }
            b.push(f);
        }
    };
    let mut a = Triplets::default();
    let mut b = Vec::new();
    let mut cones = Vec::new();
    let readings = || inst.phi.iter().copied().zip(inst.beta2.iter().copied());

    if penalty == Penalty::LInf {
        // t − uᵢ ≥ 0 (Eq. 14 with μᵢ = t), then uᵢ − m ≥ 0.
        for (p, b2) in readings() {
            let row = b.len();
            push_ratio(&mut a, &mut b, row, -1.0, p, b2);
            a.push(row, W0, -1.0);
        }
        for (p, b2) in readings() {
            let row = b.len();
            push_ratio(&mut a, &mut b, row, 1.0, p, b2);
            a.push(row, M, 1.0);
        }
        bound_row(&mut a, &mut b);
        cones.push(NonnegativeConeT(b.len()));
        // (m + t, m − t, 2) ∈ SOC(3) ⇔ m t ≥ 1, m + t ≥ 0.
        let row = b.len();
        a.push(row, M, -1.0);
        a.push(row, W0, -1.0);
        a.push(row + 1, M, -1.0);
        a.push(row + 1, W0, 1.0);
        b.extend([0.0, 0.0, 2.0]);
        cones.push(SecondOrderConeT(3));
    } else {
        // μᵢ − uᵢ ≥ 0 (Eq. 14, affine part).
        for (i, (p, b2)) in readings().enumerate() {
            let row = b.len();
            push_ratio(&mut a, &mut b, row, -1.0, p, b2);
            a.push(row, W0 + i, -1.0);
        }
        bound_row(&mut a, &mut b);
        cones.push(NonnegativeConeT(b.len()));
        // Eq. 15: (uᵢ + μᵢ, uᵢ − μᵢ, 2) ∈ SOC(3) ⇔ uᵢμᵢ ≥ 1, uᵢ + μᵢ ≥ 0.
        for (i, (p, b2)) in readings().enumerate() {
            for mu_sign in [-1.0, 1.0] {
                let row = b.len();
                push_ratio(&mut a, &mut b, row, 1.0, p, b2);
                a.push(row, W0 + i, mu_sign);
            }
            b.push(2.0);
            cones.push(SecondOrderConeT(3));
        }
    }

    // Eq. 14, the 3×3 LMI as τ ≥ ‖θ‖²: ((τ+1)/2)² − ((τ−1)/2)² = τ ≥ θ₁² + θ₂².
    let row = b.len();
    a.push(row, TAU, -0.5);
    a.push(row + 1, TAU, -0.5);
    a.push(row + 2, THETA1, -1.0);
    a.push(row + 3, THETA2, -1.0);
    if bound.is_some() {
        // τ − g in place of τ.
        a.push(row, gap, 0.5);
        a.push(row + 1, gap, 0.5);
    }
    b.extend([0.5, -0.5, 0.0, 0.0]);
    cones.push(SecondOrderConeT(4));

    let mut q = vec![0.0; nvar];
    match penalty {
        Penalty::LInf => q[W0] = 1.0,
        Penalty::L1 => q[W0..W0 + n].fill(1.0),
        Penalty::L2 => {
            // ‖μ‖ ≤ t: (t, μ₁ … μ_N) ∈ SOC(N+1).
            let row = b.len();
            a.push(row, W0 + n, -1.0);
            for i in 0..n {
                a.push(row + 1 + i, W0 + i, -1.0);
            }
            b.extend(std::iter::repeat_n(0.0, n + 1));
            cones.push(SecondOrderConeT(n + 1));
            q[W0 + n] = 1.0;
        }
    }
    if bound.is_some() {
        // Maximize the gap instead.
        q.fill(0.0);
        q[gap] = -1.0;
    }
    let m = b.len();
    ConicProblem { p: Triplets::default().into_csc(nvar, nvar), a: a.into_csc(m, nvar), b, q, cones }
}

/// The normalized θ' and τ' = tr(X') of a primal solution.
pub(crate) fn unpack(x: &[f64]) -> ([f64; 2], f64) {
    ([x[THETA1], x[THETA2]], x[TAU])
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::Position;

    fn instance() -> Instance {
        Instance {
            centre: Position::origin(),
            scale: 1.0,
            phi: vec![[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]],
            beta2: vec![2.0, 0.5, 1.0],
        }
    }

    /// b − Ax for the dense x.
    fn slack(p: &ConicProblem, x: &[f64]) -> Vec<f64> {
        let mut s = p.b.clone();
        for (c, xc) in x.iter().enumerate() {
            for k in p.a.colptr[c]..p.a.colptr[c + 1] {
                s[p.a.rowval[k]] -= p.a.nzval[k] * xc;
            }
        }
        s
    }

    #[test]
    fn linf_rows_evaluate_to_the_documented_expressions() {
        // A hand-picked point: θ = (0.2, −0.3), τ = 0.5, t = 4, m = 0.25.
        let inst = instance();
        let p = build(&inst, Penalty::LInf, None);
        let s = slack(&p, &[0.2, -0.3, 0.5, 4.0, 0.25]);
        // s₀ = τ − 2φ₀ᵀθ + k₀ = 0.5 − 0.4 + 1 = 1.1, u₀ = 1.1/2: t − u₀.
        assert!((s[0] - (4.0 - 0.55)).abs() < 1e-12);
        // s₁ = 0.5 + 0.6 + 1 = 2.1, u₁ = 2.1/0.5 = 4.2: u₁ − m.
        assert!((s[3 + 1] - (4.2 - 0.25)).abs() < 1e-12);
        // The single rotated cone (m + t, m − t, 2).
        assert!((s[6] - 4.25).abs() < 1e-12 && (s[7] + 3.75).abs() < 1e-12 && (s[8] - 2.0).abs() < 1e-12);
        // The τ cone: ((τ+1)/2, (τ−1)/2, θ₁, θ₂).
        for (got, want) in s[9..13].iter().zip([0.75, -0.25, 0.2, -0.3]) {
            assert!((got - want).abs() < 1e-12);
        }
        assert_eq!(p.cones.len(), 3);
        assert_eq!(p.q, vec![0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(p.p.nnz(), 0);
    }

    #[test]
    fn l1_and_l2_rows_bound_each_ratio_by_its_own_mu() {
        let inst = instance();
        let p = build(&inst, Penalty::L2, None);
        // θ = (0.2, −0.3), τ = 0.5, μ = (1.5, 2.5, 3.5), t = 5.
        let s = slack(&p, &[0.2, -0.3, 0.5, 1.5, 2.5, 3.5, 5.0]);
        // μ₂ − u₂ with s₂ = 0.5 + 0.4 + 1 = 1.9, β₂² = 1.
        assert!((s[2] - (3.5 - 1.9)).abs() < 1e-12);
        // The cone of reading 2 starts at 3 + 6: (u₂ + μ₂, u₂ − μ₂, 2).
        assert!((s[9] - 5.4).abs() < 1e-12 && (s[10] + 1.6).abs() < 1e-12 && (s[11] - 2.0).abs() < 1e-12);
        // The norm cone (t, μ) comes last, after the τ cone at 12.
        for (got, want) in s[16..20].iter().zip([5.0, 1.5, 2.5, 3.5]) {
            assert!((got - want).abs() < 1e-12);
        }
        assert_eq!(p.cones.len(), 6);
        assert_eq!(p.q, vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let p1 = build(&inst, Penalty::L1, None);
        assert_eq!(p1.q, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(p1.p.nnz(), 0);
    }

    fn dim(c: &clarabel::solver::SupportedConeT<f64>) -> usize {
        match c {
            NonnegativeConeT(k) | SecondOrderConeT(k) => *k,
            other => panic!("unexpected cone {other:?}"),
        }
    }

    #[test]
    fn the_pattern_does_not_depend_on_the_values() {
        let inst = instance();
        let mut zeroed = inst.clone();
        zeroed.phi[0] = [0.0, 0.0];
        for penalty in [Penalty::LInf, Penalty::L2, Penalty::L1] {
            let (p, z) = (build(&inst, penalty, None), build(&zeroed, penalty, None));
            assert_eq!(p.a.colptr, z.a.colptr);
            assert_eq!(p.a.rowval, z.a.rowval);
            assert_eq!(p.b.len(), p.cones.iter().map(dim).sum::<usize>());
            assert_eq!(p.q.len(), num_variables(penalty, 3));
        }
    }
}
