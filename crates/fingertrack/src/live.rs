//! The live path: one datagram in → parse → track → every sink, before the next datagram is read.
//!
//! [`Pipeline`] owns the tracker, the reused frame and result and the [`Sinks`]. The loops that
//! feed it ([`run_udp`], [`run_recording`], the demo's paced player) stamp each datagram's arrival
//! and the pipeline measures the time from arrival until every sink has the result (UDP `gl`
//! datagrams are sent first, from this thread). Nothing here waits on a consumer: slow sinks drop
//! their oldest pending output (see [`crate::sink`]), never the input.

use crate::latency::LatencyHistogram;
use crate::sink::{Delivery, FileSink, SinkReport, Sinks};
use crate::signal::StopFlag;
use crate::source::{Admit, FrameGate, RecordingSource, SourceStats};
use crate::udp::{KernelDrops, MAX_UDP_PAYLOAD, POLL};
use crate::{CliError, Result};
use fingertrack_core::output::FrameResult;
use fingertrack_core::tracker::{TrackStats, Tracker};
use fingertrack_dtrack::{FRAMED_MAGIC, Frame, write_framed_datagram};
use std::fmt::Write as _;
use std::io::ErrorKind;
use std::net::UdpSocket;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// How often the status line / `status` message is produced.
pub const STATUS_EVERY: Duration = Duration::from_secs(1);

/// The per-datagram path from input bytes to every sink.
pub struct Pipeline {
    tracker: Tracker,
    frame: Frame,
    result: FrameResult,
    sinks: Sinks,
    record: Option<FileSink>,
    record_buf: Vec<u8>,
    /// What the input delivered and what was rejected.
    pub input: SourceStats,
    source: String,
    /// The frame-counter check (holds a frame whose counter jumped far).
    gate: FrameGate,
    kernel: Option<KernelDrops>,
    latency: LatencyHistogram,
    interval: LatencyHistogram,
    started: Instant,
    last_status: Instant,
    frames_at_status: u64,
    idle_ticks: u64,
    /// Print a status line to stderr every [`STATUS_EVERY`].
    pub print_status: bool,
    /// The last status line produced.
    pub last_status_line: String,
}

impl Pipeline {
    /// A pipeline reading from `source` (its name, for messages) into `sinks`.
    pub fn new(tracker: Tracker, sinks: Sinks, source: &str) -> Pipeline {
        let result = tracker.new_result();
        let now = Instant::now();
        Pipeline {
            tracker,
            frame: Frame::default(),
            result,
            sinks,
            record: None,
            record_buf: Vec::new(),
            input: SourceStats::default(),
            source: source.to_string(),
            gate: FrameGate::default(),
            kernel: None,
            latency: LatencyHistogram::default(),
            interval: LatencyHistogram::default(),
            started: now,
            last_status: now,
            frames_at_status: 0,
            idle_ticks: 0,
            print_status: false,
            last_status_line: String::new(),
        }
    }

    /// Keeps every raw input datagram in `file`, a framed recording (docs/recording.md): replay
    /// gives back exactly the datagrams that arrived.
    pub fn record_to(&mut self, path: &Path) -> Result<()> {
        let label = format!("--record {}", path.display());
        let mut sink = FileSink::create_labelled(path, Delivery::Live { queue_frames: crate::sink::FILE_QUEUE }, &label)?;
        sink.write(FRAMED_MAGIC);
        self.record = Some(sink);
        Ok(())
    }

    /// Writes the raw datagram to the recording, if any, as one framed record.
    pub fn record(&mut self, datagram: &[u8]) -> Result<()> {
        if let Some(r) = &mut self.record {
            self.record_buf.clear();
            write_framed_datagram(&mut self.record_buf, datagram);
            r.write(&self.record_buf);
        }
        Ok(())
    }

    /// One datagram of `n` bytes received into `buf` (as large as the largest datagram plus one:
    /// a full buffer means the datagram was cut): recorded, parsed, tracked.
    pub fn receive(&mut self, buf: &[u8], n: usize, arrival: Instant) -> Result<()> {
        if n == buf.len() {
            self.input.count_oversized(&self.source, n);
        }
        self.record(&buf[..n])?;
        self.handle(&buf[..n], arrival)?;
        Ok(())
    }

