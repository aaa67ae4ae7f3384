//! Real recorded hand motion as a tracker session: a Leap Motion take (testdata/leap-motion,
//! one JSON object per frame) turned into the DTrack frames a finger tracker would have sent,
//! with the skeleton as ground truth and a profile made from that skeleton.
//!
//! ## What is real, what is made up
//! The motion and its timing are real (real finger speeds, real dropouts, two hands). The joints
//! are Leap's fitted skeleton; the target, the markers, the schedule and the noise are put on it
//! here:
//! - **Room**: Leap's frame (x right, y up, z toward the user, mm) is turned into a z-up room:
//!   room = (x, −z, y) + [`ROOM_ORIGIN_MM`] (a proper rotation).
//! - **Palm frame** of each hand and frame: origin the palm position, x along `direction`
//!   (made perpendicular to the normal), z = −`palm_normal` (dorsal), y = z × x.
//! - **Hand target** on the palm frame at [`MotionOptions::mounting`] (target → palm frame; by
//!   default 25 mm dorsal of the palm centre, 10 mm proximal, turned 15° about the palm normal).
//!   The target's reported pose gets the noise of [`MotionOptions::target_noise_mm`] and
//!   [`MotionOptions::target_noise_deg`].
//! - **Markers**: each tip marker `tip_offset_mm` ahead of the finger end along the outer
//!   phalanx (DIP → tip; the thumb's IP → tip), the thumb-nail marker `thumb_nail_mm` = (along
//!   the outer phalanx from the IP, above its axis on the nail side, the side `n × a` of the
//!   profile's thumb-plane normal `n`), lit by the schedule: frame counter `fr` lights
//!   `slots[(fr + slot_phase) mod len]`; Gaussian noise per axis.
//! - **Leap's thumb names** are shifted by one: its `mcp` is the thumb's CMC, `pip` the MCP, `dip`
//!   the IP.
//! - **Time**: each frame keeps its own time stamp (`ts` = [`TS_ORIGIN`] + seconds since the
//!   take's first frame). The nominal rate is 1 / the median frame interval; the frame counter
//!   advances by `max(1, round(Δt · rate))` from frame to frame, so a gap in the take shows as a
//!   jump of the counter (a real dropout), and a short interval as a step of one.
//! - **Hands**: the device file has one hand per side seen in the take, right first
//!   (name `"right"`, target 0) then left (`"left"`, target 1). A hand missing from a frame
//!   has neither target nor markers there and is left out of that frame's truth.
//! - **Profile** ([`skeleton_profile`]): from the skeleton's own bone lengths and joint positions,
//!   not from a calibration: in the palm frame, each MCP (thumb: CMC) at its mean position, the
//!   phalanx lengths their means, every long finger's `up` the palm's dorsal axis, its neutral
//!   direction the mean proximal direction, its DIP/PIP coupling the constant ratio that fits
//!   the skeleton best, the thumb's plane normal the mean bending normal. The hand coordinate
//!   system is the palm frame's axes at the index MCP. Figures made with it say so.
//! - **Truth**: the skeleton's joints (room coordinates), the same JSONL as `simulate` writes;
//!   angles are those of the skeleton measured in the profile's geometry (long fingers: MCP
//!   flexion and abduction against the profile's neutral, PIP and DIP; thumb: MCP and IP about
//!   the profile's plane normal); lengths the frame's own.

use crate::truth_angles;
use crate::rng::Rng;
use crate::simulate::{DEVICE_FILE, PointLabel, TRACKING_FILE, TRUTH_FILE, TS_ORIGIN, device_hand_toml_for};
use fingertrack_core::coupling::Coupling;
use fingertrack_core::long_finger::LongFingerGeometry;
use fingertrack_core::output::{FingerAngles, FingerLengths, FingerResult, FingerState, FrameResult, HandResult, ThumbDegrees, write_jsonl};
use fingertrack_core::profile::{FitQuality, HandProfile, LongFingerProfile, Profile, ThumbProfile};
use fingertrack_core::thumb::ThumbGeometry;
use fingertrack_core::{Finger, MarkerSite, RigidTransform, Side};
use fingertrack_dtrack::{Body, Frame, Marker, write_frame};
use glam::{DMat3, DQuat, DVec3};
use serde::Deserialize;
use std::path::Path;

