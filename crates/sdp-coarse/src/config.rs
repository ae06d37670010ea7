//! The estimator's configuration: the penalty f of Eq. 9, the formulation handed to
//! Clarabel, and the solver's tolerances.

use crate::error::{Error, Result};
use cv2x_rss_model::{MethodId, param};

/// The convex penalty f of Eq. 9, applied to the auxiliary vector μ of Eq. 14.
///
/// Each μᵢ bounds the ratio residual of reading i from above,
/// $\mu_i \ge \tilde r_i = \max(\|\theta-\phi_i\|^2/\beta_i^2,\ \beta_i^2/\|\theta-\phi_i\|^2) \ge 1$
/// (Eq. 10), so every penalty is minimized by the position that makes all ratios close to one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[non_exhaustive]
pub enum Penalty {
    /// $f(\mu) = \max_i \mu_i$, the Chebyshev norm of the paper's derivation (Eq. 6–7,
    /// Remark 2): the default.
    #[default]
    LInf,
    /// $f(\mu) = \|\mu\|_2$: what the authors' released code minimizes; used by the
    /// SDP-ML-KF baseline.
    L2,
    /// $f(\mu) = \sum_i \mu_i$.
    L1,
}

impl Penalty {
    /// The value of the penalty at `mu`.
    ///
    /// An empty slice gives 0 for ℓ1/ℓ2 and −∞ for ℓ∞ (the maximum of nothing).
    pub fn apply(self, mu: &[f64]) -> f64 {
        self.apply_iter(mu.iter().copied())
    }

    /// [`Penalty::apply`] over an iterator, in the same order (so bit for bit the same
    /// value), without collecting it: the estimator's fast path allocates nothing for it.
    pub(crate) fn apply_iter(self, mu: impl Iterator<Item = f64>) -> f64 {
        match self {
            Penalty::LInf => mu.fold(f64::NEG_INFINITY, f64::max),
            Penalty::L2 => mu.map(|m| m * m).sum::<f64>().sqrt(),
            Penalty::L1 => mu.sum(),
        }
    }

    /// A short lower-case name (`"linf"`, `"l2"`, `"l1"`), e.g. for CSV columns.
    pub fn name(self) -> &'static str {
        match self {
            Penalty::LInf => "linf",
            Penalty::L2 => "l2",
            Penalty::L1 => "l1",
        }
    }
}

/// How the relaxation of Eq. 14/15 is written, and by which solver it is solved.
///
/// Every form has the same optimal value f(μ̂) and, after the [`TieBreak`], the same θ̂;
/// they differ in speed and in what they need to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[non_exhaustive]
pub enum Formulation {
    /// The exact second-order-cone form solved by this crate's dedicated solvers (the
    /// default; pure Rust, no allocation in the solver): the program of
    /// [`Formulation::SecondOrderCone`], row for row. For ℓ∞ (up to 16 readings) an
    /// exact active-set method with KKT-certified closed-form answers and no iteration,
    /// else a dense interior-point method with the Newton system reduced to 5 × 5 for
    /// ℓ∞. Faster than Clarabel on the same program (measured ratios in
    /// `docs/performance.md`); falls back to Clarabel for a program it cannot solve.
    #[default]
    Dedicated,
    /// The exact second-order-cone form solved by Clarabel. Each 2×2 LMI of Eq. 15 is
    /// the rotated cone $s_i\mu_i \ge \beta_i^2$, and since X enters only through tr(X),
    /// the 3×3 LMI of Eq. 14 is the rotated cone $\tau \ge \|\theta\|^2$ with τ = tr(X).
    SecondOrderCone,
    /// The literal SDP with Clarabel's PSD cone: the 2×2 and 3×3 LMIs as written in
    /// Eq. 14/15. Needs the `psd-cone` cargo feature (BLAS/LAPACK); without it, asking
    /// for this form is [`Error::Unavailable`]. Its tie-break program is the
    /// second-order-cone one, solved by Clarabel.
    PsdCone,
}

