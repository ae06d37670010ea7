//! The POWDER outdoor 462.7 MHz set (University of Utah, MIT) in the project's formats.
//!
//! - Receivers become RSUs with the dataset's receiver name as id (`cbrssdr1-bes-comp`:
//!   RSU ids are opaque strings); positions are the receivers' `lat`/`lon`, so the RSU table is
//!   geodetic and `cv2x-formats` puts it in a local east-north frame centred on the
//!   receivers. The moving receivers on shuttle buses (`bus-*`) are left out: an RSU has
//!   one position.
//! - The transmitter is one vehicle with the fixed MAC [`TX_MAC`]; its GPS position
//!   (`tx_coords`) is converted into the table's frame for the truth.
//! - Keys are local times without a zone: they are read as Mountain Daylight Time
//!   (UTC−06:00, [`UTC_OFFSET`]), which Salt Lake City keeps on both recording days
//!   (25 April and 11 July 2022). Only differences of times enter the methods.
//! - RSS is uncalibrated per receiver. A reading is kept only when it is at least
//!   [`FLOOR_MARGIN_DB`] above that receiver's noise floor, the largest RSS it reported
//!   in `no_tx.json` (no transmitter on); non-finite readings are dropped.
//! - Split ([`split_by_day`]): on each day the samples in time order, the first half is
//!   the calibration (train) split, the second half the test split.
//! - Calibration: one intercept `a_i` per receiver and one γ, fitted on every kept train
//!   reading; the converted log carries `RSS − a_i + P̄` (P̄ the mean intercept), so every
//!   method — also GRNN-UKF and CF-LS-UKF, which learn from pairs and ignore the RSU
//!   table — sees receivers of one gain, and the table gives every RSU `P̄` and γ.
//!   Receivers with fewer than [`MIN_TRAIN_READINGS`] train readings get no offset and
//!   are left out of the test log.
//! - Reading selection: the [`STRONGEST_N`] strongest (offset-corrected) readings of
//!   each test sample.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use cv2x_formats::{CoordinateKind, RsuTable, VehicleRecord};
use cv2x_loca::NominalPathLoss;
use cv2x_rss_model::{CalibrationPair, MacAddress, Position, RsuId, TruthPoint, VehicleId};
use serde_json::Value;

use super::convert::{Converted, keep_strongest, thin, write_dir};
use super::fit::{OffsetFit, Sample, fit_offsets_common_gamma};

/// The transmitter's MAC in the converted log.
pub const TX_MAC: VehicleId = VehicleId::from_mac(MacAddress([0x02, 0x00, 0x00, 0x00, 0x0F, 0x01]));
/// The zone the keys are read in.
pub const UTC_OFFSET: &str = "-06:00";
/// Readings kept per test sample.
pub const STRONGEST_N: usize = 5;
/// A reading must exceed the receiver's noise floor by this much (dB).
pub const FLOOR_MARGIN_DB: f64 = 3.0;
/// Receivers with fewer train readings get no offset.
pub const MIN_TRAIN_READINGS: usize = 20;
/// At most this many calibration pairs go to GRNN-UKF and CF-LS-UKF.
pub const MAX_PAIRS: usize = 1000;

/// One reading of a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct RxReading {
    /// The receiver's name.
    pub name: String,
    /// RSS (dBm, uncalibrated), possibly non-finite.
    pub rss: f64,
    /// Latitude, longitude (degrees).
    pub lat_lon: (f64, f64),
}

/// One sample of a POWDER JSON file.
#[derive(Debug, Clone, PartialEq)]
pub struct PowderSample {
    /// The key (local time).
    pub key: String,
    /// Seconds since the Unix epoch (key read in [`UTC_OFFSET`]).
    pub time_s: f64,
    /// The transmitters' positions (lat, lon).
    pub tx: Vec<(f64, f64)>,
    /// What each receiver measured.
    pub rx: Vec<RxReading>,
}

