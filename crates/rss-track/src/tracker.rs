//! [`RssTracker`]: the raw-RSS tracker of one vehicle, a [`Tracker`] over its epochs.
//!
//! # One step
//! 1. **Start** (no track, or a restart): at the first epoch with at least three
//!    readings, the ℓ∞ SDP fix of Eq. 14 (`cv2x-sdp-coarse`; a weighted centroid if the
//!    solver fails) gives the position, with zero velocity and the prior
//!    [`InitialSigma`](crate::InitialSigma); the power offset starts at 0 ± its prior σ,
//!    or keeps its estimate on a restart (it belongs to the vehicle, not to the track).
//!    The same epoch's readings then update this prior. Flag `initialised` (and
//!    `restarted` for every start but the first; `fallback` when the centroid was used).
//!    A track given a known state ([`RssTracker::start_from`]) skips this start; a
//!    restart after a gap keeps the along-road speed with
//!    [`RssTrackConfig::keep_velocity_across_gaps`].
//! 2. **Predict** with the constant-velocity DWNA model (Eq. 22–24) over the time since
//!    the last epoch; with a road ([`RssTrackConfig::align_to_road`]) its noise along and
//!    across the road and its velocity turning with the road's curves.
//! 3. **Update** on the epoch's raw readings (at least
//!    [`RssTrackConfig::min_readings`]) with the robust iterated EKF of
//!    [`filter`](crate::filter); epochs with fewer are predict-only (flag `predict_only`).
//! 4. **Mirror** (opt-in, [`RssTrackConfig::mirror`]): a decided track gets its image
//!    across the most ambiguous line of two heard RSUs that keeps its course as a second,
//!    likelihood-weighted Gaussian ([`crate::mirror`]); while the pair lives a step
//!    reports the mixture's moments or the heavier component
//!    ([`crate::MirrorEstimate`]).
//! 5. **Guard**: a covariance that is not positive definite after a prediction or an
//!    update resets the track, which restarts from the SDP fix (STYLE rule 29); so does a track without an update for
//!    [`RssTrackConfig::restart_gap_s`], or one whose innovations fail the χ² test for
//!    [`Divergence::duration_s`](crate::Divergence::duration_s).
#![allow(non_snake_case)]

use std::collections::BTreeMap;

use cv2x_rss_model::{Epoch, Error, Estimate, EstimateFlags, MethodId, Position, PositionEstimator, Result, Tracker};
use cv2x_sdp_coarse::SdpEstimator;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

use crate::config::{MirrorEstimate, RssTrackConfig};
use crate::filter::{Gaussian, UpdateSettings, predict_along, update};
use crate::model::{OFFSET, has_offset, linearise, road_transition, road_turn};
use crate::particle::{Cloud, StartPrior};
use crate::smoother::{Step, smooth};

/// Counters of what a tracker did (for diagnostics and the harness).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrackStats {
    /// Measurement updates.
    pub updates: u64,
    /// Predict-only steps.
    pub predict_only: u64,
    /// Track starts, the first included.
    pub starts: u64,
    /// Starts from a known state ([`RssTracker::start_from`]; counted in `starts` too).
    pub prior_starts: u64,
    /// Restarts after a gap longer than the restart time.
    pub gap_restarts: u64,
    /// Restarts after the divergence test failed for its duration.
    pub divergence_restarts: u64,
    /// Of those, the restarts fired by the test against the snapshot fix
    /// ([`RssTrackConfig::fix_divergence`]).
    pub fix_divergence_restarts: u64,
    /// Resets because a covariance stopped being positive definite.
    pub covariance_resets: u64,
    /// Starts from the weighted centroid because the SDP failed.
    pub centroid_starts: u64,
    /// Readings down-weighted by the Huber likelihood.
    pub downweighted_readings: u64,
    /// Steps run by the particle-filter start ([`crate::ParticleStart`]).
    pub particle_steps: u64,
    /// Hand-overs of a particle cloud to the iterated EKF because it passed the
    /// Gaussian test ([`crate::particle`]).
    pub particle_handovers: u64,
    /// Hand-overs because the particle filter ran for its longest duration.
    pub particle_timeouts: u64,
}

/// Why the track (re)starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Start {
    First,
    Gap,
    Divergence,
    Reset,
}

/// One hypothesis of the Gaussian-sum start: a log-weight and a Gaussian.
#[derive(Debug, Clone, Copy)]
struct Component<const D: usize> {
    log_weight: f64,
    g: Gaussian<D>,
    nis: f64,
    /// The road's turn in this hypothesis's last prediction (rad; for the smoother).
    turn: f64,
    /// Whether this component belongs to a track–image pair of the mirror hypothesis
    /// ([`crate::MirrorHypothesis`]): such a pair is not collapsed at the start's
    /// collapse weight, only pruned.
    mirror: bool,
    /// Whether this component descends from the spawned image (not the track it was
    /// spawned from): the smoother starts a segment when the lead changes sides.
    image: bool,
    /// Which hypothesis of the start bank this is (its index there; 0 outside a
    /// Gaussian-sum start): the line whose own steps smooth the start transient once
    /// the bank settles on it ([`RssTracker::smoothed`]).
    line: usize,
}

impl<const D: usize> Component<D> {
    /// A track of one hypothesis: all the weight, no history of its own.
    fn alone(g: Gaussian<D>) -> Self {
        Component { log_weight: 0.0, g, nis: 0.0, turn: 0.0, mirror: false, image: false, line: 0 }
    }
}

/// A hypothesis whose weight falls below this is dropped.
const PRUNE_WEIGHT: f64 = 1e-4;
/// The bank collapses to its best hypothesis once that one holds this much weight.
const COLLAPSE_WEIGHT: f64 = 0.999;
/// Hypotheses whose means all lie within this squared Mahalanobis distance of the best
/// one (in its covariance) are merged into one Gaussian.
const MERGE_MAHALANOBIS2: f64 = 1.0;

/// The tracker for a fixed state dimension `D` (4, or 5 with the power offset).
#[derive(Debug, Clone)]
struct Track<const D: usize> {
    config: RssTrackConfig,
    sdp: SdpEstimator,
    method: MethodId,
    /// The hypotheses: empty without a track, one for a running track, several while
    /// a Gaussian-sum start has not yet decided.
    bank: Vec<Component<D>>,
    /// The particle cloud while a particle-filter start runs (then `bank` is empty).
    cloud: Option<Box<Cloud>>,
    /// The text of the vehicle's id, hashed into the particle seed (FNV-1a).
    vehicle_hash: Option<u64>,
    /// The last power-offset estimate and variance, kept across restarts.
    offset: Option<(f64, f64)>,
    last_time: Option<f64>,
    last_update_time: f64,
    inconsistent_since: Option<f64>,
    /// χ² quantiles of the divergence test for N = 1, 2, … readings.
    gates: Vec<f64>,
    /// Since when the track has failed the test against the snapshot fix on every
    /// tested epoch ([`RssTrackConfig::fix_divergence`]).
    fix_inconsistent_since: Option<f64>,
    /// The χ²₂ quantile of that test.
    fix_gate: f64,
    /// Whether the pending divergence restart was fired by that test.
    fix_restart: bool,
    /// With that test: every RSU heard so far and the convex hull of their positions
    /// (where the test applies).
    seen_rsus: BTreeMap<cv2x_rss_model::RsuId, Position>,
    seen_hull: Vec<Position>,
    pending: Option<Start>,
    last_coarse: Option<Estimate>,
    history: Option<Vec<Step<D>>>,
    /// While a Gaussian-sum start is undecided (with a history): every hypothesis's own
    /// step at each history index, by line ([`Component::line`]).
    start_lines: Option<Vec<(usize, usize, Step<D>)>>,
    /// Once such a start has settled: the surviving line's steps, by history index, to
    /// replace the mixture's segment starts ([`RssTracker::smoothed`]).
    settled: Vec<(usize, Step<D>)>,
    /// The line (its two RSUs) the last mirror image was spawned across.
    mirror_line: Option<(cv2x_rss_model::RsuId, cv2x_rss_model::RsuId)>,
    /// The track at its last epoch when a gap ended it, kept for the restart's velocity
    /// ([`RssTrackConfig::keep_velocity_across_gaps`]): that epoch's time and estimate.
    before_gap: Option<(f64, Gaussian<D>)>,
    stats: TrackStats,
}

impl<const D: usize> Track<D> {
    fn new(config: RssTrackConfig, method: MethodId, keep_history: bool) -> Result<Self> {
        config.validate()?;
        let gates = match &config.divergence {
            Some(d) => {
                (1..=8).map(|n| cv2x_rss_model::chi2::chi2_quantile(d.probability, n)).collect::<Result<Vec<f64>>>()?
            }
            None => Vec::new(),
        };
        let fix_gate = match &config.fix_divergence {
            Some(d) => cv2x_rss_model::chi2::chi2_quantile(d.probability, 2)?,
            None => f64::INFINITY,
        };
        Ok(Track {
            config,
            sdp: SdpEstimator::default(),
            method,
            bank: Vec::new(),
            cloud: None,
            vehicle_hash: None,
            offset: None,
            last_time: None,
            last_update_time: f64::NEG_INFINITY,
            inconsistent_since: None,
            gates,
            fix_inconsistent_since: None,
            fix_gate,
            fix_restart: false,
            seen_rsus: BTreeMap::new(),
            seen_hull: Vec::new(),
            pending: Some(Start::First),
            last_coarse: None,
            history: keep_history.then(Vec::new),
            start_lines: None,
            settled: Vec::new(),
            mirror_line: None,
            before_gap: None,
            stats: TrackStats::default(),
        })
    }

