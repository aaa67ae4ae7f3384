//! Which of the thumb's samples belong to its circling and which to its bending, each found by
//! its own signature wherever it lies in the recording.
//!
//! - **Circling**: the tip sweeps a cone about the CMC with the thumb straight. Over a window of
//!   [`WINDOW_S`] the tip marker traces a loop, not a line: the second principal spread of its
//!   positions is at least [`MIN_LOOP_SPREAD_MM`] and [`MIN_LOOP_RATIO`] of the first (half a
//!   circle of radius R gives 0.44 R and 0.44; a 50° bend about the MCP, about 0.1). The straight
//!   thumb's concentric spheres (tip and nail) are fitted to the samples of those windows, and a
//!   sample is the circling's when it lies within δ of its sphere (δ = max(1 mm, 4 × 1.4826 ×
//!   the MAD of the residuals), trimmed and refitted until the set stays, at most
//!   [`ROUNDS`] times).
//! - **Bending**: flexion of the MCP (and IP) with the CMC held. With the circling's geometry the
//!   IP joint is placed from the two markers of a frame ([`crate::thumb::ip_from_markers`]); over
//!   a window of [`WINDOW_S`] it moves on a circle about a still MCP: at least
//!   [`MIN_WINDOW_ARC_DEG`] of arc, at most [`MAX_WINDOW_RMS_MM`] off the circle, plausible links
//!   whose sum is within [`MAX_THUMB_SUM_MISMATCH_MM`] of the circling's, and the tip at least
//!   [`MIN_INSIDE_MM`] inside the straight thumb's sphere somewhere in the window. Overlapping
//!   windows make a bout; a bout is used when its IP samples fit one circle, and bouts whose
//!   circles agree (the same MCP and proximal link) are taken together; the bending's samples are
//!   the bouts' frames whose IP lies within δ of that circle.
//!
//! Rests, transitions, repetitions and any order are tolerated: a sample in neither (a still or
//! relaxed thumb, the thumb moving during another step) belongs to none, and each fit uses only
//! its step's samples. Frames are numbers at the recording's rate (`frames_per_s`).

use super::super::*;
use super::fit_thumb;

/// Length (s) of the windows the signatures are measured over.
pub const WINDOW_S: f64 = 2.0;
/// Smallest second principal spread (mm) of the tip's positions in a window for a loop.
pub const MIN_LOOP_SPREAD_MM: f64 = 5.0;
/// Smallest ratio of the second to the first principal spread for a loop.
pub const MIN_LOOP_RATIO: f64 = 0.25;
/// Smallest IP arc (degrees) of a bending window.
pub const MIN_WINDOW_ARC_DEG: f64 = 15.0;
/// Largest RMS (mm) of a bending window's IP samples off their circle.
pub const MAX_WINDOW_RMS_MM: f64 = 1.5;
/// How far (mm) the tip must be inside the straight thumb's sphere somewhere in a bending window.
pub const MIN_INSIDE_MM: f64 = 3.0;
/// Largest number of trim-and-refit rounds of a fit.
pub const ROUNDS: usize = 6;

/// A marker's samples: (frame, position in the target's coordinates).
type Samples = Vec<(u64, DVec3)>;
/// (frame, tip, nail) marker pairs.
pub type MarkerPairs = Vec<(u64, DVec3, DVec3)>;
/// The straight thumb's spheres: (centre, tip radius, the tip and nail samples on them).
type Spheres = (DVec3, f64, Samples, Samples);

/// What the thumb's steps found in its samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ThumbFrames {
    /// The circling's tip and nail samples (empty when no loop of the straight thumb was found:
    /// then the circling fit is given every sample and says what is wrong).
    pub circling_tip: Samples,
    pub circling_nail: Samples,
    /// Whether the circling's samples were found by their signature (else all samples).
    pub circling_found: bool,
    /// The bending's (frame, tip, nail) pairs, the tip at the nail's frame.
    pub bending: MarkerPairs,
    /// The bending's first and last frame, when found.
    pub bending_frames: Option<(u64, u64)>,
    /// Whether the bending's bouts passed their checks (else `bending` is the largest bout
    /// found, for the fit to say what is wrong with it).
    pub bending_consistent: bool,
}

