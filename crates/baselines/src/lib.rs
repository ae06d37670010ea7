//! The comparison methods of the CV2X-LOCA paper's Table III, each behind the shared
//! [`cv2x_rss_model::PositionEstimator`] or [`cv2x_rss_model::Tracker`] trait, and a registry that
//! builds any of them by its Table III name.
//!
//! # Brief overview
//! Per-snapshot estimators ([`cv2x_rss_model::PositionEstimator`]), ranges from Eq. 19 with
//! each observation's own path-loss model:
//! - [`MlTrue`] — **an oracle**: Levenberg–Marquardt on the ML cost of Eq. 2 started at
//!   the true position, which it is given ([`GroundTruth`]); its estimates carry
//!   [`cv2x_rss_model::EstimateFlags::ORACLE`];
//! - [`LsTs`] (Taylor-series / Gauss–Newton LS with an Armijo line search: a descent
//!   method whose fix never costs more than its start), [`Lls`] (linearised LS), [`Wlls`]
//!   (weighted LLS), [`Wcl`] (weighted centroid), [`WclTs`] (WCL-started Taylor LS);
//! - [`SdpLsre`] (SDP relaxation of the relative range error, solved as a second-order
//!   cone program by Clarabel).
//!
//! Trackers ([`cv2x_rss_model::Tracker`]):
//! - [`LsEkf`] — an EKF on the raw RSS vector with the constant-velocity model, with a χ²
//!   innovation gate that restarts a lost track from a fresh LS fix ([`InnovationGate`]);
//! - [`SdpMlKf`] — the ℓ2 SDP of `sdp-coarse` then a linear Kalman filter;
//! - [`GrnnUkf`], [`CfLsUkf`] — calibrated signal–distance models ([`Grnn`] kernel
//!   regression, [`CurveFit`] of (P0, γ)) learned from [`RangeCalibration`] pairs
//!   ([`CalibrationPair`] is `rss_model`'s, the type the simulator produces), then LLS/LS,
//!   then the UKF of `ukf-track`.
//!
//! Every method has a validated `…Config` with documented defaults; iterative methods
//! stop on a documented tolerance or cap and flag
//! [`NOT_CONVERGED`](cv2x_rss_model::EstimateFlags::NOT_CONVERGED) rather than return the last
//! iterate silently. Degenerate input (fewer than three readings, non-finite values,
//! collinear or coincident RSUs, implausible RSSI) is a typed [`Error`], never a panic or
//! a NaN position.
//!
//! The registry: [`baselines`] lists the comparison methods by their
//! [`MethodId`](cv2x_rss_model::MethodId) (whose [`info`](cv2x_rss_model::MethodId::info)
//! gives the Table III name, one-line description, reference and what it needs);
//! [`build`] constructs one as a [`BoxedTracker`] (per-snapshot estimators wrapped in [`cv2x_rss_model::PerSnapshot`]),
//! given the [`MethodInputs`] it needs (the truth for ML-True, calibration pairs for
//! GRNN-UKF and CF-LS-UKF).
//!
//! Which methods are consistent (recover the truth from noise-free readings) and which
//! are not (WCL is biased toward the RSUs; the calibrated methods only where the
//! environment matches the calibration) is said in each type's documentation and in
//! `docs/methods.md`.
//!
//! # Example
//! Every registry method on one epoch of a vehicle at (30, 5) that hears three RSUs:
//! ```
//! use std::sync::Arc;
//! use cv2x_baselines::{CalibrationPair, GroundTruth, MethodInputs, RangeCalibration, baselines, build};
//! use cv2x_rss_model::{Epoch, LogDistance, VehicleId, MethodId, Observation, Position, RsuId};
//!
//! let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
//! let (vehicle, truth) = (VehicleId::simulated(1), Position::new(30.0, 5.0));
//! let observations = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)]
//!     .iter()
//!     .enumerate()
//!     .map(|(i, &(x, y))| {
//!         let rsu_position = Position::new(x, y);
//!         let rssi_dbm = model.mean_rssi_dbm(nalgebra::distance(&truth, &rsu_position));
//!         Observation { rsu: RsuId::from(i as u32), rsu_position, rssi_dbm, path_loss: model }
//!     })
//!     .collect();
//! let epoch = Epoch { vehicle, time_s: 0.0, observations };
//!
//! // ML-True needs the truth; GRNN-UKF and CF-LS-UKF need calibration pairs.
//! let pairs = (1..=200).map(|k| {
//!     let d = f64::from(k);
//!     CalibrationPair { rssi_dbm: model.mean_rssi_dbm(d), distance_m: d }
//! });
//! let inputs = MethodInputs {
//!     truth: Some(Arc::new(GroundTruth::from_samples([(vehicle, 0.0, truth)], 1e-3)?)),
//!     calibration: Some(Arc::new(RangeCalibration::new(pairs.collect())?)),
//! };
//! for method in baselines() {
//!     let mut tracker = build(method, &inputs)?;
//!     let fix = tracker.step(&epoch)?;
//!     let error = nalgebra::distance(&fix.position, &truth);
//!     // Noise-free readings: all but the biased WCL land on the truth (GRNN within
//!     // its kernel smoothing).
//!     assert!(method == MethodId::Wcl || error < 0.5, "{method}: {error}");
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

