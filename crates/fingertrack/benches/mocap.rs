//! Live latency by input: the same 5-finger hand as DTrack UDP datagrams, as QTM RT data packets
//! (TCP) and as NatNet frames (UDP, unicast), each packet sent alone and its `gl` datagram
//! awaited, in one run:
//!
//! ```text
//! cargo bench -p fingertrack --bench mocap
//! ```
//!
//! The three inputs take turns packet by packet (DTrack, QTM, NatNet, DTrack, …), so that the
//! noise of this shared machine falls on all three alike. Every input carries the same frames,
//! with rising frame numbers and time stamps.
//!
//! Per input: the added latency inside fingertrack (the packet complete in the receive buffer →
//! every sink had the result, the UDP `gl` send first) and the client's round trip (packet sent →
//! `gl` received), as percentiles, and the ratios QTM / DTrack and NatNet / DTrack. The servers
//! are the tests' emulated QTM and Motive (their packet encoders), driven one packet at a time.

#[path = "../../fingertrack-mocap/tests/support/natnet_server.rs"]
mod natnet_server;
#[path = "../../fingertrack-mocap/tests/support/qtm_server.rs"]
mod qtm_server;

use fingertrack::live::Pipeline;
use fingertrack::source::DatagramSource;
use fingertrack::latency::LatencyHistogram;
use fingertrack::run::calibrate_frames;
use fingertrack::signal::StopFlag;
use fingertrack::sink::{Delivery, FILE_QUEUE, SinkSpec, Sinks};
use fingertrack::udp::open_input;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::{Frame, write_frame};
use fingertrack_mocap::MocapSource;
use fingertrack_mocap::natnet_client::{NatNetClient, NatNetConfig};
use std::io::{Read, Write};
use std::net::{TcpListener, UdpSocket};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

const N: usize = 20_000;
const WARM_UP: usize = 1_000;

struct Session {
    device: DeviceConfig,
    profile: fingertrack_core::profile::Profile,
    frames: Vec<Frame>,
    target: u32,
}

fn session() -> Session {
    let sim = fingertrack_sim::simulate(&fingertrack_sim::Scenario { seed: 9, rate_hz: 60.0, tracking_s: 20.0, ..Default::default() }.passive());
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let target = device.hands[0].target;
    Session { device, profile, frames: sim.tracking, target }
}

fn pipeline(s: &Session, gl_to: std::net::SocketAddr) -> Pipeline {
    let tracker = Tracker::new(&s.device, &s.profile, TrackerSettings::default()).unwrap();
    let sinks = Sinks::open(&[SinkSpec::Udp(gl_to)], 1, Delivery::Live { queue_frames: FILE_QUEUE }).unwrap();
    Pipeline::new(tracker, sinks, "bench")
}

struct Figures {
    inside: LatencyHistogram,
    round_trip_us: Vec<f64>,
}

/// One input under test: sends packet `i`; its pipeline thread; where its `gl` comes back.
struct Path {
    send: Box<dyn FnMut(usize)>,
    gl: UdpSocket,
    stop: StopFlag,
    thread: std::thread::JoinHandle<Pipeline>,
    round_trip_us: Vec<f64>,
}

