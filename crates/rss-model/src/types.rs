//! Identifiers, positions, readings and snapshots: the data every stage passes on (and
//! the calibration pairs of the calibrated baselines).
//!
//! # Units
//! Positions are in metres in a local Cartesian frame (x along the road, y across it, as
//! in the paper's §II-A); times in seconds; RSSI in dBm.

use std::fmt;
use std::str::FromStr;

use crate::error::{Error, Result};

/// A 2-D position in metres (the paper's θ for a vehicle, φ for an RSU).
pub type Position = nalgebra::Point2<f64>;

/// A 2-D displacement or velocity in metres (per second).
pub type Vector = nalgebra::Vector2<f64>;

/// The identifier of a roadside unit, as written in the RSU table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct RsuId(pub u32);

impl From<u32> for RsuId {
    /// A numeric id (`7` is the RSU written `7` in the RSU table).
    fn from(index: u32) -> Self {
        RsuId(index)
    }
}

impl fmt::Display for RsuId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A roadside unit at a known position (the paper's φᵢ).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rsu {
    /// The RSU's identifier.
    pub id: RsuId,
    /// Its position in metres.
    pub position: Position,
}

/// A 48-bit IEEE MAC address identifying a vehicle's on-board unit.
///
/// Parsing accepts either case and either `:` or `-` as separator; display is
/// upper case with `:` (`00:16:EA:AE:3C:30`), the form the paper's logs use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MacAddress(pub [u8; 6]);

impl MacAddress {
    /// A locally administered unicast address built from a vehicle index: the
    /// simulator's vehicles are `02:00:00:00:00:01`, `02:00:00:00:00:02`, ….
    pub fn simulated(index: u32) -> Self {
        let b = index.to_be_bytes();
        MacAddress([0x02, 0x00, b[0], b[1], b[2], b[3]])
    }
}

impl FromStr for MacAddress {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let bad = || Error::InvalidMac(s.to_owned());
        let t = s.trim();
        let sep = if t.contains(':') { ':' } else { '-' };
        let mut out = [0u8; 6];
        let mut parts = t.split(sep);
        for byte in &mut out {
            let p = parts.next().ok_or_else(bad)?;
            // `from_str_radix` alone would accept a sign (`+F`): require two hex digits.
            if p.len() != 2 || !p.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(bad());
            }
            *byte = u8::from_str_radix(p, 16).map_err(|_| bad())?;
        }
        if parts.next().is_some() {
            return Err(bad());
        }
        Ok(MacAddress(out))
    }
}

impl fmt::Display for MacAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = self.0;
        write!(f, "{:02X}:{:02X}:{:02X}:{:02X}:{:02X}:{:02X}", b[0], b[1], b[2], b[3], b[4], b[5])
    }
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
    /// The vehicle's MAC address.
    pub mac: MacAddress,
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
    fn mac_parses_either_case_and_separator() {
        let a: MacAddress = "00:16:ea:AE:3c:30".parse().unwrap();
        let b: MacAddress = "00-16-EA-AE-3C-30".parse().unwrap();
        assert_eq!(a, b);
        assert_eq!(a.to_string(), "00:16:EA:AE:3C:30");
    }

    #[test]
    fn mac_rejects_wrong_lengths_and_digits() {
        for bad in [
            "",
            "00:16:EA:AE:3C",
            "00:16:EA:AE:3C:30:11",
            "0:16:EA:AE:3C:30",
            "00:16:EA:AE:3C:3G",
            "00:16-EA:AE:3C:30",
            "+0:16:EA:AE:3C:30",
            "00:16:EA:AE:3C:+F",
        ] {
            assert!(bad.parse::<MacAddress>().is_err(), "{bad} should be rejected");
        }
    }

    #[test]
    fn simulated_macs_are_distinct_and_locally_administered() {
        let a = MacAddress::simulated(1);
        let b = MacAddress::simulated(256);
        assert_ne!(a, b);
        assert_eq!(a.0[0] & 0b10, 0b10);
        assert_eq!(a.0[0] & 0b01, 0);
    }

    #[test]
    fn three_readings_make_a_snapshot_locatable() {
        let mut s = Snapshot { mac: MacAddress::simulated(1), time_s: 0.0, readings: vec![] };
        for i in 0..3 {
            assert!(!s.is_locatable());
            s.readings.push(Reading { rsu: RsuId(i), rssi_dbm: -60.0 });
        }
        assert!(s.is_locatable());
    }
}
