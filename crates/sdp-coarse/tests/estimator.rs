//! Integration tests of the coarse-positioning estimator: noise-free recovery, the
//! invariances, the lower bound of Remark 4, numerics, errors and determinism.

mod common;

use common::{inside_hull, model, noise_free, noisy, random_instances, well_posed};
use cv2x_rss_model::{Epoch, EstimateFlags, LogDistance, MethodId, Position, PositionEstimator};
use cv2x_sdp_coarse::{Error, Penalty, SdpConfig, SdpEstimator, SolverStatus};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The tolerance at which noise-free fixes are micrometre-exact (see `SdpConfig::tolerance`).
const TIGHT: f64 = 1e-10;

fn estimator(penalty: Penalty, tolerance: f64) -> SdpEstimator {
    SdpEstimator::new(SdpConfig { penalty, tolerance, ..SdpConfig::default() }).unwrap()
}

fn point() -> impl Strategy<Value = Position> {
    (-100.0f64..100.0, -30.0f64..30.0).prop_map(|(x, y)| Position::new(x, y))
}

fn rsus(n: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = Vec<Position>> {
    proptest::collection::vec(point(), n)
}

/// Rotates by `angle` and translates by `shift`.
fn moved(p: &Position, angle: f64, shift: (f64, f64)) -> Position {
    let (s, c) = angle.sin_cos();
    Position::new(c * p.x - s * p.y + shift.0, s * p.x + c * p.y + shift.1)
}

fn moved_epoch(e: &Epoch, angle: f64, shift: (f64, f64)) -> Epoch {
    let mut out = e.clone();
    for o in &mut out.observations {
        o.rsu_position = moved(&o.rsu_position, angle, shift);
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// With exact ranges the relaxation is tight and its optimum is the true position:
    /// all ratios 1, so f(μ̂) = 1 (ℓ∞), and tr X̂ = ‖θ̂‖². The vehicle is a convex
    /// combination of the RSUs, i.e. inside their hull.
    #[test]
    fn noise_free_fixes_inside_the_hull_are_exact(
        rsus in rsus(3..=10),
        weights in proptest::collection::vec(0.05f64..1.0, 10),
    ) {
        let total: f64 = weights[..rsus.len()].iter().sum();
        let v = rsus.iter().zip(&weights).fold(Position::origin(), |acc, (p, w)| acc + p.coords * (w / total));
        prop_assume!(well_posed(&rsus, &v) && inside_hull(&rsus, &v));
        let fix = estimator(Penalty::LInf, TIGHT).solve(&noise_free(&rsus, v)).unwrap();
        prop_assert!(nalgebra::distance(&fix.position, &v) <= 1e-6, "error {}", nalgebra::distance(&fix.position, &v));
        prop_assert!((fix.lower_bound - 1.0).abs() <= 1e-7);
        prop_assert!(fix.relaxation_gap_m2.abs() <= 1e-4);
    }

    /// The same outside the hull: beyond the RSUs along the road, up to 120 m away.
    #[test]
    fn noise_free_fixes_outside_the_hull_are_exact(
        rsus in rsus(3..=10),
        dx in 5.0f64..120.0,
        y in -40.0f64..40.0,
    ) {
        let xmax = rsus.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
        let v = Position::new(xmax + dx, y);
        prop_assume!(well_posed(&rsus, &v));
        prop_assert!(!inside_hull(&rsus, &v));
        let fix = estimator(Penalty::LInf, TIGHT).solve(&noise_free(&rsus, v)).unwrap();
        prop_assert!(nalgebra::distance(&fix.position, &v) <= 1e-6, "error {}", nalgebra::distance(&fix.position, &v));
        prop_assert!((fix.lower_bound - 1.0).abs() <= 1e-7);
    }

    /// The ℓ1 and ℓ2 penalties have the same noise-free optimum (f(μ̂) = N and √N).
    /// They are solved at Clarabel's default tolerance: tighter ones make a few of these
    /// exactly-degenerate instances stop at `InsufficientProgress` (see the crate docs),
    /// and the error bound is correspondingly looser.
    #[test]
    fn noise_free_fixes_are_exact_for_l1_and_l2(rsus in rsus(3..=10), v in point()) {
        prop_assume!(well_posed(&rsus, &v));
        let n = rsus.len() as f64;
        let e = noise_free(&rsus, v);
        for (penalty, value) in [(Penalty::L2, n.sqrt()), (Penalty::L1, n)] {
            let fix = estimator(penalty, 1e-8).solve(&e).unwrap();
            prop_assert!(nalgebra::distance(&fix.position, &v) <= 1e-4, "{penalty:?}");
            prop_assert!((fix.lower_bound - value).abs() <= 1e-6 * value, "{penalty:?}");
        }
    }

    /// Reversing the readings changes nothing but the rounding.
    #[test]
    fn the_fix_does_not_depend_on_the_order_of_the_readings(seed in 0u64..1_000_000) {
        let (rsus, v) = random_instances(seed, 1).remove(0);
        let e = noisy(&rsus, v, &mut ChaCha8Rng::seed_from_u64(seed));
        let mut reversed = e.clone();
        reversed.observations.reverse();
        let est = SdpEstimator::default();
        let (a, b) = (est.solve(&e).unwrap(), est.solve(&reversed).unwrap());
        prop_assert!(nalgebra::distance(&a.position, &b.position) <= 1e-4);
        prop_assert!((a.lower_bound - b.lower_bound).abs() <= 1e-6 * a.lower_bound);
        let mut mu_b = b.mu.clone();
        mu_b.reverse();
        for (x, y) in a.mu.iter().zip(&mu_b) {
            prop_assert!((x - y).abs() <= 1e-4 * x);
        }
    }

    /// Rotating and translating the frame moves the fix with it (noisy readings): the
    /// position to 0.1 mm, the lower bound to 10⁻⁶, the relaxation gap to 10⁻³ relative
    /// plus the zero-gap threshold the estimator grants an interior-point iterate
    /// (10⁻⁶·L² at the default tolerance, L the crate's length scale): an iterate's gap
    /// is only as accurate as the solver, e.g. 5.5·10⁻⁷·L² ≈ 1.7·10⁻³ m² where the exact
    /// optimum, found in the other frame, has gap 0 (`estimator.proptest-regressions`).
    #[test]
    fn the_fix_moves_with_the_frame(seed in 0u64..1_000_000, angle in 0.0f64..std::f64::consts::TAU,
                                    sx in -1e4f64..1e4, sy in -1e4f64..1e4) {
        let (rsus, v) = random_instances(seed, 1).remove(0);
        let e = noisy(&rsus, v, &mut ChaCha8Rng::seed_from_u64(seed));
        let est = SdpEstimator::default();
        let (a, b) = (est.solve(&e).unwrap(), est.solve(&moved_epoch(&e, angle, (sx, sy))).unwrap());
        prop_assert!(nalgebra::distance(&moved(&a.position, angle, (sx, sy)), &b.position) <= 1e-4);
        prop_assert!((a.lower_bound - b.lower_bound).abs() <= 1e-6 * a.lower_bound);
        let n = e.observations.len() as f64;
        let c = e.observations.iter().fold(Position::origin(), |acc, o| acc + o.rsu_position.coords / n);
        let l2 = e.observations.iter().map(|o| (o.rsu_position - c).norm_squared() + o.squared_range_m2()).sum::<f64>() / n;
        let gap_tol = 1e-3 * (1.0 + a.relaxation_gap_m2.abs()) + 1e-6 * l2;
        prop_assert!((a.relaxation_gap_m2 - b.relaxation_gap_m2).abs() <= gap_tol);
    }

    /// Noise-free, every penalty's fix is frame-independent to the micrometre.
    #[test]
    fn noise_free_fixes_move_with_the_frame(seed in 0u64..1_000_000, angle in 0.0f64..std::f64::consts::TAU) {
        let (rsus, v) = random_instances(seed, 1).remove(0);
        let e = noise_free(&rsus, v);
        let shift = (3.7e4, -2.2e4);
        let fix = estimator(Penalty::LInf, TIGHT).solve(&moved_epoch(&e, angle, shift)).unwrap();
        prop_assert!(nalgebra::distance(&fix.position, &moved(&v, angle, shift)) <= 1e-6);
    }

    /// Remark 4: f(μ̂) bounds the optimal value of Eq. 9 from below, so it is at most
    /// the Eq. 9 objective at *any* position: the truth, the fix, and random points.
    #[test]
    fn the_relaxation_value_is_a_lower_bound_of_eq_9(seed in 0u64..1_000_000) {
        let (rsus, v) = random_instances(seed, 1).remove(0);
        let e = noisy(&rsus, v, &mut ChaCha8Rng::seed_from_u64(seed));
        for penalty in [Penalty::LInf, Penalty::L2, Penalty::L1] {
            let est = estimator(penalty, 1e-8);
            let fix = est.solve(&e).unwrap();
            let slack = 1.0 + 1e-6;
            let mut candidates = vec![v, fix.position];
            for k in 0..50 {
                let a = k as f64 * 0.7;
                candidates.push(Position::new(v.x + 30.0 * a.cos() * (k as f64 / 50.0), v.y + 15.0 * a.sin()));
            }
            for c in candidates {
                let value = est.objective(&e, &c).unwrap();
                prop_assert!(fix.lower_bound <= value * slack, "{penalty:?}: f(μ̂) = {} > {} at {c}", fix.lower_bound, value);
            }
            // θ̂ is feasible for Eq. 9: the reported upper bound is its objective there.
            prop_assert!((fix.objective_at_fix - est.objective(&e, &fix.position).unwrap()).abs() <= 1e-9 * fix.objective_at_fix);
            prop_assert!(fix.optimality_gap() >= -1e-6 * fix.lower_bound);
        }
    }
}

/// The minimum of Eq. 9 found by brute force (a fine grid, then a shrinking pattern
/// search), an independent estimate of the value Remark 4 bounds.
fn brute_force_minimum(est: &SdpEstimator, e: &Epoch, centre: Position, half: f64) -> (Position, f64) {
    let f = |p: &Position| est.objective(e, p).unwrap();
    let mut best = (centre, f(&centre));
    let steps = 120;
    for i in 0..=steps {
        for j in 0..=steps {
            let p = Position::new(
                centre.x - half + 2.0 * half * i as f64 / steps as f64,
                centre.y - half + 2.0 * half * j as f64 / steps as f64,
            );
            let v = f(&p);
            if v < best.1 {
                best = (p, v);
            }
        }
    }
    let mut h = 2.0 * half / steps as f64;
    while h > 1e-7 {
        let mut improved = false;
        for (dx, dy) in [(h, 0.0), (-h, 0.0), (0.0, h), (0.0, -h), (h, h), (-h, -h), (h, -h), (-h, h)] {
            let p = Position::new(best.0.x + dx, best.0.y + dy);
            let v = f(&p);
            if v < best.1 {
                best = (p, v);
                improved = true;
            }
        }
        if !improved {
            h /= 2.0;
        }
    }
    best
}

#[test]
fn the_lower_bound_holds_against_a_brute_force_minimum_and_is_tight_without_a_gap() {
    let mut tight = 0;
    for seed in 0..12u64 {
        let (rsus, v) = random_instances(100 + seed, 1).remove(0);
        let e = noisy(&rsus, v, &mut ChaCha8Rng::seed_from_u64(seed));
        let est = estimator(Penalty::LInf, TIGHT);
        let fix = est.solve(&e).unwrap();
        let (_, min) = brute_force_minimum(&est, &e, v, 60.0);
        assert!(fix.lower_bound <= min * (1.0 + 1e-6), "seed {seed}: f(μ̂) = {} > min {min}", fix.lower_bound);
        if fix.relaxation_gap_m2.abs() <= 1e-3 {
            // Remark 4: a tight relaxation solves Eq. 9 globally, so no point the search
            // finds may beat the fix (the search itself may stop short on a kink).
            tight += 1;
            assert!(fix.objective_at_fix <= min * (1.0 + 1e-6), "seed {seed}: {} > {min}", fix.objective_at_fix);
            assert!(fix.optimality_gap() <= 1e-5 * fix.lower_bound, "seed {seed}: gap {}", fix.optimality_gap());
        }
    }
    assert!(tight >= 3, "only {tight} tight instances: the check above never ran");
}

#[test]
fn collinear_rsus_give_the_foot_of_the_perpendicular_and_its_squared_distance_as_gap() {
    // RSUs on the x axis cannot tell the vehicle at (25, 6) from its mirror (25, −6).
    // With exact ranges the optimal set is the segment between the two (τ = 25² + 6²,
    // θ₁ = 25, |θ₂| ≤ 6, μ = 1); the problem is symmetric under θ₂ ↦ −θ₂, so the
    // interior-point method's limit is its centre (25, 0), with gap τ − ‖θ‖² = 36 m².
    let rsus = [Position::new(0.0, 0.0), Position::new(40.0, 0.0), Position::new(90.0, 0.0)];
    let v = Position::new(25.0, 6.0);
    let fix = estimator(Penalty::LInf, TIGHT).solve(&noise_free(&rsus, v)).unwrap();
    assert!(nalgebra::distance(&fix.position, &Position::new(25.0, 0.0)) <= 1e-4, "{}", fix.position);
    assert!((fix.relaxation_gap_m2 - 36.0).abs() <= 1e-3, "gap {}", fix.relaxation_gap_m2);
    // The relaxation still attains the noise-free value 1 (a lower bound, now strict:
    // at the fix the ranges are off by 6 m across).
    assert!((fix.lower_bound - 1.0).abs() <= 1e-7);
    let r0 = (25.0f64 * 25.0 + 36.0) / (25.0 * 25.0);
    assert!(
        (fix.objective_at_fix - r0.max((15.0f64 * 15.0 + 36.0) / 225.0).max((65.0f64 * 65.0 + 36.0) / 4225.0)).abs()
            < 1e-6
    );
}

#[test]
fn a_utm_sized_instance_solves_like_its_local_copy() {
    // Real deployments use projected coordinates: ‖φ‖² ≈ 1.6·10¹³ m² without centring.
    let local =
        [Position::new(0.0, -1.0), Position::new(60.0, -1.0), Position::new(30.0, 15.0), Position::new(90.0, 15.0)];
    let v = Position::new(41.0, 5.25);
    let origin = (500_123.4, 4_000_567.8);
    let utm: Vec<Position> = local.iter().map(|p| Position::new(p.x + origin.0, p.y + origin.1)).collect();
    let est = estimator(Penalty::LInf, TIGHT);
    let fix = est.solve(&noise_free(&utm, Position::new(v.x + origin.0, v.y + origin.1))).unwrap();
    assert_eq!(fix.status, SolverStatus::Solved);
    assert!((fix.position.x - origin.0 - v.x).abs() <= 1e-6 && (fix.position.y - origin.1 - v.y).abs() <= 1e-6);
    // And a noisy UTM instance gives the local fix shifted.
    let e = noisy(&local, v, &mut ChaCha8Rng::seed_from_u64(3));
    let a = SdpEstimator::default().solve(&e).unwrap();
    let b = SdpEstimator::default().solve(&moved_epoch(&e, 0.0, origin)).unwrap();
    assert!(
        (b.position.x - origin.0 - a.position.x).abs() <= 1e-4
            && (b.position.y - origin.1 - a.position.y).abs() <= 1e-4
    );
}

#[test]
fn per_reading_exponents_are_used() {
    // Heterogeneous γᵢ (as corrected by C-RSU): each reading carries its own model, so
    // noise-free readings are still exact, whereas the nominal γ = 3 for all is not.
    let rsus =
        [Position::new(0.0, -1.0), Position::new(60.0, -1.0), Position::new(30.0, 15.0), Position::new(0.0, 15.0)];
    let v = Position::new(22.0, 7.0);
    let models: Vec<LogDistance> = [2.2, 3.6, 4.5, 2.8].iter().map(|&g| model().with_exponent(g).unwrap()).collect();
    let e = common::epoch_with(&rsus, v, &models, &[0.0; 4]);
    let est = estimator(Penalty::LInf, TIGHT);
    assert!(nalgebra::distance(&est.solve(&e).unwrap().position, &v) <= 1e-6);
    let mut nominal = e.clone();
    nominal.observations.iter_mut().for_each(|o| o.path_loss = model());
    assert!(nalgebra::distance(&est.solve(&nominal).unwrap().position, &v) > 0.5);
}

#[test]
fn bad_epochs_are_typed_errors() {
    let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
    let e = noise_free(&rsus, Position::new(20.0, 5.0));
    let est = SdpEstimator::default();
    let mut two = e.clone();
    two.observations.pop();
    assert!(matches!(est.solve(&two), Err(Error::Model(cv2x_rss_model::Error::TooFewReadings { needed: 3, got: 2 }))));
    let mut nan = e.clone();
    nan.observations[2].rssi_dbm = f64::NAN;
    assert!(matches!(est.solve(&nan), Err(Error::NonFiniteReading { name: "rssi_dbm", index: 2 })));
    let mut inf = e.clone();
    inf.observations[0].rsu_position.x = f64::NEG_INFINITY;
    assert!(matches!(est.solve(&inf), Err(Error::NonFiniteReading { name: "rsu_position", index: 0 })));
    let mut broken = e.clone();
    // A finite RSSI so low that its squared range (Eq. 8) overflows.
    broken.observations[1].rssi_dbm = -1e5;
    assert!(matches!(est.solve(&broken), Err(Error::InvalidSquaredRange { index: 1, .. })));
    assert!(matches!(
        est.objective(&e, &Position::new(f64::NAN, 0.0)),
        Err(Error::Model(cv2x_rss_model::Error::NonFinite { name: "position" }))
    ));
    // The trait reports the same errors.
    assert!(matches!(est.estimate(&two), Err(Error::Model(cv2x_rss_model::Error::TooFewReadings { .. }))));
}

#[test]
fn a_solve_that_stops_early_is_not_solved_never_a_nan() {
    // The ℓ1 penalty: the ℓ∞ default and ℓ2 are solved exactly on such a snapshot
    // (`active_set`, `l2`: no iteration to stop early); ℓ1 runs the interior-point
    // method, and its Clarabel fallback stops after one iteration too.
    let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0), Position::new(5.0, 20.0)];
    let e = noisy(&rsus, Position::new(20.0, 5.0), &mut ChaCha8Rng::seed_from_u64(1));
    let est = SdpEstimator::new(SdpConfig { max_iterations: 1, ..SdpConfig::with_penalty(Penalty::L1) }).unwrap();
    match est.solve(&e) {
        Err(Error::NotSolved(SolverStatus::MaxIterations)) => {}
        other => panic!("expected NotSolved(MaxIterations), got {other:?}"),
    }
}

