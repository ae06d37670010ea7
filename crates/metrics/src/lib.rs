//! Localization metrics (SPEC §9), in two labelled conventions, and the pairing of a
//! track with the truth. They depend on the shared model types only, so evaluating real
//! data runs no simulator code.
//!
//! With eᵢ = θ̂ᵢ − θᵢ = (exᵢ, eyᵢ) over n paired estimates:
//!
//! | metric | standard convention | the paper's convention (authors' released code) |
//! |---|---|---|
//! | ALE | mean ‖eᵢ‖ | mean ‖eᵢ‖ / 2 (half the Euclidean error) |
//! | RMSE | sqrt(mean ‖eᵢ‖²) | (RMSEₓ + RMSE_y) / 2, RMSEₐ = sqrt(mean eₐ²) |
//! | MAE | per axis MAEₐ = mean \|eₐ\|; combined = mean over all 2n components | (MAEₓ + MAE_y) / 2 — the same number |
//! | MAPE | 100 × mean of \|eₐ\|/\|θₐ\| over all components, in **percent** | (MAPEₓ + MAPE_y) / 2, MAPEₐ = mean \|eₐ\|/\|θₐ\|, a **fraction** |
//!
//! plus, in the standard convention, the 90th percentile of ‖e‖ and the longitudinal
//! (x, along the road) and lateral (y, across it) error statistics.
//!
//! # MAPE and zero truth
//! A truth component equal to zero (|θₐ| < 0.5 mm, i.e. zero at the 1 mm resolution of
//! `truth.csv`) has no relative error; the authors' code would divide by zero. Such
//! components are **left out** of that axis's mean and counted
//! ([`Metrics::mape_excluded`]); if an axis has no usable component the paper's MAPE is
//! `None`, and the standard one is `None` if no component at all is usable. MAPE depends
//! on where the frame's origin is, so it is comparable with the paper's only in the same
//! frame (here: x from the road start, y from the right edge).
//!
//! # Percentiles
//! Nearest rank: the p-quantile of n sorted values is the ⌈p·n⌉-th smallest.

use cv2x_rss_model::{Position, TrackPoint, TruthPoint, Vector, VehicleId};

/// What a metric cannot be computed from.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Two slices that must pair up element by element have different lengths.
    #[error("length mismatch: {estimates} estimates but {truth} truth positions")]
    LengthMismatch {
        /// Number of estimates.
        estimates: usize,
        /// Number of truth positions.
        truth: usize,
    },
    /// A metric was asked of an empty set of errors.
    #[error("no estimate could be paired with the truth: nothing to evaluate")]
    NothingToEvaluate,
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Track and truth rows pair when their timestamps differ by at most this (s).
pub const PAIRING_TOLERANCE_S: f64 = 1e-3;

/// Truth components smaller than this (m) count as zero for MAPE.
pub const MAPE_ZERO_M: f64 = 5e-4;

/// An estimate paired with the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedError {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The truth's instant (s).
    pub time_s: f64,
    /// The true position (m).
    pub truth: Position,
    /// The estimate (m).
    pub estimate: Position,
}

impl PairedError {
    /// The error vector estimate − truth (m).
    pub fn error(&self) -> Vector {
        self.estimate - self.truth
    }

    /// The Euclidean error (m).
    pub fn distance_m(&self) -> f64 {
        self.error().norm()
    }
}

/// The result of pairing a track with the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Pairing {
    /// One pair per matched track row, in track order.
    pub pairs: Vec<PairedError>,
    /// Track rows with no truth row of the same MAC within [`PAIRING_TOLERANCE_S`].
    pub unmatched_track: usize,
    /// Track rows whose truth row was already paired with an earlier track row (ignored).
    pub duplicate_track: usize,
    /// Truth rows that no track row paired with (instants without an estimate).
    pub unmatched_truth: usize,
}

/// Pairs the points of a track with truth rows by MAC and timestamp (nearest within
/// [`PAIRING_TOLERANCE_S`]).
pub fn pair(track: &[TrackPoint], truth: &[TruthPoint]) -> Pairing {
    pair_positions(track.iter().map(|p| (p.vehicle, p.estimate.time_s, p.estimate.position)), truth)
}

