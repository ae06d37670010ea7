//! `cargo xtask reproduce-tables`: every experiment of SPEC §8 on built-in defaults, and
//! `cargo xtask merge`, which combines shards of it.
//!
//! Output (default `target/reproduce/`): `index.md` linking everything, Markdown and CSV
//! tables, SVG figures, and `state.tsv`, the exact accumulated sums behind them (what
//! shards write and `merge` adds up).

pub mod accum;
pub mod check;
pub mod experiments;
pub mod integrity;
pub mod paper;
pub mod report;
pub mod runner;
pub mod state_file;
pub mod timing;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use experiments::{Experiment, Scale};
use runner::{Shard, State};

/// The settings of one reproduction.
#[derive(Debug, Clone)]
pub struct Options {
    /// The output folder.
    pub out: PathBuf,
    /// `--quick`: the CI-sized reproduction.
    pub quick: bool,
    /// `--runs N`: runs per case instead of the defaults.
    pub runs: Option<u32>,
    /// `--only …`: a subset of the experiments.
    pub only: Vec<String>,
    /// `--shard K/N`.
    pub shard: Shard,
    /// `--check`: compare with the committed expected CSVs.
    pub check: bool,
    /// `--bless`: overwrite the committed expected CSVs with this run's.
    pub bless: bool,
}

/// The scale of a reproduction with these options.
pub fn scale(opts: &Options) -> Scale {
    let s = if opts.quick { Scale::quick() } else { Scale::full() };
    opts.runs.map_or(s, |r| s.with_runs(r))
}

/// Where the expected CSVs of `--check` live.
pub fn expected_dir(root: &Path) -> PathBuf {
    root.join("xtask").join("expected").join("quick")
}

