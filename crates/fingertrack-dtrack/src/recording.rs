//! Recording files (`.dtrack`), in two forms, told apart by their first bytes:
//!
//! - **framed** (what `--record` writes): the line [`FRAMED_MAGIC`], then per datagram a line
//!   `#datagram LEN` (LEN its length in bytes, decimal), exactly those LEN bytes as received, and
//!   a line feed. Replay hands out exactly the datagrams that arrived, whatever they hold: one
//!   without an `fr` line stays a datagram of its own, one with two `fr` lines stays one.
//!   [`write_framed_datagram`] writes a record.
//! - **plain** (older recordings, simulators, importers, `gl` outputs): datagrams one after
//!   another, each beginning with its `fr` line; split at every `fr` line.

use std::io::{self, BufRead};

/// The first line of a framed recording (with its line feed).
pub const FRAMED_MAGIC: &[u8] = b"#fingertrack-recording 1\n";

/// The start of each record's header line in a framed recording.
const RECORD_TAG: &[u8] = b"#datagram ";

/// Appends one datagram as a framed record: `#datagram LEN` LF, the bytes, LF. A recording is
/// [`FRAMED_MAGIC`] followed by such records.
pub fn write_framed_datagram(out: &mut Vec<u8>, datagram: &[u8]) {
    out.extend_from_slice(RECORD_TAG);
    out.extend_from_slice(datagram.len().to_string().as_bytes());
    out.push(b'\n');
    out.extend_from_slice(datagram);
    out.push(b'\n');
}

/// Which form the input has, once its first bytes were seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Form {
    Unknown,
    Plain,
    Framed,
}

/// Largest datagram [`RecordingReader`] hands out by default: 1 MiB.
pub const MAX_DATAGRAM_LEN: usize = 1 << 20;

/// Leading spaces (and the `fr`) of a line that may still turn out to be an `fr` line are held
/// beyond the datagram limit up to this many bytes.
const CANDIDATE_SLACK: usize = 1 << 16;

/// How far the start of the current line has been recognised as an `fr` line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cand {
    /// Only spaces so far (or nothing): still possible.
    Spaces,
    /// Spaces then `f`.
    F,
    /// Spaces then `fr`: an `fr` line if a space, a line break or the end follows.
    Fr,
    /// Not an `fr` line.
    No,
}

fn is_break(b: u8) -> bool {
    b == b'\r' || b == b'\n'
}

fn step(cand: Cand, b: u8) -> Cand {
    match (cand, b) {
        (Cand::Spaces, b' ') => Cand::Spaces,
        (Cand::Spaces, b'f') => Cand::F,
        (Cand::F, b'r') => Cand::Fr,
        _ => Cand::No,
    }
}

/// The reader's buffered bytes, reading more when it is empty (an empty slice at the end of the
/// input); a read interrupted by a signal is retried.
fn fill<R: BufRead>(r: &mut R) -> io::Result<&[u8]> {
    loop {
        match r.fill_buf() {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
            Ok([]) => return Ok(&[]),
            Ok(_) => break,
        }
    }
    // Bytes are buffered now, so this returns them without reading (the borrow checker does not
    // let the loop return its slice).
    r.fill_buf()
}

