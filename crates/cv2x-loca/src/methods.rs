//! Every localization method behind one constructor: a [`Localizer`] is built from a
//! [`MethodId`] (the one table of methods is [`MethodId::info`]) or from custom
//! [`PipelineConfig`] settings, [`prepared`](Localizer::prepare) for one deployment
//! (stage 3 runs here for the pipelines), and then hands out one [`MethodTracker`] per
//! vehicle. The CLI (`--method`) and the experiment harness drive every method this way.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use cv2x_baselines::{BoxedTracker, MethodInputs};
use cv2x_crsu_correct::{Calibration, CalibrationConfig};
use cv2x_rss_model::{
    Beacon, Deployment, Epoch, Estimate, Family, Localization, MethodId, Needs, Plausibility, Snapshot, TrackPoint,
    Tracker, VehicleId,
};

use crate::config::PipelineConfig;
use crate::drive::{localize_each_vehicle, localize_vehicle};
use crate::error::{Error, Result};
use crate::pipeline::{Corrected, Pipeline, PipelineTracker};
use cv2x_rss_track::{Divergence, MirrorHypothesis, ParticleStart, Road, RssTrackConfig, RssTracker, TrackPrior};

/// The known starts of a [`Localizer`] or a [`Prepared`] method, by vehicle
/// ([`Localizer::with_known_starts`]). Shared: a localizer is cloned per run and a
/// prepared method per thread, and the map may hold one prior per vehicle of a fleet.
pub type KnownStarts = Arc<BTreeMap<VehicleId, TrackPrior>>;

/// Everything a method may need beyond the snapshots.
///
/// Built with [`MethodContext::new`]. Stage 3 (C-RSU) depends only on its settings, the
/// nominal deployment and the beacons, so the context keeps each result it computed and
/// hands it to every later method with the same settings (five of Table III's methods
/// run one of two C-RSU settings on the same beacons; each calibration costs as much as
/// a whole run of the SDP baseline). A result is reused only while `nominal` compares
/// equal and `beacons` is the same allocation, so changing either field recomputes it.
#[derive(Debug, Clone)]
pub struct MethodContext {
    /// The RSUs with the nominal path-loss model (what uncorrected methods are given).
    pub nominal: Deployment,
    /// RSU-to-RSU beacons for the C-RSU stage (may be empty: every RSU then keeps the
    /// nominal γ, flagged `nominal_gamma`).
    pub beacons: Arc<Vec<Beacon>>,
    /// Truth and calibration pairs for the methods that need them.
    pub inputs: MethodInputs,
    /// Stage 3's results so far (shared by the clones of this context).
    corrections: Arc<Mutex<Vec<CachedCorrection>>>,
}

/// One stage-3 result and what it was computed from.
#[derive(Debug)]
struct CachedCorrection {
    settings: CalibrationConfig,
    nominal: Deployment,
    beacons: Arc<Vec<Beacon>>,
    corrected: Corrected,
}

impl MethodContext {
    /// A context for one deployment.
    pub fn new(nominal: Deployment, beacons: Arc<Vec<Beacon>>, inputs: MethodInputs) -> Self {
        MethodContext { nominal, beacons, inputs, corrections: Arc::default() }
    }

    /// Stage 3 of `pipeline` on this context's deployment and beacons: computed once per
    /// C-RSU setting, then cloned.
    fn corrected(&self, pipeline: &Pipeline) -> Result<Corrected> {
        let Some(settings) = pipeline.config().correction else {
            return pipeline.correct(&self.nominal, &self.beacons);
        };
        let matches = |c: &CachedCorrection| {
            c.settings == settings && Arc::ptr_eq(&c.beacons, &self.beacons) && c.nominal == self.nominal
        };
        // A panic elsewhere while the lock was held leaves only complete entries behind
        // (an entry is pushed whole), so a poisoned cache is still valid.
        let lock = || self.corrections.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(hit) = lock().iter().find(|c| matches(c)) {
            return Ok(hit.corrected.clone());
        }
        let corrected = pipeline.correct(&self.nominal, &self.beacons)?;
        lock().push(CachedCorrection {
            settings,
            nominal: self.nominal.clone(),
            beacons: Arc::clone(&self.beacons),
            corrected: corrected.clone(),
        });
        Ok(corrected)
    }
}

