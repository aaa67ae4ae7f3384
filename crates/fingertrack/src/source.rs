//! Frame sources: recordings (`.dtrack` files, the one recording reader of every command); live
//! UDP input is in [`crate::live`]. Every datagram is parsed into a reused frame; what does not
//! parse is counted by reason and the first few problems are reported on stderr. A datagram cut
//! because it was longer than the largest accepted is counted the same way whatever its source
//! ([`SourceStats::count_oversized`]).

use crate::{CliError, Result};
use crate::signal::StopFlag;
use fingertrack_dtrack::{DatagramError, Frame, MAX_DATAGRAM_LEN, RecordingReader, parse_datagram};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::sync::atomic::Ordering;
use std::path::Path;

/// How many individual problems are printed before only counting them.
const MAX_WARNINGS: u64 = 10;

/// Counters of what a source read and rejected.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceStats {
    pub datagrams: u64,
    pub datagrams_rejected: u64,
    pub lines_rejected: u64,
    pub oversized: u64,
    /// The frame counter's view of the stream (what went missing on the way, outliers, restarts).
    pub counter: FrameCounter,
    /// Datagrams the kernel dropped on the input socket (receive buffer full); `None` where the
    /// platform does not say (or the input is a file).
    pub kernel_drops: Option<u64>,
    /// True for a live socket whose kernel drops cannot be read on this platform.
    pub kernel_drops_unknown: bool,
    /// Reason → count, over rejected datagrams and lines.
    pub reasons: BTreeMap<String, u64>,
    warnings: u64,
}

impl SourceStats {
    fn warn(&mut self, what: String) {
        self.warnings += 1;
        if self.warnings <= MAX_WARNINGS {
            eprintln!("warning: {what}");
        } else if self.warnings == MAX_WARNINGS + 1 {
            eprintln!("warning: more input problems; only counting them from now on (see the summary)");
        }
    }

    /// Parses one datagram into `frame`, counting it and, when it or some of its lines do not
    /// parse, the problem by reason (the first few are printed, naming `source`). Returns false
    /// when the datagram is unusable (no `fr` line): it is skipped and the stream goes on.
    pub fn parse(&mut self, source: &str, datagram: &[u8], frame: &mut Frame) -> bool {
        self.datagrams += 1;
        let index = self.datagrams;
        match parse_datagram(datagram, frame) {
            Ok(report) => {
                if report.lines_rejected > 0 {
                    self.lines_rejected += u64::from(report.lines_rejected);
                    if let Some(e) = report.first_error {
                        *self.reasons.entry(format!("line: {}", e.problem.as_str())).or_default() += u64::from(report.lines_rejected);
                        self.warn(format!("{source}: datagram {index} (fr {}): {e}; line skipped", frame.number));
                    }
                }
                true
            }
            Err(e) => {
                self.datagrams_rejected += 1;
                let reason = match e {
                    DatagramError::BadFrameLine(p) => format!("datagram: bad fr line ({})", p.as_str()),
                    other => format!("datagram: {other}"),
                };
                *self.reasons.entry(reason).or_default() += 1;
                self.warn(format!("{source}: datagram {index}: {e}; datagram skipped"));
                false
            }
        }
    }

    /// Counts a datagram that was cut because it was longer than the largest accepted.
    pub fn count_oversized(&mut self, source: &str, len: usize) {
        self.oversized += 1;
        *self.reasons.entry("datagram: oversized (cut)".to_string()).or_default() += 1;
        self.warn(format!("{source}: a datagram of {len} bytes or more was cut; its tail is lost"));
    }

    /// What was lost before parsing, for the status line and the summary (the same words):
    /// kernel drops and the frame counter's gaps, outliers and restarts.
    pub fn losses(&self) -> String {
        let mut s = String::new();
        match self.kernel_drops {
            Some(k) => s += &format!(", {k} dropped by the kernel"),
            None if self.kernel_drops_unknown => s += ", kernel drops not available on this platform",
            None => {}
        }
        let c = &self.counter;
        s += &format!(", {} frames missing in the counter", c.missing);
        if c.outliers > 0 || c.restarts > 0 {
            s += &format!(", {} counter outliers skipped, {} counter restarts", c.outliers, c.restarts);
        }
        s
    }

    /// One line per kind of problem, for the end summary.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} datagrams read, {} rejected, {} lines rejected",
            self.datagrams, self.datagrams_rejected, self.lines_rejected
        );
        if self.oversized > 0 {
            s += &format!(", {} oversized datagrams cut", self.oversized);
        }
        s += &self.losses();
        for (reason, n) in &self.reasons {
            s += &format!("\n  {n:>8} × {reason}");
        }
        s
    }
}

/// A file that fails to read once `stop` is set, so that Ctrl-C ends even a read that would
/// never find the end of a datagram (`--input /dev/zero`).
struct Stoppable {
    inner: File,
    stop: Option<StopFlag>,
}

impl Read for Stoppable {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(std::io::Error::other("stopped (signal)"));
        }
        self.inner.read(buf)
    }
}

