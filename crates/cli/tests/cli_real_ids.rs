//! End-to-end tests of the ways real logs name things and place them: opaque RSU ids and
//! vehicle tokens, MACs in several spellings, an RSU table and a truth in lat/lon, and the
//! SVG picture of a run.

use std::path::{Path, PathBuf};

use cv2x_formats::geo::LocalFrame;

mod common;
use common::*;

fn simulated(name: &str) -> PathBuf {
    simulated_elevated("real-ids", name)
}

/// Rewrites `file` field by field: `f(column, value)` gives the new value.
fn rewrite(dir: &Path, file: &str, out: &str, f: impl Fn(&str, &str) -> String) {
    let text = std::fs::read_to_string(dir.join(file)).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut s = header.join(",") + "\n";
    for l in lines {
        let row: Vec<String> = l.split(',').zip(&header).map(|(v, c)| f(c, v)).collect();
        s += &(row.join(",") + "\n");
    }
    std::fs::write(dir.join(out), s).unwrap();
}

/// `rsu-00`, `rsu-01`, …: names that sort as the numbers did.
fn rsu_name(v: &str) -> String {
    format!("rsu-{:02}", v.parse::<u32>().unwrap())
}

/// A MAC in any spelling ending `…0k` → `veh-0k`.
fn vehicle_token(mac: &str) -> String {
    format!("veh-{}", &mac[mac.len() - 2..])
}

/// The simulated run with every RSU named ([`rsu_name`]): `*_named.csv` files, the
/// vehicle log's MACs dashed and the RSU log's as twelve bare lower-case hex digits.
fn name_everything(dir: &Path) {
    rewrite(dir, "rsus.csv", "rsus_named.csv", |c, v| if c == "rsu" { rsu_name(v) } else { v.to_owned() });
    for (file, out) in [("vehicle_log.csv", "v_named.csv"), ("rsu_log.csv", "r_named.csv")] {
        rewrite(dir, file, out, |c, v| match c {
            "rsu" => rsu_name(v),
            "mac" if file == "vehicle_log.csv" => v.replace(':', "-"),
            "mac" => v.replace(':', "").to_lowercase(),
            _ => v.to_owned(),
        });
    }
    rewrite(dir, "beacons.csv", "b_named.csv", |c, v| match c {
        "receiver" | "sender" => rsu_name(v),
        _ => v.to_owned(),
    });
}

