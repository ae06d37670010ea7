//! `cv2x-loca methods`: the names `localize --method` accepts, with a one-line
//! description each (the one table of methods, `MethodId::info`).

use std::io::Write as _;

use cv2x_rss_model::{MethodId, Needs};

/// Arguments of `cv2x-loca methods` (none).
#[derive(Debug, clap::Args)]
pub struct MethodsArgs {}

/// Prints every selectable method.
///
/// # Errors
/// Writing to standard output failed (a closed pipe ends the run quietly in `main`).
pub fn run(_: MethodsArgs) -> anyhow::Result<()> {
    let mut out = crate::output::stdout();
    let width = MethodId::selectable().map(|m| m.name().len()).max().unwrap_or(0);
    for m in MethodId::selectable() {
        let info = m.info();
        let needs = match info.needs {
            Needs::Nothing => "",
            Needs::Truth => "  [needs --truth: an ORACLE]",
            Needs::Calibration => "  [needs --calibration]",
            Needs::Road => "  [needs --road and --road-width-m: a map]",
        };
        let aliases =
            if info.aliases.is_empty() { String::new() } else { format!(" (also: {})", info.aliases.join(", ")) };
        writeln!(out, "{:width$}  {}{aliases}{needs}", info.name, info.description)?;
    }
    Ok(out.flush()?)
}
