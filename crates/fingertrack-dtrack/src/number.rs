//! Decimal number tokens: strict parsing and fixed-point writing.
//!
//! The DTrack ASCII stream carries plain decimal numbers with a `.` as the decimal point and no
//! locale. Readers here are strict (no `nan`, no `inf`, no hex, no stray characters); writers
//! never produce an exponent, a leading zero or `-0`.

use std::io::Write as _;

/// Why a token was not accepted as a number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NumberError {
    /// The token is not a decimal number (empty, a stray character, hex, a lone sign, ...).
    Syntax,
    /// The token spells a non-finite value (`nan`, `inf`, `infinity`) or overflows `f64` (`1e999`).
    NonFinite,
}

impl std::fmt::Display for NumberError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NumberError::Syntax => "not a decimal number",
            NumberError::NonFinite => "not a finite number",
        })
    }
}

impl std::error::Error for NumberError {}

/// Exact powers of ten as `f64` (all of them are exactly representable up to 1e22).
const POW10_F64: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Powers of ten as `u64`, for the fixed-point writer (index = number of decimals).
const POW10_U64: [u64; 10] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
];

/// Largest number of digits kept in the `u64` mantissa (10^19 - 1 < 2^64).
const MAX_SIG_DIGITS: u32 = 19;

/// Parse a decimal number token (ASCII): optional sign, digits, optional `.`, digits, optional
/// exponent `e`/`E`, optional sign, digits. At least one digit is needed before or after the point
/// (`5.` and `.5` are accepted, like `str::parse`).
///
/// Rejects the empty token, `nan`, `inf`, `infinity`, hex, any other character, and any result
/// that is not finite (`1e999`). The result is the correctly rounded `f64`, bit for bit what
/// `str::parse::<f64>` gives (including `-0.0` for `-0`).
///
/// Fast path: up to 19 significant digits are accumulated in a `u64` and scaled by an exact power
/// of ten (Clinger's fast path, exact when the mantissa is at most 2^53 and the decimal exponent
/// is within ±22); every other token falls back to `str::parse::<f64>`.
///
/// ```
/// use fingertrack_dtrack::parse_f64;
/// assert_eq!(parse_f64(b"-12.5"), Some(-12.5));
/// assert_eq!(parse_f64(b"1e3"), Some(1000.0));
/// assert_eq!(parse_f64(b"nan"), None);
/// assert_eq!(parse_f64(b"1e999"), None);
/// assert_eq!(parse_f64(b"0x10"), None);
/// ```
pub fn parse_f64(token: &[u8]) -> Option<f64> {
    parse_f64_checked(token).ok()
}

