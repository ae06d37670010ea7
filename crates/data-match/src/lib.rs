//! Stage 1 of CV2X-LOCA (SPEC §3, the paper's §III-B and Eq. 3): match the RSSI logs
//! kept by vehicles (G_j) and by RSUs (G_i) on MAC address and timestamp into one
//! [`Snapshot`] per vehicle per instant, read the RSU-to-RSU beacon log for the C-RSU
//! stage, and account for every input record.
//!
//! # Brief overview
//!
//! - [`RsuTable`] (from `cv2x-formats`, which owns every file format): `rsus.csv`,
//!   positions in metres or degrees (converted to a local east-north frame,
//!   [`geo::LocalFrame`], and back), optional per-RSU P0 and γ;
//! - [`Matcher`]: add any number of vehicle logs, RSU logs and beacon logs, then
//!   [`Matcher::finish`] streams out [`MatchedSnapshot`]s (a [`Snapshot`] plus which log
//!   gave each reading) in (MAC, time) order, and returns the beacons and a [`Report`];
//! - [`MatchConfig`]: the tolerance (default 50 ms), the accepted RSSI range, the sort
//!   buffer, the temporary directory, the RSU clock-offset correction (on by default;
//!   the estimated offsets are reported as [`ClockOffset`]s);
//! - [`Report`]: for every file, records = used + merged + rejected, rejections by
//!   [`RejectReason`] with file and line; text via `Display`, JSON via
//!   [`Report::to_json`];
//! - [`SnapshotWriter`] (from `cv2x-formats`): writes `snapshots.csv`;
//! - [`load`] / [`load_with`]: everything above from file paths in one call — what the
//!   `cv2x-loca match` and `localize` commands use.
//!
//! The matching rules (how instants form, how readings of one link merge, what an
//! exact duplicate is) are in [`matcher`]; timestamps and their formats in [`time`];
//! memory bounds in [`sort`]. File formats: `docs/formats.md` of the repository, read
//! with `cv2x-formats`' line-exact reader.
//!
//! # Example
//! ```
//! use cv2x_data_match::{MatchConfig, Matcher, RejectReason, RsuTable};
//!
//! let rsus = RsuTable::from_reader("rsu,x,y\n1,0,0\n2,60,0\n3,30,16\n".as_bytes(), "rsus.csv")?;
//! let vehicle_log = "\
//! mac,timestamp,rsu,rssi
//! 02:00:00:00:00:01,0.200,1,-65.00
//! 02:00:00:00:00:01,0.100,1,-64.00
//! 02-00-00-00-00-01,0.100,2,-70.00
//! 02:00:00:00:00:01,2023-03-28T10:40:00Z,9,-70.00
//! 02:00:00:00:00:01,0.100,3,-58.00
//! 02:00:00:00:00:01,0.100,3,-58.00
//! ";
//! let rsu_log = "rsu,mac,timestamp,rssi\n3,02:00:00:00:00:01,0.104,-60.00\n";
//!
//! let mut m = Matcher::new(&rsus, MatchConfig::default())?;
//! m.add_vehicle_log(vehicle_log.as_bytes(), "vehicle_log.csv")?;
//! m.add_rsu_log(rsu_log.as_bytes(), "rsu_log.csv")?;
//! let (snapshots, done) = m.finish_collect()?;
//!
//! // Two instants of one vehicle, in time order; the first is locatable.
//! assert_eq!(snapshots.len(), 2);
//! let first = &snapshots[0].snapshot;
//! assert_eq!((first.time_s, first.readings.len()), (0.1, 3));
//! assert_eq!(first.readings[2].rssi_dbm, -59.0); // RSU 3: (−58 − 60)/2, both logs
//! assert!(!snapshots[1].snapshot.is_locatable()); // one RSU at 0.2 s: kept, flagged
//!
//! // Every record is accounted for: 6 + 1 = 5 used + 0 merged + 2 rejected.
//! let r = &done.report;
//! assert_eq!((r.records(), r.used(), r.merged(), r.rejected()), (7, 5, 0, 2));
//! assert_eq!(r.rejected_by_reason[&RejectReason::UnknownRsu], 1); // line 5: RSU 9
//! assert_eq!(r.rejected_by_reason[&RejectReason::ExactDuplicate], 1); // line 7
//! assert_eq!(r.rejections.iter().map(|x| x.line).collect::<Vec<_>>(), vec![5, 7]);
//! # Ok::<(), cv2x_data_match::Error>(())
//! ```

