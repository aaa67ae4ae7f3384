//! The contact step as a whole: presses and pinches fitted together and applied to the profile.

use super::*;

/// Time blocks of the jackknife that gives the contact step's standard deviations.
const JACKKNIFE_BLOCKS: usize = 10;

/// Presses, pinches and radii on one set of observations (see [`calibrate_contact`]).
struct Solved {
    normal: DVec3,
    presses: Vec<PressFit>,
    pinches: Vec<PinchFit>,
    refused: Vec<Advice>,
    radii: Option<Vec<(f64, f64)>>,
}

fn drop_block<T: Clone>(v: &[T], skip: Option<(usize, usize)>) -> Vec<T> {
    match skip {
        Some((k, blocks)) if blocks > 0 => {
            let (a, b) = (k * v.len() / blocks, (k + 1) * v.len() / blocks);
            v.iter().enumerate().filter(|(i, _)| *i < a || *i >= b).map(|(_, x)| x.clone()).collect()
        }
        _ => v.to_vec(),
    }
}

/// The presses (room observations per finger), the pinches (the thumb's observations and the
/// long fingers' markers, hand coordinates) and the radii; `skip` leaves out the k-th time block
/// of every finger's press and pinch samples (the surface's normal found again without them), and
/// `used` keeps the presses of these fingers (a replicate keeps those the whole step used)
/// instead of those whose tilt range and RMS pass `limits`; `normal`, when given, is the
/// surface's normal instead of the one [`surface_normal`] finds.
#[allow(clippy::too_many_arguments)]
fn solve(presses_room: &[(Finger, Vec<TipObservation>)], poses: &[(u64, RigidTransform)], dorsal: DVec3, thumb: &[TipObservation], long: &[PinchFinger], limits: &ContactLimits, skip: Option<(usize, usize)>, used: Option<&[Finger]>, normal: Option<DVec3>) -> Option<Solved> {
    let kept: Vec<(Finger, Vec<TipObservation>)> = presses_room.iter().map(|(f, o)| (*f, drop_block(o, skip))).collect();
    let (normal, mut presses) = fit_presses_on(&kept, normal.or_else(|| surface_normal(poses, &kept, dorsal)))?;
    match used {
        Some(fingers) => presses.retain(|p| fingers.contains(&p.finger)),
        None => presses.retain(|p| p.pitch_range_deg >= limits.min_pitch_range_deg && p.rms_mm <= limits.max_press_rms_mm),
    }
    let s_of = |f: Finger| presses.iter().find(|p| p.finger == f).map(|p| p.s_mm);
    let (mut pinches, mut refused) = (Vec::new(), Vec::new());
    if let Some(s_t) = s_of(Finger::Thumb) {
        let long: Vec<PinchFinger> = long.iter().filter_map(|f| Some(PinchFinger { s_mm: s_of(f.finger)?, ..f.clone() })).collect();
        (pinches, refused) = fit_pinches(thumb, s_t, &long, limits, skip);
    }
    let radii = solve_radii(&presses, &pinches);
    Some(Solved { normal, presses, pinches, refused, radii })
}

