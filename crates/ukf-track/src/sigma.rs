//! Sigma points, separate from the filter (filterpy's split): a [`SigmaPoints`] trait and
//! the scaled sigma points of Wan & van der Merwe, [`MerweScaled`].
//!
//! # Reference
//! E. A. Wan and R. van der Merwe, "The unscented Kalman filter for nonlinear
//! estimation", IEEE AS-SPCC 2000, Eq. 15; R. van der Merwe, PhD thesis, 2004, §3.2.

#![allow(non_snake_case)]

use crate::error::{Result, finite, invalid, positive};
use crate::linalg::robust_cholesky;
use crate::state::{State, StateCovariance};

/// The state dimension of the CVLC model.
const N: usize = 4;

/// A deterministic sampling of a Gaussian `N(m, P)` on the 4-D CVLC state.
///
/// Contract (checked by [`crate::Ukf::new`]): `mean_weights` and `covariance_weights`
/// have [`num_sigmas`](SigmaPoints::num_sigmas) entries, the mean weights sum to one, and
/// the weighted mean and covariance of the points are `m` and `P` exactly (in exact
/// arithmetic).
pub trait SigmaPoints {
    /// The number of points.
    fn num_sigmas(&self) -> usize;

    /// Writes the points for mean `m` and a square root `L` of the covariance
    /// (`L Lᵀ = P`, e.g. its Cholesky factor) into `out`, which has
    /// [`num_sigmas`](SigmaPoints::num_sigmas) entries. The filter computes `L` itself
    /// (with the jitter fallback of [`crate::linalg::robust_cholesky`]), so that the
    /// factorisation and its failure handling live in one place.
    fn points(&self, m: &State, L: &StateCovariance, out: &mut [State]);

    /// The weights of the points in the mean.
    fn mean_weights(&self) -> &[f64];

    /// The weights of the points in the covariance.
    fn covariance_weights(&self) -> &[f64];

    /// The points of `N(m, P)`, factoring `P` (convenience for callers outside a filter).
    ///
    /// # Errors
    /// `P` is not finite or not positive definite even with jitter.
    fn sigma_points(&self, m: &State, P: &StateCovariance) -> Result<Vec<State>> {
        let (c, _) = robust_cholesky("P", P)?;
        let mut out = vec![State::zeros(); self.num_sigmas()];
        self.points(m, &c.l(), &mut out);
        Ok(out)
    }
}

/// The scaled sigma points of Wan & van der Merwe: `2n + 1 = 9` points
/// `χ₀ = m`, `χᵢ = m + √(n+λ)·Lᵢ`, `χₙ₊ᵢ = m − √(n+λ)·Lᵢ` with `λ = α²(n+κ) − n`,
/// weights `W₀ᵐ = λ/(n+λ)`, `W₀ᶜ = W₀ᵐ + 1 − α² + β`, `Wᵢ = 1/(2(n+λ))`.
///
/// With `α = 1, β = 0` these are Julier's sigma points with parameter κ.
///
/// # Defaults
/// `α = 1, β = 2, κ = 0` ([`MerweScaled::default`]): β = 2 is optimal for a Gaussian
/// prior (Wan & van der Merwe). α = 1 rather than the often quoted 10⁻³ keeps
/// `W₀ᵐ = 0` and all other weights at 1/8: with α = 10⁻³ the weights are of order ±10⁶
/// and the unscented transform loses about six digits to cancellation, while the CVLC
/// model and the observations here are linear, so the spread of the points does not
/// change the estimate — only its rounding. The paper gives no values.
#[derive(Debug, Clone, PartialEq)]
pub struct MerweScaled {
    alpha: f64,
    beta: f64,
    kappa: f64,
    scale: f64,
    wm: [f64; 2 * N + 1],
    wc: [f64; 2 * N + 1],
}

impl MerweScaled {
    /// Scaled sigma points with spread `alpha` (α > 0), prior-knowledge parameter `beta`
    /// (β = 2 for Gaussians) and secondary scaling `kappa` (κ > −n = −4).
    ///
    /// # Errors
    /// [`NonFinite`](cv2x_rss_model::Error::NonFinite) or [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) naming `alpha`, `beta` or
    /// `kappa`.
    pub fn new(alpha: f64, beta: f64, kappa: f64) -> Result<Self> {
        positive("alpha", alpha)?;
        finite("beta", beta)?;
        finite("kappa", kappa)?;
        let n = N as f64;
        if n + kappa <= 0.0 {
            return Err(invalid("kappa", kappa, "n + κ must be positive (κ > −4)"));
        }
        let c = alpha * alpha * (n + kappa); // n + λ
        let lambda = c - n;
        let mut wm = [1.0 / (2.0 * c); 2 * N + 1];
        let mut wc = wm;
        wm[0] = lambda / c;
        wc[0] = lambda / c + 1.0 - alpha * alpha + beta;
        Ok(MerweScaled { alpha, beta, kappa, scale: c.sqrt(), wm, wc })
    }

