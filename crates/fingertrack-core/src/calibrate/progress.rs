//! How far a calibration has come, step by step (guided calibration).
//!
//! [`Calibrator::progress`] looks at the samples a [`Calibrator`] holds so far — without
//! consuming it — and returns one [`StepOutcome`] per calibration step, in the order a user does
//! them: what the step determines, how much of it is covered (per finger: arc or cone covered
//! against what is needed, samples, fit RMS, how well the fitted joint centre is determined),
//! whether it is missing, in progress, done or rejected, and what to do. The live guide
//! (`fingertrack calibrate --live`) shows it while the user moves; [`CalibrationReport::steps`]
//! holds the same list for a recording.
//!
//! A step is *done* (well determined) when, for each of its parts, the samples reach
//! [`CalibrationLimits::min_samples`], the arc or cone reaches its target in [`StepTargets`]
//! (above the minimum the calibration accepts), the fitted joint centre's standard deviation is
//! at most the target, and the fit passes the calibration's checks. The standard deviation of a
//! fitted centre is the statistical one: σ / √λ_min of the centre's normal matrix, with the radii
//! profiled out (see [`circle_centre_sd`], [`sphere_centre_sd`]) and σ the fit's RMS residual,
//! at least [`StepTargets::noise_floor_mm`] (a near-perfect fit to few points does not make a
//! short arc well determined).
//!
//! The steps, in the order they are recorded: [`FINGER_SPRAWL`] and [`THUMB_CIRCLING`]
//! (required), then the optional [`THUMB_BENDING`], [`FINGER_TIP_HOLD`], [`FINGER_CURL`],
//! [`TIP_PRESS`] and [`PINCH`]. The first three are measured on the samples directly; the last
//! four need the hand frame and fingers of the required steps, so their statuses are what the
//! fit of [`Calibrator::finish`] did with them ([`props::fit_finger`] per long
//! finger, [`contact::calibrate_contact`]), run by [`Calibrator::progress_with`] once one
//! of them is found in the samples. Each step is found by its own motion ([`StepCuts`]): the
//! contact step's frames are left out of every other fit, the tip hold and curl end the sprawl's
//! samples wherever they are, and the statuses are measured on the same samples the fits use.

use super::*;
use contact::find_contact_start;
pub use super::limits::{MIN_MOTION_MM, StepTargets, motion_extent_mm};
pub use super::status::{CalibrationProgress, FINGER_CURL, FINGER_SPRAWL, FINGER_TIP_HOLD, PINCH, StepPart, StepState, StepOutcome, THUMB_BENDING, THUMB_CIRCLING, TIP_PRESS};
pub use fingertrack_fit::{circle_centre_sd, sphere_centre_sd};

/// Where the optional later steps are in the labelled samples: the contact step's frames, from
/// its first press ([`find_contact_start`]) to where a later step's own motion begins after its
/// last press ([`Calibrator::contact_span`]; to the end of the samples when none does), and the
/// tip-hold/curl step's first frame ([`props::curl_step_start`], the earliest finger's) in the
/// samples outside the contact step, before or after it; found once per [`Calibrator::finish`]
/// or progress call and used by both the statuses and the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepCuts {
    /// (first frame, end): the end exclusive, `None` for the end of the samples.
    pub contact: Option<(u64, Option<u64>)>,
    pub curl_cut: Option<u64>,
}

impl StepCuts {
    /// The contact step's first frame.
    pub fn contact_start(&self) -> Option<u64> {
        self.contact.map(|c| c.0)
    }

    /// True when `frame` belongs to the contact step.
    pub fn in_contact(&self, frame: u64) -> bool {
        self.contact.is_some_and(|(start, end)| frame >= start && end.is_none_or(|e| frame < e))
    }
}

/// True when `frame` lies in the span (first frame, exclusive end or `None` for the end).
pub(crate) fn in_span(span: Option<(u64, Option<u64>)>, frame: u64) -> bool {
    span.is_some_and(|(start, end)| frame >= start && end.is_none_or(|e| frame < e))
}

