//! Simulates one of the paper's environments and writes the logs, the truth and the
//! resolved scenario into a directory, then prints a few facts about the run.
//!
//! ```text
//! cargo run -p cv2x-scenario --example simulate -- [preset] [speed_kmh] [seed] [out_dir]
//! ```
//! Defaults: `elevated`, 25 km/h, seed 1, `target/scenario-example`.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let preset = args.next().unwrap_or_else(|| "elevated".to_owned());
    let speed: f64 = args.next().map_or(Ok(25.0), |s| s.parse())?;
    let seed: u64 = args.next().map_or(Ok(1), |s| s.parse())?;
    let out = args.next().map_or_else(|| PathBuf::from("target/scenario-example"), PathBuf::from);

    let scenario = cv2x_scenario::Scenario::load(&preset)?.with_speed_kmh(speed)?;
    let sim = cv2x_scenario::simulate(&scenario, seed)?;
    sim.write_dir(&out)?;

    let locatable = sim.snapshots.iter().filter(|s| s.is_locatable()).count();
    println!("{} at {speed} km/h, seed {seed} → {}", scenario.name, out.display());
    println!(
        "  {} RSUs, {} instants, {} snapshots ({locatable} with ≥ 3 RSUs)",
        sim.rsus.len(),
        sim.truth.len(),
        sim.snapshots.len()
    );
    println!(
        "  {} vehicle-log rows, {} RSU-log rows, {} beacons",
        sim.vehicle_log.len(),
        sim.rsu_log.len(),
        sim.beacons.len()
    );
    let gammas: Vec<f64> = sim.rsu_truth.iter().map(|t| t.gamma).collect();
    let (lo, hi) = gammas.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &g| (l.min(g), h.max(g)));
    println!("  nominal γ = {}, true γᵢ ∈ [{lo:.3}, {hi:.3}]", scenario.environment.gamma);
    Ok(())
}
