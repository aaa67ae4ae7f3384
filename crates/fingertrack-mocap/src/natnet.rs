//! OptiTrack's NatNet protocol (Motive), as pure codecs: the message header, server info, data
//! descriptions (names → ids) and frames of data, for NatNet 2.x, 3.x (Motive 2.x) and 4.x
//! (Motive 3.x).
//!
//! Facts used (from NaturalPoint's NatNet SDK documentation and its packet-client sample):
//!
//! - UDP, little-endian. Commands go to the server's command port (1510); frames come from the
//!   data port (1511) to the multicast group (239.255.42.99 by default) or, in unicast, to the
//!   client that connected. Every message: `u16` id, `u16` payload size, payload.
//! - Ids: 0 connect, 1 server info, 2 request, 3 response, 4 request model definitions,
//!   5 model definitions, 6 request frame, 7 frame of data, 8 message string, 9 disconnect,
//!   10 keep-alive, 100 unrecognised request.
//! - Server info: the application name (256 bytes, NUL-padded), its version (4 bytes), the NatNet
//!   version (4 bytes); newer servers add a clock frequency (`u64`), the data port (`u16`), a
//!   multicast flag (`u8`) and the group address (4 bytes).
//! - Model definitions: `i32` count, then per dataset `i32` type (0 marker set, 1 rigid body,
//!   2 skeleton, 3 force plate, 4 device, 5 camera, 6 asset), from 4.1 a `u32` byte size, and
//!   its description. A marker set: name, `i32` count, marker names. A rigid body: name (2.0+),
//!   `i32` id, `i32` parent id, offset (3 `f32`), from 4.2 a quaternion, from 3.0 `i32` marker
//!   count, their positions, their `i32` labels and, from 4.0, their names. A skeleton: name,
//!   id, count, rigid bodies.
//! - A frame of data: `i32` frame number; marker sets (count; name, count, positions); the
//!   unlabelled "other" markers (count, positions); rigid bodies (count; `i32` id, position
//!   3 `f32`, quaternion `x y z w`, before 3.0 its markers (count, positions, from 2.0 ids and
//!   sizes), from 2.0 the mean marker error `f32`, from 2.6 `i16` flags (bit 0: tracked));
//!   skeletons (2.1+: id, rigid bodies); assets (4.1+); labelled markers (2.3+: `i32` id = model
//!   id << 16 | marker id, position, `f32` size, from 2.6 `i16` flags, from 3.0 `f32` residual);
//!   force plates (2.9+) and devices (2.11+: id, channel count, per channel a frame count and
//!   `f32`s); before 3.0 the software latency `f32`; timecode and sub-timecode (`u32`); the time
//!   stamp in seconds (`f64` from 2.7, `f32` before); then high-resolution stamps, flags and an
//!   end tag, which are not needed here. From 4.1 every list count is followed by its byte size.
//!   Positions are in metres.

use std::fmt;
use std::net::Ipv4Addr;

/// The server's command port.
pub const COMMAND_PORT: u16 = 1510;
/// The server's data port.
pub const DATA_PORT: u16 = 1511;
/// Motive's default multicast group.
pub const MULTICAST_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);

/// Message ids.
pub mod id {
    /// Connect (client → server).
    pub const CONNECT: u16 = 0;
    /// Server info (answer to connect).
    pub const SERVER_INFO: u16 = 1;
    /// A command string.
    pub const REQUEST: u16 = 2;
    /// The answer to a command.
    pub const RESPONSE: u16 = 3;
    /// Request the model definitions.
    pub const REQUEST_MODEL_DEF: u16 = 4;
    /// Model definitions.
    pub const MODEL_DEF: u16 = 5;
    /// Request one frame.
    pub const REQUEST_FRAME: u16 = 6;
    /// A frame of data.
    pub const FRAME_OF_DATA: u16 = 7;
    /// A message string.
    pub const MESSAGE_STRING: u16 = 8;
    /// Disconnect.
    pub const DISCONNECT: u16 = 9;
    /// Keep-alive (unicast clients).
    pub const KEEP_ALIVE: u16 = 10;
    /// The server did not understand a request.
    pub const UNRECOGNIZED_REQUEST: u16 = 100;
}

/// A NatNet protocol version (major, minor).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Version(pub u8, pub u8);

impl Version {
    /// True for the versions read here: 2.x, 3.x and 4.x.
    pub fn is_supported(self) -> bool {
        (2..=4).contains(&self.0)
    }
}

