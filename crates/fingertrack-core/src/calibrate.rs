//! User-specific calibration (docs/method.md "User-specific calibration", the paper's section 3).
//!
//! The user moves the straight, spread fingers up and down several times, then circles the
//! straight thumb about its base. In the hand target's coordinates every long-finger marker traces
//! an arc around its MCP (plane + circle fit: centre = MCP, radius R = L + tip offset), the arcs'
//! planes all contain the dorsal "up" vector (their common perpendicular), and the thumb markers
//! lie on concentric spheres around the CMC. From these the hand frame is built: origin at the
//! index MCP, z = up (sign: the target sits on the back of the hand), y from the index toward the
//! little finger (negated for a right hand), x = y × z.
//!
//! Marker identification during calibration needs no model: points are followed per time slot
//! as anonymous tracks (minimum-cost assignment with a constant-velocity prediction), and tracks
//! in a slot that lights several markers are labelled afterwards by geometry (the thumb pair
//! keeps a short constant distance, tip farther from the target; long fingers in order along
//! the hand's y axis).
//!
//! [`Calibrator`] is fed frame by frame (streaming) and [`Calibrator::finish`] returns the profile
//! with a per-finger quality report, or an error that says what to repeat.

use crate::anatomy::{Finger, MarkerSite, Side};
use crate::assign::Assigner;
use crate::coupling::Coupling;
use crate::device::{DeviceConfig, HandDevice};
use crate::long_finger::{LongFingerGeometry, fibonacci_lengths};
use crate::profile::{FitQuality, HandProfile, LongFingerProfile, Profile, ThumbProfile};
use crate::rigid::RigidTransform;
use crate::thumb::ThumbGeometry;
use fingertrack_dtrack::Frame;
use fingertrack_fit as fit;
use fingertrack_fit::{median as median_of, plane_normal_sd};
use glam::{DMat3, DVec3};
use std::fmt;

mod calibrate_tests;
mod contact_step;
mod contact_tests;
mod curl;
mod curl_law;
mod doing;
mod hand_frame;
mod labelling;
mod later_steps;
mod limits;
mod pinch;
mod press;
pub mod progress;
mod progress_tests;
mod proportion_tests;
mod report;
mod sprawl;
mod status;
mod thumb_bending;
mod thumb_circling;
mod tip_hold;
pub mod zero_pose;

/// The tip hold, curl and coupling fits together (what `crate::proportions` shows).
pub(crate) mod props {
    pub use super::curl::*;
    pub use super::curl_law::*;
    pub use super::tip_hold::*;
}
/// The press, pinch and contact step together (what `crate::contact` shows).
pub(crate) mod contact {
    pub use super::contact_step::*;
    pub use super::pinch::*;
    pub use super::press::*;
}
use contact::*;
pub use doing::Doing;
pub use hand_frame::hand_frame;
use labelling::*;
pub use limits::*;
pub use progress::*;
pub use report::*;
use sprawl::*;
pub use sprawl::finger_plane_up;
pub use status::*;
use thumb_circling::*;
pub use thumb_bending::*;

#[derive(Clone, Debug)]
struct Track {
    samples: Vec<(u64, DVec3)>,
    last: DVec3,
    velocity: DVec3,
    last_frame: u64,
}

/// Streaming calibration of one hand.
#[derive(Debug)]
pub struct Calibrator {
    hand: HandDevice,
    limits: CalibrationLimits,
    /// Anonymous tracks per slot.
    tracks: Vec<Vec<Track>>,
    frames_used: usize,
    frames_without_target: usize,
    points_ignored: usize,
    points: Vec<DVec3>,
    taken: Vec<bool>,
    assigner: Assigner,
    /// The target pose (target → room) of every frame used, for the contact step's presses.
    poses: Vec<(u64, RigidTransform)>,
    /// (frame, ts) of the first and the last frame used that had a timestamp: the frame rate.
    timed: Option<((u64, f64), (u64, f64))>,
    /// The last tip-hold/curl fit per long finger, reused while its inputs stay the same
    /// ([`ProportionCache`]).
    proportion_cache: ProportionCache,
}

impl Calibrator {
    pub fn new(hand: &HandDevice) -> Calibrator {
        Calibrator::with_limits(hand, CalibrationLimits::default())
    }

    pub fn with_limits(hand: &HandDevice, limits: CalibrationLimits) -> Calibrator {
        Calibrator {
            hand: hand.clone(),
            limits,
            tracks: vec![Vec::new(); hand.slots.len()],
            frames_used: 0,
            frames_without_target: 0,
            points_ignored: 0,
            points: Vec::new(),
            taken: Vec::new(),
            assigner: Assigner::new(),
            poses: Vec::new(),
            timed: None,
            proportion_cache: Default::default(),
        }
    }