fn localize(dir: &Path, rsus: &str, log: &str, rsu_log: &str, beacons: &str, track: &str, extra: &[&str]) {
    let track = dir.join(track).to_str().unwrap().to_owned();
    let mut args = vec!["--out", track.as_str()];
    args.extend_from_slice(extra);
    let out = localize_files(dir, [rsus, log, rsu_log, beacons], &args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

fn evaluate(dir: &Path, track: &str, truth: &str, extra: &[&str]) -> serde_json::Value {
    let (track, truth) = (dir.join(track), dir.join(truth));
    let mut args = vec!["evaluate", "--track", track.to_str().unwrap(), "--truth", truth.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn named_rsus_and_vehicle_tokens_give_the_same_track_as_numbers_and_macs() {
    let dir = simulated("names");
    localize(&dir, "rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "track.csv", &[]);
    // The same run with every RSU named and the MACs spelled two other ways: the
    // matcher pairs a vehicle's two logs only if both spellings are one vehicle, and the
    // names sort as the numbers did, so the answers must be the same to the bit.
    name_everything(&dir);
    localize(&dir, "rsus_named.csv", "v_named.csv", "r_named.csv", "b_named.csv", "track_named.csv", &[]);
    let (a, b) = (
        std::fs::read_to_string(dir.join("track.csv")).unwrap(),
        std::fs::read_to_string(dir.join("track_named.csv")).unwrap(),
    );
    // Same rows, MACs written in the canonical form whatever the input spelling; only
    // the `rsus` column's names differ.
    let fix = |s: &str| -> Vec<String> {
        s.lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                // Column `rsus` (index 11): compare the ids as numbers.
                let ids: Vec<String> = f[11]
                    .split(';')
                    .filter(|x| !x.is_empty())
                    .map(|x| x.trim_start_matches("rsu-").trim_start_matches('0').to_owned())
                    .collect();
                format!("{},{}", f[..11].join(","), ids.join(";"))
            })
            .collect()
    };
    assert_eq!(fix(&a), fix(&b));
    assert!(
        b.lines().nth(1).unwrap().starts_with("02:00:00:00:00:01,"),
        "canonical MAC: {}",
        b.lines().nth(1).unwrap()
    );
    assert!(b.contains("rsu-0"), "RSU names written back");

    // Tokens as vehicles: the track carries them, and evaluation pairs them with a truth
    // that names the same tokens.
    for (file, out) in [("v_named.csv", "v_tok.csv"), ("r_named.csv", "r_tok.csv")] {
        rewrite(&dir, file, out, |c, v| if c == "mac" { vehicle_token(v) } else { v.to_owned() });
    }
    localize(&dir, "rsus_named.csv", "v_tok.csv", "r_tok.csv", "b_named.csv", "track_tok.csv", &[]);
    rewrite(&dir, "truth.csv", "truth_tok.csv", |c, v| if c == "mac" { vehicle_token(v) } else { v.to_owned() });
    let t = std::fs::read_to_string(dir.join("track_tok.csv")).unwrap();
    assert!(t.lines().nth(1).unwrap().starts_with("veh-01,"), "{}", t.lines().nth(1).unwrap());
    let m0 = evaluate(&dir, "track.csv", "truth.csv", &[]);
    let m1 = evaluate(&dir, "track_tok.csv", "truth_tok.csv", &[]);
    assert_eq!(m0["count"], m1["count"]);
    assert_eq!(m0["standard"]["ale_m"], m1["standard"]["ale_m"]);
}

/// The simulator's metric table and truth put in lat/lon with a frame at `origin`.
fn to_degrees(dir: &Path, origin: LocalFrame) {
    let text = std::fs::read_to_string(dir.join("rsus.csv")).unwrap();
    let mut s = String::from("rsu,lat,lon,p0_dbm\n");
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let p = cv2x_rss_model::Position::new(f[1].parse().unwrap(), f[2].parse().unwrap());
        let (lat, lon) = origin.to_geodetic(&p).unwrap();
        s += &format!("{},{lat:.10},{lon:.10},{}\n", f[0], f[3]);
    }
    std::fs::write(dir.join("rsus_geo.csv"), s).unwrap();
    let text = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let mut s = String::from("mac,timestamp,lat,lon\n");
    for l in text.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        let p = cv2x_rss_model::Position::new(f[2].parse().unwrap(), f[3].parse().unwrap());
        let (lat, lon) = origin.to_geodetic(&p).unwrap();
        s += &format!("{},{},{lat:.10},{lon:.10}\n", f[0], f[1]);
    }
    std::fs::write(dir.join("truth_geo.csv"), s).unwrap();
}

#[test]
fn a_truth_in_lat_lon_is_evaluated_against_the_tracks_lat_lon() {
    let dir = simulated("geo");
    localize(&dir, "rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "track.csv", &[]);
    to_degrees(&dir, LocalFrame { origin_lat_deg: 40.7649, origin_lon_deg: -111.8421 });
    localize(&dir, "rsus_geo.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "track_geo.csv", &[]);
    let metric = evaluate(&dir, "track.csv", "truth.csv", &[]);
    let rsus = dir.join("rsus_geo.csv");
    for extra in [vec![], vec!["--rsus", rsus.to_str().unwrap()]] {
        let geo = evaluate(&dir, "track_geo.csv", "truth_geo.csv", &extra);
        assert_eq!(geo["count"], metric["count"]);
        // The same errors: the frames differ by a shift of a few hundred metres, where
        // the tangent planes agree to well below a millimetre.
        let (a, b) = (geo["standard"]["ale_m"].as_f64().unwrap(), metric["standard"]["ale_m"].as_f64().unwrap());
        assert!((a - b).abs() < 1e-3, "ALE {a} in lat/lon against {b} in metres ({extra:?})");
        let origin = if extra.is_empty() { "truth-centroid" } else { "rsu-table" };
        assert_eq!(geo["frame"]["origin"], origin);
        assert!(geo["frame"]["origin_lat_deg"].as_f64().unwrap().abs() > 40.0);
    }
    // A metric RSU table cannot put degrees in metres: a clear error.
    let out = run(&[
        "evaluate",
        "--track",
        dir.join("track_geo.csv").to_str().unwrap(),
        "--truth",
        dir.join("truth_geo.csv").to_str().unwrap(),
        "--rsus",
        dir.join("rsus.csv").to_str().unwrap(),
    ]);
    fails_with(&out, &["lat/lon", "in metres"]);
    // A metric track against a truth in degrees names the missing columns.
    let out = run(&[
        "evaluate",
        "--track",
        dir.join("track.csv").to_str().unwrap(),
        "--truth",
        dir.join("truth_geo.csv").to_str().unwrap(),
    ]);
    fails_with(&out, &["`lat`"]);
    // ML-True takes the lat/lon truth through the RSU table's frame: the same fixes as
    // with the metric truth in the metric frame.
    let (truth_m, truth_g) = (dir.join("truth.csv"), dir.join("truth_geo.csv"));
    let ml = |rsus: &str, truth: &Path, out: &str| {
        localize(
            &dir,
            rsus,
            "vehicle_log.csv",
            "rsu_log.csv",
            "beacons.csv",
            out,
            &["--method", "ML-True", "--truth", truth.to_str().unwrap()],
        );
    };
    ml("rsus.csv", &truth_m, "track_ml.csv");
    ml("rsus_geo.csv", &truth_g, "track_ml_geo.csv");
    let (a, b) =
        (evaluate(&dir, "track_ml.csv", "truth.csv", &[]), evaluate(&dir, "track_ml_geo.csv", "truth_geo.csv", &[]));
    let (a, b) = (a["standard"]["ale_m"].as_f64().unwrap(), b["standard"]["ale_m"].as_f64().unwrap());
    assert!((a - b).abs() < 1e-3, "ML-True: {a} m with the metric truth, {b} m with the lat/lon truth");
}

#[test]
fn the_plot_draws_rsus_truth_track_and_errors_and_never_replaces_an_input() {
    let dir = simulated("plot");
    name_everything(&dir);
    localize(&dir, "rsus_named.csv", "v_named.csv", "r_named.csv", "b_named.csv", "track.csv", &[]);
    let svg = dir.join("run.svg");
    let rsus = dir.join("rsus_named.csv");
    let m =
        evaluate(&dir, "track.csv", "truth.csv", &["--rsus", rsus.to_str().unwrap(), "--plot", svg.to_str().unwrap()]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..text.len().min(80)]);
    // Every RSU is labelled, and the RMSE line carries the evaluation's RMSE.
    let rmse = m["standard"]["rmse_m"].as_f64().unwrap();
    assert!(text.contains(&format!("RMSE {rmse:.2} m")), "no RMSE legend in the SVG");
    let table = std::fs::read_to_string(&rsus).unwrap();
    for id in table.lines().skip(1).map(|l| l.split(',').next().unwrap()) {
        assert!(text.lines().any(|l| l.trim() == id), "RSU {id} not labelled");
    }
    // The plot over an input is refused, and the input is untouched.
    let before = std::fs::read(dir.join("truth.csv")).unwrap();
    let truth = dir.join("truth.csv");
    let out = run(&[
        "evaluate",
        "--track",
        dir.join("track.csv").to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--plot",
        truth.to_str().unwrap(),
    ]);
    fails_with(&out, &["--plot"]);
    assert_eq!(std::fs::read(&truth).unwrap(), before);
}

/// The y column (m) of every row of a track with a position.
fn lateral(dir: &Path, track: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join(track)).unwrap();
    text.lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(3).filter(|y| !y.is_empty()).map(|y| y.parse().unwrap()))
        .collect()
}

