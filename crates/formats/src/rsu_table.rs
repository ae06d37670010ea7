//! The RSU table (`rsus.csv`): ids, positions and the optional per-RSU path-loss
//! parameters a user may know.
//!
//! Positions are given either as `x`, `y` in metres or as `lat`, `lon` in WGS-84
//! degrees. Degrees are converted to a local east-north frame ([`LocalFrame`]) centred
//! on the RSUs' mean position; the table remembers which kind it was given
//! ([`CoordinateKind`]) so that results can be written back in the same kind
//! ([`RsuTable::to_output`]).
//!
//! Unlike a log, the table is configuration: a bad row is an [`Error::Row`] that
//! names the line, not a counted rejection.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use cv2x_rss_model::error::readable;
use cv2x_rss_model::{Deployment, LogDistance, Position, Rsu, RsuId};

use std::io::{self, Write};

use crate::error::{Error, Result};
use crate::fields::Columns;
use crate::geo::LocalFrame;
use crate::strict::{StrictCsv, StrictRow};

/// The kind of coordinates an RSU table was written in.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoordinateKind {
    /// `x`, `y` in metres: positions are used as given.
    Metric,
    /// `lat`, `lon` in degrees, converted to metres in this frame.
    Geodetic(LocalFrame),
}

impl CoordinateKind {
    /// Writes a position (metres, the table's frame) in this kind of coordinates:
    /// unchanged for a metric table, degrees for a geodetic one. `None` if a geodetic
    /// conversion is impossible (non-finite or absurdly far position).
    pub fn to_output(&self, p: &Position) -> Option<OutputPosition> {
        match self {
            CoordinateKind::Metric => Some(OutputPosition::Metric { x: p.x, y: p.y }),
            CoordinateKind::Geodetic(frame) => {
                frame.to_geodetic(p).map(|(lat, lon)| OutputPosition::Geodetic { lat, lon })
            }
        }
    }
}

/// A position written in the table's own kind of coordinates.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputPosition {
    /// Metres, local frame.
    Metric {
        /// x (m).
        x: f64,
        /// y (m).
        y: f64,
    },
    /// WGS-84 degrees.
    Geodetic {
        /// Latitude (degrees).
        lat: f64,
        /// Longitude (degrees).
        lon: f64,
    },
}

/// One row of the RSU table.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RsuEntry {
    /// The RSU and its position in metres (converted if the table is geodetic).
    pub rsu: Rsu,
    /// The known received power at d0 = 1 m (dBm), if the table gives one.
    pub p0_dbm: Option<f64>,
    /// The known path-loss exponent γ, if the table gives one.
    pub gamma: Option<f64>,
    /// The RSU's receive offset G (dB), if the table gives one: how much stronger than
    /// nominal its radio reports what it receives (receivers of one model differ by
    /// several dB; uncalibrated ones by tens). The matcher subtracts it from every RSSI
    /// the RSU measures — its RSU-log rows and the beacons it receives — so the methods
    /// see the nominal receiver (`docs/formats.md`). C-RSU can fit it from the beacons.
    pub rx_offset_db: Option<f64>,
    /// The 1-based line of the row.
    pub line: u64,
}

/// The RSUs of a deployment, read from `rsus.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RsuTable {
    entries: BTreeMap<RsuId, RsuEntry>,
    kind: CoordinateKind,
    path: String,
    /// Header columns the reader does not use, in header order (reported, as for logs).
    ignored: Vec<String>,
}

const ID: usize = 0;
const X: usize = 1;
const Y: usize = 2;
const LAT: usize = 3;
const LON: usize = 4;
const P0: usize = 5;
const GAMMA: usize = 6;
const RX_OFFSET: usize = 7;
const COLUMNS: [&str; 8] = ["rsu", "x", "y", "lat", "lon", "p0_dbm", "gamma", "rx_offset_db"];

impl RsuTable {
    /// The largest receive offset accepted (dB): well beyond the 27 dB spread of the
    /// POWDER receivers, far below a unit mix-up (mW for dBm).
    pub const MAX_RX_OFFSET_DB: f64 = 60.0;

    /// The receive offset of RSU `id` (dB; 0 when the table gives none).
    pub fn rx_offset_db(&self, id: RsuId) -> f64 {
        self.entries.get(&id).and_then(|e| e.rx_offset_db).unwrap_or(0.0)
    }

    /// Reads the table from a file.
    ///
    /// # Errors
    /// As [`RsuTable::from_reader`], and [`Error::Io`] if the file cannot be opened.
    pub fn from_path(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
        Self::from_reader(file, &name)
    }

