//! The truth's anatomical angles (`fingertrack_sim::truth_angles`) and core's
//! (`fingertrack_core::angles`) are two implementations of docs/output.md's definition, written
//! apart (explicit ISB frames and relative rotation matrices here, dot products there): on every
//! joint of simulated sessions they agree, and the truth's angles are what the motion asked for
//! where the definition says so (a straight finger in the flat hand's plane).

use fingertrack_core::angles::{self, MetacarpalFrame};
use fingertrack_core::{Finger, Side};
use fingertrack_sim::{HandKind, Realism, Routine, Scenario, simulate};

#[test]
fn truth_angles_agree_with_cores_on_every_frame() {
    for (side, hand, routine) in [(Side::Right, HandKind::Realistic(Realism::FULL), Routine::Mixed), (Side::Left, HandKind::Realistic(Realism::FULL), Routine::Fist), (Side::Left, HandKind::Model, Routine::Free)] {
        let s = Scenario { seed: 7, side, hand, routine, tracking_s: 6.0, calibration_s: 3.0, ..Scenario::default() };
        let sim = simulate(&s);
        let h = &sim.hands[0];
        let mut n = 0;
        let mut worst = 0.0f64;
        for frame in &sim.truth {
            let hr = &frame.hands[0];
            for f in &hr.fingers {
                let jh = f.joints.map(|p| hr.hand_pose.inverse_transform_point(p));
                let core = match f.finger {
                    Finger::Thumb => {
                        let [mcp, ip] = angles::thumb_deg(-h.thumb.unwrap().plane_normal, &jh);
                        vec![("mcp", mcp), ("ip", ip)]
                    }
                    finger => {
                        let core = angles::long_finger_deg(&MetacarpalFrame::fallback(h.long_finger(finger).unwrap().neutral).unwrap(), side, &jh);
                        ["mcp_flexion", "mcp_abduction", "pip", "dip"].into_iter().zip(core).collect()
                    }
                };
                assert_eq!(core.len(), f.anatomical_deg.named().count());
                for ((name, a), (truth_name, b)) in core.into_iter().zip(f.anatomical_deg.named()) {
                    assert_eq!(name, truth_name);
                    worst = worst.max((a - b).abs());
                    n += 1;
                }
            }
        }
        assert!(n > 10_000, "{n}");
        // acos (here) against atan2 (core) near a straight bone: acos(1 − ε) is good to √ε, ~1e-8 rad.
        assert!(worst < 1e-5, "{side:?} {hand:?}: core and the truth differ by {worst}°");
    }
}

#[test]
fn the_flat_hand_hold_reads_zero_in_the_truth() {
    for side in [Side::Right, Side::Left] {
        let s = Scenario { seed: 3, side, hand: HandKind::Realistic(Realism::FULL), calibration_flat_s: 2.0, calibration_s: 3.0, tracking_s: 1.0, ..Scenario::default() };
        let sim = simulate(&s);
        let held = ((2.0 - fingertrack_sim::simulate::FLAT_BLEND_S) * s.rate_hz) as usize;
        assert!(sim.calibration_phases[..held].iter().all(|p| *p == fingertrack_sim::CalibrationPhase::Flat));
        for frame in &sim.calibration_truth[..held] {
            for f in frame.hands[0].fingers.iter().filter(|f| f.finger != Finger::Thumb) {
                assert!(f.anatomical_deg.named().all(|(_, a)| a.abs() < 1e-9), "{side:?} {:?}: {:?}", f.finger, f.anatomical_deg);
            }
        }
        // After it the sprawl moves the fingers off zero.
        let later = &sim.calibration_truth[held + 3 * s.rate_hz as usize / 2];
        assert!(later.hands[0].fingers.iter().any(|f| f.anatomical_deg.long_finger().is_some_and(|a| a.mcp_flexion.abs() > 2.0)));
    }
}
