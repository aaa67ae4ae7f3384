//! The QTM RT client: connects, negotiates the version, reads the names from the XML
//! parameters, streams `6D 3D 3DNoLabels` and turns each data packet into a DTrack frame.
//!
//! Never panics: a packet that does not parse is counted and skipped; a stream that can no
//! longer be followed (a bad size field, an unknown packet type), a server that closes or goes
//! silent for [`SILENCE`] is dropped and reopened with back-off ([`MIN_BACKOFF`] doubling up to
//! [`MAX_BACKOFF`]).

use crate::map::StreamMapping;
use crate::qtm::{self, DataPacket, PacketType, Parameters};
use crate::reconnect::Reconnect;
use crate::stats::StreamStats;
use crate::{MocapSource, SourceLog};
use fingertrack_dtrack::Frame;
use std::io::{ErrorKind, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

pub use crate::reconnect::{MAX_BACKOFF, MIN_BACKOFF};
/// How long the connection and each answer of the handshake may take.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(2);
/// A streaming connection silent this long is reopened (QTM sends every frame, or "no more
/// data" packets when nothing is measured).
pub const SILENCE: Duration = Duration::from_secs(10);
/// The components streamed.
pub const COMPONENTS: &str = "6D 3D 3DNoLabels";

/// A QTM RT client.
pub struct QtmClient {
    log: SourceLog,
    host: String,
    port: u16,
    mapping: StreamMapping,
    stream: Option<TcpStream>,
    buf: Vec<u8>,
    read_buf: Vec<u8>,
    params: Parameters,
    packet: DataPacket,
    reconnect: Reconnect,
    last_bytes: Instant,
    told_no_data: bool,
    version: Option<&'static str>,
    refresh_parameters: bool,
}

impl QtmClient {
    /// A client of `host:port` (no connection yet: the first [`MocapSource::poll`] opens it).
    pub fn new(host: &str, port: u16, mapping: StreamMapping) -> QtmClient {
        let now = Instant::now();
        QtmClient {
            log: SourceLog { name: format!("qtm:{host}:{port}"), stats: StreamStats::default() },
            host: host.to_string(),
            port,
            mapping,
            stream: None,
            buf: Vec::with_capacity(1 << 16),
            read_buf: vec![0; 1 << 16],
            params: Parameters::default(),
            packet: DataPacket::default(),
            reconnect: Reconnect::new(),
            last_bytes: now,
            told_no_data: false,
            version: None,
            refresh_parameters: false,
        }
    }

    /// The names read from the server's parameters on the last connection.
    pub fn parameters(&self) -> &Parameters {
        &self.params
    }

    /// The protocol version the server accepted on the last connection.
    pub fn version(&self) -> Option<&'static str> {
        self.version
    }

    fn drop_connection(&mut self, reason: &str, detail: impl std::fmt::Display) {
        self.log.stats.connection_failed(reason, format!("{detail}; reconnecting in {:.2} s", self.reconnect.backoff().as_secs_f64()));
        self.stream = None;
        self.buf.clear();
        self.reconnect.failed();
    }

    /// Opens the connection and runs the handshake; an error message on failure.
    fn connect(&mut self) -> Result<(), (&'static str, String)> {
        let addrs: Vec<_> = (self.host.as_str(), self.port)
            .to_socket_addrs()
            .map_err(|e| ("cannot resolve the server", format!("{}: {e}", self.log.name)))?
            .collect();
        let addr = *addrs.first().ok_or(("cannot resolve the server", format!("{}: the name has no address", self.log.name)))?;
        let stream = TcpStream::connect_timeout(&addr, HANDSHAKE_TIMEOUT).map_err(|e| ("cannot connect", format!("{}: {e}", self.log.name)))?;
        let _ = stream.set_nodelay(true);
        self.stream = Some(stream);
        self.buf.clear();
        let (kind, body) = self.handshake_packet()?;
        if kind != PacketType::Command {
            return Err(("unexpected handshake", format!("{}: the server did not greet as QTM does ({kind:?} packet)", self.log.name)));
        }
        let greeting = qtm::text(&body);
        if greeting != qtm::GREETING {
            self.log.stats.say(format!("{}: greeting {greeting:?} (expected {:?}); going on", self.log.name, qtm::GREETING));
        }
        self.version = None;
        for v in qtm::VERSIONS {
            self.send(&format!("Version {v}"))?;
            let (kind, _) = self.handshake_packet()?;
            match kind {
                PacketType::Command => {
                    self.version = Some(v);
                    break;
                }
                PacketType::Error => continue,
                other => return Err(("unexpected handshake", format!("{}: answer to Version is a {other:?} packet", self.log.name))),
            }
        }
        let Some(version) = self.version else {
            return Err(("unknown protocol version", format!("{}: the server refused RT protocol versions {}", self.log.name, qtm::VERSIONS.join(", "))));
        };
        self.send("GetParameters 3D 6D")?;
        let (kind, body) = self.handshake_packet()?;
        if kind != PacketType::Xml {
            return Err(("unexpected handshake", format!("{}: answer to GetParameters is a {kind:?} packet: {}", self.log.name, qtm::text(&body))));
        }
        self.params = qtm::parse_parameters(&qtm::text(&body));
        self.report_mapping(version);
        self.send(&format!("StreamFrames AllFrames {COMPONENTS}"))?;
        self.reconnect.connected(&mut self.log.stats);
        self.last_bytes = Instant::now();
        self.told_no_data = false;
        Ok(())
    }

    fn report_mapping(&mut self, version: &str) {
        let p = &self.params;
        let mut m = format!(
            "{}: connected (RT protocol {version}); 6D bodies: {}; labelled markers: {}",
            self.log.name,
            if p.bodies.is_empty() { "none".into() } else { p.bodies.join(", ") },
            p.labels.len()
        );
        if let Some(up) = &p.axis_upwards {
            m += &format!("; up axis {up}");
        }
        let missing = self.mapping.missing_bodies(&p.bodies);
        if !missing.is_empty() {
            m += &format!("\n  the device file's rigid body {} is not among QTM's 6D bodies ({}): that hand has no target", quoted(&missing), quoted(&p.bodies));
        }
        let missing = self.mapping.missing_labels(&p.labels);
        if !missing.is_empty() {
            m += &format!("\n  labelled markers {} of the device file are not among QTM's labels", quoted(&missing));
        }
        if p.axis_upwards.as_deref().is_some_and(|a| a.ends_with('Y')) && self.mapping.up == crate::UpAxis::AsSent {
            m += "\n  QTM's room is y-up and kept so; add [stream] up_axis = \"y\" to the device file for z-up output";
        }
        self.log.stats.say(m);
    }

    fn send(&mut self, command: &str) -> Result<(), (&'static str, String)> {
        let mut out = Vec::with_capacity(command.len() + 9);
        qtm::write_command(&mut out, command);
        let stream = self.stream.as_mut().ok_or(("not connected", String::new()))?;
        stream.write_all(&out).map_err(|e| ("connection broke", format!("{}: sending {command:?}: {e}", self.log.name)))
    }

    /// The next command, error or XML packet of the handshake (events are skipped).
    fn handshake_packet(&mut self) -> Result<(PacketType, Vec<u8>), (&'static str, String)> {
        let deadline = Instant::now() + HANDSHAKE_TIMEOUT;
        loop {
            match qtm::header(&self.buf) {
                Err(e) => return Err((e.reason(), format!("{}: {e}", self.log.name))),
                Ok(Some((size, kind))) if self.buf.len() >= size => {
                    let body = self.buf[qtm::HEADER..size].to_vec();
                    self.buf.drain(..size);
                    self.log.stats.packets += 1;
                    match kind {
                        PacketType::Event | PacketType::NoMoreData | PacketType::Data | PacketType::Other(_) => continue,
                        _ => return Ok((kind, body)),
                    }
                }
                _ => {}
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(("handshake timed out", format!("{}: no answer within {} s", self.log.name, HANDSHAKE_TIMEOUT.as_secs())));
            }
            let stream = self.stream.as_mut().ok_or(("not connected", String::new()))?;
            let _ = stream.set_read_timeout(Some((deadline - now).max(Duration::from_millis(1))));
            match stream.read(&mut self.read_buf) {
                Ok(0) => return Err(("server closed the connection", format!("{} closed the connection during the handshake", self.log.name))),
                Ok(n) => self.buf.extend_from_slice(&self.read_buf[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {}
                Err(e) => return Err(("connection broke", format!("{}: {e}", self.log.name))),
            }
        }
    }

    /// Handles one complete packet at the start of `buf`; true when it gave a frame.
    fn handle(&mut self, size: usize, kind: PacketType, frame: &mut Frame) -> bool {
        self.log.stats.packets += 1;
        let mut delivered = false;
        match kind {
            PacketType::Data => {
                let body = &self.buf[qtm::HEADER..size];
                match qtm::parse_data(body, &mut self.packet) {
                    Ok(()) => {
                        if self.log.stats.sequence(u64::from(self.packet.frame)) {
                            self.to_frame(frame);
                            self.log.stats.frames += 1;
                            delivered = true;
                        }
                    }
                    Err(e) => self.log.stats.reject(e.reason(), format!("{}: {e}", self.log.name)),
                }
            }
            PacketType::NoMoreData => {
                if !self.told_no_data {
                    self.told_no_data = true;
                    self.log.stats.say(format!("{}: QTM has no measurement running (no more data); waiting", self.log.name));
                }
            }
            PacketType::Event => {
                let event = self.buf.get(qtm::HEADER).copied().unwrap_or(0);
                if matches!(event, 2 | 12) {
                    self.log.stats.say(format!("{}: QTM {}", self.log.name, if event == 2 { "closes the connection" } else { "is shutting down" }));
                } else {
                    // A new measurement, playback or changed settings: the names may have changed.
                    self.refresh_parameters = true;
                }
            }
            PacketType::Xml => {
                let params = qtm::parse_parameters(&qtm::text(&self.buf[qtm::HEADER..size]));
                if params != self.params {
                    self.params = params;
                    let version = self.version.unwrap_or("?");
                    self.report_mapping(version);
                }
            }
            PacketType::Error => {
                let text = qtm::text(&self.buf[qtm::HEADER..size]);
                self.log.stats.reject("error from QTM", format!("{}: {text}", self.log.name));
            }
            PacketType::Command | PacketType::Other(_) => {}
        }
        delivered
    }

    fn to_frame(&self, frame: &mut Frame) {
        let p = &self.packet;
        frame.clear();
        frame.number = u64::from(p.frame);
        frame.ts = Some(p.timestamp_us as f64 / 1e6);
        if let Some(bodies) = &p.bodies {
            for (i, b) in bodies.iter().enumerate() {
                let name = self.params.bodies.get(i).map(String::as_str);
                if let Some(target) = self.mapping.target_of(name, i as u32)
                    && b.is_tracked()
                    && frame.body(target).is_none()
                {
                    self.mapping.push_body(frame, target, b.position.map(f64::from), b.rotation.map(f64::from));
                }
            }
        }
        if let Some(labelled) = &p.labelled {
            for (i, m) in labelled.iter().enumerate() {
                let taken = self.params.labels.get(i).is_some_and(|l| self.mapping.takes_label(l));
                if taken && m.iter().all(|v| v.is_finite()) {
                    self.mapping.push_marker(frame, i as u32 + 1, m.map(f64::from));
                }
            }
        }
        if let Some(unlabelled) = &p.unlabelled {
            for (m, id) in unlabelled {
                if m.iter().all(|v| v.is_finite()) {
                    self.mapping.push_marker(frame, *id, m.map(f64::from));
                }
            }
        }
    }
}

fn quoted(names: &[String]) -> String {
    names.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", ")
}

impl MocapSource for QtmClient {
    fn poll(&mut self, frame: &mut Frame, wait: Duration) -> Option<Instant> {
        let start = Instant::now();
        if self.stream.is_none() {
            if start < self.reconnect.next_attempt() {
                std::thread::sleep((self.reconnect.next_attempt() - start).min(wait));
                return None;
            }
            if let Err((reason, detail)) = self.connect() {
                self.drop_connection(reason, detail);
                return None;
            }
        }
        loop {
            match qtm::header(&self.buf) {
                Err(e) => {
                    // The size or type field is broken: the packet boundaries are lost.
                    self.log.stats.reject(e.reason(), format!("{}: {e}", self.log.name));
                    self.drop_connection("stream out of step", format!("{}: cannot find the next packet", self.log.name));
                    return None;
                }
                Ok(Some((size, kind))) if self.buf.len() >= size => {
                    let delivered = self.handle(size, kind, frame);
                    self.buf.drain(..size);
                    if std::mem::take(&mut self.refresh_parameters)
                        && let Err((reason, detail)) = self.send("GetParameters 3D 6D")
                    {
                        self.drop_connection(reason, detail);
                        return None;
                    }
                    if delivered {
                        return Some(self.last_bytes);
                    }
                    continue;
                }
                _ => {}
            }
            let now = Instant::now();
            if now.duration_since(self.last_bytes) >= SILENCE {
                self.drop_connection("server silent", format!("{}: nothing for {} s", self.log.name, SILENCE.as_secs()));
                return None;
            }
            let left = wait.saturating_sub(now.duration_since(start));
            if left.is_zero() {
                return None;
            }
            let stream = self.stream.as_mut()?;
            let _ = stream.set_read_timeout(Some(left.max(Duration::from_millis(1))));
            match stream.read(&mut self.read_buf) {
                Ok(0) => {
                    self.drop_connection("server closed the connection", format!("{} closed the connection", self.log.name));
                    return None;
                }
                Ok(n) => {
                    self.last_bytes = Instant::now();
                    self.buf.extend_from_slice(&self.read_buf[..n]);
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => return None,
                Err(e) => {
                    self.drop_connection("connection broke", format!("{}: {e}", self.log.name));
                    return None;
                }
            }
        }
    }

    fn log(&self) -> &SourceLog {
        &self.log
    }

    fn log_mut(&mut self) -> &mut SourceLog {
        &mut self.log
    }
}
