//! The ground truth of a run: a [`TruthPoint`] per vehicle and instant (the rows of
//! `truth.csv`, written and read by `cv2x-formats`, paired with a track by
//! `cv2x-metrics`).

use crate::types::{Position, VehicleId};

/// Where a vehicle truly was at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthPoint {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The instant (s), on the vehicle clock.
    pub time_s: f64,
    /// The true position (m).
    pub position: Position,
}
