//! The shared vocabulary and the physics of cv2x-loca.
//!
//! Every other crate of the workspace depends on this one, as linfa's algorithms depend
//! on `linfa`:
//!
//! - [`types`]: [`Position`], [`RsuId`], [`Rsu`], [`VehicleId`], [`Reading`], [`Snapshot`], [`Beacon`],
//!   [`CalibrationPair`];
//! - [`path_loss`]: the log-distance model [`LogDistance`] (Eq. 1) and its range
//!   inversions (Eq. 8, 16, 19), with one documented sign convention;
//! - [`deployment`]: [`Deployment`] (RSUs + per-RSU path-loss models) and [`Epoch`], a
//!   snapshot resolved into self-contained [`Observation`]s;
//! - [`estimate`]: [`Estimate`], [`EstimateFlags`], the two traits every method
//!   implements, [`PositionEstimator`] and [`Tracker`], and the fallback combinator
//!   [`OrElse`];
//! - [`method`]: [`MethodId`], the one identity of every method, and its [`MethodInfo`];
//! - [`chi2`]: the χ² distribution (gates, consistency and integrity tests);
//! - [`plausibility`]: the one check every method's output passes ([`Plausibility`]);
//! - [`param`] and [`error`]: the shared vocabulary of rejected parameters;
//! - [`track`]: what a run produces, [`TrackPoint`]s and [`Skipped`] instants (the rows
//!   of `track.csv`);
//! - [`bounds`]: the Fisher information, the Cramér–Rao bound of a fix, and the
//!   posterior CRB of a constant-velocity track.
//!
//! # Example
//! ```
//! use cv2x_rss_model::{Deployment, LogDistance, VehicleId, Position, Reading, Rsu, RsuId, Snapshot};
//!
//! let model = LogDistance::new(-40.0, 3.0, LogDistance::D0_M, 2.0)?;
//! let rsus = [(0, 0.0, 0.0), (1, 60.0, 0.0), (2, 30.0, 16.0)]
//!     .map(|(id, x, y)| Rsu { id: RsuId::from(id), position: Position::new(x, y) });
//! let deployment = Deployment::new(rsus, model)?;
//!
//! // A vehicle at (30, 8) hears each RSU at its mean power.
//! let vehicle = Position::new(30.0, 8.0);
//! let readings = deployment
//!     .rsus()
//!     .map(|r| Reading { rsu: r.id, rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&vehicle, &r.position)) })
//!     .collect();
//! let snapshot = Snapshot { vehicle: "00:16:EA:AE:3C:30".parse()?, time_s: 0.0, readings };
//! let epoch = deployment.resolve(&snapshot)?;
//! assert!((epoch.observations[0].range_m() - 8.0f64.hypot(30.0)).abs() < 1e-9);
//! # Ok::<(), cv2x_rss_model::Error>(())
//! ```

pub mod bounds;
pub mod chi2;
pub mod deployment;
pub mod error;
pub mod estimate;
pub mod hull;
pub mod ids;
pub mod method;
pub mod motion;
pub mod param;
pub mod path_loss;
pub mod plausibility;
pub mod track;
pub mod truth;
pub mod types;

pub use deployment::{Deployment, Epoch, Observation};
pub use error::{Error, Result};
pub use estimate::{Estimate, EstimateFlags, OrElse, PerSnapshot, PositionEstimator, Tracker};
pub use method::{Family, MethodId, MethodInfo, Needs};
pub use path_loss::LogDistance;
pub use plausibility::Plausibility;
pub use track::{CoarseStatus, Localization, SkipReason, Skipped, TrackPoint};
pub use truth::TruthPoint;
pub use types::{Beacon, CalibrationPair, MacAddress, Position, Reading, Rsu, RsuId, Snapshot, Vector, VehicleId};

// The README's example is compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
