//! Least-squares fits of the log-distance model (Eq. 1) on calibration data, with
//! standard errors.
//!
//! The model of one reading of receiver (or anchor) `i` at distance `d` is
//! `RSS = a_i − 10 γ_i log10(d / 1 m) + e`, `e ~ N(0, σ²)`. Three fits share one ordinary
//! least-squares solver ([`ols`]):
//!
//! - [`fit_common`]: one `(P0, γ)` for every receiver;
//! - [`fit_per_group`]: `(P0_i, γ_i)` for each receiver alone;
//! - [`fit_offsets_common_gamma`]: an intercept `a_i` per receiver and one common γ (the
//!   POWDER receivers are uncalibrated, so each has its own gain).
//!
//! Standard errors are the usual OLS ones, `σ̂² (XᵀX)⁻¹` with `σ̂²` the residual variance
//! over `n − p`; readings of one sample are not independent (shared position error,
//! shadowing that is correlated in space), so they understate the true uncertainty.

use anyhow::{Result, ensure};
use nalgebra::{DMatrix, DVector};

/// One calibration reading: which receiver (an index into the fit's groups), the
/// horizontal distance (m) and the RSS (dBm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The receiver's index (0-based, dense).
    pub group: usize,
    /// Distance between transmitter and receiver (m), > 0.
    pub distance_m: f64,
    /// Received signal strength (dBm).
    pub rssi_dbm: f64,
}

/// A fitted value with its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The value.
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
}

/// An OLS solution: coefficients, standard errors, residual σ and the sample count.
#[derive(Debug, Clone, PartialEq)]
pub struct Ols {
    /// The coefficients with standard errors, in the design's column order.
    pub coefficients: Vec<Estimate>,
    /// The residual standard deviation (dB), over `n − p` degrees of freedom.
    pub sigma_db: f64,
    /// The number of samples.
    pub n: usize,
}

/// Ordinary least squares of `y` on the rows of `x` (each a dense row of `p` values).
///
/// # Errors
/// Fewer samples than `p + 1`, or a singular normal matrix.
pub fn ols(x: &[Vec<f64>], y: &[f64]) -> Result<Ols> {
    let (n, p) = (y.len(), x.first().map_or(0, Vec::len));
    ensure!(n == x.len(), "{} design rows for {} observations", x.len(), n);
    ensure!(p > 0 && n > p, "{n} samples cannot fit {p} coefficients");
    let xm = DMatrix::from_fn(n, p, |i, j| x[i][j]);
    let yv = DVector::from_column_slice(y);
    let xtx = xm.transpose() * &xm;
    let inv = xtx.try_inverse().ok_or_else(|| anyhow::anyhow!("singular design (a receiver without spread?)"))?;
    let beta = &inv * (xm.transpose() * &yv);
    let resid = &yv - &xm * &beta;
    #[allow(clippy::cast_precision_loss)]
    let s2 = resid.norm_squared() / (n - p) as f64;
    let coefficients = (0..p).map(|j| Estimate { value: beta[j], std_error: (s2 * inv[(j, j)]).sqrt() }).collect();
    Ok(Ols { coefficients, sigma_db: s2.sqrt(), n })
}

/// A `(P0, γ)` model with standard errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelFit {
    /// P0 at d0 = 1 m (dBm).
    pub p0_dbm: Estimate,
    /// The path-loss exponent.
    pub gamma: Estimate,
    /// Residual σ (dB).
    pub sigma_db: f64,
    /// Samples used.
    pub n: usize,
}

/// The regressor of γ: −10 log10(d / 1 m).
fn slope_x(d: f64) -> f64 {
    -10.0 * d.log10()
}

/// One `(P0, γ)` for all samples.
///
/// # Errors
/// As [`ols`].
pub fn fit_common(samples: &[Sample]) -> Result<ModelFit> {
    let x: Vec<Vec<f64>> = samples.iter().map(|s| vec![1.0, slope_x(s.distance_m)]).collect();
    let y: Vec<f64> = samples.iter().map(|s| s.rssi_dbm).collect();
    let f = ols(&x, &y)?;
    Ok(ModelFit { p0_dbm: f.coefficients[0], gamma: f.coefficients[1], sigma_db: f.sigma_db, n: f.n })
}

