//! Integration tests over the public API of `baselines`: every method built from the
//! registry (degenerate input never panics or yields a NaN position), and each method's
//! error on a fixed seeded scenario inside a band derived independently of its output
//! (the Cramér–Rao bound of `cv2x_rss_model::bounds` and first-order error propagation written
//! out here).

use std::sync::Arc;

use cv2x_baselines::{
    CalibrationPair, CfLs, CurveFit, Grnn, GrnnConfig, GrnnLls, GroundTruth, Lls, LlsConfig, LsTs, LsTsConfig,
    MethodInputs, MlTrue, MlTrueConfig, RangeCalibration, SdpLsre, Wcl, WclTs, Wlls, baselines, build,
};
use cv2x_rss_model::{
    Epoch, LogDistance, MethodId, Observation, Position, PositionEstimator, RsuId, Tracker, VehicleId,
};
use nalgebra::{DMatrix, DVector, Vector2};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const MAC: VehicleId = VehicleId::from_mac(cv2x_rss_model::MacAddress([2, 0, 0, 0, 0, 1]));

fn model(sigma_db: f64) -> LogDistance {
    LogDistance::new(-40.0, 3.0, 1.0, sigma_db).unwrap()
}

/// Table II's layout: RSUs every 60 m on both sides of a 14 m road, 1 m from the edges.
fn road_rsus() -> Vec<Position> {
    (0..8).flat_map(|k| [Position::new(60.0 * f64::from(k), -1.0), Position::new(60.0 * f64::from(k), 15.0)]).collect()
}

/// The `n` RSUs nearest to `p`, with their ids.
fn nearest(p: &Position, n: usize) -> Vec<(u32, Position)> {
    let mut v: Vec<(u32, Position)> = road_rsus().into_iter().enumerate().map(|(i, q)| (i as u32, q)).collect();
    v.sort_by(|a, b| nalgebra::distance(p, &a.1).total_cmp(&nalgebra::distance(p, &b.1)).then(a.0.cmp(&b.0)));
    v.truncate(n);
    v.sort_by_key(|a| a.0);
    v
}

fn epoch(truth: &Position, rsus: &[(u32, Position)], m: &LogDistance, time_s: f64, rng: &mut ChaCha8Rng) -> Epoch {
    let noise = Normal::new(0.0, m.sigma_db().max(1e-300)).unwrap();
    let observations = rsus
        .iter()
        .map(|(id, p)| {
            let z = if m.sigma_db() > 0.0 { noise.sample(rng) } else { 0.0 };
            Observation {
                rsu: RsuId::from(*id),
                rsu_position: *p,
                rssi_dbm: m.mean_rssi_dbm(nalgebra::distance(truth, p)) + z,
                path_loss: *m,
            }
        })
        .collect();
    Epoch { vehicle: MAC, time_s, observations }
}

/// Exact (noise-free) calibration pairs of `m`, `n` of them every `step` m from 1 m.
fn exact_calibration_n(m: &LogDistance, n: u32, step: f64) -> RangeCalibration {
    let pairs = (0..n).map(|k| {
        let d = 1.0 + step * f64::from(k);
        CalibrationPair { rssi_dbm: m.mean_rssi_dbm(d), distance_m: d }
    });
    RangeCalibration::new(pairs.collect()).unwrap()
}

/// Exact calibration pairs every 0.5 m from 1 m to 200 m.
fn exact_calibration(m: &LogDistance) -> RangeCalibration {
    exact_calibration_n(m, 400, 0.5)
}

// ---------------------------------------------------------------------------------------
// Degenerate input: Ok with a finite position, or a typed error; never a panic or NaN.
// ---------------------------------------------------------------------------------------

/// A vehicle position and a set of degenerate observations.
#[derive(Debug, Clone)]
struct Case {
    truth: Position,
    observations: Vec<(Position, f64)>,
}

fn position() -> impl Strategy<Value = Position> {
    (-200.0f64..200.0, -200.0f64..200.0).prop_map(|(x, y)| Position::new(x, y))
}

