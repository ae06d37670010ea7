//! The four-stage CV2X-LOCA pipeline: C-RSU correction → coarse SDP fix → UKF, over
//! snapshots matched by stage 1 (`data-match`).
//!
//! Each stage after matching can be switched off, which gives the ablations the paper's
//! argument rests on ([`Variant`]): the SDP alone, SDP + C-RSU, SDP + UKF, and the full
//! pipeline.
//!
//! # Fallbacks
//! When the coarse SDP fix of an epoch fails (Clarabel does not reach `Solved` or
//! `AlmostSolved`, or the readings are unusable):
//! - with the filter on, the default [`Fallback::PredictOnly`] lets the filter predict
//!   through the epoch (flag `predict_only`), exactly as for an epoch with fewer than three
//!   RSUs;
//! - [`Fallback::WeightedCentroid`] replaces the failed fix by the weighted centroid
//!   (WCL, always defined for three or more readings), flagged `fallback`, and named in
//!   the output's `method` column when no filter follows. It is the default without the
//!   filter, so that every locatable epoch gets a position.

use std::collections::BTreeSet;

use cv2x_baselines::{Wcl, WclConfig};
use cv2x_crsu_correct::{Calibration, CalibrationConfig, Calibrator};
use cv2x_rss_model::{
    Beacon, Deployment, Epoch, Estimate, EstimateFlags, MacAddress, PositionEstimator, RsuId, Snapshot, Tracker,
};
use cv2x_sdp_coarse::{SdpConfig, SdpEstimator};
use cv2x_ukf_track::{Coarse, Filtered, TrackerConfig};
use rayon::prelude::*;

use crate::error::{Error, Result};

/// What to do when the coarse fix of an epoch fails (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fallback {
    /// No replacement fix: the filter predicts (the default with the filter on). Without
    /// the filter, the epoch gets no position and is reported as skipped.
    #[default]
    PredictOnly,
    /// The weighted centroid of the RSUs heard (WCL with g = 1), flagged `fallback`.
    WeightedCentroid,
}

/// The stages that are switched on: the full pipeline and its ablations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Variant {
    /// All four stages: CV2X-LOCA.
    Full,
    /// The coarse SDP fix with the nominal γ, nothing else.
    SdpOnly,
    /// The coarse fix with C-RSU-corrected exponents, no filter.
    SdpCrsu,
    /// The coarse fix with the nominal γ, filtered by the UKF.
    SdpUkf,
}

impl Variant {
    /// Every variant, full pipeline first.
    pub const ALL: [Variant; 4] = [Variant::Full, Variant::SdpOnly, Variant::SdpCrsu, Variant::SdpUkf];

    /// The name printed in tables and in the `method` column.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Full => "CV2X-LOCA",
            Variant::SdpOnly => "SDP",
            Variant::SdpCrsu => "SDP+C-RSU",
            Variant::SdpUkf => "SDP+UKF",
        }
    }

    /// The variant of that name (as printed by [`Variant::name`], case-insensitive).
    pub fn from_name(name: &str) -> Option<Variant> {
        Variant::ALL.into_iter().find(|v| v.name().eq_ignore_ascii_case(name))
    }

    /// Whether the C-RSU correction (stage 3) runs.
    pub fn corrects(self) -> bool {
        matches!(self, Variant::Full | Variant::SdpCrsu)
    }

    /// Whether the UKF (stage 4) runs.
    pub fn filters(self) -> bool {
        matches!(self, Variant::Full | Variant::SdpUkf)
    }
}

/// The settings of every stage after matching.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineConfig {
    /// Stage 3: the C-RSU calibration, or `None` to use the nominal γ everywhere.
    pub correction: Option<CalibrationConfig>,
    /// Stage 2: the coarse SDP estimator.
    pub coarse: SdpConfig,
    /// Stage 4: the trajectory filter, or `None` to output the coarse fixes.
    pub tracking: Option<TrackerConfig>,
    /// What replaces a failed coarse fix.
    pub fallback: Fallback,
}

