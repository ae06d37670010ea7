//! Where the fixed-interval smoother loses to its smoothing bound (docs/tracker.md, "The
//! smoother against the smoothing bound"): the road-known tracker of `vs_pcrb` (variant
//! 0, the same seeds and snapshots), its smoothed track split into the start transient
//! — the epochs after which the Gaussian-sum bank still holds several hypotheses, whose
//! steps are segment starts and keep their filtered estimates — and the rest, and
//! over the instants at least 5 s and 10 s after the drive's first epoch.
//!
//! ```sh
//! cargo run --release -p cv2x-rss-track --example smooth_diag -- --runs 100 --cases elevated/100
//! ```
//!
//! `--without-start` runs the smoother without the start transient smoothed
//! (`RssTracker::smoothed_without_start`, what `localize --smooth` ran before) instead of
//! `RssTracker::smoothed` (which smooths it from the bank's surviving hypothesis);
//! `--no-road` runs `vs_pcrb`'s variant 1 (no road prior, the facade's default).

mod common;
use common::{CalibratedRun, key};

use std::collections::{BTreeMap, BTreeSet};

use cv2x_rss_model::{Position, Tracker};
use cv2x_rss_track::bound::matching_smoothing_pcrb;
use cv2x_rss_track::{Road, RssTrackConfig, RssTracker};
use cv2x_scenario::Scenario;

type AnyError = Box<dyn std::error::Error>;

/// Squared errors and bound MSEs over a set of instants.
#[derive(Default)]
struct Sum {
    sq: f64,
    bound: f64,
    n: u64,
}

impl Sum {
    fn push(&mut self, sq: f64, bound: f64) {
        self.sq += sq;
        self.bound += bound;
        self.n += 1;
    }
    fn row(&self) -> String {
        let n = self.n.max(1) as f64;
        let (r, b) = ((self.sq / n).sqrt(), (self.bound / n).sqrt());
        format!("{r:.2} | {b:.2} | {:.2}", r / b)
    }
}

#[derive(Default)]
struct CaseSums {
    all: Sum,
    transient: Sum,
    decided: Sum,
    after_5s: Sum,
    after_10s: Sum,
    transient_s: f64,
    restarts: u64,
}

fn run_case(env: &str, speed: f64, runs: u32, from_start: bool, no_road: bool) -> Result<CaseSums, AnyError> {
    let case = format!("{env}/{speed}");
    let scenario = Scenario::preset(env)?.with_speed_kmh(speed)?;
    let r = &scenario.road;
    let road = Road::straight(0.0, r.length_m, 0.0, f64::from(r.lanes) * r.lane_width_m);
    let mut sums = CaseSums::default();
    for run in 0..runs {
        let calibrated = CalibratedRun::new(&scenario, &case, run)?;
        let (sim, se) = (&calibrated.sim, calibrated.std_errors.clone());
        let t0 = sim.truth.first().map_or(0.0, |t| t.time_s);
        let (epochs, true_epochs, truth) = calibrated.epochs()?;
        let config =
            if no_road { RssTrackConfig::default() } else { RssTrackConfig::default().with_road(road.clone()) };
        let config = config.with_gamma_std_errors(se);
        let bound = matching_smoothing_pcrb(&true_epochs, &truth, &config)?;
        let by_time: BTreeMap<i64, (f64, Position)> =
            bound.iter().zip(&truth).filter_map(|(b, p)| b.map(|b| (key(b.time_s), (b.mse_m2(), *p)))).collect();
        let mut tracker = RssTracker::with_history(config)?;
        let mut transient = BTreeSet::new();
        for e in &epochs {
            let _ = tracker.step(e);
            if tracker.state().is_some_and(|s| s.hypotheses > 1) {
                transient.insert(key(e.time_s));
            }
        }
        sums.restarts += tracker.stats().starts.saturating_sub(1);
        let smoothed = if from_start { tracker.smoothed() } else { tracker.smoothed_without_start() };
        let mut first_decided = None;
        for s in smoothed.unwrap_or_default() {
            let Some(&(b, p)) = by_time.get(&key(s.time_s)) else { continue };
            let sq = (s.position - p).norm_squared();
            sums.all.push(sq, b);
            if transient.contains(&key(s.time_s)) {
                sums.transient.push(sq, b);
            } else {
                first_decided.get_or_insert(s.time_s);
                sums.decided.push(sq, b);
            }
            if s.time_s - t0 >= 5.0 {
                sums.after_5s.push(sq, b);
            }
            if s.time_s - t0 >= 10.0 {
                sums.after_10s.push(sq, b);
            }
        }
        sums.transient_s += first_decided.map_or(0.0, |t| t - t0);
    }
    Ok(sums)
}

fn main() -> Result<(), AnyError> {
    let mut runs = 20u32;
    let mut only: Option<String> = None;
    let (mut from_start, mut no_road) = (true, false);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().ok_or("--runs needs a value")?.parse()?,
            "--cases" => only = Some(args.next().ok_or("--cases needs a value")?),
            "--without-start" => from_start = false,
            "--no-road" => no_road = true,
            other => {
                return Err(format!(
                    "unknown argument `{other}` (--runs N, --cases env/speed[,…], --without-start, --no-road)"
                )
                .into());
            }
        }
    }
    if runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    let road = if no_road { "no road prior" } else { "road known" };
    let smoother = if from_start { "start transient smoothed" } else { "start transient not smoothed" };
    println!("Smoothed RMSE | smoothing PCRB | ratio, {road}, {smoother} ({runs} runs per case)\n");
    println!(
        "| case | all: smoothed | PCRB | ratio | transient (bank undecided): smoothed | PCRB | ratio | decided: smoothed | PCRB | ratio | ≥ 5 s: smoothed | PCRB | ratio | ≥ 10 s: smoothed | PCRB | ratio | transient share of steps | of smoothed SE | mean first decided (s) | restarts/run |"
    );
    println!("|{}", "---|".repeat(20));
    for env in ["elevated", "urban_forest", "skyscrapers", "tunnel"] {
        for speed in [25.0, 100.0] {
            let name = format!("{env}/{speed}");
            if only.as_ref().is_some_and(|o| !o.split(',').any(|c| c == name)) {
                continue;
            }
            let s = run_case(env, speed, runs, from_start, no_road)?;
            println!(
                "| {name} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.2} | {:.2} |",
                s.all.row(),
                s.transient.row(),
                s.decided.row(),
                s.after_5s.row(),
                s.after_10s.row(),
                s.transient.n as f64 / s.all.n.max(1) as f64,
                s.transient.sq / s.all.sq.max(f64::MIN_POSITIVE),
                s.transient_s / f64::from(runs),
                s.restarts as f64 / f64::from(runs),
            );
        }
    }
    Ok(())
}