/// A method ready to be prepared for a deployment.
#[derive(Debug, Clone)]
pub enum Localizer {
    /// CV2X-LOCA, a preset of it, an ablation, or custom pipeline settings.
    Pipeline(Pipeline),
    /// A comparison method of Table III.
    Baseline(MethodId),
    /// CV2X-LOCA-RSS: the tuned pipeline's C-RSU stage, then the raw-RSS tracker of
    /// `cv2x-rss-track` (the pipeline's coarse and filter stages are not used).
    RawRss {
        /// CV2X-LOCA-RSS, or CV2X-LOCA-RSS-road once a road is given (or asked for:
        /// then [`Localizer::prepare`] refuses to run without one).
        method: MethodId,
        /// The pipeline whose C-RSU stage runs.
        pipeline: Pipeline,
        /// The road as the tracker's lateral prior ([`Localizer::with_road`]), if known.
        road: Option<Road>,
        /// Whether tracks are smoothed ([`Localizer::with_smoothing`]).
        smooth: bool,
        /// The particle-filter start instead of the Gaussian-sum one
        /// ([`Localizer::with_particle_start`]), if asked for.
        particle_start: Option<ParticleStart>,
        /// The mirror hypothesis after the start ([`Localizer::with_mirror_hypothesis`]),
        /// if asked for.
        mirror: Option<MirrorHypothesis>,
        /// The test of each track against the snapshot fixes
        /// ([`Localizer::with_fix_test`]), if asked for.
        fix_test: Option<Divergence>,
        /// The vehicles whose tracks start from a known state
        /// ([`Localizer::with_known_starts`]); empty for none.
        known_starts: KnownStarts,
    },
}

impl Localizer {
    /// The method `method` with its own settings (a pipeline method with its preset).
    ///
    /// # Errors
    /// [`Error::NotSelectable`] for a coarse stage; invalid preset settings (not
    /// expected).
    pub fn new(method: MethodId) -> Result<Self> {
        match method.info().family {
            Family::Baseline => Ok(Localizer::Baseline(method)),
            Family::Pipeline => match PipelineConfig::of(method) {
                Some(config) => Localizer::pipeline(config),
                None => Err(Error::NotSelectable(method)),
            },
            Family::CoarseStage => Err(Error::NotSelectable(method)),
            Family::RawRss => Ok(Localizer::RawRss {
                method,
                pipeline: Pipeline::new(PipelineConfig::tuned())?,
                road: None,
                smooth: false,
                particle_start: None,
                mirror: None,
                fix_test: None,
                known_starts: KnownStarts::default(),
            }),
        }
    }

    /// The pipeline with custom settings; its method is [`PipelineConfig::method`].
    ///
    /// # Errors
    /// An invalid setting of any stage.
    pub fn pipeline(config: PipelineConfig) -> Result<Self> {
        Ok(Localizer::Pipeline(Pipeline::new(config)?))
    }

    /// The same method with the road the vehicles drive on, a prior on their lateral
    /// position (the centre line and half width in the RSU table's frame). Without one,
    /// the readings of an RSU row cannot tell the true position from its mirror image
    /// across the row, off the road (`docs/tracker.md`). CV2X-LOCA-RSS given a road is
    /// CV2X-LOCA-RSS-road: its estimates say that a map was used.
    ///
    /// # Errors
    /// [`Error::RoadNotUsed`] for a method that has no use for a road (every method but
    /// CV2X-LOCA-RSS), so a road is never silently ignored; an invalid road.
    pub fn with_road(mut self, new: Road) -> Result<Self> {
        new.validate()?;
        match &mut self {
            Localizer::RawRss { method, road, .. } => {
                *method = MethodId::Cv2xLocaRssRoad;
                *road = Some(new);
                Ok(self)
            }
            other => Err(Error::RoadNotUsed(other.method())),
        }
    }

