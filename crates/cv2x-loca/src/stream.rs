//! Localizing a log in bounded memory: snapshots arrive in (vehicle, time) order — as
//! stage 1 forms them — and each becomes one output row as soon as its vehicle's
//! tracker has stepped on it, so a log of any length and any number of vehicles is held
//! only one batch at a time.
//!
//! A batch (a few thousand snapshots) is cut into runs of one vehicle each; the runs are
//! independent and, with the `parallel` feature, step on rayon's pool. A vehicle whose
//! snapshots continue into the next batch keeps its tracker across the cut, so the rows
//! are exactly those of [`localize_vehicles`](crate::localize_vehicles) over the whole
//! log, in the same order, whatever the batch size or the thread count.
//!
//! With smoothing ([`Prepared::with_smoothing`]) a vehicle's rows are held until its
//! last snapshot (a smoothed estimate needs the later readings), so memory is one
//! vehicle's track rather than one batch.
//!
//! With an integrity check ([`Streamer::with_integrity`]) every row with a position is
//! checked where it is localized, and [`Streamer::push_checked`] hands out
//! [`CheckedRow`]s; the rows themselves are the same as without the check.

use cv2x_rss_model::{
    CoarseStatus, Deployment, Plausibility, SkipReason, Skipped, Snapshot, TrackPoint, Tracker, VehicleId,
};

use cv2x_integrity::Integrity;

use crate::checks::{CheckedRow, check_point};
use crate::error::{Error, Result};
use crate::methods::{MethodTracker, Prepared};

/// One output row: an instant with a position, or one without and why.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackRow {
    /// An estimate.
    Point(TrackPoint),
    /// An instant without a position.
    Skipped(Skipped),
}

impl TrackRow {
    /// The vehicle.
    pub fn vehicle(&self) -> VehicleId {
        match self {
            TrackRow::Point(p) => p.vehicle,
            TrackRow::Skipped(s) => s.vehicle,
        }
    }
}

/// Steps `tracker` on one snapshot of its vehicle: the row of that instant. A
/// tracker's error on the epoch is not an error of the run but a [`Skipped`] row with its
/// reason. With `plausibility`, an estimate that fails the check is flagged
/// [`IMPLAUSIBLE`](cv2x_rss_model::EstimateFlags::IMPLAUSIBLE) (the one check every
/// method's output passes).
///
/// # Errors
/// The snapshot names an RSU the deployment lacks.
pub fn step_snapshot<T>(
    tracker: &mut T,
    deployment: &Deployment,
    s: &Snapshot,
    plausibility: Option<&Plausibility>,
) -> Result<TrackRow>
where
    T: Tracker + ?Sized,
    T::Error: Into<Error>,
{
    let epoch = deployment.resolve(s)?;
    Ok(match tracker.step(&epoch) {
        Ok(estimate) => {
            let estimate = match plausibility {
                Some(check) => check.flag(&epoch, estimate),
                None => estimate,
            };
            let coarse = tracker.last_coarse();
            TrackRow::Point(TrackPoint {
                vehicle: s.vehicle,
                coarse: coarse.map(|c| c.position),
                coarse_status: CoarseStatus::of(coarse),
                estimate,
                rsus: s.readings.iter().map(|r| r.rsu).collect(),
            })
        }
        Err(e) => {
            let e: Error = e.into();
            let reason = if epoch.is_locatable() { e.skip_reason() } else { SkipReason::NotLocatable };
            TrackRow::Skipped(Skipped { vehicle: s.vehicle, time_s: s.time_s, reason, detail: e.to_string() })
        }
    })
}

/// Snapshots per batch by default: small against any memory budget (a snapshot of a
/// few readings is about 100 bytes), large enough to keep two cores busy.
pub const DEFAULT_BATCH: usize = 4096;

/// Localizes a stream of snapshots in (vehicle, time) order (see the module docs).
#[derive(Debug)]
pub struct Streamer<'p> {
    prepared: &'p Prepared,
    batch: Vec<Snapshot>,
    batch_size: usize,
    /// The tracker of the last vehicle of the previous batch, which may continue.
    carried: Option<(VehicleId, MethodTracker)>,
    /// The (vehicle, time) of the last snapshot pushed, to check the order.
    last: Option<(VehicleId, f64)>,
    /// With smoothing, the rows of the carried vehicle, held until it ends.
    pending: Vec<CheckedRow>,
    /// The per-fix check of every row with a position, if asked for.
    integrity: Option<&'p Integrity>,
}

impl<'p> Streamer<'p> {
    /// A streamer of `prepared`'s method, cutting batches of `batch_size` (≥ 1).
    pub fn new(prepared: &'p Prepared, batch_size: usize) -> Self {
        let batch_size = batch_size.max(1);
        Streamer {
            prepared,
            batch: Vec::with_capacity(batch_size),
            batch_size,
            carried: None,
            last: None,
            pending: Vec::new(),
            integrity: None,
        }
    }

    /// The same streamer checking every row with a position with `integrity`
    /// ([`check_point`]): the ML snapshot fix of the row's readings, resolved with the
    /// method's deployment, its tests and its protection level.
    pub fn with_integrity(mut self, integrity: &'p Integrity) -> Self {
        self.integrity = Some(integrity);
        self
    }

    /// Adds the next snapshot; when a batch is full, its rows go to `sink` in order.
    ///
    /// # Errors
    /// A snapshot out of (vehicle, time) order ([`Error::Unsorted`]), one naming an
    /// unknown RSU, or `sink`'s error.
    pub fn push(&mut self, s: Snapshot, sink: &mut impl FnMut(TrackRow) -> Result<()>) -> Result<()> {
        self.push_checked(s, &mut |c: CheckedRow| sink(c.row))
    }

