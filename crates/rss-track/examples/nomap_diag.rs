//! Where the no-road tracker's excess error comes from (issue 14, the facade's default
//! CV2X-LOCA-RSS): the same drives, seeds, snapshots, C-RSU run and matching PCRB as
//! `vs_pcrb` (its "no road prior" row and its road-known row), broken down.
//!
//! ```sh
//! cargo run --release -p cv2x-rss-track --example nomap_diag -- --runs 100
//! cargo run --release -p cv2x-rss-track --example nomap_diag -- --runs 100 --cases elevated/100,tunnel/100
//! cargo run --release -p cv2x-rss-track --example nomap_diag -- --runs 100 --lane-change
//! ```
//!
//! Per case and tracker (no road prior; road known; and, with `--variant mirror`, the
//! no-road tracker with the mirror hypothesis, `RssTrackConfig::mirror`), pooled over
//! every instant of every run:
//! - RMSE and ratio to the matching PCRB, split **along** (x, the road's direction) and
//!   **across** (y) against the bound's own x and y components;
//! - the share of the squared error carried by the **worst 5 runs**, and the ratio
//!   without them; the median and 90th percentile of the per-run ratio;
//! - the share carried by the **start** (the first 5 s after the first estimate) and
//!   the ratio after it;
//! - the share carried by instants **on a mirror**: the estimate nearer to the image of
//!   the truth across the line through the two RSUs nearest to the truth than to the
//!   truth itself (the two images at least 2 m apart), and the share of instants there;
//! - the share of estimates outside the road (y < 0 or y > 14 m), and the mean across
//!   error (a bias);
//! - the across-road NEES (the tracker's y variance against its y error²; 1 for a
//!   consistent filter).
//!
//! With `--detail`, per case and tracker, over the instants after the first 5 s: the
//! across-road squared error split by the across error's value (the bins at ±1 m,
//! ±2.75 m — the near RSU row lies 2.75 m to the right of lane 0 — and −5.5 m, the
//! image of lane 0 across that row), each bin's share of the instants and its across
//! NEES; the across ratio by the along-road phase between two RSUs of the near row
//! (10 m bins); and the episodes beyond the near row (consecutive instants with
//! e_y < −2.75 m): their count, mean length and the phase bin they start in. On stderr,
//! every run whose error exceeds 10 m after the first 2 s.
//!
//! Seeds: those of `vs_pcrb` (the case name), so run r is the same drive in both.

mod common;
use common::CalibratedRun;

use std::collections::BTreeMap;

use cv2x_rss_model::{Epoch, Position, Tracker};
use cv2x_rss_track::bound::matching_pcrb;
use cv2x_rss_track::{MirrorHypothesis, Road, RssTrackConfig, RssTracker};
use cv2x_scenario::Scenario;

type AnyError = Box<dyn std::error::Error>;

/// The start window (s after the first estimate) split off as the transient.
const START_S: f64 = 5.0;
/// Two images closer than this (m) are not told apart by the mirror test.
const MIRROR_MIN_SEPARATION_M: f64 = 2.0;

/// One instant of one run.
#[derive(Clone, Copy)]
struct Instant {
    run: u32,
    since_s: f64,
    ex: f64,
    ey: f64,
    bxx: f64,
    byy: f64,
    pyy: f64,
    on_mirror: bool,
    off_road: bool,
    /// The truth's along-road distance past the last RSU of the near row (m, in [0, 60)).
    phase: f64,
}

/// `p` reflected across the line through `a` and `b`.
fn reflect(p: Position, a: Position, b: Position) -> Position {
    let u = (b - a).normalize();
    let d = p - a;
    let along = u * d.dot(&u);
    let foot = a + along;
    foot + (foot - p)
}

/// The image of `truth` across the line through the two RSUs of `epoch` nearest to it.
fn mirror_of(truth: Position, epoch: &Epoch) -> Option<Position> {
    let mut rsus: Vec<Position> = epoch.observations.iter().map(|o| o.rsu_position).collect();
    rsus.sort_by(|a, b| nalgebra::distance(a, &truth).total_cmp(&nalgebra::distance(b, &truth)));
    let (a, b) = (*rsus.first()?, *rsus.get(1)?);
    (nalgebra::distance(&a, &b) > 0.0).then(|| reflect(truth, a, b))
}

