//! What every localization method returns, and the two traits all twelve methods of the
//! paper's Table III implement.
//!
//! A [`PositionEstimator`] turns one [`Epoch`] into a position (LLS, WCL, the SDP of
//! Eq. 14, …). A [`Tracker`] consumes a time-ordered sequence of epochs of one vehicle and
//! carries state between them (LS-EKF, SDP-ML-KF, CV2X-LOCA's UKF, …). Any estimator is
//! also a tracker through [`PerSnapshot`], so a harness can drive every method the same way.

use nalgebra::Matrix2;

use crate::deployment::Epoch;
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
    /// The name of the method that produced the position (its Table III name).
    pub method: &'static str,
    /// How the estimate was obtained.
    pub flags: EstimateFlags,
}

impl Estimate {
    /// A plain fix without covariance or flags.
    pub fn fix(time_s: f64, position: Position, method: &'static str) -> Self {
        Estimate { time_s, position, covariance: None, method, flags: EstimateFlags::empty() }
    }
}

/// A per-snapshot localization method: one epoch in, one position out.
pub trait PositionEstimator {
    /// The method's error type.
    type Error: std::error::Error + Send + Sync + 'static;

    /// The method's name as printed in Table III (`"LLS"`, `"WCL"`, …).
    fn name(&self) -> &'static str;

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

    /// The method's name as printed in Table III.
    fn name(&self) -> &'static str;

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
}

/// Runs a [`PositionEstimator`] as a stateless [`Tracker`].
#[derive(Debug, Clone)]
pub struct PerSnapshot<E>(pub E);

impl<E: PositionEstimator> Tracker for PerSnapshot<E> {
    type Error = E::Error;

    fn name(&self) -> &'static str {
        self.0.name()
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate, Self::Error> {
        self.0.estimate(epoch)
    }

    fn reset(&mut self) {}
}

/// A boxed tracker is a tracker, so registries can hand out `Box<dyn Tracker<…>>`.
impl<T: Tracker + ?Sized> Tracker for Box<T> {
    type Error = T::Error;

    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn step(&mut self, epoch: &Epoch) -> Result<Estimate, Self::Error> {
        (**self).step(epoch)
    }

    fn reset(&mut self) {
        (**self).reset();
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

    #[test]
    fn estimates_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Estimate>();
        check::<EstimateFlags>();
        check::<crate::Deployment>();
    }
}
