//! Writing C3D files: labelled 3-D points, 32-bit floats, Intel byte order, no analog data.
//!
//! The layout is the one [`crate::c3d`] reads (blocks of 512 bytes counted from 1):
//!
//! - **Block 1, header**: parameter section at block 2, key `0x50`, number of points, 0 analog
//!   samples, first frame 1, last frame (65535 at most; longer takes give the true count in
//!   `TRIAL:ACTUAL_END_FIELD` and `POINT:LONG_FRAMES`), maximum interpolation gap 0, point scale
//!   −1.0 (negative: float data), the data section's first block, the frame rate.
//! - **Parameter section** (processor type 84, Intel): groups `POINT` (`USED`, `SCALE`, `RATE`,
//!   `DATA_START`, `FRAMES`, `LONG_FRAMES`, `UNITS`, `LABELS`/`LABELS2`/… of at most 255 points
//!   each, `DESCRIPTIONS`/`DESCRIPTIONS2`/…), `ANALOG` (`USED` = 0, `RATE` = 0) and `TRIAL`
//!   (`ACTUAL_START_FIELD`, `ACTUAL_END_FIELD`, each two 16-bit words, low first).
//! - **Data**: per frame, per point `X Y Z w` as 32-bit floats. `w` is 0.0 for a point that holds
//!   a value (residual 0 and no camera bits: in C3D's terms "modelled" data, which the joints of a
//!   hand model are) and −1.0 for a point without one (then `X Y Z` are 0).
//!
//! The writer is pure: it appends bytes to a `Vec<u8>` (the header with [`C3dLayout::header`],
//! then each frame with [`C3dLayout::frame`]), so callers stream frames to a file.

use glam::DVec3;

const BLOCK: usize = 512;
/// Points per `LABELS` parameter (its second dimension is one byte).
const POINTS_PER_LABELS: usize = 255;

/// What a C3D file holds, known before its first frame.
#[derive(Clone, Debug, PartialEq)]
pub struct C3dLayout {
    /// One label per point (ASCII; longer than 255 bytes is cut).
    pub labels: Vec<String>,
    /// One description per point (may be empty strings).
    pub descriptions: Vec<String>,
    /// Frames per second.
    pub rate_hz: f64,
    /// Number of frames that will follow the header.
    pub frames: u64,
    /// `POINT:UNITS`, e.g. "mm".
    pub units: String,
}

/// Why a layout cannot be written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct C3dWriteError(pub String);

impl std::fmt::Display for C3dWriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for C3dWriteError {}

/// Builds one parameter section.
struct Params {
    out: Vec<u8>,
    /// Where the last record's "offset to next" word sits (set to 0 at the end).
    last_offset_at: Option<usize>,
}

impl Params {
    fn record(&mut self, name: &str, id: i8, body: &[u8], description: &str) {
        let name = name.as_bytes();
        self.out.push(name.len() as u8);
        self.out.push(id as u8);
        self.out.extend_from_slice(name);
        let offset_at = self.out.len();
        // The offset counts from the offset word itself to the next record.
        let desc = &description.as_bytes()[..description.len().min(255)];
        let next = 2 + body.len() + 1 + desc.len();
        self.out.extend_from_slice(&(next as u16).to_le_bytes());
        self.out.extend_from_slice(body);
        self.out.push(desc.len() as u8);
        self.out.extend_from_slice(desc);
        self.last_offset_at = Some(offset_at);
    }

    fn group(&mut self, name: &str, id: i8, description: &str) {
        self.record(name, -id, &[], description);
    }

    fn param(&mut self, group: i8, name: &str, kind: i8, dims: &[u8], data: &[u8], description: &str) {
        let mut body = vec![kind as u8, dims.len() as u8];
        body.extend_from_slice(dims);
        body.extend_from_slice(data);
        self.record(name, group, &body, description);
    }

    fn i16s(&mut self, group: i8, name: &str, values: &[u16], description: &str) {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let dims: &[u8] = if values.len() == 1 { &[] } else { &[values.len() as u8] };
        self.param(group, name, 2, dims, &data, description);
    }

    fn f32(&mut self, group: i8, name: &str, value: f32, description: &str) {
        self.param(group, name, 4, &[], &value.to_le_bytes(), description);
    }

    fn string(&mut self, group: i8, name: &str, value: &str, description: &str) {
        let v = &value.as_bytes()[..value.len().min(255)];
        self.param(group, name, -1, &[v.len() as u8], v, description);
    }

    /// A char array of `strings`, each padded with spaces to the longest.
    fn strings(&mut self, group: i8, name: &str, strings: &[String], description: &str) {
        let width = strings.iter().map(|s| s.len().min(255)).max().unwrap_or(0).max(1);
        let mut data = Vec::with_capacity(width * strings.len());
        for s in strings {
            let b = &s.as_bytes()[..s.len().min(255)];
            data.extend_from_slice(b);
            data.resize(data.len() + width - b.len(), b' ');
        }
        self.param(group, name, -1, &[width as u8, strings.len() as u8], &data, description);
    }

