//! `--check`: compare the CSV tables of a reproduction with committed expected ones.
//!
//! The reproduction is deterministic bit for bit on one platform; the tolerance only
//! absorbs last-digit differences of the platform's math library (`exp`, `ln`, `powf`)
//! between machines: a numeric cell passes when `|got − want| ≤ 1e-6 + 1e-6·|want|`
//! (CSV cells carry 4 decimals, so in practice they must be equal). Text cells must be
//! equal. After a deliberate change of a method or the simulator, regenerate the files
//! with `cargo xtask reproduce-tables --quick --bless` and say why in the commit.

use std::path::Path;

use anyhow::{Context, Result};

/// Absolute tolerance of a numeric cell.
pub const ABS_TOL: f64 = 1e-6;
/// Relative tolerance of a numeric cell.
pub const REL_TOL: f64 = 1e-6;

/// Compares every `*.csv` of `expected` with the file of the same name in `got`; returns
/// the differences (empty when everything matches).
pub fn compare_dirs(expected: &Path, got: &Path) -> Result<Vec<String>> {
    let mut diffs = Vec::new();
    let mut names: Vec<_> = std::fs::read_dir(expected)
        .with_context(|| format!("reading {}", expected.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    names.sort();
    anyhow::ensure!(!names.is_empty(), "no expected CSV files in {}", expected.display());
    for want_path in names {
        let name = want_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let want = std::fs::read_to_string(&want_path)?;
        let Ok(got_text) = std::fs::read_to_string(got.join(&name)) else {
            diffs.push(format!("{name}: missing from the output"));
            continue;
        };
        diffs.extend(compare_text(&want, &got_text).into_iter().map(|d| format!("{name}: {d}")));
    }
    Ok(diffs)
}

/// Compares two CSV texts cell by cell.
pub fn compare_text(want: &str, got: &str) -> Vec<String> {
    let (w, g): (Vec<&str>, Vec<&str>) = (want.lines().collect(), got.lines().collect());
    let mut diffs = Vec::new();
    if w.len() != g.len() {
        diffs.push(format!("{} lines expected, {} found", w.len(), g.len()));
    }
    for (i, (wl, gl)) in w.iter().zip(&g).enumerate() {
        let (wc, gc): (Vec<&str>, Vec<&str>) = (wl.split(',').collect(), gl.split(',').collect());
        if wc.len() != gc.len() {
            diffs.push(format!("line {}: {} cells expected, {} found", i + 1, wc.len(), gc.len()));
            continue;
        }
        for (j, (a, b)) in wc.iter().zip(&gc).enumerate() {
            let same = match (a.parse::<f64>(), b.parse::<f64>()) {
                (Ok(x), Ok(y)) => (x - y).abs() <= ABS_TOL + REL_TOL * x.abs() || (x.is_nan() && y.is_nan()),
                _ => a == b,
            };
            if !same {
                diffs.push(format!("line {} cell {}: expected `{a}`, found `{b}`", i + 1, j + 1));
            }
        }
    }
    diffs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numeric_cells_compare_within_the_tolerance_and_text_exactly() {
        assert!(compare_text("a,1.0000\n", "a,1.0000004\n").is_empty());
        assert_eq!(compare_text("a,1.0000\n", "a,1.0001\n").len(), 1);
        assert_eq!(compare_text("a,1\n", "b,1\n").len(), 1);
        assert_eq!(compare_text("a,1\nb,2\n", "a,1\n").len(), 1);
    }
}
