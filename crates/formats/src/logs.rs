//! The three logs of `docs/formats.md`: the vehicle log G_j (`vehicle_log.csv`), the
//! RSU log G_i (`rsu_log.csv`) and the RSU-to-RSU beacon log (`beacons.csv`).
//!
//! Two ways to read them, one syntax:
//!
//! - **leniently, record by record** ([`LogReader`]): what the matcher does. A record
//!   whose fields do not parse is not an error of the file: each field accessor of
//!   [`LogFields`] returns a [`FieldError`] saying what is wrong, and the caller
//!   decides (the matcher counts it as a rejection with file and line, and runs its
//!   own checks — known RSU, RSSI range — between the accessors, in its documented
//!   order);
//! - **strictly, whole** ([`read_vehicle_log`], [`read_rsu_log`], [`read_beacons`]):
//!   the first bad record is an [`Error::Row`] naming the file and the line.
//!
//! The writers ([`write_vehicle_log`], [`write_rsu_log`], [`write_beacons`]) write
//! times with 3 decimals and RSSI with 2, the simulator's precision (values are
//! rounded before use, [`crate::decimal`]), so a written log reads back to the same
//! records.

use std::io::{self, Read, Write};

use cv2x_rss_model::{Beacon, RsuId, VehicleId};

use crate::error::{Error, Result};
use crate::fields::{Columns, NumberError, parse_number, parse_rsu_id, parse_vehicle, show};
use crate::lines::{CsvFile, Fields, Row};

/// Which kind of log a file is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogKind {
    /// The vehicle log G_j (`vehicle_log.csv`).
    VehicleLog,
    /// The RSU log G_i (`rsu_log.csv`).
    RsuLog,
    /// The RSU-to-RSU beacon log (`beacons.csv`).
    Beacons,
}

impl LogKind {
    /// A short human name.
    pub fn label(self) -> &'static str {
        match self {
            LogKind::VehicleLog => "vehicle log",
            LogKind::RsuLog => "RSU log",
            LogKind::Beacons => "beacon log",
        }
    }

    /// The columns a reader needs, found by name (any order).
    pub fn columns(self) -> &'static [&'static str; 4] {
        match self {
            LogKind::VehicleLog | LogKind::RsuLog => &READING_COLUMNS,
            LogKind::Beacons => &BEACON_COLUMNS,
        }
    }
}

/// The columns of the vehicle and the RSU log.
const READING_COLUMNS: [&str; 4] = ["mac", "timestamp", "rsu", "rssi"];
/// The columns of the beacon log.
const BEACON_COLUMNS: [&str; 4] = ["receiver", "sender", "timestamp", "rssi"];

/// One row of the vehicle log G_j: vehicle `mac` heard RSU `rsu`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleRecord {
    /// The receiving vehicle.
    pub vehicle: VehicleId,
    /// Reception time (s), vehicle clock.
    pub time_s: f64,
    /// The sending RSU.
    pub rsu: RsuId,
    /// RSSI (dBm).
    pub rssi_dbm: f64,
}

/// One row of the RSU log G_i: RSU `rsu` heard vehicle `mac`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuRecord {
    /// The receiving RSU.
    pub rsu: RsuId,
    /// The sending vehicle.
    pub vehicle: VehicleId,
    /// Reception time (s), the RSU's clock.
    pub time_s: f64,
    /// RSSI (dBm).
    pub rssi_dbm: f64,
}

/// What is wrong with a field of a log record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FieldErrorKind {
    /// The line cannot be split into fields, or has another number of fields than the
    /// header.
    MalformedLine,
    /// The `mac` field is not a vehicle id ([`cv2x_rss_model::ids`]): a malformed MAC or a
    /// text outside the id alphabet.
    VehicleId,
    /// The `timestamp` field is neither finite seconds nor ISO-8601 with a time zone.
    Timestamp,
    /// An RSU id field (`rsu`, `receiver`, `sender`) is not an RSU id
    /// ([`cv2x_rss_model::ids`]).
    RsuId,
    /// The `rssi` field is empty or not a number.
    Rssi,
    /// The `rssi` field is infinite or NaN.
    NonFiniteRssi,
}

