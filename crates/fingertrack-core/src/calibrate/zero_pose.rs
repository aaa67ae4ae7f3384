//! The zero-pose step: the flat-hand hold at the start of the calibration recording (hand flat
//! on the table, fingers straight and together, still for a second or more), which gives the
//! JSON Lines angles their zero ([`crate::angles`], docs/output.md "Joint angles").
//!
//! Found by its signature: from the recording's first frames every long-finger marker stays
//! within [`HOLD_STILL_MM`] of where it was, for at least [`HOLD_MIN_S`]. Its samples, and those of
//! the [`AFTER_HOLD_S`] after it (the move into the sprawl), belong to no other step. It is fitted
//! once the sprawl has given the hand frame and the MCPs: each finger must be straight
//! (its marker at its straight distance from its MCP) and the MCPs and markers in one plane
//! facing the hand frame's palmar side; each finger's zero direction is then MCP → marker.

use super::status::{Advice, Instruction, StepFit, StepOutcome, StepState};
use crate::anatomy::Finger;
use crate::angles::{self, ZeroPose};
use crate::profile::HandProfile;
use glam::DVec3;

/// The step's name in reports.
pub const ZERO_POSE: &str = "flat-hand zero pose";
/// Shortest hold (s).
pub const HOLD_MIN_S: f64 = 1.0;
/// How far (mm, target coordinates) a marker may wander from its mean and still be held.
pub const HOLD_STILL_MM: f64 = 2.0;
/// The time after the hold (s) whose samples also belong to no other step.
pub const AFTER_HOLD_S: f64 = 1.0;
/// A finger counts as straight when its marker is this close (mm) to its straight distance.
const STRAIGHT_MM: f64 = 6.0;
/// The MCPs and markers count as flat when within this RMS (mm) of one plane.
const FLAT_RMS_MM: f64 = 4.0;
/// How far (degrees) the flat hand's palmar normal may be from the hand frame's −z.
const MAX_TILT_DEG: f64 = 45.0;

const HOW: &str = "start the recording with the hand flat on the table, fingers straight and together, still for 2 s";

/// The hold found at the start of a recording: its last frame and each long finger's mean marker
/// position over it (target coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct FlatHold {
    pub first_frame: u64,
    pub last_frame: u64,
    pub markers: Vec<(Finger, DVec3)>,
}

/// Finds the hold at the start of `samples` (per marker, (frame, target coordinates)) for the
/// long fingers `fingers`, at `frames_per_s`, and removes its samples and those of the
/// [`AFTER_HOLD_S`] after it from every marker. `None` (nothing removed) without such a hold.
pub fn take_flat_hold(
    samples: &mut [Vec<(u64, DVec3)>; 6],
    fingers: &[Finger],
    frames_per_s: f64,
) -> Option<FlatHold> {
    let long: Vec<Finger> = fingers
        .iter()
        .copied()
        .filter(|f| *f != Finger::Thumb)
        .collect();
    if long.len() < 2 || !(frames_per_s.is_finite() && frames_per_s > 0.0) {
        return None;
    }
    let first = long
        .iter()
        .filter_map(|f| samples[f.tip_marker().index()].first().map(|s| s.0))
        .min()?;
    let mut last = u64::MAX;
    for f in &long {
        let s = &samples[f.tip_marker().index()];
        // The finger's marker must be there from the start.
        if s.first()
            .is_none_or(|x| (x.0 - first) as f64 > 0.25 * frames_per_s)
        {
            return None;
        }
        let (mut sum, mut n, mut end) = (DVec3::ZERO, 0.0, s[0].0);
        for &(fr, p) in s {
            if n > 0.0 && (p - sum / n).length() > HOLD_STILL_MM {
                break;
            }
            sum += p;
            n += 1.0;
            end = fr;
        }
        last = last.min(end);
    }
    if ((last - first) as f64) < HOLD_MIN_S * frames_per_s {
        return None;
    }
    let markers = long
        .iter()
        .map(|f| {
            let pts: Vec<DVec3> = samples[f.tip_marker().index()]
                .iter()
                .filter(|s| s.0 <= last)
                .map(|s| s.1)
                .collect();
            (*f, pts.iter().copied().sum::<DVec3>() / pts.len() as f64)
        })
        .collect();
    let cut = last + (AFTER_HOLD_S * frames_per_s).round() as u64;
    for s in samples.iter_mut() {
        s.retain(|x| x.0 > cut);
    }
    Some(FlatHold {
        first_frame: first,
        last_frame: last,
        markers,
    })
}

