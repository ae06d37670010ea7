//! `track.csv`: one row per vehicle per instant, written by `cv2x-loca localize` and
//! read by `cv2x-loca evaluate`.
//!
//! The rows are [`cv2x_rss_model::TrackPoint`]s (an instant with a position) and
//! [`cv2x_rss_model::Skipped`] instants (a `no_position` row with empty fields). The
//! columns are
//! `mac,timestamp,x,y[,lat,lon],var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags`;
//! `lat`,`lon` are there when the RSU table is geodetic. Times, positions and coarse
//! fixes have 3 decimals, covariances 4, degrees 8. A track written with
//! [`TrackWriter::with_integrity`] (`localize --integrity`) ends every row with
//! `pl_m,integrity` ([`TrackIntegrity`]); the readers ignore those columns.
//!
//! Readers: [`read_track`] gives the whole [`Localization`] back (skipped instants with
//! [`SkipReason::NotRecorded`]: the file does not say why); [`read_positions`] needs only
//! `mac`, `timestamp`, `x`, `y`, for tracks written by other tools.

use std::io::{self, Read, Write};
use std::path::Path;

use cv2x_rss_model::{
    CoarseStatus, Estimate, EstimateFlags, Localization, MethodId, Position, RsuId, SkipReason, Skipped, TrackPoint,
    VehicleId,
};
use nalgebra::Matrix2;

use crate::error::{Error, Result};
use crate::geo::LocalFrame;
use crate::rsu_table::{CoordinateKind, OutputPosition};
use crate::strict::{StrictCsv, StrictRow};

/// Writes track rows as they come: the caller gives them sorted by vehicle then time
/// (as a localization run produces them vehicle by vehicle), or uses [`write_track`].
#[derive(Debug)]
pub struct TrackWriter<W: Write> {
    out: W,
    kind: CoordinateKind,
    /// Whether the rows end with the integrity columns `pl_m,integrity`.
    integrity: bool,
}

/// What the integrity layer said of one track row: the cells `pl_m` and `integrity` of
/// a track written by `cv2x-loca localize --integrity` ([`TrackWriter::with_integrity`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackIntegrity {
    /// The protection level (m) of the integrity layer's ML snapshot fix of the row's
    /// readings (not of the row's `x`, `y`: see `docs/formats.md`); `None` (an empty
    /// cell) where no level exists: fewer than 3 readings, a singular geometry, a row
    /// without a position.
    pub pl_m: Option<f64>,
    /// The per-fix test's decision; `None` (an empty cell) where no check ran.
    pub status: Option<IntegrityStatus>,
}

/// The `integrity` cell of a track row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegrityStatus {
    /// `ok`: no test alarmed.
    Ok,
    /// `alarm`: a test alarmed and no single exclusion repaired it (always so at 3
    /// readings): do not trust the fix.
    Alarm,
    /// `excluded:<rsu>`: a test alarmed and the fix without this RSU passes; the level
    /// is the one after the exclusion.
    Excluded(RsuId),
}

impl std::fmt::Display for IntegrityStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IntegrityStatus::Ok => f.write_str("ok"),
            IntegrityStatus::Alarm => f.write_str("alarm"),
            IntegrityStatus::Excluded(r) => write!(f, "excluded:{r}"),
        }
    }
}

impl<W: Write> TrackWriter<W> {
    /// A writer that has written the header to `out`; `kind` is the RSU table's
    /// ([`crate::RsuTable::coordinate_kind`]): a geodetic table adds `lat`,`lon`.
    /// Wrap files in a [`std::io::BufWriter`].
    ///
    /// # Errors
    /// Any I/O error of `out`.
    pub fn new(out: W, kind: CoordinateKind) -> io::Result<Self> {
        Self::open(out, kind, false)
    }

    /// [`TrackWriter::new`] with the integrity columns `pl_m,integrity` after `flags`
    /// ([`TrackWriter::write_checked_point`]; rows written without cells get empty ones).
    ///
    /// # Errors
    /// Any I/O error of `out`.
    pub fn with_integrity(out: W, kind: CoordinateKind) -> io::Result<Self> {
        Self::open(out, kind, true)
    }

    fn open(mut out: W, kind: CoordinateKind, integrity: bool) -> io::Result<Self> {
        let geo = if is_geodetic(kind) { ",lat,lon" } else { "" };
        let checked = if integrity { ",pl_m,integrity" } else { "" };
        writeln!(out, "mac,timestamp,x,y{geo},var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags{checked}")?;
        Ok(TrackWriter { out, kind, integrity })
    }