/// [`parse_f64`] that tells why a token was rejected: [`NumberError::NonFinite`] for `nan`,
/// `inf`, `infinity` (any case, with or without a sign) and for overflow, [`NumberError::Syntax`]
/// for everything else.
pub fn parse_f64_checked(token: &[u8]) -> Result<f64, NumberError> {
    let n = token.len();
    let (negative, sign_len) = match token.first() {
        None => return Err(NumberError::Syntax),
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        Some(_) => (false, 0),
    };
    let mut i = sign_len;

    let mut mantissa: u64 = 0;
    let mut significant: u32 = 0;
    // A non-zero digit was dropped because the mantissa was full.
    let mut truncated = false;
    // Decimal exponent of the mantissa's last digit (before the explicit exponent).
    let mut exp10: i64 = 0;
    let mut any_digit = false;

    while let Some(&b) = token.get(i) {
        if !b.is_ascii_digit() {
            break;
        }
        let d = u64::from(b - b'0');
        any_digit = true;
        if significant < MAX_SIG_DIGITS {
            if mantissa != 0 || d != 0 {
                mantissa = mantissa * 10 + d;
                significant += 1;
            }
        } else {
            exp10 += 1;
            truncated |= d != 0;
        }
        i += 1;
    }
    if token.get(i) == Some(&b'.') {
        i += 1;
        while let Some(&b) = token.get(i) {
            if !b.is_ascii_digit() {
                break;
            }
            let d = u64::from(b - b'0');
            any_digit = true;
            if significant < MAX_SIG_DIGITS {
                if mantissa != 0 || d != 0 {
                    mantissa = mantissa * 10 + d;
                    significant += 1;
                }
                exp10 -= 1;
            } else {
                truncated |= d != 0;
            }
            i += 1;
        }
    }
    if !any_digit {
        let rest = &token[sign_len..];
        let word = rest.eq_ignore_ascii_case(b"nan")
            || rest.eq_ignore_ascii_case(b"inf")
            || rest.eq_ignore_ascii_case(b"infinity");
        return Err(if word {
            NumberError::NonFinite
        } else {
            NumberError::Syntax
        });
    }
    if matches!(token.get(i), Some(b'e' | b'E')) {
        i += 1;
        let exp_negative = match token.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let mut e: i64 = 0;
        let mut exp_digits = false;
        while let Some(&b) = token.get(i) {
            if !b.is_ascii_digit() {
                break;
            }
            exp_digits = true;
            // Saturate: anything this large is 0 or infinite anyway (decided by the fallback).
            if e < 1_000_000_000 {
                e = e * 10 + i64::from(b - b'0');
            }
            i += 1;
        }
        if !exp_digits {
            return Err(NumberError::Syntax);
        }
        exp10 = exp10.saturating_add(if exp_negative { -e } else { e });
    }
    if i != n {
        return Err(NumberError::Syntax);
    }

    if mantissa == 0 && !truncated {
        return Ok(if negative { -0.0 } else { 0.0 });
    }
    if !truncated && mantissa <= (1u64 << 53) && (-22..=22).contains(&exp10) {
        let m = mantissa as f64;
        let v = if exp10 >= 0 {
            m * POW10_F64[exp10 as usize]
        } else {
            m / POW10_F64[(-exp10) as usize]
        };
        return Ok(if negative { -v } else { v });
    }
    slow_parse(token)
}

/// Fallback: the standard library's correctly rounded parser, on a token already validated as
/// plain ASCII decimal syntax.
fn slow_parse(token: &[u8]) -> Result<f64, NumberError> {
    let s = std::str::from_utf8(token).map_err(|_| NumberError::Syntax)?;
    let v: f64 = s.parse().map_err(|_| NumberError::Syntax)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(NumberError::NonFinite)
    }
}

/// Parse an unsigned decimal integer: ASCII digits only (no sign, no point), at least one, no
/// overflow. Leading zeros are accepted when reading.
///
/// ```
/// use fingertrack_dtrack::parse_u64;
/// assert_eq!(parse_u64(b"18446744073709551615"), Some(u64::MAX));
/// assert_eq!(parse_u64(b"18446744073709551616"), None);
/// assert_eq!(parse_u64(b"-1"), None);
/// assert_eq!(parse_u64(b""), None);
/// ```
pub fn parse_u64(token: &[u8]) -> Option<u64> {
    if token.is_empty() {
        return None;
    }
    let mut v: u64 = 0;
    for &b in token {
        if !b.is_ascii_digit() {
            return None;
        }
        v = v.checked_mul(10)?.checked_add(u64::from(b - b'0'))?;
    }
    Some(v)
}

/// Parse a signed decimal integer: optional `-` or `+`, then ASCII digits, no overflow.
///
/// ```
/// use fingertrack_dtrack::parse_i64;
/// assert_eq!(parse_i64(b"-9223372036854775808"), Some(i64::MIN));
/// assert_eq!(parse_i64(b"+7"), Some(7));
/// assert_eq!(parse_i64(b"9223372036854775808"), None);
/// ```
pub fn parse_i64(token: &[u8]) -> Option<i64> {
    let (negative, digits) = match token.first()? {
        b'-' => (true, &token[1..]),
        b'+' => (false, &token[1..]),
        _ => (false, token),
    };
    let magnitude = parse_u64(digits)?;
    if negative {
        if magnitude == 1u64 << 63 {
            Some(i64::MIN)
        } else {
            i64::try_from(magnitude).ok().map(|m| -m)
        }
    } else {
        i64::try_from(magnitude).ok()
    }
}

/// Append `v` in decimal, no leading zeros (`0` for zero).
pub fn write_u64(out: &mut Vec<u8>, v: u64) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    let mut x = v;
    loop {
        i -= 1;
        buf[i] = b'0' + (x % 10) as u8;
        x /= 10;
        if x == 0 {
            break;
        }
    }
    out.extend_from_slice(&buf[i..]);
}

