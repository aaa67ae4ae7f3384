//! Scenarios and their simulation: DTrack frames as the tracker would receive them, and the
//! noiseless truth of every joint.

use crate::faults::{FaultLog, Faults, GHOST_CENTRE_MM};
use crate::anatomy::HandKind;
use crate::contact::ContactMotion;
use crate::hand::SimHand;
use crate::truth_angles;
use crate::motion::{CalibrationMotion, CalibrationPhase, HandAngles, PairMotion, RoomMotion};
use crate::rng::Rng;
use crate::routine::{Motion, Routine, hand_points};
use fingertrack_core::RigidTransform;
use fingertrack_core::output::{AnglesZero, FingerAngles, FingerLengths, FingerResult, FingerState, FrameResult, HandResult, ThumbDegrees, write_jsonl};
use fingertrack_core::{Finger, MarkerSite, Side};
use fingertrack_dtrack::{Body, Frame, Marker, write_frame};
use glam::{DMat3, DQuat, DVec3};
use std::fmt::Write as _;
use std::path::Path;

/// Timestamp of time 0 of a simulation (s since midnight, the `ts` line): 10:00 in the morning.
pub const TS_ORIGIN: f64 = 36000.0;

/// Everything that defines one simulated session.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub seed: u64,
    /// Camera frame rate (Hz).
    pub rate_hz: f64,
    pub side: Side,
    /// Hand size relative to the adult mean.
    pub scale: f64,
    /// Calibration duration (s): 4/7 long-finger sprawl, then 3/7 thumb circling.
    pub calibration_s: f64,
    /// Seconds of the optional third calibration phase after `calibration_s`, the thumb bending
    /// at its MCP with its base still ([`CalibrationPhase::ThumbBend`]); 0 (default) = none.
    pub calibration_thumb_bend_s: f64,
    /// Seconds of the optional fourth calibration phase after the third (phalanx proportions and
    /// coupling): first
    /// half each long finger bends its DIP with its middle phalanx held
    /// ([`CalibrationPhase::DipHold`]), second half all long fingers curl
    /// ([`CalibrationPhase::Curl`]); 0 (default) = none.
    pub calibration_curl_s: f64,
    /// Seconds of the optional last calibration phase, the contact step
    /// ([`CalibrationPhase::Contact`], [`crate::contact::ContactMotion`]: each finger's pad pressed
    /// on a table, then thumb–finger pinches), after every other phase; 0 (default) = none.
    pub calibration_contact_s: f64,
    /// Seconds of the optional flat-hand hold before the sprawl ([`CalibrationPhase::Flat`]): the
    /// hand still, every long finger at zero flexion, abduction, PIP and DIP (flat and together),
    /// the thumb at rest, blending into the sprawl's first pose over its last
    /// [`FLAT_BLEND_S`] s; 0 (default) = none.
    pub calibration_flat_s: f64,
    /// Tracking duration (s).
    pub tracking_s: f64,
    /// Per-axis Gaussian noise of each reported marker position (mm).
    pub marker_noise_mm: f64,
    /// Per-axis Gaussian noise of the reported target position (mm).
    pub target_noise_mm: f64,
    /// RMS angle of the random rotation applied to the reported target rotation (degrees).
    pub target_noise_deg: f64,
    pub tip_offset_mm: f64,
    pub thumb_nail_mm: [f64; 2],
    /// The time-division schedule: frame `fr n` lights `slots[(n + slot_phase) mod len]`.
    pub slots: Vec<Vec<MarkerSite>>,
    pub slot_phase: u64,
    /// Frame counter of the first calibration datagram.
    pub first_frame: u64,
    /// When false the hand target stays at its base pose (one hand; two hands always move).
    pub room_motion: bool,
    /// What the hands do while tracked.
    pub routine: Routine,
    /// Faults injected into the tracking frames.
    pub faults: Faults,
    /// The kind of hand [`simulate`] and [`simulate_pair`] draw: the paper's model (default) or a
    /// realistic one ([`crate::anatomy`]).
    pub hand: HandKind,
    /// Speed factor of the tracked routine (2 = everything twice as fast; the calibration motion
    /// keeps its pace): the routine is evaluated at `speed ×` the time since the first tracking frame.
    pub speed: f64,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            seed: 1,
            rate_hz: 120.0,
            side: Side::Right,
            scale: 1.0,
            calibration_s: 14.0,
            calibration_thumb_bend_s: 0.0,
            calibration_curl_s: 0.0,
            calibration_contact_s: 0.0,
            calibration_flat_s: 0.0,
            tracking_s: 20.0,
            marker_noise_mm: 0.25,
            target_noise_mm: 0.1,
            target_noise_deg: 0.03,
            tip_offset_mm: 6.0,
            thumb_nail_mm: [10.0, 7.0],
            slots: MarkerSite::ALL.iter().map(|m| vec![*m]).collect(),
            slot_phase: 0,
            first_frame: 1000,
            room_motion: true,
            routine: Routine::Free,
            faults: Faults::default(),
            hand: HandKind::Model,
            speed: 1.0,
        }
    }
}

