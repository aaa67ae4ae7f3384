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
use crate::contact::{ContactLimits, ContactStep, calibrate_contact};
use crate::coupling::Coupling;
use crate::device::HandDevice;
use crate::long_finger::{LongFingerGeometry, fibonacci_lengths};
use crate::profile::{FitQuality, HandProfile, LongFingerProfile, ThumbProfile};
use crate::rigid::RigidTransform;
use crate::thumb::ThumbGeometry;
use fingertrack_dtrack::Frame;
use fingertrack_fit as fit;
use glam::{DMat3, DVec3};
use std::fmt;

pub mod progress;
pub mod zero_pose;
pub use progress::{CalibrationProgress, StepPart, StepState, StepStatus, StepTargets};

/// Limits the calibration checks against. The defaults follow docs/method.md and the requirement: at
/// least 40° of arc, enough samples, spread fingers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationLimits {
    pub min_samples: usize,
    pub min_arc_deg: f64,
    pub max_rms_mm: f64,
    /// Minimum conditioning of the common up vector (second-smallest/largest eigenvalue of Σ n nᵀ).
    pub min_up_conditioning: f64,
    pub min_thumb_cone_deg: f64,
    /// A long finger gets its own bending plane (the plane of its calibration arc) only if the
    /// statistical uncertainty of that plane's normal is at most this (degrees); otherwise it
    /// keeps the hand's common up vector. See [`finger_plane_up`].
    pub max_plane_normal_sd_deg: f64,
    /// A finger's own up vector farther than this (degrees) from the common one is not believed
    /// (no finger's flexion plane converges that much; the arc was not a clean hinge motion): the
    /// finger keeps the common up vector.
    pub max_plane_tilt_deg: f64,
    /// Points farther than this from the target are not considered (other hands, reflections).
    pub max_reach_mm: f64,
}

impl Default for CalibrationLimits {
    fn default() -> Self {
        CalibrationLimits {
            min_samples: 30,
            min_arc_deg: 40.0,
            max_rms_mm: 3.0,
            min_up_conditioning: 0.01,
            min_thumb_cone_deg: 15.0,
            max_plane_normal_sd_deg: 0.5,
            max_plane_tilt_deg: 15.0,
            max_reach_mm: 300.0,
        }
    }
}

/// Why a calibration failed, and what the user should do about it.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationError {
    pub finger: Option<Finger>,
    pub message: String,
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.finger {
            Some(finger) => write!(f, "calibration failed for the {finger}: {}", self.message),
            None => write!(f, "calibration failed: {}", self.message),
        }
    }
}

impl std::error::Error for CalibrationError {}

fn fail(finger: Option<Finger>, message: impl Into<String>) -> CalibrationError {
    CalibrationError { finger, message: message.into() }
}

/// What a calibration found, per finger, for the user to read.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationReport {
    pub hand: String,
    pub frames_used: usize,
    pub frames_without_target: usize,
    pub points_ignored: usize,
    pub up_conditioning: f64,
    pub fingers: Vec<FingerReport>,
    /// The optional thumb-bending step (the thumb's metacarpal and proximal lengths measured
    /// separately); `None` when the hand has no thumb.
    pub thumb_bend: Option<ThumbBendStep>,
    /// Every calibration step in order, as [`Calibrator::progress`] sees the whole recording, with
    /// what [`Calibrator::finish`] did with the optional ones: found or not, what each determined
    /// and how well, what to repeat.
    pub steps: Vec<StepStatus>,
    /// The optional DIP-hold and curl step ([`crate::proportions`]): each long finger's phalanx
    /// proportions and DIP/PIP coupling.
    pub proportions: ProportionStep,
    /// The optional contact step (marker offsets and tip radii, [`crate::contact`]).
    pub contact: ContactStep,
}

/// What became of the optional DIP-hold and curl step in a recording.
#[derive(Clone, Debug, PartialEq)]
pub enum ProportionStep {
    /// No long finger's marker leaves its straight sphere after the sprawl
    /// ([`crate::proportions::curl_step_start`]): φ proportions and the paper's coupling.
    NotFound,
    /// Found from frame `first_frame` on (the sprawl's fits use the frames before it); per finger
    /// what each part determined, and what was applied.
    Found { first_frame: u64, fingers: Vec<crate::proportions::FingerProportions> },
}

/// What became of the optional thumb-bending step ([`fit_thumb_links`]) in a recording.
#[derive(Clone, Debug, PartialEq)]
pub enum ThumbBendStep {
    /// The recording has no stretch after the circling where the straight thumb's sphere stops
    /// fitting: metacarpal and proximal keep the equal split of their sum.
    NotFound,
    /// Found in frames `first_frame..=last_frame` and fitted; the links are in the profile.
    Applied { first_frame: u64, last_frame: u64, links: ThumbLinks },
    /// Found but its fit failed a check: the equal split is kept; `message` says what to repeat.
    Rejected { first_frame: u64, last_frame: u64, message: String },
}

