//! [`SdpEstimator`]: the coarse-positioning estimator of Eq. 14/15, and its result [`SdpFix`].

use clarabel::solver::SolverStatus;
use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, LogDistance, MethodId, Position, PositionEstimator, param};

use crate::config::{Formulation, Penalty, SdpConfig, TieBreak};
use crate::conic::{self, ConicProblem, ShapeKey};
use crate::dedicated;
use crate::error::{Error, Result};
use crate::instance::Instance;
use crate::socp;

/// One coarse fix with the solver's diagnostics.
///
/// The optimal value of the non-convex estimator of Eq. 9 over all positions lies in
/// `[lower_bound, objective_at_fix]` (Remark 4); when the relaxation gap is zero the two
/// meet (up to the solver tolerance) and the fix is the global minimizer of Eq. 9.
#[derive(Debug, Clone, PartialEq)]
pub struct SdpFix {
    /// The epoch's instant (s).
    pub time_s: f64,
    /// The estimated position θ̂ (m), in the frame of the RSU positions.
    pub position: Position,
    /// Clarabel's status: `Solved` or `AlmostSolved` (anything else is
    /// [`Error::NotSolved`]).
    pub status: SolverStatus,
    /// Interior-point iterations, over both programs when the tie-break program runs
    /// (0 for a program the dedicated solver solved exactly: most ℓ∞ fixes).
    pub iterations: u32,
    /// f(μ̂), the optimal value of the relaxation (Eq. 14). Since the relaxation
    /// minimizes over a larger set, this is a lower bound of the optimal value of
    /// Eq. 9, $\min_\theta f(\tilde r(\theta))$ (Remark 4). Dimensionless; at least 1
    /// for ℓ∞, √N for ℓ2 and N for ℓ1. It attains that floor whenever the relaxation
    /// can match every range: always for exact ranges, and also for inconsistent ones
    /// that a positive relaxation gap absorbs (e.g. ranges that are all too long), in
    /// which case the bound is not tight and `objective_at_fix` is larger.
    pub lower_bound: f64,
    /// f(r̃(θ̂)), the objective of Eq. 9 evaluated at the fix: an upper bound of the
    /// same optimal value (θ̂ is feasible for Eq. 9). +∞ if θ̂ coincides with an RSU.
    pub objective_at_fix: f64,
    /// The relaxation gap $\operatorname{tr}(\hat X) - \|\hat\theta\|^2$ (m²), which is
    /// τ̂ − ‖θ̂‖² in the second-order-cone form. Zero (to solver tolerance) means the
    /// relaxation is tight: θ̂ is the global optimum of Eq. 13 (Remark 4). A clearly
    /// positive gap means the readings are inconsistent or the geometry leaves the
    /// position ambiguous (e.g. collinear RSUs, where the gap is the squared distance to
    /// the RSU line).
    pub relaxation_gap_m2: f64,
    /// μ̂, one ratio bound per reading in epoch order (dimensionless, ≥ 1): the
    /// smallest μ the relaxed constraints of Eq. 14/15 allow at the solution (θ̂, X̂),
    /// $\hat\mu_i = \max(\hat s_i/\beta_i^2,\ \beta_i^2/\hat s_i)$ with
    /// $\hat s_i = \operatorname{tr}\hat X - 2\phi_i^T\hat\theta + \|\phi_i\|^2$. Derived
    /// the same way for every formulation and penalty (for ℓ∞ the solver itself only
    /// carries their maximum, see the crate docs).
    pub mu: Vec<f64>,
    /// The penalty that was minimized.
    pub penalty: Penalty,
    /// The formulation that produced the fix: the configured one, except
    /// [`Formulation::SecondOrderCone`] when the dedicated solver stopped without a fix
    /// on one of the fix's programs and Clarabel solved that program instead (the
    /// fallback, see `docs/sdp-coarse.md`).
    pub formulation: Formulation,
    /// [`EstimateFlags::ALMOST_SOLVED`] for an `AlmostSolved` status, else empty.
    pub flags: EstimateFlags,
}

