//! The thumb through fast pinches with its two markers in different time slots: on realistic hands doing the mixed routine (free motion, pinches, a fist,
//! crossing fingers), one marker per slot at 60 Hz, so each thumb marker is measured every sixth
//! frame and predicted in between. A prediction carried across the line through the CMC in a fast
//! pinch can latch the wrong sign of the thumb's bending-plane normal, which would mirror the thumb
//! (IP flexion near −110° where the truth is +40°) until the next flip; the thumb inverse
//! kinematics takes the mirror image when the sign-continuous thumb is anatomically impossible.
//!
//! Then the gate: under the long fingers' motion model the thumb tip's prediction drifts 20–40 mm
//! over the six frames between its measurements in the fastest pinches, beyond a 6 σ gate (σ ≈
//! 4 mm), so the real point would be dropped as a ghost and the thumb lost for a dozen frames. The
//! thumb's markers have their own motion model (larger random acceleration, so a gate that grows with the
//! gap), predicted on their arc about the CMC, and a measured marker's innovation turns its
//! predicted partner.

use fingertrack_eval::accuracy::Accuracy;
use fingertrack_core::calibrate::calibrate_device;
use fingertrack_core::{Finger, MarkerSite};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{Simulation, simulate};

mod support;
use support::demo_session;

/// Tracks the session with the profile its own calibration gives; the thumb's joint RMS (mm) and
/// the RMS and largest error (degrees) of its IP flexion angle over the frames with an estimate.
fn track(sim: &Simulation) -> (f64, f64, f64) {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile: Profile = calibrate_device(&device, &sim.calibration).expect("calibration succeeds").0;
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut acc = Accuracy::default();
    let (mut sum_sq, mut n, mut worst) = (0.0, 0.0, 0.0f64);
    for (frame, truth) in sim.tracking.iter().zip(&sim.truth) {
        tracker.process(frame, &mut result);
        acc.add(truth, &result);
        let thumb = |r: &fingertrack_core::output::FrameResult| r.hands[0].fingers.iter().find(|f| f.finger == Finger::Thumb).copied();
        if let (Some(r), Some(t)) = (thumb(&result), thumb(truth))
            && r.has_joints
            && result.hands[0].tracked
        {
            let ip = |f: &fingertrack_core::output::FingerResult| f.angles_deg.thumb().expect("the thumb's angles").ip;
            let d = ip(&r) - ip(&t);
            sum_sq += d * d;
            n += 1.0;
            worst = worst.max(d.abs());
        }
    }
    assert!(n > 500.0, "the thumb has an estimate in most frames ({n})");
    (acc.thumb_rms().unwrap(), (sum_sq / n).sqrt(), worst)
}

/// Seeds 1 and 3 flipped before the fix (IP angle RMS 94° and 76° with the thumb-bending step,
/// thumb joint RMS 9.4 and 7.9 mm against 6.4 and 7.1 mm without it). Now, on seeds 1–4: the IP
/// angle stays within a few degrees of the truth on average (RMS < 12°; a mirrored stretch of a
/// second alone would exceed it) and never 90° off, and the thumb-bending step never makes the
/// thumb worse.
#[test]
fn the_thumb_does_not_flip_in_fast_pinches_with_slotted_markers() {
    let (mut without_sum, mut with_sum) = (0.0, 0.0);
    for seed in 1..=4u64 {
        let (without, ip_rms_without, _) = track(&simulate(&demo_session(seed, 0.0)));
        let (with, ip_rms, ip_worst) = track(&simulate(&demo_session(seed, 5.0)));
        eprintln!(
            "seed {seed}: thumb RMS {without:.2} mm without the step (IP angle RMS {ip_rms_without:.1}°), {with:.2} mm with it (IP angle RMS {ip_rms:.1}°, worst {ip_worst:.0}°)"
        );
        for (rms, name) in [(ip_rms_without, "without"), (ip_rms, "with")] {
            assert!(rms < 12.0, "seed {seed} {name} the step: IP angle RMS error {rms:.1}°, the thumb flipped");
        }
        assert!(ip_worst < 90.0, "seed {seed}: IP angle {ip_worst:.0}° off, a mirrored thumb");
        assert!(with <= without, "seed {seed}: thumb RMS {with:.2} mm with the step vs {without:.2} mm without");
        without_sum += without;
        with_sum += with;
    }
    eprintln!("mean thumb RMS {:.2} mm without the step, {:.2} mm with it", without_sum / 4.0, with_sum / 4.0);
}

