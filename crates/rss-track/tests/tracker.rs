//! Behaviour of [`RssTracker`] on small simulated drives: noise-free convergence, the
//! Monte-Carlo consistency (NEES) and efficiency against the posterior CRB, one wild
//! reading, a gap, the power offset, the smoother, and positive-definite covariances
//! on garbage input. Reference values are the truth, the χ² mean of the NEES and the
//! bound — never the tracker's own output.

mod nees_support;

use cv2x_rss_model::{Epoch, Error, EstimateFlags, LogDistance, Observation, Position, RsuId, Tracker, VehicleId};
use cv2x_rss_track::bound::matching_pcrb;
use cv2x_rss_track::{Road, RssTrackConfig, RssTracker, TrackPrior};
use nalgebra::{Cholesky, Matrix2, Matrix4, Vector2, Vector4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn model() -> LogDistance {
    LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap()
}

use nees_support::rsus;

/// The epoch at `t` of a vehicle at `p`: the three nearest RSUs, each at its mean power
/// plus `noise()` plus `offset_db`.
fn epoch(t: f64, p: Position, offset_db: f64, noise: impl FnMut() -> f64) -> Epoch {
    epoch_among(&rsus(), t, p, offset_db, noise)
}

/// [`epoch`] with the RSUs of `layout` (ids by index).
fn epoch_among(layout: &[Position], t: f64, p: Position, offset_db: f64, mut noise: impl FnMut() -> f64) -> Epoch {
    let observations = nees_support::nearest(layout, p, 3)
        .into_iter()
        .map(|(i, q)| Observation {
            rsu: RsuId::from(i as u32),
            rsu_position: q,
            rssi_dbm: model().mean_rssi_dbm(nalgebra::distance(&p, &q)) + offset_db + noise(),
            path_loss: model(),
        })
        .collect();
    Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations }
}

fn straight(k: usize) -> (f64, Position) {
    let t = 0.1 * k as f64;
    (t, Position::new(100.0 + 10.0 * t, 1.75))
}

fn is_pd(m: &Matrix2<f64>) -> bool {
    m.iter().all(|v| v.is_finite()) && Cholesky::new(*m).is_some()
}

#[test]
fn a_noise_free_drive_converges_to_the_truth() {
    let mut tracker = RssTracker::new(RssTrackConfig::default()).unwrap();
    let mut last = None;
    for k in 0..150 {
        let (t, p) = straight(k);
        let e = tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
        assert!(is_pd(&e.covariance.unwrap()));
        last = Some((e, p));
    }
    let (e, p) = last.unwrap();
    let err = nalgebra::distance(&e.position, &p);
    assert!(err < 0.05, "error {err} m after 15 s of exact readings");
    let state = tracker.state().unwrap();
    assert!((state.velocity - Vector2::new(10.0, 0.0)).norm() < 0.05, "velocity {}", state.velocity);
    let (b, _) = state.offset_db.unwrap();
    assert!(b.abs() < 0.05, "offset {b} dB with none");
}

#[test]
fn a_constant_power_offset_is_estimated_with_the_position() {
    let mut tracker = RssTracker::new(RssTrackConfig::default()).unwrap();
    let mut err = f64::NAN;
    for k in 0..200 {
        let (t, p) = straight(k);
        err = nalgebra::distance(&tracker.step(&epoch(t, p, 5.0, || 0.0)).unwrap().position, &p);
    }
    let (b, sd) = tracker.state().unwrap().offset_db.unwrap();
    assert!((b - 5.0).abs() < 0.05 && sd < 1.0, "offset {b} ± {sd} dB, truth 5 dB");
    assert!(err < 0.05, "error {err} m");
}

/// A DWNA drive: the truth follows the tracker's own motion model.
fn dwna_truth(rng: &mut ChaCha8Rng, steps: usize, accel: [f64; 2]) -> Vec<(f64, Position)> {
    let (ax, ay) = (Normal::new(0.0, accel[0]).unwrap(), Normal::new(0.0, accel[1]).unwrap());
    let dt = 0.1;
    let (mut x, mut vx, mut y, mut vy) = (100.0, 10.0, 5.25, 0.0);
    (0..steps)
        .map(|k| {
            let out = (dt * k as f64, Position::new(x, y));
            let (a, b) = (ax.sample(rng), ay.sample(rng));
            x += vx * dt + 0.5 * a * dt * dt;
            vx += a * dt;
            y += vy * dt + 0.5 * b * dt * dt;
            vy += b * dt;
            out
        })
        .collect()
}

#[test]
fn monte_carlo_nees_is_chi_square_and_the_rmse_is_at_the_bound() {
    // 30 runs of 12 s with σ = 2 dB readings on a truth drawn from the motion model:
    // after the first 3 s the 2-D position NEES must average 2 (its χ² mean) and the
    // RMSE must sit at the matching posterior CRB (which, for a truth drawn from the
    // model, is a true lower bound of the MSE).
    let accel = [0.3, 0.1];
    let config = RssTrackConfig { accel_sigma_mps2: accel, ..Default::default() };
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let (mut nees, mut sq, mut bound, mut n) = (0.0, 0.0, 0.0, 0usize);
    for _ in 0..30 {
        let truth = dwna_truth(&mut rng, 120, accel);
        let epochs: Vec<Epoch> = truth.iter().map(|&(t, p)| epoch(t, p, 0.0, || noise.sample(&mut rng))).collect();
        let positions: Vec<Position> = truth.iter().map(|x| x.1).collect();
        let b = matching_pcrb(&epochs, &positions, &config).unwrap();
        let mut tracker = RssTracker::new(config.clone()).unwrap();
        for (k, (e, p)) in epochs.iter().zip(&positions).enumerate() {
            let est = tracker.step(e).unwrap();
            if k >= 30 {
                let d = est.position - p;
                let c = est.covariance.unwrap();
                nees += (d.transpose() * c.try_inverse().unwrap() * d)[(0, 0)];
                sq += d.norm_squared();
                bound += b[k].unwrap().mse_m2();
                n += 1;
            }
        }
    }
    let (nees, ratio) = (nees / n as f64, (sq / bound).sqrt());
    assert!((1.6..2.6).contains(&nees), "mean NEES {nees}, χ² mean 2");
    assert!((0.85..1.2).contains(&ratio), "RMSE / PCRB = {ratio}");
}