    /// Reads the table from CSV text; `path` names it in messages.
    ///
    /// # Errors
    /// [`Error::MissingHeader`], [`Error::MissingColumn`] (`rsu`),
    /// [`Error::Coordinates`] (not exactly one of the pairs `x`,`y` / `lat`,`lon`),
    /// [`Error::Row`] for a row with a wrong field count, a bad id, a non-finite
    /// coordinate, a latitude outside ±90° or a longitude outside ±180°, a non-finite
    /// `p0_dbm`, a `gamma` that is not positive, or an id that appears twice;
    /// [`Error::EmptyRsuTable`] if there is no row.
    pub fn from_reader(reader: impl Read, path: &str) -> Result<Self> {
        let mut csv = StrictCsv::open(reader, path, &COLUMNS, &[ID], true)?;
        let geodetic = is_geodetic(csv.columns(), path)?;
        let ignored = csv.columns().ignored.clone();
        let mut rows: Vec<RawRow> = Vec::new();
        while let Some(row) = csv.next_row()? {
            rows.push(RawRow::read(&row, geodetic)?);
        }
        let mut table = Self::from_raw_rows(rows, geodetic, path)?;
        table.ignored = ignored;
        Ok(table)
    }

    /// The table of rows read: converts geodetic coordinates in the frame centred on
    /// them, and rejects an id listed twice.
    fn from_raw_rows(rows: Vec<RawRow>, geodetic: bool, path: &str) -> Result<Self> {
        if rows.is_empty() {
            return Err(Error::EmptyRsuTable { path: path.to_owned() });
        }
        let kind = if geodetic {
            let pts: Vec<(f64, f64)> = rows.iter().map(|r| (r.a, r.b)).collect();
            match LocalFrame::centred_on(&pts) {
                Some(frame) => CoordinateKind::Geodetic(frame),
                None => return Err(Error::EmptyRsuTable { path: path.to_owned() }),
            }
        } else {
            CoordinateKind::Metric
        };
        let mut entries = BTreeMap::new();
        for RawRow { id, a, b, p0_dbm, gamma, rx_offset_db, line } in rows {
            let position = match kind {
                CoordinateKind::Metric => Position::new(a, b),
                CoordinateKind::Geodetic(frame) => frame.to_local(a, b),
            };
            let entry = RsuEntry { rsu: Rsu { id, position }, p0_dbm, gamma, rx_offset_db, line };
            if let Some(first) = entries.insert(id, entry) {
                return Err(Error::row(path, line, format!("RSU {id} is already listed on line {}", first.line)));
            }
        }
        Ok(RsuTable { entries, kind, path: path.to_owned(), ignored: Vec::new() })
    }

    /// A table of RSUs given in metres (no per-RSU parameters), e.g. from a simulator.
    ///
    /// # Errors
    /// [`Error::EmptyRsuTable`] for no RSU; [`Error::Row`] (line 0) for a repeated
    /// id or a non-finite coordinate.
    pub fn from_rsus(rsus: impl IntoIterator<Item = Rsu>) -> Result<Self> {
        let path = "<in-memory RSU table>";
        let mut entries = BTreeMap::new();
        for rsu in rsus {
            let bad = |message: String| Error::row(path, 0, message);
            if !(rsu.position.x.is_finite() && rsu.position.y.is_finite()) {
                return Err(bad(format!("RSU {} has a non-finite position", rsu.id)));
            }
            if entries
                .insert(rsu.id, RsuEntry { rsu, p0_dbm: None, gamma: None, rx_offset_db: None, line: 0 })
                .is_some()
            {
                return Err(bad(format!("RSU {} is listed twice", rsu.id)));
            }
        }
        if entries.is_empty() {
            return Err(Error::EmptyRsuTable { path: path.to_owned() });
        }
        Ok(RsuTable { entries, kind: CoordinateKind::Metric, path: path.to_owned(), ignored: Vec::new() })
    }

