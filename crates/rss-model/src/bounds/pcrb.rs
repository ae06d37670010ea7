//! The posterior Cramér–Rao bound of a constant-velocity track ([`PosteriorCrb`],
//! [`track_posterior_crb`]).
//!
//! # Posterior CRB of a constant-velocity track
//! State order `[x, vx, y, vy]` (the order of SPEC §6 and `ukf-track`), transition
//! $x_{k+1} = F_k x_k + w_k$ with [`cv_transition`] and $w_k \sim \mathcal N(0, Q_k)$.
//! Tichavský's recursion for the information $J_k$ of the state at step $k$ is
//!
//! $$J_{k+1} = D^{22}_k - D^{21}_k\,(J_k + D^{11}_k)^{-1} D^{12}_k,\quad
//!   D^{11} = F^\top Q^{-1} F,\ D^{12} = -F^\top Q^{-1} = (D^{21})^\top,\
//!   D^{22} = Q^{-1} + E[H^\top R^{-1} H].$$
//!
//! The discrete white-noise-acceleration $Q$ of [`dwna_process_noise`] is singular (rank
//! two: one acceleration per axis drives both position and velocity), so $Q^{-1}$ does not
//! exist. By the matrix-inversion lemma the recursion equals
//!
//! $$J_{k+1} = \big(F_k J_k^{-1} F_k^\top + Q_k\big)^{-1} + J^{\text{meas}}_{k+1},$$
//!
//! which needs no $Q^{-1}$ and is what [`PosteriorCrb::step`] computes (the tests check it
//! against the $D$ form for a nonsingular $Q$). The measurement term is the position
//! information $F$ of a fix ([`position_information`]), evaluated at the true position at step $k+1$ and embedded in
//! the state space, $J^{\text{meas}} = H^\top F H$ with $H$ selecting x and y
//! ([`embed_position_information`]). For a nonlinear measurement the expectation over
//! the state is replaced by its value along the given true trajectory (the usual way of
//! evaluating the PCRB along one simulated track; exact for a linear model). A step
//! without a measurement (packet loss, or fewer than three RSUs heard: the trackers'
//! predict-only rule) has $J^{\text{meas}} = 0$. The bound at step $k$ is $J_k^{-1}$, and
//! its position RMSE bound is $\sqrt{[J_k^{-1}]_{xx} + [J_k^{-1}]_{yy}}$.
//!
//! For a linear-Gaussian model with constant $H$ and $R$ the recursion is exactly the
//! Kalman filter's covariance (Riccati) recursion; the tests check this and the
//! steady state against Kalata's closed-form α-β filter.

use nalgebra::{Cholesky, Matrix2, Matrix4, SymmetricEigen};

use crate::bounds::fisher::{epoch_links, position_information};
use crate::deployment::Epoch;
use crate::error::{Error, Result};
use crate::types::Position;

/// Relative tolerance for the symmetry of user-supplied matrices (information, noise).
const SYMMETRY_TOL: f64 = 1e-9;

fn symmetrize4(m: &Matrix4<f64>) -> Matrix4<f64> {
    0.5 * (m + m.transpose())
}

/// The state indices of x and y in the order `[x, vx, y, vy]`.
const POS: [usize; 2] = [0, 2];

pub use crate::motion::{cv_transition, dwna_process_noise};

/// $H^\top F H$: a 2 × 2 position information placed at the x and y entries of the
/// `[x, vx, y, vy]` state (zero for the velocities).
pub fn embed_position_information(position_information: &Matrix2<f64>) -> Matrix4<f64> {
    let mut j = Matrix4::zeros();
    for (a, &i) in POS.iter().enumerate() {
        for (b, &k) in POS.iter().enumerate() {
            j[(i, k)] = position_information[(a, b)];
        }
    }
    j
}

/// The position block (x, y) of a 4 × 4 matrix in the `[x, vx, y, vy]` order.
pub fn position_block(m: &Matrix4<f64>) -> Matrix2<f64> {
    Matrix2::new(m[(0, 0)], m[(0, 2)], m[(2, 0)], m[(2, 2)])
}

