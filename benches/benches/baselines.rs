//! Time per fix of every Table III baseline (`baselines` crate) at N = 3 and N = 6 heard
//! RSUs, for the paper's §VI comparison (8.26, 9.42 and 11.28 ms for SDP-LSRE, SDP-ML-KF
//! and CV2X-LOCA in MATLAB + CVX).
//!
//! Every method is built from the registry (`cv2x_baselines::build`) and driven as a
//! `Tracker` over a pre-generated 25 km/h drive of 1,000 epochs (Table II layout: RSUs
//! every 60 m on both sides of a 14 m road, σ = 2 dB, γ = 3), so a per-snapshot method's
//! time is one `estimate` and a tracker's one `step` (predict + update + its coarse fix).
//! The epochs are built outside the timed region; when a measurement needs more steps
//! than the drive has, the tracker is reset between passes, outside the timing. A second
//! group times the one-off calibration fits of GRNN-UKF and CF-LS-UKF.

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use cv2x_baselines::{CalibrationPair, CurveFit, Grnn, GrnnConfig, GroundTruth, MethodInputs, RangeCalibration};
use cv2x_rss_model::{Epoch, LogDistance, Observation, Position, RsuId, VehicleId};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const STEPS: usize = 1000;

fn drive(n: usize, model: &LogDistance, seed: u64) -> (Vec<Epoch>, GroundTruth) {
    let rsus: Vec<Position> = (0..14)
        .flat_map(|k| [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k), 15.0)])
        .collect();
    let vehicle = VehicleId::simulated(1);
    let noise = Normal::new(0.0, model.sigma_db()).expect("σ is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut truth = GroundTruth::new(1e-3).expect("tolerance is valid");
    let epochs = (0..STEPS)
        .map(|k| {
            let t = 0.1 * k as f64;
            let p = Position::new(20.0 + 25.0 / 3.6 * t, 5.25);
            truth.insert(vehicle, t, p).expect("finite truth");
            let mut ids: Vec<usize> = (0..rsus.len()).collect();
            ids.sort_by(|a, b| nalgebra::distance(&p, &rsus[*a]).total_cmp(&nalgebra::distance(&p, &rsus[*b])));
            ids.truncate(n);
            ids.sort_unstable();
            let observations = ids
                .iter()
                .map(|&i| Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: rsus[i],
                    rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&p, &rsus[i])) + noise.sample(&mut rng),
                    path_loss: *model,
                })
                .collect();
            Epoch { vehicle, time_s: t, observations }
        })
        .collect();
    (epochs, truth)
}

fn calibration(model: &LogDistance, seed: u64) -> RangeCalibration {
    let noise = Normal::new(0.0, model.sigma_db()).expect("σ is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pairs = (0..500)
        .map(|k| {
            let d = 1.0 + 0.4 * k as f64;
            CalibrationPair { rssi_dbm: model.mean_rssi_dbm(d) + noise.sample(&mut rng), distance_m: d }
        })
        .collect();
    RangeCalibration::new(pairs).expect("valid calibration")
}

fn per_fix(c: &mut Criterion) {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).expect("valid model");
    let cal = Arc::new(calibration(&model, 2));
    let mut group = c.benchmark_group("baselines_per_fix");
    group.measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500)).sample_size(20);
    for n in [3usize, 6] {
        let (epochs, truth) = drive(n, &model, 1);
        let inputs = MethodInputs { truth: Some(Arc::new(truth)), calibration: Some(cal.clone()) };
        for method in cv2x_baselines::baselines() {
            let mut tracker = cv2x_baselines::build(method, &inputs).expect("registry builds every method");
            group.bench_with_input(BenchmarkId::new(method.name(), n), &epochs, |b, epochs| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    let mut done = 0u64;
                    while done < iters {
                        tracker.reset();
                        let take = ((iters - done) as usize).min(epochs.len());
                        let start = Instant::now();
                        for e in &epochs[..take] {
                            // Errors (e.g. a degenerate epoch) are part of the cost too.
                            let _ = black_box(tracker.step(black_box(e)));
                        }
                        total += start.elapsed();
                        done += take as u64;
                    }
                    total
                });
            });
        }
    }
    group.finish();
}

/// One-off set-up cost of the calibrated methods: fitting GRNN (leave-one-out over the
/// bandwidth grid) and the CF curve on the scenario's default 500 pairs.
fn calibration_fit(c: &mut Criterion) {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).expect("valid model");
    let cal = calibration(&model, 2);
    let mut group = c.benchmark_group("baselines_calibration_fit");
    group.measurement_time(Duration::from_secs(3)).sample_size(10);
    group.bench_function("GRNN/500", |b| b.iter(|| Grnn::fit(black_box(&cal), &GrnnConfig::default())));
    group.bench_function("CF/500", |b| b.iter(|| CurveFit::fit(black_box(&cal))));
    group.finish();
}

criterion_group!(benches, per_fix, calibration_fit);
criterion_main!(benches);
