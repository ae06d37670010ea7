//! The matcher: reads the logs, accounts for every record, and groups readings into
//! one snapshot per vehicle per instant (the paper's G_ij, Eq. 3).
//!
//! # The matching rules
//!
//! **Readings.** A vehicle-log (G_j) record `(mac, timestamp, rsu, rssi)` and an
//! RSU-log (G_i) record `(rsu, mac, timestamp, rssi)` both say "vehicle `mac` and RSU
//! `rsu` heard each other at `timestamp` with `rssi`". Both kinds are pooled per vehicle.
//!
//! **Instants (windows).** A vehicle's readings are taken in time order. A window opens
//! at the first reading not yet in a window, at time `a`:
//! - if a vehicle-log reading falls in `[a, a + tolerance]`, the earliest one, at `v`,
//!   is the window's *instant*, and the window extends to `v + tolerance`;
//! - otherwise the instant is `a` and the window ends at `a + tolerance`.
//!
//! The window holds every reading of the vehicle up to its end; the next reading after
//! the end opens the next window. (RSU-log times are first corrected for the RSU's
//! clock offset, see below.) The vehicle clock is the reference (RSU clocks may be
//! a few ms off, early or late), which is why a G_j time is preferred as the instant.
//! The rule has two properties the tests check: windows never span more than twice the
//! tolerance (no chaining of a dense stream into one giant snapshot), and consecutive
//! instants are more than the tolerance apart, so matching the matcher's own output
//! again gives the same snapshots (idempotence). Choose a tolerance below half the
//! sampling interval (the default, 50 ms, suits the paper's Δt = 0.1 s) and above the
//! clock offsets between RSUs and vehicles.
//!
//! **RSU clocks.** RSU clocks may be a few ms off the vehicles' (SPEC §3). Before
//! matching, each RSU's offset is estimated from the links both logs hold: a first pass
//! forms the windows above on the raw times, and for every window in which RSU i's link
//! is in both logs, (earliest G_i time − earliest G_j time) of that link is a sample;
//! the offset is the mean of the samples, rounded to the microsecond. The second pass
//! subtracts it from RSU i's G_i times (rounding the result to the microsecond), then
//! forms the windows on the corrected times. So an instant only the RSU log heard still
//! gets a vehicle-clock time. An RSU that never shares a window with the vehicle log is
//! not corrected. The offsets are in the report ([`Report::rsu_clock_offsets`]);
//! [`MatchConfig::correct_rsu_clocks`] turns this off. Offsets must be well below the
//! tolerance for pairs to fall in one window.
//!
//! **One reading per RSU and instant.** Within a window, the readings of one RSU are
//! merged: the vehicle-log values are averaged (arithmetic mean in dB), the RSU-log values
//! likewise, and if both logs have the link the reading is the mean of the two means,
//! `(g_j + g_i)/2`. With one value per log this is exactly the simulator's rule. The
//! first record of each (RSU, log) group counts as *used*, the others as *merged*.
//! Means are summed in ascending order of the values, so the result does not depend on
//! the input order.
//!
//! **Exact duplicates.** A record with the same log kind, MAC, RSU, timestamp and RSSI
//! (as parsed values: `-60.50` equals `-60.5`, `02-00-…` equals `02:00:…`) as another
//! record is rejected as [`RejectReason::ExactDuplicate`], naming the copy it repeats;
//! the copy kept is the one first in (file, line) order. A duplicate would otherwise
//! weigh twice in a mean.
//!
//! **Output.** Snapshots come out sorted by (MAC, instant) — so per vehicle in time
//! order — with readings sorted by RSU id. A snapshot with fewer than three RSUs is
//! kept ([`Snapshot::is_locatable`] is false): a tracker predicts through it.
//!
//! # Memory
//! The readings go through an external merge sort ([`crate::sort`]): memory is bounded
//! by [`MatchConfig::sort_buffer_records`] (40 bytes a record; the default 1 Mi records
//! is 40 MiB), plus the current window and the few records within the largest clock
//! offset of it, whatever the size or the order of the input. The sorted runs are read
//! twice (clock offsets, then matching). Beacons are kept in memory (the C-RSU stage
//! needs all of them at once), 32 bytes each.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use cv2x_formats::time::{MAX_PLAUSIBLE_SECONDS, TimeUnit};
use cv2x_formats::{FieldError, FieldErrorKind, LogFields, LogKind, LogReader, LogRow, RsuTable};
use cv2x_rss_model::{Beacon, Reading, RsuId, Snapshot, param};

