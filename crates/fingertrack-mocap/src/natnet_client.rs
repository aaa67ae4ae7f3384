//! The NatNet client: connects on the command port, reads the server info (the NatNet version)
//! and the model definitions (rigid-body and marker names), and receives frames of data on one
//! UDP socket: unicast frames come to it because it is the socket that connected, and it joins
//! the multicast group on the data port for multicast streaming.
//!
//! Never panics: a message that does not parse is counted and skipped; a server of an unknown
//! NatNet version, or one that goes silent for [`SILENCE`], is asked again with back-off
//! ([`MIN_BACKOFF`] doubling up to [`MAX_BACKOFF`]).

use crate::{MocapSource, SourceLog};
use crate::map::{StreamMapping, quaternion_to_rotation};
use crate::natnet::{self, Descriptions, FrameData, NatNetError, Version, id};
use crate::reconnect::Reconnect;
use crate::stats::StreamStats;
use fingertrack_dtrack::Frame;
use socket2::{Domain, Protocol, Socket, Type};
use std::io::ErrorKind;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

pub use crate::reconnect::{MAX_BACKOFF, MIN_BACKOFF};
/// A server silent this long counts as gone; the client connects again.
pub const SILENCE: Duration = Duration::from_secs(3);
/// How often a unicast client says it is still there, and asks again for model definitions it
/// has not received.
pub const KEEP_ALIVE: Duration = Duration::from_secs(1);

/// Where and how to receive.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NatNetConfig {
    /// The server's command address (`SERVER:1510`).
    pub server: String,
    /// The local port of the socket (the data port 1511 for multicast streaming; 0: any, for
    /// unicast only).
    pub local_port: u16,
    /// The multicast group to join (Motive's default 239.255.42.99; `None`: unicast only).
    pub multicast: Option<Ipv4Addr>,
}

impl NatNetConfig {
    /// Motive's defaults: command port 1510, multicast 239.255.42.99 on data port 1511 (unicast
    /// frames arrive on the same socket).
    pub fn motive(host: &str, command_port: u16) -> NatNetConfig {
        NatNetConfig { server: format!("{host}:{command_port}"), local_port: natnet::DATA_PORT, multicast: Some(natnet::MULTICAST_GROUP) }
    }
}

/// A NatNet client.
pub struct NatNetClient {
    log: SourceLog,
    config: NatNetConfig,
    mapping: StreamMapping,
    socket: Option<UdpSocket>,
    server: Option<SocketAddr>,
    version: Option<Version>,
    application: String,
    descriptions: Option<Descriptions>,
    data: FrameData,
    buf: Vec<u8>,
    reconnect: Reconnect,
    last_from_server: Instant,
    last_keep_alive: Instant,
    unanswered: bool,
    unknown_body: bool,
}

impl NatNetClient {
    /// A client (the socket is opened and the server asked on the first [`MocapSource::poll`]).
    pub fn new(config: NatNetConfig, mapping: StreamMapping) -> NatNetClient {
        let now = Instant::now();
        NatNetClient {
            log: SourceLog { name: format!("natnet:{}", config.server), stats: StreamStats::default() },
            config,
            mapping,
            socket: None,
            server: None,
            version: None,
            application: String::new(),
            descriptions: None,
            data: FrameData::default(),
            buf: vec![0; 1 << 16],
            reconnect: Reconnect::new(),
            last_from_server: now,
            last_keep_alive: now,
            unanswered: false,
            unknown_body: false,
        }
    }

    /// The NatNet version the server streams (after its server info came).
    pub fn version(&self) -> Option<Version> {
        self.version
    }

    /// The model definitions received.
    pub fn descriptions(&self) -> Option<&Descriptions> {
        self.descriptions.as_ref()
    }

