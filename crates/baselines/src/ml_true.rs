//! ML-True: the maximum-likelihood estimator of Eq. 2 started at the true position — an
//! **oracle** benchmark, not a method a vehicle can run.

use cv2x_rss_model::MethodId;

use std::collections::BTreeMap;
use std::sync::Arc;

use cv2x_rss_model::{Epoch, Estimate, EstimateFlags, Position, PositionEstimator, Snapshot, VehicleId};
use nalgebra::{Matrix2, Vector2};

use crate::error::{Error, Result, at_least_one, positive};
use crate::geometry::Frame;

/// The true positions ML-True starts from: per vehicle, a time-ordered list of samples,
/// looked up by the epoch's MAC and instant within a tolerance.
///
/// # Units
/// Times in seconds, positions in metres.
///
/// # Examples
/// ```
/// use cv2x_baselines::GroundTruth;
/// use cv2x_rss_model::{VehicleId, Position};
/// let vehicle = VehicleId::simulated(1);
/// let truth = GroundTruth::from_samples([(vehicle, 0.0, Position::new(1.0, 2.0)), (vehicle, 0.1, Position::new(2.0, 2.0))], 1e-3)?;
/// assert_eq!(truth.position_at(vehicle, 0.1004), Some(Position::new(2.0, 2.0)));
/// assert_eq!(truth.position_at(vehicle, 0.05), None);
/// # Ok::<(), cv2x_baselines::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    tracks: BTreeMap<VehicleId, Vec<(f64, Position)>>,
    tolerance_s: f64,
}

impl GroundTruth {
    /// The default matching tolerance: 1 ms, the one `docs/formats.md` uses to pair track
    /// and truth rows.
    pub const DEFAULT_TOLERANCE_S: f64 = 1e-3;

    /// An empty truth with the given time tolerance (s).
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`tolerance_s`) unless finite and > 0.
    pub fn new(tolerance_s: f64) -> Result<Self> {
        positive("tolerance_s", tolerance_s)?;
        Ok(GroundTruth { tracks: BTreeMap::new(), tolerance_s })
    }

    /// A truth built from `(vehicle, time s, position m)` samples in any order.
    ///
    /// # Errors
    /// As [`GroundTruth::new`] and [`GroundTruth::insert`].
    pub fn from_samples(
        samples: impl IntoIterator<Item = (VehicleId, f64, Position)>,
        tolerance_s: f64,
    ) -> Result<Self> {
        let mut t = Self::new(tolerance_s)?;
        for (vehicle, time_s, p) in samples {
            t.check(time_s, &p)?;
            t.tracks.entry(vehicle).or_default().push((time_s, p));
        }
        for v in t.tracks.values_mut() {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        Ok(t)
    }

    fn check(&self, time_s: f64, p: &Position) -> Result<()> {
        if !time_s.is_finite() {
            return Err(Error::InvalidTruth { reason: "non-finite timestamp" });
        }
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(Error::InvalidTruth { reason: "non-finite position" });
        }
        Ok(())
    }

    /// Adds one sample, keeping the vehicle's list sorted by time.
    ///
    /// # Errors
    /// [`Error::InvalidTruth`] for a non-finite time or coordinate.
    pub fn insert(&mut self, vehicle: VehicleId, time_s: f64, position: Position) -> Result<()> {
        self.check(time_s, &position)?;
        let v = self.tracks.entry(vehicle).or_default();
        let at = v.partition_point(|(t, _)| *t <= time_s);
        v.insert(at, (time_s, position));
        Ok(())
    }

    /// The time tolerance (s).
    pub fn tolerance_s(&self) -> f64 {
        self.tolerance_s
    }

    /// The number of samples over all vehicles.
    pub fn len(&self) -> usize {
        self.tracks.values().map(Vec::len).sum()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The true position of `vehicle` nearest in time to `time_s`, if one lies within the
    /// tolerance.
    pub fn position_at(&self, vehicle: VehicleId, time_s: f64) -> Option<Position> {
        let v = self.tracks.get(&vehicle)?;
        let i = v.partition_point(|(t, _)| *t < time_s);
        let candidates = [i.checked_sub(1), Some(i)];
        candidates
            .into_iter()
            .flatten()
            .filter_map(|j| v.get(j))
            .map(|(t, p)| ((t - time_s).abs(), *p))
            .filter(|(dt, _)| *dt <= self.tolerance_s)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, p)| p)
    }
}

/// Configuration of [`MlTrue`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlTrueConfig {
    /// Stop when an accepted step is shorter than this (m; default 1e-6 m).
    pub tolerance_m: f64,
    /// Cap on Levenberg–Marquardt iterations, accepted or rejected (default 100);
    /// reaching it sets [`EstimateFlags::NOT_CONVERGED`].
    pub max_iterations: usize,
    /// Initial damping λ (default 1e-3), relative to diag(JᵀJ).
    pub initial_damping: f64,
}

