//! Road environments: the radio parameters of one of the paper's four environments
//! (§IV-B: (i) under an elevated road, (ii) urban forest, (iii) beside skyscrapers,
//! (iv) tunnel), read from the `[environment]` table of a scenario file.
//!
//! The paper gives no numbers for the environments; the presets in `presets/*.toml` cite
//! the source of each value or say "assumed" (see `docs/scenario.md`).

use cv2x_rss_model::LogDistance;

use crate::error::{Error, Result};
use crate::road::{finite, non_negative, positive};

/// The lowest and highest per-RSU path-loss exponent the simulator draws: the paper's
/// range of γ (§II-B, "ranges from 2 to 6", after Ouyang et al.).
pub const GAMMA_RANGE: (f64, f64) = (2.0, 6.0);

/// Radio propagation in one road environment.
///
/// # Units
/// dBm for powers, dB for standard deviations, metres for distances; `packet_loss` is a
/// probability.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    /// Received power at d0 = 1 m, P0 (dBm). The same for every RSU (the paper's RSUs are
    /// "all of the same version without requiring transmission power adjustment", §V-A).
    pub p0_dbm: f64,
    /// The nominal (mean) path-loss exponent γ̄ of the environment: what estimators that do
    /// not correct γ are given.
    pub gamma: f64,
    /// Heterogeneity: the standard deviation of the true per-RSU exponents γᵢ, drawn once
    /// per run as `clamp(γ̄ + gamma_spread·z, 2, 6)`, z ~ N(0, 1).
    pub gamma_spread: f64,
    /// Standard deviation σ of the log-normal shadowing of a link (dB; Table II: 2).
    pub sigma_db: f64,
    /// Standard deviation of the independent noise each receiver adds to a reading (dB),
    /// on top of the link's shared shadowing.
    #[serde(default = "default_receiver_noise")]
    pub receiver_noise_db: f64,
    /// Probability that a message is lost, independently per log (vehicle log, RSU log,
    /// beacon log).
    pub packet_loss: f64,
    /// Decorrelation distance of Gudmundson's exponential shadowing model (m). Absent:
    /// the shadowing of every reading is independent (the paper's Eq. 1–2 model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decorrelation_m: Option<f64>,
}

fn default_receiver_noise() -> f64 {
    0.5
}

impl Environment {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming the field (`environment.sigma_db`, …).
    pub fn validate(&self) -> Result<()> {
        finite("environment.p0_dbm", self.p0_dbm)?;
        positive("environment.gamma", self.gamma)?;
        if !(GAMMA_RANGE.0..=GAMMA_RANGE.1).contains(&self.gamma) {
            return Err(Error::invalid("environment.gamma", self.gamma, "the path-loss exponent must lie in [2, 6]"));
        }
        non_negative("environment.gamma_spread", self.gamma_spread)?;
        non_negative("environment.sigma_db", self.sigma_db)?;
        non_negative("environment.receiver_noise_db", self.receiver_noise_db)?;
        non_negative("environment.packet_loss", self.packet_loss)?;
        if self.packet_loss >= 1.0 {
            return Err(Error::invalid("environment.packet_loss", self.packet_loss, "must be below 1"));
        }
        if let Some(d) = self.decorrelation_m {
            positive("environment.decorrelation_m", d)?;
        }
        Ok(())
    }

    /// The nominal path-loss model (P0, γ̄, d0 = 1 m, σ).
    ///
    /// # Errors
    /// [`Error::Model`] if the parameters are invalid.
    pub fn nominal_model(&self) -> Result<LogDistance> {
        Ok(LogDistance::new(self.p0_dbm, self.gamma, LogDistance::D0_M, self.sigma_db)?)
    }

    /// The standard deviation of one logged reading: shadowing plus receiver noise (dB).
    pub fn reading_sigma_db(&self) -> f64 {
        self.sigma_db.hypot(self.receiver_noise_db)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Environment {
        Environment {
            p0_dbm: -25.0,
            gamma: 2.7,
            gamma_spread: 0.1,
            sigma_db: 2.0,
            receiver_noise_db: 0.5,
            packet_loss: 0.02,
            decorrelation_m: None,
        }
    }

    #[test]
    fn invalid_fields_are_named() {
        let cases: [(Environment, &str); 5] = [
            (Environment { sigma_db: -1.0, ..env() }, "environment.sigma_db"),
            (Environment { gamma: 7.0, ..env() }, "environment.gamma"),
            (Environment { packet_loss: 1.0, ..env() }, "environment.packet_loss"),
            (Environment { decorrelation_m: Some(0.0), ..env() }, "environment.decorrelation_m"),
            (Environment { p0_dbm: f64::INFINITY, ..env() }, "environment.p0_dbm"),
        ];
        for (e, name) in cases {
            match e.validate() {
                Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: n, .. })) => assert_eq!(n, name),
                other => panic!("{name}: expected an error, got {other:?}"),
            }
        }
        assert!(env().validate().is_ok());
    }

    #[test]
    fn reading_sigma_adds_the_receiver_noise_in_quadrature() {
        // sqrt(2² + 0.5²) = sqrt(4.25).
        assert!((env().reading_sigma_db() - 4.25f64.sqrt()).abs() < 1e-12);
    }
}
