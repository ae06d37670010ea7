//! From log files to tracks in one call: read the RSU table and the logs, match them
//! (stage 1), resolve the nominal path-loss model, prepare the method (stage 3 for the
//! pipelines) and localize every vehicle (stages 2 and 4).

use std::collections::BTreeSet;
use std::sync::Arc;

use cv2x_baselines::{MethodInputs, RangeCalibration};
use cv2x_data_match::{Inputs, LogKind, MatchConfig, Matcher, Report, RsuTable};
use cv2x_rss_model::{
    Beacon, CalibrationPair, Deployment, Localization, LogDistance, MethodId, Needs, Skipped, VehicleId,
};

use cv2x_integrity::Integrity;

use crate::checks::{CheckedRow, HealthMonitor, IntegrityOptions, IntegrityReport};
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

    /// [`NominalPathLoss::resolve`], filling what neither the flags nor the table give
    /// from the data: the nominal γ — and P0 too, if also missing and the beacon
    /// distances spread over at least 0.1 decade — fitted by least squares on the
    /// beacons' (log10 d, RSSI) pairs (Eq. 1 with the sender's P0), so a user need not
    /// guess it. Without beacons the values stay required. Returns the model and what was
    /// fitted.
    ///
    /// # Errors
    /// As [`NominalPathLoss::resolve`]; a fit on fewer than two usable pairs or with too
    /// little distance spread leaves the value missing (so the same error names it).
    pub fn resolve_from_data(&self, table: &RsuTable, beacons: &[Beacon]) -> Result<(LogDistance, Option<NominalFit>)> {
        let lacks_gamma = self.gamma.is_none() && table.entries().any(|e| e.gamma.is_none());
        let lacks_p0 = self.p0_dbm.is_none() && table.entries().any(|e| e.p0_dbm.is_none());
        if !lacks_gamma || beacons.is_empty() {
            return Ok((self.resolve(table)?, None));
        }
        let fit = NominalFit::from_beacons(table, beacons, if lacks_p0 { None } else { self.p0_dbm });
        let filled = match fit {
            Some(f) => NominalPathLoss { gamma: Some(f.gamma), p0_dbm: f.p0_dbm.or(self.p0_dbm), ..*self },
            None => *self,
        };
        Ok((filled.resolve(table)?, fit))
    }
}

/// A nominal path-loss model fitted on the beacons ([`NominalPathLoss::resolve_from_data`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalFit {
    /// The fitted exponent γ.
    pub gamma: f64,
    /// The fitted P0 (dBm), when it was missing too and could be fitted.
    pub p0_dbm: Option<f64>,
    /// The beacon pairs used.
    pub pairs: usize,
}

