//! The measurement harness of CV2X-LOCA-RSS (issue 14): the paper's eight Table III
//! cases (4 environments × 25/100 km/h, the presets' defaults: a 2000 m road, N = 3,
//! Δt = 0.1 s), CV2X-LOCA-tuned and this crate's tracker on the same snapshots, and the
//! posterior CRB that matches each tracker's information.
//!
//! ```sh
//! cargo run --release -p cv2x-rss-track --example vs_pcrb -- --runs 20
//! cargo run --release -p cv2x-rss-track --example vs_pcrb -- --runs 5 --cases elevated/25
//! cargo run --release -p cv2x-rss-track --example vs_pcrb -- --runs 100 --lane-change
//! cargo run --release -p cv2x-rss-track --example vs_pcrb -- --runs 100 --rotate-deg 30
//! ```
//!
//! `--rotate-deg D` adds a table for the road-known tracker in the whole scenario
//! rotated by D° about the origin (RSUs, truth, road; the readings are the same, as they
//! depend on distances only; same seeds): with the motion aligned to the road
//! (`RssTrackConfig::align_to_road`, the default) and with the axes fixed to x/y (the
//! old model), beside the unrotated road-known run (which is the same with the
//! alignment on or off: the simulator's road runs along x) and the no-road run, each
//! with its time per step. The matching PCRB of each is computed in its own frame.
//!
//! `--variants I,J,…` runs only those variants of the ablation (by their index in
//! `variants`, counted from 0 in the ablation table's order) besides the road-known and
//! the no-road defaults (0 and 1): the tables then show the rows that ran. The last two
//! variants (`FIX_TEST`, 18 and 19) are the test against the snapshot fix
//! (`RssTrackConfig::fix_divergence`), road known and not, with their own table.
//!
//! `--lane-change` drives Fig. 7's trajectory instead of the straight one: from lane 0 to
//! lane 1 between x = 400 and 580 m (`Trajectory::right_to_left`), the same cases and
//! seeds (of the case name with `/lane-change` appended). `--offset-spread-db S` draws
//! each vehicle's power offset in ±S dB (the scenario's `vehicles.power_offset_spread_db`;
//! seeds of the case name with `/offset-S`): the tracker estimates it as a state and the
//! matching PCRB carries it as a nuisance. `--decorrelation-m D` switches the presets'
//! correlated shadowing on (Gudmundson, decorrelation distance D; seeds of the case name
//! with `/decorrelation-D`). Every filtering bound is then computed for that noise, with
//! each heard link's shadowing as a Gauss–Markov state
//! (`cv2x_rss_model::bounds::track_posterior_crb_shadowed` for PCRB₀,
//! `cv2x_rss_track::bound::matching_shadowed_pcrb` for the matching bounds), along the
//! same true drive, with the same heard sets, as the i.i.d. bounds; every ratio column
//! uses it, and the main table keeps the i.i.d. bounds beside it for scale. The
//! shadowing's σ_s is the environment's `sigma_db`; the white part of a reading is the
//! receiver noise `receiver_noise_db`, its variance halved when both logs kept the
//! reading (the snapshot holds their mean) and whole when only one did (read from the
//! two logs). The smoothing table keeps the i.i.d. smoothing bound (no correlated
//! smoothing bound is built).
//!
//! Per case it prints, pooled over every instant of every run (as the reproduction
//! does): the RMSE of CV2X-LOCA-tuned and its ratio to the reproduction's PCRB (4
//! states, locatable epochs only, prior ±3 m / ±15 m/s / ±1 m/s — the bound of
//! `cargo xtask reproduce-tables`); the RMSE of CV2X-LOCA-RSS, the PCRB matching its
//! information (`cv2x_rss_track::bound::matching_pcrb`: same DWNA model, same prior,
//! every epoch with a reading, the power offset as a state; along the true trajectory,
//! with the **true** per-RSU γᵢ and σ), their ratio, the 95th percentile of the error,
//! the largest error after the first 2 s of any run, the share of steps whose
//! run-averaged position NEES lies in the two-sided 95 % χ² band, and the time per
//! step. Then the ablation: each switch of the tracker off, RMSE and ratio to that
//! variant's own matching bound (the particle-filter start,
//! `RssTrackConfig::particle_start`, in place of the Gaussian-sum start; and the last
//! four rows: the mirror hypothesis, `RssTrackConfig::mirror`, without and with the road,
//! reporting the mixture's mean and the heavier component, `MirrorHypothesis::estimate`).
//! Then the mirror hypothesis (both estimates) against the default, without and with the road: RMSE,
//! ratio, p95, the largest error after 2 s, the runs with an error above 10 m after 2 s
//! and the time per step. Then the two
//! starts side by side (road known): RMSE, ratio, p95, the largest error after 2 s, the
//! runs with an error above 10 m after 2 s, the NEES band, the time per step, per start
//! step (while the particle filter runs) and per later step, and the particle filter's
//! steps per run. Then the power-offset experiment: every reading of the
//! vehicle shifted by `--obu-offset-db` (default 4 dB), with and without the offset
//! state. And the smoother (`RssTracker::with_history`, what `localize --smooth` runs)
//! of the first two variants against the smoothing bound
//! (`cv2x_rss_track::bound::matching_smoothing_pcrb`).
//!
//! The tracker gets the C-RSU γ̂ᵢ and their standard errors from the same stage-3 run
//! as CV2X-LOCA-tuned (`Localizer::prepare`), and — except in the ablation row that says
//! so, which is what the facade runs — the simulated road as its road prior (the whole
//! 14 m of both directions' lanes). Seeds: SplitMix64 of FNV-1a(case) + run.
//!
//! The NEES band is that of the mean of R runs' 2-degree-of-freedom NEES,
//! [χ²₂R(0.025)/R, χ²₂R(0.975)/R]; a value below it means a conservative filter.

