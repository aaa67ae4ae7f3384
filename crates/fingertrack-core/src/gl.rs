//! The DTrack `gl` form of a result (the format and what clients do with it: docs/clients.md).
//!
//! DTrack's hand frame has the same origin (index MCP) and x axis as ours, with y toward the
//! little finger; for a right hand its z points to the palm. So a right hand's DTrack frame is
//! ours turned 180° about x, (x, −y, −z); a left hand's is ours unchanged (its y already points to
//! the little finger and z to the back of the hand).
//!
//! Each finger is sent as the centre of its finger-tip sphere (the finger end moved back along the
//! outer phalanx by the tip radius r), the outer phalanx's orientation in DTrack's finger frame,
//! r, and the chain lengths and angles from the tip back: Lo (DIP to the sphere centre), the DIP
//! angle, Lm, the PIP angle, Li, with negative angles meaning flexion. For the thumb the chain is
//! distal, proximal, metacarpal with the IP and MCP angles.
//!
//! DTrack's finger frame (the DTrack2 manual's technical appendix): origin at the tip-sphere
//! centre, x along the outer phalanx toward the tip, z normal to the nail pointing out of it
//! (dorsal), y = z × x. Our [`FingerResult::outer_frame`] has z palmar, so the frame sent is ours
//! turned 180° about its own x: (x, −y, −z). A straight finger of a right hand thus has the
//! frame (hand x, −hand y, −hand z) in DTrack's right-hand frame; that of a left hand the left
//! hand frame itself.
//!
//! Rebuild rule (A.R.T.'s DTrackSDK finger-tracking example, reproduced here from its
//! description): start at the sphere centre with the outer frame F; the DIP is
//! centre − Lo·F·x; the middle phalanx's frame is M = F·R_y(a_om) with R_y the ordinary
//! right-handed rotation about y; the PIP is DIP − Lm·M·x; the inner phalanx's frame is
//! I = M·R_y(a_mi); the root is PIP − Li·I·x. With z dorsal, a negative (flexion) angle turns each
//! phalanx toward the back of the hand relative to the one distal to it. See [`rebuild_finger`].

use crate::anatomy::{Finger, Side};
use crate::output::{FingerAngles, FingerLengths, FingerResult, HandResult};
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

/// Our outer-phalanx frame (z palmar) → DTrack's finger frame (z dorsal): the 180° turn about x.
const NAIL_UP: DMat3 = DMat3::from_cols(DVec3::X, DVec3::NEG_Y, DVec3::NEG_Z);

/// The `gl` finger of a finger with no estimate: zero lengths and radius at the hand origin, in
/// the frame of a straight finger (all four rebuilt points at the origin).
fn no_finger(d: DMat3) -> GlFinger {
    // A straight finger's outer frame (ours) is NAIL_UP itself, and NAIL_UP · NAIL_UP = I.
    GlFinger { rotation: d.to_cols_array(), ..GlFinger::default() }
}

/// Whether a finger result carries a pose `gl` can send: an estimate of this frame
/// (`has_joints`), or, for a lost finger, the last estimate the tracker holds (its lengths set).
fn has_pose(f: &FingerResult) -> bool {
    f.has_joints || f.lengths.named().all(|(_, l)| l > 0.0) && f.outer_frame.is_finite() && f.tip_hand.is_finite()
}

