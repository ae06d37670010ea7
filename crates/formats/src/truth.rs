//! The ground truth: `truth.csv` (where each vehicle was, as [`TruthPoint`]s in metres,
//! or as [`GeodeticPoint`]s in degrees from a real survey or GNSS reference) and
//! `rsu_truth.csv` (what the simulator drew for each RSU, as [`RsuTruth`]s).

use std::io::{self, Read, Write};
use std::path::Path;

use cv2x_rss_model::{Position, RsuId, TruthPoint, VehicleId};

use crate::error::{Error, Result};
use crate::geo::LocalFrame;
use crate::strict::{StrictCsv, StrictRow};

/// Writes the truth: `mac,timestamp,x,y`, times and positions with 3 decimals (the
/// simulator rounds both to 1 ms / 1 mm first, so the file reads back to the same
/// values).
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_truth<W: Write>(mut w: W, rows: &[TruthPoint]) -> io::Result<()> {
    writeln!(w, "mac,timestamp,x,y")?;
    for r in rows {
        writeln!(w, "{},{:.3},{:.3},{:.3}", r.vehicle, r.time_s, r.position.x, r.position.y)?;
    }
    Ok(())
}

/// Reads a truth file (`mac,timestamp,x,y`, columns in any order, extra columns
/// ignored), in file order.
///
/// # Errors
/// [`Error::Io`], [`Error::MissingHeader`], [`Error::MissingColumn`], or [`Error::Row`]
/// with the line of a row that does not parse.
pub fn read_truth(reader: impl Read, path: &str) -> Result<Vec<TruthPoint>> {
    const COLUMNS: [&str; 4] = ["mac", "timestamp", "x", "y"];
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &[0, 1, 2, 3], false)?;
    let mut out = Vec::new();
    while let Some(row) = csv.next_row()? {
        out.push(TruthPoint {
            vehicle: row.vehicle(0)?,
            time_s: row.time(1)?,
            position: Position::new(row.number(2)?, row.number(3)?),
        });
    }
    Ok(out)
}

/// [`read_truth`] of a file.
///
/// # Errors
/// As [`read_truth`].
pub fn read_truth_path(path: &Path) -> Result<Vec<TruthPoint>> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_truth(file, &name)
}

/// A truth row in degrees: where a vehicle was, as WGS-84 latitude and longitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeodeticPoint {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The instant (s).
    pub time_s: f64,
    /// Latitude (degrees, in [−90, 90]).
    pub lat_deg: f64,
    /// Longitude (degrees, in [−180, 180]).
    pub lon_deg: f64,
}

/// The rows of a truth file, in the coordinates the file gives.
#[derive(Debug, Clone, PartialEq)]
pub enum TruthRows {
    /// `x`,`y` in metres, in the frame of the RSU table.
    Metric(Vec<TruthPoint>),
    /// `lat`,`lon` in degrees.
    Geodetic(Vec<GeodeticPoint>),
}

impl TruthRows {
    /// The rows in metres: metric rows as they are, geodetic rows projected into `frame`.
    ///
    /// # Errors
    /// [`Error::FrameNeeded`] for geodetic rows without a frame.
    pub fn into_local(self, frame: Option<&LocalFrame>, path: &str) -> Result<Vec<TruthPoint>> {
        match (self, frame) {
            (TruthRows::Metric(rows), _) => Ok(rows),
            (TruthRows::Geodetic(rows), Some(f)) => Ok(rows
                .iter()
                .map(|g| TruthPoint {
                    vehicle: g.vehicle,
                    time_s: g.time_s,
                    position: f.to_local(g.lat_deg, g.lon_deg),
                })
                .collect()),
            (TruthRows::Geodetic(_), None) => Err(Error::FrameNeeded { path: path.to_owned() }),
        }
    }
}

/// Reads a truth file with positions either in metres (`mac,timestamp,x,y`) or in
/// degrees (`mac,timestamp,lat,lon`); columns in any order, extra columns ignored. When
/// both pairs are present, `x`,`y` are used.
///
/// # Errors
/// [`Error::Io`], [`Error::MissingHeader`], [`Error::MissingColumn`] (`mac`,
/// `timestamp`, or neither `x`,`y` nor `lat`,`lon`), or [`Error::Row`] with the line of a
/// row that does not parse, or a latitude outside ±90° or longitude outside ±180°.
pub fn read_truth_rows(reader: impl Read, path: &str) -> Result<TruthRows> {
    const COLUMNS: [&str; 6] = ["mac", "timestamp", "x", "y", "lat", "lon"];
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &[0, 1], false)?;
    let has = |k: usize| csv.columns().index[k].is_some();
    let metric = has(2) && has(3);
    let geodetic = has(4) && has(5);
    if !metric && !geodetic {
        return Err(Error::MissingColumn { path: path.to_owned(), column: "x`,`y` or `lat`,`lon" });
    }
    let (mut m, mut g) = (Vec::new(), Vec::new());
    while let Some(row) = csv.next_row()? {
        let (vehicle, time_s) = (row.vehicle(0)?, row.time(1)?);
        if metric {
            m.push(TruthPoint { vehicle, time_s, position: Position::new(row.number(2)?, row.number(3)?) });
        } else {
            let (lat_deg, lon_deg) = degrees(&row, 4, 5)?;
            g.push(GeodeticPoint { vehicle, time_s, lat_deg, lon_deg });
        }
    }
    Ok(if metric { TruthRows::Metric(m) } else { TruthRows::Geodetic(g) })
}

