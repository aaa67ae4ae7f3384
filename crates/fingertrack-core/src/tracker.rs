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

        // Before a thumb pair was ever seen, the tip is the marker farther from the CMC.
        for h in &mut self.hands {
            if let Some(t) = &h.profile.thumb {
                let (ti, ni) = (MarkerName::ThumbTip.index(), MarkerName::ThumbNail.index());
                if h.seen_this_frame[ti] && h.seen_this_frame[ni] && h.thumb_state.last_normal.is_none() {
                    let (a, b) = (h.markers[ti].last.unwrap_or_default(), h.markers[ni].last.unwrap_or_default());
                    if (b - t.geometry.cmc).length() > (a - t.geometry.cmc).length() {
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
                Err(_) => {
                    stats.ik_failures += 1;
                    h.last_result[finger.index()].map(|mut r| {
                        r.state = FingerState::Predicted;
                        r.confidence = 0.25;
                        r
                    })
                }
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
                Err(_) => {
                    stats.ik_failures += 1;
                    h.last_result[finger.index()].map(|mut r| {
                        r.state = FingerState::Predicted;
                        r.confidence = 0.25;
                        r
                    })
                }
            }
        }
    }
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
