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
    /// The IP hinge's twist against the MCP hinge (degrees, [`ThumbGeometry::ip_twist`]) and its
    /// standard deviation, measured from the markers' own bending plane ([`bending_twist`]);
    /// `twist_applied` when it is determined (SD ≤ [`MAX_TWIST_SD_DEG`], within
    /// ±[`MAX_TWIST_DEG`]): the links are then those of the twisted chain and the profile takes
    /// the twist; else the planar thumb's links and no twist (the planar model).
    pub ip_twist_deg: f64,
    pub ip_twist_sd_deg: f64,
    pub twist_applied: bool,
}

impl ThumbLinks {
    /// The thumb geometry with the two measured links instead of the equal split.
    pub fn apply(&self, geometry: &ThumbGeometry) -> ThumbGeometry {
        let ip_twist = if self.twist_applied { self.ip_twist_deg.to_radians() } else { 0.0 };
        ThumbGeometry { lengths: [self.metacarpal_mm, self.proximal_mm, geometry.lengths[2]], ip_twist, ..*geometry }
    }
}

/// Largest disagreement (mm) allowed between metacarpal + proximal from the thumb-link step and
/// the sum from the straight-thumb circle: beyond it the base moved or the markers slipped.
pub const MAX_THUMB_SUM_MISMATCH_MM: f64 = 5.0;
/// Smallest MCP bending arc (degrees) the thumb-link step accepts.
pub const MIN_THUMB_LINK_ARC_DEG: f64 = 25.0;
/// Largest SD (degrees) of a measured IP twist that the profile takes (else the planar thumb).
pub const MAX_TWIST_SD_DEG: f64 = 3.0;
/// Largest IP twist (degrees) the profile takes: beyond it the bending was not the MCP's alone.
pub const MAX_TWIST_DEG: f64 = 30.0;

/// The IP hinge's twist from the thumb bending (degrees, and its SD). With the metacarpal still,
/// bending the MCP with the IP held turns the proximal and outer phalanges as one body about the
/// MCP hinge n₁: both markers move in planes ⊥ n₁. The common normal of the two markers' planes
/// (the smallest principal axis of their positions, each about its own mean) is n₁; the straight
/// thumb's plane normal n₀ (the circling's) is the IP hinge at rest, and the twist is the angle
/// from n₁ to n₀ about the metacarpal `m` (CMC → MCP), both projected ⊥ m. Its SD: the normal's
/// tilt about m from the plane fit, σ²·(S⁻¹)ᵤᵤ with σ the planes' RMS height (at least the noise
/// floor) and S the positions' in-plane scatter along u = n₁ × m and the direction across it.
/// `None` when the markers do not span a plane.
pub fn bending_twist(geometry: &ThumbGeometry, markers: &[(DVec3, DVec3)], mcp: DVec3) -> Option<(f64, f64)> {
    if markers.len() < 3 {
        return None;
    }
    let k = markers.len() as f64;
    let (mt, mn) = (markers.iter().map(|x| x.0).sum::<DVec3>() / k, markers.iter().map(|x| x.1).sum::<DVec3>() / k);
    let centred: Vec<DVec3> = markers.iter().flat_map(|(t, n)| [*t - mt, *n - mn]).collect();
    let mut scatter = DMat3::ZERO;
    for d in &centred {
        scatter += DMat3::from_cols(*d * d.x, *d * d.y, *d * d.z);
    }
    let (values, vectors) = fit::symmetric_eigen3(scatter);
    if !(values[1] > 25.0 * values[0].max(1e-12)) {
        return None;
    }
    let m = (mcp - geometry.cmc).normalize_or_zero();
    let mut n1 = vectors.x_axis.normalize_or_zero();
    if n1.dot(geometry.plane_normal) < 0.0 {
        n1 = -n1;
    }
    let (n0p, n1p) = ((geometry.plane_normal - m * m.dot(geometry.plane_normal)).normalize_or_zero(), (n1 - m * m.dot(n1)).normalize_or_zero());
    let twist = n1p.cross(n0p).dot(m).atan2(n1p.dot(n0p));
    let sigma = (values[0] / centred.len() as f64).sqrt().max(StepTargets::default().noise_floor_mm);
    // The normal's tilt about the metacarpal: σ²·(S⁻¹)ᵤᵤ with S the 2×2 scatter of the positions
    // in the plane along u = n₁ × m and along m' = u × n₁ (an arc's two coordinates are correlated).
    let u = n1.cross(m).normalize_or_zero();
    let mp = u.cross(n1);
    let (mut suu, mut smm, mut sum) = (0.0, 0.0, 0.0);
    for d in &centred {
        let (x, y) = (d.dot(u), d.dot(mp));
        suu += x * x;
        smm += y * y;
        sum += x * y;
    }
    let det = suu * smm - sum * sum;
    let var = if det > 0.0 { sigma * sigma * smm / det } else { f64::INFINITY };
    (twist.is_finite() && var.is_finite()).then(|| (twist.to_degrees(), var.sqrt().to_degrees()))
}

