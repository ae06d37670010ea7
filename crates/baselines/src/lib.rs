//! The comparison methods of the CV2X-LOCA paper's Table III.

mod calibration;
mod cf_ls_ukf;
mod error;
mod geometry;
mod grnn_ukf;
mod lls;
mod ls_ekf;
mod ls_ts;
mod ml_true;
mod registry;
mod sdp_lsre;
mod sdp_ml_kf;
#[cfg(test)]
mod test_support;
mod wcl;
mod wcl_ts;
mod wlls;

pub use calibration::{Calibration, CalibrationPair};
pub use cf_ls_ukf::{CfLs, CfLsUkf, CfLsUkfConfig, CurveFit};
pub use error::{Error, Result};
pub use geometry::{COLLINEARITY_TOL, ReferenceRsu};
pub use grnn_ukf::{Grnn, GrnnConfig, GrnnLls, GrnnUkf, GrnnUkfConfig};
pub use lls::{Lls, LlsConfig};
pub use ls_ekf::{LsEkf, LsEkfConfig};
pub use ls_ts::{LsTs, LsTsConfig, TaylorStart};
pub use ml_true::{GroundTruth, MlTrue, MlTrueConfig};
pub use registry::{BoxedTracker, Method, MethodInfo, MethodInputs, Needs, build, methods};
pub use sdp_lsre::{SdpLsre, SdpLsreConfig};
pub use sdp_ml_kf::{SdpMlKf, SdpMlKfConfig};
pub use wcl::{Wcl, WclConfig};
pub use wcl_ts::{WclTs, WclTsConfig};
pub use wlls::{Wlls, WllsConfig};