impl Formulation {
    /// A short lower-case name (`"dedicated"`, `"soc"`, `"psd"`).
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Dedicated => "dedicated",
            Formulation::SecondOrderCone => "soc",
            Formulation::PsdCone => "psd",
        }
    }

    /// Whether this build can solve the formulation.
    pub fn is_available(self) -> bool {
        match self {
            Formulation::Dedicated | Formulation::SecondOrderCone => true,
            Formulation::PsdCone => cfg!(feature = "psd-cone"),
        }
    }
}

/// Which point of the optimal set of Eq. 14 a fix reports when the optimum is not unique.
///
/// When the readings that fix the optimal value come from RSUs on one line (three RSUs
/// on one side of a road), the optimal set is a segment across that line, metres long:
/// along it the relaxation gap trades against the distance to the line, at the same
/// optimal value. Interior-point solvers stop somewhere inside it, each at its own
/// point; a tie-break makes the fix a property of the program instead of the solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[non_exhaustive]
pub enum TieBreak {
    /// The point of the optimal set with the **largest relaxation gap**
    /// $\operatorname{tr}X - \|\theta\|^2$ (the default). A second program over the
    /// optimal set, f(μ) ≤ f(μ̂)·(1 + δ) with δ = 10·[`SdpConfig::tolerance`],
    /// maximizes τ − ‖θ‖² — concave, so its maximizer is unique, frame-invariant and,
    /// where the optimum of Eq. 14 is unique, that optimum. On a segment across an RSU
    /// line it is the segment's centre, the foot of the perpendicular on the line
    /// (measured to give lower errors than the solvers' own points: `docs/sdp-coarse.md`).
    /// Both solvers solve the same second program, so they return the same point. It is
    /// skipped when the first solution shows the optimal set to be a single point: a
    /// relaxation gap ≤ δ (≤ 10·δ for the last iterate of the dedicated ℓ∞
    /// interior-point method, whose gap is known only to its accuracy), or (ℓ∞) a certificate from the constraints active at the
    /// first solution that every point feasible for the second program lies within
    /// 10⁻⁶ of it in the normalized frame (≈ 50–100 µm on the paper's road).
    #[default]
    MaxGap,
    /// No second program: the point the solver stops at (one solve; which point of a
    /// non-unique optimal set it is depends on the solver).
    SolverPoint,
}

impl TieBreak {
    /// A short lower-case name (`"max_gap"`, `"solver_point"`).
    pub fn name(self) -> &'static str {
        match self {
            TieBreak::MaxGap => "max_gap",
            TieBreak::SolverPoint => "solver_point",
        }
    }
}

/// Configuration of [`SdpEstimator`](crate::SdpEstimator).
///
/// Build it with struct-update syntax from [`SdpConfig::default`] and validate it with
/// [`SdpConfig::validate`] (which [`SdpEstimator::new`](crate::SdpEstimator::new) calls).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdpConfig {
    /// The penalty f of Eq. 9. Default ℓ∞ (the paper's derivation).
    pub penalty: Penalty,
    /// The form of the program and its solver. Default [`Formulation::Dedicated`].
    pub formulation: Formulation,
    /// The point reported when the optimum is not unique. Default [`TieBreak::MaxGap`].
    pub tie_break: TieBreak,
    /// The solver's absolute and relative duality-gap tolerance and its feasibility
    /// tolerance (Clarabel's `tol_gap_abs`, `tol_gap_rel`, `tol_feas`; the dedicated
    /// solver uses the same three with the same meaning), applied to the normalized
    /// problem (see the crate docs). Default `1e-8`, Clarabel's own default: on noisy
    /// road instances every penalty then ends `Solved`, while at `1e-9` and below a few
    /// per thousand stop at `AlmostSolved` (ℓ2 most often), because the problem's
    /// degenerate optimum limits the attainable accuracy in double precision. The
    /// position error due to the tolerance is about the tolerance times the length
    /// scale: ≲ 10 µm at `1e-8`, ≲ 0.2 µm at `1e-10` for noise-free road-sized
    /// instances (see `docs/sdp-coarse.md`). Must lie in `[1e-14, 1e-3]`.
    pub tolerance: f64,
    /// The solver's iteration cap per program (Clarabel's `max_iter`). Default 100; a
    /// well-posed instance takes about 10–20 iterations. Must be at least 1.
    pub max_iterations: u32,
    /// Reuse one Clarabel solver per thread and problem shape, updating its data in
    /// place (`update_A`, `update_b`) instead of building and analysing the problem
    /// anew; for the dedicated solver, reuse the thread's workspace. Default `true`. The fix is bit-for-bit the same either way (the crate
    /// disables Clarabel's data equilibration, the only state a reused solver would
    /// carry over; see the crate docs), so this only changes the speed.
    pub reuse_solver: bool,
    /// The method put into [`cv2x_rss_model::Estimate::method`]: the one whose coarse
    /// stage this is. Default [`MethodId::Sdp`]; SDP-ML-KF sets [`MethodId::SdpMl`].
    pub method: MethodId,
}

