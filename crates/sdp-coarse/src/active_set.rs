//! The exact optimum of the first ℓ∞ program of Eq. 14/15 without interior-point
//! iterations: a cutting-plane (active-set) method over the readings, each subproblem
//! solved exactly by the closed forms of `zero_gap` and `linf::vertex_rows`.
//!
//! # Method
//! The program (min t s.t. 1/t ≤ uᵢ(x) ≤ t, τ' ≥ ‖θ'‖², module docs of `zero_gap`) is
//! convex, and its optimum is set by at most four rows. Keep a small set S of readings
//! (at most [`MAX_BASIS`]) and solve the program restricted to S exactly:
//!
//! 1. S = the three readings with the smallest βᵢ'² (the nearest RSUs), solved by
//!    [`planes`] (value 1, the intersection of three planes above the paraboloid) or
//!    `zero_gap::three_readings` (every zero-gap active set of three readings).
//! 2. If the point satisfies every reading's rows (to 10⁻¹² relative), it is optimal for
//!    the whole program: the restricted program is a relaxation (fewer constraints), and
//!    its optimum is feasible for the full one. Its uniqueness carries over too: every
//!    optimum of the full program is feasible for the restricted one with the same value.
//! 3. Else let h be the most violated row. Since the restricted optimum is unique
//!    (certified: strictly positive multipliers, independent active gradients), the
//!    optimum of S ∪ {h's reading} has h active — otherwise it would be a local, hence
//!    global, optimum of S, which violates h; and it is h itself, not the reading's other
//!    row, that is active (the other row holds at the old point, so the old point would
//!    be optimal for S plus that row). So S becomes the readings active at the current
//!    point plus h's reading, and the new restricted optimum is searched among the
//!    active sets that contain h ([`forced`]): four rows (a vertex, gap > 0), three rows
//!    and the paraboloid, two rows and the paraboloid.
//!
//! The value t strictly increases from round to round, so no active set repeats; the
//! rounds are capped at 4N all the same. Every candidate certifies itself; whenever no
//! candidate does (degenerate data: nearly collinear RSUs, a flat optimal segment, ties)
//! the method returns None and the interior-point method of `linf` solves the program.

// Dense 3 × 3 algebra over several arrays at once reads best with explicit indices; and
// every `!(a <= b)` is deliberate: a NaN must fail the test, not pass it.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use crate::linf::{MAX_READINGS, Program, vertex_rows};
use crate::zero_gap::{three_readings, three_rows, two_rows};

/// The largest restricted program: four active readings plus the violated one.
const MAX_BASIS: usize = 5;
/// A row is violated beyond this fraction of t (as the certificates' feasibility).
const FEAS: f64 = 1e-12;
/// A row counts as active at a point within this fraction of its bound.
const ACTIVE: f64 = 1e-9;

/// The program restricted to the readings `idx` (in that order).
fn subset(p: &Program<5>, idx: &[usize]) -> Program<5> {
    let mut q = p.clone();
    q.n = idx.len();
    q.nn = 2 * q.n;
    for (j, &i) in idx.iter().enumerate() {
        q.rho[j] = p.rho[i];
        q.kappa[j] = p.kappa[i];
        q.phi[j] = p.phi[i];
        q.beta2[j] = p.beta2[i];
    }
    q
}

/// uᵢ at the point v = [θ'₁, θ'₂, τ', t], as gap + ‖θ' − φᵢ'‖² over βᵢ'² (no
/// cancellation).
#[inline(always)]
fn ratio(p: &Program<5>, i: usize, v: &[f64; 4]) -> f64 {
    let gap = (v[2] - v[0] * v[0] - v[1] * v[1]).max(0.0);
    (gap + (v[0] - p.phi[i][0]).powi(2) + (v[1] - p.phi[i][1]).powi(2)) / p.beta2[i]
}

