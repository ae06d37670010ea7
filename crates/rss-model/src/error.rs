//! The error type of `rss-model`, and the shared vocabulary of parameter errors.
//!
//! Every crate of the workspace reports a rejected setting or a non-finite number with
//! this crate's [`Error::InvalidParameter`] and [`Error::NonFinite`], built by the
//! checks of [`param`](crate::param) and wrapped with `#[from]` in the crate's own
//! error type, so that "invalid parameter" means one thing and prints one way
//! everywhere.

use std::borrow::Cow;

use crate::types::RsuId;

/// Everything that can go wrong when building or using the shared model types.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its admissible range (negative σ, zero d0, …).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's name as it appears in the API or a configuration file.
        name: &'static str,
        /// The offending value, printed readably (`1e308`, not 309 digits).
        value: String,
        /// Why the value is rejected, or the accepted range.
        reason: Cow<'static, str>,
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
    #[error(
        "invalid MAC address `{0}`: expected six hex octets separated by ':', '-' or '.', three groups of four hex digits separated by '.', or twelve hex digits"
    )]
    InvalidMac(String),
    /// An RSU or vehicle id breaks the id rules ([`crate::ids`]).
    #[error(
        "invalid {what} id `{text}`: expected 1 to 31 printable ASCII characters other than space, ',', '\"' and ';'"
    )]
    InvalidId {
        /// `RSU` or `vehicle`.
        what: &'static str,
        /// The text given.
        text: String,
    },
    /// A method name is not one of [`MethodId::ALL`](crate::MethodId::ALL).
    #[error("unknown method `{name}`; known: {known}")]
    UnknownMethod {
        /// The name given.
        name: String,
        /// The accepted names, comma-separated.
        known: String,
    },
    /// A tracker was given an epoch earlier than the one before.
    #[error("time went backwards: epoch at {time_s} s after one at {previous_s} s")]
    TimeReversed {
        /// The previous epoch's time (s).
        previous_s: f64,
        /// The offending epoch's time (s).
        time_s: f64,
    },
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

impl Error {
    /// [`Error::InvalidParameter`] for a numeric value.
    pub fn invalid(name: &'static str, value: f64, reason: impl Into<Cow<'static, str>>) -> Self {
        Error::InvalidParameter { name, value: readable(value), reason: reason.into() }
    }

    /// [`Error::InvalidParameter`] for a value already written as text (a name, a count).
    pub fn invalid_text(name: &'static str, value: impl Into<String>, reason: impl Into<Cow<'static, str>>) -> Self {
        Error::InvalidParameter { name, value: value.into(), reason: reason.into() }
    }
}

/// `v` as a person reads it: plain decimals between 10⁻⁴ and 10¹⁵, scientific notation
/// outside (`1e308`, `1e-300`), `NaN`/`inf` as such.
pub fn readable(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) { format!("{v}") } else { format!("{v:e}") }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_and_tiny_values_print_in_scientific_notation() {
        assert_eq!(readable(1e308), "1e308");
        assert_eq!(readable(1e-300), "1e-300");
        assert_eq!(readable(-2.5), "-2.5");
        assert_eq!(readable(0.0), "0");
        assert_eq!(readable(f64::NAN), "NaN");
        let e = Error::invalid("p0_dbm", 1e308, "must be within [-200, 100] dBm");
        assert_eq!(e.to_string(), "invalid parameter `p0_dbm` = 1e308: must be within [-200, 100] dBm");
    }
}
