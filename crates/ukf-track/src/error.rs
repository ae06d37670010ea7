//! The error type of `ukf-track`.

/// Everything that can go wrong when configuring or running a filter.
///
/// A failed or missing coarse fix is *not* an error: the tracker predicts through it and
/// flags the estimate [`PREDICT_ONLY`](cv2x_rss_model::EstimateFlags::PREDICT_ONLY).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The shared vocabulary of `rss-model`: a parameter outside its admissible range
    /// ([`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter): α ≤ 0, a negative
    /// standard deviation, a gate probability outside (0, 1), an asymmetric covariance, …,
    /// naming the parameter and printing the value readably); a value that must be finite
    /// (a time stamp, a measurement, a noise matrix, or the state after a step) that is
    /// NaN or infinite ([`NonFinite`](cv2x_rss_model::Error::NonFinite)); or a step asked
    /// for an instant before the filter's current time
    /// ([`TimeReversed`](cv2x_rss_model::Error::TimeReversed)). A step that fails leaves
    /// the filter as it was.
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
    /// A matrix that must be symmetric positive definite is not, even after the
    /// documented jitter fallback (see [`crate::linalg::robust_cholesky`]).
    #[error("`{name}` is not positive definite (after jitter up to {max_jitter:e})")]
    NotPositiveDefinite {
        /// Which matrix (`"P"`, `"S"`, `"R"`, `"P0"`).
        name: &'static str,
        /// The largest diagonal jitter tried (0 where no jitter is allowed).
        max_jitter: f64,
    },
    /// A tracker has no position to report yet: no epoch so far produced a coarse fix to
    /// initialise the filter from (the reason is in
    /// [`Filtered::coarse_outcome`](crate::Filtered::coarse_outcome)).
    ///
    /// Also after the track was dropped — a gap longer than
    /// [`TrackerConfig::max_gap_s`](crate::TrackerConfig::max_gap_s), or a covariance
    /// that stopped being positive definite — until a fix restarts it.
    #[error("no fix yet to initialise the track at {time_s} s")]
    NoFixYet {
        /// The epoch's instant (s).
        time_s: f64,
    },
    /// A predict-only step later than the prediction horizon after the last accepted fix
    /// ([`TrackerConfig::predict_horizon_s`](crate::TrackerConfig::predict_horizon_s)):
    /// the prediction is too old to report. The track is kept; the next accepted fix
    /// within the gap limit updates it.
    #[error("no fix for {since_fix_s} s at {time_s} s, beyond the prediction horizon of {horizon_s} s")]
    PredictionHorizon {
        /// The epoch's instant (s).
        time_s: f64,
        /// Time since the last accepted fix (s).
        since_fix_s: f64,
        /// The horizon (s).
        horizon_s: f64,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// [`NonFinite`](cv2x_rss_model::Error::NonFinite) naming `name`.
pub(crate) fn non_finite(name: &'static str) -> Error {
    cv2x_rss_model::Error::NonFinite { name }.into()
}

/// [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) naming `name`.
pub(crate) fn invalid(name: &'static str, value: f64, reason: &'static str) -> Error {
    cv2x_rss_model::Error::invalid(name, value, reason).into()
}

/// [`TimeReversed`](cv2x_rss_model::Error::TimeReversed): `time_s` is before `previous_s`.
pub(crate) fn time_reversed(previous_s: f64, time_s: f64) -> Error {
    cv2x_rss_model::Error::TimeReversed { previous_s, time_s }.into()
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    Ok(cv2x_rss_model::param::finite(name, value)?)
}

/// Checks that `value` is finite (else `NonFinite`) and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    finite(name, value)?;
    Ok(cv2x_rss_model::param::positive(name, value)?)
}

/// Checks that `value` is finite (else `NonFinite`) and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    finite(name, value)?;
    Ok(cv2x_rss_model::param::non_negative(name, value)?)
}

/// Checks that `value` is > 0: a finite number or `+∞` (a limit that never applies).
pub(crate) fn positive_or_infinite(name: &'static str, value: f64) -> Result<f64> {
    if value > 0.0 { Ok(value) } else { Err(invalid(name, value, "must be a number > 0 (∞: no limit)")) }
}
