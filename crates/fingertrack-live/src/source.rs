//! Datagram sources: every DTrack datagram in, from a socket, a recording or the simulator.
//!
//! One [`DatagramSource`] reads DTrack datagrams from a UDP socket, a recording (as fast as
//! possible or paced by its time stamps) or the simulator's stream, and hands each to a
//! [`Consumer`] (the tracking [`Pipeline`](crate::live::Pipeline) or the live calibration).
//! A recorded datagram longer than the recording reader's limit is cut and counted here, once,
//! under one reason ([`SourceStats::count_oversized`]); a UDP datagram is never cut (the receive
//! buffer holds the largest UDP payload). What does not parse is counted by reason by the
//! consumer's [`SourceStats::parse`], the first few problems reported on stderr.

use crate::{CliError, Result};
use crate::signal::StopFlag;
use crate::udp::{KernelDrops, MAX_UDP_PAYLOAD, POLL};
use fingertrack_dtrack::{DatagramError, Frame, MAX_DATAGRAM_LEN, RecordingReader, parse_datagram};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::path::Path;
use std::time::{Duration, Instant};

/// How many individual problems are printed before only counting them.
const MAX_WARNINGS: u64 = 10;

/// How often a recording read as fast as possible reports its progress.
pub const PROGRESS_EVERY: Duration = Duration::from_secs(1);

/// The most time spent at Ctrl-C on datagrams already in a socket's receive buffer.
pub const DRAIN_LIMIT: Duration = Duration::from_millis(300);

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
    /// The input socket's drop counter, once a UDP source watches it.
    kernel: Option<KernelDrops>,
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

    /// Counts a recorded datagram that was cut because it was longer than the recording reader's
    /// limit ([`MAX_DATAGRAM_LEN`]).
    pub fn count_oversized(&mut self, source: &str, len: usize) {
        self.oversized += 1;
        *self.reasons.entry("datagram: oversized (cut)".to_string()).or_default() += 1;
        self.warn(format!("{source}: a datagram of {len} bytes or more was cut; its tail is lost"));
    }

    /// Reads the kernel's drop count of a live socket from now on (status line and summary).
    pub fn watch_kernel_drops(&mut self, kernel: KernelDrops) {
        self.kernel_drops_unknown = !kernel.available();
        self.kernel_drops = kernel.read();
        self.kernel = Some(kernel);
    }

    /// Reads the watched socket's drop count again (keeping the last when it cannot be read).
    pub fn update_kernel_drops(&mut self) {
        if let Some(k) = &self.kernel {
            self.kernel_drops = k.read().or(self.kernel_drops);
        }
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

/// Whether a consumer wants more.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// End the source (e.g. every calibration step is done).
    Stop,
}

/// Why [`DatagramSource::run`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// The end of the recording or of the simulated stream.
    Exhausted,
    /// Ctrl-C (after the datagrams already received were used).
    Signal,
    /// The source's time limit ([`DatagramSource::with_timeout`]).
    Timeout,
    /// The source's datagram limit ([`DatagramSource::with_max_datagrams`]).
    MaxDatagrams,
    /// The consumer said [`Flow::Stop`].
    Consumer,
}

/// What a [`DatagramSource`] feeds: it gets every datagram as it arrived, parses it into its own
/// frame (counting in its [`SourceStats`]) and uses the frames that parsed.
pub trait Consumer {
    /// The counters the source adds to (oversized datagrams, kernel drops) and parsing counts in.
    fn input_stats(&mut self) -> &mut SourceStats;
    /// A datagram as it arrived at `received` (recorded, if asked, then parsed); true when it
    /// gave a usable frame.
    fn datagram(&mut self, datagram: &[u8], received: Instant) -> Result<bool>;
    /// The stream time of the frame just parsed (`ts`), for pacing a replay.
    fn stream_time(&self) -> Option<f64>;
    /// Uses the frame just parsed; `arrival` is when it arrived (or was due, for a paced replay).
    fn use_frame(&mut self, arrival: Instant) -> Result<Flow>;
    /// A live receive found nothing for [`POLL`].
    fn idle(&mut self, _now: Instant) -> Result<Flow> {
        Ok(Flow::Continue)
    }
    /// After each receive of a live source (`draining`: after Ctrl-C) and each frame of a paced
    /// replay.
    fn after_receive(&mut self, _now: Instant, _draining: bool) -> Result<Flow> {
        Ok(Flow::Continue)
    }
    /// A recording read as fast as possible: the share read (%), every [`PROGRESS_EVERY`].
    fn progress(&mut self, _percent: f64) {}
}

