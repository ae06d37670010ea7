//! CV2X-LOCA-RSS: a robust iterated-EKF tracker on the raw RSS of C-V2X roadside units.
//!
//! CV2X-LOCA filters per-snapshot SDP fixes (stage 4 of the paper); each fix is a lossy,
//! correlated summary of the snapshot's readings. This crate's [`RssTracker`] updates on
//! the readings themselves, each through Eq. 1 with its RSU's own path-loss model (the
//! C-RSU γ̂ᵢ when stage 3 ran), and keeps the SDP fix as its initialiser and fallback.
//!
//! # Brief overview
//! - [`RssTracker`]: the [`Tracker`](cv2x_rss_model::Tracker) of one vehicle; a state
//!   `[x, vₓ, y, v_y]` plus the vehicle's power offset b, the constant-velocity DWNA
//!   motion model, the robust iterated EKF of [`filter`], SDP (re)starts, and the RTS
//!   smoother of [`smoother`] for offline logs ([`RssTracker::with_history`]).
//! - [`RssTrackConfig`]: every part a switch, with defaults from physics; with a
//!   [`Road`], the motion model and the start aligned to the road's local direction
//!   ([`RssTrackConfig::align_to_road`]).
//! - [`model`]: the motion and observation models, as functions with their Jacobian.
//! - [`particle`]: the optional particle-filter start ([`ParticleStart`]), a
//!   Rao-Blackwellised particle filter over the first seconds, handed to the IEKF once
//!   its cloud is Gaussian enough.
//! - [`mirror`]: the optional mirror hypothesis ([`MirrorHypothesis`]), a track's
//!   image across the line of two RSUs carried as a second Gaussian.
//! - [`bound`]: the posterior CRB that matches the information the tracker uses.
//!
//! Errors are the shared model's [`cv2x_rss_model::Error`] (parameter checks, non-finite
//! readings, time going backwards, too few readings for a first fix): every failure of
//! this crate is one of those, and the facade already carries them.
//!
//! # Example
//! A vehicle at 10 m/s along a road with RSUs on both sides, heard with 2 dB shadowing.
//! ```
//! use cv2x_rss_model::{Epoch, LogDistance, VehicleId, Observation, Position, RsuId, Tracker};
//! use cv2x_rss_track::{RssTrackConfig, RssTracker, bound::matching_pcrb};
//! use rand::SeedableRng;
//! use rand_distr::{Distribution, Normal};
//!
//! let model = LogDistance::new(-25.0, 2.7, 1.0, 2.0)?;
//! let rsus: Vec<Position> =
//!     (0..20).map(|i| Position::new(30.0 * f64::from(i), if i % 2 == 0 { -1.0 } else { 15.0 })).collect();
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let noise = Normal::new(0.0, 2.0).unwrap();
//! let (mut epochs, mut truth) = (Vec::new(), Vec::new());
//! for k in 0..300 {
//!     let t = 0.1 * f64::from(k);
//!     let p = Position::new(100.0 + 10.0 * t, 1.75);
//!     let mut near = rsus.clone();
//!     near.sort_by(|a, b| nalgebra::distance(a, &p).total_cmp(&nalgebra::distance(b, &p)));
//!     let observations = near[..3]
//!         .iter()
//!         .enumerate()
//!         .map(|(i, &q)| Observation {
//!             rsu: RsuId::from(i as u32),
//!             rsu_position: q,
//!             rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&p, &q)) + noise.sample(&mut rng),
//!             path_loss: model,
//!         })
//!         .collect();
//!     epochs.push(Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations });
//!     truth.push(p);
//! }
//! let config = RssTrackConfig::default();
//! let mut tracker = RssTracker::new(config.clone())?;
//! let mut squared = 0.0;
//! for (epoch, p) in epochs.iter().zip(&truth) {
//!     squared += (tracker.step(epoch)?.position - p).norm_squared();
//! }
//! let rmse = (squared / epochs.len() as f64).sqrt();
//! let bound = matching_pcrb(&epochs, &truth, &config)?;
//! let bound_rmse = (bound.iter().flatten().map(|b| b.mse_m2()).sum::<f64>() / epochs.len() as f64).sqrt();
//! assert!(rmse < 4.0 * bound_rmse, "{rmse} m against a bound of {bound_rmse} m");
//! # Ok::<(), cv2x_rss_model::Error>(())
//! ```

pub mod bound;
pub mod config;
pub mod filter;
pub mod mirror;
pub mod model;
pub mod particle;
pub mod smoother;
pub mod tracker;

pub use config::{
    Divergence, InitialSigma, MirrorEstimate, MirrorHypothesis, ParticleStart, PowerOffset, Road, RssTrackConfig,
    StartBank,
};
pub use tracker::{RssTracker, Smoothed, TrackPrior, TrackState, TrackStats};

// The README is checked as a doc test (it has no code, but keeps its links honest).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
