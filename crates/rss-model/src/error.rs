//! The error type of `rss-model`.

use crate::types::RsuId;

/// Everything that can go wrong when building or using the shared model types.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A model parameter is outside its admissible range (negative σ, zero d0, …).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's name as it appears in the API or a configuration file.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why the value is rejected.
        reason: &'static str,
    },
    /// A value that must be finite (an RSSI, a coordinate) is NaN or infinite.
    #[error("non-finite value for `{name}`")]
    NonFinite {
        /// What was non-finite.
        name: &'static str,
    },
    /// A snapshot names an RSU the deployment does not know.
    #[error("unknown RSU {0}")]
    UnknownRsu(RsuId),
    /// A MAC address could not be parsed.
    #[error("invalid MAC address `{0}`: expected six hex octets separated by ':' or '-'")]
    InvalidMac(String),
    /// A computation needs more readings than it got.
    #[error("need at least {needed} readings, got {got}")]
    TooFewReadings {
        /// The minimum number of readings.
        needed: usize,
        /// The number supplied.
        got: usize,
    },
    /// A Fisher information matrix is singular (e.g. collinear RSUs seen from their line).
    #[error("singular Fisher information: the geometry does not determine the position")]
    SingularInformation,
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