    fn gate(&self, n: usize) -> Option<f64> {
        let d = self.config.divergence.as_ref()?;
        match self.gates.get(n.checked_sub(1)?) {
            Some(&g) => Some(g),
            None => cv2x_rss_model::chi2::chi2_quantile(d.probability, n).ok(),
        }
    }

    fn drift(&self) -> f64 {
        self.config.power_offset.map_or(0.0, |b| b.drift_db_per_sqrt_s)
    }

    /// The start prior at `fix` before any split: its mean, its diagonal (position,
    /// velocity and offset variances; the velocity's along/across the road when there
    /// is one) and the road's direction there.
    #[allow(clippy::type_complexity)]
    fn start_moments(&self, fix: Position) -> (SVector<f64, D>, SVector<f64, D>, Option<nalgebra::Vector2<f64>>) {
        let s = &self.config.initial;
        let mut x = SVector::<f64, D>::zeros();
        x[0] = fix.x;
        x[2] = fix.y;
        let mut diag = SVector::<f64, D>::zeros();
        diag[0] = s.position_m * s.position_m;
        diag[1] = s.vx_mps * s.vx_mps;
        diag[2] = s.position_m * s.position_m;
        diag[3] = s.vy_mps * s.vy_mps;
        if has_offset::<D>() {
            let prior = self.config.power_offset.map_or(1.0, |b| b.prior_sigma_db * b.prior_sigma_db);
            let (b, var) = self.offset.unwrap_or((0.0, prior));
            x[OFFSET] = b;
            diag[OFFSET] = var;
        }
        // With a road, the velocity prior is along/across the road's direction at the
        // fix (`RssTrackConfig::align_to_road`); the position prior is isotropic, so it
        // needs no rotation.
        (x, diag, self.config.road_direction(&fix))
    }

    /// The hypotheses of a (re)started track at `fix` (see [`crate::StartBank`]).
    fn start_bank(&self, fix: Position) -> Vec<Component<D>> {
        let s = &self.config.initial;
        let (x, diag, direction) = self.start_moments(fix);
        let prior = |x: SVector<f64, D>, along_sigma: f64| start_gaussian(x, &diag, along_sigma, s.vy_mps, direction);
        let Some(bank) = self.config.start_bank.filter(|b| b.hypotheses > 1) else {
            return vec![Component::alone(prior(x, s.vx_mps))];
        };
        // A Gaussian-sum split of N(0, σ_v²) over the along-road velocity: means on a
        // grid of spacing 2σ_c, each N(μ_j, σ_c²), weights ∝ N(μ_j; 0, σ_v² − σ_c²), so
        // that the mixture keeps (about) the prior's mean and variance.
        let m = bank.hypotheses;
        let sigma_c = bank.component_sigma_mps.min(0.9 * s.vx_mps);
        let spread = s.vx_mps * s.vx_mps - sigma_c * sigma_c;
        (0..m)
            .map(|j| {
                let mu = 2.0 * sigma_c * (j as f64 - 0.5 * (m - 1) as f64);
                let mut xj = x;
                match direction {
                    None => xj[1] = mu,
                    Some(u) => {
                        xj[1] = mu * u.x;
                        // `+ 0.0` turns the −0 of a negative μ times sin θ = 0 into +0, so
                        // a road along x gives the axis-aligned start bit for bit.
                        xj[3] = mu * u.y + 0.0;
                    }
                }
                Component {
                    log_weight: -0.5 * mu * mu / spread,
                    g: prior(xj, sigma_c),
                    nis: 0.0,
                    turn: 0.0,
                    mirror: false,
                    image: false,
                    line: j,
                }
            })
            .collect()
    }

    /// The particle cloud of a (re)started track at `fix`: the same prior as
    /// [`Track::start_bank`] before its split (see [`crate::particle`]).
    fn start_cloud(&self, fix: Position, epoch: &Epoch) -> Option<Box<Cloud>> {
        let settings = self.config.particle_start?;
        let s = &self.config.initial;
        let offset = has_offset::<D>().then(|| {
            let prior = self.config.power_offset.map_or(1.0, |b| b.prior_sigma_db * b.prior_sigma_db);
            self.offset.unwrap_or((0.0, prior))
        });
        let prior = StartPrior {
            mean: nalgebra::Vector4::new(fix.x, 0.0, fix.y, 0.0),
            sigma: nalgebra::Vector4::new(s.position_m, s.vx_mps, s.position_m, s.vy_mps),
            offset,
            direction: self.config.road_direction(&fix),
        };
        // One stream per vehicle and start: the configured seed, the vehicle's id, the
        // start's count and time, mixed by SplitMix64 (so nothing depends on which thread
        // runs which vehicle, nor on the order vehicles are run in).
        let vehicle = self.vehicle_hash.unwrap_or_else(|| fnv1a(epoch.vehicle.to_string().as_bytes()));
        let mut seed = splitmix(settings.seed ^ vehicle);
        seed = splitmix(seed ^ self.stats.starts);
        seed = splitmix(seed ^ epoch.time_s.to_bits());
        Some(Box::new(Cloud::new(&prior, settings, seed, epoch.time_s)))
    }

    /// The start after a gap that keeps the velocity
    /// ([`RssTrackConfig::keep_velocity_across_gaps`]): the track `before` the gap (its
    /// time and estimate) predicted to `t` by the motion model gives the **along-road
    /// speed** — its sign and size, and its variance, capped at the cold start's
    /// [`InitialSigma::vx_mps`](crate::InitialSigma::vx_mps)²; the across-road velocity
    /// restarts at the cold prior (0 ± [`InitialSigma::vy_mps`](crate::InitialSigma::vy_mps)),
    /// because the DWNA model predicted over one long step holds a lateral acceleration
    /// for the whole gap (its across variance grows as σₐ²T², 36 m²/s² after 6 s) while a
    /// vehicle that follows its road keeps no lateral speed. "Along" is the road's
    /// direction at the fix, or x without a road (the cold start's axes). The position is
    /// the cold start's (the SDP fix ± its prior σ), uncorrelated with the velocity; the
    /// offset is the one kept across restarts. `None` when the prediction fails: then
    /// the start is cold.
    fn carried_start(&self, fix: Position, before: (f64, Gaussian<D>), t: f64) -> Option<Component<D>> {
        let (t_before, g) = before;
        let (accel, drift) = (self.config.accel_sigma_mps2, self.drift());
        let config = &self.config;
        let (predicted, _) = predict_along(&g, t - t_before, accel, drift, |p| config.road_direction(p)).ok()?;
        let u = config.road_direction(&fix).unwrap_or_else(|| nalgebra::Vector2::new(1.0, 0.0));
        let n = nalgebra::Vector2::new(-u.y, u.x);
        let v = nalgebra::Vector2::new(predicted.x[1], predicted.x[3]);
        let pv = Matrix2::new(predicted.P[(1, 1)], predicted.P[(1, 3)], predicted.P[(3, 1)], predicted.P[(3, 3)]);
        let s = &self.config.initial;
        let speed = u.dot(&v);
        let speed_var = u.dot(&(pv * u)).min(s.vx_mps * s.vx_mps);
        let mean = u * speed;
        let cov = u * u.transpose() * speed_var + n * n.transpose() * (s.vy_mps * s.vy_mps);
        let (x, diag, direction) = self.start_moments(fix);
        let mut start = start_gaussian(x, &diag, s.vx_mps, s.vy_mps, direction);
        for i in [1, 3] {
            for j in 0..D {
                start.P[(i, j)] = 0.0;
                start.P[(j, i)] = 0.0;
            }
        }
        start.x[1] = mean.x;
        start.x[3] = mean.y;
        start.P[(1, 1)] = cov[(0, 0)];
        start.P[(1, 3)] = cov[(0, 1)];
        start.P[(3, 1)] = cov[(1, 0)];
        start.P[(3, 3)] = cov[(1, 1)];
        crate::filter::positive_definite(&start.P)?;
        Some(Component::alone(start))
    }

    /// The SDP fix of `epoch` with the readings corrected by the offset estimate (else
    /// a weighted centroid), and whether the centroid was used.
    fn coarse_fix(&self, epoch: &Epoch) -> Result<(Estimate, bool)> {
        let b = if has_offset::<D>() { self.offset.map_or(0.0, |o| o.0) } else { 0.0 };
        let mut corrected = epoch.clone();
        for o in &mut corrected.observations {
            o.rssi_dbm -= b;
        }
        match self.sdp.estimate(&corrected) {
            Ok(e) => Ok((e, false)),
            Err(_) => weighted_centroid(&corrected).map(|e| (e, true)),
        }
    }