/// A local time `YYYY-MM-DD HH:MM:SS` (no zone) read in [`UTC_OFFSET`], by the
/// project's one timestamp parser.
///
/// # Errors
/// Not a date-time of that form.
pub fn local_time_to_s(key: &str) -> Result<f64> {
    let iso = format!("{}{UTC_OFFSET}", key.trim().replacen(' ', "T", 1));
    cv2x_formats::parse_timestamp(&iso).map_err(|e| anyhow::anyhow!("time key `{key}`: {e}"))
}

/// A JSON number, accepting the non-finite spellings Python writes (`-Infinity`,
/// `NaN`), which `serde_json` reads as a parse error, so the text is sanitised first
/// ([`sanitize_json`]) and those become `null` → NaN.
fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// Python's `json` writes `NaN`, `Infinity`, `-Infinity` for non-finite floats; they are
/// not JSON. Replaces them (outside strings) by `null`.
pub fn sanitize_json(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_string = false;
    let mut escaped = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_string {
            out.push(c);
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_string = false;
            }
            rest = &rest[c.len_utf8()..];
            continue;
        }
        if c == '"' {
            in_string = true;
        }
        let word = ["-Infinity", "Infinity", "NaN"].into_iter().find(|w| rest.starts_with(w));
        if let Some(w) = word {
            out.push_str("null");
            rest = &rest[w.len()..];
        } else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

/// Parses a POWDER JSON file (`{ key: { rx_data: [[rss, lat, lon, name]…], tx_coords:
/// [[lat, lon]…] } }`), samples in time order.
///
/// # Errors
/// Malformed JSON or entries.
pub fn parse_samples(text: &str, path: &str) -> Result<Vec<PowderSample>> {
    let v: Value = serde_json::from_str(&sanitize_json(text)).with_context(|| format!("{path}: not JSON"))?;
    let map = v.as_object().with_context(|| format!("{path}: not a JSON object"))?;
    let mut out = Vec::with_capacity(map.len());
    for (key, entry) in map {
        let bad = |what: &str| anyhow::anyhow!("{path}: sample `{key}`: {what}");
        let time_s = local_time_to_s(key)?;
        let rx = entry
            .get("rx_data")
            .and_then(Value::as_array)
            .ok_or_else(|| bad("no rx_data"))?
            .iter()
            .map(|r| {
                let a = r
                    .as_array()
                    .filter(|a| a.len() >= 4)
                    .ok_or_else(|| bad("an rx_data entry is not [rss, lat, lon, name]"))?;
                let name = a[3].as_str().ok_or_else(|| bad("a receiver name is not a string"))?.to_owned();
                Ok(RxReading { name, rss: number(&a[0]), lat_lon: (number(&a[1]), number(&a[2])) })
            })
            .collect::<Result<Vec<_>>>()?;
        let tx = match entry.get("tx_coords").and_then(Value::as_array) {
            Some(t) => t
                .iter()
                .map(|c| {
                    let a = c.as_array().filter(|a| a.len() >= 2).ok_or_else(|| bad("tx_coords entry"))?;
                    Ok((number(&a[0]), number(&a[1])))
                })
                .collect::<Result<Vec<_>>>()?,
            None => Vec::new(),
        };
        out.push(PowderSample { key: key.clone(), time_s, tx, rx });
    }
    out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    Ok(out)
}

/// Each receiver's noise floor: the largest finite RSS it reported with no transmitter on.
pub fn noise_floors(no_tx: &[PowderSample]) -> BTreeMap<String, f64> {
    let mut floors: BTreeMap<String, f64> = BTreeMap::new();
    for s in no_tx {
        for r in s.rx.iter().filter(|r| r.rss.is_finite()) {
            let f = floors.entry(r.name.clone()).or_insert(f64::NEG_INFINITY);
            *f = f.max(r.rss);
        }
    }
    floors
}