impl Path {
    fn once(&mut self, i: usize, buf: &mut [u8]) {
        let t = Instant::now();
        (self.send)(i);
        self.gl.recv(buf).expect("a gl datagram for every packet");
        if i >= WARM_UP {
            self.round_trip_us.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }

    fn finish(mut self) -> Figures {
        self.stop.store(true, Ordering::Relaxed);
        let p = self.thread.join().unwrap();
        self.round_trip_us.sort_by(f64::total_cmp);
        Figures { inside: p.latency().clone(), round_trip_us: self.round_trip_us }
    }
}

/// Frame `i` of the run: the session's frames over and over with rising numbers and times.
fn frame_at(s: &Session, i: usize) -> Frame {
    let mut f = s.frames[i % s.frames.len()].clone();
    f.number = i as u64 + 1;
    f.ts = Some(1000.0 + i as f64 / 60.0);
    f.ts2 = None;
    f
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

fn gl_socket() -> UdpSocket {
    let gl = UdpSocket::bind("127.0.0.1:0").unwrap();
    gl.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    gl
}

fn dtrack(s: &Session) -> Path {
    let gl = gl_socket();
    let mut p = pipeline(s, gl.local_addr().unwrap());
    let socket = open_input("127.0.0.1:0".parse().unwrap()).unwrap();
    let input = socket.local_addr().unwrap();
    let stop = StopFlag::default();
    let flag = stop.clone();
    let thread = std::thread::spawn(move || {
        DatagramSource::udp(socket, "bench").run(&mut p, &flag).unwrap();
        p
    });
    let dgs: Vec<Vec<u8>> = (0..N + WARM_UP)
        .map(|i| {
            let mut d = Vec::new();
            write_frame(&mut d, &frame_at(s, i));
            d
        })
        .collect();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let send = Box::new(move |i: usize| {
        tx.send_to(&dgs[i], input).unwrap();
    });
    Path { send, gl, stop, thread, round_trip_us: Vec::new() }
}

fn f32s<const K: usize>(v: [f64; K]) -> [f32; K] {
    v.map(|x| x as f32)
}

fn read_command(s: &mut std::net::TcpStream) -> String {
    let mut head = [0u8; 8];
    s.read_exact(&mut head).unwrap();
    let size = u32::from_le_bytes(head[0..4].try_into().unwrap()) as usize;
    let mut body = vec![0u8; size - 8];
    s.read_exact(&mut body).unwrap();
    String::from_utf8_lossy(&body).trim_end_matches('\0').to_ascii_lowercase()
}

fn text(kind: u32, t: &str) -> Vec<u8> {
    let mut b = t.as_bytes().to_vec();
    b.push(0);
    qtm_server::packet(kind, &b)
}

fn qtm(s: &Session) -> Path {
    let gl = gl_socket();
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let mut device = s.device.clone();
    device.hands[0].rigid_body = Some("hand".into());
    let mut p = pipeline(s, gl.local_addr().unwrap());
    let mut src = fingertrack::mocap::MocapInput::Qtm { host: "127.0.0.1".into(), port }.open(&device);
    let stop = StopFlag::default();
    let flag = stop.clone();
    let thread = std::thread::spawn(move || {
        fingertrack::mocap::run(&mut p, src.as_mut(), &flag, None, false).unwrap();
        p
    });
    let (mut conn, _) = listener.accept().unwrap();
    conn.set_nodelay(true).unwrap();
    conn.write_all(&text(1, "QTM RT Interface connected")).unwrap();
    let script = qtm_server::Script { bodies: vec!["hand".into()], axis_upwards: "+Z".into(), ..Default::default() };
    loop {
        let cmd = read_command(&mut conn);
        if cmd.starts_with("version") {
            conn.write_all(&text(1, "Version set to 1.25")).unwrap();
        } else if cmd.starts_with("getparameters") {
            conn.write_all(&text(2, &qtm_server::parameters_xml(&script))).unwrap();
        } else if cmd.starts_with("streamframes") {
            break;
        }
    }
    let components: Vec<String> = ["6d", "3d", "3dnolabels"].map(String::from).to_vec();
    let packets: Vec<Vec<u8>> = (0..N + WARM_UP)
        .map(|i| {
            let f = frame_at(s, i);
            let q = qtm_server::QtmFrame {
                number: f.number as u32,
                timestamp_us: (f.ts.unwrap() * 1e6).round() as i64,
                bodies: vec![f.body(s.target).map(|b| (f32s(b.position), f32s(b.rotation)))],
                labelled: vec![],
                unlabelled: f.markers.iter().map(|m| (f32s(m.position), m.id)).collect(),
            };
            qtm_server::data_packet(&q, &components)
        })
        .collect();
    let send = Box::new(move |i: usize| {
        conn.write_all(&packets[i]).unwrap();
    });
    Path { send, gl, stop, thread, round_trip_us: Vec::new() }
}

fn natnet(s: &Session) -> Path {
    let gl = gl_socket();
    let server = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = server.local_addr().unwrap().port();
    let mut device = s.device.clone();
    device.hands[0].rigid_body = Some("hand".into());
    let mut p = pipeline(s, gl.local_addr().unwrap());
    let mapping = fingertrack::mocap::mapping(&device, 1000.0);
    let mut src = NatNetClient::new(NatNetConfig { server: format!("127.0.0.1:{port}"), local_port: 0, multicast: None }, mapping);
    let stop = StopFlag::default();
    let flag = stop.clone();
    let thread = std::thread::spawn(move || {
        fingertrack::mocap::run(&mut p, &mut src as &mut dyn MocapSource, &flag, None, false).unwrap();
        p
    });
    let script = natnet_server::Script { version: (4, 1), rigid_bodies: vec![("hand".into(), 1)], ..Default::default() };
    let mut buf = vec![0u8; 65536];
    let client = loop {
        let (n, from) = server.recv_from(&mut buf).unwrap();
        match u16::from_le_bytes([buf[0], buf[1]]) {
            0 if n >= 4 => {
                server.send_to(&natnet_server::server_info(script.version), from).unwrap();
            }
            4 => {
                server.send_to(&natnet_server::model_def(&script), from).unwrap();
                break from;
            }
            _ => {}
        }
    };
    let frames: Vec<natnet_server::NnFrame> = (0..N + WARM_UP)
        .map(|i| {
            let f = frame_at(s, i);
            let bodies = f
                .body(s.target)
                .map(|b| {
                    let q = glam::DQuat::from_mat3(&glam::DMat3::from_cols_array(&b.rotation)).normalize();
                    natnet_server::NnBody { id: 1, position: b.position.map(|v| (v / 1000.0) as f32), orientation: [q.x, q.y, q.z, q.w].map(|v| v as f32), tracked: true }
                })
                .into_iter()
                .collect();
            natnet_server::NnFrame {
                number: f.number as i32,
                timestamp: f.ts.unwrap(),
                marker_sets: vec![],
                unlabelled: f.markers.iter().map(|m| (m.id as i32 & 0xffff, m.position.map(|v| (v / 1000.0) as f32))).collect(),
                labelled: vec![],
                bodies,
            }
        })
        .collect();
    let packets: Vec<Vec<u8>> = frames.iter().map(|f| natnet_server::frame(&script, f)).collect();
    let send = Box::new(move |i: usize| {
        server.send_to(&packets[i], client).unwrap();
    });
    Path { send, gl, stop, thread, round_trip_us: Vec::new() }
}

/// The QTM client alone: packet complete in the receive buffer → its frame ready (decoded,
/// mapped), 15 000 packets paced at 5 kHz by the emulated server.
fn qtm_client_alone(s: &Session) -> Vec<f64> {
    let frames: Vec<qtm_server::QtmFrame> = (0..16_000)
        .map(|i| {
            let f = frame_at(s, i);
            qtm_server::QtmFrame {
                number: f.number as u32,
                timestamp_us: (f.ts.unwrap() * 1e6).round() as i64,
                bodies: vec![f.body(s.target).map(|b| (f32s(b.position), f32s(b.rotation)))],
                labelled: vec![],
                unlabelled: f.markers.iter().map(|m| (f32s(m.position), m.id)).collect(),
            }
        })
        .collect();
    let server = qtm_server::start(qtm_server::Script { bodies: vec!["hand".into()], axis_upwards: "+Z".into(), frames, pace: Some(Duration::from_micros(200)), ..Default::default() });
    let mut device = s.device.clone();
    device.hands[0].rigid_body = Some("hand".into());
    let mut src = fingertrack::mocap::MocapInput::Qtm { host: "127.0.0.1".into(), port: server.port }.open(&device);
    let mut frame = Frame::default();
    let mut d = Vec::new();
    while d.len() < 15_000 {
        if let Some(arrival) = src.poll(&mut frame, Duration::from_millis(100)) {
            d.push(arrival.elapsed().as_secs_f64() * 1e6);
        }
    }
    d.sort_by(f64::total_cmp);
    d
}

fn main() {
    let s = session();
    let mut paths = [dtrack(&s), qtm(&s), natnet(&s)];
    let mut buf = vec![0u8; 65536];
    for i in 0..N + WARM_UP {
        for p in &mut paths {
            p.once(i, &mut buf);
        }
    }
    let [d, q, n] = paths.map(Path::finish);
    println!("live latency by input, one 5-finger hand, loopback, {N} packets each after {WARM_UP} warm-up (one run):");
    let q50 = |f: &Figures| f.inside.quantile_us(0.5).unwrap();
    let q99 = |f: &Figures| f.inside.quantile_us(0.99).unwrap();
    for (name, f) in [("DTrack UDP", &d), ("QTM RT TCP", &q), ("NatNet 4.1 UDP", &n)] {
        println!(
            "  {name:<15} arrival → gl sent: p50 ≤ {:.0} µs, p99 ≤ {:.0} µs, max {:.0} µs; round trip send → gl received: p50 {:.1} µs, p99 {:.1} µs",
            q50(f),
            q99(f),
            f.inside.max().as_secs_f64() * 1e6,
            percentile(&f.round_trip_us, 0.5),
            percentile(&f.round_trip_us, 0.99)
        );
    }
    let alone = qtm_client_alone(&s);
    println!("  QTM client alone, packet in the receive buffer → frame ready: p50 {:.1} µs, p99 {:.1} µs", percentile(&alone, 0.5), percentile(&alone, 0.99));
    for (name, f) in [("QTM / DTrack", &q), ("NatNet / DTrack", &n)] {
        println!(
            "  {name:<15} arrival → gl sent: p50 {:.2}×, p99 {:.2}×; round trip: p50 {:.2}×, p99 {:.2}×",
            q50(f) / q50(&d),
            q99(f) / q99(&d),
            percentile(&f.round_trip_us, 0.5) / percentile(&d.round_trip_us, 0.5),
            percentile(&f.round_trip_us, 0.99) / percentile(&d.round_trip_us, 0.99)
        );
    }
}
