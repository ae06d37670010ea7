//! Subcommand implementations of the `cv2x-loca` binary, one module each.

pub mod calibrate;
pub mod evaluate;
pub mod simulate;
