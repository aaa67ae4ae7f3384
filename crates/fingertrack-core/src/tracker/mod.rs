//! The per-frame tracker: identify → solve, for every hand of a device.
//!
//! [`Tracker`] holds a [`TrackerModel`] (device, calibrated profiles, settings and what is derived
//! from them once, immutable) and the per-frame tracking state (marker motion tracks, bending
//! planes, the slot phase lock), the way Pinocchio separates `Model` from `Data`: the per-frame
//! path gets the model by shared reference only. Each call to [`Tracker::process`] takes one
//! parsed DTrack frame and fills a reused [`FrameResult`]; the hot path does not allocate once warm.
//!
//! The modules, in the order a frame passes them: `model` (the model and the per-hand state),
//! `grouping` (which hands can reach each point), `phase` (which slot the frame lights),
//! `identify` (costs, gates, the joint assignment), `predict` (unmeasured markers), `solve`
//! (inverse kinematics), `confidence` (how sure each solved finger is); `settings` holds the
//! settings, the tuned constants and the counters, `explain` the diagnostic account.
//!
//! ## Identification
//! 1. **Time.** The frame's time comes from `ts2`/`ts`, or from the frame counter at
//!    [`TrackerSettings::frame_rate_hz`] when the stream has none; counter gaps (lost datagrams)
//!    are time steps like any other. Time running backward or jumping by more than 10 s drops
//!    every motion track (counted in [`TrackStats::time_resets`]).
//! 2. **Lit markers.** The hand's time slot in this frame (`slots[(fr + phase) mod len]`) names
//!    the markers that can be lit. The phase is the device's `slot_phase` plus what the phase lock
//!    learnt (see below).
//! 3. **Costs.** For a marker with a live track, the cost of a point is its squared distance to
//!    the track's prediction in units of the prediction's uncertainty (a Kalman filter in hand
//!    coordinates, [`crate::motion`]); a point farther than [`TrackerSettings::gate_sigma`] σ or
//!    [`TrackerSettings::gate_mm`] is never that marker's. A marker without a live track (the
//!    start of a take, after a loss) is identified from the hand's reach geometry alone: a long
//!    finger's marker lies near its finger's flexion plane (through the MCP, spanned by the
//!    neutral direction and the up vector), a thumb marker at its expected distance from the CMC
//!    near the thumb plane, with a fixed extra cost so that a live track's claim wins. A tip marker
//!    is never farther from its MCP (CMC) than the straight finger's marker distance plus
//!    [`TrackerSettings::reach_slack_mm`].
//! 4. **Assignment.** The points are assigned to the lit markers of *all* hands jointly (the
//!    Hungarian method, each marker with its own gate, [`crate::assign`]). A tracked long-finger
//!    marker left without a point may then take an uncontested point within its wide gate
//!    ([`TrackerSettings::long_finger_wide_gate_acceleration_density`]). A tracked marker still
//!    without a point may then take one within its physiological gate — the distance its finger
//!    can have moved since the marker was last measured at the largest real tip speed
//!    ([`TrackerSettings::finger_speed_mm_s`]), inside the finger's reach — when it wins that
//!    contest clearly against the other open markers and points (decided again among those still
//!    open as long as a round takes a pair); its track restarts there (the finger is reported
//!    again from the next measurement). Open markers of one hand contesting
//!    as many open points are then matched by the least total squared distance to their
//!    predictions (blind to a displacement they share) when the match is anatomical: the fingers'
//!    order across the hand, the thumb pair's separation, displacements within 30 mm of their kind's
//!    mean. Points no marker takes are ghosts,
//!    counted and dropped. Two thumb markers whose distance differs from their fixed
//!    separation by more than 10 mm cannot both be right: the less likely one is dropped.
//! 5. **Ambiguity.** When swapping the points of two assigned markers would cost almost the same
//!    (within one unit of normalised cost), the continuous assignment is kept and both fingers'
//!    confidence is halved ([`TrackStats::ambiguous`]). Where the point nearest to a marker's
//!    prediction went to another marker — a nearest-neighbour tracker would have swapped them —
//!    [`TrackStats::swaps_avoided`] counts it.
//!
//! ## Prediction and loss
//! A finger whose markers are not in this frame is solved from its markers' predictions (state
//! `predicted`); after [`TrackerSettings::lost_after_s`] without a measurement its track is
//! dropped, the finger keeps its last estimate with state `lost` and confidence 0, and it is
//! re-acquired from the reach geometry when a point fits. A long finger's prediction whose expected tip
//! error exceeds 43 mm (within 25 mm with probability 0.2) is reported `lost` as well, its track
//! kept.
//! The thumb's two markers have a wider
//! gate ([`TrackerSettings::thumb_gate_acceleration_density`]), are predicted on their arc about the CMC
//! ([`crate::motion::MarkerTrack::predict_about`]), and when one is measured and the other not,
//! the measured one's innovation (a rotation about the CMC) turns the other's prediction too.
//!
//! ## Slot phase lock
//! With several slots, each frame scores every possible phase by how well the frame's points fit
//! the markers that phase would light, by the reach geometry alone (independent of the tracks, so
//! a wrong phase cannot confirm itself). The scores are averaged over about eight schedule
//! cycles; when another phase explains the points at least twice as well as the current one, the
//! tracker re-locks to it, drops the tracks and reports a warning ([`Tracker::take_warning`],
//! [`TrackStats::phase_relocks`]). [`TrackerSettings::strict_phase`] turns this off.
//!
//! ## Confidence
//! Per finger in [0, 1], the probability that its tip is within 10 mm of the truth, by a logistic
//! model of the evidence in the frame ([`ConfidenceEvidence`], weights [`CONFIDENCE_WEIGHTS`]
//! fitted on the simulator's realistic sessions): whether every marker was measured; when
//! predicted, the prediction's expected error (the floor, the hand's *unexplained speed* — how far
//! its markers' recent measurements fell from their predictions, per second predicted;
//! `confidence::Surprise` — times the age, the blended predictions' disagreement), the age and
//! how far the prediction carried the marker; a lit marker that missed an unclaimed point in its
//! reach; a thumb with one marker measured; a point taken beyond the tight gate. 0 lost.