    fn settings(&self) -> UpdateSettings<'_> {
        UpdateSettings {
            iterations: self.config.iterations,
            huber_k: self.config.huber_k,
            gamma_std_errors: &self.config.gamma_std_errors,
            road: self.config.road.as_ref(),
        }
    }

    /// The index of the hypothesis with the largest weight.
    fn best(&self) -> Option<usize> {
        (0..self.bank.len()).max_by(|&a, &b| self.bank[a].log_weight.total_cmp(&self.bank[b].log_weight))
    }

    fn forget_track(&mut self, why: Start) {
        let current = match &self.cloud {
            Some(c) => c.moments::<D>(),
            None => self.best().map(|i| self.bank[i].g),
        };
        if let Some(g) = current
            && has_offset::<D>()
        {
            let var = g.P[(OFFSET, OFFSET)];
            if var.is_finite() && var > 0.0 && g.x[OFFSET].is_finite() {
                self.offset = Some((g.x[OFFSET], var));
            }
        }
        self.before_gap = match (why, current, self.last_time) {
            (Start::Gap, Some(g), Some(t)) if self.config.keep_velocity_across_gaps => Some((t, g)),
            _ => None,
        };
        self.bank.clear();
        self.cloud = None;
        self.inconsistent_since = None;
        self.fix_inconsistent_since = None;
        self.mirror_line = None;
        // A start that ends before it settles has no surviving line.
        self.start_lines = None;
        self.pending = Some(why);
    }

    /// Normalises the weights, drops negligible hypotheses and collapses a decided bank.
    fn normalise(&mut self) {
        let Some(top) = self.bank.iter().map(|c| c.log_weight).max_by(f64::total_cmp) else { return };
        let total: f64 = self.bank.iter().map(|c| (c.log_weight - top).exp()).sum();
        let ln_total = top + total.ln();
        for c in &mut self.bank {
            c.log_weight -= ln_total;
        }
        self.bank.retain(|c| c.log_weight.exp() >= PRUNE_WEIGHT);
        let Some(i) = self.best() else { return };
        if self.bank.len() == 1 {
            // A decided mirror pair is a single track again.
            self.bank[0].mirror = false;
        }
        // A track–image pair is kept until one is pruned: its image is spawned below
        // the collapse weight on purpose (`MirrorHypothesis::spawn_weight`).
        let pair = self.bank.iter().any(|c| c.mirror);
        if !pair && self.bank[i].log_weight.exp() >= COLLAPSE_WEIGHT {
            let mut only = self.bank[i];
            only.log_weight = 0.0;
            self.bank = vec![only];
            return;
        }
        // Hypotheses that have converged onto the same track (every mean within one
        // standard deviation of the best, in its metric) are one: merge them by moments.
        if self.bank.len() > 1
            && let Some(chol) = crate::filter::positive_definite(&self.bank[i].g.P)
        {
            let best = self.bank[i].g.x;
            let agree = self.bank.iter().all(|c| {
                let d = c.g.x - best;
                d.dot(&chol.solve(&d)) < MERGE_MAHALANOBIS2
            });
            if agree && let Some(g) = self.mixture() {
                // The merged track keeps the best hypothesis's line (they agree within
                // one standard deviation).
                let (nis, turn, line) = (self.bank[i].nis, self.bank[i].turn, self.bank[i].line);
                self.bank = vec![Component { log_weight: 0.0, g, nis, turn, mirror: false, image: false, line }];
            }
        }
    }

    /// Whether a track runs (a bank or a particle cloud).
    fn running(&self) -> bool {
        !self.bank.is_empty() || self.cloud.is_some()
    }

    /// The current estimate: the particle cloud's moments while it runs, else the bank's
    /// ([`Track::reported`]).
    fn current(&self) -> Option<Gaussian<D>> {
        match &self.cloud {
            Some(c) => c.moments::<D>(),
            None => self.reported(),
        }
    }

    /// What the bank reports: its mixture's moments, or, while a mirror pair lives and
    /// [`crate::MirrorHypothesis::estimate`] asks for it, the heavier component's mean
    /// with the posterior's second moment about that mean ([`crate::MirrorEstimate`]).
    fn reported(&self) -> Option<Gaussian<D>> {
        let heavier = self.config.mirror.is_some_and(|m| m.estimate == MirrorEstimate::HeavierComponent)
            && self.bank.len() > 1
            && self.bank.iter().any(|c| c.mirror);
        if !heavier {
            return self.mixture();
        }
        let weights: Vec<f64> = self.bank.iter().map(|c| c.log_weight).collect();
        let h = heavier_index(&weights)?;
        second_moment_about(&self.bank, h)
    }

    /// The estimate of the bank: the moments of the mixture (the MMSE estimate).
    fn mixture(&self) -> Option<Gaussian<D>> {
        let w: Vec<f64> = self.bank.iter().map(|c| c.log_weight.exp()).collect();
        let sw: f64 = w.iter().sum();
        if sw.is_nan() || sw <= 0.0 {
            return None;
        }
        let mean = self.bank.iter().zip(&w).fold(SVector::<f64, D>::zeros(), |m, (c, w)| m + c.g.x * (w / sw));
        let cov = self.bank.iter().zip(&w).fold(SMatrix::<f64, D, D>::zeros(), |p, (c, w)| {
            let d = c.g.x - mean;
            p + (c.g.P + d * d.transpose()) * (w / sw)
        });
        Some(Gaussian { x: mean, P: (cov + cov.transpose()) * 0.5 })
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        let t = epoch.time_s;
        if !t.is_finite() {
            return Err(Error::NonFinite { name: "time_s" });
        }
        if let Some(prev) = self.last_time
            && t < prev
        {
            return Err(Error::TimeReversed { previous_s: prev, time_s: t });
        }
        // Reject bad input before touching the state, so a failed step changes nothing.
        for o in &epoch.observations {
            if !o.rssi_dbm.is_finite() {
                return Err(Error::NonFinite { name: "rssi_dbm" });
            }
            if !(o.rsu_position.x.is_finite() && o.rsu_position.y.is_finite()) {
                return Err(Error::NonFinite { name: "rsu_position" });
            }
            if o.path_loss.sigma_db() <= 0.0 {
                return Err(Error::invalid("sigma_db", o.path_loss.sigma_db(), "a raw-RSS update needs σ > 0"));
            }
        }
        self.last_coarse = None;
        if self.config.fix_divergence.is_some() {
            self.note_rsus(epoch);
        }
        let mut flags = EstimateFlags::empty();
        if self.vehicle_hash.is_none() {
            self.vehicle_hash = Some(fnv1a(epoch.vehicle.to_string().as_bytes()));
        }

        // A silent track is restarted once the readings allow a fix.
        if self.running() && t - self.last_update_time > self.config.restart_gap_s && epoch.is_locatable() {
            self.stats.gap_restarts += 1;
            self.forget_track(Start::Gap);
        }

        let mut dt = 0.0;
        let (accel, drift) = (self.config.accel_sigma_mps2, self.drift());
        if let (Some(cloud), Some(prev)) = (&mut self.cloud, self.last_time) {
            dt = t - prev;
            // One direction for the whole cloud, at its predicted mean: a start cloud
            // spans metres to tens of metres, over which a road turns by a few degrees
            // at most (radius 300 m: 20 m ≈ 4°), and one lookup per step instead of one
            // per particle keeps a long polyline cheap.
            let (direction, turn) = match cloud.mean_state() {
                Some(m) if self.config.road_aligned() => {
                    let turn = road_turn(&m, dt, |p| self.config.road_direction(p));
                    let predicted = road_transition::<4>(dt, turn) * m;
                    (self.config.road_direction(&Position::new(predicted[0], predicted[2])), turn)
                }
                _ => (None, 0.0),
            };
            cloud.predict(dt, accel, drift, direction, turn);
        } else if !self.bank.is_empty()
            && let Some(prev) = self.last_time
        {
            dt = t - prev;
            let mut predicted = Vec::with_capacity(self.bank.len());
            let config = &self.config;
            for c in &self.bank {
                // Each hypothesis's noise along the road at its own predicted position.
                if let Ok((g, turn)) = predict_along(&c.g, dt, accel, drift, |p| config.road_direction(p)) {
                    predicted.push(Component { g, turn, ..*c });
                }
            }
            if predicted.is_empty() {
                // Not positive definite: reset, never propagate (STYLE rule 29).
                self.stats.covariance_resets += 1;
                self.forget_track(Start::Reset);
            } else {
                self.bank = predicted;
            }
        }

        if !self.running() {
            if !epoch.is_locatable() {
                self.last_time = Some(t);
                return Err(Error::TooFewReadings {
                    needed: cv2x_rss_model::Snapshot::MIN_READINGS_FOR_FIX,
                    got: epoch.observations.len(),
                });
            }
            let (fix, centroid) = self.coarse_fix(epoch)?;
            let why = self.pending.take().unwrap_or(Start::Reset);
            self.stats.starts += 1;
            if centroid {
                self.stats.centroid_starts += 1;
            }
            flags |= EstimateFlags::INITIALISED;
            if why != Start::First {
                flags |= EstimateFlags::RESTARTED;
            }
            if centroid {
                flags |= EstimateFlags::FALLBACK;
            }
            let carried = match (why, self.before_gap.take()) {
                (Start::Gap, Some(before)) => self.carried_start(fix.position, before, t),
                _ => None,
            };
            if let Some(start) = carried {
                self.bank = vec![start];
            } else {
                match self.start_cloud(fix.position, epoch) {
                    Some(cloud) => self.cloud = Some(cloud),
                    None => {
                        self.bank = self.start_bank(fix.position);
                        if self.history.is_some() && self.bank.len() > 1 {
                            self.start_lines = Some(Vec::new());
                        }
                    }
                }
            }
            self.last_coarse = Some(fix);
            dt = 0.0;
        }
        if self.cloud.is_some() {
            return self.step_cloud(epoch, dt, flags);
        }
        let predicted_best = self.best().map(|i| (self.bank[i].g, self.bank[i].turn));
        let predicted_lines: Vec<(usize, Gaussian<D>, f64)> = match self.start_lines {
            Some(_) => self.bank.iter().map(|c| (c.line, c.g, c.turn)).collect(),
            None => Vec::new(),
        };
        let side_before = self.best().map(|i| self.bank[i].image);
        let mut flipped = false;

        if epoch.observations.len() >= self.config.min_readings {
            let settings = self.settings();
            let mut updated = Vec::with_capacity(self.bank.len());
            let mut converged = true;
            let mut downweighted = 0;
            for c in &self.bank {
                if let Ok(u) = update(&c.g, &epoch.observations, &settings) {
                    converged &= u.converged;
                    downweighted = u.downweighted;
                    updated.push(Component {
                        log_weight: c.log_weight + u.log_likelihood,
                        g: u.posterior,
                        nis: u.nis,
                        turn: c.turn,
                        mirror: c.mirror,
                        image: c.image,
                        line: c.line,
                    });
                }
            }
            if updated.is_empty() {
                // A numerical failure of every hypothesis: reset, never propagate.
                self.stats.covariance_resets += 1;
                self.forget_track(Start::Reset);
                self.last_time = Some(t);
                return self.step_after_reset(epoch);
            }
            self.bank = updated;
            self.normalise();
            flipped = self.best().map(|i| self.bank[i].image) != side_before;
            self.stats.updates += 1;
            self.stats.downweighted_readings += downweighted as u64;
            self.last_update_time = t;
            if !converged {
                flags |= EstimateFlags::NOT_CONVERGED;
            }
            self.spawn_mirror(epoch);
            // The divergence test on a decided track; with a track–image pair, on the
            // heavier of the two.
            if (self.bank.len() == 1 || self.bank.iter().any(|c| c.mirror))
                && let Some(i) = self.best()
            {
                let nis = self.bank[i].nis;
                self.check_divergence(t, epoch, nis);
                if let Some((predicted, _)) = predicted_best {
                    self.check_fix(t, epoch, &predicted);
                }
            }
        } else {
            self.stats.predict_only += 1;
            flags |= EstimateFlags::PREDICT_ONLY;
        }
        let Some(estimate) = self.reported() else {
            self.stats.covariance_resets += 1;
            self.forget_track(Start::Reset);
            self.last_time = Some(t);
            return Err(Error::SingularInformation);
        };
        let best = self.best().map(|i| self.bank[i].g);
        // A track–image pair is one track for the smoother (its best component), unless
        // the image has just taken the lead: then the step starts a segment.
        let pair = self.bank.iter().any(|c| c.mirror);
        let restart = flags.contains(EstimateFlags::INITIALISED) || (self.bank.len() > 1 && !pair) || flipped;
        let survivor = self.best().map(|i| self.bank[i].line);
        if let (Some(h), Some((predicted, turn_rad)), Some(filtered)) = (&mut self.history, predicted_best, best) {
            // A start step's prior was not predicted: no turn led to it.
            let turn_rad = if dt > 0.0 { turn_rad } else { 0.0 };
            let index = h.len();
            h.push(Step { time_s: t, dt_s: dt, turn_rad, predicted, filtered, restart });
            if let Some(lines) = &mut self.start_lines {
                for c in &self.bank {
                    if let Some(&(_, predicted, turn)) = predicted_lines.iter().find(|p| p.0 == c.line) {
                        let turn_rad = if dt > 0.0 { turn } else { 0.0 };
                        let step = Step { time_s: t, dt_s: dt, turn_rad, predicted, filtered: c.g, restart: false };
                        lines.push((index, c.line, step));
                    }
                }
            }
            if (self.bank.len() <= 1 || pair)
                && let Some(lines) = self.start_lines.take()
                && let Some(survivor) = survivor
            {
                // Settled: the surviving hypothesis's own steps from the bank's start are
                // one segment (the first keeps its start flag).
                let mut first = true;
                for (i, line, mut step) in lines {
                    if line == survivor {
                        step.restart = first && h.get(i).is_some_and(|s| s.restart);
                        first = false;
                        self.settled.push((i, step));
                    }
                }
            }
        }
        self.last_time = Some(t);
        if self.pending == Some(Start::Divergence) {
            // The divergence test fired on this epoch: restart at the next one.
            self.stats.divergence_restarts += 1;
            self.forget_track(Start::Divergence);
            if std::mem::take(&mut self.fix_restart) {
                // The offset estimate is what a lag mode gets wrong (it absorbs the
                // range error): the restart takes the offset's prior again.
                self.offset = None;
            }
        }
        Ok(self.estimate(t, &estimate, flags))
    }

    /// After a numerical reset inside an update: restart from this epoch's fix if it
    /// has one, reporting the start prior.
    fn step_after_reset(&mut self, epoch: &Epoch) -> Result<Estimate> {
        if !epoch.is_locatable() {
            return Err(Error::SingularInformation);
        }
        let (fix, _) = self.coarse_fix(epoch)?;
        self.bank = self.start_bank(fix.position);
        self.cloud = None;
        self.pending = None;
        // The prior-only step is not any hypothesis's: the lines start at the next one,
        // whose step is then the segment's start.
        self.start_lines = (self.history.is_some() && self.bank.len() > 1).then(Vec::new);
        self.stats.starts += 1;
        self.last_coarse = Some(fix);
        self.last_update_time = epoch.time_s;
        let Some(prior) = self.mixture() else { return Err(Error::SingularInformation) };
        if let Some(h) = &mut self.history {
            h.push(Step {
                time_s: epoch.time_s,
                dt_s: 0.0,
                turn_rad: 0.0,
                predicted: prior,
                filtered: prior,
                restart: true,
            });
        }
        let flags = EstimateFlags::INITIALISED | EstimateFlags::RESTARTED | EstimateFlags::PREDICT_ONLY;
        Ok(self.estimate(epoch.time_s, &prior, flags))
    }

    /// One step of the particle-filter start (the cloud is predicted already): weigh
    /// and resample on the readings, report the cloud's moments, and hand the track to
    /// the iterated EKF once the cloud is Gaussian enough ([`crate::particle`]).
    fn step_cloud(&mut self, epoch: &Epoch, dt: f64, mut flags: EstimateFlags) -> Result<Estimate> {
        let t = epoch.time_s;
        let Some(mut cloud) = self.cloud.take() else { return Err(Error::SingularInformation) };
        let predicted = cloud.moments::<D>();
        self.stats.particle_steps += 1;
        let mut ok = true;
        if epoch.observations.len() >= self.config.min_readings {
            let settings = self.settings();
            ok = cloud.update(&epoch.observations, &settings).is_ok();
            if ok {
                self.stats.updates += 1;
                self.last_update_time = t;
            }
        } else {
            self.stats.predict_only += 1;
            flags |= EstimateFlags::PREDICT_ONLY;
        }
        let filtered = if ok { cloud.moments::<D>() } else { None };
        let (Some(predicted), Some(filtered)) = (predicted.or(filtered), filtered) else {
            // No finite weight, or moments that are not positive definite: restart from
            // this epoch's SDP fix, never propagate (STYLE rule 29).
            self.stats.covariance_resets += 1;
            self.cloud = Some(cloud);
            self.forget_track(Start::Reset);
            self.last_time = Some(t);
            return self.step_after_reset(epoch);
        };
        // The hand-over's width and direction-of-travel tests along the road, at the
        // cloud's mean (the axes without one).
        let direction = match cloud.mean_state() {
            Some(m) if self.config.road_aligned() => self.config.road_direction(&Position::new(m[0], m[2])),
            _ => None,
        };
        let settled = cloud.gaussian_enough(self.config.initial.position_m, direction);
        let timed_out = cloud.age_s(t) >= cloud_duration(&self.config);
        if settled || timed_out {
            if settled {
                self.stats.particle_handovers += 1;
            } else {
                self.stats.particle_timeouts += 1;
            }
            self.bank = vec![Component {
                log_weight: 0.0,
                g: filtered,
                nis: 0.0,
                turn: 0.0,
                mirror: false,
                image: false,
                line: 0,
            }];
        } else {
            self.cloud = Some(cloud);
        }
        if let Some(h) = &mut self.history {
            h.push(Step { time_s: t, dt_s: dt, turn_rad: 0.0, predicted, filtered, restart: true });
        }
        self.last_time = Some(t);
        Ok(self.estimate(t, &filtered, flags))
    }

    /// With [`RssTrackConfig::mirror`], a decided track (one Gaussian) gets its image
    /// across the most ambiguous line of `epoch`'s RSUs that keeps its course
    /// ([`crate::mirror`]) as a second
    /// component of weight `spawn_weight`: once per line, and only if the image lies
    /// outside the track's own Gaussian (squared Mahalanobis distance at least the start
    /// bank's merge distance).
    fn spawn_mirror(&mut self, epoch: &Epoch) {
        let Some(m) = self.config.mirror else { return };
        if self.bank.len() != 1 || epoch.observations.len() < 3 {
            return;
        }
        let track = self.bank[0];
        let Ok(Some((line, _))) =
            crate::mirror::most_ambiguous_line(&track.g, &epoch.observations, &self.config.gamma_std_errors)
        else {
            return;
        };
        if self.mirror_line == Some(line.rsus) {
            return;
        }
        let image = line.reflect_gaussian(&track.g);
        let Some(chol) = crate::filter::positive_definite(&track.g.P) else { return };
        let d = image.x - track.g.x;
        if d.dot(&chol.solve(&d)) < MERGE_MAHALANOBIS2 || crate::filter::positive_definite(&image.P).is_none() {
            return;
        }
        self.mirror_line = Some(line.rsus);
        let w = m.spawn_weight;
        self.bank = vec![
            Component { log_weight: (1.0 - w).ln(), mirror: true, image: false, ..track },
            Component { log_weight: w.ln(), g: image, mirror: true, image: true, ..track },
        ];
    }

    fn check_divergence(&mut self, t: f64, epoch: &Epoch, nis: f64) {
        let Some(d) = self.config.divergence else { return };
        let Some(gate) = self.gate(epoch.observations.len()) else { return };
        if nis > gate {
            let since = *self.inconsistent_since.get_or_insert(t);
            if t - since >= d.duration_s && epoch.is_locatable() {
                self.pending = Some(Start::Divergence);
            }
        } else {
            self.inconsistent_since = None;
        }
    }

    /// The test of the track against the snapshot fix
    /// ([`RssTrackConfig::fix_divergence`]) on this epoch's prediction. An epoch that
    /// cannot be tested (fewer than three readings, the prediction outside the hull of
    /// the RSUs heard so far, no fix or no CRB) is not a failing one: it ends a run of
    /// failures, as a passing epoch does.
    fn check_fix(&mut self, t: f64, epoch: &Epoch, predicted: &Gaussian<D>) {
        let Some(d) = self.config.fix_divergence else { return };
        match self.fix_distance2(epoch, predicted) {
            Some(distance2) if distance2 > self.fix_gate => {
                let since = *self.fix_inconsistent_since.get_or_insert(t);
                if t - since >= d.duration_s && self.pending != Some(Start::Divergence) {
                    self.pending = Some(Start::Divergence);
                    self.fix_restart = true;
                    self.stats.fix_divergence_restarts += 1;
                }
            }
            _ => self.fix_inconsistent_since = None,
        }
    }

    /// The squared Mahalanobis distance between the predicted position and the epoch's
    /// SDP fix, with the sum of their covariances, or `None` where the test does not
    /// apply ([`Track::check_fix`]).
    fn fix_distance2(&self, epoch: &Epoch, predicted: &Gaussian<D>) -> Option<f64> {
        // Only where the prediction lies inside the hull of the RSUs heard so far: beyond
        // it (a road's end) the snapshot has a mirror solution its CRB does not describe.
        // The prediction, not the fix, decides: a gate on the fix would keep a biased
        // sample of fixes (docs/tracker.md).
        let position = predicted.position();
        if !epoch.is_locatable() || !cv2x_rss_model::hull::strictly_inside(&self.seen_hull, &position) {
            return None;
        }
        // The readings as logged: a fix corrected by the track's own offset estimate
        // would share the error the test is meant to see.
        let fix = self.sdp.estimate(epoch).ok()?;
        let fix_cov = self.fix_covariance(epoch, fix.position)?;
        let diff = Vector2::new(position.x - fix.position.x, position.y - fix.position.y);
        let inverse = (predicted.position_covariance() + fix_cov).try_inverse()?;
        let distance2 = (diff.transpose() * inverse * diff)[(0, 0)];
        distance2.is_finite().then_some(distance2)
    }

    /// Adds the epoch's RSUs to those heard so far, and their hull if one is new.
    fn note_rsus(&mut self, epoch: &Epoch) {
        let mut new = false;
        for o in &epoch.observations {
            new |= self.seen_rsus.insert(o.rsu, o.rsu_position) != Some(o.rsu_position);
        }
        if new {
            let points: Vec<Position> = self.seen_rsus.values().copied().collect();
            self.seen_hull = cv2x_rss_model::hull::convex_hull(&points);
        }
    }

    /// The CRB of a snapshot fix at `at`: the inverse Fisher information of the
    /// epoch's readings there (Eq. 1, each reading's variance with its se(γ̂) as in the
    /// update), over position and, with a power-offset state, the offset as a nuisance
    /// with its prior σ; `None` where it is singular (a reading inside d₀, collinear
    /// RSUs with an unknown offset).
    fn fix_covariance(&self, epoch: &Epoch, at: Position) -> Option<Matrix2<f64>> {
        let mut x = SVector::<f64, D>::zeros();
        x[0] = at.x;
        x[2] = at.y;
        let mut information = Matrix3::<f64>::zeros();
        // ∂h/∂b = 1 for the offset (a zero column without the offset state).
        let offset = if has_offset::<D>() { 1.0 } else { 0.0 };
        for o in &epoch.observations {
            let l = linearise(&x, o, self.config.gamma_std_errors.get(&o.rsu).copied()).ok()?;
            let g = Vector3::new(l.gradient[0], l.gradient[2], offset);
            information += g * g.transpose() / l.variance_db2;
        }
        match self.config.power_offset {
            Some(b) if has_offset::<D>() => {
                information[(2, 2)] += 1.0 / (b.prior_sigma_db * b.prior_sigma_db);
                let covariance = information.try_inverse()?;
                Some(covariance.fixed_view::<2, 2>(0, 0).into_owned())
            }
            _ => information.fixed_view::<2, 2>(0, 0).into_owned().try_inverse(),
        }
    }

    fn estimate(&self, t: f64, g: &Gaussian<D>, flags: EstimateFlags) -> Estimate {
        Estimate {
            time_s: t,
            position: g.position(),
            covariance: Some(g.position_covariance()),
            method: self.method,
            flags,
        }
    }

    fn reset(&mut self) {
        self.bank.clear();
        self.cloud = None;
        // A reset tracker may serve another vehicle: its particle seed is re-derived.
        self.vehicle_hash = None;
        self.offset = None;
        self.last_time = None;
        self.last_update_time = f64::NEG_INFINITY;
        self.inconsistent_since = None;
        self.fix_inconsistent_since = None;
        self.fix_restart = false;
        self.seen_rsus.clear();
        self.seen_hull.clear();
        self.pending = Some(Start::First);
        self.last_coarse = None;
        self.mirror_line = None;
        self.before_gap = None;
        if let Some(h) = &mut self.history {
            h.clear();
        }
        self.start_lines = None;
        self.settled.clear();
    }

    /// Starts the track from a known state ([`RssTracker::start_from`]).
    fn start_from(&mut self, prior: &TrackPrior) -> Result<()> {
        let g = prior.gaussian::<D>(self.config.power_offset.map(|b| b.prior_sigma_db))?;
        self.reset();
        self.bank = vec![Component::alone(g)];
        self.last_time = Some(prior.time_s);
        self.last_update_time = prior.time_s;
        self.pending = None;
        self.stats.starts += 1;
        self.stats.prior_starts += 1;
        Ok(())
    }

    fn smoothed_without_start(&self) -> Option<Vec<Smoothed>> {
        self.history.as_ref().map(|h| smoothed_steps(h))
    }

    fn smoothed(&self) -> Option<Vec<Smoothed>> {
        let mut h = self.history.clone()?;
        for (i, step) in &self.settled {
            if let Some(s) = h.get_mut(*i) {
                *s = *step;
            }
        }
        Some(smoothed_steps(&h))
    }

    fn state(&self) -> Option<TrackState> {
        self.current().map(|g| TrackState {
            position: g.position(),
            velocity: nalgebra::Vector2::new(g.x[1], g.x[3]),
            position_covariance: g.position_covariance(),
            offset_db: has_offset::<D>().then(|| (g.x[OFFSET], g.P[(OFFSET, OFFSET)].sqrt())),
            hypotheses: self.cloud.as_ref().map_or(self.bank.len(), |c| c.len()),
        })
    }
}

