//! The live path on loopback: added latency from a DTrack datagram's arrival to its `gl` datagram
//! leaving, and a 300 Hz soak with two hands and a browser connection.
//!
//! ```text
//! cargo bench -p fingertrack-live --bench live                         # latency percentiles + divan
//! FINGERTRACK_SOAK_S=600 cargo bench -p fingertrack-live --bench live  # and a 10-minute soak
//! FINGERTRACK_VIEWER_SOAK_S=20 cargo bench -p fingertrack-live --bench live  # 100 idle + 10 slow browsers vs none, only
//! ```
//!
//! Latency is measured inside the pipeline (`Instant` when `recv` returned → every sink had the
//! result, the UDP `gl` send being the first), over 20 000 datagrams of one 5-finger hand sent
//! one at a time; the round trip a client sees (send → `gl` received) is printed beside it and
//! measured by divan.

use fingertrack_live::live::Pipeline;
use fingertrack_live::source::DatagramSource;
use fingertrack_live::signal::StopFlag;
use fingertrack_live::sink::{Delivery, FILE_QUEUE, SinkSpec, Sinks};
use fingertrack_live::udp::open_input;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::Side;
use fingertrack_dtrack::{Frame, frame_datagrams, write_frame};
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

/// `count` datagrams cycling through `frames`, numbered on from the first frame's number, so that
/// the frame counter never jumps back where the cycle starts again (a far jump is held until the
/// next frame shows whether it was an outlier: no `gl` answer for it).
fn cycled(frames: &[Frame], count: usize) -> Vec<Vec<u8>> {
    let first = frames[0].number;
    (0..count)
        .map(|k| {
            let mut f = frames[k % frames.len()].clone();
            f.number = first + k as u64;
            let mut d = Vec::new();
            write_frame(&mut d, &f);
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
        DatagramSource::udp(socket, "bench").run(&mut p, &flag).unwrap();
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
    let n = 20_000;
    let dgs = cycled(&frames, n + 1000);
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let live = start(&device, &profile, &[SinkSpec::Udp(client.local_addr().unwrap())]);
    let mut buf = vec![0u8; 65536];
    let mut round_trips = Vec::new();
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
    let dgs = frame_datagrams(&frames);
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

/// The simulated browsers' reading threads stand for browsers, which are programs of their own:
/// their work is not fingertrack's, so by default they run in the background as the viewer's own
/// threads do ([`fingertrack_live::viewer::background_priority`]), and do not take the tracking
/// thread's core in the measurement. `FINGERTRACK_CLIENT_NICE=N` (Linux) runs them at plain nice
/// N instead (0: as a browser started at normal priority on the same machine would).
fn client_priority() {
    match std::env::var("FINGERTRACK_CLIENT_NICE").ok().and_then(|s| s.parse::<i32>().ok()) {
        #[cfg(target_os = "linux")]
        // SAFETY: changes the calling thread's nice value only.
        Some(n) => unsafe {
            libc::setpriority(libc::PRIO_PROCESS, 0, n);
        },
        #[cfg(not(target_os = "linux"))]
        Some(_) => {}
        None => fingertrack_live::viewer::background_priority(),
    }
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// One pipeline of the viewer soak: 300 Hz input with two hands, a `gl` receiver and a viewer with
/// `idle` + `slow` browsers. Idle ones read everything as it comes (a page left open), slow ones
/// one message every 100 ms (a stalled tab).
struct SoakPipeline {
    live: Live,
    dgs: Vec<Vec<u8>>,
    next: usize,
    sent: u64,
    threads: Vec<JoinHandle<u64>>,
}

fn soak_pipeline(idle: usize, slow: usize, done: &std::sync::Arc<std::sync::atomic::AtomicBool>) -> SoakPipeline {
    use std::sync::Arc;
    let (device, profile, frames) = session(2, 300.0, 20.0);
    let dgs = frame_datagrams(&frames);
    let gl_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    gl_rx.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let live = start(&device, &profile, &[SinkSpec::Udp(gl_rx.local_addr().unwrap()), SinkSpec::Viewer("127.0.0.1:0".parse().unwrap())]);
    let viewer_addr = live.viewers[0];
    let connect = |n: usize| -> Vec<Ws> {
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
    let mut threads = Vec::new();
    for (mut clients, pause) in [(connect(idle), Duration::from_millis(5)), (connect(slow), Duration::from_millis(100))] {
        let done = Arc::clone(done);
        let everything = pause < Duration::from_millis(10);
        threads.push(std::thread::spawn(move || {
            client_priority();
            let mut n = 0u64;
            while !done.load(Ordering::Relaxed) {
                for ws in &mut clients {
                    while let Ok(m) = ws.read() {
                        n += u64::from(m.is_text());
                        if !everything {
                            break;
                        }
                    }
                }
                std::thread::sleep(pause);
            }
            n
        }));
    }
    let done = Arc::clone(done);
    threads.push(std::thread::spawn(move || {
        let mut buf = vec![0u8; 65536];
        let mut n = 0u64;
        while !done.load(Ordering::Relaxed) {
            n += u64::from(gl_rx.recv(&mut buf).is_ok());
        }
        n
    }));
    SoakPipeline { live, dgs, next: 0, sent: 0, threads }
}

/// The viewer's threads (Linux: those of this process named `viewer…`) and their context
/// switches so far, voluntary (a wait: a wake-up) and involuntary; None elsewhere.
fn viewer_threads() -> Option<(usize, u64, u64)> {
    let mut found = (0, 0, 0);
    for task in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
        let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        if !comm.starts_with("viewer") {
            continue;
        }
        let status = std::fs::read_to_string(task.path().join("status")).unwrap_or_default();
        let field = |name: &str| status.lines().find_map(|l| l.strip_prefix(name)).and_then(|v| v.trim().parse::<u64>().ok()).unwrap_or(0);
        found.0 += 1;
        found.1 += field("voluntary_ctxt_switches:");
        found.2 += field("nonvoluntary_ctxt_switches:");
    }
    Some(found)
}

/// What one side of the viewer soak measured.
struct SoakResult {
    sent: u64,
    tracked: u64,
    kernel_drops: u64,
    p50_us: f64,
    p99_us: f64,
    viewer: fingertrack_live::viewer::ViewerStats,
    /// The viewer's threads while the input ran, and their wake-ups and preemptions a second.
    viewer_threads: Option<(usize, f64, f64)>,
}

impl SoakPipeline {
    fn finish(self) -> SoakResult {
        self.live.stop.store(true, Ordering::Relaxed);
        let p = self.live.thread.join().unwrap();
        let tracked = p.stats().frames;
        let kernel_drops = p.input.kernel_drops.unwrap_or(0);
        let (p50_us, p99_us) = (p.latency().quantile_us(0.5).unwrap_or(0.0), p.latency().quantile_us(0.99).unwrap_or(0.0));
        let summary = p.finish().unwrap();
        let viewer = summary.sinks.viewers.first().map(|v| v.1).unwrap_or_default();
        SoakResult { sent: self.sent, tracked, kernel_drops, p50_us, p99_us, viewer, viewer_threads: None }
    }
}

/// The viewer under load: the same 300 Hz stream into a pipeline without browsers, alone, and
/// then into one with 100 idle and 10 slow browsers. The pipeline without browsers runs alone
/// so that the browsers' threads (one per connection, polling at the display rate even when
/// nothing is sent) do not load its side. Requirement: no input datagram dropped, latency p99
/// with the browsers within 2× of without.
fn viewer_soak(seconds: f64) {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    let rate = 300.0;
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let count = (seconds * rate).ceil() as usize;
    let results: Vec<SoakResult> = [(0, 0), (100, 10)]
        .into_iter()
        .map(|(idle, slow)| {
            let done = Arc::new(AtomicBool::new(false));
            let mut p = soak_pipeline(idle, slow, &done);
            std::thread::sleep(Duration::from_millis(500));
            let threads_before = viewer_threads();
            let start_t = Instant::now();
            for i in 0..count {
                let due = start_t + Duration::from_secs_f64(i as f64 / rate);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
                tx.send_to(&p.dgs[p.next % p.dgs.len()], p.live.input).unwrap();
                p.next += 1;
                p.sent += 1;
            }
            let seconds = start_t.elapsed().as_secs_f64();
            let viewer_threads = match (threads_before, viewer_threads()) {
                (Some(a), Some(b)) => Some((b.0, (b.1.saturating_sub(a.1)) as f64 / seconds, (b.2.saturating_sub(a.2)) as f64 / seconds)),
                _ => None,
            };
            std::thread::sleep(Duration::from_millis(500));
            let threads = std::mem::take(&mut p.threads);
            let mut result = p.finish();
            result.viewer_threads = viewer_threads;
            done.store(true, Ordering::Relaxed);
            for t in threads {
                let _ = t.join();
            }
            result
        })
        .collect();
    let (a, b) = (&results[0], &results[1]);
    println!("viewer soak: {seconds:.0} s at 300 Hz each, 2 hands, a gl receiver; without browsers (alone), then with 100 idle + 10 slow:");
    for (name, r) in [("no browsers: ", a), ("110 browsers:", b)] {
        println!(
            "  {name}  sent {}, tracked {}, kernel drops {}, latency p50 ≤ {:.0} µs, p99 ≤ {:.0} µs",
            r.sent, r.tracked, r.kernel_drops, r.p50_us, r.p99_us
        );
    }
    let v = b.viewer;
    println!(
        "  viewer: {} connections, {} messages sent, {} coalesced to the display rate, {} dropped for slow browsers, {} stalled browsers disconnected",
        v.connections, v.sent, v.coalesced, v.dropped, v.stalled
    );
    if let Some((n, voluntary, involuntary)) = b.viewer_threads {
        println!("  viewer threads while the input ran: {n}, waking {voluntary:.0} times a second (voluntary switches), preempted {involuntary:.0} times a second");
    }
    let ratio = b.p99_us / a.p99_us.max(1.0);
    let dropped = (a.sent - a.tracked) + (b.sent - b.tracked);
    let ok = dropped == 0 && a.kernel_drops + b.kernel_drops == 0 && ratio <= 2.0;
    println!("  p99 ratio (110 browsers / none): {ratio:.2} (requirement ≤ 2.00); datagrams dropped: {dropped}; {}", if ok { "MET" } else { "NOT MET" });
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
    let dgs = cycled(&frames, 200 * 20 * 4);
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
