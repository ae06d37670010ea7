//! One run of the `vs_pcrb` harness traced step by step: the road-known tracker's
//! estimate, its standard deviations, velocity, offset and number of live hypotheses
//! beside the truth, for the first seconds (the cold start, where the excursions the
//! harness names on stderr happen). The same seeds as `vs_pcrb` (`common::seed`).
//!
//! ```sh
//! cargo run --release -p cv2x-rss-track --example trace_run -- elevated 25 95 --lane-change
//! cargo run --release -p cv2x-rss-track --example trace_run -- tunnel 25 75 --particle-start --seconds 4
//! ```
//!
//! Arguments: environment, speed (km/h), run index; `--lane-change` for Fig. 7's drive,
//! `--particle-start` for the particle-filter start, `--seconds S` (default 8) for how
//! long to print. Docs/tracker.md quotes its output where it says "traced".

mod common;

use common::CalibratedRun;
use cv2x_rss_model::Tracker;
use cv2x_rss_track::{ParticleStart, Road, RssTrackConfig, RssTracker};
use cv2x_scenario::Scenario;

type AnyError = Box<dyn std::error::Error>;

fn main() -> Result<(), AnyError> {
    let usage = "usage: trace_run ENV SPEED_KMH RUN [--lane-change] [--particle-start] [--seconds S]";
    let mut args = std::env::args().skip(1);
    let env = args.next().ok_or(usage)?;
    let speed: f64 = args.next().ok_or(usage)?.parse()?;
    let run: u32 = args.next().ok_or(usage)?.parse()?;
    let (mut lane_change, mut particles, mut seconds) = (false, false, 8.0);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--lane-change" => lane_change = true,
            "--particle-start" => particles = true,
            "--seconds" => seconds = args.next().ok_or("--seconds needs a value")?.parse()?,
            other => return Err(format!("unknown argument `{other}` ({usage})").into()),
        }
    }
    let mut scenario = Scenario::preset(&env)?.with_speed_kmh(speed)?;
    // The case name seeds the run, as in `vs_pcrb`.
    let mut case = format!("{env}/{speed}");
    if lane_change {
        scenario = scenario.with_trajectory(cv2x_scenario::Trajectory::right_to_left(speed))?;
        case.push_str("/lane-change");
    }
    let r = &scenario.road;
    let road = Road::straight(0.0, r.length_m, 0.0, f64::from(r.lanes) * r.lane_width_m);
    let calibrated = CalibratedRun::new(&scenario, &case, run)?;
    let (epochs, _, truth) = calibrated.epochs()?;
    let mut config = RssTrackConfig::default().with_road(road).with_gamma_std_errors(calibrated.std_errors.clone());
    if particles {
        config = config.with_particle_start(ParticleStart::default());
    }
    let mut tracker = RssTracker::new(config)?;
    let t0 = epochs.first().map_or(0.0, |e| e.time_s);
    println!(
        "t (s) | truth (m) | estimate (m) | error (m) | σx, σy (m) | velocity (m/s) | offset (dB) | hypotheses | heard"
    );
    for (e, p) in epochs.iter().zip(&truth) {
        if e.time_s - t0 > seconds {
            break;
        }
        let estimate = match tracker.step(e) {
            Ok(estimate) => estimate,
            Err(err) => {
                println!("{:5.1} | no estimate: {err}", e.time_s - t0);
                continue;
            }
        };
        let Some(state) = tracker.state() else {
            println!("{:5.1} | restarting (flags {})", e.time_s - t0, estimate.flags.names());
            continue;
        };
        let heard: Vec<String> = e
            .observations
            .iter()
            .map(|o| format!("{}@({:.0},{:.0})", o.rsu, o.rsu_position.x, o.rsu_position.y))
            .collect();
        let c = state.position_covariance;
        println!(
            "{:5.1} | ({:6.1}, {:5.1}) | ({:6.1}, {:5.1}) | {:5.1} | {:4.1}, {:4.1} | ({:5.1}, {:4.1}) | {} | {} | {} | {}",
            e.time_s - t0,
            p.x,
            p.y,
            estimate.position.x,
            estimate.position.y,
            (estimate.position - p).norm(),
            c[(0, 0)].sqrt(),
            c[(1, 1)].sqrt(),
            state.velocity.x,
            state.velocity.y,
            state.offset_db.map_or("–".to_string(), |(b, s)| format!("{b:+.1} ± {s:.1}")),
            state.hypotheses,
            estimate.flags.names(),
            heard.join(" ")
        );
    }
    Ok(())
}