#[allow(clippy::too_many_arguments)]
fn run_one(
    name: &str,
    config: &RssTrackConfig,
    epochs: &[Epoch],
    true_epochs: &[Epoch],
    truth: &[Position],
    run: u32,
    road_width: f64,
    out: &mut Vec<Instant>,
) -> Result<(), AnyError> {
    let bound = matching_pcrb(true_epochs, truth, config)?;
    let mut tracker = RssTracker::new(config.clone())?;
    let mut t0 = None;
    let mut worst = (0.0_f64, 0.0, 0.0);
    for ((e, p), b) in epochs.iter().zip(truth).zip(&bound) {
        let Ok(est) = tracker.step(e) else { continue };
        let Some(b) = b else { continue };
        let t0 = *t0.get_or_insert(e.time_s);
        let err = est.position - p;
        if e.time_s - t0 >= 2.0 && err.norm() > worst.0 {
            worst = (err.norm(), e.time_s - t0, est.position.y);
        }
        let on_mirror = mirror_of(*p, e).is_some_and(|m| {
            nalgebra::distance(&m, p) >= MIRROR_MIN_SEPARATION_M
                && nalgebra::distance(&est.position, &m) < nalgebra::distance(&est.position, p)
        });
        out.push(Instant {
            run,
            since_s: e.time_s - t0,
            ex: err.x,
            ey: err.y,
            bxx: b.position_bound[(0, 0)],
            byy: b.position_bound[(1, 1)],
            pyy: est.covariance.map_or(f64::NAN, |c| c[(1, 1)]),
            on_mirror,
            off_road: est.position.y < 0.0 || est.position.y > road_width,
            phase: p.x.rem_euclid(60.0),
        });
    }
    if worst.0 > 10.0 {
        eprintln!(
            "{name} run {run}: error {:.1} m at {:.1} s after the first estimate (estimate y = {:.1} m)",
            worst.0, worst.1, worst.2
        );
    }
    Ok(())
}

