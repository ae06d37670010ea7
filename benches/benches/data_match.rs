//! Throughput of stage 1 (`data-match`): parsing, sorting and matching in-memory logs of
//! 200 000 records (half vehicle log, half RSU log), in time order as a logger writes
//! them, shuffled (the sort's worst case), and with a sort buffer small enough to spill
//! ten runs to disk; and writing `snapshots.csv`. Whole-file figures (10 M records,
//! peak memory) come from the `match_files` example: see docs/performance.md.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use cv2x_data_match::{MatchConfig, MatchedSnapshot, Matcher, RsuTable, SnapshotWriter};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const RECORDS: usize = 200_000;

/// RSUs every 30 m on a 2 km road; 100 vehicles at 25 km/h, each hearing its three
/// nearest RSUs every 0.1 s in both logs; RSU clocks offset by up to ±5 ms.
fn logs(shuffle: bool) -> (String, String, String) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let rsus: String = std::iter::once("rsu,x,y\n".to_owned())
        .chain((0..67).map(|i| format!("{i},{},{}\n", i * 30, if i % 2 == 0 { -1 } else { 15 })))
        .collect();
    let offsets: Vec<f64> = (0..67).map(|_| rng.random_range(-0.005..0.005)).collect();
    let (mut v, mut r) = (Vec::new(), Vec::new());
    let mut k = 0u32;
    while v.len() + r.len() < RECORDS {
        let t = f64::from(k) * 0.1;
        for veh in 0..100u32 {
            let x = (f64::from(veh) * 20.0 + t * 25.0 / 3.6) % 1990.0;
            let lo = (((x / 30.0).round() as u32).saturating_sub(1)).min(64);
            for i in lo..lo + 3 {
                let d = (x - f64::from(i) * 30.0).hypot(5.0);
                let p = -40.0 - 30.0 * d.log10() + rng.random_range(-3.0..3.0);
                let vehicle = format!("02:00:00:00:00:{veh:02X}");
                v.push(format!("{vehicle},{t:.3},{i},{p:.2}\n"));
                let tr = t + offsets[i as usize];
                r.push(format!("{i},{vehicle},{tr:.3},{:.2}\n", p + rng.random_range(-0.5..0.5)));
            }
        }
        k += 1;
    }
    if shuffle {
        for lines in [&mut v, &mut r] {
            for i in (1..lines.len()).rev() {
                lines.swap(i, rng.random_range(0..=i));
            }
        }
    }
    let v = std::iter::once("vehicle,timestamp,rsu,rssi\n".to_owned()).chain(v).collect();
    let r = std::iter::once("rsu,vehicle,timestamp,rssi\n".to_owned()).chain(r).collect();
    (rsus, v, r)
}

fn run(rsus: &RsuTable, v: &str, r: &str, config: &MatchConfig) -> Vec<MatchedSnapshot> {
    let mut m = Matcher::new(rsus, config.clone()).unwrap();
    m.add_vehicle_log(v.as_bytes(), "v").unwrap();
    m.add_rsu_log(r.as_bytes(), "r").unwrap();
    m.finish_collect().unwrap().0
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("data_match");
    group.sample_size(20);
    for (name, shuffle, buffer) in
        [("time_ordered", false, 1 << 20), ("shuffled", true, 1 << 20), ("spilling_10_runs", false, RECORDS / 10)]
    {
        let (rsus, v, r) = logs(shuffle);
        let table = RsuTable::from_reader(rsus.as_bytes(), "rsus.csv").unwrap();
        let config = MatchConfig { sort_buffer_records: buffer, ..MatchConfig::default() };
        let records = (v.lines().count() + r.lines().count() - 2) as u64;
        group.throughput(Throughput::Elements(records));
        group.bench_with_input(BenchmarkId::new(name, records), &(v, r), |b, (v, r)| {
            b.iter(|| run(&table, v, r, &config))
        });
    }
    let (rsus, v, r) = logs(false);
    let table = RsuTable::from_reader(rsus.as_bytes(), "rsus.csv").unwrap();
    let snaps = run(&table, &v, &r, &MatchConfig::default());
    let readings: usize = snaps.iter().map(|s| s.snapshot.readings.len()).sum();
    group.throughput(Throughput::Elements(readings as u64));
    group.bench_with_input(BenchmarkId::new("write_snapshots_rows", readings), &snaps, |b, snaps| {
        b.iter(|| {
            let mut w = SnapshotWriter::new(Vec::with_capacity(readings * 48)).unwrap();
            for s in snaps {
                w.write(s).unwrap();
            }
            w.into_inner().unwrap()
        });
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
