//! `cv2x-loca simulate`: run a scenario (a built-in preset or a TOML file) and write the
//! RSU table, the vehicle and RSU logs, the beacons, the truth and the resolved scenario.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::output::{Output, refuse_inputs_as_outputs};

use cv2x_scenario::{DtPreset, Footprint, Scenario};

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
    /// Refuse a run that would hold more than this much memory (MiB), before
    /// allocating anything.
    #[arg(long, value_name = "MIB", default_value_t = 4096)]
    pub memory_budget_mib: u64,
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
    // The scenario file may not be one of the files the run writes.
    let outputs: Vec<(String, PathBuf)> = cv2x_scenario::io::OUTPUT_FILES
        .iter()
        .chain([&cv2x_scenario::io::FAULT_TRUTH_FILE])
        .map(|n| (format!("--out {}", args.out.display()), args.out.join(n)))
        .collect();
    let outputs: Vec<(&str, &Path)> = outputs.iter().map(|(f, p)| (f.as_str(), p.as_path())).collect();
    refuse_inputs_as_outputs(&outputs, &[("--scenario", Path::new(&args.scenario))])?;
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
    let budget = args.memory_budget_mib.checked_mul(1 << 20).filter(|&b| b > 0).ok_or_else(|| {
        anyhow::anyhow!("--memory-budget-mib must be within [1, {}], got {}", u64::MAX >> 20, args.memory_budget_mib)
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("--out {}: cannot create the directory", args.out.display()))?;
    let footprint = Footprint::of(&s)?;
    footprint.check(budget).map_err(|e| anyhow::anyhow!("{e} (--memory-budget-mib {})", args.memory_budget_mib))?;
    let sim = cv2x_scenario::simulate_with_budget(&s, args.seed, budget)?;
    // Each file is written atomically: an interrupted or failed run leaves the earlier
    // file of that name, never a truncated one.
    let mut paths = Vec::new();
    // Every file of the run, the fault truth included when the scenario injects faults.
    for name in sim.output_files() {
        let path = args.out.join(name);
        let mut file = Output::create(&path)?;
        sim.write_output(name, &mut file).with_context(|| format!("writing {}", path.display()))?;
        file.commit()?;
        paths.push(path);
    }
    let mut out = crate::output::stdout();
    writeln!(
        out,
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
    )?;
    for p in paths {
        writeln!(out, "  wrote {}", p.display())?;
    }
    Ok(())
}
