//! A downstream crate that depends on `cv2x-loca` alone: it writes a tiny RSU table and
//! vehicle log, and localizes the vehicle with [`track_from_logs`], as a user with real
//! log files would. Its test (`cargo test -p cv2x-example-logs-to-track`) proves that
//! the facade is enough — no stage crate, no command-line code.

use std::path::Path;

use cv2x_loca::matching::{Inputs, MatchConfig};
use cv2x_loca::model::{Localization, MethodId};
use cv2x_loca::{Localizer, NominalPathLoss, Result, localize_logs};

/// The tracks of every vehicle of `vehicle_log` (RSUs in `rsus`), localized by `method`
/// with the nominal path-loss exponent `gamma` for RSUs whose row has none.
///
/// # Errors
/// Unreadable or malformed files, an RSU without P0 or γ, the method's errors.
pub fn track_from_logs(rsus: &Path, vehicle_log: &Path, method: MethodId, gamma: f64) -> Result<Localization> {
    let inputs = Inputs { rsus: rsus.to_owned(), vehicle_logs: vec![vehicle_log.to_owned()], ..Inputs::default() };
    let nominal = NominalPathLoss { gamma: Some(gamma), ..NominalPathLoss::default() };
    let run = localize_logs(&inputs, MatchConfig::default(), &Localizer::new(method)?, &nominal, Default::default())?;
    Ok(run.localization)
}
