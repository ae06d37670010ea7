//! The `cv2x-loca` command-line tool: simulate, match, calibrate, localize, evaluate.
//!
//! Each subcommand lives in its own module under `cli/`; this file only parses the
//! command line and maps errors to a message on stderr and a non-zero exit code (a
//! closed standard output ends the run quietly). Every output file goes through
//! [`output`].

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
mod output;

/// Localize vehicles from the RSSI of C-V2X roadside units (CV2X-LOCA).
#[derive(Debug, Parser)]
#[command(name = "cv2x-loca", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a scenario and write the logs, the truth and the resolved scenario.
    Simulate(cli::simulate::SimulateArgs),
    /// Compare a track with the truth: ALE, RMSE, MAE, MAPE (standard and paper conventions).
    Evaluate(cli::evaluate::EvaluateArgs),
    /// Per-RSU path-loss exponents from the RSU-to-RSU beacon log (C-RSU correction, Eq. 17–21).
    Calibrate(cli::calibrate::CalibrateArgs),
    /// Match vehicle and RSU logs into snapshots (stage 1, Eq. 3), accounting for every record.
    Match(cli::match_cmd::MatchArgs),
    /// Localize every vehicle of a log with CV2X-LOCA or another method (stages 1-4).
    // Boxed: its flags are many beside the other subcommands' (clippy::large_enum_variant).
    Localize(Box<cli::localize::LocalizeArgs>),
    /// List the methods `localize --method` accepts.
    Methods(cli::methods::MethodsArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = output::install_interrupt_cleanup() {
        eprintln!("error: {e:#}");
        return ExitCode::FAILURE;
    }
    let result: anyhow::Result<()> = match cli.command {
        Command::Simulate(args) => cli::simulate::run(args),
        Command::Evaluate(args) => cli::evaluate::run(args),
        Command::Calibrate(args) => cli::calibrate::run(args),
        Command::Match(args) => cli::match_cmd::run(args),
        Command::Localize(args) => cli::localize::run(*args),
        Command::Methods(args) => cli::methods::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of our standard output has gone (`… | head`): it has what it
        // wanted, so end quietly, as ripgrep does.
        Err(e) if output::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
