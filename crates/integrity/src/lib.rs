//! Integrity of RSS localization (issue 15): is a fix to be trusted, which RSU is
//! faulty, and how far can the fix be off?
//!
//! # Brief overview
//! - [`ml_fix`] → [`MlFix`]: the ML fix of Eq. 2 refined from a start (the SDP fix),
//!   with its covariance, residuals and normalised residuals.
//! - [`Integrity::check`] → [`FixIntegrity`]: the χ² residual test at a set false-alarm
//!   probability, solution separation and exclusion of one RSU for N ≥ 4 (detection
//!   only at N = 3), and the protection level (fault-free and single-fault);
//!   [`Integrity::pl_m`] is the same level as one optional number per fix, for a track
//!   writer's `pl_m` column.
//! - [`RsuMonitor`]: a two-sided CUSUM per RSU over the stream of (time, RSU,
//!   normalised residual) of every vehicle → [`RsuHealth`]: which RSU is suspected,
//!   since when, with what evidence.
//! - [`MonitorGate`]: which fixes' residuals feed the monitor (well-conditioned fixes
//!   only, clipped), the one gate of the integrity table and of `localize --integrity`.
//! - [`GammaAllowance`]: the monitor's allowance for the error of C-RSU's γ̂ (its
//!   standard errors propagated through each fix), which keeps the design false-alarm
//!   rate for any in-control mean those errors can produce.
//! - [`SignatureMonitor`]: per RSU, a block-wise likelihood-ratio test of a power bias
//!   and a displacement against their residual signature → [`SignatureHealth`] with the
//!   fault's estimate ([`FaultEstimate`]: by how many dB, by how many metres, where);
//!   it sees a displaced RSU whose residuals change sign along a pass, which the CUSUM's
//!   mean does not.
//! - [`chi2_quantile`], [`k_factor`]: thresholds without a statistics dependency.
//!
//! Everything is deterministic, without global state; errors are [`Error`]. The fault
//! model, the thresholds, the measured table and what remains undetectable are in
//! `docs/integrity.md`.
//!
//! # Example
//! ```
//! use cv2x_integrity::{CusumConfig, Integrity, IntegrityConfig, RsuMonitor};
//! use cv2x_rss_model::{Epoch, LogDistance, VehicleId, Observation, Position, RsuId};
//!
//! let model = LogDistance::new(-40.0, 2.7, 1.0, 2.0)?;
//! let rsus = [(0.0, -3.0), (60.0, -3.0), (30.0, 13.0)];
//! let integrity = Integrity::new(IntegrityConfig::default())?;
//! let mut monitor = RsuMonitor::new(CusumConfig { drift: 0.5, threshold: 5.0 })?;
//! for k in 0..40 {
//!     // A vehicle moving along the road; RSU 2 reads 8 dB too strong (a power fault).
//!     let truth = Position::new(10.0 + k as f64, 5.0);
//!     let observations = rsus.iter().enumerate().map(|(i, &(x, y))| {
//!         let p = Position::new(x, y);
//!         let bias = if i == 2 { 8.0 } else { 0.0 };
//!         Observation { rsu: RsuId::from(i as u32), rsu_position: p, path_loss: model,
//!             rssi_dbm: model.mean_rssi_dbm(nalgebra::distance(&truth, &p)) + bias }
//!     }).collect();
//!     let epoch = Epoch { vehicle: VehicleId::simulated(1), time_s: k as f64, observations };
//!     let check = integrity.check(&epoch, truth)?;
//!     assert!(check.protection_level_m > 0.0);
//!     for (rsu, z) in check.full.rsus.iter().zip(&check.full.normalized) {
//!         monitor.observe(epoch.time_s, *rsu, *z)?;
//!     }
//! }
//! assert!(monitor.report().iter().any(|h| h.suspected()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod chi2;
pub mod error;
pub mod fix;
pub mod monitor;
pub mod raim;
pub mod signature;

pub use chi2::{chi2_quantile, chi2_sf, k_factor};
pub use error::{Error, Result};
pub use fix::{MlFix, ml_fix};
pub use monitor::{
    AllowanceChoice, AllowanceForm, CusumConfig, GammaAllowance, MonitorGate, RsuHealth, RsuMonitor, siegmund_arl,
    siegmund_arl_with_mean, two_sided_arl,
};
pub use raim::{FixIntegrity, FixStatus, Integrity, IntegrityConfig, Separation};
pub use signature::{FaultEstimate, SignatureConfig, SignatureHealth, SignatureMonitor};

/// The README's code blocks, compiled as doc tests so that the README stays correct.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn public_types_are_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Integrity>();
        check::<RsuMonitor>();
        check::<FixIntegrity>();
        check::<GammaAllowance>();
        check::<SignatureMonitor>();
        check::<Error>();
    }
}
