//! From log files to tracks in one call: read the RSU table and the logs, match them
//! (stage 1), resolve the nominal path-loss model, prepare the method (stage 3 for the
//! pipelines) and localize every vehicle (stages 2 and 4).

use std::sync::Arc;

use cv2x_baselines::{MethodInputs, RangeCalibration};
use cv2x_data_match::{Inputs, LogKind, MatchConfig, Matcher, Report, RsuTable};
use cv2x_rss_model::{Beacon, CalibrationPair, Deployment, Localization, LogDistance, Needs, Skipped};

use crate::error::{Error, Result};
use crate::methods::{Localizer, MethodContext, Prepared};
use crate::selection::ReadingSelection;
use crate::stream::{DEFAULT_BATCH, Streamer, TrackRow};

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

/// What [`localize_logs_with`] reports besides the rows.
#[derive(Debug, Clone)]
pub struct LogSummary {
    /// The RSU table read.
    pub rsus: RsuTable,
    /// Stage 1's account of every input record (used, merged, rejected with file, line
    /// and reason).
    pub report: Report,
    /// The number of matched snapshots (= rows).
    pub snapshots: usize,
    /// How many rows have a position.
    pub points: usize,
    /// The first instant without a position, if any (for a message).
    pub first_skipped: Option<Skipped>,
    /// Readings dropped by the [`ReadingSelection`]: at or below the noise floor, and
    /// beyond the N strongest of their snapshot.
    pub dropped_readings: (u64, u64),
    /// When a method that needs calibration pairs got none, the number of pairs built
    /// from the beacons instead ([`beacon_pairs`]).
    pub calibration_pairs_from_beacons: Option<usize>,
    /// The method as prepared for the deployment (its C-RSU calibration, if any).
    pub prepared: Prepared,
}

/// What [`localize_logs`] produces.
#[derive(Debug, Clone)]
pub struct LogRun {
    /// The RSU table, the report, the prepared method.
    pub summary: LogSummary,
    /// The tracks.
    pub localization: Localization,
}

/// Localizes every vehicle of the logs of `inputs` with `localizer`, streaming: each
/// row goes to `sink` in (vehicle, time) order as soon as it is known, so memory is
/// bounded by stage 1's sort buffer and one batch of snapshots whatever the length of
/// the logs (see [`Streamer`]). Each snapshot's readings pass `selection` first (the
/// readings it drops are counted in the summary).
///
/// The beacon logs are read first (stage 3 needs them before any vehicle is tracked),
/// then everything is matched and localized in one pass; the beacons' records are
/// accounted for in the report of that pass.
///
/// # Errors
/// Unreadable or malformed inputs ([`Error::Matching`], [`Error::Formats`], naming the
/// file and line), an RSU without a nominal value ([`Error::MissingNominal`]), the
/// method's errors, or `sink`'s.
pub fn localize_logs_with(
    inputs: &Inputs,
    match_config: MatchConfig,
    localizer: &Localizer,
    nominal: &NominalPathLoss,
    method_inputs: MethodInputs,
    selection: ReadingSelection,
    mut sink: impl FnMut(TrackRow) -> Result<()>,
) -> Result<LogSummary> {
    selection.validate()?;
    let from_beacons = calibrates_from_beacons(localizer, &method_inputs, inputs);
    if !from_beacons {
        localizer.check_inputs(&method_inputs)?;
    }
    let rsus = RsuTable::from_path(&inputs.rsus)?;
    let nominal = nominal.resolve(&rsus)?;
    let beacons = read_beacons(&rsus, inputs, &match_config)?;
    let deployment = rsus.deployment(nominal)?;
    let mut method_inputs = method_inputs;
    let mut calibration_pairs_from_beacons = None;
    if from_beacons {
        let pairs = beacon_pairs(&deployment, &beacons);
        calibration_pairs_from_beacons = Some(pairs.len());
        method_inputs.calibration = Some(Arc::new(RangeCalibration::new(pairs)?));
    }
    let context = MethodContext { nominal: deployment, beacons: Arc::new(beacons), inputs: method_inputs };
    let prepared = localizer.prepare(&context)?;

    let mut streamer = Streamer::new(&prepared, DEFAULT_BATCH);
    let (mut snapshots, mut points, mut first_skipped) = (0usize, 0usize, None);
    let mut count = |row: TrackRow| -> Result<()> {
        snapshots += 1;
        match &row {
            TrackRow::Point(_) => points += 1,
            TrackRow::Skipped(s) if first_skipped.is_none() => first_skipped = Some(s.clone()),
            TrackRow::Skipped(_) => {}
        }
        sink(row)
    };
    // The matcher's sink returns its own error type: a failure of ours is kept here and
    // stops the localization (the remaining snapshots are only counted).
    let mut failure: Option<Error> = None;
    let mut dropped_readings = (0u64, 0u64);
    let (rsus, done) = cv2x_data_match::load_with(inputs, match_config, |mut m| {
        let (below, beyond) = selection.apply(&mut m.snapshot);
        dropped_readings.0 += below as u64;
        dropped_readings.1 += beyond as u64;
        if failure.is_none()
            && let Err(e) = streamer.push(m.snapshot, &mut count)
        {
            failure = Some(e);
        }
        Ok(())
    })?;
    if let Some(e) = failure {
        return Err(e);
    }
    streamer.finish(&mut count)?;
    Ok(LogSummary {
        rsus,
        report: done.report,
        snapshots,
        points,
        first_skipped,
        dropped_readings,
        calibration_pairs_from_beacons,
        prepared,
    })
}

