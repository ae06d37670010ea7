//! CV2X-LOCA: localize vehicles from the signal strength of C-V2X roadside units.
//!
//! This facade re-exports the stage crates under short names; the four-stage `Pipeline`
//! is added by the pipeline issue.

pub use rss_model as model;
pub use scenario;
