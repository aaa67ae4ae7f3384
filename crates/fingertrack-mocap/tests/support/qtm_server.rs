//! An emulated QTM RT server, for tests only: greets, answers `Version`, `GetParameters`,
//! `QTMVersion`, `ByteOrder`, `StreamFrames` (the requested components of 6D, 3D, 3DNoLabels)
//! and `StreamFrames Stop`, and plays a scripted list of frames, optionally with faults. It
//! encodes packets itself from the protocol description (it shares no code with the client).
#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// One frame as the server sends it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QtmFrame {
    pub number: u32,
    pub timestamp_us: i64,
    /// Per 6D body in parameter order: position (mm) and rotation (column by column), or `None`
    /// (sent as NaN: not tracked).
    pub bodies: Vec<Option<([f32; 3], [f32; 9])>>,
    /// Per label: the position, or `None` (NaN).
    pub labelled: Vec<Option<[f32; 3]>>,
    /// Unlabelled markers with their ids.
    pub unlabelled: Vec<([f32; 3], u32)>,
}

/// What one connection does after `StreamFrames`.
#[derive(Clone, Debug)]
pub enum Step {
    /// Sends frame `i` of the script.
    Frame(usize),
    /// Sends raw bytes.
    Raw(Vec<u8>),
    /// Closes the connection.
    Close,
    /// Waits.
    Sleep(Duration),
}

/// The server's script.
#[derive(Clone, Debug, Default)]
pub struct Script {
    pub bodies: Vec<String>,
    pub labels: Vec<String>,
    pub axis_upwards: String,
    pub frames: Vec<QtmFrame>,
    /// Protocol versions accepted (`Version x` → "Version set to x"; others get an error).
    pub versions: Vec<String>,
    /// Per connection, the steps after `StreamFrames`; connections beyond the list play every
    /// frame once. Without plans, every connection plays every frame.
    pub plans: Vec<Vec<Step>>,
    /// Pause between frames (none: as fast as the socket takes them).
    pub pace: Option<Duration>,
}

use fingertrack_testkit::server_thread::ServerThread;

pub struct Server {
    pub port: u16,
    pub connections: Arc<AtomicU64>,
    _thread: ServerThread,
}

/// Starts the server on 127.0.0.1 (a free port); it serves connections one after another.
pub fn start(script: Script) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind the emulated QTM server");
    listener.set_nonblocking(true).unwrap();
    let port = listener.local_addr().unwrap().port();
    let connections = Arc::new(AtomicU64::new(0));
    let script = Arc::new(script);
    let c = connections.clone();
    let thread = ServerThread::spawn(move |s| {
        while !s.load(Ordering::Relaxed) {
            match listener.accept() {
                Ok((stream, _)) => {
                    let n = c.fetch_add(1, Ordering::Relaxed) as usize;
                    stream.set_nonblocking(false).unwrap();
                    let _ = serve(stream, &script, n, s);
                }
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    });
    Server { port, connections, _thread: thread }
}

pub fn packet(kind: u32, body: &[u8]) -> Vec<u8> {
    let mut p = Vec::with_capacity(body.len() + 8);
    p.extend_from_slice(&(body.len() as u32 + 8).to_le_bytes());
    p.extend_from_slice(&kind.to_le_bytes());
    p.extend_from_slice(body);
    p
}

fn text_packet(kind: u32, text: &str) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    b.push(0);
    packet(kind, &b)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

pub fn parameters_xml(script: &Script) -> String {
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<QTM_Parameters_Ver_1.25>\n<The_3D>\n");
    x += &format!("<AxisUpwards>{}</AxisUpwards>\n<CalibrationTime>2026-12-21 10:00:00</CalibrationTime>\n<Labels>{}</Labels>\n", script.axis_upwards, script.labels.len());
    for l in &script.labels {
        x += &format!("<Label>\n<Name>{}</Name>\n<RGBColor>16711680</RGBColor>\n</Label>\n", xml_escape(l));
    }
    x += "</The_3D>\n<The_6D>\n";
    x += &format!("<Bodies>{}</Bodies>\n", script.bodies.len());
    for b in &script.bodies {
        x += &format!(
            "<Body>\n<Name>{}</Name>\n<Enabled>true</Enabled>\n<Color R=\"255\" G=\"0\" B=\"0\"/>\n<Points>\n<Point X=\"0\" Y=\"0\" Z=\"0\" Virtual=\"0\" PhysicalId=\"0\" Name=\"a\"/>\n</Points>\n</Body>\n",
            xml_escape(b)
        );
    }
    x += "</The_6D>\n</QTM_Parameters_Ver_1.25>\n";
    x
}

fn floats(out: &mut Vec<u8>, v: &[f32]) {
    for f in v {
        out.extend_from_slice(&f.to_le_bytes());
    }
}

fn component(out: &mut Vec<u8>, kind: u32, count: usize, elements: &[u8]) {
    out.extend_from_slice(&(16 + elements.len() as u32).to_le_bytes());
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(count as u32).to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes()); // 2D drop rate
    out.extend_from_slice(&0u16.to_le_bytes()); // out-of-sync rate
    out.extend_from_slice(elements);
}

