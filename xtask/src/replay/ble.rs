//! The BLE flat (Kolakowski 2021, CC BY 4.0) in the project's formats.
//!
//! - Anchors (`anchors.csv`: `id,x,y,z`) become RSUs with the same integer id (`anchor
//!   k` → RSU `k`); positions in metres, `x`, `y` only (the project is 2-D; the anchors
//!   hang at 1.85–2.62 m, the tag at 1.3 m).
//! - The robot is one vehicle with the fixed MAC [`ROBOT_MAC`].
//! - `ts` (nanoseconds since the Unix epoch, written as a float such as
//!   `1.628008099976e+18`) becomes seconds; the log writer rounds to 1 ms.
//! - `rssi_k` is anchor k's reading; an empty field is a reading not heard.
//! - Calibration: `calibration/calibration_df.csv` (4104 robot positions, a recording
//!   separate from the test tracks), fitted on horizontal distances — the distance the
//!   methods compute — leaving out readings closer than [`MIN_CAL_DISTANCE_M`] (the
//!   log-distance model has no meaning under an anchor).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use cv2x_formats::{RsuTable, VehicleRecord};
use cv2x_loca::NominalPathLoss;
use cv2x_rss_model::{CalibrationPair, MacAddress, Position, Rsu, RsuId, TruthPoint, VehicleId};

use super::convert::{Converted, SimpleCsv, keep_strongest, optional_number, thin, write_dir};
use super::fit::{ModelFit, Sample, fit_common, fit_per_group};

/// The robot's MAC in the converted log.
pub const ROBOT_MAC: VehicleId = VehicleId::from_mac(MacAddress([0x02, 0x00, 0x00, 0x00, 0x0B, 0x01]));
/// Readings kept per instant: all six anchors (the flat is small; every anchor is
/// relevant).
pub const STRONGEST_N: usize = 6;
/// Calibration readings closer than this (horizontally) to their anchor are left out.
pub const MIN_CAL_DISTANCE_M: f64 = 0.3;
/// At most this many calibration pairs go to GRNN-UKF and CF-LS-UKF (every k-th).
pub const MAX_PAIRS: usize = 1000;

/// An anchor of `anchors.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// The dataset's id (= the RSU id).
    pub id: u32,
    /// Position (m).
    pub position: Position,
    /// Height (m), not used by the 2-D methods.
    pub z: f64,
}

/// One row of a recording: the time (s), the reference position if the file has one, and
/// the heard anchors' RSS.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Seconds since the Unix epoch.
    pub time_s: f64,
    /// The robot's reference position (LiDAR SLAM), if given.
    pub position: Option<Position>,
    /// `(anchor id, RSS dBm)` of the anchors heard.
    pub rssi: Vec<(u32, f64)>,
}

/// Nanoseconds since the Unix epoch (any float spelling) → seconds.
///
/// # Errors
/// A field that is not a finite number.
pub fn ns_to_s(field: &str) -> Result<f64> {
    let ns: f64 = field.trim().parse().with_context(|| format!("`{field}` is not a time in ns"))?;
    anyhow::ensure!(ns.is_finite(), "`{field}` is not finite");
    Ok(ns / 1e9)
}

/// Reads `anchors.csv`.
///
/// # Errors
/// Missing columns, unparsable numbers.
pub fn read_anchors(text: &str, path: &str) -> Result<Vec<Anchor>> {
    let c = SimpleCsv::parse(text, path)?;
    let (id, x, y, z) = (c.column("id", path)?, c.column("x", path)?, c.column("y", path)?, c.column("z", path)?);
    c.rows
        .iter()
        .map(|(line, f)| {
            let num = |k: usize| optional_number(&f[k], path, *line)?.with_context(|| format!("{path}:{line}: empty"));
            Ok(Anchor {
                id: f[id].parse().with_context(|| format!("{path}:{line}: bad anchor id `{}`", f[id]))?,
                position: Position::new(num(x)?, num(y)?),
                z: num(z)?,
            })
        })
        .collect()
}

