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
    #[error("{path}: {source}")]
    Io {
        /// The file (as the caller named it) or `"<temporary sort run>"`.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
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
    /// An invalid [`MatchConfig`](crate::MatchConfig) value, or an error of the shared
    /// model types.
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub(crate) fn io(path: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
