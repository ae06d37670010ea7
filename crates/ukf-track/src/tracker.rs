//! [`Filtered`]: any [`PositionEstimator`] turned into a [`Tracker`] by filtering its
//! fixes through the UKF (or the linear Kalman filter) on the CVLC model, and its
//! configuration [`TrackerConfig`] with the `paper` and tuned presets.
//!
//! This is stage 4 of CV2X-LOCA (SDP fixes + UKF) and the filtering half of the
//! GRNN-UKF, CF-LS-UKF and SDP-ML-KF baselines.
//!
//! # One step
//! For each epoch (time must not decrease):
//! 1. if the epoch is locatable (≥ 3 observations) the estimator runs; its outcome is
//!    kept as [`Filtered::last_coarse`]; a fix that is not finite, or fails
//!    [`TrackerConfig::plausibility`] (flagged [`IMPLAUSIBLE`](EstimateFlags::IMPLAUSIBLE)),
//!    is not usable: it is treated as missing;
//! 2. if the last accepted fix is older than [`TrackerConfig::max_gap_s`], the track is
//!    dropped instead of predicted across the gap;
//! 3. without a track there is nothing to report: [`Error::NoFixYet`];
//! 4. the first usable fix initialises the filter ([`Initialisation`]), flagged
//!    [`INITIALISED`](EstimateFlags::INITIALISED), plus
//!    [`RESTARTED`](EstimateFlags::RESTARTED) when an earlier track was dropped;
//! 5. afterwards the filter predicts to the epoch's instant and, given a fix, updates with
//!    it; without one the step is predict-only, flagged
//!    [`PREDICT_ONLY`](EstimateFlags::PREDICT_ONLY); a fix rejected by the gate is
//!    flagged `GATED | PREDICT_ONLY` (the position is then the prediction). A
//!    predict-only step later than [`TrackerConfig::predict_horizon_s`] after the last
//!    accepted fix fails with [`Error::PredictionHorizon`] (the track is kept);
//! 6. a step whose filter fails numerically, or leaves a covariance that is not finite
//!    and positive definite (up to the jitter of [`crate::linalg::robust_cholesky`]),
//!    drops the track — it is never reported nor propagated — and restarts it from this
//!    epoch's fix if there is one (else [`Error::NoFixYet`]).
//!
//! The estimate's position is the filter's, its covariance the position block of `P`,
//! its flags the step's flags plus those of the fix used (`ALMOST_SOLVED`,
//! `NOMINAL_GAMMA`, `FALLBACK`, `NOT_CONVERGED`, `ORACLE`).

#![allow(non_snake_case)]

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, MethodId, Plausibility, Position, PositionEstimator, Tracker};
use nalgebra::{Matrix2, Matrix4, Vector4};

use crate::error::{Error, Result, finite, positive, positive_or_infinite, time_reversed};
use crate::filter::{CvFilter, Filter, Gate, Innovation};
use crate::kf::KalmanFilter;
use crate::linalg::{robust_cholesky, validate_covariance};
use crate::models::{Cvlc, PositionObservation, ProcessNoise, StateObservation, differenced_measurement};
use crate::sigma::MerweScaled;
use crate::state::{State, StateAndCovariance, StateCovariance, VX, VY, X, Y};
use crate::ukf::Ukf;

/// Which filter runs over the fixes.
#[derive(Debug, Clone, PartialEq)]
pub enum FilterKind {
    /// The unscented Kalman filter with these sigma points (CV2X-LOCA, GRNN-UKF,
    /// CF-LS-UKF).
    Ukf(MerweScaled),
    /// The linear Kalman filter (SDP-ML-KF).
    Linear,
}

/// Where the covariance `R` of a position fix comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeasurementNoise {
    /// The same `R` (m²) for every fix.
    Fixed(Matrix2<f64>),
    /// The fix's own covariance ([`Estimate::covariance`]) when it has a finite,
    /// symmetric positive-definite one, `fallback` otherwise.
    FromFix {
        /// `R` (m²) for fixes without a usable covariance.
        fallback: Matrix2<f64>,
    },
}

/// What the filter observes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObservationConfig {
    /// The fix's position `[x, y]` ([`PositionObservation`]).
    Position(MeasurementNoise),
    /// `[x, vₓ, y, v_y]` with velocities differenced from the previous accepted fix
    /// ([`StateObservation`], the `paper` preset's reading of Eq. 28). When there is no
    /// earlier fix, or it has the same instant, the update uses the position only, with
    /// the position block of `R`.
    DifferencedState {
        /// The 4×4 `R` in the `[x, vₓ, y, v_y]` order.
        R: Matrix4<f64>,
    },
}

/// How the velocity of a new track is initialised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialVelocity {
    /// Zero, with the variances of [`InitialCovariance`]: the direction of travel is not
    /// known from one fix.
    Zero,
    /// Zero at the first fix; at the second fix (later instant) the filter is
    /// re-initialised by two-point differencing (Bar-Shalom et al. 2001, §5.5.3):
    /// `x = z₂`, `v = (z₂ − z₁)/Δt`, `P_pp = R₂`, `P_pv = R₂/Δt`, `P_vv = (R₁ + R₂)/Δt²`.
    /// Both steps are flagged `INITIALISED`. At 10 Hz with metre-level fixes the
    /// differenced velocity is very noisy (σ ≈ √2·σ_fix/Δt), so `Zero` with a wide
    /// velocity prior is usually better.
    TwoPoint,
    /// The authors' released code: the track starts **at the first fix** with state
    /// `[z₁, (z₂ − z₁)/Δt]` (position of the first fix, velocity the difference to the
    /// second over their time difference Δt = t₂ − t₁) and covariance `P0` of
    /// [`InitialCovariance`]; the second fix is then an ordinary predict + update from
    /// t₁ to t₂. Until the second fix arrives the filter holds the first fix with zero
    /// velocity (predict-only steps in between report it). The code's `x₂ − x₁` is a
    /// velocity per step of its T = 1 s, i.e. this difference quotient when Δt = T.
    /// Both fix steps are flagged `INITIALISED`.
    FirstDifference,
}