    /// Adds one frame of the calibration recording.
    pub fn add_frame(&mut self, frame: &Frame) {
        let Some(target) = frame.body(self.hand.target).filter(|b| b.quality >= 0.0) else {
            self.frames_without_target += 1;
            return;
        };
        let pose = RigidTransform::from_dtrack(target.position, target.rotation);
        if !pose.is_proper(1e-2) {
            self.frames_without_target += 1;
            return;
        }
        self.frames_used += 1;
        if self.poses.last().is_none_or(|p| p.0 < frame.number) {
            self.poses.push((frame.number, pose));
        }
        if let Some(ts) = frame.ts.filter(|t| t.is_finite()) {
            let now = (frame.number, ts);
            self.timed = Some(match self.timed {
                None => (now, now),
                Some((first, _)) => (first, now),
            });
        }
        self.points.clear();
        for m in &frame.markers {
            let p = pose.inverse_transform_point(DVec3::from_array(m.position));
            if p.is_finite() && p.length() <= self.limits.max_reach_mm {
                self.points.push(p);
            } else {
                self.points_ignored += 1;
            }
        }
        let slot = self.hand.slot_of_frame(frame.number);
        let n = frame.number;
        let tracks = &mut self.tracks[slot];
        let points = &self.points;
        // Gate: 40 mm from the predicted position (squared costs).
        let gate = 40.0f64 * 40.0;
        let assignment = self.assigner.solve(tracks.len(), points.len(), gate, |t, p| {
            let tr = &tracks[t];
            let dt = n.saturating_sub(tr.last_frame) as f64;
            if dt > 120.0 {
                return None;
            }
            let predicted = tr.last + tr.velocity * dt;
            Some((points[p] - predicted).length_squared())
        });
        let taken = &mut self.taken;
        taken.clear();
        taken.resize(points.len(), false);
        for (t, a) in assignment.iter().enumerate() {
            if let Some(p) = *a {
                taken[p] = true;
                let tr = &mut tracks[t];
                let dt = n.saturating_sub(tr.last_frame).max(1) as f64;
                let v = (points[p] - tr.last) / dt;
                tr.velocity = if tr.samples.len() > 1 { tr.velocity * 0.5 + v * 0.5 } else { v };
                tr.last = points[p];
                tr.last_frame = n;
                tr.samples.push((n, points[p]));
            }
        }
        for (p, &used) in taken.iter().enumerate() {
            if !used {
                tracks.push(Track { samples: vec![(n, points[p])], last: points[p], velocity: DVec3::ZERO, last_frame: n });
            }
        }
    }

