//! CSV output in the formats of `docs/formats.md`, and readers for the two files
//! `evaluate` needs (truth and track).
//!
//! Writers format every number themselves (times and coordinates with 3 decimals, RSSI
//! with 2) so the bytes depend only on the values, and the values were rounded before
//! use, so reading a file back gives exactly the in-memory values.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use cv2x_rss_model::{Beacon, MacAddress, Position, Rsu};

use crate::error::{Error, Result};
use crate::metrics::TrackPoint;
use crate::simulate::{RsuRecord, RsuTruth, Simulation, TruthRecord, VehicleRecord};

/// The files [`Simulation::write_dir`] writes, in order.
pub const OUTPUT_FILES: [&str; 7] =
    ["rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "truth.csv", "rsu_truth.csv", "scenario.toml"];

/// Writes the RSU table `rsu,x,y,p0_dbm` (P0 is the environment's: the paper treats it as
/// known from a 1 m reference measurement, §III-D).
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_rsus<W: Write>(mut w: W, rsus: &[Rsu], p0_dbm: f64) -> std::io::Result<()> {
    writeln!(w, "rsu,x,y,p0_dbm")?;
    for r in rsus {
        writeln!(w, "{},{:.3},{:.3},{:.2}", r.id, r.position.x, r.position.y, p0_dbm)?;
    }
    Ok(())
}

/// Writes the vehicle log G_j: `mac,timestamp,rsu,rssi`.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_vehicle_log<W: Write>(mut w: W, rows: &[VehicleRecord]) -> std::io::Result<()> {
    writeln!(w, "mac,timestamp,rsu,rssi")?;
    for r in rows {
        writeln!(w, "{},{:.3},{},{:.2}", r.mac, r.time_s, r.rsu, r.rssi_dbm)?;
    }
    Ok(())
}

/// Writes the RSU log G_i: `rsu,mac,timestamp,rssi`.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_rsu_log<W: Write>(mut w: W, rows: &[RsuRecord]) -> std::io::Result<()> {
    writeln!(w, "rsu,mac,timestamp,rssi")?;
    for r in rows {
        writeln!(w, "{},{},{:.3},{:.2}", r.rsu, r.mac, r.time_s, r.rssi_dbm)?;
    }
    Ok(())
}

/// Writes the beacon log: `receiver,sender,timestamp,rssi`.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_beacons<W: Write>(mut w: W, rows: &[Beacon]) -> std::io::Result<()> {
    writeln!(w, "receiver,sender,timestamp,rssi")?;
    for b in rows {
        writeln!(w, "{},{},{:.3},{:.2}", b.receiver, b.sender, b.time_s, b.rssi_dbm)?;
    }
    Ok(())
}

/// Writes the truth: `mac,timestamp,x,y`.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_truth<W: Write>(mut w: W, rows: &[TruthRecord]) -> std::io::Result<()> {
    writeln!(w, "mac,timestamp,x,y")?;
    for r in rows {
        writeln!(w, "{},{:.3},{:.3},{:.3}", r.mac, r.time_s, r.position.x, r.position.y)?;
    }
    Ok(())
}

/// Writes the simulator's hidden per-RSU draws: `rsu,gamma,clock_offset_ms`.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_rsu_truth<W: Write>(mut w: W, rows: &[RsuTruth]) -> std::io::Result<()> {
    writeln!(w, "rsu,gamma,clock_offset_ms")?;
    for r in rows {
        writeln!(w, "{},{:.6},{:.6}", r.rsu, r.gamma, r.clock_offset_s * 1e3)?;
    }
    Ok(())
}