impl SdpFix {
    /// `objective_at_fix − lower_bound`: how far, at most, θ̂'s value of Eq. 9 is from
    /// the global optimum (≈ 0 when the relaxation is tight; may be a tiny negative
    /// number from the solver tolerance).
    pub fn optimality_gap(&self) -> f64 {
        self.objective_at_fix - self.lower_bound
    }

    /// The fix as an [`Estimate`] of `method`.
    pub fn to_estimate(&self, method: MethodId) -> Estimate {
        Estimate { time_s: self.time_s, position: self.position, covariance: None, method, flags: self.flags }
    }
}

/// The coarse-positioning estimator of CV2X-LOCA (§III-C): the convex relaxation of
/// the ratio-residual estimator of Eq. 9, solved by Clarabel.
///
/// For one snapshot of N ≥ 3 readings (φᵢ, Pᵢ, γᵢ) it solves
///
/// $$\min_{\theta,X,\mu} f(\mu)\ \text{ s.t. }\ s_i \le \beta_i^2\mu_i,\
///   \begin{bmatrix}s_i & \beta_i\\ \beta_i & \mu_i\end{bmatrix} \succeq 0,\
///   \begin{bmatrix}X & \theta\\ \theta^T & 1\end{bmatrix} \succeq 0,\qquad
///   s_i = \operatorname{tr}X - 2\phi_i^T\theta + \|\phi_i\|^2,$$
///
/// with βᵢ² the squared-range estimate of Eq. 8 computed from each reading's own
/// path-loss model, so corrected exponents γ̂ᵢ (Eq. 21) apply per reading.
///
/// The estimator holds only its configuration: it is `Send + Sync` and can be shared
/// by threads; each thread keeps its own reusable solvers (see [`SdpConfig::reuse_solver`]),
/// and the result never depends on the thread or on what it solved before.
///
/// # Examples
/// ```
/// use cv2x_rss_model::{Epoch, LogDistance, VehicleId, Observation, Position, RsuId};
/// use cv2x_sdp_coarse::{SdpConfig, SdpEstimator};
///
/// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
/// let vehicle = Position::new(20.0, 5.0);
/// let observations = [(0.0, 0.0), (60.0, 0.0), (30.0, 16.0)]
///     .iter()
///     .enumerate()
///     .map(|(i, &(x, y))| {
///         let rsu_position = Position::new(x, y);
///         let d = nalgebra::distance(&vehicle, &rsu_position);
///         Observation { rsu: RsuId::from(i as u32), rsu_position, rssi_dbm: model.mean_rssi_dbm(d), path_loss: model }
///     })
///     .collect();
/// let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations };
///
/// let fix = SdpEstimator::new(SdpConfig::default())?.solve(&epoch)?;
/// assert!(nalgebra::distance(&fix.position, &vehicle) < 1e-6);
/// assert!(fix.relaxation_gap_m2.abs() < 1e-6);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// [`Error::Model`] with [`cv2x_rss_model::Error::TooFewReadings`] (fewer than 3),
/// [`Error::NonFiniteReading`] and [`Error::InvalidSquaredRange`] for unusable readings,
/// [`Error::NotSolved`] when the solver stops short of `Solved`/`AlmostSolved`,
/// [`Error::Solver`] if Clarabel rejects the data (not expected).
///
/// # Panics
/// Never on user input.
///
/// # Units
/// RSU positions and the fix in metres; RSSI in dBm; the relaxation gap in m²; μ and
/// the objective values dimensionless.
///
/// # Reference
/// Huang, Chen et al., CV2X-LOCA, §III-C, Eq. 8–15 and Remark 4; the relaxation of
/// Ouyang, Wong and Woo, "Received signal strength-based wireless localization via
/// semidefinite programming: noncooperative and cooperative schemes", IEEE TVT 2010.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SdpEstimator {
    config: SdpConfig,
}

impl SdpEstimator {
    /// An estimator with a validated configuration.
    ///
    /// # Errors
    /// As [`SdpConfig::validate`].
    pub fn new(config: SdpConfig) -> Result<Self> {
        config.validate()?;
        Ok(SdpEstimator { config })
    }

    /// The configuration.
    pub fn config(&self) -> &SdpConfig {
        &self.config
    }