#[derive(Clone, Debug, PartialEq)]
pub struct FingerReport {
    pub finger: Finger,
    pub quality: FitQuality,
    /// Long fingers: L = proximal + middle + distal. Thumb: metacarpal + proximal + distal.
    pub length_mm: f64,
    /// Long fingers: the straight MCP-to-marker distance R. Thumb: the tip marker's sphere radius.
    pub radius_mm: f64,
    /// Long fingers: the angle (degrees) between the finger's own up vector and the hand's common
    /// one, `None` when the finger keeps the common one (its arc did not determine its plane well
    /// enough, see [`CalibrationLimits::max_plane_normal_sd_deg`]). Thumb: `None`.
    pub plane_tilt_deg: Option<f64>,
}

impl CalibrationReport {
    /// The short report: one table row per finger and one line of steps, plus what to repeat
    /// for a step that failed. The full report is the [`fmt::Display`] form.
    pub fn summary(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "hand {:?}: {} frames used ({} without the target)", self.hand, self.frames_used, self.frames_without_target);
        let _ = writeln!(s, "  finger   samples   arc/cone°   rms mm   length mm");
        for r in &self.fingers {
            let _ = writeln!(s, "  {:<8} {:>7}   {:>9.1}   {:>6.2}   {:>9.1}", r.finger.name(), r.quality.samples, r.quality.arc_deg, r.quality.rms_mm, r.length_mm);
        }
        let marks: Vec<String> = self
            .steps
            .iter()
            .map(|st| {
                let mark = match &st.state {
                    progress::StepState::Done => "✓",
                    progress::StepState::Missing => "–",
                    progress::StepState::InProgress(_) => "…",
                    progress::StepState::Rejected(_) => "✗",
                };
                format!("{} {mark}", st.step)
            })
            .collect();
        let _ = writeln!(s, "  steps: {}  (✓ done, – not recorded, … partly, ✗ rejected; details: --verbose)", marks.join(", "));
        for st in &self.steps {
            match &st.state {
                progress::StepState::Rejected(why) => {
                    let _ = writeln!(s, "  {} rejected: {why}", st.step);
                }
                progress::StepState::InProgress(_) if st.required => {
                    let _ = writeln!(s, "  {} incomplete: {}", st.step, st.instruction);
                }
                _ => {}
            }
        }
        s
    }
}