enum Input {
    Udp { socket: UdpSocket, max_datagrams: Option<u64>, timeout: Option<Duration> },
    Recording { reader: Box<RecordingReader<BufReader<Stoppable>>>, total_bytes: u64, speed: Option<f64> },
    Simulated { datagrams: Vec<Vec<u8>>, rate_hz: Option<f64> },
}

/// Where DTrack datagrams come from: a UDP socket, a recording (as fast as possible, or paced by
/// its time stamps), or the simulator's stream (paced by its frame rate). [`DatagramSource::run`]
/// hands every datagram to a [`Consumer`], in order, until the input ends, Ctrl-C, or a limit.
pub struct DatagramSource {
    name: String,
    input: Input,
}

impl DatagramSource {
    /// Datagrams arriving on `socket` (from [`crate::udp::open_input`]); `name` for messages.
    /// Each is handed on before the next is read; the kernel's receive buffer absorbs bursts.
    pub fn udp(socket: UdpSocket, name: &str) -> DatagramSource {
        DatagramSource { name: name.to_string(), input: Input::Udp { socket, max_datagrams: None, timeout: None } }
    }

    /// A recording file read datagram by datagram, with bounded memory; with `stop`, its reads
    /// fail once the flag is set (Ctrl-C).
    pub fn recording(path: &Path, stop: Option<StopFlag>) -> Result<DatagramSource> {
        let file = File::open(path).map_err(|e| CliError(format!("cannot open recording {}: {e}", path.display())))?;
        let total_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        let reader = Box::new(RecordingReader::new(BufReader::with_capacity(1 << 16, Stoppable { inner: file, stop })));
        Ok(DatagramSource { name: path.display().to_string(), input: Input::Recording { reader, total_bytes, speed: None } })
    }

    /// The simulator's datagrams, released at `rate_hz` (as fast as possible without).
    pub fn simulated(name: &str, datagrams: Vec<Vec<u8>>, rate_hz: Option<f64>) -> DatagramSource {
        DatagramSource { name: name.to_string(), input: Input::Simulated { datagrams, rate_hz } }
    }

    /// A recording replayed at `speed` (1.0 = real time, 2.0 = twice as fast): each frame is
    /// released when due by its time stamp (`ts`/`ts2`; frames without one follow the last at
    /// 1/60 s). `None`: as fast as possible.
    pub fn paced(mut self, speed: Option<f64>) -> DatagramSource {
        if let Input::Recording { speed: s, .. } = &mut self.input {
            *s = speed;
        }
        self
    }

    /// A live source that ends after this many datagrams.
    pub fn with_max_datagrams(mut self, max: Option<u64>) -> DatagramSource {
        if let Input::Udp { max_datagrams, .. } = &mut self.input {
            *max_datagrams = max;
        }
        self
    }

    /// A live source that ends this long after it started (unless Ctrl-C came first).
    pub fn with_timeout(mut self, limit: Option<Duration>) -> DatagramSource {
        if let Input::Udp { timeout, .. } = &mut self.input {
            *timeout = limit;
        }
        self
    }

    /// The source's name, for messages.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Hands every datagram to `consumer` until the input ends, `stop` is set or a limit is
    /// reached. On Ctrl-C a socket's datagrams already received are used too (for at most
    /// [`DRAIN_LIMIT`], so that a flood cannot hold up the end).
    pub fn run(&mut self, consumer: &mut dyn Consumer, stop: &AtomicBool) -> Result<End> {
        let name = self.name.as_str();
        match &mut self.input {
            Input::Udp { socket, max_datagrams, timeout } => run_socket(name, socket, *max_datagrams, *timeout, consumer, stop),
            Input::Recording { reader, total_bytes, speed } => run_recording(name, reader, *total_bytes, *speed, consumer, stop),
            Input::Simulated { datagrams, rate_hz } => run_simulated(datagrams, *rate_hz, consumer, stop),
        }
    }

