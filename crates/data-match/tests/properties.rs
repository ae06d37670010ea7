//! Property tests: no input makes the readers or the matcher panic, every record is
//! accounted for, and the result depends neither on the order of the lines, nor on how
//! they are split across files, nor on the sort buffer; matching is idempotent.

use std::collections::BTreeMap;

use cv2x_data_match::{MatchConfig, MatchedSnapshot, Matcher, RejectReason, Report, RsuTable, SnapshotWriter, Sources};
use proptest::prelude::*;

const VEHICLE_HEADER: &str = "mac,timestamp,rsu,rssi";
const RSU_HEADER: &str = "rsu,mac,timestamp,rssi";

fn rsus() -> RsuTable {
    RsuTable::from_reader("rsu,x,y\n1,0,0\n2,60,0\n3,30,16\n4,90,16\nR-a,45,30\n".as_bytes(), "rsus.csv").unwrap()
}

/// A vehicle: a MAC of one of three vehicles in one of its spellings, one of three
/// tokens (a name, a station id, a layer-2 id), or garbage.
fn mac() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (1..4u8, any::<bool>(), 0..4u8).prop_map(|(k, lower, spelling)| {
            let s = format!("0A:00:00:00:00:{k:02X}");
            let s = if lower { s.to_lowercase() } else { s };
            match spelling {
                0 => s,
                1 => s.replace(':', "-"),
                2 => s.replace(':', ""),
                _ => format!("0a00.0000.00{k:02x}"),
            }
        }),
        3 => prop_oneof![Just("obu-7".to_owned()), Just("4294967295".to_owned()), Just("1a2b3c".to_owned())],
        1 => "[0-9a-fA-F:+-]{0,18}",
    ]
}

/// A time on a 25 ms grid (some with a few ms of jitter, some in ISO form), or garbage.
fn time() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (0..24u32).prop_map(|k| format!("{:.3}", f64::from(k) * 0.025)),
        3 => (0..24u32, 0..8u32).prop_map(|(k, j)| format!("{:.3}", f64::from(k) * 0.025 + f64::from(j) * 0.001)),
        1 => (0..24u32).prop_map(|k| format!("1970-01-01T00:00:00.{:03}Z", k * 25)),
        1 => "[0-9a-z.:+-]{0,12}",
    ]
}

/// An RSU id: known (1..=4 and `R-a`), unknown (0, 5, `R-b`), or garbage.
fn rsu() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => (0..6u32).prop_map(|k| k.to_string()),
        2 => prop_oneof![Just("R-a".to_owned()), Just("R-b".to_owned())],
        1 => "[0-9a-z +-]{0,4}",
    ]
}

/// An RSSI: a 2-decimal dBm value (a small set, so that duplicates happen), or a bad one.
fn rssi() -> impl Strategy<Value = String> {
    prop_oneof![
        8 => (-64..-60i32, 0..3u32).prop_map(|(a, b)| format!("{a}.{:02}", b * 25)),
        1 => prop_oneof![Just("NaN".to_owned()), Just(String::new()), Just("127".to_owned()), Just("-9999".to_owned())],
        1 => "[0-9.e-]{0,6}",
    ]
}

/// One line of a log: a row (fields in the file's column order), garbage, or blank.
fn line(rsu_log: bool) -> impl Strategy<Value = String> {
    prop_oneof![
        12 => (mac(), time(), rsu(), rssi()).prop_map(move |(m, t, r, p)| {
            if rsu_log { format!("{r},{m},{t},{p}") } else { format!("{m},{t},{r},{p}") }
        }),
        1 => "[ -~]{0,30}",
        1 => Just(String::new()),
    ]
}

/// A log body: up to 30 lines, then copies of up to 8 of them (exact duplicates).
fn lines(rsu_log: bool) -> impl Strategy<Value = Vec<String>> {
    (proptest::collection::vec(line(rsu_log), 0..30), proptest::collection::vec(any::<prop::sample::Index>(), 0..8))
        .prop_map(|(mut v, copies)| {
            if !v.is_empty() {
                for c in copies {
                    let l = v[c.index(v.len())].clone();
                    v.push(l);
                }
            }
            v
        })
}

