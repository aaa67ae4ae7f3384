//! C3D files (the biomechanics standard binary format), read one frame at a time.
//!
//! What is read, in 512-byte blocks counted from 1:
//!
//! - **Header block** (block 1): byte 1 the parameter section's first block, byte 2 the key
//!   `0x50`; then 16-bit words: number of 3-D points, analog samples per 3-D frame (all channels),
//!   first and last frame, maximum interpolation gap, the point scale (32-bit float), the data
//!   section's first block, analog samples per channel per frame, the frame rate (32-bit float).
//! - **Parameter section**: a 4-byte header (its 4th byte is the processor type: 84 Intel,
//!   85 DEC, 86 MIPS) and then group and parameter records. A record is: name length (signed
//!   byte, negative when locked), group id (negative for a group, the owning group's id for a
//!   parameter), the name, a 16-bit offset to the next record counted from the offset itself
//!   (0: last record); a parameter then has its type (−1 char, 1 byte, 2 16-bit integer,
//!   4 32-bit float), its number of dimensions, the dimensions and the data.
//!   Parameters used: `POINT:USED`, `POINT:SCALE`, `POINT:RATE`, `POINT:DATA_START`,
//!   `POINT:LABELS` (and `LABELS2`, `LABELS3`, … for more than 255 points),
//!   `TRIAL:ACTUAL_START_FIELD` / `TRIAL:ACTUAL_END_FIELD` (two 16-bit words, low first) and
//!   `POINT:LONG_FRAMES` for long takes. Each falls back to the header word when absent.
//! - **Data**: per frame, per point `X Y Z r` (16-bit integers times `|scale|` when the scale is
//!   positive, 32-bit floats when it is negative), then the frame's analog samples, which are
//!   skipped. A point whose fourth word `r` is negative was not seen; so is one with a
//!   non-finite coordinate.
//!
//! Only Intel byte order (processor type 84, what current software writes) is read; DEC and
//! MIPS files are rejected with a message saying so. Frame numbers start at the first frame of
//! the file; a frame's time is `(number − 1) / rate`. Points without a label are named
//! `point<N>` (1-based). Nothing here panics on any bytes: every malformed header or
//! parameter is an [`ImportError::Format`]; a file that ends inside the frames gives one
//! [`ImportError::Row`] (frame index in `line`), after which the take ends.

use crate::take::{ImportError, RejectedRows, RowError, TakeFrame, TakeReader};
use glam::DVec3;
use std::io::{Read, Seek, SeekFrom};

const BLOCK: u64 = 512;

/// One parameter record.
#[derive(Clone, Debug, PartialEq)]
pub struct C3dParameter {
    /// Group name (upper case as in the file).
    pub group: String,
    /// Parameter name.
    pub name: String,
    /// Element type: −1 char, 1 byte, 2 16-bit integer, 4 32-bit float.
    pub kind: i8,
    /// Dimensions (empty for a scalar).
    pub dims: Vec<u8>,
    /// Raw little-endian data bytes.
    pub data: Vec<u8>,
}

impl C3dParameter {
    /// First element as an unsigned integer (16-bit values read as unsigned), if numeric.
    pub fn as_u64(&self) -> Option<u64> {
        match self.kind {
            1 => self.data.first().map(|&b| u64::from(b)),
            2 => self.u16_at(0).map(u64::from),
            4 => self.f32_at(0).filter(|v| v.is_finite() && *v >= 0.0).map(|v| v.round() as u64),
            _ => None,
        }
    }

    /// First element as a float, if numeric.
    pub fn as_f64(&self) -> Option<f64> {
        match self.kind {
            1 => self.data.first().map(|&b| f64::from(b)),
            2 => self.u16_at(0).map(|v| f64::from(v as i16)),
            4 => self.f32_at(0).map(f64::from),
            _ => None,
        }
    }

    fn u16_at(&self, i: usize) -> Option<u16> {
        let b = self.data.get(2 * i..2 * i + 2)?;
        Some(u16::from_le_bytes([b[0], b[1]]))
    }

