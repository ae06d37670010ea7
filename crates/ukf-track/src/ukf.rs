//! The unscented Kalman filter (Eq. 25–27) with additive process and observation noise.
//!
//! # Algorithm
//! Predict: draw sigma points of `N(x, P)`, propagate each through the process model,
//! and take their weighted mean and covariance plus `Q(Δt)`. Update: draw sigma points
//! **again** from the predicted `N(x⁻, P⁻)` (so that `Q` reaches the predicted
//! measurement covariance; filterpy reuses the propagated points instead, which drops
//! `H Q Hᵀ` from `S` and makes the UKF differ from the Kalman filter on linear models),
//! map them through the observation model, and form `S`, `P_xz`, `K = P_xz S⁻¹`,
//! `x = x⁻ + K y`, `P = P⁻ − K S Kᵀ`, the last evaluated in an equivalent Joseph form
//! with the statistically linearised observation matrix `H̃ = P_xzᵀ P⁻⁻¹` (exact for
//! linear models), which cannot turn indefinite by rounding when `R ≪ P⁻`.
//!
//! Numerical notes: weighted means are taken in the deviation form
//! `χ₀ + Σᵢ Wᵢ (χᵢ − χ₀)`, exact because the mean weights sum to one, and free of the
//! cancellation `Σ Wᵢ χᵢ` suffers when weights are large (small α) and positions are far
//! from the origin. `P` is symmetrized after every step and factored with the jitter
//! fallback of [`crate::linalg::robust_cholesky`]; a step that would produce a
//! non-finite state or covariance returns an error and leaves the filter unchanged.
//!
//! Precision note: sigma points are absolute states `x ± √((n+λ)P)ᵢ`, so each carries
//! the rounding of `x` (about 10⁻¹⁶·|x|). The relative error this puts on `P` is about
//! 10⁻¹⁶·|x| / √P: negligible in a local road frame (|x| of a few km, √P ≥ 10⁻³ m gives
//! 10⁻⁹), but a track carried to 10⁷ m with millimetre uncertainty loses most digits of
//! `P`. Keep coordinates local (as the scenario frames are) when the uncertainty is tiny.
//!
//! # Reference
//! Wan & van der Merwe (2000), Algorithm 3.1 with additive noise; the paper's Eq. 25–27.

#![allow(non_snake_case)]

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use crate::error::{Result, finite, invalid, non_finite};
use crate::filter::{Filter, Gate, Innovation, check_estimate, check_measurement, innovate, step_length};
use crate::linalg::{robust_cholesky, symmetrize, validate_covariance};
use crate::models::{ObservationModel, ProcessModel};
use crate::sigma::{MerweScaled, SigmaPoints};
use crate::state::{State, StateAndCovariance, StateCovariance};

/// An unscented Kalman filter on the 4-D CVLC state.
///
/// # Units
/// Whatever the models use: metres, m/s and seconds for [`crate::Cvlc`].
///
/// # Examples
/// ```
/// use cv2x_ukf_track::{Cvlc, Filter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance, Ukf};
/// use nalgebra::{Matrix4, Vector2, Vector4};
///
/// let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 })?;
/// let x0 = StateAndCovariance::new(Vector4::new(0.0, 7.0, 1.75, 0.0), Matrix4::identity());
/// let mut ukf = Ukf::new(cv, MerweScaled::default(), x0, 0.0)?;
/// ukf.predict_to(0.1)?;
/// let innovation = ukf.update(&PositionObservation::with_std(3.0, 3.0)?, &Vector2::new(0.8, 1.6))?;
/// assert!(innovation.accepted && innovation.nis >= 0.0);
/// assert!(ukf.estimate().position().x > 0.0);
/// # Ok::<(), cv2x_ukf_track::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Ukf<P: ProcessModel, S: SigmaPoints = MerweScaled> {
    process: P,
    sigma: S,
    estimate: StateAndCovariance,
    time_s: f64,
    gate: Option<Gate>,
    /// Scratch space for the sigma points (allocated once).
    chi: Vec<State>,
}

