//! The 26 hand joints of OpenXR's `XR_EXT_hand_tracking`, computed from a tracked hand and its
//! calibrated profile (pure maths; the `.openxr.jsonl` form is [`OpenXrHands::write_jsonl`]).
//!
//! **Joint set and order**: [`HandJoint::ALL`], OpenXR's `XrHandJointEXT` order (palm, wrist,
//! thumb metacarpal/proximal/distal/tip, then index, middle, ring, little each metacarpal,
//! proximal, intermediate, distal, tip). Names are OpenXR's enum names without the
//! `XR_HAND_JOINT_` prefix and `_EXT` suffix, in lower case (`index_intermediate`).
//!
//! **Which of our joints is which** (a joint names the bone that starts at it):
//! long finger MCP = `*_proximal`, PIP = `*_intermediate`, DIP = `*_distal`, tip = `*_tip`;
//! thumb CMC = `thumb_metacarpal`, MCP = `thumb_proximal`, IP = `thumb_distal`, tip = `thumb_tip`
//! (OpenXR's thumb has no intermediate joint). Their positions are our JSONL joints.
//!
//! **Derived joints** (not measured; computed from the profile in hand coordinates, see
//! [`PalmGeometry`]): the long fingers' `*_metacarpal` joints (the bases of the metacarpal
//! bones), `wrist` and `palm`.
//!
//! **Axes** (OpenXR's convention): each joint's **+Z runs along the bone that starts at it,
//! pointing away from the finger tip** (toward the wrist), so the bone direction joint → next joint
//! is the joint's **−Z**; **+Y points out of the back of the finger** (perpendicular to the bone,
//! in the finger's bending plane, on the nail side); +X = Y × Z (right-handed), which is the
//! bending plane's normal (toward the little finger on a right hand, the thumb on a left hand).
//! A tip joint takes the frame of the distal phalanx (the bone that ends at it). The wrist and the
//! metacarpal joints: +Z from the metacarpal's distal end back toward its base, +Y the back of
//! the hand (our hand frame's z made perpendicular to the bone). The palm: the middle metacarpal's
//! frame, at the middle of that bone.
//!
//! **Space**: positions in metres, `room → OpenXR` by [`RoomAxes`] (DTrack rooms are usually
//! Z-up; OpenXR is Y-up, right-handed). Orientations are unit quaternions (x, y, z, w), w ≥ 0.
//!
//! **Validity** ([`JointSource`], OpenXR's `XrSpaceLocationFlags` bits): joints of a `measured`
//! finger are valid and tracked; of a `predicted` finger valid, not tracked; of a `lost` finger or
//! one without joints invalid (position 0, identity orientation, radius 0). Derived joints are
//! valid and not tracked whenever the hand is tracked. A hand whose target is not visible has
//! every joint invalid.

use crate::anatomy::{Finger, Side};
use crate::output::{FingerResult, FingerState, FrameResult, HandResult};
use crate::profile::{HandProfile, Profile};
use fingertrack_dtrack::{write_fixed, write_u64};
use glam::{DMat3, DQuat, DVec3};

/// `XR_HAND_JOINT_COUNT_EXT`.
pub const HAND_JOINT_COUNT: usize = 26;

/// `XrSpaceLocationFlags` bit: the orientation is valid.
pub const ORIENTATION_VALID: u32 = 0x1;
/// `XrSpaceLocationFlags` bit: the position is valid.
pub const POSITION_VALID: u32 = 0x2;
/// `XrSpaceLocationFlags` bit: the orientation is tracked (measured in this frame).
pub const ORIENTATION_TRACKED: u32 = 0x4;
/// `XrSpaceLocationFlags` bit: the position is tracked (measured in this frame).
pub const POSITION_TRACKED: u32 = 0x8;

