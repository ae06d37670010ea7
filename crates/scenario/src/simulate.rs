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

use cv2x_rss_model::{Beacon, Deployment, LogDistance, MacAddress, Position, Reading, Rsu, RsuId, Snapshot};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::environment::GAMMA_RANGE;
use crate::error::{Error, Result};
use crate::road::RsuIndex;
use crate::scenario::Scenario;

/// One row of the vehicle log G_j (`vehicle_log.csv`): vehicle `mac` heard RSU `rsu`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleRecord {
    /// The receiving vehicle.
    pub mac: MacAddress,
    /// Reception time (s), vehicle clock, rounded to 1 ms.
    pub time_s: f64,
    /// The sending RSU.
    pub rsu: RsuId,
    /// RSSI (dBm), rounded to 0.01 dB.
    pub rssi_dbm: f64,
}

/// One row of the RSU log G_i (`rsu_log.csv`): RSU `rsu` heard vehicle `mac`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuRecord {
    /// The receiving RSU.
    pub rsu: RsuId,
    /// The sending vehicle.
    pub mac: MacAddress,
    /// Reception time (s), the RSU's clock, rounded to 1 ms.
    pub time_s: f64,
    /// RSSI (dBm), rounded to 0.01 dB.
    pub rssi_dbm: f64,
}

/// One row of the ground truth (`truth.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRecord {
    /// The vehicle.
    pub mac: MacAddress,
    /// The instant (s), vehicle clock.
    pub time_s: f64,
    /// The true position (m), rounded to 1 mm.
    pub position: Position,
}

/// What the simulator drew for one RSU (hidden from estimators; `rsu_truth.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuTruth {
    /// The RSU.
    pub rsu: RsuId,
    /// Its true path-loss exponent γᵢ.
    pub gamma: f64,
    /// Its clock's offset from the vehicle clock (s): RSU time = vehicle time + offset.
    pub clock_offset_s: f64,
}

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
    pub vehicles: Vec<MacAddress>,
    /// G_j, sorted by (MAC, time, RSU).
    pub vehicle_log: Vec<VehicleRecord>,
    /// G_i, sorted by (RSU, time, MAC).
    pub rsu_log: Vec<RsuRecord>,
    /// RSU↔RSU beacons, sorted by (receiver, time, sender).
    pub beacons: Vec<Beacon>,
    /// Ground truth at every instant, sorted by (MAC, time).
    pub truth: Vec<TruthRecord>,
    /// The snapshots the logs represent, sorted by (MAC, time).
    pub snapshots: Vec<Snapshot>,
}

impl Simulation {
    /// The snapshots of one vehicle, time-ordered.
    pub fn snapshots_of(&self, mac: MacAddress) -> &[Snapshot] {
        let lo = self.snapshots.partition_point(|s| s.mac < mac);
        let hi = self.snapshots.partition_point(|s| s.mac <= mac);
        &self.snapshots[lo..hi]
    }

    /// The truth rows of one vehicle, time-ordered.
    pub fn truth_of(&self, mac: MacAddress) -> &[TruthRecord] {
        let lo = self.truth.partition_point(|s| s.mac < mac);
        let hi = self.truth.partition_point(|s| s.mac <= mac);
        &self.truth[lo..hi]
    }
}

/// Rounds to `1/scale` and turns −0 into +0 (so files never say `-0.000`).
pub(crate) fn round_to(x: f64, scale: f64) -> f64 {
    let r = round_half_away(x * scale) / scale;
    if r == 0.0 { 0.0 } else { r }
}

/// Exactly `f64::round` (half away from zero), without its libm call: on the x86-64
/// baseline (no SSE4.1) `round` is a function call that cost a third of a simulation run.
/// For |v| < 2⁵² the truncation `v as i64` and the fraction `v − t` are exact; larger
/// values are already integers.
fn round_half_away(v: f64) -> f64 {
    if v.is_nan() || v.abs() >= 4_503_599_627_370_496.0 {
        return v;
    }
    let t = v as i64 as f64;
    let f = v - t;
    if f >= 0.5 {
        t + 1.0
    } else if f <= -0.5 {
        t - 1.0
    } else {
        // Keeps the sign of a zero result (round(−0.3) = −0.0), as `f64::round` does.
        t.copysign(v)
    }
}

/// Milliseconds, to rounding precision: 3 decimals.
pub(crate) fn round_ms(t: f64) -> f64 {
    round_to(t, 1000.0)
}

/// Hundredths of a dB: 2 decimals.
pub(crate) fn round_cdb(p: f64) -> f64 {
    round_to(p, 100.0)
}

