//! Marker identification on simulated recordings: the slot phase lock, the start of a take
//! without motion history, target loss.

use fingertrack_core::calibrate::calibrate_device;
use fingertrack_core::device::parse_slot_schedule;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::FingerState;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::Frame;
use fingertrack_sim::{Scenario, Simulation, simulate};

const ONE_PER_SLOT: &str = "thumb_tip;thumb_nail;index;middle;ring;little";

fn setup(seed: u64, slots: &str, slot_phase: u64) -> (Simulation, DeviceConfig, Profile) {
    let sim = simulate(&Scenario { seed, rate_hz: 60.0, slots: parse_slot_schedule(slots).unwrap(), slot_phase, tracking_s: 10.0, ..Scenario::default() });
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_device(&device, &sim.calibration).expect("calibration").0;
    (sim, device, profile)
}

fn with_phase(device: &DeviceConfig, phase: u64) -> DeviceConfig {
    let mut d = device.clone();
    d.hands[0].slot_phase = phase;
    d
}

/// Largest tip error (mm) of the measured fingers over the frames from `from`, and how many were measured.
fn worst_measured_tip(tracker: &mut Tracker, sim: &Simulation, frames: &[Frame], from: usize) -> (f64, usize) {
    let mut out = tracker.new_result();
    let (mut worst, mut n) = (0.0f64, 0);
    for (i, (frame, truth)) in frames.iter().zip(&sim.truth).enumerate() {
        tracker.process(frame, &mut out);
        if i < from {
            continue;
        }
        for f in out.hands[0].fingers.iter().filter(|f| f.state == FingerState::Measured) {
            let t = truth.hands[0].fingers.iter().find(|t| t.finger == f.finger).unwrap();
            worst = worst.max((f.joints[3] - t.joints[3]).length());
            n += 1;
        }
    }
    (worst, n)
}

/// The device file says phase 0 but the tracker lit its markers with phase 2: the tracker finds
/// phase 2 from the data within a few schedule cycles, says so, and tracks correctly after it.
/// With `strict_phase` it keeps the configured phase (and the fingers are wrong).
#[test]
fn a_wrong_slot_phase_is_found_and_relocked() {
    let (sim, device, profile) = setup(21, ONE_PER_SLOT, 2);
    let wrong = with_phase(&device, 0);
    let mut tracker = Tracker::new(&wrong, &profile, TrackerSettings::default()).unwrap();
    // 2 s to re-lock, then every measured tip on its own finger.
    let (worst, n) = worst_measured_tip(&mut tracker, &sim, &sim.tracking, 120);
    assert_eq!(tracker.stats().phase_relocks, 1, "{}", tracker.stats());
    assert_eq!(tracker.slot_phase(0), Some(2));
    let warning = tracker.take_warning().expect("a re-lock warning");
    assert!(warning.contains("slot_phase = 2"), "{warning}");
    assert!(n > 400 && worst < 15.0, "after the re-lock: worst tip {worst:.1} mm over {n} measured fingers");

    let strict = TrackerSettings { strict_phase: true, ..TrackerSettings::default() };
    let mut tracker = Tracker::new(&wrong, &profile, strict).unwrap();
    let (worst, _) = worst_measured_tip(&mut tracker, &sim, &sim.tracking, 120);
    assert_eq!(tracker.stats().phase_relocks, 0);
    assert_eq!(tracker.slot_phase(0), Some(0));
    assert!(worst > 15.0, "with the wrong phase kept, fingers get other fingers' markers ({worst:.1} mm)");

    // The right phase is never re-locked.
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let (worst, _) = worst_measured_tip(&mut tracker, &sim, &sim.tracking, 0);
    assert_eq!(tracker.stats().phase_relocks, 0);
    assert!(worst < 15.0, "{worst:.1} mm");
}

/// The tracker restarts mid-take: its frame counter starts again at 0, which moves the schedule's
/// phase; the time stamps keep running. The tracker re-locks.
#[test]
fn a_counter_reset_is_relocked() {
    let (sim, device, profile) = setup(22, ONE_PER_SLOT, 0);
    let mut frames = sim.tracking.clone();
    let half = frames.len() / 2;
    // Renumber the second half from 0: frame k of it was lit as counter c = old number, now k.
    let first = frames[half].number;
    for f in &mut frames[half..] {
        f.number -= first;
    }
    let shift = first % 6;
    assert_ne!(shift, 0, "the test needs a counter reset that moves the phase");
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let (worst, n) = worst_measured_tip(&mut tracker, &sim, &frames[..half], 0);
    assert!(worst < 15.0 && n > 0);
    let mut rest = Tracker::clone(&tracker);
    let truth_rest = Simulation { truth: sim.truth[half..].to_vec(), ..sim.clone() };
    let (worst, n) = worst_measured_tip(&mut rest, &truth_rest, &frames[half..], 120);
    assert_eq!(rest.stats().phase_relocks, 1, "{}", rest.stats());
    assert_eq!(rest.slot_phase(0), Some(shift));
    assert!(n > 100 && worst < 15.0, "after the reset: worst tip {worst:.1} mm over {n}");
}

/// A tracker started in the middle of a passive take (no motion history) identifies every marker
/// from the reach geometry in its first frame and reports every finger from the second (a finger
/// is acquired on its second point, so that a single reflection never moves it); a target lost for
/// 0.3 s leaves the hand untracked for exactly those frames, after which the fingers are
/// re-acquired the same way.
#[test]
fn passive_start_and_target_loss() {
    let (sim, device, profile) = setup(23, "passive", 0);
    let start = 300;
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut out = tracker.new_result();
    let mut frames = sim.tracking[start..].to_vec();
    for f in &mut frames[60..78] {
        f.bodies.clear();
    }
    for (i, ((frame, truth), labels)) in frames.iter().zip(&sim.truth[start..]).zip(&sim.tracking_labels[start..]).enumerate() {
        tracker.process(frame, &mut out);
        let hand = &out.hands[0];
        assert_eq!(hand.tracked, !(60..78).contains(&i), "frame {i}");
        if !hand.tracked {
            continue;
        }
        assert_eq!(tracker.assignments().len(), labels.len(), "frame {i}: every point identified");
        for a in tracker.assignments() {
            assert_eq!(labels[a.point].marker(), Some(a.marker), "frame {i}");
        }
        if i == 0 || i == 78 {
            assert!(hand.fingers.iter().all(|f| f.state == FingerState::Lost && !f.has_joints), "frame {i}: acquired, not yet reported");
            continue;
        }
        for f in &hand.fingers {
            assert_eq!(f.state, FingerState::Measured, "frame {i}: {} {:?}", f.finger, f.state);
            let t = truth.hands[0].fingers.iter().find(|t| t.finger == f.finger).unwrap();
            let e = (f.joints[3] - t.joints[3]).length();
            assert!(e < 10.0, "frame {i}: {} tip {e:.1} mm from its truth", f.finger);
        }
    }
    assert_eq!(tracker.stats().target_missing, 18);
    assert_eq!(tracker.stats().ghosts, 0, "{}", tracker.stats());
    assert_eq!(tracker.stats().points_without_target, 18 * 6);
}
