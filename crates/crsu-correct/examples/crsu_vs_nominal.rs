//! The coarse (SDP) position error on simulated heterogeneous environments with the
//! nominal γ for every RSU, with the C-RSU-corrected γ̂ᵢ, and with the true γᵢ (an
//! oracle bound) — the figures of `docs/crsu-correction.md`.
//!
//! For each of the scenario crate's four environment presets (whose RSUs draw their
//! true exponents around the nominal one with the preset's spread) and each seed: one
//! vehicle drives the 2000 m road at 100 km/h; the RSUs exchange beacons with their
//! L = 4 nearest neighbours once a second; [`cv2x_crsu_correct::calibrate`] (defaults:
//! least squares, given P0, MAD trimming) estimates γ̂ᵢ from them; every locatable
//! snapshot is solved by the ℓ∞ SDP of `sdp-coarse` against the three deployments, and
//! the fixes are compared with the truth. Errors are pooled over all fixes of all seeds.
//! The table is printed twice: with the presets' i.i.d. shadowing, and with
//! Gudmundson-correlated shadowing (decorrelation 10 m), under which the simulator gives
//! each RSU pair one static shadowing value — the case where more beacons from the same
//! anchors stop helping. The RMS γ error of the paper's Eq. 21 average is shown beside
//! the least-squares one (the fixes use least squares).
//!
//! Run with `cargo run --release -p cv2x-crsu-correct --example crsu_vs_nominal [SEEDS]`
//! (default 100 seeds, 0…99, the paper's 100 Monte-Carlo runs). Deterministic: the same output on every machine.

use std::collections::BTreeMap;

use cv2x_crsu_correct::{CalibrationConfig, Calibrator, FitMethod};
use cv2x_metrics::metrics_of_positions;
use cv2x_rss_model::{Deployment, Position, Snapshot, VehicleId};
use cv2x_scenario::{Scenario, Simulation, preset_names, simulate};
use cv2x_sdp_coarse::{SdpConfig, SdpEstimator};

/// Fixes of one deployment against the truth, pooled over seeds.
#[derive(Default)]
struct Pool {
    estimates: Vec<Position>,
    truth: Vec<Position>,
    failed: usize,
}

impl Pool {
    fn add(&mut self, sdp: &SdpEstimator, deployment: &Deployment, s: &Snapshot, truth: Position) {
        let fix = deployment
            .resolve(s)
            .map_err(|e| e.to_string())
            .and_then(|epoch| sdp.solve(&epoch).map_err(|e| e.to_string()));
        match fix {
            Ok(fix) => {
                self.estimates.push(fix.position);
                self.truth.push(truth);
            }
            Err(_) => self.failed += 1,
        }
    }
}

/// Root-mean-square of the differences between two exponent lists.
fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

/// One table row: an environment preset, optionally with correlated shadowing.
fn row(
    name: &str,
    decorrelation_m: Option<f64>,
    seeds: u64,
    sdp: &SdpEstimator,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut scenario = Scenario::preset(name)?.with_speed_kmh(100.0)?;
    scenario.environment.decorrelation_m = decorrelation_m;
    let env = scenario.environment;
    let eq21 = Calibrator::new(CalibrationConfig { method: FitMethod::PaperAverage, ..Default::default() })?;
    let (mut nominal, mut corrected, mut oracle) = (Pool::default(), Pool::default(), Pool::default());
    let (mut true_g, mut nominal_g, mut corrected_g, mut eq21_g) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut fallbacks = 0;
    for seed in 0..seeds {
        let sim: Simulation = simulate(&scenario, seed)?;
        let calibration = cv2x_crsu_correct::calibrate(&sim.nominal_deployment, &sim.beacons);
        fallbacks += calibration.fallback_rsus().count();
        let calibrated = calibration.applied_to(&sim.nominal_deployment)?;
        let paper = eq21.calibrate(&sim.nominal_deployment, &sim.beacons);
        for t in &sim.rsu_truth {
            true_g.push(t.gamma);
            nominal_g.push(sim.nominal_deployment.path_loss(t.rsu).exponent());
            corrected_g.push(calibrated.path_loss(t.rsu).exponent());
            eq21_g.push(paper.gamma(t.rsu).unwrap_or(f64::NAN));
        }
        let truth: BTreeMap<(VehicleId, u64), Position> =
            sim.truth.iter().map(|t| ((t.vehicle, t.time_s.to_bits()), t.position)).collect();
        for s in sim.snapshots.iter().filter(|s| s.is_locatable()) {
            let Some(&p) = truth.get(&(s.vehicle, s.time_s.to_bits())) else { continue };
            nominal.add(sdp, &sim.nominal_deployment, s, p);
            corrected.add(sdp, &calibrated, s, p);
            oracle.add(sdp, &sim.true_deployment, s, p);
        }
    }
    let m = |pool: &Pool| metrics_of_positions(&pool.estimates, &pool.truth);
    let (mn, mc, mo) = (m(&nominal)?, m(&corrected)?, m(&oracle)?);
    println!(
        "| {name} | {:.1} | {:.1} | {:.0} | {:.3} | {:.3} | {:.3} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
        env.gamma,
        env.gamma_spread,
        env.sigma_db,
        rms(&nominal_g, &true_g),
        rms(&corrected_g, &true_g),
        rms(&eq21_g, &true_g),
        mn.count,
        mn.standard.ale_m,
        mc.standard.ale_m,
        mo.standard.ale_m,
        mn.standard.rmse_m,
        mc.standard.rmse_m,
        mo.standard.rmse_m,
    );
    if nominal.failed + corrected.failed + oracle.failed + fallbacks > 0 {
        eprintln!(
            "{name}: failed fixes nominal {} / C-RSU {} / true {}; RSUs without a usable anchor: {fallbacks}",
            nominal.failed, corrected.failed, oracle.failed
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: u64 = match std::env::args().nth(1) {
        Some(s) => s.parse()?,
        None => 100,
    };
    let sdp = SdpEstimator::new(SdpConfig::default())?;
    for (title, decorrelation_m) in [
        ("i.i.d. shadowing (the presets, the paper's Eq. 1-2 model)", None),
        ("correlated shadowing (Gudmundson, 10 m): each RSU pair's shadowing is static", Some(10.0)),
    ] {
        println!("\n{title}\n");
        println!(
            "| environment | γ̄ | spread | σ (dB) | RMS γ error, nominal | RMS γ error, C-RSU (LS) | RMS γ error, C-RSU (Eq. 21) \
             | fixes | ALE nominal (m) | ALE C-RSU (m) | ALE true γ (m) | RMSE nominal (m) | RMSE C-RSU (m) | RMSE true γ (m) |"
        );
        println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for name in preset_names() {
            row(name, decorrelation_m, seeds, &sdp)?;
        }
    }
    println!(
        "\n{seeds} seeds (0…{}), 100 km/h, 2000 m road, ℓ∞ SDP; standard convention (ALE = mean ‖θ̂ − θ‖).",
        seeds.saturating_sub(1)
    );
    Ok(())
}
