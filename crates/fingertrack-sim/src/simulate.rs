//! Scenarios and their simulation: DTrack frames as the tracker would receive them, and the
//! noiseless truth of every joint.

use crate::hand::{SimHand, model_hand};
use crate::motion::{CalibrationMotion, CalibrationPhase, FreeMotion, HandAngles, RoomMotion};
use crate::rng::Rng;
use fingertrack_core::Rigid;
use fingertrack_core::long_finger::forward as long_forward;
use fingertrack_core::output::{FingerResult, FingerState, FrameResult, HandResult, write_jsonl};
use fingertrack_core::thumb::forward as thumb_forward;
use fingertrack_core::{Finger, MarkerName, Side};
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
    /// Free-motion duration (s).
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
    pub slots: Vec<Vec<MarkerName>>,
    pub slot_phase: u64,
    /// Frame counter of the first calibration datagram.
    pub first_frame: u64,
    /// When false the hand target stays at its base pose.
    pub room_motion: bool,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            seed: 1,
            rate_hz: 120.0,
            side: Side::Right,
            scale: 1.0,
            calibration_s: 14.0,
            tracking_s: 20.0,
            marker_noise_mm: 0.25,
            target_noise_mm: 0.1,
            target_noise_deg: 0.03,
            tip_offset_mm: 6.0,
            thumb_nail_mm: [10.0, 7.0],
            slots: MarkerName::ALL.iter().map(|m| vec![*m]).collect(),
            slot_phase: 0,
            first_frame: 1000,
            room_motion: true,
        }
    }
}

impl Scenario {
    /// Passive markers: one slot holding every marker, all visible in every frame.
    pub fn passive(mut self) -> Self {
        self.slots = vec![MarkerName::ALL.to_vec()];
        self
    }

    /// No noise at all (markers, target position, target rotation).
    pub fn noiseless(mut self) -> Self {
        self.marker_noise_mm = 0.0;
        self.target_noise_mm = 0.0;
        self.target_noise_deg = 0.0;
        self
    }

    /// The device file (interfaces.md §3) of this scenario's hand: name and side `"right"` or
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

fn device_toml(name: &str, side: Side, target: u32, fingers: &[Finger], s: &Scenario) -> String {
    let list = |names: &mut dyn Iterator<Item = &'static str>| names.map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ");
    let slots = s.slots.iter().map(|slot| format!("[{}]", list(&mut slot.iter().map(|m| m.name())))).collect::<Vec<_>>().join(", ");
    let mut out = String::new();
    out.push_str("# Written by fingertrack-sim.\n[[hand]]\n");
    let _ = writeln!(out, "name = {}", toml_string(name));
    let _ = writeln!(out, "side = \"{}\"", side.name());
    let _ = writeln!(out, "target = {target}");
    let _ = writeln!(out, "fingers = [{}]", list(&mut fingers.iter().map(|f| f.name())));
    let _ = writeln!(out, "tip_offset_mm = {:?}", s.tip_offset_mm);
    let _ = writeln!(out, "thumb_nail_mm = [{:?}, {:?}]", s.thumb_nail_mm[0], s.thumb_nail_mm[1]);
    let _ = writeln!(out, "slots = [{slots}]");
    let _ = writeln!(out, "slot_phase = {}", s.slot_phase);
    out
}

/// One simulated session.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    pub hand: SimHand,
    /// The device file (interfaces.md §3).
    pub device_toml: String,
    /// The calibration motion as DTrack frames.
    pub calibration: Vec<Frame>,
    /// Free motion as DTrack frames. Its frame counter and time continue the calibration's (one
    /// session recorded into two files).
    pub tracking: Vec<Frame>,
    /// One per tracking frame: every joint of every finger, room coordinates, noiseless.
    pub truth: Vec<FrameResult>,
    /// The same for the calibration frames.
    pub calibration_truth: Vec<FrameResult>,
    /// Per calibration frame, the marker name of each entry of its `3d` list (the answer the
    /// tracker's marker identification should find).
    pub calibration_labels: Vec<Vec<MarkerName>>,
    /// The same for the tracking frames.
    pub tracking_labels: Vec<Vec<MarkerName>>,
    /// Per calibration frame, the calibration phase it belongs to.
    pub calibration_phases: Vec<CalibrationPhase>,
    /// Per calibration and tracking frame (in that order), the true target pose (target → room)
    /// before noise.
    pub target_truth: Vec<Rigid>,
}

