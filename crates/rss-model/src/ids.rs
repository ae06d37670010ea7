//! Identifiers of RSUs and vehicles, as real logs spell them.
//!
//! Real deployments do not number their units: RSUs are called `R0`, `rsu-12` or
//! `cbrssdr1-bes-comp`; vehicles are MACs in several spellings, C-V2X sidelink layer-2
//! ids (24 bits) or ITS station ids (32 bits). Both id types are short strings kept
//! **inline** (at most [`RsuId::MAX_LEN`] bytes, no heap), so they stay `Copy` and as cheap
//! to pass as the integers they replace.
//!
//! # The rules (also in `docs/formats.md`)
//! - An id is 1 to 31 printable ASCII characters other than the space, `,` and `"` (the
//!   CSV delimiter and quote) and `;` (the separator of id lists, as in `track.csv`'s
//!   `rsus`). Anything else is rejected with
//!   [`Error::InvalidId`], never truncated.
//! - The bytes are the identity: `7` and `007` are two RSUs. An id is written back exactly
//!   as it was read.
//! - The order is *natural*: ids of decimal digits without a leading zero sort as numbers
//!   (`2` < `10`) and before every other id; the others sort byte-wise. For the numeric ids
//!   of the simulator this is the order of the integers they used to be.
//! - A vehicle id that is a MAC in any common spelling — six octets separated by `:`, `-`
//!   or `.`, three groups of four hex digits separated by `.` (`0016.eaae.3c30`), or twelve
//!   bare hex digits — is that MAC, written in the canonical form `00:16:EA:AE:3C:30`. A
//!   string of only hex digits and separators that is none of these (`00:16:EA:AE:3C`) is
//!   rejected as a malformed MAC rather than taken as a token, so a typo cannot invent a
//!   vehicle; so is any text with a `:` (a token may not have one) and any six
//!   two-character groups separated by `-` or `.` (`ZZ-00-00-00-00-01`). Any other valid id is an opaque token, written as read. Twelve decimal
//!   digits are a MAC; a 32-bit station id has at most ten.

use std::cmp::Ordering;
use std::fmt;
use std::str::FromStr;

use crate::error::{Error, Result};

/// Capacity of an inline id, in bytes.
const CAP: usize = 31;

/// A validated id string stored inline: 1..=[`CAP`] bytes of the allowed alphabet, the
/// unused bytes zero (so the derived equality and hash see the content only).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct InlineId {
    len: u8,
    bytes: [u8; CAP],
}

impl InlineId {
    /// Validates and stores `s`; `None` when it breaks a rule of the module docs.
    fn new(s: &str) -> Option<Self> {
        let b = s.as_bytes();
        if b.is_empty() || b.len() > CAP || !b.iter().all(|&c| allowed(c)) {
            return None;
        }
        let mut bytes = [0u8; CAP];
        bytes[..b.len()].copy_from_slice(b);
        // `b.len() <= CAP = 31` fits in a byte.
        Some(InlineId { len: b.len() as u8, bytes })
    }

    fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    fn as_str(&self) -> &str {
        // Only ASCII is ever stored (`allowed`), so this cannot fail.
        std::str::from_utf8(self.as_bytes()).unwrap_or_default()
    }

    /// Whether the id is a canonical decimal number (digits, no leading zero).
    fn is_number(&self) -> bool {
        let b = self.as_bytes();
        b.iter().all(u8::is_ascii_digit) && (b.len() == 1 || b[0] != b'0')
    }
}

impl InlineId {
    /// The 31 bytes (zero-padded) as four big-endian words: comparing the words compares
    /// the bytes lexicographically, without a `memcmp` call.
    fn words(&self) -> [u64; 4] {
        let mut w = [0u64; 4];
        for (k, word) in w.iter_mut().enumerate() {
            let mut b = [0u8; 8];
            let end = (8 * k + 8).min(CAP);
            b[..end - 8 * k].copy_from_slice(&self.bytes[8 * k..end]);
            *word = u64::from_be_bytes(b);
        }
        w
    }
}

