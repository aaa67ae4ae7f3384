//! The live path on loopback only (127.0.0.1; multicast only inside a network namespace this test
//! creates): DTrack datagrams in → one `gl` datagram out per frame, read back by our own reader;
//! Ctrl-C; recording and replay; the viewer's WebSocket carrying exactly the JSONL objects.

use fingertrack::run::calibrate_frames;
use fingertrack::sink::{Delivery, SinkSpec, Sinks};
use fingertrack::viewer::{Viewer, ViewerConfig};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::write_jsonl;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::parse_gl_datagram;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod support;
use support::{bin, datagrams, free_udp_port, sigint};

fn tmpdir(name: &str) -> PathBuf {
    support::tmpdir("live", name)
}

/// Starts `fingertrack` with stderr read line by line on a thread (stdout piped).
fn spawn(cmd: &mut Command) -> (Child, mpsc::Receiver<String>) {
    support::spawn(cmd.stdout(Stdio::piped()))
}

/// simulate + calibrate into `d` (passive markers, 3 s of free motion).
fn prepare(d: &Path) {
    support::simulated_session(d, 5, 3.0);
}

/// Waits for a stderr line containing `what`; returns it and every line before.
fn wait_for(rx: &mpsc::Receiver<String>, what: &str) -> Vec<String> {
    let mut seen = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) {
            let hit = line.contains(what);
            seen.push(line);
            if hit {
                return seen;
            }
        }
    }
    panic!("no {what:?} on stderr; got {seen:?}");
}

fn rest(rx: &mpsc::Receiver<String>) -> String {
    rx.iter().collect::<Vec<_>>().join("\n")
}

/// Receives `gl` datagrams until `n` arrived or nothing came for 5 s.
fn receive(socket: &UdpSocket, n: usize) -> Vec<Vec<u8>> {
    socket.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut buf = vec![0u8; 65536];
    let mut got = Vec::new();
    while got.len() < n {
        match socket.recv(&mut buf) {
            Ok(k) => got.push(buf[..k].to_vec()),
            Err(_) => break,
        }
    }
    got
}

/// Offline reference: `track` of the recording into a gl file, split into datagrams.
fn offline_gl(d: &Path, input: &Path) -> Vec<Vec<u8>> {
    let out = d.join(format!("{}.offline.gl.dtrack", input.file_name().unwrap().to_string_lossy()));
    let o = support::track_command(d, input)
        .arg("--output")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    datagrams(&out)
}

