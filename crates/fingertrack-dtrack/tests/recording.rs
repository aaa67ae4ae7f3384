//! Recording files: splitting into datagrams, oversized datagrams, tiny reads.

use std::io::{BufReader, Read};

use fingertrack_dtrack::{DatagramError, Frame, MAX_DATAGRAM_LEN, RecordingReader, parse_datagram};
use proptest::prelude::*;

/// Every datagram of a reader, owned, plus the reader's counters at the end.
fn split<R: std::io::BufRead>(mut reader: RecordingReader<R>) -> (Vec<Vec<u8>>, u64, u64, u64) {
    let mut out = Vec::new();
    while let Some(d) = reader.next_datagram().expect("in-memory reads do not fail") {
        out.push(d.to_vec());
    }
    // Stays at the end.
    assert!(reader.next_datagram().unwrap().is_none());
    (
        out,
        reader.oversized(),
        reader.skipped_bytes(),
        reader.bytes_read(),
    )
}

fn is_break(b: u8) -> bool {
    b == b'\r' || b == b'\n'
}

/// Reference splitter, written independently of the reader's state machine: whole input in
/// memory, a datagram boundary at every line start (start of input or just after a CR or LF)
/// where the line is ` *fr` followed by a space, a line break or the end; a piece longer than
/// `limit` keeps its bytes up to the last line break within the first `limit` bytes (or the
/// first `limit` bytes if there is none) and counts as oversized.
fn reference(input: &[u8], limit: usize) -> (Vec<Vec<u8>>, u64, u64) {
    let is_fr_start = |p: usize| {
        if p > 0 && !is_break(input[p - 1]) {
            return false;
        }
        let mut q = p;
        while q < input.len() && input[q] == b' ' {
            q += 1;
        }
        input[q..].starts_with(b"fr")
            && match input.get(q + 2) {
                None => true,
                Some(&b) => b == b' ' || is_break(b),
            }
    };
    let mut starts: Vec<usize> = (1..input.len()).filter(|&p| is_fr_start(p)).collect();
    starts.insert(0, 0);
    starts.push(input.len());
    let mut pieces = Vec::new();
    let (mut oversized, mut skipped) = (0, 0);
    for w in starts.windows(2) {
        let piece = &input[w[0]..w[1]];
        if piece.is_empty() {
            continue;
        }
        if piece.len() <= limit {
            pieces.push(piece.to_vec());
        } else {
            oversized += 1;
            let keep = (1..=limit)
                .rev()
                .find(|&p| is_break(piece[p - 1]))
                .unwrap_or(limit);
            skipped += (piece.len() - keep) as u64;
            pieces.push(piece[..keep].to_vec());
        }
    }
    (pieces, oversized, skipped)
}

fn marker_line(i: usize) -> String {
    format!(
        "3d 1 [{} 1.000][1.000 2.000 {}.000]\r\n",
        i % 1000 + 1,
        i % 997
    )
}

#[test]
fn splits_a_recording_exactly() {
    let d1 = "fr 1\r\nts 0.010000\r\n6d 0\r\n3d 0\r\n";
    let d2 = "fr 2\r\n6d 0\r\n3d 1 [1 1.000][1.000 2.000 3.000]\r\n";
    let d4 = "fr 4\r\n3d 0\r\n";
    let d5 = "  fr 5\n3d 0\n"; // LF only, leading spaces
    let d6 = "fr 6\r\nframe 7\r\nfr6 x\r\n f r 8\r\n"; // no new datagram in those lines
    let d7 = "fr 7"; // no final break
    let file = format!("{d1}{d2}{d4}{d5}{d6}{d7}");
    let (got, oversized, skipped, read) = split(RecordingReader::new(file.as_bytes()));
    assert_eq!(got, [d1, d2, d4, d5, d6, d7].map(|s| s.as_bytes().to_vec()));
    assert_eq!((oversized, skipped, read), (0, 0, file.len() as u64));
    let numbers: Vec<u64> = got
        .iter()
        .map(|d| {
            let mut f = Frame::default();
            parse_datagram(d, &mut f).unwrap();
            f.number
        })
        .collect();
    assert_eq!(numbers, [1, 2, 4, 5, 6, 7]);
}

