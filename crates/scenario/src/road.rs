//! The road and its roadside units: the paper's two-way four-lane segment (§II-A, §IV-A,
//! Table II) and a precomputed spatial index for "which RSUs does the vehicle hear".
//!
//! # Frame
//! `x` runs along the road from its start (`x = 0`) to its end (`x = length_m`); `y` runs
//! across it, from the **right edge of the studied direction** (`y = 0`) to the opposite
//! edge (`y = width = lanes × lane_width_m`, the paper's dr3 = 14 m). The studied
//! direction drives towards `+x`, so with right-hand traffic its right lane is lane 0
//! (centre `y = 1.75 m`) and its left lane is lane 1 (`y = 5.25 m`); lanes 2 and 3 carry
//! the opposite direction. RSUs stand `rsu_edge_offset_m` (dr2) outside both edges, at
//! `y = −dr2` and `y = width + dr2`.
//!
//! # Staggered or aligned
//! The paper says only that the RSUs of both sides share dr1, dr2 and dr3. The default
//! here is **staggered**: side 0 at `x = 0, dr1, 2·dr1, …`, side 1 at `x = dr1/2, 3·dr1/2, …`.
//! We compared the two with the Cramér–Rao bound `sqrt(tr F⁻¹)` of a fix from the N = 3
//! nearest RSUs (SPEC §2; σ = 2 dB, γ = 2.7), sampled every 0.1 m along x ∈ [300, 420] m:
//!
//! | layout | lane | RMS bound | worst | lateral | longitudinal |
//! |---|---|---|---|---|---|
//! | staggered | 0 (right) | 6.94 m | 9.90 m | 3.55 m | 5.97 m |
//! | aligned   | 0 (right) | 7.79 m | 15.37 m | 2.87 m | 7.24 m |
//! | staggered | 1 (left)  | 7.69 m | 12.32 m | 4.40 m | 6.30 m |
//! | aligned   | 1 (left)  | 7.35 m | 14.12 m | 3.03 m | 6.69 m |
//!
//! In the default lane staggering gives the lower bound and a much lower worst case (no
//! stretch of road where the three nearest RSUs degenerate); aligned RSUs give the lower
//! *lateral* bound, so `layout = "aligned"` is offered for comparison.

use cv2x_rss_model::{Position, Rsu, RsuId};

use crate::error::{Error, Result};

/// How the RSUs of the two sides are placed relative to each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RsuLayout {
    /// The far side is shifted by half a spacing (the default, see the module docs).
    #[default]
    Staggered,
    /// Both sides at the same `x` positions (RSUs face each other across the road).
    Aligned,
}

/// An RSU given explicitly in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RsuSpec {
    /// Its identifier.
    pub id: u32,
    /// Along-road coordinate (m).
    pub x: f64,
    /// Across-road coordinate (m).
    pub y: f64,
}

/// The road segment and its RSU deployment (Table II defaults).
///
/// # Units
/// All lengths in metres.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadConfig {
    /// Length of the segment (§IV-A: 2000 m).
    pub length_m: f64,
    /// Number of lanes, both directions together (§IV-A: two-way four-lane).
    pub lanes: u32,
    /// Lane width (§IV-A: 3.5 m). The road width dr3 is `lanes × lane_width_m` (14 m).
    pub lane_width_m: f64,
    /// Spacing between consecutive RSUs on one side, dr1 (Table II: 60 m).
    pub rsu_spacing_m: f64,
    /// Distance of the RSUs from the road edge, dr2 (Table II: 1 m).
    pub rsu_edge_offset_m: f64,
    /// Relative placement of the two sides.
    pub layout: RsuLayout,
    /// An explicit RSU list; when non-empty it replaces the generated grid (and the
    /// spacing, offset and layout are ignored).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rsus: Vec<RsuSpec>,
}

impl Default for RoadConfig {
    fn default() -> Self {
        RoadConfig {
            length_m: 2000.0,
            lanes: 4,
            lane_width_m: 3.5,
            rsu_spacing_m: 60.0,
            rsu_edge_offset_m: 1.0,
            layout: RsuLayout::Staggered,
            rsus: Vec::new(),
        }
    }
}