impl Default for MlTrueConfig {
    fn default() -> Self {
        MlTrueConfig { tolerance_m: 1e-6, max_iterations: 100, initial_damping: 1e-3 }
    }
}

/// ML-True (Table III "ML-True"): **an oracle**. It minimizes the ML cost of Eq. 2,
///
/// $$\hat\theta = \arg\min_\theta \sum_i \Big(P_i - P_{0,i} + 10\gamma_i\log_{10}\frac{\|\theta-\phi_i\|}{d_0}\Big)^2,$$
///
/// by Levenberg–Marquardt **started at the vehicle's true position**, which it is given
/// at construction ([`GroundTruth`]). The paper uses it as the benchmark "optimal
/// solution" of a static sensor network (§IV-A); a real vehicle does not know its true
/// position, so every estimate carries [`EstimateFlags::ORACLE`].
///
/// Each observation uses its own (P0, γ, d0). The residuals are unweighted, as in Eq. 2
/// (the exact ML when all σᵢ are equal, as in the simulator). The Jacobian of the model
/// mean $h_i(\theta) = P_{0,i} - 10\gamma_i\log_{10}(d_i/d_0)$ is
/// $\partial h_i/\partial\theta = -\frac{10\gamma_i}{\ln 10}\frac{(\theta-\phi_i)^T}{d_i^2}$;
/// each step solves $(J^TJ + \lambda\,\mathrm{diag}\,J^TJ)\delta = J^T r$, accepted if the
/// cost falls (λ ÷ 10) and rejected otherwise (λ × 10). It stops when an accepted step
/// is shorter than [`MlTrueConfig::tolerance_m`], or when λ exceeds 10¹⁶ (no descent
/// direction is left at working precision: a minimum), and flags
/// [`EstimateFlags::NOT_CONVERGED`] at [`MlTrueConfig::max_iterations`].
///
/// Consistent: noise-free readings give the true position (at once: the start is
/// already the minimum). It needs no geometry condition.
///
/// # Units
/// Metres, seconds and dBm.
///
/// # Errors
/// [`Error::Model`] for fewer than 3 readings or a non-finite value;
/// [`Error::MissingTruth`] when the truth has no sample of the epoch's vehicle within its
/// tolerance; [`Error::Numerical`] if an iterate lands on an RSU.
///
/// # Reference
/// The ML estimator of Eq. 2 (Gholami et al., the paper's `[gholami2011positioning]`),
/// started at the truth as in the paper's §IV-A; complexity O((KN)²) (§VI).
///
/// # Examples
/// ```
/// use std::sync::Arc;
/// use cv2x_baselines::{GroundTruth, MlTrue, MlTrueConfig};
/// use cv2x_rss_model::{EstimateFlags, Epoch, LogDistance, VehicleId, Observation, Position, PositionEstimator, RsuId};
///
/// let vehicle = VehicleId::simulated(7);
/// let truth = Position::new(12.0, 3.0);
/// let oracle = MlTrue::new(Arc::new(GroundTruth::from_samples([(vehicle, 5.0, truth)], 1e-3)?), MlTrueConfig::default())?;
/// let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0)?;
/// let observations = [(0.0, 0.0), (60.0, 0.0), (30.0, 16.0)]
///     .iter()
///     .enumerate()
///     .map(|(i, &(x, y))| Observation {
///         rsu: RsuId::from(i as u32),
///         rsu_position: Position::new(x, y),
///         rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &Position::new(x, y))) + 1.0,
///         path_loss: model,
///     })
///     .collect();
/// let fix = oracle.estimate(&Epoch { vehicle, time_s: 5.0, observations })?;
/// assert!(fix.flags.contains(EstimateFlags::ORACLE));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct MlTrue {
    truth: Arc<GroundTruth>,
    config: MlTrueConfig,
}

impl MlTrue {
    /// The Table III name.
    pub const ID: MethodId = MethodId::MlTrue;

    /// An ML-True oracle over `truth`.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming `tolerance_m`, `max_iterations` or
    /// `initial_damping` (must be finite and > 0).
    pub fn new(truth: Arc<GroundTruth>, config: MlTrueConfig) -> Result<Self> {
        positive("tolerance_m", config.tolerance_m)?;
        at_least_one("max_iterations", config.max_iterations)?;
        positive("initial_damping", config.initial_damping)?;
        Ok(MlTrue { truth, config })
    }

    /// The configuration.
    pub fn config(&self) -> &MlTrueConfig {
        &self.config
    }