/// Reads a recording datagram by datagram, streaming with bounded memory (it never reads the
/// whole file). A framed recording (its first bytes are [`FRAMED_MAGIC`]) gives its records as
/// they are (one longer than the limit is skipped and counted in [`RecordingReader::oversized`];
/// a last record cut by the end of the file is dropped, counted in
/// [`RecordingReader::skipped_bytes`]; a broken header is an `InvalidData` error). A plain
/// recording (datagrams one after another, each beginning with its `fr` line) is split:
///
/// - A new datagram starts at every line whose first token is `fr` (leading spaces allowed, as
///   in the parser). Lines are separated by CR and LF bytes; each datagram keeps its own line
///   breaks, so the datagrams put back together are the file again (except cut parts, below).
/// - Bytes before the first `fr` line form a datagram of their own (the parser then reports
///   [`DatagramError::MissingFrameLine`](crate::DatagramError::MissingFrameLine), or
///   [`DatagramError::Empty`](crate::DatagramError::Empty) if they are only line breaks).
/// - A datagram growing beyond 1 MiB ([`MAX_DATAGRAM_LEN`], or the limit given to
///   [`RecordingReader::with_max_datagram_len`]) is cut: its complete lines within the limit are
///   handed out (a cut never splits a line, unless the first line alone is over the limit, then
///   the limit's bytes of it are handed out and the parser rejects it as too long), the rest up
///   to the next `fr` line is skipped. [`RecordingReader::oversized`] counts the datagrams cut,
///   [`RecordingReader::skipped_bytes`] the bytes dropped.
/// - Memory: the limit plus a small margin, whatever the input.
///
/// ```
/// use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
/// let file: &[u8] = b"fr 1\r\n3d 0\r\nfr 2\r\n3d 0\r\n";
/// let mut reader = RecordingReader::new(file);
/// let mut frame = Frame::default();
/// let mut numbers = Vec::new();
/// while let Some(datagram) = reader.next_datagram().unwrap() {
///     parse_datagram(datagram, &mut frame).unwrap();
///     numbers.push(frame.number);
/// }
/// assert_eq!(numbers, [1, 2]);
/// assert_eq!(reader.bytes_read(), file.len() as u64);
/// ```
pub struct RecordingReader<R: BufRead> {
    inner: R,
    split: Splitter,
    bytes_read: u64,
    form: Form,
    /// A framed record's bytes (reused).
    record: Vec<u8>,
    /// Where the current datagram is.
    current: Current,
}

/// Where [`RecordingReader::current`] finds the datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Current {
    None,
    /// In `record` (a framed recording).
    Record,
    /// The first bytes of the splitter's buffer (a plain recording).
    Split(usize),
}

impl<R: BufRead> RecordingReader<R> {
    /// A reader with the default 1 MiB datagram limit.
    pub fn new(inner: R) -> Self {
        Self::with_max_datagram_len(inner, MAX_DATAGRAM_LEN)
    }

    /// A reader that cuts datagrams longer than `max_len` bytes (at least 1).
    pub fn with_max_datagram_len(inner: R, max_len: usize) -> Self {
        RecordingReader {
            inner,
            split: Splitter::new(max_len.max(1)),
            bytes_read: 0,
            form: Form::Unknown,
            record: Vec::new(),
            current: Current::None,
        }
    }

    /// True when the input is a framed recording (known after the first [`Self::next_datagram`]).
    pub fn is_framed(&self) -> bool {
        self.form == Form::Framed
    }

    fn detect(&mut self) -> io::Result<()> {
        let chunk = fill(&mut self.inner)?;
        if chunk.is_empty() {
            // Nothing yet (an empty or growing file): decide later.
            return Ok(());
        }
        if chunk.starts_with(FRAMED_MAGIC) {
            self.inner.consume(FRAMED_MAGIC.len());
            self.bytes_read += FRAMED_MAGIC.len() as u64;
            self.form = Form::Framed;
        } else {
            self.form = Form::Plain;
        }
        Ok(())
    }