mod confidence;
mod explain;
mod grouping;
mod identify;
mod open_points;
mod model;
mod phase;
mod predict;
mod settings;
mod solve;
#[cfg(test)]
mod tests;

pub use confidence::{CONFIDENCE_TERMS, CONFIDENCE_WEIGHTS, ConfidenceEvidence};
pub use model::TrackerModel;
pub use settings::{LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY, THUMB_GATE_ACCELERATION_DENSITY, TrackStats, TrackerSettings};

use crate::anatomy::{Finger, MarkerSite};
use crate::assign::Assigner;
use crate::output::{FingerResult, FingerState, FrameResult, HandResult};
use crate::profile::{HandProfile, Profile};
use crate::device::DeviceConfig;
use crate::rigid::RigidTransform;
use fingertrack_dtrack::Frame;
use std::fmt;
use glam::DVec3;
use identify::Row;
use model::HandState;
use settings::TIME_JUMP_S;

/// A device/profile pair that cannot track.
#[derive(Clone, Debug, PartialEq)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SetupError {}

/// Which marker a point of the last frame was given to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PointAssignment {
    /// Index of the point in the frame's `3d` list.
    pub point: usize,
    /// Index of the hand in the device file.
    pub hand: usize,
    pub marker: MarkerSite,
}

/// The tracker for all hands of a device: its immutable [`TrackerModel`] and the per-frame
/// state that every frame changes. The per-frame path gets the model by shared reference only.
#[derive(Clone, Debug)]
pub struct Tracker {
    model: TrackerModel,
    state: TrackerState,
}

/// Everything a frame changes: per-hand tracking state, counters, the clock, and the reused
/// scratch buffers of grouping and assignment.
#[derive(Clone, Debug)]
struct TrackerState {
    hands: Vec<HandState>,
    stats: TrackStats,
    assigner: Assigner,
    /// What the statistical gates left ([`TrackerState::take_in_reach`]): open rows (indices into
    /// `rows`), open points (local columns), and the uncontested pairs (row, local column).
    open_rows: Vec<usize>,
    open_points: Vec<usize>,
    reach_pairs: Vec<(usize, usize)>,
    /// The solver of [`TrackerState::take_by_common_shift`].
    shift_assigner: Assigner,
    rows: Vec<Row>,
    /// Points in room coordinates with their index in the frame.
    points_room: Vec<DVec3>,
    point_index: Vec<usize>,
    /// Hands whose reach sphere holds the point: (hand, point), sorted; and the spatial grid of
    /// the reach spheres ((cell, hand), sorted) that finds them.
    candidates: Vec<(usize, usize)>,
    grid: Vec<([i64; 3], usize)>,
    /// Union-find over hands: hands that may claim a common point are assigned together.
    parent: Vec<usize>,
    /// Group (root hand) of each point, or usize::MAX when no hand can reach it.
    point_group: Vec<usize>,
    /// The group being assigned: its hands, its points, and its points in each of its hands'
    /// coordinates (NaN where out of that hand's reach), hand-major.
    group_hands: Vec<usize>,
    group_points: Vec<usize>,
    /// Tracked hands and reachable points as (group, index), sorted by group.
    hand_order: Vec<(usize, usize)>,
    point_order: Vec<(usize, usize)>,
    group_points_hand: Vec<DVec3>,
    /// Row chosen per point this frame.
    taken_by: Vec<Option<usize>>,
    assignments: Vec<PointAssignment>,
    /// Time of the last frame and its counter.
    clock: Option<(f64, u64)>,
    now: f64,
    warning: Option<String>,
    /// Whether the profile fits the stream ([`crate::fit_check`]).
    fit: crate::fit_check::FitMonitor,
}

