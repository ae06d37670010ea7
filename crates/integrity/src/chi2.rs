//! χ² quantiles without a statistics dependency (`statrs` is not in the tree).
//!
//! The upper-tail quantile $x$ with $Q(k/2, x/2) = \alpha$ is found by bisection on the
//! regularized upper incomplete gamma function $Q$, evaluated by its power series
//! below $a + 1$ and by its continued fraction (modified Lentz) above (Numerical
//! Recipes, 3rd ed., §6.2), with $\ln\Gamma$ from the Lanczos approximation (g = 7,
//! 9 terms; relative error below 1e-13). Bisection to a relative width of 1e-12 makes
//! the quantile accurate to about 1e-10 relative, far below what a test threshold needs;
//! the tests compare against printed tables.

use crate::error::{Error, Result, probability};

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularized upper incomplete gamma function Q(a, x) = Γ(a, x)/Γ(a), a > 0, x ≥ 0.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let ln_front = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        // Series of P(a, x) = e^{-x} x^a / Γ(a+1) Σ x^n / ((a+1)…(a+n)).
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        1.0 - sum * ln_front.exp()
    } else {
        // Continued fraction of Q(a, x), modified Lentz.
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        ln_front.exp() * h
    }
}

/// P(X > x) for X ~ χ²(dof).
pub fn chi2_sf(dof: usize, x: f64) -> f64 {
    gamma_q(0.5 * dof as f64, 0.5 * x)
}

/// The upper-tail quantile of χ²(dof): the x with P(X > x) = `alpha`.
///
/// # Errors
/// [`Error::InvalidParameter`] for `dof` = 0 or `alpha` outside (0, 1).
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
    if dof == 0 {
        return Err(Error::InvalidParameter {
            name: "dof",
            value: 0.0,
            reason: "needs at least one degree of freedom",
        });
    }
    let (mut lo, mut hi) = (0.0_f64, (dof as f64).max(1.0));
    while chi2_sf(dof, hi) > alpha {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_sf(dof, mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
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
    fn ln_gamma_matches_factorials() {
        assert!((ln_gamma(5.0) - 24.0_f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
    }

    #[test]
    fn bad_probabilities_and_zero_dof_are_refused() {
        assert!(chi2_quantile(1, 0.0).is_err());
        assert!(chi2_quantile(1, 1.0).is_err());
        assert!(chi2_quantile(1, f64::NAN).is_err());
        assert!(chi2_quantile(0, 0.1).is_err());
    }
}
