//! [`RssTrackConfig`]: every setting of the raw-RSS tracker, each part a switch, with
//! documented defaults that come from the physics of the scenario, not from a test's
//! error.

use std::collections::BTreeMap;

use cv2x_rss_model::{Error, Result, RsuId, param};

/// The prior of a (re)started track around its SDP fix.
///
/// # Units
/// Standard deviations in m and m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialSigma {
    /// Position, per axis (m). Default 10 m: the order of the single-fix Cramér–Rao
    /// bound midway between RSUs at the paper's 60 m spacing (about 10 m laterally, see
    /// `cv2x_ukf_track::TrackerConfig::cvlc`), so the SDP fix is trusted no more than one
    /// snapshot can deserve.
    pub position_m: f64,
    /// Along-road velocity (m/s): along x, or along the road's direction at the start
    /// fix with [`RssTrackConfig::align_to_road`] (likewise `vy_mps` across it). Default 15 m/s: the direction of travel is unknown;
    /// ±30 m/s at 2σ covers 25–100 km/h either way (the tuned UKF's value).
    pub vx_mps: f64,
    /// Across-road velocity (m/s). Default 1 m/s: the peak lateral speed of a 3.5 m lane
    /// change in 4 s is `(W/2)(π/T) ≈ 1.4 m/s`.
    pub vy_mps: f64,
}

impl Default for InitialSigma {
    fn default() -> Self {
        InitialSigma { position_m: 10.0, vx_mps: 15.0, vy_mps: 1.0 }
    }
}

/// The vehicle's unknown power offset b (dB), estimated jointly as a fifth state: every
/// reading of the vehicle is shifted by the same b (its on-board unit's transmit power
/// and antenna gains differ from the nominal P0 of the RSU table).
///
/// # Units
/// dB and dB/√s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerOffset {
    /// Prior standard deviation of b (dB). Default 3 dB: on-board units differ by
    /// "several dB" (issue 14); 3GPP TS 36.101 allows ±2 dB on the 23 dBm class-3
    /// output power alone, before antenna and cable differences.
    pub prior_sigma_db: f64,
    /// Random-walk intensity of b (dB/√s). Default 0.01 dB/√s (0.17 dB over a 5 min
    /// drive): the offset is a property of the hardware; the small drift only keeps the
    /// filter from becoming certain of it (temperature drift of the PA).
    pub drift_db_per_sqrt_s: f64,
}

impl Default for PowerOffset {
    fn default() -> Self {
        PowerOffset { prior_sigma_db: 3.0, drift_db_per_sqrt_s: 0.01 }
    }
}

/// The test that declares a track lost: the normalised innovation squared of an epoch,
/// $\nu^\top S^{-1}\nu$ at the prediction, above the χ² quantile `probability` (N
/// degrees of freedom for N readings) on every epoch for `duration_s` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// The χ² probability of the per-epoch test. Default 0.9999.
    pub probability: f64,
    /// How long the test must fail without a break before the track is restarted from
    /// the SDP fix (s). Default 1 s (ten epochs at the paper's Δt = 0.1 s: a consistent
    /// track fails ten tests in a row with probability 10⁻⁴⁰).
    pub duration_s: f64,
}

impl Default for Divergence {
    fn default() -> Self {
        Divergence { probability: 0.9999, duration_s: 1.0 }
    }
}

/// The Gaussian-sum start: the prior of the along-road velocity, N(0, σ_v²), split into
/// `hypotheses` Gaussians N(μⱼ, σ_c²) on a grid of spacing 2σ_c, each run as its own
/// iterated EKF and weighted by the likelihood of the readings (Alspach & Sorenson,
/// IEEE TAC 17(4), 1972) until one holds 99.9 % of the weight.
///
/// Why: at a start the direction of travel is unknown, and outside the RSUs' hull (the
/// first and last metres of a road, Fig. 6 (iii)) a single Gaussian locks onto the
/// mirror solution — behind the first RSU, driving away — which fits the readings as
/// well for the first seconds. Each hypothesis is nearly linear; the mixture is not.
///
/// # Units
/// m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartBank {
    /// The number of hypotheses. Default 5 (means 0, ±12, ±24 m/s with the defaults:
    /// 25–100 km/h either way).
    pub hypotheses: usize,
    /// σ_c, the along-road velocity standard deviation of each (m/s). Default 6 m/s.
    pub component_sigma_mps: f64,
}

