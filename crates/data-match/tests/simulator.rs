//! The "done when" test: the simulator's logs, shuffled, duplicated and salted
//! with garbage lines, match back into exactly the snapshots the simulator produced,
//! and every garbage line is reported by its file and line number.
//!
//! The simulator (`cv2x-scenario`) writes its files with its own writer; this test only
//! rearranges their lines. Its rules (docs/formats.md, "How the simulator fills these
//! files") are the matcher's defaults: vehicle clock as reference, RSU clocks a few ms
//! off, mean of the two logs' values. Expected rejections are derived from how the
//! corruption was made, not from the matcher.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cv2x_data_match::{Inputs, MatchConfig, RejectReason};
use cv2x_rss_model::Snapshot;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A garbage line for a log with the given column order, and the reason it must get.
fn garbage(rng: &mut ChaCha8Rng, rsu_log: bool, k: usize) -> (String, RejectReason) {
    let row = |mac: &str, t: &str, rsu: &str, rssi: &str| {
        if rsu_log { format!("{rsu},{mac},{t},{rssi}") } else { format!("{mac},{t},{rsu},{rssi}") }
    };
    let mac = "02:00:00:00:00:01";
    match rng.random_range(0..10) {
        0 => (format!("garbage line {k}"), RejectReason::MalformedLine),
        1 => (row("ZZ:00:00:00:00:01", "1.000", "0", "-60.00"), RejectReason::UnparsableVehicleId),
        2 => (row(mac, "12:61:00", "0", "-60.00"), RejectReason::UnparsableTimestamp),
        3 => (row(mac, "1.000", "r 3", "-60.00"), RejectReason::UnparsableRsuId),
        4 => (row(mac, "1.000", "999999", "-60.00"), RejectReason::UnknownRsu),
        5 => (row(mac, "1.000", "0", "NaN"), RejectReason::NonFiniteRssi),
        6 => (row(mac, "1.000", "0", "127.00"), RejectReason::RssiOutOfRange),
        7 => (row(mac, "1.000", "0", ""), RejectReason::UnparsableRssi),
        8 => (row(mac, "1.000", "0", "-60.00,extra"), RejectReason::MalformedLine),
        _ => (format!("\"{}", row(mac, "1.000", "0", "-60.00")), RejectReason::MalformedLine),
    }
}

/// One corrupted log, possibly split in parts: the files' lines and what the matcher
/// must say about them.
struct Corrupted {
    /// Each part's full text lines (header first).
    parts: Vec<Vec<String>>,
    /// (part, 1-based line) → expected reason, for garbage lines.
    garbage: BTreeMap<(usize, u64), RejectReason>,
    /// Blank lines inserted.
    blank: u64,
}

/// Shuffles the body of `text`, duplicates about 5 % of its lines, salts it with about
/// 3 % garbage lines and a few blank lines, and splits it into `parts` files.
fn corrupt(text: &str, rsu_log: bool, parts: usize, rng: &mut ChaCha8Rng) -> Corrupted {
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_owned();
    let mut body: Vec<(String, Option<RejectReason>)> = lines.map(|l| (l.to_owned(), None)).collect();
    let n = body.len();
    for _ in 0..n / 20 {
        let l = body[rng.random_range(0..n)].0.clone();
        body.push((l, None));
    }
    for k in 0..n / 33 + 1 {
        let (g, why) = garbage(rng, rsu_log, k);
        body.push((g, Some(why)));
    }
    let blank = 3;
    for _ in 0..blank {
        body.push((String::new(), None));
    }
    for i in (1..body.len()).rev() {
        let j = rng.random_range(0..=i);
        body.swap(i, j);
    }
    let per = body.len().div_ceil(parts);
    let mut out = Corrupted { parts: Vec::new(), garbage: BTreeMap::new(), blank };
    for (p, chunk) in body.chunks(per).enumerate() {
        let mut lines = vec![header.clone()];
        for (l, why) in chunk {
            lines.push(l.clone());
            if let Some(why) = why {
                out.garbage.insert((p, lines.len() as u64), *why);
            }
        }
        out.parts.push(lines);
    }
    out
}

/// The exact duplicates the matcher must report: every repeat of a line after its first
/// occurrence in (part, line) order, among the non-garbage, non-blank lines.
fn expected_duplicates(c: &Corrupted) -> Vec<(usize, u64)> {
    let mut seen = std::collections::BTreeSet::new();
    let mut dups = Vec::new();
    for (p, lines) in c.parts.iter().enumerate() {
        for (i, l) in lines.iter().enumerate().skip(1) {
            let at = (p, i as u64 + 1);
            if l.is_empty() || c.garbage.contains_key(&at) {
                continue;
            }
            if !seen.insert(l.clone()) {
                dups.push(at);
            }
        }
    }
    dups
}

/// Writes the parts; part 1 (if any) with CRLF line ends.
fn write_parts(dir: &Path, stem: &str, c: &Corrupted) -> Vec<PathBuf> {
    c.parts
        .iter()
        .enumerate()
        .map(|(p, lines)| {
            let path = dir.join(format!("{stem}.{p}.csv"));
            let eol = if p == 1 { "\r\n" } else { "\n" };
            std::fs::write(&path, lines.iter().map(|l| format!("{l}{eol}")).collect::<String>()).unwrap();
            path
        })
        .collect()
}

/// A snapshot with its floats as bits: (MAC, time, [(RSU, RSSI)]).
type Bits = Vec<(String, u64, Vec<(u32, u64)>)>;