impl fmt::Display for Version {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.0, self.1)
    }
}

/// Why a message was not accepted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NatNetError {
    /// Fewer than 4 bytes, or a payload size field that does not match the datagram.
    BadSize {
        /// The size field.
        declared: usize,
        /// The payload bytes present.
        actual: usize,
    },
    /// The payload ends before what its counts announce.
    Truncated(&'static str),
    /// A count that cannot be right (negative, or more elements than bytes).
    BadCount(&'static str),
    /// A NatNet version that is not read here.
    UnknownVersion(Version),
    /// A data description of a type the protocol does not define (before 4.1 it cannot be
    /// skipped).
    UnknownDescription(i32),
}

impl fmt::Display for NatNetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NatNetError::BadSize { declared, actual } => write!(f, "payload size field {declared}, but {actual} bytes came"),
            NatNetError::Truncated(what) => write!(f, "truncated in the {what}"),
            NatNetError::BadCount(what) => write!(f, "impossible {what} count"),
            NatNetError::UnknownVersion(v) => write!(f, "NatNet {v} is not supported (2.x, 3.x and 4.x are)"),
            NatNetError::UnknownDescription(t) => write!(f, "unknown data description type {t}"),
        }
    }
}

impl std::error::Error for NatNetError {}

impl NatNetError {
    /// A short reason, for the counters.
    pub fn reason(&self) -> &'static str {
        match self {
            NatNetError::BadSize { .. } => "size field does not match the datagram",
            NatNetError::Truncated(_) => "truncated",
            NatNetError::BadCount(_) => "impossible count",
            NatNetError::UnknownVersion(_) => "unknown NatNet version",
            NatNetError::UnknownDescription(_) => "unknown data description",
        }
    }
}

/// Splits a datagram into its message id and payload; the size field must match.
pub fn message(datagram: &[u8]) -> Result<(u16, &[u8]), NatNetError> {
    if datagram.len() < 4 {
        return Err(NatNetError::BadSize { declared: 0, actual: datagram.len() });
    }
    let id = u16::from_le_bytes([datagram[0], datagram[1]]);
    let size = u16::from_le_bytes([datagram[2], datagram[3]]) as usize;
    let payload = &datagram[4..];
    if size != payload.len() {
        return Err(NatNetError::BadSize { declared: size, actual: payload.len() });
    }
    Ok((id, payload))
}

/// Appends a message.
pub fn write_message(out: &mut Vec<u8>, id: u16, payload: &[u8]) {
    out.extend_from_slice(&id.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    out.extend_from_slice(payload);
}

/// What the server says about itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServerInfo {
    /// The application (e.g. `Motive`).
    pub application: String,
    /// Its version.
    pub application_version: [u8; 4],
    /// The NatNet version it streams.
    pub natnet_version: [u8; 4],
    /// Data port and multicast group, when the server tells them.
    pub data: Option<(u16, bool, Ipv4Addr)>,
}

impl ServerInfo {
    /// The NatNet version as (major, minor).
    pub fn version(&self) -> Version {
        Version(self.natnet_version[0], self.natnet_version[1])
    }
}

/// Reads a server-info payload.
pub fn parse_server_info(p: &[u8]) -> Result<ServerInfo, NatNetError> {
    if p.len() < 264 {
        return Err(NatNetError::Truncated("server info"));
    }
    let end = p[..256].iter().position(|&b| b == 0).unwrap_or(256);
    let application = String::from_utf8_lossy(&p[..end]).into_owned();
    let four = |at: usize| [p[at], p[at + 1], p[at + 2], p[at + 3]];
    let data = (p.len() >= 264 + 15).then(|| {
        let port = u16::from_le_bytes([p[272], p[273]]);
        (port, p[274] != 0, Ipv4Addr::new(p[275], p[276], p[277], p[278]))
    });
    Ok(ServerInfo { application, application_version: four(256), natnet_version: four(260), data })
}

