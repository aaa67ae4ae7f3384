//! The contact calibration step (the paper's two open problems): each tip
//! marker's true offset along the outer phalanx and each finger's tip radius.
//!
//! Geometry: finger end E, outer phalanx unit direction a (DIP → end), marker M = E + o·a (o the
//! marker offset; the device file's `tip_offset_mm` is only its nominal value), tip-sphere centre
//! C = E − r·a with radius r, so M = C + s·a with s = r + o. Finger kinematics alone observe only
//! distal + o (the DIP-to-marker distance), never o: contact is needed.
//!
//! - **Press** (each finger in turn, thumb included): the pad pressed on a flat surface (plane
//!   n·x = d, unknown) and the finger rocked from flat to steep. C stays at height d + r_f:
//!   n·M = (d + r_f) + s_f·(n·a). Per finger the slope gives s_f, the intercept b_f = d + r_f;
//!   n is fitted jointly from every finger ([`fit_presses`]).
//! - **Pinch** (thumb pad against a finger pad, tips touching): |C_thumb − C_f| = r_thumb + r_f
//!   ([`fit_pinches`]).
//! - Together ([`solve_radii`]): the intercepts give every r_f − r_thumb, the pinches r_thumb +
//!   r_f, so every r and o = s − r, by weighted least squares with their standard deviations.
//!
//! [`find_contact_start`] finds the step in a recording by itself: a finger's tip marker nearly
//! still in ROOM coordinates while the hand target moves a lot is a press; the step starts at the
//! first press (it comes last in a calibration). [`calibrate_contact`] runs the whole step on the
//! samples from there on and [`ContactFit::apply`] changes the profile: `tip_offset` and
//! `tip_radius` per finger, the distal length changed by old − new offset so that distal + offset
//! (what the sprawl measured) stays.

use crate::anatomy::{Finger, MarkerSite};
use crate::profile::HandProfile;
use crate::rigid::RigidTransform;
use fingertrack_fit as fit;
use glam::{DMat3, DVec3};
use std::fmt;

/// Limits of the contact step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLimits {
    /// Press detection: over a window of this many frames (at least 3 samples of the marker), the
    /// hand target's origin must spread at least `min_target_spread_mm` (largest distance from
    /// the window's mean) and the marker at most `max_still_ratio` times as much. The calibrator
    /// sets it to 0.8 s of the recording's frame rate (from its `ts`; 48 frames, 0.8 s at 60 Hz,
    /// without timestamps).
    pub window_frames: u64,
    pub min_target_spread_mm: f64,
    pub max_still_ratio: f64,
    /// A press needs this many samples and this range of outer-phalanx pitch (degrees).
    pub min_press_samples: usize,
    pub min_pitch_range_deg: f64,
    /// A press whose RMS residual exceeds this (mm) is rejected.
    pub max_press_rms_mm: f64,
    /// Pinch candidates: thumb and finger sphere centres closer than this (mm).
    pub max_pinch_distance_mm: f64,
    pub min_pinch_samples: usize,
    /// A fitted radius or offset is applied only if its standard deviation is at most this (mm).
    pub max_sd_mm: f64,
    /// Plausible ranges (mm): tip radius, and the offset's distance from the nominal one.
    pub radius_range_mm: (f64, f64),
    pub max_offset_change_mm: f64,
}

impl Default for ContactLimits {
    fn default() -> Self {
        ContactLimits {
            window_frames: 48,
            min_target_spread_mm: 15.0,
            max_still_ratio: 0.3,
            min_press_samples: 12,
            min_pitch_range_deg: 25.0,
            max_press_rms_mm: 1.5,
            max_pinch_distance_mm: 35.0,
            min_pinch_samples: 8,
            max_sd_mm: 0.5,
            radius_range_mm: (3.0, 16.0),
            max_offset_change_mm: 6.0,
        }
    }
}

/// One finger's press: n·M = intercept + s·(n·a).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressFit {
    pub finger: Finger,
    pub samples: usize,
    pub first_frame: u64,
    pub last_frame: u64,
    /// Range of the outer phalanx's pitch against the surface (degrees).
    pub pitch_range_deg: f64,
    /// s = r + o (mm) and its standard deviation.
    pub s_mm: f64,
    pub s_sd_mm: f64,
    /// d + r (mm) and its standard deviation.
    pub intercept_mm: f64,
    pub intercept_sd_mm: f64,
    pub rms_mm: f64,
}