impl Default for SdpConfig {
    fn default() -> Self {
        SdpConfig {
            penalty: Penalty::LInf,
            formulation: Formulation::Dedicated,
            tie_break: TieBreak::MaxGap,
            tolerance: 1e-8,
            max_iterations: 100,
            reuse_solver: true,
            method: MethodId::Sdp,
        }
    }
}

impl SdpConfig {
    /// The smallest admissible [`SdpConfig::tolerance`].
    pub const MIN_TOLERANCE: f64 = 1e-14;
    /// The largest admissible [`SdpConfig::tolerance`].
    pub const MAX_TOLERANCE: f64 = 1e-3;

    /// The default configuration with another penalty.
    pub fn with_penalty(penalty: Penalty) -> Self {
        SdpConfig { penalty, ..SdpConfig::default() }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::Model`] with [`cv2x_rss_model::Error::InvalidParameter`] naming the field
    /// (`tolerance`, `max_iterations`); [`Error::Unavailable`] for a formulation this
    /// build lacks.
    pub fn validate(&self) -> Result<()> {
        param::in_range("tolerance", self.tolerance, Self::MIN_TOLERANCE, Self::MAX_TOLERANCE)?;
        param::at_least("max_iterations", self.max_iterations as usize, 1)?;
        if !self.formulation.is_available() {
            return Err(Error::Unavailable(self.formulation.name()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn penalties_match_their_definitions() {
        let mu = [1.5, 3.0, 2.0];
        assert_relative_eq!(Penalty::LInf.apply(&mu), 3.0);
        assert_relative_eq!(Penalty::L1.apply(&mu), 6.5);
        assert_relative_eq!(Penalty::L2.apply(&mu), (2.25f64 + 9.0 + 4.0).sqrt());
    }

    #[test]
    fn the_default_configuration_is_valid_and_uses_the_papers_penalty() {
        let c = SdpConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!(c.penalty, Penalty::LInf);
        assert_eq!(c.formulation, Formulation::Dedicated);
        assert_eq!(c.tie_break, TieBreak::MaxGap);
    }

    #[test]
    fn invalid_fields_are_rejected_by_name() {
        for tol in [0.0, -1e-8, f64::NAN, 1e-20, 0.5] {
            let c = SdpConfig { tolerance: tol, ..SdpConfig::default() };
            assert!(
                matches!(
                    c.validate(),
                    Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "tolerance", .. }))
                ),
                "{tol}"
            );
        }
        let c = SdpConfig { max_iterations: 0, ..SdpConfig::default() };
        assert!(matches!(
            c.validate(),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "max_iterations", .. }))
        ));
    }

    #[test]
    fn the_psd_form_is_available_exactly_with_its_feature() {
        let c = SdpConfig { formulation: Formulation::PsdCone, ..SdpConfig::default() };
        if cfg!(feature = "psd-cone") {
            assert!(c.validate().is_ok());
        } else {
            assert!(matches!(c.validate(), Err(Error::Unavailable("psd"))));
        }
    }
}
