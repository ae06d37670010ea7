//! What both converters share: the converted directory (the project's CSV formats,
//! written with the `cv2x-formats` writers), the name → id table, the selection of the
//! strongest readings, and a small reader of the datasets' own CSV files.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cv2x_formats::{RsuTable, VehicleRecord, write_calibration, write_truth, write_vehicle_log};
use cv2x_loca::NominalPathLoss;
use cv2x_rss_model::{CalibrationPair, RsuId, TruthPoint};

/// One converted test set, as files in the project's formats plus what the replay needs
/// to evaluate it.
#[derive(Debug, Clone)]
pub struct Converted {
    /// Short name (`ble-robot`, `powder-driving`): the directory and the table key.
    pub name: String,
    /// The directory holding `rsus.csv`, `vehicle_log.csv`, `truth.csv`,
    /// `calibration.csv` and `ids.csv`.
    pub dir: PathBuf,
    /// The nominal model the methods are given (σ from the fit; P0 and γ are in the table).
    pub nominal: NominalPathLoss,
    /// The test instants' true positions (metres, the table's frame).
    pub truth: Vec<TruthPoint>,
    /// Calibration pairs from the calibration split (GRNN-UKF, CF-LS-UKF).
    pub calibration: Vec<CalibrationPair>,
}

impl Converted {
    /// `rsus.csv`.
    pub fn rsus_path(&self) -> PathBuf {
        self.dir.join("rsus.csv")
    }

    /// `vehicle_log.csv`.
    pub fn log_path(&self) -> PathBuf {
        self.dir.join("vehicle_log.csv")
    }
}

/// Writes a converted directory: the RSU table (with `table.write`), the vehicle log, the
/// truth, the calibration pairs and `ids.csv` (`name,rsu`: the dataset's receiver or
/// anchor name → the project's RSU id, plus the vehicle's fixed MAC). Returns the table
/// as read back from the written file.
///
/// # Errors
/// I/O errors; a table that does not read back.
pub fn write_dir(
    dir: &Path,
    table: &RsuTable,
    log: &[VehicleRecord],
    truth: &[TruthPoint],
    calibration: &[CalibrationPair],
    ids: &BTreeMap<String, RsuId>,
    mac_note: &str,
) -> Result<RsuTable> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = |name: &str| -> Result<std::io::BufWriter<std::fs::File>> {
        let p = dir.join(name);
        Ok(std::io::BufWriter::new(std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?))
    };
    table.write(file("rsus.csv")?)?;
    write_vehicle_log(file("vehicle_log.csv")?, log)?;
    write_truth(file("truth.csv")?, truth)?;
    write_calibration(file("calibration.csv")?, calibration)?;
    std::fs::write(dir.join("ids.csv"), ids_text(ids, mac_note))?;
    Ok(RsuTable::from_path(&dir.join("rsus.csv"))?)
}

/// `ids.csv`: one `name,rsu` row per receiver in id order, then the vehicle's MAC as a
/// comment line.
pub fn ids_text(ids: &BTreeMap<String, RsuId>, mac_note: &str) -> String {
    let mut by_id: Vec<(&RsuId, &String)> = ids.iter().map(|(n, i)| (i, n)).collect();
    by_id.sort();
    let mut s = String::from("name,rsu\n");
    for (id, name) in by_id {
        let _ = writeln!(s, "{name},{id}");
    }
    let _ = writeln!(s, "# {mac_note}");
    s
}

/// Keeps, at every instant of `log` (rows of one vehicle sharing a timestamp), the `n`
/// strongest readings (ties: the lower RSU id first). The result is sorted by (time, RSU).
pub fn keep_strongest(log: Vec<VehicleRecord>, n: usize) -> Vec<VehicleRecord> {
    let mut by_time: BTreeMap<(i64, cv2x_rss_model::VehicleId), Vec<VehicleRecord>> = BTreeMap::new();
    for r in log {
        // Instants are compared on the millisecond grid the log is written on.
        #[allow(clippy::cast_possible_truncation)]
        let key = ((r.time_s * 1000.0).round() as i64, r.vehicle);
        by_time.entry(key).or_default().push(r);
    }
    let mut out = Vec::new();
    for (_, mut rows) in by_time {
        rows.sort_by(|a, b| b.rssi_dbm.total_cmp(&a.rssi_dbm).then(a.rsu.cmp(&b.rsu)));
        rows.truncate(n);
        rows.sort_by_key(|r| r.rsu);
        out.extend(rows);
    }
    out
}

