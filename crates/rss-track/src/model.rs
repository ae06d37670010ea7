//! The two models of the tracker, as functions (STYLE rule 28): the constant-velocity
//! motion model with DWNA process noise, and the raw-RSS observation model of Eq. 1 with
//! its Jacobian.
//!
//! # State
//! `[x, vₓ, y, v_y]` (m, m/s; the order of SPEC §6 and `cv2x_rss_model::bounds`), and
//! with the power offset a fifth state b (dB) at index [`OFFSET`]: the state dimension
//! `D` is a const generic, 4 or 5.
//!
//! # Observation (Eq. 1)
//! Reading i of RSU φᵢ with model (P0ᵢ, γᵢ, d0, σᵢ):
//!
//! $$h_i(\mathbf x) = P_{0,i} + b - 10\gamma_i\log_{10}\frac{d_i}{d_0},\qquad
//!   d_i = \lVert(x, y) - \varphi_i\rVert,$$
//!
//! $$\frac{\partial h_i}{\partial (x, y)} = -\frac{10\gamma_i}{\ln 10}\,\frac{(x, y) - \varphi_i}{d_i^2},
//!   \qquad \frac{\partial h_i}{\partial b} = 1,$$
//!
//! with $d_i$ clamped to $d_0$ as in [`LogDistance::mean_rssi_dbm`](cv2x_rss_model::LogDistance::mean_rssi_dbm)
//! (inside the d0 disc the mean is flat and the position gradient zero). The variance of
//! a reading is $\sigma_i^2$, plus $(10\log_{10}(d_i/d_0))^2\,\mathrm{se}(\hat\gamma_i)^2$
//! when the standard error of the C-RSU exponent is known (first-order propagation of
//! the exponent's error through Eq. 1).
#![allow(non_snake_case)]

use std::f64::consts::LN_10;

use cv2x_rss_model::{Error, Observation, Result};
use nalgebra::{SMatrix, SVector, Vector2};

/// The index of the power offset b in a 5-state vector.
pub const OFFSET: usize = 4;

/// Whether a `D`-state vector carries the power offset.
pub const fn has_offset<const D: usize>() -> bool {
    D > OFFSET
}

/// The constant-velocity transition over `dt_s` (Eq. 22–24 in the order
/// `[x, vₓ, y, v_y]`), the identity on b.
pub fn transition<const D: usize>(dt_s: f64) -> SMatrix<f64, D, D> {
    cv2x_rss_model::motion::cv_transition_n::<D>(dt_s)
}

/// The road-following constant-velocity transition over `dt_s` for a road that turns by
/// `turn_rad` over the step: the velocity turns with the road, $v' = R(\Delta\theta)\,v$,
/// and the position moves along the chord of that turn,
/// $p' = p + \frac{\sin(\Delta\theta/2)}{\Delta\theta/2} R(\Delta\theta/2)\,v\,\Delta t$
/// (exact for a constant speed on a circular arc: the coordinated-turn model with the
/// turn rate ω = Δθ/Δt the road's, Bar-Shalom et al. 2001, §11.7.1); the identity on b. At
/// `turn_rad = 0` — every step on a straight road — it is [`transition`] bit for bit.
///
/// Why: on a curve a constant-velocity prediction leaves the road tangentially, and
/// the filter lags to the outside of the curve (measured on a 300 m radius at 12 m/s:
/// 1.1 m outward on average, `tests/tracker.rs`). The turn is the road's, not a state:
/// see [`road_turn`].
pub fn road_transition<const D: usize>(dt_s: f64, turn_rad: f64) -> SMatrix<f64, D, D> {
    let mut f = transition::<D>(dt_s);
    if turn_rad.abs() > 0.0 && D >= 4 {
        let (s, c) = turn_rad.sin_cos();
        let sh = (0.5 * turn_rad).sin();
        // Position rows (the coordinated turn): x' = x + Δt (sin Δθ/Δθ) vₓ −
        // Δt ((1 − cos Δθ)/Δθ) v_y, likewise y'; 1 − cos Δθ written 2 sin²(Δθ/2), which
        // does not cancel for a small turn.
        let a = dt_s * s / turn_rad;
        let b = dt_s * 2.0 * sh * sh / turn_rad;
        f[(0, 1)] = a;
        f[(0, 3)] = -b;
        f[(2, 1)] = b;
        f[(2, 3)] = a;
        // Velocity rows: v' = R(Δθ) v.
        f[(1, 1)] = c;
        f[(1, 3)] = -s;
        f[(3, 1)] = s;
        f[(3, 3)] = c;
    }
    f
}