/// One pinch: the distance of the two sphere centres, r_thumb + r_finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinchFit {
    pub finger: Finger,
    pub samples: usize,
    pub sum_mm: f64,
    pub sd_mm: f64,
}

/// What the step found for one finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipFit {
    pub finger: Finger,
    pub radius_mm: f64,
    pub radius_sd_mm: f64,
    pub offset_mm: f64,
    pub offset_sd_mm: f64,
    /// Whether it passed the checks and is in the profile (else the nominal offset and the
    /// finger's default radius stay).
    pub applied: bool,
}

/// The contact step's result.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactFit {
    pub first_frame: u64,
    pub last_frame: u64,
    /// The surface's unit normal (room coordinates, toward the hand).
    pub surface_normal: DVec3,
    pub presses: Vec<PressFit>,
    pub pinches: Vec<PinchFit>,
    /// Per finger with a press (interface order).
    pub tips: Vec<TipFit>,
    /// What could not be determined and what to repeat (empty when everything was applied).
    pub advice: Vec<String>,
}

/// What became of the optional contact step in a recording.
#[derive(Clone, Debug, PartialEq)]
pub enum ContactStep {
    /// No press in the recording: nominal offset and default radii.
    NotFound,
    /// Found and fitted (what was applied is in [`ContactFit::tips`]).
    Fitted(ContactFit),
    /// Found but nothing could be fitted: `message` says why and what to repeat.
    Rejected { first_frame: u64, message: String },
}

/// Samples of one marker: (frame number, position in target coordinates).
pub type Samples = [(u64, DVec3)];

fn pose_at(poses: &[(u64, RigidTransform)], frame: u64) -> Option<&RigidTransform> {
    poses.binary_search_by_key(&frame, |p| p.0).ok().map(|i| &poses[i].1)
}

fn spread(points: &[DVec3]) -> f64 {
    let mean = points.iter().sum::<DVec3>() / points.len() as f64;
    points.iter().map(|p| (*p - mean).length()).fold(0.0, f64::max)
}