/// Reads a recording (`ts`, optional `x`,`y`, `rssi_<id>` for each anchor of `anchors`).
///
/// # Errors
/// A missing `ts` or `rssi_<id>` column, unparsable fields.
pub fn read_recording(text: &str, path: &str, anchors: &[Anchor]) -> Result<Vec<Row>> {
    let c = SimpleCsv::parse(text, path)?;
    let ts = c.column("ts", path)?;
    let xy = match (c.column("x", path), c.column("y", path)) {
        (Ok(x), Ok(y)) => Some((x, y)),
        _ => None,
    };
    let cols: Vec<(u32, usize)> =
        anchors.iter().map(|a| Ok((a.id, c.column(&format!("rssi_{}", a.id), path)?))).collect::<Result<_>>()?;
    c.rows
        .iter()
        .map(|(line, f)| {
            let time_s = ns_to_s(&f[ts]).with_context(|| format!("{path}:{line}"))?;
            let position = match xy {
                Some((x, y)) => match (optional_number(&f[x], path, *line)?, optional_number(&f[y], path, *line)?) {
                    (Some(x), Some(y)) => Some(Position::new(x, y)),
                    _ => None,
                },
                None => None,
            };
            let mut rssi = Vec::new();
            for &(id, k) in &cols {
                if let Some(v) = optional_number(&f[k], path, *line)? {
                    rssi.push((id, v));
                }
            }
            Ok(Row { time_s, position, rssi })
        })
        .collect()
}

/// The calibration samples of `rows` (anchor index in `anchors` as the group).
pub fn calibration_samples(rows: &[Row], anchors: &[Anchor]) -> Vec<Sample> {
    let mut out = Vec::new();
    for r in rows {
        let Some(p) = r.position else { continue };
        for &(id, rssi_dbm) in &r.rssi {
            let Some(group) = anchors.iter().position(|a| a.id == id) else { continue };
            let d = (p - anchors[group].position).norm();
            if d >= MIN_CAL_DISTANCE_M {
                out.push(Sample { group, distance_m: d, rssi_dbm });
            }
        }
    }
    out
}

/// The BLE calibration: the common and the per-anchor fits.
#[derive(Debug, Clone)]
pub struct BleCalibration {
    /// The anchors.
    pub anchors: Vec<Anchor>,
    /// One `(P0, γ)` for every anchor.
    pub common: ModelFit,
    /// `(P0_i, γ_i)` per anchor, in `anchors` order.
    pub per_anchor: Vec<ModelFit>,
    /// The calibration recording's rows.
    pub rows: usize,
}

/// The converted BLE robot test, in two variants of the RSU table: `per-anchor`
/// (`(P0_i, γ_i)` per row) and `common` (one `(P0, γ)`).
#[derive(Debug, Clone)]
pub struct Ble {
    /// The fits.
    pub calibration: BleCalibration,
    /// The converted sets: `ble-robot-per-anchor`, `ble-robot-common`.
    pub sets: Vec<Converted>,
    /// The test track's rows and the instants with a reading.
    pub test_rows: usize,
}

/// Converts the flat: reads `data/real/ble-flat`, fits on the calibration recording,
/// writes the converted directories under `out`.
///
/// # Errors
/// Unreadable or malformed files, a fit that fails.
pub fn convert(data: &Path, out: &Path) -> Result<Ble> {
    let read = |p: &str| -> Result<(String, String)> {
        let path = data.join(p);
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        Ok((text, p.to_owned()))
    };
    let (t, p) = read("anchors.csv")?;
    let anchors = read_anchors(&t, &p)?;
    let (t, p) = read("calibration/calibration_df.csv")?;
    let cal_rows = read_recording(&t, &p, &anchors)?;
    let samples = calibration_samples(&cal_rows, &anchors);
    let common = fit_common(&samples).context("BLE common fit")?;
    let per_anchor = fit_per_group(&samples, anchors.len()).context("BLE per-anchor fit")?;
    let pairs: Vec<CalibrationPair> =
        samples.iter().map(|s| CalibrationPair { rssi_dbm: s.rssi_dbm, distance_m: s.distance_m }).collect();
    let pairs = thin(&pairs, MAX_PAIRS);

    let (t, p) = read("tests/test_robot_df.csv")?;
    let test = read_recording(&t, &p, &anchors)?;
    let mut log = Vec::new();
    let mut truth = Vec::new();
    for r in &test {
        let Some(position) = r.position else { continue };
        let time_s = cv2x_formats::decimal::round_ms(r.time_s);
        truth.push(TruthPoint { vehicle: ROBOT_MAC, time_s, position });
        for &(id, rssi) in &r.rssi {
            log.push(VehicleRecord {
                vehicle: ROBOT_MAC,
                time_s,
                rsu: RsuId::from(id),
                rssi_dbm: cv2x_formats::decimal::round_cdb(rssi),
            });
        }
    }
    let log = keep_strongest(log, STRONGEST_N);
    let ids: BTreeMap<String, RsuId> =
        anchors.iter().map(|a| (format!("anchor {}", a.id), RsuId::from(a.id))).collect();
    let mac_note = format!("vehicle: the robot's tag = {ROBOT_MAC}");

    let mut sets = Vec::new();
    for (variant, models) in [("per-anchor", per_anchor.clone()), ("common", vec![common; anchors.len()])] {
        let rows: String = std::iter::once("rsu,x,y,p0_dbm,gamma\n".to_owned())
            .chain(anchors.iter().zip(&models).map(|(a, m)| {
                format!("{},{},{},{},{}\n", a.id, a.position.x, a.position.y, m.p0_dbm.value, m.gamma.value)
            }))
            .collect();
        let table = RsuTable::from_reader(rows.as_bytes(), "rsus.csv")?;
        debug_assert_eq!(table.rsus().collect::<Vec<Rsu>>().len(), anchors.len());
        let name = format!("ble-robot-{variant}");
        let dir = out.join(&name);
        write_dir(&dir, &table, &log, &truth, &pairs, &ids, &mac_note)?;
        // σ: the residual spread of the fit the table comes from (pooled for per-anchor).
        let sigma_db = if variant == "common" { common.sigma_db } else { pooled_sigma(&models) };
        let nominal = NominalPathLoss { p0_dbm: None, gamma: None, sigma_db };
        sets.push(Converted { name, dir, nominal, truth: truth.clone(), calibration: pairs.clone() });
    }
    Ok(Ble {
        calibration: BleCalibration { anchors, common, per_anchor, rows: cal_rows.len() },
        sets,
        test_rows: test.len(),
    })
}

