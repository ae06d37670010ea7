//! Vehicle trajectories: constant speed in a lane, the lane changes of Fig. 7, and the
//! fixed vehicle–RSU geometries of Fig. 6.
//!
//! Positions are in the road frame of [`crate::road`] (x along the road, y across it from
//! the right edge of the studied direction). Moving vehicles drive towards `+x` from
//! `x = 0` to the end of the road at a constant along-road speed.
//!
//! # Lane change (Fig. 7)
//! Between `start_x_m` and `end_x_m` (400 m and 580 m in the paper) the lateral position
//! follows a raised-cosine profile in the along-road coordinate,
//! $y(x) = y_a + (y_b - y_a)\,\tfrac{1 - \cos(\pi s)}{2}$, $s = (x - x_0)/(x_1 - x_0)$:
//! position and lateral velocity are continuous and the lateral velocity is zero at both
//! ends (peak $\pi\,\Delta y / (2 (x_1 - x_0))$ times the speed, 0.85 m/s at 100 km/h).
//!
//! # Fig. 6 geometries
//! The three RSUs are the ones nearest to the road's midpoint `(length/2, width/2)`
//! (ties by id); the vehicle stands still and hears exactly these three. With the
//! default road (staggered, 60 m) they are (960, −1), (1020, −1) and (990, 15), and:
//!
//! | location | rule | default position |
//! |---|---|---|
//! | `centroid` | the triangle's centroid | (990, 4.333) |
//! | `near_rsu` | 2.75 m from the RSU alone on its side, towards the centroid (inside the hull, 32.8 m from the other two) | (990, 12.25) |
//! | `outside_hull` | in lane 0, half the triangle's x-extent beyond its last RSU | (1050, 1.75) |

use cv2x_rss_model::{Position, Rsu};

use crate::error::{Error, Result};
use crate::road::{RoadConfig, RsuIndex, positive};

/// Metres per second in one km/h.
pub const KMH_TO_MS: f64 = 1.0 / 3.6;

/// Which of the three Fig. 6 locations a static vehicle takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GeometryLocation {
    /// Location (i): near the centroid of the triangle formed by the three RSUs.
    Centroid,
    /// Location (ii): near one RSU, far from the other two.
    NearRsu,
    /// Location (iii): outside the convex hull of the three RSUs.
    OutsideHull,
}

/// How the vehicle(s) move.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Trajectory {
    /// Constant speed along one lane over the whole road (Fig. 7a; the default).
    Straight {
        /// Lane index (0 = right lane of the studied direction).
        #[serde(default)]
        lane: u32,
        /// Along-road speed (km/h; Table II: 25).
        speed_kmh: f64,
    },
    /// Constant speed with one lane change (Fig. 7b: lane 0 → 1; Fig. 7c: lane 1 → 0).
    LaneChange {
        /// Lane before the manoeuvre.
        from_lane: u32,
        /// Lane after it.
        to_lane: u32,
        /// Where the manoeuvre starts (m; the paper: 400).
        #[serde(default = "default_change_start")]
        start_x_m: f64,
        /// Where it ends (m; the paper: 580).
        #[serde(default = "default_change_end")]
        end_x_m: f64,
        /// Along-road speed (km/h).
        speed_kmh: f64,
    },
    /// A vehicle standing still at a given point.
    Static {
        /// Along-road coordinate (m).
        x_m: f64,
        /// Across-road coordinate (m).
        y_m: f64,
        /// How long it is observed (s).
        duration_s: f64,
    },
    /// A vehicle standing still at one of the Fig. 6 locations, hearing exactly the three
    /// RSUs of the triangle (see the module docs).
    Geometry {
        /// Which location.
        location: GeometryLocation,
        /// How long it is observed (s).
        duration_s: f64,
    },
}

fn default_change_start() -> f64 {
    400.0
}

fn default_change_end() -> f64 {
    580.0
}

impl Default for Trajectory {
    fn default() -> Self {
        Trajectory::Straight { lane: 0, speed_kmh: 25.0 }
    }
}

impl Trajectory {
    /// Fig. 7a: the right lane at `speed_kmh`.
    pub fn straight(speed_kmh: f64) -> Self {
        Trajectory::Straight { lane: 0, speed_kmh }
    }

