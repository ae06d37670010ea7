//! The road a vehicle drives on, as a centre-line polyline: a prior for the raw-RSS
//! tracker (its lateral corridor), given by the user as a file.
//!
//! Two formats, told apart by the first non-blank byte:
//! - **CSV** (`x,y` in metres in the RSU table's frame, or `lat,lon` in degrees), one
//!   vertex per row in driving-line order; extra columns are ignored, blank lines skipped.
//! - **GeoJSON** (RFC 7946, `{` first): a `LineString` geometry, a `Feature` whose
//!   geometry is one, or a `FeatureCollection` with exactly one such feature. GeoJSON
//!   positions are `[longitude, latitude]` in degrees (RFC 7946 §3.1.1); an altitude is
//!   ignored.
//!
//! Degrees need a frame to become metres: the RSU table's, when it is in `lat`,`lon`
//! ([`RoadLine::into_local`]). The road's width is not in either format (a centre line
//! has none); the caller gives it.

use std::io::Read;
use std::path::Path;

use cv2x_rss_model::Position;

use crate::error::{Error, Result};
use crate::geo::LocalFrame;
use crate::strict::StrictCsv;

/// A road's centre line as the file gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum RoadLine {
    /// Vertices in metres, in the RSU table's frame.
    Metric(Vec<Position>),
    /// Vertices as (latitude, longitude) in degrees.
    Geodetic(Vec<(f64, f64)>),
}

impl RoadLine {
    /// The vertices in metres: metric ones as they are, geodetic ones in `frame`.
    ///
    /// # Errors
    /// [`Error::FrameNeeded`] for geodetic vertices without a frame.
    pub fn into_local(self, frame: Option<&LocalFrame>, path: &str) -> Result<Vec<Position>> {
        match (self, frame) {
            (RoadLine::Metric(v), _) => Ok(v),
            (RoadLine::Geodetic(v), Some(f)) => Ok(v.iter().map(|&(lat, lon)| f.to_local(lat, lon)).collect()),
            (RoadLine::Geodetic(_), None) => Err(Error::FrameNeeded { path: path.to_owned() }),
        }
    }
}

/// Reads a road file (see the module docs).
///
/// # Errors
/// [`Error::Io`]; for CSV, [`Error::MissingHeader`], [`Error::MissingColumn`] (neither
/// `x`,`y` nor `lat`,`lon`), [`Error::Row`] for a vertex that does not parse or is out of
/// range; for GeoJSON, [`Error::Road`] saying what is not a single line string; for
/// both, [`Error::Road`] for fewer than two distinct vertices.
pub fn read_road(mut reader: impl Read, path: &str) -> Result<RoadLine> {
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    let line =
        if bytes.trim_ascii_start().first() == Some(&b'{') { geojson(&bytes, path)? } else { csv(&bytes, path)? };
    let distinct = match &line {
        RoadLine::Metric(v) => v.windows(2).filter(|w| w[0] != w[1]).count(),
        RoadLine::Geodetic(v) => v.windows(2).filter(|w| w[0] != w[1]).count(),
    };
    if distinct == 0 {
        return Err(Error::Road {
            path: path.to_owned(),
            message: "a road needs at least two distinct vertices".into(),
        });
    }
    Ok(line)
}

/// [`read_road`] of a file.
///
/// # Errors
/// As [`read_road`].
pub fn read_road_path(path: &Path) -> Result<RoadLine> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_road(file, &name)
}

fn csv(bytes: &[u8], path: &str) -> Result<RoadLine> {
    const COLUMNS: [&str; 4] = ["x", "y", "lat", "lon"];
    let mut csv = StrictCsv::open(bytes, path, &COLUMNS, &[], false)?;
    let has = |k: usize| csv.columns().index[k].is_some();
    let (metric, geodetic) = (has(0) && has(1), has(2) && has(3));
    if !metric && !geodetic {
        return Err(Error::MissingColumn { path: path.to_owned(), column: "x`,`y` or `lat`,`lon" });
    }
    let (mut m, mut g) = (Vec::new(), Vec::new());
    while let Some(row) = csv.next_row()? {
        if metric {
            m.push(Position::new(row.number(0)?, row.number(1)?));
        } else {
            g.push(crate::truth::degrees(&row, 2, 3)?);
        }
    }
    Ok(if metric { RoadLine::Metric(m) } else { RoadLine::Geodetic(g) })
}

