//! Datagram reader and writers: hand-written datagrams, malformed input, emitter rules, round
//! trips.

use fingertrack_dtrack::{
    Body, DatagramError, Frame, GlDatagram, GlFinger, GlHand, LineError, LineType, MAX_LINE_LEN,
    Marker, ParseReport, Problem, Ts2, parse_datagram, parse_gl_datagram, parse_gl_datagram_into,
    write_frame, write_gl_datagram,
};
use proptest::prelude::*;

const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

fn parse(bytes: &[u8]) -> (Frame, ParseReport) {
    let mut frame = Frame::default();
    let report = parse_datagram(bytes, &mut frame).expect("usable datagram");
    (frame, report)
}

fn first_problem(bytes: &[u8]) -> (Frame, LineError, u32) {
    let (frame, report) = parse(bytes);
    (
        frame,
        report.first_error.expect("a rejected line"),
        report.lines_rejected,
    )
}

fn contains(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}

/// The full example datagram: every input line type, values chosen to be exact in binary where
/// compared with `==`.
const FULL: &str = "fr 100\r\n\
ts 43200.123456\r\n\
ts2 1700000000 250000 1234\r\n\
6dcal 3\r\n\
6d 2 [0 1.000][100.5 -200.25 300.125][1 0 0 0 0.6 0.8 0 -0.8 0.6] [2 -1.000][0 0 0][1 0 0 0 1 0 0 0 1]\r\n\
3d 3 [1 1.000][1 2 3] [2 0.5][-4.5 5.25 -6.125] [10 1.000][0.001 -0.001 1e2]\r\n";

fn check_full(frame: &Frame) {
    assert_eq!(frame.number, 100);
    assert_eq!(frame.ts, Some(43200.123456));
    assert_eq!(
        frame.ts2,
        Some(Ts2 {
            seconds: 1_700_000_000,
            micros: 250_000,
            latency_us: 1234
        })
    );
    assert_eq!(frame.time(), Some(1_700_000_000.25));
    assert_eq!(frame.bodies_calibrated, Some(3));
    assert_eq!(
        frame.bodies,
        vec![
            Body {
                id: 0,
                quality: 1.0,
                position: [100.5, -200.25, 300.125],
                rotation: [1.0, 0.0, 0.0, 0.0, 0.6, 0.8, 0.0, -0.8, 0.6]
            },
            Body {
                id: 2,
                quality: -1.0,
                position: [0.0; 3],
                rotation: IDENTITY
            },
        ]
    );
    assert_eq!(
        frame.markers,
        vec![
            Marker {
                id: 1,
                quality: 1.0,
                position: [1.0, 2.0, 3.0]
            },
            Marker {
                id: 2,
                quality: 0.5,
                position: [-4.5, 5.25, -6.125]
            },
            Marker {
                id: 10,
                quality: 1.0,
                position: [0.001, -0.001, 100.0]
            },
        ]
    );
}

// ---------------------------------------------------------------------------------------------
// Well-formed input
// ---------------------------------------------------------------------------------------------

#[test]
fn full_datagram_reads_exactly() {
    let (frame, report) = parse(FULL.as_bytes());
    check_full(&frame);
    assert_eq!(report, ParseReport::default());
    // Body 2 has quality < 0: kept, reported as not tracked.
    assert!(frame.body(0).unwrap().is_tracked());
    assert!(!frame.body(2).unwrap().is_tracked());
    assert!(frame.body(1).is_none());
    // Column-major: the second column of body 0 is (0, 0.6, 0.8).
    assert_eq!(frame.body(0).unwrap().rot(2, 1), 0.8);
    assert_eq!(frame.body(0).unwrap().rot(1, 2), -0.8);
}

#[test]
fn time_falls_back_to_ts() {
    let (frame, _) = parse(b"fr 1\r\nts 12.5\r\n");
    assert_eq!(frame.time(), Some(12.5));
    let (frame, _) = parse(b"fr 1\r\n");
    assert_eq!(frame.time(), None);
    assert_eq!(frame.ts2, None);
    assert_eq!(frame.bodies_calibrated, None);
}

#[test]
fn line_break_variants_read_the_same() {
    for sep in ["\n", "\r", "\r\r\n", "\n\n", "\r\n\r\n", "\n\r"] {
        let text = FULL.replace("\r\n", sep);
        let (frame, report) = parse(text.as_bytes());
        check_full(&frame);
        assert_eq!(report, ParseReport::default(), "{sep:?}");
    }
    // Leading breaks, no break after the last line.
    let text = format!("\r\n\n{}", FULL.trim_end());
    let (frame, _) = parse(text.as_bytes());
    check_full(&frame);
    // Runs of breaks count as one break in line numbers.
    let (_, err, _) = first_problem(b"\r\nfr 1\r\r\n\n\r\nts x\r\n");
    assert_eq!(err.line, 2);
}

#[test]
fn extra_numbers_at_the_end_of_blocks_are_ignored() {
    // DTrack2: x y z then the Euler angles in the second block.
    let (frame, report) = parse(
        b"fr 5\r\n6d 1 [0 1.000 7][326.848 -187.216 109.503 -160.4704 -3.6963 -7.0913]\
[-0.940508 -0.339238 -0.019025 0.333599 -0.932599 0.137670 -0.064445 0.123070 0.990602 0.5]\r\n\
3d 1 [4 0.9 1 2][1 2 3 4]\r\n",
    );
    assert!(report.is_clean());
    assert_eq!(frame.bodies.len(), 1);
    let b = frame.bodies[0];
    assert_eq!(b.position, [326.848, -187.216, 109.503]);
    assert_eq!(b.rotation[0], -0.940508);
    assert_eq!(b.rotation[8], 0.990602);
    assert_eq!(frame.markers[0].position, [1.0, 2.0, 3.0]);
    assert_eq!(frame.markers[0].quality, 0.9);
}

#[test]
fn repeated_spaces_are_accepted() {
    let text = FULL.replace(' ', "   ").replace("][", "]  [");
    let (frame, report) = parse(text.as_bytes());
    check_full(&frame);
    assert!(report.is_clean());
    let (frame, report) = parse(b"  fr   9  \r\n 3d  1   [ 1   1.0 ]  [ 1  2    3 ]   \r\n   \r\n");
    assert!(report.is_clean());
    assert_eq!(frame.number, 9);
    assert_eq!(frame.markers[0].position, [1.0, 2.0, 3.0]);
}

