//! The settings of the C-RSU calibration, with documented defaults and validation.

use cv2x_rss_model::param::{at_least, non_negative, positive};

use crate::error::{Error, Result};

/// How the beacons of one RSU are fitted into γ̂ᵢ (the estimator of Eq. 20–21 or its
/// least-squares replacement).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitMethod {
    /// Least squares through the origin of $y = P_0 - P$ on $x = 10\log_{10}(d/d_0)$:
    /// $\hat\gamma = \sum x_k y_k / \sum x_k^2$ over all beacons (the default).
    ///
    /// With known P0 and iid shadowing this is the maximum-likelihood and the best
    /// linear unbiased estimator (Gauss–Markov); its variance is
    /// $\sigma^2 / \sum x_k^2$. See the crate documentation for why it beats Eq. 21.
    #[default]
    LeastSquares,
    /// The paper's literal estimator: per anchor, Eq. 20 on the time-averaged RSSI,
    /// then the plain mean over anchors (Eq. 21). Unbiased too, but its variance
    /// $\frac{\sigma^2}{L^2}\sum_l \frac{1}{n_l x_l^2}$ is never smaller than that of
    /// [`FitMethod::LeastSquares`] and is dominated by the nearest anchor. Needs a
    /// known P0 ([`P0Mode::Given`]).
    PaperAverage,
}

/// Where the reference power P0 of the beacons comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum P0Mode {
    /// Known: each beacon uses the P0 of its **sender**'s model in the deployment (the
    /// power at d0 is a property of the transmitter; a deployment without per-RSU
    /// models gives every beacon the nominal P0). The default.
    #[default]
    Given,
    /// Fitted per receiving RSU together with γ by ordinary least squares of
    /// $P = P_0 - \gamma x$, **when the anchor distances vary enough**: at least two
    /// distinct anchor distances and a beacon-weighted standard deviation of
    /// $\log_{10}(d/d_0)$ of at least [`CalibrationConfig::min_log_spread`], checked
    /// before and after trimming. Otherwise the RSU falls back to the given P0 and is
    /// flagged [`P0_FIT_FALLBACK`](crate::CalibrationFlags::P0_FIT_FALLBACK).
    ///
    /// The price of not knowing P0: the standard error of γ̂ grows from
    /// $\sigma/\sqrt{\sum x^2}$ to $\sigma/\sqrt{\sum (x-\bar x)^2}$, by the factor
    /// $\sqrt{\overline{\ell^2}}/\mathrm{sd}(\ell)$ with $\ell = \log_{10}(d/d_0)$
    /// (about 6 for anchors between 16 and 120 m). The fit assumes the anchors of an
    /// RSU transmit with one common power (the paper's Remark 5, assumption 2).
    FitJointly,
}

/// Whether each receiving RSU's gain G is fitted (issue 12): the beacon model
/// $P_k = P_0(\text{sender}) + G(\text{receiver}) - 10\gamma\log_{10}(d/d_0) + m_k$.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReceiverGain {
    /// G = 0: the receivers are calibrated (the default, the paper's model).
    #[default]
    Zero,
    /// Fit $G_i$ per receiving RSU together with $\gamma_i$, the senders' P0 given
    /// (each beacon's from its sender's model), when the receiver's anchor distances
    /// vary enough — the same condition as [`P0Mode::FitJointly`]
    /// ([`CalibrationConfig::min_log_spread`]), because with $y = P_0 - P$ the model is
    /// the line $y = \gamma x - G_i$ and its intercept is what the spread separates from
    /// the slope. Otherwise the RSU is fitted with G = 0 and flagged
    /// [`RECEIVER_GAIN_FALLBACK`](crate::CalibrationFlags::RECEIVER_GAIN_FALLBACK). See
    /// the crate docs ("Receiver gain") for when G is identifiable.
    Fit,
}