#[test]
fn leading_junk_and_oversized_datagrams() {
    let junk = "DTrack recording, started 12:00\r\n";
    let d1 = "fr 1\r\n6d 0\r\n3d 0\r\n";
    let mut big = String::from("fr 2\r\nts 0.020000\r\n");
    let mut i = 0;
    while big.len() < MAX_DATAGRAM_LEN + MAX_DATAGRAM_LEN / 2 {
        big.push_str(&marker_line(i));
        i += 1;
    }
    let d3 = "fr 3\r\n6d 0\r\n3d 0\r\n";
    let file = format!("{junk}{d1}{big}{d3}");

    // Expected cut, computed here: complete lines within the first MiB.
    let keep = big.as_bytes()[..MAX_DATAGRAM_LEN]
        .iter()
        .rposition(|&b| is_break(b))
        .unwrap()
        + 1;

    for capacity in [7, 8192] {
        let reader = RecordingReader::new(BufReader::with_capacity(capacity, file.as_bytes()));
        let (got, oversized, skipped, read) = split(reader);
        assert_eq!(got.len(), 4, "capacity {capacity}");
        assert_eq!(got[0], junk.as_bytes());
        assert_eq!(got[1], d1.as_bytes());
        assert_eq!(got[2], big.as_bytes()[..keep]);
        assert_eq!(got[3], d3.as_bytes());
        assert_eq!(oversized, 1);
        assert_eq!(skipped, (big.len() - keep) as u64);
        assert_eq!(read, file.len() as u64);

        let mut frame = Frame::default();
        assert_eq!(
            parse_datagram(&got[0], &mut frame),
            Err(DatagramError::MissingFrameLine)
        );
        // The cut datagram has complete lines only: every line parses.
        let report = parse_datagram(&got[2], &mut frame).unwrap();
        assert!(report.is_clean());
        assert_eq!(frame.number, 2);
        assert_eq!(frame.ts, Some(0.02));
        parse_datagram(&got[3], &mut frame).unwrap();
        assert_eq!(frame.number, 3);
    }
}

#[test]
fn a_datagram_of_exactly_the_limit_is_not_cut() {
    let mut d1 = String::from("fr 1\r\n");
    let mut i = 0;
    while d1.len() + marker_line(i).len() + 2 <= MAX_DATAGRAM_LEN {
        d1.push_str(&marker_line(i));
        i += 1;
    }
    let pad = MAX_DATAGRAM_LEN - d1.len() - 2;
    d1.push_str(&" ".repeat(pad));
    d1.push_str("\r\n");
    assert_eq!(d1.len(), MAX_DATAGRAM_LEN);
    let d2 = "fr 2\r\n";
    let file = format!("{d1}{d2}");
    let (got, oversized, _, _) = split(RecordingReader::new(BufReader::with_capacity(
        7,
        file.as_bytes(),
    )));
    assert_eq!(got, [d1.as_bytes(), d2.as_bytes()]);
    assert_eq!(oversized, 0);

    // One byte more and it is cut.
    let d1b = d1.replacen("fr 1\r\n", "fr 1 \r\n", 1);
    let file = format!("{d1b}{d2}");
    let (got, oversized, skipped, _) = split(RecordingReader::new(file.as_bytes()));
    // The limit falls between the last CR and its LF: everything up to the CR is kept.
    assert_eq!(oversized, 1);
    assert_eq!(got[0], d1b.as_bytes()[..MAX_DATAGRAM_LEN]);
    assert_eq!(skipped, 1);
    assert_eq!(got[1], d2.as_bytes());
}

#[test]
fn streams_a_huge_datagram_with_bounded_memory() {
    // 8 MiB of one line: never held in memory, the limit's worth handed out.
    let head: &[u8] = b"fr 1\r\n";
    let huge = std::io::repeat(b'x').take(8 << 20);
    let tail: &[u8] = b"\r\nfr 2\r\n3d 0\r\n";
    let source = head.chain(huge).chain(tail);
    let mut reader = RecordingReader::new(BufReader::with_capacity(4096, source));
    let first = reader.next_datagram().unwrap().unwrap().to_vec();
    assert_eq!(first, head);
    let second = reader.next_datagram().unwrap().unwrap().to_vec();
    assert_eq!(second, b"fr 2\r\n3d 0\r\n");
    assert!(reader.next_datagram().unwrap().is_none());
    assert_eq!(reader.oversized(), 1);
    assert_eq!(reader.skipped_bytes(), (8 << 20) + 2);

    // A single line over the limit from the start: the limit's bytes of it.
    let source = (&b"fr 1 "[..]).chain(std::io::repeat(b'7').take(3 << 20));
    let mut reader = RecordingReader::new(BufReader::new(source));
    let first = reader.next_datagram().unwrap().unwrap();
    assert_eq!(first.len(), MAX_DATAGRAM_LEN);
    let mut frame = Frame::default();
    assert!(parse_datagram(first, &mut frame).is_err());
    assert!(reader.next_datagram().unwrap().is_none());
}

