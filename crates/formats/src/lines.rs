//! A line-oriented CSV reader with exact line numbers.
//!
//! Each physical line is one record. Lines end with `\n`, `\r\n` or a lone `\r`.
//! Fields are separated by `,` and may be quoted as in RFC 4180 (`"a,b"`, `""` for a
//! quote) — but a quoted field cannot span lines. That is the one departure from
//! RFC 4180, and it is deliberate: logs never hold line breaks inside a field, while a
//! stray `"` in a corrupted line is common, and a multi-line-aware parser would let it
//! swallow every following line up to the next quote. Here it spoils only its own line,
//! which is rejected as malformed with its own line number.
//!
//! Line numbers are 1-based physical lines, counting blank lines (the `csv` crate's
//! positions are not usable for this: they are off after blank lines and with `\r\n`).
//!
//! Memory: one buffer of [`MAX_LINE_BYTES`]; a longer line is skipped (streamed past,
//! not stored) and reported as [`Line::TooLong`].

use std::io::{self, Read};

use crate::error::Error;

type Result<T, E = Error> = std::result::Result<T, E>;

/// The longest line kept (bytes, without its terminator). Longer lines are reported
/// and skipped; no log line of the formats comes near this.
pub const MAX_LINE_BYTES: usize = 1 << 16;

/// Why a line longer than [`MAX_LINE_BYTES`] is not read.
const TOO_LONG: &str = "the line is longer than 65536 bytes";

/// One line of input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line<'a> {
    /// A line's bytes, without the terminator.
    Text(&'a [u8]),
    /// A line longer than [`MAX_LINE_BYTES`], skipped.
    TooLong,
}

/// Splits a byte stream into lines.
#[derive(Debug)]
pub struct LineReader<R> {
    inner: R,
    buf: Vec<u8>,
    start: usize,
    end: usize,
    eof: bool,
    line: u64,
    /// The last line ended with `\r`: a `\n` right after it belongs to that terminator.
    pending_cr: bool,
}

enum Found {
    Text(usize, usize),
    TooLong,
}

impl<R: Read> LineReader<R> {
    /// A reader of `inner`.
    pub fn new(inner: R) -> Self {
        LineReader { inner, buf: vec![0; MAX_LINE_BYTES + 1], start: 0, end: 0, eof: false, line: 0, pending_cr: false }
    }

    /// The next line and its 1-based number, or `None` at the end of the input.
    ///
    /// # Errors
    /// Any I/O error of the underlying reader.
    pub fn next_line(&mut self) -> io::Result<Option<(u64, Line<'_>)>> {
        let Some(found) = self.find()? else { return Ok(None) };
        self.line += 1;
        Ok(Some(match found {
            Found::Text(a, b) => (self.line, Line::Text(&self.buf[a..b])),
            Found::TooLong => (self.line, Line::TooLong),
        }))
    }

    /// Locates the next line in the buffer, refilling as needed.
    fn find(&mut self) -> io::Result<Option<Found>> {
        if self.pending_cr {
            if self.start == self.end && !self.eof {
                self.fill()?;
            }
            if self.start < self.end && self.buf[self.start] == b'\n' {
                self.start += 1;
            }
            self.pending_cr = false;
        }
        // Bytes after `start` already scanned without finding a terminator.
        let mut scanned = 0;
        loop {
            let from = self.start + scanned;
            if let Some(i) = self.buf[from..self.end].iter().position(|&c| c == b'\n' || c == b'\r') {
                let at = from + i;
                self.pending_cr = self.buf[at] == b'\r';
                let found = if at - self.start > MAX_LINE_BYTES { Found::TooLong } else { Found::Text(self.start, at) };
                self.start = at + 1;
                return Ok(Some(found));
            }
            scanned = self.end - self.start;
            if self.eof {
                if scanned == 0 {
                    return Ok(None);
                }
                let found = if scanned > MAX_LINE_BYTES { Found::TooLong } else { Found::Text(self.start, self.end) };
                self.start = self.end;
                return Ok(Some(found));
            }
            if scanned > MAX_LINE_BYTES {
                self.skip_rest_of_line()?;
                return Ok(Some(Found::TooLong));
            }
            // Room is left: at most MAX_LINE_BYTES bytes are kept, the buffer holds one more.
            self.fill()?;
        }
    }

