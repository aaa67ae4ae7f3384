//! Solving a finger: inverse kinematics from its measured or predicted markers, and the confidence of the result.

use super::model::{HandModel, HandState};
use super::predict::{marker_estimate, marker_estimate_by, marker_pivot, synergy_blend, thumb_pivot, thumb_swing};
use super::settings::{CONFIDENCE_RADIUS_MM, MISSED_NEAR_CONFIDENCE, ONE_THUMB_MARKER_CONFIDENCE, PREDICTED_CONFIDENCE, SURPRISE_MEMORY_S, SURPRISE_NOISE_MM, TrackStats, TrackerSettings, UNREPORTED_PREDICTION_RMS_MM};
use crate::anatomy::{Finger, MarkerSite};
use crate::coupling::Coupling;
use crate::long_finger;
use crate::output::{FingerAngles, FingerLengths, FingerResult, FingerState, ThumbDegrees};
use crate::rigid::RigidTransform;
use crate::thumb;
use glam::{DMat3, DVec3};

/// How fast (mm/s) a hand's markers moved in ways their predictions did not foresee: each
/// measurement of a tracked marker gives its innovation (the distance from the prediction it was
/// gated and solved with, less [`SURPRISE_NOISE_MM`]) divided by the time it was predicted over.
/// Per marker the last such speed is kept; for the hand the largest, fading with
/// [`SURPRISE_MEMORY_S`]. A prediction's expected error is that speed times its age.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Surprise {
    marker: [f64; 6],
    hand: f64,
    time: f64,
}

impl Surprise {
    /// A tracked marker measured `innovation_mm` from its prediction over `age_s`.
    pub(super) fn observe(&mut self, marker: MarkerSite, innovation_mm: f64, age_s: f64, now: f64) {
        if !(age_s > 0.0 && innovation_mm.is_finite()) {
            return;
        }
        let u = (innovation_mm - SURPRISE_NOISE_MM).max(0.0) / age_s;
        self.marker[marker.index()] = u;
        self.hand = self.hand_at(now).max(u);
        self.time = now;
    }

    fn hand_at(&self, now: f64) -> f64 {
        self.hand * (-(now - self.time).max(0.0) / SURPRISE_MEMORY_S).exp()
    }

    /// The unexplained speed (mm/s) a prediction of `marker` at `now` is judged by.
    pub(super) fn speed(&self, marker: MarkerSite, now: f64) -> f64 {
        self.marker[marker.index()].max(self.hand_at(now))
    }
}

/// The error function (Abramowitz & Stegun 7.1.26, |error| < 1.5·10⁻⁷).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0 - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592) * t * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

/// Probability that a 3-D isotropic Gaussian error of RMS radius `rms_mm` lies within
/// [`super::settings::CONFIDENCE_RADIUS_MM`] (the Maxwell distribution's CDF).
pub(super) fn within_radius(rms_mm: f64) -> f64 {
    if !(rms_mm > 0.0) {
        return 1.0;
    }
    let x = CONFIDENCE_RADIUS_MM / (rms_mm / 3f64.sqrt());
    (erf(x / std::f64::consts::SQRT_2) - (2.0 / std::f64::consts::PI).sqrt() * x * (-0.5 * x * x).exp()).clamp(0.0, 1.0)
}

/// Expected RMS error (mm) of a marker predicted over `age` s: the floor, the hand's unexplained
/// speed times the age, and `spread_mm` (how far the predictions it was blended from disagree).
fn prediction_rms_mm(h: &HandState, marker: MarkerSite, age: f64, now: f64, spread_mm: f64, settings: &TrackerSettings) -> f64 {
    let floor = settings.prediction_floor_mm * 3f64.sqrt();
    let drift = h.surprise.speed(marker, now) * age;
    (floor * floor + drift * drift + spread_mm * spread_mm).sqrt()
}

/// Confidence of a finger from its markers: 1 when all are measured; a prediction's is
/// [`PREDICTED_CONFIDENCE`] times the probability that it lies within
/// [`CONFIDENCE_RADIUS_MM`] by its expected error ([`prediction_rms_mm`]); a marker whose
/// prediction likely lost it (`missed_near`) at most [`MISSED_NEAR_CONFIDENCE`].
fn evidence_confidence(rms_mm: f64, missed_near: bool) -> f64 {
    let c = PREDICTED_CONFIDENCE * within_radius(rms_mm);
    if missed_near { c.min(MISSED_NEAR_CONFIDENCE) } else { c }
}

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
                    let mut confidence = if age == 0.0 {
                        1.0
                    } else {
                        let rms_mm = prediction_rms_mm(h, finger.tip_marker(), age, now, spread_mm, settings);
                        if rms_mm > UNREPORTED_PREDICTION_RMS_MM {
                            return lost(h);
                        }
                        evidence_confidence(rms_mm, h.markers[m].missed_near)
                    };
                    if ambiguous {
                        confidence *= 0.5;
                    }
                    if s.flags.beyond_fold || s.flags.beyond_straight && s.relative_distance > 1.05 {
                        confidence *= 0.5;
                    }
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
                    // One marker measured: it pins the outer phalanx, the other only turns it.
                    let fresh_factor = if tip_age == 0.0 || nail_age == 0.0 { 0.5 } else { 1.0 };
                    let rms = |site: MarkerSite, age: f64| if age == 0.0 { 0.0 } else { fresh_factor * prediction_rms_mm(h, site, age, now, 0.0, settings) };
                    let rms_mm = rms(MarkerSite::ThumbTip, tip_age).max(rms(MarkerSite::ThumbNail, nail_age));
                    if rms_mm > UNREPORTED_PREDICTION_RMS_MM {
                        return lost(h);
                    }
                    let missed = h.markers[ti].missed_near && tip_age > 0.0 || h.markers[ni].missed_near && nail_age > 0.0;
                    let mut confidence = match (tip_age == 0.0, nail_age == 0.0) {
                        (true, true) => 1.0,
                        (true, false) | (false, true) => ONE_THUMB_MARKER_CONFIDENCE * evidence_confidence(rms_mm, missed) / PREDICTED_CONFIDENCE,
                        (false, false) => evidence_confidence(rms_mm, missed),
                    };
                    if ambiguous {
                        confidence *= 0.5;
                    }
                    if s.separation_error.abs() > 5.0 || s.flags.beyond_fold {
                        confidence *= 0.5;
                    }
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
        r.confidence = 0.25;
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