impl Tracker {
    /// Pairs each hand of the device with its profile (matched by hand name).
    pub fn new(device: &DeviceConfig, profile: &Profile, settings: TrackerSettings) -> Result<Tracker, SetupError> {
        let model = TrackerModel::new(device, profile, settings)?;
        let state = TrackerState {
            hands: model.hands.iter().map(HandState::new).collect(),
            stats: TrackStats::default(),
            assigner: Assigner::new(),
            open_rows: Vec::new(),
            open_points: Vec::new(),
            reach_pairs: Vec::new(),
            shift_assigner: Assigner::new(),
            rows: Vec::new(),
            points_room: Vec::new(),
            point_index: Vec::new(),
            candidates: Vec::new(),
            grid: Vec::new(),
            parent: Vec::new(),
            point_group: Vec::new(),
            group_hands: Vec::new(),
            group_points: Vec::new(),
            group_points_hand: Vec::new(),
            hand_order: Vec::new(),
            point_order: Vec::new(),
            taken_by: Vec::new(),
            assignments: Vec::new(),
            clock: None,
            now: 0.0,
            warning: None,
            fit: crate::fit_check::FitMonitor::default(),
        };
        Ok(Tracker { model, state })
    }

    /// The model: device, profiles and settings, fixed while tracking.
    pub fn model(&self) -> &TrackerModel {
        &self.model
    }

    pub fn stats(&self) -> &TrackStats {
        &self.state.stats
    }

    pub fn settings(&self) -> &TrackerSettings {
        &self.model.settings
    }

    /// The profiles in use, in device order.
    pub fn profiles(&self) -> impl Iterator<Item = &HandProfile> {
        self.model.profiles()
    }

    /// Which marker each identified point of the last processed frame was given to.
    pub fn assignments(&self) -> &[PointAssignment] {
        &self.state.assignments
    }

    /// The slot phase in use for a hand (device `slot_phase` plus what the phase lock learnt).
    pub fn slot_phase(&self, hand: usize) -> Option<u64> {
        let (m, h) = (self.model.hands.get(hand)?, &self.state.hands[hand]);
        Some(h.phase.phase(&m.device))
    }

    /// A warning raised by the last frames (a phase re-lock, a time reset), once.
    pub fn take_warning(&mut self) -> Option<String> {
        self.state.warning.take()
    }

    /// A result holding one hand per device hand, ready for [`Tracker::process`].
    pub fn new_result(&self) -> FrameResult {
        self.model.new_result()
    }

    /// Processes one frame into `out` (which must come from [`Tracker::new_result`]).
    pub fn process(&mut self, frame: &Frame, out: &mut FrameResult) {
        self.state.process(&self.model, frame, out);
    }
}

impl TrackerModel {
    /// A result holding one hand per device hand.
    fn new_result(&self) -> FrameResult {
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
                    hand_pose: RigidTransform::IDENTITY,
                    fingers: h.device.fingers.iter().map(|f| FingerResult::empty(*f)).collect(),
                    angles_zero: h.profile.angles_zero(),
                })
                .collect(),
        }
    }
}

impl TrackerState {
    /// Processes one frame into `out`, then checks whether the profile fits the stream.
    fn process(&mut self, model: &TrackerModel, frame: &Frame, out: &mut FrameResult) {
        let (identified_before, ghosts_before) = (self.stats.identified, self.stats.ghosts);
        self.process_frame(model, frame, out);
        // Does the profile fit the stream?
        self.fit.begin_frame(self.now, self.hands.len());
        for (hi, hm) in model.hands.iter().enumerate() {
            if !out.hands[hi].tracked {
                continue;
            }
            let solvable_thumb = hm.device.has_thumb_nail();
            for fo in &out.hands[hi].fingers {
                if fo.finger != Finger::Thumb || solvable_thumb {
                    self.fit.finger(hi, fo.finger, fo.state == FingerState::Measured);
                }
            }
        }
        let ghosts = self.stats.ghosts - ghosts_before;
        if let Some(w) = self.fit.end_frame(self.stats.identified - identified_before + ghosts, ghosts) {
            self.stats.misfit_warnings += 1;
            self.warning = Some(match self.warning.take() {
                Some(earlier) => format!("{earlier}\nwarning: {w}"),
                None => w,
            });
        }
    }

