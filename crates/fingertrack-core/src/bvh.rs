//! A hand skeleton in BVH (Biovision Hierarchy) form, animated from tracked joints: the maths and
//! the text of `fingertrack export bvh` (no I/O).
//!
//! **Skeleton**: the root `hand` sits at the hand frame (origin index MCP) with position and
//! rotation channels; per calibrated finger a chain of three joints with the bone lengths of the
//! profile: long fingers `<finger>_mcp` → `_pip` → `_dip` → End Site (the finger tip), the thumb
//! `thumb_cmc` → `thumb_mcp` → `thumb_ip` → End Site. Offsets of the finger roots are the
//! profile's MCPs and CMC. Every joint's rotation channels are `Zrotation Xrotation Yrotation`
//! (R = Rz·Rx·Ry, applied to the child offsets, BVH's usual reading); the root also has
//! `Xposition Yposition Zposition` first.
//!
//! **Units and axes**: millimetres and degrees (set the importer's scale, e.g. 0.001 in Blender
//! for metres). The file is Y-up: room coordinates are turned by [`RoomAxes::to_openxr`] (a Z-up
//! room: file (x, y, z) = room (x, z, −y)). The rest pose is the flat hand, fingers straight along
//! their calibrated neutral directions, seen with the back of the hand up (+Y); the thumb straight
//! in its calibrated plane.
//!
//! **Per frame**: the hand pose is fitted (Horn) from the joints that are fixed in the hand (the
//! long fingers' MCPs, the thumb CMC) to their profile positions, so the root follows the hand
//! frame; each bone then points exactly from its joint to the next one, so the file reproduces the
//! joint positions of the result. The twist of a bone about itself follows the finger's bending
//! plane: a long finger's plane holds its calibrated up vector and the line to its joints; the
//! thumb's plane normal follows from its MCP or IP flexion angle (kept from the last frame while
//! the thumb is straight).
//!
//! **Gaps**: a finger without joints in a frame holds its last pose (the rest pose before its
//! first estimate); a hand not tracked, or with fewer than three fingers with joints (their MCPs
//! and CMC anchor the fit), holds its last root pose and its fingers (at the start of a take:
//! the rest pose at the file's origin). Every frame of the input is one frame of the file.

use crate::anatomy::Finger;
use crate::openxr::RoomAxes;
use crate::output::FingerResult;
use crate::profile::HandProfile;
use crate::rigid::RigidTransform;
use fingertrack_dtrack::write_fixed;
use glam::{DMat3, DVec3};

/// A frame's fit of the hand pose worse than this (RMS of the anchors, mm) suggests the result
/// was not tracked with this profile; such frames are counted. 1 mm: a result fits its own profile
/// to 0.001 mm (the JSONL's rounding), another hand's to 0.7–1.2 mm (docs/method.md "Constants").
pub const POOR_FIT_MM: f64 = 1.0;

/// Euler angles (radians) `(z, x, y)` with `m = Rz(z)·Rx(x)·Ry(y)`; x in [−π/2, π/2]. At the
/// gimbal lock (|x| = π/2) y is set to 0 and z takes the whole turn.
pub fn euler_zxy(m: DMat3) -> (f64, f64, f64) {
    // Rows/columns of Rz(a)·Rx(b)·Ry(c): m[col][row] in glam (x_axis = column 0).
    let m21 = m.y_axis.z; // row 2, column 1 = sin b
    let b = m21.clamp(-1.0, 1.0).asin();
    if m21.abs() < 1.0 - 1e-12 {
        let a = (-m.y_axis.x).atan2(m.y_axis.y); // −m01, m11
        let c = (-m.x_axis.z).atan2(m.z_axis.z); // −m20, m22
        (a, b, c)
    } else {
        let a = m.x_axis.y.atan2(m.x_axis.x); // m10, m00 (c = 0)
        (a, b, 0.0)
    }
}

/// `Rz(z)·Rx(x)·Ry(y)` (radians).
pub fn from_euler_zxy(z: f64, x: f64, y: f64) -> DMat3 {
    DMat3::from_rotation_z(z) * DMat3::from_rotation_x(x) * DMat3::from_rotation_y(y)
}