/// A field of a log record that does not parse, and the offending value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// What is wrong.
    pub kind: FieldErrorKind,
    /// The field and its value (`mac = \`02:00\``), for reports.
    pub detail: String,
}

impl FieldError {
    fn new(kind: FieldErrorKind, detail: String) -> Self {
        FieldError { kind, detail }
    }
}

/// One row of a [`LogReader`].
#[derive(Debug)]
pub enum LogRow<'a> {
    /// A blank line (skipped; not a record).
    Blank,
    /// A record: its 1-based line number, and its fields or why the line is malformed
    /// ([`FieldErrorKind::MalformedLine`]).
    Record(u64, std::result::Result<LogFields<'a>, FieldError>),
}

/// The fields of one log record, parsed on demand.
#[derive(Debug, Clone, Copy)]
pub struct LogFields<'a> {
    fields: &'a Fields,
    cols: &'a [usize; 4],
    kind: LogKind,
}

impl LogFields<'_> {
    /// Field `k` of the kind's [`LogKind::columns`].
    fn field(&self, k: usize) -> &[u8] {
        self.fields.get(self.cols[k])
    }

    /// The `mac` field (vehicle and RSU logs; beacon logs have none).
    ///
    /// # Errors
    /// [`FieldErrorKind::VehicleId`].
    pub fn vehicle(&self) -> std::result::Result<VehicleId, FieldError> {
        let f = if self.kind == LogKind::Beacons { &[][..] } else { self.field(0) };
        parse_vehicle(f).ok_or_else(|| FieldError::new(FieldErrorKind::VehicleId, format!("mac = `{}`", show(f))))
    }

    /// The `timestamp` field, in seconds ([`parse_timestamp`](crate::time::parse_timestamp)).
    ///
    /// # Errors
    /// [`FieldErrorKind::Timestamp`].
    pub fn timestamp(&self) -> std::result::Result<f64, FieldError> {
        self.timestamp_in(crate::time::TimeUnit::Seconds)
    }

    /// The `timestamp` field, numeric values in `unit`, in seconds
    /// ([`parse_timestamp_in`](crate::time::parse_timestamp_in)).
    ///
    /// # Errors
    /// [`FieldErrorKind::Timestamp`].
    pub fn timestamp_in(&self, unit: crate::time::TimeUnit) -> std::result::Result<f64, FieldError> {
        let f = self.field(if self.kind == LogKind::Beacons { 2 } else { 1 });
        let bad = |why: &dyn std::fmt::Display| {
            FieldError::new(FieldErrorKind::Timestamp, format!("timestamp = `{}`: {why}", show(f)))
        };
        let s = std::str::from_utf8(f).map_err(|_| bad(&"not UTF-8"))?;
        crate::time::parse_timestamp_in(s, unit).map_err(|e| bad(&e))
    }

    /// The `rsu` field (vehicle and RSU logs).
    ///
    /// # Errors
    /// [`FieldErrorKind::RsuId`].
    pub fn rsu(&self) -> std::result::Result<RsuId, FieldError> {
        let f = if self.kind == LogKind::Beacons { &[][..] } else { self.field(2) };
        rsu_id(f, "rsu")
    }

    /// The `receiver` field (beacon logs).
    ///
    /// # Errors
    /// [`FieldErrorKind::RsuId`].
    pub fn receiver(&self) -> std::result::Result<RsuId, FieldError> {
        let f = if self.kind == LogKind::Beacons { self.field(0) } else { &[][..] };
        rsu_id(f, "receiver")
    }

    /// The `sender` field (beacon logs).
    ///
    /// # Errors
    /// [`FieldErrorKind::RsuId`].
    pub fn sender(&self) -> std::result::Result<RsuId, FieldError> {
        let f = if self.kind == LogKind::Beacons { self.field(1) } else { &[][..] };
        rsu_id(f, "sender")
    }

    /// The `rssi` field (dBm), finite.
    ///
    /// # Errors
    /// [`FieldErrorKind::Rssi`] or [`FieldErrorKind::NonFiniteRssi`].
    pub fn rssi(&self) -> std::result::Result<f64, FieldError> {
        let f = self.field(3);
        parse_number(f).map_err(|e| match e {
            NumberError::NonFinite => FieldError::new(FieldErrorKind::NonFiniteRssi, format!("rssi = `{}`", show(f))),
            NumberError::Empty => FieldError::new(FieldErrorKind::Rssi, "rssi is empty".to_owned()),
            NumberError::Syntax => FieldError::new(FieldErrorKind::Rssi, format!("rssi = `{}`", show(f))),
        })
    }
}

