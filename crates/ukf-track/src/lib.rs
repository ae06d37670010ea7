//! Stage 4 of CV2X-LOCA: trajectory filtering with an unscented Kalman filter and the
//! constant-velocity lane-changing (CVLC) motion model (the paper's §III-E, Eq. 22–28).
//!
//! # Brief overview
//! - [`State`] `[x, vₓ, y, v_y]` (Eq. 22 order; see [`state`] for the frame) and
//!   [`StateAndCovariance`].
//! - Models as traits, adskalman style: [`ProcessModel`] (`F`, `Q`, `predict`) and
//!   [`ObservationModel`] (`H`, `R`, `predict_observation`). The paper's models:
//!   [`Cvlc`] (Eq. 23–24) with [`ProcessNoise`] (DWNA, CWNA, a per-step `Q` scaled
//!   with Δt, or one held per step),
//!   [`PositionObservation`] (a coarse fix) and [`StateObservation`] (the 4-D
//!   differenced-fix observation of the `paper` preset's reading of Eq. 28).
//! - Sigma points separate from the filter (filterpy's split): [`SigmaPoints`] and
//!   [`MerweScaled`] (α, β, κ of Wan & van der Merwe).
//! - Filters behind one [`Filter`] trait: [`Ukf`] and the linear [`KalmanFilter`]; every
//!   update returns an [`Innovation`] (residual, `S`, NIS, log-likelihood), and an
//!   optional χ² [`Gate`] rejects outliers. [`CvFilter`] picks one at run time.
//! - [`Filtered`]: any [`cv2x_rss_model::PositionEstimator`] as a [`cv2x_rss_model::Tracker`] —
//!   fixes are filtered, missing or failed fixes are predict-only steps, configured by
//!   [`TrackerConfig`] with the presets [`TrackerConfig::paper`],
//!   [`TrackerConfig::cvlc`], [`TrackerConfig::linear_cv`] and [`TrackerConfig::authors`]
//!   (the tuning of the authors' released code, [`AuthorsProcessNoise`]).
//! - [`chi2`]: χ² CDF and quantiles for gates and consistency tests (NIS, NEES).
//!
//! Δt always comes from the time stamps: variable steps and gaps are predicted exactly
//! with `F(Δt)` and `Q(Δt)`; time going backwards is [`TimeReversed`](cv2x_rss_model::Error::TimeReversed).
//! [`Filtered`] does not predict across a gap longer than [`TrackerConfig::max_gap_s`]
//! (3 s; the track restarts from the next fix, flagged `RESTARTED`), reports predictions
//! only up to [`TrackerConfig::predict_horizon_s`] (2 s) after the last accepted fix
//! ([`Error::PredictionHorizon`] later), never reports a covariance that is not positive
//! definite (the track restarts), and treats a fix failing
//! [`TrackerConfig::plausibility`] as missing (`docs/reliability.md`, "Trackers and
//! gaps").
//!
//! # Example
//! Filter noisy fixes of a vehicle driving along the road at 25 km/h:
//! ```
//! use nalgebra::{Matrix4, Vector2, Vector4};
//! use cv2x_ukf_track::{Cvlc, Filter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance, Ukf};
//!
//! let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 })?;
//! let fix = PositionObservation::with_std(3.0, 3.0)?;
//! let prior = StateAndCovariance::new(Vector4::new(0.0, 0.0, 1.75, 0.0), Matrix4::from_diagonal(&Vector4::new(9.0, 225.0, 9.0, 1.0)));
//! let mut ukf = Ukf::new(cv, MerweScaled::default(), prior, 0.0)?;
//!
//! let v = 25.0 / 3.6;
//! for k in 1..=100 {
//!     let t = 0.1 * f64::from(k);
//!     // A deterministic ±2 m "noise" pattern stands in for the coarse fix errors.
//!     let wiggle = if k % 2 == 0 { 2.0 } else { -2.0 };
//!     ukf.predict_to(t)?;
//!     let innovation = ukf.update(&fix, &Vector2::new(v * t + wiggle, 1.75 - wiggle))?;
//!     assert!(innovation.nis.is_finite());
//! }
//! let e = ukf.estimate();
//! assert!((e.position().x - v * 10.0).abs() < 1.5);
//! assert!((e.velocity().x - v).abs() < 1.0);
//! # Ok::<(), cv2x_ukf_track::Error>(())
//! ```
//!
//! For the tracker adapter see [`Filtered`].

pub mod chi2;
pub mod error;
pub mod filter;
pub mod kf;
pub mod linalg;
pub mod models;
pub mod sigma;
pub mod state;
pub mod tracker;
pub mod ukf;

pub use error::{Error, Result};
pub use filter::{CvFilter, Filter, Gate, Innovation};
pub use kf::KalmanFilter;
pub use models::{
    Cvlc, ObservationModel, PositionObservation, ProcessModel, ProcessNoise, StateObservation, differenced_measurement,
};
pub use sigma::{MerweScaled, SigmaPoints};
pub use state::{State, StateAndCovariance, StateCovariance};
pub use tracker::{
    AUTHORS_Q_DIAGONAL, AUTHORS_STEP_S, AuthorsProcessNoise, Coarse, DEFAULT_MAX_GAP_S, DEFAULT_PREDICT_HORIZON_S,
    FilterKind, Filtered, InitialCovariance, InitialVelocity, Initialisation, MeasurementNoise, ObservationConfig,
    TrackerConfig, UpdateSummary,
};
pub use ukf::Ukf;

/// The README's code blocks, compiled as doc tests so that the README stays correct.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
