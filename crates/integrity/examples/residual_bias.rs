//! The mean normalised residual of each heard RSU along a lane-0 drive past staggered
//! RSUs (the integrity table's layout: every 30 m, alternating sides 1 m off a 14 m road,
//! the three nearest heard, σ = 2 dB plus the averaged 0.5 dB receiver noise), over 4000
//! noise draws per position: as the ML fix gives it, and less its second-order expected
//! value (`MlFix::curvature_bias`, what the per-RSU monitor subtracts). The fix is
//! started at the truth, so the figures are the estimator's, not a start's.
//!
//! ```sh
//! cargo run --release -p cv2x-integrity --example residual_bias
//! ```

use cv2x_integrity::ml_fix;
use cv2x_rss_model::{LogDistance, Observation, Position, RsuId};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const DRAWS: usize = 4000;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0)?;
    let rsus: Vec<Position> =
        (0..12).map(|i| Position::new(30.0 * f64::from(i), if i % 2 == 0 { -1.0 } else { 15.0 })).collect();
    let extra_noise_db = 0.5;
    let sigma = (2.0f64.powi(2) + extra_noise_db * extra_noise_db).sqrt();
    let noise = Normal::new(0.0, sigma)?;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    println!("x (m): per heard RSU, distance (m), mean z of the ML fix, mean z less its curvature bias");
    for step in 0..13 {
        let p = Position::new(120.0 + 5.0 * f64::from(step), 1.75);
        let mut near: Vec<usize> = (0..rsus.len()).collect();
        near.sort_by(|&a, &b| nalgebra::distance(&rsus[a], &p).total_cmp(&nalgebra::distance(&rsus[b], &p)));
        near.truncate(3);
        let (mut raw, mut corrected, mut n) = ([0.0; 3], [0.0; 3], 0usize);
        for _ in 0..DRAWS {
            let obs: Vec<Observation> = near
                .iter()
                .map(|&i| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&rsus[i], &p)) + noise.sample(&mut rng),
                    path_loss: model,
                })
                .collect();
            let refs: Vec<&Observation> = obs.iter().collect();
            if let Ok(f) = ml_fix(&refs, p, extra_noise_db, 20) {
                for k in 0..3 {
                    raw[k] += f.normalized[k];
                    corrected[k] += f.normalized[k] - f.curvature_bias[k];
                }
                n += 1;
            }
        }
        let cells: Vec<String> = (0..3)
            .map(|k| {
                let d = nalgebra::distance(&rsus[near[k]], &p);
                format!("RSU {} d {d:.1}: {:+.3} / {:+.3}", near[k], raw[k] / n as f64, corrected[k] / n as f64)
            })
            .collect();
        println!("x {:.0}: {}", p.x, cells.join(" | "));
    }
    Ok(())
}