    /// Writes the row of an instant with a position (empty integrity cells, if the
    /// writer has the columns).
    ///
    /// # Errors
    /// Any I/O error of the underlying writer.
    pub fn write_point(&mut self, p: &TrackPoint) -> io::Result<()> {
        self.point_fields(p)?;
        self.end_row(&TrackIntegrity::default())
    }

    /// Writes the row of an instant with a position and its integrity cells (`pl_m`
    /// with 3 decimals). A writer made by [`TrackWriter::new`] has no such columns and
    /// leaves the cells out.
    ///
    /// # Errors
    /// Any I/O error of the underlying writer.
    pub fn write_checked_point(&mut self, p: &TrackPoint, cells: &TrackIntegrity) -> io::Result<()> {
        self.point_fields(p)?;
        self.end_row(cells)
    }

    /// Ends a row: the integrity cells if the writer has the columns, and the newline.
    fn end_row(&mut self, cells: &TrackIntegrity) -> io::Result<()> {
        if self.integrity {
            let pl = cells.pl_m.map(|v| format!("{v:.3}")).unwrap_or_default();
            let status = cells.status.map(|s| s.to_string()).unwrap_or_default();
            write!(self.out, ",{pl},{status}")?;
        }
        writeln!(self.out)
    }

    /// The fields of a row with a position, without the newline.
    fn point_fields(&mut self, p: &TrackPoint) -> io::Result<()> {
        let e = &p.estimate;
        let geo = match (is_geodetic(self.kind), self.kind.to_output(&e.position)) {
            (false, _) => String::new(),
            (true, Some(OutputPosition::Geodetic { lat, lon })) => format!(",{lat:.8},{lon:.8}"),
            (true, _) => ",,".to_owned(),
        };
        let opt = |v: Option<f64>, decimals: usize| v.map(|v| format!("{v:.decimals$}")).unwrap_or_default();
        let cov = e.covariance;
        let rsus = p.rsus.iter().map(ToString::to_string).collect::<Vec<_>>().join(";");
        write!(
            self.out,
            "{},{:.3},{:.3},{:.3}{geo},{},{},{},{},{},{},{},{},{}",
            p.vehicle,
            e.time_s,
            e.position.x,
            e.position.y,
            opt(cov.map(|c| c[(0, 0)]), 4),
            opt(cov.map(|c| c[(0, 1)]), 4),
            opt(cov.map(|c| c[(1, 1)]), 4),
            opt(p.coarse.map(|c| c.x), 3),
            opt(p.coarse.map(|c| c.y), 3),
            e.method,
            p.coarse_status.name(),
            rsus,
            e.flags.names()
        )
    }

    /// Writes the `no_position` row of an instant without a position.
    ///
    /// # Errors
    /// Any I/O error of the underlying writer.
    pub fn write_skipped(&mut self, s: &Skipped) -> io::Result<()> {
        let geo = if is_geodetic(self.kind) { ",," } else { "" };
        write!(self.out, "{},{:.3},,{geo},,,,,,,none,,no_position", s.vehicle, s.time_s)?;
        self.end_row(&TrackIntegrity::default())
    }

