//! SDP-ML-KF: the ℓ2 SDP relaxation of the ML estimator, then a linear Kalman filter with
//! the constant-velocity model over its fixes (Zhang et al. 2021).

use cv2x_rss_model::MethodId;

use cv2x_sdp_coarse::{Penalty, SdpConfig, SdpEstimator};
use cv2x_ukf_track::{Filtered, TrackerConfig};

use crate::error::Result;

/// Configuration of [`SdpMlKf`].
#[derive(Debug, Clone, PartialEq)]
pub struct SdpMlKfConfig {
    /// The coarse SDP (default: `sdp_coarse`'s defaults with the ℓ2 penalty, the one the
    /// CV2X-LOCA authors' released code minimizes).
    pub sdp: SdpConfig,
    /// The filter over the fixes (default [`TrackerConfig::linear_cv`]: the linear Kalman
    /// filter with the same CV model and noise as CV2X-LOCA's tuned UKF preset, so the two
    /// differ only in the coarse stage's γ and in the filter).
    pub tracker: TrackerConfig,
}

impl Default for SdpMlKfConfig {
    fn default() -> Self {
        SdpMlKfConfig {
            sdp: SdpConfig { method: SdpMlKf::COARSE_ID, ..SdpConfig::with_penalty(Penalty::L2) },
            tracker: TrackerConfig::linear_cv(),
        }
    }
}

/// SDP + linear Kalman filter (Table III "SDP-ML-KF"); a [`Tracker`](cv2x_rss_model::Tracker).
///
/// 1. The convex relaxation of §III-C (Eq. 9–15, `cv2x_sdp_coarse::SdpEstimator`) with
///    $f(\mu) = \|\mu\|_2$:
///    minimize ‖μ‖₂ s.t. $s_i = \operatorname{tr}X - 2\phi_i^T\theta + \|\phi_i\|^2 \le \beta_i^2\mu_i$,
///    $s_i\mu_i \ge \beta_i^2$, $[[X,\theta],[\theta^T,1]] \succeq 0$, with
///    $\beta_i^2$ from Eq. 8 and each observation's own path-loss model — the nominal γ
///    when, as in Table III, the harness gives this method the nominal deployment (no
///    C-RSU correction);
/// 2. a linear Kalman filter with the CV model $x \leftarrow x + v_x\Delta t$,
///    $y \leftarrow y + v_y\Delta t$ (Eq. 23–24) over the fixes (`cv2x_ukf_track::Filtered`);
///    failed fixes and epochs with fewer than 3 readings are predict-only steps.
///
/// Consistent: noise-free readings make the SDP exact, and a stationary or
/// constant-velocity truth is then tracked without error after the transient.
///
/// # Units
/// Metres, seconds, dBm.
///
/// # Errors
/// Construction: [`Error::Track`](crate::Error::Track) for an invalid tracker configuration, [`Error::Coarse`](crate::Error::Coarse)
/// for an invalid SDP configuration. Steps: [`Error::Track`](crate::Error::Track) for time going backwards,
/// non-finite time, or no fix yet (the SDP's own failure is in the inner tracker's
/// `coarse_outcome`).
///
/// # Reference
/// Y. Zhang, X. Gong, K. Liu, S. Zhang, "Localization and tracking of an indoor
/// autonomous vehicle based on the phase difference of passive UHF RFID signals",
/// Sensors 21(9), 3286, 2021 — the paper's `[zhang2021localization]`; the SDP of the
/// paper's §III-C with the ℓ2 penalty.
///
/// # Examples
/// ```
/// use cv2x_baselines::{SdpMlKf, SdpMlKfConfig};
/// use cv2x_rss_model::Tracker;
/// assert_eq!(SdpMlKf::new(SdpMlKfConfig::default())?.method(), cv2x_rss_model::MethodId::SdpMlKf);
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug)]
pub struct SdpMlKf {
    inner: Filtered<SdpEstimator>,
}

impl SdpMlKf {
    /// The Table III name.
    pub const ID: MethodId = MethodId::SdpMlKf;

    /// The name of its coarse (per-snapshot) fixes.
    pub const COARSE_ID: MethodId = MethodId::SdpMl;

    /// An SDP-ML-KF tracker with no track yet.
    ///
    /// # Errors
    /// [`Error::Coarse`](crate::Error::Coarse) for an invalid SDP configuration, [`Error::Track`](crate::Error::Track) for an invalid
    /// tracker configuration.
    pub fn new(config: SdpMlKfConfig) -> Result<Self> {
        let sdp = SdpEstimator::new(config.sdp)?;
        Ok(SdpMlKf { inner: Filtered::new(sdp, config.tracker, Self::ID)? })
    }

    /// The filtering tracker (its `coarse_outcome` holds the SDP fix of the last step).
    pub fn filtered(&self) -> &Filtered<SdpEstimator> {
        &self.inner
    }
}

tracker_via_filtered!(SdpMlKf);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::noise_free_epoch;
    use cv2x_rss_model::{EstimateFlags, Position, Tracker};

    #[test]
    fn noise_free_constant_velocity_track_is_recovered() {
        let mut t = SdpMlKf::new(SdpMlKfConfig::default()).unwrap();
        let rsus = [(0.0, -1.0), (60.0, -1.0), (120.0, -1.0), (30.0, 15.0), (90.0, 15.0)];
        let mut last = None;
        for k in 0..100 {
            let time = 0.1 * f64::from(k);
            let truth = Position::new(20.0 + 7.0 * time, 5.25);
            let mut e = noise_free_epoch(&rsus, truth, 3.0);
            e.time_s = time;
            let est = t.step(&e).unwrap();
            assert_eq!(k == 0, est.flags.contains(EstimateFlags::INITIALISED));
            last = Some((est, truth));
        }
        let (est, truth) = last.unwrap();
        assert!(nalgebra::distance(&est.position, &truth) < 0.05, "{} vs {truth}", est.position);
        assert!(t.filtered().coarse_outcome().fix().is_some());
    }
}
