//! The one constant-velocity motion model of the project (Eq. 22–24): the transition and
//! the discrete white-noise-acceleration (DWNA) process noise, in the state order
//! `[x, vₓ, y, v_y]` (SPEC §6), shared by the bounds (`bounds::pcrb`), the fix-based
//! filters (`cv2x-ukf-track`), the raw-RSS tracker (`cv2x-rss-track`, which appends a
//! power-offset state) and LS-EKF (`cv2x-baselines`).
//!
//! # Reference
//! Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
//! Navigation*, Wiley 2001, §6.3.2 (DWNA: a constant acceleration per step).

use nalgebra::{Matrix2, Matrix4, SMatrix};

use crate::error::{Error, Result};

/// The constant-velocity transition over `dt_s` for a `D`-state vector whose first four
/// states are `[x, vₓ, y, v_y]`: $x \leftarrow x + v_x\Delta t$, $y \leftarrow y + v_y\Delta t$
/// (Eq. 22–24 in this order); the identity on any further state.
///
/// `D` must be at least 4 (a smaller `D` is a compile-time shape the project never uses;
/// it gets the identity).
pub fn cv_transition_n<const D: usize>(dt_s: f64) -> SMatrix<f64, D, D> {
    let mut f = SMatrix::<f64, D, D>::identity();
    if D >= 4 {
        f[(0, 1)] = dt_s;
        f[(2, 3)] = dt_s;
    }
    f
}

/// [`cv_transition_n`] for the 4-state `[x, vₓ, y, v_y]`.
pub fn cv_transition(dt_s: f64) -> Matrix4<f64> {
    cv_transition_n::<4>(dt_s)
}

/// One axis's DWNA noise block over `dt_s` for an acceleration of standard deviation
/// `sigma_mps2`: $\sigma_a^2\,g g^\top$ with $g = (\Delta t^2/2, \Delta t)$, i.e.
/// $\sigma_a^2\begin{pmatrix}\Delta t^4/4 & \Delta t^3/2\\ \Delta t^3/2 & \Delta t^2\end{pmatrix}$
/// (rank one). No argument check: see [`dwna_process_noise`].
///
/// # Units
/// s, m/s²; the block in m², m²/s, m²/s².
pub fn dwna_axis_block(sigma_mps2: f64, dt_s: f64) -> Matrix2<f64> {
    let s2 = sigma_mps2 * sigma_mps2;
    let (g0, g1) = (0.5 * dt_s * dt_s, dt_s);
    Matrix2::new(s2 * g0 * g0, s2 * g0 * g1, s2 * g0 * g1, s2 * g1 * g1)
}

/// The DWNA process noise of the 4-state model: [`dwna_axis_block`] on each axis, along
/// (x) and across (y) the road.
///
/// # Errors
/// [`Error::NonFinite`] or [`Error::InvalidParameter`] for a negative or non-finite
/// `dt_s`, `accel_sigma_x_mps2` or `accel_sigma_y_mps2`.
pub fn dwna_process_noise(dt_s: f64, accel_sigma_x_mps2: f64, accel_sigma_y_mps2: f64) -> Result<Matrix4<f64>> {
    for (name, v) in
        [("dt_s", dt_s), ("accel_sigma_x_mps2", accel_sigma_x_mps2), ("accel_sigma_y_mps2", accel_sigma_y_mps2)]
    {
        if !v.is_finite() {
            return Err(Error::NonFinite { name });
        }
        if v < 0.0 {
            return Err(Error::invalid(name, v, "must not be negative"));
        }
    }
    Ok(per_axis(&dwna_axis_block(accel_sigma_x_mps2, dt_s), &dwna_axis_block(accel_sigma_y_mps2, dt_s)))
}

/// Two per-axis 2 × 2 blocks on the diagonal of the 4-state matrix (`[x, vₓ]`, `[y, v_y]`).
pub fn per_axis(along: &Matrix2<f64>, across: &Matrix2<f64>) -> Matrix4<f64> {
    let mut q = Matrix4::zeros();
    q.fixed_view_mut::<2, 2>(0, 0).copy_from(along);
    q.fixed_view_mut::<2, 2>(2, 2).copy_from(across);
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_transition_moves_position_by_velocity_times_dt() {
        let x = nalgebra::Vector4::new(1.0, 2.0, 3.0, -4.0);
        assert_eq!(cv_transition(0.5) * x, nalgebra::Vector4::new(2.0, 2.0, 1.0, -4.0));
        let f5 = cv_transition_n::<5>(0.5);
        assert_eq!(f5.fixed_view::<4, 4>(0, 0).into_owned(), cv_transition(0.5));
        assert_eq!(f5[(4, 4)].to_bits(), 1.0f64.to_bits());
    }

    #[test]
    fn dwna_is_the_covariance_of_a_constant_acceleration_over_the_step() {
        // A constant acceleration a over Δt moves the position by aΔt²/2 and the
        // velocity by aΔt: the covariance is σ² g gᵀ. By hand for σ = 2, Δt = 0.5:
        // g = (0.125, 0.5), σ² g gᵀ = 4 · [[0.015625, 0.0625], [0.0625, 0.25]].
        let b = dwna_axis_block(2.0, 0.5);
        assert_eq!(b, Matrix2::new(0.0625, 0.25, 0.25, 1.0));
        let q = dwna_process_noise(0.5, 2.0, 1.0).unwrap();
        assert_eq!(q.fixed_view::<2, 2>(0, 0).into_owned(), b);
        assert_eq!(q.fixed_view::<2, 2>(2, 2).into_owned(), dwna_axis_block(1.0, 0.5));
        assert_eq!(q[(0, 2)].to_bits(), 0.0f64.to_bits());
        assert!(dwna_process_noise(-1.0, 1.0, 1.0).is_err());
        assert!(dwna_process_noise(0.1, f64::NAN, 1.0).is_err());
    }
}
