//! The DTrack `gl` form of a result (docs/clients.md).
//!
//! DTrack's hand frame has the same origin (index MCP) and x axis as ours, with y toward the
//! little finger; for a right hand its z points to the palm. So a right hand's DTrack frame is
//! ours turned 180° about x, (x, −y, −z); a left hand's is ours unchanged (its y already points to
//! the little finger and z to the back of the hand).
//!
//! Each finger is sent as the centre of its finger-tip sphere (the finger end moved back along the
//! outer phalanx by the tip radius r), the outer phalanx's orientation (x along the phalanx toward
//! the tip, z normal to the nail pointing away from it, i.e. palmar, y = z × x), r, and the chain
//! lengths and angles from the tip back: Lo (DIP to the sphere centre), the DIP angle, Lm, the PIP
//! angle, Li, with negative angles meaning flexion. For the thumb the chain is distal, proximal,
//! metacarpal with the IP and MCP angles.
//!
//! Rebuild rule (what DTrack clients do, made exact here): start at the sphere centre with the
//! outer frame F; step back along −F·x by Lo to the DIP; the middle phalanx's frame is
//! M = F·R_y(−a_om); step back along −M·x by Lm to the PIP; P = M·R_y(−a_mi); step back by Li to
//! the MCP. Equivalently, going from root to tip, each phalanx is its parent rotated about its own
//! y axis by the (negative-for-flexion) joint angle. See [`rebuild_finger`].

use crate::anatomy::{Finger, Side};
use crate::output::{FingerResult, HandResult};
use fingertrack_dtrack::{GlFinger, GlHand};
use glam::{DMat3, DVec3};

/// Our hand frame → DTrack's hand frame (as a rotation applied to our coordinates).
pub fn dtrack_hand_axes(side: Side) -> DMat3 {
    match side {
        Side::Right => DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0)),
        Side::Left => DMat3::IDENTITY,
    }
}

/// Number of fingers a `gl` hand carries for these tracked fingers: 3 for exactly thumb, index,
/// middle; otherwise 5 (fingers not tracked are sent as zero-length fingers at the origin).
pub fn finger_count(fingers: impl IntoIterator<Item = Finger>) -> u8 {
    if fingers.into_iter().eq([Finger::Thumb, Finger::Index, Finger::Middle]) { 3 } else { 5 }
}

fn gl_finger(f: &FingerResult, d: DMat3) -> GlFinger {
    if !f.has_joints {
        return GlFinger { rotation: DMat3::IDENTITY.to_cols_array(), ..GlFinger::default() };
    }
    let r = f.tip_radius.min(f.lengths[2] * 0.9).max(0.0);
    let along = f.outer_frame.x_axis;
    let centre = f.tip_hand - along * r;
    let rot = d * f.outer_frame;
    let [l0, l1, l2] = f.lengths;
    let (outer, middle, inner, a_om, a_mi) = match f.finger {
        // lengths: metacarpal, proximal, distal; angles: mcp, ip
        Finger::Thumb => (l2 - r, l1, l0, -f.angles_deg[1], -f.angles_deg[0]),
        // lengths: proximal, middle, distal; angles: mcp_flexion, mcp_abduction, pip, dip
        _ => (l2 - r, l1, l0, -f.angles_deg[3], -f.angles_deg[2]),
    };
    GlFinger {
        tip: (d * centre).to_array(),
        rotation: rot.to_cols_array(),
        radius: r,
        outer,
        angle_outer_middle: a_om,
        middle,
        angle_middle_inner: a_mi,
        inner,
    }
}

/// The hand's `qu` field: the mean confidence of its fingers, in [0, 1] (DTrack leaves the
/// field unused; clients only test qu < 0, which a tracked hand never gives).
pub fn hand_quality(hand: &HandResult) -> f64 {
    let n = hand.fingers.len();
    if n == 0 {
        return 0.0;
    }
    (hand.fingers.iter().map(|f| f.confidence.clamp(0.0, 1.0)).sum::<f64>() / n as f64).clamp(0.0, 1.0)
}

