//! Localizes a converted set with every selectable method through the facade
//! (`localize_logs` on the converted files), computes the reference predictors on the
//! same snapshots, and scores everything with `cv2x-metrics` against the truth.
//!
//! References (not methods of the project, computed the same way on the same instants):
//!
//! - `strongest RSU`: the position of the receiver with the largest RSS;
//! - `centroid of 3 strongest`: the unweighted mean of the 3 strongest receivers';
//! - `best constant`: the mean of the truth over the test set, at every instant — it
//!   knows the answer's average, so it is an oracle-ish bound of a method that learned
//!   nothing from the RSS;
//! - `grid-search ML`: the least-squares RSS fit (the ML estimate under Gaussian
//!   shadowing) of the fitted per-RSU models, by exhaustive search over a grid covering
//!   the RSUs and the truth, then a finer grid around the best cell.

use std::collections::BTreeMap;
use std::sync::Arc;

use anyhow::{Context, Result};
use cv2x_baselines::{GroundTruth, MethodInputs, RangeCalibration};
use cv2x_loca::matching::{Inputs, MatchConfig};
use cv2x_loca::{Localizer, localize_logs};
use cv2x_metrics::{PairedError, metrics, pair_positions};
use cv2x_rss_model::{Deployment, Family, MethodId, Needs, Position, Snapshot, VehicleId};
use rayon::prelude::*;

use super::convert::Converted;

/// What a row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A method of the project.
    Method,
    /// An oracle method (given the truth): listed apart.
    Oracle,
    /// A reference predictor.
    Reference,
}

impl Kind {
    /// The CSV spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Method => "method",
            Kind::Oracle => "oracle",
            Kind::Reference => "reference",
        }
    }
}

/// One row of a result table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The converted set.
    pub set: String,
    /// Method or reference.
    pub kind: Kind,
    /// Its name.
    pub name: String,
    /// Test instants (truth rows).
    pub instants: usize,
    /// Instants with a position (paired with the truth).
    pub count: usize,
    /// Mean Euclidean error (m).
    pub mean_m: f64,
    /// RMSE (m).
    pub rmse_m: f64,
    /// 90th percentile of the error (m).
    pub p90_m: f64,
    /// Positions flagged implausible by the facade's check (methods only).
    pub implausible: usize,
    /// The strongest-RSU reference's mean error over the instants this row has a
    /// position at (a fair comparison for a method that abstains at some instants).
    pub strongest_same_m: f64,
    /// Why instants have no position: (reason, count, first detail).
    pub skipped: Vec<(String, usize, String)>,
}

impl Row {
    /// Instants without a position.
    pub fn missing(&self) -> usize {
        self.instants - self.count
    }
}

/// The selectable methods, in the one table's order (coarse stages are not selectable),
/// but those that need a road map (CV2X-LOCA-RSS-road): neither dataset comes with one
/// (a flat, and a campus whose walking paths are not published with the measurements).
pub fn methods() -> Vec<MethodId> {
    MethodId::ALL
        .into_iter()
        .filter(|m| m.info().family != Family::CoarseStage && m.info().needs != Needs::Road)
        .collect()
}

/// The instant's key on the millisecond grid the files are written on.
#[allow(clippy::cast_possible_truncation)]
fn key(time_s: f64) -> i64 {
    (time_s * 1000.0).round() as i64
}

/// Errors of the strongest-RSU reference by instant.
pub type ReferenceErrors = BTreeMap<i64, f64>;