/// Which calibration motions a session records: the paper's alone, or with every optional step
/// after it. Individual step durations can still be set on the scenario afterwards.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CalibrationSteps {
    /// The paper's calibration motion only: the long fingers' sprawl, then the thumb circling
    /// (every optional phase 0 s). calibrate then keeps the paper model's φ proportions, the
    /// paper's coupling, equal thumb links and the device's nominal marker offset.
    Paper,
    /// The paper's motion, then every optional step: thumb bending
    /// ([`CalibrationSteps::THUMB_BEND_S`]), DIP hold and curl ([`CalibrationSteps::CURL_S`]),
    /// contact ([`CalibrationSteps::CONTACT_S`]).
    All,
}

impl CalibrationSteps {
    /// Seconds of the thumb-bending phase in [`CalibrationSteps::All`].
    pub const THUMB_BEND_S: f64 = 5.0;
    /// Seconds of the DIP-hold and curl phase in [`CalibrationSteps::All`].
    pub const CURL_S: f64 = 40.0;
    /// Seconds of the contact phase in [`CalibrationSteps::All`].
    pub const CONTACT_S: f64 = 27.0;
    pub const ALL: [CalibrationSteps; 2] = [CalibrationSteps::Paper, CalibrationSteps::All];

    /// `"paper"` or `"all"`.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationSteps::Paper => "paper",
            CalibrationSteps::All => "all",
        }
    }

    /// The preset of a name ([`CalibrationSteps::name`]).
    pub fn from_name(name: &str) -> Option<CalibrationSteps> {
        CalibrationSteps::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Seconds of the optional phases: [thumb bending, DIP hold + curl, contact].
    pub fn optional_s(self) -> [f64; 3] {
        match self {
            CalibrationSteps::Paper => [0.0; 3],
            CalibrationSteps::All => [CalibrationSteps::THUMB_BEND_S, CalibrationSteps::CURL_S, CalibrationSteps::CONTACT_S],
        }
    }
}

impl std::fmt::Display for CalibrationSteps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Scenario {
    /// The markers lit in frame `fr n` (the slot of [`fingertrack_core::device::slot_of_frame`]).
    pub fn lit_markers(&self, frame: u64) -> &[MarkerSite] {
        &self.slots[fingertrack_core::device::slot_of_frame(frame, self.slot_phase, self.slots.len())]
    }

    /// The scenario with the optional calibration phases of a preset (the paper's sprawl and
    /// circling, `calibration_s`, are kept either way).
    pub fn with_calibration_steps(mut self, steps: CalibrationSteps) -> Self {
        [self.calibration_thumb_bend_s, self.calibration_curl_s, self.calibration_contact_s] = steps.optional_s();
        self
    }

    /// Every optional calibration step after the paper's motion ([`CalibrationSteps::All`]).
    pub fn with_all_calibration_steps(self) -> Self {
        self.with_calibration_steps(CalibrationSteps::All)
    }

    /// The preset the optional phases match exactly, if any.
    pub fn calibration_steps(&self) -> Option<CalibrationSteps> {
        let have = [self.calibration_thumb_bend_s, self.calibration_curl_s, self.calibration_contact_s];
        CalibrationSteps::ALL.into_iter().find(|c| c.optional_s() == have)
    }

    /// Frames of the paper's calibration motion (sprawl and thumb circling) at the start of each
    /// hand's calibration recording. The optional phases only follow it, so these first frames
    /// are the same whatever optional phases the scenario has: the recording the paper's
    /// calibration alone would give.
    pub fn paper_calibration_frames(&self) -> usize {
        self.frames(self.calibration_flat_s + self.calibration_s)
    }

    /// Passive markers: one slot holding every marker, all visible in every frame.
    pub fn passive(mut self) -> Self {
        self.slots = vec![MarkerSite::ALL.to_vec()];
        self
    }

    /// No noise at all (markers, target position, target rotation).
    pub fn noiseless(mut self) -> Self {
        self.marker_noise_mm = 0.0;
        self.target_noise_mm = 0.0;
        self.target_noise_deg = 0.0;
        self
    }

    /// The device file (docs/device.md) of this scenario's hand: name and side `"right"` or
    /// `"left"`, target 0, all five fingers.
    pub fn device_toml(&self) -> String {
        device_toml(self.side.name(), self.side, 0, &Finger::ALL, self)
    }

    /// The device file for a given hand (its name, side, target and fingers) with this
    /// scenario's offsets and schedule.
    pub fn device_toml_for(&self, hand: &SimHand) -> String {
        device_toml(&hand.name, hand.side, hand.target_id, &hand.fingers(), self)
    }

