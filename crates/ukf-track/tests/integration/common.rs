//! Helpers shared by the integration tests: a seeded truth simulator of the CV model
//! written independently of the crate's `Cvlc` (from the DWNA definition), and matrix
//! comparisons.

#![allow(non_snake_case, dead_code)]

use nalgebra::{Matrix4, SVector, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A seeded generator for run `run` of a Monte-Carlo experiment with base seed `seed`.
pub fn rng(seed: u64, run: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(run);
    r
}

/// A standard normal draw.
pub fn gauss(r: &mut ChaCha8Rng) -> f64 {
    Normal::new(0.0, 1.0).unwrap().sample(r)
}

/// One step of the true constant-velocity motion with DWNA noise, written from the
/// definition: a constant acceleration a ~ N(0, σ²) per axis over the step.
pub fn truth_step(x: &Vector4<f64>, dt: f64, sigma_long: f64, sigma_lat: f64, r: &mut ChaCha8Rng) -> Vector4<f64> {
    let ax = sigma_long * gauss(r);
    let ay = sigma_lat * gauss(r);
    Vector4::new(
        x[0] + x[1] * dt + 0.5 * ax * dt * dt,
        x[1] + ax * dt,
        x[2] + x[3] * dt + 0.5 * ay * dt * dt,
        x[3] + ay * dt,
    )
}

/// A draw from N(m, P) via the Cholesky factor of P.
pub fn draw<const N: usize>(
    m: &SVector<f64, N>,
    P: &nalgebra::SMatrix<f64, N, N>,
    r: &mut ChaCha8Rng,
) -> SVector<f64, N> {
    let L = P.cholesky().unwrap().l();
    let w = SVector::<f64, N>::from_fn(|_, _| gauss(r));
    m + L * w
}

/// The largest entry-wise difference relative to max(1, |b|).
pub fn rel_diff<const R: usize, const C: usize>(
    a: &nalgebra::SMatrix<f64, R, C>,
    b: &nalgebra::SMatrix<f64, R, C>,
) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| (x - y).abs() / y.abs().max(1.0)).fold(0.0, f64::max)
}

/// A diagonal 4×4 matrix.
pub fn diag4(a: f64, b: f64, c: f64, d: f64) -> Matrix4<f64> {
    Matrix4::from_diagonal(&Vector4::new(a, b, c, d))
}
