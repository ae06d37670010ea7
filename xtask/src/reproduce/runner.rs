//! Runs the Monte-Carlo units of the experiments in parallel and accumulates their
//! errors into a mergeable [`State`].
//!
//! A unit is one run of one case: simulate the scenario with the run's seed, localize
//! its vehicles with every method of the experiment, pair the estimates with the truth.
//! Units are independent and their sums exact (see `accum`), so the state does not
//! depend on the number of threads, on the order of the units, or on how they are split
//! into shards.

use std::collections::{BTreeMap, BTreeSet};
use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{Context, Result};
use cv2x_baselines::{GroundTruth, MethodInputs, RangeCalibration};
use cv2x_loca::{Localizer, MethodContext};
use cv2x_rss_model::bounds;
use cv2x_rss_model::{Needs, Position, VehicleId};
use cv2x_scenario::{Simulation, simulate};
use nalgebra::{Matrix4, Vector4};
use rayon::prelude::*;

use super::accum::{AlongRoad, BoundSums, ErrorSums, SETTLED_S, TrackSums};
use super::experiments::{Case, Experiment, seed};

/// Which Monte-Carlo runs this process does: runs `r` with `r % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K of `--shard K/N` (0-based).
    pub index: u32,
    /// N of `--shard K/N`.
    pub count: u32,
}

impl Shard {
    /// The whole job.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` with 0 ≤ K < N.
    pub fn parse(s: &str) -> Result<Shard> {
        let (k, n) = s.split_once('/').context("--shard takes K/N, e.g. 0/3")?;
        let index: u32 = k.trim().parse().context("--shard K/N: K is not a number")?;
        let count: u32 = n.trim().parse().context("--shard K/N: N is not a number")?;
        anyhow::ensure!(count >= 1 && index < count, "--shard K/N needs 0 <= K < N, got {index}/{count}");
        Ok(Shard { index, count })
    }

    /// Whether this shard does run `run`.
    pub fn owns(&self, run: u32) -> bool {
        run % self.count == self.index
    }
}

/// Key of an accumulator: (experiment, case key, method or bound name).
pub type Key = (String, String, String);

/// The accumulated results of some runs of some experiments.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct State {
    /// Error sums per (experiment, case, method).
    pub errors: BTreeMap<Key, ErrorSums>,
    /// Errors along the road per (experiment, case, method), for Fig. 4.
    pub along_road: BTreeMap<Key, AlongRoad>,
    /// Cramér–Rao bound sums per (experiment, case, `CRLB` | `PCRB`).
    pub bounds: BTreeMap<Key, BoundSums>,
    /// Divergence and consistency of every tracking method per (experiment, case,
    /// method), for the experiments with bounds (Table III).
    pub tracks: BTreeMap<Key, TrackSums>,
    /// The runs done per (experiment, case).
    pub runs: BTreeMap<(String, String), BTreeSet<u32>>,
}

impl State {
    /// Adds another state (exact and order-independent).
    ///
    /// # Errors
    /// If both hold the same run of a case (overlapping shards).
    pub fn merge(&mut self, other: State) -> Result<()> {
        for (k, runs) in other.runs {
            let mine = self.runs.entry(k.clone()).or_default();
            for r in runs {
                anyhow::ensure!(mine.insert(r), "run {r} of {}/{} is in two inputs (overlapping shards?)", k.0, k.1);
            }
        }
        for (k, v) in other.errors {
            self.errors.entry(k).or_default().merge(&v);
        }
        for (k, v) in other.along_road {
            self.along_road.entry(k).or_default().merge(&v);
        }
        for (k, v) in other.bounds {
            self.bounds.entry(k).or_default().merge(&v);
        }
        for (k, v) in other.tracks {
            self.tracks.entry(k).or_default().merge(&v);
        }
        Ok(())
    }
}

/// The prior covariance of the posterior CRB: the tuned filter's initialisation
/// (position ± 3 m, along-road speed ± 15 m/s, lateral ± 1 m/s).
fn pcrb_prior_information() -> Matrix4<f64> {
    Matrix4::from_diagonal(&Vector4::new(1.0 / 9.0, 1.0 / 225.0, 1.0 / 9.0, 1.0))
}

/// DWNA accelerations of the posterior CRB's motion model (m/s², along and across):
/// those of `cv2x_ukf_track::TrackerConfig::cvlc`.
const PCRB_ACCEL: [f64; 2] = [0.5, 1.0];

/// Thread-time per (experiment, part) when `CV2X_REPRO_PROFILE` is set: the simulation,
/// each method's `localize`, the bounds. Off by default (the clock reads cost little,
/// but the table is for the performance notes, not for the reproduction).
static PROFILE: Mutex<BTreeMap<(String, String), f64>> = Mutex::new(BTreeMap::new());