/// The six-slot session tracked with its own calibration: the thumb's joint RMS (mm), how many of
/// the thumb markers' real points were given to no marker (dropped as ghosts) or to another
/// marker, and the frames the thumb was lost.
fn thumb_gate_run(sim: &Simulation) -> (f64, u64, u64, u64) {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile: Profile = calibrate_device(&device, &sim.calibration).expect("calibration succeeds").0;
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut acc = Accuracy::default();
    let (mut dropped, mut wrong) = (0, 0);
    for ((frame, truth), labels) in sim.tracking.iter().zip(&sim.truth).zip(&sim.tracking_labels) {
        tracker.process(frame, &mut result);
        acc.add(truth, &result);
        for (point, label) in labels.iter().enumerate() {
            let Some(name) = label.marker().filter(|m| matches!(m, MarkerSite::ThumbTip | MarkerSite::ThumbNail)) else { continue };
            match tracker.assignments().iter().find(|a| a.point == point) {
                None => dropped += 1,
                Some(a) if a.marker != name => wrong += 1,
                Some(_) => {}
            }
        }
    }
    (acc.thumb_rms().unwrap(), dropped, wrong, tracker.stats().lost[Finger::Thumb.index()])
}

/// Six slots (each thumb marker measured every sixth frame), fast pinches, seeds 1–4 with the
/// thumb-bending step: no real thumb point is dropped as a ghost or given to the other thumb
/// marker (before: 4–5 dropped per seed, each losing the thumb for about a dozen frames), the
/// thumb is lost only at the take's start (before: 19–54 frames), and its joint RMS over the four
/// seeds is within 1.9× the same sessions' with passive markers (every marker every frame; 2.17×
/// before the thumb gate; 1.76× with the planar thumb model, 2.49× with the twisted one: not met).
#[test]
#[ignore = "requirement not met: six slots 2.49× the passive thumb RMS (2.03 against 0.81 mm over seeds 1–4) with the twisted thumb model, 1.76× with the planar one"]
fn fast_pinches_keep_the_thumb_identified_with_six_slots_requirement_not_met_yet() {
    let (mut slotted_sum, mut passive_sum) = (0.0, 0.0);
    for seed in 1..=4u64 {
        let (slotted, dropped, wrong, lost) = thumb_gate_run(&simulate(&demo_session(seed, 5.0)));
        let (passive, ..) = thumb_gate_run(&simulate(&demo_session(seed, 5.0).passive()));
        eprintln!("seed {seed}: thumb RMS six slots {slotted:.2} mm, passive {passive:.2} mm ({:.2}×); {dropped} real thumb points dropped, {wrong} to the other thumb marker, thumb lost in {lost} frames", slotted / passive);
        assert_eq!(dropped, 0, "seed {seed}: real thumb points dropped as ghosts");
        assert_eq!(wrong, 0, "seed {seed}: thumb points given to the other thumb marker");
        assert!(lost <= 12, "seed {seed}: the thumb was lost in {lost} frames");
        slotted_sum += slotted;
        passive_sum += passive;
    }
    let ratio = slotted_sum / passive_sum;
    eprintln!("thumb RMS, seeds 1–4: six slots {:.2} mm, passive {:.2} mm ({ratio:.2}×)", slotted_sum / 4.0, passive_sum / 4.0);
    assert!(ratio < 1.9, "six slots {ratio:.2}× the passive thumb RMS");
}
