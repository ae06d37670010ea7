//! A plain loop of solves for profilers (the criterion bench is the timing reference):
//! `cargo run --release -p cv2x-sdp-coarse --example solve_loop -- N REPS [linf|l2|l1] [reuse|fresh]`,
//! e.g. under `valgrind --tool=callgrind` to count instructions per fix independently of
//! the machine's load.
//!
//! The snapshot: the vehicle at (25, 5) on the paper's road between RSUs alternating
//! sides every 30 m, fixed shadowing offsets, so every run solves the same problem.

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use cv2x_sdp_coarse::{Penalty, SdpConfig, SdpEstimator};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(Ok(3), |s| s.parse())?;
    let reps: u32 = args.get(1).map_or(Ok(1000), |s| s.parse())?;
    let penalty = match args.get(2).map(String::as_str) {
        None | Some("linf") => Penalty::LInf,
        Some("l2") => Penalty::L2,
        Some("l1") => Penalty::L1,
        Some(other) => return Err(format!("unknown penalty {other}").into()),
    };
    let reuse_solver = args.get(3).map(String::as_str) != Some("fresh");
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
    let v = Position::new(25.0, 5.0);
    let offsets = [1.5, -2.0, 0.7, 2.2, -1.1];
    let observations = (0..n)
        .map(|i| {
            let p = Position::new(30.0 * i as f64, if i % 2 == 0 { -1.0 } else { 15.0 });
            Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: p,
                rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&p, &v)) + offsets[i % offsets.len()],
                path_loss: model,
            }
        })
        .collect();
    let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations };
    let est = SdpEstimator::new(SdpConfig { penalty, reuse_solver, ..SdpConfig::default() })?;
    let start = std::time::Instant::now();
    let mut iterations = 0;
    for _ in 0..reps {
        iterations += est.solve(std::hint::black_box(&epoch))?.iterations;
    }
    println!(
        "N={n} {} {}: {:?} per fix, {:.1} iterations",
        penalty.name(),
        if reuse_solver { "reuse" } else { "fresh" },
        start.elapsed() / reps,
        f64::from(iterations) / f64::from(reps)
    );
    Ok(())
}