impl Default for StartBank {
    fn default() -> Self {
        StartBank { hypotheses: 5, component_sigma_mps: 6.0 }
    }
}

/// The particle-filter start ([`crate::particle`]): a Rao-Blackwellised bootstrap
/// particle filter over `[x, vₓ, y, v_y]` (the power offset marginalised per particle),
/// drawn from the start prior around the SDP fix, run from every (re)start until its
/// cloud is Gaussian enough, then handed to the iterated EKF as the cloud's moments. It
/// replaces the Gaussian-sum start ([`StartBank`]) while it runs.
///
/// Why: outside the RSUs' hull in the first seconds (and after a gap) the posterior is
/// not Gaussian — the true track and its mirror behind the first RSU fit alike — and a
/// fixed bank of vₓ hypotheses can settle on the wrong one (`docs/tracker.md`, "Where the
/// tracker still misses"). A particle cloud carries every mode with its likelihood.
///
/// # Units
/// m/s, s; counts and fractions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleStart {
    /// The number of particles. Default 1000: the start prior spans about 40 m × 60 m/s ×
    /// 40 m × 4 m/s at 2σ, and one epoch's three readings narrow the position to a few
    /// metres, so a few hundred particles survive the first update; 1000 keeps the
    /// effective sample size in the hundreds between resamplings.
    pub particles: usize,
    /// Resample (systematic) when the effective sample size falls under this fraction of
    /// the particles. Default 0.5, the usual threshold (Doucet & Johansen 2009).
    pub resample_below: f64,
    /// The hand-over width in vₓ (m/s): the cloud's vₓ standard deviation must be at most
    /// this. Default 6 m/s, the σ of one hypothesis of the Gaussian-sum start
    /// ([`StartBank::component_sigma_mps`]): the widest vₓ Gaussian the iterated EKF is
    /// started with here. (The position width is [`InitialSigma::position_m`], for the
    /// same reason.)
    pub max_vx_sigma_mps: f64,
    /// The hand-over direction test: the share of the cloud's weight on one sign of vₓ
    /// must be at least this. Default 0.999, the weight at which the Gaussian-sum start
    /// collapses to one hypothesis. Why: the mirror behind the first RSU is the track
    /// driving the other way, and while the readings cannot yet tell the two apart the
    /// cloud can be unimodal and narrow (their positions are a few metres apart in the
    /// first second); a single Gaussian handed over then follows either.
    pub direction_probability: f64,
    /// The hand-over shape test: the largest |excess kurtosis| allowed along each
    /// principal axis of the cloud. Default 0.5: an equal two-mode mixture reaches −0.5
    /// where it becomes bimodal (separation 2σ), see [`crate::particle`].
    pub kurtosis_tolerance: f64,
    /// The longest the particle filter runs (s) before it hands over whatever its shape.
    /// Default 10 s: by then the vehicle has crossed at least one RSU spacing at 25 km/h
    /// (69 m), and the cold-start errors of `docs/tracker.md` all end within 4 s.
    pub max_duration_s: f64,
    /// The seed of the ChaCha8 stream. The stream of a start is this seed mixed with the
    /// vehicle's id (its text), the start's count and its epoch time, so every vehicle has
    /// its own stream and the result does not depend on how many threads localize the
    /// vehicles. Default 14 (the number; any value).
    pub seed: u64,
}

impl Default for ParticleStart {
    fn default() -> Self {
        ParticleStart {
            particles: 1000,
            resample_below: 0.5,
            max_vx_sigma_mps: 6.0,
            direction_probability: 0.999,
            kurtosis_tolerance: 0.5,
            max_duration_s: 10.0,
            seed: 14,
        }
    }
}

