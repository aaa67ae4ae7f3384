//! The per-frame tracker: identify → solve, for every hand of a device.
//!
//! [`Tracker`] holds the immutable calibrated profiles and the per-frame tracking state (marker
//! motion tracks, bending planes, the slot phase lock), the way Pinocchio separates `Model` from
//! `Data`. Each call to [`Tracker::process`] takes one parsed DTrack frame and fills a reused
//! [`FrameResult`]; the hot path does not allocate once warm.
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
//!    ([`TrackerSettings::long_finger_wide_gate_acceleration_density`]); points no marker takes
//!    are ghosts, counted and dropped. Two thumb markers whose distance differs from their fixed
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
//! re-acquired from the reach geometry when a point fits. The thumb's two markers have a wider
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
//! Per finger in [0, 1]: 1 measured (all its markers in this frame), 0.8 when one of the thumb's
//! two markers is measured, 0.8 → 0 over the prediction horizon while predicted, 0 lost; halved
//! when the assignment was ambiguous and when the solution met a model limit (beyond the fold,
//! farther than the straight finger).

use crate::anatomy::{Finger, MarkerSite};
use crate::assign::Assigner;
use crate::coupling::Coupling;
use crate::device::{DeviceConfig, HandDevice};
use crate::long_finger::{self, LongFingerIkSeed};
use crate::motion::{MarkerTrack, MotionSettings, OneEuro, OneEuroSettings};
use crate::output::{FingerResult, FingerState, FrameResult, HandResult};
use crate::profile::{HandProfile, Profile};
use crate::rigid::RigidTransform;
use crate::thumb::{self, ThumbIkSeed};
use fingertrack_dtrack::Frame;
use glam::{DMat3, DQuat, DVec3};
use std::fmt;

/// Settings of the tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerSettings {
    /// Largest distance (mm) between a point and a marker's prediction for them to be matched.
    pub gate_mm: f64,
    /// Largest distance between a point and a marker's prediction in units of the prediction's
    /// uncertainty (σ, at least [`TrackerSettings::prediction_floor_mm`]).
    pub gate_sigma: f64,
    /// Smallest uncertainty (mm, 1 σ) given to a prediction: what the motion model cannot know.
    pub prediction_floor_mm: f64,
    /// Slack (mm) beyond a finger's straight reach for a point to still be that finger's marker.
    pub reach_slack_mm: f64,
    /// A finger not measured for longer than this (s) is `lost`.
    pub lost_after_s: f64,
    /// Frame rate (Hz) assumed for streams without `ts`/`ts2` (time from the frame counter).
    pub frame_rate_hz: f64,
    /// Trust the device's `slot_phase` strictly: never re-lock.
    pub strict_phase: bool,
    /// The marker motion model.
    pub motion: MotionSettings,
    /// Random acceleration density (mm²/s³) with which a thumb marker's prediction uncertainty,
    /// and so its identification gate, grows between measurements (the thumb swings about its
    /// base faster than the motion model assumes: fast pinches); the prediction itself is the
    /// motion model's. See [`THUMB_GATE_ACCELERATION_DENSITY`].
    pub thumb_gate_acceleration_density: f64,
    /// Random acceleration density (mm²/s³) of a long finger's *wide* gate: a tracked long-finger
    /// marker that took no point within its own gate may still take a point within this wider one
    /// when the point is uncontested (no other lit marker could take it), the only such point, and
    /// inside the finger's reach. See [`LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY`].
    pub long_finger_wide_gate_acceleration_density: f64,
    /// Optional smoothing of every marker before the inverse kinematics (off: raw).
    pub smoothing: Option<OneEuroSettings>,
    /// Between updates, hold each marker's last measurement instead of predicting its motion (the
    /// baseline the motion model is measured against).
    pub hold_last: bool,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        TrackerSettings {
            gate_mm: 60.0,
            gate_sigma: 6.0,
            prediction_floor_mm: 3.0,
            reach_slack_mm: 15.0,
            lost_after_s: 0.150,
            frame_rate_hz: 60.0,
            strict_phase: false,
            motion: MotionSettings::default(),
            thumb_gate_acceleration_density: THUMB_GATE_ACCELERATION_DENSITY,
            long_finger_wide_gate_acceleration_density: LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY,
            smoothing: None,
            hold_last: false,
        }
    }
}

/// Default of [`TrackerSettings::thumb_gate_acceleration_density`] (mm²/s³). With the motion
/// model's 10⁴ mm²/s³ a thumb tip marker predicted over the 100 ms between its measurements with
/// six time slots had σ ≈ 4 mm where fast pinches put it 20–40 mm off: the real point fell outside
/// the 6 σ gate, was dropped as a ghost and the thumb lost for a dozen frames. 10⁵ gives σ ≈ 7 mm
/// there (gate ≈ 40 mm); with passive markers (17 ms) the 3 mm floor still dominates. Only the
/// gate: a motion model with 10⁵ predicts slow thumbs worse (its velocity follows the noise).
pub const THUMB_GATE_ACCELERATION_DENSITY: f64 = 1.0e5;

/// Default of [`TrackerSettings::long_finger_wide_gate_acceleration_density`] (mm²/s³). With six
/// time slots a long finger's marker is measured every 100 ms at 60 Hz; a fist starting right
/// after its measurement puts it 25–40 mm off its prediction (σ ≈ 4–5 mm, gate ≈ 25–30 mm): the
/// real point was dropped as a ghost and the finger lost for about 20 frames. 10⁵ gives σ ≈ 6.7 mm
/// over 100 ms (gate ≈ 40 mm), more where the motion model and the synergy disagree. Only for a
/// point no other marker could take: where markers meet (a crossing, a fist with three slots),
/// every marker keeps its own tight gate.
pub const LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY: f64 = 1.0e5;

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
    /// Points of frames in which no hand's target was usable (they cannot be identified).
    pub points_without_target: u64,
    /// Frames in which a finger's inverse kinematics failed (impossible geometry); the finger kept its last estimate.
    pub ik_failures: u64,
    /// Assigned markers whose nearest point went to another marker (a nearest-neighbour tracker would have swapped).
    pub swaps_avoided: u64,
    /// Marker pairs whose swapped assignment was about as plausible (confidence halved).
    pub ambiguous: u64,
    /// Thumb markers dropped because the pair's distance was impossible.
    pub thumb_pair_rejections: u64,
    /// Times the slot phase was re-locked from the data.
    pub phase_relocks: u64,
    /// Unconfirmed markers relabelled: pairs of young tracks swapped because the hand's geometry
    /// consistently preferred the other labelling, or put back into the fingers' side-by-side order.
    pub relabels: u64,
    /// Times the stream's time ran backward or jumped (all tracks dropped).
    pub time_resets: u64,
    /// Long-finger points taken within the wide gate (uncontested, beyond the marker's own gate:
    /// [`TrackerSettings::long_finger_wide_gate_acceleration_density`]).
    pub wide_gate: u64,
    /// Per finger (interface order): frames measured, predicted, lost, summed over hands.
    pub measured: [u64; 5],
    pub predicted: [u64; 5],
    pub lost: [u64; 5],
    /// Warnings that the profile does not fit the stream ([`crate::fit_check`]).
    pub misfit_warnings: u64,
}

impl fmt::Display for TrackStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} frames; target missing {} (invalid {}); {} markers identified, {} ghost points, {} points without a target, {} non-finite points, {} IK failures",
            self.frames,
            self.target_missing,
            self.target_invalid,
            self.identified,
            self.ghosts,
            self.points_without_target,
            self.non_finite_points,
            self.ik_failures
        )?;
        writeln!(
            f,
            "identification: {} swaps avoided, {} ambiguous pairs, {} young tracks relabelled, {} thumb pairs rejected, {} long-finger points in the wide gate, {} phase re-locks, {} time resets",
            self.swaps_avoided, self.ambiguous, self.relabels, self.thumb_pair_rejections, self.wide_gate, self.phase_relocks, self.time_resets
        )?;
        write!(f, "  finger    measured  predicted       lost")?;
        for finger in Finger::ALL {
            let i = finger.index();
            if self.measured[i] + self.predicted[i] + self.lost[i] > 0 {
                write!(f, "\n  {:<8} {:>9} {:>10} {:>10}", finger.name(), self.measured[i], self.predicted[i], self.lost[i])?;
            }
        }
        if self.misfit_warnings > 0 {
            write!(
                f,
                "\nwarning: the profile did not fit this stream ({} warning(s) above). {}.",
                self.misfit_warnings,
                crate::fit_check::CAUSES
            )?;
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

/// Which marker a point of the last frame was given to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PointAssignment {
    /// Index of the point in the frame's `3d` list.
    pub point: usize,
    /// Index of the hand in the device file.
    pub hand: usize,
    pub marker: MarkerSite,
}

/// Extra normalised cost of identifying a marker from the reach geometry rather than its track.
const PRIOR_PENALTY: f64 = 9.0;
/// Largest normalised reach-geometry cost (besides the penalty) for a marker without a track.
const PRIOR_GATE: f64 = 16.0;
/// Spread of a long-finger marker about its neutral flexion plane (mm).
const PLANE_SIGMA_MM: f64 = 12.0;
/// Spread of a thumb marker's distance from its expected distance to the CMC, and about the
/// calibrated thumb plane (mm).
const THUMB_DISTANCE_SIGMA_MM: f64 = 20.0;
const THUMB_PLANE_SIGMA_MM: f64 = 25.0;
/// Largest deviation (mm) of the thumb markers' distance from their separation.
const THUMB_PAIR_TOLERANCE_MM: f64 = 10.0;
/// Swapped assignments within this normalised cost of the chosen one are ambiguous.
const AMBIGUITY_MARGIN: f64 = 1.0;
/// A track with fewer measurements than this is tentative: a point may still be given to it by
/// the reach geometry alone (restarting it), so that a wrong first guess — one finger's marker
/// reappearing before its neighbour's — is corrected when the neighbour's marker shows up.
const CONFIRM_UPDATES: u32 = 10;
/// A thumb pair is looked for among points this close (mm) to the markers' separation, whose
/// labelling lies at most this far (degrees) outside the thumb's range of motion; a thumb marker
/// row pays this extra for any other point than its own of the pair.
const THUMB_PAIR_FIND_MM: f64 = 6.0;
const THUMB_PAIR_IMPLAUSIBLE_DEG: f64 = 20.0;
const THUMB_PAIR_MISS: f64 = 4.0;
/// The swapped thumb labelling must be this much (degrees outside the range of motion) more
/// plausible to be taken.
const THUMB_LABEL_MARGIN_DEG: f64 = 5.0;
/// Cost of leaving a marker with a live track unassigned, above the gate's gate_sigma²: the same
/// for every tracked marker however uncertain its prediction (an uncertain marker must not claim
/// points more eagerly than a sharp one), with room for the spread and anatomy terms.
const UNASSIGNED_EXTRA: f64 = 8.0;
/// Two unconfirmed long-finger markers whose points are out of side-by-side order by more than
/// this (mm) are swapped.
const ORDER_MARGIN_MM: f64 = 3.0;
/// Measurements a new track needs before its finger is reported again: a single point (a
/// reflection near a lost finger) never moves a finger.
const ACQUIRE_UPDATES: u32 = 2;
/// Weight of the reach-geometry cost in the cost of a tracked marker: a tie-breaker that never
/// outweighs a clear prediction (a crossing keeps its identities).
const ANATOMY_WEIGHT: f64 = 0.25;
/// A time step beyond this (s), or backward, drops the tracks.
const TIME_JUMP_S: f64 = 10.0;