    fn finish(mut self) -> Vec<u8> {
        if let Some(at) = self.last_offset_at {
            self.out[at..at + 2].copy_from_slice(&0u16.to_le_bytes());
        }
        self.out
    }
}

fn label_chunks(v: &[String]) -> Vec<(String, &[String])> {
    v.chunks(POINTS_PER_LABELS).enumerate().map(|(i, c)| (if i == 0 { String::new() } else { (i + 1).to_string() }, c)).collect()
}

impl C3dLayout {
    fn check(&self) -> Result<(), C3dWriteError> {
        if self.labels.is_empty() {
            return Err(C3dWriteError("a C3D file needs at least one point".into()));
        }
        if self.labels.len() > usize::from(u16::MAX) {
            return Err(C3dWriteError(format!("{} points: C3D holds at most 65535", self.labels.len())));
        }
        if self.descriptions.len() != self.labels.len() {
            return Err(C3dWriteError(format!("{} descriptions for {} points", self.descriptions.len(), self.labels.len())));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz as f32 > 0.0) {
            return Err(C3dWriteError(format!("frame rate {} Hz: must be above 0", self.rate_hz)));
        }
        if self.frames > u64::from(u32::MAX) {
            return Err(C3dWriteError(format!("{} frames: C3D counts at most 4294967295", self.frames)));
        }
        if let Some(l) = self.labels.iter().chain(&self.descriptions).find(|l| !l.is_ascii()) {
            return Err(C3dWriteError(format!("label or description {l:?} is not ASCII")));
        }
        Ok(())
    }

    fn parameters(&self, data_start_block: u16) -> Vec<u8> {
        const POINT: i8 = 1;
        const ANALOG: i8 = 2;
        const TRIAL: i8 = 3;
        let n = self.labels.len();
        let frames16 = self.frames.min(u64::from(u16::MAX)) as u16;
        let mut p = Params { out: Vec::new(), last_offset_at: None };
        p.group("POINT", POINT, "3-D point data");
        p.i16s(POINT, "USED", &[n as u16], "number of points per frame");
        p.f32(POINT, "SCALE", -1.0, "negative: 32-bit float data");
        p.f32(POINT, "RATE", self.rate_hz as f32, "frames per second");
        p.i16s(POINT, "DATA_START", &[data_start_block], "first block of the point data");
        p.i16s(POINT, "FRAMES", &[frames16], "number of frames (65535 at most, see LONG_FRAMES)");
        p.f32(POINT, "LONG_FRAMES", self.frames as f32, "number of frames");
        p.string(POINT, "UNITS", &self.units, "unit of the coordinates");
        for (suffix, chunk) in label_chunks(&self.labels) {
            p.strings(POINT, &format!("LABELS{suffix}"), chunk, "point labels");
        }
        for (suffix, chunk) in label_chunks(&self.descriptions) {
            p.strings(POINT, &format!("DESCRIPTIONS{suffix}"), chunk, "point descriptions");
        }
        p.group("ANALOG", ANALOG, "analog data (none)");
        p.i16s(ANALOG, "USED", &[0], "number of analog channels");
        p.f32(ANALOG, "RATE", 0.0, "analog samples per second");
        p.group("TRIAL", TRIAL, "the take's frame range");
        let end = self.frames as u32;
        p.i16s(TRIAL, "ACTUAL_START_FIELD", &[1, 0], "first frame (low word, high word)");
        p.i16s(TRIAL, "ACTUAL_END_FIELD", &[(end & 0xffff) as u16, (end >> 16) as u16], "last frame (low word, high word)");
        p.finish()
    }

    /// The header and parameter blocks, to be followed by [`C3dLayout::frames`] calls of
    /// [`C3dLayout::frame`].
    pub fn header(&self) -> Result<Vec<u8>, C3dWriteError> {
        self.check()?;
        // The parameter section's size does not depend on DATA_START's value.
        let param_len = 4 + self.parameters(0).len();
        let param_blocks = param_len.div_ceil(BLOCK);
        if param_blocks > 255 {
            return Err(C3dWriteError(format!("the parameters take {param_blocks} blocks: C3D allows 255 (too many or too long labels)")));
        }
        let data_start = 2 + param_blocks;
        let mut out = vec![0u8; BLOCK * (1 + param_blocks)];
        let n = self.labels.len() as u16;
        let mut word = |i: usize, v: u16| out[2 * (i - 1)..2 * i].copy_from_slice(&v.to_le_bytes());
        word(2, n);
        word(3, 0);
        word(4, 1);
        word(5, self.frames.clamp(1, u64::from(u16::MAX)) as u16);
        word(6, 0);
        word(9, data_start as u16);
        word(10, 0);
        out[0] = 2;
        out[1] = 0x50;
        out[12..16].copy_from_slice(&(-1.0f32).to_le_bytes());
        out[20..24].copy_from_slice(&(self.rate_hz as f32).to_le_bytes());
        let p = BLOCK;
        out[p] = 1;
        out[p + 1] = 0x50;
        out[p + 2] = param_blocks as u8;
        out[p + 3] = 84;
        let params = self.parameters(data_start as u16);
        out[p + 4..p + 4 + params.len()].copy_from_slice(&params);
        Ok(out)
    }

