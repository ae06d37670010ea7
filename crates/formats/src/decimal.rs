//! How numbers are rounded and written, for every format of `docs/formats.md`.
//!
//! Two rules, one owner:
//!
//! - **Rounding to the written precision** ([`round_ms`], [`round_cdb`], [`round_mm`]):
//!   the simulator rounds times to 1 ms, positions to 1 mm and RSSI to 0.01 dB *before*
//!   anything uses them, half away from zero, with −0 turned into +0. A value so
//!   rounded and written with `{:.3}` / `{:.2}` reads back to the same bits (a property
//!   test checks it), so files and in-memory values agree exactly.
//! - **Exact writing** ([`push_decimal`], [`format_time`]): `snapshots.csv` holds merged
//!   means that need more digits than their inputs; they are written with the usual
//!   decimals when that reads back to the same bits, otherwise with the shortest decimal
//!   that does.
//!
//! Parsing is the other half: [`crate::fields::parse_number`] and the one timestamp
//! parser, [`crate::time::parse_timestamp`].

use cv2x_rss_model::VehicleId;

/// Rounds to `1/scale` and turns −0 into +0 (so files never say `-0.000`).
pub fn round_to(x: f64, scale: f64) -> f64 {
    let r = round_half_away(x * scale) / scale;
    if r == 0.0 { 0.0 } else { r }
}

/// Exactly `f64::round` (half away from zero), without its libm call: on the x86-64
/// baseline (no SSE4.1) `round` is a function call that cost a third of a simulation run.
/// For |v| < 2⁵² the truncation `v as i64` and the fraction `v − t` are exact; larger
/// values are already integers.
fn round_half_away(v: f64) -> f64 {
    if v.is_nan() || v.abs() >= 4_503_599_627_370_496.0 {
        return v;
    }
    let t = v as i64 as f64;
    let f = v - t;
    if f >= 0.5 {
        t + 1.0
    } else if f <= -0.5 {
        t - 1.0
    } else {
        // Keeps the sign of a zero result (round(−0.3) = −0.0), as `f64::round` does.
        t.copysign(v)
    }
}

/// Milliseconds, to rounding precision: 3 decimals.
pub fn round_ms(t: f64) -> f64 {
    round_to(t, 1000.0)
}

/// Hundredths of a dB: 2 decimals.
pub fn round_cdb(p: f64) -> f64 {
    round_to(p, 100.0)
}

/// Millimetres (positions): 3 decimals.
pub fn round_mm(x: f64) -> f64 {
    round_to(x, 1000.0)
}

/// A time written with 3 decimals if that reads back exactly, else the shortest
/// round-trip decimal.
pub fn format_time(t: f64) -> String {
    let mut b = Vec::new();
    push_decimal(&mut b, t, 3);
    String::from_utf8(b).unwrap_or_default()
}

/// Appends `v` with `decimals` decimals if that reads back to the same bits, else with
/// `decimals + 1` (a mean of two 2-decimal RSSI values needs 3), else its shortest
/// round-trip decimal.
///
/// The fast path writes the integer k = round(v·10^d) with d implied decimals. That
/// string parses to the `f64` nearest to k/10^d, which is `k as f64 / 10^d` (both
/// correctly rounded); so checking that this equals `v` proves the round trip.
pub fn push_decimal(out: &mut Vec<u8>, v: f64, decimals: u32) {
    if !push_exact(out, v, decimals) && !push_exact(out, v, decimals + 1) {
        // Rare: write the shortest decimal that reads back exactly.
        out.extend_from_slice(format!("{v}").as_bytes());
    }
}

/// Appends `v` with exactly `decimals` decimals if that reads back to the same bits;
/// returns whether it did.
fn push_exact(out: &mut Vec<u8>, v: f64, decimals: u32) -> bool {
    let scale = 10f64.powi(i32::try_from(decimals).unwrap_or(0));
    let k = (v * scale).round();
    if k.abs() < 9.0e15 && (k / scale).to_bits() == v.to_bits() && !(k == 0.0 && v.is_sign_negative()) {
        // |k| < 2^53: the conversion to an integer is exact.
        #[allow(clippy::cast_possible_truncation)]
        let k = k as i64;
        if k < 0 {
            out.push(b'-');
        }
        let m = k.unsigned_abs();
        let p = 10u64.pow(decimals);
        push_uint(out, m / p);
        out.push(b'.');
        let frac = m % p;
        let mut digits = [b'0'; 20];
        let mut f = frac;
        for d in (0..decimals as usize).rev() {
            digits[d] = b'0' + (f % 10) as u8;
            f /= 10;
        }
        out.extend_from_slice(&digits[..decimals as usize]);
        true
    } else {
        false
    }
}