/// The zero pose of a hold, in the hand frame of `profile` (its `frame` and MCPs from the
/// sprawl), or why the hold cannot give one.
pub fn fit_zero_pose(hold: &FlatHold, profile: &HandProfile) -> Result<ZeroPose, String> {
    let mut fingers = Vec::new();
    for (f, m) in &hold.markers {
        let Some(lf) = profile.long_finger(*f) else {
            continue;
        };
        let marker = profile.hand_in_target.inverse().transform_point(*m);
        let d = (marker - lf.geometry.mcp).length();
        let straight = lf.geometry.straight_distance();
        if (d - straight).abs() > STRAIGHT_MM {
            return Err(format!(
                "the {f} was not straight (its marker {d:.1} mm from its knuckle, {straight:.1} mm when straight): {HOW}"
            ));
        }
        fingers.push((*f, lf.geometry.mcp, marker));
    }
    let zero = angles::zero_pose_from_flat_hand(&fingers).ok_or_else(|| format!("no finger to take the zero pose from: {HOW}"))?;
    let pts: Vec<DVec3> = fingers.iter().flat_map(|(_, a, b)| [*a, *b]).collect();
    if let Some(n) = angles::plane_normal(&pts) {
        let c = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
        let rms = (pts.iter().map(|p| (*p - c).dot(n).powi(2)).sum::<f64>() / pts.len() as f64).sqrt();
        if rms > FLAT_RMS_MM {
            return Err(format!("the knuckles and finger tips were {rms:.1} mm RMS off one plane (limit {FLAT_RMS_MM}): {HOW}"));
        }
        let tilt = n.angle_between(-DVec3::Z).to_degrees();
        if tilt > MAX_TILT_DEG {
            return Err(format!("the flat hand's palm faced {tilt:.0}° away from the hand frame's palmar side (limit {MAX_TILT_DEG}°): {HOW}"));
        }
    }
    Ok(zero)
}

/// The step's line in the report: done with the hold's frames, or rejected with the reason.
pub fn zero_pose_status(hold: &FlatHold, outcome: &Result<ZeroPose, String>) -> StepOutcome {
    let (state, result, instruction) = match outcome {
        Ok(z) => (StepState::Done, Some(format!("zero directions of {} fingers", z.directions.len())), Instruction::Motion { target_deg: None }),
        Err(why) => (StepState::Rejected(why.clone()), None, Instruction::Repeat(vec![Advice::Rejected])),
    };
    StepOutcome {
        step: ZERO_POSE,
        required: false,
        state,
        determines: "the zero of the JSONL joint angles (each finger's straight direction in the flat hand)".into(),
        instruction,
        result,
        parts: Vec::new(),
        details: vec![format!("frames {}–{} held still", hold.first_frame, hold.last_frame)],
        frames: Some((hold.first_frame, hold.last_frame)),
        fit: outcome.as_ref().ok().map(|z| StepFit::ZeroPose(z.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hold_at_the_start_is_found_and_taken_out_and_a_moving_start_is_not() {
        let fingers = [
            Finger::Thumb,
            Finger::Index,
            Finger::Middle,
            Finger::Ring,
            Finger::Little,
        ];
        let rate = 60.0;
        let make = |hold_frames: u64| {
            let mut s: [Vec<(u64, DVec3)>; 6] = Default::default();
            for f in Finger::LONG {
                let base = DVec3::new(90.0, -19.0 * f.index() as f64, -30.0);
                for fr in 0..300u64 {
                    let t = fr.saturating_sub(hold_frames) as f64 / rate;
                    let wobble = if fr % 2 == 0 { 0.3 } else { -0.3 };
                    s[f.tip_marker().index()]
                        .push((fr, base + DVec3::new(wobble, 0.0, 40.0 * (t * 3.0).sin())));
                }
            }
            s
        };
        let mut s = make(90);
        let hold = take_flat_hold(&mut s, &fingers, rate).expect("a 1.5 s hold");
        assert_eq!(hold.first_frame, 0);
        assert!((88..=90).contains(&hold.last_frame), "{hold:?}");
        assert!(
            s.iter()
                .all(|v| v.iter().all(|x| x.0 > hold.last_frame + 60))
        );
        assert!(
            (hold.markers[0].1 - DVec3::new(90.0, -19.0, -30.0)).length() < 0.5,
            "{:?}",
            hold.markers[0]
        );
        let mut s = make(10);
        let before = s.clone();
        assert_eq!(take_flat_hold(&mut s, &fingers, rate), None);
        assert_eq!(s, before, "nothing removed without a hold");
    }
}
