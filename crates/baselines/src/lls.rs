//! LLS: linearised least squares (Saeed et al. 2018).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{Epoch, Estimate, PositionEstimator};

use crate::error::Result;
use crate::geometry::{Frame, Ranging, ReferenceRsu, check_spread, linearised_ls};

/// Configuration of [`Lls`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LlsConfig {
    /// Which RSU's circle equation is subtracted from the others (default
    /// [`ReferenceRsu::Nearest`]).
    pub reference: ReferenceRsu,
}

/// Linearised least-squares trilateration (Table III "LLS").
///
/// Each range estimate d̂ᵢ (Eq. 19, with the observation's own path-loss model) gives a
/// circle ‖θ − φᵢ‖² = d̂ᵢ². Subtracting the circle of a reference RSU r removes the
/// quadratic term ‖θ‖² and leaves N − 1 linear equations
///
/// $$2(\phi_i-\phi_r)^T\theta = \|\phi_i\|^2-\|\phi_r\|^2-\hat d_i^2+\hat d_r^2,\qquad i\ne r,$$
///
/// solved by ordinary least squares (closed form, no iteration). With N = 3 the system is
/// square and the "least squares" is an exact solve.
///
/// Consistent: noise-free ranges from non-collinear RSUs give the true position.
///
/// # Units
/// RSU positions and the result in metres; RSSI in dBm.
///
/// # Errors
/// [`Error::Model`](crate::Error::Model) for fewer than 3 readings or a non-finite value;
/// [`Error::InvalidRange`](crate::Error::InvalidRange) for an implausible RSSI;
/// [`Error::DegenerateGeometry`](crate::Error::DegenerateGeometry) for collinear or
/// coincident RSUs (the system is rank-deficient).
///
/// # Reference
/// N. Saeed, W. Ahmad, D. M. S. Bhatti, "Localization of vehicular ad-hoc networks with
/// RSS based distance estimation", Proc. Int. Conf. Comput. Math. Eng. Technol. (iCoMET),
/// IEEE, 2018 — the paper's `[saeed2018localization]`; ranges from the paper's Eq. 19.
///
/// # Examples
/// ```
/// use cv2x_baselines::Lls;
/// use cv2x_rss_model::{Epoch, LogDistance, VehicleId, Observation, Position, PositionEstimator, RsuId};
///
/// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
/// let truth = Position::new(20.0, 5.0);
/// let observations = [(0.0, 0.0), (60.0, 0.0), (30.0, 16.0)]
///     .iter()
///     .enumerate()
///     .map(|(i, &(x, y))| {
///         let rsu_position = Position::new(x, y);
///         let rssi_dbm = model.mean_rssi_dbm(nalgebra::distance(&truth, &rsu_position));
///         Observation { rsu: RsuId::from(i as u32), rsu_position, rssi_dbm, path_loss: model }
///     })
///     .collect();
/// let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations };
/// let fix = Lls::default().estimate(&epoch)?;
/// assert!(nalgebra::distance(&fix.position, &truth) < 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct Lls {
    config: LlsConfig,
}

impl Lls {
    /// The Table III name.
    pub const ID: MethodId = MethodId::Lls;

    /// An LLS estimator. Every [`LlsConfig`] is valid.
    pub fn new(config: LlsConfig) -> Self {
        Lls { config }
    }

    /// The configuration.
    pub fn config(&self) -> &LlsConfig {
        &self.config
    }

    /// LLS on already-computed ranges (used by GRNN-UKF, whose ranges come from a
    /// regression instead of Eq. 19).
    pub(crate) fn solve(&self, method: MethodId, ranging: &Ranging) -> Result<cv2x_rss_model::Position> {
        check_spread(method, &ranging.points)?;
        let frame = Frame::fit(&ranging.points);
        let r = self.config.reference.index(ranging);
        let local = linearised_ls(method, ranging, &frame, r, None)?;
        Ok(frame.to_world(&local))
    }
}

impl PositionEstimator for Lls {
    type Error = crate::Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let ranging = Ranging::eq19(epoch)?;
        let position = self.solve(Self::ID, &ranging)?;
        Ok(Estimate::fix(epoch.time_s, position, Self::ID))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{epoch_at, noise_free_epoch};
    use approx::assert_relative_eq;
    use cv2x_rss_model::Position;

    #[test]
    fn noise_free_ranges_give_the_true_position_for_every_reference() {
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0), (90.0, 15.0)];
        let truth = Position::new(41.0, 6.5);
        let epoch = noise_free_epoch(&rsus, truth, 3.0);
        for reference in [ReferenceRsu::Nearest, ReferenceRsu::First, ReferenceRsu::Last] {
            let fix = Lls::new(LlsConfig { reference }).estimate(&epoch).unwrap();
            assert_relative_eq!(fix.position.x, truth.x, epsilon = 1e-8);
            assert_relative_eq!(fix.position.y, truth.y, epsilon = 1e-8);
            assert_eq!(fix.method, MethodId::Lls);
            assert!(fix.flags.is_empty());
        }
    }

    #[test]
    fn a_hand_worked_three_rsu_case() {
        // RSUs (0,0), (10,0), (0,10), ranges 5, √65, √45 (those of the point (3,4)).
        // Reference (0,0): rows 2·(10,0)·θ = 100 − 65 + 25 = 60 ⇒ x = 3;
        //                  2·(0,10)·θ = 100 − 45 + 25 = 80 ⇒ y = 4.
        let epoch = epoch_at(&[((0.0, 0.0), 5.0), ((10.0, 0.0), 65f64.sqrt()), ((0.0, 10.0), 45f64.sqrt())]);
        let fix = Lls::new(LlsConfig { reference: ReferenceRsu::First }).estimate(&epoch).unwrap();
        assert_relative_eq!(fix.position.x, 3.0, epsilon = 1e-9);
        assert_relative_eq!(fix.position.y, 4.0, epsilon = 1e-9);
    }

    #[test]
    fn utm_sized_coordinates_lose_no_accuracy() {
        let (x0, y0) = (612_345.0, 4_123_456.0);
        let rsus = [(x0, y0 - 1.0), (x0 + 60.0, y0 - 1.0), (x0 + 30.0, y0 + 15.0)];
        let truth = Position::new(x0 + 22.0, y0 + 4.0);
        let fix = Lls::default().estimate(&noise_free_epoch(&rsus, truth, 3.0)).unwrap();
        assert!(nalgebra::distance(&fix.position, &truth) < 1e-6);
    }
}
