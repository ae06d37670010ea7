//! The log-distance path-loss model with log-normal shadowing (the paper's Eq. 1) and
//! its inversions (Eq. 8, 16, 19).
//!
//! # Sign convention
//! Received power **falls** with distance:
//!
//! $$P = P_0 - 10\,\gamma\,\log_{10}(d / d_0) + m,\qquad m \sim \mathcal N(0, \sigma^2).$$
//!
//! The paper prints `+10γ log10` in Eq. 1; with P0 the power received at d0 and γ > 0
//! that would make power grow with distance, so this crate uses the minus sign
//! everywhere (SPEC §2). RSSI values are therefore negative dBm numbers that decrease
//! away from the RSU.
//!
//! # Bias of the range inversion
//! Inverting Eq. 1 gives $\hat d = d_0 10^{(P_0 - P)/(10\gamma)} = d\,e^{-s\,z}$ with
//! $z \sim \mathcal N(0,1)$ and $s = \sigma \ln 10 / (10 \gamma)$: $\hat d$ is log-normal
//! with median $d$ and mean $d\,e^{s^2/2}$. Multiplying by $e^{-s^2/2}$ removes the bias
//! of the mean (the correct form of the paper's Eq. 16, which prints the fraction upside
//! down); for the squared range $E[\hat d^2] = d^2 e^{2 s^2}$, so the unbiased squared
//! range is $\hat d^2 e^{-2 s^2}$.

use crate::error::{Error, Result};

/// Parameters of the log-distance path-loss model of one link (Eq. 1).
///
/// # Units
/// `p0_dbm` in dBm at the reference distance `d0_m` (metres); `exponent` (γ, the PLE)
/// dimensionless; `sigma_db` the shadowing standard deviation in dB.
///
/// The fields are private so that every model in use has passed [`LogDistance::new`]'s
/// checks; deserialization goes through the same checks.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "LogDistanceFields")]
pub struct LogDistance {
    p0_dbm: f64,
    exponent: f64,
    d0_m: f64,
    sigma_db: f64,
}

/// The serialized form of [`LogDistance`], validated on the way in.
#[derive(serde::Deserialize)]
struct LogDistanceFields {
    p0_dbm: f64,
    exponent: f64,
    d0_m: f64,
    sigma_db: f64,
}

impl TryFrom<LogDistanceFields> for LogDistance {
    type Error = Error;

    fn try_from(f: LogDistanceFields) -> Result<Self> {
        LogDistance::new(f.p0_dbm, f.exponent, f.d0_m, f.sigma_db)
    }
}

impl LogDistance {
    /// The paper's reference distance, d0 = 1 m (Table II).
    pub const D0_M: f64 = 1.0;

    /// The accepted range of P0 (dBm): far wider than any radio (a C-V2X RSU transmits
    /// at most about 33 dBm; receivers hear down to about −130 dBm), narrow enough to
    /// refuse a typo like `1e308`.
    pub const P0_RANGE_DBM: (f64, f64) = (-200.0, 100.0);
    /// The accepted range of γ: positive, and at most 20 (measured exponents lie in
    /// 1.5–6).
    pub const EXPONENT_MAX: f64 = 20.0;
    /// The accepted range of σ (dB): measured shadowing lies in 2–12 dB.
    pub const SIGMA_MAX_DB: f64 = 60.0;

    /// A validated model.
    ///
    /// # Errors
    /// [`Error::NonFinite`] if any value is NaN or infinite; [`Error::InvalidParameter`]
    /// with the accepted range if `p0_dbm` is outside [`LogDistance::P0_RANGE_DBM`],
    /// `exponent` outside (0, [`LogDistance::EXPONENT_MAX`]], `d0_m ≤ 0` or `sigma_db`
    /// outside [0, [`LogDistance::SIGMA_MAX_DB`]].
    pub fn new(p0_dbm: f64, exponent: f64, d0_m: f64, sigma_db: f64) -> Result<Self> {
        for (name, v) in [("p0_dbm", p0_dbm), ("exponent", exponent), ("d0_m", d0_m), ("sigma_db", sigma_db)] {
            if !v.is_finite() {
                return Err(Error::NonFinite { name });
            }
        }
        let (p0_low, p0_high) = Self::P0_RANGE_DBM;
        crate::param::in_range("p0_dbm", p0_dbm, p0_low, p0_high)?;
        if exponent <= 0.0 || exponent > Self::EXPONENT_MAX {
            return Err(Error::invalid("exponent", exponent, "the path-loss exponent must lie in (0, 20]"));
        }
        if d0_m <= 0.0 {
            return Err(Error::invalid("d0_m", d0_m, "the reference distance must be positive"));
        }
        if sigma_db < 0.0 {
            return Err(Error::invalid("sigma_db", sigma_db, "a standard deviation cannot be negative"));
        }
        crate::param::in_range("sigma_db", sigma_db, 0.0, Self::SIGMA_MAX_DB)?;
        Ok(LogDistance { p0_dbm, exponent, d0_m, sigma_db })
    }