    /// Moves the unread bytes to the front and reads more; false at end of input.
    fn fill(&mut self) -> io::Result<bool> {
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        loop {
            match self.inner.read(&mut self.buf[self.end..]) {
                Ok(0) => {
                    self.eof = true;
                    return Ok(false);
                }
                Ok(n) => {
                    self.end += n;
                    return Ok(true);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// Discards bytes up to and including the next line terminator.
    fn skip_rest_of_line(&mut self) -> io::Result<()> {
        loop {
            if let Some(i) = self.buf[self.start..self.end].iter().position(|&c| c == b'\n' || c == b'\r') {
                let at = self.start + i;
                self.pending_cr = self.buf[at] == b'\r';
                self.start = at + 1;
                return Ok(());
            }
            self.start = self.end;
            if self.eof || !self.fill()? {
                return Ok(());
            }
        }
    }
}

/// The fields of one line, unquoted.
#[derive(Debug, Default, Clone)]
pub struct Fields {
    buf: Vec<u8>,
    ranges: Vec<(usize, usize)>,
}

/// Why a line could not be split into fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitError {
    /// A quoted field without its closing quote (on this line).
    UnclosedQuote,
    /// Text between a closing quote and the next separator.
    TextAfterQuote,
}

impl SplitError {
    /// A short description.
    pub fn describe(self) -> &'static str {
        match self {
            SplitError::UnclosedQuote => "a quoted field is not closed on its line",
            SplitError::TextAfterQuote => "text follows a closing quote",
        }
    }
}

impl Fields {
    /// Splits `line` into fields (replacing the previous content).
    ///
    /// # Errors
    /// [`SplitError`] for broken quoting.
    pub fn split(&mut self, line: &[u8]) -> Result<(), SplitError> {
        self.buf.clear();
        self.ranges.clear();
        if !line.contains(&b'"') {
            // The common case: no quoting at all.
            self.buf.extend_from_slice(line);
            let mut a = 0;
            for (i, &c) in line.iter().enumerate() {
                if c == b',' {
                    self.ranges.push((a, i));
                    a = i + 1;
                }
            }
            self.ranges.push((a, line.len()));
            return Ok(());
        }
        let mut i = 0;
        loop {
            let a = self.buf.len();
            // Leading spaces before a quote are tolerated ( , "x" ).
            let lead = line[i..].iter().take_while(|c| **c == b' ' || **c == b'\t').count();
            if line.get(i + lead) == Some(&b'"') {
                i += lead + 1;
                loop {
                    match line.get(i) {
                        None => return Err(SplitError::UnclosedQuote),
                        Some(b'"') if line.get(i + 1) == Some(&b'"') => {
                            self.buf.push(b'"');
                            i += 2;
                        }
                        Some(b'"') => {
                            i += 1;
                            break;
                        }
                        Some(&c) => {
                            self.buf.push(c);
                            i += 1;
                        }
                    }
                }
                let trail = line[i..].iter().take_while(|c| **c == b' ' || **c == b'\t').count();
                i += trail;
                match line.get(i) {
                    None => {
                        self.ranges.push((a, self.buf.len()));
                        return Ok(());
                    }
                    Some(b',') => {
                        self.ranges.push((a, self.buf.len()));
                        i += 1;
                    }
                    Some(_) => return Err(SplitError::TextAfterQuote),
                }
            } else {
                let n = line[i..].iter().position(|&c| c == b',');
                let stop = n.map_or(line.len(), |n| i + n);
                self.buf.extend_from_slice(&line[i..stop]);
                self.ranges.push((a, self.buf.len()));
                match n {
                    None => return Ok(()),
                    Some(_) => i = stop + 1,
                }
            }
        }
    }

    /// The number of fields.
    pub fn len(&self) -> usize {
        self.ranges.len()
    }

    /// Whether there are no fields (never after a successful split).
    pub fn is_empty(&self) -> bool {
        self.ranges.is_empty()
    }

    /// Field `k` (empty if out of range).
    pub fn get(&self, k: usize) -> &[u8] {
        self.ranges.get(k).map_or(&[][..], |&(a, b)| &self.buf[a..b])
    }

    /// The fields, in order.
    pub fn iter(&self) -> impl Iterator<Item = &[u8]> + '_ {
        self.ranges.iter().map(|&(a, b)| &self.buf[a..b])
    }
}

/// Whether a line holds nothing but ASCII whitespace (a blank line, skipped).
pub fn is_blank(line: &[u8]) -> bool {
    line.iter().all(u8::is_ascii_whitespace)
}

/// One row of a [`CsvFile`].
#[derive(Debug)]
pub enum Row<'a> {
    /// A blank line (skipped; not a record).
    Blank,
    /// A record: its 1-based line number, and its fields or why the line could not be
    /// split.
    Record(u64, Result<&'a Fields, &'static str>),
}