/// The mirror hypothesis: once the start has decided (one Gaussian left), the track
/// carries a second Gaussian, its image across the line through two heard RSUs that
/// keeps its course (the image's velocity within the track's own velocity σ) and whose
/// reflection the other readings can least rule out ([`crate::mirror`]). Both are
/// predicted and updated by the iterated EKF and weighted by the readings' likelihood
/// (the Laplace approximation of the Gaussian-sum start); the estimate is the
/// mixture's moments, or the heavier component's mean ([`MirrorHypothesis::estimate`]).
/// A component whose weight falls below 10⁻⁴ (the start bank's prune
/// weight) is dropped; a new image is spawned when the line changes (a new pair of RSUs),
/// once per line, and only if it lies outside the track's own Gaussian (squared
/// Mahalanobis distance ≥ 1, the start bank's merge distance).
///
/// Why: without a map the image of the vehicle across the near RSU row fits two of the
/// three readings exactly and the third within about 1 dB, and a single Gaussian can
/// settle on it — from the start, or at an RSU passage — and follow it for tens of
/// seconds (`docs/tracker.md`, "Without a map: the mirror across the near RSU row").
/// A second Gaussian lets the readings move the weight back.
///
/// # Units
/// A probability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MirrorHypothesis {
    /// The weight an image is spawned with (the track keeps the rest). Default 10⁻³,
    /// one minus the start bank's collapse weight (99.9 %): the image re-enters at the
    /// weight at which the start would have stopped carrying a hypothesis, so it is
    /// not favoured by its spawn, and it is dropped again once the readings favour the
    /// track by a further factor of 10 (the prune weight 10⁻⁴). Not fitted to a result.
    pub spawn_weight: f64,
    /// What a step reports while a track–image pair lives. Default
    /// [`MirrorEstimate::MixtureMean`] (the variant measured first; `docs/tracker.md`
    /// measures both).
    pub estimate: MirrorEstimate,
}

impl Default for MirrorHypothesis {
    fn default() -> Self {
        MirrorHypothesis { spawn_weight: 1e-3, estimate: MirrorEstimate::MixtureMean }
    }
}

/// The point (and covariance) a step reports while the mirror hypothesis carries a
/// track–image pair ([`MirrorHypothesis::estimate`]). With one Gaussian left the two
/// agree; the start bank's undecided hypotheses always report their mixture's moments.
///
/// # Why a choice
/// The mixture's mean $\bar m = \sum_k w_k m_k$ is the posterior mean, the point of least
/// expected squared error (MMSE), and its covariance
/// $\Sigma = \sum_k w_k (P_k + (m_k - \bar m)(m_k - \bar m)^\top)$ is the posterior's. But
/// when the two means are far apart against their covariances — a track and its image
/// across an RSU row, 5–30 m apart with σ of a metre or two — the posterior is bimodal
/// and $\bar m$ lies between the modes, where its density is low: a position the vehicle
/// is almost certainly not at, reported with a covariance stretched along the line
/// between the modes to say so. Multiple-hypothesis tracking reports the best
/// hypothesis instead (Reid 1979; Blackman 2004), the maximum a posteriori choice among
/// the components: a point where the vehicle plausibly is, at the price of a larger
/// expected squared error when the weights are near ½ (the MMSE point is optimal for
/// that loss by definition).
///
/// # The covariance reported with the heavier component
/// Not its own $P_h$: that ignores the weight on the other mode and would make the NEES
/// over-confident exactly when the pair is undecided. Not the mixture's $\Sigma$ either:
/// that is the spread about $\bar m$, and the reported point is $m_h$, so it misses the
/// offset $\bar m - m_h$. The reported covariance is the posterior's second moment about
/// the reported point,
/// $E[(x - m_h)(x - m_h)^\top] = \sum_k w_k (P_k + (m_k - m_h)(m_k - m_h)^\top)
/// = \Sigma + (\bar m - m_h)(\bar m - m_h)^\top$,
/// the expected squared error of what is reported under the tracker's own posterior, so
/// the NEES stays honest; it is never smaller than the mixture's covariance (the
/// conservative choice for the mean) and equals $P_h$ once the other weight vanishes. For
/// two components, $w_h P_h + w_o (P_o + d d^\top)$ with $d = m_o - m_h$.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MirrorEstimate {
    /// The mixture's moments (the posterior mean and covariance; MMSE).
    #[default]
    MixtureMean,
    /// The mean of the heavier component, with the posterior's second moment about it
    /// (above). On an exact tie of the weights, the track the image was spawned from
    /// (the incumbent: the readings have not yet moved the lead).
    HeavierComponent,
}

