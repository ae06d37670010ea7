//! Coarse positioning for CV2X-LOCA (stage 2, §III-C).
//!
//! (Overview written below.)

mod config;
mod conic;
mod error;
mod estimator;
mod instance;
#[cfg(feature = "psd-cone")]
mod psd;
mod socp;

pub use clarabel::solver::SolverStatus;
pub use config::{Formulation, Penalty, SdpConfig};
pub use error::{Error, Result};
pub use estimator::{SdpEstimator, SdpFix};
