//! The dedicated solver of Eq. 14/15 (the default): the exact second-order-cone form of
//! `socp`, row for row, solved by the small dense interior-point method of `ipm` on a
//! per-thread workspace, so that a fix allocates nothing in the solver.
//!
//! # Why a program this small deserves its own solver
//! The ℓ∞ program has 5 variables, 2N + 7 rows and three cone blocks whatever N. A
//! general sparse solver (Clarabel) spends most of such a solve in its general
//! machinery — assembling and factoring a sparse KKT system with QDLDL, its internal
//! timers —; here the Newton system is the dense 5 × 5 normal matrix $A^TW^{-2}A$.
//!
//! # Why the program always has a solution
//! For every penalty the programs are strictly feasible (take any θ, τ = ‖θ‖² + 1 and μ,
//! t large) and their objective is bounded below (μᵢ ≥ 1 follows from uᵢ ≤ μᵢ,
//! uᵢμᵢ ≥ 1), with compact level sets (uᵢ ≤ μᵢ ≤ f bounds sᵢ = gap + ‖θ − φᵢ‖², hence θ
//! and the gap). So the optimum is attained, and the tie-break program (`build` with a
//! bound above the optimal value) is strictly feasible too: no infeasibility
//! certificate is ever needed, and an infeasible-start method without the homogeneous
//! embedding suffices.
//!
//! # The tie-break (Eq. 14 with a bound on f)
//! The optimum of Eq. 14 is not always unique: when the readings that fix the optimal
//! value belong to RSUs on one line (on a road, three RSUs on one side), the optimal
//! set is a segment across that line along which the relaxation gap trades against the
//! distance to the line. Different solvers then return different points of it. With a
//! `bound` f̄, [`build`] poses the second program
//!
//! $$\max_{\theta,\tau,\mu,g} g\quad\text{s.t. the constraints of Eq. 14/15},\
//!   f(\mu) \le \bar f,\ \tau - g \ge \|\theta\|^2,$$
//!
//! i.e. the point of the (slightly thickened) optimal set with the **largest relaxation
//! gap** τ − ‖θ‖². The gap is strictly concave in θ, so this point is unique; it is
//! invariant under rotations and translations of the frame; and where the optimum is
//! already unique it is that optimum (up to the thickening). The estimator poses the same
//! program to Clarabel (`socp::build` with the same bound), so both solvers return the
//! same point.

use std::cell::RefCell;

use crate::config::Penalty;
use crate::instance::Instance;
use crate::ipm::{self, Outcome, Problem, Settings, Workspace};

const THETA1: usize = 0;
const THETA2: usize = 1;
const TAU: usize = 2;
/// ℓ∞: t; ℓ1, ℓ2: μ₁.
const W0: usize = 3;
/// ℓ∞: m.
const M: usize = 4;

/// The number of variables of the first program (as `socp::num_variables`).
fn num_variables(penalty: Penalty, n: usize) -> usize {
    match penalty {
        Penalty::LInf => 5,
        Penalty::L1 => W0 + n,
        Penalty::L2 => W0 + n + 1,
    }
}

/// The row `sign·uᵢ` of reading i, as `socp::push_ratio`.
fn ratio_row(p: &mut Problem, row: usize, sign: f64, phi: [f64; 2], b2: f64) {
    p.set(row, THETA1, sign * 2.0 * phi[0] / b2);
    p.set(row, THETA2, sign * 2.0 * phi[1] / b2);
    p.set(row, TAU, -sign / b2);
    p.b[row] = sign * (phi[0] * phi[0] + phi[1] * phi[1]) / b2;
}

