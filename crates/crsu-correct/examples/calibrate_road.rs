//! Calibrates the RSUs of a simulated road whose path-loss exponent varies from RSU to
//! RSU, then applies the result to the deployment.
//!
//! Ten RSUs on both sides of a 14 m road (60 m spacing, the paper's Table II), each
//! hearing its 4 nearest neighbours 10 times with σ = 2 dB shadowing; the true
//! exponents range from 2.2 to 4.0 while the nominal one is 3.0. One RSU hears nobody
//! and falls back to the nominal exponent.
//!
//! Run with `cargo run -p cv2x-crsu-correct --example calibrate_road`.

use cv2x_crsu_correct::{CalibrationConfig, Calibrator, FitMethod};
use cv2x_rss_model::{Beacon, Deployment, LogDistance, Position, Rsu, RsuId};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let nominal = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
    let rsus: Vec<Rsu> = (0..10u32)
        .map(|i| Rsu {
            id: RsuId::from(i),
            position: Position::new(60.0 * f64::from(i % 5), if i < 5 { -8.0 } else { 8.0 }),
        })
        .collect();
    let mut deployment = Deployment::new(rsus.clone(), nominal)?;
    let true_gamma = |id: RsuId| 2.2 + 0.2 * f64::from(id.as_number().unwrap_or(0));

    // Each RSU but the last hears its 4 nearest neighbours 10 times (seeded).
    let mut rng = ChaCha8Rng::seed_from_u64(2023);
    let noise = Normal::new(0.0, nominal.sigma_db())?;
    let mut beacons = Vec::new();
    for rx in rsus.iter().take(9) {
        let mut others: Vec<&Rsu> = rsus.iter().filter(|o| o.id != rx.id).collect();
        others.sort_by(|a, b| {
            let d = |o: &Rsu| nalgebra::distance(&rx.position, &o.position);
            d(a).total_cmp(&d(b)).then(a.id.cmp(&b.id))
        });
        let truth = nominal.with_exponent(true_gamma(rx.id))?;
        for tx in others.iter().take(4) {
            let mean = truth.mean_rssi_dbm(nalgebra::distance(&rx.position, &tx.position));
            for k in 0..10 {
                let rssi_dbm = mean + noise.sample(&mut rng);
                beacons.push(Beacon { receiver: rx.id, sender: tx.id, time_s: f64::from(k), rssi_dbm });
            }
        }
    }

    let calibration = Calibrator::new(CalibrationConfig::default())?.calibrate(&deployment, &beacons);
    println!("{calibration}\n");
    let paper = Calibrator::new(CalibrationConfig { method: FitMethod::PaperAverage, ..Default::default() })?
        .calibrate(&deployment, &beacons);
    println!("{:>4} {:>6} {:>14} {:>14}", "rsu", "true", "LS (± se)", "Eq. 21 (± se)");
    for (ls, eq21) in calibration.rsus.iter().zip(&paper.rsus) {
        let se =
            |e: &cv2x_crsu_correct::RsuCalibration| e.std_error.map_or("nominal".to_owned(), |s| format!("{s:.3}"));
        println!(
            "{:>4} {:>6.2} {:>7.3} ± {:<5} {:>7.3} ± {:<5}",
            ls.rsu,
            true_gamma(ls.rsu),
            ls.gamma,
            se(ls),
            eq21.gamma,
            se(eq21)
        );
    }

    let set = calibration.apply(&mut deployment)?;
    println!("\napplied to {set} RSUs; RSU 9 keeps γ = {}", deployment.path_loss(RsuId::from(9)).exponent());
    Ok(())
}
