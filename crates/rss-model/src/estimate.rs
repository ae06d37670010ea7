//! What every localization method returns, and the two traits all twelve methods of the
//! paper's Table III implement.
//!
//! A [`PositionEstimator`] turns one [`Epoch`] into a position (LLS, WCL, the SDP of
//! Eq. 14, …). A [`Tracker`] consumes a time-ordered sequence of epochs of one vehicle and
//! carries state between them (LS-EKF, SDP-ML-KF, CV2X-LOCA's UKF, …). Any estimator is
//! also a tracker through [`PerSnapshot`], so a harness can drive every method the same way.

use nalgebra::Matrix2;

use crate::deployment::Epoch;
use crate::method::MethodId;
use crate::types::Position;

bitflags::bitflags! {
    /// How an [`Estimate`] was obtained. The empty set means "a normal fix".
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct EstimateFlags: u32 {
        /// The solver stopped at `AlmostSolved`: usable, reduced accuracy.
        const ALMOST_SOLVED = 1 << 0;
        /// No measurement update happened (fewer than three RSUs, or the fix failed):
        /// the position is the motion model's prediction.
        const PREDICT_ONLY = 1 << 1;
        /// An iterative method hit its iteration cap before its tolerance.
        const NOT_CONVERGED = 1 << 2;
        /// The primary method failed and a documented fallback produced the position.
        const FALLBACK = 1 << 3;
        /// The measurement was rejected by the innovation (χ²) gate.
        const GATED = 1 << 4;
        /// At least one RSU used the nominal path-loss exponent because it had no
        /// usable C-RSU anchor.
        const NOMINAL_GAMMA = 1 << 5;
        /// The method was given the true position (ML-True): an oracle, not a method
        /// a vehicle can run.
        const ORACLE = 1 << 6;
        /// The first estimate of a track (the filter was initialised from it).
        const INITIALISED = 1 << 7;
        /// The position fails the plausibility check of
        /// [`Plausibility`](crate::Plausibility): farther from every heard RSU than the
        /// model can hear, or far outside their hull. Trackers treat such a fix as
        /// missing; evaluations report it apart.
        const IMPLAUSIBLE = 1 << 8;
        /// The track was restarted at this estimate (after a time gap longer than the
        /// tracker's limit, or a covariance that stopped being positive definite).
        const RESTARTED = 1 << 9;
        /// A fixed-interval smoothed estimate (offline, `localize --smooth`): it used the
        /// vehicle's later readings too, so it is not what a vehicle knew at the time.
        const SMOOTHED = 1 << 10;
    }
}

impl EstimateFlags {
    /// The flags as `|`-separated lower-case names (`"predict_only|fallback"`), empty
    /// for none: the form used in output CSV files.
    pub fn names(&self) -> String {
        self.iter_names().map(|(n, _)| n.to_ascii_lowercase()).collect::<Vec<_>>().join("|")
    }
}

/// A position estimate with its provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The instant the estimate refers to (s).
    pub time_s: f64,
    /// The estimated position (m).
    pub position: Position,
    /// The method's own covariance of `position` (m²), if it has one (filters do).
    pub covariance: Option<Matrix2<f64>>,
    /// The method that produced the position (a fallback names itself).
    pub method: MethodId,
    /// How the estimate was obtained.
    pub flags: EstimateFlags,
}

impl Estimate {
    /// A plain fix without covariance or flags.
    pub fn fix(time_s: f64, position: Position, method: MethodId) -> Self {
        Estimate { time_s, position, covariance: None, method, flags: EstimateFlags::empty() }
    }
}

/// A per-snapshot localization method: one epoch in, one position out.
pub trait PositionEstimator {
    /// The method's error type.
    type Error: std::error::Error + Send + Sync + 'static;

    /// The method (its name is Table III's: `LLS`, `WCL`, …).
    fn method(&self) -> MethodId;

    /// Estimates the vehicle's position from one epoch.
    ///
    /// # Errors
    /// Fewer readings than the method needs, non-finite input, or a numerical failure.
    fn estimate(&self, epoch: &Epoch) -> Result<Estimate, Self::Error>;
}

/// A sequential localization method over the time-ordered epochs of one vehicle.
pub trait Tracker {
    /// The method's error type.
    type Error: std::error::Error + Send + Sync + 'static;

    /// The method.
    fn method(&self) -> MethodId;

    /// Consumes the next epoch (time must not decrease) and returns the current estimate.
    /// An epoch with fewer than three observations is a predict-only step once the
    /// tracker is initialised.
    ///
    /// # Errors
    /// Time going backwards, or no position available yet (e.g. the very first epochs
    /// are not locatable).
    fn step(&mut self, epoch: &Epoch) -> Result<Estimate, Self::Error>;

    /// Forgets all state: the next [`Tracker::step`] starts a new track.
    fn reset(&mut self);

    /// The coarse (per-snapshot) fix behind the last estimate, for a tracker built on
    /// one (CV2X-LOCA's SDP fix, LS-EKF's LS start, …); `None` by default.
    fn last_coarse(&self) -> Option<&Estimate> {
        None
    }
}

