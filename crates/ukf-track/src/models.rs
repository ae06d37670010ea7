//! Process and observation models as traits (adskalman's split), and the models of the
//! paper: the CVLC motion model (Eq. 22–24) with its process noise, the 2-D position
//! observation of a coarse fix, and the 4-D "differenced fix" observation of the `paper`
//! preset (Eq. 28).
//!
//! # Reading of Eq. 23–24
//! Eq. 23 prints `θ(t+Δt) = Δf(t) + θ(t)` with the matrix `Δf` of Eq. 24; the only
//! dimensionally consistent reading is `θ(t+Δt) = Δf·θ(t)`, i.e. `x ← x + vₓΔt`,
//! `y ← y + v_yΔt` with constant velocities. That is what [`Cvlc`] does.

#![allow(non_snake_case)]

use cv2x_rss_model::Position;
use nalgebra::{Matrix2, Matrix4, SMatrix, SVector, Vector4};

use crate::error::{Result, finite, invalid, non_finite, non_negative, positive};
use crate::linalg::validate_covariance;
use crate::state::{State, StateCovariance, VX, VY, X, Y};

/// A (possibly nonlinear) motion model with additive process noise (Eq. 25).
///
/// The UKF uses [`predict`](ProcessModel::predict) and [`Q`](ProcessModel::Q); the linear
/// Kalman filter uses [`F`](ProcessModel::F) and `Q`. For a nonlinear model `F` is the
/// Jacobian of `predict`, and `predict` must be overridden.
pub trait ProcessModel {
    /// The transition matrix over a step of `dt` seconds.
    fn F(&self, dt: f64) -> StateCovariance;

    /// The covariance of the process noise accumulated over a step of `dt` seconds.
    fn Q(&self, dt: f64) -> StateCovariance;

    /// Propagates a state over `dt` seconds (defaults to `F(dt)·x`).
    fn predict(&self, x: &State, dt: f64) -> State {
        self.F(dt) * x
    }
}

/// A (possibly nonlinear) observation `z = h(θ) + r`, `r ~ N(0, R)` with `M` components
/// (Eq. 26).
///
/// The UKF uses [`predict_observation`](ObservationModel::predict_observation) and
/// [`R`](ObservationModel::R); the linear Kalman filter uses [`H`](ObservationModel::H)
/// and `R`. For a nonlinear model `H` is the Jacobian of `predict_observation`, and
/// `predict_observation` must be overridden.
pub trait ObservationModel<const M: usize> {
    /// The observation matrix (`M × 4`).
    fn H(&self) -> SMatrix<f64, M, 4>;

    /// The covariance of the observation noise (`M × M`).
    fn R(&self) -> SMatrix<f64, M, M>;

    /// The noise-free observation of a state (defaults to `H·x`).
    fn predict_observation(&self, x: &State) -> SVector<f64, M> {
        self.H() * x
    }
}

/// The process noise of the [`Cvlc`] model, per axis: longitudinal = x (along the road),
/// lateral = y (across it).
///
/// # Units
/// Accelerations σₐ in m/s², spectral densities q in m²/s³, Δt in s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProcessNoise {
    /// Discrete white-noise acceleration (DWNA, Bar-Shalom, Li & Kirubarajan 2001,
    /// §6.3.3): the acceleration is constant over each step and white between steps,
    /// `N(0, σₐ²)`. Per axis `Q = σₐ² Γ Γᵀ` with `Γ = [Δt²/2, Δt]ᵀ`, i.e.
    /// `σₐ² [[Δt⁴/4, Δt³/2], [Δt³/2, Δt²]]`. With a variable Δt the acceleration is
    /// held over the whole interval, gaps included.
    Dwna {
        /// Longitudinal (x) acceleration standard deviation σₐ (m/s²).
        sigma_long: f64,
        /// Lateral (y) acceleration standard deviation σₐ (m/s²).
        sigma_lat: f64,
    },
    /// Continuous white-noise acceleration (CWNA, ibid. §6.2.2) of power spectral
    /// density q: per axis `Q = q [[Δt³/3, Δt²/2], [Δt²/2, Δt]]`. Unlike DWNA it is
    /// consistent across step lengths (two steps of Δt give the same Q as one of 2Δt).
    Cwna {
        /// Longitudinal (x) spectral density q (m²/s³).
        q_long: f64,
        /// Lateral (y) spectral density q (m²/s³).
        q_lat: f64,
    },
    /// A fixed discrete covariance per nominal step, scaled by `Δt / nominal_dt` for
    /// other step lengths (a first-order discretisation of white noise of intensity
    /// `Q / nominal_dt` on every state component). This is how the `paper` preset reads
    /// Eq. 28's `Q = I₄ₓ₄`, given for the paper's Δt = 0.1 s.
    PerStep {
        /// The covariance added per nominal step, in the `[x, vₓ, y, v_y]` order.
        Q: Matrix4<f64>,
        /// The step length `Q` is given for (s).
        nominal_dt: f64,
    },
    /// A fixed discrete covariance added once per prediction step, whatever the step's
    /// length Δt > 0 (a step of Δt = 0 adds nothing): the literal reading of a filter
    /// loop that adds `Q` every iteration, as the authors' released MATLAB code does.
    /// Unlike the other variants it does not describe a noise process in time: two
    /// steps of Δt add twice the noise of one step of 2Δt, so the result depends on the
    /// data rate. Offered to reproduce that code (see
    /// [`TrackerConfig::authors`](crate::TrackerConfig::authors)), not as a model.
    HeldPerStep {
        /// The covariance added per prediction step, in the `[x, vₓ, y, v_y]` order.
        Q: Matrix4<f64>,
    },
}

