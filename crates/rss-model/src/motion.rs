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

/// The acceleration covariance of a vehicle whose accelerations along and across its
/// road are independent, in a frame where the road runs at angle θ to the x axis:
/// $\Sigma_a = R(\theta)\,\mathrm{diag}(\sigma_\text{along}^2, \sigma_\text{across}^2)\,R(\theta)^\top$,
/// with the road's unit direction $(\cos\theta, \sin\theta)$ given as
/// `(cos_theta, sin_theta)` (a road's tangent is a unit vector; no trigonometry needed).
///
/// At θ = 0, `(1, 0)`, the result is `diag(σ_along², σ_across²)` **bit for bit**: the
/// cross term is written $cs\,\sigma_\text{along}^2 - cs\,\sigma_\text{across}^2$ (two
/// `+0` products, whose difference is `+0`) rather than $cs(\sigma_\text{along}^2 -
/// \sigma_\text{across}^2)$, which would give `−0` when σ_along < σ_across. No argument
/// check: see [`dwna_process_noise_rotated`].
///
/// # Units
/// m/s²; the covariance in m²/s⁴.
pub fn along_across_covariance(sigma_along: f64, sigma_across: f64, cos_theta: f64, sin_theta: f64) -> Matrix2<f64> {
    let (a, b) = (sigma_along * sigma_along, sigma_across * sigma_across);
    let (c, s) = (cos_theta, sin_theta);
    let cs = c * s;
    let xy = cs * a - cs * b;
    Matrix2::new(c * c * a + s * s * b, xy, xy, s * s * a + c * c * b)
}

/// The DWNA process noise of the 4-state model for a 2-D acceleration of covariance
/// `accel_cov` (x, y) held constant over the step: $Q = G\Sigma_a G^\top$ with
/// $G = \begin{pmatrix} g & 0\\ 0 & g\end{pmatrix}$ in the state order `[x, vₓ, y, v_y]`,
/// $g = (\Delta t^2/2, \Delta t)$, i.e. $Q_{(2i+k),(2j+l)} = \Sigma_{a,ij}\,g_k g_l$ — the
/// per-axis blocks of [`dwna_axis_block`] scaled by Σₐ's variances, and x/y cross blocks
/// $\Sigma_{a,xy}\,g g^\top$ (Bar-Shalom et al. 2001, §6.3.2, with a correlated
/// acceleration vector). With a diagonal `accel_cov` it equals
/// [`dwna_process_noise`]'s matrix bit for bit (every product is formed in the same
/// order). No argument check.
///
/// # Units
/// s, m²/s⁴; the noise in m², m²/s, m²/s².
pub fn dwna_correlated(accel_cov: &Matrix2<f64>, dt_s: f64) -> Matrix4<f64> {
    let g = [0.5 * dt_s * dt_s, dt_s];
    let mut q = Matrix4::zeros();
    for i in 0..2 {
        for j in 0..2 {
            let s2 = accel_cov[(i, j)];
            for k in 0..2 {
                for l in 0..2 {
                    // `s2 * gₖ * gₗ` with the smaller index first, as `dwna_axis_block`.
                    let (lo, hi) = if k <= l { (g[k], g[l]) } else { (g[l], g[k]) };
                    q[(2 * i + k, 2 * j + l)] = s2 * lo * hi;
                }
            }
        }
    }
    q
}

