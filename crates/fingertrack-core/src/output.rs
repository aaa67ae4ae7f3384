//! Per-frame results and their JSON Lines form (docs/output.md).
//!
//! A [`FrameResult`] is what the tracker produces for one input frame and what the simulator
//! writes as ground truth. It is reused from frame to frame (no allocation once warm).

use crate::anatomy::{Finger, Side};
pub use crate::angles::AnglesZero;
use crate::rigid::RigidTransform;
use fingertrack_dtrack::{write_fixed, write_u64};
use glam::{DMat3, DVec3};

/// How a finger's estimate in this frame came about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FingerState {
    /// Its marker(s) were seen in this frame.
    Measured,
    /// Not seen in this frame; estimated from recent frames.
    Predicted,
    /// Not seen for too long (or never): joints may be absent.
    #[default]
    Lost,
}

impl FingerState {
    pub fn name(self) -> &'static str {
        match self {
            FingerState::Measured => "measured",
            FingerState::Predicted => "predicted",
            FingerState::Lost => "lost",
        }
    }
}

/// One finger in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerResult {
    pub finger: Finger,
    pub state: FingerState,
    /// False when no estimate exists (a finger never seen): joints, angles and lengths are not written.
    pub has_joints: bool,
    /// Room coordinates, mm. Long fingers: mcp, pip, dip, tip. Thumb: cmc, mcp, ip, tip.
    /// `tip` is the finger end, not the marker.
    pub joints: [DVec3; 4],
    /// The model's joint angles (degrees, flexion positive), as the inverse kinematics found
    /// them: a long finger's MCP flexion and abduction, PIP and DIP about the calibrated up and
    /// neutral directions; the thumb's MCP and IP in its bending plane. Used by the DTrack `gl`
    /// output and the BVH skeleton, whose conventions are the model's.
    pub angles_deg: FingerAngles,
    /// The anatomical joint angles of the JSON Lines output (degrees; docs/output.md, "Joint
    /// angles"; [`crate::angles`]), written under the names of [`angle_names`].
    pub anatomical_deg: FingerAngles,
    /// The bone lengths (mm) of the finger's chain.
    pub lengths: FingerLengths,
    /// Trust in this estimate, 0 to 1.
    pub confidence: f64,
    /// Orientation of the outer phalanx in HAND coordinates (columns: along the phalanx toward the
    /// tip, completing axis, palmar normal away from the nail). Used by the DTrack `gl` output.
    pub outer_frame: DMat3,
    /// Finger end in hand coordinates.
    pub tip_hand: DVec3,
    /// Radius of the finger-tip sphere (mm).
    pub tip_radius: f64,
}

impl FingerResult {
    pub fn empty(finger: Finger) -> FingerResult {
        FingerResult {
            finger,
            state: FingerState::Lost,
            has_joints: false,
            joints: [DVec3::ZERO; 4],
            angles_deg: FingerAngles::zero(finger),
            anatomical_deg: FingerAngles::zero(finger),
            lengths: FingerLengths::zero(finger),
            confidence: 0.0,
            outer_frame: DMat3::IDENTITY,
            tip_hand: DVec3::ZERO,
            tip_radius: finger.default_tip_radius_mm(),
        }
    }

    /// Joint names in the order of [`FingerResult::joints`].
    pub fn joint_names(&self) -> [&'static str; 4] {
        joint_names(self.finger)
    }
}

/// Joint names of a finger, root to tip.
pub fn joint_names(finger: Finger) -> [&'static str; 4] {
    match finger {
        Finger::Thumb => ["cmc", "mcp", "ip", "tip"],
        _ => ["mcp", "pip", "dip", "tip"],
    }
}

/// The angle names of a long finger, in the order the JSON Lines output writes them.
pub const LONG_FINGER_ANGLE_NAMES: [&str; 4] = ["mcp_flexion", "mcp_abduction", "pip", "dip"];
/// The angle names of a thumb, in the order the JSON Lines output writes them.
pub const THUMB_ANGLE_NAMES: [&str; 2] = ["mcp", "ip"];
/// The bone names of a long finger, root to tip.
pub const LONG_FINGER_LENGTH_NAMES: [&str; 3] = ["proximal", "middle", "distal"];
/// The bone names of a thumb, root to tip.
pub const THUMB_LENGTH_NAMES: [&str; 3] = ["metacarpal", "proximal", "distal"];