/// Writes into `p` the program of `socp::build(inst, penalty, bound)`, dense, entry for
/// entry: without a bound the relaxation of Eq. 14/15, with one the tie-break program
/// (module docs). The tests check the two builders agree.
pub(crate) fn build(p: &mut Problem, inst: &Instance, penalty: Penalty, bound: Option<f64>) {
    let n = inst.len();
    let nv = num_variables(penalty, n);
    let extra = usize::from(bound.is_some());
    let g = nv; // the gap variable of the tie-break program
    let (nonneg, socs) = match penalty {
        Penalty::LInf => (2 * n, 3 + 4),
        Penalty::L1 => (n, 3 * n + 4),
        Penalty::L2 => (n, 3 * n + 4 + n + 1),
    };
    p.reset(nonneg + extra + socs, nv + extra, nonneg + extra);
    let readings = inst.phi.iter().copied().zip(inst.beta2.iter().copied());
    let mut row = 0;
    if penalty == Penalty::LInf {
        for (phi, b2) in readings.clone() {
            ratio_row(p, row, -1.0, phi, b2);
            p.set(row, W0, -1.0);
            row += 1;
        }
        for (phi, b2) in readings.clone() {
            ratio_row(p, row, 1.0, phi, b2);
            p.set(row, M, 1.0);
            row += 1;
        }
    } else {
        for (i, (phi, b2)) in readings.clone().enumerate() {
            ratio_row(p, row, -1.0, phi, b2);
            p.set(row, W0 + i, -1.0);
            row += 1;
        }
    }
    if let Some(f) = bound {
        // f(μ) ≤ f̄: the first program's objective row.
        match penalty {
            Penalty::LInf => p.set(row, W0, 1.0),
            Penalty::L1 => (0..n).for_each(|i| p.set(row, W0 + i, 1.0)),
            Penalty::L2 => p.set(row, W0 + n, 1.0),
        }
        p.b[row] = f;
        row += 1;
    }
    if penalty == Penalty::LInf {
        p.set(row, M, -1.0);
        p.set(row, W0, -1.0);
        p.set(row + 1, M, -1.0);
        p.set(row + 1, W0, 1.0);
        p.b[row + 2] = 2.0;
        p.soc.push(3);
        row += 3;
    } else {
        for (i, (phi, b2)) in readings.enumerate() {
            for (k, mu_sign) in [-1.0, 1.0].into_iter().enumerate() {
                ratio_row(p, row + k, 1.0, phi, b2);
                p.set(row + k, W0 + i, mu_sign);
            }
            p.b[row + 2] = 2.0;
            p.soc.push(3);
            row += 3;
        }
    }
    // τ − g ≥ ‖θ‖² (g only in the tie-break program).
    p.set(row, TAU, -0.5);
    p.set(row + 1, TAU, -0.5);
    p.set(row + 2, THETA1, -1.0);
    p.set(row + 3, THETA2, -1.0);
    p.b[row] = 0.5;
    p.b[row + 1] = -0.5;
    if bound.is_some() {
        p.set(row, g, 0.5);
        p.set(row + 1, g, 0.5);
    }
    p.soc.push(4);
    row += 4;
    if penalty == Penalty::L2 {
        p.set(row, W0 + n, -1.0);
        for i in 0..n {
            p.set(row + 1 + i, W0 + i, -1.0);
        }
        p.soc.push(n + 1);
    }
    if bound.is_some() {
        p.c[g] = -1.0;
    } else {
        match penalty {
            Penalty::LInf => p.c[W0] = 1.0,
            Penalty::L1 => p.c[W0..W0 + n].fill(1.0),
            Penalty::L2 => p.c[W0 + n] = 1.0,
        }
    }
}

/// The normalized θ', τ' of a solve, with the solver's outcome.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Point {
    /// θ'.
    pub theta: [f64; 2],
    /// τ' = tr X'.
    pub tau: f64,
    /// Status and iterations.
    pub outcome: Outcome,
    /// Whether the point is the last iterate of `linf`'s interior-point method, which
    /// also hands out exact optima (its shortcuts, the closed forms, `active_set`): an
    /// approximation whose relaxation gap is only known to the solver's accuracy (see
    /// the tie-break rule in `estimator`). False for the other solvers.
    pub iterate: bool,
}

#[derive(Default)]
struct Work {
    problem: Problem,
    ws: Workspace,
}

thread_local! {
    static WORK: RefCell<Work> = RefCell::new(Work::default());
}

