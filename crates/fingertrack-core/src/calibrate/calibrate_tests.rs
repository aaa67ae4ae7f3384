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

/// Passive markers (one slot, six anonymous tracks) on a left hand whose long-finger tracks are
/// arcs of 60–300° about their MCPs, so that each track's mean lies proximal of its circle's
/// centre, as it can over a whole routine: the arcs alone point "distal" backwards. The thumb
/// pair lies on the index side, and the labelling takes the side from it: index is the track
/// nearest the thumb, little the farthest (not mirrored). The same tracks swung 0–60° label alike.
#[test]
fn passive_labelling_takes_the_thumb_side_over_reversed_arcs() {
    let hand = DeviceConfig::from_toml_str(
        r#"
[[hand]]
name = "left"
side = "left"
target = 0
fingers = ["thumb", "index", "middle", "ring", "little"]
tip_offset_mm = 6.0
thumb_nail_mm = [10.0, 7.0]
slots = [["thumb_tip", "thumb_nail", "index", "middle", "ring", "little"]]
"#,
    )
    .unwrap()
    .hands
    .remove(0);
    let slot = hand.slots[0].clone();
    // Left hand: y from index toward little; up +z toward the target at the origin.
    let spread = [-0.15f64, -0.05, 0.05, 0.15];
    let long = [MarkerSite::Index, MarkerSite::Middle, MarkerSite::Ring, MarkerSite::Little];
    for (from, to) in [(60.0f64, 300.0f64), (-10.0, 60.0)] {
        let mut tracks: Vec<Track> = Vec::new();
        let track = |samples: Vec<(u64, DVec3)>| Track { last: samples.last().unwrap().1, samples, velocity: DVec3::ZERO, last_frame: 0 };
        let n = 200u64;
        for (i, a) in spread.iter().enumerate() {
            let centre = DVec3::new(0.0, 20.0 * i as f64, -20.0);
            let d = DVec3::new(a.cos(), -a.sin(), 0.0);
            let s = (0..n)
                .map(|k| {
                    let th = (from + (to - from) * k as f64 / (n - 1) as f64).to_radians();
                    (k, centre + (d * th.cos() - DVec3::Z * th.sin()) * 80.0)
                })
                .collect();
            tracks.push(track(s));
        }
        let tip: Vec<(u64, DVec3)> = (0..n).map(|k| (k, DVec3::new(20.0 + 5.0 * (k as f64 * 0.1).sin(), -30.0, -25.0))).collect();
        let nail: Vec<(u64, DVec3)> = tip.iter().map(|&(k, p)| (k, p + DVec3::new(-10.0, 0.0, 2.0))).collect();
        tracks.push(track(nail));
        tracks.push(track(tip));
        // Anonymous: the order of the tracks says nothing.
        tracks.swap(0, 3);
        tracks.swap(1, 4);
        let refs: Vec<&Track> = tracks.iter().collect();
        let mut out: [Vec<(u64, DVec3)>; 6] = Default::default();
        labelling::label_tracks(&hand, &slot, &refs, &mut out).unwrap();
        for (i, m) in long.iter().enumerate() {
            let y = out[m.index()][0].1.y;
            assert!((y - 20.0 * i as f64).abs() < 15.0, "{m:?} labelled the track at y {y:.1} (arcs {from}–{to}°), expected {}", 20.0 * i as f64);
        }
        assert!((out[MarkerSite::ThumbTip.index()][0].1.x - 20.0).abs() < 1e-9);
    }
}
