//! The contact step as a whole: presses and pinches fitted together and applied to the profile.

use super::*;

/// The whole contact step on a calibration's samples (target coordinates, indexed by
/// [`MarkerSite::index`]) from frame `start` on, with the profile of the earlier steps and the
/// target poses (target → room) by frame: the fit (what was applied is in [`ContactFit::tips`]),
/// or, when no finger's press could be fitted, why and what to repeat.
pub fn calibrate_contact(profile: &HandProfile, nominal_offset: f64, samples: &[Vec<(u64, DVec3)>; 6], poses: &[(u64, RigidTransform)], start: u64, limits: &ContactLimits) -> Result<ContactFit, String> {
    let fingers = profile.fingers();
    let last_frame = samples.iter().filter_map(|s| s.last().map(|x| x.0)).max().unwrap_or(start);
    let after: [Vec<(u64, DVec3)>; 6] = std::array::from_fn(|m| samples[m].iter().copied().filter(|x| x.0 >= start).collect());
    let mut advice = Vec::new();
    // 1. Presses, in room coordinates.
    let mut presses_room = Vec::new();
    let found = find_presses(&after, &fingers, poses, limits);
    for &f in &fingers {
        let Some(range) = found.iter().find(|p| p.0 == f).map(|p| (p.1, p.2)) else {
            advice.push(format!("no press of the {f} found: press its pad on the table and rock the finger from flat to steep (0–60°)"));
            continue;
        };
        let obs: Vec<TipObservation> = observations(profile, f, &after, range)
            .into_iter()
            .filter_map(|o| {
                let pose = pose_at(poses, o.frame)?.compose(&profile.hand_in_target);
                Some(TipObservation { frame: o.frame, marker: pose.transform_point(o.marker), outer: pose.transform_vector(o.outer) })
            })
            .collect();
        if obs.len() < limits.min_press_samples {
            advice.push(format!("the {f}'s press has only {} usable samples (need {}): press it longer", obs.len(), limits.min_press_samples));
            continue;
        }
        presses_room.push((f, obs));
    }
    let Some((normal, mut presses)) = fit_presses(&presses_room) else {
        return Err("no finger's press could be fitted: press each finger's pad on a table and rock it from flat to steep".into());
    };
    presses.retain(|p| {
        if p.pitch_range_deg < limits.min_pitch_range_deg {
            advice.push(format!("the {} was rocked through only {:.0}° (need {:.0}°): rock it from flat to steep", p.finger, p.pitch_range_deg, limits.min_pitch_range_deg));
            false
        } else if p.rms_mm > limits.max_press_rms_mm {
            advice.push(format!("the {}'s press is {:.1} mm RMS off the surface (limit {}): keep the pad on the table without sliding", p.finger, p.rms_mm, limits.max_press_rms_mm));
            false
        } else {
            true
        }
    });
    // 2. Pinches, in hand coordinates.
    let s_of = |f: Finger| presses.iter().find(|p| p.finger == f).map(|p| p.s_mm);
    let mut pinches = Vec::new();
    if let Some(s_t) = s_of(Finger::Thumb) {
        let thumb = observations(profile, Finger::Thumb, &after, (start, last_frame));
        let long: Vec<(Finger, Vec<TipObservation>, f64)> = fingers
            .iter()
            .filter(|f| **f != Finger::Thumb)
            .filter_map(|&f| s_of(f).map(|s| (f, observations(profile, f, &after, (start, last_frame)), s)))
            .collect();
        pinches = fit_pinches(&thumb, s_t, &long, limits);
        if pinches.is_empty() {
            advice.push("no thumb–finger pinch found: pinch the thumb to the index (and the other fingers) pad to pad, tips touching, and roll them a little".into());
        }
    } else if !fingers.contains(&Finger::Thumb) {
        advice.push("the hand has no thumb: without pinches the tip radii cannot be told from the surface's height".into());
    }
    // 3. Radii and offsets.
    let radii = solve_radii(&presses, &pinches);
    if radii.is_none() {
        advice.push("the radii are not determined (a thumb press and at least one thumb–finger pinch are needed): pinch thumb and index pad to pad, tips touching, and roll them a little".into());
    }
    let tips = presses
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (r, r_sd) = radii.as_ref().map_or((f64::NAN, f64::INFINITY), |v| v[k]);
            let offset = p.s_mm - r;
            let offset_sd = (p.s_sd_mm * p.s_sd_mm + r_sd * r_sd).sqrt();
            let plausible = r >= limits.radius_range_mm.0 && r <= limits.radius_range_mm.1 && (offset - nominal_offset).abs() <= limits.max_offset_change_mm;
            let precise = r_sd <= limits.max_sd_mm && offset_sd <= limits.max_sd_mm;
            let applied = radii.is_some() && plausible && precise;
            if radii.is_some() && !applied {
                advice.push(if plausible {
                    format!("the {}'s radius and offset are not well determined (± {r_sd:.2}, ± {offset_sd:.2} mm; limit {} mm): repeat its press with a wider rocking", p.finger, limits.max_sd_mm)
                } else {
                    format!("the {}'s radius {r:.1} mm and offset {offset:.1} mm are implausible: repeat its press without sliding", p.finger)
                });
            }
            TipFit { finger: p.finger, radius_mm: r, radius_sd_mm: r_sd, offset_mm: offset, offset_sd_mm: offset_sd, applied }
        })
        .collect();
    Ok(ContactFit { first_frame: start, last_frame, surface_normal: normal, presses, pinches, tips, advice })
}