pub use cv2x_formats::{MatchedSnapshot, Sources};

pub use crate::clock::ClockOffset;

use crate::clock::{corrected_time, estimate_clock_offsets};
use crate::error::{Error, Result};
use crate::rejections::RejectionLog;
use crate::report::{FileReport, RejectReason, Report};
use crate::sort::{
    KIND_RSU, KIND_VEHICLE, LINE_BITS, Rec, Sorted, Sorter, f64_key, key_f64, origin, origin_file, origin_line,
};
use crate::window::{Window, Windower};

/// The times of one file against [`MAX_PLAUSIBLE_SECONDS`].
#[derive(Debug, Default)]
struct UnitCheck {
    plausible: u64,
    first_implausible: Option<(u64, f64)>,
}

impl UnitCheck {
    /// Whether `time_s` (of line `line`) cannot be seconds; counts it either way.
    fn implausible(&mut self, time_s: f64, line: u64) -> bool {
        if time_s.abs() < MAX_PLAUSIBLE_SECONDS {
            self.plausible += 1;
            false
        } else {
            self.first_implausible.get_or_insert((line, time_s));
            true
        }
    }
}

/// Options of a matching run. `MatchConfig::default()` gives the documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchConfig {
    /// The matching tolerance (s): see the module documentation for how windows form.
    /// Default 0.050 s.
    pub tolerance_s: f64,
    /// Accepted RSSI values (dBm), inclusive. Default −150 ‥ 0 dBm: a C-V2X receiver's
    /// sensitivity is about −100 dBm, and at 5.9 GHz even 1 m of free space costs 48 dB,
    /// so a 23 dBm transmitter is received below −25 dBm; values outside the default
    /// are sentinels (`127`, `-9999`) or corruption.
    pub rssi_range_dbm: (f64, f64),
    /// Records held in memory before a sorted run is written to disk (≥ 1).
    /// Default 2²⁰ (40 MiB).
    pub sort_buffer_records: usize,
    /// Where sorted runs are written. Default: [`std::env::temp_dir`].
    pub temp_dir: Option<PathBuf>,
    /// How many rejections the report lists one by one (all are counted). Default 1000.
    pub max_listed_rejections: usize,
    /// Estimate each RSU's clock offset from readings both logs hold and correct its
    /// RSU-log times before matching (see the module documentation). Default true.
    pub correct_rsu_clocks: bool,
    /// The unit of the logs' numeric timestamps (ISO-8601 times are absolute). Default
    /// seconds; a numeric timestamp read as seconds beyond
    /// [`MAX_PLAUSIBLE_SECONDS`] (Unix
    /// milliseconds or nanoseconds) is rejected, and a file whose times all look like
    /// another unit stops the run with [`Error::TimeUnit`].
    pub time_unit: TimeUnit,
}

impl Default for MatchConfig {
    fn default() -> Self {
        MatchConfig {
            tolerance_s: 0.050,
            rssi_range_dbm: (-150.0, 0.0),
            sort_buffer_records: 1 << 20,
            temp_dir: None,
            max_listed_rejections: 1000,
            correct_rsu_clocks: true,
            time_unit: TimeUnit::Seconds,
        }
    }
}

impl MatchConfig {
    /// Checks the options.
    ///
    /// # Errors
    /// [`Error::Model`] ([`cv2x_rss_model::Error::InvalidParameter`]) for a tolerance
    /// that is not a finite number > 0 (a zero tolerance would never merge the two
    /// logs' readings of one instant), a non-finite or empty RSSI range, or a zero sort buffer.
    pub fn validate(&self) -> Result<()> {
        param::positive("tolerance_s", self.tolerance_s)?;
        let (lo, hi) = self.rssi_range_dbm;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            let value = format!("({lo}, {hi})");
            return Err(
                cv2x_rss_model::Error::invalid_text("rssi_range_dbm", value, "must be finite with min ≤ max").into()
            );
        }
        param::at_least("sort_buffer_records", self.sort_buffer_records, 1)?;
        Ok(())
    }
}