    /// Fig. 7b: right lane → left lane between 400 m and 580 m.
    pub fn right_to_left(speed_kmh: f64) -> Self {
        Trajectory::LaneChange { from_lane: 0, to_lane: 1, start_x_m: 400.0, end_x_m: 580.0, speed_kmh }
    }

    /// Fig. 7c: left lane → right lane between 400 m and 580 m.
    pub fn left_to_right(speed_kmh: f64) -> Self {
        Trajectory::LaneChange { from_lane: 1, to_lane: 0, start_x_m: 400.0, end_x_m: 580.0, speed_kmh }
    }

    /// The along-road speed (km/h), `None` for a static vehicle.
    pub fn speed_kmh(&self) -> Option<f64> {
        match *self {
            Trajectory::Straight { speed_kmh, .. } | Trajectory::LaneChange { speed_kmh, .. } => Some(speed_kmh),
            Trajectory::Static { .. } | Trajectory::Geometry { .. } => None,
        }
    }

    /// The same trajectory at another speed.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`trajectory.speed_kmh`) for a speed outside (0, 500] km/h or a
    /// static trajectory.
    pub fn with_speed_kmh(self, v: f64) -> Result<Self> {
        speed(v)?;
        match self {
            Trajectory::Straight { lane, .. } => Ok(Trajectory::Straight { lane, speed_kmh: v }),
            Trajectory::LaneChange { from_lane, to_lane, start_x_m, end_x_m, .. } => {
                Ok(Trajectory::LaneChange { from_lane, to_lane, start_x_m, end_x_m, speed_kmh: v })
            }
            Trajectory::Static { .. } | Trajectory::Geometry { .. } => {
                Err(Error::invalid("trajectory.speed_kmh", v, "a static trajectory has no speed"))
            }
        }
    }

    /// Checks the trajectory against the road.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming the field.
    pub fn validate(&self, road: &RoadConfig) -> Result<()> {
        let lane_ok = |name: &'static str, lane: u32| {
            if lane < road.lanes {
                Ok(())
            } else {
                Err(Error::invalid(name, f64::from(lane), "no such lane on this road (lanes are numbered from 0)"))
            }
        };
        match *self {
            Trajectory::Straight { lane, speed_kmh } => {
                lane_ok("trajectory.lane", lane)?;
                speed(speed_kmh)
            }
            Trajectory::LaneChange { from_lane, to_lane, start_x_m, end_x_m, speed_kmh } => {
                lane_ok("trajectory.from_lane", from_lane)?;
                lane_ok("trajectory.to_lane", to_lane)?;
                speed(speed_kmh)?;
                crate::road::non_negative("trajectory.start_x_m", start_x_m)?;
                crate::road::finite("trajectory.end_x_m", end_x_m)?;
                if end_x_m <= start_x_m {
                    return Err(Error::invalid("trajectory.end_x_m", end_x_m, "must be greater than start_x_m"));
                }
                if end_x_m > road.length_m {
                    return Err(Error::invalid("trajectory.end_x_m", end_x_m, "the lane change must end on the road"));
                }
                Ok(())
            }
            Trajectory::Static { x_m, y_m, duration_s } => {
                crate::road::finite("trajectory.x_m", x_m)?;
                crate::road::finite("trajectory.y_m", y_m)?;
                positive("trajectory.duration_s", duration_s)
            }
            Trajectory::Geometry { duration_s, .. } => positive("trajectory.duration_s", duration_s),
        }
    }

    /// Resolves the trajectory on a road with the given RSUs.
    ///
    /// # Errors
    /// As [`Trajectory::validate`]; a geometry needs at least three RSUs.
    pub fn plan(&self, road: &RoadConfig, rsus: &[Rsu]) -> Result<Plan> {
        self.validate(road)?;
        Ok(match *self {
            Trajectory::Straight { lane, speed_kmh } => {
                let y = road.lane_center_y(lane);
                Plan {
                    motion: Motion::Moving { speed_ms: speed_kmh * KMH_TO_MS, y_a: y, y_b: y, x0: 0.0, x1: 1.0 },
                    duration_s: road.length_m / (speed_kmh * KMH_TO_MS),
                    fixed_rsus: None,
                }
            }
            Trajectory::LaneChange { from_lane, to_lane, start_x_m, end_x_m, speed_kmh } => Plan {
                motion: Motion::Moving {
                    speed_ms: speed_kmh * KMH_TO_MS,
                    y_a: road.lane_center_y(from_lane),
                    y_b: road.lane_center_y(to_lane),
                    x0: start_x_m,
                    x1: end_x_m,
                },
                duration_s: road.length_m / (speed_kmh * KMH_TO_MS),
                fixed_rsus: None,
            },
            Trajectory::Static { x_m, y_m, duration_s } => {
                Plan { motion: Motion::Still(Position::new(x_m, y_m)), duration_s, fixed_rsus: None }
            }
            Trajectory::Geometry { location, duration_s } => {
                let tri = geometry_triangle(road, rsus)?;
                let p = geometry_position(road, [rsus[tri[0]], rsus[tri[1]], rsus[tri[2]]], location);
                Plan { motion: Motion::Still(p), duration_s, fixed_rsus: Some(tri) }
            }
        })
    }
}

