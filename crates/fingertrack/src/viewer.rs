//! The browser viewer: one port serves the page (`/`, `/viewer.js`) and a WebSocket (`/ws`) that
//! streams every frame's JSON Lines object (docs/output.md), one text message per frame.
//!
//! Extra message types carry what the JSONL object does not: every message that is not a frame
//! has a `"type"` key (frames never do). `input` (the frame's raw hand targets and `3d` points),
//! `status` (once a second: rates, latency, drops) and `demo` (the error against the simulator's
//! truth). The page is hand-written (Canvas 2-D, no third-party code) and embedded in the binary;
//! nothing loads from the network.
//!
//! Threads: one accepts HTTP requests; each WebSocket client has its own writer thread fed by a
//! [`DropOldest`] queue, so a slow or stalled browser loses old frames (counted) and never holds
//! up tracking.

use crate::queue::{DropOldest, Pop};
use crate::{CliError, Result};
use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;
use tungstenite::protocol::Role;
use tungstenite::{Message, Utf8Bytes, WebSocket};

/// The page, embedded at build time.
pub const INDEX_HTML: &str = include_str!("../viewer/index.html");
/// The page's renderer and WebSocket client.
pub const VIEWER_JS: &str = include_str!("../viewer/viewer.js");

/// Frames a browser may lag behind before its oldest pending frames are dropped.
pub const CLIENT_QUEUE: usize = 256;

struct Client {
    queue: DropOldest<Utf8Bytes>,
    id: u64,
}

#[derive(Default)]
struct Shared {
    clients: Mutex<Vec<Arc<Client>>>,
    stopping: AtomicBool,
    connections: AtomicU64,
    sent: AtomicU64,
    /// Dropped for clients that have since disconnected (live clients count in their queues).
    dropped_closed: AtomicU64,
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
}

/// A running viewer server.
pub struct Viewer {
    addr: SocketAddr,
    server: Arc<tiny_http::Server>,
    shared: Arc<Shared>,
    accept_thread: Option<JoinHandle<()>>,
}