/// Checks that `m` is finite, symmetric and positive semi-definite (or definite if
/// `definite`), naming it `name` in the error.
fn check_information_like<const N: usize>(
    m: &nalgebra::SMatrix<f64, N, N>,
    name: &'static str,
    definite: bool,
) -> Result<()> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { name });
    }
    let scale = m.amax();
    let asym = (m - m.transpose()).amax();
    if asym > SYMMETRY_TOL * scale {
        return Err(Error::invalid(name, asym, "the matrix is not symmetric"));
    }
    // A dynamic copy: the eigen-decomposition is not generic over `Const<N>` without
    // extra trait bounds, and these matrices are at most 4 × 4.
    let sym = nalgebra::DMatrix::from_iterator(N, N, (0.5 * (m + m.transpose())).iter().copied());
    let min_eig = SymmetricEigen::new(sym.clone()).eigenvalues.min();
    if definite {
        if min_eig <= 0.0 || Cholesky::new(sym).is_none() {
            return Err(Error::invalid(
                name,
                min_eig,
                "the matrix is not positive definite (value: its smallest eigenvalue)",
            ));
        }
    } else if min_eig < -SYMMETRY_TOL * scale {
        return Err(Error::invalid(
            name,
            min_eig,
            "the matrix is not positive semi-definite (value: its smallest eigenvalue)",
        ));
    }
    Ok(())
}

/// The inverse of a symmetric positive-definite 4 × 4 matrix by Cholesky.
pub(super) fn invert_spd4(m: &Matrix4<f64>) -> Result<Matrix4<f64>> {
    let chol = Cholesky::new(symmetrize4(m)).ok_or(Error::SingularInformation)?;
    let inv = symmetrize4(&chol.inverse());
    if inv.iter().all(|v| v.is_finite()) { Ok(inv) } else { Err(Error::SingularInformation) }
}

/// The posterior CRB at one step of a track.
///
/// # Units
/// State `[x, vx, y, vy]` in m and m/s; `bound` in m², m²/s, m²/s²; `information` its
/// inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcrbStep {
    /// The bound on the state error covariance, $J_k^{-1}$.
    pub bound: Matrix4<f64>,
    /// The Bayesian information $J_k$.
    pub information: Matrix4<f64>,
    /// Whether a measurement contributed at this step (false: prediction only).
    pub measured: bool,
}

impl PcrbStep {
    /// The 2 × 2 position block of the bound (m²).
    pub fn position_bound(&self) -> Matrix2<f64> {
        position_block(&self.bound)
    }

    /// The bound on the position mean-square error, $[J^{-1}]_{xx} + [J^{-1}]_{yy}$ (m²).
    pub fn position_mse_m2(&self) -> f64 {
        self.bound[(0, 0)] + self.bound[(2, 2)]
    }

    /// The position RMSE bound (m).
    pub fn position_rmse_m(&self) -> f64 {
        self.position_mse_m2().sqrt()
    }

    /// The speed-error RMSE bound, $\sqrt{[J^{-1}]_{v_xv_x} + [J^{-1}]_{v_yv_y}}$ (m/s).
    pub fn velocity_rmse_mps(&self) -> f64 {
        (self.bound[(1, 1)] + self.bound[(3, 3)]).sqrt()
    }
}

/// The posterior Cramér–Rao bound of a linear-Gaussian-dynamics track, advanced one step
/// at a time in information form (module docs).
///
/// # Examples
/// ```
/// use nalgebra::{Matrix2, Matrix4};
/// use cv2x_rss_model::bounds::{dwna_process_noise, PosteriorCrb};
///
/// // A vague prior (100 m, 10 m/s standard deviations), 0.1 s steps, 1 m/s² accelerations,
/// // and a 4 m² position information per fix (a 0.5 m per-axis CRLB).
/// let prior = Matrix4::from_diagonal(&nalgebra::Vector4::new(1e-4, 1e-2, 1e-4, 1e-2));
/// let mut pcrb = PosteriorCrb::new(&prior)?;
/// let q = dwna_process_noise(0.1, 1.0, 1.0)?;
/// let fix = Matrix2::identity() * 4.0;
/// let mut last = f64::INFINITY;
/// for k in 0..50 {
///     // Every fifth snapshot is lost.
///     let info = (k % 5 != 4).then_some(&fix);
///     last = pcrb.step(0.1, &q, info)?.position_rmse_m();
/// }
/// assert!(last < (2.0f64 * 0.25).sqrt()); // better than a single fix
/// # Ok::<(), cv2x_rss_model::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorCrb {
    information: Matrix4<f64>,
    bound: Matrix4<f64>,
    measured: bool,
}

