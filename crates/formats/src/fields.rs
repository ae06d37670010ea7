//! Parsing of single CSV fields (MAC, RSU id, decimal numbers) from raw bytes, and the
//! header's column lookup.
//!
//! The readers work on bytes, so a line with invalid UTF-8 is still read:
//! only a field the reader needs has to be valid, and a bad one rejects just its line.
//! Every parser ignores leading and trailing ASCII whitespace.

use cv2x_rss_model::MacAddress;

use crate::error::{Error, Result};
use crate::lines::Fields;

/// Parses a MAC address: six two-digit hex octets, either case, all separated by `:` or
/// all by `-` (`00:16:ea:AE:3C:30`, `00-16-EA-AE-3C-30`).
///
/// This is the syntax of [`MacAddress`]'s `FromStr`, implemented on bytes for speed
/// (the readers parse millions of them) and strict about digits: a sign, as in
/// `+F:…`, is not a hex digit.
pub fn parse_mac(field: &[u8]) -> Option<MacAddress> {
    let b = field.trim_ascii();
    if b.len() != 17 {
        return None;
    }
    let sep = b[2];
    if sep != b':' && sep != b'-' {
        return None;
    }
    let mut out = [0u8; 6];
    for (k, byte) in out.iter_mut().enumerate() {
        let i = 3 * k;
        if k < 5 && b[i + 2] != sep {
            return None;
        }
        *byte = (hex(b[i])? << 4) | hex(b[i + 1])?;
    }
    Some(MacAddress(out))
}

fn hex(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Parses an RSU id: an unsigned decimal integer that fits in `u32` (digits only).
pub fn parse_rsu_id(field: &[u8]) -> Option<u32> {
    let b = field.trim_ascii();
    if b.is_empty() || b.len() > 10 {
        return None;
    }
    let mut v: u64 = 0;
    for &c in b {
        if !c.is_ascii_digit() {
            return None;
        }
        v = v * 10 + u64::from(c - b'0');
    }
    u32::try_from(v).ok()
}

/// Why a decimal number could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NumberError {
    /// The field is empty (a missing value).
    Empty,
    /// Not a decimal number.
    Syntax,
    /// `inf`, `NaN`, or a value that overflows `f64`.
    NonFinite,
}

/// Parses a finite decimal number (`f64` syntax; `-0` becomes `+0`, so that equal
/// values have equal bits).
///
/// # Errors
/// [`NumberError`] saying why.
pub fn parse_number(field: &[u8]) -> std::result::Result<f64, NumberError> {
    let b = field.trim_ascii();
    if b.is_empty() {
        return Err(NumberError::Empty);
    }
    let s = std::str::from_utf8(b).map_err(|_| NumberError::Syntax)?;
    let v: f64 = s.parse().map_err(|_| NumberError::Syntax)?;
    if v.is_finite() { Ok(v + 0.0) } else { Err(NumberError::NonFinite) }
}

/// A header field as text for messages (lossy for invalid UTF-8).
pub fn show(field: &[u8]) -> String {
    let s = String::from_utf8_lossy(field);
    // Keep messages one line and short even for garbage input.
    let mut out: String = s.chars().take(60).map(|c| if c.is_control() { '\u{FFFD}' } else { c }).collect();
    if s.chars().count() > 60 {
        out.push('…');
    }
    out
}

/// The column positions of a header.
#[derive(Debug, Clone)]
pub struct Columns {
    /// For each wanted name (in the order given to [`Columns::find`]), its index.
    pub index: Vec<Option<usize>>,
    /// Header names the reader does not use, in header order.
    pub ignored: Vec<String>,
    /// The number of fields in the header; a data row must have as many.
    pub width: usize,
}