/// The covariance of a new track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialCovariance {
    /// A fixed `P0` in the `[x, vₓ, y, v_y]` order (Eq. 28's `Z0` for the `paper` preset).
    Fixed(Matrix4<f64>),
    /// Position block = the `R` of the initialising fix; velocity variances
    /// `sigma_vx²`, `sigma_vy²` (m/s); no position–velocity correlation.
    FromFix {
        /// Standard deviation of the initial vₓ (m/s).
        sigma_vx: f64,
        /// Standard deviation of the initial v_y (m/s).
        sigma_vy: f64,
    },
}

/// How a track starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Initialisation {
    /// The initial velocity.
    pub velocity: InitialVelocity,
    /// The initial covariance.
    pub covariance: InitialCovariance,
}

/// How [`TrackerConfig::authors_with`] carries the authors' per-step process noise,
/// given for their step T = 1 s, to the data's Δt (0.1 s in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AuthorsProcessNoise {
    /// `Q` as printed, added once per filter step whatever Δt
    /// ([`ProcessNoise::HeldPerStep`]): the code's loop run on the paper's 10 Hz data
    /// unchanged. The default: it is what the released code does per iteration.
    #[default]
    HeldPerStep,
    /// `Q` as printed is the noise of one T = 1 s step and accrues in proportion to
    /// time, `Q·Δt/1 s` ([`ProcessNoise::PerStep`] with `nominal_dt = 1`): white noise
    /// on every state component (a random walk per component, as a diagonal `Q` implies;
    /// a continuous white-noise *acceleration* would instead couple position and
    /// velocity, [`ProcessNoise::Cwna`]). At Δt = 0.1 s this is a tenth of the first.
    ScaledWithDt,
}

/// The authors' per-step process noise `Q = 0.01·diag(2, 2.5, 2, 2.5)` in the
/// `[x, vₓ, y, v_y]` order (`Algorithm/SDP_A_UKF/main.m`).
pub const AUTHORS_Q_DIAGONAL: [f64; 4] = [0.02, 0.025, 0.02, 0.025];

/// The step `T` (s) the authors' `Q` is given for.
pub const AUTHORS_STEP_S: f64 = 1.0;

/// The configuration of a [`Filtered`] tracker.
///
/// # Presets
/// - [`TrackerConfig::paper`]: one documented reading of the paper's Eq. 28.
/// - [`TrackerConfig::cvlc`] (the [`Default`]): the UKF with noise chosen from the
///   physics of the scenario.
/// - [`TrackerConfig::linear_cv`]: the same noise with the linear Kalman filter.
/// - [`TrackerConfig::authors`]: the tuning of the authors' released MATLAB code.
///
/// None of the values is tuned against a test's error.
///
/// # Gaps, horizon and plausibility (every preset)
/// - [`max_gap_s`](Self::max_gap_s) (default [`DEFAULT_MAX_GAP_S`] = 3 s): longer
///   without an accepted fix, the track is dropped and restarts from the next fix;
/// - [`predict_horizon_s`](Self::predict_horizon_s) (default
///   [`DEFAULT_PREDICT_HORIZON_S`] = 2 s): predict-only steps later than this after the
///   last accepted fix give no position ([`Error::PredictionHorizon`]);
/// - [`plausibility`](Self::plausibility) (default `Some(Plausibility::default())`):
///   a coarse fix that fails the check is treated as missing.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// UKF or linear Kalman filter.
    pub filter: FilterKind,
    /// The process noise of the CVLC model.
    pub process_noise: ProcessNoise,
    /// What is observed and with which noise.
    pub observation: ObservationConfig,
    /// How a track starts.
    pub initialisation: Initialisation,
    /// The χ² gate probability, or `None` for no gate (the default). With the
    /// [`ObservationConfig::DifferencedState`] observation the gate tests the position
    /// part of the innovation only (χ² with 2 degrees of freedom): the differenced
    /// velocities are functions of the same fixes, with a noise of about
    /// `√2·σ_fix/Δt` that no fixed `R` describes, so a 4-dof test of them rejects most
    /// good fixes.
    pub gate_probability: Option<f64>,
    /// The longest time (s) without an accepted fix (an initialisation or an applied
    /// update) across which the track is predicted. A fix that comes later restarts the
    /// track ([`Initialisation`] from that fix, flagged
    /// `INITIALISED | RESTARTED`); epochs without a fix in between fail with
    /// [`Error::NoFixYet`]. Gated fixes do not count as accepted, so a track whose fixes
    /// are all gated also restarts after this time. `f64::INFINITY` never restarts.
    /// Default [`DEFAULT_MAX_GAP_S`].
    pub max_gap_s: f64,
    /// The longest time (s) after the last accepted fix for which a predict-only step
    /// (no fix, an unusable or implausible fix, a gated fix) reports the prediction;
    /// later ones fail with [`Error::PredictionHorizon`] (the filter still predicts, so
    /// a fix within [`max_gap_s`](Self::max_gap_s) updates the track as before).
    /// `f64::INFINITY` reports every prediction. Default [`DEFAULT_PREDICT_HORIZON_S`].
    pub predict_horizon_s: f64,
    /// The plausibility check of the coarse fixes: a fix that fails it
    /// ([`Plausibility::is_plausible`] for the epoch's RSUs) is not used to initialise or
    /// update the track — the step is predict-only, or there is no fix yet — and is
    /// reported as [`Coarse::Unusable`], flagged
    /// [`IMPLAUSIBLE`](EstimateFlags::IMPLAUSIBLE). `None` uses every finite fix.
    /// Default `Some(Plausibility::default())` (1 km range, 200 m hull margin).
    pub plausibility: Option<Plausibility>,
}

