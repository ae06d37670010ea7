//! Time per filter step of `ukf-track`: one predict (Δt = 0.1 s) plus one update, for
//! the UKF with the 2-D position and the 4-D differenced-state observation, for the
//! linear Kalman filter, and for a whole `Filtered` tracker step around a trivial
//! estimator (the adapter's overhead included).
//!
//! Run with `cargo bench -p cv2x-loca-benches --bench ukf_track`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use cv2x_rss_model::{
    Epoch, Estimate, LogDistance, MethodId, Observation, Position, PositionEstimator, RsuId, Tracker, VehicleId,
};
use cv2x_ukf_track::{
    Cvlc, Filter, Filtered, KalmanFilter, MerweScaled, PositionObservation, ProcessNoise, StateAndCovariance,
    StateObservation, TrackerConfig, Ukf,
};
use nalgebra::{Matrix4, Vector2, Vector4};

/// 1000 deterministic pseudo-measurements along a 25 km/h drive (no RNG needed: a
/// low-discrepancy wiggle stands in for the fix noise).
fn measurements() -> Vec<Vector4<f64>> {
    (0..1000)
        .map(|k| {
            let t = 0.1 * f64::from(k);
            let w = ((f64::from(k) * 0.618_034).fract() - 0.5) * 6.0;
            Vector4::new(6.94 * t + w, 6.94, 1.75 - 0.5 * w, 0.0)
        })
        .collect()
}

fn prior() -> StateAndCovariance {
    StateAndCovariance::new(
        Vector4::new(0.0, 0.0, 1.75, 0.0),
        Matrix4::from_diagonal(&Vector4::new(9.0, 225.0, 9.0, 1.0)),
    )
}

fn steps(c: &mut Criterion) {
    let cv = Cvlc::new(ProcessNoise::Dwna { sigma_long: 0.5, sigma_lat: 1.0 }).unwrap();
    let pos = PositionObservation::with_std(3.0, 3.0).unwrap();
    let full = StateObservation::paper();
    let zs = measurements();
    let mut group = c.benchmark_group("filter_step");

    group.bench_function(BenchmarkId::new("ukf", "obs2"), |b| {
        let mut f = Ukf::new(cv, MerweScaled::default(), prior(), 0.0).unwrap();
        let mut k = 0usize;
        b.iter(|| {
            k += 1;
            f.predict_to(0.1 * k as f64).unwrap();
            let z = &zs[k % zs.len()];
            black_box(f.update(&pos, &Vector2::new(z[0], z[2])).unwrap());
        });
    });
    group.bench_function(BenchmarkId::new("ukf", "obs4"), |b| {
        let mut f = Ukf::new(cv, MerweScaled::default(), prior(), 0.0).unwrap();
        let mut k = 0usize;
        b.iter(|| {
            k += 1;
            f.predict_to(0.1 * k as f64).unwrap();
            black_box(f.update(&full, &zs[k % zs.len()]).unwrap());
        });
    });
    group.bench_function(BenchmarkId::new("kf", "obs2"), |b| {
        let mut f = KalmanFilter::new(cv, prior(), 0.0).unwrap();
        let mut k = 0usize;
        b.iter(|| {
            k += 1;
            f.predict_to(0.1 * k as f64).unwrap();
            let z = &zs[k % zs.len()];
            black_box(f.update(&pos, &Vector2::new(z[0], z[2])).unwrap());
        });
    });
    group.finish();
}

/// A stand-in estimator returning a precomputed fix per epoch (so the benchmark times the
/// tracker, not a solver).
struct Replay(Vec<Position>);

impl PositionEstimator for Replay {
    type Error = std::convert::Infallible;
    fn method(&self) -> MethodId {
        MethodId::Sdp
    }
    fn estimate(&self, e: &Epoch) -> Result<Estimate, Self::Error> {
        let k = (e.time_s * 10.0).round() as usize % self.0.len();
        Ok(Estimate::fix(e.time_s, self.0[k], MethodId::Sdp))
    }
}

fn tracker_step(c: &mut Criterion) {
    let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
    let observations: Vec<Observation> = (0..3)
        .map(|i| Observation {
            rsu: RsuId::from(i),
            rsu_position: Position::new(60.0 * f64::from(i), 0.0),
            rssi_dbm: -70.0,
            path_loss: model,
        })
        .collect();
    let fixes: Vec<Position> = measurements().iter().map(|z| Position::new(z[0], z[2])).collect();
    let mut group = c.benchmark_group("tracker_step");
    for (name, config) in
        [("cvlc", TrackerConfig::cvlc()), ("paper", TrackerConfig::paper()), ("linear_cv", TrackerConfig::linear_cv())]
    {
        group.bench_function(BenchmarkId::new("filtered", name), |b| {
            let mut tr = Filtered::new(Replay(fixes.clone()), config.clone(), MethodId::SdpUkf).unwrap();
            let mut epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations: observations.clone() };
            let mut k = 0usize;
            b.iter(|| {
                k += 1;
                epoch.time_s = 0.1 * k as f64;
                black_box(tr.step(&epoch).unwrap());
            });
        });
    }
    group.finish();
}

criterion_group!(benches, steps, tracker_step);
criterion_main!(benches);
