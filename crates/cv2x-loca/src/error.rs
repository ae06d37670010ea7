//! The error type of the facade: one variant per stage, wrapping the stage crate's error.

use cv2x_rss_model::{MethodId, RsuId, SkipReason};

/// Everything the facade can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The shared model rejected something (an unknown RSU in a snapshot, a setting out
    /// of range, …).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
    /// A file could not be read (its path and line are named).
    #[error(transparent)]
    Formats(#[from] cv2x_formats::Error),
    /// Stage 1, reading and matching the logs.
    #[error(transparent)]
    Matching(#[from] cv2x_data_match::Error),
    /// Stage 2, the coarse SDP fix.
    #[error("coarse positioning: {0}")]
    Coarse(#[from] cv2x_sdp_coarse::Error),
    /// Stage 3, the C-RSU correction.
    #[error("C-RSU correction: {0}")]
    Correction(#[from] cv2x_crsu_correct::Error),
    /// Stage 4, the trajectory filter.
    #[error("trajectory filter: {0}")]
    Tracking(#[from] cv2x_ukf_track::Error),
    /// A comparison method (or the pipeline's weighted-centroid fallback).
    #[error(transparent)]
    Baseline(#[from] cv2x_baselines::Error),
    /// The integrity layer (`cv2x-integrity`): an invalid setting of
    /// [`IntegrityOptions`](crate::IntegrityOptions), named.
    #[error("integrity: {0}")]
    Integrity(#[from] cv2x_integrity::Error),
    /// A stream of snapshots was not in (vehicle, time) order.
    #[error("snapshots out of (vehicle, time) order at {vehicle}, t = {time_s} s")]
    Unsorted {
        /// The vehicle of the snapshot out of order.
        vehicle: cv2x_rss_model::VehicleId,
        /// Its time (s).
        time_s: f64,
    },
    /// Smoothing was asked of a method that has no smoother.
    #[error("{0} has no smoother (only CV2X-LOCA-RSS has one): --smooth would change nothing")]
    SmoothingNotSupported(MethodId),
    /// The smoother's output does not line up with the track's estimates (an internal
    /// invariant: one smoothed state per successful step).
    #[error("smoothing {vehicle}: {detail}")]
    SmoothingMismatch {
        /// The vehicle.
        vehicle: cv2x_rss_model::VehicleId,
        /// What did not line up.
        detail: String,
    },
    /// The particle-filter start was asked of a method that has none.
    #[error("{0} has no particle-filter start (only CV2X-LOCA-RSS has one): --particle-start would change nothing")]
    ParticleStartNotSupported(MethodId),
    /// The mirror hypothesis was asked of a method that has none.
    #[error("{0} has no mirror hypothesis (only CV2X-LOCA-RSS has one): --mirror-hypothesis would change nothing")]
    MirrorHypothesisNotSupported(MethodId),
    /// The test against the snapshot fixes was asked of a method that has none.
    #[error("{0} has no test against the snapshot fixes (only CV2X-LOCA-RSS has one): --fix-test would change nothing")]
    FixTestNotSupported(MethodId),
    /// Known starts were given to a method that cannot start from a known state.
    #[error("{0} cannot start a track from a known state (only CV2X-LOCA-RSS can): --known-start would change nothing")]
    KnownStartNotSupported(MethodId),
    /// A vehicle was given two known starts (one per vehicle, applied before its first
    /// epoch).
    #[error("two known starts for vehicle {0}: give one per vehicle")]
    DuplicateKnownStart(cv2x_rss_model::VehicleId),
    /// The tracker refused a vehicle's known start (a non-finite value, a covariance that
    /// is not symmetric positive definite, an offset σ ≤ 0).
    #[error("the known start of vehicle {vehicle}: {source}")]
    InvalidKnownStart {
        /// The vehicle.
        vehicle: cv2x_rss_model::VehicleId,
        /// Why the tracker refused it.
        #[source]
        source: cv2x_rss_model::Error,
    },
    /// A vehicle's known start holds after the vehicle's first epoch: the track would
    /// have to run backwards to use it.
    #[error(
        "the known start of vehicle {vehicle} at {start_s} s is after its first snapshot at {first_epoch_s} s: \
         a known start must hold at or before the vehicle's first epoch"
    )]
    KnownStartAfterFirstEpoch {
        /// The vehicle.
        vehicle: cv2x_rss_model::VehicleId,
        /// The known start's time (s).
        start_s: f64,
        /// The time of the vehicle's first snapshot (s).
        first_epoch_s: f64,
    },
    /// A road was given to a method that does not use one.
    #[error("{0} does not use a road (only CV2X-LOCA-RSS does): the road would be ignored")]
    RoadNotUsed(MethodId),
    /// A method that needs the road (CV2X-LOCA-RSS-road) was not given one.
    #[error(
        "{0} needs the road the vehicles drive on: give it with --road and --road-width-m (Localizer::with_road in the library)"
    )]
    MissingRoad(MethodId),
    /// A coarse stage was asked to localize on its own.
    #[error("{0} is the coarse stage of a tracking method, not a method to run alone")]
    NotSelectable(MethodId),
    /// An RSU of the table has no path-loss value and none was given.
    #[error("RSU {rsu} ({path}:{line}) has no `{column}`: give the nominal value with {flag}")]
    MissingNominal {
        /// The RSU.
        rsu: RsuId,
        /// The RSU table.
        path: String,
        /// The RSU's line in it.
        line: u64,
        /// The missing column (`p0_dbm`, `gamma`).
        column: &'static str,
        /// The command-line flag that supplies it (`--p0`, `--gamma`).
        flag: &'static str,
    },
}

impl Error {
    /// Why an epoch that failed with this error has no position.
    pub fn skip_reason(&self) -> SkipReason {
        use cv2x_ukf_track::Error as Track;
        match self {
            Error::Tracking(Track::NoFixYet { .. })
            | Error::Baseline(cv2x_baselines::Error::Track(Track::NoFixYet { .. })) => SkipReason::NoFixYet,
            Error::Tracking(Track::PredictionHorizon { .. })
            | Error::Baseline(cv2x_baselines::Error::Track(Track::PredictionHorizon { .. })) => {
                SkipReason::BeyondHorizon
            }
            Error::Model(cv2x_rss_model::Error::TooFewReadings { .. }) => SkipReason::NotLocatable,
            _ => SkipReason::MethodFailed,
        }
    }
}

/// `Result` with the facade's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracker_errors_map_to_their_skip_reasons_through_the_baselines_wrapper() {
        use cv2x_ukf_track::Error as Track;
        let horizon = || Track::PredictionHorizon { time_s: 5.0, since_fix_s: 3.0, horizon_s: 2.0 };
        assert_eq!(Error::Tracking(horizon()).skip_reason(), SkipReason::BeyondHorizon);
        assert_eq!(Error::Baseline(cv2x_baselines::Error::Track(horizon())).skip_reason(), SkipReason::BeyondHorizon);
        let no_fix = Error::Tracking(Track::NoFixYet { time_s: 0.0 });
        assert_eq!(no_fix.skip_reason(), SkipReason::NoFixYet);
        assert_eq!(Error::NotSelectable(MethodId::SdpMl).skip_reason(), SkipReason::MethodFailed);
    }
}
