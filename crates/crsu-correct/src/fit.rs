//! The estimator for one receiving RSU: the anchor consistency test (forged beacons),
//! a robust start, MAD trimming, the final fit (Eq. 20–21 or least squares), and its
//! standard errors.
//!
//! # Model
//! Beacon k of the receiver comes from anchor l(k) at the known distance d (Eq. 17),
//! with regressor $x_k = 10\log_{10}(d/d_0)$ and RSSI $P_k = P_0 - \gamma x_k + m_k$
//! (Eq. 1, with this workspace's sign convention). With P0 known, $y_k = P_0 - P_k =
//! \gamma x_k - m_k$ is a regression through the origin; with P0 unknown, $P_k$ on
//! $x_k$ is an ordinary regression with intercept P0 and slope −γ.

use cv2x_rss_model::RsuId;

use crate::config::{CalibrationConfig, FitMethod, P0Mode};
use crate::stats::{median, weighted_median};

/// The scale factor turning a median absolute deviation into a consistent estimate of a
/// Gaussian standard deviation, 1/Φ⁻¹(3/4).
const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// The asymptotic standard deviation of the median of n iid N(0, s²) values is
/// $\sqrt{\pi/2}\,s/\sqrt n$; this is $\sqrt{\pi/2}$.
const MEDIAN_SD_FACTOR: f64 = 1.253_314_137_315_500_3;

/// An anchor needs this many beacons to be tested (and to contribute to the
/// within-anchor scale): the median and MAD of fewer are too coarse to call a block
/// offset.
pub(crate) const ANCHOR_TEST_MIN_BEACONS: usize = 5;

/// Two anchor regressors closer than this (in dB per unit γ, i.e. 10·log10 units) are
/// the same distance for the "at least two distinct distances" condition.
const DISTINCT_X_TOL: f64 = 1e-9;

/// One usable beacon of a receiving RSU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    /// The anchor (sending RSU).
    pub sender: RsuId,
    /// $x = 10\log_{10}(d/d_0)$, positive (beacons with d ≤ d0 never get here).
    pub x: f64,
    /// The RSSI (dBm), finite.
    pub rssi: f64,
    /// The given P0 (dBm) for this beacon: its sender's.
    pub p0: f64,
}

impl Sample {
    /// $y = P_0 - P$, the regressand of the given-P0 fits.
    fn y(&self) -> f64 {
        self.p0 - self.rssi
    }
}

/// Which model is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// Least squares through the origin, P0 given.
    Origin,
    /// Eq. 20–21: the mean over anchors of the time-averaged ratios, P0 given.
    Paper,
    /// Least squares with intercept: P0 and γ jointly.
    Joint,
}

impl Kind {
    /// The model the configuration asks for first (joint fits may fall back to
    /// [`Kind::Origin`]).
    pub(crate) fn requested(config: &CalibrationConfig) -> Self {
        match (config.method, config.p0) {
            (FitMethod::PaperAverage, _) => Kind::Paper,
            (FitMethod::LeastSquares, P0Mode::Given) => Kind::Origin,
            (FitMethod::LeastSquares, P0Mode::FitJointly) => Kind::Joint,
        }
    }

    /// The number of fitted parameters.
    fn parameters(self) -> usize {
        match self {
            Kind::Origin | Kind::Paper => 1,
            Kind::Joint => 2,
        }
    }
}

/// A fitted line: γ, and P0 when fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Line {
    gamma: f64,
    p0: Option<f64>,
}

impl Line {
    /// The residual of one beacon, in dB.
    fn residual(&self, s: &Sample) -> f64 {
        match self.p0 {
            None => s.y() - self.gamma * s.x,
            Some(a) => s.rssi - (a - self.gamma * s.x),
        }
    }
}

