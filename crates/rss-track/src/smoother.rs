//! The fixed-interval Rauch–Tung–Striebel smoother over a recorded track, for offline
//! logs: every estimate then uses the readings after it as well as before.
//!
//! For steps k = K−1, …, 0 of one segment (a segment ends where the track restarts),
//!
//! $$C_k = P_k F_{k+1}^\top \bar P_{k+1}^{-1},\qquad
//!   \mathbf x^s_k = \mathbf x_k + C_k(\mathbf x^s_{k+1} - \bar{\mathbf x}_{k+1}),\qquad
//!   P^s_k = P_k + C_k (P^s_{k+1} - \bar P_{k+1}) C_k^\top,$$
//!
//! with $(\bar{\mathbf x}_{k+1}, \bar P_{k+1})$ the prediction and $(\mathbf x_k, P_k)$ the
//! filtered estimate. For the iterated EKF this is the extended RTS smoother: the
//! measurement nonlinearity enters only through the filtered estimates, and the motion
//! model is linear, so no relinearisation is needed.
//!
//! # Reference
//! H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of linear
//! dynamic systems", AIAA J. 3(8), 1965; Särkkä, *Bayesian Filtering and Smoothing*
//! (2013), Thm. 8.2.
#![allow(non_snake_case)]

use nalgebra::SMatrix;

use crate::filter::{Gaussian, positive_definite};

/// One recorded filter step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<const D: usize> {
    /// The epoch's time (s).
    pub time_s: f64,
    /// The prediction interval that led to it (s; 0 at a start).
    pub dt_s: f64,
    /// The road's turn over that interval (rad; 0 without a road-aligned model, see
    /// [`crate::model::road_transition`]).
    pub turn_rad: f64,
    /// The prediction (the start prior at a start).
    pub predicted: Gaussian<D>,
    /// The filtered estimate.
    pub filtered: Gaussian<D>,
    /// Whether the track (re)started here: no smoothing across it.
    pub restart: bool,
}

/// The smoothed estimates, one per step (module docs); `transition(dt, turn)` is the
/// motion model's F over a step of `dt` seconds in which the road turns by `turn`
/// radians.
pub fn smooth<const D: usize>(
    steps: &[Step<D>],
    transition: impl Fn(f64, f64) -> SMatrix<f64, D, D>,
) -> Vec<Gaussian<D>> {
    let mut out: Vec<Gaussian<D>> = steps.iter().map(|s| s.filtered).collect();
    for k in (0..steps.len().saturating_sub(1)).rev() {
        let next = &steps[k + 1];
        if next.restart {
            continue; // the last step of a segment keeps its filtered estimate
        }
        let Some(chol) = positive_definite(&next.predicted.P) else { continue };
        let F = transition(next.dt_s, next.turn_rad);
        let f = &steps[k].filtered;
        // C = P Fᵀ P̄⁻¹, computed as (P̄⁻¹ F P)ᵀ since P̄ and P are symmetric.
        let C = chol.solve(&(F * f.P)).transpose();
        let s = out[k + 1];
        let x = f.x + C * (s.x - next.predicted.x);
        let P = f.P + C * (s.P - next.predicted.P) * C.transpose();
        let P = (P + P.transpose()) * 0.5;
        if positive_definite(&P).is_some() {
            out[k] = Gaussian { x, P };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn two_steps_of_a_random_walk_match_the_batch_posterior() {
        // A scalar random walk (embedded as a 2-state system with a decoupled second
        // state): x1 = x0 + w, w ~ N(0, q), measurements z0, z1 with variance r, prior
        // N(0, p0). The smoothed x0 is the batch posterior mean, computed here by hand
        // from the joint Gaussian.
        let (p0, q, r, z0, z1) = (4.0, 1.0, 2.0, 1.0, 3.0);
        // Filter at k = 0.
        let k0 = p0 / (p0 + r);
        let (x0, pf0) = (k0 * z0, (1.0 - k0) * p0);
        // Predict and update at k = 1.
        let (xp1, pp1) = (x0, pf0 + q);
        let k1 = pp1 / (pp1 + r);
        let (x1, pf1) = (xp1 + k1 * (z1 - xp1), (1.0 - k1) * pp1);
        let g = |x: f64, p: f64| Gaussian { x: Vector2::new(x, 0.0), P: Matrix2::new(p, 0.0, 0.0, 1.0) };
        let steps = [
            Step { time_s: 0.0, dt_s: 0.0, turn_rad: 0.0, predicted: g(0.0, p0), filtered: g(x0, pf0), restart: true },
            Step {
                time_s: 1.0,
                dt_s: 1.0,
                turn_rad: 0.0,
                predicted: g(xp1, pp1),
                filtered: g(x1, pf1),
                restart: false,
            },
        ];
        let s = smooth(&steps, |_, _| Matrix2::identity());
        // Batch: minimise x0²/p0 + (x1−x0)²/q + (z0−x0)²/r + (z1−x1)²/r.
        let a = Matrix2::new(1.0 / p0 + 1.0 / q + 1.0 / r, -1.0 / q, -1.0 / q, 1.0 / q + 1.0 / r);
        let b = Vector2::new(z0 / r, z1 / r);
        let cov = a.try_inverse().unwrap();
        let mean = cov * b;
        assert_relative_eq!(s[0].x[0], mean[0], epsilon = 1e-12);
        assert_relative_eq!(s[1].x[0], mean[1], epsilon = 1e-12);
        assert_relative_eq!(s[0].P[(0, 0)], cov[(0, 0)], epsilon = 1e-12);
        // Nothing is smoothed across a restart.
        let mut cut = steps;
        cut[1].restart = true;
        assert_eq!(smooth(&cut, |_, _| Matrix2::identity())[0], steps[0].filtered);
    }
}
