//! The error type of `scenario`.

use std::path::PathBuf;

/// Everything that can go wrong when building, simulating, writing or evaluating a scenario.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A scenario parameter is outside its admissible range (negative speed, N < 3, …).
    /// `name` is the parameter's key as written in the scenario TOML (`road.rsu_spacing_m`).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's TOML key (section-qualified).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A preset name that is not built in.
    #[error("unknown scenario preset `{name}`; valid presets: {valid}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The built-in preset names, comma-separated.
        valid: String,
    },
    /// A scenario file is not valid TOML or does not match the schema (unknown key, wrong
    /// type). The message comes from the `toml` crate and names the line and column.
    #[error("{source_name}: {message}")]
    Toml {
        /// The file (or preset) being parsed.
        source_name: String,
        /// The parser's message, including the line.
        message: String,
    },
    /// A scenario could not be written as TOML (should not happen for validated scenarios).
    #[error("cannot serialize the scenario: {0}")]
    Serialize(String),
    /// Reading or writing a file failed. (The I/O error is part of the message rather
    /// than a `source`, so that printing an error chain does not say it twice.)
    #[error("{}: {error}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying I/O error.
        error: std::io::Error,
    },
    /// A CSV file has a malformed row or value.
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// The 1-based line number of the offending row (the header is line 1).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A CSV file lacks a required column.
    #[error("{}: missing required column `{column}`", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column's name.
        column: &'static str,
    },
    /// Two slices that must pair up element by element have different lengths.
    #[error("length mismatch: {estimates} estimates but {truth} truth positions")]
    LengthMismatch {
        /// Number of estimates.
        estimates: usize,
        /// Number of truth positions.
        truth: usize,
    },
    /// A metric was asked of an empty set of errors.
    #[error("no estimate could be paired with the truth: nothing to evaluate")]
    NothingToEvaluate,
    /// An error of the shared model types (building a deployment or path-loss model).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub(crate) fn invalid(name: &'static str, value: f64, reason: &'static str) -> Self {
        Error::InvalidParameter { name, value, reason }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
