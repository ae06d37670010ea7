//! Time per step of CV2X-LOCA-RSS (`cv2x-rss-track`): one vehicle's epochs of a simulated
//! Table III drive (elevated road, 25 km/h, N = 3 nearest RSUs, Δt = 0.1 s), stepped in
//! order; at the end of the drive the tracker is reset and the drive starts again, so the
//! cold starts (the SDP fix and the Gaussian-sum bank) are in the average in their true
//! proportion. Default settings, the simulator's true path-loss model (no C-RSU stage: the
//! stage runs once per deployment, not per step). With the road prior on and off, and with
//! the particle-filter start instead of the Gaussian-sum bank. The `start_*` benchmarks
//! step the drive's first 2 s only (then reset): the cost of a step while the start
//! runs, the bank's against the particle filter's. `step_fix_test/3` is the default with
//! the opt-in test against the snapshot fix (`RssTrackConfig::fix_divergence`: an SDP
//! fix and its CRB per epoch).
//!
//! Run with `cargo bench -p cv2x-loca-benches --bench rss_track`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use cv2x_rss_model::{Epoch, Tracker};
use cv2x_rss_track::{Divergence, ParticleStart, Road, RssTrackConfig, RssTracker};
use cv2x_scenario::{Scenario, simulate};

/// The epochs of the first vehicle of one seeded elevated-road drive.
fn epochs() -> (Vec<Epoch>, Road) {
    let scenario = Scenario::preset("elevated").and_then(|s| s.with_road_length_m(600.0)).expect("the preset");
    let sim = simulate(&scenario, 7).expect("the simulation");
    let first = sim.snapshots[0].vehicle;
    let epochs = sim
        .snapshots
        .iter()
        .filter(|s| s.vehicle == first)
        .map(|s| sim.true_deployment.resolve(s).expect("a known RSU"))
        .collect();
    (epochs, Road::straight(0.0, 600.0, 0.0, 14.0))
}

fn steps(c: &mut Criterion) {
    let (epochs, road) = epochs();
    let mut group = c.benchmark_group("rss_track");
    let particles = RssTrackConfig::default().with_particle_start(ParticleStart::default());
    // 20 epochs at Δt = 0.1 s: the first 2 s, while the start hypotheses are undecided.
    let start = 20;
    for (name, config, length) in [
        ("step/3", RssTrackConfig::default(), epochs.len()),
        ("step_road/3", RssTrackConfig::default().with_road(road.clone()), epochs.len()),
        ("step_particle_start/3", particles.clone(), epochs.len()),
        (
            "step_fix_test/3",
            RssTrackConfig { fix_divergence: Some(Divergence::default()), ..RssTrackConfig::default() },
            epochs.len(),
        ),
        ("start_bank/3", RssTrackConfig::default(), start),
        ("start_particles/3", particles, start),
    ] {
        group.bench_function(BenchmarkId::from_parameter(name), |b| {
            let mut t = RssTracker::new(config.clone()).expect("valid settings");
            let mut k = 0usize;
            b.iter(|| {
                if k == length {
                    t.reset();
                    k = 0;
                }
                let out = t.step(&epochs[k]);
                k += 1;
                black_box(out.ok())
            });
        });
    }
    group.finish();
}

criterion_group!(benches, steps);
criterion_main!(benches);
