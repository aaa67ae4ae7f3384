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
//! - at most [`ViewerConfig::max_pending`] connections may be sending their request at once and
//!   at most [`ViewerConfig::max_clients`] WebSockets be open; more are refused (503, counted);
//! - the Host must be an IP address, `localhost` or the host of an `--allow-origin` entry (no DNS
//!   rebinding), and a WebSocket's Origin, when sent, must be the page's own origin or listed;
//! - every write has a deadline; a browser that reads nothing for [`ViewerConfig::stall_timeout`]
//!   is disconnected (counted).
//!
//! Threads: one accepts connections; one (the hub) fans the published messages out to the
//! browsers' [`DropOldest`] queues, at most [`ViewerConfig::display_rate_hz`] of each kind a
//! second (newest wins, the others counted as coalesced), so the tracking thread pays one queue push per message
//! whatever the number of browsers; each connection has one thread that reads its request and,
//! for a WebSocket, then writes its queue on a non-blocking socket. A slow or stalled browser
//! loses old frames (counted) and never holds up tracking or shutdown. Every viewer thread runs
//! in the background ([`background_priority`]).

use crate::http::{Limits, ReadError, Refusal, Request, read_head, refusal_response, response, write_all_by};
use crate::queue::{DropOldest, Pop};
use crate::{CliError, Result};
use std::io::{ErrorKind, Read};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::{Arc, Mutex, PoisonError};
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

/// Messages the hub may lag behind the tracking thread before the oldest are dropped.
pub const HUB_QUEUE: usize = 1024;

/// Default [`ViewerConfig::display_rate_hz`]: a common display's refresh rate.
pub const DISPLAY_RATE_HZ: f64 = 60.0;

/// How often the hub looks for new messages (the tracking thread never wakes it: one lock and
/// push per message, no system call).
const HUB_POLL: Duration = Duration::from_millis(4);

/// How often a browser's thread looks for messages the hub handed on (and at what the browser
/// sent: a close): about one display interval. The hub never wakes these threads, so they wake
/// on their own timers, spread over the interval, instead of all at once at each display tick
/// (a burst of runnable threads that made a preempted tracking thread wait, see
/// [`background_priority`]).
const CLIENT_POLL: Duration = Duration::from_millis(16);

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

struct Client {
    queue: DropOldest<Utf8Bytes>,
    id: u64,
}

struct Shared {
    config: ViewerConfig,
    /// Messages published, handed on or coalesced by the hub, and dropped because the hub lagged.
    hub_pushed: AtomicU64,
    hub_done: AtomicU64,
    hub_dropped: AtomicU64,
    /// Messages superseded by a newer one of their kind within one display interval.
    coalesced: AtomicU64,
    /// Browsers connected (read by the tracking thread without a lock).
    client_count: AtomicUsize,
    clients: Mutex<Vec<Arc<Client>>>,
    stopping: AtomicBool,
    connections: AtomicU64,
    sent: AtomicU64,
    /// Dropped for clients that have since disconnected (live clients count in their queues).
    dropped_closed: AtomicU64,
    refused: AtomicU64,
    rejected: AtomicU64,
    stalled: AtomicU64,
    pending: AtomicUsize,
    threads: AtomicUsize,
    next_id: AtomicU64,
}