    /// Appends one frame: one entry per label, `None` for a point without a value (a non-finite
    /// coordinate counts as none). Missing entries at the end count as none.
    pub fn frame(&self, out: &mut Vec<u8>, points: &[Option<DVec3>]) {
        for i in 0..self.labels.len() {
            match points.get(i).copied().flatten().filter(|p| p.is_finite()) {
                Some(p) => {
                    for v in [p.x as f32, p.y as f32, p.z as f32, 0.0] {
                        out.extend_from_slice(&v.to_le_bytes());
                    }
                }
                None => {
                    for v in [0.0f32, 0.0, 0.0, -1.0] {
                        out.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
        }
    }

    /// Zero bytes that complete the last 512-byte block of the data.
    pub fn padding(&self) -> Vec<u8> {
        let bytes = self.frames as usize * self.labels.len() * 16;
        vec![0u8; bytes.div_ceil(BLOCK) * BLOCK - bytes]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::c3d::C3dReader;
    use crate::take::{TakeFrame, TakeReader};

    fn layout(n: usize, frames: u64) -> C3dLayout {
        C3dLayout {
            labels: (0..n).map(|i| format!("p{i}")).collect(),
            descriptions: (0..n).map(|i| format!("point {i}")).collect(),
            rate_hz: 120.0,
            frames,
            units: "mm".into(),
        }
    }

    fn write(l: &C3dLayout, frames: &[Vec<Option<DVec3>>]) -> Vec<u8> {
        let mut out = l.header().unwrap();
        for f in frames {
            l.frame(&mut out, f);
        }
        out.extend(l.padding());
        out
    }

    #[test]
    fn reads_back_with_the_crates_reader() {
        let l = layout(3, 2);
        let frames = vec![
            vec![Some(DVec3::new(1.5, -2.0, 3.25)), None, Some(DVec3::new(f64::NAN, 0.0, 0.0))],
            vec![Some(DVec3::new(10.0, 20.0, 30.0)), Some(DVec3::new(-1.0, -2.0, -3.0)), Some(DVec3::new(0.0, 0.0, 7.0))],
        ];
        let bytes = write(&l, &frames);
        assert_eq!(bytes.len() % BLOCK, 0);
        let mut r = C3dReader::new(std::io::Cursor::new(bytes)).unwrap();
        assert_eq!(r.info().labels, ["p0", "p1", "p2"]);
        assert_eq!(r.info().rate_hz, 120.0);
        assert_eq!(r.info().frames, 2);
        assert!(r.info().is_float());
        let mut f = TakeFrame::default();
        assert!(r.read_frame(&mut f).unwrap());
        assert_eq!(f.positions[0], Some(DVec3::new(1.5, -2.0, 3.25)));
        assert_eq!(f.positions[1], None);
        assert_eq!(f.positions[2], None, "a non-finite point is written as not seen");
        assert!(r.read_frame(&mut f).unwrap());
        assert_eq!(f.positions[1], Some(DVec3::new(-1.0, -2.0, -3.0)));
        assert!(!r.read_frame(&mut f).unwrap());
    }

    #[test]
    fn more_than_255_points_and_65535_frames_are_counted_in_the_long_parameters() {
        let l = layout(300, 70_000);
        let header = l.header().unwrap();
        let params = l.parameters(0);
        let has = |name: &str| params.windows(name.len()).any(|w| w == name.as_bytes());
        assert!(has("LABELS2") && has("DESCRIPTIONS2") && has("LONG_FRAMES"));
        assert_eq!(u16::from_le_bytes([header[8], header[9]]), u16::MAX, "header's last frame saturates");
        assert_eq!(header.len() % BLOCK, 0);
    }

    #[test]
    fn bad_layouts_are_refused() {
        assert!(layout(0, 1).header().is_err());
        let mut l = layout(2, 1);
        l.rate_hz = 0.0;
        assert!(l.header().unwrap_err().0.contains("rate"));
        let mut l = layout(2, 1);
        l.descriptions.pop();
        assert!(l.header().is_err());
        let mut l = layout(2, 1);
        l.labels[0] = "größe".into();
        assert!(l.header().unwrap_err().0.contains("ASCII"));
    }
}
