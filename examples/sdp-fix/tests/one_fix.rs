//! The fix of noise-free readings is the vehicle's position; RSSI from ranges computed by
//! hand (not by the crate) checks the whole path.

use cv2x_example_sdp_fix::coarse_fix;
use cv2x_sdp_coarse::Position;

#[test]
fn noise_free_readings_give_the_vehicle_position() {
    let rsus = [Position::new(0.0, 0.0), Position::new(60.0, 0.0), Position::new(30.0, 16.0)];
    let vehicle = Position::new(22.0, 5.0);
    // Eq. 1 by hand: P = P0 − 10 γ log10(d / 1 m), P0 = −40 dBm, γ = 3.
    let rssi: Vec<f64> = rsus.iter().map(|r| -40.0 - 30.0 * (r - vehicle).norm().log10()).collect();
    let fix = coarse_fix(&rsus, &rssi, -40.0, 3.0).unwrap();
    assert!((fix - vehicle).norm() < 1e-4, "fix {fix} vs {vehicle}");
    // Two readings cannot give a fix: a typed error, not a panic.
    assert!(coarse_fix(&rsus[..2], &rssi[..2], -40.0, 3.0).is_err());
}