    fn frames(&self, seconds: f64) -> usize {
        (seconds * self.rate_hz).round().max(0.0) as usize
    }
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

const DEVICE_HEADER: &str = "# Written by fingertrack-sim.\n";

fn device_toml(name: &str, side: Side, target: u32, fingers: &[Finger], s: &Scenario) -> String {
    let mut out = String::from(DEVICE_HEADER);
    device_hand_toml(&mut out, name, side, target, fingers, s);
    out
}

/// Appends one `[[hand]]` table.
fn device_hand_toml(out: &mut String, name: &str, side: Side, target: u32, fingers: &[Finger], s: &Scenario) {
    device_hand_toml_for(out, name, side, target, fingers, s.tip_offset_mm, s.thumb_nail_mm, &s.slots, s.slot_phase);
}

/// Appends one `[[hand]]` table with these offsets and this schedule.
#[allow(clippy::too_many_arguments)]
pub(crate) fn device_hand_toml_for(
    out: &mut String,
    name: &str,
    side: Side,
    target: u32,
    fingers: &[Finger],
    tip_offset_mm: f64,
    thumb_nail_mm: [f64; 2],
    schedule: &[Vec<MarkerSite>],
    slot_phase: u64,
) {
    let list = |names: &mut dyn Iterator<Item = &'static str>| names.map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ");
    let slots = schedule.iter().map(|slot| format!("[{}]", list(&mut slot.iter().map(|m| m.name())))).collect::<Vec<_>>().join(", ");
    out.push_str("[[hand]]\n");
    let _ = writeln!(out, "name = {}", toml_string(name));
    let _ = writeln!(out, "side = \"{}\"", side.name());
    let _ = writeln!(out, "target = {target}");
    let _ = writeln!(out, "fingers = [{}]", list(&mut fingers.iter().map(|f| f.name())));
    let _ = writeln!(out, "tip_offset_mm = {tip_offset_mm:?}");
    let _ = writeln!(out, "thumb_nail_mm = [{:?}, {:?}]", thumb_nail_mm[0], thumb_nail_mm[1]);
    let _ = writeln!(out, "slots = [{slots}]");
    let _ = writeln!(out, "slot_phase = {slot_phase}");
}

/// What a `3d` entry of a simulated frame really is: a marker of a hand (`hand` = the hand's
/// index in the device file) or a ghost point (a reflection, a stray marker) that belongs to no
/// finger.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PointLabel {
    Marker { hand: usize, name: MarkerSite },
    Ghost,
}

impl PointLabel {
    /// The marker name, if this is a marker.
    pub fn marker(self) -> Option<MarkerSite> {
        match self {
            PointLabel::Marker { name, .. } => Some(name),
            PointLabel::Ghost => None,
        }
    }

    /// The hand (device index), if this is a marker.
    pub fn hand(self) -> Option<usize> {
        match self {
            PointLabel::Marker { hand, .. } => Some(hand),
            PointLabel::Ghost => None,
        }
    }

    pub fn is_ghost(self) -> bool {
        self == PointLabel::Ghost
    }
}

/// The calibration recording of one hand: only that hand's target and markers are visible.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HandCalibration {
    pub frames: Vec<Frame>,
    /// Per frame, the label of each entry of its `3d` list.
    pub labels: Vec<Vec<PointLabel>>,
    /// Per frame, the truth of this hand (room coordinates, noiseless).
    pub truth: Vec<FrameResult>,
    /// Per frame, the calibration phase it belongs to.
    pub phases: Vec<CalibrationPhase>,
    /// Per frame, the true target pose (target → room) before noise.
    pub target_truth: Vec<RigidTransform>,
    /// The contact phase's motion (table, steps and their times), when the scenario has one.
    pub contact: Option<ContactMotion>,
}

/// One simulated session.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// The first hand (device index 0).
    pub hand: SimHand,
    /// Every hand, in device-file order (`hands[0] == hand`).
    pub hands: Vec<SimHand>,
    /// The device file (docs/device.md), one `[[hand]]` per hand.
    pub device_toml: String,
    /// The first hand's calibration motion as DTrack frames.
    pub calibration: Vec<Frame>,
    /// The tracked routine as DTrack frames (every hand in the same frames). Its frame counter and
    /// time continue the calibrations' (one session recorded into several files). With faults,
    /// lost datagrams are missing here (gaps in the counter), and so in `truth` and
    /// `tracking_labels`.
    pub tracking: Vec<Frame>,
    /// One per tracking frame: every joint of every finger of every hand (`HandResult::id` = the
    /// device index), room coordinates, noiseless. Faults do not change the truth: a hand whose
    /// target was left out of a frame is still `tracked` here.
    pub truth: Vec<FrameResult>,
    /// The first hand's calibration truth.
    pub calibration_truth: Vec<FrameResult>,
    /// Per calibration frame of the first hand, the label of each entry of its `3d` list (the
    /// answer the tracker's marker identification should find).
    pub calibration_labels: Vec<Vec<PointLabel>>,
    /// The same for the tracking frames.
    pub tracking_labels: Vec<Vec<PointLabel>>,
    /// Per calibration frame of the first hand, the calibration phase it belongs to.
    pub calibration_phases: Vec<CalibrationPhase>,
    /// The first hand's true target pose (target → room) before noise, per calibration frame of
    /// the first hand and then per tracking frame. Another hand's target pose in a tracking frame
    /// is its truth `hand_pose ∘ mounting⁻¹`.
    pub target_truth: Vec<RigidTransform>,
    /// Every hand's calibration recording, in device order (`calibrations[0]` holds the same
    /// frames as the `calibration*` fields). The calibrations are recorded one after the other,
    /// before the tracking.
    pub calibrations: Vec<HandCalibration>,
    /// What the scenario's faults did.
    pub fault_log: FaultLog,
}

