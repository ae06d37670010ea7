//! Compact reading records and their external merge sort.
//!
//! Matching needs each vehicle's readings in time order, and real logs are not in that
//! order (several RSUs' logs concatenated, retransmissions, shuffled exports). Instead of
//! a reorder buffer that must reject whatever arrives later than a guessed bound, the
//! matcher sorts: records are collected in a buffer of at most
//! [`MatchConfig::sort_buffer_records`](crate::MatchConfig::sort_buffer_records); a full
//! buffer is sorted and written to a temporary *run* file; at the end the runs (and the
//! last buffer) are merged. Memory is the buffer (40 bytes a record) plus a 64 KiB read
//! buffer per run, whatever the size or the order of the input; temporary disk is
//! 40 bytes a record. Input that fits in one buffer never touches the disk. The sorted
//! result can be merged (read back in order) more than once.
//!
//! The sort key is (vehicle, time, log kind, RSU, RSSI, origin). It is total — the
//! origin (file and line) is unique — so the merged order is a pure function of the set
//! of records: whatever the input order, the same stream comes out, and records with
//! equal values (exact duplicates) come out next to each other.
//!
//! # Ids in 8 bytes
//! A record carries its RSU as the index in the RSU table's sorted ids, which is already
//! in id order. A vehicle that is a MAC is its 48 bits. A vehicle that is a token is
//! interned (`Tokens`): the record carries the token's index of first appearance, which
//! does not follow the ids' order. The key therefore maps a token's index to its *rank*
//! among the tokens known when the buffer is sorted. A run only holds tokens known when
//! it was written, and adding tokens never changes the relative order of two known ones,
//! so every run is sorted consistently with the final ranks the merge uses: the merged
//! order is still the order of the ids, whatever order the records came in. The token
//! table grows with the number of distinct token vehicles, not with the records.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::{File, OpenOptions};
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use std::collections::BTreeMap;

use cv2x_rss_model::{MacAddress, VehicleId};

use crate::error::{Error, Result};

/// The size of one record, in memory and in a run file.
pub(crate) const RECORD_BYTES: usize = 40;

/// Bits of [`Rec::origin`] holding the line number.
pub(crate) const LINE_BITS: u32 = 40;

/// Log kind code of a vehicle-log (G_j) record.
pub(crate) const KIND_VEHICLE: u64 = 0;
/// Log kind code of an RSU-log (G_i) record.
pub(crate) const KIND_RSU: u64 = 1;

/// The bit of [`Rec::vehicle`] that marks a token (its low bits are the token's index).
pub(crate) const TOKEN_BIT: u64 = 1 << 63;

/// One reading, packed. The sort key is [`Rec::key`]; the derived order, used only to
/// break ties between equal keys (which do not occur: origins are unique), is never the
/// sort order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Rec {
    /// The vehicle: a MAC big-endian in the low 48 bits (so MACs order as their written
    /// `XX:XX:…` strings), or [`TOKEN_BIT`] | the token's index in [`Tokens`].
    pub vehicle: u64,
    /// The time, as an order-preserving key ([`f64_key`]).
    pub time: u64,
    /// Log kind in bits 32.., RSU id in bits 0..32.
    pub kind_rsu: u64,
    /// The RSSI, as an order-preserving key.
    pub rssi: u64,
    /// File index in bits 40.., 1-based line number in bits 0..40.
    pub origin: u64,
}

impl Rec {
    /// Packs a reading of the vehicle coded `vehicle` ([`Sorter::vehicle_code`]) and the
    /// RSU at index `rsu` of the RSU table's sorted ids. `time` and `rssi` must be finite
    /// with `-0.0` normalised to `+0.0` (the field parsers guarantee both).
    pub(crate) fn new(kind: u64, vehicle: u64, time: f64, rsu: u32, rssi: f64, origin: u64) -> Self {
        Rec { vehicle, time: f64_key(time), kind_rsu: (kind << 32) | u64::from(rsu), rssi: f64_key(rssi), origin }
    }

