//! Fault and attack injection: the `[faults]` table of a scenario (issue 15).
//!
//! Four kinds, each naming one RSU by id and an onset time `onset_s` (vehicle clock, s;
//! the fault acts on every sample at or after it):
//!
//! | TOML | what is wrong | which log it reaches |
//! |---|---|---|
//! | `[[faults.displaced]]` `rsu, dx_m, dy_m` | the RSU really stands at its surveyed position + (dx, dy): the survey (`rsus.csv`) is wrong, the radio is right | both (G_j and G_i): the link's distance is the true one |
//! | `[[faults.biased]]` `rsu, bias_db` | the RSU's radio is off by `bias_db` (transmit power and receive gain, a cable or amplifier fault) | both |
//! | `[[faults.spoofers]]` `rsu, x_m, y_m, power_offset_db` | a transmitter at (x, y) claims the RSU's id; vehicles that would hear the RSU hear the spoofer instead, at P0 + `power_offset_db` | the vehicle log G_j only: the real RSU still logs the uplink |
//! | `[[faults.forged_beacons]]` `rsu, fraction, shift_db` | a fraction of the beacons *sent as* this RSU carry an RSSI shifted by `shift_db` (forged beacon reports poisoning C-RSU) | beacons only |
//!
//! The default is no fault, and a scenario without faults runs the exact code path and
//! random numbers it ran before this module existed: a fault changes only the link's
//! mean power (never how many random numbers are drawn), and forged beacons draw their
//! coin flips from a stream of their own. `scenario.toml` omits an empty `[faults]`
//! table, so the bytes of every fault-free run are unchanged.
//!
//! The truth of the faults ([`FaultTruth`]) is written as `faults.csv` next to the other
//! truth files when the scenario has any (see [`crate::io`]).

use cv2x_rss_model::{Position, Rsu, RsuId};

use crate::error::{Error, Result};
use crate::road::{finite, non_negative};

/// An RSU displaced from its surveyed position.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisplacedRsu {
    /// The RSU's id.
    pub rsu: RsuId,
    /// True minus surveyed position, along the road (m).
    pub dx_m: f64,
    /// True minus surveyed position, across the road (m).
    #[serde(default)]
    pub dy_m: f64,
    /// Onset (s, vehicle clock).
    #[serde(default)]
    pub onset_s: f64,
}

/// An RSU whose RSS is biased (a power fault).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BiasedRsu {
    /// The RSU's id.
    pub rsu: RsuId,
    /// Bias added to every RSS of its links (dB).
    pub bias_db: f64,
    /// Onset (s, vehicle clock).
    #[serde(default)]
    pub onset_s: f64,
}

/// A transmitter elsewhere claiming an existing RSU's id.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spoofer {
    /// The id it claims.
    pub rsu: RsuId,
    /// Its position, along the road (m).
    pub x_m: f64,
    /// Its position, across the road (m).
    pub y_m: f64,
    /// Its transmit power minus the RSUs' P0 (dB).
    #[serde(default)]
    pub power_offset_db: f64,
    /// Onset (s, vehicle clock).
    #[serde(default)]
    pub onset_s: f64,
}

/// Forged beacons: a fraction of the beacons sent as one RSU carry a shifted RSSI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForgedBeacons {
    /// The sender id the forged beacons carry.
    pub rsu: RsuId,
    /// Probability that one of its beacons is forged, in [0, 1].
    pub fraction: f64,
    /// RSSI shift of a forged beacon (dB).
    pub shift_db: f64,
    /// Onset (s, vehicle clock).
    #[serde(default)]
    pub onset_s: f64,
}

/// The `[faults]` table: every fault of a run (default: none).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Displaced RSUs.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub displaced: Vec<DisplacedRsu>,
    /// Biased RSUs.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub biased: Vec<BiasedRsu>,
    /// Spoofers.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub spoofers: Vec<Spoofer>,
    /// Forged beacons.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub forged_beacons: Vec<ForgedBeacons>,
}

