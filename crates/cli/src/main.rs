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
        eprintln!("error: {}", error_chain(&e));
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
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by ": ", as `{:#}` prints them, but without a cause
/// whose text the message already ends with: a library error that both shows its inner
/// error (`"integrity: {0}"`) and names it as its source would otherwise print it twice.
fn error_chain(e: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if message.is_empty() {
            message = text;
        } else if !message.ends_with(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
    }
    message
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    /// A library error that shows its inner error in its message and names it as its
    /// source too (what `#[error("outer: {0}")] Outer(#[from] Inner)` derives).
    #[derive(Debug)]
    struct Outer(std::fmt::Error);

    impl std::fmt::Display for Outer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "outer: {}", self.0)
        }
    }

    impl std::error::Error for Outer {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn a_cause_already_in_the_message_is_printed_once() {
        let inner = std::fmt::Error.to_string();
        let e = anyhow::Error::new(Outer(std::fmt::Error)).context("context");
        assert_eq!(format!("{e:#}"), format!("context: outer: {inner}: {inner}"));
        assert_eq!(error_chain(&e), format!("context: outer: {inner}"));
        // Causes that add something are all kept.
        let e = anyhow::anyhow!("root").context("middle").context("top");
        assert_eq!(error_chain(&e), "top: middle: root");
    }
}
