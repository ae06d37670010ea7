//! What the unscented and the linear Kalman filter have in common: the [`Filter`] trait,
//! the per-update [`Innovation`] report, the optional χ² [`Gate`], and [`CvFilter`], the
//! run-time choice between the two filters on the CVLC model.

#![allow(non_snake_case)]

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use crate::chi2::chi2_quantile;
use crate::error::{Error, Result, non_finite, time_reversed};
use crate::kf::KalmanFilter;
use crate::linalg::robust_cholesky;
use crate::models::{Cvlc, ObservationModel};
use crate::sigma::MerweScaled;
use crate::state::StateAndCovariance;
use crate::ukf::Ukf;

/// A recursive Bayesian filter on the 4-D CVLC state with its own clock.
///
/// Time only moves forward: [`predict_to`](Filter::predict_to) an instant before
/// [`time_s`](Filter::time_s) is [`TimeReversed`](cv2x_rss_model::Error::TimeReversed); to the same instant it is a
/// no-op, so several measurements of one instant can be applied in turn.
pub trait Filter {
    /// The current estimate.
    fn estimate(&self) -> &StateAndCovariance;

    /// The instant the estimate refers to (s).
    fn time_s(&self) -> f64;

    /// The innovation gate, if any.
    fn gate(&self) -> Option<&Gate>;

    /// Sets or removes the innovation gate.
    fn set_gate(&mut self, gate: Option<Gate>);

    /// Propagates the estimate to `time_s` (Eq. 25). Δt = `time_s − self.time_s()` may
    /// be any non-negative length (variable steps, gaps).
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite) for a non-finite time, [`TimeReversed`](cv2x_rss_model::Error::TimeReversed), or a
    /// numerical failure (the filter is then unchanged).
    fn predict_to(&mut self, time_s: f64) -> Result<()>;

    /// Applies measurement `z` of `model` at the current time (Eq. 26). If a gate is set
    /// and rejects the innovation, the estimate is left unchanged and the returned
    /// [`Innovation::accepted`] is `false`.
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite) for a non-finite `z` or `R`, [`Error::NotPositiveDefinite`]
    /// for an innovation covariance that cannot be factored (the filter is then
    /// unchanged).
    fn update<const M: usize, O: ObservationModel<M>>(
        &mut self,
        model: &O,
        z: &SVector<f64, M>,
    ) -> Result<Innovation<M>>;
}

/// The innovation of one measurement update and the statistics derived from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation<const M: usize> {
    /// `y = z − ẑ`, the measurement minus its prediction.
    pub residual: SVector<f64, M>,
    /// `S`, the predicted covariance of `y`.
    pub covariance: SMatrix<f64, M, M>,
    /// The normalised innovation squared `yᵀ S⁻¹ y` (χ²(M) under the model).
    pub nis: f64,
    /// `ln N(y; 0, S) = −½ (yᵀS⁻¹y + ln det S + M ln 2π)`.
    pub log_likelihood: f64,
    /// Whether the update was applied (`false`: rejected by the gate).
    pub accepted: bool,
}

/// A χ² gate on the normalised innovation: a measurement whose NIS exceeds the
/// `probability` quantile of χ²(M) is rejected as an outlier.
///
/// With `probability = 0.999` a correct model rejects one good measurement in a thousand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    probability: f64,
    thresholds: [f64; 4],
}

impl Gate {
    /// A gate keeping measurements with NIS up to the `probability` quantile.
    ///
    /// # Errors
    /// [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) (name `p`) unless `0 < probability < 1`.
    pub fn new(probability: f64) -> Result<Self> {
        let mut thresholds = [0.0; 4];
        for (k, t) in thresholds.iter_mut().enumerate() {
            *t = chi2_quantile(probability, k + 1)?;
        }
        Ok(Gate { probability, thresholds })
    }

    /// The probability the gate was built with.
    pub fn probability(&self) -> f64 {
        self.probability
    }

    /// The NIS threshold for `dof` degrees of freedom (cached for 1 to 4).
    ///
    /// # Errors
    /// [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) for `dof = 0`.
    pub fn threshold(&self, dof: usize) -> Result<f64> {
        match dof {
            1..=4 => Ok(self.thresholds[dof - 1]),
            _ => Ok(chi2_quantile(self.probability, dof)?),
        }
    }
}

/// Computes the innovation statistics of `z` against prediction `z_hat` with covariance
/// `S`, and returns them with the factorisation of `S` for the gain.
pub(crate) fn innovate<const M: usize>(
    z: &SVector<f64, M>,
    z_hat: &SVector<f64, M>,
    S: &SMatrix<f64, M, M>,
    gate: Option<&Gate>,
) -> Result<(Innovation<M>, Cholesky<f64, Const<M>>)> {
    let (chol, _) = robust_cholesky("S", S)?;
    let residual = z - z_hat;
    // yᵀ S⁻¹ y = ‖L⁻¹ y‖², ln det S = 2 Σ ln Lᵢᵢ: both from the Cholesky factor.
    let w = chol
        .l_dirty()
        .solve_lower_triangular(&residual)
        .ok_or(Error::NotPositiveDefinite { name: "S", max_jitter: crate::linalg::JITTER_MAX })?;
    let nis = w.norm_squared();
    let ln_det = 2.0 * chol.l_dirty().diagonal().iter().map(|d| d.ln()).sum::<f64>();
    let log_likelihood = -0.5 * (nis + ln_det + M as f64 * (2.0 * std::f64::consts::PI).ln());
    if !nis.is_finite() || !log_likelihood.is_finite() {
        return Err(non_finite("innovation"));
    }
    let accepted = match gate {
        Some(g) => nis <= g.threshold(M)?,
        None => true,
    };
    Ok((Innovation { residual, covariance: *S, nis, log_likelihood, accepted }, chol))
}

