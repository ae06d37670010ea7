//! Calibration pairs (RSS → distance) for the two calibrated baselines, GRNN-UKF and
//! CF-LS-UKF.
//!
//! Both methods learn the signal–distance relation from readings taken at known
//! distances in a *reference* environment (the scenario crate generates them) and then
//! ignore the path-loss model the epoch carries. Where the test environment differs from
//! the reference one they are expected to break down, as the paper's Table III reports for
//! environments (iii) and (iv); that is reproduced, not repaired.

use std::sync::OnceLock;

use crate::error::{Error, Result};
use crate::grnn_ukf::{Grnn, GrnnConfig};

/// One calibration reading (defined in `rss-model`, the same type the simulator's
/// `cv2x_scenario::calibration_pairs` returns, so its pairs pass to [`RangeCalibration::new`]
/// unconverted).
pub use cv2x_rss_model::CalibrationPair;

/// A validated set of calibration pairs.
///
/// # Examples
/// ```
/// use cv2x_baselines::{CalibrationPair, RangeCalibration};
/// let pairs = [(-40.0, 1.0), (-70.0, 10.0), (-100.0, 100.0)]
///     .map(|(rssi_dbm, distance_m)| CalibrationPair { rssi_dbm, distance_m });
/// let cal = RangeCalibration::new(pairs.to_vec())?;
/// assert_eq!(cal.len(), 3);
/// assert!(RangeCalibration::new(vec![CalibrationPair { rssi_dbm: f64::NAN, distance_m: 1.0 }]).is_err());
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
///
/// # Shared fits
/// The GRNN fitted on the pairs (a leave-one-out bandwidth search, tens of ms for 500
/// pairs) is cached here the first time [`GrnnUkf::new`](crate::GrnnUkf::new) fits it, and
/// reused by every later build with an equal [`GrnnConfig`]. A harness that shares one
/// `Arc<RangeCalibration>` ([`MethodInputs`](crate::MethodInputs)) across its per-vehicle
/// trackers thus fits once. The fit is a pure function of the pairs and the
/// configuration, so the cache never changes a result; equality compares the pairs only.
#[derive(Debug, Clone)]
pub struct RangeCalibration {
    pairs: Vec<CalibrationPair>,
    grnn: OnceLock<(GrnnConfig, Grnn)>,
}

impl PartialEq for RangeCalibration {
    fn eq(&self, other: &Self) -> bool {
        self.pairs == other.pairs
    }
}

impl RangeCalibration {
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
        Ok(RangeCalibration { pairs, grnn: OnceLock::new() })
    }

    /// The GRNN fitted on these pairs with `config`, from the cache when it holds a fit
    /// with an equal configuration (the first fit is the one cached).
    ///
    /// # Errors
    /// As [`Grnn::fit`].
    pub(crate) fn grnn(&self, config: &GrnnConfig) -> Result<Grnn> {
        if let Some((c, g)) = self.grnn.get()
            && c == config
        {
            return Ok(g.clone());
        }
        let g = Grnn::fit(self, config)?;
        // Another thread may have cached an identical fit meanwhile; either is the same.
        let _ = self.grnn.set((config.clone(), g.clone()));
        Ok(g)
    }

    /// The cached fit, if any (for the tests).
    #[cfg(test)]
    pub(crate) fn cached_grnn(&self) -> Option<&(GrnnConfig, Grnn)> {
        self.grnn.get()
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
