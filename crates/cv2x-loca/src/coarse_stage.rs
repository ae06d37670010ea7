//! Stage 2 as the pipeline runs it: the SDP fix of Eq. 14, else (if configured) the
//! weighted centroid, flagged `nominal_gamma` when one of the epoch's RSUs kept the
//! nominal exponent for want of a C-RSU anchor.

use std::collections::BTreeSet;

use cv2x_baselines::{Wcl, WclConfig};
use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, MethodId, OrElse, PositionEstimator, RsuId};
use cv2x_sdp_coarse::{SdpConfig, SdpEstimator};

use crate::config::Fallback;
use crate::error::{Error, Result};

/// The coarse estimator of the pipeline (see the module docs).
#[derive(Debug, Clone)]
pub struct CoarseStage {
    estimator: Estimator,
    nominal_rsus: BTreeSet<RsuId>,
}

/// The SDP alone, or the SDP else the weighted centroid.
#[derive(Debug, Clone)]
enum Estimator {
    Sdp(SdpEstimator),
    SdpElseWcl(OrElse<SdpEstimator, Wcl>),
}

impl CoarseStage {
    /// The coarse stage with the SDP of `coarse` and the `fallback`; `nominal_rsus` are
    /// the RSUs that kept the nominal γ in stage 3 (empty when stage 3 is off: then
    /// nothing is flagged, since nothing was corrected).
    ///
    /// # Errors
    /// An invalid SDP configuration.
    pub fn new(coarse: SdpConfig, fallback: Fallback, nominal_rsus: BTreeSet<RsuId>) -> Result<Self> {
        let sdp = SdpEstimator::new(coarse)?;
        let estimator = match fallback {
            Fallback::PredictOnly => Estimator::Sdp(sdp),
            Fallback::WeightedCentroid => {
                Estimator::SdpElseWcl(OrElse { primary: sdp, fallback: Wcl::new(WclConfig::default())? })
            }
        };
        Ok(CoarseStage { estimator, nominal_rsus })
    }
}

impl PositionEstimator for CoarseStage {
    type Error = Error;

    fn method(&self) -> MethodId {
        match &self.estimator {
            Estimator::Sdp(e) => e.method(),
            Estimator::SdpElseWcl(e) => e.method(),
        }
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let mut fix = match &self.estimator {
            Estimator::Sdp(e) => e.estimate(epoch)?,
            Estimator::SdpElseWcl(e) => e.estimate(epoch)?,
        };
        if epoch.observations.iter().any(|o| self.nominal_rsus.contains(&o.rsu)) {
            fix.flags |= EstimateFlags::NOMINAL_GAMMA;
        }
        Ok(fix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::{LogDistance, Observation, Position, VehicleId};

    pub(crate) fn epoch(n: u32) -> Epoch {
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let truth = Position::new(12.0, 4.0);
        let observations = (0..n)
            .map(|i| {
                let rsu_position = Position::new(30.0 * f64::from(i), if i % 2 == 0 { 0.0 } else { 16.0 });
                let rssi_dbm = model.mean_rssi_dbm(nalgebra::distance(&truth, &rsu_position));
                Observation { rsu: RsuId::from(i), rsu_position, rssi_dbm, path_loss: model }
            })
            .collect();
        Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
    }

    #[test]
    fn a_failed_sdp_fix_falls_back_to_the_weighted_centroid_and_says_so() {
        // One interior-point iteration of Clarabel cannot reach `Solved`: the SDP fails
        // for sure (the dedicated solver would fall back to Clarabel, so use it directly).
        let one_step = SdpConfig {
            max_iterations: 1,
            formulation: cv2x_sdp_coarse::Formulation::SecondOrderCone,
            ..SdpConfig::default()
        };
        let coarse = CoarseStage::new(one_step, Fallback::WeightedCentroid, BTreeSet::new()).unwrap();
        let e = coarse.estimate(&epoch(3)).unwrap();
        assert!(e.flags.contains(EstimateFlags::FALLBACK));
        assert_eq!(e.method, MethodId::Wcl);
        // The weighted centroid lies inside the RSUs' hull, x in [0, 60].
        assert!(e.position.x > 0.0 && e.position.x < 60.0 && e.position.y > 0.0 && e.position.y < 16.0);
        // Without a fallback the failure is an error, never a NaN position.
        let strict = CoarseStage::new(one_step, Fallback::PredictOnly, BTreeSet::new()).unwrap();
        assert!(matches!(strict.estimate(&epoch(3)), Err(Error::Coarse(_))));
    }

    #[test]
    fn an_unusable_epoch_is_an_error_not_a_nan_position() {
        let coarse = CoarseStage::new(SdpConfig::default(), Fallback::WeightedCentroid, BTreeSet::new()).unwrap();
        let mut bad = epoch(3);
        bad.observations[0].rssi_dbm = f64::NAN;
        assert!(coarse.estimate(&bad).is_err());
        let good = coarse.estimate(&epoch(3)).unwrap();
        assert_eq!(good.method, MethodId::Sdp);
        assert!(!good.flags.contains(EstimateFlags::FALLBACK));
        assert!(nalgebra::distance(&good.position, &Position::new(12.0, 4.0)) < 1e-4);
    }

    #[test]
    fn fixes_using_an_uncorrected_rsu_are_flagged() {
        let flagged = CoarseStage::new(SdpConfig::default(), Fallback::PredictOnly, [RsuId::from(2)].into()).unwrap();
        assert!(flagged.estimate(&epoch(3)).unwrap().flags.contains(EstimateFlags::NOMINAL_GAMMA));
        let clean = CoarseStage::new(SdpConfig::default(), Fallback::PredictOnly, [RsuId::from(7)].into()).unwrap();
        assert!(!clean.estimate(&epoch(3)).unwrap().flags.contains(EstimateFlags::NOMINAL_GAMMA));
    }
}
