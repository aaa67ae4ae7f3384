//! The browser viewer: one port serves the page (`/`, `/viewer.js`) and a WebSocket (`/ws`) that
//! streams the frames' JSON Lines objects (docs/output.md), one text message per frame, at most
//! at a display rate (60 Hz by default: newer frames supersede older ones not yet forwarded).
//!
//! Extra message types carry what the JSONL object does not: every message that is not a frame
//! has a `"type"` key (frames never do). `input` (the frame's raw hand targets and `3d` points),
//! `status` (once a second: rates, latency, drops) and `demo` (the error against the simulator's
//! truth). The page is hand-written (Canvas 2-D, no third-party code) and embedded in the binary;
//! nothing loads from the network.
//!
//! The server is built to survive hostile and slow clients (docs/live.md):
//! - requests are read by [`crate::http`] with hard limits (request line, head size, field count,
//!   a 5 s deadline for the head), GET and HEAD only, no request body ever read, one request per
//!   connection;
//! - at most [`ViewerConfig::max_pending`] connections may be sending their request (or taking
//!   their answer) at once and at most [`ViewerConfig::max_clients`] WebSockets be open; more are
//!   refused (503, counted);
//! - the Host must be an IP address, `localhost` or the host of an `--allow-origin` entry (no DNS
//!   rebinding), and a WebSocket's Origin, when sent, must be the page's own origin or listed;
//! - every answer has a 2 s deadline; a browser that reads nothing for
//!   [`ViewerConfig::stall_timeout`] is disconnected (counted).
//!
//! Threads: one, whatever the number of connections. It owns the listening socket, every
//! connection whose request is being read or answered, and every open WebSocket, all
//! non-blocking, and waits for their readiness with `poll(2)` (elsewhere than Unix it sleeps a
//! few milliseconds and tries them all). It wakes once per display interval
//! ([`ViewerConfig::display_rate_hz`]) to take the messages the tracking thread published (the
//! tracking thread never wakes it: one lock-free send per message, no system call), keeps the
//! newest of each kind (the others counted as coalesced), appends them to every browser's queue
//! of [`CLIENT_QUEUE`] messages (the oldest dropped, counted, when a browser falls behind) and
//! writes each browser what its socket takes; between ticks it wakes only when a socket is ready
//! (a request arriving, a browser's socket taking bytes again, a close) or a deadline passes. A
//! slow or stalled browser loses old frames and never holds up tracking, other browsers or
//! shutdown. The thread runs in the background ([`background_priority`]).

use crate::http::{HeadReader, Limits, Progress, Refusal, Request, refusal_response, response};
use crate::{CliError, Result};
use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, Utf8Bytes, WebSocket};

/// The page, embedded at build time.
pub const INDEX_HTML: &str = include_str!("../viewer/index.html");
/// The page's renderer and WebSocket client.
pub const VIEWER_JS: &str = include_str!("../viewer/viewer.js");

/// Frames a browser may lag behind before its oldest pending frames are dropped.
pub const CLIENT_QUEUE: usize = 256;

/// Messages the server thread may lag behind the tracking thread before new ones are dropped
/// (counted).
pub const HUB_QUEUE: usize = 1024;

/// Default [`ViewerConfig::display_rate_hz`]: a common display's refresh rate.
pub const DISPLAY_RATE_HZ: f64 = 60.0;

/// Without a display rate (every message forwarded), how often the server thread looks for new
/// messages while browsers are connected (the tracking thread never wakes it: one lock-free send
/// per message, no system call).
const HUB_POLL: Duration = Duration::from_millis(4);

/// How long a closing connection may take to send what is pending and its close frame.
const CLOSE_GRACE: Duration = Duration::from_millis(250);

/// Limits and access rules of a viewer server.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewerConfig {
    /// Origins (`http://host:port`, as a browser sends them) allowed to open the WebSocket besides
    /// the page's own; their hosts are also allowed in the Host field.
    pub allow_origins: Vec<String>,
    /// Most WebSockets open at once.
    pub max_clients: usize,
    /// Most connections sending their request at once.
    pub max_pending: usize,
    /// Time a connection has to send its complete request head.
    pub head_timeout: Duration,
    /// A browser whose socket accepts nothing for this long is disconnected.
    pub stall_timeout: Duration,
    /// Size limits of a request head.
    pub limits: Limits,
    /// Most messages of one kind (frame, `input`, `status`, `demo`) forwarded to the browsers per
    /// second: a browser draws at most at its display rate, so of the messages of one kind
    /// published within one interval only the newest is forwarded and the others are counted as
    /// coalesced. 0 forwards every message.
    pub display_rate_hz: f64,
}

impl Default for ViewerConfig {
    fn default() -> ViewerConfig {
        ViewerConfig {
            allow_origins: Vec::new(),
            max_clients: 128,
            max_pending: 32,
            head_timeout: Duration::from_secs(5),
            stall_timeout: Duration::from_secs(10),
            limits: Limits::default(),
            display_rate_hz: DISPLAY_RATE_HZ,
        }
    }
}

impl ViewerConfig {
    /// Checks and normalises `--allow-origin` values (`http://host[:port]` or `https://…`).
    pub fn with_origins(origins: &[String]) -> Result<ViewerConfig> {
        let mut allow = Vec::new();
        for o in origins {
            let n = o.trim().trim_end_matches('/').to_ascii_lowercase();
            let host = n.strip_prefix("http://").or_else(|| n.strip_prefix("https://"));
            match host {
                Some(h) if !h.is_empty() && !h.contains('/') && !h.contains('*') => allow.push(n),
                _ => return Err(CliError(format!("--allow-origin {o:?}: expected an origin such as http://mylab-pc:8080"))),
            }
        }
        Ok(ViewerConfig { allow_origins: allow, ..ViewerConfig::default() })
    }
}

