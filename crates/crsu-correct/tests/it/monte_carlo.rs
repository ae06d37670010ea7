//! Monte-Carlo checks: γ̂ is unbiased, its spread matches the theoretical standard
//! error derived in the crate docs, and the reported standard error matches both.
//!
//! Tolerances are statistical, fixed before running: with R repetitions the sample
//! standard deviation of an estimate has a relative standard deviation of about
//! 1/sqrt(2(R−1)) (3.5 % for R = 400), and a mean of reported variances s² with ν
//! residual degrees of freedom one of sqrt(2/ν)/sqrt(R). Bounds are 4 of those
//! standard deviations (plus, where trimming is active, the ≤ 1 % it removes from the
//! variance of Gaussian data — see the per-test notes), so a correct implementation
//! fails with negligible probability, while a standard error wrong by a factor (a
//! missing √n, a 10 instead of 10·log10, a dof slip at n = 1) fails.

use approx::assert_relative_eq;
use cv2x_crsu_correct::{CalibrationConfig, CalibrationFlags, Calibrator, FitMethod, P0Mode};
use cv2x_rss_model::{Beacon, RsuId};
use rand_distr::{Distribution, Normal};

use crate::common::{mean_sd, rng, road_world, star_world};

const REPS: u64 = 400;
const SIGMA: f64 = 2.0;

/// 4 standard deviations of a sample standard deviation over `REPS` repetitions, relative.
fn sd_tolerance() -> f64 {
    4.0 / (2.0 * (REPS as f64 - 1.0)).sqrt()
}

#[test]
fn least_squares_gamma_matches_its_theoretical_standard_error_for_1_4_and_25_beacons_per_anchor() {
    let world = road_world();
    let calibrator = Calibrator::new(CalibrationConfig::default()).unwrap();
    for (case, n) in [1usize, 4, 25].into_iter().enumerate() {
        let mut gammas: Vec<Vec<f64>> = vec![Vec::new(); 8];
        let mut variances: Vec<Vec<f64>> = vec![Vec::new(); 8];
        let mut trimmed = 0;
        for rep in 0..REPS {
            let beacons = world.beacons(n, SIGMA, &mut rng(1000 + case as u64, rep));
            let cal = calibrator.calibrate(&world.deployment, &beacons);
            trimmed += cal.beacons.trimmed;
            for e in &cal.rsus {
                assert!(e.flags.is_empty(), "rsu {}: unexpected flags {}", e.rsu, e.flags.names());
                gammas[e.rsu.as_number().unwrap() as usize].push(e.gamma);
                variances[e.rsu.as_number().unwrap() as usize].push(e.std_error.unwrap().powi(2));
            }
        }
        eprintln!(
            "n = {n:>2}: {:.3} % of the (clean) beacons trimmed",
            100.0 * trimmed as f64 / (REPS as f64 * 32.0 * n as f64)
        );
        // Residual dof of one RSU's fit: 4 anchors × n beacons − 1 parameter.
        let dof = (4 * n - 1) as f64;
        for (i, (g, v)) in gammas.iter().zip(&variances).enumerate() {
            let id = RsuId::from(i as u32);
            let se = world.ls_std_error(id, n, SIGMA);
            let (mean, sd) = mean_sd(g);
            let mean_var = v.iter().sum::<f64>() / v.len() as f64;
            eprintln!(
                "n = {n:>2} rsu {i}: se_theory {se:.5} sd {sd:.5} ({:+.1} %), mean reported var/theory {:.3}, bias {:+.5}",
                100.0 * (sd / se - 1.0),
                mean_var / (se * se),
                mean - world.gamma[&id]
            );
            assert!((mean - world.gamma[&id]).abs() < 4.0 * se / (REPS as f64).sqrt(), "rsu {i}, n {n}: biased");
            // Trimming is active for n ≥ 4 (≥ 10 beacons per RSU). It removes Gaussian
            // tails, which carry variance: 0.02 extra allowance. (Measured: the reported
            // variance is about 4 % low at 16 beacons and 1.6 % low at 100, inside the
            // statistical band; γ̂'s own spread is not measurably affected.)
            assert!((sd / se - 1.0).abs() < sd_tolerance() + 0.02, "rsu {i}, n {n}: spread {sd} vs theory {se}");
            let var_tol = 4.0 * (2.0 / dof).sqrt() / (REPS as f64).sqrt() + 0.02;
            assert!((mean_var / (se * se) - 1.0).abs() < var_tol, "rsu {i}, n {n}: reported SE off");
        }
    }
}

