//! Timestamps: decimal seconds, or ISO-8601 / RFC 3339 date-times with a time zone.
//!
//! Every time inside the library is `f64` seconds. A log may write either form (see
//! `docs/formats.md`):
//!
//! - **seconds**: a finite decimal number, e.g. Unix time `1680000000.125`, or the
//!   simulator's `12.300` (an exponent such as `1.5e3` is accepted, `inf`/`NaN` are not);
//! - **ISO-8601**: `YYYY-MM-DDTHH:MM:SS[.fraction]` followed by `Z` or an offset
//!   `±HH:MM`, `±HHMM` or `±HH` (the separator may also be a space or a lower-case
//!   `t`, as RFC 3339 allows). It is converted to seconds since the Unix epoch,
//!   1970-01-01T00:00:00Z. A date-time *without* a time zone is rejected: it names no
//!   instant, and guessing the zone would shift every reading of a log silently.
//!
//! The conversion is exact up to the final rounding: the whole seconds are computed in
//! integers (days from the civil date by Hinnant's algorithm), the fraction is kept as
//! decimal digits, and the decimal number `seconds.fraction` is then rounded once to the
//! nearest `f64`, so an ISO time and the decimal-seconds spelling of the same instant
//! give the same bits. A leap second (`:60`) is read as POSIX time does, i.e. as the
//! first second of the next minute.

use std::fmt;

/// Why a timestamp could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TimestampError {
    /// The field is empty.
    Empty,
    /// A decimal number that is infinite or NaN.
    NonFinite,
    /// Neither a decimal number nor an ISO-8601 date-time.
    Syntax,
    /// An ISO-8601 date-time without `Z` or a `±HH:MM` offset.
    NoTimeZone,
    /// A field of the date or time is out of range (month 13, 30 February, 25 h, …).
    OutOfRange,
    /// More than [`MAX_FRACTION_DIGITS`] digits after the decimal point of an ISO time.
    TooPrecise,
}

impl fmt::Display for TimestampError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TimestampError::Empty => "empty",
            TimestampError::NonFinite => "not a finite number",
            TimestampError::Syntax => "neither seconds nor an ISO-8601 date-time",
            TimestampError::NoTimeZone => "ISO-8601 date-time without a time zone (add `Z` or `+HH:MM`)",
            TimestampError::OutOfRange => "a date or time field is out of range",
            TimestampError::TooPrecise => "more than 24 fractional digits",
        })
    }
}

impl std::error::Error for TimestampError {}

/// The most fractional-second digits an ISO-8601 timestamp may carry (a yoctosecond;
/// far below the resolution of an `f64` time).
pub const MAX_FRACTION_DIGITS: usize = 24;

/// Parses a timestamp (decimal seconds or ISO-8601 with a time zone) into seconds.
///
/// Leading and trailing ASCII whitespace is ignored.
///
/// # Errors
/// A [`TimestampError`] saying what is wrong.
///
/// # Examples
/// ```
/// use cv2x_formats::time::parse_timestamp;
/// assert_eq!(parse_timestamp("1680000000.125"), Ok(1_680_000_000.125));
/// assert_eq!(parse_timestamp("2023-03-28T18:40:00.125+08:00"), Ok(1_680_000_000.125));
/// assert_eq!(parse_timestamp("2023-03-28T10:40:00.125Z"), Ok(1_680_000_000.125));
/// assert!(parse_timestamp("2023-03-28T10:40:00").is_err()); // no time zone
/// ```
pub fn parse_timestamp(s: &str) -> Result<f64, TimestampError> {
    let s = s.trim_ascii();
    if s.is_empty() {
        return Err(TimestampError::Empty);
    }
    // A date-time has a '-' after four digits; a number never does (a negative
    // number starts with '-', an exponent's sign follows an 'e').
    let b = s.as_bytes();
    if b.len() >= 5 && b[..4].iter().all(u8::is_ascii_digit) && b[4] == b'-' {
        return parse_iso8601(s);
    }
    // Only digits, signs, '.', and 'e'/'E' are allowed, which keeps out `inf`,
    // `NaN` and `infinity` (accepted by `f64::from_str`).
    if !b.iter().all(|c| c.is_ascii_digit() || matches!(c, b'.' | b'-' | b'+' | b'e' | b'E')) {
        return Err(TimestampError::Syntax);
    }
    let v: f64 = s.parse().map_err(|_| TimestampError::Syntax)?;
    if v.is_finite() { Ok(v + 0.0) } else { Err(TimestampError::NonFinite) }
}

