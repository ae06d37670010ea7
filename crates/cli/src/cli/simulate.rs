//! `cv2x-loca simulate`: run a scenario (a built-in preset or a TOML file) and write the
//! RSU table, the vehicle and RSU logs, the beacons, the truth and the resolved scenario.

use std::path::PathBuf;

use cv2x_scenario::{DtPreset, Scenario};

/// The named sampling intervals.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum DtPresetArg {
    /// Δt = 0.1 s (Table II).
    Paper,
    /// Δt = 1.0 s (the authors' released demo data).
    Demo,
}

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// A preset name (elevated, urban_forest, skyscrapers, tunnel) or a scenario TOML file.
    #[arg(long, value_name = "PRESET|FILE")]
    pub scenario: String,
    /// Override the vehicle speed (km/h).
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub speed_kmh: Option<f64>,
    /// Seed of the run (the run is a pure function of scenario and seed).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Override the sampling interval with a named preset.
    #[arg(long, value_enum)]
    pub dt_preset: Option<DtPresetArg>,
    /// Override the road length (m).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub road_length_m: Option<f64>,
    /// Override the number of vehicles.
    #[arg(long, value_name = "COUNT")]
    pub vehicles: Option<u32>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Runs `simulate`.
///
/// # Errors
/// An unknown preset, an unreadable or invalid scenario file (with its line), an invalid
/// override, or a failure to write the output.
pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    // Load errors already name the preset (with the valid names), the file, or the line.
    let mut s = Scenario::load(&args.scenario)?;
    if let Some(v) = args.speed_kmh {
        s = s.with_speed_kmh(v)?;
    }
    if let Some(dt) = args.dt_preset {
        s = s.with_dt_preset(match dt {
            DtPresetArg::Paper => DtPreset::Paper,
            DtPresetArg::Demo => DtPreset::Demo,
        });
    }
    if let Some(l) = args.road_length_m {
        s = s.with_road_length_m(l)?;
    }
    if let Some(n) = args.vehicles {
        s = s.with_vehicles(n)?;
    }
    let sim = cv2x_scenario::simulate(&s, args.seed)?;
    let paths = sim.write_dir(&args.out)?;
    println!(
        "simulated `{}` (seed {}): {} RSUs, {} vehicle(s), {} instants, {} snapshots, {} vehicle-log / {} RSU-log rows, {} beacons",
        s.name,
        args.seed,
        sim.rsus.len(),
        sim.vehicles.len(),
        sim.truth.len(),
        sim.snapshots.len(),
        sim.vehicle_log.len(),
        sim.rsu_log.len(),
        sim.beacons.len()
    );
    for p in paths {
        println!("  wrote {}", p.display());
    }
    Ok(())
}