    /// Solves the relaxation for one epoch.
    ///
    /// # Errors
    /// See the type's docs.
    pub fn solve(&self, epoch: &Epoch) -> Result<SdpFix> {
        let inst = Instance::from_epoch(epoch)?;
        self.solve_instance(&inst, epoch.time_s)
    }

    /// A one-off fix from RSU positions and RSSI readings alone, all with one path-loss
    /// model: `readings` holds (RSU position φᵢ in m, RSSI Pᵢ in dBm). The fix's
    /// `time_s` is 0. For per-reading models (C-RSU-corrected γ̂ᵢ) build an [`Epoch`]
    /// and call [`SdpEstimator::solve`].
    ///
    /// # Examples
    /// ```
    /// use cv2x_sdp_coarse::{LogDistance, Position, SdpEstimator};
    ///
    /// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
    /// let vehicle = Position::new(20.0, 5.0);
    /// let readings: Vec<(Position, f64)> = [(0.0, 0.0), (60.0, 0.0), (30.0, 16.0)]
    ///     .map(|(x, y)| Position::new(x, y))
    ///     .map(|p| (p, model.mean_rssi_dbm(nalgebra::distance(&p, &vehicle))))
    ///     .to_vec();
    /// let fix = SdpEstimator::default().fix_from(&readings, &model)?;
    /// assert!(nalgebra::distance(&fix.position, &vehicle) < 1e-5);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`SdpEstimator::solve`]; reading indices are positions in `readings`.
    pub fn fix_from(&self, readings: &[(Position, f64)], model: &LogDistance) -> Result<SdpFix> {
        let inst = Instance::from_readings(readings.iter().map(|&(p, rssi)| (p, rssi, model.squared_range_m2(rssi))))?;
        self.solve_instance(&inst, 0.0)
    }

    fn solve_instance(&self, inst: &Instance, time_s: f64) -> Result<SdpFix> {
        let c = &self.config;
        let first = self.point(inst, None)?;
        let mut status = accepted(first.status)?;
        let mut iterations = first.iterations;
        let lower_bound = inst.bound_value(c.penalty, first.theta, first.gap());
        let mut point = first;
        let mut fell_back = first.fell_back;
        // The tie-break program over {f(μ) ≤ f(μ̂)(1 + δ)} (see `TieBreak::MaxGap`) is
        // skipped in two cases. (1) A relaxation gap of (nearly) zero at the first
        // solution means the optimal set is (nearly) a single point: an interior-point
        // method stops in the relative interior of the optimal set, where the gap,
        // concave, is positive as soon as it is positive anywhere on the set, and the
        // exact ℓ∞ methods certify a unique optimum. "Nearly zero" depends on where the
        // point comes from. The ℓ∞ interior-point method returns either an exact optimum
        // (its shortcuts) or its last iterate, and which one is decided by rounding, so
        // by the frame. When the RSUs that set the value are nearly collinear, the set
        // {f ≤ f(μ̂)(1 + δ)} stretches centimetres from a zero-gap optimum, and the
        // tie-break program's point lies at its far end. So an iterate that is 5.5·10⁻⁷
        // from that optimum's zero gap must not trigger the tie-break program when the
        // exact point in another frame does not: that moved the fix by 6 cm. Such an
        // iterate is held to `ITERATE_GAP_SLACK`, every exact point to δ. (2) ℓ∞: the
        // first solution certifies that every point feasible for the tie-break program
        // lies within `TIE_BREAK_RADIUS` of it (`unique`: the optimal set is a single
        // point with a positive gap).
        let bound = lower_bound * (1.0 + TIE_BREAK_SLACK * c.tolerance);
        let certified = || {
            c.penalty == Penalty::LInf
                && crate::unique::tie_break_radius(inst, first.theta, first.gap(), lower_bound, bound)
                    <= TIE_BREAK_RADIUS
        };
        let zero_gap = c.tolerance * if first.linf_iterate { ITERATE_GAP_SLACK } else { TIE_BREAK_SLACK };
        let unique_at_zero_gap = first.gap() <= zero_gap;
        if c.tie_break == TieBreak::MaxGap && !unique_at_zero_gap && !certified() {
            let second = if bound.is_finite() { self.point(inst, Some(bound)).ok() } else { None };
            match second {
                Some(p) if accepted(p.status).is_ok() => {
                    iterations += p.iterations;
                    status = worse(status, p.status);
                    fell_back |= p.fell_back;
                    point = p;
                }
                // The second program failed (not seen in the cross-check runs): keep the
                // first solution and flag the fix.
                other => {
                    iterations += other.map_or(0, |p| p.iterations);
                    status = SolverStatus::AlmostSolved;
                }
            }
        }
        let (theta, gap) = (point.theta, point.gap());
        let mu = inst.ratio_bounds(theta, gap);
        let flags =
            if status == SolverStatus::AlmostSolved { EstimateFlags::ALMOST_SOLVED } else { EstimateFlags::empty() };
        Ok(SdpFix {
            time_s,
            position: inst.to_world(theta),
            status,
            iterations,
            lower_bound,
            objective_at_fix: inst.objective(c.penalty, theta),
            relaxation_gap_m2: inst.scale * inst.scale * gap,
            mu,
            penalty: c.penalty,
            formulation: if fell_back { Formulation::SecondOrderCone } else { c.formulation },
            flags,
        })
    }

