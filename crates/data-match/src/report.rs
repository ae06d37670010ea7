//! The account of every input record: used, merged as a duplicate, or rejected with a
//! reason, file and line.
//!
//! A *record* is a non-blank line after a log's header. For every file,
//! `records = used + merged + rejected` ([`Report::accounts_for_every_record`]):
//!
//! - **used**: the record gave a snapshot reading, or is a beacon the output holds;
//! - **merged**: a further reading of the same (vehicle, RSU, instant) from the same log
//!   with a different value or time; it was averaged into that reading (see
//!   [`crate::matcher`] for the rule);
//! - **rejected**: with a [`RejectReason`]. Up to
//!   [`MatchConfig::max_listed_rejections`](crate::MatchConfig::max_listed_rejections)
//!   rejections are listed one by one; the counts always cover all of them, and
//!   [`Matcher::log_rejections_to`](crate::Matcher::log_rejections_to) can stream every
//!   one to a CSV file.
//!
//! The report prints as text ([`std::fmt::Display`]) and serializes to JSON
//! ([`Report::to_json`]).

use std::collections::BTreeMap;
use std::fmt;

pub use cv2x_formats::LogKind;

/// Why a record was rejected. Checks run in the order of the variants below; a record
/// gets the first reason that applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum RejectReason {
    /// The line does not have as many fields as the header.
    MalformedLine,
    /// The `mac` field is not six hex octets separated by `:` or `-`.
    UnparsableVehicleId,
    /// The `timestamp` field is neither finite seconds nor ISO-8601 with a time zone.
    UnparsableTimestamp,
    /// An RSU id field (`rsu`, `receiver`, `sender`) is not an unsigned 32-bit integer.
    UnparsableRsuId,
    /// The RSU id is not in the RSU table.
    UnknownRsu,
    /// A beacon whose receiver and sender are the same RSU.
    SelfBeacon,
    /// The `rssi` field is empty or not a number.
    UnparsableRssi,
    /// The RSSI is `inf`, `NaN` or overflows.
    NonFiniteRssi,
    /// The RSSI is outside [`MatchConfig::rssi_range_dbm`](crate::MatchConfig::rssi_range_dbm).
    RssiOutOfRange,
    /// The same values (log kind, MAC, RSU(s), timestamp, RSSI) as an earlier record,
    /// in this file or another file of the same kind.
    ExactDuplicate,
}

impl RejectReason {
    /// Every reason, in check order.
    pub const ALL: [RejectReason; 10] = [
        RejectReason::MalformedLine,
        RejectReason::UnparsableVehicleId,
        RejectReason::UnparsableTimestamp,
        RejectReason::UnparsableRsuId,
        RejectReason::UnknownRsu,
        RejectReason::SelfBeacon,
        RejectReason::UnparsableRssi,
        RejectReason::NonFiniteRssi,
        RejectReason::RssiOutOfRange,
        RejectReason::ExactDuplicate,
    ];

    /// A short human name.
    pub fn label(self) -> &'static str {
        match self {
            RejectReason::MalformedLine => "malformed line",
            RejectReason::UnparsableVehicleId => "unparsable vehicle id",
            RejectReason::UnparsableTimestamp => "unparsable timestamp",
            RejectReason::UnparsableRsuId => "unparsable RSU id",
            RejectReason::UnknownRsu => "unknown RSU",
            RejectReason::SelfBeacon => "beacon from an RSU to itself",
            RejectReason::UnparsableRssi => "unparsable RSSI",
            RejectReason::NonFiniteRssi => "non-finite RSSI",
            RejectReason::RssiOutOfRange => "RSSI out of range",
            RejectReason::ExactDuplicate => "exact duplicate",
        }
    }
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// One rejected record.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rejection {
    /// The file, as the caller named it.
    pub path: String,
    /// The 1-based line where the record starts.
    pub line: u64,
    /// Why it was rejected.
    pub reason: RejectReason,
    /// The offending value or the line it duplicates.
    pub detail: String,
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}: {}", self.path, self.line, self.reason, self.detail)
    }
}

/// The account of one input file.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FileReport {
    /// The file, as the caller named it.
    pub path: String,
    /// Which log it is.
    pub kind: LogKind,
    /// Non-blank lines after the header.
    pub records: u64,
    /// Blank lines (skipped; not records), before or after the header.
    pub blank_lines: u64,
    /// Records that became a reading (or a beacon).
    pub used: u64,
    /// Records averaged into a reading of the same link and instant.
    pub merged: u64,
    /// Records whose reading the other kind of log heard too (a vehicle-log and an
    /// RSU-log record of one link and instant): none at all in an RSU log while the
    /// vehicle log has records means the two clocks never met — see
    /// [`Report::warnings`].
    #[serde(default)]
    pub paired: u64,
    /// Records rejected.
    pub rejected: u64,
    /// Rejections of this file by reason.
    pub rejected_by_reason: BTreeMap<RejectReason, u64>,
    /// Header columns the reader ignores (reported once, here).
    pub ignored_columns: Vec<String>,
}