/// What the fit of one RSU produced.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Outcome {
    /// The model actually fitted.
    pub kind: Kind,
    /// γ̂ before clamping.
    pub gamma: f64,
    /// The fitted P0 ([`Kind::Joint`] only).
    pub p0: Option<f64>,
    /// Which samples were kept (not trimmed).
    pub keep: Vec<bool>,
    /// The residual standard deviation $s = \sqrt{\mathrm{RSS}/(K - p)}$ (dB); `None`
    /// without residual degrees of freedom.
    pub residual_sigma: Option<f64>,
    /// The standard error of γ̂ per unit σ: multiply by σ (the residual s, or the
    /// nominal σ when there is none) to get the standard error.
    pub se_per_sigma: f64,
    /// The standard error of the fitted P0 per unit σ ([`Kind::Joint`] only).
    pub p0_se_per_sigma: Option<f64>,
    /// The link-clustered standard error of γ̂ (see the crate docs); `None` with too
    /// few anchors.
    pub link_std_error: Option<f64>,
    /// The anchors rejected by the anchor consistency test (all their beacons have
    /// `keep == false`).
    pub rejected: Vec<RsuId>,
}

/// Whether the kept samples satisfy the joint-fit condition: at least two distinct
/// anchor distances and a beacon-weighted standard deviation of $\log_{10}(d/d_0)$ of
/// at least `min_log_spread` decades.
pub(crate) fn spread_ok(samples: &[Sample], keep: &[bool], min_log_spread: f64) -> bool {
    let xs: Vec<f64> = kept(samples, keep).map(|s| s.x).collect();
    let (Some(lo), Some(hi)) = (xs.iter().copied().min_by(f64::total_cmp), xs.iter().copied().max_by(f64::total_cmp))
    else {
        return false;
    };
    if hi - lo <= DISTINCT_X_TOL {
        return false;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    // x is in units of 10·log10, the spread condition in decades of log10.
    let sd_decades = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt() / 10.0;
    sd_decades >= min_log_spread
}

fn kept<'a>(samples: &'a [Sample], keep: &'a [bool]) -> impl Iterator<Item = &'a Sample> + 'a {
    samples.iter().zip(keep).filter(|(_, k)| **k).map(|(s, _)| s)
}

/// Groups the kept samples by anchor (samples are sorted by sender, so each anchor's
/// beacons are contiguous): `(x, kept samples of that anchor)`.
fn by_anchor<'a>(samples: &'a [Sample], keep: &'a [bool]) -> Vec<Vec<&'a Sample>> {
    let mut groups: Vec<Vec<&Sample>> = Vec::new();
    for s in kept(samples, keep) {
        match groups.last_mut() {
            Some(g) if g[0].sender == s.sender => g.push(s),
            _ => groups.push(vec![s]),
        }
    }
    groups
}

/// The fit of `kind` on the kept samples; `None` when it is not determined (nothing
/// kept, or a joint fit whose kept distances fail the spread condition).
fn fit_on(kind: Kind, samples: &[Sample], keep: &[bool], min_log_spread: f64) -> Option<Line> {
    match kind {
        Kind::Origin => {
            let (sxy, sxx) = kept(samples, keep).fold((0.0, 0.0), |(a, b), s| (a + s.x * s.y(), b + s.x * s.x));
            (sxx > 0.0).then(|| Line { gamma: sxy / sxx, p0: None })
        }
        Kind::Paper => {
            // Eq. 20 on each anchor's time-averaged y, then Eq. 21's plain mean.
            let groups = by_anchor(samples, keep);
            if groups.is_empty() {
                return None;
            }
            let ratios = groups.iter().map(|g| g.iter().map(|s| s.y()).sum::<f64>() / g.len() as f64 / g[0].x);
            Some(Line { gamma: ratios.sum::<f64>() / groups.len() as f64, p0: None })
        }
        Kind::Joint => {
            if !spread_ok(samples, keep, min_log_spread) {
                return None;
            }
            let n = kept(samples, keep).count() as f64;
            let xbar = kept(samples, keep).map(|s| s.x).sum::<f64>() / n;
            let pbar = kept(samples, keep).map(|s| s.rssi).sum::<f64>() / n;
            let (sxp, sxx) = kept(samples, keep)
                .fold((0.0, 0.0), |(a, b), s| (a + (s.x - xbar) * (s.rssi - pbar), b + (s.x - xbar).powi(2)));
            let slope = sxp / sxx;
            Some(Line { gamma: -slope, p0: Some(pbar - slope * xbar) })
        }
    }
}