    /// Reads up to and including the next line feed into `self.record`, at most `cap` bytes;
    /// false at the end of the input (what was read so far stays in `self.record`).
    fn read_line_capped(&mut self, cap: usize) -> io::Result<bool> {
        loop {
            let chunk = fill(&mut self.inner)?;
            if chunk.is_empty() {
                return Ok(false);
            }
            let room = cap.saturating_sub(self.record.len());
            let (take, done) = match chunk.iter().take(room).position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (chunk.len().min(room), false),
            };
            self.record.extend_from_slice(&chunk[..take]);
            self.inner.consume(take);
            self.bytes_read += take as u64;
            if done {
                return Ok(true);
            }
            if self.record.len() >= cap {
                return Err(io::Error::new(io::ErrorKind::InvalidData, format!("framed recording: no record header at byte {}", self.bytes_read)));
            }
        }
    }

    /// Reads (keeping at most `keep` of them) or skips `len` bytes; the number actually there.
    fn read_exact_or_skip(&mut self, len: usize, keep: bool) -> io::Result<usize> {
        let mut got = 0;
        while got < len {
            let chunk = fill(&mut self.inner)?;
            if chunk.is_empty() {
                break;
            }
            let take = chunk.len().min(len - got);
            if keep {
                self.record.extend_from_slice(&chunk[..take]);
            }
            self.inner.consume(take);
            self.bytes_read += take as u64;
            got += take;
        }
        Ok(got)
    }

    fn next_framed(&mut self) -> io::Result<bool> {
        loop {
            self.record.clear();
            let start = self.bytes_read;
            if !self.read_line_capped(64)? {
                if self.record.is_empty() {
                    return Ok(false);
                }
                // A header cut by the end of the file (the writer was killed): dropped.
                self.split.skipped += self.record.len() as u64;
                self.record.clear();
                return Ok(false);
            }
            let header = self.record.strip_suffix(b"\n").unwrap_or(&self.record);
            let len = header
                .strip_prefix(RECORD_TAG)
                .and_then(|n| std::str::from_utf8(n).ok())
                .and_then(|n| n.parse::<usize>().ok())
                .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, format!("framed recording: bad record header at byte {start}")))?;
            self.record.clear();
            let keep = len <= self.split.limit;
            let got = self.read_exact_or_skip(len, keep)?;
            if got < len {
                // The last record, cut by the end of the file: dropped.
                self.split.skipped += got as u64;
                self.record.clear();
                return Ok(false);
            }
            let mut lf = [0u8; 1];
            let end = self.read_exact_or_skip_into(&mut lf)?;
            if end == 1 && lf[0] != b'\n' {
                return Err(io::Error::new(io::ErrorKind::InvalidData, format!("framed recording: record at byte {start} does not end where its length says")));
            }
            if !keep {
                self.split.oversized += 1;
                self.split.skipped += len as u64;
                continue;
            }
            self.current = Current::Record;
            return Ok(true);
        }
    }

    fn read_exact_or_skip_into(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let mut got = 0;
        while got < out.len() {
            let chunk = fill(&mut self.inner)?;
            if chunk.is_empty() {
                break;
            }
            let take = chunk.len().min(out.len() - got);
            out[got..got + take].copy_from_slice(&chunk[..take]);
            self.inner.consume(take);
            self.bytes_read += take as u64;
            got += take;
        }
        Ok(got)
    }

    /// The next datagram, `None` at the end of the input. The slice is valid until the next call.
    ///
    /// An I/O error is returned as is (`Interrupted` is retried); the reader keeps its state,
    /// so calling again after a transient error goes on where it stopped. After `None`, a later
    /// call reads on if the underlying reader has more data (a growing file).
    pub fn next_datagram(&mut self) -> io::Result<Option<&[u8]>> {
        Ok(if self.advance()? { Some(self.current()) } else { None })
    }

    /// Moves to the next datagram ([`Self::current`]); false at the end of the input. The same
    /// rules as [`Self::next_datagram`]; between the two calls the reader's counters
    /// ([`Self::oversized`]) can be read.
    pub fn advance(&mut self) -> io::Result<bool> {
        if self.form == Form::Unknown {
            self.detect()?;
        }
        match self.form {
            Form::Framed => return self.next_framed(),
            Form::Unknown => return Ok(false),
            Form::Plain => {}
        }
        self.split.begin();
        loop {
            let chunk = fill(&mut self.inner)?;
            if chunk.is_empty() {
                return Ok(match self.split.finish() {
                    Some(n) => {
                        self.current = Current::Split(n);
                        true
                    }
                    None => false,
                });
            }
            let (used, ready) = self.split.feed(chunk);
            self.inner.consume(used);
            self.bytes_read += used as u64;
            if let Some(n) = ready {
                self.current = Current::Split(n);
                return Ok(true);
            }
        }
    }

    /// The datagram the last successful [`Self::advance`] moved to (empty before the first).
    pub fn current(&self) -> &[u8] {
        match self.current {
            Current::None => &[],
            Current::Record => &self.record,
            Current::Split(n) => &self.split.buf[..n],
        }
    }

    /// Number of datagrams that were cut because they grew beyond the limit.
    pub fn oversized(&self) -> u64 {
        self.split.oversized
    }

    /// Bytes dropped from cut datagrams.
    pub fn skipped_bytes(&self) -> u64 {
        self.split.skipped
    }

    /// Bytes consumed from the underlying reader so far.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// The datagram size limit in bytes.
    pub fn max_datagram_len(&self) -> usize {
        self.split.limit
    }

    /// The underlying reader (bytes it buffered but this reader has not consumed stay in it).
    pub fn into_inner(self) -> R {
        self.inner
    }
}

