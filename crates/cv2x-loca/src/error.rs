//! The error type of the facade: one variant per stage, wrapping the stage crate's error.

/// Everything the [`Pipeline`](crate::Pipeline) can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The shared model rejected something (an unknown RSU in a snapshot, …).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
    /// Stage 2, the coarse SDP fix.
    #[error("coarse positioning: {0}")]
    Coarse(#[from] cv2x_sdp_coarse::Error),
    /// Stage 3, the C-RSU correction.
    #[error("C-RSU correction: {0}")]
    Correction(#[from] cv2x_crsu_correct::Error),
    /// Stage 4, the trajectory filter.
    #[error("trajectory filter: {0}")]
    Tracking(#[from] cv2x_ukf_track::Error),
    /// The fallback estimator.
    #[error("fallback estimator: {0}")]
    Fallback(#[from] cv2x_baselines::Error),
    /// A pipeline setting is invalid; `name` is the setting as written in a
    /// configuration file.
    #[error("invalid pipeline setting `{name}`: {reason}")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Why it is rejected.
        reason: String,
    },
}

/// `Result` with the facade's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
