//! Result sinks: each tracked frame to every output, the UDP `gl` datagram first.
//!
//! The sink is chosen by the form of `--output` (docs/output.md): a path ending in `.jsonl`
//! (JSON Lines, §5), `.openxr.jsonl` (the 26 OpenXR hand joints per hand, see
//! [`fingertrack_core::openxr`]) or `.dtrack` (DTrack `gl` datagrams, §6), `udp:HOST:PORT` (one
//! `gl` datagram per frame, unicast or multicast) or `ws:ADDR:PORT` (the browser viewer, see
//! [`crate::viewer`]; with [`Sinks::set_openxr`]'s `to_viewers` also `"type":"openxr"` messages).
//!
//! Every frame is formatted once per format into reused buffers. UDP datagrams leave first, from
//! the tracking thread itself, on non-blocking sockets. Files are written inline when tracking a
//! recording as fast as possible ([`Delivery::Blocking`]: nothing may be lost), and through a
//! writer thread with a bounded drop-oldest queue when the input is live or paced
//! ([`Delivery::Live`]: a stalled disk never holds up the input; drops are counted).

use crate::queue::{DropOldest, Pop};
use crate::udp::{SendStats, UdpSender, resolve};
use crate::viewer::{Viewer, ViewerConfig, ViewerStats};
use crate::{CliError, Result, err};
use fingertrack_core::gl::gl_hand;
use fingertrack_core::openxr::{OpenXrHands, RoomAxes};
use fingertrack_core::profile::Profile;
use fingertrack_core::output::{FrameResult, write_jsonl};
use fingertrack_dtrack::{Frame, GlHand, write_fixed, write_gl_datagram, write_u64};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What an `--output` argument names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SinkSpec {
    /// JSON Lines file.
    Jsonl(PathBuf),
    /// OpenXR hand joints, one JSON object per frame (`.openxr.jsonl`).
    OpenXr(PathBuf),
    /// DTrack `gl` datagrams, one after another, in a file.
    GlFile(PathBuf),
    /// DTrack `gl` datagrams sent to this address.
    Udp(SocketAddr),
    /// The browser viewer served on this address.
    Viewer(SocketAddr),
    /// Lab Streaming Layer streams, one per hand, named `NAME-<hand>` ([`crate::lsl`]).
    Lsl(String),
}

impl SinkSpec {
    /// The file this output writes, if it is a file.
    pub fn path(&self) -> Option<&Path> {
        match self {
            SinkSpec::Jsonl(p) | SinkSpec::OpenXr(p) | SinkSpec::GlFile(p) => Some(p),
            SinkSpec::Udp(_) | SinkSpec::Viewer(_) | SinkSpec::Lsl(_) => None,
        }
    }

    /// Parses one `--output` argument.
    pub fn parse(s: &str) -> Result<SinkSpec> {
        if let Some(addr) = s.strip_prefix("udp:") {
            return Ok(SinkSpec::Udp(resolve("output udp:", addr)?));
        }
        if let Some(addr) = s.strip_prefix("ws:") {
            return Ok(SinkSpec::Viewer(resolve("output ws:", addr)?));
        }
        if let Some(name) = s.strip_prefix("lsl:") {
            return Ok(SinkSpec::Lsl(name.to_string()));
        }
        if s.ends_with(".openxr.jsonl") {
            return Ok(SinkSpec::OpenXr(PathBuf::from(s)));
        }
        if s.ends_with(".jsonl") {
            return Ok(SinkSpec::Jsonl(PathBuf::from(s)));
        }
        if s.ends_with(".dtrack") {
            return Ok(SinkSpec::GlFile(PathBuf::from(s)));
        }
        err(format!("output {s:?}: unknown kind; expected a path ending in .jsonl, .openxr.jsonl or .dtrack, udp:HOST:PORT, ws:ADDR:PORT or lsl:NAME"))
    }
}

/// How file sinks get their data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delivery {
    /// Written by the tracking thread; nothing is ever dropped (recordings tracked at full speed).
    Blocking,
    /// Through a writer thread and a queue of at most this many pending frames, oldest dropped.
    Live { queue_frames: usize },
}

/// How long browsers get at the end to receive what is pending (Ctrl-C must end a run within 1 s).
pub const VIEWER_DRAIN: Duration = Duration::from_millis(300);

/// Frames a live file sink may lag behind (about 27 s at 300 Hz).
pub const FILE_QUEUE: usize = 8192;