impl Calibrator {
    /// The calibration's progress with the default [`StepTargets`]. Cheap enough to call a few
    /// times a second during a live calibration (a few fits over the samples so far); never
    /// panics, whatever the frames held.
    pub fn progress(&self) -> CalibrationProgress {
        self.progress_with(&StepTargets::default())
    }

    /// The calibration's progress against `targets`.
    ///
    /// The required steps and the thumb bending are measured on the samples directly (those
    /// `finish` fits them to: before the later steps). The later optional steps (tip hold,
    /// curl, press, pinch) need the hand frame and the fingers the required steps determine:
    /// once one of them is found in the samples (the tip-hold/curl step's or the contact step's
    /// start), the whole fit of [`Calibrator::finish`] runs on the samples so far and their
    /// statuses are what it did with each, so a step shown done is one `finish` applies, well
    /// determined. Before, or while the required steps cannot be fitted, they are missing.
    /// Then a call costs about what `finish` does (see the `calibrate_progress` bench).
    pub fn progress_with(&self, targets: &StepTargets) -> CalibrationProgress {
        let (labelled, error) = self.labelled_samples();
        let (mut steps, cuts) = self.base_steps(&labelled, targets);
        let doing = self.doing(&labelled, &cuts, &steps);
        let later_found = cuts.contact.is_some() || cuts.curl_cut.is_some();
        match later_found.then(|| self.fit(error.map_or_else(|| Ok(labelled.0.clone()), Err), cuts, steps.clone(), targets)) {
            Some(Ok((_, report))) => steps = report.steps,
            _ => steps.extend(self.optional_placeholders()),
        }
        CalibrationProgress {
            hand: self.hand.name.clone(),
            frames_used: self.frames_used,
            frames_without_target: self.frames_without_target,
            points_ignored: self.points_ignored,
            steps,
            doing,
        }
    }

    /// The statuses of the steps measured on the samples directly: the sprawl, and for a hand
    /// with a thumb its circling and bending; each on the samples [`Calibrator::finish`] fits it
    /// to (before the contact step, the sprawl also before the tip hold and curl). Also whether
    /// a later optional step was found (the tip hold/curl's or the contact step's start).
    pub(crate) fn base_steps(&self, (all, problems): &Labelled, targets: &StepTargets) -> (Vec<StepOutcome>, StepCuts) {
        let contact = self.contact_span(all);
        let mut samples = all.clone();
        samples.iter_mut().for_each(|s| s.retain(|x| !in_span(contact, x.0)));
        let long: Vec<Finger> = self.hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        let curl_cut = long.iter().filter_map(|f| props::curl_step_start(&samples[f.tip_marker().index()], &self.limits)).min();
        let mut sprawl = samples.clone();
        if let Some(cut) = curl_cut {
            for f in &long {
                sprawl[f.tip_marker().index()].retain(|x| x.0 < cut);
            }
        }
        let mut steps = vec![self.sprawl_status(&(sprawl, problems.clone()), targets)];
        if self.hand.has_finger(Finger::Thumb) {
            let found = self.thumb_frames(&samples);
            steps.push(self.thumb_circling_status(&(samples, problems.clone()), &found, targets));
            steps.push(self.thumb_bending_status(&found, targets, None));
        }
        (steps, StepCuts { contact, curl_cut })
    }