/// The splitting state machine, independent of the reader.
struct Splitter {
    /// The datagram being assembled; in skipping mode only the prefix of a possible `fr` line.
    buf: Vec<u8>,
    /// Bytes at the front of `buf` handed out by the last call, dropped on the next.
    returned: usize,
    cand: Cand,
    /// Index in `buf` where the current line begins (meaningful while `cand != No`).
    cand_start: usize,
    /// Index in `buf` just after its last line-break byte (0: none).
    last_break_end: usize,
    /// Skipping the rest of a cut datagram.
    skipping: bool,
    limit: usize,
    oversized: u64,
    skipped: u64,
}

impl Splitter {
    fn new(limit: usize) -> Self {
        Splitter {
            buf: Vec::new(),
            returned: 0,
            cand: Cand::Spaces,
            cand_start: 0,
            last_break_end: 0,
            skipping: false,
            limit,
            oversized: 0,
            skipped: 0,
        }
    }

    /// Drop what the last call handed out.
    fn begin(&mut self) {
        let r = self.returned;
        if r > 0 {
            self.returned = 0;
            let len = self.buf.len();
            self.buf.copy_within(r.., 0);
            self.buf.truncate(len - r);
            self.cand_start = self.cand_start.saturating_sub(r);
            self.last_break_end = self.last_break_end.saturating_sub(r);
        }
    }

    fn hand_out(&mut self, n: usize) -> usize {
        self.returned = n;
        n
    }

    /// Drop the candidate prefix held in `buf` while skipping, plus `extra` bytes.
    fn drop_candidate(&mut self, extra: u64, next: Cand) {
        self.skipped += self.buf.len() as u64 + extra;
        self.buf.clear();
        self.cand = next;
        self.cand_start = 0;
        self.last_break_end = 0;
    }

    /// Cut the datagram in `buf` because it would grow beyond the limit; returns the length to
    /// hand out.
    fn cut(&mut self) -> usize {
        self.oversized += 1;
        let keep = if self.last_break_end > 0 {
            self.last_break_end
        } else {
            self.buf.len().min(self.limit)
        };
        if !(self.cand != Cand::No && self.cand_start == keep) {
            // The bytes after `keep` are a partial line: dropped.
            self.skipped += (self.buf.len() - keep) as u64;
            self.buf.truncate(keep);
            self.cand = Cand::No;
        }
        // Otherwise they are the beginning of a line that may be the next `fr` line: kept.
        self.skipping = true;
        self.hand_out(keep)
    }

    /// Process bytes of `chunk`; returns how many were consumed and, if a datagram is complete,
    /// its length at the front of `buf`.
    fn feed(&mut self, chunk: &[u8]) -> (usize, Option<usize>) {
        let mut i = 0;
        while let Some(&b) = chunk.get(i) {
            if self.skipping {
                if self.cand == Cand::Fr && (b == b' ' || is_break(b)) {
                    // The next datagram's `fr` line: assemble again, from the held prefix.
                    self.skipping = false;
                    continue;
                }
                if is_break(b) {
                    self.drop_candidate(1, Cand::Spaces);
                    i += 1;
                    continue;
                }
                let next = step(self.cand, b);
                if next == Cand::No {
                    self.drop_candidate(1, Cand::No);
                    i += 1;
                    // Skip the rest of the line at once.
                    let rest = &chunk[i..];
                    let run = rest.iter().position(|&c| is_break(c)).unwrap_or(rest.len());
                    self.skipped += run as u64;
                    i += run;
                } else if self.buf.len() >= self.limit.saturating_add(CANDIDATE_SLACK) {
                    self.drop_candidate(1, Cand::No);
                    i += 1;
                } else {
                    self.buf.push(b);
                    self.cand = next;
                    i += 1;
                }
                continue;
            }

            if self.cand == Cand::Fr && (b == b' ' || is_break(b)) {
                if self.cand_start > 0 {
                    // An `fr` line after other lines: the datagram ends before it. `b` is
                    // processed again on the next call, as part of the new datagram.
                    let n = self.cand_start;
                    return (i, Some(self.hand_out(n)));
                }
                // The `fr` line that begins this datagram.
                self.cand = Cand::No;
            }

            if self.cand == Cand::No && !is_break(b) {
                // Inside a line that is not an `fr` line: copy up to the line's end at once.
                let rest = &chunk[i..];
                let run = rest.iter().position(|&c| is_break(c)).unwrap_or(rest.len());
                let room = self.limit.saturating_sub(self.buf.len());
                let take = run.min(room);
                self.buf.extend_from_slice(&rest[..take]);
                i += take;
                if take < run {
                    return (i, Some(self.cut()));
                }
                continue;
            }

            let next = if is_break(b) {
                Cand::Spaces
            } else {
                step(self.cand, b)
            };
            let limit = if next != Cand::No && !is_break(b) {
                self.limit.saturating_add(CANDIDATE_SLACK)
            } else {
                self.limit
            };
            if self.buf.len() >= limit {
                return (i, Some(self.cut()));
            }
            self.buf.push(b);
            i += 1;
            self.cand = next;
            if is_break(b) {
                self.cand_start = self.buf.len();
                self.last_break_end = self.buf.len();
            }
        }
        (i, None)
    }