/// One of the 26 joints of `XR_EXT_hand_tracking`, in OpenXR's order (`XrHandJointEXT` values).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum HandJoint {
    Palm,
    Wrist,
    ThumbMetacarpal,
    ThumbProximal,
    ThumbDistal,
    ThumbTip,
    IndexMetacarpal,
    IndexProximal,
    IndexIntermediate,
    IndexDistal,
    IndexTip,
    MiddleMetacarpal,
    MiddleProximal,
    MiddleIntermediate,
    MiddleDistal,
    MiddleTip,
    RingMetacarpal,
    RingProximal,
    RingIntermediate,
    RingDistal,
    RingTip,
    LittleMetacarpal,
    LittleProximal,
    LittleIntermediate,
    LittleDistal,
    LittleTip,
}

impl HandJoint {
    /// All 26, in OpenXR's order.
    pub const ALL: [HandJoint; HAND_JOINT_COUNT] = {
        use HandJoint::*;
        [
            Palm, Wrist, ThumbMetacarpal, ThumbProximal, ThumbDistal, ThumbTip, IndexMetacarpal, IndexProximal, IndexIntermediate,
            IndexDistal, IndexTip, MiddleMetacarpal, MiddleProximal, MiddleIntermediate, MiddleDistal, MiddleTip, RingMetacarpal,
            RingProximal, RingIntermediate, RingDistal, RingTip, LittleMetacarpal, LittleProximal, LittleIntermediate, LittleDistal,
            LittleTip,
        ]
    };

    /// The `XrHandJointEXT` value (0 to 25).
    pub fn index(self) -> usize {
        self as usize
    }

    /// OpenXR's enum name without `XR_HAND_JOINT_` and `_EXT`, lower case: `"index_intermediate"`.
    pub fn name(self) -> &'static str {
        const NAMES: [&str; HAND_JOINT_COUNT] = [
            "palm",
            "wrist",
            "thumb_metacarpal",
            "thumb_proximal",
            "thumb_distal",
            "thumb_tip",
            "index_metacarpal",
            "index_proximal",
            "index_intermediate",
            "index_distal",
            "index_tip",
            "middle_metacarpal",
            "middle_proximal",
            "middle_intermediate",
            "middle_distal",
            "middle_tip",
            "ring_metacarpal",
            "ring_proximal",
            "ring_intermediate",
            "ring_distal",
            "ring_tip",
            "little_metacarpal",
            "little_proximal",
            "little_intermediate",
            "little_distal",
            "little_tip",
        ];
        NAMES[self.index()]
    }

    /// The finger the joint belongs to (`None` for palm and wrist).
    pub fn finger(self) -> Option<Finger> {
        match self.index() {
            0 | 1 => None,
            2..=5 => Some(Finger::Thumb),
            i => Some(Finger::LONG[(i - 6) / 5]),
        }
    }

    /// The OpenXR joints at our four JSONL joints of a finger, in our order (long fingers:
    /// mcp, pip, dip, tip; thumb: cmc, mcp, ip, tip).
    pub fn of_finger_joints(finger: Finger) -> [HandJoint; 4] {
        let base = match finger {
            Finger::Thumb => 2,
            f => 6 + 5 * f.long_index().unwrap_or(0) + 1,
        };
        [HandJoint::ALL[base], HandJoint::ALL[base + 1], HandJoint::ALL[base + 2], HandJoint::ALL[base + 3]]
    }

    /// The derived metacarpal joint of a long finger (`None` for the thumb, whose metacarpal
    /// joint is its measured CMC).
    pub fn metacarpal_of(finger: Finger) -> Option<HandJoint> {
        finger.long_index().map(|i| HandJoint::ALL[6 + 5 * i])
    }
}

/// How the room's axes relate to OpenXR's (Y up, right-handed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RoomAxes {
    /// The room's +Z is up (DTrack's usual room calibration): OpenXR (x, y, z) = room (x, z, −y).
    #[default]
    ZUp,
    /// The room's +Y is up already: OpenXR axes = room axes.
    YUp,
}

