//! The pinch: thumb pad against each finger pad (r_thumb + r_f), and every radius from presses and pinches.

use super::*;

/// A pinch from (thumb sphere centre, finger sphere centre) distances of the frames where the two
/// are closer than `max_distance_mm`, in time order: the plateau of the smallest distances (those
/// within 2 mm of the lower quartile: the spheres touching while the pads roll; the approach and
/// release lie above it), its median and a robust standard deviation of the median
/// (1.4826 MAD · 1.25 / √n).
pub fn fit_pinch(finger: Finger, distances: &[f64], limits: &ContactLimits) -> Option<PinchFit> {
    let (_, fit) = pinch_plateau(finger, distances, limits)?;
    Some(fit)
}

/// [`fit_pinch`] with the indices (into `distances`) of the plateau's samples.
fn pinch_plateau(finger: Finger, distances: &[f64], limits: &ContactLimits) -> Option<(Vec<usize>, PinchFit)> {
    let near: Vec<usize> = (0..distances.len()).filter(|&i| distances[i].is_finite() && distances[i] < limits.max_pinch_distance_mm).collect();
    if near.len() < limits.min_pinch_samples {
        return None;
    }
    let mut d: Vec<f64> = near.iter().map(|&i| distances[i]).collect();
    d.sort_by(f64::total_cmp);
    let q = d[d.len() / 4];
    let plateau: Vec<usize> = near.into_iter().filter(|&i| (distances[i] - q).abs() <= 2.0).collect();
    if plateau.len() < limits.min_pinch_samples {
        return None;
    }
    let mut values: Vec<f64> = plateau.iter().map(|&i| distances[i]).collect();
    values.sort_by(f64::total_cmp);
    let median = values[values.len() / 2];
    let mut dev: Vec<f64> = values.iter().map(|x| (x - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let mad = fit::robust_sd(dev[dev.len() / 2]);
    let n = plateau.len();
    Some((plateau, PinchFit { finger, samples: n, sum_mm: median, sd_mm: (mad * 1.25 / (n as f64).sqrt()).max(0.02), pip_deg: 0.0 }))
}

/// A long finger's marker samples during the contact step (hand coordinates), for the pinch.
#[derive(Clone, Debug, PartialEq)]
pub struct PinchFinger {
    pub finger: Finger,
    /// (frame, marker) in hand coordinates, in frame order.
    pub markers: Vec<(u64, DVec3)>,
    /// s = r + o from the finger's press.
    pub s_mm: f64,
    /// The calibrated chain: its geometry (MCP, planes, lengths) and coupling.
    pub geometry: LongFingerGeometry,
    pub coupling: Coupling,
    /// The standard deviation (mm) of the straight MCP-to-marker distance (the sprawl's circle
    /// radius: its RMS over the square root of its samples).
    pub straight_sd_mm: f64,
}

/// The outer phalanx's direction of a long finger whose marker is at `marker` (hand coordinates)
/// with the chain bent so that its MCP-to-marker distance is `distance`: the calibrated chain's
/// inverse kinematics, in the marker's own bending plane, and the PIP angle (degrees). A
/// distance at or beyond the straight one gives the MCP-to-marker line itself and 0°.
pub fn modelled_outer(g: &LongFingerGeometry, coupling: &Coupling, marker: DVec3, distance: f64) -> Option<(DVec3, f64)> {
    let line = (marker - g.mcp).try_normalize()?;
    if distance >= g.straight_distance() {
        return Some((line, 0.0));
    }
    let at = g.mcp + line * distance;
    let solved = crate::long_finger::inverse(g, coupling, at, &mut crate::long_finger::LongFingerIkSeed::default()).ok()?;
    // The solution's outer phalanx, turned from the solved marker line onto the measured one.
    let solved_line = (solved.pose.marker - g.mcp).try_normalize()?;
    let turn = glam::DQuat::from_rotation_arc(solved_line, line);
    Some((turn * solved.pose.outer_direction, solved.pose.angles.pip.to_degrees()))
}

/// The pinches: per thumb observation (hand coordinates) the sphere centre C = M − s·a of the
/// thumb and of each long finger (its marker interpolated to the thumb pair's frame); the frame
/// counts for the finger whose centre is nearest, if the next finger's is at least 5 mm farther.
///
/// A long finger's outer phalanx is first taken as its MCP-to-marker line (a straight finger),
/// which picks the touching frames; then the finger's bend is measured there — the median
/// MCP-to-marker distance over the touching frames, against the chain's straight distance — and,
/// when the shortening exceeds its standard deviation, its outer phalanx is modelled by the
/// calibrated chain bent to that distance ([`modelled_outer`]) and the touch refitted. The
/// bend's uncertainty is propagated into the pinch's: the sum refitted with the shortening one
/// SD less and more, half the difference added in quadrature (near a straight finger the outer
/// phalanx turns fastest with the shortening, so this term is largest there). A finger bent
/// beyond `max_pinch_pip_deg` is refused.
/// `skip = Some((k, blocks))` leaves out the k-th of `blocks` equal time blocks of every finger's
/// touching frames (the jackknife). Returns the fits and, per refused finger, why.
pub fn fit_pinches(thumb: &[TipObservation], s_thumb: f64, fingers: &[PinchFinger], limits: &ContactLimits, skip: Option<(usize, usize)>) -> (Vec<PinchFit>, Vec<Advice>) {
    // Per finger: (thumb centre, finger marker) at the frames the finger is the thumb's nearest.
    let line_centre = |f: &PinchFinger, m: DVec3| (m - f.geometry.mcp).try_normalize().map(|a| m - a * f.s_mm);
    let mut touches: Vec<Vec<(DVec3, DVec3)>> = vec![Vec::new(); fingers.len()];
    for t in thumb {
        let ct = t.marker - t.outer * s_thumb;
        let mut near: Vec<(usize, f64, DVec3)> = fingers
            .iter()
            .enumerate()
            .filter_map(|(k, f)| {
                let m = interpolate(&f.markers, t.frame)?;
                Some((k, (ct - line_centre(f, m)?).length(), m))
            })
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        if let Some(&(k, d, m)) = near.first()
            && near.get(1).is_none_or(|x| x.1 >= d + 5.0)
            && d < limits.max_pinch_distance_mm
        {
            touches[k].push((ct, m));
        }
    }
    let (mut fits, mut refused) = (Vec::new(), Vec::new());
    for (f, touch) in fingers.iter().zip(&touches) {
        let touch: Vec<(DVec3, DVec3)> = match skip {
            Some((k, blocks)) if blocks > 0 => {
                let (a, b) = (k * touch.len() / blocks, (k + 1) * touch.len() / blocks);
                touch.iter().enumerate().filter(|(i, _)| *i < a || *i >= b).map(|(_, x)| *x).collect()
            }
            _ => touch.clone(),
        };
        let line: Vec<f64> = touch.iter().map(|(ct, m)| line_centre(f, *m).map_or(f64::NAN, |c| (*ct - c).length())).collect();
        let Some((plateau, _)) = pinch_plateau(f.finger, &line, limits) else { continue };
        // The finger's bend at the touch: how far its marker is inside the straight distance,
        // against that shortening's own SD (the median distance's and the straight distance's,
        // from the sprawl's fit). A shortening within one SD is no measured bend: straight.
        let mut dist: Vec<f64> = plateau.iter().map(|&i| (touch[i].1 - f.geometry.mcp).length()).collect();
        dist.sort_by(f64::total_cmp);
        let median = dist[dist.len() / 2];
        let mut dev: Vec<f64> = dist.iter().map(|x| (x - median).abs()).collect();
        dev.sort_by(f64::total_cmp);
        let sd = (1.25 * fit::MAD_TO_SD * dev[dev.len() / 2] / (dist.len() as f64).sqrt()).hypot(f.straight_sd_mm);
        let straight = f.geometry.straight_distance();
        let shortening = (straight - median).max(0.0);
        let modelled = |short: f64| -> Option<(PinchFit, f64)> {
            let mut pip = 0.0f64;
            let d: Vec<f64> = touch
                .iter()
                .map(|(ct, m)| match modelled_outer(&f.geometry, &f.coupling, *m, straight - short) {
                    Some((a, p)) => {
                        pip = pip.max(p);
                        (*ct - (*m - a * f.s_mm)).length()
                    }
                    None => f64::NAN,
                })
                .collect();
            Some((pinch_plateau(f.finger, &d, limits)?.1, pip))
        };
        let estimate = if shortening > sd { shortening } else { 0.0 };
        let Some((mut fit, pip)) = modelled(estimate) else { continue };
        if pip > limits.max_pinch_pip_deg {
            refused.push(Advice::PinchBent { finger: f.finger, pip_deg: pip, max_deg: limits.max_pinch_pip_deg });
            continue;
        }
        // The bend's uncertainty: the sum with the shortening one SD less and more.
        let (Some((less, _)), Some((more, _))) = (modelled((shortening - sd).max(0.0)), modelled(shortening + sd)) else { continue };
        let bend_sd = 0.5 * (less.sum_mm - more.sum_mm).abs();
        fit.sd_mm = fit.sd_mm.hypot(bend_sd);
        fit.pip_deg = pip;
        fits.push(fit);
    }
    (fits, refused)
}

/// Every radius from the presses' intercepts (b_f = d + r_f) and the pinches (P_f = r_thumb + r_f)
/// by weighted least squares (weights 1/SD²): per pressed finger (radius, SD), in the order of
/// `presses`. `None` when they do not determine the radii (no pinch, or no thumb press).
pub fn solve_radii(presses: &[PressFit], pinches: &[PinchFit]) -> Option<Vec<(f64, f64)>> {
    let thumb = presses.iter().position(|p| p.finger == Finger::Thumb)?;
    // Unknowns: d, then r of each pressed finger.
    let n = presses.len() + 1;
    let mut rows: Vec<(Vec<f64>, f64, f64)> = Vec::new();
    for (k, p) in presses.iter().enumerate() {
        let mut a = vec![0.0; n];
        a[0] = 1.0;
        a[k + 1] = 1.0;
        rows.push((a, p.intercept_mm, p.intercept_sd_mm.max(0.02)));
    }
    for q in pinches {
        let Some(k) = presses.iter().position(|p| p.finger == q.finger) else { continue };
        let mut a = vec![0.0; n];
        a[thumb + 1] += 1.0;
        a[k + 1] += 1.0;
        rows.push((a, q.sum_mm, q.sd_mm.max(0.02)));
    }
    if rows.len() <= presses.len() {
        return None;
    }
    let mut ata = vec![vec![0.0; n]; n];
    let mut atb = vec![0.0; n];
    for (a, b, sd) in &rows {
        let w = 1.0 / (sd * sd);
        for i in 0..n {
            atb[i] += w * a[i] * b;
            for j in 0..n {
                ata[i][j] += w * a[i] * a[j];
            }
        }
    }
    let inv = fit::invert_rows(&ata)?;
    let x: Vec<f64> = (0..n).map(|i| (0..n).map(|j| inv[i][j] * atb[j]).sum()).collect();
    // Radii of fingers no pinch reaches through the thumb are still determined: r_f = b_f − d.
    Some((0..presses.len()).map(|k| (x[k + 1], inv[k + 1][k + 1].max(0.0).sqrt())).collect())
}
