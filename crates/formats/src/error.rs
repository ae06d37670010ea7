//! The error type of `cv2x-formats`.
//!
//! An [`Error`] means a file cannot be used: it cannot be read, its header lacks a
//! required column, or — for the files read strictly (RSU table, truth, track,
//! snapshots, calibration pairs, and the logs when read whole) — a row is malformed.
//! Every variant names the file, and every row error its 1-based physical line.
//!
//! The matcher (`cv2x-data-match`) reads logs leniently instead: a bad record of a log
//! is a [`FieldError`](crate::logs::FieldError) it counts as a rejection, not an error.

/// Everything that makes a file unusable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Reading or writing the file failed.
    // The I/O error is the `source`, not part of the message: printing the error chain
    // (`{:#}`) would say it twice ("No such file or directory (os error 2): No such file
    // …"). It stays a source so that a closed pipe is still recognised as one.
    #[error("{path}")]
    Io {
        /// The file, as the caller named it.
        path: String,
        /// The underlying error (the reason, printed after the path in an error chain).
        #[source]
        error: std::io::Error,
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
    /// A row of a file read strictly is invalid (a wrong field count, a value that does
    /// not parse, an RSU listed twice, …).
    #[error("{path}:{line}: {message}")]
    Row {
        /// The file.
        path: String,
        /// The 1-based physical line of the row (0 for in-memory tables).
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
    /// Positions in degrees (a truth file in `lat`,`lon`) must be compared in metres, but
    /// no local frame is known: the RSU table is in metres, or none was given.
    #[error(
        "{path}: the positions are in `lat`,`lon`, but there is no geodetic frame to put them in metres: give an RSU table in `lat`,`lon` (or a truth in `x`,`y`)"
    )]
    FrameNeeded {
        /// The file with the degrees.
        path: String,
    },
    /// A road file ([`crate::road`]) that is not one line of at least two vertices.
    #[error("{path}: {message}")]
    Road {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The RSU table holds no RSU.
    #[error("{path}: the RSU table lists no RSU")]
    EmptyRsuTable {
        /// The RSU table's file.
        path: String,
    },
    /// An error of the shared model types (building a deployment from the RSU table, a
    /// calibration pair out of range).
    #[error(transparent)]
    Model(#[from] cv2x_rss_model::Error),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), error: source }
    }

    /// An [`Error::Row`] for line `line` of `path`.
    pub fn row(path: impl Into<String>, line: u64, message: impl Into<String>) -> Self {
        Error::Row { path: path.into(), line, message: message.into() }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