/// Append `v` in decimal, `-` for negative values.
pub fn write_i64(out: &mut Vec<u8>, v: i64) {
    if v < 0 {
        out.push(b'-');
    }
    write_u64(out, v.unsigned_abs());
}

/// Append `v` in decimal: [`write_u64`] for what fits 64 bits, else the digits above the lowest
/// 19 first, then those 19 zero-padded.
fn write_u128(out: &mut Vec<u8>, v: u128) {
    const TEN_POW_19: u128 = 10_000_000_000_000_000_000;
    match u64::try_from(v) {
        Ok(small) => write_u64(out, small),
        Err(_) => {
            write_u128(out, v / TEN_POW_19);
            write_padded(out, (v % TEN_POW_19) as u64, 19);
        }
    }
}

/// Append exactly `digits` decimal digits of `v` (zero-padded on the left); `v < 10^digits`.
fn write_padded(out: &mut Vec<u8>, v: u64, digits: usize) {
    let mut buf = [b'0'; 19];
    let digits = digits.min(buf.len());
    let mut x = v;
    for slot in buf[..digits].iter_mut().rev() {
        *slot = b'0' + (x % 10) as u8;
        x /= 10;
    }
    out.extend_from_slice(&buf[..digits]);
}

/// Append `v` in fixed-point notation with exactly `decimals` digits after the point (no point
/// when `decimals` is 0). `decimals` above 9 is treated as 9.
///
/// - Never an exponent, no leading zeros beyond a single `0` before the point.
/// - Never `-0`: a value that rounds to zero is written unsigned (`-0.0004` with 3 decimals is
///   `0.000`).
/// - Rounding is done with integer arithmetic on the **exact** binary value of `v` (its
///   mantissa times a power of two, times 10^decimals, in `u128`): the result is the correctly
///   rounded decimal, as `format!("{:.N}", v)` gives, except on exact ties (such as `0.125` with
///   2 decimals, or `2.5` with none), which are rounded half away from zero (`0.13`, `3`) where
///   `format!` rounds half to even.
/// - Magnitudes of 2^92 and above (integers, far outside any tracking volume) take a slower path
///   through the standard formatter, still fixed-point and exact.
/// - Non-finite input (`NaN`, `±inf`) writes `0` followed by the decimals (`0.000`). Callers
///   must validate their values; this only keeps the output well-formed.
///
/// ```
/// use fingertrack_dtrack::write_fixed;
/// let mut out = Vec::new();
/// write_fixed(&mut out, -1.23456, 3);
/// out.push(b' ');
/// write_fixed(&mut out, -0.0001, 3);
/// out.push(b' ');
/// write_fixed(&mut out, 1e-9, 6);
/// out.push(b' ');
/// write_fixed(&mut out, 123456789.0, 0);
/// assert_eq!(out, b"-1.235 0.000 0.000000 123456789");
/// ```
pub fn write_fixed(out: &mut Vec<u8>, v: f64, decimals: u32) {
    let d = decimals.min(9) as usize;
    if !v.is_finite() {
        out.push(b'0');
        write_fraction_zeros(out, d);
        return;
    }
    let bits = v.to_bits();
    let negative = bits >> 63 != 0;
    let exp_bits = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1u64 << 52) - 1);
    // v = mantissa * 2^exp exactly.
    let (mantissa, exp) = if exp_bits == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), exp_bits - 1075)
    };
    let p = POW10_U64[d];
    let scaled: u128 = if mantissa == 0 {
        0
    } else if exp >= 0 {
        if exp > 40 {
            // |v| >= 2^92: an integer too large for u128 arithmetic after scaling.
            if negative {
                out.push(b'-');
            }
            let _ = write!(out, "{:.0}", v.abs());
            write_fraction_zeros(out, d);
            return;
        }
        // < 2^93 * 10^9 < 2^123
        (u128::from(mantissa) << exp) * u128::from(p)
    } else {
        let shift = (-exp) as u32; // 1..=1074
        let x = u128::from(mantissa) * u128::from(p); // < 2^53 * 10^9 < 2^83
        if shift >= 100 {
            // x < 2^83 <= 2^(shift-1): below one half, rounds to zero.
            0
        } else {
            let integer = x >> shift;
            let remainder = x & ((1u128 << shift) - 1);
            let half = 1u128 << (shift - 1);
            integer + u128::from(remainder >= half)
        }
    };
    // Fast path (every coordinate and angle): the scaled value fits in 64 bits, so hardware
    // division, and the whole number is assembled on the stack and appended at once.
    if let Ok(scaled) = u64::try_from(scaled) {
        // Laid out left-aligned in a fixed 32-byte block that is appended whole (a fixed-size
        // copy, no call) and then cut to the number's length.
        let (integer, mut fraction) = (scaled / p, scaled % p);
        let int_digits = decimal_digits(integer);
        let sign = usize::from(scaled != 0 && negative);
        let len = sign + int_digits + if d > 0 { 1 + d } else { 0 };
        let mut buf = [0u8; 32];
        buf[0] = b'-';
        let mut x = integer;
        for k in (sign..sign + int_digits).rev() {
            buf[k] = b'0' + (x % 10) as u8;
            x /= 10;
        }
        if d > 0 {
            let dot = sign + int_digits;
            buf[dot] = b'.';
            for k in (dot + 1..=dot + d).rev() {
                buf[k] = b'0' + (fraction % 10) as u8;
                fraction /= 10;
            }
        }
        let start = out.len();
        out.extend_from_slice(&buf);
        out.truncate(start + len);
        return;
    }
    if scaled != 0 && negative {
        out.push(b'-');
    }
    let p128 = u128::from(p);
    write_u128(out, scaled / p128);
    if d > 0 {
        out.push(b'.');
        write_padded(out, (scaled % p128) as u64, d);
    }
}