/// One marker's identification state.
#[derive(Clone, Copy, Debug, Default)]
struct MarkerMemory {
    track: MarkerTrack,
    /// The last measurement (hand coordinates).
    last_seen: DVec3,
    /// Measurements since the track (re)started, and the time it (re)started.
    updates: u32,
    started: f64,
    /// This frame's measurement (hand coordinates), if the marker was seen.
    seen: Option<DVec3>,
    /// A thumb marker: the track's prediction for this frame before the measurement was folded in
    /// and its horizon (s since the previous measurement); None when not seen or the track
    /// (re)started here. With `seen`, this frame's innovation ([`thumb_swing`]).
    prior: Option<(DVec3, f64)>,
    /// This frame's assignment was ambiguous.
    ambiguous: bool,
    /// This frame's point was taken within the wide gate (by the prediction, not the reach geometry).
    wide_gated: bool,
    smoother: OneEuro,
}

/// Learns the slot phase from the data.
#[derive(Clone, Debug, Default)]
struct PhaseLock {
    /// Added to the device's `slot_phase`.
    offset: u64,
    /// Running mean cost per candidate offset (relative to the current phase).
    scores: Vec<f64>,
    frames: u64,
}

#[derive(Clone, Debug)]
struct HandTracker {
    device: HandDevice,
    profile: HandProfile,
    /// Which long-finger profile each long finger uses (index into profile.long_fingers).
    long_index: [Option<usize>; 4],
    markers: [MarkerMemory; 6],
    /// Per long finger: the smallest MCP-to-marker distance the coupled chain reaches (fully folded).
    fold_reach: [f64; 4],
    long_ik_seeds: [LongFingerIkSeed; 4],
    thumb_ik_seed: ThumbIkSeed,
    /// The last frame's solution per finger (hand coordinates), reused when IK fails or the finger is lost.
    last_result: [Option<FingerResult>; 5],
    /// A sphere (hand coordinates) holding every point any of the hand's markers can reach.
    reach_centre: DVec3,
    reach_radius: f64,
    /// Index of this hand in its group this frame.
    local: usize,
    /// This frame: the group's points (local columns) found as the thumb's tip and nail pair.
    thumb_pair: Option<(usize, usize)>,
    /// This frame: target → room and hand → room.
    target_pose: Option<RigidTransform>,
    hand_pose: RigidTransform,
    phase: PhaseLock,
    /// Per long finger, its recently measured joint angles (for the synergy prediction).
    angle_history: [AngleHistory; 4],
    /// Running mean squared error (mm²) of the motion model's and of the synergy's prediction of
    /// a long finger's marker, scored when the marker reappears after more than
    /// [`SYNERGY_FROM_S`]: the two are weighted by it.
    prediction_mse: [f64; 2],
    /// Per pair of long fingers (index into [`LONG_PAIRS`]): running evidence that their two
    /// tracks carry each other's markers, and how many frames it holds.
    swap_evidence: [(f64, u32); 6],
}

/// The pairs of long fingers (long indices) checked for swapped young tracks.
const LONG_PAIRS: [(usize, usize); 6] = [(0, 1), (1, 2), (2, 3), (0, 2), (1, 3), (0, 3)];
/// A track younger than this (s) may be relabelled by the geometry.
const YOUNG_TRACK_S: f64 = 1.0;
/// Running-mean reach-geometry advantage of the swapped labelling that relabels a pair, and the
/// frames of evidence it needs.
const RELABEL_EVIDENCE: f64 = 2.0;
const RELABEL_FRAMES: u32 = 8;

/// A long finger's recently measured angles: (time, MCP flexion, MCP abduction, PIP, DIP), oldest
/// first in ring order.
#[derive(Clone, Copy, Debug)]
struct AngleHistory {
    entries: [(f64, [f64; 4]); 32],
    len: usize,
    head: usize,
}

impl Default for AngleHistory {
    fn default() -> Self {
        AngleHistory { entries: [(0.0, [0.0; 4]); 32], len: 0, head: 0 }
    }
}

impl AngleHistory {
    fn get(&self, k: usize) -> (f64, [f64; 4]) {
        self.entries[(self.head + k) % self.entries.len()]
    }

    fn push(&mut self, time: f64, angles: [f64; 4]) {
        if self.len > 0 && time <= self.get(self.len - 1).0 {
            // Time ran backward (a reset): start over.
            self.len = 0;
            self.head = 0;
        }
        let n = self.entries.len();
        if self.len < n {
            self.entries[(self.head + self.len) % n] = (time, angles);
            self.len += 1;
        } else {
            self.entries[self.head] = (time, angles);
            self.head = (self.head + 1) % n;
        }
    }

    fn latest(&self) -> Option<(f64, [f64; 4])> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// The angles at `time`, interpolated between the measurements around it (None outside them).
    fn at(&self, time: f64) -> Option<[f64; 4]> {
        for k in (0..self.len).rev() {
            let (t1, a1) = self.get(k);
            if t1 == time {
                return Some(a1);
            }
            if t1 < time {
                let (t2, a2) = (k + 1 < self.len).then(|| self.get(k + 1))?;
                let w = (time - t1) / (t2 - t1);
                return Some(std::array::from_fn(|i| a1[i] + w * (a2[i] - a1[i])));
            }
        }
        None
    }
}

/// The synergy prediction takes over from the motion model between these ages (s) of a long
/// finger's last measurement: fingers bend together, so over a long gap the other fingers'
/// bending since then says more than a velocity extrapolated from before the gap.
const SYNERGY_FROM_S: f64 = 0.04;
/// Variance (per axis, mm²) added to a long-finger marker's gate per mm² of disagreement between
/// its motion model's and its synergy's prediction: where the two disagree the finger is moving in
/// a way its own history cannot tell (a fist closing fast), so the gate, centred on their blend,
/// widens to hold both.
const GATE_DISAGREEMENT_WEIGHT: f64 = 0.25;
const SYNERGY_FULL_S: f64 = 0.10;
/// Starting values of the predictors' running mean squared errors (mm²: motion model, synergy),
/// the synergy trusted twice as much over long gaps until the hand shows otherwise, and the weight
/// of a new score.
const PREDICTION_MSE_PRIOR: [f64; 2] = [25.0, 12.5];
const PREDICTION_MSE_RATE: f64 = 0.05;

impl HandTracker {
    /// A long finger's marker reappeared at `z` after a gap: how far off were the motion model's
    /// and the synergy's predictions of it?
    fn score_predictors(&mut self, marker: MarkerSite, z: DVec3, now: f64, settings: &TrackerSettings) {
        let Some(li) = marker.finger().long_index() else { return };
        let mem = &self.markers[marker.index()];
        if !mem.track.active || now - mem.track.time <= SYNERGY_FROM_S {
            return;
        }
        let Some(k) = self.long_index[li] else { return };
        let geom = self.profile.long_fingers[k].geometry;
        let Some(synergy) = synergy_marker(self, li, &geom, mem.track.time) else { return };
        let motion = mem.track.predict(now, &settings.motion).0;
        for (mse, e) in self.prediction_mse.iter_mut().zip([(motion - z).length_squared(), (synergy - z).length_squared()]) {
            *mse += PREDICTION_MSE_RATE * (e - *mse);
        }
    }
}

/// A lit marker of a tracked hand in this frame.
#[derive(Clone, Copy, Debug)]
struct Row {
    hand: usize,
    /// Index of the hand in its assignment group.
    local_hand: usize,
    marker: MarkerSite,
    /// Live track: predicted position (hand coordinates) and its variance (mm², with the floor).
    prediction: Option<(DVec3, f64)>,
    /// The track is young ([`CONFIRM_UPDATES`]): the reach geometry may still relabel it.
    tentative: bool,
    /// A long finger's live track: the centre (hand coordinates) and variance (mm², with the
    /// floor) of its wide gate ([`Tracker::take_in_wide_gate`]).
    wide_gate: Option<(DVec3, f64)>,
}

impl Row {
    /// A live track past its tentative start: its identity is no longer open to the reach geometry.
    fn confirmed(&self) -> bool {
        self.prediction.is_some() && !self.tentative
    }
}

/// Exchanges two markers' names in a hand's assignments of this frame (after their tracks were swapped).
fn swap_assignment_labels(assignments: &mut [PointAssignment], hand: usize, a: MarkerSite, b: MarkerSite) {
    for pa in assignments.iter_mut().filter(|pa| pa.hand == hand) {
        if pa.marker == a {
            pa.marker = b;
        } else if pa.marker == b {
            pa.marker = a;
        }
    }
}

