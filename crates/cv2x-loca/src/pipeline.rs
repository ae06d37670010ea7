//! The four-stage CV2X-LOCA pipeline: C-RSU correction (stage 3) → coarse SDP fix
//! (stage 2) → UKF (stage 4), over snapshots matched by stage 1 (`cv2x-data-match`).
//!
//! Each stage after matching can be switched off ([`PipelineConfig::with_stages`]),
//! which gives the ablations the paper's argument rests on: the SDP alone, SDP + C-RSU,
//! SDP + UKF, and the full pipeline.

use std::collections::BTreeSet;

use cv2x_crsu_correct::{Calibration, Calibrator};
use cv2x_rss_model::{
    Beacon, Deployment, Epoch, Estimate, EstimateFlags, Localization, MethodId, Plausibility, PositionEstimator, RsuId,
    Snapshot, Tracker,
};
use cv2x_sdp_coarse::SdpEstimator;
use cv2x_ukf_track::Filtered;

use crate::coarse_stage::CoarseStage;
use crate::config::PipelineConfig;
use crate::drive::localize_vehicles;
use crate::error::{Error, Result};

/// The result of stage 3: the deployment the coarse stage uses, and the calibration
/// that produced it (if the stage ran).
#[derive(Debug, Clone)]
pub struct Corrected {
    /// The deployment with per-RSU exponents set (or the nominal one, unchanged).
    pub deployment: Deployment,
    /// The per-RSU calibration, `None` when stage 3 is off.
    pub calibration: Option<Calibration>,
    /// The RSUs that use the nominal γ although stage 3 ran: those without a usable
    /// C-RSU anchor whose model still has the deployment's nominal exponent (an RSU whose
    /// row of the RSU table gives its own γ is not "nominal", whatever the beacons say).
    /// Their fixes are flagged `nominal_gamma`.
    pub nominal_rsus: BTreeSet<RsuId>,
}

impl Corrected {
    /// The RSUs that use the nominal γ although stage 3 ran (see the field).
    pub fn nominal_rsus(&self) -> BTreeSet<RsuId> {
        self.nominal_rsus.clone()
    }
}

/// The pipeline's [`Tracker`] for one vehicle: the coarse stage, filtered or not.
#[derive(Debug)]
pub struct PipelineTracker {
    inner: Inner,
    method: MethodId,
    last_coarse: Option<Estimate>,
}

#[derive(Debug)]
enum Inner {
    Filtered(Box<Filtered<CoarseStage>>),
    Snapshotwise(CoarseStage),
}

impl Tracker for PipelineTracker {
    type Error = Error;

    fn method(&self) -> MethodId {
        self.method
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        match &mut self.inner {
            Inner::Filtered(f) => {
                let out = f.step(epoch);
                self.last_coarse = f.last_coarse().cloned();
                Ok(out?)
            }
            Inner::Snapshotwise(c) => {
                self.last_coarse = None;
                let mut e = c.estimate(epoch)?;
                self.last_coarse = Some(e.clone());
                // A fallback's fix keeps the fallback's name; the pipeline's own is
                // named by the pipeline (SDP+C-RSU, …), not by its coarse solver.
                if !e.flags.contains(EstimateFlags::FALLBACK) {
                    e.method = self.method;
                }
                Ok(e)
            }
        }
    }

    fn reset(&mut self) {
        self.last_coarse = None;
        match &mut self.inner {
            Inner::Filtered(f) => f.reset(),
            Inner::Snapshotwise(_) => {}
        }
    }

    fn last_coarse(&self) -> Option<&Estimate> {
        self.last_coarse.as_ref()
    }
}

/// The CV2X-LOCA pipeline (stages 2–4; stage 1 is `cv2x-data-match`).
///
/// # Examples
/// ```
/// use cv2x_loca::{Pipeline, PipelineConfig};
/// use cv2x_loca::model::{Deployment, LogDistance, VehicleId, MethodId, Position, Reading, Rsu, RsuId, Snapshot};
///
/// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
/// let rsus: Vec<Rsu> = (0..6)
///     .map(|i| Rsu { id: RsuId::from(i), position: Position::new(60.0 * f64::from(i / 2), if i % 2 == 0 { -1.0 } else { 15.0 }) })
///     .collect();
/// let deployment = Deployment::new(rsus.clone(), model)?;
///
/// // A vehicle drives along y = 5 m at 7 m/s and hears every RSU at its mean power.
/// let snapshots: Vec<Snapshot> = (0..10)
///     .map(|k| {
///         let t = f64::from(k);
///         let truth = Position::new(20.0 + 7.0 * t, 5.0);
///         let readings = rsus
///             .iter()
///             .map(|r| Reading { rsu: r.id, rssi_dbm: model.mean_rssi_dbm((truth - r.position).norm()) })
///             .collect();
///         Snapshot { vehicle: VehicleId::simulated(1), time_s: t, readings }
///     })
///     .collect();
///
/// // The SDP alone recovers noise-free positions exactly.
/// let pipeline = Pipeline::new(PipelineConfig::paper().with_stages(false, false))?;
/// let corrected = pipeline.correct(&deployment, &[])?;
/// let track = pipeline.localize(&corrected, &snapshots)?;
/// assert_eq!(track.points.len(), 10);
/// assert_eq!(track.points[3].estimate.method, MethodId::Sdp);
/// assert!((track.points[3].estimate.position - Position::new(41.0, 5.0)).norm() < 1e-4);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Pipeline {
    config: PipelineConfig,
    calibrator: Option<Calibrator>,
}