    /// The same method with every track started (and restarted) by the particle filter
    /// of `cv2x-rss-track` instead of the Gaussian-sum bank, or not (`None`). It resolves
    /// the cold start's mirror and the power offset's lag mode the bank can settle in, at
    /// about 250 µs per start step, and does worse in the tunnel at 25 km/h
    /// (`docs/tracker.md`, "The particle-filter start"): an option, not the default.
    ///
    /// # Errors
    /// [`Error::ParticleStartNotSupported`] for a method that has no such start (all but
    /// CV2X-LOCA-RSS); invalid particle settings.
    pub fn with_particle_start(mut self, start: Option<ParticleStart>) -> Result<Self> {
        if let Some(s) = &start {
            RssTrackConfig::default().with_particle_start(*s).validate()?;
        }
        match &mut self {
            Localizer::RawRss { particle_start, .. } => {
                *particle_start = start;
                Ok(self)
            }
            other if start.is_some() => Err(Error::ParticleStartNotSupported(other.method())),
            _ => Ok(self),
        }
    }

    /// The same method with the mirror hypothesis of `cv2x-rss-track` on every decided
    /// track, or not (`None`): the track carries its image across the most ambiguous line
    /// of two heard RSUs (the near RSU row, without a map) as a second likelihood-weighted
    /// Gaussian, so the readings can move the weight back when the track has settled on
    /// the wrong side of the row. Without a road it lowers the error at 100 km/h
    /// (RMSE/PCRB 1.50–1.70 to 1.09–1.39) but adds a run above 10 m in three of the 16
    /// measured cases, so by the rule fixed before measuring it is an option, not the
    /// default (`docs/tracker.md`, "Without a map: the mirror across the near RSU row").
    ///
    /// # Errors
    /// [`Error::MirrorHypothesisNotSupported`] for a method that has no such hypothesis
    /// (all but CV2X-LOCA-RSS), so the switch is never silently ignored; invalid mirror
    /// settings.
    pub fn with_mirror_hypothesis(mut self, mirror: Option<MirrorHypothesis>) -> Result<Self> {
        if let Some(m) = &mirror {
            RssTrackConfig::default().with_mirror(*m).validate()?;
        }
        match &mut self {
            Localizer::RawRss { mirror: slot, .. } => {
                *slot = mirror;
                Ok(self)
            }
            other if mirror.is_some() => Err(Error::MirrorHypothesisNotSupported(other.method())),
            _ => Ok(self),
        }
    }

    /// The same method with each decided track tested against the epochs' snapshot
    /// fixes, or not (`None`): a track whose prediction lies outside the χ² gate of the
    /// SDP fix and its CRB on every epoch for the test's duration is restarted, with the
    /// power offset's prior (`cv2x_rss_track::RssTrackConfig::fix_divergence`). It catches a track that
    /// lags the vehicle while its offset estimate absorbs the range error (with on-board
    /// offsets in ±3 dB, the tunnel at 100 km/h: 9.18 to 1.81 × the bound), but on fresh
    /// seeds it adds runs above 10 m at 25 km/h, so by the rule fixed before measuring
    /// it is an option, not the default (`docs/tracker.md`, "Testing the track against
    /// the snapshot fix").
    ///
    /// # Errors
    /// [`Error::FixTestNotSupported`] for a method without the test (all but
    /// CV2X-LOCA-RSS), so the switch is never silently ignored; invalid settings.
    pub fn with_fix_test(mut self, test: Option<Divergence>) -> Result<Self> {
        if test.is_some() {
            RssTrackConfig { fix_divergence: test, ..RssTrackConfig::default() }.validate()?;
        }
        match &mut self {
            Localizer::RawRss { fix_test: slot, .. } => {
                *slot = test;
                Ok(self)
            }
            other if test.is_some() => Err(Error::FixTestNotSupported(other.method())),
            _ => Ok(self),
        }
    }

