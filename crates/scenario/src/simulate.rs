//! The simulator: one run of a [`Scenario`] with a seed gives the two record streams of
//! §III-B (vehicle log G_j, RSU log G_i), the RSU↔RSU beacons, the ground truth, and the
//! snapshots (Eq. 3) the logs represent.
//!
//! # Signal model
//! For vehicle j at instant t_k and a heard RSU i at distance d (clamped to d0 = 1 m),
//! the link's mean power is Eq. 1 with the RSU's **true** exponent γᵢ,
//! `P̄ = P0 − 10 γᵢ log10(d / d0)`. The channel is reciprocal: the message RSU→vehicle
//! (logged by the vehicle, G_j) and vehicle→RSU (logged by the RSU, G_i) share the link's
//! shadowing m (σ dB; i.i.d. per instant, or Gudmundson-correlated along the path when
//! `environment.decorrelation_m` is set; each vehicle has its own realization), and each
//! receiver adds its own independent noise (`environment.receiver_noise_db`, 0.5 dB in
//! the presets):
//! `g_j = P̄ + m + n_j`, `g_i = P̄ + m + n_i`.
//! A beacon from anchor l heard by RSU i uses the receiver's γᵢ (the exponent C-RSU
//! estimates for RSU i, Eq. 20–21) with fresh shadowing per message (or one static
//! shadowing per RSU pair when correlated: RSUs do not move).
//!
//! # Rules that make the logs and the snapshots agree exactly
//! - Instants: `t_k = round3(start + v·headway + k·Δt)`, vehicle clock (the reference).
//!   The true position is evaluated at `t_k`; truth rows hold it rounded to 1 mm.
//! - Vehicle-log timestamps are `t_k` exactly; RSU-log timestamps are
//!   `round3(t_k + offset_i)` with RSU i's clock offset (fixed per run).
//! - RSSI values are rounded to 0.01 dB before anything else uses them; the snapshots
//!   use the rounded values.
//! - Packet loss removes a record independently in each log (probability
//!   `environment.packet_loss`).
//! - The snapshot of (vehicle, t_k) has one reading per RSU present in either log: the
//!   arithmetic mean `(g_j + g_i) / 2` (computed in that order, in f64) when both logs
//!   hold it, else the one value. Instants with no surviving record have no snapshot.
//! - Snapshot time = `t_k`; readings sorted by RSU id; snapshots sorted by (MAC, time).
//!
//! # Determinism
//! A run is a pure function of (scenario, seed). Random numbers come from ChaCha8
//! streams derived from the seed, one per purpose (exponents, clock offsets, beacons,
//! pair shadowing) and one per vehicle; every link-sample draws the same five numbers
//! whatever the packet-loss rate or correlation setting, so sweeps share random numbers.

use std::collections::BTreeMap;

use cv2x_rss_model::{Beacon, Deployment, LogDistance, Position, Reading, Rsu, Snapshot, VehicleId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::environment::GAMMA_RANGE;
use crate::error::{Error, Result};
use crate::faults::FaultTruth;
use crate::road::RsuIndex;
use crate::scenario::Scenario;
use crate::trajectory::Plan;

pub use cv2x_formats::{RsuRecord, RsuTruth, VehicleRecord};
pub use cv2x_rss_model::TruthPoint;

/// The result of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The scenario that was run (validated).
    pub scenario: Scenario,
    /// The seed.
    pub seed: u64,
    /// The RSUs, sorted by id.
    pub rsus: Vec<Rsu>,
    /// Per-RSU truth (same order as `rsus`).
    pub rsu_truth: Vec<RsuTruth>,
    /// The RSUs with each one's true γᵢ (an oracle deployment).
    pub true_deployment: Deployment,
    /// The RSUs with everyone at the environment's nominal γ̄: what estimators that do
    /// not correct γ are given.
    pub nominal_deployment: Deployment,
    /// The vehicles' MACs, in order.
    pub vehicles: Vec<VehicleId>,
    /// G_j, sorted by (MAC, time, RSU).
    pub vehicle_log: Vec<VehicleRecord>,
    /// G_i, sorted by (RSU, time, MAC).
    pub rsu_log: Vec<RsuRecord>,
    /// RSU↔RSU beacons, sorted by (receiver, time, sender).
    pub beacons: Vec<Beacon>,
    /// Ground truth at every instant, sorted by (MAC, time).
    pub truth: Vec<TruthPoint>,
    /// The snapshots the logs represent, sorted by (MAC, time).
    pub snapshots: Vec<Snapshot>,
    /// The injected faults ([`crate::faults`]); empty for a fault-free scenario.
    pub faults: Vec<FaultTruth>,
    /// Each vehicle's power offset b (dB, by index in `vehicles`), drawn from
    /// `vehicles.power_offset_spread_db`; all 0 by default. Hidden from the estimators.
    pub vehicle_power_offsets_db: Vec<f64>,
}

