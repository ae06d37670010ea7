//! Issue 16's question: how the authors' per-step process noise (their code's T = 1 s)
//! is carried to the paper's Δt = 0.1 s matters or not. Runs CV2X-LOCA-authors with `Q`
//! added as printed once per step (`HeldPerStep`, the default) and scaled with Δt as a
//! continuous white-noise acceleration (`ScaledWithDt`) on the Table III cases, the
//! same snapshots for both, and prints the paper-convention ALE and RMSE.
//!
//! ```sh
//! cargo run --release -p cv2x-loca --example authors_q -- 100
//! ```

use std::sync::Arc;

use cv2x_loca::tracking::AuthorsProcessNoise;
use cv2x_loca::{Localizer, MethodContext, PipelineConfig};
use cv2x_metrics::{PairedError, metrics, pair};
use cv2x_scenario::{Scenario, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: u64 = std::env::args().nth(1).map_or(Ok(20), |a| a.parse())?;
    let carries =
        [("held per step", AuthorsProcessNoise::HeldPerStep), ("scaled with Δt", AuthorsProcessNoise::ScaledWithDt)];
    println!("CV2X-LOCA-authors, {runs} runs per case, paper convention (ALE / RMSE, m)\n");
    println!("| case | Q held per step | Q scaled with Δt |\n|---|---|---|");
    for speed in [25.0, 100.0] {
        for env in ["elevated", "urban_forest", "skyscrapers", "tunnel"] {
            let scenario = Scenario::preset(env)?.with_speed_kmh(speed)?;
            let mut pooled: Vec<Vec<PairedError>> = vec![Vec::new(); carries.len()];
            for run in 0..runs {
                let sim = simulate(&scenario, 16_000 + run)?;
                let context = MethodContext::new(
                    sim.nominal_deployment.clone(),
                    Arc::new(sim.beacons.clone()),
                    Default::default(),
                );
                for (k, (_, carry)) in carries.iter().enumerate() {
                    let localizer = Localizer::pipeline(PipelineConfig::authors_with(*carry))?;
                    let track = localizer.prepare(&context)?.localize(&sim.snapshots)?;
                    pooled[k].extend(pair(&track.points, &sim.truth).pairs);
                }
            }
            let cells: Vec<String> = pooled
                .iter()
                .map(|p| metrics(p).map(|m| format!("{:.2} / {:.2}", m.paper.ale_m, m.paper.rmse_m)))
                .collect::<Result<_, _>>()?;
            println!("| {env}, {speed} km/h | {} | {} |", cells[0], cells[1]);
        }
    }
    Ok(())
}