/// What [`Matcher::finish`] returns besides the snapshots.
#[derive(Debug, Clone, PartialEq)]
pub struct Finished {
    /// The beacons, sorted by (receiver, sender, time, RSSI).
    pub beacons: Vec<Beacon>,
    /// The account of every record.
    pub report: Report,
}

/// The streaming matcher. Add logs with the `add_*` methods (any number of each kind, in
/// any order), then call [`Matcher::finish`].
///
/// # Examples
/// ```
/// use cv2x_data_match::{MatchConfig, Matcher, RsuTable};
///
/// let rsus = RsuTable::from_reader("rsu,x,y\n1,0,0\n2,60,0\n".as_bytes(), "rsus.csv")?;
/// let mut m = Matcher::new(&rsus, MatchConfig::default())?;
/// m.add_vehicle_log("mac,timestamp,rsu,rssi\n02:00:00:00:00:01,0.100,1,-61.00\n".as_bytes(), "v.csv")?;
/// m.add_rsu_log("rsu,mac,timestamp,rssi\n1,02:00:00:00:00:01,0.103,-63.00\n2,02:00:00:00:00:01,0.098,-70.5\n".as_bytes(), "r.csv")?;
/// let mut snapshots = Vec::new();
/// let done = m.finish(|s| { snapshots.push(s); Ok(()) })?;
/// assert_eq!(snapshots.len(), 1);
/// let s = &snapshots[0].snapshot;
/// assert_eq!(s.time_s, 0.100); // the vehicle clock's time
/// assert_eq!(s.readings[0].rssi_dbm, -62.0); // (−61 − 63)/2
/// assert_eq!(s.readings[1].rssi_dbm, -70.5);
/// assert!(done.report.is_clean());
/// # Ok::<(), cv2x_data_match::Error>(())
/// ```
pub struct Matcher {
    config: MatchConfig,
    ids: Vec<RsuId>,
    /// Each RSU's receive offset (dB, by index in `ids`; 0 if the table gives none),
    /// subtracted from what that RSU measures.
    rx_offsets_db: Vec<f64>,
    sorter: Sorter,
    files: Vec<FileReport>,
    log: RejectionLog,
    beacons: Vec<(Beacon, u64)>,
}

impl std::fmt::Debug for Matcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Matcher")
            .field("config", &self.config)
            .field("rsus", &self.ids.len())
            .field("files", &self.files)
            .finish_non_exhaustive()
    }
}

impl Matcher {
    /// A matcher for the RSUs of `rsus`.
    ///
    /// # Errors
    /// [`Error::Model`] if `config` is invalid (see [`MatchConfig::validate`]).
    pub fn new(rsus: &RsuTable, config: MatchConfig) -> Result<Self> {
        config.validate()?;
        let dir = config.temp_dir.clone().unwrap_or_else(std::env::temp_dir);
        Ok(Matcher {
            sorter: Sorter::new(config.sort_buffer_records, dir),
            ids: rsus.sorted_ids(),
            rx_offsets_db: rsus.sorted_ids().into_iter().map(|id| rsus.rx_offset_db(id)).collect(),
            files: Vec::new(),
            log: RejectionLog {
                listed: Vec::new(),
                not_listed: 0,
                max_listed: config.max_listed_rejections,
                sink: None,
            },
            beacons: Vec::new(),
            config,
        })
    }

    /// Also writes every rejection, as it is found, to `out` as CSV with the header
    /// `file,line,reason,detail` (the listing in the report is capped; this is not).
    /// `name` names `out` in error messages.
    ///
    /// # Errors
    /// [`Error::Io`] if the header cannot be written.
    pub fn log_rejections_to(&mut self, out: impl Write + Send + 'static, name: &str) -> Result<()> {
        let mut w = Box::new(out) as Box<dyn Write + Send>;
        w.write_all(b"file,line,reason,detail\n").map_err(|e| Error::io(name, e))?;
        self.log.sink = Some((w, name.to_owned()));
        Ok(())
    }

