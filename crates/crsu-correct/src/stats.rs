//! Small robust-statistics helpers: the median and the weighted median.
//!
//! Inputs here are always finite (non-finite RSSI is rejected before any fit), so
//! `f64::total_cmp` gives the ordinary numeric order.

/// The median of `values` (mean of the two middle values for an even count); `None`
/// when empty.
pub(crate) fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The lower weighted median of `(value, weight)` pairs with positive weights: the
/// smallest value at which the cumulative weight reaches half the total. It minimizes
/// $\sum_k w_k |v_k - m|$ over m, which is why the least-absolute-deviations line
/// through the origin, $\min_\gamma \sum_k |y_k - \gamma x_k|$ with $x_k > 0$, is the
/// weighted median of the ratios $y_k / x_k$ with weights $x_k$. `None` when empty.
pub(crate) fn weighted_median(pairs: &[(f64, f64)]) -> Option<f64> {
    if pairs.is_empty() {
        return None;
    }
    let mut v = pairs.to_vec();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = 0.5 * v.iter().map(|p| p.1).sum::<f64>();
    let mut acc = 0.0;
    for &(value, weight) in &v {
        acc += weight;
        if acc >= half {
            return Some(value);
        }
    }
    // Rounding can leave `acc` a hair below `half` only at the very end.
    v.last().map(|p| p.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[]), None);
        assert_abs_diff_eq!(median(&[3.0, 1.0, 2.0]).unwrap(), 2.0);
        assert_abs_diff_eq!(median(&[4.0, 1.0, 3.0, 2.0]).unwrap(), 2.5);
    }

    #[test]
    fn weighted_median_follows_the_weight_not_the_count() {
        assert_eq!(weighted_median(&[]), None);
        // One heavy value outweighs three light ones.
        assert_abs_diff_eq!(weighted_median(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (10.0, 5.0)]).unwrap(), 10.0);
        // Equal weights: the lower median.
        assert_abs_diff_eq!(weighted_median(&[(4.0, 1.0), (1.0, 1.0), (3.0, 1.0), (2.0, 1.0)]).unwrap(), 2.0);
    }

    #[test]
    fn weighted_median_minimizes_the_weighted_absolute_deviation() {
        // Brute-force check against a grid: no grid point does better.
        let pairs = [(0.3, 2.0), (1.7, 0.5), (2.2, 1.5), (5.0, 0.7), (-1.0, 1.1)];
        let cost = |m: f64| pairs.iter().map(|(v, w)| w * (v - m).abs()).sum::<f64>();
        let best = cost(weighted_median(&pairs).unwrap());
        for i in -300..=700 {
            assert!(best <= cost(f64::from(i) / 100.0) + 1e-12);
        }
    }
}