/// The whole contact step on a calibration's samples (target coordinates, indexed by
/// [`MarkerSite::index`]) from frame `start` on, with the profile of the earlier steps and the
/// target poses (target → room) by frame: the fit (what was applied is in [`ContactFit::tips`]),
/// or, when no finger's press could be fitted, why and what to repeat.
///
/// Each finger's press samples are those [`press_frames`] finds (its end on one spot while the
/// hand tilts it), a long finger's only while it is straight (its marker within
/// `max_press_bend_mm` of its straight distance). Standard deviations: each press's line fit
/// and each pinch's plateau give their own; the radii's come from the weighted least squares
/// of both. Since samples near in time are not independent (tremor, slow drift) and the surface
/// normal is shared, every SD reported is the larger of that and a block jackknife: the whole
/// step refitted ten times, each time without one tenth (in time) of every finger's press and
/// pinch samples.
pub fn calibrate_contact(profile: &HandProfile, nominal_offset: f64, samples: &[Vec<(u64, DVec3)>; 6], poses: &[(u64, RigidTransform)], start: u64, limits: &ContactLimits) -> Result<ContactFit, String> {
    let fingers = profile.fingers();
    let last_frame = samples.iter().filter_map(|s| s.last().map(|x| x.0)).max().unwrap_or(start);
    let after: [Vec<(u64, DVec3)>; 6] = std::array::from_fn(|m| samples[m].iter().copied().filter(|x| x.0 >= start).collect());
    let mut advice = Vec::new();
    // 1. Presses, in room coordinates.
    let mut presses_room = Vec::new();
    let found = press_frames(&after, &fingers, poses, limits);
    for &f in &fingers {
        let Some(frames) = found.iter().find(|p| p.0 == f).map(|p| &p.1) else {
            advice.push(Advice::NoPress { finger: f });
            continue;
        };
        let range = (frames[0], frames[frames.len() - 1]);
        let straight = profile.long_finger(f).map(|lf| (lf.geometry.mcp, lf.geometry.straight_distance() - limits.max_press_bend_mm));
        let (mut bent, mut total) = (0, 0);
        let obs: Vec<TipObservation> = observations(profile, f, &after, range)
            .into_iter()
            .filter(|o| {
                // The thumb's observations are at its nail marker's frames: near a press sample
                // of its tip marker (between two, with a time-slot schedule).
                let i = frames.partition_point(|x| *x < o.frame);
                let near = |k: Option<&u64>| k.is_some_and(|x| x.abs_diff(o.frame) <= 6);
                near(frames.get(i)) || near(i.checked_sub(1).and_then(|k| frames.get(k)))
            })
            .filter(|o| {
                total += 1;
                let ok = straight.is_none_or(|(mcp, least)| (o.marker - mcp).length() >= least);
                bent += usize::from(!ok);
                ok
            })
            .filter_map(|o| {
                let pose = pose_at(poses, o.frame)?.compose(&profile.hand_in_target);
                Some(TipObservation { frame: o.frame, marker: pose.transform_point(o.marker), outer: pose.transform_vector(o.outer) })
            })
            .collect();
        if obs.len() < limits.min_press_samples {
            advice.push(if 2 * bent > total { Advice::PressBent { finger: f, bent, total } } else { Advice::PressFewSamples { finger: f, samples: obs.len(), needed: limits.min_press_samples } });
            continue;
        }
        presses_room.push((f, obs));
    }
    // The surface's normal from the hand's turns about the pads and the presses' flat starts,
    // else from the rocking planes.
    let dorsal = profile.hand_in_target.rotation * DVec3::Z;
    let turns = surface_normal(poses, &presses_room, dorsal);
    let Some((_, all_presses)) = fit_presses_on(&presses_room, turns) else {
        return Err(if presses_room.len() < 2 {
            "fewer than two fingers' presses usable: press the four straight long fingers together, then the thumb, each tilted up to 20° and back".into()
        } else {
            "the presses do not determine the table's plane: press the long fingers and the thumb (they point in different directions on the table)".into()
        });
    };
    for p in &all_presses {
        if p.pitch_range_deg < limits.min_pitch_range_deg {
            advice.push(Advice::PressTiltSmall { finger: p.finger, tilt_deg: p.pitch_range_deg, needed_deg: limits.min_pitch_range_deg });
        } else if p.rms_mm > limits.max_press_rms_mm {
            advice.push(Advice::PressOffTable { finger: p.finger, rms_mm: p.rms_mm, limit_mm: limits.max_press_rms_mm });
        }
    }
    // 2. Pinch inputs, in hand coordinates.
    let thumb = if fingers.contains(&Finger::Thumb) { observations(profile, Finger::Thumb, &after, (start, last_frame)) } else { Vec::new() };
    let long: Vec<PinchFinger> = profile
        .long_fingers
        .iter()
        .map(|lf| PinchFinger {
            finger: lf.finger,
            markers: after[lf.finger.tip_marker().index()].iter().map(|(n, p)| (*n, profile.hand_in_target.inverse_transform_point(*p))).collect(),
            s_mm: f64::NAN,
            geometry: lf.geometry,
            coupling: lf.coupling_or(profile.coupling),
            straight_sd_mm: lf.quality.rms_mm / (lf.quality.samples.max(1) as f64).sqrt(),
        })
        .collect();
    let Some(main) = solve(&presses_room, poses, dorsal, &thumb, &long, limits, None, None, None) else {
        return Err("the presses could not be fitted: press the four straight long fingers together, then the thumb, each tilted up to 20° and back".into());
    };
    if !fingers.contains(&Finger::Thumb) {
        advice.push(Advice::NoThumb);
    } else if !main.presses.iter().any(|p| p.finger == Finger::Thumb) {
        advice.push(Advice::NoThumbPress);
    } else if main.pinches.is_empty() && main.refused.is_empty() {
        advice.push(Advice::NoPinch);
    }
    advice.extend(main.refused.iter().cloned());
    // 3. The jackknife.
    // Each replicate has a tenth fewer samples: its sample minima are a tenth lower.
    let mut fewer = *limits;
    fewer.min_press_samples = (limits.min_press_samples * 9 / 10).max(3);
    fewer.min_pinch_samples = (limits.min_pinch_samples * 9 / 10).max(3);
    // Whether a press is used is the whole step's decision: a replicate keeps the presses the
    // step used, however far its tenth less tilts.
    let used: Vec<Finger> = main.presses.iter().map(|p| p.finger).collect();
    let replicates: Vec<Solved> = (0..JACKKNIFE_BLOCKS).filter_map(|k| solve(&presses_room, poses, dorsal, &thumb, &long, &fewer, Some((k, JACKKNIFE_BLOCKS)), Some(&used), None)).collect();
    let jackknife_sd = |value: &dyn Fn(&Solved) -> Option<f64>| -> f64 {
        let v: Vec<f64> = replicates.iter().filter_map(value).filter(|x| x.is_finite()).collect();
        if v.len() < JACKKNIFE_BLOCKS {
            // A replicate without the value: the value rests on too few blocks to say.
            return f64::INFINITY;
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let k = v.len() as f64;
        ((k - 1.0) / k * v.iter().map(|x| (x - mean).powi(2)).sum::<f64>()).sqrt()
    };
    // The normal's own uncertainty: from the directions it was taken perpendicular to (each
    // press's turn axis and its flat start), weighted by how far each kind lies off
    // perpendicular, what they tell about a tilt along the long fingers' heading and across it
    // (`normal_uncertainty`). The
    // whole step is refitted with the normal tilted by ± its SD each way; half of each
    // difference, in quadrature, is the normal's share of a value's SD.
    let directions = surface_normal_fit(poses, &presses_room, dorsal).map_or(Vec::new(), |x| x.1);
    let heading = presses_room.iter().filter(|(f, _)| *f != Finger::Thumb).flat_map(|(_, o)| o.iter().map(|x| x.outer)).sum::<DVec3>();
    let heading = (heading - main.normal * main.normal.dot(heading)).try_normalize().unwrap_or_else(|| main.normal.any_orthonormal_vector());
    let across = main.normal.cross(heading);
    let tilted: Vec<[Option<Solved>; 2]> = [(heading, across), (across, heading)]
        .into_iter()
        .filter_map(|(toward, axis)| {
            let sd = if directions.is_empty() { 0.0 } else { normal_uncertainty(toward, &directions) };
            // A tilt toward `toward` is a turn about the other direction in the surface.
            (sd > 0.0).then(|| [sd, -sd].map(|a| if a.is_finite() { solve(&presses_room, poses, dorsal, &thumb, &long, &fewer, None, Some(&used), Some(glam::DQuat::from_axis_angle(axis, -a) * main.normal)) } else { None }))
        })
        .collect();
    let normal_sd = |value: &dyn Fn(&Solved) -> Option<f64>| -> f64 {
        tilted
            .iter()
            .map(|[a, b]| match (a.as_ref().and_then(value), b.as_ref().and_then(value)) {
                (Some(x), Some(y)) if x.is_finite() && y.is_finite() => (0.5 * (x - y)).powi(2),
                _ => f64::INFINITY,
            })
            .sum::<f64>()
            .sqrt()
    };
    let sd_of = |own: f64, value: &dyn Fn(&Solved) -> Option<f64>| own.max(jackknife_sd(value)).hypot(normal_sd(value));
    let mut presses = main.presses.clone();
    for p in presses.iter_mut() {
        let f = p.finger;
        p.s_sd_mm = sd_of(p.s_sd_mm, &|r: &Solved| r.presses.iter().find(|q| q.finger == f).map(|q| q.s_mm));
        p.intercept_sd_mm = sd_of(p.intercept_sd_mm, &|r: &Solved| r.presses.iter().find(|q| q.finger == f).map(|q| q.intercept_mm));
    }
    let mut pinches = main.pinches.clone();
    for q in pinches.iter_mut() {
        let f = q.finger;
        q.sd_mm = sd_of(q.sd_mm, &|r: &Solved| r.pinches.iter().find(|x| x.finger == f).map(|x| x.sum_mm));
    }
    let value_of = |r: &Solved, f: Finger, offset: bool| -> Option<f64> {
        let k = r.presses.iter().position(|p| p.finger == f)?;
        let radius = r.radii.as_ref()?.get(k)?.0;
        Some(if offset { r.presses[k].s_mm - radius } else { radius })
    };
    // 4. Radii and offsets.
    let radii = main.radii.as_ref();
    if radii.is_none() && fingers.contains(&Finger::Thumb) && !main.pinches.is_empty() {
        advice.push(Advice::RadiiUndetermined);
    }
    let tips = presses
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (r, r_sd_fit) = radii.map_or((f64::NAN, f64::INFINITY), |v| v[k]);
            let offset = p.s_mm - r;
            let r_sd = sd_of(r_sd_fit, &|x: &Solved| value_of(x, p.finger, false));
            let offset_sd = sd_of(main.presses[k].s_sd_mm.hypot(r_sd_fit), &|x: &Solved| value_of(x, p.finger, true));
            let plausible = r >= limits.radius_range_mm.0 && r <= limits.radius_range_mm.1 && (offset - nominal_offset).abs() <= limits.max_offset_change_mm;
            let precise = r_sd <= limits.max_sd_mm && offset_sd <= limits.max_sd_mm;
            let applied = radii.is_some() && plausible && precise;
            if radii.is_some() && !applied {
                advice.push(if plausible {
                    Advice::TipImprecise { finger: p.finger, radius_sd_mm: r_sd, offset_sd_mm: offset_sd, limit_mm: limits.max_sd_mm }
                } else {
                    Advice::TipImplausible { finger: p.finger, radius_mm: r, offset_mm: offset }
                });
            }
            let kept = if (offset - nominal_offset).abs() <= 2.0 * offset_sd { nominal_offset } else { offset };
            TipFit { finger: p.finger, radius_mm: r, radius_sd_mm: r_sd, offset_mm: kept, offset_sd_mm: offset_sd, measured_offset_mm: offset, applied }
        })
        .collect();
    Ok(ContactFit { first_frame: start, last_frame, surface_normal: main.normal, presses, pinches, tips, advice })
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
/// reason, or per finger the press, the pinch and the radius and offset fitted (what to repeat is
/// [`ContactFit::advice`], which the report says below these lines).
pub(crate) fn contact_details(found: Option<(u64, &Result<ContactFit, String>)>) -> Vec<String> {
    let mut s = String::new();
    let _ = write_contact(&mut s, found);
    s.lines().map(|l| l.trim().to_string()).filter(|l| !l.is_empty()).collect()
}

