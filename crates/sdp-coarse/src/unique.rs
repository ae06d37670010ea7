//! A certificate that the ℓ∞ optimal set is a single point, so that the tie-break
//! program of [`TieBreak::MaxGap`](crate::TieBreak::MaxGap) can be skipped.
//!
//! # The bound
//! For a fixed t the ℓ∞ constraints of Eq. 14/15 are 2N half-spaces in x = (θ', τ'),
//!
//! $$u_i(x) = \rho_i^T x + \kappa_i \le t,\qquad u_i(x) \ge 1/t,\qquad
//!   \rho_i = (-2\phi_i', 1)/\beta_i'^2,\ \kappa_i = \|\phi_i'\|^2/\beta_i'^2,$$
//!
//! and the tie-break program maximizes the gap over them at t = f̄ (its other variables
//! then sit at t = f̄, m = 1/f̄). Let x̂ be the first program's point and t̂ its value
//! (`lower_bound`), so every uᵢ(x̂) ∈ [1/t̂, t̂]. Any x feasible at f̄ ≥ t̂ satisfies, with
//! d = x − x̂,
//!
//! $$\rho_i^T d \le e_i^{\uparrow} = (\hat t - u_i(\hat x)) + (\bar f - \hat t),\qquad
//!   -\rho_i^T d \le e_i^{\downarrow} = (u_i(\hat x) - 1/\hat t) + (1/\hat t - 1/\bar f).$$
//!
//! If some of these half-spaces, with outward normals aⱼ ∈ {ρᵢ, −ρᵢ}, *positively span*
//! ℝ³, they confine d to a small polytope, and the tie-break program's maximizer — which
//! is feasible at f̄ — lies within a computable distance of x̂. Two patterns are tried:
//!
//! - **Three readings with both rows.** −e↓ᵢ ≤ ρᵢᵀd ≤ e↑ᵢ for three readings with
//!   independent ρᵢ (RSUs not collinear): d = R⁻¹v with |vᵢ| ≤ max(e↑ᵢ, e↓ᵢ). This is the
//!   N = 3 case with t̂ = 1 and a positive gap (ranges the gap absorbs: the optimum is the
//!   intersection of the three planes uᵢ = 1).
//! - **Four rows whose normals positively span ℝ³.** The null vector λ of the 3 × 4
//!   matrix [a₁ … a₄] (its signed 3 × 3 minors) has one sign; then Σλⱼaⱼᵀd = 0 gives
//!   −Σ_{j≠k}λⱼeⱼ/λₖ ≤ aₖᵀd ≤ eₖ for every k, and d follows from three of the rows. This
//!   is the generic vertex of a positive-gap optimum for N ≥ 4 (the feasible polyhedron
//!   shrinks to a point as t decreases to t̂).
//!
//! For a segment-shaped optimal set (RSUs that set the value on one line: their ρᵢ are
//! linearly dependent) neither pattern applies, and the second program runs. The bound
//! is rigorous for the exact maximizer of the tie-break program (up to the rounding of a
//! few 3 × 3 determinants); the rows used are chosen by their slack, a heuristic that
//! only affects how often the certificate succeeds, never its validity.

use crate::instance::Instance;