mod common;
use common::{CalibratedRun, key};

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use cv2x_rss_model::bounds::{GaussMarkovShadowing, track_posterior_crb, track_posterior_crb_shadowed};
use cv2x_rss_model::{Epoch, EstimateFlags, Position, RsuId, Tracker, VehicleId};
use cv2x_rss_track::bound::{matching_pcrb, matching_shadowed_pcrb, matching_smoothing_pcrb};
use cv2x_rss_track::{Divergence, MirrorEstimate, MirrorHypothesis, ParticleStart, Road, RssTrackConfig, RssTracker};
use cv2x_scenario::Scenario;
use nalgebra::{Matrix4, Vector4};

type AnyError = Box<dyn std::error::Error>;

/// One tracker variant of the ablation.
struct Variant {
    name: &'static str,
    config: RssTrackConfig,
    /// Use the C-RSU standard errors of γ̂ᵢ.
    gamma_se: bool,
}

fn variants(road: &Road) -> Vec<Variant> {
    let d = || RssTrackConfig::default().with_road(road.clone());
    let heavier = MirrorHypothesis { estimate: MirrorEstimate::HeavierComponent, ..MirrorHypothesis::default() };
    vec![
        Variant { name: "CV2X-LOCA-RSS (all parts, road known)", config: d(), gamma_se: true },
        Variant { name: "no road prior (the facade's default)", config: RssTrackConfig::default(), gamma_se: true },
        Variant { name: "no Gaussian-sum start", config: RssTrackConfig { start_bank: None, ..d() }, gamma_se: true },
        Variant { name: "EKF: 1 iteration", config: RssTrackConfig { iterations: 1, ..d() }, gamma_se: true },
        Variant {
            name: "Gaussian likelihood (no Huber)",
            config: RssTrackConfig { huber_k: None, ..d() },
            gamma_se: true,
        },
        Variant { name: "no power-offset state", config: RssTrackConfig { power_offset: None, ..d() }, gamma_se: true },
        Variant { name: "no se(γ̂) propagation", config: d(), gamma_se: false },
        Variant {
            name: "updates only with ≥ 3 readings",
            config: RssTrackConfig { min_readings: 3, ..d() },
            gamma_se: true,
        },
        Variant { name: "no divergence restart", config: RssTrackConfig { divergence: None, ..d() }, gamma_se: true },
        Variant {
            name: "particle-filter start (instead of the Gaussian sum)",
            config: d().with_particle_start(ParticleStart::default()),
            gamma_se: true,
        },
        Variant {
            name: "no road prior, mirror hypothesis",
            config: RssTrackConfig::default().with_mirror(MirrorHypothesis::default()),
            gamma_se: true,
        },
        Variant {
            name: "road known, mirror hypothesis",
            config: d().with_mirror(MirrorHypothesis::default()),
            gamma_se: true,
        },
        Variant {
            name: "no road prior, mirror hypothesis (heavier component)",
            config: RssTrackConfig::default().with_mirror(heavier),
            gamma_se: true,
        },
        Variant {
            name: "road known, mirror hypothesis (heavier component)",
            config: d().with_mirror(heavier),
            gamma_se: true,
        },
        Variant {
            name: "road known, velocity kept across gaps",
            config: RssTrackConfig { keep_velocity_across_gaps: true, ..d() },
            gamma_se: true,
        },
        Variant {
            name: "no road prior, velocity kept across gaps",
            config: RssTrackConfig { keep_velocity_across_gaps: true, ..RssTrackConfig::default() },
            gamma_se: true,
        },
        Variant {
            name: "road known, no gap restart",
            config: RssTrackConfig { restart_gap_s: NEVER_S, ..d() },
            gamma_se: true,
        },
        Variant {
            name: "no road prior, no gap restart",
            config: RssTrackConfig { restart_gap_s: NEVER_S, ..RssTrackConfig::default() },
            gamma_se: true,
        },
        Variant {
            name: "road known, fix test",
            config: RssTrackConfig { fix_divergence: Some(Divergence::default()), ..d() },
            gamma_se: true,
        },
        Variant {
            name: "no road prior, fix test",
            config: RssTrackConfig { fix_divergence: Some(Divergence::default()), ..RssTrackConfig::default() },
            gamma_se: true,
        },
    ]
}

/// The indices in [`variants`] of the road-known and no-road trackers with the test
/// against the snapshot fix (`RssTrackConfig::fix_divergence`).
const FIX_TEST: [usize; 2] = [18, 19];

/// A restart time no drive reaches (a diagnosis of the gap restart: the track predicts
/// across every gap and updates from the prediction).
const NEVER_S: f64 = 1e9;

/// The indices in [`variants`] of the road-known and no-road trackers that never
/// restart after a gap.
const NO_GAP_RESTART: [usize; 2] = [16, 17];

/// The indices in [`variants`] of the road-known and no-road trackers that keep the
/// velocity across a gap (`RssTrackConfig::keep_velocity_across_gaps`), beside the
/// defaults 0 and 1.
const KEEP_VELOCITY: [usize; 2] = [14, 15];

/// The indices in [`variants`] of the no-road and road-known trackers with the mirror
/// hypothesis.
const MIRROR: [usize; 2] = [10, 11];

/// The same with the heavier component reported while a pair lives
/// (`MirrorEstimate::HeavierComponent`).
const HEAVIER: [usize; 2] = [12, 13];