impl PipelineConfig {
    /// The paper's settings: C-RSU correction by Eq. 20–21 (per-anchor ratio, averaged),
    /// the ℓ∞ SDP of Eq. 14, and the UKF with the `paper` reading of Eq. 28
    /// ([`TrackerConfig::paper`]).
    pub fn paper() -> Self {
        PipelineConfig {
            correction: Some(CalibrationConfig {
                method: cv2x_crsu_correct::Method::PaperAverage,
                ..Default::default()
            }),
            coarse: SdpConfig::default(),
            tracking: Some(TrackerConfig::paper()),
            fallback: Fallback::PredictOnly,
        }
    }

    /// The project's recommended settings: least-squares C-RSU correction (the
    /// maximum-likelihood γ̂ᵢ, see `crsu-correct`), the ℓ∞ SDP, and the UKF with process
    /// noise from the physics of lane changes ([`TrackerConfig::cvlc`]).
    pub fn tuned() -> Self {
        PipelineConfig {
            correction: Some(CalibrationConfig::default()),
            coarse: SdpConfig::default(),
            tracking: Some(TrackerConfig::cvlc()),
            fallback: Fallback::PredictOnly,
        }
    }

    /// These settings with only the stages of `variant` switched on. A stage switched
    /// off is dropped; one switched on keeps its settings here, or gets the defaults of
    /// [`PipelineConfig::tuned`] if it had none. Without the filter the fallback becomes
    /// [`Fallback::WeightedCentroid`] unless it already was.
    pub fn with_variant(mut self, variant: Variant) -> Self {
        let tuned = PipelineConfig::tuned();
        self.correction = if variant.corrects() { self.correction.or(tuned.correction) } else { None };
        self.tracking = if variant.filters() { self.tracking.or(tuned.tracking) } else { None };
        if self.tracking.is_none() {
            self.fallback = Fallback::WeightedCentroid;
        }
        self
    }

    /// The variant these settings run.
    pub fn variant(&self) -> Variant {
        match (self.correction.is_some(), self.tracking.is_some()) {
            (true, true) => Variant::Full,
            (false, false) => Variant::SdpOnly,
            (true, false) => Variant::SdpCrsu,
            (false, true) => Variant::SdpUkf,
        }
    }
}

impl Default for PipelineConfig {
    /// [`PipelineConfig::paper`].
    fn default() -> Self {
        PipelineConfig::paper()
    }
}

/// The outcome of the coarse SDP solve of an epoch, as written in the track's `status`
/// column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoarseStatus {
    /// Clarabel reached `Solved`.
    Solved,
    /// Clarabel reached `AlmostSolved`: the fix is used and flagged.
    AlmostSolved,
    /// The solve failed (the fallback, if any, produced the coarse fix).
    Failed,
    /// No solve: fewer than three RSUs, or the method has no coarse stage.
    None,
}

impl CoarseStatus {
    /// The lower-case name used in output files.
    pub fn name(self) -> &'static str {
        match self {
            CoarseStatus::Solved => "solved",
            CoarseStatus::AlmostSolved => "almost_solved",
            CoarseStatus::Failed => "failed",
            CoarseStatus::None => "none",
        }
    }

    fn of(estimate: &Estimate) -> CoarseStatus {
        if estimate.flags.contains(EstimateFlags::FALLBACK) {
            CoarseStatus::Failed
        } else if estimate.flags.contains(EstimateFlags::ALMOST_SOLVED) {
            CoarseStatus::AlmostSolved
        } else {
            CoarseStatus::Solved
        }
    }
}

/// Stage 2 with its fallback: the SDP fix of an epoch, flagged `nominal_gamma` when one
/// of its RSUs kept the nominal exponent for want of a C-RSU anchor.
#[derive(Debug, Clone)]
pub struct CoarseEstimator {
    sdp: SdpEstimator,
    fallback: Option<Wcl>,
    nominal_rsus: BTreeSet<RsuId>,
}