impl Shared {
    fn clients(&self) -> std::sync::MutexGuard<'_, Vec<Arc<Client>>> {
        self.clients.lock().unwrap_or_else(PoisonError::into_inner)
    }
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
    /// Buffers the hub has emptied, for the tracking thread to fill again (it then allocates
    /// nothing per message).
    pool: Receiver<Vec<u8>>,
    threads: Vec<JoinHandle<()>>,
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
            clients: Mutex::new(Vec::new()),
            stopping: AtomicBool::new(false),
            connections: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped_closed: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            stalled: AtomicU64::new(0),
            pending: AtomicUsize::new(0),
            threads: AtomicUsize::new(0),
            next_id: AtomicU64::new(0),
        });
        let (hub, hub_rx) = std::sync::mpsc::sync_channel(HUB_QUEUE);
        let (pool_tx, pool) = std::sync::mpsc::sync_channel(HUB_QUEUE);
        let accept = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new().name("viewer-accept".into()).spawn(move || accept_loop(&listener, &shared))?
        };
        let fan_out = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new().name("viewer-hub".into()).spawn(move || hub_loop(&hub_rx, &pool_tx, &shared))?
        };
        Ok(Viewer { addr, shared, hub, pool, threads: vec![accept, fan_out] })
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
    /// and never makes a system call: one lock-free send to the hub (dropped and counted if the
    /// hub lags [`HUB_QUEUE`] messages behind).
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
    /// buffer the hub gives back: the tracking thread allocates nothing once the buffers exist,
    /// and frees nothing a browser's thread allocated.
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
        self.shared.clients().len()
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

    /// Waits until the hub has handed every published message to the browsers' queues; false on
    /// timeout.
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
        let clients = self.shared.clients();
        let s = &self.shared;
        ViewerStats {
            clients: clients.len(),
            connections: s.connections.load(Ordering::Relaxed),
            sent: s.sent.load(Ordering::Relaxed),
            dropped: s.hub_dropped.load(Ordering::Relaxed) + s.dropped_closed.load(Ordering::Relaxed) + clients.iter().map(|c| c.queue.dropped()).sum::<u64>(),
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
        while start.elapsed() < timeout && (self.hub_pending() || self.shared.clients().iter().any(|c| !c.queue.is_empty())) {
            std::thread::sleep(Duration::from_millis(5));
        }
        self.stop();
        self.stats()
    }

    fn stop(&mut self) {
        self.shared.stopping.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        for c in self.shared.clients().iter() {
            c.queue.close();
        }
        // Connection threads end within CLOSE_GRACE (WebSockets) or 100 ms (requests being read);
        // none is waited for longer.
        let deadline = Instant::now() + CLOSE_GRACE + Duration::from_millis(100);
        while self.shared.threads.load(Ordering::Relaxed) > 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        if !self.threads.is_empty() {
            self.stop();
        }
    }
}

/// Puts the calling thread in the background: viewer threads call it so that serving browsers
/// never delays a frame. Elsewhere than Linux a no-op.
///
/// On Linux the thread becomes `SCHED_BATCH` at nice 19 with the shortest time slice the kernel
/// grants (0.1 ms; `sched_attr.sched_runtime`, Linux 6.12 and later). Nice 19 alone is not
/// enough: the EEVDF scheduler (Linux 6.6 and later) lets a runnable low-weight thread take the
/// core whenever the tracking thread has just used more than its share (an ineligible task waits
/// however high its weight), and then the low-weight thread keeps the core for a whole default
/// slice (about 1.5 ms on 2 cores). When the hub woke every browser's thread at each display
/// tick, a tracking thread preempted at that moment waited behind a chain of them for up to
/// several milliseconds. With 0.1 ms slices each gives the core back within 0.1 ms (and the
/// browsers' threads now poll on their own timers, `CLIENT_POLL`, never woken together).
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

fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    background_priority();
    while !shared.stopping.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => admit(stream, shared),
            // Nothing waiting, or out of file descriptors: try again shortly.
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}

/// Counts a thread (and optionally a pending request) for as long as it lives.
struct Slot<'a> {
    shared: &'a Shared,
    pending: bool,
}

impl Slot<'_> {
    fn done_pending(&mut self) {
        if self.pending {
            self.pending = false;
            self.shared.pending.fetch_sub(1, Ordering::Relaxed);
        }
    }
}

impl Drop for Slot<'_> {
    fn drop(&mut self) {
        self.done_pending();
        self.shared.threads.fetch_sub(1, Ordering::Relaxed);
    }
}

fn admit(stream: TcpStream, shared: &Arc<Shared>) {
    if shared.pending.load(Ordering::Relaxed) >= shared.config.max_pending {
        shared.refused.fetch_add(1, Ordering::Relaxed);
        busy(stream);
        return;
    }
    shared.pending.fetch_add(1, Ordering::Relaxed);
    shared.threads.fetch_add(1, Ordering::Relaxed);
    let id = shared.next_id.fetch_add(1, Ordering::Relaxed) + 1;
    let for_thread = Arc::clone(shared);
    let spawned = std::thread::Builder::new().name(format!("viewer-conn-{id}")).spawn(move || {
        let slot = Slot { shared: &for_thread, pending: true };
        connection(stream, id, &for_thread, slot);
    });
    if spawned.is_err() {
        shared.pending.fetch_sub(1, Ordering::Relaxed);
        shared.threads.fetch_sub(1, Ordering::Relaxed);
        shared.refused.fetch_add(1, Ordering::Relaxed);
    }
}