/// A recording file read datagram by datagram, with bounded memory.
pub struct RecordingSource {
    reader: RecordingReader<BufReader<Stoppable>>,
    pub stats: SourceStats,
    pub total_bytes: u64,
    name: String,
}

/// The next datagram of `reader`; a datagram the reader cut (over its size limit, or skipped in
/// a framed recording) is counted in `stats` as it is passed.
fn next_counted<'a>(reader: &'a mut RecordingReader<BufReader<Stoppable>>, name: &str, stats: &mut SourceStats) -> Result<Option<&'a [u8]>> {
    let before = reader.oversized();
    let more = reader.advance().map_err(|e| CliError(format!("reading {name}: {e}")))?;
    for _ in before..reader.oversized() {
        stats.count_oversized(name, MAX_DATAGRAM_LEN);
    }
    Ok(more.then(|| reader.current()))
}

impl RecordingSource {
    pub fn open(path: &Path) -> Result<RecordingSource> {
        RecordingSource::open_with(path, None)
    }

    /// A recording whose reads fail once `stop` is set (Ctrl-C).
    pub fn open_stoppable(path: &Path, stop: StopFlag) -> Result<RecordingSource> {
        RecordingSource::open_with(path, Some(stop))
    }

    fn open_with(path: &Path, stop: Option<StopFlag>) -> Result<RecordingSource> {
        let file = File::open(path).map_err(|e| CliError(format!("cannot open recording {}: {e}", path.display())))?;
        let total_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        Ok(RecordingSource {
            reader: RecordingReader::new(BufReader::with_capacity(1 << 16, Stoppable { inner: file, stop })),
            stats: SourceStats::default(),
            total_bytes,
            name: path.display().to_string(),
        })
    }

    pub fn bytes_read(&self) -> u64 {
        self.reader.bytes_read()
    }

    /// The file's name, for messages.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The next datagram, unparsed, `None` at the end; what the reader cut is counted in `stats`
    /// (the caller's, which also parses it).
    pub fn next_datagram(&mut self, stats: &mut SourceStats) -> Result<Option<&[u8]>> {
        next_counted(&mut self.reader, &self.name, stats)
    }

    /// Reads the next usable frame into `frame`; `Ok(false)` at the end of the recording.
    pub fn next_frame(&mut self, frame: &mut Frame) -> Result<bool> {
        loop {
            let Some(datagram) = next_counted(&mut self.reader, &self.name, &mut self.stats)? else {
                return Ok(false);
            };
            if self.stats.parse(&self.name, datagram, frame) {
                return Ok(true);
            }
        }
    }
}

/// Reads every usable frame of a (small) recording into memory.
pub fn read_all(path: &Path) -> Result<(Vec<Frame>, SourceStats)> {
    let mut src = RecordingSource::open(path)?;
    let mut frames = Vec::new();
    let mut frame = Frame::default();
    while src.next_frame(&mut frame)? {
        frames.push(frame.clone());
    }
    Ok((frames, src.stats))
}

/// A frame counter that jumps more than this many frames (either way) is suspect: an outlier if
/// the next frame goes on from before, a restart if it goes on from the jump.
pub const COUNTER_JUMP: u64 = 1000;

/// What [`FrameCounter::check`] says about a frame number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counter {
    /// The stream goes on: track the frame.
    Next,
    /// A far jump: hold the frame until the next one shows whether it was an outlier.
    Hold,
    /// The held frame started a new sequence (the counter restarted): track it, then this one.
    Restarted,
}

/// Watches the frame counter: frames missing in the sequence (lost on the way), far jumps that
/// happen once (outliers: counted, their datagram not tracked, the tracks kept) and jumps that
/// persist (the new sequence is followed: backwards a restart of the tracking system, ahead an
/// outage whose frames count as missing). The usual step is
/// the smallest positive one seen (a system sending every 2nd frame has step 2).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FrameCounter {
    last: Option<u64>,
    step: Option<u64>,
    held: Option<u64>,
    /// Frames missing in the counter's sequence.
    pub missing: u64,
    /// Far jumps that did not persist (their frames skipped).
    pub outliers: u64,
    /// Backward jumps that persisted (the tracking system restarted its counter). A far jump
    /// ahead that persists counts its frames as missing.
    pub restarts: u64,
}

/// What [`FrameGate::check`] says to do with a frame just parsed.
#[derive(Debug)]
pub enum Admit {
    /// Use the frame now.
    Now,
    /// A far jump of the counter: the frame is held; use nothing now.
    Held,
    /// The held frame began a new sequence (a restart, or the end of an outage): use it (with
    /// its arrival), then the frame.
    Restart(Frame, std::time::Instant),
}

/// The frame-counter check in front of every consumer of live frames (tracking, calibration): a
/// frame whose counter jumped far is held until the next one shows whether it was an outlier
/// (then it is never used, and counted) or a restart (then both are used, in order).
#[derive(Debug, Default)]
pub struct FrameGate {
    held: Option<(Frame, std::time::Instant)>,
}

