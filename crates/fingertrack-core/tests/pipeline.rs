//! End to end on simulated model-conforming hands: calibration accuracy, tracking accuracy per
//! time-slot schedule, and the `gl` output rebuilt by the clients' rule.

use fingertrack_eval::accuracy::Accuracy;
use fingertrack_core::calibrate::calibrate_device;
use fingertrack_core::device::parse_slot_schedule;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::gl::{gl_hand, rebuild_finger};
use fingertrack_core::output::FingerState;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::{Finger, Side};
use fingertrack_dtrack::{parse_gl_datagram, write_gl_datagram};
use fingertrack_sim::{Scenario, Simulation, simulate};
use glam::{DMat3, DVec3};

fn scenario(seed: u64, slots: &str, side: Side) -> Scenario {
    Scenario { seed, side, rate_hz: 60.0, slots: parse_slot_schedule(slots).unwrap(), ..Scenario::default() }
}

fn calibrate(sim: &Simulation) -> (DeviceConfig, Profile) {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_device(&device, &sim.calibration).expect("calibration succeeds on a simulated sprawl").0;
    (device, profile)
}

const ONE_PER_SLOT: &str = "thumb_tip;thumb_nail;index;middle;ring;little";
const THREE_SLOTS: &str = "thumb_tip,index;thumb_nail,ring;middle,little";
const PASSIVE: &str = "passive";

/// Calibration recovers every MCP within 1 mm, every straight marker distance within 0.5 mm and
/// the thumb CMC within 3 mm (noise 0.25 mm per marker axis, 0.1 mm / 0.03° on the target,
/// arbitrary mounting, the hand moving through the room), for several hands and schedules.
#[test]
fn calibration_recovers_the_simulated_hand() {
    for (seed, slots, side) in [
        (1, ONE_PER_SLOT, Side::Right),
        (2, PASSIVE, Side::Right),
        (3, THREE_SLOTS, Side::Left),
        (4, PASSIVE, Side::Left),
        (5, ONE_PER_SLOT, Side::Left),
    ] {
        let sim = simulate(&scenario(seed, slots, side));
        let (_, profile) = calibrate(&sim);
        let hand = &profile.hands[0];
        let mut worst_mcp: f64 = 0.0;
        let mut worst_r: f64 = 0.0;
        for (finger, truth) in &sim.hand.long_fingers {
            let got = hand.long_finger(*finger).unwrap();
            // Compare in target coordinates: the calibrated hand frame may differ from the true one slightly.
            let got_mcp = hand.hand_in_target.transform_point(got.geometry.mcp);
            let true_mcp = sim.hand.mounting.transform_point(truth.mcp);
            let e_mcp = (got_mcp - true_mcp).length();
            let e_r = (got.geometry.straight_distance() - truth.straight_distance()).abs();
            assert!(e_mcp < 1.0, "seed {seed} {slots}: {finger} MCP off by {e_mcp:.3} mm");
            assert!(e_r < 0.5, "seed {seed} {slots}: {finger} straight distance off by {e_r:.3} mm");
            worst_mcp = worst_mcp.max(e_mcp);
            worst_r = worst_r.max(e_r);
        }
        let thumb = hand.thumb.unwrap();
        let true_thumb = sim.hand.thumb.unwrap();
        let e_cmc = (hand.hand_in_target.transform_point(thumb.geometry.cmc) - sim.hand.mounting.transform_point(true_thumb.cmc)).length();
        assert!(e_cmc < 3.0, "seed {seed} {slots}: thumb CMC off by {e_cmc:.3} mm");
        // The hand frame: z is the true up vector, x the true distal axis (model hand: one common up).
        let true_z = sim.hand.mounting.transform_vector(DVec3::Z);
        let e_z = hand.hand_in_target.rotation.z_axis.angle_between(true_z).to_degrees();
        assert!(e_z < 1.0, "seed {seed}: up vector off by {e_z:.3}°");
        assert_eq!(hand.side, side);
        eprintln!("seed {seed} {slots:>42}: worst MCP {worst_mcp:.3} mm, worst R {worst_r:.3} mm, thumb CMC {e_cmc:.3} mm, up {e_z:.3}°");
    }
}

