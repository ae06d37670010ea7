//! Time of the integrity layer (`cv2x-integrity`, issue 15) per fix and per monitor
//! sample: the per-fix check (`Integrity::check`: ML fix, residual test, solution
//! separation at N = 5, protection levels with the likelihood-ratio radius) at N = 3 and
//! N = 5 on the epochs of a simulated elevated-road drive (the integrity table's road,
//! 600 m, Δt = 0.5 s), cycled in order; and the two per-RSU monitors' cost per sample
//! (`RsuMonitor::observe_allowing`, the CUSUM; `SignatureMonitor::observe`, the
//! fault-signature test, whose block ends carry a 3 × 3 eigen-decomposition) over the
//! samples of those fixes.
//!
//! Run with `cargo bench -p cv2x-loca-benches --bench integrity`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use cv2x_integrity::{
    CusumConfig, FixIntegrity, Integrity, IntegrityConfig, MonitorGate, RsuMonitor, SignatureConfig, SignatureMonitor,
};
use cv2x_rss_model::{Epoch, RsuId};
use cv2x_scenario::{Scenario, simulate};

/// The epochs (with at least 3 readings) of one seeded drive with `n` nearest RSUs, and
/// their true positions (the check's start: what a tracker's estimate would be).
fn epochs(n: usize) -> Vec<(Epoch, cv2x_rss_model::Position)> {
    let scenario = Scenario::preset("elevated")
        .and_then(|s| s.with_road_length_m(600.0))
        .and_then(|s| s.with_vehicles(3))
        .and_then(|s| s.with_dt_s(0.5))
        .and_then(|s| s.with_hearing(Some(n as u32), None))
        .expect("the preset");
    let sim = simulate(&scenario, 7).expect("the simulation");
    sim.snapshots
        .iter()
        .filter_map(|s| {
            let e = sim.true_deployment.resolve(s).expect("a known RSU");
            let truth = sim.truth_of(e.vehicle).iter().find(|r| (r.time_s - e.time_s).abs() < 1e-6)?.position;
            (e.observations.len() >= 3).then_some((e, truth))
        })
        .collect()
}

fn checks(c: &mut Criterion) {
    let integrity = Integrity::new(IntegrityConfig { extra_noise_db: 0.5, ..Default::default() }).expect("valid");
    let mut group = c.benchmark_group("integrity");
    for n in [3_usize, 5] {
        let epochs = epochs(n);
        group.bench_function(BenchmarkId::new("check", n), |b| {
            let mut k = 0usize;
            b.iter(|| {
                let (e, start) = &epochs[k % epochs.len()];
                k += 1;
                black_box(integrity.check(e, *start).ok())
            });
        });
    }
    // The monitors' samples of the N = 3 drive's fixes, as the table feeds them.
    let gate = MonitorGate::DEFAULT;
    let checked: Vec<(f64, FixIntegrity)> =
        epochs(3).iter().filter_map(|(e, s)| integrity.check(e, *s).ok().map(|c| (e.time_s, c))).collect();
    let cusum_samples: Vec<(f64, RsuId, f64)> =
        checked.iter().flat_map(|(t, c)| gate.samples(c).map(move |(r, z)| (*t, r, z))).collect();
    let signature_samples: Vec<(f64, RsuId, f64, [f64; 3])> =
        checked.iter().flat_map(|(t, c)| gate.signature_samples(c).map(move |(r, z, w)| (*t, r, z, w))).collect();
    let cusum = CusumConfig::for_false_alarm_rate(1.0, 36_000.0, 1e-3).expect("valid");
    let signature =
        SignatureConfig::for_false_alarm_rate(SignatureConfig::DEFAULT_BLOCK_SAMPLES, 36_000.0, 1e-3).expect("valid");
    group.bench_function("cusum_sample", |b| {
        let mut m = RsuMonitor::new(cusum).expect("valid");
        let mut k = 0usize;
        b.iter(|| {
            let (t, r, z) = cusum_samples[k % cusum_samples.len()];
            k += 1;
            // Stream order: the samples cycle, so time goes back at each lap.
            black_box(m.observe_in_stream_order(t, r, z).ok())
        });
    });
    group.bench_function("signature_sample", |b| {
        let mut m = SignatureMonitor::new(signature).expect("valid");
        let mut k = 0usize;
        b.iter(|| {
            let (t, r, z, w) = signature_samples[k % signature_samples.len()];
            k += 1;
            black_box(m.observe(t, r, z, w).ok())
        });
    });
    group.finish();
}

criterion_group!(benches, checks);
criterion_main!(benches);