/// The natural order of the module docs: numbers first, by value; then byte-wise.
///
/// Byte-wise on the zero-padded arrays (`words`) is byte-wise on the ids: every allowed
/// byte is above zero, so a proper prefix still sorts first. Why not `as_bytes().cmp`:
/// the ids are the keys of every per-RSU map, and that comparison (a `memcmp` call)
/// was ≈ 11 % of the reproduction's CPU time (`docs/performance.md`, round 5).
impl Ord for InlineId {
    fn cmp(&self, other: &Self) -> Ordering {
        match (self.is_number(), other.is_number()) {
            // Canonical numbers: the shorter is the smaller; equal lengths compare by digits.
            (true, true) => self.len.cmp(&other.len).then_with(|| self.words().cmp(&other.words())),
            (true, false) => Ordering::Less,
            (false, true) => Ordering::Greater,
            (false, false) => self.words().cmp(&other.words()),
        }
    }
}

impl PartialOrd for InlineId {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Printable ASCII except space, `,`, `"` and `;`.
fn allowed(c: u8) -> bool {
    c.is_ascii_graphic() && !b",\";".contains(&c)
}

/// The identifier of a roadside unit, as written in the RSU table and the logs: an opaque
/// short string (`17`, `R0`, `cbrssdr1-bes-comp`). See the [module docs](self) for the
/// alphabet, the length limit and the order.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RsuId(InlineId);

impl RsuId {
    /// The longest id accepted, in bytes.
    pub const MAX_LEN: usize = CAP;

    /// An RSU id from its text.
    ///
    /// # Errors
    /// [`Error::InvalidId`] when `text` is empty, longer than [`RsuId::MAX_LEN`] bytes or
    /// has a character outside the alphabet (space, `,`, `"`, `;`, control or non-ASCII).
    pub fn new(text: &str) -> Result<Self> {
        InlineId::new(text).map(RsuId).ok_or_else(|| Error::InvalidId { what: "RSU", text: text.to_owned() })
    }

    /// The id as written.
    pub fn as_str(&self) -> &str {
        self.0.as_str()
    }

    /// The id's value when it is a canonical decimal number that fits in a `u32`
    /// (the simulator's RSUs are `0`, `1`, …).
    pub fn as_number(&self) -> Option<u32> {
        if self.0.is_number() { self.as_str().parse().ok() } else { None }
    }
}

impl From<u32> for RsuId {
    /// A numeric id (`7` is the RSU written `7` in the RSU table).
    fn from(index: u32) -> Self {
        let mut buf = [0u8; 10];
        let mut n = index;
        let mut start = buf.len();
        loop {
            start -= 1;
            // `n % 10 < 10` fits in a byte.
            buf[start] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        let mut bytes = [0u8; CAP];
        let digits = &buf[start..];
        bytes[..digits.len()].copy_from_slice(digits);
        RsuId(InlineId { len: digits.len() as u8, bytes })
    }
}

impl FromStr for RsuId {
    type Err = Error;