/// Where Leap's origin (the device) lies in the room (mm): on a table 1 m above the floor.
pub const ROOM_ORIGIN_MM: [f64; 3] = [0.0, 0.0, 1000.0];

/// The file name of the profile [`write_motion_files`] writes.
pub const PROFILE_FILE: &str = "profile.toml";

/// One hand of one frame of a take, in Leap's coordinates (mm, y up).
#[derive(Clone, Debug, PartialEq)]
pub struct LeapHand {
    pub side: Side,
    pub palm_position: DVec3,
    pub palm_normal: DVec3,
    pub direction: DVec3,
    /// Per finger in [`Finger::ALL`] order, the four joints as Leap names them: `mcp`, `pip`,
    /// `dip`, `tip` (the thumb's: CMC, MCP, IP, tip).
    pub joints: [[DVec3; 4]; 5],
}

/// One frame of a take.
#[derive(Clone, Debug, PartialEq)]
pub struct LeapFrame {
    /// The device's time stamp (µs).
    pub t_us: i64,
    pub hands: Vec<LeapHand>,
}

#[derive(Deserialize)]
struct RawFrame {
    t_us: i64,
    hands: Vec<RawHand>,
}

#[derive(Deserialize)]
struct RawHand {
    side: String,
    palm_position: [f64; 3],
    palm_normal: [f64; 3],
    direction: [f64; 3],
    fingers: std::collections::HashMap<String, RawFinger>,
}

#[derive(Deserialize)]
struct RawFinger {
    mcp: [f64; 3],
    pip: [f64; 3],
    dip: [f64; 3],
    tip: [f64; 3],
}

/// Reads a take (one JSON object per line; blank lines skipped). An error names the line.
pub fn read_take(text: &str) -> Result<Vec<LeapFrame>, String> {
    let mut frames = Vec::new();
    for (k, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let raw: RawFrame = serde_json::from_str(line).map_err(|e| format!("line {}: {e}", k + 1))?;
        let mut hands = Vec::with_capacity(raw.hands.len());
        for h in raw.hands {
            let side = match h.side.as_str() {
                "right" => Side::Right,
                "left" => Side::Left,
                other => return Err(format!("line {}: side {other:?} is neither \"right\" nor \"left\"", k + 1)),
            };
            let mut joints = [[DVec3::ZERO; 4]; 5];
            for (f, name) in Finger::ALL.iter().zip(["thumb", "index", "middle", "ring", "little"]) {
                let j = h.fingers.get(name).ok_or_else(|| format!("line {}: hand without a {name}", k + 1))?;
                joints[f.index()] = [j.mcp, j.pip, j.dip, j.tip].map(DVec3::from_array);
            }
            let hand = LeapHand {
                side,
                palm_position: DVec3::from_array(h.palm_position),
                palm_normal: DVec3::from_array(h.palm_normal),
                direction: DVec3::from_array(h.direction),
                joints,
            };
            let finite = hand.palm_position.is_finite() && hand.palm_normal.is_finite() && hand.direction.is_finite() && hand.joints.iter().flatten().all(|p| p.is_finite());
            if !finite {
                return Err(format!("line {}: a coordinate is not a finite number", k + 1));
            }
            hands.push(hand);
        }
        if let Some(last) = frames.last().map(|f: &LeapFrame| f.t_us)
            && raw.t_us <= last
        {
            return Err(format!("line {}: time stamp {} µs is not after the previous frame's {last} µs", k + 1, raw.t_us));
        }
        frames.push(LeapFrame { t_us: raw.t_us, hands });
    }
    if frames.len() < 2 {
        return Err(format!("a take needs at least two frames, this one has {}", frames.len()));
    }
    Ok(frames)
}

/// Leap coordinates → room coordinates (a point).
pub fn leap_to_room(p: DVec3) -> DVec3 {
    leap_to_room_vector(p) + DVec3::from_array(ROOM_ORIGIN_MM)
}

/// Leap coordinates → room coordinates (a direction).
pub fn leap_to_room_vector(v: DVec3) -> DVec3 {
    DVec3::new(v.x, -v.z, v.y)
}

/// The palm frame of a hand (palm → room): origin the palm position, x the direction made
/// perpendicular to the normal, z = −normal (dorsal), y = z × x.
pub fn palm_frame(h: &LeapHand) -> RigidTransform {
    let z = -leap_to_room_vector(h.palm_normal).normalize();
    let d = leap_to_room_vector(h.direction);
    let x = (d - z * z.dot(d)).normalize();
    let y = z.cross(x);
    RigidTransform::new(DMat3::from_cols(x, y, z), leap_to_room(h.palm_position))
}

