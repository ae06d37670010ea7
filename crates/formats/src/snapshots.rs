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

use std::io::{self, Read, Write};

use cv2x_rss_model::{Reading, Snapshot};

use crate::decimal::{push_decimal, push_vehicle};
use crate::error::Result;
use crate::strict::StrictCsv;

/// Which logs contributed to a snapshot reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sources {
    /// Only the vehicle log G_j.
    Vehicle,
    /// Only the RSU log G_i.
    Rsu,
    /// Both logs.
    Both,
}

impl Sources {
    /// The word written in `snapshots.csv`.
    pub fn as_str(self) -> &'static str {
        match self {
            Sources::Vehicle => "vehicle",
            Sources::Rsu => "rsu",
            Sources::Both => "both",
        }
    }

    /// The value written as `word` ([`Sources::as_str`]).
    pub fn from_name(word: &str) -> Option<Sources> {
        [Sources::Vehicle, Sources::Rsu, Sources::Both].into_iter().find(|s| s.as_str() == word)
    }
}

/// A snapshot with the provenance of each reading: one `snapshots.csv` snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedSnapshot {
    /// The snapshot (readings sorted by RSU id).
    pub snapshot: Snapshot,
    /// `sources[k]` says which logs gave `snapshot.readings[k]`.
    pub sources: Vec<Sources>,
}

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
        let locatable: &[u8] = if snap.is_locatable() { b"true\n" } else { b"false\n" };
        // The row prefix `mac,timestamp,` is the same for every reading.
        let mut prefix = Vec::with_capacity(40);
        push_vehicle(&mut prefix, &snap.vehicle);
        prefix.push(b',');
        push_decimal(&mut prefix, snap.time_s, 3);
        prefix.push(b',');
        self.row.clear();
        for (k, r) in snap.readings.iter().enumerate() {
            let src = s.sources.get(k).map_or("vehicle", |x| x.as_str());
            self.row.extend_from_slice(&prefix);
            self.row.extend_from_slice(r.rsu.as_str().as_bytes());
            self.row.push(b',');
            push_decimal(&mut self.row, r.rssi_dbm, 2);
            self.row.push(b',');
            self.row.extend_from_slice(src.as_bytes());
            self.row.push(b',');
            self.row.extend_from_slice(locatable);
        }
        self.out.write_all(&self.row)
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

/// Reads `snapshots.csv` (or any vehicle log, whose rows then count as
/// [`Sources::Vehicle`]): consecutive rows of the same (`mac`, `timestamp`) form one
/// snapshot, in file order. `locatable` is ignored (it follows from the readings).
///
/// # Errors
/// [`crate::Error::Io`], [`crate::Error::MissingHeader`], [`crate::Error::MissingColumn`]
/// (`mac`, `timestamp`, `rsu`, `rssi`), or [`crate::Error::Row`] for a row that does not
/// parse.
pub fn read_snapshots(reader: impl Read, path: &str) -> Result<Vec<MatchedSnapshot>> {
    const COLUMNS: [&str; 5] = ["mac", "timestamp", "rsu", "rssi", "sources"];
    let mut csv = StrictCsv::open(reader, path, &COLUMNS, &[0, 1, 2, 3], false)?;
    let mut out: Vec<MatchedSnapshot> = Vec::new();
    while let Some(row) = csv.next_row()? {
        let (vehicle, time_s) = (row.vehicle(0)?, row.time(1)?);
        let reading = Reading { rsu: row.rsu(2)?, rssi_dbm: row.number(3)? };
        let source = if row.is_empty(4) {
            Sources::Vehicle
        } else {
            let word = row.text(4)?;
            Sources::from_name(word)
                .ok_or_else(|| row.err(format!("`sources` = `{word}`: expected vehicle, rsu or both")))?
        };
        match out.last_mut() {
            Some(s) if s.snapshot.vehicle == vehicle && s.snapshot.time_s.to_bits() == time_s.to_bits() => {
                s.snapshot.readings.push(reading);
                s.sources.push(source);
            }
            _ => out.push(MatchedSnapshot {
                snapshot: Snapshot { vehicle, time_s, readings: vec![reading] },
                sources: vec![source],
            }),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use cv2x_rss_model::{RsuId, VehicleId};
    use proptest::prelude::*;

    use super::*;

    /// One snapshot of two readings, one from both logs and one from the RSU log.
    fn two_readings() -> MatchedSnapshot {
        MatchedSnapshot {
            snapshot: Snapshot {
                vehicle: VehicleId::simulated(1),
                time_s: 0.1,
                readings: vec![
                    Reading { rsu: RsuId::from(3), rssi_dbm: -60.015 },
                    Reading { rsu: RsuId::from(4), rssi_dbm: -70.0 },
                ],
            },
            sources: vec![Sources::Both, Sources::Rsu],
        }
    }

    #[test]
    fn writes_one_row_per_reading_with_sources_and_locatability() {
        let s = two_readings();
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

    #[test]
    fn written_snapshots_read_back_to_the_same_bits() {
        let s = two_readings();
        let mut w = SnapshotWriter::new(Vec::new()).unwrap();
        w.write(&s).unwrap();
        let text = w.into_inner().unwrap();
        assert_eq!(read_snapshots(text.as_slice(), "s.csv").unwrap(), vec![s]);
        let bad = "mac,timestamp,rsu,rssi,sources\n02:00:00:00:00:01,0.1,1,-60,neither\n";
        assert!(matches!(read_snapshots(bad.as_bytes(), "s.csv"), Err(crate::Error::Row { line: 2, .. })));
    }

    fn snapshot() -> impl Strategy<Value = MatchedSnapshot> {
        let reading = (-150.0f64..0.0, 0..3usize);
        (
            crate::test_ids::vehicle(),
            -1e9f64..2e9,
            proptest::collection::btree_map(crate::test_ids::rsu(), reading, 1..6),
        )
            .prop_map(|(vehicle, t, readings)| {
                let (readings, sources) = readings
                    .into_iter()
                    .map(|(rsu, (p, s))| {
                        (Reading { rsu, rssi_dbm: p }, [Sources::Vehicle, Sources::Rsu, Sources::Both][s])
                    })
                    .unzip();
                MatchedSnapshot { snapshot: Snapshot { vehicle, time_s: t, readings }, sources }
            })
    }

    proptest! {
        #[test]
        fn snapshots_round_trip_whatever_the_digits(mut snaps in proptest::collection::vec(snapshot(), 0..10)) {
            // One snapshot per (mac, time), as the matcher writes them.
            snaps.sort_by(|a, b| a.snapshot.vehicle.cmp(&b.snapshot.vehicle).then(a.snapshot.time_s.total_cmp(&b.snapshot.time_s)));
            snaps.dedup_by(|a, b| a.snapshot.vehicle == b.snapshot.vehicle && a.snapshot.time_s.to_bits() == b.snapshot.time_s.to_bits());
            let mut w = SnapshotWriter::new(Vec::new()).unwrap();
            for s in &snaps {
                w.write(s).unwrap();
            }
            let text = w.into_inner().unwrap();
            prop_assert_eq!(read_snapshots(text.as_slice(), "s.csv").unwrap(), snaps);
        }
    }
}