#[test]
fn small_limit_and_edge_lines() {
    let file = b"fr 1\r\n3d 0\r\nfr\r\nfr 2\r\n".to_vec();
    let (got, ..) = split(RecordingReader::new(&file[..]));
    assert_eq!(got, [&b"fr 1\r\n3d 0\r\n"[..], b"fr\r\n", b"fr 2\r\n"]);
    let (got, ..) = split(RecordingReader::new(&b"fr 1\r\nfr"[..]));
    assert_eq!(got, [&b"fr 1\r\n"[..], b"fr"]);
    let (got, ..) = split(RecordingReader::new(&b""[..]));
    assert!(got.is_empty());
    let (got, ..) = split(RecordingReader::new(&b"\r\n\r\nfr 1\r\n"[..]));
    assert_eq!(got, [&b"\r\n\r\n"[..], b"fr 1\r\n"]);

    let reader = RecordingReader::with_max_datagram_len(&b"fr 1\r\n3d 0\r\nfr 2\r\n"[..], 8);
    assert_eq!(reader.max_datagram_len(), 8);
    let (got, oversized, skipped, _) = split(reader);
    assert_eq!(got, [&b"fr 1\r\n"[..], b"fr 2\r\n"]);
    assert_eq!((oversized, skipped), (1, 6));
}

#[test]
fn io_errors_are_passed_on_and_reading_resumes() {
    struct Flaky<'a> {
        data: &'a [u8],
        pos: usize,
        calls: usize,
    }
    impl Read for Flaky<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.calls += 1;
            match self.calls % 3 {
                0 => Err(std::io::Error::new(
                    std::io::ErrorKind::Interrupted,
                    "again",
                )),
                1 if self.calls > 1 => Err(std::io::Error::other("flaky")),
                _ => {
                    let n = buf.len().min(3).min(self.data.len() - self.pos);
                    buf[..n].copy_from_slice(&self.data[self.pos..self.pos + n]);
                    self.pos += n;
                    Ok(n)
                }
            }
        }
    }
    let data = b"fr 1\r\n3d 0\r\nfr 2\r\n6d 0\r\n";
    let flaky = Flaky {
        data,
        pos: 0,
        calls: 0,
    };
    let mut reader = RecordingReader::new(BufReader::with_capacity(2, flaky));
    let mut got = Vec::new();
    let mut errors = 0;
    loop {
        match reader.next_datagram() {
            Ok(Some(d)) => got.push(d.to_vec()),
            Ok(None) => break,
            Err(e) => {
                assert_eq!(e.to_string(), "flaky");
                errors += 1;
                assert!(errors < 100);
            }
        }
    }
    assert!(errors > 0);
    assert_eq!(got, [&b"fr 1\r\n3d 0\r\n"[..], b"fr 2\r\n6d 0\r\n"]);
}

fn arb_recording() -> impl Strategy<Value = Vec<u8>> {
    let piece = prop::sample::select(vec![
        "fr 1",
        "fr 22",
        "fr",
        " fr 3",
        "  fr",
        "frame 4",
        "fr\t5",
        "f",
        "r",
        "fr6",
        "ff r",
        "6d 0",
        "3d 1 [1 1.000][1.000 2.000 3.000]",
        "junk",
        "  ",
        " ",
        "xxxxxxxxxxxxxxxxxxxx",
        "\u{e9}",
    ]);
    let sep = prop::sample::select(vec!["\r\n", "\n", "\r", "\r\r\n", "\n\n", "", " "]);
    prop::collection::vec((piece, sep), 0..40).prop_map(|v| {
        v.into_iter()
            .flat_map(|(p, s)| [p, s])
            .collect::<String>()
            .into_bytes()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn matches_the_reference_splitter(
        input in arb_recording(),
        capacity in 1usize..16,
        limit in prop::sample::select(vec![1usize, 2, 5, 9, 16, 40, 100, 1 << 20]),
    ) {
        let reader = RecordingReader::with_max_datagram_len(BufReader::with_capacity(capacity, &input[..]), limit);
        let (got, oversized, skipped, read) = split(reader);
        let (expected, exp_oversized, exp_skipped) = reference(&input, limit);
        prop_assert_eq!(&got, &expected);
        prop_assert_eq!(oversized, exp_oversized);
        prop_assert_eq!(skipped, exp_skipped);
        prop_assert_eq!(read, input.len() as u64);
        if oversized == 0 {
            prop_assert_eq!(got.concat(), input);
        }
    }

    #[test]
    fn arbitrary_bytes_split_without_loss(
        input in prop::collection::vec(prop::sample::select(b"fr \r\n3dx[]".to_vec()), 0..300),
        capacity in 1usize..10,
    ) {
        let (got, oversized, _, read) = split(RecordingReader::new(BufReader::with_capacity(capacity, &input[..])));
        prop_assert_eq!(oversized, 0);
        prop_assert_eq!(read, input.len() as u64);
        prop_assert_eq!(got.concat(), input.clone());
        let (expected, _, _) = reference(&input, MAX_DATAGRAM_LEN);
        prop_assert_eq!(got, expected);
    }
}

#[test]
fn an_unbounded_limit_does_not_overflow() {
    let reader = RecordingReader::with_max_datagram_len(&b"fr 1\r\n  fr 2\r\n"[..], usize::MAX);
    let (got, ..) = split(reader);
    assert_eq!(got, [&b"fr 1\r\n"[..], b"  fr 2\r\n"]);
}