impl NominalFit {
    /// The least-squares fit of `RSSI = P0 − 10 γ log10(d / 1 m)` (Eq. 1) on the beacons
    /// between RSUs of `table` at a positive distance. With `p0_dbm` given (or every
    /// sender's row giving its own), only γ is fitted; otherwise both, if the log-distances
    /// spread over at least 0.1 decade (standard deviation). `None` if the fit is not
    /// determined or gives γ ≤ 0.
    pub fn from_beacons(table: &RsuTable, beacons: &[Beacon], p0_dbm: Option<f64>) -> Option<NominalFit> {
        // (log10 d, RSSI, the sender's P0 if known)
        let pts: Vec<(f64, f64, Option<f64>)> = beacons
            .iter()
            .filter_map(|b| {
                let (s, r) = (table.get(b.sender)?, table.get(b.receiver)?);
                let d = (s.rsu.position - r.rsu.position).norm();
                (d > LogDistance::D0_M && b.rssi_dbm.is_finite())
                    .then(|| ((d / LogDistance::D0_M).log10(), b.rssi_dbm, s.p0_dbm.or(p0_dbm)))
            })
            .collect();
        let n = pts.len();
        if n < 2 {
            return None;
        }
        let (gamma, p0) = if pts.iter().all(|p| p.2.is_some()) {
            // γ alone: minimise Σ (P0ₛ − RSSI − 10 γ L)², γ = Σ L (P0ₛ − RSSI) / (10 Σ L²).
            let num: f64 = pts.iter().map(|&(l, rssi, p0)| l * (p0.unwrap_or(0.0) - rssi)).sum();
            let den: f64 = pts.iter().map(|&(l, ..)| 10.0 * l * l).sum();
            (num / den, None)
        } else {
            let mean_l = pts.iter().map(|p| p.0).sum::<f64>() / n as f64;
            let mean_r = pts.iter().map(|p| p.1).sum::<f64>() / n as f64;
            let sxx: f64 = pts.iter().map(|p| (p.0 - mean_l).powi(2)).sum();
            if (sxx / n as f64).sqrt() < 0.1 {
                return None;
            }
            let sxy: f64 = pts.iter().map(|p| (p.0 - mean_l) * (p.1 - mean_r)).sum();
            let slope = sxy / sxx; // = −10 γ
            (-slope / 10.0, Some(mean_r - slope * mean_l))
        };
        (gamma.is_finite() && gamma > 0.0).then_some(NominalFit { gamma, p0_dbm: p0, pairs: n })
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
    /// The nominal γ (and P0) fitted on the beacons, when neither the flags nor the RSU
    /// table gave them ([`NominalPathLoss::resolve_from_data`]).
    pub nominal_fit: Option<NominalFit>,
    /// The method as prepared for the deployment (its C-RSU calibration, if any).
    pub prepared: Prepared,
    /// The vehicles with a known start ([`Localizer::with_known_starts`]) that the logs
    /// never named, in id order: their starts were not applied (a typo in an id, a
    /// vehicle that was not heard). Not an error of the run; the caller reports them.
    pub unused_known_starts: Vec<VehicleId>,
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
    let run = LogRunSettings { inputs, match_config, localizer, nominal, method_inputs, selection };
    run_logs(run, None, |c| sink(c.row))
}

/// What [`localize_logs_checked`] reports besides the rows.
#[derive(Debug, Clone)]
pub struct CheckedLogSummary {
    /// As [`localize_logs_with`]'s.
    pub summary: LogSummary,
    /// The integrity layer's counts and the health of every RSU.
    pub integrity: IntegrityReport,
}

/// [`localize_logs_with`] with the integrity layer (issue 15): every row with a position
/// is checked ([`CheckedRow`]: the residual test at `p_fa`, exclusion of one RSU when
/// N ≥ 4, the protection level of the integrity layer's ML snapshot fix of the row's
/// readings, resolved with the method's deployment), and every RSU's normalised
/// residuals feed two monitors over all vehicles, a CUSUM and the fault-signature test
/// ([`HealthMonitor`], fed in the rows' (vehicle, time) order; O(RSUs) memory). The rows themselves are those of
/// [`localize_logs_with`]: the method's estimates are not changed by the check.
///
/// # Errors
/// As [`localize_logs_with`]; an invalid setting of `integrity`
/// ([`Error::Integrity`]), before any log is read.
#[allow(clippy::too_many_arguments)] // localize_logs_with's seven, and the options.
pub fn localize_logs_checked(
    inputs: &Inputs,
    match_config: MatchConfig,
    localizer: &Localizer,
    nominal: &NominalPathLoss,
    method_inputs: MethodInputs,
    selection: ReadingSelection,
    integrity: &IntegrityOptions,
    sink: impl FnMut(CheckedRow) -> Result<()>,
) -> Result<CheckedLogSummary> {
    integrity.validate()?;
    let checker = Integrity::new(integrity.config)?;
    let mut health = HealthMonitor::new(integrity)?;
    let run = LogRunSettings { inputs, match_config, localizer, nominal, method_inputs, selection };
    let summary = run_logs(run, Some((&checker, &mut health)), sink)?;
    Ok(CheckedLogSummary { summary, integrity: health.report() })
}

/// The arguments common to [`localize_logs_with`] and [`localize_logs_checked`].
struct LogRunSettings<'a> {
    inputs: &'a Inputs,
    match_config: MatchConfig,
    localizer: &'a Localizer,
    nominal: &'a NominalPathLoss,
    method_inputs: MethodInputs,
    selection: ReadingSelection,
}