/// Whether a reading is kept: finite, from a fixed receiver, and at least
/// [`FLOOR_MARGIN_DB`] above its floor (a receiver without a floor keeps every reading).
pub fn keeps(r: &RxReading, floors: &BTreeMap<String, f64>) -> bool {
    r.rss.is_finite() && !is_moving(&r.name) && floors.get(&r.name).is_none_or(|f| r.rss >= f + FLOOR_MARGIN_DB)
}

/// Receivers on shuttle buses move: not RSUs.
pub fn is_moving(name: &str) -> bool {
    name.starts_with("bus-")
}

/// The calibration (train) and test splits: on each day (the key's date), the first half
/// of the samples in time order is train, the rest test (an odd count gives test one
/// more).
pub fn split_by_day(samples: &[PowderSample]) -> (Vec<PowderSample>, Vec<PowderSample>) {
    let mut days: BTreeMap<&str, Vec<&PowderSample>> = BTreeMap::new();
    for s in samples {
        days.entry(&s.key[..s.key.len().min(10)]).or_default().push(s);
    }
    let (mut train, mut test) = (Vec::new(), Vec::new());
    for mut day in days.into_values() {
        day.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let half = day.len() / 2;
        train.extend(day[..half].iter().map(|s| (*s).clone()));
        test.extend(day[half..].iter().map(|s| (*s).clone()));
    }
    (train, test)
}

/// The dataset's receiver index (`location_indexes.json`: name → integer).
///
/// # Errors
/// Not an object of non-negative integers.
pub fn receiver_ids(text: &str, path: &str) -> Result<BTreeMap<String, u32>> {
    let v: Value = serde_json::from_str(text).with_context(|| format!("{path}: not JSON"))?;
    let map = v.as_object().with_context(|| format!("{path}: not an object"))?;
    map.iter()
        .map(|(k, v)| {
            let id = v.as_u64().and_then(|i| u32::try_from(i).ok());
            Ok((k.clone(), id.with_context(|| format!("{path}: `{k}` has no integer index"))?))
        })
        .collect()
}

/// The geodetic RSU table text `rsu,lat,lon,p0_dbm,gamma` (rows in the given order).
pub fn geodetic_table_text(rows: &[(RsuId, f64, f64, f64, f64)]) -> String {
    let mut s = String::from("rsu,lat,lon,p0_dbm,gamma\n");
    for (id, lat, lon, p0, g) in rows {
        s.push_str(&format!("{id},{lat},{lon},{p0},{g}\n"));
    }
    s
}

/// A receiver of the replay: its name, id, position and fitted intercept.
#[derive(Debug, Clone, PartialEq)]
pub struct Receiver {
    /// The dataset's name.
    pub name: String,
    /// The dataset's index of the receiver (`location_indexes.json`), listed in the report.
    pub index: u32,
    /// The RSU id: the name.
    pub id: RsuId,
    /// Latitude, longitude (degrees).
    pub lat_lon: (f64, f64),
    /// Kept train readings.
    pub train_readings: usize,
    /// Test readings before the selection of the strongest.
    pub test_readings: usize,
}

/// The converted POWDER driving set and what the report says about it.
#[derive(Debug, Clone)]
pub struct Powder {
    /// The converted test set.
    pub set: Converted,
    /// The receivers with an offset, in id order.
    pub receivers: Vec<Receiver>,
    /// Receivers heard in the test split without enough train readings (left out).
    pub left_out: Vec<String>,
    /// The fit (intercepts in `receivers` order).
    pub fit: OffsetFit,
    /// P̄, the mean intercept: every RSU's P0 in the table.
    pub p0_dbm: f64,
    /// Samples: all, train, test; test samples with at least one kept reading.
    pub counts: (usize, usize, usize, usize),
    /// Readings dropped by the noise floor (train + test, fixed receivers, finite).
    pub below_floor: usize,
    /// The noise floors of the replay's receivers.
    pub floors: BTreeMap<String, f64>,
}

