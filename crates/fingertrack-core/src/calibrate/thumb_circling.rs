//! The thumb circling: the straight thumb's concentric spheres about its CMC.

use super::*;

pub(crate) mod frames;
use frames::ThumbFrames;

pub(crate) fn fit_thumb(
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
    // The distal phalanx carries both markers, so their separation is the same in every frame:
    // with the device's nail offsets (along, above) it gives L = distal + tip offset,
    // separation² = (L − along)² + above². The straight thumb's tip sphere then gives
    // S = metacarpal + proximal = r_tip − L. A thumb held a little bent at its IP while circling
    // leaves r_tip nearly unchanged (second order) but moves the nail sphere by first order,
    // so the nail sphere (r_nail² = (S + along)² + above²) is used only when no separation can
    // be measured.
    let [along, above] = hand.thumb_nail_mm;
    let t = hand.tip_offset_mm;
    let reach = match marker_separation_mm(tip, nail) {
        Some(sep) if sep > above => Some(along + (sep * sep - above * above).sqrt()),
        _ => None,
    };
    let (s, distal) = match reach {
        Some(l) => (r1 - l, l - t),
        None => {
            let s_sq = r2 * r2 - above * above;
            if !(s_sq > 0.0) {
                return Err(fail(thumb, "the nail marker sphere is smaller than its offset above the axis: check thumb_nail_mm"));
            }
            let s = s_sq.sqrt() - along;
            (s, r1 - t - s)
        }
    };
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
        ip_twist: 0.0,
    };
    let quality = FitQuality { samples: tip.len() + nail.len(), arc_deg: cone, rms_mm: rms };
    let report = FingerReport { finger: Finger::Thumb, quality, length_mm: s + distal, radius_mm: r1, plane_tilt_deg: None };
    Ok((ThumbProfile { geometry, tip_radius: Finger::Thumb.default_tip_radius_mm(), quality }, report))
}

/// The thumb markers' separation (mm): the median over the (tip, nail) pairs of nearly the same
/// moment ([`frames::framed_pairs`]: the tip at the nail's frame), `None` with fewer than 10.
pub(crate) fn marker_separation_mm(tip: &[(u64, DVec3)], nail: &[(u64, DVec3)]) -> Option<f64> {
    let mut d: Vec<f64> = frames::framed_pairs(tip, nail).iter().map(|(_, t, n)| (*t - *n).length()).filter(|d| d.is_finite()).collect();
    (d.len() >= 10).then(|| median_of(&mut d))
}

impl Calibrator {
    /// The thumb's own steps found in these samples (target coordinates; [`frames::find_thumb_frames`]).
    pub(crate) fn thumb_frames(&self, samples: &[Vec<(u64, DVec3)>; 6]) -> ThumbFrames {
        frames::find_thumb_frames(&self.hand, &samples[MarkerSite::ThumbTip.index()], &samples[MarkerSite::ThumbNail.index()], self.frames_per_s(), &self.limits)
    }

    pub(crate) fn thumb_circling_status(&self, (_, problems): &Labelled, found: &ThumbFrames, targets: &StepTargets) -> StepOutcome {
        let limits = &self.limits;
        let points = |s: &[(u64, DVec3)]| -> Vec<DVec3> { s.iter().map(|x| x.1).collect() };
        let tip = points(&found.circling_tip);
        let nail = points(&found.circling_nail);
        let n = tip.len().min(nail.len());
        let mut part = part("thumb", n, limits.min_samples, targets.thumb_cone_deg, "°", Some(targets.max_centre_sd_mm));
        let mut result = None;
        let mut frames = None;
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
            if found.circling_found {
                let first = found.circling_tip.first().map_or(0, |x| x.0).min(found.circling_nail.first().map_or(u64::MAX, |x| x.0));
                let last = found.circling_tip.last().map_or(0, |x| x.0).max(found.circling_nail.last().map_or(0, |x| x.0));
                frames = Some((first, last));
            }
            if n >= limits.min_samples && cone >= limits.min_thumb_cone_deg {
                let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
                match fit_thumb(&self.hand, &identity, &found.circling_tip, &found.circling_nail, limits) {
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
        StepOutcome {
            step: THUMB_CIRCLING,
            required: true,
            state: state_of(std::slice::from_ref(&part)),
            determines: "the thumb's base joint (CMC), its bending plane and its length".to_string(),
            instruction: Instruction::Motion { target_deg: Some(targets.thumb_cone_deg) },
            result,
            parts: vec![part],
            details: Vec::new(),
            frames,
            fit: None,
        }
    }
}
