//! A conic program in Clarabel's standard form, and the per-thread solver cache.
//!
//! Clarabel solves `minimize ½xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ K`: each cone block
//! constrains `b − Ax`, and the blocks take the rows of A and b in list order.
//!
//! # Reusing solvers
//! Building a `DefaultSolver` (copying the data, the symbolic analysis and ordering of the
//! KKT matrix) is a large part of a solve this small. For a fixed number of readings and
//! penalty the problem's *structure* never changes, only the values, so each thread keeps
//! one solver per shape and overwrites its data with `update_A`/`update_b`.
//!
//! A reused solver must not make the result depend on which problem the thread solved
//! first. The only state Clarabel computes from the data at set-up and keeps across
//! updates is its Ruiz equilibration (the update functions re-apply the *old* scaling
//! to new data). This crate therefore disables equilibration (it already normalizes the
//! data itself, see `instance`), presolve and chordal decomposition (both would make
//! updates illegal) and zero dropping (every entry of the pattern is kept even when its
//! value is 0). Then an updated solver performs exactly the arithmetic of a fresh one,
//! and the tests check the two agree bit for bit.
//!
//! Clarabel's other settings keep their defaults except the tolerances and iteration cap
//! of [`SdpConfig`](crate::SdpConfig), and iterative refinement (see [`settings`]).

use std::cell::RefCell;
use std::collections::BTreeMap;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::config::{Formulation, Penalty};
use crate::error::Result;

/// A conic program.
#[derive(Debug, Clone)]
pub(crate) struct ConicProblem {
    /// The quadratic objective P (upper triangle; empty for a pure conic program).
    pub p: CscMatrix<f64>,
    /// The constraint matrix A (m × n), with a pattern that depends only on the shape.
    pub a: CscMatrix<f64>,
    /// The right-hand side b (length m).
    pub b: Vec<f64>,
    /// The linear objective q (length n).
    pub q: Vec<f64>,
    /// The cone blocks, consuming the rows of A and b in order.
    pub cones: Vec<SupportedConeT<f64>>,
}

/// A sparse matrix under construction, as (row, column, value) entries.
#[derive(Debug, Clone, Default)]
pub(crate) struct Triplets {
    entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    /// Adds `value` at (`row`, `col`). Each position must be pushed at most once, and
    /// the set of positions pushed must depend only on the problem's shape: a zero
    /// value is kept as an explicit entry so that the pattern stays fixed.
    pub fn push(&mut self, row: usize, col: usize, value: f64) {
        self.entries.push((row, col, value));
    }

    /// The `m × n` compressed-column matrix.
    pub fn into_csc(mut self, m: usize, n: usize) -> CscMatrix<f64> {
        // Sorting on (column, row) only, never on values, keeps the order of the stored
        // values a function of the shape.
        self.entries.sort_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0usize; n + 1];
        for &(_, c, _) in &self.entries {
            colptr[c + 1] += 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let rowval = self.entries.iter().map(|e| e.0).collect();
        let nzval = self.entries.iter().map(|e| e.2).collect();
        CscMatrix::new(m, n, colptr, rowval, nzval)
    }
}

/// What a solve returns.
#[derive(Debug, Clone)]
pub(crate) struct RawSolution {
    /// The primal solution x.
    pub x: Vec<f64>,
    /// Clarabel's termination status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Everything that determines a problem's structure and the solver settings: solvers are
/// reused only between problems with equal keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct ShapeKey {
    /// The formulation.
    pub formulation: Formulation,
    /// The penalty.
    pub penalty: Penalty,
    /// The number of readings.
    pub readings: usize,
    /// Whether this is the tie-break program (`socp::build` with a bound).
    pub tie_break: bool,
    /// The tolerance's bit pattern.
    pub tolerance_bits: u64,
    /// The iteration cap.
    pub max_iterations: u32,
}