    /// Fits the hand and returns its profile, or says what to repeat.
    ///
    /// When it fails with several slots, the other slot phases are tried: if one of them fits,
    /// the error says that the schedule's `slot_phase` does not match the stream (the markers the
    /// device file puts in a frame are not the ones lit in it), instead of asking for a motion the
    /// user already made.
    pub fn finish(mut self) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
        let first = self.finish_with_phase();
        let Err(error) = first else { return first };
        let len = self.hand.slots.len() as u64;
        let phase = self.hand.slot_phase;
        for other in (1..len).map(|d| (phase + d) % len) {
            // Frame n's samples sit in tracks[(n + phase) % len]; under `other` they belong in
            // tracks[(n + other) % len]: the same lists, turned by other − phase.
            self.tracks.rotate_right(((other + len - phase % len) % len) as usize);
            self.hand.slot_phase = other;
            if self.finish_with_phase().is_ok() {
                let why = match error.finger {
                    Some(f) => format!("the {f}: {}", error.message),
                    None => error.message.clone(),
                };
                return Err(fail(
                    None,
                    format!(
                        "the slot schedule does not match the stream: with slot_phase = {other} the calibration fits, the device file says slot_phase = {phase} (check `slot_phase` and `slots` for hand {:?} against the tracker's time-slot setup; docs/device.md); with slot_phase = {phase} the fit says, for {why}",
                        self.hand.name
                    ),
                ));
            }
            self.tracks.rotate_left(((other + len - phase % len) % len) as usize);
        }
        self.hand.slot_phase = phase;
        self.fit_before_failure(error)
    }

    /// When the whole recording fails to fit although every marker was told apart, the frames
    /// of some later motion spoil a required step's fit (a relaxed hand after the last step, a
    /// step not recognised as such). Then the recording is fitted up to 90 %, 80 %, … 20 % of its
    /// frames and at the later steps' starts, the latest end that fits first: the profile is
    /// that fit's, and every optional step it did not get done is reported rejected with the
    /// reason, never silently fitted. `Err(error)` when no end fits.
    fn fit_before_failure(&self, error: CalibrationError) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
        let targets = StepTargets::default();
        let (labelled, labelling_error) = self.labelled_samples();
        if labelling_error.is_some() {
            return Err(error);
        }
        let frames = || labelled.0.iter().flat_map(|s| s.iter().map(|x| x.0));
        let (Some(first), Some(last)) = (frames().min(), frames().max()) else { return Err(error) };
        let (_, cuts) = self.base_steps(&labelled, &targets);
        let mut ends: Vec<u64> = (2..10).map(|k| first + (last - first) * k / 10).collect();
        ends.extend(cuts.contact_start());
        ends.extend(cuts.curl_cut);
        ends.sort_unstable_by(|a, b| b.cmp(a));
        ends.dedup();
        for end in ends {
            let before: Labelled = (std::array::from_fn(|m| labelled.0[m].iter().copied().filter(|x| x.0 < end).collect()), labelled.1.clone());
            let (steps, cuts) = self.base_steps(&before, &targets);
            if let Ok((profile, mut report)) = self.fit(Ok(before.0), cuts, steps, &targets) {
                let why = match error.finger {
                    Some(f) => format!("the {f}: {}", error.message),
                    None => error.message.clone(),
                };
                let reason = format!(
                    "not used: with the frames from {end} on the calibration fails (for {why}); the profile is fitted on the frames before {end}"
                );
                for s in report.steps.iter_mut().filter(|s| !s.required && !s.is_done()) {
                    s.state = StepState::Rejected(reason.clone());
                }
                return Ok((profile, report));
            }
        }
        Err(error)
    }

    fn finish_with_phase(&self) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
        let targets = StepTargets::default();
        let (mut labelled, error) = self.labelled_samples();
        let hold = zero_pose::take_flat_hold(&mut labelled.0, &self.hand.fingers, self.frames_per_s());
        let (steps, cuts) = self.base_steps(&labelled, &targets);
        let (mut profile, mut report) = self.fit(error.map_or(Ok(labelled.0), Err), cuts, steps, &targets)?;
        if let Some(hold) = hold {
            let outcome = zero_pose::fit_zero_pose(&hold, &profile);
            report.steps.insert(0, zero_pose::zero_pose_status(&hold, &outcome));
            profile.zero_pose = outcome.ok();
        }
        Ok((profile, report))
    }

    /// The recording's frame rate from its time stamps (60 Hz without them).
    fn frames_per_s(&self) -> f64 {
        match self.timed {
            Some(((f0, t0), (f1, t1))) if f1 > f0 && t1 > t0 => (f1 - f0) as f64 / (t1 - t0),
            _ => 60.0,
        }
    }

    /// The fit behind [`Calibrator::finish`], without consuming the calibrator: `labelled` are
    /// every marker's samples ([`Calibrator::labelled_samples`], or why they could not be told
    /// apart), `cuts` where the optional later steps start in them ([`Calibrator::base_steps`]),
    /// `steps` the required steps' (and the thumb bending's) statuses so far; the optional
    /// steps' statuses are added from what the fit did with them ([`progress`]).
    fn fit(&self, labelled: Result<[Vec<(u64, DVec3)>; 6], CalibrationError>, cuts: StepCuts, mut steps: Vec<StepOutcome>, targets: &StepTargets) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
        let hand = &self.hand;
        let limits = &self.limits;
        if self.frames_used == 0 {
            return Err(fail(None, format!("the hand target (id {}) was never seen: check `target` in the device file", hand.target)));
        }
        // 1. One sample set per marker (labelled once, by the caller).
        let mut samples = labelled?;

        // 1b. The optional contact step: found by its presses (a tip still in the room while the
        // hand moves), its frames (to where a later step's motion begins) left out of every other
        // fit and fitted alone at the end.
        let contact_limits = self.contact_limits();
        let StepCuts { contact, curl_cut } = cuts;
        let all_samples = contact.map(|span| {
            let own: [Vec<(u64, DVec3)>; 6] = std::array::from_fn(|m| samples[m].iter().copied().filter(|x| in_span(Some(span), x.0)).collect());
            for s in samples.iter_mut() {
                s.retain(|x| !in_span(Some(span), x.0));
            }
            own
        });

        // 2. Long fingers: plane + circle per finger, on the frames before the optional DIP-hold
        // and curl step (see [`props::curl_step_start`]).
        let gap_frames = self.frames_per_s().round().max(1.0) as u64;
        let (circles, swings) = fit_sprawl_arcs(hand, &samples, curl_cut, gap_frames, limits)?;
        // Arcs fitted on the sprawl's swings alone: the tip hold and curl start after them, and
        // the sprawl's status is measured on the frames its fit used.
        let curl_cut = match swings.iter().filter_map(|(_, run)| run.last().map(|s| s.0)).max() {
            Some(end) => {
                let mut used: [Vec<(u64, DVec3)>; 6] = Default::default();
                for (f, _, _, _) in &circles {
                    let m = f.tip_marker().index();
                    used[m] = match swings.iter().find(|(g, _)| g == f) {
                        Some((_, run)) => run.clone(),
                        None => samples[m].iter().copied().filter(|s| curl_cut.is_none_or(|c| s.0 < c)).collect(),
                    };
                }
                self.sprawl_from_swings(used, &swings, &mut steps, targets);
                curl_cut.map(|c| c.max(end + 1))
            }
            None => curl_cut,
        };

        // 3. The hand frame from the arcs: up vector, origin, across.
        let arcs: Vec<fit::Circle3> = circles.iter().map(|(_, c, _, _)| *c).collect();
        let (frame, perp) = hand_frame(hand.side, &arcs, limits)?;
        let (mut long_fingers, mut reports) = long_finger_profiles(hand, &frame, &circles, limits)?;

        // 4b. The optional DIP-hold and curl step: proportions and per-finger couplings.
        let proportions = self.fit_proportions(&mut long_fingers, &circles, &samples, &frame, curl_cut);

        // 5. Thumb: concentric spheres for tip and nail markers of the straight thumb; then the
        // optional bending step, each on its own frames (see [`find_thumb_frames`]).
        let thumb = self.fit_thumb_steps(&frame, &samples, targets, &mut steps, &mut reports)?;

        let mut profile = HandProfile {
            name: hand.name.clone(),
            side: hand.side,
            target: hand.target,
            hand_in_target: frame,
            coupling: Coupling::Paper,
            long_fingers,
            thumb,
            up_conditioning: perp.conditioning,
            zero_pose: None,
        };
        let contact = match (contact, &all_samples) {
            (Some((start, _)), Some(all)) => {
                let fit = calibrate_contact(&profile, hand.tip_offset_mm, all, &self.poses, start, &contact_limits);
                if let Ok(fit) = &fit {
                    fit.apply(&mut profile);
                }
                Some((start, fit))
            }
            _ => None,
        };
        let trial = Trial { samples: &samples, frame: &frame, curl_cut, deltas: circles.iter().map(|(_, c, _, _)| (4.0 * c.rms).max(1.0)).collect(), all_samples: all_samples.as_ref(), contact_limits: &contact_limits };
        steps.extend(self.optional_steps(&trial, &profile, proportions, contact, targets));
        let report = CalibrationReport {
            hand: hand.name.clone(),
            frames_used: self.frames_used,
            frames_without_target: self.frames_without_target,
            points_ignored: self.points_ignored,
            up_conditioning: perp.conditioning,
            fingers: reports,
            steps,
        };
        Ok((profile, report))
    }
}