    /// The same method with the tracks of some vehicles started from a known state
    /// instead of the cold start: each `(vehicle, prior)` is applied to that vehicle's
    /// tracker ([`RssTracker::start_from`]) before its first epoch, so the track
    /// predicts from the prior (the last GNSS fix and velocity before a tunnel) instead
    /// of waiting for an SDP fix and deciding among the start hypotheses. The other
    /// vehicles start cold, as without this call. A later gap, divergence or numerical
    /// reset restarts from the SDP fix as usual, and so does a first epoch more than the
    /// tracker's restart time after the prior.
    ///
    /// One prior per vehicle, holding at or before the vehicle's first epoch (its first
    /// snapshot): a prior after it is an error of the run
    /// ([`Error::KnownStartAfterFirstEpoch`], raised when that vehicle is reached). A
    /// vehicle the log never names is not an error: the log APIs report it
    /// ([`LogSummary::unused_known_starts`](crate::LogSummary::unused_known_starts)),
    /// and [`Prepared::unused_known_starts`] tells for any set of vehicles. The call
    /// replaces the starts of an earlier one; an empty `starts` removes them.
    ///
    /// # Errors
    /// [`Error::KnownStartNotSupported`] for a method that cannot start from a known
    /// state (all but CV2X-LOCA-RSS and CV2X-LOCA-RSS-road), so the starts are never
    /// silently ignored; [`Error::DuplicateKnownStart`] for a vehicle given twice;
    /// [`Error::InvalidKnownStart`], naming the vehicle, for a prior the tracker refuses
    /// (a non-finite value, a covariance that is not symmetric positive definite, an
    /// offset σ ≤ 0). All are checked here, before any log is read.
    pub fn with_known_starts(mut self, starts: impl IntoIterator<Item = (VehicleId, TrackPrior)>) -> Result<Self> {
        let mut map = BTreeMap::new();
        // One tracker with the default settings checks every prior: the checks depend
        // only on whether the state has the power offset, which the facade always keeps.
        let mut check = RssTracker::new(RssTrackConfig::default())?;
        for (vehicle, prior) in starts {
            if !matches!(self, Localizer::RawRss { .. }) {
                return Err(Error::KnownStartNotSupported(self.method()));
            }
            check.start_from(&prior).map_err(|source| Error::InvalidKnownStart { vehicle, source })?;
            if map.insert(vehicle, prior).is_some() {
                return Err(Error::DuplicateKnownStart(vehicle));
            }
        }
        if let Localizer::RawRss { known_starts, .. } = &mut self {
            *known_starts = Arc::new(map);
        }
        Ok(self)
    }

    /// The known starts ([`Localizer::with_known_starts`]; empty for none, and for every
    /// method but CV2X-LOCA-RSS).
    pub fn known_starts(&self) -> &BTreeMap<VehicleId, TrackPrior> {
        match self {
            Localizer::RawRss { known_starts, .. } => known_starts,
            _ => &NO_KNOWN_STARTS,
        }
    }

    /// The same method with fixed-interval smoothing of every track on or off (see
    /// [`Prepared::with_smoothing`], which [`Localizer::prepare`] applies).
    ///
    /// # Errors
    /// [`Error::SmoothingNotSupported`] for a method without a smoother (all but
    /// CV2X-LOCA-RSS).
    pub fn with_smoothing(mut self, on: bool) -> Result<Self> {
        match &mut self {
            Localizer::RawRss { smooth, .. } => {
                *smooth = on;
                Ok(self)
            }
            other if on => Err(Error::SmoothingNotSupported(other.method())),
            _ => Ok(self),
        }
    }

    /// The method that runs (and names the estimates).
    pub fn method(&self) -> MethodId {
        match self {
            Localizer::Pipeline(p) => p.method(),
            Localizer::Baseline(m) => *m,
            Localizer::RawRss { method, .. } => *method,
        }
    }

    /// Checks that `inputs` holds what the method needs (the truth for ML-True,
    /// calibration pairs for GRNN-UKF and CF-LS-UKF, the road for CV2X-LOCA-RSS-road)
    /// before any log is read.
    ///
    /// # Errors
    /// The baseline's `MissingInput` error, naming the flag that supplies the input;
    /// [`Error::MissingRoad`].
    pub fn check_inputs(&self, inputs: &MethodInputs) -> Result<()> {
        match self {
            Localizer::Baseline(m) => cv2x_baselines::build(*m, inputs).map(drop).map_err(Error::from),
            Localizer::RawRss { method, road: None, .. } if method.info().needs == Needs::Road => {
                Err(Error::MissingRoad(*method))
            }
            Localizer::Pipeline(_) | Localizer::RawRss { .. } => Ok(()),
        }
    }

