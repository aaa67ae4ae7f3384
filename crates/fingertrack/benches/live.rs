//! The live path on loopback: added latency from a DTrack datagram's arrival to its `gl` datagram
//! leaving, and a 300 Hz soak with two hands and a browser connection.
//!
//! ```text
//! cargo bench -p fingertrack --bench live                         # latency percentiles + divan
//! FINGERTRACK_SOAK_S=600 cargo bench -p fingertrack --bench live  # and a 10-minute soak
//! FINGERTRACK_VIEWER_SOAK_S=20 cargo bench -p fingertrack --bench live  # 100 idle + 10 slow browsers only
//! ```
//!
//! Latency is measured inside the pipeline (`Instant` when `recv` returned → every sink had the
//! result, the UDP `gl` send being the first), over 20 000 datagrams of one 5-finger hand sent
//! one at a time; the round trip a client sees (send → `gl` received) is printed beside it and
//! measured by divan.

use fingertrack::live::{Pipeline, run_udp};
use fingertrack::signal::StopFlag;
use fingertrack::sink::{Delivery, FILE_QUEUE, SinkSpec, Sinks};
use fingertrack::udp::open_input;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::Side;
use fingertrack_dtrack::{Frame, write_frame};
use fingertrack_sim::{Rng, Scenario, model_hand, simulate_hand};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A session of `hands` simulated hands (right, then left on target 1), calibrated; the device,
/// profile and the merged tracking frames.
fn session(hands: usize, rate_hz: f64, seconds: f64) -> (DeviceConfig, Profile, Vec<Frame>) {
    let mut device_toml = String::new();
    let mut profile = Profile { hands: Vec::new() };
    let mut merged: Vec<Frame> = Vec::new();
    for h in 0..hands {
        let side = if h == 0 { Side::Right } else { Side::Left };
        let s = Scenario { seed: 1 + h as u64, side, rate_hz, tracking_s: seconds, ..Default::default() }.passive();
        let mut hand = model_hand(side, 1.0, s.tip_offset_mm, s.thumb_nail_mm, &mut Rng::stream(s.seed, 1));
        hand.target_id = h as u32;
        hand.name = side.name().to_string();
        let sim = simulate_hand(&s, hand);
        let one = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
        let (p, _) = fingertrack_core::calibrate::calibrate(&one.hands[0], &sim.calibration).expect("calibrates");
        profile.hands.push(p);
        device_toml += &sim.device_toml;
        for (i, f) in sim.tracking.into_iter().enumerate() {
            if h == 0 {
                merged.push(f);
            } else {
                let m = &mut merged[i];
                m.bodies.extend(f.bodies);
                m.markers.extend(f.markers.into_iter().map(|mut k| {
                    k.id += 1000;
                    k
                }));
            }
        }
    }
    (DeviceConfig::from_toml_str(&device_toml).unwrap(), profile, merged)
}

fn datagrams(frames: &[Frame]) -> Vec<Vec<u8>> {
    frames
        .iter()
        .map(|f| {
            let mut d = Vec::new();
            write_frame(&mut d, f);
            d
        })
        .collect()
}

struct Live {
    input: SocketAddr,
    viewers: Vec<SocketAddr>,
    stop: StopFlag,
    thread: JoinHandle<Pipeline>,
}