/// Appends an unsigned integer in decimal.
pub fn push_uint(out: &mut Vec<u8>, mut v: u64) {
    let mut digits = [0u8; 20];
    let mut i = digits.len();
    loop {
        i -= 1;
        digits[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend_from_slice(&digits[i..]);
}

/// Appends a vehicle id in its canonical form (as [`VehicleId`]'s `Display`): a MAC as
/// upper-case hex octets separated by `:`, a token as read.
pub fn push_vehicle(out: &mut Vec<u8>, vehicle: &VehicleId) {
    match vehicle.mac() {
        Some(mac) => push_mac(out, &mac.0),
        None => out.extend_from_slice(vehicle.to_string().as_bytes()),
    }
}

/// Appends a MAC as `00:16:EA:AE:3C:30`, the [`Display`](std::fmt::Display) form.
pub fn push_mac(out: &mut Vec<u8>, mac: &[u8; 6]) {
    const HEX: &[u8; 16] = b"0123456789ABCDEF";
    for (i, b) in mac.iter().enumerate() {
        if i > 0 {
            out.push(b':');
        }
        out.push(HEX[usize::from(b >> 4)]);
        out.push(HEX[usize::from(b & 15)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn times_keep_three_decimals_unless_that_loses_bits() {
        assert_eq!(format_time(12.3), "12.300");
        assert_eq!(format_time(1_680_000_000.125), "1680000000.125");
        assert_eq!(format_time(0.0), "0.000");
        assert_eq!(format_time(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(format_time(0.0005), "0.0005", "one more decimal before the shortest form");
        assert_eq!(format_time(-1.5), "-1.500");
        assert_eq!(format_time(-0.0), "-0");
        assert_eq!(format_time(1e300), format!("{}", 1e300));
    }

    #[test]
    fn decimals_read_back_to_the_same_bits() {
        // Values from a fixed pseudo-random sequence, plus awkward ones: every written
        // form must parse back to the same f64.
        let mut x: u64 = 99;
        let mut vals = vec![0.0, -60.015, 0.1 + 0.2, -1e-9, 123_456_789.123, 5e15, -0.005, 1_680_000_000.125];
        for _ in 0..2000 {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            vals.push((x >> 11) as f64 / (1u64 << 53) as f64 * 2000.0 - 1000.0);
            vals.push(((x >> 20) % 200_000) as f64 / 1000.0 - 100.0);
        }
        for v in vals {
            for d in [2, 3] {
                let mut b = Vec::new();
                push_decimal(&mut b, v, d);
                let s = String::from_utf8(b).unwrap();
                assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{v} written as {s}");
            }
        }
    }

    #[test]
    fn macs_and_integers_are_written_like_display() {
        let mut b = Vec::new();
        push_mac(&mut b, &[0x00, 0x16, 0xEA, 0xAE, 0x3C, 0x30]);
        push_uint(&mut b, 0);
        push_uint(&mut b, u64::from(u32::MAX));
        assert_eq!(String::from_utf8(b).unwrap(), "00:16:EA:AE:3C:3004294967295");
    }

    #[test]
    fn fast_rounding_equals_std_round_at_the_edges() {
        for v in [0.5, -0.5, 1.5, -2.5, 0.49999999999999994, -0.49999999999999994, 4503599627370495.5, 1e300, -0.0] {
            assert_eq!(round_half_away(v).to_bits(), v.round().to_bits(), "{v}");
        }
        assert!(round_half_away(f64::NAN).is_nan());
        assert_eq!(round_to(-0.0004, 1000.0).to_bits(), 0.0f64.to_bits(), "no negative zero");
    }

    proptest! {
        #[test]
        fn fast_rounding_equals_std_round(v in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL) {
            prop_assert_eq!(round_half_away(v).to_bits(), v.round().to_bits());
        }

        #[test]
        fn rounded_values_survive_formatting(x in -200.0f64..200.0) {
            let r = round_cdb(x);
            prop_assert_eq!(format!("{r:.2}").parse::<f64>().unwrap().to_bits(), r.to_bits());
            let t = round_ms(x * 1e4);
            prop_assert_eq!(format!("{t:.3}").parse::<f64>().unwrap().to_bits(), t.to_bits());
        }
    }
}
