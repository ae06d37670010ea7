//! Deterministic simulation of the CV2X-LOCA paper's road scenarios (§IV). (The
//! localization metrics of its Table III are `cv2x-metrics`'; the file formats
//! `cv2x-formats`'.)
//!
//! # Brief overview
//! - [`Scenario`]: everything one run needs (road and RSUs, environment, hearing,
//!   beacons, clocks, trajectory, sampling, vehicles, calibration), read from TOML — one
//!   of the built-in [`PRESETS`] for the paper's four environments or a user file — and
//!   adjusted with validated `with_*` setters.
//! - [`simulate()`](fn@simulate)`(&scenario, seed)` → [`Simulation`]: the vehicle log G_j, the RSU log
//!   G_i, the RSU↔RSU beacons, the truth, the true and nominal [`cv2x_rss_model::Deployment`]s
//!   and the [`cv2x_rss_model::Snapshot`]s the logs represent. [`Simulation::write_dir`] writes
//!   them in the formats of `docs/formats.md` (through `cv2x-formats`).
//! - [`calibration_pairs`]: (RSS, distance) pairs in a reference environment for the
//!   calibrated baselines.
//!
//! The frame, the RSU layout and the rules that tie the logs to the snapshots are
//! documented in [`road`] and [`simulate`](mod@simulate); the preset values and their
//! sources in `docs/scenario.md`.
//!
//! # Example
//! ```
//! use cv2x_scenario::{Scenario, Trajectory, simulate};
//!
//! // Environment (iv) at 100 km/h with a lane change, on a short road to keep it quick.
//! let scenario = Scenario::preset("tunnel")?
//!     .with_road_length_m(700.0)?
//!     .with_trajectory(Trajectory::right_to_left(100.0))?;
//! let sim = simulate(&scenario, 42)?;
//! assert_eq!(sim, simulate(&scenario, 42)?.clone()); // a pure function of (scenario, seed)
//!
//! // Each instant hears at most N = 3 RSUs; the truth ends in the left lane.
//! assert!(sim.snapshots.iter().all(|s| s.readings.len() <= 3));
//! let last = sim.truth.last().unwrap().position;
//! assert!((last.y - 5.25).abs() < 1e-9);
//!
//! // One truth row per vehicle and instant, on the vehicle clock, to the millisecond.
//! assert!(sim.truth.windows(2).all(|w| w[0].time_s < w[1].time_s));
//! # Ok::<(), cv2x_scenario::Error>(())
//! ```

pub mod calibration;
pub mod environment;
pub mod error;
pub mod faults;
pub mod footprint;
pub mod io;
pub mod road;
pub mod scenario;
pub mod simulate;
pub mod trajectory;

pub use crate::scenario::{
    BeaconConfig, CalibrationConfig, ClockConfig, DtPreset, PRESETS, SamplingConfig, Scenario, VehicleConfig,
    preset_names,
};
pub use calibration::{CalibrationPair, calibration_pairs};
pub use environment::Environment;
pub use error::{Error, Result};
pub use faults::{BiasedRsu, DisplacedRsu, FaultConfig, FaultTruth, ForgedBeacons, Spoofer};
pub use footprint::{DEFAULT_MEMORY_BUDGET_BYTES, Footprint};
pub use road::{HearingConfig, RoadConfig, RsuIndex, RsuLayout, RsuSpec};
pub use simulate::{RsuRecord, RsuTruth, Simulation, TruthPoint, VehicleRecord, simulate, simulate_with_budget};
pub use trajectory::{GeometryLocation, Plan, Trajectory};

#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
