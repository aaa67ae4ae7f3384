//! Solving a finger: inverse kinematics from its measured or predicted markers (its confidence: `confidence`).

use super::confidence::{AFTER_IK_FAILURE, long_finger_confidence, prediction_rms_mm, thumb_confidence};
use super::model::{HandModel, HandState};
use super::predict::{marker_estimate, marker_estimate_by, marker_pivot, synergy_blend, thumb_pivot, thumb_swing};
use super::settings::{TrackStats, TrackerSettings, UNREPORTED_PREDICTION_RMS_MM};
use crate::anatomy::{Finger, MarkerSite};
use crate::coupling::Coupling;
use crate::long_finger;
use crate::output::{FingerAngles, FingerLengths, FingerResult, FingerState, ThumbDegrees};
use crate::rigid::RigidTransform;
use crate::thumb;
use glam::{DMat3, DVec3};

/// Solves one finger from its current or predicted markers, in hand coordinates.
pub(super) fn solve_finger(model: &HandModel, h: &mut HandState, finger: Finger, now: f64, settings: &TrackerSettings, stats: &mut TrackStats) -> Option<FingerResult> {
    let hand_coupling: Coupling = model.profile.coupling;
    // Lost: no estimate in the JSONL (`has_joints` false: a frozen pose would be a wrong one),
    // the last one kept in the other fields so that the `gl` output, which must carry every
    // finger, holds it (with the hand's quality lowered by the zero confidence).
    let lost = |h: &HandState| {
        h.last_result[finger.index()].map(|mut r| {
            r.state = FingerState::Lost;
            r.confidence = 0.0;
            r.has_joints = false;
            r
        })
    };
    match finger.long_index() {
        Some(li) => {
            let m = finger.tip_marker().index();
            let lf = model.profile.long_fingers[model.long_index[li]?];
            let coupling = lf.coupling_or(hand_coupling);
            let Some((mut marker, age)) = marker_estimate(&mut h.markers[m], marker_pivot(model, finger.tip_marker()), now, settings) else { return lost(h) };
            let mut spread_mm = 0.0;
            if age > 0.0
                && !settings.hold_last
                && let Some((blend, d2)) = synergy_blend(model, h, li, marker, now)
            {
                marker = blend;
                spread_mm = 0.5 * d2.sqrt();
            }
            let ambiguous = h.markers[m].ambiguous;
            match long_finger::inverse(&lf.geometry, &coupling, marker, &mut h.long_ik_seeds[li]) {
                Ok(s) => {
                    let p = s.pose;
                    if age == 0.0 {
                        let a = p.angles;
                        h.angle_history[li].push(now, [a.mcp_flexion, a.mcp_abduction, a.pip, a.dip]);
                    }
                    if age > 0.0 && prediction_rms_mm(h, finger.tip_marker(), age, now, spread_mm, settings) > UNREPORTED_PREDICTION_RMS_MM {
                        return lost(h);
                    }
                    let confidence = long_finger_confidence(h, finger.tip_marker(), age, now, spread_mm, settings, ambiguous, &s);
                    Some(FingerResult {
                        finger,
                        state: if age == 0.0 { FingerState::Measured } else { FingerState::Predicted },
                        has_joints: true,
                        joints: [p.mcp, p.pip, p.dip, p.tip],
                        angles_deg: FingerAngles::LongFinger(p.angles.to_degrees()),
                        anatomical_deg: model.profile.long_finger_anatomical_deg(finger, &[p.mcp, p.pip, p.dip, p.tip]),
                        lengths: FingerLengths::LongFinger(lf.geometry.lengths.into()),
                        confidence,
                        outer_frame: outer_frame(p.outer_direction, p.outer_palmar),
                        tip_hand: p.tip,
                        tip_radius: lf.tip_radius,
                    })
                }
                Err(_) => held_after_failure(h, finger, stats),
            }
        }
        None => {
            let t = model.profile.thumb?;
            let (ti, ni) = (MarkerSite::ThumbTip.index(), MarkerSite::ThumbNail.index());
            let (tip_pivot, nail_pivot) = (thumb_pivot(model, MarkerSite::ThumbTip), thumb_pivot(model, MarkerSite::ThumbNail));
            let tip = marker_estimate_by(&mut h.markers[ti], tip_pivot, now, settings);
            let nail = marker_estimate_by(&mut h.markers[ni], nail_pivot, now, settings);
            let (Some((mut tip, tip_age)), Some((mut nail, nail_age))) = (tip, nail) else { return lost(h) };
            // One marker measured, the other predicted (time slots): the measured one's innovation,
            // read as a swing of the thumb about its base, turns the other's prediction too (both
            // sit on the distal phalanx; six slots, tip RMS in the frame its partner is measured
            // 3.0 → 2.4 mm).
            if (tip_age > 0.0) != (nail_age > 0.0) && !settings.hold_last {
                let cmc = t.geometry.cmc;
                let (fresh, stale) = if tip_age > 0.0 { (ni, &mut tip) } else { (ti, &mut nail) };
                if let Some(q) = thumb_swing(&h.markers[fresh], cmc, tip_age.max(nail_age)) {
                    *stale = cmc + q * (*stale - cmc);
                }
            }
            // The two markers sit on one phalanx at a fixed separation: a predicted marker is put
            // back at that distance from the other (the measured one, or, both predicted, about
            // their midpoint), so that two independent predictions cannot bend the thumb.
            let sep = t.geometry.marker_separation();
            let w = tip - nail;
            if let Some(dir) = w.try_normalize()
                && (tip_age > 0.0 || nail_age > 0.0)
            {
                match (tip_age > 0.0, nail_age > 0.0) {
                    (true, false) => tip = nail + dir * sep,
                    (false, true) => nail = tip - dir * sep,
                    _ => {
                        let mid = 0.5 * (tip + nail);
                        tip = mid + dir * (0.5 * sep);
                        nail = mid - dir * (0.5 * sep);
                    }
                }
            }
            let ambiguous = h.markers[ti].ambiguous || h.markers[ni].ambiguous;
            match thumb::inverse(&t.geometry, tip, nail, &mut h.thumb_ik_seed) {
                Ok(s) => {
                    let p = s.pose;
                    let confidence = thumb_confidence(h, tip_age, nail_age, now, settings, ambiguous, &s);
                    Some(FingerResult {
                        finger,
                        state: if tip_age == 0.0 || nail_age == 0.0 { FingerState::Measured } else { FingerState::Predicted },
                        has_joints: true,
                        joints: [p.cmc, p.mcp, p.ip, p.tip],
                        angles_deg: FingerAngles::Thumb(ThumbDegrees { mcp: p.mcp_angle.to_degrees(), ip: p.ip_angle.to_degrees() }),
                        anatomical_deg: model.profile.thumb_anatomical_deg(&[p.cmc, p.mcp, p.ip, p.tip]),
                        lengths: FingerLengths::Thumb(t.geometry.lengths.into()),
                        confidence,
                        outer_frame: outer_frame(p.outer_direction, -p.nail_direction),
                        tip_hand: p.tip,
                        tip_radius: t.tip_radius,
                    })
                }
                Err(_) => held_after_failure(h, finger, stats),
            }
        }
    }
}

/// After an IK failure the finger keeps its last estimate, as a low-confidence prediction.
fn held_after_failure(h: &HandState, finger: Finger, stats: &mut TrackStats) -> Option<FingerResult> {
    stats.ik_failures += 1;
    h.last_result[finger.index()].map(|mut r| {
        r.state = FingerState::Predicted;
        r.confidence = AFTER_IK_FAILURE;
        r
    })
}

/// Outer phalanx frame: x along the phalanx, z palmar (away from the nail), y = z × x.
fn outer_frame(along: DVec3, palmar: DVec3) -> DMat3 {
    DMat3::from_cols(along, palmar.cross(along), palmar)
}

pub(super) fn to_room(r: &mut FingerResult, hand_pose: &RigidTransform) {
    for j in &mut r.joints {
        *j = hand_pose.transform_point(*j);
    }
}