impl Simulation {
    /// The snapshots of one vehicle, time-ordered.
    pub fn snapshots_of(&self, vehicle: VehicleId) -> &[Snapshot] {
        let lo = self.snapshots.partition_point(|s| s.vehicle < vehicle);
        let hi = self.snapshots.partition_point(|s| s.vehicle <= vehicle);
        &self.snapshots[lo..hi]
    }

    /// The truth rows of one vehicle, time-ordered.
    pub fn truth_of(&self, vehicle: VehicleId) -> &[TruthPoint] {
        let lo = self.truth.partition_point(|s| s.vehicle < vehicle);
        let hi = self.truth.partition_point(|s| s.vehicle <= vehicle);
        &self.truth[lo..hi]
    }
}

// One way of rounding, owned by the formats (the files hold these precisions).
pub(crate) use cv2x_formats::decimal::{round_cdb, round_mm, round_ms};

// Stream numbers of the ChaCha8 generator; vehicles use VEHICLE_STREAM + index.
const GAMMA_STREAM: u64 = 1;
const CLOCK_STREAM: u64 = 2;
const BEACON_STREAM: u64 = 3;
const PAIR_SHADOW_STREAM: u64 = 4;
pub(crate) const CALIBRATION_STREAM: u64 = 5;
const VEHICLE_STREAM: u64 = 1 << 32;
/// Vehicle v's power offset is drawn from stream `VEHICLE_OFFSET_STREAM + v`, apart from
/// its link draws, so a scenario without offsets draws exactly what it drew before.
const VEHICLE_OFFSET_STREAM: u64 = 1 << 33;
/// Coin flips of forged beacons only, so a fault-free run draws exactly what it drew before.
const FAULT_STREAM: u64 = 6;

pub(crate) fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k);
    rng
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Shadowing state of one (vehicle, RSU) link for the correlated model.
#[derive(Debug, Clone, Copy)]
struct Link {
    seen: bool,
    shadow_db: f64,
    last: Position,
}

/// Runs `scenario` with `seed`.
///
/// # Errors
/// [`Error::Model`] with an invalid parameter for an invalid scenario, a road too short
/// for three RSUs, or more anchors than other RSUs, or should the path-loss parameters
/// be rejected by `rss-model`; [`Error::TooLarge`] for a run beyond
/// [`DEFAULT_MEMORY_BUDGET_BYTES`](crate::DEFAULT_MEMORY_BUDGET_BYTES) (4 GiB).
///
/// # Example
/// ```
/// let scenario = cv2x_scenario::Scenario::preset("tunnel")?.with_road_length_m(200.0)?;
/// let sim = cv2x_scenario::simulate(&scenario, 7)?;
/// assert!(sim.snapshots.iter().all(|s| s.readings.len() <= 3));
/// # Ok::<(), cv2x_scenario::Error>(())
/// ```
pub fn simulate(scenario: &Scenario, seed: u64) -> Result<Simulation> {
    simulate_with_budget(scenario, seed, crate::footprint::DEFAULT_MEMORY_BUDGET_BYTES)
}

