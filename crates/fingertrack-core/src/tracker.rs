//! The per-frame tracker: identify → solve, for every hand of a device.
//!
//! [`Tracker`] holds the immutable calibrated profiles and the per-frame tracking state (last
//! markers, last bending planes), the way Pinocchio separates `Model` from `Data`. Each call to
//! [`Tracker::process`] takes one parsed DTrack frame and fills a reused [`FrameResult`].
//!
//! Identification (this version): the time slot of the frame tells which markers can be lit;
//! the frame's points, in each hand's coordinates, are assigned jointly to the lit markers of all
//! hands by minimum total squared distance to each marker's last position (or, before a marker was
//! ever seen, to its finger's flexion plane / the thumb's reach), with a gate and anatomical reach
//! limits. Points no marker takes are counted as ghosts. A finger whose marker is not in the
//! current frame is solved from its most recent marker (state `predicted`) — holding the last
//! marker; a motion model comes with the prediction work.

use crate::anatomy::{Finger, MarkerName};
use crate::assign::Assigner;
use crate::coupling::Coupling;
use crate::device::{DeviceConfig, HandDevice};
use crate::long_finger::{self, LongFingerState};
use crate::output::{FingerResult, FingerState, FrameResult, HandResult};
use crate::profile::{HandProfile, Profile};
use crate::rigid::Rigid;
use crate::thumb::{self, ThumbState};
use fingertrack_dtrack::Frame;
use glam::{DMat3, DVec3};
use std::fmt;

/// Settings of the tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerSettings {
    /// Largest distance (mm) between a point and a marker's last position for them to be matched.
    pub gate_mm: f64,
    /// Slack (mm) beyond a finger's straight reach for a point to still be that finger's marker.
    pub reach_slack_mm: f64,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        TrackerSettings { gate_mm: 60.0, reach_slack_mm: 15.0 }
    }
}

/// Counters of a tracking run, for the end summary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackStats {
    pub frames: u64,
    /// Frames in which a hand's target was missing, not tracked (quality < 0) or invalid, summed over hands.
    pub target_missing: u64,
    /// Targets whose rotation was not a rotation matrix (counted in `target_missing` too).
    pub target_invalid: u64,
    /// Marker observations given to a finger.
    pub identified: u64,
    /// Points that no lit marker took (reflections, other objects, unknown markers).
    pub ghosts: u64,
    /// Points with NaN or infinite coordinates (dropped).
    pub non_finite_points: u64,
    /// Frames in which a finger's inverse kinematics failed (impossible geometry); the finger kept its last estimate.
    pub ik_failures: u64,
    /// Per finger (interface order): frames measured, predicted, lost, summed over hands.
    pub measured: [u64; 5],
    pub predicted: [u64; 5],
    pub lost: [u64; 5],
}

impl fmt::Display for TrackStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} frames; target missing {} (invalid {}); {} markers identified, {} ghost points, {} non-finite points, {} IK failures",
            self.frames, self.target_missing, self.target_invalid, self.identified, self.ghosts, self.non_finite_points, self.ik_failures
        )?;
        write!(f, "  finger    measured  predicted       lost")?;
        for finger in Finger::ALL {
            let i = finger.index();
            if self.measured[i] + self.predicted[i] + self.lost[i] > 0 {
                write!(f, "\n  {:<8} {:>9} {:>10} {:>10}", finger.name(), self.measured[i], self.predicted[i], self.lost[i])?;
            }
        }
        Ok(())
    }
}

/// A device/profile pair that cannot track.
#[derive(Clone, Debug, PartialEq)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SetupError {}

#[derive(Clone, Copy, Debug, Default)]
struct MarkerMemory {
    /// Last seen position in hand coordinates.
    last: Option<DVec3>,
}

#[derive(Clone, Debug)]
struct HandTracker {
    device: HandDevice,
    profile: HandProfile,
    /// Which long-finger profile each long finger uses (index into profile.long_fingers).
    long_index: [Option<usize>; 4],
    markers: [MarkerMemory; 6],
    long_state: [LongFingerState; 4],
    thumb_state: ThumbState,
    /// The last frame's solution per finger, reused when IK fails.
    last_result: [Option<FingerResult>; 5],
    /// This frame: target → room and hand → room.
    target_pose: Option<Rigid>,
    hand_pose: Rigid,
    seen_this_frame: [bool; 6],
}