impl ProcessNoise {
    /// Checks the parameters: finite, non-negative accelerations/densities, a symmetric
    /// positive semi-definite per-step `Q` and a positive `nominal_dt`.
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite) or [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) naming the parameter.
    pub fn validate(&self) -> Result<()> {
        match *self {
            ProcessNoise::Dwna { sigma_long, sigma_lat } => {
                non_negative("sigma_long", sigma_long)?;
                non_negative("sigma_lat", sigma_lat)?;
            }
            ProcessNoise::Cwna { q_long, q_lat } => {
                non_negative("q_long", q_long)?;
                non_negative("q_lat", q_lat)?;
            }
            ProcessNoise::PerStep { Q, nominal_dt } => {
                positive("nominal_dt", nominal_dt)?;
                validate_per_step(&Q)?;
            }
            ProcessNoise::HeldPerStep { Q } => validate_per_step(&Q)?,
        }
        Ok(())
    }
}

/// Checks a per-step `Q`: finite, symmetric, positive semi-definite.
fn validate_per_step(Q: &Matrix4<f64>) -> Result<()> {
    if Q.iter().any(|v| !v.is_finite()) {
        return Err(non_finite("Q"));
    }
    if *Q != Q.transpose() {
        return Err(invalid("Q", (Q - Q.transpose()).amax(), "a covariance matrix must be symmetric"));
    }
    // Semi-definiteness: the smallest eigenvalue may be zero, not negative.
    let min = Q.symmetric_eigenvalues().min();
    if min < -1e-12 * Q.amax() {
        return Err(invalid("Q", min, "a covariance matrix must be positive semi-definite"));
    }
    Ok(())
}

/// The constant-velocity lane-changing model (CVLC, Jo et al. 2016; the paper's
/// Eq. 22–24): each axis moves with constant velocity, perturbed by [`ProcessNoise`].
///
/// # Units
/// State in m and m/s (order `[x, vₓ, y, v_y]`), Δt in s.
///
/// # Reference
/// Eq. 22 (state), Eq. 23–24 (transition), Eq. 25 (additive process noise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cvlc {
    noise: ProcessNoise,
}

impl Cvlc {
    /// A CVLC model with validated process noise.
    ///
    /// # Errors
    /// See [`ProcessNoise::validate`].
    pub fn new(noise: ProcessNoise) -> Result<Self> {
        noise.validate()?;
        Ok(Cvlc { noise })
    }

    /// The process noise.
    pub fn noise(&self) -> &ProcessNoise {
        &self.noise
    }

    /// The same for CWNA of density `q`.
    fn cwna_block(q: f64, dt: f64) -> Matrix2<f64> {
        let (dt2, dt3) = (dt * dt, dt * dt * dt);
        Matrix2::new(q * dt3 / 3.0, q * dt2 / 2.0, q * dt2 / 2.0, q * dt)
    }
}

/// Places two per-axis 2×2 blocks on the diagonal of a 4×4 matrix (`[x, vₓ]`, `[y, v_y]`).
fn per_axis(long: Matrix2<f64>, lat: Matrix2<f64>) -> Matrix4<f64> {
    cv2x_rss_model::motion::per_axis(&long, &lat)
}

