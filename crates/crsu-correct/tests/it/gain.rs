//! The receiver gain of issue 12 ([`ReceiverGain::Fit`]) on simulated beacons with known
//! gains: exact recovery without noise, recovery within the reported standard error
//! with noise, the fallback when the anchors are equidistant, and the gauge (a common
//! error of the given P0 moves every gain by the same amount).

use cv2x_crsu_correct::{CalibrationConfig, CalibrationFlags, Calibrator, ReceiverGain};
use cv2x_rss_model::{Beacon, Deployment, LogDistance, Position, Rsu, RsuId};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Eight RSUs on both sides of a 14 m road, 60 m apart (the paper's Table II layout),
/// with a P0 of their own per sender (known: set on the deployment).
fn deployment() -> Deployment {
    let nominal = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    let rsus = (0..8u32).map(|i| Rsu {
        id: RsuId::from(i),
        position: Position::new(60.0 * f64::from(i / 2), if i % 2 == 0 { -7.0 } else { 7.0 }),
    });
    let mut d = Deployment::new(rsus, nominal).unwrap();
    for i in 0..8u32 {
        let p0 = -40.0 + 1.5 * f64::from(i % 3) - 1.0;
        d.set_path_loss(RsuId::from(i), nominal.with_p0_dbm(p0).unwrap()).unwrap();
    }
    d
}

/// The true gain and exponent of receiver i.
fn truth(i: u32) -> (f64, f64) {
    let gain = [12.0, -6.0, 0.5, 27.0, -3.0, 8.0, 0.0, -15.0][i as usize];
    (gain, 2.4 + 0.15 * f64::from(i))
}

/// `n` beacons from each of the 4 nearest other RSUs of every receiver, with the true
/// gains and exponents, the senders' P0 plus `p0_error_db`, and iid N(0, σ²) shadowing.
fn beacons(d: &Deployment, n: usize, sigma: f64, p0_error_db: f64, seed: u64) -> Vec<Beacon> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma.max(1e-300)).unwrap();
    let mut out = Vec::new();
    for rx in d.rsus() {
        let (gain, gamma) = truth(rx.id.to_string().parse().unwrap());
        let mut others: Vec<(f64, RsuId)> = d
            .rsus()
            .filter(|tx| tx.id != rx.id)
            .map(|tx| (nalgebra::distance(&rx.position, &tx.position), tx.id))
            .collect();
        others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(dist, tx) in others.iter().take(4) {
            let p0 = d.path_loss(tx).p0_dbm() + p0_error_db;
            for k in 0..n {
                let e = if sigma > 0.0 { noise.sample(&mut rng) } else { 0.0 };
                out.push(Beacon {
                    receiver: rx.id,
                    sender: tx,
                    time_s: k as f64,
                    rssi_dbm: p0 + gain - 10.0 * gamma * dist.log10() + e,
                });
            }
        }
    }
    out
}

fn gain_fit() -> Calibrator {
    Calibrator::new(CalibrationConfig { receiver_gain: ReceiverGain::Fit, ..CalibrationConfig::default() }).unwrap()
}

#[test]
fn noise_free_beacons_give_every_gain_and_exponent_exactly() {
    let d = deployment();
    let cal = gain_fit().calibrate(&d, &beacons(&d, 3, 0.0, 0.0, 0));
    for e in &cal.rsus {
        let (gain, gamma) = truth(e.rsu.to_string().parse().unwrap());
        assert!(e.flags.contains(CalibrationFlags::RECEIVER_GAIN_FITTED), "{}: {}", e.rsu, e.flags.names());
        assert!(!e.flags.contains(CalibrationFlags::P0_FITTED));
        assert!((e.receiver_gain_db.unwrap() - gain).abs() < 1e-9, "{}: {:?}", e.rsu, e.receiver_gain_db);
        assert!((e.gamma - gamma).abs() < 1e-9);
        assert_eq!(e.p0_std_error, None);
    }
}

