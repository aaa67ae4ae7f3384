//! Per-frame results and their JSON Lines form (docs/output.md).
//!
//! A [`FrameResult`] is what the tracker produces for one input frame and what the simulator
//! writes as ground truth. It is reused from frame to frame (no allocation once warm).

use crate::anatomy::{Finger, Side};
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
    /// Degrees, flexion positive. Long fingers: mcp_flexion, mcp_abduction, pip, dip. Thumb: mcp, ip (last two unused).
    pub angles_deg: [f64; 4],
    /// mm. Long fingers: proximal, middle, distal. Thumb: metacarpal, proximal, distal.
    pub lengths: [f64; 3],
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
            angles_deg: [0.0; 4],
            lengths: [0.0; 3],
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

/// Angle names of a finger, in the order of [`FingerResult::angles_deg`] (the thumb has two).
pub fn angle_names(finger: Finger) -> &'static [&'static str] {
    match finger {
        Finger::Thumb => &["mcp", "ip"],
        _ => &["mcp_flexion", "mcp_abduction", "pip", "dip"],
    }
}

/// Length names of a finger, in the order of [`FingerResult::lengths`].
pub fn length_names(finger: Finger) -> [&'static str; 3] {
    match finger {
        Finger::Thumb => ["metacarpal", "proximal", "distal"],
        _ => ["proximal", "middle", "distal"],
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
        out.extend_from_slice(b",\"fingers\":{");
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
        for (i, (name, a)) in angle_names(f.finger).iter().zip(f.angles_deg).enumerate() {
            if i > 0 {
                out.push(b',');
            }
            out.push(b'"');
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(b"\":");
            write_fixed(out, a, 3);
        }
        out.extend_from_slice(b"},\"lengths_mm\":{");
        for (i, (name, l)) in length_names(f.finger).iter().zip(f.lengths).enumerate() {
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
    fn jsonl_matches_the_interface_shape() {
        let mut index = FingerResult::empty(Finger::Index);
        index.state = FingerState::Measured;
        index.has_joints = true;
        index.confidence = 1.0;
        index.joints = [DVec3::new(1.0, 2.0, 3.0), DVec3::new(-0.0004, 0.5, 1e-9), DVec3::ZERO, DVec3::new(1234.5678, 0.0, 0.0)];
        index.angles_deg = [10.0, -2.5, 30.25, 20.125];
        index.lengths = [45.0, 28.0, 17.0];
        let thumb = FingerResult::empty(Finger::Thumb);
        let r = FrameResult {
            frame: 1234,
            ts: Some(36012.5),
            hands: vec![
                HandResult { name: "ri\"ght".into(), side: Side::Right, id: 0, tracked: true, hand_pose: RigidTransform::IDENTITY, fingers: vec![thumb, index] },
                HandResult { name: "left".into(), side: Side::Left, id: 1, tracked: false, hand_pose: RigidTransform::IDENTITY, fingers: vec![index] },
            ],
        };
        let mut out = Vec::new();
        write_jsonl(&mut out, &r);
        let text = String::from_utf8(out).unwrap();
        let expected = concat!(
            r#"{"frame":1234,"ts":36012.500000,"hands":[{"name":"ri\"ght","side":"right","tracked":true,"fingers":{"#,
            r#""thumb":{"state":"lost","confidence":0.000},"#,
            r#""index":{"state":"measured","confidence":1.000,"joints":{"mcp":[1.000,2.000,3.000],"pip":[0.000,0.500,0.000],"dip":[0.000,0.000,0.000],"tip":[1234.568,0.000,0.000]},"#,
            r#""angles_deg":{"mcp_flexion":10.000,"mcp_abduction":-2.500,"pip":30.250,"dip":20.125},"lengths_mm":{"proximal":45.000,"middle":28.000,"distal":17.000}}}},"#,
            r#"{"name":"left","side":"left","tracked":false,"fingers":{}}]}"#,
            "\n"
        );
        assert_eq!(text, expected);
    }
}