/// The nominal frame rate of a take (Hz): 1 / the median frame interval.
pub fn nominal_rate_hz(frames: &[LeapFrame]) -> f64 {
    let mut dts: Vec<i64> = frames.windows(2).map(|w| w[1].t_us - w[0].t_us).collect();
    dts.sort_unstable();
    let median = if dts.is_empty() { 0 } else { dts[dts.len() / 2] };
    if median > 0 { 1e6 / median as f64 } else { 0.0 }
}

/// The same motion with no gaps: frames at exactly the nominal rate from the first frame's time
/// to the last, each hand's palm and joints interpolated linearly between the two recorded
/// frames about that time (normal and direction renormalised). A hand is in a resampled frame
/// when both recorded frames have it.
pub fn resample_without_gaps(frames: &[LeapFrame], rate_hz: f64) -> Vec<LeapFrame> {
    let mut out = Vec::new();
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else { return out };
    if !rate_hz.is_finite() || rate_hz <= 0.0 {
        return out;
    }
    let mut i = 0;
    for k in 0u64.. {
        let t = first.t_us as f64 + k as f64 * 1e6 / rate_hz;
        if t > last.t_us as f64 {
            break;
        }
        while i + 2 < frames.len() && frames[i + 1].t_us as f64 <= t {
            i += 1;
        }
        let (a, b) = (&frames[i], &frames[(i + 1).min(frames.len() - 1)]);
        let span = (b.t_us - a.t_us) as f64;
        let w = if span > 0.0 { ((t - a.t_us as f64) / span).clamp(0.0, 1.0) } else { 0.0 };
        let lerp = |p: DVec3, q: DVec3| p + (q - p) * w;
        let hands = a
            .hands
            .iter()
            .filter_map(|ha| {
                let hb = b.hands.iter().find(|h| h.side == ha.side)?;
                let mut joints = ha.joints;
                for (jf, jb) in joints.iter_mut().zip(&hb.joints) {
                    for (j, q) in jf.iter_mut().zip(jb) {
                        *j = lerp(*j, *q);
                    }
                }
                Some(LeapHand {
                    side: ha.side,
                    palm_position: lerp(ha.palm_position, hb.palm_position),
                    palm_normal: lerp(ha.palm_normal, hb.palm_normal).normalize(),
                    direction: lerp(ha.direction, hb.direction).normalize(),
                    joints,
                })
            })
            .collect();
        out.push(LeapFrame { t_us: t.round() as i64, hands });
    }
    out
}

/// How a take is turned into a session.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionOptions {
    pub seed: u64,
    /// The time-division schedule: frame `fr n` lights `slots[(n + slot_phase) mod len]`.
    pub slots: Vec<Vec<MarkerSite>>,
    pub slot_phase: u64,
    /// Per-axis Gaussian noise of each reported marker position (mm).
    pub marker_noise_mm: f64,
    /// Per-axis Gaussian noise of the reported target position (mm).
    pub target_noise_mm: f64,
    /// RMS angle of the random rotation applied to the reported target rotation (degrees).
    pub target_noise_deg: f64,
    /// Tip marker centre ahead of the finger end along the outer phalanx (mm).
    pub tip_offset_mm: f64,
    /// Thumb nail marker: along the outer phalanx from the IP, above its axis (mm).
    pub thumb_nail_mm: [f64; 2],
    /// The hand target in the palm frame (target → palm).
    pub mounting: RigidTransform,
    /// Frame counter of the first frame.
    pub first_frame: u64,
}

impl Default for MotionOptions {
    /// The simulator's defaults (one marker per slot, 0.25 mm marker noise, 0.1 mm and 0.03° of
    /// target noise, 6 mm tip offset, nail marker at (10, 7) mm) and the default mounting.
    fn default() -> Self {
        MotionOptions {
            seed: 1,
            slots: MarkerSite::ALL.iter().map(|m| vec![*m]).collect(),
            slot_phase: 0,
            marker_noise_mm: 0.25,
            target_noise_mm: 0.1,
            target_noise_deg: 0.03,
            tip_offset_mm: 6.0,
            thumb_nail_mm: [10.0, 7.0],
            mounting: default_mounting(),
            first_frame: 1000,
        }
    }
}