/// (frame, tip, nail) pairs: each nail sample with the tip at its frame, the same frame's or,
/// when time-division slots light the two markers in different frames, interpolated between the
/// tip samples around it (within 12 frames either side): quadratically through three of them
/// when a third lies within 12 frames (a tip sweeping a circle bends between its samples, and a
/// straight line between them cuts the bend short), else linearly.
pub(crate) fn framed_pairs(tip: &[(u64, DVec3)], nail: &[(u64, DVec3)]) -> Vec<(u64, DVec3, DVec3)> {
    let mut out = Vec::new();
    let mut j = 0;
    for &(fn_, pn) in nail {
        while j + 1 < tip.len() && tip[j + 1].0 <= fn_ {
            j += 1;
        }
        let Some(&(f0, p0)) = tip.get(j) else { break };
        if f0 == fn_ {
            out.push((fn_, p0, pn));
        } else if let Some(&(f1, p1)) = tip.get(j + 1)
            && f0 < fn_
            && fn_ < f1
            && fn_ - f0 <= 12
            && f1 - fn_ <= 12
        {
            // A third sample: the nearer of the one before and the one after.
            let before = j.checked_sub(1).and_then(|k| tip.get(k)).filter(|x| f0 - x.0 <= 12);
            let after = tip.get(j + 2).filter(|x| x.0 - f1 <= 12);
            let third = match (before, after) {
                (Some(b), Some(a)) => Some(if fn_ - b.0 <= a.0 - fn_ { *b } else { *a }),
                (b, a) => b.or(a).copied(),
            };
            let x = fn_ as f64;
            let p = match third {
                Some((f2, p2)) => {
                    let (x0, x1, x2) = (f0 as f64, f1 as f64, f2 as f64);
                    let l0 = (x - x1) * (x - x2) / ((x0 - x1) * (x0 - x2));
                    let l1 = (x - x0) * (x - x2) / ((x1 - x0) * (x1 - x2));
                    let l2 = (x - x0) * (x - x1) / ((x2 - x0) * (x2 - x1));
                    p0 * l0 + p1 * l1 + p2 * l2
                }
                None => p0.lerp(p1, (x - f0 as f64) / (f1 - f0) as f64),
            };
            out.push((fn_, p, pn));
        }
    }
    out
}

/// The windows' (first frame, one past the last) over `first..=last`, [`WINDOW_S`] long, a
/// quarter of that apart.
fn windows(first: u64, last: u64, frames_per_s: f64) -> Vec<(u64, u64)> {
    let w = (WINDOW_S * frames_per_s).round().clamp(6.0, 1e6) as u64;
    let stride = (w / 4).max(1);
    let mut out = Vec::new();
    let mut a = first;
    loop {
        out.push((a, a + w));
        if a + w > last {
            break;
        }
        a += stride;
    }
    out
}

