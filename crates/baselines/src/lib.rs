//! The comparison methods of the CV2X-LOCA paper's Table III.

mod error;
mod geometry;
mod lls;
mod ls_ekf;
mod ls_ts;
mod ml_true;
mod sdp_lsre;
#[cfg(test)]
mod test_support;
mod wcl;
mod wcl_ts;
mod wlls;

pub use error::{Error, Result};
pub use geometry::{COLLINEARITY_TOL, ReferenceRsu};
pub use lls::{Lls, LlsConfig};
pub use ls_ekf::{LsEkf, LsEkfConfig};
pub use ls_ts::{LsTs, LsTsConfig, TaylorStart};
pub use ml_true::{GroundTruth, MlTrue, MlTrueConfig};
pub use sdp_lsre::{SdpLsre, SdpLsreConfig};
pub use wcl::{Wcl, WclConfig};
pub use wcl_ts::{WclTs, WclTsConfig};
pub use wlls::{Wlls, WllsConfig};