fn bits(s: &[Snapshot]) -> Bits {
    s.iter()
        .map(|s| {
            let r = s.readings.iter().map(|r| (r.rsu.as_number().unwrap(), r.rssi_dbm.to_bits())).collect();
            (s.vehicle.to_string(), s.time_s.to_bits(), r)
        })
        .collect()
}

fn check(scenario: &cv2x_scenario::Scenario, seed: u64, name: &str) {
    let sim = cv2x_scenario::simulate(scenario, seed).unwrap();
    let dir = std::env::temp_dir().join(format!("cv2x-dm-simulator-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    sim.write_dir(&dir).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let vehicle = corrupt(&read("vehicle_log.csv"), false, 1, &mut rng);
    let rsu = corrupt(&read("rsu_log.csv"), true, 2, &mut rng);
    let inputs = Inputs {
        rsus: dir.join("rsus.csv"),
        vehicle_logs: write_parts(&dir, "vehicle_log", &vehicle),
        rsu_logs: write_parts(&dir, "rsu_log", &rsu),
        beacon_logs: vec![dir.join("beacons.csv")],
    };
    // A small sort buffer, so that the logs go through several runs on disk.
    let config = MatchConfig { sort_buffer_records: 997, max_listed_rejections: usize::MAX, ..MatchConfig::default() };
    let m = cv2x_data_match::load(&inputs, config).unwrap();

    // Exactly the simulator's snapshots, in (MAC, time) order.
    let mut want = sim.snapshots.clone();
    want.sort_by(|a, b| (a.vehicle, a.time_s).partial_cmp(&(b.vehicle, b.time_s)).unwrap());
    let got: Vec<Snapshot> = m.snapshots().cloned().collect();
    assert_eq!(got.len(), want.len(), "{name}: snapshot count");
    assert_eq!(bits(&got), bits(&want), "{name}: snapshots differ");
    // The case the clock correction exists for is present: instants only the RSU log heard.
    let rsu_only = m.snapshots.iter().filter(|s| s.sources.iter().all(|x| *x == cv2x_data_match::Sources::Rsu)).count();

    // Every garbage line by (file, line) with its reason; every duplicate copy.
    let mut want_rej: BTreeMap<(String, u64), RejectReason> = BTreeMap::new();
    for (c, paths) in [(&vehicle, &inputs.vehicle_logs), (&rsu, &inputs.rsu_logs)] {
        for ((p, line), why) in &c.garbage {
            want_rej.insert((paths[*p].display().to_string(), *line), *why);
        }
        for (p, line) in expected_duplicates(c) {
            want_rej.insert((paths[p].display().to_string(), line), RejectReason::ExactDuplicate);
        }
    }
    let got_rej: BTreeMap<(String, u64), RejectReason> =
        m.report.rejections.iter().map(|r| ((r.path.clone(), r.line), r.reason)).collect();
    assert_eq!(got_rej.len(), m.report.rejections.len(), "{name}: a line reported twice");
    assert_eq!(got_rej, want_rej, "{name}: rejections");

    // The account: every simulator row used once, nothing merged, garbage and copies rejected.
    let r = &m.report;
    assert!(r.accounts_for_every_record());
    assert_eq!(r.used() as usize, sim.vehicle_log.len() + sim.rsu_log.len() + sim.beacons.len(), "{name}");
    assert_eq!(r.merged(), 0, "{name}");
    assert_eq!(r.rejected() as usize, want_rej.len(), "{name}");
    assert_eq!(r.files.iter().map(|f| f.blank_lines).sum::<u64>(), vehicle.blank + rsu.blank);

    // Beacons come through unchanged, sorted.
    let mut beacons = sim.beacons.clone();
    beacons.sort_by(|a, b| (a.receiver, a.sender, a.time_s).partial_cmp(&(b.receiver, b.sender, b.time_s)).unwrap());
    assert_eq!(m.beacons, beacons, "{name}: beacons");

    // The estimated RSU clock offsets are the true ones rounded to the millisecond (the
    // log's resolution), for every RSU that shares instants with the vehicle log.
    assert!(!r.rsu_clock_offsets.is_empty());
    for o in &r.rsu_clock_offsets {
        let truth = sim.rsu_truth.iter().find(|t| t.rsu == o.rsu).unwrap();
        let ms = (truth.clock_offset_s * 1e3).round() / 1e3;
        assert!(
            (o.offset_s - ms).abs() < 1e-9,
            "{name}: RSU {} offset {} vs true {}",
            o.rsu,
            o.offset_s,
            truth.clock_offset_s
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
    eprintln!(
        "{name}: {} snapshots ({rsu_only} heard by the RSU log only), {} rejections, {} clock offsets",
        got.len(),
        want_rej.len(),
        r.rsu_clock_offsets.len()
    );
}

#[test]
fn the_tunnel_preset_matches_back_exactly() {
    let s =
        cv2x_scenario::Scenario::preset("tunnel").unwrap().with_road_length_m(400.0).unwrap().with_vehicles(3).unwrap();
    check(&s, 11, "tunnel");
}

#[test]
fn heavy_packet_loss_and_unix_times_match_back_exactly() {
    // 40 % loss in each log makes many instants heard by one log only (the RSU-only
    // ones need the clock correction); Unix-epoch times test precision.
    let mut s = cv2x_scenario::Scenario::preset("skyscrapers")
        .unwrap()
        .with_road_length_m(400.0)
        .unwrap()
        .with_vehicles(2)
        .unwrap();
    s.environment.packet_loss = 0.4;
    s.sampling.start_time_s = 1_680_000_000.0;
    s.validate().unwrap();
    check(&s, 5, "lossy");
}
