//! Which point of a non-unique optimum of Eq. 14 is closer to the truth: the max-gap
//! tie-break or the point each solver stops at.
//!
//! ```sh
//! cargo run --release -p cv2x-sdp-coarse --example tie_break -- [COUNT]
//! ```
//!
//! Instances: the paper's road (RSUs at y = −1 and y = 15, 60 m apart on each side, the
//! vehicle on the 14 m carriageway hearing its N nearest, N = 3…10, σ = 0…6 dB, per-reading
//! γ in [2, 4.5]; the road kind of `tests/common/crosscheck.rs`). For each rule it reports
//! the mean and RMS position error over all instances and over the instances where the
//! rules disagree by more than 10 cm (the flat optima).

#[path = "../tests/common/crosscheck.rs"]
mod family;

use cv2x_sdp_coarse::{Formulation, SdpConfig, SdpEstimator, TieBreak};

fn main() {
    let count: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let rules = [
        ("max_gap (dedicated)", Formulation::Dedicated, TieBreak::MaxGap),
        ("max_gap (Clarabel)", Formulation::SecondOrderCone, TieBreak::MaxGap),
        ("solver point (dedicated)", Formulation::Dedicated, TieBreak::SolverPoint),
        ("solver point (Clarabel)", Formulation::SecondOrderCone, TieBreak::SolverPoint),
    ];
    let estimators: Vec<SdpEstimator> = rules
        .iter()
        .map(|&(_, formulation, tie_break)| {
            SdpEstimator::new(SdpConfig { formulation, tie_break, ..SdpConfig::default() }).expect("valid")
        })
        .collect();
    let cases = (0..).map(|k| family::case(11, k)).filter(|c| c.kind == family::Kind::Road).take(count);
    let (mut all, mut flat) = (vec![(0.0, 0.0); rules.len()], vec![(0.0, 0.0); rules.len()]);
    let (mut n_all, mut n_flat) = (0usize, 0usize);
    for c in cases {
        let fixes: Option<Vec<_>> = estimators.iter().map(|e| e.solve(&c.epoch).ok()).collect();
        let Some(fixes) = fixes else { continue };
        let errors: Vec<f64> = fixes.iter().map(|f| nalgebra::distance(&f.position, &c.truth)).collect();
        let spread = fixes.iter().map(|f| nalgebra::distance(&f.position, &fixes[0].position)).fold(0.0, f64::max);
        n_all += 1;
        let is_flat = spread > 0.1;
        n_flat += usize::from(is_flat);
        for (i, e) in errors.iter().enumerate() {
            all[i].0 += e;
            all[i].1 += e * e;
            if is_flat {
                flat[i].0 += e;
                flat[i].1 += e * e;
            }
        }
    }
    println!("{n_all} road instances solved by every rule; {n_flat} with fixes more than 10 cm apart");
    println!("| rule | mean error, all (m) | RMS, all (m) | mean error, flat optima (m) | RMS, flat (m) |");
    println!("|---|---|---|---|---|");
    for (i, (name, _, _)) in rules.iter().enumerate() {
        let (na, nf) = (n_all.max(1) as f64, n_flat.max(1) as f64);
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} |",
            all[i].0 / na,
            (all[i].1 / na).sqrt(),
            flat[i].0 / nf,
            (flat[i].1 / nf).sqrt()
        );
    }
}