impl FileReport {
    pub(crate) fn new(path: &str, kind: LogKind) -> Self {
        FileReport {
            path: path.to_owned(),
            kind,
            records: 0,
            blank_lines: 0,
            used: 0,
            merged: 0,
            paired: 0,
            rejected: 0,
            rejected_by_reason: BTreeMap::new(),
            ignored_columns: Vec::new(),
        }
    }
}

/// The report of a matching run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// The matching tolerance used (s).
    pub tolerance_s: f64,
    /// One entry per input log, in the order they were added.
    pub files: Vec<FileReport>,
    /// Rejections of all files by reason.
    pub rejected_by_reason: BTreeMap<RejectReason, u64>,
    /// The first rejections, in the order they were found (reading order, then
    /// duplicates found while matching).
    pub rejections: Vec<Rejection>,
    /// Rejections counted but not listed (beyond the listing limit).
    pub rejections_not_listed: u64,
    /// Snapshots produced.
    pub snapshots: u64,
    /// Of which locatable on their own (at least three RSUs).
    pub locatable_snapshots: u64,
    /// Readings in all snapshots.
    pub readings: u64,
    /// Beacons produced.
    pub beacons: u64,
    /// The RSU clock offsets estimated and corrected (RSUs with a non-zero estimate).
    pub rsu_clock_offsets: Vec<crate::matcher::ClockOffset>,
}

impl Report {
    /// Used records an RSU log needs before [`Report::warnings`] judges it.
    pub const MIN_RECORDS_FOR_CLOCK_WARNING: u64 = 20;

    /// Warnings about the inputs that are not rejections: an RSU log none of whose
    /// readings met a vehicle-log reading of the same link within the tolerance, while
    /// vehicle logs were given — its clock is likely offset by far more than the
    /// tolerance (an hour, a time zone), which turns its readings into a second, phantom
    /// track of every vehicle.
    pub fn warnings(&self) -> Vec<String> {
        let vehicle_records: u64 = self.files.iter().filter(|f| f.kind == LogKind::VehicleLog).map(|f| f.used).sum();
        if vehicle_records == 0 {
            return Vec::new();
        }
        self.files
            .iter()
            .filter(|f| f.kind == LogKind::RsuLog && f.used >= Self::MIN_RECORDS_FOR_CLOCK_WARNING && f.paired == 0)
            .map(|f| {
                format!(
                    "{}: none of its {} readings met a vehicle-log reading of the same link within {} ms: \
                     its clock may be offset (an hour? a time zone?); its readings form instants of their own",
                    f.path,
                    f.used,
                    (self.tolerance_s * 1e9).round() / 1e6
                )
            })
            .collect()
    }

    /// Records read from all files.
    pub fn records(&self) -> u64 {
        self.files.iter().map(|f| f.records).sum()
    }

    /// Records used, all files.
    pub fn used(&self) -> u64 {
        self.files.iter().map(|f| f.used).sum()
    }

    /// Records merged, all files.
    pub fn merged(&self) -> u64 {
        self.files.iter().map(|f| f.merged).sum()
    }

    /// Records rejected, all files.
    pub fn rejected(&self) -> u64 {
        self.files.iter().map(|f| f.rejected).sum()
    }

    /// Whether no record was rejected.
    pub fn is_clean(&self) -> bool {
        self.rejected() == 0
    }

    /// Whether every file's records are all accounted for
    /// (`records = used + merged + rejected`, and the reason counts add up). True for
    /// every report the matcher returns; tests check it.
    pub fn accounts_for_every_record(&self) -> bool {
        let files_ok = self.files.iter().all(|f| {
            f.records == f.used + f.merged + f.rejected && f.rejected == f.rejected_by_reason.values().sum::<u64>()
        });
        let listed = u64::try_from(self.rejections.len()).unwrap_or(u64::MAX);
        files_ok
            && self.rejected() == self.rejected_by_reason.values().sum::<u64>()
            && self.rejected() == listed + self.rejections_not_listed
    }