/// The settings of [`Calibrator`](crate::Calibrator). `Default` gives the documented
/// defaults; [`CalibrationConfig::validate`] checks a hand-built one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationConfig {
    /// The estimator (default [`FitMethod::LeastSquares`]).
    pub method: FitMethod,
    /// Known or fitted P0 (default [`P0Mode::Given`]).
    pub p0: P0Mode,
    /// Whether each receiver's gain G is fitted (default [`ReceiverGain::Zero`]); needs
    /// [`FitMethod::LeastSquares`] and [`P0Mode::Given`].
    #[serde(default)]
    pub receiver_gain: ReceiverGain,
    /// Beacons from anchors closer than this (m) are skipped (default 5 m). Near
    /// d0 the regressor $\log_{10}(d/d_0)$ tends to 0, Eq. 20 divides by it, and the
    /// far-field model of Eq. 1 does not hold; coincident RSUs (d = 0) land here.
    /// Beacons with d ≤ d0 are always skipped, whatever this value.
    pub min_distance_m: f64,
    /// The spread condition of [`P0Mode::FitJointly`]: the minimum beacon-weighted
    /// standard deviation of $\log_{10}(d/d_0)$, in decades (default 0.1, i.e. anchor
    /// distances varying by a factor of about 1.6 or more).
    pub min_log_spread: f64,
    /// Outlier trimming: a beacon is trimmed when its residual from a robust start
    /// line lies more than `trim_k` robust standard deviations from the median residual, the robust
    /// standard deviation being 1.4826·MAD of all the RSU's residuals, floored at
    /// [`CalibrationConfig::trim_floor_db`]. `None` disables trimming. Default 3.5
    /// (the modified z-score cut of Iglewicz & Hoaglin, 1993), which trims 0.05 % of
    /// Gaussian data.
    pub trim_k: Option<f64>,
    /// Trimming applies only to an RSU with at least this many usable beacons
    /// (default 10). The MAD of a handful of residuals is too noisy to tell an outlier
    /// from a large Gaussian residual (its relative standard deviation is about
    /// $1.17/\sqrt K$): with 4 beacons the 3.5-MAD cut would fall below 2σ in a
    /// sizeable fraction of cases and trim good data.
    pub trim_min_beacons: usize,
    /// Floor (dB) of the robust standard deviation used for trimming (default 1 dB):
    /// without it, noise-free or coarsely quantized RSSI (MAD = 0) would have every
    /// beacon with a nonzero residual trimmed.
    pub trim_floor_db: f64,
    /// The anchor consistency test against forged beacons (issue 15): before the
    /// beacon-level trimming, an anchor (sending RSU) whose beacons disagree **as a
    /// block** with the other anchors' is rejected with all its beacons. Its offset is
    /// the median residual of its beacons from the anchor-level robust line (the
    /// x-weighted median of the anchors' median ratios; Theil–Sen through the anchors'
    /// median RSSI for a joint fit), and it is rejected when
    /// $|o_l| > k\sqrt{(1.2533\,s)^2/n_l + \tau^2}$, with $s$ the within-anchor robust
    /// standard deviation, $n_l$ its beacons and τ = [`CalibrationConfig::anchor_floor_db`].
    /// `None` disables the test. Default 3.5. See the crate docs ("Forged beacons")
    /// for the breakdown it tolerates.
    #[serde(default = "default_anchor_k")]
    pub anchor_k: Option<f64>,
    /// The link-level allowance τ (dB) of the anchor test (default 2 dB): the offset a
    /// genuine anchor may carry as a block (static link shadowing, a P0 off by a little),
    /// so that only an anchor off by more than about k·τ = 7 dB is rejected.
    #[serde(default = "default_anchor_floor_db")]
    pub anchor_floor_db: f64,
    /// Smallest physically plausible exponent (default 1.5); smaller estimates are
    /// clamped to it and flagged [`CLAMPED`](crate::CalibrationFlags::CLAMPED).
    pub gamma_min: f64,
    /// Largest physically plausible exponent (default 8); larger estimates are clamped
    /// to it and flagged.
    pub gamma_max: f64,
    /// An RSU with fewer usable (kept) beacons falls back to its nominal γ
    /// (default 1).
    pub min_beacons: usize,
    /// An RSU with fewer usable anchors falls back to its nominal γ (default 1).
    pub min_anchors: usize,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            method: FitMethod::LeastSquares,
            p0: P0Mode::Given,
            receiver_gain: ReceiverGain::Zero,
            min_distance_m: 5.0,
            min_log_spread: 0.1,
            trim_k: Some(3.5),
            trim_min_beacons: 10,
            trim_floor_db: 1.0,
            anchor_k: default_anchor_k(),
            anchor_floor_db: default_anchor_floor_db(),
            gamma_min: 1.5,
            gamma_max: 8.0,
            min_beacons: 1,
            min_anchors: 1,
        }
    }
}

/// The default of [`CalibrationConfig::anchor_k`] (a configuration written before the
/// field existed gets the test too).
fn default_anchor_k() -> Option<f64> {
    Some(3.5)
}

/// The default of [`CalibrationConfig::anchor_floor_db`].
fn default_anchor_floor_db() -> f64 {
    2.0
}

