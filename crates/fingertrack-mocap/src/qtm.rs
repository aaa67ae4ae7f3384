//! The Qualisys Track Manager real-time protocol (RT protocol), binary packets, as pure codecs.
//!
//! Facts used (from Qualisys's RT protocol documentation):
//!
//! - TCP; port 22223 speaks little-endian (the default here); 22222 is the legacy port.
//! - Every packet: `u32 size` (of the whole packet, header included), `u32 type`, then the body.
//!   Types: 0 error, 1 command, 2 XML, 3 data, 4 no more data, 5 C3D file, 6 event, 7 discover,
//!   8 QTM file. Command, error and XML bodies are text ending in NUL.
//! - On connect QTM sends the command `QTM RT Interface connected`. The client chooses the
//!   protocol version (`Version 1.25`; QTM answers `Version set to 1.25`, or an error packet),
//!   reads the settings as XML (`GetParameters 3D 6D`) and starts the stream
//!   (`StreamFrames AllFrames 6D 3D 3DNoLabels`; `StreamFrames Stop` ends it).
//! - A data packet body: `i64` time stamp (µs), `u32` frame number, `u32` component count, then
//!   the components, each `u32 size` (header included), `u32 type`, then its data.
//!   - 6D (type 5): `u32` body count, `u16` 2D drop rate, `u16` out-of-sync rate, per body
//!     `f32 x y z` (mm) and the rotation matrix as 9 `f32`, column by column. A body that is
//!     not tracked has NaN values. 6DRes (11) adds an `f32` residual per body.
//!   - 3D (1): `u32` marker count, `u16`, `u16`, per labelled marker (in the order of the
//!     `Label`s of the 3D parameters) `f32 x y z`, NaN when not seen. 3DRes (9) adds a residual.
//!   - 3DNoLabels (2): count, `u16`, `u16`, per marker `f32 x y z` and `u32` id. 3DNoLabelsRes
//!     (10) adds a residual.
//!   - Other components are skipped by their size.
//! - An event packet carries one byte: the event (1 connected, 2 connection closed, 3 capture
//!   started, 4 capture stopped, ..., 12 QTM shutting down, ...).

use std::fmt;

/// The little-endian RT port.
pub const DEFAULT_PORT: u16 = 22223;
/// Bytes of the packet header.
pub const HEADER: usize = 8;
/// The largest packet accepted (a bigger size field means a broken stream).
pub const MAX_PACKET: usize = 16 << 20;
/// The protocol versions asked for, best first.
pub const VERSIONS: [&str; 3] = ["1.25", "1.21", "1.18"];
/// The greeting QTM sends on connect.
pub const GREETING: &str = "QTM RT Interface connected";

/// Packet types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PacketType {
    /// An error message (text).
    Error,
    /// A command or its answer (text).
    Command,
    /// XML parameters (text).
    Xml,
    /// Measured data of one frame.
    Data,
    /// No measurement is running.
    NoMoreData,
    /// An event (one byte).
    Event,
    /// Any other known type (C3D file, discover, QTM file, none).
    Other(u32),
}

impl PacketType {
    /// The type of a header's type field; `None` for a value the protocol does not define.
    pub fn from_u32(t: u32) -> Option<PacketType> {
        Some(match t {
            0 => PacketType::Error,
            1 => PacketType::Command,
            2 => PacketType::Xml,
            3 => PacketType::Data,
            4 => PacketType::NoMoreData,
            6 => PacketType::Event,
            5 | 7..=9 => PacketType::Other(t),
            _ => return None,
        })
    }

    /// The header's value.
    pub fn to_u32(self) -> u32 {
        match self {
            PacketType::Error => 0,
            PacketType::Command => 1,
            PacketType::Xml => 2,
            PacketType::Data => 3,
            PacketType::NoMoreData => 4,
            PacketType::Event => 6,
            PacketType::Other(t) => t,
        }
    }
}

/// Why a packet was not accepted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum QtmError {
    /// The size field is below the header size or above [`MAX_PACKET`] (the stream cannot be
    /// followed past it).
    BadSize(u64),
    /// The type field is not a packet type of the protocol.
    UnknownType(u32),
    /// The data ends before what its counts and sizes announce.
    Truncated(&'static str),
    /// A component's size does not match its count.
    ComponentSize {
        /// The component type.
        component: u32,
        /// The size field.
        size: u32,
        /// The element count.
        count: u32,
    },
}

impl fmt::Display for QtmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QtmError::BadSize(s) => write!(f, "packet size {s} is not between {HEADER} and {MAX_PACKET} bytes"),
            QtmError::UnknownType(t) => write!(f, "unknown packet type {t}"),
            QtmError::Truncated(what) => write!(f, "truncated {what}"),
            QtmError::ComponentSize { component, size, count } => {
                write!(f, "component {component}: size {size} does not fit its count {count}")
            }
        }
    }
}