/// Implements [`cv2x_rss_model::Tracker`] for a method type whose `inner` field is a
/// [`cv2x_ukf_track::Filtered`] tracker and which has an `ID` constant: the tracked methods
/// (GRNN-UKF, CF-LS-UKF, SDP-ML-KF) are their front end filtered by `ukf-track`, so
/// their tracker impls are this one delegation.
macro_rules! tracker_via_filtered {
    ($method:ty) => {
        impl cv2x_rss_model::Tracker for $method {
            type Error = crate::error::Error;

            fn method(&self) -> cv2x_rss_model::MethodId {
                Self::ID
            }

            fn step(&mut self, epoch: &cv2x_rss_model::Epoch) -> crate::error::Result<cv2x_rss_model::Estimate> {
                Ok(self.inner.step(epoch)?)
            }

            fn reset(&mut self) {
                self.inner.reset();
            }

            fn last_coarse(&self) -> Option<&cv2x_rss_model::Estimate> {
                cv2x_rss_model::Tracker::last_coarse(&self.inner)
            }
        }
    };
}

mod calibration;
mod cf_ls_ukf;
mod error;
mod geometry;
mod grnn_ukf;
mod lls;
mod ls_ekf;
mod ls_ts;
mod ml_true;
mod registry;
mod sdp_lsre;
mod sdp_ml_kf;
#[cfg(test)]
mod test_support;
mod wcl;
mod wcl_ts;
mod wlls;

pub use calibration::{CalibrationPair, RangeCalibration};
pub use cf_ls_ukf::{CfLs, CfLsUkf, CfLsUkfConfig, CurveFit};
pub use error::{Error, Result};
pub use geometry::{COLLINEARITY_TOL, ReferenceRsu};
pub use grnn_ukf::{BIN_FRACTION, Grnn, GrnnConfig, GrnnLls, GrnnUkf, GrnnUkfConfig};
pub use lls::{Lls, LlsConfig};
pub use ls_ekf::{InnovationGate, LsEkf, LsEkfConfig};
pub use ls_ts::{LsTs, LsTsConfig, TaylorStart};
pub use ml_true::{GroundTruth, MlTrue, MlTrueConfig};
pub use registry::{BoxedTracker, MethodInputs, baselines, build};
pub use sdp_lsre::{SdpLsre, SdpLsreConfig};
pub use sdp_ml_kf::{SdpMlKf, SdpMlKfConfig};
pub use wcl::{Wcl, WclConfig};
pub use wcl_ts::{WclTs, WclTsConfig};
pub use wlls::{Wlls, WllsConfig};

/// The README's code blocks, compiled as doc tests so that the README stays correct.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
