//! Whole-session properties of the simulator, checked against expectations computed
//! independently of the code under test (the geometry's own lengths, the schedule, the noise
//! levels asked for, the DTrack parser, the device-file validator).

use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::{FingerLengths, FingerResult, FingerState, FrameResult};
use fingertrack_core::thumb::ThumbGeometry;
use fingertrack_core::{CouplingLaw, Finger, MarkerSite, RigidTransform, Side};
use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
use fingertrack_sim::{CalibrationPhase, PointLabel, Scenario, Simulation, simulate};
use glam::{DMat3, DVec3};
use std::sync::OnceLock;

fn default_sim() -> &'static Simulation {
    static SIM: OnceLock<Simulation> = OnceLock::new();
    SIM.get_or_init(|| simulate(&Scenario::default()))
}

fn noiseless_sim() -> &'static Simulation {
    static SIM: OnceLock<Simulation> = OnceLock::new();
    SIM.get_or_init(|| simulate(&Scenario::default().noiseless()))
}

fn noiseless_passive_sim() -> &'static Simulation {
    static SIM: OnceLock<Simulation> = OnceLock::new();
    SIM.get_or_init(|| simulate(&Scenario { seed: 17, ..Scenario::default().noiseless().passive() }))
}

fn target_pose(frame: &Frame) -> RigidTransform {
    let b = frame.body(0).expect("target in every frame");
    RigidTransform::from_dtrack(b.position, b.rotation)
}

/// The marker of that name in a frame (room coordinates), found through the labels.
fn marker(frame: &Frame, labels: &[PointLabel], name: MarkerSite) -> Option<DVec3> {
    labels.iter().position(|l| l.marker() == Some(name)).map(|i| DVec3::from_array(frame.markers[i].position))
}

fn finger(truth: &FrameResult, f: Finger) -> &FingerResult {
    truth.hands[0].fingers.iter().find(|r| r.finger == f).unwrap()
}

/// The marker position a truth finger implies (room): tip + offset along the outer phalanx for a
/// tip marker; IP + along·a + above·v for the nail marker (v = −palmar normal).
fn expected_marker(truth: &FrameResult, name: MarkerSite, tip_offset: f64, nail: [f64; 2]) -> DVec3 {
    let f = finger(truth, name.finger());
    let r = truth.hands[0].hand_pose.rotation;
    let outer = r * f.outer_frame.x_axis;
    match name {
        MarkerSite::ThumbNail => f.joints[2] + outer * nail[0] - r * f.outer_frame.z_axis * nail[1],
        _ => f.joints[3] + outer * tip_offset,
    }
}

fn all_frames(sim: &Simulation) -> impl Iterator<Item = (&Frame, &Vec<PointLabel>, &FrameResult)> {
    sim.calibration
        .iter()
        .zip(&sim.calibration_labels)
        .zip(&sim.calibration_truth)
        .chain(sim.tracking.iter().zip(&sim.tracking_labels).zip(&sim.truth))
        .map(|((f, l), t)| (f, l, t))
}

#[test]
fn same_seed_same_session_other_seed_other_session() {
    let s = Scenario { calibration_s: 3.0, tracking_s: 3.0, ..Scenario::default() };
    let a = simulate(&s);
    let b = simulate(&s);
    assert_eq!(a.calibration, b.calibration);
    assert_eq!(a.tracking, b.tracking);
    assert_eq!(a.truth, b.truth);
    assert_eq!(a.calibration_truth, b.calibration_truth);
    assert_eq!(a.hand, b.hand);
    let c = simulate(&Scenario { seed: 2, ..s.clone() });
    assert_ne!(a.hand, c.hand);
    let differing = a.tracking.iter().zip(&c.tracking).filter(|(x, y)| x.markers[0].position != y.markers[0].position).count();
    assert_eq!(differing, a.tracking.len());
    // The same prefix of a longer session: the motion is a function of time, not of the length
    // of the tracking part (the calibration part has the same length here).
    let long = simulate(&Scenario { tracking_s: 5.0, ..s });
    assert_eq!(long.calibration, a.calibration);
    assert_eq!(&long.truth[..a.truth.len()], &a.truth[..]);
}