/// [`pair`] for plain (vehicle, instant (s), position (m)) rows, e.g. a track file of
/// another tool read by `cv2x_formats::read_positions`.
pub fn pair_positions(track: impl IntoIterator<Item = (VehicleId, f64, Position)>, truth: &[TruthPoint]) -> Pairing {
    let track = track.into_iter();
    let mut sorted: Vec<(VehicleId, f64, usize)> =
        truth.iter().enumerate().map(|(i, t)| (t.vehicle, t.time_s, i)).collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used = vec![false; truth.len()];
    let mut out = Pairing {
        pairs: Vec::with_capacity(track.size_hint().0),
        unmatched_track: 0,
        duplicate_track: 0,
        unmatched_truth: 0,
    };
    // A hair of slack so that 1 ms apart, as printed, still pairs after float parsing.
    let tol = PAIRING_TOLERANCE_S + 1e-9;
    for (vehicle, time_s, position) in track {
        let start = sorted.partition_point(|e| e.0 < vehicle || (e.0 == vehicle && e.1 < time_s - tol));
        let best = sorted[start..]
            .iter()
            .take_while(|e| e.0 == vehicle && e.1 <= time_s + tol)
            .min_by(|a, b| (a.1 - time_s).abs().total_cmp(&(b.1 - time_s).abs()));
        match best {
            None => out.unmatched_track += 1,
            Some(&(_, _, i)) if used[i] => out.duplicate_track += 1,
            Some(&(_, _, i)) => {
                used[i] = true;
                let t = &truth[i];
                out.pairs.push(PairedError {
                    vehicle: t.vehicle,
                    time_s: t.time_s,
                    truth: t.position,
                    estimate: position,
                });
            }
        }
    }
    out.unmatched_truth = used.iter().filter(|u| !**u).count();
    out
}

/// Statistics of one axis's signed error (m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AxisMetrics {
    /// Mean signed error (bias).
    pub bias_m: f64,
    /// Mean absolute error.
    pub mae_m: f64,
    /// Root mean square error.
    pub rmse_m: f64,
    /// 90th percentile of the absolute error.
    pub p90_abs_m: f64,
}

/// The standard-convention metrics.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StandardMetrics {
    /// ALE = mean Euclidean error (m).
    pub ale_m: f64,
    /// RMSE = sqrt(mean squared Euclidean error) (m).
    pub rmse_m: f64,
    /// MAE over all 2n coordinate errors (m).
    pub mae_m: f64,
    /// MAPE over all usable coordinates, in percent.
    pub mape_percent: Option<f64>,
    /// 90th percentile of the Euclidean error (m).
    pub p90_m: f64,
    /// Along-road (x) error statistics.
    pub longitudinal: AxisMetrics,
    /// Across-road (y) error statistics.
    pub lateral: AxisMetrics,
}

/// The paper's Table III convention (the authors' released MATLAB code).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PaperMetrics {
    /// Mean of half the Euclidean error (m).
    pub ale_m: f64,
    /// Mean of the two per-axis RMSEs (m).
    pub rmse_m: f64,
    /// Mean of the two per-axis MAEs (m).
    pub mae_m: f64,
    /// Mean of the two per-axis mean relative errors, a fraction.
    pub mape: Option<f64>,
}

/// Both conventions over one set of paired errors.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// Number of paired estimates.
    pub count: usize,
    /// Standard convention.
    pub standard: StandardMetrics,
    /// The paper's convention.
    pub paper: PaperMetrics,
    /// Coordinates left out of MAPE because the truth is zero: (x, y).
    pub mape_excluded: (usize, usize),
}

/// The empirical distribution of a set of non-negative errors.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorCdf {
    sorted: Vec<f64>,
}

impl ErrorCdf {
    /// The CDF of `values` (NaNs sort last).
    pub fn new(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        ErrorCdf { sorted: values }
    }

    /// The CDF of the Euclidean errors.
    pub fn euclidean(pairs: &[PairedError]) -> Self {
        Self::new(pairs.iter().map(PairedError::distance_m).collect())
    }