impl PosteriorCrb {
    /// A recursion started from the prior information $J_0$ of the initial state
    /// (before any measurement; add the first epoch's with [`PosteriorCrb::measure`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::InvalidParameter`] (name `prior_information`) if
    /// $J_0$ is not finite, symmetric and positive definite.
    pub fn new(prior_information: &Matrix4<f64>) -> Result<Self> {
        check_information_like(prior_information, "prior_information", true)?;
        let information = symmetrize4(prior_information);
        let bound = invert_spd4(&information)?;
        Ok(PosteriorCrb { information, bound, measured: false })
    }

    /// A recursion started from a prior covariance $P_0 = J_0^{-1}$.
    ///
    /// # Errors
    /// As [`PosteriorCrb::new`], with name `prior_covariance`.
    pub fn from_prior_covariance(prior_covariance: &Matrix4<f64>) -> Result<Self> {
        check_information_like(prior_covariance, "prior_covariance", true)?;
        let bound = symmetrize4(prior_covariance);
        let information = invert_spd4(&bound)?;
        Ok(PosteriorCrb { information, bound, measured: false })
    }

    /// Adds position information at the current step without moving in time:
    /// $J \leftarrow J + H^\top F H$ (e.g. the first epoch of a track).
    ///
    /// # Errors
    /// [`Error::NonFinite`] or [`Error::InvalidParameter`] (name `position_information`)
    /// unless `position_information` is finite, symmetric and positive semi-definite;
    /// [`Error::SingularInformation`] on a numerical failure of the inversion.
    pub fn measure(&mut self, position_information: &Matrix2<f64>) -> Result<PcrbStep> {
        check_information_like(position_information, "position_information", false)?;
        let information = symmetrize4(&(self.information + embed_position_information(position_information)));
        self.bound = invert_spd4(&information)?;
        self.information = information;
        self.measured = true;
        Ok(self.current())
    }

    /// Advances one constant-velocity step of `dt_s` seconds with process noise
    /// `process_noise` (e.g. [`dwna_process_noise`]), then adds the position information
    /// of the measurement at the new step, if any (`None`: a predict-only step):
    /// $J_{k+1} = (F J_k^{-1} F^\top + Q)^{-1} + H^\top F_{\text{pos}} H$.
    ///
    /// # Errors
    /// [`Error::NonFinite`] / [`Error::InvalidParameter`] for a negative or non-finite
    /// `dt_s`; otherwise as [`PosteriorCrb::step_with_transition`].
    ///
    /// # Reference
    /// The recursion of Tichavský, Muravchik & Nehorai (1998), linear-dynamics special case.
    pub fn step(
        &mut self,
        dt_s: f64,
        process_noise: &Matrix4<f64>,
        position_information: Option<&Matrix2<f64>>,
    ) -> Result<PcrbStep> {
        if !dt_s.is_finite() {
            return Err(Error::NonFinite { name: "dt_s" });
        }
        if dt_s < 0.0 {
            return Err(Error::invalid("dt_s", dt_s, "time must not go backwards"));
        }
        self.step_with_transition(&cv_transition(dt_s), process_noise, position_information)
    }

