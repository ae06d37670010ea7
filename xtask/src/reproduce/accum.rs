//! Exact, mergeable accumulators of localization errors.
//!
//! Every error is rounded to a micrometre and summed as an integer, so the sums do not
//! depend on the order in which runs, shards or threads deliver them: a run split over
//! shards and merged gives byte-identical tables (`cargo xtask merge`). The formulas are
//! those of `cv2x_metrics` (SPEC §9), pooled over every instant of every run; a
//! test checks them against `cv2x_metrics` on the same errors.

use std::collections::BTreeMap;

use cv2x_rss_model::{Position, Vector};

/// Fixed-point unit of lengths: 1 µm.
const LENGTH_UNITS_PER_M: f64 = 1e6;
/// Fixed-point unit of relative errors (MAPE): 1e-9.
const RATIO_UNITS: f64 = 1e9;
/// Width of an error-CDF bin (m).
pub const CDF_BIN_M: f64 = 0.05;
/// Number of CDF bins; larger errors go to the last (overflow) bin.
pub const CDF_BINS: usize = 2000;
/// Width of an along-road bin of Fig. 4 (m).
pub const ROAD_BIN_M: f64 = 20.0;
/// Truth components smaller than this (m) are left out of MAPE, as in `scenario`.
const MAPE_ZERO_M: f64 = cv2x_metrics::MAPE_ZERO_M;

fn fixed(v: f64, scale: f64) -> i128 {
    (v * scale).round() as i128
}

/// Pooled error sums of one (case, method).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ErrorSums {
    /// Paired instants.
    pub n: u64,
    /// Σ‖e‖ (µm).
    pub dist: i128,
    /// Σ‖e‖² (µm²).
    pub dist2: i128,
    /// Σ|eₓ|, Σ|e_y| (µm).
    pub abs: [i128; 2],
    /// Σeₓ², Σe_y² (µm²).
    pub sq: [i128; 2],
    /// Σ|eₓ/tₓ|, Σ|e_y/t_y| (1e-9), over the instants with a non-zero truth component.
    pub ape: [i128; 2],
    /// The counts behind `ape`.
    pub ape_n: [u64; 2],
    /// Histogram of ‖e‖ in [`CDF_BIN_M`] bins (sparse: bin → count).
    pub cdf: BTreeMap<u32, u64>,
    /// Instants of the truth that got no estimate (skipped by the method).
    pub missing: u64,
}

impl ErrorSums {
    /// Adds one paired error.
    pub fn push(&mut self, estimate: Position, truth: Position) {
        let e = estimate - truth;
        let d = e.norm();
        let (dx, dd) = (fixed(d, LENGTH_UNITS_PER_M), fixed(d * d, LENGTH_UNITS_PER_M * LENGTH_UNITS_PER_M));
        self.n += 1;
        self.dist += dx;
        self.dist2 += dd;
        for (k, (ek, tk)) in [(e.x, truth.x), (e.y, truth.y)].into_iter().enumerate() {
            self.abs[k] += fixed(ek.abs(), LENGTH_UNITS_PER_M);
            self.sq[k] += fixed(ek * ek, LENGTH_UNITS_PER_M * LENGTH_UNITS_PER_M);
            if tk.abs() >= MAPE_ZERO_M {
                self.ape[k] += fixed((ek / tk).abs(), RATIO_UNITS);
                self.ape_n[k] += 1;
            }
        }
        let bin = ((d / CDF_BIN_M).floor() as usize).min(CDF_BINS - 1) as u32;
        *self.cdf.entry(bin).or_insert(0) += 1;
    }

    /// Adds another accumulator (exact, order-independent).
    pub fn merge(&mut self, other: &ErrorSums) {
        self.n += other.n;
        self.dist += other.dist;
        self.dist2 += other.dist2;
        for k in 0..2 {
            self.abs[k] += other.abs[k];
            self.sq[k] += other.sq[k];
            self.ape[k] += other.ape[k];
            self.ape_n[k] += other.ape_n[k];
        }
        for (b, c) in &other.cdf {
            *self.cdf.entry(*b).or_insert(0) += c;
        }
        self.missing += other.missing;
    }

