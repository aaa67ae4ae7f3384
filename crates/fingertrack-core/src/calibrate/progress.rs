//! How far a calibration has come, step by step (guided calibration).
//!
//! [`Calibrator::progress`] looks at the samples a [`Calibrator`] holds so far — without
//! consuming it — and returns one [`StepStatus`] per calibration step, in the order a user does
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
//! fit of [`Calibrator::finish`] did with them ([`crate::proportions::fit_finger`] per long
//! finger, [`crate::contact::calibrate_contact`]), run by [`Calibrator::progress_with`] once one
//! of them is found in the samples. Each later step ends the samples of the earlier ones (the
//! fits use the frames before it), and the statuses are measured on the same samples the fits use.

use super::*;
use crate::contact::find_contact_start;

/// Name of the finger-sprawl step (the paper's calibration motion, long fingers).
pub const FINGER_SPRAWL: &str = "finger sprawl";
/// Name of the thumb-circling step (the paper's calibration motion, thumb).
pub const THUMB_CIRCLING: &str = "thumb circling";
/// Name of the optional thumb-bending step ([`fit_thumb_links`]).
pub const THUMB_BENDING: &str = "thumb bending";
/// Name of the optional tip-hold step (the DIP hold of [`crate::proportions`]).
pub const FINGER_TIP_HOLD: &str = "finger tip hold";
/// Name of the optional curl step ([`crate::proportions::fit_curl`]).
pub const FINGER_CURL: &str = "finger curl";
/// Name of the optional press step of the contact calibration ([`crate::contact`]).
pub const TIP_PRESS: &str = "tip press";
/// Name of the optional pinch step of the contact calibration ([`crate::contact`]).
pub const PINCH: &str = "pinch";

const HOLD_DETERMINES: &str = "each long finger's outer phalanx + marker offset (with the curl: its phalanx proportions)";
const HOLD_INSTRUCTION: &str = "one finger at a time, hold its middle phalanx straight with the other hand and bend only its tip, 0–70°, a few times";
const CURL_DETERMINES: &str = "each long finger's proximal and middle lengths and its own DIP/PIP coupling (else φ and the paper's)";
const CURL_INSTRUCTION: &str = "curl all fingers at the middle and end joints, knuckles still, 0–110° (a full hook fist), slowly, several times";
const PRESS_DETERMINES: &str = "each finger's tip radius + marker offset, against the table";
const PRESS_INSTRUCTION: &str = "press each finger pad on the table (the thumb too), one after the other, and rock it from flat to steep";
const PINCH_DETERMINES: &str = "the tip radii and so the marker offsets (else the nominal offset and default radii)";
const PINCH_INSTRUCTION: &str = "pinch the thumb against each finger, pads touching, and roll them a little";

/// Where a calibration step stands.
#[derive(Clone, Debug, PartialEq)]
pub enum StepState {
    /// Nothing of the step is in the samples yet.
    Missing,
    /// Partly covered: the fraction (0–1) of the way to well determined.
    InProgress(f64),
    /// Well determined: every part reached its targets and passed the checks.
    Done,
    /// The samples fail a check; the reason says what went wrong and what to repeat.
    Rejected(String),
}

/// One measured part of a step: a finger's arc, the thumb's cone, the hand's spread.
#[derive(Clone, Debug, PartialEq)]
pub struct StepPart {
    /// What it is about: a finger name (`index`, `thumb`), `spread`, `IP joint`.
    pub label: String,
    /// Samples of the part's marker(s) so far, and how many are needed.
    pub samples: usize,
    pub needed_samples: usize,
    /// Coverage so far and the target, in `unit` (degrees of arc or cone; the spread's conditioning).
    pub covered: f64,
    pub needed: f64,
    pub unit: &'static str,
    /// RMS residual of the fit (mm), when there is a fit.
    pub rms_mm: Option<f64>,
    /// Standard deviation of the fitted joint centre (mm) and its target, when there is one.
    pub centre_sd_mm: Option<f64>,
    pub max_centre_sd_mm: Option<f64>,
    /// Fraction (0–1) of the way to well determined: the smallest of samples / needed,
    /// covered / needed and target SD / SD.
    pub fraction: f64,
    /// Why the part fails a check (the step is then rejected).
    pub problem: Option<String>,
}

impl StepPart {
    /// True when the part reached every target and has no problem.
    pub fn is_done(&self) -> bool {
        self.fraction >= 1.0 && self.problem.is_none()
    }
}

/// One calibration step: what it determines, where it stands, what to do.
#[derive(Clone, Debug, PartialEq)]
pub struct StepStatus {
    /// The step's name ([`FINGER_SPRAWL`], [`THUMB_CIRCLING`], [`THUMB_BENDING`], …).
    pub step: &'static str,
    /// Required steps must be done for a profile; optional ones refine it.
    pub required: bool,
    pub state: StepState,
    /// What the step determines in the hand model.
    pub determines: String,
    /// What the user does for this step (or to complete or repeat it).
    pub instruction: String,
    /// The values fitted from the samples so far (when there is a fit), e.g. lengths.
    pub result: Option<String>,
    pub parts: Vec<StepPart>,
    /// More lines for the offline report ([`CalibrationReport`]'s display, below the step's
    /// line): per finger what the fit measured (frames, values with their SDs), what was applied
    /// and what to repeat. Empty for the steps whose line says it all.
    pub details: Vec<String>,
}

impl StepStatus {
    /// True when the step is well determined.
    pub fn is_done(&self) -> bool {
        self.state == StepState::Done
    }

    /// How far the step is (0–1): 0 missing or rejected, 1 done.
    pub fn fraction(&self) -> f64 {
        match self.state {
            StepState::Missing | StepState::Rejected(_) => 0.0,
            StepState::InProgress(f) => f,
            StepState::Done => 1.0,
        }
    }

    /// The step's name for the command line: `finger-sprawl`, `thumb-circling`, `thumb-bending`.
    pub fn key(&self) -> String {
        self.step.replace(' ', "-")
    }

    /// The state in words: `missing`, `42 %`, `done`, `rejected`.
    pub fn state_text(&self) -> String {
        match &self.state {
            StepState::Missing => "missing".to_string(),
            StepState::InProgress(f) => format!("{:.0} %", 100.0 * f),
            StepState::Done => "done".to_string(),
            StepState::Rejected(_) => "rejected".to_string(),
        }
    }

    /// The parts' figures, e.g. `index 42/60° 120 samples rms 0.21 MCP ±0.31 mm`.
    pub fn parts_text(&self) -> String {
        let mut out = Vec::new();
        for p in &self.parts {
            let mut s = if !(p.needed > 0.0) {
                p.label.clone()
            } else if p.unit == "°" {
                format!("{} {:.0}/{:.0}°", p.label, p.covered, p.needed)
            } else {
                format!("{} {:.3}/{:.3}{}", p.label, p.covered, p.needed, p.unit)
            };
            if p.needed_samples > 0 && p.samples < p.needed_samples {
                s += &format!(" {}/{} samples", p.samples, p.needed_samples);
            }
            if let Some(rms) = p.rms_mm {
                s += &format!(" rms {rms:.2}");
            }
            if let Some(sd) = p.centre_sd_mm {
                if sd.is_finite() { s += &format!(" ±{sd:.2} mm") } else { s += " ±∞" }
            }
            if p.is_done() {
                s += " ✓";
            }
            out.push(s);
        }
        out.join(", ")
    }
}

impl fmt::Display for StepStatus {
    /// One line: name, state, parts; then what it determined or what to do.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = if self.required { "" } else { " (optional)" };
        write!(f, "{}{kind}: {}", self.step, self.state_text())?;
        let parts = self.parts_text();
        if !parts.is_empty() {
            write!(f, " — {parts}")?;
        }
        match (&self.state, &self.result) {
            (StepState::Done, Some(r)) => write!(f, " → {r}"),
            (StepState::Done, None) => write!(f, " → {}", self.determines),
            (StepState::Rejected(why), _) => write!(f, "; {why}"),
            (StepState::Missing, _) => write!(f, " (determines {}): {}", self.determines, self.instruction),
            (StepState::InProgress(_), Some(r)) => write!(f, " → so far {r}; {}", self.instruction),
            (StepState::InProgress(_), None) => write!(f, "; {}", self.instruction),
        }
    }
}