/// Angle names of a finger, in the order of [`FingerAngles::named`] (the thumb has two).
pub fn angle_names(finger: Finger) -> &'static [&'static str] {
    match finger {
        Finger::Thumb => &THUMB_ANGLE_NAMES,
        _ => &LONG_FINGER_ANGLE_NAMES,
    }
}

/// Length names of a finger, in the order of [`FingerLengths::named`].
pub fn length_names(finger: Finger) -> [&'static str; 3] {
    match finger {
        Finger::Thumb => THUMB_LENGTH_NAMES,
        _ => LONG_FINGER_LENGTH_NAMES,
    }
}

/// A long finger's joint angles in degrees (flexion positive); [`crate::long_finger::LongFingerAngles`]
/// holds the same joints in radians.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LongFingerDegrees {
    /// MCP flexion (negative: hyperextension).
    pub mcp_flexion: f64,
    /// MCP abduction (positive toward the thumb, on either hand).
    pub mcp_abduction: f64,
    /// PIP flexion.
    pub pip: f64,
    /// DIP flexion.
    pub dip: f64,
}

impl From<[f64; 4]> for LongFingerDegrees {
    /// From `[mcp_flexion, mcp_abduction, pip, dip]`.
    fn from([mcp_flexion, mcp_abduction, pip, dip]: [f64; 4]) -> Self {
        LongFingerDegrees { mcp_flexion, mcp_abduction, pip, dip }
    }
}

/// A thumb's joint angles in degrees (flexion positive, toward the palm).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThumbDegrees {
    /// MCP flexion.
    pub mcp: f64,
    /// IP flexion.
    pub ip: f64,
}

impl From<[f64; 2]> for ThumbDegrees {
    /// From `[mcp, ip]`.
    fn from([mcp, ip]: [f64; 2]) -> Self {
        ThumbDegrees { mcp, ip }
    }
}

/// The joint angles of one finger (degrees), named after the joints of its chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FingerAngles {
    /// Index, middle, ring or little finger.
    LongFinger(LongFingerDegrees),
    Thumb(ThumbDegrees),
}

impl FingerAngles {
    /// All angles 0, of the chain of `finger`.
    pub fn zero(finger: Finger) -> FingerAngles {
        match finger {
            Finger::Thumb => FingerAngles::Thumb(ThumbDegrees::default()),
            _ => FingerAngles::LongFinger(LongFingerDegrees::default()),
        }
    }

    /// `(name, degrees)` in the order of [`angle_names`]: four for a long finger, two for the thumb.
    pub fn named(&self) -> impl Iterator<Item = (&'static str, f64)> + use<> {
        let (values, n) = match *self {
            FingerAngles::LongFinger(a) => ([a.mcp_flexion, a.mcp_abduction, a.pip, a.dip], 4),
            FingerAngles::Thumb(a) => ([a.mcp, a.ip, 0.0, 0.0], 2),
        };
        let names: &'static [&'static str] = if n == 4 { &LONG_FINGER_ANGLE_NAMES } else { &THUMB_ANGLE_NAMES };
        names.iter().copied().zip(values)
    }

    /// The long finger's angles, `None` for the thumb.
    pub fn long_finger(&self) -> Option<LongFingerDegrees> {
        match *self {
            FingerAngles::LongFinger(a) => Some(a),
            FingerAngles::Thumb(_) => None,
        }
    }

    /// The thumb's angles, `None` for a long finger.
    pub fn thumb(&self) -> Option<ThumbDegrees> {
        match *self {
            FingerAngles::Thumb(a) => Some(a),
            FingerAngles::LongFinger(_) => None,
        }
    }
}

/// A long finger's phalanx lengths (mm; joint centre to joint centre, the distal one to the
/// finger end). [`crate::long_finger::LongFingerGeometry::lengths`] holds them as
/// `[proximal, middle, distal]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LongFingerLengths {
    pub proximal: f64,
    pub middle: f64,
    pub distal: f64,
}

