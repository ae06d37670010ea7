//! CV2X-LOCA: localize vehicles from the signal strength of C-V2X roadside units.
//!
//! This facade re-exports the stage crates under short names and chains them in a
//! [`Pipeline`]:
//!
//! 1. [`matching`] (`data-match`): RSU and vehicle logs → per-vehicle snapshots (Eq. 3);
//! 2. [`coarse`] (`sdp-coarse`): the convex relaxation of the ML position (Eq. 4–15);
//! 3. [`correction`] (`crsu-correct`): per-RSU path-loss exponents from RSU-to-RSU
//!    beacons (Eq. 16–21);
//! 4. [`tracking`] (`ukf-track`): the UKF with the CVLC motion model (Eq. 22–28).
//!
//! [`model`] (`rss-model`) holds the shared types, the path-loss model and the
//! Cramér–Rao bounds; [`baselines`] the comparison methods of Table III; [`scenario`]
//! the simulator and the metrics. [`methods`] builds any of them by its Table III name.
//!
//! See [`Pipeline`] for a complete example.

pub mod error;
pub mod methods;
pub mod pipeline;

pub use cv2x_baselines as baselines;
pub use cv2x_crsu_correct as correction;
pub use cv2x_data_match as matching;
pub use cv2x_rss_model as model;
pub use cv2x_scenario as scenario;
pub use cv2x_sdp_coarse as coarse;
pub use cv2x_ukf_track as tracking;

pub use error::{Error, Result};
pub use pipeline::{
    CoarseEstimator, CoarseStatus, Corrected, Fallback, Localization, NoCoarse, Pipeline, PipelineConfig,
    PipelineTracker, ReportsCoarse, Skipped, TrackPoint, Variant, localize_with,
};

// The README's example is compiled and run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