fn rsu_id(f: &[u8], name: &str) -> std::result::Result<RsuId, FieldError> {
    parse_rsu_id(f).ok_or_else(|| FieldError::new(FieldErrorKind::RsuId, format!("{name} = `{}`", show(f))))
}

/// A log read record by record, with exact line numbers.
#[derive(Debug)]
pub struct LogReader<R> {
    csv: CsvFile<R>,
    cols: [usize; 4],
    width: usize,
    ignored: Vec<String>,
    header_line: u64,
    kind: LogKind,
}

impl<R: Read> LogReader<R> {
    /// Opens a log of `kind` from `reader` (named `path` in messages): reads the header
    /// and finds the columns.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::MissingHeader`], [`Error::BadHeader`],
    /// [`Error::MissingColumn`], [`Error::DuplicateColumn`].
    pub fn open(kind: LogKind, reader: R, path: &str) -> Result<Self> {
        let wanted = kind.columns();
        let (csv, header) = CsvFile::open(reader, path)?;
        let found = Columns::find(&header, path, wanted)?;
        let mut cols = [0; 4];
        for (k, c) in cols.iter_mut().enumerate() {
            *c = found.required(k, wanted, path)?;
        }
        let header_line = csv.line();
        Ok(LogReader { csv, cols, width: found.width, ignored: found.ignored, header_line, kind })
    }

    /// The header names the reader does not use, in header order.
    pub fn ignored_columns(&self) -> &[String] {
        &self.ignored
    }

    /// The header's 1-based line (lines before it are blank).
    pub fn header_line(&self) -> u64 {
        self.header_line
    }

    /// The next row, or `None` at the end of the file.
    ///
    /// # Errors
    /// [`Error::Io`]. A malformed record is not an error: see [`LogRow::Record`].
    pub fn next_row(&mut self) -> Result<Option<LogRow<'_>>> {
        let (cols, width, kind) = (&self.cols, self.width, self.kind);
        Ok(self.csv.next_row()?.map(|row| match row {
            Row::Blank => LogRow::Blank,
            Row::Record(line, Err(why)) => {
                LogRow::Record(line, Err(FieldError::new(FieldErrorKind::MalformedLine, why.to_owned())))
            }
            Row::Record(line, Ok(f)) if f.len() != width => LogRow::Record(
                line,
                Err(FieldError::new(
                    FieldErrorKind::MalformedLine,
                    format!("{} fields, the header has {width}", f.len()),
                )),
            ),
            Row::Record(line, Ok(fields)) => LogRow::Record(line, Ok(LogFields { fields, cols, kind })),
        }))
    }
}