#[test]
fn unknown_lines_are_ignored_and_counted() {
    let text = format!(
        "fr 1\r\n6df2 1 0\r\n6dmt 0\r\nfoo bar [1 2]\r\n6d1 0\r\n3dcal 4\r\ngl 0\r\nglcal 2\r\n\
         \u{e9}t\u{e9}\r\n{}",
        FULL.split_once("\r\n").unwrap().1
    );
    let (frame, report) = parse(text.as_bytes());
    assert_eq!(frame.number, 1);
    assert_eq!(frame.markers.len(), 3);
    assert_eq!(frame.bodies.len(), 2);
    assert_eq!(report.lines_ignored, 8);
    assert_eq!(report.lines_rejected, 0);
}

#[test]
fn later_duplicates_win() {
    let (frame, report) = parse(
        b"fr 1\r\nts 1.0\r\n3d 1 [1 1][1 1 1]\r\n6dcal 1\r\nts 2.0\r\n3d 2 [5 1][5 5 5] [6 1][6 6 6]\r\n6dcal 2\r\n\
          6d 1 [0 1][0 0 0][1 0 0 0 1 0 0 0 1]\r\n6d 1 [3 1][3 3 3][1 0 0 0 1 0 0 0 1]\r\nfr 7\r\n",
    );
    assert_eq!(report, ParseReport::default());
    assert_eq!(frame.ts, Some(2.0));
    assert_eq!(frame.bodies_calibrated, Some(2));
    assert_eq!(frame.number, 7);
    assert_eq!(
        frame.markers.iter().map(|m| m.id).collect::<Vec<_>>(),
        [5, 6]
    );
    assert_eq!(frame.markers[1].position, [6.0; 3]);
    assert_eq!(frame.bodies.len(), 1);
    assert_eq!(frame.bodies[0].id, 3);
    // A later line that is bad does not replace the earlier good one.
    let (frame, report) =
        parse(b"fr 1\r\n3d 1 [1 1][1 1 1]\r\n3d 1 [2 1][2 2]\r\nts 4\r\nts nan\r\n");
    assert_eq!(frame.markers.len(), 1);
    assert_eq!(frame.markers[0].id, 1);
    assert_eq!(frame.ts, Some(4.0));
    assert_eq!(report.lines_rejected, 2);
}

#[test]
fn empty_counts_are_valid() {
    let (frame, report) = parse(b"fr 0\r\n6d 0\r\n3d 0\r\n");
    assert!(report.is_clean());
    assert_eq!(frame.number, 0);
    assert!(frame.bodies.is_empty() && frame.markers.is_empty());
}

#[test]
fn nothing_leaks_from_an_earlier_datagram() {
    let mut frame = Frame::default();
    parse_datagram(FULL.as_bytes(), &mut frame).unwrap();
    parse_datagram(b"fr 101\r\n", &mut frame).unwrap();
    assert_eq!(
        frame,
        Frame {
            number: 101,
            ..Frame::default()
        }
    );
    parse_datagram(FULL.as_bytes(), &mut frame).unwrap();
    assert!(parse_datagram(b"6d 0\r\n", &mut frame).is_err());
    assert_eq!(frame, Frame::default());
}

#[test]
fn warm_buffers_are_reused() {
    let mut frame = Frame::default();
    parse_datagram(FULL.as_bytes(), &mut frame).unwrap();
    let (bodies, markers) = (frame.bodies.as_ptr(), frame.markers.as_ptr());
    let (bc, mc) = (frame.bodies.capacity(), frame.markers.capacity());
    for _ in 0..10 {
        parse_datagram(FULL.as_bytes(), &mut frame).unwrap();
        check_full(&frame);
    }
    assert_eq!(frame.bodies.as_ptr(), bodies);
    assert_eq!(frame.markers.as_ptr(), markers);
    assert_eq!(
        (frame.bodies.capacity(), frame.markers.capacity()),
        (bc, mc)
    );
    frame.clear();
    assert_eq!(frame.markers.capacity(), mc);
}

// ---------------------------------------------------------------------------------------------
// Malformed lines: rejected as a whole with the right problem, the rest still read
// ---------------------------------------------------------------------------------------------

/// `fr 1`, the bad line, then a good `ts` and `6dcal` that must still be read.
fn reject_case(bad: &[u8], line_type: LineType, problem: Problem) -> Frame {
    let mut bytes = b"fr 1\r\n".to_vec();
    bytes.extend_from_slice(bad);
    bytes.extend_from_slice(b"\r\nts 3.5\r\n6dcal 4\r\n");
    let (frame, err, rejected) = first_problem(&bytes);
    assert_eq!(
        err,
        LineError {
            line: 2,
            line_type: Some(line_type),
            problem
        },
        "{}",
        String::from_utf8_lossy(bad)
    );
    assert_eq!(rejected, 1, "{}", String::from_utf8_lossy(bad));
    assert_eq!(frame.ts, Some(3.5));
    assert_eq!(frame.bodies_calibrated, Some(4));
    assert_eq!(frame.number, 1);
    frame
}