/// The IP from the two markers of a frame for a thumb whose MCP hinge plane is known (through
/// `centre`, unit normal `n1`): the markers fix the IP on a circle about T1 − T2 (at the distal +
/// tip offset from T1, at the nail angle from T1 − T2), and the IP lies in that plane (the
/// proximal phalanx turns in it). Of the two crossings the one nearer `near`; the circle's point
/// nearest the plane when it does not reach it.
fn ip_in_hinge_plane(geometry: &ThumbGeometry, tip: DVec3, nail: DVec3, centre: DVec3, n1: DVec3, near: DVec3) -> Option<DVec3> {
    let w = (tip - nail).try_normalize()?;
    let l = geometry.lengths[2] + geometry.tip_offset;
    let alpha = geometry.nail_angle();
    let axis_point = tip - w * (l * alpha.cos());
    let radius = l * alpha.sin();
    let e1 = (n1 - w * w.dot(n1)).try_normalize()?;
    let e2 = w.cross(e1);
    // n1 · (axis_point + radius (e1 cos ψ + e2 sin ψ) − centre) = 0, with n1 · e2 = 0.
    let (a, b) = (n1.dot(axis_point - centre), radius * n1.dot(e1));
    if !(b.abs() > 1e-9) {
        return None;
    }
    let c = (-a / b).clamp(-1.0, 1.0);
    let s = (1.0 - c * c).sqrt();
    let at = |sn: f64| axis_point + (e1 * c + e2 * sn) * radius;
    let (p, q) = (at(s), at(-s));
    Some(if (p - near).length() <= (q - near).length() { p } else { q })
}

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
    let planar = ThumbLinks {
        metacarpal_mm: metacarpal,
        proximal_mm: proximal,
        mcp: c.center,
        quality: FitQuality { samples: ips.len(), arc_deg: c.arc_deg, rms_mm: c.rms },
        sum_mismatch_mm,
        metacarpal_sd_mm: fit::circle_centre_sd(&ips, &c, sigma),
        proximal_sd_mm: circle_radius_sd(&ips, &c, sigma),
        ip_twist_deg: 0.0,
        ip_twist_sd_deg: f64::INFINITY,
        twist_applied: false,
    };
    Ok(twisted_links(geometry, markers, planar).unwrap_or(planar))
}