#[test]
fn noise_levels_change_nothing_but_the_noise() {
    let s = Scenario { calibration_s: 2.0, tracking_s: 2.0, ..Scenario::default() };
    let noisy = simulate(&s);
    let clean = simulate(&s.clone().noiseless());
    assert_eq!(noisy.truth, clean.truth);
    assert_eq!(noisy.tracking_labels, clean.tracking_labels);
    for (a, b) in noisy.tracking.iter().zip(&clean.tracking) {
        assert_eq!(a.markers.iter().map(|m| m.id).collect::<Vec<_>>(), b.markers.iter().map(|m| m.id).collect::<Vec<_>>());
        let d = DVec3::from_array(a.markers[0].position) - DVec3::from_array(b.markers[0].position);
        assert!(d.length() > 0.0 && d.length() < 3.0);
    }
}

#[test]
fn frame_counters_times_and_target_lines() {
    let sim = default_sim();
    let s = Scenario::default();
    assert_eq!(sim.calibration.len(), 14 * 120);
    assert_eq!(sim.tracking.len(), 20 * 120);
    for (i, f) in sim.calibration.iter().chain(&sim.tracking).enumerate() {
        assert_eq!(f.number, s.first_frame + i as u64);
        assert!((f.ts.unwrap() - (36000.0 + i as f64 / 120.0)).abs() < 1e-9);
        assert_eq!(f.bodies.len(), 1);
        assert_eq!((f.bodies[0].id, f.bodies[0].quality), (0, 1.0));
        assert_eq!(f.bodies_calibrated, Some(1));
        assert!(target_pose(f).is_proper(1e-12));
    }
    for (t, f) in sim.truth.iter().zip(&sim.tracking) {
        assert_eq!((t.frame, t.ts), (f.number, f.ts));
        assert_eq!(t.hands.len(), 1);
        let h = &t.hands[0];
        assert_eq!((h.name.as_str(), h.side, h.id, h.tracked), ("right", Side::Right, 0, true));
        assert_eq!(h.fingers.iter().map(|f| f.finger).collect::<Vec<_>>(), Finger::ALL.to_vec());
        assert!(h.fingers.iter().all(|f| f.has_joints && f.state == FingerState::Measured));
    }
}

#[test]
fn every_frame_lights_exactly_its_slot() {
    let schedules = [
        Scenario { calibration_s: 2.0, tracking_s: 2.0, ..Scenario::default() },
        Scenario { calibration_s: 2.0, tracking_s: 2.0, slot_phase: 4, first_frame: 7, ..Scenario::default() },
        Scenario {
            calibration_s: 2.0,
            tracking_s: 2.0,
            slots: vec![
                vec![MarkerSite::ThumbTip, MarkerSite::Ring],
                vec![MarkerSite::ThumbNail, MarkerSite::Index, MarkerSite::Little],
                vec![MarkerSite::Middle],
            ],
            slot_phase: 2,
            ..Scenario::default()
        },
        Scenario { calibration_s: 2.0, tracking_s: 2.0, ..Scenario::default().passive() },
    ];
    for s in schedules {
        let sim = simulate(&s);
        let mut ids = Vec::new();
        for (frame, labels, _) in all_frames(&sim) {
            let slot = &s.slots[((frame.number + s.slot_phase) % s.slots.len() as u64) as usize];
            assert_eq!(frame.markers.len(), slot.len());
            let mut got: Vec<MarkerSite> = labels.iter().map(|l| l.marker().unwrap()).collect();
            assert!(labels.iter().all(|l| l.hand() == Some(0)));
            got.sort();
            let mut want = slot.clone();
            want.sort();
            assert_eq!(got, want, "frame {}", frame.number);
            assert!(frame.markers.iter().all(|m| m.quality == 1.0));
            ids.extend(frame.markers.iter().map(|m| m.id));
        }
        // Ids are not labels: every report gets a new one.
        let n = ids.len();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), n);
        if s.slots.len() == 1 {
            // Passive markers: the order is shuffled, so the label at a position varies.
            let first: Vec<MarkerSite> = sim.tracking_labels.iter().map(|l| l[0].marker().unwrap()).collect();
            assert!(MarkerSite::ALL.iter().all(|m| first.contains(m)));
        }
    }
}