#[test]
fn bad_3d_lines_leave_no_partial_markers() {
    use LineType::ThreeD;
    use Problem::*;
    for (bad, problem) in [
        // Truncated (short) blocks.
        (&b"3d 2 [1 1][1 2 3] [2 1][4 5]"[..], ShortBlock),
        (b"3d 1 [1][1 2 3]", ShortBlock),
        (b"3d 1 [1 1][]", ShortBlock),
        (b"3d", ShortBlock),
        // Wrong counts.
        (b"3d 3 [1 1][1 2 3] [2 1][4 5 6]", WrongCount),
        (b"3d 1 [1 1][1 2 3] [2 1][4 5 6]", WrongCount),
        (b"3d 0 [1 1][1 2 3]", WrongCount),
        (b"3d 1", WrongCount),
        // Missing blocks.
        (b"3d 2 [1 1][1 2 3] [2 1]", MissingBlock),
        // Non-numbers.
        (b"3d 2 [1 1][1 2 3] [2 1][4 abc 6]", BadNumber),
        (b"3d 1 [1 1][1 2,5 3]", BadNumber),
        (b"3d 1 [1.5 1][1 2 3]", BadNumber),
        (b"3d 1 [-1 1][1 2 3]", BadNumber),
        (b"3d 1 [4294967296 1][1 2 3]", BadNumber),
        (b"3d 1 [1 1][1 2 0x3]", BadNumber),
        (b"3d x [1 1][1 2 3]", BadNumber),
        (b"3d -1", BadNumber),
        (b"3d 1 [1 1][1 2 3 zz]", BadNumber),
        // Non-finite.
        (b"3d 2 [1 1][1 2 3] [2 1][nan 5 6]", NonFinite),
        (b"3d 1 [1 inf][1 2 3]", NonFinite),
        (b"3d 1 [1 1][1 -Infinity 3]", NonFinite),
        (b"3d 1 [1 1][1 2 1e999]", NonFinite),
        (b"3d 1 [1 1][1 2 3 NaN]", NonFinite),
        // Block structure.
        (b"3d 1 [1 1][1 2 3", BadBlock),
        (b"3d 1 [1 1][1 2", BadBlock),
        (b"3d 1 [1 1 [1 2 3]", BadBlock),
        (b"3d 1 [1 1]x[1 2 3]", BadBlock),
        (b"3d 1 [1 1]][1 2 3]", BadBlock),
        (b"3d 2 [1 1][1 2 3] junk", BadBlock),
        (b"3d 1 1 1 1 2 3", BadBlock),
        (b"3d ] [1 1][1 2 3]", BadBlock),
        // Junk after the last block.
        (b"3d 1 [1 1][1 2 3] junk", TrailingJunk),
        (b"3d 1 [1 1][1 2 3]]", TrailingJunk),
        (b"3d 0 x", TrailingJunk),
        // Non-ASCII.
        (b"3d 1 [1 1][1 2 3] \xc3\xa9", NotAscii),
        (b"3d 1 [1 1][1 \xff 3]", NotAscii),
    ] {
        let frame = reject_case(bad, ThreeD, problem);
        assert!(frame.markers.is_empty(), "{}", String::from_utf8_lossy(bad));
    }
}

#[test]
fn bad_6d_lines_leave_no_partial_bodies() {
    use LineType::SixD;
    use Problem::*;
    let good = "[0 1.0][1 2 3][1 0 0 0 1 0 0 0 1]";
    for (bad, problem) in [
        (
            "6d 1 [0 1.0][1 2][1 0 0 0 1 0 0 0 1]".to_string(),
            ShortBlock,
        ),
        (
            format!("6d 2 {good} [1 1.0][1 2 3][1 0 0 0 1 0 0 0]"),
            ShortBlock,
        ),
        (format!("6d 2 {good}"), WrongCount),
        (format!("6d 1 {good} {good}"), WrongCount),
        (format!("6d 3 {good} {good}"), WrongCount),
        ("6d 1 [0 1.0][1 2 3]".to_string(), MissingBlock),
        (format!("6d 2 {good} [1 1.0]"), MissingBlock),
        (
            "6d 1 [0 1.0][1 2 3][1 0 0 0 q 0 0 0 1]".to_string(),
            BadNumber,
        ),
        (
            "6d 1 [0 1.0][1 2 3 nan 0 0][1 0 0 0 1 0 0 0 1]".to_string(),
            NonFinite,
        ),
        (
            "6d 1 [0 1.0][1 2 3][1 0 0 0 1 0 0 0 1".to_string(),
            BadBlock,
        ),
        (format!("6d 1 {good} 0 0 1"), TrailingJunk),
    ] {
        let frame = reject_case(bad.as_bytes(), SixD, problem);
        assert!(frame.bodies.is_empty(), "{bad}");
    }
}

#[test]
fn bad_plain_lines() {
    use Problem::*;
    reject_case(b"ts", LineType::Ts, ShortBlock);
    reject_case(b"ts abc", LineType::Ts, BadNumber);
    reject_case(b"ts nan", LineType::Ts, NonFinite);
    reject_case(b"ts 1e999", LineType::Ts, NonFinite);
    reject_case(b"ts 1.0 2.0", LineType::Ts, TrailingJunk);
    reject_case(b"ts2 1 2", LineType::Ts2, ShortBlock);
    reject_case(b"ts2 1 4294967296 3", LineType::Ts2, BadNumber);
    reject_case(b"ts2 1 2 -3", LineType::Ts2, BadNumber);
    reject_case(b"ts2 1 2 3 4", LineType::Ts2, TrailingJunk);
    reject_case(b"6dcal -2", LineType::SixDCal, BadNumber);
    reject_case(b"6dcal 2 [", LineType::SixDCal, TrailingJunk);
}

#[test]
fn block_continuing_on_the_next_line_is_rejected() {
    let (frame, report) =
        parse(b"fr 1\r\n6d 1 [0 1.0][1 2 3][1 0 0 0 1\r\n0 0 0 1]\r\n3d 1 [1 1][7 8 9]\r\n");
    assert!(frame.bodies.is_empty());
    assert_eq!(frame.markers[0].position, [7.0, 8.0, 9.0]);
    assert_eq!(
        report,
        ParseReport {
            lines_rejected: 1,
            first_error: Some(LineError {
                line: 2,
                line_type: Some(LineType::SixD),
                problem: Problem::BadBlock
            }),
            // The continuation "0 0 0 1]" is a line of unknown type.
            lines_ignored: 1,
        }
    );
}