    /// The ground truth it starts from.
    pub fn truth(&self) -> &GroundTruth {
        &self.truth
    }
}

/// Residuals rᵢ = Pᵢ − hᵢ(θ), the cost Σrᵢ², and the normal-equation terms JᵀJ, Jᵀr.
fn ml_terms(points: &[Vector2<f64>], epoch: &Epoch, theta: &Vector2<f64>) -> Option<(f64, Matrix2<f64>, Vector2<f64>)> {
    let mut cost = 0.0;
    let mut jtj = Matrix2::zeros();
    let mut jtr = Vector2::zeros();
    for (p, o) in points.iter().zip(&epoch.observations) {
        let v = theta - p;
        let d2 = v.norm_squared();
        if d2.is_nan() || d2 <= 1e-18 {
            return None;
        }
        let pl = &o.path_loss;
        let h = pl.p0_dbm() - 5.0 * pl.exponent() * (d2 / (pl.d0_m() * pl.d0_m())).log10();
        let r = o.rssi_dbm - h;
        let j = v * (-10.0 * pl.exponent() / std::f64::consts::LN_10 / d2);
        cost += r * r;
        jtj += j * j.transpose();
        jtr += j * r;
    }
    Some((cost, jtj, jtr))
}

impl PositionEstimator for MlTrue {
    type Error = Error;

