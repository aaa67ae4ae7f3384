#![cfg(test)]
//! Tests of the thumb links and the finger planes.

use super::*;
use crate::thumb::{ThumbAngles, forward};

/// A planar thumb with unequal links (metacarpal 1.6× the proximal) bending its MCP 0–50°:
/// the step recovers both links to 0.3 mm from markers with ±0.25 mm noise, given the
/// straight-thumb calibration's equal split of their sum.
#[test]
fn thumb_link_step_recovers_unequal_links() {
    let truth = ThumbGeometry { cmc: DVec3::new(-45.0, 27.0, -20.0), lengths: [44.0, 27.5, 26.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::new(0.0, 0.6, 0.8).normalize(), ip_twist: 0.0 };
    let calibrated = ThumbGeometry { lengths: [35.75, 35.75, 26.0], ..truth };
    let m = DVec3::new(0.8, 0.5, -0.3).normalize();
    let m = (m - truth.plane_normal * truth.plane_normal.dot(m)).normalize();
    let mut state = 12345u64;
    let mut noise = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.5
    };
    let markers: Vec<(DVec3, DVec3)> = (0..200)
        .map(|i| {
            let mcp = (50.0 * (0.5 - 0.5 * (i as f64 * 0.1).cos())).to_radians();
            let p = forward(&truth, &ThumbAngles { plane_normal: truth.plane_normal, metacarpal_direction: m, mcp, ip: 0.2 });
            let mut jitter = || DVec3::new(noise(), noise(), noise());
            (p.tip_marker + jitter(), p.nail_marker + jitter())
        })
        .collect();
    let links = fit_thumb_links(&calibrated, &markers, &CalibrationLimits::default()).unwrap();
    assert!((links.metacarpal_mm - 44.0).abs() < 0.3, "{links:?}");
    assert!((links.proximal_mm - 27.5).abs() < 0.3, "{links:?}");
    assert!(links.sum_mismatch_mm.abs() < 0.5, "{links:?}");
    assert!(links.quality.arc_deg > 45.0, "{links:?}");
    assert_eq!(links.apply(&calibrated).lengths[2], 26.0);
    // A step without bending says what to repeat.
    let still: Vec<(DVec3, DVec3)> = markers.iter().map(|_| markers[0]).collect();
    let e = fit_thumb_links(&calibrated, &still, &CalibrationLimits::default()).unwrap_err();
    assert!(e.message.contains("thumb-link step"), "{e}");
}

/// The per-finger up vector: the in-plane direction nearest hand z, so tilted by exactly the
/// plane's tilt; a poorly determined or implausibly tilted plane falls back to the common one.
#[test]
fn finger_plane_up_rule() {
    let limits = CalibrationLimits::default();
    let tilt = 4.0f64.to_radians();
    // Arc normal across the hand (y), turned about x by the tilt: the plane's up turns with it.
    let n = DVec3::new(0.0, tilt.cos(), tilt.sin());
    let up = finger_plane_up(n, 0.001, &limits).unwrap();
    assert!((up.angle_between(DVec3::Z) - tilt).abs() < 1e-12);
    assert!(up.dot(n).abs() < 1e-12 && up.z > 0.0);
    assert!(finger_plane_up(-n, 0.001, &limits).unwrap().abs_diff_eq(up, 1e-12), "orientation does not depend on the normal's sign");
    assert_eq!(finger_plane_up(n, 1.0f64.to_radians(), &limits), None, "normal SD 1° > 0.5°");
    let steep = 20.0f64.to_radians();
    assert_eq!(finger_plane_up(DVec3::new(0.0, steep.cos(), steep.sin()), 0.001, &limits), None, "20° > 15°");
    assert_eq!(finger_plane_up(DVec3::new(0.0, 0.0, 1.0), 0.001, &limits), None, "plane perpendicular to up");
}