    /// Adds a vehicle log G_j (`mac,timestamp,rsu,rssi`); `path` names it in the report.
    ///
    /// # Errors
    /// [`Error::Format`] (the file cannot be read, has no header, lacks a column or
    /// repeats one), [`Error::TooLarge`]. Bad records are not errors: they are rejected
    /// and counted in the report.
    pub fn add_vehicle_log(&mut self, reader: impl Read, path: &str) -> Result<()> {
        self.add_readings(LogKind::VehicleLog, reader, path)
    }

    /// Adds an RSU log G_i (`rsu,mac,timestamp,rssi`). As [`Matcher::add_vehicle_log`].
    ///
    /// # Errors
    /// As [`Matcher::add_vehicle_log`].
    pub fn add_rsu_log(&mut self, reader: impl Read, path: &str) -> Result<()> {
        self.add_readings(LogKind::RsuLog, reader, path)
    }

    /// Adds a beacon log (`receiver,sender,timestamp,rssi`). As
    /// [`Matcher::add_vehicle_log`].
    ///
    /// # Errors
    /// As [`Matcher::add_vehicle_log`].
    pub fn add_beacon_log(&mut self, reader: impl Read, path: &str) -> Result<()> {
        let (mut log, file) = self.open(LogKind::Beacons, reader, path)?;
        let mut units = UnitCheck::default();
        while let Some(row) = log.next_row()? {
            let Some((line, rec)) = counted(row, &mut self.files[file], path)? else { continue };
            match rec.map_err(rejection).and_then(|f| self.beacon(&f)) {
                Ok(b) if units.implausible(b.time_s, line) => {
                    let detail = self.implausible_detail(b.time_s);
                    self.log.reject(&mut self.files[file], line, RejectReason::UnparsableTimestamp, detail)?;
                }
                Ok(b) => self.beacons.push((b, origin(file, line))),
                Err((reason, detail)) => self.log.reject(&mut self.files[file], line, reason, detail)?,
            }
        }
        self.check_units(&units, path)
    }

    /// Parses and checks a beacon record, in the order of [`RejectReason`].
    fn beacon(&self, f: &LogFields<'_>) -> std::result::Result<Beacon, (RejectReason, String)> {
        let time_s = f.timestamp_in(self.config.time_unit).map_err(rejection)?;
        let (receiver_index, receiver) = self.known(f.receiver(), "receiver")?;
        let (_, sender) = self.known(f.sender(), "sender")?;
        if receiver == sender {
            return Err((RejectReason::SelfBeacon, format!("receiver = sender = {receiver}")));
        }
        // The receiving RSU measured the beacon: its receive offset out.
        let rssi_dbm = normalised(self.rssi(f.rssi())? - self.rx_offset(receiver_index));
        Ok(Beacon { receiver, sender, time_s, rssi_dbm })
    }

    /// The receive offset of the RSU at `index` of the table's sorted ids (dB).
    fn rx_offset(&self, index: u32) -> f64 {
        self.rx_offsets_db.get(index as usize).copied().unwrap_or(0.0)
    }

    /// Adds a log file of the given kind, opened from `path`.
    ///
    /// # Errors
    /// As [`Matcher::add_vehicle_log`].
    pub fn add_path(&mut self, kind: LogKind, path: &Path) -> Result<()> {
        let name = path.display().to_string();
        // No BufReader: the line reader reads into its own 64 KiB buffer.
        let f = std::fs::File::open(path).map_err(|e| cv2x_formats::Error::io(&name, e))?;
        match kind {
            LogKind::VehicleLog => self.add_vehicle_log(f, &name),
            LogKind::RsuLog => self.add_rsu_log(f, &name),
            LogKind::Beacons => self.add_beacon_log(f, &name),
        }
    }

    /// Opens a log: reads the header, finds the columns, registers the file.
    fn open<R: Read>(&mut self, kind: LogKind, reader: R, path: &str) -> Result<(LogReader<R>, usize)> {
        let file = self.files.len();
        if file >= 1 << (64 - LINE_BITS) {
            return Err(Error::TooLarge { path: path.to_owned(), what: "number of input files" });
        }
        let log = LogReader::open(kind, reader, path)?;
        let mut report = FileReport::new(path, kind);
        report.ignored_columns = log.ignored_columns().to_vec();
        report.blank_lines = log.header_line() - 1;
        self.files.push(report);
        Ok((log, file))
    }