fn track(sim: &Simulation, device: &DeviceConfig, profile: &Profile, settings: TrackerSettings) -> (Accuracy, Tracker) {
    let mut tracker = Tracker::new(device, profile, settings).unwrap();
    let mut result = tracker.new_result();
    let mut acc = Accuracy::default();
    for (frame, truth) in sim.tracking.iter().zip(&sim.truth) {
        tracker.process(frame, &mut result);
        acc.add(truth, &result);
        // Identification: every measured long finger's tip is near its own truth, not another finger's.
        for f in result.hands[0].fingers.iter().filter(|f| f.state == FingerState::Measured) {
            let own = truth.hands[0].fingers.iter().find(|t| t.finger == f.finger).unwrap();
            let e = (f.joints[3] - own.joints[3]).length();
            assert!(e < 20.0, "frame {}: {} tip {e:.1} mm from its truth: a swapped marker?", frame.number, f.finger);
        }
    }
    (acc, tracker)
}

const TWO_SLOTS: &str = "thumb_tip,index,ring;thumb_nail,middle,little";
const PAIRED_SLOTS: &str = "thumb_tip,thumb_nail;index,middle;ring,little";

/// The paper's method on a model-conforming hand, every marker seen every frame (passive schedule),
/// calibrated by our own calibration: long-finger PIP/DIP/tip RMS ≤ 3.0 mm, thumb MCP/IP/tip ≤ 1.0 mm.
/// With time slots, the motion model's prediction between a marker's updates is measured against
/// holding the last marker: with three slots at least 25 % lower long-finger error (the requirement).
#[test]
fn tracking_accuracy_on_model_conforming_hands() {
    let mut lines = Vec::new();
    let hold = TrackerSettings { hold_last: true, ..TrackerSettings::default() };
    for (slots, name) in [
        (PASSIVE, "1 slot (all markers)"),
        (TWO_SLOTS, "2 slots of 3"),
        (PAIRED_SLOTS, "3 slots of 2 (pairs)"),
        (THREE_SLOTS, "3 slots of 2"),
        (ONE_PER_SLOT, "6 slots of 1"),
    ] {
        let (mut long, mut thumb, mut long_hold, mut thumb_hold) = (0.0, 0.0, 0.0, 0.0);
        let seeds = [11, 12];
        for seed in seeds {
            let sim = simulate(&scenario(seed, slots, Side::Right));
            let (device, profile) = calibrate(&sim);
            let (acc, tracker) = track(&sim, &device, &profile, TrackerSettings::default());
            assert_eq!(tracker.stats().frames as usize, sim.tracking.len());
            let l = acc.long_finger_rms().unwrap();
            let t = acc.thumb_rms().unwrap();
            if slots == PASSIVE {
                assert!(l <= 3.0, "long-finger RMS {l:.3} mm > 3.0 mm");
                assert!(t <= 1.0, "thumb RMS {t:.3} mm > 1.0 mm");
            }
            long += l / seeds.len() as f64;
            thumb += t / seeds.len() as f64;
            let (acc, _) = track(&sim, &device, &profile, hold);
            long_hold += acc.long_finger_rms().unwrap() / seeds.len() as f64;
            thumb_hold += acc.thumb_rms().unwrap() / seeds.len() as f64;
        }
        let gain = 1.0 - long / long_hold;
        lines.push(format!(
            "{name:>22}: long fingers {long:.3} mm RMS (holding the last marker {long_hold:.3}, {:.0} % lower), thumb {thumb:.3} mm (holding {thumb_hold:.3})",
            100.0 * gain
        ));
        if slots == THREE_SLOTS || slots == PAIRED_SLOTS {
            assert!(gain >= 0.25, "{name}: prediction {long:.3} mm vs holding {long_hold:.3} mm: only {:.0} % lower", 100.0 * gain);
        }
        if slots != PASSIVE {
            assert!(long < long_hold && thumb < 1.2 * thumb_hold, "{name}: {long:.3} / {thumb:.3} mm vs holding {long_hold:.3} / {thumb_hold:.3}");
        }
    }
    for l in &lines {
        eprintln!("{l}");
    }
}

