//! Cost of one simulator run: the full Table II road (2000 m, Δt = 0.1 s, 67 RSUs,
//! L = 4 beacons at 1 Hz) at 25 and 100 km/h, i.e. one Monte-Carlo run of a Table III
//! cell; and writing its CSV files.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate");
    for speed in [25.0, 100.0] {
        let s = cv2x_scenario::Scenario::preset("skyscrapers").unwrap().with_speed_kmh(speed).unwrap();
        group.bench_with_input(BenchmarkId::new("table_ii_road_kmh", speed as u32), &s, |b, s| {
            let mut seed = 0;
            b.iter(|| {
                seed += 1;
                cv2x_scenario::simulate(s, seed).unwrap()
            });
        });
    }
    let s = cv2x_scenario::Scenario::preset("skyscrapers").unwrap();
    let sim = cv2x_scenario::simulate(&s, 1).unwrap();
    let dir = std::env::temp_dir().join(format!("cv2x-bench-simulate-{}", std::process::id()));
    group.bench_function("write_dir_25_kmh", |b| b.iter(|| sim.write_dir(&dir).unwrap()));
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
