//! A complete, validated description of one simulation: road, environment, hearing,
//! beacons, clocks, trajectory, sampling, vehicles and calibration. Scenarios are read
//! from TOML (a built-in preset or a user file) and written back, resolved, as
//! `scenario.toml` next to the logs.
//!
//! Every section except `[environment]` may be omitted and then takes the paper's
//! Table II default. Unknown keys are errors, so a typo never silently falls back to a
//! default.

use std::path::Path;
use std::str::FromStr;

use crate::environment::Environment;
use crate::error::{Error, Result};
use crate::faults::FaultConfig;
use crate::road::{HearingConfig, RoadConfig, non_negative, positive};
use crate::trajectory::Trajectory;

/// The built-in presets: `(name, TOML text)`, one per road environment of §IV-B.
pub const PRESETS: [(&str, &str); 4] = [
    ("elevated", include_str!("../presets/elevated.toml")),
    ("urban_forest", include_str!("../presets/urban_forest.toml")),
    ("skyscrapers", include_str!("../presets/skyscrapers.toml")),
    ("tunnel", include_str!("../presets/tunnel.toml")),
];

/// The names of the built-in presets, in the paper's order (i)–(iv).
pub fn preset_names() -> [&'static str; 4] {
    PRESETS.map(|(n, _)| n)
}

/// The two named sampling intervals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DtPreset {
    /// Δt = 0.1 s, Table II ("detection frequency").
    Paper,
    /// Δt = 1.0 s, the sampling of the authors' released demo data (7 m steps at 25 km/h).
    Demo,
}

impl DtPreset {
    /// The interval in seconds.
    pub fn dt_s(self) -> f64 {
        match self {
            DtPreset::Paper => 0.1,
            DtPreset::Demo => 1.0,
        }
    }
}

impl FromStr for DtPreset {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "paper" => Ok(DtPreset::Paper),
            "demo" => Ok(DtPreset::Demo),
            _ => Err(Error::UnknownPreset { name: s.to_owned(), valid: "paper, demo".to_owned() }),
        }
    }
}

/// RSU↔RSU beacons for the C-RSU correction (§III-D).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeaconConfig {
    /// L, the number of anchors each RSU hears: its L nearest other RSUs (Table II: 4).
    /// 0 disables beacons.
    pub anchors: u32,
    /// Interval between two beacons of one RSU (s).
    pub interval_s: f64,
}

impl Default for BeaconConfig {
    fn default() -> Self {
        BeaconConfig { anchors: 4, interval_s: 1.0 }
    }
}

/// Clock offsets between the RSUs and the vehicles.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockConfig {
    /// Each RSU's clock runs ahead of the vehicle clock by a fixed offset drawn uniformly
    /// from `[−max_offset_ms, +max_offset_ms]` once per run (ms).
    pub max_offset_ms: f64,
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig { max_offset_ms: 5.0 }
    }
}

/// Sampling of the vehicles' messages.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingConfig {
    /// Interval Δt between two instants (s; Table II: 0.1, see [`DtPreset`]).
    pub dt_s: f64,
    /// Time of the first instant of the first vehicle (s, vehicle clock).
    pub start_time_s: f64,
}

impl Default for SamplingConfig {
    fn default() -> Self {
        SamplingConfig { dt_s: DtPreset::Paper.dt_s(), start_time_s: 0.0 }
    }
}

/// How many vehicles drive the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleConfig {
    /// Number of vehicles M. Vehicle k (0-based) has MAC `VehicleId::simulated(k + 1)`.
    pub count: u32,
    /// Vehicle k starts `k × headway_s` after the first (s).
    pub headway_s: f64,
    /// On-board units differ: each vehicle's transmit power and antenna gain are off the
    /// nominal model by b ~ U(−s, s) dB, drawn once per vehicle, shifting every reading of
    /// that vehicle (both logs) by b. Default 0 (every vehicle nominal; the paper's
    /// assumption). The drawn offsets are in `Simulation::vehicle_power_offsets_db`.
    /// Left out of a written scenario when 0, so older files and outputs are unchanged.
    #[serde(skip_serializing_if = "is_zero")]
    pub power_offset_spread_db: f64,
}