/// The default [`TrackerConfig::max_gap_s`] (s): 3 s. At the fastest speed of the
/// paper's Table III (100 km/h) a vehicle covers 83 m in 3 s, more than an RSU spacing,
/// and the position spread the CVLC model's lateral acceleration noise alone adds over
/// 3 s (`σₐ t²/2` = 4.5 m at σₐ = 1 m/s²) exceeds a lane width and the 3 m of one fix:
/// after such a gap the prediction knows less about the vehicle than the next fix, and
/// its velocity is stale, so starting afresh loses nothing. At the paper's 10 Hz this
/// is 30 missed instants in a row, which normal drives do not produce.
pub const DEFAULT_MAX_GAP_S: f64 = 3.0;

/// The default [`TrackerConfig::predict_horizon_s`] (s): 2 s, within which the CVLC
/// prediction's added lateral spread (`σₐ t²/2` = 2 m at σₐ = 1 m/s²) stays within a
/// lane, and a 1 % speed error at 100 km/h moves the position by less than a metre.
pub const DEFAULT_PREDICT_HORIZON_S: f64 = 2.0;

impl TrackerConfig {
    /// The paper's filter, reading Eq. 28 as follows (SPEC §6):
    ///
    /// - `R = diag(2.2, 1.2, 0.9, 0.5)` is the noise of a 4-D observation
    ///   `[x, vₓ, y, v_y]` whose velocities are differences of consecutive fixes
    ///   ([`ObservationConfig::DifferencedState`]); the entries are taken in the order of
    ///   Eq. 22;
    /// - `Z0 = diag(0.25, 0.4, 0.2, 0.01)` is the initial covariance `P0`, same order;
    ///   the initial velocity is zero (the paper does not say);
    /// - `Q = I₄` is the process noise per step of the paper's Δt = 0.1 s, scaled by
    ///   Δt/0.1 s for other steps ([`ProcessNoise::PerStep`]);
    /// - the UKF with [`MerweScaled::default`] (the paper gives no α, β, κ), no gate.
    ///
    /// Eq. 22 order `[x, vₓ, y, v_y]` with x along the road matches the paper's Table II
    /// (vₓ is the vehicle speed) and the small `Z0` entry (0.01) on the lateral velocity.
    pub fn paper() -> Self {
        TrackerConfig {
            filter: FilterKind::Ukf(MerweScaled::default()),
            process_noise: ProcessNoise::PerStep { Q: Matrix4::identity(), nominal_dt: 0.1 },
            observation: ObservationConfig::DifferencedState {
                R: Matrix4::from_diagonal(&Vector4::new(2.2, 1.2, 0.9, 0.5)),
            },
            initialisation: Initialisation {
                velocity: InitialVelocity::Zero,
                covariance: InitialCovariance::Fixed(Matrix4::from_diagonal(&Vector4::new(0.25, 0.4, 0.2, 0.01))),
            },
            gate_probability: None,
            max_gap_s: DEFAULT_MAX_GAP_S,
            predict_horizon_s: DEFAULT_PREDICT_HORIZON_S,
            plausibility: Some(Plausibility::default()),
        }
    }