impl RoomAxes {
    /// The option value: `"z-up"` or `"y-up"`.
    pub fn name(self) -> &'static str {
        match self {
            RoomAxes::ZUp => "z-up",
            RoomAxes::YUp => "y-up",
        }
    }

    pub fn from_name(s: &str) -> Option<RoomAxes> {
        match s {
            "z-up" => Some(RoomAxes::ZUp),
            "y-up" => Some(RoomAxes::YUp),
            _ => None,
        }
    }

    /// The proper rotation taking room coordinates to OpenXR coordinates (a −90° turn about x
    /// for a Z-up room).
    pub fn to_openxr(self) -> DMat3 {
        match self {
            RoomAxes::ZUp => DMat3::from_cols(DVec3::X, -DVec3::Z, DVec3::Y),
            RoomAxes::YUp => DMat3::IDENTITY,
        }
    }
}

/// Where a joint's estimate came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointSource {
    /// A joint of a finger measured in this frame.
    Measured,
    /// A joint of a finger predicted in this frame.
    Predicted,
    /// Derived from the calibrated profile and the hand target (palm, wrist, long metacarpals).
    Profile,
    /// No estimate (lost finger, finger not in the profile, hand not tracked).
    Invalid,
}

impl JointSource {
    pub fn name(self) -> &'static str {
        match self {
            JointSource::Measured => "measured",
            JointSource::Predicted => "predicted",
            JointSource::Profile => "profile",
            JointSource::Invalid => "invalid",
        }
    }

    /// The `XrSpaceLocationFlags` this source gives.
    pub fn flags(self) -> u32 {
        match self {
            JointSource::Measured => ORIENTATION_VALID | POSITION_VALID | ORIENTATION_TRACKED | POSITION_TRACKED,
            JointSource::Predicted | JointSource::Profile => ORIENTATION_VALID | POSITION_VALID,
            JointSource::Invalid => 0,
        }
    }
}

/// One joint as `XrHandJointLocationEXT` holds it, in OpenXR space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLocation {
    /// Metres.
    pub position: DVec3,
    /// Unit quaternion, w ≥ 0.
    pub orientation: DQuat,
    /// Distance from the joint to the skin (metres).
    pub radius: f64,
    pub source: JointSource,
}

impl JointLocation {
    pub const INVALID: JointLocation = JointLocation { position: DVec3::ZERO, orientation: DQuat::IDENTITY, radius: 0.0, source: JointSource::Invalid };

    /// `XrSpaceLocationFlags`.
    pub fn flags(&self) -> u32 {
        self.source.flags()
    }
}

/// OpenXR joint axes `[X, Y, Z]` for a bone: `Z = −bone`, `X` = `lateral` made perpendicular to
/// the bone, `Y = Z × X` (the back of the finger when `lateral` is the bending plane's normal
/// `forward × up`). `None` when the bone is zero or parallel to `lateral`.
pub fn bone_axes(bone: DVec3, lateral: DVec3) -> Option<DMat3> {
    let z = -bone.try_normalize()?;
    let x = (lateral - z * z.dot(lateral)).try_normalize()?;
    Some(DMat3::from_cols(x, z.cross(x), z))
}

/// Metacarpal length per proximal phalanx length, index … little: the means of 66 adults'
/// radiographs (Buryanov & Kotiuk 2010: metacarpals 68.1, 64.6, 58.0, 53.7 mm; proximal
/// phalanges 39.8, 44.6, 41.4, 32.7 mm).
pub const METACARPAL_PER_PROXIMAL: [f64; 4] = [68.1 / 39.8, 64.6 / 44.6, 58.0 / 41.4, 53.7 / 32.7];

/// Mean proximal phalanx lengths (mm), index … little, of the same study (for scaling the middle
/// metacarpal when the middle finger is not calibrated).
pub const MEAN_PROXIMAL_MM: [f64; 4] = [39.8, 44.6, 41.4, 32.7];

/// Mean middle metacarpal length (mm), same study.
pub const MEAN_MIDDLE_METACARPAL_MM: f64 = 64.6;

/// The wrist pivot lies this fraction of the middle metacarpal's length behind that bone's base
/// (the capitate, between the base of the third metacarpal and the wrist's centre of rotation):
/// an estimate, good to about a centimetre.
pub const WRIST_BEHIND_METACARPAL: f64 = 0.2;