/// Whether a spread is 0 (serde's `skip_serializing_if` takes a reference).
fn is_zero(v: &f64) -> bool {
    v.to_bits() == 0.0f64.to_bits()
}

impl Default for VehicleConfig {
    fn default() -> Self {
        VehicleConfig { count: 1, headway_s: 2.0, power_offset_spread_db: 0.0 }
    }
}

/// The reference environment in which GRNN-UKF and CF-LS-UKF collect their calibration
/// pairs (RSS, true distance), see [`crate::calibration_pairs`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationConfig {
    /// A preset name or scenario file whose `[environment]` is the reference.
    pub environment: String,
    /// Number of pairs.
    pub pairs: u32,
    /// Shortest calibration distance (m, at least d0 = 1 m).
    pub min_distance_m: f64,
    /// Longest calibration distance (m).
    pub max_distance_m: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig { environment: "elevated".to_owned(), pairs: 500, min_distance_m: 1.0, max_distance_m: 100.0 }
    }
}

/// A complete simulation scenario.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name (the preset's name for built-in presets).
    pub name: String,
    /// What the scenario represents.
    #[serde(default)]
    pub description: String,
    /// Road and RSUs.
    #[serde(default)]
    pub road: RoadConfig,
    /// Radio environment (required).
    pub environment: Environment,
    /// Which RSUs a vehicle hears.
    #[serde(default)]
    pub hearing: HearingConfig,
    /// RSU↔RSU beacons.
    #[serde(default)]
    pub beacons: BeaconConfig,
    /// Clock offsets.
    #[serde(default)]
    pub clocks: ClockConfig,
    /// Sampling interval and start time.
    #[serde(default)]
    pub sampling: SamplingConfig,
    /// Number of vehicles.
    #[serde(default)]
    pub vehicles: VehicleConfig,
    /// Calibration of the calibrated baselines.
    #[serde(default)]
    pub calibration: CalibrationConfig,
    /// How the vehicles move (kept last: TOML writes it as a table).
    #[serde(default)]
    pub trajectory: Trajectory,
    /// Injected faults and attacks ([`crate::faults`]); none by default, and an empty
    /// table is not written, so fault-free scenarios serialize as before.
    #[serde(default, skip_serializing_if = "FaultConfig::is_empty")]
    pub faults: FaultConfig,
}