    fn f32_at(&self, i: usize) -> Option<f32> {
        let b = self.data.get(4 * i..4 * i + 4)?;
        Some(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A 32-bit field stored as two 16-bit words, low word first (`TRIAL:ACTUAL_*_FIELD`).
    fn two_word(&self) -> Option<u64> {
        if self.kind != 2 {
            return None;
        }
        let lo = self.u16_at(0)?;
        let hi = self.u16_at(1).unwrap_or(0);
        Some(u64::from(lo) + (u64::from(hi) << 16))
    }

    /// Char data split into strings of the first dimension's length, trailing spaces and NULs
    /// removed.
    fn strings(&self) -> Vec<String> {
        if self.kind != -1 {
            return Vec::new();
        }
        let len = self.dims.first().copied().unwrap_or(0) as usize;
        if len == 0 {
            return Vec::new();
        }
        self.data
            .chunks(len)
            .map(|c| {
                String::from_utf8_lossy(c)
                    .trim_end_matches([' ', '\0'])
                    .trim_start()
                    .to_string()
            })
            .collect()
    }
}

/// What the header and parameters say about the point data.
#[derive(Clone, Debug, PartialEq)]
pub struct C3dInfo {
    /// Point labels, one per point.
    pub labels: Vec<String>,
    /// Point scale: positive for 16-bit integer data (the factor to mm), negative for floats.
    pub scale: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Number of the first frame.
    pub first_frame: u64,
    /// Number of frames.
    pub frames: u64,
    /// Analog samples per frame (all channels), skipped.
    pub analog_per_frame: u64,
    /// First block of the data section (1-based).
    pub data_start_block: u64,
    /// Every parameter of the file.
    pub parameters: Vec<C3dParameter>,
}

impl C3dInfo {
    /// `true` when point data are 32-bit floats.
    pub fn is_float(&self) -> bool {
        self.scale < 0.0
    }

    /// The parameter `GROUP:NAME` (case-insensitive).
    pub fn parameter(&self, group: &str, name: &str) -> Option<&C3dParameter> {
        self.parameters
            .iter()
            .find(|p| p.group.eq_ignore_ascii_case(group) && p.name.eq_ignore_ascii_case(name))
    }
}

/// Streaming C3D reader; see the [module docs](self) for what is read.
pub struct C3dReader<R: Read + Seek> {
    inner: R,
    info: C3dInfo,
    next: u64,
    buf: Vec<u8>,
    skip_bad_rows: bool,
    rejected: RejectedRows,
    done: bool,
}

fn fmt_err(msg: impl Into<String>) -> ImportError {
    ImportError::Format(msg.into())
}

fn le16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn lef32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Reads as many bytes as there are, up to `buf.len()`; returns the count.
fn read_up_to<R: Read>(r: &mut R, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Parses the parameter records after the 4-byte section header.
fn parse_parameters(section: &[u8]) -> Vec<C3dParameter> {
    let mut groups: Vec<(u8, String)> = Vec::new();
    let mut raw: Vec<(u8, C3dParameter)> = Vec::new();
    let mut pos = 4usize;
    while pos + 2 <= section.len() {
        let n = (section[pos] as i8).unsigned_abs() as usize;
        let id = section[pos + 1] as i8;
        if n == 0 || id == 0 {
            break;
        }
        let name_end = pos + 2 + n;
        if name_end + 2 > section.len() {
            break;
        }
        let name = String::from_utf8_lossy(&section[pos + 2..name_end]).trim().to_string();
        let next = le16(section, name_end) as i16;
        let body = name_end + 2;
        if id < 0 {
            groups.push((id.unsigned_abs(), name));
        } else if let (Some(&kind), Some(&ndim)) = (section.get(body), section.get(body + 1)) {
            let kind = kind as i8;
            let ndim = ndim as usize;
            if let Some(dims) = section.get(body + 2..body + 2 + ndim) {
                let count: usize = dims.iter().map(|&d| d as usize).product();
                let size = kind.unsigned_abs() as usize * count;
                let start = body + 2 + ndim;
                if matches!(kind, -1 | 1 | 2 | 4)
                    && let Some(data) = section.get(start..start + size)
                {
                    raw.push((
                        id as u8,
                        C3dParameter { group: String::new(), name, kind, dims: dims.to_vec(), data: data.to_vec() },
                    ));
                }
            }
        }
        if next <= 0 {
            break;
        }
        pos = name_end + next as usize;
    }
    raw.into_iter()
        .map(|(gid, mut p)| {
            p.group = groups
                .iter()
                .find(|(g, _)| *g == gid)
                .map(|(_, n)| n.clone())
                .unwrap_or_else(|| format!("GROUP{gid}"));
            p
        })
        .collect()
}

impl<R: Read + Seek> C3dReader<R> {
    /// Reads the header and the parameter section and positions the reader at the first frame.
    pub fn new(mut inner: R) -> Result<Self, ImportError> {
        let mut header = [0u8; BLOCK as usize];
        if read_up_to(&mut inner, &mut header)? < header.len() {
            return Err(fmt_err("not a C3D file: shorter than its 512-byte header"));
        }
        if header[1] != 0x50 {
            return Err(fmt_err(format!(
                "not a C3D file: its second byte is 0x{:02x}, a C3D header has 0x50",
                header[1]
            )));
        }
        let param_block = u64::from(header[0]);
        if param_block < 2 {
            return Err(fmt_err(format!("C3D header: parameter section at block {param_block}, must be 2 or later")));
        }
        inner.seek(SeekFrom::Start((param_block - 1) * BLOCK))?;
        let mut head = [0u8; 4];
        if read_up_to(&mut inner, &mut head)? < 4 {
            return Err(fmt_err(format!("C3D file ends before its parameter section (block {param_block})")));
        }
        match head[3] {
            84 => {}
            85 => return Err(fmt_err("C3D processor type 85 (DEC): only Intel-format C3D files (type 84) are read; re-export the file in Intel format")),
            86 => return Err(fmt_err("C3D processor type 86 (MIPS, big-endian): only Intel-format C3D files (type 84) are read; re-export the file in Intel format")),
            t => return Err(fmt_err(format!("C3D parameter section: unknown processor type {t} (84 Intel, 85 DEC, 86 MIPS)"))),
        }
        let blocks = u64::from(head[2]).max(1);
        let mut section = vec![0u8; (blocks * BLOCK) as usize];
        section[..4].copy_from_slice(&head);
        let got = read_up_to(&mut inner, &mut section[4..])?;
        section.truncate(4 + got);
        let parameters = parse_parameters(&section);

        let mut info = C3dInfo {
            labels: Vec::new(),
            scale: 0.0,
            rate_hz: 0.0,
            first_frame: 0,
            frames: 0,
            analog_per_frame: u64::from(le16(&header, 4)),
            data_start_block: 0,
            parameters,
        };
        let header_points = u64::from(le16(&header, 2));
        let points = match info.parameter("POINT", "USED").and_then(C3dParameter::as_u64) {
            Some(p) if p != header_points => {
                return Err(fmt_err(format!(
                    "C3D file disagrees with itself: POINT:USED is {p} but the header says {header_points} points"
                )));
            }
            _ => header_points,
        };
        info.scale = info
            .parameter("POINT", "SCALE")
            .and_then(C3dParameter::as_f64)
            .unwrap_or_else(|| f64::from(lef32(&header, 12)));
        if !(info.scale.is_finite() && info.scale != 0.0) {
            return Err(fmt_err(format!("C3D point scale is {}: must be a non-zero number", info.scale)));
        }
        info.rate_hz = info
            .parameter("POINT", "RATE")
            .and_then(C3dParameter::as_f64)
            .unwrap_or_else(|| f64::from(lef32(&header, 20)));
        if !(info.rate_hz.is_finite() && info.rate_hz > 0.0) {
            return Err(fmt_err(format!("C3D frame rate is {} Hz: must be positive", info.rate_hz)));
        }
        info.data_start_block = match info.parameter("POINT", "DATA_START").and_then(C3dParameter::as_u64) {
            Some(b) if b > 0 => b,
            _ => u64::from(le16(&header, 16)),
        };
        if info.data_start_block <= param_block {
            return Err(fmt_err(format!(
                "C3D data start block {} is not after the parameter section (block {param_block})",
                info.data_start_block
            )));
        }
        let header_first = u64::from(le16(&header, 6));
        let header_last = u64::from(le16(&header, 8));
        let start = info.parameter("TRIAL", "ACTUAL_START_FIELD").and_then(C3dParameter::two_word);
        let end = info.parameter("TRIAL", "ACTUAL_END_FIELD").and_then(C3dParameter::two_word);
        info.first_frame = start.unwrap_or(header_first).max(1);
        info.frames = match (start, end) {
            (Some(s), Some(e)) if e >= s => e - s + 1,
            _ => match info.parameter("POINT", "LONG_FRAMES").and_then(C3dParameter::as_u64) {
                Some(n) => n,
                None if header_last >= header_first => header_last - header_first + 1,
                None => info.parameter("POINT", "FRAMES").and_then(C3dParameter::as_u64).unwrap_or(0),
            },
        };
        // Labels: LABELS, then LABELS2, LABELS3, ...
        let mut k = 1;
        while (info.labels.len() as u64) < points {
            let name = if k == 1 { "LABELS".to_string() } else { format!("LABELS{k}") };
            let Some(p) = info.parameter("POINT", &name) else { break };
            let more = p.strings();
            info.labels.extend(more);
            k += 1;
        }
        info.labels.truncate(points as usize);
        while (info.labels.len() as u64) < points {
            info.labels.push(format!("point{}", info.labels.len() + 1));
        }
        for (i, l) in info.labels.iter().enumerate() {
            if l.is_empty() || info.labels[..i].contains(l) {
                return Err(fmt_err(format!(
                    "C3D POINT:LABELS: point {} has {}: every point needs its own label",
                    i + 1,
                    if l.is_empty() { "an empty label".to_string() } else { format!("the label {l:?} of an earlier point") }
                )));
            }
        }
        let word = if info.is_float() { 4 } else { 2 };
        let frame_bytes = (4 * points + info.analog_per_frame) * word;
        inner.seek(SeekFrom::Start((info.data_start_block - 1) * BLOCK))?;
        Ok(C3dReader {
            inner,
            info,
            next: 0,
            buf: vec![0; frame_bytes as usize],
            skip_bad_rows: false,
            rejected: RejectedRows::default(),
            done: false,
        })
    }

    /// What the header and parameters say.
    pub fn info(&self) -> &C3dInfo {
        &self.info
    }

    /// Report a truncated file as a counted rejection instead of an error.
    pub fn set_skip_bad_rows(&mut self, skip: bool) {
        self.skip_bad_rows = skip;
    }
}

impl<R: Read + Seek> TakeReader for C3dReader<R> {
    fn labels(&self) -> &[String] {
        &self.info.labels
    }

    fn rate_hz(&self) -> Option<f64> {
        Some(self.info.rate_hz)
    }

    fn declared_frames(&self) -> Option<u64> {
        Some(self.info.frames)
    }

    fn read_frame(&mut self, frame: &mut TakeFrame) -> Result<bool, ImportError> {
        if self.done || self.next >= self.info.frames {
            return Ok(false);
        }
        let got = read_up_to(&mut self.inner, &mut self.buf)?;
        let index = self.next;
        self.next += 1;
        if got < self.buf.len() {
            self.done = true;
            let e = RowError {
                line: index + 1,
                column: None,
                column_name: None,
                message: format!(
                    "the file ends inside frame {} of the {} it declares ({got} of its {} bytes)",
                    index + 1,
                    self.info.frames,
                    self.buf.len()
                ),
                is_frame: true,
            };
            if self.skip_bad_rows {
                self.rejected.push(e);
                return Ok(false);
            }
            return Err(ImportError::Row(e));
        }
        frame.number = self.info.first_frame + index;
        frame.time = (frame.number as f64 - 1.0) / self.info.rate_hz;
        frame.positions.clear();
        let float = self.info.is_float();
        let scale = self.info.scale.abs();
        for i in 0..self.info.labels.len() {
            let (p, r) = if float {
                let at = 16 * i;
                let v = |k: usize| f64::from(lef32(&self.buf, at + 4 * k));
                (DVec3::new(v(0), v(1), v(2)), v(3))
            } else {
                let at = 8 * i;
                let v = |k: usize| f64::from(le16(&self.buf, at + 2 * k) as i16);
                (DVec3::new(v(0), v(1), v(2)) * scale, v(3))
            };
            frame.positions.push((r >= 0.0 && p.is_finite()).then_some(p));
        }
        Ok(true)
    }

    fn rows_rejected(&self) -> u64 {
        self.rejected.count
    }

    fn drain_row_errors(&mut self) -> Vec<RowError> {
        self.rejected.drain()
    }
}