impl Simulation {
    /// Writes every output file ([`OUTPUT_FILES`]) into `dir`, creating it if needed, and
    /// returns their paths.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file; [`Error::Serialize`] for the scenario.
    pub fn write_dir(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|error| Error::Io { path: dir.to_owned(), error })?;
        let p0 = self.scenario.environment.p0_dbm;
        let toml = self.scenario.to_toml_string()?;
        let mut paths = Vec::with_capacity(OUTPUT_FILES.len());
        for name in OUTPUT_FILES {
            let path = dir.join(name);
            let io = |error| Error::Io { path: path.clone(), error };
            let mut w = BufWriter::new(File::create(&path).map_err(io)?);
            match name {
                "rsus.csv" => write_rsus(&mut w, &self.rsus, p0),
                "vehicle_log.csv" => write_vehicle_log(&mut w, &self.vehicle_log),
                "rsu_log.csv" => write_rsu_log(&mut w, &self.rsu_log),
                "beacons.csv" => write_beacons(&mut w, &self.beacons),
                "truth.csv" => write_truth(&mut w, &self.truth),
                "rsu_truth.csv" => write_rsu_truth(&mut w, &self.rsu_truth),
                _ => writeln!(w, "# Resolved scenario of a cv2x-loca simulate run (seed {}).", self.seed)
                    .and_then(|()| w.write_all(toml.as_bytes())),
            }
            .and_then(|()| w.flush())
            .map_err(io)?;
            paths.push(path);
        }
        Ok(paths)
    }
}

/// Parses a timestamp: seconds as a decimal number, or ISO-8601 / RFC 3339 with a time
/// zone (`2023-03-28T10:00:00.125+08:00`, `…Z`; a space may replace the `T`), converted to
/// seconds since the Unix epoch. `None` if it is neither.
pub fn parse_timestamp(s: &str) -> Option<f64> {
    let s = s.trim();
    if let Ok(v) = s.parse::<f64>() {
        return v.is_finite().then_some(v);
    }
    let b = s.as_bytes();
    if b.len() < 20 || b[4] != b'-' || b[7] != b'-' || !(b[10] == b'T' || b[10] == b't' || b[10] == b' ') {
        return None;
    }
    let num = |r: std::ops::Range<usize>| -> Option<i64> {
        let t = s.get(r)?;
        t.bytes().all(|c| c.is_ascii_digit()).then(|| t.parse().ok())?
    };
    let (year, month, day) = (num(0..4)?, num(5..7)?, num(8..10)?);
    if b[13] != b':' || b[16] != b':' {
        return None;
    }
    let (hour, minute, second) = (num(11..13)?, num(14..16)?, num(17..19)?);
    if !(1..=12).contains(&month) || !(1..=31).contains(&day) || hour > 23 || minute > 59 || second > 60 {
        return None;
    }
    let mut rest = &s[19..];
    let mut frac = 0.0;
    if let Some(r) = rest.strip_prefix('.') {
        let digits = r.bytes().take_while(u8::is_ascii_digit).count();
        if digits == 0 {
            return None;
        }
        frac = format!("0.{}", &r[..digits]).parse().ok()?;
        rest = &r[digits..];
    }
    let offset_s = match rest {
        "Z" | "z" => 0,
        _ => {
            let rb = rest.as_bytes();
            if rb.len() != 6 || rb[3] != b':' || !(rb[0] == b'+' || rb[0] == b'-') {
                return None;
            }
            let (h, m): (i64, i64) = (rest[1..3].parse().ok()?, rest[4..6].parse().ok()?);
            if h > 23 || m > 59 {
                return None;
            }
            let sign = if rb[0] == b'-' { -1 } else { 1 };
            sign * (h * 3600 + m * 60)
        }
    };
    // Days from civil (H. Hinnant's algorithm), proleptic Gregorian calendar.
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (month + 9) % 12;
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let secs = days * 86_400 + hour * 3600 + minute * 60 + second - offset_s;
    Some(secs as f64 + frac)
}

/// Column positions of a CSV header, found by name.
struct Columns {
    path: PathBuf,
    headers: csv::StringRecord,
}

impl Columns {
    fn find(&self, name: &'static str) -> Result<usize> {
        self.headers
            .iter()
            .position(|h| h.trim().eq_ignore_ascii_case(name))
            .ok_or_else(|| Error::MissingColumn { path: self.path.clone(), column: name })
    }
}

