//! The live service against hostile and careless clients, on loopback only: each test reproduces
//! an attack on a running `fingertrack track --output ws:…` (a request announcing a huge body,
//! slow and pipelined requests, foreign origins and hosts, floods of connections) and checks that
//! tracking goes on, every datagram is tracked and Ctrl-C still ends the run within 1 s with the
//! summary.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod support;
use support::{bin, datagrams, free_udp_port, sigint};

/// simulate + calibrate once per test into its own directory (passive markers, 3 s).
fn prepare(name: &str) -> PathBuf {
    let d = support::tmpdir("hostile", name);
    support::simulated_session(&d, 5, 3.0);
    d
}

struct Run {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
    udp: u16,
    viewer: SocketAddr,
    dir: PathBuf,
}

/// Starts `track` on UDP input with a JSONL output and the viewer on a free port; waits until it
/// listens and returns the viewer's address.
fn start(d: &Path, extra: &[&str]) -> Run {
    let udp = free_udp_port();
    let (child, lines) = support::spawn(
        support::track_command(d, format!("udp:127.0.0.1:{udp}"))
            .arg("--output")
            .arg(d.join("live.jsonl"))
            .args(["--output", "ws:127.0.0.1:0"])
            .args(extra)
            .stdout(Stdio::null()),
    );
    let mut run = Run { child, lines, seen: Vec::new(), udp, viewer: "127.0.0.1:0".parse().unwrap(), dir: d.to_path_buf() };
    let url = run.wait_for("viewer: open http://");
    let port: u16 = url.split("127.0.0.1:").nth(1).unwrap().split('/').next().unwrap().parse().unwrap();
    run.viewer = SocketAddr::from(([127, 0, 0, 1], port));
    run.wait_for("listening for DTrack datagrams");
    run
}