    /// Prepares the method for `context`'s deployment: runs the C-RSU correction of a
    /// pipeline that has it, and checks that a baseline has the inputs it needs, so that
    /// a missing input is an error of the run, not of every vehicle.
    ///
    /// # Errors
    /// A method that needs an input the context lacks (truth, calibration pairs, the
    /// road), or a calibration inconsistent with the deployment.
    pub fn prepare(&self, context: &MethodContext) -> Result<Prepared> {
        let kind = match self {
            Localizer::Pipeline(p) => {
                let corrected = context.corrected(p)?;
                PreparedKind::Pipeline { pipeline: Box::new(p.clone()), corrected }
            }
            Localizer::Baseline(m) => {
                cv2x_baselines::build(*m, &context.inputs)?;
                PreparedKind::Baseline {
                    method: *m,
                    inputs: context.inputs.clone(),
                    deployment: context.nominal.clone(),
                }
            }
            Localizer::RawRss { pipeline: p, road, particle_start, mirror, fix_test, .. } => {
                // The road variant without a road (the only input this family checks).
                self.check_inputs(&context.inputs)?;
                let corrected = context.corrected(p)?;
                let std_errors = corrected
                    .calibration
                    .iter()
                    .flat_map(|c| c.rsus.iter().filter_map(|r| r.std_error.map(|se| (r.rsu, se))))
                    .collect::<Vec<_>>();
                let mut config = RssTrackConfig::default().with_gamma_std_errors(std_errors);
                if let Some(road) = road {
                    config = config.with_road(road.clone());
                }
                if let Some(start) = particle_start {
                    config = config.with_particle_start(*start);
                }
                if let Some(m) = mirror {
                    config = config.with_mirror(*m);
                }
                config.fix_divergence = *fix_test;
                config.validate()?;
                PreparedKind::RawRss { corrected, config: Box::new(config) }
            }
        };
        let smooth = matches!(self, Localizer::RawRss { smooth: true, .. });
        let known_starts = match self {
            Localizer::RawRss { known_starts, .. } => Arc::clone(known_starts),
            _ => KnownStarts::default(),
        };
        Ok(Prepared { kind, plausibility: Some(Plausibility::default()), smooth, known_starts })
    }
}

/// A method prepared for one deployment: hands out a fresh tracker per vehicle, and
/// checks every estimate with its [`Plausibility`] (the default unless changed with
/// [`Prepared::with_plausibility`]).
#[derive(Debug, Clone)]
pub struct Prepared {
    kind: PreparedKind,
    plausibility: Option<Plausibility>,
    /// Whether every vehicle's track is smoothed when it ends ([`Prepared::with_smoothing`]).
    smooth: bool,
    /// The vehicles whose trackers start from a known state
    /// ([`Localizer::with_known_starts`]).
    known_starts: KnownStarts,
}

/// What [`Localizer::known_starts`] lends for a method that cannot have known starts
/// (a static: the other variants hold no map to lend).
static NO_KNOWN_STARTS: BTreeMap<VehicleId, TrackPrior> = BTreeMap::new();

/// What a [`Prepared`] method is.
#[derive(Debug, Clone)]
pub enum PreparedKind {
    /// A pipeline with its stage-3 result.
    Pipeline {
        /// The pipeline (boxed: its settings are large beside the other variants).
        pipeline: Box<Pipeline>,
        /// Its corrected deployment.
        corrected: Corrected,
    },
    /// A comparison method.
    Baseline {
        /// The method.
        method: MethodId,
        /// The inputs it needs.
        inputs: MethodInputs,
        /// The nominal deployment it localizes with.
        deployment: Deployment,
    },
    /// The raw-RSS tracker behind the C-RSU stage.
    RawRss {
        /// The stage-3 result.
        corrected: Corrected,
        /// The tracker's settings (with the γ̂ᵢ standard errors; boxed, they are large).
        config: Box<RssTrackConfig>,
    },
}

