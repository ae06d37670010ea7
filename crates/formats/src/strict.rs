//! Reading a whole file strictly: every row must parse, and the first one that does not
//! is an [`Error::Row`] naming the file and the line.
//!
//! This is how the configuration-like files are read (the RSU table, truth, track,
//! snapshots, calibration pairs) and how [`crate::logs`] reads a log whole. It is built
//! on the same line-exact reader ([`crate::lines::CsvFile`]) and field parsers
//! ([`crate::fields`]) as the matcher's lenient reading, so both accept the same syntax.

use std::io::Read;

use cv2x_rss_model::{RsuId, VehicleId};

use crate::error::{Error, Result};
use crate::fields::{Columns, NumberError, parse_number, parse_rsu_id, parse_vehicle, show};
use crate::lines::{CsvFile, Fields};
use crate::time::parse_timestamp;

/// A CSV file whose rows are read one by one, each failure an [`Error::Row`].
#[derive(Debug)]
pub(crate) struct StrictCsv<R> {
    csv: CsvFile<R>,
    cols: Columns,
    wanted: &'static [&'static str],
    path: String,
    check_width: bool,
}

impl<R: Read> StrictCsv<R> {
    /// Opens `reader` (named `path`), finds the columns `wanted` and checks that those
    /// with the indices `required` are present. With `check_width`, a row with another
    /// number of fields than the header is an error.
    pub(crate) fn open(
        reader: R,
        path: &str,
        wanted: &'static [&'static str],
        required: &[usize],
        check_width: bool,
    ) -> Result<Self> {
        let (csv, header) = CsvFile::open(reader, path)?;
        let cols = Columns::find(&header, path, wanted)?;
        for &k in required {
            cols.required(k, wanted, path)?;
        }
        Ok(StrictCsv { csv, cols, wanted, path: path.to_owned(), check_width })
    }

    /// The header's columns.
    pub(crate) fn columns(&self) -> &Columns {
        &self.cols
    }

    /// The next non-blank row, or `None` at the end.
    ///
    /// # Errors
    /// [`Error::Io`], or [`Error::Row`] for a line that cannot be split into fields or,
    /// with width checking, has the wrong number of fields.
    pub(crate) fn next_row(&mut self) -> Result<Option<StrictRow<'_>>> {
        let Some((line, rec)) = self.csv.next_record()? else { return Ok(None) };
        let fields = rec.map_err(|why| Error::row(&self.path, line, why))?;
        if self.check_width && fields.len() != self.cols.width {
            let message = format!("expected {} fields as in the header, found {}", self.cols.width, fields.len());
            return Err(Error::row(&self.path, line, message));
        }
        Ok(Some(StrictRow { path: &self.path, line, fields, cols: &self.cols, wanted: self.wanted }))
    }
}

/// One row of a [`StrictCsv`]; column arguments are indices into its `wanted` names.
#[derive(Debug)]
pub(crate) struct StrictRow<'a> {
    path: &'a str,
    /// The row's 1-based physical line.
    pub(crate) line: u64,
    fields: &'a Fields,
    cols: &'a Columns,
    wanted: &'static [&'static str],
}

impl StrictRow<'_> {
    /// An [`Error::Row`] for this row.
    pub(crate) fn err(&self, message: impl Into<String>) -> Error {
        Error::row(self.path, self.line, message)
    }

    /// Whether the header has column `k`.
    pub(crate) fn has(&self, k: usize) -> bool {
        self.cols.index[k].is_some()
    }

    /// The raw field of column `k` (empty if the column or the field is absent).
    pub(crate) fn raw(&self, k: usize) -> &[u8] {
        self.cols.index[k].map_or(&[][..], |i| self.fields.get(i))
    }

    /// Whether column `k`'s field is empty (or absent).
    pub(crate) fn is_empty(&self, k: usize) -> bool {
        self.raw(k).trim_ascii().is_empty()
    }

    /// Column `k` as text, trimmed.
    pub(crate) fn text(&self, k: usize) -> Result<&str> {
        std::str::from_utf8(self.raw(k).trim_ascii())
            .map_err(|_| self.err(format!("`{}` = `{}` is not UTF-8", self.wanted[k], show(self.raw(k)))))
    }

    /// Column `k` as a vehicle id (a MAC in any spelling, or a token).
    pub(crate) fn vehicle(&self, k: usize) -> Result<VehicleId> {
        let f = self.raw(k);
        parse_vehicle(f).ok_or_else(|| {
            self.err(format!(
                "`{}` = `{}` is not a vehicle id (a MAC or a token, docs/formats.md)",
                self.wanted[k],
                show(f)
            ))
        })
    }

    /// Column `k` as an RSU id.
    pub(crate) fn rsu(&self, k: usize) -> Result<RsuId> {
        let f = self.raw(k);
        parse_rsu_id(f).ok_or_else(|| {
            self.err(format!(
                "`{}` = `{}` is not an RSU id (1 to 31 printable characters, docs/formats.md)",
                self.wanted[k],
                show(f)
            ))
        })
    }

    /// Column `k` as a timestamp (seconds or ISO-8601, [`parse_timestamp`]).
    pub(crate) fn time(&self, k: usize) -> Result<f64> {
        let f = self.raw(k);
        let bad = |why: &dyn std::fmt::Display| self.err(format!("`{}` = `{}`: {why}", self.wanted[k], show(f)));
        let s = std::str::from_utf8(f).map_err(|_| bad(&"not UTF-8"))?;
        parse_timestamp(s).map_err(|e| bad(&e))
    }

    /// Column `k` as a finite number.
    pub(crate) fn number(&self, k: usize) -> Result<f64> {
        let f = self.raw(k);
        parse_number(f).map_err(|e| self.err(format!("`{}` = `{}`: {}", self.wanted[k], show(f), what(e))))
    }

    /// Column `k` as a finite number, or `None` if the column is absent or the field
    /// empty.
    pub(crate) fn optional_number(&self, k: usize) -> Result<Option<f64>> {
        if !self.has(k) {
            return Ok(None);
        }
        match parse_number(self.raw(k)) {
            Ok(v) => Ok(Some(v)),
            Err(NumberError::Empty) => Ok(None),
            Err(e) => Err(self.err(format!("`{}` = `{}`: {}", self.wanted[k], show(self.raw(k)), what(e)))),
        }
    }
}

/// What a [`NumberError`] means, for messages.
pub(crate) fn what(e: NumberError) -> &'static str {
    match e {
        NumberError::Empty => "missing value",
        NumberError::Syntax => "not a number",
        NumberError::NonFinite => "not finite",
    }
}
