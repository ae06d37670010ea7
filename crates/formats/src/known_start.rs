//! Known starts: for each vehicle, the state its track starts from instead of the cold
//! start (the last GNSS fix and velocity before a tunnel), given by the user as a file
//! (`localize --known-start`, docs/formats.md).
//!
//! One row per vehicle, columns by name: `vehicle`, `time_s`, a position (`x_m`,`y_m`
//! in metres in the RSU table's frame, or `lat`,`lon` in degrees), `vx_mps`,`vy_mps`
//! (metres per second along x and y; with `lat`,`lon`, east and north, the axes of the
//! geodetic table's local frame), `position_sigma_m`, `velocity_sigma_mps`, and
//! optionally `offset_db`,`offset_sigma_db` (the vehicle's power offset and its
//! standard deviation). Every row error names the file and the line.
//!
//! This module only reads the file; the covariance built from the σs and the checks
//! against the log (a start after the vehicle's first epoch, a vehicle the log never
//! names) belong to the localizer.

use std::io::Read;
use std::path::Path;

use cv2x_rss_model::{Position, VehicleId};

use crate::error::{Error, Result};
use crate::geo::LocalFrame;
use crate::strict::{StrictCsv, StrictRow};

/// Where a known start puts the vehicle, in the coordinates the file gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartPosition {
    /// `x_m`,`y_m`: metres in the RSU table's frame.
    Metric(Position),
    /// `lat`,`lon`: degrees (WGS-84).
    Geodetic {
        /// Latitude (degrees, in [−90, 90]).
        lat_deg: f64,
        /// Longitude (degrees, in [−180, 180]).
        lon_deg: f64,
    },
}

/// One row of a known-start file.
///
/// # Units
/// s, m (or degrees), m/s, dB.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownStartRow {
    /// The vehicle (the logs' spelling rules: a MAC or a token).
    pub vehicle: VehicleId,
    /// The row's 1-based physical line, for messages about it later (a start after the
    /// vehicle's first epoch is only found once the log is read).
    pub line: u64,
    /// The instant the state holds at (s, the logs' time base; ISO-8601 accepted).
    pub time_s: f64,
    /// The position.
    pub position: StartPosition,
    /// The velocity (m/s) along x and y, or east and north for a geodetic position.
    pub velocity_mps: (f64, f64),
    /// The standard deviation of each position coordinate (m, > 0).
    pub position_sigma_m: f64,
    /// The standard deviation of each velocity component (m/s, > 0).
    pub velocity_sigma_mps: f64,
    /// The power offset and its standard deviation (dB, σ > 0), if given.
    pub offset_db: Option<(f64, f64)>,
}

impl KnownStartRow {
    /// The position in metres: a metric one as it is, a geodetic one in `frame`.
    ///
    /// # Errors
    /// [`Error::FrameNeeded`] for a geodetic position without a frame.
    pub fn local_position(&self, frame: Option<&LocalFrame>, path: &str) -> Result<Position> {
        match (self.position, frame) {
            (StartPosition::Metric(p), _) => Ok(p),
            (StartPosition::Geodetic { lat_deg, lon_deg }, Some(f)) => Ok(f.to_local(lat_deg, lon_deg)),
            (StartPosition::Geodetic { .. }, None) => Err(Error::FrameNeeded { path: path.to_owned() }),
        }
    }
}

/// The columns, in the order the reader indexes them.
const COLUMNS: [&str; 12] = [
    "vehicle",
    "time_s",
    "x_m",
    "y_m",
    "lat",
    "lon",
    "vx_mps",
    "vy_mps",
    "position_sigma_m",
    "velocity_sigma_mps",
    "offset_db",
    "offset_sigma_db",
];
const VEHICLE: usize = 0;
const TIME: usize = 1;
const X: usize = 2;
const Y: usize = 3;
const LAT: usize = 4;
const LON: usize = 5;
const VX: usize = 6;
const VY: usize = 7;
const POSITION_SIGMA: usize = 8;
const VELOCITY_SIGMA: usize = 9;
const OFFSET: usize = 10;
const OFFSET_SIGMA: usize = 11;