impl Scenario {
    /// A built-in preset by name (see [`preset_names`]).
    ///
    /// # Errors
    /// [`Error::UnknownPreset`] listing the valid names.
    pub fn preset(name: &str) -> Result<Self> {
        let (n, text) = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| Error::UnknownPreset { name: name.to_owned(), valid: preset_names().join(", ") })?;
        Self::from_toml_str(text, &format!("preset `{n}`"))
    }

    /// Parses and validates a scenario from TOML text; `source_name` names it in errors.
    ///
    /// # Errors
    /// [`Error::Toml`] (with the line) for malformed TOML, a wrong type or an unknown
    /// key; [`Error::Model`] (an invalid parameter) for a value out of range.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self> {
        let s: Scenario = toml::from_str(text)
            .map_err(|e| Error::Toml { source_name: source_name.to_owned(), message: e.to_string() })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads a scenario file.
    ///
    /// # Errors
    /// [`Error::Io`] if it cannot be read; as [`Scenario::from_toml_str`] otherwise.
    pub fn from_file(path: &Path) -> Result<Self> {
        if path.is_dir() {
            return Err(Error::Io {
                path: path.to_owned(),
                error: std::io::Error::other(
                    "is a directory, not a scenario file (give a preset name or a .toml file)",
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|error| Error::Io { path: path.to_owned(), error })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// A preset name, or else a file path: what the CLI's `--scenario` accepts. A
    /// specification that looks like a path (contains a path separator or ends in
    /// `.toml`) or names an existing file is read as a file; anything else must be a preset.
    ///
    /// # Errors
    /// [`Error::UnknownPreset`], or as [`Scenario::from_file`].
    pub fn load(spec: &str) -> Result<Self> {
        if preset_names().contains(&spec) {
            return Self::preset(spec);
        }
        let path = Path::new(spec);
        let looks_like_path = spec.contains('/') || spec.contains('\\') || spec.ends_with(".toml");
        if looks_like_path || path.exists() {
            Self::from_file(path)
        } else {
            Err(Error::UnknownPreset { name: spec.to_owned(), valid: preset_names().join(", ") })
        }
    }

    /// The resolved scenario as TOML (what `scenario.toml` holds); reading it back gives
    /// an equal scenario.
    ///
    /// # Errors
    /// [`Error::Serialize`] (not expected for a scenario built by this crate).
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::Serialize(e.to_string()))
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) naming the first offending key.
    pub fn validate(&self) -> Result<()> {
        self.road.validate()?;
        self.environment.validate()?;
        self.hearing.validate()?;
        self.trajectory.validate(&self.road)?;
        positive("beacons.interval_s", self.beacons.interval_s)?;
        non_negative("clocks.max_offset_ms", self.clocks.max_offset_ms)?;
        positive("sampling.dt_s", self.sampling.dt_s)?;
        crate::road::finite("sampling.start_time_s", self.sampling.start_time_s)?;
        if self.vehicles.count == 0 {
            return Err(Error::invalid("vehicles.count", 0.0, "simulate at least one vehicle"));
        }
        non_negative("vehicles.headway_s", self.vehicles.headway_s)?;
        non_negative("vehicles.power_offset_spread_db", self.vehicles.power_offset_spread_db)?;
        if self.vehicles.power_offset_spread_db > 30.0 {
            return Err(Error::invalid(
                "vehicles.power_offset_spread_db",
                self.vehicles.power_offset_spread_db,
                "must be at most 30 dB",
            ));
        }
        self.faults.validate()?;
        if self.calibration.pairs == 0 {
            return Err(Error::invalid("calibration.pairs", 0.0, "need at least one calibration pair"));
        }
        positive("calibration.min_distance_m", self.calibration.min_distance_m)?;
        if self.calibration.min_distance_m < cv2x_rss_model::LogDistance::D0_M {
            return Err(Error::invalid(
                "calibration.min_distance_m",
                self.calibration.min_distance_m,
                "must be at least the reference distance d0 = 1 m",
            ));
        }
        positive("calibration.max_distance_m", self.calibration.max_distance_m)?;
        if self.calibration.max_distance_m <= self.calibration.min_distance_m {
            return Err(Error::invalid(
                "calibration.max_distance_m",
                self.calibration.max_distance_m,
                "must exceed min_distance_m",
            ));
        }
        Ok(())
    }

    /// The same scenario at another along-road speed.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`trajectory.speed_kmh`) for a non-positive speed or a
    /// static trajectory.
    pub fn with_speed_kmh(mut self, v: f64) -> Result<Self> {
        self.trajectory = self.trajectory.with_speed_kmh(v)?;
        Ok(self)
    }

    /// Another trajectory (keeps nothing of the old one).
    ///
    /// # Errors
    /// As [`Trajectory::validate`].
    pub fn with_trajectory(mut self, t: Trajectory) -> Result<Self> {
        t.validate(&self.road)?;
        self.trajectory = t;
        Ok(self)
    }

    /// Another shadowing σ (dB; Fig. 8a).
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`environment.sigma_db`).
    pub fn with_sigma_db(mut self, sigma: f64) -> Result<Self> {
        non_negative("environment.sigma_db", sigma)?;
        self.environment.sigma_db = sigma;
        Ok(self)
    }

    /// Another RSU spacing dr1 (m; Fig. 8c).
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`road.rsu_spacing_m`).
    pub fn with_rsu_spacing_m(mut self, spacing: f64) -> Result<Self> {
        positive("road.rsu_spacing_m", spacing)?;
        self.road.rsu_spacing_m = spacing;
        Ok(self)
    }

    /// A communication range (m; Fig. 8b). Hear every RSU within range when `nearest`
    /// is `None`, else the `nearest` nearest within range.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`hearing.range_m` or `hearing.nearest`).
    pub fn with_hearing(mut self, nearest: Option<u32>, range_m: Option<f64>) -> Result<Self> {
        let h = HearingConfig { nearest, range_m };
        h.validate()?;
        self.hearing = h;
        Ok(self)
    }

    /// Another sampling interval Δt (s).
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`sampling.dt_s`).
    pub fn with_dt_s(mut self, dt: f64) -> Result<Self> {
        positive("sampling.dt_s", dt)?;
        self.sampling.dt_s = dt;
        Ok(self)
    }

    /// A named sampling interval.
    pub fn with_dt_preset(mut self, preset: DtPreset) -> Self {
        self.sampling.dt_s = preset.dt_s();
        self
    }

    /// Another road length (m); the trajectory must still fit (a lane change must end
    /// on the road).
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`road.length_m`, or the trajectory's key).
    pub fn with_road_length_m(mut self, length: f64) -> Result<Self> {
        positive("road.length_m", length)?;
        self.road.length_m = length;
        self.trajectory.validate(&self.road)?;
        Ok(self)
    }

    /// Another number of vehicles.
    ///
    /// # Errors
    /// [`Error::Model`] (an invalid parameter) (`vehicles.count`) for zero.
    pub fn with_vehicles(mut self, count: u32) -> Result<Self> {
        if count == 0 {
            return Err(Error::invalid("vehicles.count", 0.0, "simulate at least one vehicle"));
        }
        self.vehicles.count = count;
        Ok(self)
    }

    /// The calibration reference environment named by `[calibration] environment`.
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn calibration_environment(&self) -> Result<Environment> {
        Ok(Self::load(&self.calibration.environment)?.environment)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_parses_validates_and_keeps_table_ii_elsewhere() {
        for name in preset_names() {
            let s = Scenario::preset(name).unwrap();
            assert_eq!(s.name, name);
            // Only the environment differs between presets; the rest is Table II.
            assert_eq!(s.road, RoadConfig::default(), "{name}");
            assert_eq!(s.hearing, HearingConfig::default(), "{name}");
            assert_eq!(s.beacons, BeaconConfig::default(), "{name}");
            assert_eq!(s.sampling, SamplingConfig::default(), "{name}");
            assert_eq!(s.trajectory, Trajectory::straight(25.0), "{name}");
            assert_eq!(s.calibration, CalibrationConfig::default(), "{name}");
        }
    }

    #[test]
    fn environment_i_uses_table_ii_sigma() {
        // §IV-C/D run the Table II settings in environment (i): its σ must be 2 dB.
        let s = Scenario::preset("elevated").unwrap();
        assert!((s.environment.sigma_db - 2.0).abs() < 1e-12);
    }

    #[test]
    fn unknown_presets_list_the_valid_names() {
        let e = Scenario::load("moon").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, Error::UnknownPreset { .. }));
        for n in preset_names() {
            assert!(msg.contains(n), "{msg}");
        }
    }

    #[test]
    fn malformed_toml_reports_the_line() {
        let text = "name = \"x\"\n[environment]\np0_dbm = -25.0\ngamma = = 2.7\n";
        let msg = Scenario::from_toml_str(text, "bad.toml").unwrap_err().to_string();
        assert!(msg.contains("bad.toml"), "{msg}");
        assert!(msg.contains("line 4"), "{msg}");
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let mut text = PRESETS[0].1.to_owned();
        text = text.replace("[hearing]", "[hearing]\nnearset = 3");
        let msg = Scenario::from_toml_str(&text, "typo.toml").unwrap_err().to_string();
        assert!(msg.contains("nearset"), "{msg}");
    }

    #[test]
    fn trajectory_tables_reject_unknown_keys_and_kinds() {
        let base = PRESETS[0].1.split("[trajectory]").next().unwrap().to_owned();
        let with = |t: &str| Scenario::from_toml_str(&format!("{base}[trajectory]\n{t}"), "t.toml");
        assert!(with("kind = \"straight\"\nspeed_kmh = 25.0\nlane = 1\n").is_ok());
        let msg = with("kind = \"straight\"\nspeed_kmh = 25.0\nlame = 1\n").unwrap_err().to_string();
        assert!(msg.contains("lame"), "{msg}");
        let msg = with("kind = \"zigzag\"\nspeed_kmh = 25.0\n").unwrap_err().to_string();
        assert!(msg.contains("zigzag"), "{msg}");
        let lc = with("kind = \"lane_change\"\nfrom_lane = 1\nto_lane = 0\nspeed_kmh = 60.0\n").unwrap();
        assert_eq!(lc.trajectory, Trajectory::left_to_right(60.0));
        let g = with("kind = \"geometry\"\nlocation = \"near_rsu\"\nduration_s = 10.0\n").unwrap();
        assert!(g.trajectory.speed_kmh().is_none());
    }

    #[test]
    fn minimal_file_takes_table_ii_defaults() {
        let text = "name = \"mini\"\n[environment]\np0_dbm = -25.0\ngamma = 3.0\ngamma_spread = 0.0\n\
                    sigma_db = 2.0\npacket_loss = 0.0\n";
        let s = Scenario::from_toml_str(text, "mini.toml").unwrap();
        assert_eq!(s.hearing.nearest, Some(3));
        assert!((s.road.rsu_spacing_m - 60.0).abs() < 1e-12);
        assert!((s.environment.receiver_noise_db - 0.5).abs() < 1e-12);
        assert_eq!(s.beacons.anchors, 4);
    }

    #[test]
    fn resolved_scenarios_round_trip_through_toml() {
        for name in preset_names() {
            let s = Scenario::preset(name)
                .unwrap()
                .with_speed_kmh(100.0)
                .unwrap()
                .with_hearing(Some(4), Some(150.0))
                .unwrap();
            let back = Scenario::from_toml_str(&s.to_toml_string().unwrap(), "resolved").unwrap();
            assert_eq!(back, s);
        }
        let mut s = Scenario::preset("tunnel").unwrap();
        s.environment.decorrelation_m = Some(10.0);
        s.road.rsus = vec![
            crate::road::RsuSpec { id: 7, x: 0.0, y: -1.0 },
            crate::road::RsuSpec { id: 8, x: 30.0, y: 15.0 },
            crate::road::RsuSpec { id: 9, x: 60.0, y: -1.0 },
        ];
        s.trajectory =
            Trajectory::Geometry { location: crate::trajectory::GeometryLocation::OutsideHull, duration_s: 3.0 };
        let back = Scenario::from_toml_str(&s.to_toml_string().unwrap(), "resolved").unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn builder_setters_validate_their_argument() {
        let s = Scenario::preset("elevated").unwrap();
        let named = |r: Result<Scenario>| match r {
            Err(Error::Model(cv2x_rss_model::Error::InvalidParameter { name, .. })) => name,
            other => panic!("expected an invalid parameter, got {other:?}"),
        };
        assert_eq!(named(s.clone().with_speed_kmh(-1.0)), "trajectory.speed_kmh");
        assert_eq!(named(s.clone().with_rsu_spacing_m(-60.0)), "road.rsu_spacing_m");
        assert_eq!(named(s.clone().with_hearing(Some(2), None)), "hearing.nearest");
        assert_eq!(named(s.clone().with_sigma_db(-2.0)), "environment.sigma_db");
        assert_eq!(named(s.clone().with_dt_s(0.0)), "sampling.dt_s");
        assert_eq!(
            named(s.clone().with_trajectory(Trajectory::right_to_left(25.0)).unwrap().with_road_length_m(500.0)),
            "trajectory.end_x_m"
        );
        assert!((s.with_dt_preset(DtPreset::Demo).sampling.dt_s - 1.0).abs() < 1e-12);
    }
}
