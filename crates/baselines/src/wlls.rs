//! WLLS: weighted linearised least squares (Ma et al. 2019).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, PositionEstimator};

use crate::error::Result;
use crate::geometry::{Frame, Ranging, ReferenceRsu, check_spread, linearised_ls};

/// Configuration of [`Wlls`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WllsConfig {
    /// Which RSU's circle equation is subtracted from the others (default
    /// [`ReferenceRsu::Nearest`]).
    pub reference: ReferenceRsu,
}

/// Weighted linearised least squares (Table III "WLLS").
///
/// The equations of [`Lls`](crate::Lls),
/// $2(\phi_i-\phi_r)^T\theta = \|\phi_i\|^2-\|\phi_r\|^2-\hat d_i^2+\hat d_r^2$, each
/// weighted by the inverse variance of its error. Under log-normal shadowing
/// $\hat d_i = d_i e^{-s_i z_i}$ with $s_i = \sigma_i\ln 10/(10\gamma_i)$, so to first order
/// $\operatorname{Var}(\hat d_i^2) = 4 s_i^2 d_i^4$ — the variance grows as the fourth
/// power of the range (SPEC §7: weights ∝ d̂ᵢ⁻⁴). Row i's error is
/// $(\hat d_r^2 - d_r^2) - (\hat d_i^2 - d_i^2)$, so its weight is
///
/// $$w_i = \frac{1}{s_i^2\hat d_i^4 + s_r^2\hat d_r^4}$$
///
/// (common factors dropped; d̂ replaces the unknown d). If any reading has σ = 0 the
/// factors sᵢ² are dropped (wᵢ = 1/(d̂ᵢ⁴ + d̂_r⁴)), so noise-free input stays well defined.
/// The diagonal weighting ignores the correlation the shared reference term induces
/// between rows.
///
/// **At N = 3 WLLS equals LLS**: two equations in two unknowns are solved exactly and
/// weights cannot change the solution. The weighting matters from N = 4 on.
///
/// Consistent: noise-free ranges give the true position.
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// As [`Lls`](crate::Lls).
///
/// # Reference
/// S. Ma, F. Wen, X. Zhao, Z.-M. Wang, D. Yang, "An efficient V2X based vehicle
/// localization using single RSU and single receiver", IEEE Access 7, 46114–46121, 2019 —
/// the paper's `[ma2019efficient]`; ranges from Eq. 19.
///
/// # Examples
/// ```
/// use cv2x_baselines::{Wlls, WllsConfig};
/// use cv2x_rss_model::PositionEstimator;
/// let wlls = Wlls::new(WllsConfig::default());
/// assert_eq!(wlls.method(), cv2x_rss_model::MethodId::Wlls);
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct Wlls {
    config: WllsConfig,
}

impl Wlls {
    /// The Table III name.
    pub const ID: MethodId = MethodId::Wlls;

    /// A WLLS estimator. Every [`WllsConfig`] is valid.
    pub fn new(config: WllsConfig) -> Self {
        Wlls { config }
    }

    /// The configuration.
    pub fn config(&self) -> &WllsConfig {
        &self.config
    }
}

impl PositionEstimator for Wlls {
    type Error = crate::Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        check_spread(Self::ID, &ranging.points)?;
        let frame = Frame::fit(&ranging.points);
        let r = self.config.reference.index(&ranging);
        let s2: Vec<f64> = epoch
            .observations
            .iter()
            .map(|o| {
                let s = o.path_loss.log_range_sigma();
                s * s
            })
            .collect();
        let use_sigma = s2.iter().all(|s| *s > 0.0 && s.is_finite());
        // Variances in the local frame (ranges divided by the scale) keep the weights O(1).
        let var: Vec<f64> = ranging
            .ranges
            .iter()
            .zip(&s2)
            .map(|(d, s2)| {
                let d = d / frame.scale;
                (if use_sigma { *s2 } else { 1.0 }) * d.powi(4)
            })
            .collect();
        let weights: Vec<f64> = var.iter().map(|v| 1.0 / (v + var[r])).collect();
        let local = linearised_ls(Self::ID, &ranging, &frame, r, Some(&weights))?;
        Ok(Estimate::fix(epoch.time_s, frame.to_world(&local), Self::ID))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Lls;
    use crate::test_support::{noise_free_epoch, noisy_epoch, rng};
    use approx::assert_relative_eq;
    use cv2x_rss_model::{LogDistance, Position};

    #[test]
    fn noise_free_ranges_give_the_true_position() {
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0), (90.0, 15.0), (120.0, -1.0)];
        let truth = Position::new(57.0, 9.0);
        let fix = Wlls::default().estimate(&noise_free_epoch(&rsus, truth, 3.0)).unwrap();
        assert_relative_eq!(fix.position.x, truth.x, epsilon = 1e-8);
        assert_relative_eq!(fix.position.y, truth.y, epsilon = 1e-8);
    }

    #[test]
    fn with_three_rsus_it_coincides_with_lls() {
        // Two equations in two unknowns: the weights cannot matter (see the type docs).
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)];
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let mut rng = rng(11);
        for _ in 0..20 {
            let e = noisy_epoch(&rsus, Position::new(25.0, 5.0), &model, &mut rng);
            let (a, b) = (Wlls::default().estimate(&e).unwrap(), Lls::default().estimate(&e).unwrap());
            assert_relative_eq!(a.position.x, b.position.x, epsilon = 1e-7, max_relative = 1e-9);
            assert_relative_eq!(a.position.y, b.position.y, epsilon = 1e-7, max_relative = 1e-9);
        }
    }

    #[test]
    fn with_more_rsus_the_weights_change_the_fix() {
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0), (90.0, 15.0), (120.0, -1.0), (-30.0, 15.0)];
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let e = noisy_epoch(&rsus, Position::new(25.0, 5.0), &model, &mut rng(3));
        let (a, b) = (Wlls::default().estimate(&e).unwrap(), Lls::default().estimate(&e).unwrap());
        assert!(nalgebra::distance(&a.position, &b.position) > 1e-3);
    }
}