    /// The CDF of the absolute longitudinal (x) errors (Fig. 10b, c, e, f).
    pub fn longitudinal(pairs: &[PairedError]) -> Self {
        Self::new(pairs.iter().map(|p| p.error().x.abs()).collect())
    }

    /// The CDF of the absolute lateral (y) errors.
    pub fn lateral(pairs: &[PairedError]) -> Self {
        Self::new(pairs.iter().map(|p| p.error().y.abs()).collect())
    }

    /// The nearest-rank `p`-quantile (`p` in [0, 1]); `None` when empty.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if self.sorted.is_empty() {
            return None;
        }
        let n = self.sorted.len();
        // The small slack keeps e.g. 0.9 × 10 = 9.000000000000002 from rounding up.
        let rank = ((p.clamp(0.0, 1.0) * n as f64) - 1e-9).ceil().max(1.0) as usize;
        Some(self.sorted[rank.min(n) - 1])
    }

    /// The CDF's steps: (value, fraction of values ≤ it), one per sample.
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let n = self.sorted.len() as f64;
        self.sorted.iter().enumerate().map(move |(i, &v)| (v, (i + 1) as f64 / n))
    }

    /// The sorted values.
    pub fn values(&self) -> &[f64] {
        &self.sorted
    }
}

fn axis(values: impl Iterator<Item = f64> + Clone, n: f64) -> AxisMetrics {
    let bias_m = values.clone().sum::<f64>() / n;
    let mae_m = values.clone().map(f64::abs).sum::<f64>() / n;
    let rmse_m = (values.clone().map(|v| v * v).sum::<f64>() / n).sqrt();
    let p90_abs_m = ErrorCdf::new(values.map(f64::abs).collect()).quantile(0.9).unwrap_or(f64::NAN);
    AxisMetrics { bias_m, mae_m, rmse_m, p90_abs_m }
}

/// Both conventions' metrics of paired errors.
///
/// # Errors
/// [`Error::NothingToEvaluate`] for an empty slice.
pub fn metrics(pairs: &[PairedError]) -> Result<Metrics> {
    if pairs.is_empty() {
        return Err(Error::NothingToEvaluate);
    }
    let n = pairs.len() as f64;
    let dist = ErrorCdf::euclidean(pairs);
    let ale_m = dist.values().iter().sum::<f64>() / n;
    let rmse_m = (pairs.iter().map(|p| p.error().norm_squared()).sum::<f64>() / n).sqrt();
    let longitudinal = axis(pairs.iter().map(|p| p.error().x), n);
    let lateral = axis(pairs.iter().map(|p| p.error().y), n);

    // Relative errors per axis, leaving out zero truth components.
    let rel = |e: f64, t: f64| (t.abs() >= MAPE_ZERO_M).then(|| (e / t).abs());
    let (mut sx, mut nx, mut sy, mut ny) = (0.0, 0usize, 0.0, 0usize);
    for p in pairs {
        let e = p.error();
        if let Some(r) = rel(e.x, p.truth.x) {
            sx += r;
            nx += 1;
        }
        if let Some(r) = rel(e.y, p.truth.y) {
            sy += r;
            ny += 1;
        }
    }
    let paper_mape = (nx > 0 && ny > 0).then(|| (sx / nx as f64 + sy / ny as f64) / 2.0);
    let standard_mape = (nx + ny > 0).then(|| 100.0 * (sx + sy) / (nx + ny) as f64);

    Ok(Metrics {
        count: pairs.len(),
        standard: StandardMetrics {
            ale_m,
            rmse_m,
            mae_m: (longitudinal.mae_m + lateral.mae_m) / 2.0,
            mape_percent: standard_mape,
            p90_m: dist.quantile(0.9).unwrap_or(f64::NAN),
            longitudinal,
            lateral,
        },
        paper: PaperMetrics {
            ale_m: ale_m / 2.0,
            rmse_m: (longitudinal.rmse_m + lateral.rmse_m) / 2.0,
            mae_m: (longitudinal.mae_m + lateral.mae_m) / 2.0,
            mape: paper_mape,
        },
        mape_excluded: (pairs.len() - nx, pairs.len() - ny),
    })
}