/// The road as a prior on the lateral position: a centre-line polyline and a half
/// width. Inside the corridor the prior is flat; outside it the MAP cost grows by
/// $((|l| - w)/s)^2$ with $l$ the distance to the centre line (a soft inequality
/// constraint, so a vehicle inside the road is not pulled towards the centre and the
/// Cramér–Rao bound of an interior point is unchanged).
///
/// Why: the readings of one RSU are symmetric about every line through it; beside an
/// RSU row (RSUs 1 m off the road edge) the mirror image of the true position across
/// that row, off the road, can fit the readings nearly as well, and a Gaussian track
/// can lock onto it. The road excludes it.
///
/// The first and last segments are extended beyond the polyline's ends, so a road that
/// continues beyond the map is not cut off.
///
/// # Units
/// m.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// The centre line, at least two points (m).
    pub centre: Vec<cv2x_rss_model::Position>,
    /// Half the width of the drivable corridor (m): every lane of either direction.
    pub half_width_m: f64,
    /// The softness s of the edges (m). Default 0.5 m: a vehicle's GNSS-free map
    /// position is not better known than half a metre.
    pub softness_m: f64,
}

impl Road {
    /// A straight road along the x axis of the RSUs' frame from `x0` to `x1`, between
    /// `y_min` and `y_max` (the simulator's frame: y from the right edge).
    pub fn straight(x0: f64, x1: f64, y_min: f64, y_max: f64) -> Self {
        let yc = 0.5 * (y_min + y_max);
        Road {
            centre: vec![cv2x_rss_model::Position::new(x0, yc), cv2x_rss_model::Position::new(x1, yc)],
            half_width_m: 0.5 * (y_max - y_min).abs(),
            softness_m: 0.5,
        }
    }

    /// The signed excess distance outside the corridor of `p` and the unit normal
    /// pointing away from the centre line: `None` inside the corridor.
    pub fn excess(&self, p: &cv2x_rss_model::Position) -> Option<(f64, nalgebra::Vector2<f64>)> {
        let (dist, d, _) = self.nearest(p)?;
        let excess = dist - self.half_width_m;
        (excess > 0.0 && dist > 0.0).then(|| (excess, d / dist))
    }

    /// The road's local direction at `p`: the unit tangent $(\cos\theta, \sin\theta)$
    /// of the centre-line segment nearest to `p` (the end segments extended, as in
    /// [`Road::excess`]), pointing from the segment's first vertex to its second. `None`
    /// only for a road whose segments all have zero length.
    ///
    /// Its sign is the polyline's order, and nothing here depends on it: an along/across
    /// covariance is the same at θ and θ + π, and the start's velocity hypotheses are
    /// symmetric about zero. A segment along an axis gives the exact unit vector (for
    /// `Road::straight`, `(1, 0)`: then the road-aligned model is the axis-aligned one
    /// bit for bit).
    pub fn direction(&self, p: &cv2x_rss_model::Position) -> Option<nalgebra::Vector2<f64>> {
        let (_, _, i) = self.nearest(p)?;
        let ab = self.centre[i + 1] - self.centre[i];
        Some(ab / ab.norm())
    }