/// Converts the driving samples: reads `data/real/powder-frs`, fits on the train split,
/// writes `out/powder-driving`.
///
/// # Errors
/// Unreadable or malformed files, a failed fit.
pub fn convert(data: &Path, out: &Path) -> Result<Powder> {
    let read = |p: &str| -> Result<String> {
        let path = data.join(p);
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))
    };
    let driving_path = "Separated_Dataset_JSON/train_test_splits/transportation_split/driving.json";
    let samples = parse_samples(&read(driving_path)?, driving_path)?;
    let no_tx_path = "Separated_Dataset_JSON/all_data/no_tx.json";
    let floors = noise_floors(&parse_samples(&read(no_tx_path)?, no_tx_path)?);
    let index = receiver_ids(&read("location_indexes.json")?, "location_indexes.json")?;
    ensure!(samples.iter().all(|s| s.tx.len() == 1), "{driving_path}: a sample without exactly one transmitter");
    let (train, test) = split_by_day(&samples);

    // Receiver positions (fixed receivers report the same position every time).
    let mut positions: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for r in samples.iter().flat_map(|s| &s.rx).filter(|r| !is_moving(&r.name)) {
        let p = *positions.entry(r.name.clone()).or_insert(r.lat_lon);
        if (p.0 - r.lat_lon.0).abs() > 1e-6 || (p.1 - r.lat_lon.1).abs() > 1e-6 {
            bail!("receiver {} moves ({:?} then {:?})", r.name, p, r.lat_lon);
        }
    }
    let count = |set: &[PowderSample], name: &str| {
        set.iter().flat_map(|s| &s.rx).filter(|r| r.name == name && keeps(r, &floors)).count()
    };
    let below_floor = samples
        .iter()
        .flat_map(|s| &s.rx)
        .filter(|r| r.rss.is_finite() && !is_moving(&r.name) && !keeps(r, &floors))
        .count();
    let mut receivers = Vec::new();
    let mut left_out = Vec::new();
    for (name, &lat_lon) in &positions {
        let dataset_index =
            *index.get(name).with_context(|| format!("receiver {name} is not in location_indexes.json"))?;
        let id = RsuId::new(name).with_context(|| format!("receiver {name} as an RSU id"))?;
        let (train_readings, test_readings) = (count(&train, name), count(&test, name));
        if train_readings >= MIN_TRAIN_READINGS {
            receivers.push(Receiver {
                name: name.clone(),
                index: dataset_index,
                id,
                lat_lon,
                train_readings,
                test_readings,
            });
        } else if test_readings > 0 {
            left_out.push(name.clone());
        }
    }
    receivers.sort_by_key(|r| r.index);
    let group: BTreeMap<&str, usize> = receivers.iter().enumerate().map(|(i, r)| (r.name.as_str(), i)).collect();

    // The frame: the table as `cv2x-formats` reads it (centred on the receivers).
    let provisional: Vec<(RsuId, f64, f64, f64, f64)> =
        receivers.iter().map(|r| (r.id, r.lat_lon.0, r.lat_lon.1, 0.0, 1.0)).collect();
    let frame_table = RsuTable::from_reader(geodetic_table_text(&provisional).as_bytes(), "rsus.csv")?;
    let CoordinateKind::Geodetic(frame) = frame_table.coordinate_kind() else {
        bail!("a lat/lon table read as metric")
    };
    let local = |ll: (f64, f64)| frame.to_local(ll.0, ll.1);
    let rx_pos: Vec<Position> = receivers.iter().map(|r| local(r.lat_lon)).collect();

    let readings = |s: &PowderSample| -> Vec<(usize, f64)> {
        s.rx.iter()
            .filter(|r| keeps(r, &floors))
            .filter_map(|r| group.get(r.name.as_str()).map(|&g| (g, r.rss)))
            .collect()
    };
    let mut cal = Vec::new();
    for s in &train {
        let tx = local(s.tx[0]);
        for (g, rss) in readings(s) {
            cal.push(Sample { group: g, distance_m: (tx - rx_pos[g]).norm().max(1.0), rssi_dbm: rss });
        }
    }
    let fit = fit_offsets_common_gamma(&cal, receivers.len()).context("POWDER offsets + common γ")?;
    #[allow(clippy::cast_precision_loss)]
    let p0_dbm = fit.intercepts.iter().map(|e| e.value).sum::<f64>() / receivers.len() as f64;
    let corrected = |g: usize, rss: f64| rss - fit.intercepts[g].value + p0_dbm;
    let pairs: Vec<CalibrationPair> = cal
        .iter()
        .map(|s| CalibrationPair { rssi_dbm: corrected(s.group, s.rssi_dbm), distance_m: s.distance_m })
        .collect();
    let pairs = thin(&pairs, MAX_PAIRS);

    let mut log = Vec::new();
    let mut truth = Vec::new();
    let mut heard = 0;
    for s in &test {
        let time_s = cv2x_formats::decimal::round_ms(s.time_s);
        truth.push(TruthPoint { vehicle: TX_MAC, time_s, position: local(s.tx[0]) });
        let r = readings(s);
        heard += usize::from(!r.is_empty());
        for (g, rss) in r {
            let rssi_dbm = cv2x_formats::decimal::round_cdb(corrected(g, rss));
            log.push(VehicleRecord { vehicle: TX_MAC, time_s, rsu: receivers[g].id, rssi_dbm });
        }
    }
    let log = keep_strongest(log, STRONGEST_N);

    let rows: Vec<(RsuId, f64, f64, f64, f64)> =
        receivers.iter().map(|r| (r.id, r.lat_lon.0, r.lat_lon.1, p0_dbm, fit.gamma.value)).collect();
    let table = RsuTable::from_reader(geodetic_table_text(&rows).as_bytes(), "rsus.csv")?;
    let ids: BTreeMap<String, RsuId> = receivers.iter().map(|r| (r.name.clone(), r.id)).collect();
    let name = "powder-driving".to_owned();
    let dir = out.join(&name);
    let mac_note = format!("vehicle: the transmitter = {TX_MAC}");
    let table = write_dir(&dir, &table, &log, &truth, &pairs, &ids, &mac_note)?;
    // The table read back must be in the same frame as the truth.
    let CoordinateKind::Geodetic(back) = table.coordinate_kind() else { bail!("rsus.csv read back as metric") };
    let moved = (back.to_local(receivers[0].lat_lon.0, receivers[0].lat_lon.1) - rx_pos[0]).norm();
    ensure!(moved < 1e-3, "the RSU table's frame moved by {moved} m when written");
    let nominal = NominalPathLoss { p0_dbm: None, gamma: None, sigma_db: fit.sigma_db };
    let set = Converted { name, dir, nominal, truth, calibration: pairs };
    let used: BTreeSet<&str> = receivers.iter().map(|r| r.name.as_str()).collect();
    let floors = floors.into_iter().filter(|(n, _)| used.contains(n.as_str())).collect();
    Ok(Powder {
        set,
        receivers,
        left_out,
        fit,
        p0_dbm,
        counts: (samples.len(), train.len(), test.len(), heard),
        below_floor,
        floors,
    })
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    const TWO: &str = r#"{
      "2022-04-25 14:00:04": {"rx_data": [[-70.5, 40.77, -111.84, "a-rx"], [-Infinity, 40.76, -111.83, "b-rx"],
                                          [-60.0, 40.7, -111.8, "bus-1"]],
                              "tx_coords": [[40.765, -111.845]]},
      "2022-04-25 14:00:00": {"rx_data": [[-80.0, 40.77, -111.84, "a-rx"]], "tx_coords": [[40.766, -111.846]]}
    }"#;

    #[test]
    fn local_keys_are_read_as_mountain_daylight_time() {
        // 14:00 MDT is 20:00 UTC.
        let t = local_time_to_s("2022-04-25 14:00:00").unwrap();
        assert_abs_diff_eq!(t, cv2x_formats::parse_timestamp("2022-04-25T20:00:00Z").unwrap());
        assert!(local_time_to_s("25/04/2022").is_err());
    }

    #[test]
    fn samples_parse_in_time_order_with_pythons_infinity_as_nan() {
        let s = parse_samples(TWO, "d.json").unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].key, "2022-04-25 14:00:00");
        assert!(s[1].rx[1].rss.is_nan());
        assert_eq!(s[1].rx[0].lat_lon, (40.77, -111.84));
        assert_eq!(s[1].tx, vec![(40.765, -111.845)]);
        // A string containing the word is left alone.
        assert_eq!(sanitize_json(r#"["NaN", NaN, -Infinity]"#), r#"["NaN", null, null]"#);
    }

    #[test]
    fn readings_need_a_fixed_receiver_and_a_margin_over_its_floor() {
        let floors = BTreeMap::from([("a-rx".to_owned(), -75.0)]);
        let r = |name: &str, rss: f64| RxReading { name: name.to_owned(), rss, lat_lon: (0.0, 0.0) };
        assert!(keeps(&r("a-rx", -72.0), &floors));
        assert!(!keeps(&r("a-rx", -73.0), &floors));
        assert!(!keeps(&r("bus-1", -20.0), &floors));
        assert!(!keeps(&r("c-rx", f64::NAN), &floors));
        assert!(keeps(&r("c-rx", -99.0), &floors));
        let s = parse_samples(TWO, "d.json").unwrap();
        assert_eq!(noise_floors(&s), BTreeMap::from([("a-rx".to_owned(), -70.5), ("bus-1".to_owned(), -60.0)]));
    }

    #[test]
    fn the_split_halves_each_day_in_time_order() {
        let mk = |key: &str| PowderSample {
            key: key.to_owned(),
            time_s: local_time_to_s(key).unwrap(),
            tx: vec![],
            rx: vec![],
        };
        let s = vec![
            mk("2022-04-25 10:00:00"),
            mk("2022-04-25 10:00:04"),
            mk("2022-04-25 10:00:08"),
            mk("2022-07-11 09:00:00"),
            mk("2022-07-11 09:00:04"),
        ];
        let (train, test) = split_by_day(&s);
        let keys = |v: &[PowderSample]| v.iter().map(|s| s.key[11..].to_owned()).collect::<Vec<_>>();
        assert_eq!(keys(&train), vec!["10:00:00", "09:00:00"]);
        assert_eq!(keys(&test), vec!["10:00:04", "10:00:08", "09:00:04"]);
    }

    #[test]
    fn receiver_names_map_to_the_datasets_index_and_the_table_is_geodetic() {
        let ids = receiver_ids(r#"{"a-rx": 3, "b-rx": 0}"#, "i.json").unwrap();
        assert_eq!(ids["a-rx"], 3);
        assert!(receiver_ids(r#"{"a-rx": -1}"#, "i.json").is_err());
        let text = geodetic_table_text(&[
            (RsuId::from(3), 40.77, -111.84, -40.0, 3.0),
            (RsuId::from(0), 40.76, -111.84, -40.0, 3.0),
        ]);
        let t = RsuTable::from_reader(text.as_bytes(), "rsus.csv").unwrap();
        assert!(matches!(t.coordinate_kind(), CoordinateKind::Geodetic(_)));
        // 0.01° of latitude is about 1.11 km; the frame is centred between the two.
        let p = t.get(RsuId::from(3)).unwrap().rsu.position;
        assert_abs_diff_eq!(p.y, 555.0, epsilon = 2.0);
        assert_abs_diff_eq!(p.x, 0.0, epsilon = 1e-6);
        assert_eq!(t.get(RsuId::from(0)).unwrap().gamma, Some(3.0));
    }
}