/// The row of paired errors.
fn row(
    set: &Converted,
    kind: Kind,
    name: &str,
    pairs: &[PairedError],
    implausible: usize,
    reference: &ReferenceErrors,
) -> Result<Row> {
    let (mean_m, rmse_m, p90_m) = if pairs.is_empty() {
        (f64::NAN, f64::NAN, f64::NAN)
    } else {
        let m = metrics(pairs)?;
        (m.standard.ale_m, m.standard.rmse_m, m.standard.p90_m)
    };
    let same: Vec<f64> = pairs.iter().filter_map(|p| reference.get(&key(p.time_s)).copied()).collect();
    #[allow(clippy::cast_precision_loss)]
    let strongest_same_m = if same.len() == pairs.len() && !same.is_empty() {
        same.iter().sum::<f64>() / same.len() as f64
    } else {
        f64::NAN
    };
    Ok(Row {
        set: set.name.clone(),
        kind,
        name: name.to_owned(),
        instants: set.truth.len(),
        count: pairs.len(),
        mean_m,
        rmse_m,
        p90_m,
        implausible,
        strongest_same_m,
        skipped: Vec::new(),
    })
}

fn inputs(set: &Converted) -> Inputs {
    Inputs { rsus: set.rsus_path(), vehicle_logs: vec![set.log_path()], rsu_logs: vec![], beacon_logs: vec![] }
}

/// Every selectable method on `set`.
///
/// # Errors
/// A method that cannot be built or prepared, unreadable converted files.
pub fn run_methods(set: &Converted, reference: &ReferenceErrors) -> Result<Vec<Row>> {
    let truth = GroundTruth::from_samples(
        set.truth.iter().map(|t| (t.vehicle, t.time_s, t.position)),
        GroundTruth::DEFAULT_TOLERANCE_S,
    )?;
    let truth = Arc::new(truth);
    let calibration = Arc::new(RangeCalibration::new(set.calibration.clone())?);
    methods()
        .into_iter()
        .map(|m| {
            let info = m.info();
            // Only the oracle is given the truth.
            let method_inputs =
                MethodInputs { truth: info.is_oracle().then(|| truth.clone()), calibration: Some(calibration.clone()) };
            let run =
                localize_logs(&inputs(set), MatchConfig::default(), &Localizer::new(m)?, &set.nominal, method_inputs)
                    .with_context(|| format!("{} on {}", info.name, set.name))?;
            let points = &run.localization.points;
            let implausible =
                points.iter().filter(|p| p.estimate.flags.contains(cv2x_rss_model::EstimateFlags::IMPLAUSIBLE)).count();
            let pairing = cv2x_metrics::pair(points, &set.truth);
            let kind = if info.is_oracle() { Kind::Oracle } else { Kind::Method };
            let mut r = row(set, kind, info.name, &pairing.pairs, implausible, reference)?;
            let mut reasons: BTreeMap<&str, (usize, String)> = BTreeMap::new();
            for s in &run.localization.skipped {
                reasons.entry(s.reason.name()).or_insert((0, s.detail.clone())).0 += 1;
            }
            r.skipped = reasons.into_iter().map(|(k, (n, d))| (k.to_owned(), n, d)).collect();
            Ok(r)
        })
        .collect()
}

/// The deployment and matched snapshots of `set` (what the methods see).
///
/// # Errors
/// Unreadable files, an invalid model.
pub fn snapshots(set: &Converted) -> Result<(Deployment, Vec<Snapshot>)> {
    let matched = cv2x_loca::matching::load(&inputs(set), MatchConfig::default())?;
    let nominal = set.nominal.resolve(&matched.rsus)?;
    let deployment = matched.rsus.deployment(nominal)?;
    Ok((deployment, matched.snapshots().cloned().collect()))
}

/// The centroid of the `k` strongest readings' RSUs.
pub fn centroid_of_strongest(d: &Deployment, s: &Snapshot, k: usize) -> Option<Position> {
    let mut r: Vec<_> = s.readings.iter().collect();
    r.sort_by(|a, b| b.rssi_dbm.total_cmp(&a.rssi_dbm).then(a.rsu.cmp(&b.rsu)));
    let pts: Vec<Position> = r.iter().take(k).filter_map(|x| d.rsu(x.rsu).map(|u| u.position)).collect();
    if pts.is_empty() {
        return None;
    }
    #[allow(clippy::cast_precision_loss)]
    let n = pts.len() as f64;
    Some(Position::new(pts.iter().map(|p| p.x).sum::<f64>() / n, pts.iter().map(|p| p.y).sum::<f64>() / n))
}