#[test]
fn straight_long_fingers_trace_spheres_around_their_mcps_in_target_coordinates() {
    let sim = noiseless_passive_sim();
    let hand = &sim.hand;
    let mut sprawl_frames = 0;
    for ((frame, labels), phase) in sim.calibration.iter().zip(&sim.calibration_labels).zip(&sim.calibration_phases) {
        let target = target_pose(frame);
        for (f, geom) in &hand.long_fingers {
            let m = target.inverse_transform_point(marker(frame, labels, f.tip_marker()).unwrap());
            let mcp = hand.mounting.transform_point(geom.mcp);
            assert!(((m - mcp).length() - geom.straight_distance()).abs() < 1e-9, "{f}");
            // The flexion plane contains the up vector: the marker has no component along the
            // plane normal up × e1, e1 = the direction at the spread abduction.
            let up = hand.mounting.transform_vector(geom.up);
            let e1 = hand.mounting.transform_vector(geom.forward_direction(hand.spread_of(*f).to_radians()));
            assert!((m - mcp).dot(up.cross(e1)).abs() < 1e-9);
        }
        if *phase == CalibrationPhase::Sprawl {
            sprawl_frames += 1;
        }
        // The thumb is straight throughout: its tip marker on the sphere around the CMC.
        let thumb = hand.thumb.unwrap();
        let tip = target.inverse_transform_point(marker(frame, labels, MarkerSite::ThumbTip).unwrap());
        assert!(((tip - hand.mounting.transform_point(thumb.cmc)).length() - thumb.straight_distance()).abs() < 1e-9);
    }
    assert_eq!(sprawl_frames, 8 * 120);
    assert_eq!(sim.calibration_phases.iter().filter(|p| **p == CalibrationPhase::ThumbCircle).count(), 6 * 120);
}

#[test]
fn calibration_phases_move_what_they_should() {
    let sim = noiseless_passive_sim();
    let hand = &sim.hand;
    let in_target = |k: usize, name: MarkerSite| {
        let f = &sim.calibration[k];
        target_pose(f).inverse_transform_point(marker(f, &sim.calibration_labels[k], name).unwrap())
    };
    let sprawl: Vec<usize> = (0..sim.calibration.len()).filter(|k| sim.calibration_phases[*k] == CalibrationPhase::Sprawl).collect();
    let circle: Vec<usize> = (0..sim.calibration.len()).filter(|k| sim.calibration_phases[*k] == CalibrationPhase::ThumbCircle).collect();
    // The largest distance between two positions of a marker (every 3rd frame).
    let spread = |ks: &[usize], name| {
        let ps: Vec<DVec3> = ks.iter().step_by(3).map(|k| in_target(*k, name)).collect();
        let mut max: f64 = 0.0;
        for (i, a) in ps.iter().enumerate() {
            for b in &ps[i + 1..] {
                max = max.max((*a - *b).length());
            }
        }
        max
    };
    for (f, geom) in &hand.long_fingers {
        // Swinging −25…60° moves the marker along a chord of 2R·sin(42.5°) ≈ 1.35 R.
        let moved = spread(&sprawl, f.tip_marker());
        assert!(moved > 1.25 * geom.straight_distance(), "{f}: {moved}");
        assert!(spread(&circle, f.tip_marker()) < 1e-9);
    }
    assert!(spread(&sprawl, MarkerSite::ThumbTip) < 1e-9);
    // Circling on a 25–30° cone: the tip sweeps a circle of diameter 2·R·sin(cone) ≥ 0.84 R.
    let thumb = hand.thumb.unwrap();
    assert!(spread(&circle, MarkerSite::ThumbTip) > 0.8 * thumb.straight_distance());
}

#[test]
fn the_thumb_markers_keep_their_separation() {
    let sim = noiseless_passive_sim();
    let thumb: ThumbGeometry = sim.hand.thumb.unwrap();
    for (frame, labels, _) in all_frames(sim) {
        let a = marker(frame, labels, MarkerSite::ThumbTip).unwrap();
        let b = marker(frame, labels, MarkerSite::ThumbNail).unwrap();
        assert!(((a - b).length() - thumb.marker_separation()).abs() < 1e-9);
    }
}

