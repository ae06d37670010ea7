//! The lateral mirror of a track ([`crate::MirrorHypothesis`]): the reflection of a
//! Gaussian state across the line through two RSUs, and the choice of that line.
//!
//! # Why a reflection
//! A reflection across the line through RSUs a and b keeps the distance to both, so
//! their readings (Eq. 1) predict exactly the same at a position and at its image; only
//! the other readings tell the two apart. Beside an RSU row (the simulator's RSUs stand
//! 1 m off the road edge, 60 m apart per side) the two heard RSUs of the near row lie on
//! one line, the third heard RSU is across the road 30 m ahead or behind, and the image
//! of a vehicle 2.75 m from the row — 5.5 m away, beyond the row — changes that third
//! reading by about 1 dB against a σ of 2–6 dB. Without a map a Gaussian track can
//! settle on that image and hold it for tens of seconds (`docs/tracker.md`, "Without a
//! map: the mirror across the near RSU row").
//!
//! # The line
//! Of the lines through two of an epoch's RSUs whose reflection keeps the track's
//! **course** — the image's velocity $Tv$ within the track's own velocity uncertainty,
//! $(Tv - v)^\top P_v^{-1} (Tv - v) < 1$ (the start bank's merge distance: "the same"
//! velocity) — the one whose image of the position changes the **other** readings'
//! predicted means least, in units of their standard deviations:
//! $\min_{a<b} \sum_{i\ne a,b} (h_i(\mathbf x) - h_i(\mathbf x'))^2 / R_i$ — the image
//! the readings can least rule out.
//!
//! Why the course: a reflection fixes RSUs a and b for the whole reflected trajectory,
//! but an image whose course is turned (a line at an angle to the travel) drives off,
//! and within a second the other RSUs along the road rule it out; by one epoch's
//! readings alone such a diagonal line through a near and a far RSU is often the more
//! ambiguous one (at x = 15 m beside the layout above: 1.3 dB against the row's
//! 2.1 dB). The mirror that persists is the reflection across a line along the course —
//! the RSU row — which maps every RSU of that row, heard before and after, onto itself.
//!
//! # The reflected Gaussian
//! With $n$ the line's unit normal, the reflection is $p' = p - 2\,((p - a)\cdot n)\,n$,
//! linear part $T = I - 2nn^\top$ (symmetric, orthogonal, $T^2 = I$), applied to the
//! velocity as well (the image drives the mirrored course); the power offset is
//! unchanged. The covariance is $M P M^\top$ with $M$ acting as $T$ on $(x, y)$ and on
//! $(v_x, v_y)$.
#![allow(non_snake_case)]

use std::collections::BTreeMap;

use cv2x_rss_model::{Observation, Position, Result, RsuId};
use nalgebra::{Matrix2, SMatrix, Vector2};

use crate::filter::Gaussian;
use crate::model::linearise;

/// A reflection keeps the course when the image's velocity lies within this squared
/// Mahalanobis distance of the track's (the start bank's merge distance: closer is the
/// same velocity).
const COURSE_MAHALANOBIS2: f64 = 1.0;

/// A line through two RSUs, by their ids and positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// The two RSUs' ids, the smaller first.
    pub rsus: (RsuId, RsuId),
    /// A point of the line (the first RSU's position).
    pub point: Position,
    /// The line's unit normal.
    pub normal: Vector2<f64>,
}

impl Line {
    /// The line through `a` and `b` (ids `ia`, `ib`), or `None` when they coincide.
    pub fn through(ia: RsuId, a: Position, ib: RsuId, b: Position) -> Option<Self> {
        let d = b - a;
        let len = d.norm();
        if !(len.is_finite() && len > 0.0) {
            return None;
        }
        let rsus = if ia <= ib { (ia, ib) } else { (ib, ia) };
        Some(Line { rsus, point: a, normal: Vector2::new(-d.y / len, d.x / len) })
    }

    /// The image of `p` across the line.
    pub fn reflect(&self, p: &Position) -> Position {
        p - self.normal * (2.0 * (p - self.point).dot(&self.normal))
    }

    /// The reflection's linear part $T = I - 2nn^\top$.
    pub fn linear_part(&self) -> Matrix2<f64> {
        Matrix2::identity() - self.normal * self.normal.transpose() * 2.0
    }

