//! The χ² distribution — cumulative distribution, survival function and quantiles —
//! shared by the innovation gates and consistency tests of the filters and by the
//! integrity tests (one implementation for the workspace).
//!
//! `F(x; k) = P(k/2, x/2)`, the regularized lower incomplete gamma function, evaluated by
//! its power series below `a + 1` and by Lentz's continued fraction for the upper tail
//! above (Numerical Recipes, 3rd ed., §6.2); quantiles by bisection. Accurate to about
//! 10⁻¹² in probability for the degrees of freedom used here (1 to a few thousand), and
//! to about 10⁻¹² relative in the upper tail however small it is.

use crate::error::{Error, Result};
use crate::param;

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, 9 coefficients; relative error
/// below 10⁻¹⁴).
fn ln_gamma(x: f64) -> f64 {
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
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularized incomplete gamma functions (P(a, x), Q(a, x) = 1 − P), a > 0,
/// x ≥ 0, each computed where it is accurate: P from its series below a + 1, Q from its
/// continued fraction above, the other as the complement, so that a tiny upper tail
/// (a false-alarm probability of 10⁻⁹) keeps its relative accuracy.
fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let log_prefactor = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        // Series: P = e^{−x} x^a / Γ(a+1) Σₙ xⁿ / ((a+1)…(a+n)).
        let (mut ap, mut del) = (a, 1.0 / a);
        let mut sum = del;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        let p = (sum.ln() + log_prefactor).exp().min(1.0);
        (p, 1.0 - p)
    } else {
        // Continued fraction for Q = 1 − P (modified Lentz).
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
        let q = (log_prefactor + h.ln()).exp().min(1.0);
        (1.0 - q, q)
    }
}

fn check_dof(dof: usize) -> Result<f64> {
    param::at_least("dof", dof, 1).map(|k| k as f64)
}

/// The χ² cumulative distribution function `Pr(X ≤ x)` with `dof` degrees of freedom.
///
/// # Errors
/// [`Error::InvalidParameter`] (name `dof`) for `dof = 0`; [`Error::NonFinite`] for a
/// NaN `x`.
pub fn chi2_cdf(x: f64, dof: usize) -> Result<f64> {
    let k = check_dof(dof)?;
    if x.is_nan() {
        return Err(Error::NonFinite { name: "x" });
    }
    if x == f64::INFINITY {
        return Ok(1.0);
    }
    Ok(gamma_pq(k / 2.0, x / 2.0).0)
}

/// The χ² survival function `Pr(X > x)`, accurate however small.
///
/// # Errors
/// As [`chi2_cdf`].
pub fn chi2_sf(x: f64, dof: usize) -> Result<f64> {
    let k = check_dof(dof)?;
    if x.is_nan() {
        return Err(Error::NonFinite { name: "x" });
    }
    if x == f64::INFINITY {
        return Ok(0.0);
    }
    Ok(gamma_pq(k / 2.0, x / 2.0).1)
}

