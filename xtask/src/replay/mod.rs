//! `cargo xtask replay-real [--check | --bless] [--out DIR]`: the two public real
//! datasets copied in `data/real/` replayed through the project.
//!
//! 1. **Convert** ([`ble`], [`powder`]) to the project's CSV formats with the
//!    `cv2x-formats` writers: `rsus.csv`, `vehicle_log.csv`, `truth.csv`,
//!    `calibration.csv` and `ids.csv` (name → RSU id) per set, under `DIR/<set>/`.
//! 2. **Calibrate** ([`fit`]) on data excluded from the evaluation: the BLE flat's
//!    separate calibration recording; POWDER's first half (in time, per day) of the
//!    driving samples.
//! 3. **Localize** every selectable method through the facade (`localize_logs` on the
//!    converted files) and the reference predictors on the same snapshots
//!    ([`evaluate`]).
//! 4. **Report** ([`report`]): `DIR/ble.csv`, `DIR/powder.csv`, `DIR/fits.csv` and
//!    `docs/real-data.md`.
//!
//! `--check` compares the CSVs with `xtask/expected/real/` (the quick reproduction's
//! tolerance, `reproduce::check`); `--bless` rewrites those.

pub mod ble;
pub mod convert;
pub mod evaluate;
pub mod fit;
pub mod powder;
pub mod report;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The settings of a replay.
#[derive(Debug, Clone)]
pub struct Options {
    /// The output folder.
    pub out: PathBuf,
    /// Compare the CSV tables with the committed expected ones.
    pub check: bool,
    /// Overwrite the committed expected CSVs with this run's.
    pub bless: bool,
}

/// Where the expected CSVs live.
pub fn expected_dir(root: &Path) -> PathBuf {
    root.join("xtask").join("expected").join("real")
}

/// The CSVs compared by `--check`.
pub const CHECKED: [&str; 3] = ["ble.csv", "powder.csv", "fits.csv"];

/// Runs the replay.
///
/// # Errors
/// Unreadable data, a failed fit or method, a `--check` difference.
pub fn replay(root: &Path, opts: &Options) -> Result<()> {
    anyhow::ensure!(!(opts.check && opts.bless), "--check and --bless exclude each other");
    let started = std::time::Instant::now();
    let data = root.join("data").join("real");
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;

    let ble = ble::convert(&data.join("ble-flat"), &opts.out)?;
    let powder = powder::convert(&data.join("powder-frs"), &opts.out)?;
    eprintln!("replay-real: converted ({:.1} s)", started.elapsed().as_secs_f64());

    let both = |set: &convert::Converted| -> Result<Vec<evaluate::Row>> {
        let (references, by_instant) = evaluate::run_references(set)?;
        let mut rows = evaluate::run_methods(set, &by_instant)?;
        rows.extend(references);
        Ok(rows)
    };
    let mut ble_rows = Vec::new();
    for set in &ble.sets {
        ble_rows.extend(both(set)?);
    }
    eprintln!("replay-real: BLE localized ({:.1} s)", started.elapsed().as_secs_f64());
    let powder_rows = both(&powder.set)?;
    eprintln!("replay-real: POWDER localized ({:.1} s)", started.elapsed().as_secs_f64());

    std::fs::write(opts.out.join("ble.csv"), report::rows_csv(&ble_rows))?;
    std::fs::write(opts.out.join("powder.csv"), report::rows_csv(&powder_rows))?;
    std::fs::write(opts.out.join("fits.csv"), report::fits_csv(&ble, &powder))?;
    let doc = report::markdown(&ble, &powder, &ble_rows, &powder_rows);
    let doc_path = root.join("docs").join("real-data.md");
    std::fs::write(&doc_path, doc).with_context(|| format!("writing {}", doc_path.display()))?;
    eprintln!(
        "replay-real: tables in {}, {} written ({:.1} s)",
        opts.out.display(),
        doc_path.display(),
        started.elapsed().as_secs_f64()
    );

    let expected = expected_dir(root);
    if opts.bless {
        std::fs::create_dir_all(&expected)?;
        for name in CHECKED {
            std::fs::copy(opts.out.join(name), expected.join(name))?;
        }
        eprintln!("replay-real: blessed {}", expected.display());
    }
    if opts.check {
        let diffs = crate::reproduce::check::compare_dirs(&expected, &opts.out)?;
        for d in &diffs {
            eprintln!("check: {d}");
        }
        anyhow::ensure!(diffs.is_empty(), "{} difference(s) from {}", diffs.len(), expected.display());
        eprintln!("check: the real-data replay matches {}", expected.display());
    }
    Ok(())
}
