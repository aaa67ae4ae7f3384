//! The finger-tracking output: `gl` datagrams (`fr`, `ts`, `glcal`, `gl`).
//!
//! Line shape:
//! `gl <N> [id qu lr nf][sx sy sz][b0 … b8]` then `nf ×` ` [fx fy fz][c0 … c8][r Lo a_om Lm a_mi Li]`
//! per hand. Hand pose in room coordinates; finger tips and outer-phalanx orientations in hand
//! coordinates; mm and degrees (negative angle = flexion).

use crate::number::write_u64;
use crate::write::{CRLF, write_frame_header, write_item_start, write_number_line, write_numbers, write_position_rotation};
use crate::parse::{Cursor, DatagramError, LineType, ParseReport, Problem, drive, replace_items};

/// One finger of a `gl` hand: `[fx fy fz][c0 … c8][r Lo a_om Lm a_mi Li]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GlFinger {
    /// Centre of the finger-tip sphere, hand coordinates, mm.
    pub tip: [f64; 3],
    /// Orientation of the outer phalanx in hand coordinates, column by column: DTrack's finger
    /// frame, x along the phalanx toward the tip, z normal to the nail pointing out of it.
    pub rotation: [f64; 9],
    /// Radius of the finger-tip sphere, mm.
    pub radius: f64,
    /// Length of the outer phalanx (DIP to the tip-sphere centre), mm.
    pub outer: f64,
    /// Angle between outer and middle phalanx (DIP), degrees, negative = flexion.
    pub angle_outer_middle: f64,
    /// Length of the middle phalanx, mm.
    pub middle: f64,
    /// Angle between middle and inner phalanx (PIP), degrees, negative = flexion.
    pub angle_middle_inner: f64,
    /// Length of the inner phalanx, mm.
    pub inner: f64,
}

/// One hand of a `gl` line: `[id qu lr nf][sx sy sz][b0 … b8]` and its fingers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GlHand {
    /// Hand id, counted from 0.
    pub id: u32,
    /// Quality: 1 when tracked; `< 0` means not tracked.
    pub quality: f64,
    /// Right hand (`lr` = 1) or left hand (`lr` = 0).
    pub right: bool,
    /// Number of fingers: 3 (thumb, index, middle) or 5 (thumb, index, middle, ring, little).
    /// The writer clamps other values (see [`write_gl_datagram`]); the reader accepts 0 to 5.
    pub finger_count: u8,
    /// Origin of the hand coordinate system in room coordinates, mm.
    pub position: [f64; 3],
    /// Orientation of the hand coordinate system in room coordinates, column by column.
    pub rotation: [f64; 9],
    /// Fingers in the order thumb, index, middle, ring, little; only the first `finger_count`
    /// are written and read (the others are left at their default when reading).
    pub fingers: [GlFinger; 5],
}

impl GlHand {
    /// The number of fingers the writer puts on the wire: `finger_count` ≤ 3 gives 3, ≥ 4 gives 5.
    pub fn wire_finger_count(&self) -> usize {
        if self.finger_count <= 3 { 3 } else { 5 }
    }
}

/// A `gl` datagram as read back by [`parse_gl_datagram`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GlDatagram {
    /// The `fr` frame counter.
    pub frame: u64,
    /// The `ts` timestamp, if present.
    pub ts: Option<f64>,
    /// The `glcal` count, if present.
    pub calibrated_hands: Option<u32>,
    /// The hands of the `gl` line, in line order (empty if there is none).
    pub hands: Vec<GlHand>,
}

impl GlDatagram {
    /// Reset every field, keeping the capacity of `hands`.
    pub fn clear(&mut self) {
        self.frame = 0;
        self.ts = None;
        self.calibrated_hands = None;
        self.hands.clear();
    }
}


