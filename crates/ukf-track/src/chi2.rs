//! The χ² distribution for the innovation gate and the consistency tests (NIS, NEES):
//! the workspace's one implementation, [`cv2x_rss_model::chi2`], re-exported so that
//! `cv2x_ukf_track::chi2` keeps its paths.

pub use cv2x_rss_model::chi2::{chi2_cdf, chi2_quantile, chi2_sf, chi2_upper_quantile};