    /// Reads the next usable frame of a recording into `frame`, counting in `stats`; `Ok(false)`
    /// at its end (and for the other sources, which [`DatagramSource::run`] reads).
    pub fn next_frame(&mut self, stats: &mut SourceStats, frame: &mut Frame) -> Result<bool> {
        let Input::Recording { reader, .. } = &mut self.input else { return Ok(false) };
        while let Some(datagram) = next_recorded(&self.name, reader, stats)? {
            if stats.parse(&self.name, datagram, frame) {
                return Ok(true);
            }
        }
        Ok(false)
    }
}

/// The next datagram of a recording; a datagram the reader cut (over its size limit, or skipped
/// in a framed recording) is counted in `stats` as it is passed.
fn next_recorded<'a>(name: &str, reader: &'a mut RecordingReader<BufReader<Stoppable>>, stats: &mut SourceStats) -> Result<Option<&'a [u8]>> {
    let before = reader.oversized();
    let more = reader.advance().map_err(|e| CliError(format!("reading {name}: {e}")))?;
    for _ in before..reader.oversized() {
        stats.count_oversized(name, MAX_DATAGRAM_LEN);
    }
    Ok(more.then(|| reader.current()))
}

fn run_socket(name: &str, socket: &UdpSocket, max: Option<u64>, timeout: Option<Duration>, consumer: &mut dyn Consumer, stop: &AtomicBool) -> Result<End> {
    // As large as the largest UDP payload: the kernel cannot deliver a longer datagram, so no
    // receive is ever cut (see `MAX_UDP_PAYLOAD`), and nothing is counted as oversized here.
    let mut buf = vec![0u8; MAX_UDP_PAYLOAD];
    consumer.input_stats().watch_kernel_drops(KernelDrops::watch(socket));
    let started = Instant::now();
    let mut received = 0u64;
    // Since when the datagrams already received are read after Ctrl-C.
    let mut draining: Option<Instant> = None;
    let end = loop {
        if draining.is_none() && stop.load(Ordering::Relaxed) {
            if socket.set_nonblocking(true).is_err() {
                break End::Signal;
            }
            draining = Some(Instant::now());
        }
        if draining.is_some_and(|t| t.elapsed() >= DRAIN_LIMIT) {
            break End::Signal;
        }
        if draining.is_none() && timeout.is_some_and(|t| started.elapsed() >= t) {
            break End::Timeout;
        }
        if max.is_some_and(|m| received >= m) {
            break End::MaxDatagrams;
        }
        let mut end = None;
        match socket.recv(&mut buf) {
            Ok(n) => {
                received += 1;
                let now = Instant::now();
                if consumer.datagram(&buf[..n], now)? && consumer.use_frame(now)? == Flow::Stop {
                    end = Some(End::Consumer);
                }
            }
            // Everything that had arrived at Ctrl-C is used.
            Err(e) if draining.is_some() && e.kind() == ErrorKind::WouldBlock => end = Some(End::Signal),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {
                if consumer.idle(Instant::now())? == Flow::Stop {
                    end = Some(End::Consumer);
                }
            }
            Err(_) if draining.is_some() => break End::Signal,
            Err(e) => return Err(CliError(format!("receiving on {name}: {e}"))),
        }
        if consumer.after_receive(Instant::now(), draining.is_some())? == Flow::Stop {
            end = end.or(Some(End::Consumer));
        }
        if let Some(end) = end {
            break end;
        }
    };
    if draining.is_some() {
        let _ = socket.set_nonblocking(false);
    }
    consumer.input_stats().update_kernel_drops();
    Ok(end)
}

