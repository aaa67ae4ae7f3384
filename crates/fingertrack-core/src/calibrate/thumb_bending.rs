//! The thumb bending: the IP joint circling the MCP gives the metacarpal and proximal links.

use super::*;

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

/// (tip, nail) marker pairs of the frames from `from` on: each nail sample with the tip at its
/// frame, the same frame's or linearly interpolated between the tip samples on either side when
/// both are within 12 frames (time-division slots light the two markers in different frames).
pub(crate) fn marker_pairs(tip: &[(u64, DVec3)], nail: &[(u64, DVec3)], from: u64) -> Vec<(DVec3, DVec3)> {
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

/// The samples with the thumb markers' cut to the thumb's own steps: when the bending is found
/// before the next step starts (`later`, the tip hold's or curl's first frame), the thumb's
/// samples end there, so that a relaxed or moving thumb during the later steps enters neither
/// the circling's nor the bending's fit; otherwise (no later step, or the bending after it) all.
pub(crate) fn thumb_step_samples(samples: &[Vec<(u64, DVec3)>; 6], later: Option<u64>, limits: &CalibrationLimits) -> [Vec<(u64, DVec3)>; 6] {
    let mut out = samples.clone();
    if let Some(c) = later {
        let before = |m: MarkerSite| -> Vec<(u64, DVec3)> { samples[m.index()].iter().copied().filter(|x| x.0 < c).collect() };
        let (tip, nail) = (before(MarkerSite::ThumbTip), before(MarkerSite::ThumbNail));
        if thumb_bend_start(&tip, &nail, limits).is_some() {
            out[MarkerSite::ThumbTip.index()] = tip;
            out[MarkerSite::ThumbNail.index()] = nail;
        }
    }
    out
}

/// The thumb bending fitted on the hand frame: its first and last frame, and the links or why
/// they were refused.
pub(crate) type BendingFit = ((u64, u64), Result<ThumbLinks, String>);

impl Calibrator {
    /// The thumb's steps on the hand `frame`: the circling's concentric spheres (the straight
    /// thumb, before the bending), then the bending's links, applied when they pass the checks;
    /// the thumb's report row goes first in `reports`, the bending's outcome into `steps`.
    /// `Ok(None)` for a hand without a thumb.
    pub(crate) fn fit_thumb_steps(
        &self,
        frame: &RigidTransform,
        samples: &[Vec<(u64, DVec3)>; 6],
        curl_cut: Option<u64>,
        targets: &StepTargets,
        steps: &mut [StepOutcome],
        reports: &mut Vec<FingerReport>,
    ) -> Result<Option<ThumbProfile>, CalibrationError> {
        let (hand, limits) = (&self.hand, &self.limits);
        if hand.has_finger(Finger::Thumb) {
            if !hand.has_thumb_nail() {
                return Err(fail(
                    Some(Finger::Thumb),
                    "the thumb needs its nail marker (thumb_nail) in the device's schedule to be calibrated: add it, or leave the thumb out of `fingers`",
                ));
            }
            let thumb_samples = thumb_step_samples(samples, curl_cut, limits);
            let tip: Vec<(u64, DVec3)> = thumb_samples[MarkerSite::ThumbTip.index()].clone();
            let nail: Vec<(u64, DVec3)> = thumb_samples[MarkerSite::ThumbNail.index()].clone();
            let bend_start = thumb_bend_start(&tip, &nail, limits);
            let straight = |s: &[(u64, DVec3)]| -> Vec<(u64, DVec3)> { s.iter().copied().filter(|x| bend_start.is_none_or(|b| x.0 < b)).collect() };
            let (mut profile, report) = fit_thumb(hand, frame, &straight(&tip), &straight(&nail), limits)?;
            reports.insert(0, report);
            let bending = match bend_start {
                None => None,
                Some(b) => {
                    let pairs = marker_pairs(&tip, &nail, b);
                    let first_frame = b;
                    let last_frame = tip.last().map_or(b, |x| x.0).max(nail.last().map_or(b, |x| x.0));
                    let in_hand: Vec<(DVec3, DVec3)> = pairs.iter().map(|(t, n)| (frame.inverse_transform_point(*t), frame.inverse_transform_point(*n))).collect();
                    let links = fit_thumb_links(&profile.geometry, &in_hand, limits).map_err(|e| e.message);
                    if let Ok(links) = &links {
                        profile.geometry = links.apply(&profile.geometry);
                    }
                    Some(((first_frame, last_frame), links))
                }
            };
            if let Some(status) = steps.iter_mut().find(|s| s.step == THUMB_BENDING) {
                *status = self.thumb_bending_status(&thumb_samples, bend_start, targets, Some(bending));
            }
            Ok(Some(profile))
        } else {
            Ok(None)
        }
    }

    /// The thumb bending's one outcome: measured on the thumb's samples after `bend_start`, and,
    /// once [`Calibrator::finish`] fitted it on the hand frame (`fitted`: `Some(None)` when the
    /// step is not in the recording, else its frames and links or why they were refused), what
    /// the fit did.
    pub(crate) fn thumb_bending_status(&self, samples: &[Vec<(u64, DVec3)>; 6], bend_start: Option<u64>, targets: &StepTargets, fitted: Option<Option<BendingFit>>) -> StepOutcome {
        let mut status = self.measured_thumb_bending(samples, bend_start, targets);
        match fitted {
            None => {}
            Some(None) => {
                status.state = StepState::Missing;
                status.result = None;
                status.parts.clear();
                status.determines = "the thumb's metacarpal and proximal lengths separately (not in the recording: split equally)".to_string();
            }
            Some(Some(((first_frame, last_frame), fit))) => {
                status.frames = Some((first_frame, last_frame));
                match fit {
                    Ok(links) => {
                        status.result = Some(format!(
                            "frames {first_frame}–{last_frame}: metacarpal {:.1} mm, proximal {:.1} mm (sum {:+.1} mm from the circling's), applied",
                            links.metacarpal_mm, links.proximal_mm, links.sum_mismatch_mm
                        ));
                        if !status.is_done() {
                            status.instruction = Instruction::Refine;
                        }
                        status.fit = Some(StepFit::ThumbLinks(links));
                    }
                    Err(message) => {
                        status.state = StepState::Rejected(format!("frames {first_frame}–{last_frame}, not used (metacarpal and proximal split equally): {message}"));
                    }
                }
            }
        }
        status
    }

    fn measured_thumb_bending(&self, samples: &[Vec<(u64, DVec3)>; 6], bend_start: Option<u64>, targets: &StepTargets) -> StepOutcome {
        let limits = &self.limits;
        let mut status = StepOutcome::missing(THUMB_BENDING, "the thumb's metacarpal and proximal lengths separately (else split equally)");
        let Some(start) = bend_start else { return status };
        let tip = &samples[MarkerSite::ThumbTip.index()];
        let nail = &samples[MarkerSite::ThumbNail.index()];
        let straight = |s: &[(u64, DVec3)]| -> Vec<(u64, DVec3)> { s.iter().copied().filter(|x| x.0 < start).collect() };
        let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
        let Ok((thumb, _)) = fit_thumb(&self.hand, &identity, &straight(tip), &straight(nail), limits) else {
            status.state = StepState::InProgress(0.0);
            status.instruction = Instruction::AfterThumbCircling;
            return status;
        };
        let pairs = marker_pairs(tip, nail, start);
        let ips: Vec<DVec3> = pairs.iter().filter_map(|(t, n)| crate::thumb::ip_from_markers(&thumb.geometry, *t, *n)).collect();
        let mut part = part("IP joint", ips.len(), limits.min_samples, targets.thumb_bend_arc_deg, "°", Some(targets.max_thumb_mcp_sd_mm));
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