impl MotionOptions {
    /// No noise at all.
    pub fn noiseless(mut self) -> Self {
        self.marker_noise_mm = 0.0;
        self.target_noise_mm = 0.0;
        self.target_noise_deg = 0.0;
        self
    }
}

/// The default target mounting (target → palm frame): 25 mm dorsal of the palm centre, 10 mm
/// proximal, turned 15° about the palm's normal.
pub fn default_mounting() -> RigidTransform {
    RigidTransform::new(DMat3::from_rotation_z(15f64.to_radians()), DVec3::new(-10.0, 0.0, 25.0))
}

/// A take turned into a session.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionSession {
    /// The DTrack frames, one per frame of the take.
    pub tracking: Vec<Frame>,
    /// Per frame, the true label of each entry of its `3d` list.
    pub labels: Vec<Vec<PointLabel>>,
    /// Per frame, the skeleton (room coordinates; hands in device order, `id` = device index).
    pub truth: Vec<FrameResult>,
    /// The device file (docs/device.md).
    pub device_toml: String,
    /// The profile made from the skeleton ([`skeleton_profile`]).
    pub profile: Profile,
    /// The sides in device order.
    pub sides: Vec<Side>,
    /// The nominal frame rate (Hz) the frame counter counts at.
    pub rate_hz: f64,
    /// Frame-to-frame steps of the counter by more than one (gaps of the take).
    pub gaps: usize,
    /// The longest frame interval of the take (s).
    pub longest_interval_s: f64,
}

/// The device hand of each side present in the take, in device order (right, then left).
fn sides_of(frames: &[LeapFrame]) -> Vec<Side> {
    [Side::Right, Side::Left].into_iter().filter(|s| frames.iter().any(|f| f.hands.iter().any(|h| h.side == *s))).collect()
}

/// The first hand of a side in a frame.
fn hand_of(frame: &LeapFrame, side: Side) -> Option<&LeapHand> {
    frame.hands.iter().find(|h| h.side == side)
}