    /// The report as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        // Serializing plain data with string map keys cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Rounded to the nanosecond so that 0.03 s prints as 30 ms, not 30.000000000000004.
        writeln!(f, "matching report (tolerance {} ms)", (self.tolerance_s * 1e9).round() / 1e6)?;
        for file in &self.files {
            writeln!(
                f,
                "  {} ({}): {} records: {} used, {} merged, {} rejected",
                file.path,
                file.kind.label(),
                file.records,
                file.used,
                file.merged,
                file.rejected
            )?;
            if !file.ignored_columns.is_empty() {
                writeln!(f, "    ignored columns: {}", file.ignored_columns.join(", "))?;
            }
        }
        for w in self.warnings() {
            writeln!(f, "  warning: {w}")?;
        }
        writeln!(
            f,
            "  total: {} records: {} used, {} merged, {} rejected",
            self.records(),
            self.used(),
            self.merged(),
            self.rejected()
        )?;
        if !self.rejected_by_reason.is_empty() {
            writeln!(f, "  rejected by reason:")?;
            for (reason, n) in &self.rejected_by_reason {
                writeln!(f, "    {reason}: {n}")?;
            }
        }
        writeln!(
            f,
            "  snapshots: {} ({} locatable, {} with fewer than 3 RSUs), {} readings",
            self.snapshots,
            self.locatable_snapshots,
            self.snapshots - self.locatable_snapshots,
            self.readings
        )?;
        if !self.rsu_clock_offsets.is_empty() {
            // Twenty are enough to read; the JSON report has all of them.
            let mut list: Vec<String> = self
                .rsu_clock_offsets
                .iter()
                .take(20)
                .map(|o| format!("{} {:+.3} ms ({} pairs)", o.rsu, o.offset_s * 1e3, o.pairs))
                .collect();
            if self.rsu_clock_offsets.len() > 20 {
                list.push(format!("… ({} RSUs in all)", self.rsu_clock_offsets.len()));
            }
            writeln!(f, "  RSU clock offsets corrected: {}", list.join(", "))?;
        }
        if self.files.iter().any(|f| f.kind == LogKind::Beacons) {
            writeln!(f, "  beacons: {}", self.beacons)?;
        }
        if !self.rejections.is_empty() {
            writeln!(f, "  rejections:")?;
            for r in &self.rejections {
                writeln!(f, "    {r}")?;
            }
            if self.rejections_not_listed > 0 {
                writeln!(f, "    … and {} more (counted above, not listed)", self.rejections_not_listed)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Report {
        let mut v = FileReport::new("v.csv", LogKind::VehicleLog);
        v.records = 5;
        v.used = 3;
        v.merged = 1;
        v.rejected = 1;
        v.rejected_by_reason.insert(RejectReason::UnknownRsu, 1);
        v.ignored_columns.push("note".into());
        Report {
            tolerance_s: 0.05,
            files: vec![v],
            rejected_by_reason: BTreeMap::from([(RejectReason::UnknownRsu, 1)]),
            rejections: vec![Rejection {
                path: "v.csv".into(),
                line: 4,
                reason: RejectReason::UnknownRsu,
                detail: "rsu 99".into(),
            }],
            rejections_not_listed: 0,
            snapshots: 1,
            locatable_snapshots: 1,
            readings: 3,
            beacons: 0,
            rsu_clock_offsets: Vec::new(),
        }
    }

    #[test]
    fn a_consistent_report_accounts_for_every_record() {
        let mut r = sample();
        assert!(r.accounts_for_every_record());
        r.files[0].used += 1;
        assert!(!r.accounts_for_every_record(), "one record too many");
        let mut r = sample();
        r.rejections.clear();
        assert!(!r.accounts_for_every_record(), "a rejection neither listed nor counted as unlisted");
    }

    #[test]
    fn text_names_files_reasons_and_lines() {
        let text = sample().to_string();
        assert!(text.contains("v.csv (vehicle log): 5 records: 3 used, 1 merged, 1 rejected"), "{text}");
        assert!(text.contains("unknown RSU: 1"), "{text}");
        assert!(text.contains("v.csv:4: unknown RSU: rsu 99"), "{text}");
        assert!(text.contains("ignored columns: note"), "{text}");
        assert!(text.starts_with("matching report (tolerance 50 ms)"), "{text}");
        let r = Report { tolerance_s: 0.03, ..sample() };
        assert!(r.to_string().starts_with("matching report (tolerance 30 ms)"), "{r}");
    }

    #[test]
    fn json_round_trips_with_snake_case_reasons() {
        let r = sample();
        let json = r.to_json();
        assert!(json.contains("\"unknown_rsu\": 1"), "{json}");
        let back: Report = serde_json::from_str(&json).unwrap();
        assert_eq!(back, r);
    }
}