/// Bytes a live file sink may hold pending, whatever the frames' sizes.
pub const FILE_QUEUE_BYTES: usize = 64 << 20;

/// How long finishing a live file waits for its writer without progress before giving up (a
/// stalled disk must not hold up the end of a run).
pub const FILE_FINISH_STALL: Duration = Duration::from_millis(500);

/// Buffers a live file sink keeps for its frames: the writer thread gives each back once
/// written, so the tracking thread copies a frame into one and allocates nothing (unless more
/// than this many frames are pending at once).
const FILE_BUFFERS: usize = 64;

/// The capacity each of those buffers starts with (a frame of two hands in JSONL takes ~2 KB).
const FILE_BUFFER_BYTES: usize = 4096;

enum Writer {
    Inline(BufWriter<File>),
    Queued {
        queue: Arc<DropOldest<Vec<u8>>>,
        /// Emptied buffers, given back by the writer thread.
        pool: Receiver<Vec<u8>>,
        thread: Option<JoinHandle<()>>,
        written: Arc<AtomicU64>,
    },
}

/// An output file written inline or by its own writer thread. A write error stops this file
/// only: a warning names it when it happens, later frames count as lost, and the error is kept
/// for the summary ([`FileSink::failure`]); the other outputs go on.
pub struct FileSink {
    path: PathBuf,
    label: String,
    writer: Writer,
    failure: Arc<Mutex<Option<String>>>,
    /// Frames not written because of the failure (inline writer).
    lost: u64,
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| CliError(format!("cannot create {}: {e}", dir.display())))?;
    }
    let f = File::create(path).map_err(|e| CliError(format!("cannot create {}: {e}", path.display())))?;
    Ok(BufWriter::with_capacity(1 << 16, f))
}

fn fail(failure: &Mutex<Option<String>>, label: &str, e: &std::io::Error) {
    let mut f = failure.lock().unwrap_or_else(PoisonError::into_inner);
    if f.is_none() {
        eprintln!("warning: {label}: {e}; nothing more is written to it, the other outputs go on");
        *f = Some(e.to_string());
    }
}

fn write_queued(mut w: BufWriter<File>, queue: &DropOldest<Vec<u8>>, pool: &SyncSender<Vec<u8>>, written: &AtomicU64, failure: &Mutex<Option<String>>, label: &str) {
    let result = (|| loop {
        match queue.pop_timeout(Duration::from_millis(200)) {
            Pop::Item(mut bytes) => {
                w.write_all(&bytes)?;
                written.fetch_add(1, Ordering::Relaxed);
                bytes.clear();
                let _ = pool.try_send(bytes);
            }
            // Idle: make what was written visible to readers of the file.
            Pop::Empty => w.flush()?,
            Pop::Closed => return w.flush(),
        }
    })();
    if let Err(e) = result {
        fail(failure, label, &e);
    }
    // After an error, later frames count as dropped instead of piling up.
    queue.close();
}

impl FileSink {
    /// Creates (truncates) the file; `label` names it in messages (e.g. `output x.jsonl`).
    pub fn create(path: &Path, delivery: Delivery) -> Result<FileSink> {
        FileSink::create_labelled(path, delivery, &format!("output {}", path.display()))
    }