/// DTrack datagrams over UDP in, one `gl` datagram out per frame to two destinations, byte for
/// byte what tracking the same recording offline gives; malformed datagrams counted and skipped;
/// the raw input recorded; Ctrl-C ends with the summary and exit status 0.
#[test]
fn udp_in_gl_out_one_per_frame_with_ctrl_c_summary() {
    let d = tmpdir("udp");
    prepare(&d);
    let good = datagrams(&d.join("track.dtrack"));
    assert!(good.len() >= 150);
    let good = &good[..150];
    let port = free_udp_port();
    let rx1 = UdpSocket::bind("127.0.0.1:0").unwrap();
    let rx2 = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (addr1, addr2) = (rx1.local_addr().unwrap(), rx2.local_addr().unwrap());
    let (mut child, lines) = spawn(
        support::track_command(&d, format!("udp:127.0.0.1:{port}"))
            .arg("--output")
            .arg(format!("udp:{addr1}"))
            .arg("--output")
            .arg(format!("udp:{addr2}"))
            .arg("--output")
            .arg(d.join("live.jsonl"))
            .arg("--record")
            .arg(d.join("rec.dtrack")),
    );
    wait_for(&lines, "listening for DTrack datagrams");
    // Receive while sending: a receiver's socket buffer holds only some 90 gl datagrams.
    let n = good.len();
    let receiver1 = std::thread::spawn(move || receive(&rx1, n));
    let receiver2 = std::thread::spawn(move || receive(&rx2, n));
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let malformed: [&[u8]; 3] = [b"hello\r\n", b"fr -3\r\n3d 0\r\n", &[0xff, 0x00, 0x17]];
    let mut sent_raw = Vec::new();
    for (i, dg) in good.iter().enumerate() {
        if i % 50 == 10 {
            let bad = malformed[i / 50];
            tx.send_to(bad, ("127.0.0.1", port)).unwrap();
            sent_raw.push(bad.to_vec());
        }
        tx.send_to(dg, ("127.0.0.1", port)).unwrap();
        sent_raw.push(dg.clone());
        if i % 10 == 9 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    let got1 = receiver1.join().unwrap();
    let got2 = receiver2.join().unwrap();
    sigint(&child);
    let status = child.wait().unwrap();
    let stderr = rest(&lines);
    assert!(status.success(), "exit {status:?}: {stderr}");
    assert!(stderr.contains("stopped (signal)"), "{stderr}");
    assert!(stderr.contains("153 datagrams read, 3 rejected"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    // One gl datagram per frame, in order, frame numbers those of the input.
    assert_eq!(got1.len(), good.len(), "destination 1");
    assert_eq!(got2, got1, "both destinations get the same datagrams");
    let reference = offline_gl(&d, &d.join("track.dtrack"));
    for (i, gl) in got1.iter().enumerate() {
        let parsed = parse_gl_datagram(gl).expect("our reader reads the gl datagram");
        let mut frame = fingertrack_dtrack::Frame::default();
        fingertrack_dtrack::parse_datagram(&good[i], &mut frame).unwrap();
        assert_eq!(parsed.frame, frame.number);
        assert_eq!(parsed.hands.len(), 1);
        assert_eq!(gl, &reference[i], "live gl datagram {i} differs from the offline one");
    }
    // The JSONL file has one line per frame.
    let jsonl = std::fs::read_to_string(d.join("live.jsonl")).unwrap();
    assert_eq!(jsonl.lines().count(), good.len());
    // The recording gives back every datagram exactly as received, malformed ones included.
    assert_eq!(datagrams(&d.join("rec.dtrack")), sent_raw);
    assert!(stderr.contains("150 gl datagrams sent, 0 dropped"), "{stderr}");
    assert!(stderr.contains("latency from arrival to every sink: p50"), "{stderr}");
}

/// A recording replayed at 20× real time into a UDP sink: every frame arrives once, in order,
/// and the replay takes at least the recording's duration / 20.
#[test]
fn replay_at_a_rate_into_live_sinks() {
    let d = tmpdir("replay");
    prepare(&d);
    let input = d.join("track.dtrack");
    let n = datagrams(&input).len();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let start = Instant::now();
    let (mut child, lines) = spawn(
        support::track_command(&d, &input)
            .args(["--replay-speed", "20", "--output"])
            .arg(format!("udp:{}", rx.local_addr().unwrap())),
    );
    let got = receive(&rx, n);
    let status = child.wait().unwrap();
    let elapsed = start.elapsed();
    let stderr = rest(&lines);
    assert!(status.success(), "{stderr}");
    assert_eq!(got.len(), n, "{stderr}");
    let reference = offline_gl(&d, &input);
    assert_eq!(got, reference);
    // 3 s recorded at 60 Hz, 20× faster: at least 0.15 s (a lower bound only; no speed claim).
    let recorded_s = (n - 1) as f64 / 60.0;
    assert!(elapsed.as_secs_f64() >= recorded_s / 20.0, "{elapsed:?}");
}

/// Port and address errors are one clear line, exit status 2.
#[test]
fn live_argument_errors_are_clear() {
    let d = tmpdir("args");
    prepare(&d);
    let track = |extra: &[&str]| {
        bin()
            .args(["track", "--device"])
            .arg(d.join("device.toml"))
            .arg("--profile")
            .arg(d.join("profile.toml"))
            .args(extra)
            .output()
            .unwrap()
    };
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    let input = d.join("track.dtrack");
    let input = input.to_str().unwrap();
    for (args, message) in [
        (vec!["--input", input, "--output", &format!("ws:127.0.0.1:{port}")][..].to_vec(), "already in use"),
        (vec!["--input", "udp:127.0.0.1:5000", "--replay-speed", "2", "--output", "x.jsonl"], "--replay-speed paces a recording"),
        (vec!["--input", input, "--output", "udp:127.0.0.1"], "expected HOST:PORT"),
        (vec!["--input", input, "--output", "udp:127.0.0.1:0"], "port 0 is not a destination"),
        (vec!["--input", input], "at least one --output"),
    ] {
        let o = track(&args);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(message), "{args:?}: {e}");
    }
}

/// Frames of a simulated, calibrated, tracked session (FrameResults and their input frames).
fn tracked(seconds: f64) -> (Vec<fingertrack_core::output::FrameResult>, Vec<fingertrack_dtrack::Frame>) {
    let sim = fingertrack_sim::simulate(&fingertrack_sim::Scenario { seed: 9, rate_hz: 60.0, tracking_s: seconds, ..Default::default() }.passive());
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut results = Vec::new();
    for f in &sim.tracking {
        tracker.process(f, &mut result);
        results.push(result.clone());
    }
    (results, sim.tracking)
}

fn http_get(addr: SocketAddr, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

/// The viewer serves its page and script on the WebSocket's port, and every frame message is
/// exactly the frame's JSONL object; typed extra messages come after each frame.
#[test]
fn viewer_streams_exactly_the_jsonl_objects() {
    let (results, frames) = tracked(1.0);
    // Every message forwarded (no display-rate limit), so that each one can be compared.
    let every = ViewerConfig { display_rate_hz: 0.0, ..ViewerConfig::default() };
    let mut sinks = Sinks::open_with(&[SinkSpec::Viewer("127.0.0.1:0".parse().unwrap())], 1, Delivery::Live { queue_frames: 64 }, &every).unwrap();
    let addr = sinks.viewers()[0].local_addr();
    assert_ne!(addr.port(), 0);
    let page = http_get(addr, "/");
    assert!(page.starts_with("HTTP/1.1 200") && page.contains("<canvas id=\"scene\"") && page.contains("viewer.js"), "{page}");
    assert!(http_get(addr, "/viewer.js").contains("new WebSocket("));
    assert!(http_get(addr, "/nothing").starts_with("HTTP/1.1 404"));
    // Nothing on the page loads from elsewhere.
    assert!(!page.contains("http://") && !page.contains("https://") && !fingertrack::viewer::VIEWER_JS.contains("https://"));

    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    assert!(sinks.viewers()[0].wait_for_clients(1, Duration::from_secs(10)));
    for (r, f) in results.iter().zip(&frames) {
        sinks.write(r, Some(f)).unwrap();
    }
    let mut line = Vec::new();
    for (r, f) in results.iter().zip(&frames) {
        line.clear();
        write_jsonl(&mut line, r);
        let expected = std::str::from_utf8(&line).unwrap().trim_end();
        let msg = ws.read().unwrap();
        assert_eq!(msg.to_text().unwrap(), expected, "frame {}", r.frame);
        let input = ws.read().unwrap();
        let input = input.to_text().unwrap();
        assert!(input.starts_with(&format!("{{\"type\":\"input\",\"frame\":{},", f.number)), "{input}");
        assert_eq!(input.matches("],[").count() + 1, f.markers.len(), "{input}");
    }
    let report = sinks.finish().unwrap();
    assert_eq!(report.viewers[0].1.dropped, 0);
    assert_eq!(report.viewers[0].1.sent, 2 * results.len() as u64);
}

/// A browser that never reads does not hold up tracking: its oldest frames are dropped and
/// counted, and every published frame is either sent or dropped.
#[test]
fn a_stalled_browser_loses_old_frames_not_the_input() {
    let (results, _) = tracked(0.5);
    let every = ViewerConfig { display_rate_hz: 0.0, ..ViewerConfig::default() };
    let viewer = Viewer::start_with("127.0.0.1:0".parse().unwrap(), every).unwrap();
    let (_ws, _) = tungstenite::connect(format!("ws://{}/ws", viewer.local_addr())).unwrap();
    assert!(viewer.wait_for_clients(1, Duration::from_secs(10)));
    let mut line = Vec::new();
    write_jsonl(&mut line, &results[results.len() / 2]);
    let message = tungstenite::Utf8Bytes::from(String::from_utf8(line).unwrap());
    // Far more than the socket buffers and the client queue hold.
    let n = 20_000u64;
    for _ in 0..n {
        viewer.publish(message.clone());
    }
    assert!(viewer.settle(Duration::from_secs(10)), "the hub hands every message on");
    let stats = viewer.stats();
    assert!(stats.dropped > 0, "{stats:?}");
    assert!(stats.sent + stats.dropped <= n && n - stats.sent - stats.dropped <= fingertrack::viewer::CLIENT_QUEUE as u64 + 1, "{stats:?}");
    drop(viewer);
}

/// By default a browser gets at most 60 messages of each kind a second: of frames published at
/// 300 Hz the newest one per interval is forwarded, in order, the others are counted as coalesced
/// (not dropped), the last frame always arrives, and a message of another kind is not lost.
#[test]
fn frames_reach_a_browser_at_the_display_rate_newest_first() {
    let viewer = Viewer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let (mut ws, _) = tungstenite::connect(format!("ws://{}/ws", viewer.local_addr())).unwrap();
    assert!(viewer.wait_for_clients(1, Duration::from_secs(10)));
    let n = 300u64;
    let start = Instant::now();
    for i in 0..n {
        viewer.publish(format!("{{\"frame\":{i}}}").into());
        viewer.publish(format!("{{\"type\":\"input\",\"frame\":{i}}}").into());
        if i == n / 2 {
            viewer.publish("{\"type\":\"status\",\"frames\":150}".into());
        }
        // 300 Hz on average.
        let due = start + Duration::from_secs_f64((i + 1) as f64 / 300.0);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
    }
    let seconds = start.elapsed().as_secs_f64();
    assert!(viewer.settle(Duration::from_secs(5)));
    let stats = viewer.shutdown(Duration::from_secs(5));
    let mut frames = Vec::new();
    let mut inputs = 0u64;
    let mut status = 0;
    while let Ok(m) = ws.read() {
        let Ok(t) = m.to_text() else { break };
        if let Some(rest) = t.strip_prefix("{\"frame\":") {
            frames.push(rest.trim_end_matches('}').parse::<u64>().unwrap());
        } else if t.starts_with("{\"type\":\"input\"") {
            inputs += 1;
        } else if t.starts_with("{\"type\":\"status\"") {
            status += 1;
        }
    }
    let most = (60.0 * seconds).ceil() as usize + 2;
    assert!(frames.len() <= most && frames.len() >= 20, "{} frames in {seconds:.2} s (at most {most}): {stats:?}", frames.len());
    assert!(frames.windows(2).all(|w| w[0] < w[1]), "in order: {frames:?}");
    assert_eq!(frames.last(), Some(&(n - 1)), "the newest frame arrives");
    assert_eq!(status, 1, "the one status message is forwarded");
    assert_eq!(stats.dropped, 0, "{stats:?}");
    assert_eq!(stats.sent, frames.len() as u64 + inputs + 1, "{stats:?}");
    assert_eq!(stats.sent + stats.coalesced, 2 * n + 1, "each message sent or coalesced: {stats:?}");
}

/// Multicast in and out, inside a network namespace of its own (loopback only): the test re-runs
/// itself under `unshare --net`; skipped with a message where that is not allowed.
#[test]
fn multicast_in_a_network_namespace_of_our_own() {
    if std::env::var_os("FINGERTRACK_IN_NETNS").is_some() {
        return multicast_inside();
    }
    let exe = std::env::current_exe().unwrap();
    let script = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" --exact multicast_in_a_network_namespace_of_our_own --nocapture --test-threads 1";
    let o = match Command::new("unshare").args(["--net", "--", "sh", "-c", script]).arg(&exe).env("FINGERTRACK_IN_NETNS", "1").output() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("SKIPPED multicast test: cannot run unshare ({e})");
            return;
        }
    };
    let out = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    if !o.status.success() && (out.contains("Operation not permitted") || out.contains("unshare failed")) {
        eprintln!("SKIPPED multicast test: no permission to create a network namespace here:\n{out}");
        return;
    }
    assert!(o.status.success() && out.contains("multicast ok"), "{out}");
}

fn multicast_inside() {
    let d = tmpdir("mcast");
    prepare(&d);
    let good = datagrams(&d.join("track.dtrack"));
    let good = &good[..60];
    let port = free_udp_port();
    let out_group: std::net::Ipv4Addr = "239.255.42.2".parse().unwrap();
    let rx = UdpSocket::bind(("0.0.0.0", 0)).unwrap();
    rx.join_multicast_v4(&out_group, &std::net::Ipv4Addr::UNSPECIFIED).unwrap();
    let rx_port = rx.local_addr().unwrap().port();
    let (mut child, lines) = spawn(
        support::track_command(&d, format!("udp:239.255.42.1:{port}"))
            .arg("--output")
            .arg(format!("udp:{out_group}:{rx_port}")),
    );
    wait_for(&lines, "listening for DTrack datagrams");
    let n = good.len();
    let receiver = std::thread::spawn(move || receive(&rx, n));
    let tx = UdpSocket::bind("0.0.0.0:0").unwrap();
    tx.set_multicast_loop_v4(true).unwrap();
    for dg in good {
        tx.send_to(dg, ("239.255.42.1", port)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let got = receiver.join().unwrap();
    sigint(&child);
    let status = child.wait().unwrap();
    let stderr = rest(&lines);
    assert!(status.success(), "{stderr}");
    assert_eq!(got.len(), good.len(), "{stderr}");
    let reference = offline_gl(&d, &d.join("track.dtrack"));
    assert_eq!(got[..], reference[..good.len()]);
    println!("multicast ok: {} gl datagrams from group 239.255.42.1 to group {out_group}", got.len());
}
