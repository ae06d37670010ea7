//! The breakdown of C-RSU's γ̂ fit (MAD trimming, `cv2x-crsu-correct` defaults) under
//! forged beacons: a fraction f of the beacons sent as one RSU carry an RSSI shifted by
//! +10 dB; prints the error of γ̂ at the RSUs that hear it, against the fault-free fit.
//!
//! ```sh
//! cargo run --release -p cv2x-integrity --example crsu_breakdown -- --runs 20
//! ```

use cv2x_rss_model::RsuId;
use cv2x_scenario::{ForgedBeacons, Scenario, simulate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let runs: u64 = match args.iter().position(|a| a == "--runs") {
        Some(i) => args.get(i + 1).ok_or("--runs needs a number")?.parse()?,
        None => 10,
    };
    let base = Scenario::preset("elevated")?.with_road_length_m(600.0)?.with_vehicles(15)?.with_dt_s(0.5)?;
    let forger = RsuId::from(5);
    println!("| forged fraction | shift (dB) | mean abs γ̂ error at its hearers | worst | fault-free mean abs error |");
    println!("|---|---|---|---|---|");
    for fraction in [0.0, 0.1, 0.2, 0.3, 0.5, 1.0] {
        let (mut sum, mut worst, mut clean_sum, mut n) = (0.0, 0.0_f64, 0.0, 0usize);
        for seed in 1..=runs {
            let mut s = base.clone();
            s.faults.forged_beacons.push(ForgedBeacons { rsu: forger, fraction, shift_db: 10.0, onset_s: 0.0 });
            let clean = simulate(&base, seed)?;
            let sim = simulate(&s, seed)?;
            let hearers: Vec<RsuId> = sim
                .beacons
                .iter()
                .filter(|b| b.sender == forger)
                .map(|b| b.receiver)
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect();
            let cal = cv2x_crsu_correct::calibrate(&sim.nominal_deployment, &sim.beacons);
            let cal0 = cv2x_crsu_correct::calibrate(&clean.nominal_deployment, &clean.beacons);
            for r in hearers {
                let truth = sim.rsu_truth.iter().find(|t| t.rsu == r).map(|t| t.gamma).ok_or("no truth")?;
                if let (Some(g), Some(g0)) = (cal.gamma(r), cal0.gamma(r)) {
                    sum += (g - truth).abs();
                    clean_sum += (g0 - truth).abs();
                    worst = worst.max((g - truth).abs());
                    n += 1;
                }
            }
        }
        let n = n.max(1) as f64;
        println!("| {fraction:.1} | 10 | {:.3} | {worst:.3} | {:.3} |", sum / n, clean_sum / n);
    }
    Ok(())
}