/// A little-endian reader with bounds checks.
struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], NatNetError> {
        if self.b.len() - self.at < n {
            return Err(NatNetError::Truncated(what));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn i32(&mut self, what: &'static str) -> Result<i32, NatNetError> {
        let s = self.take(4, what)?;
        Ok(i32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, NatNetError> {
        Ok(self.i32(what)? as u32)
    }
    fn f32(&mut self, what: &'static str) -> Result<f32, NatNetError> {
        Ok(f32::from_bits(self.u32(what)?))
    }
    fn f64(&mut self, what: &'static str) -> Result<f64, NatNetError> {
        let s = self.take(8, what)?;
        Ok(f64::from_le_bytes(s.try_into().unwrap_or_default()))
    }
    fn vec3(&mut self, what: &'static str) -> Result<[f32; 3], NatNetError> {
        Ok([self.f32(what)?, self.f32(what)?, self.f32(what)?])
    }
    fn skip(&mut self, n: usize, what: &'static str) -> Result<(), NatNetError> {
        self.take(n, what).map(|_| ())
    }
    /// A count of elements of at least `min_bytes` each.
    fn count(&mut self, min_bytes: usize, what: &'static str) -> Result<usize, NatNetError> {
        let n = self.i32(what)?;
        if n < 0 || (n as usize).saturating_mul(min_bytes.max(1)) > self.b.len() - self.at {
            return Err(NatNetError::BadCount(what));
        }
        Ok(n as usize)
    }
    fn string(&mut self, what: &'static str) -> Result<&'a str, NatNetError> {
        let rest = &self.b[self.at..];
        let end = rest.iter().position(|&c| c == 0).ok_or(NatNetError::Truncated(what))?;
        self.at += end + 1;
        Ok(std::str::from_utf8(&rest[..end]).unwrap_or(""))
    }
}

/// The names of the model definitions.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Descriptions {
    /// Rigid bodies: (name, streaming id).
    pub rigid_bodies: Vec<(String, i32)>,
    /// Marker sets: (name, marker names in the order of the frame's marker-set data).
    pub marker_sets: Vec<(String, Vec<String>)>,
}

impl Descriptions {
    /// The name of the rigid body with this streaming id.
    pub fn body_name(&self, id: i32) -> Option<&str> {
        self.rigid_bodies.iter().find(|(_, i)| *i == id).map(|(n, _)| n.as_str())
    }
}

fn rigid_body_description(c: &mut Cursor, v: Version) -> Result<(String, i32), NatNetError> {
    let name = if v.0 >= 2 { c.string("rigid body name")?.to_string() } else { String::new() };
    let id = c.i32("rigid body description")?;
    c.skip(4 + 12, "rigid body description")?; // parent id, offset
    if v >= Version(4, 2) {
        c.skip(16, "rigid body description")?;
    }
    if v.0 >= 3 {
        let n = c.count(16, "rigid body marker")?;
        c.skip(n * 16, "rigid body markers")?;
        if v.0 >= 4 {
            for _ in 0..n {
                c.string("rigid body marker name")?;
            }
        }
    }
    Ok((name, id))
}

/// Reads a model-definitions payload (marker sets, rigid bodies, skeletons' bodies; other
/// descriptions are skipped).
pub fn parse_descriptions(p: &[u8], v: Version) -> Result<Descriptions, NatNetError> {
    if !v.is_supported() {
        return Err(NatNetError::UnknownVersion(v));
    }
    let mut c = Cursor { b: p, at: 0 };
    let mut d = Descriptions::default();
    let n = c.count(4, "dataset")?;
    for _ in 0..n {
        let kind = c.i32("dataset type")?;
        let size = if v >= Version(4, 1) { Some(c.u32("dataset size")? as usize) } else { None };
        let start = c.at;
        match kind {
            0 => {
                let name = c.string("marker set name")?.to_string();
                let k = c.count(1, "marker set marker")?;
                let mut names = Vec::with_capacity(k);
                for _ in 0..k {
                    names.push(c.string("marker name")?.to_string());
                }
                d.marker_sets.push((name, names));
            }
            1 => {
                let rb = rigid_body_description(&mut c, v)?;
                d.rigid_bodies.push(rb);
            }
            2 => {
                c.string("skeleton name")?;
                c.skip(4, "skeleton id")?;
                let k = c.count(20, "skeleton bone")?;
                for _ in 0..k {
                    rigid_body_description(&mut c, v)?;
                }
            }
            _ => match size {
                Some(s) => c.skip(s, "description")?,
                None => return Err(NatNetError::UnknownDescription(kind)),
            },
        }
        if let Some(s) = size {
            // Trust the size field: skip what this reader did not read.
            let used = c.at - start;
            if used > s {
                return Err(NatNetError::BadCount("dataset size"));
            }
            c.skip(s - used, "description")?;
        }
    }
    Ok(d)
}

/// A rigid body of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    /// Streaming id.
    pub id: i32,
    /// Position, metres.
    pub position: [f32; 3],
    /// Orientation quaternion `x y z w`.
    pub orientation: [f32; 4],
    /// Tracked in this frame (2.6+ flag; always true before).
    pub tracked: bool,
}

/// A labelled marker of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelledMarker {
    /// Model id << 16 | marker id (model 0: unlabelled).
    pub id: i32,
    /// Position, metres.
    pub position: [f32; 3],
    /// Flags (2.6+): bit 0 occluded, bit 4 unlabelled.
    pub flags: u16,
}

impl LabelledMarker {
    /// The model (marker set / rigid body) id; 0 for an unlabelled marker.
    pub fn model(&self) -> i32 {
        self.id >> 16
    }
    /// True when the marker was not seen in this frame.
    pub fn occluded(&self) -> bool {
        self.flags & 1 != 0
    }
}

/// One frame of data, reusable.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameData {
    /// Frame number.
    pub number: i32,
    /// Marker sets: name and positions (in description order); entries beyond
    /// `marker_set_count` are spare buffers.
    pub marker_sets: Vec<(String, Vec<[f32; 3]>)>,
    /// How many entries of `marker_sets` belong to this frame.
    pub marker_set_count: usize,
    /// The "other" (unlabelled) markers.
    pub other: Vec<[f32; 3]>,
    /// Rigid bodies.
    pub bodies: Vec<RigidBody>,
    /// Labelled markers (3.x+: unlabelled ones with model id 0 too).
    pub labelled: Vec<LabelledMarker>,
    /// Time stamp, seconds.
    pub timestamp: f64,
}