/// A start that gross outliers cannot drag: for a given P0 the least-absolute-deviation
/// line through the origin (the weighted median of the ratios $y_k/x_k$, weights
/// $x_k$); for a joint fit the Theil–Sen line through the anchors' median RSSI.
fn robust_start(kind: Kind, samples: &[Sample]) -> Option<Line> {
    match kind {
        Kind::Origin | Kind::Paper => {
            let pairs: Vec<(f64, f64)> = samples.iter().map(|s| (s.y() / s.x, s.x)).collect();
            weighted_median(&pairs).map(|gamma| Line { gamma, p0: None })
        }
        Kind::Joint => {
            let all = vec![true; samples.len()];
            let points: Vec<(f64, f64)> = by_anchor(samples, &all)
                .iter()
                .filter_map(|g| median(&g.iter().map(|s| s.rssi).collect::<Vec<_>>()).map(|m| (g[0].x, m)))
                .collect();
            let mut slopes = Vec::new();
            for (i, a) in points.iter().enumerate() {
                for b in &points[i + 1..] {
                    if (b.0 - a.0).abs() > DISTINCT_X_TOL {
                        slopes.push((b.1 - a.1) / (b.0 - a.0));
                    }
                }
            }
            let slope = median(&slopes)?;
            let p0 = median(&points.iter().map(|(x, m)| m - slope * x).collect::<Vec<_>>())?;
            Some(Line { gamma: -slope, p0: Some(p0) })
        }
    }
}

/// The trimming mask of a line: residuals within `k` robust standard deviations of the
/// median residual.
fn trim_mask(line: &Line, samples: &[Sample], k: f64, floor_db: f64) -> Vec<bool> {
    let r: Vec<f64> = samples.iter().map(|s| line.residual(s)).collect();
    let Some(med) = median(&r) else {
        return Vec::new();
    };
    let mad = median(&r.iter().map(|ri| (ri - med).abs()).collect::<Vec<_>>()).unwrap_or(0.0);
    let scale = (MAD_TO_SIGMA * mad).max(floor_db);
    r.iter().map(|ri| (ri - med).abs() <= k * scale).collect()
}

/// Fits one RSU's samples (sorted by sender, then RSSI) with `kind`: the anchor
/// consistency test first (when enabled), then [`fit_beacons`] on the anchors it keeps.
/// `None` when the model is not determined (no samples; a joint fit whose distances do
/// not vary enough, before or after trimming).
pub(crate) fn fit(kind: Kind, samples: &[Sample], config: &CalibrationConfig) -> Option<Outcome> {
    let rejected = match config.anchor_k {
        Some(k) if samples.len() >= config.trim_min_beacons => {
            reject_anchors(kind, samples, k, config.trim_floor_db, config.anchor_floor_db)
        }
        _ => Vec::new(),
    };
    if rejected.is_empty() {
        // Nothing rejected: exactly the beacon-level fit of all samples, so answers on
        // data without a block outlier are bit-identical to the fit without the test.
        return fit_beacons(kind, samples, config);
    }
    let sub: Vec<Sample> = samples.iter().filter(|s| !rejected.contains(&s.sender)).copied().collect();
    let mut o = fit_beacons(kind, &sub, config)?;
    // Map the mask of the kept anchors' samples back onto all samples (the order is
    // preserved by the filter).
    let mut sub_keep = o.keep.iter();
    o.keep =
        samples.iter().map(|s| !rejected.contains(&s.sender) && sub_keep.next().copied().unwrap_or(false)).collect();
    o.rejected = rejected;
    Some(o)
}

