//! One plausibility check for the output of every method: a position that the readings
//! it came from cannot support is flagged [`EstimateFlags::IMPLAUSIBLE`] instead of
//! being passed on silently (a linearised least-squares fix 11 km from every RSU, a
//! solver's y = −5.7·10⁷ m on valid readings).
//!
//! A position is implausible when
//! - it is farther than [`Plausibility::max_range_m`] from **every** RSU heard — no RSU
//!   can be heard from there — or
//! - it lies more than [`Plausibility::hull_margin_m`] outside the bounding box of the
//!   RSUs heard, widened by that margin (RSS alone carries no information that far out:
//!   the geometry dilutes every range error).
//!
//! Both are settings; the defaults (1 km, 200 m) are loose on purpose — a C-V2X sidelink
//! reaches a few hundred metres to about a kilometre, and a vehicle is rarely more than
//! a road's width outside the RSUs it hears — so that only absurd positions are caught.

use crate::deployment::Epoch;
use crate::error::Result;
use crate::estimate::{Estimate, EstimateFlags};
use crate::param;
use crate::types::Position;

/// The plausibility check (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// No heard RSU farther than this can be heard (m). Default 1000 m.
    pub max_range_m: f64,
    /// How far outside the heard RSUs' bounding box a position may lie (m). Default
    /// 200 m.
    pub hull_margin_m: f64,
}

impl Default for Plausibility {
    fn default() -> Self {
        Plausibility { max_range_m: 1000.0, hull_margin_m: 200.0 }
    }
}

impl Plausibility {
    /// Checks the settings.
    ///
    /// # Errors
    /// A setting that is not a positive finite number.
    pub fn validate(&self) -> Result<()> {
        param::positive("max_range_m", self.max_range_m)?;
        param::positive("hull_margin_m", self.hull_margin_m)?;
        Ok(())
    }

    /// Whether `position` is plausible for the RSUs heard in `epoch`. A non-finite
    /// position is never plausible; an epoch without observations cannot judge, so any
    /// finite position passes.
    pub fn is_plausible(&self, epoch: &Epoch, position: &Position) -> bool {
        if !(position.x.is_finite() && position.y.is_finite()) {
            return false;
        }
        let mut rsus = epoch.rsu_positions().peekable();
        if rsus.peek().is_none() {
            return true;
        }
        let (mut lo, mut hi) =
            (Position::new(f64::INFINITY, f64::INFINITY), Position::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
        let mut nearest = f64::INFINITY;
        for r in rsus {
            nearest = nearest.min((r - position).norm());
            lo = Position::new(lo.x.min(r.x), lo.y.min(r.y));
            hi = Position::new(hi.x.max(r.x), hi.y.max(r.y));
        }
        let m = self.hull_margin_m;
        let inside =
            position.x >= lo.x - m && position.x <= hi.x + m && position.y >= lo.y - m && position.y <= hi.y + m;
        nearest <= self.max_range_m && inside
    }

    /// `estimate`, flagged [`EstimateFlags::IMPLAUSIBLE`] if its position is not
    /// plausible for `epoch`.
    pub fn flag(&self, epoch: &Epoch, mut estimate: Estimate) -> Estimate {
        if !self.is_plausible(epoch, &estimate.position) {
            estimate.flags |= EstimateFlags::IMPLAUSIBLE;
        }
        estimate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LogDistance, MethodId, Observation, RsuId, VehicleId};

    fn epoch() -> Epoch {
        let path_loss = LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let observations = [(0.0, -1.0), (60.0, 15.0), (120.0, -1.0)]
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Observation {
                rsu: RsuId::from(i as u32),
                rsu_position: Position::new(x, y),
                rssi_dbm: -70.0,
                path_loss,
            })
            .collect();
        Epoch { vehicle: VehicleId::simulated(1), time_s: 0.0, observations }
    }

    #[test]
    fn positions_near_the_rsus_pass_and_absurd_ones_are_flagged() {
        let check = Plausibility::default();
        let e = epoch();
        // On the road, and a little off it.
        assert!(check.is_plausible(&e, &Position::new(50.0, 4.0)));
        assert!(check.is_plausible(&e, &Position::new(-150.0, 4.0)));
        // The LLS fix on a σ = 10 dB drive: 11.9 km from every RSU.
        assert!(!check.is_plausible(&e, &Position::new(-5360.7, 10637.3)));
        // y = −5.7e7 m, and just beyond the margin across the road.
        assert!(!check.is_plausible(&e, &Position::new(60.0, -5.7e7)));
        assert!(!check.is_plausible(&e, &Position::new(60.0, 15.0 + 200.5)));
        assert!(!check.is_plausible(&e, &Position::new(f64::NAN, 0.0)));
        let flagged = check.flag(&e, Estimate::fix(0.0, Position::new(60.0, 400.0), MethodId::Lls));
        assert!(flagged.flags.contains(EstimateFlags::IMPLAUSIBLE));
        let fine = check.flag(&e, Estimate::fix(0.0, Position::new(60.0, 4.0), MethodId::Lls));
        assert!(fine.flags.is_empty());
    }

    #[test]
    fn settings_are_validated() {
        assert!(Plausibility::default().validate().is_ok());
        assert!(Plausibility { max_range_m: 0.0, ..Plausibility::default() }.validate().is_err());
        assert!(Plausibility { hull_margin_m: f64::NAN, ..Plausibility::default() }.validate().is_err());
    }
}