/// Per sample of a marker (frame, stillness): the smallest ratio, over the windows of
/// [`ContactLimits::window_frames`] frames (from each sample on) that contain it and in which the
/// target's origin spreads at least `min_target_spread_mm` (largest distance from the window's
/// mean), of the marker's spread (room coordinates) to the target's. Infinite when no window moves
/// the target enough.
pub fn stillness(samples: &Samples, poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Vec<(u64, f64)> {
    let room: Vec<(u64, DVec3, DVec3)> =
        samples.iter().filter_map(|(n, p)| pose_at(poses, *n).map(|pose| (*n, pose.transform_point(*p), pose.translation))).collect();
    let mut ratio = vec![f64::INFINITY; room.len()];
    let (mut ms, mut ts) = (Vec::new(), Vec::new());
    let mut end = 0;
    for start in 0..room.len() {
        end = end.max(start);
        while end < room.len() && room[end].0 < room[start].0 + limits.window_frames.max(1) {
            end += 1;
        }
        if end - start < 3 {
            continue;
        }
        ms.clear();
        ts.clear();
        ms.extend(room[start..end].iter().map(|x| x.1));
        ts.extend(room[start..end].iter().map(|x| x.2));
        let st = spread(&ts);
        if st >= limits.min_target_spread_mm {
            let q = spread(&ms) / st;
            ratio[start..end].iter_mut().for_each(|r| *r = r.min(q));
        }
    }
    room.iter().zip(ratio).map(|(x, r)| (x.0, r)).collect()
}

/// The presses in a recording. At every frame the finger whose tip is stillest ([`stillness`],
/// at most `max_still_ratio`) is the one pressed (the pressed tip is the pivot the hand turns
/// about; the other tips, nearer to it than the target, move less than the target too, but more
/// than the pivot); per finger, its frames closer together than `window_frames` are joined into
/// runs, and the longest run is its press. (finger, first frame,
/// last frame) for runs holding at least `min_press_samples` samples during which the target
/// turns through at least `min_pitch_range_deg` (the rocking; a hand carried through the room
/// turns slowly). `samples` are indexed by
/// [`MarkerSite::index`].
pub fn find_presses(samples: &[Vec<(u64, DVec3)>; 6], fingers: &[Finger], poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Vec<(Finger, u64, u64)> {
    let still: Vec<Vec<(u64, f64)>> = fingers.iter().map(|f| stillness(&samples[f.tip_marker().index()], poses, limits)).collect();
    let nearest = |s: &[(u64, f64)], frame: u64| -> f64 {
        let i = s.partition_point(|x| x.0 < frame);
        let a = i.checked_sub(1).and_then(|k| s.get(k)).filter(|x| frame - x.0 <= 12).map(|x| x.1);
        let b = s.get(i).filter(|x| x.0 - frame <= 12).map(|x| x.1);
        match (a, b) {
            (Some(a), Some(b)) => a.min(b),
            (a, b) => a.or(b).unwrap_or(f64::INFINITY),
        }
    };
    // The stillest finger of every frame.
    let mut labelled: Vec<Vec<u64>> = vec![Vec::new(); fingers.len()];
    for &(frame, _) in poses {
        let best = still.iter().enumerate().map(|(k, s)| (k, nearest(s, frame))).min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((k, r)) = best
            && r <= limits.max_still_ratio
        {
            labelled[k].push(frame);
        }
    }
    let mut out = Vec::new();
    for (k, f) in fingers.iter().enumerate() {
        let frames = &labelled[k];
        let own = &still[k];
        if frames.is_empty() || own.len() < 2 {
            continue;
        }
        let join = limits.window_frames.max(1);
        let mut best: Option<(u64, u64)> = None;
        let mut start = frames[0];
        for (i, &fr) in frames.iter().enumerate() {
            let end_of_run = frames.get(i + 1).is_none_or(|next| next - fr > join);
            if end_of_run {
                if best.is_none_or(|(a, b)| fr - start > b - a) {
                    best = Some((start, fr));
                }
                if let Some(next) = frames.get(i + 1) {
                    start = *next;
                }
            }
        }
        if let Some((a, b)) = best
            && own.iter().filter(|x| x.0 >= a && x.0 <= b).count() >= limits.min_press_samples
            && rotation_range_deg(poses, a, b) >= limits.min_pitch_range_deg
        {
            out.push((*f, a, b));
        }
    }
    out
}

/// The largest angle (degrees) the target turns through between frames `a` and `b`, from its pose
/// at `a`.
fn rotation_range_deg(poses: &[(u64, RigidTransform)], a: u64, b: u64) -> f64 {
    let from = poses.partition_point(|p| p.0 < a);
    let Some(first) = poses.get(from) else { return 0.0 };
    poses[from..]
        .iter()
        .take_while(|p| p.0 <= b)
        .map(|p| {
            let rel = first.1.rotation.transpose() * p.1.rotation;
            ((rel.x_axis.x + rel.y_axis.y + rel.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
        })
        .fold(0.0, f64::max)
}

/// Where the contact step starts: the first frame of the earliest press, when at least two
/// fingers were pressed (the surface's normal needs two headings), else `None`.
/// `samples` are indexed by [`MarkerSite::index`].
pub fn find_contact_start(samples: &[Vec<(u64, DVec3)>; 6], fingers: &[Finger], poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Option<u64> {
    let presses = find_presses(samples, fingers, poses, limits);
    if presses.len() < 2 {
        return None;
    }
    presses.iter().map(|p| p.1).min()
}

/// (tip, nail) marker pairs at each nail sample's frame, the tip interpolated linearly (hand
/// coordinates) between samples at most 12 frames away: (frame, tip, nail).
fn thumb_pairs(tip: &Samples, nail: &Samples) -> Vec<(u64, DVec3, DVec3)> {
    nail.iter().filter_map(|(n, pn)| interpolate(tip, *n).map(|pt| (*n, pt, *pn))).collect()
}

/// A marker's position at `frame`, interpolated between its samples at most 12 frames away.
fn interpolate(s: &Samples, frame: u64) -> Option<DVec3> {
    let i = s.partition_point(|x| x.0 < frame);
    if let Some(x) = s.get(i)
        && x.0 == frame
    {
        return Some(x.1);
    }
    let (a, b) = (s.get(i.checked_sub(1)?)?, s.get(i)?);
    if frame - a.0 > 12 || b.0 - frame > 12 {
        return None;
    }
    let w = (frame - a.0) as f64 / (b.0 - a.0) as f64;
    Some(a.1.lerp(b.1, w))
}

/// One observation of a finger's marker and outer phalanx direction (hand coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipObservation {
    pub frame: u64,
    pub marker: DVec3,
    pub outer: DVec3,
}

/// The marker and outer-phalanx direction of a finger at each of its samples in `frames`
/// (hand coordinates; the profile's `frame` maps them from target coordinates): the thumb's from
/// its two markers ([`crate::thumb::ip_from_markers`]), a long finger's the line from its MCP to
/// its marker, because the step presses and pinches with the long finger straight (PIP and DIP
/// extended). For a straight finger that line is the outer phalanx whatever its proportions and
/// DIP law, where the `long_finger` inverse kinematics is at its worst: near d = 1 a marker noise
/// of 0.25 mm in the MCP distance bends its solution by several degrees, and only ever one way
/// (a marker beyond the straight distance is solved straight), which biases the slope s.
pub fn observations(profile: &HandProfile, finger: Finger, samples: &[Vec<(u64, DVec3)>; 6], frames: (u64, u64)) -> Vec<TipObservation> {
    let within = |n: u64| n >= frames.0 && n <= frames.1;
    let to_hand = |p: DVec3| profile.hand_in_target.inverse_transform_point(p);
    if finger == Finger::Thumb {
        let Some(t) = profile.thumb.as_ref() else { return Vec::new() };
        let tip: Vec<(u64, DVec3)> = samples[MarkerSite::ThumbTip.index()].iter().filter(|x| within(x.0)).map(|x| (x.0, to_hand(x.1))).collect();
        let nail: Vec<(u64, DVec3)> = samples[MarkerSite::ThumbNail.index()].iter().filter(|x| within(x.0)).map(|x| (x.0, to_hand(x.1))).collect();
        return thumb_pairs(&tip, &nail)
            .into_iter()
            .filter_map(|(n, pt, pn)| {
                let ip = crate::thumb::ip_from_markers(&t.geometry, pt, pn)?;
                Some(TipObservation { frame: n, marker: pt, outer: (pt - ip).try_normalize()? })
            })
            .collect();
    }
    let Some(f) = profile.long_finger(finger) else { return Vec::new() };
    samples[finger.tip_marker().index()]
        .iter()
        .filter(|x| within(x.0))
        .filter_map(|(n, p)| {
            let m = to_hand(*p);
            Some(TipObservation { frame: *n, marker: m, outer: (m - f.geometry.mcp).try_normalize()? })
        })
        .collect()
}

/// Per finger the line fit of n·M on n·a: (slope s, intercept, residual sum of squares, Sxx,
/// mean of x), or `None` when n·a does not vary.
fn press_line(n: DVec3, obs: &[TipObservation]) -> Option<(f64, f64, f64, f64, f64)> {
    let len = obs.len() as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for o in obs {
        mx += n.dot(o.outer);
        my += n.dot(o.marker);
    }
    mx /= len;
    my /= len;
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for o in obs {
        let (x, y) = (n.dot(o.outer) - mx, n.dot(o.marker) - my);
        sxx += x * x;
        sxy += x * y;
    }
    if !(sxx > 1e-9) {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss = obs.iter().map(|o| (n.dot(o.marker) - intercept - slope * n.dot(o.outer)).powi(2)).sum();
    Some((slope, intercept, rss, sxx, mx))
}

/// Fits the presses jointly: the surface normal n (room) and per finger s and the intercept of
/// n·M = intercept + s·(n·a). `presses` holds per finger its observations in ROOM coordinates.
///
/// n is the direction perpendicular to every finger's plane of outer-phalanx directions (a press
/// rocks its a in the plane spanned by its heading on the surface and n): the common
/// perpendicular of those planes' normals, signed so that n·a ≤ 0 (the finger points into the
/// surface). Presses along different headings are needed (the fingers of one hand pressed one
/// after the other naturally point differently; with one heading n is undetermined: `None` when
/// the common perpendicular's conditioning is below 0.01). The press residuals themselves hardly determine n: a tilt of n is absorbed almost
/// entirely by the per-finger intercepts and slopes (a Gauss–Newton refinement on them wandered
/// 5° from the truth on simulated hands where this start was within 0.1°). Given n each finger's
/// s and intercept are a line fit of n·M on n·a; samples more than max(1 mm, 4 × 1.4826 × MAD)
/// off their line (the step's edges, where the hand is lifted and moved) are dropped and the fit
/// repeated. Standard deviations from the line fits' residuals, n taken as known.
pub fn fit_presses(presses: &[(Finger, Vec<TipObservation>)]) -> Option<(DVec3, Vec<PressFit>)> {
    let mut kept: Vec<(Finger, Vec<TipObservation>)> = presses.to_vec();
    let mut result = fit_presses_once(&kept)?;
    for _ in 0..3 {
        let (n, fits) = &result;
        let mut dropped = 0;
        for ((_, obs), fit) in kept.iter_mut().zip(fits) {
            let res: Vec<f64> = obs.iter().map(|o| n.dot(o.marker) - fit.intercept_mm - fit.s_mm * n.dot(o.outer)).collect();
            let mut dev: Vec<f64> = res.iter().map(|r| r.abs()).collect();
            dev.sort_by(f64::total_cmp);
            let limit = (4.0 * 1.4826 * dev[dev.len() / 2]).max(1.0);
            let before = obs.len();
            let mut k = 0;
            obs.retain(|_| {
                k += 1;
                res[k - 1].abs() <= limit
            });
            dropped += before - obs.len();
        }
        if dropped == 0 {
            break;
        }
        result = fit_presses_once(&kept)?;
    }
    Some(result)
}

fn fit_presses_once(presses: &[(Finger, Vec<TipObservation>)]) -> Option<(DVec3, Vec<PressFit>)> {
    if presses.is_empty() || presses.iter().any(|(_, o)| o.len() < 3) {
        return None;
    }
    // Start: the common perpendicular of the a-planes' normals.
    let mut normals = Vec::new();
    for (_, obs) in presses {
        let mut m = DMat3::ZERO;
        for o in obs {
            m += DMat3::from_cols(o.outer * o.outer.x, o.outer * o.outer.y, o.outer * o.outer.z);
        }
        normals.push(fit::symmetric_eigen3(m).1.x_axis);
    }
    if normals.len() < 2 {
        return None;
    }
    let perp = fit::common_perpendicular(&normals).ok()?;
    // The rocking planes must not all be one plane (conditioning as for the hand's up vector).
    if !(perp.conditioning >= 0.01) {
        return None;
    }
    let mut n = perp.direction.normalize();
    let mean_na: f64 = presses.iter().flat_map(|(_, o)| o.iter().map(|x| n.dot(x.outer))).sum();
    if mean_na > 0.0 {
        n = -n;
    }
    let fits = presses
        .iter()
        .map(|(finger, obs)| {
            let (slope, intercept, rss, sxx, mx) = press_line(n, obs)?;
            let m = obs.len() as f64;
            let var = rss / (m - 2.0).max(1.0);
            let pitch: Vec<f64> = obs.iter().map(|o| (-n.dot(o.outer)).clamp(-1.0, 1.0).asin().to_degrees()).collect();
            let (lo, hi) = pitch.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(*p), b.max(*p)));
            Some(PressFit {
                finger: *finger,
                samples: obs.len(),
                first_frame: obs.first().map_or(0, |o| o.frame),
                last_frame: obs.last().map_or(0, |o| o.frame),
                pitch_range_deg: hi - lo,
                s_mm: slope,
                s_sd_mm: (var / sxx).sqrt(),
                intercept_mm: intercept,
                intercept_sd_mm: (var * (1.0 / m + mx * mx / sxx)).sqrt(),
                rms_mm: (rss / m).sqrt(),
            })
        })
        .collect::<Option<Vec<PressFit>>>()?;
    Some((n, fits))
}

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
    let inv = invert(ata)?;
    let x: Vec<f64> = (0..n).map(|i| (0..n).map(|j| inv[i][j] * atb[j]).sum()).collect();
    // Radii of fingers no pinch reaches through the thumb are still determined: r_f = b_f − d.
    Some((0..presses.len()).map(|k| (x[k + 1], inv[k + 1][k + 1].max(0.0).sqrt())).collect())
}

/// Inverse of a small symmetric positive-definite matrix (Gauss–Jordan, partial pivoting);
/// `None` when singular.
fn invert(mut a: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let scale = a.iter().map(|r| r.iter().fold(0.0f64, |m, v| m.max(v.abs()))).fold(0.0, f64::max);
    let mut inv: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect()).collect();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if !(a[pivot][col].abs() > 1e-10 * scale) {
            return None;
        }
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let p = a[col][col];
        for j in 0..n {
            a[col][j] /= p;
            inv[col][j] /= p;
        }
        for i in 0..n {
            if i != col {
                let f = a[i][col];
                if f != 0.0 {
                    for j in 0..n {
                        a[i][j] -= f * a[col][j];
                        inv[i][j] -= f * inv[col][j];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// The whole contact step on a calibration's samples (target coordinates, indexed by
/// [`MarkerSite::index`]) from frame `start` on, with the profile of the earlier steps and the
/// target poses (target → room) by frame.
pub fn calibrate_contact(profile: &HandProfile, nominal_offset: f64, samples: &[Vec<(u64, DVec3)>; 6], poses: &[(u64, RigidTransform)], start: u64, limits: &ContactLimits) -> ContactStep {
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
        return ContactStep::Rejected { first_frame: start, message: "no finger's press could be fitted: press each finger's pad on a table and rock it from flat to steep".into() };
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
    ContactStep::Fitted(ContactFit { first_frame: start, last_frame, surface_normal: normal, presses, pinches, tips, advice })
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

impl fmt::Display for ContactStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ContactStep::NotFound => writeln!(
                f,
                "    contact: not in the recording → nominal marker offset, default tip radii; to measure them, end the calibration by pressing each finger's pad (thumb too) on a table, rocking it from flat to steep, then pinching the thumb to each finger pad to pad"
            ),
            ContactStep::Rejected { first_frame, message } => writeln!(f, "    contact: from frame {first_frame}, not used: {message}"),
            ContactStep::Fitted(c) => {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigid::rotate_about;

    /// A press generated by hand: surface n·x = d, the finger's heading h, its pad rolling without
    /// slipping from `place` while its outer axis pitches 0 → 65°: C = place + r·n + r·θ·h,
    /// a = cos θ·h − sin θ·n, M = C + s·a.
    fn press(n: DVec3, d: f64, h: DVec3, place: DVec3, r: f64, s: f64) -> Vec<TipObservation> {
        (0..40)
            .map(|i| {
                let theta = (65.0 * i as f64 / 39.0f64).to_radians();
                let c = place + n * (d - n.dot(place)) + n * r + h * (r * theta);
                let a = h * theta.cos() - n * theta.sin();
                TipObservation { frame: i, marker: c + a * s, outer: a }
            })
            .collect()
    }

    /// Three fingers on a tilted surface along different headings: the normal, each s and each
    /// intercept d + r come back exactly.
    #[test]
    fn presses_give_the_normal_slopes_and_intercepts() {
        let n = DVec3::new(0.1, -0.05, 1.0).normalize();
        let d = 850.0;
        let h0 = n.any_orthonormal_vector();
        let cases = [(Finger::Thumb, 0.0, 10.0, 15.5), (Finger::Index, 30f64.to_radians(), 8.0, 14.2), (Finger::Ring, -40f64.to_radians(), 7.2, 12.9)];
        let presses: Vec<(Finger, Vec<TipObservation>)> = cases
            .iter()
            .enumerate()
            .map(|(k, &(f, turn, r, s))| (f, press(n, d, rotate_about(h0, n, turn), DVec3::new(10.0 * k as f64, -20.0, 0.0), r, s)))
            .collect();
        let (fitted, fits) = fit_presses(&presses).unwrap();
        assert!(fitted.angle_between(n) < 1e-9, "{fitted} vs {n}");
        for (fit, &(f, _, r, s)) in fits.iter().zip(&cases) {
            assert_eq!(fit.finger, f);
            assert!((fit.s_mm - s).abs() < 1e-6, "{fit:?}");
            assert!((fit.intercept_mm - (d + r)).abs() < 1e-6, "{fit:?}");
            assert!(fit.rms_mm < 1e-6 && (fit.pitch_range_deg - 65.0).abs() < 1e-6, "{fit:?}");
        }
        // One heading only: the surface's normal is not determined; one finger: neither.
        let same: Vec<(Finger, Vec<TipObservation>)> = cases.iter().map(|&(f, _, r, s)| (f, press(n, d, h0, DVec3::ZERO, r, s))).collect();
        assert!(fit_presses(&same).is_none());
        assert!(fit_presses(&presses[..1]).is_none());
    }

    fn press_fit(finger: Finger, intercept: f64) -> PressFit {
        PressFit { finger, samples: 40, first_frame: 0, last_frame: 1, pitch_range_deg: 60.0, s_mm: 14.0, s_sd_mm: 0.1, intercept_mm: intercept, intercept_sd_mm: 0.1, rms_mm: 0.2 }
    }

    /// Hand-computed: d = 850, r_thumb = 10, r_index = 8, r_little = 7 give intercepts 860, 858,
    /// 857 and the index pinch 18: every radius back, the little's through the thumb's.
    #[test]
    fn radii_from_intercepts_and_a_pinch() {
        let presses = [press_fit(Finger::Thumb, 860.0), press_fit(Finger::Index, 858.0), press_fit(Finger::Little, 857.0)];
        let pinch = PinchFit { finger: Finger::Index, samples: 30, sum_mm: 18.0, sd_mm: 0.1 };
        let r = solve_radii(&presses, &[pinch]).unwrap();
        for (got, want) in r.iter().zip([10.0, 8.0, 7.0]) {
            assert!((got.0 - want).abs() < 1e-9 && got.1 > 0.0 && got.1 < 0.5, "{r:?}");
        }
        // No pinch, or no thumb press: the radii cannot be told from the surface's height.
        assert!(solve_radii(&presses, &[]).is_none());
        assert!(solve_radii(&presses[1..], &[pinch]).is_none());
    }

    /// A pinch's plateau: the touching frames' distance, not the approach's.
    #[test]
    fn pinch_plateau_ignores_the_approach() {
        let mut d: Vec<f64> = (0..40).map(|i| 17.0 + 0.01 * (i % 5) as f64).collect();
        d.extend((0..10).map(|i| 20.0 + i as f64));
        let p = fit_pinch(Finger::Middle, &d, &ContactLimits::default()).unwrap();
        assert!((p.sum_mm - 17.02).abs() < 0.011, "{p:?}");
        assert_eq!(p.samples, 40);
        assert!(fit_pinch(Finger::Middle, &[f64::NAN; 20], &ContactLimits::default()).is_none());
    }

    /// Applying keeps distal + offset (the DIP-to-marker distance the sprawl measured) and sets
    /// offset and radius; a fit that was not applied changes nothing.
    #[test]
    fn apply_keeps_the_distal_plus_offset() {
        use crate::long_finger::LongFingerGeometry;
        use crate::profile::{FitQuality, LongFingerProfile};
        let g = LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, 1.0, [45.0, 28.0, 17.0], 6.0);
        let mut profile = HandProfile {
            name: "right".into(),
            side: crate::Side::Right,
            target: 0,
            hand_in_target: RigidTransform::new(DMat3::IDENTITY, DVec3::ZERO),
            coupling: crate::Coupling::Paper,
            long_fingers: vec![LongFingerProfile { finger: Finger::Index, geometry: g, tip_radius: 8.0, quality: FitQuality::default(), coupling: None }],
            thumb: None,
            up_conditioning: 0.1,
            zero_pose: None,
        };
        let tip = |applied| TipFit { finger: Finger::Index, radius_mm: 7.3, radius_sd_mm: 0.1, offset_mm: 4.6, offset_sd_mm: 0.1, applied };
        let fit = |applied| ContactFit { first_frame: 0, last_frame: 1, surface_normal: DVec3::Z, presses: vec![], pinches: vec![], tips: vec![tip(applied)], advice: vec![] };
        let before = profile.clone();
        fit(false).apply(&mut profile);
        assert_eq!(profile, before);
        fit(true).apply(&mut profile);
        let f = &profile.long_fingers[0];
        assert_eq!((f.geometry.tip_offset, f.tip_radius), (4.6, 7.3));
        assert!((f.geometry.lengths[2] - 18.4).abs() < 1e-12);
        assert!((f.geometry.straight_distance() - g.straight_distance()).abs() < 1e-12);
    }
}