/// The DWNA process noise of a vehicle on a road at heading `heading_rad` from the x
/// axis: the along/across accelerations (σ_along, σ_across) rotated into the frame,
/// [`along_across_covariance`] then [`dwna_correlated`]. At heading 0 it is
/// [`dwna_process_noise`]`(dt_s, σ_along, σ_across)` bit for bit; at any heading it is
/// that matrix rotated, $T Q T^\top$ with $T$ the rotation of both position and
/// velocity (tested).
///
/// # Errors
/// [`Error::NonFinite`] or [`Error::InvalidParameter`] for a negative or non-finite
/// `dt_s`, `accel_sigma_along_mps2` or `accel_sigma_across_mps2`; [`Error::NonFinite`]
/// for a non-finite `heading_rad`.
///
/// # Units
/// s, m/s², rad.
pub fn dwna_process_noise_rotated(
    dt_s: f64,
    accel_sigma_along_mps2: f64,
    accel_sigma_across_mps2: f64,
    heading_rad: f64,
) -> Result<Matrix4<f64>> {
    for (name, v) in [
        ("dt_s", dt_s),
        ("accel_sigma_along_mps2", accel_sigma_along_mps2),
        ("accel_sigma_across_mps2", accel_sigma_across_mps2),
    ] {
        if !v.is_finite() {
            return Err(Error::NonFinite { name });
        }
        if v < 0.0 {
            return Err(Error::invalid(name, v, "must not be negative"));
        }
    }
    if !heading_rad.is_finite() {
        return Err(Error::NonFinite { name: "heading_rad" });
    }
    let (s, c) = heading_rad.sin_cos();
    Ok(dwna_correlated(&along_across_covariance(accel_sigma_along_mps2, accel_sigma_across_mps2, c, s), dt_s))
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

    /// The bits of a matrix, to compare exactly (no float `==`).
    fn bits(m: &Matrix4<f64>) -> Vec<u64> {
        m.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn the_rotated_dwna_at_heading_zero_is_the_diagonal_one_bit_for_bit() {
        for (dt, along, across) in [(0.1, 0.5, 1.0), (0.5, 2.0, 1.0), (3.7, 0.3, 0.1), (1e-3, 0.0, 1.0)] {
            let diagonal = dwna_process_noise(dt, along, across).unwrap();
            assert_eq!(bits(&dwna_process_noise_rotated(dt, along, across, 0.0).unwrap()), bits(&diagonal));
            let cov = along_across_covariance(along, across, 1.0, 0.0);
            assert_eq!(bits(&dwna_correlated(&cov, dt)), bits(&diagonal));
        }
        assert!(dwna_process_noise_rotated(0.1, -1.0, 1.0, 0.0).is_err());
        assert!(dwna_process_noise_rotated(0.1, 1.0, 1.0, f64::INFINITY).is_err());
    }

    #[test]
    fn the_rotated_dwna_is_the_diagonal_one_rotated() {
        // Independently: with T the rotation of position and of velocity by θ (state
        // order [x, vₓ, y, v_y]), a state in road coordinates [a, v_a, c, v_c] maps to
        // T·s, so its noise is T Q_road Tᵀ with Q_road the diagonal DWNA.
        for theta in [0.3, 30f64.to_radians(), 110f64.to_radians(), -2.5, std::f64::consts::PI] {
            let (dt, along, across) = (0.4, 0.5, 1.0);
            let (s, c) = theta.sin_cos();
            #[rustfmt::skip]
            let t = Matrix4::new(
                c, 0.0, -s, 0.0,
                0.0, c, 0.0, -s,
                s, 0.0, c, 0.0,
                0.0, s, 0.0, c,
            );
            let road = dwna_process_noise(dt, along, across).unwrap();
            let want = t * road * t.transpose();
            let got = dwna_process_noise_rotated(dt, along, across, theta).unwrap();
            assert!((got - want).amax() <= 1e-15 * want.amax(), "θ = {theta}: {got} against {want}");
            // A road in the opposite direction is the same road (θ + π).
            let back = dwna_process_noise_rotated(dt, along, across, theta + std::f64::consts::PI).unwrap();
            assert!((back - got).amax() <= 1e-15 * got.amax());
        }
        // Isotropic acceleration is invariant under any rotation.
        let iso = dwna_process_noise_rotated(0.4, 0.7, 0.7, 1.1).unwrap();
        let diagonal = dwna_process_noise(0.4, 0.7, 0.7).unwrap();
        assert!((iso - diagonal).amax() <= 1e-15 * diagonal.amax());
    }
}