impl ContactFit {
    /// The profile with every applied finger's marker offset and tip radius: `tip_offset` = the
    /// fitted o, `tip_radius` = r, and the distal length changed by (old − new) offset so that
    /// distal + offset, the DIP-to-marker distance the sprawl measured, stays.
    pub fn apply(&self, profile: &mut HandProfile) {
        for t in self.tips.iter().filter(|t| t.applied) {
            if t.finger == Finger::Thumb {
                if let Some(th) = profile.thumb.as_mut() {
                    th.geometry.lengths[2] += th.geometry.tip_offset - t.offset_mm;
                    th.geometry.tip_offset = t.offset_mm;
                    th.tip_radius = t.radius_mm;
                }
            } else if let Some(f) = profile.long_fingers.iter_mut().find(|f| f.finger == t.finger) {
                f.geometry.lengths[2] += f.geometry.tip_offset - t.offset_mm;
                f.geometry.tip_offset = t.offset_mm;
                f.tip_radius = t.radius_mm;
            }
        }
    }
}

/// The contact step's report lines: not found (`None`), rejected from frame `start` with the
/// reason, or per finger the press, the pinch and the radius and offset fitted, what to repeat.
pub(crate) fn contact_details(found: Option<(u64, &Result<ContactFit, String>)>) -> Vec<String> {
    let mut s = String::new();
    let _ = write_contact(&mut s, found);
    s.lines().map(|l| l.trim().to_string()).filter(|l| !l.is_empty()).collect()
}

fn write_contact(f: &mut impl fmt::Write, found: Option<(u64, &Result<ContactFit, String>)>) -> fmt::Result {
        match found {
            None => writeln!(
                f,
                "    contact: not in the recording → nominal marker offset, default tip radii; to measure them, end the calibration by pressing each finger's pad (thumb too) on a table, rocking it from flat to steep, then pinching the thumb to each finger pad to pad"
            ),
            Some((first_frame, Err(message))) => writeln!(f, "    contact: from frame {first_frame}, not used: {message}"),
            Some((_, Ok(c))) => {
                writeln!(f, "    contact: frames {}–{}, {} presses, {} pinches → marker offset o and tip radius r per finger:", c.first_frame, c.last_frame, c.presses.len(), c.pinches.len())?;
                for p in &c.presses {
                    let pinch = c.pinches.iter().find(|q| q.finger == p.finger).map_or(String::new(), |q| format!(", pinch {} samples r_thumb + r = {:.2} ± {:.2} mm", q.samples, q.sum_mm, q.sd_mm));
                    let tip = c.tips.iter().find(|t| t.finger == p.finger);
                    let result = tip.map_or(String::new(), |t| {
                        if t.radius_mm.is_finite() {
                            format!(" → r {:.2} ± {:.2} mm, o {:.2} ± {:.2} mm{}", t.radius_mm, t.radius_sd_mm, t.offset_mm, t.offset_sd_mm, if t.applied { ", applied" } else { ", not applied" })
                        } else {
                            " → not determined".to_string()
                        }
                    });
                    writeln!(
                        f,
                        "      {:<7} press {} samples over {:.0}°, rms {:.2} mm, r + o = {:.2} ± {:.2} mm{pinch}{result}",
                        p.finger.name(),
                        p.samples,
                        p.pitch_range_deg,
                        p.rms_mm,
                        p.s_mm,
                        p.s_sd_mm
                    )?;
                }
                for a in &c.advice {
                    writeln!(f, "      to repeat: {a}")?;
                }
                Ok(())
            }
        }
    }