#[test]
fn long_lines() {
    let mut bytes = b"fr 1\r\n3d 1 [1 1][1 2 3]".to_vec();
    bytes.extend(std::iter::repeat_n(b' ', 100_000));
    bytes.extend_from_slice(b"\r\nfoo ");
    bytes.extend(std::iter::repeat_n(b'x', 100_000));
    bytes.extend_from_slice(b"\r\nts 2.5\r\n");
    let (frame, report) = parse(&bytes);
    assert!(frame.markers.is_empty());
    assert_eq!(frame.ts, Some(2.5));
    assert_eq!(report.lines_rejected, 1);
    assert_eq!(report.lines_ignored, 1);
    assert_eq!(report.first_error.unwrap().problem, Problem::TooLong);
    assert_eq!(report.first_error.unwrap().line, 2);

    // Exactly MAX_LINE_LEN bytes is still read, one more is too long.
    let line = |len: usize| {
        let mut l = b"3d 1 [1 1][1 2 3]".to_vec();
        l.resize(len, b' ');
        let mut d = b"fr 1\r\n".to_vec();
        d.extend_from_slice(&l);
        d
    };
    let (frame, report) = parse(&line(MAX_LINE_LEN));
    assert!(report.is_clean());
    assert_eq!(frame.markers.len(), 1);
    let (frame, report) = parse(&line(MAX_LINE_LEN + 1));
    assert_eq!(report.first_error.unwrap().problem, Problem::TooLong);
    assert!(frame.markers.is_empty());
    // A long `fr` line makes the datagram unusable.
    let mut bytes = b"fr 1".to_vec();
    bytes.resize(MAX_LINE_LEN + 1, b' ');
    let mut frame = Frame::default();
    assert_eq!(
        parse_datagram(&bytes, &mut frame),
        Err(DatagramError::BadFrameLine(Problem::TooLong))
    );
}

#[test]
fn unusable_datagrams() {
    let cases: [(&[u8], DatagramError); 14] = [
        (b"", DatagramError::Empty),
        (b"\r\n\r\n", DatagramError::Empty),
        (b" \r\n   \n", DatagramError::Empty),
        (b"6d 0\r\n3d 0\r\n", DatagramError::MissingFrameLine),
        (b"6d 0\r\nfr 1\r\n", DatagramError::MissingFrameLine),
        (b"junk\r\nfr 1\r\n", DatagramError::MissingFrameLine),
        (b"frame 1\r\n", DatagramError::MissingFrameLine),
        (b"\xc3\xa9 1\r\nfr 1\r\n", DatagramError::MissingFrameLine),
        (
            b"fr -1\r\n3d 0\r\n",
            DatagramError::BadFrameLine(Problem::BadNumber),
        ),
        (
            b"fr 1.5\r\n",
            DatagramError::BadFrameLine(Problem::BadNumber),
        ),
        (
            b"fr 18446744073709551616\r\n",
            DatagramError::BadFrameLine(Problem::BadNumber),
        ),
        (
            b"fr\r\n6d 0\r\n",
            DatagramError::BadFrameLine(Problem::ShortBlock),
        ),
        (
            b"fr 1 2\r\n",
            DatagramError::BadFrameLine(Problem::TrailingJunk),
        ),
        (
            b"fr 1\xc3\xa9\r\n",
            DatagramError::BadFrameLine(Problem::NotAscii),
        ),
    ];
    for (bytes, expected) in cases {
        let mut frame = Frame::default();
        assert_eq!(
            parse_datagram(bytes, &mut frame),
            Err(expected),
            "{}",
            String::from_utf8_lossy(bytes)
        );
        assert_eq!(frame, Frame::default());
    }
    // A bad second `fr` line is an ordinary rejected line.
    let (frame, err, _) = first_problem(b"fr 3\r\nfr -1\r\n");
    assert_eq!(frame.number, 3);
    assert_eq!(err.line_type, Some(LineType::Fr));
    assert_eq!(err.problem, Problem::BadNumber);
}

#[test]
fn several_bad_lines_are_all_counted() {
    let (frame, report) = parse(b"fr 1\r\nts x\r\n3d 1\r\n6d 1 [0 1][1 2 3]\r\n6dcal 5\r\n");
    assert_eq!(report.lines_rejected, 3);
    assert_eq!(
        report.first_error,
        Some(LineError {
            line: 2,
            line_type: Some(LineType::Ts),
            problem: Problem::BadNumber
        })
    );
    assert_eq!(frame.bodies_calibrated, Some(5));
}

#[test]
fn error_messages() {
    let e = LineError {
        line: 3,
        line_type: Some(LineType::ThreeD),
        problem: Problem::WrongCount,
    };
    assert_eq!(e.to_string(), "line 3 (3d): wrong count");
    let e = LineError {
        line: 12,
        line_type: Some(LineType::SixDCal),
        problem: Problem::NonFinite,
    };
    assert_eq!(e.to_string(), "line 12 (6dcal): non-finite number");
    let e = LineError {
        line: 1,
        line_type: None,
        problem: Problem::TooLong,
    };
    assert_eq!(e.to_string(), "line 1: line too long");
    assert_eq!(
        DatagramError::BadFrameLine(Problem::BadNumber).to_string(),
        "bad 'fr' line: bad number"
    );
    assert_eq!(DatagramError::Empty.to_string(), "empty datagram");
    assert_eq!(
        DatagramError::MissingFrameLine.to_string(),
        "datagram does not begin with an 'fr' line"
    );
    let boxed: Box<dyn std::error::Error> = Box::new(DatagramError::Empty);
    assert_eq!(boxed.to_string(), "empty datagram");
    for t in [
        LineType::Fr,
        LineType::Ts,
        LineType::Ts2,
        LineType::SixDCal,
        LineType::SixD,
        LineType::ThreeD,
        LineType::Gl,
        LineType::GlCal,
    ] {
        assert_eq!(LineType::from_identifier(t.as_str().as_bytes()), Some(t));
    }
}

// ---------------------------------------------------------------------------------------------
// Emitters
// ---------------------------------------------------------------------------------------------