/// Starts a pipeline listening on 127.0.0.1 with the given outputs, on its own thread.
fn start(device: &DeviceConfig, profile: &Profile, outputs: &[SinkSpec]) -> Live {
    let tracker = Tracker::new(device, profile, TrackerSettings::default()).unwrap();
    let sinks = Sinks::open(outputs, device.hands.len() as u32, Delivery::Live { queue_frames: FILE_QUEUE }).unwrap();
    let viewers = sinks.viewers().iter().map(|v| v.local_addr()).collect();
    let socket = open_input("127.0.0.1:0".parse().unwrap()).unwrap();
    let input = socket.local_addr().unwrap();
    let stop = StopFlag::default();
    let flag = stop.clone();
    let thread = std::thread::spawn(move || {
        let mut p = Pipeline::new(tracker, sinks, "bench");
        run_udp(&mut p, &socket, &flag, None).unwrap();
        p
    });
    Live { input, viewers, stop, thread }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

/// One datagram at a time: send, wait for its gl datagram. Prints the pipeline's own latency
/// histogram and the client's round trip.
fn latency_report() {
    let (device, profile, frames) = session(1, 60.0, 20.0);
    let dgs = datagrams(&frames);
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let live = start(&device, &profile, &[SinkSpec::Udp(client.local_addr().unwrap())]);
    let mut buf = vec![0u8; 65536];
    let mut round_trips = Vec::new();
    let n = 20_000;
    for i in 0..n + 1000 {
        let t = Instant::now();
        client.send_to(&dgs[i % dgs.len()], live.input).unwrap();
        client.recv(&mut buf).expect("a gl datagram for every datagram");
        if i >= 1000 {
            round_trips.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    live.stop.store(true, Ordering::Relaxed);
    let p = live.thread.join().unwrap();
    round_trips.sort_by(f64::total_cmp);
    let lat = p.latency();
    println!("live latency, one 5-finger hand, loopback, {} datagrams (1000 warm-up included):", lat.count());
    println!(
        "  added latency, arrival → gl sent (inside fingertrack): p50 ≤ {:.0} µs, p99 ≤ {:.0} µs, max {:.0} µs",
        lat.quantile_us(0.5).unwrap(),
        lat.quantile_us(0.99).unwrap(),
        lat.max().as_secs_f64() * 1e6
    );
    println!(
        "  client round trip, send → gl received ({n} datagrams): p50 {:.1} µs, p99 {:.1} µs",
        percentile(&round_trips, 0.5),
        percentile(&round_trips, 0.99)
    );
    assert_eq!(p.stats().frames as usize, n + 1000);
}

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()))
        .unwrap_or(0)
}

