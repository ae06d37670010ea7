//! CV2X-LOCA end to end on a simulated drive, with the paper's settings and with the
//! tuned ones, beside the coarse fixes alone: environment (i) at 25 km/h over the whole
//! 2000 m road of Table II.
//!
//! Run with `cargo run --release -p cv2x-loca --example localize_simulated`.

use cv2x_loca::scenario::{Scenario, TrackPoint, metrics, pair, simulate};
use cv2x_loca::{Pipeline, PipelineConfig, Variant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sim = simulate(&Scenario::preset("elevated")?, 1)?;
    println!("environment (i), 25 km/h, {} instants\n", sim.snapshots.len());
    println!("{:22} {:>10} {:>10} {:>15}", "pipeline", "ALE (m)", "RMSE (m)", "paper ALE (m)");
    for (name, config) in [
        ("SDP + C-RSU (coarse)", PipelineConfig::paper().with_variant(Variant::SdpCrsu)),
        ("CV2X-LOCA, paper", PipelineConfig::paper()),
        ("CV2X-LOCA, tuned", PipelineConfig::tuned()),
    ] {
        let pipeline = Pipeline::new(config)?;
        let corrected = pipeline.correct(&sim.nominal_deployment, &sim.beacons)?;
        let track = pipeline.localize(&corrected, &sim.snapshots)?;
        let points: Vec<TrackPoint> = track
            .points
            .iter()
            .map(|p| TrackPoint { mac: p.mac, time_s: p.estimate.time_s, position: p.estimate.position })
            .collect();
        let m = metrics::metrics(&pair(&points, &sim.truth).pairs)?;
        println!("{name:22} {:10.2} {:10.2} {:15.2}", m.standard.ale_m, m.standard.rmse_m, m.paper.ale_m);
    }
    Ok(())
}