impl CalibrationConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::Model`] wrapping [`cv2x_rss_model::Error::InvalidParameter`] (or
    /// `NonFinite`) naming the field: a non-finite or negative distance,
    /// spread or floor; `trim_k < 1` or `anchor_k < 1`; `gamma_min ≤ 0` or `gamma_min ≥ gamma_max`;
    /// `min_beacons` or `min_anchors` of 0; or [`FitMethod::PaperAverage`] with
    /// [`P0Mode::FitJointly`] (Eq. 20 needs P0 before it can divide).
    pub fn validate(&self) -> Result<()> {
        non_negative("min_distance_m", self.min_distance_m)?;
        non_negative("min_log_spread", self.min_log_spread)?;
        if let Some(k) = self.trim_k
            && !(k.is_finite() && k >= 1.0)
        {
            return Err(invalid(
                "trim_k",
                k,
                "must be finite and ≥ 1 (a tighter cut discards good data); use None to disable",
            ));
        }
        non_negative("trim_floor_db", self.trim_floor_db)?;
        if let Some(k) = self.anchor_k
            && !(k.is_finite() && k >= 1.0)
        {
            return Err(invalid("anchor_k", k, "must be finite and ≥ 1; use None to disable the anchor test"));
        }
        non_negative("anchor_floor_db", self.anchor_floor_db)?;
        positive("gamma_min", self.gamma_min)?;
        if !(self.gamma_max.is_finite() && self.gamma_max > self.gamma_min) {
            return Err(invalid("gamma_max", self.gamma_max, "must be finite and greater than gamma_min"));
        }
        at_least("min_beacons", self.min_beacons, 1)?;
        at_least("min_anchors", self.min_anchors, 1)?;
        if self.method == FitMethod::PaperAverage && self.p0 == P0Mode::FitJointly {
            return Err(cv2x_rss_model::Error::invalid_text(
                "p0",
                "fit_jointly",
                "the paper's average (Eq. 20-21) divides by a known P0; fit P0 jointly with method = least_squares",
            )
            .into());
        }
        if self.receiver_gain == ReceiverGain::Fit && (self.method, self.p0) != (FitMethod::LeastSquares, P0Mode::Given)
        {
            return Err(cv2x_rss_model::Error::invalid_text(
                "receiver_gain",
                "fit",
                "the receiver gain is the intercept of a least-squares fit with the senders' P0 given; a jointly \
                 fitted P0 would absorb it (P0 + G is one intercept), and Eq. 20-21 have no intercept",
            )
            .into());
        }
        Ok(())
    }
}

/// [`cv2x_rss_model::Error::invalid`] as this crate's error.
fn invalid(name: &'static str, value: f64, reason: &'static str) -> Error {
    cv2x_rss_model::Error::invalid(name, value, reason).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid() {
        assert_eq!(CalibrationConfig::default().validate(), Ok(()));
    }

    #[test]
    fn each_bad_field_is_named() {
        let base = CalibrationConfig::default();
        let cases: [(CalibrationConfig, &str); 14] = [
            (CalibrationConfig { receiver_gain: ReceiverGain::Fit, p0: P0Mode::FitJointly, ..base }, "receiver_gain"),
            (
                CalibrationConfig { receiver_gain: ReceiverGain::Fit, method: FitMethod::PaperAverage, ..base },
                "receiver_gain",
            ),
            (CalibrationConfig { anchor_k: Some(0.9), ..base }, "anchor_k"),
            (CalibrationConfig { anchor_floor_db: -1.0, ..base }, "anchor_floor_db"),
            (CalibrationConfig { min_distance_m: f64::NAN, ..base }, "min_distance_m"),
            (CalibrationConfig { min_distance_m: -1.0, ..base }, "min_distance_m"),
            (CalibrationConfig { min_log_spread: -0.1, ..base }, "min_log_spread"),
            (CalibrationConfig { trim_k: Some(0.5), ..base }, "trim_k"),
            (CalibrationConfig { trim_floor_db: f64::INFINITY, ..base }, "trim_floor_db"),
            (CalibrationConfig { gamma_min: 0.0, ..base }, "gamma_min"),
            (CalibrationConfig { gamma_max: 1.0, ..base }, "gamma_max"),
            (CalibrationConfig { min_beacons: 0, ..base }, "min_beacons"),
            (CalibrationConfig { min_anchors: 0, ..base }, "min_anchors"),
            (CalibrationConfig { method: FitMethod::PaperAverage, p0: P0Mode::FitJointly, ..base }, "p0"),
        ];
        for (config, field) in cases {
            match config.validate() {
                Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name, .. })) => assert_eq!(name, field),
                other => panic!("{field}: expected InvalidParameter, got {other:?}"),
            }
        }
    }

    #[test]
    fn an_enum_field_is_reported_by_its_name_not_a_number() {
        let c = CalibrationConfig { method: FitMethod::PaperAverage, p0: P0Mode::FitJointly, ..Default::default() };
        let text = c.validate().unwrap_err().to_string();
        assert!(text.starts_with("invalid parameter `p0` = fit_jointly: "), "{text}");
        let text =
            CalibrationConfig { min_distance_m: -1e300, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(text.contains("`min_distance_m` = -1e300"), "{text}");
    }

    #[test]
    fn trimming_can_be_disabled_and_the_paper_average_chosen() {
        let c = CalibrationConfig { trim_k: None, method: FitMethod::PaperAverage, ..CalibrationConfig::default() };
        assert_eq!(c.validate(), Ok(()));
    }
}