#[test]
fn marker_and_target_noise_have_the_asked_for_spread() {
    let sim = default_sim();
    let s = Scenario::default();
    let mut errors = Vec::new();
    for (frame, labels, truth) in all_frames(sim) {
        for (m, label) in frame.markers.iter().zip(labels) {
            let e = DVec3::from_array(m.position) - expected_marker(truth, label.marker().unwrap(), s.tip_offset_mm, s.thumb_nail_mm);
            errors.extend(e.to_array());
        }
    }
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let sd = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(n > 12_000.0);
    assert!(mean.abs() < 0.01, "{mean}");
    assert!((sd / 0.25 - 1.0).abs() < 0.1, "marker SD {sd}");

    let (mut pos, mut ang) = (Vec::new(), Vec::new());
    for (frame, truth) in sim.calibration.iter().chain(&sim.tracking).zip(&sim.target_truth) {
        let reported = target_pose(frame);
        pos.extend((reported.translation - truth.translation).to_array());
        let rel: DMat3 = reported.rotation * truth.rotation.transpose();
        let cos = ((rel.x_axis.x + rel.y_axis.y + rel.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0);
        ang.push(cos.acos().to_degrees());
    }
    let sd_pos = (pos.iter().map(|e| e * e).sum::<f64>() / pos.len() as f64).sqrt();
    let rms_ang = (ang.iter().map(|e| e * e).sum::<f64>() / ang.len() as f64).sqrt();
    assert!((sd_pos / 0.1 - 1.0).abs() < 0.1, "target position SD {sd_pos}");
    assert!((rms_ang / 0.03 - 1.0).abs() < 0.1, "target rotation RMS {rms_ang}°");
    // The true target pose is the hand pose without the mounting: hand = target ∘ mounting.
    for (t, truth) in sim.truth.iter().zip(&sim.target_truth[sim.calibration.len()..]) {
        let hand = truth.compose(&sim.hand.mounting);
        assert!((hand.translation - t.hands[0].hand_pose.translation).length() < 1e-9);
    }
}

#[test]
fn truth_joints_are_consistent_with_the_geometry_and_the_markers() {
    let sim = noiseless_sim();
    let hand = &sim.hand;
    let s = Scenario::default();
    let thumb = hand.thumb.unwrap();
    let mut checked_markers = 0;
    for (frame, labels, truth) in all_frames(sim) {
        let pose = truth.hands[0].hand_pose;
        for f in &truth.hands[0].fingers {
            let want = match f.finger {
                Finger::Thumb => thumb.lengths,
                other => hand.long_finger(other).unwrap().lengths,
            };
            assert_eq!(f.lengths, FingerLengths::root_to_tip(f.finger, want));
            let j = f.joints;
            for (k, l) in want.iter().enumerate() {
                assert!(((j[k + 1] - j[k]).length() - l).abs() < 1e-9, "{} bone {k}", f.finger);
            }
            let base = match f.finger {
                Finger::Thumb => thumb.cmc,
                other => hand.long_finger(other).unwrap().mcp,
            };
            assert!((pose.transform_point(base) - j[0]).length() < 1e-9);
            assert!((pose.transform_point(f.tip_hand) - j[3]).length() < 1e-9);
            // The outer frame is a rotation whose first axis runs along the outer phalanx.
            let o = f.outer_frame;
            assert!(((o.transpose() * o) - DMat3::IDENTITY).abs().to_cols_array().iter().all(|e| *e < 1e-12));
            assert!((o.determinant() - 1.0).abs() < 1e-12);
            let distal = (j[3] - j[2]).normalize();
            assert!((pose.rotation * o.x_axis - distal).length() < 1e-9);
            if let Some(a) = f.angles_deg.long_finger() {
                // The paper's coupling holds exactly: PIP = q(d)·DIP.
                let g = hand.long_finger(f.finger).unwrap();
                let d = ((j[3] + distal * g.tip_offset) - j[0]).length() / g.straight_distance();
                let q = hand.coupling.pip_per_dip(d.min(1.0));
                assert!((a.pip - q * a.dip).abs() < 1e-7);
                // And the angles are those of the joints: the PIP angle between the bones.
                let (b1, b2) = ((j[1] - j[0]).normalize(), (j[2] - j[1]).normalize());
                assert!((b1.cross(b2).length().atan2(b1.dot(b2)).to_degrees() - a.pip).abs() < 1e-6);
            } else {
                let (b1, b2) = ((j[1] - j[0]).normalize(), (j[2] - j[1]).normalize());
                let a = f.angles_deg.thumb().expect("the thumb's angles");
                assert!((b1.cross(b2).length().atan2(b1.dot(b2)).to_degrees() - a.mcp.abs()).abs() < 1e-6);
            }
        }
        // A reported marker sits tip_offset ahead of the truth tip along the outer phalanx.
        for (m, label) in frame.markers.iter().zip(labels) {
            let name = label.marker().unwrap();
            if name != MarkerSite::ThumbNail {
                let f = finger(truth, name.finger());
                let along = (f.joints[3] - f.joints[2]).normalize();
                let want = f.joints[3] + along * s.tip_offset_mm;
                assert!((DVec3::from_array(m.position) - want).length() < 1e-9, "{name}");
                checked_markers += 1;
            }
        }
    }
    assert!(checked_markers > 3000);
}

#[test]
fn fingertip_speeds_are_realistic() {
    let sim = default_sim();
    for (name, truth) in [("calibration", &sim.calibration_truth), ("tracking", &sim.truth)] {
        let mut speeds = Vec::new();
        for w in truth.windows(2) {
            for (a, b) in w[0].hands[0].fingers.iter().zip(&w[1].hands[0].fingers) {
                speeds.push((b.joints[3] - a.joints[3]).length() * 120.0 / 1000.0); // m/s
            }
        }
        speeds.sort_by(f64::total_cmp);
        let p = |q: f64| speeds[((speeds.len() - 1) as f64 * q) as usize];
        assert!(p(0.99) < 1.5, "{name}: 99th percentile {} m/s", p(0.99));
        assert!(p(1.0) < 2.5, "{name}: max {} m/s", p(1.0));
        // Something moves: the median tip is not still.
        assert!(p(0.5) > 0.05, "{name}: median {} m/s", p(0.5));
    }
}

#[test]
fn free_motion_has_fists_and_flat_hands() {
    let sim = default_sim();
    let hand = &sim.hand;
    let (mut fist, mut flat) = (0, 0);
    for t in &sim.truth {
        let long: Vec<&FingerResult> = t.hands[0].fingers.iter().filter(|f| f.finger != Finger::Thumb).collect();
        // Tips curled behind the MCPs (along each finger's neutral direction, hand coordinates).
        if long.iter().all(|f| {
            let g = hand.long_finger(f.finger).unwrap();
            (f.tip_hand - g.mcp).dot(g.neutral) < 0.0
        }) {
            fist += 1;
        }
        let long_angles = |f: &FingerResult| f.angles_deg.long_finger().expect("a long finger");
        if long.iter().all(|f| long_angles(f).dip < 0.5 && long_angles(f).pip < 1.5) {
            flat += 1;
        }
        for f in &long {
            let a = long_angles(f);
            assert!((-20.0 - 1e-9..=85.0 + 1e-9).contains(&a.mcp_flexion) && a.pip <= 110.0 + 1e-9 && (0.0..=70.0 + 1e-9).contains(&a.dip));
            assert!((a.mcp_abduction - hand.spread_of(f.finger)).abs() <= 10.0 + 1e-9);
        }
        let th = finger(t, Finger::Thumb).angles_deg.thumb().expect("the thumb's angles");
        assert!((0.0..=50.0 + 1e-9).contains(&th.mcp) && (-10.0 - 1e-9..=70.0 + 1e-9).contains(&th.ip));
    }
    // Several seconds of each in 20 s.
    assert!(fist > 120 && flat > 60, "fist frames {fist}, flat frames {flat}");
}

#[test]
fn room_motion_wanders_or_stays() {
    let moving = noiseless_sim();
    let still = simulate(&Scenario { calibration_s: 1.0, tracking_s: 1.0, room_motion: false, ..Scenario::default().noiseless() });
    let first = target_pose(&still.calibration[0]);
    for f in still.calibration.iter().chain(&still.tracking) {
        assert_eq!(target_pose(f), first);
    }
    let positions: Vec<DVec3> = moving.calibration.iter().chain(&moving.tracking).map(|f| target_pose(f).translation).collect();
    let max_dev = positions.iter().map(|p| (*p - DVec3::new(0.0, 0.0, 1000.0)).abs().max_element()).fold(0.0, f64::max);
    assert!(max_dev > 60.0 && max_dev <= 150.0 + 1e-9, "{max_dev}");
}

#[test]
fn left_hands_are_mirrored() {
    let sim = simulate(&Scenario { side: Side::Left, calibration_s: 8.0, tracking_s: 1.0, ..Scenario::default().noiseless() });
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    assert_eq!((device.hands[0].side, device.hands[0].name.as_str()), (Side::Left, "left"));
    let t = &sim.calibration_truth[sim.calibration_truth.len() / 2];
    assert_eq!(t.hands[0].side, Side::Left);
    // Left hand: y points toward the little finger, so the thumb CMC is at negative y and the
    // little MCP at positive y; the sprawl's positive index abduction turns the tip toward −y.
    let hand = &sim.hand;
    assert!(hand.thumb.unwrap().cmc.y < -15.0);
    assert!(hand.long_finger(Finger::Little).unwrap().mcp.y > 45.0);
    let index = finger(t, Finger::Index);
    let g = hand.long_finger(Finger::Index).unwrap();
    assert!(hand.spread_deg[0] > 4.0);
    assert!(g.thumbward.y < -0.95);
    let lateral = (index.tip_hand - g.mcp).dot(DVec3::Y);
    assert!(lateral < -5.0, "{lateral}");
    // The hand frame stays right-handed on a left hand.
    assert!((t.hands[0].hand_pose.rotation.determinant() - 1.0).abs() < 1e-12);
}

#[test]
fn device_files_are_accepted_and_say_what_the_scenario_says() {
    for s in [
        Scenario::default(),
        Scenario::default().passive(),
        Scenario { side: Side::Left, slot_phase: 5, tip_offset_mm: 4.5, thumb_nail_mm: [9.0, 6.5], ..Scenario::default() },
    ] {
        let d = DeviceConfig::from_toml_str(&s.device_toml()).unwrap_or_else(|e| panic!("{e}\n{}", s.device_toml()));
        let h = &d.hands[0];
        assert_eq!((h.name.as_str(), h.side, h.target), (s.side.name(), s.side, 0));
        assert_eq!(h.fingers, Finger::ALL.to_vec());
        assert_eq!((h.tip_offset_mm, h.thumb_nail_mm, h.slot_phase), (s.tip_offset_mm, s.thumb_nail_mm, s.slot_phase));
        assert_eq!(h.slots, s.slots);
        assert_eq!(h.is_passive(), s.slots.len() == 1);
    }
    assert_eq!(default_sim().device_toml, Scenario::default().device_toml());
}

#[test]
fn write_files_writes_what_the_parsers_read_back() {
    let s = Scenario { calibration_s: 2.0, tracking_s: 1.5, ..Scenario::default() };
    let sim = simulate(&s);
    let dir = std::env::temp_dir().join(format!("fingertrack-sim-test-{}", std::process::id())).join("nested");
    let _ = std::fs::remove_dir_all(&dir);
    fingertrack_sim::write_files(&sim, &dir).unwrap();

    let device = std::fs::read_to_string(dir.join("device.toml")).unwrap();
    assert_eq!(DeviceConfig::from_toml_str(&device).unwrap().hands[0].slots, s.slots);

    for (file, frames) in [("calib.dtrack", &sim.calibration), ("track.dtrack", &sim.tracking)] {
        let bytes = std::fs::read(dir.join(file)).unwrap();
        let mut reader = RecordingReader::new(&bytes[..]);
        let mut frame = Frame::default();
        let mut k = 0;
        while let Some(datagram) = reader.next_datagram().unwrap() {
            let report = parse_datagram(datagram, &mut frame).unwrap();
            assert!(report.is_clean());
            let want = &frames[k];
            assert_eq!((frame.number, frame.markers.len(), frame.bodies.len()), (want.number, want.markers.len(), 1));
            assert!((frame.ts.unwrap() - want.ts.unwrap()).abs() < 1e-6);
            for (a, b) in frame.markers.iter().zip(&want.markers) {
                assert_eq!(a.id, b.id);
                assert!((DVec3::from_array(a.position) - DVec3::from_array(b.position)).length() < 1e-3);
            }
            let (a, b) = (target_pose(&frame), target_pose(want));
            assert!((a.translation - b.translation).length() < 1e-3);
            assert!((a.rotation - b.rotation).abs().to_cols_array().iter().all(|e| *e <= 5e-7 + 1e-12));
            k += 1;
        }
        assert_eq!(k, frames.len(), "{file}");
    }

    let truth = std::fs::read_to_string(dir.join("truth.jsonl")).unwrap();
    let lines: Vec<&str> = truth.lines().collect();
    assert_eq!(lines.len(), sim.truth.len());
    assert!(lines[0].starts_with(&format!("{{\"frame\":{},\"ts\":", sim.tracking[0].number)));
    for name in ["\"thumb\":", "\"cmc\":", "\"index\":", "\"little\":", "\"dip\":", "\"metacarpal\":"] {
        assert!(lines.iter().all(|l| l.contains(name)), "{name}");
    }
    std::fs::remove_dir_all(dir.parent().unwrap()).unwrap();
}