fn file(header: &str, lines: &[String]) -> String {
    let mut s = String::from(header);
    s.push('\n');
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

/// Runs the matcher; vehicle logs and RSU logs as lists of files.
fn run(config: MatchConfig, vehicle: &[String], rsu: &[String]) -> (Vec<MatchedSnapshot>, Report) {
    let mut m = Matcher::new(&rsus(), config).unwrap();
    for (k, f) in vehicle.iter().enumerate() {
        m.add_vehicle_log(f.as_bytes(), &format!("v{k}")).unwrap();
    }
    for (k, f) in rsu.iter().enumerate() {
        m.add_rsu_log(f.as_bytes(), &format!("r{k}")).unwrap();
    }
    let (s, done) = m.finish_collect().unwrap();
    (s, done.report)
}

type Canon = Vec<(String, u64, Vec<(String, u64, Sources)>)>;

/// A snapshot without provenance: (MAC, time bits, [(RSU, RSSI bits)]).
type Plain = Vec<(String, u64, Vec<(String, u64)>)>;

/// Report totals: records, used, merged, rejected, by reason, clock offsets.
type Totals = (u64, u64, u64, u64, BTreeMap<RejectReason, u64>, Vec<(String, u64, u64)>);

/// Snapshots with every float as bits, so that comparisons are exact.
fn canon(snaps: &[MatchedSnapshot]) -> Canon {
    snaps
        .iter()
        .map(|s| {
            let r = s
                .snapshot
                .readings
                .iter()
                .zip(&s.sources)
                .map(|(r, src)| (r.rsu.to_string(), r.rssi_dbm.to_bits(), *src))
                .collect();
            (s.snapshot.vehicle.to_string(), s.snapshot.time_s.to_bits(), r)
        })
        .collect()
}

/// The part of a report that must not depend on order or splitting.
fn totals(r: &Report) -> Totals {
    let offsets = r.rsu_clock_offsets.iter().map(|o| (o.rsu.to_string(), o.offset_s.to_bits(), o.pairs)).collect();
    (r.records(), r.used(), r.merged(), r.rejected(), r.rejected_by_reason.clone(), offsets)
}

fn non_blank(lines: &[String]) -> u64 {
    lines.iter().filter(|l| !l.trim().is_empty()).count() as u64
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    /// Arbitrary bytes as every kind of file: an error or a consistent report, never a
    /// panic.
    #[test]
    fn arbitrary_bytes_never_panic(
        body in proptest::collection::vec(any::<u8>(), 0..160),
        which in 0..5u8,
    ) {
        let mut bytes = match which {
            0 => b"mac,timestamp,rsu,rssi\n".to_vec(),
            1 => b"rsu,mac,timestamp,rssi\n".to_vec(),
            2 => b"receiver,sender,timestamp,rssi\n".to_vec(),
            _ => Vec::new(),
        };
        bytes.extend_from_slice(&body);
        if which == 4 {
            // As an RSU table: a typed error or a table.
            let _ = RsuTable::from_reader(&bytes[..], "rsus.csv");
        }
        let mut m = Matcher::new(&rsus(), MatchConfig { sort_buffer_records: 3, ..MatchConfig::default() }).unwrap();
        let ok = match which {
            0 | 3 => m.add_vehicle_log(&bytes[..], "v").is_ok(),
            1 => m.add_rsu_log(&bytes[..], "r").is_ok(),
            _ => m.add_beacon_log(&bytes[..], "b").is_ok(),
        };
        let done = m.finish(|_| Ok(())).unwrap();
        prop_assert!(done.report.accounts_for_every_record());
        if !ok {
            prop_assert_eq!(done.report.records(), 0);
        }
    }

    /// Arbitrary rows: every non-blank line is a record, and every record is used,
    /// merged or rejected; snapshots are sorted, readings sorted by RSU and known.
    #[test]
    fn every_record_is_accounted_for(v in lines(false), r in lines(true)) {
        let (snaps, report) = run(MatchConfig::default(), &[file(VEHICLE_HEADER, &v)], &[file(RSU_HEADER, &r)]);
        prop_assert!(report.accounts_for_every_record());
        prop_assert_eq!(report.files[0].records, non_blank(&v));
        prop_assert_eq!(report.files[1].records, non_blank(&r));
        prop_assert_eq!(report.snapshots, snaps.len() as u64);
        // Sorted in the ids' order (MACs, then tokens in natural order), then by time.
        let keys: Vec<(cv2x_rss_model::VehicleId, f64)> = snaps.iter().map(|s| (s.snapshot.vehicle, s.snapshot.time_s)).collect();
        prop_assert!(keys.windows(2).all(|w| w[0].0 < w[1].0 || (w[0].0 == w[1].0 && w[0].1 < w[1].1)), "{keys:?}");
        for s in &snaps {
            prop_assert!(s.snapshot.readings.windows(2).all(|w| w[0].rsu < w[1].rsu));
            prop_assert!(s.snapshot.readings.iter().all(|x| x.rsu.as_str() == "R-a" || (1..=4).contains(&x.rsu.as_number().unwrap())));
            prop_assert_eq!(s.snapshot.readings.len(), s.sources.len());
        }
        let readings: u64 = snaps.iter().map(|s| s.snapshot.readings.len() as u64).sum();
        prop_assert!(readings <= report.used(), "each reading uses at least one record");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    /// Shuffling the lines of each log changes nothing but which copy of a duplicate
    /// is named.
    #[test]
    fn the_result_does_not_depend_on_line_order(
        (v, vs) in lines(false).prop_flat_map(|v| (Just(v.clone()), Just(v).prop_shuffle())),
        (r, rs) in lines(true).prop_flat_map(|r| (Just(r.clone()), Just(r).prop_shuffle())),
    ) {
        let (a, ra) = run(MatchConfig::default(), &[file(VEHICLE_HEADER, &v)], &[file(RSU_HEADER, &r)]);
        let (b, rb) = run(MatchConfig::default(), &[file(VEHICLE_HEADER, &vs)], &[file(RSU_HEADER, &rs)]);
        prop_assert_eq!(canon(&a), canon(&b));
        prop_assert_eq!(totals(&ra), totals(&rb));
    }

    /// Splitting a log across files changes nothing.
    #[test]
    fn the_result_does_not_depend_on_how_logs_are_split(v in lines(false), r in lines(true), cut in 0..40usize, cut2 in 0..40usize) {
        let (a, ra) = run(MatchConfig::default(), &[file(VEHICLE_HEADER, &v)], &[file(RSU_HEADER, &r)]);
        let (c, c2) = (cut.min(v.len()), cut2.min(r.len()));
        let (b, rb) = run(
            MatchConfig::default(),
            &[file(VEHICLE_HEADER, &v[..c]), file(VEHICLE_HEADER, &v[c..])],
            &[file(RSU_HEADER, &r[..c2]), file(RSU_HEADER, &r[c2..])],
        );
        prop_assert_eq!(canon(&a), canon(&b));
        prop_assert_eq!(totals(&ra), totals(&rb));
    }

    /// The sort buffer (and so the number of runs spilled to disk) changes nothing.
    #[test]
    fn the_result_does_not_depend_on_the_sort_buffer(v in lines(false), r in lines(true), cap in 1..9usize) {
        let (a, ra) = run(MatchConfig::default(), &[file(VEHICLE_HEADER, &v)], &[file(RSU_HEADER, &r)]);
        let small = MatchConfig { sort_buffer_records: cap, ..MatchConfig::default() };
        let (b, rb) = run(small, &[file(VEHICLE_HEADER, &v)], &[file(RSU_HEADER, &r)]);
        prop_assert_eq!(canon(&a), canon(&b));
        prop_assert_eq!(ra, rb);
    }

    /// Matching the written snapshots again gives the same snapshots, with every record
    /// used once.
    #[test]
    fn matching_is_idempotent(v in lines(false), r in lines(true), clocks in any::<bool>()) {
        let config = MatchConfig { correct_rsu_clocks: clocks, ..MatchConfig::default() };
        let (a, _) = run(config.clone(), &[file(VEHICLE_HEADER, &v)], &[file(RSU_HEADER, &r)]);
        let mut w = SnapshotWriter::new(Vec::new()).unwrap();
        for s in &a {
            w.write(s).unwrap();
        }
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let (b, rb) = run(config, &[text], &[]);
        let plain = |x: &[MatchedSnapshot]| -> Plain {
            canon(x).into_iter().map(|(m, t, r)| (m, t, r.into_iter().map(|(id, p, _)| (id, p)).collect())).collect()
        };
        prop_assert_eq!(plain(&a), plain(&b));
        prop_assert_eq!(rb.used(), rb.records());
    }
}