impl std::error::Error for QtmError {}

impl QtmError {
    /// A short reason, for the counters.
    pub fn reason(&self) -> &'static str {
        match self {
            QtmError::BadSize(_) => "bad packet size",
            QtmError::UnknownType(_) => "unknown packet type",
            QtmError::Truncated(_) => "truncated",
            QtmError::ComponentSize { .. } => "component size does not fit its count",
        }
    }
}

/// The header at the start of `buf`: `(size, type)`; `Ok(None)` while fewer than 8 bytes are
/// there.
pub fn header(buf: &[u8]) -> Result<Option<(usize, PacketType)>, QtmError> {
    if buf.len() < HEADER {
        return Ok(None);
    }
    let size = u32_at(buf, 0) as usize;
    let kind = u32_at(buf, 4);
    if !(HEADER..=MAX_PACKET).contains(&size) {
        return Err(QtmError::BadSize(size as u64));
    }
    let kind = PacketType::from_u32(kind).ok_or(QtmError::UnknownType(kind))?;
    Ok(Some((size, kind)))
}

/// Appends a packet of `kind` with `body` to `out`.
pub fn write_packet(out: &mut Vec<u8>, kind: PacketType, body: &[u8]) {
    out.extend_from_slice(&((HEADER + body.len()) as u32).to_le_bytes());
    out.extend_from_slice(&kind.to_u32().to_le_bytes());
    out.extend_from_slice(body);
}

/// Appends a command packet (text + NUL).
pub fn write_command(out: &mut Vec<u8>, command: &str) {
    out.extend_from_slice(&((HEADER + command.len() + 1) as u32).to_le_bytes());
    out.extend_from_slice(&PacketType::Command.to_u32().to_le_bytes());
    out.extend_from_slice(command.as_bytes());
    out.push(0);
}

/// The text of a command, error or XML body (up to the first NUL, lossy UTF-8).
pub fn text(body: &[u8]) -> String {
    let end = body.iter().position(|&b| b == 0).unwrap_or(body.len());
    String::from_utf8_lossy(&body[..end]).into_owned()
}

/// One rigid body of a 6D component.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body6d {
    /// Position, mm.
    pub position: [f32; 3],
    /// Rotation body → room, column by column.
    pub rotation: [f32; 9],
}

impl Body6d {
    /// QTM marks a body that is not tracked with NaN.
    pub fn is_tracked(&self) -> bool {
        self.position.iter().chain(&self.rotation).all(|v| v.is_finite())
    }
}

/// The components of one data packet that the tracker uses.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DataPacket {
    /// Time stamp, µs (QTM counts from the start of the measurement).
    pub timestamp_us: i64,
    /// Frame number.
    pub frame: u32,
    /// 6D bodies in parameter order; `None` when the packet had no 6D component.
    pub bodies: Option<Vec<Body6d>>,
    /// Labelled 3D markers in label order (NaN when not seen); `None` without a 3D component.
    pub labelled: Option<Vec<[f32; 3]>>,
    /// Unlabelled markers with their ids; `None` without a 3DNoLabels component.
    pub unlabelled: Option<Vec<([f32; 3], u32)>>,
}

impl DataPacket {
    fn clear(&mut self) {
        self.timestamp_us = 0;
        self.frame = 0;
        self.bodies = None;
        self.labelled = None;
        self.unlabelled = None;
    }
}

/// Reads a data packet's body (after the 8-byte header) into `out`, reusing its vectors' memory
/// where it can. Unknown components are skipped by their size.
pub fn parse_data(body: &[u8], out: &mut DataPacket) -> Result<(), QtmError> {
    let mut bodies = out.bodies.take().unwrap_or_default();
    let mut labelled = out.labelled.take().unwrap_or_default();
    let mut unlabelled = out.unlabelled.take().unwrap_or_default();
    out.clear();
    if body.len() < 16 {
        return Err(QtmError::Truncated("data packet header"));
    }
    out.timestamp_us = i64::from_le_bytes(body[0..8].try_into().unwrap_or_default());
    out.frame = u32_at(body, 8);
    let count = u32_at(body, 12);
    let mut at = 16;
    for _ in 0..count {
        if body.len() - at < 8 {
            return Err(QtmError::Truncated("component header"));
        }
        let size = u32_at(body, at) as usize;
        let kind = u32_at(body, at + 4);
        if size < 8 || size > body.len() - at {
            return Err(QtmError::Truncated("component"));
        }
        let data = &body[at + 8..at + size];
        match kind {
            5 | 11 => {
                let per = if kind == 5 { 48 } else { 52 };
                let n = counted(data, kind, size, per)?;
                bodies.clear();
                for i in 0..n {
                    let d = &data[8 + i * per..];
                    let f = |k: usize| f32_at(d, 4 * k);
                    bodies.push(Body6d { position: [f(0), f(1), f(2)], rotation: std::array::from_fn(|k| f(3 + k)) });
                }
                out.bodies = Some(std::mem::take(&mut bodies));
            }
            1 | 9 => {
                let per = if kind == 1 { 12 } else { 16 };
                let n = counted(data, kind, size, per)?;
                labelled.clear();
                for i in 0..n {
                    let d = &data[8 + i * per..];
                    labelled.push([f32_at(d, 0), f32_at(d, 4), f32_at(d, 8)]);
                }
                out.labelled = Some(std::mem::take(&mut labelled));
            }
            2 | 10 => {
                let per = if kind == 2 { 16 } else { 20 };
                let n = counted(data, kind, size, per)?;
                unlabelled.clear();
                for i in 0..n {
                    let d = &data[8 + i * per..];
                    unlabelled.push(([f32_at(d, 0), f32_at(d, 4), f32_at(d, 8)], u32_at(d, 12)));
                }
                out.unlabelled = Some(std::mem::take(&mut unlabelled));
            }
            _ => {}
        }
        at += size;
    }
    Ok(())
}

