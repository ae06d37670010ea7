//! Calibration pairs (RSS, true distance) for the calibrated baselines GRNN-UKF and
//! CF-LS-UKF (SPEC §7), collected in a reference environment.
//!
//! The reference is the environment named by the scenario's `[calibration]
//! environment` (environment (i), `elevated`, in every preset): the methods are fitted
//! where the channel is most benign and then run everywhere, which is how the paper's
//! Table III has them break in environments (iii)–(iv). A pair is one reading of a
//! calibration RSU with the environment's **nominal** γ̄ at a distance drawn uniformly
//! from `[min_distance_m, max_distance_m]`, with the environment's shadowing σ and
//! receiver noise, rounded to 0.01 dB like the logs.

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

use crate::environment::Environment;
use crate::error::Result;
use crate::scenario::{CalibrationConfig, Scenario};
use crate::simulate::{CALIBRATION_STREAM, round_cdb, stream};

/// One calibration measurement (defined in `rss-model`, shared with the baselines that
/// consume it).
pub use cv2x_rss_model::CalibrationPair;

/// `config.pairs` calibration pairs in `environment`, a pure function of the seed.
///
/// # Errors
/// [`crate::Error::Model`] (an invalid parameter) for an invalid environment.
pub fn calibration_pairs(
    environment: &Environment,
    config: &CalibrationConfig,
    seed: u64,
) -> Result<Vec<CalibrationPair>> {
    environment.validate()?;
    let model = environment.nominal_model()?;
    let mut rng = stream(seed, CALIBRATION_STREAM);
    let (lo, hi) = (config.min_distance_m, config.max_distance_m);
    Ok((0..config.pairs)
        .map(|_| {
            let u: f64 = rng.random();
            let distance_m = lo + (hi - lo) * u;
            let z_sh: f64 = StandardNormal.sample(&mut rng);
            let z_rx: f64 = StandardNormal.sample(&mut rng);
            let p =
                model.mean_rssi_dbm(distance_m) + environment.sigma_db * z_sh + environment.receiver_noise_db * z_rx;
            CalibrationPair { rssi_dbm: round_cdb(p), distance_m }
        })
        .collect())
}

impl Scenario {
    /// The calibration pairs of this scenario's reference environment.
    ///
    /// # Errors
    /// As [`Scenario::calibration_environment`] and [`calibration_pairs`].
    pub fn calibration_pairs(&self, seed: u64) -> Result<Vec<CalibrationPair>> {
        calibration_pairs(&self.calibration_environment()?, &self.calibration, seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_follow_the_reference_curve_and_repeat_per_seed() {
        let s = Scenario::preset("tunnel").unwrap();
        let a = s.calibration_pairs(3).unwrap();
        assert_eq!(a, s.calibration_pairs(3).unwrap());
        assert_ne!(a, s.calibration_pairs(4).unwrap());
        assert_eq!(a.len(), 500);
        // The reference is environment (i) (γ = 2.7), not the tunnel's γ = 2.4: a
        // least-squares slope of RSSI on 10·log10(d) recovers about −2.7.
        let xs: Vec<f64> = a.iter().map(|p| 10.0 * p.distance_m.log10()).collect();
        let ys: Vec<f64> = a.iter().map(|p| p.rssi_dbm).collect();
        let n = xs.len() as f64;
        let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
        let slope = sxy / sxx;
        assert!((slope + 2.7).abs() < 0.1, "slope {slope}");
        assert!(a.iter().all(|p| (1.0..=100.0).contains(&p.distance_m)));
    }
}