    /// The metrics in both conventions, `None` without any paired instant.
    pub fn metrics(&self) -> Option<Summary> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let m = |v: i128| v as f64 / LENGTH_UNITS_PER_M / n;
        let m2 = |v: i128| (v as f64 / (LENGTH_UNITS_PER_M * LENGTH_UNITS_PER_M) / n).sqrt();
        let ale = m(self.dist);
        let rmse = m2(self.dist2);
        let mae = [m(self.abs[0]), m(self.abs[1])];
        let rmse_axis = [m2(self.sq[0]), m2(self.sq[1])];
        let ape = |k: usize| (self.ape_n[k] > 0).then(|| self.ape[k] as f64 / RATIO_UNITS / self.ape_n[k] as f64);
        let paper_mape = match (ape(0), ape(1)) {
            (Some(a), Some(b)) => Some((a + b) / 2.0),
            _ => None,
        };
        let pooled_n = self.ape_n[0] + self.ape_n[1];
        let standard_mape =
            (pooled_n > 0).then(|| 100.0 * (self.ape[0] + self.ape[1]) as f64 / RATIO_UNITS / pooled_n as f64);
        Some(Summary {
            n: self.n,
            missing: self.missing,
            standard: Convention { ale, rmse, mae: (mae[0] + mae[1]) / 2.0, mape: standard_mape },
            paper: Convention {
                ale: ale / 2.0,
                rmse: (rmse_axis[0] + rmse_axis[1]) / 2.0,
                mae: (mae[0] + mae[1]) / 2.0,
                mape: paper_mape,
            },
            p90: self.quantile(0.9),
            longitudinal_mae: mae[0],
            lateral_mae: mae[1],
        })
    }

    /// The `p` quantile of ‖e‖, to the bin width (upper bin edge).
    pub fn quantile(&self, p: f64) -> f64 {
        let target = ((p * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, c) in &self.cdf {
            seen += c;
            if seen >= target {
                return (f64::from(*b) + 1.0) * CDF_BIN_M;
            }
        }
        f64::NAN
    }

    /// The empirical CDF as (error upper edge m, fraction ≤) points.
    pub fn cdf_points(&self) -> Vec<(f64, f64)> {
        let mut seen = 0;
        self.cdf
            .iter()
            .map(|(b, c)| {
                seen += c;
                ((f64::from(*b) + 1.0) * CDF_BIN_M, seen as f64 / self.n as f64)
            })
            .collect()
    }
}

/// The four metrics of Table III in one convention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Convention {
    /// ALE (m).
    pub ale: f64,
    /// RMSE (m).
    pub rmse: f64,
    /// MAE (m).
    pub mae: f64,
    /// MAPE: percent in the standard convention, a fraction in the paper's.
    pub mape: Option<f64>,
}

/// Metrics of one (case, method).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Paired instants.
    pub n: u64,
    /// Truth instants without an estimate.
    pub missing: u64,
    /// Standard convention (SPEC §9).
    pub standard: Convention,
    /// The paper's convention (its released code).
    pub paper: Convention,
    /// 90th percentile of the error (m, to the CDF bin width).
    pub p90: f64,
    /// Mean |longitudinal error| (m).
    pub longitudinal_mae: f64,
    /// Mean |lateral error| (m).
    pub lateral_mae: f64,
}

/// Sums of a Cramér–Rao bound over the instants of a case: the per-axis variances.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BoundSums {
    /// Instants with a finite bound.
    pub n: u64,
    /// Σ var x, Σ var y (µm²).
    pub var: [i128; 2],
}

impl BoundSums {
    /// Adds one instant's bound on the position covariance (m²).
    pub fn push(&mut self, var_x: f64, var_y: f64) {
        if var_x.is_finite() && var_y.is_finite() {
            self.n += 1;
            self.var[0] += fixed(var_x, LENGTH_UNITS_PER_M * LENGTH_UNITS_PER_M);
            self.var[1] += fixed(var_y, LENGTH_UNITS_PER_M * LENGTH_UNITS_PER_M);
        }
    }

    /// Adds another accumulator.
    pub fn merge(&mut self, other: &BoundSums) {
        self.n += other.n;
        self.var[0] += other.var[0];
        self.var[1] += other.var[1];
    }