/// [`simulate`] with another memory budget (bytes): a run whose
/// [`Footprint`](crate::Footprint) exceeds it is refused before anything is allocated.
///
/// # Errors
/// As [`simulate`]; [`Error::TooLarge`] beyond the budget.
pub fn simulate_with_budget(scenario: &Scenario, seed: u64, budget_bytes: u64) -> Result<Simulation> {
    crate::footprint::Footprint::of(scenario)?.check(budget_bytes)?;
    let rsus = checked_rsus(scenario)?;
    let faults = scenario.faults.truth(&rsus)?;
    let nominal = scenario.environment.nominal_model()?;
    let rsu_truth = draw_rsu_truth(scenario, seed, &rsus);
    let nominal_deployment = Deployment::new(rsus.iter().copied(), nominal)?;
    let mut true_deployment = nominal_deployment.clone();
    for t in &rsu_truth {
        true_deployment.set_path_loss(t.rsu, nominal.with_exponent(t.gamma)?)?;
    }

    let plan = scenario.trajectory.plan(&scenario.road, &rsus)?;
    let n_instants = (plan.duration_s / scenario.sampling.dt_s + 1e-9).floor() as usize + 1;
    let index = RsuIndex::new(&rsus);
    let drive = Drive {
        scenario,
        plan: &plan,
        rsus: &rsus,
        rsu_truth: &rsu_truth,
        index: &index,
        nominal: &nominal,
        ten_gamma: rsu_truth.iter().map(|t| 10.0 * t.gamma).collect(),
        n_instants,
    };
    let vehicles: Vec<VehicleId> = (0..scenario.vehicles.count).map(|v| VehicleId::simulated(v + 1)).collect();
    let spread = scenario.vehicles.power_offset_spread_db;
    let vehicle_power_offsets_db: Vec<f64> = (0..vehicles.len())
        .map(|v| {
            if spread > 0.0 {
                stream(seed, VEHICLE_OFFSET_STREAM + v as u64).random_range(-spread..=spread)
            } else {
                0.0
            }
        })
        .collect();
    let mut logs = Logs::with_capacity(vehicles.len() * n_instants);
    let mut last_time = scenario.sampling.start_time_s;
    for (v, &vehicle) in vehicles.iter().enumerate() {
        last_time = last_time.max(drive.vehicle(seed, v, vehicle, vehicle_power_offsets_db[v], &mut logs));
    }
    logs.rsu_log.sort_by_key(|r| (r.rsu, ms_key(r.time_s), r.vehicle));
    let beacons = if scenario.beacons.anchors > 0 {
        beacons(scenario, seed, &rsus, &index, &rsu_truth, &nominal, last_time)
    } else {
        Vec::new()
    };
    Ok(Simulation {
        scenario: scenario.clone(),
        seed,
        rsus,
        rsu_truth,
        true_deployment,
        nominal_deployment,
        vehicles,
        vehicle_log: logs.vehicle_log,
        rsu_log: logs.rsu_log,
        beacons,
        truth: logs.truth,
        snapshots: logs.snapshots,
        faults,
        vehicle_power_offsets_db,
    })
}

/// The scenario's RSUs, after checking that the scenario is valid and can be run.
fn checked_rsus(scenario: &Scenario) -> Result<Vec<Rsu>> {
    scenario.validate()?;
    let rsus = scenario.road.rsus();
    if rsus.len() < 3 {
        return Err(Error::invalid(
            "road.length_m",
            scenario.road.length_m,
            "the road is too short to hold three RSUs",
        ));
    }
    let anchors = scenario.beacons.anchors as usize;
    if anchors >= rsus.len() {
        return Err(Error::invalid("beacons.anchors", anchors as f64, "each RSU needs that many other RSUs to hear"));
    }
    Ok(rsus)
}

