//! The statuses of the steps fitted on the hand frame (tip hold, curl, press, pinch), from their fits.

use super::*;

/// The tip hold's report lines: where the step starts, per finger the DIP-hold circle.
pub(crate) fn hold_details(proportions: Option<&(u64, Vec<props::FingerProportions>)>) -> Vec<String> {
    let Some((first_frame, fingers)) = proportions else {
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
pub(crate) fn curl_details(proportions: Option<&(u64, Vec<props::FingerProportions>)>) -> Vec<String> {
    let Some((_, fingers)) = proportions else { return Vec::new() };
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
                    Some(Coupling::Quadratic { c0, c1, c2 }) if c.law == props::CurlLaw::Onset => format!(
                        "{name:<8} coupling: q(d) = {c0:.3} + {c1:.3}·d + {c2:.3}·d² (within {:.1}° of the fitted law's DIP over PIP 0–100°), applied",
                        c.coupling_dip_error_deg
                    ),
                    Some(other) => format!("{name:<8} coupling: {other}, applied"),
                    None if c.law == props::CurlLaw::PaperModel => format!("{name:<8} coupling: the paper's, kept (the curl fits the paper model)"),
                    None => format!("{name:<8} coupling: ratio undetermined (SD above {}) → the paper's; curl further and more slowly", props::MAX_RATIO_SD),
                });
            }
            Err(m) => out.push(format!("{name:<8} {m}")),
        }
        let [l1, l2, l3] = p.lengths;
        let what = match (&p.hold, &p.curl) {
            (Ok(_), Ok(c)) if c.law == props::CurlLaw::PaperModel => "φ split kept: the curl fits the paper model",
            (Ok(_), Ok(_)) => "measured",
            (Ok(_), Err(_)) => "distal measured, proximal/middle split by φ",
            _ => "φ split kept",
        };
        out.push(format!("{name:<8} lengths {l1:.1}/{l2:.1}/{l3:.1} mm ({what})"));
    }
    out
}

impl Calibrator {
    /// The tip hold and curl fitted per long finger on its samples from `curl_cut` on (in the hand
    /// `frame`), each finger's geometry and coupling set to what its fit determined; `None` when
    /// the step is not in the samples.
    pub(crate) fn fit_proportions(
        &self,
        long_fingers: &mut [LongFingerProfile],
        circles: &[SprawlArc],
        samples: &[Vec<(u64, DVec3)>; 6],
        frame: &RigidTransform,
        curl_cut: Option<u64>,
    ) -> Option<(u64, Vec<props::FingerProportions>)> {
        let limits = &self.limits;
        match curl_cut {
            None => None,
            Some(cut) => {
                let mut fingers = Vec::new();
                for (lf, (_, c, _, _)) in long_fingers.iter_mut().zip(circles) {
                    let after: Vec<(u64, DVec3)> =
                        samples[lf.finger.tip_marker().index()].iter().filter(|s| s.0 >= cut).map(|s| (s.0, frame.inverse_transform_point(s.1))).collect();
                    let p = self.proportion_cache.fit_finger(lf.finger, &mut lf.geometry, after, (4.0 * c.rms).max(1.0), limits);
                    lf.coupling = p.coupling;
                    fingers.push(p);
                }
                Some((cut, fingers))
            }
        }
    }

    /// The optional steps after the thumb bending, missing, for when the required steps are not
    /// done yet (their fits need the hand frame).
    pub(crate) fn optional_placeholders(&self) -> Vec<StepOutcome> {
        let mut out = Vec::new();
        let long = self.hand.fingers.iter().filter(|f| **f != Finger::Thumb).count();
        let blank = StepOutcome::missing;
        if long > 0 {
            out.push(blank(FINGER_TIP_HOLD, HOLD_DETERMINES));
            out.push(blank(FINGER_CURL, CURL_DETERMINES));
        }
        out.push(blank(TIP_PRESS, PRESS_DETERMINES));
        if self.hand.has_finger(Finger::Thumb) && long > 0 {
            out.push(blank(PINCH, PINCH_DETERMINES));
        }
        out
    }