/// The highest accepted speed (km/h): faster than any road vehicle.
pub const MAX_SPEED_KMH: f64 = 500.0;

/// A speed in (0, [`MAX_SPEED_KMH`]] km/h. (A tiny speed is accepted here; the run's
/// [`Footprint`](crate::Footprint) refuses one that would need too many instants.)
fn speed(v: f64) -> Result<()> {
    positive("trajectory.speed_kmh", v)?;
    if v > MAX_SPEED_KMH {
        return Err(Error::invalid("trajectory.speed_kmh", v, "must be within (0, 500] km/h"));
    }
    Ok(())
}

/// A trajectory resolved on a road: the position as a function of time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    motion: Motion,
    /// How long the vehicle is observed (s).
    pub duration_s: f64,
    /// For a Fig. 6 geometry: the indices (into the RSU slice) of the three RSUs heard.
    pub fixed_rsus: Option<[usize; 3]>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// x = v t; y goes from y_a to y_b between x0 and x1 (y_a = y_b: no lane change).
    Moving {
        speed_ms: f64,
        y_a: f64,
        y_b: f64,
        x0: f64,
        x1: f64,
    },
    Still(Position),
}

impl Plan {
    /// The position `t_s` seconds after the vehicle's start.
    pub fn position(&self, t_s: f64) -> Position {
        match self.motion {
            Motion::Still(p) => p,
            Motion::Moving { speed_ms, y_a, y_b, x0, x1 } => {
                let x = speed_ms * t_s;
                let s = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
                let y = y_a + (y_b - y_a) * 0.5 * (1.0 - (std::f64::consts::PI * s).cos());
                Position::new(x, y)
            }
        }
    }
}

/// The indices of the three RSUs nearest to the road's midpoint (the Fig. 6 triangle).
fn geometry_triangle(road: &RoadConfig, rsus: &[Rsu]) -> Result<[usize; 3]> {
    let mid = Position::new(0.5 * road.length_m, 0.5 * road.width_m());
    let mut out = Vec::with_capacity(3);
    RsuIndex::new(rsus).heard(mid, Some(3), None, &mut out);
    match out.as_slice() {
        [a, b, c] => Ok([a.1, b.1, c.1]),
        _ => Err(Error::invalid("road.rsus", rsus.len() as f64, "a Fig. 6 geometry needs at least three RSUs")),
    }
}