    /// [`PosteriorCrb::step`] with an arbitrary (invertible) transition matrix.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite `transition`; [`Error::NonFinite`] or
    /// [`Error::InvalidParameter`] (names `process_noise`, `position_information`) for a
    /// matrix that is not finite, symmetric and positive semi-definite;
    /// [`Error::SingularInformation`] if the predicted covariance or the updated
    /// information cannot be inverted (a singular transition with zero noise).
    pub fn step_with_transition(
        &mut self,
        transition: &Matrix4<f64>,
        process_noise: &Matrix4<f64>,
        position_information: Option<&Matrix2<f64>>,
    ) -> Result<PcrbStep> {
        if transition.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { name: "transition" });
        }
        check_information_like(process_noise, "process_noise", false)?;
        if let Some(fm) = position_information {
            check_information_like(fm, "position_information", false)?;
        }
        // Prediction in covariance form: no Q⁻¹ needed, so the singular DWNA Q is fine.
        let predicted_bound = symmetrize4(&(transition * self.bound * transition.transpose() + process_noise));
        let (information, bound) = match position_information {
            None => (invert_spd4(&predicted_bound)?, predicted_bound),
            Some(fm) => {
                let j = symmetrize4(&(invert_spd4(&predicted_bound)? + embed_position_information(fm)));
                let p = invert_spd4(&j)?;
                (j, p)
            }
        };
        self.information = information;
        self.bound = bound;
        self.measured = position_information.is_some();
        Ok(self.current())
    }

    /// The bound at the current step.
    pub fn current(&self) -> PcrbStep {
        PcrbStep { bound: self.bound, information: self.information, measured: self.measured }
    }

    /// The current information $J_k$.
    pub fn information(&self) -> &Matrix4<f64> {
        &self.information
    }

    /// The current bound $J_k^{-1}$.
    pub fn bound(&self) -> &Matrix4<f64> {
        &self.bound
    }
}

/// The measurement information an epoch contributes to the PCRB at the true position
/// `truth`: [`position_information`] of its observations, or `None` when it has fewer
/// than three (the trackers' predict-only rule, [`Epoch::is_locatable`]).
///
/// Ignoring one or two readings gives the bound of the class of estimators that ignore
/// them, which is the class this project's trackers belong to; it is not smaller than the
/// bound that would use them.
///
/// # Errors
/// As [`position_information`].
pub fn epoch_position_information(epoch: &Epoch, truth: Position) -> Result<Option<Matrix2<f64>>> {
    if !epoch.is_locatable() {
        return Ok(None);
    }
    position_information(truth, epoch_links(epoch)).map(Some)
}

/// The posterior CRB along one vehicle's track: one [`PcrbStep`] per epoch.
///
/// `truth[k]` is the true position at `epochs[k].time_s`. The recursion starts from
/// `prior_information` at the first epoch's time and adds that epoch's measurement; each
/// later epoch is a CV step of $\Delta t = t_k - t_{k-1}$ with
/// [`dwna_process_noise`]`(Δt, σ_ax, σ_ay)` followed by its measurement
/// ([`epoch_position_information`]: none for fewer than three observations).
///
/// # Errors
/// [`Error::InvalidParameter`] (name `truth`) if `truth` and `epochs` differ in length,
/// (name `time_s`) if the epoch times are not finite and non-decreasing; otherwise as
/// [`PosteriorCrb::new`], [`dwna_process_noise`] and [`PosteriorCrb::step`].
///
/// # Units
/// Positions in metres, times in seconds, `accel_sigma_mps2` = (σ_ax, σ_ay) in m/s².
///
/// # Reference
/// Tichavský, Muravchik & Nehorai (1998); SPEC §2 and §6.
pub fn track_posterior_crb(
    epochs: &[Epoch],
    truth: &[Position],
    prior_information: &Matrix4<f64>,
    accel_sigma_mps2: [f64; 2],
) -> Result<Vec<PcrbStep>> {
    check_track_times(epochs, truth)?;
    let mut pcrb = PosteriorCrb::new(prior_information)?;
    let mut out = Vec::with_capacity(epochs.len());
    let mut previous_time: Option<f64> = None;
    for (epoch, &position) in epochs.iter().zip(truth) {
        let t = epoch.time_s;
        let info = epoch_position_information(epoch, position)?;
        let step = match previous_time {
            None => match &info {
                Some(fm) => pcrb.measure(fm)?,
                None => pcrb.current(),
            },
            Some(p) => {
                let dt = t - p;
                let q = dwna_process_noise(dt, accel_sigma_mps2[0], accel_sigma_mps2[1])?;
                pcrb.step(dt, &q, info.as_ref())?
            }
        };
        out.push(step);
        previous_time = Some(t);
    }
    Ok(out)
}