/// The one run of both; with `integrity`, every row with a position is checked and the
/// checked rows feed the monitor in the order they are emitted.
fn run_logs(
    run: LogRunSettings<'_>,
    integrity: Option<(&Integrity, &mut HealthMonitor)>,
    mut sink: impl FnMut(CheckedRow) -> Result<()>,
) -> Result<LogSummary> {
    let LogRunSettings { inputs, match_config, localizer, nominal, method_inputs, selection } = run;
    let (checker, mut health) = match integrity {
        Some((c, h)) => (Some(c), Some(h)),
        None => (None, None),
    };
    selection.validate()?;
    let from_beacons = calibrates_from_beacons(localizer, &method_inputs, inputs);
    if !from_beacons {
        localizer.check_inputs(&method_inputs)?;
    }
    let rsus = RsuTable::from_path(&inputs.rsus)?;
    let beacons = read_beacons(&rsus, inputs, &match_config)?;
    let nominal = if uses_nominal_model(localizer.method()) {
        *nominal
    } else {
        // GRNN-UKF and CF-LS-UKF learn RSS → distance from calibration pairs: the
        // nominal model enters nothing, so no value is asked for.
        NominalPathLoss { p0_dbm: nominal.p0_dbm.or(Some(0.0)), gamma: nominal.gamma.or(Some(3.0)), ..*nominal }
    };
    let (nominal, nominal_fit) = nominal.resolve_from_data(&rsus, &beacons)?;
    let deployment = rsus.deployment(nominal)?;
    let mut method_inputs = method_inputs;
    let mut calibration_pairs_from_beacons = None;
    if from_beacons {
        let pairs = beacon_pairs(&deployment, &beacons);
        calibration_pairs_from_beacons = Some(pairs.len());
        method_inputs.calibration = Some(Arc::new(RangeCalibration::new(pairs)?));
    }
    let context = MethodContext::new(deployment, Arc::new(beacons), method_inputs);
    let prepared = localizer.prepare(&context)?;
    // The monitor's γ̂ allowance needs the standard errors of the calibration the
    // method's deployment applies (docs/integrity.md §3).
    if let (Some(h), Some(c)) = (health.as_mut(), prepared.calibration()) {
        h.use_calibration(c)?;
    }

    let mut streamer = Streamer::new(&prepared, DEFAULT_BATCH);
    if let Some(i) = checker {
        streamer = streamer.with_integrity(i);
    }
    let (mut snapshots, mut points, mut first_skipped) = (0usize, 0usize, None);
    // Only the vehicles with a known start are remembered (memory stays bounded by
    // the known starts, not by the log's vehicles).
    let mut unseen: BTreeSet<VehicleId> = prepared.known_starts().keys().copied().collect();
    let mut count = |row: CheckedRow| -> Result<()> {
        snapshots += 1;
        if !unseen.is_empty() {
            unseen.remove(&row.row.vehicle());
        }
        match &row.row {
            TrackRow::Point(_) => points += 1,
            TrackRow::Skipped(s) if first_skipped.is_none() => first_skipped = Some(s.clone()),
            TrackRow::Skipped(_) => {}
        }
        if let Some(h) = health.as_mut() {
            h.observe(&row)?;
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
            && let Err(e) = streamer.push_checked(m.snapshot, &mut count)
        {
            failure = Some(e);
        }
        Ok(())
    })?;
    if let Some(e) = failure {
        return Err(e);
    }
    streamer.finish_checked(&mut count)?;
    Ok(LogSummary {
        rsus,
        report: done.report,
        snapshots,
        points,
        first_skipped,
        dropped_readings,
        calibration_pairs_from_beacons,
        nominal_fit,
        prepared,
        unused_known_starts: unseen.into_iter().collect(),
    })
}