/// The derived part of the OpenXR hand, in hand coordinates (mm), from a profile.
///
/// Rule: each calibrated long finger's metacarpal is `METACARPAL_PER_PROXIMAL × its proximal
/// phalanx`. The middle line runs through the middle MCP (the centroid of the calibrated MCPs if
/// the middle finger is not calibrated) along the hand frame's −x; the middle metacarpal's base
/// lies one middle-metacarpal length back along it (its length estimated from the other fingers'
/// proximal phalanges, scaled by the study's means, if the middle is not calibrated), and the
/// wrist a further [`WRIST_BEHIND_METACARPAL`] of that length. Every other metacarpal lies on the
/// line from the wrist to its MCP, its base at its length from the MCP. The palm is the middle of
/// the middle metacarpal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PalmGeometry {
    pub wrist: DVec3,
    /// Centre of the middle metacarpal.
    pub palm: DVec3,
    /// Base and distal end (MCP) of the middle metacarpal (or of the estimated middle line).
    pub middle_line: [DVec3; 2],
    /// Base of each calibrated long finger's metacarpal, index … little.
    pub metacarpal_base: [Option<DVec3>; 4],
    /// MCP of each calibrated long finger, index … little.
    pub mcp: [Option<DVec3>; 4],
    /// Joint radius per finger (mm), thumb … little: the finger-tip radius of the profile (or the
    /// finger's default). Palm, wrist: the middle finger's.
    pub radius: [f64; 5],
}

impl PalmGeometry {
    /// The derived geometry of a calibrated hand; `None` when it has no calibrated long finger.
    pub fn from_profile(hand: &HandProfile) -> Option<PalmGeometry> {
        let mut mcp = [None; 4];
        let mut metacarpal = [0.0; 4];
        let mut radius = Finger::ALL.map(|f| f.default_tip_radius_mm());
        for f in &hand.long_fingers {
            let i = f.finger.long_index()?;
            mcp[i] = Some(f.geometry.mcp);
            metacarpal[i] = METACARPAL_PER_PROXIMAL[i] * f.geometry.lengths[0];
            radius[f.finger.index()] = f.tip_radius;
        }
        if let Some(t) = &hand.thumb {
            radius[0] = t.tip_radius;
        }
        let calibrated: Vec<usize> = (0..4).filter(|i| mcp[*i].is_some()).collect();
        if calibrated.is_empty() {
            return None;
        }
        let (middle_mcp, middle_length) = match mcp[1] {
            Some(m) => (m, metacarpal[1]),
            None => {
                let n = calibrated.len() as f64;
                let centroid = calibrated.iter().filter_map(|i| mcp[*i]).sum::<DVec3>() / n;
                let scale = hand.long_fingers.iter().map(|f| f.geometry.lengths[0] / MEAN_PROXIMAL_MM[f.finger.long_index().unwrap_or(0)]).sum::<f64>() / n;
                (centroid, MEAN_MIDDLE_METACARPAL_MM * scale)
            }
        };
        let back = -DVec3::X;
        let middle_base = middle_mcp + back * middle_length;
        let wrist = middle_base + back * (WRIST_BEHIND_METACARPAL * middle_length);
        let mut metacarpal_base = [None; 4];
        for i in calibrated {
            let m = mcp[i].unwrap_or(middle_mcp);
            let toward_wrist = (wrist - m).try_normalize().unwrap_or(back);
            metacarpal_base[i] = Some(m + toward_wrist * metacarpal[i]);
        }
        Some(PalmGeometry {
            wrist,
            palm: (middle_base + middle_mcp) * 0.5,
            middle_line: [middle_base, middle_mcp],
            metacarpal_base,
            mcp,
            radius,
        })
    }
}

/// The joint axes (hand coordinates) of a metacarpal-like bone from `base` to `end`: +Z back
/// toward the base, +Y the back of the hand (hand z made perpendicular), +X = Y × Z.
fn metacarpal_axes(base: DVec3, end: DVec3) -> DMat3 {
    let bone = end - base;
    bone_axes(bone, bone.cross(DVec3::Z)).unwrap_or(DMat3::from_cols(-DVec3::Y, DVec3::Z, -DVec3::X))
}