    /// [`FileSink::create`] with the name used in warnings and the summary.
    pub fn create_labelled(path: &Path, delivery: Delivery, label: &str) -> Result<FileSink> {
        let w = create(path)?;
        let failure = Arc::new(Mutex::new(None));
        let writer = match delivery {
            Delivery::Blocking => Writer::Inline(w),
            Delivery::Live { queue_frames } => {
                let queue = Arc::new(DropOldest::with_bytes(queue_frames, FILE_QUEUE_BYTES));
                let written = Arc::new(AtomicU64::new(0));
                let (give_back, pool) = sync_channel(FILE_BUFFERS);
                for _ in 0..FILE_BUFFERS {
                    let _ = give_back.try_send(Vec::with_capacity(FILE_BUFFER_BYTES));
                }
                let (q, n, f, l) = (Arc::clone(&queue), Arc::clone(&written), Arc::clone(&failure), label.to_string());
                let thread = std::thread::Builder::new().name("file-writer".into()).spawn(move || write_queued(w, &q, &give_back, &n, &f, &l))?;
                Writer::Queued { queue, pool, thread: Some(thread), written }
            }
        };
        Ok(FileSink { path: path.to_path_buf(), label: label.to_string(), writer, failure, lost: 0 })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The name used in messages.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The error that stopped this file, if any.
    pub fn failure(&self) -> Option<String> {
        self.failure.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Writes (or queues) one frame's bytes. Never fails: a failing file is stopped and reported.
    /// A live file copies them into a buffer its writer thread gave back: no allocation while
    /// the writer keeps within [`FILE_BUFFERS`] frames.
    pub fn write(&mut self, bytes: &[u8]) {
        match &mut self.writer {
            Writer::Inline(w) => {
                if self.lost > 0 || self.failure.lock().unwrap_or_else(PoisonError::into_inner).is_some() {
                    self.lost += 1;
                } else if let Err(e) = w.write_all(bytes) {
                    fail(&self.failure, &self.label, &e);
                    self.lost += 1;
                }
            }
            Writer::Queued { queue, pool, .. } => {
                let mut buf = pool.try_recv().unwrap_or_default();
                buf.extend_from_slice(bytes);
                queue.push_sized(buf, bytes.len());
            }
        }
    }

    /// Frames dropped or lost so far: the file could not keep up, or failed.
    pub fn dropped(&self) -> u64 {
        match &self.writer {
            Writer::Inline(_) => self.lost,
            Writer::Queued { queue, .. } => queue.dropped(),
        }
    }

    /// Writes everything pending and closes the file. Waits for a live writer only while it
    /// makes progress (at most [`FILE_FINISH_STALL`] without); what it could not write then is
    /// counted as dropped. The error, if the file failed, names it.
    pub fn finish(&mut self) -> Result<()> {
        match &mut self.writer {
            Writer::Inline(w) => {
                if self.failure.lock().unwrap_or_else(PoisonError::into_inner).is_none()
                    && let Err(e) = w.flush()
                {
                    fail(&self.failure, &self.label, &e);
                }
            }
            Writer::Queued { queue, thread, written, .. } => {
                queue.close();
                if let Some(t) = thread.take() {
                    let mut last = (written.load(Ordering::Relaxed), Instant::now());
                    while !t.is_finished() {
                        let now = written.load(Ordering::Relaxed);
                        if now != last.0 {
                            last = (now, Instant::now());
                        } else if last.1.elapsed() >= FILE_FINISH_STALL {
                            break;
                        }
                        std::thread::sleep(Duration::from_millis(2));
                    }
                    if t.is_finished() {
                        let _ = t.join();
                    } else {
                        let pending = queue.len();
                        let e = std::io::Error::other(format!("the disk took no data for {} ms; {pending} frames pending were not written", FILE_FINISH_STALL.as_millis()));
                        fail(&self.failure, &self.label, &e);
                        self.lost += pending as u64;
                    }
                }
            }
        }
        match self.failure() {
            Some(e) => err(format!("{}: {e}", self.label)),
            None => Ok(()),
        }
    }

    /// Frames lost at the end (pending when a stalled writer was given up), beyond [`Self::dropped`].
    pub fn lost_at_finish(&self) -> u64 {
        match &self.writer {
            Writer::Inline(_) => 0,
            Writer::Queued { .. } => self.lost,
        }
    }
}

enum FileKind {
    Jsonl,
    OpenXr,
    Gl,
}

/// What the sinks did, for the summary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SinkReport {
    /// Per UDP destination.
    pub udp: Vec<(SocketAddr, SendStats)>,
    /// Per file: path and frames dropped.
    pub files: Vec<(PathBuf, u64)>,
    /// Per viewer: its address and counters.
    pub viewers: Vec<(SocketAddr, ViewerStats)>,
    /// Per LSL output: its summary line.
    pub lsl: Vec<String>,
    /// Files that failed: their label (`output PATH`) and the error.
    pub failed: Vec<(String, String)>,
}

impl SinkReport {
    /// Frames any sink dropped (slow file, slow browser, full UDP send buffer).
    pub fn dropped(&self) -> u64 {
        self.udp.iter().map(|(_, s)| s.dropped).sum::<u64>()
            + self.files.iter().map(|(_, d)| d).sum::<u64>()
            + self.viewers.iter().map(|(_, v)| v.dropped).sum::<u64>()
    }

    /// The failed outputs as one error, if any.
    pub fn error(&self) -> Option<CliError> {
        if self.failed.is_empty() {
            return None;
        }
        Some(CliError(self.failed.iter().map(|(l, e)| format!("{l} failed: {e}")).collect::<Vec<_>>().join("; ")))
    }