    /// End of the input: the last datagram, if any.
    fn finish(&mut self) -> Option<usize> {
        if self.skipping {
            if self.cand != Cand::Fr {
                self.drop_candidate(0, self.cand);
                return None;
            }
            // A last line consisting of `fr` alone: a datagram of its own, held in `buf`.
            self.skipping = false;
        }
        if self.cand == Cand::Fr && self.cand_start > 0 {
            let n = self.cand_start;
            return Some(self.hand_out(n));
        }
        if self.buf.len() > self.limit {
            // Only possible through a held candidate prefix that was not an `fr` line.
            return Some(self.cut());
        }
        if self.buf.is_empty() {
            return None;
        }
        let n = self.buf.len();
        Some(self.hand_out(n))
    }
}

#[cfg(test)]
mod framed_tests {
    use super::*;

    fn read_all(bytes: &[u8]) -> (Vec<Vec<u8>>, u64, u64) {
        let mut r = RecordingReader::with_max_datagram_len(bytes, 64);
        let mut v = Vec::new();
        while let Some(d) = r.next_datagram().unwrap() {
            v.push(d.to_vec());
        }
        (v, r.oversized(), r.skipped_bytes())
    }

    #[test]
    fn framed_records_come_back_exactly() {
        let datagrams: [&[u8]; 5] = [b"fr 1\r\n3d 0\r\n", b"3d 0\r\n", b"fr 2\r\nfr 3\r\n", b"", b"fr 4"];
        let mut file = FRAMED_MAGIC.to_vec();
        for d in datagrams {
            write_framed_datagram(&mut file, d);
        }
        let (got, oversized, skipped) = read_all(&file);
        assert_eq!(got, datagrams.iter().map(|d| d.to_vec()).collect::<Vec<_>>());
        assert_eq!((oversized, skipped), (0, 0));
        // Too long: skipped and counted; a record cut by the end: dropped.
        let mut file = FRAMED_MAGIC.to_vec();
        write_framed_datagram(&mut file, &[b'x'; 100]);
        write_framed_datagram(&mut file, b"fr 5\r\n");
        write_framed_datagram(&mut file, b"fr 6\r\n3d 0\r\n");
        file.truncate(file.len() - 5);
        let (got, oversized, skipped) = read_all(&file);
        assert_eq!(got, vec![b"fr 5\r\n".to_vec()]);
        assert_eq!(oversized, 1);
        assert_eq!(skipped, 100 + 8);
        // A broken header is an error, not a guess.
        let mut file = FRAMED_MAGIC.to_vec();
        file.extend_from_slice(b"#datagram x\nfr 1\n");
        let mut r = RecordingReader::new(&file[..]);
        assert_eq!(r.next_datagram().unwrap_err().kind(), io::ErrorKind::InvalidData);
    }

    #[test]
    fn plain_recordings_are_still_split() {
        let (got, _, _) = read_all(b"fr 1\r\n3d 0\r\nfr 2\r\n");
        assert_eq!(got, vec![b"fr 1\r\n3d 0\r\n".to_vec(), b"fr 2\r\n".to_vec()]);
    }
}
