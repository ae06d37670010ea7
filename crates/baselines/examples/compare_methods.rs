//! Every Table III baseline on one simulated drive: environment (i) of the paper at
//! 25 km/h on a 600 m stretch, each method built from the registry by name and driven as
//! a tracker over the snapshots; prints the ALE (standard convention) and how many
//! instants got no position.
//!
//! Run with `cargo run --release -p cv2x-baselines --example compare_methods`.

use std::sync::Arc;

use cv2x_baselines::{GroundTruth, MethodInputs, RangeCalibration, baselines};
use cv2x_rss_model::{Tracker, bounds};
use cv2x_scenario::{Scenario, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = Scenario::preset("elevated")?.with_road_length_m(600.0)?;
    let sim = simulate(&scenario, 1)?;
    let inputs = MethodInputs {
        truth: Some(Arc::new(GroundTruth::from_samples(
            sim.truth.iter().map(|t| (t.vehicle, t.time_s, t.position)),
            GroundTruth::DEFAULT_TOLERANCE_S,
        )?)),
        calibration: Some(Arc::new(RangeCalibration::new(scenario.calibration_pairs(1)?)?)),
    };
    let truth = sim.truth_of(sim.vehicles[0]);
    let mut crlb = (0.0, 0usize);
    let truth_at = |time_s: f64| truth.iter().find(|t| (t.time_s - time_s).abs() < 1e-3);
    for s in &sim.snapshots {
        let epoch = sim.true_deployment.resolve(s)?;
        let Some(t) = truth_at(s.time_s) else { continue };
        if let Ok(b) = bounds::crlb(t.position, bounds::epoch_links(&epoch)) {
            crlb = (crlb.0 + b.mse_m2(), crlb.1 + 1);
        }
    }
    println!("{} instants; single-fix CRLB (RMSE) {:.2} m\n", sim.snapshots.len(), (crlb.0 / crlb.1 as f64).sqrt());
    println!("{:10}  {:>8}  {:>9}", "method", "ALE (m)", "no fix");
    for method in baselines() {
        let mut tracker = cv2x_baselines::build(method, &inputs)?;
        let (mut sum, mut n, mut failed) = (0.0, 0usize, 0usize);
        for s in &sim.snapshots {
            let epoch = sim.nominal_deployment.resolve(s)?;
            let Some(t) = truth_at(s.time_s) else { continue };
            match tracker.step(&epoch) {
                Ok(e) => {
                    sum += nalgebra::distance(&e.position, &t.position);
                    n += 1;
                }
                Err(_) => failed += 1,
            }
        }
        let oracle = if method.info().is_oracle() { " (oracle)" } else { "" };
        println!("{:10}  {:8.2}  {failed:9}{oracle}", method.name(), sum / n.max(1) as f64);
    }
    Ok(())
}