/// What a calibration has so far: the input counters and every step's status, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationProgress {
    pub hand: String,
    pub frames_used: usize,
    pub frames_without_target: usize,
    pub points_ignored: usize,
    pub steps: Vec<StepStatus>,
}

impl CalibrationProgress {
    /// True when every required step is done.
    pub fn required_done(&self) -> bool {
        self.steps.iter().filter(|s| s.required).all(StepStatus::is_done)
    }

    /// The step of that name, if the hand has it.
    pub fn step(&self, name: &str) -> Option<&StepStatus> {
        self.steps.iter().find(|s| s.step == name)
    }
}

/// When a step counts as well determined (beyond the minima of [`CalibrationLimits`], which
/// decide whether a step can be used at all).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTargets {
    /// Each long finger's flexion arc in the sprawl (degrees).
    pub sprawl_arc_deg: f64,
    /// Largest standard deviation of a fitted MCP (long fingers) or CMC (thumb), mm.
    pub max_centre_sd_mm: f64,
    /// The straight thumb's cone (degrees, full opening).
    pub thumb_cone_deg: f64,
    /// The IP joint's arc about the MCP in the thumb-bending step (degrees).
    pub thumb_bend_arc_deg: f64,
    /// Largest standard deviation of the thumb's MCP fitted in the thumb-bending step, mm (the
    /// default, 1.5 mm, puts two SDs within the 3 mm the thumb links are to be measured to).
    pub max_thumb_mcp_sd_mm: f64,
    /// Smallest σ (mm) used for a centre's standard deviation: about a tracker's marker noise.
    pub noise_floor_mm: f64,
    /// Each long finger's DIP arc in the tip hold (degrees; the fit needs
    /// [`crate::proportions::MIN_DIP_HOLD_ARC_DEG`]).
    pub tip_hold_arc_deg: f64,
    /// Each finger's pitch range in the press (degrees; the fit needs
    /// [`ContactLimits::min_pitch_range_deg`]).
    pub press_pitch_deg: f64,
}

impl Default for StepTargets {
    fn default() -> Self {
        StepTargets {
            sprawl_arc_deg: 60.0,
            max_centre_sd_mm: 0.5,
            thumb_cone_deg: 30.0,
            thumb_bend_arc_deg: 35.0,
            max_thumb_mcp_sd_mm: 1.5,
            noise_floor_mm: 0.2,
            tip_hold_arc_deg: 40.0,
            press_pitch_deg: 30.0,
        }
    }
}

/// Standard deviation (mm) of a fitted circle's centre, the worst direction: points `pts` on
/// the circle `c`, residual scale `sigma`. The in-plane directions from the centre to each point
/// constrain the centre with the radius profiled out, the plane fit its out-of-plane position.
/// Infinite when the points do not determine it (fewer than 3, all in one direction).
pub fn circle_centre_sd(pts: &[DVec3], c: &fit::Circle3, sigma: f64) -> f64 {
    let n = c.normal.normalize_or_zero();
    let mut m = DMat3::ZERO;
    let mut b = DVec3::ZERO;
    let mut count = 0.0;
    for p in pts {
        let d = *p - c.center;
        let u = (d - n * n.dot(d)).normalize_or_zero();
        m += outer(u, u);
        b += u;
        count += 1.0;
    }
    if count < 3.0 {
        return f64::INFINITY;
    }
    let m = m - outer(b, b) / count + outer(n, n) * count;
    sd_from_normal_matrix(m, sigma)
}