// Stream numbers of the ChaCha8 generator; vehicles use VEHICLE_STREAM + index.
const GAMMA_STREAM: u64 = 1;
const CLOCK_STREAM: u64 = 2;
const BEACON_STREAM: u64 = 3;
const PAIR_SHADOW_STREAM: u64 = 4;
pub(crate) const CALIBRATION_STREAM: u64 = 5;
const VEHICLE_STREAM: u64 = 1 << 32;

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
/// [`Error::InvalidParameter`] for an invalid scenario, a road too short for three RSUs,
/// or more anchors than other RSUs; [`Error::Model`] should the path-loss parameters be
/// rejected by `rss-model`.
///
/// # Example
/// ```
/// let scenario = cv2x_scenario::Scenario::preset("tunnel")?.with_road_length_m(200.0)?;
/// let sim = cv2x_scenario::simulate(&scenario, 7)?;
/// assert!(sim.snapshots.iter().all(|s| s.readings.len() <= 3));
/// # Ok::<(), cv2x_scenario::Error>(())
/// ```
pub fn simulate(scenario: &Scenario, seed: u64) -> Result<Simulation> {
    scenario.validate()?;
    let env = &scenario.environment;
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
    let nominal = env.nominal_model()?;

    // Per-RSU truth, drawn in id order from dedicated streams.
    let mut gamma_rng = stream(seed, GAMMA_STREAM);
    let mut clock_rng = stream(seed, CLOCK_STREAM);
    let max_offset_s = scenario.clocks.max_offset_ms * 1e-3;
    let rsu_truth: Vec<RsuTruth> = rsus
        .iter()
        .map(|r| {
            let gamma = (env.gamma + env.gamma_spread * normal(&mut gamma_rng)).clamp(GAMMA_RANGE.0, GAMMA_RANGE.1);
            let u: f64 = clock_rng.random();
            RsuTruth { rsu: r.id, gamma, clock_offset_s: (2.0 * u - 1.0) * max_offset_s }
        })
        .collect();
    let nominal_deployment = Deployment::new(rsus.iter().copied(), nominal)?;
    let mut true_deployment = nominal_deployment.clone();
    for t in &rsu_truth {
        true_deployment.set_path_loss(t.rsu, nominal.with_exponent(t.gamma)?)?;
    }
    let ten_gamma: Vec<f64> = rsu_truth.iter().map(|t| 10.0 * t.gamma).collect();

    let plan = scenario.trajectory.plan(&scenario.road, &rsus)?;
    let dt = scenario.sampling.dt_s;
    let n_instants = (plan.duration_s / dt + 1e-9).floor() as usize + 1;
    let count = scenario.vehicles.count as usize;
    let index = RsuIndex::new(&rsus);
    let nearest = scenario.hearing.nearest.map(|n| n as usize);

    let mut sim = Simulation {
        scenario: scenario.clone(),
        seed,
        vehicles: (0..scenario.vehicles.count).map(|v| MacAddress::simulated(v + 1)).collect(),
        rsus: rsus.clone(),
        rsu_truth,
        true_deployment,
        nominal_deployment,
        vehicle_log: Vec::with_capacity(count * n_instants * 3),
        rsu_log: Vec::with_capacity(count * n_instants * 3),
        beacons: Vec::new(),
        truth: Vec::with_capacity(count * n_instants),
        snapshots: Vec::with_capacity(count * n_instants),
    };

    let mut heard: Vec<(f64, usize)> = Vec::with_capacity(16);
    let mut ids: Vec<usize> = Vec::with_capacity(16);
    let loss = env.packet_loss;
    let (sigma, sigma_rx) = (env.sigma_db, env.receiver_noise_db);
    let mut last_time = scenario.sampling.start_time_s;
    for (v, &mac) in sim.vehicles.iter().enumerate() {
        let mut rng = stream(seed, VEHICLE_STREAM + v as u64);
        let mut links = vec![Link { seen: false, shadow_db: 0.0, last: Position::origin() }; rsus.len()];
        let t0 = scenario.sampling.start_time_s + v as f64 * scenario.vehicles.headway_s;
        for k in 0..n_instants {
            let t = round_ms(t0 + k as f64 * dt);
            last_time = last_time.max(t);
            let p = plan.position(t - t0);
            let p = Position::new(round_ms(p.x), round_ms(p.y));
            sim.truth.push(TruthRecord { mac, time_s: t, position: p });

            ids.clear();
            match plan.fixed_rsus {
                Some(tri) => ids.extend_from_slice(&tri),
                None => {
                    index.heard(p, nearest, scenario.hearing.range_m, &mut heard);
                    ids.extend(heard.iter().map(|&(_, i)| i));
                }
            }
            ids.sort_unstable(); // index order = id order: readings sorted by RSU id
            let mut readings = Vec::with_capacity(ids.len());
            for &i in &ids {
                let rsu = &rsus[i];
                let d = nalgebra::distance(&p, &rsu.position).max(nominal.d0_m());
                let mean = nominal.p0_dbm() - ten_gamma[i] * (d / nominal.d0_m()).log10();
                let (z_sh, z_j, z_i): (f64, f64, f64) = (normal(&mut rng), normal(&mut rng), normal(&mut rng));
                let (u_j, u_i): (f64, f64) = (rng.random(), rng.random());
                let shadow = match env.decorrelation_m {
                    None => sigma * z_sh,
                    Some(dc) => {
                        let link = &mut links[i];
                        link.shadow_db = if link.seen {
                            // Gudmundson: ρ = exp(−Δs/d_c) over the distance moved since
                            // this link was last sampled; AR(1) keeps the variance σ².
                            let rho = (-nalgebra::distance(&p, &link.last) / dc).exp();
                            rho * link.shadow_db + (1.0 - rho * rho).max(0.0).sqrt() * sigma * z_sh
                        } else {
                            sigma * z_sh
                        };
                        link.seen = true;
                        link.last = p;
                        link.shadow_db
                    }
                };
                let g_j = round_cdb(mean + shadow + sigma_rx * z_j);
                let g_i = round_cdb(mean + shadow + sigma_rx * z_i);
                let (keep_j, keep_i) = (u_j >= loss, u_i >= loss);
                if keep_j {
                    sim.vehicle_log.push(VehicleRecord { mac, time_s: t, rsu: rsu.id, rssi_dbm: g_j });
                }
                if keep_i {
                    let ts = round_ms(t + sim.rsu_truth[i].clock_offset_s);
                    sim.rsu_log.push(RsuRecord { rsu: rsu.id, mac, time_s: ts, rssi_dbm: g_i });
                }
                let value = match (keep_j, keep_i) {
                    (true, true) => Some((g_j + g_i) / 2.0),
                    (true, false) => Some(g_j),
                    (false, true) => Some(g_i),
                    (false, false) => None,
                };
                if let Some(rssi_dbm) = value {
                    readings.push(Reading { rsu: rsu.id, rssi_dbm });
                }
            }
            if !readings.is_empty() {
                sim.snapshots.push(Snapshot { mac, time_s: t, readings });
            }
        }
    }
    sim.rsu_log.sort_by_key(|r| (r.rsu, ms_key(r.time_s), r.mac));

    if anchors > 0 {
        sim.beacons = beacons(scenario, seed, &rsus, &index, &sim.rsu_truth, &nominal, last_time);
    }
    Ok(sim)
}