    /// source frame → target poses → points and their hands → slot phase → identify → tracks → solve.
    fn process_frame(&mut self, model: &TrackerModel, frame: &Frame, out: &mut FrameResult) {
        self.stats.frames += 1;
        out.frame = frame.number;
        out.ts = frame.time();
        if out.hands.len() != self.hands.len() {
            *out = model.new_result();
            out.frame = frame.number;
            out.ts = frame.time();
        }
        self.now = self.advance_clock(model, frame);
        let now = self.now;

        // 1. Target poses.
        self.find_target_poses(model, frame);

        // 2. The frame's points, and which hands can reach each of them.
        self.points_room.clear();
        self.point_index.clear();
        for (i, m) in frame.markers.iter().enumerate() {
            let p = DVec3::from_array(m.position);
            if p.is_finite() {
                self.points_room.push(p);
                self.point_index.push(i);
            } else {
                self.stats.non_finite_points += 1;
            }
        }
        self.find_candidates(model);

        // 3. Slot phase lock.
        if !model.settings.strict_phase {
            for hi in 0..self.hands.len() {
                self.update_phase_lock(model, hi, frame.number);
            }
        }

        // 4. Joint assignment, group by group: hands that can reach a common point are assigned
        //    together, the others alone.
        self.rows.clear();
        self.taken_by.clear();
        self.taken_by.resize(self.points_room.len(), None);
        self.order_groups();
        let (mut h0, mut p0) = (0, 0);
        while let Some((hands, points)) = self.next_group(h0, p0) {
            (h0, p0) = (hands.end, points.end);
            self.assign_group(model, hands, points, frame.number, now);
        }

        // 5. Fold the measurements into the tracks; correct young labels.
        self.fold_measurements(model, now);
        self.relabel_young_tracks(model, now);
        self.label_thumbs_by_anatomy(model);

        // 6. Solve every finger.
        for (hi, (hm, h)) in model.hands.iter().zip(self.hands.iter_mut()).enumerate() {
            let hand_out = &mut out.hands[hi];
            hand_out.tracked = h.target_pose.is_some();
            hand_out.hand_pose = h.hand_pose;
            if !hand_out.tracked {
                continue;
            }
            for fo in hand_out.fingers.iter_mut() {
                let finger = fo.finger;
                match solve::solve_finger(hm, h, finger, now, &model.settings, &mut self.stats) {
                    Some(mut r) => {
                        if r.state != FingerState::Lost {
                            h.last_result[finger.index()] = Some(r);
                        }
                        solve::to_room(&mut r, &h.hand_pose);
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

    /// The frame's time (s), dropping every track when it runs backward or jumps.
    fn advance_clock(&mut self, model: &TrackerModel, frame: &Frame) -> f64 {
        let rate = model.settings.frame_rate_hz;
        let stamped = frame.time().filter(|t| t.is_finite());
        let now = match (stamped, self.clock) {
            (Some(t), _) => t,
            (None, Some((t0, n0))) => t0 + (frame.number as f64 - n0 as f64) / rate,
            (None, None) => frame.number as f64 / rate,
        };
        if let Some((t0, _)) = self.clock {
            let dt = now - t0;
            if !(dt >= 0.0) || dt > TIME_JUMP_S {
                self.stats.time_resets += 1;
                for h in &mut self.hands {
                    for m in &mut h.markers {
                        m.track.active = false;
                        m.smoother.reset();
                    }
                }
                self.warning = Some(format!(
                    "frame {}: the stream's time jumped by {dt:.3} s (tracker restarted or recording joined?): finger tracks restarted",
                    frame.number
                ));
            }
        }
        self.clock = Some((now, frame.number));
        now
    }

    /// Each tracked hand's target pose and hand pose in this frame; clears the markers' per-frame fields.
    fn find_target_poses(&mut self, model: &TrackerModel, frame: &Frame) {
        for (hm, h) in model.hands.iter().zip(self.hands.iter_mut()) {
            for m in &mut h.markers {
                m.seen = None;
                m.prior = None;
                m.ambiguous = false;
                m.wide_gated = false;
                m.reach_gated = false;
            }
            h.target_pose = None;
            if let Some(b) = frame.body(hm.device.target).filter(|b| b.quality >= 0.0) {
                let pose = RigidTransform::from_dtrack(b.position, b.rotation);
                if pose.is_proper(1e-2) && pose.translation.is_finite() {
                    h.target_pose = Some(pose);
                    h.hand_pose = pose.compose(&hm.profile.hand_in_target);
                } else {
                    self.stats.target_invalid += 1;
                }
            }
            if h.target_pose.is_none() {
                self.stats.target_missing += 1;
            }
        }
    }
}