#[test]
fn the_paper_average_is_unbiased_but_has_the_larger_spread_its_formula_predicts() {
    // A near anchor (6 m) next to far ones: Eq. 21 gives it a full 1/L share.
    let distances = [6.0, 60.0, 120.0, 240.0];
    let n = 4;
    let world = star_world(&distances, 3.3);
    let ell: Vec<f64> = distances.iter().map(|d: &f64| d.log10()).collect();
    let se_ls = SIGMA / (10.0 * (n as f64 * ell.iter().map(|l| l * l).sum::<f64>()).sqrt());
    let se_paper = SIGMA / 10.0 / 4.0 * (ell.iter().map(|l| 1.0 / (n as f64 * l * l)).sum::<f64>()).sqrt();
    // The theoretical ratio here is 1.43, so the comparison below is not a coin toss.
    assert!(se_paper > 1.3 * se_ls);
    let paper = Calibrator::new(CalibrationConfig { method: FitMethod::PaperAverage, ..Default::default() }).unwrap();
    let ls = Calibrator::new(CalibrationConfig::default()).unwrap();
    let (mut gp, mut gl, mut se_reported) = (Vec::new(), Vec::new(), Vec::new());
    for rep in 0..REPS {
        let beacons = world.beacons(n, SIGMA, &mut rng(2000, rep));
        let p = paper.calibrate(&world.deployment, &beacons).rsus[0].clone();
        gp.push(p.gamma);
        se_reported.push(p.std_error.unwrap().powi(2));
        gl.push(ls.calibrate(&world.deployment, &beacons).rsus[0].gamma);
    }
    let (mp, sp) = mean_sd(&gp);
    let (ml, sl) = mean_sd(&gl);
    eprintln!("paper: mean {mp:.4} sd {sp:.4} (theory {se_paper:.4}); LS: mean {ml:.4} sd {sl:.4} (theory {se_ls:.4})");
    let r = (REPS as f64).sqrt();
    assert!((mp - 3.3).abs() < 4.0 * se_paper / r && (ml - 3.3).abs() < 4.0 * se_ls / r);
    assert!((sp / se_paper - 1.0).abs() < sd_tolerance() + 0.02);
    assert!((sl / se_ls - 1.0).abs() < sd_tolerance() + 0.02);
    assert!(sl < sp);
    let mean_var = se_reported.iter().sum::<f64>() / REPS as f64;
    assert_relative_eq!(mean_var, se_paper * se_paper, max_relative = 4.0 * (2.0 / 15.0f64).sqrt() / r + 0.02);
}