    /// The distance from `p` to the nearest centre-line segment, the vector from that
    /// segment's nearest point to `p`, and the segment's index.
    fn nearest(&self, p: &cv2x_rss_model::Position) -> Option<(f64, nalgebra::Vector2<f64>, usize)> {
        let n = self.centre.len();
        let mut best: Option<(f64, nalgebra::Vector2<f64>, usize)> = None;
        for i in 0..n.saturating_sub(1) {
            let (a, b) = (self.centre[i], self.centre[i + 1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            if len2 <= 0.0 {
                continue;
            }
            let mut u = (p - a).dot(&ab) / len2;
            // Extend the end segments; clamp the inner ones.
            if i > 0 {
                u = u.max(0.0);
            }
            if i + 2 < n {
                u = u.min(1.0);
            }
            let d = p - (a + ab * u);
            let dist = d.norm();
            if best.is_none_or(|(bd, _, _)| dist < bd) {
                best = Some((dist, d, i));
            }
        }
        best
    }

    /// Checks the road: at least two finite vertices, a positive half width and softness.
    ///
    /// # Errors
    /// The first invalid field, named `road.*`.
    pub fn validate(&self) -> Result<()> {
        param::at_least("road.centre", self.centre.len(), 2)?;
        for p in &self.centre {
            param::finite("road.centre", p.x)?;
            param::finite("road.centre", p.y)?;
        }
        param::positive("road.half_width_m", self.half_width_m)?;
        param::positive("road.softness_m", self.softness_m)?;
        Ok(())
    }
}

/// The settings of [`RssTracker`](crate::RssTracker). Every part of the method is a
/// switch (`None`/`false`/`1`), so each can be measured alone (the ablation of
/// `docs/tracker.md`).
///
/// # Units
/// Metres, seconds, dB, m/s².
#[derive(Debug, Clone, PartialEq)]
pub struct RssTrackConfig {
    /// DWNA acceleration standard deviations (along, across the road) in m/s²: along
    /// the x and y axes of the RSUs' frame, or along the road's local direction with a
    /// road and [`RssTrackConfig::align_to_road`]. Default
    /// (0.5, 1.0): speed fluctuations of cruising traffic, and a 3.5 m lane change in
    /// 4 s, whose sinusoidal profile peaks at `(W/2)(π/T)² ≈ 1.1 m/s²` — the values of
    /// the tuned UKF and of the reproduction's posterior CRB.
    pub accel_sigma_mps2: [f64; 2],
    /// The prior of a (re)started track.
    pub initial: InitialSigma,
    /// The joint power offset state, or `None` to trust every P0 exactly. Default on.
    pub power_offset: Option<PowerOffset>,
    /// The Gaussian-sum start, or `None` for one Gaussian. Default on.
    pub start_bank: Option<StartBank>,
    /// The particle-filter start, or `None` (the default: the Gaussian-sum start runs;
    /// measured against it in `docs/tracker.md`). When set, it runs at every (re)start
    /// instead of [`RssTrackConfig::start_bank`].
    pub particle_start: Option<ParticleStart>,
    /// The road as a prior on the lateral position, or `None` (the default: the
    /// facade has no map; give one with [`RssTrackConfig::with_road`]).
    pub road: Option<Road>,
    /// The mirror hypothesis after the start, or `None` (the default; measured in
    /// `docs/tracker.md`). Set with [`RssTrackConfig::with_mirror`].
    pub mirror: Option<MirrorHypothesis>,
    /// With a [`road`](RssTrackConfig::road): align the motion model and the start
    /// prior's velocity with the road's local direction ([`Road::direction`]) instead of
    /// the x and y axes of the RSUs' frame. Default `true`; without a road it has no
    /// effect (the axes are then the only directions there are, and the behaviour is
    /// that of a tracker without the switch).
    ///
    /// What it aligns: the DWNA acceleration covariance of every prediction,
    /// $\Sigma_a = R(\theta)\,\mathrm{diag}(\sigma_\text{along}^2, \sigma_\text{across}^2)\,R(\theta)^\top$
    /// with θ the road's direction at the predicted position
    /// ([`cv2x_rss_model::motion::dwna_correlated`]); the transition, which turns the
    /// velocity with the road where it curves ([`crate::model::road_transition`]; the
    /// constant-velocity one on a straight road); the start prior's velocity (the
    /// Gaussian-sum start's hypotheses along the road, the across-road σ across it, and
    /// the particle start's draws likewise) at the start fix; and the matching bound
    /// ([`crate::bound`]), which uses the same F, Q and prior.
    ///
    /// Why on by default: [`RssTrackConfig::accel_sigma_mps2`] and [`InitialSigma`] are
    /// along/across the **road** (cruising speed changes against lane changes; the
    /// direction of travel unknown, the lateral speed small). On a road that is not the x
    /// axis of the frame — any user map, any curve — the axis-aligned model puts the
    /// small lateral σ on the wrong axis, and its start hypotheses drive off the road.
    /// For a road along x (the simulator's, [`Road::straight`]) θ = 0 and the two
    /// agree bit for bit (tested). `false` keeps the axis-aligned model (the ablation of
    /// `docs/tracker.md`, "Road-aligned motion and heading").
    pub align_to_road: bool,
    /// The maximum number of Gauss–Newton iterations of the update (1: the plain EKF,
    /// linearised at the prediction). Default 10; the iteration stops earlier once a
    /// step moves the position by less than 1 mm.
    pub iterations: usize,
    /// The Huber threshold k (in standard deviations of a reading): a reading whose
    /// residual exceeds kσ is down-weighted to influence kσ. `None`: Gaussian
    /// likelihood. Default 2.0 (relative efficiency ≈ 0.99 under Gaussian noise, only
    /// 4.6 % of clean readings are touched; a reading 10σ off counts one fifth).
    pub huber_k: Option<f64>,
    /// The fewest readings an epoch needs to update the track (epochs with fewer are
    /// predict-only). Default 1: a raw-RSS update uses even one reading, where a
    /// coarse-fix filter must predict through the epoch (it has no fix).
    pub min_readings: usize,
    /// A track that has had no update for longer than this (s) is restarted from the SDP
    /// fix at the next locatable epoch. Default 5 s: after 5 s of prediction the lateral
    /// standard deviation grows by σₐT²/2 ≈ 12 m, more than a fix's, so the prediction
    /// no longer helps.
    pub restart_gap_s: f64,
    /// Whether a restart after a gap ([`RssTrackConfig::restart_gap_s`]) keeps the
    /// track's along-road speed: the position restarts from the SDP fix (the
    /// prediction's is no longer worth more) and the lateral velocity from its cold
    /// prior, but the direction of travel and the speed — predicted across the gap by
    /// the motion model — are still known, so the start needs no Gaussian-sum split
    /// over the direction of travel (nor a particle cloud). `false` restarts cold, as
    /// the first start (docs/tracker.md, "Restarting after a gap").
    /// A divergence or numerical restart is always cold: its velocity is not trusted.
    pub keep_velocity_across_gaps: bool,
    /// The divergence test, or `None` to never restart a consistent-looking track.
    pub divergence: Option<Divergence>,
    /// The track tested against the snapshot fix, or `None` (the default) for no such
    /// test: on every epoch of a decided track with at least three readings, the
    /// squared Mahalanobis distance between the predicted position and the epoch's SDP
    /// fix (of the readings as logged, offset 0), with the sum of the prediction's
    /// covariance and the fix's CRB (the Fisher information of the epoch's readings at
    /// the fix, the power offset a nuisance with its prior σ), above the χ²₂ quantile
    /// `probability` on every such epoch for `duration_s` restarts the track as the
    /// divergence test does, but with the power offset's prior instead of the track's
    /// offset estimate (which other restarts keep). An epoch is tested only where the
    /// prediction lies inside the hull of the RSUs heard so far (beyond it, at a road's
    /// end, a snapshot has a mirror solution its CRB does not describe); an untested
    /// epoch ends a run of failures, as a passing one does. Why: in a lag mode the track trails the vehicle and the
    /// power offset absorbs the range error, so the innovations stay consistent and
    /// [`RssTrackConfig::divergence`] never fires, while the snapshot fix, which does
    /// not share the track's offset, is tens of metres away (docs/tracker.md, "Testing
    /// the track against the snapshot fix").
    pub fix_divergence: Option<Divergence>,
    /// Per-RSU standard errors of the C-RSU exponent γ̂ᵢ (from
    /// `cv2x_crsu_correct::RsuCalibration::std_error`). With one, the reading variance is
    /// $\sigma_i^2 + (10\log_{10}(d_i/d_0))^2\,\mathrm{se}(\hat\gamma_i)^2$ (the delta
    /// method on Eq. 1). Empty by default (the facade fills it when stage 3 ran).
    pub gamma_std_errors: BTreeMap<RsuId, f64>,
}

impl Default for RssTrackConfig {
    fn default() -> Self {
        RssTrackConfig {
            accel_sigma_mps2: [0.5, 1.0],
            initial: InitialSigma::default(),
            power_offset: Some(PowerOffset::default()),
            start_bank: Some(StartBank::default()),
            particle_start: None,
            road: None,
            mirror: None,
            align_to_road: true,
            iterations: 10,
            huber_k: Some(2.0),
            min_readings: 1,
            restart_gap_s: 5.0,
            keep_velocity_across_gaps: false,
            divergence: Some(Divergence::default()),
            fix_divergence: None,
            gamma_std_errors: BTreeMap::new(),
        }
    }
}

impl RssTrackConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] or [`Error::NonFinite`] naming the setting
    /// (`accel_sigma_x_mps2`, `initial.position_m`, `power_offset.prior_sigma_db`,
    /// `iterations`, `huber_k`, `min_readings`, `restart_gap_s`,
    /// `divergence.probability`, `gamma_std_error`, …).
    pub fn validate(&self) -> Result<()> {
        param::non_negative("accel_sigma_x_mps2", self.accel_sigma_mps2[0])?;
        param::non_negative("accel_sigma_y_mps2", self.accel_sigma_mps2[1])?;
        param::positive("initial.position_m", self.initial.position_m)?;
        param::positive("initial.vx_mps", self.initial.vx_mps)?;
        param::positive("initial.vy_mps", self.initial.vy_mps)?;
        if let Some(b) = &self.power_offset {
            param::positive("power_offset.prior_sigma_db", b.prior_sigma_db)?;
            param::non_negative("power_offset.drift_db_per_sqrt_s", b.drift_db_per_sqrt_s)?;
        }
        if let Some(b) = &self.start_bank {
            param::at_least("start_bank.hypotheses", b.hypotheses, 1)?;
            if b.hypotheses > 15 {
                return Err(Error::invalid_text(
                    "start_bank.hypotheses",
                    b.hypotheses.to_string(),
                    "must be at most 15",
                ));
            }
            param::positive("start_bank.component_sigma_mps", b.component_sigma_mps)?;
        }
        if let Some(p) = &self.particle_start {
            param::at_least("particle_start.particles", p.particles, 2)?;
            if p.particles > 1_000_000 {
                return Err(Error::invalid_text(
                    "particle_start.particles",
                    p.particles.to_string(),
                    "must be at most 1000000",
                ));
            }
            param::open_probability("particle_start.resample_below", p.resample_below)?;
            param::positive("particle_start.max_vx_sigma_mps", p.max_vx_sigma_mps)?;
            param::open_probability("particle_start.direction_probability", p.direction_probability)?;
            param::positive("particle_start.kurtosis_tolerance", p.kurtosis_tolerance)?;
            param::positive("particle_start.max_duration_s", p.max_duration_s)?;
        }
        if let Some(r) = &self.road {
            r.validate()?;
        }
        if let Some(m) = &self.mirror {
            param::open_probability("mirror.spawn_weight", m.spawn_weight)?;
            if m.spawn_weight >= 0.5 {
                return Err(Error::invalid(
                    "mirror.spawn_weight",
                    m.spawn_weight,
                    "must be below 0.5 (the track keeps the rest)",
                ));
            }
        }
        param::at_least("iterations", self.iterations, 1)?;
        if self.iterations > 100 {
            return Err(Error::invalid_text("iterations", self.iterations.to_string(), "must be at most 100"));
        }
        if let Some(k) = self.huber_k {
            param::positive("huber_k", k)?;
        }
        param::at_least("min_readings", self.min_readings, 1)?;
        param::positive("restart_gap_s", self.restart_gap_s)?;
        if let Some(d) = &self.divergence {
            param::open_probability("divergence.probability", d.probability)?;
            param::positive("divergence.duration_s", d.duration_s)?;
        }
        if let Some(d) = &self.fix_divergence {
            param::open_probability("fix_divergence.probability", d.probability)?;
            param::positive("fix_divergence.duration_s", d.duration_s)?;
        }
        for &se in self.gamma_std_errors.values() {
            param::non_negative("gamma_std_error", se)?;
        }
        Ok(())
    }