    /// The tuned UKF preset. Values from the physics of the scenario, not from test
    /// errors:
    ///
    /// - **Process noise**: DWNA with σₐ = 0.5 m/s² longitudinally (speed fluctuations
    ///   of cruising traffic; the simulated vehicles keep a constant speed, so this only
    ///   has to absorb model error) and σₐ = 1.0 m/s² laterally: a lane change of
    ///   W = 3.5 m over T = 4 s with a sinusoidal profile peaks at
    ///   `(W/2)(π/T)² ≈ 1.1 m/s²` (0.5 m/s² for 6 s, 1.9 m/s² for 3 s).
    /// - **Fix noise**: `R = diag(3², 3²)` m², the order of the Cramér–Rao bound of a fix
    ///   from three RSUs about 30 m away with σ = 2 dB and γ = 3 (one range then has a
    ///   standard deviation of `d·σ·ln10/(10γ) ≈ 4.6 m`). The bound varies along the road
    ///   (laterally from about 1 m beside an RSU to about 10 m midway between RSUs), so
    ///   estimators that provide a covariance should be run with
    ///   [`MeasurementNoise::FromFix`].
    /// - **Initialisation**: zero velocity, position covariance = `R`, velocity standard
    ///   deviations 15 m/s longitudinally (the direction of travel is unknown; ±30 m/s
    ///   at 2σ covers 25–100 km/h either way) and 1 m/s laterally (the peak lateral speed
    ///   of the 4 s lane change above is `(W/2)(π/T) ≈ 1.4 m/s`).
    /// - No gate; [`MerweScaled::default`] sigma points.
    pub fn cvlc() -> Self {
        TrackerConfig {
            filter: FilterKind::Ukf(MerweScaled::default()),
            process_noise: ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 },
            observation: ObservationConfig::Position(MeasurementNoise::Fixed(Matrix2::new(9.0, 0.0, 0.0, 9.0))),
            initialisation: Initialisation {
                velocity: InitialVelocity::Zero,
                covariance: InitialCovariance::FromFix { sigma_vx: 15.0, sigma_vy: 1.0 },
            },
            gate_probability: None,
            max_gap_s: DEFAULT_MAX_GAP_S,
            predict_horizon_s: DEFAULT_PREDICT_HORIZON_S,
            plausibility: Some(Plausibility::default()),
        }
    }

    /// The filter of the authors' released MATLAB code (`Algorithm/SDP_A_UKF/main.m` of
    /// their public repository), as read for CV2X-LOCA-authors, with its `Q` held per
    /// step ([`AuthorsProcessNoise::HeldPerStep`]); see [`TrackerConfig::authors_with`].
    pub fn authors() -> Self {
        TrackerConfig::authors_with(AuthorsProcessNoise::default())
    }

    /// The authors' filter with the given carriage of `Q` to the data's Δt:
    ///
    /// - state `[x, vₓ, y, v_y]` and the constant-velocity `F(Δt)` of Eq. 24 (their
    ///   code's `F` with T = 1 s; here Δt comes from the time stamps as for every preset);
    /// - process noise `Q = 0.01·diag(2, 2.5, 2, 2.5)` per step of T = 1 s
    ///   ([`AUTHORS_Q_DIAGONAL`]), carried to Δt by `carry`;
    /// - measurement: the 2-D coarse fix, `H = [[1,0,0,0],[0,0,1,0]]`, `R = 100·I₂` m²
    ///   ([`ObservationConfig::Position`] with a fixed `R`); with a linear `H` their "UKF"
    ///   is a linear filter, and the UKF here reproduces the Kalman filter exactly on it;
    /// - `P0 = 10·I₄`, initial state from the first two fixes
    ///   ([`InitialVelocity::FirstDifference`]);
    /// - sigma points α = 1, β = 2, κ = 0 ([`MerweScaled::default`]); no gate.
    ///
    /// Nothing here is tuned: the values are the code's.
    pub fn authors_with(carry: AuthorsProcessNoise) -> Self {
        let Q = Matrix4::from_diagonal(&Vector4::from(AUTHORS_Q_DIAGONAL));
        let process_noise = match carry {
            AuthorsProcessNoise::HeldPerStep => ProcessNoise::HeldPerStep { Q },
            AuthorsProcessNoise::ScaledWithDt => ProcessNoise::PerStep { Q, nominal_dt: AUTHORS_STEP_S },
        };
        TrackerConfig {
            filter: FilterKind::Ukf(MerweScaled::default()),
            process_noise,
            observation: ObservationConfig::Position(MeasurementNoise::Fixed(Matrix2::identity() * 100.0)),
            initialisation: Initialisation {
                velocity: InitialVelocity::FirstDifference,
                covariance: InitialCovariance::Fixed(Matrix4::identity() * 10.0),
            },
            gate_probability: None,
            max_gap_s: DEFAULT_MAX_GAP_S,
            predict_horizon_s: DEFAULT_PREDICT_HORIZON_S,
            plausibility: Some(Plausibility::default()),
        }
    }

    /// [`TrackerConfig::cvlc`] with the linear Kalman filter (SDP-ML-KF's filter).
    pub fn linear_cv() -> Self {
        TrackerConfig { filter: FilterKind::Linear, ..TrackerConfig::cvlc() }
    }

    /// The same configuration with a χ² gate of the given probability.
    pub fn with_gate(mut self, probability: f64) -> Self {
        self.gate_probability = Some(probability);
        self
    }

    /// The same configuration with the given gap limit and prediction horizon (s).
    pub fn with_gaps(mut self, max_gap_s: f64, predict_horizon_s: f64) -> Self {
        self.max_gap_s = max_gap_s;
        self.predict_horizon_s = predict_horizon_s;
        self
    }

    /// The same configuration with the given plausibility check (`None`: off).
    pub fn with_plausibility(mut self, plausibility: Option<Plausibility>) -> Self {
        self.plausibility = plausibility;
        self
    }

    /// The same configuration with the given filter.
    pub fn with_filter(mut self, filter: FilterKind) -> Self {
        self.filter = filter;
        self
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite), [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) or [`Error::NotPositiveDefinite`]
    /// naming the parameter (`R`, `P0`, `sigma_vx`, `p`, …).
    pub fn validate(&self) -> Result<()> {
        self.process_noise.validate()?;
        match self.observation {
            ObservationConfig::Position(MeasurementNoise::Fixed(R)) => {
                validate_covariance("R", &R)?;
            }
            ObservationConfig::Position(MeasurementNoise::FromFix { fallback }) => {
                validate_covariance("R", &fallback)?;
            }
            ObservationConfig::DifferencedState { R } => {
                validate_covariance("R", &R)?;
            }
        }
        match self.initialisation.covariance {
            InitialCovariance::Fixed(P0) => {
                validate_covariance("P0", &P0)?;
            }
            InitialCovariance::FromFix { sigma_vx, sigma_vy } => {
                positive("sigma_vx", sigma_vx)?;
                positive("sigma_vy", sigma_vy)?;
            }
        }
        if let Some(p) = self.gate_probability {
            Gate::new(p)?;
        }
        positive_or_infinite("max_gap_s", self.max_gap_s)?;
        positive_or_infinite("predict_horizon_s", self.predict_horizon_s)?;
        if let Some(check) = &self.plausibility {
            check.validate()?;
        }
        Ok(())
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig::cvlc()
    }
}