    /// The sort key, with token indices mapped to their ranks (`ranks[index]`).
    fn key(&self, ranks: &[u32]) -> [u64; 5] {
        let vehicle = if self.vehicle & TOKEN_BIT == 0 {
            self.vehicle
        } else {
            // Every token index of a record was interned before the ranks were taken.
            let index = usize::try_from(self.vehicle & !TOKEN_BIT).unwrap_or(usize::MAX);
            TOKEN_BIT | u64::from(ranks.get(index).copied().unwrap_or(u32::MAX))
        };
        [vehicle, self.time, self.kind_rsu, self.rssi, self.origin]
    }

    pub(crate) fn time_s(&self) -> f64 {
        key_f64(self.time)
    }

    pub(crate) fn rssi_dbm(&self) -> f64 {
        key_f64(self.rssi)
    }

    pub(crate) fn kind(&self) -> u64 {
        self.kind_rsu >> 32
    }

    pub(crate) fn rsu(&self) -> u32 {
        // The low 32 bits are the id by construction.
        (self.kind_rsu & 0xFFFF_FFFF) as u32
    }

    /// Whether two records carry the same values (they differ at most in origin).
    pub(crate) fn same_values(&self, o: &Rec) -> bool {
        self.vehicle == o.vehicle && self.time == o.time && self.kind_rsu == o.kind_rsu && self.rssi == o.rssi
    }

    fn to_bytes(self) -> [u8; RECORD_BYTES] {
        let mut b = [0u8; RECORD_BYTES];
        for (k, v) in [self.vehicle, self.time, self.kind_rsu, self.rssi, self.origin].into_iter().enumerate() {
            b[8 * k..8 * k + 8].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    fn from_bytes(b: &[u8; RECORD_BYTES]) -> Self {
        let w = |k: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[8 * k..8 * k + 8]);
            u64::from_le_bytes(a)
        };
        Rec { vehicle: w(0), time: w(1), kind_rsu: w(2), rssi: w(3), origin: w(4) }
    }
}

/// Packs file index and line into an origin.
pub(crate) fn origin(file: usize, line: u64) -> u64 {
    ((file as u64) << LINE_BITS) | line
}

/// The file index of an origin.
pub(crate) fn origin_file(origin: u64) -> usize {
    // File indices are checked to fit in 24 bits when a file is added.
    usize::try_from(origin >> LINE_BITS).unwrap_or(usize::MAX)
}

/// The line number of an origin.
pub(crate) fn origin_line(origin: u64) -> u64 {
    origin & ((1 << LINE_BITS) - 1)
}

/// An order-preserving `u64` key of a non-NaN `f64` (IEEE total order).
pub(crate) fn f64_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 { !b } else { b | (1 << 63) }
}

