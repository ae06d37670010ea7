//! Calibration pairs (RSS → distance) for the two calibrated baselines, GRNN-UKF and
//! CF-LS-UKF.
//!
//! Both methods learn the signal–distance relation from readings taken at known
//! distances in a *reference* environment (the scenario crate generates them) and then
//! ignore the path-loss model the epoch carries. Where the test environment differs from
//! the reference one they are expected to break down, as the paper's Table III reports for
//! environments (iii) and (iv); that is reproduced, not repaired.

use crate::error::{Error, Result};

/// One calibration reading: an RSSI measured at a known distance.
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

/// A validated set of calibration pairs.
///
/// # Examples
/// ```
/// use baselines::{Calibration, CalibrationPair};
/// let pairs = [(-40.0, 1.0), (-70.0, 10.0), (-100.0, 100.0)]
///     .map(|(rssi_dbm, distance_m)| CalibrationPair { rssi_dbm, distance_m });
/// let cal = Calibration::new(pairs.to_vec())?;
/// assert_eq!(cal.len(), 3);
/// assert!(Calibration::new(vec![CalibrationPair { rssi_dbm: f64::NAN, distance_m: 1.0 }]).is_err());
/// # Ok::<(), baselines::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pairs: Vec<CalibrationPair>,
}

impl Calibration {
    /// Checks and wraps the pairs.
    ///
    /// # Errors
    /// [`Error::InvalidCalibration`] for fewer than 2 pairs, a non-finite RSSI, or a
    /// distance that is not finite and > 0 (naming the pair's index).
    pub fn new(pairs: Vec<CalibrationPair>) -> Result<Self> {
        if pairs.len() < 2 {
            return Err(Error::InvalidCalibration { index: None, reason: "need at least 2 pairs" });
        }
        for (i, p) in pairs.iter().enumerate() {
            if !p.rssi_dbm.is_finite() {
                return Err(Error::InvalidCalibration { index: Some(i), reason: "non-finite RSSI" });
            }
            if !(p.distance_m.is_finite() && p.distance_m > 0.0) {
                return Err(Error::InvalidCalibration { index: Some(i), reason: "distance must be finite and > 0" });
            }
        }
        Ok(Calibration { pairs })
    }

    /// The pairs.
    pub fn pairs(&self) -> &[CalibrationPair] {
        &self.pairs
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Always `false` (a calibration has at least 2 pairs); for API symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}