/// Every emitter rule of the DTrack ASCII format (docs/clients.md), checked on the bytes.
fn assert_emitter_rules(out: &[u8]) {
    let text = String::from_utf8_lossy(out);
    assert!(out.ends_with(b"\r\n"), "CR LF after the last line: {text}");
    for (i, &b) in out.iter().enumerate() {
        assert!(
            b.is_ascii_graphic() || b == b' ' || b == b'\r' || b == b'\n',
            "{text}"
        );
        if b == b'\n' {
            assert!(i > 0 && out[i - 1] == b'\r', "bare LF: {text}");
        }
        if b == b'\r' {
            assert_eq!(out.get(i + 1), Some(&b'\n'), "bare CR: {text}");
        }
        assert!(b != b'e' && b != b'E', "exponent: {text}");
    }
    assert!(!contains(out, b"  "), "double space: {text}");
    assert!(!contains(out, b"\r\n\r\n"), "empty line: {text}");
    assert!(
        !contains(out, b"[ ") && !contains(out, b" ]") && !contains(out, b"[]"),
        "{text}"
    );
    assert!(!contains(out, b"\r\n "), "leading space: {text}");
    for line in out.split(|&b| b == b'\n').filter(|l| !l.is_empty()) {
        let line = line.strip_suffix(b"\r").expect("CR before LF");
        let (ident, rest) = line.split_at(line.iter().position(|&b| b == b' ').expect("a field"));
        assert!(
            LineType::from_identifier(ident).is_some(),
            "identifier {}",
            String::from_utf8_lossy(ident)
        );
        for token in rest
            .split(|&b| b == b' ' || b == b'[' || b == b']')
            .filter(|t| !t.is_empty())
        {
            assert_number_token(token);
        }
        // Blocks joined as "][" or "] [", nothing else between them.
        let mut depth = 0;
        for (i, &b) in rest.iter().enumerate() {
            match b {
                b'[' => {
                    assert_eq!(depth, 0);
                    depth += 1;
                }
                b']' => {
                    assert_eq!(depth, 1);
                    depth -= 1;
                    assert!(matches!(rest.get(i + 1), None | Some(b'[') | Some(b' ')));
                }
                _ => {}
            }
        }
        assert_eq!(depth, 0);
    }
}

fn assert_number_token(token: &[u8]) {
    let s = String::from_utf8_lossy(token);
    let body = token.strip_prefix(b"-").unwrap_or(token);
    let (int, frac) = match body.iter().position(|&b| b == b'.') {
        Some(p) => (&body[..p], Some(&body[p + 1..])),
        None => (body, None),
    };
    assert!(!int.is_empty() && int.iter().all(u8::is_ascii_digit), "{s}");
    assert!(int == b"0" || int[0] != b'0', "leading zero: {s}");
    if let Some(f) = frac {
        assert!(!f.is_empty() && f.iter().all(u8::is_ascii_digit), "{s}");
    }
    if token[0] == b'-' {
        assert!(
            body.iter().any(|b| (b'1'..=b'9').contains(b)),
            "negative zero: {s}"
        );
    }
}