/// The checks every track bound makes of its inputs: one true position per epoch, and
/// epoch times finite and non-decreasing.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `truth` or `time_s`.
pub(super) fn check_track_times(epochs: &[Epoch], truth: &[Position]) -> Result<()> {
    if truth.len() != epochs.len() {
        return Err(Error::invalid("truth", truth.len() as f64, "need exactly one true position per epoch"));
    }
    let mut previous_time: Option<f64> = None;
    for epoch in epochs {
        let t = epoch.time_s;
        if !t.is_finite() || previous_time.is_some_and(|p| t < p) {
            return Err(Error::invalid("time_s", t, "epoch times must be finite and non-decreasing"));
        }
        previous_time = Some(t);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::fisher::crlb;
    use crate::bounds::test_support::model;
    use crate::deployment::Observation;
    use crate::types::{RsuId, VehicleId};
    use approx::assert_relative_eq;

    /// The Kalman filter covariance recursion (Joseph form) for a position measurement
    /// with noise covariance `r`: an independent implementation of the Riccati recursion.
    fn kalman_covariance(p: &Matrix4<f64>, f: &Matrix4<f64>, q: &Matrix4<f64>, r: &Matrix2<f64>) -> Matrix4<f64> {
        #[rustfmt::skip]
        let h = nalgebra::Matrix2x4::new(
            1.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
        );
        let pp = f * p * f.transpose() + q;
        let s = h * pp * h.transpose() + r;
        let k = pp * h.transpose() * s.try_inverse().unwrap();
        let i_kh = Matrix4::identity() - k * h;
        i_kh * pp * i_kh.transpose() + k * r * k.transpose()
    }

    #[test]
    fn pcrb_of_a_linear_model_is_the_kalman_covariance() {
        let r = Matrix2::new(4.0, 1.0, 1.0, 9.0);
        let p0 = Matrix4::from_diagonal(&nalgebra::Vector4::new(100.0, 25.0, 50.0, 4.0));
        let mut pcrb = PosteriorCrb::from_prior_covariance(&p0).unwrap();
        let mut p = p0;
        let r_inv = r.try_inverse().unwrap();
        // Variable steps, with a lost measurement every fourth step.
        for k in 0..60 {
            let dt = [0.1, 1.0, 0.5][k % 3];
            let f = cv_transition(dt);
            let q = dwna_process_noise(dt, 0.8, 0.3).unwrap();
            let lost = k % 4 == 3;
            let step = pcrb.step(dt, &q, (!lost).then_some(&r_inv)).unwrap();
            p = if lost { f * p * f.transpose() + q } else { kalman_covariance(&p, &f, &q, &r) };
            assert_relative_eq!(step.bound, p, epsilon = 1e-9, max_relative = 1e-9);
            assert_eq!(step.measured, !lost);
        }
    }

    #[test]
    fn pcrb_reaches_kalatas_steady_state() {
        // Steady state of the α-β filter for the DWNA model with a position measurement of
        // standard deviation σ_w (Bar-Shalom et al. 2001, ch. 6; Kalata 1984): tracking index
        // λ = σ_a T²/σ_w,
        //   α = −(λ² + 8λ − (λ + 4)√(λ² + 8λ))/8,  β = (λ² + 4λ − λ√(λ² + 8λ))/4,
        // and the updated covariance p11 = α σ_w², p12 = β σ_w²/T,
        // p22 = β(α − β/2)/(1 − α) · σ_w²/T².
        let (t, sigma_a, sigma_w) = (0.5, 1.5, 3.0);
        let prior = Matrix4::identity() * 1e-6;
        let mut pcrb = PosteriorCrb::new(&prior).unwrap();
        let q = dwna_process_noise(t, sigma_a, sigma_a).unwrap();
        let info = Matrix2::identity() / (sigma_w * sigma_w);
        for _ in 0..399 {
            pcrb.step(t, &q, Some(&info)).unwrap();
        }
        let previous = pcrb.current().bound;
        let last = pcrb.step(t, &q, Some(&info)).unwrap();
        // Converged: one more step changes nothing.
        assert_relative_eq!(last.bound, previous, max_relative = 1e-10);
        let lambda: f64 = sigma_a * t * t / sigma_w;
        let root = (lambda * lambda + 8.0 * lambda).sqrt();
        let alpha = -(lambda * lambda + 8.0 * lambda - (lambda + 4.0) * root) / 8.0;
        let beta = (lambda * lambda + 4.0 * lambda - lambda * root) / 4.0;
        let w2 = sigma_w * sigma_w;
        for axis in [0, 2] {
            assert_relative_eq!(last.bound[(axis, axis)], alpha * w2, max_relative = 1e-9);
            assert_relative_eq!(last.bound[(axis, axis + 1)], beta * w2 / t, max_relative = 1e-9);
            let p22 = beta * (alpha - beta / 2.0) / (1.0 - alpha) * w2 / (t * t);
            assert_relative_eq!(last.bound[(axis + 1, axis + 1)], p22, max_relative = 1e-9);
        }
        // Tracking helps: the steady-state position bound is below a single fix's 2σ_w².
        assert!(last.position_mse_m2() < 2.0 * w2);
    }

    #[test]
    fn information_form_equals_tichavskys_d_form_for_a_regular_q() {
        // With an invertible Q the original recursion
        //   J⁺ = D22 − D21 (J + D11)⁻¹ D12,  D11 = FᵀQ⁻¹F, D12 = −FᵀQ⁻¹, D22 = Q⁻¹ + Jmeas
        // can be evaluated directly.
        let dt = 0.7;
        let f = cv_transition(dt);
        let q = dwna_process_noise(dt, 1.0, 2.0).unwrap() + Matrix4::identity() * 0.05;
        let qi = q.try_inverse().unwrap();
        let fm = Matrix2::new(0.3, 0.1, 0.1, 0.2);
        let mut j = Matrix4::from_diagonal(&nalgebra::Vector4::new(0.01, 0.1, 0.02, 0.3));
        let mut pcrb = PosteriorCrb::new(&j).unwrap();
        for _ in 0..10 {
            let d11 = f.transpose() * qi * f;
            let d12 = -f.transpose() * qi;
            let d22 = qi + embed_position_information(&fm);
            j = d22 - d12.transpose() * (j + d11).try_inverse().unwrap() * d12;
            let step = pcrb.step(dt, &q, Some(&fm)).unwrap();
            assert_relative_eq!(step.information, j, max_relative = 1e-9, epsilon = 1e-12);
        }
    }

    #[test]
    fn a_track_bound_is_never_worse_than_the_fix_bound() {
        // J = J_pred + HᵀFH and the Schur complement of J over the velocities is
        // S(J_pred) + F ⪰ F, so the PCRB position block is ⪯ the single-fix CRLB.
        let m = model(3.0, 4.0);
        let rsus: Vec<Position> =
            (0..12).map(|i| Position::new(100.0 * f64::from(i / 2), if i % 2 == 0 { -5.0 } else { 19.0 })).collect();
        let mut epochs = Vec::new();
        let mut truth = Vec::new();
        for k in 0..40 {
            let t = f64::from(k) * 0.5;
            let pos = Position::new(20.0 + 7.0 * t, 5.25);
            // The three nearest RSUs, except two lost epochs with only two readings.
            let mut near: Vec<(f64, usize)> =
                rsus.iter().enumerate().map(|(i, p)| (nalgebra::distance(&pos, p), i)).collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            let heard = if k == 10 || k == 25 { 2 } else { 3 };
            let observations = near[..heard]
                .iter()
                .map(|&(_, i)| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: -80.0,
                    path_loss: m,
                })
                .collect();
            epochs.push(Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations });
            truth.push(pos);
        }
        let prior = Matrix4::from_diagonal(&nalgebra::Vector4::new(1e-4, 1e-2, 1e-4, 1e-2));
        let steps = track_posterior_crb(&epochs, &truth, &prior, [0.5, 0.1]).unwrap();
        assert_eq!(steps.len(), epochs.len());
        for (k, (step, (epoch, &pos))) in steps.iter().zip(epochs.iter().zip(&truth)).enumerate() {
            assert_eq!(step.measured, epoch.is_locatable(), "step {k}");
            if epoch.is_locatable() {
                let fix = crlb(pos, epoch_links(epoch)).unwrap();
                let diff = fix.covariance - step.position_bound();
                assert!(SymmetricEigen::new(diff).eigenvalues.min() >= -1e-9 * fix.mse_m2(), "step {k}");
            } else {
                // Predict-only: exactly F P Fᵀ + Q of the previous bound.
                let dt = epoch.time_s - epochs[k - 1].time_s;
                let f = cv_transition(dt);
                let expected = f * steps[k - 1].bound * f.transpose() + dwna_process_noise(dt, 0.5, 0.1).unwrap();
                assert_relative_eq!(step.bound, expected, max_relative = 1e-12);
                assert!(step.position_mse_m2() > steps[k - 1].position_mse_m2());
            }
        }
        // After settling the track bound is well below the fix bound.
        let last = steps.last().unwrap();
        let fix = crlb(*truth.last().unwrap(), epoch_links(epochs.last().unwrap())).unwrap();
        assert!(last.position_mse_m2() < 0.5 * fix.mse_m2());
    }

    #[test]
    fn pcrb_inputs_are_validated() {
        let good = Matrix4::identity();
        assert!(matches!(
            PosteriorCrb::new(&Matrix4::zeros()),
            Err(Error::InvalidParameter { name: "prior_information", .. })
        ));
        let mut asym = good;
        asym[(0, 1)] = 0.5;
        assert!(matches!(PosteriorCrb::new(&asym), Err(Error::InvalidParameter { name: "prior_information", .. })));
        let mut pcrb = PosteriorCrb::new(&good).unwrap();
        let q = dwna_process_noise(1.0, 1.0, 1.0).unwrap();
        assert!(matches!(pcrb.step(-1.0, &q, None), Err(Error::InvalidParameter { name: "dt_s", .. })));
        assert!(matches!(pcrb.step(f64::NAN, &q, None), Err(Error::NonFinite { name: "dt_s" })));
        assert!(matches!(pcrb.step(1.0, &(-q), None), Err(Error::InvalidParameter { name: "process_noise", .. })));
        let negative = Matrix2::new(1.0, 0.0, 0.0, -1.0);
        assert!(matches!(
            pcrb.step(1.0, &q, Some(&negative)),
            Err(Error::InvalidParameter { name: "position_information", .. })
        ));
        assert!(matches!(
            dwna_process_noise(1.0, -1.0, 1.0),
            Err(Error::InvalidParameter { name: "accel_sigma_x_mps2", .. })
        ));
        // A failed step leaves the state untouched.
        assert_eq!(pcrb.information(), &good);
        let epochs = [Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations: vec![] }];
        assert!(matches!(
            track_posterior_crb(&epochs, &[], &good, [1.0, 1.0]),
            Err(Error::InvalidParameter { name: "truth", .. })
        ));
        let backwards = [epochs[0].clone(), Epoch { time_s: -1.0, ..epochs[0].clone() }];
        assert!(matches!(
            track_posterior_crb(&backwards, &[Position::origin(); 2], &good, [1.0, 1.0]),
            Err(Error::InvalidParameter { name: "time_s", .. })
        ));
    }

    #[test]
    fn dwna_noise_is_the_covariance_of_a_constant_acceleration_step() {
        // A constant acceleration a over T moves position by aT²/2 and velocity by aT:
        // Q = σ_a² g gᵀ with g = (T²/2, T); rank one per axis.
        let q = dwna_process_noise(2.0, 3.0, 0.5).unwrap();
        assert_relative_eq!(q[(0, 0)], 9.0 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(0, 1)], 9.0 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(1, 1)], 9.0 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(2, 2)], 0.25 * 4.0, max_relative = 1e-15);
        assert_relative_eq!(q[(3, 3)], 0.25 * 4.0, max_relative = 1e-15);
        assert!(q[(0, 2)].abs() < 1e-300 && q[(1, 3)].abs() < 1e-300);
        assert!(q.determinant().abs() < 1e-9);
        let f = cv_transition(2.0);
        let moved = f * nalgebra::Vector4::new(1.0, 2.0, 3.0, -1.0);
        assert_relative_eq!(moved, nalgebra::Vector4::new(5.0, 2.0, 1.0, -1.0), max_relative = 1e-15);
    }
}