    /// One program solved by the configured solver: the relaxation (`bound` = None) or
    /// the tie-break program.
    ///
    /// **Fallback.** If the dedicated solver stops without a fix (a status other than
    /// `Solved`/`AlmostSolved`, or non-finite values: 0.0 % to 0.02 % of the cross-check
    /// family, nearly collinear RSUs), the same program is solved by Clarabel
    /// ([`Formulation::SecondOrderCone`]) and its answer is used; the fix then reports
    /// that formulation. No fix is lost to the dedicated solver, and the result is still
    /// a pure function of the epoch.
    fn point(&self, inst: &Instance, bound: Option<f64>) -> Result<Point> {
        let first = self.point_with(self.config.formulation, inst, bound)?;
        if self.config.formulation == Formulation::Dedicated && accepted(first.status).is_err() {
            let other = self.point_with(Formulation::SecondOrderCone, inst, bound)?;
            return Ok(Point { iterations: first.iterations + other.iterations, fell_back: true, ..other });
        }
        Ok(first)
    }

    /// One program solved by `formulation`'s solver.
    fn point_with(&self, formulation: Formulation, inst: &Instance, bound: Option<f64>) -> Result<Point> {
        let c = &self.config;
        let raw = match (formulation, bound) {
            (Formulation::Dedicated, _) => {
                let settings = crate::ipm::Settings::new(c.tolerance, c.max_iterations);
                let p = dedicated::solve(inst, c.penalty, bound, &settings, c.reuse_solver);
                Point {
                    theta: p.theta,
                    tau: p.tau,
                    status: p.outcome.status,
                    iterations: p.outcome.iterations,
                    fell_back: false,
                    linf_iterate: p.iterate,
                }
            }
            (formulation, _) => {
                // The PSD form's tie-break program is the SOC one (same optimal set).
                let formulation = if bound.is_some() { Formulation::SecondOrderCone } else { formulation };
                let key = ShapeKey {
                    formulation,
                    penalty: c.penalty,
                    readings: inst.len(),
                    tie_break: bound.is_some(),
                    tolerance_bits: c.tolerance.to_bits(),
                    max_iterations: c.max_iterations,
                };
                let problem = build(formulation, inst, c.penalty, bound)?;
                let raw = if c.reuse_solver {
                    conic::solve_reusing(&problem, &key)?
                } else {
                    conic::solve_fresh(&problem, &key)?
                };
                let (theta, tau) = unpack(formulation, &raw.x);
                Point {
                    theta,
                    tau,
                    status: raw.status,
                    iterations: raw.iterations,
                    fell_back: false,
                    linf_iterate: false,
                }
            }
        };
        if !(raw.theta.iter().all(|v| v.is_finite()) && raw.tau.is_finite()) {
            // A "solved" status with non-finite values is a numerical failure: never
            // hand out a NaN position.
            return Ok(Point { status: SolverStatus::NumericalError, ..raw });
        }
        Ok(raw)
    }