/// Per-RSU truth, drawn in id order from dedicated streams.
fn draw_rsu_truth(scenario: &Scenario, seed: u64, rsus: &[Rsu]) -> Vec<RsuTruth> {
    let env = &scenario.environment;
    let mut gamma_rng = stream(seed, GAMMA_STREAM);
    let mut clock_rng = stream(seed, CLOCK_STREAM);
    let max_offset_s = scenario.clocks.max_offset_ms * 1e-3;
    rsus.iter()
        .map(|r| {
            let gamma = (env.gamma + env.gamma_spread * normal(&mut gamma_rng)).clamp(GAMMA_RANGE.0, GAMMA_RANGE.1);
            let u: f64 = clock_rng.random();
            RsuTruth { rsu: r.id, gamma, clock_offset_s: (2.0 * u - 1.0) * max_offset_s }
        })
        .collect()
}

/// The records of every vehicle, as they are generated.
struct Logs {
    vehicle_log: Vec<VehicleRecord>,
    rsu_log: Vec<RsuRecord>,
    truth: Vec<TruthPoint>,
    snapshots: Vec<Snapshot>,
}

impl Logs {
    fn with_capacity(instants: usize) -> Self {
        Logs {
            vehicle_log: Vec::with_capacity(instants * 3),
            rsu_log: Vec::with_capacity(instants * 3),
            truth: Vec::with_capacity(instants),
            snapshots: Vec::with_capacity(instants),
        }
    }
}

/// What every vehicle's drive shares.
struct Drive<'a> {
    scenario: &'a Scenario,
    plan: &'a Plan,
    rsus: &'a [Rsu],
    rsu_truth: &'a [RsuTruth],
    index: &'a RsuIndex,
    nominal: &'a LogDistance,
    /// 10 γᵢ per RSU.
    ten_gamma: Vec<f64>,
    n_instants: usize,
}

