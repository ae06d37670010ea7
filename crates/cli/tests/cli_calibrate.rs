//! End-to-end test of `cv2x-loca calibrate`: real files in a temporary directory, the
//! built binary, its table, its JSON and its error message.

use std::path::PathBuf;

mod common;
use common::*;

/// rsus.csv and beacons.csv: RSU 0 hears RSU 1 (16 m) and RSU 2 (60 m) noise-free with
/// γ = 3.4 and P0 = −40 dBm, plus one unparsable and one unknown-RSU row the reader
/// must reject. RSUs 1 and 2 hear nothing.
fn write_inputs(dir: &std::path::Path, with_p0: bool) -> (PathBuf, PathBuf) {
    let rsus = dir.join("rsus.csv");
    let header = if with_p0 { "rsu,x,y,p0_dbm\n" } else { "rsu,x,y\n" };
    let row = |id, x, y| if with_p0 { format!("{id},{x},{y},-40.0\n") } else { format!("{id},{x},{y}\n") };
    std::fs::write(&rsus, format!("{header}{}{}{}", row(0, 0.0, 0.0), row(1, 0.0, 16.0), row(2, 60.0, 0.0))).unwrap();
    let p = |d: f64| -40.0 - 34.0 * d.log10();
    let beacons = dir.join("beacons.csv");
    std::fs::write(
        &beacons,
        format!(
            "receiver,sender,timestamp,rssi\n0,1,0.0,{:.6}\n0,2,0.5,{:.6}\n0,1,1.0,{:.6}\n0,2,1.5,garbage\n0,9,2.0,-70\n",
            p(16.0),
            p(60.0),
            p(16.0)
        ),
    )
    .unwrap();
    (rsus, beacons)
}

