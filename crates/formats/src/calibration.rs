//! Calibration pairs (`rssi,distance`): RSS measured at a known distance in a reference
//! environment, which the calibrated baselines (GRNN-UKF, CF-LS-UKF) are fitted to.

use std::io::{self, Read, Write};
use std::path::Path;

use cv2x_rss_model::CalibrationPair;

use crate::error::{Error, Result};
use crate::strict::StrictCsv;

/// Writes `rssi,distance` rows (dBm, m), each number in the shortest form that reads
/// back to the same value.
///
/// # Errors
/// Any I/O error of `w`.
pub fn write_calibration<W: Write>(mut w: W, pairs: &[CalibrationPair]) -> io::Result<()> {
    writeln!(w, "rssi,distance")?;
    for p in pairs {
        writeln!(w, "{},{}", p.rssi_dbm, p.distance_m)?;
    }
    Ok(())
}

/// Reads calibration pairs (`rssi`, `distance` columns in any order; others ignored).
///
/// # Errors
/// [`Error::Io`], [`Error::MissingHeader`], [`Error::MissingColumn`], or [`Error::Row`]
/// for a row that does not parse. Whether the pairs suffice for a fit is the fitting
/// method's business.
pub fn read_calibration(reader: impl Read, path: &str) -> Result<Vec<CalibrationPair>> {
    const COLUMNS: [&str; 2] = ["rssi", "distance"];
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &[0, 1], false)?;
    let mut out = Vec::new();
    while let Some(row) = csv.next_row()? {
        out.push(CalibrationPair { rssi_dbm: row.number(0)?, distance_m: row.number(1)? });
    }
    Ok(out)
}

/// [`read_calibration`] of a file.
///
/// # Errors
/// As [`read_calibration`].
pub fn read_calibration_path(path: &Path) -> Result<Vec<CalibrationPair>> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| Error::io(&name, e))?;
    read_calibration(file, &name)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    proptest! {
        #[test]
        fn pairs_round_trip_exactly(pairs in proptest::collection::vec((-150.0f64..0.0, 0.1f64..1e3), 0..40)) {
            let pairs: Vec<CalibrationPair> = pairs.into_iter().map(|(rssi_dbm, distance_m)| CalibrationPair { rssi_dbm, distance_m }).collect();
            let mut out = Vec::new();
            write_calibration(&mut out, &pairs).unwrap();
            prop_assert_eq!(read_calibration(out.as_slice(), "pairs.csv").unwrap(), pairs);
        }
    }

    #[test]
    fn a_bad_pair_names_its_line() {
        let e = read_calibration("distance,rssi\n10,-60\n5,loud\n".as_bytes(), "pairs.csv").unwrap_err();
        assert!(matches!(e, Error::Row { line: 3, .. }), "{e}");
        assert_eq!(e.to_string(), "pairs.csv:3: `rssi` = `loud`: not a number");
        assert!(matches!(
            read_calibration("rssi\n".as_bytes(), "p.csv"),
            Err(Error::MissingColumn { column: "distance", .. })
        ));
    }
}