    /// Parses a datagram into the pipeline's frame; false (counted, reported) when unusable.
    pub fn accept(&mut self, datagram: &[u8]) -> bool {
        self.input.parse(&self.source, datagram, &mut self.frame)
    }

    /// Tracks the accepted frame and hands the result to every sink. `arrival` is when the
    /// datagram arrived (or was due, for a paced replay).
    pub fn track(&mut self, arrival: Instant) -> Result<()> {
        self.tracker.process(&self.frame, &mut self.result);
        self.sinks.write(&self.result, Some(&self.frame))?;
        let latency = arrival.elapsed();
        self.latency.add(latency);
        self.interval.add(latency);
        if let Some(w) = self.tracker.take_warning() {
            eprintln!("warning: {w}");
        }
        Ok(())
    }

    /// `accept` then `admit`: true when the datagram gave a frame that was tracked.
    pub fn handle(&mut self, datagram: &[u8], arrival: Instant) -> Result<bool> {
        if !self.accept(datagram) {
            return Ok(false);
        }
        self.admit(arrival)
    }

    /// Tracks the accepted frame unless its frame counter jumped far ([`FrameGate`]): such a frame
    /// is held until the next one shows whether it was an outlier (skipped, counted) or a restart
    /// (both tracked, in order). True when the frame was tracked.
    pub fn admit(&mut self, arrival: Instant) -> Result<bool> {
        match self.gate.check(&mut self.input.counter, &self.frame, arrival) {
            Admit::Now => {
                self.track(arrival)?;
                Ok(true)
            }
            Admit::Held => Ok(false),
            Admit::Restart(mut held, t) => {
                std::mem::swap(&mut held, &mut self.frame);
                self.track(t)?;
                std::mem::swap(&mut held, &mut self.frame);
                self.track(arrival)?;
                Ok(true)
            }
        }
    }

    /// Reads the kernel's drop count of `socket` from now on (status line and summary).
    pub fn watch_socket(&mut self, socket: &UdpSocket) {
        let k = KernelDrops::watch(socket);
        self.input.kernel_drops_unknown = !k.available();
        self.input.kernel_drops = k.read();
        self.kernel = Some(k);
    }

    fn update_kernel_drops(&mut self) {
        if let Some(k) = &self.kernel {
            self.input.kernel_drops = k.read().or(self.input.kernel_drops);
        }
    }

    /// The last accepted frame.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// The frame to fill directly (sources that do not send DTrack datagrams), then [`Pipeline::track`].
    pub fn frame_mut(&mut self) -> &mut Frame {
        &mut self.frame
    }

    /// The last result.
    pub fn result(&self) -> &FrameResult {
        &self.result
    }

    /// The tracker's counters.
    pub fn stats(&self) -> &TrackStats {
        self.tracker.stats()
    }

    /// The sinks (to publish extra viewer messages, read counters or viewer addresses).
    pub fn sinks(&self) -> &Sinks {
        &self.sinks
    }

    /// Latency from arrival until every sink had the result, over the whole run.
    pub fn latency(&self) -> &LatencyHistogram {
        &self.latency
    }