/// The `gl` datagram, written, read back by our reader and rebuilt by the clients' rule, gives the
/// JSONL joints (room coordinates) within 0.2 mm, for right and left hands.
#[test]
fn gl_rebuild_gives_the_jsonl_joints() {
    for (seed, side) in [(21, Side::Right), (22, Side::Left)] {
        let sim = simulate(&Scenario { tracking_s: 5.0, ..scenario(seed, PASSIVE, side) });
        let (device, profile) = calibrate(&sim);
        let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
        let mut result = tracker.new_result();
        let mut buf = Vec::new();
        let mut worst: f64 = 0.0;
        for frame in &sim.tracking {
            tracker.process(frame, &mut result);
            let hand = &result.hands[0];
            buf.clear();
            write_gl_datagram(&mut buf, result.frame, result.ts, 1, &[gl_hand(hand)]);
            let gl = parse_gl_datagram(&buf).unwrap();
            assert_eq!(gl.frame, frame.number);
            let gh = &gl.hands[0];
            assert_eq!(gh.right, side == Side::Right);
            assert_eq!(gh.finger_count, 5);
            let hand_rot = DMat3::from_cols_array(&gh.rotation);
            let hand_pos = DVec3::from_array(gh.position);
            // Fingers with an estimate (a finger is reported from its marker's second point on).
            for f in hand.fingers.iter().filter(|f| f.has_joints) {
                let g = &gh.fingers[f.finger.index()];
                let [root, mid, outer_root, centre] = rebuild_finger(g);
                let tip = centre + DMat3::from_cols_array(&g.rotation).x_axis * g.radius;
                // DTrack's hand frame: origin at the index MCP, +y toward the little finger.
                if f.finger == Finger::Index {
                    assert!(root.length() < 0.01, "{side}: index root {root} is not the hand origin");
                }
                if f.finger == Finger::Little {
                    assert!(root.y > 0.0, "{side}: little root {root} not on the +y side");
                }
                for (rebuilt, jsonl) in [root, mid, outer_root, tip].iter().zip(f.joints) {
                    let room = hand_rot * *rebuilt + hand_pos;
                    let e = (room - jsonl).length();
                    worst = worst.max(e);
                    assert!(e < 0.2, "{side} {}: rebuilt joint {e:.4} mm off at frame {}: rebuilt {room} jsonl {jsonl} angles {:?} state {:?}", f.finger, frame.number, f.angles_deg, f.state);
                }
            }
        }
        eprintln!("{side}: worst gl rebuild error {worst:.5} mm");
        assert!(result.hands[0].fingers.iter().any(|f| f.finger == Finger::Thumb));
    }
}

/// A motion that cannot calibrate fails with a message saying what to repeat, never a bad profile.
#[test]
fn calibration_failures_say_what_to_repeat() {
    let sim = simulate(&scenario(31, PASSIVE, Side::Right));
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    // Too few frames: too few samples.
    let e = calibrate_device(&device, &sim.calibration[..20]).unwrap_err().to_string();
    assert!(e.contains("samples") && e.contains("repeat"), "{e}");
    // A short piece of the sprawl: the fingers move through a small arc only.
    let e = calibrate_device(&device, &sim.calibration[..40]).unwrap_err().to_string();
    assert!(e.contains("moved through only") && e.contains("further up and down"), "{e}");
    // The target never seen (wrong id in the device file).
    let other = DeviceConfig::from_toml_str(&sim.device_toml.replace("target = 0", "target = 5")).unwrap();
    let e = calibrate_device(&other, &sim.calibration).unwrap_err().to_string();
    assert!(e.contains("never seen") && e.contains("target"), "{e}");
}