    /// α.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// β.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// κ.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }
}

impl Default for MerweScaled {
    fn default() -> Self {
        MerweScaled::new(1.0, 2.0, 0.0).unwrap_or_else(|_| unreachable!("the default parameters are valid"))
    }
}

impl SigmaPoints for MerweScaled {
    fn num_sigmas(&self) -> usize {
        2 * N + 1
    }

    fn points(&self, m: &State, L: &StateCovariance, out: &mut [State]) {
        out[0] = *m;
        for i in 0..N {
            let d = L.column(i) * self.scale;
            out[1 + i] = m + d;
            out[1 + N + i] = m - d;
        }
    }

    fn mean_weights(&self) -> &[f64] {
        &self.wm
    }

    fn covariance_weights(&self) -> &[f64] {
        &self.wc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use approx::{assert_abs_diff_eq, assert_relative_eq};
    use proptest::prelude::*;

    #[test]
    fn default_weights_match_the_hand_values() {
        // α = 1, κ = 0: λ = 0, so W₀ᵐ = 0, W₀ᶜ = 0 + 1 − 1 + 2 = 2, Wᵢ = 1/8.
        let s = MerweScaled::default();
        assert_abs_diff_eq!(s.mean_weights()[0], 0.0);
        assert_abs_diff_eq!(s.covariance_weights()[0], 2.0);
        for &w in &s.mean_weights()[1..] {
            assert_abs_diff_eq!(w, 0.125);
        }
        // α = 0.5, β = 2, κ = 1: n+λ = 0.25·5 = 1.25, λ = −2.75.
        let s = MerweScaled::new(0.5, 2.0, 1.0).unwrap();
        assert_relative_eq!(s.mean_weights()[0], -2.2, epsilon = 1e-15);
        assert_relative_eq!(s.covariance_weights()[0], -2.2 + 1.0 - 0.25 + 2.0, epsilon = 1e-15);
        assert_relative_eq!(s.mean_weights()[3], 0.4, epsilon = 1e-15);
    }

    #[test]
    fn invalid_parameters_are_named() {
        assert!(matches!(
            MerweScaled::new(0.0, 2.0, 0.0),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "alpha", .. }))
        ));
        assert!(matches!(
            MerweScaled::new(1.0, 2.0, -4.0),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "kappa", .. }))
        ));
        assert_eq!(
            MerweScaled::new(1.0, f64::NAN, 0.0),
            Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "beta" }))
        );
    }

    fn spd() -> impl Strategy<Value = StateCovariance> {
        // A Aᵀ + 0.1 I is symmetric positive definite for any A.
        proptest::collection::vec(-3.0..3.0f64, 16).prop_map(|v| {
            let A = StateCovariance::from_vec(v);
            A * A.transpose() + StateCovariance::identity() * 0.1
        })
    }

    proptest! {
        #[test]
        fn points_reproduce_mean_and_covariance(
            m in proptest::collection::vec(-100.0..100.0f64, 4),
            P in spd(),
            alpha in 0.05..2.0f64,
            kappa in -3.0..3.0f64,
        ) {
            let s = MerweScaled::new(alpha, 2.0, kappa).unwrap();
            let m = State::from_vec(m);
            let pts = s.sigma_points(&m, &P).unwrap();
            prop_assert_eq!(pts.len(), 9);
            let sum_w: f64 = s.mean_weights().iter().sum();
            prop_assert!((sum_w - 1.0).abs() < 1e-9);
            let mean = pts.iter().zip(s.mean_weights()).fold(State::zeros(), |acc, (p, w)| acc + p * *w);
            // The covariance weights of a linear transform reproduce P (the β, α terms
            // multiply χ₀ − m = 0).
            let cov = pts.iter().zip(s.covariance_weights())
                .fold(StateCovariance::zeros(), |acc, (p, w)| acc + (p - m) * (p - m).transpose() * *w);
            let tol = 1e-9 / (alpha * alpha);
            prop_assert!((mean - m).amax() < tol * 100.0);
            prop_assert!((cov - P).amax() < 1e-9 * P.amax());
        }
    }
}