/// The 3 × 3 determinant of the rows `a`, `b`, `c`.
#[inline(always)]
fn det3(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> f64 {
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
}

/// An upper bound of ‖dθ‖ for all d with |mⱼᵀd| ≤ eⱼ (j = 0, 1, 2), +∞ if the rows are
/// (numerically) dependent.
fn theta_bound(m: &[[f64; 3]; 3], e: &[f64; 3]) -> f64 {
    let det = det3(&m[0], &m[1], &m[2]);
    if !(det.abs() > 0.0 && det.is_finite()) {
        return f64::INFINITY;
    }
    // M⁻¹ = adj(M)/det: column j of M⁻¹ is the cross product of the other two rows.
    let cross =
        |a: &[f64; 3], b: &[f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let cols = [cross(&m[1], &m[2]), cross(&m[2], &m[0]), cross(&m[0], &m[1])];
    let mut d = [0.0; 2];
    for (col, &ej) in cols.iter().zip(e) {
        for c in 0..2 {
            d[c] += (col[c] / det).abs() * ej;
        }
    }
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}

/// An upper bound (normalized units) of the distance between the first program's point
/// (θ', gap) with value `t_hat` and any point feasible for the tie-break program with
/// bound `bound` ≥ `t_hat`; +∞ when no certificate applies (see the module docs).
pub(crate) fn tie_break_radius(inst: &Instance, theta: [f64; 2], gap: f64, t_hat: f64, bound: f64) -> f64 {
    let n = inst.len();
    if n < 3 || !(t_hat.is_finite() && bound >= t_hat && t_hat >= 1.0) {
        return f64::INFINITY;
    }
    let (extra_up, extra_lo) = (bound - t_hat, 1.0 / t_hat - 1.0 / bound);
    // Per reading: ρᵢ, e↑ᵢ, e↓ᵢ.
    let rows = inst.phi.iter().zip(&inst.beta2).map(|(p, &b2)| {
        let u = (gap + (theta[0] - p[0]).powi(2) + (theta[1] - p[1]).powi(2)) / b2;
        let rho = [-2.0 * p[0] / b2, -2.0 * p[1] / b2, 1.0 / b2];
        (rho, (t_hat - u).max(0.0) + extra_up, (u - 1.0 / t_hat).max(0.0) + extra_lo)
    });
    let mut best = f64::INFINITY;

    // Pattern 1: the three readings with the smallest max(e↑, e↓).
    let mut three: [([f64; 3], f64); 3] = [([0.0; 3], f64::INFINITY); 3];
    for (rho, up, lo) in rows.clone() {
        let e = up.max(lo);
        if e < three[2].1 {
            three[2] = (rho, e);
            three.sort_by(|a, b| a.1.total_cmp(&b.1));
        }
    }
    best = best.min(theta_bound(&[three[0].0, three[1].0, three[2].0], &[three[0].1, three[1].1, three[2].1]));

    // Pattern 2: the four rows (of 2N) with the smallest e, outward normals ±ρᵢ.
    let mut four: [([f64; 3], f64); 4] = [([0.0; 3], f64::INFINITY); 4];
    for (rho, up, lo) in rows {
        for (a, e) in [(rho, up), ([-rho[0], -rho[1], -rho[2]], lo)] {
            if e < four[3].1 {
                four[3] = (a, e);
                four.sort_by(|a, b| a.1.total_cmp(&b.1));
            }
        }
    }
    if four[3].1.is_finite() {
        let a = [four[0].0, four[1].0, four[2].0, four[3].0];
        let e = [four[0].1, four[1].1, four[2].1, four[3].1];
        // Null vector of [a₀ … a₃]: λₖ = (−1)ᵏ det(the other three).
        let lam = [
            det3(&a[1], &a[2], &a[3]),
            -det3(&a[0], &a[2], &a[3]),
            det3(&a[0], &a[1], &a[3]),
            -det3(&a[0], &a[1], &a[2]),
        ];
        let sign = lam[0].signum();
        if lam.iter().all(|&l| l * sign > 0.0 && l.is_finite()) {
            let lam = lam.map(|l| l * sign);
            let total: f64 = lam.iter().zip(&e).map(|(l, e)| l * e).sum();
            // |aₖᵀd| ≤ Eₖ = max(eₖ, Σ_{j≠k} λⱼeⱼ/λₖ).
            let mut bounds = [0.0; 4];
            for k in 0..4 {
                bounds[k] = e[k].max((total - lam[k] * e[k]) / lam[k]);
            }
            // Use the three rows of the largest minor (drop the row k with the largest λₖ).
            let drop = (0..4).max_by(|&i, &j| lam[i].total_cmp(&lam[j])).unwrap_or(0);
            let keep: Vec<usize> = (0..4).filter(|&k| k != drop).collect();
            let m = [a[keep[0]], a[keep[1]], a[keep[2]]];
            best = best.min(theta_bound(&m, &[bounds[keep[0]], bounds[keep[1]], bounds[keep[2]]]));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use cv2x_rss_model::Position;

    #[test]
    fn three_planes_that_meet_above_the_paraboloid_give_a_point() {
        // Squared ranges all 0.05 too long from θ* = (0.1, −0.2): t̂ = 1 with gap 0.05;
        // the planes uᵢ = 1 meet in one point, so any point feasible at f̄ is near it.
        let phi = vec![[1.0, 0.0], [-0.5, 0.8], [-0.4, -0.9]];
        let v = [0.1, -0.2];
        let gap = 0.05;
        let beta2 = phi.iter().map(|p: &[f64; 2]| gap + (p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2)).collect();
        let inst = Instance { centre: Position::origin(), scale: 1.0, phi, beta2 };
        let r = tie_break_radius(&inst, v, gap, 1.0, 1.0 + 1e-7);
        assert!(r < 1e-5, "{r}");
        // A looser bound gives a proportionally larger radius.
        let r2 = tie_break_radius(&inst, v, gap, 1.0, 1.0 + 1e-3);
        assert!(r2 > 100.0 * r && r2.is_finite(), "{r} {r2}");
    }

    /// Random instances: 3–8 readings around the origin, ranges off by up to ±40 %.
    fn instance(k: u64) -> Instance {
        let n = 3 + (k % 6) as usize;
        let mut r = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            (r >> 11) as f64 / (1u64 << 53) as f64
        };
        let v = [next() - 0.5, next() - 0.5];
        let phi: Vec<[f64; 2]> = (0..n).map(|_| [2.0 * next() - 1.0, 2.0 * next() - 1.0]).collect();
        let beta2 = phi
            .iter()
            .map(|p| ((p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2)).max(1e-2) * (0.6 + 0.8 * next()))
            .collect();
        Instance { centre: Position::origin(), scale: 1.0, phi, beta2 }
    }

    /// The first program's (θ', gap, value) from the fixed-shape solver.
    fn first(inst: &Instance) -> ([f64; 2], f64, f64) {
        let settings = crate::ipm::Settings::new(1e-10, 200);
        let (theta, tau, _, _) = crate::linf::solve_instance(inst, None, &settings).unwrap();
        let gap = tau - theta[0] * theta[0] - theta[1] * theta[1];
        let t = inst.ratio_bounds(theta, gap).into_iter().fold(1.0, f64::max);
        (theta, gap, t)
    }

    #[test]
    fn the_radius_bounds_every_feasible_point_found_by_brute_force() {
        // Independent of the derivation: sample (θ', τ') densely around the first
        // solution; every sample feasible for the tie-break program (1/f̄ ≤ uᵢ ≤ f̄ and
        // τ' ≥ ‖θ'‖²) must lie within the certified radius of θ̂'.
        let (mut certified, mut with_samples) = (0, 0);
        for k in 0..400 {
            let inst = instance(k);
            let (theta, gap, t) = first(&inst);
            let bound = t * (1.0 + 1e-4);
            let r = tie_break_radius(&inst, theta, gap, t, bound);
            if !r.is_finite() || r > 0.05 {
                continue;
            }
            certified += 1;
            let tau = gap + theta[0] * theta[0] + theta[1] * theta[1];
            let steps = 24;
            let mut feasible = 0;
            for a in 0..=steps {
                for b in 0..=steps {
                    for c in 0..=steps {
                        // A box of half-width 3r in θ' and 3r·(1 + 2‖θ'‖) in τ'.
                        let f = |i: i32| (2.0 * f64::from(i) / f64::from(steps) - 1.0) * 3.0 * r;
                        let th = [theta[0] + f(a), theta[1] + f(b)];
                        let ta = tau + f(c) * (1.0 + 2.0 * (theta[0].abs() + theta[1].abs()));
                        let g = ta - th[0] * th[0] - th[1] * th[1];
                        if g < 0.0 {
                            continue;
                        }
                        let ok = inst.phi.iter().zip(&inst.beta2).all(|(p, &b2)| {
                            let u = (g + (th[0] - p[0]).powi(2) + (th[1] - p[1]).powi(2)) / b2;
                            u <= bound && u >= 1.0 / bound
                        });
                        if ok {
                            feasible += 1;
                            let d = ((th[0] - theta[0]).powi(2) + (th[1] - theta[1]).powi(2)).sqrt();
                            assert!(d <= r * (1.0 + 1e-9), "instance {k}: feasible point {d} away, radius {r}");
                        }
                    }
                }
            }
            // The bound is not tight: the feasible set may fall between the samples.
            with_samples += usize::from(feasible > 0);
        }
        assert!(certified >= 20, "only {certified} certificates among 400 instances");
        assert!(2 * with_samples >= certified, "{with_samples} of {certified} with feasible samples");
    }

    #[test]
    fn a_certified_optimum_is_clarabels_tie_break_point() {
        // The independent reference: Clarabel on the tie-break program itself.
        let mut certified = 0;
        for k in 0..400 {
            let inst = instance(k);
            let (theta, gap, t) = first(&inst);
            let bound = t * (1.0 + 1e-9);
            let r = tie_break_radius(&inst, theta, gap, t, bound);
            if r > 1e-6 {
                continue;
            }
            certified += 1;
            let problem = crate::socp::build(&inst, crate::Penalty::LInf, Some(bound));
            let key = crate::conic::ShapeKey {
                formulation: crate::Formulation::SecondOrderCone,
                penalty: crate::Penalty::LInf,
                readings: inst.len(),
                tie_break: true,
                tolerance_bits: 1e-10f64.to_bits(),
                max_iterations: 200,
            };
            let raw = crate::conic::solve_fresh(&problem, &key).unwrap();
            let (th, _) = crate::socp::unpack(&raw.x);
            let d = ((th[0] - theta[0]).powi(2) + (th[1] - theta[1]).powi(2)).sqrt();
            // Clarabel's own point is accurate to about √tolerance on flat optima.
            assert!(d <= r + 1e-5, "instance {k}: {d} from Clarabel's tie-break point (radius {r})");
        }
        assert!(certified >= 20, "only {certified} certificates among 400 instances");
    }

    #[test]
    fn collinear_rsus_give_no_certificate() {
        let phi = vec![[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let beta2 = vec![1.2, 0.3, 1.1, 4.2];
        let inst = Instance { centre: Position::origin(), scale: 1.0, phi, beta2 };
        // (Dependent rows: a zero or rounding-sized determinant, an infinite or huge bound.)
        assert!(tie_break_radius(&inst, [0.0, 0.2], 0.1, 1.2, 1.2 + 1e-7) > 1.0);
    }
}