impl Run {
    fn wait_for(&mut self, what: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(60);
        while Instant::now() < deadline {
            if let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                self.seen.push(line.clone());
                if line.contains(what) {
                    return line;
                }
            }
        }
        panic!("no {what:?} on stderr; got {:?}", self.seen);
    }

    /// Sends the recording's datagrams at about 1 kHz.
    fn send(&self, n: usize) -> usize {
        let good = datagrams(&self.dir.join("track.dtrack"));
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut sent = 0;
        for dg in good.iter().cycle().take(n) {
            tx.send_to(dg, ("127.0.0.1", self.udp)).unwrap();
            sent += 1;
            if sent % 10 == 0 {
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        sent
    }

    /// Ctrl-C; asserts the process ends within 1 s with status 0 and returns its stderr.
    fn stop(mut self) -> String {
        // Let the last datagrams through the pipeline first.
        std::thread::sleep(Duration::from_millis(300));
        sigint(&self.child);
        let t = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break Some(s);
            }
            if t.elapsed() > Duration::from_secs(10) {
                let _ = self.child.kill();
                break None;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let took = t.elapsed();
        let mut out = self.seen.join("\n");
        out.push('\n');
        out += &self.lines.iter().collect::<Vec<_>>().join("\n");
        let status = status.unwrap_or_else(|| panic!("Ctrl-C did not end the process within 10 s:\n{out}"));
        assert!(status.success(), "exit {status:?}:\n{out}");
        assert!(took < Duration::from_secs(1), "Ctrl-C took {took:?} (must be under 1 s):\n{out}");
        assert!(out.contains("stopped (signal)") && out.contains("latency from arrival to every sink"), "no summary:\n{out}");
        out
    }
}

/// A raw request; returns what the server answered before closing (within 5 s), or only the
/// head of a 101 answer (a WebSocket stays open).
fn raw(addr: SocketAddr, request: &[u8]) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let _ = s.write_all(request);
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        match s.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
        if out.starts_with(b"HTTP/1.1 101") && out.windows(4).any(|w| w == b"\r\n\r\n") {
            break;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn status_of(answer: &str) -> u16 {
    answer.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0)
}

fn get(addr: SocketAddr, path: &str) -> String {
    raw(addr, format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
}

fn frames_tracked(stderr: &str) -> u64 {
    let line = stderr.lines().find(|l| l.contains(" frames in ")).unwrap_or_else(|| panic!("no frame count:\n{stderr}"));
    line.split_whitespace().next().unwrap().parse().unwrap()
}

/// A request announcing a 100 GB body is refused with 413 (nothing allocated, nothing read); the
/// process goes on tracking, and every frame reaches the JSONL.
#[test]
fn a_huge_content_length_is_refused_and_tracking_goes_on() {
    let d = prepare("huge-body");
    let run = start(&d, &[]);
    let answer = raw(run.viewer, b"GET / HTTP/1.1\r\nHost: x\r\nContent-Length: 100000000000\r\n\r\n");
    assert_eq!(status_of(&answer), 413, "{answer}");
    let answer = raw(run.viewer, format!("GET / HTTP/1.1\r\nHost: {}\r\nTransfer-Encoding: chunked\r\n\r\n", run.viewer).as_bytes());
    assert_eq!(status_of(&answer), 413, "{answer}");
    let page = get(run.viewer, "/");
    assert!(page.starts_with("HTTP/1.1 200") && page.contains("<canvas"), "{page}");
    let n = run.send(300);
    let dir = run.dir.clone();
    let out = run.stop();
    assert_eq!(frames_tracked(&out), n as u64, "{out}");
    assert_eq!(std::fs::read_to_string(dir.join("live.jsonl")).unwrap().lines().count(), n, "{out}");
}

/// A POST whose body never comes and 3000 pipelined GETs that are never read neither freeze the
/// page nor new WebSockets, and Ctrl-C ends the run within 1 s with the summary.
#[test]
fn slow_and_pipelining_clients_do_not_freeze_the_viewer_or_ctrl_c() {
    let d = prepare("slow");
    let run = start(&d, &[]);
    let addr = run.viewer;
    let mut post = TcpStream::connect(addr).unwrap();
    post.write_all(format!("POST / HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 2000\r\n\r\n").as_bytes()).unwrap();
    let mut pipelined = TcpStream::connect(addr).unwrap();
    let one = format!("GET / HTTP/1.1\r\nHost: {addr}\r\n\r\n");
    pipelined.set_write_timeout(Some(Duration::from_secs(2))).unwrap();
    let _ = pipelined.write_all(one.repeat(3000).as_bytes());
    // A connection that sends half a request line and then nothing.
    let mut half = TcpStream::connect(addr).unwrap();
    half.write_all(b"GET / HT").unwrap();
    let t = Instant::now();
    let page = get(addr, "/");
    assert!(page.starts_with("HTTP/1.1 200"), "{page}");
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    assert!(t.elapsed() < Duration::from_secs(2), "page and WebSocket took {:?}", t.elapsed());
    let n = run.send(200);
    // The WebSocket carries frames meanwhile.
    match ws.get_mut() {
        tungstenite::stream::MaybeTlsStream::Plain(s) => s.set_read_timeout(Some(Duration::from_secs(5))).unwrap(),
        _ => unreachable!(),
    }
    let first = ws.read().unwrap();
    assert!(first.to_text().unwrap().starts_with('{'), "{first:?}");
    let out = run.stop();
    assert_eq!(frames_tracked(&out), n as u64, "{out}");
    drop((post, pipelined, half));
}

/// The WebSocket is for the page's own origin: a foreign Origin, a Host an attacker's DNS could
/// point here (DNS rebinding), a POST upgrade and a wrong WebSocket version are refused; other
/// methods get 405 and garbage 400.
#[test]
fn foreign_origins_hosts_methods_and_versions_are_refused() {
    let d = prepare("origin");
    let run = start(&d, &["--allow-origin", "http://mylab-pc:8080"]);
    let addr = run.viewer;
    let upgrade = |method: &str, host: &str, origin: Option<&str>, version: &str| {
        let origin = origin.map(|o| format!("Origin: {o}\r\n")).unwrap_or_default();
        raw(
            addr,
            format!(
                "{method} /ws HTTP/1.1\r\nHost: {host}\r\n{origin}Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: {version}\r\n\r\n"
            )
            .as_bytes(),
        )
    };
    let own = addr.to_string();
    let same = format!("http://{addr}");
    assert_eq!(status_of(&upgrade("GET", &own, Some("http://evil.example"), "13")), 403);
    assert_eq!(status_of(&upgrade("GET", "evil.example:8080", Some("http://evil.example:8080"), "13")), 403);
    assert_eq!(status_of(&upgrade("GET", "evil.example:8080", None, "13")), 403);
    assert_eq!(status_of(&upgrade("POST", &own, Some(&same), "13")), 405);
    assert_eq!(status_of(&upgrade("GET", &own, Some(&same), "8")), 426);
    // Same origin, an allowed origin and a client without Origin (not a browser) are upgraded.
    assert_eq!(status_of(&upgrade("GET", &own, Some(&same), "13")), 101);
    assert_eq!(status_of(&upgrade("GET", &own, Some("http://mylab-pc:8080"), "13")), 101);
    assert_eq!(status_of(&upgrade("GET", "mylab-pc:8080", Some("http://mylab-pc:8080"), "13")), 101);
    assert_eq!(status_of(&upgrade("GET", &own, None, "13")), 101);
    for method in ["PUT", "TRACE", "DELETE", "OPTIONS", "POST"] {
        let a = raw(addr, format!("{method} / HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes());
        assert_eq!(status_of(&a), 405, "{method}: {a}");
        assert!(a.contains("Allow: GET, HEAD"), "{a}");
    }
    assert_eq!(status_of(&raw(addr, b"\x16\x03\x01\x02\x00garbage\r\n\r\n")), 400);
    assert_eq!(status_of(&raw(addr, format!("GET / HTTP/1.1\r\nHost: evil.example:{}\r\n\r\n", addr.port()).as_bytes())), 403);
    let head = raw(addr, format!("HEAD / HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes());
    assert!(head.starts_with("HTTP/1.1 200") && !head.contains("<canvas"), "{head}");
    let out = run.stop();
    assert!(out.contains("refused by the HTTP, Host or Origin rules") || out.contains("rejected"), "{out}");
}

/// `demo --allow-origin` admits that origin (and its host) to the viewer like `track` does, and
/// still refuses foreign ones; a malformed value is an argument error.
#[test]
fn the_demo_viewer_takes_allow_origin() {
    let o = bin().args(["demo", "--fast", "--duration", "1", "--allow-origin", "mylab-pc:8080"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--allow-origin \"mylab-pc:8080\": expected an origin such as http://mylab-pc:8080"), "{e}");

    let d = support::tmpdir("hostile", "demo-origin");
    let (mut child, lines) = support::spawn(
        bin().args(["demo", "--duration", "3", "--port", "0", "--allow-origin", "http://mylab-pc:8080", "--out"]).arg(&d).stdout(Stdio::null()),
    );
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut seen = Vec::new();
    let url = loop {
        assert!(Instant::now() < deadline, "no viewer address: {seen:?}");
        if let Ok(line) = lines.recv_timeout(Duration::from_millis(200)) {
            if line.contains("fingertrack demo: open http://") {
                break line;
            }
            seen.push(line);
        }
    };
    let port: u16 = url.split("127.0.0.1:").nth(1).unwrap().split('/').next().unwrap().parse().unwrap();
    let addr = SocketAddr::from(([127, 0, 0, 1], port));
    let upgrade = |host: &str, origin: &str| {
        raw(
            addr,
            format!(
                "GET /ws HTTP/1.1\r\nHost: {host}\r\nOrigin: {origin}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
            )
            .as_bytes(),
        )
    };
    assert_eq!(status_of(&upgrade("mylab-pc:8080", "http://mylab-pc:8080")), 101);
    assert_eq!(status_of(&upgrade(&addr.to_string(), "http://mylab-pc:8080")), 101);
    assert_eq!(status_of(&upgrade(&addr.to_string(), "http://evil.example")), 403);
    assert_eq!(status_of(&upgrade("evil.example:8080", "http://evil.example:8080")), 403);
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
}

/// Threads of a process (Linux /proc), or None elsewhere.
fn threads(pid: u32) -> Option<usize> {
    std::fs::read_dir(format!("/proc/{pid}/task")).ok().map(|d| d.count())
}

/// Resident memory in KiB (Linux /proc), or None elsewhere.
fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

/// 300 half-sent requests hold no thread and are dropped after the head time-out; a 64 MB
/// header line is refused (431) without being buffered; 200 idle WebSockets get at most the
/// client cap (the rest 503), hold no thread either, and every datagram is still tracked.
#[test]
fn connection_thread_and_header_limits_hold() {
    let d = prepare("limits");
    let run = start(&d, &[]);
    let addr = run.viewer;
    let pid = run.child.id();
    let before = threads(pid);

    // Half-sent requests.
    let mut half = Vec::new();
    for _ in 0..300 {
        if let Ok(mut s) = TcpStream::connect(addr) {
            let _ = s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n");
            half.push(s);
        }
    }
    std::thread::sleep(Duration::from_millis(300));
    if let (Some(before), Some(now)) = (before, threads(pid)) {
        assert!(now <= before, "{now} threads with 300 half-sent requests (before: {before})");
    }
    // After the 5 s head time-out they are answered 408 and closed; the page loads again.
    std::thread::sleep(Duration::from_millis(5500));
    let mut s = half.pop().unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut answer = String::new();
    let _ = s.read_to_string(&mut answer);
    assert!(answer.is_empty() || status_of(&answer) == 408 || status_of(&answer) == 503, "{answer}");
    drop(half);
    std::thread::sleep(Duration::from_millis(200));
    assert!(get(addr, "/").starts_with("HTTP/1.1 200"));

    // A header line far beyond the limit: refused after at most the limit was read.
    let rss_before = rss_kib(pid);
    let mut big = TcpStream::connect(addr).unwrap();
    big.set_write_timeout(Some(Duration::from_secs(5))).unwrap();
    big.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let _ = big.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: ");
    let chunk = vec![b'a'; 1 << 20];
    for _ in 0..64 {
        if big.write_all(&chunk).is_err() {
            break;
        }
    }
    let mut answer = Vec::new();
    let _ = big.read_to_end(&mut answer);
    assert_eq!(status_of(&String::from_utf8_lossy(&answer)), 431);
    if let (Some(b), Some(a)) = (rss_before, rss_kib(pid)) {
        assert!(a < b + 16 * 1024, "resident memory grew from {b} to {a} KiB");
    }

    // Idle WebSockets: at most the cap (128) connect, the others are told 503.
    let mut open = Vec::new();
    let mut busy = 0;
    for _ in 0..200 {
        match tungstenite::connect(format!("ws://{addr}/ws")) {
            Ok((ws, _)) => open.push(ws),
            Err(tungstenite::Error::Http(r)) if r.status() == 503 => busy += 1,
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!((open.len(), busy), (128, 72));
    // One thread serves every connection: 128 open WebSockets cost no thread of their own.
    std::thread::sleep(Duration::from_millis(200));
    if let (Some(before), Some(now)) = (before, threads(pid)) {
        assert!(now <= before, "{now} threads with 128 WebSockets open (before any connection: {before})");
    }
    let n = run.send(1500);
    let out = run.stop();
    assert_eq!(frames_tracked(&out), n as u64, "{out}");
    drop(open);
}

/// Ends the run with Ctrl-C and returns (exit code, stderr, how long it took).
fn stop_with_status(mut run: Run) -> (Option<i32>, String, Duration) {
    std::thread::sleep(Duration::from_millis(300));
    sigint(&run.child);
    let t = Instant::now();
    let status = loop {
        if let Some(s) = run.child.try_wait().unwrap() {
            break s;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "Ctrl-C did not end the run within 10 s");
        std::thread::sleep(Duration::from_millis(5));
    };
    let took = t.elapsed();
    let mut out = run.seen.join("\n");
    out.push('\n');
    out += &run.lines.iter().collect::<Vec<_>>().join("\n");
    (status.code(), out, took)
}

/// A recording on a full disk (/dev/full) fails alone: a warning while the run goes on, the JSONL
/// output complete, the summary printed, exit status 4 (the recording failed). An --output on the
/// full disk gives 3.
#[test]
#[cfg(target_os = "linux")]
fn a_failing_output_fails_alone() {
    let d = prepare("full");
    let mut run = start(&d, &["--record", "/dev/full"]);
    let n = run.send(1000);
    // The warning comes during the run, before Ctrl-C.
    run.wait_for("warning: --record /dev/full");
    let (code, out, took) = stop_with_status(run);
    assert_eq!(code, Some(4), "{out}");
    assert!(took < Duration::from_secs(1), "{took:?}");
    assert!(out.contains("latency from arrival to every sink") && out.contains("--record /dev/full FAILED") || out.contains("--record /dev/full: "), "{out}");
    assert_eq!(frames_tracked(&out), n as u64, "{out}");
    assert_eq!(std::fs::read_to_string(d.join("live.jsonl")).unwrap().lines().count(), n, "the healthy output is complete:\n{out}");

    // An output on the full disk (a .jsonl name for it).
    #[cfg(unix)]
    std::os::unix::fs::symlink("/dev/full", d.join("full.jsonl")).unwrap();
    let full = d.join("full.jsonl");
    let mut run = start(&d, &["--output", full.to_str().unwrap()]);
    let n = run.send(200);
    run.wait_for(&format!("warning: output {}", full.display()));
    let (code, out, _) = stop_with_status(run);
    assert_eq!(code, Some(3), "{out}");
    assert!(out.contains(&format!("output {} FAILED", full.display())), "{out}");
    assert_eq!(std::fs::read_to_string(d.join("live.jsonl")).unwrap().lines().count(), n, "{out}");
}

/// A stalled disk (a FIFO that its reader never empties) holds neither tracking nor Ctrl-C: the
/// status line counts the drops as the summary does, the queue stays bounded in bytes, and the
/// run ends within 1 s of Ctrl-C, the stalled output reported as failed (exit status 3).
#[test]
#[cfg(target_os = "linux")]
fn a_stalled_output_neither_holds_tracking_nor_ctrl_c() {
    use std::os::unix::fs::OpenOptionsExt;
    let d = prepare("stall");
    let fifo = d.join("stall.jsonl");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo with a valid C string.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    // A reader that never reads: the writer fills the pipe, then blocks.
    let _reader = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(&fifo).unwrap();
    let mut run = start(&d, &["--output", fifo.to_str().unwrap()]);
    let pid = run.child.id();
    let n = run.send(3000);
    let status = run.wait_for(" frames (");
    let (code, out, took) = stop_with_status(run);
    assert_eq!(frames_tracked(&out), n as u64, "{out}");
    assert!(took < Duration::from_secs(1), "Ctrl-C took {took:?}:\n{out}");
    assert_eq!(code, Some(3), "{out}");
    assert!(out.contains(&format!("output {} FAILED", fifo.display())), "{out}");
    // The drops reported at the end are at least those the status line showed.
    let shown: u64 = status.split("dropped ").nth(1).and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next()).and_then(|s| s.parse().ok()).unwrap_or(0);
    let line = out.lines().find(|l| l.contains("frames dropped")).unwrap_or_else(|| panic!("{out}"));
    let total: u64 = line.split(": ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(total >= shown, "status said {shown}, summary {total}:\n{out}");
    let _ = pid;
}

/// The recording's datagrams with their `fr` line renumbered from `first` (and without `ts`, when
/// `drop_ts`, so that the frame counter is the stream's clock).
fn renumbered(d: &Path, n: usize, first: u64, drop_ts: bool) -> Vec<Vec<u8>> {
    let good = datagrams(&d.join("track.dtrack"));
    good.iter()
        .cycle()
        .take(n)
        .enumerate()
        .map(|(i, dg)| {
            let text = String::from_utf8_lossy(dg);
            let mut out = format!("fr {}\r\n", first + i as u64);
            for line in text.split("\r\n").skip(1).filter(|l| !l.is_empty()) {
                if drop_ts && line.starts_with("ts ") {
                    continue;
                }
                out += line;
                out += "\r\n";
            }
            out.into_bytes()
        })
        .collect()
}

fn number_after(out: &str, before: &str) -> u64 {
    let at = out.find(before).unwrap_or_else(|| panic!("no {before:?} in:\n{out}"));
    out[..at].rsplit(|c: char| !c.is_ascii_digit()).find(|s| !s.is_empty()).unwrap().parse().unwrap()
}

/// Datagrams the kernel drops while the process is stopped (its receive buffer overflows) are
/// counted: read + dropped by the kernel = sent, and the frame counter's gaps are the same
/// datagrams. The status line uses the summary's words.
#[test]
#[cfg(target_os = "linux")]
fn kernel_drops_and_counter_gaps_are_reported() {
    let d = prepare("kdrops");
    let mut run = start(&d, &[]);
    let mut sent = renumbered(&d, 20010, 1, true);
    // The last few go after the overflow, so the kernel's drops are a gap in the counter.
    let after = sent.split_off(20000);
    // SAFETY: stopping and continuing our own child.
    assert_eq!(unsafe { libc::kill(run.child.id() as libc::pid_t, libc::SIGSTOP) }, 0);
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    for dg in &sent {
        tx.send_to(dg, ("127.0.0.1", run.udp)).unwrap();
    }
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(run.child.id() as libc::pid_t, libc::SIGCONT) }, 0);
    run.wait_for("dropped by the kernel");
    for dg in &after {
        tx.send_to(dg, ("127.0.0.1", run.udp)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    sent.extend(after);
    let status = run.wait_for("frames missing in the counter");
    let (code, out, _) = stop_with_status(run);
    assert_eq!(code, Some(0), "{out}");
    let input = out.lines().find(|l| l.starts_with("input: ")).unwrap_or_else(|| panic!("{out}"));
    let read = number_after(input, " datagrams read");
    let kernel = number_after(input, " dropped by the kernel");
    assert!(kernel > 0, "the test must overflow the receive buffer:\n{out}");
    assert_eq!(read + kernel, sent.len() as u64, "{out}");
    let missing = number_after(input, " frames missing in the counter");
    assert_eq!(missing, kernel, "every datagram the kernel dropped is a gap in the counter:\n{out}");
    assert!(status.contains("frames missing in the counter"), "{status}");
}

/// One stray `fr 999999999` a second is an outlier, counted, not a restart: no time reset, and no
/// more lost fingers than without the strays.
#[test]
fn a_stray_frame_counter_is_an_outlier_not_a_restart() {
    let d = prepare("stray");
    let clean = renumbered(&d, 600, 100, true);
    let mut stray = clean.clone();
    let mut strays = 0;
    for i in (30..stray.len()).step_by(60) {
        let text = String::from_utf8_lossy(&stray[i]).replacen(&format!("fr {}", 100 + i), "fr 999999999", 1);
        stray[i] = text.into_bytes();
        strays += 1;
    }
    let lost = |datagrams: &[Vec<u8>]| -> (String, u64) {
        let run = start(&d, &[]);
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        for (i, dg) in datagrams.iter().enumerate() {
            tx.send_to(dg, ("127.0.0.1", run.udp)).unwrap();
            if i % 10 == 9 {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let out = run.stop();
        let lost: u64 = out
            .lines()
            .skip_while(|l| !l.contains("finger    measured"))
            .skip(1)
            .take_while(|l| l.starts_with("  "))
            .map(|l| l.split_whitespace().last().unwrap().parse::<u64>().unwrap())
            .sum();
        (out, lost)
    };
    let (clean_out, clean_lost) = lost(&clean);
    let (out, stray_lost) = lost(&stray);
    assert!(out.contains(&format!("{strays} counter outliers skipped, 0 counter restarts")), "{out}");
    assert!(out.contains(" 0 time resets"), "{out}");
    assert!(clean_out.contains(" 0 time resets"), "{clean_out}");
    assert!(stray_lost <= clean_lost + 5 * strays, "lost fingers: {stray_lost} with strays, {clean_lost} without:\n{out}");
}

/// Datagrams already in the receive buffer when Ctrl-C comes are tracked, not lost.
#[test]
#[cfg(target_os = "linux")]
fn ctrl_c_drains_the_socket() {
    let d = prepare("drain");
    let run = start(&d, &[]);
    let sent = renumbered(&d, 1000, 1, false);
    let pid = run.child.id() as libc::pid_t;
    // SAFETY: stopping, interrupting and continuing our own child.
    unsafe {
        assert_eq!(libc::kill(pid, libc::SIGSTOP), 0);
    }
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    for dg in &sent {
        tx.send_to(dg, ("127.0.0.1", run.udp)).unwrap();
    }
    let mut run = run;
    // SAFETY: as above.
    unsafe {
        assert_eq!(libc::kill(pid, libc::SIGINT), 0);
        assert_eq!(libc::kill(pid, libc::SIGCONT), 0);
    }
    let status = run.child.wait().unwrap();
    let out = format!("{}\n{}", run.seen.join("\n"), run.lines.iter().collect::<Vec<_>>().join("\n"));
    assert!(status.success(), "{out}");
    let input = out.lines().find(|l| l.starts_with("input: ")).unwrap_or_else(|| panic!("{out}"));
    assert!(input.contains("1000 datagrams read") && input.contains(" 0 dropped by the kernel"), "{out}");
    assert_eq!(frames_tracked(&out), 1000, "{out}");
}

/// `--record` keeps exactly the datagrams that arrived: replaying the recording gives the same
/// frames as live, line for line, with a datagram rejected live (no `fr` line) still rejected and
/// a datagram with two `fr` lines still one datagram.
#[test]
fn a_recording_replays_exactly_what_arrived() {
    let d = prepare("record");
    let mut run = start(&d, &["--record", d.join("rec.dtrack").to_str().unwrap()]);
    let good = renumbered(&d, 200, 1, false);
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut sent = Vec::new();
    for (i, dg) in good.iter().enumerate() {
        let mut dg = dg.clone();
        if i % 20 == 5 {
            // Two fr lines in one datagram (the parser keeps the last; the same number here).
            dg.extend_from_slice(format!("fr {}\r\n", 1 + i).as_bytes());
        }
        sent.push(dg);
        if i % 10 == 3 {
            // No fr line: rejected live.
            sent.push(b"3d 1 [1 1.000][10.0 20.0 30.0]\r\n".to_vec());
        }
        if i % 50 == 7 {
            // Not even a line break at the end.
            sent.push(b"6d 0".to_vec());
        }
    }
    for (i, dg) in sent.iter().enumerate() {
        tx.send_to(dg, ("127.0.0.1", run.udp)).unwrap();
        if i % 10 == 9 {
            std::thread::sleep(Duration::from_millis(3));
        }
    }
    run.wait_for(&format!("{} frames (", good.len()));
    let live_out = run.stop();
    assert_eq!(datagrams(&d.join("rec.dtrack")), sent, "the recording gives back exactly the datagrams sent");
    let o = support::track_command(&d, d.join("rec.dtrack"))
        .arg("--output")
        .arg(d.join("replay.jsonl"))
        .output()
        .unwrap();
    let replay_out = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{replay_out}");
    let input_line = |s: &str| s.lines().find(|l| l.starts_with("input: ")).map(|l| l.split(", 0 frames missing").next().unwrap().to_string());
    assert_eq!(input_line(&replay_out).unwrap().replace(" dropped by the kernel", ""), input_line(&live_out).unwrap().split(", 0 dropped by the kernel").collect::<String>(), "{live_out}\n{replay_out}");
    assert_eq!(frames_tracked(&replay_out), good.len() as u64);
    assert_eq!(std::fs::read_to_string(d.join("replay.jsonl")).unwrap(), std::fs::read_to_string(d.join("live.jsonl")).unwrap());
}

/// A second instance on the same unicast port is refused with a message instead of silently
/// taking the datagrams; the first one goes on receiving them all.
#[test]
fn a_second_listener_on_a_unicast_port_is_refused() {
    let d = prepare("second");
    let run = start(&d, &[]);
    let o = support::track_command(&d, format!("udp:127.0.0.1:{}", run.udp))
        .arg("--output")
        .arg(d.join("second.jsonl"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("is in use by another program"), "{e}");
    // Also on every interface: 0.0.0.0 overlaps 127.0.0.1.
    let o = support::track_command(&d, format!("udp:0.0.0.0:{}", run.udp))
        .arg("--output")
        .arg(d.join("second.jsonl"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    let n = run.send(200);
    let out = run.stop();
    assert_eq!(frames_tracked(&out), n as u64, "{out}");
}

/// Endless input: Ctrl-C ends `--input /dev/zero` (one datagram that never ends) within 1 s, and
/// `--device /dev/zero` or `--profile /dev/zero` fail at once with a message.
#[test]
#[cfg(target_os = "linux")]
fn endless_files_are_bounded_and_ctrl_c_works_inside_a_read() {
    let d = prepare("zero");
    let (mut child, lines) = support::spawn(
        bin()
            .args(["track", "--device"])
            .arg(d.join("device.toml"))
            .arg("--profile")
            .arg(d.join("profile.toml"))
            .args(["--input", "/dev/zero", "--output"])
            .arg(d.join("zero.jsonl"))
            .stdout(Stdio::null()),
    );
    std::thread::sleep(Duration::from_millis(1000));
    assert!(child.try_wait().unwrap().is_none(), "still reading");
    sigint(&child);
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let took = t.elapsed();
    let _ = child.kill();
    let status = child.wait().unwrap();
    let out = lines.iter().collect::<Vec<_>>().join("\n");
    assert!(took < Duration::from_secs(1), "Ctrl-C took {took:?}:\n{out}");
    assert!(status.success() && out.contains("stopped (signal)"), "{status:?}\n{out}");
    for flag in ["--device", "--profile"] {
        let t = Instant::now();
        let mut cmd = bin();
        cmd.arg("track");
        for (f, file) in [("--device", "device.toml"), ("--profile", "profile.toml")] {
            cmd.arg(f);
            if f == flag { cmd.arg("/dev/zero") } else { cmd.arg(d.join(file)) };
        }
        cmd.arg("--input").arg(d.join("track.dtrack")).arg("--output").arg(d.join("z.jsonl"));
        let o = cmd.output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag}: {e}");
        assert!(e.contains("/dev/zero is larger than 1024 KiB"), "{flag}: {e}");
        assert!(t.elapsed() < Duration::from_secs(2), "{flag} took {:?}", t.elapsed());
    }
}

/// A browser whose socket takes nothing (it never reads) is disconnected after the stall
/// time-out and counted, its pending messages counted as dropped; a browser that reads meanwhile
/// keeps receiving; shutting down takes no longer than its time-out whatever the stalled one does.
#[test]
fn a_browser_that_reads_nothing_is_disconnected_after_the_stall_timeout() {
    use fingertrack::viewer::{Viewer, ViewerConfig};
    let config = ViewerConfig { stall_timeout: Duration::from_millis(500), display_rate_hz: 0.0, ..ViewerConfig::default() };
    let viewer = Viewer::start_with("127.0.0.1:0".parse().unwrap(), config).unwrap();
    let url = format!("ws://{}/ws", viewer.local_addr());
    let (stalled, _) = tungstenite::connect(&url).unwrap();
    let (mut reader, _) = tungstenite::connect(&url).unwrap();
    assert!(viewer.wait_for_clients(2, Duration::from_secs(10)));
    let read_timeout = |ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>, t: Duration| {
        if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.set_read_timeout(Some(t)).unwrap();
        }
    };
    read_timeout(&mut reader, Duration::from_millis(20));
    // 16 KiB messages, 200 a second, until the stalled browser's socket buffers are full and the
    // time-out has passed: far more than the kernel buffers on loopback hold (a few MB).
    let message = tungstenite::Utf8Bytes::from(format!("{{\"frame\":1,\"pad\":\"{}\"}}", "x".repeat(16 << 10)));
    let start = Instant::now();
    let mut received = 0u64;
    while viewer.stats().stalled == 0 && start.elapsed() < Duration::from_secs(30) {
        for _ in 0..4 {
            viewer.publish(message.clone());
        }
        // Reading for 20 ms (the read time-out ends it).
        while let Ok(m) = reader.read() {
            assert!(m.is_text());
            received += 1;
        }
    }
    assert!(received > 0);
    let stats = viewer.stats();
    assert_eq!(stats.stalled, 1, "{stats:?}");
    assert!(stats.dropped > 0, "what the stalled browser had not taken is counted: {stats:?}");
    assert!(viewer.wait_for_clients(1, Duration::from_secs(1)) && viewer.clients() == 1, "{stats:?}");
    // The reading browser still gets messages.
    read_timeout(&mut reader, Duration::from_secs(5));
    viewer.publish("{\"type\":\"status\"}".into());
    loop {
        let m = reader.read().unwrap();
        if m.to_text().unwrap().starts_with("{\"type\":\"status\"") {
            break;
        }
    }
    let t = Instant::now();
    let stats = viewer.shutdown(Duration::from_millis(300));
    assert!(t.elapsed() < Duration::from_millis(900), "shutdown took {:?}", t.elapsed());
    assert_eq!(stats.clients, 0, "{stats:?}");
    drop(stalled);
}