    /// (standard RMSE bound, paper-convention RMSE bound) in metres: √(mean trace) and
    /// the mean of the per-axis √(mean variance).
    pub fn rmse_bounds(&self) -> Option<(f64, f64)> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let v = |k: usize| self.var[k] as f64 / (LENGTH_UNITS_PER_M * LENGTH_UNITS_PER_M) / n;
        Some(((v(0) + v(1)).sqrt(), (v(0).sqrt() + v(1).sqrt()) / 2.0))
    }
}

/// Mean error per along-road bin (Fig. 4): bin → (Σ‖e‖ µm, count).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AlongRoad {
    /// Sparse bins.
    pub bins: BTreeMap<u32, (i128, u64)>,
}

impl AlongRoad {
    /// Adds one error at along-road position `x` (m).
    pub fn push(&mut self, x: f64, error_m: f64) {
        let b = (x.max(0.0) / ROAD_BIN_M).floor() as u32;
        let e = self.bins.entry(b).or_insert((0, 0));
        e.0 += fixed(error_m, LENGTH_UNITS_PER_M);
        e.1 += 1;
    }

    /// Adds another accumulator.
    pub fn merge(&mut self, other: &AlongRoad) {
        for (b, (s, c)) in &other.bins {
            let e = self.bins.entry(*b).or_insert((0, 0));
            e.0 += s;
            e.1 += c;
        }
    }

    /// (bin centre m, mean error m) points.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.bins
            .iter()
            .map(|(b, (s, c))| ((f64::from(*b) + 0.5) * ROAD_BIN_M, *s as f64 / LENGTH_UNITS_PER_M / *c as f64))
            .collect()
    }
}

/// What issue 14 asks of a tracker beyond its RMSE, per (case, method): how many runs
/// leave the 10 m band after their start transient, and the tracker's consistency.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrackSums {
    /// Runs seen.
    pub runs: u64,
    /// Runs with an error above [`DIVERGED_M`] at an instant more than [`SETTLED_S`] after
    /// the vehicle's first truth instant.
    pub diverged: u64,
    /// Σ 2-D position NEES over the settled instants with a covariance (1e-9).
    pub nees: i128,
    /// The count behind `nees`.
    pub nees_n: u64,
}

/// The error a settled track must stay below (m; issue 14's divergence target).
pub const DIVERGED_M: f64 = 10.0;
/// The start transient left out of the divergence and NEES sums (s after the vehicle's
/// first truth instant; issue 14: "after the first 2 s").
pub const SETTLED_S: f64 = 2.0;