#[test]
fn calibrate_prints_the_table_and_the_json_with_gamma_and_flags() {
    let dir = temp_dir("calibrate", "ok");
    let (rsus, beacons) = write_inputs(&dir, true);
    let out = cv2x_loca().arg("calibrate").arg("--rsus").arg(&rsus).arg("--beacons").arg(&beacons).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    let row0 = table.lines().find(|l| l.trim_start().starts_with("0 ")).unwrap();
    assert!(row0.contains("3.400"), "{table}");
    assert!(table.lines().filter(|l| l.contains("nominal_gamma")).count() == 2, "{table}");
    assert!(table.contains("beacons: 3 total, 3 used"), "{table}");
    // The two bad rows never reach the calibration; the reader reports them on stderr.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("beacons.csv"), "{stderr}");

    let out = cv2x_loca()
        .args(["calibrate", "--json", "--gamma", "2.5", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rsus_json = &json["calibration"]["rsus"];
    // The RSSI is written with 6 decimals: γ̂ is exact to 5e-7 dB / (10·log10 16) ≈ 4e-8.
    assert!((rsus_json[0]["gamma"].as_f64().unwrap() - 3.4).abs() < 1e-6);
    assert_eq!(rsus_json[0]["anchors"].as_array().unwrap().len(), 2);
    assert_eq!(rsus_json[1]["flags"], "nominal_gamma");
    assert!((rsus_json[1]["gamma"].as_f64().unwrap() - 2.5).abs() < 1e-12, "the fallback is --gamma");
    assert!(json["input_report"].is_object());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn calibrate_without_any_p0_names_the_rsu_and_the_option() {
    let dir = temp_dir("calibrate", "no-p0");
    let (rsus, beacons) = write_inputs(&dir, false);
    let out = cv2x_loca().arg("calibrate").arg("--rsus").arg(&rsus).arg("--beacons").arg(&beacons).output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("RSU 0") && stderr.contains("--p0"), "{stderr}");
    // With --p0 the same files calibrate.
    let out = cv2x_loca()
        .args(["calibrate", "--p0", "-40", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--out-rsus` writes the RSU table with the fitted γ̂ in the calibrated RSU's row
/// (RSU 0: 3.4 from the noise-free beacons) and leaves the others' rows as they were;
/// it refuses to overwrite an input.
#[test]
fn calibrate_writes_the_rsu_table_with_the_fitted_gamma() {
    let dir = temp_dir("calibrate", "out-rsus");
    let (rsus, beacons) = write_inputs(&dir, true);
    let fitted = dir.join("fitted.csv");
    let out = cv2x_loca()
        .args(["calibrate", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .arg("--out-rsus")
        .arg(&fitted)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&fitted).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("rsu,x,y,p0_dbm,gamma"));
    let row0: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(row0[0], "0");
    let gamma: f64 = row0[4].parse().unwrap();
    assert!((gamma - 3.4).abs() < 1e-6, "{text}");
    // RSUs 1 and 2 heard nothing: their γ column stays empty.
    assert!(lines.all(|l| l.ends_with(',')), "{text}");
    let clobber = cv2x_loca()
        .args(["calibrate", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .arg("--out-rsus")
        .arg(&rsus)
        .output()
        .unwrap();
    fails_with(&clobber, &["--out-rsus", "--rsus"]);
}

/// An extra column of the RSU table is reported as ignored, as the logs' are.
#[test]
fn an_extra_rsu_table_column_is_reported_as_ignored() {
    let dir = temp_dir("calibrate", "extra-column");
    let (_, beacons) = write_inputs(&dir, true);
    let rsus = dir.join("named.csv");
    std::fs::write(&rsus, "rsu,name,x,y,p0_dbm\n0,pole-a,0,0,-40\n1,pole-b,0,16,-40\n2,pole-c,60,0,-40\n").unwrap();
    let out = cv2x_loca().args(["calibrate", "--rsus"]).arg(&rsus).arg("--beacons").arg(&beacons).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("named.csv: ignored columns: name"));
}

/// Six RSUs on both sides of a 16 m road, each hearing every other one noise-free with
/// its own receive offset G and exponent γ; RSU 2's row already carries an offset of
/// 4 dB (its true one is 6.5 dB), so its beacons are read with 4 dB removed.
const TRUE_OFFSETS_DB: [f64; 6] = [5.0, -3.0, 6.5, 12.0, -8.0, 2.0];

fn write_gain_inputs(dir: &std::path::Path) -> (PathBuf, PathBuf) {
    let at = |i: usize| (60.0 * (i / 2) as f64, if i.is_multiple_of(2) { 0.0 } else { 16.0 });
    let rsus = dir.join("rsus.csv");
    let mut table = String::from("rsu,x,y,p0_dbm,rx_offset_db\n");
    for i in 0..6 {
        let (x, y) = at(i);
        let offset = if i == 2 { "4.0" } else { "" };
        table.push_str(&format!("{i},{x},{y},-40.0,{offset}\n"));
    }
    std::fs::write(&rsus, table).unwrap();
    let mut log = String::from("receiver,sender,timestamp,rssi\n");
    for (rx, offset) in TRUE_OFFSETS_DB.iter().enumerate() {
        let gamma = 2.5 + 0.2 * rx as f64;
        for tx in (0..6).filter(|&tx| tx != rx) {
            let ((x0, y0), (x1, y1)) = (at(rx), at(tx));
            let d = (x1 - x0).hypot(y1 - y0);
            let rssi = -40.0 + offset - 10.0 * gamma * d.log10();
            log.push_str(&format!("{rx},{tx},{}.0,{rssi:.9}\n", tx));
        }
    }
    let beacons = dir.join("beacons.csv");
    std::fs::write(&beacons, log).unwrap();
    (rsus, beacons)
}

/// The column `name` of a CSV row, by the header.
fn column(text: &str, row: usize, name: &str) -> String {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}: {text}"));
    lines.nth(row).unwrap().split(',').nth(k).unwrap().to_owned()
}

/// `--fit-rx-offset` recovers every receive offset and exponent from noise-free beacons
/// (the offset already in RSU 2's row added back), prints them in the table, writes
/// them to `--out-rsus`; calibrating again with that table finds no offset left; and
/// the flag refuses the fits it cannot combine with.
#[test]
fn calibrate_fits_the_receive_offsets_and_writes_them_to_the_rsu_table() {
    let dir = temp_dir("calibrate", "rx-offset");
    let (rsus, beacons) = write_gain_inputs(&dir);
    let fitted = dir.join("fitted.csv");
    let out = cv2x_loca()
        .args(["calibrate", "--fit-rx-offset", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .arg("--out-rsus")
        .arg(&fitted)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.lines().next().unwrap().contains("gain_db"), "{table}");
    let row2 = table.lines().find(|l| l.trim_start().starts_with("2 ")).unwrap();
    assert!(row2.contains(" 2.50 ") && row2.contains("receiver_gain_fitted"), "{table}");
    let text = std::fs::read_to_string(&fitted).unwrap();
    for (i, truth) in TRUE_OFFSETS_DB.iter().enumerate() {
        let offset: f64 = column(&text, i, "rx_offset_db").parse().unwrap();
        assert!((offset - truth).abs() < 1e-6, "RSU {i}: {offset} vs {truth}\n{text}");
        let gamma: f64 = column(&text, i, "gamma").parse().unwrap();
        assert!((gamma - (2.5 + 0.2 * i as f64)).abs() < 1e-6, "RSU {i}: {gamma}\n{text}");
    }

    // With the fitted table the beacons are read with the whole offset removed.
    let again = cv2x_loca()
        .args(["calibrate", "--fit-rx-offset", "--json", "--rsus"])
        .arg(&fitted)
        .arg("--beacons")
        .arg(&beacons)
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let json: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    for e in json["calibration"]["rsus"].as_array().unwrap() {
        let gain = e["receiver_gain_db"].as_f64().unwrap();
        assert!(gain.abs() < 1e-6, "{e}");
    }

    let both = cv2x_loca()
        .args(["calibrate", "--fit-rx-offset", "--fit-p0", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .output()
        .unwrap();
    // A usage error: clap's exit code 2 and both flags named.
    assert_eq!(both.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&both.stderr);
    assert!(stderr.contains("--fit-rx-offset") && stderr.contains("--fit-p0"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An RSU whose anchors are all at one distance cannot separate its offset from γ: the
/// fit falls back to γ alone, says so on stderr, and its row gets no offset.
#[test]
fn an_offset_that_cannot_be_separated_is_said_and_not_written() {
    let dir = temp_dir("calibrate", "rx-offset-fallback");
    let rsus = dir.join("rsus.csv");
    std::fs::write(&rsus, "rsu,x,y,p0_dbm\n0,0,0,-40\n1,0,16,-40\n2,16,0,-40\n").unwrap();
    let beacons = dir.join("beacons.csv");
    std::fs::write(&beacons, "receiver,sender,timestamp,rssi\n0,1,0,-80\n0,2,1,-81\n0,1,2,-79\n").unwrap();
    let fitted = dir.join("fitted.csv");
    let out = cv2x_loca()
        .args(["calibrate", "--fit-rx-offset", "--rsus"])
        .arg(&rsus)
        .arg("--beacons")
        .arg(&beacons)
        .arg("--out-rsus")
        .arg(&fitted)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("RSU 0: receive offset not fitted"), "{stderr}");
    let text = std::fs::read_to_string(&fitted).unwrap();
    assert!(!text.lines().next().unwrap().contains("rx_offset_db"), "{text}");
    // γ alone is still fitted: 40 dB over log10(16) decades between P0 and the mean RSSI.
    let gamma: f64 = column(&text, 0, "gamma").parse().unwrap();
    assert!((gamma - 40.0 / (10.0 * 16f64.log10())).abs() < 1e-9, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