#[test]
fn the_joint_fit_recovers_p0_and_gamma_within_their_standard_errors() {
    // True P0 −35 dBm while the deployment says −40: a given-P0 fit is biased by
    // −5·Σx/Σx², the joint fit is not.
    let distances = [10.0, 30.0, 100.0, 300.0];
    let n = 10;
    let mut world = star_world(&distances, 3.3);
    world.p0 = -35.0;
    let x: Vec<f64> = distances.iter().map(|d: &f64| 10.0 * d.log10()).collect();
    let k = (n * distances.len()) as f64;
    let xbar = x.iter().sum::<f64>() / 4.0;
    let sxx = n as f64 * x.iter().map(|v| (v - xbar).powi(2)).sum::<f64>();
    let se_gamma = SIGMA / sxx.sqrt();
    let se_p0 = SIGMA * (1.0 / k + xbar * xbar / sxx).sqrt();
    let given_bias = -5.0 * x.iter().sum::<f64>() / x.iter().map(|v| v * v).sum::<f64>();

    let joint = Calibrator::new(CalibrationConfig { p0: P0Mode::FitJointly, ..Default::default() }).unwrap();
    let given = Calibrator::new(CalibrationConfig::default()).unwrap();
    let (mut g, mut p, mut gg, mut se) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for rep in 0..REPS {
        let beacons = world.beacons(n, SIGMA, &mut rng(3000, rep));
        let e = joint.calibrate(&world.deployment, &beacons).rsus[0].clone();
        assert!(e.flags.contains(CalibrationFlags::P0_FITTED) && !e.flags.contains(CalibrationFlags::P0_FIT_FALLBACK));
        g.push(e.gamma);
        p.push(e.p0_dbm);
        se.push(e.std_error.unwrap().powi(2));
        gg.push(given.calibrate(&world.deployment, &beacons).rsus[0].gamma);
    }
    let r = (REPS as f64).sqrt();
    let ((mg, sg), (mp, sp), (mgg, _)) = (mean_sd(&g), mean_sd(&p), mean_sd(&gg));
    eprintln!(
        "joint: γ {mg:.4} ± {sg:.4} (theory {se_gamma:.4}), P0 {mp:.3} ± {sp:.3} (theory {se_p0:.3}); given-P0 γ {mgg:.4} (predicted bias {given_bias:+.4})"
    );
    assert!((mg - 3.3).abs() < 4.0 * se_gamma / r);
    assert!((mp + 35.0).abs() < 4.0 * se_p0 / r);
    assert!((sg / se_gamma - 1.0).abs() < sd_tolerance() + 0.02);
    assert!((sp / se_p0 - 1.0).abs() < sd_tolerance() + 0.02);
    let mean_var = se.iter().sum::<f64>() / REPS as f64;
    assert_relative_eq!(mean_var, se_gamma * se_gamma, max_relative = 4.0 * (2.0 / (k - 2.0)).sqrt() / r + 0.02);
    // The given-P0 estimate on the same beacons carries the predicted bias.
    assert!((mgg - 3.3 - given_bias).abs() < 0.01, "given-P0 bias {:.4} vs predicted {given_bias:.4}", mgg - 3.3);
}

#[test]
fn the_link_standard_error_stays_honest_when_each_link_has_static_shadowing() {
    // Each link's shadowing is drawn once per repetition (τ = 2 dB) and the beacons
    // add only 0.5 dB of fast noise: 25 beacons per link carry little more information
    // than one. Var γ̂ = (τ² + σₑ²/n)/Σ_l x_l².
    let distances = [16.0, 30.0, 45.0, 60.0, 90.0, 120.0, 180.0, 240.0];
    let (n, tau, sigma_e) = (25, 2.0, 0.5);
    let world = star_world(&distances, 3.0);
    let sum_x2: f64 = distances.iter().map(|d: &f64| (10.0 * d.log10()).powi(2)).sum();
    let se_true = ((tau * tau + sigma_e * sigma_e / n as f64) / sum_x2).sqrt();
    let calibrator = Calibrator::new(CalibrationConfig::default()).unwrap();
    let (mut g, mut iid, mut link) = (Vec::new(), Vec::new(), Vec::new());
    for rep in 0..REPS {
        let mut r = rng(4000, rep);
        let (static_noise, fast) = (Normal::new(0.0, tau).unwrap(), Normal::new(0.0, sigma_e).unwrap());
        let mut beacons = Vec::new();
        for l in 1..=distances.len() as u32 {
            let offset = static_noise.sample(&mut r);
            let mean = crate::common::nominal().mean_rssi_dbm(world.distance(RsuId::from(0), RsuId::from(l)));
            for k in 0..n {
                beacons.push(Beacon {
                    receiver: RsuId::from(0),
                    sender: RsuId::from(l),
                    time_s: k as f64,
                    rssi_dbm: mean + offset + fast.sample(&mut r),
                });
            }
        }
        let e = calibrator.calibrate(&world.deployment, &beacons).rsus[0].clone();
        g.push(e.gamma);
        iid.push(e.std_error.unwrap());
        link.push(e.link_std_error.unwrap().powi(2));
    }
    let (m, sd) = mean_sd(&g);
    let mean_iid = iid.iter().sum::<f64>() / REPS as f64;
    let mean_link_var = link.iter().sum::<f64>() / REPS as f64;
    eprintln!(
        "static shadowing: γ {m:.4} sd {sd:.4} (theory {se_true:.4}); mean iid SE {mean_iid:.4}; link var / true var {:.3}",
        mean_link_var / (se_true * se_true)
    );
    assert!((m - 3.0).abs() < 4.0 * se_true / (REPS as f64).sqrt());
    assert!((sd / se_true - 1.0).abs() < sd_tolerance() + 0.02);
    // The iid standard error believes in 200 independent beacons: far too small.
    assert!(mean_iid < 0.4 * se_true);
    // CR1 with G = 8 clusters: each estimate is roughly a scaled χ² with G − 1 = 7 dof
    // (relative sd of the mean over R: sqrt(2/7)/sqrt(R) = 2.7 %); CR1 is known to be
    // biased low with few clusters of unequal leverage (Cameron & Miller 2015, §VI),
    // hence the asymmetric band.
    let ratio = mean_link_var / (se_true * se_true);
    assert!((0.7..1.15).contains(&ratio), "link variance ratio {ratio:.3}");
}

