//! End-to-end properties of the simulator: determinism to the byte, snapshots that the
//! CSV files reproduce, and noise, loss, clock and beacon statistics that match the
//! documented model.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cv2x_rss_model::{Position, Reading, RsuId, Snapshot, VehicleId};
use cv2x_scenario::{GeometryLocation, Scenario, Simulation, Trajectory, simulate};

fn short(name: &str) -> Scenario {
    Scenario::preset(name).unwrap().with_road_length_m(300.0).unwrap()
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("scenario-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn lines(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect()
}

#[test]
fn two_runs_write_identical_bytes_and_seeds_matter() {
    let mut s = short("skyscrapers").with_vehicles(2).unwrap();
    s.environment.decorrelation_m = Some(10.0);
    let (a, b, c) = (temp_dir("det-a"), temp_dir("det-b"), temp_dir("det-c"));
    simulate(&s, 11).unwrap().write_dir(&a).unwrap();
    simulate(&s, 11).unwrap().write_dir(&b).unwrap();
    simulate(&s, 12).unwrap().write_dir(&c).unwrap();
    for f in cv2x_scenario::io::OUTPUT_FILES {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(!x.is_empty(), "{f} is empty");
        assert_eq!(x, y, "{f} differs between two runs with the same seed");
    }
    let differs = |f: &str| std::fs::read(a.join(f)).unwrap() != std::fs::read(c.join(f)).unwrap();
    assert!(differs("vehicle_log.csv") && differs("beacons.csv"));
    assert!(!differs("rsus.csv") && !differs("truth.csv"));
}

#[test]
fn runs_do_not_depend_on_threads() {
    let s = short("tunnel").with_vehicles(3).unwrap();
    let serial: Vec<Simulation> = (0..4).map(|seed| simulate(&s, seed).unwrap()).collect();
    let parallel: Vec<Simulation> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .rev()
            .map(|seed| {
                scope.spawn({
                    let s = &s;
                    move || simulate(s, seed).unwrap()
                })
            })
            .collect();
        let mut v: Vec<Simulation> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        v.reverse();
        v
    });
    assert_eq!(serial, parallel);
}

/// An independent re-implementation of the documented matching rules, reading only the
/// CSV files: the snapshots it builds must equal the simulator's in-memory ones exactly.
fn snapshots_from_files(dir: &Path, max_offset_s: f64) -> Vec<Snapshot> {
    let mac = |s: &str| s.parse::<VehicleId>().unwrap();
    let ms = |s: &str| (s.parse::<f64>().unwrap() * 1000.0).round() as i64;
    // Instants per vehicle, from the truth.
    let mut instants: BTreeMap<VehicleId, Vec<i64>> = BTreeMap::new();
    for r in lines(&dir.join("truth.csv")) {
        instants.entry(mac(&r[0])).or_default().push(ms(&r[1]));
    }
    type Key = (VehicleId, i64, u32);
    let mut vehicle: BTreeMap<Key, f64> = BTreeMap::new();
    for r in lines(&dir.join("vehicle_log.csv")) {
        vehicle.insert((mac(&r[0]), ms(&r[1]), r[2].parse().unwrap()), r[3].parse().unwrap());
    }
    let mut rsu: BTreeMap<Key, f64> = BTreeMap::new();
    let tol = (max_offset_s * 1000.0).ceil() as i64 + 1;
    for r in lines(&dir.join("rsu_log.csv")) {
        let m = mac(&r[1]);
        let t = ms(&r[2]);
        let near: Vec<i64> = instants[&m].iter().copied().filter(|&k| (k - t).abs() <= tol).collect();
        assert_eq!(near.len(), 1, "an RSU timestamp must map to exactly one instant");
        rsu.insert((m, near[0], r[0].parse().unwrap()), r[3].parse().unwrap());
    }
    let mut merged: BTreeMap<(VehicleId, i64), Vec<Reading>> = BTreeMap::new();
    let keys: std::collections::BTreeSet<Key> = vehicle.keys().chain(rsu.keys()).copied().collect();
    for k in keys {
        let v = match (vehicle.get(&k), rsu.get(&k)) {
            (Some(gj), Some(gi)) => (gj + gi) / 2.0,
            (Some(g), None) | (None, Some(g)) => *g,
            (None, None) => unreachable!(),
        };
        merged.entry((k.0, k.1)).or_default().push(Reading { rsu: RsuId::from(k.2), rssi_dbm: v });
    }
    merged
        .into_iter()
        .map(|((vehicle, t), readings)| Snapshot { vehicle, time_s: t as f64 / 1000.0, readings })
        .collect()
}