    fn add_readings(&mut self, kind: LogKind, reader: impl Read, path: &str) -> Result<()> {
        let (mut log, file) = self.open(kind, reader, path)?;
        let code = if kind == LogKind::RsuLog { KIND_RSU } else { KIND_VEHICLE };
        let mut units = UnitCheck::default();
        while let Some(row) = log.next_row()? {
            let Some((line, rec)) = counted(row, &mut self.files[file], path)? else { continue };
            let parsed = rec.map_err(rejection).and_then(|f| self.reading(&f, code, origin(file, line)));
            let parsed = match parsed {
                Ok(None) => {
                    return Err(Error::TooLarge { path: path.to_owned(), what: "number of distinct vehicle tokens" });
                }
                Ok(Some(r)) => Ok(r),
                Err(e) => Err(e),
            };
            match parsed {
                Ok(r) if units.implausible(r.time_s(), line) => {
                    let detail = self.implausible_detail(r.time_s());
                    self.log.reject(&mut self.files[file], line, RejectReason::UnparsableTimestamp, detail)?;
                }
                Ok(r) => self.sorter.push(r)?,
                Err((reason, detail)) => self.log.reject(&mut self.files[file], line, reason, detail)?,
            }
        }
        self.check_units(&units, path)
    }

    /// Parses and checks a vehicle- or RSU-log record, in the order of [`RejectReason`];
    /// `Ok(None)` past 2³² distinct vehicle tokens.
    fn reading(
        &mut self,
        f: &LogFields<'_>,
        code: u64,
        origin: u64,
    ) -> std::result::Result<Option<Rec>, (RejectReason, String)> {
        let vehicle = f.vehicle().map_err(rejection)?;
        let time = f.timestamp_in(self.config.time_unit).map_err(rejection)?;
        let (rsu, _) = self.known(f.rsu(), "rsu")?;
        let mut rssi = self.rssi(f.rssi())?;
        if code == KIND_RSU {
            // The RSU measured this reading: its receive offset out (the range check
            // above is on the value as logged).
            rssi = normalised(rssi - self.rx_offset(rsu));
        }
        Ok(self.sorter.vehicle_code(vehicle).map(|v| Rec::new(code, v, time, rsu, rssi, origin)))
    }

    /// Why a time that cannot be seconds is rejected, with the likely unit.
    fn implausible_detail(&self, time_s: f64) -> String {
        let raw = cv2x_rss_model::error::readable(time_s * self.config.time_unit.per_second());
        match self.guess(time_s) {
            Some(g) => {
                format!("timestamp = {raw} cannot be {} (after the year 5138): Unix {g}?", self.config.time_unit)
            }
            None => format!("timestamp = {raw} cannot be {} (after the year 5138)", self.config.time_unit),
        }
    }

    /// The unit a time that cannot be in the configured one most likely has.
    fn guess(&self, time_s: f64) -> Option<TimeUnit> {
        TimeUnit::guess(time_s).map(|g| {
            // Relative to the unit given: ms read as s, ns read as ms, …
            let factor = g.per_second() * self.config.time_unit.per_second();
            TimeUnit::ALL.into_iter().find(|u| (u.per_second() - factor).abs() < 0.5).unwrap_or(g)
        })
    }

    /// Stops the run when a file's times are all beyond the plausible range and look
    /// like another unit (Unix milliseconds or nanoseconds read as seconds): matched as
    /// they are, its readings would be 1000 times too far apart to merge. A few such
    /// times among plausible ones are only rejected (`unparsable timestamp`).
    fn check_units(&self, units: &UnitCheck, path: &str) -> Result<()> {
        let Some((line, time_s)) = units.first_implausible else { return Ok(()) };
        let guess = self.guess(time_s);
        if units.plausible > 0 || guess.is_none() {
            return Ok(());
        }
        Err(Error::TimeUnit {
            path: path.to_owned(),
            line,
            value: cv2x_rss_model::error::readable(time_s * self.config.time_unit.per_second()),
            unit: self.config.time_unit,
            guess,
        })
    }

