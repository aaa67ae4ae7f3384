//! The tip press: each straight finger's pad held on a flat surface while the hand tilts the finger
//! about it (slope s = r + o, intercept d + r).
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
//!   n·x = d, unknown), the finger straight, and the hand turned with it about the pad so that
//!   the finger tilts from lying flat to about 20°. C stays at height d + r_f:
//!   n·M = (d + r_f) + s_f·(n·a). Per finger the slope gives s_f, the intercept b_f = d + r_f;
//!   n comes from the axes the hand turns about ([`surface_normal_from_turns`]), else from the
//!   fingers' tilt planes ([`fit_presses`]).
//! - **Pinch** (thumb pad against a finger pad, tips touching): |C_thumb − C_f| = r_thumb + r_f
//!   ([`fit_pinches`]).
//! - Together ([`solve_radii`]): the intercepts give every r_f − r_thumb, the pinches r_thumb +
//!   r_f, so every r and o = s − r, by weighted least squares with their standard deviations.
//!
//! [`find_contact_start`] finds the step in a recording by itself: per finger, its tip marker
//! nearly still in ROOM coordinates while the hand target moves and turns, the finger straight,
//! is a press ([`press_frames`]); the step starts half a window before the earliest press (it
//! comes last in a calibration). [`calibrate_contact`] runs the whole step on the
//! samples from there on and [`ContactFit::apply`] changes the profile: `tip_offset` and
//! `tip_radius` per finger, the distal length changed by old − new offset so that distal + offset
//! (what the sprawl measured) stays.

use super::*;


/// Limits of the contact step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLimits {
    /// Press detection: per marker sample, over the window of this many frames centred on it, the
    /// hand target's origin must spread at least `min_target_spread_mm` (largest distance from
    /// the window's mean, room coordinates) and the marker at most `max_still_ratio` times as
    /// much: a finger end on one spot of the table while the hand tilts the finger about it. The
    /// calibrator sets it to 0.8 s of the recording's frame rate (from its `ts`; 48 frames, 0.8 s
    /// at 60 Hz, without timestamps).
    pub window_frames: u64,
    pub min_target_spread_mm: f64,
    pub max_still_ratio: f64,
    /// A press needs this many samples and this range of outer-phalanx tilt against the surface
    /// (degrees). The guide asks for 20°, but a finger whose marker ball would touch the table
    /// first stops short of it (sin tilt ≤ (r − ball) / (r + o): 11° for a 6.4 mm pad with a
    /// 2.75 mm ball 6.9 mm ahead of the finger end, less its 1–3° lying flat); below that the
    /// slope's standard deviation, not the range, says whether a press is good enough.
    pub min_press_samples: usize,
    pub min_pitch_range_deg: f64,
    /// A press whose RMS residual exceeds this (mm) is rejected.
    pub max_press_rms_mm: f64,
    /// A long finger's press sample whose marker lies more than this (mm) inside the finger's
    /// straight distance is bent at its middle or end joint and not used.
    pub max_press_bend_mm: f64,
    /// Pinch candidates: thumb and finger sphere centres closer than this (mm).
    pub max_pinch_distance_mm: f64,
    pub min_pinch_samples: usize,
    /// A pinching long finger bent further than this at its middle joint (PIP, degrees, from the
    /// calibrated chain) is not modelled: the pinch is refused.
    pub max_pinch_pip_deg: f64,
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
            min_target_spread_mm: 4.0,
            max_still_ratio: 0.3,
            min_press_samples: 12,
            min_pitch_range_deg: 6.0,
            max_press_rms_mm: 1.5,
            max_press_bend_mm: 1.5,
            max_pinch_distance_mm: 35.0,
            min_pinch_samples: 8,
            max_pinch_pip_deg: 30.0,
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
    /// Its standard deviation, the finger's modelled bend's included.
    pub sd_mm: f64,
    /// The long finger's PIP angle at the touch (degrees; 0 for a straight finger), from its
    /// calibrated chain.
    pub pip_deg: f64,
}