impl Drive<'_> {
    /// Drives vehicle `v` (0-based) along the plan: its truth, its log rows and the RSU
    /// log's rows of it, its snapshots. Returns its last instant.
    fn vehicle(&self, seed: u64, v: usize, vehicle: VehicleId, offset_db: f64, logs: &mut Logs) -> f64 {
        let s = self.scenario;
        let mut rng = stream(seed, VEHICLE_STREAM + v as u64);
        let mut links = vec![Link { seen: false, shadow_db: 0.0, last: Position::origin() }; self.rsus.len()];
        let mut heard: Vec<(f64, usize)> = Vec::with_capacity(16);
        let mut ids: Vec<usize> = Vec::with_capacity(16);
        let t0 = s.sampling.start_time_s + v as f64 * s.vehicles.headway_s;
        let mut last_time = f64::NEG_INFINITY;
        for k in 0..self.n_instants {
            let t = round_ms(t0 + k as f64 * s.sampling.dt_s);
            last_time = last_time.max(t);
            let p = self.plan.position(t - t0);
            let p = Position::new(round_mm(p.x), round_mm(p.y));
            logs.truth.push(TruthPoint { vehicle, time_s: t, position: p });

            ids.clear();
            match self.plan.fixed_rsus {
                Some(tri) => ids.extend_from_slice(&tri),
                None => {
                    self.index.heard(p, s.hearing.nearest.map(|n| n as usize), s.hearing.range_m, &mut heard);
                    ids.extend(heard.iter().map(|&(_, i)| i));
                }
            }
            ids.sort_unstable(); // index order = id order: readings sorted by RSU id
            let mut readings = Vec::with_capacity(ids.len());
            for &i in &ids {
                if let Some(rssi_dbm) = self.link(&mut rng, &mut links[i], i, (vehicle, offset_db), t, p, logs) {
                    readings.push(Reading { rsu: self.rsus[i].id, rssi_dbm });
                }
            }
            if !readings.is_empty() {
                logs.snapshots.push(Snapshot { vehicle, time_s: t, readings });
            }
        }
        last_time
    }

    /// One sample of the link between the vehicle at `p` and RSU index `i` at instant
    /// `t`: draws its five random numbers, logs what each side kept, and returns the
    /// snapshot reading (`None` if both logs lost it).
    #[allow(clippy::too_many_arguments)]
    fn link(
        &self,
        rng: &mut ChaCha8Rng,
        link: &mut Link,
        i: usize,
        (vehicle, offset_db): (VehicleId, f64),
        t: f64,
        p: Position,
        logs: &mut Logs,
    ) -> Option<f64> {
        let env = &self.scenario.environment;
        let rsu = &self.rsus[i];
        let nominal = self.nominal;
        let d = nalgebra::distance(&p, &rsu.position).max(nominal.d0_m());
        let mean = nominal.p0_dbm() - self.ten_gamma[i] * (d / nominal.d0_m()).log10();
        let (z_sh, z_j, z_i): (f64, f64, f64) = (normal(rng), normal(rng), normal(rng));
        let (u_j, u_i): (f64, f64) = (rng.random(), rng.random());
        let shadow = match env.decorrelation_m {
            None => env.sigma_db * z_sh,
            Some(dc) => {
                link.shadow_db = if link.seen {
                    // Gudmundson: ρ = exp(−Δs/d_c) over the distance moved since
                    // this link was last sampled; AR(1) keeps the variance σ².
                    let rho = (-nalgebra::distance(&p, &link.last) / dc).exp();
                    rho * link.shadow_db + (1.0 - rho * rho).max(0.0).sqrt() * env.sigma_db * z_sh
                } else {
                    env.sigma_db * z_sh
                };
                link.seen = true;
                link.last = p;
                link.shadow_db
            }
        };
        // Faults change only the means (never the draws), and only when there are any.
        let (mean_j, mean_i) = if self.scenario.faults.is_empty() {
            (mean, mean)
        } else {
            let ten_gamma = self.ten_gamma[i];
            let model = |d: f64| nominal.p0_dbm() - ten_gamma * (d.max(nominal.d0_m()) / nominal.d0_m()).log10();
            self.scenario.faults.link_means(rsu.id, rsu.position, p, t, model)
        };
        // The vehicle's power offset shifts both directions (added only when drawn, so a
        // scenario without offsets keeps its bits).
        let (mean_j, mean_i) = if offset_db.to_bits() == 0.0f64.to_bits() {
            (mean_j, mean_i)
        } else {
            (mean_j + offset_db, mean_i + offset_db)
        };
        let g_j = round_cdb(mean_j + shadow + env.receiver_noise_db * z_j);
        let g_i = round_cdb(mean_i + shadow + env.receiver_noise_db * z_i);
        let (keep_j, keep_i) = (u_j >= env.packet_loss, u_i >= env.packet_loss);
        if keep_j {
            logs.vehicle_log.push(VehicleRecord { vehicle, time_s: t, rsu: rsu.id, rssi_dbm: g_j });
        }
        if keep_i {
            let ts = round_ms(t + self.rsu_truth[i].clock_offset_s);
            logs.rsu_log.push(RsuRecord { rsu: rsu.id, vehicle, time_s: ts, rssi_dbm: g_i });
        }
        match (keep_j, keep_i) {
            (true, true) => Some((g_j + g_i) / 2.0),
            (true, false) => Some(g_j),
            (false, true) => Some(g_i),
            (false, false) => None,
        }
    }
}

/// An exact integer key for a time already rounded to 1 ms.
pub(crate) fn ms_key(t: f64) -> i64 {
    (t * 1000.0).round() as i64
}

/// The anchors of each RSU: the L nearest others (query L + 1 and drop self; ties by
/// id), sorted.
fn anchor_sets(rsus: &[Rsu], index: &RsuIndex, l: usize) -> Vec<Vec<usize>> {
    let mut buf = Vec::with_capacity(l + 2);
    rsus.iter()
        .enumerate()
        .map(|(i, r)| {
            index.heard(r.position, Some(l + 1), None, &mut buf);
            let mut a: Vec<usize> = buf.iter().map(|&(_, j)| j).filter(|&j| j != i).take(l).collect();
            a.sort_unstable();
            a
        })
        .collect()
}

