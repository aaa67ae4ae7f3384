//! The pinch: thumb pad against each finger pad (r_thumb + r_f), and every radius from presses and pinches.

use super::*;

/// A pinch from (thumb sphere centre, finger sphere centre) pairs of the frames where the two are
/// closer than `max_distance_mm`: the plateau of the smallest distances (those within 2 mm of the
/// lower quartile: the spheres touching while the pads roll; the approach and release lie above
/// it), its median and a robust standard deviation of the median (1.4826 MAD · 1.25 / √n).
pub fn fit_pinch(finger: Finger, distances: &[f64], limits: &ContactLimits) -> Option<PinchFit> {
    let mut d: Vec<f64> = distances.iter().copied().filter(|x| x.is_finite() && *x < limits.max_pinch_distance_mm).collect();
    if d.len() < limits.min_pinch_samples {
        return None;
    }
    d.sort_by(f64::total_cmp);
    let q = d[d.len() / 4];
    let plateau: Vec<f64> = d.iter().copied().filter(|x| (*x - q).abs() <= 2.0).collect();
    if plateau.len() < limits.min_pinch_samples {
        return None;
    }
    let median = plateau[plateau.len() / 2];
    let mut dev: Vec<f64> = plateau.iter().map(|x| (x - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let mad = dev[dev.len() / 2] * 1.4826;
    Some(PinchFit { finger, samples: plateau.len(), sum_mm: median, sd_mm: (mad * 1.25 / (plateau.len() as f64).sqrt()).max(0.02) })
}

/// The pinches: per thumb observation (hand coordinates) the sphere centre C = M − s·a of the
/// thumb and of each long finger (its marker interpolated to the thumb pair's frame); the frame
/// counts for the finger whose centre is nearest, if the next finger's is at least 5 mm farther.
/// `fingers` holds each long finger's observations and s. One [`PinchFit`] per finger found.
pub fn fit_pinches(thumb: &[TipObservation], s_thumb: f64, fingers: &[(Finger, Vec<TipObservation>, f64)], limits: &ContactLimits) -> Vec<PinchFit> {
    let centres: Vec<Vec<(u64, DVec3)>> = fingers.iter().map(|(_, obs, s)| obs.iter().map(|o| (o.frame, o.marker - o.outer * *s)).collect()).collect();
    let mut distances: Vec<Vec<f64>> = vec![Vec::new(); fingers.len()];
    for t in thumb {
        let ct = t.marker - t.outer * s_thumb;
        let mut near: Vec<(usize, f64)> = centres.iter().enumerate().filter_map(|(k, c)| interpolate(c, t.frame).map(|c| (k, (ct - c).length()))).collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        if let Some(&(k, d)) = near.first()
            && near.get(1).is_none_or(|x| x.1 >= d + 5.0)
        {
            distances[k].push(d);
        }
    }
    fingers.iter().zip(&distances).filter_map(|((f, _, _), d)| fit_pinch(*f, d, limits)).collect()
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
