//! Writer of input-side datagrams (`fr`, `ts`, `ts2`, `6dcal`, `6d`, `3d`), for simulators,
//! importers and tests.

use crate::frame::Frame;
use crate::number::{write_fixed, write_u64};

pub(crate) const CRLF: &[u8] = b"\r\n";

/// Numbers separated by single spaces, fixed-point with `decimals` digits.
pub(crate) fn write_numbers(out: &mut Vec<u8>, values: &[f64], decimals: u32) {
    for (i, &v) in values.iter().enumerate() {
        if i > 0 {
            out.push(b' ');
        }
        write_fixed(out, v, decimals);
    }
}

/// A line of one whole number: `name n` (`fr`, `6dcal`, `glcal`).
pub(crate) fn write_number_line(out: &mut Vec<u8>, name: &[u8], n: u64) {
    out.extend_from_slice(name);
    out.push(b' ');
    write_u64(out, n);
    out.extend_from_slice(CRLF);
}

/// ` [id quality`: how every item of a `6d`, `3d` or `gl` line opens (the caller goes on).
pub(crate) fn write_item_start(out: &mut Vec<u8>, id: u32, quality: f64) {
    out.extend_from_slice(b" [");
    write_u64(out, u64::from(id));
    out.push(b' ');
    write_fixed(out, quality, 3);
}

/// `][x y z][b0 … b8]`: a position (3 decimals) and a rotation (6 decimals) after an open
/// block, which they close.
pub(crate) fn write_position_rotation(out: &mut Vec<u8>, position: &[f64; 3], rotation: &[f64; 9]) {
    out.extend_from_slice(b"][");
    write_numbers(out, position, 3);
    out.extend_from_slice(b"][");
    write_numbers(out, rotation, 6);
    out.push(b']');
}

/// The `fr` line and, when known, the `ts` line (6 decimals) that open every datagram.
pub(crate) fn write_frame_header(out: &mut Vec<u8>, number: u64, ts: Option<f64>) {
    write_number_line(out, b"fr", number);
    if let Some(ts) = ts {
        out.extend_from_slice(b"ts ");
        write_fixed(out, ts, 6);
        out.extend_from_slice(CRLF);
    }
}

/// Append one full datagram for `frame`:
///
/// ```text
/// fr <number>
/// ts <ts>                                  (6 decimals, only if Some)
/// ts2 <seconds> <micros> <latency_us>      (only if Some)
/// 6dcal <n>                                (only if Some)
/// 6d <n> [id qu][x y z][b0 … b8] [id qu][x y z][b0 … b8] …   (always; "6d 0" when empty)
/// 3d <n> [id qu][x y z] [id qu][x y z] …                     (always; "3d 0" when empty)
/// ```
///
/// Positions and qualities get 3 decimals, rotations 6. CR LF after every line including the
/// last. Exactly one space between numbers, blocks of one item joined as `][`, one space between
/// items. No exponents, no leading zeros, no `-0` (see [`write_fixed`]). Non-finite values are
/// written as 0 (callers validate).
///
/// ```
/// use fingertrack_dtrack::{Frame, Marker, write_frame};
/// let mut frame = Frame { number: 3, ts: Some(0.25), ..Frame::default() };
/// frame.markers.push(Marker { id: 1, quality: 1.0, position: [1.0, -2.5, 1e-9] });
/// let mut out = Vec::new();
/// write_frame(&mut out, &frame);
/// assert_eq!(
///     out,
///     b"fr 3\r\nts 0.250000\r\n6d 0\r\n3d 1 [1 1.000][1.000 -2.500 0.000]\r\n"
/// );
/// ```
pub fn write_frame(out: &mut Vec<u8>, frame: &Frame) {
    write_frame_header(out, frame.number, frame.ts);
    if let Some(t) = frame.ts2 {
        out.extend_from_slice(b"ts2 ");
        write_u64(out, t.seconds);
        out.push(b' ');
        write_u64(out, u64::from(t.micros));
        out.push(b' ');
        write_u64(out, t.latency_us);
        out.extend_from_slice(CRLF);
    }
    if let Some(n) = frame.bodies_calibrated {
        write_number_line(out, b"6dcal", u64::from(n));
    }
    out.extend_from_slice(b"6d ");
    write_u64(out, frame.bodies.len() as u64);
    for body in &frame.bodies {
        write_item_start(out, body.id, body.quality);
        write_position_rotation(out, &body.position, &body.rotation);
    }
    out.extend_from_slice(CRLF);
    out.extend_from_slice(b"3d ");
    write_u64(out, frame.markers.len() as u64);
    for marker in &frame.markers {
        write_item_start(out, marker.id, marker.quality);
        out.extend_from_slice(b"][");
        write_numbers(out, &marker.position, 3);
        out.push(b']');
    }
    out.extend_from_slice(CRLF);
}

/// Each frame as one datagram ([`write_frame`]), in order: a recording's frames as a tracking
/// system would send them.
pub fn frame_datagrams(frames: &[Frame]) -> Vec<Vec<u8>> {
    frames
        .iter()
        .map(|f| {
            let mut d = Vec::new();
            write_frame(&mut d, f);
            d
        })
        .collect()
}