/// A known state to start a track from instead of the SDP fix
/// ([`RssTracker::start_from`]): the last GNSS position and velocity before a tunnel,
/// or a track handed over by another filter.
///
/// # Units
/// s, m, m/s, m², m²/s, m²/s², dB.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPrior {
    /// The time the state holds at (s); the next step predicts from it.
    pub time_s: f64,
    /// Position (m).
    pub position: Position,
    /// Velocity (m/s).
    pub velocity: nalgebra::Vector2<f64>,
    /// Covariance of `[x, vₓ, y, v_y]` (the state order of SPEC §6), symmetric
    /// positive definite.
    pub covariance: nalgebra::Matrix4<f64>,
    /// The vehicle's power offset and its standard deviation (dB), for a tracker with
    /// the offset state; `None` starts it at 0 ± its configured prior σ
    /// ([`crate::PowerOffset::prior_sigma_db`]). Independent of the kinematic state.
    pub offset_db: Option<(f64, f64)>,
}

impl TrackPrior {
    /// The prior as the tracker's Gaussian of dimension `D` (the offset from
    /// `offset_db`, else 0 ± `default_offset_sigma`).
    pub(crate) fn gaussian<const D: usize>(&self, default_offset_sigma: Option<f64>) -> Result<Gaussian<D>> {
        if !self.time_s.is_finite() {
            return Err(Error::NonFinite { name: "prior time_s" });
        }
        let kinematic = [self.position.x, self.velocity.x, self.position.y, self.velocity.y];
        if kinematic.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { name: "prior state" });
        }
        let c = &self.covariance;
        if c.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { name: "prior covariance" });
        }
        let asymmetry = (c - c.transpose()).abs().max();
        if asymmetry > 1e-9 * c.abs().max().max(1.0) {
            return Err(Error::invalid(
                "prior covariance",
                asymmetry,
                "the covariance must be symmetric (largest |P − Pᵀ|)",
            ));
        }
        if c.cholesky().is_none() {
            return Err(Error::invalid(
                "prior covariance",
                c.determinant(),
                "the covariance must be positive definite (its determinant)",
            ));
        }
        let mut x = SVector::<f64, D>::zeros();
        let mut P = SMatrix::<f64, D, D>::zeros();
        for (i, v) in kinematic.iter().enumerate() {
            x[i] = *v;
            for j in 0..4 {
                P[(i, j)] = c[(i, j)];
            }
        }
        if has_offset::<D>() {
            let (b, sigma) = match self.offset_db {
                Some(o) => o,
                None => (0.0, default_offset_sigma.unwrap_or(1.0)),
            };
            if !b.is_finite() {
                return Err(Error::NonFinite { name: "prior offset_db" });
            }
            if !(sigma.is_finite() && sigma > 0.0) {
                return Err(Error::invalid(
                    "prior offset σ",
                    sigma,
                    "the offset's standard deviation must be finite and > 0",
                ));
            }
            x[OFFSET] = b;
            P[(OFFSET, OFFSET)] = sigma * sigma;
        }
        Ok(Gaussian { x, P })
    }
}

