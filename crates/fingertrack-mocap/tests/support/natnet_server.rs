//! An emulated NatNet server (Motive), for tests only: answers connect with its server info,
//! model-definition requests with its rigid bodies and marker sets, and then streams a scripted
//! list of frames (unicast, to the client that connected) in the layout of the NatNet version it
//! is set to, optionally with faults. It encodes messages itself from the protocol description
//! (no code shared with the client).
#![allow(dead_code)]

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct NnBody {
    pub id: i32,
    pub position: [f32; 3],
    /// x y z w
    pub orientation: [f32; 4],
    pub tracked: bool,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct NnFrame {
    pub number: i32,
    pub timestamp: f64,
    /// Per marker set of the script, positions in its marker-name order.
    pub marker_sets: Vec<Vec<[f32; 3]>>,
    /// Unlabelled markers: (id, position); sent in the "other" list before NatNet 3, as labelled
    /// markers of model 0 from 3.0.
    pub unlabelled: Vec<(i32, [f32; 3])>,
    /// Labelled markers: (model id << 16 | marker id, position, flags).
    pub labelled: Vec<(i32, [f32; 3], u16)>,
    pub bodies: Vec<NnBody>,
}

#[derive(Clone, Debug)]
pub enum Step {
    Frame(usize),
    Raw(Vec<u8>),
    Sleep(Duration),
    /// Stops answering and sending for this long (the server "disappears").
    Vanish(Duration),
}

#[derive(Clone, Debug, Default)]
pub struct Script {
    pub version: (u8, u8),
    pub rigid_bodies: Vec<(String, i32)>,
    pub marker_sets: Vec<(String, Vec<String>)>,
    pub frames: Vec<NnFrame>,
    /// Per connect, the steps after the model definitions; later connects play every frame.
    pub plans: Vec<Vec<Step>>,
    pub pace: Option<Duration>,
    /// Frames go to this multicast group and port instead of the client that connected.
    pub multicast: Option<SocketAddr>,
}

use fingertrack_testkit::server_thread::ServerThread;

pub struct Server {
    pub port: u16,
    pub connects: Arc<AtomicU64>,
    _thread: ServerThread,
}

pub fn message(id: u16, payload: &[u8]) -> Vec<u8> {
    let mut m = Vec::with_capacity(payload.len() + 4);
    m.extend_from_slice(&id.to_le_bytes());
    m.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    m.extend_from_slice(payload);
    m
}

fn i32s(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(s.as_bytes());
    out.push(0);
}

fn at_least(v: (u8, u8), major: u8, minor: u8) -> bool {
    v >= (major, minor)
}

/// A list: count, from 4.1 its byte size, its elements.
fn list(out: &mut Vec<u8>, v: (u8, u8), count: usize, elements: &[u8]) {
    i32s(out, count as i32);
    if at_least(v, 4, 1) {
        i32s(out, elements.len() as i32);
    }
    out.extend_from_slice(elements);
}

pub fn server_info(v: (u8, u8)) -> Vec<u8> {
    let mut p = vec![0u8; 256];
    p[..6].copy_from_slice(b"Motive");
    p.extend_from_slice(&[if v.0 >= 4 { 3 } else { 2 }, 2, 0, 0]);
    p.extend_from_slice(&[v.0, v.1, 0, 0]);
    if v.0 >= 4 {
        p.extend_from_slice(&10_000_000u64.to_le_bytes());
        p.extend_from_slice(&1511u16.to_le_bytes());
        p.push(0);
        p.extend_from_slice(&[239, 255, 42, 99]);
    }
    message(1, &p)
}

pub fn model_def(s: &Script) -> Vec<u8> {
    let v = s.version;
    let mut p = Vec::new();
    i32s(&mut p, (s.marker_sets.len() + s.rigid_bodies.len()) as i32);
    let dataset = |p: &mut Vec<u8>, kind: i32, body: Vec<u8>| {
        i32s(p, kind);
        if at_least(v, 4, 1) {
            i32s(p, body.len() as i32);
        }
        p.extend_from_slice(&body);
    };
    for (name, markers) in &s.marker_sets {
        let mut b = Vec::new();
        string(&mut b, name);
        i32s(&mut b, markers.len() as i32);
        for m in markers {
            string(&mut b, m);
        }
        dataset(&mut p, 0, b);
    }
    for (name, id) in &s.rigid_bodies {
        let mut b = Vec::new();
        string(&mut b, name);
        i32s(&mut b, *id);
        i32s(&mut b, -1); // parent
        f32s(&mut b, &[0.0, 0.0, 0.0]);
        if at_least(v, 4, 2) {
            f32s(&mut b, &[0.0, 0.0, 0.0, 1.0]);
        }
        if v.0 >= 3 {
            // Two markers of the body: positions, labels and (4.0+) names.
            i32s(&mut b, 2);
            f32s(&mut b, &[0.01, 0.0, 0.0, 0.0, 0.02, 0.0]);
            i32s(&mut b, 0);
            i32s(&mut b, 0);
            if v.0 >= 4 {
                string(&mut b, "Marker1");
                string(&mut b, "Marker2");
            }
        }
        dataset(&mut p, 1, b);
    }
    message(5, &p)
}

pub fn frame(s: &Script, f: &NnFrame) -> Vec<u8> {
    let v = s.version;
    let mut p = Vec::new();
    i32s(&mut p, f.number);
    let mut e = Vec::new();
    for (k, (name, _)) in s.marker_sets.iter().enumerate() {
        string(&mut e, name);
        let pos = &f.marker_sets[k];
        i32s(&mut e, pos.len() as i32);
        for q in pos {
            f32s(&mut e, q);
        }
    }
    list(&mut p, v, s.marker_sets.len(), &e);
    let other: Vec<[f32; 3]> = if v.0 < 3 { f.unlabelled.iter().map(|(_, q)| *q).collect() } else { vec![] };
    let mut e = Vec::new();
    for q in &other {
        f32s(&mut e, q);
    }
    list(&mut p, v, other.len(), &e);
    let mut e = Vec::new();
    for b in &f.bodies {
        i32s(&mut e, b.id);
        f32s(&mut e, &b.position);
        f32s(&mut e, &b.orientation);
        if v.0 < 3 {
            i32s(&mut e, 0); // no markers of the body in the frame
        }
        if v.0 >= 2 {
            f32s(&mut e, &[0.0002]); // mean marker error
        }
        if at_least(v, 2, 6) {
            e.extend_from_slice(&(b.tracked as i16).to_le_bytes());
        }
    }
    list(&mut p, v, f.bodies.len(), &e);
    if at_least(v, 2, 1) {
        list(&mut p, v, 0, &[]); // skeletons
    }
    if at_least(v, 4, 1) {
        list(&mut p, v, 0, &[]); // assets
    }
    if at_least(v, 2, 3) {
        let mut all: Vec<(i32, [f32; 3], u16)> = f.labelled.clone();
        if v.0 >= 3 {
            all.extend(f.unlabelled.iter().map(|(id, q)| (*id, *q, 0x10u16)));
        }
        let mut e = Vec::new();
        for (id, q, flags) in &all {
            i32s(&mut e, *id);
            f32s(&mut e, q);
            f32s(&mut e, &[0.014]); // size
            if at_least(v, 2, 6) {
                e.extend_from_slice(&flags.to_le_bytes());
            }
            if v.0 >= 3 {
                f32s(&mut e, &[0.0001]); // residual
            }
        }
        list(&mut p, v, all.len(), &e);
    }
    if at_least(v, 2, 9) {
        list(&mut p, v, 0, &[]); // force plates
    }
    if at_least(v, 2, 11) {
        list(&mut p, v, 0, &[]); // devices
    }
    if v.0 < 3 {
        f32s(&mut p, &[0.004]); // software latency
    }
    p.extend_from_slice(&0u32.to_le_bytes()); // timecode
    p.extend_from_slice(&0u32.to_le_bytes()); // sub-timecode
    if at_least(v, 2, 7) {
        p.extend_from_slice(&f.timestamp.to_le_bytes());
    } else {
        f32s(&mut p, &[f.timestamp as f32]);
    }
    if v.0 >= 3 {
        for stamp in [1u64, 2, 3] {
            p.extend_from_slice(&stamp.to_le_bytes());
        }
    }
    p.extend_from_slice(&0i16.to_le_bytes()); // frame flags
    i32s(&mut p, 0); // end of data
    message(7, &p)
}

pub fn start(script: Script) -> Server {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind the emulated NatNet server");
    let _ = socket.set_multicast_loop_v4(true);
    socket.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let port = socket.local_addr().unwrap().port();
    let connects = Arc::new(AtomicU64::new(0));
    let c = connects.clone();
    let thread = ServerThread::spawn(move |st| {
        let mut buf = vec![0u8; 65536];
        let mut client: Option<SocketAddr> = None;
        let mut vanished_until: Option<std::time::Instant> = None;
        while !st.load(Ordering::Relaxed) {
            let Ok((n, from)) = socket.recv_from(&mut buf) else { continue };
            if n < 4 || vanished_until.is_some_and(|t| std::time::Instant::now() < t) {
                continue;
            }
            let id = u16::from_le_bytes([buf[0], buf[1]]);
            if std::env::var_os("FINGERTRACK_EMULATOR_LOG").is_some() {
                eprintln!("emulated Motive: message {id} ({n} bytes) from {from}");
            }
            match id {
                0 => {
                    c.fetch_add(1, Ordering::Relaxed);
                    client = Some(from);
                    let _ = socket.send_to(&server_info(script.version), from);
                }
                4 if client == Some(from) => {
                    let _ = socket.send_to(&model_def(&script), from);
                    let session = c.load(Ordering::Relaxed) as usize - 1;
                    let all: Vec<Step> = (0..script.frames.len()).map(Step::Frame).collect();
                    let plan = script.plans.get(session).unwrap_or(&all).clone();
                    // A session streams once (a repeated request only gets the definitions).
                    client = None;
                    for step in plan {
                        match step {
                            Step::Frame(i) => {
                                let _ = socket.send_to(&frame(&script, &script.frames[i]), script.multicast.unwrap_or(from));
                                if let Some(p) = script.pace {
                                    std::thread::sleep(p);
                                }
                            }
                            Step::Raw(b) => {
                                let _ = socket.send_to(&b, from);
                            }
                            Step::Sleep(d) => std::thread::sleep(d),
                            Step::Vanish(d) => {
                                vanished_until = Some(std::time::Instant::now() + d);
                                break;
                            }
                        }
                    }
                }
                _ => {}
            }
        }
    });
    Server { port, connects, _thread: thread }
}