impl ProcessModel for Cvlc {
    /// Eq. 24 in the `[x, vₓ, y, v_y]` order:
    /// `[[1, Δt, 0, 0], [0, 1, 0, 0], [0, 0, 1, Δt], [0, 0, 0, 1]]`.
    fn F(&self, dt: f64) -> StateCovariance {
        cv2x_rss_model::motion::cv_transition(dt)
    }

    fn Q(&self, dt: f64) -> StateCovariance {
        match self.noise {
            ProcessNoise::Dwna { sigma_long, sigma_lat } => {
                use cv2x_rss_model::motion::dwna_axis_block;
                per_axis(dwna_axis_block(sigma_long, dt), dwna_axis_block(sigma_lat, dt))
            }
            ProcessNoise::Cwna { q_long, q_lat } => per_axis(Self::cwna_block(q_long, dt), Self::cwna_block(q_lat, dt)),
            ProcessNoise::PerStep { Q, nominal_dt } => Q * (dt / nominal_dt),
            ProcessNoise::HeldPerStep { Q } => {
                if dt > 0.0 {
                    Q
                } else {
                    Matrix4::zeros()
                }
            }
        }
    }

    fn predict(&self, x: &State, dt: f64) -> State {
        // F·x without the matrix product: the CVLC transition is two additions.
        State::new(x[X] + x[VX] * dt, x[VX], x[Y] + x[VY] * dt, x[VY])
    }
}

/// The observation of a coarse fix: `z = [x, y]`, `H = [[1, 0, 0, 0], [0, 0, 1, 0]]`
/// (Eq. 26–27 with the SDP fix of Eq. 14 as `z`).
///
/// # Units
/// `R` in m².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionObservation {
    R: Matrix2<f64>,
}

impl PositionObservation {
    /// A position observation with noise covariance `R` (m²).
    ///
    /// # Errors
    /// `R` not finite, not symmetric or not positive definite (name `R`).
    pub fn new(R: Matrix2<f64>) -> Result<Self> {
        Ok(PositionObservation { R: validate_covariance("R", &R)? })
    }

    /// A position observation from an `R` already checked by
    /// [`validate_covariance`] (the tracker validates once, not per update).
    pub(crate) fn from_validated(R: Matrix2<f64>) -> Self {
        PositionObservation { R }
    }

    /// Independent errors with standard deviations `sigma_x_m`, `sigma_y_m` (m).
    ///
    /// # Errors
    /// A standard deviation that is not finite and positive.
    pub fn with_std(sigma_x_m: f64, sigma_y_m: f64) -> Result<Self> {
        positive("sigma_x_m", sigma_x_m)?;
        positive("sigma_y_m", sigma_y_m)?;
        Self::new(Matrix2::new(sigma_x_m * sigma_x_m, 0.0, 0.0, sigma_y_m * sigma_y_m))
    }

    /// The measurement vector of a fix.
    pub fn measurement(fix: &Position) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(fix.x, fix.y)
    }
}

impl ObservationModel<2> for PositionObservation {
    fn H(&self) -> SMatrix<f64, 2, 4> {
        let mut H = SMatrix::<f64, 2, 4>::zeros();
        H[(0, X)] = 1.0;
        H[(1, Y)] = 1.0;
        H
    }

    fn R(&self) -> Matrix2<f64> {
        self.R
    }

    fn predict_observation(&self, x: &State) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(x[X], x[Y])
    }
}

/// The 4-D observation `z = [x, vₓ, y, v_y]` with `H = I₄`: the reading of Eq. 28 used by
/// the `paper` preset, in which the 4×4 `R` belongs to a measurement of the whole state
/// whose velocities are differences of consecutive fixes
/// (see [`differenced_measurement`]).
///
/// Math note: the differenced velocity shares the noise of the previous fix, so this
/// measurement's errors are correlated in time and with the position component; a
/// filter that assumes them white and independent (as the paper's does) is slightly
/// over-confident. It is offered to follow the paper, not as the recommended model.
///
/// # Units
/// `R` in m² and (m/s)², order `[x, vₓ, y, v_y]`.
///
/// # Reference
/// Eq. 28 (R).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateObservation {
    R: Matrix4<f64>,
}

