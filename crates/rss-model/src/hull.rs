//! The convex hull of RSU positions, and whether a point lies inside it.
//!
//! Outside the hull of the RSUs a snapshot's readings have a second, mirror solution (the
//! geometry of SPEC §3): the SDP fix's error there is not described by its local
//! Cramér–Rao bound. The sdp-coarse tests use the hull to split their instances, the
//! raw-RSS tracker to decide where its test against the snapshot fixes applies.

use crate::types::Position;

/// The convex hull of `points`, counter-clockwise from the lowest-x point, without
/// collinear points on its edges (Andrew's monotone chain, O(n log n)). Fewer than three
/// points, or all collinear, give fewer than three vertices.
pub fn convex_hull(points: &[Position]) -> Vec<Position> {
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let turns_left = |chain: &[Position], p: &Position| {
        let (a, b) = (chain[chain.len() - 2], chain[chain.len() - 1]);
        (b - a).perp(&(p - a)) > 0.0
    };
    let mut lower: Vec<Position> = Vec::new();
    for p in &pts {
        while lower.len() >= 2 && !turns_left(&lower, p) {
            lower.pop();
        }
        lower.push(*p);
    }
    let mut upper: Vec<Position> = Vec::new();
    for p in pts.iter().rev() {
        while upper.len() >= 2 && !turns_left(&upper, p) {
            upper.pop();
        }
        upper.push(*p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Whether `p` lies strictly inside the counter-clockwise convex polygon `hull` (as
/// [`convex_hull`] returns it); a hull of fewer than three vertices has no inside.
pub fn strictly_inside(hull: &[Position], p: &Position) -> bool {
    hull.len() >= 3
        && (0..hull.len()).all(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            (b - a).perp(&(p - a)) > 0.0
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_square_with_inner_and_edge_points_by_hand() {
        let points = [
            Position::new(0.0, 0.0),
            Position::new(10.0, 0.0),
            Position::new(10.0, 10.0),
            Position::new(0.0, 10.0),
            Position::new(5.0, 5.0),  // inside: not a vertex
            Position::new(5.0, 0.0),  // on an edge: not a vertex
            Position::new(10.0, 0.0), // a duplicate
        ];
        let hull = convex_hull(&points);
        let expected = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
        assert_eq!(hull, expected.map(|(x, y)| Position::new(x, y)).to_vec());
        assert!(strictly_inside(&hull, &Position::new(1.0, 9.0)));
        assert!(!strictly_inside(&hull, &Position::new(10.0, 4.0)), "the boundary is not inside");
        assert!(!strictly_inside(&hull, &Position::new(10.5, 5.0)));
        // The simulator's RSU rows end at x = 1980 (near) and 1970 (far): beyond, outside.
        let rows: Vec<Position> = (0..34)
            .map(|k| Position::new(60.0 * f64::from(k), -1.0))
            .chain((0..33).map(|k| Position::new(30.0 + 60.0 * f64::from(k), 15.0)))
            .collect();
        let hull = convex_hull(&rows);
        assert!(strictly_inside(&hull, &Position::new(1000.0, 1.75)));
        assert!(!strictly_inside(&hull, &Position::new(1990.0, 1.75)));
        assert!(!strictly_inside(&hull, &Position::new(2.0, 1.75)), "before the first far RSU's edge");
        // Collinear points have no inside.
        let line = [Position::new(0.0, 0.0), Position::new(5.0, 0.0), Position::new(10.0, 0.0)];
        assert!(convex_hull(&line).len() < 3);
        assert!(!strictly_inside(&convex_hull(&line), &Position::new(5.0, 0.0)));
    }

    proptest! {
        /// A strict convex combination of three non-collinear points of the set is
        /// inside the hull, every point of the set is not strictly inside, and every
        /// hull vertex is a point of the set.
        #[test]
        fn the_hull_contains_convex_combinations(
            raw in proptest::collection::vec((-100.0..100.0f64, -100.0..100.0f64), 3..12),
            w in (0.05..1.0f64, 0.05..1.0f64, 0.05..1.0f64),
        ) {
            let points: Vec<Position> = raw.iter().map(|&(x, y)| Position::new(x, y)).collect();
            let hull = convex_hull(&points);
            prop_assert!(hull.iter().all(|v| points.contains(v)));
            let (a, b, c) = (points[0], points[1], points[2]);
            let area = (b - a).perp(&(c - a));
            prop_assume!(area.abs() > 1.0);
            let s = w.0 + w.1 + w.2;
            let p = Position::from((a.coords * w.0 + b.coords * w.1 + c.coords * w.2) / s);
            prop_assert!(strictly_inside(&hull, &p), "{p} not inside {hull:?}");
            for q in &points {
                prop_assert!(!strictly_inside(&hull, q) || !hull.contains(q));
            }
        }
    }
}
