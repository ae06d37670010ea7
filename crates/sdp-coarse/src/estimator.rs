//! [`SdpEstimator`]: the coarse-positioning estimator of Eq. 14/15, and its result [`SdpFix`].

use clarabel::solver::SolverStatus;
use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, MethodId, Position, PositionEstimator};

use crate::config::{Formulation, Penalty, SdpConfig};
use crate::conic::{self, ConicProblem, ShapeKey};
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
    /// Interior-point iterations.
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
    /// The formulation that was solved.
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
/// use cv2x_rss_model::{Epoch, LogDistance, MacAddress, Observation, Position, RsuId};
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
///         Observation { rsu: RsuId(i as u32), rsu_position, rssi_dbm: model.mean_rssi_dbm(d), path_loss: model }
///     })
///     .collect();
/// let epoch = Epoch { mac: MacAddress::simulated(1), time_s: 0.0, observations };
///
/// let fix = SdpEstimator::new(SdpConfig::default())?.solve(&epoch)?;
/// assert!(nalgebra::distance(&fix.position, &vehicle) < 1e-6);
/// assert!(fix.relaxation_gap_m2.abs() < 1e-6);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// [`Error::TooFewReadings`] (fewer than 3), [`Error::NonFinite`] and
/// [`Error::InvalidSquaredRange`] for unusable readings, [`Error::NotSolved`] when
/// Clarabel stops short of `Solved`/`AlmostSolved`, [`Error::Solver`] if it rejects the
/// data (not expected).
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
        let c = &self.config;
        let key = ShapeKey {
            formulation: c.formulation,
            penalty: c.penalty,
            readings: inst.len(),
            tolerance_bits: c.tolerance.to_bits(),
            max_iterations: c.max_iterations,
        };
        let problem = build(c.formulation, &inst, c.penalty)?;
        let raw =
            if c.reuse_solver { conic::solve_reusing(&problem, &key)? } else { conic::solve_fresh(&problem, &key)? };
        let flags = match raw.status {
            SolverStatus::Solved => EstimateFlags::empty(),
            SolverStatus::AlmostSolved => EstimateFlags::ALMOST_SOLVED,
            other => return Err(Error::NotSolved(other)),
        };
        let (theta, tau) = unpack(c.formulation, &raw.x);
        if !(theta.iter().all(|v| v.is_finite()) && tau.is_finite()) {
            // A "solved" status with non-finite values is a numerical failure: never
            // hand out a NaN position.
            return Err(Error::NotSolved(SolverStatus::NumericalError));
        }
        let gap = tau - (theta[0] * theta[0] + theta[1] * theta[1]);
        let mu = inst.ratio_bounds(theta, gap);
        Ok(SdpFix {
            time_s: epoch.time_s,
            position: inst.to_world(theta),
            status: raw.status,
            iterations: raw.iterations,
            lower_bound: c.penalty.apply(&mu),
            objective_at_fix: inst.objective(c.penalty, theta),
            relaxation_gap_m2: inst.scale * inst.scale * gap,
            mu,
            penalty: c.penalty,
            formulation: c.formulation,
            flags,
        })
    }

    /// The objective of the non-convex estimator, f(r̃(θ)) of Eq. 9–10, at `position`
    /// for this epoch and penalty. Every [`SdpFix::lower_bound`] of the same epoch is at
    /// most this value, for every position (Remark 4).
    ///
    /// # Errors
    /// As [`SdpEstimator::solve`] for the epoch; [`Error::NonFinite`] (name `position`,
    /// index 0) for a non-finite position.
    pub fn objective(&self, epoch: &Epoch, position: &Position) -> Result<f64> {
        if !(position.x.is_finite() && position.y.is_finite()) {
            return Err(Error::NonFinite { name: "position", index: 0 });
        }
        let inst = Instance::from_epoch(epoch)?;
        Ok(inst.objective(self.config.penalty, inst.to_normalized(position)))
    }
}

fn build(formulation: Formulation, inst: &Instance, penalty: Penalty) -> Result<ConicProblem> {
    match formulation {
        Formulation::SecondOrderCone => Ok(socp::build(inst, penalty)),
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