/// Whether the method needs calibration pairs, none were given, and beacon logs were:
/// then the beacons are its calibration (each an RSSI at a known RSU-to-RSU distance).
pub fn calibrates_from_beacons(localizer: &Localizer, method_inputs: &MethodInputs, inputs: &Inputs) -> bool {
    localizer.method().info().needs == Needs::Calibration
        && method_inputs.calibration.is_none()
        && !inputs.beacon_logs.is_empty()
}

/// Calibration pairs from RSU-to-RSU beacons: the received RSSI at the distance between
/// the two RSUs' surveyed positions (the environment's own RSS-distance relation, as
/// the C-RSU stage uses it). Beacons naming an RSU the deployment lacks, or between
/// coincident RSUs, give no pair.
pub fn beacon_pairs(deployment: &Deployment, beacons: &[Beacon]) -> Vec<CalibrationPair> {
    beacons
        .iter()
        .filter_map(|b| {
            let (s, r) = (deployment.rsu(b.sender)?, deployment.rsu(b.receiver)?);
            let distance_m = (s.position - r.position).norm();
            (distance_m > 0.0).then_some(CalibrationPair { rssi_dbm: b.rssi_dbm, distance_m })
        })
        .collect()
}

/// The beacons of the beacon logs alone (a first, small pass for stage 3).
fn read_beacons(rsus: &RsuTable, inputs: &Inputs, config: &MatchConfig) -> Result<Vec<Beacon>> {
    if inputs.beacon_logs.is_empty() {
        return Ok(Vec::new());
    }
    let mut m = Matcher::new(rsus, config.clone())?;
    for p in &inputs.beacon_logs {
        m.add_path(LogKind::Beacons, p)?;
    }
    Ok(m.finish(|_| Ok(()))?.beacons)
}

/// [`localize_logs_with`] with every reading kept, collecting the rows into a
/// [`Localization`].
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
/// assert!(run.summary.report.is_clean());
/// assert_eq!(run.localization.instants(), run.summary.snapshots);
/// assert!(run.localization.points.iter().all(|p| p.estimate.method == MethodId::Cv2xLocaTuned));
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok(()) }
/// ```
///
/// # Errors
/// As [`localize_logs_with`].
pub fn localize_logs(
    inputs: &Inputs,
    match_config: MatchConfig,
    localizer: &Localizer,
    nominal: &NominalPathLoss,
    method_inputs: MethodInputs,
) -> Result<LogRun> {
    let mut localization = Localization::default();
    let summary = localize_logs_with(
        inputs,
        match_config,
        localizer,
        nominal,
        method_inputs,
        ReadingSelection::default(),
        |row| {
            match row {
                TrackRow::Point(p) => localization.points.push(p),
                TrackRow::Skipped(s) => localization.skipped.push(s),
            }
            Ok(())
        },
    )?;
    Ok(LogRun { summary, localization })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::{Position, Rsu, RsuId};

    #[test]
    fn beacon_pairs_are_the_rssi_at_the_rsu_to_rsu_distance() {
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let rsus = [(0, 0.0, 0.0), (1, 30.0, 40.0), (2, 30.0, 40.0)]
            .map(|(i, x, y)| Rsu { id: RsuId(i), position: Position::new(x, y) });
        let d = Deployment::new(rsus, model).unwrap();
        let beacon = |receiver: u32, sender: u32, rssi_dbm: f64| Beacon {
            receiver: RsuId(receiver),
            sender: RsuId(sender),
            time_s: 0.0,
            rssi_dbm,
        };
        // 0 ↔ 1 are 50 m apart (3-4-5); 1 ↔ 2 coincide; RSU 9 is unknown.
        let pairs = beacon_pairs(&d, &[beacon(0, 1, -91.0), beacon(1, 2, -20.0), beacon(9, 0, -70.0)]);
        assert_eq!(pairs, [CalibrationPair { rssi_dbm: -91.0, distance_m: 50.0 }]);
    }
}