impl fmt::Display for CalibrationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "hand {:?}: {} frames used, {} without the target, {} points ignored; up vector conditioning {:.3}",
            self.hand, self.frames_used, self.frames_without_target, self.points_ignored, self.up_conditioning
        )?;
        writeln!(f, "  finger   samples   arc/cone°   rms mm   radius mm   length mm   plane tilt°")?;
        for r in &self.fingers {
            let tilt = match (r.finger, r.plane_tilt_deg) {
                (Finger::Thumb, _) => "-".to_string(),
                (_, Some(t)) => format!("{t:.1}"),
                (_, None) => "common".to_string(),
            };
            writeln!(
                f,
                "  {:<8} {:>7}   {:>9.1}   {:>6.3}   {:>9.2}   {:>9.2}   {:>11}",
                r.finger.name(),
                r.quality.samples,
                r.quality.arc_deg,
                r.quality.rms_mm,
                r.radius_mm,
                r.length_mm,
                tilt
            )?;
        }
        writeln!(f, "  steps found in the recording:")?;
        for step in &self.steps {
            writeln!(f, "    {step}")?;
            for line in &step.details {
                writeln!(f, "      {line}")?;
            }
        }
        Ok(())
    }
}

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
    /// ([`progress::ProportionCache`]).
    proportion_cache: progress::ProportionCache,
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
    fn fit(&self, labelled: Result<[Vec<(u64, DVec3)>; 6], CalibrationError>, cuts: progress::StepCuts, mut steps: Vec<StepStatus>, targets: &StepTargets) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
        let hand = &self.hand;
        let limits = &self.limits;
        if self.frames_used == 0 {
            return Err(fail(None, format!("the hand target (id {}) was never seen: check `target` in the device file", hand.target)));
        }
        // 1. One sample set per marker (labelled once, by the caller).
        let mut samples = labelled?;

        // 1b. The optional contact step comes last: found by its presses (a tip still in the room
        // while the hand moves), cut off before every other fit, fitted at the end.
        let contact_limits = self.contact_limits();
        let progress::StepCuts { contact_start, curl_cut } = cuts;
        let all_samples = contact_start.map(|start| {
            let all = samples.clone();
            for s in samples.iter_mut() {
                s.retain(|x| x.0 < start);
            }
            all
        });

        // 2. Long fingers: plane + circle per finger, on the frames before the optional DIP-hold
        // and curl step (see [`crate::proportions::curl_step_start`]).
        let long: Vec<Finger> = hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        if long.len() < 2 {
            return Err(fail(None, "at least two long fingers are needed to find the hand's up vector (docs/method.md)"));
        }
        let mut circles = Vec::new();
        for &f in &long {
            let seen = samples[f.tip_marker().index()].len();
            let pts: Vec<DVec3> = samples[f.tip_marker().index()].iter().filter(|s| curl_cut.is_none_or(|c| s.0 < c)).map(|s| s.1).collect();
            if pts.len() < limits.min_samples && seen >= limits.min_samples {
                // The marker is there, but what precedes the later steps is no sprawl.
                return Err(fail(
                    Some(f),
                    format!(
                        "no finger sprawl found: its marker is seen in {seen} frames, but the recording does not begin with the calibration motion (only {} samples before the motion that follows, from frame {}). {SPRAWL_HOW}",
                        pts.len(),
                        curl_cut.map_or_else(|| "?".to_string(), |c| c.to_string())
                    ),
                ));
            }
            let c = fit_finger_arc(f, &pts, limits)?;
            let normal_sd = plane_normal_sd(&pts, &c);
            circles.push((f, c, pts.len(), normal_sd));
        }

        // 3. The up vector: common perpendicular of the arc-plane normals, pointing to the target.
        let normals: Vec<DVec3> = circles.iter().map(|(_, c, _, _)| c.normal).collect();
        let perp = fit::common_perpendicular(&normals).map_err(|e| fail(None, format!("could not find the up vector: {e}")))?;
        if !(perp.conditioning >= limits.min_up_conditioning) {
            return Err(fail(
                None,
                format!(
                    "the fingers' flexion planes are (nearly) parallel (conditioning {:.4} < {}): spread the fingers wide while moving them up and down",
                    perp.conditioning, limits.min_up_conditioning
                ),
            ));
        }
        let mcp_mean = circles.iter().map(|(_, c, _, _)| c.center).sum::<DVec3>() / circles.len() as f64;
        let mut up = perp.direction.normalize();
        if up.dot(-mcp_mean) < 0.0 {
            up = -up;
        }

        // 4. Hand frame: origin index MCP (or the first long finger), y toward the little finger (right hand: negated).
        let origin = circles[0].1.center;
        let far = circles.last().map(|(_, c, _, _)| c.center).unwrap_or(origin);
        let across = far - origin;
        let across = across - up * up.dot(across);
        if across.length() < 5.0 {
            return Err(fail(None, "the base joints of the fingers coincide: the arcs do not belong to different fingers"));
        }
        let toward_little = across.normalize();
        let y = match hand.side {
            Side::Right => -toward_little,
            Side::Left => toward_little,
        };
        let z = up;
        let x = y.cross(z).normalize();
        let y = z.cross(x);
        let frame = RigidTransform::new(DMat3::from_cols(x, y, z), origin);
        // Check the long fingers really point along +x (the circle samples lie distal of the MCPs on average).
        let sign = hand.side.thumbward_sign();

        let mut long_fingers = Vec::new();
        let mut reports = Vec::new();
        for (f, c, n, normal_sd) in &circles {
            let mcp = frame.inverse_transform_point(c.center);
            let length = c.radius - hand.tip_offset_mm;
            if !(length > 20.0 && length < 150.0) {
                return Err(fail(
                    Some(*f),
                    format!(
                        "fitted finger length {length:.1} mm is implausible (radius {:.1} mm, tip offset {} mm): repeat with the finger straight",
                        c.radius, hand.tip_offset_mm
                    ),
                ));
            }
            let own_up = finger_plane_up(frame.inverse_transform_vector(c.normal), *normal_sd, limits);
            let geometry = LongFingerGeometry::new(mcp, own_up.unwrap_or(DVec3::Z), DVec3::X, sign, fibonacci_lengths(length), hand.tip_offset_mm);
            let quality = FitQuality { samples: *n, arc_deg: c.arc_deg, rms_mm: c.rms };
            long_fingers.push(LongFingerProfile { finger: *f, geometry, tip_radius: f.default_tip_radius_mm(), quality, coupling: None });
            let plane_tilt_deg = own_up.map(|u| u.angle_between(DVec3::Z).to_degrees());
            reports.push(FingerReport { finger: *f, quality, length_mm: length, radius_mm: c.radius, plane_tilt_deg });
        }

        // 4b. The optional DIP-hold and curl step: proportions and per-finger couplings.
        let proportions = match curl_cut {
            None => ProportionStep::NotFound,
            Some(cut) => {
                let mut fingers = Vec::new();
                for (lf, (_, c, _, _)) in long_fingers.iter_mut().zip(&circles) {
                    let after: Vec<(u64, DVec3)> =
                        samples[lf.finger.tip_marker().index()].iter().filter(|s| s.0 >= cut).map(|s| (s.0, frame.inverse_transform_point(s.1))).collect();
                    let p = self.proportion_cache.fit_finger(lf.finger, &mut lf.geometry, after, (4.0 * c.rms).max(1.0), limits);
                    lf.coupling = p.coupling;
                    fingers.push(p);
                }
                ProportionStep::Found { first_frame: cut, fingers }
            }
        };

        // 5. Thumb: concentric spheres for tip and nail markers of the straight thumb; then the
        // optional bending step at the end of the recording (see [`thumb_bend_start`]).
        let mut thumb_bend = None;
        let thumb = if hand.has_finger(Finger::Thumb) {
            if !hand.has_thumb_nail() {
                return Err(fail(
                    Some(Finger::Thumb),
                    "the thumb needs its nail marker (thumb_nail) in the device's schedule to be calibrated: add it, or leave the thumb out of `fingers`",
                ));
            }
            let tip: Vec<(u64, DVec3)> = samples[MarkerSite::ThumbTip.index()].clone();
            let nail: Vec<(u64, DVec3)> = samples[MarkerSite::ThumbNail.index()].clone();
            let bend_start = thumb_bend_start(&tip, &nail, limits);
            let straight = |s: &[(u64, DVec3)]| -> Vec<(u64, DVec3)> { s.iter().copied().filter(|x| bend_start.is_none_or(|b| x.0 < b)).collect() };
            let (mut profile, report) = fit_thumb(hand, &frame, &straight(&tip), &straight(&nail), limits)?;
            reports.insert(0, report);
            thumb_bend = Some(match bend_start {
                None => ThumbBendStep::NotFound,
                Some(b) => {
                    let pairs = marker_pairs(&tip, &nail, b);
                    let first_frame = b;
                    let last_frame = tip.last().map_or(b, |x| x.0).max(nail.last().map_or(b, |x| x.0));
                    let in_hand: Vec<(DVec3, DVec3)> = pairs.iter().map(|(t, n)| (frame.inverse_transform_point(*t), frame.inverse_transform_point(*n))).collect();
                    match fit_thumb_links(&profile.geometry, &in_hand, limits) {
                        Ok(links) => {
                            profile.geometry = links.apply(&profile.geometry);
                            ThumbBendStep::Applied { first_frame, last_frame, links }
                        }
                        Err(e) => ThumbBendStep::Rejected { first_frame, last_frame, message: e.message },
                    }
                }
            });
            if let (Some(outcome), Some(status)) = (&thumb_bend, steps.iter_mut().find(|s| s.step == progress::THUMB_BENDING)) {
                progress::thumb_bending_outcome(status, outcome);
            }
            Some(profile)
        } else {
            None
        };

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
        let contact = match (contact_start, &all_samples) {
            (Some(start), Some(all)) => {
                let step = calibrate_contact(&profile, hand.tip_offset_mm, all, &self.poses, start, &contact_limits);
                if let ContactStep::Fitted(fit) = &step {
                    fit.apply(&mut profile);
                }
                step
            }
            _ => ContactStep::NotFound,
        };
        let trial = progress::Trial { samples: &samples, frame: &frame, curl_cut, deltas: circles.iter().map(|(_, c, _, _)| (4.0 * c.rms).max(1.0)).collect(), all_samples: all_samples.as_ref(), contact_limits: &contact_limits };
        steps.extend(self.optional_steps(&trial, &profile, &proportions, &contact, targets));
        let report = CalibrationReport {
            hand: hand.name.clone(),
            frames_used: self.frames_used,
            frames_without_target: self.frames_without_target,
            points_ignored: self.points_ignored,
            up_conditioning: perp.conditioning,
            fingers: reports,
            thumb_bend,
            steps,
            proportions,
            contact,
        };
        Ok((profile, report))
    }
}

