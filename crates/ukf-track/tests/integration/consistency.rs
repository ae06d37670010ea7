//! Filter consistency on ideal synthetic data (Bar-Shalom, Li & Kirubarajan 2001,
//! §5.4.2): with N = 100 Monte-Carlo runs, the average NEES over runs at each step,
//! multiplied by N, is χ²(4N) if the filter is consistent, so the run-averaged NEES must
//! lie in the two-sided 95% band `[χ²₀.₀₂₅(400), χ²₀.₉₇₅(400)] / 100` at (about) 95% of
//! the steps. The data come from the true CV model with the filter's own Q and R; a
//! filter with R or Q scaled down must fail the same test.

#![allow(non_snake_case)]

use cv2x_ukf_track::chi2::chi2_quantile;
use cv2x_ukf_track::{Cvlc, Filter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance, Ukf};
use nalgebra::{Matrix2, Vector2, Vector4};
use rand::RngExt;

use crate::common::{diag4, draw, gauss, rng, truth_step};

const RUNS: usize = 100;
const STEPS: usize = 150;
const SIGMA_LONG: f64 = 0.5;
const SIGMA_LAT: f64 = 1.0;
const R_X: f64 = 3.0;
const R_Y: f64 = 2.0;

/// The fraction of steps at which the run-averaged NEES of a filter built with
/// (`q_scale` × Q, `r_scale` × R) lies in the 95% band, on data from the true Q and R.
fn fraction_inside(q_scale: f64, r_scale: f64) -> f64 {
    let sigma = q_scale.sqrt();
    let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: SIGMA_LONG * sigma, sigma_lat: SIGMA_LAT * sigma }).unwrap();
    let obs = PositionObservation::new(Matrix2::new(R_X * R_X, 0.0, 0.0, R_Y * R_Y) * r_scale).unwrap();
    let m0 = Vector4::new(0.0, 7.0, 1.75, 0.0);
    let P0 = diag4(9.0, 4.0, 4.0, 0.25);
    let mut nees_sum = vec![0.0; STEPS];
    for run in 0..RUNS {
        let mut r = rng(2024, run as u64);
        // The truth starts from a draw of the filter's prior: the prior is then correct.
        let mut truth = draw(&m0, &P0, &mut r);
        let mut ukf = Ukf::new(cv, MerweScaled::default(), StateAndCovariance::new(m0, P0), 0.0).unwrap();
        let mut t = 0.0;
        for nees in nees_sum.iter_mut() {
            // Variable steps; one step in ten is a lost packet (predict only).
            let dt = r.random_range(0.05..0.2);
            t += dt;
            truth = truth_step(&truth, dt, SIGMA_LONG, SIGMA_LAT, &mut r);
            ukf.predict_to(t).unwrap();
            if r.random_range(0.0..1.0) >= 0.1 {
                let z = Vector2::new(truth[0] + R_X * gauss(&mut r), truth[2] + R_Y * gauss(&mut r));
                ukf.update(&obs, &z).unwrap();
            }
            let e = truth - ukf.estimate().state();
            let P = ukf.estimate().covariance();
            *nees += (e.transpose() * P.cholesky().unwrap().solve(&e))[(0, 0)];
        }
    }
    let lo = chi2_quantile(0.025, 4 * RUNS).unwrap() / RUNS as f64;
    let hi = chi2_quantile(0.975, 4 * RUNS).unwrap() / RUNS as f64;
    let inside = nees_sum.iter().map(|s| s / RUNS as f64).filter(|a| (lo..=hi).contains(a)).count();
    inside as f64 / STEPS as f64
}

#[test]
fn the_band_is_the_bar_shalom_one() {
    // The Wilson–Hilferty approximation of the χ²(400) quantiles, divided by 100, gives
    // 3.4650 and 4.5731 (computed by hand: 400·(1 − 2/3600 ∓ 1.96·√(2/3600))³ / 100).
    let lo = chi2_quantile(0.025, 400).unwrap() / 100.0;
    let hi = chi2_quantile(0.975, 400).unwrap() / 100.0;
    assert!((lo - 3.465).abs() < 0.005 && (hi - 4.573).abs() < 0.005, "[{lo}, {hi}]");
}

#[test]
fn a_correctly_tuned_filter_is_consistent() {
    let f = fraction_inside(1.0, 1.0);
    eprintln!("consistent filter: {:.1}% of steps inside the band", 100.0 * f);
    assert!(f >= 0.9, "only {:.1}% of the steps inside the 95% band", 100.0 * f);
}

#[test]
fn an_over_confident_measurement_model_fails_the_test() {
    let f = fraction_inside(1.0, 0.1);
    eprintln!("R/10: {:.1}% of steps inside the band", 100.0 * f);
    assert!(f < 0.9, "R/10: {:.1}% of the steps inside the band", 100.0 * f);
}

#[test]
fn an_over_confident_motion_model_fails_the_test() {
    let f = fraction_inside(0.01, 1.0);
    eprintln!("Q/100: {:.1}% of steps inside the band", 100.0 * f);
    assert!(f < 0.9, "Q/100: {:.1}% of the steps inside the band", 100.0 * f);
}