/// A 503 sent without waiting (the server is full), then closed.
fn busy(stream: TcpStream) {
    let _ = stream.set_nonblocking(true);
    let mut s = &stream;
    let _ = std::io::Write::write(&mut s, &refusal_response(Refusal { status: 503, reason: "the viewer is serving as many connections as it allows" }));
    let _ = stream.shutdown(Shutdown::Both);
}

/// Answers, then closes after reading (and discarding) at most 64 KiB for 100 ms, so the answer
/// is not lost to a reset while the client is still sending.
fn answer_and_close(mut stream: TcpStream, bytes: &[u8]) {
    if write_all_by(&mut stream, bytes, Instant::now() + Duration::from_secs(2)) {
        let _ = stream.shutdown(Shutdown::Write);
        let deadline = Instant::now() + Duration::from_millis(100);
        let mut sink = [0u8; 4096];
        let mut left = 64 * 1024usize;
        while left > 0 && Instant::now() < deadline {
            let _ = stream.set_read_timeout(Some(Duration::from_millis(20)));
            match stream.read(&mut sink) {
                Ok(0) => break,
                Ok(n) => left = left.saturating_sub(n),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {}
                Err(_) => break,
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

fn connection(mut stream: TcpStream, id: u64, shared: &Shared, mut slot: Slot<'_>) {
    background_priority();
    let _ = stream.set_nodelay(true);
    let deadline = Instant::now() + shared.config.head_timeout;
    let req = match read_head(&mut stream, &shared.config.limits, deadline, &shared.stopping) {
        Ok(r) => r,
        Err(ReadError::Refused(r)) => {
            shared.rejected.fetch_add(1, Ordering::Relaxed);
            return answer_and_close(stream, &refusal_response(r));
        }
        Err(ReadError::TimedOut) => {
            shared.rejected.fetch_add(1, Ordering::Relaxed);
            return answer_and_close(stream, &refusal_response(refused(408, "the request head did not arrive in time")));
        }
        Err(ReadError::Gone) => return,
    };
    let accept = match route(&req, shared) {
        Ok(Route::Answer(bytes)) => return answer_and_close(stream, &bytes),
        Ok(Route::Upgrade(accept)) => accept,
        Err(r) => {
            if r.status == 503 {
                shared.refused.fetch_add(1, Ordering::Relaxed);
            } else {
                shared.rejected.fetch_add(1, Ordering::Relaxed);
            }
            return answer_and_close(stream, &refusal_response(r));
        }
    };
    let handshake = format!("HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n");
    if !write_all_by(&mut stream, handshake.as_bytes(), Instant::now() + Duration::from_secs(2)) {
        shared.client_count.fetch_sub(1, Ordering::AcqRel);
        return;
    }
    slot.done_pending();
    let client = Arc::new(Client { queue: DropOldest::polled(CLIENT_QUEUE), id });
    shared.clients().push(Arc::clone(&client));
    shared.connections.fetch_add(1, Ordering::Relaxed);
    feed_client(stream, &client, shared);
    client.queue.close();
    let mut clients = shared.clients();
    if let Some(i) = clients.iter().position(|c| c.id == client.id) {
        let c = clients.swap_remove(i);
        shared.client_count.fetch_sub(1, Ordering::AcqRel);
        // What it had not received is lost too.
        shared.dropped_closed.fetch_add(c.queue.dropped() + c.queue.len() as u64, Ordering::Relaxed);
    }
}

/// What the tracking thread hands the hub.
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

/// Polls the tracking thread's messages (it never wakes this thread) and hands them to every
/// browser's queue, at most one message of each kind per display interval (the newest; the ones
/// it supersedes are counted as coalesced), in the order they were published. Ends when the
/// server stops, after handing on what was published.
fn hub_loop(hub: &Receiver<Published>, pool: &SyncSender<Vec<u8>>, shared: &Shared) {
    background_priority();
    let rate = shared.config.display_rate_hz;
    let interval = if rate.is_finite() && rate > 0.0 { Some(Duration::from_secs_f64(1.0 / rate)) } else { None };
    let mut next_tick = Instant::now();
    let mut batch: Vec<Utf8Bytes> = Vec::with_capacity(256);
    loop {
        let stopping = shared.stopping.load(Ordering::Relaxed);
        let mut received = 0;
        while received < 256 {
            let m = match hub.try_recv() {
                Ok(Published::Message(m)) => m,
                Ok(Published::Text(buf)) => {
                    let m = Utf8Bytes::from(String::from_utf8_lossy(&buf).into_owned());
                    let _ = pool.try_send(buf);
                    m
                }
                Err(_) => break,
            };
            received += 1;
            if interval.is_some()
                && let Some(i) = batch.iter().position(|old| kind(old) == kind(&m))
            {
                batch.remove(i);
                shared.coalesced.fetch_add(1, Ordering::Relaxed);
                shared.hub_done.fetch_add(1, Ordering::Relaxed);
            }
            batch.push(m);
        }
        let due = match interval {
            None => true,
            Some(_) => stopping || Instant::now() >= next_tick,
        };
        if batch.is_empty() || !due {
            if stopping && batch.is_empty() {
                return;
            }
            if received < 256 {
                std::thread::sleep(HUB_POLL);
            }
            continue;
        }
        if let Some(i) = interval {
            next_tick += i;
            let now = Instant::now();
            if next_tick < now {
                next_tick = now + i;
            }
        }
        let clients = shared.clients().clone();
        for c in &clients {
            for m in &batch {
                c.queue.push(m.clone());
            }
        }
        shared.hub_done.fetch_add(batch.len() as u64, Ordering::Relaxed);
        batch.clear();
    }
}

fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted))
}

/// Writes the client's queue to its WebSocket until it closes, fails, stalls or the server stops.
fn feed_client(stream: TcpStream, client: &Client, shared: &Shared) {
    if stream.set_nonblocking(true).is_err() {
        return;
    }
    let config = WebSocketConfig::default()
        .read_buffer_size(4096)
        .write_buffer_size(0)
        .max_write_buffer_size(4 << 20)
        .max_message_size(Some(64 << 10))
        .max_frame_size(Some(64 << 10));
    let mut ws = WebSocket::from_raw_socket(stream, Role::Server, Some(config));
    // Since when the socket has accepted nothing while bytes are pending.
    let mut blocked_since: Option<Instant> = None;
    let mut closing_since: Option<Instant> = None;
    loop {
        // What the browser sent: only a close (or ping) matters.
        loop {
            match ws.read() {
                Ok(Message::Close(_)) => {
                    let _ = ws.flush();
                    return;
                }
                Ok(_) => {}
                Err(e) if would_block(&e) => break,
                Err(_) => return,
            }
        }
        if let Some(since) = blocked_since {
            match ws.flush() {
                Ok(()) => blocked_since = None,
                Err(e) if would_block(&e) => {
                    if since.elapsed() >= shared.config.stall_timeout {
                        shared.stalled.fetch_add(1, Ordering::Relaxed);
                        return;
                    }
                    if closing_since.is_some_and(|c| c.elapsed() >= CLOSE_GRACE) {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                }
                Err(_) => return,
            }
        }
        if let Some(c) = closing_since {
            if blocked_since.is_none() || c.elapsed() >= CLOSE_GRACE {
                return;
            }
            continue;
        }
        let first = match client.queue.pop_timeout(CLIENT_POLL) {
            Pop::Item(m) => m,
            Pop::Empty => continue,
            Pop::Closed => {
                // Pending frames were written already; say goodbye, briefly.
                closing_since = Some(Instant::now());
                match ws.close(None).and_then(|()| ws.flush()) {
                    Err(e) if would_block(&e) => blocked_since = Some(Instant::now()),
                    _ => return,
                }
                continue;
            }
        };
        let mut next = Some(first);
        let mut written = 0;
        while let Some(m) = next.take() {
            match ws.write(Message::Text(m)) {
                Ok(()) => shared.sent.fetch_add(1, Ordering::Relaxed),
                Err(e) if would_block(&e) => {
                    // Kept in the write buffer; sent when the socket takes it.
                    shared.sent.fetch_add(1, Ordering::Relaxed);
                    blocked_since = Some(Instant::now());
                    break;
                }
                Err(_) => return,
            };
            written += 1;
            if written < 256
                && let Pop::Item(m) = client.queue.pop_timeout(Duration::ZERO)
            {
                next = Some(m);
            }
        }
        if blocked_since.is_none() {
            match ws.flush() {
                Ok(()) => {}
                Err(e) if would_block(&e) => blocked_since = Some(Instant::now()),
                Err(_) => return,
            }
        }
    }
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
