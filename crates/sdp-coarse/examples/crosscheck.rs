//! The large cross-check of the dedicated solver against Clarabel (the test
//! `tests/crosscheck.rs` runs the first few thousand instances of the same family).
//!
//! ```sh
//! cargo run --release -p cv2x-sdp-coarse --example crosscheck -- [COUNT] [SEED] [PENALTY] [TOLERANCE] [max_gap|solver_point]
//! ```
//!
//! For every instance (N = 3…10, σ = 0…6 dB, inside/outside the hull, nearly collinear
//! RSUs, the paper's road, a quarter in UTM-sized coordinates: `tests/common/crosscheck.rs`)
//! it solves the relaxation with [`Formulation::Dedicated`] and
//! [`Formulation::SecondOrderCone`] (Clarabel), both with the default tie-break, and
//! reports the status pairs, how many dedicated fixes came from the Clarabel fallback
//! (the dedicated solver stopped without a fix), the largest relative difference of f(μ̂), and the distances
//! between the two fixes (metres and relative to the RSU spread).

#[path = "../tests/common/crosscheck.rs"]
mod family;

use std::collections::BTreeMap;

use cv2x_sdp_coarse::{Formulation, Penalty, SdpConfig, SdpEstimator, SolverStatus, TieBreak};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let penalty = match args.get(2).map(String::as_str) {
        Some("l2") => Penalty::L2,
        Some("l1") => Penalty::L1,
        _ => Penalty::LInf,
    };
    let tolerance: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1e-10);
    let tie_break = match args.get(4).map(String::as_str) {
        Some("solver_point") => TieBreak::SolverPoint,
        _ => TieBreak::MaxGap,
    };
    let config = SdpConfig { tolerance, tie_break, ..SdpConfig::with_penalty(penalty) };
    let dedicated = SdpEstimator::new(config).expect("valid configuration");
    let clarabel = SdpEstimator::new(SdpConfig { formulation: Formulation::SecondOrderCone, ..config })
        .expect("valid configuration");
    let mut statuses: BTreeMap<(String, String), u64> = BTreeMap::new();
    let mut worst_value: f64 = 0.0;
    let mut worst_value_at = (0u64, String::new());
    // The same over the pairs where both solvers reached the full tolerance.
    let mut worst_solved: f64 = 0.0;
    let mut above_target = 0u64;
    let mut distances: Vec<f64> = Vec::new();
    let mut worst_cases: Vec<(f64, u64, String)> = Vec::new();
    let mut iters = (0u64, 0u64);
    // Dedicated fixes with no interior-point iteration (exact: `active_set`, closed forms).
    let mut exact = 0u64;
    // Fixes of the dedicated configuration that Clarabel produced (its fallback).
    let mut fallbacks = 0u64;
    for k in 0..count {
        let c = family::case(seed, k);
        let (a, b) = (dedicated.solve(&c.epoch), clarabel.solve(&c.epoch));
        let key = |r: &Result<cv2x_sdp_coarse::SdpFix, cv2x_sdp_coarse::Error>| match r {
            Ok(f) => format!("{:?}", f.status),
            Err(e) => format!("error: {e}"),
        };
        *statuses.entry((key(&a), key(&b))).or_default() += 1;
        if let Ok(a) = &a
            && a.formulation == Formulation::SecondOrderCone
        {
            fallbacks += 1;
        }
        if let (Ok(a), Ok(b)) = (&a, &b) {
            iters.0 += u64::from(a.iterations);
            exact += u64::from(a.iterations == 0);
            iters.1 += u64::from(b.iterations);
            let rel = (a.lower_bound - b.lower_bound).abs() / a.lower_bound.abs().max(b.lower_bound.abs());
            if rel > worst_value {
                worst_value = rel;
                worst_value_at = (k, format!("{:?}/{:?}", a.status, b.status));
            }
            if a.status == SolverStatus::Solved && b.status == SolverStatus::Solved {
                worst_solved = worst_solved.max(rel);
            }
            if rel > 1e-7 {
                above_target += 1;
            }
            let d = nalgebra::distance(&a.position, &b.position);
            distances.push(d);
            worst_cases.push((d, k, format!("{:?} N={} σ={:.1} utm={}", c.kind, c.n, c.sigma_db, c.utm)));
        }
    }
    println!(
        "penalty {}, tolerance {tolerance:.0e}, tie-break {}, {count} instances, seed {seed}",
        penalty.name(),
        tie_break.name()
    );
    println!("status pairs (dedicated, Clarabel):");
    for ((a, b), n) in &statuses {
        println!("  {a:>14} {b:>14}  {n}");
    }
    println!("dedicated fixes produced by the Clarabel fallback: {fallbacks}");
    println!(
        "largest relative difference of f(μ̂): {worst_value:.2e} (instance {}, {}); both Solved: {worst_solved:.2e}; above 1e-7: {above_target}",
        worst_value_at.0, worst_value_at.1
    );
    distances.sort_by(f64::total_cmp);
    let q = |p: f64| distances.get(((distances.len() as f64 - 1.0) * p) as usize).copied().unwrap_or(f64::NAN);
    println!(
        "distance between the fixes (m): median {:.1e}, p99 {:.1e}, p99.9 {:.1e}, max {:.1e}",
        q(0.5),
        q(0.99),
        q(0.999),
        q(1.0)
    );
    for t in [1e-6, 1e-4, 1e-3, 1e-2] {
        println!("  fixes farther apart than {t:.0e} m: {}", distances.iter().filter(|&&d| d > t).count());
    }
    worst_cases.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (d, k, what) in worst_cases.iter().take(5) {
        println!("  instance {k}: {d:.2e} m ({what})");
    }
    let solved = distances.len().max(1) as f64;
    println!(
        "mean iterations (both programs): dedicated {:.1}, Clarabel {:.1}",
        iters.0 as f64 / solved,
        iters.1 as f64 / solved
    );
    println!("dedicated fixes without any iteration (exact answers): {exact} ({:.1} %)", 100.0 * exact as f64 / solved);
}