/// The unit of a log's numeric timestamps (ISO-8601 date-times are absolute and never
/// scaled). Logs exported from other systems often count Unix milliseconds or
/// nanoseconds; read as seconds they would be 1000 or 10⁹ times too far apart.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum TimeUnit {
    /// Seconds (the default).
    #[default]
    Seconds,
    /// Milliseconds.
    Milliseconds,
    /// Microseconds.
    Microseconds,
    /// Nanoseconds.
    Nanoseconds,
}

impl TimeUnit {
    /// Every unit, coarsest first.
    pub const ALL: [TimeUnit; 4] =
        [TimeUnit::Seconds, TimeUnit::Milliseconds, TimeUnit::Microseconds, TimeUnit::Nanoseconds];

    /// How many of this unit make a second.
    pub fn per_second(self) -> f64 {
        match self {
            TimeUnit::Seconds => 1.0,
            TimeUnit::Milliseconds => 1e3,
            TimeUnit::Microseconds => 1e6,
            TimeUnit::Nanoseconds => 1e9,
        }
    }

    /// The short name (`s`, `ms`, `us`, `ns`), as `cv2x-loca --time-unit` takes it.
    pub fn name(self) -> &'static str {
        match self {
            TimeUnit::Seconds => "s",
            TimeUnit::Milliseconds => "ms",
            TimeUnit::Microseconds => "us",
            TimeUnit::Nanoseconds => "ns",
        }
    }

    /// The unit a numeric timestamp read as seconds most likely has, when it cannot be
    /// seconds (see [`MAX_PLAUSIBLE_SECONDS`]): the one that puts it in the years
    /// 1973–5138 of Unix time. `None` if the value is plausible seconds or no unit
    /// fits.
    pub fn guess(seconds: f64) -> Option<TimeUnit> {
        if seconds.abs() < MAX_PLAUSIBLE_SECONDS {
            return None;
        }
        TimeUnit::ALL[1..].iter().copied().find(|u| {
            let s = seconds.abs() / u.per_second();
            (1e8..MAX_PLAUSIBLE_SECONDS).contains(&s)
        })
    }
}

impl fmt::Display for TimeUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The largest magnitude a timestamp in seconds may have: 10¹¹ s after the Unix epoch
/// is the year 5138. Unix *milliseconds* of today (1.7·10¹²) are beyond it, so a log
/// in milliseconds or nanoseconds read as seconds is refused instead of giving
/// instants 1000 times too far apart.
pub const MAX_PLAUSIBLE_SECONDS: f64 = 1e11;

/// [`parse_timestamp`] with numeric values in `unit` (ISO-8601 date-times are not
/// scaled). The result is seconds.
///
/// # Errors
/// As [`parse_timestamp`].
///
/// # Examples
/// ```
/// use cv2x_formats::time::{TimeUnit, parse_timestamp, parse_timestamp_in};
/// assert_eq!(parse_timestamp_in("1680000000125", TimeUnit::Milliseconds), parse_timestamp("1680000000.125"));
/// assert_eq!(parse_timestamp_in("2023-03-28T10:40:00Z", TimeUnit::Nanoseconds), Ok(1_680_000_000.0));
/// ```
pub fn parse_timestamp_in(s: &str, unit: TimeUnit) -> Result<f64, TimestampError> {
    let v = parse_timestamp(s)?;
    let t = s.trim_ascii().as_bytes();
    let iso = t.len() >= 5 && t[..4].iter().all(u8::is_ascii_digit) && t[4] == b'-';
    if iso || unit == TimeUnit::Seconds { Ok(v) } else { Ok(v / unit.per_second() + 0.0) }
}

