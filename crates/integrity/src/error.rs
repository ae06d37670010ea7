//! The crate's one error type.

use cv2x_rss_model::RsuId;

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value out of its range: [`cv2x_rss_model::Error::InvalidParameter`]
    /// (or `NonFinite`) naming the parameter, the workspace's shared vocabulary
    /// ([`cv2x_rss_model::param`]).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
    /// Fewer readings than the operation needs (3 for a fix and its residual test).
    #[error("{found} readings, {needed} needed")]
    TooFewReadings {
        /// Readings given.
        found: usize,
        /// Readings needed.
        needed: usize,
    },
    /// A non-finite number in the input (an RSSI, a position, a residual or a time).
    #[error("non-finite {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// The fix's information matrix is singular (collinear or coincident RSUs): no
    /// covariance, so no test and no protection level.
    #[error("singular geometry: the readings do not determine the position")]
    SingularGeometry,
    /// A monitor sample older than the last one of the same RSU.
    #[error("sample of RSU {rsu:?} at {time_s} s is older than the last one at {last_s} s")]
    TimeOrder {
        /// The RSU.
        rsu: RsuId,
        /// The sample's time (s).
        time_s: f64,
        /// The last time seen for this RSU (s).
        last_s: f64,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// `p` if it is a probability strictly between 0 and 1.
pub(crate) fn probability(name: &'static str, p: f64) -> Result<f64> {
    Ok(cv2x_rss_model::param::open_probability(name, p)?)
}