/// Turns a take into a session (see the module's description).
pub fn convert(frames: &[LeapFrame], o: &MotionOptions) -> Result<MotionSession, String> {
    if frames.len() < 2 {
        return Err("a take needs at least two frames".into());
    }
    if o.slots.is_empty() {
        return Err("the schedule needs at least one slot".into());
    }
    for (what, v) in [("marker noise", o.marker_noise_mm), ("target noise", o.target_noise_mm), ("target rotation noise", o.target_noise_deg), ("tip offset", o.tip_offset_mm)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("{what} must be a finite number ≥ 0, not {v}"));
        }
    }
    let rate_hz = nominal_rate_hz(frames);
    if !rate_hz.is_finite() || rate_hz <= 0.0 {
        return Err("the take's frame interval is not positive".into());
    }
    let sides = sides_of(frames);
    if sides.is_empty() {
        return Err("the take has no hand in any frame".into());
    }
    let mut hand_profiles = Vec::with_capacity(sides.len());
    let mut device_toml = String::from("# Written by fingertrack-sim from a recorded take.\n");
    for (k, side) in sides.iter().enumerate() {
        let p = skeleton_profile(frames, *side, k as u32, o)?;
        device_hand_toml_for(&mut device_toml, &p.name, *side, k as u32, &Finger::ALL, o.tip_offset_mm, o.thumb_nail_mm, &o.slots, o.slot_phase);
        hand_profiles.push(p);
    }
    let mut noise = Rng::stream(o.seed, 5);
    let mut order = Rng::stream(o.seed, 6);
    let mut next_id: u32 = 1;
    let mut session = MotionSession {
        tracking: Vec::with_capacity(frames.len()),
        labels: Vec::with_capacity(frames.len()),
        truth: Vec::with_capacity(frames.len()),
        device_toml,
        profile: Profile { hands: Vec::new() },
        sides: sides.clone(),
        rate_hz,
        gaps: 0,
        longest_interval_s: 0.0,
    };
    let t0 = frames[0].t_us;
    let mut fr = o.first_frame;
    let mut lit: Vec<(PointLabel, DVec3)> = Vec::new();
    for (i, frame) in frames.iter().enumerate() {
        if i > 0 {
            let dt = (frame.t_us - frames[i - 1].t_us) as f64 / 1e6;
            let step = ((dt * rate_hz).round() as u64).max(1);
            if step > 1 {
                session.gaps += 1;
            }
            session.longest_interval_s = session.longest_interval_s.max(dt);
            fr += step;
        }
        let slot = &o.slots[(fr.wrapping_add(o.slot_phase) % o.slots.len() as u64) as usize];
        let mut bodies = Vec::new();
        let mut hands = Vec::new();
        for (k, (side, profile)) in sides.iter().zip(&hand_profiles).enumerate() {
            let Some(h) = hand_of(frame, *side) else { continue };
            let palm = palm_frame(h);
            let target = palm.compose(&o.mounting);
            let hand_pose = target.compose(&profile.hand_in_target);
            let sk = skeleton_room(h);
            let markers = marker_positions(&sk, profile, &hand_pose, o);
            for m in slot {
                let p = markers[m.index()] + noise.gauss_vec(o.marker_noise_mm);
                lit.push((PointLabel::Marker { hand: k, name: *m }, p));
            }
            let position = target.translation + noise.gauss_vec(o.target_noise_mm);
            let omega = noise.gauss_vec(o.target_noise_deg.to_radians() / 3f64.sqrt());
            let rotation = DMat3::from_quat(DQuat::from_scaled_axis(omega)) * target.rotation;
            bodies.push(Body { id: k as u32, quality: 1.0, position: position.to_array(), rotation: rotation.to_cols_array() });
            hands.push(truth_hand(&sk, profile, k, &hand_pose));
        }
        order.shuffle(&mut lit);
        let mut labels = Vec::with_capacity(lit.len());
        let mut markers = Vec::with_capacity(lit.len());
        for (label, p) in lit.drain(..) {
            labels.push(label);
            markers.push(Marker { id: next_id, quality: 1.0, position: p.to_array() });
            next_id = next_id.wrapping_add(1).max(1);
        }
        let ts = Some(TS_ORIGIN + (frame.t_us - t0) as f64 / 1e6);
        session.tracking.push(Frame { number: fr, ts, ts2: None, bodies_calibrated: Some(sides.len() as u32), bodies, markers });
        session.labels.push(labels);
        session.truth.push(FrameResult { frame: fr, ts, hands });
    }
    session.profile.hands = hand_profiles;
    Ok(session)
}

/// A hand's skeleton in room coordinates, [`Finger::ALL`] order, root to tip.
fn skeleton_room(h: &LeapHand) -> [[DVec3; 4]; 5] {
    h.joints.map(|f| f.map(leap_to_room))
}

/// Every marker's true position (room), in [`MarkerSite::ALL`] order.
fn marker_positions(sk: &[[DVec3; 4]; 5], profile: &HandProfile, hand_pose: &RigidTransform, o: &MotionOptions) -> [DVec3; 6] {
    let mut m = [DVec3::ZERO; 6];
    for f in Finger::ALL {
        let [_, _, dip, tip] = sk[f.index()];
        let a = (tip - dip).normalize_or_zero();
        m[f.tip_marker().index()] = tip + a * o.tip_offset_mm;
        if f == Finger::Thumb {
            let n = hand_pose.transform_vector(profile.thumb.map(|t| t.geometry.plane_normal).unwrap_or(DVec3::Z));
            let v = n.cross(a).normalize_or_zero();
            m[MarkerSite::ThumbNail.index()] = dip + a * o.thumb_nail_mm[0] + v * o.thumb_nail_mm[1];
        }
    }
    m
}

/// Angle θ of a bone direction in a long finger's bending plane (flexion positive, away from up).
fn plane_angle(g: &LongFingerGeometry, e1: DVec3, b: DVec3) -> f64 {
    (-b.dot(g.up)).atan2(b.dot(e1))
}

/// A long finger's angles (radians) in the profile's geometry from its joints (hand coordinates):
/// MCP flexion, MCP abduction, PIP, DIP.
pub fn long_angles(g: &LongFingerGeometry, j: &[DVec3; 4]) -> [f64; 4] {
    let [p, m, d] = [j[1] - j[0], j[2] - j[1], j[3] - j[2]];
    let abduction = p.dot(g.thumbward).atan2(p.dot(g.neutral));
    let e1 = g.forward_direction(abduction);
    let [tp, tm, td] = [p, m, d].map(|b| plane_angle(g, e1, b));
    [tp, abduction, tm - tp, td - tm]
}