/// A thumb's bone lengths (mm; the distal one to the finger end).
/// [`crate::thumb::ThumbGeometry::lengths`] holds them as `[metacarpal, proximal, distal]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThumbLengths {
    pub metacarpal: f64,
    pub proximal: f64,
    pub distal: f64,
}

impl From<[f64; 3]> for LongFingerLengths {
    /// From `[proximal, middle, distal]`.
    fn from([proximal, middle, distal]: [f64; 3]) -> Self {
        LongFingerLengths { proximal, middle, distal }
    }
}

impl From<[f64; 3]> for ThumbLengths {
    /// From `[metacarpal, proximal, distal]`.
    fn from([metacarpal, proximal, distal]: [f64; 3]) -> Self {
        ThumbLengths { metacarpal, proximal, distal }
    }
}

/// The bone lengths of one finger (mm), named after the bones of its chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FingerLengths {
    /// Index, middle, ring or little finger.
    LongFinger(LongFingerLengths),
    Thumb(ThumbLengths),
}

impl FingerLengths {
    /// All lengths 0, of the chain of `finger`.
    pub fn zero(finger: Finger) -> FingerLengths {
        match finger {
            Finger::Thumb => FingerLengths::Thumb(ThumbLengths::default()),
            _ => FingerLengths::LongFinger(LongFingerLengths::default()),
        }
    }

    /// The chain of `finger` from its bone lengths root to tip (for the thumb metacarpal,
    /// proximal, distal; for a long finger proximal, middle, distal).
    pub fn root_to_tip(finger: Finger, lengths: [f64; 3]) -> FingerLengths {
        match finger {
            Finger::Thumb => FingerLengths::Thumb(lengths.into()),
            _ => FingerLengths::LongFinger(lengths.into()),
        }
    }

    /// `(name, mm)` root to tip, in the order of [`length_names`].
    pub fn named(&self) -> impl Iterator<Item = (&'static str, f64)> + use<> {
        let (names, values) = match *self {
            FingerLengths::LongFinger(l) => (LONG_FINGER_LENGTH_NAMES, [l.proximal, l.middle, l.distal]),
            FingerLengths::Thumb(l) => (THUMB_LENGTH_NAMES, [l.metacarpal, l.proximal, l.distal]),
        };
        names.into_iter().zip(values)
    }

    /// The outer bone (the distal phalanx, to the finger end).
    pub fn distal(&self) -> f64 {
        match *self {
            FingerLengths::LongFinger(l) => l.distal,
            FingerLengths::Thumb(l) => l.distal,
        }
    }

    /// The long finger's lengths, `None` for the thumb.
    pub fn long_finger(&self) -> Option<LongFingerLengths> {
        match *self {
            FingerLengths::LongFinger(l) => Some(l),
            FingerLengths::Thumb(_) => None,
        }
    }

    /// The thumb's lengths, `None` for a long finger.
    pub fn thumb(&self) -> Option<ThumbLengths> {
        match *self {
            FingerLengths::Thumb(l) => Some(l),
            FingerLengths::LongFinger(_) => None,
        }
    }
}

/// One hand in one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct HandResult {
    pub name: String,
    pub side: Side,
    /// The hand's position in the device file (its DTrack `gl` id).
    pub id: u32,
    /// False when the hand target was not visible (fingers are then not written).
    pub tracked: bool,
    /// The hand coordinate system in room coordinates (docs/method.md: origin index MCP, x distal, z dorsal).
    pub hand_pose: RigidTransform,
    /// The hand's fingers, in interface order.
    pub fingers: Vec<FingerResult>,
    /// What the long fingers' `anatomical_deg` read 0 against (the JSONL `angles_zero`).
    pub angles_zero: AnglesZero,
}

/// Everything computed for one input frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameResult {
    pub frame: u64,
    pub ts: Option<f64>,
    pub hands: Vec<HandResult>,
}