/// One finger chain of the skeleton (hand coordinates).
#[derive(Clone, Copy, Debug)]
struct Chain {
    finger: Finger,
    /// MCP or CMC.
    root: DVec3,
    /// Bone lengths root to tip (mm): the profile's geometry lengths (thumb metacarpal,
    /// proximal, distal; long finger proximal, middle, distal). Bone k runs from joint k to k + 1.
    lengths: [f64; 3],
    rest_direction: DVec3,
    rest_lateral: DVec3,
    /// Long fingers: calibrated up vector and neutral direction.
    up: DVec3,
    neutral: DVec3,
}

/// What the writer had to assume, for the summary.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BvhStats {
    pub frames: u64,
    /// Frames whose root pose was held (hand not tracked or fewer than three anchors).
    pub root_held: u64,
    /// Per finger (thumb … little): frames whose pose was held (no joints).
    pub finger_held: [u64; 5],
    /// Frames whose hand-pose fit was worse than [`POOR_FIT_MM`].
    pub poor_fit: u64,
    /// Worst hand-pose fit RMS seen (mm).
    pub worst_fit_mm: f64,
}

/// Builds the BVH of one hand frame by frame.
#[derive(Clone, Debug)]
pub struct BvhWriter {
    name: String,
    chains: Vec<Chain>,
    /// Room → file axes.
    axes: DMat3,
    /// Hand coordinates → skeleton (rest) coordinates: back of the hand up (+Y).
    rest: DMat3,
    // State, held across gaps.
    root: RigidTransform,
    bones: Vec<[DMat3; 3]>,
    lateral: Vec<DVec3>,
    motion: String,
    pub stats: BvhStats,
}

impl BvhWriter {
    /// The skeleton of a calibrated hand; `axes` says how the room's up axis maps to the file's +Y.
    pub fn new(hand: &HandProfile, axes: RoomAxes) -> BvhWriter {
        let mut chains = Vec::new();
        if let Some(t) = &hand.thumb {
            let n = t.geometry.plane_normal;
            let dir = (DVec3::X - n * n.dot(DVec3::X)).try_normalize().unwrap_or_else(|| n.any_orthonormal_vector());
            chains.push(Chain { finger: Finger::Thumb, root: t.geometry.cmc, lengths: t.geometry.lengths, rest_direction: dir, rest_lateral: n, up: DVec3::Z, neutral: dir });
        }
        for f in &hand.long_fingers {
            let g = &f.geometry;
            chains.push(Chain {
                finger: f.finger,
                root: g.mcp,
                lengths: g.lengths,
                rest_direction: g.neutral,
                rest_lateral: g.neutral.cross(g.up),
                up: g.up,
                neutral: g.neutral,
            });
        }
        let n = chains.len();
        BvhWriter {
            name: hand.name.clone(),
            lateral: chains.iter().map(|c| c.rest_lateral).collect(),
            chains,
            axes: axes.to_openxr(),
            rest: RoomAxes::ZUp.to_openxr(),
            root: RigidTransform::IDENTITY,
            bones: vec![[DMat3::IDENTITY; 3]; n],
            motion: String::new(),
            stats: BvhStats::default(),
        }
    }

    /// Joint names in channel order (root first).
    pub fn joint_names(&self) -> Vec<String> {
        let mut v = vec!["hand".to_string()];
        for c in &self.chains {
            let names: &[&str] = if c.finger == Finger::Thumb { &["cmc", "mcp", "ip"] } else { &["mcp", "pip", "dip"] };
            v.extend(names.iter().map(|j| format!("{}_{j}", c.finger.name())));
        }
        v
    }

    /// The fingers of the skeleton, in order.
    pub fn fingers(&self) -> Vec<Finger> {
        self.chains.iter().map(|c| c.finger).collect()
    }

    fn rest_frame(c: &Chain) -> DMat3 {
        frame(c.rest_direction, c.rest_lateral).unwrap_or(DMat3::IDENTITY)
    }