/// Merged spans (first, one past the last) of the given windows (overlapping or touching).
fn merge(mut spans: Vec<(u64, u64)>) -> Vec<(u64, u64)> {
    spans.sort_unstable();
    let mut out: Vec<(u64, u64)> = Vec::new();
    for (a, b) in spans {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

fn within(spans: &[(u64, u64)], f: u64) -> bool {
    spans.iter().any(|&(a, b)| a <= f && f < b)
}

fn in_window(s: &[(u64, DVec3)], (a, b): (u64, u64)) -> Vec<DVec3> {
    s.iter().filter(|x| a <= x.0 && x.0 < b).map(|x| x.1).collect()
}

/// The first and second principal spreads (mm, standard deviations) of the points.
fn principal_spreads(pts: &[DVec3]) -> (f64, f64) {
    let n = pts.len() as f64;
    let mean = pts.iter().sum::<DVec3>() / n;
    let mut m = DMat3::ZERO;
    for p in pts {
        let d = *p - mean;
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let (values, _) = fit::symmetric_eigen3(m / n);
    (values[2].max(0.0).sqrt(), values[1].max(0.0).sqrt())
}

/// δ of a set of residuals: max(1 mm, 4 × 1.4826 × MAD), and their median.
fn robust_gate(residuals: &[f64]) -> (f64, f64) {
    let mut r = residuals.to_vec();
    let median = median_of(&mut r);
    let mut dev: Vec<f64> = residuals.iter().map(|e| (e - median).abs()).collect();
    (fit::mad_outlier_tolerance(median_of(&mut dev)), median)
}

/// The straight thumb's spheres fitted to the candidate samples: first to the three quarters of
/// each marker's samples nearest the spheres of all of them (a cone's spheres slide along its
/// axis, so a few samples of a bent thumb can pull a fit to all of them far enough that a gate
/// on its residuals keeps them), then, until the set stays (at most [`ROUNDS`] times), to the
/// candidates within δ of the last fit's spheres, δ from the residuals of the samples it used:
/// (centre, tip radius, the samples used).
fn straight_spheres(tip: Samples, nail: Samples) -> Option<Spheres> {
    let fit_of = |t: &Samples, n: &Samples| -> Option<(DVec3, f64, f64)> {
        let tp: Vec<DVec3> = t.iter().map(|x| x.1).collect();
        let np: Vec<DVec3> = n.iter().map(|x| x.1).collect();
        let (centre, radii, _) = fit::fit_concentric_spheres(&[&tp, &np]).ok()?;
        (radii[0] > 30.0 && radii[0] < 250.0).then_some((centre, radii[0], radii[1]))
    };
    let res = |s: &Samples, centre: DVec3, r: f64| -> Vec<f64> { s.iter().map(|x| (x.1 - centre).length() - r).collect() };
    let nearest = |s: &Samples, r: &[f64], m: f64| -> Samples {
        let mut order: Vec<usize> = (0..s.len()).collect();
        order.sort_by(|&i, &j| (r[i] - m).abs().total_cmp(&(r[j] - m).abs()));
        let mut keep: Vec<usize> = order[..(s.len() * 3).div_ceil(4)].to_vec();
        keep.sort_unstable();
        keep.into_iter().map(|i| s[i]).collect()
    };
    let (c0, r1, r2) = fit_of(&tip, &nail)?;
    let (rt, rn) = (res(&tip, c0, r1), res(&nail, c0, r2));
    let (mut kt, mut kn) = (nearest(&tip, &rt, robust_gate(&rt).1), nearest(&nail, &rn, robust_gate(&rn).1));
    let mut last = None;
    for _ in 0..ROUNDS {
        if kt.len() < 8 || kn.len() < 8 {
            break;
        }
        let Some((centre, r1, r2)) = fit_of(&kt, &kn) else { break };
        last = Some((centre, r1, kt.clone(), kn.clone()));
        let gate = |kept: &Samples, all: &Samples, r: f64| -> Samples {
            let (d, m) = robust_gate(&res(kept, centre, r));
            all.iter().copied().filter(|x| ((x.1 - centre).length() - r - m).abs() <= d).collect()
        };
        let (nt, nn) = (gate(&kt, &tip, r1), gate(&kn, &nail, r2));
        if nt == kt && nn == kn {
            break;
        }
        (kt, kn) = (nt, nn);
    }
    last
}

/// Twice the largest angle (degrees) of a tip direction from their mean, seen from `centre`.
fn cone_deg(tip: &[(u64, DVec3)], centre: DVec3) -> f64 {
    let dirs: Vec<DVec3> = tip.iter().map(|x| (x.1 - centre).normalize_or_zero()).collect();
    let mean = dirs.iter().sum::<DVec3>().normalize_or_zero();
    let cone = 2.0 * dirs.iter().map(|d| d.dot(mean).clamp(-1.0, 1.0).acos()).fold(0.0, f64::max).to_degrees();
    if cone.is_finite() { cone } else { 0.0 }
}

/// The straight thumb's spheres over the loops of the circling: each loop (merged windows,
/// without the frames of `skip`) is fitted on its own; the one with the most samples whose
/// spheres are determined (a cone of at least [`CalibrationLimits::min_thumb_cone_deg`]) is the
/// circling, and the other loops join it when they are the same thumb about the same base:
/// their own centre within 3 mm and tip radius within 2 mm of its, or, when a loop cannot be
/// fitted on its own, 80 % of its samples within 1.5 mm of its spheres. A loop of another
/// motion (a thumb swept through a loop during a later step, about a base held elsewhere)
/// stays out. Then the spheres of all the joined loops ([`straight_spheres`]), and with them
/// the straight thumb held still next to a loop.
fn circling_spheres(tip: &[(u64, DVec3)], nail: &[(u64, DVec3)], loops: &[(u64, u64)], skip: &[(u64, u64)], limits: &CalibrationLimits) -> Option<Spheres> {
    let pick = |s: &[(u64, DVec3)], span: (u64, u64)| -> Samples { s.iter().copied().filter(|x| span.0 <= x.0 && x.0 < span.1 && !within(skip, x.0)).collect() };
    let own: Vec<((u64, u64), Option<Spheres>)> = loops
        .iter()
        .map(|&span| {
            let (t, n) = (pick(tip, span), pick(nail, span));
            let fit = if t.len() >= 8 && n.len() >= 8 { straight_spheres(t, n) } else { None };
            (span, fit.filter(|f| cone_deg(&f.2, f.0) >= limits.min_thumb_cone_deg))
        })
        .collect();
    let seed = own.iter().filter_map(|(_, f)| f.as_ref()).max_by_key(|f| f.2.len() + f.3.len())?;
    let (centre, r1) = (seed.0, seed.1);
    let seed_nail: Vec<DVec3> = seed.3.iter().map(|x| x.1).collect();
    let r2 = seed_nail.iter().map(|p| (*p - centre).length()).sum::<f64>() / seed_nail.len().max(1) as f64;
    let joined: Vec<(u64, u64)> = own
        .iter()
        .filter(|(span, f)| match f {
            Some(f) => (f.0 - centre).length() <= 3.0 && (f.1 - r1).abs() <= 2.0,
            None => {
                let (t, n) = (pick(tip, *span), pick(nail, *span));
                let near = t.iter().filter(|x| ((x.1 - centre).length() - r1).abs() <= 1.5).count() + n.iter().filter(|x| ((x.1 - centre).length() - r2).abs() <= 1.5).count();
                t.len() + n.len() > 0 && near as f64 >= 0.8 * (t.len() + n.len()) as f64
            }
        })
        .map(|(span, _)| *span)
        .collect();
    let all = |s: &[(u64, DVec3)]| -> Samples { s.iter().copied().filter(|x| within(&joined, x.0) && !within(skip, x.0)).collect() };
    let (centre, r1, kt, kn) = straight_spheres(all(tip), all(nail))?;
    // The straight thumb held still just before or after its loops (the start and end of the
    // circling) is on the same spheres: each loop is extended over the tip samples next to it
    // while they stay within δ of the tip's sphere (up to a sample off it, or the bending).
    let r2 = median_of(&mut kn.iter().map(|x| (x.1 - centre).length()).collect::<Vec<f64>>());
    let (dt, mt) = robust_gate(&kt.iter().map(|x| (x.1 - centre).length() - r1).collect::<Vec<f64>>());
    let (dn, mn) = robust_gate(&kn.iter().map(|x| (x.1 - centre).length() - r2).collect::<Vec<f64>>());
    let on_tip = |x: &(u64, DVec3)| ((x.1 - centre).length() - r1 - mt).abs() <= dt && !within(skip, x.0);
    let extended: Vec<(u64, u64)> = merge(
        joined
            .iter()
            .map(|&(a, b)| {
                let first = tip.partition_point(|x| x.0 < a);
                let end = tip.partition_point(|x| x.0 < b);
                let mut i = first;
                while i > 0 && on_tip(&tip[i - 1]) {
                    i -= 1;
                }
                let mut j = end;
                while j < tip.len() && on_tip(&tip[j]) {
                    j += 1;
                }
                (tip.get(i).map_or(a, |x| x.0.min(a)), if j > end { tip[j - 1].0 + 1 } else { b })
            })
            .collect(),
    );
    let gated = |s: &[(u64, DVec3)], r: f64, d: f64, m: f64| -> Samples {
        s.iter().copied().filter(|x| within(&extended, x.0) && !within(skip, x.0) && ((x.1 - centre).length() - r - m).abs() <= d).collect()
    };
    let (et, en) = (gated(tip, r1, dt, mt), gated(nail, r2, dn, mn));
    Some(if et.len() >= kt.len() && en.len() >= kn.len() { (centre, r1, et, en) } else { (centre, r1, kt, kn) })
}

/// A circle fitted to the IP samples of `pairs`, trimmed to those within δ of it and refitted
/// until the set stays: the circle and the kept pairs.
fn ip_circle(geometry: &ThumbGeometry, pairs: &[(u64, DVec3, DVec3)]) -> Option<(fit::Circle3, MarkerPairs)> {
    let mut kept: Vec<(u64, DVec3, DVec3, DVec3)> =
        pairs.iter().filter_map(|&(f, t, n)| crate::thumb::ip_from_markers(geometry, t, n).map(|ip| (f, t, n, ip))).collect();
    let mut last = None;
    for _ in 0..ROUNDS {
        let ips: Vec<DVec3> = kept.iter().map(|x| x.3).collect();
        let c = fit::fit_circle_3d(&ips).ok()?;
        let dist = |p: DVec3| {
            let d = p - c.center;
            let h = c.normal.dot(d);
            (h * h + ((d - c.normal * h).length() - c.radius).powi(2)).sqrt()
        };
        let r: Vec<f64> = ips.iter().map(|p| dist(*p)).collect();
        let (delta, _) = robust_gate(&r);
        let next: Vec<_> = kept.iter().zip(&r).filter(|(_, e)| **e <= delta).map(|(x, _)| *x).collect();
        last = Some((c, kept.iter().map(|x| (x.0, x.1, x.2)).collect::<Vec<_>>()));
        if next.len() == kept.len() || next.len() < 8 {
            break;
        }
        kept = next;
    }
    last
}

/// Whether a circle of IP samples is the thumb's MCP bending: plausible links whose sum is within
/// [`MAX_THUMB_SUM_MISMATCH_MM`] of the straight thumb's.
fn plausible_mcp(geometry: &ThumbGeometry, c: &fit::Circle3) -> bool {
    let metacarpal = (c.center - geometry.cmc).length();
    let sum = geometry.lengths[0] + geometry.lengths[1];
    metacarpal > 15.0 && metacarpal < 90.0 && c.radius > 15.0 && c.radius < 70.0 && (metacarpal + c.radius - sum).abs() <= MAX_THUMB_SUM_MISMATCH_MM
}

/// Finds the thumb's circling and bending in its tip and nail samples (target coordinates).
pub fn find_thumb_frames(hand: &HandDevice, tip: &[(u64, DVec3)], nail: &[(u64, DVec3)], frames_per_s: f64, limits: &CalibrationLimits) -> ThumbFrames {
    let mut out = ThumbFrames { circling_tip: tip.to_vec(), circling_nail: nail.to_vec(), ..ThumbFrames::default() };
    let (Some(first), Some(last)) = (tip.first().map(|x| x.0), tip.last().map(|x| x.0)) else { return out };
    let wins = windows(first, last, frames_per_s);
    // 1. Loops of the tip.
    let loops: Vec<(u64, u64)> = wins
        .iter()
        .copied()
        .filter(|&w| {
            let pts = in_window(tip, w);
            if pts.len() < 6 {
                return false;
            }
            let (s1, s2) = principal_spreads(&pts);
            s2 >= MIN_LOOP_SPREAD_MM && s2 >= MIN_LOOP_RATIO * s1
        })
        .collect();
    let loops = merge(loops);
    if loops.is_empty() {
        return out;
    }
    let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
    let all_pairs = framed_pairs(tip, nail);
    let mut bending_spans: Vec<(u64, u64)> = Vec::new();
    // Two rounds: the circling's geometry places the IPs; the bending's frames leave the circling.
    for _ in 0..2 {
        let Some((centre, r1, ct, cn)) = circling_spheres(tip, nail, &loops, &bending_spans, limits) else { return out };
        if ct.len() < limits.min_samples.min(8) || cn.len() < limits.min_samples.min(8) {
            return out;
        }
        (out.circling_tip, out.circling_nail, out.circling_found) = (ct, cn, true);
        let Ok((thumb, _)) = fit_thumb(hand, &identity, &out.circling_tip, &out.circling_nail, limits) else { return out };
        let geometry = thumb.geometry;
        // 2. Bending windows: the IP on a circle about a still MCP, the tip inside the sphere.
        let inside = |t: DVec3| r1 - (t - centre).length();
        let bending_windows: Vec<(u64, u64)> = wins
            .iter()
            .copied()
            .filter(|&(a, b)| {
                let w: Vec<(u64, DVec3, DVec3)> = all_pairs.iter().copied().filter(|x| a <= x.0 && x.0 < b).collect();
                if w.len() < 8 || w.iter().map(|x| inside(x.1)).fold(f64::NEG_INFINITY, f64::max) < MIN_INSIDE_MM {
                    return false;
                }
                let ips: Vec<DVec3> = w.iter().filter_map(|&(_, t, n)| crate::thumb::ip_from_markers(&geometry, t, n)).collect();
                ips.len() >= 8
                    && fit::fit_circle_3d(&ips).is_ok_and(|c| c.arc_deg >= MIN_WINDOW_ARC_DEG && c.rms <= MAX_WINDOW_RMS_MM && plausible_mcp(&geometry, &c))
            })
            .collect();
        // 3. Bouts; those whose circles agree with the largest consistent one's.
        let mut bouts: Vec<((u64, u64), fit::Circle3, MarkerPairs)> = merge(bending_windows)
            .into_iter()
            .filter_map(|span| {
                let pairs: Vec<_> = all_pairs.iter().copied().filter(|x| span.0 <= x.0 && x.0 < span.1).collect();
                let (c, kept) = ip_circle(&geometry, &pairs)?;
                (c.rms <= limits.max_rms_mm && plausible_mcp(&geometry, &c)).then_some((span, c, kept))
            })
            .collect();
        bouts.sort_by_key(|b| std::cmp::Reverse(b.2.len()));
        let Some((_, seed, _)) = bouts.first().cloned() else {
            bending_spans.clear();
            out.bending.clear();
            out.bending_frames = None;
            continue;
        };
        let agree = |c: &fit::Circle3| (c.center - seed.center).length() <= 3.0 && (c.radius - seed.radius).abs() <= 3.0;
        let chosen: Vec<(u64, u64)> = bouts.iter().filter(|b| agree(&b.1)).map(|b| b.0).collect();
        let pairs: Vec<_> = all_pairs.iter().copied().filter(|x| within(&chosen, x.0)).collect();
        let Some((_, kept)) = ip_circle(&geometry, &pairs) else { continue };
        out.bending_frames = kept.first().zip(kept.last()).map(|(a, b)| (a.0, b.0));
        // The circling gives up only the frames from each bout's first bending sample to its
        // last (a bout's windows reach up to a window's length beyond them).
        bending_spans = chosen
            .iter()
            .filter_map(|&(a, b)| {
                let inside: Vec<u64> = kept.iter().map(|x| x.0).filter(|f| a <= *f && *f < b).collect();
                Some((*inside.first()?, *inside.last()? + 1))
            })
            .collect();
        out.bending = kept;
        out.bending_consistent = true;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::DeviceConfig;
    use crate::thumb::{ThumbAngles, forward};

    fn hand() -> HandDevice {
        let toml = "[[hand]]\nname = \"right\"\nside = \"right\"\ntarget = 0\nfingers = [\"thumb\", \"index\", \"middle\", \"ring\", \"little\"]\ntip_offset_mm = 6.0\nthumb_nail_mm = [10.0, 7.0]\nslots = [[\"thumb_tip\"], [\"thumb_nail\"], [\"index\"], [\"middle\"], [\"ring\"], [\"little\"]]\n";
        DeviceConfig::from_toml_str(toml).unwrap().hands.remove(0)
    }

    /// The thumb's part of a session, each phase a motion of core's planar thumb (unequal links,
    /// 0.25 mm uniform noise per axis), 60 Hz, one sample per marker every 6 frames (tip and
    /// nail in different frames, as six time slots light them):
    /// rest (bent, still) → circling (4 loops of a cone widening 30–50°, the IP 5° bent) → a
    /// relaxed thumb moving with its base turning (MCP and IP 20–40°) → bending (5 bends of the
    /// MCP to 50°, IP 5°) → rest; `bending_first` puts the bending before the circling.
    /// Returns the samples and each phase's frames (first, one past the last).
    fn session(truth: &ThumbGeometry, bending_first: bool) -> (Samples, Samples, (u64, u64), (u64, u64)) {
        let n = truth.plane_normal;
        let axis = DVec3::new(0.8, 0.5, -0.3).normalize();
        let axis = (axis - n * n.dot(axis)).normalize();
        let side = n.cross(axis);
        let mut state = 99u64;
        let mut noise = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.5
        };
        let ip = 5f64.to_radians();
        // Turning the thumb's base: the plane and metacarpal turned by (a, b) about n and side.
        let pose = |a: f64, b: f64, mcp: f64, ip: f64| {
            let q = glam::DQuat::from_axis_angle(side, b) * glam::DQuat::from_axis_angle(n, a);
            forward(truth, &ThumbAngles { plane_normal: q * n, metacarpal_direction: q * axis, mcp, ip })
        };
        let circling = |t: f64| {
            let u = t / 10.0; // 10 s, 4 loops
            let half = (15.0 + 10.0 * u).to_radians();
            let phase = std::f64::consts::TAU * 4.0 * u;
            pose(half * phase.cos(), half * phase.sin(), 0.0, ip)
        };
        let bending = |t: f64| {
            let mcp = (50.0 * (0.5 - 0.5 * (std::f64::consts::TAU * t / 1.6).cos())).to_radians();
            pose(0.0, 0.0, mcp, ip)
        };
        let relaxed = |t: f64| pose(0.3 * (t * 0.7).sin(), 0.2 * (t * 0.5).cos(), (30.0 + 10.0 * (t * 1.3).sin()).to_radians(), (30.0 + 10.0 * (t * 1.1).cos()).to_radians());
        let rest = |_: f64| pose(0.1, -0.1, 0.5, 0.6);
        type Phase<'a> = (f64, &'a dyn Fn(f64) -> crate::thumb::ThumbPose);
        let mut phases: Vec<Phase> = vec![(2.0, &rest), (10.0, &circling), (6.0, &relaxed), (8.0, &bending), (2.0, &rest)];
        if bending_first {
            phases.swap(1, 3);
        }
        let (mut tip, mut nail) = (Vec::new(), Vec::new());
        let (mut frame, mut spans) = (0u64, Vec::new());
        for (duration, motion) in phases {
            let frames = (duration * 60.0) as u64;
            spans.push((frame, frame + frames));
            for k in 0..frames {
                let p = motion(k as f64 / 60.0);
                let mut jitter = || DVec3::new(noise(), noise(), noise());
                match (frame + k) % 6 {
                    0 => tip.push((frame + k, p.tip_marker + jitter())),
                    1 => nail.push((frame + k, p.nail_marker + jitter())),
                    _ => {}
                }
            }
            frame += frames;
        }
        let (c, b) = if bending_first { (spans[3], spans[1]) } else { (spans[1], spans[3]) };
        (tip, nail, c, b)
    }

    /// Each step finds its own frames, in either order, with a still bent thumb and a relaxed
    /// moving one around them: every circling sample in the circling, every bending sample in
    /// the bending, and the fits give the true lengths: S and distal + tip offset to 0.3 mm
    /// (the IP bent 5° while circling), each link within three of its propagated SDs.
    #[test]
    fn each_thumb_step_finds_its_own_frames() {
        let truth = ThumbGeometry { cmc: DVec3::new(-45.0, 27.0, -20.0), lengths: [46.0, 32.0, 22.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::new(0.0, 0.6, 0.8).normalize(), ip_twist: 0.0 };
        let hand = hand();
        let limits = CalibrationLimits::default();
        for bending_first in [false, true] {
            let (tip, nail, circling, bending) = session(&truth, bending_first);
            let found = find_thumb_frames(&hand, &tip, &nail, 60.0, &limits);
            assert!(found.circling_found && found.bending_consistent, "bending first {bending_first}: {found:?}");
            let inside = |f: u64, (a, b): (u64, u64)| a <= f && f < b;
            assert!(found.circling_tip.iter().chain(&found.circling_nail).all(|x| inside(x.0, circling)), "bending first {bending_first}");
            assert!(found.circling_tip.len() > 60, "bending first {bending_first}: {} circling tip samples", found.circling_tip.len());
            assert!(found.bending.iter().all(|x| inside(x.0, bending)), "bending first {bending_first}");
            assert!(found.bending.len() > 60, "bending first {bending_first}: {} bending pairs", found.bending.len());
            let identity = RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO);
            let (thumb, _) = fit_thumb(&hand, &identity, &found.circling_tip, &found.circling_nail, &limits).unwrap();
            let g = thumb.geometry;
            assert!((g.lengths[0] + g.lengths[1] - 78.0).abs() < 0.3, "bending first {bending_first}: S {:.2}", g.lengths[0] + g.lengths[1]);
            assert!((g.lengths[2] + g.tip_offset - 28.0).abs() < 0.3, "bending first {bending_first}: L {:.2}", g.lengths[2] + g.tip_offset);
            assert!((g.cmc - truth.cmc).length() < 0.5, "bending first {bending_first}: CMC {:.2} mm off", (g.cmc - truth.cmc).length());
            let pairs: Vec<(DVec3, DVec3)> = found.bending.iter().map(|x| (x.1, x.2)).collect();
            let links = fit_thumb_links(&g, &pairs, &limits).unwrap();
            // 80 pairs at 10 Hz with ±0.25 mm noise: each link within three of its SDs, the SDs under 1 mm.
            let (sd_mc, sd_pp) = (links.metacarpal_sd_mm, links.proximal_sd_mm);
            assert!(sd_mc > 0.0 && sd_mc < 1.0 && sd_pp > 0.0 && sd_pp < 1.0, "{links:?}");
            assert!((links.metacarpal_mm - 46.0).abs() < 3.0 * sd_mc && (links.proximal_mm - 32.0).abs() < 3.0 * sd_pp, "bending first {bending_first}: {links:?}");
        }
    }

    /// Nothing but a still thumb and a relaxed moving one: neither step is found.
    #[test]
    fn no_step_without_its_motion() {
        let truth = ThumbGeometry { cmc: DVec3::new(-45.0, 27.0, -20.0), lengths: [46.0, 32.0, 22.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::new(0.0, 0.6, 0.8).normalize(), ip_twist: 0.0 };
        let (tip, nail, circling, bending) = session(&truth, false);
        let outside = |s: &Samples| -> Samples { s.iter().copied().filter(|x| !(circling.0 <= x.0 && x.0 < circling.1 || bending.0 <= x.0 && x.0 < bending.1)).collect() };
        let found = find_thumb_frames(&hand(), &outside(&tip), &outside(&nail), 60.0, &CalibrationLimits::default());
        assert!(!found.circling_found && found.bending_frames.is_none(), "{found:?}");
    }
}