impl Columns {
    /// Finds the columns `wanted` in `header`, by name: ASCII case-insensitive, with
    /// surrounding whitespace and a leading UTF-8 byte-order mark ignored.
    ///
    /// # Errors
    /// [`Error::DuplicateColumn`] if a wanted name appears twice.
    pub fn find(header: &Fields, path: &str, wanted: &[&'static str]) -> Result<Self> {
        let mut index = vec![None; wanted.len()];
        let mut ignored = Vec::new();
        for (i, raw) in header.iter().enumerate() {
            let raw = if i == 0 { raw.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(raw) } else { raw };
            let name = raw.trim_ascii();
            match wanted.iter().position(|w| w.as_bytes().eq_ignore_ascii_case(name)) {
                Some(k) if index[k].is_some() => {
                    return Err(Error::DuplicateColumn { path: path.to_owned(), column: wanted[k] });
                }
                Some(k) => index[k] = Some(i),
                None => ignored.push(show(name)),
            }
        }
        Ok(Columns { index, ignored, width: header.len() })
    }

    /// The index of required column `k` (named `wanted[k]`).
    ///
    /// # Errors
    /// [`Error::MissingColumn`].
    pub fn required(&self, k: usize, wanted: &[&'static str], path: &str) -> Result<usize> {
        self.index[k].ok_or_else(|| Error::MissingColumn { path: path.to_owned(), column: wanted[k] })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mac_accepts_case_and_both_separators() {
        let want = MacAddress([0x00, 0x16, 0xEA, 0xAE, 0x3C, 0x30]);
        for s in ["00:16:EA:AE:3C:30", "00:16:ea:ae:3c:30", "00-16-Ea-aE-3c-30", "  00:16:EA:AE:3C:30\t"] {
            assert_eq!(parse_mac(s.as_bytes()), Some(want), "{s}");
        }
    }

    #[test]
    fn mac_rejects_what_rss_model_rejects_and_signs() {
        for s in [
            "",
            "00:16:EA:AE:3C",
            "00:16:EA:AE:3C:30:11",
            "0:16:EA:AE:3C:30",
            "00:16:EA:AE:3C:3G",
            "00:16-EA:AE:3C:30",
            "00.16.EA.AE.3C.30",
            "+0:16:EA:AE:3C:30",
            "001:6E:AA:E3:C3:0",
        ] {
            assert_eq!(parse_mac(s.as_bytes()), None, "{s}");
        }
    }

    #[test]
    fn mac_agrees_with_rss_model_on_valid_input() {
        for s in ["02:00:00:00:00:01", "ff-ff-ff-ff-ff-ff", "0a:1B:2c:3D:4e:5F"] {
            assert_eq!(parse_mac(s.as_bytes()), s.parse::<MacAddress>().ok());
        }
    }

    #[test]
    fn rsu_ids_are_unsigned_u32() {
        assert_eq!(parse_rsu_id(b"17"), Some(17));
        assert_eq!(parse_rsu_id(b" 0 "), Some(0));
        assert_eq!(parse_rsu_id(b"4294967295"), Some(u32::MAX));
        for bad in [&b"4294967296"[..], b"-1", b"+1", b"1.0", b"", b"x", b"99999999999"] {
            assert_eq!(parse_rsu_id(bad), None, "{}", show(bad));
        }
    }

    #[test]
    fn numbers_distinguish_empty_syntax_and_non_finite() {
        assert_eq!(parse_number(b"-60.25"), Ok(-60.25));
        assert_eq!(parse_number(b" -0 ").map(f64::to_bits), Ok(0.0f64.to_bits()));
        assert_eq!(parse_number(b""), Err(NumberError::Empty));
        assert_eq!(parse_number(b"-6O"), Err(NumberError::Syntax));
        assert_eq!(parse_number(b"\xFF"), Err(NumberError::Syntax));
        assert_eq!(parse_number(b"NaN"), Err(NumberError::NonFinite));
        assert_eq!(parse_number(b"-inf"), Err(NumberError::NonFinite));
        assert_eq!(parse_number(b"1e400"), Err(NumberError::NonFinite));
    }

    fn fields(line: &str) -> Fields {
        let mut f = Fields::default();
        f.split(line.as_bytes()).unwrap();
        f
    }

    #[test]
    fn columns_are_found_by_name_in_any_order_and_case() {
        let header = fields("\u{FEFF}RSSI, rsu ,note,Timestamp,mac");
        let wanted = ["mac", "timestamp", "rsu", "rssi"];
        let c = Columns::find(&header, "f.csv", &wanted).unwrap();
        assert_eq!(c.index, vec![Some(4), Some(3), Some(1), Some(0)]);
        assert_eq!(c.ignored, vec!["note".to_owned()]);
        assert_eq!(c.width, 5);
    }

    #[test]
    fn a_repeated_or_missing_column_is_an_error() {
        let wanted = ["mac", "rssi"];
        let header = fields("mac,rssi,MAC");
        assert!(matches!(Columns::find(&header, "f.csv", &wanted), Err(Error::DuplicateColumn { column: "mac", .. })));
        let header = fields("mac");
        let c = Columns::find(&header, "f.csv", &wanted).unwrap();
        assert!(matches!(c.required(1, &wanted, "f.csv"), Err(Error::MissingColumn { column: "rssi", .. })));
    }
}
