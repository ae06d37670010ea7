//! The §VI comparison of computing time: the time per fix of every method, measured in
//! process on a simulated log (environment (i), 25 km/h, N = 3 and N = 6 RSUs heard).
//!
//! This is wall-clock time on the machine that runs the job, so it is not part of the
//! deterministic state, of the shards or of `--check`. The criterion benchmarks in
//! `benches/` are the reference measurements (`docs/performance.md`).

use std::fmt::Write as _;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use cv2x_baselines::{GroundTruth, MethodInputs, RangeCalibration};
use cv2x_loca::MethodContext;
use cv2x_rss_model::MethodId as Method;
use cv2x_scenario::{Scenario, simulate};

/// Repetitions per method; the fastest is reported (the least disturbed by other load).
const REPEATS: usize = 3;

/// Measures every method; returns (Markdown, CSV).
pub fn measure(road_m: f64) -> Result<(String, String)> {
    let mut rows: Vec<(Method, [f64; 2])> =
        Method::selectable().filter(|m| *m != Method::Cv2xLocaAuthors).map(|m| (m, [f64::NAN; 2])).collect();
    for (col, n) in [3u32, 6].into_iter().enumerate() {
        let scenario = Scenario::preset("elevated")?.with_road_length_m(road_m)?.with_hearing(Some(n), None)?;
        let sim = simulate(&scenario, 20_230_401)?;
        let pairs = sim.scenario.calibration_pairs(1)?;
        let inputs = MethodInputs {
            truth: Some(Arc::new(GroundTruth::from_samples(
                sim.truth.iter().map(|t| (t.vehicle, t.time_s, t.position)),
                1e-3,
            )?)),
            calibration: Some(Arc::new(RangeCalibration::new(pairs)?)),
        };
        let beacons = Arc::new(sim.beacons.clone());
        // A fresh context per repetition: a context keeps its C-RSU calibrations, and the
        // time per instant includes the method's stage 3, as it always has.
        let context = || MethodContext::new(sim.nominal_deployment.clone(), Arc::clone(&beacons), inputs.clone());
        let epochs = sim.snapshots.len().max(1) as f64;
        for (m, times) in &mut rows {
            let mut best = f64::INFINITY;
            for _ in 0..REPEATS {
                let context = context();
                let t = Instant::now();
                let out = super::runner::localizer(*m, &sim)?.prepare(&context)?.localize(&sim.snapshots)?;
                std::hint::black_box(out);
                best = best.min(t.elapsed().as_secs_f64());
            }
            times[col] = best / epochs * 1e6;
        }
    }
    let machine = format!(
        "{} logical CPUs, {} {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        std::env::consts::OS,
        std::env::consts::ARCH
    );
    let mut md = format!(
        "# §VI: time per fix\n\nIn-process wall-clock time per instant (µs; best of {REPEATS}), one vehicle on a \
         {road_m} m road of environment (i) at 25 km/h, Δt = 0.1 s, measured on this machine ({machine}). Includes the \
         C-RSU calibration of the pipeline variants. The paper reports 8.26, 9.42 and 11.28 ms for SDP-LSRE, \
         SDP-ML-KF and CV2X-LOCA in MATLAB + CVX. The criterion benchmarks (`cargo bench -p cv2x-loca-benches`) are \
         the reference figures (docs/performance.md).\n\n| Method | N = 3 (µs/fix) | N = 6 (µs/fix) |\n|---|---:|---:|\n"
    );
    let mut csv = String::from("method,us_per_fix_n3,us_per_fix_n6\n");
    for (m, t) in &rows {
        let _ = writeln!(md, "| {} | {:.1} | {:.1} |", m.name(), t[0], t[1]);
        let _ = writeln!(csv, "{},{:.3},{:.3}", m.name(), t[0], t[1]);
    }
    Ok((md, csv))
}