    /// The objective of the non-convex estimator, f(r̃(θ)) of Eq. 9–10, at `position`
    /// for this epoch and penalty. Every [`SdpFix::lower_bound`] of the same epoch is at
    /// most this value, for every position (Remark 4).
    ///
    /// # Errors
    /// As [`SdpEstimator::solve`] for the epoch; [`Error::Model`] with
    /// [`cv2x_rss_model::Error::NonFinite`] (name `position`) for a non-finite position.
    pub fn objective(&self, epoch: &Epoch, position: &Position) -> Result<f64> {
        param::finite("position", position.x)?;
        param::finite("position", position.y)?;
        let inst = Instance::from_epoch(epoch)?;
        Ok(inst.objective(self.config.penalty, inst.to_normalized(position)))
    }
}

/// δ of [`TieBreak::MaxGap`] in units of the tolerance.
const TIE_BREAK_SLACK: f64 = 10.0;
/// Rule (1)'s zero-gap threshold for an iterate of the ℓ∞ interior-point method, in
/// units of the tolerance (10⁻⁶ at the default): such an iterate's gap is only as
/// accurate as the solver's stopping test, e.g. 5.5·10⁻⁷ where the exact optimum has
/// gap 0 (the `estimator.proptest-regressions` case). Measured on 20,000 random frame
/// changes: thresholds from 10⁻⁶ to 10⁻⁴ keep the fixes within 5.4·10⁻⁵ m of each other,
/// 10⁻⁷ (the exact points' threshold) moves 3 of them by 1–10 cm; at 10⁻⁵ the
/// cross-check with Clarabel fails (a nearly collinear case 1.9 cm apart).
const ITERATE_GAP_SLACK: f64 = 100.0;
/// The radius (normalized units: 10⁻⁶·L, ≈ 50–100 µm on the paper's road) within which
/// a certified single-point optimum stands for the tie-break program's point (`unique`).
const TIE_BREAK_RADIUS: f64 = 1e-6;

/// A solution of one program in the normalized frame.
#[derive(Debug, Clone, Copy)]
struct Point {
    theta: [f64; 2],
    tau: f64,
    status: SolverStatus,
    iterations: u32,
    /// Whether the dedicated solver failed and Clarabel solved the program instead.
    fell_back: bool,
    /// Whether the point is an iterate of the ℓ∞ interior-point method (`dedicated::Point::iterate`).
    linf_iterate: bool,
}

impl Point {
    /// τ' − ‖θ'‖².
    fn gap(&self) -> f64 {
        self.tau - (self.theta[0] * self.theta[0] + self.theta[1] * self.theta[1])
    }
}

/// `Solved` and `AlmostSolved` are fixes; anything else is [`Error::NotSolved`].
fn accepted(status: SolverStatus) -> Result<SolverStatus> {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(status),
        other => Err(Error::NotSolved(other)),
    }
}

fn worse(a: SolverStatus, b: SolverStatus) -> SolverStatus {
    if a == SolverStatus::Solved { b } else { a }
}

fn build(formulation: Formulation, inst: &Instance, penalty: Penalty, bound: Option<f64>) -> Result<ConicProblem> {
    match formulation {
        Formulation::SecondOrderCone | Formulation::Dedicated => Ok(socp::build(inst, penalty, bound)),
        #[cfg(feature = "psd-cone")]
        Formulation::PsdCone => Ok(crate::psd::build(inst, penalty)),
        #[cfg(not(feature = "psd-cone"))]
        Formulation::PsdCone => Err(Error::Unavailable(formulation.name())),
    }
}

fn unpack(formulation: Formulation, x: &[f64]) -> ([f64; 2], f64) {
    match formulation {
        #[cfg(feature = "psd-cone")]
        Formulation::PsdCone => crate::psd::unpack(x),
        // Without the feature the PSD form never gets this far (`build` refuses it).
        _ => socp::unpack(x),
    }
}

impl PositionEstimator for SdpEstimator {
    type Error = Error;

    fn method(&self) -> MethodId {
        self.config.method
    }

    /// [`SdpEstimator::solve`], keeping the position and flags.
    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        Ok(self.solve(epoch)?.to_estimate(self.config.method))
    }
}