/// How many solvers a thread keeps at most; past it the cache starts afresh (harmless:
/// a fresh solver gives the same result, see the module docs).
const CACHE_CAPACITY: usize = 32;

thread_local! {
    static SOLVERS: RefCell<BTreeMap<ShapeKey, DefaultSolver<f64>>> = const { RefCell::new(BTreeMap::new()) };
}

/// Clarabel's settings for a problem of this crate.
pub(crate) fn settings(key: &ShapeKey) -> DefaultSettings<f64> {
    let tol = f64::from_bits(key.tolerance_bits);
    DefaultSettings {
        verbose: false,
        max_iter: key.max_iterations,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        tol_feas: tol,
        // See the module docs: these keep a reused solver equivalent to a fresh one.
        equilibrate_enable: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        #[cfg(feature = "psd-cone")]
        chordal_decomposition_enable: false,
        // Iterative refinement of the KKT solves costs about 30 % of a solve. The ℓ∞
        // program (three cones) reaches the same fixes and statuses without it on every
        // instance we measured (noise-free and σ = 2, 6 dB road instances); the ℓ1 and ℓ2
        // programs need it (without it a quarter of the ℓ2 solves stall), so they keep it.
        // The tie-break program keeps it too (it was not measured without).
        iterative_refinement_enable: key.penalty != Penalty::LInf || key.tie_break,
        ..DefaultSettings::default()
    }
}

fn run(solver: &mut DefaultSolver<f64>) -> RawSolution {
    solver.solve();
    let s = &solver.solution;
    RawSolution { x: s.x.clone(), status: s.status, iterations: s.iterations }
}

/// Solves `problem` with a fresh solver.
///
/// # Errors
/// [`crate::Error::Solver`] if Clarabel rejects the data.
pub(crate) fn solve_fresh(problem: &ConicProblem, key: &ShapeKey) -> Result<RawSolution> {
    let mut solver = DefaultSolver::new(&problem.p, &problem.q, &problem.a, &problem.b, &problem.cones, settings(key))?;
    Ok(run(&mut solver))
}

/// Solves `problem` with this thread's solver for `key`, creating it if needed.
///
/// # Errors
/// [`crate::Error::Solver`] if Clarabel rejects the data.
pub(crate) fn solve_reusing(problem: &ConicProblem, key: &ShapeKey) -> Result<RawSolution> {
    SOLVERS.with(|cell| {
        // Re-entrance cannot happen (Clarabel never calls back into this crate), but if
        // the cache is somehow busy a fresh solver is just as correct.
        let Ok(mut cache) = cell.try_borrow_mut() else {
            return solve_fresh(problem, key);
        };
        if let Some(solver) = cache.get_mut(key) {
            if solver.update_A(&problem.a).is_ok() && solver.update_b(&problem.b).is_ok() {
                return Ok(run(solver));
            }
            // A pattern mismatch would be a bug in the builders; recover with a new solver.
            cache.remove(key);
        }
        let mut solver =
            DefaultSolver::new(&problem.p, &problem.q, &problem.a, &problem.b, &problem.cones, settings(key))?;
        let out = run(&mut solver);
        if cache.len() >= CACHE_CAPACITY {
            cache.clear();
        }
        cache.insert(*key, solver);
        Ok(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_build_the_expected_compressed_columns() {
        // [[1, 0], [0, 2], [3, 0]] with an explicit zero at (0, 1).
        let mut t = Triplets::default();
        t.push(2, 0, 3.0);
        t.push(1, 1, 2.0);
        t.push(0, 0, 1.0);
        t.push(0, 1, 0.0);
        let a = t.into_csc(3, 2);
        assert_eq!(a.colptr, vec![0, 2, 4]);
        assert_eq!(a.rowval, vec![0, 2, 0, 1]);
        assert_eq!(a.nzval, vec![1.0, 3.0, 0.0, 2.0]);
        assert!(a.check_format().is_ok());
    }
}