/// The inverse of [`f64_key`].
pub(crate) fn key_f64(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

const RUN_PATH: &str = "<temporary sort run>";

/// A temporary file, removed when dropped.
struct TempFile {
    path: PathBuf,
    file: File,
}

impl TempFile {
    fn create(dir: &Path) -> Result<Self> {
        static SEQ: AtomicU64 = AtomicU64::new(0);
        let pid = std::process::id();
        for _ in 0..100 {
            let n = SEQ.fetch_add(1, Ordering::Relaxed);
            let path = dir.join(format!("cv2x-data-match-{pid}-{n}.run"));
            match OpenOptions::new().read(true).write(true).create_new(true).open(&path) {
                Ok(file) => return Ok(TempFile { path, file }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(Error::io(format!("{RUN_PATH} in {}", dir.display()), e)),
            }
        }
        Err(Error::io(RUN_PATH, std::io::Error::other("could not create a unique temporary file")))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        // Best effort: a leftover run file is harmless and named after this process.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The vehicles that are not MACs, indexed by first appearance.
#[derive(Default)]
struct Tokens {
    index: BTreeMap<VehicleId, u32>,
    ids: Vec<VehicleId>,
}

impl Tokens {
    /// The index of `v`, interned on first sight; `None` past 2³² distinct tokens.
    fn intern(&mut self, v: VehicleId) -> Option<u32> {
        if let Some(&i) = self.index.get(&v) {
            return Some(i);
        }
        let i = u32::try_from(self.ids.len()).ok()?;
        self.index.insert(v, i);
        self.ids.push(v);
        Some(i)
    }

    /// `ranks[index]`: the position of each token in the order of the ids.
    fn ranks(&self) -> Vec<u32> {
        let mut ranks = vec![0; self.ids.len()];
        // Indices and ranks are below 2³² (`intern`).
        for (rank, &index) in self.index.values().enumerate() {
            ranks[index as usize] = rank as u32;
        }
        ranks
    }
}

/// Collects records and sorts them, spilling sorted runs to disk when the buffer fills.
pub(crate) struct Sorter {
    buf: Vec<Rec>,
    cap: usize,
    dir: PathBuf,
    runs: Vec<(TempFile, u64)>,
    tokens: Tokens,
}

impl Sorter {
    /// A sorter holding at most `cap` (≥ 1) records in memory, spilling into `dir`.
    pub(crate) fn new(cap: usize, dir: PathBuf) -> Self {
        Sorter { buf: Vec::new(), cap: cap.max(1), dir, runs: Vec::new(), tokens: Tokens::default() }
    }

    /// The code of vehicle `v` in a [`Rec`]: its MAC, or its interned token; `None` past
    /// 2³² distinct tokens.
    pub(crate) fn vehicle_code(&mut self, v: VehicleId) -> Option<u64> {
        match v.mac() {
            Some(MacAddress(m)) => Some(u64::from_be_bytes([0, 0, m[0], m[1], m[2], m[3], m[4], m[5]])),
            None => self.tokens.intern(v).map(|i| TOKEN_BIT | u64::from(i)),
        }
    }

    /// Adds a record.
    ///
    /// # Errors
    /// [`Error::Io`] if a run cannot be written.
    pub(crate) fn push(&mut self, r: Rec) -> Result<()> {
        if self.buf.len() == self.buf.capacity() {
            // Grow by doubling, but never past the configured capacity.
            let want = (2 * self.buf.len()).max(64).min(self.cap);
            self.buf.reserve_exact(want.saturating_sub(self.buf.len()));
        }
        self.buf.push(r);
        if self.buf.len() >= self.cap { self.spill() } else { Ok(()) }
    }

    /// Records held so far (in memory and on disk).
    #[cfg(test)]
    pub(crate) fn len(&self) -> u64 {
        self.runs.iter().map(|r| r.1).sum::<u64>() + self.buf.len() as u64
    }

    fn spill(&mut self) -> Result<()> {
        let ranks = self.tokens.ranks();
        self.buf.sort_unstable_by_key(|r| r.key(&ranks));
        let tmp = TempFile::create(&self.dir)?;
        {
            let mut w = BufWriter::with_capacity(1 << 16, &tmp.file);
            for r in &self.buf {
                w.write_all(&r.to_bytes()).map_err(|e| Error::io(RUN_PATH, e))?;
            }
            w.flush().map_err(|e| Error::io(RUN_PATH, e))?;
        }
        self.runs.push((tmp, self.buf.len() as u64));
        self.buf.clear();
        Ok(())
    }

    /// The number of runs written to disk so far.
    #[cfg(test)]
    pub(crate) fn runs(&self) -> usize {
        self.runs.len()
    }

    /// Sorts what is left; the result can be merged (read in order) any number of times.
    pub(crate) fn finish(mut self) -> Sorted {
        let ranks = self.tokens.ranks();
        self.buf.sort_unstable_by_key(|r| r.key(&ranks));
        Sorted {
            mem: std::mem::take(&mut self.buf),
            runs: std::mem::take(&mut self.runs),
            ranks,
            tokens: std::mem::take(&mut self.tokens.ids),
        }
    }
}

/// All records, sorted: the last in-memory buffer and the runs on disk.
pub(crate) struct Sorted {
    mem: Vec<Rec>,
    runs: Vec<(TempFile, u64)>,
    /// The final ranks of the tokens ([`Tokens::ranks`]).
    ranks: Vec<u32>,
    /// The tokens by index.
    tokens: Vec<VehicleId>,
}

impl Sorted {
    /// The vehicle a record's code stands for.
    pub(crate) fn vehicle(&self, code: u64) -> VehicleId {
        if code & TOKEN_BIT == 0 {
            let b = code.to_be_bytes();
            VehicleId::from(MacAddress([b[2], b[3], b[4], b[5], b[6], b[7]]))
        } else {
            // Every token code was interned into `tokens`; `simulated(0)` is unreachable.
            usize::try_from(code & !TOKEN_BIT)
                .ok()
                .and_then(|i| self.tokens.get(i).copied())
                .unwrap_or_else(|| VehicleId::simulated(0))
        }
    }

    /// A fresh merged stream of all records in key order.
    ///
    /// # Errors
    /// [`Error::Io`] if a run cannot be rewound or read.
    pub(crate) fn merge(&self) -> Result<Merged<'_>> {
        let mut runs = Vec::with_capacity(self.runs.len());
        for (tmp, len) in &self.runs {
            let mut f = &tmp.file;
            f.seek(SeekFrom::Start(0)).map_err(|e| Error::io(RUN_PATH, e))?;
            runs.push(RunReader { reader: BufReader::with_capacity(1 << 16, f), left: *len });
        }
        let mut m = Merged { mem: self.mem.iter(), runs, heap: BinaryHeap::new(), ranks: &self.ranks };
        if !m.runs.is_empty() {
            for k in 0..m.runs.len() {
                if let Some(r) = m.runs[k].next()? {
                    m.heap.push(Reverse((r.key(m.ranks), k, r)));
                }
            }
            if let Some(r) = m.mem.next() {
                m.heap.push(Reverse((r.key(m.ranks), m.runs.len(), *r)));
            }
        }
        Ok(m)
    }
}

/// One run being read back.
struct RunReader<'a> {
    reader: BufReader<&'a File>,
    left: u64,
}

impl RunReader<'_> {
    fn next(&mut self) -> Result<Option<Rec>> {
        if self.left == 0 {
            return Ok(None);
        }
        let mut b = [0u8; RECORD_BYTES];
        self.reader.read_exact(&mut b).map_err(|e| Error::io(RUN_PATH, e))?;
        self.left -= 1;
        Ok(Some(Rec::from_bytes(&b)))
    }
}

/// The merged, sorted stream of all records.
pub(crate) struct Merged<'a> {
    mem: std::slice::Iter<'a, Rec>,
    runs: Vec<RunReader<'a>>,
    /// (key, source, record): source `runs.len()` is the in-memory buffer.
    heap: BinaryHeap<Reverse<([u64; 5], usize, Rec)>>,
    ranks: &'a [u32],
}