/// Signed flexion from `from` to `to` about −n (positive toward the palm, the thumb's convention).
fn thumb_flexion(from: DVec3, to: DVec3, n: DVec3) -> f64 {
    (-n).dot(from.cross(to)).atan2(from.dot(to))
}

fn truth_hand(sk: &[[DVec3; 4]; 5], profile: &HandProfile, index: usize, hand_pose: &RigidTransform) -> HandResult {
    let mut fingers = Vec::with_capacity(5);
    for f in Finger::ALL {
        let joints = sk[f.index()];
        let jh = joints.map(|p| hand_pose.inverse_transform_point(p));
        let lengths = [(jh[1] - jh[0]).length(), (jh[2] - jh[1]).length(), (jh[3] - jh[2]).length()];
        let a = (jh[3] - jh[2]).normalize_or_zero();
        let anatomical_deg = match f {
            Finger::Thumb => FingerAngles::Thumb(truth_angles::thumb(-profile.thumb.map(|t| t.geometry.plane_normal).unwrap_or(DVec3::Z), &jh).into()),
            _ => {
                let n = profile.long_finger(f).expect("every long finger is in the skeleton profile").geometry.neutral;
                FingerAngles::LongFinger(truth_angles::long_finger(profile.side, DVec3::new(n.x, n.y, 0.0), -DVec3::Z, &jh).into())
            }
        };
        let (angles_deg, palmar) = if f == Finger::Thumb {
            let n = profile.thumb.map(|t| t.geometry.plane_normal).unwrap_or(DVec3::Z);
            let [mc, pp] = [jh[1] - jh[0], jh[2] - jh[1]];
            let angles = FingerAngles::Thumb(ThumbDegrees { mcp: thumb_flexion(mc, pp, n).to_degrees(), ip: thumb_flexion(pp, a, n).to_degrees() });
            (angles, -n.cross(a).normalize_or_zero())
        } else {
            let g = &profile.long_finger(f).expect("every long finger is in the skeleton profile").geometry;
            let up_off = g.up - a * g.up.dot(a);
            (FingerAngles::LongFinger(long_angles(g, &jh).map(f64::to_degrees).into()), -up_off.normalize_or_zero())
        };
        fingers.push(FingerResult {
            finger: f,
            state: FingerState::Measured,
            has_joints: true,
            joints,
            angles_deg,
            anatomical_deg,
            lengths: FingerLengths::root_to_tip(f, lengths),
            confidence: 1.0,
            outer_frame: DMat3::from_cols(a, palmar.cross(a), palmar),
            tip_hand: jh[3],
            tip_radius: f.default_tip_radius_mm(),
        });
    }
    HandResult { name: profile.name.clone(), side: profile.side, id: index as u32, tracked: true, hand_pose: *hand_pose, fingers, angles_zero: profile.angles_zero() }
}