    /// One line per sink that is not a plain file without drops.
    pub fn summary(&self) -> String {
        let mut lines = Vec::new();
        for (addr, s) in &self.udp {
            lines.push(format!("output udp:{addr}: {} gl datagrams sent, {} dropped (send buffer full), {} send errors", s.sent, s.dropped, s.errors));
        }
        for (path, dropped) in self.files.iter().filter(|(_, d)| *d > 0) {
            let failed = self.failed.iter().any(|(l, _)| *l == format!("output {}", path.display()));
            let why = if failed { "not written after the failure below" } else { "the disk did not keep up" };
            lines.push(format!("output {}: {dropped} frames dropped ({why})", path.display()));
        }
        for (label, e) in &self.failed {
            lines.push(format!("{label} FAILED: {e}"));
        }
        for (addr, v) in &self.viewers {
            lines.push(format!(
                "viewer ws:{addr}: {} browser connection(s), {} messages sent, {} coalesced (newer of the same kind within one display interval), {} dropped for slow browsers, {} requests refused by the HTTP, Host or Origin rules, {} connections refused (server full), {} stalled browsers disconnected",
                v.connections, v.sent, v.coalesced, v.dropped, v.rejected, v.refused, v.stalled
            ));
        }
        lines.extend(self.lsl.iter().cloned());
        lines.join("\n")
    }
}

/// All outputs of a run.
pub struct Sinks {
    udp: Vec<UdpSender>,
    files: Vec<(FileSink, FileKind)>,
    viewers: Vec<Viewer>,
    jsonl: Vec<u8>,
    gl: Vec<u8>,
    input: Vec<u8>,
    gl_hands: Vec<GlHand>,
    calibrated_hands: u32,
    udp_errors_reported: u64,
    openxr: Option<OpenXrHands>,
    openxr_buf: Vec<u8>,
    openxr_to_viewers: bool,
    lsl: Vec<crate::lsl::LslOutput>,
}

impl Sinks {
    /// Opens every sink: creates files, opens UDP sockets, starts viewer servers (default limits,
    /// same-origin WebSockets only).
    pub fn open(specs: &[SinkSpec], calibrated_hands: u32, delivery: Delivery) -> Result<Sinks> {
        Sinks::open_with(specs, calibrated_hands, delivery, &ViewerConfig::default())
    }

    /// [`Sinks::open`] with the viewers' limits and allowed origins.
    pub fn open_with(specs: &[SinkSpec], calibrated_hands: u32, delivery: Delivery, viewer: &ViewerConfig) -> Result<Sinks> {
        let mut s = Sinks {
            udp: Vec::new(),
            files: Vec::new(),
            viewers: Vec::new(),
            jsonl: Vec::with_capacity(4096),
            gl: Vec::with_capacity(2048),
            input: Vec::with_capacity(1024),
            gl_hands: Vec::new(),
            calibrated_hands,
            udp_errors_reported: 0,
            openxr: None,
            openxr_buf: Vec::new(),
            openxr_to_viewers: false,
            lsl: Vec::new(),
        };
        for spec in specs {
            match spec {
                SinkSpec::Jsonl(p) => s.files.push((FileSink::create(p, delivery)?, FileKind::Jsonl)),
                SinkSpec::OpenXr(p) => s.files.push((FileSink::create(p, delivery)?, FileKind::OpenXr)),
                SinkSpec::GlFile(p) => s.files.push((FileSink::create(p, delivery)?, FileKind::Gl)),
                SinkSpec::Udp(addr) => s.udp.push(UdpSender::open(*addr)?),
                SinkSpec::Viewer(addr) => s.viewers.push(Viewer::start_with(*addr, viewer.clone())?),
                SinkSpec::Lsl(name) => s.lsl.push(crate::lsl::LslOutput::open(name)?),
            }
        }
        Ok(s)
    }

    /// Gives the OpenXR joint output the profile the hands are tracked with (for the derived
    /// palm, wrist and metacarpal joints) and the room's axes. Needed before the first
    /// [`Sinks::write`] when an `.openxr.jsonl` output is open, or with `to_viewers` (every
    /// viewer then also gets a `{"type":"openxr",…}` message per frame).
    pub fn set_openxr(&mut self, profile: &Profile, axes: RoomAxes, to_viewers: bool) {
        self.openxr = Some(OpenXrHands::new(profile, axes));
        self.openxr_buf.reserve(8192);
        self.openxr_to_viewers = to_viewers;
    }

