//! The breakdown of C-RSU's γ̂ fit under forged beacons: a fraction f of the beacons
//! sent as one RSU carry an RSSI shifted by `--shift` dB (default +10); prints the error
//! of γ̂ at the RSUs that hear it, for the beacon-level MAD trimming alone
//! (`anchor_k: None`, the fit before issue 15) and for the default fit with the anchor
//! consistency test, against the fault-free default fit.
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
    let shift_db: f64 = match args.iter().position(|a| a == "--shift") {
        Some(i) => args.get(i + 1).ok_or("--shift needs a number")?.parse()?,
        None => 10.0,
    };
    let mad_only = cv2x_crsu_correct::Calibrator::new(cv2x_crsu_correct::CalibrationConfig {
        anchor_k: None,
        ..Default::default()
    })?;
    let base = Scenario::preset("elevated")?.with_road_length_m(600.0)?.with_vehicles(15)?.with_dt_s(0.5)?;
    let forger = RsuId::from(5);
    println!(
        "| forged fraction | shift (dB) | MAD trimming only: mean abs γ̂ error / worst | default (anchor test): mean / worst | fault-free mean abs error |"
    );
    println!("|---|---|---|---|---|");
    for fraction in [0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0] {
        let (mut sum, mut worst, mut clean_sum, mut n) = (0.0, 0.0_f64, 0.0, 0usize);
        let (mut sum_mad, mut worst_mad) = (0.0, 0.0_f64);
        for seed in 1..=runs {
            let mut s = base.clone();
            s.faults.forged_beacons.push(ForgedBeacons { rsu: forger, fraction, shift_db, onset_s: 0.0 });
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
            let cal_mad = mad_only.calibrate(&sim.nominal_deployment, &sim.beacons);
            for r in hearers {
                let truth = sim.rsu_truth.iter().find(|t| t.rsu == r).map(|t| t.gamma).ok_or("no truth")?;
                if let (Some(g), Some(g0), Some(gm)) = (cal.gamma(r), cal0.gamma(r), cal_mad.gamma(r)) {
                    sum_mad += (gm - truth).abs();
                    worst_mad = worst_mad.max((gm - truth).abs());
                    sum += (g - truth).abs();
                    clean_sum += (g0 - truth).abs();
                    worst = worst.max((g - truth).abs());
                    n += 1;
                }
            }
        }
        let n = n.max(1) as f64;
        println!(
            "| {fraction:.1} | {shift_db} | {:.3} / {worst_mad:.3} | {:.3} / {worst:.3} | {:.3} |",
            sum_mad / n,
            sum / n,
            clean_sum / n
        );
    }
    Ok(())
}
