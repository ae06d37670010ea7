//! A local east-north frame for RSU tables given in latitude and longitude.
//!
//! The frame is the plane tangent to the WGS-84 ellipsoid at an origin (the RSUs' mean
//! position); a point's coordinates are the east and north components of its
//! Earth-centred vector from the origin (the standard ECEF → ENU rotation, dropping
//! "up"). This orthographic projection keeps distances between points a few km apart
//! to well under a millimetre of the chord (the error grows as d³/R²), which a flat
//! "equirectangular" map with one cos(latitude) would not: that one is off by
//! x·y·tan(φ)/R, about 16 cm for a 1 km × 1 km layout at 45°.
//!
//! The inverse ([`LocalFrame::to_geodetic`]) puts a point back on the ellipsoid
//! surface (height 0), so positions estimated in metres can be reported in degrees:
//! output keeps the input's kind of coordinates.
//!
//! # Units
//! Degrees for latitude and longitude, metres for east/north.

use cv2x_rss_model::Position;

/// WGS-84 semi-major axis (m).
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared, e² = f(2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// An Earth-centred, Earth-fixed point (m).
type Ecef = [f64; 3];

/// A local east-north tangent-plane frame at a geodetic origin.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LocalFrame {
    /// Latitude of the origin (degrees).
    pub origin_lat_deg: f64,
    /// Longitude of the origin (degrees, in (−180, 180]).
    pub origin_lon_deg: f64,
}

impl LocalFrame {
    /// The frame centred on the mean of `points` (latitude, longitude in degrees): the
    /// arithmetic mean latitude and the circular mean longitude (so a layout across the
    /// ±180° meridian is centred correctly). `None` for an empty slice.
    pub fn centred_on(points: &[(f64, f64)]) -> Option<Self> {
        if points.is_empty() {
            return None;
        }
        #[allow(clippy::cast_precision_loss)]
        let n = points.len() as f64;
        let lat = points.iter().map(|p| p.0).sum::<f64>() / n;
        let (s, c) = points.iter().fold((0.0, 0.0), |(s, c), p| {
            let l = p.1.to_radians();
            (s + l.sin(), c + l.cos())
        });
        Some(LocalFrame { origin_lat_deg: lat, origin_lon_deg: s.atan2(c).to_degrees() })
    }

    /// The east (x) and north (y) coordinates (m) of a point on the ellipsoid surface.
    pub fn to_local(&self, lat_deg: f64, lon_deg: f64) -> Position {
        let o = ecef(self.origin_lat_deg, self.origin_lon_deg);
        let p = ecef(lat_deg, lon_deg);
        let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        let (east, north, _) = self.axes();
        Position::new(dot(east, d), dot(north, d))
    }

    /// The latitude and longitude (degrees) of the surface point whose east/north
    /// coordinates are `p`; `None` if no surface point projects there (more than about
    /// an Earth radius away) or `p` is not finite.
    pub fn to_geodetic(&self, p: &Position) -> Option<(f64, f64)> {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return None;
        }
        let o = ecef(self.origin_lat_deg, self.origin_lon_deg);
        let (east, north, up) = self.axes();
        // The tangent-plane point, then down the local vertical to the surface:
        // solve |q + u·up| on the ellipsoid, a quadratic A u² + B u + C = 0.
        let q: Ecef = std::array::from_fn(|k| o[k] + p.x * east[k] + p.y * north[k]);
        let b2 = WGS84_A * WGS84_A * (1.0 - WGS84_E2);
        let a2 = WGS84_A * WGS84_A;
        let qa = (up[0] * up[0] + up[1] * up[1]) / a2 + up[2] * up[2] / b2;
        let qb = 2.0 * ((q[0] * up[0] + q[1] * up[1]) / a2 + q[2] * up[2] / b2);
        let qc = (q[0] * q[0] + q[1] * q[1]) / a2 + q[2] * q[2] / b2 - 1.0;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        // The root near u = 0, in the form that does not cancel.
        let u = -2.0 * qc / (qb + disc.sqrt());
        let s: Ecef = std::array::from_fn(|k| q[k] + u * up[k]);
        Some(geodetic(s))
    }

    /// The east, north and up unit vectors of the frame, in ECEF.
    fn axes(&self) -> (Ecef, Ecef, Ecef) {
        let (sp, cp) = self.origin_lat_deg.to_radians().sin_cos();
        let (sl, cl) = self.origin_lon_deg.to_radians().sin_cos();
        ([-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp])
    }
}

fn dot(a: Ecef, b: Ecef) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The ECEF position of a surface point (height 0).
fn ecef(lat_deg: f64, lon_deg: f64) -> Ecef {
    let (sp, cp) = lat_deg.to_radians().sin_cos();
    let (sl, cl) = lon_deg.to_radians().sin_cos();
    let n = WGS84_A / (1.0 - WGS84_E2 * sp * sp).sqrt();
    [n * cp * cl, n * cp * sl, n * (1.0 - WGS84_E2) * sp]
}

