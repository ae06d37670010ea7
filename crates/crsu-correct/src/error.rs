//! The error type of `crsu-correct`.
//!
//! Bad *data* (non-finite RSSI, beacons naming unknown RSUs, coincident RSUs, an RSU
//! with no usable anchor) is never an error: it is counted in
//! [`BeaconCounts`](crate::BeaconCounts) or flagged on the RSU's entry, so one broken
//! record cannot stop the calibration of a whole deployment. Errors are reserved for
//! a configuration that makes no sense and for applying a calibration to a deployment
//! it does not fit.

use cv2x_rss_model::RsuId;

/// Everything that can go wrong when calibrating or applying a calibration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// [`Calibration::apply`](crate::Calibration::apply) was given a deployment that
    /// lacks an RSU the calibration has an estimate for. Nothing was changed.
    #[error("the deployment has no RSU {0}, which the calibration has an estimate for")]
    UnknownRsu(RsuId),
    /// A [`CalibrationConfig`](crate::CalibrationConfig) field is outside its
    /// admissible range or contradicts another ([`cv2x_rss_model::Error::InvalidParameter`]
    /// naming the field, the shared vocabulary of the workspace); or building a per-RSU
    /// path-loss model failed (an estimate that `rss-model` rejects; cannot happen for
    /// values this crate produces, kept for safety).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
