//! The RSU deployment and the per-RSU path-loss models, and the resolution of a raw
//! [`Snapshot`] into an [`Epoch`] of self-contained observations.
//!
//! Estimators never look anything up: every [`Observation`] carries its RSU's position
//! and the path-loss model to use for it, so a C-RSU-corrected exponent γ̂ᵢ (Eq. 21)
//! reaches the estimator simply by being set on the deployment.

use std::collections::BTreeMap;

use crate::error::{Error, Result};
use crate::path_loss::LogDistance;
use crate::types::{Position, Rsu, RsuId, Snapshot, VehicleId};

/// One RSSI reading with everything an estimator needs to use it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The RSU.
    pub rsu: RsuId,
    /// The RSU's position φᵢ (m).
    pub rsu_position: Position,
    /// The measured RSSI Pᵢ (dBm).
    pub rssi_dbm: f64,
    /// The path-loss model of this link (P0, γᵢ, d0, σ).
    pub path_loss: LogDistance,
}

impl Observation {
    /// The range estimate of Eq. 19 for this reading (m).
    pub fn range_m(&self) -> f64 {
        self.path_loss.range_m(self.rssi_dbm)
    }

    /// The squared-range estimate β² of Eq. 8 for this reading (m²).
    pub fn squared_range_m2(&self) -> f64 {
        self.path_loss.squared_range_m2(self.rssi_dbm)
    }
}

/// The observations of one vehicle at one instant, resolved against a [`Deployment`].
#[derive(Debug, Clone, PartialEq)]
pub struct Epoch {
    /// The vehicle.
    pub vehicle: VehicleId,
    /// The instant (s).
    pub time_s: f64,
    /// One observation per RSU heard, sorted by RSU id. May hold fewer than three
    /// (a tracker predicts through such an epoch; a per-snapshot estimator rejects it).
    pub observations: Vec<Observation>,
}

impl Epoch {
    /// Whether the epoch alone determines a position (at least three observations).
    pub fn is_locatable(&self) -> bool {
        self.observations.len() >= Snapshot::MIN_READINGS_FOR_FIX
    }

    /// The RSU positions of the observations, in order.
    pub fn rsu_positions(&self) -> impl Iterator<Item = Position> + '_ {
        self.observations.iter().map(|o| o.rsu_position)
    }

    /// Checks the epoch is usable by a single-snapshot estimator: at least `needed`
    /// observations, all values finite.
    ///
    /// # Errors
    /// [`Error::TooFewReadings`] or [`Error::NonFinite`].
    pub fn require(&self, needed: usize) -> Result<()> {
        if self.observations.len() < needed {
            return Err(Error::TooFewReadings { needed, got: self.observations.len() });
        }
        for o in &self.observations {
            if !o.rssi_dbm.is_finite() {
                return Err(Error::NonFinite { name: "rssi_dbm" });
            }
            if !(o.rsu_position.x.is_finite() && o.rsu_position.y.is_finite()) {
                return Err(Error::NonFinite { name: "rsu_position" });
            }
        }
        Ok(())
    }
}

/// The known RSUs, a nominal path-loss model, and optional per-RSU models.
#[derive(Debug, Clone, PartialEq)]
pub struct Deployment {
    rsus: BTreeMap<RsuId, Rsu>,
    nominal: LogDistance,
    per_rsu: BTreeMap<RsuId, LogDistance>,
}

impl Deployment {
    /// The largest accepted |x| or |y| of an RSU (m): beyond any projected coordinate
    /// (the Earth's circumference is 4·10⁷ m).
    pub const MAX_COORDINATE_M: f64 = 1e8;

    /// A deployment in which every link uses the `nominal` model.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite RSU coordinate; [`Error::InvalidParameter`]
    /// for a coordinate beyond [`Deployment::MAX_COORDINATE_M`] (name `rsu.position`) or
    /// an id that appears twice (name `rsu.id`).
    pub fn new(rsus: impl IntoIterator<Item = Rsu>, nominal: LogDistance) -> Result<Self> {
        let mut map = BTreeMap::new();
        for r in rsus {
            if !(r.position.x.is_finite() && r.position.y.is_finite()) {
                return Err(Error::NonFinite { name: "rsu.position" });
            }
            let far = r.position.x.abs().max(r.position.y.abs());
            if far > Self::MAX_COORDINATE_M {
                return Err(Error::invalid(
                    "rsu.position",
                    far,
                    format!("RSU {}: coordinates must lie within ±1e8 m (UTM northings reach 1e7 m)", r.id),
                ));
            }
            if map.insert(r.id, r).is_some() {
                return Err(Error::invalid_text("rsu.id", r.id.to_string(), "duplicate RSU id"));
            }
        }
        Ok(Deployment { rsus: map, nominal, per_rsu: BTreeMap::new() })
    }

    /// Uses `model` for every link of RSU `id` (e.g. its C-RSU-corrected γ̂ᵢ).
    ///
    /// # Errors
    /// [`Error::UnknownRsu`] if the deployment has no RSU `id`.
    pub fn set_path_loss(&mut self, id: RsuId, model: LogDistance) -> Result<()> {
        if !self.rsus.contains_key(&id) {
            return Err(Error::UnknownRsu(id));
        }
        self.per_rsu.insert(id, model);
        Ok(())
    }