    fn open(&mut self) -> Result<(), String> {
        let server = self
            .config
            .server
            .to_socket_addrs()
            .map_err(|e| format!("{}: {e}", self.log.name))?
            .find(SocketAddr::is_ipv4)
            .ok_or_else(|| format!("{}: no IPv4 address", self.log.name))?;
        let what = |e: std::io::Error| format!("{}: local socket on port {}: {e}", self.log.name, self.config.local_port);
        let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP)).map_err(what)?;
        s.set_reuse_address(true).map_err(what)?;
        let _ = s.set_recv_buffer_size(4 << 20);
        s.bind(&SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, self.config.local_port)).into()).map_err(what)?;
        if let Some(group) = self.config.multicast
            && let Err(e) = s.join_multicast_v4(&group, &Ipv4Addr::UNSPECIFIED)
        {
            self.log.stats.say(format!("{}: cannot join the multicast group {group} ({e}); receiving unicast frames only", self.log.name));
        }
        self.socket = Some(s.into());
        self.server = Some(server);
        Ok(())
    }

    fn send(&mut self, message_id: u16, payload: &[u8]) {
        let mut m = Vec::with_capacity(payload.len() + 4);
        natnet::write_message(&mut m, message_id, payload);
        if let (Some(s), Some(server)) = (&self.socket, self.server)
            && let Err(e) = s.send_to(&m, server)
        {
            self.log.stats.connection_failed("cannot send to the server", format!("{}: {e}", self.log.name));
        }
    }

    fn ask(&mut self) {
        if self.unanswered {
            self.log.stats.connection_failed(
                "no answer from the server",
                format!("{}: no server info after connect (is Motive streaming, with this command port?); asking again in {:.2} s", self.log.name, self.reconnect.backoff().as_secs_f64()),
            );
        }
        self.unanswered = true;
        self.send(id::CONNECT, b"Ping\0");
        self.reconnect.failed();
    }

    fn lost(&mut self, reason: &str, detail: String) {
        self.log.stats.connection_failed(reason, detail);
        self.version = None;
        self.descriptions = None;
        self.reconnect.try_now();
    }

    /// Handles one datagram; true when it gave a frame.
    fn handle(&mut self, n: usize, frame: &mut Frame) -> bool {
        self.log.stats.packets += 1;
        let datagram = &self.buf[..n];
        let (message_id, payload) = match natnet::message(datagram) {
            Ok(m) => m,
            Err(e) => {
                self.log.stats.reject(e.reason(), format!("{}: {e}", self.log.name));
                return false;
            }
        };
        self.last_from_server = Instant::now();
        match message_id {
            id::SERVER_INFO => match natnet::parse_server_info(payload) {
                Ok(info) => {
                    let v = info.version();
                    if !v.is_supported() {
                        self.unanswered = false;
                        self.log.stats.reject("unknown NatNet version", format!("{}: {}", self.log.name, NatNetError::UnknownVersion(v)));
                        return false;
                    }
                    if self.version != Some(v) {
                        let a = info.application_version;
                        self.application = info.application.clone();
                        self.log.stats.say(format!("{}: connected to {} {}.{}.{} streaming NatNet {v}", self.log.name, info.application, a[0], a[1], a[2]));
                    }
                    self.version = Some(v);
                    self.unanswered = false;
                    self.reconnect.connected(&mut self.log.stats);
                    self.descriptions = None;
                    self.send(id::REQUEST_MODEL_DEF, b"");
                }
                Err(e) => self.log.stats.reject(e.reason(), format!("{}: server info: {e}", self.log.name)),
            },
            id::MODEL_DEF => {
                let Some(v) = self.version else { return false };
                match natnet::parse_descriptions(payload, v) {
                    Ok(d) => {
                        if self.descriptions.as_ref() != Some(&d) {
                            self.report_names(&d);
                        }
                        self.descriptions = Some(d);
                    }
                    Err(e) => self.log.stats.reject(e.reason(), format!("{}: model definitions: {e}", self.log.name)),
                }
            }
            id::FRAME_OF_DATA => {
                let Some(v) = self.version else {
                    // Frames before the server info (multicast): the version is not known yet.
                    return false;
                };
                match natnet::parse_frame(payload, v, &mut self.data) {
                    Ok(()) => {
                        // A rigid body the definitions do not name: ask for them again.
                        if let Some(d) = &self.descriptions
                            && self.data.bodies.iter().any(|b| d.body_name(b.id).is_none())
                        {
                            self.unknown_body = true;
                        }
                        if self.log.stats.sequence(u64::from(self.data.number as u32)) {
                            self.to_frame(frame);
                            self.log.stats.frames += 1;
                            return true;
                        }
                    }
                    Err(e) => self.log.stats.reject(e.reason(), format!("{}: frame: {e}", self.log.name)),
                }
            }
            id::MESSAGE_STRING | id::RESPONSE | id::UNRECOGNIZED_REQUEST | id::KEEP_ALIVE => {}
            other => self.log.stats.reject("unknown message id", format!("{}: message id {other}", self.log.name)),
        }
        false
    }

    fn report_names(&mut self, d: &Descriptions) {
        let bodies: Vec<String> = d.rigid_bodies.iter().map(|(n, i)| format!("{n} (id {i})")).collect();
        let mut m = format!("{}: rigid bodies: {}", self.log.name, if bodies.is_empty() { "none".into() } else { bodies.join(", ") });
        let names: Vec<String> = d.rigid_bodies.iter().map(|(n, _)| n.clone()).collect();
        let missing = self.mapping.missing_bodies(&names);
        if !missing.is_empty() {
            m += &format!("\n  the device file's rigid body {} is not among Motive's rigid bodies: that hand has no target", missing.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", "));
        }
        let labels: Vec<String> = d.marker_sets.iter().flat_map(|(set, names)| names.iter().flat_map(move |n| [n.clone(), format!("{set}:{n}")])).collect();
        let missing = self.mapping.missing_labels(&labels);
        if !missing.is_empty() {
            m += &format!("\n  labelled markers {} of the device file are not in Motive's marker sets", missing.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", "));
        }
        self.log.stats.say(m);
    }

    fn to_frame(&self, frame: &mut Frame) {
        let d = &self.data;
        frame.clear();
        frame.number = u64::from(d.number as u32);
        frame.ts = Some((d.timestamp * 1e6).round() / 1e6);
        let names = self.descriptions.as_ref();
        for b in &d.bodies {
            let name = names.and_then(|n| n.body_name(b.id));
            let Ok(id) = u32::try_from(b.id) else { continue };
            if let Some(target) = self.mapping.target_of(name, id)
                && b.tracked
                && frame.body(target).is_none()
                && b.position.iter().all(|v| v.is_finite())
                && let Some(rotation) = quaternion_to_rotation(b.orientation.map(f64::from))
            {
                self.mapping.push_body(frame, target, b.position.map(f64::from), rotation);
            }
        }
        // Labelled markers by name, from the marker sets.
        if let Some(n) = names {
            for (set, positions) in d.marker_sets.iter().take(d.marker_set_count) {
                let Some((_, marker_names)) = n.marker_sets.iter().find(|(s, _)| s == set) else { continue };
                for (k, (label, p)) in marker_names.iter().zip(positions).enumerate() {
                    if self.mapping.takes_label_in(set, label) && p.iter().all(|v| v.is_finite()) && *p != [0.0; 3] {
                        self.mapping.push_marker(frame, 1 + k as u32, p.map(f64::from));
                    }
                }
            }
        }
        // Unlabelled markers: those of the labelled list with model id 0 (NatNet 3 and later),
        // else the "other markers" list.
        let mut any = false;
        for m in d.labelled.iter().filter(|m| m.model() == 0) {
            any = true;
            if !m.occluded() && m.position.iter().all(|v| v.is_finite()) {
                self.mapping.push_marker(frame, m.id as u32, m.position.map(f64::from));
            }
        }
        if !any {
            for (k, p) in d.other.iter().enumerate() {
                if p.iter().all(|v| v.is_finite()) {
                    self.mapping.push_marker(frame, 10_000 + k as u32, p.map(f64::from));
                }
            }
        }
    }
}