/// Append one `gl` datagram:
///
/// ```text
/// fr <frame>
/// ts <ts>                      (6 decimals, only if Some)
/// glcal <calibrated_hands>
/// gl <hands.len()> [id qu lr nf][sx sy sz][b0 … b8] [fx fy fz][c0 … c8][r Lo a_om Lm a_mi Li] …
/// ```
///
/// Blocks of one hand, and of one finger, are joined as `][`; one space goes before each hand's
/// first block and before each finger. Positions, lengths, angles and the quality get 3 decimals,
/// rotations 6. CR LF after every line including the last. Exactly one space between numbers,
/// no exponents, no leading zeros (see [`write_fixed`](crate::write_fixed)).
///
/// `nf` is always 3 or 5: a `finger_count` of 0 to 3 is written as 3 fingers, 4 or more as 5
/// (the first 3 or 5 entries of `fingers`). Non-finite values are written as 0 (callers
/// validate). Two hands of five fingers take about 2.5 kB, well under the 20000 bytes that
/// clients accept.
///
/// ```
/// use fingertrack_dtrack::{GlHand, parse_gl_datagram, write_gl_datagram};
/// let hand = GlHand { id: 0, quality: 1.0, right: true, finger_count: 3, ..Default::default() };
/// let mut out = Vec::new();
/// write_gl_datagram(&mut out, 12, Some(1.5), 1, &[hand]);
/// assert!(out.starts_with(b"fr 12\r\nts 1.500000\r\nglcal 1\r\ngl 1 [0 1.000 1 3][0.000 "));
/// assert!(out.ends_with(b"]\r\n"));
/// let back = parse_gl_datagram(&out).unwrap();
/// assert_eq!(back.hands, vec![hand]);
/// ```
pub fn write_gl_datagram(
    out: &mut Vec<u8>,
    frame: u64,
    ts: Option<f64>,
    calibrated_hands: u32,
    hands: &[GlHand],
) {
    write_frame_header(out, frame, ts);
    write_number_line(out, b"glcal", u64::from(calibrated_hands));
    out.extend_from_slice(b"gl ");
    write_u64(out, hands.len() as u64);
    for hand in hands {
        let nf = hand.wire_finger_count();
        write_item_start(out, hand.id, hand.quality);
        out.extend_from_slice(if hand.right { b" 1 " } else { b" 0 " });
        write_u64(out, nf as u64);
        write_position_rotation(out, &hand.position, &hand.rotation);
        for finger in &hand.fingers[..nf] {
            out.extend_from_slice(b" [");
            write_numbers(out, &finger.tip, 3);
            out.extend_from_slice(b"][");
            write_numbers(out, &finger.rotation, 6);
            out.extend_from_slice(b"][");
            write_numbers(
                out,
                &[
                    finger.radius,
                    finger.outer,
                    finger.angle_outer_middle,
                    finger.middle,
                    finger.angle_middle_inner,
                    finger.inner,
                ],
                3,
            );
            out.push(b']');
        }
    }
    out.extend_from_slice(CRLF);
}

/// Read a `gl` datagram back (our own output, and DTrack's), with the reader rules of
/// [`parse_datagram`](crate::parse_datagram): `fr` first, bad lines skipped, unknown lines
/// (including `6d`, `3d`, `ts2`, `6dcal`) ignored, later duplicates win, extra numbers at the end
/// of a block ignored. `lr` must be 0 or 1 and `nf` 0 to 5, else the line is rejected with
/// [`Problem::BadNumber`].
///
/// Use [`parse_gl_datagram_into`] to reuse the hand vector and to get the [`ParseReport`].
pub fn parse_gl_datagram(bytes: &[u8]) -> Result<GlDatagram, DatagramError> {
    let mut out = GlDatagram::default();
    parse_gl_datagram_into(bytes, &mut out)?;
    Ok(out)
}

/// [`parse_gl_datagram`] into a reused [`GlDatagram`] (cleared first), reporting rejected and
/// ignored lines.
pub fn parse_gl_datagram_into(
    bytes: &[u8],
    out: &mut GlDatagram,
) -> Result<ParseReport, DatagramError> {
    out.clear();
    let result = drive(
        bytes,
        |t| {
            matches!(
                t,
                LineType::Fr | LineType::Ts | LineType::Gl | LineType::GlCal
            )
        },
        |t, cur| parse_gl_line(t, cur, out),
    );
    if result.is_err() {
        out.clear();
    }
    result
}

fn parse_gl_line(t: LineType, cur: &mut Cursor<'_>, out: &mut GlDatagram) -> Result<(), Problem> {
    match t {
        LineType::Fr => out.frame = cur.only_u64()?,
        LineType::Ts => out.ts = Some(cur.only_f64()?),
        LineType::GlCal => out.calibrated_hands = Some(cur.only_u32()?),
        LineType::Gl => replace_items(&mut out.hands, cur, read_hands)?,
        _ => {}
    }
    Ok(())
}

fn read_hands(cur: &mut Cursor<'_>, out: &mut Vec<GlHand>) -> Result<(), Problem> {
    let n = cur.plain_u64()?;
    let mut i = 0u64;
    while i < n {
        cur.open_block(Problem::WrongCount)?;
        let id = cur.field_u32()?;
        let quality = cur.field_f64()?;
        let lr = cur.field_u64()?;
        let nf = cur.field_u64()?;
        cur.close_block()?;
        if lr > 1 || nf > 5 {
            return Err(Problem::BadNumber);
        }
        let position = cur.block_f64::<3>(Problem::MissingBlock)?;
        let rotation = cur.block_f64::<9>(Problem::MissingBlock)?;
        let mut fingers = [GlFinger::default(); 5];
        for finger in fingers.iter_mut().take(nf as usize) {
            let tip = cur.block_f64::<3>(Problem::MissingBlock)?;
            let rotation = cur.block_f64::<9>(Problem::MissingBlock)?;
            let [
                radius,
                outer,
                angle_outer_middle,
                middle,
                angle_middle_inner,
                inner,
            ] = cur.block_f64::<6>(Problem::MissingBlock)?;
            *finger = GlFinger {
                tip,
                rotation,
                radius,
                outer,
                angle_outer_middle,
                middle,
                angle_middle_inner,
                inner,
            };
        }
        out.push(GlHand {
            id,
            quality,
            right: lr == 1,
            finger_count: nf as u8,
            position,
            rotation,
            fingers,
        });
        i += 1;
    }
    cur.after_items()
}
