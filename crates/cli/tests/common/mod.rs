//! Helpers shared by the command-line tests: temporary directories, running the built
//! binary, and asserting a clean failure.

#![allow(dead_code)] // Each test binary uses its own subset.

use std::path::PathBuf;
use std::process::{Command, Output};

/// A fresh directory under the system temp dir, unique to this test process, the test
/// file (`suite`) and `name`.
pub fn temp_dir(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cv2x-loca-cli-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The built `cv2x-loca` binary.
pub fn cv2x_loca() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cv2x-loca"))
}

/// Runs the binary with `args`.
pub fn run(args: &[&str]) -> Output {
    cv2x_loca().args(args).output().unwrap()
}

/// Asserts a clean failure: exit code 1, a message containing every `needle`, no panic.
pub fn fails_with(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}