/// Runs a scenario with the model-conforming hand [`model_hand`] drawn from the seed.
pub fn simulate(s: &Scenario) -> Simulation {
    let mut rng = Rng::stream(s.seed, 1);
    let hand = model_hand(s.side, s.scale, s.tip_offset_mm, s.thumb_nail_mm, &mut rng);
    simulate_hand(s, hand)
}

/// Runs a scenario with a given hand (the scenario's `side`, `scale`, `tip_offset_mm` and
/// `thumb_nail_mm` are then not used: the hand's own geometry is). Markers the schedule names but
/// the hand does not wear are never reported.
pub fn simulate_hand(s: &Scenario, hand: SimHand) -> Simulation {
    assert!(s.rate_hz > 0.0, "rate_hz must be positive");
    assert!(!s.slots.is_empty(), "the schedule needs at least one slot");
    let calib_motion = CalibrationMotion::new(&hand, s.calibration_s, &mut Rng::stream(s.seed, 2));
    let free_motion = FreeMotion::new(&hand, &mut Rng::stream(s.seed, 3));
    let room = RoomMotion::new(&hand, s.room_motion, &mut Rng::stream(s.seed, 4));
    let mut emitter = Emitter {
        s,
        hand: &hand,
        worn: hand.markers(),
        noise: Rng::stream(s.seed, 5),
        order: Rng::stream(s.seed, 6),
        next_marker_id: 1,
        buffer: Vec::with_capacity(8),
    };

    let n_cal = s.frames(s.calibration_s);
    let n_track = s.frames(s.tracking_s);
    let mut sim = Simulation {
        device_toml: s.device_toml_for(&hand),
        calibration: Vec::with_capacity(n_cal),
        tracking: Vec::with_capacity(n_track),
        truth: Vec::with_capacity(n_track),
        calibration_truth: Vec::with_capacity(n_cal),
        calibration_labels: Vec::with_capacity(n_cal),
        tracking_labels: Vec::with_capacity(n_track),
        calibration_phases: Vec::with_capacity(n_cal),
        target_truth: Vec::with_capacity(n_cal + n_track),
        hand: hand.clone(),
    };
    for i in 0..n_cal {
        let t = i as f64 / s.rate_hz;
        let angles = calib_motion.angles(&hand, t);
        let target = room.target_pose(t);
        let (frame, labels, truth) = emitter.emit(s.first_frame + i as u64, t, &target, &angles);
        sim.calibration.push(frame);
        sim.calibration_labels.push(labels);
        sim.calibration_truth.push(truth);
        sim.calibration_phases.push(calib_motion.phase(t));
        sim.target_truth.push(target);
    }
    let t_track = n_cal as f64 / s.rate_hz;
    for i in 0..n_track {
        let t = t_track + i as f64 / s.rate_hz;
        let angles = free_motion.angles(&hand, t - t_track);
        let target = room.target_pose(t);
        let (frame, labels, truth) = emitter.emit(s.first_frame + (n_cal + i) as u64, t, &target, &angles);
        sim.tracking.push(frame);
        sim.tracking_labels.push(labels);
        sim.truth.push(truth);
        sim.target_truth.push(target);
    }
    sim
}

struct Emitter<'a> {
    s: &'a Scenario,
    hand: &'a SimHand,
    worn: Vec<MarkerName>,
    noise: Rng,
    order: Rng,
    next_marker_id: u32,
    buffer: Vec<(MarkerName, DVec3)>,
}

/// A small random rotation whose angle has this RMS (radians): rotation vector N(0, σ²/3 · I).
fn random_small_rotation(rng: &mut Rng, rms: f64) -> DMat3 {
    let omega = rng.gauss_vec(rms / 3f64.sqrt());
    DMat3::from_quat(DQuat::from_scaled_axis(omega))
}