#[test]
fn write_frame_exact_bytes() {
    let frame = Frame {
        number: 1234,
        ts: Some(36012.5),
        ts2: Some(Ts2 {
            seconds: 1_700_000_000,
            micros: 5,
            latency_us: 0,
        }),
        bodies_calibrated: Some(2),
        bodies: vec![
            Body {
                id: 0,
                quality: 1.0,
                position: [100.0, -20.5, 0.0005],
                rotation: [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            },
            Body {
                id: 7,
                quality: -1.0,
                position: [-0.0, 1e-9, 123456789.0],
                rotation: [-0.0000004, 0.1234565, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            },
        ],
        markers: vec![Marker {
            id: 1,
            quality: 1.0,
            position: [1.0, 2.0, 3.0],
        }],
    };
    let mut out = Vec::new();
    write_frame(&mut out, &frame);
    let expected = "fr 1234\r\n\
ts 36012.500000\r\n\
ts2 1700000000 5 0\r\n\
6dcal 2\r\n\
6d 2 [0 1.000][100.000 -20.500 0.001][0.000000 1.000000 0.000000 -1.000000 0.000000 0.000000 0.000000 0.000000 1.000000] \
[7 -1.000][0.000 0.000 123456789.000][0.000000 0.123456 0.000000 0.000000 0.000000 0.000000 0.000000 0.000000 0.000000]\r\n\
3d 1 [1 1.000][1.000 2.000 3.000]\r\n";
    assert_eq!(String::from_utf8(out.clone()).unwrap(), expected);
    assert_emitter_rules(&out);
}

#[test]
fn write_frame_empty_frame() {
    let mut out = Vec::new();
    write_frame(&mut out, &Frame::default());
    assert_eq!(out, b"fr 0\r\n6d 0\r\n3d 0\r\n");
    assert_emitter_rules(&out);
    // Appends, does not clear.
    write_frame(&mut out, &Frame::default());
    assert_eq!(out, b"fr 0\r\n6d 0\r\n3d 0\r\nfr 0\r\n6d 0\r\n3d 0\r\n");
}

#[test]
fn write_frame_extreme_values_keep_the_rules() {
    let body = Body {
        id: u32::MAX,
        quality: -0.0001,
        position: [1e-9, -1e-9, 123456789.0],
        rotation: [
            1e-12,
            -1e-12,
            1e15,
            -1e15,
            0.9999995,
            -0.9999995,
            f64::NAN,
            f64::INFINITY,
            -0.0,
        ],
    };
    let frame = Frame {
        number: u64::MAX,
        ts: Some(-0.0000001),
        bodies: vec![body; 3],
        markers: vec![
            Marker {
                id: 0,
                quality: f64::NEG_INFINITY,
                position: [1e300, -1e300, 5e-324],
            };
            2
        ],
        ..Frame::default()
    };
    let mut out = Vec::new();
    write_frame(&mut out, &frame);
    assert_emitter_rules(&out);
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains("[4294967295 0.000][0.000 0.000 123456789.000][0.000000 0.000000 1000000000000000.000000 -1000000000000000.000000 1.000000 -1.000000 0.000000 0.000000 0.000000]"), "{text}");
    assert!(
        text.starts_with("fr 18446744073709551615\r\nts 0.000000\r\n"),
        "{text}"
    );
}

// ---------------------------------------------------------------------------------------------
// gl
// ---------------------------------------------------------------------------------------------

fn finger(base: f64) -> GlFinger {
    GlFinger {
        tip: [base + 0.5, base + 0.25, -base],
        rotation: [1.0, 0.0, 0.0, 0.0, 0.5, -0.5, 0.0, 0.5, 0.5],
        radius: 1.0,
        outer: 2.0,
        angle_outer_middle: -3.0,
        middle: 4.0,
        angle_middle_inner: -5.0,
        inner: 6.0,
    }
}

fn hand(id: u32, right: bool, finger_count: u8) -> GlHand {
    GlHand {
        id,
        quality: 1.0,
        right,
        finger_count,
        position: [10.0, -20.0, 30.125],
        rotation: IDENTITY,
        fingers: [
            finger(10.0),
            finger(20.0),
            finger(30.0),
            finger(40.0),
            finger(50.0),
        ],
    }
}

#[test]
fn gl_exact_bytes_and_interleaved_order() {
    let mut out = Vec::new();
    write_gl_datagram(&mut out, 77, Some(1.25), 2, &[hand(1, false, 3)]);
    let rot = "1.000000 0.000000 0.000000 0.000000 1.000000 0.000000 0.000000 0.000000 1.000000";
    let frot = "1.000000 0.000000 0.000000 0.000000 0.500000 -0.500000 0.000000 0.500000 0.500000";
    let rest = "1.000 2.000 -3.000 4.000 -5.000 6.000";
    let expected = format!(
        "fr 77\r\nts 1.250000\r\nglcal 2\r\n\
gl 1 [1 1.000 0 3][10.000 -20.000 30.125][{rot}] \
[10.500 10.250 -10.000][{frot}][{rest}] \
[20.500 20.250 -20.000][{frot}][{rest}] \
[30.500 30.250 -30.000][{frot}][{rest}]\r\n"
    );
    assert_eq!(String::from_utf8(out.clone()).unwrap(), expected);
    assert_emitter_rules(&out);
}

#[test]
fn gl_zero_hands_is_valid() {
    let mut out = Vec::new();
    write_gl_datagram(&mut out, 5, None, 0, &[]);
    assert_eq!(out, b"fr 5\r\nglcal 0\r\ngl 0\r\n");
    assert_emitter_rules(&out);
    let back = parse_gl_datagram(&out).unwrap();
    assert_eq!(
        back,
        GlDatagram {
            frame: 5,
            ts: None,
            calibrated_hands: Some(0),
            hands: vec![]
        }
    );
}

#[test]
fn gl_finger_count_is_only_3_or_5() {
    for (given, written) in [
        (0u8, 3u8),
        (1, 3),
        (2, 3),
        (3, 3),
        (4, 5),
        (5, 5),
        (6, 5),
        (255, 5),
    ] {
        let h = hand(0, true, given);
        let mut out = Vec::new();
        write_gl_datagram(&mut out, 1, None, 1, &[h]);
        assert_emitter_rules(&out);
        let text = String::from_utf8(out.clone()).unwrap();
        assert!(
            text.contains(&format!("gl 1 [0 1.000 1 {written}][")),
            "{text}"
        );
        // The number of blocks matches nf.
        let blocks = text.matches('[').count();
        assert_eq!(blocks, 3 + 3 * written as usize);
        let back = parse_gl_datagram(&out).unwrap();
        assert_eq!(back.hands[0].finger_count, written);
        assert_eq!(
            back.hands[0].fingers[..written as usize],
            h.fingers[..written as usize]
        );
    }
}

#[test]
fn gl_two_hands_five_fingers_well_under_20000_bytes() {
    // Worst-case-looking values: long negative numbers everywhere.
    let mut h = hand(0, true, 5);
    h.position = [-99999.999; 3];
    h.rotation = [-0.999999; 9];
    for f in &mut h.fingers {
        f.tip = [-99999.999; 3];
        f.rotation = [-0.999999; 9];
        f.radius = -9999.999;
        f.outer = -9999.999;
        f.angle_outer_middle = -359.999;
        f.middle = -9999.999;
        f.angle_middle_inner = -359.999;
        f.inner = -9999.999;
    }
    let mut left = h;
    left.id = 1;
    left.right = false;
    let mut out = Vec::new();
    write_gl_datagram(&mut out, u64::MAX, Some(86399.999999), u32::MAX, &[h, left]);
    assert_emitter_rules(&out);
    assert!(out.len() < 5000, "{} bytes", out.len());
    let back = parse_gl_datagram(&out).unwrap();
    assert_eq!(back.hands.len(), 2);
    assert!(back.hands[0].right && !back.hands[1].right);
    assert_eq!(back.hands[1].fingers[4].inner, -9999.999);
}

#[test]
fn gl_reader_rules() {
    let mut out = Vec::new();
    write_gl_datagram(
        &mut out,
        9,
        Some(2.0),
        1,
        &[hand(0, true, 5), hand(1, false, 3)],
    );
    // Reordered lines, extra unknown lines, LF only, extra numbers in a block.
    let text = String::from_utf8(out).unwrap().replace("\r\n", "\n");
    let mut lines: Vec<&str> = text.lines().collect();
    lines.swap(1, 3);
    let text = format!("{}\n6d 0\n3d 0\nts2 1 2 3\n", lines.join("\n"))
        .replace("[0 1.000 1 5]", "[0 1.000 1 5 99]");
    let mut dg = GlDatagram::default();
    let report = parse_gl_datagram_into(text.as_bytes(), &mut dg).unwrap();
    assert_eq!(report.lines_rejected, 0);
    assert_eq!(report.lines_ignored, 3);
    assert_eq!(dg.frame, 9);
    assert_eq!(dg.ts, Some(2.0));
    assert_eq!(dg.calibrated_hands, Some(1));
    let mut expected1 = hand(1, false, 3);
    expected1.fingers[3] = GlFinger::default();
    expected1.fingers[4] = GlFinger::default();
    assert_eq!(dg.hands, vec![hand(0, true, 5), expected1]);

    // Bad gl lines: rejected whole, other lines kept.
    let good_hand = "[0 1.000 1 3][0 0 0][1 0 0 0 1 0 0 0 1]";
    let good_finger = "[1 2 3][1 0 0 0 1 0 0 0 1][1 2 3 4 5 6]";
    for (line, problem) in [
        (
            format!("gl 1 {good_hand} {good_finger} {good_finger}"),
            Problem::MissingBlock,
        ),
        (
            format!("gl 1 {good_hand} {good_finger} {good_finger} [1 2 3][1 0 0 0 1 0 0 0 1]"),
            Problem::MissingBlock,
        ),
        (
            format!("gl 2 {good_hand} {good_finger} {good_finger} {good_finger}"),
            Problem::WrongCount,
        ),
        (format!("gl 0 {good_hand}"), Problem::WrongCount),
        (
            "gl 1 [0 1.000 2 3][0 0 0][1 0 0 0 1 0 0 0 1]".to_string(),
            Problem::BadNumber,
        ),
        (
            "gl 1 [0 1.000 1 6][0 0 0][1 0 0 0 1 0 0 0 1]".to_string(),
            Problem::BadNumber,
        ),
        (
            "gl 1 [0 1.000 1][0 0 0][1 0 0 0 1 0 0 0 1]".to_string(),
            Problem::ShortBlock,
        ),
        (
            format!(
                "gl 1 {good_hand} {good_finger} {good_finger} [1 2 3][1 0 0 0 1 0 0 0 1][1 2 3 4 5]"
            ),
            Problem::ShortBlock,
        ),
        (
            format!("gl 1 {good_hand} {good_finger} {good_finger} {good_finger} x"),
            Problem::TrailingJunk,
        ),
        (
            format!(
                "gl 1 {good_hand} {good_finger} {good_finger} [1 nan 3][1 0 0 0 1 0 0 0 1][1 2 3 4 5 6]"
            ),
            Problem::NonFinite,
        ),
    ] {
        let bytes = format!("fr 3\r\n{line}\r\nglcal 4\r\n");
        let report = parse_gl_datagram_into(bytes.as_bytes(), &mut dg).unwrap();
        assert_eq!(
            report.first_error,
            Some(LineError {
                line: 2,
                line_type: Some(LineType::Gl),
                problem
            }),
            "{line}"
        );
        assert!(dg.hands.is_empty());
        assert_eq!(dg.calibrated_hands, Some(4));
    }
    assert_eq!(
        parse_gl_datagram(b"glcal 1\r\nfr 1\r\n"),
        Err(DatagramError::MissingFrameLine)
    );
    assert_eq!(parse_gl_datagram(b""), Err(DatagramError::Empty));
}

// ---------------------------------------------------------------------------------------------
// Robustness
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let mut frame = Frame::default();
        let _ = parse_datagram(&bytes, &mut frame);
        let _ = parse_gl_datagram(&bytes);
        let mut with_fr = b"fr 1\r\n".to_vec();
        with_fr.extend_from_slice(&bytes);
        let report = parse_datagram(&with_fr, &mut frame).unwrap();
        let lines = with_fr.split(|&b| b == b'\r' || b == b'\n').filter(|l| !l.is_empty()).count() as u32;
        prop_assert!(report.lines_rejected + report.lines_ignored < lines);
        prop_assert!(frame.markers.iter().all(|m| m.position.iter().all(|v| v.is_finite())));
    }

    #[test]
    fn structured_junk_never_panics(
        pieces in prop::collection::vec(
            prop::sample::select(vec![
                "fr", "ts", "ts2", "6d", "3d", "6dcal", "gl", "glcal", " ", "  ", "[", "]", "][",
                "] [", "0", "1", "-1", "1.5", "nan", "1e999", "\r\n", "\n", "\r", "x", "\u{e9}",
            ]),
            0..80,
        )
    ) {
        let bytes = pieces.concat();
        let mut frame = Frame::default();
        let _ = parse_datagram(bytes.as_bytes(), &mut frame);
        let _ = parse_gl_datagram(bytes.as_bytes());
        let with_fr = format!("fr 2\r\n{bytes}");
        prop_assert!(parse_datagram(with_fr.as_bytes(), &mut frame).is_ok());
        prop_assert!(parse_gl_datagram(with_fr.as_bytes()).is_ok());
    }

    #[test]
    fn a_damaged_line_does_not_affect_the_others(pos in 0usize..1000, byte in any::<u8>()) {
        // Damage one byte of the 3d line (never turning it into a line break): the other lines
        // read exactly as before.
        prop_assume!(byte != b'\r' && byte != b'\n');
        let text = FULL.as_bytes();
        let start = FULL.find("3d ").unwrap();
        let end = text.len() - 2;
        let at = start + pos % (end - start);
        let mut bytes = text.to_vec();
        bytes[at] = byte;
        let (frame, report) = parse(&bytes);
        let (good, _) = parse(text);
        prop_assert_eq!(frame.number, good.number);
        prop_assert_eq!(frame.ts, good.ts);
        prop_assert_eq!(frame.ts2, good.ts2);
        prop_assert_eq!(&frame.bodies, &good.bodies);
        prop_assert!(report.lines_rejected <= 1);
        prop_assert!(frame.markers.is_empty() || frame.markers.len() == 3);
        if report.lines_rejected == 1 {
            prop_assert!(frame.markers.is_empty());
            prop_assert_eq!(report.first_error.unwrap().line, 6);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Round trips
// ---------------------------------------------------------------------------------------------

fn arb_body() -> impl Strategy<Value = Body> {
    (
        0u32..100,
        -1.0f64..1.0,
        prop::array::uniform3(-1e5f64..1e5),
        prop::array::uniform9(-1.0f64..1.0),
    )
        .prop_map(|(id, quality, position, rotation)| Body {
            id,
            quality,
            position,
            rotation,
        })
}

fn arb_marker() -> impl Strategy<Value = Marker> {
    (
        any::<u32>(),
        0.0f64..1.0,
        prop::array::uniform3(-1e5f64..1e5),
    )
        .prop_map(|(id, quality, position)| Marker {
            id,
            quality,
            position,
        })
}

fn arb_frame() -> impl Strategy<Value = Frame> {
    (
        any::<u64>(),
        prop::option::of(0.0f64..86400.0),
        prop::option::of((any::<u64>(), 0u32..1_000_000, any::<u64>())),
        prop::option::of(any::<u32>()),
        prop::collection::vec(arb_body(), 0..6),
        prop::collection::vec(arb_marker(), 0..12),
    )
        .prop_map(
            |(number, ts, ts2, bodies_calibrated, bodies, markers)| Frame {
                number,
                ts,
                ts2: ts2.map(|(seconds, micros, latency_us)| Ts2 {
                    seconds,
                    micros,
                    latency_us,
                }),
                bodies_calibrated,
                bodies,
                markers,
            },
        )
}

fn close(a: f64, b: f64, decimals: i32) -> bool {
    (a - b).abs() <= 0.5 * 10f64.powi(-decimals) + b.abs() * 4.0 * f64::EPSILON
}

fn close_all(a: &[f64], b: &[f64], decimals: i32) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(&x, &y)| close(x, y, decimals))
}