/// The road's turn over one prediction from state `x`: the signed angle from the road's
/// direction at the position to its direction at the constant-velocity prediction
/// $p + v\Delta t$, `direction` being the road's unit direction at a point (`None`: no
/// road, no turn). It is held fixed in the Jacobian (its derivative with respect to the
/// state, the curvature times Δt per m/s, is neglected). The sign of the road's
/// direction does not matter: a vehicle driving against the polyline's order sees the
/// same change of direction.
pub fn road_turn<const D: usize>(
    x: &SVector<f64, D>,
    dt_s: f64,
    direction: impl Fn(&cv2x_rss_model::Position) -> Option<Vector2<f64>>,
) -> f64 {
    let here = cv2x_rss_model::Position::new(x[0], x[2]);
    let there = cv2x_rss_model::Position::new(x[0] + x[1] * dt_s, x[2] + x[3] * dt_s);
    match (direction(&here), direction(&there)) {
        (Some(a), Some(b)) => turn_between(&a, &b),
        _ => 0.0,
    }
}

/// The signed angle from unit vector `a` to unit vector `b` (rad, in (−π, π]); exactly
/// 0 for `a = b`.
pub fn turn_between(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x * b.y - a.y * b.x).atan2(a.dot(b))
}

/// The DWNA process noise over `dt_s`: per axis the project's one
/// [`cv2x_rss_model::motion::dwna_axis_block`]; and a random walk $q_b\,\Delta t$ on b.
pub fn process_noise<const D: usize>(dt_s: f64, accel_sigma_mps2: [f64; 2], offset_drift: f64) -> SMatrix<f64, D, D> {
    let mut Q = SMatrix::<f64, D, D>::zeros();
    for (axis, &s) in accel_sigma_mps2.iter().enumerate() {
        let i = 2 * axis;
        Q.fixed_view_mut::<2, 2>(i, i).copy_from(&cv2x_rss_model::motion::dwna_axis_block(s, dt_s));
    }
    if has_offset::<D>() {
        Q[(OFFSET, OFFSET)] = offset_drift * offset_drift * dt_s;
    }
    Q
}

/// [`process_noise`] with the acceleration covariance aligned to a road of unit
/// direction `direction` $(\cos\theta, \sin\theta)$:
/// $\Sigma_a = R(\theta)\,\mathrm{diag}(\sigma_\text{along}^2, \sigma_\text{across}^2)\,R(\theta)^\top$
/// and $Q = G\Sigma_a G^\top$ ([`cv2x_rss_model::motion::dwna_correlated`], whose x/y
/// cross blocks are $\Sigma_{a,xy}\,g g^\top$); the same random walk on b. `None` is
/// [`process_noise`] itself, and `(1, 0)` gives its matrix bit for bit.
pub fn process_noise_along<const D: usize>(
    dt_s: f64,
    accel_sigma_mps2: [f64; 2],
    direction: Option<Vector2<f64>>,
    offset_drift: f64,
) -> SMatrix<f64, D, D> {
    let Some(u) = direction else { return process_noise::<D>(dt_s, accel_sigma_mps2, offset_drift) };
    let cov = cv2x_rss_model::motion::along_across_covariance(accel_sigma_mps2[0], accel_sigma_mps2[1], u.x, u.y);
    let q4 = cv2x_rss_model::motion::dwna_correlated(&cov, dt_s);
    let mut Q = SMatrix::<f64, D, D>::zeros();
    Q.fixed_view_mut::<4, 4>(0, 0).copy_from(&q4);
    if has_offset::<D>() {
        Q[(OFFSET, OFFSET)] = offset_drift * offset_drift * dt_s;
    }
    Q
}

/// One reading's predicted value, gradient and variance at a state.
#[derive(Debug, Clone, Copy)]
pub struct Linearised<const D: usize> {
    /// $h_i(\mathbf x)$ (dBm).
    pub mean_dbm: f64,
    /// $\nabla h_i(\mathbf x)$ (dB/m, dB·s/m, dB/dB).
    pub gradient: SVector<f64, D>,
    /// The reading's variance at this state (dB²).
    pub variance_db2: f64,
}

