//! `cargo xtask tidy`: repository hygiene checks that rustc and clippy do not make.
//!
//! Every Rust source file must open with a `//!` module doc comment (STYLE rule 13,
//! after rust-analyzer's `TidyDocs`), and no test may carry the `ignore` attribute.

use std::path::{Path, PathBuf};

/// The directories whose `.rs` files are checked.
const ROOTS: &[&str] = &["crates", "xtask", "tests", "benches", "fuzz"];

/// A problem found by [`check`].
#[derive(Debug, PartialEq, Eq)]
pub struct Violation {
    /// The offending file, relative to the workspace root.
    pub path: PathBuf,
    /// What is wrong.
    pub what: &'static str,
}

/// Checks every `.rs` file under the workspace root `root`.
pub fn check(root: &Path) -> std::io::Result<Vec<Violation>> {
    let mut files = Vec::new();
    for r in ROOTS {
        collect_rs(&root.join(r), &mut files)?;
    }
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f)?;
        let rel = f.strip_prefix(root).unwrap_or(&f).to_path_buf();
        out.extend(check_text(&text).into_iter().map(|what| Violation { path: rel.clone(), what }));
    }
    Ok(out)
}

/// The rules applied to one file's text.
fn check_text(text: &str) -> Vec<&'static str> {
    let mut v = Vec::new();
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    // `#![...]` inner attributes may not precede the docs; a file must *open* with them.
    if !first.trim_start().starts_with("//!") {
        v.push("does not open with a `//!` doc comment");
    }
    // Built from pieces so that this file does not flag itself.
    let ignore_attr = concat!("#[", "ignore");
    if text.lines().any(|l| l.trim_start().starts_with(ignore_attr)) {
        v.push("contains an ignored test");
    }
    v
}

fn collect_rs(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if !dir.is_dir() {
        return Ok(());
    }
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if name != "target" && !name.starts_with('.') {
                collect_rs(&path, out)?;
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_without_module_docs_is_flagged() {
        assert_eq!(check_text("fn main() {}\n"), vec!["does not open with a `//!` doc comment"]);
        assert!(check_text("\n//! Docs.\nfn main() {}\n").is_empty());
        let ignored = concat!("//! Docs.\n#[", "ignore]\n#[test]\nfn t() {}\n");
        assert_eq!(check_text(ignored), vec!["contains an ignored test"]);
    }

    #[test]
    fn the_workspace_is_tidy() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let violations = check(&root).unwrap();
        assert!(violations.is_empty(), "tidy violations: {violations:#?}");
    }
}