/// The RTS-smoothed track of the recorded `steps` ([`crate::smoother`]).
fn smoothed_steps<const D: usize>(steps: &[Step<D>]) -> Vec<Smoothed> {
    smooth(steps, road_transition::<D>)
        .into_iter()
        .zip(steps)
        .map(|(g, s)| Smoothed {
            time_s: s.time_s,
            position: g.position(),
            velocity: nalgebra::Vector2::new(g.x[1], g.x[3]),
            covariance: g.position_covariance(),
            offset_db: has_offset::<D>().then(|| g.x[OFFSET]),
        })
        .collect()
}

/// A start prior with mean `x`: `diag` on the position and the offset, and on the
/// velocity σ `along_sigma` along and `across_sigma` across the road of unit direction
/// `direction` — $R(\theta)\,\mathrm{diag}(\sigma_\text{along}^2, \sigma_\text{across}^2)\,R(\theta)^\top$
/// ([`cv2x_rss_model::motion::along_across_covariance`]) — or along x and y without one.
/// A road along x gives the axis-aligned prior bit for bit.
fn start_gaussian<const D: usize>(
    x: SVector<f64, D>,
    diag: &SVector<f64, D>,
    along_sigma: f64,
    across_sigma: f64,
    direction: Option<nalgebra::Vector2<f64>>,
) -> Gaussian<D> {
    let mut d = *diag;
    d[1] = along_sigma * along_sigma;
    let mut P = SMatrix::from_diagonal(&d);
    if let Some(u) = direction {
        let v = cv2x_rss_model::motion::along_across_covariance(along_sigma, across_sigma, u.x, u.y);
        P[(1, 1)] = v[(0, 0)];
        P[(1, 3)] = v[(0, 1)];
        P[(3, 1)] = v[(1, 0)];
        P[(3, 3)] = v[(1, 1)];
    }
    Gaussian { x, P }
}

