//! Coarse fixes along a simulated road: `cargo run --release -p cv2x-sdp-coarse --example coarse_fix`.
//!
//! RSUs stand on both sides of a 14 m wide road every 60 m (1 m from the edges, as in
//! the paper's Table II); a vehicle drives along lane 2 and hears the three nearest RSUs
//! with σ = 2 dB log-normal shadowing. Each snapshot is solved with the three penalties;
//! the table shows the error, the relaxation gap and the bounds of Remark 4.

use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use cv2x_sdp_coarse::{Penalty, SdpConfig, SdpEstimator};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
    let rsus: Vec<Position> = (0..8)
        .flat_map(|k| [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k) + 30.0, 15.0)])
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(2023);
    let shadowing = Normal::new(0.0, model.sigma_db())?;
    let estimators = [Penalty::LInf, Penalty::L2, Penalty::L1]
        .map(|p| SdpEstimator::new(SdpConfig::with_penalty(p)).map(|e| (p, e)))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;

    println!(
        "{:>6} {:>5} {:>9} {:>11} {:>9} {:>9} {:>6}",
        "x (m)", "f", "error (m)", "gap (m²)", "f(μ̂)", "f at fix", "iters"
    );
    for step in 0..12 {
        let vehicle = Position::new(100.0 + 25.0 * f64::from(step), 5.25);
        let mut near: Vec<(usize, f64)> = rsus.iter().map(|p| nalgebra::distance(p, &vehicle)).enumerate().collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        let observations = near[..3]
            .iter()
            .map(|&(i, d)| Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: rsus[i],
                rssi_dbm: model.mean_rssi_dbm(d) + shadowing.sample(&mut rng),
                path_loss: model,
            })
            .collect();
        let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.1 * f64::from(step), observations };
        for (penalty, est) in &estimators {
            let fix = est.solve(&epoch)?;
            println!(
                "{:>6.1} {:>5} {:>9.2} {:>11.3e} {:>9.4} {:>9.4} {:>6}",
                vehicle.x,
                penalty.name(),
                nalgebra::distance(&fix.position, &vehicle),
                fix.relaxation_gap_m2,
                fix.lower_bound,
                fix.objective_at_fix,
                fix.iterations
            );
        }
    }
    Ok(())
}