fn geometry_position(road: &RoadConfig, tri: [Rsu; 3], location: GeometryLocation) -> Position {
    let p = tri.map(|r| r.position);
    let centroid = Position::from((p[0].coords + p[1].coords + p[2].coords) / 3.0);
    match location {
        GeometryLocation::Centroid => centroid,
        GeometryLocation::NearRsu => {
            // The vertex alone on its side of the road (the one whose y differs most from
            // the other two's mean); with collinear RSUs, any vertex will do.
            let lone = (0..3)
                .max_by(|&i, &j| {
                    let dev = |k: usize| {
                        let others: f64 = (0..3).filter(|&m| m != k).map(|m| p[m].y).sum::<f64>() / 2.0;
                        (p[k].y - others).abs()
                    };
                    dev(i).total_cmp(&dev(j)).then(j.cmp(&i))
                })
                .unwrap_or(0);
            let to_centroid = centroid - p[lone];
            let n = to_centroid.norm();
            if n > 0.0 { p[lone] + to_centroid * (2.75f64.min(0.5 * n) / n) } else { p[lone] }
        }
        GeometryLocation::OutsideHull => {
            let (lo, hi) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| (lo.min(q.x), hi.max(q.x)));
            Position::new(hi + 0.5 * (hi - lo), road.lane_center_y(0))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn straight_drive_covers_the_road_at_constant_speed() {
        let road = RoadConfig::default();
        let plan = Trajectory::straight(36.0).plan(&road, &road.rsus()).unwrap();
        // 36 km/h = 10 m/s: 2000 m in 200 s.
        assert_abs_diff_eq!(plan.duration_s, 200.0, epsilon = 1e-9);
        assert_abs_diff_eq!(plan.position(12.5).x, 125.0, epsilon = 1e-9);
        assert_abs_diff_eq!(plan.position(12.5).y, 1.75, epsilon = 1e-12);
    }

    #[test]
    fn lane_change_is_a_raised_cosine_between_400_and_580_m() {
        let road = RoadConfig::default();
        let plan = Trajectory::right_to_left(36.0).plan(&road, &road.rsus()).unwrap();
        assert_abs_diff_eq!(plan.position(39.0).y, 1.75, epsilon = 1e-12); // x = 390
        assert_abs_diff_eq!(plan.position(49.0).y, 3.5, epsilon = 1e-12); // x = 490, halfway
        // x = 445: s = 1/4, y = 1.75 + 3.5 (1 − cos(π/4))/2.
        let expected = 1.75 + 3.5 * (1.0 - std::f64::consts::FRAC_1_SQRT_2) / 2.0;
        assert_abs_diff_eq!(plan.position(44.5).y, expected, epsilon = 1e-12);
        assert_abs_diff_eq!(plan.position(60.0).y, 5.25, epsilon = 1e-12); // x = 600
        let back = Trajectory::left_to_right(36.0).plan(&road, &road.rsus()).unwrap();
        assert_abs_diff_eq!(back.position(30.0).y, 5.25, epsilon = 1e-12);
        assert_abs_diff_eq!(back.position(70.0).y, 1.75, epsilon = 1e-12);
    }

    #[test]
    fn fig6_locations_on_the_default_road() {
        let road = RoadConfig::default();
        let rsus = road.rsus();
        let at =
            |location| Trajectory::Geometry { location, duration_s: 1.0 }.plan(&road, &rsus).unwrap().position(0.0);
        let c = at(GeometryLocation::Centroid);
        assert_abs_diff_eq!(c.x, 990.0, epsilon = 1e-9);
        assert_abs_diff_eq!(c.y, 13.0 / 3.0, epsilon = 1e-9);
        let n = at(GeometryLocation::NearRsu);
        assert_abs_diff_eq!(n.x, 990.0, epsilon = 1e-9);
        assert_abs_diff_eq!(n.y, 12.25, epsilon = 1e-9);
        let o = at(GeometryLocation::OutsideHull);
        assert_abs_diff_eq!(o.x, 1050.0, epsilon = 1e-9);
        assert_abs_diff_eq!(o.y, 1.75, epsilon = 1e-9);
        let plan =
            Trajectory::Geometry { location: GeometryLocation::Centroid, duration_s: 1.0 }.plan(&road, &rsus).unwrap();
        let mut heard: Vec<(f64, f64)> =
            plan.fixed_rsus.unwrap().iter().map(|&i| (rsus[i].position.x, rsus[i].position.y)).collect();
        heard.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert_eq!(heard, vec![(960.0, -1.0), (990.0, 15.0), (1020.0, -1.0)]);
    }

    #[test]
    fn bad_trajectories_are_named() {
        let road = RoadConfig::default();
        let e = Trajectory::straight(-5.0).validate(&road);
        assert!(matches!(
            e,
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "trajectory.speed_kmh", .. }))
        ));
        let e = Trajectory::Straight { lane: 4, speed_kmh: 25.0 }.validate(&road);
        assert!(matches!(
            e,
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "trajectory.lane", .. }))
        ));
        let e = Trajectory::LaneChange { from_lane: 0, to_lane: 1, start_x_m: 500.0, end_x_m: 400.0, speed_kmh: 25.0 }
            .validate(&road);
        assert!(matches!(
            e,
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "trajectory.end_x_m", .. }))
        ));
        let s = Trajectory::Static { x_m: 0.0, y_m: 0.0, duration_s: 1.0 };
        assert!(matches!(
            s.with_speed_kmh(25.0),
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name: "trajectory.speed_kmh", .. }))
        ));
        assert!(Trajectory::straight(25.0).with_speed_kmh(0.0).is_err());
    }
}
