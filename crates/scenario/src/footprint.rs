//! How large a run is, computed from the scenario alone — before anything is allocated —
//! so that a run that cannot fit (`road.length_m = 1e9`, a million vehicles, a speed of
//! 1e-300 km/h) is refused with its size instead of aborting on a failed allocation or
//! silently producing no instant.

use cv2x_rss_model::{Beacon, Reading, Snapshot, TruthPoint};

use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::simulate::{RsuRecord, VehicleRecord};
use crate::trajectory::{KMH_TO_MS, Trajectory};

/// The memory budget of [`simulate()`](crate::simulate()): 4 GiB.
pub const DEFAULT_MEMORY_BUDGET_BYTES: u64 = 4 << 30;

/// The size of a run, from the scenario alone (counts as `f64`: they may be far beyond
/// any integer type for an absurd scenario).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// RSUs on the road.
    pub rsus: f64,
    /// Instants per vehicle.
    pub instants: f64,
    /// Vehicles.
    pub vehicles: f64,
    /// RSUs heard at one instant (at most).
    pub heard: f64,
    /// Beacons of the whole run (at most).
    pub beacons: f64,
    /// Memory the simulation holds at its peak (bytes, an upper estimate).
    pub bytes: f64,
}

impl Footprint {
    /// The footprint of `scenario` (which must be valid).
    ///
    /// # Errors
    /// As [`Scenario::validate`].
    pub fn of(s: &Scenario) -> Result<Footprint> {
        s.validate()?;
        let road = &s.road;
        let rsus = if road.rsus.is_empty() {
            let per_side = (road.length_m / road.rsu_spacing_m).floor() + 1.0;
            2.0 * per_side
        } else {
            road.rsus.len() as f64
        };
        let duration_s = match s.trajectory {
            Trajectory::Straight { speed_kmh, .. } | Trajectory::LaneChange { speed_kmh, .. } => {
                road.length_m / (speed_kmh * KMH_TO_MS)
            }
            Trajectory::Static { duration_s, .. } | Trajectory::Geometry { duration_s, .. } => duration_s,
        };
        let instants = (duration_s / s.sampling.dt_s).floor() + 1.0;
        let vehicles = f64::from(s.vehicles.count);
        let in_range = s.hearing.range_m.map_or(rsus, |r| (2.0 * (2.0 * r / road.rsu_spacing_m + 1.0)).min(rsus));
        let heard = s.hearing.nearest.map_or(in_range, |n| f64::from(n).min(in_range)).max(1.0);
        let end_s = duration_s + (vehicles - 1.0) * s.vehicles.headway_s;
        let beacons = if s.beacons.anchors == 0 {
            0.0
        } else {
            rsus * f64::from(s.beacons.anchors) * ((end_s / s.beacons.interval_s).floor() + 1.0)
        };
        let size = |n: usize| n as f64;
        let per_instant = size(size_of::<TruthPoint>())
            + size(size_of::<Snapshot>())
            + heard * (size(size_of::<Reading>()) + size(size_of::<VehicleRecord>()) + size(size_of::<RsuRecord>()));
        // RSUs: position, truth, index, anchors, links (a few hundred bytes each).
        let bytes = vehicles * instants * per_instant + beacons * size(size_of::<Beacon>()) + rsus * 256.0;
        let bytes = if bytes.is_finite() { bytes } else { f64::INFINITY };
        Ok(Footprint { rsus, instants, vehicles, heard, beacons, bytes })
    }

    /// Refuses a footprint beyond `budget_bytes`.
    ///
    /// # Errors
    /// [`Error::TooLarge`] with the size and what makes it.
    pub fn check(&self, budget_bytes: u64) -> Result<()> {
        #[allow(clippy::cast_precision_loss)] // a budget in bytes: far below 2^53
        let budget = budget_bytes as f64;
        if self.bytes.is_finite() && self.bytes <= budget && self.instants.is_finite() {
            return Ok(());
        }
        Err(Error::TooLarge { footprint: *self, budget_bytes })
    }
}

/// `bytes` as a person reads it: `138.2 GB`, `4 GiB` budget sizes in binary units.
pub(crate) fn readable_bytes(bytes: f64) -> String {
    if !bytes.is_finite() {
        return "an unbounded amount".to_owned();
    }
    let (v, unit) = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")]
        .into_iter()
        .find(|(s, _)| bytes >= *s)
        .map_or((bytes, "B"), |(s, u)| (bytes / s, u));
    if v >= 1e4 { format!("about {} {unit}", approx(v)) } else { format!("about {v:.1} {unit}") }
}

/// A count to three significant digits: `2881`, `1.44e9`.
pub(crate) fn approx(v: f64) -> String {
    if !v.is_finite() {
        "unbounded".to_owned()
    } else if v < 1e6 {
        format!("{v:.0}")
    } else {
        let e = format!("{v:.2e}");
        // `1.44e9`, `2.00e6` → `2e6`
        let (m, x) = e.split_once('e').unwrap_or((&e, "0"));
        let m = m.trim_end_matches('0').trim_end_matches('.');
        format!("{m}e{x}")
    }
}

/// A budget in binary units: `4 GiB`, `512 MiB`.
pub(crate) fn readable_budget(bytes: u64) -> String {
    if bytes >= 1 << 30 && bytes.is_multiple_of(1 << 20) {
        #[allow(clippy::cast_precision_loss)]
        let g = bytes as f64 / f64::from(1u32 << 30);
        format!("{} GiB", cv2x_rss_model::error::readable(g))
    } else {
        format!("{} MiB", bytes >> 20)
    }
}