/// The outcome of the coarse (per-snapshot) estimator in the last step.
#[derive(Debug, Clone)]
pub enum Coarse<Err> {
    /// No step yet (or just reset).
    None,
    /// The epoch had fewer than three observations: the estimator was not run.
    NotLocatable,
    /// The estimator returned an error.
    Failed(Err),
    /// The estimator returned a position or covariance that is not finite, or a position
    /// that fails [`TrackerConfig::plausibility`] (then flagged
    /// [`IMPLAUSIBLE`](EstimateFlags::IMPLAUSIBLE)); the tracker treated it as missing.
    Unusable(Estimate),
    /// The estimator's fix (used for the update unless gated).
    Fix(Estimate),
}

impl<Err> Coarse<Err> {
    /// The fix, if the estimator produced a usable one.
    pub fn fix(&self) -> Option<&Estimate> {
        match self {
            Coarse::Fix(e) => Some(e),
            _ => None,
        }
    }
}

/// Summary of the last measurement update of a [`Filtered`] tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateSummary {
    /// The degrees of freedom of `nis` (2 for a position, 4 for the differenced state; 2
    /// when a gate tested the differenced state's position part).
    pub dof: usize,
    /// The normalised innovation squared (of the position part when a gate tested the
    /// differenced state).
    pub nis: f64,
    /// The log-likelihood of the innovation.
    pub log_likelihood: f64,
    /// Whether the update was applied (`false`: gated).
    pub accepted: bool,
}

impl<const M: usize> From<&Innovation<M>> for UpdateSummary {
    fn from(i: &Innovation<M>) -> Self {
        UpdateSummary { dof: M, nis: i.nis, log_likelihood: i.log_likelihood, accepted: i.accepted }
    }
}

/// A [`PositionEstimator`] whose fixes are filtered by the UKF or the linear Kalman
/// filter on the CVLC model: a [`Tracker`].
///
/// # Errors
/// [`Tracker::step`] fails with [`TimeReversed`](cv2x_rss_model::Error::TimeReversed), [`NonFinite`](cv2x_rss_model::Error::NonFinite) (the
/// epoch's time), [`Error::NoFixYet`] before the first usable fix and after a dropped
/// track until the next one, [`Error::PredictionHorizon`] for a prediction older than
/// the horizon, or an initialisation error. Estimator failures are not errors; a
/// numerical failure of the filter drops the track (see the module docs).
///
/// # Units
/// Metres, m/s, seconds.
///
/// # Reference
/// The paper's §III-E, Eq. 22–28.
///
/// # Examples
/// ```
/// use cv2x_rss_model::{Epoch, Estimate, LogDistance, VehicleId, MethodId, Observation, Position, PositionEstimator, RsuId, Tracker};
/// use cv2x_ukf_track::{Filtered, TrackerConfig};
///
/// /// A stand-in estimator that always reports (10, 2).
/// struct Constant;
/// impl PositionEstimator for Constant {
///     type Error = std::convert::Infallible;
///     fn method(&self) -> MethodId { MethodId::Wcl }
///     fn estimate(&self, e: &Epoch) -> Result<Estimate, Self::Error> {
///         Ok(Estimate::fix(e.time_s, Position::new(10.0, 2.0), MethodId::Wcl))
///     }
/// }
///
/// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
/// let obs = |i: u32| Observation { rsu: RsuId::from(i), rsu_position: Position::new(60.0 * f64::from(i), 0.0), rssi_dbm: -70.0, path_loss: model };
/// let epoch = |t: f64, n: u32| Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations: (0..n).map(obs).collect() };
///
/// let mut tracker = Filtered::new(Constant, TrackerConfig::cvlc(), MethodId::SdpUkf)?;
/// let first = tracker.step(&epoch(0.0, 3))?;
/// assert_eq!(first.position, Position::new(10.0, 2.0));
/// let gap = tracker.step(&epoch(0.1, 2))?; // two RSUs only: predict-only
/// assert!(gap.flags.contains(cv2x_rss_model::EstimateFlags::PREDICT_ONLY));
/// assert_eq!(gap.method, MethodId::SdpUkf);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Filtered<E: PositionEstimator> {
    estimator: E,
    config: TrackerConfig,
    method: MethodId,
    process: Cvlc,
    gate: Option<Gate>,
    filter: Option<CvFilter>,
    last_time_s: Option<f64>,
    /// The last accepted fix: instant, position, and the R used for it.
    last_fix: Option<(f64, Position, Matrix2<f64>)>,
    /// Two-point initialisation: the track still waits for its second fix.
    awaiting_second_fix: bool,
    /// The track was dropped (gap, covariance): the next initialisation is a restart.
    restart_pending: bool,
    coarse: Coarse<E::Error>,
    last_update: Option<UpdateSummary>,
}