/// The tracker for all hands of a device.
#[derive(Clone, Debug)]
pub struct Tracker {
    hands: Vec<HandTracker>,
    settings: TrackerSettings,
    stats: TrackStats,
    assigner: Assigner,
    /// (hand, marker) rows lit this frame.
    rows: Vec<(usize, MarkerName)>,
    /// Points in room coordinates, and per hand in hand coordinates (hand-major).
    points_room: Vec<DVec3>,
    points_hand: Vec<DVec3>,
}

impl Tracker {
    /// Pairs each hand of the device with its profile (matched by hand name).
    pub fn new(device: &DeviceConfig, profile: &Profile, settings: TrackerSettings) -> Result<Tracker, SetupError> {
        let mut hands = Vec::new();
        for hd in &device.hands {
            let hp = profile.hand(&hd.name).ok_or_else(|| {
                SetupError(format!(
                    "the profile has no hand named {:?} (it has {}): calibrate this device first",
                    hd.name,
                    profile.hands.iter().map(|h| format!("{:?}", h.name)).collect::<Vec<_>>().join(", ")
                ))
            })?;
            if hp.side != hd.side {
                return Err(SetupError(format!("hand {:?}: the device says {} but the profile was calibrated as {}", hd.name, hd.side, hp.side)));
            }
            let mut long_index = [None; 4];
            for f in &hd.fingers {
                match f.long_index() {
                    Some(li) => {
                        let k = hp.long_fingers.iter().position(|p| p.finger == *f).ok_or_else(|| {
                            SetupError(format!("hand {:?}: the profile has no calibration for the {f}: calibrate again with it", hd.name))
                        })?;
                        long_index[li] = Some(k);
                    }
                    None => {
                        if hp.thumb.is_none() {
                            return Err(SetupError(format!("hand {:?}: the profile has no calibration for the thumb", hd.name)));
                        }
                    }
                }
            }
            let mut profile = hp.clone();
            // The device decides the marker placement used at run time.
            for lf in &mut profile.long_fingers {
                lf.geometry.tip_offset = hd.tip_offset_mm;
            }
            hands.push(HandTracker {
                device: hd.clone(),
                profile,
                long_index,
                markers: [MarkerMemory::default(); 6],
                long_state: [LongFingerState::default(); 4],
                thumb_state: ThumbState::default(),
                last_result: [None; 5],
                target_pose: None,
                hand_pose: Rigid::IDENTITY,
                seen_this_frame: [false; 6],
            });
        }
        Ok(Tracker { hands, settings, stats: TrackStats::default(), assigner: Assigner::new(), rows: Vec::new(), points_room: Vec::new(), points_hand: Vec::new() })
    }

    pub fn stats(&self) -> &TrackStats {
        &self.stats
    }

    /// The profiles in use, in device order.
    pub fn profiles(&self) -> impl Iterator<Item = &HandProfile> {
        self.hands.iter().map(|h| &h.profile)
    }

    /// A result holding one hand per device hand, ready for [`Tracker::process`].
    pub fn new_result(&self) -> FrameResult {
        FrameResult {
            frame: 0,
            ts: None,
            hands: self
                .hands
                .iter()
                .enumerate()
                .map(|(i, h)| HandResult {
                    name: h.device.name.clone(),
                    side: h.device.side,
                    id: i as u32,
                    tracked: false,
                    hand_pose: Rigid::IDENTITY,
                    fingers: h.device.fingers.iter().map(|f| FingerResult::empty(*f)).collect(),
                })
                .collect(),
        }
    }