impl StateObservation {
    /// A full-state observation with noise covariance `R`.
    ///
    /// # Errors
    /// `R` not finite, not symmetric or not positive definite (name `R`).
    pub fn new(R: Matrix4<f64>) -> Result<Self> {
        Ok(StateObservation { R: validate_covariance("R", &R)? })
    }

    /// A full-state observation from an `R` already checked by [`validate_covariance`].
    pub(crate) fn from_validated(R: Matrix4<f64>) -> Self {
        StateObservation { R }
    }

    /// Eq. 28's `R = diag(2.2, 1.2, 0.9, 0.5)`, read in the `[x, vₓ, y, v_y]` order.
    pub fn paper() -> Self {
        StateObservation { R: Matrix4::from_diagonal(&Vector4::new(2.2, 1.2, 0.9, 0.5)) }
    }
}

impl ObservationModel<4> for StateObservation {
    fn H(&self) -> SMatrix<f64, 4, 4> {
        Matrix4::identity()
    }

    fn R(&self) -> Matrix4<f64> {
        self.R
    }

    fn predict_observation(&self, x: &State) -> SVector<f64, 4> {
        *x
    }
}

/// The measurement `[x, vₓ, y, v_y]` formed from two consecutive fixes: the current
/// position and the difference quotient `(current − previous) / (t − t_prev)`.
///
/// # Errors
/// [`NonFinite`](cv2x_rss_model::Error::NonFinite) for a non-finite time or coordinate; [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter)
/// (name `dt`) unless `t − t_prev > 0`.
pub fn differenced_measurement(previous: (f64, Position), current: (f64, Position)) -> Result<SVector<f64, 4>> {
    let (t0, p0) = previous;
    let (t1, p1) = current;
    for v in [t0, t1] {
        finite("time_s", v)?;
    }
    for v in [p0.x, p0.y, p1.x, p1.y] {
        finite("fix", v)?;
    }
    let dt = t1 - t0;
    if dt <= 0.0 {
        return Err(invalid("dt", dt, "fixes must be strictly time-ordered"));
    }
    Ok(SVector::<f64, 4>::new(p1.x, (p1.x - p0.x) / dt, p1.y, (p1.y - p0.y) / dt))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    #[test]
    fn transition_matches_eq24_after_reordering() {
        let dt = 0.1;
        // Eq. 24 as printed, for the order [x, y, vx, vy].
        let printed = Matrix4::new(1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        // T maps [x, vx, y, vy] to [x, y, vx, vy].
        let mut T = Matrix4::zeros();
        T[(0, 0)] = 1.0;
        T[(1, 2)] = 1.0;
        T[(2, 1)] = 1.0;
        T[(3, 3)] = 1.0;
        let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 1.0, sigma_lat: 1.0 }).unwrap();
        assert_eq!(cv.F(dt), T.transpose() * printed * T);
        // x ← x + vx Δt, y ← y + vy Δt by hand.
        let x = State::new(10.0, 7.0, 2.0, -0.5);
        assert_relative_eq!(cv.predict(&x, 0.25), State::new(11.75, 7.0, 1.875, -0.5), epsilon = 1e-15);
        assert_relative_eq!(cv.F(0.25) * x, cv.predict(&x, 0.25), epsilon = 1e-15);
    }

    #[test]
    fn dwna_noise_matches_the_hand_formula_for_any_step() {
        let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 2.0 }).unwrap();
        for dt in [0.1, 0.37, 2.0] {
            let Q = cv.Q(dt);
            // σ² [[Δt⁴/4, Δt³/2], [Δt³/2, Δt²]] per axis, zero between axes.
            assert_relative_eq!(Q[(0, 0)], 0.25 * dt.powi(4) / 4.0, max_relative = 1e-14);
            assert_relative_eq!(Q[(0, 1)], 0.25 * dt.powi(3) / 2.0, max_relative = 1e-14);
            assert_relative_eq!(Q[(1, 1)], 0.25 * dt.powi(2), max_relative = 1e-14);
            assert_relative_eq!(Q[(2, 2)], 4.0 * dt.powi(4) / 4.0, max_relative = 1e-14);
            assert_relative_eq!(Q[(3, 2)], 4.0 * dt.powi(3) / 2.0, max_relative = 1e-14);
            assert_relative_eq!(Q[(3, 3)], 4.0 * dt.powi(2), max_relative = 1e-14);
            for (r, c) in [(0, 2), (0, 3), (1, 2), (1, 3)] {
                assert_abs_diff_eq!(Q[(r, c)], 0.0);
                assert_abs_diff_eq!(Q[(c, r)], 0.0);
            }
        }
        // At Δt = 0.1 s and σ = 0.5: Q_xx = 0.25 · 1e-4 / 4 = 6.25e-6 exactly by hand.
        assert_relative_eq!(cv.Q(0.1)[(0, 0)], 6.25e-6, max_relative = 1e-12);
    }

    #[test]
    fn cwna_is_consistent_across_step_lengths() {
        let cv = Cvlc::new(ProcessNoise::Cwna { q_long: 0.3, q_lat: 1.1 }).unwrap();
        // Two steps of Δt compose to one step of 2Δt: F Q(Δt) Fᵀ + Q(Δt) = Q(2Δt).
        let dt = 0.7;
        let F = cv.F(dt);
        assert_relative_eq!(F * cv.Q(dt) * F.transpose() + cv.Q(dt), cv.Q(2.0 * dt), max_relative = 1e-13);
    }

    #[test]
    fn per_step_noise_scales_with_the_step() {
        let cv = Cvlc::new(ProcessNoise::PerStep { Q: Matrix4::identity(), nominal_dt: 0.1 }).unwrap();
        assert_relative_eq!(cv.Q(0.1), Matrix4::identity(), epsilon = 1e-15);
        assert_relative_eq!(cv.Q(0.3), Matrix4::identity() * 3.0, epsilon = 1e-14);
    }

    #[test]
    fn held_noise_is_the_same_for_every_step_length() {
        let Q = Matrix4::from_diagonal(&Vector4::new(0.02, 0.025, 0.02, 0.025));
        let cv = Cvlc::new(ProcessNoise::HeldPerStep { Q }).unwrap();
        for dt in [0.1, 1.0, 3.7] {
            assert_eq!(cv.Q(dt), Q);
        }
        assert_eq!(cv.Q(0.0), Matrix4::zeros());
        let bad = Matrix4::new(1.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(
            Cvlc::new(ProcessNoise::HeldPerStep { Q: bad }),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "Q", .. }))
        ));
    }

    #[test]
    fn invalid_noise_parameters_are_named() {
        let e = Cvlc::new(ProcessNoise::Dwna { sigma_long: -1.0, sigma_lat: 1.0 }).unwrap_err();
        assert!(matches!(e, Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "sigma_long", .. })));
        let e = Cvlc::new(ProcessNoise::Cwna { q_long: 1.0, q_lat: f64::NAN }).unwrap_err();
        assert_eq!(e, Error::Model(cv2x_rss_model::Error::NonFinite { name: "q_lat" }));
        let e = Cvlc::new(ProcessNoise::PerStep { Q: -Matrix4::identity(), nominal_dt: 0.1 }).unwrap_err();
        assert!(matches!(e, Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "Q", .. })));
        let e = Cvlc::new(ProcessNoise::PerStep { Q: Matrix4::identity(), nominal_dt: 0.0 }).unwrap_err();
        assert!(matches!(e, Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "nominal_dt", .. })));
    }

    #[test]
    fn observations_pick_the_right_components() {
        let x = State::new(1.0, 2.0, 3.0, 4.0);
        let pos = PositionObservation::with_std(1.0, 2.0).unwrap();
        assert_eq!(pos.predict_observation(&x), SVector::<f64, 2>::new(1.0, 3.0));
        assert_eq!(pos.H() * x, pos.predict_observation(&x));
        assert_eq!(pos.R(), Matrix2::new(1.0, 0.0, 0.0, 4.0));
        let full = StateObservation::paper();
        assert_eq!(full.predict_observation(&x), x);
        assert_eq!(full.R().diagonal(), Vector4::new(2.2, 1.2, 0.9, 0.5));
        assert!(PositionObservation::with_std(0.0, 1.0).is_err());
    }

    #[test]
    fn differenced_measurement_is_the_difference_quotient() {
        let z = differenced_measurement((1.0, Position::new(10.0, 2.0)), (1.5, Position::new(13.0, 1.0))).unwrap();
        assert_relative_eq!(z, SVector::<f64, 4>::new(13.0, 6.0, 1.0, -2.0), epsilon = 1e-14);
        assert!(differenced_measurement((1.0, Position::origin()), (1.0, Position::origin())).is_err());
    }
}