    /// Adds one frame. `fingers` are the hand's fingers (room coordinates) when the hand was
    /// tracked, `None` when it was not (the last pose is held).
    pub fn add_frame(&mut self, fingers: Option<&[FingerResult]>) {
        self.stats.frames += 1;
        let posed = fingers.and_then(|f| self.fit_root(f));
        match (posed, fingers) {
            (Some(root), Some(fingers)) => {
                self.root = root;
                for i in 0..self.chains.len() {
                    let c = self.chains[i];
                    match fingers.iter().find(|f| f.finger == c.finger && f.has_joints) {
                        Some(f) => self.pose_chain(i, f),
                        None => self.stats.finger_held[c.finger.index()] += 1,
                    }
                }
            }
            _ => {
                self.stats.root_held += 1;
                for c in &self.chains {
                    self.stats.finger_held[c.finger.index()] += 1;
                }
            }
        }
        self.write_motion_line();
    }

    fn fit_root(&mut self, fingers: &[FingerResult]) -> Option<RigidTransform> {
        let mut from = Vec::with_capacity(5);
        let mut to = Vec::with_capacity(5);
        for c in &self.chains {
            if let Some(f) = fingers.iter().find(|f| f.finger == c.finger && f.has_joints && f.joints[0].is_finite()) {
                from.push(c.root);
                to.push(f.joints[0]);
            }
        }
        let fit = fingertrack_fit::fit_rigid(&from, &to).ok()?;
        self.stats.worst_fit_mm = self.stats.worst_fit_mm.max(fit.rms);
        if fit.rms > POOR_FIT_MM {
            self.stats.poor_fit += 1;
        }
        Some(RigidTransform::new(fit.rotation, fit.translation))
    }

    /// The bending plane's normal (hand coordinates) from the finger's joints, or the last one.
    fn lateral_of(&self, i: usize, j: &[DVec3; 4], f: &FingerResult) -> DVec3 {
        let c = &self.chains[i];
        let last = self.lateral[i];
        if c.finger == Finger::Thumb {
            // Flexion turns a bone about −n: b_k × b_{k+1} = −sin(angle)·n.
            let a = f.angles_deg.thumb().unwrap_or_default();
            for (k, angle) in [(0, a.mcp), (1, a.ip)] {
                let s = angle.to_radians().sin();
                if s.abs() > 0.05 {
                    let (Some(a), Some(b)) = ((j[k + 1] - j[k]).try_normalize(), (j[k + 2] - j[k + 1]).try_normalize()) else { continue };
                    if let Some(n) = (-(a.cross(b)) / s).try_normalize() {
                        return n;
                    }
                }
            }
            last
        } else {
            let mut v = DVec3::ZERO;
            for p in &j[1..] {
                let l = *p - j[0];
                let perp = l - c.up * c.up.dot(l);
                v += if perp.dot(c.neutral) >= 0.0 { perp } else { -perp };
            }
            if v.length() < 1.0 {
                return last;
            }
            v.normalize().cross(c.up).try_normalize().unwrap_or(last)
        }
    }

    fn pose_chain(&mut self, i: usize, f: &FingerResult) {
        let j = f.joints.map(|p| self.root.inverse_transform_point(p));
        let lateral = self.lateral_of(i, &j, f);
        self.lateral[i] = lateral;
        let rest_t = Self::rest_frame(&self.chains[i]).transpose();
        for k in 0..3 {
            if let Some(m) = frame(j[k + 1] - j[k], lateral) {
                self.bones[i][k] = m * rest_t;
            }
        }
    }

    fn write_motion_line(&mut self) {
        let mut line: Vec<u8> = Vec::with_capacity(512);
        let pos = self.axes * self.root.translation;
        let root_rot = self.axes * self.root.rotation * self.rest.transpose();
        for v in pos.to_array() {
            write_fixed(&mut line, v, 4);
            line.push(b' ');
        }
        write_euler(&mut line, root_rot);
        for bones in &self.bones {
            let mut parent = DMat3::IDENTITY;
            for g in bones {
                line.push(b' ');
                let local = self.rest * (parent.transpose() * *g) * self.rest.transpose();
                write_euler(&mut line, local);
                parent = *g;
            }
        }
        line.push(b'\n');
        self.motion.push_str(&String::from_utf8_lossy(&line));
    }