    /// Parses an id, ignoring surrounding whitespace.
    fn from_str(s: &str) -> Result<Self> {
        RsuId::new(s.trim())
    }
}

impl fmt::Display for RsuId {
    /// The id as written; honours width and alignment (`{:>6}`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl fmt::Debug for RsuId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "RsuId({:?})", self.as_str())
    }
}

impl serde::Serialize for RsuId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for RsuId {
    /// From a string, or from a non-negative integer (`rsu = 3` in a scenario's TOML).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = RsuId;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an RSU id: a short string or a non-negative integer")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<RsuId, E> {
                RsuId::new(v).map_err(E::custom)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<RsuId, E> {
                u32::try_from(v).map(RsuId::from).map_err(|_| E::custom(format!("RSU id {v} exceeds 4294967295")))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<RsuId, E> {
                u64::try_from(v)
                    .map_err(|_| E::custom(format!("RSU id {v} is negative")))
                    .and_then(|v| self.visit_u64(v))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// A 48-bit IEEE MAC address identifying a vehicle's on-board unit.
///
/// Parsing accepts either case and the spellings of the [module docs](self); display is
/// upper case with `:` (`00:16:EA:AE:3C:30`), the form the paper's logs use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MacAddress(pub [u8; 6]);

impl MacAddress {
    /// A locally administered unicast address built from a vehicle index: the
    /// simulator's vehicles are `02:00:00:00:00:01`, `02:00:00:00:00:02`, ….
    pub fn simulated(index: u32) -> Self {
        let b = index.to_be_bytes();
        MacAddress([0x02, 0x00, b[0], b[1], b[2], b[3]])
    }

    /// Parses the spellings of the module docs; `None` for anything else.
    fn parse(t: &str) -> Option<Self> {
        let hex_run = |p: &str, len: usize| p.len() == len && p.bytes().all(|b| b.is_ascii_hexdigit());
        let groups: Vec<&str> = match [':', '-', '.'].into_iter().find(|&c| t.contains(c)) {
            Some(sep) => t.split(sep).collect(),
            None => vec![t],
        };
        // The digits of the accepted group layouts: 6 × 2 (any one separator), 3 × 4 (`.`),
        // 1 × 12 (bare). `from_str_radix` alone would accept a sign (`+F`): `hex_run` first.
        let ok = match groups.len() {
            6 => groups.iter().all(|g| hex_run(g, 2)),
            3 => t.contains('.') && groups.iter().all(|g| hex_run(g, 4)),
            1 => hex_run(t, 12),
            _ => false,
        };
        if !ok {
            return None;
        }
        let digits: String = groups.concat();
        let mut out = [0u8; 6];
        for (k, byte) in out.iter_mut().enumerate() {
            *byte = u8::from_str_radix(digits.get(2 * k..2 * k + 2)?, 16).ok()?;
        }
        Some(MacAddress(out))
    }
}

impl FromStr for MacAddress {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        MacAddress::parse(s.trim()).ok_or_else(|| Error::InvalidMac(s.to_owned()))
    }
}

impl fmt::Display for MacAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let b = self.0;
        write!(f, "{:02X}:{:02X}:{:02X}:{:02X}:{:02X}:{:02X}", b[0], b[1], b[2], b[3], b[4], b[5])
    }
}

/// Whether a text that is not a MAC was meant to be one: it has a `:` (tokens may not), or
/// only hex digits and separators with at least one separator, or six two-character groups
/// separated by `-` or `.`. Such a text is a malformed MAC, not a token.
fn looks_like_mac(t: &str) -> bool {
    let is_sep = |b: u8| b":-.".contains(&b);
    let six_pairs = |sep: char| {
        let g: Vec<&str> = t.split(sep).collect();
        g.len() == 6 && g.iter().all(|p| p.len() == 2)
    };
    t.contains(':')
        || (t.bytes().all(|b| b.is_ascii_hexdigit() || is_sep(b)) && t.bytes().any(is_sep))
        || six_pairs('-')
        || six_pairs('.')
}

/// The identifier of a vehicle: a [`MacAddress`] or an opaque token (a sidelink layer-2
/// id, an ITS station id, any name a log uses). See the [module docs](self) for how a text
/// is read and how it is written back.
///
/// MACs order before tokens; MACs by their octets, tokens in the natural order.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VehicleId(Repr);

#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Repr {
    Mac(MacAddress),
    Token(InlineId),
}

impl VehicleId {
    /// The simulator's vehicle `index`: the MAC [`MacAddress::simulated`].
    pub fn simulated(index: u32) -> Self {
        VehicleId(Repr::Mac(MacAddress::simulated(index)))
    }

    /// A vehicle id from its text, with the rules of the [module docs](self).
    ///
    /// # Errors
    /// [`Error::InvalidMac`] for a malformed MAC (only hex digits and separators, but not
    /// a MAC spelling); [`Error::InvalidId`] for a text outside the id alphabet.
    pub fn new(text: &str) -> Result<Self> {
        if let Some(mac) = MacAddress::parse(text) {
            return Ok(VehicleId(Repr::Mac(mac)));
        }
        if looks_like_mac(text) {
            return Err(Error::InvalidMac(text.to_owned()));
        }
        InlineId::new(text)
            .map(|t| VehicleId(Repr::Token(t)))
            .ok_or_else(|| Error::InvalidId { what: "vehicle", text: text.to_owned() })
    }

    /// The MAC, when the id is one.
    pub fn mac(&self) -> Option<MacAddress> {
        match self.0 {
            Repr::Mac(m) => Some(m),
            Repr::Token(_) => None,
        }
    }