#[test]
fn trimming_keeps_gross_outliers_from_biasing_gamma() {
    // 5 % of the beacons are garbage, 20–40 dB too strong (a reflection, a
    // mislabelled sender): far beyond 3.5 robust σ of 2 dB shadowing.
    let world = road_world();
    let n = 25;
    let trimmed = Calibrator::new(CalibrationConfig::default()).unwrap();
    let untrimmed = Calibrator::new(CalibrationConfig { trim_k: None, ..Default::default() }).unwrap();
    let reps = 100;
    let (mut bias_t, mut bias_u, mut predicted_u, mut trimmed_frac) = (0.0, 0.0, 0.0, 0.0);
    for rep in 0..reps {
        let mut r = rng(5000, rep);
        let mut beacons = world.beacons(n, SIGMA, &mut r);
        let garbage = rand_distr::Uniform::new(20.0, 40.0).unwrap();
        // Untrimmed least squares moves by −Σ_garbage x·δ / Σ_all x² (δ the added dB,
        // mean 30): the prediction, per receiver, from the geometry alone.
        let mut sums: std::collections::BTreeMap<RsuId, (f64, f64)> = Default::default();
        for (k, b) in beacons.iter_mut().enumerate() {
            let x = 10.0 * world.distance(b.receiver, b.sender).log10();
            let s = sums.entry(b.receiver).or_default();
            s.1 += x * x;
            if k % 20 == 0 {
                b.rssi_dbm += garbage.sample(&mut r);
                s.0 += 30.0 * x;
            }
        }
        predicted_u -= sums.values().map(|(gx, xx)| gx / xx).sum::<f64>();
        let (t, u) = (trimmed.calibrate(&world.deployment, &beacons), untrimmed.calibrate(&world.deployment, &beacons));
        for (et, eu) in t.rsus.iter().zip(&u.rsus) {
            bias_t += et.gamma - world.gamma[&et.rsu];
            bias_u += eu.gamma - world.gamma[&eu.rsu];
        }
        trimmed_frac += t.beacons.trimmed as f64 / t.beacons.total as f64;
    }
    let count = (reps * 8) as f64;
    let (bias_t, bias_u, predicted_u) = (bias_t / count, bias_u / count, predicted_u / count);
    let trimmed_frac = trimmed_frac / reps as f64;
    eprintln!(
        "outliers: mean bias trimmed {bias_t:+.5}, untrimmed {bias_u:+.5} (predicted {predicted_u:+.5}), trimmed fraction {trimmed_frac:.4}"
    );
    // The largest per-RSU standard error of this layout at n = 25 is below 0.012, so
    // the average over 800 estimates is within 0.002 of zero if unbiased.
    assert!(bias_t.abs() < 0.002);
    // Untrimmed, the garbage pulls γ down by the predicted amount (±0.002 noise, ±10 %
    // for the spread of δ around its mean 30).
    assert!((bias_u - predicted_u).abs() < 0.1 * predicted_u.abs() + 0.002, "{bias_u} vs {predicted_u}");
    assert!(predicted_u < -0.05);
    assert!((0.05..0.055).contains(&trimmed_frac), "trims the 5 % garbage and almost nothing else");
}