impl RoadConfig {
    /// The road width dr3 (m).
    pub fn width_m(&self) -> f64 {
        f64::from(self.lanes) * self.lane_width_m
    }

    /// The `y` of the centre of lane `lane` (0 = right lane of the studied direction).
    pub fn lane_center_y(&self, lane: u32) -> f64 {
        (f64::from(lane) + 0.5) * self.lane_width_m
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming the field.
    pub fn validate(&self) -> Result<()> {
        positive("road.length_m", self.length_m)?;
        positive("road.lane_width_m", self.lane_width_m)?;
        if self.lanes == 0 {
            return Err(Error::invalid("road.lanes", 0.0, "the road needs at least one lane"));
        }
        if self.rsus.is_empty() {
            positive("road.rsu_spacing_m", self.rsu_spacing_m)?;
            non_negative("road.rsu_edge_offset_m", self.rsu_edge_offset_m)?;
        } else {
            if self.rsus.len() < 3 {
                return Err(Error::invalid(
                    "road.rsus",
                    self.rsus.len() as f64,
                    "an explicit RSU list needs at least three RSUs",
                ));
            }
            let mut ids: Vec<u32> = self.rsus.iter().map(|r| r.id).collect();
            ids.sort_unstable();
            if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
                return Err(Error::invalid("road.rsus.id", f64::from(w[0]), "duplicate RSU id"));
            }
            for r in &self.rsus {
                finite("road.rsus.x", r.x)?;
                finite("road.rsus.y", r.y)?;
            }
        }
        Ok(())
    }

    /// The RSUs, sorted by id: the explicit list, or the generated grid (ids in order of
    /// increasing `x`, side 0 before side 1 at equal `x`).
    pub fn rsus(&self) -> Vec<Rsu> {
        let mut out: Vec<Rsu> = if self.rsus.is_empty() {
            self.grid()
        } else {
            self.rsus.iter().map(|r| Rsu { id: RsuId::from(r.id), position: Position::new(r.x, r.y) }).collect()
        };
        out.sort_by_key(|r| r.id);
        out
    }

    fn grid(&self) -> Vec<Rsu> {
        let near_y = -self.rsu_edge_offset_m;
        let far_y = self.width_m() + self.rsu_edge_offset_m;
        let shift = match self.layout {
            RsuLayout::Staggered => 0.5 * self.rsu_spacing_m,
            RsuLayout::Aligned => 0.0,
        };
        // Integer steps (not repeated addition) so positions are exact multiples.
        let mut points: Vec<(f64, u8, f64)> = Vec::new();
        for (side, y, x0) in [(0u8, near_y, 0.0), (1u8, far_y, shift)] {
            let mut k = 0u32;
            loop {
                let x = x0 + f64::from(k) * self.rsu_spacing_m;
                if x > self.length_m + 1e-9 {
                    break;
                }
                points.push((x, side, y));
                k += 1;
            }
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        points
            .into_iter()
            .enumerate()
            .map(|(i, (x, _, y))| Rsu { id: RsuId::from(i as u32), position: Position::new(x, y) })
            .collect()
    }
}

/// Which RSUs a vehicle hears: the `nearest` N (by true distance), those within `range_m`,
/// or the N nearest among those within range when both are set.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HearingConfig {
    /// N, the number of hearable RSUs (Table II: 3). At least 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nearest: Option<u32>,
    /// Communication range (m) of the OBU (Fig. 8b: 60–300 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_m: Option<f64>,
}

impl Default for HearingConfig {
    fn default() -> Self {
        HearingConfig { nearest: Some(3), range_m: None }
    }
}

impl HearingConfig {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) for N < 3, a non-positive range, or neither set.
    pub fn validate(&self) -> Result<()> {
        if let Some(n) = self.nearest.filter(|&n| n < 3) {
            return Err(Error::invalid(
                "hearing.nearest",
                f64::from(n),
                "a 2-D fix needs at least N = 3 hearable RSUs",
            ));
        }
        if let Some(r) = self.range_m {
            positive("hearing.range_m", r)?;
        }
        if self.nearest.is_none() && self.range_m.is_none() {
            return Err(Error::invalid("hearing.nearest", f64::NAN, "set `nearest`, `range_m`, or both"));
        }
        Ok(())
    }
}