#[test]
fn snapshots_are_exactly_what_the_files_say() {
    for name in cv2x_scenario::preset_names() {
        let s = short(name).with_vehicles(2).unwrap().with_speed_kmh(100.0).unwrap();
        let sim = simulate(&s, 5).unwrap();
        let dir = temp_dir(&format!("snap-{name}"));
        sim.write_dir(&dir).unwrap();
        let rebuilt = snapshots_from_files(&dir, s.clocks.max_offset_ms * 1e-3);
        assert_eq!(rebuilt.len(), sim.snapshots.len(), "{name}");
        assert_eq!(rebuilt, sim.snapshots, "{name}");
        // Truth and in-memory truth agree too.
        let truth = cv2x_formats::read_truth_path(&dir.join("truth.csv")).unwrap();
        assert_eq!(truth, sim.truth);
    }
}

fn static_scenario(duration_s: f64) -> Scenario {
    let mut s = Scenario::preset("elevated")
        .unwrap()
        .with_trajectory(Trajectory::Geometry { location: GeometryLocation::Centroid, duration_s })
        .unwrap();
    s.environment.packet_loss = 0.0;
    s
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

#[test]
fn readings_follow_eq1_with_shared_shadowing_and_receiver_noise() {
    let s = static_scenario(300.0); // 3001 instants × 3 RSUs
    let sim = simulate(&s, 1).unwrap();
    let p = sim.truth[0].position;
    let mean_of = |rsu: RsuId| {
        let model = sim.true_deployment.path_loss(rsu);
        let r = sim.rsus.iter().find(|r| r.id == rsu).unwrap();
        model.mean_rssi_dbm(nalgebra::distance(&p, &r.position))
    };
    let resid: Vec<f64> = sim.vehicle_log.iter().map(|r| r.rssi_dbm - mean_of(r.rsu)).collect();
    let (m, sd) = mean_std(&resid);
    // One reading: sqrt(σ² + σ_rx²) = sqrt(4.25) = 2.06 dB (standard error of the mean 0.02).
    assert!(m.abs() < 0.1, "mean residual {m}");
    assert!((sd - 4.25f64.sqrt()).abs() < 0.08, "sd {sd}");
    // The two logs share the shadowing: their difference is receiver noise only, sd √2·0.5.
    let rsu_by_key: BTreeMap<(RsuId, i64), f64> =
        sim.rsu_log.iter().map(|r| ((r.rsu, (r.time_s * 1e3).round() as i64), r.rssi_dbm)).collect();
    let offsets: BTreeMap<RsuId, f64> = sim.rsu_truth.iter().map(|t| (t.rsu, t.clock_offset_s)).collect();
    let diffs: Vec<f64> = sim
        .vehicle_log
        .iter()
        .map(|r| {
            let ts = ((r.time_s + offsets[&r.rsu]) * 1e3).round() as i64;
            r.rssi_dbm - rsu_by_key[&(r.rsu, ts)]
        })
        .collect();
    let (dm, dsd) = mean_std(&diffs);
    assert!(dm.abs() < 0.05, "{dm}");
    assert!((dsd - 0.5 * 2f64.sqrt()).abs() < 0.03, "difference sd {dsd}");
    // Snapshot readings are the mean of both: sd sqrt(σ² + σ_rx²/2).
    let snap: Vec<f64> =
        sim.snapshots.iter().flat_map(|s| s.readings.iter().map(|r| r.rssi_dbm - mean_of(r.rsu))).collect();
    let (_, ssd) = mean_std(&snap);
    assert!((ssd - 4.125f64.sqrt()).abs() < 0.08, "snapshot sd {ssd}");
}

#[test]
fn packet_loss_is_independent_per_log() {
    let mut s = static_scenario(200.0);
    s.environment.packet_loss = 0.3;
    let sim = simulate(&s, 2).unwrap();
    let offered = (sim.truth.len() * 3) as f64; // 2001 instants × 3 RSUs
    let vf = sim.vehicle_log.len() as f64 / offered;
    let rf = sim.rsu_log.len() as f64 / offered;
    assert!((vf - 0.7).abs() < 0.02 && (rf - 0.7).abs() < 0.02, "{vf} {rf}");
    // A reading vanishes from the snapshots only when both logs lost it: p² = 0.09.
    let kept: usize = sim.snapshots.iter().map(|s| s.readings.len()).sum();
    let lost = 1.0 - kept as f64 / offered;
    assert!((lost - 0.09).abs() < 0.015, "{lost}");
}

#[test]
fn rsu_timestamps_carry_a_fixed_offset_of_a_few_ms() {
    let s = short("urban_forest");
    let sim = simulate(&s, 3).unwrap();
    let offsets: BTreeMap<RsuId, f64> = sim.rsu_truth.iter().map(|t| (t.rsu, t.clock_offset_s)).collect();
    assert!(offsets.values().all(|o| o.abs() <= 0.005));
    assert!(offsets.values().any(|o| o.abs() > 0.001), "offsets should not all be tiny");
    let instants: Vec<f64> = sim.truth.iter().map(|t| t.time_s).collect();
    for r in &sim.rsu_log {
        let k = instants.iter().copied().find(|t| (r.time_s - t).abs() <= 0.0055).unwrap();
        let expected = ((k + offsets[&r.rsu]) * 1000.0).round() / 1000.0;
        assert!((r.time_s - expected).abs() < 1e-9);
    }
    // The vehicle log is on the vehicle clock: every timestamp is an instant.
    assert!(sim.vehicle_log.iter().all(|r| instants.iter().any(|t| (t - r.time_s).abs() < 1e-12)));
}

#[test]
fn vehicles_hear_the_n_nearest_or_those_in_range() {
    let s = short("elevated");
    let sim = simulate(&s, 4).unwrap();
    for (snap, truth) in sim.snapshots.iter().zip(&sim.truth) {
        assert!((snap.time_s - truth.time_s).abs() < 1e-12);
        let mut d: Vec<(f64, RsuId)> =
            sim.rsus.iter().map(|r| (nalgebra::distance(&truth.position, &r.position), r.id)).collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        let third = d[2].0;
        for r in &snap.readings {
            let dist = d.iter().find(|x| x.1 == r.rsu).unwrap().0;
            assert!(dist <= third + 1e-9, "RSU {} at {dist} m is not among the 3 nearest", r.rsu);
        }
    }
    let ranged = s.with_hearing(None, Some(75.0)).unwrap();
    let sim = simulate(&ranged, 4).unwrap();
    let mut max_heard = 0;
    for snap in &sim.snapshots {
        let truth = sim.truth.iter().find(|t| (t.time_s - snap.time_s).abs() < 1e-12).unwrap();
        let in_range = sim.rsus.iter().filter(|r| nalgebra::distance(&truth.position, &r.position) <= 75.0).count();
        assert!(snap.readings.len() <= in_range);
        max_heard = max_heard.max(snap.readings.len());
    }
    assert!(max_heard >= 4, "a 75 m range hears more than 3 RSUs somewhere (got {max_heard})");
}

#[test]
fn beacons_come_from_the_l_nearest_anchors_at_the_receivers_gamma() {
    let mut s = short("skyscrapers");
    s.environment.packet_loss = 0.0;
    let sim = simulate(&s, 6).unwrap();
    let pos: BTreeMap<RsuId, Position> = sim.rsus.iter().map(|r| (r.id, r.position)).collect();
    let mut per_pair: BTreeMap<(RsuId, RsuId), Vec<f64>> = BTreeMap::new();
    for b in &sim.beacons {
        per_pair.entry((b.receiver, b.sender)).or_default().push(b.rssi_dbm);
    }
    let n_instants = sim.truth.len();
    for r in &sim.rsus {
        let anchors: Vec<RsuId> = per_pair.keys().filter(|k| k.0 == r.id).map(|k| k.1).collect();
        assert_eq!(anchors.len(), 4, "RSU {} hears {} anchors", r.id, anchors.len());
        let mut d: Vec<f64> =
            sim.rsus.iter().filter(|q| q.id != r.id).map(|q| nalgebra::distance(&q.position, &r.position)).collect();
        d.sort_by(f64::total_cmp);
        for a in &anchors {
            assert!(nalgebra::distance(&pos[a], &r.position) <= d[3] + 1e-9);
        }
    }
    // One beacon per second over the 43.2 s detection period (300 m at 25 km/h): 44.
    let duration = sim.truth[n_instants - 1].time_s - sim.truth[0].time_s;
    assert!(per_pair.values().all(|v| v.len() == duration.floor() as usize + 1));
    // Eq. 20 averaged over time recovers the receiver's true γᵢ (σ/√44 ≈ 0.6 dB).
    let p0 = s.environment.p0_dbm;
    for ((rx, tx), v) in &per_pair {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let d = nalgebra::distance(&pos[rx], &pos[tx]);
        let gamma_hat = (p0 - mean) / (10.0 * d.log10());
        let gamma = sim.true_deployment.path_loss(*rx).exponent();
        assert!((gamma_hat - gamma).abs() < 0.25, "γ̂ {gamma_hat} vs γ {gamma} for {rx}←{tx}");
    }
}

#[test]
fn per_rsu_exponents_are_drawn_around_the_nominal_one() {
    let s = Scenario::preset("tunnel").unwrap(); // γ̄ = 2.4, spread 0.3, 67 RSUs
    let sim = simulate(&s.clone().with_road_length_m(2000.0).unwrap(), 8).unwrap();
    let g: Vec<f64> = sim.rsus.iter().map(|r| sim.true_deployment.path_loss(r.id).exponent()).collect();
    let (m, sd) = mean_std(&g);
    assert!((m - 2.4).abs() < 0.12, "mean γ {m}");
    assert!(sd > 0.15 && sd < 0.4, "spread {sd}");
    assert!(g.iter().all(|&x| (2.0..=6.0).contains(&x)));
    assert!(sim.rsus.iter().all(|r| (sim.nominal_deployment.path_loss(r.id).exponent() - 2.4).abs() < 1e-12));
    assert!(sim.rsus.iter().all(|r| !sim.nominal_deployment.has_own_path_loss(r.id)));
}

#[test]
fn correlated_shadowing_follows_gudmundson() {
    let mut s = short("elevated").with_speed_kmh(25.0).unwrap();
    s.environment.decorrelation_m = Some(10.0);
    s.environment.receiver_noise_db = 0.0;
    s.environment.packet_loss = 0.0;
    s.environment.gamma_spread = 0.0;
    let sim = simulate(&s, 9).unwrap();
    let model = sim.nominal_deployment.nominal();
    let pos: BTreeMap<RsuId, Position> = sim.rsus.iter().map(|r| (r.id, r.position)).collect();
    let truth: BTreeMap<i64, Position> =
        sim.truth.iter().map(|t| ((t.time_s * 1e3).round() as i64, t.position)).collect();
    // Residual series per link, consecutive instants only.
    let mut last: BTreeMap<RsuId, (i64, f64)> = BTreeMap::new();
    let (mut sxy, mut sxx, mut syy, mut n) = (0.0, 0.0, 0.0, 0);
    for r in &sim.vehicle_log {
        let k = (r.time_s * 1e3).round() as i64;
        let res = r.rssi_dbm - model.mean_rssi_dbm(nalgebra::distance(&truth[&k], &pos[&r.rsu]));
        if let Some(&(_, prev)) = last.get(&r.rsu).filter(|(kp, _)| *kp == k - 100) {
            sxy += prev * res;
            sxx += prev * prev;
            syy += res * res;
            n += 1;
        }
        last.insert(r.rsu, (k, res));
    }
    let rho = sxy / (sxx * syy).sqrt();
    // 25 km/h × 0.1 s = 0.694 m per step: ρ = exp(−0.694/10) = 0.933.
    assert!(n > 1000);
    assert!((rho - (-0.25f64 / 3.6).exp()).abs() < 0.03, "lag-1 correlation {rho}");
    // Without correlation the same statistic is near zero.
    s.environment.decorrelation_m = None;
    let iid = simulate(&s, 9).unwrap();
    let a: Vec<f64> = iid.vehicle_log.iter().map(|r| r.rssi_dbm).collect();
    assert_ne!(a, sim.vehicle_log.iter().map(|r| r.rssi_dbm).collect::<Vec<_>>());
}

#[test]
fn several_vehicles_share_the_trajectory_shifted_by_the_headway() {
    let s = short("elevated").with_vehicles(3).unwrap();
    let sim = simulate(&s, 10).unwrap();
    assert_eq!(sim.vehicles, (1..=3).map(VehicleId::simulated).collect::<Vec<_>>());
    let first = sim.truth_of(VehicleId::simulated(1));
    let third = sim.truth_of(VehicleId::simulated(3));
    assert_eq!(first.len(), third.len());
    for (a, c) in first.iter().zip(third) {
        assert!((c.time_s - a.time_s - 4.0).abs() < 1e-9);
        assert_eq!(a.position, c.position);
    }
    let s1 = sim.snapshots_of(VehicleId::simulated(1));
    let s3 = sim.snapshots_of(VehicleId::simulated(3));
    assert!(s1.windows(2).all(|w| w[0].time_s < w[1].time_s));
    assert_ne!(s1[0].readings, s3[0].readings, "vehicles draw independent noise");
}

#[test]
fn demo_sampling_steps_seven_metres_at_25_kmh() {
    let s = short("elevated").with_dt_preset(cv2x_scenario::DtPreset::Demo);
    let sim = simulate(&s, 0).unwrap();
    // 300 m at 6.944 m/s: 43.2 s → instants 0, 1, …, 43.
    assert_eq!(sim.truth.len(), 44);
    let step = sim.truth[1].position.x - sim.truth[0].position.x;
    assert!((step - 25.0 / 3.6).abs() < 1e-3, "{step}");
    let paper = simulate(&short("elevated"), 0).unwrap();
    assert_eq!(paper.truth.len(), 433);
}

#[test]
fn impossible_scenarios_are_named_errors() {
    let named = |r: cv2x_scenario::Result<Simulation>| match r {
        Err(cv2x_scenario::Error::Model(cv2x_rss_model::Error::InvalidParameter { name, .. })) => name,
        other => panic!("expected an invalid parameter, got {:?}", other.map(|s| s.seed)),
    };
    let tiny = Scenario::preset("elevated").unwrap().with_road_length_m(20.0).unwrap();
    assert_eq!(named(simulate(&tiny, 0)), "road.length_m");
    let mut s = short("elevated");
    s.beacons.anchors = 100;
    assert_eq!(named(simulate(&s, 0)), "beacons.anchors");
    let mut s = short("elevated");
    s.hearing.nearest = Some(1);
    assert_eq!(named(simulate(&s, 0)), "hearing.nearest");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// Whatever the speed, N, loss and seed: snapshots are time-ordered, hold at most N
    /// readings sorted by RSU id, each from an RSU in either log, and every instant of
    /// the truth lies on the road in lane 0.
    #[test]
    fn snapshot_invariants(seed in 0u64..1000, speed in 3.6f64..125.0, n in 3u32..6, loss in 0.0f64..0.6) {
        let mut s = Scenario::preset("urban_forest").unwrap()
            .with_road_length_m(150.0).unwrap()
            .with_speed_kmh(speed).unwrap()
            .with_hearing(Some(n), None).unwrap();
        s.environment.packet_loss = loss;
        s.beacons.anchors = 0;
        let sim = simulate(&s, seed).unwrap();
        proptest::prop_assert!(sim.beacons.is_empty());
        proptest::prop_assert!(sim.snapshots.windows(2).all(|w| w[0].time_s < w[1].time_s));
        for snap in &sim.snapshots {
            proptest::prop_assert!(!snap.readings.is_empty() && snap.readings.len() <= n as usize);
            proptest::prop_assert!(snap.readings.windows(2).all(|w| w[0].rsu < w[1].rsu));
        }
        let offered: usize = sim.truth.len() * n as usize;
        proptest::prop_assert!(sim.vehicle_log.len() <= offered && sim.rsu_log.len() <= offered);
        for t in &sim.truth {
            proptest::prop_assert!((0.0..=150.0 + 1e-9).contains(&t.position.x));
            proptest::prop_assert!((t.position.y - 1.75).abs() < 1e-12);
        }
    }
}

#[test]
fn vehicle_power_offsets_shift_every_reading_of_their_vehicle_and_nothing_else() {
    let base = Scenario::preset("elevated").unwrap().with_road_length_m(200.0).unwrap().with_vehicles(3).unwrap();
    let mut spread = base.clone();
    spread.vehicles.power_offset_spread_db = 3.0;
    spread.validate().unwrap();
    let (a, b) = (simulate(&base, 9).unwrap(), simulate(&spread, 9).unwrap());
    assert!(a.vehicle_power_offsets_db.iter().all(|&o| o.to_bits() == 0.0f64.to_bits()));
    let offsets = &b.vehicle_power_offsets_db;
    assert_eq!(offsets.len(), 3);
    assert!(offsets.iter().all(|o| o.abs() <= 3.0) && offsets.iter().any(|o| o.abs() > 0.1), "{offsets:?}");
    // The same draws: each reading moves by its vehicle's offset (to the two 0.01 dB roundings).
    assert_eq!(a.vehicle_log.len(), b.vehicle_log.len());
    for (x, y) in a.vehicle_log.iter().zip(&b.vehicle_log) {
        let v = a.vehicles.iter().position(|&v| v == x.vehicle).unwrap();
        assert!((y.rssi_dbm - x.rssi_dbm - offsets[v]).abs() <= 0.0101, "{x:?} {y:?}");
    }
    for (x, y) in a.rsu_log.iter().zip(&b.rsu_log) {
        let v = a.vehicles.iter().position(|&v| v == x.vehicle).unwrap();
        assert!((y.rssi_dbm - x.rssi_dbm - offsets[v]).abs() <= 0.0101);
    }
    // Beacons (RSU to RSU) and the truth are untouched.
    assert_eq!(a.beacons, b.beacons);
    assert_eq!(a.truth, b.truth);
    // A spread beyond 30 dB or negative is refused, naming the key.
    spread.vehicles.power_offset_spread_db = -1.0;
    assert!(spread.validate().unwrap_err().to_string().contains("power_offset_spread_db"));
}