    /// The whole file: the hierarchy, `Frames:`, `Frame Time:` and the motion lines so far.
    pub fn finish(&self, frame_time_s: f64) -> String {
        let mut s = String::with_capacity(self.motion.len() + 4096);
        s.push_str("HIERARCHY\nROOT hand\n{\n\tOFFSET 0.0000 0.0000 0.0000\n");
        s.push_str("\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
        let names = self.joint_names();
        for (ci, c) in self.chains.iter().enumerate() {
            let offsets = [c.root, c.rest_direction * c.lengths[0], c.rest_direction * c.lengths[1]];
            for (k, offset) in offsets.iter().enumerate() {
                let tabs = "\t".repeat(k + 1);
                s.push_str(&format!("{tabs}JOINT {}\n{tabs}{{\n", names[1 + 3 * ci + k]));
                s.push_str(&format!("{tabs}\tOFFSET {}\n", vec3_text(self.rest * *offset)));
                s.push_str(&format!("{tabs}\tCHANNELS 3 Zrotation Xrotation Yrotation\n"));
            }
            s.push_str(&format!("\t\t\t\tEnd Site\n\t\t\t\t{{\n\t\t\t\t\tOFFSET {}\n\t\t\t\t}}\n", vec3_text(self.rest * c.rest_direction * c.lengths[2])));
            for k in (0..3).rev() {
                s.push_str(&format!("{}}}\n", "\t".repeat(k + 1)));
            }
        }
        s.push_str("}\nMOTION\n");
        s.push_str(&format!("Frames: {}\n", self.stats.frames));
        let mut t = Vec::new();
        write_fixed(&mut t, frame_time_s, 7);
        s.push_str(&format!("Frame Time: {}\n", String::from_utf8_lossy(&t)));
        s.push_str(&self.motion);
        s
    }

    /// The hand's name (from the profile).
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// A bone frame: x along the bone, y the lateral axis made perpendicular, z = x × y.
fn frame(bone: DVec3, lateral: DVec3) -> Option<DMat3> {
    let x = bone.try_normalize()?;
    let y = (lateral - x * x.dot(lateral)).try_normalize()?;
    Some(DMat3::from_cols(x, y, x.cross(y)))
}

fn vec3_text(v: DVec3) -> String {
    let mut b = Vec::new();
    for (i, c) in v.to_array().into_iter().enumerate() {
        if i > 0 {
            b.push(b' ');
        }
        write_fixed(&mut b, c, 4);
    }
    String::from_utf8_lossy(&b).into_owned()
}

fn write_euler(out: &mut Vec<u8>, m: DMat3) {
    let (z, x, y) = euler_zxy(m);
    write_fixed(out, z.to_degrees(), 6);
    out.push(b' ');
    write_fixed(out, x.to_degrees(), 6);
    out.push(b' ');
    write_fixed(out, y.to_degrees(), 6);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn euler_zxy_of_single_turns() {
        let (z, x, y) = euler_zxy(DMat3::from_rotation_z(0.3));
        assert!((z - 0.3).abs() < 1e-12 && x.abs() < 1e-12 && y.abs() < 1e-12);
        let (z, x, y) = euler_zxy(DMat3::from_rotation_x(-0.7));
        assert!(z.abs() < 1e-12 && (x + 0.7).abs() < 1e-12 && y.abs() < 1e-12);
        let (z, x, y) = euler_zxy(DMat3::from_rotation_y(2.5));
        assert!(z.abs() < 1e-12 && x.abs() < 1e-12 && (y - 2.5).abs() < 1e-12);
        // Gimbal lock: x = +90°, the rebuild is still exact.
        let m = from_euler_zxy(0.4, std::f64::consts::FRAC_PI_2, 0.9);
        let (z, x, y) = euler_zxy(m);
        assert!(from_euler_zxy(z, x, y).abs_diff_eq(m, 1e-9), "{z} {x} {y}");
    }

    proptest! {
        #[test]
        fn euler_zxy_rebuilds_any_rotation(a in -3.1f64..3.1, b in -1.57f64..1.57, c in -3.1f64..3.1) {
            let m = from_euler_zxy(a, b, c);
            let (z, x, y) = euler_zxy(m);
            prop_assert!(from_euler_zxy(z, x, y).abs_diff_eq(m, 1e-9));
            prop_assert!((x - b).abs() < 1e-9);
        }
    }
}