fn report(case: &str, name: &str, xs: &[Instant]) {
    let n = xs.len().max(1) as f64;
    let se = |i: &Instant| i.ex * i.ex + i.ey * i.ey;
    let total: f64 = xs.iter().map(se).sum();
    let bound: f64 = xs.iter().map(|i| i.bxx + i.byy).sum();
    let ratio = (total / bound).sqrt();
    let along = (xs.iter().map(|i| i.ex * i.ex).sum::<f64>() / xs.iter().map(|i| i.bxx).sum::<f64>()).sqrt();
    let across = (xs.iter().map(|i| i.ey * i.ey).sum::<f64>() / xs.iter().map(|i| i.byy).sum::<f64>()).sqrt();
    let mut per_run: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
    for i in xs {
        let s = per_run.entry(i.run).or_default();
        s.0 += se(i);
        s.1 += i.bxx + i.byy;
    }
    let mut by_se: Vec<(u32, f64, f64)> = per_run.iter().map(|(&r, &(s, b))| (r, s, b)).collect();
    by_se.sort_by(|a, b| b.1.total_cmp(&a.1));
    let worst5: f64 = by_se.iter().take(5).map(|r| r.1).sum();
    let worst5_b: f64 = by_se.iter().take(5).map(|r| r.2).sum();
    let without5 = ((total - worst5) / (bound - worst5_b)).sqrt();
    let mut run_ratios: Vec<f64> = by_se.iter().map(|r| (r.1 / r.2).sqrt()).collect();
    run_ratios.sort_by(f64::total_cmp);
    let q =
        |p: f64| run_ratios.get(((run_ratios.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
    let start: f64 = xs.iter().filter(|i| i.since_s < START_S).map(se).sum();
    let late: Vec<&Instant> = xs.iter().filter(|i| i.since_s >= START_S).collect();
    let late_ratio = (late.iter().map(|i| se(i)).sum::<f64>() / late.iter().map(|i| i.bxx + i.byy).sum::<f64>()).sqrt();
    let late_across = (late.iter().map(|i| i.ey * i.ey).sum::<f64>() / late.iter().map(|i| i.byy).sum::<f64>()).sqrt();
    let late_along = (late.iter().map(|i| i.ex * i.ex).sum::<f64>() / late.iter().map(|i| i.bxx).sum::<f64>()).sqrt();
    let mirror: f64 = xs.iter().filter(|i| i.on_mirror).map(se).sum();
    let mirror_n = xs.iter().filter(|i| i.on_mirror).count() as f64;
    let mirror_runs = per_run.keys().filter(|&&r| xs.iter().any(|i| i.run == r && i.on_mirror)).count();
    let off_road = xs.iter().filter(|i| i.off_road).count() as f64;
    let bias = xs.iter().map(|i| i.ey).sum::<f64>() / n;
    let nees_y = xs.iter().filter(|i| i.pyy.is_finite() && i.pyy > 0.0).map(|i| i.ey * i.ey / i.pyy).sum::<f64>() / n;
    println!(
        "| {case} | {name} | {:.2} | {ratio:.2} | {along:.2} | {across:.2} | {:.0} % | {without5:.2} | {:.2} / {:.2} | {:.0} % | {late_ratio:.2} ({late_along:.2}, {late_across:.2}) | {:.1} % ({:.1} % of instants, {mirror_runs} runs) | {:.1} % | {bias:+.2} | {nees_y:.2} |",
        (total / n).sqrt(),
        100.0 * worst5 / total,
        q(0.5),
        q(0.9),
        100.0 * start / total,
        100.0 * mirror / total,
        100.0 * mirror_n / n,
        100.0 * off_road / n,
    );
}

/// The across-road squared error split by the across error's value and by the along-road
/// phase between two RSUs of the near row.
fn detail(case: &str, name: &str, xs: &[Instant]) {
    let late: Vec<&Instant> = xs.iter().filter(|i| i.since_s >= START_S).collect();
    let total: f64 = late.iter().map(|i| i.ey * i.ey).sum();
    let bins = [(-1e9, -5.5), (-5.5, -2.75), (-2.75, -1.0), (-1.0, 1.0), (1.0, 2.75), (2.75, 1e9)];
    print!("| {case} | {name} | across SE after {START_S} s by e_y:");
    for (lo, hi) in bins {
        let sel: Vec<&&Instant> = late.iter().filter(|i| i.ey >= lo && i.ey < hi).collect();
        let se: f64 = sel.iter().map(|i| i.ey * i.ey).sum();
        let nees = sel.iter().map(|i| i.ey * i.ey / i.pyy).sum::<f64>() / sel.len().max(1) as f64;
        print!(
            " [{lo:.2},{hi:.2}): {:.0} % SE, {:.1} % inst, NEES {nees:.1};",
            100.0 * se / total,
            100.0 * sel.len() as f64 / late.len() as f64
        );
    }
    println!(" |");
    print!("| {case} | {name} | across ratio after {START_S} s by phase (10 m bins):");
    for k in 0..6 {
        let sel: Vec<&&Instant> =
            late.iter().filter(|i| i.phase >= 10.0 * k as f64 && i.phase < 10.0 * (k + 1) as f64).collect();
        let se: f64 = sel.iter().map(|i| i.ey * i.ey).sum();
        let b: f64 = sel.iter().map(|i| i.byy).sum();
        let nees = sel.iter().map(|i| i.ey * i.ey / i.pyy).sum::<f64>() / sel.len().max(1) as f64;
        let bias = sel.iter().map(|i| i.ey).sum::<f64>() / sel.len().max(1) as f64;
        print!(
            " {}: {:.2} (bound {:.2} m, bias {bias:+.2}, NEES {nees:.1});",
            10 * k,
            (se / b).sqrt(),
            (b / sel.len().max(1) as f64).sqrt()
        );
    }
    println!(" |");
    // Episodes beyond the near row: consecutive instants after the start with e_y < −2.75 m.
    let (mut episodes, mut length, mut starts) = (0u32, 0.0, [0u32; 6]);
    let mut prev: Option<(u32, bool)> = None;
    for i in &late {
        let beyond = i.ey < -2.75;
        if beyond {
            length += 0.1;
            if prev != Some((i.run, true)) {
                episodes += 1;
                starts[((i.phase / 10.0) as usize).min(5)] += 1;
            }
        }
        prev = Some((i.run, beyond));
    }
    println!(
        "| {case} | {name} | episodes beyond the near row after {START_S} s: {episodes} ({:.2} per run), mean {:.2} s; starts by phase bin (10 m): {starts:?} |",
        f64::from(episodes) / xs.iter().map(|i| i.run).max().map_or(1.0, |r| f64::from(r + 1)),
        length / f64::from(episodes.max(1)),
    );
}

fn main() -> Result<(), AnyError> {
    let mut runs = 20u32;
    let mut only: Option<String> = None;
    let mut lane_change = false;
    let mut with_mirror = false;
    let mut detailed = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().ok_or("--runs needs a value")?.parse()?,
            "--cases" => only = Some(args.next().ok_or("--cases needs a value")?),
            "--lane-change" => lane_change = true,
            "--detail" => detailed = true,
            "--variant" => match args.next().as_deref() {
                Some("mirror") => with_mirror = true,
                other => return Err(format!("--variant mirror, not {other:?}").into()),
            },
            other => {
                return Err(format!(
                    "unknown argument `{other}` (--runs N, --cases env/speed[,…], --lane-change, --variant mirror)"
                )
                .into());
            }
        }
    }
    println!(
        "| case | tracker | RMSE | ratio | along ratio | across ratio | worst 5 runs' share | ratio without them | per-run ratio median / p90 | first {START_S} s share | ratio after (along, across) | on a mirror: share of SE | off the road | mean across error (m) | across NEES |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for env in ["elevated", "urban_forest", "skyscrapers", "tunnel"] {
        for speed in [25.0, 100.0] {
            let name = format!("{env}/{speed}");
            if only.as_ref().is_some_and(|o| !o.split(',').any(|c| c == name)) {
                continue;
            }
            let case = if lane_change { format!("{name}/lane-change") } else { name.clone() };
            let scenario = Scenario::preset(env)?.with_speed_kmh(speed)?;
            let scenario = if lane_change {
                scenario.with_trajectory(cv2x_scenario::Trajectory::right_to_left(speed))?
            } else {
                scenario
            };
            let r = &scenario.road;
            let width = f64::from(r.lanes) * r.lane_width_m;
            let road = Road::straight(0.0, r.length_m, 0.0, width);
            let mut variants: Vec<(&str, RssTrackConfig, Vec<Instant>)> = vec![
                ("no road prior", RssTrackConfig::default(), Vec::new()),
                ("road known", RssTrackConfig::default().with_road(road.clone()), Vec::new()),
            ];
            if with_mirror {
                variants.push((
                    "no road prior, mirror hypothesis",
                    RssTrackConfig::default().with_mirror(MirrorHypothesis::default()),
                    Vec::new(),
                ));
            }
            for run in 0..runs {
                let calibrated = CalibratedRun::new(&scenario, &case, run)?;
                let se = &calibrated.std_errors;
                let (epochs, true_epochs, truth) = calibrated.epochs()?;
                for (name, config, out) in &mut variants {
                    let config = config.clone().with_gamma_std_errors(se.clone());
                    run_one(&format!("{case} {name}"), &config, &epochs, &true_epochs, &truth, run, width, out)?;
                }
            }
            for (v, _, xs) in &variants {
                report(&case, v, xs);
            }
            if detailed {
                for (v, _, xs) in &variants {
                    detail(&case, v, xs);
                }
            }
        }
    }
    Ok(())
}