/// Eq. 1 and its Jacobian for observation `o` at state `x` (module docs), with the
/// exponent's standard error `gamma_se` if known.
///
/// # Errors
/// [`Error::InvalidParameter`] (name `sigma_db`) for a model with σ = 0, whose reading
/// would carry infinite information.
pub fn linearise<const D: usize>(x: &SVector<f64, D>, o: &Observation, gamma_se: Option<f64>) -> Result<Linearised<D>> {
    let m = &o.path_loss;
    if m.sigma_db() <= 0.0 {
        return Err(Error::invalid("sigma_db", m.sigma_db(), "a raw-RSS update needs σ > 0 (σ = 0 is an exact range)"));
    }
    let dx = x[0] - o.rsu_position.x;
    let dy = x[2] - o.rsu_position.y;
    let d2 = dx * dx + dy * dy;
    let d0 = m.d0_m();
    let mut gradient = SVector::<f64, D>::zeros();
    let offset = if has_offset::<D>() { x[OFFSET] } else { 0.0 };
    if has_offset::<D>() {
        gradient[OFFSET] = 1.0;
    }
    let (mean_dbm, log_ratio) = if d2 < d0 * d0 {
        (m.p0_dbm() + offset, 0.0)
    } else {
        let log_ratio = 0.5 * (d2 / (d0 * d0)).log10();
        let k = -10.0 * m.exponent() / (LN_10 * d2);
        gradient[0] = k * dx;
        gradient[2] = k * dy;
        (m.p0_dbm() + offset - 10.0 * m.exponent() * log_ratio, log_ratio)
    };
    let mut variance_db2 = m.sigma_db() * m.sigma_db();
    if let Some(se) = gamma_se {
        let l = 10.0 * log_ratio * se;
        variance_db2 += l * l;
    }
    Ok(Linearised { mean_dbm, gradient, variance_db2 })
}

/// The Huber weight $\psi(e)/e$ of a standardised residual e: 1 inside ±k, k/|e|
/// outside (Huber 1964).
pub fn huber_weight(e: f64, k: Option<f64>) -> f64 {
    match k {
        Some(k) if e.abs() > k => k / e.abs(),
        _ => 1.0,
    }
}

