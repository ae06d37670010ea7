//! CV2X-LOCA: localize vehicles from the signal strength of C-V2X roadside units.
//!
//! This facade re-exports the stage crates under short names and chains them:
//!
//! 1. [`matching`] (`cv2x-data-match`): RSU and vehicle logs → per-vehicle snapshots
//!    (Eq. 3);
//! 2. [`coarse`] (`cv2x-sdp-coarse`): the convex relaxation of the ML position
//!    (Eq. 4–15);
//! 3. [`correction`] (`cv2x-crsu-correct`): per-RSU path-loss exponents from RSU-to-RSU
//!    beacons (Eq. 16–21);
//! 4. [`tracking`] (`cv2x-ukf-track`): the UKF with the CVLC motion model (Eq. 22–28).
//!
//! [`model`] (`cv2x-rss-model`) holds the shared types, the method ids, the path-loss
//! model and the Cramér–Rao bounds; [`baselines`] the comparison methods of Table III.
//!
//! - [`Pipeline`] runs stages 2–4 with [`PipelineConfig`] settings;
//! - [`Localizer`] builds any method by its [`MethodId`](model::MethodId);
//! - [`localize_logs`] goes from log files to tracks in one call, and
//!   [`localize_logs_with`] streams the rows in bounded memory;
//! - [`localize_logs_checked`] adds the integrity layer ([`integrity`],
//!   `cv2x-integrity`, issue 15): a protection level and a fault test per row
//!   ([`CheckedRow`]), and a per-RSU health monitor over all vehicles
//!   ([`IntegrityReport`]).
//!
//! The facade has no command-line dependency: the `cv2x-loca` tool is the package
//! `cv2x-loca-cli`. The `parallel` feature localizes the vehicles of a log on rayon's
//! pool (same output, same order).

mod checks;
mod coarse_stage;
mod config;
mod drive;
mod error;
mod logs;
mod methods;
mod pipeline;
mod selection;
mod stream;

pub use cv2x_baselines as baselines;
pub use cv2x_crsu_correct as correction;
pub use cv2x_data_match as matching;
pub use cv2x_integrity as integrity;
pub use cv2x_rss_model as model;
/// The road prior of CV2X-LOCA-RSS ([`Localizer::with_road`]), its particle-filter
/// start ([`Localizer::with_particle_start`]), its mirror hypothesis
/// ([`Localizer::with_mirror_hypothesis`]), its test against the snapshot fixes
/// ([`Localizer::with_fix_test`]) and its known starts ([`Localizer::with_known_starts`]).
pub use cv2x_rss_track::{Divergence, MirrorEstimate, MirrorHypothesis, ParticleStart, Road, TrackPrior};
pub use cv2x_sdp_coarse as coarse;
pub use cv2x_ukf_track as tracking;

pub use crate::checks::{CheckedRow, HealthMonitor, IntegrityOptions, IntegrityReport, RsuVerdict, check_point};
pub use crate::coarse_stage::CoarseStage;
pub use crate::config::{Fallback, PipelineConfig, Preset};
pub use crate::drive::{localize_vehicle, localize_vehicles};
pub use crate::error::{Error, Result};
pub use crate::logs::{
    CheckedLogSummary, LogRun, LogSummary, NominalFit, NominalPathLoss, beacon_pairs, calibrates_from_beacons,
    localize_logs, localize_logs_checked, localize_logs_with, uses_nominal_model,
};
pub use crate::methods::{KnownStarts, Localizer, MethodContext, MethodTracker, Prepared, PreparedKind, localize};
pub use crate::pipeline::{Corrected, Pipeline, PipelineTracker};
pub use crate::selection::ReadingSelection;
pub use crate::stream::{DEFAULT_BATCH, Streamer, TrackRow, step_snapshot};

// The README's example is compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
