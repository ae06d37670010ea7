//! Running trackers over the snapshots of a log: one fresh tracker per vehicle, every
//! instant accounted for as a [`TrackPoint`] or a [`Skipped`] entry.
//!
//! Vehicles are independent, so with the `parallel` feature they run on rayon's pool;
//! either way the result is collected in MAC order and does not depend on the number of
//! threads.

use std::collections::BTreeMap;

use cv2x_rss_model::{Deployment, Localization, Plausibility, Snapshot, Tracker, VehicleId};

use crate::error::{Error, Result};
use crate::stream::{TrackRow, step_snapshot};

/// Runs `tracker` over the time-ordered snapshots of one vehicle.
///
/// The snapshots are sorted by time here (a stable sort: the matcher's order within an
/// instant is kept), so a tracker never sees time go backwards. A tracker's error on one
/// epoch is not an error of the run: that instant is [`Skipped`](cv2x_rss_model::Skipped) with its reason.
///
/// Each estimate is checked by `plausibility` ([`step_snapshot`]).
///
/// # Errors
/// A snapshot naming an RSU the deployment lacks.
pub fn localize_vehicle<'a, T>(
    tracker: &mut T,
    deployment: &Deployment,
    snapshots: impl IntoIterator<Item = &'a Snapshot>,
    plausibility: Option<&Plausibility>,
) -> Result<Localization>
where
    T: Tracker + ?Sized,
    T::Error: Into<Error>,
{
    let mut snaps: Vec<&Snapshot> = snapshots.into_iter().collect();
    snaps.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let mut out = Localization::default();
    for s in snaps {
        match step_snapshot(tracker, deployment, s, plausibility)? {
            TrackRow::Point(p) => out.points.push(p),
            TrackRow::Skipped(k) => out.skipped.push(k),
        }
    }
    Ok(out)
}

/// Runs one fresh tracker from `make` per vehicle over the snapshots of a log (in any
/// order), in parallel with the `parallel` feature; the result is in MAC order. Each
/// estimate is checked by `plausibility` ([`step_snapshot`]).
///
/// # Errors
/// A snapshot naming an RSU the deployment lacks, or a failure of `make`.
pub fn localize_vehicles<T, F>(
    deployment: &Deployment,
    snapshots: &[Snapshot],
    plausibility: Option<&Plausibility>,
    make: F,
) -> Result<Localization>
where
    T: Tracker,
    T::Error: Into<Error>,
    F: Fn() -> Result<T> + Sync,
{
    localize_each_vehicle(deployment, snapshots, plausibility, |_, _| make())
}

/// [`localize_vehicles`] with a tracker made for each vehicle: `make(vehicle, t)` gets
/// the vehicle and the time of its first snapshot (a known start must hold by then).
pub(crate) fn localize_each_vehicle<T, F>(
    deployment: &Deployment,
    snapshots: &[Snapshot],
    plausibility: Option<&Plausibility>,
    make: F,
) -> Result<Localization>
where
    T: Tracker,
    T::Error: Into<Error>,
    F: Fn(VehicleId, f64) -> Result<T> + Sync,
{
    let mut by_vehicle: BTreeMap<VehicleId, Vec<&Snapshot>> = BTreeMap::new();
    for s in snapshots {
        by_vehicle.entry(s.vehicle).or_default().push(s);
    }
    let one = |(vehicle, snaps): (&VehicleId, &Vec<&Snapshot>)| -> Result<Localization> {
        let first = snaps.iter().map(|s| s.time_s).fold(f64::INFINITY, f64::min);
        let mut tracker = make(*vehicle, first)?;
        localize_vehicle(&mut tracker, deployment, snaps.iter().copied(), plausibility)
    };
    let vehicles: Vec<(&VehicleId, &Vec<&Snapshot>)> = by_vehicle.iter().collect();
    #[cfg(feature = "parallel")]
    let per_vehicle: Vec<Result<Localization>> = {
        use rayon::prelude::*;
        vehicles.into_par_iter().map(one).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let per_vehicle: Vec<Result<Localization>> = vehicles.into_iter().map(one).collect();
    let mut all = Localization::default();
    for v in per_vehicle {
        all.extend(v?);
    }
    Ok(all)
}
