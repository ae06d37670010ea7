//! The error type of `scenario`.

use std::path::PathBuf;

/// Everything that can go wrong when building, simulating or writing a scenario.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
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
    /// The run would not fit in the memory budget (checked before anything is
    /// allocated; see [`Footprint`](crate::footprint::Footprint)).
    #[error(
        "the run would need {} of memory ({} instants × {} vehicle(s) × {} RSUs heard, {} RSUs, {} beacons), \
         over the budget of {}: shorten the road or the duration, use fewer vehicles, a higher speed or a longer Δt",
        crate::footprint::readable_bytes(footprint.bytes),
        crate::footprint::approx(footprint.instants),
        crate::footprint::approx(footprint.vehicles),
        crate::footprint::approx(footprint.heard),
        crate::footprint::approx(footprint.rsus),
        crate::footprint::approx(footprint.beacons),
        crate::footprint::readable_budget(*budget_bytes)
    )]
    TooLarge {
        /// The size of the run.
        footprint: crate::footprint::Footprint,
        /// The budget (bytes).
        budget_bytes: u64,
    },
    /// A scenario parameter outside its admissible range (negative speed, N < 3, …; the
    /// name is the parameter's key as written in the scenario TOML, e.g.
    /// `road.rsu_spacing_m`), or another error of the shared model types.
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
}

impl Error {
    /// An invalid parameter, in the shared vocabulary of `rss-model`.
    pub(crate) fn invalid(name: &'static str, value: f64, reason: &'static str) -> Self {
        Error::Model(cv2x_rss_model::Error::invalid(name, value, reason))
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