/// The data packet of one frame with the components asked for (`6d`, `3d`, `3dnolabels`).
pub fn data_packet(f: &QtmFrame, components: &[String]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(&f.timestamp_us.to_le_bytes());
    body.extend_from_slice(&f.number.to_le_bytes());
    body.extend_from_slice(&(components.len() as u32).to_le_bytes());
    for c in components {
        let mut e = Vec::new();
        match c.as_str() {
            "6d" => {
                for b in &f.bodies {
                    match b {
                        Some((p, r)) => {
                            floats(&mut e, p);
                            floats(&mut e, r);
                        }
                        None => floats(&mut e, &[f32::NAN; 12]),
                    }
                }
                component(&mut body, 5, f.bodies.len(), &e);
            }
            "3d" => {
                for m in &f.labelled {
                    floats(&mut e, &m.unwrap_or([f32::NAN; 3]));
                }
                component(&mut body, 1, f.labelled.len(), &e);
            }
            "3dnolabels" => {
                for (p, id) in &f.unlabelled {
                    floats(&mut e, p);
                    e.extend_from_slice(&id.to_le_bytes());
                }
                component(&mut body, 2, f.unlabelled.len(), &e);
            }
            _ => {}
        }
    }
    packet(3, &body)
}

/// Reads one command packet; `None` at the end of the connection.
fn read_command(s: &mut TcpStream, stop: &AtomicBool) -> Option<String> {
    let mut head = [0u8; 8];
    read_full(s, &mut head, stop)?;
    let size = u32::from_le_bytes(head[0..4].try_into().unwrap()) as usize;
    if !(8..=1 << 20).contains(&size) {
        return None;
    }
    let mut body = vec![0u8; size - 8];
    read_full(s, &mut body, stop)?;
    let end = body.iter().position(|&b| b == 0).unwrap_or(body.len());
    Some(String::from_utf8_lossy(&body[..end]).trim().to_string())
}

fn read_full(s: &mut TcpStream, buf: &mut [u8], stop: &AtomicBool) -> Option<()> {
    s.set_read_timeout(Some(Duration::from_millis(50))).ok()?;
    let mut at = 0;
    while at < buf.len() {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        match s.read(&mut buf[at..]) {
            Ok(0) => return None,
            Ok(n) => at += n,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => return None,
        }
    }
    Some(())
}

fn serve(mut s: TcpStream, script: &Script, connection: usize, stop: &AtomicBool) -> std::io::Result<()> {
    s.set_nodelay(true)?;
    s.write_all(&text_packet(1, "QTM RT Interface connected"))?;
    let versions: Vec<String> = if script.versions.is_empty() { vec!["1.25".into()] } else { script.versions.clone() };
    while let Some(cmd) = read_command(&mut s, stop) {
        if std::env::var_os("FINGERTRACK_EMULATOR_LOG").is_some() {
            eprintln!("emulated QTM: {cmd:?}");
        }
        let lower = cmd.to_ascii_lowercase();
        let words: Vec<&str> = lower.split_whitespace().collect();
        match words.first().copied() {
            Some("version") => {
                let v = words.get(1).copied().unwrap_or("");
                if versions.iter().any(|a| a == v) {
                    s.write_all(&text_packet(1, &format!("Version set to {v}")))?;
                } else {
                    s.write_all(&text_packet(0, "Version NOT supported"))?;
                }
            }
            Some("qtmversion") => s.write_all(&text_packet(1, "QTM Version is 2.99 (build 0, emulated)"))?,
            Some("byteorder") => s.write_all(&text_packet(1, "Byte order is little endian"))?,
            Some("getparameters") => s.write_all(&text_packet(2, &parameters_xml(script)))?,
            Some("streamframes") if words.get(1) == Some(&"stop") => {}
            Some("streamframes") => {
                let components: Vec<String> = words[2..].iter().map(|w| w.to_string()).collect();
                let default_plan: Vec<Step> = (0..script.frames.len()).map(Step::Frame).collect();
                let plan = script.plans.get(connection).unwrap_or(&default_plan);
                for step in plan {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(());
                    }
                    match step {
                        Step::Frame(i) => {
                            s.write_all(&data_packet(&script.frames[*i], &components))?;
                            if let Some(p) = script.pace {
                                std::thread::sleep(p);
                            }
                        }
                        Step::Raw(b) => s.write_all(b)?,
                        Step::Close => return Ok(()),
                        Step::Sleep(d) => std::thread::sleep(*d),
                    }
                }
            }
            _ => s.write_all(&text_packet(0, "Parse error"))?,
        }
    }
    Ok(())
}