/// Latitude and longitude (degrees) of an ECEF point near the surface: Bowring's
/// formula, refined by two fixed-point steps of the exact latitude equation.
fn geodetic(p: Ecef) -> (f64, f64) {
    let a = WGS84_A;
    let b = a * (1.0 - WGS84_F);
    let ep2 = (a * a - b * b) / (b * b);
    let lon = p[1].atan2(p[0]);
    let r = p[0].hypot(p[1]);
    let theta = (p[2] * a).atan2(r * b);
    let (st, ct) = theta.sin_cos();
    let mut lat = (p[2] + ep2 * b * st * st * st).atan2(r - WGS84_E2 * a * ct * ct * ct);
    for _ in 0..2 {
        let (sp, cp) = lat.sin_cos();
        let n = a / (1.0 - WGS84_E2 * sp * sp).sqrt();
        // Height by the form that holds at the poles too.
        let h = r * cp + p[2] * sp - a * (1.0 - WGS84_E2 * sp * sp).sqrt();
        lat = p[2].atan2(r * (1.0 - WGS84_E2 * n / (n + h)));
    }
    (lat.to_degrees(), lon.to_degrees())
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    /// Meridional radius of curvature M(φ) = a(1−e²)/(1−e² sin²φ)^{3/2}, from the
    /// textbook (independent of the ECEF route used by the code).
    fn meridional_radius(lat_deg: f64) -> f64 {
        let s = lat_deg.to_radians().sin();
        WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s * s).powf(1.5)
    }

    /// Prime-vertical radius N(φ) = a/√(1−e² sin²φ).
    fn prime_vertical_radius(lat_deg: f64) -> f64 {
        let s = lat_deg.to_radians().sin();
        WGS84_A / (1.0 - WGS84_E2 * s * s).sqrt()
    }

    #[test]
    fn the_origin_maps_to_zero() {
        let f = LocalFrame { origin_lat_deg: 31.2, origin_lon_deg: 121.5 };
        let p = f.to_local(31.2, 121.5);
        assert_abs_diff_eq!(p.x, 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(p.y, 0.0, epsilon = 1e-9);
    }

    #[test]
    fn small_steps_north_and_east_match_the_radii_of_curvature() {
        for lat in [0.0, 22.5, 45.0, 60.0] {
            let f = LocalFrame { origin_lat_deg: lat, origin_lon_deg: 10.0 };
            let dphi = 0.001_f64; // ≈ 111 m
            // North: the meridian arc M·Δφ (arc vs chord differ by d³/24M², < 1 µm;
            // M varies over Δφ by a relative 1e-5·Δφ, also negligible here).
            let n = f.to_local(lat + dphi, 10.0);
            assert_abs_diff_eq!(n.y, meridional_radius(lat + dphi / 2.0) * dphi.to_radians(), epsilon = 1e-4);
            assert_abs_diff_eq!(n.x, 0.0, epsilon = 1e-9);
            // East along the parallel: exactly N cosφ sin Δλ.
            let e = f.to_local(lat, 10.0 + dphi);
            let want = prime_vertical_radius(lat) * lat.to_radians().cos() * dphi.to_radians().sin();
            assert_abs_diff_eq!(e.x, want, epsilon = 1e-6);
        }
    }

    #[test]
    fn distances_over_a_few_km_are_kept() {
        // Two points 2 km apart east-west on the equator: the ellipsoid's equator is a
        // circle of radius a, so the chord is 2a·sin(Δλ/2), an exact reference.
        let f = LocalFrame { origin_lat_deg: 0.0, origin_lon_deg: 0.0 };
        let dl = (2000.0 / WGS84_A).to_degrees();
        let p = f.to_local(0.0, -dl / 2.0);
        let q = f.to_local(0.0, dl / 2.0);
        let chord = 2.0 * WGS84_A * (dl.to_radians() / 2.0).sin();
        assert_abs_diff_eq!((p - q).norm(), chord, epsilon = 1e-3);
    }

    #[test]
    fn round_trips_to_a_tenth_of_a_millimetre() {
        let f = LocalFrame { origin_lat_deg: 48.85, origin_lon_deg: 2.35 };
        for (dlat, dlon) in [(0.0, 0.0), (0.02, -0.03), (-0.04, 0.01), (0.001, 0.05)] {
            let (lat, lon) = (48.85 + dlat, 2.35 + dlon);
            let p = f.to_local(lat, lon);
            let (lat2, lon2) = f.to_geodetic(&p).unwrap();
            // 1e-9° ≈ 0.1 mm.
            assert_abs_diff_eq!(lat2, lat, epsilon = 1e-9);
            assert_abs_diff_eq!(lon2, lon, epsilon = 1e-9);
        }
    }

    #[test]
    fn round_trips_near_a_pole_and_across_the_antimeridian() {
        let rsus = [(89.99, 179.999), (89.99, -179.999)];
        let f = LocalFrame::centred_on(&rsus).unwrap();
        assert_abs_diff_eq!(f.origin_lon_deg.abs(), 180.0, epsilon = 1e-9);
        for (lat, lon) in rsus {
            let (lat2, lon2) = f.to_geodetic(&f.to_local(lat, lon)).unwrap();
            assert_abs_diff_eq!(lat2, lat, epsilon = 1e-9);
            // Compare longitudes on the circle.
            let d = (lon2 - lon + 540.0).rem_euclid(360.0) - 180.0;
            assert_abs_diff_eq!(d, 0.0, epsilon = 1e-6);
        }
    }

    #[test]
    fn far_or_non_finite_points_have_no_geodetic_position() {
        let f = LocalFrame { origin_lat_deg: 0.0, origin_lon_deg: 0.0 };
        assert!(f.to_geodetic(&Position::new(1e8, 0.0)).is_none());
        assert!(f.to_geodetic(&Position::new(f64::NAN, 0.0)).is_none());
        assert!(LocalFrame::centred_on(&[]).is_none());
    }
}