/// The index of the heaviest of the components with log-weights `log_weights`: the
/// first of them on an exact tie (in a mirror pair the track, which comes before its
/// image); `None` without a finite weight.
fn heavier_index(log_weights: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, &w) in log_weights.iter().enumerate() {
        // NaN never wins; −∞ (weight 0) may, if nothing else is finite.
        if w.is_nan() {
            continue;
        }
        if best.is_none_or(|(_, b)| w > b) {
            best = Some((i, w));
        }
    }
    best.filter(|&(_, w)| w.is_finite()).map(|(i, _)| i)
}

/// Component `h`'s mean with the mixture's second moment about it,
/// $\sum_k w_k (P_k + (m_k - m_h)(m_k - m_h)^\top)$ (weights normalised): the expected
/// squared error of reporting $m_h$ under the mixture ([`crate::MirrorEstimate`]).
fn second_moment_about<const D: usize>(bank: &[Component<D>], h: usize) -> Option<Gaussian<D>> {
    let top = bank.get(h)?.log_weight;
    let w: Vec<f64> = bank.iter().map(|c| (c.log_weight - top).exp()).collect();
    let sw: f64 = w.iter().sum();
    if !(sw.is_finite() && sw > 0.0) {
        return None;
    }
    let mean = bank[h].g.x;
    let cov = bank.iter().zip(&w).fold(SMatrix::<f64, D, D>::zeros(), |p, (c, w)| {
        let d = c.g.x - mean;
        p + (c.g.P + d * d.transpose()) * (w / sw)
    });
    Some(Gaussian { x: mean, P: (cov + cov.transpose()) * 0.5 })
}

/// The longest a particle-filter start runs (s).
fn cloud_duration(config: &RssTrackConfig) -> f64 {
    config.particle_start.map_or(0.0, |p| p.max_duration_s)
}

/// FNV-1a of `bytes` (64 bit): the vehicle's part of a particle seed.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// The SplitMix64 finaliser (Steele, Lea & Flood 2014): mixes a seed's bits.
fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The weighted centroid of the RSUs, weights 1/d̂ᵢ (Eq. 19 ranges): the fallback start
/// when the SDP fails (it cannot fail on finite readings).
fn weighted_centroid(epoch: &Epoch) -> Result<Estimate> {
    epoch.require(cv2x_rss_model::Snapshot::MIN_READINGS_FOR_FIX)?;
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for o in &epoch.observations {
        let w = 1.0 / o.range_m().max(o.path_loss.d0_m());
        sw += w;
        sx += w * o.rsu_position.x;
        sy += w * o.rsu_position.y;
    }
    if !(sw.is_finite() && sw > 0.0) {
        return Err(Error::NonFinite { name: "rssi_dbm" });
    }
    Ok(Estimate::fix(epoch.time_s, Position::new(sx / sw, sy / sw), MethodId::Wcl))
}

/// The current state of a track, for inspection.
///
/// # Units
/// m, m/s, m², dB.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackState {
    /// Position (m).
    pub position: Position,
    /// Velocity (m/s).
    pub velocity: nalgebra::Vector2<f64>,
    /// Position covariance (m²).
    pub position_covariance: Matrix2<f64>,
    /// The power offset estimate and its standard deviation (dB), with the offset state.
    pub offset_db: Option<(f64, f64)>,
    /// The number of live hypotheses (more than one while a Gaussian-sum start has not
    /// decided, two while a mirror image lives: [`crate::MirrorHypothesis`]), or the
    /// number of particles while a particle-filter start runs.
    pub hypotheses: usize,
}

/// One step of the fixed-interval smoothed track ([`RssTracker::smoothed`]).
///
/// # Units
/// s, m, m/s, m², dB.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothed {
    /// The epoch's time (s).
    pub time_s: f64,
    /// Smoothed position (m).
    pub position: Position,
    /// Smoothed velocity (m/s).
    pub velocity: nalgebra::Vector2<f64>,
    /// Smoothed position covariance (m²).
    pub covariance: Matrix2<f64>,
    /// Smoothed power offset (dB), with the offset state.
    pub offset_db: Option<f64>,
}

#[derive(Debug, Clone)]
enum Inner {
    Four(Box<Track<4>>),
    Five(Box<Track<5>>),
}

/// The raw-RSS tracker of one vehicle (method CV2X-LOCA-RSS): a robust iterated EKF on
/// each heard RSU's RSSI through Eq. 1 with that RSU's own (C-RSU) path-loss model,
/// started and restarted from the SDP fix (see the [module docs](self) for one step).
///
/// # Examples
/// ```
/// use cv2x_rss_model::{Epoch, LogDistance, VehicleId, Observation, Position, RsuId, Tracker};
/// use cv2x_rss_track::{RssTrackConfig, RssTracker};
///
/// let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0)?;
/// let rsus: Vec<Position> =
///     (0..12).map(|i| Position::new(30.0 * f64::from(i), if i % 2 == 0 { -1.0 } else { 15.0 })).collect();
/// let mut tracker = RssTracker::new(RssTrackConfig::default())?;
/// let mut last = None;
/// for k in 0..100 {
///     let t = 0.1 * f64::from(k);
///     let truth = Position::new(40.0 + 7.0 * t, 1.75);
///     // The three nearest RSUs, each heard at its mean power (no shadowing).
///     let mut near: Vec<&Position> = rsus.iter().collect();
///     near.sort_by(|a, b| nalgebra::distance(a, &truth).total_cmp(&nalgebra::distance(b, &truth)));
///     let observations = near[..3]
///         .iter()
///         .map(|&&p| Observation {
///             rsu: RsuId::from(0),
///             rsu_position: p,
///             rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&p, &truth)),
///             path_loss: model,
///         })
///         .collect();
///     last = Some((tracker.step(&Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations })?, truth));
/// }
/// let (estimate, truth) = last.unwrap();
/// assert!(nalgebra::distance(&estimate.position, &truth) < 0.1);
/// # Ok::<(), cv2x_rss_model::Error>(())
/// ```
///
/// # Errors
/// [`Tracker::step`] fails with [`Error::TooFewReadings`] before the first epoch with
/// three readings (no position yet), [`Error::TimeReversed`] when time goes backwards,
/// [`Error::NonFinite`] for a non-finite time, RSSI or RSU position, and
/// [`Error::InvalidParameter`] (`sigma_db`) for a path-loss model with σ = 0. A failed
/// step leaves the track as it was (except that time has advanced).
///
/// # Units
/// Positions in m, times in s, RSSI in dBm, covariances in m².
///
/// # Reference
/// Eq. 1 (observation), Eq. 14 (the SDP start), Eq. 22–24 (motion) of Huang, Chen et
/// al., CV2X-LOCA; Bell & Cathey 1993 (IEKF = Gauss–Newton); Huber 1964.
///
/// # Errors of the constructor
/// See [`RssTracker::new`].
#[derive(Debug, Clone)]
pub struct RssTracker {
    inner: Inner,
}

impl RssTracker {
    /// A tracker with validated settings, naming its estimates
    /// [`MethodId::Cv2xLocaRss`], or [`MethodId::Cv2xLocaRssRoad`] with a road prior.
    ///
    /// # Errors
    /// As [`RssTrackConfig::validate`].
    pub fn new(config: RssTrackConfig) -> Result<Self> {
        Self::build(config, false)
    }