    /// An RSU id field that parsed, if the RSU is in the table: its index in the table's
    /// sorted ids (the record's compact, order-preserving code) and the id.
    fn known(
        &self,
        id: std::result::Result<RsuId, FieldError>,
        name: &str,
    ) -> std::result::Result<(u32, RsuId), (RejectReason, String)> {
        let id = id.map_err(rejection)?;
        match self.ids.binary_search(&id) {
            // The table has at most as many RSUs as `u32` (its ids were numbers before).
            Ok(index) => Ok((u32::try_from(index).unwrap_or(u32::MAX), id)),
            Err(_) => Err((RejectReason::UnknownRsu, format!("{name} = {id} is not in the RSU table"))),
        }
    }

    /// The id of the RSU at `index` of the table's sorted ids.
    fn rsu_at(&self, index: u32) -> RsuId {
        // Indices come from `known`; the fallback is unreachable.
        self.ids.get(index as usize).copied().unwrap_or_else(|| RsuId::from(index))
    }

    /// An RSSI field that parsed, if it is within the accepted range.
    fn rssi(&self, v: std::result::Result<f64, FieldError>) -> std::result::Result<f64, (RejectReason, String)> {
        let v = v.map_err(rejection)?;
        let (lo, hi) = self.config.rssi_range_dbm;
        if !(lo..=hi).contains(&v) {
            return Err((RejectReason::RssiOutOfRange, format!("rssi = {v} dBm is outside [{lo}, {hi}]")));
        }
        Ok(v)
    }

    /// Sorts and matches everything added, passing each snapshot to `sink` in
    /// (MAC, time) order, and returns the beacons and the report.
    ///
    /// # Errors
    /// [`Error::Io`] if a temporary sort run cannot be read, or the rejection log
    /// cannot be written; any error `sink` returns (matching stops there).
    pub fn finish(mut self, mut sink: impl FnMut(MatchedSnapshot) -> Result<()>) -> Result<Finished> {
        let mut stats = Stats::default();
        let sorted = std::mem::replace(&mut self.sorter, Sorter::new(1, PathBuf::new())).finish();
        let offsets = if self.config.correct_rsu_clocks {
            estimate_clock_offsets(&sorted, &self.ids, self.config.tolerance_s)?
        } else {
            Vec::new()
        };
        self.match_stream(&sorted, &offsets, &mut sink, &mut stats)?;
        drop(sorted);
        let beacons = self.finish_beacons()?;
        if let Some((w, name)) = &mut self.log.sink {
            w.flush().map_err(|e| Error::io(name.as_str(), e))?;
        }
        let mut rejected_by_reason = BTreeMap::new();
        for f in &self.files {
            for (r, n) in &f.rejected_by_reason {
                *rejected_by_reason.entry(*r).or_insert(0) += n;
            }
        }
        let report = Report {
            tolerance_s: self.config.tolerance_s,
            files: self.files,
            rejected_by_reason,
            rejections: self.log.listed,
            rejections_not_listed: self.log.not_listed,
            snapshots: stats.snapshots,
            locatable_snapshots: stats.locatable,
            readings: stats.readings,
            beacons: beacons.len() as u64,
            rsu_clock_offsets: offsets,
        };
        Ok(Finished { beacons, report })
    }

    /// [`Matcher::finish`], collecting the snapshots.
    ///
    /// # Errors
    /// As [`Matcher::finish`].
    pub fn finish_collect(self) -> Result<(Vec<MatchedSnapshot>, Finished)> {
        let mut out = Vec::new();
        let done = self.finish(|s| {
            out.push(s);
            Ok(())
        })?;
        Ok((out, done))
    }