    /// Gives the LSL outputs the device's hands (one stream each) and the nominal frame rate.
    /// Needed before the first [`Sinks::write`] when an `lsl:` output is open.
    pub fn describe_hands(&mut self, device: &fingertrack_core::device::DeviceConfig, nominal_rate_hz: Option<f64>) -> Result<()> {
        self.lsl.iter_mut().try_for_each(|l| l.describe(device, nominal_rate_hz))
    }

    /// Adds a viewer started by the caller (e.g. the demo's, with its port fallback).
    pub fn add_viewer(&mut self, viewer: Viewer) {
        self.viewers.push(viewer);
    }

    /// The viewers being served (to print their addresses).
    pub fn viewers(&self) -> &[Viewer] {
        &self.viewers
    }

    /// Hands one frame's result to every sink. `input` is the frame it came from (sent to
    /// viewers as an `input` message: the hand targets and the `3d` points).
    pub fn write(&mut self, result: &FrameResult, input: Option<&Frame>) -> Result<()> {
        let wants_gl = !self.udp.is_empty() || self.files.iter().any(|(_, k)| matches!(k, FileKind::Gl));
        if wants_gl {
            self.gl.clear();
            self.gl_hands.clear();
            self.gl_hands.extend(result.hands.iter().filter(|h| h.tracked).map(gl_hand));
            write_gl_datagram(&mut self.gl, result.frame, result.ts, self.calibrated_hands, &self.gl_hands);
            for u in &mut self.udp {
                if let Some(e) = u.send(&self.gl) {
                    self.udp_errors_reported += 1;
                    if self.udp_errors_reported <= 5 {
                        eprintln!("warning: output udp:{}: {e} (counted; sending goes on)", u.dest());
                    }
                }
            }
        }
        let wants_jsonl = !self.viewers.is_empty() || self.files.iter().any(|(_, k)| matches!(k, FileKind::Jsonl));
        if wants_jsonl {
            self.jsonl.clear();
            write_jsonl(&mut self.jsonl, result);
        }
        let wants_openxr = self.files.iter().any(|(_, k)| matches!(k, FileKind::OpenXr));
        if wants_openxr || (self.openxr_to_viewers && !self.viewers.is_empty()) {
            let Some(openxr) = self.openxr.as_mut() else {
                return err("an .openxr.jsonl output needs the hand profile (Sinks::set_openxr was not called)");
            };
            self.openxr_buf.clear();
            openxr.write_jsonl(&mut self.openxr_buf, result);
        }
        for l in &mut self.lsl {
            l.push(result)?;
        }
        for (f, kind) in &mut self.files {
            f.write(match kind {
                FileKind::Jsonl => &self.jsonl,
                FileKind::OpenXr => &self.openxr_buf,
                FileKind::Gl => &self.gl,
            });
        }
        if !self.viewers.is_empty() {
            let object = self.jsonl.strip_suffix(b"\n").unwrap_or(&self.jsonl);
            for v in &self.viewers {
                v.publish_bytes(object);
            }
            if self.openxr_to_viewers
                && let Some(openxr) = self.openxr.as_mut()
            {
                self.input.clear();
                openxr.write_object(&mut self.input, result, Some("openxr"));
                for v in &self.viewers {
                    v.publish_bytes(&self.input);
                }
            }
            if let Some(frame) = input {
                self.input.clear();
                write_input_message(&mut self.input, frame);
                for v in &self.viewers {
                    v.publish_bytes(&self.input);
                }
            }
        }
        Ok(())
    }

    /// Sends an extra typed message (a JSON object with a `"type"` key) to every viewer.
    pub fn publish(&self, message: String) {
        if self.viewers.is_empty() {
            return;
        }
        let m = tungstenite::Utf8Bytes::from(message);
        for v in &self.viewers {
            v.publish(m.clone());
        }
    }

    /// Counters so far.
    pub fn report(&self) -> SinkReport {
        SinkReport {
            udp: self.udp.iter().map(|u| (u.dest(), u.stats)).collect(),
            files: self.files.iter().map(|(f, _)| (f.path().to_path_buf(), f.dropped() + f.lost_at_finish())).collect(),
            viewers: self.viewers.iter().map(|v| (v.local_addr(), v.stats())).collect(),
            lsl: self.lsl.iter().map(|l| l.summary()).collect(),
            failed: self.files.iter().filter_map(|(f, _)| f.failure().map(|e| (f.label().to_string(), e))).collect(),
        }
    }

