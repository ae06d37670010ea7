//! Monte-Carlo consistency of CV2X-LOCA-RSS, measured as the UKF's test measures it,
//! for every start and with and without the road: the table of docs/tracker.md,
//! "Consistency". The Monte-Carlo itself is `tests/nees_support` (shared with the test
//! `from_a_known_start_the_nees_is_in_the_band`, which runs other seeds); runs from
//! seed 1400.
//!
//! ```sh
//! cargo run --release -p cv2x-rss-track --example nees_band   # about 1 min
//! ```

#[path = "../tests/nees_support/mod.rs"]
mod nees_support;

use cv2x_rss_model::chi2::chi2_quantile;
use nees_support::{RUNS, SIGMA_DB, Setup, measure};

fn main() {
    let lo = chi2_quantile(0.025, 2 * RUNS).unwrap_or(f64::NAN) / RUNS as f64;
    let hi = chi2_quantile(0.975, 2 * RUNS).unwrap_or(f64::NAN) / RUNS as f64;
    println!(
        "band [{lo:.3}, {hi:.3}] (the run-averaged 2-D NEES over {RUNS} runs); cold starts: steps after the first 3 s, known starts: every step"
    );
    println!(
        "| start | road prior | told σ | steps in band | mean NEES | runs with a NEES > 18.4 | runs whose truth leaves the road | RMSE / matching PCRB |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let cold =
        |label, particles, road, told_sigma_db| Setup { label, told_sigma_db, particles, known_start: false, road };
    let setups = [
        cold("cold, Gaussian-sum bank (default)", false, false, SIGMA_DB),
        cold("cold, particle filter", true, false, SIGMA_DB),
        cold("cold, Gaussian-sum bank", false, false, SIGMA_DB / 3.0),
        cold("cold, Gaussian-sum bank (default)", false, true, SIGMA_DB),
        cold("cold, particle filter", true, true, SIGMA_DB),
        cold("cold, Gaussian-sum bank", false, true, SIGMA_DB / 3.0),
        Setup {
            label: "known (the UKF test's protocol)",
            told_sigma_db: SIGMA_DB,
            particles: false,
            known_start: true,
            road: false,
        },
        Setup {
            label: "known (the UKF test's protocol)",
            told_sigma_db: SIGMA_DB / 3.0,
            particles: false,
            known_start: true,
            road: false,
        },
    ];
    for setup in setups {
        let m = measure(setup, 1400);
        let road = if setup.road { "yes" } else { "no" };
        let told = if setup.told_sigma_db < SIGMA_DB { "σ/3" } else { "σ" };
        println!(
            "| {} | {road} | {told} | {:.1} % | {:.2} | {} | {} | {:.2} |",
            setup.label,
            100.0 * m.inside,
            m.mean,
            m.wild_runs,
            m.off_road_runs,
            m.rmse_over_bound
        );
    }
}
