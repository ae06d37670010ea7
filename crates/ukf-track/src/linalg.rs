//! Small numerical helpers shared by the filters: symmetrization, validation of
//! user-supplied covariance matrices, and a Cholesky factorisation with a documented
//! jitter fallback.
//!
//! # Why a fallback
//! A covariance that is positive definite in exact arithmetic can lose that property in
//! floating point after many updates (the subtraction `P⁻ − K S Kᵀ` cancels most of `P⁻`
//! when the measurement is much more precise than the prediction). Every filter step
//! therefore symmetrizes `P`, and the factorisation used to draw sigma points or to invert
//! `S` retries with a small diagonal jitter before giving up with a typed error. It never
//! returns a factor containing NaN.

#![allow(non_snake_case)]

use nalgebra::{Cholesky, Const, SMatrix};

use crate::error::{Error, Result, invalid, non_finite};

/// The smallest jitter tried, relative to the largest diagonal entry of the matrix.
pub const JITTER_START: f64 = 1e-12;
/// The largest jitter tried, relative to the largest diagonal entry of the matrix.
pub const JITTER_MAX: f64 = 1e-6;

/// `(A + Aᵀ) / 2`: removes the asymmetry rounding leaves in a covariance.
pub fn symmetrize<const N: usize>(A: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (A + A.transpose()) * 0.5
}

/// The Cholesky factorisation of a symmetric matrix, with the jitter fallback.
///
/// Tries `A` itself first. If that fails (a non-positive pivot), retries with
/// `A + ε·s·I` for `ε = 10⁻¹², 10⁻¹¹, …, 10⁻⁶` ([`JITTER_START`] to [`JITTER_MAX`]), where
/// `s` is the largest absolute diagonal entry of `A`: the jitter is far below any
/// physically meaningful variance of the matrix, so it only repairs rounding. Returns the
/// factorisation and the jitter added (0 when none was needed).
///
/// # Errors
/// [`NonFinite`](cv2x_rss_model::Error::NonFinite) if `A` holds NaN or infinity; [`Error::NotPositiveDefinite`]
/// (with `name`) if even the largest jitter does not make `A` positive definite — a
/// genuinely indefinite matrix, not rounding.
pub fn robust_cholesky<const N: usize>(
    name: &'static str,
    A: &SMatrix<f64, N, N>,
) -> Result<(Cholesky<f64, Const<N>>, f64)> {
    if A.iter().any(|v| !v.is_finite()) {
        return Err(non_finite(name));
    }
    if let Some(c) = Cholesky::new(*A) {
        return Ok((c, 0.0));
    }
    let scale = A.diagonal().amax().max(f64::MIN_POSITIVE);
    let mut eps = JITTER_START;
    while eps <= JITTER_MAX * (1.0 + 1e-9) {
        let jitter = eps * scale;
        let mut B = *A;
        for i in 0..N {
            B[(i, i)] += jitter;
        }
        if let Some(c) = Cholesky::new(B) {
            return Ok((c, jitter));
        }
        eps *= 10.0;
    }
    Err(Error::NotPositiveDefinite { name, max_jitter: JITTER_MAX * scale })
}

/// Validates a user-supplied covariance: finite, symmetric (to a relative 10⁻⁹) and
/// positive definite without jitter. Returns it exactly symmetrized.
///
/// # Errors
/// [`NonFinite`](cv2x_rss_model::Error::NonFinite), [`InvalidParameter`](cv2x_rss_model::Error::InvalidParameter) (asymmetric) or
/// [`Error::NotPositiveDefinite`], each naming `name`.
pub fn validate_covariance<const N: usize>(name: &'static str, A: &SMatrix<f64, N, N>) -> Result<SMatrix<f64, N, N>> {
    if A.iter().any(|v| !v.is_finite()) {
        return Err(non_finite(name));
    }
    let asym = (A - A.transpose()).amax();
    if asym > 1e-9 * A.amax() {
        return Err(invalid(name, asym, "a covariance matrix must be symmetric"));
    }
    let S = symmetrize(A);
    if Cholesky::new(S).is_none() {
        return Err(Error::NotPositiveDefinite { name, max_jitter: 0.0 });
    }
    Ok(S)
}

/// Whether `A` is exactly symmetric and admits a Cholesky factorisation without jitter.
pub fn is_symmetric_positive_definite<const N: usize>(A: &SMatrix<f64, N, N>) -> bool {
    A.iter().all(|v| v.is_finite()) && A == &A.transpose() && Cholesky::new(*A).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};
    use nalgebra::{Matrix2, Matrix3};

    #[test]
    fn positive_definite_matrices_factor_without_jitter() {
        let A = Matrix2::new(4.0, 2.0, 2.0, 3.0);
        let (c, jitter) = robust_cholesky("A", &A).unwrap();
        assert_abs_diff_eq!(jitter, 0.0);
        // L = [[2, 0], [1, √2]] by hand.
        assert_relative_eq!(c.l(), Matrix2::new(2.0, 0.0, 1.0, 2f64.sqrt()), epsilon = 1e-15);
    }

    #[test]
    fn a_rank_deficient_covariance_is_repaired_by_a_tiny_jitter() {
        // vvᵀ is positive semi-definite with a zero eigenvalue: rounding-level trouble.
        let v = nalgebra::Vector3::new(1.0, 2.0, 3.0);
        let A = v * v.transpose();
        let (c, jitter) = robust_cholesky("A", &A).unwrap();
        assert!(jitter > 0.0 && jitter <= JITTER_MAX * 9.0);
        assert_relative_eq!(c.l() * c.l().transpose(), A, epsilon = 1e-5);
    }

    #[test]
    fn an_indefinite_matrix_is_a_typed_error_not_a_nan_factor() {
        let A = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, 1.0));
        assert!(matches!(robust_cholesky("P", &A), Err(Error::NotPositiveDefinite { name: "P", .. })));
        let mut B = Matrix2::identity();
        B[(0, 1)] = f64::NAN;
        assert_eq!(robust_cholesky("P", &B).err(), Some(Error::Model(cv2x_rss_model::Error::NonFinite { name: "P" })));
    }

    #[test]
    fn validation_rejects_asymmetric_and_indefinite_covariances() {
        assert!(matches!(
            validate_covariance("R", &Matrix2::new(1.0, 0.5, 0.0, 1.0)),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "R", .. }))
        ));
        assert!(matches!(
            validate_covariance("R", &Matrix2::new(1.0, 2.0, 2.0, 1.0)),
            Err(Error::NotPositiveDefinite { name: "R", .. })
        ));
        assert!(validate_covariance("R", &Matrix2::new(1.0, 0.5, 0.5, 1.0)).is_ok());
    }
}