/// The `x` at which the monotone `tail(x)` (increasing when `increasing`) crosses
/// `target`, by doubling then bisection; 200 halvings exhaust double precision.
fn bisect(dof: usize, target: f64, increasing: bool, tail: impl Fn(f64) -> Result<f64>) -> Result<f64> {
    let below = |v: f64| if increasing { v < target } else { v > target };
    let (mut lo, mut hi) = (0.0, (dof as f64).max(1.0));
    while below(tail(hi)?) {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if below(tail(mid)?) {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// The χ² quantile: the `x` with `Pr(X ≤ x) = p` for `dof` degrees of freedom.
///
/// # Errors
/// [`Error::InvalidParameter`] for `dof = 0` or `p` outside the open interval (0, 1).
pub fn chi2_quantile(p: f64, dof: usize) -> Result<f64> {
    param::open_probability("p", p)?;
    check_dof(dof)?;
    bisect(dof, p, true, |x| chi2_cdf(x, dof))
}

/// The upper-tail χ² quantile: the `x` with `Pr(X > x) = alpha` (a test threshold at
/// false-alarm probability `alpha`), accurate for `alpha` down to the smallest doubles.
///
/// # Errors
/// [`Error::InvalidParameter`] for `dof = 0` or `alpha` outside (0, 1).
pub fn chi2_upper_quantile(alpha: f64, dof: usize) -> Result<f64> {
    param::open_probability("alpha", alpha)?;
    check_dof(dof)?;
    bisect(dof, alpha, false, |x| chi2_sf(x, dof))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn even_dof_cdf_matches_the_closed_form() {
        // For k = 2m: F(x) = 1 − e^{−x/2} Σ_{j<m} (x/2)^j / j!.
        for (k, x) in [(2usize, 0.3), (2, 7.0), (4, 1.0), (4, 9.0), (10, 12.5), (20, 40.0)] {
            let h = x / 2.0;
            let (mut term, mut sum) = (1.0, 0.0);
            for j in 0..k / 2 {
                if j > 0 {
                    term *= h / j as f64;
                }
                sum += term;
            }
            assert_relative_eq!(chi2_cdf(x, k).unwrap(), 1.0 - (-h).exp() * sum, max_relative = 1e-12);
        }
        // k = 1: F(x) = erf(√(x/2)); at x = 1, erf(1/√2) = 0.682689492137086.
        assert_relative_eq!(chi2_cdf(1.0, 1).unwrap(), 0.682_689_492_137_086, max_relative = 1e-12);
    }

    #[test]
    fn quantiles_match_published_tables() {
        // Abramowitz & Stegun Table 26.8 / any χ² table.
        assert_relative_eq!(chi2_quantile(0.95, 4).unwrap(), 9.487_729, max_relative = 1e-6);
        assert_relative_eq!(chi2_quantile(0.025, 4).unwrap(), 0.484_419, max_relative = 1e-5);
        assert_relative_eq!(chi2_quantile(0.975, 4).unwrap(), 11.143_287, max_relative = 1e-6);
        assert_relative_eq!(chi2_quantile(0.99, 2).unwrap(), 9.210_340, max_relative = 1e-6);
        // k = 2 in closed form: −2 ln(1 − p).
        assert_relative_eq!(chi2_quantile(0.999, 2).unwrap(), -2.0 * 0.001f64.ln(), max_relative = 1e-12);
    }

    #[test]
    fn large_dof_quantiles_match_wilson_hilferty() {
        // Wilson–Hilferty: k (1 − 2/(9k) + z √(2/(9k)))³, relative error ~1e-4 at k = 400.
        let k = 400.0;
        for (p, z) in [(0.025, -1.959_963_985), (0.975, 1.959_963_985)] {
            let c: f64 = 2.0 / (9.0 * k);
            let wh = k * (1.0 - c + z * c.sqrt()).powi(3);
            assert_relative_eq!(chi2_quantile(p, 400).unwrap(), wh, max_relative = 5e-4);
        }
    }

    #[test]
    fn upper_quantiles_keep_their_accuracy_in_the_far_tail() {
        // NIST/SEMATECH Table 1.3.6.7.4 and, for 2 dof, the closed form −2 ln α.
        for (dof, alpha, x) in [(1, 0.001, 10.828), (3, 0.05, 7.815), (20, 0.001, 45.315), (1, 1e-5, 19.511)] {
            assert!((chi2_upper_quantile(alpha, dof).unwrap() - x).abs() < 2e-3, "{dof} {alpha}");
        }
        for alpha in [0.3, 1e-4, 1e-9, 1e-15] {
            let q = chi2_upper_quantile(alpha, 2).unwrap();
            assert_relative_eq!(q, -2.0 * alpha.ln(), max_relative = 1e-10);
            assert_relative_eq!(chi2_sf(q, 2).unwrap(), alpha, max_relative = 1e-9);
        }
        assert_relative_eq!(chi2_sf(1.0, 1).unwrap() + chi2_cdf(1.0, 1).unwrap(), 1.0, max_relative = 1e-15);
    }

    #[test]
    fn bad_arguments_are_typed_errors() {
        assert!(chi2_upper_quantile(0.0, 1).is_err() && chi2_upper_quantile(0.5, 0).is_err());
        assert!(chi2_quantile(1.0, 4).is_err());
        assert!(chi2_quantile(0.0, 4).is_err());
        assert!(chi2_quantile(0.5, 0).is_err());
        assert!(chi2_cdf(f64::NAN, 2).is_err());
    }
}