    /// Processes one frame into `out` (which must come from [`Tracker::new_result`]).
    pub fn process(&mut self, frame: &Frame, out: &mut FrameResult) {
        self.stats.frames += 1;
        out.frame = frame.number;
        out.ts = frame.time();
        if out.hands.len() != self.hands.len() {
            *out = self.new_result();
            out.frame = frame.number;
            out.ts = frame.time();
        }

        // 1. Target poses.
        for h in &mut self.hands {
            h.seen_this_frame = [false; 6];
            h.target_pose = None;
            if let Some(b) = frame.body(h.device.target).filter(|b| b.quality >= 0.0) {
                let pose = Rigid::from_dtrack(b.position, b.rotation);
                if pose.is_proper(1e-2) {
                    h.target_pose = Some(pose);
                    h.hand_pose = pose.compose(&h.profile.frame);
                } else {
                    self.stats.target_invalid += 1;
                }
            }
            if h.target_pose.is_none() {
                self.stats.target_missing += 1;
            }
        }

        // 2. Points into every tracked hand's coordinates.
        self.points_room.clear();
        for m in &frame.markers {
            let p = DVec3::from_array(m.position);
            if p.is_finite() {
                self.points_room.push(p);
            } else {
                self.stats.non_finite_points += 1;
            }
        }
        let np = self.points_room.len();
        self.points_hand.clear();
        for h in &self.hands {
            let inv = h.hand_pose;
            for &p in &self.points_room {
                self.points_hand.push(if h.target_pose.is_some() { inv.inverse_transform_point(p) } else { DVec3::splat(f64::NAN) });
            }
        }

        // 3. Rows: lit markers of tracked hands.
        self.rows.clear();
        for (hi, h) in self.hands.iter().enumerate() {
            if h.target_pose.is_some() {
                for &m in h.device.lit_markers(frame.number) {
                    self.rows.push((hi, m));
                }
            }
        }

        // 4. Joint assignment.
        let gate = self.settings.gate_mm * self.settings.gate_mm;
        let slack = self.settings.reach_slack_mm;
        let hands = &self.hands;
        let rows = &self.rows;
        let points_hand = &self.points_hand;
        let assignment = self.assigner.solve(rows.len(), np, gate, |r, c| {
            let (hi, m) = rows[r];
            let h = &hands[hi];
            let p = points_hand[hi * np + c];
            marker_cost(h, m, p, slack, gate)
        });
        let mut assigned = 0u64;
        for (r, a) in assignment.iter().enumerate() {
            if let Some(c) = *a {
                let (hi, m) = self.rows[r];
                let p = self.points_hand[hi * np + c];
                let h = &mut self.hands[hi];
                h.markers[m.index()] = MarkerMemory { last: Some(p) };
                h.seen_this_frame[m.index()] = true;
                assigned += 1;
            }
        }
        self.stats.identified += assigned;
        self.stats.ghosts += np as u64 - assigned;

        // Before a thumb pair was ever seen, the two thumb markers are told apart by anatomy:
        // the labelling whose inverse kinematics gives joint angles inside the thumb's range.
        for h in &mut self.hands {
            if let Some(t) = &h.profile.thumb {
                let (ti, ni) = (MarkerName::ThumbTip.index(), MarkerName::ThumbNail.index());
                if h.seen_this_frame[ti] && h.seen_this_frame[ni] && h.thumb_state.last_normal.is_none() {
                    let (a, b) = (h.markers[ti].last.unwrap_or_default(), h.markers[ni].last.unwrap_or_default());
                    if thumb_implausibility(&t.geometry, b, a) < thumb_implausibility(&t.geometry, a, b) {
                        h.markers.swap(ti, ni);
                    }
                }
            }
        }

        // 5. Solve every finger.
        for (hi, h) in self.hands.iter_mut().enumerate() {
            let hand_out = &mut out.hands[hi];
            hand_out.tracked = h.target_pose.is_some();
            hand_out.hand_pose = h.hand_pose;
            if !hand_out.tracked {
                continue;
            }
            for fo in hand_out.fingers.iter_mut() {
                let finger = fo.finger;
                let solved = solve_finger(h, finger, &mut self.stats);
                match solved {
                    Some(mut r) => {
                        h.last_result[finger.index()] = Some(r);
                        to_room(&mut r, &h.hand_pose);
                        *fo = r;
                    }
                    None => *fo = FingerResult::empty(finger),
                }
                let i = finger.index();
                match fo.state {
                    FingerState::Measured => self.stats.measured[i] += 1,
                    FingerState::Predicted => self.stats.predicted[i] += 1,
                    FingerState::Lost => self.stats.lost[i] += 1,
                }
            }
        }
    }
}