impl TrackSums {
    /// Adds one run: `settled` holds, per instant past the start transient, the error
    /// vector (m) and the estimate's position covariance if it has one.
    pub fn push_run<'a>(&mut self, settled: impl IntoIterator<Item = (Vector, Option<&'a nalgebra::Matrix2<f64>>)>) {
        self.runs += 1;
        let mut diverged = false;
        for (e, cov) in settled {
            diverged |= e.norm() > DIVERGED_M;
            if let Some(nees) = cov.and_then(|c| c.cholesky()).map(|c| e.dot(&c.solve(&e))) {
                self.nees += fixed(nees, RATIO_UNITS);
                self.nees_n += 1;
            }
        }
        self.diverged += u64::from(diverged);
    }

    /// Adds another accumulator.
    pub fn merge(&mut self, other: &TrackSums) {
        self.runs += other.runs;
        self.diverged += other.diverged;
        self.nees += other.nees;
        self.nees_n += other.nees_n;
    }

    /// The mean NEES (its χ²₂ mean is 2 for a consistent filter), if any instant had a
    /// covariance.
    pub fn mean_nees(&self) -> Option<f64> {
        (self.nees_n > 0).then(|| self.nees as f64 / RATIO_UNITS / self.nees_n as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn pooled_sums_give_the_metrics_of_scenario() {
        // Independent reference: cv2x_metrics on the same errors.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let truth: Vec<Position> =
            (0..500).map(|i| Position::new(f64::from(i) * 0.7, 1.75 + 3.5 * f64::from(i % 2))).collect();
        let est: Vec<Position> = truth
            .iter()
            .map(|t| t + nalgebra::Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-3.0..3.0)))
            .collect();
        let reference = cv2x_metrics::metrics_of_positions(&est, &truth).unwrap();
        let mut s = ErrorSums::default();
        for (e, t) in est.iter().zip(&truth) {
            s.push(*e, *t);
        }
        let m = s.metrics().unwrap();
        let tol = 1e-6;
        assert_relative_eq!(m.standard.ale, reference.standard.ale_m, max_relative = tol);
        assert_relative_eq!(m.standard.rmse, reference.standard.rmse_m, max_relative = tol);
        assert_relative_eq!(m.standard.mae, reference.standard.mae_m, max_relative = tol);
        assert_relative_eq!(m.standard.mape.unwrap(), reference.standard.mape_percent.unwrap(), max_relative = tol);
        assert_relative_eq!(m.paper.ale, reference.paper.ale_m, max_relative = tol);
        assert_relative_eq!(m.paper.rmse, reference.paper.rmse_m, max_relative = tol);
        assert_relative_eq!(m.paper.mape.unwrap(), reference.paper.mape.unwrap(), max_relative = tol);
        // The binned p90 is the exact one rounded up to the bin width.
        assert!(m.p90 >= reference.standard.p90_m && m.p90 <= reference.standard.p90_m + CDF_BIN_M + 1e-12);
    }

    #[test]
    fn merging_is_exact_and_order_independent() {
        let pts: Vec<(Position, Position)> = (0..100)
            .map(|i| {
                let t = Position::new(f64::from(i), 2.0);
                (t + nalgebra::Vector2::new(0.1 * f64::from(i % 7), -0.3), t)
            })
            .collect();
        let mut whole = ErrorSums::default();
        pts.iter().for_each(|(e, t)| whole.push(*e, *t));
        let (mut a, mut b) = (ErrorSums::default(), ErrorSums::default());
        pts.iter().enumerate().for_each(|(i, (e, t))| if i % 3 == 0 { a.push(*e, *t) } else { b.push(*e, *t) });
        let mut ba = b.clone();
        ba.merge(&a);
        a.merge(&b);
        assert_eq!(a, whole);
        assert_eq!(ba, whole);
    }

    #[test]
    fn bound_sums_average_variances_before_the_square_root() {
        let mut b = BoundSums::default();
        b.push(1.0, 4.0);
        b.push(3.0, 0.0);
        b.push(f64::INFINITY, 1.0); // not counted
        let (std, paper) = b.rmse_bounds().unwrap();
        assert_relative_eq!(std, 2.0f64.sqrt() * 2.0f64.sqrt(), epsilon = 1e-12); // sqrt(2 + 2)
        assert_relative_eq!(paper, (2.0f64.sqrt() + 2.0f64.sqrt()) / 2.0, epsilon = 1e-12);
    }

    #[test]
    fn track_sums_count_diverged_runs_and_average_the_nees() {
        // NEES by hand: e = (2, 1) with cov diag(4, 1) gives 4/4 + 1/1 = 2; e = (3, 0)
        // with cov [[2, 1], [1, 2]] (inverse [[2, -1], [-1, 2]]/3) gives 9·2/3 = 6.
        let c1 = nalgebra::Matrix2::new(4.0, 0.0, 0.0, 1.0);
        let c2 = nalgebra::Matrix2::new(2.0, 1.0, 1.0, 2.0);
        let mut t = TrackSums::default();
        t.push_run([
            (Vector::new(2.0, 1.0), Some(&c1)),
            (Vector::new(3.0, 0.0), Some(&c2)),
            (Vector::new(0.5, 0.0), None),
        ]);
        t.push_run([(Vector::new(10.5, 0.0), None)]);
        t.push_run([(Vector::new(9.9, 0.0), None)]);
        assert_eq!((t.runs, t.diverged, t.nees_n), (3, 1, 2));
        assert_relative_eq!(t.mean_nees().unwrap(), 4.0, epsilon = 1e-9);
        // A covariance that is not positive definite is left out, not a NaN.
        let mut u = TrackSums::default();
        u.push_run([(Vector::new(1.0, 0.0), Some(&nalgebra::Matrix2::new(-1.0, 0.0, 0.0, 1.0)))]);
        assert_eq!(u.mean_nees(), None);
        let mut m = t.clone();
        m.merge(&u);
        assert_eq!((m.runs, m.diverged, m.nees_n), (4, 1, 2));
    }
}