/// Reads a whole log of `kind`, passing each record's fields to `parse`; the first
/// field error is an [`Error::Row`].
fn read_all<T>(
    kind: LogKind,
    reader: impl Read,
    path: &str,
    parse: impl Fn(&LogFields<'_>) -> std::result::Result<T, FieldError>,
) -> Result<Vec<T>> {
    let mut log = LogReader::open(kind, reader, path)?;
    let mut out = Vec::new();
    while let Some(row) = log.next_row()? {
        if let LogRow::Record(line, rec) = row {
            out.push(rec.and_then(|f| parse(&f)).map_err(|e| Error::row(path, line, e.detail))?);
        }
    }
    Ok(out)
}

/// Reads a whole vehicle log (`mac,timestamp,rsu,rssi`, columns in any order).
///
/// # Errors
/// As [`LogReader::open`]; [`Error::Row`] for the first record that does not parse.
pub fn read_vehicle_log(reader: impl Read, path: &str) -> Result<Vec<VehicleRecord>> {
    read_all(LogKind::VehicleLog, reader, path, |f| {
        Ok(VehicleRecord { vehicle: f.vehicle()?, time_s: f.timestamp()?, rsu: f.rsu()?, rssi_dbm: f.rssi()? })
    })
}

/// Reads a whole RSU log (`rsu,mac,timestamp,rssi`, columns in any order).
///
/// # Errors
/// As [`read_vehicle_log`].
pub fn read_rsu_log(reader: impl Read, path: &str) -> Result<Vec<RsuRecord>> {
    read_all(LogKind::RsuLog, reader, path, |f| {
        Ok(RsuRecord { rsu: f.rsu()?, vehicle: f.vehicle()?, time_s: f.timestamp()?, rssi_dbm: f.rssi()? })
    })
}

/// Reads a whole beacon log (`receiver,sender,timestamp,rssi`, columns in any order).
///
/// # Errors
/// As [`read_vehicle_log`].
pub fn read_beacons(reader: impl Read, path: &str) -> Result<Vec<Beacon>> {
    read_all(LogKind::Beacons, reader, path, |f| {
        Ok(Beacon { receiver: f.receiver()?, sender: f.sender()?, time_s: f.timestamp()?, rssi_dbm: f.rssi()? })
    })
}

/// Writes the vehicle log G_j: `mac,timestamp,rsu,rssi`, times with 3 decimals, RSSI
/// with 2.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_vehicle_log<W: Write>(mut w: W, rows: &[VehicleRecord]) -> io::Result<()> {
    writeln!(w, "mac,timestamp,rsu,rssi")?;
    for r in rows {
        writeln!(w, "{},{:.3},{},{:.2}", r.vehicle, r.time_s, r.rsu, r.rssi_dbm)?;
    }
    Ok(())
}

/// Writes the RSU log G_i: `rsu,mac,timestamp,rssi`, as [`write_vehicle_log`].
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_rsu_log<W: Write>(mut w: W, rows: &[RsuRecord]) -> io::Result<()> {
    writeln!(w, "rsu,mac,timestamp,rssi")?;
    for r in rows {
        writeln!(w, "{},{},{:.3},{:.2}", r.rsu, r.vehicle, r.time_s, r.rssi_dbm)?;
    }
    Ok(())
}