    /// Received power at the reference distance, P0 (dBm).
    pub fn p0_dbm(&self) -> f64 {
        self.p0_dbm
    }

    /// Path-loss exponent γ (2 in free space, up to about 6 in obstructed places).
    pub fn exponent(&self) -> f64 {
        self.exponent
    }

    /// Reference distance d0 (m); the paper uses 1 m.
    pub fn d0_m(&self) -> f64 {
        self.d0_m
    }

    /// Standard deviation σ of the log-normal shadowing (dB).
    pub fn sigma_db(&self) -> f64 {
        self.sigma_db
    }

    /// The same model with another P0 (dBm).
    ///
    /// # Errors
    /// As [`LogDistance::new`].
    pub fn with_p0_dbm(self, p0_dbm: f64) -> Result<Self> {
        Self::new(p0_dbm, self.exponent, self.d0_m, self.sigma_db)
    }

    /// The same model with another shadowing σ (dB).
    ///
    /// # Errors
    /// As [`LogDistance::new`].
    pub fn with_sigma_db(self, sigma_db: f64) -> Result<Self> {
        Self::new(self.p0_dbm, self.exponent, self.d0_m, sigma_db)
    }

    /// The same model with another exponent (e.g. a C-RSU-corrected γ̂ᵢ).
    ///
    /// # Errors
    /// As [`LogDistance::new`].
    pub fn with_exponent(self, exponent: f64) -> Result<Self> {
        Self::new(self.p0_dbm, exponent, self.d0_m, self.sigma_db)
    }

    /// Mean received power (dBm) at `distance_m` metres: Eq. 1 without the shadowing term.
    ///
    /// Eq. 1 holds for d ≥ d0; closer distances are clamped to d0 (the near field is
    /// outside the model, and this keeps the value finite at the RSU itself).
    pub fn mean_rssi_dbm(&self, distance_m: f64) -> f64 {
        let d = distance_m.max(self.d0_m);
        self.p0_dbm - 10.0 * self.exponent * (d / self.d0_m).log10()
    }

    /// The range (m) whose mean power is `rssi_dbm`: Eq. 19, $\hat d = d_0 10^{(P_0-P)/(10\gamma)}$.
    ///
    /// Under shadowing this is the **median**-unbiased range; its mean is too large by
    /// $e^{s^2/2}$ (see [`LogDistance::log_range_sigma`]).
    pub fn range_m(&self, rssi_dbm: f64) -> f64 {
        self.d0_m * 10f64.powf((self.p0_dbm - rssi_dbm) / (10.0 * self.exponent))
    }

    /// The mean-unbiased range (m): [`LogDistance::range_m`] times $e^{-s^2/2}$ (Eq. 16, corrected).
    pub fn unbiased_range_m(&self, rssi_dbm: f64) -> f64 {
        let s = self.log_range_sigma();
        self.range_m(rssi_dbm) * (-0.5 * s * s).exp()
    }

    /// The squared-range estimate β² (m²) of Eq. 8: $d_0^2 10^{(P_0-P)/(5\gamma)}$.
    pub fn squared_range_m2(&self, rssi_dbm: f64) -> f64 {
        self.d0_m * self.d0_m * 10f64.powf((self.p0_dbm - rssi_dbm) / (5.0 * self.exponent))
    }

    /// The mean-unbiased squared range (m²): β² times $e^{-2 s^2}$.
    pub fn unbiased_squared_range_m2(&self, rssi_dbm: f64) -> f64 {
        let s = self.log_range_sigma();
        self.squared_range_m2(rssi_dbm) * (-2.0 * s * s).exp()
    }

    /// $s = \sigma \ln 10 / (10\gamma)$, the standard deviation of $\ln \hat d$.
    pub fn log_range_sigma(&self) -> f64 {
        self.sigma_db * std::f64::consts::LN_10 / (10.0 * self.exponent)
    }

