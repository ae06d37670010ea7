//! An RSU log whose clock is an hour off never meets the vehicle log: the report warns
//! about it (it would otherwise quietly form a phantom second track), and a log with a
//! correct clock gets no warning.

use cv2x_data_match::{Inputs, MatchConfig, load};
use cv2x_scenario::{Scenario, simulate};

fn shifted_rsu_log(text: &str, shift_s: f64) -> String {
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            out.push_str(line);
        } else {
            // rsu,mac,timestamp,rssi
            let f: Vec<&str> = line.split(',').collect();
            let t: f64 = f[2].parse().unwrap();
            out.push_str(&format!("{},{},{:.3},{}", f[0], f[1], t + shift_s, f[3]));
        }
        out.push('\n');
    }
    out
}

#[test]
fn an_rsu_log_an_hour_off_is_warned_about_and_a_correct_one_is_not() {
    let dir = std::env::temp_dir().join(format!("cv2x-data-match-clock-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sim = simulate(&Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap(), 4).unwrap();
    sim.write_dir(&dir).unwrap();
    let rsu_log = std::fs::read_to_string(dir.join("rsu_log.csv")).unwrap();
    std::fs::write(dir.join("rsu_log_hour.csv"), shifted_rsu_log(&rsu_log, 3600.0)).unwrap();
    let inputs = |rsu_log: &str| Inputs {
        rsus: dir.join("rsus.csv"),
        vehicle_logs: vec![dir.join("vehicle_log.csv")],
        rsu_logs: vec![dir.join(rsu_log)],
        beacon_logs: Vec::new(),
    };
    let good = load(&inputs("rsu_log.csv"), MatchConfig::default()).unwrap();
    assert!(good.report.warnings().is_empty(), "{:?}", good.report.warnings());
    assert!(good.report.files[1].paired > 0);

    let off = load(&inputs("rsu_log_hour.csv"), MatchConfig::default()).unwrap();
    let warnings = off.report.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("rsu_log_hour.csv") && warnings[0].contains("offset"), "{}", warnings[0]);
    assert_eq!(off.report.files[1].paired, 0);
    // The phantom instants are there, an hour later: about twice the snapshots.
    assert!(off.report.snapshots > good.report.snapshots * 3 / 2);
    assert!(off.report.to_string().contains("warning: "));
    std::fs::remove_dir_all(&dir).unwrap();
}