    /// Drops every per-RSU model: all links use the nominal model again.
    pub fn clear_per_rsu_path_loss(&mut self) {
        self.per_rsu.clear();
    }

    /// The nominal model.
    pub fn nominal(&self) -> &LogDistance {
        &self.nominal
    }

    /// The model used for the links of RSU `id` (its own if set, else the nominal one).
    pub fn path_loss(&self, id: RsuId) -> &LogDistance {
        self.per_rsu.get(&id).unwrap_or(&self.nominal)
    }

    /// Whether RSU `id` has its own model.
    pub fn has_own_path_loss(&self, id: RsuId) -> bool {
        self.per_rsu.contains_key(&id)
    }

    /// The RSU with identifier `id`.
    pub fn rsu(&self, id: RsuId) -> Option<&Rsu> {
        self.rsus.get(&id)
    }

    /// All RSUs, by increasing id.
    pub fn rsus(&self) -> impl ExactSizeIterator<Item = &Rsu> + '_ {
        self.rsus.values()
    }

    /// Resolves a snapshot: looks up each reading's RSU and model.
    ///
    /// # Errors
    /// [`Error::UnknownRsu`] if a reading names an RSU this deployment lacks.
    pub fn resolve(&self, snapshot: &Snapshot) -> Result<Epoch> {
        let observations = snapshot
            .readings
            .iter()
            .map(|r| {
                let rsu = self.rsus.get(&r.rsu).ok_or(Error::UnknownRsu(r.rsu))?;
                Ok(Observation {
                    rsu: r.rsu,
                    rsu_position: rsu.position,
                    rssi_dbm: r.rssi_dbm,
                    path_loss: *self.path_loss(r.rsu),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Epoch { vehicle: snapshot.vehicle, time_s: snapshot.time_s, observations })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Reading;

    fn deployment() -> Deployment {
        let rsus = (0..3).map(|i| Rsu { id: RsuId::from(i), position: Position::new(60.0 * f64::from(i), 0.0) });
        Deployment::new(rsus, LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap()).unwrap()
    }

    #[test]
    fn coordinates_of_1e308_m_are_refused() {
        let m = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let far = Rsu { id: RsuId::from(1), position: Position::new(1e308, 0.0) };
        assert!(matches!(Deployment::new([far], m), Err(Error::InvalidParameter { name: "rsu.position", .. })));
        let utm = Rsu { id: RsuId::from(1), position: Position::new(500_000.0, 4_649_776.0) };
        assert!(Deployment::new([utm], m).is_ok());
    }

    #[test]
    fn resolve_attaches_positions_and_per_rsu_models() {
        let mut d = deployment();
        let own = d.nominal().with_exponent(4.0).unwrap();
        d.set_path_loss(RsuId::from(1), own).unwrap();
        let snap = Snapshot {
            vehicle: VehicleId::simulated(1),
            time_s: 1.5,
            readings: vec![
                Reading { rsu: RsuId::from(0), rssi_dbm: -70.0 },
                Reading { rsu: RsuId::from(1), rssi_dbm: -80.0 },
            ],
        };
        let e = d.resolve(&snap).unwrap();
        assert_eq!(e.observations[1].rsu_position, Position::new(60.0, 0.0));
        assert_eq!(e.observations[0].path_loss, *d.nominal());
        assert_eq!(e.observations[1].path_loss, own);
        assert!(!e.is_locatable());
        assert!(matches!(e.require(3), Err(Error::TooFewReadings { needed: 3, got: 2 })));
    }

    #[test]
    fn unknown_and_duplicate_rsus_are_errors() {
        let mut d = deployment();
        assert_eq!(d.set_path_loss(RsuId::from(9), *d.nominal()), Err(Error::UnknownRsu(RsuId::from(9))));
        let snap = Snapshot {
            vehicle: VehicleId::simulated(1),
            time_s: 0.0,
            readings: vec![Reading { rsu: RsuId::from(9), rssi_dbm: -70.0 }],
        };
        assert_eq!(d.resolve(&snap), Err(Error::UnknownRsu(RsuId::from(9))));
        let twice = [
            Rsu { id: RsuId::from(0), position: Position::origin() },
            Rsu { id: RsuId::from(0), position: Position::new(1.0, 0.0) },
        ];
        assert!(Deployment::new(twice, *d.nominal()).is_err());
    }

    #[test]
    fn require_rejects_non_finite_rssi() {
        let d = deployment();
        let snap = Snapshot {
            vehicle: VehicleId::simulated(1),
            time_s: 0.0,
            readings: (0..3)
                .map(|i| Reading { rsu: RsuId::from(i), rssi_dbm: if i == 2 { f64::NAN } else { -60.0 } })
                .collect(),
        };
        let e = d.resolve(&snap).unwrap();
        assert_eq!(e.require(3), Err(Error::NonFinite { name: "rssi_dbm" }));
    }
}