/// The element count of a 6D/3D component whose elements take `per` bytes after an 8-byte head
/// (`u32` count, two `u16` rates); the size must match exactly.
fn counted(data: &[u8], component: u32, size: usize, per: usize) -> Result<usize, QtmError> {
    if data.len() < 8 {
        return Err(QtmError::Truncated("component head"));
    }
    let count = u32_at(data, 0);
    if (count as u64) * (per as u64) + 8 != data.len() as u64 {
        return Err(QtmError::ComponentSize { component, size: size as u32, count });
    }
    Ok(count as usize)
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// What the XML parameters tell the client.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Parameters {
    /// 6D body names, in the order of the 6D component.
    pub bodies: Vec<String>,
    /// 3D marker labels, in the order of the 3D component.
    pub labels: Vec<String>,
    /// The 3D settings' `AxisUpwards` (`+Z`, `+Y`, ...), when given.
    pub axis_upwards: Option<String>,
}

/// Reads the names out of a `GetParameters 3D 6D` answer: the `Name` of each `Body` in
/// `The_6D` and of each `Label` in `The_3D`, and `AxisUpwards`. Tolerant: what is missing is
/// left empty.
pub fn parse_parameters(xml: &str) -> Parameters {
    let mut p = Parameters::default();
    if let Some(six) = section(xml, "The_6D") {
        p.bodies = names_of(six, "Body");
    }
    if let Some(three) = section(xml, "The_3D") {
        p.labels = names_of(three, "Label");
        p.axis_upwards = section(three, "AxisUpwards").map(|s| unescape(s.trim()));
    }
    p
}

/// The text between `<tag>` (or `<tag ...>`) and `</tag>`.
fn section<'a>(xml: &'a str, tag: &str) -> Option<&'a str> {
    let open = find_open(xml, tag)?;
    let start = open + xml[open..].find('>')? + 1;
    let end = start + xml[start..].find(&format!("</{tag}>"))?;
    Some(&xml[start..end])
}

/// The position of `<tag>` or `<tag ` (not `<tagX`).
fn find_open(xml: &str, tag: &str) -> Option<usize> {
    let pat = format!("<{tag}");
    let mut from = 0;
    while let Some(i) = xml[from..].find(&pat) {
        let at = from + i;
        match xml[at + pat.len()..].chars().next() {
            Some('>') | Some(' ') | Some('\t') | Some('\r') | Some('\n') => return Some(at),
            _ => from = at + pat.len(),
        }
    }
    None
}

/// The first `<Name>` inside each `<element>…</element>` of `xml`.
fn names_of(xml: &str, element: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut rest = xml;
    while let Some(open) = find_open(rest, element) {
        let after = &rest[open..];
        let close = after.find(&format!("</{element}>")).map(|c| c + element.len() + 3).unwrap_or(after.len());
        let inner = &after[..close];
        names.push(section(inner, "Name").map(|n| unescape(n.trim())).unwrap_or_default());
        rest = &after[close..];
    }
    names
}