impl FrameGate {
    /// Judges `frame` (arrived at `arrival`) with `counter`.
    pub fn check(&mut self, counter: &mut FrameCounter, frame: &Frame, arrival: std::time::Instant) -> Admit {
        match counter.check(frame.number) {
            Counter::Next => {
                self.held = None;
                Admit::Now
            }
            Counter::Hold => {
                match &mut self.held {
                    Some((f, t)) => {
                        f.clone_from(frame);
                        *t = arrival;
                    }
                    None => self.held = Some((frame.clone(), arrival)),
                }
                Admit::Held
            }
            Counter::Restarted => match self.held.take() {
                Some((f, t)) => Admit::Restart(f, t),
                None => Admit::Now,
            },
        }
    }
}

impl FrameCounter {
    /// Judges the next frame number.
    pub fn check(&mut self, n: u64) -> Counter {
        let Some(last) = self.last else {
            self.last = Some(n);
            return Counter::Next;
        };
        if let Some(h) = self.held.take() {
            if n > h && n - h <= COUNTER_JUMP {
                if h > last {
                    // Far ahead and going on from there: that many frames were lost on the way.
                    self.count_gap(h - last);
                } else {
                    self.restarts += 1;
                }
                self.last = Some(n);
                self.count_gap(n - h);
                return Counter::Restarted;
            }
            self.outliers += 1;
        }
        if n >= last && n - last <= COUNTER_JUMP {
            if n > last {
                self.count_gap(n - last);
            }
            self.last = Some(n);
            Counter::Next
        } else {
            self.held = Some(n);
            Counter::Hold
        }
    }

    fn count_gap(&mut self, d: u64) {
        let step = *self.step.get_or_insert(d);
        let step = step.min(d);
        self.step = Some(step);
        self.missing += (d / step).saturating_sub(1);
    }

    /// The end of the stream: a frame still held counts as an outlier.
    pub fn finish(&mut self) {
        if self.held.take().is_some() {
            self.outliers += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(numbers: &[u64]) -> (Vec<Counter>, FrameCounter) {
        let mut c = FrameCounter::default();
        let v = numbers.iter().map(|&n| c.check(n)).collect();
        c.finish();
        (v, c)
    }

    /// A recording's datagram over the reader's limit is cut and counted as a UDP datagram over
    /// the socket buffer is: once, under the same reason, with the stream going on.
    #[test]
    fn a_cut_recording_datagram_is_counted_as_on_udp() {
        let path = std::env::temp_dir().join(format!("fingertrack-source-cut-{}.dtrack", std::process::id()));
        let mut bytes = b"fr 1\r\n6d 0\r\n".to_vec();
        bytes.extend(std::iter::repeat_n(b'x', MAX_DATAGRAM_LEN + 10));
        bytes.extend_from_slice(b"\r\nfr 2\r\n6d 0\r\n");
        std::fs::write(&path, &bytes).unwrap();
        let mut src = RecordingSource::open(&path).unwrap();
        let mut frame = Frame::default();
        let mut numbers = Vec::new();
        while src.next_frame(&mut frame).unwrap() {
            numbers.push(frame.number);
        }
        std::fs::remove_file(&path).unwrap();
        assert_eq!(numbers, [1, 2]);
        let mut udp = SourceStats::default();
        udp.count_oversized("udp", 65_536);
        assert_eq!(src.stats.oversized, 1);
        assert_eq!(src.stats.reasons.get("datagram: oversized (cut)"), Some(&1));
        assert_eq!(udp.reasons.keys().collect::<Vec<_>>(), src.stats.reasons.keys().filter(|k| k.contains("oversized")).collect::<Vec<_>>());
    }

    #[test]
    fn gaps_outliers_and_restarts() {
        use Counter::*;
        let (v, c) = run(&[10, 11, 12, 15, 16]);
        assert_eq!(v, [Next; 5]);
        assert_eq!((c.missing, c.outliers, c.restarts), (2, 0, 0));
        // One stray far ahead, then the stream goes on: an outlier.
        let (v, c) = run(&[10, 11, 999_999_999, 12, 13]);
        assert_eq!(v, [Next, Next, Hold, Next, Next]);
        assert_eq!((c.missing, c.outliers, c.restarts), (0, 1, 0));
        // A restart from 0 that persists.
        let (v, c) = run(&[5000, 5001, 0, 1, 2]);
        assert_eq!(v, [Next, Next, Hold, Restarted, Next]);
        assert_eq!((c.missing, c.outliers, c.restarts), (0, 0, 1));
        // A long outage: far ahead, and going on from there.
        let (v, c) = run(&[10, 11, 5012, 5013]);
        assert_eq!(v, [Next, Next, Hold, Restarted]);
        assert_eq!((c.missing, c.outliers, c.restarts), (5000, 0, 0));
        // Every second frame sent: no gaps; one lost is one missing.
        let (_, c) = run(&[2, 4, 6, 10, 12]);
        assert_eq!(c.missing, 1);
        // A stray at the very end.
        let (_, c) = run(&[1, 2, 1_000_000]);
        assert_eq!(c.outliers, 1);
    }
}