    /// The RSUs, sorted by id, positions in metres.
    pub fn rsus(&self) -> impl ExactSizeIterator<Item = Rsu> + '_ {
        self.entries.values().map(|e| e.rsu)
    }

    /// The rows, sorted by id.
    pub fn entries(&self) -> impl ExactSizeIterator<Item = &RsuEntry> + '_ {
        self.entries.values()
    }

    /// The row of RSU `id`.
    pub fn get(&self, id: RsuId) -> Option<&RsuEntry> {
        self.entries.get(&id)
    }

    /// The number of RSUs.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the table is empty (never true for a table that was read successfully).
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The kind of coordinates the table was given in.
    pub fn coordinate_kind(&self) -> CoordinateKind {
        self.kind
    }

    /// The file the table was read from, as named by the caller.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Writes a position (metres, the table's frame) in the table's own kind of
    /// coordinates: unchanged for a metric table, degrees for a geodetic one. `None` if
    /// a geodetic conversion is impossible (non-finite or absurdly far position).
    pub fn to_output(&self, p: &Position) -> Option<OutputPosition> {
        self.kind.to_output(p)
    }

    /// A [`Deployment`] of these RSUs: every link uses `nominal`, except that an RSU with
    /// a known `p0_dbm` or `gamma` gets `nominal` with those values replaced.
    ///
    /// # Errors
    /// [`Error::Model`] if a combined model is invalid.
    pub fn deployment(&self, nominal: LogDistance) -> Result<Deployment> {
        let mut d = Deployment::new(self.rsus(), nominal)?;
        for e in self.entries.values() {
            if e.p0_dbm.is_some() || e.gamma.is_some() {
                let m = LogDistance::new(
                    e.p0_dbm.unwrap_or(nominal.p0_dbm()),
                    e.gamma.unwrap_or(nominal.exponent()),
                    nominal.d0_m(),
                    nominal.sigma_db(),
                )?;
                d.set_path_loss(e.rsu.id, m)?;
            }
        }
        Ok(d)
    }

    /// Header columns the reader does not use (`name`, `height`, …), in header order:
    /// reported by the tools, never silently dropped.
    pub fn ignored_columns(&self) -> &[String] {
        &self.ignored
    }

    /// Sets RSU `id`'s `rx_offset_db` column (e.g. to the receive offset `calibrate`
    /// fitted). Returns `false` if the table has no RSU `id`.
    pub fn set_rx_offset(&mut self, id: RsuId, rx_offset_db: Option<f64>) -> bool {
        match self.entries.get_mut(&id) {
            Some(e) => {
                e.rx_offset_db = rx_offset_db;
                true
            }
            None => false,
        }
    }

    /// Sets RSU `id`'s `p0_dbm` and `gamma` columns (e.g. to the values `calibrate`
    /// fitted), so that [`RsuTable::write`] writes a table `localize` reads with those
    /// models. Returns `false` if the table has no RSU `id`.
    pub fn set_model(&mut self, id: RsuId, p0_dbm: Option<f64>, gamma: Option<f64>) -> bool {
        match self.entries.get_mut(&id) {
            Some(e) => {
                e.p0_dbm = p0_dbm;
                e.gamma = gamma;
                true
            }
            None => false,
        }
    }

    /// Writes the table in its own kind of coordinates — `rsu,x,y` (metres) or
    /// `rsu,lat,lon` (degrees, converted back from the local frame) — then `p0_dbm`,
    /// `gamma` and `rx_offset_db` columns if any row has them (empty where a row has none), one row per RSU
    /// in id order. Numbers are written in the shortest form that reads back to the same
    /// value, so a metric table reads back equal.
    ///
    /// # Errors
    /// Any I/O error of `w`; [`io::ErrorKind::InvalidData`] if a position cannot be
    /// converted back to degrees.
    pub fn write<W: Write>(&self, mut w: W) -> io::Result<()> {
        let with_p0 = self.entries.values().any(|e| e.p0_dbm.is_some());
        let with_gamma = self.entries.values().any(|e| e.gamma.is_some());
        let with_rx = self.entries.values().any(|e| e.rx_offset_db.is_some());
        let (a, b) = match self.kind {
            CoordinateKind::Metric => ("x", "y"),
            CoordinateKind::Geodetic(_) => ("lat", "lon"),
        };
        write!(w, "rsu,{a},{b}")?;
        if with_p0 {
            write!(w, ",p0_dbm")?;
        }
        if with_gamma {
            write!(w, ",gamma")?;
        }
        if with_rx {
            write!(w, ",rx_offset_db")?;
        }
        writeln!(w)?;
        let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        for e in self.entries.values() {
            let (a, b) = match self.to_output(&e.rsu.position) {
                Some(OutputPosition::Metric { x, y }) => (x, y),
                Some(OutputPosition::Geodetic { lat, lon }) => (lat, lon),
                None => {
                    let why = format!("RSU {} has no geodetic position", e.rsu.id);
                    return Err(io::Error::new(io::ErrorKind::InvalidData, why));
                }
            };
            write!(w, "{},{a},{b}", e.rsu.id)?;
            if with_p0 {
                write!(w, ",{}", opt(e.p0_dbm))?;
            }
            if with_gamma {
                write!(w, ",{}", opt(e.gamma))?;
            }
            if with_rx {
                write!(w, ",{}", opt(e.rx_offset_db))?;
            }
            writeln!(w)?;
        }
        Ok(())
    }

    /// The ids, sorted (the matcher's fast membership test).
    pub fn sorted_ids(&self) -> Vec<RsuId> {
        self.entries.keys().copied().collect()
    }
}