impl Prepared {
    /// What the method is (its stage-3 result for a pipeline).
    pub fn kind(&self) -> &PreparedKind {
        &self.kind
    }

    /// The same method with another plausibility check of its estimates, or none.
    ///
    /// # Errors
    /// Invalid settings of the check.
    pub fn with_plausibility(mut self, plausibility: Option<Plausibility>) -> Result<Self> {
        if let Some(p) = &plausibility {
            p.validate()?;
        }
        self.plausibility = plausibility;
        Ok(self)
    }

    /// The same method with fixed-interval smoothing on or off: each vehicle's track is
    /// smoothed (Rauch–Tung–Striebel, `cv2x-rss-track`) over all its readings when the
    /// vehicle's snapshots end, and every smoothed estimate is flagged
    /// [`SMOOTHED`](cv2x_rss_model::EstimateFlags::SMOOTHED). For offline logs: an
    /// estimate then uses later readings, and a vehicle's rows are held in memory until
    /// its last snapshot. The plausibility flag of an estimate is the one of its causal
    /// estimate.
    ///
    /// # Errors
    /// [`Error::SmoothingNotSupported`] for a method without a smoother (all but
    /// CV2X-LOCA-RSS), so the request is never silently ignored.
    pub fn with_smoothing(mut self, smooth: bool) -> Result<Self> {
        if smooth && !matches!(self.kind, PreparedKind::RawRss { .. }) {
            return Err(Error::SmoothingNotSupported(self.method()));
        }
        self.smooth = smooth;
        Ok(self)
    }

    /// Whether tracks are smoothed ([`Prepared::with_smoothing`]).
    pub fn smooths(&self) -> bool {
        self.smooth
    }

    /// The method that names the estimates.
    pub fn method(&self) -> MethodId {
        match &self.kind {
            PreparedKind::Pipeline { pipeline, .. } => pipeline.method(),
            PreparedKind::Baseline { method, .. } => *method,
            PreparedKind::RawRss { config, .. } if config.road.is_some() => MethodId::Cv2xLocaRssRoad,
            PreparedKind::RawRss { .. } => MethodId::Cv2xLocaRss,
        }
    }

    /// The plausibility check of the estimates, if any.
    pub fn plausibility(&self) -> Option<&Plausibility> {
        self.plausibility.as_ref()
    }

    /// The deployment the snapshots are resolved with (C-RSU-corrected for a pipeline
    /// with stage 3).
    pub fn deployment(&self) -> &Deployment {
        match &self.kind {
            PreparedKind::Pipeline { corrected, .. } => &corrected.deployment,
            PreparedKind::Baseline { deployment, .. } => deployment,
            PreparedKind::RawRss { corrected, .. } => &corrected.deployment,
        }
    }

    /// The C-RSU calibration, if stage 3 ran.
    pub fn calibration(&self) -> Option<&Calibration> {
        match &self.kind {
            PreparedKind::Pipeline { corrected, .. } => corrected.calibration.as_ref(),
            PreparedKind::Baseline { .. } => None,
            PreparedKind::RawRss { corrected, .. } => corrected.calibration.as_ref(),
        }
    }

    /// The known starts ([`Localizer::with_known_starts`]), by vehicle.
    pub fn known_starts(&self) -> &BTreeMap<VehicleId, TrackPrior> {
        &self.known_starts
    }

    /// The vehicles with a known start that are not among `vehicles` (those of a log),
    /// in id order: starts that were never applied, for the caller to report.
    pub fn unused_known_starts(&self, vehicles: impl IntoIterator<Item = VehicleId>) -> Vec<VehicleId> {
        let mut unused: std::collections::BTreeSet<VehicleId> = self.known_starts.keys().copied().collect();
        for v in vehicles {
            if unused.is_empty() {
                break;
            }
            unused.remove(&v);
        }
        unused.into_iter().collect()
    }