#[test]
fn a_road_file_keeps_the_raw_rss_track_on_the_road() {
    let dir = simulated("road");
    localize(&dir, "rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "free.csv", &[]);
    // The simulated road: y from 0 (right edge) to 14 m, along x.
    std::fs::write(dir.join("road.csv"), "x,y\n0,7\n300,7\n").unwrap();
    let road = dir.join("road.csv");
    let with_road = ["--road", road.to_str().unwrap(), "--road-width-m", "14"];
    localize(&dir, "rsus.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "road.csv.track", &with_road);
    let (free, kept) = (lateral(&dir, "free.csv"), lateral(&dir, "road.csv.track"));
    assert_eq!(free.len(), kept.len());
    assert_ne!(free, kept, "the road changed nothing");
    // The prior is soft (0.5 m): the track stays within a metre of the corridor.
    assert!(kept.iter().all(|y| (-1.0..=15.0).contains(y)), "{:?}", kept.iter().copied().fold(f64::NAN, f64::min));
    // The track says that a map was used: its method is CV2X-LOCA-RSS-road.
    let methods = |track: &str| {
        let text = std::fs::read_to_string(dir.join(track)).unwrap();
        let mut lines = text.lines();
        let column = lines.next().unwrap().split(',').position(|c| c == "method").unwrap();
        lines.map(|l| l.split(',').nth(column).unwrap().to_owned()).collect::<std::collections::BTreeSet<_>>()
    };
    assert_eq!(methods("free.csv").into_iter().collect::<Vec<_>>(), ["CV2X-LOCA-RSS"]);
    assert_eq!(methods("road.csv.track").into_iter().collect::<Vec<_>>(), ["CV2X-LOCA-RSS-road"]);
    let (a, b) = (evaluate(&dir, "free.csv", "truth.csv", &[]), evaluate(&dir, "road.csv.track", "truth.csv", &[]));
    assert!(b["standard"]["rmse_m"].as_f64().unwrap() <= a["standard"]["rmse_m"].as_f64().unwrap());

    // The same road as GeoJSON in degrees, with the RSU table in degrees: the same track.
    let origin = LocalFrame { origin_lat_deg: 40.7649, origin_lon_deg: -111.8421 };
    to_degrees(&dir, origin);
    let ll = |x: f64, y: f64| origin.to_geodetic(&cv2x_rss_model::Position::new(x, y)).unwrap();
    let ((la, lo), (lb, lob)) = (ll(0.0, 7.0), ll(300.0, 7.0));
    std::fs::write(
        dir.join("road.geojson"),
        format!(r#"{{"type":"Feature","properties":{{}},"geometry":{{"type":"LineString","coordinates":[[{lo},{la}],[{lob},{lb}]]}}}}"#),
    )
    .unwrap();
    let geo_road = dir.join("road.geojson");
    let with_geo = ["--road", geo_road.to_str().unwrap(), "--road-width-m", "14"];
    localize(&dir, "rsus_geo.csv", "vehicle_log.csv", "rsu_log.csv", "beacons.csv", "geo.track", &with_geo);
    let g = evaluate(&dir, "geo.track", "truth_geo.csv", &[]);
    let (rb, rg) = (b["standard"]["rmse_m"].as_f64().unwrap(), g["standard"]["rmse_m"].as_f64().unwrap());
    assert!((rb - rg).abs() < 1e-2, "RMSE {rb} m with the metric road, {rg} m with the GeoJSON road");

    // A road given to a method that cannot use it, or in degrees beside a metric table,
    // is an error, not silently ignored.
    let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let base = |rsus: &str, road: &str, method: &str| {
        run(&[
            "localize",
            "--rsus",
            &p(rsus),
            "--log",
            &p("vehicle_log.csv"),
            "--gamma",
            "2.7",
            "--method",
            method,
            "--road",
            &p(road),
            "--road-width-m",
            "14",
            "--out",
            &p("x.csv"),
        ])
    };
    fails_with(&base("rsus.csv", "road.csv", "CV2X-LOCA"), &["does not use a road"]);
    fails_with(&base("rsus.csv", "road.geojson", "CV2X-LOCA-RSS"), &["road.geojson", "lat"]);
    // The road variant without a road names the flags that give one.
    let no_road = localize_files(&dir, SIMULATED_INPUTS, &["--method", "CV2X-LOCA-RSS-road", "--out", &p("x.csv")]);
    fails_with(&no_road, &["CV2X-LOCA-RSS-road", "--road", "--road-width-m"]);
    assert!(!dir.join("x.csv").exists());
}

#[test]
fn a_known_start_in_lat_lon_is_put_in_the_rsu_tables_frame() {
    let dir = simulated("geo_known");
    let origin = LocalFrame { origin_lat_deg: 40.7649, origin_lon_deg: -111.8421 };
    to_degrees(&dir, origin);
    // The vehicle's true first state (velocity from the truth's first difference),
    // in metres and in degrees; the velocity is east and north in both.
    let truth = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        truth.lines().skip(1).take(2).map(|l| l.split(',').skip(1).map(|f| f.parse().unwrap()).collect()).collect();
    let mac = truth.lines().nth(1).unwrap().split(',').next().unwrap().to_owned();
    let (t, x, y) = (rows[0][0], rows[0][1], rows[0][2]);
    let (vx, vy) = ((rows[1][1] - x) / (rows[1][0] - t), (rows[1][2] - y) / (rows[1][0] - t));
    let (lat, lon) = origin.to_geodetic(&cv2x_rss_model::Position::new(x, y)).unwrap();
    let tail = "position_sigma_m,velocity_sigma_mps";
    std::fs::write(
        dir.join("start_m.csv"),
        format!("vehicle,time_s,x_m,y_m,vx_mps,vy_mps,{tail}\n{mac},{t},{x},{y},{vx},{vy},2,1\n"),
    )
    .unwrap();
    std::fs::write(
        dir.join("start_g.csv"),
        format!("vehicle,time_s,lat,lon,vx_mps,vy_mps,{tail}\n{mac},{t},{lat:.10},{lon:.10},{vx},{vy},2,1\n"),
    )
    .unwrap();
    let p = |f: &str| dir.join(f).to_str().unwrap().to_owned();
    let files = ["vehicle_log.csv", "rsu_log.csv", "beacons.csv"];
    localize(&dir, "rsus.csv", files[0], files[1], files[2], "cold.csv", &[]);
    localize(&dir, "rsus.csv", files[0], files[1], files[2], "known_m.csv", &["--known-start", &p("start_m.csv")]);
    localize(&dir, "rsus_geo.csv", files[0], files[1], files[2], "known_g.csv", &["--known-start", &p("start_g.csv")]);
    // The same start in either frame gives the same track (the frames differ by a shift
    // of a few hundred metres, where the tangent planes agree to well below a millimetre),
    // and not the cold start's.
    let ale = |track: &str, truth: &str| evaluate(&dir, track, truth, &[])["standard"]["ale_m"].as_f64().unwrap();
    let (m, g, cold) =
        (ale("known_m.csv", "truth.csv"), ale("known_g.csv", "truth_geo.csv"), ale("cold.csv", "truth.csv"));
    assert!((m - g).abs() < 1e-2, "ALE {m} m with the start in metres, {g} m in degrees");
    assert!((m - cold).abs() > 1e-4, "the known start changed nothing (ALE {m} m, cold {cold} m)");
    // Degrees beside a metric RSU table cannot be put in metres: an error naming the file.
    let out = localize_files(&dir, SIMULATED_INPUTS, &["--known-start", &p("start_g.csv"), "--out", &p("x.csv")]);
    fails_with(&out, &["start_g.csv", "lat"]);
    assert!(!dir.join("x.csv").exists());
}