fn quat(m: DMat3) -> DQuat {
    let q = DQuat::from_mat3(&m).normalize();
    if q.w < 0.0 { -q } else { q }
}

/// Joint axes (room coordinates) of our four joints of a finger: each from the bone starting at
/// it, the tip from the distal bone; `lateral` is the bending plane's normal (room).
fn finger_axes(joints: &[DVec3; 4], lateral: DVec3, fallback: DMat3) -> [DMat3; 4] {
    let mut axes = [fallback; 4];
    for k in 0..3 {
        if let Some(a) = bone_axes(joints[k + 1] - joints[k], lateral) {
            axes[k] = a;
        }
    }
    axes[3] = axes[2];
    axes
}

/// The 26 joint locations of one hand result. `palm` is the hand's derived geometry (from
/// [`PalmGeometry::from_profile`]); without it the derived joints are invalid.
pub fn locate_hand(hand: &HandResult, palm: Option<&PalmGeometry>, axes: RoomAxes) -> [JointLocation; HAND_JOINT_COUNT] {
    let mut out = [JointLocation::INVALID; HAND_JOINT_COUNT];
    if !hand.tracked {
        return out;
    }
    let a = axes.to_openxr();
    let pose = hand.hand_pose;
    let to_xr = |p_room: DVec3| a * p_room * 0.001;
    let orient = |m_room: DMat3| quat(a * m_room);
    if let Some(g) = palm {
        let mid_axes = pose.rotation * metacarpal_axes(g.middle_line[0], g.middle_line[1]);
        let r = g.radius[Finger::Middle.index()] * 0.001;
        let wrist_axes = pose.rotation * metacarpal_axes(g.wrist, g.middle_line[1]);
        out[HandJoint::Wrist.index()] =
            JointLocation { position: to_xr(pose.transform_point(g.wrist)), orientation: orient(wrist_axes), radius: r, source: JointSource::Profile };
        out[HandJoint::Palm.index()] =
            JointLocation { position: to_xr(pose.transform_point(g.palm)), orientation: orient(mid_axes), radius: r, source: JointSource::Profile };
        for (i, f) in Finger::LONG.into_iter().enumerate() {
            let (Some(base), Some(mcp), Some(j)) = (g.metacarpal_base[i], g.mcp[i], HandJoint::metacarpal_of(f)) else { continue };
            out[j.index()] = JointLocation {
                position: to_xr(pose.transform_point(base)),
                orientation: orient(pose.rotation * metacarpal_axes(base, mcp)),
                radius: g.radius[f.index()] * 0.001,
                source: JointSource::Profile,
            };
        }
    }
    for f in &hand.fingers {
        write_finger(&mut out, f, hand, palm, &to_xr, &orient);
    }
    out
}

fn write_finger(
    out: &mut [JointLocation; HAND_JOINT_COUNT],
    f: &FingerResult,
    hand: &HandResult,
    palm: Option<&PalmGeometry>,
    to_xr: &impl Fn(DVec3) -> DVec3,
    orient: &impl Fn(DMat3) -> DQuat,
) {
    let source = match (f.has_joints, f.state) {
        (false, _) | (_, FingerState::Lost) => return,
        (true, FingerState::Measured) => JointSource::Measured,
        (true, FingerState::Predicted) => JointSource::Predicted,
    };
    let rot = hand.hand_pose.rotation;
    let outer = rot * f.outer_frame;
    // Outer frame: x along the phalanx, y the bending plane's normal, z palmar.
    let fallback = DMat3::from_cols(outer.y_axis, -outer.z_axis, -outer.x_axis);
    let axes = finger_axes(&f.joints, outer.y_axis, fallback);
    let radius = palm.map(|g| g.radius[f.finger.index()]).unwrap_or(f.tip_radius) * 0.001;
    for ((joint, p), m) in HandJoint::of_finger_joints(f.finger).into_iter().zip(f.joints).zip(axes) {
        out[joint.index()] = JointLocation { position: to_xr(p), orientation: orient(m), radius, source };
    }
}