/// The UKF's consistency test (`crates/ukf-track/tests/integration/consistency.rs`) for
/// this tracker: started from a known prior with the truth drawn from it, the
/// run-averaged NEES of 100 runs lies in the 95 % χ² band on at least 90 % of the 150
/// steps (issue 14's target); told σ/3 it must fail. Seeds 2024–2123 (the harness
/// `nees_band` prints the same setups on seeds 1400–1499).
#[test]
fn from_a_known_start_the_nees_is_in_the_band() {
    use nees_support::{SIGMA_DB, Setup, measure};
    let known =
        |told_sigma_db| Setup { label: "known", told_sigma_db, particles: false, known_start: true, road: false };
    let m = measure(known(SIGMA_DB), 2024);
    assert!(m.inside >= 0.9, "{:.1} % of steps in the band (mean NEES {:.2})", 100.0 * m.inside, m.mean);
    // And efficient: for a truth drawn from the prior and the tracker's models the
    // matching bound is a lower bound of the MSE at every step.
    assert!((0.9..1.15).contains(&m.rmse_over_bound), "RMSE / PCRB = {:.3}", m.rmse_over_bound);
    let over = measure(known(SIGMA_DB / 3.0), 2024);
    assert!(over.inside < 0.1, "told σ/3: {:.1} % of steps in the band", 100.0 * over.inside);
}

/// From a cold start (the SDP fix and the Gaussian-sum bank) with the road given, the
/// same test passes after the first 3 s: the start's modes (direction of travel, the
/// mirror across the RSU row) are resolved and the decided track is consistent. Without
/// the road it fails (docs/tracker.md, "Consistency": runs on the mirror).
#[test]
fn from_a_cold_start_with_the_road_the_nees_is_in_the_band() {
    use nees_support::{SIGMA_DB, Setup, measure};
    let cold = Setup { label: "cold", told_sigma_db: SIGMA_DB, particles: false, known_start: false, road: true };
    let m = measure(cold, 2024);
    assert_eq!(m.off_road_runs, 0, "the truth must stay on the road the tracker is given");
    assert!(m.inside >= 0.9, "{:.1} % of steps in the band (mean NEES {:.2})", 100.0 * m.inside, m.mean);
}

#[test]
fn one_wild_reading_does_not_drag_the_track() {
    // A steady track on exact readings; at 10 s one RSU is obstructed (−25 dB). The
    // Huber likelihood limits that reading's pull; the Gaussian one follows it.
    let run = |huber_k: Option<f64>| {
        let mut tracker = RssTracker::new(RssTrackConfig { huber_k, ..Default::default() }).unwrap();
        let mut jump = 0.0;
        for k in 0..101 {
            let (t, p) = straight(k);
            let mut e = epoch(t, p, 0.0, || 0.0);
            if k == 100 {
                e.observations[0].rssi_dbm -= 25.0;
            }
            jump = nalgebra::distance(&tracker.step(&e).unwrap().position, &p);
        }
        jump
    };
    let (robust, gaussian) = (run(Some(2.0)), run(None));
    assert!(robust < 0.5, "Huber: {robust} m off after one wild reading");
    assert!(gaussian > 2.0 * robust, "Gaussian {gaussian} m against Huber {robust} m");
}

/// The known start of a vehicle at `p` driving at 10 m/s along x, 0.1 s before `t`.
fn known_prior(t: f64, p: Position, sigma_m: f64) -> TrackPrior {
    let covariance = Matrix4::from_diagonal(&Vector4::new(sigma_m * sigma_m, 0.25, sigma_m * sigma_m, 0.04));
    TrackPrior {
        time_s: t - 0.1,
        position: Position::new(p.x - 1.0, p.y),
        velocity: Vector2::new(10.0, 0.0),
        covariance,
        offset_db: Some((0.0, 0.5)),
    }
}

#[test]
fn a_known_start_tracks_from_the_first_epoch_even_with_two_readings() {
    // A cold tracker needs three readings for its first fix; a known start updates on
    // the two it has and reports no start flag (the track did not start here).
    let (t, p) = straight(0);
    let mut two = epoch(t, p, 0.0, || 0.0);
    two.observations.truncate(2);
    let mut cold = RssTracker::new(RssTrackConfig::default()).unwrap();
    assert!(matches!(cold.step(&two), Err(Error::TooFewReadings { .. })));
    let mut known = RssTracker::new(RssTrackConfig::default()).unwrap();
    known.start_from(&known_prior(t, p, 2.0)).unwrap();
    let e = known.step(&two).unwrap();
    assert!(!e.flags.contains(EstimateFlags::INITIALISED), "flags {}", e.flags.names());
    // The prior predicted 0.1 s at 10 m/s lies exactly on the truth; exact readings
    // keep it there.
    assert!(nalgebra::distance(&e.position, &p) < 0.05, "{} against {p}", e.position);
    let stats = known.stats();
    assert_eq!((stats.starts, stats.prior_starts, stats.updates), (1, 1, 1));
    assert_eq!(known.state().unwrap().hypotheses, 1, "no start bank");
    for k in 1..100 {
        let (t, p) = straight(k);
        let e = known.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
        assert!(nalgebra::distance(&e.position, &p) < 0.05, "step {k}: {} against {p}", e.position);
    }
}