#[test]
fn the_estimator_trait_maps_the_fix_and_names_the_method() {
    let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
    let e = noisy(&rsus, Position::new(20.0, 5.0), &mut ChaCha8Rng::seed_from_u64(2));
    let est =
        SdpEstimator::new(SdpConfig { method: MethodId::SdpMl, penalty: Penalty::L2, ..SdpConfig::default() }).unwrap();
    let fix = est.solve(&e).unwrap();
    let estimate = est.estimate(&e).unwrap();
    assert_eq!(est.method(), MethodId::SdpMl);
    assert_eq!(estimate.method, MethodId::SdpMl);
    assert_eq!(estimate.position, fix.position);
    assert_eq!(estimate.time_s.to_bits(), 12.5f64.to_bits());
    assert_eq!(estimate.flags, EstimateFlags::empty());
    assert!(estimate.covariance.is_none());
    let mut almost = fix.clone();
    almost.flags = EstimateFlags::ALMOST_SOLVED;
    assert_eq!(almost.to_estimate(MethodId::Sdp).flags, EstimateFlags::ALMOST_SOLVED);
}

fn bits(p: &Position) -> (u64, u64) {
    (p.x.to_bits(), p.y.to_bits())
}

#[test]
fn reusing_solvers_gives_bit_identical_fixes_in_any_order_and_thread() {
    let instances = random_instances(77, 40);
    let epochs: Vec<Epoch> = instances
        .iter()
        .enumerate()
        .map(|(k, (r, v))| noisy(r, *v, &mut ChaCha8Rng::seed_from_u64(k as u64)))
        .collect();
    for penalty in [Penalty::LInf, Penalty::L2, Penalty::L1] {
        let fresh = SdpEstimator::new(SdpConfig { penalty, reuse_solver: false, ..SdpConfig::default() }).unwrap();
        let reuse = SdpEstimator::new(SdpConfig { penalty, ..SdpConfig::default() }).unwrap();
        let reference: Vec<_> = epochs.iter().map(|e| fresh.solve(e).unwrap()).collect();
        // Forwards, backwards, and split over two threads, the reused solvers have seen
        // different problems before each solve; the results must not notice.
        let forwards: Vec<_> = epochs.iter().map(|e| reuse.solve(e).unwrap()).collect();
        let mut backwards: Vec<_> = epochs.iter().rev().map(|e| reuse.solve(e).unwrap()).collect();
        backwards.reverse();
        let threaded: Vec<_> = std::thread::scope(|s| {
            let (first, second) = epochs.split_at(epochs.len() / 2);
            let a = s.spawn(|| second.iter().map(|e| reuse.solve(e).unwrap()).collect::<Vec<_>>());
            let mut out: Vec<_> = first.iter().map(|e| reuse.solve(e).unwrap()).collect();
            out.extend(a.join().unwrap());
            out
        });
        for (k, r) in reference.iter().enumerate() {
            for other in [&forwards[k], &backwards[k], &threaded[k]] {
                assert_eq!(bits(&r.position), bits(&other.position), "{penalty:?} instance {k}");
                assert_eq!(r.iterations, other.iterations);
                assert_eq!(r.lower_bound.to_bits(), other.lower_bound.to_bits());
            }
        }
    }
}

#[test]
fn public_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<SdpEstimator>();
    check::<cv2x_sdp_coarse::SdpFix>();
    check::<Error>();
    check::<SdpConfig>();
}
