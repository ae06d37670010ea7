//! Identifiers, positions, readings and snapshots: the data every stage passes on (and
//! the calibration pairs of the calibrated baselines).
//!
//! # Units
//! Positions are in metres in a local Cartesian frame (x along the road, y across it, as
//! in the paper's §II-A); times in seconds; RSSI in dBm.

pub use crate::ids::{MacAddress, RsuId, VehicleId};

/// A 2-D position in metres (the paper's θ for a vehicle, φ for an RSU).
pub type Position = nalgebra::Point2<f64>;

/// A 2-D displacement or velocity in metres (per second).
pub type Vector = nalgebra::Vector2<f64>;

/// A roadside unit at a known position (the paper's φᵢ).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rsu {
    /// The RSU's identifier.
    pub id: RsuId,
    /// Its position in metres.
    pub position: Position,
}

/// One received-signal-strength reading of an RSU in a snapshot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reading {
    /// The RSU whose signal was measured (or which measured the vehicle).
    pub rsu: RsuId,
    /// The RSSI in dBm.
    pub rssi_dbm: f64,
}

/// Everything known about one vehicle at one instant: the paper's `G_ij` (Eq. 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The instant, in seconds since the start of the log's epoch.
    pub time_s: f64,
    /// At most one reading per RSU, sorted by RSU id.
    pub readings: Vec<Reading>,
}

impl Snapshot {
    /// The minimum number of RSUs for a single-snapshot 2-D fix.
    pub const MIN_READINGS_FOR_FIX: usize = 3;

    /// Whether the snapshot alone determines a position (at least three RSUs).
    ///
    /// A snapshot with fewer readings is still useful to a tracker, which predicts
    /// through it.
    pub fn is_locatable(&self) -> bool {
        self.readings.len() >= Self::MIN_READINGS_FOR_FIX
    }
}

/// One RSU-to-RSU message: RSU `receiver` (the paper's RSU i) heard anchor RSU `sender`
/// (RSU l) at a known distance. These feed the C-RSU correction (Eq. 17–21).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Beacon {
    /// The receiving RSU.
    pub receiver: RsuId,
    /// The sending (anchor) RSU.
    pub sender: RsuId,
    /// Reception time (s), receiver clock.
    pub time_s: f64,
    /// The RSSI (dBm).
    pub rssi_dbm: f64,
}

/// One calibration measurement: an RSSI received at a known transmitter–receiver
/// distance, in a reference environment. The simulator generates them
/// (`cv2x_scenario::calibration_pairs`); the calibrated baselines GRNN-UKF and CF-LS-UKF learn
/// their signal–distance model from them (`cv2x_baselines::Calibration`). One type for both, so
/// the pairs pass from one to the other unconverted.
///
/// # Units
/// `rssi_dbm` in dBm, `distance_m` in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationPair {
    /// The measured RSSI (dBm).
    pub rssi_dbm: f64,
    /// The true transmitter–receiver distance (m).
    pub distance_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_readings_make_a_snapshot_locatable() {
        let mut s = Snapshot { vehicle: VehicleId::simulated(1), time_s: 0.0, readings: vec![] };
        for i in 0..3 {
            assert!(!s.is_locatable());
            s.readings.push(Reading { rsu: RsuId::from(i), rssi_dbm: -60.0 });
        }
        assert!(s.is_locatable());
    }
}