/// One fault as it was injected: a row of `faults.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultTruth {
    /// `displaced`, `biased`, `spoofer` or `forged_beacons`.
    pub kind: &'static str,
    /// The RSU it concerns.
    pub rsu: RsuId,
    /// Onset (s, vehicle clock).
    pub onset_s: f64,
    /// The kind's parameters: (dx, dy) m, (bias, 0) dB, the spoofer's (x, y) m, or
    /// (fraction, shift dB).
    pub parameters: (f64, f64),
}

impl FaultConfig {
    /// No fault at all (the default).
    pub fn is_empty(&self) -> bool {
        self.displaced.is_empty()
            && self.biased.is_empty()
            && self.spoofers.is_empty()
            && self.forged_beacons.is_empty()
    }

    /// Checks every value (finite numbers, a fraction in [0, 1], onsets ≥ 0). Whether
    /// the ids exist is checked by [`FaultConfig::truth`] against the RSUs of the road.
    ///
    /// # Errors
    /// [`Error::Model`] naming the first offending key.
    pub fn validate(&self) -> Result<()> {
        for f in &self.displaced {
            finite("faults.displaced.dx_m", f.dx_m)?;
            finite("faults.displaced.dy_m", f.dy_m)?;
            non_negative("faults.displaced.onset_s", f.onset_s)?;
        }
        for f in &self.biased {
            finite("faults.biased.bias_db", f.bias_db)?;
            non_negative("faults.biased.onset_s", f.onset_s)?;
        }
        for f in &self.spoofers {
            finite("faults.spoofers.x_m", f.x_m)?;
            finite("faults.spoofers.y_m", f.y_m)?;
            finite("faults.spoofers.power_offset_db", f.power_offset_db)?;
            non_negative("faults.spoofers.onset_s", f.onset_s)?;
        }
        for f in &self.forged_beacons {
            if !(0.0..=1.0).contains(&f.fraction) {
                return Err(Error::invalid("faults.forged_beacons.fraction", f.fraction, "must lie in [0, 1]"));
            }
            finite("faults.forged_beacons.shift_db", f.shift_db)?;
            non_negative("faults.forged_beacons.onset_s", f.onset_s)?;
        }
        Ok(())
    }