    /// The matching pass: exact duplicates out, RSU-log times corrected, windows over
    /// the (corrected) time order, one snapshot per window.
    fn match_stream(
        &mut self,
        sorted: &Sorted,
        offsets: &[ClockOffset],
        sink: &mut impl FnMut(MatchedSnapshot) -> Result<()>,
        stats: &mut Stats,
    ) -> Result<()> {
        let mut merged = sorted.merge()?;
        let shift: BTreeMap<u32, f64> = offsets
            .iter()
            .filter_map(|o| {
                self.ids.binary_search(&o.rsu).ok().map(|i| (u32::try_from(i).unwrap_or(u32::MAX), o.offset_s))
            })
            .collect();
        // Corrected times move by at most this much, so a record can be released from
        // the reorder heap once the raw stream is this far past it (plus 1 ms of slack
        // for the microsecond rounding).
        let horizon = offsets.iter().map(|o| o.offset_s.abs()).fold(0.0, f64::max) + 1e-3;
        // Records waiting for their corrected time to be final, sorted by (corrected
        // time key, record). Corrections are a few ms, so it holds a handful.
        let mut pending: VecDeque<(u64, Rec)> = VecDeque::new();
        let mut windows = Windower::new(self.config.tolerance_s);
        // The first copy of the current run of equal-valued records.
        let mut prev: Option<Rec> = None;
        while let Some(r) = merged.next()? {
            if let Some(p) = prev
                && p.same_values(&r)
            {
                let detail =
                    format!("same values as {}:{}", self.files[origin_file(p.origin)].path, origin_line(p.origin));
                let file = origin_file(r.origin);
                self.log.reject(&mut self.files[file], origin_line(r.origin), RejectReason::ExactDuplicate, detail)?;
                continue;
            }
            if prev.is_some_and(|p| p.vehicle != r.vehicle) {
                while let Some((k, q)) = pending.pop_front() {
                    windows.push(q, key_f64(k), &mut |w| self.emit(w, sorted, sink, stats))?;
                }
            }
            prev = Some(r);
            if shift.is_empty() {
                windows.push(r, r.time_s(), &mut |w| self.emit(w, sorted, sink, stats))?;
                continue;
            }
            // Insert in order, searching from the back (the input is nearly sorted).
            let entry = (f64_key(corrected_time(&r, &shift)), r);
            let mut at = pending.len();
            while at > 0 && pending[at - 1] > entry {
                at -= 1;
            }
            pending.insert(at, entry);
            let release = r.time_s() - horizon;
            while pending.front().is_some_and(|(k, _)| key_f64(*k) < release) {
                if let Some((k, q)) = pending.pop_front() {
                    windows.push(q, key_f64(k), &mut |w| self.emit(w, sorted, sink, stats))?;
                }
            }
        }
        while let Some((k, q)) = pending.pop_front() {
            windows.push(q, key_f64(k), &mut |w| self.emit(w, sorted, sink, stats))?;
        }
        windows.finish(&mut |w| self.emit(w, sorted, sink, stats))
    }

    /// Merges a closed window into a snapshot and passes it on.
    fn emit(
        &mut self,
        w: &mut Window,
        sorted: &Sorted,
        sink: &mut impl FnMut(MatchedSnapshot) -> Result<()>,
        stats: &mut Stats,
    ) -> Result<()> {
        // Group by RSU, then log kind; values ascending; origin last, so that which
        // record counts as "used" is deterministic.
        w.items.sort_unstable_by_key(|(r, _)| (r.rsu(), r.kind(), r.rssi, r.origin));
        let mut readings = Vec::new();
        let mut sources = Vec::new();
        let items = &w.items;
        let mut i = 0;
        while i < items.len() {
            let rsu = items[i].0.rsu();
            let group_start = i;
            let mut means = [None::<f64>; 2];
            while i < items.len() && items[i].0.rsu() == rsu {
                let kind = items[i].0.kind();
                let (mut sum, mut n) = (0.0, 0u32);
                let mut first = true;
                while i < items.len() && items[i].0.rsu() == rsu && items[i].0.kind() == kind {
                    sum += items[i].0.rssi_dbm();
                    n += 1;
                    let f = &mut self.files[origin_file(items[i].0.origin)];
                    if first {
                        f.used += 1
                    } else {
                        f.merged += 1
                    }
                    first = false;
                    i += 1;
                }
                means[usize::from(kind == KIND_RSU)] = Some(sum / f64::from(n));
            }
            let (value, src) = match means {
                [Some(gj), Some(gi)] => ((gj + gi) / 2.0, Sources::Both),
                [Some(gj), None] => (gj, Sources::Vehicle),
                [None, Some(gi)] => (gi, Sources::Rsu),
                // A group exists only if it has at least one item.
                [None, None] => continue,
            };
            if src == Sources::Both {
                for (r, _) in &items[group_start..i] {
                    self.files[origin_file(r.origin)].paired += 1;
                }
            }
            readings.push(Reading { rsu: self.rsu_at(rsu), rssi_dbm: value });
            sources.push(src);
        }
        let snapshot = Snapshot {
            vehicle: sorted.vehicle(items.first().map_or(0, |(r, _)| r.vehicle)),
            time_s: w.instant.unwrap_or(w.start),
            readings,
        };
        stats.snapshots += 1;
        stats.readings += snapshot.readings.len() as u64;
        if snapshot.is_locatable() {
            stats.locatable += 1;
        }
        sink(MatchedSnapshot { snapshot, sources })
    }