    /// [`Streamer::push`] handing out each row with its check ([`CheckedRow::integrity`]
    /// is `None` without [`Streamer::with_integrity`]).
    ///
    /// # Errors
    /// As [`Streamer::push`].
    pub fn push_checked(&mut self, s: Snapshot, sink: &mut impl FnMut(CheckedRow) -> Result<()>) -> Result<()> {
        if let Some((vehicle, time_s)) = self.last
            && (s.vehicle < vehicle || (s.vehicle == vehicle && s.time_s < time_s))
        {
            return Err(Error::Unsorted { vehicle: s.vehicle, time_s: s.time_s });
        }
        self.last = Some((s.vehicle, s.time_s));
        self.batch.push(s);
        if self.batch.len() >= self.batch_size { self.flush(sink, false) } else { Ok(()) }
    }

    /// Localizes what is left and ends the stream.
    ///
    /// # Errors
    /// As [`Streamer::push`].
    pub fn finish(self, sink: &mut impl FnMut(TrackRow) -> Result<()>) -> Result<()> {
        self.finish_checked(&mut |c: CheckedRow| sink(c.row))
    }

    /// [`Streamer::finish`] handing out checked rows, as [`Streamer::push_checked`].
    ///
    /// # Errors
    /// As [`Streamer::push`].
    pub fn finish_checked(mut self, sink: &mut impl FnMut(CheckedRow) -> Result<()>) -> Result<()> {
        self.flush(sink, true)
    }

    /// Passes one ended vehicle's rows to `sink`, smoothed by its tracker when smoothing.
    fn emit_vehicle(
        tracker: &MethodTracker,
        mut rows: Vec<CheckedRow>,
        sink: &mut impl FnMut(CheckedRow) -> Result<()>,
    ) -> Result<()> {
        tracker.smooth_points(rows.iter_mut().filter_map(|r| match &mut r.row {
            TrackRow::Point(p) => Some(p),
            TrackRow::Skipped(_) => None,
        }))?;
        rows.into_iter().try_for_each(sink)
    }

    fn flush(&mut self, sink: &mut impl FnMut(CheckedRow) -> Result<()>, end: bool) -> Result<()> {
        let batch = std::mem::take(&mut self.batch);
        let smooth = self.prepared.smooths();
        // The carried vehicle ends here unless the batch continues it: its held rows go.
        let continues = matches!((&self.carried, batch.first()), (Some((v, _)), Some(s)) if *v == s.vehicle);
        if !continues && let Some((_, tracker)) = self.carried.take() {
            Self::emit_vehicle(&tracker, std::mem::take(&mut self.pending), sink)?;
        }
        // Contiguous runs of one vehicle, each with its tracker (the carried one for a
        // vehicle that continues from the previous batch).
        let mut runs: Vec<(MethodTracker, &[Snapshot])> = Vec::new();
        let mut start = 0;
        while start < batch.len() {
            let vehicle = batch[start].vehicle;
            let len = batch[start..].iter().take_while(|s| s.vehicle == vehicle).count();
            let tracker = match self.carried.take() {
                Some((m, t)) if m == vehicle => t,
                // A vehicle's first snapshot: its known start, if any, applies here.
                _ => self.prepared.tracker_for(vehicle, batch[start].time_s)?,
            };
            runs.push((tracker, &batch[start..start + len]));
            start += len;
        }
        let deployment = self.prepared.deployment();
        let plausibility = self.prepared.plausibility();
        let integrity = self.integrity;
        let step_run =
            |(mut tracker, snaps): (MethodTracker, &[Snapshot])| -> Result<(MethodTracker, Vec<CheckedRow>)> {
                let rows = snaps
                    .iter()
                    .map(|s| -> Result<CheckedRow> {
                        let row = step_snapshot(&mut tracker, deployment, s, plausibility)?;
                        // The check resolves the snapshot again (cheap): the row keeps only
                        // the RSU ids, the check needs the readings.
                        let integrity = match (integrity, &row) {
                            (Some(i), TrackRow::Point(p)) => check_point(i, &deployment.resolve(s)?, p),
                            _ => None,
                        };
                        Ok(CheckedRow { row, integrity })
                    })
                    .collect::<Result<_>>()?;
                Ok((tracker, rows))
            };
        #[cfg(feature = "parallel")]
        let done: Vec<Result<(MethodTracker, Vec<CheckedRow>)>> = {
            use rayon::prelude::*;
            runs.into_par_iter().map(step_run).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let done: Vec<Result<(MethodTracker, Vec<CheckedRow>)>> = runs.into_iter().map(step_run).collect();
        let mut last_tracker = None;
        let n = done.len();
        for (i, run) in done.into_iter().enumerate() {
            let (tracker, mut rows) = run?;
            let vehicle = rows.first().map(|r| r.row.vehicle());
            if !smooth {
                for row in rows {
                    sink(row)?;
                }
                last_tracker = vehicle.map(|m| (m, tracker));
                continue;
            }
            if i == 0 && continues {
                let mut held = std::mem::take(&mut self.pending);
                held.append(&mut rows);
                rows = held;
            }
            if i + 1 == n && !end {
                // The last vehicle may continue into the next batch: hold its rows.
                self.pending = rows;
                last_tracker = vehicle.map(|m| (m, tracker));
            } else {
                Self::emit_vehicle(&tracker, rows, sink)?;
            }
        }
        self.carried = last_tracker;
        self.batch = batch;
        self.batch.clear();
        Ok(())
    }
}