fn run(work: &mut Work, inst: &Instance, penalty: Penalty, bound: Option<f64>, settings: &Settings) -> Point {
    build(&mut work.problem, inst, penalty, bound);
    let outcome = ipm::solve(&work.problem, &mut work.ws, settings);
    let x = &work.ws.x;
    Point { theta: [x[THETA1], x[THETA2]], tau: x[TAU], outcome, iterate: false }
}

/// Solves the program of [`build`] with this thread's workspace (`reuse`) or a fresh one.
///
/// ℓ∞ snapshots of at most [`crate::linf::MAX_READINGS`] readings (every snapshot of the
/// paper's scenarios) go to the fixed-shape solver of `linf`, which needs no workspace;
/// ℓ2 snapshots of at most [`crate::l2::MAX_READINGS`] to the exact active-set solver of
/// `l2` (its certified point, or nothing); the others (ℓ1, larger snapshots, uncertified
/// ℓ2 points) to the general `ipm`.
pub(crate) fn solve(inst: &Instance, penalty: Penalty, bound: Option<f64>, settings: &Settings, reuse: bool) -> Point {
    if penalty == Penalty::LInf
        && let Some((theta, tau, outcome, exact)) = crate::linf::solve_instance(inst, bound, settings)
    {
        return Point { theta, tau, outcome, iterate: !exact };
    }
    if penalty == Penalty::L2
        && let Some((theta, tau)) = crate::l2::solve_instance(inst, bound)
    {
        return Point {
            theta,
            tau,
            outcome: Outcome { status: clarabel::solver::SolverStatus::Solved, iterations: 0 },
            iterate: false,
        };
    }
    solve_general(inst, penalty, bound, settings, reuse)
}

/// [`solve`] on the general dense solver of `ipm`, whatever the penalty and size.
pub(crate) fn solve_general(
    inst: &Instance,
    penalty: Penalty,
    bound: Option<f64>,
    settings: &Settings,
    reuse: bool,
) -> Point {
    if reuse {
        WORK.with(|cell| match cell.try_borrow_mut() {
            Ok(mut work) => run(&mut work, inst, penalty, bound, settings),
            // Not reachable (nothing here calls back), but a fresh workspace is as good.
            Err(_) => run(&mut Work::default(), inst, penalty, bound, settings),
        })
    } else {
        run(&mut Work::default(), inst, penalty, bound, settings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::Position;

    fn instance() -> Instance {
        Instance {
            centre: Position::origin(),
            scale: 1.0,
            phi: vec![[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.3, -0.8]],
            beta2: vec![2.0, 0.5, 1.0, 0.7],
        }
    }

    #[test]
    fn the_dense_programs_are_the_clarabel_programs_entry_for_entry() {
        let inst = instance();
        let mut p = Problem::default();
        for penalty in [Penalty::LInf, Penalty::L2, Penalty::L1] {
            for bound in [None, Some(1.7)] {
                build(&mut p, &inst, penalty, bound);
                let c = crate::socp::build(&inst, penalty, bound);
                assert_eq!((c.a.m, c.a.n), (p.m, p.n), "{penalty:?} {bound:?}");
                let mut dense = vec![0.0; p.m * p.n];
                for col in 0..c.a.n {
                    for k in c.a.colptr[col]..c.a.colptr[col + 1] {
                        dense[c.a.rowval[k] * p.n + col] = c.a.nzval[k];
                    }
                }
                assert_eq!(dense, p.a, "{penalty:?} {bound:?}");
                assert_eq!(c.b, p.b);
                assert_eq!(c.q, p.c);
                let mut cones: Vec<clarabel::solver::SupportedConeT<f64>> =
                    vec![clarabel::solver::SupportedConeT::NonnegativeConeT(p.nonneg)];
                cones.extend(p.soc.iter().map(|&k| clarabel::solver::SupportedConeT::SecondOrderConeT(k)));
                assert_eq!(format!("{:?}", c.cones), format!("{cones:?}"));
            }
        }
    }
}