    /// Sorts the beacons, rejects exact duplicates, counts the rest as used.
    fn finish_beacons(&mut self) -> Result<Vec<Beacon>> {
        let key = |b: &(Beacon, u64)| (b.0.receiver, b.0.sender, f64_key(b.0.time_s), f64_key(b.0.rssi_dbm), b.1);
        self.beacons.sort_unstable_by_key(key);
        let mut out: Vec<Beacon> = Vec::with_capacity(self.beacons.len());
        let mut first_origin = 0;
        for &(b, o) in &self.beacons {
            let same = out.last().is_some_and(|p| {
                p.receiver == b.receiver
                    && p.sender == b.sender
                    && p.time_s.to_bits() == b.time_s.to_bits()
                    && p.rssi_dbm.to_bits() == b.rssi_dbm.to_bits()
            });
            if same {
                let detail = format!(
                    "same values as {}:{}",
                    self.files[origin_file(first_origin)].path,
                    origin_line(first_origin)
                );
                self.log.reject(
                    &mut self.files[origin_file(o)],
                    origin_line(o),
                    RejectReason::ExactDuplicate,
                    detail,
                )?;
            } else {
                self.files[origin_file(o)].used += 1;
                first_origin = o;
                out.push(b);
            }
        }
        self.beacons = Vec::new();
        Ok(out)
    }
}

/// `v` with `-0.0` made `+0.0`, as the field parsers make every value (equal values
/// then have equal bits, which the order of the records and the duplicate test use).
fn normalised(v: f64) -> f64 {
    if v == 0.0 { 0.0 } else { v }
}

/// Counters of the matching phase.
#[derive(Default)]
struct Stats {
    snapshots: u64,
    locatable: u64,
    readings: u64,
}

/// Checks a line number fits the packed origin.
/// Accounts for one row of a log in its file's report: a blank line is counted and
/// yields `None`; a record is counted, its line number checked (see [`check_line`]),
/// and returned.
fn counted<'r>(
    row: LogRow<'r>,
    report: &mut FileReport,
    path: &str,
) -> Result<Option<(u64, std::result::Result<LogFields<'r>, FieldError>)>> {
    match row {
        LogRow::Blank => {
            report.blank_lines += 1;
            Ok(None)
        }
        LogRow::Record(line, rec) => {
            check_line(line, path)?;
            report.records += 1;
            Ok(Some((line, rec)))
        }
    }
}

/// Checks a line number fits the packed origin.
fn check_line(line: u64, path: &str) -> Result<()> {
    if line >= 1 << LINE_BITS {
        return Err(Error::TooLarge { path: path.to_owned(), what: "line number" });
    }
    Ok(())
}

/// The rejection of a field that does not parse.
fn rejection(e: FieldError) -> (RejectReason, String) {
    let reason = match e.kind {
        FieldErrorKind::MalformedLine => RejectReason::MalformedLine,
        FieldErrorKind::VehicleId => RejectReason::UnparsableVehicleId,
        FieldErrorKind::Timestamp => RejectReason::UnparsableTimestamp,
        FieldErrorKind::RsuId => RejectReason::UnparsableRsuId,
        FieldErrorKind::NonFiniteRssi => RejectReason::NonFiniteRssi,
        FieldErrorKind::Rssi => RejectReason::UnparsableRssi,
        // `FieldErrorKind` is non-exhaustive: a kind added later is at least a line
        // this version cannot read.
        _ => RejectReason::MalformedLine,
    };
    (reason, e.detail)
}