/// The OpenXR joints of every hand of a run: the derived geometry per profile hand and the axes.
#[derive(Clone, Debug)]
pub struct OpenXrHands {
    pub axes: RoomAxes,
    palms: Vec<(String, Option<PalmGeometry>)>,
    joints: Vec<[JointLocation; HAND_JOINT_COUNT]>,
}

impl OpenXrHands {
    /// From the profile the hands are tracked with (hands are matched by name).
    pub fn new(profile: &Profile, axes: RoomAxes) -> OpenXrHands {
        OpenXrHands { axes, palms: profile.hands.iter().map(|h| (h.name.clone(), PalmGeometry::from_profile(h))).collect(), joints: Vec::new() }
    }

    /// The derived geometry of the profile hand with this name.
    pub fn palm(&self, hand_name: &str) -> Option<&PalmGeometry> {
        self.palms.iter().find(|(n, _)| n == hand_name).and_then(|(_, g)| g.as_ref())
    }

    /// The 26 joints of one hand.
    pub fn locate(&self, hand: &HandResult) -> [JointLocation; HAND_JOINT_COUNT] {
        locate_hand(hand, self.palm(&hand.name), self.axes)
    }

    /// Appends the frame as one JSON object (no newline). With `message_type` the object starts
    /// with `"type":…` (the viewer's typed messages).
    ///
    /// `{"frame":N,"ts":T,"axes":"z-up","hands":[{"name":"right","side":"right","active":true,
    /// "joints":[{"joint":"palm","position":[x,y,z],"orientation":[x,y,z,w],"radius":r,"flags":3,
    /// "source":"profile"},…26]}]}` — metres with 6 decimals, quaternions with 7, `flags` the
    /// `XrSpaceLocationFlags` bits, `source` one of measured, predicted, profile, invalid.
    pub fn write_object(&mut self, out: &mut Vec<u8>, result: &FrameResult, message_type: Option<&str>) {
        out.push(b'{');
        if let Some(t) = message_type {
            out.extend_from_slice(b"\"type\":");
            write_json_string(out, t);
            out.push(b',');
        }
        out.extend_from_slice(b"\"frame\":");
        write_u64(out, result.frame);
        if let Some(ts) = result.ts.filter(|t| t.is_finite()) {
            out.extend_from_slice(b",\"ts\":");
            write_fixed(out, ts, 6);
        }
        out.extend_from_slice(b",\"axes\":\"");
        out.extend_from_slice(self.axes.name().as_bytes());
        out.extend_from_slice(b"\",\"hands\":[");
        let mut joints = std::mem::take(&mut self.joints);
        joints.clear();
        joints.extend(result.hands.iter().map(|h| self.locate(h)));
        for (i, (hand, js)) in result.hands.iter().zip(&joints).enumerate() {
            if i > 0 {
                out.push(b',');
            }
            write_hand(out, hand, js);
        }
        self.joints = joints;
        out.extend_from_slice(b"]}");
    }

    /// Appends the frame as one line of a `.openxr.jsonl` file.
    pub fn write_jsonl(&mut self, out: &mut Vec<u8>, result: &FrameResult) {
        self.write_object(out, result, None);
        out.push(b'\n');
    }
}

fn write_json_string(out: &mut Vec<u8>, s: &str) {
    out.push(b'"');
    for ch in s.chars() {
        match ch {
            '"' => out.extend_from_slice(b"\\\""),
            '\\' => out.extend_from_slice(b"\\\\"),
            c if (c as u32) < 0x20 => out.extend_from_slice(format!("\\u{:04x}", c as u32).as_bytes()),
            c => {
                let mut buf = [0u8; 4];
                out.extend_from_slice(c.encode_utf8(&mut buf).as_bytes());
            }
        }
    }
    out.push(b'"');
}

fn write_list(out: &mut Vec<u8>, values: &[f64], decimals: u32) {
    out.push(b'[');
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        write_fixed(out, *v, decimals);
    }
    out.push(b']');
}