/// Stream numbers of the shared RNG streams; a hand's own streams are `100 · index + k`
/// (k = 1 hand geometry, 2 calibration motion, 3 free motion, 4 room motion, 5 noise, 11–13 the
/// hard routines).
const ORDER_STREAM: u64 = 6;
const LOSS_STREAM: u64 = 7;
const OCCLUSION_STREAM: u64 = 8;
const GHOST_STREAM: u64 = 9;
const TARGET_MISSING_STREAM: u64 = 10;
const PAIR_STREAM: u64 = 20;
/// A hand's own stream of the contact calibration phase.
const CONTACT_STREAM: u64 = 23;
fn hand_stream(hand: usize, k: u64) -> u64 {
    100 * hand as u64 + k
}

/// Ids of ghost points count up from here (markers count up from 1), so that ghosts never change
/// the ids of the markers.
pub const GHOST_ID_BASE: u32 = 1_000_000_000;

/// Runs a scenario with a hand of the scenario's kind ([`Scenario::hand`]: the model-conforming
/// [`model_hand`](crate::model_hand) by default, or a [`realistic_hand`](crate::realistic_hand))
/// drawn from the seed.
pub fn simulate(s: &Scenario) -> Simulation {
    let mut rng = Rng::stream(s.seed, hand_stream(0, 1));
    let hand = s.hand.draw(s.side, s.scale, s.tip_offset_mm, s.thumb_nail_mm, &mut rng);
    simulate_hand(s, hand)
}

/// Runs a scenario with a given hand (the scenario's `hand`, `side`, `scale`, `tip_offset_mm` and
/// `thumb_nail_mm` are then not used: the hand's own geometry is). Markers the schedule names but
/// the hand does not wear are never reported.
pub fn simulate_hand(s: &Scenario, hand: SimHand) -> Simulation {
    run(s, vec![hand])
}

/// Runs a scenario with two hands of one user in one stream: a right hand (name `"right"`,
/// device index 0, target 0, the same hand [`simulate`] draws from the seed) and a left hand
/// (`"left"`, index 1, target 1, drawn from its own stream), both doing the scenario's routine
/// (each with its own motion) and moving side by side as [`PairMotion`] describes, their closest
/// markers 30–150 mm apart. The scenario's `side` is not used. Each hand is calibrated on its
/// own first (right, then left: only that hand's target and markers visible), then both are
/// tracked together: both targets in the `6d` line, every marker of both hands shuffled into one
/// `3d` line. Both hands share the scenario's schedule.
pub fn simulate_pair(s: &Scenario) -> Simulation {
    let right = s.hand.draw(Side::Right, s.scale, s.tip_offset_mm, s.thumb_nail_mm, &mut Rng::stream(s.seed, hand_stream(0, 1)));
    let mut left = s.hand.draw(Side::Left, s.scale, s.tip_offset_mm, s.thumb_nail_mm, &mut Rng::stream(s.seed, hand_stream(1, 1)));
    left.target_id = 1;
    run(s, vec![right, left])
}

/// How the tracked hands move through the room.
enum Placement {
    /// One hand: its calibration's room motion goes on (session time).
    Single(RoomMotion),
    /// Two hands side by side.
    Pair(PairMotion),
}

