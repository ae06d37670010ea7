//! The experiments of SPEC §8: which scenarios, which methods, how many runs.
//!
//! Every number here is a documented default of the reproduction, not a value chosen to
//! match the paper's results: Table III uses the paper's 100 runs per case; the sweeps
//! of Fig. 5–8 use fewer runs on a shorter road to keep the default job under 15 minutes
//! on the 2-core build machine (see `docs/reproduction.md`).

use anyhow::Result;
use cv2x_rss_model::MethodId as Method;
use cv2x_scenario::{GeometryLocation, Scenario, Trajectory};

/// The paper's four environments, (i)–(iv), by preset name.
pub const ENVIRONMENTS: [(&str, &str); 4] = [
    ("elevated", "(i) elevated road"),
    ("urban_forest", "(ii) urban forest"),
    ("skyscrapers", "(iii) skyscrapers"),
    ("tunnel", "(iv) tunnel"),
];

/// One scenario of an experiment, run `runs` times with every method of the experiment.
#[derive(Debug, Clone)]
pub struct Case {
    /// A stable key, unique within the experiment (part of the seed).
    pub key: String,
    /// The label in tables and legends.
    pub label: String,
    /// The x value of the case in a sweep figure.
    pub x: f64,
    /// The scenario.
    pub scenario: Scenario,
}

/// One experiment: a table or figure of the paper.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Its name (`table3`, `fig5`, …), as `--only` takes it.
    pub name: &'static str,
    /// What it reproduces.
    pub title: &'static str,
    /// The x axis of a sweep figure, `None` for a table.
    pub x_label: Option<&'static str>,
    /// The scenarios.
    pub cases: Vec<Case>,
    /// The methods, in table order.
    pub methods: Vec<Method>,
    /// Monte-Carlo runs per case.
    pub runs: u32,
    /// Whether the Cramér–Rao bounds are computed (Table III).
    pub bounds: bool,
    /// Whether errors are also binned along the road (Fig. 4).
    pub along_road: bool,
}

/// Every experiment's name, in run order.
pub const NAMES: [&str; 9] =
    ["table3", "fig5", "fig6", "fig7", "fig8-sigma", "fig8-range", "fig8-spacing", "timing", "integrity"];

/// The run-count and road-length settings of a reproduction.
#[derive(Debug, Clone, Copy)]
pub struct Scale {
    /// Runs per Table III case.
    pub table_runs: u32,
    /// Runs per sweep case (Fig. 5–8).
    pub sweep_runs: u32,
    /// Road length of Table III (m).
    pub table_road_m: f64,
    /// Road length of the sweeps (m).
    pub sweep_road_m: f64,
    /// Observation time of the static Fig. 6 vehicles (s).
    pub static_s: f64,
}

impl Scale {
    /// The default reproduction.
    pub fn full() -> Self {
        Scale { table_runs: 100, sweep_runs: 20, table_road_m: 2000.0, sweep_road_m: 1000.0, static_s: 60.0 }
    }

    /// `--quick`: a smoke-sized reproduction for CI.
    pub fn quick() -> Self {
        Scale { table_runs: 2, sweep_runs: 1, table_road_m: 300.0, sweep_road_m: 700.0, static_s: 5.0 }
    }

    /// These settings with every run count replaced by `runs`.
    pub fn with_runs(mut self, runs: u32) -> Self {
        self.table_runs = runs;
        self.sweep_runs = runs;
        self
    }
}

/// The methods of the sweeps: Table III without GRNN-UKF and CF-LS-UKF, which the paper
/// also leaves out of Fig. 4–8 after their failure in (iii) and (iv), plus
/// CV2X-LOCA-tuned, CV2X-LOCA-authors, and the raw-RSS tracker without and with the road
/// (the default method of `localize`, and what a map adds to it).
fn sweep_methods() -> Vec<Method> {
    let mut m: Vec<Method> =
        Method::TABLE_III.into_iter().filter(|m| !matches!(m, Method::GrnnUkf | Method::CfLsUkf)).collect();
    m.extend([Method::Cv2xLocaTuned, Method::Cv2xLocaAuthors, Method::Cv2xLocaRss, Method::Cv2xLocaRssRoad]);
    m
}

/// Table III's methods, CV2X-LOCA with the tuned and the authors' settings, and the
/// ablations.
fn table_methods() -> Vec<Method> {
    Method::selectable().collect()
}

fn environment(name: &str, road_m: f64) -> Result<Scenario> {
    Ok(Scenario::preset(name)?.with_road_length_m(road_m)?)
}