fn rssi() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -120.0f64..-20.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(500.0),
        1 => Just(-1e6),
        1 => Just(1e300),
    ]
}

fn degenerate_case() -> impl Strategy<Value = Case> {
    let few = (position(), prop::collection::vec((position(), rssi()), 0..3))
        .prop_map(|(truth, observations)| Case { truth, observations });
    let collinear = (position(), position(), -1.0f64..1.0, -1.0f64..1.0, prop::collection::vec(-3.0f64..3.0, 3..7))
        .prop_map(|(truth, a, dx, dy, ts)| {
            let m = model(2.0);
            let dir = Vector2::new(dx, dy + 1e-3) * 60.0;
            let observations = ts
                .iter()
                .map(|t| {
                    let p = a + dir * *t;
                    (p, m.mean_rssi_dbm(nalgebra::distance(&truth, &p)))
                })
                .collect();
            Case { truth, observations }
        });
    let coincident = (position(), position(), position(), 1usize..4, prop::collection::vec(-3.0f64..3.0, 3)).prop_map(
        |(truth, a, b, distinct, jitter)| {
            let m = model(2.0);
            let observations = (0..3)
                .map(|i| {
                    let p = if i < distinct.min(2) { if i == 0 { a } else { b } } else { a };
                    (p, m.mean_rssi_dbm(nalgebra::distance(&truth, &p)) + jitter[i])
                })
                .collect();
            Case { truth, observations }
        },
    );
    let bad_values = (position(), prop::collection::vec((position(), rssi()), 3..6))
        .prop_map(|(truth, observations)| Case { truth, observations });
    let bad_rsu = (position(), prop::collection::vec((position(), -120.0f64..-20.0), 3..5), 0usize..3).prop_map(
        |(truth, mut observations, i)| {
            observations[i].0 = Position::new(f64::NAN, 0.0);
            Case { truth, observations }
        },
    );
    prop_oneof![few, collinear, coincident, bad_values, bad_rsu]
}

fn case_epoch(case: &Case, time_s: f64) -> Epoch {
    let m = model(2.0);
    let observations = case
        .observations
        .iter()
        .enumerate()
        .map(|(i, (p, r))| Observation { rsu: RsuId::from(i as u32), rsu_position: *p, rssi_dbm: *r, path_loss: m })
        .collect();
    Epoch { vehicle: MAC, time_s, observations }
}

fn inputs_for(truth: Position) -> MethodInputs {
    let mut t = GroundTruth::new(1e-3).unwrap();
    for k in 0..3 {
        t.insert(MAC, f64::from(k), truth).unwrap();
    }
    // A small calibration keeps the GRNN fit (leave-one-out over the grid) cheap; the
    // degenerate-input behaviour does not depend on its size.
    MethodInputs { truth: Some(Arc::new(t)), calibration: Some(Arc::new(exact_calibration_n(&model(2.0), 40, 5.0))) }
}

