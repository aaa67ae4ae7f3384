//! What the guided calibration thinks the hand is doing (`Calibrator::doing_now`), on a
//! simulated session with every step: each step named while the simulator's routine does it.

use fingertrack_core::calibrate::Calibrator;
use fingertrack_core::calibrate::progress::{FINGER_CURL, FINGER_SPRAWL, FINGER_TIP_HOLD, THUMB_BENDING, THUMB_CIRCLING, TIP_PRESS};
use fingertrack_core::device::DeviceConfig;
use fingertrack_sim::{HandKind, Realism, Scenario, simulate};

#[test]
fn each_step_is_named_while_the_hand_does_it() {
    let s = Scenario {
        seed: 1,
        rate_hz: 60.0,
        tracking_s: 0.5,
        calibration_thumb_bend_s: 5.0,
        calibration_curl_s: 40.0,
        calibration_contact_s: 27.0,
        hand: HandKind::Realistic(Realism::STRAPPED),
        ..Scenario::default()
    }
    .passive();
    let sim = simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let mut c = Calibrator::new(&device.hands[0]);
    let first = sim.calibration[0].number;
    // The routine's schedule (seconds from its start): the sprawl and the circling (the paper's
    // 14 s motion), the thumb bending for 5 s, the tip holds finger by finger from 19 s, the
    // curl from about 40 s, the presses and pinches from 59 s.
    let windows: [(&str, f64, f64); 6] = [
        (FINGER_SPRAWL, 2.0, 6.0),
        (THUMB_CIRCLING, 9.5, 13.0),
        (THUMB_BENDING, 15.0, 18.5),
        (FINGER_TIP_HOLD, 20.5, 23.0),
        (FINGER_CURL, 42.0, 57.0),
        (TIP_PRESS, 62.0, 84.0),
    ];
    let mut seen: Vec<Vec<Option<&'static str>>> = vec![Vec::new(); windows.len()];
    let mut tip_hold_words = Vec::new();
    for f in &sim.calibration {
        c.add_frame(f);
        let t = (f.number - first) as f64 / 60.0;
        // Twice a second, as the live guide asks.
        if !(f.number - first).is_multiple_of(30) {
            continue;
        }
        for (k, (_, a, b)) in windows.iter().enumerate() {
            if t >= *a && t <= *b {
                let d = c.doing_now();
                if k == 3 {
                    tip_hold_words.push(d.what.clone());
                }
                seen[k].push(d.step);
            }
        }
    }
    for ((step, a, b), got) in windows.iter().zip(&seen) {
        let hits = got.iter().filter(|s| **s == Some(*step)).count();
        eprintln!("{step} {a}–{b} s: {hits} of {} ({got:?})", got.len());
        assert!(got.len() >= 4 && hits * 10 >= got.len() * 7, "{step} named in only {hits} of {} evaluations from {a} to {b} s: {got:?}", got.len());
    }
    // The first tip hold is the index's.
    assert!(tip_hold_words.iter().filter(|w| w.contains("(index)")).count() * 10 >= tip_hold_words.len() * 7, "{tip_hold_words:?}");
}

/// The same motions with the press and pinch done before the tip hold and curl (the recording's
/// parts put in another order, renumbered): each step is found by its own motion, so the steps
/// after the contact step are found and fitted, and the reordered recording gets the same steps
/// done, the same phalanges and the same tip radii as the page's order.
#[test]
fn the_press_and_pinch_first_leave_the_tip_hold_and_curl_to_be_found_after_them() {
    use fingertrack_core::calibrate::calibrate;
    use fingertrack_core::calibrate::progress::PINCH;
    use fingertrack_dtrack::Frame;
    let s = Scenario {
        seed: 1,
        rate_hz: 60.0,
        tracking_s: 0.5,
        calibration_thumb_bend_s: 5.0,
        calibration_curl_s: 40.0,
        calibration_contact_s: 27.0,
        hand: HandKind::Realistic(Realism::STRAPPED),
        ..Scenario::default()
    }
    .passive();
    let sim = simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let hand = &device.hands[0];
    let first = sim.calibration[0].number;
    let ts0 = sim.calibration[0].ts.unwrap_or(0.0);
    let at = |f: &Frame| (f.number - first) as f64 / 60.0;
    // The routine's parts (seconds): sprawl, circling and bending 0–19 s, tip holds and curl
    // 19–59 s, presses and pinches from 59 s; reordered: the contact step second.
    let part = |a: f64, b: f64| sim.calibration.iter().filter(move |f| at(f) >= a && at(f) < b).cloned();
    let reordered: Vec<Frame> = part(0.0, 19.0)
        .chain(part(59.0, f64::INFINITY))
        .chain(part(19.0, 59.0))
        .enumerate()
        .map(|(i, mut f)| {
            f.number = first + i as u64;
            f.ts = Some(ts0 + i as f64 / 60.0);
            f
        })
        .collect();
    let (p0, r0) = calibrate(hand, &sim.calibration).unwrap();
    let (p1, r1) = calibrate(hand, &reordered).unwrap();
    for step in [THUMB_BENDING, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS, PINCH] {
        let (a, b) = (r0.step(step).unwrap(), r1.step(step).unwrap());
        eprintln!("{step}: page's order {:?}, contact first {:?}", a.state, b.state);
        assert_eq!(a.is_done(), b.is_done(), "{step}: {:?} vs {:?}\n{}", a.state, b.state, r1.summary());
    }
    assert!(r0.step(FINGER_TIP_HOLD).unwrap().is_done() && r0.step(FINGER_CURL).unwrap().is_done(), "{}", r0.summary());
    for (f0, f1) in p0.long_fingers.iter().zip(&p1.long_fingers) {
        for k in 0..3 {
            let d = (f0.geometry.lengths[k] - f1.geometry.lengths[k]).abs();
            assert!(d < 0.5, "{:?} phalanx {k}: {:.2} vs {:.2} mm", f0.finger, f0.geometry.lengths[k], f1.geometry.lengths[k]);
        }
        assert!((f0.tip_radius - f1.tip_radius).abs() < 0.2, "{:?}: tip radius {:.2} vs {:.2} mm", f0.finger, f0.tip_radius, f1.tip_radius);
    }
}
