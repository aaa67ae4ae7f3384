//! Anatomical joint angles from joint positions: the `angles_deg` of the JSON Lines output
//! (docs/output.md, "Joint angles"), after the ISB recommendation for the hand (Wu et al. 2005,
//! J. Biomech. 38: 981–992): flexion about the proximal segment's flexion axis, abduction about
//! the floating axis, segment frames from the joint centres.
//!
//! Pure mathematics: joint positions and the angle reference in hand coordinates in, degrees out.
//! The reference stands in for the metacarpal frames the markers cannot see: the flat hand's
//! proximal-phalanx directions and palmar normal ([`MetacarpalFrame`]), measured in calibration
//! ([`ZeroPose`]) or, for profiles without one, laid into the hand frame's x–y plane
//! ([`MetacarpalFrame::fallback`]).

use crate::anatomy::{Finger, Side};
use glam::DVec3;

/// Below this length (mm, or for unit-vector products) a segment or an axis is degenerate.
const DEGENERATE: f64 = 1e-9;

/// The stand-in for a long finger's metacarpal frame (hand coordinates, orthonormal).
///
/// `distal` is the direction of the proximal phalanx in the zero pose (ISB's −Y of the
/// metacarpal), `volar` the palmar normal (the hand frame's −z) made perpendicular to it (ISB's X). The
/// radial axis (ISB's Z, toward the thumb on either hand) is [`MetacarpalFrame::radial`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetacarpalFrame {
    pub distal: DVec3,
    pub volar: DVec3,
}

impl MetacarpalFrame {
    /// From a zero-pose phalanx direction and a palmar normal (not necessarily perpendicular):
    /// `volar` is made perpendicular to `distal`. `None` when either is degenerate or they are
    /// parallel.
    pub fn new(distal: DVec3, volar: DVec3) -> Option<MetacarpalFrame> {
        let d = distal.try_normalize()?;
        let v = (volar - d * d.dot(volar)).try_normalize()?;
        (d.is_finite() && v.is_finite()).then_some(MetacarpalFrame {
            distal: d,
            volar: v,
        })
    }

    /// The reference of a profile without a measured zero pose: the flat hand is the hand
    /// frame's x–y plane (palmar normal −z), the zero direction the finger's calibrated neutral
    /// direction laid into that plane.
    pub fn fallback(neutral: DVec3) -> Option<MetacarpalFrame> {
        MetacarpalFrame::new(DVec3::new(neutral.x, neutral.y, 0.0), -DVec3::Z)
    }

    /// Toward the thumb: `s · distal × volar`, s = +1 on a right hand, −1 on a left.
    pub fn radial(&self, side: Side) -> DVec3 {
        self.distal.cross(self.volar) * side.thumbward_sign()
    }
}

/// What a hand's long-finger angles read 0 against: the JSONL hand's `angles_zero`
/// (docs/output.md, "Joint angles").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AnglesZero {
    /// The zero pose measured in calibration (the profile's `[hand.zero_pose]`, every long
    /// finger): 0 is the hand flat, fingers straight and together.
    FlatHand,
    /// No measured zero pose: 0 is the calibrated hand frame's x–y plane
    /// ([`MetacarpalFrame::fallback`]), which is where the fingers pointed in the calibration's
    /// sprawl, not the flat hand; MCP flexion is then off by however flexed the sprawl was.
    #[default]
    HandFrame,
}

impl AnglesZero {
    /// The JSONL value: `flat_hand` or `hand_frame`.
    pub fn name(self) -> &'static str {
        match self {
            AnglesZero::FlatHand => "flat_hand",
            AnglesZero::HandFrame => "hand_frame",
        }
    }

    /// The JSONL value read back.
    pub fn from_name(name: &str) -> Option<AnglesZero> {
        match name {
            "flat_hand" => Some(AnglesZero::FlatHand),
            "hand_frame" => Some(AnglesZero::HandFrame),
            _ => None,
        }
    }
}

/// The zero pose measured in calibration: the hand flat, fingers straight and together.
#[derive(Clone, Debug, PartialEq)]
pub struct ZeroPose {
    /// The palmar normal (unit, hand coordinates) the metacarpal frames are built with; the
    /// calibration writes the hand frame's −z.
    pub volar: DVec3,
    /// Per long finger: the unit direction MCP → PIP of its proximal phalanx (hand coordinates).
    pub directions: Vec<(Finger, DVec3)>,
}