fn write_json_string(out: &mut Vec<u8>, s: &str) {
    out.push(b'"');
    for ch in s.chars() {
        match ch {
            '"' => out.extend_from_slice(b"\\\""),
            '\\' => out.extend_from_slice(b"\\\\"),
            '\n' => out.extend_from_slice(b"\\n"),
            '\r' => out.extend_from_slice(b"\\r"),
            '\t' => out.extend_from_slice(b"\\t"),
            c if (c as u32) < 0x20 => {
                out.extend_from_slice(format!("\\u{:04x}", c as u32).as_bytes());
            }
            c => {
                let mut buf = [0u8; 4];
                out.extend_from_slice(c.encode_utf8(&mut buf).as_bytes());
            }
        }
    }
    out.push(b'"');
}

fn write_vec3(out: &mut Vec<u8>, v: DVec3) {
    out.push(b'[');
    write_fixed(out, v.x, 3);
    out.push(b',');
    write_fixed(out, v.y, 3);
    out.push(b',');
    write_fixed(out, v.z, 3);
    out.push(b']');
}

/// Appends the frame as one JSON object and a newline (docs/output.md). Positions mm with 3
/// decimals, angles degrees with 3 decimals, `ts` with 6 decimals (omitted when unknown).
pub fn write_jsonl(out: &mut Vec<u8>, r: &FrameResult) {
    out.extend_from_slice(b"{\"frame\":");
    write_u64(out, r.frame);
    if let Some(ts) = r.ts.filter(|t| t.is_finite()) {
        out.extend_from_slice(b",\"ts\":");
        write_fixed(out, ts, 6);
    }
    out.extend_from_slice(b",\"hands\":[");
    for (h, hand) in r.hands.iter().enumerate() {
        if h > 0 {
            out.push(b',');
        }
        out.extend_from_slice(b"{\"name\":");
        write_json_string(out, &hand.name);
        out.extend_from_slice(b",\"side\":\"");
        out.extend_from_slice(hand.side.name().as_bytes());
        out.extend_from_slice(b"\",\"tracked\":");
        out.extend_from_slice(if hand.tracked { b"true" } else { b"false" });
        out.extend_from_slice(b",\"angles_zero\":\"");
        out.extend_from_slice(hand.angles_zero.name().as_bytes());
        out.extend_from_slice(b"\",\"fingers\":{");
        if hand.tracked {
            for (i, f) in hand.fingers.iter().enumerate() {
                if i > 0 {
                    out.push(b',');
                }
                write_finger(out, f);
            }
        }
        out.extend_from_slice(b"}}");
    }
    out.extend_from_slice(b"]}\n");
}