/// Standard deviation (mm) of the common centre of concentric spheres fitted to `sets`, each set
/// with its own radius (profiled out), the worst direction; residual scale `sigma`.
pub fn sphere_centre_sd(sets: &[&[DVec3]], centre: DVec3, sigma: f64) -> f64 {
    let mut m = DMat3::ZERO;
    for set in sets {
        if set.is_empty() {
            continue;
        }
        let mut b = DVec3::ZERO;
        for p in *set {
            let u = (*p - centre).normalize_or_zero();
            m += outer(u, u);
            b += u;
        }
        m -= outer(b, b) / set.len() as f64;
    }
    sd_from_normal_matrix(m, sigma)
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

fn sd_from_normal_matrix(m: DMat3, sigma: f64) -> f64 {
    if !(m.is_finite() && sigma.is_finite()) {
        return f64::INFINITY;
    }
    let (values, _) = fit::symmetric_eigen3(m);
    let smallest = values[0];
    // Relative to the largest: a direction the points constrain a million times less is none.
    if smallest > 1e-9 * values[2].max(1e-300) && smallest > 0.0 { sigma / smallest.sqrt() } else { f64::INFINITY }
}

/// How far (mm) a marker must have moved — the largest distance of its samples from their mean —
/// before its arc or cone is measured: a still marker's samples fit any tiny circle or sphere.
pub const MIN_MOTION_MM: f64 = 10.0;

/// The largest distance (mm) of the points from their mean; 0 for none.
pub fn motion_extent_mm(pts: &[DVec3]) -> f64 {
    if pts.is_empty() {
        return 0.0;
    }
    let mean = pts.iter().sum::<DVec3>() / pts.len() as f64;
    let d = pts.iter().map(|p| p.distance(mean)).fold(0.0, f64::max);
    if d.is_finite() { d } else { 0.0 }
}

/// A straight finger's MCP-to-marker radius: its length within the calibration's 20–150 mm.
fn plausible_finger_radius(radius: f64, tip_offset_mm: f64) -> bool {
    let length = radius - tip_offset_mm;
    length > 20.0 && length < 150.0
}

fn ratio(have: f64, need: f64) -> f64 {
    if !(need > 0.0) {
        return 1.0;
    }
    if !have.is_finite() {
        return 0.0;
    }
    (have / need).clamp(0.0, 1.0)
}

/// The step's state from its parts: rejected if one has a problem, done if all are, missing
/// when none has samples, else in progress by the parts' mean fraction.
fn state_of(parts: &[StepPart]) -> StepState {
    if let Some(p) = parts.iter().find_map(|p| p.problem.clone()) {
        return StepState::Rejected(p);
    }
    if !parts.is_empty() && parts.iter().all(StepPart::is_done) {
        return StepState::Done;
    }
    if parts.iter().all(|p| p.samples == 0 && p.fraction == 0.0) {
        return StepState::Missing;
    }
    let mean = parts.iter().map(|p| p.fraction).sum::<f64>() / parts.len().max(1) as f64;
    StepState::InProgress(mean.clamp(0.0, 1.0).min(0.999))
}

/// Per-marker samples labelled as [`Calibrator::finish`] labels them, and per marker the reason
/// it has none (its time slot has too few tracks, or its tracks could not be told apart).
pub(super) type Labelled = ([Vec<(u64, DVec3)>; 6], [Option<String>; 6]);

/// Where the optional later steps start in the labelled samples: the contact step's first press
/// ([`find_contact_start`]) and, before it, the tip-hold/curl step
/// ([`crate::proportions::curl_step_start`], the earliest finger's); found once per
/// [`Calibrator::finish`] or progress call and used by both the statuses and the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct StepCuts {
    pub contact_start: Option<u64>,
    pub curl_cut: Option<u64>,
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
        let later_found = cuts.contact_start.is_some() || cuts.curl_cut.is_some();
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
        }
    }

    /// The statuses of the steps measured on the samples directly: the sprawl, and for a hand
    /// with a thumb its circling and bending; each on the samples [`Calibrator::finish`] fits it
    /// to (before the contact step, the sprawl also before the tip hold and curl). Also whether
    /// a later optional step was found (the tip hold/curl's or the contact step's start).
    pub(super) fn base_steps(&self, (all, problems): &Labelled, targets: &StepTargets) -> (Vec<StepStatus>, StepCuts) {
        let contact_start = find_contact_start(all, &self.hand.fingers, &self.poses, &self.contact_limits());
        let mut samples = all.clone();
        if let Some(start) = contact_start {
            samples.iter_mut().for_each(|s| s.retain(|x| x.0 < start));
        }
        let long: Vec<Finger> = self.hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        let curl_cut = long.iter().filter_map(|f| crate::proportions::curl_step_start(&samples[f.tip_marker().index()], &self.limits)).min();
        let mut sprawl = samples.clone();
        if let Some(cut) = curl_cut {
            for f in &long {
                sprawl[f.tip_marker().index()].retain(|x| x.0 < cut);
            }
        }
        let mut steps = vec![self.sprawl_status(&(sprawl, problems.clone()), targets)];
        if self.hand.has_finger(Finger::Thumb) {
            let labelled = (samples, problems.clone());
            let bend_start = thumb_bend_start(&labelled.0[MarkerSite::ThumbTip.index()], &labelled.0[MarkerSite::ThumbNail.index()], &self.limits);
            steps.push(self.thumb_circling_status(&labelled, bend_start, targets));
            steps.push(self.thumb_bending_status(&labelled, bend_start, targets));
        }
        (steps, StepCuts { contact_start, curl_cut })
    }

    /// The contact step's limits for this recording: the press window 0.8 s of its frame rate
    /// (from the frames' `ts`; the default 48 frames without).
    pub(super) fn contact_limits(&self) -> ContactLimits {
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

    /// Every marker's samples (a slot's tracks told apart), what stands in the way per marker so
    /// far, and the first failure in slot order as [`Calibrator::finish`] reports it.
    pub(super) fn labelled_samples(&self) -> (Labelled, Option<CalibrationError>) {
        let mut samples: [Vec<(u64, DVec3)>; 6] = Default::default();
        let mut problems: [Option<String>; 6] = Default::default();
        let mut first_error: Option<CalibrationError> = None;
        for (s, slot) in self.hand.slots.iter().enumerate() {
            let Some(tracks) = self.tracks.get(s) else { continue };
            let mut tracks: Vec<&Track> = tracks.iter().filter(|t| t.samples.len() >= 3).collect();
            tracks.sort_by_key(|t| std::cmp::Reverse(t.samples.len()));
            let mut fail_slot = |why: String| {
                for m in slot {
                    problems[m.index()] = Some(why.clone());
                }
            };
            if tracks.len() < slot.len() {
                let names: Vec<&str> = slot.iter().map(|m| m.name()).collect();
                first_error.get_or_insert_with(|| {
                    fail(
                        slot.first().map(|m| m.finger()),
                        format!(
                            "saw {} marker track(s) in the time slot of {} but need {}: make sure every marker is lit and visible during the motion",
                            tracks.len(),
                            names.join(", "),
                            slot.len()
                        ),
                    )
                });
                if !tracks.is_empty() {
                    fail_slot(format!("{} of the {} markers of the slot {} seen so far", tracks.len(), slot.len(), names.join(", ")));
                }
                continue;
            }
            tracks.truncate(slot.len());
            if slot.len() == 1 {
                samples[slot[0].index()] = tracks[0].samples.clone();
            } else if let Err(e) = label_tracks(&self.hand, slot, &tracks, &mut samples) {
                for m in slot {
                    samples[m.index()].clear();
                }
                fail_slot(format!("markers not told apart yet ({})", e.message));
                first_error.get_or_insert(e);
            }
        }
        ((samples, problems), first_error)
    }

    fn sprawl_status(&self, (samples, problems): &Labelled, targets: &StepTargets) -> StepStatus {
        let limits = &self.limits;
        let mut parts = Vec::new();
        let mut normals = Vec::new();
        let mut lengths = Vec::new();
        let long: Vec<Finger> = self.hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        for &f in &long {
            let m = f.tip_marker().index();
            let pts: Vec<DVec3> = samples[m].iter().map(|s| s.1).collect();
            let mut part = StepPart {
                label: f.name().to_string(),
                samples: pts.len(),
                needed_samples: limits.min_samples,
                covered: 0.0,
                needed: targets.sprawl_arc_deg,
                unit: "°",
                rms_mm: None,
                centre_sd_mm: None,
                max_centre_sd_mm: Some(targets.max_centre_sd_mm),
                fraction: 0.0,
                problem: None,
            };
            // A still finger's points fit any tiny circle: trust a fit only once the marker has
            // moved and the radius is a finger's.
            let fitted = fit::fit_circle_3d(&pts).ok().filter(|c| motion_extent_mm(&pts) >= MIN_MOTION_MM && plausible_finger_radius(c.radius, self.hand.tip_offset_mm));
            if let Some(c) = fitted {
                let sd = circle_centre_sd(&pts, &c, c.rms.max(targets.noise_floor_mm));
                part.covered = c.arc_deg;
                part.rms_mm = Some(c.rms);
                part.centre_sd_mm = Some(sd);
                part.fraction = ratio(pts.len() as f64, limits.min_samples as f64)
                    .min(ratio(c.arc_deg, targets.sprawl_arc_deg))
                    .min(ratio(targets.max_centre_sd_mm, sd));
                if c.rms > limits.max_rms_mm && pts.len() >= limits.min_samples && c.arc_deg >= limits.min_arc_deg {
                    part.problem = Some(format!(
                        "the {f} marker is {:.1} mm RMS off a circle (limit {}): keep the finger straight while moving it up and down",
                        c.rms, limits.max_rms_mm
                    ));
                } else if part.fraction >= 1.0 {
                    lengths.push(format!("{f} {:.1}", c.radius - self.hand.tip_offset_mm));
                }
                if c.arc_deg >= limits.min_arc_deg {
                    normals.push(c.normal);
                }
            } else if pts.is_empty()
                && let Some(why) = &problems[m]
            {
                // No samples because the slot's tracks are not sorted out yet: say so, not a failure.
                part.label = format!("{f} ({why})");
            }
            parts.push(part);
        }
        // The spread: the arcs' planes must not be parallel, so that they fix the up vector.
        if long.len() >= 2 {
            let conditioning = if normals.len() >= 2 { fit::common_perpendicular(&normals).map(|p| p.conditioning).unwrap_or(0.0) } else { 0.0 };
            let conditioning = if conditioning.is_finite() { conditioning } else { 0.0 };
            parts.push(StepPart {
                label: "spread".to_string(),
                samples: normals.len(),
                needed_samples: 0,
                covered: conditioning,
                needed: limits.min_up_conditioning,
                unit: "",
                rms_mm: None,
                centre_sd_mm: None,
                max_centre_sd_mm: None,
                fraction: if normals.len() >= 2 { ratio(conditioning, limits.min_up_conditioning) } else { 0.0 },
                problem: None,
            });
        }
        let result = (!lengths.is_empty()).then(|| format!("lengths {} mm", lengths.join(", ")));
        let mut status = StepStatus {
            step: FINGER_SPRAWL,
            required: true,
            state: state_of(&parts),
            determines: "the long fingers' base joints (MCPs), lengths and bending planes, and the hand's up vector".to_string(),
            instruction: format!(
                "spread the fingers wide and, keeping them straight, move them up and down from the knuckles several times (each through {:.0}° or more)",
                targets.sprawl_arc_deg
            ),
            result,
            parts,
            details: Vec::new(),
        };
        if long.len() < 2 {
            status.state = StepState::Rejected("at least two long fingers are needed to find the hand's up vector".to_string());
        }
        status
    }

    fn thumb_circling_status(&self, (samples, problems): &Labelled, bend_start: Option<u64>, targets: &StepTargets) -> StepStatus {
        let limits = &self.limits;
        let straight = |s: &[(u64, DVec3)]| -> Vec<DVec3> { s.iter().filter(|x| bend_start.is_none_or(|b| x.0 < b)).map(|x| x.1).collect() };
        let tip = straight(&samples[MarkerSite::ThumbTip.index()]);
        let nail = straight(&samples[MarkerSite::ThumbNail.index()]);
        let n = tip.len().min(nail.len());
        let mut part = StepPart {
            label: "thumb".to_string(),
            samples: n,
            needed_samples: limits.min_samples,
            covered: 0.0,
            needed: targets.thumb_cone_deg,
            unit: "°",
            rms_mm: None,
            centre_sd_mm: None,
            max_centre_sd_mm: Some(targets.max_centre_sd_mm),
            fraction: 0.0,
            problem: None,
        };
        let mut result = None;
        if !self.hand.has_thumb_nail() {
            part.problem = Some("the thumb needs its nail marker (thumb_nail) in the device's schedule to be calibrated".to_string());
        } else if n >= 3
            && motion_extent_mm(&tip) >= MIN_MOTION_MM
            && let Ok((centre, radii, rms)) = fit::fit_concentric_spheres(&[&tip, &nail])
            && radii[0] > 30.0
            && radii[0] < 250.0
        {
            let dirs: Vec<DVec3> = tip.iter().map(|p| (*p - centre).normalize_or_zero()).collect();
            let mean_dir = dirs.iter().sum::<DVec3>().normalize_or_zero();
            let cone = 2.0 * dirs.iter().map(|d| d.dot(mean_dir).clamp(-1.0, 1.0).acos()).fold(0.0, f64::max).to_degrees();
            let cone = if cone.is_finite() { cone } else { 0.0 };
            // Below the smallest usable cone the sphere fit (and so its linearised SD) means
            // nothing: a still thumb's points fit any small sphere.
            let sd = if cone >= limits.min_thumb_cone_deg { sphere_centre_sd(&[&tip, &nail], centre, rms.max(targets.noise_floor_mm)) } else { f64::INFINITY };
            part.covered = cone;
            part.rms_mm = Some(rms);
            part.centre_sd_mm = sd.is_finite().then_some(sd);
            part.fraction = ratio(n as f64, limits.min_samples as f64).min(ratio(cone, targets.thumb_cone_deg)).min(ratio(targets.max_centre_sd_mm, sd));
            if n >= limits.min_samples && cone >= limits.min_thumb_cone_deg {
                let with_frames = |s: &[(u64, DVec3)]| -> Vec<(u64, DVec3)> { s.iter().copied().filter(|x| bend_start.is_none_or(|b| x.0 < b)).collect() };
                let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
                match fit_thumb(
                    &self.hand,
                    &identity,
                    &with_frames(&samples[MarkerSite::ThumbTip.index()]),
                    &with_frames(&samples[MarkerSite::ThumbNail.index()]),
                    limits,
                ) {
                    Ok((profile, _)) => {
                        let l = profile.geometry.lengths;
                        result = Some(format!("metacarpal + proximal {:.1} mm, distal {:.1} mm (sphere radii {:.1}, {:.1} mm)", l[0] + l[1], l[2], radii[0], radii[1]));
                    }
                    Err(e) => part.problem = Some(e.message),
                }
            }
        } else if n == 0
            && let Some(why) = problems[MarkerSite::ThumbTip.index()].as_ref().or(problems[MarkerSite::ThumbNail.index()].as_ref())
        {
            part.label = format!("thumb ({why})");
        }
        StepStatus {
            step: THUMB_CIRCLING,
            required: true,
            state: state_of(std::slice::from_ref(&part)),
            determines: "the thumb's base joint (CMC), its bending plane and its length".to_string(),
            instruction: format!(
                "keep the thumb straight and circle it about its base several times, wide (a cone of {:.0}° or more), the long fingers still",
                targets.thumb_cone_deg
            ),
            result,
            parts: vec![part],
            details: Vec::new(),
        }
    }

    fn thumb_bending_status(&self, (samples, _): &Labelled, bend_start: Option<u64>, targets: &StepTargets) -> StepStatus {
        let limits = &self.limits;
        let mut status = StepStatus {
            step: THUMB_BENDING,
            required: false,
            state: StepState::Missing,
            determines: "the thumb's metacarpal and proximal lengths separately (else split equally)".to_string(),
            instruction: "after the circling, bend the thumb at its middle joint (MCP, 0–50°) several times with its base still, the tip joint nearly straight".to_string(),
            result: None,
            parts: Vec::new(),
            details: Vec::new(),
        };
        let Some(start) = bend_start else { return status };
        let tip = &samples[MarkerSite::ThumbTip.index()];
        let nail = &samples[MarkerSite::ThumbNail.index()];
        let straight = |s: &[(u64, DVec3)]| -> Vec<(u64, DVec3)> { s.iter().copied().filter(|x| x.0 < start).collect() };
        let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
        let Ok((thumb, _)) = fit_thumb(&self.hand, &identity, &straight(tip), &straight(nail), limits) else {
            status.state = StepState::InProgress(0.0);
            status.instruction = format!("first the thumb circling; then {}", status.instruction);
            return status;
        };
        let pairs = marker_pairs(tip, nail, start);
        let ips: Vec<DVec3> = pairs.iter().filter_map(|(t, n)| crate::thumb::ip_from_markers(&thumb.geometry, *t, *n)).collect();
        let mut part = StepPart {
            label: "IP joint".to_string(),
            samples: ips.len(),
            needed_samples: limits.min_samples,
            covered: 0.0,
            needed: targets.thumb_bend_arc_deg,
            unit: "°",
            rms_mm: None,
            centre_sd_mm: None,
            max_centre_sd_mm: Some(targets.max_thumb_mcp_sd_mm),
            fraction: 0.0,
            problem: None,
        };
        if let Ok(c) = fit::fit_circle_3d(&ips) {
            let sd = circle_centre_sd(&ips, &c, c.rms.max(targets.noise_floor_mm));
            part.covered = c.arc_deg;
            part.rms_mm = Some(c.rms);
            part.centre_sd_mm = Some(sd);
            part.fraction = ratio(ips.len() as f64, limits.min_samples as f64).min(ratio(c.arc_deg, targets.thumb_bend_arc_deg)).min(ratio(targets.max_thumb_mcp_sd_mm, sd));
            if ips.len() >= limits.min_samples && c.arc_deg >= MIN_THUMB_LINK_ARC_DEG {
                match fit_thumb_links(&thumb.geometry, &pairs, limits) {
                    Ok(links) => status.result = Some(format!("metacarpal {:.1} mm, proximal {:.1} mm", links.metacarpal_mm, links.proximal_mm)),
                    Err(e) => part.problem = Some(e.message),
                }
            }
        }
        // Found (the tip went inside the straight thumb's sphere) counts as started.
        part.fraction = part.fraction.max(0.01);
        status.state = state_of(std::slice::from_ref(&part));
        status.parts = vec![part];
        status
    }
}