/// What the step found for one finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipFit {
    pub finger: Finger,
    pub radius_mm: f64,
    pub radius_sd_mm: f64,
    pub offset_mm: f64,
    pub offset_sd_mm: f64,
    /// The offset the step measured; `offset_mm` keeps the device's nominal value when the two
    /// are within two standard deviations of each other (the measurement does not tell them
    /// apart).
    pub measured_offset_mm: f64,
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
    pub advice: Vec<Advice>,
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

/// Per sample of a marker (frame, stillness): over the window of
/// [`ContactLimits::window_frames`] frames centred on the sample, the marker's spread (room
/// coordinates, largest distance from the window's mean) over the target origin's, when the
/// target spreads at least `min_target_spread_mm`; infinite when it does not (a hand at rest
/// says nothing about contact). Centred windows keep the lift-off between two presses out of
/// both: there the marker moves with the hand.
pub fn stillness(samples: &Samples, poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Vec<(u64, f64)> {
    let room: Vec<(u64, DVec3, DVec3)> =
        samples.iter().filter_map(|(n, p)| pose_at(poses, *n).map(|pose| (*n, pose.transform_point(*p), pose.translation))).collect();
    let half = limits.window_frames.max(2) / 2;
    let (mut lo, mut hi) = (0, 0);
    let (mut ms, mut ts) = (Vec::new(), Vec::new());
    room.iter()
        .map(|&(n, _, _)| {
            while room[lo].0 + half < n {
                lo += 1;
            }
            while hi < room.len() && room[hi].0 <= n + half {
                hi += 1;
            }
            if hi - lo < 3 {
                return (n, f64::INFINITY);
            }
            ms.clear();
            ts.clear();
            ms.extend(room[lo..hi].iter().map(|x| x.1));
            ts.extend(room[lo..hi].iter().map(|x| x.2));
            let st = spread(&ts);
            (n, if st >= limits.min_target_spread_mm { spread(&ms) / st } else { f64::INFINITY })
        })
        .collect()
}

/// How far (mm) inside its farthest distance from the target a pressed finger's marker may be:
/// a straight finger flexed at its knuckle to keep its pad on the table moves its marker by up
/// to about 17 mm relative to the target (the little finger, shortest and flexed most), a
/// curled one by several centimetres.
const STRAIGHT_REACH_MM: f64 = 25.0;

/// Per finger, the frames of its tip marker's press samples: [`stillness`] at most
/// `max_still_ratio`, not the thumb's while two long fingers are stiller nor a long finger's
/// while the thumb is twice as still (the one kind is off the table while the other presses), in
/// runs of at least 3 such samples in a row, the marker within 10 mm of its farthest distance
/// from the target (a straight finger), each run lasting a window or longer and the target turning by at least half of
/// `min_pitch_range_deg` during the run (a single still sample is a marker passing a turning
/// point, a hand carried through the room turns slowly). Each finger is judged by itself, so fingers
/// pressed together, repeated presses, presses a second apart and rests between them are all
/// found; a finger with fewer than `min_press_samples` such samples, or whose direction from the
/// target (room coordinates) turns through less than half of `min_pitch_range_deg` over them
/// (the finger is not tilted about its end), has none. `samples` are indexed by
/// [`MarkerSite::index`].
pub fn press_frames(samples: &[Vec<(u64, DVec3)>; 6], fingers: &[Finger], poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Vec<(Finger, Vec<u64>)> {
    let still: Vec<Vec<(u64, f64)>> = fingers.iter().map(|f| stillness(&samples[f.tip_marker().index()], poses, limits)).collect();
    // A finger's ratio near a frame (its samples at most 12 frames away).
    let nearest = |s: &[(u64, f64)], frame: u64| -> f64 {
        let i = s.partition_point(|x| x.0 < frame);
        let a = i.checked_sub(1).and_then(|k| s.get(k)).filter(|x| frame - x.0 <= 12).map(|x| x.1);
        let b = s.get(i).filter(|x| x.0 - frame <= 12).map(|x| x.1);
        a.into_iter().chain(b).fold(f64::INFINITY, f64::min)
    };
    let mut out = Vec::new();
    for (k, &f) in fingers.iter().enumerate() {
        let own = &samples[f.tip_marker().index()];
        // Pressed fingers are straight: the marker near its farthest from the target (the 98th
        // percentile of its distance over the samples), not curled toward the palm.
        let mut reach: Vec<f64> = own.iter().map(|x| x.1.length()).collect();
        reach.sort_by(f64::total_cmp);
        let Some(&far) = reach.get(reach.len() * 49 / 50) else { continue };
        let straight: Vec<bool> = own.iter().map(|x| x.1.length() >= far - STRAIGHT_REACH_MM).collect();
        let mut frames = Vec::new();
        let mut run: Vec<u64> = Vec::new();
        for (i, &(n, r)) in still[k].iter().chain(std::iter::once(&(u64::MAX, f64::INFINITY))).enumerate() {
            // The thumb is off the table while the long fingers press, and they are off it
            // while it presses: near the line the hand tilts about, an end that is not pressed
            // moves less than the target too, but more than the pressed ends. So a thumb sample
            // with two long fingers stiller, or a long finger's with the thumb twice as still,
            // is not a press.
            let others: Vec<f64> = fingers.iter().enumerate().filter(|(j, _)| *j != k).map(|(j, g)| (*g, nearest(&still[j], n))).filter(|(g, _)| (*g == Finger::Thumb) != (f == Finger::Thumb)).map(|(_, x)| x).collect();
            let beside = if f == Finger::Thumb { others.iter().filter(|x| **x < r).count() >= 2 } else { others.iter().any(|x| 2.0 * x < r) };
            if r <= limits.max_still_ratio && !beside && straight.get(i).copied().unwrap_or(false) {
                run.push(n);
            } else {
                // A run counts when the hand turns during it (it tilts the finger about its
                // end).
                if run.len() >= 3 && run[run.len() - 1] - run[0] >= limits.window_frames && turn_deg(poses, run[0], run[run.len() - 1]) >= PRESS_TURN_DEG {
                    frames.extend_from_slice(&run);
                }
                run.clear();
            }
        }
        if frames.len() < limits.min_press_samples {
            continue;
        }
        // How far the finger turns about its end: the direction from the target's origin to the
        // marker (room), its largest angle from the mean direction, twice.
        let dirs: Vec<DVec3> = frames
            .iter()
            .filter_map(|n| {
                let pose = pose_at(poses, *n)?;
                let m = own.binary_search_by_key(n, |x| x.0).ok().map(|i| own[i].1)?;
                (pose.transform_point(m) - pose.translation).try_normalize()
            })
            .collect();
        let Some(mean) = (dirs.iter().sum::<DVec3>()).try_normalize() else { continue };
        let turn = dirs.iter().map(|d| d.angle_between(mean).to_degrees()).fold(0.0, f64::max);
        if 2.0 * turn >= PRESS_TURN_DEG {
            out.push((f, frames));
        }
    }
    out
}

/// The largest angle (degrees) the target turns through between frames `a` and `b`, from its pose
/// at `a`.
pub(crate) fn turn_deg(poses: &[(u64, RigidTransform)], a: u64, b: u64) -> f64 {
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

/// The presses in a recording: (finger, first frame, last frame) of each finger's press
/// samples ([`press_frames`]).
pub fn find_presses(samples: &[Vec<(u64, DVec3)>; 6], fingers: &[Finger], poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Vec<(Finger, u64, u64)> {
    press_frames(samples, fingers, poses, limits).into_iter().filter_map(|(f, v)| Some((f, *v.first()?, *v.last()?))).collect()
}

/// Where the contact step starts: half a window before the first frame of the earliest press, when at least two
/// fingers were pressed (the surface's normal needs two headings), else `None`.
/// `samples` are indexed by [`MarkerSite::index`].
pub fn find_contact_start(samples: &[Vec<(u64, DVec3)>; 6], fingers: &[Finger], poses: &[(u64, RigidTransform)], limits: &ContactLimits) -> Option<u64> {
    let presses = find_presses(samples, fingers, poses, limits);
    if presses.len() < 2 {
        return None;
    }
    // A press's first samples are found only once the hand moves (centred windows): the step
    // starts half a window before them, so that no sample of it enters the earlier steps.
    presses.iter().map(|p| p.1.saturating_sub(limits.window_frames / 2)).min()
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
    fit_presses_on(presses, None)
}

/// The surface's normal (room) from how the hand turns during the presses: a hand that tilts
/// straight fingers about their pads, turning with them, turns about a line through the pads,
/// which lies in the surface, so every such turn's axis is perpendicular to the normal. Per
/// press (room observations of its finger, in frame order), the target's turn from each
/// observation to the one 0.2–0.5 s later (12–30 frames) counts when it exceeds 2° and the
/// finger's outer phalanx turned by the same angle within a quarter (the finger turned with the
/// hand, not the hand about a still finger), weighted by its angle squared; the normal is the
/// direction perpendicular to all those axes (the smallest eigenvector of Σ θ² w wᵀ, each press's
/// share scaled to unit trace so that every press counts alike). `None` (then [`fit_presses`]
/// takes the rocking planes) with fewer than 10 such turns, turns about one axis only (second
/// eigenvalue below 0.02 of the largest) or no clearly least turned-about direction (smallest
/// above 0.2 of the second).
pub fn surface_normal_from_turns(poses: &[(u64, RigidTransform)], presses: &[(Finger, Vec<TipObservation>)]) -> Option<DVec3> {
    let (m, turns) = turn_axes(poses, presses);
    if turns < 10 {
        return None;
    }
    let (values, vectors) = fit::symmetric_eigen3(m);
    // Two directions of turn axes at least (the long fingers' and the thumb's), and the normal
    // clearly the least turned-about direction.
    (values[1] >= 0.02 * values[2] && values[0] <= 0.2 * values[1]).then_some(vectors.x_axis.normalize())
}

/// Σ θ² w wᵀ of the hand's turns about its pressed fingers' pads, each press's share scaled to
/// unit trace, and the number of turns counted ([`surface_normal_from_turns`]).
fn turn_axes(poses: &[(u64, RigidTransform)], presses: &[(Finger, Vec<TipObservation>)]) -> (DMat3, usize) {
    let mut m = DMat3::ZERO;
    let mut turns = 0;
    for (_, obs) in presses {
        // Each press counts alike, however long: its axes' matrix scaled to unit trace.
        let mut mp = DMat3::ZERO;
        for (i, oa) in obs.iter().enumerate() {
            let Some(ob) = obs[i + 1..].iter().find(|o| o.frame >= oa.frame + 12) else { continue };
            if ob.frame > oa.frame + 30 {
                continue;
            }
            let (Some(pa), Some(pb)) = (pose_at(poses, oa.frame), pose_at(poses, ob.frame)) else { continue };
            let q = glam::DQuat::from_mat3(&(pb.rotation * pa.rotation.transpose())).normalize();
            let (axis, angle) = q.to_axis_angle();
            let angle = if angle > std::f64::consts::PI { std::f64::consts::TAU - angle } else { angle };
            let finger = oa.outer.angle_between(ob.outer);
            if angle.to_degrees() > 2.0 && axis.is_finite() && (finger - angle).abs() <= 0.25 * angle {
                mp += DMat3::from_cols(axis * axis.x, axis * axis.y, axis * axis.z) * (angle * angle);
                turns += 1;
            }
        }
        let trace = mp.x_axis.x + mp.y_axis.y + mp.z_axis.z;
        if trace > 0.0 {
            m += mp * (1.0 / trace);
        }
    }
    (m, turns)
}

/// How far (degrees) the hand turns during a run of still samples, and the finger's direction
/// from the target over a finger's press samples, for a press to be found.
const PRESS_TURN_DEG: f64 = 5.0;

/// Share of a press's observations (its least tilted) that stand for the finger lying flat.
const FLAT_SHARE: f64 = 0.1;

/// The surface's normal (room) from the hand's turns about the pads and from each press's
/// start, the finger lying flat on the table, and each such direction with its weight (1/its
/// kind's variance, rad⁻²).
///
/// The turns ([`surface_normal_from_turns`]) fix the normal only across the presses' headings:
/// a hand that tilts its fingers about the line of their pads turns about that line, which says
/// nothing about how the normal leans along the fingers; the thumb's press fixes that only as far
/// as its heading differs from the long fingers' (two presses in nearly one direction leave it
/// open). Along a press's heading the normal is told by where the tilt starts: the docs ask for
/// each press to start from the finger lying flat, so the least tilted tenth of a press's outer
/// axes (their mean direction; the tilt order from the turns' normal, which that lean does not
/// change, signed by the hand's back over the long fingers' press, `dorsal` in target
/// coordinates, the palm on the table) lies in the surface. So each press gives two directions
/// perpendicular to the normal: the main axis of its turns (the long fingers, pressed together
/// with one hand's turns, share one such axis's weight between them) and its flat start. Neither
/// kind is exact (a hand does not turn exactly about its pads' line; a finger lying flat is 1–3°
/// off the table, more for a finger flexed to reach it): each kind's variance is the weighted
/// mean square of its angles off perpendicular (at least 0.25°), each direction is weighted by
/// 1/its kind's variance, and the normal is the smallest eigenvector of Σ w v vᵀ, twice
/// reweighted (the first pass weighs every direction alike). `None` with fewer than 10 counted
/// turns or no clearly least direction (smallest eigenvalue above 0.2 of the second).
pub fn surface_normal_fit(poses: &[(u64, RigidTransform)], presses: &[(Finger, Vec<TipObservation>)], dorsal: DVec3) -> Option<(DVec3, Vec<(DVec3, f64)>)> {
    let first = first_normal(poses, presses, dorsal)?;
    let long = presses.iter().filter(|(f, _)| *f != Finger::Thumb).count().max(1) as f64;
    // (direction, share, is a turn axis)
    let mut dirs: Vec<(DVec3, f64, bool)> = Vec::new();
    for p in presses {
        let (m, turns) = turn_axes(poses, std::slice::from_ref(p));
        if turns > 0 {
            dirs.push((fit::symmetric_eigen3(m).1.z_axis.normalize(), if p.0 == Finger::Thumb { 1.0 } else { 1.0 / long }, true));
        }
        if let Some(flat) = flat_direction(&p.1, first) {
            dirs.push((flat, 1.0, false));
        }
    }
    let mut weights: Vec<f64> = dirs.iter().map(|d| d.1).collect();
    let mut n = first.0;
    for pass in 0..3 {
        let m = dirs.iter().zip(&weights).fold(DMat3::ZERO, |m, ((v, _, _), w)| m + DMat3::from_cols(*v * v.x, *v * v.y, *v * v.z) * *w);
        let (values, vectors) = fit::symmetric_eigen3(m);
        if !(values[0] <= 0.2 * values[1]) {
            return None;
        }
        n = vectors.x_axis.normalize();
        if pass == 2 {
            break;
        }
        let floor = 0.25f64.to_radians().powi(2);
        let variance = |kind: bool| {
            let (sum, share) = dirs.iter().filter(|d| d.2 == kind).fold((0.0, 0.0), |(s, t), (v, w, _)| (s + w * n.dot(*v).powi(2), t + w));
            if share > 0.0 { (sum / share).max(floor) } else { floor }
        };
        let (turn_var, flat_var) = (variance(true), variance(false));
        weights = dirs.iter().map(|(_, w, kind)| w / if *kind { turn_var } else { flat_var }).collect();
    }
    let n = if n.dot(first.1) < 0.0 { -n } else { n };
    Some((n, dirs.iter().zip(weights).map(|((v, _, _), w)| (*v, w)).collect()))
}

/// [`surface_normal_fit`]'s normal.
pub fn surface_normal(poses: &[(u64, RigidTransform)], presses: &[(Finger, Vec<TipObservation>)], dorsal: DVec3) -> Option<DVec3> {
    surface_normal_fit(poses, presses, dorsal).map(|x| x.0)
}

/// The normal's standard deviation (radians) as a tilt toward `t` (a unit direction
/// perpendicular to the normal), from [`surface_normal_fit`]'s weighted directions: 1/√(Σ w (t·v)²).
/// Infinite when they say nothing about that tilt.
pub fn normal_uncertainty(t: DVec3, directions: &[(DVec3, f64)]) -> f64 {
    let information: f64 = directions.iter().map(|(v, w)| w * t.dot(*v).powi(2)).sum();
    if information > 0.0 { 1.0 / information.sqrt() } else { f64::INFINITY }
}

/// The turns' normal signed by the hand's back over the long fingers' press, and that back
/// (summed, room coordinates).
fn first_normal(poses: &[(u64, RigidTransform)], presses: &[(Finger, Vec<TipObservation>)], dorsal: DVec3) -> Option<(DVec3, DVec3)> {
    let (m, turns) = turn_axes(poses, presses);
    if turns < 10 {
        return None;
    }
    let first = fit::symmetric_eigen3(m).1.x_axis.try_normalize()?;
    // Its sign from the long fingers' press, the palm on the table: the hand's back faces away
    // from it. (The fingers pointing into the surface, n·a ≤ 0, tells the sign only when the
    // turns' normal leans along the fingers by less than their tilt.)
    let up: DVec3 = presses.iter().filter(|(f, _)| *f != Finger::Thumb).flat_map(|(_, o)| o.iter().filter_map(|x| pose_at(poses, x.frame).map(|p| p.rotation * dorsal))).sum();
    let side = if up.length() > 0.0 { first.dot(up) } else { -presses.iter().flat_map(|(_, o)| o.iter().map(|x| first.dot(x.outer))).sum::<f64>() };
    let first = if side < 0.0 { -first } else { first };
    Some((first, if up.length() > 0.0 { up } else { first }))
}

/// The mean direction of the least tilted tenth of a press's outer axes (tilt order by `first`).
fn flat_direction(obs: &[TipObservation], (first, _): (DVec3, DVec3)) -> Option<DVec3> {
    if obs.len() < 3 {
        return None;
    }
    // The least tilted: the largest n·a (the finger points into the surface, n·a ≤ 0).
    let mut by_tilt: Vec<&TipObservation> = obs.iter().collect();
    by_tilt.sort_by(|a, b| first.dot(b.outer).total_cmp(&first.dot(a.outer)));
    let k = ((obs.len() as f64 * FLAT_SHARE).ceil() as usize).clamp(3, obs.len());
    by_tilt[..k].iter().map(|o| o.outer).sum::<DVec3>().try_normalize()
}


/// [`fit_presses`] with the surface's normal given (`Some`: only its sign is chosen here) or
/// from the rocking planes (`None`).
pub fn fit_presses_on(presses: &[(Finger, Vec<TipObservation>)], normal: Option<DVec3>) -> Option<(DVec3, Vec<PressFit>)> {
    let mut kept: Vec<(Finger, Vec<TipObservation>)> = presses.to_vec();
    let once = |kept: &[(Finger, Vec<TipObservation>)]| match normal {
        Some(n) => fit_press_lines(kept, n),
        None => fit_presses_once(kept),
    };
    let mut result = once(&kept)?;
    for _ in 0..3 {
        let (n, fits) = &result;
        let mut dropped = 0;
        for ((_, obs), fit) in kept.iter_mut().zip(fits) {
            let res: Vec<f64> = obs.iter().map(|o| n.dot(o.marker) - fit.intercept_mm - fit.s_mm * n.dot(o.outer)).collect();
            let mut dev: Vec<f64> = res.iter().map(|r| r.abs()).collect();
            dev.sort_by(f64::total_cmp);
            let limit = fit::mad_outlier_tolerance(dev[dev.len() / 2]);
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
        result = once(&kept)?;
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
    fit_press_lines(presses, perp.direction.normalize())
}

/// Per finger the line fit of n·M on n·a for a given normal (its sign chosen so that the fingers
/// point into the surface, n·a ≤ 0 on average).
pub(crate) fn fit_press_lines(presses: &[(Finger, Vec<TipObservation>)], n: DVec3) -> Option<(DVec3, Vec<PressFit>)> {
    if presses.is_empty() || presses.iter().any(|(_, o)| o.len() < 3) {
        return None;
    }
    let mut n = n;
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