impl Merged<'_> {
    /// The next record in key order.
    ///
    /// # Errors
    /// [`Error::Io`] if a run cannot be read.
    pub(crate) fn next(&mut self) -> Result<Option<Rec>> {
        if self.runs.is_empty() {
            // Everything fit in memory: no merge needed.
            return Ok(self.mem.next().copied());
        }
        // Replace the smallest entry by the next record of its source in place: one
        // sift instead of a pop and a push.
        let Some(mut top) = self.heap.peek_mut() else { return Ok(None) };
        let Reverse((_, k, r)) = *top;
        let next = if k == self.runs.len() { self.mem.next().copied() } else { self.runs[k].next()? };
        match next {
            Some(n) => *top = Reverse((n.key(self.ranks), k, n)),
            None => {
                std::collections::binary_heap::PeekMut::pop(top);
            }
        }
        Ok(Some(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_keys_preserve_order_and_round_trip() {
        let vals = [f64::NEG_INFINITY, -1e300, -60.5, -1e-300, 0.0, 1e-300, 3.25, 1e300, f64::INFINITY];
        for w in vals.windows(2) {
            assert!(f64_key(w[0]) < f64_key(w[1]), "{} < {}", w[0], w[1]);
        }
        for v in vals {
            assert_eq!(key_f64(f64_key(v)).to_bits(), v.to_bits());
        }
    }

    /// The code of the MAC `02:00:00:00:00:0b`, as [`Sorter::vehicle_code`] makes it.
    fn mac_code(last: u8) -> u64 {
        u64::from_be_bytes([0, 0, 2, 0, 0, 0, 0, last])
    }

    #[test]
    fn records_round_trip_through_their_fields_and_bytes() {
        let r = Rec::new(KIND_RSU, mac_code(9), -12.5, 4_000_000_000, -71.25, origin(3, 1234));
        assert_eq!(r.vehicle, mac_code(9));
        assert_eq!(r.time_s().to_bits(), (-12.5f64).to_bits());
        assert_eq!(r.rssi_dbm().to_bits(), (-71.25f64).to_bits());
        assert_eq!((r.kind(), r.rsu()), (KIND_RSU, 4_000_000_000));
        assert_eq!((origin_file(r.origin), origin_line(r.origin)), (3, 1234));
        assert_eq!(Rec::from_bytes(&r.to_bytes()), r);
    }

    #[test]
    fn vehicle_codes_decode_to_their_vehicles() {
        let mut s = Sorter::new(4, std::env::temp_dir());
        let mac = VehicleId::simulated(11);
        let tok = VehicleId::new("obu-7").unwrap();
        let (a, b) = (s.vehicle_code(mac).unwrap(), s.vehicle_code(tok).unwrap());
        assert_eq!(a & TOKEN_BIT, 0);
        assert_eq!(b, TOKEN_BIT, "the first token is index 0");
        assert_eq!(s.vehicle_code(tok), Some(b), "interned once");
        let sorted = s.finish();
        assert_eq!((sorted.vehicle(a), sorted.vehicle(b)), (mac, tok));
    }

    #[test]
    fn the_order_is_vehicle_then_time_then_kind() {
        let a = Rec::new(KIND_RSU, mac_code(1), 5.0, 1, -60.0, 9);
        let b = Rec::new(KIND_VEHICLE, mac_code(1), 6.0, 0, -70.0, 1);
        let c = Rec::new(KIND_VEHICLE, mac_code(2), -1.0, 0, -70.0, 1);
        let d = Rec::new(KIND_VEHICLE, mac_code(1), 5.0, 7, -50.0, 2);
        let mut v = vec![c, b, a, d];
        v.sort_unstable_by_key(|r| r.key(&[]));
        assert_eq!(v, vec![d, a, b, c]);
    }

    /// Records of MAC and token vehicles in a scrambled order (tokens first seen in an
    /// order unrelated to their ids), values repeating.
    fn pseudo_random_records(s: &mut Sorter, n: u64) -> Vec<Rec> {
        let vehicles: Vec<VehicleId> = ["zeta", "10", "obu-3", "2", "alpha"]
            .iter()
            .map(|t| VehicleId::new(t).unwrap())
            .chain((1..=3).map(VehicleId::simulated))
            .collect();
        // A fixed linear congruential sequence.
        let mut x: u64 = 12345;
        (0..n)
            .map(|i| {
                x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                let v = s.vehicle_code(vehicles[((x >> 58) % vehicles.len() as u64) as usize]).unwrap();
                let t = ((x >> 20) % 1000) as f64 / 10.0;
                Rec::new((x >> 10) & 1, v, t, ((x >> 30) % 7) as u32, -(((x >> 40) % 50) as f64), origin(0, i + 2))
            })
            .collect()
    }

    fn drain(mut m: Merged<'_>) -> Vec<Rec> {
        let mut out = Vec::new();
        while let Some(r) = m.next().unwrap() {
            out.push(r);
        }
        out
    }

    #[test]
    fn spilled_runs_merge_into_the_order_of_the_ids() {
        for cap in [1, 7, 64, 999, 1000, 5000] {
            let mut s = Sorter::new(cap, std::env::temp_dir());
            let recs = pseudo_random_records(&mut s, 1000);
            for r in &recs {
                s.push(*r).unwrap();
            }
            assert_eq!(s.len(), 1000);
            let runs = s.runs();
            assert_eq!(runs, if cap <= 1000 { 1000 / cap } else { 0 }, "cap {cap}");
            let sorted = s.finish();
            // The independent order: by the decoded ids (VehicleId's own order), then the
            // other fields.
            let mut want = recs.clone();
            want.sort_by_key(|r| (sorted.vehicle(r.vehicle), r.time, r.kind_rsu, r.rssi, r.origin));
            assert_eq!(drain(sorted.merge().unwrap()), want, "cap {cap}");
            assert_eq!(drain(sorted.merge().unwrap()), want, "cap {cap}, merged a second time");
        }
    }

    #[test]
    fn run_files_are_removed_when_done() {
        let dir = std::env::temp_dir().join(format!("cv2x-dm-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut s = Sorter::new(10, dir.clone());
        for r in pseudo_random_records(&mut s, 35) {
            s.push(r).unwrap();
        }
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 3);
        let sorted = s.finish();
        assert_eq!(drain(sorted.merge().unwrap()).len(), 35);
        drop(sorted);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        std::fs::remove_dir(&dir).unwrap();
    }
}