    /// [`RssTracker::new`] that also records every step for the fixed-interval smoother
    /// ([`RssTracker::smoothed`]): for offline logs.
    ///
    /// # Errors
    /// As [`RssTrackConfig::validate`].
    pub fn with_history(config: RssTrackConfig) -> Result<Self> {
        Self::build(config, true)
    }

    fn build(config: RssTrackConfig, history: bool) -> Result<Self> {
        let method = if config.road.is_some() { MethodId::Cv2xLocaRssRoad } else { MethodId::Cv2xLocaRss };
        let inner = if config.power_offset.is_some() {
            Inner::Five(Box::new(Track::new(config, method, history)?))
        } else {
            Inner::Four(Box::new(Track::new(config, method, history)?))
        };
        Ok(RssTracker { inner })
    }

    /// The settings.
    pub fn config(&self) -> &RssTrackConfig {
        match &self.inner {
            Inner::Four(t) => &t.config,
            Inner::Five(t) => &t.config,
        }
    }

    /// What the tracker did so far.
    pub fn stats(&self) -> TrackStats {
        match &self.inner {
            Inner::Four(t) => t.stats,
            Inner::Five(t) => t.stats,
        }
    }

    /// The current state, if a track is running.
    pub fn state(&self) -> Option<TrackState> {
        match &self.inner {
            Inner::Four(t) => t.state(),
            Inner::Five(t) => t.state(),
        }
    }

    /// The Rauch–Tung–Striebel smoothed track over every step so far (one entry per
    /// successful step, in order), each segment between restarts smoothed on its own;
    /// `None` unless built with [`RssTracker::with_history`].
    ///
    /// The start transient is smoothed as well: while a Gaussian-sum start is undecided
    /// its steps are segment starts (the mixture's filtered estimates); once the bank
    /// settles on one hypothesis (collapse, or a merge that keeps the best one's line),
    /// that hypothesis's own predictions and filtered estimates from the bank's start
    /// replace them, one segment with the rest of the track. A start that ends in a
    /// restart before it settles keeps its segment starts; so do the particle-filter
    /// start's steps (docs/tracker.md, "Smoothing the start transient from the surviving
    /// hypothesis": with the road known this takes the smoother from 1.4–1.6 × its bound
    /// at 100 km/h to 0.91–0.93 ×).
    pub fn smoothed(&self) -> Option<Vec<Smoothed>> {
        match &self.inner {
            Inner::Four(t) => t.smoothed(),
            Inner::Five(t) => t.smoothed(),
        }
    }

    /// Starts (or restarts) the track from a known state instead of the next epoch's
    /// SDP fix: a vehicle that enters a tunnel from a road with GNSS, whose last fix
    /// and velocity are known, needs no cold start (no Gaussian-sum bank, no particle
    /// cloud; the first step predicts from `prior.time_s`). What the tracker held is
    /// forgotten, history included. A later gap, divergence or numerical reset
    /// restarts from the SDP fix as usual.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite time, state, covariance or offset;
    /// [`Error::InvalidParameter`] for a covariance that is not symmetric positive
    /// definite or an offset σ ≤ 0. On error the tracker is unchanged.
    pub fn start_from(&mut self, prior: &TrackPrior) -> Result<()> {
        match &mut self.inner {
            Inner::Four(t) => t.start_from(prior),
            Inner::Five(t) => t.start_from(prior),
        }
    }

    /// [`RssTracker::smoothed`] without the start transient smoothed: its steps keep the
    /// mixture's filtered estimates (what the smoother did before; for comparison).
    pub fn smoothed_without_start(&self) -> Option<Vec<Smoothed>> {
        match &self.inner {
            Inner::Four(t) => t.smoothed_without_start(),
            Inner::Five(t) => t.smoothed_without_start(),
        }
    }
}

impl Tracker for RssTracker {
    type Error = Error;