#[test]
fn a_gap_restart_keeps_the_direction_of_travel_when_asked_to() {
    // A drive at 10 m/s along x with 6 s of silence (more than the 5 s restart time):
    // a cold restart splits the direction of travel again (five start hypotheses), the
    // switch restarts one hypothesis driving the same way, with the cold lateral prior.
    let drive = |keep: bool| {
        let config = RssTrackConfig { keep_velocity_across_gaps: keep, ..Default::default() };
        let mut tracker = RssTracker::new(config).unwrap();
        for k in 0..50 {
            let (t, p) = straight(k);
            tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
        }
        let (t, p) = straight(110);
        let e = tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
        assert!(e.flags.contains(EstimateFlags::RESTARTED), "flags {}", e.flags.names());
        assert_eq!(tracker.stats().gap_restarts, 1);
        tracker.state().unwrap()
    };
    let cold = drive(false);
    assert_eq!(cold.hypotheses, 5, "a cold restart splits the direction of travel");
    let kept = drive(true);
    assert_eq!(kept.hypotheses, 1, "no split: the direction of travel is known");
    assert!((kept.velocity.x - 10.0).abs() < 1.0, "along speed {} m/s, truth 10", kept.velocity.x);
    assert!(kept.velocity.y.abs() < 0.5, "across speed {} m/s", kept.velocity.y);
}

#[test]
fn a_bad_known_start_is_a_typed_error_and_changes_nothing() {
    let mut tracker = RssTracker::new(RssTrackConfig::default()).unwrap();
    for k in 0..20 {
        let (t, p) = straight(k);
        tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
    }
    let before = tracker.state();
    let (t, p) = straight(20);
    let good = known_prior(t, p, 2.0);
    let mut not_pd = good;
    not_pd.covariance[(0, 0)] = -1.0;
    let mut asymmetric = good;
    asymmetric.covariance[(0, 2)] = 0.5;
    let mut nan_state = good;
    nan_state.velocity.x = f64::NAN;
    let mut zero_offset_sigma = good;
    zero_offset_sigma.offset_db = Some((0.0, 0.0));
    let mut infinite_time = good;
    infinite_time.time_s = f64::INFINITY;
    for (bad, what) in [
        (not_pd, "not positive definite"),
        (asymmetric, "asymmetric"),
        (nan_state, "NaN velocity"),
        (zero_offset_sigma, "offset σ = 0"),
        (infinite_time, "infinite time"),
    ] {
        let err = tracker.start_from(&bad).unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { .. } | Error::NonFinite { .. }), "{what}: {err}");
        assert_eq!(tracker.state(), before, "{what} changed the track");
    }
    assert_eq!(tracker.stats().prior_starts, 0);
}

#[test]
fn a_gap_restarts_the_track_from_the_sdp_fix() {
    let mut tracker = RssTracker::new(RssTrackConfig::default()).unwrap();
    for k in 0..50 {
        let (t, p) = straight(k);
        tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
    }
    // 10 s without readings (longer than the 5 s restart time): the vehicle has moved
    // 100 m; the first epoch after the gap restarts the track at its (exact) SDP fix.
    let (t, p) = straight(150);
    let e = tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
    assert!(e.flags.contains(EstimateFlags::INITIALISED | EstimateFlags::RESTARTED), "flags {}", e.flags.names());
    assert!(nalgebra::distance(&e.position, &p) < 0.5);
    assert_eq!(tracker.stats().gap_restarts, 1);
    let coarse = tracker.last_coarse().unwrap();
    assert!(nalgebra::distance(&coarse.position, &p) < 0.05, "the noise-free SDP fix is exact");
}

#[test]
fn input_errors_are_typed_and_leave_the_track_alone() {
    let mut tracker = RssTracker::new(RssTrackConfig::default()).unwrap();
    let (t, p) = straight(0);
    let mut two = epoch(t, p, 0.0, || 0.0);
    two.observations.truncate(2);
    assert!(matches!(tracker.step(&two), Err(Error::TooFewReadings { needed: 3, got: 2 })));
    tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
    let before = tracker.state();
    let mut bad = epoch(0.1, p, 0.0, || 0.0);
    bad.observations[1].rssi_dbm = f64::NAN;
    assert_eq!(tracker.step(&bad), Err(Error::NonFinite { name: "rssi_dbm" }));
    assert_eq!(tracker.state(), before);
    assert!(matches!(tracker.step(&epoch(-1.0, p, 0.0, || 0.0)), Err(Error::TimeReversed { .. })));
    // Two readings once tracking: an update, not a failure.
    let mut two = epoch(0.1, straight(1).1, 0.0, || 0.0);
    two.observations.truncate(2);
    let e = tracker.step(&two).unwrap();
    assert!(!e.flags.contains(EstimateFlags::PREDICT_ONLY));
}

#[test]
fn the_covariance_stays_positive_definite_on_garbage() {
    // Random RSSI in [−130, 0] dBm, random RSU positions (some at the vehicle), random
    // steps and reading counts: every estimate's covariance must be positive definite.
    for config in [RssTrackConfig::default(), particle_config()] {
        garbage(config);
    }
}

fn garbage(config: RssTrackConfig) {
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let mut tracker = RssTracker::new(config).unwrap();
    let mut t = 0.0;
    let mut estimates = 0;
    for _ in 0..400 {
        t += if rng.random::<f64>() < 0.05 { 8.0 } else { 0.1 * rng.random::<f64>() };
        let n = 1 + (rng.random::<u32>() % 5) as usize;
        let observations = (0..n)
            .map(|i| Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: Position::new(200.0 * rng.random::<f64>() - 100.0, 40.0 * rng.random::<f64>() - 20.0),
                rssi_dbm: -130.0 * rng.random::<f64>(),
                path_loss: model(),
            })
            .collect();
        if let Ok(e) = tracker.step(&Epoch { vehicle: VehicleId::simulated(1), time_s: t, observations }) {
            estimates += 1;
            assert!(is_pd(&e.covariance.unwrap()), "not PD at t = {t}: {:?}", e.covariance);
            assert!(e.position.x.is_finite() && e.position.y.is_finite());
            // (No state right after a divergence restart was decided.)
            if let Some(s) = tracker.state() {
                assert!(is_pd(&s.position_covariance));
            }
        }
    }
    assert!(estimates > 300, "only {estimates} estimates");
}