/// A row as read, before the coordinates are converted.
struct RawRow {
    id: RsuId,
    /// `x` or `lat`.
    a: f64,
    /// `y` or `lon`.
    b: f64,
    p0_dbm: Option<f64>,
    gamma: Option<f64>,
    rx_offset_db: Option<f64>,
    line: u64,
}

impl RawRow {
    /// Reads and checks one row: the id, the coordinates (degrees in range for a
    /// geodetic table), the optional parameters (γ positive).
    fn read(row: &StrictRow<'_>, geodetic: bool) -> Result<Self> {
        let id = row.rsu(ID)?;
        let (ca, cb) = if geodetic { (LAT, LON) } else { (X, Y) };
        let (a, b) = (row.number(ca)?, row.number(cb)?);
        if geodetic && !(-90.0..=90.0).contains(&a) {
            return Err(row.err(format!("`lat` = {a} is outside [-90, 90] degrees")));
        }
        if geodetic && !(-180.0..=180.0).contains(&b) {
            return Err(row.err(format!("`lon` = {b} is outside [-180, 180] degrees")));
        }
        let max = cv2x_rss_model::Deployment::MAX_COORDINATE_M;
        if !geodetic && (a.abs() > max || b.abs() > max) {
            let (name, v) = if a.abs() > max { ("x", a) } else { ("y", b) };
            return Err(row.err(format!(
                "`{name}` = {} m is beyond ±{} m (the accepted range)",
                readable(v),
                readable(max)
            )));
        }
        let p0_dbm = row.optional_number(P0)?;
        let gamma = row.optional_number(GAMMA)?;
        let (lo, hi) = LogDistance::P0_RANGE_DBM;
        if let Some(p) = p0_dbm
            && !(lo..=hi).contains(&p)
        {
            return Err(row.err(format!(
                "`p0_dbm` = {} dBm is outside the accepted range [{}, {}] dBm",
                readable(p),
                readable(lo),
                readable(hi)
            )));
        }
        if let Some(g) = gamma
            && !(g > 0.0 && g <= LogDistance::EXPONENT_MAX)
        {
            return Err(row.err(format!(
                "`gamma` = {} is outside the accepted range (0, {}]",
                readable(g),
                readable(LogDistance::EXPONENT_MAX)
            )));
        }
        let rx_offset_db = row.optional_number(RX_OFFSET)?;
        if let Some(g) = rx_offset_db
            && g.abs() > RsuTable::MAX_RX_OFFSET_DB
        {
            return Err(row.err(format!(
                "`rx_offset_db` = {} dB is beyond ±{} dB (the accepted range)",
                readable(g),
                readable(RsuTable::MAX_RX_OFFSET_DB)
            )));
        }
        Ok(RawRow { id, a, b, p0_dbm, gamma, rx_offset_db, line: row.line })
    }
}

/// Whether the header gives `lat`,`lon` (true) or `x`,`y` (false).
///
/// # Errors
/// [`Error::Coordinates`] unless exactly one complete pair is present.
fn is_geodetic(cols: &Columns, path: &str) -> Result<bool> {
    let has = |k: usize| cols.index[k].is_some();
    match (has(X) && has(Y), has(LAT) && has(LON), has(X) || has(Y), has(LAT) || has(LON)) {
        (true, false, _, false) => Ok(false),
        (false, true, false, _) => Ok(true),
        (true, true, _, _) => Err(coordinates(path, "it has both")),
        (false, false, false, false) => Err(coordinates(path, "it has neither")),
        _ => Err(coordinates(path, "a pair is incomplete or mixed")),
    }
}

fn coordinates(path: &str, found: &'static str) -> Error {
    Error::Coordinates { path: path.to_owned(), found }
}