/// Runs a [`PositionEstimator`] as a stateless [`Tracker`].
#[derive(Debug, Clone)]
pub struct PerSnapshot<E>(pub E);

impl<E: PositionEstimator> Tracker for PerSnapshot<E> {
    type Error = E::Error;

    fn method(&self) -> MethodId {
        self.0.method()
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate, Self::Error> {
        self.0.estimate(epoch)
    }

    fn reset(&mut self) {}
}

/// An estimator "A, else B": `primary`'s fix, or — where it fails on an epoch with
/// enough readings for a fix — `fallback`'s, flagged [`EstimateFlags::FALLBACK`] and
/// named by the fallback's own [`MethodId`].
///
/// Too few readings is not a failure of the primary method, so it is not covered: the
/// epoch stays an error (a filter then predicts through it). When both fail, the
/// primary's error is returned, since it says why the method the user chose gave no fix.
#[derive(Debug, Clone)]
pub struct OrElse<A, B> {
    /// The method whose fixes are wanted.
    pub primary: A,
    /// The method that replaces a failed fix.
    pub fallback: B,
}

impl<A: PositionEstimator, B: PositionEstimator> PositionEstimator for OrElse<A, B> {
    type Error = A::Error;

    fn method(&self) -> MethodId {
        self.primary.method()
    }

    fn estimate(&self, epoch: &Epoch) -> Result<Estimate, Self::Error> {
        match self.primary.estimate(epoch) {
            Ok(e) => Ok(e),
            Err(primary_error) if epoch.is_locatable() => match self.fallback.estimate(epoch) {
                Ok(mut e) => {
                    e.flags |= EstimateFlags::FALLBACK;
                    Ok(e)
                }
                Err(_) => Err(primary_error),
            },
            Err(primary_error) => Err(primary_error),
        }
    }
}

/// A boxed tracker is a tracker, so registries can hand out `Box<dyn Tracker<…>>`.
impl<T: Tracker + ?Sized> Tracker for Box<T> {
    type Error = T::Error;

    fn method(&self) -> MethodId {
        (**self).method()
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate, Self::Error> {
        (**self).step(epoch)
    }

    fn reset(&mut self) {
        (**self).reset();
    }

    fn last_coarse(&self) -> Option<&Estimate> {
        (**self).last_coarse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_names_are_lower_case_and_pipe_separated() {
        assert_eq!(EstimateFlags::empty().names(), "");
        assert_eq!((EstimateFlags::PREDICT_ONLY | EstimateFlags::FALLBACK).names(), "predict_only|fallback");
    }

    /// A test estimator: fails on epochs whose first RSSI is below `floor`, else returns
    /// the first RSU's position.
    struct FirstRsu {
        id: MethodId,
        floor: f64,
    }

    impl PositionEstimator for FirstRsu {
        type Error = crate::Error;
        fn method(&self) -> MethodId {
            self.id
        }
        fn estimate(&self, epoch: &Epoch) -> Result<Estimate, crate::Error> {
            let o = epoch.observations.first().ok_or(crate::Error::TooFewReadings { needed: 1, got: 0 })?;
            if o.rssi_dbm < self.floor {
                return Err(crate::Error::NonFinite { name: "test" });
            }
            Ok(Estimate::fix(epoch.time_s, o.rsu_position, self.id))
        }
    }

    fn epoch_with(n: u32, rssi_dbm: f64) -> Epoch {
        let path_loss = crate::LogDistance::new(-40.0, 3.0, 1.0, 2.0).unwrap();
        let observations = (0..n)
            .map(|i| crate::Observation {
                rsu: crate::RsuId::from(i),
                rsu_position: Position::new(f64::from(i), 0.0),
                rssi_dbm,
                path_loss,
            })
            .collect();
        Epoch { vehicle: crate::VehicleId::simulated(1), time_s: 2.0, observations }
    }

    #[test]
    fn or_else_falls_back_only_on_a_failed_locatable_epoch_and_names_the_fallback() {
        let both = OrElse {
            primary: FirstRsu { id: MethodId::Sdp, floor: -80.0 },
            fallback: FirstRsu { id: MethodId::Wcl, floor: -200.0 },
        };
        assert_eq!(both.method(), MethodId::Sdp);
        let fine = both.estimate(&epoch_with(3, -60.0)).unwrap();
        assert_eq!((fine.method, fine.flags), (MethodId::Sdp, EstimateFlags::empty()));
        let replaced = both.estimate(&epoch_with(3, -90.0)).unwrap();
        assert_eq!((replaced.method, replaced.flags), (MethodId::Wcl, EstimateFlags::FALLBACK));
        // Two readings: not locatable, so the primary's failure stands.
        assert!(both.estimate(&epoch_with(2, -90.0)).is_err());
        // Both fail: the primary's error.
        let neither = OrElse {
            primary: FirstRsu { id: MethodId::Sdp, floor: -80.0 },
            fallback: FirstRsu { id: MethodId::Wcl, floor: -85.0 },
        };
        assert_eq!(neither.estimate(&epoch_with(3, -90.0)), Err(crate::Error::NonFinite { name: "test" }));
    }

    #[test]
    fn estimates_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Estimate>();
        check::<EstimateFlags>();
        check::<crate::Deployment>();
    }
}