    /// The image of a `D`-state Gaussian (`[x, vₓ, y, v_y(, b)]`): position reflected,
    /// velocity by the linear part, the offset unchanged; covariance $M P M^\top$.
    pub fn reflect_gaussian<const D: usize>(&self, g: &Gaussian<D>) -> Gaussian<D> {
        let T = self.linear_part();
        let mut M = SMatrix::<f64, D, D>::identity();
        for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            // Position rows/columns 0 and 2, velocity 1 and 3.
            M[(2 * r, 2 * c)] = T[(r, c)];
            M[(2 * r + 1, 2 * c + 1)] = T[(r, c)];
        }
        let p = self.reflect(&g.position());
        let mut x = M * g.x;
        x[0] = p.x;
        x[2] = p.y;
        let P = M * g.P * M.transpose();
        Gaussian { x, P: (P + P.transpose()) * 0.5 }
    }
}

/// The line of `readings`' RSUs that keeps the course of `g` and whose image of its
/// position the other readings can least rule out (module docs), with that cost
/// $\sum_{i\ne a,b} (h_i(\mathbf x) - h_i(\mathbf x'))^2 / R_i$; `None` with fewer than
/// three distinct RSU positions (two RSUs leave every image unobserved), when no line
/// keeps the course, or when the velocity covariance is not positive definite.
///
/// # Errors
/// As [`linearise`] (σ = 0).
pub fn most_ambiguous_line<const D: usize>(
    g: &Gaussian<D>,
    readings: &[Observation],
    gamma_std_errors: &BTreeMap<RsuId, f64>,
) -> Result<Option<(Line, f64)>> {
    let x = &g.x;
    let p = Position::new(x[0], x[2]);
    let v = Vector2::new(x[1], x[3]);
    let Some(pv) = crate::filter::positive_definite(&Matrix2::new(g.P[(1, 1)], g.P[(1, 3)], g.P[(3, 1)], g.P[(3, 3)]))
    else {
        return Ok(None);
    };
    let mut best: Option<(Line, f64)> = None;
    for (i, a) in readings.iter().enumerate() {
        for b in &readings[i + 1..] {
            let Some(line) = Line::through(a.rsu, a.rsu_position, b.rsu, b.rsu_position) else { continue };
            let dv = line.linear_part() * v - v;
            if dv.dot(&pv.solve(&dv)) >= COURSE_MAHALANOBIS2 {
                continue;
            }
            let image = line.reflect(&p);
            let mut xi = *x;
            xi[0] = image.x;
            xi[2] = image.y;
            let mut cost = 0.0;
            let mut others = 0;
            for o in readings {
                if o.rsu_position == a.rsu_position || o.rsu_position == b.rsu_position {
                    continue;
                }
                others += 1;
                let se = gamma_std_errors.get(&o.rsu).copied();
                let (here, there) = (linearise(x, o, se)?, linearise(&xi, o, se)?);
                let d = here.mean_dbm - there.mean_dbm;
                cost += d * d / here.variance_db2;
            }
            if others > 0 && best.is_none_or(|(_, c)| cost < c) {
                best = Some((line, cost));
            }
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use cv2x_rss_model::LogDistance;
    use nalgebra::SVector;

    #[test]
    fn a_point_is_reflected_across_a_line_through_two_rsus_by_hand() {
        // The row y = −1: (3, 1.75) ↦ (3, −3.75).
        let row =
            Line::through(RsuId::from(7), Position::new(0.0, -1.0), RsuId::from(2), Position::new(60.0, -1.0)).unwrap();
        assert_eq!(row.rsus, (RsuId::from(2), RsuId::from(7)));
        let q = row.reflect(&Position::new(3.0, 1.75));
        assert_abs_diff_eq!(q.x, 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(q.y, -3.75, epsilon = 1e-12);
        // The diagonal y = x through (0, 0) and (2, 2): (3, 1) ↦ (1, 3); T swaps x and y.
        let diag =
            Line::through(RsuId::from(0), Position::new(0.0, 0.0), RsuId::from(1), Position::new(2.0, 2.0)).unwrap();
        let q = diag.reflect(&Position::new(3.0, 1.0));
        assert_abs_diff_eq!(q.x, 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(q.y, 3.0, epsilon = 1e-12);
        let t = diag.linear_part();
        assert_abs_diff_eq!(t, Matrix2::new(0.0, 1.0, 1.0, 0.0), epsilon = 1e-12);
        assert!(
            Line::through(RsuId::from(0), Position::new(1.0, 1.0), RsuId::from(1), Position::new(1.0, 1.0)).is_none()
        );
    }

    #[test]
    fn the_reflected_gaussian_mirrors_position_velocity_and_covariance_and_keeps_the_offset() {
        // Across y = x: x ↔ y and vₓ ↔ v_y, so P's blocks swap accordingly (by hand).
        let diag =
            Line::through(RsuId::from(0), Position::new(0.0, 0.0), RsuId::from(1), Position::new(5.0, 5.0)).unwrap();
        let x = SVector::<f64, 5>::new(3.0, 20.0, 1.0, -0.5, 1.5);
        let mut P = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::<f64, 5>::new(4.0, 9.0, 1.0, 0.25, 2.0));
        P[(0, 2)] = 0.5;
        P[(2, 0)] = 0.5;
        P[(0, 4)] = 0.3;
        P[(4, 0)] = 0.3;
        let g = diag.reflect_gaussian(&Gaussian { x, P });
        assert_abs_diff_eq!(g.x, SVector::<f64, 5>::new(1.0, -0.5, 3.0, 20.0, 1.5), epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(0, 0)], 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(2, 2)], 4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(1, 1)], 0.25, epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(3, 3)], 9.0, epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(0, 2)], 0.5, epsilon = 1e-12);
        // The position–offset covariance follows the position: x's moves to y.
        assert_abs_diff_eq!(g.P[(2, 4)], 0.3, epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(0, 4)], 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(g.P[(4, 4)], 2.0, epsilon = 1e-12);
        // Twice is the identity.
        let back = diag.reflect_gaussian(&g);
        assert_abs_diff_eq!(back.x, x, epsilon = 1e-12);
        assert_abs_diff_eq!(back.P, P, epsilon = 1e-12);
    }

    fn moving(x: f64, y: f64, vx: f64, vy: f64) -> Gaussian<4> {
        let P = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(0.5, 1.0, 0.5, 0.1));
        Gaussian { x: SVector::<f64, 4>::new(x, vx, y, vy), P }
    }

    #[test]
    fn the_most_ambiguous_line_is_the_near_row_beside_it() {
        // The simulator's geometry: near row y = −1 (x = 0, 60), far row y = 15 (x = 30);
        // a vehicle at (15, 1.75) hears all three.
        let m = LogDistance::new(-25.0, 2.7, 1.0, 2.0).unwrap();
        let truth = Position::new(15.0, 1.75);
        let rsus = [(0, Position::new(0.0, -1.0)), (1, Position::new(30.0, 15.0)), (2, Position::new(60.0, -1.0))];
        let readings: Vec<Observation> = rsus
            .iter()
            .map(|&(i, q)| Observation {
                rsu: RsuId::from(i),
                rsu_position: q,
                rssi_dbm: m.mean_rssi_dbm(nalgebra::distance(&truth, &q)),
                path_loss: m,
            })
            .collect();
        let g = moving(truth.x, truth.y, 27.0, 0.0);
        let (line, cost) = most_ambiguous_line(&g, &readings, &BTreeMap::new()).unwrap().unwrap();
        assert_eq!(line.rsus, (RsuId::from(0), RsuId::from(2)));
        // By hand: the image (15, −3.75) is 15² + 18.75² away from the far RSU against
        // 15² + 13.25², so the far reading changes by 27 log10(√(576.5625/400.5625)) dB.
        let d = 27.0 * (576.5625f64 / 400.5625).sqrt().log10();
        assert_abs_diff_eq!(cost, d * d / 4.0, epsilon = 1e-9);
        // The diagonal through the near RSU at x = 0 and the far one is more ambiguous by
        // this epoch alone (by hand: its image (10.64, 9.92) changes the reading of the
        // RSU at x = 60 by less), but it turns the course by 2·28°: not a candidate.
        let diagonal = Line::through(RsuId::from(0), rsus[0].1, RsuId::from(1), rsus[1].1).unwrap();
        let image = diagonal.reflect(&truth);
        let far = Position::new(60.0, -1.0);
        let d_diag = 27.0 * (nalgebra::distance(&image, &far) / nalgebra::distance(&truth, &far)).log10();
        assert!(d_diag.abs() < d, "{d_diag} dB against {d} dB");
        // A vehicle not moving keeps every course: then the diagonal is chosen.
        let (still, c) =
            most_ambiguous_line(&moving(truth.x, truth.y, 0.0, 0.0), &readings, &BTreeMap::new()).unwrap().unwrap();
        assert_eq!(still.rsus, (RsuId::from(0), RsuId::from(1)));
        assert_abs_diff_eq!(c, d_diag * d_diag / 4.0, epsilon = 1e-9);
        // Two readings leave no third to compare.
        assert!(most_ambiguous_line(&g, &readings[..2], &BTreeMap::new()).unwrap().is_none());
    }
}