/// The profile of one side's hand from the skeleton's own bone lengths and joint positions (see
/// the module's description): no calibration is involved. `target` is the hand target's id.
pub fn skeleton_profile(frames: &[LeapFrame], side: Side, target: u32, o: &MotionOptions) -> Result<HandProfile, String> {
    // Joints in the palm frame, per frame the hand is in.
    let palm_joints: Vec<[[DVec3; 4]; 5]> = frames
        .iter()
        .filter_map(|f| hand_of(f, side))
        .map(|h| {
            let palm = palm_frame(h);
            skeleton_room(h).map(|f| f.map(|p| palm.inverse_transform_point(p)))
        })
        .collect();
    let n = palm_joints.len();
    if n == 0 {
        return Err(format!("no {} hand in the take", side.name()));
    }
    let mean = |f: usize, j: usize| palm_joints.iter().map(|s| s[f][j]).sum::<DVec3>() / n as f64;
    let scatter = |f: usize, j: usize, c: DVec3| (palm_joints.iter().map(|s| (s[f][j] - c).length_squared()).sum::<f64>() / n as f64).sqrt();
    let mean_length = |f: usize, b: usize| palm_joints.iter().map(|s| (s[f][b + 1] - s[f][b]).length()).sum::<f64>() / n as f64;
    // The hand coordinate system: the palm frame's axes at the index MCP (hand → palm).
    let origin = mean(Finger::Index.index(), 0);
    let hand_in_palm = RigidTransform::new(DMat3::IDENTITY, origin);
    let to_hand = |p: DVec3| p - origin;
    let sign = if side == Side::Right { 1.0 } else { -1.0 };
    let mut long_fingers = Vec::with_capacity(4);
    let (mut num_all, mut den_all) = (0.0, 0.0);
    for f in Finger::LONG {
        let fi = f.index();
        let mcp = mean(fi, 0);
        let proximal: DVec3 = palm_joints.iter().map(|s| (s[fi][1] - s[fi][0]).normalize_or_zero()).sum();
        let neutral = DVec3::new(proximal.x, proximal.y, 0.0);
        if !neutral.is_finite() || neutral.length() <= 0.0 {
            return Err(format!("the {} {} finger has no direction", side.name(), f.name()));
        }
        let lengths = [0, 1, 2].map(|b| mean_length(fi, b));
        let geometry = LongFingerGeometry::new(to_hand(mcp), DVec3::Z, neutral, sign, lengths, o.tip_offset_mm);
        // DIP/PIP as one constant ratio, least squares over the frames with a bent DIP.
        let (mut num, mut den) = (0.0, 0.0);
        for s in &palm_joints {
            let jh = s[fi].map(to_hand);
            let [_, _, pip, dip] = long_angles(&geometry, &jh);
            if dip.to_degrees() > 5.0 {
                num += pip * dip;
                den += dip * dip;
            }
        }
        num_all += num;
        den_all += den;
        let coupling = (den > 0.0 && num > 0.0).then(|| Coupling::Constant { ratio: num / den });
        let quality = FitQuality { samples: n, arc_deg: 0.0, rms_mm: scatter(fi, 0, mcp) };
        long_fingers.push(LongFingerProfile { finger: f, geometry, tip_radius: f.default_tip_radius_mm(), quality, coupling });
    }
    let ti = Finger::Thumb.index();
    let cmc = mean(ti, 0);
    let bend: DVec3 = palm_joints.iter().map(|s| (s[ti][2] - s[ti][1]).cross(s[ti][1] - s[ti][0]) + (s[ti][3] - s[ti][2]).cross(s[ti][2] - s[ti][1])).sum();
    let plane_normal = bend.try_normalize().ok_or_else(|| format!("the {} thumb never bends: its plane is undefined", side.name()))?;
    let thumb = ThumbProfile {
        geometry: ThumbGeometry {
            cmc: to_hand(cmc),
            lengths: [0, 1, 2].map(|b| mean_length(ti, b)),
            tip_offset: o.tip_offset_mm,
            nail: o.thumb_nail_mm,
            plane_normal,
            ip_twist: 0.0,
        },
        tip_radius: Finger::Thumb.default_tip_radius_mm(),
        quality: FitQuality { samples: n, arc_deg: 0.0, rms_mm: scatter(ti, 0, cmc) },
    };
    let coupling = if den_all > 0.0 && num_all > 0.0 { Coupling::Constant { ratio: num_all / den_all } } else { Coupling::Paper };
    Ok(HandProfile {
        name: side.name().to_string(),
        side,
        target,
        hand_in_target: o.mounting.inverse().compose(&hand_in_palm),
        coupling,
        long_fingers,
        thumb: Some(thumb),
        up_conditioning: 1.0,
        zero_pose: None,
    })
}

/// Writes `track.dtrack`, `device.toml`, `truth.jsonl` and `profile.toml` into `dir`, creating
/// it if missing.
pub fn write_motion_files(s: &MotionSession, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut buf = Vec::with_capacity(256 * s.tracking.len());
    for f in &s.tracking {
        write_frame(&mut buf, f);
    }
    std::fs::write(dir.join(TRACKING_FILE), &buf)?;
    std::fs::write(dir.join(DEVICE_FILE), &s.device_toml)?;
    buf.clear();
    for r in &s.truth {
        write_jsonl(&mut buf, r);
    }
    std::fs::write(dir.join(TRUTH_FILE), &buf)?;
    let mut profile = String::from(
        "# Made by fingertrack-sim from the skeleton of a recorded take (its own bone lengths and\n# joint positions), not by a calibration.\n",
    );
    profile.push_str(&s.profile.to_toml_string());
    std::fs::write(dir.join(PROFILE_FILE), profile)?;
    Ok(())
}