/// Ranges under this are clamped in the grid search (the model diverges at 0).
pub const GRID_MIN_RANGE_M: f64 = 0.3;
/// Cells per side of the coarse grid.
pub const GRID_CELLS: usize = 200;

/// The grid over which the ML reference searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Lower-left corner (m).
    pub min: Position,
    /// Upper-right corner (m).
    pub max: Position,
}

impl Grid {
    /// The box around `points` with a margin of 5 % of the larger side.
    pub fn around(points: impl IntoIterator<Item = Position>) -> Self {
        let (mut lo, mut hi) =
            (Position::new(f64::INFINITY, f64::INFINITY), Position::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
        for p in points {
            lo = Position::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Position::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        let m = 0.05 * (hi.x - lo.x).max(hi.y - lo.y);
        Grid { min: Position::new(lo.x - m, lo.y - m), max: Position::new(hi.x + m, hi.y + m) }
    }

    /// The step of the coarse grid (m).
    pub fn step(&self) -> f64 {
        #[allow(clippy::cast_precision_loss)]
        let n = GRID_CELLS as f64;
        (self.max.x - self.min.x).max(self.max.y - self.min.y) / n
    }
}

/// The sum of squared RSS residuals of the position `p` for `s`.
fn cost(d: &Deployment, s: &Snapshot, p: Position) -> f64 {
    s.readings
        .iter()
        .filter_map(|r| {
            let u = d.rsu(r.rsu)?;
            let m = d.path_loss(r.rsu);
            let range = (p - u.position).norm().max(GRID_MIN_RANGE_M);
            let predicted = m.p0_dbm() - 10.0 * m.exponent() * (range / m.d0_m()).log10();
            Some((r.rssi_dbm - predicted).powi(2))
        })
        .sum()
}

/// The grid-search ML position of `s`: the best cell of the coarse grid, then the best
/// point of a 21 × 21 grid at a tenth of the step around it. `None` with fewer than 3
/// readings (as the methods, no 2-D fix).
pub fn grid_ml(d: &Deployment, s: &Snapshot, grid: &Grid) -> Option<Position> {
    if s.readings.len() < Snapshot::MIN_READINGS_FOR_FIX {
        return None;
    }
    let step = grid.step();
    let search = |centre: Position, half: usize, h: f64| -> Position {
        let mut best = (f64::INFINITY, centre);
        #[allow(clippy::cast_precision_loss)]
        for i in 0..=2 * half {
            for j in 0..=2 * half {
                let p = Position::new(centre.x + (i as f64 - half as f64) * h, centre.y + (j as f64 - half as f64) * h);
                let c = cost(d, s, p);
                if c < best.0 {
                    best = (c, p);
                }
            }
        }
        best.1
    };
    let half = GRID_CELLS / 2;
    let centre = Position::new((grid.min.x + grid.max.x) / 2.0, (grid.min.y + grid.max.y) / 2.0);
    let coarse = search(centre, half, step);
    Some(search(coarse, 10, step / 10.0))
}

/// The reference predictors on `set`, and the strongest-RSU reference's error by instant.
///
/// # Errors
/// Unreadable converted files.
pub fn run_references(set: &Converted) -> Result<(Vec<Row>, ReferenceErrors)> {
    let (d, snaps) = snapshots(set)?;
    let strongest: Vec<(VehicleId, f64, Position)> =
        snaps.iter().filter_map(|s| centroid_of_strongest(&d, s, 1).map(|p| (s.vehicle, s.time_s, p))).collect();
    let reference: ReferenceErrors =
        pair_positions(strongest, &set.truth).pairs.iter().map(|p| (key(p.time_s), p.distance_m())).collect();
    let scored = |name: &str, f: &(dyn Fn(&Snapshot) -> Option<Position> + Sync)| -> Result<Row> {
        let track: Vec<(VehicleId, f64, Position)> =
            snaps.par_iter().filter_map(|s| f(s).map(|p| (s.vehicle, s.time_s, p))).collect();
        row(set, Kind::Reference, name, &pair_positions(track, &set.truth).pairs, 0, &reference)
    };
    let grid = Grid::around(d.rsus().map(|r| r.position).chain(set.truth.iter().map(|t| t.position)));
    #[allow(clippy::cast_precision_loss)]
    let n = set.truth.len() as f64;
    let mean = Position::new(
        set.truth.iter().map(|t| t.position.x).sum::<f64>() / n,
        set.truth.iter().map(|t| t.position.y).sum::<f64>() / n,
    );
    let constant = pair_positions(set.truth.iter().map(|t| (t.vehicle, t.time_s, mean)), &set.truth);
    let rows = vec![
        scored("strongest RSU", &|s| centroid_of_strongest(&d, s, 1))?,
        scored("centroid of 3 strongest", &|s| centroid_of_strongest(&d, s, 3))?,
        row(set, Kind::Reference, "best constant (mean of the truth)", &constant.pairs, 0, &reference)?,
        scored("grid-search ML", &|s| grid_ml(&d, s, &grid))?,
    ];
    Ok((rows, reference))
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;
    use cv2x_rss_model::{LogDistance, Reading, Rsu, RsuId};

    use super::*;

    fn deployment() -> Deployment {
        let rsus = [(1, 0.0, 0.0), (2, 10.0, 0.0), (3, 0.0, 10.0), (4, 10.0, 10.0)]
            .map(|(i, x, y)| Rsu { id: RsuId::from(i), position: Position::new(x, y) });
        Deployment::new(rsus, LogDistance::new(-40.0, 2.0, 1.0, 2.0).unwrap()).unwrap()
    }

    fn snapshot(d: &Deployment, at: Position) -> Snapshot {
        let readings = d
            .rsus()
            .map(|r| Reading { rsu: r.id, rssi_dbm: -40.0 - 20.0 * (at - r.position).norm().log10() })
            .collect();
        Snapshot { vehicle: VehicleId::simulated(1), time_s: 0.0, readings }
    }

    #[test]
    fn the_centroid_takes_the_k_strongest_rsus() {
        let d = deployment();
        let s = snapshot(&d, Position::new(2.0, 3.0));
        assert_eq!(centroid_of_strongest(&d, &s, 1), Some(Position::new(0.0, 0.0)));
        assert_eq!(centroid_of_strongest(&d, &s, 2), Some(Position::new(0.0, 5.0)));
    }

    #[test]
    fn grid_search_ml_recovers_a_noise_free_position() {
        let d = deployment();
        let at = Position::new(3.3, 6.1);
        let grid = Grid::around(d.rsus().map(|r| r.position));
        let p = grid_ml(&d, &snapshot(&d, at), &grid).unwrap();
        assert_abs_diff_eq!((p - at).norm(), 0.0, epsilon = grid.step() / 10.0);
        let mut two = snapshot(&d, at);
        two.readings.truncate(2);
        assert_eq!(grid_ml(&d, &two, &grid), None);
    }

    #[test]
    fn every_selectable_method_is_listed_once_and_no_coarse_stage() {
        let m = methods();
        assert!(m.contains(&MethodId::Cv2xLocaRss) && m.contains(&MethodId::MlTrue));
        assert!(!m.contains(&MethodId::CfLs) && !m.contains(&MethodId::Cv2xLocaRssRoad));
        let mut sorted = m.clone();
        sorted.dedup();
        assert_eq!(sorted.len(), m.len());
    }
}