/// Reads a known-start file (see the module docs), in file order.
///
/// # Errors
/// [`Error::Io`], [`Error::MissingHeader`]; [`Error::MissingColumn`] for a required
/// column, for neither `x_m`,`y_m` nor `lat`,`lon`, or for one of `offset_db`,
/// `offset_sigma_db` without the other; [`Error::DuplicateColumn`] for a header with
/// both position pairs (which one holds the start would be a guess); [`Error::Row`],
/// with its line, for a field that does not parse, a σ ≤ 0, an offset without its σ
/// (or the reverse), a coordinate out of range, or a vehicle given twice.
pub fn read_known_starts(reader: impl Read, path: &str) -> Result<Vec<KnownStartRow>> {
    let required = [VEHICLE, TIME, VX, VY, POSITION_SIGMA, VELOCITY_SIGMA];
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &required, false)?;
    let has = |k: usize| csv.columns().index[k].is_some();
    let (metric, geodetic) = (has(X) && has(Y), has(LAT) && has(LON));
    match (metric, geodetic) {
        (false, false) => {
            return Err(Error::MissingColumn { path: path.to_owned(), column: "x_m`,`y_m` or `lat`,`lon" });
        }
        // Two positions per row would leave the reader to pick one silently.
        (true, true) => {
            return Err(Error::DuplicateColumn { path: path.to_owned(), column: "x_m`,`y_m` and `lat`,`lon" });
        }
        _ => {}
    }
    match (has(OFFSET), has(OFFSET_SIGMA)) {
        (true, false) => return Err(Error::MissingColumn { path: path.to_owned(), column: "offset_sigma_db" }),
        (false, true) => return Err(Error::MissingColumn { path: path.to_owned(), column: "offset_db" }),
        _ => {}
    }
    let mut out: Vec<KnownStartRow> = Vec::new();
    while let Some(row) = csv.next_row()? {
        let start = parse_row(&row, metric)?;
        if let Some(first) = out.iter().find(|s| s.vehicle == start.vehicle) {
            return Err(row.err(format!(
                "vehicle {} already has a known start (line {}): one per vehicle",
                start.vehicle, first.line
            )));
        }
        out.push(start);
    }
    Ok(out)
}

/// [`read_known_starts`] of a file.
///
/// # Errors
/// As [`read_known_starts`].
pub fn read_known_starts_path(path: &Path) -> Result<Vec<KnownStartRow>> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_known_starts(file, &name)
}

