//! The PSD-cone form (feature `psd-cone`) against the default second-order-cone form.
//!
//! Run with `cargo test -p cv2x-sdp-coarse --features psd-cone`.

#![cfg(feature = "psd-cone")]

mod common;

use common::{noise_free, noisy, random_instances};
use cv2x_sdp_coarse::{Formulation, Penalty, SdpConfig, SdpEstimator};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn pair(penalty: Penalty, tolerance: f64) -> (SdpEstimator, SdpEstimator) {
    let soc = SdpConfig { penalty, tolerance, ..SdpConfig::default() };
    let psd = SdpConfig { formulation: Formulation::PsdCone, ..soc };
    (SdpEstimator::new(soc).unwrap(), SdpEstimator::new(psd).unwrap())
}

#[test]
fn both_forms_give_the_same_position_on_a_thousand_noise_free_instances() {
    // Noise-free instances have a unique, sharp optimum (the true position), so the two
    // programs must agree to the solver's accuracy; both must also hit the truth.
    let (soc, psd) = pair(Penalty::LInf, 1e-10);
    let mut worst: f64 = 0.0;
    for (k, (rsus, v)) in random_instances(2024, 1000).iter().enumerate() {
        let e = noise_free(rsus, *v);
        let (a, b) = (soc.solve(&e).unwrap(), psd.solve(&e).unwrap());
        let d = nalgebra::distance(&a.position, &b.position);
        worst = worst.max(d);
        assert!(d <= 1e-6, "instance {k}: SOC and PSD fixes {d} m apart");
        assert!(nalgebra::distance(&b.position, v) <= 1e-6, "instance {k}: PSD error");
        assert!((a.relaxation_gap_m2 - b.relaxation_gap_m2).abs() <= 1e-3);
    }
    assert!(worst > 0.0, "the two forms should not be the same computation");
}

#[test]
fn both_forms_reach_the_same_optimal_value_on_noisy_instances() {
    // With noise the optimum can be flat along a curved cone boundary: positions within
    // the solver tolerance ε of the optimal value then differ by up to about √ε times
    // the length scale, so what must agree tightly is the value f(μ̂) (Remark 4's bound).
    for penalty in [Penalty::LInf, Penalty::L2, Penalty::L1] {
        let (soc, psd) = pair(penalty, 1e-10);
        for (k, (rsus, v)) in random_instances(7, 300).iter().enumerate() {
            let e = noisy(rsus, *v, &mut ChaCha8Rng::seed_from_u64(k as u64));
            let (a, b) = (soc.solve(&e).unwrap(), psd.solve(&e).unwrap());
            assert!(
                (a.lower_bound - b.lower_bound).abs() <= 1e-6 * a.lower_bound,
                "{penalty:?} instance {k}: values {} and {}",
                a.lower_bound,
                b.lower_bound
            );
            assert!(nalgebra::distance(&a.position, &b.position) <= 0.05, "{penalty:?} instance {k}");
        }
    }
}