struct Shared {
    config: ViewerConfig,
    /// Messages published, handed on or coalesced by the server thread, and dropped because it
    /// lagged [`HUB_QUEUE`] messages behind.
    hub_pushed: AtomicU64,
    hub_done: AtomicU64,
    hub_dropped: AtomicU64,
    /// Messages superseded by a newer one of their kind within one display interval.
    coalesced: AtomicU64,
    /// Places taken by browsers: open WebSockets and upgrades being answered (read by the
    /// tracking thread without a lock).
    client_count: AtomicUsize,
    /// WebSockets open.
    open: AtomicUsize,
    /// Messages in the browsers' queues, not yet written to their sockets.
    queued: AtomicUsize,
    stopping: AtomicBool,
    connections: AtomicU64,
    sent: AtomicU64,
    /// Messages dropped for slow browsers, and those a browser had not received when it left.
    dropped: AtomicU64,
    refused: AtomicU64,
    rejected: AtomicU64,
    stalled: AtomicU64,
}

/// Counters of a viewer server.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewerStats {
    /// Browsers connected now.
    pub clients: usize,
    /// WebSocket connections accepted so far.
    pub connections: u64,
    /// Messages written to browsers.
    pub sent: u64,
    /// Messages dropped because a browser was too slow (oldest first).
    pub dropped: u64,
    /// Messages not forwarded because a newer one of the same kind was published within the same
    /// display interval ([`ViewerConfig::display_rate_hz`]); counted once, not per browser.
    pub coalesced: u64,
    /// Connections refused because the server was full (503).
    pub refused: u64,
    /// Requests refused by the HTTP, Host or Origin rules (4xx).
    pub rejected: u64,
    /// Browsers disconnected because they read nothing for the stall time-out.
    pub stalled: u64,
}

/// A running viewer server.
pub struct Viewer {
    addr: SocketAddr,
    shared: Arc<Shared>,
    hub: SyncSender<Published>,
    /// Buffers the server thread has emptied, for the tracking thread to fill again (it then
    /// allocates nothing per message).
    pool: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<()>>,
}

impl Viewer {
    /// Serves the viewer on `addr` (port 0 picks a free port) with the default limits. A port in
    /// use is a clear error.
    pub fn start(addr: SocketAddr) -> Result<Viewer> {
        Viewer::start_with(addr, ViewerConfig::default())
    }

