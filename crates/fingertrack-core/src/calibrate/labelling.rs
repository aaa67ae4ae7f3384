//! Telling the anonymous marker tracks of a time slot apart: which marker each one is.

use super::*;

/// Labels the tracks of a slot that lights several markers.
pub(crate) fn label_tracks(hand: &HandDevice, slot: &[MarkerSite], tracks: &[&Track], out: &mut [Vec<(u64, DVec3)>; 6]) -> Result<(), CalibrationError> {
    let mut free: Vec<usize> = (0..tracks.len()).collect();
    let mean = |t: &Track| t.samples.iter().map(|s| s.1).sum::<DVec3>() / t.samples.len() as f64;
    // The thumb pair: the two tracks whose mutual distance is short and steady.
    if slot.contains(&MarkerSite::ThumbTip) && slot.contains(&MarkerSite::ThumbNail) {
        let mut best: Option<(f64, usize, usize)> = None;
        for a in 0..tracks.len() {
            for b in (a + 1)..tracks.len() {
                if let Some((mean_d, sd)) = pair_distance(tracks[a], tracks[b])
                    && mean_d < 45.0
                {
                    let score = sd + 0.05 * mean_d;
                    if best.is_none_or(|(s, _, _)| score < s) {
                        best = Some((score, a, b));
                    }
                }
            }
        }
        let (_, a, b) = best.ok_or_else(|| {
            fail(Some(Finger::Thumb), "could not find the two thumb markers (a pair of points a steady 10–40 mm apart) in their slot")
        })?;
        // The tip is farther from the target than the nail.
        let (tip, nail) = if mean(tracks[a]).length() >= mean(tracks[b]).length() { (a, b) } else { (b, a) };
        out[MarkerSite::ThumbTip.index()] = tracks[tip].samples.clone();
        out[MarkerSite::ThumbNail.index()] = tracks[nail].samples.clone();
        free.retain(|&i| i != a && i != b);
    } else if let Some(&m) = slot.iter().find(|m| m.finger() == Finger::Thumb) {
        // One thumb marker among long fingers: the track farthest from the others' common circle fit is the thumb's;
        // take the track whose samples fit a circle worst.
        let worst = *free
            .iter()
            .max_by(|&&a, &&b| circle_rms(tracks[a]).total_cmp(&circle_rms(tracks[b])))
            .ok_or_else(|| fail(Some(Finger::Thumb), "no thumb track"))?;
        out[m.index()] = tracks[worst].samples.clone();
        free.retain(|&i| i != worst);
    }
    // Long fingers: order along the hand's y axis. The up vector from these tracks' own arcs
    // (their planes all contain it) and the distal direction from MCP toward the arc.
    let long: Vec<MarkerSite> = slot.iter().copied().filter(|m| m.finger() != Finger::Thumb).collect();
    if long.is_empty() {
        return Ok(());
    }
    if long.len() == 1 {
        out[long[0].index()] = tracks[free[0]].samples.clone();
        return Ok(());
    }
    let mut fits = Vec::new();
    for &i in &free {
        let pts: Vec<DVec3> = tracks[i].samples.iter().map(|s| s.1).collect();
        let c = fit::fit_circle_3d(&pts).map_err(|e| fail(Some(long[0].finger()), format!("could not fit a finger arc ({e})")))?;
        fits.push((i, c, mean(tracks[i])));
    }
    let normals: Vec<DVec3> = fits.iter().map(|f| f.1.normal).collect();
    let perp = fit::common_perpendicular(&normals).map_err(|e| fail(None, format!("could not find the up vector: {e}")))?;
    let centre = fits.iter().map(|f| f.1.center).sum::<DVec3>() / fits.len() as f64;
    let mut up = perp.direction;
    if up.dot(-centre) < 0.0 {
        up = -up;
    }
    let distal = fits.iter().map(|f| f.2 - f.1.center).sum::<DVec3>();
    let distal = (distal - up * up.dot(distal)).normalize_or_zero();
    // y = z × x: toward the thumb for a right hand, toward the little finger for a left hand.
    let y = up.cross(distal);
    let mut thumbward = y * hand.side.thumbward_sign();
    // The arcs' own distal direction holds only while the tracks are the sprawl's swings; over a
    // whole routine (tip hold, curl, press, pinch) a track's circle fit no longer centres on its
    // MCP and the direction can come out reversed, which would label the fingers mirrored (index
    // as little). The thumb lies on the index side of the hand: where its marker was told apart,
    // its mean position across the hand decides the side.
    let thumb_mean = [MarkerSite::ThumbTip, MarkerSite::ThumbNail]
        .iter()
        .chain(slot.iter().filter(|m| m.finger() == Finger::Thumb))
        .map(|m| &out[m.index()])
        .find(|s| !s.is_empty())
        .map(|s| s.iter().map(|p| p.1).sum::<DVec3>() / s.len() as f64);
    if let Some(thumb) = thumb_mean {
        let long_mean = fits.iter().map(|f| f.2).sum::<DVec3>() / fits.len() as f64;
        if (thumb - long_mean).dot(thumbward) < 0.0 {
            thumbward = -thumbward;
        }
    }
    fits.sort_by(|a, b| b.1.center.dot(thumbward).total_cmp(&a.1.center.dot(thumbward)));
    for (m, f) in long.iter().zip(&fits) {
        out[m.index()] = tracks[f.0].samples.clone();
    }
    Ok(())
}

pub(crate) fn circle_rms(t: &Track) -> f64 {
    let pts: Vec<DVec3> = t.samples.iter().map(|s| s.1).collect();
    fit::fit_circle_3d(&pts).map(|c| c.rms).unwrap_or(f64::INFINITY)
}

/// Mean and standard deviation of the distance between two tracks over the frames both were seen.
pub(crate) fn pair_distance(a: &Track, b: &Track) -> Option<(f64, f64)> {
    let mut j = 0;
    let (mut s, mut s2, mut n) = (0.0, 0.0, 0usize);
    for &(fa, pa) in &a.samples {
        while j < b.samples.len() && b.samples[j].0 < fa {
            j += 1;
        }
        if j < b.samples.len() && b.samples[j].0 == fa {
            let d = (pa - b.samples[j].1).length();
            s += d;
            s2 += d * d;
            n += 1;
        }
    }
    if n < 5 {
        return None;
    }
    let mean = s / n as f64;
    Some((mean, (s2 / n as f64 - mean * mean).max(0.0).sqrt()))
}

/// Per-marker samples labelled as [`Calibrator::finish`] labels them, and per marker the reason
/// it has none (its time slot has too few tracks, or its tracks could not be told apart).
pub(crate) type Labelled = ([Vec<(u64, DVec3)>; 6], [Option<String>; 6]);

impl Calibrator {
    /// Every marker's samples (a slot's tracks told apart), what stands in the way per marker so
    /// far, and the first failure in slot order as [`Calibrator::finish`] reports it.
    pub(crate) fn labelled_samples(&self) -> (Labelled, Option<CalibrationError>) {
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

}