impl<P: ProcessModel, S: SigmaPoints> Ukf<P, S> {
    /// A filter starting from `initial` at instant `time_s`.
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite) for a non-finite time or state; the initial covariance not
    /// symmetric positive definite (name `P0`); [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) (name
    /// `sigma_points`) if the sigma points break the [`SigmaPoints`] contract.
    pub fn new(process: P, sigma: S, initial: StateAndCovariance, time_s: f64) -> Result<Self> {
        finite("time_s", time_s)?;
        if initial.state().iter().any(|v| !v.is_finite()) {
            return Err(non_finite("x0"));
        }
        let P0 = validate_covariance("P0", initial.covariance())?;
        let n = sigma.num_sigmas();
        let sum: f64 = sigma.mean_weights().iter().sum();
        if n == 0
            || sigma.mean_weights().len() != n
            || sigma.covariance_weights().len() != n
            || (sum - 1.0).abs() > 1e-9
        {
            return Err(invalid(
                "sigma_points",
                sum,
                "need num_sigmas mean and covariance weights, mean weights summing to 1",
            ));
        }
        Ok(Ukf {
            process,
            sigma,
            estimate: StateAndCovariance::new(*initial.state(), P0),
            time_s,
            gate: None,
            chi: vec![State::zeros(); n],
        })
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

    /// The sigma points.
    pub fn sigma_points(&self) -> &S {
        &self.sigma
    }

    /// Draws the sigma points of the current estimate into the scratch buffer and
    /// returns the factorisation of `P` used.
    fn draw(&mut self) -> Result<Cholesky<f64, Const<4>>> {
        let (chol, _) = robust_cholesky("P", self.estimate.covariance())?;
        self.sigma.points(self.estimate.state(), &chol.l(), &mut self.chi);
        Ok(chol)
    }
}

/// The weighted mean of `pts` in deviation form: `p₀ + Σᵢ wᵢ (pᵢ − p₀)`.
fn weighted_mean<const M: usize>(pts: &[SVector<f64, M>], w: &[f64]) -> SVector<f64, M> {
    let p0 = pts[0];
    let mut m = p0;
    for (p, wi) in pts.iter().zip(w).skip(1) {
        m += (p - p0) * *wi;
    }
    m
}

impl<P: ProcessModel, S: SigmaPoints> Filter for Ukf<P, S> {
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
        self.draw()?;
        for c in &mut self.chi {
            *c = self.process.predict(c, dt);
        }
        let m = weighted_mean(&self.chi, self.sigma.mean_weights());
        let mut Pp = self.process.Q(dt);
        for (c, w) in self.chi.iter().zip(self.sigma.covariance_weights()) {
            let d = c - m;
            Pp += d * d.transpose() * *w;
        }
        let next = StateAndCovariance::new(m, symmetrize(&Pp));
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
        let R = model.R();
        check_measurement(z, &R)?;
        let chol_P = self.draw()?;
        let Z: Vec<SVector<f64, M>> = self.chi.iter().map(|c| model.predict_observation(c)).collect();
        let z_hat = weighted_mean(&Z, self.sigma.mean_weights());
        let x = *self.estimate.state();
        let mut Pzz = SMatrix::<f64, M, M>::zeros();
        let mut Pxz = SMatrix::<f64, 4, M>::zeros();
        for ((c, zi), w) in self.chi.iter().zip(&Z).zip(self.sigma.covariance_weights()) {
            let dz = zi - z_hat;
            Pzz += dz * dz.transpose() * *w;
            Pxz += (c - x) * dz.transpose() * *w;
        }
        let S = symmetrize(&(Pzz + R));
        let (innovation, chol) = innovate(z, &z_hat, &S, self.gate.as_ref())?;
        if !innovation.accepted {
            return Ok(innovation);
        }
        // K = P_xz S⁻¹, computed as (S⁻¹ P_xzᵀ)ᵀ since S is symmetric.
        let K = chol.solve(&Pxz.transpose()).transpose();
        let xn: State = x + K * innovation.residual;
        // P⁻ − K S Kᵀ in Joseph form with the statistically linearised observation
        // H̃ = P_xzᵀ P⁻⁻¹ (H̃ = H for a linear model):
        //   P = (I − K H̃) P⁻ (I − K H̃)ᵀ + K (R + N) Kᵀ,  N = P_zz − H̃ P⁻ H̃ᵀ,
        // equal to P⁻ − K S Kᵀ in exact arithmetic but a sum of positive semi-definite
        // terms (N is the Schur complement of the sigma points' joint covariance: the
        // variance the nonlinearity adds, zero for linear models, PSD for non-negative
        // covariance weights), so rounding cannot make it indefinite when the update
        // cancels most of P⁻ (R ≪ P⁻).
        let Pm = self.estimate.covariance();
        let Ht = chol_P.solve(&Pxz);
        let H = Ht.transpose();
        let N = symmetrize(&(Pzz - H * Pm * Ht));
        let IKH = StateCovariance::identity() - K * H;
        let Pn: StateCovariance = IKH * Pm * IKH.transpose() + K * (R + N) * K.transpose();
        let next = StateAndCovariance::new(xn, symmetrize(&Pn));
        check_estimate(&next)?;
        self.estimate = next;
        Ok(innovation)
    }
}