/// A CSV file with a header, read line by line.
#[derive(Debug)]
pub struct CsvFile<R> {
    lines: LineReader<R>,
    fields: Fields,
    path: String,
    line: u64,
}

impl<R: Read> CsvFile<R> {
    /// Opens `reader` (named `path` in messages) and reads its header: the first
    /// non-blank line. Returns the file and the header's fields.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::MissingHeader`], or [`Error::BadHeader`] for a header
    /// that is too long or badly quoted.
    pub fn open(reader: R, path: &str) -> Result<(Self, Fields)> {
        let mut f =
            CsvFile { lines: LineReader::new(reader), fields: Fields::default(), path: path.to_owned(), line: 0 };
        loop {
            match f.next_row()? {
                None => return Err(Error::MissingHeader { path: path.to_owned() }),
                Some(Row::Blank) => {}
                Some(Row::Record(_, Ok(h))) => {
                    let header = h.clone();
                    return Ok((f, header));
                }
                Some(Row::Record(_, Err(why))) => {
                    return Err(Error::BadHeader { path: path.to_owned(), line: f.line, message: why });
                }
            }
        }
    }

    /// The next row, or `None` at the end.
    ///
    /// # Errors
    /// [`Error::Io`].
    pub fn next_row(&mut self) -> Result<Option<Row<'_>>> {
        let Some((n, line)) = self.lines.next_line().map_err(|e| Error::io(&self.path, e))? else {
            return Ok(None);
        };
        self.line = n;
        Ok(Some(match line {
            Line::TooLong => Row::Record(n, Err(TOO_LONG)),
            Line::Text(t) if is_blank(t) => Row::Blank,
            Line::Text(t) => match self.fields.split(t) {
                Ok(()) => Row::Record(n, Ok(&self.fields)),
                Err(e) => Row::Record(n, Err(e.describe())),
            },
        }))
    }

    /// The next record, skipping blank lines: its 1-based line number, and its fields
    /// or why the line could not be split. `None` at the end.
    ///
    /// # Errors
    /// [`Error::Io`].
    pub fn next_record(&mut self) -> Result<Option<(u64, Result<&Fields, &'static str>)>> {
        loop {
            let Some((n, line)) = self.lines.next_line().map_err(|e| Error::io(&self.path, e))? else {
                return Ok(None);
            };
            self.line = n;
            match line {
                Line::TooLong => return Ok(Some((n, Err(TOO_LONG)))),
                Line::Text(t) if is_blank(t) => {}
                Line::Text(t) => {
                    let split = self.fields.split(t);
                    return Ok(Some((n, split.map(|()| &self.fields).map_err(SplitError::describe))));
                }
            }
        }
    }

    /// The 1-based number of the line last returned.
    pub fn line(&self) -> u64 {
        self.line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader that returns at most `k` bytes per call, to exercise refills.
    struct Trickle<'a>(&'a [u8], usize);

    impl Read for Trickle<'_> {
        fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
            let n = self.1.min(out.len()).min(self.0.len());
            out[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    fn lines(input: &[u8], chunk: usize) -> Vec<(u64, Option<String>)> {
        let mut r = LineReader::new(Trickle(input, chunk));
        let mut out = Vec::new();
        while let Some((n, l)) = r.next_line().unwrap() {
            out.push((
                n,
                match l {
                    Line::Text(t) => Some(String::from_utf8_lossy(t).into_owned()),
                    Line::TooLong => None,
                },
            ));
        }
        out
    }

    fn numbered(v: &[(u64, &str)]) -> Vec<(u64, Option<String>)> {
        v.iter().map(|(n, s)| (*n, Some((*s).to_owned()))).collect()
    }

    #[test]
    fn counts_every_physical_line_whatever_the_terminator() {
        let want = numbered(&[(1, "h"), (2, "a"), (3, ""), (4, "b"), (5, "c")]);
        for input in [&b"h\na\n\nb\nc\n"[..], b"h\r\na\r\n\r\nb\r\nc", b"h\ra\r\rb\rc\r", b"h\na\r\n\rb\nc"] {
            for chunk in [1, 2, 3, 7, 1000] {
                assert_eq!(lines(input, chunk), want, "{:?} in chunks of {chunk}", String::from_utf8_lossy(input));
            }
        }
    }

    #[test]
    fn empty_input_has_no_lines() {
        assert!(lines(b"", 10).is_empty());
        assert_eq!(lines(b"\n", 10), numbered(&[(1, "")]));
    }

    #[test]
    fn over_long_lines_are_skipped_and_still_counted() {
        let mut input = b"a\n".to_vec();
        input.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES + 5));
        input.extend_from_slice(b"\r\nb\n");
        for chunk in [1000, 1 << 20] {
            let got = lines(&input, chunk);
            assert_eq!(got, vec![(1, Some("a".into())), (2, None), (3, Some("b".into()))], "chunk {chunk}");
        }
        // A line of exactly the limit is kept.
        let mut input = vec![b'y'; MAX_LINE_BYTES];
        input.push(b'\n');
        assert_eq!(lines(&input, 4096)[0].1.as_ref().map(String::len), Some(MAX_LINE_BYTES));
    }

    fn split(line: &str) -> Result<Vec<String>, SplitError> {
        let mut f = Fields::default();
        f.split(line.as_bytes())?;
        Ok(f.iter().map(|x| String::from_utf8_lossy(x).into_owned()).collect())
    }

    #[test]
    fn splits_plain_and_quoted_fields() {
        assert_eq!(split("a,b,,c").unwrap(), vec!["a", "b", "", "c"]);
        assert_eq!(split("").unwrap(), vec![""]);
        assert_eq!(split("\"a,b\",c").unwrap(), vec!["a,b", "c"]);
        assert_eq!(split("\"say \"\"hi\"\"\",x").unwrap(), vec!["say \"hi\"", "x"]);
        assert_eq!(split("x, \"y\" ,\"\"").unwrap(), vec!["x", "y", ""]);
        assert_eq!(split("ab\"c,d").unwrap(), vec!["ab\"c", "d"], "a quote inside a bare field is literal");
    }

    #[test]
    fn broken_quoting_is_an_error_of_the_line() {
        assert_eq!(split("\"abc,d"), Err(SplitError::UnclosedQuote));
        assert_eq!(split("\"abc\"x,d"), Err(SplitError::TextAfterQuote));
    }

    #[test]
    fn blank_means_only_whitespace() {
        assert!(is_blank(b""));
        assert!(is_blank(b" \t "));
        assert!(!is_blank(b" , "));
    }
}