#[test]
fn noisy_gains_are_recovered_within_the_reported_standard_error() {
    // σ = 2 dB, 100 beacons per anchor. The standard error of Ĝ is that of an
    // intercept, σ·√(1/K + x̄²/Σ(x − x̄)²): about 1 dB here (the anchors span only
    // 16–120 m), so the test asks for 4 reported standard errors.
    let d = deployment();
    let b = beacons(&d, 100, 2.0, 0.0, 11);
    let cal = gain_fit().calibrate(&d, &b);
    let default = Calibrator::new(CalibrationConfig::default()).unwrap().calibrate(&d, &b);
    for e in &cal.rsus {
        let (gain, gamma) = truth(e.rsu.to_string().parse().unwrap());
        let se = e.receiver_gain_std_error.unwrap();
        assert!(se > 0.2 && se < 3.0, "{}: se {se}", e.rsu);
        assert!(
            (e.receiver_gain_db.unwrap() - gain).abs() < 4.0 * se,
            "{}: Ĝ {:?} vs {gain}",
            e.rsu,
            e.receiver_gain_db
        );
        assert!((e.gamma - gamma).abs() < 4.0 * e.std_error.unwrap());
        // Without the gain, a 27 dB receiver's exponent is far off: the check above
        // could fail on a fit that ignored G.
        if gain.abs() > 10.0 {
            let g0 = default.gamma(e.rsu).unwrap();
            assert!((g0 - gamma).abs() > 10.0 * e.std_error.unwrap(), "{}: {g0} vs {gamma}", e.rsu);
        }
    }
}

#[test]
fn equidistant_anchors_cannot_separate_the_gain_from_the_exponent() {
    // RSU 0 in the centre of a square of anchors: one distance, so y = γx − G is one
    // equation in two unknowns. The fit falls back to G = 0, flagged.
    let nominal = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    let rsus = [(0, 0.0, 0.0), (1, 50.0, 0.0), (2, -50.0, 0.0), (3, 0.0, 50.0), (4, 0.0, -50.0)]
        .map(|(id, x, y)| Rsu { id: RsuId::from(id), position: Position::new(x, y) });
    let d = Deployment::new(rsus, nominal).unwrap();
    let b: Vec<Beacon> = (1..5u32)
        .map(|l| Beacon {
            receiver: RsuId::from(0),
            sender: RsuId::from(l),
            time_s: 0.0,
            rssi_dbm: -40.0 + 5.0 - 30.0 * 50f64.log10(),
        })
        .collect();
    let e = gain_fit().calibrate(&d, &b).get(RsuId::from(0)).unwrap().clone();
    assert!(e.flags.contains(CalibrationFlags::RECEIVER_GAIN_FALLBACK), "{}", e.flags.names());
    assert_eq!(e.receiver_gain_db, None);
    // G = 5 dB was absorbed into γ̂: (30·log10 50 − 5)/(10·log10 50).
    assert!((e.gamma - (3.0 - 5.0 / (10.0 * 50f64.log10()))).abs() < 1e-9);
}

proptest! {
    /// The gauge: the senders' P0 are given, so a common error c of every given P0 is
    /// indistinguishable from a gain of c at every receiver. Every Ĝ moves by exactly c,
    /// the differences Ĝᵢ − Ĝₗ and the exponents do not move.
    #[test]
    fn a_common_p0_error_moves_every_gain_by_the_same_amount(c in -20.0f64..20.0, seed in 0u64..1000) {
        let d = deployment();
        let a = gain_fit().calibrate(&d, &beacons(&d, 12, 2.0, 0.0, seed));
        let b = gain_fit().calibrate(&d, &beacons(&d, 12, 2.0, c, seed));
        for (x, y) in a.rsus.iter().zip(&b.rsus) {
            prop_assert!((y.receiver_gain_db.unwrap() - x.receiver_gain_db.unwrap() - c).abs() < 1e-7);
            prop_assert!((y.gamma - x.gamma).abs() < 1e-9);
        }
    }
}