fn arb_finger() -> impl Strategy<Value = GlFinger> {
    (
        prop::array::uniform3(-300.0f64..300.0),
        prop::array::uniform9(-1.0f64..1.0),
        prop::array::uniform6(-180.0f64..180.0),
    )
        .prop_map(|(tip, rotation, r)| GlFinger {
            tip,
            rotation,
            radius: r[0].abs(),
            outer: r[1].abs(),
            angle_outer_middle: r[2],
            middle: r[3].abs(),
            angle_middle_inner: r[4],
            inner: r[5].abs(),
        })
}

fn arb_hand() -> impl Strategy<Value = GlHand> {
    (
        0u32..10,
        prop::sample::select(vec![1.0, -1.0, 0.5]),
        any::<bool>(),
        prop::sample::select(vec![3u8, 5]),
        prop::array::uniform3(-1e4f64..1e4),
        prop::array::uniform9(-1.0f64..1.0),
        prop::array::uniform5(arb_finger()),
    )
        .prop_map(
            |(id, quality, right, finger_count, position, rotation, fingers)| GlHand {
                id,
                quality,
                right,
                finger_count,
                position,
                rotation,
                fingers,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn frame_round_trip_within_printed_precision(frame in arb_frame()) {
        let mut out = Vec::new();
        write_frame(&mut out, &frame);
        assert_emitter_rules(&out);
        let (back, report) = parse(&out);
        prop_assert_eq!(report, ParseReport::default());
        prop_assert_eq!(back.number, frame.number);
        prop_assert_eq!(back.ts2, frame.ts2);
        prop_assert_eq!(back.bodies_calibrated, frame.bodies_calibrated);
        prop_assert_eq!(back.ts.is_some(), frame.ts.is_some());
        if let (Some(a), Some(b)) = (back.ts, frame.ts) {
            prop_assert!(close(a, b, 6), "{} {}", a, b);
        }
        prop_assert_eq!(back.bodies.len(), frame.bodies.len());
        for (a, b) in back.bodies.iter().zip(&frame.bodies) {
            prop_assert_eq!(a.id, b.id);
            prop_assert!(close(a.quality, b.quality, 3));
            prop_assert!(close_all(&a.position, &b.position, 3));
            prop_assert!(close_all(&a.rotation, &b.rotation, 6));
        }
        prop_assert_eq!(back.markers.len(), frame.markers.len());
        for (a, b) in back.markers.iter().zip(&frame.markers) {
            prop_assert_eq!(a.id, b.id);
            prop_assert!(close(a.quality, b.quality, 3));
            prop_assert!(close_all(&a.position, &b.position, 3));
        }
        // Written again, the read-back frame gives the same bytes.
        let mut again = Vec::new();
        write_frame(&mut again, &back);
        prop_assert_eq!(again, out);
    }

    #[test]
    fn frame_round_trip_is_exact_on_the_printed_grid(
        k in prop::collection::vec(-100_000_000i64..100_000_000, 4),
        r in prop::collection::vec(-1_000_000i64..1_000_000, 9),
    ) {
        let position = [k[0] as f64 / 1e3, k[1] as f64 / 1e3, k[2] as f64 / 1e3];
        let mut rotation = [0.0; 9];
        for (x, &ri) in rotation.iter_mut().zip(&r) {
            *x = ri as f64 / 1e6;
        }
        let frame = Frame {
            number: 1,
            ts: Some(k[3].unsigned_abs() as f64 / 1e6),
            bodies: vec![Body { id: 3, quality: 1.0, position, rotation }],
            markers: vec![Marker { id: 1, quality: 0.5, position }],
            ..Frame::default()
        };
        let mut out = Vec::new();
        write_frame(&mut out, &frame);
        let (back, _) = parse(&out);
        prop_assert_eq!(back, frame);
    }

    #[test]
    fn gl_round_trip_within_printed_precision(
        hands in prop::collection::vec(arb_hand(), 0..4),
        number in any::<u64>(),
        ts in prop::option::of(0.0f64..86400.0),
        cal in any::<u32>(),
    ) {
        let mut out = Vec::new();
        write_gl_datagram(&mut out, number, ts, cal, &hands);
        assert_emitter_rules(&out);
        let mut back = GlDatagram::default();
        let report = parse_gl_datagram_into(&out, &mut back).unwrap();
        prop_assert!(report.is_clean());
        prop_assert_eq!(back.frame, number);
        prop_assert_eq!(back.calibrated_hands, Some(cal));
        prop_assert_eq!(back.ts.is_some(), ts.is_some());
        if let (Some(a), Some(b)) = (back.ts, ts) {
            prop_assert!(close(a, b, 6));
        }
        prop_assert_eq!(back.hands.len(), hands.len());
        for (a, b) in back.hands.iter().zip(&hands) {
            prop_assert_eq!(a.id, b.id);
            prop_assert_eq!(a.right, b.right);
            prop_assert_eq!(a.finger_count, b.finger_count);
            prop_assert!(close(a.quality, b.quality, 3));
            prop_assert!(close_all(&a.position, &b.position, 3));
            prop_assert!(close_all(&a.rotation, &b.rotation, 6));
            let n = b.finger_count as usize;
            for (fa, fb) in a.fingers[..n].iter().zip(&b.fingers[..n]) {
                prop_assert!(close_all(&fa.tip, &fb.tip, 3));
                prop_assert!(close_all(&fa.rotation, &fb.rotation, 6));
                prop_assert!(close_all(
                    &[fa.radius, fa.outer, fa.angle_outer_middle, fa.middle, fa.angle_middle_inner, fa.inner],
                    &[fb.radius, fb.outer, fb.angle_outer_middle, fb.middle, fb.angle_middle_inner, fb.inner],
                    3,
                ));
            }
            for f in &a.fingers[n..] {
                prop_assert_eq!(*f, GlFinger::default());
            }
        }
        let mut again = Vec::new();
        write_gl_datagram(&mut again, back.frame, back.ts, cal, &back.hands);
        prop_assert_eq!(again, out);
    }
}
