//! The finger sprawl: each straight long finger's arc about its MCP (centre, radius, plane).

use super::*;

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
pub(crate) const SPRAWL_HOW: &str = "Record the calibration motion: hand target and markers visible, spread the fingers wide and, keeping them straight, move them up and down from the knuckles several times, each through 60° or more; then circle the straight thumb (docs/calibration.md)";

pub(crate) fn fit_finger_arc(f: Finger, pts: &[DVec3], limits: &CalibrationLimits) -> Result<fit::Circle3, CalibrationError> {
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

/// A straight finger's MCP-to-marker radius: its length within the calibration's 20–150 mm.
pub(crate) fn plausible_finger_radius(radius: f64, tip_offset_mm: f64) -> bool {
    let length = radius - tip_offset_mm;
    length > 20.0 && length < 150.0
}

/// The long fingers whose sprawl arcs were fitted on their swings alone, with the swing samples.
pub(crate) type Swings = Vec<(Finger, Vec<(u64, DVec3)>)>;

/// The error of a sprawl arc whose radius is no finger's.
fn implausible_length(f: Finger, radius: f64, tip_offset_mm: f64) -> CalibrationError {
    fail(
        Some(f),
        format!("fitted finger length {:.1} mm is implausible (radius {radius:.1} mm, tip offset {tip_offset_mm} mm): repeat with the finger straight", radius - tip_offset_mm),
    )
}

/// One long finger's sprawl arc: the finger, its plane + circle fit (target coordinates), the
/// samples it used and its plane normal's standard deviation (radians).
pub(crate) type SprawlArc = (Finger, fit::Circle3, usize, f64);

/// The sprawl's arcs, one per long finger of `hand`, fitted on its tip marker's samples before
/// `curl_cut` (the tip hold and curl's first frame); errors say what to repeat.
///
/// When a finger's arc does not fit on those samples (the fingers held still at another spread
/// before or after the sprawl, a later step taken to start inside it), it is fitted on the
/// sprawl's own swing frames alone ([`sprawl_swings`]): the first run of fast marker motion whose
/// arc passes every check of [`fit_finger_arc`] with a finger's radius. Also returns the swing samples of each finger
/// fitted so (none when every arc fitted on its samples before `curl_cut`).
/// Swing samples more than `gap_frames` apart (a second of the recording) belong to different
/// runs: a swing's turning points pause for a fraction of a second, the steps around the sprawl
/// hold the long fingers still for seconds.
pub(crate) fn fit_sprawl_arcs(hand: &HandDevice, samples: &[Vec<(u64, DVec3)>; 6], curl_cut: Option<u64>, gap_frames: u64, limits: &CalibrationLimits) -> Result<(Vec<SprawlArc>, Swings), CalibrationError> {
    let long: Vec<Finger> = hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
    if long.len() < 2 {
        return Err(fail(None, "at least two long fingers are needed to find the hand's up vector (docs/method.md)"));
    }
    let mut circles = Vec::new();
    let mut swings = Vec::new();
    for &f in &long {
        let all = &samples[f.tip_marker().index()];
        let seen = all.len();
        let pts: Vec<DVec3> = all.iter().filter(|s| curl_cut.is_none_or(|c| s.0 < c)).map(|s| s.1).collect();
        let fitted = if pts.len() < limits.min_samples && seen >= limits.min_samples {
            // The marker is there, but what precedes the later steps is no sprawl.
            Err(fail(
                Some(f),
                format!(
                    "no finger sprawl found: its marker is seen in {seen} frames, but the recording does not begin with the calibration motion (only {} samples before the motion that follows, from frame {}). {SPRAWL_HOW}",
                    pts.len(),
                    curl_cut.map_or_else(|| "?".to_string(), |c| c.to_string())
                ),
            ))
        } else {
            // An implausible radius fails as the profile would (a still finger fits a tiny circle).
            fit_finger_arc(f, &pts, limits).and_then(|c| if plausible_finger_radius(c.radius, hand.tip_offset_mm) { Ok(c) } else { Err(implausible_length(f, c.radius, hand.tip_offset_mm)) })
        };
        let (c, pts) = match fitted {
            Ok(c) => (c, pts),
            Err(error) => {
                let Some((c, run)) = sprawl_swings(all, gap_frames).into_iter().find_map(|run| fit_swing_arc(f, run, limits).filter(|(c, _)| plausible_finger_radius(c.radius, hand.tip_offset_mm))) else {
                    return Err(error);
                };
                let pts = run.iter().map(|s| s.1).collect();
                swings.push((f, run));
                (c, pts)
            }
        };
        let normal_sd = plane_normal_sd(&pts, &c);
        circles.push((f, c, pts.len(), normal_sd));
    }
    Ok((circles, swings))
}

/// One run of swings' arc: the run without the samples off its circle ([`trim_off_circle`]: a
/// finger turning to another spread at the run's end); `None` unless the arc passes every check
/// of [`fit_finger_arc`].
fn fit_swing_arc(f: Finger, run: Vec<(u64, DVec3)>, limits: &CalibrationLimits) -> Option<(fit::Circle3, Vec<(u64, DVec3)>)> {
    let run = trim_off_circle(run);
    let pts: Vec<DVec3> = run.iter().map(|s| s.1).collect();
    let c = fit_finger_arc(f, &pts, limits).ok()?;
    // A straight finger swings about its knuckle through well under a half turn (flexion about
    // 90°, hyperextension 20–45°): a wider arc is points of other markers taken for this one.
    // And the swings stand in for a sprawl only when they nearly determine the MCP.
    // The bound is twice the sprawl's target for done, with the same noise floor.
    let targets = StepTargets::default();
    let centre_sd = fingertrack_fit::circle_centre_sd(&pts, &c, c.rms.max(targets.noise_floor_mm));
    (c.arc_deg <= MAX_SWING_ARC_DEG && centre_sd <= 2.0 * targets.max_centre_sd_mm).then_some((c, run))
}

/// The widest arc (degrees) a straight finger's marker can sweep about its MCP.
const MAX_SWING_ARC_DEG: f64 = 180.0;

/// `samples` without those off the circle fitted to them: refitted without the samples whose
/// distance to the circle exceeds the median + 4 robust SDs (1.4826 × MAD), at least 1 mm, at
/// most three times, keeping at least half of them (else the last set kept).
pub(crate) fn trim_off_circle(mut samples: Vec<(u64, DVec3)>) -> Vec<(u64, DVec3)> {
    let keep = samples.len() / 2;
    for _ in 0..3 {
        let pts: Vec<DVec3> = samples.iter().map(|s| s.1).collect();
        let Ok(c) = fit::fit_circle_3d(&pts) else { break };
        let distance = |p: DVec3| {
            let d = p - c.center;
            let h = d.dot(c.normal);
            let rho = (d - c.normal * h).length();
            (h * h + (rho - c.radius).powi(2)).sqrt()
        };
        let e: Vec<f64> = pts.iter().map(|p| distance(*p)).collect();
        let median = median_of(&mut e.clone());
        let mut dev: Vec<f64> = e.iter().map(|x| (x - median).abs()).collect();
        let bound = (median + 4.0 * fit::robust_sd(median_of(&mut dev))).max(1.0);
        let kept: Vec<(u64, DVec3)> = samples.iter().zip(&e).filter(|(_, x)| **x <= bound).map(|(s, _)| *s).collect();
        if kept.len() == samples.len() || kept.len() < keep {
            break;
        }
        samples = kept;
    }
    samples
}

/// The runs of fast motion in one marker's samples (target coordinates, frame order), in frame
/// order: a sample swings when its speed (over the samples two before and two after it) is above
/// a quarter of the 95th percentile of every sample's speed; swing samples no more than
/// `gap_frames` apart form one run. The sprawl's up-and-down swings are the marker's fastest
/// motion; a still hand, tremor and drift lie far below a quarter of it, and the turning points
/// of a swing keep 97 % of its arc (a sinusoid's speed is below a quarter of its peak only within
/// 3 % of its extremes).
pub(crate) fn sprawl_swings(samples: &[(u64, DVec3)], gap_frames: u64) -> Vec<Vec<(u64, DVec3)>> {
    const K: usize = 2;
    if samples.len() < 2 * K + 1 {
        return Vec::new();
    }
    // The marker's usual step between samples (frames): its time slot's period.
    let mut steps: Vec<f64> = samples.windows(2).map(|w| w[1].0.saturating_sub(w[0].0) as f64).collect();
    let step = median_of(&mut steps).max(1.0);
    let speed: Vec<f64> = (0..samples.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(K), (i + K).min(samples.len() - 1));
            let frames = samples[b].0.saturating_sub(samples[a].0);
            // A gap in the samples (marker hidden) is no motion.
            if frames == 0 || frames as f64 > 4.0 * step * (b - a) as f64 { 0.0 } else { (samples[b].1 - samples[a].1).length() / frames as f64 }
        })
        .collect();
    let mut sorted: Vec<f64> = speed.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return Vec::new();
    }
    sorted.sort_by(f64::total_cmp);
    let threshold = 0.25 * sorted[((sorted.len() - 1) as f64 * 0.95) as usize];
    if !(threshold > 0.0) {
        return Vec::new();
    }
    let mut runs: Vec<Vec<(u64, DVec3)>> = Vec::new();
    for (_, s) in samples.iter().enumerate().filter(|(i, _)| speed[*i] > threshold) {
        match runs.last_mut() {
            Some(run) if run.last().is_some_and(|l| s.0 - l.0 <= gap_frames) => run.push(*s),
            _ => runs.push(vec![*s]),
        }
    }
    runs
}