fn run_recording(
    name: &str,
    reader: &mut RecordingReader<BufReader<Stoppable>>,
    total: u64,
    speed: Option<f64>,
    consumer: &mut dyn Consumer,
    stop: &AtomicBool,
) -> Result<End> {
    let start = Instant::now();
    let mut last_progress = start;
    // (stream time of the first frame, stream time of the previous frame)
    let mut clock: Option<(f64, f64)> = None;
    while !stop.load(Ordering::Relaxed) {
        let datagram = match next_recorded(name, reader, consumer.input_stats()) {
            Ok(Some(d)) => d,
            Ok(None) => return Ok(End::Exhausted),
            Err(_) if stop.load(Ordering::Relaxed) => break,
            Err(e) => return Err(e),
        };
        if !consumer.datagram(datagram, Instant::now())? {
            continue;
        }
        let arrival = match speed {
            Some(speed) => {
                let t = match (consumer.stream_time(), clock) {
                    (Some(t), Some((_, prev))) if t >= prev && t - prev < 3600.0 => t,
                    (Some(t), None) => t,
                    (_, Some((_, prev))) => prev + 1.0 / 60.0,
                    (None, None) => 0.0,
                };
                let (first, _) = *clock.get_or_insert((t, t));
                clock = Some((first, t));
                let due = start + Duration::from_secs_f64(((t - first) / speed).max(0.0));
                if !sleep_until(due, stop) {
                    break;
                }
                Instant::now()
            }
            None => Instant::now(),
        };
        if consumer.use_frame(arrival)? == Flow::Stop {
            return Ok(End::Consumer);
        }
        let now = Instant::now();
        if speed.is_some() {
            if consumer.after_receive(now, false)? == Flow::Stop {
                return Ok(End::Consumer);
            }
        } else if now.duration_since(last_progress) >= PROGRESS_EVERY {
            last_progress = now;
            consumer.progress(if total > 0 { 100.0 * reader.bytes_read() as f64 / total as f64 } else { 0.0 });
        }
    }
    Ok(End::Signal)
}

/// The simulator's stream: paced, the stop flag is checked while waiting for each datagram; as
/// fast as possible, before each one (a load of one flag, so that Ctrl-C ends a long run at once).
fn run_simulated(datagrams: &[Vec<u8>], rate_hz: Option<f64>, consumer: &mut dyn Consumer, stop: &AtomicBool) -> Result<End> {
    let start = Instant::now();
    for (i, datagram) in datagrams.iter().enumerate() {
        let due = match rate_hz {
            Some(rate) => start + Duration::from_secs_f64(i as f64 / rate),
            None => start,
        };
        if !sleep_until(due, stop) {
            return Ok(End::Signal);
        }
        let arrival = Instant::now();
        if consumer.datagram(datagram, arrival)? && consumer.use_frame(arrival)? == Flow::Stop {
            return Ok(End::Consumer);
        }
    }
    Ok(End::Exhausted)
}

/// Sleeps until `due`, waking every [`POLL`] to check `stop`; false when stopped.
pub fn sleep_until(due: Instant, stop: &AtomicBool) -> bool {
    loop {
        if stop.load(Ordering::Relaxed) {
            return false;
        }
        let now = Instant::now();
        if now >= due {
            return true;
        }
        std::thread::sleep((due - now).min(POLL));
    }
}

