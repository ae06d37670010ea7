//! The error type of `ukf-track`.

/// Everything that can go wrong when configuring or running a filter.
///
/// A failed or missing coarse fix is *not* an error: the tracker predicts through it and
/// flags the estimate [`PREDICT_ONLY`](cv2x_rss_model::EstimateFlags::PREDICT_ONLY).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its admissible range (α ≤ 0, a negative standard
    /// deviation, a gate probability outside (0, 1), …).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's name as it appears in the API.
        name: &'static str,
        /// The offending value (for a matrix: the offending entry or eigen-quantity).
        value: f64,
        /// Why the value is rejected.
        reason: &'static str,
    },
    /// A value that must be finite (a time stamp, a measurement, a noise matrix, or the
    /// state after a step) is NaN or infinite. A step that would produce a non-finite
    /// state is refused and leaves the filter as it was.
    #[error("non-finite value for `{name}`")]
    NonFinite {
        /// What was non-finite.
        name: &'static str,
    },
    /// A matrix that must be symmetric positive definite is not, even after the
    /// documented jitter fallback (see [`crate::linalg::robust_cholesky`]).
    #[error("`{name}` is not positive definite (after jitter up to {max_jitter:e})")]
    NotPositiveDefinite {
        /// Which matrix (`"P"`, `"S"`, `"R"`, `"P0"`).
        name: &'static str,
        /// The largest diagonal jitter tried (0 where no jitter is allowed).
        max_jitter: f64,
    },
    /// A step was asked for an instant before the filter's current time.
    #[error("time went backwards: {current_s} s after {previous_s} s")]
    TimeWentBackwards {
        /// The filter's (or tracker's) current time (s).
        previous_s: f64,
        /// The requested time (s).
        current_s: f64,
    },
    /// A tracker has no position to report yet: no epoch so far produced a coarse fix to
    /// initialise the filter from (the reason is in
    /// [`Filtered::coarse_outcome`](crate::Filtered::coarse_outcome)).
    #[error("no fix yet to initialise the track at {time_s} s")]
    NoFixYet {
        /// The epoch's instant (s).
        time_s: f64,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(Error::NonFinite { name }) }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    finite(name, value)?;
    if value > 0.0 { Ok(value) } else { Err(Error::InvalidParameter { name, value, reason: "must be positive" }) }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    finite(name, value)?;
    if value >= 0.0 { Ok(value) } else { Err(Error::InvalidParameter { name, value, reason: "must not be negative" }) }
}
