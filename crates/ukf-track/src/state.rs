//! The state of the constant-velocity lane-changing (CVLC) model and its covariance.
//!
//! # State order
//! This crate uses the paper's Eq. 22 order **`[x, vₓ, y, v_y]`** everywhere: position
//! and velocity of one axis are adjacent, so the transition (Eq. 24) and the process noise
//! are block diagonal with one 2×2 block per axis. The matrix printed as Eq. 24 is written
//! for the order `[x, y, vₓ, v_y]`; [`Cvlc`](crate::Cvlc)'s `F` is that matrix with rows and
//! columns permuted (a test checks the permutation).
//!
//! # Units and frame
//! Metres and metres per second, in the local frame of [`cv2x_rss_model::types`]: x along the
//! road (longitudinal), y across it (lateral). The paper's §III-E calls x lateral, but its
//! Table II gives the vehicle speed as vₓ = 25 km/h; the project's frame follows Table II.

#![allow(non_snake_case)]

use cv2x_rss_model::{Position, Vector};
use nalgebra::{Matrix2, Matrix4, Vector4};

/// The CVLC state `[x, vₓ, y, v_y]` (m, m/s, m, m/s).
pub type State = Vector4<f64>;

/// The 4×4 covariance of a [`State`].
pub type StateCovariance = Matrix4<f64>;

/// Index of x in a [`State`].
pub const X: usize = 0;
/// Index of vₓ in a [`State`].
pub const VX: usize = 1;
/// Index of y in a [`State`].
pub const Y: usize = 2;
/// Index of v_y in a [`State`].
pub const VY: usize = 3;

/// A state estimate and its covariance (adskalman's `StateAndCovariance`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateAndCovariance {
    state: State,
    covariance: StateCovariance,
}

impl StateAndCovariance {
    /// Pairs a state with its covariance (not validated; filters validate on entry).
    pub fn new(state: State, covariance: StateCovariance) -> Self {
        StateAndCovariance { state, covariance }
    }

    /// The state `[x, vₓ, y, v_y]`.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The covariance `P`.
    pub fn covariance(&self) -> &StateCovariance {
        &self.covariance
    }

    /// The position `(x, y)` (m).
    pub fn position(&self) -> Position {
        Position::new(self.state[X], self.state[Y])
    }

    /// The velocity `(vₓ, v_y)` (m/s).
    pub fn velocity(&self) -> Vector {
        Vector::new(self.state[VX], self.state[VY])
    }

    /// The 2×2 covariance of the position, rows/columns `(x, y)` (m²).
    pub fn position_covariance(&self) -> Matrix2<f64> {
        let P = &self.covariance;
        Matrix2::new(P[(X, X)], P[(X, Y)], P[(Y, X)], P[(Y, Y)])
    }

    /// Splits into state and covariance.
    pub fn into_parts(self) -> (State, StateCovariance) {
        (self.state, self.covariance)
    }
}

/// The state `[x, vₓ, y, v_y]` from a position and a velocity.
pub fn state_from(position: Position, velocity: Vector) -> State {
    State::new(position.x, velocity.x, position.y, velocity.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_and_velocity_are_read_from_the_eq22_order() {
        let P = StateCovariance::from_fn(|r, c| (10 * r + c) as f64);
        let s = StateAndCovariance::new(State::new(1.0, 2.0, 3.0, 4.0), P);
        assert_eq!(s.position(), Position::new(1.0, 3.0));
        assert_eq!(s.velocity(), Vector::new(2.0, 4.0));
        // Rows/columns 0 and 2 of P.
        assert_eq!(s.position_covariance(), Matrix2::new(0.0, 2.0, 20.0, 22.0));
        assert_eq!(state_from(Position::new(1.0, 3.0), Vector::new(2.0, 4.0)), *s.state());
    }
}