fn run(s: &Scenario, hands: Vec<SimHand>) -> Simulation {
    assert!(s.rate_hz > 0.0, "rate_hz must be positive");
    assert!(s.speed.is_finite() && s.speed > 0.0, "speed must be positive");
    assert!(!s.slots.is_empty(), "the schedule needs at least one slot");
    assert!((1..=2).contains(&hands.len()), "one or two hands");
    assert!(s.calibration_thumb_bend_s.is_finite() && s.calibration_thumb_bend_s >= 0.0, "calibration_thumb_bend_s must be ≥ 0");
    assert!(s.calibration_curl_s.is_finite() && s.calibration_curl_s >= 0.0, "calibration_curl_s must be ≥ 0");
    assert!(s.calibration_contact_s.is_finite() && s.calibration_contact_s >= 0.0, "calibration_contact_s must be ≥ 0");
    assert!(s.calibration_flat_s.is_finite() && s.calibration_flat_s >= 0.0, "calibration_flat_s must be ≥ 0");
    let flat_s = s.calibration_flat_s;
    let n_flat = s.frames(flat_s);
    let n_cal = n_flat + s.frames(s.calibration_s + s.calibration_thumb_bend_s + s.calibration_curl_s + s.calibration_contact_s);
    let n_track = s.frames(s.tracking_s);
    let calib_motions: Vec<CalibrationMotion> = hands
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let mut rng = Rng::stream(s.seed, hand_stream(k, 2));
            let motion = CalibrationMotion::new(h, s.calibration_s, &mut rng);
            let motion = if s.calibration_thumb_bend_s > 0.0 { motion.with_thumb_bend(s.calibration_thumb_bend_s, &mut rng) } else { motion };
            if s.calibration_curl_s > 0.0 { motion.with_curl(s.calibration_curl_s, &mut rng) } else { motion }
        })
        .collect();
    let contacts: Vec<Option<ContactMotion>> = hands
        .iter()
        .zip(&calib_motions)
        .enumerate()
        .map(|(k, (h, m))| {
            (s.calibration_contact_s > 0.0).then(|| {
                let base = m.angles(h, m.total_s());
                ContactMotion::new(h, base, s.calibration_contact_s, &mut Rng::stream(s.seed, hand_stream(k, CONTACT_STREAM)))
            })
        })
        .collect();
    let motions: Vec<Motion> = hands.iter().enumerate().map(|(k, h)| Motion::new(s.routine, h, s.seed, hand_stream(k, 0))).collect();
    let rooms: Vec<RoomMotion> =
        hands.iter().enumerate().map(|(k, h)| RoomMotion::new(h, s.room_motion, &mut Rng::stream(s.seed, hand_stream(k, 4)))).collect();
    let mut emitters: Vec<HandEmitter> =
        hands.iter().enumerate().map(|(k, h)| HandEmitter { index: k, hand: h, worn: h.markers(), noise: Rng::stream(s.seed, hand_stream(k, 5)) }).collect();
    let mut composer = Composer {
        order: Rng::stream(s.seed, ORDER_STREAM),
        next_marker_id: 1,
        calibrated: hands.len() as u32,
        buffer: Vec::with_capacity(8 * hands.len()),
    };

    let mut device_toml = String::from(DEVICE_HEADER);
    for h in &hands {
        device_hand_toml(&mut device_toml, &h.name, h.side, h.target_id, &h.fingers(), s);
    }
    let mut sim = Simulation {
        hand: hands[0].clone(),
        hands: hands.clone(),
        device_toml,
        calibration: Vec::new(),
        tracking: Vec::with_capacity(n_track),
        truth: Vec::with_capacity(n_track),
        calibration_truth: Vec::new(),
        calibration_labels: Vec::new(),
        tracking_labels: Vec::with_capacity(n_track),
        calibration_phases: Vec::new(),
        target_truth: Vec::with_capacity(n_cal + n_track),
        calibrations: Vec::with_capacity(hands.len()),
        fault_log: FaultLog::default(),
    };

    // The calibrations, one hand after the other.
    let mut fr = s.first_frame;
    let mut i_session = 0usize;
    for (k, emitter) in emitters.iter_mut().enumerate() {
        let mut cal = HandCalibration {
            frames: Vec::with_capacity(n_cal),
            labels: Vec::with_capacity(n_cal),
            truth: Vec::with_capacity(n_cal),
            phases: Vec::with_capacity(n_cal),
            target_truth: Vec::with_capacity(n_cal),
            contact: contacts[k].clone(),
        };
        for i in 0..n_cal {
            let t = i_session as f64 / s.rate_hz;
            if i < n_flat {
                let tf = i as f64 / s.rate_hz;
                let angles = flat_hand_angles(emitter.hand, &calib_motions[k], flat_s, tf);
                let target = rooms[k].target_pose(0.0);
                let obs = emitter.observe(s, fr, &target, &angles, None, &mut composer.buffer);
                let (frame, labels, truth) = composer.compose(fr, t, vec![obs]);
                cal.frames.push(frame);
                cal.labels.push(labels);
                cal.truth.push(truth);
                cal.phases.push(CalibrationPhase::Flat);
                cal.target_truth.push(target);
                fr += 1;
                i_session += 1;
                continue;
            }
            let t_local = (i - n_flat) as f64 / s.rate_hz;
            let contact_t = t_local - calib_motions[k].total_s();
            let (angles, target, phase) = match &contacts[k] {
                Some(c) if contact_t >= 0.0 => {
                    let (angles, hand_pose) = c.at(emitter.hand, contact_t);
                    (angles, hand_pose.compose(&emitter.hand.mounting.inverse()), CalibrationPhase::Contact)
                }
                _ => (calib_motions[k].angles(emitter.hand, t_local), rooms[k].target_pose(t_local), calib_motions[k].phase(t_local)),
            };
            let held = if phase == CalibrationPhase::Contact { None } else { calib_motions[k].dip_held(emitter.hand.long_fingers.len(), t_local) };
            let obs = emitter.observe(s, fr, &target, &angles, held, &mut composer.buffer);
            let (frame, labels, truth) = composer.compose(fr, t, vec![obs]);
            cal.frames.push(frame);
            cal.labels.push(labels);
            cal.truth.push(truth);
            cal.phases.push(phase);
            cal.target_truth.push(target);
            fr += 1;
            i_session += 1;
        }
        sim.calibrations.push(cal);
    }
    let first = &sim.calibrations[0];
    sim.calibration = first.frames.clone();
    sim.calibration_labels = first.labels.clone();
    sim.calibration_truth = first.truth.clone();
    sim.calibration_phases = first.phases.clone();
    sim.target_truth.extend_from_slice(&first.target_truth);

    // The tracking.
    let placement = match hands.len() {
        1 => Placement::Single(rooms.into_iter().next().expect("one room motion")),
        _ => Placement::Pair(PairMotion::new(&mut Rng::stream(s.seed, PAIR_STREAM))),
    };
    let mut injector = (!s.faults.is_none()).then(|| FaultInjector::new(s));
    let t_track = i_session as f64 / s.rate_hz;
    for i in 0..n_track {
        let t = t_track + i as f64 / s.rate_hz;
        let t_rel = t - t_track;
        let angles: Vec<HandAngles> = hands.iter().zip(&motions).map(|(h, m)| m.angles(h, t_rel * s.speed)).collect();
        let targets: Vec<RigidTransform> = match &placement {
            Placement::Single(room) => vec![room.target_pose(t)],
            Placement::Pair(pair) => {
                let pts: Vec<(Vec<DVec3>, Vec<DVec3>)> = hands
                    .iter()
                    .zip(&angles)
                    .map(|(h, a)| {
                        let (markers, joints) = hand_points(h, a);
                        let markers: Vec<DVec3> = markers.into_iter().flatten().collect();
                        let all = markers.iter().copied().chain(joints).collect();
                        (markers, all)
                    })
                    .collect();
                let poses = pair.hand_poses(t_rel, [&pts[0].0, &pts[1].0], [&pts[0].1, &pts[1].1]);
                hands.iter().zip(poses).map(|(h, p)| p.compose(&h.mounting.inverse())).collect()
            }
        };
        let observations =
            emitters.iter_mut().zip(&angles).zip(&targets).map(|((e, a), target)| e.observe(s, fr, target, a, None, &mut composer.buffer)).collect();
        let (mut frame, mut labels, truth) = composer.compose(fr, t, observations);
        fr += 1;
        if let Some(inj) = injector.as_mut() {
            let poses: Vec<RigidTransform> = truth.hands.iter().map(|h| h.hand_pose).collect();
            if !inj.apply(t_rel, &mut frame, &mut labels, &poses) {
                continue;
            }
        }
        sim.tracking.push(frame);
        sim.tracking_labels.push(labels);
        sim.truth.push(truth);
        sim.target_truth.push(targets[0]);
    }
    if let Some(inj) = injector {
        sim.fault_log = inj.log;
    }
    sim
}