impl Viewer {
    /// Serves the viewer on `addr` (port 0 picks a free port). A port in use is a clear error.
    pub fn start(addr: SocketAddr) -> Result<Viewer> {
        let listener = TcpListener::bind(addr).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AddrInUse {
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
        let server = tiny_http::Server::from_listener(listener, None).map_err(|e| CliError(format!("viewer: cannot serve on {addr}: {e}")))?;
        let server = Arc::new(server);
        let shared = Arc::new(Shared::default());
        let accept_thread = {
            let (server, shared) = (Arc::clone(&server), Arc::clone(&shared));
            std::thread::Builder::new().name("viewer-http".into()).spawn(move || serve(&server, &shared))?
        };
        Ok(Viewer { addr, server, shared, accept_thread: Some(accept_thread) })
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
    /// every connected browser. Never blocks on a browser.
    pub fn publish(&self, message: Utf8Bytes) {
        for c in self.shared.clients().iter() {
            c.queue.push(message.clone());
        }
    }

    /// Browsers connected now.
    pub fn clients(&self) -> usize {
        self.shared.clients().len()
    }

    /// Waits until at least `n` browsers are connected; false on timeout.
    pub fn wait_for_clients(&self, n: usize, timeout: Duration) -> bool {
        let start = std::time::Instant::now();
        while self.clients() < n {
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        true
    }

    /// Counters so far.
    pub fn stats(&self) -> ViewerStats {
        let clients = self.shared.clients();
        ViewerStats {
            clients: clients.len(),
            connections: self.shared.connections.load(Ordering::Relaxed),
            sent: self.shared.sent.load(Ordering::Relaxed),
            dropped: self.shared.dropped_closed.load(Ordering::Relaxed) + clients.iter().map(|c| c.queue.dropped()).sum::<u64>(),
        }
    }

    /// Sends what is pending (waiting at most `timeout`), closes every connection and stops serving.
    pub fn shutdown(mut self, timeout: Duration) -> ViewerStats {
        let start = std::time::Instant::now();
        while start.elapsed() < timeout && self.shared.clients().iter().any(|c| !c.queue.is_empty()) {
            std::thread::sleep(Duration::from_millis(5));
        }
        self.stop();
        self.stats()
    }

    fn stop(&mut self) {
        self.shared.stopping.store(true, Ordering::Relaxed);
        for c in self.shared.clients().iter() {
            c.queue.close();
        }
        self.server.unblock();
        if let Some(t) = self.accept_thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.stop();
    }
}

fn header<'a>(req: &'a tiny_http::Request, name: &'static str) -> Option<&'a str> {
    req.headers().iter().find(|h| h.field.equiv(name)).map(|h| h.value.as_str())
}

fn content(body: &'static str, mime: &'static str) -> tiny_http::Response<std::io::Cursor<Vec<u8>>> {
    let mut r = tiny_http::Response::from_string(body);
    for (k, v) in [("Content-Type", mime), ("Cache-Control", "no-store")] {
        if let Ok(h) = tiny_http::Header::from_bytes(k, v) {
            r.add_header(h);
        }
    }
    r
}

fn serve(server: &tiny_http::Server, shared: &Arc<Shared>) {
    let mut next_id = 0u64;
    loop {
        let req = match server.recv() {
            Ok(r) => r,
            Err(_) => break,
        };
        if shared.stopping.load(Ordering::Relaxed) {
            break;
        }
        let path = req.url().split('?').next().unwrap_or("/").to_string();
        let upgrade = header(&req, "Upgrade").is_some_and(|v| v.eq_ignore_ascii_case("websocket"));
        match (path.as_str(), upgrade) {
            ("/ws", true) => {
                let Some(key) = header(&req, "Sec-WebSocket-Key").map(|k| k.trim().to_string()) else {
                    let _ = req.respond(tiny_http::Response::from_string("missing Sec-WebSocket-Key").with_status_code(400));
                    continue;
                };
                let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
                let mut response = tiny_http::Response::empty(101);
                for (k, v) in [("Upgrade", "websocket"), ("Connection", "Upgrade"), ("Sec-WebSocket-Accept", accept.as_str())] {
                    if let Ok(h) = tiny_http::Header::from_bytes(k, v) {
                        response.add_header(h);
                    }
                }
                let stream = req.upgrade("websocket", response);
                next_id += 1;
                let client = Arc::new(Client { queue: DropOldest::new(CLIENT_QUEUE), id: next_id });
                shared.clients().push(Arc::clone(&client));
                shared.connections.fetch_add(1, Ordering::Relaxed);
                let shared = Arc::clone(shared);
                let spawned = std::thread::Builder::new().name(format!("viewer-ws-{next_id}")).spawn(move || {
                    let ws = WebSocket::from_raw_socket(stream, Role::Server, None);
                    feed_client(ws, &client, &shared);
                });
                if let Err(e) = spawned {
                    eprintln!("viewer: cannot start a client thread: {e}");
                }
            }
            ("/" | "/index.html", _) => {
                let _ = req.respond(content(INDEX_HTML, "text/html; charset=utf-8"));
            }
            ("/viewer.js", _) => {
                let _ = req.respond(content(VIEWER_JS, "text/javascript; charset=utf-8"));
            }
            _ => {
                let _ = req.respond(tiny_http::Response::from_string("not found").with_status_code(404));
            }
        }
    }
}

fn feed_client(mut ws: WebSocket<Box<dyn tiny_http::ReadWrite + Send>>, client: &Client, shared: &Shared) {
    loop {
        match client.queue.pop_timeout(Duration::from_millis(500)) {
            Pop::Item(m) => {
                if ws.send(Message::Text(m)).is_err() {
                    break;
                }
                shared.sent.fetch_add(1, Ordering::Relaxed);
            }
            Pop::Empty => {}
            Pop::Closed => {
                let _ = ws.close(None);
                let _ = ws.flush();
                break;
            }
        }
    }
    client.queue.close();
    let mut clients = shared.clients();
    if let Some(i) = clients.iter().position(|c| c.id == client.id) {
        let c = clients.swap_remove(i);
        shared.dropped_closed.fetch_add(c.queue.dropped(), Ordering::Relaxed);
    }
}