impl Emitter<'_> {
    fn emit(&mut self, fr: u64, t: f64, target: &Rigid, angles: &HandAngles) -> (Frame, Vec<MarkerName>, FrameResult) {
        let hand = self.hand;
        let hand_pose = target.compose(&hand.mounting);
        let mut markers_hand: [Option<DVec3>; 6] = [None; 6];
        let mut fingers: Vec<FingerResult> = Vec::with_capacity(5);

        if let (Some(geom), Some(cfg)) = (hand.thumb.as_ref(), angles.thumb.as_ref()) {
            let p = thumb_forward(geom, cfg);
            markers_hand[MarkerName::ThumbTip.index()] = Some(p.tip_marker);
            markers_hand[MarkerName::ThumbNail.index()] = Some(p.nail_marker);
            let palmar = -p.nail_direction;
            fingers.push(FingerResult {
                finger: Finger::Thumb,
                state: FingerState::Measured,
                has_joints: true,
                joints: [p.cmc, p.mcp, p.ip, p.tip].map(|j| hand_pose.transform_point(j)),
                angles_deg: [p.mcp_angle.to_degrees(), p.ip_angle.to_degrees(), 0.0, 0.0],
                lengths: geom.lengths,
                confidence: 1.0,
                outer_frame: DMat3::from_cols(p.outer_direction, palmar.cross(p.outer_direction), palmar),
                tip_hand: p.tip,
                tip_radius: Finger::Thumb.default_tip_radius_mm(),
            });
        }
        for ((finger, geom), a) in hand.long_fingers.iter().zip(&angles.long) {
            let p = long_forward(geom, a);
            markers_hand[finger.tip_marker().index()] = Some(p.marker);
            fingers.push(FingerResult {
                finger: *finger,
                state: FingerState::Measured,
                has_joints: true,
                joints: [p.mcp, p.pip, p.dip, p.tip].map(|j| hand_pose.transform_point(j)),
                angles_deg: [a.mcp_flexion, a.mcp_abduction, a.pip, a.dip].map(f64::to_degrees),
                lengths: geom.lengths,
                confidence: 1.0,
                outer_frame: DMat3::from_cols(p.outer_direction, p.outer_palmar.cross(p.outer_direction), p.outer_palmar),
                tip_hand: p.tip,
                tip_radius: finger.default_tip_radius_mm(),
            });
        }
        fingers.sort_by_key(|f| f.finger);

        // The reported target pose, with noise.
        let position = target.translation + self.noise.gauss_vec(self.s.target_noise_mm);
        let rotation = random_small_rotation(&mut self.noise, self.s.target_noise_deg.to_radians()) * target.rotation;

        // The markers lit in this frame, with noise, in shuffled order, with running ids.
        let slot = &self.s.slots[((fr.wrapping_add(self.s.slot_phase)) % self.s.slots.len() as u64) as usize];
        self.buffer.clear();
        for m in slot {
            if let (true, Some(p)) = (self.worn.contains(m), markers_hand[m.index()]) {
                let room = hand_pose.transform_point(p) + self.noise.gauss_vec(self.s.marker_noise_mm);
                self.buffer.push((*m, room));
            }
        }
        self.order.shuffle(&mut self.buffer);
        let mut labels = Vec::with_capacity(self.buffer.len());
        let mut markers = Vec::with_capacity(self.buffer.len());
        for (m, p) in &self.buffer {
            labels.push(*m);
            markers.push(Marker { id: self.next_marker_id, quality: 1.0, position: p.to_array() });
            self.next_marker_id = self.next_marker_id.wrapping_add(1).max(1);
        }

        let ts = Some(TS_ORIGIN + t);
        let frame = Frame {
            number: fr,
            ts,
            ts2: None,
            bodies_calibrated: Some(1),
            bodies: vec![Body { id: hand.target_id, quality: 1.0, position: position.to_array(), rotation: rotation.to_cols_array() }],
            markers,
        };
        let truth = FrameResult {
            frame: fr,
            ts,
            hands: vec![HandResult { name: hand.name.clone(), side: hand.side, id: 0, tracked: true, hand_pose, fingers }],
        };
        (frame, labels, truth)
    }
}

/// The file names [`write_files`] writes.
pub const CALIBRATION_FILE: &str = "calib.dtrack";
pub const TRACKING_FILE: &str = "track.dtrack";
pub const DEVICE_FILE: &str = "device.toml";
pub const TRUTH_FILE: &str = "truth.jsonl";

/// Writes `calib.dtrack`, `track.dtrack` (datagrams one after another), `device.toml` and
/// `truth.jsonl` (the tracking frames' truth, one JSON object per line) into `dir`, creating it
/// if missing.
pub fn write_files(sim: &Simulation, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut buf = Vec::with_capacity(256 * sim.calibration.len().max(sim.tracking.len()));
    for (name, frames) in [(CALIBRATION_FILE, &sim.calibration), (TRACKING_FILE, &sim.tracking)] {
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