    /// Once every [`STATUS_EVERY`]: sends a `status` message to the viewers and (when
    /// `print_status`) a status line to stderr. Returns true when it did.
    pub fn tick(&mut self, now: Instant) -> bool {
        let since = now.saturating_duration_since(self.last_status);
        if since < STATUS_EVERY {
            return false;
        }
        self.update_kernel_drops();
        let frames = self.tracker.stats().frames;
        let rate = (frames - self.frames_at_status) as f64 / since.as_secs_f64();
        let elapsed = now.saturating_duration_since(self.started).as_secs_f64();
        let report = self.sinks.report();
        let dropped = report.dropped() + self.record.as_ref().map_or(0, FileSink::dropped);
        let (p50, p99) = (self.interval.quantile_us(0.5), self.interval.quantile_us(0.99));
        let unix_ms = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_millis()).unwrap_or(0);
        let mut m = format!(
            "{{\"type\":\"status\",\"unix_ms\":{unix_ms},\"elapsed_s\":{elapsed:.3},\"frames\":{frames},\"rate_hz\":{rate:.2},\"rejected\":{},\"dropped\":{},\"input_missing\":{}",
            self.input.datagrams_rejected,
            dropped,
            self.input.counter.missing
        );
        if let Some(k) = self.input.kernel_drops {
            let _ = write!(m, ",\"kernel_drops\":{k}");
        }
        if let (Some(p50), Some(p99)) = (p50, p99) {
            let _ = write!(m, ",\"latency_us\":{{\"p50\":{p50:.0},\"p99\":{p99:.0},\"max\":{:.1}}}", self.interval.max().as_secs_f64() * 1e6);
        }
        m.push('}');
        self.sinks.publish(m);
        let browsers: usize = report.viewers.iter().map(|(_, v)| v.clients).sum();
        self.last_status_line = format!(
            "{elapsed:6.1} s  {frames} frames ({rate:.0}/s), {} rejected{}, latency {}, dropped {}{}",
            self.input.datagrams_rejected,
            self.input.losses(),
            if self.interval.count() > 0 { self.interval.summary() } else { "-".into() },
            dropped,
            if report.viewers.is_empty() { String::new() } else { format!(", {browsers} browser(s)") }
        );
        // While the input is silent, a reminder every 10 s instead of a line a second.
        let idle = frames == self.frames_at_status;
        self.idle_ticks = if idle { self.idle_ticks + 1 } else { 0 };
        if self.print_status && (!idle || self.idle_ticks % 10 == 1) {
            eprintln!("{}{}", self.last_status_line, if idle { " (waiting for datagrams)" } else { "" });
        }
        self.interval.clear();
        self.last_status = now;
        self.frames_at_status = frames;
        true
    }

    /// Flushes and closes every sink and the recording, whatever failed; the run's summary (its
    /// [`LiveSummary::error`] says what failed).
    pub fn finish(mut self) -> Result<LiveSummary> {
        let seconds = self.started.elapsed().as_secs_f64();
        self.update_kernel_drops();
        self.input.counter.finish();
        let recorded = match &mut self.record {
            Some(r) => {
                let failed = r.finish().err().map(|e| e.0);
                Some((r.path().display().to_string(), r.dropped() + r.lost_at_finish(), failed))
            }
            None => None,
        };
        let sinks = self.sinks.finish()?;
        Ok(LiveSummary { input: self.input, stats: self.tracker.stats().clone(), sinks, latency: self.latency, seconds, recorded })
    }
}

/// What a live run did.
pub struct LiveSummary {
    pub input: SourceStats,
    pub stats: TrackStats,
    pub sinks: SinkReport,
    pub latency: LatencyHistogram,
    pub seconds: f64,
    /// The recording written (path, datagrams dropped, its failure), if any.
    pub recorded: Option<(String, u64, Option<String>)>,
}

impl LiveSummary {
    /// The end summary, for stderr.
    pub fn text(&self) -> String {
        let mut s = format!("input: {}\ntracking: {}\n", self.input.summary(), self.stats);
        let frames = self.stats.frames;
        let _ = writeln!(s, "{frames} frames in {:.2} s ({:.0} frames/s)", self.seconds, frames as f64 / self.seconds.max(1e-9));
        let _ = writeln!(s, "latency from arrival to every sink: {}", self.latency.summary());
        let sinks = self.sinks.summary();
        if !sinks.is_empty() {
            s += &sinks;
            s.push('\n');
        }
        match &self.recorded {
            Some((path, dropped, None)) => {
                let _ = writeln!(s, "recorded the raw input to {path} ({dropped} datagrams dropped)");
            }
            Some((_, dropped, Some(e))) => {
                let _ = writeln!(s, "{e} ({dropped} datagrams not recorded)");
            }
            None => {}
        }
        s
    }

    /// What failed, with the exit status that says it: 3 an `--output` file, 4 the `--record`
    /// file, 5 both.
    pub fn error(&self) -> Option<(i32, CliError)> {
        let outputs = self.sinks.error();
        let record = self.recorded.as_ref().and_then(|(_, _, e)| e.clone());
        match (outputs, record) {
            (None, None) => None,
            (Some(o), None) => Some((3, o)),
            (None, Some(r)) => Some((4, CliError(format!("failed: {r}")))),
            (Some(o), Some(r)) => Some((5, CliError(format!("{o}; failed: {r}")))),
        }
    }
}

