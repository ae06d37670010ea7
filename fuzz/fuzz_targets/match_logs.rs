//! Fuzz target: arbitrary bytes as an RSU table and as vehicle, RSU and beacon logs.
//!
//! The input is cut at `0x1E` bytes into up to five parts: options, RSU table, vehicle
//! log, RSU log, beacon log. The first byte of the options picks the sort buffer (so
//! runs spill to disk), the tolerance and whether the logs get their header prepended
//! (so that the fuzzer reaches the record parsers quickly). Besides "no panic", it
//! checks what must hold for every input: every record accounted for, snapshots in
//! (MAC, time) order with sorted, known RSUs, and idempotence (the written snapshots
//! match back to themselves).
#![no_main]

use cv2x_data_match::{MatchConfig, MatchedSnapshot, Matcher, RsuTable, SnapshotWriter};
use libfuzzer_sys::fuzz_target;

fn run(rsus: &RsuTable, config: &MatchConfig, logs: [&[u8]; 3]) -> Option<(Vec<MatchedSnapshot>, cv2x_data_match::Report)> {
    let mut m = Matcher::new(rsus, config.clone()).ok()?;
    // A file with a bad header is an error of that file; the others still count.
    let _ = m.add_vehicle_log(logs[0], "vehicle_log.csv");
    let _ = m.add_rsu_log(logs[1], "rsu_log.csv");
    let _ = m.add_beacon_log(logs[2], "beacons.csv");
    let (snaps, done) = m.finish_collect().ok()?;
    Some((snaps, done.report))
}

fuzz_target!(|data: &[u8]| {
    let mut parts = data.split(|b| *b == 0x1E);
    let options = parts.next().and_then(|o| o.first().copied()).unwrap_or(0);
    let table_bytes = parts.next().unwrap_or_default();
    let fallback = RsuTable::from_reader(&b"rsu,x,y\n1,0,0\n2,60,0\n3,30,16\n"[..], "rsus.csv").unwrap();
    let rsus = RsuTable::from_reader(table_bytes, "rsus.csv").unwrap_or(fallback);

    let with_headers = options & 1 == 1;
    let headers: [&[u8]; 3] =
        [b"mac,timestamp,rsu,rssi\n", b"rsu,mac,timestamp,rssi\n", b"receiver,sender,timestamp,rssi\n"];
    let bodies: Vec<Vec<u8>> = headers
        .iter()
        .map(|h| {
            let body = parts.next().unwrap_or_default();
            if with_headers { [*h, body].concat() } else { body.to_vec() }
        })
        .collect();
    let config = MatchConfig {
        sort_buffer_records: 1 + usize::from((options >> 1) & 7),
        tolerance_s: f64::from(options >> 4) * 0.01 + 0.001,
        max_listed_rejections: 5,
        ..MatchConfig::default()
    };
    let Some((snaps, report)) = run(&rsus, &config, [&bodies[0], &bodies[1], &bodies[2]]) else { return };
    assert!(report.accounts_for_every_record(), "{report}");
    assert_eq!(report.snapshots, snaps.len() as u64);
    for w in snaps.windows(2) {
        let (a, b) = (&w[0].snapshot, &w[1].snapshot);
        assert!(a.vehicle < b.vehicle || (a.vehicle == b.vehicle && a.time_s < b.time_s));
    }
    for s in &snaps {
        assert!(s.snapshot.readings.windows(2).all(|w| w[0].rsu < w[1].rsu));
        assert!(s.snapshot.readings.iter().all(|r| rsus.get(r.rsu).is_some()));
    }

    // Idempotence: the written snapshots, matched again as a vehicle log.
    let mut w = SnapshotWriter::new(Vec::new()).unwrap();
    for s in &snaps {
        w.write(s).unwrap();
    }
    let text = w.into_inner().unwrap();
    let (again, r2) = run(&rsus, &config, [&text, b"", b""]).unwrap();
    assert_eq!(r2.rejected(), 0);
    let plain = |v: &[MatchedSnapshot]| -> Vec<_> {
        v.iter()
            .map(|s| {
                let r: Vec<_> = s.snapshot.readings.iter().map(|r| (r.rsu, r.rssi_dbm.to_bits())).collect();
                (s.snapshot.vehicle, s.snapshot.time_s.to_bits(), r)
            })
            .collect()
    };
    assert_eq!(plain(&snaps), plain(&again));
});