/// A CSV file read into memory, with its line starts: the `csv` crate's own line
/// counter skips blank lines, and users need the line an editor shows.
struct CsvFile {
    bytes: Vec<u8>,
    newlines: Vec<usize>,
}

impl CsvFile {
    fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|error| Error::Io { path: path.to_owned(), error })?;
        let newlines = bytes.iter().enumerate().filter(|(_, b)| **b == b'\n').map(|(i, _)| i).collect();
        Ok(CsvFile { bytes, newlines })
    }

    /// The 1-based line of the record starting at byte `offset`. The `csv` crate reports
    /// a record's start before the blank lines it skipped, so skip them here too.
    fn line_of(&self, offset: u64) -> u64 {
        let mut offset = usize::try_from(offset).unwrap_or(usize::MAX);
        while matches!(self.bytes.get(offset), Some(b'\n' | b'\r')) {
            offset += 1;
        }
        self.newlines.partition_point(|&n| n < offset) as u64 + 1
    }

    fn reader(&self) -> csv::Reader<&[u8]> {
        csv::ReaderBuilder::new().flexible(true).trim(csv::Trim::All).from_reader(self.bytes.as_slice())
    }
}

fn open_csv(path: &Path) -> Result<(CsvFile, Columns)> {
    let file = CsvFile::read(path)?;
    let headers = file
        .reader()
        .headers()
        .map_err(|e| Error::Csv { path: path.to_owned(), line: 1, message: e.to_string() })?
        .clone();
    Ok((file, Columns { path: path.to_owned(), headers }))
}

/// One row's fields, with its line for error messages.
struct Row<'a> {
    path: &'a Path,
    line: u64,
    record: &'a csv::StringRecord,
}

impl Row<'_> {
    fn err(&self, message: String) -> Error {
        Error::Csv { path: self.path.to_owned(), line: self.line, message }
    }

    fn field(&self, i: usize, name: &str) -> Result<&str> {
        self.record.get(i).ok_or_else(|| self.err(format!("missing `{name}` field")))
    }

    fn mac(&self, i: usize) -> Result<MacAddress> {
        let v = self.field(i, "mac")?;
        v.parse().map_err(|_| self.err(format!("invalid MAC address `{v}`")))
    }

    fn time(&self, i: usize) -> Result<f64> {
        let v = self.field(i, "timestamp")?;
        parse_timestamp(v).ok_or_else(|| self.err(format!("invalid timestamp `{v}` (seconds or ISO-8601 expected)")))
    }

    fn number(&self, i: usize, name: &str) -> Result<f64> {
        let v = self.field(i, name)?;
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.err(format!("invalid `{name}` value `{v}` (a finite number expected)"))),
        }
    }
}

fn for_each_row(path: &Path, file: &CsvFile, mut f: impl FnMut(&Row<'_>) -> Result<()>) -> Result<()> {
    let mut reader = file.reader();
    let mut record = csv::StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {
                let line = record.position().map_or(0, |p| file.line_of(p.byte()));
                f(&Row { path, line, record: &record })?;
            }
            Err(e) => {
                let line = e.position().map_or(0, |p| file.line_of(p.byte()));
                return Err(Error::Csv { path: path.to_owned(), line, message: e.to_string() });
            }
        }
    }
    Ok(())
}

/// Reads a truth file (`mac,timestamp,x,y`, columns in any order, extra columns ignored).
///
/// # Errors
/// [`Error::Io`], [`Error::MissingColumn`], or [`Error::Csv`] with the line of a
/// malformed row.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRecord>> {
    let (file, cols) = open_csv(path)?;
    let (m, t, x, y) = (cols.find("mac")?, cols.find("timestamp")?, cols.find("x")?, cols.find("y")?);
    let mut out = Vec::new();
    for_each_row(path, &file, |row| {
        out.push(TruthRecord {
            mac: row.mac(m)?,
            time_s: row.time(t)?,
            position: Position::new(row.number(x, "x")?, row.number(y, "y")?),
        });
        Ok(())
    })?;
    Ok(out)
}