fn parse_row(row: &StrictRow<'_>, metric: bool) -> Result<KnownStartRow> {
    let positive = |k: usize| -> Result<f64> {
        let v = row.number(k)?;
        if v > 0.0 { Ok(v) } else { Err(row.err(format!("`{}` = {v} must be > 0", COLUMNS[k]))) }
    };
    let position = if metric {
        StartPosition::Metric(Position::new(row.number(X)?, row.number(Y)?))
    } else {
        let (lat_deg, lon_deg) = crate::truth::degrees(row, LAT, LON)?;
        StartPosition::Geodetic { lat_deg, lon_deg }
    };
    let offset_db = match (row.optional_number(OFFSET)?, row.optional_number(OFFSET_SIGMA)?) {
        (None, None) => None,
        (Some(b), Some(_)) => Some((b, positive(OFFSET_SIGMA)?)),
        (Some(_), None) => return Err(row.err("`offset_db` is given without `offset_sigma_db`")),
        (None, Some(_)) => return Err(row.err("`offset_sigma_db` is given without `offset_db`")),
    };
    Ok(KnownStartRow {
        vehicle: row.vehicle(VEHICLE)?,
        line: row.line,
        time_s: row.time(TIME)?,
        position,
        velocity_mps: (row.number(VX)?, row.number(VY)?),
        position_sigma_m: positive(POSITION_SIGMA)?,
        velocity_sigma_mps: positive(VELOCITY_SIGMA)?,
        offset_db,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "vehicle,time_s,x_m,y_m,vx_mps,vy_mps,position_sigma_m,velocity_sigma_mps";

    fn read(s: &str) -> Result<Vec<KnownStartRow>> {
        read_known_starts(s.as_bytes(), "starts.csv")
    }

    fn row_error_on(s: &str, line: u64, needle: &str) {
        match read(s) {
            Err(Error::Row { line: l, ref message, .. }) if l == line => {
                assert!(message.contains(needle), "`{needle}` not in {message}");
            }
            other => panic!("expected a row error on line {line}, got {other:?}"),
        }
    }

    #[test]
    fn metric_rows_with_and_without_an_offset() {
        let text = format!(
            "{HEADER},offset_db,offset_sigma_db\n02:00:00:00:00:01,0.5,1,2,7,0,2,1,,\n\nobu-7,3,4,5,6,7,8,9,-1.5,0.5\n"
        );
        let rows = read(&text).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].vehicle, VehicleId::simulated(1));
        assert_eq!((rows[0].line, rows[0].time_s), (2, 0.5));
        assert_eq!(rows[0].position, StartPosition::Metric(Position::new(1.0, 2.0)));
        assert_eq!(rows[0].velocity_mps, (7.0, 0.0));
        assert_eq!((rows[0].position_sigma_m, rows[0].velocity_sigma_mps, rows[0].offset_db), (2.0, 1.0, None));
        assert_eq!((rows[1].line, rows[1].offset_db), (4, Some((-1.5, 0.5))));
    }

    #[test]
    fn geodetic_rows_need_a_frame() {
        let text = "vehicle,time_s,lat,lon,vx_mps,vy_mps,position_sigma_m,velocity_sigma_mps\n1a2b3c,0,40.76,-111.84,0,10,3,1\n";
        let rows = read(text).unwrap();
        assert_eq!(rows[0].position, StartPosition::Geodetic { lat_deg: 40.76, lon_deg: -111.84 });
        assert!(matches!(rows[0].local_position(None, "s"), Err(Error::FrameNeeded { .. })));
        let frame = LocalFrame { origin_lat_deg: 40.76, origin_lon_deg: -111.84 };
        assert!(rows[0].local_position(Some(&frame), "s").unwrap().coords.norm() < 1e-6);
    }

    #[test]
    fn bad_files_are_errors_naming_the_line() {
        row_error_on(&format!("{HEADER}\n1,0,0,0,7,0,2,1\n2,0,0,x,7,0,2,1\n"), 3, "`y_m` = `x`: not a number");
        row_error_on(&format!("{HEADER}\n1,0,0,0,7,0,0,1\n"), 2, "`position_sigma_m` = 0 must be > 0");
        row_error_on(&format!("{HEADER}\n1,0,0,0,7,0,2,-1\n"), 2, "`velocity_sigma_mps` = -1 must be > 0");
        row_error_on(&format!("{HEADER}\n1,0,0,0,7,0,2,1\n1,1,0,0,7,0,2,1\n"), 3, "already has a known start (line 2)");
        row_error_on(
            &format!("{HEADER},offset_db,offset_sigma_db\n1,0,0,0,7,0,2,1,1,\n"),
            2,
            "without `offset_sigma_db`",
        );
        row_error_on(&format!("{HEADER},offset_db,offset_sigma_db\n1,0,0,0,7,0,2,1,1,0\n"), 2, "must be > 0");
        row_error_on(&format!("{HEADER}\n1,0,0,0,7,0,2\n"), 2, "`velocity_sigma_mps` = ``: missing value");
        let missing = read("vehicle,time_s,x_m,y_m,vx_mps,position_sigma_m,velocity_sigma_mps\n");
        assert!(matches!(missing, Err(Error::MissingColumn { column: "vy_mps", .. })), "{missing:?}");
        let no_position = read("vehicle,time_s,vx_mps,vy_mps,position_sigma_m,velocity_sigma_mps\n");
        assert!(matches!(no_position, Err(Error::MissingColumn { .. })));
        let both = read(&format!("{HEADER},lat,lon\n"));
        assert!(matches!(both, Err(Error::DuplicateColumn { .. })));
        let half_offset = read(&format!("{HEADER},offset_db\n"));
        assert!(matches!(half_offset, Err(Error::MissingColumn { column: "offset_sigma_db", .. })));
    }
}