/// [`read_truth_rows`] of a file.
///
/// # Errors
/// As [`read_truth_rows`].
pub fn read_truth_rows_path(path: &Path) -> Result<TruthRows> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_truth_rows(file, &name)
}

/// Columns `lat`, `lon` of a row, range-checked.
pub(crate) fn degrees(row: &StrictRow<'_>, lat: usize, lon: usize) -> Result<(f64, f64)> {
    let (a, b) = (row.number(lat)?, row.number(lon)?);
    if !(-90.0..=90.0).contains(&a) {
        return Err(row.err(format!("`lat` = {a} is outside [-90, 90] degrees")));
    }
    if !(-180.0..=180.0).contains(&b) {
        return Err(row.err(format!("`lon` = {b} is outside [-180, 180] degrees")));
    }
    Ok((a, b))
}

/// What the simulator drew for one RSU (hidden from estimators; `rsu_truth.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RsuTruth {
    /// The RSU.
    pub rsu: RsuId,
    /// Its true path-loss exponent γᵢ.
    pub gamma: f64,
    /// Its clock's offset from the vehicle clock (s): RSU time = vehicle time + offset.
    pub clock_offset_s: f64,
}

/// Writes the per-RSU draws: `rsu,gamma,clock_offset_ms`, both with 6 decimals (the
/// offset in milliseconds). The values are not rounded before use, so the file holds
/// them to 10⁻⁶ (γ) and 1 ns (offset).
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_rsu_truth<W: Write>(mut w: W, rows: &[RsuTruth]) -> io::Result<()> {
    writeln!(w, "rsu,gamma,clock_offset_ms")?;
    for r in rows {
        writeln!(w, "{},{:.6},{:.6}", r.rsu, r.gamma, r.clock_offset_s * 1e3)?;
    }
    Ok(())
}

/// Reads `rsu_truth.csv` (`rsu,gamma,clock_offset_ms`, columns in any order).
///
/// # Errors
/// As [`read_truth`].
pub fn read_rsu_truth(reader: impl Read, path: &str) -> Result<Vec<RsuTruth>> {
    const COLUMNS: [&str; 3] = ["rsu", "gamma", "clock_offset_ms"];
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &[0, 1, 2], false)?;
    let mut out = Vec::new();
    while let Some(row) = csv.next_row()? {
        out.push(RsuTruth { rsu: row.rsu(0)?, gamma: row.number(1)?, clock_offset_s: row.number(2)? / 1e3 });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::decimal::{round_mm, round_ms};

    proptest! {
        #[test]
        fn truth_round_trips(rows in proptest::collection::vec((crate::test_ids::vehicle(), -1e9f64..2e9, -1e5f64..1e5, -1e5f64..1e5), 0..30)) {
            let rows: Vec<TruthPoint> = rows
                .into_iter()
                .map(|(m, t, x, y)| TruthPoint { vehicle: m, time_s: round_ms(t), position: Position::new(round_mm(x), round_mm(y)) })
                .collect();
            let mut out = Vec::new();
            write_truth(&mut out, &rows).unwrap();
            prop_assert_eq!(read_truth(out.as_slice(), "truth.csv").unwrap(), rows);
        }

        #[test]
        fn rsu_truth_round_trips_to_its_six_decimals(rows in proptest::collection::vec((any::<u32>(), 2.0f64..6.0, -5e-3f64..5e-3), 0..30)) {
            let rows: Vec<RsuTruth> = rows.into_iter().map(|(r, g, o)| RsuTruth { rsu: RsuId::from(r), gamma: g, clock_offset_s: o }).collect();
            let mut out = Vec::new();
            write_rsu_truth(&mut out, &rows).unwrap();
            let back = read_rsu_truth(out.as_slice(), "rsu_truth.csv").unwrap();
            prop_assert_eq!(back.len(), rows.len());
            for (a, b) in rows.iter().zip(&back) {
                prop_assert_eq!(a.rsu, b.rsu);
                prop_assert!((a.gamma - b.gamma).abs() <= 5e-7 + 1e-12);
                prop_assert!((a.clock_offset_s - b.clock_offset_s).abs() <= 5e-10 + 1e-15);
            }
        }
    }

    #[test]
    fn truth_rows_name_their_line_and_columns_go_by_name() {
        let text = "timestamp,mac,y,x,extra\n0.0,02:00:00:00:00:01,1.0,2.0,z\n\n0.1,02:00:00:00:00:01,abc,2.0,z\n";
        let e = read_truth(text.as_bytes(), "truth.csv").unwrap_err();
        assert!(matches!(e, Error::Row { line: 4, .. }), "{e}");
        let t = read_truth("timestamp,mac,y,x\n0.0,02:00:00:00:00:01,1.0,2.0\n".as_bytes(), "truth.csv").unwrap();
        assert_eq!(t[0].position, Position::new(2.0, 1.0));
        let e = read_truth("timestamp,mac,x\n0.0,02:00:00:00:00:01,1.0\n".as_bytes(), "truth.csv");
        assert!(matches!(e, Err(Error::MissingColumn { column: "y", .. })));
        assert!(matches!(read_truth_path(Path::new("/nonexistent/truth.csv")), Err(Error::Io { .. })));
    }
}