/// Squared-distance cost of giving point `p` (hand coordinates) to marker `m`, or None if impossible.
fn marker_cost(h: &HandTracker, m: MarkerName, p: DVec3, slack: f64, gate: f64) -> Option<f64> {
    if !p.is_finite() {
        return None;
    }
    let finger = m.finger();
    // Anatomical reach.
    let prior = match finger.long_index() {
        Some(li) => {
            let g = &h.profile.long_fingers[h.long_index[li]?].geometry;
            let rel = p - g.mcp;
            if rel.length() > g.straight_distance() + slack {
                return None;
            }
            // Distance from the finger's neutral flexion plane (spanned by neutral and up).
            let off_plane = rel.dot(g.thumbward);
            off_plane * off_plane
        }
        None => {
            let t = &h.profile.thumb.as_ref()?.geometry;
            let d = (p - t.cmc).length();
            if d > t.straight_distance() + slack {
                return None;
            }
            let expected = if m == MarkerName::ThumbTip { 0.85 * t.straight_distance() } else { 0.85 * t.straight_distance() - t.marker_separation() };
            (d - expected) * (d - expected)
        }
    };
    match h.markers[m.index()].last {
        Some(last) => Some((p - last).length_squared()),
        None => Some(prior.min(gate)),
    }
}

/// How far (degrees) the thumb's joint angles fall outside their range of motion for a labelling
/// of its two markers (hand-facts.md: MCP −10…60°, IP −20…90°, with some slack).
fn thumb_implausibility(geom: &crate::thumb::ThumbGeometry, tip: DVec3, nail: DVec3) -> f64 {
    let mut state = ThumbState::default();
    match thumb::inverse(geom, tip, nail, &mut state) {
        Ok(s) => {
            let outside = |v: f64, lo: f64, hi: f64| (lo - v).max(0.0) + (v - hi).max(0.0);
            outside(s.pose.mcp_angle.to_degrees(), -15.0, 70.0) + outside(s.pose.ip_angle.to_degrees(), -25.0, 95.0)
        }
        Err(_) => f64::INFINITY,
    }
}

/// Solves one finger from its current or most recent markers, in hand coordinates.
fn solve_finger(h: &mut HandTracker, finger: Finger, stats: &mut TrackStats) -> Option<FingerResult> {
    let coupling: Coupling = h.profile.coupling;
    match finger.long_index() {
        Some(li) => {
            let m = finger.tip_marker().index();
            let marker = h.markers[m].last?;
            let lf = h.profile.long_fingers[h.long_index[li]?];
            let measured = h.seen_this_frame[m];
            match long_finger::inverse(&lf.geometry, &coupling, marker, &mut h.long_state[li]) {
                Ok(s) => {
                    let p = s.pose;
                    let mut confidence = if measured { 1.0 } else { 0.5 };
                    if s.flags.beyond_fold || s.flags.beyond_straight && s.relative_distance > 1.05 {
                        confidence *= 0.5;
                    }
                    Some(FingerResult {
                        finger,
                        state: if measured { FingerState::Measured } else { FingerState::Predicted },
                        has_joints: true,
                        joints: [p.mcp, p.pip, p.dip, p.tip],
                        angles_deg: [
                            p.angles.mcp_flexion.to_degrees(),
                            p.angles.mcp_abduction.to_degrees(),
                            p.angles.pip.to_degrees(),
                            p.angles.dip.to_degrees(),
                        ],
                        lengths: lf.geometry.lengths,
                        confidence,
                        outer_frame: outer_frame(p.outer_direction, p.outer_palmar),
                        tip_hand: p.tip,
                        tip_radius: lf.tip_radius,
                    })
                }
                Err(_) => held_after_failure(h, finger, stats),
            }
        }
        None => {
            let t = h.profile.thumb?;
            let (ti, ni) = (MarkerName::ThumbTip.index(), MarkerName::ThumbNail.index());
            let tip = h.markers[ti].last?;
            let nail = h.markers[ni].last?;
            let measured = h.seen_this_frame[ti] || h.seen_this_frame[ni];
            match thumb::inverse(&t.geometry, tip, nail, &mut h.thumb_state) {
                Ok(s) => {
                    let p = s.pose;
                    let mut confidence = if measured { 1.0 } else { 0.5 };
                    if s.separation_error.abs() > 5.0 || s.flags.beyond_fold {
                        confidence *= 0.5;
                    }
                    Some(FingerResult {
                        finger,
                        state: if measured { FingerState::Measured } else { FingerState::Predicted },
                        has_joints: true,
                        joints: [p.cmc, p.mcp, p.ip, p.tip],
                        angles_deg: [p.mcp_angle.to_degrees(), p.ip_angle.to_degrees(), 0.0, 0.0],
                        lengths: t.geometry.lengths,
                        confidence,
                        outer_frame: outer_frame(p.outer_direction, -p.nail_direction),
                        tip_hand: p.tip,
                        tip_radius: t.tip_radius,
                    })
                }
                Err(_) => held_after_failure(h, finger, stats),
            }
        }
    }
}