    /// The same settings with per-RSU standard errors of γ̂ᵢ (see
    /// [`RssTrackConfig::gamma_std_errors`]).
    pub fn with_gamma_std_errors(mut self, std_errors: impl IntoIterator<Item = (RsuId, f64)>) -> Self {
        self.gamma_std_errors = std_errors.into_iter().collect();
        self
    }

    /// The same settings with the particle-filter start `start` (see
    /// [`RssTrackConfig::particle_start`]).
    pub fn with_particle_start(mut self, start: ParticleStart) -> Self {
        self.particle_start = Some(start);
        self
    }

    /// The same settings with the mirror hypothesis `mirror` (see
    /// [`RssTrackConfig::mirror`]).
    pub fn with_mirror(mut self, mirror: MirrorHypothesis) -> Self {
        self.mirror = Some(mirror);
        self
    }

    /// The same settings with the road prior `road`.
    pub fn with_road(mut self, road: Road) -> Self {
        self.road = Some(road);
        self
    }

    /// The road's local direction at `p` when the motion is aligned to a road
    /// ([`RssTrackConfig::align_to_road`] with a [`RssTrackConfig::road`]), else `None`
    /// (the axis-aligned model).
    pub fn road_direction(&self, p: &cv2x_rss_model::Position) -> Option<nalgebra::Vector2<f64>> {
        if !self.align_to_road {
            return None;
        }
        self.road.as_ref()?.direction(p)
    }