/// The thumb-bending step's status from what [`Calibrator::finish`] did with it: the fit's
/// figures, and whether the links were applied.
pub(super) fn thumb_bending_outcome(status: &mut StepStatus, outcome: &ThumbBendStep) {
    match outcome {
        ThumbBendStep::NotFound => {
            status.state = StepState::Missing;
            status.result = None;
            status.parts.clear();
            status.determines = "the thumb's metacarpal and proximal lengths separately (not in the recording: split equally)".to_string();
        }
        ThumbBendStep::Applied { first_frame, last_frame, links } => {
            status.result = Some(format!(
                "frames {first_frame}–{last_frame}: metacarpal {:.1} mm, proximal {:.1} mm (sum {:+.1} mm from the circling's), applied",
                links.metacarpal_mm, links.proximal_mm, links.sum_mismatch_mm
            ));
            if !status.is_done() {
                status.instruction = format!("not yet well determined; to refine it, record it longer or wider: {}", status.instruction);
            }
        }
        ThumbBendStep::Rejected { first_frame, last_frame, message } => {
            status.state = StepState::Rejected(format!("frames {first_frame}–{last_frame}, not used (metacarpal and proximal split equally): {message}"));
        }
    }
}

/// What [`Calibrator::fit`] hands to the optional steps' statuses: the samples it fitted
/// (target coordinates, cut before the contact step when there is one), the hand frame, where
/// the tip-hold/curl step starts, each long finger's inside threshold (mm, profile order), all
/// samples when the contact step cut them, and the contact step's limits.
pub(super) struct Trial<'a> {
    pub samples: &'a [Vec<(u64, DVec3)>; 6],
    pub frame: &'a RigidTransform,
    pub curl_cut: Option<u64>,
    pub deltas: Vec<f64>,
    pub all_samples: Option<&'a [Vec<(u64, DVec3)>; 6]>,
    pub contact_limits: &'a ContactLimits,
}

/// The last [`crate::proportions::fit_finger`] of each long finger with its inputs: the guide
/// evaluates the progress twice a second, and once the contact step has begun the tip-hold and
/// curl samples (cut there) no longer change, so their fits (the curl's is the costliest part of
/// a progress evaluation) are reused while the inputs are exactly the same, with the same result.
#[derive(Debug, Default)]
pub(super) struct ProportionCache(std::sync::Mutex<Vec<CachedProportions>>);

#[derive(Debug)]
struct CachedProportions {
    geometry: LongFingerGeometry,
    after: Vec<(u64, DVec3)>,
    delta: f64,
    fitted: LongFingerGeometry,
    result: crate::proportions::FingerProportions,
}