/// Every `k`-th pair so that at most `max` remain (GRNN's bandwidth search is quadratic
/// in the number of pairs).
pub fn thin<T: Clone>(items: &[T], max: usize) -> Vec<T> {
    let k = items.len().div_ceil(max.max(1)).max(1);
    items.iter().step_by(k).cloned().collect()
}

/// A dataset's own CSV file (no quoted fields), columns found by name.
#[derive(Debug, Clone)]
pub struct SimpleCsv {
    /// The header's names, trimmed.
    pub header: Vec<String>,
    /// The data rows' fields, trimmed, with their 1-based line numbers.
    pub rows: Vec<(usize, Vec<String>)>,
}

impl SimpleCsv {
    /// Parses `text`; blank lines are skipped.
    ///
    /// # Errors
    /// No header, or a row whose field count differs from the header's (naming `path`
    /// and the line).
    pub fn parse(text: &str, path: &str) -> Result<Self> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, head) = lines.next().with_context(|| format!("{path}: no header"))?;
        let header: Vec<String> = head.split(',').map(|s| s.trim().trim_start_matches('\u{feff}').to_owned()).collect();
        let mut rows = Vec::new();
        for (i, l) in lines {
            let f: Vec<String> = l.split(',').map(|s| s.trim().to_owned()).collect();
            anyhow::ensure!(
                f.len() == header.len(),
                "{path}:{}: {} fields, the header has {}",
                i + 1,
                f.len(),
                header.len()
            );
            rows.push((i + 1, f));
        }
        Ok(SimpleCsv { header, rows })
    }

    /// The index of column `name`.
    ///
    /// # Errors
    /// No such column.
    pub fn column(&self, name: &str, path: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).with_context(|| format!("{path}: no column `{name}`"))
    }
}

/// A number field; an empty field or `nan` is `None` (a reading that was not heard).
///
/// # Errors
/// A field that is neither empty nor a number.
pub fn optional_number(field: &str, path: &str, line: usize) -> Result<Option<f64>> {
    if field.is_empty() || field.eq_ignore_ascii_case("nan") {
        return Ok(None);
    }
    let v: f64 = field.parse().with_context(|| format!("{path}:{line}: `{field}` is not a number"))?;
    Ok(v.is_finite().then_some(v))
}

#[cfg(test)]
mod tests {
    use cv2x_rss_model::{RsuId, VehicleId};

    use super::*;

    fn rec(t: f64, rsu: u32, rssi: f64) -> VehicleRecord {
        VehicleRecord { vehicle: VehicleId::simulated(1), time_s: t, rsu: RsuId::from(rsu), rssi_dbm: rssi }
    }

    #[test]
    fn keeps_the_n_strongest_readings_of_each_instant() {
        let log = vec![rec(1.0, 1, -80.0), rec(1.0, 2, -60.0), rec(1.0, 3, -70.0), rec(2.0, 4, -90.0)];
        let kept = keep_strongest(log, 2);
        let ids: Vec<(u32, Option<u32>)> = kept.iter().map(|r| ((r.time_s * 10.0) as u32, r.rsu.as_number())).collect();
        assert_eq!(ids, vec![(10, Some(2)), (10, Some(3)), (20, Some(4))]);
    }

    #[test]
    fn thinning_keeps_at_most_max_items_spread_over_the_list() {
        let v: Vec<u32> = (0..10).collect();
        assert_eq!(thin(&v, 4), vec![0, 3, 6, 9]);
        assert_eq!(thin(&v, 20), v);
    }

    #[test]
    fn simple_csv_finds_columns_by_name_and_reports_short_rows() {
        let c = SimpleCsv::parse(",ts,rssi_1\n0,5,-60\n\n1,6,\n", "f.csv").unwrap();
        assert_eq!(c.column("ts", "f.csv").unwrap(), 1);
        assert_eq!(c.rows.len(), 2);
        assert_eq!(c.rows[1].0, 4);
        assert!(c.column("x", "f.csv").is_err());
        assert!(SimpleCsv::parse("a,b\n1\n", "f.csv").unwrap_err().to_string().contains("f.csv:2"));
        assert_eq!(optional_number("", "f", 1).unwrap(), None);
        assert_eq!(optional_number("-60.5", "f", 1).unwrap(), Some(-60.5));
        assert!(optional_number("x", "f", 1).is_err());
    }

    #[test]
    fn the_id_table_lists_names_in_id_order_with_the_mac() {
        let ids = BTreeMap::from([("b".to_owned(), RsuId::from(1)), ("a".to_owned(), RsuId::from(2))]);
        assert_eq!(ids_text(&ids, "vehicle 02:00"), "name,rsu\nb,1\na,2\n# vehicle 02:00\n");
    }
}
