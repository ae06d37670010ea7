//! The error type of `data-match`.
//!
//! An [`Error`] stops the whole run: a file cannot be read, a header lacks a required
//! column, the RSU table is wrong, a configuration value is out of range. A bad *record*
//! of a log is not an error: it is a [`Rejection`](crate::Rejection) in the
//! [`Report`](crate::Report), and the run goes on.

/// Everything that stops a matching run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Reading an input, or writing an output or a temporary sort run, failed.
    #[error("{path}: {source}")]
    Io {
        /// The file (as the caller named it) or `"<temporary sort run>"`.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file has no header row (it is empty, or holds only blank lines).
    #[error("{path}: no header row (the file is empty)")]
    MissingHeader {
        /// The file.
        path: String,
    },
    /// The header line is unusable (longer than the line limit, or badly quoted).
    #[error("{path}:{line}: bad header: {message}")]
    BadHeader {
        /// The file.
        path: String,
        /// The header's line.
        line: u64,
        /// What is wrong.
        message: &'static str,
    },
    /// A required column is not in the header.
    #[error("{path}: the header has no `{column}` column (columns are matched by name; see docs/formats.md)")]
    MissingColumn {
        /// The file.
        path: String,
        /// The missing column's name.
        column: &'static str,
    },
    /// A column the reader uses appears twice in the header, so which one holds the
    /// data is ambiguous.
    #[error("{path}: the header names column `{column}` more than once")]
    DuplicateColumn {
        /// The file.
        path: String,
        /// The repeated column's name.
        column: &'static str,
    },
    /// A row of the RSU table is invalid. The RSU table is configuration, not data: one
    /// bad row makes the deployment unknown, so it stops the run instead of being
    /// rejected and counted.
    #[error("{path}:{line}: {message}")]
    RsuTable {
        /// The RSU table's file.
        path: String,
        /// The 1-based line of the row.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The RSU table has both `x`/`y` and `lat`/`lon` columns, or neither pair.
    #[error("{path}: the RSU table needs either `x`,`y` or `lat`,`lon` columns (exactly one pair); {found}")]
    Coordinates {
        /// The RSU table's file.
        path: String,
        /// What the header holds instead.
        found: &'static str,
    },
    /// The RSU table holds no RSU.
    #[error("{path}: the RSU table lists no RSU")]
    EmptyRsuTable {
        /// The RSU table's file.
        path: String,
    },
    /// A configuration value is out of its admissible range.
    #[error("invalid configuration `{name}` = {value}: {reason}")]
    InvalidConfig {
        /// The parameter (as in [`MatchConfig`](crate::MatchConfig) or the CLI flag).
        name: &'static str,
        /// The offending value, as text.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// An input is too large for the record layout: more than 2²⁴ input files, or a
    /// file with more than 2⁴⁰ lines.
    #[error("{path}: {what} exceeds the supported limit")]
    TooLarge {
        /// The file.
        path: String,
        /// What overflowed (`"line number"` or `"number of input files"`).
        what: &'static str,
    },
    /// An error of the shared model types (building a deployment from the RSU table).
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