/// Calibrates one hand from a sequence of frames.
pub fn calibrate<'a>(hand: &HandDevice, frames: impl IntoIterator<Item = &'a Frame>) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
    let mut c = Calibrator::new(hand);
    for f in frames {
        c.add_frame(f);
    }
    c.finish()
}

/// A hand of the device that could not be calibrated.
#[derive(Clone, Debug, PartialEq)]
pub struct HandCalibrationError {
    /// The device hand's name.
    pub hand: String,
    pub error: CalibrationError,
}

impl fmt::Display for HandCalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "hand {:?}: {}", self.hand, self.error)
    }
}

impl std::error::Error for HandCalibrationError {}

/// Calibrates every hand of the device from the same frames: the profile (hands in device order)
/// and each hand's report.
pub fn calibrate_device(device: &DeviceConfig, frames: &[Frame]) -> Result<(Profile, Vec<CalibrationReport>), HandCalibrationError> {
    let mut hands = Vec::with_capacity(device.hands.len());
    let mut reports = Vec::with_capacity(device.hands.len());
    for hand in &device.hands {
        let (profile, report) = calibrate(hand, frames).map_err(|error| HandCalibrationError { hand: hand.name.clone(), error })?;
        hands.push(profile);
        reports.push(report);
    }
    Ok((Profile { hands }, reports))
}
