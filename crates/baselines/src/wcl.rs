//! WCL: weighted centroid localization (Chen et al. 2016).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, Position, PositionEstimator};

use crate::error::{Result, non_negative};
use crate::geometry::Ranging;

/// Configuration of [`Wcl`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WclConfig {
    /// The weight exponent g in wᵢ = d̂ᵢ^(−g) (default 1; 0 gives the plain centroid).
    pub exponent: f64,
}

impl Default for WclConfig {
    fn default() -> Self {
        WclConfig { exponent: 1.0 }
    }
}

/// Weighted centroid localization (Table III "WCL").
///
/// $$\hat\theta = \frac{\sum_i w_i\phi_i}{\sum_i w_i},\qquad w_i = \hat d_i^{-g},$$
///
/// with d̂ᵢ from Eq. 19 and g = [`WclConfig::exponent`].
///
/// **Not consistent**: the estimate is a convex combination of the RSU positions, so it
/// always lies in their convex hull and is biased toward their centroid even without
/// noise (a vehicle outside the hull is never located correctly). Its tests check that
/// bias against a hand-computed value instead of noise-free recovery. It needs no
/// geometry condition: collinear or coincident RSUs still give a (biased) position.
///
/// # Units
/// Metres and dBm.
///
/// # Errors
/// [`Error::Model`](crate::Error::Model) for fewer than 3 readings or a non-finite value;
/// [`Error::InvalidRange`](crate::Error::InvalidRange) for an implausible RSSI.
///
/// # Reference
/// C.-H. Chen, C.-A. Lee, C.-C. Lo, "Vehicle localization and velocity estimation based
/// on mobile phone sensing", IEEE Access 4, 803–817, 2016 — the paper's
/// `[chen2016vehicle]`; ranges from Eq. 19.
///
/// # Examples
/// ```
/// use cv2x_baselines::{Wcl, WclConfig};
/// let wcl = Wcl::new(WclConfig { exponent: 2.0 })?;
/// assert!(Wcl::new(WclConfig { exponent: f64::NAN }).is_err());
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct Wcl {
    config: WclConfig,
}

impl Wcl {
    /// The Table III name.
    pub const ID: MethodId = MethodId::Wcl;

    /// A WCL estimator.
    ///
    /// # Errors
    /// [`Error::Model`](crate::Error::Model) (an invalid parameter) (`exponent`) unless the
    /// exponent is finite and ≥ 0.
    pub fn new(config: WclConfig) -> Result<Self> {
        non_negative("exponent", config.exponent)?;
        Ok(Wcl { config })
    }

    /// The configuration.
    pub fn config(&self) -> &WclConfig {
        &self.config
    }

    /// The weighted centroid of already-computed ranges.
    pub(crate) fn centroid(&self, ranging: &Ranging) -> Position {
        // Weights are taken relative to the smallest range so that d̂^(−g) cannot
        // underflow to 0/0 for very large ranges or exponents.
        let d_min = ranging.ranges.iter().copied().fold(f64::INFINITY, f64::min);
        let mut sum = nalgebra::Vector2::zeros();
        let mut wsum = 0.0;
        for (p, d) in ranging.points.iter().zip(&ranging.ranges) {
            let w = (d_min / d).powf(self.config.exponent);
            sum += w * p.coords;
            wsum += w;
        }
        // wsum ≥ 1 (the nearest RSU has weight 1), so the division is safe.
        Position::from(sum / wsum)
    }
}

impl PositionEstimator for Wcl {
    type Error = crate::Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        Ok(Estimate::fix(epoch.time_s, self.centroid(&ranging), Self::ID))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::noise_free_epoch;
    use approx::assert_relative_eq;

    #[test]
    fn noise_free_bias_matches_the_hand_computed_centroid() {
        // RSUs (0,0), (60,0), (30,80); vehicle (30,40): ranges 50, 50, 40.
        // x = 30 by symmetry; y = (80/40) / (1/50 + 1/50 + 1/40) = 2 / 0.065 = 400/13.
        let epoch = noise_free_epoch(&[(0.0, 0.0), (60.0, 0.0), (30.0, 80.0)], Position::new(30.0, 40.0), 3.0);
        let fix = Wcl::default().estimate(&epoch).unwrap();
        assert_relative_eq!(fix.position.x, 30.0, epsilon = 1e-9);
        assert_relative_eq!(fix.position.y, 400.0 / 13.0, epsilon = 1e-9);
        // The bias: 40 − 400/13 = 120/13 ≈ 9.23 m toward the centroid (30, 26.7).
        assert_relative_eq!(40.0 - fix.position.y, 120.0 / 13.0, epsilon = 1e-9);
    }

    #[test]
    fn exponent_zero_is_the_plain_centroid_and_two_squares_the_weights() {
        let epoch = noise_free_epoch(&[(0.0, 0.0), (60.0, 0.0), (30.0, 80.0)], Position::new(30.0, 40.0), 3.0);
        let plain = Wcl::new(WclConfig { exponent: 0.0 }).unwrap().estimate(&epoch).unwrap();
        assert_relative_eq!(plain.position.y, 80.0 / 3.0, epsilon = 1e-9);
        // g = 2: y = 80/1600 / (2/2500 + 1/1600) = 0.05 / 0.001425.
        let sq = Wcl::new(WclConfig { exponent: 2.0 }).unwrap().estimate(&epoch).unwrap();
        assert_relative_eq!(sq.position.y, 0.05 / 0.001425, epsilon = 1e-9);
    }

    #[test]
    fn collinear_rsus_still_give_a_point_on_their_line() {
        let epoch = noise_free_epoch(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0)], Position::new(20.0, 7.0), 3.0);
        let fix = Wcl::default().estimate(&epoch).unwrap();
        assert_relative_eq!(fix.position.y, 0.0, epsilon = 1e-12);
        assert!(fix.position.x > 0.0 && fix.position.x < 60.0);
    }

    #[test]
    fn invalid_exponents_are_rejected_by_name() {
        for g in [-1.0, f64::INFINITY, f64::NAN] {
            assert!(matches!(
                Wcl::new(WclConfig { exponent: g }),
                Err(crate::Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "exponent", .. }))
            ));
        }
    }
}