/// Reads every usable frame of a (small) recording into memory.
pub fn read_all(path: &Path) -> Result<(Vec<Frame>, SourceStats)> {
    let mut src = DatagramSource::recording(path, None)?;
    let mut stats = SourceStats::default();
    let mut frames = Vec::new();
    let mut frame = Frame::default();
    while src.next_frame(&mut stats, &mut frame)? {
        frames.push(frame.clone());
    }
    Ok((frames, stats))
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

    /// A recording's datagram over the reader's limit is cut and counted once, under one reason,
    /// with the stream going on.
    #[test]
    fn a_cut_recording_datagram_is_counted_once() {
        let path = std::env::temp_dir().join(format!("fingertrack-source-cut-{}.dtrack", std::process::id()));
        let mut bytes = b"fr 1\r\n6d 0\r\n".to_vec();
        bytes.extend(std::iter::repeat_n(b'x', MAX_DATAGRAM_LEN + 10));
        bytes.extend_from_slice(b"\r\nfr 2\r\n6d 0\r\n");
        std::fs::write(&path, &bytes).unwrap();
        let mut src = DatagramSource::recording(&path, None).unwrap();
        let mut stats = SourceStats::default();
        let mut frame = Frame::default();
        let mut numbers = Vec::new();
        while src.next_frame(&mut stats, &mut frame).unwrap() {
            numbers.push(frame.number);
        }
        std::fs::remove_file(&path).unwrap();
        assert_eq!(numbers, [1, 2]);
        assert_eq!(stats.oversized, 1);
        assert_eq!(stats.reasons.get("datagram: oversized (cut)"), Some(&1));
    }

    /// Counts what a source hands on: every datagram, the frames that parsed (their numbers).
    #[derive(Default)]
    struct Tally {
        stats: SourceStats,
        frame: Frame,
        datagrams: usize,
        used: Vec<u64>,
        stop_after: Option<usize>,
        /// The length of every datagram handed on.
        lengths: Vec<usize>,
        /// Sets this flag (as Ctrl-C does) once this many frames were used.
        signal_after: Option<(usize, std::sync::Arc<AtomicBool>)>,
    }

    impl Consumer for Tally {
        fn input_stats(&mut self) -> &mut SourceStats {
            &mut self.stats
        }
        fn datagram(&mut self, datagram: &[u8], _: Instant) -> Result<bool> {
            self.datagrams += 1;
            self.lengths.push(datagram.len());
            Ok(self.stats.parse("test", datagram, &mut self.frame))
        }
        fn stream_time(&self) -> Option<f64> {
            self.frame.time()
        }
        fn use_frame(&mut self, _: Instant) -> Result<Flow> {
            self.used.push(self.frame.number);
            if let Some((n, flag)) = &self.signal_after
                && *n == self.used.len()
            {
                flag.store(true, Ordering::Relaxed);
            }
            Ok(if self.stop_after == Some(self.used.len()) { Flow::Stop } else { Flow::Continue })
        }
    }

    /// A recording run through a consumer counts a cut datagram once, as reading it frame by
    /// frame does, and hands on every datagram (the unparsable one too) in order.
    #[test]
    fn a_recording_run_counts_as_reading_it_frame_by_frame() {
        let path = std::env::temp_dir().join(format!("fingertrack-source-run-{}.dtrack", std::process::id()));
        let mut bytes = b"hello\r\nfr 1\r\n6d 0\r\n".to_vec();
        bytes.extend(std::iter::repeat_n(b'x', MAX_DATAGRAM_LEN + 10));
        bytes.extend_from_slice(b"\r\nfr 2\r\nts 0.5\r\n6d 0\r\nfr 3\r\nts 0.51\r\n6d 0\r\n");
        std::fs::write(&path, &bytes).unwrap();
        let mut tally = Tally::default();
        let end = DatagramSource::recording(&path, None).unwrap().run(&mut tally, &AtomicBool::new(false)).unwrap();
        let (frames, stats) = read_all(&path).unwrap();
        // Paced at 1000× real time: the same frames, released by their time stamps.
        let mut paced = Tally::default();
        DatagramSource::recording(&path, None).unwrap().paced(Some(1000.0)).run(&mut paced, &AtomicBool::new(false)).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(end, End::Exhausted);
        assert_eq!((tally.datagrams, tally.used.as_slice()), (4, &[1, 2, 3][..]));
        assert_eq!(paced.used, [1, 2, 3]);
        assert_eq!(frames.iter().map(|f| f.number).collect::<Vec<_>>(), [1, 2, 3]);
        for s in [&tally.stats, &stats, &paced.stats] {
            assert_eq!((s.datagrams, s.datagrams_rejected, s.oversized), (4, 1, 1));
        }
        assert_eq!(tally.stats.reasons, stats.reasons);
    }

    /// A UDP source ends after its datagram limit, or when the consumer says stop; the
    /// simulated stream hands on its datagrams in order.
    #[test]
    fn limits_and_the_consumer_end_a_source() {
        let socket = crate::udp::open_input("127.0.0.1:0".parse().unwrap()).unwrap();
        let to = socket.local_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        for n in 1..=5 {
            tx.send_to(format!("fr {n}\r\n6d 0\r\n").as_bytes(), to).unwrap();
        }
        let mut source = DatagramSource::udp(socket, "udp:test").with_max_datagrams(Some(3));
        let mut tally = Tally::default();
        assert_eq!(source.run(&mut tally, &AtomicBool::new(false)).unwrap(), End::MaxDatagrams);
        assert_eq!(tally.used, [1, 2, 3]);
        let mut rest = Tally { stop_after: Some(1), ..Tally::default() };
        assert_eq!(source.with_max_datagrams(None).run(&mut rest, &AtomicBool::new(false)).unwrap(), End::Consumer);
        assert_eq!(rest.used, [4]);
        let datagrams = (1..=4).map(|n| format!("fr {n}\r\n").into_bytes()).collect();
        let mut sim = Tally::default();
        assert_eq!(DatagramSource::simulated("sim", datagrams, None).run(&mut sim, &AtomicBool::new(false)).unwrap(), End::Exhausted);
        assert_eq!(sim.used, [1, 2, 3, 4]);
    }

    /// The simulated stream as fast as possible (`demo --fast`) ends at the signal, not at the
    /// end of the stream: the frame that saw the flag set is the last one used.
    #[test]
    fn a_fast_simulated_stream_ends_at_the_signal() {
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let datagrams = (1..=1000).map(|n| format!("fr {n}\r\n").into_bytes()).collect();
        let mut tally = Tally { signal_after: Some((3, stop.clone())), ..Tally::default() };
        let end = DatagramSource::simulated("sim", datagrams, None).run(&mut tally, &stop).unwrap();
        assert_eq!((end, tally.used.as_slice()), (End::Signal, &[1, 2, 3][..]));
        // Paced, the same.
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let datagrams = (1..=1000).map(|n| format!("fr {n}\r\n").into_bytes()).collect();
        let mut tally = Tally { signal_after: Some((2, stop.clone())), ..Tally::default() };
        let end = DatagramSource::simulated("sim", datagrams, Some(10_000.0)).run(&mut tally, &stop).unwrap();
        assert_eq!((end, tally.used.as_slice()), (End::Signal, &[1, 2][..]));
    }

    /// The largest datagram the kernel delivers (65 507 bytes of UDP payload over IPv4, 65 527 over
    /// IPv6) arrives whole and is not counted as oversized, and the stream goes on; one byte more
    /// cannot be sent at all (EMSGSIZE), so the receive buffer of `MAX_UDP_PAYLOAD` bytes never
    /// cuts one. A smaller buffer would cut the first datagram and fail the length check.
    #[test]
    fn the_largest_udp_datagram_arrives_whole_and_uncounted() {
        for (local, max) in [("127.0.0.1:0", 65_507usize), ("[::1]:0", 65_527)] {
            let Ok(socket) = crate::udp::open_input(local.parse().unwrap()) else {
                assert!(local.starts_with('['), "IPv4 loopback must be available");
                continue; // no IPv6 loopback on this machine
            };
            let to = socket.local_addr().unwrap();
            let tx = UdpSocket::bind(local).unwrap();
            let mut big = b"fr 1\r\n6d 0\r\n".to_vec();
            big.resize(max, b'x');
            assert_eq!(tx.send_to(&big, to).unwrap(), max);
            let too_big = vec![b'x'; max + 1];
            assert!(tx.send_to(&too_big, to).is_err(), "{local}: a datagram of {} bytes was sent", max + 1);
            tx.send_to(b"fr 2\r\n6d 0\r\n", to).unwrap();
            let mut tally = Tally::default();
            let end = DatagramSource::udp(socket, "udp:test").with_max_datagrams(Some(2)).run(&mut tally, &AtomicBool::new(false)).unwrap();
            assert_eq!(end, End::MaxDatagrams);
            assert_eq!(tally.lengths, [max, 12], "{local}");
            assert_eq!(tally.used, [1, 2], "{local}");
            assert_eq!(tally.stats.oversized, 0, "{local}");
            assert!(!tally.stats.reasons.keys().any(|k| k.contains("oversized")), "{:?}", tally.stats.reasons);
        }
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