/// Writes the beacon log: `receiver,sender,timestamp,rssi`, as [`write_vehicle_log`].
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_beacons<W: Write>(mut w: W, rows: &[Beacon]) -> io::Result<()> {
    writeln!(w, "receiver,sender,timestamp,rssi")?;
    for b in rows {
        writeln!(w, "{},{},{:.3},{:.2}", b.receiver, b.sender, b.time_s, b.rssi_dbm)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::decimal::{round_cdb, round_ms};

    use crate::test_ids::{rsu, vehicle};

    proptest! {
        #[test]
        fn vehicle_logs_round_trip(rows in proptest::collection::vec(
            (vehicle(), -1e9f64..2e9, rsu(), -150.0f64..0.0), 0..30)
        ) {
            let rows: Vec<VehicleRecord> = rows
                .into_iter()
                .map(|(vehicle, t, rsu, p)| VehicleRecord { vehicle, time_s: round_ms(t), rsu, rssi_dbm: round_cdb(p) })
                .collect();
            let mut out = Vec::new();
            write_vehicle_log(&mut out, &rows).unwrap();
            prop_assert_eq!(read_vehicle_log(out.as_slice(), "v.csv").unwrap(), rows);
        }

        #[test]
        fn rsu_logs_and_beacons_round_trip(rows in proptest::collection::vec(
            (vehicle(), -1e4f64..1e4, rsu(), rsu(), -150.0f64..0.0), 0..30)
        ) {
            let g: Vec<RsuRecord> = rows
                .iter()
                .map(|&(vehicle, t, rsu, _, p)| RsuRecord { rsu, vehicle, time_s: round_ms(t), rssi_dbm: round_cdb(p) })
                .collect();
            let mut out = Vec::new();
            write_rsu_log(&mut out, &g).unwrap();
            prop_assert_eq!(read_rsu_log(out.as_slice(), "r.csv").unwrap(), g);
            let b: Vec<Beacon> = rows
                .iter()
                .map(|&(_, t, rx, tx, p)| Beacon { receiver: rx, sender: tx, time_s: round_ms(t), rssi_dbm: round_cdb(p) })
                .collect();
            let mut out = Vec::new();
            write_beacons(&mut out, &b).unwrap();
            prop_assert_eq!(read_beacons(out.as_slice(), "b.csv").unwrap(), b);
        }
    }

    #[test]
    fn columns_are_found_by_name_and_iso_times_accepted() {
        let text = "rssi,rsu,timestamp,mac\n-60.5,3,2023-03-28T18:40:00.125+0800,02-00-00-00-00-0a\n";
        let rows = read_vehicle_log(text.as_bytes(), "v.csv").unwrap();
        assert_eq!(rows[0].vehicle, VehicleId::simulated(10));
        assert_eq!(rows[0].time_s.to_bits(), 1_680_000_000.125f64.to_bits());
        assert_eq!((rows[0].rsu, rows[0].rssi_dbm.to_bits()), (RsuId::from(3), (-60.5f64).to_bits()));
    }

    #[test]
    fn a_bad_record_read_whole_names_the_file_and_line() {
        let text =
            "mac,timestamp,rsu,rssi\n02:00:00:00:00:01,0.1,1,-60\n\n02:00:00:00:00:01,2023-02-31T00:00:00Z,1,-60\n";
        match read_vehicle_log(text.as_bytes(), "v.csv") {
            Err(Error::Row { path, line: 4, message }) => {
                assert_eq!(path, "v.csv");
                assert!(message.contains("timestamp"), "{message}");
            }
            other => panic!("expected a row error, got {other:?}"),
        }
        let text = "receiver,sender,timestamp,rssi\n1,2,0.1\n";
        assert!(matches!(read_beacons(text.as_bytes(), "b.csv"), Err(Error::Row { line: 2, .. })));
        assert!(matches!(
            read_beacons("receiver,timestamp,rssi\n".as_bytes(), "b.csv"),
            Err(Error::MissingColumn { column: "sender", .. })
        ));
    }

    #[test]
    fn lenient_reading_reports_each_field_error() {
        let text = "mac,timestamp,rsu,rssi\nzz:00,0.1,1,-60\n02:00:00:00:00:01,x,1,-60\n02:00:00:00:00:01,0.1,r 1,-60\n02:00:00:00:00:01,0.1,1,inf\n02:00:00:00:00:01,0.1,1\n";
        let mut r = LogReader::open(LogKind::VehicleLog, text.as_bytes(), "v.csv").unwrap();
        let mut kinds = Vec::new();
        while let Some(row) = r.next_row().unwrap() {
            let LogRow::Record(_, rec) = row else { continue };
            let k = rec.and_then(|f| {
                f.vehicle()?;
                f.timestamp()?;
                f.rsu()?;
                f.rssi()
            });
            kinds.push(k.unwrap_err().kind);
        }
        use FieldErrorKind as K;
        assert_eq!(kinds, vec![K::VehicleId, K::Timestamp, K::RsuId, K::NonFiniteRssi, K::MalformedLine]);
    }
}