fn profiling() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("CV2X_REPRO_PROFILE").is_some())
}

/// Adds the time since `since` to the profile entry (experiment, part).
fn charge(exp: &str, part: &str, since: Instant) {
    if profiling() {
        let dt = since.elapsed().as_secs_f64();
        if let Ok(mut p) = PROFILE.lock() {
            *p.entry((exp.to_owned(), part.to_owned())).or_default() += dt;
        }
    }
}

/// Prints the profile of `exp` (seconds of thread time, largest first) to stderr.
fn print_profile(exp: &str) {
    if !profiling() {
        return;
    }
    let Ok(p) = PROFILE.lock() else { return };
    let mut rows: Vec<(&str, f64)> =
        p.iter().filter(|((e, _), _)| e == exp).map(|((_, k), v)| (k.as_str(), *v)).collect();
    rows.sort_by(|a, b| b.1.total_cmp(&a.1));
    let total: f64 = rows.iter().map(|r| r.1).sum();
    eprintln!("profile {exp}: {total:.1} thread-seconds");
    for (k, v) in rows {
        eprintln!("profile {exp}: {k:>24} {v:8.1} s {:5.1} %", 100.0 * v / total.max(1e-12));
    }
}

/// Runs every unit of `experiments` owned by `shard`.
///
/// # Errors
/// The first failing unit's error, with its experiment, case and run.
pub fn run(experiments: &[Experiment], shard: Shard) -> Result<State> {
    let mut state = State::default();
    let terminal = std::io::stderr().is_terminal();
    for exp in experiments.iter().filter(|e| e.runs > 0) {
        let units: Vec<(&Case, u32)> =
            exp.cases.iter().flat_map(|c| (0..exp.runs).filter(|r| shard.owns(*r)).map(move |r| (c, r))).collect();
        let bar =
            if terminal { indicatif::ProgressBar::new(units.len() as u64) } else { indicatif::ProgressBar::hidden() };
        bar.set_style(
            indicatif::ProgressStyle::with_template("{prefix:>12} [{bar:40}] {pos}/{len} runs ({elapsed}, eta {eta})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_prefix(exp.name);
        let started = std::time::Instant::now();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let parts: Vec<Result<State>> = units
            .par_iter()
            .map(|(case, r)| {
                let s = run_unit(exp, case, *r).with_context(|| format!("{} / {} / run {r}", exp.name, case.key));
                bar.inc(1);
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if !terminal && (n == units.len() || n.is_multiple_of(50)) {
                    eprintln!("{}: {n}/{} runs", exp.name, units.len());
                }
                s
            })
            .collect();
        bar.finish_and_clear();
        for p in parts {
            state.merge(p?)?;
        }
        eprintln!("{}: {} runs in {:.1} s", exp.name, units.len(), started.elapsed().as_secs_f64());
        print_profile(exp.name);
    }
    Ok(state)
}

/// The calibration pairs of the scenario's reference environment, as the baselines take
/// them.
fn calibration(sim: &Simulation, seed: u64) -> Result<RangeCalibration> {
    Ok(RangeCalibration::new(sim.scenario.calibration_pairs(seed)?)?)
}

/// `method` as the harness runs it on `sim`: with the simulated road as its lateral
/// prior when the method needs a road (CV2X-LOCA-RSS-road; the road spans every lane of
/// both directions, y from 0 at the right edge, as the simulator lays it out).
pub fn localizer(method: cv2x_rss_model::MethodId, sim: &Simulation) -> Result<Localizer> {
    let localizer = Localizer::new(method)?;
    if method.info().needs != Needs::Road {
        return Ok(localizer);
    }
    let r = &sim.scenario.road;
    let road = cv2x_loca::Road::straight(0.0, r.length_m, 0.0, f64::from(r.lanes) * r.lane_width_m);
    Ok(localizer.with_road(road)?)
}

/// The estimates of a localization past each vehicle's start transient ([`SETTLED_S`]
/// after its first truth instant), each with its error vector (paired with the truth as
/// `cv2x_metrics` pairs them) and its covariance.
fn settled<'a>(
    sim: &'a Simulation,
    localization: &'a cv2x_rss_model::Localization,
) -> impl Iterator<Item = (cv2x_rss_model::Vector, Option<&'a nalgebra::Matrix2<f64>>)> + 'a {
    localization.points.iter().filter_map(move |p| {
        let start = sim.truth_of(p.vehicle).first()?.time_s;
        let t = p.estimate.time_s;
        let truth = truth_at(sim, p.vehicle, t)?;
        (t > start + SETTLED_S).then(|| (p.estimate.position - truth, p.estimate.covariance.as_ref()))
    })
}

/// The truth position of a vehicle at `time_s` (within the pairing tolerance).
fn truth_at(sim: &Simulation, vehicle: VehicleId, time_s: f64) -> Option<Position> {
    let rows = sim.truth_of(vehicle);
    let i = rows.partition_point(|t| t.time_s < time_s - cv2x_metrics::PAIRING_TOLERANCE_S);
    rows.get(i).filter(|t| (t.time_s - time_s).abs() <= cv2x_metrics::PAIRING_TOLERANCE_S).map(|t| t.position)
}

/// One run of one case.
fn run_unit(exp: &Experiment, case: &Case, run: u32) -> Result<State> {
    let seed = seed(exp.name, &case.key, run);
    let clock = Instant::now();
    let sim = simulate(&case.scenario, seed)?;
    let mut state = State::default();
    state.runs.entry((exp.name.to_owned(), case.key.clone())).or_default().insert(run);
    let key = |what: &str| (exp.name.to_owned(), case.key.clone(), what.to_owned());

    let needs = |n: Needs| exp.methods.iter().any(|m| m.info().needs == n);
    let truth = needs(Needs::Truth)
        .then(|| {
            GroundTruth::from_samples(sim.truth.iter().map(|t| (t.vehicle, t.time_s, t.position)), 1e-3).map(Arc::new)
        })
        .transpose()?;
    let calibration = needs(Needs::Calibration).then(|| calibration(&sim, seed).map(Arc::new)).transpose()?;
    let context = MethodContext::new(
        sim.nominal_deployment.clone(),
        Arc::new(sim.beacons.clone()),
        MethodInputs { truth, calibration },
    );
    charge(exp.name, "simulation + inputs", clock);

    for method in &exp.methods {
        let clock = Instant::now();
        let localization = localizer(*method, &sim)?.prepare(&context)?.localize(&sim.snapshots)?;
        let pairing = cv2x_metrics::pair(&localization.points, &sim.truth);
        let errors = state.errors.entry(key(method.name())).or_default();
        let mut along = AlongRoad::default();
        for p in &pairing.pairs {
            errors.push(p.estimate, p.truth);
            if exp.along_road {
                along.push(p.truth.x, p.distance_m());
            }
        }
        errors.missing += pairing.unmatched_truth as u64;
        if exp.along_road {
            state.along_road.insert(key(method.name()), along);
        }
        if exp.bounds && method.info().tracker {
            state.tracks.entry(key(method.name())).or_default().push_run(settled(&sim, &localization));
        }
        charge(exp.name, method.name(), clock);
    }

    if exp.bounds {
        let clock = Instant::now();
        let mut crlb = BoundSums::default();
        let mut pcrb = BoundSums::default();
        let mut pcrb_rss = BoundSums::default();
        let rss_config = cv2x_rss_track::RssTrackConfig::default();
        for mac in &sim.vehicles {
            let mut epochs = Vec::new();
            let mut truths = Vec::new();
            for s in sim.snapshots_of(*mac) {
                let epoch = sim.true_deployment.resolve(s)?;
                let Some(t) = truth_at(&sim, epoch.vehicle, epoch.time_s) else { continue };
                if epoch.is_locatable()
                    && let Ok(b) = bounds::crlb(t, bounds::epoch_links(&epoch))
                {
                    crlb.push(b.covariance[(0, 0)], b.covariance[(1, 1)]);
                }
                epochs.push(epoch);
                truths.push(t);
            }
            if !epochs.is_empty() {
                for step in bounds::track_posterior_crb(&epochs, &truths, &pcrb_prior_information(), PCRB_ACCEL)? {
                    let p = step.position_bound();
                    pcrb.push(p[(0, 0)], p[(1, 1)]);
                }
                // The bound of CV2X-LOCA-RSS's own information (its prior from its start
                // epoch, every epoch with a reading, the power offset as a nuisance).
                let rss_clock = Instant::now();
                let steps = cv2x_rss_track::bound::matching_pcrb(&epochs, &truths, &rss_config)?;
                charge(exp.name, "bound PCRB-RSS", rss_clock);
                for step in steps.into_iter().flatten() {
                    let p = step.position_bound;
                    pcrb_rss.push(p[(0, 0)], p[(1, 1)]);
                }
            }
        }
        state.bounds.insert(key("CRLB"), crlb);
        state.bounds.insert(key("PCRB"), pcrb);
        state.bounds.insert(key("PCRB-RSS"), pcrb_rss);
        charge(exp.name, "bounds (all three)", clock);
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_runs() {
        let shards: Vec<Shard> = (0..3).map(|k| Shard::parse(&format!("{k}/3")).unwrap()).collect();
        for r in 0..30 {
            assert_eq!(shards.iter().filter(|s| s.owns(r)).count(), 1);
        }
        for bad in ["3/3", "1", "a/2", "0/0"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }
}
