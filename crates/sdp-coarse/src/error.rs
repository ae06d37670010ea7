//! The error type of `sdp-coarse`.

use clarabel::solver::{SolverError, SolverStatus};

/// Everything that can go wrong when configuring the estimator or computing a fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The epoch has fewer readings than a 2-D fix needs (three).
    #[error("need at least {needed} readings for a fix, got {got}")]
    TooFewReadings {
        /// The minimum number of readings.
        needed: usize,
        /// The number supplied.
        got: usize,
    },
    /// A value of reading `index` (in epoch order) is NaN or infinite.
    #[error("reading {index}: non-finite `{name}`")]
    NonFinite {
        /// What was non-finite (`rssi_dbm`, `rsu_position`, `position`).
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
    /// A configuration value is outside its admissible range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The field of [`SdpConfig`](crate::SdpConfig).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why the value is rejected.
        reason: &'static str,
    },
    /// The requested formulation is not compiled in (the PSD-cone form needs the
    /// `psd-cone` cargo feature).
    #[error("formulation `{0}` is not available in this build (enable the `psd-cone` feature)")]
    Unavailable(&'static str),
    /// Clarabel rejected the problem data or settings (a bug in this crate if it ever
    /// happens: the problem is built to Clarabel's rules).
    #[error("Clarabel rejected the problem: {0}")]
    Solver(#[from] SolverError),
    /// Clarabel ran but did not reach `Solved` or `AlmostSolved` (infeasibility
    /// certificate, iteration limit, numerical error, …). The caller chooses the fallback.
    #[error("the solver stopped with status {0:?}")]
    NotSolved(SolverStatus),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