/// The residual σ pooled over per-group fits (weighted by their degrees of freedom).
fn pooled_sigma(fits: &[ModelFit]) -> f64 {
    let (ss, df) = fits.iter().fold((0.0, 0.0), |(ss, df), f| {
        #[allow(clippy::cast_precision_loss)]
        let d = (f.n - 2) as f64;
        (ss + f.sigma_db * f.sigma_db * d, df + d)
    });
    (ss / df).sqrt()
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    const ANCHORS: &str = "id,x,y,z\n1,5.48,2.41,2.08\n2,0.79,6.75,2.62\n";

    #[test]
    fn nanoseconds_become_seconds() {
        assert_abs_diff_eq!(ns_to_s("1.628008099976e+18").unwrap(), 1_628_008_099.976, epsilon = 1e-6);
        assert_abs_diff_eq!(ns_to_s("1500000000").unwrap(), 1.5, epsilon = 1e-12);
        assert!(ns_to_s("soon").is_err());
    }

    #[test]
    fn anchors_keep_their_ids_and_recordings_skip_unheard_anchors() {
        let anchors = read_anchors(ANCHORS, "anchors.csv").unwrap();
        assert_eq!(anchors.iter().map(|a| a.id).collect::<Vec<_>>(), vec![1, 2]);
        assert_abs_diff_eq!(anchors[1].z, 2.62);
        let rec = ",ts,x,y,rssi_1,rssi_2\n0,2.5e+18,1.0,2.0,-60.5,\n1,2.6e+18,1.5,2.0,,-70\n";
        let rows = read_recording(rec, "r.csv", &anchors).unwrap();
        assert_abs_diff_eq!(rows[0].time_s, 2.5e9, epsilon = 1e-3);
        assert_eq!(rows[0].rssi, vec![(1, -60.5)]);
        assert_eq!(rows[1].rssi, vec![(2, -70.0)]);
        assert_eq!(rows[1].position, Some(Position::new(1.5, 2.0)));
        // A recording without a column for an anchor is an error, not a silent gap.
        assert!(read_recording(",ts,rssi_1\n0,1,-60\n", "r.csv", &anchors).is_err());
    }

    #[test]
    fn calibration_samples_use_horizontal_distances_and_drop_readings_under_an_anchor() {
        let anchors = read_anchors(ANCHORS, "anchors.csv").unwrap();
        let rows = vec![
            Row { time_s: 0.0, position: Some(Position::new(5.48, 5.41)), rssi: vec![(1, -60.0), (2, -70.0)] },
            Row { time_s: 1.0, position: Some(Position::new(5.5, 2.4)), rssi: vec![(1, -40.0)] },
        ];
        let s = calibration_samples(&rows, &anchors);
        assert_eq!(s.len(), 2);
        assert_abs_diff_eq!(s[0].distance_m, 3.0, epsilon = 1e-12);
        assert_eq!(s[1].group, 1);
    }
}