    /// A fresh tracker for `vehicle`, whose first epoch is at `first_time_s`: started
    /// from the vehicle's known start if it has one ([`Localizer::with_known_starts`]),
    /// else cold, as [`Prepared::tracker`].
    ///
    /// # Errors
    /// [`Error::KnownStartAfterFirstEpoch`] for a known start later than
    /// `first_time_s`; [`Error::InvalidKnownStart`] (checked by
    /// [`Localizer::with_known_starts`], so not expected); as [`Prepared::tracker`].
    pub fn tracker_for(&self, vehicle: VehicleId, first_time_s: f64) -> Result<MethodTracker> {
        let mut tracker = self.tracker()?;
        if let (Some(prior), MethodTracker::RawRss(t)) = (self.known_starts.get(&vehicle), &mut tracker) {
            if prior.time_s > first_time_s {
                return Err(Error::KnownStartAfterFirstEpoch {
                    vehicle,
                    start_s: prior.time_s,
                    first_epoch_s: first_time_s,
                });
            }
            t.start_from(prior).map_err(|source| Error::InvalidKnownStart { vehicle, source })?;
        }
        Ok(tracker)
    }

    /// A fresh tracker for one vehicle, started cold (see [`Prepared::tracker_for`] for
    /// one that applies the vehicle's known start).
    ///
    /// # Errors
    /// The method's construction errors (checked once by [`Localizer::prepare`], so not
    /// expected).
    pub fn tracker(&self) -> Result<MethodTracker> {
        Ok(match &self.kind {
            PreparedKind::Pipeline { pipeline, corrected } => MethodTracker::Pipeline(pipeline.tracker(corrected)?),
            PreparedKind::Baseline { method, inputs, .. } => {
                MethodTracker::Baseline(cv2x_baselines::build(*method, inputs)?)
            }
            PreparedKind::RawRss { config, .. } if self.smooth => {
                MethodTracker::RawRss(RssTracker::with_history((**config).clone())?)
            }
            PreparedKind::RawRss { config, .. } => MethodTracker::RawRss(RssTracker::new((**config).clone())?),
        })
    }

    /// Localizes the snapshots of one vehicle with a fresh tracker (started from the
    /// vehicle's known start, if it has one: the vehicle of the first snapshot).
    ///
    /// # Errors
    /// A snapshot naming an RSU the deployment lacks; as [`Prepared::tracker_for`].
    pub fn localize_vehicle<'a>(&self, snapshots: impl IntoIterator<Item = &'a Snapshot>) -> Result<Localization> {
        let snapshots: Vec<&Snapshot> = snapshots.into_iter().collect();
        let mut tracker = match snapshots.first() {
            Some(s) => {
                let first = snapshots.iter().map(|s| s.time_s).fold(f64::INFINITY, f64::min);
                self.tracker_for(s.vehicle, first)?
            }
            None => self.tracker()?,
        };
        let mut out = localize_vehicle(&mut tracker, self.deployment(), snapshots, self.plausibility())?;
        tracker.smooth_points(out.points.iter_mut())?;
        Ok(out)
    }

    /// Localizes every vehicle of `snapshots`, one fresh tracker each (started from the
    /// vehicle's known start, if it has one). Known starts of vehicles `snapshots` does
    /// not hold are not applied: [`Prepared::unused_known_starts`] names them.
    ///
    /// # Errors
    /// A snapshot naming an RSU the deployment lacks; as [`Prepared::tracker_for`].
    pub fn localize(&self, snapshots: &[Snapshot]) -> Result<Localization> {
        if !self.smooth {
            return localize_each_vehicle(self.deployment(), snapshots, self.plausibility(), |vehicle, first| {
                self.tracker_for(vehicle, first)
            });
        }
        let mut by_vehicle: std::collections::BTreeMap<_, Vec<&Snapshot>> = std::collections::BTreeMap::new();
        for s in snapshots {
            by_vehicle.entry(s.vehicle).or_default().push(s);
        }
        let mut all = Localization::default();
        for snaps in by_vehicle.values() {
            all.extend(self.localize_vehicle(snaps.iter().copied())?);
        }
        Ok(all)
    }
}