fn rigid_body(c: &mut Cursor, v: Version) -> Result<RigidBody, NatNetError> {
    let id = c.i32("rigid body")?;
    let position = c.vec3("rigid body")?;
    let orientation = [c.f32("rigid body")?, c.f32("rigid body")?, c.f32("rigid body")?, c.f32("rigid body")?];
    if v.0 < 3 {
        let n = c.count(12, "rigid body marker")?;
        c.skip(n * 12, "rigid body markers")?;
        if v.0 >= 2 {
            c.skip(n * 8, "rigid body marker ids and sizes")?;
        }
    }
    if v.0 >= 2 {
        c.skip(4, "rigid body mean error")?;
    }
    let mut tracked = true;
    if v >= Version(2, 6) {
        let s = c.take(2, "rigid body flags")?;
        tracked = s[0] & 1 != 0;
    }
    Ok(RigidBody { id, position, orientation, tracked })
}

/// Skips force plates or devices: id, channel count, per channel a frame count and floats.
fn skip_channels(c: &mut Cursor, what: &'static str) -> Result<(), NatNetError> {
    let n = c.count(8, what)?;
    for _ in 0..n {
        c.skip(4, what)?;
        let channels = c.count(4, what)?;
        for _ in 0..channels {
            let frames = c.count(4, what)?;
            c.skip(frames * 4, what)?;
        }
    }
    Ok(())
}

/// From 4.1 a list count is followed by the list's byte size.
fn list_size(c: &mut Cursor, v: Version, what: &'static str) -> Result<(), NatNetError> {
    if v >= Version(4, 1) {
        c.skip(4, what)?;
    }
    Ok(())
}