/// Flags of a coarse fix that describe the fix and are carried to the tracker's output.
fn carried(flags: EstimateFlags) -> EstimateFlags {
    flags - (EstimateFlags::PREDICT_ONLY | EstimateFlags::GATED | EstimateFlags::INITIALISED)
}

impl<E: PositionEstimator> Filtered<E> {
    /// Filters the fixes of `estimator` as configured; the estimates carry the id
    /// `method` (e.g. [`MethodId::Cv2xLoca`], [`MethodId::SdpMlKf`]).
    ///
    /// # Errors
    /// An invalid configuration (see [`TrackerConfig::validate`]).
    pub fn new(estimator: E, config: TrackerConfig, method: MethodId) -> Result<Self> {
        config.validate()?;
        let process = Cvlc::new(config.process_noise)?;
        let gate = config.gate_probability.map(Gate::new).transpose()?;
        Ok(Filtered {
            estimator,
            config,
            method,
            process,
            gate,
            filter: None,
            last_time_s: None,
            last_fix: None,
            awaiting_second_fix: false,
            restart_pending: false,
            coarse: Coarse::None,
            last_update: None,
        })
    }

    /// The wrapped estimator.
    pub fn estimator(&self) -> &E {
        &self.estimator
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// The filter, once the track is initialised.
    pub fn filter(&self) -> Option<&CvFilter> {
        self.filter.as_ref()
    }

    /// The coarse estimator's outcome in the last step (the raw fix a pipeline reports
    /// as `coarse_x`, `coarse_y`, with its flags).
    pub fn coarse_outcome(&self) -> &Coarse<E::Error> {
        &self.coarse
    }

    /// The last step's measurement update, or `None` if the last step had none
    /// (predict-only or initialisation).
    pub fn last_update(&self) -> Option<&UpdateSummary> {
        self.last_update.as_ref()
    }

    /// Unwraps the estimator.
    pub fn into_inner(self) -> E {
        self.estimator
    }

    /// The `R` to use for `fix`.
    fn fix_noise(&self, fix: &Estimate) -> Matrix2<f64> {
        match self.config.observation {
            ObservationConfig::Position(MeasurementNoise::Fixed(R)) => R,
            ObservationConfig::Position(MeasurementNoise::FromFix { fallback }) => {
                fix.covariance.and_then(|c| validate_covariance("R", &c).ok()).unwrap_or(fallback)
            }
            ObservationConfig::DifferencedState { R } => position_block(&R),
        }
    }

    /// A new filter at `time_s` from `initial`.
    fn make_filter(&self, initial: StateAndCovariance, time_s: f64) -> Result<CvFilter> {
        let mut f = match &self.config.filter {
            FilterKind::Ukf(sigma) => CvFilter::Ukf(Ukf::new(self.process, sigma.clone(), initial, time_s)?),
            FilterKind::Linear => CvFilter::Linear(KalmanFilter::new(self.process, initial, time_s)?),
        };
        f.set_gate(self.gate);
        Ok(f)
    }

    /// Initialises the track from its first fix.
    fn initialise(&mut self, fix: &Estimate, R: Matrix2<f64>, time_s: f64) -> Result<()> {
        let x0 = State::new(fix.position.x, 0.0, fix.position.y, 0.0);
        let P0 = self.initial_covariance(&R);
        self.filter = Some(self.make_filter(StateAndCovariance::new(x0, P0), time_s)?);
        self.awaiting_second_fix = self.config.initialisation.velocity != InitialVelocity::Zero;
        Ok(())
    }

    /// The covariance of a new track whose first fix has noise `R`.
    fn initial_covariance(&self, R: &Matrix2<f64>) -> StateCovariance {
        match self.config.initialisation.covariance {
            InitialCovariance::Fixed(P0) => P0,
            InitialCovariance::FromFix { sigma_vx, sigma_vy } => {
                let mut P0 = embed_position(R);
                P0[(VX, VX)] = sigma_vx * sigma_vx;
                P0[(VY, VY)] = sigma_vy * sigma_vy;
                P0
            }
        }
    }

    /// Restarts the track at the first fix with the velocity differenced to the second
    /// ([`InitialVelocity::FirstDifference`]), then predicts to the second fix and
    /// updates with it. Returns whether the update was accepted.
    fn initialise_first_difference(
        &mut self,
        first: (f64, Position, Matrix2<f64>),
        fix: &Estimate,
        R: Matrix2<f64>,
        time_s: f64,
    ) -> Result<bool> {
        let (t1, p1, R1) = first;
        let v = (fix.position - p1) / (time_s - t1);
        let x0 = State::new(p1.x, v.x, p1.y, v.y);
        let mut filter = self.make_filter(StateAndCovariance::new(x0, self.initial_covariance(&R1)), t1)?;
        filter.predict_to(time_s)?;
        // The previous accepted fix is the first one, so a differenced observation
        // (not used by the authors' preset) would difference against it.
        self.filter = Some(filter);
        self.awaiting_second_fix = false;
        self.update_with(fix, R, time_s)
    }

    /// Re-initialises the track by two-point differencing.
    fn initialise_two_point(
        &mut self,
        first: (f64, Position, Matrix2<f64>),
        fix: &Estimate,
        R: Matrix2<f64>,
        time_s: f64,
    ) -> Result<()> {
        let (t1, p1, R1) = first;
        let dt = time_s - t1;
        let v = (fix.position - p1) / dt;
        let x0 = State::new(fix.position.x, v.x, fix.position.y, v.y);
        let (pp, pv, vv) = (R, R / dt, (R1 + R) / (dt * dt));
        let mut P0 = StateCovariance::zeros();
        for (a, pa, va) in [(0, X, VX), (1, Y, VY)] {
            for (b, pb, vb) in [(0, X, VX), (1, Y, VY)] {
                P0[(pa, pb)] = pp[(a, b)];
                P0[(pa, vb)] = pv[(a, b)];
                P0[(va, pb)] = pv[(b, a)];
                P0[(va, vb)] = vv[(a, b)];
            }
        }
        self.filter = Some(self.make_filter(StateAndCovariance::new(x0, P0), time_s)?);
        self.awaiting_second_fix = false;
        Ok(())
    }

    /// Updates the (predicted) filter with `fix`; returns whether it was accepted.
    fn update_with(&mut self, fix: &Estimate, R: Matrix2<f64>, time_s: f64) -> Result<bool> {
        let previous = self.last_fix.filter(|(t, ..)| *t < time_s);
        let Some(filter) = self.filter.as_mut() else {
            return Err(Error::NoFixYet { time_s });
        };
        let summary = match (self.config.observation, previous) {
            (ObservationConfig::DifferencedState { R: R4 }, Some((t0, p0, _))) => {
                let z = differenced_measurement((t0, p0), (time_s, fix.position))?;
                // R4 was validated with the configuration.
                let model = StateObservation::from_validated(R4);
                match self.gate {
                    None => UpdateSummary::from(&filter.update(&model, &z)?),
                    Some(gate) => {
                        // The gate tests the position part of the innovation only (see
                        // `TrackerConfig::gate_probability`): update a copy without the
                        // gate, keep it if the position NIS passes χ²(2).
                        let mut candidate = filter.clone();
                        candidate.set_gate(None);
                        let innovation = candidate.update(&model, &z)?;
                        let nis = position_nis(&innovation)?;
                        let accepted = nis <= gate.threshold(2)?;
                        if accepted {
                            candidate.set_gate(Some(gate));
                            *filter = candidate;
                        }
                        let ll = innovation.log_likelihood;
                        UpdateSummary { dof: 2, nis, log_likelihood: ll, accepted }
                    }
                }
            }
            _ => {
                let z = PositionObservation::measurement(&fix.position);
                // R comes from `fix_noise`: the validated configuration or a validated
                // fix covariance.
                UpdateSummary::from(&filter.update(&PositionObservation::from_validated(R), &z)?)
            }
        };
        self.last_update = Some(summary);
        Ok(summary.accepted)
    }

    /// The estimator's outcome for `epoch`.
    fn coarse_fix(&self, epoch: &Epoch) -> Coarse<E::Error> {
        if !epoch.is_locatable() {
            return Coarse::NotLocatable;
        }
        match self.estimator.estimate(epoch) {
            Err(e) => Coarse::Failed(e),
            Ok(fix) => {
                let finite_position = fix.position.x.is_finite() && fix.position.y.is_finite();
                let finite_cov = fix.covariance.is_none_or(|c| c.iter().all(|v| v.is_finite()));
                if !(finite_position && finite_cov) {
                    return Coarse::Unusable(fix);
                }
                match &self.config.plausibility {
                    Some(check) if !check.is_plausible(epoch, &fix.position) => {
                        Coarse::Unusable(check.flag(epoch, fix))
                    }
                    _ => Coarse::Fix(fix),
                }
            }
        }
    }

    /// One step of an initialised track: predict to `t`, then update with `fix` if there
    /// is one (or re-initialise, for the two-fix initialisations).
    fn advance(&mut self, t: f64, fix: Option<&Estimate>) -> Result<Estimate> {
        let Some(filter) = self.filter.as_mut() else {
            return Err(Error::NoFixYet { time_s: t });
        };
        filter.predict_to(t)?;
        let Some(fix) = fix else {
            return self.prediction(t, EstimateFlags::PREDICT_ONLY);
        };
        let R = self.fix_noise(fix);
        let first = self.last_fix.filter(|(t1, ..)| self.awaiting_second_fix && *t1 < t);
        if let Some(first) = first {
            let accepted = match self.config.initialisation.velocity {
                InitialVelocity::FirstDifference => self.initialise_first_difference(first, fix, R, t)?,
                InitialVelocity::TwoPoint | InitialVelocity::Zero => {
                    self.initialise_two_point(first, fix, R, t)?;
                    true
                }
            };
            if !accepted {
                return self
                    .prediction(t, EstimateFlags::INITIALISED | EstimateFlags::GATED | EstimateFlags::PREDICT_ONLY);
            }
            self.last_fix = Some((t, fix.position, R));
            return self.output(t, EstimateFlags::INITIALISED | carried(fix.flags));
        }
        if self.update_with(fix, R, t)? {
            self.last_fix = Some((t, fix.position, R));
            self.output(t, carried(fix.flags))
        } else {
            self.prediction(t, EstimateFlags::GATED | EstimateFlags::PREDICT_ONLY)
        }
    }

    /// A predict-only estimate, or [`Error::PredictionHorizon`] when the last accepted fix
    /// is older than the horizon.
    fn prediction(&self, t: f64, flags: EstimateFlags) -> Result<Estimate> {
        if let Some((t1, ..)) = self.last_fix
            && t - t1 > self.config.predict_horizon_s
        {
            return Err(Error::PredictionHorizon {
                time_s: t,
                since_fix_s: t - t1,
                horizon_s: self.config.predict_horizon_s,
            });
        }
        self.output(t, flags)
    }

    /// Drops the track (kept: the clock and the coarse outcome); the next fix restarts
    /// it, flagged `RESTARTED`.
    fn drop_track(&mut self) {
        self.filter = None;
        self.last_fix = None;
        self.awaiting_second_fix = false;
        self.last_update = None;
        self.restart_pending = true;
    }

    /// Whether the filter's covariance may be reported: finite and positive definite
    /// (up to the documented jitter of [`crate::linalg::robust_cholesky`]), with
    /// positive position variances.
    fn covariance_is_usable(&self) -> bool {
        self.filter.as_ref().is_some_and(|f| {
            let P = f.estimate().covariance();
            P[(X, X)] > 0.0 && P[(Y, Y)] > 0.0 && robust_cholesky("P", P).is_ok()
        })
    }

    /// The tracker's estimate at the filter's current state.
    fn output(&self, time_s: f64, flags: EstimateFlags) -> Result<Estimate> {
        let filter = self.filter.as_ref().ok_or(Error::NoFixYet { time_s })?;
        let e = filter.estimate();
        Ok(Estimate {
            time_s,
            position: e.position(),
            covariance: Some(e.position_covariance()),
            method: self.method,
            flags,
        })
    }
}

/// The normalised innovation squared of the position part `(x, y)` of a 4-D innovation in
/// the `[x, vₓ, y, v_y]` order: `yₚᵀ Sₚₚ⁻¹ yₚ` with the position block of `S`.
fn position_nis(innovation: &Innovation<4>) -> Result<f64> {
    let y = nalgebra::Vector2::new(innovation.residual[X], innovation.residual[Y]);
    let (chol, _) = robust_cholesky("S", &position_block(&innovation.covariance))?;
    let nis = y.dot(&chol.solve(&y));
    if nis.is_finite() { Ok(nis) } else { Err(crate::error::non_finite("innovation")) }
}

/// The position block `(x, y)` of a 4×4 matrix in the `[x, vₓ, y, v_y]` order.
fn position_block(A: &Matrix4<f64>) -> Matrix2<f64> {
    Matrix2::new(A[(X, X)], A[(X, Y)], A[(Y, X)], A[(Y, Y)])
}

/// A 4×4 matrix whose position block is `R` and which is zero elsewhere.
fn embed_position(R: &Matrix2<f64>) -> Matrix4<f64> {
    let mut A = Matrix4::zeros();
    A[(X, X)] = R[(0, 0)];
    A[(X, Y)] = R[(0, 1)];
    A[(Y, X)] = R[(1, 0)];
    A[(Y, Y)] = R[(1, 1)];
    A
}

impl<E: PositionEstimator> Tracker for Filtered<E> {
    type Error = Error;