/// The anchor consistency test: the anchors whose beacons are off **as a block** from
/// the line the other anchors agree on (forged beacons sent as one RSU, a wrong anchor
/// position or power). Empty when the test does not apply: fewer than 3 tested anchors
/// (4 for a joint fit, whose Theil–Sen start breaks down at 29 %), or a rejection that
/// would leave no majority of the anchors (then the data disagree with the model
/// everywhere, and rejecting half of it would be a guess).
///
/// Why a block test: a beacon-level trim cannot reject a whole forged anchor, because
/// forged beacons of one sender are a quarter of a 4-anchor receiver's beacons and pull
/// both its start line and its MAD scale. At the anchor level the same forgery is one
/// outlier among 4 points, against a within-anchor scale it does not inflate.
fn reject_anchors(kind: Kind, samples: &[Sample], k: f64, floor_db: f64, tau_db: f64) -> Vec<RsuId> {
    let all = vec![true; samples.len()];
    let groups: Vec<Vec<&Sample>> =
        by_anchor(samples, &all).into_iter().filter(|g| g.len() >= ANCHOR_TEST_MIN_BEACONS).collect();
    let needed = if kind == Kind::Joint { 4 } else { 3 };
    if groups.len() < needed {
        return Vec::new();
    }
    // The anchor-level start: the median of the anchors' ratios (each anchor's median y
    // over its x), one vote per anchor, or Theil–Sen over their median RSSI. Not the
    // x-weighted median (LAD through the origin): its breakdown counts weight, so one
    // far anchor holding more than half of Σx — a forged one among two close anchors —
    // would set the start on its own line and hide itself.
    let start = match kind {
        Kind::Origin | Kind::Paper => {
            let ratios: Vec<f64> = groups
                .iter()
                .filter_map(|g| median(&g.iter().map(|s| s.y()).collect::<Vec<_>>()).map(|m| m / g[0].x))
                .collect();
            median(&ratios).map(|gamma| Line { gamma, p0: None })
        }
        Kind::Joint => {
            let tested: Vec<Sample> = groups.iter().flatten().map(|s| **s).collect();
            robust_start(Kind::Joint, &tested)
        }
    };
    let Some(start) = start else {
        return Vec::new();
    };
    // Offsets, and the within-anchor scale: deviations from each anchor's own median,
    // which a block offset does not inflate.
    let mut deviations = Vec::new();
    let mut offsets = Vec::with_capacity(groups.len());
    for g in &groups {
        let r: Vec<f64> = g.iter().map(|s| start.residual(s)).collect();
        let Some(m) = median(&r) else { continue };
        deviations.extend(r.iter().map(|ri| (ri - m).abs()));
        offsets.push((g[0].sender, m, g.len()));
    }
    let s = (MAD_TO_SIGMA * median(&deviations).unwrap_or(0.0)).max(floor_db);
    let rejected: Vec<RsuId> = offsets
        .iter()
        .filter(|(_, o, n)| o.abs() > k * ((MEDIAN_SD_FACTOR * s).powi(2) / *n as f64 + tau_db * tau_db).sqrt())
        .map(|(id, _, _)| *id)
        .collect();
    if 2 * rejected.len() >= groups.len() { Vec::new() } else { rejected }
}

/// The beacon-level fit of one RSU's samples: MAD trimming from a robust start (when
/// enabled and there are enough beacons), then the final fit of `kind`.
fn fit_beacons(kind: Kind, samples: &[Sample], config: &CalibrationConfig) -> Option<Outcome> {
    if samples.is_empty() {
        return None;
    }
    let spread = config.min_log_spread;
    let trim_k = config.trim_k.filter(|_| samples.len() >= config.trim_min_beacons);
    let (line, keep) = match trim_k {
        None => {
            let keep = vec![true; samples.len()];
            (fit_on(kind, samples, &keep, spread)?, keep)
        }
        Some(k) => {
            if kind == Kind::Joint && !spread_ok(samples, &vec![true; samples.len()], spread) {
                return None;
            }
            // One reweighting step (hard 0/1 weights) from a robust start, as in the
            // reweighted least squares of Rousseeuw & Leroy (1987, §1.3): unlike
            // iterating "fit, trim, refit" it cannot cycle between two kept sets, and
            // the robust start keeps outliers from masking each other.
            let start = robust_start(kind, samples)?;
            let keep = trim_mask(&start, samples, k, config.trim_floor_db);
            (fit_on(kind, samples, &keep, spread)?, keep)
        }
    };
    Some(finish(kind, line, samples, keep))
}

