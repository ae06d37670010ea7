//! Subcommand implementations of the `cv2x-loca` binary, one module each.

pub mod calibrate;
pub mod evaluate;
pub mod inputs;
pub mod localize;
pub mod match_cmd;
pub mod methods;
pub mod plot;
pub mod simulate;