/// 300 Hz, two hands, a browser (WebSocket client) connected and a gl receiver, for `seconds`.
fn soak(seconds: f64) {
    let rate = 300.0;
    let (device, profile, frames) = session(2, rate, 20.0);
    let dgs = datagrams(&frames);
    let gl_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    gl_rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let live = start(&device, &profile, &[SinkSpec::Udp(gl_rx.local_addr().unwrap()), SinkSpec::Viewer("127.0.0.1:0".parse().unwrap())]);
    let viewer_addr = live.viewers[0];
    let (mut ws, _) = tungstenite::connect(format!("ws://{viewer_addr}/ws")).expect("viewer");
    let browser = std::thread::spawn(move || {
        let mut n = 0u64;
        while let Ok(m) = ws.read() {
            if m.is_close() {
                break;
            }
            n += 1;
        }
        n
    });
    let gl = std::thread::spawn(move || {
        let mut buf = vec![0u8; 65536];
        let mut n = 0u64;
        while gl_rx.recv(&mut buf).is_ok() {
            n += 1;
        }
        n
    });
    std::thread::sleep(Duration::from_millis(200));
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let start_t = Instant::now();
    let total = (seconds * rate) as usize;
    let mut rss = Vec::new();
    for i in 0..total {
        let due = start_t + Duration::from_secs_f64(i as f64 / rate);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        tx.send_to(&dgs[i % dgs.len()], live.input).unwrap();
        if i % (rate as usize * 60) == 0 {
            rss.push((i as f64 / rate, rss_kib()));
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    rss.push((seconds, rss_kib()));
    live.stop.store(true, Ordering::Relaxed);
    let p = live.thread.join().unwrap();
    let processed = p.stats().frames;
    let summary = p.finish().unwrap();
    let gl_received = gl.join().unwrap();
    let browser_messages = browser.join().unwrap();
    println!("soak: {seconds:.0} s at {rate} Hz, 2 hands, 1 browser:");
    println!("  datagrams sent {total}, tracked {processed}, dropped by fingertrack {}", total as u64 - processed);
    println!("  gl datagrams received {gl_received}; sinks dropped {}", summary.sinks.dropped());
    println!("  browser messages received {browser_messages} (frame + input per frame, status each second)");
    println!("  latency arrival → every sink: {}", summary.latency.summary());
    let first = rss.get(1).or(rss.first()).map(|r| r.1).unwrap_or(0);
    println!(
        "  resident memory (KiB) at t = {}: growth after the first minute {} KiB",
        rss.iter().map(|(t, k)| format!("{t:.0} s {k}")).collect::<Vec<_>>().join(", "),
        rss.last().map(|r| r.1 as i64 - first as i64).unwrap_or(0)
    );
}

/// With `FINGERTRACK_CLIENT_NICE=N` (Linux), the simulated browsers' reading threads run at nice N:
/// to tell the server's own cost from that of the clients sharing the machine's cores.
fn client_priority() {
    #[cfg(target_os = "linux")]
    if let Some(n) = std::env::var("FINGERTRACK_CLIENT_NICE").ok().and_then(|s| s.parse::<i32>().ok()) {
        // SAFETY: changes the calling thread's nice value only.
        unsafe {
            libc::setpriority(libc::PRIO_PROCESS, 0, n);
        }
    }
}

/// Runs `seconds` at 300 Hz with two hands and a gl receiver, and `idle` + `slow` browsers on the
/// viewer: idle ones read everything as it comes (a page left open), slow ones one message every
/// 100 ms (a stalled tab). Returns (sent, tracked, kernel drops, p50 µs, p99 µs, viewer stats).
fn viewer_run(seconds: f64, idle: usize, slow: usize) -> (u64, u64, u64, f64, f64, fingertrack::viewer::ViewerStats) {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    let rate = 300.0;
    let (device, profile, frames) = session(2, rate, 20.0);
    let dgs = datagrams(&frames);
    let gl_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    gl_rx.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let live = start(&device, &profile, &[SinkSpec::Udp(gl_rx.local_addr().unwrap()), SinkSpec::Viewer("127.0.0.1:0".parse().unwrap())]);
    let viewer_addr = live.viewers[0];
    let done = Arc::new(AtomicBool::new(false));
    let connect = |n: usize| -> Vec<tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>> {
        (0..n)
            .map(|_| {
                let (ws, _) = tungstenite::connect(format!("ws://{viewer_addr}/ws")).expect("viewer");
                if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
                    s.set_nonblocking(true).unwrap();
                }
                ws
            })
            .collect()
    };
    let mut idle_ws = connect(idle);
    let mut slow_ws = connect(slow);
    let readers = {
        let d1 = Arc::clone(&done);
        let d2 = Arc::clone(&done);
        let idle_reader = std::thread::spawn(move || {
            client_priority();
            let mut n = 0u64;
            while !d1.load(Ordering::Relaxed) {
                for ws in &mut idle_ws {
                    while let Ok(m) = ws.read() {
                        if m.is_text() {
                            n += 1;
                        }
                    }
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            n
        });
        let slow_reader = std::thread::spawn(move || {
            client_priority();
            let mut n = 0u64;
            while !d2.load(Ordering::Relaxed) {
                for ws in &mut slow_ws {
                    if ws.read().is_ok() {
                        n += 1;
                    }
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            n
        });
        (idle_reader, slow_reader)
    };
    let gl = std::thread::spawn(move || {
        let mut buf = vec![0u8; 65536];
        let mut n = 0u64;
        let mut quiet = 0;
        while quiet < 10 {
            if gl_rx.recv(&mut buf).is_ok() {
                n += 1;
                quiet = 0;
            } else {
                quiet += 1;
            }
        }
        n
    });
    std::thread::sleep(Duration::from_millis(500));
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let total = (seconds * rate) as usize;
    let start_t = Instant::now();
    for i in 0..total {
        let due = start_t + Duration::from_secs_f64(i as f64 / rate);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        tx.send_to(&dgs[i % dgs.len()], live.input).unwrap();
    }
    std::thread::sleep(Duration::from_millis(500));
    live.stop.store(true, Ordering::Relaxed);
    let p = live.thread.join().unwrap();
    let tracked = p.stats().frames;
    let kernel = p.input.kernel_drops.unwrap_or(0);
    let (p50, p99) = (p.latency().quantile_us(0.5).unwrap_or(0.0), p.latency().quantile_us(0.99).unwrap_or(0.0));
    let summary = p.finish().unwrap();
    done.store(true, Ordering::Relaxed);
    let _ = (readers.0.join(), readers.1.join(), gl.join());
    let stats = summary.sinks.viewers.first().map(|v| v.1).unwrap_or_default();
    (total as u64, tracked, kernel, p50, p99, stats)
}

/// The viewer under load: the same 300 Hz stream with no browser, then with 100 idle and 10 slow
/// ones. Requirement: no input datagram dropped, latency p99 within 2× of no viewers.
fn viewer_soak(seconds: f64) {
    let (sent0, tracked0, kernel0, p50_0, p99_0, _) = viewer_run(seconds, 0, 0);
    let (sent1, tracked1, kernel1, p50_1, p99_1, v) = viewer_run(seconds, 100, 10);
    println!("viewer soak: {seconds:.0} s at 300 Hz, 2 hands, a gl receiver; without browsers, then 100 idle + 10 slow:");
    println!("  no browsers:   sent {sent0}, tracked {tracked0}, kernel drops {kernel0}, latency p50 ≤ {p50_0:.0} µs, p99 ≤ {p99_0:.0} µs");
    println!("  110 browsers:  sent {sent1}, tracked {tracked1}, kernel drops {kernel1}, latency p50 ≤ {p50_1:.0} µs, p99 ≤ {p99_1:.0} µs");
    println!(
        "  viewer: {} connections, {} messages sent, {} coalesced to the display rate, {} dropped for slow browsers, {} stalled browsers disconnected",
        v.connections, v.sent, v.coalesced, v.dropped, v.stalled
    );
    let ratio = p99_1 / p99_0.max(1.0);
    let ok = tracked1 == sent1 && kernel1 == 0 && ratio <= 2.0;
    println!("  p99 ratio (110 browsers / none): {ratio:.2} (requirement ≤ 2.00); datagrams dropped: {}; {}", sent1 - tracked1, if ok { "MET" } else { "NOT MET" });
}

fn main() {
    if let Some(s) = std::env::var("FINGERTRACK_VIEWER_SOAK_S").ok().and_then(|s| s.parse::<f64>().ok()).filter(|s| *s > 0.0) {
        viewer_soak(s);
        return;
    }
    latency_report();
    if let Some(s) = std::env::var("FINGERTRACK_SOAK_S").ok().and_then(|s| s.parse::<f64>().ok()).filter(|s| *s > 0.0) {
        soak(s);
    }
    divan::main();
}

/// Client's view of one datagram through the live path on loopback: send → gl received.
#[divan::bench(sample_count = 200, sample_size = 20)]
fn udp_round_trip_one_hand(bencher: divan::Bencher) {
    let (device, profile, frames) = session(1, 60.0, 5.0);
    let dgs = datagrams(&frames);
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let live = start(&device, &profile, &[SinkSpec::Udp(client.local_addr().unwrap())]);
    let mut buf = vec![0u8; 65536];
    let mut i = 0;
    bencher.bench_local(|| {
        client.send_to(&dgs[i % dgs.len()], live.input).unwrap();
        i += 1;
        client.recv(&mut buf).unwrap()
    });
    live.stop.store(true, Ordering::Relaxed);
    live.thread.join().unwrap();
}
