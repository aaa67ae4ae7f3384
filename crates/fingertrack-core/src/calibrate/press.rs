//! The tip press: each finger's pad pressed and rocked on a flat surface (slope s = r + o, intercept d + r).
//!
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

use super::*;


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

/// Samples of one marker: (frame number, position in target coordinates).
pub type Samples = [(u64, DVec3)];

pub(crate) fn pose_at(poses: &[(u64, RigidTransform)], frame: u64) -> Option<&RigidTransform> {
    poses.binary_search_by_key(&frame, |p| p.0).ok().map(|i| &poses[i].1)
}

pub(crate) fn spread(points: &[DVec3]) -> f64 {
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
pub(crate) fn rotation_range_deg(poses: &[(u64, RigidTransform)], a: u64, b: u64) -> f64 {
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
pub(crate) fn thumb_pairs(tip: &Samples, nail: &Samples) -> Vec<(u64, DVec3, DVec3)> {
    nail.iter().filter_map(|(n, pn)| interpolate(tip, *n).map(|pt| (*n, pt, *pn))).collect()
}

/// A marker's position at `frame`, interpolated between its samples at most 12 frames away.
pub(crate) fn interpolate(s: &Samples, frame: u64) -> Option<DVec3> {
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
pub(crate) fn press_line(n: DVec3, obs: &[TipObservation]) -> Option<(f64, f64, f64, f64, f64)> {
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

pub(crate) fn fit_presses_once(presses: &[(Finger, Vec<TipObservation>)]) -> Option<(DVec3, Vec<PressFit>)> {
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