    /// The contact step's frames in the labelled samples (target coordinates): from its start
    /// ([`find_contact_start`]) to the first frame after its last press at which a long finger
    /// begins a motion of its own inside the sphere of its straight finger (the tip hold or the
    /// curl done after the presses and pinches, [`props::later_motion_start`]); `None` for the
    /// end when no such motion follows. The spheres are those of the samples before the contact
    /// step and before any tip hold or curl recorded earlier.
    pub(crate) fn contact_span(&self, all: &[Vec<(u64, DVec3)>; 6]) -> Option<(u64, Option<u64>)> {
        let limits = self.contact_limits();
        let presses = contact::find_presses(all, &self.hand.fingers, &self.poses, &limits);
        let start = find_contact_start(all, &self.hand.fingers, &self.poses, &limits)?;
        let last_press = presses.iter().map(|p| p.2).max()?;
        let long: Vec<Finger> = self.hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        let before: Vec<&Vec<(u64, DVec3)>> = long.iter().map(|f| &all[f.tip_marker().index()]).collect();
        let earlier = before
            .iter()
            .filter_map(|s| {
                let b: Vec<(u64, DVec3)> = s.iter().copied().filter(|x| x.0 < start).collect();
                props::curl_step_start(&b, &self.limits)
            })
            .min();
        let reference_end = earlier.map_or(start, |e| e.min(start));
        let end = before.iter().filter_map(|s| props::later_motion_start(s, reference_end, last_press, &self.limits)).min();
        Some((start, end))
    }

    /// The contact step's limits for this recording: the press window 0.8 s of its frame rate
    /// (from the frames' `ts`; the default 48 frames without).
    pub(crate) fn contact_limits(&self) -> ContactLimits {
        let mut limits = ContactLimits::default();
        if let Some(((f0, t0), (f1, t1))) = self.timed
            && f1 > f0
            && t1 > t0
        {
            let rate = (f1 - f0) as f64 / (t1 - t0);
            limits.window_frames = (0.8 * rate).round().clamp(3.0, 10_000.0) as u64;
        }
        limits
    }

    /// Frames with the hand target so far.
    pub fn frames_used(&self) -> usize {
        self.frames_used
    }

    /// Frames without a usable hand target so far.
    pub fn frames_without_target(&self) -> usize {
        self.frames_without_target
    }

    /// Points not used so far (non-finite or beyond reach of the target).
    pub fn points_ignored(&self) -> usize {
        self.points_ignored
    }

    /// The device hand being calibrated.
    pub fn hand(&self) -> &HandDevice {
        &self.hand
    }

}

/// What [`Calibrator::fit`] hands to the optional steps' statuses: the samples it fitted
/// (target coordinates, cut before the contact step when there is one), the hand frame, where
/// the tip-hold/curl step starts, each long finger's inside threshold (mm, profile order), all
/// samples when the contact step cut them, and the contact step's limits.
pub(crate) struct Trial<'a> {
    pub samples: &'a [Vec<(u64, DVec3)>; 6],
    pub frame: &'a RigidTransform,
    pub curl_cut: Option<u64>,
    pub deltas: Vec<f64>,
    pub all_samples: Option<&'a [Vec<(u64, DVec3)>; 6]>,
    pub contact_limits: &'a ContactLimits,
}

/// The last [`props::fit_finger`] of each long finger with its inputs: the guide
/// evaluates the progress twice a second, and once the contact step has begun the tip-hold and
/// curl samples (cut there) no longer change, so their fits (the curl's is the costliest part of
/// a progress evaluation) are reused while the inputs are exactly the same, with the same result.
#[derive(Debug, Default)]
pub(crate) struct ProportionCache(std::sync::Mutex<Vec<CachedProportions>>);

#[derive(Debug)]
struct CachedProportions {
    geometry: LongFingerGeometry,
    after: Vec<(u64, DVec3)>,
    delta: f64,
    fitted: LongFingerGeometry,
    result: props::FingerProportions,
}

impl ProportionCache {
    /// [`props::fit_finger`], or its last result for exactly these inputs.
    pub(crate) fn fit_finger(&self, finger: Finger, geometry: &mut LongFingerGeometry, after: Vec<(u64, DVec3)>, delta: f64, limits: &CalibrationLimits) -> props::FingerProportions {
        let mut cache = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = cache.iter().find(|c| c.result.finger == finger && c.geometry == *geometry && c.delta == delta && c.after == after) {
            *geometry = c.fitted;
            return c.result.clone();
        }
        let before = *geometry;
        let result = props::fit_finger(finger, geometry, &after, delta, limits);
        cache.retain(|c| c.result.finger != finger);
        cache.push(CachedProportions { geometry: before, after, delta, fitted: *geometry, result: result.clone() });
        result
    }
}