/// Writes the simulator's RSU table `rsu,x,y,p0_dbm`: positions in metres with
/// 3 decimals, one P0 for every RSU with 2 (the paper treats P0 as known from a 1 m
/// reference measurement, §III-D). The simulator rounds positions to 1 mm first, so
/// the file reads back to the same values.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_rsus<W: Write>(mut w: W, rsus: &[Rsu], p0_dbm: f64) -> io::Result<()> {
    writeln!(w, "rsu,x,y,p0_dbm")?;
    for r in rsus {
        writeln!(w, "{},{:.3},{:.3},{:.2}", r.id, r.position.x, r.position.y, p0_dbm)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    fn read(s: &str) -> Result<RsuTable> {
        RsuTable::from_reader(s.as_bytes(), "rsus.csv")
    }

    #[test]
    fn extra_columns_are_reported_as_ignored() {
        let t = RsuTable::from_reader("rsu,name,x,y,height\n1,pole-a,0,0,6\n2,pole-b,60,0,6\n".as_bytes(), "t.csv")
            .unwrap();
        assert_eq!(t.ignored_columns(), ["name", "height"]);
        let plain = RsuTable::from_reader("rsu,x,y\n1,0,0\n".as_bytes(), "t.csv").unwrap();
        assert!(plain.ignored_columns().is_empty());
    }

    #[test]
    fn reads_metric_tables_in_any_column_order() {
        let t = read("y,rsu,x,note\n1.5,7,60,a\n-1.5,3,0,b\n").unwrap();
        assert_eq!(t.len(), 2);
        let ids: Vec<RsuId> = t.rsus().map(|r| r.id).collect();
        assert_eq!(ids, vec![RsuId::from(3), RsuId::from(7)], "sorted by id");
        assert_eq!(t.get(RsuId::from(7)).unwrap().rsu.position, Position::new(60.0, 1.5));
        assert_eq!(t.coordinate_kind(), CoordinateKind::Metric);
        assert_eq!(t.to_output(&Position::new(1.0, 2.0)), Some(OutputPosition::Metric { x: 1.0, y: 2.0 }));
    }

    #[test]
    fn optional_parameters_may_be_blank_and_build_the_deployment() {
        let t = read("rsu,x,y,p0_dbm,gamma\n1,0,0,-38,\n2,60,0,,3.5\n3,30,16,,\n").unwrap();
        assert_eq!(t.get(RsuId::from(1)).unwrap().p0_dbm, Some(-38.0));
        assert_eq!(t.get(RsuId::from(1)).unwrap().gamma, None);
        let nominal = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let d = t.deployment(nominal).unwrap();
        assert_abs_diff_eq!(d.path_loss(RsuId::from(1)).p0_dbm(), -38.0);
        assert_abs_diff_eq!(d.path_loss(RsuId::from(1)).exponent(), 3.0);
        assert_abs_diff_eq!(d.path_loss(RsuId::from(2)).exponent(), 3.5);
        assert_abs_diff_eq!(d.path_loss(RsuId::from(3)).p0_dbm(), -40.0);
    }

    #[test]
    fn geodetic_tables_are_centred_and_convert_back() {
        // Three RSUs around (31.2°, 121.5°): the frame is centred on their mean.
        let t = read("rsu,lat,lon\n1,31.2,121.499\n2,31.2,121.501\n3,31.201,121.5\n").unwrap();
        let CoordinateKind::Geodetic(frame) = t.coordinate_kind() else { panic!("expected geodetic") };
        assert_abs_diff_eq!(frame.origin_lat_deg, 31.200_333_333_333_33, epsilon = 1e-9);
        assert_abs_diff_eq!(frame.origin_lon_deg, 121.5, epsilon = 1e-9);
        // RSUs 1 and 2 are 0.002° of longitude apart: N cos φ Δλ ≈ 190.6 m.
        let p1 = t.get(RsuId::from(1)).unwrap().rsu.position;
        let p2 = t.get(RsuId::from(2)).unwrap().rsu.position;
        let s = 31.2f64.to_radians().sin();
        let n = crate::geo::WGS84_A / (1.0 - crate::geo::WGS84_E2 * s * s).sqrt();
        assert_abs_diff_eq!((p1 - p2).norm(), n * 31.2f64.to_radians().cos() * 0.002f64.to_radians(), epsilon = 0.01);
        let Some(OutputPosition::Geodetic { lat, lon }) = t.to_output(&p1) else { panic!("expected degrees") };
        assert_abs_diff_eq!(lat, 31.2, epsilon = 1e-9);
        assert_abs_diff_eq!(lon, 121.499, epsilon = 1e-9);
    }

    #[test]
    fn bad_tables_are_errors_naming_the_line() {
        let line = |s: &str| match read(s) {
            Err(Error::Row { line, .. }) => line,
            other => panic!("expected an RSU-table error, got {other:?}"),
        };
        assert_eq!(line("rsu,x,y\n1,0,0\n1,5,5\n"), 3, "repeated id");
        assert_eq!(line("rsu,x,y\n1,0,0\n\nr 1,5,5\n"), 4, "bad id (blank line skipped but counted)");
        assert_eq!(line("rsu,x,y\n1,0,NaN\n"), 2);
        assert_eq!(line("rsu,x,y\n1,0\n"), 2, "missing field");
        assert_eq!(line("rsu,lat,lon\n1,91,0\n"), 2);
        assert_eq!(line("rsu,lat,lon\n1,0,181\n"), 2);
        assert_eq!(line("rsu,x,y,gamma\n1,0,0,0\n"), 2);
        assert_eq!(line("rsu,x,y,p0_dbm\n1,0,0,inf\n"), 2);
    }

    fn write(t: &RsuTable) -> String {
        let mut out = Vec::new();
        t.write(&mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn the_simulator_table_has_three_and_two_decimals() {
        let rsus = [
            Rsu { id: RsuId::from(1), position: Position::new(0.0, 1.5) },
            Rsu { id: RsuId::from(20), position: Position::new(60.125, -2.0) },
        ];
        let mut out = Vec::new();
        write_rsus(&mut out, &rsus, -40.0).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, "rsu,x,y,p0_dbm\n1,0.000,1.500,-40.00\n20,60.125,-2.000,-40.00\n");
        let t = read(&text).unwrap();
        assert_eq!(t.rsus().collect::<Vec<_>>(), rsus.to_vec());
        assert_eq!(t.get(RsuId::from(20)).unwrap().p0_dbm, Some(-40.0));
    }

    #[test]
    fn geodetic_tables_write_back_in_degrees() {
        let t = read("rsu,lat,lon,gamma\n1,31.2,121.499,\n2,31.2,121.501,2.5\n3,31.201,121.5,\n").unwrap();
        let text = write(&t);
        assert!(text.starts_with("rsu,lat,lon,gamma\n"), "{text}");
        let back = read(&text).unwrap();
        for (a, b) in t.entries().zip(back.entries()) {
            assert_abs_diff_eq!((a.rsu.position - b.rsu.position).norm(), 0.0, epsilon = 1e-6);
            assert_eq!((a.rsu.id, a.gamma), (b.rsu.id, b.gamma));
        }
    }

    proptest::proptest! {
        #[test]
        fn metric_tables_round_trip(
            rows in proptest::collection::btree_map(
                0u32..10_000,
                (
                    -1e6f64..1e6,
                    -1e6f64..1e6,
                    proptest::option::of(-120.0f64..0.0),
                    proptest::option::of(1.0f64..6.0),
                    proptest::option::of(-60.0f64..60.0),
                ),
                1..20,
            )
        ) {
            let mut text = String::from("rsu,x,y,p0_dbm,gamma,rx_offset_db\n");
            for (id, (x, y, p0, g, rx)) in &rows {
                let o = |v: &Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
                text.push_str(&format!("{id},{x},{y},{},{},{}\n", o(p0), o(g), o(rx)));
            }
            let t = read(&text).unwrap();
            let back = read(&write(&t)).unwrap();
            let strip =
                |t: &RsuTable| t.entries().map(|e| (e.rsu, e.p0_dbm, e.gamma, e.rx_offset_db)).collect::<Vec<_>>();
            proptest::prop_assert_eq!(strip(&t), strip(&back));
            proptest::prop_assert_eq!(back.len(), rows.len());
        }
    }

    #[test]
    fn header_problems_are_typed_errors() {
        assert!(matches!(read(""), Err(Error::MissingHeader { .. })));
        assert!(matches!(read("x,y\n1,2\n"), Err(Error::MissingColumn { column: "rsu", .. })));
        assert!(matches!(read("rsu,x,y,lat,lon\n"), Err(Error::Coordinates { .. })));
        assert!(matches!(read("rsu,x,lon\n"), Err(Error::Coordinates { .. })));
        assert!(matches!(read("rsu,note\n"), Err(Error::Coordinates { .. })));
        assert!(matches!(read("rsu,x,y\n"), Err(Error::EmptyRsuTable { .. })));
    }
}