/// Residual standard deviation and standard errors of the final fit.
fn finish(kind: Kind, line: Line, samples: &[Sample], keep: Vec<bool>) -> Outcome {
    let k = kept(samples, &keep).count();
    let rss: f64 = kept(samples, &keep).map(|s| line.residual(s).powi(2)).sum();
    let dof = k.saturating_sub(kind.parameters());
    let residual_sigma = (dof > 0).then(|| (rss / dof as f64).sqrt());
    let groups = by_anchor(samples, &keep);
    let g = groups.len();
    let (se_per_sigma, p0_se_per_sigma, link_std_error) = match kind {
        Kind::Origin => {
            // Var γ̂ = σ² / Σx². The link-clustered (CR1) variance sums the score
            // Σ_{k∈l} x_k r_k per anchor, so shadowing shared by a link's beacons
            // (static RSUs, Remark 5) is not mistaken for independent information.
            let sxx: f64 = kept(samples, &keep).map(|s| s.x * s.x).sum();
            let link = (g >= 2).then(|| {
                let meat: f64 =
                    groups.iter().map(|gr| gr.iter().map(|s| s.x * line.residual(s)).sum::<f64>().powi(2)).sum();
                (g as f64 / (g as f64 - 1.0) * meat).sqrt() / sxx
            });
            (1.0 / sxx.sqrt(), None, link)
        }
        Kind::Paper => {
            // γ̂ = (1/L) Σ_l ȳ_l / x_l: Var = σ²/L² Σ_l 1/(n_l x_l²). Between anchors,
            // the L ratios are L estimates of one γ, so their spread gives the
            // link-level standard error of a plain mean.
            let lf = g as f64;
            let per_sigma =
                groups.iter().map(|gr| 1.0 / (gr.len() as f64 * gr[0].x * gr[0].x)).sum::<f64>().sqrt() / lf;
            let link = (g >= 2).then(|| {
                let ratios: Vec<f64> =
                    groups.iter().map(|gr| gr.iter().map(|s| s.y()).sum::<f64>() / gr.len() as f64 / gr[0].x).collect();
                let mean = ratios.iter().sum::<f64>() / lf;
                (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (lf - 1.0) / lf).sqrt()
            });
            (per_sigma, None, link)
        }
        Kind::Joint => {
            let n = k as f64;
            let xbar = kept(samples, &keep).map(|s| s.x).sum::<f64>() / n;
            let sxx: f64 = kept(samples, &keep).map(|s| (s.x - xbar).powi(2)).sum();
            // CR1 sandwich for the design z = (1, x): (ZᵀZ)⁻¹ (Σ_l u_l u_lᵀ) (ZᵀZ)⁻¹ with
            // u_l = Σ_{k∈l} r_k z_k, scaled by G/(G−1)·(K−1)/(K−2).
            let link = (g >= 3).then(|| {
                let sx: f64 = kept(samples, &keep).map(|s| s.x).sum();
                let sx2: f64 = kept(samples, &keep).map(|s| s.x * s.x).sum();
                let ztz = nalgebra::Matrix2::new(n, sx, sx, sx2);
                let mut meat = nalgebra::Matrix2::zeros();
                for gr in &groups {
                    let u = gr.iter().fold(nalgebra::Vector2::zeros(), |acc, s| {
                        acc + nalgebra::Vector2::new(1.0, s.x) * line.residual(s)
                    });
                    meat += u * u.transpose();
                }
                let c = g as f64 / (g as f64 - 1.0) * (n - 1.0) / (n - 2.0);
                ztz.try_inverse().map(|bread| (c * (bread * meat * bread)[(1, 1)]).max(0.0).sqrt())
            });
            (1.0 / sxx.sqrt(), Some((1.0 / n + xbar * xbar / sxx).sqrt()), link.flatten())
        }
    };
    Outcome {
        kind,
        gamma: line.gamma,
        p0: line.p0,
        keep,
        residual_sigma,
        se_per_sigma,
        p0_se_per_sigma,
        link_std_error,
        rejected: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sample(sender: u32, d: f64, rssi: f64) -> Sample {
        Sample { sender: RsuId::from(sender), x: 10.0 * d.log10(), rssi, p0: -40.0 }
    }

    /// Samples sorted by (sender, rssi), as the caller guarantees.
    fn sorted(mut v: Vec<Sample>) -> Vec<Sample> {
        v.sort_by(|a, b| a.sender.cmp(&b.sender).then(a.rssi.total_cmp(&b.rssi)));
        v
    }

    #[test]
    fn least_squares_through_the_origin_matches_the_normal_equation_by_hand() {
        // y = (P0 − P): 30 at x = 10 (d = 10 m), 62 at x = 20 (d = 100 m).
        // γ̂ = (10·30 + 20·62)/(10² + 20²) = 1540/500 = 3.08.
        let s = sorted(vec![sample(1, 10.0, -70.0), sample(2, 100.0, -102.0)]);
        let config = CalibrationConfig { trim_k: None, ..CalibrationConfig::default() };
        let o = fit(Kind::Origin, &s, &config).unwrap();
        assert_relative_eq!(o.gamma, 3.08, epsilon = 1e-12);
        // Residuals 30 − 30.8 = −0.8 and 62 − 61.6 = 0.4 → s² = 0.8/1, se = s/√500.
        assert_relative_eq!(o.residual_sigma.unwrap(), 0.8f64.sqrt(), epsilon = 1e-12);
        assert_relative_eq!(o.se_per_sigma, 1.0 / 500f64.sqrt(), epsilon = 1e-12);
    }

    #[test]
    fn the_paper_average_is_the_plain_mean_of_the_per_anchor_ratios() {
        // Anchor 1: ratios 30/10 = 3.0 and 32/10 → mean y 31 → 3.1; anchor 2: 62/20 = 3.1.
        // Eq. 21: (3.1 + 3.1)/2 = 3.1, though anchor 1 has two beacons.
        let s = sorted(vec![sample(1, 10.0, -70.0), sample(1, 10.0, -72.0), sample(2, 100.0, -102.0)]);
        let config = CalibrationConfig { trim_k: None, ..CalibrationConfig::default() };
        let o = fit(Kind::Paper, &s, &config).unwrap();
        assert_relative_eq!(o.gamma, 3.1, epsilon = 1e-12);
        // Var per σ²: (1/(2·100) + 1/(1·400))/4 = 0.0075/4.
        assert_relative_eq!(o.se_per_sigma, (0.0075f64 / 4.0).sqrt(), epsilon = 1e-12);
    }

    #[test]
    fn the_joint_fit_passes_through_two_exact_points() {
        // P0 = −35, γ = 2.5: P(10 m) = −60, P(100 m) = −85.
        let s = sorted(vec![sample(1, 10.0, -60.0), sample(2, 100.0, -85.0)]);
        let o = fit(Kind::Joint, &s, &CalibrationConfig::default()).unwrap();
        assert_relative_eq!(o.gamma, 2.5, epsilon = 1e-12);
        assert_relative_eq!(o.p0.unwrap(), -35.0, epsilon = 1e-12);
        assert_eq!(o.residual_sigma, None, "two points, two parameters: no residual dof");
    }

    #[test]
    fn the_joint_fit_needs_distinct_distances() {
        let s = sorted(vec![sample(1, 60.0, -90.0), sample(2, 60.0, -91.0), sample(3, 60.0, -89.0)]);
        assert_eq!(fit(Kind::Joint, &s, &CalibrationConfig::default()), None);
        let no_trim = CalibrationConfig { trim_k: None, min_log_spread: 0.0, ..CalibrationConfig::default() };
        assert_eq!(fit(Kind::Joint, &s, &no_trim), None);
    }

    #[test]
    fn a_gross_outlier_is_trimmed_and_does_not_move_the_fit() {
        // Exact γ = 3 beacons at 10 and 100 m, plus one +40 dB garbage reading.
        let mut v: Vec<Sample> =
            (0..10).map(|i| sample(1 + i % 2, if i % 2 == 0 { 10.0 } else { 100.0 }, 0.0)).collect();
        for s in &mut v {
            s.rssi = -40.0 - 3.0 * s.x;
        }
        v.push(sample(1, 10.0, -30.0));
        let v = sorted(v);
        let o = fit(Kind::Origin, &v, &CalibrationConfig::default()).unwrap();
        assert_eq!(o.keep.iter().filter(|k| !**k).count(), 1);
        assert_relative_eq!(o.gamma, 3.0, epsilon = 1e-12);
    }

    #[test]
    fn the_spread_condition_is_in_decades_of_distance() {
        // Two anchors at 10 and 100 m, equal beacon counts: sd of log10 d = 0.5 decades.
        let s = sorted(vec![sample(1, 10.0, -60.0), sample(2, 100.0, -85.0)]);
        let all = [true, true];
        assert!(spread_ok(&s, &all, 0.5 - 1e-12));
        assert!(!spread_ok(&s, &all, 0.5 + 1e-12));
    }

    /// Beacons of anchors at `distances` (m) with γ, P0 = −40 dBm, iid N(0, σ²)
    /// shadowing from a seeded ChaCha8 stream, `n` per anchor; anchor `forged` (an
    /// index) has every RSSI shifted by `shift_db`.
    fn world(
        distances: &[f64],
        gamma: f64,
        sigma: f64,
        n: usize,
        forged: Option<(usize, f64)>,
        seed: u64,
    ) -> Vec<Sample> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma).unwrap();
        let mut v = Vec::new();
        for (l, &d) in distances.iter().enumerate() {
            let shift = forged.filter(|f| f.0 == l).map_or(0.0, |f| f.1);
            for _ in 0..n {
                let e = if sigma > 0.0 { noise.sample(&mut rng) } else { 0.0 };
                v.push(sample(l as u32 + 1, d, -40.0 - 10.0 * gamma * d.log10() + e + shift));
            }
        }
        sorted(v)
    }

    #[test]
    fn a_fully_forged_anchor_is_rejected_where_beacon_trimming_alone_is_pulled() {
        // The neighbours of an RSU in the paper's road layout, γ = 2.7, σ = 2 dB, 60
        // beacons per anchor; every beacon of the 60 m anchor is forged +10 dB.
        let d = [16.0, 60.0, 62.0, 120.0];
        let samples = world(&d, 2.7, 2.0, 60, Some((1, 10.0)), 7);
        let with_test = fit(Kind::Origin, &samples, &CalibrationConfig::default()).unwrap();
        assert_eq!(with_test.rejected, vec![RsuId::from(2)]);
        assert!(samples.iter().zip(&with_test.keep).all(|(s, k)| s.sender != RsuId::from(2) || !k));
        // The standard error of the 3 clean anchors' fit: σ/(10·√(n Σ log10² d)) ≈ 0.009.
        let se = 2.0 / (10.0 * (60.0 * [16.0_f64, 62.0, 120.0].iter().map(|x| x.log10().powi(2)).sum::<f64>()).sqrt());
        assert!((with_test.gamma - 2.7).abs() < 4.0 * se, "γ̂ = {} (se {se})", with_test.gamma);
        // The same data through the beacon-level trimming alone (today's fit before the
        // test existed): the forged block pulls it far outside that tolerance. This is
        // the check that the assertion above can fail.
        let without = CalibrationConfig { anchor_k: None, ..CalibrationConfig::default() };
        let old = fit(Kind::Origin, &samples, &without).unwrap();
        assert!((old.gamma - 2.7).abs() > 8.0 * se, "γ̂ without the anchor test = {}", old.gamma);
        assert!(old.rejected.is_empty());
    }

    #[test]
    fn clean_data_give_bit_identical_answers_with_and_without_the_anchor_test() {
        let d = [16.0, 60.0, 62.0, 120.0];
        let without = CalibrationConfig { anchor_k: None, ..CalibrationConfig::default() };
        for seed in 0..20 {
            let samples = world(&d, 3.1, 2.0, 30, None, seed);
            let a = fit(Kind::Origin, &samples, &CalibrationConfig::default()).unwrap();
            let b = fit(Kind::Origin, &samples, &without).unwrap();
            assert!(a.rejected.is_empty(), "seed {seed}: {:?}", a.rejected);
            assert_eq!(a.gamma.to_bits(), b.gamma.to_bits());
        }
    }

    #[test]
    fn two_anchors_cannot_outvote_each_other_and_half_is_never_rejected() {
        // With 2 anchors nobody can tell which one is forged: no rejection.
        let samples = world(&[20.0, 80.0], 2.7, 0.0, 10, Some((0, 15.0)), 1);
        assert!(fit(Kind::Origin, &samples, &CalibrationConfig::default()).unwrap().rejected.is_empty());
        // 4 anchors, 2 of them off in opposite directions: the start sits between them,
        // and rejecting half the anchors is refused.
        let mut samples = world(&[20.0, 40.0, 80.0, 160.0], 2.7, 0.0, 10, Some((0, 15.0)), 1);
        for s in samples.iter_mut().filter(|s| s.sender == RsuId::from(4)) {
            s.rssi -= 15.0;
        }
        let o = fit(Kind::Origin, &samples, &CalibrationConfig::default()).unwrap();
        assert!(o.rejected.len() < 2, "{:?}", o.rejected);
    }

    #[test]
    fn the_joint_fit_rejects_a_forged_anchor_among_five() {
        let d = [16.0, 40.0, 60.0, 120.0, 200.0];
        let samples = world(&d, 2.7, 0.0, 10, Some((2, -12.0)), 1);
        let o = fit(Kind::Joint, &samples, &CalibrationConfig::default()).unwrap();
        assert_eq!(o.rejected, vec![RsuId::from(3)]);
        assert_relative_eq!(o.gamma, 2.7, epsilon = 1e-9);
        assert_relative_eq!(o.p0.unwrap(), -40.0, epsilon = 1e-9);
    }

    #[test]
    fn a_forged_far_anchor_cannot_hide_behind_its_lever() {
        // Two close anchors (6 and 7 m) and a far one (90 m) forged by −8 dB, γ = 1.6
        // (proptest's shrunk case): the far anchor holds more than half of Σx
        // (10·log10 90 = 19.5 of 35.8), so an x-weighted median start would sit on its
        // line and leave it an offset of 0; the one-vote median start rejects it.
        let samples = world(&[6.0, 7.0, 90.0], 1.6, 0.0, 5, Some((2, -8.0)), 0);
        let o = fit(Kind::Origin, &samples, &CalibrationConfig::default()).unwrap();
        assert_eq!(o.rejected, vec![RsuId::from(3)]);
        assert_relative_eq!(o.gamma, 1.6, epsilon = 1e-9);
    }

    proptest::proptest! {
        /// Noise-free beacons, 3–6 anchors, one forged by |shift| ≥ 8 dB (above the
        /// largest threshold 3.5·√(1.2533²/5 + 2²) = 7.3 dB with the 1 dB floor): the
        /// forged anchor and only it is rejected, and γ̂ is exact.
        #[test]
        fn one_forged_anchor_out_of_three_or_more_is_rejected_exactly(
            distances in proptest::collection::btree_set(6u32..300, 3..=6),
            gamma in 1.6f64..5.0,
            forged in 0usize..6,
            shift in 8.0f64..30.0,
            sign in proptest::bool::ANY,
            n in 5usize..20,
        ) {
            let d: Vec<f64> = distances.into_iter().map(f64::from).collect();
            let forged = forged % d.len();
            let shift = if sign { shift } else { -shift };
            let samples = world(&d, gamma, 0.0, n, Some((forged, shift)), 0);
            let o = fit(Kind::Origin, &samples, &CalibrationConfig::default()).unwrap();
            proptest::prop_assert_eq!(o.rejected, vec![RsuId::from(forged as u32 + 1)]);
            proptest::prop_assert!((o.gamma - gamma).abs() < 1e-9);
            let clean = world(&d, gamma, 0.0, n, None, 0);
            proptest::prop_assert!(fit(Kind::Origin, &clean, &CalibrationConfig::default()).unwrap().rejected.is_empty());
        }
    }
}
