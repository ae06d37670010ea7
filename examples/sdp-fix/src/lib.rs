//! A downstream crate that depends on `cv2x-sdp-coarse` alone: a one-off coarse fix
//! (the SDP relaxation of Eq. 14) from RSU positions and RSSI readings, with no MAC, time
//! or σ to invent. Its test (`cargo test -p cv2x-example-sdp-fix`) proves that the stage
//! crate stands on its own.

use cv2x_sdp_coarse::{LogDistance, Position, Result, SdpEstimator};

/// The coarse fix of a vehicle that hears RSUs at `rsus` (m) with the RSSI `rssi_dbm`
/// (dBm), for RSUs that all follow the log-distance model with `p0_dbm` at 1 m and
/// exponent `gamma`.
///
/// # Errors
/// Fewer than three readings, non-finite values, an invalid model, or a failed solve.
pub fn coarse_fix(rsus: &[Position], rssi_dbm: &[f64], p0_dbm: f64, gamma: f64) -> Result<Position> {
    // σ does not enter the SDP; any valid value will do.
    let model = LogDistance::new(p0_dbm, gamma, LogDistance::D0_M, 2.0)?;
    let readings: Vec<(Position, f64)> = rsus.iter().copied().zip(rssi_dbm.iter().copied()).collect();
    Ok(SdpEstimator::default().fix_from(&readings, &model)?.position)
}