/// Whether the method's estimates depend on the nominal path-loss model (all but the
/// methods that learn RSS → distance from calibration pairs).
pub fn uses_nominal_model(method: MethodId) -> bool {
    method.info().needs != Needs::Calibration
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

    fn table(with_p0: bool) -> RsuTable {
        let mut text = String::from(if with_p0 { "rsu,x,y,p0_dbm\n" } else { "rsu,x,y\n" });
        for (i, (x, y)) in [(0.0, 0.0), (30.0, 15.0), (60.0, 0.0), (150.0, 15.0), (400.0, 0.0)].iter().enumerate() {
            text.push_str(&if with_p0 { format!("{i},{x},{y},-40\n") } else { format!("{i},{x},{y}\n") });
        }
        RsuTable::from_reader(text.as_bytes(), "t.csv").unwrap()
    }

    fn noise_free_beacons(t: &RsuTable, gamma: f64) -> Vec<Beacon> {
        let mut out = Vec::new();
        for s in t.entries() {
            for r in t.entries().filter(|r| r.rsu.id != s.rsu.id) {
                let d = (s.rsu.position - r.rsu.position).norm();
                let rssi_dbm = -40.0 - 10.0 * gamma * d.log10();
                out.push(Beacon { receiver: r.rsu.id, sender: s.rsu.id, time_s: 0.0, rssi_dbm });
            }
        }
        out
    }

    #[test]
    fn the_nominal_gamma_and_p0_are_fitted_on_the_beacons_when_not_given() {
        // P0 in the table: γ alone is fitted, exactly on noise-free beacons.
        let t = table(true);
        let b = noise_free_beacons(&t, 3.2);
        let (model, fit) = NominalPathLoss::default().resolve_from_data(&t, &b).unwrap();
        assert!((model.exponent() - 3.2).abs() < 1e-9 && fit.is_some_and(|f| f.p0_dbm.is_none() && f.pairs == 20));
        // Neither: both fitted (the distances spread over about 1.4 decades).
        let bare = table(false);
        let (model, fit) =
            NominalPathLoss::default().resolve_from_data(&bare, &noise_free_beacons(&bare, 2.6)).unwrap();
        assert!((model.exponent() - 2.6).abs() < 1e-9 && (model.p0_dbm() + 40.0).abs() < 1e-9, "{model:?} {fit:?}");
        // A flag wins over the data; without beacons the value stays required.
        let given = NominalPathLoss { gamma: Some(2.0), ..NominalPathLoss::default() };
        assert!((given.resolve_from_data(&t, &b).unwrap().0.exponent() - 2.0).abs() < 1e-12);
        assert!(matches!(
            NominalPathLoss::default().resolve_from_data(&t, &[]),
            Err(Error::MissingNominal { column: "gamma", .. })
        ));
    }

    #[test]
    fn beacon_pairs_are_the_rssi_at_the_rsu_to_rsu_distance() {
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let rsus = [(0, 0.0, 0.0), (1, 30.0, 40.0), (2, 30.0, 40.0)]
            .map(|(i, x, y)| Rsu { id: RsuId::from(i), position: Position::new(x, y) });
        let d = Deployment::new(rsus, model).unwrap();
        let beacon = |receiver: u32, sender: u32, rssi_dbm: f64| Beacon {
            receiver: RsuId::from(receiver),
            sender: RsuId::from(sender),
            time_s: 0.0,
            rssi_dbm,
        };
        // 0 ↔ 1 are 50 m apart (3-4-5); 1 ↔ 2 coincide; RSU 9 is unknown.
        let pairs = beacon_pairs(&d, &[beacon(0, 1, -91.0), beacon(1, 2, -20.0), beacon(9, 0, -70.0)]);
        assert_eq!(pairs, [CalibrationPair { rssi_dbm: -91.0, distance_m: 50.0 }]);
    }
}
