//! The truth's anatomical joint angles, from the true joint positions, by the definition of
//! docs/output.md ("Joint angles": ISB segment frames, joint coordinate systems Z–X–Y).
//!
//! Written from that page alone, apart from core's `angles` module, so that the two check each
//! other: here every segment gets an explicit ISB frame (X volar, Y proximal, Z radial; a left
//! hand is first mirrored into a right one) and each joint's angles are read from the relative
//! rotation matrix of its two segments.

use fingertrack_core::Side;
use glam::{DMat3, DVec3};

/// Mirror a left hand's hand coordinates into a right hand's (y → −y); a right hand's unchanged.
fn mirrored(side: Side, v: DVec3) -> DVec3 {
    match side {
        Side::Right => v,
        Side::Left => DVec3::new(v.x, -v.y, v.z),
    }
}

/// The ISB frame (columns X volar, Y proximal, Z = X × Y) of a segment whose distal-pointing
/// axis is `distal`, with X taken from `volar_hint` made perpendicular.
fn frame(distal: DVec3, volar_hint: DVec3) -> DMat3 {
    let y = -distal.normalize();
    let x = (volar_hint - y * y.dot(volar_hint)).normalize();
    DMat3::from_cols(x, y, x.cross(y))
}

/// The frame of the distal segment of a joint whose proximal frame is `prox`: Y from the
/// segment, X the joint's floating axis e3 × e1 (e1 = the proximal Z, e3 = this Y).
fn next_frame(prox: &DMat3, distal: DVec3) -> DMat3 {
    let y = -distal.normalize();
    let x = y.cross(prox.z_axis).normalize();
    DMat3::from_cols(x, y, x.cross(y))
}

/// Flexion α and the floating-axis rotation β (radians) of `dist` in `prox`, for the sequence
/// R = Rz(α)·Rx(β)·Ry(γ).
fn zxy(prox: &DMat3, dist: &DMat3) -> (f64, f64) {
    let r = prox.transpose() * *dist;
    // r's Y column: (−sin α cos β, cos α cos β, sin β).
    let y = r.y_axis;
    ((-y.x).atan2(y.y), y.z.clamp(-1.0, 1.0).asin())
}

/// Long finger: `[mcp_flexion, mcp_abduction, pip, dip]` (degrees) from its joints (mcp, pip,
/// dip, tip) in hand coordinates, the zero pose's proximal-phalanx direction `zero` and the
/// flat hand's palmar normal `volar` (hand coordinates).
pub fn long_finger(side: Side, zero: DVec3, volar: DVec3, joints: &[DVec3; 4]) -> [f64; 4] {
    let j = joints.map(|p| mirrored(side, p));
    let m = frame(mirrored(side, zero), mirrored(side, volar));
    let p1 = next_frame(&m, j[1] - j[0]);
    let p2 = next_frame(&p1, j[2] - j[1]);
    let p3 = next_frame(&p2, j[3] - j[2]);
    let (flexion, beta) = zxy(&m, &p1);
    let (pip, _) = zxy(&p1, &p2);
    let (dip, _) = zxy(&p2, &p3);
    // ISB's β about the floating axis is positive ulnarward with Z radial; the field is
    // positive toward the thumb.
    [flexion, -beta, pip, dip].map(f64::to_degrees)
}

/// Thumb: `[mcp, ip]` (degrees): each the angle between the two bones, signed by the
/// flexion reference `k` (positive when the bend turns about `k`).
pub fn thumb(k: DVec3, joints: &[DVec3; 4]) -> [f64; 2] {
    let bone = |a: usize| (joints[a + 1] - joints[a]).normalize();
    let angle = |a: DVec3, b: DVec3| {
        let unsigned = a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
        if a.cross(b).dot(k) < 0.0 { -unsigned } else { unsigned }
    };
    [angle(bone(0), bone(1)), angle(bone(1), bone(2))]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_straight_finger_reads_zero_and_a_bend_reads_its_angle() {
        for side in [Side::Right, Side::Left] {
            let j = [DVec3::ZERO, DVec3::X * 45.0, DVec3::X * 70.0, DVec3::X * 88.0];
            let a = long_finger(side, DVec3::X, -DVec3::Z, &j);
            assert!(a.iter().all(|x| x.abs() < 1e-9), "{a:?}");
            // MCP 90°: the whole straight finger points palmar.
            let j = [DVec3::ZERO, -DVec3::Z * 45.0, -DVec3::Z * 70.0, -DVec3::Z * 88.0];
            let a = long_finger(side, DVec3::X, -DVec3::Z, &j);
            assert!((a[0] - 90.0).abs() < 1e-9 && a[1].abs() < 1e-9 && a[2].abs() < 1e-9, "{a:?}");
        }
        // Toward the thumb: +y on a right hand, −y on a left one.
        let (s, c) = 12f64.to_radians().sin_cos();
        for (side, y) in [(Side::Right, 1.0), (Side::Left, -1.0)] {
            let u = DVec3::new(c, y * s, 0.0);
            let a = long_finger(side, DVec3::X, -DVec3::Z, &[DVec3::ZERO, u * 45.0, u * 70.0, u * 88.0]);
            assert!((a[1] - 12.0).abs() < 1e-9, "{side:?} {a:?}");
        }
    }
}
