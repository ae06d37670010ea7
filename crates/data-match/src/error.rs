//! The error type of `data-match`.
//!
//! An [`Error`] stops the whole run: a file cannot be read, a header lacks a required
//! column, the RSU table is wrong, a configuration value is out of range. A bad *record*
//! of a log is not an error: it is a [`Rejection`](crate::Rejection) in the
//! [`Report`](crate::Report), and the run goes on.

/// Everything that stops a matching run.
///
/// I/O errors of the input files are [`Error::Format`]; [`Error::Io`] is for what the
/// matcher writes itself (temporary sort runs, the rejection log).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Writing or reading a temporary sort run, or writing an output, failed.
    // The I/O error is the `source`, not part of the message, so that printing the
    // error chain does not say it twice.
    #[error("{path}")]
    Io {
        /// The file (as the caller named it) or `"<temporary sort run>"`.
        path: String,
        /// The underlying error (the reason, printed after the path in an error chain).
        #[source]
        error: std::io::Error,
    },
    /// An input file cannot be used: no header, a missing or repeated column, an
    /// unreadable file, a bad RSU table (which is configuration, not data: one bad row
    /// makes the deployment unknown, so it stops the run instead of being counted).
    #[error(transparent)]
    Format(#[from] cv2x_formats::Error),
    /// An input is too large for the record layout: more than 2²⁴ input files, or a
    /// file with more than 2⁴⁰ lines.
    #[error("{path}: {what} exceeds the supported limit")]
    TooLarge {
        /// The file.
        path: String,
        /// What overflowed (`"line number"` or `"number of input files"`).
        what: &'static str,
    },
    /// A numeric timestamp that cannot be in the configured unit: read in it, it lies
    /// beyond [`MAX_PLAUSIBLE_SECONDS`](cv2x_formats::time::MAX_PLAUSIBLE_SECONDS)
    /// (the year 5138), as Unix milliseconds or nanoseconds read as seconds do.
    #[error(
        "{path}, line {line}: timestamp {value} cannot be {unit_words} (it would be after the year 5138){}",
        hint(*guess),
        unit_words = unit_words(*unit)
    )]
    TimeUnit {
        /// The file.
        path: String,
        /// Its 1-based physical line.
        line: u64,
        /// The timestamp as read (readably: `1.68e12`).
        value: String,
        /// The unit it was read in.
        unit: cv2x_formats::time::TimeUnit,
        /// The unit it most likely has, if one fits.
        guess: Option<cv2x_formats::time::TimeUnit>,
    },
    /// An invalid [`MatchConfig`](crate::MatchConfig) value, or an error of the shared
    /// model types.
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
}

fn unit_words(u: cv2x_formats::time::TimeUnit) -> &'static str {
    use cv2x_formats::time::TimeUnit;
    match u {
        TimeUnit::Milliseconds => "milliseconds",
        TimeUnit::Microseconds => "microseconds",
        TimeUnit::Nanoseconds => "nanoseconds",
        _ => "seconds",
    }
}

fn hint(guess: Option<cv2x_formats::time::TimeUnit>) -> String {
    guess.map_or_else(
        || ": give the timestamps' unit with `--time-unit s|ms|us|ns` (MatchConfig::time_unit)".to_owned(),
        |g| {
            format!(
                "; it looks like Unix {}: read the logs with `--time-unit {}` (MatchConfig::time_unit)",
                unit_words(g),
                g.name()
            )
        },
    )
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub(crate) fn io(path: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), error: source }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
