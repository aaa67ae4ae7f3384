//! The thumb bending: the IP joint circling the MCP gives the metacarpal and proximal links.

use super::*;

pub use super::thumb_circling::frames::{
    MAX_WINDOW_RMS_MM, MIN_INSIDE_MM, MIN_LOOP_RATIO, MIN_LOOP_SPREAD_MM, MIN_WINDOW_ARC_DEG, ThumbFrames, WINDOW_S, find_thumb_frames,
};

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
    /// Standard deviations (mm) propagated from the fits: the metacarpal's from the MCP
    /// centre's (worst direction, [`fit::circle_centre_sd`]) and, once the calibration adds it,
    /// the CMC's ([`fit::sphere_centre_sd`]); the proximal's from the circle fit's radius (the
    /// centre profiled in, its covariance σ²·N⁻¹). σ is the circle's RMS, at least 0.2 mm.
    pub metacarpal_sd_mm: f64,
    pub proximal_sd_mm: f64,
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
    let sigma = c.rms.max(StepTargets::default().noise_floor_mm);
    Ok(ThumbLinks {
        metacarpal_mm: metacarpal,
        proximal_mm: proximal,
        mcp: c.center,
        quality: FitQuality { samples: ips.len(), arc_deg: c.arc_deg, rms_mm: c.rms },
        sum_mismatch_mm,
        metacarpal_sd_mm: fit::circle_centre_sd(&ips, &c, sigma),
        proximal_sd_mm: circle_radius_sd(&ips, &c, sigma),
    })
}

/// Standard deviation (mm) of a fitted circle's radius: residuals ρᵢ − r in the circle's plane,
/// Jacobian (−uᵢ, −1) in the in-plane centre and the radius, covariance σ²·N⁻¹ (so a short arc,
/// whose centre slides along its bisector with the radius, gets a large one). Infinite when the
/// points do not determine it.
pub fn circle_radius_sd(pts: &[DVec3], c: &fit::Circle3, sigma: f64) -> f64 {
    let n = c.normal.normalize_or_zero();
    let e1 = n.any_orthonormal_vector();
    let e2 = n.cross(e1);
    let mut m = [[0.0f64; 3]; 3];
    for p in pts {
        let d = *p - c.center;
        let (x, y) = (d.dot(e1), d.dot(e2));
        let r = (x * x + y * y).sqrt();
        if !(r > 0.0) {
            continue;
        }
        let j = [x / r, y / r, 1.0];
        for (row, ji) in m.iter_mut().zip(j) {
            for (v, jk) in row.iter_mut().zip(j) {
                *v += ji * jk;
            }
        }
    }
    match fit::invert(m) {
        Some(inv) if inv[2][2] > 0.0 && inv[2][2].is_finite() => sigma * inv[2][2].sqrt(),
        _ => f64::INFINITY,
    }
}

/// The thumb bending fitted on the hand frame: its first and last frame, and the links or why
/// they were refused.
pub(crate) type BendingFit = ((u64, u64), Result<ThumbLinks, String>);

impl Calibrator {
    /// The thumb's steps on the hand `frame`: each on its own samples ([`find_thumb_frames`]),
    /// the circling's concentric spheres (the straight thumb sweeping its cone), then the
    /// bending's links, applied when they pass the checks; the thumb's report row goes first in
    /// `reports`, the bending's outcome into `steps`. `Ok(None)` for a hand without a thumb.
    pub(crate) fn fit_thumb_steps(
        &self,
        frame: &RigidTransform,
        samples: &[Vec<(u64, DVec3)>; 6],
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
            let found = self.thumb_frames(samples);
            let (mut profile, report) = fit_thumb(hand, frame, &found.circling_tip, &found.circling_nail, limits)?;
            reports.insert(0, report);
            let bending = found.bending_frames.map(|frames| {
                let in_hand: Vec<(DVec3, DVec3)> = found.bending.iter().map(|(_, t, n)| (frame.inverse_transform_point(*t), frame.inverse_transform_point(*n))).collect();
                let links = fit_thumb_links(&profile.geometry, &in_hand, limits).map(|mut links| {
                    let tip: Vec<DVec3> = found.circling_tip.iter().map(|x| x.1).collect();
                    let nail: Vec<DVec3> = found.circling_nail.iter().map(|x| x.1).collect();
                    let sigma = profile.quality.rms_mm.max(targets.noise_floor_mm);
                    let cmc_sd = sphere_centre_sd(&[&tip, &nail], frame.transform_point(profile.geometry.cmc), sigma);
                    links.metacarpal_sd_mm = links.metacarpal_sd_mm.hypot(cmc_sd);
                    links
                });
                if let Ok(links) = &links {
                    profile.geometry = links.apply(&profile.geometry);
                }
                (frames, links.map_err(|e| e.message))
            });
            if let Some(status) = steps.iter_mut().find(|s| s.step == THUMB_BENDING) {
                *status = self.thumb_bending_status(&found, targets, Some(bending));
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
    pub(crate) fn thumb_bending_status(&self, found: &ThumbFrames, targets: &StepTargets, fitted: Option<Option<BendingFit>>) -> StepOutcome {
        let mut status = self.measured_thumb_bending(found, targets);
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
                            "frames {first_frame}–{last_frame}: metacarpal {:.1} ± {:.1} mm, proximal {:.1} ± {:.1} mm (sum {:+.1} mm from the circling's), applied",
                            links.metacarpal_mm, links.metacarpal_sd_mm, links.proximal_mm, links.proximal_sd_mm, links.sum_mismatch_mm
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

    fn measured_thumb_bending(&self, found: &ThumbFrames, targets: &StepTargets) -> StepOutcome {
        let limits = &self.limits;
        let mut status = StepOutcome::missing(THUMB_BENDING, "the thumb's metacarpal and proximal lengths separately (else split equally)");
        if found.bending_frames.is_none() {
            return status;
        }
        let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
        let Ok((thumb, _)) = fit_thumb(&self.hand, &identity, &found.circling_tip, &found.circling_nail, limits) else {
            status.state = StepState::InProgress(0.0);
            status.instruction = Instruction::AfterThumbCircling;
            return status;
        };
        let pairs: Vec<(DVec3, DVec3)> = found.bending.iter().map(|(_, t, n)| (*t, *n)).collect();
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
        // Found (the IP circling a still MCP) counts as started.
        part.fraction = part.fraction.max(0.01);
        status.state = state_of(std::slice::from_ref(&part));
        status.parts = vec![part];
        status.frames = found.bending_frames;
        status
    }
}