fn assert_finite_or_err(
    method: MethodId,
    r: Result<cv2x_rss_model::Estimate, cv2x_baselines::Error>,
) -> Result<(), TestCaseError> {
    if let Ok(e) = r {
        prop_assert!(e.position.x.is_finite() && e.position.y.is_finite(), "{method}: NaN position {e:?}");
        if let Some(c) = e.covariance {
            prop_assert!(c.iter().all(|v| v.is_finite()), "{method}: non-finite covariance");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn degenerate_epochs_give_a_finite_fix_or_a_typed_error(case in degenerate_case()) {
        let inputs = inputs_for(case.truth);
        // A good epoch first, so the trackers are initialised when the bad one arrives.
        let good_truth = Position::new(90.0, 5.25);
        let good = epoch(&good_truth, &nearest(&good_truth, 3), &model(0.0), 0.0, &mut ChaCha8Rng::seed_from_u64(0));
        let bad = case_epoch(&case, 1.0);
        let bad2 = case_epoch(&case, 2.0);
        for method in baselines() {
            // Fresh tracker: the degenerate epoch is the first one it sees.
            let mut fresh = build(method, &inputs).unwrap();
            assert_finite_or_err(method, fresh.step(&bad))?;
            assert_finite_or_err(method, fresh.step(&bad2))?;
            // Initialised tracker.
            let mut warm = build(method, &MethodInputs { truth: Some(Arc::new(GroundTruth::from_samples(
                [(MAC, 0.0, good_truth), (MAC, 1.0, case.truth), (MAC, 2.0, case.truth)], 1e-3).unwrap())), ..inputs.clone() }).unwrap();
            let _ = warm.step(&good);
            assert_finite_or_err(method, warm.step(&bad))?;
            assert_finite_or_err(method, warm.step(&bad2))?;
        }
    }
}

#[test]
fn collinear_and_coincident_rsus_are_typed_errors_for_the_linear_methods() {
    let m = model(2.0);
    let truth = Position::new(20.0, 7.0);
    let mk = |pts: &[(f64, f64)]| {
        let observations = pts
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let p = Position::new(x, y);
                Observation {
                    rsu: RsuId::from(i as u32),
                    rsu_position: p,
                    rssi_dbm: m.mean_rssi_dbm(nalgebra::distance(&truth, &p)),
                    path_loss: m,
                }
            })
            .collect();
        Epoch { vehicle: MAC, time_s: 0.0, observations }
    };
    for e in [mk(&[(0.0, 0.0), (30.0, 0.0), (60.0, 0.0)]), mk(&[(0.0, 0.0), (0.0, 0.0), (60.0, 14.0)])] {
        for r in [
            Lls::default().estimate(&e),
            Wlls::default().estimate(&e),
            LsTs::default().estimate(&e),
            WclTs::default().estimate(&e),
            SdpLsre::default().estimate(&e),
        ] {
            assert!(matches!(r, Err(cv2x_baselines::Error::DegenerateGeometry { .. })), "{r:?}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Error bands on a fixed seeded scenario.
// ---------------------------------------------------------------------------------------

/// Monte-Carlo RMSE (m) of `f` over `trials` noisy epochs at each of `points`.
fn mc_rmse(
    points: &[Position],
    n: usize,
    m: &LogDistance,
    trials: usize,
    seed: u64,
    mut f: impl FnMut(&Epoch) -> Position,
) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut se = 0.0;
    for p in points {
        let rsus = nearest(p, n);
        for _ in 0..trials {
            let e = epoch(p, &rsus, m, 0.0, &mut rng);
            se += (f(&e) - p).norm_squared();
        }
    }
    (se / (points.len() * trials) as f64).sqrt()
}

/// √(mean CRLB) over the points: the RMSE no unbiased estimator can beat.
fn crlb_rmse(points: &[Position], n: usize, m: &LogDistance) -> f64 {
    let mse: f64 = points
        .iter()
        .map(|p| {
            let rsus: Vec<Position> = nearest(p, n).into_iter().map(|r| r.1).collect();
            cv2x_rss_model::bounds::crlb_for_rsus(*p, &rsus, m).unwrap().mse_m2()
        })
        .sum::<f64>()
        / points.len() as f64;
    mse.sqrt()
}

/// First-order (delta-method) RMSE of an estimator θ̂ = g(ln d̂) with Jacobian `G` of θ
/// with respect to the log-ranges: ln d̂ᵢ = ln dᵢ − s zᵢ, so Cov θ̂ ≈ s² G Gᵀ.
fn first_order_rmse(
    points: &[Position],
    n: usize,
    m: &LogDistance,
    jac: impl Fn(&[Position], &[f64]) -> DMatrix<f64>,
) -> f64 {
    let s = m.log_range_sigma();
    let mse: f64 = points
        .iter()
        .map(|p| {
            let rsus: Vec<Position> = nearest(p, n).into_iter().map(|r| r.1).collect();
            let d: Vec<f64> = rsus.iter().map(|q| nalgebra::distance(p, q)).collect();
            let g = jac(&rsus, &d);
            s * s * (&g * g.transpose()).trace()
        })
        .sum::<f64>()
        / points.len() as f64;
    mse.sqrt()
}

/// ∂θ/∂(ln d̂) of the (weighted) linearised LS with reference RSU `r` (the nearest):
/// θ = (AᵀWA)⁻¹AᵀW b, ∂bᵢ/∂ln d̂ᵢ = −2dᵢ², ∂bᵢ/∂ln d̂_r = +2d_r².
fn lls_jacobian(rsus: &[Position], d: &[f64], weights: impl Fn(&[f64], usize, usize) -> f64) -> DMatrix<f64> {
    let n = rsus.len();
    let r = (0..n).min_by(|a, b| d[*a].total_cmp(&d[*b])).unwrap();
    let rows: Vec<usize> = (0..n).filter(|i| *i != r).collect();
    let a = DMatrix::from_fn(rows.len(), 2, |k, j| 2.0 * (rsus[rows[k]].coords[j] - rsus[r].coords[j]));
    let w = DMatrix::from_diagonal(&DVector::from_iterator(rows.len(), rows.iter().map(|i| weights(d, *i, r))));
    let db = DMatrix::from_fn(rows.len(), n, |k, i| {
        if i == rows[k] {
            -2.0 * d[i] * d[i]
        } else if i == r {
            2.0 * d[r] * d[r]
        } else {
            0.0
        }
    });
    let atwa = a.transpose() * &w * &a;
    atwa.try_inverse().unwrap() * a.transpose() * w * db
}

/// ∂θ/∂(ln d̂) of range LS at its noise-free solution: (JᵀJ)⁻¹Jᵀ diag(d).
fn range_ls_jacobian(p: &Position, rsus: &[Position]) -> DMatrix<f64> {
    let n = rsus.len();
    let j = DMatrix::from_fn(n, 2, |i, k| (p.coords[k] - rsus[i].coords[k]) / nalgebra::distance(p, &rsus[i]));
    let dd = DMatrix::from_diagonal(&DVector::from_iterator(n, rsus.iter().map(|q| nalgebra::distance(p, q))));
    (j.transpose() * &j).try_inverse().unwrap() * j.transpose() * dd
}

/// The band test's scenario: four positions across the lanes between two RSU pairs,
/// N = 4 nearest RSUs (over-determined, so the LS variants differ), σ = 1 dB (small
/// enough that first-order propagation holds to a few per cent: s = 0.077).
fn band_points() -> Vec<Position> {
    vec![Position::new(75.0, 1.75), Position::new(90.0, 5.25), Position::new(100.0, 8.75), Position::new(110.0, 12.25)]
}

const TRIALS: usize = 250;

#[test]
fn consistent_methods_lie_between_the_crlb_and_their_first_order_error() {
    let m = model(1.0);
    let pts = band_points();
    let n = 4;
    let crlb = crlb_rmse(&pts, n, &m);
    // Monte-Carlo RMSE has a relative standard error of about 1/√(2·1000) ≈ 2 %; the
    // bands leave ±15 % for it and for second-order effects (≈ s² ≈ 0.6 %, plus the
    // log-normal bias of d̂², e^{2s²} − 1 ≈ 1.2 %).
    let (lo, hi) = (0.85, 1.15);

    let lls_pred = first_order_rmse(&pts, n, &m, |r, d| lls_jacobian(r, d, |_, _, _| 1.0));
    let wlls_pred =
        first_order_rmse(&pts, n, &m, |r, d| lls_jacobian(r, d, |d, i, r| 1.0 / (d[i].powi(4) + d[r].powi(4))));
    let ls_pred = {
        let s = m.log_range_sigma();
        let mse: f64 = pts
            .iter()
            .map(|p| {
                let rsus: Vec<Position> = nearest(p, n).into_iter().map(|r| r.1).collect();
                let g = range_ls_jacobian(p, &rsus);
                s * s * (&g * g.transpose()).trace()
            })
            .sum::<f64>()
            / pts.len() as f64;
        mse.sqrt()
    };
    // First-order theory can never beat the bound (a sanity check of the references).
    for pred in [lls_pred, wlls_pred, ls_pred] {
        assert!(pred >= crlb * 0.999, "first-order {pred} < CRLB {crlb}");
    }

    let lls = mc_rmse(&pts, n, &m, TRIALS, 1, |e| Lls::default().estimate(e).unwrap().position);
    let wlls = mc_rmse(&pts, n, &m, TRIALS, 1, |e| Wlls::default().estimate(e).unwrap().position);
    let lsts = mc_rmse(&pts, n, &m, TRIALS, 1, |e| LsTs::default().estimate(e).unwrap().position);
    let wclts = mc_rmse(&pts, n, &m, TRIALS, 1, |e| WclTs::default().estimate(e).unwrap().position);
    let fit = CurveFit::fit(&exact_calibration(&m)).unwrap();
    let cfls = CfLs::new(fit, LsTsConfig::default()).unwrap();
    let cf = mc_rmse(&pts, n, &m, TRIALS, 1, |e| cfls.estimate(e).unwrap().position);
    for (name, rmse, pred) in [
        ("LLS", lls, lls_pred),
        ("WLLS", wlls, wlls_pred),
        ("LS-TS", lsts, ls_pred),
        ("WCL-TS", wclts, ls_pred),
        ("CF-LS", cf, ls_pred),
    ] {
        assert!(rmse >= lo * crlb, "{name}: RMSE {rmse:.3} below the CRLB {crlb:.3}");
        assert!(rmse >= lo * pred && rmse <= hi * pred, "{name}: RMSE {rmse:.3} vs first-order {pred:.3}");
    }

    // ML-True is efficient: its first-order error is the CRLB itself.
    let oracle = |p: &Position| {
        MlTrue::new(Arc::new(GroundTruth::from_samples([(MAC, 0.0, *p)], 1e-3).unwrap()), MlTrueConfig::default())
            .unwrap()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut se = 0.0;
    for p in &pts {
        let o = oracle(p);
        let rsus = nearest(p, n);
        for _ in 0..TRIALS {
            se += (o.estimate(&epoch(p, &rsus, &m, 0.0, &mut rng)).unwrap().position - p).norm_squared();
        }
    }
    let ml = (se / (pts.len() * TRIALS) as f64).sqrt();
    assert!(ml >= lo * crlb && ml <= hi * crlb, "ML-True: RMSE {ml:.3} vs CRLB {crlb:.3}");

    // SDP-LSRE: relaxed, so no first-order formula (its optimum sits on the cone
    // boundary about half the time); it must not beat the bound and, being a
    // relative-error LS (errors ∝ 1/d̂² weighting, like WLLS's), is held to twice the
    // plain range LS's first-order error.
    let sdp = mc_rmse(&pts, n, &m, TRIALS, 1, |e| SdpLsre::default().estimate(e).unwrap().position);
    assert!(sdp >= lo * crlb && sdp <= 2.0 * ls_pred, "SDP-LSRE: RMSE {sdp:.3}, CRLB {crlb:.3}, LS {ls_pred:.3}");

    // GRNN-LLS with an exact, dense calibration: ranges within the kernel's smoothing
    // of Eq. 19, so it behaves like LLS (a wider band for the smoothing bias).
    let grnn = GrnnLls::new(Grnn::fit(&exact_calibration(&m), &GrnnConfig::default()).unwrap(), LlsConfig::default());
    let g = mc_rmse(&pts, n, &m, TRIALS, 1, |e| grnn.estimate(e).unwrap().position);
    assert!(g >= lo * crlb && g <= 1.3 * lls_pred, "GRNN-LLS: RMSE {g:.3} vs LLS first-order {lls_pred:.3}");
}

#[test]
fn wcl_error_is_its_hand_computed_bias_and_never_leaves_the_rsu_hull() {
    // WCL is biased: E‖θ̂ − θ‖² ≥ ‖E θ̂ − θ‖² ≈ (noise-free bias)², computed here from
    // θ₀ = Σ φᵢ/dᵢ / Σ 1/dᵢ. And θ̂ is a convex combination of the RSUs, so its error
    // is at most the distance to the farthest heard RSU.
    let m = model(1.0);
    let pts = band_points();
    let n = 4;
    let (mut bias2, mut far2) = (0.0, 0.0);
    for p in &pts {
        let rsus = nearest(p, n);
        let (mut num, mut den) = (Vector2::zeros(), 0.0);
        for (_, q) in &rsus {
            let d = nalgebra::distance(p, q);
            num += q.coords / d;
            den += 1.0 / d;
        }
        bias2 += (num / den - p.coords).norm_squared();
        far2 += rsus.iter().map(|(_, q)| nalgebra::distance(p, q)).fold(0.0, f64::max).powi(2);
    }
    let bias = (bias2 / pts.len() as f64).sqrt();
    let far = (far2 / pts.len() as f64).sqrt();
    let wcl = mc_rmse(&pts, n, &m, TRIALS, 2, |e| Wcl::default().estimate(e).unwrap().position);
    assert!(wcl >= 0.9 * bias && wcl <= far, "WCL: RMSE {wcl:.3}, bias {bias:.3}, hull bound {far:.3}");
    // The bias dominates at this noise level: it is most of the error.
    assert!(wcl <= 1.5 * bias, "WCL: RMSE {wcl:.3} vs bias {bias:.3}");
}

/// A 25 km/h drive along lane 2 (y = 5.25 m), 30 s at 10 Hz, N = 3 nearest RSUs,
/// σ = 2 dB (Table II), returning (truth, epoch) pairs.
fn drive(seed: u64) -> Vec<(Position, Epoch)> {
    let m = model(2.0);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..300)
        .map(|k| {
            let t = 0.1 * f64::from(k);
            let p = Position::new(30.0 + 25.0 / 3.6 * t, 5.25);
            (p, epoch(&p, &nearest(&p, 3), &m, t, &mut rng))
        })
        .collect()
}

fn track_rmse(tracker: &mut dyn Tracker<Error = cv2x_baselines::Error>, data: &[(Position, Epoch)]) -> f64 {
    let mut se = 0.0;
    let mut n = 0;
    for (k, (p, e)) in data.iter().enumerate() {
        let est = tracker.step(e);
        // After a 3 s transient; a failed step is an error of the track.
        if k >= 30 {
            let est = est.unwrap();
            se += (est.position - p).norm_squared();
            n += 1;
        }
    }
    (se / f64::from(n)).sqrt()
}

fn snapshot_rmse(est: &dyn Fn(&Epoch) -> Option<Position>, data: &[(Position, Epoch)]) -> f64 {
    let errs: Vec<f64> = data[30..].iter().filter_map(|(p, e)| est(e).map(|q| (q - p).norm_squared())).collect();
    (errs.iter().sum::<f64>() / errs.len() as f64).sqrt()
}

#[test]
fn trackers_beat_their_own_per_snapshot_fixes_and_the_snapshot_crlb() {
    // Hand argument: on a constant-velocity drive whose motion the filters model
    // exactly, fusing many epochs must beat (i) the per-snapshot fixes the filter is fed
    // and (ii) the single-epoch Cramér–Rao bound, which no per-snapshot method beats.
    let data = drive(17);
    let m = model(2.0);
    let crlb = {
        let mse: f64 = data[30..]
            .iter()
            .map(|(p, e)| {
                let rsus: Vec<Position> = e.rsu_positions().collect();
                cv2x_rss_model::bounds::crlb_for_rsus(*p, &rsus, &m).unwrap().mse_m2()
            })
            .sum::<f64>()
            / (data.len() - 30) as f64;
        mse.sqrt()
    };
    let cal = Arc::new(exact_calibration(&m));
    let inputs = MethodInputs { truth: None, calibration: Some(cal.clone()) };
    let grnn = GrnnLls::new(Grnn::fit(&cal, &GrnnConfig::default()).unwrap(), LlsConfig::default());
    let cfls = CfLs::new(CurveFit::fit(&cal).unwrap(), LsTsConfig::default()).unwrap();
    let sdp = cv2x_sdp_coarse::SdpEstimator::new(cv2x_baselines::SdpMlKfConfig::default().sdp).unwrap();
    type Front = Box<dyn Fn(&Epoch) -> Option<Position>>;
    let cases: [(MethodId, Front); 4] = [
        (MethodId::LsEkf, Box::new(|e: &Epoch| LsTs::default().estimate(e).ok().map(|f| f.position))),
        (MethodId::GrnnUkf, Box::new(move |e: &Epoch| grnn.estimate(e).ok().map(|f| f.position))),
        (MethodId::CfLsUkf, Box::new(move |e: &Epoch| cfls.estimate(e).ok().map(|f| f.position))),
        (MethodId::SdpMlKf, Box::new(move |e: &Epoch| sdp.estimate(e).ok().map(|f| f.position))),
    ];
    for (method, front) in cases {
        let mut t = build(method, &inputs).unwrap();
        let tracked = track_rmse(t.as_mut(), &data);
        let snap = snapshot_rmse(&*front, &data);
        assert!(tracked < snap, "{method}: tracked {tracked:.3} ≥ its fixes {snap:.3}");
        assert!(tracked < crlb, "{method}: tracked {tracked:.3} ≥ snapshot CRLB {crlb:.3}");
        assert!(tracked > 0.01, "{method}: implausibly exact ({tracked})");
    }
}

// ---------------------------------------------------------------------------------------
// End to end on the simulator's logs.
// ---------------------------------------------------------------------------------------

#[test]
fn every_method_runs_on_every_simulated_environment() {
    // The four Table III environments (180 m of road, 25 km/h, packet loss and RSU
    // heterogeneity as in the presets), each method given the nominal deployment as in
    // Table III. What must hold, by construction of each method:
    // - every fix is finite and carries the method's name;
    // - every per-snapshot method fixes every locatable epoch: the closed-form or convex
    //   ones (ML-True started at the truth, WCL, LLS, WLLS, SDP-LSRE) are always feasible
    //   and bounded, and the Gauss–Newton ones (LS-TS, WCL-TS) are descent methods from a
    //   finite start; the layout never makes the heard RSUs collinear;
    // - a Gauss–Newton fix never has a larger range-LS cost than its start (the LLS fix
    //   for LS-TS, the WCL fix for WCL-TS), the cost written out independently here;
    // - a tracker, once it has a position, returns one at every later epoch (it predicts
    //   through failed fixes and short epochs).
    for name in cv2x_scenario::preset_names() {
        let sc = cv2x_scenario::Scenario::preset(name).unwrap().with_road_length_m(180.0).unwrap();
        let sim = cv2x_scenario::simulate(&sc, 7).unwrap();
        // The simulator's pairs are the baselines' pairs (one `rss_model` type).
        let calibration = RangeCalibration::new(sc.calibration_pairs(7).unwrap()).unwrap();
        let truth =
            GroundTruth::from_samples(sim.truth.iter().map(|t| (t.vehicle, t.time_s, t.position)), 1e-3).unwrap();
        let inputs = MethodInputs { truth: Some(Arc::new(truth)), calibration: Some(Arc::new(calibration)) };
        let mac = sim.vehicles[0];
        let epochs: Vec<Epoch> =
            sim.snapshots_of(mac).iter().map(|s| sim.nominal_deployment.resolve(s).unwrap()).collect();
        assert!(epochs.iter().any(Epoch::is_locatable), "{name}: nothing locatable");
        for method in baselines() {
            let info = method.info();
            let mut t = build(method, &inputs).unwrap();
            let mut started = false;
            for e in &epochs {
                match t.step(e) {
                    Ok(est) => {
                        assert!(est.position.x.is_finite() && est.position.y.is_finite(), "{name} {method}");
                        assert_eq!(est.method, method);
                        started = true;
                    }
                    Err(err) => {
                        if info.tracker {
                            assert!(!started, "{name} {method}: a started track failed: {err}");
                        } else {
                            assert!(!e.is_locatable(), "{name} {method}: {err}");
                        }
                    }
                }
            }
            assert!(started, "{name} {method}: no fix at all");
        }
        for e in epochs.iter().filter(|e| e.is_locatable()) {
            for (fix, start) in [
                (LsTs::default().estimate(e).unwrap(), Lls::default().estimate(e).unwrap()),
                (WclTs::default().estimate(e).unwrap(), Wcl::default().estimate(e).unwrap()),
            ] {
                let (c_fix, c_start) = (range_cost(e, &fix.position), range_cost(e, &start.position));
                assert!(c_fix <= c_start * (1.0 + 1e-9), "{name} {}: cost {c_fix} > start's {c_start}", fix.method);
            }
        }
    }
}

/// Σᵢ (d̂ᵢ − ‖θ − φᵢ‖)² with the Eq. 19 ranges of the epoch's own path-loss models.
fn range_cost(e: &Epoch, theta: &Position) -> f64 {
    e.observations.iter().map(|o| (o.range_m() - nalgebra::distance(theta, &o.rsu_position)).powi(2)).sum()
}

#[test]
fn ls_ekf_stays_on_the_road_where_it_used_to_diverge_in_environment_i() {
    // Environment (i) (`elevated`), 300 m at 25 km/h, with the seed of run 1 of the
    // harness's Table III case `elevated@25` (xtask `seed("table3", "elevated@25", 1)`).
    // There the undamped Gauss–Newton fix of the first epoch landed 4.4 km from the
    // vehicle, the EKF started from it with a 5 m spread, and the track ran away (mean
    // error about 1 km). Now: the track never fails once started, and after a 3 s
    // transient it stays within half an RSU spacing (30 m) of the vehicle and beats the
    // per-snapshot LS-TS fixes it is built on.
    let sc = cv2x_scenario::Scenario::preset("elevated")
        .unwrap()
        .with_road_length_m(300.0)
        .unwrap()
        .with_speed_kmh(25.0)
        .unwrap();
    let sim = cv2x_scenario::simulate(&sc, 14_465_403_790_967_806_705).unwrap();
    let mac = sim.vehicles[0];
    let truth = GroundTruth::from_samples(sim.truth.iter().map(|t| (t.vehicle, t.time_s, t.position)), 1e-3).unwrap();
    let mut ekf = build(MethodId::LsEkf, &MethodInputs::default()).unwrap();
    let (mut se_ekf, mut se_ls, mut n_ls, mut worst) = (0.0, 0.0, 0, 0.0f64);
    let mut n = 0;
    for s in sim.snapshots_of(mac) {
        let e = sim.nominal_deployment.resolve(s).unwrap();
        let p = truth.position_at(mac, e.time_s).unwrap();
        let est = ekf.step(&e).unwrap();
        assert!(est.position.x.is_finite() && est.position.y.is_finite());
        if e.time_s >= 3.0 {
            let err = nalgebra::distance(&est.position, &p);
            worst = worst.max(err);
            se_ekf += err * err;
            n += 1;
            if let Ok(fix) = LsTs::default().estimate(&e) {
                se_ls += (fix.position - p).norm_squared();
                n_ls += 1;
            }
        }
    }
    let (rmse, ls_rmse) = ((se_ekf / f64::from(n)).sqrt(), (se_ls / f64::from(n_ls)).sqrt());
    assert!(worst < 30.0, "worst error {worst} m");
    assert!(rmse < ls_rmse, "LS-EKF {rmse} m vs its LS-TS fixes {ls_rmse} m");
}
