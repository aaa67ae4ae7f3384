//! The thumb through fast pinches with its two markers in different time slots (issue 8 item 3
//! follow-up): on realistic hands doing the mixed routine (free motion, pinches, a fist,
//! crossing fingers), one marker per slot at 60 Hz, so each thumb marker is measured every sixth
//! frame and predicted in between. A prediction carried across the line through the CMC in a fast
//! pinch used to latch the wrong sign of the thumb's bending-plane normal, which mirrors the thumb
//! (IP flexion near −110° where the truth is +40°) until the next flip; the thumb inverse
//! kinematics now takes the mirror image when the sign-continuous thumb is anatomically impossible.

use fingertrack::accuracy::Accuracy;
use fingertrack::run::calibrate_frames;
use fingertrack_core::Finger;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{HandKind, Realism, Routine, Scenario, Simulation, simulate};

/// The demo's session (`fingertrack demo --fast --seed N [--calibration-thumb-bend-s 5]`): a
/// fully realistic hand, the mixed routine, 60 Hz, 20 s, one marker per slot.
fn session(seed: u64, thumb_bend_s: f64) -> Scenario {
    Scenario {
        seed,
        hand: HandKind::Realistic(Realism::FULL),
        routine: Routine::Mixed,
        rate_hz: 60.0,
        tracking_s: 20.0,
        calibration_thumb_bend_s: thumb_bend_s,
        ..Scenario::default()
    }
}

/// Tracks the session with the profile its own calibration gives; the thumb's joint RMS (mm) and
/// the RMS and largest error (degrees) of its IP flexion angle over the frames with an estimate.
fn track(sim: &Simulation) -> (f64, f64, f64) {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile: Profile = calibrate_frames(&device, &sim.calibration).expect("calibration succeeds");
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
            let d = r.angles_deg[1] - t.angles_deg[1];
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
        let (without, ip_rms_without, _) = track(&simulate(&session(seed, 0.0)));
        let (with, ip_rms, ip_worst) = track(&simulate(&session(seed, 5.0)));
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