/// The index of the particle-filter start in [`variants`].
const PARTICLE: usize = 9;

/// Error statistics of one method over a case.
#[derive(Default)]
struct Acc {
    sq: f64,
    bound_mse: f64,
    /// The i.i.d. bound's MSE, summed like `bound_mse` (the same as it without
    /// `--decorrelation-m`).
    iid_mse: f64,
    n: u64,
    errors: Vec<f64>,
    max_after_2s: f64,
    /// Σ NEES and count per instant index.
    nees: BTreeMap<i64, (f64, u32)>,
    time: Duration,
    steps: u64,
    restarts: u64,
    /// Runs whose error exceeds 10 m after the first 2 s.
    excursions: u32,
    /// Time and count of the steps the particle-filter start ran.
    particle_time: Duration,
    particle_steps: u64,
    /// Time and count of the other steps.
    other_time: Duration,
    other_steps: u64,
}

impl Acc {
    fn push(&mut self, err: f64, (bound_mse, iid_mse): (f64, f64), after_2s: bool) {
        self.sq += err * err;
        self.bound_mse += bound_mse;
        self.iid_mse += iid_mse;
        self.n += 1;
        self.errors.push(err);
        if after_2s {
            self.max_after_2s = self.max_after_2s.max(err);
        }
    }
    fn rmse(&self) -> f64 {
        (self.sq / self.n.max(1) as f64).sqrt()
    }
    fn bound_rmse(&self) -> f64 {
        (self.bound_mse / self.n.max(1) as f64).sqrt()
    }
    fn iid_rmse(&self) -> f64 {
        (self.iid_mse / self.n.max(1) as f64).sqrt()
    }
    fn p95(&mut self) -> f64 {
        self.errors.sort_by(f64::total_cmp);
        let i = ((self.errors.len() as f64) * 0.95).ceil() as usize;
        self.errors.get(i.saturating_sub(1)).copied().unwrap_or(f64::NAN)
    }
    /// The share of instants (seen by every run) whose run-averaged NEES lies in the
    /// two-sided 95 % band of χ²(2R)/R.
    fn nees_in_band(&self, runs: u32) -> Result<f64, AnyError> {
        let lo = cv2x_ukf_track::chi2::chi2_quantile(0.025, 2 * runs as usize)? / f64::from(runs);
        let hi = cv2x_ukf_track::chi2::chi2_quantile(0.975, 2 * runs as usize)? / f64::from(runs);
        let full: Vec<f64> = self.nees.values().filter(|(_, c)| *c == runs).map(|(s, c)| s / f64::from(*c)).collect();
        Ok(full.iter().filter(|&&v| (lo..=hi).contains(&v)).count() as f64 / full.len().max(1) as f64)
    }
    fn micros_per_step(&self) -> f64 {
        self.time.as_secs_f64() * 1e6 / self.steps.max(1) as f64
    }
    fn mean_nees(&self) -> f64 {
        let (s, c) = self.nees.values().fold((0.0, 0u64), |(s, c), (a, b)| (s + a, c + u64::from(*b)));
        s / c.max(1) as f64
    }
}

/// With `--decorrelation-m`: the true epochs with each observation's σ set to its white
/// part (the bound's convention), and the shadowing.
type Shadowed<'a> = Option<(&'a [Epoch], GaussMarkovShadowing)>;

/// The bound's MSE per epoch: the shadowed matching bound with `shadowed`, else the
/// i.i.d. one, and the i.i.d. one (`None` before the start).
fn bounds_of(
    config: &RssTrackConfig,
    true_epochs: &[Epoch],
    truth: &[Position],
    shadowed: Shadowed<'_>,
) -> Result<Vec<Option<(f64, f64)>>, AnyError> {
    let iid = matching_pcrb(true_epochs, truth, config)?;
    let bound = match shadowed {
        Some((white, shadowing)) => matching_shadowed_pcrb(white, truth, config, shadowing)?,
        None => iid.clone(),
    };
    Ok(bound.iter().zip(&iid).map(|(b, i)| b.zip(*i).map(|(b, i)| (b.mse_m2(), i.mse_m2()))).collect())
}

/// Runs one variant over one vehicle's epochs: pushes errors, bound and NEES, and
/// returns the run's worst error after the first 2 s with its time from the start.
#[allow(clippy::too_many_arguments)]
fn run_variant(
    config: &RssTrackConfig,
    epochs: &[Epoch],
    true_epochs: &[Epoch],
    truth: &[Position],
    shadowed: Shadowed<'_>,
    t0: f64,
    acc: &mut Acc,
    nees: bool,
) -> Result<(f64, f64), AnyError> {
    let mut worst = (0.0_f64, f64::NAN);
    let bound = bounds_of(config, true_epochs, truth, shadowed)?;
    let mut tracker = RssTracker::new(config.clone())?;
    let started = Instant::now();
    let mut outs = Vec::with_capacity(epochs.len());
    for e in epochs {
        let before = tracker.stats().particle_steps;
        let t = Instant::now();
        outs.push(tracker.step(e));
        let spent = t.elapsed();
        if tracker.stats().particle_steps > before {
            acc.particle_time += spent;
            acc.particle_steps += 1;
        } else {
            acc.other_time += spent;
            acc.other_steps += 1;
        }
    }
    acc.time += started.elapsed();
    acc.steps += epochs.len() as u64;
    acc.restarts += tracker.stats().starts.saturating_sub(1);
    for ((out, b), (p, e)) in outs.iter().zip(&bound).zip(truth.iter().zip(epochs)) {
        let (Ok(est), Some(b)) = (out, b) else { continue };
        let err_v = est.position - p;
        acc.push(err_v.norm(), *b, e.time_s - t0 >= 2.0);
        if e.time_s - t0 >= 2.0 && err_v.norm() > worst.0 {
            worst = (err_v.norm(), e.time_s - t0);
        }
        if nees {
            push_nees(acc, est, &err_v, e.time_s - t0);
        }
    }
    if worst.0 > 10.0 {
        acc.excursions += 1;
    }
    Ok(worst)
}