/// A track file read by [`read_track`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrackFile {
    /// Rows with a position.
    pub points: Vec<TrackPoint>,
    /// Rows whose `x` and `y` are both empty (no estimate at that instant).
    pub without_estimate: usize,
}

/// Reads a track file; only `mac`, `timestamp`, `x`, `y` are needed, other columns are
/// ignored. A row whose `x` and `y` are both empty counts as "no estimate".
///
/// # Errors
/// [`Error::Io`], [`Error::MissingColumn`], or [`Error::Csv`] with the line of a
/// malformed row.
pub fn read_track(path: &Path) -> Result<TrackFile> {
    let (file, cols) = open_csv(path)?;
    let (m, t, x, y) = (cols.find("mac")?, cols.find("timestamp")?, cols.find("x")?, cols.find("y")?);
    let mut out = TrackFile { points: Vec::new(), without_estimate: 0 };
    for_each_row(path, &file, |row| {
        let (mac, time_s) = (row.mac(m)?, row.time(t)?);
        if row.field(x, "x")?.is_empty() && row.field(y, "y")?.is_empty() {
            out.without_estimate += 1;
            return Ok(());
        }
        out.points.push(TrackPoint { mac, time_s, position: Position::new(row.number(x, "x")?, row.number(y, "y")?) });
        Ok(())
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_parse_as_seconds_or_rfc3339() {
        assert_eq!(parse_timestamp("12.5"), Some(12.5));
        assert_eq!(parse_timestamp("1970-01-01T00:00:00Z"), Some(0.0));
        // 2023-03-28T02:00:00Z: 19444 days after the epoch (by hand: 53 years incl. 13
        // leap days = 19358 days to 2023-01-01, + 31 + 28 + 27 = 86) → 19444·86400 + 7200.
        assert_eq!(parse_timestamp("2023-03-28T10:00:00.125+08:00"), Some(19_444.0 * 86_400.0 + 7200.0 + 0.125));
        assert_eq!(parse_timestamp("2023-03-28 02:00:00Z"), Some(19_444.0 * 86_400.0 + 7200.0));
        for bad in ["", "nan", "inf", "2023-03-28T10:00:00", "2023-13-01T00:00:00Z", "2023-03-28T10:00:00.+08:00"] {
            assert_eq!(parse_timestamp(bad), None, "{bad}");
        }
    }

    #[test]
    fn readers_name_the_line_of_a_bad_row_and_missing_columns() {
        let dir = std::env::temp_dir().join(format!("cv2x-scenario-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("truth.csv");
        std::fs::write(
            &p,
            "timestamp,mac,y,x,extra\n0.0,02:00:00:00:00:01,1.0,2.0,z\n\n0.1,02:00:00:00:00:01,abc,2.0,z\n",
        )
        .unwrap();
        let e = read_truth(&p).unwrap_err();
        assert!(matches!(e, Error::Csv { line: 4, .. }), "{e}");
        std::fs::write(&p, "timestamp,mac,y,x\n0.0,02:00:00:00:00:01,1.0,2.0\n").unwrap();
        let t = read_truth(&p).unwrap();
        assert_eq!(t[0].position, Position::new(2.0, 1.0));
        std::fs::write(&p, "timestamp,mac,x\n0.0,02:00:00:00:00:01,1.0\n").unwrap();
        assert!(matches!(read_truth(&p), Err(Error::MissingColumn { column: "y", .. })));
        let q = dir.join("track.csv");
        std::fs::write(&q, "mac,timestamp,x,y,method\n02:00:00:00:00:01,0.0,,,LLS\n02:00:00:00:00:01,0.1,1,2,LLS\n")
            .unwrap();
        let tr = read_track(&q).unwrap();
        assert_eq!((tr.points.len(), tr.without_estimate), (1, 1));
        std::fs::write(&q, "mac,timestamp,x,y\n02:00:00:00:00:0Z,0.0,1,2\n").unwrap();
        assert!(matches!(read_track(&q), Err(Error::Csv { line: 2, .. })));
        assert!(matches!(read_track(&dir.join("missing.csv")), Err(Error::Io { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