/// Static shadowing per unordered RSU pair (RSUs do not move), drawn in pair order;
/// used only by the correlated model, empty otherwise.
fn pair_shadows(scenario: &Scenario, seed: u64, anchor_sets: &[Vec<usize>]) -> BTreeMap<(usize, usize), f64> {
    let env = &scenario.environment;
    let mut pair_shadow = BTreeMap::new();
    if env.decorrelation_m.is_some() {
        let mut pairs: Vec<(usize, usize)> =
            anchor_sets.iter().enumerate().flat_map(|(i, a)| a.iter().map(move |&j| (i.min(j), i.max(j)))).collect();
        pairs.sort_unstable();
        pairs.dedup();
        let mut rng = stream(seed, PAIR_SHADOW_STREAM);
        for p in pairs {
            pair_shadow.insert(p, env.sigma_db * normal(&mut rng));
        }
    }
    pair_shadow
}

/// Every RSU hears its L nearest other RSUs' beacons over the detection period.
fn beacons(
    scenario: &Scenario,
    seed: u64,
    rsus: &[Rsu],
    index: &RsuIndex,
    truth: &[RsuTruth],
    nominal: &LogDistance,
    end_s: f64,
) -> Vec<Beacon> {
    let env = &scenario.environment;
    let l = scenario.beacons.anchors as usize;
    let interval = scenario.beacons.interval_s;
    let start = scenario.sampling.start_time_s;
    let n_msgs = ((end_s - start) / interval + 1e-9).floor().max(0.0) as usize + 1;

    let anchor_sets = anchor_sets(rsus, index, l);
    let pair_shadow = pair_shadows(scenario, seed, &anchor_sets);

    // Precompute each (receiver, anchor) link's mean power once.
    let links: Vec<Vec<(usize, f64, Option<f64>)>> = anchor_sets
        .iter()
        .enumerate()
        .map(|(i, anchors)| {
            anchors
                .iter()
                .map(|&j| {
                    let d = nalgebra::distance(&rsus[i].position, &rsus[j].position).max(nominal.d0_m());
                    let mean = nominal.p0_dbm() - 10.0 * truth[i].gamma * (d / nominal.d0_m()).log10();
                    (j, mean, pair_shadow.get(&(i.min(j), i.max(j))).copied())
                })
                .collect()
        })
        .collect();

    // Generated receiver by receiver, beat by beat: clock offsets (a few ms) are far
    // below the interval, so the output is already sorted up to reorderings within one
    // beat and the final sort is nearly free.
    let mut rng = stream(seed, BEACON_STREAM);
    let mut fault_rng = stream(seed, FAULT_STREAM);
    let forging = !scenario.faults.forged_beacons.is_empty();
    let mut out = Vec::with_capacity(rsus.len() * l * n_msgs);
    for (i, anchors) in links.iter().enumerate() {
        for m in 0..n_msgs {
            for &(j, mean, fixed) in anchors {
                let (z_sh, z_rx): (f64, f64) = (normal(&mut rng), normal(&mut rng));
                let u: f64 = rng.random();
                if u < env.packet_loss {
                    continue;
                }
                let shadow = fixed.unwrap_or(env.sigma_db * z_sh);
                // Sender j transmits on its own clock's beat; receiver i stamps with its clock.
                let t = start + m as f64 * interval - truth[j].clock_offset_s + truth[i].clock_offset_s;
                let mut rssi = mean + shadow + env.receiver_noise_db * z_rx;
                if forging && let Some((fraction, shift_db)) = scenario.faults.forging(rsus[j].id, round_ms(t)) {
                    let u: f64 = fault_rng.random();
                    if u < fraction {
                        rssi += shift_db;
                    }
                }
                out.push(Beacon {
                    receiver: rsus[i].id,
                    sender: rsus[j].id,
                    time_s: round_ms(t),
                    rssi_dbm: round_cdb(rssi),
                });
            }
        }
    }
    out.sort_by_key(|b| (b.receiver, ms_key(b.time_s), b.sender));
    out
}