/// Flexion (radians) of the bone `b` against the bone `a` (unit axes, distal-pointing) in the
/// frame of `a` whose volar axis is `x` (unit, perpendicular to `a`): atan2(b·x, b·a).
fn flexion(a: DVec3, b: DVec3, x: DVec3) -> f64 {
    b.dot(x).atan2(b.dot(a))
}

fn unit(from: DVec3, to: DVec3) -> Option<DVec3> {
    let d = to - from;
    (d.length() > DEGENERATE).then(|| d / d.length())
}

/// The four angles of a long finger (degrees): MCP flexion, MCP abduction (toward the thumb),
/// PIP flexion, DIP flexion, from its joints (mcp, pip, dip, tip) in hand coordinates.
/// Zeros when a segment has no length.
pub fn long_finger_deg(frame: &MetacarpalFrame, side: Side, joints: &[DVec3; 4]) -> [f64; 4] {
    let (Some(u1), Some(u2), Some(u3)) = (
        unit(joints[0], joints[1]),
        unit(joints[1], joints[2]),
        unit(joints[2], joints[3]),
    ) else {
        return [0.0; 4];
    };
    let (d, v) = (frame.distal, frame.volar);
    let radial = frame.radial(side);
    // MCP: e1 = the metacarpal's flexion axis d × v, e3 = the phalanx axis; ZXY decomposition.
    let mcp_flexion = u1.dot(v).atan2(u1.dot(d));
    let mcp_abduction = u1.dot(radial).clamp(-1.0, 1.0).asin();
    // The proximal phalanx frame: X (volar) = the MCP's floating axis (d × v) × u1.
    let e1 = d.cross(v);
    let x1 = e1.cross(u1).try_normalize().unwrap_or(v);
    let pip = flexion(u1, u2, x1);
    // The middle phalanx frame: its flexion axis u1 × x1, its volar axis the PIP's floating axis.
    let x2 = u1.cross(x1).cross(u2).try_normalize().unwrap_or(x1);
    let dip = flexion(u2, u3, x2);
    [mcp_flexion, mcp_abduction, pip, dip].map(f64::to_degrees)
}

/// The thumb's two angles (degrees): MCP and IP flexion, from its joints (cmc, mcp, ip, tip) in
/// hand coordinates and its flexion reference `k` ([`crate::profile::HandProfile::thumb_flexion_reference`]): each the angle
/// between the two bones' axes, positive when the bend turns about `k` (toward the palm),
/// negative (hyperextension) when against it. Zeros when a segment has no length.
pub fn thumb_deg(k: DVec3, joints: &[DVec3; 4]) -> [f64; 2] {
    let (Some(a), Some(b), Some(c)) = (
        unit(joints[0], joints[1]),
        unit(joints[1], joints[2]),
        unit(joints[2], joints[3]),
    ) else {
        return [0.0; 2];
    };
    let bend = |p: DVec3, q: DVec3| {
        let n = p.cross(q);
        let s = if n.dot(k) < 0.0 {
            -n.length()
        } else {
            n.length()
        };
        s.atan2(p.dot(q)).to_degrees()
    };
    [bend(a, b), bend(b, c)]
}

/// The zero pose from a flat hand with straight fingers: per long finger its MCP and its tip
/// marker (hand coordinates; the marker of a straight finger lies on its axis). Each direction
/// is MCP → marker; the palmar normal is the hand frame's −z (each finger's metacarpal frame makes
/// it perpendicular to its direction). `None` without a finger or with a marker at its MCP.
pub fn zero_pose_from_flat_hand(fingers: &[(Finger, DVec3, DVec3)]) -> Option<ZeroPose> {
    if fingers.is_empty() {
        return None;
    }
    let directions = fingers.iter().map(|(f, m, t)| Some((*f, (*t - *m).try_normalize()?))).collect::<Option<Vec<_>>>()?;
    Some(ZeroPose { volar: -DVec3::Z, directions })
}