/// Receives datagrams on `socket` until `stop` is set (Ctrl-C) or `max_datagrams` arrived.
/// Each datagram is recorded (if asked), parsed, tracked and sent to the sinks before the next
/// one is read; the kernel's receive buffer absorbs bursts.
pub fn run_udp(p: &mut Pipeline, socket: &UdpSocket, stop: &AtomicBool, max_datagrams: Option<u64>) -> Result<()> {
    let mut buf = vec![0u8; MAX_UDP_PAYLOAD + 1];
    let mut received = 0u64;
    if p.kernel.is_none() {
        p.watch_socket(socket);
    }
    while !stop.load(Ordering::Relaxed) && max_datagrams.is_none_or(|m| received < m) {
        match socket.recv(&mut buf) {
            Ok(n) => {
                received += 1;
                p.receive(&buf, n, Instant::now())?;
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {}
            Err(e) => return Err(CliError(format!("receiving on {}: {e}", p.source))),
        }
        p.tick(Instant::now());
    }
    if stop.load(Ordering::Relaxed) {
        // Ctrl-C: what already arrived is tracked too (at most DRAIN_LIMIT, so a flood cannot hold
        // up the end).
        drain(socket, &mut buf, max_datagrams.map(|m| m.saturating_sub(received)), |buf, n| p.receive(buf, n, Instant::now()))?;
    }
    Ok(())
}

/// The most time spent at Ctrl-C on datagrams already in the receive buffer.
pub const DRAIN_LIMIT: Duration = Duration::from_millis(300);

/// Ctrl-C on a live socket: hands the datagrams already in its receive buffer to `receive` (with
/// their length in `buf`), at most `left` of them and for at most [`DRAIN_LIMIT`], so that what
/// arrived is used and a flood cannot hold up the end.
pub fn drain(socket: &UdpSocket, buf: &mut [u8], left: Option<u64>, mut receive: impl FnMut(&[u8], usize) -> Result<()>) -> Result<()> {
    if socket.set_nonblocking(true).is_err() {
        return Ok(());
    }
    let start = Instant::now();
    let mut n_done = 0u64;
    while start.elapsed() < DRAIN_LIMIT && left.is_none_or(|l| n_done < l) {
        match socket.recv(buf) {
            Ok(n) => {
                n_done += 1;
                receive(buf, n)?;
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(_) => break,
        }
    }
    let _ = socket.set_nonblocking(false);
    Ok(())
}

/// Plays a recording into the pipeline. With `rate` (1.0 = real time, 2.0 = twice as fast), each
/// frame is released when due by its time stamp (`ts`/`ts2`; frames without one follow the last
/// at 1/60 s); without, as fast as possible with a progress line every second. Ends at the end
/// of the file or when `stop` is set.
pub fn run_recording(p: &mut Pipeline, path: &Path, rate: Option<f64>, stop: &StopFlag) -> Result<()> {
    let mut recording = RecordingSource::open_stoppable(path, StopFlag::clone(stop))?;
    let total = recording.total_bytes;
    let start = Instant::now();
    let mut last_progress = start;
    // (stream time of the first frame, stream time of the previous frame)
    let mut clock: Option<(f64, f64)> = None;
    while !stop.load(Ordering::Relaxed) {
        let datagram = match recording.next_datagram(&mut p.input) {
            Ok(Some(d)) => d,
            Ok(None) => break,
            Err(_) if stop.load(Ordering::Relaxed) => break,
            Err(e) => return Err(e),
        };
        if !p.accept(datagram) {
            continue;
        }
        let arrival = match rate {
            Some(rate) => {
                let t = match (p.frame().time(), clock) {
                    (Some(t), Some((_, prev))) if t >= prev && t - prev < 3600.0 => t,
                    (Some(t), None) => t,
                    (_, Some((_, prev))) => prev + 1.0 / 60.0,
                    (None, None) => 0.0,
                };
                let (first, _) = *clock.get_or_insert((t, t));
                clock = Some((first, t));
                let due = start + Duration::from_secs_f64(((t - first) / rate).max(0.0));
                if !sleep_until(due, stop) {
                    break;
                }
                Instant::now()
            }
            None => Instant::now(),
        };
        p.admit(arrival)?;
        let now = Instant::now();
        if rate.is_some() {
            p.tick(now);
        } else if now.duration_since(last_progress) >= STATUS_EVERY {
            last_progress = now;
            let pct = if total > 0 { 100.0 * recording.bytes_read() as f64 / total as f64 } else { 0.0 };
            eprintln!("  {pct:5.1} %  {} frames", p.stats().frames);
        }
    }
    Ok(())
}

/// Sleeps until `due`, waking every 100 ms to check `stop`; false when stopped.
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