/// The long fingers' profiles and report rows from their sprawl arcs in the hand `frame`: the
/// MCP at the arc's centre, the length from its radius less the tip offset (split by φ), the
/// finger's own up vector where its arc determines it.
pub(crate) fn long_finger_profiles(hand: &HandDevice, frame: &RigidTransform, circles: &[SprawlArc], limits: &CalibrationLimits) -> Result<(Vec<LongFingerProfile>, Vec<FingerReport>), CalibrationError> {
    // Check the long fingers really point along +x (the circle samples lie distal of the MCPs on average).
    let sign = hand.side.thumbward_sign();

    let mut long_fingers = Vec::new();
    let mut reports = Vec::new();
    for (f, c, n, normal_sd) in circles {
        let mcp = frame.inverse_transform_point(c.center);
        let length = c.radius - hand.tip_offset_mm;
        if !plausible_finger_radius(c.radius, hand.tip_offset_mm) {
            return Err(implausible_length(*f, c.radius, hand.tip_offset_mm));
        }
        let own_up = finger_plane_up(frame.inverse_transform_vector(c.normal), *normal_sd, limits);
        let geometry = LongFingerGeometry::new(mcp, own_up.unwrap_or(DVec3::Z), DVec3::X, sign, fibonacci_lengths(length), hand.tip_offset_mm);
        let quality = FitQuality { samples: *n, arc_deg: c.arc_deg, rms_mm: c.rms };
        long_fingers.push(LongFingerProfile { finger: *f, geometry, tip_radius: f.default_tip_radius_mm(), quality, coupling: None });
        let plane_tilt_deg = own_up.map(|u| u.angle_between(DVec3::Z).to_degrees());
        reports.push(FingerReport { finger: *f, quality, length_mm: length, radius_mm: c.radius, plane_tilt_deg });
    }
    Ok((long_fingers, reports))
}