/// After an IK failure the finger keeps its last estimate, as a low-confidence prediction.
fn held_after_failure(h: &HandTracker, finger: Finger, stats: &mut TrackStats) -> Option<FingerResult> {
    stats.ik_failures += 1;
    h.last_result[finger.index()].map(|mut r| {
        r.state = FingerState::Predicted;
        r.confidence = 0.25;
        r
    })
}

/// Outer phalanx frame: x along the phalanx, z palmar (away from the nail), y = z × x.
fn outer_frame(along: DVec3, palmar: DVec3) -> DMat3 {
    DMat3::from_cols(along, palmar.cross(along), palmar)
}

fn to_room(r: &mut FingerResult, hand_pose: &Rigid) {
    for j in &mut r.joints {
        *j = hand_pose.transform_point(*j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::anatomy::Side;
    use crate::long_finger::{LongFingerAngles, LongFingerGeometry, coupled_pip, forward};
    use crate::profile::{FitQuality, LongFingerProfile};
    use fingertrack_dtrack::{Body, Marker};

    const DEVICE: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 3
fingers = ["index", "middle"]
tip_offset_mm = 6.0
slots = [["index"], ["middle"]]
"#;

    fn setup() -> (DeviceConfig, Profile, Rigid) {
        let device = DeviceConfig::from_toml_str(DEVICE).unwrap();
        let frame = Rigid::new(DMat3::from_rotation_x(0.3) * DMat3::from_rotation_z(-0.2), DVec3::new(45.0, 10.0, -30.0));
        let lf = |finger, mcp| LongFingerProfile {
            finger,
            geometry: LongFingerGeometry::new(mcp, DVec3::Z, DVec3::X, 1.0, [45.0, 28.0, 17.0], 6.0),
            tip_radius: 8.0,
            quality: FitQuality::default(),
        };
        let profile = Profile {
            hands: vec![HandProfile {
                name: "right".into(),
                side: Side::Right,
                target: 3,
                frame,
                coupling: Coupling::Paper,
                long_fingers: vec![lf(Finger::Index, DVec3::ZERO), lf(Finger::Middle, DVec3::new(-2.0, -19.0, 0.0))],
                thumb: None,
                up_conditioning: 0.5,
            }],
        };
        (device, profile, frame)
    }

    /// A frame with the target at `target_pose` and the given markers (hand coordinates).
    fn frame(n: u64, target_pose: Rigid, hand_frame: Rigid, markers: &[DVec3]) -> Frame {
        let hand_to_room = target_pose.compose(&hand_frame);
        Frame {
            number: n,
            ts: Some(n as f64 / 60.0),
            bodies: vec![Body { id: 3, quality: 1.0, position: target_pose.translation.to_array(), rotation: target_pose.rotation.to_cols_array() }],
            markers: markers
                .iter()
                .enumerate()
                .map(|(i, p)| Marker { id: 100 + i as u32, quality: 1.0, position: hand_to_room.transform_point(*p).to_array() })
                .collect(),
            ..Frame::default()
        }
    }

    fn pose(geom: &LongFingerGeometry, flex: f64, dip: f64) -> crate::long_finger::LongFingerPose {
        forward(geom, &LongFingerAngles { mcp_flexion: flex, mcp_abduction: 0.05, pip: coupled_pip(geom, &Coupling::Paper, dip), dip })
    }

    #[test]
    fn measured_then_predicted_by_time_slot_in_room_coordinates() {
        let (device, profile, hand_frame) = setup();
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        let target = Rigid::new(DMat3::from_rotation_y(0.7), DVec3::new(100.0, 200.0, 1000.0));
        let gi = profile.hands[0].long_fingers[0].geometry;
        let gm = profile.hands[0].long_fingers[1].geometry;
        let pi = pose(&gi, 0.5, 0.4);
        let pm = pose(&gm, 0.2, 0.6);
        // Frame 0 lights the index (slot 0), frame 1 the middle.
        t.process(&frame(0, target, hand_frame, &[pi.marker]), &mut out);
        let hand = &out.hands[0];
        assert!(hand.tracked);
        let index = &hand.fingers[0];
        assert_eq!((index.finger, index.state), (Finger::Index, FingerState::Measured));
        let room = target.compose(&hand_frame);
        for (got, want) in index.joints.iter().zip([pi.mcp, pi.pip, pi.dip, pi.tip]) {
            assert!((*got - room.transform_point(want)).length() < 1e-6, "{got} vs {want}");
        }
        assert_eq!(hand.fingers[1].state, FingerState::Lost);
        t.process(&frame(1, target, hand_frame, &[pm.marker]), &mut out);
        let hand = &out.hands[0];
        assert_eq!(hand.fingers[0].state, FingerState::Predicted);
        assert_eq!(hand.fingers[1].state, FingerState::Measured);
        assert!((hand.fingers[1].joints[3] - room.transform_point(pm.tip)).length() < 1e-6);
        assert!((hand.fingers[0].joints[3] - room.transform_point(pi.tip)).length() < 1e-6, "predicted = held last marker");
        assert_eq!(t.stats().measured[Finger::Index.index()], 1);
        assert_eq!(t.stats().predicted[Finger::Index.index()], 1);
    }

    #[test]
    fn bad_input_is_counted_and_tracking_goes_on() {
        let (device, profile, hand_frame) = setup();
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        let target = Rigid::new(DMat3::IDENTITY, DVec3::new(0.0, 0.0, 1000.0));
        let gi = profile.hands[0].long_fingers[0].geometry;
        let p = pose(&gi, 0.3, 0.3);
        // A NaN point and a far ghost beside the real marker.
        let mut f = frame(0, target, hand_frame, &[p.marker]);
        f.markers.push(Marker { id: 7, quality: 1.0, position: [f64::NAN, 0.0, 0.0] });
        f.markers.push(Marker { id: 8, quality: 1.0, position: [5000.0, 0.0, 0.0] });
        t.process(&f, &mut out);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Measured);
        assert_eq!(t.stats().non_finite_points, 1);
        assert_eq!(t.stats().ghosts, 1);
        // Target missing: not tracked, fingers not written.
        let mut f = frame(2, target, hand_frame, &[p.marker]);
        f.bodies.clear();
        t.process(&f, &mut out);
        assert!(!out.hands[0].tracked);
        // Target with quality < 0, and one whose rotation is not a rotation.
        let mut f = frame(4, target, hand_frame, &[p.marker]);
        f.bodies[0].quality = -1.0;
        t.process(&f, &mut out);
        assert!(!out.hands[0].tracked);
        let mut f = frame(6, target, hand_frame, &[p.marker]);
        f.bodies[0].rotation = [2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        t.process(&f, &mut out);
        assert!(!out.hands[0].tracked);
        assert_eq!(t.stats().target_missing, 3);
        assert_eq!(t.stats().target_invalid, 1);
        // The marker on its MCP: farther than the gate from its last position, so a ghost ...
        t.process(&frame(8, target, hand_frame, &[gi.mcp]), &mut out);
        // 1 far ghost + 3 points of frames without a usable target + this one.
        assert_eq!(t.stats().ghosts, 5);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Predicted);
        // ... and with a wide gate, impossible geometry: the finger keeps its last estimate.
        let mut t = Tracker::new(&device, &profile, TrackerSettings { gate_mm: 500.0, ..Default::default() }).unwrap();
        t.process(&frame(0, target, hand_frame, &[p.marker]), &mut out);
        t.process(&frame(8, target, hand_frame, &[gi.mcp]), &mut out);
        assert_eq!(t.stats().ik_failures, 1);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Predicted);
        assert!(out.hands[0].fingers[0].joints[3].is_finite());
        // And it recovers.
        t.process(&frame(10, target, hand_frame, &[p.marker]), &mut out);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Measured);
        assert_eq!(t.stats().frames, 3);
    }

    #[test]
    fn setup_errors_name_the_problem() {
        let (device, mut profile, _) = setup();
        profile.hands[0].long_fingers.pop();
        let e = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap_err();
        assert!(e.0.contains("middle"), "{e}");
        profile.hands[0].name = "other".into();
        let e = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap_err();
        assert!(e.0.contains("no hand named"), "{e}");
    }
}
