//! `cargo xtask`: project automation, wired as in matklad's xtask pattern
//! (`.cargo/config.toml`: `xtask = "run --package xtask --"`).
//!
//! Tasks: `tidy` (repository hygiene). The reproduction of the paper's tables arrives
//! with its issue.

use std::path::Path;

mod tidy;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    match args.first().map(String::as_str) {
        Some("tidy") => {
            let violations = tidy::check(&root)?;
            for v in &violations {
                eprintln!("{}: {}", v.path.display(), v.what);
            }
            anyhow::ensure!(violations.is_empty(), "{} tidy violation(s)", violations.len());
            println!("tidy: ok");
            Ok(())
        }
        other => anyhow::bail!("unknown task {other:?}; available: tidy"),
    }
}