impl ProportionCache {
    /// [`crate::proportions::fit_finger`], or its last result for exactly these inputs.
    pub(super) fn fit_finger(&self, finger: Finger, geometry: &mut LongFingerGeometry, after: Vec<(u64, DVec3)>, delta: f64, limits: &CalibrationLimits) -> crate::proportions::FingerProportions {
        let mut cache = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = cache.iter().find(|c| c.result.finger == finger && c.geometry == *geometry && c.delta == delta && c.after == after) {
            *geometry = c.fitted;
            return c.result.clone();
        }
        let before = *geometry;
        let result = crate::proportions::fit_finger(finger, geometry, &after, delta, limits);
        cache.retain(|c| c.result.finger != finger);
        cache.push(CachedProportions { geometry: before, after, delta, fitted: *geometry, result: result.clone() });
        result
    }
}

/// The tip hold's report lines: where the step starts, per finger the DIP-hold circle.
fn hold_details(proportions: &ProportionStep) -> Vec<String> {
    let ProportionStep::Found { first_frame, fingers } = proportions else {
        return vec!["not in the recording → φ proportions and the paper's coupling".to_string()];
    };
    let mut out = vec![format!("tip hold and curl from frame {first_frame}")];
    for p in fingers {
        let name = p.finger.name();
        out.push(match &p.hold {
            Ok(h) => format!(
                "{name:<8} frames {}–{}, {} samples over {:.0}°, rms {:.2} mm → outer phalanx + offset {:.2} ± {:.2} mm (DIP {:+.1} mm from the straight chain)",
                h.first_frame, h.last_frame, h.samples, h.arc_deg, h.rms_mm, h.outer_mm, h.outer_sd_mm, h.dip_mismatch_mm
            ),
            Err(m) => format!("{name:<8} {m}"),
        });
    }
    out
}

/// The curl's report lines: per finger the fit, its coupling and the lengths the profile got.
fn curl_details(proportions: &ProportionStep) -> Vec<String> {
    let ProportionStep::Found { fingers, .. } = proportions else { return Vec::new() };
    let mut out = Vec::new();
    for p in fingers {
        let name = p.finger.name();
        match &p.curl {
            Ok(c) => {
                out.push(format!(
                    "{name:<8} frames {}–{}, {} samples to PIP {:.0}°, rms {:.2} mm → proximal {:.1} ± {:.1}, middle {:.1} ± {:.1}, distal {:.1} mm; MCP {:.1} ± {:.1}°; DIP = {:.2} ± {:.2} · (PIP − {:.0} ± {:.0}°)",
                    c.first_frame, c.last_frame, c.samples, c.max_pip_deg, c.rms_mm, c.lengths[0], c.length_sd[0], c.lengths[1], c.length_sd[1], c.lengths[2],
                    c.mcp_flexion_deg, c.mcp_flexion_sd_deg, c.ratio, c.ratio_sd, c.onset_deg, c.onset_sd_deg
                ));
                let laws: Vec<String> = c.laws.iter().flatten().map(|l| format!("{} χ² {:.1}{} (p {}, BIC {:.1})", l.law.name(), l.chi2, l.dip_limit_deg.map_or(String::new(), |d| format!(", DIP limit {d:.0}°")), l.params, l.bic)).collect();
                out.push(format!("{name:<8} DIP law: {} chosen by BIC over {}", c.law.name(), laws.join(", ")));
                out.push(match c.coupling {
                    Some(Coupling::Quadratic { c0, c1, c2 }) if c.law == crate::proportions::CurlLaw::Onset => format!(
                        "{name:<8} coupling: q(d) = {c0:.3} + {c1:.3}·d + {c2:.3}·d² (within {:.1}° of the fitted law's DIP over PIP 0–100°), applied",
                        c.coupling_dip_error_deg
                    ),
                    Some(other) => format!("{name:<8} coupling: {other}, applied"),
                    None if c.law == crate::proportions::CurlLaw::PaperModel => format!("{name:<8} coupling: the paper's, kept (the curl fits the paper model)"),
                    None => format!("{name:<8} coupling: ratio undetermined (SD above {}) → the paper's; curl further and more slowly", crate::proportions::MAX_RATIO_SD),
                });
            }
            Err(m) => out.push(format!("{name:<8} {m}")),
        }
        let [l1, l2, l3] = p.lengths;
        let what = match (&p.hold, &p.curl) {
            (Ok(_), Ok(c)) if c.law == crate::proportions::CurlLaw::PaperModel => "φ split kept: the curl fits the paper model",
            (Ok(_), Ok(_)) => "measured",
            (Ok(_), Err(_)) => "distal measured, proximal/middle split by φ",
            _ => "φ split kept",
        };
        out.push(format!("{name:<8} lengths {l1:.1}/{l2:.1}/{l3:.1} mm ({what})"));
    }
    out
}

fn part(label: impl Into<String>, samples: usize, needed_samples: usize, needed: f64, unit: &'static str, max_sd: Option<f64>) -> StepPart {
    StepPart { label: label.into(), samples, needed_samples, covered: 0.0, needed, unit, rms_mm: None, centre_sd_mm: None, max_centre_sd_mm: max_sd, fraction: 0.0, problem: None }
}

/// In progress (at most 99.9 %) or done from the parts, but never missing once `found`.
fn found_state(parts: &[StepPart], found: bool) -> StepState {
    match state_of(parts) {
        StepState::Missing if found => StepState::InProgress(0.0),
        s => s,
    }
}