/// One hand's contribution to a frame.
struct Observation {
    body: Body,
    truth: HandResult,
}

struct HandEmitter<'a> {
    index: usize,
    hand: &'a SimHand,
    worn: Vec<MarkerSite>,
    noise: Rng,
}

/// The last seconds of the flat-hand hold, in which the fingers move smoothly from flat and
/// together to the sprawl's first pose.
pub const FLAT_BLEND_S: f64 = 0.8;

/// The flat-hand hold at `t` (s) of its `flat_s`: every long finger straight at zero flexion and
/// abduction, the thumb at rest; in the last [`FLAT_BLEND_S`] (at most half the hold) a smooth
/// blend into the calibration motion's first pose.
fn flat_hand_angles(hand: &SimHand, motion: &CalibrationMotion, flat_s: f64, t: f64) -> HandAngles {
    let first = motion.angles(hand, 0.0);
    let blend = FLAT_BLEND_S.min(flat_s / 2.0);
    let w = ((t - (flat_s - blend)) / blend).clamp(0.0, 1.0);
    let w = w * w * (3.0 - 2.0 * w);
    let long = first
        .long
        .iter()
        .map(|a| fingertrack_core::long_finger::LongFingerAngles {
            mcp_flexion: w * a.mcp_flexion,
            mcp_abduction: w * a.mcp_abduction,
            pip: w * a.pip,
            dip: w * a.dip,
        })
        .collect();
    HandAngles { long, thumb: first.thumb }
}

/// A small random rotation whose angle has this RMS (radians): rotation vector N(0, σ²/3 · I).
fn random_small_rotation(rng: &mut Rng, rms: f64) -> DMat3 {
    let omega = rng.gauss_vec(rms / 3f64.sqrt());
    DMat3::from_quat(DQuat::from_scaled_axis(omega))
}