    /// Flushes files, lets browsers receive what is pending (at most [`VIEWER_DRAIN`]), closes
    /// everything. Every sink is finished even when some failed; the failures are in
    /// [`SinkReport::failed`] (see [`SinkReport::error`]).
    pub fn finish(mut self) -> Result<SinkReport> {
        for (f, _) in &mut self.files {
            // A failure is kept in the sink and reported below.
            let _ = f.finish();
        }
        let mut report = self.report();
        report.viewers = self.viewers.drain(..).map(|v| (v.local_addr(), v.shutdown(VIEWER_DRAIN))).collect();
        Ok(report)
    }
}

/// The viewer's `input` message: the frame's hand targets (position mm, rotation matrix column by
/// column) and its `3d` points, room coordinates.
/// `{"type":"input","frame":N,"bodies":[{"id":0,"quality":1.000,"position":[x,y,z],"rotation":[b0,…,b8]}],"markers":[[x,y,z],…]}`
pub fn write_input_message(out: &mut Vec<u8>, frame: &Frame) {
    fn list(out: &mut Vec<u8>, values: &[f64], decimals: u32) {
        out.push(b'[');
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            write_fixed(out, if v.is_finite() { *v } else { 0.0 }, decimals);
        }
        out.push(b']');
    }
    out.extend_from_slice(b"{\"type\":\"input\",\"frame\":");
    write_u64(out, frame.number);
    out.extend_from_slice(b",\"bodies\":[");
    for (i, b) in frame.bodies.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(b"{\"id\":");
        write_u64(out, u64::from(b.id));
        out.extend_from_slice(b",\"quality\":");
        write_fixed(out, if b.quality.is_finite() { b.quality } else { -1.0 }, 3);
        out.extend_from_slice(b",\"position\":");
        list(out, &b.position, 3);
        out.extend_from_slice(b",\"rotation\":");
        list(out, &b.rotation, 6);
        out.push(b'}');
    }
    out.extend_from_slice(b"],\"markers\":[");
    for (i, m) in frame.markers.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        list(out, &m.position, 3);
    }
    out.extend_from_slice(b"]}");
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_dtrack::{Body, Marker};

    #[test]
    fn output_kinds_by_form() {
        assert_eq!(SinkSpec::parse("a/b.jsonl").unwrap(), SinkSpec::Jsonl("a/b.jsonl".into()));
        assert_eq!(SinkSpec::parse("b.dtrack").unwrap(), SinkSpec::GlFile("b.dtrack".into()));
        assert_eq!(SinkSpec::parse("udp:127.0.0.1:5000").unwrap(), SinkSpec::Udp("127.0.0.1:5000".parse().unwrap()));
        assert_eq!(SinkSpec::parse("udp:[::1]:5001").unwrap(), SinkSpec::Udp("[::1]:5001".parse().unwrap()));
        assert_eq!(SinkSpec::parse("udp:239.1.2.3:5002").unwrap(), SinkSpec::Udp("239.1.2.3:5002".parse().unwrap()));
        assert_eq!(SinkSpec::parse("ws:127.0.0.1:8080").unwrap(), SinkSpec::Viewer("127.0.0.1:8080".parse().unwrap()));
        assert_eq!(SinkSpec::parse("r.openxr.jsonl").unwrap(), SinkSpec::OpenXr("r.openxr.jsonl".into()));
        assert_eq!(SinkSpec::parse("lsl:fingertrack").unwrap(), SinkSpec::Lsl("fingertrack".into()));
        for bad in ["udp:127.0.0.1", "udp:nohost:port", "ws:", "x.txt", "openxr"] {
            assert!(SinkSpec::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn input_message_carries_targets_and_points() {
        let frame = Frame {
            number: 42,
            bodies: vec![Body { id: 0, quality: 1.0, position: [1.0, -2.5, 3.0], rotation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] }],
            markers: vec![Marker { id: 7, quality: 1.0, position: [10.0, 20.0, f64::NAN] }],
            ..Frame::default()
        };
        let mut out = Vec::new();
        write_input_message(&mut out, &frame);
        assert_eq!(
            String::from_utf8(out).unwrap(),
            concat!(
                r#"{"type":"input","frame":42,"bodies":[{"id":0,"quality":1.000,"position":[1.000,-2.500,3.000],"#,
                r#""rotation":[1.000000,0.000000,0.000000,0.000000,1.000000,0.000000,0.000000,0.000000,1.000000]}],"#,
                r#""markers":[[10.000,20.000,0.000]]}"#
            )
        );
    }
}