/// Number of decimal digits of `x` (1 for 0).
#[inline]
fn decimal_digits(x: u64) -> usize {
    let mut n = 1;
    let mut t = 10u64;
    while n < 20 && x >= t {
        n += 1;
        t = t.wrapping_mul(10);
    }
    n
}

fn write_fraction_zeros(out: &mut Vec<u8>, d: usize) {
    if d > 0 {
        out.push(b'.');
        out.extend(std::iter::repeat_n(b'0', d));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed(v: f64, d: u32) -> String {
        let mut out = Vec::new();
        write_fixed(&mut out, v, d);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn fixed_basics() {
        assert_eq!(fixed(0.0, 3), "0.000");
        assert_eq!(fixed(-0.0, 3), "0.000");
        assert_eq!(fixed(1.0005, 3), format!("{:.3}", 1.0005));
        assert_eq!(fixed(0.5, 0), "1");
        assert_eq!(fixed(-0.5, 0), "-1");
        assert_eq!(fixed(2.5, 0), "3");
        assert_eq!(fixed(0.125, 2), "0.13");
        assert_eq!(fixed(f64::NAN, 2), "0.00");
        assert_eq!(fixed(f64::INFINITY, 0), "0");
        assert_eq!(fixed(5e-324, 9), "0.000000000");
        assert_eq!(fixed(1e300, 1), format!("{:.1}", 1e300));
        assert_eq!(fixed(-1e300, 0), format!("{:.0}", -1e300));
        assert_eq!(fixed(f64::MAX, 3), format!("{:.3}", f64::MAX));
        assert_eq!(fixed(1.5, 12), "1.500000000");
    }

    /// Scaled values above 64 bits (the `u128` path: integer part and fraction) give what the
    /// standard formatter gives, digit for digit; exact integers below 2^92 have no ties.
    #[test]
    fn fixed_beyond_64_bits_matches_the_standard_formatter() {
        for v in [1.8446744073709552e19, 2.0e19, 1.0e20, -3.7e21, 1.0e25, 4.9e27, 2f64.powi(91), -(2f64.powi(91) + 2f64.powi(40))] {
            for d in [0usize, 3, 9] {
                assert_eq!(fixed(v, d as u32), format!("{v:.d$}"), "{v} {d}");
            }
        }
        // 10^15 with 9 decimals: 10^24 scaled, past 64 bits; the fraction is zero-padded.
        assert_eq!(fixed(1e15 + 0.25, 9), "1000000000000000.250000000");
    }
}
