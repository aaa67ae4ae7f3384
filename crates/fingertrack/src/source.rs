//! Frame sources: recordings (`.dtrack` files); live UDP input is in [`crate::live`]. Every datagram is parsed into a reused frame;
//! what does not parse is counted by reason and the first few problems are reported on stderr.

use crate::{CliError, Result};
use fingertrack_dtrack::{DatagramError, Frame, RecordingReader, parse_datagram};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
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

    /// One line per kind of problem, for the end summary.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} datagrams read, {} rejected, {} lines rejected",
            self.datagrams, self.datagrams_rejected, self.lines_rejected
        );
        if self.oversized > 0 {
            s += &format!(", {} oversized datagrams cut", self.oversized);
        }
        for (reason, n) in &self.reasons {
            s += &format!("\n  {n:>8} × {reason}");
        }
        s
    }
}

/// A recording file read datagram by datagram, with bounded memory.
pub struct RecordingSource {
    reader: RecordingReader<BufReader<File>>,
    pub stats: SourceStats,
    pub total_bytes: u64,
    name: String,
}

impl RecordingSource {
    pub fn open(path: &Path) -> Result<RecordingSource> {
        let file = File::open(path).map_err(|e| CliError(format!("cannot open recording {}: {e}", path.display())))?;
        let total_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        Ok(RecordingSource {
            reader: RecordingReader::new(BufReader::with_capacity(1 << 16, file)),
            stats: SourceStats::default(),
            total_bytes,
            name: path.display().to_string(),
        })
    }

    pub fn bytes_read(&self) -> u64 {
        self.reader.bytes_read()
    }

    /// Reads the next usable frame into `frame`; `Ok(false)` at the end of the recording.
    pub fn next_frame(&mut self, frame: &mut Frame) -> Result<bool> {
        loop {
            let datagram = match self.reader.next_datagram() {
                Ok(Some(d)) => d,
                Ok(None) => {
                    self.stats.oversized = self.reader.oversized();
                    return Ok(false);
                }
                Err(e) => return Err(CliError(format!("reading {}: {e}", self.name))),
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