    /// Whether the motion model and the start are aligned to a road (a road is given
    /// and [`RssTrackConfig::align_to_road`] is on).
    pub fn road_aligned(&self) -> bool {
        self.align_to_road && self.road.is_some()
    }

    /// The number of states: 4 (`[x, vₓ, y, v_y]`), or 5 with the power offset b.
    pub fn state_dim(&self) -> usize {
        if self.power_offset.is_some() { 5 } else { 4 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_bad_settings_are_named() {
        RssTrackConfig::default().validate().unwrap();
        let bad = |c: RssTrackConfig, name: &str| match c.validate() {
            Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        };
        bad(RssTrackConfig { iterations: 0, ..Default::default() }, "iterations");
        bad(RssTrackConfig { huber_k: Some(-1.0), ..Default::default() }, "huber_k");
        bad(RssTrackConfig { min_readings: 0, ..Default::default() }, "min_readings");
        bad(RssTrackConfig { accel_sigma_mps2: [-1.0, 1.0], ..Default::default() }, "accel_sigma_x_mps2");
        bad(
            RssTrackConfig { initial: InitialSigma { position_m: 0.0, ..Default::default() }, ..Default::default() },
            "initial.position_m",
        );
        bad(
            RssTrackConfig { divergence: Some(Divergence { probability: 1.0, duration_s: 1.0 }), ..Default::default() },
            "divergence.probability",
        );
        bad(
            RssTrackConfig {
                fix_divergence: Some(Divergence { probability: 0.99, duration_s: 0.0 }),
                ..Default::default()
            },
            "fix_divergence.duration_s",
        );
        bad(RssTrackConfig::default().with_gamma_std_errors([(RsuId::from(1), -0.1)]), "gamma_std_error");
        let pf = |p: ParticleStart| RssTrackConfig { particle_start: Some(p), ..Default::default() };
        pf(ParticleStart::default()).validate().unwrap();
        bad(pf(ParticleStart { particles: 1, ..Default::default() }), "particle_start.particles");
        bad(pf(ParticleStart { resample_below: 1.0, ..Default::default() }), "particle_start.resample_below");
        bad(pf(ParticleStart { max_duration_s: 0.0, ..Default::default() }), "particle_start.max_duration_s");
        let mirror = |w: f64| {
            RssTrackConfig::default().with_mirror(MirrorHypothesis { spawn_weight: w, ..MirrorHypothesis::default() })
        };
        mirror(1e-3).validate().unwrap();
        bad(mirror(0.0), "mirror.spawn_weight");
        bad(mirror(0.5), "mirror.spawn_weight");
        bad(mirror(f64::NAN), "mirror.spawn_weight");
        assert!(RssTrackConfig::default().align_to_road && !RssTrackConfig::default().road_aligned());
        assert_eq!(RssTrackConfig::default().state_dim(), 5);
        assert_eq!(RssTrackConfig { power_offset: None, ..Default::default() }.state_dim(), 4);
    }

    #[test]
    fn the_road_direction_is_the_nearest_segments_unit_tangent() {
        use cv2x_rss_model::Position;
        // Along x: exactly (1, 0), which makes the aligned model the axis-aligned one.
        let straight = Road::straight(0.0, 500.0, 0.0, 14.0);
        let u = straight.direction(&Position::new(-40.0, 30.0)).unwrap();
        assert_eq!((u.x.to_bits(), u.y.to_bits()), (1.0f64.to_bits(), 0.0f64.to_bits()));
        // An L: east then north; a point nearer the second leg gets (0, 1).
        let l = Road {
            centre: vec![Position::new(0.0, 0.0), Position::new(100.0, 0.0), Position::new(100.0, 100.0)],
            half_width_m: 7.0,
            softness_m: 0.5,
        };
        let east = l.direction(&Position::new(50.0, 2.0)).unwrap();
        let north = l.direction(&Position::new(98.0, 60.0)).unwrap();
        assert!((east - nalgebra::Vector2::new(1.0, 0.0)).norm() < 1e-15, "{east}");
        assert!((north - nalgebra::Vector2::new(0.0, 1.0)).norm() < 1e-15, "{north}");
        // Beyond the end, the extended last segment.
        assert!((l.direction(&Position::new(100.0, 400.0)).unwrap() - north).norm() < 1e-15);
        // A road of coincident points has no direction: the axes are kept.
        let point = Road { centre: vec![Position::new(1.0, 1.0); 2], ..l.clone() };
        assert!(point.direction(&Position::new(0.0, 0.0)).is_none());
        let config = RssTrackConfig::default().with_road(point);
        assert!(config.road_aligned() && config.road_direction(&Position::new(0.0, 0.0)).is_none());
        let off = RssTrackConfig { align_to_road: false, ..RssTrackConfig::default().with_road(l) };
        assert!(!off.road_aligned() && off.road_direction(&Position::new(50.0, 2.0)).is_none());
    }
}