impl MocapSource for NatNetClient {
    fn poll(&mut self, frame: &mut Frame, wait: Duration) -> Option<Instant> {
        let start = Instant::now();
        if self.socket.is_none()
            && let Err(e) = self.open()
        {
            self.log.stats.connection_failed("cannot open the socket", e);
            std::thread::sleep(wait.min(self.reconnect.backoff()));
            self.reconnect.lengthen();
            return None;
        }
        loop {
            let now = Instant::now();
            if self.version.is_some() && now.duration_since(self.last_from_server) >= SILENCE {
                self.lost("server silent", format!("{}: nothing for {} s; asking again", self.log.name, SILENCE.as_secs()));
            }
            if self.version.is_none() && now >= self.reconnect.next_attempt() {
                self.ask();
            }
            if self.version.is_some() && now.duration_since(self.last_keep_alive) >= KEEP_ALIVE {
                self.last_keep_alive = now;
                self.send(id::KEEP_ALIVE, b"");
                if self.descriptions.is_none() || std::mem::take(&mut self.unknown_body) {
                    self.send(id::REQUEST_MODEL_DEF, b"");
                }
            }
            let left = wait.saturating_sub(now.duration_since(start));
            if left.is_zero() {
                return None;
            }
            let timeout = if self.version.is_none() { left.min(self.reconnect.next_attempt().saturating_duration_since(now)) } else { left.min(KEEP_ALIVE) };
            let socket = self.socket.as_ref()?;
            let _ = socket.set_read_timeout(Some(timeout.max(Duration::from_millis(1))));
            match socket.recv(&mut self.buf) {
                Ok(n) => {
                    let arrival = Instant::now();
                    if self.handle(n, frame) {
                        return Some(arrival);
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {}
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
                    self.lost("server refused", format!("{}: {e}", self.log.name));
                }
                Err(e) => {
                    self.log.stats.connection_failed("receive failed", format!("{}: {e}", self.log.name));
                    self.socket = None;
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
