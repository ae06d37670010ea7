//! Log files written by hand (noise-free RSSI of a vehicle driving along y = 4 m past
//! four RSUs) go to a track through the facade alone.

use std::fmt::Write as _;

use cv2x_example_logs_to_track::track_from_logs;
use cv2x_loca::model::{LogDistance, MethodId, Position};

#[test]
fn noise_free_logs_give_the_true_positions_through_the_facade_alone() {
    let dir = std::env::temp_dir().join(format!("cv2x-example-logs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rsus = [(1u32, 0.0, 0.0), (2, 40.0, 12.0), (3, 80.0, 0.0), (4, 120.0, 12.0)];
    let mut table = String::from("rsu,x,y,p0_dbm\n");
    for (id, x, y) in rsus {
        writeln!(table, "{id},{x},{y},-40").unwrap();
    }
    // γ = 2.5 everywhere; the test gives it as the nominal exponent.
    let model = LogDistance::new(-40.0, 2.5, 1.0, 2.0).unwrap();
    let truth = |t: f64| Position::new(20.0 + 10.0 * t, 4.0);
    let mut log = String::from("mac,timestamp,rsu,rssi\n");
    for k in 0..8 {
        let t = f64::from(k);
        for (id, x, y) in rsus {
            let rssi = model.mean_rssi_dbm((truth(t) - Position::new(x, y)).norm());
            writeln!(log, "00:16:EA:AE:3C:30,{:.3},{id},{rssi:.6}", 1_680_000_000.0 + t).unwrap();
        }
    }
    std::fs::write(dir.join("rsus.csv"), table).unwrap();
    std::fs::write(dir.join("vehicle_log.csv"), log).unwrap();

    let track = track_from_logs(&dir.join("rsus.csv"), &dir.join("vehicle_log.csv"), MethodId::Sdp, 2.5).unwrap();
    assert_eq!(track.points.len(), 8);
    assert!(track.skipped.is_empty());
    for p in &track.points {
        let t = p.estimate.time_s - 1_680_000_000.0;
        // RSSI written with 6 decimals: the SDP recovers the position to millimetres.
        let error = (p.estimate.position - truth(t)).norm();
        assert!(error < 0.01, "t = {t}: error {error} m");
        assert_eq!(p.estimate.method, MethodId::Sdp);
    }
    // A filter run on the same files gives one point per instant too.
    let tracked =
        track_from_logs(&dir.join("rsus.csv"), &dir.join("vehicle_log.csv"), MethodId::Cv2xLoca, 2.5).unwrap();
    assert_eq!(tracked.instants(), 8);
    std::fs::remove_dir_all(&dir).unwrap();
}
