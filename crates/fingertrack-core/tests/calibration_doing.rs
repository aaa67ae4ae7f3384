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