/// Statistical standard deviation (radians) of a fitted arc's plane normal: the out-of-plane
/// scatter `plane_rms` over the square root of the samples times the arc's smaller in-plane
/// spread (the normal tilts most easily about the arc's long chord). Samples are taken as
/// independent, so this is a lower bound when the errors are correlated in time.
fn plane_normal_sd(pts: &[DVec3], c: &fit::Circle3) -> f64 {
    let n = pts.len() as f64;
    let mean = pts.iter().sum::<DVec3>() / n;
    let mut m = DMat3::ZERO;
    for p in pts {
        let d = *p - mean;
        let d = d - c.normal * c.normal.dot(d);
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let (values, _) = fit::symmetric_eigen3(m / n);
    // values ascending: [≈0 (the normal), smaller in-plane, larger in-plane].
    let spread = values[1].max(0.0).sqrt();
    if spread > 0.0 { c.plane_rms / (n.sqrt() * spread) } else { f64::INFINITY }
}

/// A long finger's own up vector (hand coordinates) from the normal of its calibration arc's plane
/// (hand coordinates): the direction in that plane closest to the common up vector (hand z), so
/// that it is oriented like it. `None` — keep the common up vector — when the normal's standard
/// deviation `normal_sd` (radians) exceeds [`CalibrationLimits::max_plane_normal_sd_deg`] or the
/// plane tilts more than [`CalibrationLimits::max_plane_tilt_deg`] from the common up vector.
///
/// The paper assumes every finger bends in a plane that contains one common up vector; a real
/// finger's flexion plane converges toward the middle finger by a few degrees, and its arc shows it.
pub fn finger_plane_up(arc_normal: DVec3, normal_sd: f64, limits: &CalibrationLimits) -> Option<DVec3> {
    if !(normal_sd.is_finite() && normal_sd.to_degrees() <= limits.max_plane_normal_sd_deg) {
        return None;
    }
    let n = arc_normal.try_normalize()?;
    let up = (DVec3::Z - n * n.dot(DVec3::Z)).try_normalize()?;
    (up.angle_between(DVec3::Z).to_degrees() <= limits.max_plane_tilt_deg).then_some(up)
}

/// What to record when the finger sprawl is missing.
const SPRAWL_HOW: &str = "Record the calibration motion: hand target and markers visible, spread the fingers wide and, keeping them straight, move them up and down from the knuckles several times, each through 60° or more; then circle the straight thumb (docs/calibration.md)";

fn fit_finger_arc(f: Finger, pts: &[DVec3], limits: &CalibrationLimits) -> Result<fit::Circle3, CalibrationError> {
    if pts.len() < limits.min_samples {
        return Err(fail(
            Some(f),
            format!("only {} samples of its marker (need {}): repeat the motion with the marker visible", pts.len(), limits.min_samples),
        ));
    }
    let c = fit::fit_circle_3d(pts).map_err(|e| fail(Some(f), format!("circle fit failed ({e}): move the straight finger up and down")))?;
    if c.arc_deg < limits.min_arc_deg / 2.0 {
        return Err(fail(
            Some(f),
            format!("no finger sprawl found: the straight finger moved through only {:.0}° (need {:.0}°). {SPRAWL_HOW}", c.arc_deg, limits.min_arc_deg),
        ));
    }
    if c.arc_deg < limits.min_arc_deg {
        return Err(fail(
            Some(f),
            format!(
                "the finger moved through only {:.0}° (need {:.0}°): move the straight fingers further up and down",
                c.arc_deg, limits.min_arc_deg
            ),
        ));
    }
    if c.rms > limits.max_rms_mm {
        return Err(fail(
            Some(f),
            format!("the marker is {:.1} mm RMS off a circle (limit {}): keep the finger straight during the motion", c.rms, limits.max_rms_mm),
        ));
    }
    Ok(c)
}

/// Labels the tracks of a slot that lights several markers.
fn label_tracks(hand: &HandDevice, slot: &[MarkerSite], tracks: &[&Track], out: &mut [Vec<(u64, DVec3)>; 6]) -> Result<(), CalibrationError> {
    let mut free: Vec<usize> = (0..tracks.len()).collect();
    let mean = |t: &Track| t.samples.iter().map(|s| s.1).sum::<DVec3>() / t.samples.len() as f64;
    // The thumb pair: the two tracks whose mutual distance is short and steady.
    if slot.contains(&MarkerSite::ThumbTip) && slot.contains(&MarkerSite::ThumbNail) {
        let mut best: Option<(f64, usize, usize)> = None;
        for a in 0..tracks.len() {
            for b in (a + 1)..tracks.len() {
                if let Some((mean_d, sd)) = pair_distance(tracks[a], tracks[b])
                    && mean_d < 45.0
                {
                    let score = sd + 0.05 * mean_d;
                    if best.is_none_or(|(s, _, _)| score < s) {
                        best = Some((score, a, b));
                    }
                }
            }
        }
        let (_, a, b) = best.ok_or_else(|| {
            fail(Some(Finger::Thumb), "could not find the two thumb markers (a pair of points a steady 10–40 mm apart) in their slot")
        })?;
        // The tip is farther from the target than the nail.
        let (tip, nail) = if mean(tracks[a]).length() >= mean(tracks[b]).length() { (a, b) } else { (b, a) };
        out[MarkerSite::ThumbTip.index()] = tracks[tip].samples.clone();
        out[MarkerSite::ThumbNail.index()] = tracks[nail].samples.clone();
        free.retain(|&i| i != a && i != b);
    } else if let Some(&m) = slot.iter().find(|m| m.finger() == Finger::Thumb) {
        // One thumb marker among long fingers: the track farthest from the others' common circle fit is the thumb's;
        // take the track whose samples fit a circle worst.
        let worst = *free
            .iter()
            .max_by(|&&a, &&b| circle_rms(tracks[a]).total_cmp(&circle_rms(tracks[b])))
            .ok_or_else(|| fail(Some(Finger::Thumb), "no thumb track"))?;
        out[m.index()] = tracks[worst].samples.clone();
        free.retain(|&i| i != worst);
    }
    // Long fingers: order along the hand's y axis. The up vector from these tracks' own arcs
    // (their planes all contain it) and the distal direction from MCP toward the arc.
    let long: Vec<MarkerSite> = slot.iter().copied().filter(|m| m.finger() != Finger::Thumb).collect();
    if long.is_empty() {
        return Ok(());
    }
    if long.len() == 1 {
        out[long[0].index()] = tracks[free[0]].samples.clone();
        return Ok(());
    }
    let mut fits = Vec::new();
    for &i in &free {
        let pts: Vec<DVec3> = tracks[i].samples.iter().map(|s| s.1).collect();
        let c = fit::fit_circle_3d(&pts).map_err(|e| fail(Some(long[0].finger()), format!("could not fit a finger arc ({e})")))?;
        fits.push((i, c, mean(tracks[i])));
    }
    let normals: Vec<DVec3> = fits.iter().map(|f| f.1.normal).collect();
    let perp = fit::common_perpendicular(&normals).map_err(|e| fail(None, format!("could not find the up vector: {e}")))?;
    let centre = fits.iter().map(|f| f.1.center).sum::<DVec3>() / fits.len() as f64;
    let mut up = perp.direction;
    if up.dot(-centre) < 0.0 {
        up = -up;
    }
    let distal = fits.iter().map(|f| f.2 - f.1.center).sum::<DVec3>();
    let distal = (distal - up * up.dot(distal)).normalize_or_zero();
    // y = z × x: toward the thumb for a right hand, toward the little finger for a left hand.
    let y = up.cross(distal);
    let thumbward = y * hand.side.thumbward_sign();
    fits.sort_by(|a, b| b.1.center.dot(thumbward).total_cmp(&a.1.center.dot(thumbward)));
    for (m, f) in long.iter().zip(&fits) {
        out[m.index()] = tracks[f.0].samples.clone();
    }
    Ok(())
}

fn circle_rms(t: &Track) -> f64 {
    let pts: Vec<DVec3> = t.samples.iter().map(|s| s.1).collect();
    fit::fit_circle_3d(&pts).map(|c| c.rms).unwrap_or(f64::INFINITY)
}

/// Mean and standard deviation of the distance between two tracks over the frames both were seen.
fn pair_distance(a: &Track, b: &Track) -> Option<(f64, f64)> {
    let mut j = 0;
    let (mut s, mut s2, mut n) = (0.0, 0.0, 0usize);
    for &(fa, pa) in &a.samples {
        while j < b.samples.len() && b.samples[j].0 < fa {
            j += 1;
        }
        if j < b.samples.len() && b.samples[j].0 == fa {
            let d = (pa - b.samples[j].1).length();
            s += d;
            s2 += d * d;
            n += 1;
        }
    }
    if n < 5 {
        return None;
    }
    let mean = s / n as f64;
    Some((mean, (s2 / n as f64 - mean * mean).max(0.0).sqrt()))
}

/// Where the optional thumb-bending step starts (its first frame number), or `None`.
///
/// The rule: fit the straight thumb's concentric spheres (tip and nail) to the samples before the
/// current cut (at first all of them), and call a tip sample *inside* when it lies more than
/// δ = max(1 mm, 4 × 1.4826 × the median absolute deviation of the straight samples' residuals)
/// inside the tip's sphere, as a thumb bent at its MCP does (50° of MCP flexion pulls the tip
/// ~10 mm in; the straight thumb stays on its sphere whatever the circling does). The step starts
/// at the inside sample after which 90 % of all inside samples lie (the step comes last); the cut
/// moves there and the fit is repeated (at most 5 times, until the cut stays). Fewer than
/// max(8, `min_samples`/3) inside samples (time-division slots see each marker in only some
/// frames), or too few straight samples before the cut to fit: no step.
pub fn thumb_bend_start(tip: &[(u64, DVec3)], nail: &[(u64, DVec3)], limits: &CalibrationLimits) -> Option<u64> {
    let mut cut: Option<u64> = None;
    for _ in 0..5 {
        let before = |s: &[(u64, DVec3)]| -> Vec<DVec3> { s.iter().filter(|x| cut.is_none_or(|c| x.0 < c)).map(|x| x.1).collect() };
        let (tp, np) = (before(tip), before(nail));
        if tp.len() < limits.min_samples || np.len() < limits.min_samples {
            return None;
        }
        let (centre, radii, _) = fit::fit_concentric_spheres(&[&tp, &np]).ok()?;
        let residual = |p: DVec3| (p - centre).length() - radii[0];
        let mut straight: Vec<f64> = tp.iter().map(|p| residual(*p)).collect();
        let median = median_of(&mut straight);
        let mut dev: Vec<f64> = straight.iter().map(|e| (e - median).abs()).collect();
        let delta = (4.0 * 1.4826 * median_of(&mut dev)).max(1.0);
        let inside: Vec<u64> = tip.iter().filter(|x| residual(x.1) - median < -delta).map(|x| x.0).collect();
        if inside.len() < (limits.min_samples / 3).max(8) {
            return cut;
        }
        let start = inside[inside.len() / 10];
        if cut == Some(start) {
            break;
        }
        cut = Some(start);
    }
    cut
}

/// The median (upper middle) of `v`, sorted in place; 0 for none.
pub(crate) fn median_of(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// (tip, nail) marker pairs of the frames from `from` on: each nail sample with the tip at its
/// frame, the same frame's or linearly interpolated between the tip samples on either side when
/// both are within 12 frames (time-division slots light the two markers in different frames).
fn marker_pairs(tip: &[(u64, DVec3)], nail: &[(u64, DVec3)], from: u64) -> Vec<(DVec3, DVec3)> {
    let mut out = Vec::new();
    let mut j = 0;
    for &(fn_, pn) in nail.iter().filter(|x| x.0 >= from) {
        while j + 1 < tip.len() && tip[j + 1].0 <= fn_ {
            j += 1;
        }
        let Some(&(f0, p0)) = tip.get(j) else { break };
        if f0 == fn_ {
            out.push((p0, pn));
        } else if let Some(&(f1, p1)) = tip.get(j + 1)
            && f0 < fn_
            && fn_ < f1
            && fn_ - f0 <= 12
            && f1 - fn_ <= 12
        {
            let w = (fn_ - f0) as f64 / (f1 - f0) as f64;
            out.push((p0.lerp(p1, w), pn));
        }
    }
    out
}

fn fit_thumb(
    hand: &HandDevice,
    frame: &RigidTransform,
    tip: &[(u64, DVec3)],
    nail: &[(u64, DVec3)],
    limits: &CalibrationLimits,
) -> Result<(ThumbProfile, FingerReport), CalibrationError> {
    let thumb = Some(Finger::Thumb);
    for (name, s) in [("tip", tip), ("nail", nail)] {
        if s.len() < limits.min_samples {
            return Err(fail(
                thumb,
                format!("only {} samples of the thumb {name} marker (need {}): circle the straight thumb with both markers visible", s.len(), limits.min_samples),
            ));
        }
    }
    let tip_pts: Vec<DVec3> = tip.iter().map(|s| s.1).collect();
    let nail_pts: Vec<DVec3> = nail.iter().map(|s| s.1).collect();
    let (cmc_t, radii, rms) = fit::fit_concentric_spheres(&[&tip_pts, &nail_pts])
        .map_err(|e| fail(thumb, format!("sphere fit failed ({e}): circle the straight thumb about its base")))?;
    if rms > limits.max_rms_mm {
        return Err(fail(thumb, format!("the thumb markers are {rms:.1} mm RMS off their spheres (limit {}): keep the thumb straight while circling it", limits.max_rms_mm)));
    }
    let (r1, r2) = (radii[0], radii[1]);
    // Straight thumb: r1 = S + distal + t, r2² = (S + along)² + above², with S = metacarpal + proximal.
    let [along, above] = hand.thumb_nail_mm;
    let t = hand.tip_offset_mm;
    let s_sq = r2 * r2 - above * above;
    if !(s_sq > 0.0) {
        return Err(fail(thumb, "the nail marker sphere is smaller than its offset above the axis: check thumb_nail_mm"));
    }
    let s = s_sq.sqrt() - along;
    let distal = r1 - t - s;
    if !(s > 20.0 && s < 200.0 && distal > 5.0 && distal < 60.0) {
        return Err(fail(
            thumb,
            format!(
                "implausible thumb lengths (metacarpal + proximal {s:.1} mm, distal {distal:.1} mm from sphere radii {r1:.1} and {r2:.1} mm): keep the thumb straight and check tip_offset_mm / thumb_nail_mm"
            ),
        ));
    }
    // Cone covered: twice the largest angle of a tip direction from their mean.
    let dirs: Vec<DVec3> = tip_pts.iter().map(|p| (*p - cmc_t).normalize_or_zero()).collect();
    let mean_dir = dirs.iter().sum::<DVec3>().normalize_or_zero();
    let cone = 2.0 * dirs.iter().map(|d| d.dot(mean_dir).clamp(-1.0, 1.0).acos()).fold(0.0, f64::max).to_degrees();
    if cone < limits.min_thumb_cone_deg {
        return Err(fail(thumb, format!("the thumb moved through a cone of only {cone:.0}° (need {:.0}°): circle the straight thumb wider", limits.min_thumb_cone_deg)));
    }
    // Calibrated bending-plane normal: CMC, tip and nail of nearly simultaneous samples, sign-aligned.
    let mut normal_sum = DVec3::ZERO;
    let mut j = 0;
    for &(fn_, pn) in nail {
        while j + 1 < tip.len() && tip[j + 1].0 <= fn_ {
            j += 1;
        }
        let candidates = [j, (j + 1).min(tip.len() - 1)];
        let best = candidates.iter().min_by_key(|&&k| tip[k].0.abs_diff(fn_)).copied().unwrap_or(j);
        if tip[best].0.abs_diff(fn_) > 3 {
            continue;
        }
        let n = (tip[best].1 - cmc_t).cross(pn - cmc_t);
        if n.length() > 1e-6 {
            normal_sum += n.normalize();
        }
    }
    if normal_sum.length() < 1e-6 {
        return Err(fail(thumb, "could not find the thumb's bending plane: the tip and nail markers must be seen close in time"));
    }
    let plane_normal = frame.inverse_transform_vector(normal_sum.normalize());
    let geometry = ThumbGeometry {
        cmc: frame.inverse_transform_point(cmc_t),
        lengths: [s / 2.0, s / 2.0, distal],
        tip_offset: t,
        nail: hand.thumb_nail_mm,
        plane_normal,
    };
    let quality = FitQuality { samples: tip.len() + nail.len(), arc_deg: cone, rms_mm: rms };
    let report = FingerReport { finger: Finger::Thumb, quality, length_mm: s + distal, radius_mm: r1, plane_tilt_deg: None };
    Ok((ThumbProfile { geometry, tip_radius: Finger::Thumb.default_tip_radius_mm(), quality }, report))
}

/// What the optional thumb-link step measured: the paper's straight-thumb circle
/// gives only metacarpal + proximal as a sum (split equally); bending the thumb's MCP with its base
/// still makes the IP joint, known from the two markers alone ([`crate::thumb::ip_from_markers`]),
/// circle the MCP: the circle's centre is the MCP, its radius the proximal link, and the MCP's
/// distance from the calibrated CMC the metacarpal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbLinks {
    pub metacarpal_mm: f64,
    pub proximal_mm: f64,
    /// The fitted MCP centre (hand coordinates).
    pub mcp: DVec3,
    /// IP samples used, the arc they cover (degrees) and their RMS distance from the circle (mm).
    pub quality: FitQuality,
    /// metacarpal + proximal minus the sum the straight-thumb circle measured (mm).
    pub sum_mismatch_mm: f64,
}

impl ThumbLinks {
    /// The thumb geometry with the two measured links instead of the equal split.
    pub fn apply(&self, geometry: &ThumbGeometry) -> ThumbGeometry {
        ThumbGeometry { lengths: [self.metacarpal_mm, self.proximal_mm, geometry.lengths[2]], ..*geometry }
    }
}

/// Largest disagreement (mm) allowed between metacarpal + proximal from the thumb-link step and
/// the sum from the straight-thumb circle: beyond it the base moved or the markers slipped.
pub const MAX_THUMB_SUM_MISMATCH_MM: f64 = 5.0;
/// Smallest MCP bending arc (degrees) the thumb-link step accepts.
pub const MIN_THUMB_LINK_ARC_DEG: f64 = 25.0;

/// The optional thumb-link step: `markers` are (tip, nail) marker pairs of one frame each, in the
/// hand coordinates of the calibrated `geometry` (the straight-thumb calibration's), recorded
/// while the thumb bends at its MCP with the metacarpal still. Frames whose IP cannot be placed
/// are skipped (counted in nothing but the sample count). Errors say what to repeat.
pub fn fit_thumb_links(geometry: &ThumbGeometry, markers: &[(DVec3, DVec3)], limits: &CalibrationLimits) -> Result<ThumbLinks, CalibrationError> {
    let thumb = Some(Finger::Thumb);
    let ips: Vec<DVec3> = markers.iter().filter_map(|(t, n)| crate::thumb::ip_from_markers(geometry, *t, *n)).collect();
    if ips.len() < limits.min_samples {
        return Err(fail(
            thumb,
            format!("thumb-link step: only {} usable frames of both thumb markers (need {}): bend the thumb at its middle joint with both markers visible", ips.len(), limits.min_samples),
        ));
    }
    let c = fit::fit_circle_3d(&ips).map_err(|e| fail(thumb, format!("thumb-link step: circle fit failed ({e}): bend the thumb at its middle joint, keeping its base still")))?;
    if c.arc_deg < MIN_THUMB_LINK_ARC_DEG {
        return Err(fail(thumb, format!("thumb-link step: the thumb bent through only {:.0}° (need {MIN_THUMB_LINK_ARC_DEG:.0}°): bend it further at its middle joint", c.arc_deg)));
    }
    if c.rms > limits.max_rms_mm {
        return Err(fail(thumb, format!("thumb-link step: the IP joint is {:.1} mm RMS off a circle (limit {}): keep the thumb's base and tip joint still", c.rms, limits.max_rms_mm)));
    }
    let metacarpal = (c.center - geometry.cmc).length();
    let proximal = c.radius;
    let sum_mismatch_mm = metacarpal + proximal - (geometry.lengths[0] + geometry.lengths[1]);
    if !(metacarpal > 15.0 && metacarpal < 90.0 && proximal > 15.0 && proximal < 70.0) || sum_mismatch_mm.abs() > MAX_THUMB_SUM_MISMATCH_MM {
        return Err(fail(
            thumb,
            format!(
                "thumb-link step: implausible links (metacarpal {metacarpal:.1} mm, proximal {proximal:.1} mm; their sum is {sum_mismatch_mm:+.1} mm off the straight thumb's): keep the thumb's base still and bend only its middle joint"
            ),
        ));
    }
    Ok(ThumbLinks { metacarpal_mm: metacarpal, proximal_mm: proximal, mcp: c.center, quality: FitQuality { samples: ips.len(), arc_deg: c.arc_deg, rms_mm: c.rms }, sum_mismatch_mm })
}

/// Calibrates one hand from a sequence of frames.
pub fn calibrate<'a>(hand: &HandDevice, frames: impl IntoIterator<Item = &'a Frame>) -> Result<(HandProfile, CalibrationReport), CalibrationError> {
    let mut c = Calibrator::new(hand);
    for f in frames {
        c.add_frame(f);
    }
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thumb::{ThumbAngles, forward};

    /// A planar thumb with unequal links (metacarpal 1.6× the proximal) bending its MCP 0–50°:
    /// the step recovers both links to 0.3 mm from markers with ±0.25 mm noise, given the
    /// straight-thumb calibration's equal split of their sum.
    #[test]
    fn thumb_link_step_recovers_unequal_links() {
        let truth = ThumbGeometry { cmc: DVec3::new(-45.0, 27.0, -20.0), lengths: [44.0, 27.5, 26.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::new(0.0, 0.6, 0.8).normalize() };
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
}