/// Pushes the NEES of one estimate (not of a start, whose prior is not the truth's).
fn push_nees(acc: &mut Acc, est: &cv2x_rss_model::Estimate, err_v: &nalgebra::Vector2<f64>, since_s: f64) {
    if let Some(c) = est.covariance
        && let Some(ci) = c.try_inverse()
        && !est.flags.contains(EstimateFlags::INITIALISED)
    {
        let v = (err_v.transpose() * ci * err_v)[(0, 0)];
        let slot = acc.nees.entry(key(since_s)).or_default();
        slot.0 += v;
        slot.1 += 1;
    }
}

/// Runs the fixed-interval smoother of one variant over one vehicle's epochs: pushes
/// the smoothed errors against the smoothing bound.
fn run_smoothed(
    config: &RssTrackConfig,
    epochs: &[Epoch],
    true_epochs: &[Epoch],
    truth: &[Position],
    t0: f64,
    acc: &mut Acc,
) -> Result<(), AnyError> {
    let bound = matching_smoothing_pcrb(true_epochs, truth, config)?;
    let by_time: BTreeMap<i64, (f64, Position)> =
        bound.iter().zip(truth).filter_map(|(b, p)| b.map(|b| (key(b.time_s), (b.mse_m2(), *p)))).collect();
    let mut tracker = RssTracker::with_history(config.clone())?;
    for e in epochs {
        let _ = tracker.step(e);
    }
    for s in tracker.smoothed().unwrap_or_default() {
        if let Some(&(b, p)) = by_time.get(&key(s.time_s)) {
            acc.push((s.position - p).norm(), (b, b), s.time_s - t0 >= 2.0);
        }
    }
    Ok(())
}

/// Which log kept each reading of a run: the vehicle log by (vehicle, instant, RSU),
/// the RSU log by (vehicle, RSU, instant on the vehicle's clock).
struct KeptLogs {
    vehicle: BTreeSet<(VehicleId, i64, RsuId)>,
    rsu: BTreeSet<(VehicleId, RsuId, i64)>,
}

impl KeptLogs {
    fn of(sim: &cv2x_scenario::Simulation) -> Self {
        let offset: BTreeMap<RsuId, f64> = sim.rsu_truth.iter().map(|t| (t.rsu, t.clock_offset_s)).collect();
        KeptLogs {
            vehicle: sim.vehicle_log.iter().map(|r| (r.vehicle, key(r.time_s), r.rsu)).collect(),
            rsu: sim
                .rsu_log
                .iter()
                .map(|r| (r.vehicle, r.rsu, key(r.time_s - offset.get(&r.rsu).copied().unwrap_or(0.0))))
                .collect(),
        }
    }

    /// Whether both logs kept the reading of `rsu` by `vehicle` at `time_s`. The RSU
    /// log's time is rounded to 1 ms on the RSU's clock, so its instant is matched within
    /// ±1 ms (instants are 100 ms apart).
    fn both(&self, vehicle: VehicleId, time_s: f64, rsu: RsuId) -> bool {
        let k = key(time_s);
        self.vehicle.contains(&(vehicle, k, rsu)) && (k - 1..=k + 1).any(|j| self.rsu.contains(&(vehicle, rsu, j)))
    }
}

struct CaseResult {
    case: String,
    tuned: Acc,
    variants: Vec<Acc>,
    /// With `--rotate-deg`: the road-known tracker in the rotated world, aligned to the
    /// road and with the axes fixed.
    rotated: Option<[Acc; 2]>,
    /// The smoother of variants 0 (road known) and 1 (no road prior).
    smoothed: [Acc; 2],
    offset_on: Acc,
    offset_off: Acc,
}

/// What a run of the harness drives.
#[derive(Debug, Clone, Copy, Default)]
struct Drive {
    lane_change: bool,
    offset_spread_db: f64,
    /// Gudmundson's decorrelation distance of the shadowing (m), `None`: i.i.d.
    decorrelation_m: Option<f64>,
    /// Rotate the world by this many degrees for the extra road-known runs.
    rotate_deg: Option<f64>,
    /// A gap in every vehicle's readings: its start after the drive's start and its
    /// length (s); the snapshots inside are dropped (same seeds as without).
    gap_s: Option<(f64, f64)>,
}