/// Checks the measurement and the noise covariance of an update.
pub(crate) fn check_measurement<const M: usize>(z: &SVector<f64, M>, R: &SMatrix<f64, M, M>) -> Result<()> {
    if z.iter().any(|v| !v.is_finite()) {
        return Err(non_finite("z"));
    }
    if R.iter().any(|v| !v.is_finite()) {
        return Err(non_finite("R"));
    }
    Ok(())
}

/// Checks a candidate time step: finite, not backwards. Returns Δt.
pub(crate) fn step_length(previous_s: f64, current_s: f64) -> Result<f64> {
    if !current_s.is_finite() {
        return Err(non_finite("time_s"));
    }
    if current_s < previous_s {
        return Err(time_reversed(previous_s, current_s));
    }
    Ok(current_s - previous_s)
}

/// Checks a candidate estimate before it is committed.
pub(crate) fn check_estimate(e: &StateAndCovariance) -> Result<()> {
    if e.state().iter().any(|v| !v.is_finite()) {
        return Err(non_finite("state"));
    }
    if e.covariance().iter().any(|v| !v.is_finite()) {
        return Err(non_finite("P"));
    }
    Ok(())
}

/// Either filter on the CVLC model, chosen at run time (e.g. by
/// [`crate::FilterKind`]): the UKF of CV2X-LOCA, GRNN-UKF and CF-LS-UKF, or the linear
/// Kalman filter of SDP-ML-KF.
#[derive(Debug, Clone)]
pub enum CvFilter {
    /// The unscented Kalman filter.
    Ukf(Ukf<Cvlc, MerweScaled>),
    /// The linear Kalman filter.
    Linear(KalmanFilter<Cvlc>),
}

impl Filter for CvFilter {
    fn estimate(&self) -> &StateAndCovariance {
        match self {
            CvFilter::Ukf(f) => f.estimate(),
            CvFilter::Linear(f) => f.estimate(),
        }
    }

    fn time_s(&self) -> f64 {
        match self {
            CvFilter::Ukf(f) => f.time_s(),
            CvFilter::Linear(f) => f.time_s(),
        }
    }

    fn gate(&self) -> Option<&Gate> {
        match self {
            CvFilter::Ukf(f) => f.gate(),
            CvFilter::Linear(f) => f.gate(),
        }
    }

    fn set_gate(&mut self, gate: Option<Gate>) {
        match self {
            CvFilter::Ukf(f) => f.set_gate(gate),
            CvFilter::Linear(f) => f.set_gate(gate),
        }
    }

    fn predict_to(&mut self, time_s: f64) -> Result<()> {
        match self {
            CvFilter::Ukf(f) => f.predict_to(time_s),
            CvFilter::Linear(f) => f.predict_to(time_s),
        }
    }

    fn update<const M: usize, O: ObservationModel<M>>(
        &mut self,
        model: &O,
        z: &SVector<f64, M>,
    ) -> Result<Innovation<M>> {
        match self {
            CvFilter::Ukf(f) => f.update(model, z),
            CvFilter::Linear(f) => f.update(model, z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn innovation_statistics_match_the_gaussian_density() {
        let S = Matrix2::new(4.0, 1.0, 1.0, 2.0);
        let z = Vector2::new(3.0, -1.0);
        let z_hat = Vector2::new(1.0, 0.5);
        let (inn, _) = innovate(&z, &z_hat, &S, None).unwrap();
        // By hand: y = (2, −1.5); det S = 7; S⁻¹ = [[2, −1], [−1, 4]] / 7;
        // yᵀS⁻¹y = (2·2² + 2·(−1)·2·(−1.5) + 4·1.5²) / 7 = (8 + 6 + 9) / 7 = 23/7.
        assert_relative_eq!(inn.nis, 23.0 / 7.0, max_relative = 1e-14);
        let ll = -0.5 * (23.0 / 7.0 + 7f64.ln() + 2.0 * (2.0 * std::f64::consts::PI).ln());
        assert_relative_eq!(inn.log_likelihood, ll, max_relative = 1e-14);
        assert!(inn.accepted);
        assert_eq!(inn.residual, Vector2::new(2.0, -1.5));
    }

    #[test]
    fn the_gate_threshold_is_the_chi2_quantile() {
        let g = Gate::new(0.99).unwrap();
        assert_relative_eq!(g.threshold(2).unwrap(), -2.0 * 0.01f64.ln(), max_relative = 1e-12);
        assert_relative_eq!(g.threshold(4).unwrap(), 13.276_704, max_relative = 1e-6);
        assert!(Gate::new(1.0).is_err());
        assert!(Gate::new(-0.1).is_err());
        // NIS 23/7 ≈ 3.29 passes a 99% gate (9.21), fails a 50% one (1.386).
        let (S, z, zh) = (Matrix2::new(4.0, 1.0, 1.0, 2.0), Vector2::new(3.0, -1.0), Vector2::new(1.0, 0.5));
        assert!(innovate(&z, &zh, &S, Some(&g)).unwrap().0.accepted);
        assert!(!innovate(&z, &zh, &S, Some(&Gate::new(0.5).unwrap())).unwrap().0.accepted);
    }

    #[test]
    fn time_cannot_go_backwards() {
        assert_eq!(
            step_length(1.0, 0.5),
            Err(Error::Model(cv2x_rss_model::Error::TimeReversed { previous_s: 1.0, time_s: 0.5 }))
        );
        assert_eq!(step_length(1.0, f64::NAN), Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "time_s" })));
        assert_eq!(step_length(1.0, 1.0), Ok(0.0));
    }
}
