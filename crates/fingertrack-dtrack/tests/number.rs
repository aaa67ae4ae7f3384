//! Number tokens: `parse_f64` against the standard library, `write_fixed` against `format!`.

use fingertrack_dtrack::{
    NumberError, parse_f64, parse_f64_checked, parse_i64, parse_u64, write_fixed, write_i64,
    write_u64,
};
use proptest::prelude::*;

fn fixed(v: f64, d: u32) -> String {
    let mut out = Vec::new();
    write_fixed(&mut out, v, d);
    String::from_utf8(out).expect("ASCII")
}

fn std_parse(s: &str) -> Option<f64> {
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn same_bits(a: Option<f64>, b: Option<f64>) -> bool {
    a.map(f64::to_bits) == b.map(f64::to_bits)
}

/// `v` with `d` decimals is an exact tie (its exact decimal expansion is `…5000…` at position
/// d+1), where `format!` rounds half to even and `write_fixed` half away from zero.
/// Decided from the exact expansion that `format!` prints with 1100 decimals (an f64 has at
/// most 1074 fractional digits).
fn is_exact_tie(v: f64, d: usize) -> bool {
    let exact = format!("{:.1100}", v.abs());
    let frac = &exact[exact.find('.').expect("point") + 1..];
    frac.as_bytes()[d] == b'5' && frac.as_bytes()[d + 1..].iter().all(|&c| c == b'0')
}

/// What `write_fixed` must print: `format!` without the `-` of a value that rounds to zero.
fn expected_fixed(v: f64, d: usize) -> String {
    let s = format!("{v:.d$}");
    if s.starts_with('-') && s[1..].bytes().all(|c| c == b'0' || c == b'.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Fixed-point shape: `-?(0|[1-9][0-9]*)(\.[0-9]{d})?`, no `-` on a zero value.
fn assert_fixed_shape(s: &str, d: usize) {
    let (negative, body) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s),
    };
    let (int, frac) = match body.split_once('.') {
        Some((i, f)) => (i, Some(f)),
        None => (body, None),
    };
    assert!(
        !int.is_empty() && int.bytes().all(|c| c.is_ascii_digit()),
        "{s}"
    );
    assert!(int == "0" || !int.starts_with('0'), "leading zero in {s}");
    match frac {
        Some(f) => assert!(f.len() == d && f.bytes().all(|c| c.is_ascii_digit()), "{s}"),
        None => assert_eq!(d, 0, "{s}"),
    }
    if negative {
        assert!(
            body.bytes().any(|c| (b'1'..=b'9').contains(&c)),
            "negative zero in {s}"
        );
    }
}

#[test]
fn parse_f64_reads_exact_values() {
    assert_eq!(parse_f64(b"0"), Some(0.0));
    assert_eq!(parse_f64(b"-12.5"), Some(-12.5));
    assert_eq!(parse_f64(b"+3.25"), Some(3.25));
    assert_eq!(parse_f64(b"1e3"), Some(1000.0));
    assert_eq!(parse_f64(b"1E-3"), Some(0.001));
    assert_eq!(parse_f64(b"2.5e+2"), Some(250.0));
    assert_eq!(parse_f64(b"5."), Some(5.0));
    assert_eq!(parse_f64(b".5"), Some(0.5));
    assert_eq!(parse_f64(b"-0.940508"), Some(-0.940508));
    assert_eq!(parse_f64(b"0000123.4500"), Some(123.45));
    assert_eq!(parse_f64(b"0e99999999999999999999"), Some(0.0));
    assert_eq!(parse_f64(b"1e-99999999999999999999"), Some(0.0));
    assert!(parse_f64(b"-0.000").unwrap().is_sign_negative());
    // Beyond the fast path: more than 19 digits, mantissa above 2^53, exponent beyond 22.
    for s in [
        "9007199254740993",
        "9007199254740992.5",
        "123456789012345678901234567890",
        "0.1000000000000000055511151231257827",
        "1e23",
        "1.7976931348623157e308",
        "4.9e-324",
        "2.2250738585072011e-308",
        "0.00000000000000000000000000001",
    ] {
        assert!(
            same_bits(parse_f64(s.as_bytes()), std_parse(s)),
            "{s}: {:?} vs {:?}",
            parse_f64(s.as_bytes()),
            std_parse(s)
        );
    }
}

#[test]
fn parse_f64_rejects_non_numbers() {
    for s in [
        "", "+", "-", ".", "-.", "e5", "1e", "1e+", "1e-", "1.5.2", "1,5", "0x10", "0X1F", "1 ",
        " 1", "--1", "+-1", "1-", "12a", "١", "1_000", "1e5.0", "½", "0b1",
    ] {
        assert_eq!(
            parse_f64_checked(s.as_bytes()),
            Err(NumberError::Syntax),
            "{s:?}"
        );
    }
    for s in [
        "nan",
        "NaN",
        "-nan",
        "+NAN",
        "inf",
        "-inf",
        "+Inf",
        "infinity",
        "-Infinity",
        "1e999",
        "-1e999",
        "1e309",
        "179769313486231580793728971405303415079934132710037826936173778980444968292764750946649017977587207096330286416692887910946555547851940402630657488671505820681908902000708383676273854845817711531764475730270069855571366959622842914819860834936475292719074168444365510704342711559699508093042880177904174497792",
    ] {
        assert_eq!(
            parse_f64_checked(s.as_bytes()),
            Err(NumberError::NonFinite),
            "{s:?}"
        );
    }
    assert_eq!(parse_f64(b"\xff1"), None);
}

#[test]
fn parse_integers() {
    assert_eq!(parse_u64(b"0"), Some(0));
    assert_eq!(parse_u64(b"007"), Some(7));
    assert_eq!(parse_u64(b"18446744073709551615"), Some(u64::MAX));
    for s in [
        "",
        "-1",
        "+1",
        "1.0",
        "18446744073709551616",
        "99999999999999999999",
        "1e3",
        " 1",
    ] {
        assert_eq!(parse_u64(s.as_bytes()), None, "{s:?}");
    }
    assert_eq!(parse_i64(b"-9223372036854775808"), Some(i64::MIN));
    assert_eq!(parse_i64(b"9223372036854775807"), Some(i64::MAX));
    assert_eq!(parse_i64(b"-0"), Some(0));
    for s in [
        "",
        "-",
        "+",
        "9223372036854775808",
        "-9223372036854775809",
        "1.5",
        "--1",
    ] {
        assert_eq!(parse_i64(s.as_bytes()), None, "{s:?}");
    }
}

#[test]
fn write_integers() {
    let mut out = Vec::new();
    write_u64(&mut out, 0);
    out.push(b' ');
    write_u64(&mut out, 10);
    out.push(b' ');
    write_u64(&mut out, u64::MAX);
    out.push(b' ');
    write_i64(&mut out, i64::MIN);
    assert_eq!(out, b"0 10 18446744073709551615 -9223372036854775808");
}

#[test]
fn write_fixed_fixed_cases() {
    assert_eq!(fixed(0.0, 3), "0.000");
    assert_eq!(fixed(-0.0, 3), "0.000");
    assert_eq!(fixed(-0.0004, 3), "0.000");
    assert_eq!(fixed(-0.0005000001, 3), "-0.001");
    assert_eq!(fixed(-1e-9, 6), "0.000000");
    assert_eq!(fixed(1e-9, 6), "0.000000");
    assert_eq!(fixed(1e-9, 9), "0.000000001");
    assert_eq!(fixed(123456789.0, 3), "123456789.000");
    assert_eq!(fixed(123456789.0, 0), "123456789");
    assert_eq!(fixed(-1.0, 0), "-1");
    assert_eq!(fixed(0.9999996, 6), "1.000000");
    assert_eq!(fixed(-99.9995001, 3), "-100.000");
    assert_eq!(fixed(1e21, 3), "1000000000000000000000.000");
    assert_eq!(fixed(1e300, 2), format!("{:.2}", 1e300));
    assert_eq!(fixed(-f64::MAX, 0), format!("{:.0}", -f64::MAX));
    assert_eq!(fixed(f64::MIN_POSITIVE, 9), "0.000000000");
    // Decimals above 9 are treated as 9.
    assert_eq!(fixed(0.5, 20), "0.500000000");
    // Non-finite input: zero (documented; callers validate).
    assert_eq!(fixed(f64::NAN, 3), "0.000");
    assert_eq!(fixed(f64::NEG_INFINITY, 1), "0.0");
    assert_eq!(fixed(f64::INFINITY, 0), "0");
}

#[test]
fn write_fixed_exact_ties_round_half_away_from_zero() {
    // These are the only inputs where write_fixed and format! differ by design.
    for (v, d, ours) in [
        (0.5, 0, "1"),
        (1.5, 0, "2"),
        (2.5, 0, "3"),
        (-2.5, 0, "-3"),
        (-0.5, 0, "-1"),
        (0.125, 2, "0.13"),
        (0.375, 2, "0.38"),
        (1.0625, 3, "1.063"),
    ] {
        assert!(is_exact_tie(v, d as usize));
        assert_eq!(fixed(v, d), ours, "{v} {d}");
    }
    // Near-ties that are not exact: the exact binary value decides, as in format!.
    for (v, d) in [
        (1.0005, 3),
        (1.0015, 3),
        (2.675, 2),
        (0.045, 2),
        (1.45, 1),
        (-8.345, 2),
    ] {
        assert!(!is_exact_tie(v, d));
        assert_eq!(fixed(v, d as u32), format!("{v:.d$}"), "{v} {d}");
    }
}

#[test]
fn write_fixed_never_exponent_never_negative_zero() {
    for &v in &[
        1e-9,
        -1e-9,
        1e-300,
        -1e-300,
        5e-324,
        1e15,
        1e16,
        1e17,
        1e22,
        1e23,
        -1e100,
        123456789.0,
        9.999999999e9,
        f64::MAX,
        f64::MIN,
        -0.0,
        0.0,
    ] {
        for d in 0..=9u32 {
            let s = fixed(v, d);
            assert!(!s.contains(['e', 'E']), "{s}");
            assert_fixed_shape(&s, d as usize);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn parse_f64_matches_std_on_formatted_values(
        x in prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
        style in 0usize..7,
        plus in any::<bool>(),
    ) {
        let mut s = match style {
            0 => format!("{x}"),
            1 => format!("{x:.3}"),
            2 => format!("{x:.6}"),
            3 => format!("{x:e}"),
            4 => format!("{x:E}"),
            5 => format!("{}", x as i64),
            _ => format!("{x:.17e}"),
        };
        if plus && !s.starts_with('-') {
            s.insert(0, '+');
        }
        let ours = parse_f64(s.as_bytes());
        prop_assert!(same_bits(ours, std_parse(&s)), "{} -> {:?} vs {:?}", s, ours, std_parse(&s));
    }

    #[test]
    fn parse_f64_matches_std_on_tracking_values(x in -1e6f64..1e6, d in 0usize..10) {
        let s = format!("{x:.d$}");
        prop_assert!(same_bits(parse_f64(s.as_bytes()), std_parse(&s)), "{}", s);
    }

    #[test]
    fn parse_f64_matches_std_on_digit_strings(
        s in "[+-]?[0-9]{0,25}(\\.[0-9]{0,25})?([eE][+-]?[0-9]{1,4})?"
    ) {
        // Where std accepts a finite value we must give the same bits; where it rejects or
        // overflows to infinity we must reject.
        let ours = parse_f64(s.as_bytes());
        prop_assert!(same_bits(ours, std_parse(&s)), "{:?} -> {:?} vs {:?}", s, ours, std_parse(&s));
    }

    #[test]
    fn parse_f64_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..40)) {
        let ours = parse_f64(&bytes);
        if let Some(v) = ours {
            prop_assert!(v.is_finite());
            let s = std::str::from_utf8(&bytes).unwrap();
            prop_assert!(same_bits(ours, std_parse(s)));
        }
    }

    #[test]
    fn integers_match_std(u in any::<u64>(), i in any::<i64>()) {
        let mut out = Vec::new();
        write_u64(&mut out, u);
        prop_assert_eq!(out.clone(), u.to_string().into_bytes());
        prop_assert_eq!(parse_u64(&out), Some(u));
        out.clear();
        write_i64(&mut out, i);
        prop_assert_eq!(out.clone(), i.to_string().into_bytes());
        prop_assert_eq!(parse_i64(&out), Some(i));
    }

    #[test]
    fn write_fixed_matches_format_in_tracking_range(v in -1e6f64..1e6, d in 0usize..=6) {
        prop_assume!(!is_exact_tie(v, d));
        let s = fixed(v, d as u32);
        prop_assert_eq!(&s, &expected_fixed(v, d));
        assert_fixed_shape(&s, d);
    }

    #[test]
    fn write_fixed_matches_format_on_decimal_grid(k in -1_000_000_000i64..1_000_000_000, j in 0i32..=9, d in 0usize..=9) {
        // k / 10^j sits on or next to a rounding boundary for d < j: the exact binary value
        // must decide, like format! does.
        let v = k as f64 / 10f64.powi(j);
        prop_assume!(!is_exact_tie(v, d));
        prop_assert_eq!(fixed(v, d as u32), expected_fixed(v, d));
    }

    #[test]
    fn write_fixed_matches_format_everywhere(
        v in prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
        d in 0usize..=9,
    ) {
        prop_assume!(!is_exact_tie(v, d));
        let s = fixed(v, d as u32);
        prop_assert!(!s.contains(['e', 'E']));
        prop_assert_eq!(&s, &expected_fixed(v, d));
        assert_fixed_shape(&s, d);
    }

    #[test]
    fn write_fixed_then_parse_is_within_half_a_unit(v in -1e9f64..1e9, d in 0u32..=9) {
        let s = fixed(v, d);
        let back = parse_f64(s.as_bytes()).unwrap();
        let unit = 10f64.powi(-(d as i32));
        prop_assert!((back - v).abs() <= unit / 2.0 + v.abs() * 4.0 * f64::EPSILON, "{} {}", v, s);
    }
}