impl Calibrator {
    pub(crate) fn sprawl_status(&self, (samples, problems): &Labelled, targets: &StepTargets) -> StepOutcome {
        let limits = &self.limits;
        let mut parts = Vec::new();
        let mut normals = Vec::new();
        let mut lengths = Vec::new();
        let long: Vec<Finger> = self.hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        for &f in &long {
            let m = f.tip_marker().index();
            let pts: Vec<DVec3> = samples[m].iter().map(|s| s.1).collect();
            let mut part = part(f.name(), pts.len(), limits.min_samples, targets.sprawl_arc_deg, "°", Some(targets.max_centre_sd_mm));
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
        let mut status = StepOutcome {
            step: FINGER_SPRAWL,
            required: true,
            state: state_of(&parts),
            determines: "the long fingers' base joints (MCPs), lengths and bending planes, and the hand's up vector".to_string(),
            instruction: Instruction::Motion { target_deg: Some(targets.sprawl_arc_deg) },
            result,
            parts,
            details: Vec::new(),
            frames: None,
            fit: None,
        };
        if long.len() < 2 {
            status.state = StepState::Rejected("at least two long fingers are needed to find the hand's up vector".to_string());
        }
        status
    }

    /// The sprawl's status when some arcs were fitted on the swings alone ([`fit_sprawl_arcs`]):
    /// measured on the samples the fit used (`used`: per long finger, its swings or its samples
    /// before the later steps), with a line naming the frames.
    pub(crate) fn sprawl_from_swings(&self, used: [Vec<(u64, DVec3)>; 6], swings: &[(Finger, Vec<(u64, DVec3)>)], steps: &mut [StepOutcome], targets: &StepTargets) {
        let Some(status) = steps.iter_mut().find(|s| s.step == FINGER_SPRAWL) else { return };
        *status = self.sprawl_status(&(used, Default::default()), targets);
        let runs: Vec<String> = swings.iter().map(|(f, run)| format!("{f} frames {}–{}", run.first().map_or(0, |s| s.0), run.last().map_or(0, |s| s.0))).collect();
        status.details.push(format!(
            "fitted on the swings alone ({}): the frames around them lie off the fingers' arcs (fingers held still at another spread, or a later motion), so they are left out",
            runs.join(", ")
        ));
    }
}
