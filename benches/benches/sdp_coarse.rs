//! Time per coarse fix of `sdp-coarse` (the Eq. 14/15 relaxation) for N = 3, 4, 6, 8
//! readings. Group `coarse`: the default configuration (ℓ∞, the dedicated solver, the
//! max-gap tie-break) as `coarse/dedicated/N`, and the same configuration on Clarabel
//! as `coarse/clarabel/N`, side by side in one run. Group `coarse_l2`: the same for the
//! ℓ2 penalty of SDP-ML-KF and CV2X-LOCA-authors (`coarse_l2/dedicated/N`, the exact
//! active-set solver of round 5 with its interior-point fallback, against
//! `coarse_l2/clarabel/N`). Group `sdp_coarse`: the older variants (Clarabel with and
//! without solver reuse, ℓ2 on the dedicated solver — since round 5 the same solver as
//! `coarse_l2/dedicated`).
//!
//! Each benchmark cycles through 256 seeded noisy snapshots (the paper's road: RSUs on
//! both sides every 60 m, the vehicle anywhere on the 14 m carriageway hearing its N
//! nearest RSUs with σ = 2 dB), so one iteration is one fix of a typical instance.
//!
//! Run with `cargo bench -p cv2x-loca-benches --bench sdp_coarse -- coarse/` (ℓ∞) or
//! `-- coarse_l2/` (ℓ2).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use cv2x_sdp_coarse::{Formulation, Penalty, SdpConfig, SdpEstimator};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const SIZES: [usize; 4] = [3, 4, 6, 8];

/// 256 snapshots with `n` readings each.
fn snapshots(n: usize) -> Vec<Epoch> {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    let shadowing = Normal::new(0.0, model.sigma_db()).unwrap();
    let rsus: Vec<Position> = (0..40)
        .flat_map(|k| [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k) + 30.0, 15.0)])
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    (0..256)
        .map(|k| {
            let v = Position::new(rng.random_range(300.0..2000.0), rng.random_range(0.5..13.5));
            let mut near: Vec<(usize, f64)> = rsus.iter().map(|p| nalgebra::distance(p, &v)).enumerate().collect();
            near.sort_by(|a, b| a.1.total_cmp(&b.1));
            let observations = near[..n]
                .iter()
                .map(|&(i, d)| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: model.mean_rssi_dbm(d) + shadowing.sample(&mut rng),
                    path_loss: model,
                })
                .collect();
            Epoch { vehicle: VehicleId::simulated(1), time_s: 0.1 * f64::from(k), observations }
        })
        .collect()
}

fn bench_group(c: &mut Criterion, group_name: &str, variants: &[(&str, SdpConfig)]) {
    let mut group = c.benchmark_group(group_name);
    for n in SIZES {
        let epochs = snapshots(n);
        for &(name, config) in variants {
            let est = SdpEstimator::new(config).unwrap();
            // Every snapshot must solve: a benchmark of failures would measure nothing.
            assert!(epochs.iter().all(|e| est.solve(e).is_ok()), "{name} N={n}");
            group.bench_with_input(BenchmarkId::new(name, n), &epochs, |b, epochs| {
                let mut k = 0;
                b.iter(|| {
                    let e = &epochs[k % epochs.len()];
                    k += 1;
                    black_box(est.solve(black_box(e)))
                });
            });
        }
    }
    group.finish();
}

fn coarse(c: &mut Criterion) {
    let clarabel = SdpConfig { formulation: Formulation::SecondOrderCone, ..SdpConfig::default() };
    bench_group(c, "coarse", &[("dedicated", SdpConfig::default()), ("clarabel", clarabel)]);
}

fn coarse_l2(c: &mut Criterion) {
    let dedicated = SdpConfig::with_penalty(Penalty::L2);
    let clarabel = SdpConfig { formulation: Formulation::SecondOrderCone, ..dedicated };
    bench_group(c, "coarse_l2", &[("dedicated", dedicated), ("clarabel", clarabel)]);
}

fn variants(c: &mut Criterion) {
    let clarabel = SdpConfig { formulation: Formulation::SecondOrderCone, ..SdpConfig::default() };
    bench_group(
        c,
        "sdp_coarse",
        &[
            ("linf_clarabel_fresh_solver", SdpConfig { reuse_solver: false, ..clarabel }),
            ("l2_dedicated", SdpConfig::with_penalty(Penalty::L2)),
            (
                "l2_clarabel",
                SdpConfig { formulation: Formulation::SecondOrderCone, ..SdpConfig::with_penalty(Penalty::L2) },
            ),
        ],
    );
}

criterion_group!(benches, coarse, coarse_l2, variants);
criterion_main!(benches);
