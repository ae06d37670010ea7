//! The CSV file formats of CV2X-LOCA (`docs/formats.md`), with one owner: a reader and
//! a writer per format, round-trip tested, and one timestamp parser.
//!
//! # Brief overview
//!
//! | file | type | read | write |
//! |---|---|---|---|
//! | `rsus.csv` | [`RsuTable`] | [`RsuTable::from_reader`] | [`RsuTable::write`], [`write_rsus`] (simulator) |
//! | `vehicle_log.csv` | [`VehicleRecord`] | [`read_vehicle_log`], [`LogReader`] | [`write_vehicle_log`] |
//! | `rsu_log.csv` | [`RsuRecord`] | [`read_rsu_log`], [`LogReader`] | [`write_rsu_log`] |
//! | `beacons.csv` | [`cv2x_rss_model::Beacon`] | [`read_beacons`], [`LogReader`] | [`write_beacons`] |
//! | `snapshots.csv` | [`MatchedSnapshot`] | [`read_snapshots`] | [`SnapshotWriter`] |
//! | `truth.csv` | [`cv2x_rss_model::TruthPoint`] | [`read_truth`] | [`write_truth`] |
//! | `rsu_truth.csv` | [`RsuTruth`] | [`read_rsu_truth`] | [`write_rsu_truth`] |
//! | `track.csv` | [`cv2x_rss_model::Localization`] | [`read_track`], [`read_positions`] | [`TrackWriter`], [`write_track`] |
//! | calibration pairs | [`cv2x_rss_model::CalibrationPair`] | [`read_calibration`] | [`write_calibration`] |
//! | known starts (`localize --known-start`) | [`KnownStartRow`] | [`read_known_starts`] | — (written by hand or by a GNSS logger) |
//!
//! The machinery under them: [`lines`] (a line-exact CSV reader: one physical line is
//! one record, exact line numbers, bounded memory), [`fields`] (MAC, RSU id and number
//! parsers on bytes, columns by name), [`time`] (the one timestamp parser),
//! [`decimal`] (the one way of rounding and writing numbers), [`geo`] (the local
//! east-north frame of a geodetic RSU table).
//!
//! Logs are read in two ways: leniently record by record ([`LogReader`], the matcher's
//! way: a bad record is a [`FieldError`] the caller counts), or strictly and whole (the
//! first bad record is an [`Error::Row`] naming the file and the line). Every other file
//! is read strictly.
//!
//! # Example
//! ```
//! use cv2x_formats::{MatchedSnapshot, SnapshotWriter, Sources, read_snapshots};
//! use cv2x_rss_model::{VehicleId, Reading, RsuId, Snapshot};
//!
//! let s = MatchedSnapshot {
//!     snapshot: Snapshot {
//!         vehicle: VehicleId::simulated(1),
//!         time_s: 0.1,
//!         readings: vec![Reading { rsu: RsuId::from(3), rssi_dbm: (-60.01 + -60.02) / 2.0 }],
//!     },
//!     sources: vec![Sources::Both],
//! };
//! let mut w = SnapshotWriter::new(Vec::new())?;
//! w.write(&s)?;
//! let bytes = w.into_inner()?;
//! assert_eq!(String::from_utf8_lossy(&bytes), "mac,timestamp,rsu,rssi,sources,locatable\n02:00:00:00:00:01,0.100,3,-60.015,both,false\n");
//! assert_eq!(read_snapshots(bytes.as_slice(), "snapshots.csv")?, vec![s]); // the same bits
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod calibration;
pub mod decimal;
pub mod error;
pub mod fields;
pub mod geo;
pub mod known_start;
pub mod lines;
pub mod logs;
pub mod road;
pub mod rsu_table;
pub mod snapshots;
mod strict;
#[cfg(test)]
mod test_ids;
pub mod time;
pub mod track;
pub mod truth;

pub use calibration::{read_calibration, read_calibration_path, write_calibration};
pub use error::{Error, Result};
pub use known_start::{KnownStartRow, StartPosition, read_known_starts, read_known_starts_path};
pub use logs::{
    FieldError, FieldErrorKind, LogFields, LogKind, LogReader, LogRow, RsuRecord, VehicleRecord, read_beacons,
    read_rsu_log, read_vehicle_log, write_beacons, write_rsu_log, write_vehicle_log,
};
pub use road::{RoadLine, read_road, read_road_path};
pub use rsu_table::{CoordinateKind, OutputPosition, RsuEntry, RsuTable, write_rsus};
pub use snapshots::{MatchedSnapshot, SNAPSHOT_HEADER, SnapshotWriter, Sources, read_snapshots};
pub use time::{TimeUnit, TimestampError, parse_timestamp, parse_timestamp_in};
pub use track::{
    IntegrityStatus, PositionColumns, TrackIntegrity, TrackPositions, TrackWriter, read_positions, read_positions_from,
    read_positions_path, read_track, read_track_path, write_track,
};
pub use truth::{
    GeodeticPoint, RsuTruth, TruthRows, read_rsu_truth, read_truth, read_truth_path, read_truth_rows,
    read_truth_rows_path, write_rsu_truth, write_truth,
};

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
        send_sync::<Error>();
        send_sync::<MatchedSnapshot>();
        send_sync::<LogReader<&[u8]>>();
        send_sync::<TrackWriter<Vec<u8>>>();
    }
}
