//! The `snapshots.csv` writer (format in `docs/formats.md`).
//!
//! One row per reading: `mac,timestamp,rsu,rssi,sources,locatable`, in the order the
//! matcher emits snapshots, which is (`mac`, `timestamp`, `rsu`) order.
//!
//! Numbers are written so that the file reads back to the same bits:
//! - `timestamp` with 3 decimals when that is exact for the instant (it is for any
//!   time read from a log written to the millisecond), otherwise with the shortest
//!   decimal that round-trips;
//! - `rssi` with 2 decimals when that is exact, otherwise with the shortest decimal
//!   that round-trips (a merged mean such as (−60.01 − 60.02)/2 needs more digits
//!   than its inputs).
//!
//! Because `snapshots.csv` has the vehicle log's columns (`mac`, `timestamp`, `rsu`,
//! `rssi`; the others are ignored by readers), it can be matched again as a vehicle log,
//! and gives the same snapshots (the idempotence the tests check).

use std::io::{self, Write};

use crate::matcher::MatchedSnapshot;

/// The header row of `snapshots.csv`.
pub const SNAPSHOT_HEADER: &str = "mac,timestamp,rsu,rssi,sources,locatable";

/// Writes snapshots as `snapshots.csv` rows.
#[derive(Debug)]
pub struct SnapshotWriter<W: Write> {
    out: W,
    row: Vec<u8>,
}

impl<W: Write> SnapshotWriter<W> {
    /// A writer that has written the header to `out`. Wrap files in a
    /// [`std::io::BufWriter`].
    ///
    /// # Errors
    /// Any I/O error of `out`.
    pub fn new(mut out: W) -> io::Result<Self> {
        out.write_all(SNAPSHOT_HEADER.as_bytes())?;
        out.write_all(b"\n")?;
        Ok(SnapshotWriter { out, row: Vec::with_capacity(128) })
    }

    /// Writes the rows of one snapshot.
    ///
    /// # Errors
    /// Any I/O error of the underlying writer.
    pub fn write(&mut self, s: &MatchedSnapshot) -> io::Result<()> {
        let snap = &s.snapshot;
        let locatable = if snap.is_locatable() { "true" } else { "false" };
        let time = format_time(snap.time_s);
        let mac = snap.mac.to_string();
        for (k, r) in snap.readings.iter().enumerate() {
            let src = s.sources.get(k).map_or("vehicle", |x| x.as_str());
            self.row.clear();
            writeln!(self.row, "{mac},{time},{},{},{src},{locatable}", r.rsu, format_fixed(r.rssi_dbm, 2))?;
            self.out.write_all(&self.row)?;
        }
        Ok(())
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

/// A time written with 3 decimals if that reads back exactly, else the shortest
/// round-trip decimal.
pub fn format_time(t: f64) -> String {
    format_fixed(t, 3)
}

/// `v` with `decimals` decimals if that reads back exactly, else the shortest
/// round-trip decimal.
fn format_fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.parse::<f64>().is_ok_and(|p| p.to_bits() == v.to_bits()) { s } else { format!("{v}") }
}

#[cfg(test)]
mod tests {
    use rss_model::{MacAddress, Reading, RsuId, Snapshot};

    use super::*;
    use crate::matcher::Sources;

    #[test]
    fn times_keep_three_decimals_unless_that_loses_bits() {
        assert_eq!(format_time(12.3), "12.300");
        assert_eq!(format_time(1_680_000_000.125), "1680000000.125");
        assert_eq!(format_time(0.0), "0.000");
        assert_eq!(format_time(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(format_time(-1.5), "-1.500");
    }

    #[test]
    fn writes_one_row_per_reading_with_sources_and_locatability() {
        let s = MatchedSnapshot {
            snapshot: Snapshot {
                mac: MacAddress::simulated(1),
                time_s: 0.1,
                readings: vec![
                    Reading { rsu: RsuId(3), rssi_dbm: -60.015 },
                    Reading { rsu: RsuId(4), rssi_dbm: -70.0 },
                ],
            },
            sources: vec![Sources::Both, Sources::Rsu],
        };
        let mut w = SnapshotWriter::new(Vec::new()).unwrap();
        w.write(&s).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(
            text,
            "mac,timestamp,rsu,rssi,sources,locatable\n\
             02:00:00:00:00:01,0.100,3,-60.015,both,false\n\
             02:00:00:00:00:01,0.100,4,-70.00,rsu,false\n"
        );
    }
}
