//! The linear Kalman filter on the CVLC model: the filter of the SDP-ML-KF baseline
//! (Zhang et al. 2021) and the reference the UKF is tested against.
//!
//! The update uses the Joseph form `P = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ`, which keeps `P`
//! symmetric positive semi-definite under rounding, and `P` is symmetrized after every
//! step.
//!
//! # Reference
//! Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
//! Navigation* (2001), §5.2.

#![allow(non_snake_case)]

use nalgebra::SVector;

use crate::error::{Result, finite, non_finite};
use crate::filter::{Filter, Gate, Innovation, check_estimate, check_measurement, innovate, step_length};
use crate::linalg::{symmetrize, validate_covariance};
use crate::models::{ObservationModel, ProcessModel};
use crate::state::{StateAndCovariance, StateCovariance};

/// A linear Kalman filter: uses the models' `F`, `Q`, `H` and `R` only.
///
/// # Units
/// Whatever the models use: metres, m/s and seconds for [`crate::Cvlc`].
///
/// # Examples
/// ```
/// use cv2x_ukf_track::{Cvlc, Filter, KalmanFilter, PositionObservation, ProcessNoise, StateAndCovariance};
/// use nalgebra::{Matrix4, Vector2, Vector4};
///
/// let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 })?;
/// let x0 = StateAndCovariance::new(Vector4::new(0.0, 7.0, 1.75, 0.0), Matrix4::identity());
/// let mut kf = KalmanFilter::new(cv, x0, 0.0)?;
/// kf.predict_to(0.1)?;
/// kf.update(&PositionObservation::with_std(3.0, 3.0)?, &Vector2::new(0.8, 1.6))?;
/// assert!(kf.estimate().covariance()[(0, 0)] < 1.0 + 0.01);
/// # Ok::<(), cv2x_ukf_track::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct KalmanFilter<P: ProcessModel> {
    process: P,
    estimate: StateAndCovariance,
    time_s: f64,
    gate: Option<Gate>,
}

impl<P: ProcessModel> KalmanFilter<P> {
    /// A filter starting from `initial` at instant `time_s`.
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite) for a non-finite time or state; the initial covariance not
    /// symmetric positive definite (name `P0`).
    pub fn new(process: P, initial: StateAndCovariance, time_s: f64) -> Result<Self> {
        finite("time_s", time_s)?;
        if initial.state().iter().any(|v| !v.is_finite()) {
            return Err(non_finite("x0"));
        }
        let P0 = validate_covariance("P0", initial.covariance())?;
        Ok(KalmanFilter { process, estimate: StateAndCovariance::new(*initial.state(), P0), time_s, gate: None })
    }

    /// The same filter with an innovation gate.
    pub fn with_gate(mut self, gate: Gate) -> Self {
        self.gate = Some(gate);
        self
    }

    /// The process model.
    pub fn process(&self) -> &P {
        &self.process
    }
}

impl<P: ProcessModel> Filter for KalmanFilter<P> {
    fn estimate(&self) -> &StateAndCovariance {
        &self.estimate
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn gate(&self) -> Option<&Gate> {
        self.gate.as_ref()
    }

    fn set_gate(&mut self, gate: Option<Gate>) {
        self.gate = gate;
    }

    fn predict_to(&mut self, time_s: f64) -> Result<()> {
        let dt = step_length(self.time_s, time_s)?;
        if dt == 0.0 {
            return Ok(());
        }
        let F = self.process.F(dt);
        let x = F * self.estimate.state();
        let Pp = F * self.estimate.covariance() * F.transpose() + self.process.Q(dt);
        let next = StateAndCovariance::new(x, symmetrize(&Pp));
        check_estimate(&next)?;
        self.estimate = next;
        self.time_s = time_s;
        Ok(())
    }

    fn update<const M: usize, O: ObservationModel<M>>(
        &mut self,
        model: &O,
        z: &SVector<f64, M>,
    ) -> Result<Innovation<M>> {
        let (H, R) = (model.H(), model.R());
        check_measurement(z, &R)?;
        let (x, P) = (self.estimate.state(), self.estimate.covariance());
        let PHt = P * H.transpose();
        let S = symmetrize(&(H * PHt + R));
        let (innovation, chol) = innovate(z, &(H * x), &S, self.gate.as_ref())?;
        if !innovation.accepted {
            return Ok(innovation);
        }
        let K = chol.solve(&PHt.transpose()).transpose();
        let xn = x + K * innovation.residual;
        let IKH = StateCovariance::identity() - K * H;
        let Pn = IKH * P * IKH.transpose() + K * R * K.transpose();
        let next = StateAndCovariance::new(xn, symmetrize(&Pn));
        check_estimate(&next)?;
        self.estimate = next;
        Ok(innovation)
    }
}