impl Calibrator {
    /// The optional steps after the thumb bending, missing, for when the required steps are not
    /// done yet (their fits need the hand frame).
    fn optional_placeholders(&self) -> Vec<StepStatus> {
        let mut out = Vec::new();
        let long = self.hand.fingers.iter().filter(|f| **f != Finger::Thumb).count();
        let blank = |step: &'static str, determines: &str, instruction: &str| StepStatus {
            step,
            required: false,
            state: StepState::Missing,
            determines: determines.to_string(),
            instruction: instruction.to_string(),
            result: None,
            parts: Vec::new(),
            details: Vec::new(),
        };
        if long > 0 {
            out.push(blank(FINGER_TIP_HOLD, HOLD_DETERMINES, HOLD_INSTRUCTION));
            out.push(blank(FINGER_CURL, CURL_DETERMINES, CURL_INSTRUCTION));
        }
        out.push(blank(TIP_PRESS, PRESS_DETERMINES, PRESS_INSTRUCTION));
        if self.hand.has_finger(Finger::Thumb) && long > 0 {
            out.push(blank(PINCH, PINCH_DETERMINES, PINCH_INSTRUCTION));
        }
        out
    }

    /// The optional steps' statuses from what the fit did with them: the tip hold and the curl
    /// per long finger ([`crate::proportions::fit_finger`]), the press per finger and the pinch
    /// ([`crate::contact::calibrate_contact`]); figures of parts not fitted yet come from the
    /// samples so far.
    pub(super) fn optional_steps(&self, trial: &Trial, profile: &HandProfile, proportions: &ProportionStep, contact: &ContactStep, targets: &StepTargets) -> Vec<StepStatus> {
        let mut out = self.optional_placeholders();
        let limits = &self.limits;
        // 1. Tip hold and curl, per long finger.
        let found = match proportions {
            ProportionStep::Found { fingers, .. } => Some(fingers),
            ProportionStep::NotFound => None,
        };
        let (mut hold_parts, mut curl_parts) = (Vec::new(), Vec::new());
        let (mut hold_result, mut curl_result) = (Vec::new(), Vec::new());
        for (k, lf) in profile.long_fingers.iter().enumerate() {
            let f = lf.finger;
            let mut hold = part(f.name(), 0, limits.min_samples, targets.tip_hold_arc_deg, "°", Some(crate::proportions::MAX_OUTER_SD_MM));
            let mut curl = part(f.name(), 0, limits.min_samples, crate::proportions::MIN_CURL_PIP_DEG, "°", Some(crate::proportions::MAX_PHALANX_SD_MM));
            let fp = found.and_then(|v| v.iter().find(|p| p.finger == f));
            if let (Some(cut), Some(fp)) = (trial.curl_cut, fp) {
                let after: Vec<(u64, DVec3)> =
                    trial.samples[f.tip_marker().index()].iter().filter(|s| s.0 >= cut).map(|s| (s.0, trial.frame.inverse_transform_point(s.1))).collect();
                let delta = trial.deltas.get(k).copied().unwrap_or(1.0);
                let split = crate::proportions::split_steps(&after, lf.geometry.mcp, lf.geometry.straight_distance(), delta);
                hold.samples = split.hold.len();
                match &fp.hold {
                    Ok(h) => {
                        hold.covered = h.arc_deg;
                        hold.rms_mm = Some(h.rms_mm);
                        hold.centre_sd_mm = Some(h.outer_sd_mm);
                        hold.fraction = ratio(h.arc_deg, targets.tip_hold_arc_deg).min(ratio(crate::proportions::MAX_OUTER_SD_MM, h.outer_sd_mm));
                        hold_result.push(format!("{f} {:.1}", h.outer_mm));
                    }
                    Err(why) => {
                        let pts: Vec<DVec3> = split.hold.iter().map(|s| s.1).collect();
                        if pts.len() >= 3
                            && let Ok(c) = fit::fit_circle_3d(&pts)
                        {
                            hold.covered = c.arc_deg;
                            hold.rms_mm = Some(c.rms);
                            if pts.len() >= limits.min_samples && c.arc_deg >= crate::proportions::MIN_DIP_HOLD_ARC_DEG && c.rms > limits.max_rms_mm {
                                hold.problem = Some(format!("the {f}'s {why}"));
                            }
                        }
                        // Below 1 until the fit accepts it, whatever the figures say.
                        hold.fraction = ratio(hold.samples as f64, limits.min_samples as f64).min(ratio(hold.covered, targets.tip_hold_arc_deg)).min(0.95);
                        if hold.samples > 0 {
                            hold.fraction = hold.fraction.max(0.01);
                        }
                    }
                }
                curl.samples = split.curl.len();
                match (&fp.hold, &fp.curl) {
                    (_, Ok(c)) => {
                        curl.covered = c.max_pip_deg;
                        curl.rms_mm = Some(c.rms_mm);
                        curl.centre_sd_mm = Some(c.length_sd[0]);
                        // The paper model chosen keeps the paper's coupling: determined too.
                        let paper_model = c.law == crate::proportions::CurlLaw::PaperModel;
                        let coupled = c.coupling.is_some() || paper_model;
                        curl.label = format!("{f} (coupling {})", if coupled { "✓" } else { "undetermined" });
                        // The coupling too: the step is done when the finger's own law is determined.
                        curl.fraction = ratio(c.max_pip_deg, crate::proportions::MIN_CURL_PIP_DEG)
                            .min(ratio(crate::proportions::MAX_PHALANX_SD_MM, c.length_sd[0]))
                            .min(if c.law == crate::proportions::CurlLaw::Onset { ratio(crate::proportions::MAX_RATIO_SD, c.ratio_sd) } else { 1.0 });
                        if !coupled {
                            curl.fraction = curl.fraction.min(0.95);
                        }
                        let [l1, l2, l3] = c.lengths;
                        curl_result.push(format!("{f} {l1:.1}/{l2:.1}/{l3:.1}{}", if paper_model { " (paper model)" } else if coupled { "" } else { " (paper's coupling)" }));
                    }
                    (Ok(h), Err(_)) => {
                        curl.covered = crate::proportions::curl_pip_estimate_deg(&lf.geometry, h.outer_mm, &split.curl);
                        curl.fraction = ratio(curl.samples as f64, limits.min_samples as f64).min(ratio(curl.covered, crate::proportions::MIN_CURL_PIP_DEG)).min(0.95);
                        if curl.samples > 0 {
                            curl.fraction = curl.fraction.max(0.01);
                        }
                    }
                    (Err(_), Err(_)) => {
                        if curl.samples > 0 {
                            curl.label = format!("{f} (needs its tip hold)");
                            curl.fraction = 0.01;
                        }
                    }
                }
            }
            hold_parts.push(hold);
            curl_parts.push(curl);
        }
        let proportions_found = found.is_some();
        for status in out.iter_mut() {
            match status.step {
                FINGER_TIP_HOLD => {
                    status.details = hold_details(proportions);
                    status.state = found_state(&hold_parts, proportions_found);
                    status.result = (!hold_result.is_empty()).then(|| format!("outer phalanx + marker offset {} mm", hold_result.join(", ")));
                    status.parts = std::mem::take(&mut hold_parts);
                }
                FINGER_CURL => {
                    status.details = curl_details(proportions);
                    status.state = found_state(&curl_parts, curl_parts.iter().any(|p| p.samples > 0));
                    status.result = (!curl_result.is_empty()).then(|| format!("phalanges {} mm", curl_result.join(", ")));
                    status.parts = std::mem::take(&mut curl_parts);
                }
                _ => {}
            }
        }
        // 2. Press and pinch.
        let cl = trial.contact_limits;
        let fingers = profile.fingers();
        let mut press_parts: Vec<StepPart> = fingers.iter().map(|f| part(f.name(), 0, cl.min_press_samples, targets.press_pitch_deg, "°", Some(cl.max_sd_mm))).collect();
        let mut pinch_parts: Vec<StepPart> = fingers.iter().map(|f| part(f.name(), 0, 0, 0.0, "", Some(cl.max_sd_mm))).collect();
        let (mut press_result, mut pinch_result, mut advice) = (Vec::new(), Vec::new(), Vec::new());
        let mut press_state = None;
        match contact {
            ContactStep::NotFound => {
                // Not found yet: the presses found so far (two are needed for the step).
                let all = trial.all_samples.unwrap_or(trial.samples);
                for (finger, a, b) in crate::contact::find_presses(all, &fingers, &self.poses, cl) {
                    if let Some(k) = fingers.iter().position(|f| *f == finger) {
                        let p = &mut press_parts[k];
                        p.samples = all[finger.tip_marker().index()].iter().filter(|x| x.0 >= a && x.0 <= b).count();
                        p.label = format!("{finger} (found)");
                        p.fraction = 0.25;
                    }
                }
            }
            ContactStep::Rejected { message, .. } => press_state = Some(StepState::Rejected(message.clone())),
            ContactStep::Fitted(c) => {
                for (k, f) in fingers.iter().enumerate() {
                    if let Some(p) = c.presses.iter().find(|p| p.finger == *f) {
                        let q = &mut press_parts[k];
                        q.samples = p.samples;
                        q.covered = p.pitch_range_deg;
                        q.rms_mm = Some(p.rms_mm);
                        q.centre_sd_mm = Some(p.s_sd_mm);
                        q.fraction = ratio(p.samples as f64, cl.min_press_samples as f64).min(ratio(p.pitch_range_deg, targets.press_pitch_deg)).min(ratio(cl.max_sd_mm, p.s_sd_mm));
                        press_result.push(format!("{f} {:.1}", p.s_mm));
                    }
                    let q = &mut pinch_parts[k];
                    let tip = c.tips.iter().find(|t| t.finger == *f);
                    let pinch = c.pinches.iter().find(|p| p.finger == *f);
                    if let Some(p) = pinch {
                        q.samples = p.samples;
                        q.needed_samples = cl.min_pinch_samples;
                    } else if *f == Finger::Thumb {
                        q.samples = c.pinches.iter().map(|p| p.samples).sum();
                    }
                    if let Some(t) = tip.filter(|t| t.radius_mm.is_finite()) {
                        let sd = t.radius_sd_mm.max(t.offset_sd_mm);
                        q.centre_sd_mm = Some(sd);
                        q.fraction = if t.applied { 1.0 } else { ratio(cl.max_sd_mm, sd).min(0.95) };
                        if t.applied {
                            pinch_result.push(format!("{f} {:.1}/{:.1}", t.radius_mm, t.offset_mm));
                        }
                    }
                    if pinch.is_none() && *f != Finger::Thumb {
                        q.label = format!("{f} (no pinch{})", if q.fraction >= 1.0 { ": radius through the thumb's" } else { "" });
                    }
                }
                advice = c.advice.clone();
            }
        }
        let any_pinch = matches!(contact, ContactStep::Fitted(c) if !c.pinches.is_empty());
        for status in out.iter_mut() {
            match status.step {
                TIP_PRESS => {
                    // The contact step's own lines: its frames, per finger the press, the pinch
                    // and the radius and offset fitted, what to repeat.
                    status.details = contact.to_string().lines().map(|l| l.trim().to_string()).filter(|l| !l.is_empty()).collect();
                    status.state = press_state.clone().unwrap_or_else(|| found_state(&press_parts, !matches!(contact, ContactStep::NotFound)));
                    status.result = (!press_result.is_empty()).then(|| format!("tip radius + marker offset {} mm", press_result.join(", ")));
                    status.parts = std::mem::take(&mut press_parts);
                }
                PINCH => {
                    status.state = if any_pinch { found_state(&pinch_parts, true) } else { StepState::Missing };
                    status.result = (!pinch_result.is_empty()).then(|| format!("tip radius / marker offset {} mm", pinch_result.join(", ")));
                    status.parts = if any_pinch || !pinch_result.is_empty() { std::mem::take(&mut pinch_parts) } else { Vec::new() };
                }
                _ => {}
            }
            if matches!(status.step, TIP_PRESS | PINCH) && !status.is_done() && !advice.is_empty() {
                status.instruction = format!("{}; to repeat: {}", status.instruction, advice.join("; "));
            }
            // Nothing of a missing step to show but what it determines and what to do.
            if status.state == StepState::Missing {
                status.parts.clear();
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::DeviceConfig;
    use fingertrack_dtrack::{Body, Marker};

    fn device(toml: &str) -> HandDevice {
        DeviceConfig::from_toml_str(toml).unwrap().hands.remove(0)
    }

    const FOUR_FINGERS: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 3
fingers = ["index", "middle", "ring", "little"]
tip_offset_mm = 6.0
thumb_nail_mm = [10.0, 7.0]
slots = [["index"], ["middle"], ["ring"], ["little"]]
"#;

    const FIVE_FINGERS: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 3
fingers = ["thumb", "index", "middle", "ring", "little"]
tip_offset_mm = 6.0
thumb_nail_mm = [10.0, 7.0]
slots = [["thumb_tip"], ["thumb_nail"], ["index"], ["middle"], ["ring"], ["little"]]
"#;

    /// The target at the room origin, unrotated: hand-target coordinates are room coordinates.
    fn frame_with(number: u64, markers: &[DVec3]) -> Frame {
        Frame {
            number,
            bodies: vec![Body { id: 3, quality: 1.0, position: [0.0; 3], rotation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] }],
            markers: markers.iter().enumerate().map(|(i, p)| Marker { id: i as u32 + 1, quality: 1.0, position: p.to_array() }).collect(),
            ..Frame::default()
        }
    }

    /// Long finger k's straight marker at flexion θ (rad): MCPs 20 mm apart across the hand,
    /// below the target; each finger spread 8° more than the last, bending about its own
    /// across-axis, radius 80 mm.
    fn sprawl_marker(k: usize, theta: f64) -> DVec3 {
        let mcp = DVec3::new(0.0, -20.0 * k as f64, -30.0);
        let spread = (8.0 * k as f64 - 12.0).to_radians();
        let along = DVec3::new(spread.cos(), spread.sin(), 0.0);
        mcp + 80.0 * (along * theta.cos() - DVec3::Z * theta.sin())
    }

    /// A one-way sweep from −10° growing by 0.25° a frame, one finger per frame (4 slots): each
    /// finger's arc so far is known by construction; the fractions never go down as it grows,
    /// the arc reported is the swept one, and the step ends done, with the right lengths.
    #[test]
    fn sprawl_fractions_grow_with_the_arc_and_the_step_gets_done() {
        let hand = device(FOUR_FINGERS);
        let mut c = Calibrator::new(&hand);
        let start = c.progress();
        assert_eq!(start.steps.iter().map(|s| s.step).collect::<Vec<_>>(), [FINGER_SPRAWL, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS], "no thumb: no thumb steps, no pinch");
        assert_eq!(start.steps[0].step, FINGER_SPRAWL);
        assert_eq!(start.steps[0].state, StepState::Missing);
        let theta = |n: u64| (-10.0 + 0.25 * n as f64).to_radians();
        let mut last: Option<Vec<f64>> = None;
        let mut last_step = 0.0;
        let mut saw_in_progress = false;
        let mut done_at = None;
        for n in 0..480u64 {
            let k = (n % 4) as usize;
            c.add_frame(&frame_with(n, &[sprawl_marker(k, theta(n))]));
            if n % 20 != 19 {
                continue;
            }
            let p = c.progress();
            let s = &p.steps[0];
            let fractions: Vec<f64> = s.parts.iter().map(|q| q.fraction).collect();
            if let Some(prev) = &last {
                for (i, (a, b)) in prev.iter().zip(&fractions).enumerate() {
                    assert!(b + 1e-12 >= *a, "part {} went down at frame {n}: {a} → {b} ({s})", s.parts[i].label);
                }
            }
            assert!(s.fraction() + 1e-12 >= last_step, "step fraction went down at frame {n}: {s}");
            // The arc each finger swept so far: from its first sample (frame k) to its last.
            for (k, part) in s.parts.iter().take(4).enumerate() {
                let first = k as u64;
                let latest = n - (n + 4 - k as u64) % 4;
                let swept = (theta(latest) - theta(first)).to_degrees();
                // Below MIN_MOTION_MM of motion no arc is measured (a 20° sweep of 80 mm is a
                // 28 mm chord: measured by then).
                if part.covered > 0.0 || swept >= 20.0 {
                    assert!((part.covered - swept).abs() < 0.01, "{}: arc {} vs swept {swept}", part.label, part.covered);
                }
                assert_eq!(part.samples as u64, (latest - first) / 4 + 1);
            }
            saw_in_progress |= matches!(s.state, StepState::InProgress(_));
            if s.is_done() && done_at.is_none() {
                done_at = Some(n);
                let ok = s.parts.iter().all(|q| q.covered >= 60.0 && q.samples >= 30 || q.label == "spread");
                assert!(ok, "done only with every arc ≥ 60° and 30 samples: {s}");
                assert!(p.required_done());
            }
            last = Some(fractions);
            last_step = s.fraction();
        }
        assert!(saw_in_progress);
        let done_at = done_at.expect("the sprawl gets done");
        // Every finger's arc reaches 60° (240 frames of 0.25°) at frame 243; no sooner.
        assert!((243..400).contains(&done_at), "done at frame {done_at}");
        let (profile, report) = c.finish().unwrap();
        assert!(report.steps[0].is_done(), "{report}");
        for f in &profile.long_fingers {
            let l = f.geometry.lengths.iter().sum::<f64>();
            assert!((l - 74.0).abs() < 1e-6, "{:?}: length {l} = 80 − 6", f.finger);
        }
    }

    /// Long finger k's marker with its MCP flexed by θ and only its DIP bent by α (rad), the
    /// geometry of [`sprawl_marker`]: the DIP 80 − L3' from the MCP on the straight finger's ray,
    /// the marker L3' = 26 mm beyond it (distal 20 + offset 6).
    fn hold_marker(k: usize, theta: f64, alpha: f64) -> DVec3 {
        let mcp = DVec3::new(0.0, -20.0 * k as f64, -30.0);
        let spread = (8.0 * k as f64 - 12.0).to_radians();
        let along = DVec3::new(spread.cos(), spread.sin(), 0.0);
        let dir = |a: f64| along * a.cos() - DVec3::Z * a.sin();
        mcp + 54.0 * dir(theta) + 26.0 * dir(theta + alpha)
    }

    /// The tip-hold step on a synthetic recording: the sprawl (each finger 0–70° and back, twice),
    /// then each finger in turn bends only its DIP 0–70° with the MCP at 20° and the PIP straight.
    /// The step is missing after the sprawl, in progress while the fingers hold one by one (its
    /// fraction never down), done once all four did; L3' is 26 mm to 0.05 mm (noiseless) and the
    /// profile's distal 26 − 6 = 20 mm, the rest split by φ; the curl and the press stay missing.
    #[test]
    fn tip_hold_goes_missing_in_progress_done() {
        let hand = device(FOUR_FINGERS);
        let mut c = Calibrator::new(&hand);
        let mut n = 0u64;
        let sprawl = |n: u64| (35.0 - 35.0 * (n as f64 * std::f64::consts::TAU / 240.0).cos()).to_radians();
        while n < 480 {
            let k = (n % 4) as usize;
            c.add_frame(&frame_with(n, &[sprawl_marker(k, sprawl(n))]));
            n += 1;
        }
        let p = c.progress();
        assert!(p.steps[0].is_done(), "{}", p.steps[0]);
        assert_eq!(p.steps.iter().map(|s| s.step).collect::<Vec<_>>(), [FINGER_SPRAWL, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS]);
        assert!(p.steps[1..].iter().all(|s| s.state == StepState::Missing), "{:?}", p.steps);
        // The hold: 320 frames per finger (80 samples of its marker), 4 cycles of 0–70°.
        let rest = 20f64.to_radians();
        let (mut saw_in_progress, mut last) = (false, 0.0);
        for holding in 0..4usize {
            for i in 0..320u64 {
                let k = (n % 4) as usize;
                let alpha = if k == holding { (35.0 - 35.0 * (i as f64 * std::f64::consts::TAU / 80.0).cos()).to_radians() } else { 0.0 };
                c.add_frame(&frame_with(n, &[hold_marker(k, rest, alpha)]));
                n += 1;
                if i % 40 == 39 {
                    let s = c.progress().steps[1].clone();
                    assert!(s.fraction() + 1e-12 >= last, "fraction down at frame {n}: {s}");
                    last = s.fraction();
                    if holding < 3 {
                        assert!(!s.is_done(), "done before the little finger held: {s}");
                    }
                    saw_in_progress |= matches!(s.state, StepState::InProgress(f) if f > 0.0);
                }
            }
        }
        assert!(saw_in_progress);
        let p = c.progress();
        let hold = &p.steps[1];
        assert!(hold.is_done(), "{hold}");
        for part in &hold.parts {
            assert!((part.covered - 70.0).abs() < 1.0 && part.samples >= 60, "{hold}");
        }
        assert_eq!(p.steps[2].state, StepState::Missing, "no curl: {}", p.steps[2]);
        assert_eq!(p.steps[3].state, StepState::Missing, "no press: {}", p.steps[3]);
        let (profile, report) = c.finish().unwrap();
        assert_eq!(report.steps, p.steps, "finish reports what progress showed");
        let ProportionStep::Found { fingers, .. } = &report.proportions else { panic!("{report}") };
        for (f, fp) in profile.long_fingers.iter().zip(fingers) {
            let h = fp.hold.as_ref().unwrap();
            assert!((h.outer_mm - 26.0).abs() < 0.05, "{:?}: L3' {}", f.finger, h.outer_mm);
            let [l1, l2, l3] = f.geometry.lengths;
            assert!((l3 - 20.0).abs() < 0.05 && (l1 / l2 - crate::long_finger::PHI).abs() < 1e-9, "{:?}", f.geometry.lengths);
            assert!((l1 + l2 + l3 - 74.0).abs() < 0.05);
        }
    }

    /// The curl's PIP estimate inverts the chain it assumes: markers of a finger with the φ split
    /// of R − L3', DIP = ⅔ PIP and the MCP straight give back the deepest PIP (50°); no samples or
    /// a straight finger give 0.
    #[test]
    fn curl_pip_estimate_inverts_its_chain() {
        use crate::long_finger::{LongFingerAngles, LongFingerGeometry, PHI, forward};
        let (r, outer, t) = (92.0, 26.0, 6.0);
        let rest = r - outer;
        let g = LongFingerGeometry::new(DVec3::new(1.0, 2.0, -30.0), DVec3::Z, DVec3::X, 1.0, [rest * PHI / (1.0 + PHI), rest / (1.0 + PHI), outer - t], t);
        assert!((g.straight_distance() - r).abs() < 1e-9);
        let samples: Vec<(u64, DVec3)> = (0..=50)
            .map(|i| {
                let pip = (i as f64).to_radians();
                (i, forward(&g, &LongFingerAngles { pip, dip: 2.0 / 3.0 * pip, ..Default::default() }).marker)
            })
            .collect();
        let est = crate::proportions::curl_pip_estimate_deg(&g, outer, &samples);
        assert!((est - 50.0).abs() < 1e-6, "{est}");
        assert_eq!(crate::proportions::curl_pip_estimate_deg(&g, outer, &[]), 0.0);
        assert_eq!(crate::proportions::curl_pip_estimate_deg(&g, outer, &samples[..1]), 0.0);
    }

    /// A hand whose thumb never moved (its markers absent): the thumb steps are missing, with
    /// what to do, and the required steps are not done.
    #[test]
    fn a_missing_step_says_what_to_do() {
        let hand = device(FIVE_FINGERS);
        let mut c = Calibrator::new(&hand);
        for n in 0..600u64 {
            let slot = (n % 6) as usize;
            let markers = if slot >= 2 { vec![sprawl_marker(slot - 2, (-10.0 + 0.15 * n as f64).to_radians())] } else { vec![] };
            c.add_frame(&frame_with(n, &markers));
        }
        let p = c.progress();
        assert_eq!(p.steps.iter().map(|s| s.step).collect::<Vec<_>>(), [FINGER_SPRAWL, THUMB_CIRCLING, THUMB_BENDING, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS, PINCH]);
        assert!(p.steps[3..].iter().all(|s| s.state == StepState::Missing && !s.required), "{:?}", p.steps);
        assert!(p.steps[0].is_done(), "{}", p.steps[0]);
        let circling = &p.steps[1];
        assert_eq!(circling.state, StepState::Missing);
        assert!(circling.required);
        assert!(circling.instruction.contains("circle it about its base"), "{}", circling.instruction);
        assert!(circling.to_string().contains("missing") && circling.to_string().contains("circle"), "{circling}");
        assert_eq!(p.steps[2].state, StepState::Missing);
        assert!(!p.steps[2].required);
        assert!(!p.required_done());
        assert_eq!(p.frames_used, 600);
        let e = c.finish().unwrap_err();
        assert_eq!(e.finger, Some(Finger::Thumb), "{e}");
    }

    /// NaN and infinite positions (markers and target) neither panic nor count as samples: the
    /// markers are counted as ignored points, the targets as frames without the target.
    #[test]
    fn garbage_input_is_counted_and_does_not_panic() {
        let hand = device(FIVE_FINGERS);
        let mut c = Calibrator::new(&hand);
        let nan = DVec3::splat(f64::NAN);
        for n in 0..200u64 {
            let mut f = frame_with(n, &[nan, DVec3::new(f64::INFINITY, 0.0, 0.0), DVec3::new(10.0, f64::NAN, 3.0)]);
            match n % 4 {
                0 => f.bodies[0].position = [f64::NAN, 0.0, 0.0],
                1 => f.bodies[0].rotation = [f64::NAN; 9],
                2 => f.bodies.clear(),
                _ => {}
            }
            c.add_frame(&f);
            if n % 10 == 0 {
                let p = c.progress();
                assert!(p.steps.iter().all(|s| !s.is_done()));
                for s in &p.steps {
                    let _ = s.to_string();
                    assert!((0.0..=1.0).contains(&s.fraction()), "{s}");
                }
            }
        }
        let p = c.progress();
        assert_eq!(p.frames_without_target, 150);
        assert_eq!(p.frames_used, 50);
        assert_eq!(p.points_ignored, 150, "three bad markers in each of the 50 frames with a target");
        assert!(p.steps.iter().all(|s| s.state == StepState::Missing), "{:?}", p.steps);
        assert!(c.finish().is_err());
    }

    /// The centre SDs against hand-computed values: a full circle of n points, radius r:
    /// Σ u uᵀ − b bᵀ/n = n/2 in the plane (b = 0), n along the normal, so SD = σ √(2/n); a
    /// sphere's centre from points spread evenly over it (± on three axes): Σ u uᵀ = n/3 I.
    #[test]
    fn centre_sd_matches_hand_computed_values() {
        let n = 360;
        let pts: Vec<DVec3> = (0..n).map(|i| {
            let a = (i as f64).to_radians();
            DVec3::new(50.0 * a.cos(), 50.0 * a.sin(), 0.0)
        }).collect();
        let c = fit::fit_circle_3d(&pts).unwrap();
        let sd = circle_centre_sd(&pts, &c, 0.3);
        assert!((sd - 0.3 * (2.0 / n as f64).sqrt()).abs() < 1e-9, "{sd}");
        let axes = [DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z];
        let sphere: Vec<DVec3> = (0..60).map(|i| axes[i % 6] * 40.0).collect();
        let sd = sphere_centre_sd(&[&sphere], DVec3::ZERO, 0.3);
        assert!((sd - 0.3 / (60.0f64 / 3.0).sqrt()).abs() < 1e-9, "{sd}");
        // All points in one direction: nothing determines the centre along it.
        let line: Vec<DVec3> = (0..10).map(|_| DVec3::X * 40.0).collect();
        assert_eq!(sphere_centre_sd(&[&line], DVec3::ZERO, 0.3), f64::INFINITY);
    }
}