    /// The truth rows of these faults, in TOML order by kind, after checking that every
    /// id is one of `rsus`.
    ///
    /// # Errors
    /// [`Error::Model`] (`faults.*.rsu`) for an id the road does not hold.
    pub fn truth(&self, rsus: &[Rsu]) -> Result<Vec<FaultTruth>> {
        let check = |name: &'static str, id: RsuId| -> Result<RsuId> {
            if rsus.iter().any(|r| r.id == id) {
                Ok(id)
            } else {
                Err(Error::Model(cv2x_rss_model::Error::invalid_text(
                    name,
                    id.as_str(),
                    "no RSU of the road has this id",
                )))
            }
        };
        let mut out = Vec::new();
        for f in &self.displaced {
            let rsu = check("faults.displaced.rsu", f.rsu)?;
            out.push(FaultTruth { kind: "displaced", rsu, onset_s: f.onset_s, parameters: (f.dx_m, f.dy_m) });
        }
        for f in &self.biased {
            let rsu = check("faults.biased.rsu", f.rsu)?;
            out.push(FaultTruth { kind: "biased", rsu, onset_s: f.onset_s, parameters: (f.bias_db, 0.0) });
        }
        for f in &self.spoofers {
            let rsu = check("faults.spoofers.rsu", f.rsu)?;
            out.push(FaultTruth { kind: "spoofer", rsu, onset_s: f.onset_s, parameters: (f.x_m, f.y_m) });
        }
        for f in &self.forged_beacons {
            let rsu = check("faults.forged_beacons.rsu", f.rsu)?;
            out.push(FaultTruth {
                kind: "forged_beacons",
                rsu,
                onset_s: f.onset_s,
                parameters: (f.fraction, f.shift_db),
            });
        }
        Ok(out)
    }

    /// The means of a vehicle link's two directions (vehicle log, RSU log) under the
    /// faults, for RSU `rsu` at `surveyed`, the vehicle at `p`, instant `t`; `mean_db`
    /// is `p0 − 10 γ log10(max(d, d0)/d0)` evaluated at distance `d`, given as a closure
    /// of the distance.
    pub(crate) fn link_means(
        &self,
        rsu: RsuId,
        surveyed: Position,
        p: Position,
        t: f64,
        mean_db: impl Fn(f64) -> f64,
    ) -> (f64, f64) {
        let mut at = surveyed;
        let mut bias = 0.0;
        for f in self.displaced.iter().filter(|f| f.rsu == rsu && t >= f.onset_s) {
            at = Position::new(at.x + f.dx_m, at.y + f.dy_m);
        }
        for f in self.biased.iter().filter(|f| f.rsu == rsu && t >= f.onset_s) {
            bias += f.bias_db;
        }
        let real = mean_db(nalgebra::distance(&p, &at)) + bias;
        let downlink = match self.spoofers.iter().find(|f| f.rsu == rsu && t >= f.onset_s) {
            Some(s) => mean_db(nalgebra::distance(&p, &Position::new(s.x_m, s.y_m))) + s.power_offset_db,
            None => real,
        };
        (downlink, real)
    }

    /// The forging of beacons sent as `sender` at `t`: `Some((fraction, shift_db))`.
    pub(crate) fn forging(&self, sender: RsuId, t: f64) -> Option<(f64, f64)> {
        self.forged_beacons.iter().find(|f| f.rsu == sender && t >= f.onset_s).map(|f| (f.fraction, f.shift_db))
    }
}