/// The tracker for all hands of a device.
#[derive(Clone, Debug)]
pub struct Tracker {
    hands: Vec<HandTracker>,
    settings: TrackerSettings,
    stats: TrackStats,
    assigner: Assigner,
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
        if !(settings.frame_rate_hz > 0.0) || !(settings.lost_after_s >= 0.0) || !(settings.gate_mm > 0.0) || !(settings.gate_sigma > 0.0) {
            return Err(SetupError(format!(
                "tracker settings out of range: frame rate {} Hz, lost after {} s, gate {} mm / {} σ (all must be positive)",
                settings.frame_rate_hz, settings.lost_after_s, settings.gate_mm, settings.gate_sigma
            )));
        }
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
            // The profile's marker offsets are used: the device's nominal one at calibration
            // time, or each finger's own, measured by the contact step (with the distal length
            // changed so that distal + offset stays what the calibration measured).
            let profile = hp.clone();
            let phase = PhaseLock { offset: 0, scores: vec![0.0; hd.slots.len()], frames: 0 };
            let mut fold_reach = [0.0; 4];
            let mut bases: Vec<(DVec3, f64)> = Vec::new();
            for lf in &profile.long_fingers {
                if let Some(li) = lf.finger.long_index() {
                    fold_reach[li] = long_finger::fold_distance(&lf.geometry, &lf.coupling_or(profile.coupling));
                    bases.push((lf.geometry.mcp, lf.geometry.straight_distance()));
                }
            }
            if let Some(t) = &profile.thumb {
                bases.push((t.geometry.cmc, t.geometry.straight_distance()));
            }
            let reach_centre = bases.iter().map(|b| b.0).sum::<DVec3>() / bases.len().max(1) as f64;
            let reach_radius = bases.iter().map(|(c, r)| (*c - reach_centre).length() + r).fold(0.0, f64::max) + settings.reach_slack_mm;
            hands.push(HandTracker {
                device: hd.clone(),
                profile,
                long_index,
                markers: [MarkerMemory::default(); 6],
                fold_reach,
                long_ik_seeds: [LongFingerIkSeed::default(); 4],
                thumb_ik_seed: ThumbIkSeed::default(),
                last_result: [None; 5],
                reach_centre,
                reach_radius,
                local: 0,
                thumb_pair: None,
                swap_evidence: [(0.0, 0); 6],
                angle_history: [AngleHistory::default(); 4],
                prediction_mse: PREDICTION_MSE_PRIOR,
                target_pose: None,
                hand_pose: RigidTransform::IDENTITY,
                phase,
            });
        }
        Ok(Tracker {
            hands,
            settings,
            stats: TrackStats::default(),
            assigner: Assigner::new(),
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
        })
    }

    pub fn stats(&self) -> &TrackStats {
        &self.stats
    }

    pub fn settings(&self) -> &TrackerSettings {
        &self.settings
    }

    /// The profiles in use, in device order.
    pub fn profiles(&self) -> impl Iterator<Item = &HandProfile> {
        self.hands.iter().map(|h| &h.profile)
    }

    /// Which marker each identified point of the last processed frame was given to.
    pub fn assignments(&self) -> &[PointAssignment] {
        &self.assignments
    }

    /// The slot phase in use for a hand (device `slot_phase` plus what the phase lock learnt).
    pub fn slot_phase(&self, hand: usize) -> Option<u64> {
        let h = self.hands.get(hand)?;
        Some((h.device.slot_phase + h.phase.offset) % h.device.slots.len() as u64)
    }

    /// A readable account of the last frame's identification: every lit marker with its
    /// prediction (hand coordinates) and its cost for every point in reach, and what it took.
    /// For diagnosing a wrong identification; allocates.
    pub fn explain(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let gate_sigma2 = self.settings.gate_sigma * self.settings.gate_sigma;
        for (r, row) in self.rows.iter().enumerate() {
            let h = &self.hands[row.hand];
            let gate = match row.prediction {
                Some(_) => gate_sigma2 + UNASSIGNED_EXTRA,
                None => PRIOR_PENALTY + PRIOR_GATE,
            };
            let _ = write!(s, "hand {} {:<10}", row.hand, row.marker.name());
            match row.prediction {
                Some((p, var)) => {
                    let _ = write!(s, " predicted [{:.1} {:.1} {:.1}] σ {:.1} mm{}", p.x, p.y, p.z, var.sqrt(), if row.tentative { " (tentative)" } else { "" });
                }
                None => s.push_str(" no track (reach geometry)"),
            }
            let _ = write!(s, ", gate {gate:.1}; costs:");
            for (c, &p_room) in self.points_room.iter().enumerate() {
                let p = h.hand_pose.inverse_transform_point(p_room);
                let cost = row_cost(h, *row, p, &self.settings);
                let taken = if self.taken_by.get(c).copied().flatten() == Some(r) { "*" } else { "" };
                match cost {
                    Some(x) => {
                        let _ = write!(s, " {}:{x:.2}{taken}", self.point_index[c]);
                    }
                    None => {
                        let _ = write!(s, " {}:-", self.point_index[c]);
                    }
                }
            }
            s.push('\n');
        }
        for (c, &p_room) in self.points_room.iter().enumerate() {
            let _ = write!(s, "point {}: room [{:.1} {:.1} {:.1}]", self.point_index[c], p_room.x, p_room.y, p_room.z);
            for (hi, h) in self.hands.iter().enumerate().filter(|(_, h)| h.target_pose.is_some()) {
                let p = h.hand_pose.inverse_transform_point(p_room);
                let _ = write!(s, ", hand {hi} [{:.1} {:.1} {:.1}]", p.x, p.y, p.z);
                if let Some(row) = self.rows.iter().filter(|r| r.hand == hi).find_map(|r| r.prediction) {
                    let _ = write!(s, " ({:.1} mm from the first prediction)", (p - row.0).length());
                }
            }
            s.push('\n');
        }
        s
    }

    /// A warning raised by the last frames (a phase re-lock, a time reset), once.
    pub fn take_warning(&mut self) -> Option<String> {
        self.warning.take()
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
                    hand_pose: RigidTransform::IDENTITY,
                    fingers: h.device.fingers.iter().map(|f| FingerResult::empty(*f)).collect(),
                })
                .collect(),
        }
    }

    /// The frame's time (s), dropping every track when it runs backward or jumps.
    fn advance_clock(&mut self, frame: &Frame) -> f64 {
        let rate = self.settings.frame_rate_hz;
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

    /// Processes one frame into `out` (which must come from [`Tracker::new_result`]).
    pub fn process(&mut self, frame: &Frame, out: &mut FrameResult) {
        let (identified_before, ghosts_before) = (self.stats.identified, self.stats.ghosts);
        self.process_frame(frame, out);
        // Does the profile fit the stream?
        self.fit.begin_frame(self.now, self.hands.len());
        for (hi, h) in self.hands.iter().enumerate() {
            if !out.hands[hi].tracked {
                continue;
            }
            let solvable_thumb = h.device.has_thumb_nail();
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

    fn process_frame(&mut self, frame: &Frame, out: &mut FrameResult) {
        self.stats.frames += 1;
        out.frame = frame.number;
        out.ts = frame.time();
        if out.hands.len() != self.hands.len() {
            *out = self.new_result();
            out.frame = frame.number;
            out.ts = frame.time();
        }
        self.now = self.advance_clock(frame);
        let now = self.now;

        // 1. Target poses.
        for h in &mut self.hands {
            for m in &mut h.markers {
                m.seen = None;
                m.prior = None;
                m.ambiguous = false;
                m.wide_gated = false;
            }
            h.target_pose = None;
            if let Some(b) = frame.body(h.device.target).filter(|b| b.quality >= 0.0) {
                let pose = RigidTransform::from_dtrack(b.position, b.rotation);
                if pose.is_proper(1e-2) && pose.translation.is_finite() {
                    h.target_pose = Some(pose);
                    h.hand_pose = pose.compose(&h.profile.hand_in_target);
                } else {
                    self.stats.target_invalid += 1;
                }
            }
            if h.target_pose.is_none() {
                self.stats.target_missing += 1;
            }
        }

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
        let np = self.points_room.len();
        self.find_candidates();

        // 3. Slot phase lock.
        if !self.settings.strict_phase {
            for hi in 0..self.hands.len() {
                self.update_phase_lock(hi, frame.number);
            }
        }

        // 4. Joint assignment, group by group: hands that can reach a common point are assigned
        //    together, the others alone.
        self.rows.clear();
        self.taken_by.clear();
        self.taken_by.resize(np, None);
        // Hands and points sorted by group, so that each group is one run of each.
        self.hand_order.clear();
        for hi in 0..self.hands.len() {
            if self.hands[hi].target_pose.is_some() {
                let root = self.find(hi);
                self.hand_order.push((root, hi));
            }
        }
        self.hand_order.sort_unstable();
        self.point_order.clear();
        self.point_order.extend(self.point_group.iter().enumerate().filter(|(_, g)| **g != usize::MAX).map(|(pi, g)| (*g, pi)));
        self.point_order.sort_unstable();
        let (mut h0, mut p0) = (0, 0);
        while h0 < self.hand_order.len() {
            let root = self.hand_order[h0].0;
            let h1 = h0 + self.hand_order[h0..].iter().take_while(|(r, _)| *r == root).count();
            while p0 < self.point_order.len() && self.point_order[p0].0 < root {
                p0 += 1;
            }
            let p1 = p0 + self.point_order[p0..].iter().take_while(|(r, _)| *r == root).count();
            self.assign_group(h0..h1, p0..p1, frame.number, now);
            (h0, p0) = (h1, p1);
        }

        // 6. Fold the measurements into the tracks.
        self.assignments.clear();
        let mut assigned = 0u64;
        for c in 0..np {
            let Some(r) = self.taken_by[c] else { continue };
            let row = self.rows[r];
            let p = self.hands[row.hand].hand_pose.inverse_transform_point(self.points_room[c]);
            // A tentative track that took a point its prediction would have gated out took it by
            // the reach geometry: it restarts there.
            let relabelled = row.tentative
                && !self.hands[row.hand].markers[row.marker.index()].wide_gated
                && prediction_cost(&self.hands[row.hand], row, p, &self.settings).is_none();
            if !relabelled {
                self.hands[row.hand].score_predictors(row.marker, p, now, &self.settings);
            }
            let pivot = thumb_pivot(&self.hands[row.hand], row.marker);
            let mem = &mut self.hands[row.hand].markers[row.marker.index()];
            mem.seen = Some(p);
            mem.last_seen = p;
            if mem.track.active && !relabelled {
                let motion = &self.settings.motion;
                if pivot.is_some() {
                    mem.prior = Some((predict_marker(&mem.track, now, motion, pivot).0, now - mem.track.time));
                }
                mem.track.update(p, now, motion);
                mem.updates = mem.updates.saturating_add(1);
            } else {
                mem.track = MarkerTrack::start(p, now, &self.settings.motion);
                mem.updates = 1;
                mem.started = now;
            }
            self.assignments.push(PointAssignment { point: self.point_index[c], hand: row.hand, marker: row.marker });
            assigned += 1;
        }
        self.stats.identified += assigned;
        if self.hands.iter().any(|h| h.target_pose.is_some()) {
            self.stats.ghosts += np as u64 - assigned;
        } else {
            self.stats.points_without_target += np as u64;
        }

        self.relabel_young_tracks(now);

        // Until a thumb pair has confirmed tracks, its two markers are told apart by anatomy: the
        // labelling whose inverse kinematics gives joint angles inside the thumb's range (the
        // reach geometry hardly tells the tip from the nail, 20 mm apart on one phalanx).
        for r in 0..self.rows.len() {
            let row = self.rows[r];
            if row.marker != MarkerSite::ThumbTip || row.confirmed() {
                continue;
            }
            let h = &mut self.hands[row.hand];
            let (ti, ni) = (MarkerSite::ThumbTip.index(), MarkerSite::ThumbNail.index());
            let nail_unconfirmed = self.rows.iter().any(|o| o.hand == row.hand && o.marker == MarkerSite::ThumbNail && !o.confirmed());
            if let (Some(t), Some(a), Some(b), true) = (&h.profile.thumb, h.markers[ti].seen, h.markers[ni].seen, nail_unconfirmed)
                && thumb_implausibility(&t.geometry, b, a) + THUMB_LABEL_MARGIN_DEG < thumb_implausibility(&t.geometry, a, b)
            {
                h.markers.swap(ti, ni);
                swap_assignment_labels(&mut self.assignments, row.hand, MarkerSite::ThumbTip, MarkerSite::ThumbNail);
            }
        }

        // 7. Solve every finger.
        for (hi, h) in self.hands.iter_mut().enumerate() {
            let hand_out = &mut out.hands[hi];
            hand_out.tracked = h.target_pose.is_some();
            hand_out.hand_pose = h.hand_pose;
            if !hand_out.tracked {
                continue;
            }
            for fo in hand_out.fingers.iter_mut() {
                let finger = fo.finger;
                match solve_finger(h, finger, now, &self.settings, &mut self.stats) {
                    Some(mut r) => {
                        if r.state != FingerState::Lost {
                            h.last_result[finger.index()] = Some(r);
                        }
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

    /// Continuity keeps identities through crossings, but it also keeps a wrong first guess: a
    /// finger's marker re-acquired while its neighbour's was hidden. While at least one of two
    /// long fingers' tracks is young, the hand's reach geometry votes, frame by frame, on whether
    /// their two measured markers are swapped; a clear, sustained vote swaps the tracks.
    fn relabel_young_tracks(&mut self, now: f64) {
        let slack = self.settings.reach_slack_mm;
        for (hi, h) in self.hands.iter_mut().enumerate() {
            if h.target_pose.is_none() {
                continue;
            }
            for (k, &(a, b)) in LONG_PAIRS.iter().enumerate() {
                let (ma, mb) = (Finger::LONG[a].tip_marker(), Finger::LONG[b].tip_marker());
                let (Some(pa), Some(pb)) = (h.markers[ma.index()].seen, h.markers[mb.index()].seen) else { continue };
                let young = |m: MarkerSite| now - h.markers[m.index()].started < YOUNG_TRACK_S;
                if !young(ma) && !young(mb) {
                    h.swap_evidence[k] = (0.0, 0);
                    continue;
                }
                let cost = |m: MarkerSite, p: DVec3| prior_cost(h, m, p, slack).unwrap_or(PRIOR_GATE).min(PRIOR_GATE);
                let advantage = cost(ma, pa) + cost(mb, pb) - cost(ma, pb) - cost(mb, pa);
                let (mean, n) = h.swap_evidence[k];
                let n = n + 1;
                let mean = mean + (advantage - mean) / f64::from(n.min(RELABEL_FRAMES));
                h.swap_evidence[k] = (mean, n);
                if n >= RELABEL_FRAMES && mean > RELABEL_EVIDENCE {
                    h.markers.swap(ma.index(), mb.index());
                    h.long_ik_seeds[a] = LongFingerIkSeed::default();
                    h.long_ik_seeds[b] = LongFingerIkSeed::default();
                    h.swap_evidence[k] = (0.0, 0);
                    self.stats.relabels += 1;
                    swap_assignment_labels(&mut self.assignments, hi, ma, mb);
                }
            }
        }
    }

    fn find(&mut self, mut h: usize) -> usize {
        while self.parent[h] != h {
            self.parent[h] = self.parent[self.parent[h]];
            h = self.parent[h];
        }
        h
    }

    /// Fills `candidates` (which tracked hands' reach spheres hold each point, by a grid of
    /// cells twice the largest sphere's radius) and unites the hands that share a point.
    fn find_candidates(&mut self) {
        let nh = self.hands.len();
        self.parent.clear();
        self.parent.extend(0..nh);
        self.candidates.clear();
        self.grid.clear();
        self.point_group.clear();
        self.point_group.resize(self.points_room.len(), usize::MAX);
        let largest = self.hands.iter().filter(|h| h.target_pose.is_some()).map(|h| h.reach_radius).fold(0.0, f64::max);
        if !(largest > 0.0) || self.points_room.is_empty() {
            return;
        }
        let cell = 2.0 * largest;
        let key = |p: DVec3| [(p.x / cell).floor() as i64, (p.y / cell).floor() as i64, (p.z / cell).floor() as i64];
        for (hi, h) in self.hands.iter().enumerate() {
            if h.target_pose.is_none() {
                continue;
            }
            let c = h.hand_pose.transform_point(h.reach_centre);
            let (lo, hi_k) = (key(c - DVec3::splat(h.reach_radius)), key(c + DVec3::splat(h.reach_radius)));
            for x in lo[0]..=hi_k[0] {
                for y in lo[1]..=hi_k[1] {
                    for z in lo[2]..=hi_k[2] {
                        self.grid.push(([x, y, z], hi));
                    }
                }
            }
        }
        self.grid.sort_unstable();
        for (pi, &p) in self.points_room.iter().enumerate() {
            let k = key(p);
            let start = self.grid.partition_point(|(c, _)| *c < k);
            for &(c, hi) in &self.grid[start..] {
                if c != k {
                    break;
                }
                let h = &self.hands[hi];
                if (h.hand_pose.transform_point(h.reach_centre) - p).length_squared() <= h.reach_radius * h.reach_radius {
                    self.candidates.push((hi, pi));
                }
            }
        }
        self.candidates.sort_unstable();
        // Unite the hands of each point.
        for k in 0..self.candidates.len() {
            let (hi, pi) = self.candidates[k];
            match self.point_group[pi] {
                usize::MAX => self.point_group[pi] = hi,
                other => {
                    let (a, b) = (self.find(other), self.find(hi));
                    if a != b {
                        self.parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        for pi in 0..self.points_room.len() {
            if self.point_group[pi] != usize::MAX {
                self.point_group[pi] = self.find(self.point_group[pi]);
            }
        }
    }

    /// Assigns the points of one group (root hand `root`) to the lit markers of its hands.
    fn assign_group(&mut self, hands: std::ops::Range<usize>, points: std::ops::Range<usize>, frame_number: u64, now: f64) {
        self.group_hands.clear();
        for k in hands {
            let hi = self.hand_order[k].1;
            self.hands[hi].local = self.group_hands.len();
            self.group_hands.push(hi);
        }
        self.group_points.clear();
        self.group_points.extend(self.point_order[points].iter().map(|(_, pi)| *pi));
        let gp = self.group_points.len();
        // The group's points in each of its hands' coordinates, where in reach.
        self.group_points_hand.clear();
        self.group_points_hand.resize(self.group_hands.len() * gp, DVec3::NAN);
        for &hi in &self.group_hands {
            let h = &self.hands[hi];
            let from = self.candidates.partition_point(|&(c, _)| c < hi);
            for &(c, pi) in &self.candidates[from..] {
                if c != hi {
                    break;
                }
                if let Ok(lc) = self.group_points.binary_search(&pi) {
                    self.group_points_hand[h.local * gp + lc] = h.hand_pose.inverse_transform_point(self.points_room[pi]);
                }
            }
        }
        // Rows: the lit markers of the group's hands, with their predictions.
        let first_row = self.rows.len();
        let floor2 = self.settings.prediction_floor_mm * self.settings.prediction_floor_mm;
        for &hi in &self.group_hands {
            let h = &mut self.hands[hi];
            let len = h.device.slots.len() as u64;
            let slot = ((frame_number.wrapping_add(h.device.slot_phase).wrapping_add(h.phase.offset)) % len) as usize;
            for &m in &h.device.slots[slot] {
                let pivot = thumb_pivot(h, m);
                let mi = m.index();
                if h.markers[mi].track.active && now - h.markers[mi].track.time > self.settings.lost_after_s {
                    h.markers[mi].track.active = false;
                }
                // A long finger unseen for a while: the prediction it will be solved from (the
                // motion model blended with the other fingers' bending, [`synergy_blend`]) centres
                // its wide gate, widened by how far the two disagree. (Its own gate keeps the
                // motion model: centred on the blend, two fingers side by side in a fist with
                // three slots and faults took each other's points.)
                let synergy = match m.finger().long_index() {
                    Some(li) if h.markers[mi].track.active && !self.settings.hold_last => {
                        let motion = h.markers[mi].track.predict(now, &self.settings.motion).0;
                        synergy_blend(h, li, motion, now).map(|(p, d2)| (p, d2 * GATE_DISAGREEMENT_WEIGHT))
                    }
                    _ => None,
                };
                let mem = &h.markers[mi];
                let wide_gate = (mem.track.active && m.finger().long_index().is_some()).then(|| {
                    let wide = MotionSettings { acceleration_density: self.settings.long_finger_wide_gate_acceleration_density, ..self.settings.motion };
                    let (p, var) = mem.track.predict(now, &wide);
                    match synergy {
                        Some((blend, extra)) => (blend, var + extra + floor2),
                        None => (p, var + floor2),
                    }
                });
                let prediction = mem.track.active.then(|| {
                    let (p, mut var) = predict_marker(&mem.track, now, &self.settings.motion, pivot);
                    if pivot.is_some() {
                        // A thumb marker: its gate grows faster than the motion model assumes.
                        let gate_motion = MotionSettings { acceleration_density: self.settings.thumb_gate_acceleration_density, ..self.settings.motion };
                        var = mem.track.predict(now, &gate_motion).1;
                    }
                    (p, var + floor2)
                });
                let tentative = prediction.is_some() && mem.updates < CONFIRM_UPDATES;
                self.rows.push(Row { hand: hi, local_hand: h.local, marker: m, prediction, tentative, wide_gate });
            }
        }
        let nrows = self.rows.len() - first_row;
        if nrows == 0 || gp == 0 {
            return;
        }
        self.find_thumb_pairs(first_row);
        let settings = self.settings;
        let gate_sigma2 = settings.gate_sigma * settings.gate_sigma;
        let hands = &self.hands;
        let rows = &self.rows[first_row..];
        let points_hand = &self.group_points_hand;
        let row_gate = |r: usize| match rows[r].prediction {
            Some(_) => gate_sigma2 + UNASSIGNED_EXTRA,
            None => PRIOR_PENALTY + PRIOR_GATE,
        };
        let cost = |r: usize, c: usize| {
            let row = rows[r];
            let h = &hands[row.hand];
            let base = row_cost(h, row, points_hand[row.local_hand * gp + c], &settings);
            match (row.marker.finger(), h.thumb_pair) {
                // The thumb's two markers, found as a pair: each row is drawn to its point.
                (Finger::Thumb, Some((tip, nail))) => {
                    let own = if row.marker == MarkerSite::ThumbTip { tip } else { nail };
                    if c == own { Some(base.map_or(PRIOR_PENALTY, |x| x.min(PRIOR_PENALTY))) } else { base.map(|x| x + THUMB_PAIR_MISS) }
                }
                _ => base,
            }
        };
        let assignment = self.assigner.solve_gated(nrows, gp, row_gate, cost);
        for (r, a) in assignment.iter().enumerate() {
            if let Some(lc) = *a {
                self.taken_by[self.group_points[lc]] = Some(first_row + r);
            }
        }
        self.take_in_wide_gate(first_row);
        self.check_group(first_row);
    }

    /// A tracked long-finger marker that took no point may take one beyond its own gate but within
    /// its wide gate ([`TrackerSettings::long_finger_wide_gate_acceleration_density`]): a point no
    /// marker took, that no other lit marker of the group could have taken (its cost within that
    /// marker's gate, or the point inside that marker's wide gate), inside the finger's reach, and
    /// the only such point. Contested points keep
    /// the tight gates, so a finger next to another (a crossing, a fist) never takes its
    /// neighbour's point this way.
    fn take_in_wide_gate(&mut self, first_row: usize) {
        let gp = self.group_points.len();
        let nrows = self.rows.len() - first_row;
        let gate_sigma2 = self.settings.gate_sigma * self.settings.gate_sigma;
        let gate_mm2 = self.settings.gate_mm * self.settings.gate_mm;
        let row_gate = |row: &Row| if row.prediction.is_some() { gate_sigma2 + UNASSIGNED_EXTRA } else { PRIOR_PENALTY + PRIOR_GATE };
        for r in 0..nrows {
            let row = self.rows[first_row + r];
            let (Some(_), Some((pred, wide))) = (row.prediction, row.wide_gate) else { continue };
            if self.group_points.iter().any(|&pi| self.taken_by[pi] == Some(first_row + r)) {
                continue;
            }
            let h = &self.hands[row.hand];
            let mut found = None;
            for lc in 0..gp {
                if self.taken_by[self.group_points[lc]].is_some() {
                    continue;
                }
                let p = self.group_points_hand[row.local_hand * gp + lc];
                let d2 = (p - pred).length_squared();
                if !(d2 <= gate_sigma2 * wide && d2 <= gate_mm2) || prior_cost(h, row.marker, p, self.settings.reach_slack_mm).is_none() {
                    continue;
                }
                let contested = (0..nrows).any(|o| {
                    let other = &self.rows[first_row + o];
                    let in_wide_gate = other.wide_gate.is_some_and(|(c, var)| {
                        let q = self.group_points_hand[other.local_hand * gp + lc];
                        (q - c).length_squared() <= gate_sigma2 * var
                    });
                    o != r && (in_wide_gate || self.assigner.pair_cost(o, lc).is_some_and(|c| c <= row_gate(other)))
                });
                if contested {
                    continue;
                }
                if found.is_some() {
                    // Two candidates: the wide gate cannot tell which.
                    found = None;
                    break;
                }
                found = Some(lc);
            }
            if let Some(lc) = found {
                self.taken_by[self.group_points[lc]] = Some(first_row + r);
                self.hands[row.hand].markers[row.marker.index()].wide_gated = true;
                self.stats.wide_gate += 1;
            }
        }
    }

    /// For each hand of the group whose two thumb markers are lit without confirmed tracks, the
    /// pair of the group's points that best fits a thumb: two points at the markers' fixed
    /// separation (± 6 mm) whose labelling as tip and nail gives thumb joint angles inside the
    /// range of motion. The reach geometry of a single point hardly tells a thumb marker from a
    /// long finger's; the pair does.
    fn find_thumb_pairs(&mut self, first_row: usize) {
        let gp = self.group_points.len();
        for k in 0..self.group_hands.len() {
            let hi = self.group_hands[k];
            self.hands[hi].thumb_pair = None;
            let unconfirmed = |m: MarkerSite| self.rows[first_row..].iter().any(|r| r.hand == hi && r.marker == m && !r.confirmed());
            if !unconfirmed(MarkerSite::ThumbTip) || !unconfirmed(MarkerSite::ThumbNail) {
                continue;
            }
            let h = &self.hands[hi];
            let Some(t) = &h.profile.thumb else { continue };
            let sep = t.geometry.marker_separation();
            let slack = self.settings.reach_slack_mm;
            let mut best = (f64::INFINITY, None);
            for a in 0..gp {
                let pa = self.group_points_hand[h.local * gp + a];
                let Some(ca) = prior_cost(h, MarkerSite::ThumbTip, pa, slack) else { continue };
                for b in 0..gp {
                    let pb = self.group_points_hand[h.local * gp + b];
                    if a == b || !((pa - pb).length() - sep).abs().lt(&THUMB_PAIR_FIND_MM) {
                        continue;
                    }
                    let Some(cb) = prior_cost(h, MarkerSite::ThumbNail, pb, slack) else { continue };
                    let implausible = thumb_implausibility(&t.geometry, pa, pb);
                    if implausible > THUMB_PAIR_IMPLAUSIBLE_DEG {
                        continue;
                    }
                    let score = ca + cb + implausible / THUMB_LABEL_MARGIN_DEG;
                    if score < best.0 {
                        best = (score, Some((a, b)));
                    }
                }
            }
            self.hands[hi].thumb_pair = best.1;
        }
    }

    /// Swaps avoided, ambiguous pairs and impossible thumb pairs in one group's assignment (rows
    /// from `first_row` on; the group's scratch buffers are current).
    fn check_group(&mut self, first_row: usize) {
        let gp = self.group_points.len();
        let nrows = self.rows.len() - first_row;
        // Local column of each row's point.
        let mut column_of = [usize::MAX; 64];
        let checked = nrows.min(column_of.len());
        for (lc, &pi) in self.group_points.iter().enumerate() {
            if let Some(r) = self.taken_by[pi]
                && r - first_row < checked
            {
                column_of[r - first_row] = lc;
            }
        }
        let ph = |row: Row, lc: usize| self.group_points_hand[row.local_hand * gp + lc];
        // The costs the assignment used (row index local to the group).
        let assigner = &self.assigner;
        let cost = |r: usize, lc: usize| assigner.pair_cost(r, lc);
        let mut ambiguous = [false; 64];
        let mut drop = [false; 64];
        for a in 0..checked {
            let ca = column_of[a];
            if ca == usize::MAX {
                continue;
            }
            let ra = self.rows[first_row + a];
            // The point nearest to this marker's prediction went to another marker?
            if let Some((pred, _)) = ra.prediction {
                let mut nearest = (f64::INFINITY, usize::MAX);
                for lc in 0..gp {
                    let d = (ph(ra, lc) - pred).length_squared();
                    if d < nearest.0 {
                        nearest = (d, lc);
                    }
                }
                if nearest.1 != ca && nearest.1 != usize::MAX && self.taken_by[self.group_points[nearest.1]].is_some() {
                    self.stats.swaps_avoided += 1;
                }
            }
            for b in a + 1..checked {
                let cb = column_of[b];
                if cb == usize::MAX {
                    continue;
                }
                let rb = self.rows[first_row + b];
                let (Some(kept_a), Some(kept_b)) = (cost(a, ca), cost(b, cb)) else { continue };
                if let (Some(sw_a), Some(sw_b)) = (cost(a, cb), cost(b, ca))
                    && sw_a + sw_b - (kept_a + kept_b) < AMBIGUITY_MARGIN
                {
                    self.stats.ambiguous += 1;
                    ambiguous[a] = true;
                    ambiguous[b] = true;
                }
                // Two thumb markers of one hand must keep their separation.
                if ra.hand == rb.hand && ra.marker.finger() == Finger::Thumb && rb.marker.finger() == Finger::Thumb {
                    let Some(t) = &self.hands[ra.hand].profile.thumb else { continue };
                    let d = (ph(ra, ca) - ph(rb, cb)).length();
                    if (d - t.geometry.marker_separation()).abs() > THUMB_PAIR_TOLERANCE_MM {
                        // Drop the less likely one: a guess from the reach geometry before a tracked one, else the costlier.
                        let drop_a = match (ra.prediction.is_some(), rb.prediction.is_some()) {
                            (false, true) => true,
                            (true, false) => false,
                            _ => kept_a > kept_b,
                        };
                        drop[if drop_a { a } else { b }] = true;
                        self.stats.thumb_pair_rejections += 1;
                    }
                }
            }
        }
        // Markers without a confirmed track keep the fingers' side-by-side order: of two long
        // fingers of one hand, the one nearer the thumb has the point nearer the thumb. (The reach
        // geometry alone can tie when a finger is abducted toward its neighbour; confirmed tracks
        // are left alone, so fingers that cross while tracked keep their identities.)
        for a in 0..checked {
            for b in a + 1..checked {
                let (ra, rb) = (self.rows[first_row + a], self.rows[first_row + b]);
                let (ca, cb) = (column_of[a], column_of[b]);
                let (Some(la), Some(lb)) = (ra.marker.finger().long_index(), rb.marker.finger().long_index()) else { continue };
                if ra.hand != rb.hand || ca == usize::MAX || cb == usize::MAX || ra.confirmed() || rb.confirmed() || drop[a] || drop[b] {
                    continue;
                }
                let h = &self.hands[ra.hand];
                let Some(side) = h.long_index[la].zip(h.long_index[lb]).map(|(ka, kb)| {
                    (h.profile.long_fingers[ka].geometry.thumbward + h.profile.long_fingers[kb].geometry.thumbward).normalize()
                }) else {
                    continue;
                };
                let (sa, sb) = (ph(ra, ca).dot(side), ph(rb, cb).dot(side));
                // la < lb: finger a is nearer the thumb, so its point should be too.
                let inverted = if la < lb { sa < sb - ORDER_MARGIN_MM } else { sb < sa - ORDER_MARGIN_MM };
                if inverted && cost(a, cb).is_some() && cost(b, ca).is_some() {
                    column_of.swap(a, b);
                    self.taken_by[self.group_points[column_of[a]]] = Some(first_row + a);
                    self.taken_by[self.group_points[column_of[b]]] = Some(first_row + b);
                    self.stats.relabels += 1;
                }
            }
        }
        for r in 0..checked {
            let row = self.rows[first_row + r];
            if ambiguous[r] {
                self.hands[row.hand].markers[row.marker.index()].ambiguous = true;
            }
            if drop[r] {
                self.taken_by[self.group_points[column_of[r]]] = None;
            }
        }
    }

    /// Scores every candidate phase of a hand's schedule on this frame and re-locks when another
    /// explains the points clearly better.
    fn update_phase_lock(&mut self, hi: usize, frame_number: u64) {
        let h = &mut self.hands[hi];
        let len = h.device.slots.len();
        let from = self.candidates.partition_point(|&(c, _)| c < hi);
        let to = self.candidates.partition_point(|&(c, _)| c <= hi);
        if len < 2 || h.target_pose.is_none() || from == to {
            return;
        }
        let base = frame_number.wrapping_add(h.device.slot_phase).wrapping_add(h.phase.offset);
        let window = (8 * len) as f64;
        let alpha = 1.0 / window;
        let cap = PRIOR_GATE;
        let slack = self.settings.reach_slack_mm;
        for k in 0..len {
            let slot = &h.device.slots[((base.wrapping_add(k as u64)) % len as u64) as usize];
            let mut total = 0.0;
            for &(_, pi) in &self.candidates[from..to] {
                let p = h.hand_pose.inverse_transform_point(self.points_room[pi]);
                let best = slot.iter().filter_map(|&m| prior_cost(h, m, p, slack)).fold(cap, f64::min);
                total += best;
            }
            h.phase.scores[k] += alpha * (total - h.phase.scores[k]);
        }
        h.phase.frames += 1;
        if (h.phase.frames as f64) < window {
            return;
        }
        let (best, best_score) = h.phase.scores.iter().copied().enumerate().fold((0, f64::INFINITY), |a, (k, s)| if s < a.1 { (k, s) } else { a });
        let current = h.phase.scores[0];
        if best != 0 && best_score < 0.5 * current && current > 1.0 {
            let old = (h.device.slot_phase + h.phase.offset) % len as u64;
            h.phase.offset = (h.phase.offset + best as u64) % len as u64;
            let new = (h.device.slot_phase + h.phase.offset) % len as u64;
            h.phase.scores.iter_mut().for_each(|s| *s = 0.0);
            h.phase.frames = 0;
            for m in &mut h.markers {
                m.track.active = false;
            }
            self.stats.phase_relocks += 1;
            self.warning = Some(format!(
                "hand {:?}, frame {frame_number}: the markers fit slot phase {new}, not {old} (device restarted or wrong slot_phase?): re-locked; set slot_phase = {new} in the device file, or --strict-phase to forbid this",
                h.device.name
            ));
        }
    }
}

/// Normalised cost of giving point `p` (hand coordinates) to a lit marker, or None if impossible.
fn row_cost(h: &HandTracker, row: Row, p: DVec3, settings: &TrackerSettings) -> Option<f64> {
    if !p.is_finite() {
        return None;
    }
    let prior = prior_cost(h, row.marker, p, settings.reach_slack_mm)?;
    let by_geometry = (prior <= PRIOR_GATE).then_some(PRIOR_PENALTY + prior);
    match (prediction_cost(h, row, p, settings), row.confirmed()) {
        (Some(c), true) => Some(c),
        (None, true) => None,
        (Some(c), false) => Some(by_geometry.map_or(c, |g| g.min(c))),
        (None, false) => by_geometry,
    }
}

/// Cost of `p` given the row's prediction, None without one or beyond `gate_mm`: the negative
/// log-likelihood of a 3-D Gaussian up to a constant, d²/σ² + 3·ln(σ²/σ_floor²), so that of two
/// markers claiming a point the one with the sharper prediction wins at equal normalised distance,
/// plus a weak pull toward the reach geometry ([`ANATOMY_WEIGHT`]).
fn prediction_cost(h: &HandTracker, row: Row, p: DVec3, settings: &TrackerSettings) -> Option<f64> {
    let (pred, var) = row.prediction?;
    let d2 = (p - pred).length_squared();
    if d2 > settings.gate_mm * settings.gate_mm || d2 > settings.gate_sigma * settings.gate_sigma * var {
        return None;
    }
    let floor2 = settings.prediction_floor_mm * settings.prediction_floor_mm;
    let anatomy = prior_cost(h, row.marker, p, settings.reach_slack_mm).unwrap_or(PRIOR_GATE).min(PRIOR_GATE);
    Some(d2 / var + spread_cost(var, floor2) + ANATOMY_WEIGHT * anatomy)
}

/// 3·ln(σ²/σ_floor²): the cost of a prediction's spread.
fn spread_cost(var: f64, floor2: f64) -> f64 {
    3.0 * (var / floor2).max(1.0).ln()
}

/// Normalised reach-geometry cost of point `p` (hand coordinates) for marker `m`, None when out of reach.
fn prior_cost(h: &HandTracker, m: MarkerSite, p: DVec3, slack: f64) -> Option<f64> {
    match m.finger().long_index() {
        Some(li) => {
            let g = &h.profile.long_fingers[h.long_index[li]?].geometry;
            let rel = p - g.mcp;
            let reach = rel.length();
            if reach > g.straight_distance() + slack || reach < h.fold_reach[li] - slack {
                return None;
            }
            let off_plane = rel.dot(g.thumbward) / PLANE_SIGMA_MM;
            Some(off_plane * off_plane)
        }
        None => {
            let t = &h.profile.thumb.as_ref()?.geometry;
            let rel = p - t.cmc;
            let d = rel.length();
            if d > t.straight_distance() + slack {
                return None;
            }
            let expected = if m == MarkerSite::ThumbTip { 0.85 * t.straight_distance() } else { 0.85 * t.straight_distance() - t.marker_separation() };
            let radial = (d - expected) / THUMB_DISTANCE_SIGMA_MM;
            let off_plane = rel.dot(t.plane_normal) / THUMB_PLANE_SIGMA_MM;
            Some(radial * radial + off_plane * off_plane)
        }
    }
}

/// How far (degrees) the thumb's joint angles fall outside their range of motion for a labelling
/// of its two markers ([`thumb::range_violation_deg`]), the plane's sign from the calibrated plane
/// alone: the mirror rule of [`thumb::inverse`] would make a swapped labelling look plausible.
fn thumb_implausibility(geom: &crate::thumb::ThumbGeometry, tip: DVec3, nail: DVec3) -> f64 {
    let mut state = ThumbIkSeed::default();
    match thumb::inverse_sign_continuous(geom, tip, nail, &mut state) {
        Ok(s) => thumb::range_violation_deg(s.pose.mcp_angle.to_degrees(), s.pose.ip_angle.to_degrees()),
        Err(_) => f64::INFINITY,
    }
}

/// Where a long finger's marker stands this frame ([`marker_estimate_by`], predicted straight).
fn marker_estimate(mem: &mut MarkerMemory, now: f64, settings: &TrackerSettings) -> Option<(DVec3, f64)> {
    marker_estimate_by(mem, None, now, settings)
}

/// The thumb's base (hand coordinates) for a thumb marker, about which its prediction swings.
fn thumb_pivot(h: &HandTracker, m: MarkerSite) -> Option<(DVec3, f64)> {
    let g = &h.profile.thumb.as_ref()?.geometry;
    let reach = match m {
        MarkerSite::ThumbTip => g.straight_distance(),
        MarkerSite::ThumbNail => (g.lengths[0] + g.lengths[1] + g.nail[0]).hypot(g.nail[1]),
        _ => return None,
    };
    Some((g.cmc, reach))
}

/// A marker track's prediction at `now` and its variance: on its arc about `pivot` when given
/// ([`MarkerTrack::predict_about`]), else straight.
fn predict_marker(track: &MarkerTrack, now: f64, motion: &MotionSettings, pivot: Option<(DVec3, f64)>) -> (DVec3, f64) {
    match pivot {
        Some((c, reach)) => track.predict_about(now, motion, c, reach),
        None => track.predict(now, motion),
    }
}

/// Where a marker stands this frame: its position for the inverse kinematics and its age (s since
/// measured; 0 when measured now), or None when lost; a thumb marker is predicted on its arc about
/// `pivot` (the CMC, with the marker's reach).
fn marker_estimate_by(mem: &mut MarkerMemory, pivot: Option<(DVec3, f64)>, now: f64, settings: &TrackerSettings) -> Option<(DVec3, f64)> {
    if mem.updates < ACQUIRE_UPDATES {
        // A track's first point may be a reflection: a finger is (re-)acquired on the second.
        mem.smoother.reset();
        return None;
    }
    let (p, age) = match mem.seen {
        Some(z) => (z, 0.0),
        None if mem.track.active && now - mem.track.time <= settings.lost_after_s => {
            let p = if settings.hold_last { mem.last_seen } else { predict_marker(&mem.track, now, &settings.motion, pivot).0 };
            (p, now - mem.track.time)
        }
        None => {
            mem.smoother.reset();
            return None;
        }
    };
    let p = match &settings.smoothing {
        Some(s) => mem.smoother.filter(p, now, s),
        None => p,
    };
    Some((p, age))
}

/// Where a long finger's marker would be if it had bent, since its last measurement at `since`,
/// as much as the hand's other long fingers bent meanwhile (mean change of their MCP flexion, PIP
/// and DIP; its own abduction kept). None when no other finger was measured since.
fn synergy_marker(h: &HandTracker, li: usize, geom: &long_finger::LongFingerGeometry, since: f64) -> Option<DVec3> {
    let (t0, own) = h.angle_history[li].latest()?;
    if (t0 - since).abs() > 1e-9 {
        return None;
    }
    let mut change = [0.0; 4];
    let mut n = 0.0;
    for (k, other) in h.angle_history.iter().enumerate() {
        if k == li {
            continue;
        }
        if let (Some(before), Some((t, now))) = (other.at(since), other.latest())
            && t > since
        {
            for i in [0, 2, 3] {
                change[i] += now[i] - before[i];
            }
            n += 1.0;
        }
    }
    if n == 0.0 {
        return None;
    }
    let angles = long_finger::LongFingerAngles {
        mcp_flexion: own[0] + change[0] / n,
        mcp_abduction: own[1],
        pip: (own[2] + change[2] / n).max(0.0),
        dip: (own[3] + change[3] / n).max(0.0),
    };
    Some(long_finger::forward(geom, &angles).marker)
}

/// A long finger's marker predicted at `now` from its motion model's prediction `motion`, blended
/// with the synergy's ([`synergy_marker`]): ramped in with the age of the marker's last
/// measurement (from [`SYNERGY_FROM_S`], fully at [`SYNERGY_FULL_S`]) and weighted by how well each
/// predicted this hand so far. Also the squared distance (mm²) between the two predictions. None
/// when the marker is too recent or no other finger was measured since.
fn synergy_blend(h: &HandTracker, li: usize, motion: DVec3, now: f64) -> Option<(DVec3, f64)> {
    let since = h.markers[Finger::LONG[li].tip_marker().index()].track.time;
    let age = now - since;
    if age <= SYNERGY_FROM_S {
        return None;
    }
    let geom = &h.profile.long_fingers[h.long_index[li]?].geometry;
    let synergy = synergy_marker(h, li, geom, since)?;
    let ramp = ((age - SYNERGY_FROM_S) / (SYNERGY_FULL_S - SYNERGY_FROM_S)).clamp(0.0, 1.0);
    let [motion_mse, synergy_mse] = h.prediction_mse;
    Some((motion.lerp(synergy, ramp * motion_mse / (motion_mse + synergy_mse)), (synergy - motion).length_squared()))
}

/// Confidence of a finger from the age of its markers (s) and the prediction horizon.
fn age_confidence(ages: &[f64], horizon: f64) -> f64 {
    let oldest = ages.iter().copied().fold(0.0, f64::max);
    let newest = ages.iter().copied().fold(f64::INFINITY, f64::min);
    if oldest == 0.0 {
        1.0
    } else if newest == 0.0 {
        0.8
    } else if horizon > 0.0 {
        (0.8 * (1.0 - oldest / horizon)).clamp(0.05, 0.8)
    } else {
        0.05
    }
}

/// Solves one finger from its current or predicted markers, in hand coordinates.
fn solve_finger(h: &mut HandTracker, finger: Finger, now: f64, settings: &TrackerSettings, stats: &mut TrackStats) -> Option<FingerResult> {
    let hand_coupling: Coupling = h.profile.coupling;
    // Lost: no estimate in the JSONL (`has_joints` false: a frozen pose would be a wrong one),
    // the last one kept in the other fields so that the `gl` output, which must carry every
    // finger, holds it (with the hand's quality lowered by the zero confidence).
    let lost = |h: &HandTracker| {
        h.last_result[finger.index()].map(|mut r| {
            r.state = FingerState::Lost;
            r.confidence = 0.0;
            r.has_joints = false;
            r
        })
    };
    match finger.long_index() {
        Some(li) => {
            let m = finger.tip_marker().index();
            let lf = h.profile.long_fingers[h.long_index[li]?];
            let coupling = lf.coupling_or(hand_coupling);
            let Some((mut marker, age)) = marker_estimate(&mut h.markers[m], now, settings) else { return lost(h) };
            if age > 0.0
                && !settings.hold_last
                && let Some((blend, _)) = synergy_blend(h, li, marker, now)
            {
                marker = blend;
            }
            let ambiguous = h.markers[m].ambiguous;
            match long_finger::inverse(&lf.geometry, &coupling, marker, &mut h.long_ik_seeds[li]) {
                Ok(s) => {
                    let p = s.pose;
                    if age == 0.0 {
                        let a = p.angles;
                        h.angle_history[li].push(now, [a.mcp_flexion, a.mcp_abduction, a.pip, a.dip]);
                    }
                    let mut confidence = age_confidence(&[age], settings.lost_after_s);
                    if ambiguous {
                        confidence *= 0.5;
                    }
                    if s.flags.beyond_fold || s.flags.beyond_straight && s.relative_distance > 1.05 {
                        confidence *= 0.5;
                    }
                    Some(FingerResult {
                        finger,
                        state: if age == 0.0 { FingerState::Measured } else { FingerState::Predicted },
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
            let (ti, ni) = (MarkerSite::ThumbTip.index(), MarkerSite::ThumbNail.index());
            let (tip_pivot, nail_pivot) = (thumb_pivot(h, MarkerSite::ThumbTip), thumb_pivot(h, MarkerSite::ThumbNail));
            let tip = marker_estimate_by(&mut h.markers[ti], tip_pivot, now, settings);
            let nail = marker_estimate_by(&mut h.markers[ni], nail_pivot, now, settings);
            let (Some((mut tip, tip_age)), Some((mut nail, nail_age))) = (tip, nail) else { return lost(h) };
            // One marker measured, the other predicted (time slots): the measured one's innovation,
            // read as a swing of the thumb about its base, turns the other's prediction too (both
            // sit on the distal phalanx; six slots, tip RMS in the frame its partner is measured
            // 3.0 → 2.4 mm).
            if (tip_age > 0.0) != (nail_age > 0.0) && !settings.hold_last {
                let cmc = t.geometry.cmc;
                let (fresh, stale) = if tip_age > 0.0 { (ni, &mut tip) } else { (ti, &mut nail) };
                if let Some(q) = thumb_swing(&h.markers[fresh], cmc, tip_age.max(nail_age)) {
                    *stale = cmc + q * (*stale - cmc);
                }
            }
            // The two markers sit on one phalanx at a fixed separation: a predicted marker is put
            // back at that distance from the other (the measured one, or, both predicted, about
            // their midpoint), so that two independent predictions cannot bend the thumb.
            let sep = t.geometry.marker_separation();
            let w = tip - nail;
            if let Some(dir) = w.try_normalize()
                && (tip_age > 0.0 || nail_age > 0.0)
            {
                match (tip_age > 0.0, nail_age > 0.0) {
                    (true, false) => tip = nail + dir * sep,
                    (false, true) => nail = tip - dir * sep,
                    _ => {
                        let mid = 0.5 * (tip + nail);
                        tip = mid + dir * (0.5 * sep);
                        nail = mid - dir * (0.5 * sep);
                    }
                }
            }
            let ambiguous = h.markers[ti].ambiguous || h.markers[ni].ambiguous;
            match thumb::inverse(&t.geometry, tip, nail, &mut h.thumb_ik_seed) {
                Ok(s) => {
                    let p = s.pose;
                    let mut confidence = age_confidence(&[tip_age, nail_age], settings.lost_after_s);
                    if ambiguous {
                        confidence *= 0.5;
                    }
                    if s.separation_error.abs() > 5.0 || s.flags.beyond_fold {
                        confidence *= 0.5;
                    }
                    Some(FingerResult {
                        finger,
                        state: if tip_age == 0.0 || nail_age == 0.0 { FingerState::Measured } else { FingerState::Predicted },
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

/// The part of a thumb marker's innovation that its partner, predicted over `stale_age` (s), has
/// missed too, as a rotation about the thumb's base `cmc`: the rotation taking the marker's
/// prediction for this frame to its measurement, scaled down by (stale_age / horizon)² (an
/// unknown acceleration's error grows with the square of the horizon: the partner measured one
/// frame ago takes almost none of an innovation gathered over six). None when the marker was
/// not measured with a live track, or either point is at the base.
fn thumb_swing(m: &MarkerMemory, cmc: DVec3, stale_age: f64) -> Option<DQuat> {
    let ((before, horizon), z) = m.prior.zip(m.seen)?;
    let q = DQuat::from_rotation_arc((before - cmc).try_normalize()?, (z - cmc).try_normalize()?);
    let w = (stale_age / horizon).clamp(0.0, 1.0);
    Some(DQuat::IDENTITY.slerp(q, w * w))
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

fn to_room(r: &mut FingerResult, hand_pose: &RigidTransform) {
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

    fn setup() -> (DeviceConfig, Profile, RigidTransform) {
        let device = DeviceConfig::from_toml_str(DEVICE).unwrap();
        let frame = RigidTransform::new(DMat3::from_rotation_x(0.3) * DMat3::from_rotation_z(-0.2), DVec3::new(45.0, 10.0, -30.0));
        let lf = |finger, mcp| LongFingerProfile {
            finger,
            geometry: LongFingerGeometry::new(mcp, DVec3::Z, DVec3::X, 1.0, [45.0, 28.0, 17.0], 6.0),
            tip_radius: 8.0,
            quality: FitQuality::default(),
            coupling: None,
        };
        let profile = Profile {
            hands: vec![HandProfile {
                name: "right".into(),
                side: Side::Right,
                target: 3,
                hand_in_target: frame,
                coupling: Coupling::Paper,
                long_fingers: vec![lf(Finger::Index, DVec3::ZERO), lf(Finger::Middle, DVec3::new(-2.0, -19.0, 0.0))],
                thumb: None,
                up_conditioning: 0.5,
            }],
        };
        (device, profile, frame)
    }

    /// A frame with the target at `target_pose` and the given markers (hand coordinates).
    fn frame(n: u64, target_pose: RigidTransform, hand_frame: RigidTransform, markers: &[DVec3]) -> Frame {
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

    /// The gates (6 σ, mm) of a marker held still at `rest`, measured at the frames `seen` (60 Hz),
    /// predicted at frame `at`: the motion model's own, and the wide gate's (10⁵ mm²/s³), both
    /// with the 3 mm floor. Built from [`MarkerTrack`] alone, beside the tracker.
    fn gates(rest: DVec3, seen: impl Iterator<Item = u64>, at: u64) -> (f64, f64) {
        let s = TrackerSettings::default();
        let mut track: Option<MarkerTrack> = None;
        for n in seen {
            let t = n as f64 / 60.0;
            match &mut track {
                None => track = Some(MarkerTrack::start(rest, t, &s.motion)),
                Some(tr) => tr.update(rest, t, &s.motion),
            }
        }
        let track = track.unwrap();
        let wide = MotionSettings { acceleration_density: s.long_finger_wide_gate_acceleration_density, ..s.motion };
        let gate = |m: &MotionSettings| s.gate_sigma * (track.predict(at as f64 / 60.0, m).1 + s.prediction_floor_mm.powi(2)).sqrt();
        (gate(&s.motion), gate(&wide))
    }

    /// A tracked index finger unseen for 100 ms (five datagrams lost) reappears 30 mm along its
    /// arc: beyond its own gate, inside the wide one. Alone, the point is the index's; with the
    /// wide gate switched off (the motion model's density) it is a ghost.
    #[test]
    fn an_uncontested_point_beyond_the_gate_is_taken_in_the_wide_gate() {
        let (device, profile, hand_frame) = setup();
        let target = RigidTransform::new(DMat3::from_rotation_y(0.7), DVec3::new(100.0, 200.0, 1000.0));
        let (gi, gm) = (profile.hands[0].long_fingers[0].geometry, profile.hands[0].long_fingers[1].geometry);
        let rest = pose(&gi, 0.3, 0.3).marker;
        let moved = pose(&gi, 0.3 + 0.4, 0.3).marker;
        let jump = (moved - rest).length();
        let (tight, wide) = gates(rest, (0..=40).step_by(2), 46);
        assert!(jump > tight && jump < wide, "the jump {jump:.1} mm lies between the gates {tight:.1} and {wide:.1} mm");
        for (density, taken) in [(LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY, true), (MotionSettings::default().acceleration_density, false)] {
            let settings = TrackerSettings { long_finger_wide_gate_acceleration_density: density, ..TrackerSettings::default() };
            let mut t = Tracker::new(&device, &profile, settings).unwrap();
            let mut out = t.new_result();
            // Even frames light the index, odd frames the middle; frames 41–45 are lost.
            for n in 0..=40 {
                let m = if n % 2 == 0 { rest } else { pose(&gm, 0.3, 0.3).marker };
                t.process(&frame(n, target, hand_frame, &[m]), &mut out);
            }
            assert_eq!(t.stats().ghosts, 0);
            t.process(&frame(46, target, hand_frame, &[moved]), &mut out);
            if taken {
                assert_eq!(t.assignments(), &[PointAssignment { point: 0, hand: 0, marker: MarkerSite::Index }]);
                assert_eq!((t.stats().wide_gate, t.stats().ghosts), (1, 0));
                let tip = out.hands[0].fingers[0].joints[3];
                assert_eq!(out.hands[0].fingers[0].state, FingerState::Measured);
                assert!((tip - target.compose(&hand_frame).transform_point(pose(&gi, 0.7, 0.3).tip)).length() < 1e-3, "{tip}");
            } else {
                assert!(t.assignments().is_empty());
                assert_eq!((t.stats().wide_gate, t.stats().ghosts), (0, 1));
            }
        }
    }

    /// Two tracked fingers lit together, both unseen for 100 ms, and one point beyond both their
    /// own gates but inside both wide gates: the wide gate cannot tell whose it is, so neither
    /// takes it (a ghost) — a wider gate never hands a finger its neighbour's point.
    #[test]
    fn a_contested_point_keeps_the_tight_gates() {
        let (_, profile, hand_frame) = setup();
        let device = DeviceConfig::from_toml_str(&DEVICE.replace(r#"slots = [["index"], ["middle"]]"#, r#"slots = [["index", "middle"]]"#)).unwrap();
        let target = RigidTransform::new(DMat3::from_rotation_y(0.7), DVec3::new(100.0, 200.0, 1000.0));
        let (gi, gm) = (profile.hands[0].long_fingers[0].geometry, profile.hands[0].long_fingers[1].geometry);
        let (ri, rm) = (pose(&gi, 0.3, 0.3).marker, pose(&gm, 0.3, 0.3).marker);
        // Between the two markers, moved along the index's arc.
        let p = 0.5 * (ri + rm) + (pose(&gi, 0.65, 0.3).marker - ri);
        let (tight, wide) = gates(ri, 0..=40, 46);
        for d in [(p - ri).length(), (p - rm).length()] {
            assert!(d > tight && d < wide, "{d:.1} mm lies between the gates {tight:.1} and {wide:.1} mm");
        }
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        for n in 0..=40 {
            t.process(&frame(n, target, hand_frame, &[ri, rm]), &mut out);
        }
        t.process(&frame(46, target, hand_frame, &[p]), &mut out);
        assert!(t.assignments().is_empty(), "{:?}", t.assignments());
        assert_eq!((t.stats().wide_gate, t.stats().ghosts), (0, 1));
    }

    #[test]
    fn measured_then_predicted_by_time_slot_in_room_coordinates() {
        let (device, profile, hand_frame) = setup();
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        let target = RigidTransform::new(DMat3::from_rotation_y(0.7), DVec3::new(100.0, 200.0, 1000.0));
        let gi = profile.hands[0].long_fingers[0].geometry;
        let gm = profile.hands[0].long_fingers[1].geometry;
        let pi = pose(&gi, 0.5, 0.4);
        let pm = pose(&gm, 0.2, 0.6);
        let room = target.compose(&hand_frame);
        // Even frames light the index (slot 0), odd frames the middle. A finger is acquired on its
        // first point and reported from its second.
        t.process(&frame(0, target, hand_frame, &[pi.marker]), &mut out);
        assert!(out.hands[0].tracked);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Lost);
        assert_eq!(t.assignments(), &[PointAssignment { point: 0, hand: 0, marker: MarkerSite::Index }]);
        t.process(&frame(1, target, hand_frame, &[pm.marker]), &mut out);
        t.process(&frame(2, target, hand_frame, &[pi.marker]), &mut out);
        let index = &out.hands[0].fingers[0];
        assert_eq!((index.finger, index.state, index.confidence), (Finger::Index, FingerState::Measured, 1.0));
        for (got, want) in index.joints.iter().zip([pi.mcp, pi.pip, pi.dip, pi.tip]) {
            assert!((*got - room.transform_point(want)).length() < 1e-6, "{got} vs {want}");
        }
        t.process(&frame(3, target, hand_frame, &[pm.marker]), &mut out);
        let hand = &out.hands[0];
        assert_eq!(hand.fingers[0].state, FingerState::Predicted);
        assert!(hand.fingers[0].confidence < 1.0 && hand.fingers[0].confidence > 0.0);
        assert_eq!(hand.fingers[1].state, FingerState::Measured);
        assert!((hand.fingers[1].joints[3] - room.transform_point(pm.tip)).length() < 1e-6);
        // A still marker is predicted where it was.
        assert!((hand.fingers[0].joints[3] - room.transform_point(pi.tip)).length() < 1e-3);
        assert_eq!(t.stats().measured[Finger::Index.index()], 1);
        assert_eq!(t.stats().predicted[Finger::Index.index()], 1);
    }

    /// A finger flexing at 1.5 rad/s (its marker moving about 130 mm/s), its marker seen every
    /// other frame, is predicted in between far better than by holding the marker: the motion
    /// model at work.
    #[test]
    fn a_moving_marker_is_predicted_between_its_updates() {
        let (device, profile, hand_frame) = setup();
        let target = RigidTransform::new(DMat3::IDENTITY, DVec3::new(0.0, 0.0, 1000.0));
        let room = target.compose(&hand_frame);
        let gi = profile.hands[0].long_fingers[0].geometry;
        let gm = profile.hands[0].long_fingers[1].geometry;
        let still = pose(&gm, 0.2, 0.6).marker;
        let at = |n: u64| pose(&gi, 0.3 + 1.5 * n as f64 / 60.0, 0.4);
        let tip_error = |hold: bool| {
            let mut t = Tracker::new(&device, &profile, TrackerSettings { hold_last: hold, ..TrackerSettings::default() }).unwrap();
            let mut out = t.new_result();
            let mut worst: f64 = 0.0;
            for n in 0..40u64 {
                let marker = if n % 2 == 0 { at(n).marker } else { still };
                t.process(&frame(n, target, hand_frame, &[marker]), &mut out);
                if n % 2 == 1 && n > 12 {
                    assert_eq!(out.hands[0].fingers[0].state, FingerState::Predicted, "frame {n}");
                    worst = worst.max((out.hands[0].fingers[0].joints[3] - room.transform_point(at(n).tip)).length());
                }
            }
            worst
        };
        let (predicted, held) = (tip_error(false), tip_error(true));
        assert!(predicted < 0.5 && held > 1.5, "predicted {predicted:.3} mm, held {held:.3} mm");
    }

    /// With smoothing on, a still finger's noisy marker gives a steadier tip than raw; off (the
    /// default) the output follows the marker exactly.
    #[test]
    fn smoothing_steadies_a_still_finger() {
        let (device, profile, hand_frame) = setup();
        let target = RigidTransform::new(DMat3::IDENTITY, DVec3::new(0.0, 0.0, 1000.0));
        let gi = profile.hands[0].long_fingers[0].geometry;
        let gm = profile.hands[0].long_fingers[1].geometry;
        let rest = pose(&gi, 0.4, 0.3);
        let still = pose(&gm, 0.2, 0.6).marker;
        // ±0.5 mm alternating noise on each axis, deterministic.
        let noisy = |n: u64| rest.marker + DVec3::new(0.5, -0.5, 0.5) * if (n / 2).is_multiple_of(2) { 1.0 } else { -1.0 };
        let jitter = |smoothing: Option<OneEuroSettings>| {
            let mut t = Tracker::new(&device, &profile, TrackerSettings { smoothing, ..TrackerSettings::default() }).unwrap();
            let mut out = t.new_result();
            let room = target.compose(&hand_frame);
            let mut worst: f64 = 0.0;
            for n in 0..400u64 {
                let marker = if n % 2 == 0 { noisy(n) } else { still };
                t.process(&frame(n, target, hand_frame, &[marker]), &mut out);
                if n > 300 && n % 2 == 0 {
                    worst = worst.max((out.hands[0].fingers[0].joints[3] - room.transform_point(rest.tip)).length());
                }
            }
            worst
        };
        let (raw, smooth) = (jitter(None), jitter(Some(OneEuroSettings::default())));
        assert!(raw > 0.5 && smooth < 0.3 * raw, "raw {raw:.3} mm, smoothed {smooth:.3} mm");
    }

    #[test]
    fn bad_input_is_counted_and_tracking_goes_on() {
        let (device, profile, hand_frame) = setup();
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        let target = RigidTransform::new(DMat3::IDENTITY, DVec3::new(0.0, 0.0, 1000.0));
        let gi = profile.hands[0].long_fingers[0].geometry;
        let p = pose(&gi, 0.3, 0.3);
        // A NaN point and a far ghost beside the real marker (acquired here, reported from its
        // second point).
        let mut f = frame(0, target, hand_frame, &[p.marker]);
        f.markers.push(Marker { id: 7, quality: 1.0, position: [f64::NAN, 0.0, 0.0] });
        f.markers.push(Marker { id: 8, quality: 1.0, position: [5000.0, 0.0, 0.0] });
        t.process(&f, &mut out);
        t.process(&frame(2, target, hand_frame, &[p.marker]), &mut out);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Measured);
        assert_eq!(t.stats().non_finite_points, 1);
        assert_eq!(t.stats().ghosts, 1);
        // Target missing: not tracked, fingers not written.
        let mut f = frame(4, target, hand_frame, &[p.marker]);
        f.bodies.clear();
        t.process(&f, &mut out);
        assert!(!out.hands[0].tracked);
        // Target with quality < 0, and one whose rotation is not a rotation.
        let mut f = frame(6, target, hand_frame, &[p.marker]);
        f.bodies[0].quality = -1.0;
        t.process(&f, &mut out);
        assert!(!out.hands[0].tracked);
        let mut f = frame(8, target, hand_frame, &[p.marker]);
        f.bodies[0].rotation = [2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        t.process(&f, &mut out);
        assert!(!out.hands[0].tracked);
        assert_eq!(t.stats().target_missing, 3);
        assert_eq!(t.stats().target_invalid, 1);
        // The marker on its MCP: farther than the gate from its prediction, so a ghost ...
        t.process(&frame(10, target, hand_frame, &[gi.mcp]), &mut out);
        // 1 far ghost + this one; the 3 points of frames without a usable target are counted apart.
        assert_eq!(t.stats().ghosts, 2);
        assert_eq!(t.stats().points_without_target, 3);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Predicted);
        // ... and with a wide gate still impossible: closer to the MCP than the finger can fold.
        let mut t = Tracker::new(&device, &profile, TrackerSettings { gate_mm: 500.0, gate_sigma: 1e3, ..Default::default() }).unwrap();
        t.process(&frame(0, target, hand_frame, &[p.marker]), &mut out);
        t.process(&frame(2, target, hand_frame, &[p.marker]), &mut out);
        t.process(&frame(8, target, hand_frame, &[gi.mcp]), &mut out);
        assert_eq!(t.stats().ghosts, 1);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Predicted);
        assert!(out.hands[0].fingers[0].joints[3].is_finite());
        // And it recovers.
        t.process(&frame(10, target, hand_frame, &[p.marker]), &mut out);
        assert_eq!(out.hands[0].fingers[0].state, FingerState::Measured);
        assert_eq!(t.stats().frames, 4);
    }

    /// N hands of one device (one target each) on a 250 mm grid, every hand's two markers in one
    /// stream: each point goes to its own hand and finger, from the first frame on.
    #[test]
    fn many_hands_in_one_stream_get_their_own_points() {
        let (_, one, hand_frame) = setup();
        let n = 40;
        let mut toml = String::new();
        let mut profile = Profile { hands: Vec::new() };
        for k in 0..n {
            toml.push_str(&format!(
                "[[hand]]\nname = \"h{k}\"\nside = \"right\"\ntarget = {k}\nfingers = [\"index\", \"middle\"]\ntip_offset_mm = 6.0\nslots = [[\"index\", \"middle\"]]\n"
            ));
            let mut h = one.hands[0].clone();
            h.name = format!("h{k}");
            h.target = k;
            profile.hands.push(h);
        }
        let device = DeviceConfig::from_toml_str(&toml).unwrap();
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        let gi = one.hands[0].long_fingers[0].geometry;
        let gm = one.hands[0].long_fingers[1].geometry;
        for step in 0..3u64 {
            let mut f = Frame { number: step, ts: Some(step as f64 / 60.0), ..Frame::default() };
            let mut truth = Vec::new();
            for k in 0..n {
                let target = RigidTransform::new(DMat3::from_rotation_z(0.1 * k as f64), DVec3::new(250.0 * (k % 8) as f64, 250.0 * (k / 8) as f64, 1000.0));
                f.bodies.push(Body { id: k, quality: 1.0, position: target.translation.to_array(), rotation: target.rotation.to_cols_array() });
                let room = target.compose(&hand_frame);
                let flex = 0.2 + 0.01 * (k as f64 + step as f64);
                for (geom, marker) in [(&gi, MarkerSite::Index), (&gm, MarkerSite::Middle)] {
                    let p = pose(geom, flex, 0.3);
                    truth.push((k as usize, marker));
                    f.markers.push(Marker { id: f.markers.len() as u32, quality: 1.0, position: room.transform_point(p.marker).to_array() });
                }
            }
            // Shuffle deterministically: reverse.
            f.markers.reverse();
            truth.reverse();
            t.process(&f, &mut out);
            assert_eq!(t.assignments().len(), 2 * n as usize, "step {step}: {}", t.stats());
            for a in t.assignments() {
                assert_eq!((a.hand, a.marker), truth[a.point], "step {step}");
            }
        }
        assert_eq!(t.stats().ghosts, 0);
    }

    /// Garbage in, never a panic: random points (NaN, infinite, huge, clustered on the hand),
    /// targets with odd rotations and qualities, frame counters and time stamps jumping backward
    /// and forward; every frame gives a result and the counters add up.
    #[test]
    fn random_input_never_panics() {
        let (device, profile, hand_frame) = setup();
        let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut out = t.new_result();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut points = 0u64;
        for n in 0..3000u64 {
            let number = if next() < 0.05 { (next() * 1e6) as u64 } else { n };
            let ts = match (next() * 10.0) as u32 {
                0 => None,
                1 => Some(f64::NAN),
                2 => Some(-(next() * 100.0)),
                _ => Some(n as f64 / 60.0),
            };
            let target = RigidTransform::new(DMat3::from_rotation_z(next() * 6.0), DVec3::new(next() * 100.0, 0.0, 1000.0));
            let room = target.compose(&hand_frame);
            let mut f = Frame { number, ts, ..Frame::default() };
            let mut rotation = target.rotation.to_cols_array();
            if next() < 0.05 {
                rotation[(next() * 9.0) as usize] = [f64::NAN, f64::INFINITY, 3.0, 0.0][(next() * 4.0) as usize];
            }
            if next() < 0.95 {
                f.bodies.push(Body { id: 3, quality: if next() < 0.05 { -1.0 } else { next() }, position: target.translation.to_array(), rotation });
            }
            for _ in 0..(next() * 8.0) as usize {
                let local = DVec3::new(next() * 200.0 - 50.0, next() * 200.0 - 100.0, next() * 200.0 - 100.0);
                let mut p = room.transform_point(local).to_array();
                if next() < 0.05 {
                    p[(next() * 3.0) as usize] = [f64::NAN, f64::INFINITY, -1e300, 1e300][(next() * 4.0) as usize];
                }
                f.markers.push(Marker { id: 1, quality: 1.0, position: p });
                points += 1;
            }
            t.process(&f, &mut out);
            assert_eq!(out.frame, number);
            for finger in &out.hands[0].fingers {
                if finger.has_joints {
                    assert!(finger.joints.iter().all(|j| j.is_finite()), "frame {n}: non-finite joint");
                }
                assert!((0.0..=1.0).contains(&finger.confidence));
            }
        }
        let s = t.stats();
        assert_eq!(s.frames, 3000);
        assert_eq!(s.identified + s.ghosts + s.points_without_target + s.non_finite_points, points, "{s}");
    }

    /// A thumb marker predicted 90 mm from the CMC and measured 30° farther round it: a partner
    /// predicted over the same horizon is turned by the whole 30°, one predicted over half of it
    /// by a quarter (7.5°), about the same axis; without a prediction before the measurement, no
    /// turn.
    #[test]
    fn a_measured_thumb_marker_turns_its_partner_about_the_cmc() {
        let cmc = DVec3::new(5.0, -3.0, 2.0);
        let angle = 30f64.to_radians();
        let mut m = MarkerMemory {
            prior: Some((cmc + DVec3::new(90.0, 0.0, 0.0), 0.1)),
            seen: Some(cmc + 90.0 * DVec3::new(angle.cos(), 0.0, angle.sin())),
            ..MarkerMemory::default()
        };
        let partner = DVec3::new(70.0, 10.0, 0.0);
        let turned_by = |q: DQuat| {
            let (a, b) = (partner.normalize(), (q * partner).normalize());
            (a.dot(b).clamp(-1.0, 1.0).acos().to_degrees(), (q * partner).length())
        };
        let full = thumb_swing(&m, cmc, 0.1).unwrap();
        let (axis, turn) = full.to_axis_angle();
        assert!((turn.to_degrees() - 30.0).abs() < 1e-9 && (axis - DVec3::NEG_Y).length() < 1e-9, "{axis} {turn}");
        // A point on the axis' perpendicular plane turns by the full angle, lengths kept.
        let (deg, len) = turned_by(full);
        assert!(deg > 0.0 && deg <= 30.0 + 1e-9 && (len - partner.length()).abs() < 1e-9, "{deg}");
        let quarter = thumb_swing(&m, cmc, 0.05).unwrap();
        assert!((quarter.to_axis_angle().1.to_degrees() - 7.5).abs() < 1e-9);
        // Older than the horizon: capped at the whole innovation.
        assert!((thumb_swing(&m, cmc, 0.3).unwrap().to_axis_angle().1.to_degrees() - 30.0).abs() < 1e-9);
        m.prior = None;
        assert!(thumb_swing(&m, cmc, 0.1).is_none());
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