#[test]
fn the_smoother_beats_the_filter_on_an_offline_log() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let mut tracker = RssTracker::with_history(RssTrackConfig::default()).unwrap();
    let (mut filtered, mut truth) = (Vec::new(), Vec::new());
    for k in 0..300 {
        let (t, p) = straight(k);
        filtered.push(tracker.step(&epoch(t, p, 0.0, || noise.sample(&mut rng))).unwrap().position);
        truth.push(p);
    }
    let smoothed = tracker.smoothed().unwrap();
    assert_eq!(smoothed.len(), truth.len());
    let mse = |est: &mut dyn Iterator<Item = Position>| {
        est.zip(&truth).skip(30).map(|(e, p)| (e - p).norm_squared()).sum::<f64>() / (truth.len() - 30) as f64
    };
    let f = mse(&mut filtered.iter().copied());
    let s = mse(&mut smoothed.iter().map(|s| s.position));
    assert!(s < 0.8 * f, "smoothed MSE {s} against filtered {f}");
    assert!(smoothed.iter().all(|s| is_pd(&s.covariance)));
}

#[test]
fn trackers_are_send_and_sync() {
    fn check<T: Send + Sync + Clone>() {}
    check::<RssTracker>();
    check::<RssTrackConfig>();
}

fn particle_config() -> RssTrackConfig {
    RssTrackConfig::default().with_particle_start(cv2x_rss_track::ParticleStart::default())
}

#[test]
fn a_particle_start_converges_and_hands_over_to_the_iekf() {
    let mut tracker = RssTracker::new(particle_config()).unwrap();
    let mut last = None;
    let mut particles_seen = false;
    for k in 0..150 {
        let (t, p) = straight(k);
        let e = tracker.step(&epoch(t, p, 0.0, || 0.0)).unwrap();
        assert!(is_pd(&e.covariance.unwrap()), "step {k}");
        particles_seen |= tracker.state().unwrap().hypotheses > 1;
        last = Some((e, p));
    }
    let (e, p) = last.unwrap();
    let err = nalgebra::distance(&e.position, &p);
    assert!(err < 0.05, "error {err} m after 15 s of exact readings");
    let stats = tracker.stats();
    assert!(particles_seen && stats.particle_steps > 0, "{stats:?}");
    assert_eq!(stats.particle_handovers + stats.particle_timeouts, 1, "{stats:?}");
    assert_eq!(tracker.state().unwrap().hypotheses, 1);
}

#[test]
fn the_particle_start_is_deterministic_per_vehicle_and_thread_independent() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let drive: Vec<Epoch> = (0..60)
        .map(|k| {
            let (t, p) = straight(k);
            epoch(t, p, 0.0, || noise.sample(&mut rng))
        })
        .collect();
    let other: Vec<Epoch> = drive.iter().map(|e| Epoch { vehicle: VehicleId::simulated(2), ..e.clone() }).collect();
    let run = |epochs: &[Epoch]| {
        let mut tracker = RssTracker::new(particle_config()).unwrap();
        epochs.iter().map(|e| tracker.step(e).unwrap().position).collect::<Vec<Position>>()
    };
    let (a, b) = (run(&drive), run(&drive));
    assert_eq!(a, b, "the same vehicle's readings give the same track");
    // Another vehicle with the same readings has its own stream: its cloud differs.
    let c = run(&other);
    assert_ne!(a[..5], c[..5], "vehicles 1 and 2 share a particle stream");
    // Two vehicles on two threads give what each gives alone.
    let (ta, tc) = std::thread::scope(|s| {
        let ha = s.spawn(|| run(&drive));
        let hc = s.spawn(|| run(&other));
        (ha.join().unwrap(), hc.join().unwrap())
    });
    assert_eq!((ta, tc), (a, c));
}

#[test]
fn the_particle_start_resolves_the_mirror_outside_the_hull() {
    // A cold start 3 m past the first RSU (x = 0), at 7 m/s (25 km/h): the true track and
    // its mirror behind the RSU, driving away, fit the first readings alike. One
    // Gaussian started there follows either (the ablation's "no Gaussian-sum start");
    // the particle cloud must carry both until the readings decide. 20 seeded drives,
    // σ = 2 dB; counted: drives whose error exceeds 10 m after the first 3 s.
    let lost = |config: RssTrackConfig| {
        let mut rng = ChaCha8Rng::seed_from_u64(61);
        let noise = Normal::new(0.0, 2.0).unwrap();
        (0..20)
            .filter(|_| {
                let mut tracker = RssTracker::new(config.clone()).unwrap();
                let mut worst = 0.0f64;
                for k in 0..100 {
                    let t = 0.1 * f64::from(k);
                    let p = Position::new(3.0 + 7.0 * t, 1.75);
                    let e = tracker.step(&epoch(t, p, 0.0, || noise.sample(&mut rng))).unwrap();
                    if k >= 30 {
                        worst = worst.max(nalgebra::distance(&e.position, &p));
                    }
                }
                worst > 10.0
            })
            .count()
    };
    let single = lost(RssTrackConfig { start_bank: None, ..Default::default() });
    let bank = lost(RssTrackConfig::default());
    let particles = lost(particle_config());
    eprintln!("drives lost of 20: one Gaussian {single}, Gaussian-sum start {bank}, particle start {particles}");
    assert!(particles == 0, "the particle start lost {particles} of 20 drives");
    // (Measured when the test was written: 3 of 20.) At least one, or the drive does
    // not exercise the mirror and the first assertion proves nothing.
    assert!(single >= 1, "one Gaussian lost none: the test does not exercise the mirror");
}

// ---------------------------------------------------------------------------------
// Road-aligned motion and heading (`RssTrackConfig::align_to_road`).

/// `p` rotated by `theta` about the origin.
fn rotated(p: Position, theta: f64) -> Position {
    let (s, c) = theta.sin_cos();
    Position::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// The same epoch in a world rotated by `theta`: the RSUs move, the readings (which
/// depend on distances only) stay bit for bit what they were.
fn rotated_epoch(e: &Epoch, theta: f64) -> Epoch {
    let mut e = e.clone();
    for o in &mut e.observations {
        o.rsu_position = rotated(o.rsu_position, theta);
    }
    e
}

fn rotated_road(road: &Road, theta: f64) -> Road {
    Road { centre: road.centre.iter().map(|&p| rotated(p, theta)).collect(), ..road.clone() }
}

/// The test drive of the frame tests: 15 s at 10 m/s in lane 0 of the staggered layout,
/// σ = 2 dB, and the road the layout lines (y ∈ [0, 14] m, extended beyond both ends).
fn frame_drive(seed: u64) -> (Vec<Epoch>, Vec<Position>, Road) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let (mut epochs, mut truth) = (Vec::new(), Vec::new());
    for k in 0..150 {
        let (t, p) = straight(k);
        epochs.push(epoch(t, p, 0.0, || noise.sample(&mut rng)));
        truth.push(p);
    }
    (epochs, truth, Road::straight(-200.0, 1400.0, 0.0, 14.0))
}