/// Twice the Huber loss, $2\rho_k(e)$: $e^2$ inside ±k, $2k|e| - k^2$ outside (the
/// Gaussian $e^2$ for `None`).
pub fn huber_cost(e: f64, k: Option<f64>) -> f64 {
    match k {
        Some(k) if e.abs() > k => 2.0 * k * e.abs() - k * k,
        _ => e * e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use cv2x_rss_model::{LogDistance, Position, RsuId};

    fn obs(model: LogDistance) -> Observation {
        Observation { rsu: RsuId::from(0), rsu_position: Position::new(3.0, -4.0), rssi_dbm: -70.0, path_loss: model }
    }

    #[test]
    fn the_mean_is_eq_1_and_the_gradient_matches_finite_differences() {
        let m = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let x = SVector::<f64, 5>::from_column_slice(&[23.0, 7.0, 11.0, 0.1, 1.5]);
        let l = linearise(&x, &obs(m), Some(0.05)).unwrap();
        let d = (20.0f64).hypot(15.0);
        assert_relative_eq!(l.mean_dbm, m.mean_rssi_dbm(d) + 1.5, epsilon = 1e-12);
        let h = 1e-6;
        for i in 0..5 {
            let mut xp = x;
            xp[i] += h;
            let mut xm = x;
            xm[i] -= h;
            let fd = (linearise(&xp, &obs(m), None).unwrap().mean_dbm
                - linearise(&xm, &obs(m), None).unwrap().mean_dbm)
                / (2.0 * h);
            assert_relative_eq!(l.gradient[i], fd, epsilon = 1e-7);
        }
        // σ² + (10 log10 d · se)².
        assert_relative_eq!(l.variance_db2, 4.0 + (10.0 * d.log10() * 0.05).powi(2), epsilon = 1e-12);
        let l4 = linearise(&SVector::<f64, 4>::from_column_slice(&[23.0, 7.0, 11.0, 0.1]), &obs(m), None).unwrap();
        assert_relative_eq!(l4.mean_dbm, m.mean_rssi_dbm(d), epsilon = 1e-12);
    }

    #[test]
    fn inside_the_reference_disc_the_position_gradient_is_zero() {
        let m = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let x = SVector::<f64, 4>::from_column_slice(&[3.2, 0.0, -4.1, 0.0]);
        let l = linearise(&x, &obs(m), None).unwrap();
        assert_relative_eq!(l.mean_dbm, -25.0);
        assert!(l.gradient.norm() < 1e-300);
        let zero = m.with_sigma_db(0.0).unwrap();
        assert!(matches!(linearise(&x, &obs(zero), None), Err(Error::InvalidParameter { name: "sigma_db", .. })));
    }

    #[test]
    fn the_process_noise_is_the_shared_dwna_model() {
        let q = process_noise::<4>(0.3, [0.5, 1.0], 0.0);
        let r = cv2x_rss_model::bounds::dwna_process_noise(0.3, 0.5, 1.0).unwrap();
        assert_relative_eq!(q, r, epsilon = 1e-15);
        let q5 = process_noise::<5>(2.0, [0.5, 1.0], 0.1);
        assert_relative_eq!(q5[(OFFSET, OFFSET)], 0.02, epsilon = 1e-15);
        let f = transition::<5>(2.0);
        assert_relative_eq!(
            f * SVector::<f64, 5>::new(1.0, 2.0, 3.0, -1.0, 4.0),
            SVector::<f64, 5>::new(5.0, 2.0, 1.0, -1.0, 4.0)
        );
    }

    #[test]
    fn the_road_aligned_noise_is_the_shared_rotated_model_and_the_old_one_along_x() {
        let bits = |m: &SMatrix<f64, 5, 5>| m.iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
        let old = process_noise::<5>(0.1, [0.5, 1.0], 0.01);
        assert_eq!(bits(&process_noise_along::<5>(0.1, [0.5, 1.0], None, 0.01)), bits(&old));
        assert_eq!(bits(&process_noise_along::<5>(0.1, [0.5, 1.0], Some(Vector2::new(1.0, 0.0)), 0.01)), bits(&old));
        let theta = 0.7f64;
        let q = process_noise_along::<5>(0.3, [0.5, 1.0], Some(Vector2::new(theta.cos(), theta.sin())), 0.01);
        let shared = cv2x_rss_model::motion::dwna_process_noise_rotated(0.3, 0.5, 1.0, theta).unwrap();
        assert_relative_eq!(q.fixed_view::<4, 4>(0, 0).into_owned(), shared, max_relative = 1e-14);
        assert_relative_eq!(q[(OFFSET, OFFSET)], 0.01 * 0.01 * 0.3, epsilon = 1e-18);
        assert!(q[(0, 2)].abs() > 1e-6, "the x/y cross terms appear: {q}");
    }

    #[test]
    fn the_road_transition_follows_a_circle_and_is_the_cv_one_on_a_straight_road() {
        let bits = |m: &SMatrix<f64, 5, 5>| m.iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
        assert_eq!(bits(&road_transition::<5>(0.1, 0.0)), bits(&transition::<5>(0.1)));
        // A vehicle at (ρ, 0) on a circle of radius ρ about the origin, speed v
        // counter-clockwise: after Δt it is at ρ(cos ωΔt, sin ωΔt) with velocity
        // v(−sin ωΔt, cos ωΔt), ω = v/ρ. The road turns by ωΔt.
        let (rho, v, dt) = (300.0, 12.0, 0.5);
        let w = v / rho * dt;
        let x = SVector::<f64, 5>::new(rho, 0.0, 0.0, v, 1.0);
        let got = road_transition::<5>(dt, w) * x;
        let want = SVector::<f64, 5>::new(rho * w.cos(), -v * w.sin(), rho * w.sin(), v * w.cos(), 1.0);
        assert_relative_eq!(got, want, epsilon = 1e-9);
        // The turn between two directions, and none between equal ones.
        let a = Vector2::new(1.0, 0.0);
        assert_relative_eq!(turn_between(&a, &Vector2::new(0.0, 1.0)), std::f64::consts::FRAC_PI_2);
        assert_eq!(turn_between(&a, &a).to_bits(), 0.0f64.to_bits());
        let road = |p: &cv2x_rss_model::Position| Some(Vector2::new(-p.y, p.x).normalize());
        assert_relative_eq!(road_turn(&x, dt, road), (v * dt / rho).atan(), epsilon = 1e-12);
    }

    #[test]
    fn huber_weights_and_costs_agree() {
        assert_relative_eq!(huber_weight(1.0, Some(2.0)), 1.0);
        assert_relative_eq!(huber_weight(-10.0, Some(2.0)), 0.2);
        assert_relative_eq!(huber_weight(10.0, None), 1.0);
        // The cost is continuous at k and its derivative 2ψ(e) = 2 w(e) e.
        assert_relative_eq!(huber_cost(2.0, Some(2.0)), 4.0);
        let h = 1e-6;
        let e = 5.0;
        let d = (huber_cost(e + h, Some(2.0)) - huber_cost(e - h, Some(2.0))) / (2.0 * h);
        assert_relative_eq!(d, 2.0 * huber_weight(e, Some(2.0)) * e, epsilon = 1e-6);
    }
}