/// Metrics of estimates against truth positions given element by element (the
/// experiment harness's form: no MACs or times needed).
///
/// # Errors
/// [`Error::LengthMismatch`] or [`Error::NothingToEvaluate`].
pub fn metrics_of_positions(estimates: &[Position], truth: &[Position]) -> Result<Metrics> {
    if estimates.len() != truth.len() {
        return Err(Error::LengthMismatch { estimates: estimates.len(), truth: truth.len() });
    }
    let vehicle = VehicleId::simulated(1);
    let pairs: Vec<PairedError> = estimates
        .iter()
        .zip(truth)
        .enumerate()
        .map(|(i, (&estimate, &truth))| PairedError { vehicle, time_s: i as f64, truth, estimate })
        .collect();
    metrics(&pairs)
}

/// The README's examples, compiled and run as doc tests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// Three estimates with hand-chosen errors:
    /// truth (10, 2) est (13, 6): e = (3, 4), ‖e‖ = 5;
    /// truth (20, 4) est (20, 4): e = 0;
    /// truth (40, 5) est (34, 13): e = (−6, 8), ‖e‖ = 10.
    fn sample() -> Vec<PairedError> {
        let vehicle = VehicleId::simulated(1);
        [((10.0, 2.0), (13.0, 6.0)), ((20.0, 4.0), (20.0, 4.0)), ((40.0, 5.0), (34.0, 13.0))]
            .iter()
            .enumerate()
            .map(|(i, &((tx, ty), (ex, ey)))| PairedError {
                vehicle,
                time_s: i as f64,
                truth: Position::new(tx, ty),
                estimate: Position::new(ex, ey),
            })
            .collect()
    }

    #[test]
    fn standard_metrics_match_hand_computation() {
        let m = metrics(&sample()).unwrap();
        let s = m.standard;
        assert_eq!(m.count, 3);
        assert_abs_diff_eq!(s.ale_m, 5.0, epsilon = 1e-12); // (5 + 0 + 10)/3
        assert_abs_diff_eq!(s.rmse_m, (125.0f64 / 3.0).sqrt(), epsilon = 1e-12); // (25 + 0 + 100)/3
        // x errors 3, 0, −6; y errors 4, 0, 8.
        assert_abs_diff_eq!(s.longitudinal.mae_m, 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(s.lateral.mae_m, 4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(s.mae_m, 3.5, epsilon = 1e-12); // (3+0+6+4+0+8)/6
        assert_abs_diff_eq!(s.longitudinal.bias_m, -1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(s.lateral.bias_m, 4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(s.longitudinal.rmse_m, 15.0f64.sqrt(), epsilon = 1e-12); // (9+36)/3
        assert_abs_diff_eq!(s.lateral.rmse_m, (80.0f64 / 3.0).sqrt(), epsilon = 1e-12); // (16+64)/3
        // Nearest rank: ⌈0.9·3⌉ = 3rd smallest.
        assert_abs_diff_eq!(s.p90_m, 10.0, epsilon = 1e-12);
        assert_abs_diff_eq!(s.longitudinal.p90_abs_m, 6.0, epsilon = 1e-12);
        // Relative errors: x 3/10, 0, 6/40; y 4/2, 0, 8/5 → (0.3+0.15+2+1.6)/6 = 0.675.
        assert_abs_diff_eq!(s.mape_percent.unwrap(), 67.5, epsilon = 1e-10);
    }

    #[test]
    fn paper_metrics_match_hand_computation() {
        let p = metrics(&sample()).unwrap().paper;
        assert_abs_diff_eq!(p.ale_m, 2.5, epsilon = 1e-12);
        assert_abs_diff_eq!(p.rmse_m, (15.0f64.sqrt() + (80.0f64 / 3.0).sqrt()) / 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.mae_m, 3.5, epsilon = 1e-12);
        // MAPE_x = (0.3 + 0 + 0.15)/3 = 0.15, MAPE_y = (2 + 0 + 1.6)/3 = 1.2 → 0.675.
        assert_abs_diff_eq!(p.mape.unwrap(), 0.675, epsilon = 1e-12);
    }

    #[test]
    fn zero_truth_components_are_left_out_of_mape() {
        let mut s = sample();
        s[0].truth.x = 0.0;
        s[0].estimate.x = 3.0;
        let m = metrics(&s).unwrap();
        assert_eq!(m.mape_excluded, (1, 0));
        // MAPE_x = (0 + 0.15)/2 = 0.075, MAPE_y = 1.2 → paper (0.075 + 1.2)/2.
        assert_abs_diff_eq!(m.paper.mape.unwrap(), 0.6375, epsilon = 1e-12);
        // Standard: (0 + 0.15 + 2 + 0 + 1.6)/5 = 0.75.
        assert_abs_diff_eq!(m.standard.mape_percent.unwrap(), 75.0, epsilon = 1e-10);
        for p in &mut s {
            p.truth.x = 0.0;
        }
        let m = metrics(&s).unwrap();
        assert_eq!(m.paper.mape, None);
        assert!(m.standard.mape_percent.is_some());
    }

    #[test]
    fn nearest_rank_quantiles() {
        let cdf = ErrorCdf::new((1..=10).map(f64::from).rev().collect());
        assert_eq!(cdf.quantile(0.9), Some(9.0));
        assert_eq!(cdf.quantile(0.91), Some(10.0));
        assert_eq!(cdf.quantile(0.0), Some(1.0));
        assert_eq!(cdf.quantile(1.0), Some(10.0));
        assert_eq!(cdf.quantile(0.05), Some(1.0));
        assert_eq!(ErrorCdf::new(vec![]).quantile(0.5), None);
        let pts: Vec<(f64, f64)> = ErrorCdf::new(vec![2.0, 1.0]).points().collect();
        assert_eq!(pts, vec![(1.0, 0.5), (2.0, 1.0)]);
    }

    #[test]
    fn pairing_uses_mac_and_a_one_millisecond_tolerance() {
        let (a, b) = (VehicleId::simulated(1), VehicleId::simulated(2));
        let truth: Vec<TruthPoint> = [(a, 0.0), (a, 0.1), (b, 0.1), (a, 0.2)]
            .iter()
            .map(|&(vehicle, t)| TruthPoint { vehicle, time_s: t, position: Position::new(t, 0.0) })
            .collect();
        let pt = |vehicle, t| TrackPoint {
            vehicle,
            estimate: cv2x_rss_model::Estimate::fix(t, Position::new(1.0, 1.0), cv2x_rss_model::MethodId::Lls),
            coarse: None,
            coarse_status: cv2x_rss_model::CoarseStatus::None,
            rsus: Vec::new(),
        };
        let track = [pt(a, 0.1009), pt(b, 0.0995), pt(a, 0.1), pt(a, 0.3), pt(b, 0.2)];
        let p = pair(&track, &truth);
        let plain = pair_positions(track.iter().map(|p| (p.vehicle, p.estimate.time_s, p.estimate.position)), &truth);
        assert_eq!(p, plain);
        assert_eq!(p.pairs.len(), 2);
        assert_eq!((p.pairs[0].vehicle, p.pairs[0].time_s), (a, 0.1));
        assert_eq!((p.pairs[1].vehicle, p.pairs[1].time_s), (b, 0.1));
        assert_eq!(p.duplicate_track, 1); // (a, 0.1) again
        assert_eq!(p.unmatched_track, 2); // (a, 0.3) and (b, 0.2)
        assert_eq!(p.unmatched_truth, 2); // (a, 0.0) and (a, 0.2)
    }

    #[test]
    fn public_types_are_send_and_sync() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<Metrics>();
        send_sync::<Pairing>();
        send_sync::<ErrorCdf>();
        send_sync::<Error>();
    }

    #[test]
    fn position_slices_must_pair_up() {
        let e = metrics_of_positions(&[Position::origin()], &[]);
        assert!(matches!(e, Err(Error::LengthMismatch { estimates: 1, truth: 0 })));
        assert!(matches!(metrics_of_positions(&[], &[]), Err(Error::NothingToEvaluate)));
        let m = metrics_of_positions(&[Position::new(4.0, 3.0)], &[Position::new(1.0, -1.0)]).unwrap();
        assert_abs_diff_eq!(m.standard.ale_m, 5.0, epsilon = 1e-12);
    }
}
