//! End-to-end tests of the whole workspace: simulate → match-free snapshots →
//! CV2X-LOCA → metrics, and determinism across thread counts.

use std::fmt::Write as _;
use std::sync::Arc;

use cv2x_loca::{MethodContext, localize};
use cv2x_metrics::pair;
use cv2x_rss_model::{Localization, MethodId};
use cv2x_scenario::{Scenario, Simulation, simulate};

fn context(sim: &Simulation) -> MethodContext {
    MethodContext::new(
        sim.nominal_deployment.clone(),
        Arc::new(sim.beacons.clone()),
        cv2x_baselines::MethodInputs::default(),
    )
}

fn evaluate(sim: &Simulation, track: &Localization) -> cv2x_metrics::Metrics {
    let pairing = pair(&track.points, &sim.truth);
    assert_eq!(pairing.unmatched_track, 0);
    cv2x_metrics::metrics(&pairing.pairs).unwrap()
}

/// Environment (i) at 25 km/h (Table II settings) on a 600 m stretch: the filtered track
/// beats its own coarse fixes and stays within a lane width on average. The paper's
/// Table III cell for CV2X-LOCA in (i) at 25 km/h is ALE 1.47 m in its convention (half
/// the mean Euclidean error); docs/reproduction.md sets our full-length figures beside it.
#[test]
fn cv2x_loca_in_environment_i_beats_its_coarse_fixes_and_reaches_lane_width() {
    let scenario = Scenario::preset("elevated").unwrap().with_road_length_m(600.0).unwrap();
    let sim = simulate(&scenario, 7).unwrap();
    let ctx = context(&sim);
    let coarse = evaluate(&sim, &localize(MethodId::SdpCrsu, &ctx, &sim.snapshots).unwrap());
    let tuned = evaluate(&sim, &localize(MethodId::Cv2xLocaTuned, &ctx, &sim.snapshots).unwrap());
    let paper = evaluate(&sim, &localize(MethodId::Cv2xLoca, &ctx, &sim.snapshots).unwrap());
    eprintln!(
        "coarse (SDP+C-RSU): ALE {:.2} m; CV2X-LOCA paper preset: ALE {:.2} m (paper conv. {:.2}); tuned: ALE {:.2} m (paper conv. {:.2}), RMSE {:.2} m",
        coarse.standard.ale_m,
        paper.standard.ale_m,
        paper.paper.ale_m,
        tuned.standard.ale_m,
        tuned.paper.ale_m,
        tuned.standard.rmse_m
    );
    // The UKF must remove a large part of the coarse error, not shave a few percent.
    assert!(tuned.standard.ale_m < 0.6 * coarse.standard.ale_m);
    assert!(paper.standard.ale_m < coarse.standard.ale_m);
    // Lane width is 3.5 m (§IV-A): on average the tuned track stays within it.
    assert!(tuned.standard.ale_m < 3.5, "ALE {:.2} m", tuned.standard.ale_m);
    // The paper's convention halves the ALE by definition.
    assert!((tuned.paper.ale_m - tuned.standard.ale_m / 2.0).abs() < 1e-12);
}

fn track_bytes(track: &Localization) -> String {
    let mut s = String::new();
    for p in &track.points {
        let _ = writeln!(
            s,
            "{},{:?},{:?},{:?},{}",
            p.vehicle,
            p.estimate.time_s,
            p.estimate.position.x,
            p.estimate.position.y,
            p.estimate.flags.names()
        );
    }
    for k in &track.skipped {
        let _ = writeln!(s, "{},{:?},skipped,{},{}", k.vehicle, k.time_s, k.reason.name(), k.detail);
    }
    s
}

/// The same logs give byte-identical tracks with one and with two threads, for the
/// pipeline and for a baseline tracker, with several vehicles in the log.
#[test]
fn tracks_do_not_depend_on_the_number_of_threads() {
    let scenario = Scenario::preset("tunnel").unwrap().with_road_length_m(300.0).unwrap().with_vehicles(3).unwrap();
    let sim = simulate(&scenario, 11).unwrap();
    let ctx = context(&sim);
    for method in [MethodId::Cv2xLoca, MethodId::LsEkf] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            track_bytes(&pool.install(|| localize(method, &ctx, &sim.snapshots).unwrap()))
        };
        let one = run(1);
        assert!(one.lines().count() > 100);
        assert_eq!(one, run(2), "{method}");
    }
}