/// `(P0_i, γ_i)` for each of `groups` receivers, fitted on that receiver's samples alone.
///
/// # Errors
/// As [`ols`] for any receiver (naming it).
pub fn fit_per_group(samples: &[Sample], groups: usize) -> Result<Vec<ModelFit>> {
    (0..groups)
        .map(|g| {
            let mine: Vec<Sample> = samples.iter().copied().filter(|s| s.group == g).collect();
            fit_common(&mine).map_err(|e| e.context(format!("receiver group {g}")))
        })
        .collect()
}

/// Per-receiver intercepts with one common γ.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFit {
    /// `a_i`, the intercept (RSS at 1 m in that receiver's uncalibrated units), per group.
    pub intercepts: Vec<Estimate>,
    /// The common exponent.
    pub gamma: Estimate,
    /// Residual σ (dB).
    pub sigma_db: f64,
    /// Samples used.
    pub n: usize,
}

/// Intercepts `a_0 … a_{groups−1}` and one γ (a dummy-variable regression).
///
/// # Errors
/// As [`ols`] (e.g. a group without samples makes the design singular).
pub fn fit_offsets_common_gamma(samples: &[Sample], groups: usize) -> Result<OffsetFit> {
    let x: Vec<Vec<f64>> = samples
        .iter()
        .map(|s| {
            let mut row = vec![0.0; groups + 1];
            row[s.group] = 1.0;
            row[groups] = slope_x(s.distance_m);
            row
        })
        .collect();
    let y: Vec<f64> = samples.iter().map(|s| s.rssi_dbm).collect();
    let f = ols(&x, &y)?;
    Ok(OffsetFit {
        intercepts: f.coefficients[..groups].to_vec(),
        gamma: f.coefficients[groups],
        sigma_db: f.sigma_db,
        n: f.n,
    })
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    /// Noise-free samples of `RSS = p0 − 10 γ log10 d` at a few distances.
    fn exact(group: usize, p0: f64, gamma: f64) -> Vec<Sample> {
        [1.0, 2.0, 5.0, 10.0, 40.0]
            .map(|d: f64| Sample { group, distance_m: d, rssi_dbm: p0 - 10.0 * gamma * d.log10() })
            .to_vec()
    }

    #[test]
    fn common_fit_recovers_a_noise_free_model() {
        let f = fit_common(&exact(0, -40.0, 2.5)).unwrap();
        assert_abs_diff_eq!(f.p0_dbm.value, -40.0, epsilon = 1e-9);
        assert_abs_diff_eq!(f.gamma.value, 2.5, epsilon = 1e-9);
        assert!(f.sigma_db < 1e-9);
    }

    #[test]
    fn offsets_with_a_common_gamma_recover_each_receivers_gain() {
        let mut s = exact(0, -40.0, 3.0);
        s.extend(exact(1, -52.0, 3.0));
        let f = fit_offsets_common_gamma(&s, 2).unwrap();
        assert_abs_diff_eq!(f.intercepts[0].value, -40.0, epsilon = 1e-9);
        assert_abs_diff_eq!(f.intercepts[1].value, -52.0, epsilon = 1e-9);
        assert_abs_diff_eq!(f.gamma.value, 3.0, epsilon = 1e-9);
    }

    #[test]
    fn standard_errors_follow_the_textbook_formula() {
        // y = 1 + 2 x with residuals ±1 at x = 0, 0, 2, 2: σ̂² = 4/2 = 2,
        // var(slope) = σ̂² / Sxx = 2 / 4.
        let x = vec![vec![1.0, 0.0], vec![1.0, 0.0], vec![1.0, 2.0], vec![1.0, 2.0]];
        let y = [2.0, 0.0, 6.0, 4.0];
        let f = ols(&x, &y).unwrap();
        assert_abs_diff_eq!(f.coefficients[1].value, 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(f.coefficients[1].std_error, 0.5f64.sqrt(), epsilon = 1e-12);
        assert_abs_diff_eq!(f.sigma_db, 2.0f64.sqrt(), epsilon = 1e-12);
    }

    #[test]
    fn a_group_without_samples_is_an_error() {
        assert!(fit_offsets_common_gamma(&exact(0, -40.0, 3.0), 2).is_err());
        assert!(fit_per_group(&exact(0, -40.0, 3.0), 2).is_err());
    }
}