    /// Flushes and returns the underlying writer.
    ///
    /// # Errors
    /// The flush's I/O error.
    pub fn into_inner(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

fn is_geodetic(kind: CoordinateKind) -> bool {
    matches!(kind, CoordinateKind::Geodetic(_))
}

/// Writes a whole [`Localization`]: the header, then its points and skipped instants
/// merged in (vehicle, time) order (a point before a skipped instant of the same time).
///
/// # Errors
/// Any I/O error of `out`.
pub fn write_track<W: Write>(out: W, kind: CoordinateKind, track: &Localization) -> io::Result<W> {
    enum Row<'a> {
        Point(&'a TrackPoint),
        Skipped(&'a Skipped),
    }
    let mut rows: Vec<(VehicleId, f64, Row<'_>)> = Vec::with_capacity(track.instants());
    rows.extend(track.points.iter().map(|p| (p.vehicle, p.estimate.time_s, Row::Point(p))));
    rows.extend(track.skipped.iter().map(|s| (s.vehicle, s.time_s, Row::Skipped(s))));
    // A stable sort: equal keys keep points first, as they were appended.
    rows.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut w = TrackWriter::new(out, kind)?;
    for (_, _, row) in rows {
        match row {
            Row::Point(p) => w.write_point(p)?,
            Row::Skipped(s) => w.write_skipped(s)?,
        }
    }
    w.into_inner()
}

const MAC: usize = 0;
const TIME: usize = 1;
const X: usize = 2;
const Y: usize = 3;
const VAR_X: usize = 4;
const COV_XY: usize = 5;
const VAR_Y: usize = 6;
const COARSE_X: usize = 7;
const COARSE_Y: usize = 8;
const METHOD: usize = 9;
const STATUS: usize = 10;
const RSUS: usize = 11;
const FLAGS: usize = 12;
const COLUMNS: [&str; 13] = [
    "mac",
    "timestamp",
    "x",
    "y",
    "var_x",
    "cov_xy",
    "var_y",
    "coarse_x",
    "coarse_y",
    "method",
    "status",
    "rsus",
    "flags",
];

/// Whether the row records an instant without a position (`x` and `y` both empty).
fn without_position(row: &StrictRow<'_>) -> bool {
    row.is_empty(X) && row.is_empty(Y)
}

/// Reads a whole `track.csv` back into a [`Localization`], in file order. Rows without
/// a position become [`Skipped`] with [`SkipReason::NotRecorded`]; `lat`,`lon` are
/// ignored (`x`,`y` hold the same positions in metres).
///
/// # Errors
/// [`Error::Io`], [`Error::MissingHeader`], [`Error::MissingColumn`] (all columns but
/// `lat`,`lon` are needed), or [`Error::Row`] for a row that does not parse: an unknown
/// method, status or flag, a covariance or coarse fix given in part.
pub fn read_track(reader: impl Read, path: &str) -> Result<Localization> {
    let all: Vec<usize> = (0..COLUMNS.len()).collect();
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &all, false)?;
    let mut out = Localization::default();
    while let Some(row) = csv.next_row()? {
        let (vehicle, time_s) = (row.vehicle(MAC)?, row.time(TIME)?);
        if without_position(&row) {
            out.skipped.push(Skipped { vehicle, time_s, reason: SkipReason::NotRecorded, detail: String::new() });
        } else {
            out.points.push(read_point(&row, vehicle, time_s)?);
        }
    }
    Ok(out)
}

/// One row with a position.
fn read_point(row: &StrictRow<'_>, vehicle: VehicleId, time_s: f64) -> Result<TrackPoint> {
    let position = Position::new(row.number(X)?, row.number(Y)?);
    let method_name = row.text(METHOD)?;
    let method = MethodId::from_name(method_name).map_err(|e| row.err(format!("`method`: {e}")))?;
    let covariance = match (row.optional_number(VAR_X)?, row.optional_number(COV_XY)?, row.optional_number(VAR_Y)?) {
        (Some(a), Some(b), Some(c)) => Some(Matrix2::new(a, b, b, c)),
        (None, None, None) => None,
        _ => return Err(row.err("`var_x`, `cov_xy`, `var_y`: give all three or none")),
    };
    let coarse = match (row.optional_number(COARSE_X)?, row.optional_number(COARSE_Y)?) {
        (Some(x), Some(y)) => Some(Position::new(x, y)),
        (None, None) => None,
        _ => return Err(row.err("`coarse_x`, `coarse_y`: give both or neither")),
    };
    let status = row.text(STATUS)?;
    let coarse_status = CoarseStatus::from_name(status)
        .ok_or_else(|| row.err(format!("`status` = `{status}`: expected solved, almost_solved, failed or none")))?;
    let rsus = row.text(RSUS)?;
    let rsus = if rsus.is_empty() {
        Vec::new()
    } else {
        rsus.split(';')
            .map(|r| r.parse::<RsuId>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|_| row.err(format!("`rsus` = `{rsus}`: expected `;`-separated RSU ids")))?
    };
    let flags = parse_flags(row.text(FLAGS)?).map_err(|f| row.err(format!("`flags`: unknown flag `{f}`")))?;
    let estimate = Estimate { time_s, position, covariance, method, flags };
    Ok(TrackPoint { vehicle, estimate, coarse, coarse_status, rsus })
}

/// The flags written by [`EstimateFlags::names`], or the first unknown name.
fn parse_flags(text: &str) -> std::result::Result<EstimateFlags, String> {
    let mut flags = EstimateFlags::empty();
    for name in text.split('|').map(str::trim).filter(|n| !n.is_empty()) {
        flags |= EstimateFlags::from_name(&name.to_ascii_uppercase()).ok_or_else(|| name.to_owned())?;
    }
    Ok(flags)
}

/// The positions of a track, for evaluation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackPositions {
    /// (vehicle, instant (s), position (m)) of every row with a position, in file order.
    pub points: Vec<(VehicleId, f64, Position)>,
    /// The number of rows whose `x` and `y` are both empty (no position at that
    /// instant).
    pub without_position: usize,
    /// Rows with a position whose `flags` name `implausible`
    /// ([`EstimateFlags::IMPLAUSIBLE`]): kept apart from `points`, so that an
    /// evaluation reports them instead of mixing them into its metrics.
    pub implausible: Vec<(VehicleId, f64, Position)>,
}

/// Reads the positions of a track file: only `mac`, `timestamp`, `x`, `y` are needed,
/// so tracks of other tools can be evaluated. If the file has a `flags` column, rows
/// flagged `implausible` go to [`TrackPositions::implausible`] instead of `points`
/// (unknown flag names are an error, as in [`read_track`]); other columns are ignored.
///
/// # Errors
/// [`Error::Io`], [`Error::MissingHeader`], [`Error::MissingColumn`], or [`Error::Row`]
/// for a row that does not parse.
pub fn read_positions(reader: impl Read, path: &str) -> Result<TrackPositions> {
    read_positions_from(reader, path, PositionColumns::Metres)
}

/// Which columns of a track hold the positions [`read_positions_from`] reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionColumns {
    /// `x`,`y` in metres.
    Metres,
    /// `lat`,`lon` in degrees (as `localize` writes them beside `x`,`y` for a geodetic
    /// RSU table), projected into this frame: a track and a truth in degrees are
    /// compared in one frame, whatever frames they were made in.
    Degrees(LocalFrame),
}

/// [`read_positions`], with the positions taken from `columns`.
///
/// # Errors
/// As [`read_positions`]; with [`PositionColumns::Degrees`], [`Error::MissingColumn`]
/// names `lat` or `lon`, and a latitude outside ±90° or longitude outside ±180° is an
/// [`Error::Row`].
pub fn read_positions_from(reader: impl Read, path: &str, columns: PositionColumns) -> Result<TrackPositions> {
    const WANTED: [&str; 7] = ["mac", "timestamp", "x", "y", "lat", "lon", "flags"];
    let (a, b) = if columns == PositionColumns::Metres { (2, 3) } else { (4, 5) };
    let mut csv = StrictCsv::open(reader, path, &WANTED, &[0, 1, a, b], false)?;
    let mut out = TrackPositions::default();
    while let Some(row) = csv.next_row()? {
        let (vehicle, time_s) = (row.vehicle(0)?, row.time(1)?);
        if row.is_empty(a) && row.is_empty(b) {
            out.without_position += 1;
            continue;
        }
        let position = match columns {
            PositionColumns::Metres => Position::new(row.number(a)?, row.number(b)?),
            PositionColumns::Degrees(frame) => {
                let (lat, lon) = crate::truth::degrees(&row, a, b)?;
                frame.to_local(lat, lon)
            }
        };
        let flags = parse_flags(row.text(6)?).map_err(|f| row.err(format!("`flags`: unknown flag `{f}`")))?;
        if flags.contains(EstimateFlags::IMPLAUSIBLE) {
            out.implausible.push((vehicle, time_s, position));
        } else {
            out.points.push((vehicle, time_s, position));
        }
    }
    Ok(out)
}

/// [`read_positions`] of a file.
///
/// # Errors
/// As [`read_positions`].
pub fn read_positions_path(path: &Path) -> Result<TrackPositions> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_positions(file, &name)
}