/// Days from 1970-01-01 to the proleptic-Gregorian date `y-m-d` (negative before it).
///
/// Howard Hinnant's `days_from_civil` (public-domain "chrono-Compatible Low-Level Date
/// Algorithms"): valid for every date representable in `i64` years; `m` in 1..=12 and
/// `d` in 1..=31 are assumed (the caller checks).
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400); // [0, 399]
    let m = i64::from(m);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(d) - 1; // [0, 365]
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy; // [0, 146096]
    era * 146_097 + doe - 719_468
}

/// Whether `y` is a leap year of the proleptic Gregorian calendar.
pub fn is_leap_year(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

/// The number of days of month `m` (1..=12) of year `y`.
pub fn days_in_month(y: i64, m: u32) -> u32 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap_year(y) => 29,
        _ => 28,
    }
}

/// A little cursor over the bytes of an ISO-8601 string.
struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    /// Reads exactly `n` ASCII digits as a number.
    fn digits(&mut self, n: usize) -> Result<u32, TimestampError> {
        let end = self.i + n;
        let s = self.b.get(self.i..end).ok_or(TimestampError::Syntax)?;
        let mut v = 0u32;
        for &c in s {
            if !c.is_ascii_digit() {
                return Err(TimestampError::Syntax);
            }
            v = v * 10 + u32::from(c - b'0');
        }
        self.i = end;
        Ok(v)
    }

    /// Consumes `c` or fails.
    fn expect(&mut self, c: u8) -> Result<(), TimestampError> {
        if self.peek() == Some(c) {
            self.i += 1;
            Ok(())
        } else {
            Err(TimestampError::Syntax)
        }
    }

    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }
}

/// Parses `YYYY-MM-DDTHH:MM:SS[.f](Z|±HH[:MM])`.
fn parse_iso8601(s: &str) -> Result<f64, TimestampError> {
    let mut c = Cursor { b: s.as_bytes(), i: 0 };
    let year = i64::from(c.digits(4)?);
    c.expect(b'-')?;
    let month = c.digits(2)?;
    c.expect(b'-')?;
    let day = c.digits(2)?;
    match c.peek() {
        Some(b'T' | b't' | b' ') => c.i += 1,
        None => return Err(TimestampError::NoTimeZone),
        _ => return Err(TimestampError::Syntax),
    }
    let hour = c.digits(2)?;
    c.expect(b':')?;
    let minute = c.digits(2)?;
    c.expect(b':')?;
    let second = c.digits(2)?;
    // The fraction: kept as its digit string, converted exactly below.
    let mut frac: &[u8] = &[];
    if matches!(c.peek(), Some(b'.' | b',')) {
        c.i += 1;
        let start = c.i;
        while c.peek().is_some_and(|d| d.is_ascii_digit()) {
            c.i += 1;
        }
        frac = &c.b[start..c.i];
        if frac.is_empty() {
            return Err(TimestampError::Syntax);
        }
        if frac.len() > MAX_FRACTION_DIGITS {
            return Err(TimestampError::TooPrecise);
        }
    }
    let offset_s: i64 = match c.peek() {
        None => return Err(TimestampError::NoTimeZone),
        Some(b'Z' | b'z') => {
            c.i += 1;
            0
        }
        Some(sign @ (b'+' | b'-')) => {
            c.i += 1;
            let oh = c.digits(2)?;
            let om = match c.peek() {
                None => 0,
                Some(b':') => {
                    c.i += 1;
                    c.digits(2)?
                }
                Some(_) => c.digits(2)?,
            };
            if oh > 23 || om > 59 {
                return Err(TimestampError::OutOfRange);
            }
            let o = i64::from(oh * 3600 + om * 60);
            if sign == b'+' { o } else { -o }
        }
        Some(_) => return Err(TimestampError::Syntax),
    };
    if c.i != c.b.len() {
        return Err(TimestampError::Syntax);
    }
    if !(1..=12).contains(&month)
        || day < 1
        || day > days_in_month(year, month)
        || hour > 23
        || minute > 59
        || second > 60
    {
        return Err(TimestampError::OutOfRange);
    }
    let whole = days_from_civil(year, month, day) * 86_400 + i64::from(hour * 3600 + minute * 60 + second) - offset_s;
    Ok(decimal_to_f64(whole, frac))
}