/// The links of a twisted thumb: the twist from the markers' bending plane ([`bending_twist`]),
/// then, in two rounds, every frame's IP in the MCP hinge's plane through the last MCP
/// ([`ip_in_hinge_plane`], the planar IPs the first guess), the circle through them, its centre
/// the MCP and its radius the proximal link, and the twist again about the new metacarpal. `None`
/// (the planar links stay) when the twist is undetermined or beyond the limits, or when the
/// twisted chain's links fail the planar step's checks; else the planar result with the twist
/// recorded (its SD too) and `twist_applied` false when only the twist is out of bounds.
fn twisted_links(geometry: &ThumbGeometry, markers: &[(DVec3, DVec3)], planar: ThumbLinks) -> Option<ThumbLinks> {
    let (mut twist, mut sd) = bending_twist(geometry, markers, planar.mcp)?;
    let record = ThumbLinks { ip_twist_deg: twist, ip_twist_sd_deg: sd, ..planar };
    if !(sd <= MAX_TWIST_SD_DEG && twist.abs() <= MAX_TWIST_DEG) {
        return Some(record);
    }
    let mut ips: Vec<DVec3> = markers.iter().filter_map(|(t, n)| crate::thumb::ip_from_markers(geometry, *t, *n)).collect();
    if ips.len() != markers.len() {
        return Some(record);
    }
    let mut mcp = planar.mcp;
    let mut circle = None;
    for _ in 0..2 {
        let m = (mcp - geometry.cmc).normalize_or_zero();
        // The MCP hinge: the straight plane's normal turned back about the metacarpal by the twist.
        let n1 = crate::rigid::rotate_about((geometry.plane_normal - m * m.dot(geometry.plane_normal)).normalize_or_zero(), m, -twist.to_radians());
        let next: Option<Vec<DVec3>> = markers.iter().zip(&ips).map(|((t, n), near)| ip_in_hinge_plane(geometry, *t, *n, mcp, n1, *near)).collect();
        ips = next?;
        let c = fit::fit_circle_3d(&ips).ok()?;
        mcp = c.center;
        (twist, sd) = bending_twist(geometry, markers, mcp)?;
        circle = Some(c);
    }
    let c = circle?;
    let metacarpal = (c.center - geometry.cmc).length();
    let sum_mismatch_mm = metacarpal + c.radius - (geometry.lengths[0] + geometry.lengths[1]);
    let plausible = metacarpal > 15.0 && metacarpal < 90.0 && c.radius > 15.0 && c.radius < 70.0 && sum_mismatch_mm.abs() <= MAX_THUMB_SUM_MISMATCH_MM;
    if !(plausible && sd <= MAX_TWIST_SD_DEG && twist.abs() <= MAX_TWIST_DEG) {
        return Some(ThumbLinks { ip_twist_deg: twist, ip_twist_sd_deg: sd, ..planar });
    }
    let sigma = c.rms.max(StepTargets::default().noise_floor_mm);
    Some(ThumbLinks {
        metacarpal_mm: metacarpal,
        proximal_mm: c.radius,
        mcp: c.center,
        quality: FitQuality { samples: ips.len(), arc_deg: c.arc_deg, rms_mm: c.rms },
        sum_mismatch_mm,
        metacarpal_sd_mm: fit::circle_centre_sd(&ips, &c, sigma),
        proximal_sd_mm: circle_radius_sd(&ips, &c, sigma),
        ip_twist_deg: twist,
        ip_twist_sd_deg: sd,
        twist_applied: true,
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
                            "frames {first_frame}–{last_frame}: metacarpal {:.1} ± {:.1} mm, proximal {:.1} ± {:.1} mm (sum {:+.1} mm from the circling's), IP twist {}, applied",
                            links.metacarpal_mm,
                            links.metacarpal_sd_mm,
                            links.proximal_mm,
                            links.proximal_sd_mm,
                            links.sum_mismatch_mm,
                            twist_text(&links)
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

/// The IP twist as the report states it: applied with its SD, or not determined (the planar thumb).
pub(crate) fn twist_text(links: &ThumbLinks) -> String {
    if links.twist_applied {
        format!("{:+.1} ± {:.1}°", links.ip_twist_deg, links.ip_twist_sd_deg)
    } else if links.ip_twist_sd_deg.is_finite() {
        format!("{:+.1} ± {:.1}° not used (planar thumb: SD above {MAX_TWIST_SD_DEG}° or beyond ±{MAX_TWIST_DEG}°)", links.ip_twist_deg, links.ip_twist_sd_deg)
    } else {
        "not determined (planar thumb)".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thumb::{ThumbAngles, forward};

    /// The thumb bending of a thumb with unequal links and the given IP twist (core's chain), as the
    /// calibration sees it: the circling's geometry (true CMC, plane and distal, the links split
    /// equally) and 80 (tip, nail) pairs of five MCP bends 0–50° with the IP held at 5°, each
    /// marker with 0.25 mm uniform noise per axis.
    fn bending(twist_deg: f64) -> (ThumbGeometry, ThumbGeometry, Vec<(DVec3, DVec3)>) {
        bending_seeded(twist_deg, 7)
    }

    fn bending_seeded(twist_deg: f64, seed: u64) -> (ThumbGeometry, ThumbGeometry, Vec<(DVec3, DVec3)>) {
        let truth = ThumbGeometry {
            cmc: DVec3::new(-45.0, 27.0, -20.0),
            lengths: [46.0, 32.0, 22.0],
            tip_offset: 6.0,
            nail: [10.0, 7.0],
            plane_normal: DVec3::new(0.0, 0.6, 0.8).normalize(),
            ip_twist: twist_deg.to_radians(),
        };
        let circling = ThumbGeometry { lengths: [39.0, 39.0, 22.0], ip_twist: 0.0, ..truth };
        let axis = DVec3::new(0.8, 0.5, -0.3);
        let mut state = seed;
        let mut noise = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.5
        };
        let markers = (0..80)
            .map(|k| {
                let t = k as f64 / 10.0;
                let mcp = (50.0 * (0.5 - 0.5 * (std::f64::consts::TAU * t / 1.6).cos())).to_radians();
                let p = forward(&truth, &ThumbAngles { plane_normal: truth.plane_normal, metacarpal_direction: axis, mcp, ip: 5f64.to_radians() });
                (p.tip_marker + DVec3::new(noise(), noise(), noise()), p.nail_marker + DVec3::new(noise(), noise(), noise()))
            })
            .collect();
        (truth, circling, markers)
    }

    /// A twisted thumb's bending gives its twist and its links, each within three of its SDs of
    /// the truth; a planar thumb's gives a twist within three SDs of 0. The twisted chain's links
    /// are applied with the twist; the planar fit alone (no twist) is further off on the twisted
    /// thumb than the twisted fit.
    #[test]
    fn the_bending_measures_the_ip_twist_and_the_twisted_links() {
        for twist in [12.0, -10.0, 0.0] {
            let (truth, circling, markers) = bending(twist);
            let links = fit_thumb_links(&circling, &markers, &CalibrationLimits::default()).unwrap();
            assert!(links.twist_applied, "{twist}: {links:?}");
            let sd = links.ip_twist_sd_deg;
            assert!(sd > 0.0 && sd < 1.0 && (links.ip_twist_deg - twist).abs() < 3.0 * sd, "{twist}: {links:?}");
            assert!((links.metacarpal_mm - truth.lengths[0]).abs() < 3.0 * links.metacarpal_sd_mm, "{twist}: {links:?}");
            assert!((links.proximal_mm - truth.lengths[1]).abs() < 3.0 * links.proximal_sd_mm, "{twist}: {links:?}");
            let applied = links.apply(&circling);
            assert!((applied.ip_twist.to_degrees() - links.ip_twist_deg).abs() < 1e-9);
            if twist != 0.0 {
                let ips: Vec<DVec3> = markers.iter().filter_map(|(t, n)| crate::thumb::ip_from_markers(&circling, *t, *n)).collect();
                let planar = fit::fit_circle_3d(&ips).unwrap();
                let planar_error = ((planar.center - truth.cmc).length() - truth.lengths[0]).abs() + (planar.radius - truth.lengths[1]).abs();
                let twisted_error = (links.metacarpal_mm - truth.lengths[0]).abs() + (links.proximal_mm - truth.lengths[1]).abs();
                assert!(twisted_error < planar_error, "{twist}: twisted {twisted_error:.2} vs planar {planar_error:.2} mm");
            }
        }
    }
}