mod clock;
pub mod error;
pub mod matcher;
mod rejections;
pub mod report;
pub mod sort;
mod window;

use std::path::PathBuf;

use cv2x_rss_model::{Beacon, Snapshot};
pub use error::{Error, Result};
pub use matcher::{ClockOffset, Finished, MatchConfig, MatchedSnapshot, Matcher, Sources};
pub use report::{FileReport, RejectReason, Rejection, Report};

// The file formats this crate reads and writes are `cv2x-formats`'; re-exported so
// that a user of the matcher needs one dependency.
pub use cv2x_formats::{
    CoordinateKind, LogKind, OutputPosition, RsuEntry, RsuTable, SNAPSHOT_HEADER, SnapshotWriter, geo, time,
};

/// The input files of a run.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Inputs {
    /// The RSU table (`rsus.csv`).
    pub rsus: PathBuf,
    /// Vehicle logs G_j (one or more; a log split across files gives the same result).
    pub vehicle_logs: Vec<PathBuf>,
    /// RSU logs G_i (zero or more).
    pub rsu_logs: Vec<PathBuf>,
    /// Beacon logs (zero or more).
    pub beacon_logs: Vec<PathBuf>,
}

/// Everything a run produces, collected in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Matched {
    /// The RSU table.
    pub rsus: RsuTable,
    /// The snapshots, sorted by (MAC, time).
    pub snapshots: Vec<MatchedSnapshot>,
    /// The beacons, sorted by (receiver, sender, time).
    pub beacons: Vec<Beacon>,
    /// The account of every record.
    pub report: Report,
}

impl Matched {
    /// The plain snapshots (without provenance), in the same order.
    pub fn snapshots(&self) -> impl ExactSizeIterator<Item = &Snapshot> + '_ {
        self.snapshots.iter().map(|s| &s.snapshot)
    }
}

/// Reads the RSU table and every log of `inputs`, matches, and collects the result.
///
/// For very large logs prefer [`load_with`], which streams the snapshots instead of
/// holding them.
///
/// # Errors
/// As [`RsuTable::from_path`], [`Matcher::new`], [`Matcher::add_path`] and
/// [`Matcher::finish`]. Bad records are not errors; see [`Report`].
pub fn load(inputs: &Inputs, config: MatchConfig) -> Result<Matched> {
    let mut snapshots = Vec::new();
    let (rsus, done) = load_with(inputs, config, |s| {
        snapshots.push(s);
        Ok(())
    })?;
    Ok(Matched { rsus, snapshots, beacons: done.beacons, report: done.report })
}

/// [`load`], passing each snapshot to `sink` in (MAC, time) order as it is formed.
///
/// # Errors
/// As [`load`], and whatever `sink` returns.
pub fn load_with(
    inputs: &Inputs,
    config: MatchConfig,
    sink: impl FnMut(MatchedSnapshot) -> Result<()>,
) -> Result<(RsuTable, Finished)> {
    let rsus = RsuTable::from_path(&inputs.rsus)?;
    let mut m = Matcher::new(&rsus, config)?;
    for (kind, paths) in [
        (LogKind::VehicleLog, &inputs.vehicle_logs),
        (LogKind::RsuLog, &inputs.rsu_logs),
        (LogKind::Beacons, &inputs.beacon_logs),
    ] {
        for p in paths {
            m.add_path(kind, p)?;
        }
    }
    let done = m.finish(sink)?;
    Ok((rsus, done))
}

/// The README's examples, compiled and run as doc tests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn public_types_are_send_and_sync() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<RsuTable>();
        send_sync::<Report>();
        send_sync::<MatchedSnapshot>();
        send_sync::<Matched>();
        send_sync::<Error>();
        fn send<T: Send>() {}
        send::<Matcher>();
    }
}