/// Builds one experiment at a scale.
type Builder = fn(Scale) -> Result<Experiment>;

/// The builder of each experiment, in the order of [`NAMES`].
const BUILDERS: [(&str, Builder); 9] = [
    ("table3", table3),
    ("fig5", fig5),
    ("fig6", fig6),
    ("fig7", fig7),
    ("fig8-sigma", fig8_sigma),
    ("fig8-range", fig8_range),
    ("fig8-spacing", fig8_spacing),
    ("timing", timing),
    ("integrity", integrity),
];

/// Builds the experiments named in `only` (all if empty).
pub fn experiments(scale: Scale, only: &[String]) -> Result<Vec<Experiment>> {
    for o in only {
        anyhow::ensure!(NAMES.contains(&o.as_str()), "unknown experiment `{o}`; known: {}", NAMES.join(", "));
    }
    let wanted = |n: &str| only.is_empty() || only.iter().any(|o| o == n);
    BUILDERS.iter().filter(|(name, _)| wanted(name)).map(|(_, build)| build(scale)).collect()
}

/// One case per value of a swept setting, on environment (i) with the sweeps' road.
fn sweep_cases(
    scale: Scale,
    values: &[f64],
    key: impl Fn(f64) -> String,
    label: impl Fn(f64) -> String,
    setting: impl Fn(Scenario, f64) -> Result<Scenario>,
) -> Result<Vec<Case>> {
    values
        .iter()
        .map(|&v| {
            Ok(Case {
                key: key(v),
                label: label(v),
                x: v,
                scenario: setting(environment("elevated", scale.sweep_road_m)?, v)?,
            })
        })
        .collect()
}

fn table3(scale: Scale) -> Result<Experiment> {
    let mut cases = Vec::new();
    for speed in [25.0, 100.0] {
        for (env, label) in ENVIRONMENTS {
            cases.push(Case {
                key: format!("{env}@{speed}"),
                label: format!("{label}, {speed} km/h"),
                x: speed,
                scenario: environment(env, scale.table_road_m)?.with_speed_kmh(speed)?,
            });
        }
    }
    Ok(Experiment {
        name: "table3",
        title: "Table III: localization performance by environment and speed (with Fig. 4, the CDFs and the ablations)",
        x_label: None,
        cases,
        methods: table_methods(),
        runs: scale.table_runs,
        bounds: true,
        along_road: true,
    })
}

fn fig5(scale: Scale) -> Result<Experiment> {
    let cases = sweep_cases(
        scale,
        &[3.6, 10.0, 25.0, 50.0, 75.0, 100.0, 125.0],
        |v| format!("v{v}"),
        |v| format!("{v} km/h"),
        |s, v| Ok(s.with_speed_kmh(v)?),
    )?;
    Ok(sweep("fig5", "Fig. 5: ALE vs vehicle speed, environment (i)", "speed (km/h)", cases, scale))
}

fn fig6(scale: Scale) -> Result<Experiment> {
    let cases = [
        (GeometryLocation::Centroid, "(i) centroid"),
        (GeometryLocation::NearRsu, "(ii) near one RSU"),
        (GeometryLocation::OutsideHull, "(iii) outside the hull"),
    ]
    .into_iter()
    .enumerate()
    .map(|(i, (location, label))| {
        Ok(Case {
            key: format!("{location:?}"),
            label: label.to_owned(),
            x: i as f64 + 1.0,
            scenario: environment("elevated", scale.sweep_road_m)?
                .with_trajectory(Trajectory::Geometry { location, duration_s: scale.static_s })?,
        })
    })
    .collect::<Result<Vec<_>>>()?;
    Ok(sweep("fig6", "Fig. 6: ALE at three vehicle–RSU geometries, environment (i)", "location", cases, scale))
}

fn fig7(scale: Scale) -> Result<Experiment> {
    let cases = [
        (Trajectory::straight(25.0), "(i) no lane change"),
        (Trajectory::right_to_left(25.0), "(ii) right to left"),
        (Trajectory::left_to_right(25.0), "(iii) left to right"),
    ]
    .into_iter()
    .enumerate()
    .map(|(i, (t, label))| {
        Ok(Case {
            key: format!("traj{i}"),
            label: label.to_owned(),
            x: i as f64 + 1.0,
            scenario: environment("elevated", scale.sweep_road_m)?.with_trajectory(t)?,
        })
    })
    .collect::<Result<Vec<_>>>()?;
    Ok(sweep("fig7", "Fig. 7: ALE for three trajectories, environment (i), 25 km/h", "trajectory", cases, scale))
}