    /// The optional steps' outcomes from what the fit did with them: the tip hold and the curl
    /// per long finger ([`props::fit_finger`]; `proportions` from their first frame on, `None`
    /// when not found), the press per finger and the pinch ([`contact::calibrate_contact`] from
    /// the contact step's first frame on); figures of parts not fitted yet come from the samples
    /// so far.
    pub(crate) fn optional_steps(
        &self,
        trial: &Trial,
        profile: &HandProfile,
        proportions: Option<(u64, Vec<props::FingerProportions>)>,
        contact: Option<(u64, Result<ContactFit, String>)>,
        targets: &StepTargets,
    ) -> Vec<StepOutcome> {
        let mut out = self.optional_placeholders();
        let limits = &self.limits;
        // 1. Tip hold and curl, per long finger.
        let found = proportions.as_ref().map(|p| &p.1);
        let (mut hold_parts, mut curl_parts) = (Vec::new(), Vec::new());
        let (mut hold_result, mut curl_result) = (Vec::new(), Vec::new());
        for (k, lf) in profile.long_fingers.iter().enumerate() {
            let f = lf.finger;
            let mut hold = part(f.name(), 0, props::min_hold_samples(limits), targets.tip_hold_arc_deg, "°", Some(props::MAX_OUTER_SD_MM));
            let mut curl = part(f.name(), 0, limits.min_samples, props::MIN_CURL_PIP_DEG, "°", Some(props::MAX_PHALANX_SD_MM));
            let fp = found.and_then(|v| v.iter().find(|p| p.finger == f));
            if let (Some(cut), Some(fp)) = (trial.curl_cut, fp) {
                let after: Vec<(u64, DVec3)> =
                    trial.samples[f.tip_marker().index()].iter().filter(|s| s.0 >= cut).map(|s| (s.0, trial.frame.inverse_transform_point(s.1))).collect();
                let delta = trial.deltas.get(k).copied().unwrap_or(1.0);
                let split = props::split_steps(&after, lf.geometry.mcp, lf.geometry.straight_distance(), delta);
                hold.samples = split.hold.len();
                match &fp.hold {
                    Ok(h) => {
                        hold.covered = h.arc_deg;
                        hold.rms_mm = Some(h.rms_mm);
                        hold.centre_sd_mm = Some(h.outer_sd_mm);
                        hold.fraction = ratio(h.arc_deg, targets.tip_hold_arc_deg).min(ratio(props::MAX_OUTER_SD_MM, h.outer_sd_mm));
                        hold_result.push(format!("{f} {:.1}", h.outer_mm));
                    }
                    Err(why) => {
                        let pts: Vec<DVec3> = split.hold.iter().map(|s| s.1).collect();
                        if pts.len() >= 3
                            && let Ok(c) = fit::fit_circle_3d(&pts)
                        {
                            hold.covered = c.arc_deg;
                            hold.rms_mm = Some(c.rms);
                            if pts.len() >= props::min_hold_samples(limits) && c.arc_deg >= props::MIN_DIP_HOLD_ARC_DEG && c.rms > limits.max_rms_mm {
                                hold.problem = Some(format!("the {f}'s {why}"));
                            }
                        }
                        // Below 1 until the fit accepts it, whatever the figures say.
                        hold.fraction = ratio(hold.samples as f64, props::min_hold_samples(limits) as f64).min(ratio(hold.covered, targets.tip_hold_arc_deg)).min(0.95);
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
                        let paper_model = c.law == props::CurlLaw::PaperModel;
                        let coupled = c.coupling.is_some() || paper_model;
                        curl.label = format!("{f} (coupling {})", if coupled { "✓" } else { "undetermined" });
                        // The coupling too: the step is done when the finger's own law is determined.
                        curl.fraction = ratio(c.max_pip_deg, props::MIN_CURL_PIP_DEG)
                            .min(ratio(props::MAX_PHALANX_SD_MM, c.length_sd[0]))
                            .min(if c.law == props::CurlLaw::Onset { ratio(props::MAX_RATIO_SD, c.ratio_sd) } else { 1.0 });
                        if !coupled {
                            curl.fraction = curl.fraction.min(0.95);
                        }
                        let [l1, l2, l3] = c.lengths;
                        curl_result.push(format!("{f} {l1:.1}/{l2:.1}/{l3:.1}{}", if paper_model { " (paper model)" } else if coupled { "" } else { " (paper's coupling)" }));
                    }
                    (Ok(h), Err(_)) => {
                        curl.covered = props::curl_pip_estimate_deg(&lf.geometry, h.outer_mm, &split.curl);
                        curl.fraction = ratio(curl.samples as f64, limits.min_samples as f64).min(ratio(curl.covered, props::MIN_CURL_PIP_DEG)).min(0.95);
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
                    status.details = hold_details(proportions.as_ref());
                    status.state = found_state(&hold_parts, proportions_found);
                    status.result = (!hold_result.is_empty()).then(|| format!("outer phalanx + marker offset {} mm", hold_result.join(", ")));
                    status.parts = std::mem::take(&mut hold_parts);
                }
                FINGER_CURL => {
                    status.details = curl_details(proportions.as_ref());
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
        match &contact {
            None => {
                // Not found yet: the presses found so far (two are needed for the step).
                let all = trial.all_samples.unwrap_or(trial.samples);
                for (finger, a, b) in contact::find_presses(all, &fingers, &self.poses, cl) {
                    if let Some(k) = fingers.iter().position(|f| *f == finger) {
                        let p = &mut press_parts[k];
                        p.samples = all[finger.tip_marker().index()].iter().filter(|x| x.0 >= a && x.0 <= b).count();
                        p.label = format!("{finger} (found)");
                        p.fraction = 0.25;
                    }
                }
            }
            Some((_, Err(message))) => press_state = Some(StepState::Rejected(message.clone())),
            Some((_, Ok(c))) => {
                for (k, f) in fingers.iter().enumerate() {
                    if let Some(p) = c.presses.iter().find(|p| p.finger == *f) {
                        let q = &mut press_parts[k];
                        q.samples = p.samples;
                        q.covered = p.pitch_range_deg;
                        q.rms_mm = Some(p.rms_mm);
                        q.centre_sd_mm = Some(p.s_sd_mm);
                        // The guide asks for the press's target tilt, but a finger whose marker would touch the
                        // table first stops short of it: a press counts from the least tilt the fit
                        // uses, and is well determined by its samples and its slope's SD.
                        q.fraction = ratio(p.samples as f64, cl.min_press_samples as f64).min(ratio(p.pitch_range_deg, cl.min_pitch_range_deg)).min(ratio(cl.max_sd_mm, p.s_sd_mm));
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
        let any_pinch = matches!(&contact, Some((_, Ok(c))) if !c.pinches.is_empty());
        for status in out.iter_mut() {
            match status.step {
                TIP_PRESS => {
                    // The contact step's own lines: its frames, per finger the press, the pinch
                    // and the radius and offset fitted, what to repeat.
                    status.details = contact_details(contact.as_ref().map(|(start, fit)| (*start, fit)));
                    status.state = press_state.clone().unwrap_or_else(|| found_state(&press_parts, contact.is_some()));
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
                status.instruction = Instruction::Repeat(advice.clone());
            }
            // Nothing of a missing step to show but what it determines and what to do.
            if status.state == StepState::Missing {
                status.parts.clear();
            }
        }
        // 3. What each fitted, on the outcomes of the steps fitted together.
        let proportion_frames = proportions.as_ref().map(|(first, fingers)| {
            let last = fingers
                .iter()
                .flat_map(|p| [p.hold.as_ref().ok().map(|h| h.last_frame), p.curl.as_ref().ok().map(|c| c.last_frame)])
                .flatten()
                .max()
                .unwrap_or(*first);
            (*first, last.max(*first))
        });
        let contact_frames = contact.as_ref().map(|(start, fit)| match fit {
            Ok(c) => (c.first_frame, c.last_frame),
            Err(_) => {
                let all = trial.all_samples.unwrap_or(trial.samples);
                (*start, all.iter().filter_map(|s| s.last().map(|x| x.0)).max().unwrap_or(*start).max(*start))
            }
        });
        let contact_fit = match contact {
            Some((_, Ok(c))) => Some(c),
            _ => None,
        };
        for status in out.iter_mut() {
            match status.step {
                FINGER_TIP_HOLD | FINGER_CURL => {
                    status.frames = proportion_frames;
                    status.fit = proportions.as_ref().map(|(_, fingers)| StepFit::Proportions(fingers.clone()));
                }
                TIP_PRESS | PINCH => {
                    status.frames = contact_frames;
                    status.fit = contact_fit.clone().map(StepFit::Contact);
                }
                _ => {}
            }
        }
        out
    }
}