/// The tracker's error (distance to the truth) at every epoch of the drive rotated by
/// `theta`, road rotated with it.
fn errors_in_rotated_world(
    config: &RssTrackConfig,
    epochs: &[Epoch],
    truth: &[Position],
    road: &Road,
    theta: f64,
) -> Vec<f64> {
    let config = RssTrackConfig { road: Some(rotated_road(road, theta)), ..config.clone() };
    let mut tracker = RssTracker::new(config).unwrap();
    epochs
        .iter()
        .zip(truth)
        .map(|(e, &p)| {
            nalgebra::distance(&tracker.step(&rotated_epoch(e, theta)).unwrap().position, &rotated(p, theta))
        })
        .collect()
}

/// The largest difference, over the epochs and the rotations 30° and 110°, between the
/// errors in the rotated world and in the original one.
fn frame_dependence(config: &RssTrackConfig, epochs: &[Epoch], truth: &[Position], road: &Road) -> f64 {
    let base = errors_in_rotated_world(config, epochs, truth, road, 0.0);
    [30f64, 110.0]
        .iter()
        .map(|deg| {
            let e = errors_in_rotated_world(config, epochs, truth, road, deg.to_radians());
            e.iter().zip(&base).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn with_the_road_the_track_does_not_depend_on_the_frame() {
    // The same drive, the same readings, the whole world (RSUs, truth, road) rotated by
    // 30° and 110°: with the motion aligned to the road, the errors must be those of
    // the unrotated world to rounding (every step of the tracker is a function of
    // distances and of the road-aligned matrices, which rotate with the world; the SDP
    // start's ℓ∞ fix is rotation invariant up to its solver's tolerance). With the axes
    // fixed to x/y (the switch off) the model rotates with nothing: the same assertion
    // must fail, or the test would not detect the old behaviour.
    //
    // Both starts: the particle start draws its cloud, its accelerations and its
    // regularisation kernel in road coordinates, so a rotated world draws the rotated
    // cloud from the same ChaCha8 stream and the equality is exact there too, not only
    // in distribution. (Measured when the test was written: 1.2e-13 m with the bank,
    // 2.2e-13 m with the particle start, against 3.3 m and 48 m with the axes fixed.)
    // The tolerance, 1e-9 m, is rounding with room for another platform's libm.
    const TOLERANCE_M: f64 = 1e-9;
    let (epochs, truth, road) = frame_drive(30);
    for (name, config) in [("Gaussian-sum start", RssTrackConfig::default()), ("particle start", particle_config())] {
        let aligned = frame_dependence(&config, &epochs, &truth, &road);
        let fixed = frame_dependence(&RssTrackConfig { align_to_road: false, ..config }, &epochs, &truth, &road);
        eprintln!("{name}: largest error difference across frames: aligned {aligned:.3e} m, axes fixed {fixed:.3e} m");
        assert!(aligned < TOLERANCE_M, "{name}: aligned to the road, the error moves by {aligned} m with the frame");
        assert!(
            fixed > 1e6 * TOLERANCE_M,
            "{name}: with the axes fixed the error moves by only {fixed} m: the test cannot tell"
        );
    }
}

#[test]
fn a_road_along_x_gives_the_axis_aligned_tracker_bit_for_bit() {
    // θ = 0: the road-aligned matrices are the axis-aligned ones exactly, so switching
    // the alignment on for the simulator's road (the reproduction's CV2X-LOCA-RSS-road)
    // changes no bit of any estimate, with either start.
    let (epochs, _, road) = frame_drive(31);
    let bits = |config: RssTrackConfig| {
        let mut tracker = RssTracker::new(config).unwrap();
        epochs
            .iter()
            .flat_map(|e| {
                let est = tracker.step(e).unwrap();
                let c = est.covariance.unwrap();
                [est.position.x, est.position.y, c[(0, 0)], c[(0, 1)], c[(1, 1)]].map(f64::to_bits)
            })
            .collect::<Vec<u64>>()
    };
    for base in [RssTrackConfig::default(), particle_config()] {
        let on = base.clone().with_road(road.clone());
        let off = RssTrackConfig { align_to_road: false, ..on.clone() };
        assert_eq!(bits(on), bits(off));
    }
}

#[test]
fn the_matching_bound_with_the_road_does_not_depend_on_the_frame() {
    // The bound of the tracker aligned to the road uses the road-aligned Q and start
    // prior: rotating the world rotates every matrix of its recursion, so the trace of
    // the position bound is the same at every epoch (to rounding), for the filtering and
    // the smoothing bound alike. With the axes fixed it is not (the check detects it).
    use cv2x_rss_track::bound::matching_smoothing_pcrb;
    let (epochs, truth, road) = frame_drive(32);
    let traces = |config: &RssTrackConfig, theta: f64, smoothing: bool| {
        let config = RssTrackConfig { road: Some(rotated_road(&road, theta)), ..config.clone() };
        let e: Vec<Epoch> = epochs.iter().map(|e| rotated_epoch(e, theta)).collect();
        let p: Vec<Position> = truth.iter().map(|&p| rotated(p, theta)).collect();
        let b = if smoothing { matching_smoothing_pcrb(&e, &p, &config) } else { matching_pcrb(&e, &p, &config) };
        b.unwrap().iter().map(|s| s.unwrap().mse_m2()).collect::<Vec<f64>>()
    };
    let spread = |config: &RssTrackConfig, smoothing: bool| {
        let base = traces(config, 0.0, smoothing);
        [30f64, 110.0]
            .iter()
            .flat_map(|d| {
                let t = traces(config, d.to_radians(), smoothing);
                t.into_iter().zip(base.clone()).map(|(a, b)| (a / b - 1.0).abs())
            })
            .fold(0.0, f64::max)
    };
    for smoothing in [false, true] {
        let aligned = spread(&RssTrackConfig::default(), smoothing);
        let fixed = spread(&RssTrackConfig { align_to_road: false, ..Default::default() }, smoothing);
        eprintln!(
            "bound (smoothing: {smoothing}): relative trace change across frames {aligned:.2e}, axes fixed {fixed:.2e}"
        );
        assert!(aligned < 1e-9, "smoothing {smoothing}: {aligned}");
        assert!(fixed > 1e-3, "smoothing {smoothing}: with the axes fixed only {fixed}: the check cannot tell");
    }
    // Along x the aligned bound is the axis-aligned one bit for bit (and, the road
    // being no term of the bound otherwise, the bound without a road).
    let bits = |config: &RssTrackConfig| {
        matching_pcrb(&epochs, &truth, config)
            .unwrap()
            .iter()
            .flat_map(|s| s.unwrap().position_bound.iter().map(|v| v.to_bits()).collect::<Vec<u64>>())
            .collect::<Vec<u64>>()
    };
    let on = RssTrackConfig::default().with_road(road.clone());
    assert_eq!(bits(&on), bits(&RssTrackConfig { align_to_road: false, ..on.clone() }));
    assert_eq!(bits(&on), bits(&RssTrackConfig::default()));
}
/// A drive at `speed` m/s along a road whose centre line at arc length s is `centre(s)`
/// (point and unit tangent): RSUs every 30 m of arc length alternating 8 m right and
/// left of the centre line (the staggered layout of [`rsus`], unrolled), the vehicle
/// 5.25 m right of it (lane 0), the three nearest RSUs heard with σ = 2 dB. Returns
/// the epochs and the truth from arc length 60 m for `steps` steps of 0.1 s.
fn drive_along(
    centre: impl Fn(f64) -> (Position, Vector2<f64>),
    speed: f64,
    steps: usize,
    rng: &mut ChaCha8Rng,
) -> (Vec<Epoch>, Vec<Position>) {
    let at = |s: f64, lateral: f64| {
        let (p, t) = centre(s);
        p + Vector2::new(-t.y, t.x) * lateral
    };
    let layout: Vec<Position> = (0..20).map(|i| at(30.0 * f64::from(i), if i % 2 == 0 { -8.0 } else { 8.0 })).collect();
    let noise = Normal::new(0.0, 2.0).unwrap();
    let (mut epochs, mut truth) = (Vec::new(), Vec::new());
    for k in 0..steps {
        let t = 0.1 * k as f64;
        let p = at(60.0 + speed * t, -5.25);
        epochs.push(epoch_among(&layout, t, p, 0.0, || noise.sample(rng)));
        truth.push(p);
    }
    (epochs, truth)
}

#[test]
fn on_a_quarter_circle_the_road_aligned_track_stays_in_the_corridor() {
    // A quarter circle of radius 300 m (centre line sampled every 1°: the chords are
    // within 1.1 cm of the arc) against the same layout, speed and noise draws on a
    // straight road: 10 seeded drives of 30 s at 12 m/s (43 km/h; centripetal
    // acceleration v²/ρ = 0.48 m/s², inside the across-road σₐ = 1 m/s²), arc length
    // 60–420 m. After the first 3 s every estimate must lie inside the 14 m corridor,
    // and the pooled RMSE on the curve must be at most 1.25 × the straight road's (the
    // factor fixed before the first run: the motion is then constant speed along a
    // curve, which the DWNA model covers, so only a small loss is expected).
    //
    // Measured: 0.819 m on the curve against 0.795 m straight (1.03 ×), 2 estimates
    // outside by at most 1 cm; with the axes fixed 1.60 m, 1091 outside. Before the
    // road-following transition (`model::road_transition`; the rotated Q and start
    // only) this test failed: 1.40 m (1.76 ×), 491 outside — the constant-velocity
    // prediction leaves the curve tangentially and the track lagged 1.1 m to the outside.
    const RADIUS_M: f64 = 300.0;
    const FACTOR: f64 = 1.25;
    let arc = |s: f64| {
        let phi = -std::f64::consts::FRAC_PI_2 + s / RADIUS_M;
        (Position::new(RADIUS_M * phi.cos(), RADIUS_M + RADIUS_M * phi.sin()), Vector2::new(-phi.sin(), phi.cos()))
    };
    let line = |s: f64| (Position::new(s, 7.0), Vector2::new(1.0, 0.0));
    let curved = Road {
        centre: (0..=90).map(|deg| arc(RADIUS_M * f64::from(deg).to_radians()).0).collect(),
        half_width_m: 7.0,
        softness_m: 0.5,
    };
    let straight_road = Road::straight(0.0, 600.0, 0.0, 14.0);
    let run = |road: &Road, align: bool, centre: &dyn Fn(f64) -> (Position, Vector2<f64>)| {
        let config = RssTrackConfig { align_to_road: align, ..RssTrackConfig::default().with_road(road.clone()) };
        let (mut sq, mut n, mut outside, mut worst_excess) = (0.0, 0usize, 0usize, 0.0f64);
        for seed in 0..10 {
            let mut rng = ChaCha8Rng::seed_from_u64(400 + seed);
            let (epochs, truth) = drive_along(centre, 12.0, 300, &mut rng);
            let mut tracker = RssTracker::new(config.clone()).unwrap();
            for (k, (e, p)) in epochs.iter().zip(&truth).enumerate() {
                let est = tracker.step(e).unwrap();
                if k >= 30 {
                    sq += (est.position - p).norm_squared();
                    n += 1;
                    if let Some((e, _)) = road.excess(&est.position) {
                        outside += 1;
                        worst_excess = worst_excess.max(e);
                    }
                }
            }
        }
        ((sq / n as f64).sqrt(), outside, worst_excess)
    };
    let (curve_rmse, curve_outside, curve_excess) = run(&curved, true, &arc);
    let (line_rmse, line_outside, line_excess) = run(&straight_road, true, &line);
    let (fixed_rmse, fixed_outside, fixed_excess) = run(&curved, false, &arc);
    eprintln!(
        "quarter circle: RMSE {curve_rmse:.3} m, {curve_outside} estimates outside (at most {curve_excess:.2} m); \
         straight: {line_rmse:.3} m, {line_outside} outside (at most {line_excess:.2} m); ratio {:.3}; \
         axes fixed on the curve: {fixed_rmse:.3} m, {fixed_outside} outside (at most {fixed_excess:.2} m)",
        curve_rmse / line_rmse
    );
    // "Inside the corridor" up to the softness s of its edges: the road prior is a soft
    // constraint, ((|l| − w)/s)² outside, so a few estimates a few centimetres out are
    // its design, on the straight road too. (The first version of this test asked for
    // none outside and failed on the straight road as well: 3 estimates, at most 4 cm.)
    assert!(
        curve_excess <= curved.softness_m,
        "an estimate {curve_excess} m outside the corridor on the curve ({curve_outside} outside)"
    );
    assert!(curve_rmse <= FACTOR * line_rmse, "curve {curve_rmse} m against straight {line_rmse} m");
}

#[test]
fn on_the_curve_the_frame_does_not_matter_either_and_the_smoother_still_helps() {
    // The quarter circle of the test above, one seeded drive, rotated by 30° and 110°:
    // the road's turns are angles between its directions, so they do not depend on
    // the frame, and the errors must agree to rounding as on the straight road. The
    // smoother (the road-following F in its backward pass) must beat the filter.
    let arc = |s: f64| {
        let phi = -std::f64::consts::FRAC_PI_2 + s / 300.0;
        (Position::new(300.0 * phi.cos(), 300.0 + 300.0 * phi.sin()), Vector2::new(-phi.sin(), phi.cos()))
    };
    let road = Road {
        centre: (0..=90).map(|deg| arc(300.0 * f64::from(deg).to_radians()).0).collect(),
        half_width_m: 7.0,
        softness_m: 0.5,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let (epochs, truth) = drive_along(arc, 12.0, 300, &mut rng);
    let aligned = frame_dependence(&RssTrackConfig::default(), &epochs, &truth, &road);
    assert!(aligned < 1e-9, "on the curve the error moves by {aligned} m with the frame");
    let mut tracker = RssTracker::with_history(RssTrackConfig::default().with_road(road)).unwrap();
    let filtered: Vec<Position> = epochs.iter().map(|e| tracker.step(e).unwrap().position).collect();
    let smoothed = tracker.smoothed().unwrap();
    let mse = |est: &mut dyn Iterator<Item = Position>| {
        est.zip(&truth).skip(30).map(|(e, p)| (e - p).norm_squared()).sum::<f64>() / (truth.len() - 30) as f64
    };
    let (f, s) = (mse(&mut filtered.iter().copied()), mse(&mut smoothed.iter().map(|s| s.position)));
    eprintln!("curve: filtered MSE {f:.3} m², smoothed {s:.3} m²; frame dependence {aligned:.2e} m");
    assert!(s < 0.8 * f, "smoothed MSE {s} against filtered {f}");
}

/// The simulator's layout (`cv2x-scenario`'s staggered road): a near row at y = −1 every
/// 60 m from x = 0 and a far row at y = 15 between them.
fn staggered() -> Vec<Position> {
    (0..40).map(|i| Position::new(30.0 * f64::from(i), if i % 2 == 0 { -1.0 } else { 15.0 })).collect()
}

/// A vehicle at 100 km/h whose readings for the first 10 s are those of its image
/// across the near RSU row (y = −3.75, beyond the row), and from then on its own in lane
/// 0 (y = 1.75, the same x): at 10 s the track is on the mirror, confidently. Returns
/// the across-road error |ŷ − 1.75| of `config`'s track at every epoch (0.1 s apart).
fn started_on_the_mirror(config: RssTrackConfig) -> Vec<f64> {
    let layout = staggered();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let mut tracker = RssTracker::new(config).unwrap();
    (0..200)
        .map(|k| {
            let t = 0.1 * f64::from(k);
            let truth = Position::new(95.0 + 27.8 * t, 1.75);
            let heard = if t < 10.0 { Position::new(truth.x, -3.75) } else { truth };
            let e = epoch_among(&layout, t, heard, 0.0, || noise.sample(&mut rng));
            (tracker.step(&e).unwrap().position.y - truth.y).abs()
        })
        .collect()
}

#[test]
fn a_track_locked_on_the_mirror_across_the_rsu_row_recovers_sooner_with_the_mirror_hypothesis() {
    let with =
        started_on_the_mirror(RssTrackConfig::default().with_mirror(cv2x_rss_track::MirrorHypothesis::default()));
    let without = started_on_the_mirror(RssTrackConfig::default());
    let mean = |e: &[f64]| e.iter().sum::<f64>() / e.len() as f64;
    // Until 10 s both follow the image (5.5 m across); the readings then move.
    assert!(with[95] > 4.0 && without[95] > 4.0, "{} and {} m", with[95], without[95]);
    // Between 1 and 3 s after the switch: the image spawned across the row takes the
    // weight within about a second; the single Gaussian has to climb across the row.
    let (w, wo) = (mean(&with[110..130]), mean(&without[110..130]));
    assert!(w < 1.0, "with the mirror hypothesis: {w} m");
    assert!(wo > 2.0 * w, "without it: {wo} m against {w} m");
    // Both are on the truth's side by the end.
    assert!(mean(&with[180..]) < 1.0 && mean(&without[180..]) < 1.0);
}

/// The straight drive of [`the_smoother_beats_the_filter_on_an_offline_log`] with a
/// history: the tracker, the truth, and the epochs after which the start bank still
/// held several hypotheses.
fn drive_with_history(config: RssTrackConfig) -> (RssTracker, Vec<Position>, Vec<bool>) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let mut tracker = RssTracker::with_history(config).unwrap();
    let (mut truth, mut undecided) = (Vec::new(), Vec::new());
    for k in 0..300 {
        let (t, p) = straight(k);
        tracker.step(&epoch(t, p, 0.0, || noise.sample(&mut rng))).unwrap();
        truth.push(p);
        undecided.push(tracker.state().is_some_and(|s| s.hypotheses > 1));
    }
    (tracker, truth, undecided)
}

#[test]
fn the_start_transient_is_smoothed_from_the_surviving_hypothesis() {
    let (tracker, truth, undecided) = drive_with_history(RssTrackConfig::default());
    let settled = undecided.iter().position(|u| !u).unwrap();
    assert!(settled > 0 && undecided[settled..].iter().all(|u| !u), "one start, undecided for a while: {settled}");
    let (rts, from_start) = (tracker.smoothed_without_start().unwrap(), tracker.smoothed().unwrap());
    assert_eq!(from_start.len(), truth.len());
    // From the step at which the bank settled on, nothing changes: the RTS pass there
    // uses only that step's filtered estimate and the later steps.
    assert_eq!(rts[settled..], from_start[settled..]);
    // Before it, the mixture's filtered estimates give way to the survivor's smoothed
    // ones, measured against the truth.
    let mse = |s: &[cv2x_rss_track::Smoothed]| {
        s[..settled].iter().zip(&truth).map(|(s, p)| (s.position - p).norm_squared()).sum::<f64>() / settled as f64
    };
    let (before, after) = (mse(&rts), mse(&from_start));
    assert!(after < 0.5 * before, "transient MSE {after} m² smoothed from the start against {before} m²");
    assert!(from_start.iter().all(|s| is_pd(&s.covariance)));
}

#[test]
fn without_a_start_bank_the_start_needs_no_smoothing_of_its_own() {
    let config = RssTrackConfig { start_bank: None, ..RssTrackConfig::default() };
    let (tracker, _, undecided) = drive_with_history(config);
    assert!(undecided.iter().all(|u| !u));
    assert_eq!(tracker.smoothed(), tracker.smoothed_without_start());
}

/// A drive at 10 m/s along x from a known start `lag_m` behind the vehicle with a
/// tight covariance (σ 0.5 m) and the offset prior `offset_db` (the truth's is 0): the
/// errors per epoch and the tracker.
fn lagging_start(
    config: RssTrackConfig,
    lag_m: f64,
    offset_db: (f64, f64),
    steps: usize,
    seed: u64,
) -> (Vec<(f64, f64)>, RssTracker) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 2.0).unwrap();
    let mut tracker = RssTracker::new(config).unwrap();
    let (t, p) = straight(0);
    let mut prior = known_prior(t, Position::new(p.x - lag_m, p.y), 0.5);
    prior.offset_db = Some(offset_db);
    tracker.start_from(&prior).unwrap();
    let mut errors = Vec::new();
    for k in 0..steps {
        let (t, p) = straight(k);
        let e = tracker.step(&epoch(t, p, 0.0, || noise.sample(&mut rng))).unwrap();
        errors.push((t, nalgebra::distance(&e.position, &p)));
    }
    (errors, tracker)
}

#[test]
fn the_fix_test_restarts_a_track_that_lags_the_snapshot_fixes() {
    use cv2x_rss_track::Divergence;
    // The readings' test off, so that only the fix test can restart the track.
    let without_nis = RssTrackConfig { divergence: None, ..RssTrackConfig::default() };
    let fix_test = RssTrackConfig { fix_divergence: Some(Divergence::default()), ..without_nis.clone() };
    let (errors, tracker) = lagging_start(fix_test.clone(), 30.0, (0.0, 3.0), 40, 7);
    let stats = tracker.stats();
    // Every epoch fails the test from the first (30 m against σ ≈ 0.5 m and a fix CRB
    // of metres); the restart comes after 1 s of failures, not before.
    assert!(errors.iter().filter(|(t, _)| *t < 0.95).all(|(_, e)| *e > 20.0), "{errors:?}");
    assert_eq!((stats.divergence_restarts, stats.fix_divergence_restarts), (1, 1), "{stats:?}");
    let restarted = errors.iter().find(|(_, e)| *e < 15.0).map(|(t, _)| *t);
    assert!(restarted.is_some_and(|t| (1.0..=1.15).contains(&t)), "restarted at {restarted:?}");
    // Without the test the track crawls: still more than 10 m off after 4 s.
    let (errors, tracker) = lagging_start(without_nis, 30.0, (0.0, 3.0), 40, 7);
    assert_eq!(tracker.stats().divergence_restarts, 0);
    assert!(errors.last().is_some_and(|(_, e)| *e > 10.0), "{errors:?}");
    // A lag whose offset estimate is wrong and confident (+8 ± 0.5 dB, the truth 0):
    // the restart takes the offset's prior again (a restart of any other cause keeps
    // the estimate), so 3 s later the estimate is back near the truth.
    let (_, tracker) = lagging_start(fix_test, 30.0, (8.0, 0.5), 40, 7);
    assert_eq!(tracker.stats().fix_divergence_restarts, 1);
    let offset = tracker.state().and_then(|s| s.offset_db).map(|(b, _)| b);
    assert!(offset.is_some_and(|b| b.abs() < 2.0), "offset after the restart: {offset:?}");
}

#[test]
fn the_fix_test_leaves_a_correct_track_alone() {
    use cv2x_rss_track::Divergence;
    // A correct known start and 60 s of σ = 2 dB readings, three seeds: the fix test
    // (every epoch failing for 1 s at the χ²₂ 0.9999 quantile) never fires, and the
    // track is the one without the test, estimate for estimate.
    let config = RssTrackConfig { fix_divergence: Some(Divergence::default()), ..RssTrackConfig::default() };
    for seed in [1, 2, 3] {
        let (errors, tracker) = lagging_start(config.clone(), 0.0, (0.0, 3.0), 600, seed);
        let stats = tracker.stats();
        assert_eq!((stats.starts, stats.divergence_restarts), (1, 0), "seed {seed}: {stats:?}");
        let (without, _) = lagging_start(RssTrackConfig::default(), 0.0, (0.0, 3.0), 600, seed);
        assert_eq!(errors, without, "seed {seed}");
    }
}