fn geojson(bytes: &[u8], path: &str) -> Result<RoadLine> {
    let bad = |message: String| Error::Road { path: path.to_owned(), message };
    let value: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| bad(format!("not JSON: {e}")))?;
    let geometry = match value.get("type").and_then(serde_json::Value::as_str) {
        Some("LineString") => &value,
        Some("Feature") => value.get("geometry").ok_or_else(|| bad("a Feature without a geometry".into()))?,
        Some("FeatureCollection") => {
            let features = value
                .get("features")
                .and_then(serde_json::Value::as_array)
                .ok_or_else(|| bad("a FeatureCollection without a `features` array".into()))?;
            let lines: Vec<&serde_json::Value> = features
                .iter()
                .filter_map(|f| f.get("geometry"))
                .filter(|g| g.get("type").and_then(serde_json::Value::as_str) == Some("LineString"))
                .collect();
            match lines[..] {
                [one] => one,
                _ => {
                    return Err(bad(format!(
                        "the FeatureCollection has {} LineString features; give the one road",
                        lines.len()
                    )));
                }
            }
        }
        other => return Err(bad(format!("expected a LineString, a Feature or a FeatureCollection, found {other:?}"))),
    };
    if geometry.get("type").and_then(serde_json::Value::as_str) != Some("LineString") {
        return Err(bad("the geometry is not a LineString".into()));
    }
    let coords = geometry
        .get("coordinates")
        .and_then(serde_json::Value::as_array)
        .ok_or_else(|| bad("a LineString without a `coordinates` array".into()))?;
    let mut out = Vec::with_capacity(coords.len());
    for (k, c) in coords.iter().enumerate() {
        let pos = c.as_array().filter(|a| (2..=3).contains(&a.len()));
        let lon_lat = pos.and_then(|a| Some((a[0].as_f64()?, a[1].as_f64()?)));
        let Some((lon, lat)) = lon_lat else {
            return Err(bad(format!("coordinate {k} is not [longitude, latitude] (or with an altitude)")));
        };
        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
            return Err(bad(format!("coordinate {k} = [{lon}, {lat}] is outside [-180, 180] × [-90, 90] degrees")));
        }
        out.push((lat, lon));
    }
    Ok(RoadLine::Geodetic(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(s: &str) -> Result<RoadLine> {
        read_road(s.as_bytes(), "road")
    }

    #[test]
    fn csv_in_metres_or_degrees() {
        assert_eq!(
            read("x,y,note\n0,7\n\n500,7.5,bend\n").unwrap(),
            RoadLine::Metric(vec![Position::new(0.0, 7.0), Position::new(500.0, 7.5)])
        );
        assert_eq!(
            read("lat,lon\n40.76,-111.84\n40.77,-111.84\n").unwrap(),
            RoadLine::Geodetic(vec![(40.76, -111.84), (40.77, -111.84)])
        );
    }

    #[test]
    fn geojson_positions_are_longitude_first() {
        let line = r#"{"type":"LineString","coordinates":[[-111.84,40.76],[-111.83,40.77,1300.0]]}"#;
        let want = RoadLine::Geodetic(vec![(40.76, -111.84), (40.77, -111.83)]);
        assert_eq!(read(line).unwrap(), want);
        let feature = format!(r#"{{"type":"Feature","properties":{{}},"geometry":{line}}}"#);
        assert_eq!(read(&feature).unwrap(), want);
        let point = r#"{"type":"Feature","geometry":{"type":"Point","coordinates":[0,0]}}"#;
        let fc = format!(r#"  {{"type":"FeatureCollection","features":[{point},{feature}]}}"#);
        assert_eq!(read(&fc).unwrap(), want);
    }

    #[test]
    fn bad_roads_are_typed_errors() {
        let road_error = |s: &str| matches!(read(s), Err(Error::Road { .. }));
        assert!(road_error(r#"{"type":"Point","coordinates":[0,0]}"#));
        assert!(road_error(r#"{"type":"LineString","coordinates":[[0,91],[0,0]]}"#), "latitude out of range");
        assert!(road_error(r#"{"type":"LineString","coordinates":[[0],[0,0]]}"#));
        assert!(road_error(r#"{"type":"LineString""#), "truncated JSON");
        let two = r#"{"type":"Feature","geometry":{"type":"LineString","coordinates":[[0,0],[1,1]]}}"#;
        assert!(road_error(&format!(r#"{{"type":"FeatureCollection","features":[{two},{two}]}}"#)), "two roads");
        assert!(road_error("x,y\n1,2\n1,2\n"), "one distinct vertex");
        assert!(matches!(read("a,b\n1,2\n"), Err(Error::MissingColumn { .. })));
        assert!(matches!(read("x,y\n1,2\n1,NaN\n"), Err(Error::Row { line: 3, .. })));
    }

    #[test]
    fn degrees_need_a_frame() {
        let g = read("lat,lon\n40.76,-111.84\n40.77,-111.84\n").unwrap();
        assert!(matches!(g.clone().into_local(None, "road"), Err(Error::FrameNeeded { .. })));
        let frame = LocalFrame { origin_lat_deg: 40.76, origin_lon_deg: -111.84 };
        let v = g.into_local(Some(&frame), "road").unwrap();
        assert!(v[0].coords.norm() < 1e-6);
        // 0.01° of latitude is about 1.11 km north.
        assert!((v[1].y - 1110.0).abs() < 5.0 && v[1].x.abs() < 1e-6, "{:?}", v[1]);
    }
}
