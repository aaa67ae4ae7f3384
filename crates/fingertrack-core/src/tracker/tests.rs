//! Unit tests of the tracker: gates, prediction, smoothing, bad input, many hands, thumb swing, setup errors.

use super::*;
use crate::coupling::Coupling;
use crate::device::DeviceConfig;
use super::model::MarkerMemory;
use super::predict::thumb_swing;
use crate::motion::{MarkerTrack, MotionSettings, OneEuroSettings};
use glam::{DMat3, DQuat, DVec3};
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
            zero_pose: None,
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
/// wide gate switched off (the motion model's density) and no physiological gate it is a ghost.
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
        // Off: the wide gate at the motion model's density and no physiological gate.
        let finger_speed_mm_s = if taken { TrackerSettings::default().finger_speed_mm_s } else { 0.0 };
        let settings = TrackerSettings { long_finger_wide_gate_acceleration_density: density, finger_speed_mm_s, ..TrackerSettings::default() };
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

/// Two tracked fingers lit together (passive markers) whose points both jump beyond their
/// statistical gates by different amounts (25 and 40 mm, so that no common shift explains them),
/// each point inside both fingers' physiological gates (no clear winner): the contest by layout
/// gives each finger its own point (the one on its side of the hand), no point is dropped, and the
/// fingers are measured again from the next frame.
#[test]
fn two_jumping_fingers_keep_their_own_points_by_their_layout() {
    let (_, profile, hand_frame) = setup();
    let device = DeviceConfig::from_toml_str(&DEVICE.replace(r#"slots = [["index"], ["middle"]]"#, r#"slots = [["index", "middle"]]"#)).unwrap();
    let target = RigidTransform::new(DMat3::from_rotation_y(0.7), DVec3::new(100.0, 200.0, 1000.0));
    let (gi, gm) = (profile.hands[0].long_fingers[0].geometry, profile.hands[0].long_fingers[1].geometry);
    let (ri, rm) = (pose(&gi, 0.3, 0.3).marker, pose(&gm, 0.3, 0.3).marker);
    // Back along the fingers, toward their MCPs, as a fast fist would bring them.
    let (ji, jm) = (ri - DVec3::X * 25.0, rm - DVec3::X * 40.0);
    for (g, p) in [(&gi, ji), (&gm, jm)] {
        let d = (p - g.mcp).length();
        let fold = crate::long_finger::fold_distance(g, &Coupling::Paper);
        assert!(d < g.straight_distance() && d > fold, "the jumped point lies inside the finger's reach ({fold:.1} < {d:.1} mm)");
    }
    let mut t = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut out = t.new_result();
    for n in 0..30 {
        t.process(&frame(n, target, hand_frame, &[ri, rm]), &mut out);
    }
    assert_eq!(t.stats().ghosts, 0);
    // The middle's point first, so that the order of the list tells nothing.
    t.process(&frame(30, target, hand_frame, &[jm, ji]), &mut out);
    let mut got: Vec<(usize, MarkerSite)> = t.assignments().iter().map(|a| (a.point, a.marker)).collect();
    got.sort();
    assert_eq!(got, vec![(0, MarkerSite::Middle), (1, MarkerSite::Index)]);
    assert_eq!(t.stats().ghosts, 0);
    assert_eq!(t.stats().common_shift, 0, "no common shift explains two displacements 15 mm apart");
    assert_eq!(t.stats().physiological_gate, 2);
    t.process(&frame(31, target, hand_frame, &[jm, ji]), &mut out);
    assert!(out.hands[0].fingers.iter().all(|f| f.state == FingerState::Measured));
}