/// Reads a frame-of-data payload into `out` (reusing its memory).
pub fn parse_frame(p: &[u8], v: Version, out: &mut FrameData) -> Result<(), NatNetError> {
    if !v.is_supported() {
        return Err(NatNetError::UnknownVersion(v));
    }
    let mut c = Cursor { b: p, at: 0 };
    out.number = c.i32("frame number")?;
    out.marker_set_count = 0;
    out.other.clear();
    out.bodies.clear();
    out.labelled.clear();
    let n = c.count(5, "marker set")?;
    list_size(&mut c, v, "marker sets")?;
    for i in 0..n {
        let name = c.string("marker set name")?;
        let k = c.count(12, "marker set marker")?;
        if out.marker_sets.len() <= i {
            out.marker_sets.push((String::new(), Vec::new()));
        }
        let (set_name, positions) = &mut out.marker_sets[i];
        set_name.clear();
        set_name.push_str(name);
        positions.clear();
        for _ in 0..k {
            positions.push(c.vec3("marker set")?);
        }
        out.marker_set_count = i + 1;
    }
    let n = c.count(12, "other marker")?;
    list_size(&mut c, v, "other markers")?;
    for _ in 0..n {
        out.other.push(c.vec3("other markers")?);
    }
    let n = c.count(32, "rigid body")?;
    list_size(&mut c, v, "rigid bodies")?;
    for _ in 0..n {
        let b = rigid_body(&mut c, v)?;
        out.bodies.push(b);
    }
    if v >= Version(2, 1) {
        let n = c.count(8, "skeleton")?;
        if v >= Version(4, 1) {
            let size = c.u32("skeletons")? as usize;
            c.skip(size, "skeletons")?;
        } else {
            for _ in 0..n {
                c.skip(4, "skeleton id")?;
                let k = c.count(32, "skeleton bone")?;
                for _ in 0..k {
                    rigid_body(&mut c, v)?;
                }
            }
        }
    }
    if v >= Version(4, 1) {
        c.count(0, "asset")?;
        let size = c.u32("assets")? as usize;
        c.skip(size, "assets")?;
    }
    if v >= Version(2, 3) {
        let n = c.count(20, "labelled marker")?;
        list_size(&mut c, v, "labelled markers")?;
        for _ in 0..n {
            let id = c.i32("labelled marker")?;
            let position = c.vec3("labelled marker")?;
            c.skip(4, "labelled marker size")?;
            let mut flags = 0;
            if v >= Version(2, 6) {
                let s = c.take(2, "labelled marker flags")?;
                flags = u16::from_le_bytes([s[0], s[1]]);
            }
            if v.0 >= 3 {
                c.skip(4, "labelled marker residual")?;
            }
            out.labelled.push(LabelledMarker { id, position, flags });
        }
    }
    for (since, what) in [(Version(2, 9), "force plate"), (Version(2, 11), "device")] {
        if v >= since {
            if v >= Version(4, 1) {
                c.count(0, what)?;
                let size = c.u32(what)? as usize;
                c.skip(size, what)?;
            } else {
                skip_channels(&mut c, what)?;
            }
        }
    }
    if v.0 < 3 {
        c.skip(4, "software latency")?;
    }
    c.skip(8, "timecode")?;
    out.timestamp = if v >= Version(2, 7) { c.f64("time stamp")? } else { f64::from(c.f32("time stamp")?) };
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_size_field_must_match() {
        let mut m = Vec::new();
        write_message(&mut m, id::FRAME_OF_DATA, &[1, 2, 3]);
        assert_eq!(message(&m), Ok((7, &[1u8, 2, 3][..])));
        assert_eq!(message(&m[..5]), Err(NatNetError::BadSize { declared: 3, actual: 1 }));
        assert!(message(&[1, 0]).is_err());
    }

    #[test]
    fn server_info_with_and_without_the_data_address() {
        let mut p = vec![0u8; 264];
        p[..6].copy_from_slice(b"Motive");
        p[256..260].copy_from_slice(&[2, 3, 0, 0]);
        p[260..264].copy_from_slice(&[3, 1, 0, 0]);
        let info = parse_server_info(&p).unwrap();
        assert_eq!((info.application.as_str(), info.version(), info.data), ("Motive", Version(3, 1), None));
        p.extend_from_slice(&[0; 8]);
        p.extend_from_slice(&1511u16.to_le_bytes());
        p.extend_from_slice(&[1, 239, 255, 42, 99]);
        assert_eq!(parse_server_info(&p).unwrap().data, Some((1511, true, MULTICAST_GROUP)));
        assert!(parse_server_info(&p[..100]).is_err());
    }

    #[test]
    fn frames_of_unknown_versions_or_cut_short_are_errors_never_panics() {
        let mut out = FrameData::default();
        assert_eq!(parse_frame(&[0; 64], Version(5, 0), &mut out), Err(NatNetError::UnknownVersion(Version(5, 0))));
        // Frame 7, no marker sets, no other markers, a rigid body count of a billion.
        let mut p = Vec::new();
        for v in [7i32, 0, 0, 1_000_000_000] {
            p.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(parse_frame(&p, Version(3, 1), &mut out), Err(NatNetError::BadCount("rigid body")));
        for n in 0..p.len() {
            assert!(parse_frame(&p[..n], Version(3, 1), &mut out).is_err());
        }
        assert!(parse_descriptions(&[1, 0, 0, 0, 9, 0, 0, 0], Version(3, 0)).is_err());
    }
}