fn fig8_sigma(scale: Scale) -> Result<Experiment> {
    let cases = sweep_cases(
        scale,
        &[2.0, 3.0, 4.0, 5.0, 6.0],
        |s| format!("sigma{s}"),
        |s| format!("σ = {s} dB"),
        |sc, s| Ok(sc.with_sigma_db(s)?),
    )?;
    Ok(sweep("fig8-sigma", "Fig. 8a: ALE vs shadowing σ, environment (i)", "σ (dB)", cases, scale))
}

fn fig8_range(scale: Scale) -> Result<Experiment> {
    let cases = sweep_cases(
        scale,
        &[60.0, 120.0, 180.0, 240.0, 300.0],
        |r| format!("range{r}"),
        |r| format!("range {r} m"),
        |s, r| Ok(s.with_hearing(None, Some(r))?),
    )?;
    Ok(sweep(
        "fig8-range",
        "Fig. 8b: ALE vs communication range (all RSUs in range heard), environment (i)",
        "communication range (m)",
        cases,
        scale,
    ))
}

fn fig8_spacing(scale: Scale) -> Result<Experiment> {
    let cases = sweep_cases(
        scale,
        &[30.0, 60.0, 90.0, 120.0, 150.0, 180.0, 210.0],
        |d| format!("spacing{d}"),
        |d| format!("spacing {d} m"),
        |s, d| Ok(s.with_rsu_spacing_m(d)?),
    )?;
    Ok(sweep("fig8-spacing", "Fig. 8c: ALE vs RSU spacing dr1, environment (i)", "RSU spacing (m)", cases, scale))
}

/// Not a Monte-Carlo experiment: handled by the timing module.
fn timing(_: Scale) -> Result<Experiment> {
    Ok(Experiment {
        name: "timing",
        title: "§VI: time per fix of every method (in-process measurement)",
        x_label: None,
        cases: Vec::new(),
        methods: table_methods(),
        runs: 0,
        bounds: false,
        along_road: false,
    })
}

/// The integrity table of issue 15: its own harness (`super::integrity`), so no cases
/// or methods here.
fn integrity(_: Scale) -> Result<Experiment> {
    Ok(Experiment {
        name: super::integrity::NAME,
        title: "Issue 15: fault detection, exclusion and protection levels under faulty and spoofed RSUs",
        x_label: None,
        cases: Vec::new(),
        methods: Vec::new(),
        runs: 0,
        bounds: false,
        along_road: false,
    })
}

fn sweep(name: &'static str, title: &'static str, x_label: &'static str, cases: Vec<Case>, scale: Scale) -> Experiment {
    Experiment {
        name,
        title,
        x_label: Some(x_label),
        cases,
        methods: sweep_methods(),
        runs: scale.sweep_runs,
        bounds: false,
        along_road: false,
    }
}

/// The seed of run `run` of case `case_key` of experiment `experiment`: FNV-1a of the
/// key mixed with the run index by SplitMix64, so seeds are stable across versions,
/// independent of run order, and distinct between cases.
pub fn seed(experiment: &str, case_key: &str, run: u32) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in experiment.bytes().chain([b'/']).chain(case_key.bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut z = h.wrapping_add(u64::from(run).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_between_runs_cases_and_experiments_and_are_stable() {
        let a = seed("table3", "tunnel@25", 0);
        assert_eq!(a, seed("table3", "tunnel@25", 0));
        assert_ne!(a, seed("table3", "tunnel@25", 1));
        assert_ne!(a, seed("table3", "tunnel@100", 0));
        assert_ne!(a, seed("fig5", "tunnel@25", 0));
    }

    #[test]
    fn every_experiment_builds_and_unknown_names_are_rejected() {
        let all = experiments(Scale::quick(), &[]).unwrap();
        assert_eq!(all.iter().map(|e| e.name).collect::<Vec<_>>(), NAMES);
        assert_eq!(all[0].cases.len(), 8);
        // Table III's twelve, CV2X-LOCA-tuned, -authors, -RSS, -RSS-road and the three
        // ablations; the sweeps: Table III's ten of the figures and those four.
        assert_eq!(all[0].methods.len(), 19);
        assert_eq!(all[1].methods.len(), 14);
        assert!(all[1].methods.contains(&Method::Cv2xLocaRssRoad));
        assert!(experiments(Scale::quick(), &["fig9".to_owned()]).is_err());
    }
}