/// XML's five predefined entities and numeric character references.
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let after = &rest[i..];
        let Some(end) = after.find(';') else {
            out.push_str(after);
            return out;
        };
        let entity = &after[1..end];
        let c = match entity {
            "amp" => Some('&'),
            "lt" => Some('<'),
            "gt" => Some('>'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ => entity
                .strip_prefix("#x")
                .and_then(|h| u32::from_str_radix(h, 16).ok())
                .or_else(|| entity.strip_prefix('#').and_then(|d| d.parse().ok()))
                .and_then(char::from_u32),
        };
        match c {
            Some(c) => out.push(c),
            None => out.push_str(&after[..=end]),
        }
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn component(kind: u32, count: u32, elements: &[u8]) -> Vec<u8> {
        let mut c = Vec::new();
        c.extend_from_slice(&(16 + elements.len() as u32).to_le_bytes());
        c.extend_from_slice(&kind.to_le_bytes());
        c.extend_from_slice(&count.to_le_bytes());
        c.extend_from_slice(&[0, 0, 0, 0]);
        c.extend_from_slice(elements);
        c
    }

    fn floats(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|f| f.to_le_bytes()).collect()
    }

    fn data(components: &[Vec<u8>]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&1_500_000i64.to_le_bytes());
        b.extend_from_slice(&42u32.to_le_bytes());
        b.extend_from_slice(&(components.len() as u32).to_le_bytes());
        for c in components {
            b.extend_from_slice(c);
        }
        b
    }

    #[test]
    fn reads_6d_3d_and_unlabelled_components() {
        let mut six = floats(&[1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        six.extend(floats(&[f32::NAN; 12]));
        let three = floats(&[10.0, 20.0, 30.0, f32::NAN, f32::NAN, f32::NAN]);
        let mut none = floats(&[5.0, 6.0, 7.0]);
        none.extend_from_slice(&99u32.to_le_bytes());
        let analog = {
            let mut c = Vec::new();
            c.extend_from_slice(&12u32.to_le_bytes());
            c.extend_from_slice(&3u32.to_le_bytes());
            c.extend_from_slice(&[1, 2, 3, 4]);
            c
        };
        let body = data(&[component(5, 2, &six), analog, component(1, 2, &three), component(2, 1, &none)]);
        let mut p = DataPacket::default();
        parse_data(&body, &mut p).unwrap();
        assert_eq!((p.timestamp_us, p.frame), (1_500_000, 42));
        let bodies = p.bodies.as_ref().unwrap();
        assert_eq!(bodies[0].position, [1.0, 2.0, 3.0]);
        assert!(bodies[0].is_tracked() && !bodies[1].is_tracked());
        let labelled = p.labelled.as_ref().unwrap();
        assert_eq!(labelled[0], [10.0, 20.0, 30.0]);
        assert!(labelled[1][0].is_nan());
        assert_eq!(p.unlabelled.as_ref().unwrap(), &vec![([5.0, 6.0, 7.0], 99)]);
    }

    #[test]
    fn bad_sizes_are_errors_never_panics() {
        let three = floats(&[10.0, 20.0, 30.0]);
        let mut c = component(1, 2, &three); // says 2 markers, carries 1
        let body = data(std::slice::from_ref(&c));
        let mut p = DataPacket::default();
        assert!(matches!(parse_data(&body, &mut p), Err(QtmError::ComponentSize { .. })));
        c[0] = 200; // component larger than the packet
        assert_eq!(parse_data(&data(&[c]), &mut p), Err(QtmError::Truncated("component")));
        for n in 0..body.len() {
            let _ = parse_data(&body[..n], &mut p);
        }
        assert_eq!(header(&[4, 0, 0, 0, 3, 0, 0, 0]), Err(QtmError::BadSize(4)));
        assert_eq!(header(&[8, 0, 0, 0, 77, 0, 0, 0]), Err(QtmError::UnknownType(77)));
        assert_eq!(header(&[8, 0, 0]), Ok(None));
    }

    #[test]
    fn commands_are_framed_with_their_nul() {
        let mut out = Vec::new();
        write_command(&mut out, "Version 1.25");
        assert_eq!(&out[..8], &[21, 0, 0, 0, 1, 0, 0, 0]);
        assert_eq!(text(&out[8..]), "Version 1.25");
    }

    #[test]
    fn parameters_name_bodies_and_labels() {
        let xml = "<?xml version=\"1.0\"?><QTM_Parameters_Ver_1.25><The_3D><AxisUpwards>+Z</AxisUpwards>\
            <Labels>2</Labels><Label><Name>hand_top</Name><RGBColor>255</RGBColor></Label>\
            <Label><Name>tip &amp; nail</Name></Label></The_3D>\
            <The_6D><Bodies>1</Bodies><Body><Name>right hand</Name><Points><Point X=\"1\" Name=\"p\"/></Points></Body>\
            <Body><Name>wand</Name></Body></The_6D></QTM_Parameters_Ver_1.25>";
        let p = parse_parameters(xml);
        assert_eq!(p.labels, vec!["hand_top", "tip & nail"]);
        assert_eq!(p.bodies, vec!["right hand", "wand"]);
        assert_eq!(p.axis_upwards.as_deref(), Some("+Z"));
        assert_eq!(parse_parameters("garbage <The_6D><Body>"), Parameters::default());
    }
}
