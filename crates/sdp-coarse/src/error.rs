//! The error type of `sdp-coarse`.
//!
//! Bad configuration values, too few readings and a non-finite query position are the
//! workspace's shared vocabulary, [`cv2x_rss_model::Error`] (wrapped as
//! [`Error::Model`]), built by the checks of [`cv2x_rss_model::param`]; what only this
//! crate can say (which reading is unusable, how the solver stopped) has its own variant.

use clarabel::solver::{SolverError, SolverStatus};

/// Everything that can go wrong when configuring the estimator or computing a fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A shared-model error: a configuration value outside its range
    /// ([`cv2x_rss_model::Error::InvalidParameter`] naming the [`SdpConfig`](crate::SdpConfig)
    /// field), fewer than three readings ([`cv2x_rss_model::Error::TooFewReadings`]), a
    /// non-finite query position ([`cv2x_rss_model::Error::NonFinite`], name `position`),
    /// or an invalid path-loss model handed to [`SdpEstimator::fix_from`](crate::SdpEstimator::fix_from).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
    /// A value of reading `index` (in epoch order) is NaN or infinite.
    #[error("reading {index}: non-finite `{name}`")]
    NonFiniteReading {
        /// What was non-finite (`rssi_dbm`, `rsu_position`).
        name: &'static str,
        /// The position of the reading in `Epoch::observations`.
        index: usize,
    },
    /// The squared-range estimate β² of Eq. 8 of reading `index` is not a positive
    /// finite number (over- or underflow of `10^((P0 − P)/(5γ))`, or a path-loss model
    /// with a non-finite or non-positive parameter).
    #[error("reading {index}: squared range β² = {value} m² (RSSI {rssi_dbm} dBm) is not positive and finite")]
    InvalidSquaredRange {
        /// The position of the reading in `Epoch::observations`.
        index: usize,
        /// The offending β² (m²).
        value: f64,
        /// The reading's RSSI (dBm).
        rssi_dbm: f64,
    },
    /// The requested formulation is not compiled in (the PSD-cone form needs the
    /// `psd-cone` cargo feature).
    #[error("formulation `{0}` is not available in this build (enable the `psd-cone` feature)")]
    Unavailable(&'static str),
    /// Clarabel rejected the problem data or settings (a bug in this crate if it ever
    /// happens: the problem is built to Clarabel's rules).
    #[error("Clarabel rejected the problem: {0}")]
    Solver(#[from] SolverError),
    /// The solver (dedicated or Clarabel) ran but did not reach `Solved` or
    /// `AlmostSolved` (iteration limit, numerical error, insufficient progress, …). The
    /// caller chooses the fallback.
    #[error("the solver stopped with status {0:?}")]
    NotSolved(SolverStatus),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