    fn method(&self) -> MethodId {
        match &self.inner {
            Inner::Four(t) => t.method,
            Inner::Five(t) => t.method,
        }
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate> {
        match &mut self.inner {
            Inner::Four(t) => t.step(epoch),
            Inner::Five(t) => t.step(epoch),
        }
    }

    fn reset(&mut self) {
        match &mut self.inner {
            Inner::Four(t) => t.reset(),
            Inner::Five(t) => t.reset(),
        }
    }

    /// The SDP fix (or centroid) the track was (re)started from, on the step that
    /// started it; `None` on the other steps, whose estimates rest on no coarse fix.
    fn last_coarse(&self) -> Option<&Estimate> {
        match &self.inner {
            Inner::Four(t) => t.last_coarse.as_ref(),
            Inner::Five(t) => t.last_coarse.as_ref(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MirrorHypothesis;
    use approx::assert_abs_diff_eq;
    use cv2x_rss_model::{LogDistance, Observation, RsuId, VehicleId};
    use nalgebra::Vector2;

    #[test]
    fn an_untested_epoch_ends_a_run_of_fix_test_failures() {
        // A decided track 25 m behind exact readings of a vehicle at (45, 5), inside the
        // three RSUs' hull: every tested epoch fails the fix test (the exact fix is the
        // vehicle, its CRB metres). Failing epochs every 0.1 s fire the restart once 1 s
        // has passed; one epoch with two readings (not tested) in between starts the
        // run again, so 1.0 s after the first failure nothing has fired yet.
        let config = RssTrackConfig {
            power_offset: None,
            fix_divergence: Some(crate::Divergence::default()),
            ..RssTrackConfig::default()
        };
        let truth = Position::new(45.0, 5.0);
        let P = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(0.25, 0.1, 0.25, 0.1));
        let predicted = Gaussian { x: SVector::<f64, 4>::new(20.0, 0.0, 5.0, 0.0), P };
        let run = |untested_at: Option<usize>| {
            let mut track = Track::<4>::new(config.clone(), MethodId::Cv2xLocaRss, false).unwrap();
            let first = epoch_at(0.0, truth);
            track.note_rsus(&first);
            (0..=10)
                .map(|k| {
                    let mut e = epoch_at(0.1 * k as f64, truth);
                    if Some(k) == untested_at {
                        e.observations.truncate(2);
                    }
                    track.check_fix(e.time_s, &e, &predicted);
                    track.pending == Some(Start::Divergence)
                })
                .collect::<Vec<bool>>()
        };
        let straight = run(None);
        assert_eq!(straight.iter().position(|&f| f), Some(10), "fires at 1.0 s: {straight:?}");
        let broken = run(Some(5));
        assert!(broken.iter().all(|&f| !f), "the untested epoch at 0.5 s restarts the run: {broken:?}");
    }

    /// The simulator's geometry beside an RSU row: near row y = −1 (x = 0, 60), far row
    /// y = 15 (x = 30); readings of a vehicle at `p` at their mean power.
    fn epoch_at(t: f64, p: Position) -> Epoch {
        let m = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let rsus = [(0, Position::new(0.0, -1.0)), (1, Position::new(30.0, 15.0)), (2, Position::new(60.0, -1.0))];
        let observations = rsus
            .iter()
            .map(|&(i, q)| Observation {
                rsu: RsuId::from(i),
                rsu_position: q,
                rssi_dbm: m.mean_rssi_dbm(nalgebra::distance(&p, &q)),
                path_loss: m,
            })
            .collect();
        Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations }
    }

    fn decided_track() -> Track<4> {
        let config =
            RssTrackConfig { power_offset: None, ..RssTrackConfig::default() }.with_mirror(MirrorHypothesis::default());
        let mut track = Track::<4>::new(config, MethodId::Cv2xLocaRss, false).unwrap();
        let P = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(0.5, 1.0, 0.5, 0.1));
        let g = Gaussian { x: SVector::<f64, 4>::new(15.0, 27.0, 1.75, 0.0), P };
        track.bank = vec![Component::alone(g)];
        track.last_time = Some(0.0);
        track.last_update_time = 0.0;
        track.pending = None;
        track
    }

    #[test]
    fn a_settled_start_leaves_one_hypothesis_chain_from_the_bank_start() {
        // A noise-free drive at 10 m/s past the RSU row: the bank starts at the first
        // epoch and settles within the drive.
        let config = RssTrackConfig { power_offset: None, ..RssTrackConfig::default() };
        let mut track = Track::<4>::new(config, MethodId::Cv2xLocaRss, true).unwrap();
        let mut settle = None;
        for k in 0..100 {
            let t = 0.1 * f64::from(k);
            track.step(&epoch_at(t, Position::new(10.0 + 10.0 * t, 1.75))).unwrap();
            if k == 0 {
                assert!(track.bank.len() > 1, "the bank starts undecided");
            }
            if settle.is_none() && track.bank.len() == 1 {
                settle = Some(k as usize);
            }
        }
        let settle = settle.unwrap();
        let h = track.history.as_ref().unwrap();
        let chain = &track.settled;
        // One step per history index from the start to the settling step, the first a
        // segment start and the rest not.
        assert_eq!(chain.iter().map(|c| c.0).collect::<Vec<_>>(), (0..=settle).collect::<Vec<_>>());
        assert!(chain[0].1.restart && h[0].restart);
        assert!(chain[1..].iter().all(|c| !c.1.restart));
        assert!(h[1..settle].iter().all(|s| s.restart), "the mixture's steps are segment starts");
        // Each prediction is the previous filtered estimate of the same hypothesis moved
        // by the constant-velocity transition, and the last step is the settled track's.
        for w in chain.windows(2) {
            let (prev, next) = (&w[0].1, &w[1].1);
            let expected = road_transition::<4>(next.dt_s, next.turn_rad) * prev.filtered.x;
            assert_abs_diff_eq!(next.predicted.x, expected, epsilon = 1e-9);
        }
        assert_eq!(chain[settle].1.filtered, h[settle].filtered);
        assert!(track.start_lines.is_none());
    }

    #[test]
    fn the_image_is_spawned_across_the_near_row_once_per_line_with_its_weight() {
        let mut track = decided_track();
        let e = epoch_at(0.0, Position::new(15.0, 1.75));
        track.spawn_mirror(&e);
        assert_eq!(track.bank.len(), 2);
        let (t, i) = (&track.bank[0], &track.bank[1]);
        // By hand: (15, 1.75) across y = −1 is (15, −3.75), the velocity unchanged
        // (it runs along the row), the weights 0.999 and 0.001.
        assert_abs_diff_eq!(i.g.x, SVector::<f64, 4>::new(15.0, 27.0, -3.75, 0.0), epsilon = 1e-12);
        assert_abs_diff_eq!(t.log_weight.exp(), 0.999, epsilon = 1e-12);
        assert_abs_diff_eq!(i.log_weight.exp(), 0.001, epsilon = 1e-12);
        assert!(t.mirror && i.mirror && i.image && !t.image);
        assert_eq!(track.mirror_line, Some((RsuId::from(0), RsuId::from(2))));
        // The same line again spawns nothing more, after the pair is decided.
        track.bank.truncate(1);
        track.spawn_mirror(&e);
        assert_eq!(track.bank.len(), 1);
    }

    #[test]
    fn the_pair_is_reweighted_by_each_components_likelihood_and_not_collapsed() {
        let mut track = decided_track();
        track.spawn_mirror(&epoch_at(0.0, Position::new(15.0, 1.75)));
        let bank = track.bank.clone();
        // One step of 0.1 s on the truth's readings; the expected weights by hand from
        // each component's own prediction and update (`filter`), normalised.
        let e = epoch_at(0.1, Position::new(17.7, 1.75));
        let settings = track.settings();
        let lls: Vec<f64> = bank
            .iter()
            .map(|c| {
                let (g, _) = predict_along(&c.g, 0.1, track.config.accel_sigma_mps2, 0.0, |_| None).unwrap();
                c.log_weight + update(&g, &e.observations, &settings).unwrap().log_likelihood
            })
            .collect();
        let image_weight = 1.0 / (1.0 + (lls[0] - lls[1]).exp());
        track.step(&e).unwrap();
        assert_eq!(track.bank.len(), 2, "the image holds more than the prune weight: {image_weight}");
        assert!(image_weight < 1e-3, "the truth's readings favour the track: {image_weight}");
        assert_abs_diff_eq!(track.bank[1].log_weight.exp(), image_weight, epsilon = 1e-12);
        assert_abs_diff_eq!(track.bank[0].log_weight.exp(), 1.0 - image_weight, epsilon = 1e-12);
    }

    /// A track at the origin (P = I, weight `w`) and its image 4 m across (y = 4,
    /// P = 2I, weight 1 − w), a live mirror pair; reporting `estimate`.
    fn pair(w: f64, estimate: MirrorEstimate) -> Track<4> {
        let mirror = MirrorHypothesis { estimate, ..MirrorHypothesis::default() };
        let config = RssTrackConfig { power_offset: None, ..RssTrackConfig::default() }.with_mirror(mirror);
        let mut track = Track::<4>::new(config, MethodId::Cv2xLocaRss, false).unwrap();
        let I = SMatrix::<f64, 4, 4>::identity();
        let at = |y: f64, s: f64| Gaussian { x: SVector::<f64, 4>::new(0.0, 0.0, y, 0.0), P: I * s };
        let c = |log_weight: f64, g: Gaussian<4>, image: bool| Component {
            log_weight,
            g,
            nis: 0.0,
            turn: 0.0,
            mirror: true,
            image,
            line: 0,
        };
        track.bank = vec![c(w.ln(), at(0.0, 1.0), false), c((1.0 - w).ln(), at(4.0, 2.0), true)];
        track
    }

    /// The reported position and its covariance (m, m²).
    fn reported(track: &Track<4>) -> (Position, Matrix2<f64>) {
        let s = track.state().unwrap();
        (s.position, s.position_covariance)
    }

    #[test]
    fn the_heavier_component_is_reported_with_the_second_moment_about_it_by_hand() {
        // Track heavier (0.75): its mean (0, 0); about it, 0.75·I + 0.25·(2I + ddᵀ) with
        // d = (0, 4): diag(1.25, 1.25 + 0.25·16) = diag(1.25, 5.25).
        let (p, c) = reported(&pair(0.75, MirrorEstimate::HeavierComponent));
        assert_abs_diff_eq!(p, Position::new(0.0, 0.0), epsilon = 1e-12);
        assert_abs_diff_eq!(c, Matrix2::new(1.25, 0.0, 0.0, 5.25), epsilon = 1e-12);
        // The mixture's mean instead: y = 0.25·4 = 1; variance 1.25 + 0.75·1² + 0.25·3² =
        // 4.25, one (m̄ − m_h)² = 1 below the heavier component's.
        let (p, c) = reported(&pair(0.75, MirrorEstimate::MixtureMean));
        assert_abs_diff_eq!(p, Position::new(0.0, 1.0), epsilon = 1e-12);
        assert_abs_diff_eq!(c, Matrix2::new(1.25, 0.0, 0.0, 4.25), epsilon = 1e-12);
        // Image heavier (0.75): its mean (0, 4); about it 0.75·2I + 0.25·(I + ddᵀ):
        // diag(1.75, 1.75 + 4) = diag(1.75, 5.75).
        let (p, c) = reported(&pair(0.25, MirrorEstimate::HeavierComponent));
        assert_abs_diff_eq!(p, Position::new(0.0, 4.0), epsilon = 1e-12);
        assert_abs_diff_eq!(c, Matrix2::new(1.75, 0.0, 0.0, 5.75), epsilon = 1e-12);
    }

    #[test]
    fn on_a_tie_the_track_is_reported_not_its_image() {
        // 0.5 / 0.5: the track, with 0.5·I + 0.5·(2I + ddᵀ) = diag(1.5, 1.5 + 8).
        let (p, c) = reported(&pair(0.5, MirrorEstimate::HeavierComponent));
        assert_abs_diff_eq!(p, Position::new(0.0, 0.0), epsilon = 1e-12);
        assert_abs_diff_eq!(c, Matrix2::new(1.5, 0.0, 0.0, 9.5), epsilon = 1e-12);
        // Whichever comes first wins a tie; NaN never does, and without a finite
        // weight there is nothing to report.
        assert_eq!(heavier_index(&[-0.1, -0.1, -0.2]), Some(0));
        assert_eq!(heavier_index(&[-0.2, -0.1, -0.1]), Some(1));
        assert_eq!(heavier_index(&[f64::NAN, -3.0]), Some(1));
        assert_eq!(heavier_index(&[f64::NEG_INFINITY, f64::NAN]), None);
        assert_eq!(heavier_index(&[]), None);
    }

    #[test]
    fn the_start_banks_hypotheses_always_report_their_mixture() {
        // Not a mirror pair (the start bank's undecided hypotheses): the mixture.
        let mut track = pair(0.75, MirrorEstimate::HeavierComponent);
        for c in &mut track.bank {
            c.mirror = false;
        }
        let (p, c) = reported(&track);
        assert_abs_diff_eq!(p, Position::new(0.0, 1.0), epsilon = 1e-12);
        assert_abs_diff_eq!(c[(1, 1)], 4.25, epsilon = 1e-12);
        // One component: itself, whatever the setting.
        track.bank.truncate(1);
        let (p, c) = reported(&track);
        assert_abs_diff_eq!(p, Position::new(0.0, 0.0), epsilon = 1e-12);
        assert_abs_diff_eq!(c, Matrix2::identity(), epsilon = 1e-12);
    }

    #[test]
    fn a_step_with_a_live_pair_reports_the_heavier_components_mean() {
        for estimate in [MirrorEstimate::HeavierComponent, MirrorEstimate::MixtureMean] {
            let mut track = decided_track();
            track.config.mirror = Some(MirrorHypothesis { estimate, ..MirrorHypothesis::default() });
            track.spawn_mirror(&epoch_at(0.0, Position::new(15.0, 1.75)));
            let out = track.step(&epoch_at(0.1, Position::new(17.7, 1.75))).unwrap();
            assert_eq!(track.bank.len(), 2);
            let (t, i) = (track.bank[0], track.bank[1]);
            let heavier = t.g.position();
            let (wt, wi) = (t.log_weight.exp(), i.log_weight.exp());
            let mean = Position::new(wt * t.g.x[0] + wi * i.g.x[0], wt * t.g.x[2] + wi * i.g.x[2]);
            // The two differ by the image's weight times the 5.5 m across: millimetres.
            assert!(nalgebra::distance(&heavier, &mean) > 1e-4);
            let expected = if estimate == MirrorEstimate::HeavierComponent { heavier } else { mean };
            assert_abs_diff_eq!(out.position, expected, epsilon = 1e-9);
            // The reported covariance is the second moment about the reported point.
            let d = |c: &Component<4>| Vector2::new(c.g.x[0] - expected.x, c.g.x[2] - expected.y);
            let block = |c: &Component<4>| c.g.position_covariance();
            let about = (block(&t) + d(&t) * d(&t).transpose()) * wt + (block(&i) + d(&i) * d(&i).transpose()) * wi;
            assert_abs_diff_eq!(out.covariance.unwrap(), about, epsilon = 1e-9);
        }
    }
}