impl CoarseEstimator {
    /// The name of the coarse fixes.
    pub const NAME: &'static str = "SDP";

    /// The coarse estimator of `config`; `nominal_rsus` are the RSUs that fell back to
    /// the nominal γ in stage 3 (empty when stage 3 is off: then nothing is flagged,
    /// since nothing was corrected).
    ///
    /// # Errors
    /// An invalid SDP configuration.
    pub fn new(config: &PipelineConfig, nominal_rsus: BTreeSet<RsuId>) -> Result<Self> {
        let fallback = match config.fallback {
            Fallback::PredictOnly => None,
            Fallback::WeightedCentroid => Some(Wcl::new(WclConfig::default())?),
        };
        Ok(CoarseEstimator { sdp: SdpEstimator::new(config.coarse)?, fallback, nominal_rsus })
    }

    fn flag_nominal(&self, epoch: &Epoch, mut e: Estimate) -> Estimate {
        if epoch.observations.iter().any(|o| self.nominal_rsus.contains(&o.rsu)) {
            e.flags |= EstimateFlags::NOMINAL_GAMMA;
        }
        e
    }
}

impl PositionEstimator for CoarseEstimator {
    type Error = Error;

    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        let fix = match self.sdp.solve(epoch) {
            Ok(fix) => fix.to_estimate(Self::NAME),
            Err(sdp_error) => match &self.fallback {
                // Too few readings is not a solver failure: nothing to fall back to.
                Some(wcl) if epoch.is_locatable() => {
                    let mut e = wcl.estimate(epoch)?;
                    e.flags |= EstimateFlags::FALLBACK;
                    e.method = Wcl::NAME;
                    e
                }
                _ => return Err(sdp_error.into()),
            },
        };
        Ok(self.flag_nominal(epoch, fix))
    }
}

/// The result of stage 3: the deployment the coarse stage uses, and the calibration
/// that produced it (if the stage ran).
#[derive(Debug, Clone)]
pub struct Corrected {
    /// The deployment with per-RSU exponents set (or the nominal one, unchanged).
    pub deployment: Deployment,
    /// The per-RSU calibration, `None` when stage 3 is off.
    pub calibration: Option<Calibration>,
}

impl Corrected {
    /// The RSUs that kept the nominal γ although stage 3 ran.
    pub fn nominal_rsus(&self) -> BTreeSet<RsuId> {
        self.calibration.as_ref().map(|c| c.fallback_rsus().collect()).unwrap_or_default()
    }
}

/// The pipeline's [`Tracker`] for one vehicle: the coarse estimator, filtered or not.
#[derive(Debug)]
pub struct PipelineTracker {
    inner: Inner,
    name: &'static str,
    last_coarse: Option<Estimate>,
}

#[derive(Debug)]
enum Inner {
    Filtered(Box<Filtered<CoarseEstimator>>),
    Snapshotwise(CoarseEstimator),
}

impl PipelineTracker {
    /// The last epoch's coarse fix (possibly a fallback), if there was one.
    pub fn last_coarse(&self) -> Option<&Estimate> {
        self.last_coarse.as_ref()
    }
}

impl Tracker for PipelineTracker {
    type Error = Error;