    fn method(&self) -> MethodId {
        self.method
    }

    /// The last step's coarse fix, usable or not (an unusable one is still what the
    /// estimator returned, and is reported as such).
    fn last_coarse(&self) -> Option<&Estimate> {
        match &self.coarse {
            Coarse::Fix(e) | Coarse::Unusable(e) => Some(e),
            Coarse::None | Coarse::NotLocatable | Coarse::Failed(_) => None,
        }
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        let t = finite("time_s", epoch.time_s)?;
        if let Some(previous_s) = self.last_time_s.filter(|&p| t < p) {
            return Err(time_reversed(previous_s, t));
        }
        self.last_time_s = Some(t);
        self.last_update = None;
        self.coarse = self.coarse_fix(epoch);
        let fix = self.coarse.fix().cloned();

        // A gap longer than the limit: drop the track rather than predict across it.
        if self.filter.is_some() && self.last_fix.is_some_and(|(t1, ..)| t - t1 > self.config.max_gap_s) {
            self.drop_track();
        }
        if self.filter.is_some() {
            match self.advance(t, fix.as_ref()) {
                Ok(estimate) if self.covariance_is_usable() => return Ok(estimate),
                // The prediction horizon: the track is kept, the instant has no position.
                Err(e @ Error::PredictionHorizon { .. }) => return Err(e),
                // A covariance that stopped being positive definite (after the jitter
                // fallback), a state or covariance that stopped being finite: the track
                // is reset, never propagated nor reported, and restarts from this
                // epoch's fix if it has one.
                Ok(_) | Err(_) => self.drop_track(),
            }
        }
        // No track: the first usable fix starts it.
        let fix = fix.ok_or(Error::NoFixYet { time_s: t })?;
        let R = self.fix_noise(&fix);
        self.initialise(&fix, R, t)?;
        self.last_fix = Some((t, fix.position, R));
        let restarted =
            if std::mem::take(&mut self.restart_pending) { EstimateFlags::RESTARTED } else { EstimateFlags::empty() };
        self.output(t, EstimateFlags::INITIALISED | restarted | carried(fix.flags))
    }

    fn reset(&mut self) {
        self.filter = None;
        self.last_time_s = None;
        self.last_fix = None;
        self.awaiting_second_fix = false;
        self.restart_pending = false;
        self.coarse = Coarse::None;
        self.last_update = None;
    }
}
