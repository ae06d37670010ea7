//! What a localization run produces for one log: a [`TrackPoint`] per vehicle and
//! instant with a position, a [`Skipped`] entry (with its [`SkipReason`]) for every
//! instant without one, gathered in a [`Localization`]. These are the rows of
//! `track.csv` (`docs/formats.md`), written and read by `cv2x-formats`.

use crate::estimate::{Estimate, EstimateFlags};
use crate::types::{Position, RsuId, VehicleId};

/// The outcome of the coarse (per-snapshot) fix behind a track point, as written in the
/// track's `status` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CoarseStatus {
    /// The coarse solver converged (`Solved`).
    Solved,
    /// The coarse solver stopped at `AlmostSolved`: the fix is used and flagged.
    AlmostSolved,
    /// The coarse solve failed; a fallback, if any, produced the coarse fix.
    Failed,
    /// No coarse fix: fewer than three RSUs, or the method has no coarse stage.
    None,
}

impl CoarseStatus {
    /// Every status.
    pub const ALL: [CoarseStatus; 4] =
        [CoarseStatus::Solved, CoarseStatus::AlmostSolved, CoarseStatus::Failed, CoarseStatus::None];

    /// The lower-case name used in output files.
    pub fn name(self) -> &'static str {
        match self {
            CoarseStatus::Solved => "solved",
            CoarseStatus::AlmostSolved => "almost_solved",
            CoarseStatus::Failed => "failed",
            CoarseStatus::None => "none",
        }
    }

    /// The status of that name (as written by [`CoarseStatus::name`]).
    pub fn from_name(name: &str) -> Option<CoarseStatus> {
        CoarseStatus::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The status of a coarse fix, read from its flags: a fallback means the primary
    /// solve failed.
    pub fn of(coarse: Option<&Estimate>) -> CoarseStatus {
        match coarse {
            None => CoarseStatus::None,
            Some(e) if e.flags.contains(EstimateFlags::FALLBACK) => CoarseStatus::Failed,
            Some(e) if e.flags.contains(EstimateFlags::ALMOST_SOLVED) => CoarseStatus::AlmostSolved,
            Some(_) => CoarseStatus::Solved,
        }
    }
}

/// One output row: a vehicle's estimate at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackPoint {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The final estimate (its `method` names a fallback if one produced it).
    pub estimate: Estimate,
    /// The coarse fix behind this instant's estimate, if the method has a coarse stage
    /// and it produced one.
    pub coarse: Option<Position>,
    /// The coarse solve's outcome.
    pub coarse_status: CoarseStatus,
    /// The RSUs heard at this instant.
    pub rsus: Vec<RsuId>,
}

/// Why an instant has no position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SkipReason {
    /// Fewer readings than a fix needs, and no track to predict from.
    NotLocatable,
    /// A tracker has no fix yet to start its track from (or restarts after a gap).
    NoFixYet,
    /// A tracker predicted for longer than its horizon since its last fix: it gives no
    /// position rather than an ever less certain one.
    BeyondHorizon,
    /// The method failed on this epoch (the detail says how).
    MethodFailed,
    /// The instant was read from a file that records only that it has no position.
    NotRecorded,
}

impl SkipReason {
    /// The lower-case name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            SkipReason::NotLocatable => "not_locatable",
            SkipReason::NoFixYet => "no_fix_yet",
            SkipReason::BeyondHorizon => "beyond_horizon",
            SkipReason::MethodFailed => "method_failed",
            SkipReason::NotRecorded => "not_recorded",
        }
    }
}

/// An instant that produced no position (nothing is dropped silently).
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The instant (s).
    pub time_s: f64,
    /// Why there is no position.
    pub reason: SkipReason,
    /// The method's own message, if it gave one.
    pub detail: String,
}

/// The tracks of every vehicle of a log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Localization {
    /// The estimates, sorted by vehicle then time.
    pub points: Vec<TrackPoint>,
    /// The instants without a position, sorted by vehicle then time.
    pub skipped: Vec<Skipped>,
}

impl Localization {
    /// Appends `other` (the tracks of further vehicles).
    pub fn extend(&mut self, other: Localization) {
        self.points.extend(other.points);
        self.skipped.extend(other.skipped);
    }

    /// The number of instants, with or without a position.
    pub fn instants(&self) -> usize {
        self.points.len() + self.skipped.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::MethodId;

    #[test]
    fn status_names_round_trip_and_follow_the_flags() {
        for s in CoarseStatus::ALL {
            assert_eq!(CoarseStatus::from_name(s.name()), Some(s));
        }
        assert_eq!(CoarseStatus::from_name("SOLVED"), None);
        let mut e = Estimate::fix(0.0, Position::new(1.0, 2.0), MethodId::Sdp);
        assert_eq!(CoarseStatus::of(None), CoarseStatus::None);
        assert_eq!(CoarseStatus::of(Some(&e)), CoarseStatus::Solved);
        e.flags = EstimateFlags::ALMOST_SOLVED;
        assert_eq!(CoarseStatus::of(Some(&e)), CoarseStatus::AlmostSolved);
        e.flags |= EstimateFlags::FALLBACK;
        assert_eq!(CoarseStatus::of(Some(&e)), CoarseStatus::Failed);
    }
}