/// RSUs sorted by `x`, for fast "N nearest / within range" queries along a road.
///
/// A query binary-searches the vehicle's `x` and widens a window to both sides until the
/// next candidate's `|Δx|` alone exceeds the worst distance kept: O(log R + N) per query.
#[derive(Debug, Clone)]
pub struct RsuIndex {
    /// (x, y, index into the RSU slice the index was built from), sorted by x.
    by_x: Vec<(f64, f64, usize)>,
}

impl RsuIndex {
    /// Builds the index of `rsus` (indices refer to this slice).
    pub fn new(rsus: &[Rsu]) -> Self {
        let mut by_x: Vec<(f64, f64, usize)> =
            rsus.iter().enumerate().map(|(i, r)| (r.position.x, r.position.y, i)).collect();
        by_x.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
        RsuIndex { by_x }
    }

    /// Fills `out` with `(squared distance, rsu index)` of the heard RSUs, sorted by
    /// increasing distance, ties broken by index (so by RSU id when built from an
    /// id-sorted slice). `nearest = None` keeps every RSU within `range_m`.
    pub fn heard(&self, p: Position, nearest: Option<usize>, range_m: Option<f64>, out: &mut Vec<(f64, usize)>) {
        out.clear();
        let limit = nearest.unwrap_or(usize::MAX);
        if limit == 0 || self.by_x.is_empty() {
            return;
        }
        let range2 = range_m.map_or(f64::INFINITY, |r| r * r);
        let start = self.by_x.partition_point(|e| e.0 < p.x);
        let (mut lo, mut hi) = (start, start); // candidates: by_x[lo-1] leftwards, by_x[hi] rightwards
        loop {
            // Worst squared distance we still need to beat.
            let bound = if out.len() == limit { out[out.len() - 1].0 } else { range2 };
            let left = (lo > 0).then(|| self.by_x[lo - 1]);
            let right = self.by_x.get(hi).copied();
            let dl = left.map_or(f64::INFINITY, |e| (e.0 - p.x).powi(2));
            let dr = right.map_or(f64::INFINITY, |e| (e.0 - p.x).powi(2));
            if dl.min(dr) > bound {
                break;
            }
            let e = if dl <= dr {
                lo -= 1;
                self.by_x[lo]
            } else {
                hi += 1;
                self.by_x[hi - 1]
            };
            let d2 = (e.0 - p.x).powi(2) + (e.1 - p.y).powi(2);
            if d2 > range2 {
                continue;
            }
            let key = (d2, e.2);
            if out.len() == limit {
                let worst = out[out.len() - 1];
                if key.0 > worst.0 || (key.0.total_cmp(&worst.0).is_eq() && key.1 > worst.1) {
                    continue;
                }
                out.pop();
            }
            let at = out.partition_point(|o| o.0 < key.0 || (o.0.total_cmp(&key.0).is_eq() && o.1 < key.1));
            out.insert(at, key);
        }
    }
}

pub(crate) fn finite(name: &'static str, v: f64) -> Result<()> {
    if v.is_finite() { Ok(()) } else { Err(Error::invalid(name, v, "must be a finite number")) }
}

pub(crate) fn positive(name: &'static str, v: f64) -> Result<()> {
    finite(name, v)?;
    if v > 0.0 { Ok(()) } else { Err(Error::invalid(name, v, "must be positive")) }
}

