//! From log files to tracks in one call: read the RSU table and the logs, match them
//! (stage 1), resolve the nominal path-loss model, prepare the method (stage 3 for the
//! pipelines) and localize every vehicle (stages 2 and 4).

use std::sync::Arc;

use cv2x_baselines::MethodInputs;
use cv2x_data_match::{Inputs, MatchConfig, Report, RsuTable};
use cv2x_rss_model::{Localization, LogDistance};

use crate::error::{Error, Result};
use crate::methods::{Localizer, MethodContext, Prepared};

/// The nominal path-loss model of the RSUs whose row in the RSU table lacks `p0_dbm` or
/// `gamma`; a row's own value wins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalPathLoss {
    /// Nominal P0 at d0 = 1 m (dBm). Needed unless every row has `p0_dbm`.
    pub p0_dbm: Option<f64>,
    /// Nominal path-loss exponent γ. Needed unless every row has `gamma`.
    pub gamma: Option<f64>,
    /// Shadowing σ (dB) assumed by the estimators that use it.
    pub sigma_db: f64,
}

impl Default for NominalPathLoss {
    /// No nominal P0 or γ (the RSU table must give them), σ = 2 dB (Table II).
    fn default() -> Self {
        NominalPathLoss { p0_dbm: None, gamma: None, sigma_db: 2.0 }
    }
}

impl NominalPathLoss {
    /// The nominal model for `table`: the given values, else (when every row has its
    /// own) the first row's — which then enters no estimate.
    ///
    /// # Errors
    /// [`Error::MissingNominal`] naming the first RSU without the value and the flag
    /// that supplies it; an invalid model.
    pub fn resolve(&self, table: &RsuTable) -> Result<LogDistance> {
        let missing = |column: &'static str, flag: &'static str, has: fn(&cv2x_data_match::RsuEntry) -> bool| {
            table.entries().find(|e| !has(e)).map(|e| Error::MissingNominal {
                rsu: e.rsu.id,
                path: table.path().to_owned(),
                line: e.line,
                column,
                flag,
            })
        };
        let p0 = match self.p0_dbm {
            Some(p) => p,
            None => match missing("p0_dbm", "--p0", |e| e.p0_dbm.is_some()) {
                Some(e) => return Err(e),
                None => table.entries().find_map(|e| e.p0_dbm).unwrap_or(0.0),
            },
        };
        let gamma = match self.gamma {
            Some(g) => g,
            None => match missing("gamma", "--gamma", |e| e.gamma.is_some()) {
                Some(e) => return Err(e),
                None => table.entries().find_map(|e| e.gamma).unwrap_or(3.0),
            },
        };
        Ok(LogDistance::new(p0, gamma, LogDistance::D0_M, self.sigma_db)?)
    }
}

/// What [`localize_logs`] produces.
#[derive(Debug, Clone)]
pub struct LogRun {
    /// The RSU table read.
    pub rsus: RsuTable,
    /// Stage 1's account of every input record (used, merged, rejected with file, line
    /// and reason).
    pub report: Report,
    /// The number of matched snapshots.
    pub snapshots: usize,
    /// The method as prepared for the deployment (its C-RSU calibration, if any).
    pub prepared: Prepared,
    /// The tracks.
    pub localization: Localization,
}

/// Localizes every vehicle of the logs of `inputs` with `localizer`.
///
/// # Examples
/// ```
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// # let dir = std::env::temp_dir().join(format!("cv2x-loca-doc-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir)?;
/// # let sim = cv2x_scenario::simulate(&cv2x_scenario::Scenario::preset("elevated")?.with_road_length_m(200.0)?, 1)?;
/// # sim.write_dir(&dir)?;
/// use cv2x_loca::matching::{Inputs, MatchConfig};
/// use cv2x_loca::model::MethodId;
/// use cv2x_loca::{Localizer, NominalPathLoss, localize_logs};
///
/// let inputs = Inputs {
///     rsus: dir.join("rsus.csv"),
///     vehicle_logs: vec![dir.join("vehicle_log.csv")],
///     rsu_logs: vec![dir.join("rsu_log.csv")],
///     beacon_logs: vec![dir.join("beacons.csv")],
/// };
/// let nominal = NominalPathLoss { gamma: Some(2.7), ..NominalPathLoss::default() };
/// let localizer = Localizer::new(MethodId::Cv2xLocaTuned)?;
/// let run = localize_logs(&inputs, MatchConfig::default(), &localizer, &nominal, Default::default())?;
/// assert!(run.report.is_clean());
/// assert_eq!(run.localization.instants(), run.snapshots);
/// assert!(run.localization.points.iter().all(|p| p.estimate.method == MethodId::Cv2xLocaTuned));
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok(()) }
/// ```
///
/// # Errors
/// Unreadable or malformed inputs ([`Error::Matching`], naming the file and line), an
/// RSU without a nominal value ([`Error::MissingNominal`]), or the method's errors.
pub fn localize_logs(
    inputs: &Inputs,
    match_config: MatchConfig,
    localizer: &Localizer,
    nominal: &NominalPathLoss,
    method_inputs: MethodInputs,
) -> Result<LogRun> {
    let matched = cv2x_data_match::load(inputs, match_config)?;
    let nominal = nominal.resolve(&matched.rsus)?;
    let context = MethodContext {
        nominal: matched.rsus.deployment(nominal)?,
        beacons: Arc::new(matched.beacons),
        inputs: method_inputs,
    };
    let prepared = localizer.prepare(&context)?;
    let snapshots: Vec<_> = matched.snapshots.into_iter().map(|s| s.snapshot).collect();
    let localization = prepared.localize(&snapshots)?;
    Ok(LogRun { rsus: matched.rsus, report: matched.report, snapshots: snapshots.len(), prepared, localization })
}
