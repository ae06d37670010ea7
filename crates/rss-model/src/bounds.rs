//! Cramér–Rao bounds: the physical limit every method is measured against (SPEC §2).
//!
//! Four bounds, all evaluated at the **true** vehicle position:
//!
//! - [`crlb`]: the Cramér–Rao lower bound of a single 2-D fix from N RSS readings whose
//!   path-loss models (P0, γᵢ, σᵢ) are known;
//! - [`crlb_unknown_p0`]: the same with one common unknown P0 offset, a nuisance
//!   parameter estimated jointly with the position;
//! - [`PosteriorCrb`] / [`track_posterior_crb`]: the posterior CRB of a constant-velocity
//!   track (Tichavský, Muravchik & Nehorai 1998), which adds the information carried
//!   over from earlier epochs by the motion model;
//! - [`ShadowedPcrb`] / [`track_posterior_crb_shadowed`]: the same track bound when the
//!   shadowing is correlated along the path (Gudmundson 1991), with each heard link's
//!   shadowing as a Gauss–Markov state ([`correlated`]).
//!
//! The derivations are in the submodules' documentation: [`fisher`] (the
//! information of a fix, the unknown-P0 Schur complement, distances below d0),
//! [`pcrb`] (the information-form recursion and why it needs no $Q^{-1}$) and [`correlated`]
//! (the augmented state and its covariance-form recursion). Every item is
//! re-exported here, so `bounds::crlb` and `bounds::fisher::crlb` are the same function.
//!
//! # Example
//! ```
//! use cv2x_rss_model::bounds::{self, Link};
//! use cv2x_rss_model::{LogDistance, Position};
//!
//! let model = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
//! let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
//! let vehicle = Position::new(30.0, 8.0);
//!
//! let known = bounds::crlb_for_rsus(vehicle, &rsus, &model)?;
//! let unknown = bounds::crlb_unknown_p0(vehicle, rsus.iter().map(|&p| Link::new(p, model)))?;
//! assert!(known.rmse_m() > 0.0 && unknown.mse_m2() >= known.mse_m2());
//! println!("RMSE ≥ {:.2} m (P0 known), ≥ {:.2} m (P0 unknown)", known.rmse_m(), unknown.rmse_m());
//! # Ok::<(), cv2x_rss_model::Error>(())
//! ```
//!
//! # Reference
//! Eq. 1 of the paper (the signal model). N. Patwari et al., "Relative location
//! estimation in wireless sensor networks", IEEE Trans. Signal Process. 51(8), 2003
//! (the RSS CRB). P. Tichavský, C. H. Muravchik, A. Nehorai, "Posterior Cramér–Rao bounds
//! for discrete-time nonlinear filtering", IEEE Trans. Signal Process. 46(5), 1998.
//! Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with Applications to Tracking
//! and Navigation*, Wiley 2001, ch. 6 (DWNA model, α-β filter steady state).

pub mod correlated;
pub mod fisher;
pub mod pcrb;

pub use correlated::{
    GaussMarkovShadowing, ShadowedPcrb, ShadowedReading, epoch_shadowed_readings, last_uses,
    track_posterior_crb_shadowed,
};

pub use fisher::{
    Link, PositionBound, SINGULAR_RCOND, crlb, crlb_for_rsus, crlb_unknown_p0, epoch_links,
    joint_information_unknown_p0, links_for_rsus, position_information,
};
pub use pcrb::{
    PcrbStep, PosteriorCrb, cv_transition, dwna_process_noise, embed_position_information, epoch_position_information,
    position_block, track_posterior_crb,
};

/// Helpers shared by the tests of both submodules.
#[cfg(test)]
mod test_support {
    use std::f64::consts::PI;

    use nalgebra::Vector2;

    use crate::path_loss::LogDistance;
    use crate::types::Position;

    /// The test model: P0 = −40 dBm, d0 = 1 m, the given γ and σ.
    pub(super) fn model(gamma: f64, sigma: f64) -> LogDistance {
        LogDistance::new(-40.0, gamma, 1.0, sigma).unwrap()
    }

    /// N RSUs evenly spaced on a circle of radius `r` around `centre`, first at angle `phase`.
    pub(super) fn ring(centre: Position, r: f64, n: usize, phase: f64) -> Vec<Position> {
        (0..n)
            .map(|k| {
                let a = phase + 2.0 * PI * k as f64 / n as f64;
                centre + r * Vector2::new(a.cos(), a.sin())
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<PositionBound>();
        check::<PosteriorCrb>();
        check::<PcrbStep>();
        check::<Link>();
        check::<ShadowedPcrb>();
        check::<GaussMarkovShadowing>();
    }
}