/// [`read_track`] of a file.
///
/// # Errors
/// As [`read_track`].
pub fn read_track_path(path: &Path) -> Result<Localization> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_track(file, &name)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::decimal::{round_mm, round_ms, round_to};

    fn point(mac: u32, t: f64, x: f64, y: f64) -> TrackPoint {
        let mut e = Estimate::fix(t, Position::new(x, y), MethodId::Cv2xLoca);
        e.covariance = Some(Matrix2::new(0.25, -0.0125, -0.0125, 1.5));
        e.flags = EstimateFlags::PREDICT_ONLY | EstimateFlags::GATED;
        TrackPoint {
            vehicle: VehicleId::simulated(mac),
            estimate: e,
            coarse: Some(Position::new(x + 1.0, y)),
            coarse_status: CoarseStatus::AlmostSolved,
            rsus: vec![RsuId::from(3), RsuId::from(17)],
        }
    }

    fn skipped(mac: u32, t: f64) -> Skipped {
        Skipped { vehicle: VehicleId::simulated(mac), time_s: t, reason: SkipReason::NotLocatable, detail: "x".into() }
    }

    #[test]
    fn integrity_columns_follow_flags_and_are_ignored_by_the_readers() {
        let mut w = TrackWriter::with_integrity(Vec::new(), CoordinateKind::Metric).unwrap();
        let cells = |pl, status| TrackIntegrity { pl_m: pl, status };
        w.write_checked_point(&point(1, 0.1, 1.0, 2.0), &cells(Some(12.3456), Some(IntegrityStatus::Ok))).unwrap();
        w.write_checked_point(&point(1, 0.2, 1.0, 2.0), &cells(Some(80.0), Some(IntegrityStatus::Alarm))).unwrap();
        let excluded = IntegrityStatus::Excluded(RsuId::from(17));
        w.write_checked_point(&point(1, 0.3, 1.0, 2.0), &cells(None, Some(excluded))).unwrap();
        w.write_point(&point(1, 0.4, 1.0, 2.0)).unwrap();
        w.write_skipped(&skipped(1, 0.5)).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "mac,timestamp,x,y,var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags,pl_m,integrity"
        );
        assert!(lines[1].ends_with("predict_only|gated,12.346,ok"), "{}", lines[1]);
        assert!(lines[2].ends_with(",80.000,alarm"), "{}", lines[2]);
        assert!(lines[3].ends_with("gated,,excluded:17"), "{}", lines[3]);
        assert!(lines[4].ends_with("gated,,"), "{}", lines[4]);
        assert_eq!(lines[5], "02:00:00:00:00:01,0.500,,,,,,,,,none,,no_position,,");
        // Every row has the header's width, and both readers take the file.
        assert!(lines.iter().all(|l| l.split(',').count() == 15), "{text}");
        let back = read_track(text.as_bytes(), "t.csv").unwrap();
        assert_eq!((back.points.len(), back.skipped.len()), (4, 1));
        assert_eq!(read_positions(text.as_bytes(), "t.csv").unwrap().points.len(), 4);
        // A plain writer leaves the cells out: the columns of before, byte for byte.
        let mut plain = TrackWriter::new(Vec::new(), CoordinateKind::Metric).unwrap();
        plain.write_checked_point(&point(1, 0.1, 1.0, 2.0), &cells(Some(1.0), Some(IntegrityStatus::Ok))).unwrap();
        let mut old = TrackWriter::new(Vec::new(), CoordinateKind::Metric).unwrap();
        old.write_point(&point(1, 0.1, 1.0, 2.0)).unwrap();
        assert_eq!(plain.into_inner().unwrap(), old.into_inner().unwrap());
    }

    #[test]
    fn rows_have_the_documented_bytes_in_vehicle_then_time_order() {
        let track = Localization {
            points: vec![point(2, 0.1, 1.0, 2.0), point(1, 0.2, 10.0, -1.5)],
            skipped: vec![skipped(1, 0.1)],
        };
        let text = String::from_utf8(write_track(Vec::new(), CoordinateKind::Metric, &track).unwrap()).unwrap();
        assert_eq!(
            text,
            "mac,timestamp,x,y,var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags\n\
             02:00:00:00:00:01,0.100,,,,,,,,,none,,no_position\n\
             02:00:00:00:00:01,0.200,10.000,-1.500,0.2500,-0.0125,1.5000,11.000,-1.500,CV2X-LOCA,almost_solved,3;17,predict_only|gated\n\
             02:00:00:00:00:02,0.100,1.000,2.000,0.2500,-0.0125,1.5000,2.000,2.000,CV2X-LOCA,almost_solved,3;17,predict_only|gated\n"
        );
        let frame = LocalFrame { origin_lat_deg: 31.2, origin_lon_deg: 121.5 };
        let geo = String::from_utf8(write_track(Vec::new(), CoordinateKind::Geodetic(frame), &track).unwrap()).unwrap();
        let lines: Vec<&str> = geo.lines().collect();
        assert!(lines[0].starts_with("mac,timestamp,x,y,lat,lon,var_x"));
        assert_eq!(lines[1], "02:00:00:00:00:01,0.100,,,,,,,,,,,none,,no_position");
        assert!(lines[2].starts_with("02:00:00:00:00:01,0.200,10.000,-1.500,31.1999"), "{}", lines[2]);
        for l in &lines {
            assert_eq!(l.split(',').count(), 15, "{l}");
        }
        // Read back, a geodetic track gives the same localization as a metric one.
        assert_eq!(read_track(geo.as_bytes(), "t.csv").unwrap(), read_track(text.as_bytes(), "t.csv").unwrap());
    }

    #[test]
    fn evaluation_needs_only_four_columns() {
        let text = "mac,timestamp,x,y,method\n02:00:00:00:00:01,0.0,,,LLS\n02:00:00:00:00:01,0.1,1,2,LLS\n";
        let t = read_positions(text.as_bytes(), "t.csv").unwrap();
        assert_eq!((t.points.len(), t.without_position), (1, 1));
        assert!(matches!(
            read_positions("mac,timestamp,x,y\n02:00:00:00:00:0Z,0.0,1,2\n".as_bytes(), "t.csv"),
            Err(Error::Row { line: 2, .. })
        ));
        assert!(matches!(read_track(text.as_bytes(), "t.csv"), Err(Error::MissingColumn { column: "var_x", .. })));
    }

    #[test]
    fn bad_track_rows_name_their_line() {
        let header = "mac,timestamp,x,y,var_x,cov_xy,var_y,coarse_x,coarse_y,method,status,rsus,flags\n";
        for bad in [
            "02:00:00:00:00:01,0.1,1,2,,,,,,NoSuchMethod,none,,",
            "02:00:00:00:00:01,0.1,1,2,1,,,,,LLS,none,,",
            "02:00:00:00:00:01,0.1,1,2,,,,1,,LLS,none,,",
            "02:00:00:00:00:01,0.1,1,2,,,,,,LLS,maybe,,",
            "02:00:00:00:00:01,0.1,1,2,,,,,,LLS,none,1;r 2,",
            "02:00:00:00:00:01,0.1,1,2,,,,,,LLS,none,,shiny",
        ] {
            let text = format!("{header}\n{bad}\n");
            assert!(matches!(read_track(text.as_bytes(), "t.csv"), Err(Error::Row { line: 3, .. })), "{bad}");
        }
    }

    fn any_point() -> impl Strategy<Value = TrackPoint> {
        let method = proptest::sample::select(MethodId::ALL.to_vec());
        let status = proptest::sample::select(CoarseStatus::ALL.to_vec());
        (
            (any::<u32>(), -1e6f64..1e6, -1e5f64..1e5, -1e5f64..1e5, method, any::<u32>()),
            (
                proptest::option::of((0.0f64..100.0, -10.0f64..10.0, 0.0f64..100.0)),
                proptest::option::of((-1e5f64..1e5, -1e5f64..1e5)),
            ),
            (status, proptest::collection::vec(any::<u32>(), 0..5)),
        )
            .prop_map(|((mac, t, x, y, method, bits), (cov, coarse), (coarse_status, rsus))| {
                let r4 = |v: f64| round_to(v, 1e4);
                TrackPoint {
                    vehicle: VehicleId::simulated(mac),
                    estimate: Estimate {
                        time_s: round_ms(t),
                        position: Position::new(round_mm(x), round_mm(y)),
                        covariance: cov.map(|(a, b, c)| Matrix2::new(r4(a), r4(b), r4(b), r4(c))),
                        method,
                        flags: EstimateFlags::from_bits_truncate(bits),
                    },
                    coarse: coarse.map(|(x, y)| Position::new(round_mm(x), round_mm(y))),
                    coarse_status,
                    rsus: rsus.into_iter().map(RsuId::from).collect(),
                }
            })
    }

    proptest! {
        #[test]
        fn tracks_round_trip_at_their_written_precision(
            points in proptest::collection::vec(any_point(), 0..12),
            skips in proptest::collection::vec((any::<u32>(), -1e6f64..1e6), 0..6),
        ) {
            let mut track = Localization {
                points,
                skipped: skips.into_iter().map(|(m, t)| Skipped { vehicle: VehicleId::simulated(m), time_s: round_ms(t), reason: SkipReason::NotRecorded, detail: String::new() }).collect(),
            };
            let bytes = write_track(Vec::new(), CoordinateKind::Metric, &track).unwrap();
            let back = read_track(bytes.as_slice(), "t.csv").unwrap();
            // The file is in (vehicle, time) order.
            track.points.sort_by(|a, b| a.vehicle.cmp(&b.vehicle).then(a.estimate.time_s.total_cmp(&b.estimate.time_s)));
            track.skipped.sort_by(|a, b| a.vehicle.cmp(&b.vehicle).then(a.time_s.total_cmp(&b.time_s)));
            prop_assert_eq!(back, track);
        }
    }
}