impl HandEmitter<'_> {
    /// The hand's target body and truth; its lit markers (noisy, room coordinates) are appended
    /// to `lit`.
    /// `dip_held`: the long finger whose DIP is held by the other hand (its DIP is the motion's).
    fn observe(&mut self, s: &Scenario, fr: u64, target: &RigidTransform, angles: &HandAngles, dip_held: Option<usize>, lit: &mut Vec<(PointLabel, DVec3)>) -> Observation {
        let hand = self.hand;
        let hand_pose = target.compose(&hand.mounting);
        let mut markers_hand: [Option<DVec3>; 6] = [None; 6];
        let mut fingers: Vec<FingerResult> = Vec::with_capacity(5);

        if let (Some(geom), Some(p)) = (hand.thumb.as_ref(), angles.thumb.as_ref().and_then(|cfg| hand.thumb_pose(cfg))) {
            markers_hand[MarkerSite::ThumbTip.index()] = Some(p.tip_marker);
            markers_hand[MarkerSite::ThumbNail.index()] = Some(p.nail_marker);
            let palmar = -p.nail_direction;
            fingers.push(FingerResult {
                finger: Finger::Thumb,
                state: FingerState::Measured,
                has_joints: true,
                joints: [p.cmc, p.mcp, p.ip, p.tip].map(|j| hand_pose.transform_point(j)),
                angles_deg: FingerAngles::Thumb(ThumbDegrees { mcp: p.mcp_angle.to_degrees(), ip: p.ip_angle.to_degrees() }),
                anatomical_deg: FingerAngles::Thumb(truth_angles::thumb(-geom.plane_normal, &[p.cmc, p.mcp, p.ip, p.tip]).into()),
                lengths: FingerLengths::Thumb(geom.lengths.into()),
                confidence: 1.0,
                outer_frame: DMat3::from_cols(p.outer_direction, palmar.cross(p.outer_direction), palmar),
                tip_hand: p.tip,
                tip_radius: hand.tip_radius(Finger::Thumb),
            });
        }
        for (k, ((finger, geom), a)) in hand.long_fingers.iter().zip(&angles.long).enumerate() {
            let p = if dip_held == Some(k) { hand.long_pose_as_given(k, a) } else { hand.long_pose(k, a) };
            let a = &p.angles;
            markers_hand[finger.tip_marker().index()] = Some(p.marker);
            // The truth's zero, from positions: the proximal phalanx of this finger in the
            // simulated flat hand (every angle 0), volar the hand's palmar normal.
            let flat = hand.long_pose_as_given(k, &fingertrack_core::long_finger::LongFingerAngles::default());
            let zero = (flat.pip - flat.mcp).normalize();
            fingers.push(FingerResult {
                finger: *finger,
                state: FingerState::Measured,
                has_joints: true,
                joints: [p.mcp, p.pip, p.dip, p.tip].map(|j| hand_pose.transform_point(j)),
                angles_deg: FingerAngles::LongFinger(a.to_degrees()),
                anatomical_deg: FingerAngles::LongFinger(truth_angles::long_finger(hand.side, zero, -DVec3::Z, &[p.mcp, p.pip, p.dip, p.tip]).into()),
                lengths: FingerLengths::LongFinger(geom.lengths.into()),
                confidence: 1.0,
                outer_frame: DMat3::from_cols(p.outer_direction, p.outer_palmar.cross(p.outer_direction), p.outer_palmar),
                tip_hand: p.tip,
                tip_radius: hand.tip_radius(*finger),
            });
        }
        fingers.sort_by_key(|f| f.finger);

        // The reported target pose, with noise.
        let position = target.translation + self.noise.gauss_vec(s.target_noise_mm);
        let rotation = random_small_rotation(&mut self.noise, s.target_noise_deg.to_radians()) * target.rotation;

        // The markers lit in this frame, with noise.
        for m in s.lit_markers(fr) {
            if let (true, Some(p)) = (self.worn.contains(m), markers_hand[m.index()]) {
                let room = hand_pose.transform_point(p) + self.noise.gauss_vec(s.marker_noise_mm);
                lit.push((PointLabel::Marker { hand: self.index, name: *m }, room));
            }
        }
        Observation {
            body: Body { id: hand.target_id, quality: 1.0, position: position.to_array(), rotation: rotation.to_cols_array() },
            truth: HandResult { name: hand.name.clone(), side: hand.side, id: self.index as u32, tracked: true, hand_pose, fingers, angles_zero: AnglesZero::FlatHand },
        }
    }
}

/// Puts the hands' observations into one frame: the lit markers of every hand shuffled into one
/// `3d` list with running ids.
struct Composer {
    order: Rng,
    next_marker_id: u32,
    /// The `6dcal` count: every hand target of the session.
    calibrated: u32,
    buffer: Vec<(PointLabel, DVec3)>,
}

impl Composer {
    fn compose(&mut self, fr: u64, t: f64, observations: Vec<Observation>) -> (Frame, Vec<PointLabel>, FrameResult) {
        self.order.shuffle(&mut self.buffer);
        let mut labels = Vec::with_capacity(self.buffer.len());
        let mut markers = Vec::with_capacity(self.buffer.len());
        for (label, p) in self.buffer.drain(..) {
            labels.push(label);
            markers.push(Marker { id: self.next_marker_id, quality: 1.0, position: p.to_array() });
            self.next_marker_id = self.next_marker_id.wrapping_add(1).max(1);
        }
        let ts = Some(TS_ORIGIN + t);
        let (bodies, hands) = observations.into_iter().map(|o| (o.body, o.truth)).unzip();
        let frame = Frame { number: fr, ts, ts2: None, bodies_calibrated: Some(self.calibrated), bodies, markers };
        (frame, labels, FrameResult { frame: fr, ts, hands })
    }
}

/// Applies [`Faults`] to composed tracking frames. Every decision comes from the fault streams,
/// a fixed number of draws per frame, hand and lit marker whatever is decided, so that changing
/// one fault rate never moves another fault, and faults never touch the motion, noise, order or
/// id streams.
struct FaultInjector {
    faults: Faults,
    loss: Rng,
    occlusion: Rng,
    ghosts: Rng,
    target: Rng,
    next_ghost_id: u32,
    log: FaultLog,
}

impl FaultInjector {
    fn new(s: &Scenario) -> FaultInjector {
        FaultInjector {
            faults: s.faults.clone(),
            loss: Rng::stream(s.seed, LOSS_STREAM),
            occlusion: Rng::stream(s.seed, OCCLUSION_STREAM),
            ghosts: Rng::stream(s.seed, GHOST_STREAM),
            target: Rng::stream(s.seed, TARGET_MISSING_STREAM),
            next_ghost_id: GHOST_ID_BASE,
            log: FaultLog::default(),
        }
    }