    fn name(&self) -> &'static str {
        self.name
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        match &mut self.inner {
            Inner::Filtered(f) => {
                let out = f.step(epoch);
                self.last_coarse = match f.last_coarse() {
                    Coarse::Fix(e) | Coarse::Unusable(e) => Some(e.clone()),
                    Coarse::None | Coarse::NotLocatable | Coarse::Failed(_) => None,
                };
                Ok(out?)
            }
            Inner::Snapshotwise(c) => {
                self.last_coarse = None;
                let mut e = c.estimate(epoch)?;
                self.last_coarse = Some(e.clone());
                if !e.flags.contains(EstimateFlags::FALLBACK) {
                    e.method = self.name;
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
}

/// One output row: a vehicle's estimate at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackPoint {
    /// The vehicle.
    pub mac: MacAddress,
    /// The final estimate (its `method` names a fallback if one produced it).
    pub estimate: Estimate,
    /// The coarse fix of this instant, if the method has a coarse stage and it ran.
    pub coarse: Option<Estimate>,
    /// The coarse solve's outcome.
    pub coarse_status: CoarseStatus,
    /// The RSUs heard at this instant, by id.
    pub rsus: Vec<RsuId>,
}

/// An instant that produced no position, with the reason (nothing is dropped silently).
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// The vehicle.
    pub mac: MacAddress,
    /// The instant (s).
    pub time_s: f64,
    /// Why there is no position (e.g. no fix yet to start the track from).
    pub reason: String,
}

/// The tracks of every vehicle of a log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Localization {
    /// The estimates, sorted by vehicle then time.
    pub points: Vec<TrackPoint>,
    /// The instants without a position.
    pub skipped: Vec<Skipped>,
}

/// A tracker that can tell the coarse fix behind its last estimate (the pipeline's), or
/// not (the baselines, through [`NoCoarse`]).
pub trait ReportsCoarse: Tracker {
    /// The coarse fix of the last step, if any.
    fn coarse(&self) -> Option<&Estimate>;
}

impl ReportsCoarse for PipelineTracker {
    fn coarse(&self) -> Option<&Estimate> {
        self.last_coarse()
    }
}

/// Wraps a tracker without a coarse stage (any baseline) for [`localize_with`].
#[derive(Debug)]
pub struct NoCoarse<T>(pub T);

impl<T: Tracker> Tracker for NoCoarse<T> {
    type Error = T::Error;
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn step(&mut self, epoch: &Epoch) -> std::result::Result<Estimate, T::Error> {
        self.0.step(epoch)
    }
    fn reset(&mut self) {
        self.0.reset();
    }
}

impl<T: Tracker> ReportsCoarse for NoCoarse<T> {
    fn coarse(&self) -> Option<&Estimate> {
        None
    }
}

/// Runs one fresh tracker per vehicle over the snapshots of a log.
///
/// Snapshots are grouped by MAC and sorted by time (a stable sort: the matcher's order
/// within an instant is kept); vehicles are processed in parallel with rayon, each by
/// its own tracker from `make`, and the results are collected in MAC order, so the
/// output does not depend on the number of threads.
///
/// # Errors
/// A snapshot naming an RSU the deployment lacks, or a failure of `make`. A tracker's
/// error on one epoch is not an error of the whole run: that instant is [`Skipped`].
pub fn localize_with<T, F>(deployment: &Deployment, snapshots: &[Snapshot], make: F) -> Result<Localization>
where
    T: ReportsCoarse,
    F: Fn() -> Result<T> + Sync,
{
    let mut by_vehicle: std::collections::BTreeMap<MacAddress, Vec<&Snapshot>> = Default::default();
    for s in snapshots {
        by_vehicle.entry(s.mac).or_default().push(s);
    }
    let vehicles: Vec<(MacAddress, Vec<&Snapshot>)> = by_vehicle.into_iter().collect();
    let per_vehicle: Vec<Result<Localization>> = vehicles
        .into_par_iter()
        .map(|(mac, mut snaps)| {
            snaps.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
            let mut tracker = make()?;
            let mut out = Localization::default();
            for s in snaps {
                let epoch = deployment.resolve(s)?;
                match tracker.step(&epoch) {
                    Ok(estimate) => {
                        let coarse = tracker.coarse().cloned();
                        let coarse_status = coarse.as_ref().map_or(CoarseStatus::None, CoarseStatus::of);
                        let rsus = s.readings.iter().map(|r| r.rsu).collect();
                        out.points.push(TrackPoint { mac, estimate, coarse, coarse_status, rsus });
                    }
                    Err(e) => out.skipped.push(Skipped { mac, time_s: s.time_s, reason: e.to_string() }),
                }
            }
            Ok(out)
        })
        .collect();
    let mut all = Localization::default();
    for v in per_vehicle {
        let v = v?;
        all.points.extend(v.points);
        all.skipped.extend(v.skipped);
    }
    Ok(all)
}

