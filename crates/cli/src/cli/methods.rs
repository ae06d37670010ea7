//! `cv2x-loca methods`: the names `localize --method` accepts, with a one-line
//! description each.

use cv2x_baselines::Needs;
use cv2x_loca::methods::Method;

/// Arguments of `cv2x-loca methods` (none).
#[derive(Debug, clap::Args)]
pub struct MethodsArgs {}

/// Prints every method.
///
/// # Errors
/// None in practice (writing to stdout).
pub fn run(_: MethodsArgs) -> anyhow::Result<()> {
    let all = Method::all();
    let width = all.iter().map(|m| m.name().len()).max().unwrap_or(0);
    for m in all {
        let e = m.entry();
        let needs = match e.needs {
            Needs::Nothing => "",
            Needs::Truth => "  [needs --truth: an ORACLE]",
            Needs::Calibration => "  [needs --calibration]",
        };
        println!("{:width$}  {}{needs}", e.name, e.description);
    }
    Ok(())
}