    /// $b = 10\gamma / (\sigma \ln 10)$ squared: the Fisher information per reading about
    /// $\ln d$ (1/m² after dividing by d²). Infinite when σ = 0.
    pub fn information_scale(&self) -> f64 {
        let b = 10.0 * self.exponent / (self.sigma_db * std::f64::consts::LN_10);
        b * b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn model() -> LogDistance {
        LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap()
    }

    #[test]
    fn implausible_values_are_refused_with_the_accepted_range() {
        let e = LogDistance::new(1e308, 3.0, 1.0, 2.0).unwrap_err();
        assert_eq!(e.to_string(), "invalid parameter `p0_dbm` = 1e308: must be within [-200, 100]");
        assert!(matches!(
            LogDistance::new(-40.0, 25.0, 1.0, 2.0),
            Err(Error::InvalidParameter { name: "exponent", .. })
        ));
        assert!(matches!(
            LogDistance::new(-40.0, 3.0, 1.0, 100.0),
            Err(Error::InvalidParameter { name: "sigma_db", .. })
        ));
        assert!(LogDistance::new(-200.0, 20.0, 1.0, 60.0).is_ok());
    }

    #[test]
    fn power_falls_with_distance_by_ten_gamma_per_decade() {
        let m = model();
        assert_relative_eq!(m.mean_rssi_dbm(1.0), -40.0, epsilon = 1e-12);
        assert_relative_eq!(m.mean_rssi_dbm(10.0), -70.0, epsilon = 1e-12);
        assert_relative_eq!(m.mean_rssi_dbm(100.0), -100.0, epsilon = 1e-12);
    }

    #[test]
    fn distances_below_the_reference_are_clamped() {
        let m = model();
        assert_relative_eq!(m.mean_rssi_dbm(0.0), m.p0_dbm, epsilon = 1e-12);
        assert!(m.mean_rssi_dbm(0.0).is_finite());
    }

    #[test]
    fn invalid_parameters_are_rejected_by_name() {
        assert!(matches!(
            LogDistance::new(-40.0, 0.0, 1.0, 2.0),
            Err(Error::InvalidParameter { name: "exponent", .. })
        ));
        assert!(matches!(LogDistance::new(-40.0, 3.0, -1.0, 2.0), Err(Error::InvalidParameter { name: "d0_m", .. })));
        assert!(matches!(
            LogDistance::new(-40.0, 3.0, 1.0, -2.0),
            Err(Error::InvalidParameter { name: "sigma_db", .. })
        ));
        assert!(matches!(LogDistance::new(f64::NAN, 3.0, 1.0, 2.0), Err(Error::NonFinite { name: "p0_dbm" })));
    }

    #[test]
    fn unbiased_range_has_the_true_mean_under_shadowing() {
        // Monte-Carlo check of the log-normal bias correction (independent of the
        // closed form): the sample mean of the unbiased ranges must match d, while
        // the plain inversion overshoots by e^{s²/2}.
        let m = LogDistance::new(-40.0, 2.5, 1.0, 4.0).unwrap();
        let d = 50.0;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, m.sigma_db).unwrap();
        let n = 200_000;
        let (mut plain, mut unbiased, mut sq) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let p = m.mean_rssi_dbm(d) + noise.sample(&mut rng);
            plain += m.range_m(p);
            unbiased += m.unbiased_range_m(p);
            sq += m.unbiased_squared_range_m2(p);
        }
        let (plain, unbiased, sq) = (plain / n as f64, unbiased / n as f64, sq / n as f64);
        assert_relative_eq!(unbiased, d, max_relative = 0.005);
        assert_relative_eq!(sq, d * d, max_relative = 0.01);
        let s = m.log_range_sigma();
        assert_relative_eq!(plain, d * (0.5 * s * s).exp(), max_relative = 0.005);
        assert!(plain > 1.05 * d, "the plain inversion is biased upwards");
    }

    proptest! {
        #[test]
        fn range_inverts_the_mean_power(d in 1.0f64..2000.0, gamma in 2.0f64..6.0, p0 in -60.0f64..0.0) {
            let m = LogDistance::new(p0, gamma, 1.0, 2.0).unwrap();
            let p = m.mean_rssi_dbm(d);
            prop_assert!((m.range_m(p) - d).abs() <= 1e-9 * d);
            prop_assert!((m.squared_range_m2(p) - d * d).abs() <= 1e-9 * d * d);
        }

        #[test]
        fn power_inverts_the_range(p in -120.0f64..-20.0, gamma in 2.0f64..6.0) {
            let m = LogDistance::new(-20.0, gamma, 1.0, 2.0).unwrap();
            prop_assert!((m.mean_rssi_dbm(m.range_m(p)) - p).abs() < 1e-9);
        }

        #[test]
        fn squared_range_is_the_square_of_the_range(p in -120.0f64..-20.0, gamma in 2.0f64..6.0, d0 in 0.5f64..2.0) {
            let m = LogDistance::new(-20.0, gamma, d0, 2.0).unwrap();
            let r = m.range_m(p);
            prop_assert!((m.squared_range_m2(p) - r * r).abs() <= 1e-9 * r * r);
        }
    }
}