    /// Returns false when the datagram is lost (nothing of it is kept).
    fn apply(&mut self, t_rel: f64, frame: &mut Frame, labels: &mut Vec<PointLabel>, hand_poses: &[RigidTransform]) -> bool {
        let f = &self.faults;
        let lost = self.loss.uniform() < f.datagram_loss;
        let missing: Vec<bool> = hand_poses.iter().map(|_| self.target.uniform() < f.target_missing).collect();
        let occluded: Vec<bool> = labels.iter().map(|_| self.occlusion.uniform() < f.marker_occlusion).collect();
        let mut ghosts: Vec<(usize, Marker)> = Vec::new();
        if self.ghosts.uniform() < f.ghost_frames {
            let count = 1 + self.ghosts.below(2) as usize;
            for _ in 0..count {
                let hand = self.ghosts.below(hand_poses.len() as u64) as usize;
                let offset = loop {
                    let v = DVec3::new(self.ghosts.range(-1.0, 1.0), self.ghosts.range(-1.0, 1.0), self.ghosts.range(-1.0, 1.0));
                    if v.length_squared() <= 1.0 {
                        break v * f.ghost_radius_mm;
                    }
                };
                let centre = hand_poses[hand].transform_point(DVec3::from_array(GHOST_CENTRE_MM));
                let slot = self.ghosts.below(frame.markers.len() as u64 + ghosts.len() as u64 + 1) as usize;
                ghosts.push((slot, Marker { id: 0, quality: 1.0, position: (centre + offset).to_array() }));
            }
        }
        if lost {
            self.log.datagrams_lost += 1;
            return false;
        }
        // Targets left out.
        let before = frame.bodies.len();
        let mut k = 0;
        frame.bodies.retain(|_| {
            k += 1;
            !missing[k - 1]
        });
        self.log.targets_missing += before - frame.bodies.len();
        // Markers not reported.
        let mut kept_markers = Vec::with_capacity(frame.markers.len() + ghosts.len());
        let mut kept_labels = Vec::with_capacity(frame.markers.len() + ghosts.len());
        for ((m, label), occ) in frame.markers.iter().zip(labels.iter()).zip(&occluded) {
            let hidden = match label {
                PointLabel::Marker { hand, name } => f.occlusions.iter().any(|o| o.hides(*hand, *name, t_rel)),
                PointLabel::Ghost => false,
            };
            if hidden {
                self.log.markers_hidden += 1;
            } else if *occ {
                self.log.markers_occluded += 1;
            } else {
                kept_markers.push(*m);
                kept_labels.push(*label);
            }
        }
        // Ghosts, each inserted at its drawn place (clamped to the list as it is by then).
        if !ghosts.is_empty() {
            self.log.ghost_frames += 1;
        }
        for (slot, mut g) in ghosts {
            g.id = self.next_ghost_id;
            self.next_ghost_id = self.next_ghost_id.wrapping_add(1).max(GHOST_ID_BASE);
            let at = slot.min(kept_markers.len());
            kept_markers.insert(at, g);
            kept_labels.insert(at, PointLabel::Ghost);
            self.log.ghost_points += 1;
        }
        frame.markers = kept_markers;
        *labels = kept_labels;
        true
    }
}

/// The file names [`write_files`] writes.
pub const CALIBRATION_FILE: &str = "calib.dtrack";
pub const TRACKING_FILE: &str = "track.dtrack";
pub const DEVICE_FILE: &str = "device.toml";
pub const TRUTH_FILE: &str = "truth.jsonl";

/// The calibration recording file of a further hand: `calib-<name>.dtrack`, with every character
/// of the name other than ASCII letters, digits, `-` and `_` replaced by `_`.
pub fn calibration_file_for(hand_name: &str) -> String {
    let safe: String = hand_name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    format!("calib-{safe}.dtrack")
}

/// Writes `calib.dtrack` (the first hand's calibration), `calib-<name>.dtrack` for every further
/// hand ([`calibration_file_for`], e.g. `calib-left.dtrack`), `track.dtrack` (datagrams one after
/// another), `device.toml` and `truth.jsonl` (the tracking frames' truth, one JSON object per
/// line) into `dir`, creating it if missing.
pub fn write_files(sim: &Simulation, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut buf = Vec::with_capacity(256 * sim.calibration.len().max(sim.tracking.len()));
    let mut files: Vec<(String, &Vec<Frame>)> = vec![(CALIBRATION_FILE.to_string(), &sim.calibration), (TRACKING_FILE.to_string(), &sim.tracking)];
    for (h, cal) in sim.hands.iter().zip(&sim.calibrations).skip(1) {
        files.push((calibration_file_for(&h.name), &cal.frames));
    }
    for (name, frames) in files {
        buf.clear();
        for f in frames {
            write_frame(&mut buf, f);
        }
        std::fs::write(dir.join(name), &buf)?;
    }
    std::fs::write(dir.join(DEVICE_FILE), &sim.device_toml)?;
    buf.clear();
    for r in &sim.truth {
        write_jsonl(&mut buf, r);
    }
    std::fs::write(dir.join(TRUTH_FILE), &buf)?;
    Ok(())
}