/// An exact integer key for a time already rounded to 1 ms.
pub(crate) fn ms_key(t: f64) -> i64 {
    (t * 1000.0).round() as i64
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

    // Anchor sets: the L nearest others (query L + 1 and drop self; ties by id).
    let mut buf = Vec::with_capacity(l + 2);
    let anchor_sets: Vec<Vec<usize>> = rsus
        .iter()
        .enumerate()
        .map(|(i, r)| {
            index.heard(r.position, Some(l + 1), None, &mut buf);
            let mut a: Vec<usize> = buf.iter().map(|&(_, j)| j).filter(|&j| j != i).take(l).collect();
            a.sort_unstable();
            a
        })
        .collect();

    // Static shadowing per unordered RSU pair, used only by the correlated model.
    let mut pair_shadow = std::collections::BTreeMap::new();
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
                out.push(Beacon {
                    receiver: rsus[i].id,
                    sender: rsus[j].id,
                    time_s: round_ms(t),
                    rssi_dbm: round_cdb(mean + shadow + env.receiver_noise_db * z_rx),
                });
            }
        }
    }
    out.sort_by_key(|b| (b.receiver, ms_key(b.time_s), b.sender));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fast_rounding_equals_std_round_at_the_edges() {
        for v in [0.5, -0.5, 1.5, -2.5, 0.49999999999999994, -0.49999999999999994, 4503599627370495.5, 1e300, -0.0] {
            assert_eq!(round_half_away(v).to_bits(), v.round().to_bits(), "{v}");
        }
        assert!(round_half_away(f64::NAN).is_nan());
        assert_eq!(round_to(-0.0004, 1000.0).to_bits(), 0.0f64.to_bits(), "no negative zero");
    }

    proptest! {
        #[test]
        fn fast_rounding_equals_std_round(v in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL) {
            prop_assert_eq!(round_half_away(v).to_bits(), v.round().to_bits());
        }

        #[test]
        fn rounded_values_survive_formatting(x in -200.0f64..200.0) {
            let r = round_cdb(x);
            prop_assert_eq!(format!("{r:.2}").parse::<f64>().unwrap().to_bits(), r.to_bits());
            let t = round_ms(x * 1e4);
            prop_assert_eq!(format!("{t:.3}").parse::<f64>().unwrap().to_bits(), t.to_bits());
        }
    }
}
