//! The live path: one datagram in → parse → track → every sink, before the next datagram is read.
//!
//! [`Pipeline`] owns the tracker, the reused frame and result and the [`Sinks`]. A
//! [`DatagramSource`](crate::source::DatagramSource) feeds it (it is a [`Consumer`]): UDP input,
//! a recording (as fast as possible or paced), the demo's simulated stream. The source stamps
//! each datagram's arrival and the pipeline measures the time from arrival until every sink has
//! the result (UDP `gl` datagrams are sent first, from this thread). Nothing here waits on a consumer: slow sinks drop
//! their oldest pending output (see [`crate::sink`]), never the input.

use crate::latency::LatencyHistogram;
use crate::sink::{Delivery, FileSink, SinkReport, Sinks};
use crate::source::{Admit, Consumer, Flow, FrameGate, SourceStats};
use crate::udp::KernelDrops;
use crate::{CliError, Result};
use fingertrack_core::output::FrameResult;
use fingertrack_core::tracker::{TrackStats, Tracker};
use fingertrack_dtrack::{FRAMED_MAGIC, Frame, write_framed_datagram};
use std::fmt::Write as _;
use std::net::UdpSocket;
use std::path::Path;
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
        self.input.watch_kernel_drops(KernelDrops::watch(socket));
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
        self.input.update_kernel_drops();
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
        self.input.update_kernel_drops();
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

/// The pipeline as a [`DatagramSource`](crate::source::DatagramSource) feeds it: each datagram
/// recorded (when asked), parsed, tracked and sent to the sinks before the next one is read.
impl Consumer for Pipeline {
    fn input_stats(&mut self) -> &mut SourceStats {
        &mut self.input
    }

    fn datagram(&mut self, datagram: &[u8], _received: Instant) -> Result<bool> {
        self.record(datagram)?;
        Ok(self.accept(datagram))
    }

    fn stream_time(&self) -> Option<f64> {
        self.frame.time()
    }

    fn use_frame(&mut self, arrival: Instant) -> Result<Flow> {
        self.admit(arrival)?;
        Ok(Flow::Continue)
    }

    fn after_receive(&mut self, now: Instant, draining: bool) -> Result<Flow> {
        if !draining {
            self.tick(now);
        }
        Ok(Flow::Continue)
    }

    fn progress(&mut self, percent: f64) {
        eprintln!("  {percent:5.1} %  {} frames", self.stats().frames);
    }
}