/// `p` rotated by `theta` about the origin.
fn rotated(p: Position, theta: f64) -> Position {
    let (s, c) = theta.sin_cos();
    Position::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// The epochs with every RSU rotated by `theta` (the readings unchanged: they depend on
/// distances only).
fn rotated_epochs(epochs: &[Epoch], theta: f64) -> Vec<Epoch> {
    epochs
        .iter()
        .map(|e| {
            let mut e = e.clone();
            for o in &mut e.observations {
                o.rsu_position = rotated(o.rsu_position, theta);
            }
            e
        })
        .collect()
}

fn run_case(
    env: &str,
    speed: f64,
    runs: u32,
    obu_offset_db: f64,
    drive: Drive,
    selected: Option<&BTreeSet<usize>>,
) -> Result<CaseResult, AnyError> {
    let Drive { lane_change, offset_spread_db, decorrelation_m, rotate_deg, gap_s } = drive;
    let mut case = if lane_change { format!("{env}/{speed}/lane-change") } else { format!("{env}/{speed}") };
    if offset_spread_db > 0.0 {
        case.push_str(&format!("/offset-{offset_spread_db}"));
    }
    if let Some(d) = decorrelation_m {
        case.push_str(&format!("/decorrelation-{d}"));
    }
    let mut scenario = Scenario::preset(env)?.with_speed_kmh(speed)?;
    scenario.vehicles.power_offset_spread_db = offset_spread_db;
    scenario.environment.decorrelation_m = decorrelation_m;
    scenario.validate()?;
    let scenario =
        if lane_change { scenario.with_trajectory(cv2x_scenario::Trajectory::right_to_left(speed))? } else { scenario };
    let r = &scenario.road;
    let road = Road::straight(0.0, r.length_m, 0.0, f64::from(r.lanes) * r.lane_width_m);
    let vs = variants(&road);
    let mut tuned = Acc::default();
    let mut accs: Vec<Acc> = vs.iter().map(|_| Acc::default()).collect();
    let (mut offset_on, mut offset_off) = (Acc::default(), Acc::default());
    let mut smoothed = [Acc::default(), Acc::default()];
    let mut rotated_accs = rotate_deg.map(|_| [Acc::default(), Acc::default()]);
    let xtask_prior = Matrix4::from_diagonal(&Vector4::new(1.0 / 9.0, 1.0 / 225.0, 1.0 / 9.0, 1.0));
    let env = &scenario.environment;
    let shadowing = decorrelation_m.map(|d| GaussMarkovShadowing::new(env.sigma_db, d)).transpose()?;
    let receiver_noise_db = env.receiver_noise_db;
    if shadowing.is_some() && receiver_noise_db <= 0.0 {
        return Err("--decorrelation-m needs a receiver noise > 0 (the readings' white part)".into());
    }
    for r in 0..runs {
        let calibrated = CalibratedRun::new(&scenario, &case, r)?;
        let CalibratedRun { sim, tuned: prepared, truth_by_time, deployment, std_errors: se } = &calibrated;
        let t0 = sim.truth.first().map_or(0.0, |t| t.time_s);
        // The same snapshots, resolved three ways (four with correlated shadowing: the
        // true models with each reading's white σ, for the shadowed bounds).
        let kept = KeptLogs::of(sim);
        let mut epochs = Vec::new();
        let mut true_epochs = Vec::new();
        let mut white_epochs = Vec::new();
        let mut truth = Vec::new();
        for s in &sim.snapshots {
            if gap_s.is_some_and(|(start, len)| (start..start + len).contains(&(s.time_s - t0))) {
                continue;
            }
            let Some(&p) = truth_by_time.get(&key(s.time_s)) else { continue };
            epochs.push(deployment.resolve(s)?);
            let true_epoch = sim.true_deployment.resolve(s)?;
            if shadowing.is_some() {
                let mut white = true_epoch.clone();
                for o in &mut white.observations {
                    // Both logs kept it: the snapshot holds the mean of two readings.
                    let logs = if kept.both(s.vehicle, s.time_s, o.rsu) { 2.0 } else { 1.0 };
                    o.path_loss = o.path_loss.with_sigma_db(receiver_noise_db / f64::sqrt(logs))?;
                }
                white_epochs.push(white);
            }
            true_epochs.push(true_epoch);
            truth.push(p);
        }
        let shadowed: Shadowed<'_> = shadowing.map(|s| (white_epochs.as_slice(), s));

        // CV2X-LOCA-tuned against the reproduction's bound.
        let xtask_bound = track_posterior_crb(&true_epochs, &truth, &xtask_prior, [0.5, 1.0])?;
        let xtask_shadowed = match shadowed {
            Some((white, s)) => track_posterior_crb_shadowed(white, &truth, &xtask_prior, [0.5, 1.0], s)?,
            None => xtask_bound.clone(),
        };
        let bound_by_time: BTreeMap<i64, (f64, f64)> = true_epochs
            .iter()
            .zip(xtask_shadowed.iter().zip(&xtask_bound))
            .map(|(e, (b, i))| (key(e.time_s), (b.position_mse_m2(), i.position_mse_m2())))
            .collect();
        for p in &prepared.localize(&sim.snapshots)?.points {
            let k = key(p.estimate.time_s);
            if let (Some(t), Some(b)) = (truth_by_time.get(&k), bound_by_time.get(&k)) {
                tuned.push((p.estimate.position - t).norm(), *b, p.estimate.time_s - t0 >= 2.0);
            }
        }

        for (i, (v, acc)) in vs.iter().zip(accs.iter_mut()).enumerate() {
            if i > 1 && selected.is_some_and(|s| !s.contains(&i)) {
                continue;
            }
            let mut config = v.config.clone();
            if v.gamma_se {
                config = config.with_gamma_std_errors(se.clone());
            }
            let main = i == 0 || i == PARTICLE;
            let mirror = i == 1 || MIRROR.contains(&i) || HEAVIER.contains(&i);
            let (worst, at_s) = run_variant(&config, &epochs, &true_epochs, &truth, shadowed, t0, acc, main || mirror)?;
            if (main || HEAVIER.contains(&i) || FIX_TEST.contains(&i)) && worst > 10.0 {
                // Every excursion of the main variant, of the particle start and of the
                // mirror hypothesis's heavier-component variants is named, to be looked at.
                let start = match i {
                    0 => "Gaussian-sum start",
                    PARTICLE => "particle start",
                    _ => v.name,
                };
                eprintln!("{case} run {r} ({start}): error {worst:.1} m at {at_s:.1} s after the start");
            }
            if let Some(slot) = smoothed.get_mut(i) {
                run_smoothed(&config, &epochs, &true_epochs, &truth, t0, slot)?;
            }
        }

        // The road-known tracker in the rotated world, aligned to the road and not.
        if let (Some(deg), Some(accs)) = (rotate_deg, &mut rotated_accs) {
            let theta = deg.to_radians();
            let (e, te) = (rotated_epochs(&epochs, theta), rotated_epochs(&true_epochs, theta));
            let we = rotated_epochs(&white_epochs, theta);
            let turned_shadowed: Shadowed<'_> = shadowing.map(|s| (we.as_slice(), s));
            let p: Vec<Position> = truth.iter().map(|&q| rotated(q, theta)).collect();
            let turned = Road { centre: road.centre.iter().map(|&q| rotated(q, theta)).collect(), ..road.clone() };
            let on = RssTrackConfig::default().with_road(turned).with_gamma_std_errors(se.clone());
            let off = RssTrackConfig { align_to_road: false, ..on.clone() };
            for (config, acc) in [on, off].iter().zip(accs.iter_mut()) {
                run_variant(config, &e, &te, &p, turned_shadowed, t0, acc, false)?;
            }
        }

        // The power-offset experiment: the vehicle's readings all `obu_offset_db` higher.
        let shifted: Vec<Epoch> = epochs
            .iter()
            .map(|e| {
                let mut e = e.clone();
                for o in &mut e.observations {
                    o.rssi_dbm += obu_offset_db;
                }
                e
            })
            .collect();
        let on = RssTrackConfig::default().with_road(road.clone()).with_gamma_std_errors(se.clone());
        let off = RssTrackConfig { power_offset: None, ..on.clone() };
        run_variant(&on, &shifted, &true_epochs, &truth, shadowed, t0, &mut offset_on, false)?;
        run_variant(&off, &shifted, &true_epochs, &truth, shadowed, t0, &mut offset_off, false)?;
    }
    Ok(CaseResult { case, tuned, variants: accs, rotated: rotated_accs, smoothed, offset_on, offset_off })
}

/// Prints one table row per case and named variant (`rows`: index in [`variants`] and
/// name): the case, the name, the RMSE, its ratio to the matching PCRB, the p95, the
/// largest error after 2 s and the runs above 10 m after 2 s, then the cells of
/// `extra`. Variants that did not run (`--variants`) are left out.
fn print_variant_rows(results: &mut [CaseResult], rows: &[(usize, &str)], extra: impl Fn(&Acc) -> String) {
    for r in results.iter_mut() {
        for &(i, name) in rows {
            let a = &mut r.variants[i];
            if a.n == 0 {
                continue; // not selected (`--variants`)
            }
            let p95 = a.p95();
            println!(
                "| {} | {name} | {:.2} | {:.2} | {p95:.2} | {:.2} | {} | {} |",
                r.case,
                a.rmse(),
                a.rmse() / a.bound_rmse(),
                a.max_after_2s,
                a.excursions,
                extra(a),
            );
        }
    }
}

fn main() -> Result<(), AnyError> {
    let mut runs = 20u32;
    let mut only: Option<String> = None;
    let mut selected: Option<BTreeSet<usize>> = None;
    let mut obu_offset_db = 4.0;
    let mut drive = Drive::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().ok_or("--runs needs a value")?.parse()?,
            "--cases" => only = Some(args.next().ok_or("--cases needs a value")?),
            "--variants" => {
                let list = args.next().ok_or("--variants needs a list of indices")?;
                let count = variants(&Road::straight(0.0, 1.0, 0.0, 1.0)).len();
                let mut set = BTreeSet::new();
                for v in list.split(',') {
                    let i: usize = v.trim().parse().map_err(|e| format!("--variants: `{v}`: {e}"))?;
                    if i >= count {
                        return Err(format!("--variants: {i} is not a variant (0 to {})", count - 1).into());
                    }
                    set.insert(i);
                }
                selected = Some(set);
            }
            "--obu-offset-db" => obu_offset_db = args.next().ok_or("--obu-offset-db needs a value")?.parse()?,
            "--lane-change" => drive.lane_change = true,
            "--offset-spread-db" => {
                drive.offset_spread_db = args.next().ok_or("--offset-spread-db needs a value")?.parse()?;
            }
            "--decorrelation-m" => {
                drive.decorrelation_m = Some(args.next().ok_or("--decorrelation-m needs a value")?.parse()?);
            }
            "--gap-s" => {
                let v = args.next().ok_or("--gap-s needs START,LENGTH (s)")?;
                let (a, b) = v.split_once(',').ok_or("--gap-s needs START,LENGTH (s)")?;
                let (start, len): (f64, f64) = (a.parse()?, b.parse()?);
                if !(start.is_finite() && len.is_finite() && start >= 0.0 && len > 0.0) {
                    return Err("--gap-s needs START ≥ 0 and LENGTH > 0".into());
                }
                drive.gap_s = Some((start, len));
            }
            "--rotate-deg" => {
                let deg: f64 = args.next().ok_or("--rotate-deg needs a value")?.parse()?;
                if !deg.is_finite() {
                    return Err("--rotate-deg must be finite".into());
                }
                drive.rotate_deg = Some(deg);
            }
            other => {
                return Err(format!(
                    "unknown argument `{other}` (--runs N, --cases env/speed[,…], --obu-offset-db X, --lane-change, --offset-spread-db S, --decorrelation-m D, --rotate-deg D, --gap-s START,LENGTH, --variants I,J,…)"
                )
                .into());
            }
        }
    }
    if runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    let envs = ["elevated", "urban_forest", "skyscrapers", "tunnel"];
    let mut results = Vec::new();
    for env in envs {
        for speed in [25.0, 100.0] {
            let name = format!("{env}/{speed}");
            if only.as_ref().is_some_and(|o| !o.split(',').any(|c| c == name)) {
                continue;
            }
            let started = Instant::now();
            results.push(run_case(env, speed, runs, obu_offset_db, drive, selected.as_ref())?);
            eprintln!("{name}: {runs} runs in {:.1} s", started.elapsed().as_secs_f64());
        }
    }

    let correlated = drive.decorrelation_m.is_some();
    println!("## CV2X-LOCA-RSS against the posterior CRB ({runs} runs per case)\n");
    if correlated {
        println!(
            "Correlated shadowing (d_c = {} m): PCRB₀ and the matching PCRB carry a Gauss–Markov shadow state per heard link; the i.i.d. bounds beside them for scale.\n",
            drive.decorrelation_m.unwrap_or(f64::NAN)
        );
        println!(
            "| case | tuned RMSE | PCRB₀ | tuned / PCRB₀ | i.i.d. PCRB₀ | RSS RMSE | matching PCRB | RSS / PCRB | i.i.d. matching PCRB | RSS / i.i.d. | p95 | max err after 2 s | mean NEES | NEES in band | restarts/run | µs/step |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    } else {
        println!(
            "| case | tuned RMSE | tuned / PCRB₀ | RSS RMSE | matching PCRB | RSS / PCRB | p95 | max err after 2 s | mean NEES | NEES in band | restarts/run | µs/step |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    }
    for r in &mut results {
        let band = r.variants[0].nees_in_band(runs)?;
        let t = &mut r.tuned;
        let (t_rmse, t_ratio) = (t.rmse(), t.rmse() / t.bound_rmse());
        let (t_bound, t_iid) = (t.bound_rmse(), t.iid_rmse());
        let v = &mut r.variants[0];
        if correlated {
            println!(
                "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} % | {:.2} | {:.1} |",
                r.case,
                t_rmse,
                t_bound,
                t_ratio,
                t_iid,
                v.rmse(),
                v.bound_rmse(),
                v.rmse() / v.bound_rmse(),
                v.iid_rmse(),
                v.rmse() / v.iid_rmse(),
                v.p95(),
                v.max_after_2s,
                v.mean_nees(),
                100.0 * band,
                v.restarts as f64 / f64::from(runs),
                v.time.as_secs_f64() * 1e6 / v.steps.max(1) as f64,
            );
            continue;
        }
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} % | {:.2} | {:.1} |",
            r.case,
            t_rmse,
            t_ratio,
            v.rmse(),
            v.bound_rmse(),
            v.rmse() / v.bound_rmse(),
            v.p95(),
            v.max_after_2s,
            v.mean_nees(),
            100.0 * band,
            v.restarts as f64 / f64::from(runs),
            v.time.as_secs_f64() * 1e6 / v.steps.max(1) as f64,
        );
    }
    println!("\nPCRB₀: the reproduction's bound (4 states, locatable epochs, prior ±3 m).");

    println!("\n## Ablation: RMSE in m (ratio to the variant's own matching PCRB)\n");
    print!("| variant |");
    for r in &results {
        print!(" {} |", r.case);
    }
    println!();
    println!("|---|{}", "---|".repeat(results.len()));
    for (i, v) in variants(&Road::straight(0.0, 1.0, 0.0, 1.0)).iter().enumerate() {
        if results.iter().all(|r| r.variants[i].n == 0) {
            continue; // not selected (`--variants`)
        }
        print!("| {} |", v.name);
        for r in &results {
            let a = &r.variants[i];
            print!(" {:.2} ({:.2}) |", a.rmse(), a.rmse() / a.bound_rmse());
        }
        println!();
    }

    println!("\n## The start: Gaussian-sum bank (the default) against the particle filter, road known\n");
    println!(
        "| case | start | RMSE | ratio | p95 | max err after 2 s | runs > 10 m after 2 s | NEES in band | µs/step | µs per start step | start steps/run | later µs/step |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &mut results {
        for (i, name) in [(0, "Gaussian sum"), (PARTICLE, "particle filter")] {
            let band = r.variants[i].nees_in_band(runs)?;
            let a = &mut r.variants[i];
            if a.n == 0 {
                continue; // not selected (`--variants`)
            }
            let start = if a.particle_steps > 0 {
                format!("{:.1}", a.particle_time.as_secs_f64() * 1e6 / a.particle_steps as f64)
            } else {
                "–".to_string()
            };
            println!(
                "| {} | {name} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {:.0} % | {:.1} | {start} | {:.1} | {:.1} |",
                r.case,
                a.rmse(),
                a.rmse() / a.bound_rmse(),
                a.p95(),
                a.max_after_2s,
                a.excursions,
                100.0 * band,
                a.time.as_secs_f64() * 1e6 / a.steps.max(1) as f64,
                a.particle_steps as f64 / f64::from(runs),
                a.other_time.as_secs_f64() * 1e6 / a.other_steps.max(1) as f64,
            );
        }
    }

    println!("\n## Restarting after a gap: cold, or keeping the velocity (`keep_velocity_across_gaps`)\n");
    match drive.gap_s {
        Some((start, len)) => {
            println!("Every run's readings dropped from {start} s to {} s after its start.\n", start + len)
        }
        None => println!("No gap in the readings (`--gap-s` adds one): the switch acts only on gap restarts.\n"),
    }
    println!("| case | tracker | RMSE | ratio | p95 | max err after 2 s | runs > 10 m after 2 s | restarts/run |");
    println!("|---|---|---|---|---|---|---|---|");
    let gap_rows = [
        (0, "road known, cold restart (default)"),
        (KEEP_VELOCITY[0], "road known, velocity kept"),
        (1, "no road prior, cold restart (default)"),
        (KEEP_VELOCITY[1], "no road prior, velocity kept"),
        (NO_GAP_RESTART[0], "road known, no gap restart"),
        (NO_GAP_RESTART[1], "no road prior, no gap restart"),
    ];
    print_variant_rows(&mut results, &gap_rows, |a| format!("{:.2}", a.restarts as f64 / f64::from(runs)));

    println!("\n## The mirror hypothesis (`RssTrackConfig::mirror`) against the default\n");
    println!(
        "| case | tracker | RMSE | ratio | p95 | max err after 2 s | runs > 10 m after 2 s | mean NEES | µs/step |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mirror_rows = [
        (1, "no road prior"),
        (MIRROR[0], "no road prior, mirror"),
        (HEAVIER[0], "no road prior, mirror (heavier component)"),
        (0, "road known"),
        (MIRROR[1], "road known, mirror"),
        (HEAVIER[1], "road known, mirror (heavier component)"),
    ];
    print_variant_rows(&mut results, &mirror_rows, |a| {
        // The main variant, the particle start, the no-road default and the mirror
        // variants collect the NEES (each NEES after the start step, mean over instants
        // and runs).
        let nees = if a.nees.is_empty() { "–".to_string() } else { format!("{:.2}", a.mean_nees()) };
        format!("{nees} | {:.1}", a.micros_per_step())
    });

    println!("\n## The test against the snapshot fix (`RssTrackConfig::fix_divergence`) against the default\n");
    println!(
        "| case | tracker | RMSE | ratio | p95 | max err after 2 s | runs > 10 m after 2 s | restarts/run | µs/step |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let fix_rows = [
        (0, "road known"),
        (FIX_TEST[0], "road known, fix test"),
        (1, "no road prior"),
        (FIX_TEST[1], "no road prior, fix test"),
    ];
    print_variant_rows(&mut results, &fix_rows, |a| {
        format!("{:.2} | {:.1}", a.restarts as f64 / f64::from(runs), a.micros_per_step())
    });

    println!("\n## Smoothing (fixed-interval RTS, `localize --smooth`) against the smoothing bound\n");
    if correlated {
        println!("(The smoothing bound is the i.i.d. one: no correlated smoothing bound is built.)\n");
    }
    println!(
        "| case | road known: smoothed RMSE | smoothing PCRB | ratio | causal RMSE | no road prior: smoothed RMSE | smoothing PCRB | ratio | causal RMSE |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in &results {
        print!("| {} |", r.case);
        for (s, c) in r.smoothed.iter().zip(&r.variants) {
            print!(" {:.2} | {:.2} | {:.2} | {:.2} |", s.rmse(), s.bound_rmse(), s.rmse() / s.bound_rmse(), c.rmse());
        }
        println!();
    }

    if let Some(deg) = drive.rotate_deg {
        println!("\n## Road-aligned motion: the road-known tracker in the world rotated by {deg}°\n");
        println!(
            "| case | variant | RMSE | RMSE − 0° RMSE | matching PCRB | ratio | p95 | max err after 2 s | runs > 10 m after 2 s | µs/step |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
        for r in &mut results {
            let case = r.case.clone();
            let Some([on, off]) = &mut r.rotated else { continue };
            let reference = r.variants[0].rmse();
            let (road_known, rest) = r.variants.split_at_mut(1);
            let rows: [(String, &mut Acc); 4] = [
                ("0°, road known (aligned = axes: the road runs along x)".to_string(), &mut road_known[0]),
                (format!("{deg}°, road known, aligned to the road"), on),
                (format!("{deg}°, road known, axes fixed to x/y (the old model)"), off),
                ("0°, no road prior".to_string(), &mut rest[0]),
            ];
            for (name, a) in rows {
                println!(
                    "| {case} | {name} | {:.4} | {:.1e} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {:.1} |",
                    a.rmse(),
                    a.rmse() - reference,
                    a.bound_rmse(),
                    a.rmse() / a.bound_rmse(),
                    a.p95(),
                    a.max_after_2s,
                    a.excursions,
                    a.time.as_secs_f64() * 1e6 / a.steps.max(1) as f64,
                );
            }
        }
    }

    println!("\n## Power offset: every reading {obu_offset_db:+} dB (an on-board unit off its nominal power)\n");
    println!("| case | with the offset state: RMSE (ratio) | p95 | without: RMSE (ratio) | p95 |");
    println!("|---|---|---|---|---|");
    for r in &mut results {
        let (on_rmse, on_ratio, on_p95) =
            (r.offset_on.rmse(), r.offset_on.rmse() / r.offset_on.bound_rmse(), r.offset_on.p95());
        let off = &mut r.offset_off;
        println!(
            "| {} | {:.2} ({:.2}) | {:.2} | {:.2} ({:.2}) | {:.2} |",
            r.case,
            on_rmse,
            on_ratio,
            on_p95,
            off.rmse(),
            off.rmse() / off.bound_rmse(),
            off.p95()
        );
    }
    Ok(())
}
