//! Subcommand implementations of the `cv2x-loca` binary, one module each.