/// Three readings at value 1: the three planes uᵢ = 1 meet above the paraboloid (as
/// `linf::three_planes`, on the restricted program).
pub(crate) fn planes(q: &Program<5>) -> Option<[f64; 4]> {
    if q.n != 3 {
        return None;
    }
    let m = [q.rho[0], q.rho[1], q.rho[2]];
    let cross =
        |a: &[f64; 3], b: &[f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let cols = [cross(&m[1], &m[2]), cross(&m[2], &m[0]), cross(&m[0], &m[1])];
    let det = m[0][0] * cols[0][0] + m[0][1] * cols[0][1] + m[0][2] * cols[0][2];
    let size = m.iter().map(|r| r[0].abs() + r[1].abs() + r[2].abs()).product::<f64>();
    if !(det.is_finite() && det.abs() > 1e-8 * size) {
        return None;
    }
    let mut x = [0.0; 3];
    for j in 0..3 {
        for c in 0..3 {
            x[c] += cols[j][c] * (1.0 - q.kappa[j]) / det;
        }
    }
    let tau_min = x[0] * x[0] + x[1] * x[1];
    let gap = x[2] - tau_min;
    let gap_tol = 1e-12 * q.beta2[..3].iter().copied().fold(0.0, f64::max);
    if !(gap >= -gap_tol) {
        return None;
    }
    let v = [x[0], x[1], tau_min + gap.max(0.0), 1.0];
    // The value recomputed from (θ', gap), as the estimator does, must be 1 to rounding.
    let worst = (0..3).map(|i| ratio(q, i, &v)).map(|u| u.max(1.0 / u)).fold(1.0, f64::max);
    if !(worst - 1.0 <= 1e-10) {
        return None;
    }
    Some(v)
}

/// The optimum of the restricted program `q` among the active sets that contain row `h`
/// (index in `q`): pairs, then vertices, then triples with the paraboloid; `t0` (the
/// previous value, a lower bound) starts Newton's method.
fn forced(q: &Program<5>, h: usize, t0: f64) -> Option<[f64; 4]> {
    let n = q.n;
    let hr = if h < n { h } else { h - n };
    let mut others = [0usize; MAX_BASIS];
    let mut k = 0;
    for i in (0..n).filter(|&i| i != hr) {
        others[k] = i;
        k += 1;
    }
    let others = &others[..k];
    let row = |i: usize, lower: bool| if lower { i + n } else { i };
    for &a in others {
        for la in [false, true] {
            if let Some(v) = two_rows(q, [h, row(a, la)]) {
                return Some(v);
            }
        }
    }
    for x in 0..k {
        for y in x + 1..k {
            for z in y + 1..k {
                for s in 0..8u32 {
                    let rows = [h, row(others[x], s & 1 == 1), row(others[y], s & 2 == 2), row(others[z], s & 4 == 4)];
                    if let Some(v) = vertex_rows(q, rows) {
                        return Some(v);
                    }
                }
            }
        }
    }
    for x in 0..k {
        for y in x + 1..k {
            for s in 0..4u32 {
                let rows = [h, row(others[x], s & 1 == 1), row(others[y], s & 2 == 2)];
                if let Some(v) = three_rows(q, rows, t0) {
                    return Some(v);
                }
            }
        }
    }
    None
}

/// A flat optimum (collinear RSUs set the value): three rows of `q` containing `h` whose
/// ρⱼ are linearly dependent (rank 2), tried as in `linf::vertex_rows` — the null vector
/// λ of the three ρⱼ, sⱼλⱼ of one sign (the LP's KKT conditions without the paraboloid),
/// the value t from Σλⱼ(cⱼ(t) − κⱼ) = 0 — with the optimal set now a line
/// x = x₀ + s·d (d ⊥ every ρⱼ). On it every row of the full program `p` bounds s to an
/// interval and the gap is a concave quadratic in s; its maximizer over the interval,
/// if its gap is ≥ 0, is feasible for `p` with the LP's lower bound t as its value, hence
/// optimal. The point is the largest-gap point of the optimal segment (not unique: the
/// estimator's tie-break program then runs, as for any uncertified positive gap).
fn flat(p: &Program<5>, q: &Program<5>, h: usize) -> Option<[f64; 4]> {
    let n = q.n;
    let hr = if h < n { h } else { h - n };
    let row = |i: usize, lower: bool| if lower { i + n } else { i };
    for a in (0..n).filter(|&a| a != hr) {
        for b in (a + 1..n).filter(|&b| b != hr) {
            for s in 0..4u32 {
                let rows = [h, row(a, s & 1 == 1), row(b, s & 2 == 2)];
                if let Some(v) = flat_rows(p, q, rows) {
                    return Some(v);
                }
            }
        }
    }
    None
}

/// [`flat`] for one triple of rows of `q`.
fn flat_rows(p: &Program<5>, q: &Program<5>, rows: [usize; 3]) -> Option<[f64; 4]> {
    let n = q.n;
    let sp = rows.map(|r| if r < n { (r, true) } else { (r - n, false) });
    let r = sp.map(|(i, _)| q.rho[i]);
    let cross =
        |a: &[f64; 3], b: &[f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let nrm = |a: &[f64; 3]| dot(a, a).sqrt();
    // The normal of their plane, from the best-conditioned pair.
    let pairs = [(0, 1), (0, 2), (1, 2)];
    let (i, j) =
        pairs.into_iter().max_by(|&(a, b), &(c, d)| nrm(&cross(&r[a], &r[b])).total_cmp(&nrm(&cross(&r[c], &r[d]))))?;
    let d = cross(&r[i], &r[j]);
    let dn = nrm(&d);
    let size = nrm(&r[0]) * nrm(&r[1]) * nrm(&r[2]);
    // Rank 2 to rounding: the third lies in the plane of the first two.
    let det = dot(&r[0], &cross(&r[1], &r[2]));
    if !(dn > 1e-6 * nrm(&r[i]) * nrm(&r[j]) && det.abs() <= 1e-13 * size) {
        return None;
    }
    let dhat = [d[0] / dn, d[1] / dn, d[2] / dn];
    // λ: the 2-D identity [b, c]a + [c, a]b + [a, b]c = 0 in the plane.
    let lam = [dot(&cross(&r[1], &r[2]), &dhat), dot(&cross(&r[2], &r[0]), &dhat), dot(&cross(&r[0], &r[1]), &dhat)];
    let sl: [f64; 3] = std::array::from_fn(|k| if sp[k].1 { lam[k] } else { -lam[k] });
    let scale = sl.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale > 0.0) || !(sl.iter().all(|&v| v > 1e-9 * scale) || sl.iter().all(|&v| v < -1e-9 * scale)) {
        return None;
    }
    // A t² − K t + B = 0.
    let (mut qa, mut qb, mut qk) = (0.0, 0.0, 0.0);
    for k in 0..3 {
        if sp[k].1 {
            qa += lam[k];
        } else {
            qb += lam[k];
        }
        qk += lam[k] * q.kappa[sp[k].0];
    }
    let roots = if qa.abs() <= 1e-14 * scale {
        [qb / qk, f64::NAN]
    } else {
        let disc = qk * qk - 4.0 * qa * qb;
        if !(disc >= 0.0) {
            return None;
        }
        let w = 0.5 * (qk + qk.signum() * disc.sqrt());
        let (r1, r2) = (w / qa, qb / w);
        if r1 <= r2 { [r1, r2] } else { [r2, r1] }
    };
    roots.into_iter().filter(|t| t.is_finite() && *t >= 1.0).find_map(|t| {
        // x₀: rows i, j and dᵀx = 0 (3 × 3 by Cramer).
        let m = [r[i], r[j], dhat];
        let c = |k: usize| if sp[k].1 { t } else { 1.0 / t } - q.kappa[sp[k].0];
        let rhs = [c(i), c(j), 0.0];
        let mdet = dot(&m[0], &cross(&m[1], &m[2]));
        let cols = [cross(&m[1], &m[2]), cross(&m[2], &m[0]), cross(&m[0], &m[1])];
        let x0: [f64; 3] = std::array::from_fn(|k| (0..3).map(|l| cols[l][k] * rhs[l]).sum::<f64>() / mdet);
        // Every row of p: 1/t ≤ ρ·(x₀ + s d) + κ ≤ t bounds s.
        let slack = FEAS * t;
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..p.n {
            let (a0, a1) = (dot(&p.rho[k], &x0) + p.kappa[k], dot(&p.rho[k], &dhat));
            let (bl, bh) = (1.0 / t - slack - a0, t + slack - a0);
            if a1.abs() <= 1e-12 * nrm(&p.rho[k]) {
                if !(bl <= 0.0 && bh >= 0.0) {
                    return None;
                }
            } else if a1 > 0.0 {
                (lo, hi) = (lo.max(bl / a1), hi.min(bh / a1));
            } else {
                (lo, hi) = (lo.max(bh / a1), hi.min(bl / a1));
            }
        }
        // gap(s) = x₀τ + s dτ − ‖x₀θ + s dθ‖².
        let dd = dhat[0] * dhat[0] + dhat[1] * dhat[1];
        if !(lo <= hi && dd > 1e-12) {
            return None;
        }
        let s_star = ((dhat[2] - 2.0 * (x0[0] * dhat[0] + x0[1] * dhat[1])) / (2.0 * dd)).clamp(lo, hi);
        let x: [f64; 3] = std::array::from_fn(|k| x0[k] + s_star * dhat[k]);
        let gap = x[2] - x[0] * x[0] - x[1] * x[1];
        (gap >= 0.0 && s_star.is_finite()).then_some([x[0], x[1], x[2], t])
    })
}

/// The most violated row of `p` at v (its index, upper rows first), if any.
fn most_violated(p: &Program<5>, v: &[f64; 4]) -> Option<usize> {
    let t = v[3];
    let (mut worst, mut at) = (FEAS, None);
    for i in 0..p.n {
        let u = ratio(p, i, v);
        if !u.is_finite() {
            return Some(i);
        }
        let (up, lo) = ((u - t) / t, (1.0 / t - u) * t);
        if up > worst {
            (worst, at) = (up, Some(i));
        }
        if lo > worst {
            (worst, at) = (lo, Some(p.n + i));
        }
    }
    at
}

/// The exact optimum [θ'₁, θ'₂, τ', t] of the first ℓ∞ program `p`, or None when the
/// method does not certify one (module docs).
pub(crate) fn solve(p: &Program<5>) -> Option<[f64; 4]> {
    let n = p.n;
    if !(3..=MAX_READINGS).contains(&n) {
        return None;
    }
    // The three nearest RSUs (smallest βᵢ'²) first.
    let mut basis = [0usize; MAX_BASIS];
    let mut three = [(usize::MAX, f64::INFINITY); 3];
    for i in 0..n {
        if p.beta2[i] < three[2].1 {
            three[2] = (i, p.beta2[i]);
            three.sort_by(|a, b| a.1.total_cmp(&b.1));
        }
    }
    for j in 0..3 {
        basis[j] = three[j].0;
    }
    let mut k = 3;
    let q = subset(p, &basis[..3]);
    let mut v = planes(&q).or_else(|| three_readings(&q))?;
    for _ in 0..4 * n {
        let Some(row) = most_violated(p, &v) else {
            return Some(v);
        };
        let (hr, lower) = if row < n { (row, false) } else { (row - n, true) };
        let t = v[3];
        let mut next = [0usize; MAX_BASIS];
        let mut m = 0;
        for &i in &basis[..k] {
            let u = ratio(p, i, &v);
            if (u - t).abs() <= ACTIVE * t || (u - 1.0 / t).abs() <= ACTIVE / t {
                if m == MAX_BASIS - 1 {
                    return None;
                }
                next[m] = i;
                m += 1;
            }
        }
        next[m] = hr;
        m += 1;
        let q = subset(p, &next[..m]);
        let h = if lower { 2 * m - 1 } else { m - 1 };
        v = match forced(&q, h, t) {
            Some(v) => v,
            // No unique restricted optimum: perhaps a flat one of collinear RSUs.
            None => return flat(p, &q, h),
        };
        (basis, k) = (next, m);
    }
    None
}

/// The maximizer [θ'₁, θ'₂, τ', g] of the tie-break program `p` (the concave QP
/// max τ' − ‖θ'‖² s.t. 1/f̄ ≤ uᵢ(x) ≤ f̄, see `linf::gap_maximizer`) by the same
/// cutting-plane method, or None.
///
/// The QP's maximizer is unique (strictly concave in θ', linear with a positive slope in
/// τ'), and so is that of every restricted QP bounded by an upper row; so, as in
/// [`solve`], the maximizer over the active rows plus the most violated row h has h
/// active, and is searched among the active sets that contain h (at most three rows:
/// the KKT system of `linf::kkt_rows`). It starts from the upper row of the nearest
/// RSU (τ' is then bounded). Every candidate is checked (ν ≥ 0, its restricted rows
/// feasible); the final point against every row.
pub(crate) fn tie_break(p: &Program<6>) -> Option<[f64; 4]> {
    let n = p.n;
    let f = p.bound;
    if !((3..=MAX_READINGS).contains(&n) && f.is_finite() && f >= 1.0) {
        return None;
    }
    let nearest = (0..n).min_by(|&a, &b| p.beta2[a].total_cmp(&p.beta2[b]))?;
    let mut active = [usize::MAX; 3];
    active[0] = nearest;
    let mut na = 1;
    let mut x = crate::linf::kkt_rows(p, &active[..1])?;
    // uᵢ from the affine form (the QP's constraints are affine in x).
    let u = |i: usize, x: &[f64; 4]| p.rho[i][0] * x[0] + p.rho[i][1] * x[1] + p.rho[i][2] * x[2] + p.kappa[i];
    let violation = |r: usize, x: &[f64; 4]| {
        if r < n { (u(r, x) - f) / f } else { (1.0 / f - u(r - n, x)) * f }
    };
    for _ in 0..4 * n {
        let (mut worst, mut h) = (FEAS, None);
        for r in 0..2 * n {
            let v = violation(r, &x);
            if !(v <= worst) {
                (worst, h) = (v, Some(r));
                if v.is_nan() {
                    return None;
                }
            }
        }
        let Some(h) = h else {
            return (x[3] >= 0.0).then_some(x);
        };
        // The restricted rows: the active ones and h.
        let mut rows = [h; 4];
        rows[1..=na].copy_from_slice(&active[..na]);
        let restricted = &rows[..=na];
        // Subsets containing h, smallest first: {h}, {h, a}, {h, a, b}.
        let mut cands = [(0usize, [h; 3]); 7];
        let mut nc = 1;
        cands[0] = (1, [h; 3]);
        for i in 0..na {
            cands[nc] = (2, [h, active[i], h]);
            nc += 1;
        }
        for i in 0..na {
            for j in i + 1..na {
                cands[nc] = (3, [h, active[i], active[j]]);
                nc += 1;
            }
        }
        let found = cands[..nc].iter().find_map(|&(k, c)| {
            let y = crate::linf::kkt_rows(p, &c[..k])?;
            restricted.iter().all(|&r| violation(r, &y) <= FEAS).then_some((y, k, c))
        });
        let (y, k, c) = found?;
        x = y;
        active = c;
        na = k;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Formulation, Penalty};
    use crate::instance::Instance;
    use crate::linf::build;
    use cv2x_rss_model::Position;
    use proptest::prelude::*;

    /// A deterministic generator in [0, 1).
    fn uniform(k: u64) -> impl FnMut() -> f64 {
        let mut r = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        move || {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            (r >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// 3–10 RSUs scattered in a square, ranges off by up to ±40 %.
    fn scattered(k: u64) -> Instance {
        let mut next = uniform(k);
        let n = 3 + (k % 8) as usize;
        let v = [next() - 0.5, next() - 0.5];
        let phi: Vec<[f64; 2]> = (0..n).map(|_| [2.0 * next() - 1.0, 2.0 * next() - 1.0]).collect();
        let beta2 = phi
            .iter()
            .map(|p| ((p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2)).max(1e-2) * (0.6 + 0.8 * next()))
            .collect();
        Instance { centre: Position::origin(), scale: 1.0, phi, beta2 }
    }

    /// The paper's road: 4–8 RSUs on two exactly straight lines (y = −1 and 15 m, every
    /// 30 m alternately), the vehicle on the carriageway, ranges off by up to ±40 %: the
    /// geometry of the flat optimal segments.
    fn road(k: u64) -> Instance {
        let mut next = uniform(k + 7_777);
        let n = 4 + (k % 5) as usize;
        let x0 = 60.0 * next();
        let phi: Vec<[f64; 2]> = (0..n).map(|i| [30.0 * i as f64, if i % 2 == 0 { -1.0 } else { 15.0 }]).collect();
        let v = [x0 + 30.0 * next() * (n - 1) as f64 / 2.0, 0.5 + 13.0 * next()];
        let beta2: Vec<f64> = phi
            .iter()
            .map(|p| ((p[0] - v[0]).powi(2) + (p[1] - v[1]).powi(2)).max(1.0) * (0.6 + 0.8 * next()))
            .collect();
        // Normalize as `Instance::from_readings` does (centroid, RMS scale).
        let c = phi.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / n as f64, a[1] + p[1] / n as f64]);
        let l2 = phi.iter().zip(&beta2).map(|(p, b)| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + b).sum::<f64>()
            / n as f64;
        let l = l2.sqrt();
        Instance {
            centre: Position::origin(),
            scale: 1.0,
            phi: phi.iter().map(|p| [(p[0] - c[0]) / l, (p[1] - c[1]) / l]).collect(),
            beta2: beta2.iter().map(|b| b / l2).collect(),
        }
    }

    fn clarabel(inst: &Instance, bound: Option<f64>) -> Vec<f64> {
        let key = crate::conic::ShapeKey {
            formulation: Formulation::SecondOrderCone,
            penalty: Penalty::LInf,
            readings: inst.len(),
            tie_break: bound.is_some(),
            tolerance_bits: 1e-10f64.to_bits(),
            max_iterations: 200,
        };
        crate::conic::solve_fresh(&crate::socp::build(inst, Penalty::LInf, bound), &key).unwrap().x
    }

    /// τ' − ‖θ'‖² as the estimator computes it (`Point::gap`).
    fn gap(v: &[f64; 4]) -> f64 {
        v[2] - (v[0] * v[0] + v[1] * v[1])
    }

    /// The value at v as the estimator computes it (from θ' and the gap).
    fn value(inst: &Instance, v: &[f64; 4]) -> f64 {
        let gap = gap(v);
        inst.ratio_bounds([v[0], v[1]], gap).into_iter().fold(1.0, f64::max)
    }

    /// Checks the exact optimum against Clarabel's on `inst`; whether it fired.
    fn check_first(inst: &Instance, what: &str) -> bool {
        let p = build::<5>(inst, None).unwrap();
        let Some(v) = solve(&p) else { return false };
        let c = clarabel(inst, None);
        let t = value(inst, &v);
        assert!(gap(&v) >= 0.0, "{what}: negative gap");
        assert!((t - v[3]).abs() <= 1e-11 * t, "{what}: value {t} vs claimed {}", v[3]);
        assert!((t - c[3]).abs() <= 1e-8 * c[3], "{what}: value {t} vs Clarabel {}", c[3]);
        true
    }

    #[test]
    fn the_exact_optimum_has_clarabels_value_on_scattered_rsus() {
        let mut fired = [0; 11];
        for k in 0..600 {
            let inst = scattered(k);
            fired[inst.len()] += usize::from(check_first(&inst, &format!("scattered {k}")));
        }
        // Every size is covered, and most snapshots are solved exactly.
        let total: usize = fired.iter().sum();
        assert!(fired[3..].iter().all(|&f| f >= 40) && total >= 540, "fired per N: {fired:?}");
    }

    #[test]
    fn the_exact_optimum_has_clarabels_value_on_the_road_with_flat_optima() {
        let (mut fired, mut positive_gap) = (0, 0);
        for k in 0..300 {
            let inst = road(k);
            if check_first(&inst, &format!("road {k}")) {
                fired += 1;
                let v = solve(&build::<5>(&inst, None).unwrap()).unwrap();
                positive_gap += usize::from(gap(&v) > 1e-9);
            }
        }
        assert!(fired >= 270 && positive_gap >= 10, "fired on {fired}, {positive_gap} with a positive gap");
    }

    #[test]
    fn a_zero_gap_optimum_is_clarabels_point() {
        // Unique and curved: Clarabel's point is accurate to ~√tolerance there.
        let mut compared = 0;
        for k in 0..300 {
            let inst = scattered(k);
            let Some(v) = solve(&build::<5>(&inst, None).unwrap()) else { continue };
            if gap(&v) > 0.0 {
                continue;
            }
            compared += 1;
            let c = clarabel(&inst, None);
            let d = ((v[0] - c[0]).powi(2) + (v[1] - c[1]).powi(2)).sqrt();
            assert!(d <= 1e-4, "instance {k}: {d} from Clarabel's point");
        }
        assert!(compared >= 100, "{compared} zero-gap optima");
    }

    #[test]
    fn the_exact_tie_break_point_is_clarabels() {
        let mut fired = 0;
        for k in 0..400 {
            let inst = if k % 2 == 0 { scattered(k) } else { road(k) };
            let c = clarabel(&inst, None);
            let bound = c[3] * (1.0 + 1e-9);
            let Some(v) = tie_break(&build::<6>(&inst, Some(bound)).unwrap()) else { continue };
            fired += 1;
            let c2 = clarabel(&inst, Some(bound));
            let d = ((v[0] - c2[0]).powi(2) + (v[1] - c2[1]).powi(2)).sqrt();
            assert!(d <= 1e-5, "instance {k}: maximizer {d} from Clarabel's tie-break point");
            assert!((v[3] - c2[5]).abs() <= 1e-7, "instance {k}: gap {} vs Clarabel {}", v[3], c2[5]);
            // Feasible for the tie-break program (value at most f̄).
            assert!(value(&inst, &v) <= bound * (1.0 + 1e-11), "instance {k}");
        }
        assert!(fired >= 380, "the tie-break QP was solved exactly on {fired} of 400");
    }

    #[test]
    fn exactly_collinear_rsus_are_left_to_the_interior_point_method_or_solved_with_the_right_value() {
        // All RSUs on one line: the across-line coordinate is unobservable.
        let phi = vec![[-1.0, 0.0], [-0.3, 0.0], [0.4, 0.0], [1.0, 0.0]];
        let beta2 = vec![0.5, 0.2, 0.3, 0.6];
        let inst = Instance { centre: Position::origin(), scale: 1.0, phi, beta2 };
        let _ = check_first(&inst, "collinear");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Invariants of a certified optimum: feasible with the value it claims, never
        /// above Eq. 9's objective at any position (Remark 4: the relaxation is a lower
        /// bound), and the interior-point method's value.
        #[test]
        fn a_certified_optimum_is_a_lower_bound_of_eq_9_and_the_ipm_value(
            pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, 0.05f64..1.5), 3..9),
            probe in (-2.0f64..2.0, -2.0f64..2.0),
        ) {
            let inst = Instance {
                centre: Position::origin(),
                scale: 1.0,
                phi: pts.iter().map(|p| [p.0, p.1]).collect(),
                beta2: pts.iter().map(|p| p.2).collect(),
            };
            let p = build::<5>(&inst, None).unwrap();
            if let Some(v) = solve(&p) {
                let t = value(&inst, &v);
                prop_assert!((t - v[3]).abs() <= 1e-11 * t);
                let eq9 = inst.ratio_residuals([probe.0, probe.1]).into_iter().fold(1.0, f64::max);
                prop_assert!(t <= eq9 * (1.0 + 1e-12), "value {} above Eq. 9's {} at {:?}", t, eq9, probe);
                let (out, x) = crate::linf::solve(&p, &crate::ipm::Settings::new(1e-10, 200));
                if out.status == clarabel::solver::SolverStatus::Solved {
                    prop_assert!((x[3] - t).abs() <= 1e-7 * t, "IPM {} vs exact {}", x[3], t);
                }
            }
        }
    }
}