fn write_finger(out: &mut Vec<u8>, f: &FingerResult) {
    out.push(b'"');
    out.extend_from_slice(f.finger.name().as_bytes());
    out.extend_from_slice(b"\":{\"state\":\"");
    out.extend_from_slice(f.state.name().as_bytes());
    out.extend_from_slice(b"\",\"confidence\":");
    write_fixed(out, f.confidence, 3);
    if f.has_joints {
        out.extend_from_slice(b",\"joints\":{");
        for (i, (name, p)) in joint_names(f.finger).iter().zip(f.joints).enumerate() {
            if i > 0 {
                out.push(b',');
            }
            out.push(b'"');
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(b"\":");
            write_vec3(out, p);
        }
        out.extend_from_slice(b"},\"angles_deg\":{");
        for (i, (name, a)) in f.anatomical_deg.named().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            out.push(b'"');
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(b"\":");
            write_fixed(out, a, 3);
        }
        out.extend_from_slice(b"},\"lengths_mm\":{");
        for (i, (name, l)) in f.lengths.named().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            out.push(b'"');
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(b"\":");
            write_fixed(out, l, 3);
        }
        out.push(b'}');
    }
    out.push(b'}');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_values_follow_the_documented_names_of_each_chain() {
        for finger in Finger::ALL {
            let angles: Vec<&str> = FingerAngles::zero(finger).named().map(|(n, _)| n).collect();
            assert_eq!(angles, angle_names(finger), "{finger}");
            let lengths: Vec<&str> = FingerLengths::zero(finger).named().map(|(n, _)| n).collect();
            assert_eq!(lengths, length_names(finger), "{finger}");
        }
        let t = FingerAngles::Thumb(ThumbDegrees::from([12.5, -3.0]));
        assert_eq!(t.named().collect::<Vec<_>>(), [("mcp", 12.5), ("ip", -3.0)]);
        let l = FingerLengths::root_to_tip(Finger::Thumb, [44.0, 27.0, 21.0]);
        assert_eq!(l.thumb(), Some(ThumbLengths { metacarpal: 44.0, proximal: 27.0, distal: 21.0 }));
        assert_eq!((l.distal(), l.long_finger()), (21.0, None));
        let l = FingerLengths::root_to_tip(Finger::Ring, [40.0, 25.0, 18.0]);
        assert_eq!(l.named().collect::<Vec<_>>(), [("proximal", 40.0), ("middle", 25.0), ("distal", 18.0)]);
    }

    #[test]
    fn a_thumb_writes_its_two_angles_and_its_bones_by_name() {
        let mut thumb = FingerResult::empty(Finger::Thumb);
        thumb.has_joints = true;
        thumb.anatomical_deg = FingerAngles::Thumb(ThumbDegrees { mcp: 22.25, ip: 33.5 });
        thumb.lengths = FingerLengths::Thumb(ThumbLengths { metacarpal: 39.75, proximal: 39.5, distal: 25.25 });
        let mut out = Vec::new();
        write_finger(&mut out, &thumb);
        let text = String::from_utf8(out).unwrap();
        assert!(text.ends_with(r#""angles_deg":{"mcp":22.250,"ip":33.500},"lengths_mm":{"metacarpal":39.750,"proximal":39.500,"distal":25.250}}"#), "{text}");
    }

    #[test]
    fn jsonl_matches_the_interface_shape() {
        let mut index = FingerResult::empty(Finger::Index);
        index.state = FingerState::Measured;
        index.has_joints = true;
        index.confidence = 1.0;
        index.joints = [DVec3::new(1.0, 2.0, 3.0), DVec3::new(-0.0004, 0.5, 1e-9), DVec3::ZERO, DVec3::new(1234.5678, 0.0, 0.0)];
        index.angles_deg = FingerAngles::LongFinger(LongFingerDegrees { mcp_flexion: 1.0, mcp_abduction: 2.0, pip: 3.0, dip: 4.0 });
        index.anatomical_deg = FingerAngles::LongFinger(LongFingerDegrees { mcp_flexion: 10.0, mcp_abduction: -2.5, pip: 30.25, dip: 20.125 });
        index.lengths = FingerLengths::LongFinger(LongFingerLengths { proximal: 45.0, middle: 28.0, distal: 17.0 });
        let thumb = FingerResult::empty(Finger::Thumb);
        let r = FrameResult {
            frame: 1234,
            ts: Some(36012.5),
            hands: vec![
                HandResult { name: "ri\"ght".into(), side: Side::Right, id: 0, tracked: true, hand_pose: RigidTransform::IDENTITY, fingers: vec![thumb, index], angles_zero: AnglesZero::FlatHand },
                HandResult { name: "left".into(), side: Side::Left, id: 1, tracked: false, hand_pose: RigidTransform::IDENTITY, fingers: vec![index], angles_zero: AnglesZero::HandFrame },
            ],
        };
        let mut out = Vec::new();
        write_jsonl(&mut out, &r);
        let text = String::from_utf8(out).unwrap();
        let expected = concat!(
            r#"{"frame":1234,"ts":36012.500000,"hands":[{"name":"ri\"ght","side":"right","tracked":true,"angles_zero":"flat_hand","fingers":{"#,
            r#""thumb":{"state":"lost","confidence":0.000},"#,
            r#""index":{"state":"measured","confidence":1.000,"joints":{"mcp":[1.000,2.000,3.000],"pip":[0.000,0.500,0.000],"dip":[0.000,0.000,0.000],"tip":[1234.568,0.000,0.000]},"#,
            r#""angles_deg":{"mcp_flexion":10.000,"mcp_abduction":-2.500,"pip":30.250,"dip":20.125},"lengths_mm":{"proximal":45.000,"middle":28.000,"distal":17.000}}}},"#,
            r#"{"name":"left","side":"left","tracked":false,"angles_zero":"hand_frame","fingers":{}}]}"#,
            "\n"
        );
        assert_eq!(text, expected);
    }
}