/// The tracker of any method, with the facade's error type.
pub enum MethodTracker {
    /// A pipeline's.
    Pipeline(PipelineTracker),
    /// A comparison method's.
    Baseline(BoxedTracker),
    /// CV2X-LOCA-RSS's.
    RawRss(RssTracker),
}

impl MethodTracker {
    /// Replaces `points` — this tracker's estimates of one vehicle, in order — by the
    /// fixed-interval smoothed ones, flagged `SMOOTHED`. Nothing happens for a tracker
    /// built without history ([`Prepared::with_smoothing`] off).
    ///
    /// # Errors
    /// [`Error::SmoothingMismatch`] if the smoother's states do not line up with the
    /// points one to one in time (an internal invariant).
    pub fn smooth_points<'a>(&self, points: impl Iterator<Item = &'a mut TrackPoint>) -> Result<()> {
        let MethodTracker::RawRss(t) = self else { return Ok(()) };
        let Some(smoothed) = t.smoothed() else { return Ok(()) };
        let points: Vec<&mut TrackPoint> = points.collect();
        let Some(vehicle) = points.first().map(|p| p.vehicle) else { return Ok(()) };
        if points.len() != smoothed.len() {
            let detail = format!("{} smoothed states for {} estimates", smoothed.len(), points.len());
            return Err(Error::SmoothingMismatch { vehicle, detail });
        }
        for (p, s) in points.into_iter().zip(smoothed) {
            if (p.estimate.time_s - s.time_s).abs() > 1e-9 {
                let detail = format!("a smoothed state at {} s for the estimate at {} s", s.time_s, p.estimate.time_s);
                return Err(Error::SmoothingMismatch { vehicle, detail });
            }
            p.estimate.position = s.position;
            p.estimate.covariance = Some(s.covariance);
            p.estimate.flags |= cv2x_rss_model::EstimateFlags::SMOOTHED;
        }
        Ok(())
    }
}

impl std::fmt::Debug for MethodTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MethodTracker::Pipeline(t) => f.debug_tuple("Pipeline").field(t).finish(),
            // A boxed baseline is opaque: its method names it.
            MethodTracker::Baseline(t) => f.debug_tuple("Baseline").field(&t.method()).finish(),
            MethodTracker::RawRss(t) => f.debug_tuple("RawRss").field(t).finish(),
        }
    }
}

impl Tracker for MethodTracker {
    type Error = Error;

    fn method(&self) -> MethodId {
        match self {
            MethodTracker::Pipeline(t) => t.method(),
            MethodTracker::Baseline(t) => t.method(),
            MethodTracker::RawRss(t) => t.method(),
        }
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        match self {
            MethodTracker::Pipeline(t) => t.step(epoch),
            MethodTracker::Baseline(t) => Ok(t.step(epoch)?),
            MethodTracker::RawRss(t) => Ok(t.step(epoch)?),
        }
    }

    fn reset(&mut self) {
        match self {
            MethodTracker::Pipeline(t) => t.reset(),
            MethodTracker::Baseline(t) => t.reset(),
            MethodTracker::RawRss(t) => t.reset(),
        }
    }

    fn last_coarse(&self) -> Option<&Estimate> {
        match self {
            MethodTracker::Pipeline(t) => t.last_coarse(),
            MethodTracker::Baseline(t) => t.last_coarse(),
            MethodTracker::RawRss(t) => t.last_coarse(),
        }
    }
}

/// Localizes every vehicle of `snapshots` with `method` (its own settings).
///
/// # Errors
/// As [`Localizer::new`], [`Localizer::prepare`] and [`Prepared::localize`].
pub fn localize(method: MethodId, context: &MethodContext, snapshots: &[Snapshot]) -> Result<Localization> {
    Localizer::new(method)?.prepare(context)?.localize(snapshots)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_selectable_method_builds_and_coarse_stages_do_not() {
        for m in MethodId::ALL {
            let built = Localizer::new(m);
            if m.info().family == Family::CoarseStage {
                assert!(matches!(built, Err(Error::NotSelectable(x)) if x == m));
            } else {
                assert_eq!(built.unwrap().method(), m);
            }
        }
    }
}