impl Pipeline {
    /// A pipeline with validated settings.
    ///
    /// # Errors
    /// An invalid setting of any stage.
    pub fn new(config: PipelineConfig) -> Result<Self> {
        let calibrator = config.correction.map(Calibrator::new).transpose()?;
        SdpEstimator::new(config.coarse)?;
        if let Some(t) = &config.tracking {
            t.validate()?;
        }
        Ok(Pipeline { config, calibrator })
    }

    /// The settings.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The method this pipeline is (names its estimates).
    pub fn method(&self) -> MethodId {
        self.config.method()
    }

    /// Stage 3: per-RSU exponents from the beacons (Eq. 17–21), applied to a copy of
    /// `nominal`. With the stage off, `nominal` is returned unchanged.
    ///
    /// # Errors
    /// Applying the calibration fails only for an inconsistent deployment.
    pub fn correct(&self, nominal: &Deployment, beacons: &[Beacon]) -> Result<Corrected> {
        match &self.calibrator {
            None => Ok(Corrected { deployment: nominal.clone(), calibration: None, nominal_rsus: BTreeSet::new() }),
            Some(c) => {
                let calibration = c.calibrate(nominal, beacons);
                let deployment = calibration.applied_to(nominal)?;
                let nominal_exponent = nominal.nominal().exponent().to_bits();
                let nominal_rsus = calibration
                    .fallback_rsus()
                    .filter(|id| nominal.path_loss(*id).exponent().to_bits() == nominal_exponent)
                    .collect();
                Ok(Corrected { deployment, calibration: Some(calibration), nominal_rsus })
            }
        }
    }

    /// A fresh tracker for one vehicle (stages 2 and 4).
    ///
    /// # Errors
    /// As [`Pipeline::new`] (the settings were validated there, so not expected).
    pub fn tracker(&self, corrected: &Corrected) -> Result<PipelineTracker> {
        let coarse = CoarseStage::new(self.config.coarse, self.config.fallback, corrected.nominal_rsus())?;
        let method = self.method();
        let inner = match &self.config.tracking {
            Some(t) => Inner::Filtered(Box::new(Filtered::new(coarse, t.clone(), method)?)),
            None => Inner::Snapshotwise(coarse),
        };
        Ok(PipelineTracker { inner, method, last_coarse: None })
    }

    /// Stages 2 and 4 over the snapshots of every vehicle of a log (see
    /// [`localize_vehicles`](crate::localize_vehicles)), each estimate checked by the
    /// default [`Plausibility`].
    ///
    /// # Errors
    /// A snapshot naming an RSU the deployment lacks.
    pub fn localize(&self, corrected: &Corrected, snapshots: &[Snapshot]) -> Result<Localization> {
        localize_vehicles(&corrected.deployment, snapshots, Some(&Plausibility::default()), || self.tracker(corrected))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pipeline_and_its_tracker_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Pipeline>();
        check::<PipelineTracker>();
        check::<Corrected>();
    }

    #[test]
    fn a_tracker_names_what_its_settings_run() {
        for (config, method) in [
            (PipelineConfig::paper(), MethodId::Cv2xLoca),
            (PipelineConfig::tuned(), MethodId::Cv2xLocaTuned),
            (PipelineConfig::tuned().with_stages(true, false), MethodId::SdpCrsu),
        ] {
            let p = Pipeline::new(config).unwrap();
            let corrected = Corrected { deployment: deployment(), calibration: None, nominal_rsus: BTreeSet::new() };
            assert_eq!(p.tracker(&corrected).unwrap().method(), method);
        }
    }

    #[test]
    fn only_rsus_left_with_the_nominal_exponent_are_nominal() {
        let model = cv2x_rss_model::LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let rsus = (0..3).map(|i| cv2x_rss_model::Rsu {
            id: RsuId::from(i),
            position: cv2x_rss_model::Position::new(60.0 * f64::from(i), 0.0),
        });
        let mut d = Deployment::new(rsus, model).unwrap();
        // RSU 0's row of the RSU table gives its own γ; RSU 1 only its own P0.
        d.set_path_loss(RsuId::from(0), model.with_exponent(3.5).unwrap()).unwrap();
        d.set_path_loss(RsuId::from(1), model.with_p0_dbm(-42.0).unwrap()).unwrap();
        // No beacons: no RSU has an anchor, every one falls back.
        let corrected = Pipeline::new(PipelineConfig::tuned()).unwrap().correct(&d, &[]).unwrap();
        assert_eq!(corrected.nominal_rsus(), [RsuId::from(1), RsuId::from(2)].into_iter().collect());
        // Without stage 3 nothing was corrected, so nothing is flagged.
        let off = Pipeline::new(PipelineConfig::tuned().with_stages(false, true)).unwrap().correct(&d, &[]).unwrap();
        assert!(off.nominal_rsus().is_empty());
    }

    fn deployment() -> Deployment {
        let model = cv2x_rss_model::LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        Deployment::new(
            [cv2x_rss_model::Rsu { id: RsuId::from(0), position: cv2x_rss_model::Position::new(0.0, 0.0) }],
            model,
        )
        .unwrap()
    }
}