/// The `f64` nearest to `whole + 0.frac` (`frac` ASCII digits, at most
/// [`MAX_FRACTION_DIGITS`]), rounded once.
fn decimal_to_f64(whole: i64, frac: &[u8]) -> f64 {
    if frac.is_empty() {
        // |whole| < 2^53 for every 4-digit year, so the conversion is exact.
        #[allow(clippy::cast_precision_loss)]
        return whole as f64 + 0.0;
    }
    // value · 10^n = whole · 10^n + digits, exactly, in i128 (|whole| < 4·10^11 and
    // n ≤ 24 keep it below 10^36 < 2^127).
    let n = frac.len();
    let scale = 10i128.pow(u32::try_from(n).unwrap_or(0));
    let digits = frac.iter().fold(0i128, |a, &d| a * 10 + i128::from(d - b'0'));
    let scaled = i128::from(whole) * scale + digits;
    let mag = scaled.unsigned_abs();
    let sign = if scaled < 0 { "-" } else { "" };
    let s = format!("{sign}{}.{:0n$}", mag / scale.unsigned_abs(), mag % scale.unsigned_abs());
    // A decimal literal built from digits always parses; the fallback is unreachable.
    s.parse::<f64>().map_or(f64::NAN, |v| v + 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(v: Result<f64, TimestampError>) -> u64 {
        v.unwrap().to_bits()
    }

    #[test]
    fn days_from_civil_matches_known_dates() {
        // Reference values counted independently (Python's datetime.date.toordinal()
        // minus date(1970, 1, 1).toordinal()).
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(1969, 12, 31), -1);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(days_from_civil(2023, 3, 28), 19_444);
        assert_eq!(days_from_civil(1600, 2, 29), -135_081);
        assert_eq!(days_from_civil(9999, 12, 31), 2_932_896);
        assert_eq!(days_from_civil(1, 1, 1), -719_162);
        // Year 0 (1 BC) is a leap year of the proleptic calendar: 366 days earlier.
        assert_eq!(days_from_civil(0, 1, 1), -719_162 - 366);
    }

    #[test]
    fn consecutive_calendar_days_are_one_day_apart() {
        // Walk the calendar by the month-length table alone, an independent count.
        let mut expected = days_from_civil(1599, 1, 1);
        for y in 1599..=2401 {
            for m in 1..=12 {
                for d in 1..=days_in_month(y, m) {
                    assert_eq!(days_from_civil(y, m, d), expected, "{y}-{m}-{d}");
                    expected += 1;
                }
            }
        }
    }

    #[test]
    fn leap_years_follow_the_gregorian_rule() {
        assert!(is_leap_year(2000));
        assert!(is_leap_year(2024));
        assert!(!is_leap_year(1900));
        assert!(!is_leap_year(2023));
        assert_eq!(days_in_month(2024, 2), 29);
        assert_eq!(days_in_month(2100, 2), 28);
    }

    #[test]
    fn iso_and_decimal_spellings_of_an_instant_give_the_same_bits() {
        // 2023-03-28T10:40:00Z = 19444 days · 86400 s + 38400 s = 1680000000 s.
        let pairs = [
            ("2023-03-28T10:40:00Z", "1680000000"),
            ("2023-03-28T10:40:00.1Z", "1680000000.1"),
            ("2023-03-28T18:40:00.125+08:00", "1680000000.125"),
            ("2023-03-28T05:40:00.333-0500", "1680000000.333"),
            ("2023-03-28t10:40:00.000000001z", "1680000000.000000001"),
            ("2023-03-28 12:40:00,5+02", "1680000000.5"),
            ("1969-12-31T23:59:59.75Z", "-0.25"),
            ("1969-12-31T23:59:58.999Z", "-1.001"),
            ("1970-01-01T00:00:00Z", "0"),
        ];
        for (iso, dec) in pairs {
            assert_eq!(bits(parse_timestamp(iso)), bits(parse_timestamp(dec)), "{iso} vs {dec}");
        }
    }

    #[test]
    fn the_former_two_parsers_disagreements_have_one_answer() {
        // The simulator's old reader accepted 31 February and rejected `+0800` and `+08`;
        // data-match's rejected the first and accepted the others. One rule now.
        assert_eq!(parse_timestamp("2023-02-31T00:00:00Z"), Err(TimestampError::OutOfRange));
        assert_eq!(parse_timestamp("2023-04-31T00:00:00+08:00"), Err(TimestampError::OutOfRange));
        let want = bits(parse_timestamp("1680000000.125"));
        for s in ["2023-03-28T18:40:00.125+0800", "2023-03-28T18:40:00.125+08", "2023-03-28T18:40:00.125+08:00"] {
            assert_eq!(bits(parse_timestamp(s)), want, "{s}");
        }
        // Rounded once: the old reader added the fraction to the whole seconds as
        // two f64s, which can miss the nearest double of the decimal value.
        assert_eq!(bits(parse_timestamp("2023-03-28T10:40:00.3Z")), bits(parse_timestamp("1680000000.3")));
    }

    #[test]
    fn a_leap_second_is_the_next_minute() {
        assert_eq!(bits(parse_timestamp("2016-12-31T23:59:60Z")), bits(parse_timestamp("2017-01-01T00:00:00Z")));
    }

    #[test]
    fn rejects_bad_timestamps_with_the_right_reason() {
        use TimestampError as E;
        let cases = [
            ("", E::Empty),
            ("   ", E::Empty),
            ("inf", E::Syntax),
            ("NaN", E::Syntax),
            ("-infinity", E::Syntax),
            ("1e999", E::NonFinite),
            ("12:30", E::Syntax),
            ("12.3.4", E::Syntax),
            ("2023-03-28T10:40:00", E::NoTimeZone),
            ("2023-03-28", E::NoTimeZone),
            ("2023-02-29T00:00:00Z", E::OutOfRange),
            ("2024-13-01T00:00:00Z", E::OutOfRange),
            ("2024-01-01T24:00:00Z", E::OutOfRange),
            ("2024-01-01T00:60:00Z", E::OutOfRange),
            ("2024-01-01T00:00:00+24:00", E::OutOfRange),
            ("2024-01-01T00:00:00.Z", E::Syntax),
            ("2024-01-01T00:00:00Zjunk", E::Syntax),
            ("2024-1-01T00:00:00Z", E::Syntax),
            ("2024-01-01T00:00:00.1234567890123456789012345Z", E::TooPrecise),
        ];
        for (s, want) in cases {
            assert_eq!(parse_timestamp(s), Err(want), "{s:?}");
        }
    }

    #[test]
    fn accepts_seconds_with_whitespace_signs_and_exponents() {
        assert_eq!(parse_timestamp(" 12.300 "), Ok(12.3));
        assert_eq!(parse_timestamp("+5"), Ok(5.0));
        assert_eq!(parse_timestamp("1.5e3"), Ok(1500.0));
        assert_eq!(bits(parse_timestamp("-0")), 0.0f64.to_bits(), "-0 is normalised to +0");
    }
}