/// Runs a reproduction.
pub fn reproduce(root: &Path, opts: &Options) -> Result<()> {
    let started = std::time::Instant::now();
    if opts.check || opts.bless {
        anyhow::ensure!(
            opts.quick && opts.runs.is_none() && opts.only.is_empty() && opts.shard == Shard::ALL,
            "--check and --bless compare the whole --quick reproduction: use them with --quick alone"
        );
    }
    let scale = scale(opts);
    let experiments = experiments::experiments(scale, &opts.only)?;
    let state = runner::run(&experiments, opts.shard)?;
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let state_path = opts.out.join("state.tsv");
    std::fs::write(&state_path, state_file::to_text(&state))?;

    if opts.shard != Shard::ALL {
        eprintln!(
            "shard {}/{} written to {} ({:.1} s); combine the shards with `cargo xtask merge DIR…`",
            opts.shard.index,
            opts.shard.count,
            state_path.display(),
            started.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let mut written = report::write_all(&opts.out, &experiments, &state)?;
    if experiments.iter().any(|e| e.name == "timing") {
        let clock = std::time::Instant::now();
        let (md, csv) = timing::measure(if opts.quick { 200.0 } else { 500.0 })?;
        eprintln!("timing: measured in {:.1} s", clock.elapsed().as_secs_f64());
        for (name, text) in [("timing.md", md), ("timing.csv", csv)] {
            let p = opts.out.join(name);
            std::fs::write(&p, text)?;
            written.push(p);
        }
    }
    if experiments.iter().any(|e| e.name == integrity::NAME) {
        let clock = std::time::Instant::now();
        written.extend(integrity::write(&opts.out, opts.quick, opts.runs)?);
        eprintln!("{}: written in {:.1} s", integrity::NAME, clock.elapsed().as_secs_f64());
    }
    write_index(&opts.out, &experiments, &written, &describe(opts), started.elapsed().as_secs_f64())?;
    eprintln!("reproduction written to {} in {:.1} s", opts.out.display(), started.elapsed().as_secs_f64());

    let expected = expected_dir(root);
    if opts.bless {
        std::fs::create_dir_all(&expected)?;
        for p in written.iter().filter(|p| is_checked(p)) {
            if let Some(name) = p.file_name() {
                std::fs::copy(p, expected.join(name))?;
            }
        }
        eprintln!("expected CSVs updated in {}", expected.display());
    }
    if opts.check {
        let diffs = check::compare_dirs(&expected, &opts.out)?;
        for d in &diffs {
            eprintln!("check: {d}");
        }
        anyhow::ensure!(diffs.is_empty(), "{} difference(s) from {}", diffs.len(), expected.display());
        eprintln!("check: the quick reproduction matches {}", expected.display());
    }
    Ok(())
}

/// The deterministic CSVs compared by `--check` (not the timing).
fn is_checked(p: &Path) -> bool {
    p.extension().is_some_and(|x| x == "csv") && p.file_name().is_some_and(|n| n != "timing.csv")
}

fn describe(opts: &Options) -> String {
    let mut s = String::from("cargo xtask reproduce-tables");
    if opts.quick {
        s.push_str(" --quick");
    }
    if let Some(r) = opts.runs {
        let _ = write!(s, " --runs {r}");
    }
    for o in &opts.only {
        let _ = write!(s, " --only {o}");
    }
    s
}

fn write_index(dir: &Path, experiments: &[Experiment], written: &[PathBuf], command: &str, secs: f64) -> Result<()> {
    let mut s = format!(
        "# CV2X-LOCA reproduction\n\nProduced by `{command}` in {secs:.0} s. Seeds: a pure function of (experiment, \
         case, run) — see `xtask/src/reproduce/experiments.rs`. Comparison with the paper: `docs/reproduction.md`.\n\n"
    );
    for e in experiments {
        let _ = writeln!(s, "## {}\n\n{}\n", e.name, e.title);
        let prefix = if e.name == "table3" {
            ["table3", "ablation", "fig4", "cdf"].as_slice()
        } else {
            std::slice::from_ref(&e.name)
        };
        for p in written {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if prefix.iter().any(|x| name.starts_with(x)) {
                let _ = writeln!(s, "- [{name}]({name})");
            }
        }
        s.push('\n');
    }
    std::fs::write(dir.join("index.md"), s)?;
    Ok(())
}

/// `cargo xtask merge DIR… [--out DIR]`: adds the shards' states and writes the tables
/// and figures as a single run would.
pub fn merge(inputs: &[PathBuf], out: &Path, quick: bool, runs: Option<u32>, only: &[String]) -> Result<()> {
    anyhow::ensure!(!inputs.is_empty(), "merge needs at least one shard directory");
    let mut state = State::default();
    for dir in inputs {
        let p = dir.join("state.tsv");
        let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        state.merge(state_file::from_text(&text, &p.display().to_string())?)?;
    }
    let opts = Options {
        out: out.to_path_buf(),
        quick,
        runs,
        only: only.to_vec(),
        shard: Shard::ALL,
        check: false,
        bless: false,
    };
    let experiments: Vec<Experiment> =
        experiments::experiments(scale(&opts), only)?.into_iter().filter(|e| e.runs > 0).collect();
    // Every run of every case must be present exactly once.
    for e in &experiments {
        for c in &e.cases {
            let have = state.runs.get(&(e.name.to_owned(), c.key.clone())).map_or(0, |r| r.len());
            anyhow::ensure!(have == e.runs as usize, "{} / {}: {have} of {} runs in the shards", e.name, c.key, e.runs);
        }
    }
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("state.tsv"), state_file::to_text(&state))?;
    let written = report::write_all(out, &experiments, &state)?;
    write_index(out, &experiments, &written, &format!("cargo xtask merge ({} shards)", inputs.len()), 0.0)?;
    eprintln!("merged {} shard(s) into {}", inputs.len(), out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproduction small enough for a debug-build test, with every kind of
    /// accumulator (errors, CDF, along-road bins, bounds).
    fn tiny() -> Vec<Experiment> {
        let scale = Scale { table_runs: 3, sweep_runs: 3, table_road_m: 200.0, sweep_road_m: 200.0, static_s: 1.0 };
        let mut e = experiments::experiments(scale, &["table3".to_owned(), "fig6".to_owned()]).unwrap();
        // Two cases and four methods of Table III keep the test quick.
        e[0].cases.truncate(2);
        e[0].methods.retain(|m| matches!(m.name(), "WCL" | "LLS" | "CV2X-LOCA" | "ML-True"));
        e[1].methods.retain(|m| matches!(m.name(), "WCL" | "SDP-ML-KF"));
        e
    }

    #[test]
    fn three_merged_shards_equal_one_run_byte_for_byte() {
        let experiments = tiny();
        let whole = runner::run(&experiments, Shard::ALL).unwrap();
        let mut merged = State::default();
        for k in 0..3 {
            let shard = runner::run(&experiments, Shard { index: k, count: 3 }).unwrap();
            // Each shard goes through its text form, as `merge` reads it from disk.
            let text = state_file::to_text(&shard);
            merged.merge(state_file::from_text(&text, "shard").unwrap()).unwrap();
        }
        assert_eq!(state_file::to_text(&merged), state_file::to_text(&whole));

        let dir = std::env::temp_dir().join(format!("cv2x-xtask-shards-{}", std::process::id()));
        let (a, b) = (dir.join("whole"), dir.join("merged"));
        let files_a = report::write_all(&a, &experiments, &whole).unwrap();
        report::write_all(&b, &experiments, &merged).unwrap();
        assert!(files_a.len() > 5);
        for f in files_a {
            let name = f.file_name().unwrap();
            assert_eq!(std::fs::read(&f).unwrap(), std::fs::read(b.join(name)).unwrap(), "{name:?} differs");
        }
        // Merging the same shard twice is an error, not a double count.
        let once = runner::run(&experiments, Shard { index: 0, count: 3 }).unwrap();
        let mut twice = once.clone();
        assert!(twice.merge(once).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let experiments = tiny();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let a = one.install(|| runner::run(&experiments, Shard::ALL)).unwrap();
        let b = two.install(|| runner::run(&experiments, Shard::ALL)).unwrap();
        assert_eq!(state_file::to_text(&a), state_file::to_text(&b));
    }
}