    /// The token, when the id is not a MAC.
    pub fn token(&self) -> Option<&str> {
        match &self.0 {
            Repr::Mac(_) => None,
            Repr::Token(t) => Some(t.as_str()),
        }
    }
}

impl VehicleId {
    /// The vehicle with this MAC (as [`From<MacAddress>`], usable in a `const`).
    pub const fn from_mac(mac: MacAddress) -> Self {
        VehicleId(Repr::Mac(mac))
    }
}

impl From<MacAddress> for VehicleId {
    fn from(mac: MacAddress) -> Self {
        VehicleId::from_mac(mac)
    }
}

impl FromStr for VehicleId {
    type Err = Error;

    /// Parses an id, ignoring surrounding whitespace.
    fn from_str(s: &str) -> Result<Self> {
        VehicleId::new(s.trim())
    }
}

impl fmt::Display for VehicleId {
    /// The canonical form: a MAC as `00:16:EA:AE:3C:30`, a token as read.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.0 {
            Repr::Mac(m) => m.fmt(f),
            Repr::Token(t) => f.pad(t.as_str()),
        }
    }
}

impl fmt::Debug for VehicleId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "VehicleId({:?})", self.to_string())
    }
}

impl serde::Serialize for VehicleId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for VehicleId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        VehicleId::new(&s).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn mac_spellings_are_one_mac() {
        let canonical: MacAddress = "00:16:EA:AE:3C:30".parse().unwrap();
        for s in [
            "00:16:ea:AE:3c:30",
            "00-16-EA-AE-3C-30",
            "00.16.ea.ae.3c.30",
            "0016.eaae.3c30",
            "0016EAAE3C30",
            " 0016eaae3c30 ",
        ] {
            assert_eq!(s.parse::<MacAddress>().unwrap(), canonical, "{s}");
            assert_eq!(s.parse::<VehicleId>().unwrap().to_string(), "00:16:EA:AE:3C:30", "{s}");
        }
        // The issue's example: twelve bare hex digits.
        assert_eq!("e78f135624ce".parse::<VehicleId>().unwrap().to_string(), "E7:8F:13:56:24:CE");
    }

    #[test]
    fn malformed_macs_are_rejected_not_tokens() {
        for bad in [
            "00:16:EA:AE:3C",
            "00:16:EA:AE:3C:30:11",
            "0:16:EA:AE:3C:30",
            "00:16-EA:AE:3C:30",
            "0016-eaae-3c30",
            "0016eaae3c3",
            "00:16:EA:AE:3C:3G",
        ] {
            assert!(bad.parse::<MacAddress>().is_err(), "{bad} as a MAC");
        }
        // Hex digits and separators only: a typo of a MAC, not a new vehicle.
        for bad in [
            "00:16:EA:AE:3C",
            "0016-eaae-3c30",
            "00:16:EA:AE:3C:30:11",
            "ZZ:00:00:00:00:01",
            "ZZ-00-00-00-00-01",
            "station:12",
        ] {
            assert!(matches!(bad.parse::<VehicleId>(), Err(Error::InvalidMac(_))), "{bad}");
        }
        for bad in ["+0:16:EA:AE:3C:30", "00:16:EA:AE:3C:+F"] {
            assert!(bad.parse::<MacAddress>().is_err(), "{bad}");
        }
    }

    #[test]
    fn tokens_are_kept_as_read() {
        for s in ["0x1A2B3C", "1a2b3c", "4294967295", "obu-7", "veh.3", "ITS_station_12"] {
            let v: VehicleId = s.parse().unwrap();
            assert_eq!(v.token(), Some(s));
            assert_eq!(v.mac(), None);
            assert_eq!(v.to_string(), s);
        }
        assert!(VehicleId::simulated(1).mac().is_some());
    }

    #[test]
    fn ids_outside_the_alphabet_are_rejected() {
        let long = "r".repeat(RsuId::MAX_LEN + 1);
        for bad in ["", "a b", "a,b", "a\"b", "a;b", "é", "tab\tx", long.as_str()] {
            assert!(matches!(RsuId::new(bad), Err(Error::InvalidId { what: "RSU", .. })), "{bad:?}");
            assert!(VehicleId::new(bad).is_err(), "{bad:?}");
        }
        assert_eq!(RsuId::new(&"r".repeat(RsuId::MAX_LEN)).unwrap().as_str().len(), 31);
    }

    #[test]
    fn numeric_ids_sort_as_numbers_before_names() {
        let mut ids: Vec<RsuId> =
            ["R0", "10", "2", "007", "0", "rsu-12", "4294967295"].iter().map(|s| RsuId::new(s).unwrap()).collect();
        ids.sort();
        let got: Vec<&str> = ids.iter().map(RsuId::as_str).collect();
        assert_eq!(got, ["0", "2", "10", "4294967295", "007", "R0", "rsu-12"]);
        assert_ne!(RsuId::new("7").unwrap(), RsuId::new("007").unwrap());
    }

    #[test]
    fn rsu_ids_deserialize_from_strings_and_integers() {
        #[derive(serde::Deserialize)]
        struct Row {
            rsu: RsuId,
        }
        let a: Row = toml::from_str("rsu = 3").unwrap();
        let b: Row = toml::from_str("rsu = \"R0\"").unwrap();
        assert_eq!(a.rsu, RsuId::from(3));
        assert_eq!(b.rsu.as_str(), "R0");
        assert!(toml::from_str::<Row>("rsu = -1").is_err());
        assert!(toml::from_str::<Row>("rsu = \"a b\"").is_err());
    }

    #[test]
    fn simulated_macs_are_distinct_and_locally_administered() {
        let a = MacAddress::simulated(1);
        let b = MacAddress::simulated(256);
        assert_ne!(a, b);
        assert_eq!(a.0[0] & 0b10, 0b10);
        assert_eq!(a.0[0] & 0b01, 0);
    }

    proptest! {
        /// `From<u32>` writes the integer's decimal digits, and the natural order of
        /// numeric ids is the order of the integers.
        #[test]
        fn numeric_ids_keep_the_integer_order(a: u32, b: u32) {
            let (ia, ib) = (RsuId::from(a), RsuId::from(b));
            prop_assert_eq!(ia.as_str(), a.to_string());
            prop_assert_eq!(ia.as_number(), Some(a));
            prop_assert_eq!(ia.cmp(&ib), a.cmp(&b));
        }

        /// Every valid id reads back from what it writes; the order is a total order
        /// consistent with equality.
        #[test]
        fn ids_round_trip_and_order_is_total(a in "[!#-+\\--:<-~]{1,31}", b in "[!#-+\\--:<-~]{1,31}") {
            let (ia, ib) = (RsuId::new(&a).unwrap(), RsuId::new(&b).unwrap());
            prop_assert_eq!(ia.to_string().parse::<RsuId>().unwrap(), ia);
            prop_assert_eq!(ia.cmp(&ib) == Ordering::Equal, a == b);
            prop_assert_eq!(ia.cmp(&ib), ib.cmp(&ia).reverse());
            // The word comparison is the byte-wise one of the module docs.
            let natural = |x: &str| (!(x.bytes().all(|c| c.is_ascii_digit()) && (x.len() == 1 || !x.starts_with('0'))), if x.bytes().all(|c| c.is_ascii_digit()) && (x.len() == 1 || !x.starts_with('0')) { x.len() } else { 0 });
            prop_assert_eq!(ia.cmp(&ib), natural(&a).cmp(&natural(&b)).then_with(|| a.as_bytes().cmp(b.as_bytes())));
            if let Ok(v) = VehicleId::new(&a) {
                prop_assert_eq!(v.to_string().parse::<VehicleId>().unwrap(), v);
            }
        }

        /// Every MAC reads back from each of its spellings.
        #[test]
        fn macs_read_back_from_every_spelling(o: [u8; 6]) {
            let m = MacAddress(o);
            let h: Vec<String> = o.iter().map(|b| format!("{b:02x}")).collect();
            for s in [m.to_string(), h.join("-"), h.join("."), h.concat(), format!("{}{}.{}{}.{}{}", h[0], h[1], h[2], h[3], h[4], h[5])] {
                prop_assert_eq!(s.parse::<MacAddress>().unwrap(), m);
                prop_assert_eq!(s.parse::<VehicleId>().unwrap(), VehicleId::from(m));
            }
        }
    }
}