/// Writes `faults.csv`: `kind,rsu,onset_s,p1,p2` (the [`FaultTruth::parameters`]).
///
/// # Errors
/// What `w` returns.
pub fn write_fault_truth(w: &mut impl std::io::Write, faults: &[FaultTruth]) -> std::io::Result<()> {
    writeln!(w, "kind,rsu,onset_s,p1,p2")?;
    for f in faults {
        writeln!(w, "{},{},{:.3},{:.3},{:.3}", f.kind, f.rsu, f.onset_s, f.parameters.0, f.parameters.1)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_table_is_no_fault_and_keeps_the_mean() {
        let f = FaultConfig::default();
        assert!(f.is_empty());
        let (a, b) = f.link_means(RsuId::from(3), Position::new(0.0, 0.0), Position::new(30.0, 0.0), 5.0, |d| -d);
        assert!((a + 30.0).abs() < 1e-12 && (b + 30.0).abs() < 1e-12);
    }

    #[test]
    fn a_displaced_rsu_changes_the_distance_after_its_onset_only() {
        let f = FaultConfig {
            displaced: vec![DisplacedRsu { rsu: RsuId::from(3), dx_m: 20.0, dy_m: 0.0, onset_s: 10.0 }],
            ..Default::default()
        };
        let m = |t| f.link_means(RsuId::from(3), Position::new(0.0, 0.0), Position::new(30.0, 0.0), t, |d| -d);
        assert!((m(9.9).0 + 30.0).abs() < 1e-12);
        assert!((m(10.0).0 + 10.0).abs() < 1e-12 && (m(10.0).1 + 10.0).abs() < 1e-12);
    }

    #[test]
    fn a_spoofer_reaches_the_vehicle_log_only() {
        let f = FaultConfig {
            spoofers: vec![Spoofer { rsu: RsuId::from(1), x_m: 100.0, y_m: 0.0, power_offset_db: 3.0, onset_s: 0.0 }],
            ..Default::default()
        };
        let (j, i) = f.link_means(RsuId::from(1), Position::new(0.0, 0.0), Position::new(30.0, 0.0), 1.0, |d| -d);
        assert!((j - (-70.0 + 3.0)).abs() < 1e-12 && (i + 30.0).abs() < 1e-12);
    }

    #[test]
    fn a_fraction_outside_the_unit_interval_is_refused() {
        let f = FaultConfig {
            forged_beacons: vec![ForgedBeacons { rsu: RsuId::from(1), fraction: 1.5, shift_db: 6.0, onset_s: 0.0 }],
            ..Default::default()
        };
        assert!(f.validate().is_err());
    }

    fn short() -> crate::Scenario {
        crate::Scenario::preset("elevated").unwrap().with_road_length_m(300.0).unwrap()
    }

    #[test]
    fn a_fault_free_scenario_writes_no_faults_table_and_no_fault_file() {
        let s = short();
        assert!(!s.to_toml_string().unwrap().contains("faults"));
        let sim = crate::simulate(&s, 1).unwrap();
        assert!(sim.faults.is_empty());
        assert_eq!(sim.output_files(), crate::io::OUTPUT_FILES.to_vec());
    }

    #[test]
    fn a_biased_rsu_shifts_only_its_own_readings_and_its_truth_is_written() {
        let toml = format!(
            "{}\n[[faults.biased]]\nrsu = 3\nbias_db = 6.0\nonset_s = 5.0\n",
            short().to_toml_string().unwrap()
        );
        let s = crate::Scenario::from_toml_str(&toml, "test").unwrap();
        assert_eq!(s.faults.biased.len(), 1);
        assert_eq!(crate::Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again").unwrap(), s);
        let (clean, faulty) = (crate::simulate(&short(), 2).unwrap(), crate::simulate(&s, 2).unwrap());
        assert_eq!(clean.vehicle_log.len(), faulty.vehicle_log.len());
        for (a, b) in clean.vehicle_log.iter().zip(&faulty.vehicle_log) {
            let shift = b.rssi_dbm - a.rssi_dbm;
            if a.rsu == RsuId::from(3) && a.time_s >= 5.0 {
                assert!((shift - 6.0).abs() < 0.011, "{shift}");
            } else {
                assert!(shift.abs() < 1e-9);
            }
        }
        assert_eq!(clean.beacons, faulty.beacons);
        let mut csv = Vec::new();
        faulty.write_output("faults.csv", &mut csv).unwrap();
        assert_eq!(String::from_utf8(csv).unwrap(), "kind,rsu,onset_s,p1,p2\nbiased,3,5.000,6.000,0.000\n");
    }

    #[test]
    fn forged_beacons_shift_about_the_stated_fraction_of_one_senders_beacons() {
        let mut s = short();
        s.faults.forged_beacons.push(ForgedBeacons {
            rsu: RsuId::from(2),
            fraction: 0.3,
            shift_db: 10.0,
            onset_s: 0.0,
        });
        let (clean, forged) = (crate::simulate(&short(), 4).unwrap(), crate::simulate(&s, 4).unwrap());
        let (mut n, mut shifted) = (0, 0);
        for (a, b) in clean.beacons.iter().zip(&forged.beacons) {
            let d = b.rssi_dbm - a.rssi_dbm;
            if a.sender == RsuId::from(2) {
                n += 1;
                shifted += usize::from((d - 10.0).abs() < 0.011);
            } else {
                assert!(d.abs() < 1e-9);
            }
        }
        let share = shifted as f64 / n as f64;
        assert!(n > 100 && (share - 0.3).abs() < 0.1, "{shifted} of {n}");
    }

    #[test]
    fn an_unknown_rsu_id_is_refused_by_simulate() {
        let mut s = short();
        s.faults.biased.push(BiasedRsu { rsu: RsuId::from(9999), bias_db: 1.0, onset_s: 0.0 });
        assert!(crate::simulate(&s, 1).is_err());
    }
}
