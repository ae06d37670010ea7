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
        let locatable: &[u8] = if snap.is_locatable() { b"true\n" } else { b"false\n" };
        // The row prefix `mac,timestamp,` is the same for every reading.
        let mut prefix = Vec::with_capacity(40);
        push_mac(&mut prefix, &snap.mac.0);
        prefix.push(b',');
        push_decimal(&mut prefix, snap.time_s, 3);
        prefix.push(b',');
        self.row.clear();
        for (k, r) in snap.readings.iter().enumerate() {
            let src = s.sources.get(k).map_or("vehicle", |x| x.as_str());
            self.row.extend_from_slice(&prefix);
            push_uint(&mut self.row, u64::from(r.rsu.0));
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

/// A time written with 3 decimals if that reads back exactly, else the shortest
/// round-trip decimal.
pub fn format_time(t: f64) -> String {
    let mut b = Vec::new();
    push_decimal(&mut b, t, 3);
    String::from_utf8(b).unwrap_or_default()
}

/// Appends `v` with `decimals` decimals if that reads back to the same bits, else with
/// `decimals + 1` (a mean of two 2-decimal RSSI values needs 3), else its shortest
/// round-trip decimal.
///
/// The fast path writes the integer k = round(v·10^d) with d implied decimals. That
/// string parses to the `f64` nearest to k/10^d, which is `k as f64 / 10^d` (both
/// correctly rounded); so checking that this equals `v` proves the round trip.
fn push_decimal(out: &mut Vec<u8>, v: f64, decimals: u32) {
    if !push_exact(out, v, decimals) && !push_exact(out, v, decimals + 1) {
        // Rare: write the shortest decimal that reads back exactly.
        out.extend_from_slice(format!("{v}").as_bytes());
    }
}

/// Appends `v` with exactly `decimals` decimals if that reads back to the same bits;
/// returns whether it did.
fn push_exact(out: &mut Vec<u8>, v: f64, decimals: u32) -> bool {
    let scale = 10f64.powi(i32::try_from(decimals).unwrap_or(0));
    let k = (v * scale).round();
    if k.abs() < 9.0e15 && (k / scale).to_bits() == v.to_bits() && !(k == 0.0 && v.is_sign_negative()) {
        // |k| < 2^53: the conversion to an integer is exact.
        #[allow(clippy::cast_possible_truncation)]
        let k = k as i64;
        if k < 0 {
            out.push(b'-');
        }
        let m = k.unsigned_abs();
        let p = 10u64.pow(decimals);
        push_uint(out, m / p);
        out.push(b'.');
        let frac = m % p;
        let mut digits = [b'0'; 20];
        let mut f = frac;
        for d in (0..decimals as usize).rev() {
            digits[d] = b'0' + (f % 10) as u8;
            f /= 10;
        }
        out.extend_from_slice(&digits[..decimals as usize]);
        true
    } else {
        false
    }
}

/// Appends an unsigned integer in decimal.
fn push_uint(out: &mut Vec<u8>, mut v: u64) {
    let mut digits = [0u8; 20];
    let mut i = digits.len();
    loop {
        i -= 1;
        digits[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend_from_slice(&digits[i..]);
}

/// Appends a MAC as upper-case hex octets separated by `:` (as `MacAddress`'s
/// `Display`).
fn push_mac(out: &mut Vec<u8>, mac: &[u8; 6]) {
    const HEX: &[u8; 16] = b"0123456789ABCDEF";
    for (i, b) in mac.iter().enumerate() {
        if i > 0 {
            out.push(b':');
        }
        out.push(HEX[usize::from(b >> 4)]);
        out.push(HEX[usize::from(b & 15)]);
    }
}

#[cfg(test)]
mod tests {
    use cv2x_rss_model::{MacAddress, Reading, RsuId, Snapshot};

    use super::*;
    use crate::matcher::Sources;

    #[test]
    fn times_keep_three_decimals_unless_that_loses_bits() {
        assert_eq!(format_time(12.3), "12.300");
        assert_eq!(format_time(1_680_000_000.125), "1680000000.125");
        assert_eq!(format_time(0.0), "0.000");
        assert_eq!(format_time(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(format_time(0.0005), "0.0005", "one more decimal before the shortest form");
        assert_eq!(format_time(-1.5), "-1.500");
        assert_eq!(format_time(-0.0), "-0");
        assert_eq!(format_time(1e300), format!("{}", 1e300));
    }

    #[test]
    fn decimals_read_back_to_the_same_bits() {
        // Values from a fixed pseudo-random sequence, plus awkward ones: every written
        // form must parse back to the same f64.
        let mut x: u64 = 99;
        let mut vals = vec![0.0, -60.015, 0.1 + 0.2, -1e-9, 123_456_789.123, 5e15, -0.005, 1_680_000_000.125];
        for _ in 0..2000 {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            vals.push((x >> 11) as f64 / (1u64 << 53) as f64 * 2000.0 - 1000.0);
            vals.push(((x >> 20) % 200_000) as f64 / 1000.0 - 100.0);
        }
        for v in vals {
            for d in [2, 3] {
                let mut b = Vec::new();
                push_decimal(&mut b, v, d);
                let s = String::from_utf8(b).unwrap();
                assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{v} written as {s}");
            }
        }
    }

    #[test]
    fn macs_and_integers_are_written_like_display() {
        let mut b = Vec::new();
        push_mac(&mut b, &[0x00, 0x16, 0xEA, 0xAE, 0x3C, 0x30]);
        push_uint(&mut b, 0);
        push_uint(&mut b, u64::from(u32::MAX));
        assert_eq!(String::from_utf8(b).unwrap(), "00:16:EA:AE:3C:3004294967295");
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
