//! The contact calibration phase: the tip spheres really touch the table and each other, the
//! true marker offsets and radii of a strapped realistic hand are drawn where they should be, and
//! the phase changes nothing before it.

use fingertrack_core::Finger;
use fingertrack_sim::{CalibrationPhase, ContactStep, HandKind, Realism, Scenario, simulate};

fn strapped(seed: u64, contact_s: f64) -> Scenario {
    Scenario {
        seed,
        rate_hz: 60.0,
        calibration_s: 7.0,
        calibration_contact_s: contact_s,
        tracking_s: 0.5,
        hand: HandKind::Realistic(Realism::STRAPPED),
        ..Scenario::default()
    }
    .noiseless()
}

/// Draws: offsets within ±1.5 mm of the nominal 6 mm, radii within 2 SD of the per-finger means;
/// the truth carries the true radius; FULL keeps the nominal offset and default radii.
#[test]
fn strapped_hands_draw_their_own_offsets_and_radii() {
    let mut spread: f64 = 0.0;
    for seed in 1..=6 {
        let sim = simulate(&strapped(seed, 0.0));
        let full = simulate(&Scenario { hand: HandKind::Realistic(Realism::FULL), ..strapped(seed, 0.0) });
        for f in Finger::ALL {
            let o = sim.hand.tip_offset(f).unwrap();
            assert!((o - 6.0).abs() <= 1.5, "{f} {o}");
            spread = spread.max((o - 6.0).abs());
            let r = sim.hand.tip_radius(f);
            let mean = [10.0, 8.0, 8.0, 7.5, 7.0][f.index()];
            assert!((r - mean).abs() <= 1.6 + 1e-12, "{f} {r}");
            assert_eq!(full.hand.tip_offset(f), Some(6.0));
            assert_eq!(full.hand.tip_radius(f), f.default_tip_radius_mm());
            let truth = sim.calibration_truth[0].hands[0].fingers.iter().find(|x| x.finger == f).unwrap();
            assert_eq!(truth.tip_radius, r);
        }
        // Everything else is the FULL hand's: the same lengths.
        assert_eq!(sim.hand.long_fingers[1].1.lengths, full.hand.long_fingers[1].1.lengths);
    }
    assert!(spread > 0.8, "offsets are drawn, not nominal: {spread}");
}

/// Without the phase the recording is what it was; with it the frames before it are unchanged.
#[test]
fn the_phase_comes_last_and_changes_nothing_before_it() {
    let plain = simulate(&Scenario { tracking_s: 0.5, ..Scenario::default() });
    let zero = simulate(&Scenario { tracking_s: 0.5, calibration_contact_s: 0.0, ..Scenario::default() });
    assert_eq!(plain.calibration, zero.calibration);
    let with = simulate(&Scenario { tracking_s: 0.5, calibration_contact_s: 3.0, ..Scenario::default() });
    assert_eq!(with.calibration.len(), plain.calibration.len() + 360);
    assert_eq!(&with.calibration[..plain.calibration.len()], &plain.calibration[..]);
    assert!(with.calibration_phases[plain.calibration.len()..].iter().all(|p| *p == CalibrationPhase::Contact));
}

/// The press: the pressed fingers' tip sphere centres stay at d + r above the table (n·C = d + r)
/// while their outer phalanges tilt from flat to 10–20°, the markers (2.5 mm) staying above the
/// table, the long fingers straight; the pinch: the spheres' centres are r_thumb + r_finger
/// apart during the holds, for index and middle, three holds each.
#[test]
fn tip_spheres_touch_the_table_and_each_other() {
    let s = strapped(3, 27.0);
    let sim = simulate(&s);
    let start = sim.calibration_phases.iter().position(|p| *p == CalibrationPhase::Contact).unwrap();
    let motion = sim.calibrations[0].contact.clone().unwrap();
    let (n, d) = (motion.table_normal, motion.table_d);
    let mut pitch_max = [0.0f64; 5];
    let mut pinch_frames = [0usize; 5];
    for (k, truth) in sim.calibration_truth[start..].iter().enumerate() {
        let tau = k as f64 / s.rate_hz;
        let (step, t, dur) = motion.step_at(tau).unwrap();
        let fingers = &truth.hands[0].fingers;
        let centre = |f: Finger| {
            let r = fingers.iter().find(|x| x.finger == f).unwrap();
            let a = (r.joints[3] - r.joints[2]).normalize();
            (r.joints[3] - a * sim.hand.tip_radius(f), a)
        };
        let mut pressed = |f: Finger| {
            let (c, a) = centre(f);
            assert!((n.dot(c) - d - sim.hand.tip_radius(f)).abs() < 1e-6, "{f} at {tau}: {}", n.dot(c) - d);
            let marker = fingers.iter().find(|x| x.finger == f).unwrap().joints[3] + a * sim.hand.tip_offset(f).unwrap();
            assert!(n.dot(marker) - d > 2.5, "{f} at {tau}: the marker in the table");
            pitch_max[f.index()] = pitch_max[f.index()].max((-n.dot(a)).asin().to_degrees());
        };
        match step {
            ContactStep::PressLong => {
                for f in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little] {
                    pressed(f);
                    let r = fingers.iter().find(|x| x.finger == f).unwrap();
                    let (a, b) = ((r.joints[1] - r.joints[0]).normalize(), (r.joints[3] - r.joints[2]).normalize());
                    assert!(a.angle_between(b) < 1e-6, "{f} straight");
                }
            }
            ContactStep::Press(f) => pressed(f),
            ContactStep::Pinch(f) if (t % (dur / 3.0)) > 0.25 * dur / 3.0 && (t % (dur / 3.0)) < 0.75 * dur / 3.0 => {
                let (ct, _) = centre(Finger::Thumb);
                let (cf, _) = centre(f);
                let want = sim.hand.tip_radius(Finger::Thumb) + sim.hand.tip_radius(f);
                assert!(((ct - cf).length() - want).abs() < 1e-5, "{f} at {tau}: {} vs {want}", (ct - cf).length());
                pinch_frames[f.index()] += 1;
            }
            ContactStep::Pinch(_) => {}
        }
    }
    for f in Finger::ALL {
        assert!((9.5..=20.0 + 1e-6).contains(&pitch_max[f.index()]), "{f} pitch {}", pitch_max[f.index()]);
        // The sim's thumb reaches index and middle; ring and little are not pinched.
        let pinched = motion.steps.iter().any(|(s, _, _)| *s == ContactStep::Pinch(f));
        assert_eq!(pinched, f == Finger::Index || f == Finger::Middle, "{f}");
        if pinched {
            assert!(pinch_frames[f.index()] > 40, "{f} {}", pinch_frames[f.index()]);
        }
    }
}