/// The `gl` hand for a tracked hand result.
pub fn gl_hand(hand: &HandResult) -> GlHand {
    let d = dtrack_hand_axes(hand.side);
    let nf = finger_count(hand.fingers.iter().map(|f| f.finger));
    let mut fingers = [GlFinger { rotation: DMat3::IDENTITY.to_cols_array(), ..GlFinger::default() }; 5];
    for f in &hand.fingers {
        let slot = f.finger.index();
        if slot < nf as usize {
            fingers[slot] = gl_finger(f, d);
        }
    }
    let rotation = hand.hand_pose.rotation * d.transpose();
    GlHand {
        id: hand.id,
        quality: hand_quality(hand),
        right: hand.side == Side::Right,
        finger_count: nf,
        position: hand.hand_pose.translation.to_array(),
        rotation: rotation.to_cols_array(),
        fingers,
    }
}

fn rot_y(angle_deg: f64) -> DMat3 {
    DMat3::from_rotation_y(angle_deg.to_radians())
}

/// Rebuilds a finger's joints from its `gl` fields by the rule above, in DTrack hand coordinates:
/// `[root (MCP or CMC), PIP (thumb MCP), DIP (thumb IP), sphere centre]`.
pub fn rebuild_finger(f: &GlFinger) -> [DVec3; 4] {
    let centre = DVec3::from_array(f.tip);
    let outer = DMat3::from_cols_array(&f.rotation);
    let dip = centre - outer.x_axis * f.outer;
    let middle = outer * rot_y(-f.angle_outer_middle);
    let pip = dip - middle.x_axis * f.middle;
    let inner = middle * rot_y(-f.angle_middle_inner);
    let root = pip - inner.x_axis * f.inner;
    [root, pip, dip, centre]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::Coupling;
    use crate::long_finger::{self, LongFingerAngles, LongFingerGeometry};
    use crate::output::FingerState;
    use crate::rigid::Rigid;
    use crate::thumb::{self, ThumbConfiguration, ThumbGeometry};

    fn long_result(side: Side, angles: LongFingerAngles) -> (FingerResult, long_finger::LongFingerPose) {
        let g = LongFingerGeometry::new(DVec3::new(0.0, 0.0, 0.0), DVec3::Z, DVec3::X, side.thumbward_sign(), [45.0, 28.0, 17.0], 6.0);
        let p = long_finger::forward(&g, &angles);
        let r = FingerResult {
            finger: Finger::Index,
            state: FingerState::Measured,
            has_joints: true,
            joints: [p.mcp, p.pip, p.dip, p.tip],
            angles_deg: [angles.mcp_flexion.to_degrees(), angles.mcp_abduction.to_degrees(), angles.pip.to_degrees(), angles.dip.to_degrees()],
            lengths: g.lengths,
            confidence: 1.0,
            outer_frame: DMat3::from_cols(p.outer_direction, p.outer_palmar.cross(p.outer_direction), p.outer_palmar),
            tip_hand: p.tip,
            tip_radius: 8.0,
        };
        (r, p)
    }

    #[test]
    fn rebuild_gives_the_joints_back_for_long_fingers_of_both_hands() {
        for side in [Side::Right, Side::Left] {
            for (flex, abd, dip) in [(0.0, 0.0, 0.0), (0.4, 0.1, 0.3), (1.2, -0.2, 0.9), (-0.3, 0.05, 0.1)] {
                let pip = long_finger::coupled_pip(
                    &LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, 1.0, [45.0, 28.0, 17.0], 6.0),
                    &Coupling::Paper,
                    dip,
                );
                let (r, p) = long_result(side, LongFingerAngles { mcp_flexion: flex, mcp_abduction: abd, pip, dip });
                let d = dtrack_hand_axes(side);
                let gl = gl_finger(&r, d);
                let joints = rebuild_finger(&gl);
                let expect = [p.mcp, p.pip, p.dip, p.tip - p.outer_direction * 8.0];
                for (a, b) in joints.iter().zip(expect) {
                    assert!((*a - d * b).length() < 1e-9, "{side}: {a} vs {}", d * b);
                }
                // Negative = flexion.
                assert!(gl.angle_outer_middle <= 0.0 && gl.angle_middle_inner <= 0.0);
                assert!((gl.outer - 9.0).abs() < 1e-12 && gl.middle == 28.0 && gl.inner == 45.0 && gl.radius == 8.0);
            }
        }
    }

    #[test]
    fn right_hand_frame_has_z_to_the_palm() {
        // The straight right index: finger frame z (away from the nail) is palmar = our −z,
        // DTrack's +z for a right hand; y toward the little finger = our −y = DTrack +y.
        let (r, _) = long_result(Side::Right, LongFingerAngles::default());
        let gl = gl_finger(&r, dtrack_hand_axes(Side::Right));
        let rot = DMat3::from_cols_array(&gl.rotation);
        assert!(rot.abs_diff_eq(DMat3::IDENTITY, 1e-12), "{rot}");
        let hand = HandResult {
            name: "r".into(),
            side: Side::Right,
            id: 0,
            tracked: true,
            hand_pose: Rigid::new(DMat3::IDENTITY, DVec3::new(1.0, 2.0, 3.0)),
            fingers: vec![r],
        };
        let g = gl_hand(&hand);
        assert_eq!(g.quality, 1.0);
        let mut half = hand.clone();
        half.fingers.push(FingerResult { confidence: 0.0, ..half.fingers[0] });
        half.fingers.push(FingerResult { confidence: 0.5, ..half.fingers[0] });
        assert!((gl_hand(&half).quality - 0.5).abs() < 1e-12, "mean of 1, 0 and 0.5");
        assert_eq!(g.finger_count, 5);
        assert!(g.right);
        // Our z (dorsal) in the room is DTrack's −z.
        assert_eq!(g.rotation, [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]);
        assert_eq!(finger_count([Finger::Thumb, Finger::Index, Finger::Middle]), 3);
    }

    #[test]
    fn rebuild_gives_the_joints_back_for_the_thumb() {
        let g = ThumbGeometry { cmc: DVec3::new(-45.0, 28.0, -20.0), lengths: [40.0, 40.0, 25.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::Z };
        for (mcp, ip) in [(0.0, 0.0), (0.5, 0.7), (0.2, -0.2)] {
            let cfg = ThumbConfiguration { plane_normal: DVec3::new(0.3, -0.5, 0.8).normalize(), metacarpal_direction: DVec3::new(0.8, 0.5, 0.0), mcp, ip };
            let p = thumb::forward(&g, &cfg);
            let palmar = -p.nail_direction;
            let r = FingerResult {
                finger: Finger::Thumb,
                state: FingerState::Measured,
                has_joints: true,
                joints: [p.cmc, p.mcp, p.ip, p.tip],
                angles_deg: [mcp.to_degrees(), ip.to_degrees(), 0.0, 0.0],
                lengths: g.lengths,
                confidence: 1.0,
                outer_frame: DMat3::from_cols(p.outer_direction, palmar.cross(p.outer_direction), palmar),
                tip_hand: p.tip,
                tip_radius: 10.0,
            };
            for side in [Side::Left, Side::Right] {
                let d = dtrack_hand_axes(side);
                let joints = rebuild_finger(&gl_finger(&r, d));
                let expect = [p.cmc, p.mcp, p.ip, p.tip - p.outer_direction * 10.0];
                for (a, b) in joints.iter().zip(expect) {
                    assert!((*a - d * b).length() < 1e-9, "{a} vs {}", d * b);
                }
            }
        }
    }
}