pub(crate) fn non_negative(name: &'static str, v: f64) -> Result<()> {
    finite(name, v)?;
    if v >= 0.0 { Ok(()) } else { Err(Error::invalid(name, v, "cannot be negative")) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn table_ii_road_has_staggered_rsus_one_metre_outside_both_edges() {
        let road = RoadConfig::default();
        assert!((road.width_m() - 14.0).abs() < 1e-12);
        let rsus = road.rsus();
        // Side 0: 0, 60, …, 1980 (34 RSUs); side 1: 30, 90, …, 1950 (33 RSUs; 2010 > 2000).
        assert_eq!(rsus.len(), 34 + 33);
        assert_eq!(rsus[0].position, Position::new(0.0, -1.0));
        assert_eq!(rsus[1].position, Position::new(30.0, 15.0));
        assert_eq!(rsus[2].position, Position::new(60.0, -1.0));
        assert!(rsus.iter().all(|r| (r.position.y + 1.0).abs() < 1e-12 || (r.position.y - 15.0).abs() < 1e-12));
    }

    #[test]
    fn aligned_layout_puts_both_sides_at_the_same_x() {
        let road = RoadConfig { layout: RsuLayout::Aligned, length_m: 120.0, ..RoadConfig::default() };
        let p: Vec<(f64, f64)> = road.rsus().iter().map(|r| (r.position.x, r.position.y)).collect();
        assert_eq!(p, vec![(0.0, -1.0), (0.0, 15.0), (60.0, -1.0), (60.0, 15.0), (120.0, -1.0), (120.0, 15.0)]);
    }

    #[test]
    fn lane_centres_follow_the_documented_frame() {
        let road = RoadConfig::default();
        assert!((road.lane_center_y(0) - 1.75).abs() < 1e-12);
        assert!((road.lane_center_y(1) - 5.25).abs() < 1e-12);
        assert!((road.lane_center_y(3) - 12.25).abs() < 1e-12);
    }

    #[test]
    fn bad_road_parameters_are_named() {
        let bad = RoadConfig { rsu_spacing_m: -60.0, ..RoadConfig::default() };
        assert!(matches!(
            bad.validate(),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "road.rsu_spacing_m", .. }))
        ));
        let bad = RoadConfig { length_m: f64::NAN, ..RoadConfig::default() };
        assert!(matches!(
            bad.validate(),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "road.length_m", .. }))
        ));
        let dup = RoadConfig {
            rsus: vec![
                RsuSpec { id: 1, x: 0.0, y: 0.0 },
                RsuSpec { id: 1, x: 1.0, y: 0.0 },
                RsuSpec { id: 2, x: 2.0, y: 0.0 },
            ],
            ..RoadConfig::default()
        };
        assert!(matches!(
            dup.validate(),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "road.rsus.id", .. }))
        ));
        let few = HearingConfig { nearest: Some(2), range_m: None };
        assert!(matches!(
            few.validate(),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "hearing.nearest", .. }))
        ));
    }

    #[test]
    fn nearest_three_at_mid_span_are_the_enclosing_triangle() {
        let rsus = RoadConfig { length_m: 300.0, ..RoadConfig::default() }.rsus();
        let index = RsuIndex::new(&rsus);
        let mut out = Vec::new();
        index.heard(Position::new(90.0, 1.75), Some(3), None, &mut out);
        let ids: Vec<u32> = out.iter().map(|&(_, i)| rsus[i].id.as_number().unwrap()).collect();
        // (90, 15) is the far-side RSU opposite; (60, -1) and (120, -1) are tied: both kept.
        assert_eq!(ids, vec![3, 2, 4]);
    }

    fn brute_force(rsus: &[Rsu], p: Position, n: Option<usize>, r: Option<f64>) -> Vec<(f64, usize)> {
        let mut all: Vec<(f64, usize)> = rsus
            .iter()
            .enumerate()
            .map(|(i, q)| ((q.position.x - p.x).powi(2) + (q.position.y - p.y).powi(2), i))
            .filter(|&(d2, _)| r.is_none_or(|r| d2 <= r * r))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(n.unwrap_or(usize::MAX));
        all
    }

    proptest! {
        #[test]
        fn index_agrees_with_brute_force(
            x in -100.0f64..2100.0, y in -5.0f64..20.0, n in 1usize..8,
            range in proptest::option::of(10.0f64..400.0), spacing in 20.0f64..200.0,
        ) {
            let rsus = RoadConfig { rsu_spacing_m: spacing, ..RoadConfig::default() }.rsus();
            let index = RsuIndex::new(&rsus);
            let mut out = Vec::new();
            let p = Position::new(x, y);
            for nearest in [Some(n), None] {
                if nearest.is_none() && range.is_none() { continue; }
                index.heard(p, nearest, range, &mut out);
                prop_assert_eq!(&out, &brute_force(&rsus, p, nearest, range));
            }
        }
    }
}