fn write_contact(f: &mut impl fmt::Write, found: Option<(u64, &Result<ContactFit, String>)>) -> fmt::Result {
        match found {
            None => writeln!(
                f,
                "    contact: not in the recording → nominal marker offset, default tip radii; to measure them, end the calibration with the tip press (the straight fingers' pads on a table, tilted about them up to 20° and back, then the thumb's) and the pinch (the thumb's pad on the straight index's, then the middle finger's)"
            ),
            Some((first_frame, Err(message))) => writeln!(f, "    contact: from frame {first_frame}, not used: {message}"),
            Some((_, Ok(c))) => {
                writeln!(f, "    contact: frames {}–{}, {} presses, {} pinches → marker offset o and tip radius r per finger:", c.first_frame, c.last_frame, c.presses.len(), c.pinches.len())?;
                for p in &c.presses {
                    let pinch = c.pinches.iter().find(|q| q.finger == p.finger).map_or(String::new(), |q| format!(", pinch {} samples r_thumb + r = {:.2} ± {:.2} mm", q.samples, q.sum_mm, q.sd_mm));
                    let tip = c.tips.iter().find(|t| t.finger == p.finger);
                    let result = tip.map_or(String::new(), |t| {
                        if t.radius_mm.is_finite() {
                            let kept = if t.offset_mm == t.measured_offset_mm { String::new() } else { format!(" (within 2 SD of the nominal {:.2} mm: kept)", t.offset_mm) };
                            format!(" → r {:.2} ± {:.2} mm, o {:.2} ± {:.2} mm{kept}{}", t.radius_mm, t.radius_sd_mm, t.measured_offset_mm, t.offset_sd_mm, if t.applied { ", applied" } else { ", not applied" })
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
                Ok(())
            }
        }
    }
