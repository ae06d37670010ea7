//! The error type of `baselines`: one enum for every method, so that the registry can
//! hand out trackers of a single type (`Box<dyn Tracker<Error = Error>>`).

use cv2x_rss_model::MethodId;

use cv2x_rss_model::{RsuId, VehicleId};

/// Everything that can go wrong when configuring or running a baseline method.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The shared vocabulary of `rss-model`: a configuration field outside its admissible
    /// range ([`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter), naming the
    /// field of the `…Config` struct), an epoch with fewer readings than the method needs
    /// or a non-finite RSSI, RSU coordinate or time
    /// ([`NonFinite`](cv2x_rss_model::Error::NonFinite)), or a tracker given an epoch
    /// earlier than the previous one ([`TimeReversed`](cv2x_rss_model::Error::TimeReversed)).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
    /// The RSU geometry of the epoch does not determine a position for this method
    /// (collinear or coincident RSUs make the linear systems of LLS/WLLS/SDP-LSRE
    /// rank-deficient).
    #[error("{method}: degenerate RSU geometry: {reason}")]
    DegenerateGeometry {
        /// The method's Table III name.
        method: MethodId,
        /// What is degenerate.
        reason: &'static str,
    },
    /// A range estimate is not a positive finite number: the RSSI is implausible for
    /// its path-loss model (e.g. +300 dBm gives a range of 0, −3000 dBm one of ∞).
    #[error("range estimate for RSU {rsu} is {value} m, not a positive finite number")]
    InvalidRange {
        /// The RSU of the offending reading.
        rsu: RsuId,
        /// The range (m).
        value: f64,
    },
    /// A linear system became singular during the iterations (e.g. an iterate landed on
    /// an RSU, where the range Jacobian is undefined).
    #[error("{method}: numerical failure: {reason}")]
    Numerical {
        /// The method's Table III name.
        method: MethodId,
        /// What failed.
        reason: &'static str,
    },
    /// Clarabel rejected the problem data or settings.
    #[error("conic solver: {0}")]
    Solver(#[from] clarabel::solver::SolverError),
    /// Clarabel stopped without a usable solution (anything but `Solved`, or
    /// `AlmostSolved` when that is accepted).
    #[error("{method}: the conic solver stopped with status {status:?}")]
    NotSolved {
        /// The method's Table III name.
        method: MethodId,
        /// Clarabel's status.
        status: clarabel::solver::SolverStatus,
    },
    /// ML-True (the oracle) has no true position for this vehicle within its time
    /// tolerance of the epoch.
    #[error("ML-True: no true position of vehicle {vehicle} within the tolerance of t = {time_s} s")]
    MissingTruth {
        /// The vehicle.
        vehicle: VehicleId,
        /// The epoch's instant (s).
        time_s: f64,
    },
    /// A method was requested from the registry without an input it needs.
    #[error("method {method} needs {input}, which was not supplied")]
    MissingInput {
        /// The method's Table III name.
        method: MethodId,
        /// The missing input (`"truth"`, `"calibration pairs"`).
        input: &'static str,
    },
    /// The calibration pairs of GRNN-UKF or CF-LS-UKF are unusable.
    #[error("invalid calibration{}: {reason}", match .index { Some(i) => format!(" (pair {i})"), None => String::new() })]
    InvalidCalibration {
        /// The offending pair's index, when one pair is at fault.
        index: Option<usize>,
        /// Why the calibration is rejected.
        reason: &'static str,
    },
    /// A true position given to ML-True is unusable.
    #[error("invalid ground truth: {reason}")]
    InvalidTruth {
        /// Why the sample is rejected.
        reason: &'static str,
    },
    /// The method is not built by this crate.
    #[error(
        "{0} is not a comparison method of this crate (CV2X-LOCA and its variants are built by the facade `cv2x-loca`)"
    )]
    NotABaseline(cv2x_rss_model::MethodId),
    /// The coarse SDP of SDP-ML-KF (`sdp-coarse`) rejected its configuration.
    #[error("coarse SDP: {0}")]
    Coarse(#[from] cv2x_sdp_coarse::Error),
    /// The trajectory filter of a tracked method (GRNN-UKF, CF-LS-UKF, SDP-ML-KF) failed:
    /// an invalid filter configuration, time going backwards, no fix yet to start the
    /// track from, or a numerical failure of the filter.
    #[error("trajectory filter: {0}")]
    Track(#[from] cv2x_ukf_track::Error),
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that a configuration value is finite and strictly positive
/// ([`cv2x_rss_model::param::positive`]).
pub(crate) fn positive(name: &'static str, value: f64) -> Result<()> {
    cv2x_rss_model::param::positive(name, value)?;
    Ok(())
}

/// Checks that a configuration value is finite and not negative
/// ([`cv2x_rss_model::param::non_negative`]).
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<()> {
    cv2x_rss_model::param::non_negative(name, value)?;
    Ok(())
}

/// Checks that a limit is > 0: a finite number or `+∞` (a limit that never applies).
pub(crate) fn positive_or_infinite(name: &'static str, value: f64) -> Result<()> {
    if value > 0.0 {
        Ok(())
    } else {
        Err(cv2x_rss_model::Error::invalid(name, value, "must be a number > 0 (∞: no limit)").into())
    }
}

/// Checks that an iteration cap or a count is at least one
/// ([`cv2x_rss_model::param::at_least`]).
pub(crate) fn at_least_one(name: &'static str, value: usize) -> Result<()> {
    cv2x_rss_model::param::at_least(name, value, 1)?;
    Ok(())
}

/// An [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) error for a value
/// written as text (an empty list, a rejected combination).
pub(crate) fn invalid_text(name: &'static str, value: impl Into<String>, reason: &'static str) -> Error {
    cv2x_rss_model::Error::invalid_text(name, value, reason).into()
}
