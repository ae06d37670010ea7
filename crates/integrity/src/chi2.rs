//! χ² thresholds of the integrity tests, in this crate's argument order and error type:
//! thin wrappers of the workspace's one χ² implementation, [`cv2x_rss_model::chi2`]
//! (regularized incomplete gamma, accurate in the far upper tail), plus the K-factor of
//! an integrity risk. The tests compare against printed tables.

use crate::error::{Result, probability};

/// P(X > x) for X ~ χ²(dof) (0 for `dof` = 0 or a NaN `x`: nothing to test).
pub fn chi2_sf(dof: usize, x: f64) -> f64 {
    cv2x_rss_model::chi2::chi2_sf(x, dof).unwrap_or(0.0)
}

/// The upper-tail quantile of χ²(dof): the x with P(X > x) = `alpha`.
///
/// # Errors
/// [`Error::Model`](crate::Error::Model) (an invalid parameter, named) for `dof` = 0 or `alpha` outside
/// (0, 1).
///
/// # Example
/// ```
/// // Tables: χ²₁ at 0.1 % is 10.828, χ²₂ at 5 % is 5.991.
/// assert!((cv2x_integrity::chi2_quantile(1, 1e-3)? - 10.828).abs() < 1e-3);
/// assert!((cv2x_integrity::chi2_quantile(2, 0.05)? - 5.991).abs() < 1e-3);
/// # Ok::<(), cv2x_integrity::Error>(())
/// ```
pub fn chi2_quantile(dof: usize, alpha: f64) -> Result<f64> {
    probability("alpha", alpha)?;
    cv2x_rss_model::param::at_least("dof", dof, 1)?;
    Ok(cv2x_rss_model::chi2::chi2_upper_quantile(alpha, dof)?)
}

/// The two-sided standard normal quantile K with P(|Z| > K) = `alpha` (the K-factor of
/// an integrity risk): √(χ²₁ quantile).
///
/// # Errors
/// As [`chi2_quantile`].
pub fn k_factor(alpha: f64) -> Result<f64> {
    chi2_quantile(1, alpha).map(f64::sqrt)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Upper-tail quantiles printed in the NIST/SEMATECH e-Handbook, Table 1.3.6.7.4, and
    /// (1e-5, 1e-7) from Abramowitz & Stegun Table 26.8 / the closed form for 2 dof.
    #[test]
    fn quantiles_match_the_printed_tables() {
        let table = [
            (1, 0.05, 3.841),
            (1, 0.01, 6.635),
            (1, 0.001, 10.828),
            (2, 0.001, 13.816),
            (3, 0.001, 16.266),
            (3, 0.05, 7.815),
            (5, 0.01, 15.086),
            (10, 0.05, 18.307),
            (20, 0.001, 45.315),
            (1, 1e-5, 19.511),
            (2, 1e-7, 32.236),
        ];
        for (dof, alpha, x) in table {
            let q = chi2_quantile(dof, alpha).unwrap();
            assert!((q - x).abs() < 2e-3, "χ²_{dof}({alpha}) = {q}, table {x}");
        }
    }

    #[test]
    fn two_degrees_of_freedom_have_a_closed_form() {
        for alpha in [0.3, 1e-2, 1e-4, 1e-9] {
            let q = chi2_quantile(2, alpha).unwrap();
            assert!((q + 2.0 * f64::ln(alpha)).abs() < 1e-8 * q);
        }
    }

    #[test]
    fn the_k_factor_of_1e_3_is_3_29() {
        assert!((k_factor(1e-3).unwrap() - 3.2905).abs() < 1e-4);
        assert!((k_factor(0.05).unwrap() - 1.95996).abs() < 1e-4);
    }

    #[test]
    fn bad_probabilities_and_zero_dof_are_refused() {
        assert!(chi2_quantile(1, 0.0).is_err());
        assert!(chi2_quantile(1, 1.0).is_err());
        assert!(chi2_quantile(1, f64::NAN).is_err());
        assert!(chi2_quantile(0, 0.1).is_err());
    }
}