/// The CV2X-LOCA pipeline (stages 2–4; stage 1 is [`data_match`]).
///
/// # Examples
/// ```
/// use cv2x_loca::{Pipeline, PipelineConfig, Variant};
/// use cv2x_rss_model::{Deployment, LogDistance, MacAddress, Position, Reading, Rsu, RsuId, Snapshot};
///
/// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
/// let rsus: Vec<Rsu> = (0..6)
///     .map(|i| Rsu { id: RsuId(i), position: Position::new(60.0 * f64::from(i / 2), if i % 2 == 0 { -1.0 } else { 15.0 }) })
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
///             .map(|r| Reading { rsu: r.id, rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &r.position)) })
///             .collect();
///         Snapshot { mac: MacAddress::simulated(1), time_s: t, readings }
///     })
///     .collect();
///
/// // The SDP alone recovers noise-free positions exactly.
/// let pipeline = Pipeline::new(PipelineConfig::paper().with_variant(Variant::SdpOnly))?;
/// let corrected = pipeline.correct(&deployment, &[])?;
/// let track = pipeline.localize(&corrected, &snapshots)?;
/// assert_eq!(track.points.len(), 10);
/// assert!(nalgebra::distance(&track.points[3].estimate.position, &Position::new(41.0, 5.0)) < 1e-4);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Pipeline {
    config: PipelineConfig,
    calibrator: Option<Calibrator>,
    name: Option<&'static str>,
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
        Ok(Pipeline { config, calibrator, name: None })
    }

    /// The settings.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The name of the estimates (`CV2X-LOCA`, or an ablation's name, unless renamed
    /// with [`Pipeline::named`]).
    pub fn name(&self) -> &'static str {
        self.name.unwrap_or_else(|| self.config.variant().name())
    }

    /// The same pipeline naming its estimates `name` (for settings shown side by side,
    /// e.g. `CV2X-LOCA-tuned`).
    pub fn named(mut self, name: &'static str) -> Self {
        self.name = Some(name);
        self
    }

    /// Stage 3: per-RSU exponents from the beacons (Eq. 17–21), applied to a copy of
    /// `nominal`. With the stage off, `nominal` is returned unchanged.
    ///
    /// # Errors
    /// Applying the calibration fails only for an inconsistent deployment.
    pub fn correct(&self, nominal: &Deployment, beacons: &[Beacon]) -> Result<Corrected> {
        match &self.calibrator {
            None => Ok(Corrected { deployment: nominal.clone(), calibration: None }),
            Some(c) => {
                let calibration = c.calibrate(nominal, beacons);
                let deployment = calibration.applied_to(nominal)?;
                Ok(Corrected { deployment, calibration: Some(calibration) })
            }
        }
    }

    /// A fresh tracker for one vehicle (stages 2 and 4).
    ///
    /// # Errors
    /// As [`Pipeline::new`] (the settings were validated there, so not expected).
    pub fn tracker(&self, corrected: &Corrected) -> Result<PipelineTracker> {
        let coarse = CoarseEstimator::new(&self.config, corrected.nominal_rsus())?;
        let name = self.name();
        let inner = match &self.config.tracking {
            Some(t) => Inner::Filtered(Box::new(Filtered::new(coarse, t.clone(), name)?)),
            None => Inner::Snapshotwise(coarse),
        };
        Ok(PipelineTracker { inner, name, last_coarse: None })
    }

    /// Stages 2 and 4 over the snapshots of every vehicle of a log (see [`localize_with`]).
    ///
    /// # Errors
    /// A snapshot naming an RSU the deployment lacks.
    pub fn localize(&self, corrected: &Corrected, snapshots: &[Snapshot]) -> Result<Localization> {
        localize_with(&corrected.deployment, snapshots, || self.tracker(corrected))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::{LogDistance, Observation, Position};

    fn epoch(n: u32) -> Epoch {
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let truth = Position::new(12.0, 4.0);
        let observations = (0..n)
            .map(|i| {
                let rsu_position = Position::new(30.0 * f64::from(i), if i % 2 == 0 { 0.0 } else { 16.0 });
                let rssi_dbm = model.mean_rssi_dbm(nalgebra::distance(&truth, &rsu_position));
                Observation { rsu: RsuId(i), rsu_position, rssi_dbm, path_loss: model }
            })
            .collect();
        Epoch { mac: MacAddress::simulated(1), time_s: 0.0, observations }
    }

    #[test]
    fn variants_switch_the_stages_they_name() {
        for v in Variant::ALL {
            let c = PipelineConfig::paper().with_variant(v);
            assert_eq!(c.variant(), v);
            assert_eq!(Variant::from_name(v.name()), Some(v));
            assert_eq!(c.tracking.is_some(), v.filters());
            assert_eq!(c.correction.is_some(), v.corrects());
        }
        assert_eq!(PipelineConfig::paper().with_variant(Variant::SdpOnly).fallback, Fallback::WeightedCentroid);
        assert_eq!(PipelineConfig::paper().with_variant(Variant::Full).fallback, Fallback::PredictOnly);
    }

    #[test]
    fn a_failed_sdp_fix_falls_back_to_the_weighted_centroid_and_says_so() {
        // One interior-point iteration cannot reach `Solved`: the SDP fails for sure.
        let mut config = PipelineConfig::paper().with_variant(Variant::SdpOnly);
        config.coarse.max_iterations = 1;
        let coarse = CoarseEstimator::new(&config, BTreeSet::new()).unwrap();
        let e = coarse.estimate(&epoch(3)).unwrap();
        assert!(e.flags.contains(EstimateFlags::FALLBACK));
        assert_eq!(e.method, Wcl::NAME);
        // The weighted centroid lies inside the RSUs' hull, x in [0, 60].
        assert!(e.position.x > 0.0 && e.position.x < 60.0 && e.position.y > 0.0 && e.position.y < 16.0);
        assert_eq!(CoarseStatus::of(&e), CoarseStatus::Failed);

        // Without a fallback the failure is an error, never a NaN position.
        config.fallback = Fallback::PredictOnly;
        let strict = CoarseEstimator::new(&config, BTreeSet::new()).unwrap();
        assert!(matches!(strict.estimate(&epoch(3)), Err(Error::Coarse(_))));
    }

    #[test]
    fn an_unusable_epoch_is_an_error_not_a_nan_position() {
        let config = PipelineConfig::paper().with_variant(Variant::SdpOnly);
        let coarse = CoarseEstimator::new(&config, BTreeSet::new()).unwrap();
        let mut bad = epoch(3);
        bad.observations[0].rssi_dbm = f64::NAN;
        assert!(coarse.estimate(&bad).is_err());
        let good = coarse.estimate(&epoch(3)).unwrap();
        assert_eq!(good.method, CoarseEstimator::NAME);
        assert!(!good.flags.contains(EstimateFlags::FALLBACK));
        assert_eq!(CoarseStatus::of(&good), CoarseStatus::Solved);
        assert!(nalgebra::distance(&good.position, &Position::new(12.0, 4.0)) < 1e-4);
    }

    #[test]
    fn fixes_using_an_uncorrected_rsu_are_flagged() {
        let config = PipelineConfig::paper();
        let coarse = CoarseEstimator::new(&config, [RsuId(2)].into_iter().collect()).unwrap();
        assert!(coarse.estimate(&epoch(3)).unwrap().flags.contains(EstimateFlags::NOMINAL_GAMMA));
        let clean = CoarseEstimator::new(&config, [RsuId(7)].into_iter().collect()).unwrap();
        assert!(!clean.estimate(&epoch(3)).unwrap().flags.contains(EstimateFlags::NOMINAL_GAMMA));
    }

    #[test]
    fn the_pipeline_and_its_tracker_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Pipeline>();
        check::<PipelineTracker>();
        check::<Localization>();
    }
}