fn write_hand(out: &mut Vec<u8>, hand: &HandResult, joints: &[JointLocation; HAND_JOINT_COUNT]) {
    out.extend_from_slice(b"{\"name\":");
    write_json_string(out, &hand.name);
    out.extend_from_slice(b",\"side\":\"");
    out.extend_from_slice(match hand.side {
        Side::Right => b"right",
        Side::Left => b"left",
    });
    out.extend_from_slice(b"\",\"active\":");
    out.extend_from_slice(if hand.tracked { b"true" } else { b"false" });
    out.extend_from_slice(b",\"joints\":[");
    for (i, (joint, l)) in HandJoint::ALL.iter().zip(joints).enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(b"{\"joint\":\"");
        out.extend_from_slice(joint.name().as_bytes());
        out.extend_from_slice(b"\",\"position\":");
        write_list(out, &l.position.to_array(), 6);
        out.extend_from_slice(b",\"orientation\":");
        write_list(out, &l.orientation.to_array(), 7);
        out.extend_from_slice(b",\"radius\":");
        write_fixed(out, l.radius, 6);
        out.extend_from_slice(b",\"flags\":");
        write_u64(out, u64::from(l.flags()));
        out.extend_from_slice(b",\"source\":\"");
        out.extend_from_slice(l.source.name().as_bytes());
        out.extend_from_slice(b"\"}");
    }
    out.extend_from_slice(b"]}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_names_follow_openxr_order() {
        // XR_HAND_JOINT_<NAME>_EXT values, as in the extension's enum.
        let expected = [
            (0, "palm"),
            (1, "wrist"),
            (2, "thumb_metacarpal"),
            (5, "thumb_tip"),
            (6, "index_metacarpal"),
            (8, "index_intermediate"),
            (10, "index_tip"),
            (11, "middle_metacarpal"),
            (16, "ring_metacarpal"),
            (19, "ring_distal"),
            (21, "little_metacarpal"),
            (25, "little_tip"),
        ];
        for (i, name) in expected {
            assert_eq!(HandJoint::ALL[i].name(), name);
            assert_eq!(HandJoint::ALL[i].index(), i);
        }
        assert_eq!(HandJoint::of_finger_joints(Finger::Ring).map(HandJoint::name), ["ring_proximal", "ring_intermediate", "ring_distal", "ring_tip"]);
        assert_eq!(HandJoint::of_finger_joints(Finger::Thumb).map(HandJoint::name), ["thumb_metacarpal", "thumb_proximal", "thumb_distal", "thumb_tip"]);
        assert_eq!(HandJoint::metacarpal_of(Finger::Little), Some(HandJoint::LittleMetacarpal));
        assert_eq!(HandJoint::LittleIntermediate.finger(), Some(Finger::Little));
        assert_eq!(HandJoint::Wrist.finger(), None);
    }

    #[test]
    fn room_axes_are_proper_rotations_and_z_up_becomes_y_up() {
        for axes in [RoomAxes::ZUp, RoomAxes::YUp] {
            let m = axes.to_openxr();
            assert!((m.transpose() * m).abs_diff_eq(DMat3::IDENTITY, 1e-15));
            assert_eq!(m.determinant(), 1.0);
        }
        let m = RoomAxes::ZUp.to_openxr();
        assert_eq!(m * DVec3::Z, DVec3::Y, "room up is OpenXR up");
        assert_eq!(m * DVec3::X, DVec3::X);
        assert_eq!(m * DVec3::Y, -DVec3::Z, "room +y (away) is OpenXR forward, −Z");
    }

    #[test]
    fn bone_axes_point_z_back_along_the_bone() {
        let m = bone_axes(DVec3::new(3.0, 0.0, 0.0), -DVec3::Y).unwrap();
        assert_eq!(m.z_axis, -DVec3::X);
        assert_eq!(m.x_axis, -DVec3::Y);
        assert!(m.y_axis.abs_diff_eq(DVec3::Z, 1e-15), "straight finger of a right hand: +Y is dorsal");
        assert!(bone_axes(DVec3::ZERO, DVec3::Y).is_none());
        assert!(bone_axes(DVec3::Y, DVec3::Y).is_none());
    }
}
