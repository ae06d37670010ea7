//! Parsing of single CSV fields (vehicle id, RSU id, decimal numbers) from raw bytes, and the
//! header's column lookup.
//!
//! The readers work on bytes, so a line with invalid UTF-8 is still read:
//! only a field the reader needs has to be valid, and a bad one rejects just its line.
//! Every parser ignores leading and trailing ASCII whitespace.

use cv2x_rss_model::{MacAddress, RsuId, VehicleId};

use crate::error::{Error, Result};
use crate::lines::Fields;

/// Parses a vehicle id: a MAC in any of its spellings or an opaque token, by the rules of
/// [`cv2x_rss_model::ids`]. The canonical spelling `00:16:EA:AE:3C:30` (either case) takes a
/// fast path on bytes, since the readers parse millions of them.
pub fn parse_vehicle(field: &[u8]) -> Option<VehicleId> {
    let b = field.trim_ascii();
    if let Some(mac) = canonical_mac(b) {
        return Some(VehicleId::from(mac));
    }
    std::str::from_utf8(b).ok().and_then(|s| VehicleId::new(s).ok())
}

/// Six two-digit hex octets separated by `:`; `None` for any other spelling. Strict about
/// digits: a sign, as in `+F:…`, is not a hex digit.
fn canonical_mac(b: &[u8]) -> Option<MacAddress> {
    if b.len() != 17 {
        return None;
    }
    let mut out = [0u8; 6];
    for (k, byte) in out.iter_mut().enumerate() {
        let i = 3 * k;
        if k < 5 && b[i + 2] != b':' {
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

/// Parses an RSU id: an opaque short string by the rules of [`cv2x_rss_model::ids`]
/// (`17`, `R0`, `cbrssdr1-bes-comp`), surrounding whitespace ignored.
pub fn parse_rsu_id(field: &[u8]) -> Option<RsuId> {
    std::str::from_utf8(field.trim_ascii()).ok().and_then(|s| RsuId::new(s).ok())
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
    fn vehicle_ids_accept_every_mac_spelling_and_tokens() {
        let want = VehicleId::from(MacAddress([0x00, 0x16, 0xEA, 0xAE, 0x3C, 0x30]));
        for s in [
            "00:16:EA:AE:3C:30",
            "00:16:ea:ae:3c:30",
            "00-16-Ea-aE-3c-30",
            "  00:16:EA:AE:3C:30\t",
            "0016.eaae.3c30",
            "0016eaae3c30",
        ] {
            assert_eq!(parse_vehicle(s.as_bytes()), Some(want), "{s}");
        }
        assert_eq!(parse_vehicle(b"obu-17").and_then(|v| v.token().map(str::to_owned)).as_deref(), Some("obu-17"));
    }

    #[test]
    fn vehicle_ids_reject_what_rss_model_rejects_and_signs() {
        for s in [
            &b""[..],
            b"00:16:EA:AE:3C",
            b"00:16:EA:AE:3C:30:11",
            b"0:16:EA:AE:3C:30",
            b"00:16-EA:AE:3C:30",
            b"+0:16:EA:AE:3C:30",
            b"001:6E:AA:E3:C3:0",
            b"a b",
            b"\xFF\xFE",
        ] {
            assert_eq!(parse_vehicle(s), None, "{}", show(s));
        }
    }

    proptest::proptest! {
        /// The byte fast path and the model's parser agree on every input.
        #[test]
        fn vehicle_parser_agrees_with_rss_model(s in "[0-9a-fA-F:.x -]{0,20}") {
            proptest::prop_assert_eq!(parse_vehicle(s.as_bytes()), s.trim().parse::<VehicleId>().ok());
        }
    }

    #[test]
    fn rsu_ids_are_opaque_strings() {
        assert_eq!(parse_rsu_id(b"17"), Some(RsuId::from(17)));
        assert_eq!(parse_rsu_id(b" 0 "), Some(RsuId::from(0)));
        assert_eq!(parse_rsu_id(b"cbrssdr1-bes-comp").map(|r| r.to_string()).as_deref(), Some("cbrssdr1-bes-comp"));
        assert_eq!(parse_rsu_id(b"007").map(|r| r.to_string()).as_deref(), Some("007"));
        for bad in [&b""[..], b"a b", b"a,b", b"\xFF", &[b'r'; 32][..]] {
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