/// The unit normal of the least-squares plane through `points` (at least three, not all in a
/// line), with a negative z (the palm's side of the hand frame). `None` when degenerate.
pub fn plane_normal(points: &[DVec3]) -> Option<DVec3> {
    if points.len() < 3 {
        return None;
    }
    let c = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let mut cov = glam::DMat3::ZERO;
    for p in points {
        let d = *p - c;
        cov += glam::DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    // The eigenvector of the smallest eigenvalue, by inverse iteration on the shifted matrix.
    let trace = cov.x_axis.x + cov.y_axis.y + cov.z_axis.z;
    let shifted = cov + glam::DMat3::IDENTITY * (1e-9 * trace.max(1e-12));
    if shifted.determinant().abs() < 1e-30 {
        return None;
    }
    let inv = shifted.inverse();
    let mut n = DVec3::Z;
    for _ in 0..50 {
        n = (inv * n).try_normalize()?;
    }
    Some(if n.z > 0.0 { -n } else { n })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long finger from its MCP angles and PIP/DIP flexion, built by rotations in the frame
    /// (d, v, r): independent of the decomposition above.
    fn finger(
        frame: &MetacarpalFrame,
        side: Side,
        flex: f64,
        abd: f64,
        pip: f64,
        dip: f64,
    ) -> [DVec3; 4] {
        let (d, v, r) = (frame.distal, frame.volar, frame.radial(side));
        let [fl, ab, p, q] = [flex, abd, pip, dip].map(f64::to_radians);
        // Flexion about the metacarpal's flexion axis, then abduction toward r.
        let u1 = (d * fl.cos() + v * fl.sin()) * ab.cos() + r * ab.sin();
        // The phalanx's volar axis: v turned by the flexion (abduction leaves it unchanged for
        // ZXY: the floating axis is the flexed X).
        let x1 = v * fl.cos() - d * fl.sin();
        let u2 = u1 * p.cos() + x1 * p.sin();
        let x2 = x1 * p.cos() - u1 * p.sin();
        let u3 = u2 * q.cos() + x2 * q.sin();
        let mcp = DVec3::new(3.0, -20.0, -2.0);
        let pip_j = mcp + u1 * 45.0;
        let dip_j = pip_j + u2 * 26.0;
        [mcp, pip_j, dip_j, dip_j + u3 * 18.0]
    }

    fn close(a: [f64; 4], b: [f64; 4]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn a_flat_hand_reads_zero_after_its_zero_pose() {
        // Straight fingers spread and pitched against the hand frame (a frame the calibration
        // did not level): each reads 0/0/0/0 against the zero pose taken from itself.
        let mut fingers = Vec::new();
        for (k, f) in Finger::LONG.into_iter().enumerate() {
            let spread = (k as f64 - 1.5) * 4f64.to_radians();
            let pitch = (5.0 + 3.0 * k as f64).to_radians();
            let d0 = DVec3::new(spread.cos() * pitch.cos(), spread.sin() * pitch.cos(), -pitch.sin());
            let mcp = DVec3::new(-2.0 * k as f64, -19.0 * k as f64, -1.5 * k as f64);
            fingers.push((f, mcp, mcp + d0 * 95.0));
        }
        let zero = zero_pose_from_flat_hand(&fingers).unwrap();
        assert_eq!(zero.volar, -DVec3::Z);
        for (f, mcp, marker) in &fingers {
            let (_, d) = zero.directions.iter().find(|(g, _)| g == f).unwrap();
            assert!((*d - (*marker - *mcp).normalize()).length() < 1e-12);
            let frame = MetacarpalFrame::new(*d, zero.volar).unwrap();
            let u = *d;
            let joints = [*mcp, *mcp + u * 45.0, *mcp + u * 70.0, *mcp + u * 88.0];
            for side in [Side::Right, Side::Left] {
                let a = long_finger_deg(&frame, side, &joints);
                assert!(a.iter().all(|x| x.abs() < 1e-9), "{f:?} {side:?}: {a:?}");
            }
            // The same finger flexed 30° at the MCP about the frame's flexion axis reads 30.
            let (s, c) = 30f64.to_radians().sin_cos();
            let u = frame.distal * c + frame.volar * s;
            let joints = [*mcp, *mcp + u * 45.0, *mcp + u * 70.0, *mcp + u * 88.0];
            assert!(close(long_finger_deg(&frame, Side::Right, &joints), [30.0, 0.0, 0.0, 0.0]));
        }
    }

    #[test]
    fn the_plane_of_a_tilted_flat_hand_is_found() {
        let n = DVec3::new(0.1, -0.05, -1.0).normalize();
        let a = n.any_orthonormal_vector();
        let b = n.cross(a);
        let pts: Vec<DVec3> = (0..8).map(|k| a * (10.0 * k as f64) + b * (37.0 * (k % 3) as f64) + DVec3::new(1.0, 2.0, 3.0)).collect();
        assert!((plane_normal(&pts).unwrap() - n).length() < 1e-9);
    }

    #[test]
    fn a_finger_bent_90_at_the_pip_reads_90() {
        let frame = MetacarpalFrame::new(DVec3::X, -DVec3::Z).unwrap();
        let mcp = DVec3::ZERO;
        // Straight proximal phalanx along x, middle phalanx straight down (palmar), distal on.
        let joints = [
            mcp,
            DVec3::new(45.0, 0.0, 0.0),
            DVec3::new(45.0, 0.0, -26.0),
            DVec3::new(45.0, 0.0, -44.0),
        ];
        for side in [Side::Right, Side::Left] {
            let a = long_finger_deg(&frame, side, &joints);
            assert!(close(a, [0.0, 0.0, 90.0, 0.0]), "{a:?}");
        }
        // The same with the MCP flexed 30° (hand-computed: the middle phalanx then points 120°
        // from x toward −z).
        let (s, c) = 30f64.to_radians().sin_cos();
        let u1 = DVec3::new(c, 0.0, -s);
        let u2 = DVec3::new(-s, 0.0, -c);
        let joints = [mcp, u1 * 45.0, u1 * 45.0 + u2 * 26.0, u1 * 45.0 + u2 * 44.0];
        let a = long_finger_deg(&frame, Side::Right, &joints);
        assert!(close(a, [30.0, 0.0, 90.0, 0.0]), "{a:?}");
        // Hyperextension reads negative.
        let joints = [
            mcp,
            DVec3::new(45.0, 0.0, 0.0),
            DVec3::new(70.0, 0.0, 5.0),
            DVec3::new(88.0, 0.0, 8.6),
        ];
        let a = long_finger_deg(&frame, Side::Right, &joints);
        assert!(a[2] < -10.0, "{a:?}");
    }

    #[test]
    fn abduction_is_positive_toward_the_thumb_on_either_hand() {
        let frame = MetacarpalFrame::new(DVec3::X, -DVec3::Z).unwrap();
        // Hand frame: y toward the thumb of a right hand, the little finger of a left hand.
        let (s, c) = 10f64.to_radians().sin_cos();
        for (side, thumb_y) in [(Side::Right, 1.0), (Side::Left, -1.0)] {
            let u = DVec3::new(c, s * thumb_y, 0.0);
            let joints = [DVec3::ZERO, u * 45.0, u * 70.0, u * 88.0];
            let a = long_finger_deg(&frame, side, &joints);
            assert!(close(a, [0.0, 10.0, 0.0, 0.0]), "{side:?} {a:?}");
            let u = DVec3::new(c, -s * thumb_y, 0.0);
            let joints = [DVec3::ZERO, u * 45.0, u * 70.0, u * 88.0];
            assert!(close(
                long_finger_deg(&frame, side, &joints),
                [0.0, -10.0, 0.0, 0.0]
            ));
        }
    }

    #[test]
    fn angles_come_back_from_a_finger_built_by_rotations() {
        let frames = [
            MetacarpalFrame::new(DVec3::X, -DVec3::Z).unwrap(),
            MetacarpalFrame::new(DVec3::new(0.95, 0.2, 0.1), DVec3::new(0.1, 0.3, -1.0)).unwrap(),
        ];
        for frame in frames {
            for side in [Side::Right, Side::Left] {
                for case in [
                    [20.0, 8.0, 45.0, 30.0],
                    [-15.0, -12.0, 100.0, 70.0],
                    [85.0, 15.0, 5.0, -8.0],
                ] {
                    let j = finger(&frame, side, case[0], case[1], case[2], case[3]);
                    let a = long_finger_deg(&frame, side, &j);
                    assert!(close(a, case), "{side:?} {case:?}: {a:?}");
                }
            }
        }
    }

    #[test]
    fn thumb_flexion_is_signed_by_its_reference() {
        let k = DVec3::Z;
        let (s, c) = 40f64.to_radians().sin_cos();
        // Bending x toward y about +z: positive; toward −y: negative.
        let j = [
            DVec3::ZERO,
            DVec3::X * 40.0,
            DVec3::X * 40.0 + DVec3::new(c, s, 0.0) * 30.0,
            DVec3::X * 40.0 + DVec3::new(c, s, 0.0) * 55.0,
        ];
        let a = thumb_deg(k, &j);
        assert!((a[0] - 40.0).abs() < 1e-9 && a[1].abs() < 1e-9, "{a:?}");
        let j = [
            DVec3::ZERO,
            DVec3::X * 40.0,
            DVec3::X * 40.0 + DVec3::new(c, -s, 0.0) * 30.0,
            DVec3::X * 40.0 + DVec3::new(c, -s, 0.0) * 55.0,
        ];
        let a = thumb_deg(k, &j);
        assert!((a[0] + 40.0).abs() < 1e-9, "{a:?}");
    }
}