    fn method(&self) -> MethodId {
        Self::ID
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate> {
        epoch.require(Snapshot::MIN_READINGS_FOR_FIX)?;
        let start = self
            .truth
            .position_at(epoch.vehicle, epoch.time_s)
            .ok_or(Error::MissingTruth { vehicle: epoch.vehicle, time_s: epoch.time_s })?;
        // Centred, unscaled: the cost has no squares of coordinates, but centring keeps
        // θ − φᵢ exact for UTM-sized coordinates.
        let frame = Frame { origin: Frame::fit(&epoch.rsu_positions().collect::<Vec<_>>()).origin, scale: 1.0 };
        let points: Vec<Vector2<f64>> = epoch.observations.iter().map(|o| frame.to_local(&o.rsu_position)).collect();
        let numerical = Error::Numerical { method: Self::ID, reason: "an iterate landed on an RSU" };
        let mut theta = frame.to_local(&start);
        let (mut cost, mut jtj, mut jtr) = ml_terms(&points, epoch, &theta).ok_or(numerical)?;
        let mut lambda = self.config.initial_damping;
        let mut converged = false;
        for _ in 0..self.config.max_iterations {
            let mut a = jtj;
            a[(0, 0)] *= 1.0 + lambda;
            a[(1, 1)] *= 1.0 + lambda;
            // A rank-deficient JᵀJ (e.g. all RSUs coincident) is made definite by a
            // small absolute damping, so LM still takes gradient steps.
            let floor = lambda * 1e-12 * (1.0 + jtj.trace());
            a[(0, 0)] += floor;
            a[(1, 1)] += floor;
            let Some(step) = a.try_inverse().map(|inv| inv * jtr) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = theta + step;
            match ml_terms(&points, epoch, &candidate) {
                Some((c, jj, jr)) if c < cost && step.iter().all(|s| s.is_finite()) => {
                    theta = candidate;
                    (cost, jtj, jtr) = (c, jj, jr);
                    lambda = (lambda / 10.0).max(1e-12);
                    if step.norm() <= self.config.tolerance_m {
                        converged = true;
                        break;
                    }
                }
                _ => {
                    // No decrease: already at the minimum when the step is negligible
                    // or the damping has grown past any useful size.
                    if step.norm() <= self.config.tolerance_m || lambda > 1e16 {
                        converged = true;
                        break;
                    }
                    lambda *= 10.0;
                }
            }
        }
        let mut e = Estimate::fix(epoch.time_s, frame.to_world(&theta), Self::ID);
        e.flags |= EstimateFlags::ORACLE;
        if !converged {
            e.flags |= EstimateFlags::NOT_CONVERGED;
        }
        Ok(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{noise_free_epoch, noisy_epoch, rng};
    use approx::assert_relative_eq;
    use cv2x_rss_model::LogDistance;

    fn oracle_for(epoch: &Epoch, truth: Position, config: MlTrueConfig) -> MlTrue {
        let t = GroundTruth::from_samples([(epoch.vehicle, epoch.time_s, truth)], 1e-3).unwrap();
        MlTrue::new(Arc::new(t), config).unwrap()
    }

    /// Eq. 2 written out independently of the estimator.
    fn eq2_cost(epoch: &Epoch, theta: Position) -> f64 {
        epoch
            .observations
            .iter()
            .map(|o| {
                let d = nalgebra::distance(&theta, &o.rsu_position);
                let r = -(o.rssi_dbm - o.path_loss.p0_dbm())
                    - 10.0 * o.path_loss.exponent() * (d / o.path_loss.d0_m()).log10();
                r * r
            })
            .sum()
    }

    #[test]
    fn noise_free_readings_return_the_truth_flagged_as_oracle() {
        let truth = Position::new(33.0, 7.0);
        let epoch = noise_free_epoch(&[(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)], truth, 3.0);
        let fix = oracle_for(&epoch, truth, MlTrueConfig::default()).estimate(&epoch).unwrap();
        assert!(nalgebra::distance(&fix.position, &truth) < 1e-9);
        assert!(fix.flags.contains(EstimateFlags::ORACLE));
        assert!(!fix.flags.contains(EstimateFlags::NOT_CONVERGED));
        assert_eq!(fix.method, MethodId::MlTrue);
    }

    #[test]
    fn noisy_fix_is_a_local_minimum_of_eq2() {
        // Checked by finite differences of an independent Eq. 2: no nearby point is better.
        let model = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let truth = Position::new(25.0, 4.0);
        let rsus = [(0.0, -1.0), (60.0, -1.0), (30.0, 15.0), (90.0, 15.0)];
        let mut r = rng(5);
        for _ in 0..10 {
            let epoch = noisy_epoch(&rsus, truth, &model, &mut r);
            let config = MlTrueConfig { tolerance_m: 1e-10, max_iterations: 500, ..MlTrueConfig::default() };
            let fix = oracle_for(&epoch, truth, config).estimate(&epoch).unwrap();
            assert!(!fix.flags.contains(EstimateFlags::NOT_CONVERGED));
            let c0 = eq2_cost(&epoch, fix.position);
            assert!(c0 <= eq2_cost(&epoch, truth) + 1e-12, "LM must not end above its start");
            let h = 1e-3;
            for (dx, dy) in [(h, 0.0), (-h, 0.0), (0.0, h), (0.0, -h), (h, h), (-h, h)] {
                let c = eq2_cost(&epoch, Position::new(fix.position.x + dx, fix.position.y + dy));
                assert!(c >= c0 - 1e-9, "a neighbour is better: {c} < {c0}");
            }
        }
    }

    #[test]
    fn a_missing_truth_sample_is_a_typed_error() {
        let truth = Position::new(33.0, 7.0);
        let epoch = noise_free_epoch(&[(0.0, -1.0), (60.0, -1.0), (30.0, 15.0)], truth, 3.0);
        let t = GroundTruth::from_samples([(epoch.vehicle, epoch.time_s + 0.01, truth)], 1e-3).unwrap();
        let oracle = MlTrue::new(Arc::new(t), MlTrueConfig::default()).unwrap();
        assert!(matches!(oracle.estimate(&epoch), Err(Error::MissingTruth { .. })));
        let other = GroundTruth::from_samples([(VehicleId::simulated(99), epoch.time_s, truth)], 1e-3).unwrap();
        let oracle = MlTrue::new(Arc::new(other), MlTrueConfig::default()).unwrap();
        assert!(matches!(oracle.estimate(&epoch), Err(Error::MissingTruth { .. })));
    }

    #[test]
    fn truth_lookup_picks_the_nearest_sample_within_tolerance() {
        let vehicle = VehicleId::simulated(1);
        let mut t = GroundTruth::new(0.02).unwrap();
        for (i, x) in [(2, 20.0), (0, 0.0), (1, 10.0)] {
            t.insert(vehicle, 0.1 * f64::from(i), Position::new(x, 0.0)).unwrap();
        }
        assert_eq!(t.len(), 3);
        assert_eq!(t.position_at(vehicle, 0.11), Some(Position::new(10.0, 0.0)));
        assert_eq!(t.position_at(vehicle, 0.19), Some(Position::new(20.0, 0.0)));
        assert_eq!(t.position_at(vehicle, 0.15), None);
        assert_eq!(t.position_at(vehicle, -0.01), Some(Position::new(0.0, 0.0)));
        assert!(t.insert(vehicle, f64::NAN, Position::origin()).is_err());
        assert!(GroundTruth::new(0.0).is_err());
    }

    #[test]
    fn coincident_rsus_still_give_a_finite_flagged_or_converged_fix() {
        let truth = Position::new(10.0, 5.0);
        let epoch = noise_free_epoch(&[(0.0, 0.0), (0.0, 0.0), (0.0, 0.0)], truth, 3.0);
        let fix = oracle_for(&epoch, truth, MlTrueConfig::default()).estimate(&epoch).unwrap();
        assert_relative_eq!(
            nalgebra::distance(&fix.position, &Position::origin()),
            truth.coords.norm(),
            epsilon = 1e-6
        );
    }
}
