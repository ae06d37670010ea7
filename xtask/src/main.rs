//! `cargo xtask`: project automation, wired as in matklad's xtask pattern
//! (`.cargo/config.toml`: `xtask = "run --package xtask --"`).
//!
//! - `reproduce-tables [--quick] [--runs N] [--only NAME]… [--shard K/N] [--out DIR] [--check] [--bless]`
//!   reproduces the paper's tables and figures (SPEC §8);
//! - `merge DIR… [--out DIR]` combines `--shard` outputs into the tables of a single run;
//! - `replay-real [--check] [--bless] [--out DIR]` replays the real datasets of `data/real/`
//!   (writes `docs/real-data.md`);
//! - `tidy` checks repository hygiene.

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};

mod replay;
mod reproduce;
mod tidy;

/// Project automation for cv2x-loca.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Debug, Subcommand)]
enum Task {
    /// Reproduce the paper's tables and figures (Table III, Fig. 4–8, CDFs, ablations, §VI timing).
    ReproduceTables {
        /// The CI-sized run: 2 runs per Table III case on a 300 m road, 1 per sweep case.
        #[arg(long)]
        quick: bool,
        /// Monte-Carlo runs per case (default: 100 for Table III, 20 for the sweeps).
        #[arg(long)]
        runs: Option<u32>,
        /// Run only these experiments (table3, fig5, fig6, fig7, fig8-sigma, fig8-range, fig8-spacing, timing, integrity).
        #[arg(long)]
        only: Vec<String>,
        /// Run the deterministic slice K of N of the Monte-Carlo runs (runs r with r % N == K).
        #[arg(long)]
        shard: Option<String>,
        /// Output folder.
        #[arg(long, default_value = "target/reproduce")]
        out: PathBuf,
        /// Compare the CSV tables with the committed expected ones (with --quick).
        #[arg(long)]
        check: bool,
        /// Overwrite the committed expected CSVs with this run's (with --quick).
        #[arg(long)]
        bless: bool,
    },
    /// Combine shard outputs (`reproduce-tables --shard K/N --out DIR`) into the tables of a single run.
    Merge {
        /// The shards' output folders.
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "target/reproduce")]
        out: PathBuf,
        /// The shards were made with --quick.
        #[arg(long)]
        quick: bool,
        /// The shards were made with --runs N.
        #[arg(long)]
        runs: Option<u32>,
        /// The shards were made with these --only experiments.
        #[arg(long)]
        only: Vec<String>,
    },
    /// Replay the real datasets of `data/real/` (BLE flat, POWDER driving) with every method.
    ReplayReal {
        /// Output folder (converted sets and the CSV tables).
        #[arg(long, default_value = "target/replay-real")]
        out: PathBuf,
        /// Compare the CSV tables with `xtask/expected/real/`.
        #[arg(long)]
        check: bool,
        /// Overwrite `xtask/expected/real/` with this run's tables.
        #[arg(long)]
        bless: bool,
    },
    /// Repository hygiene: module docs on every file, no ignored tests.
    Tidy,
}

fn main() -> anyhow::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // Relative output paths are taken from the workspace root, where `cargo xtask` runs.
    let from_root = |p: PathBuf| if p.is_absolute() { p } else { root.join(p) };
    match Cli::parse().task {
        Task::ReproduceTables { quick, runs, only, shard, out, check, bless } => {
            let shard = shard
                .as_deref()
                .map(reproduce::runner::Shard::parse)
                .transpose()?
                .unwrap_or(reproduce::runner::Shard::ALL);
            let opts = reproduce::Options { out: from_root(out), quick, runs, only, shard, check, bless };
            reproduce::reproduce(&root, &opts)
        }
        Task::Merge { dirs, out, quick, runs, only } => {
            let dirs: Vec<PathBuf> = dirs.into_iter().map(from_root).collect();
            reproduce::merge(&dirs, &from_root(out), quick, runs, &only)
        }
        Task::ReplayReal { out, check, bless } => {
            replay::replay(&root, &replay::Options { out: from_root(out), check, bless })
        }
        Task::Tidy => {
            let violations = tidy::check(&root)?;
            for v in &violations {
                eprintln!("{}: {}", v.path.display(), v.what);
            }
            anyhow::ensure!(violations.is_empty(), "{} tidy violation(s)", violations.len());
            println!("tidy: ok");
            Ok(())
        }
    }
}