    /// Serves the viewer on `addr` with `config`'s limits and allowed origins.
    pub fn start_with(addr: SocketAddr, config: ViewerConfig) -> Result<Viewer> {
        let listener = TcpListener::bind(addr).map_err(|e| {
            if e.kind() == ErrorKind::AddrInUse {
                CliError(format!(
                    "viewer: port {} on {} is already in use (another fingertrack?); choose another with --port N (0 picks a free one)",
                    addr.port(),
                    addr.ip()
                ))
            } else {
                CliError(format!("viewer: cannot listen on {addr}: {e}"))
            }
        })?;
        let addr = listener.local_addr()?;
        listener.set_nonblocking(true).map_err(|e| CliError(format!("viewer: cannot serve on {addr}: {e}")))?;
        let shared = Arc::new(Shared {
            config,
            hub_pushed: AtomicU64::new(0),
            hub_done: AtomicU64::new(0),
            hub_dropped: AtomicU64::new(0),
            coalesced: AtomicU64::new(0),
            client_count: AtomicUsize::new(0),
            open: AtomicUsize::new(0),
            queued: AtomicUsize::new(0),
            stopping: AtomicBool::new(false),
            connections: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            stalled: AtomicU64::new(0),
        });
        let (hub, hub_rx) = std::sync::mpsc::sync_channel(HUB_QUEUE);
        let (pool_tx, pool) = std::sync::mpsc::sync_channel(HUB_QUEUE);
        let thread = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new().name("viewer".into()).spawn(move || Server::new(listener, hub_rx, pool_tx, shared).run())?
        };
        Ok(Viewer { addr, shared, hub, pool, thread: Some(thread) })
    }

    /// The address actually listened on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address for a browser on this machine.
    pub fn url(&self) -> String {
        let ip = self.addr.ip();
        let host = if ip.is_unspecified() {
            if ip.is_ipv4() { "127.0.0.1".to_string() } else { "[::1]".to_string() }
        } else if ip.is_ipv6() {
            format!("[{ip}]")
        } else {
            ip.to_string()
        };
        format!("http://{host}:{}/", self.addr.port())
    }

    /// Sends one message (a JSONL object without its newline, or an extra typed message) to
    /// every connected browser. Never blocks, never waits for a lock a viewer thread may hold
    /// and never makes a system call: one lock-free send to the server thread (dropped and
    /// counted if it lags [`HUB_QUEUE`] messages behind).
    pub fn publish(&self, message: Utf8Bytes) {
        let s = &self.shared;
        if s.client_count.load(Ordering::Relaxed) == 0 {
            return;
        }
        s.hub_pushed.fetch_add(1, Ordering::Relaxed);
        if self.hub.try_send(Published::Message(message)).is_err() {
            s.hub_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// [`Viewer::publish`] of UTF-8 text given as bytes (invalid UTF-8 is replaced), copied into a
    /// buffer the server thread gives back: the tracking thread allocates nothing once the
    /// buffers exist, and frees nothing the server thread allocated.
    pub fn publish_bytes(&self, text: &[u8]) {
        let s = &self.shared;
        if s.client_count.load(Ordering::Relaxed) == 0 {
            return;
        }
        let mut buf = self.pool.try_recv().unwrap_or_else(|_| Vec::with_capacity(4096));
        buf.clear();
        buf.extend_from_slice(text);
        s.hub_pushed.fetch_add(1, Ordering::Relaxed);
        if self.hub.try_send(Published::Text(buf)).is_err() {
            s.hub_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn hub_pending(&self) -> bool {
        let s = &self.shared;
        s.hub_pushed.load(Ordering::Relaxed) > s.hub_done.load(Ordering::Relaxed) + s.hub_dropped.load(Ordering::Relaxed)
    }

    /// Browsers connected now.
    pub fn clients(&self) -> usize {
        self.shared.open.load(Ordering::Relaxed)
    }

    /// Waits until at least `n` browsers are connected; false on timeout.
    pub fn wait_for_clients(&self, n: usize, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.clients() < n {
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        true
    }

    /// Waits until the server thread has handed every published message to the browsers'
    /// queues; false on timeout.
    pub fn settle(&self, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.hub_pending() {
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    /// Counters so far.
    pub fn stats(&self) -> ViewerStats {
        let s = &self.shared;
        ViewerStats {
            clients: s.open.load(Ordering::Relaxed),
            connections: s.connections.load(Ordering::Relaxed),
            sent: s.sent.load(Ordering::Relaxed),
            dropped: s.hub_dropped.load(Ordering::Relaxed) + s.dropped.load(Ordering::Relaxed),
            coalesced: s.coalesced.load(Ordering::Relaxed),
            refused: s.refused.load(Ordering::Relaxed),
            rejected: s.rejected.load(Ordering::Relaxed),
            stalled: s.stalled.load(Ordering::Relaxed),
        }
    }

    /// Sends what is pending (waiting at most `timeout`), closes every connection and stops
    /// serving. Returns within `timeout` plus a fraction of a second whatever the browsers do.
    pub fn shutdown(mut self, timeout: Duration) -> ViewerStats {
        let start = Instant::now();
        while start.elapsed() < timeout && (self.hub_pending() || self.shared.queued.load(Ordering::Relaxed) > 0) {
            std::thread::sleep(Duration::from_millis(5));
        }
        self.stop();
        self.stats()
    }

    /// Stops the server thread: it hands on what was published, writes what the sockets take
    /// and the close frames within [`CLOSE_GRACE`], and ends.
    fn stop(&mut self) {
        self.shared.stopping.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Puts the calling thread in the background: the viewer's thread calls it so that serving
/// browsers never delays a frame. Elsewhere than Linux a no-op.
///
/// On Linux the thread becomes `SCHED_BATCH` at nice 19 with the shortest time slice the kernel
/// grants (0.1 ms; `sched_attr.sched_runtime`, Linux 6.12 and later). Nice 19 alone is not
/// enough: the EEVDF scheduler (Linux 6.6 and later) lets a runnable low-weight thread take the
/// core whenever the tracking thread has just used more than its share (an ineligible task waits
/// however high its weight), and then the low-weight thread keeps the core for a whole default
/// slice (about 1.5 ms on 2 cores). With 0.1 ms slices it gives the core back within 0.1 ms.
/// Where the kernel refuses the slice (older kernels), nice 19 is set alone.
pub fn background_priority() {
    #[cfg(target_os = "linux")]
    {
        /// `struct sched_attr` of sched_setattr(2), its first version (48 bytes).
        #[repr(C)]
        struct SchedAttr {
            size: u32,
            policy: u32,
            flags: u64,
            nice: i32,
            priority: u32,
            runtime_ns: u64,
            deadline_ns: u64,
            period_ns: u64,
        }
        let attr = SchedAttr { size: 48, policy: libc::SCHED_BATCH as u32, flags: 0, nice: 19, priority: 0, runtime_ns: 100_000, deadline_ns: 0, period_ns: 0 };
        // SAFETY: sched_setattr on the calling thread (pid 0) with a valid, fully initialised
        // attribute struct whose size field matches its layout; it only changes this thread's
        // scheduling, and lowering it needs no privilege.
        let set = unsafe { libc::syscall(libc::SYS_sched_setattr, 0, &attr as *const SchedAttr, 0) } == 0;
        if !set {
            // SAFETY: setpriority on the calling thread (who = 0) only changes its nice value.
            unsafe {
                libc::setpriority(libc::PRIO_PROCESS, 0, 19);
            }
        }
    }
}

/// The host part of a Host field or of an origin's authority (brackets kept for IPv6).
fn host_of(authority: &str) -> &str {
    if authority.starts_with('[') {
        return authority.find(']').map_or(authority, |i| &authority[..=i]);
    }
    authority.rsplit_once(':').map_or(authority, |(h, _)| h)
}

/// The Host rule: an IP address, `localhost`, or the host of an allowed origin. A name that an
/// attacker's DNS could point at this machine is refused.
pub fn host_allowed(host_field: &str, allow_origins: &[String]) -> bool {
    let host = host_of(host_field.trim()).to_ascii_lowercase();
    if host.is_empty() {
        return false;
    }
    if host == "localhost" || host.trim_start_matches('[').trim_end_matches(']').parse::<IpAddr>().is_ok() {
        return true;
    }
    allow_origins.iter().any(|o| {
        let authority = o.split_once("://").map_or(o.as_str(), |(_, a)| a);
        host_of(authority) == host
    })
}

/// The Origin rule for the WebSocket: none sent (not a browser), the page's own origin
/// (`http://` + the Host field), or an allowed origin.
pub fn origin_allowed(origin: Option<&str>, host_field: &str, allow_origins: &[String]) -> bool {
    let Some(origin) = origin else { return true };
    let origin = origin.trim().trim_end_matches('/').to_ascii_lowercase();
    origin == format!("http://{}", host_field.trim().to_ascii_lowercase()) || allow_origins.contains(&origin)
}

fn page(path: &str) -> Option<(&'static str, &'static str)> {
    match path {
        "/" | "/index.html" => Some((INDEX_HTML, "text/html; charset=utf-8")),
        "/viewer.js" => Some((VIEWER_JS, "text/javascript; charset=utf-8")),
        _ => None,
    }
}

fn refused(status: u16, reason: &'static str) -> Refusal {
    Refusal { status, reason }
}

/// What a request asks for, after the rules.
enum Route {
    Answer(Vec<u8>),
    Upgrade(String),
}

fn route(req: &Request, shared: &Shared) -> std::result::Result<Route, Refusal> {
    let allow = &shared.config.allow_origins;
    let host = req.field("Host").unwrap_or("");
    // HTTP/1.0 without Host: the address itself was used.
    let addressed_by_ip = host.is_empty() && req.minor == 0;
    if !addressed_by_ip && !host_allowed(host, allow) {
        return Err(refused(403, "Host not allowed (use an IP address, localhost, or --allow-origin)"));
    }
    let head_only = req.method == "HEAD";
    if req.path() == "/ws" {
        if head_only || !req.has_token("Upgrade", "websocket") || !req.has_token("Connection", "upgrade") {
            return Err(refused(426, "/ws is a WebSocket"));
        }
        if req.field("Sec-WebSocket-Version").map(str::trim) != Some("13") {
            return Err(refused(426, "WebSocket version 13 only"));
        }
        let key = req.field("Sec-WebSocket-Key").unwrap_or("").trim();
        if key.len() != 24 || !key.ends_with("==") || !key.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'+' || b == b'/' || b == b'=') {
            return Err(refused(400, "missing or malformed Sec-WebSocket-Key"));
        }
        if !origin_allowed(req.field("Origin"), host, allow) {
            return Err(refused(403, "Origin not allowed (same origin only, or --allow-origin)"));
        }
        // The browser's place is taken now (atomically), so that the cap holds however many
        // upgrades arrive at once; given back if the handshake fails.
        let taken = shared.client_count.fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| (n < shared.config.max_clients).then_some(n + 1));
        if taken.is_err() {
            return Err(refused(503, "the viewer is serving as many browsers as it allows"));
        }
        return Ok(Route::Upgrade(tungstenite::handshake::derive_accept_key(key.as_bytes())));
    }
    match page(req.path()) {
        Some((body, mime)) => Ok(Route::Answer(response(200, &[("Content-Type", mime)], body.as_bytes(), head_only))),
        None => Ok(Route::Answer(response(404, &[("Content-Type", "text/plain; charset=utf-8")], b"not found\n", head_only))),
    }
}


/// What the tracking thread hands the server thread.
enum Published {
    Message(Utf8Bytes),
    /// Text in a pooled buffer (returned to the pool once copied).
    Text(Vec<u8>),
}

/// The kind of a message: the value of its leading `"type"` key, or "" for a frame (which has
/// none).
fn kind(message: &str) -> &str {
    message.strip_prefix("{\"type\":\"").and_then(|rest| rest.split('"').next()).unwrap_or("")
}

/// Readiness of a socket as `poll(2)` reports it.
#[cfg(unix)]
mod ready {
    pub const IN: i16 = libc::POLLIN;
    pub const OUT: i16 = libc::POLLOUT;
}
#[cfg(not(unix))]
mod ready {
    pub const IN: i16 = 1;
    pub const OUT: i16 = 4;
}

/// Something to read, or an error or hang-up (which a read reports).
fn readable(r: i16) -> bool {
    r & !ready::OUT != 0
}

/// Room to write, or an error or hang-up (which a write reports).
fn writable(r: i16) -> bool {
    r & !ready::IN != 0
}

#[cfg(unix)]
type PollFd = libc::pollfd;

#[cfg(unix)]
fn poll_fd(socket: &impl std::os::fd::AsRawFd, events: i16) -> PollFd {
    libc::pollfd { fd: socket.as_raw_fd(), events, revents: 0 }
}

/// Waits until one of `fds` is ready or `timeout` passes (rounded up to whole milliseconds, so
/// that a deadline is never woken for early). A signal ends the wait early with nothing ready.
#[cfg(unix)]
fn wait(fds: &mut [PollFd], timeout: Duration) {
    let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as i32;
    // SAFETY: `fds` is a valid, exclusively borrowed array of `fds.len()` pollfd structs for the
    // whole call; poll only writes their `revents` fields.
    let n = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) };
    if n < 0 {
        fds.iter_mut().for_each(|f| f.revents = 0);
    }
}

#[cfg(not(unix))]
struct PollFd {
    events: i16,
    revents: i16,
}

#[cfg(not(unix))]
fn poll_fd<S>(_socket: &S, events: i16) -> PollFd {
    PollFd { events, revents: 0 }
}

/// Without `poll(2)`: sleeps a few milliseconds and reports every socket ready (each operation is
/// non-blocking and takes "would block" as an answer).
#[cfg(not(unix))]
fn wait(fds: &mut [PollFd], timeout: Duration) {
    std::thread::sleep(timeout.min(Duration::from_millis(4)));
    fds.iter_mut().for_each(|f| f.revents = f.events);
}

/// How long a closed connection may still send before its socket is dropped, and how much of it
/// is read meanwhile (so that the answer is not lost to a reset while the client is still
/// sending).
const LINGER: Duration = Duration::from_millis(100);
const LINGER_BYTES: usize = 64 * 1024;

/// Time a client has to take an answer (the page, a refusal, the WebSocket handshake).
const ANSWER_TIMEOUT: Duration = Duration::from_secs(2);

/// Longest wait of the server thread when nothing is due: how soon it sees the server stop.
const IDLE_WAIT: Duration = Duration::from_millis(100);

/// Browsers written in one turn, and the most turns within one display interval: writing every
/// browser at once would wake them all at once (and a browser on this machine then competes with
/// the tracking thread for the cores as a crowd); spread over the interval, each turn is short
/// and so is each burst of browsers woken by it.
const BROWSERS_PER_TURN: usize = 16;
const MAX_TURNS: usize = 8;

/// Messages a browser may send (only a close or a ping matters) read per wake-up, so that one
/// that sends without pause cannot keep the thread from the others.
const READS_PER_WAKE: usize = 16;

/// Where a connection that is not (yet) a WebSocket is.
enum Phase {
    /// Its request head is arriving.
    Head { head: HeadReader, deadline: Instant },
    /// Its answer is being written; then it is closed, or becomes a WebSocket (`upgrade`, its
    /// browser's place taken).
    Answer { bytes: Vec<u8>, at: usize, deadline: Instant, upgrade: bool },
    /// Answered and shut for writing: what it still sends is read and discarded, briefly.
    Linger { until: Instant, left: usize },
}

struct Conn {
    stream: TcpStream,
    phase: Phase,
    /// Readiness from the last wait.
    ready: i16,
}

enum Step {
    Keep,
    Close,
    Upgraded,
}

impl Conn {
    fn events(&self) -> i16 {
        match self.phase {
            Phase::Answer { .. } => ready::OUT,
            Phase::Head { .. } | Phase::Linger { .. } => ready::IN,
        }
    }

    fn answer(&mut self, bytes: Vec<u8>, upgrade: bool, now: Instant) {
        self.phase = Phase::Answer { bytes, at: 0, deadline: now + ANSWER_TIMEOUT, upgrade };
        // A fresh socket takes a short answer at once: try without waiting for readiness.
        self.ready |= ready::OUT;
    }

    /// Moves the connection on as far as its socket allows now.
    fn step(&mut self, shared: &Shared, now: Instant) -> Step {
        if let Phase::Head { head, deadline } = &mut self.phase {
            let deadline = *deadline;
            let progress = if readable(self.ready) { head.read_from(&mut self.stream, &shared.config.limits) } else { Progress::More };
            match progress {
                Progress::More if now >= deadline => {
                    shared.rejected.fetch_add(1, Ordering::Relaxed);
                    self.answer(refusal_response(refused(408, "the request head did not arrive in time")), false, now);
                }
                Progress::More => return Step::Keep,
                Progress::Gone => return Step::Close,
                Progress::Refused(r) => {
                    shared.rejected.fetch_add(1, Ordering::Relaxed);
                    self.answer(refusal_response(r), false, now);
                }
                Progress::Done(req) => match route(&req, shared) {
                    Ok(Route::Answer(bytes)) => self.answer(bytes, false, now),
                    Ok(Route::Upgrade(accept)) => {
                        let handshake = format!("HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n");
                        self.answer(handshake.into_bytes(), true, now);
                    }
                    Err(r) => {
                        let counter = if r.status == 503 { &shared.refused } else { &shared.rejected };
                        counter.fetch_add(1, Ordering::Relaxed);
                        self.answer(refusal_response(r), false, now);
                    }
                },
            }
        }
        if let Phase::Answer { bytes, at, deadline, upgrade } = &mut self.phase {
            if writable(self.ready) {
                while *at < bytes.len() {
                    match self.stream.write(&bytes[*at..]) {
                        Ok(0) => return Step::Close,
                        Ok(n) => *at += n,
                        Err(e) if e.kind() == ErrorKind::Interrupted => {}
                        Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                        Err(_) => return Step::Close,
                    }
                }
            }
            if *at < bytes.len() {
                return if now >= *deadline { Step::Close } else { Step::Keep };
            }
            if *upgrade {
                return Step::Upgraded;
            }
            let _ = self.stream.shutdown(Shutdown::Write);
            self.phase = Phase::Linger { until: now + LINGER, left: LINGER_BYTES };
            self.ready |= ready::IN;
        }
        if let Phase::Linger { until, left } = &mut self.phase {
            if readable(self.ready) {
                let mut sink = [0u8; 4096];
                while *left > 0 {
                    match self.stream.read(&mut sink) {
                        Ok(0) => return Step::Close,
                        Ok(n) => *left = left.saturating_sub(n),
                        Err(e) if e.kind() == ErrorKind::Interrupted => {}
                        Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                        Err(_) => return Step::Close,
                    }
                }
            }
            if *left == 0 || now >= *until {
                return Step::Close;
            }
        }
        Step::Keep
    }

    /// The browser's place taken for an upgrade not completed is given back.
    fn close(self, shared: &Shared) {
        if let Phase::Answer { upgrade: true, .. } = self.phase {
            shared.client_count.fetch_sub(1, Ordering::AcqRel);
        }
    }
}

/// An open WebSocket and the messages it has not been written yet.
struct Browser {
    ws: WebSocket<TcpStream>,
    queue: VecDeque<Utf8Bytes>,
    /// Since when bytes are pending that the socket does not take.
    blocked_since: Option<Instant>,
    /// The close frame is written or pending (the server is stopping).
    closing: bool,
    ready: i16,
}

fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted))
}

impl Browser {
    fn new(stream: TcpStream) -> Browser {
        let config = WebSocketConfig::default()
            .read_buffer_size(4096)
            .write_buffer_size(64 << 10)
            .max_write_buffer_size(4 << 20)
            .max_message_size(Some(64 << 10))
            .max_frame_size(Some(64 << 10));
        Browser { ws: WebSocket::from_raw_socket(stream, Role::Server, Some(config)), queue: VecDeque::new(), blocked_since: None, closing: false, ready: 0 }
    }

    fn events(&self) -> i16 {
        if self.blocked_since.is_some() { ready::IN | ready::OUT } else { ready::IN }
    }

    /// Appends a message, dropping (and counting) the oldest when the queue is full.
    fn push(&mut self, m: &Utf8Bytes, shared: &Shared) {
        if self.queue.len() >= CLIENT_QUEUE && self.queue.pop_front().is_some() {
            shared.dropped.fetch_add(1, Ordering::Relaxed);
            shared.queued.fetch_sub(1, Ordering::Relaxed);
        }
        self.queue.push_back(m.clone());
        shared.queued.fetch_add(1, Ordering::Relaxed);
    }

    /// Reads what the browser sent (a close ends it), flushes what its socket takes again, checks
    /// the stall time-out and, with `write`, writes its queue. False: the connection is over.
    fn serve(&mut self, shared: &Shared, now: Instant, write: bool) -> bool {
        if readable(self.ready) {
            for _ in 0..READS_PER_WAKE {
                match self.ws.read() {
                    Ok(Message::Close(_)) => {
                        let _ = self.ws.flush();
                        return false;
                    }
                    Ok(_) => {}
                    Err(e) if would_block(&e) => break,
                    Err(_) => return false,
                }
            }
        }
        if let Some(since) = self.blocked_since {
            if writable(self.ready) {
                match self.ws.flush() {
                    Ok(()) => self.blocked_since = None,
                    Err(e) if would_block(&e) => {}
                    Err(_) => return false,
                }
            }
            if self.blocked_since.is_some() {
                if now.duration_since(since) >= shared.config.stall_timeout && !self.closing {
                    shared.stalled.fetch_add(1, Ordering::Relaxed);
                    return false;
                }
                return true;
            }
        }
        if !write || self.queue.is_empty() {
            return true;
        }
        while let Some(m) = self.queue.pop_front() {
            shared.queued.fetch_sub(1, Ordering::Relaxed);
            match self.ws.write(Message::Text(m)) {
                Ok(()) => {
                    shared.sent.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) if would_block(&e) => {
                    // Kept in the write buffer; sent when the socket takes it.
                    shared.sent.fetch_add(1, Ordering::Relaxed);
                    self.blocked_since = Some(now);
                    return true;
                }
                Err(_) => return false,
            }
        }
        match self.ws.flush() {
            Ok(()) => true,
            Err(e) if would_block(&e) => {
                self.blocked_since = Some(now);
                true
            }
            Err(_) => false,
        }
    }

    /// The browser leaves: what it had not been written is lost (counted).
    fn leave(self, shared: &Shared) {
        let lost = self.queue.len();
        shared.dropped.fetch_add(lost as u64, Ordering::Relaxed);
        shared.queued.fetch_sub(lost, Ordering::Relaxed);
        shared.open.fetch_sub(1, Ordering::Relaxed);
        shared.client_count.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The server thread's state: every socket of the viewer.
struct Server {
    listener: TcpListener,
    listener_ready: bool,
    /// Accepting paused until then after an error such as "too many open files".
    listen_again: Instant,
    hub: Receiver<Published>,
    pool: SyncSender<Vec<u8>>,
    shared: Arc<Shared>,
    conns: Vec<Conn>,
    browsers: Vec<Browser>,
    /// Messages taken from the tracking thread, not yet handed to the browsers (with a display
    /// rate: the newest of each kind).
    batch: Vec<Utf8Bytes>,
    /// The display interval (None: every message is handed on at once).
    interval: Option<Duration>,
    next_tick: Instant,
    /// Within a display interval the browsers are written in `groups` turns (browser `i` in turn
    /// `i % groups`), `turn_step` apart: the next turn is `turn`, due at `turn_due`.
    groups: usize,
    turn: usize,
    turn_due: Instant,
    turn_step: Duration,
    fds: Vec<PollFd>,
}

impl Server {
    fn new(listener: TcpListener, hub: Receiver<Published>, pool: SyncSender<Vec<u8>>, shared: Arc<Shared>) -> Server {
        let rate = shared.config.display_rate_hz;
        let interval = if rate.is_finite() && rate > 0.0 { Some(Duration::from_secs_f64(1.0 / rate)) } else { None };
        let now = Instant::now();
        Server {
            listener,
            listener_ready: false,
            listen_again: now,
            hub,
            pool,
            shared,
            conns: Vec::new(),
            browsers: Vec::new(),
            batch: Vec::with_capacity(256),
            interval,
            next_tick: now,
            groups: 1,
            turn: 1,
            turn_due: now,
            turn_step: Duration::ZERO,
            fds: Vec::new(),
        }
    }

    fn run(mut self) {
        background_priority();
        loop {
            let stopping = self.shared.stopping.load(Ordering::Relaxed);
            let now = Instant::now();
            if stopping {
                self.conns.drain(..).for_each(|c| c.close(&self.shared));
            } else {
                self.accept(now);
                self.requests(now);
            }
            self.take_published();
            if stopping || self.interval.is_none() || now >= self.next_tick {
                self.hand_on(now);
            }
            self.serve_browsers(now);
            if stopping {
                self.close_browsers();
                return;
            }
            self.wait();
        }
    }

    fn accept(&mut self, now: Instant) {
        if !self.listener_ready {
            return;
        }
        // A bounded number per wake-up: a flood of connections cannot keep the thread here.
        for _ in 0..64 {
            match self.listener.accept() {
                Ok((stream, _)) => self.admit(stream, now),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                // Out of file descriptors, or the like: try again shortly.
                Err(_) => {
                    self.listen_again = now + Duration::from_millis(10);
                    break;
                }
            }
        }
    }

    fn admit(&mut self, stream: TcpStream, now: Instant) {
        let shared = &self.shared;
        if self.conns.len() >= shared.config.max_pending {
            shared.refused.fetch_add(1, Ordering::Relaxed);
            busy(stream);
            return;
        }
        if stream.set_nonblocking(true).is_err() {
            return;
        }
        let _ = stream.set_nodelay(true);
        let head = HeadReader::new(&shared.config.limits);
        self.conns.push(Conn { stream, phase: Phase::Head { head, deadline: now + shared.config.head_timeout }, ready: 0 });
    }

    /// Moves every connection whose request is read or answered on; an upgraded one becomes a
    /// browser.
    fn requests(&mut self, now: Instant) {
        let mut i = 0;
        while i < self.conns.len() {
            match self.conns[i].step(&self.shared, now) {
                Step::Keep => i += 1,
                Step::Close => self.conns.swap_remove(i).close(&self.shared),
                Step::Upgraded => {
                    let c = self.conns.swap_remove(i);
                    self.shared.connections.fetch_add(1, Ordering::Relaxed);
                    self.shared.open.fetch_add(1, Ordering::Relaxed);
                    self.browsers.push(Browser::new(c.stream));
                }
            }
        }
    }

    /// Takes what the tracking thread published (at most what its channel holds, so that a
    /// producer that never pauses cannot keep the thread here), keeping only the newest message
    /// of each kind when there is a display rate.
    fn take_published(&mut self) {
        let s = &self.shared;
        for _ in 0..HUB_QUEUE {
            let m = match self.hub.try_recv() {
                Ok(Published::Message(m)) => m,
                Ok(Published::Text(buf)) => {
                    let m = Utf8Bytes::from(String::from_utf8_lossy(&buf).into_owned());
                    let _ = self.pool.try_send(buf);
                    m
                }
                Err(_) => break,
            };
            if self.interval.is_some()
                && let Some(i) = self.batch.iter().position(|old| kind(old) == kind(&m))
            {
                self.batch.remove(i);
                s.coalesced.fetch_add(1, Ordering::Relaxed);
                s.hub_done.fetch_add(1, Ordering::Relaxed);
            }
            self.batch.push(m);
        }
    }

    /// Appends the batch to every browser's queue, sets the next display tick and the turns of
    /// the groups of browsers to be written within this display interval.
    fn hand_on(&mut self, now: Instant) {
        if let Some(i) = self.interval {
            self.next_tick += i;
            if self.next_tick < now {
                self.next_tick = now + i;
            }
            self.groups = self.browsers.len().div_ceil(BROWSERS_PER_TURN).clamp(1, MAX_TURNS);
            self.turn = 0;
            self.turn_due = now;
            self.turn_step = i / self.groups as u32;
        }
        if self.batch.is_empty() {
            return;
        }
        for b in &mut self.browsers {
            for m in &self.batch {
                b.push(m, &self.shared);
            }
        }
        self.shared.hub_done.fetch_add(self.batch.len() as u64, Ordering::Relaxed);
        self.batch.clear();
    }

    /// Serves every browser that is ready (a close, a socket taking bytes again) and writes the
    /// queues of the group of browsers whose turn it is (every browser without a display rate).
    fn serve_browsers(&mut self, now: Instant) {
        let turn = match self.interval {
            None => None,
            Some(_) if self.turn < self.groups && now >= self.turn_due => {
                self.turn += 1;
                self.turn_due += self.turn_step;
                Some(self.turn - 1)
            }
            Some(_) => Some(usize::MAX),
        };
        let mut i = 0;
        while i < self.browsers.len() {
            let write = turn.is_none_or(|t| i % self.groups == t);
            if self.browsers[i].serve(&self.shared, now, write) {
                self.browsers[i].ready = 0;
                i += 1;
            } else {
                self.browsers.swap_remove(i).leave(&self.shared);
            }
        }
    }

    /// The server stops: every browser gets what is queued for it and a close frame, for as
    /// long as its socket takes them within [`CLOSE_GRACE`].
    fn close_browsers(&mut self) {
        let deadline = Instant::now() + CLOSE_GRACE;
        loop {
            let now = Instant::now();
            let mut i = 0;
            while i < self.browsers.len() {
                let b = &mut self.browsers[i];
                let mut done = !b.serve(&self.shared, now, true);
                if !done && b.queue.is_empty() && b.blocked_since.is_none() {
                    if b.closing {
                        done = true;
                    } else {
                        b.closing = true;
                        match b.ws.close(None).and_then(|()| b.ws.flush()) {
                            Err(e) if would_block(&e) => b.blocked_since = Some(now),
                            _ => done = true,
                        }
                    }
                }
                if done || now >= deadline {
                    self.browsers.swap_remove(i).leave(&self.shared);
                } else {
                    self.browsers[i].ready = 0;
                    i += 1;
                }
            }
            if self.browsers.is_empty() {
                return;
            }
            self.fds.clear();
            self.fds.extend(self.browsers.iter().map(|b| poll_fd(b.ws.get_ref(), b.events())));
            wait(&mut self.fds, deadline.saturating_duration_since(now).min(Duration::from_millis(10)));
            for (b, f) in self.browsers.iter_mut().zip(&self.fds) {
                b.ready = f.revents;
            }
        }
    }

    /// Waits for the next socket ready or the next deadline: the display tick (while browsers
    /// are connected), a request's deadline, a blocked browser's stall time-out.
    fn wait(&mut self) {
        let now = Instant::now();
        let mut until = now + IDLE_WAIT;
        if self.shared.client_count.load(Ordering::Relaxed) > 0 {
            until = until.min(match self.interval {
                Some(_) if self.turn < self.groups => self.next_tick.min(self.turn_due),
                Some(_) => self.next_tick,
                None => now + HUB_POLL,
            });
        }
        let listening = now >= self.listen_again;
        if !listening {
            until = until.min(self.listen_again);
        }
        for c in &self.conns {
            until = until.min(match c.phase {
                Phase::Head { deadline, .. } | Phase::Answer { deadline, .. } => deadline,
                Phase::Linger { until, .. } => until,
            });
        }
        for b in &self.browsers {
            if let Some(since) = b.blocked_since {
                until = until.min(since + self.shared.config.stall_timeout);
            }
        }
        self.fds.clear();
        self.fds.push(poll_fd(&self.listener, if listening { ready::IN } else { 0 }));
        self.fds.extend(self.conns.iter().map(|c| poll_fd(&c.stream, c.events())));
        self.fds.extend(self.browsers.iter().map(|b| poll_fd(b.ws.get_ref(), b.events())));
        wait(&mut self.fds, until.saturating_duration_since(now));
        self.listener_ready = listening && self.fds[0].revents != 0;
        let (conns, browsers) = self.fds[1..].split_at(self.conns.len());
        for (c, f) in self.conns.iter_mut().zip(conns) {
            c.ready = f.revents;
        }
        for (b, f) in self.browsers.iter_mut().zip(browsers) {
            b.ready = f.revents;
        }
    }
}

/// A 503 sent without waiting (the server is full), then closed.
fn busy(stream: TcpStream) {
    let _ = stream.set_nonblocking(true);
    let mut s = &stream;
    let _ = s.write(&refusal_response(Refusal { status: 503, reason: "the viewer is serving as many connections as it allows" }));
    let _ = stream.shutdown(Shutdown::Both);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_that_dns_cannot_rebind() {
        let none: Vec<String> = Vec::new();
        for ok in ["127.0.0.1:8080", "localhost:8080", "LOCALHOST", "[::1]:8080", "192.168.1.20:8080", "10.0.0.1"] {
            assert!(host_allowed(ok, &none), "{ok}");
        }
        for bad in ["evil.example:8080", "", "127.0.0.1.evil.example:8080", "localhost.evil:80"] {
            assert!(!host_allowed(bad, &none), "{bad}");
        }
        let allow = vec!["http://mylab-pc:8080".to_string()];
        assert!(host_allowed("mylab-pc:8080", &allow));
        assert!(!host_allowed("other-pc:8080", &allow));
    }

    #[test]
    fn origins_same_or_listed() {
        let allow = vec!["http://mylab-pc:8080".to_string()];
        assert!(origin_allowed(None, "127.0.0.1:8080", &allow));
        assert!(origin_allowed(Some("http://127.0.0.1:8080"), "127.0.0.1:8080", &allow));
        assert!(origin_allowed(Some("http://mylab-pc:8080"), "127.0.0.1:8080", &allow));
        assert!(!origin_allowed(Some("http://evil.example"), "127.0.0.1:8080", &allow));
        assert!(!origin_allowed(Some("null"), "127.0.0.1:8080", &allow));
        assert!(!origin_allowed(Some("http://127.0.0.1:9999"), "127.0.0.1:8080", &allow));
    }

    #[test]
    fn allow_origin_values_are_checked() {
        assert_eq!(ViewerConfig::with_origins(&["HTTP://Lab:8080/".into()]).unwrap().allow_origins, ["http://lab:8080"]);
        for bad in ["lab:8080", "http://", "http://a/b", "*"] {
            assert!(ViewerConfig::with_origins(&[bad.to_string()]).is_err(), "{bad}");
        }
    }
}
