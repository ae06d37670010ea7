//! The `cv2x-loca` command-line tool: simulate, match, calibrate, localize, evaluate.
//!
//! Each subcommand lives in its own module under `cli/`; this file only parses the
//! command line and maps errors to a message on stderr and a non-zero exit code.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;

/// Localize vehicles from the RSSI of C-V2X roadside units (CV2X-LOCA).
#[derive(Debug, Parser)]
#[command(name = "cv2x-loca", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: anyhow::Result<()> = match cli.command {};
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