fn gl_finger(f: &FingerResult, d: DMat3) -> GlFinger {
    if !has_pose(f) {
        return no_finger(d);
    }
    let r = f.tip_radius.min(f.lengths.distal() * 0.9).max(0.0);
    let along = f.outer_frame.x_axis;
    let centre = f.tip_hand - along * r;
    let rot = d * f.outer_frame * NAIL_UP;
    let (outer, middle, inner) = match f.lengths {
        FingerLengths::Thumb(l) => (l.distal - r, l.proximal, l.metacarpal),
        FingerLengths::LongFinger(l) => (l.distal - r, l.middle, l.proximal),
    };
    let (a_om, a_mi) = match f.angles_deg {
        FingerAngles::Thumb(a) => (-a.ip, -a.mcp),
        FingerAngles::LongFinger(a) => (-a.dip, -a.pip),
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

/// The lowest `qu` of a tracked hand (one unit of the 3 decimals sent).
pub const TRACKED_QUALITY_FLOOR: f64 = 0.001;

/// The hand's `qu` field: the mean confidence of its fingers, at least
/// [`TRACKED_QUALITY_FLOOR`], at most 1. DTrack leaves the field unused; the DTrackSDKs take
/// qu ≥ 0 as tracked, and A.R.T.'s Unreal plugin drops bodies with qu ≤ 0, so a tracked hand
/// whose fingers are all lost still sends a positive qu.
pub fn hand_quality(hand: &HandResult) -> f64 {
    let n = hand.fingers.len().max(1);
    let mean = hand.fingers.iter().map(|f| f.confidence.clamp(0.0, 1.0)).sum::<f64>() / n as f64;
    mean.clamp(TRACKED_QUALITY_FLOOR, 1.0)
}

/// The `gl` hand for a tracked hand result.
pub fn gl_hand(hand: &HandResult) -> GlHand {
    let d = dtrack_hand_axes(hand.side);
    let nf = finger_count(hand.fingers.iter().map(|f| f.finger));
    let mut fingers = [no_finger(d); 5];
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

/// Rebuilds a finger's joints from its `gl` fields by the clients' rule (module docs), in DTrack
/// hand coordinates: `[root (MCP or CMC), PIP (thumb MCP), DIP (thumb IP), sphere centre]`.
pub fn rebuild_finger(f: &GlFinger) -> [DVec3; 4] {
    let centre = DVec3::from_array(f.tip);
    let outer = DMat3::from_cols_array(&f.rotation);
    let dip = centre - outer.x_axis * f.outer;
    let middle = outer * rot_y(f.angle_outer_middle);
    let pip = dip - middle.x_axis * f.middle;
    let inner = middle * rot_y(f.angle_middle_inner);
    let root = pip - inner.x_axis * f.inner;
    [root, pip, dip, centre]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::Coupling;
    use crate::long_finger::{self, LongFingerAngles, LongFingerGeometry};
    use crate::output::{FingerState, ThumbDegrees};
    use crate::rigid::RigidTransform;
    use crate::thumb::{self, ThumbAngles, ThumbGeometry};

    fn geometry(side: Side, lengths: [f64; 3]) -> LongFingerGeometry {
        LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, side.thumbward_sign(), lengths, 6.0)
    }

    fn long_result(side: Side, lengths: [f64; 3], radius: f64, angles: LongFingerAngles) -> (FingerResult, long_finger::LongFingerPose) {
        let g = geometry(side, lengths);
        let p = long_finger::forward(&g, &angles);
        let r = FingerResult {
            finger: Finger::Index,
            state: FingerState::Measured,
            has_joints: true,
            joints: [p.mcp, p.pip, p.dip, p.tip],
            angles_deg: FingerAngles::LongFinger(angles.to_degrees()),
            anatomical_deg: FingerAngles::zero(Finger::Index),
            lengths: FingerLengths::LongFinger(g.lengths.into()),
            confidence: 1.0,
            outer_frame: DMat3::from_cols(p.outer_direction, p.outer_palmar.cross(p.outer_direction), p.outer_palmar),
            tip_hand: p.tip,
            tip_radius: radius,
        };
        (r, p)
    }

    fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).length() < tol
    }

    /// The rotation about y the clients use (A.R.T.'s sample maths: cos on the diagonal, +sin in
    /// row 0 column 2, −sin in row 2 column 0): a positive angle turns x toward −z.
    #[test]
    fn rotation_about_y_is_the_clients() {
        let r = rot_y(30.0);
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        assert!(r.abs_diff_eq(DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(s, 0.0, c)), 1e-15), "{r}");
    }

    /// The DTrack2 manual's own `gl` example (technical appendix, "Fingertracking"): a right hand
    /// whose index finger is sent as `[36.4 -12.8 56.0][-0.4019 -0.0429 0.9147 -0.1640 -0.9794
    /// -0.1180 0.9009 -0.1975 0.3865][9.2 18.2 -24.5 27.6 -73.2 46.0]`. The clients' rule rebuilds
    /// its root to the hand origin (the index MCP) within the example's print precision (one
    /// decimal, four in the rotation); the opposite turn (R_y(−angle)) puts it 50 mm away.
    #[test]
    fn the_manuals_example_index_rebuilds_to_the_hand_origin() {
        let index = GlFinger {
            tip: [36.4, -12.8, 56.0],
            rotation: [-0.4019, -0.0429, 0.9147, -0.1640, -0.9794, -0.1180, 0.9009, -0.1975, 0.3865],
            radius: 9.2,
            outer: 18.2,
            angle_outer_middle: -24.5,
            middle: 27.6,
            angle_middle_inner: -73.2,
            inner: 46.0,
        };
        let [root, pip, dip, centre] = rebuild_finger(&index);
        eprintln!("manual example: index root rebuilt at {root} ({:.3} mm from the origin)", root.length());
        assert!(root.length() < 0.15, "index root {root} (must be the hand origin)");
        assert_eq!(centre, DVec3::new(36.4, -12.8, 56.0));
        assert!(close(dip, centre - 18.2 * DVec3::new(-0.4019, -0.0429, 0.9147), 1e-12));
        // The example's rotation has four decimals, so it is orthonormal to about 1e-4.
        assert!(((pip - dip).length() - 27.6).abs() < 0.01 && ((root - pip).length() - 46.0).abs() < 0.01);
        // The rule with the angle's sign turned does not give the origin.
        let wrong = GlFinger { angle_outer_middle: 24.5, angle_middle_inner: 73.2, ..index };
        assert!(rebuild_finger(&wrong)[0].length() > 40.0);
    }

    /// A planar flexed right index with the manual example's angles (DIP −24.5°, PIP −73.2°),
    /// lengths (18.2, 27.6, 46.0) and radius (9.2), its outer phalanx 65° toward the palm: DTrack's
    /// finger frame has the outer rotation columns x = (0.423, 0, 0.906), y = (0, −1, 0),
    /// z = (0.906, 0, −0.423) (x toward the palm, +z in a right hand's frame; z out of the nail).
    /// Our writer, given the index in that pose (MCP 65° − 97.7° = −32.7°), sends those numbers,
    /// and the clients' rule rebuilds the root to the hand origin.
    #[test]
    fn our_writer_sends_the_manuals_flexed_right_index() {
        let angles = LongFingerAngles { mcp_flexion: (-32.7f64).to_radians(), mcp_abduction: 0.0, pip: 73.2f64.to_radians(), dip: 24.5f64.to_radians() };
        let (r, _) = long_result(Side::Right, [46.0, 27.6, 18.2 + 9.2], 9.2, angles);
        let g = gl_finger(&r, dtrack_hand_axes(Side::Right));
        let rot = DMat3::from_cols_array(&g.rotation);
        let expect = DMat3::from_cols(DVec3::new(0.423, 0.0, 0.906), DVec3::new(0.0, -1.0, 0.0), DVec3::new(0.906, 0.0, -0.423));
        assert!(rot.abs_diff_eq(expect, 1e-3), "outer rotation {rot}");
        assert!((g.angle_outer_middle + 24.5).abs() < 1e-9 && (g.angle_middle_inner + 73.2).abs() < 1e-9, "{g:?}");
        assert!((g.radius - 9.2).abs() < 1e-12 && (g.outer - 18.2).abs() < 1e-9 && g.middle == 27.6 && g.inner == 46.0);
        let [root, ..] = rebuild_finger(&g);
        assert!(root.length() < 1e-9, "index root {root}");
    }

    /// A straight finger: for a right hand the finger frame is the hand frame turned 180° about x
    /// (z out of the nail = −hand z, the back of the hand); for a left hand it is the hand frame
    /// itself (the left hand's z already points to the back of the hand). In both, finger z is
    /// the nail's outward normal.
    #[test]
    fn a_straight_finger_has_z_out_of_the_nail_for_both_hands() {
        let (right, _) = long_result(Side::Right, [45.0, 28.0, 17.0], 8.0, LongFingerAngles::default());
        let g = gl_finger(&right, dtrack_hand_axes(Side::Right));
        assert!(DMat3::from_cols_array(&g.rotation).abs_diff_eq(DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0)), 1e-12));
        let (left, _) = long_result(Side::Left, [45.0, 28.0, 17.0], 8.0, LongFingerAngles::default());
        let g = gl_finger(&left, dtrack_hand_axes(Side::Left));
        assert!(DMat3::from_cols_array(&g.rotation).abs_diff_eq(DMat3::IDENTITY, 1e-12));
        for side in [Side::Right, Side::Left] {
            let (r, p) = long_result(side, [45.0, 28.0, 17.0], 8.0, LongFingerAngles { mcp_flexion: 0.5, mcp_abduction: 0.1, pip: 0.8, dip: 0.4 });
            let d = dtrack_hand_axes(side);
            let g = gl_finger(&r, d);
            let rot = DMat3::from_cols_array(&g.rotation);
            // z = the nail's outward normal = −palmar; x along the outer phalanx; right-handed.
            assert!(close(rot.z_axis, d * -p.outer_palmar, 1e-12) && close(rot.x_axis, d * p.outer_direction, 1e-12));
            assert!((rot.determinant() - 1.0).abs() < 1e-12);
            // The little finger's side is DTrack's +y for both hands; the palm is +z for a right
            // hand, −z for a left one: a flexed finger's tip lies on the palm's side.
            let palm_z = if side == Side::Right { 1.0 } else { -1.0 };
            assert!(g.tip[2] * palm_z > 0.0, "{side}: tip {:?}", g.tip);
        }
    }

    #[test]
    fn rebuild_gives_the_joints_back_for_long_fingers_of_both_hands() {
        for side in [Side::Right, Side::Left] {
            for (flex, abd, dip) in [(0.0, 0.0, 0.0), (0.4, 0.1, 0.3), (1.2, -0.2, 0.9), (-0.3, 0.05, 0.1)] {
                let pip = long_finger::coupled_pip(&geometry(Side::Right, [45.0, 28.0, 17.0]), &Coupling::Paper, dip);
                let (r, p) = long_result(side, [45.0, 28.0, 17.0], 8.0, LongFingerAngles { mcp_flexion: flex, mcp_abduction: abd, pip, dip });
                let d = dtrack_hand_axes(side);
                let gl = gl_finger(&r, d);
                let joints = rebuild_finger(&gl);
                let expect = [p.mcp, p.pip, p.dip, p.tip - p.outer_direction * 8.0];
                for (a, b) in joints.iter().zip(expect) {
                    assert!((*a - d * b).length() < 1e-9, "{side}: {a} vs {}", d * b);
                }
                // The index root is the hand origin; negative = flexion.
                assert!(joints[0].length() < 1e-9);
                assert!(gl.angle_outer_middle <= 0.0 && gl.angle_middle_inner <= 0.0);
                assert!((gl.outer - 9.0).abs() < 1e-12 && gl.middle == 28.0 && gl.inner == 45.0 && gl.radius == 8.0);
            }
        }
    }

    #[test]
    fn hand_fields_quality_and_finger_count() {
        let (r, _) = long_result(Side::Right, [45.0, 28.0, 17.0], 8.0, LongFingerAngles::default());
        let hand = HandResult {
            name: "r".into(),
            side: Side::Right,
            id: 0,
            tracked: true,
            hand_pose: RigidTransform::new(DMat3::IDENTITY, DVec3::new(1.0, 2.0, 3.0)),
            fingers: vec![r],
            angles_zero: crate::angles::AnglesZero::FlatHand,
        };
        let g = gl_hand(&hand);
        assert_eq!(g.quality, 1.0);
        let mut half = hand.clone();
        half.fingers.push(FingerResult { confidence: 0.0, ..half.fingers[0] });
        half.fingers.push(FingerResult { confidence: 0.5, ..half.fingers[0] });
        assert!((gl_hand(&half).quality - 0.5).abs() < 1e-12, "mean of 1, 0 and 0.5");
        // Every finger lost, or none: still a tracked hand (qu > 0), as clients testing qu > 0 need.
        let mut lost = hand.clone();
        lost.fingers[0].confidence = 0.0;
        assert_eq!(gl_hand(&lost).quality, TRACKED_QUALITY_FLOOR);
        lost.fingers.clear();
        assert_eq!(gl_hand(&lost).quality, TRACKED_QUALITY_FLOOR);
        assert_eq!(g.finger_count, 5);
        assert!(g.right);
        // The right hand's DTrack frame: our z (dorsal) in the room is DTrack's −z (z to the palm).
        assert_eq!(g.rotation, [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]);
        assert_eq!(finger_count([Finger::Thumb, Finger::Index, Finger::Middle]), 3);
        // Fingers the device lacks: zero lengths at the origin in a straight finger's frame.
        let thumb = g.fingers[Finger::Thumb.index()];
        assert_eq!((thumb.tip, thumb.radius, thumb.outer, thumb.middle, thumb.inner), ([0.0; 3], 0.0, 0.0, 0.0, 0.0));
        assert_eq!(thumb.rotation, [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]);
    }

    /// A lost finger (no estimate in this frame) is sent as the last estimate the tracker holds;
    /// a finger never estimated as a zero-length finger at the hand origin.
    #[test]
    fn a_lost_finger_is_sent_as_its_last_estimate() {
        let (r, p) = long_result(Side::Left, [45.0, 28.0, 17.0], 8.0, LongFingerAngles { mcp_flexion: 0.3, mcp_abduction: 0.0, pip: 0.5, dip: 0.3 });
        let lost = FingerResult { state: FingerState::Lost, has_joints: false, confidence: 0.0, ..r };
        let g = gl_finger(&lost, DMat3::IDENTITY);
        assert_eq!(g, gl_finger(&r, DMat3::IDENTITY));
        assert!(close(rebuild_finger(&g)[1], p.pip, 1e-9));
        let never = FingerResult::empty(Finger::Index);
        let g = gl_finger(&never, DMat3::IDENTITY);
        assert_eq!((g.outer, g.middle, g.inner, g.radius, g.tip), (0.0, 0.0, 0.0, 0.0, [0.0; 3]));
        assert!(rebuild_finger(&g).iter().all(|j| *j == DVec3::ZERO));
    }

    #[test]
    fn rebuild_gives_the_joints_back_for_the_thumb() {
        let g = ThumbGeometry { cmc: DVec3::new(-45.0, 28.0, -20.0), lengths: [40.0, 40.0, 25.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::Z, ip_twist: 0.0 };
        for (mcp, ip) in [(0.0, 0.0), (0.5, 0.7), (0.2, -0.2)] {
            let cfg = ThumbAngles { plane_normal: DVec3::new(0.3, -0.5, 0.8).normalize(), metacarpal_direction: DVec3::new(0.8, 0.5, 0.0), mcp, ip };
            let p = thumb::forward(&g, &cfg);
            let palmar = -p.nail_direction;
            let r = FingerResult {
                finger: Finger::Thumb,
                state: FingerState::Measured,
                has_joints: true,
                joints: [p.cmc, p.mcp, p.ip, p.tip],
                angles_deg: FingerAngles::Thumb(ThumbDegrees { mcp: mcp.to_degrees(), ip: ip.to_degrees() }),
                anatomical_deg: FingerAngles::zero(Finger::Thumb),
                lengths: FingerLengths::Thumb(g.lengths.into()),
                confidence: 1.0,
                outer_frame: DMat3::from_cols(p.outer_direction, palmar.cross(p.outer_direction), palmar),
                tip_hand: p.tip,
                tip_radius: 10.0,
            };
            for side in [Side::Left, Side::Right] {
                let d = dtrack_hand_axes(side);
                let gl = gl_finger(&r, d);
                // z out of the nail.
                assert!(close(DMat3::from_cols_array(&gl.rotation).z_axis, d * p.nail_direction, 1e-9));
                let joints = rebuild_finger(&gl);
                let expect = [p.cmc, p.mcp, p.ip, p.tip - p.outer_direction * 10.0];
                for (a, b) in joints.iter().zip(expect) {
                    assert!((*a - d * b).length() < 1e-9, "{a} vs {}", d * b);
                }
            }
        }
    }
}
