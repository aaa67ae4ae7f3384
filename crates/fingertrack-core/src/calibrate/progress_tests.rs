#![cfg(test)]
//! Tests of the guided calibration's step statuses.

use super::*;
use crate::device::DeviceConfig;
use fingertrack_dtrack::{Body, Marker};

fn device(toml: &str) -> HandDevice {
    DeviceConfig::from_toml_str(toml).unwrap().hands.remove(0)
}

const FOUR_FINGERS: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 3
fingers = ["index", "middle", "ring", "little"]
tip_offset_mm = 6.0
thumb_nail_mm = [10.0, 7.0]
slots = [["index"], ["middle"], ["ring"], ["little"]]
"#;

const FIVE_FINGERS: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 3
fingers = ["thumb", "index", "middle", "ring", "little"]
tip_offset_mm = 6.0
thumb_nail_mm = [10.0, 7.0]
slots = [["thumb_tip"], ["thumb_nail"], ["index"], ["middle"], ["ring"], ["little"]]
"#;

/// The target at the room origin, unrotated: hand-target coordinates are room coordinates.
fn frame_with(number: u64, markers: &[DVec3]) -> Frame {
    Frame {
        number,
        bodies: vec![Body { id: 3, quality: 1.0, position: [0.0; 3], rotation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] }],
        markers: markers.iter().enumerate().map(|(i, p)| Marker { id: i as u32 + 1, quality: 1.0, position: p.to_array() }).collect(),
        ..Frame::default()
    }
}

/// Long finger k's straight marker at flexion θ (rad): MCPs 20 mm apart across the hand,
/// below the target; each finger spread 8° more than the last, bending about its own
/// across-axis, radius 80 mm.
fn sprawl_marker(k: usize, theta: f64) -> DVec3 {
    let mcp = DVec3::new(0.0, -20.0 * k as f64, -30.0);
    let spread = (8.0 * k as f64 - 12.0).to_radians();
    let along = DVec3::new(spread.cos(), spread.sin(), 0.0);
    mcp + 80.0 * (along * theta.cos() - DVec3::Z * theta.sin())
}

/// A one-way sweep from −10° growing by 0.25° a frame, one finger per frame (4 slots): each
/// finger's arc so far is known by construction; the fractions never go down as it grows,
/// the arc reported is the swept one, and the step ends done, with the right lengths.
#[test]
fn sprawl_fractions_grow_with_the_arc_and_the_step_gets_done() {
    let hand = device(FOUR_FINGERS);
    let mut c = Calibrator::new(&hand);
    let start = c.progress();
    assert_eq!(start.steps.iter().map(|s| s.step).collect::<Vec<_>>(), [FINGER_SPRAWL, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS], "no thumb: no thumb steps, no pinch");
    assert_eq!(start.steps[0].step, FINGER_SPRAWL);
    assert_eq!(start.steps[0].state, StepState::Missing);
    let theta = |n: u64| (-10.0 + 0.25 * n as f64).to_radians();
    let mut last: Option<Vec<f64>> = None;
    let mut last_step = 0.0;
    let mut saw_in_progress = false;
    let mut done_at = None;
    for n in 0..480u64 {
        let k = (n % 4) as usize;
        c.add_frame(&frame_with(n, &[sprawl_marker(k, theta(n))]));
        if n % 20 != 19 {
            continue;
        }
        let p = c.progress();
        let s = &p.steps[0];
        let fractions: Vec<f64> = s.parts.iter().map(|q| q.fraction).collect();
        if let Some(prev) = &last {
            for (i, (a, b)) in prev.iter().zip(&fractions).enumerate() {
                assert!(b + 1e-12 >= *a, "part {} went down at frame {n}: {a} → {b} ({s})", s.parts[i].label);
            }
        }
        assert!(s.fraction() + 1e-12 >= last_step, "step fraction went down at frame {n}: {s}");
        // The arc each finger swept so far: from its first sample (frame k) to its last.
        for (k, part) in s.parts.iter().take(4).enumerate() {
            let first = k as u64;
            let latest = n - (n + 4 - k as u64) % 4;
            let swept = (theta(latest) - theta(first)).to_degrees();
            // Below MIN_MOTION_MM of motion no arc is measured (a 20° sweep of 80 mm is a
            // 28 mm chord: measured by then).
            if part.covered > 0.0 || swept >= 20.0 {
                assert!((part.covered - swept).abs() < 0.01, "{}: arc {} vs swept {swept}", part.label, part.covered);
            }
            assert_eq!(part.samples as u64, (latest - first) / 4 + 1);
        }
        saw_in_progress |= matches!(s.state, StepState::InProgress(_));
        if s.is_done() && done_at.is_none() {
            done_at = Some(n);
            let ok = s.parts.iter().all(|q| q.covered >= 60.0 && q.samples >= 30 || q.label == "spread");
            assert!(ok, "done only with every arc ≥ 60° and 30 samples: {s}");
            assert!(p.required_done());
        }
        last = Some(fractions);
        last_step = s.fraction();
    }
    assert!(saw_in_progress);
    let done_at = done_at.expect("the sprawl gets done");
    // Every finger's arc reaches 60° (240 frames of 0.25°) at frame 243; no sooner.
    assert!((243..400).contains(&done_at), "done at frame {done_at}");
    let (profile, report) = c.finish().unwrap();
    assert!(report.steps[0].is_done(), "{report}");
    for f in &profile.long_fingers {
        let l = f.geometry.lengths.iter().sum::<f64>();
        assert!((l - 74.0).abs() < 1e-6, "{:?}: length {l} = 80 − 6", f.finger);
    }
}

/// Long finger k's marker with its MCP flexed by θ and only its DIP bent by α (rad), the
/// geometry of [`sprawl_marker`]: the DIP 80 − L3' from the MCP on the straight finger's ray,
/// the marker L3' = 26 mm beyond it (distal 20 + offset 6).
fn hold_marker(k: usize, theta: f64, alpha: f64) -> DVec3 {
    let mcp = DVec3::new(0.0, -20.0 * k as f64, -30.0);
    let spread = (8.0 * k as f64 - 12.0).to_radians();
    let along = DVec3::new(spread.cos(), spread.sin(), 0.0);
    let dir = |a: f64| along * a.cos() - DVec3::Z * a.sin();
    mcp + 54.0 * dir(theta) + 26.0 * dir(theta + alpha)
}

/// The tip-hold step on a synthetic recording: the sprawl (each finger 0–70° and back, twice),
/// then each finger in turn bends only its DIP 0–70° with the MCP at 20° and the PIP straight.
/// The step is missing after the sprawl, in progress while the fingers hold one by one (its
/// fraction never down), done once all four did; L3' is 26 mm to 0.05 mm (noiseless) and the
/// profile's distal 26 − 6 = 20 mm, the rest split by φ; the curl and the press stay missing.
#[test]
fn tip_hold_goes_missing_in_progress_done() {
    let hand = device(FOUR_FINGERS);
    let mut c = Calibrator::new(&hand);
    let mut n = 0u64;
    let sprawl = |n: u64| (35.0 - 35.0 * (n as f64 * std::f64::consts::TAU / 240.0).cos()).to_radians();
    while n < 480 {
        let k = (n % 4) as usize;
        c.add_frame(&frame_with(n, &[sprawl_marker(k, sprawl(n))]));
        n += 1;
    }
    let p = c.progress();
    assert!(p.steps[0].is_done(), "{}", p.steps[0]);
    assert_eq!(p.steps.iter().map(|s| s.step).collect::<Vec<_>>(), [FINGER_SPRAWL, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS]);
    assert!(p.steps[1..].iter().all(|s| s.state == StepState::Missing), "{:?}", p.steps);
    // The hold: 320 frames per finger (80 samples of its marker), 4 cycles of 0–70°.
    let rest = 20f64.to_radians();
    let (mut saw_in_progress, mut last) = (false, 0.0);
    for holding in 0..4usize {
        for i in 0..320u64 {
            let k = (n % 4) as usize;
            let alpha = if k == holding { (35.0 - 35.0 * (i as f64 * std::f64::consts::TAU / 80.0).cos()).to_radians() } else { 0.0 };
            c.add_frame(&frame_with(n, &[hold_marker(k, rest, alpha)]));
            n += 1;
            if i % 40 == 39 {
                let s = c.progress().steps[1].clone();
                assert!(s.fraction() + 1e-12 >= last, "fraction down at frame {n}: {s}");
                last = s.fraction();
                if holding < 3 {
                    assert!(!s.is_done(), "done before the little finger held: {s}");
                }
                saw_in_progress |= matches!(s.state, StepState::InProgress(f) if f > 0.0);
            }
        }
    }
    assert!(saw_in_progress);
    let p = c.progress();
    let hold = &p.steps[1];
    assert!(hold.is_done(), "{hold}");
    for part in &hold.parts {
        assert!((part.covered - 70.0).abs() < 1.0 && part.samples >= 60, "{hold}");
    }
    assert_eq!(p.steps[2].state, StepState::Missing, "no curl: {}", p.steps[2]);
    assert_eq!(p.steps[3].state, StepState::Missing, "no press: {}", p.steps[3]);
    let (profile, report) = c.finish().unwrap();
    assert_eq!(report.steps, p.steps, "finish reports what progress showed");
    let Some(fingers) = report.proportions() else { panic!("{report}") };
    for (f, fp) in profile.long_fingers.iter().zip(fingers) {
        let h = fp.hold.as_ref().unwrap();
        assert!((h.outer_mm - 26.0).abs() < 0.05, "{:?}: L3' {}", f.finger, h.outer_mm);
        let [l1, l2, l3] = f.geometry.lengths;
        assert!((l3 - 20.0).abs() < 0.05 && (l1 / l2 - crate::long_finger::PHI).abs() < 1e-9, "{:?}", f.geometry.lengths);
        assert!((l1 + l2 + l3 - 74.0).abs() < 0.05);
    }
}

/// The curl's PIP estimate inverts the chain it assumes: markers of a finger with the φ split
/// of R − L3', DIP = ⅔ PIP and the MCP straight give back the deepest PIP (50°); no samples or
/// a straight finger give 0.
#[test]
fn curl_pip_estimate_inverts_its_chain() {
    use crate::long_finger::{LongFingerAngles, LongFingerGeometry, PHI, forward};
    let (r, outer, t) = (92.0, 26.0, 6.0);
    let rest = r - outer;
    let g = LongFingerGeometry::new(DVec3::new(1.0, 2.0, -30.0), DVec3::Z, DVec3::X, 1.0, [rest * PHI / (1.0 + PHI), rest / (1.0 + PHI), outer - t], t);
    assert!((g.straight_distance() - r).abs() < 1e-9);
    let samples: Vec<(u64, DVec3)> = (0..=50)
        .map(|i| {
            let pip = (i as f64).to_radians();
            (i, forward(&g, &LongFingerAngles { pip, dip: 2.0 / 3.0 * pip, ..Default::default() }).marker)
        })
        .collect();
    let est = props::curl_pip_estimate_deg(&g, outer, &samples);
    assert!((est - 50.0).abs() < 1e-6, "{est}");
    assert_eq!(props::curl_pip_estimate_deg(&g, outer, &[]), 0.0);
    assert_eq!(props::curl_pip_estimate_deg(&g, outer, &samples[..1]), 0.0);
}

/// A hand whose thumb never moved (its markers absent): the thumb steps are missing, with
/// what to do, and the required steps are not done.
#[test]
fn a_missing_step_says_what_to_do() {
    let hand = device(FIVE_FINGERS);
    let mut c = Calibrator::new(&hand);
    for n in 0..600u64 {
        let slot = (n % 6) as usize;
        let markers = if slot >= 2 { vec![sprawl_marker(slot - 2, (-10.0 + 0.15 * n as f64).to_radians())] } else { vec![] };
        c.add_frame(&frame_with(n, &markers));
    }
    let p = c.progress();
    assert_eq!(p.steps.iter().map(|s| s.step).collect::<Vec<_>>(), [FINGER_SPRAWL, THUMB_CIRCLING, THUMB_BENDING, FINGER_TIP_HOLD, FINGER_CURL, TIP_PRESS, PINCH]);
    assert!(p.steps[3..].iter().all(|s| s.state == StepState::Missing && !s.required), "{:?}", p.steps);
    assert!(p.steps[0].is_done(), "{}", p.steps[0]);
    let circling = &p.steps[1];
    assert_eq!(circling.state, StepState::Missing);
    assert!(circling.required);
    assert_eq!(circling.instruction, Instruction::Motion { target_deg: Some(StepTargets::default().thumb_cone_deg) });
    assert!(circling.to_string().contains("missing") && circling.to_string().contains("motion 30°"), "{circling}");
    assert_eq!(p.steps[2].state, StepState::Missing);
    assert!(!p.steps[2].required);
    assert!(!p.required_done());
    assert_eq!(p.frames_used, 600);
    let e = c.finish().unwrap_err();
    assert_eq!(e.finger, Some(Finger::Thumb), "{e}");
}

/// NaN and infinite positions (markers and target) neither panic nor count as samples: the
/// markers are counted as ignored points, the targets as frames without the target.
#[test]
fn garbage_input_is_counted_and_does_not_panic() {
    let hand = device(FIVE_FINGERS);
    let mut c = Calibrator::new(&hand);
    let nan = DVec3::splat(f64::NAN);
    for n in 0..200u64 {
        let mut f = frame_with(n, &[nan, DVec3::new(f64::INFINITY, 0.0, 0.0), DVec3::new(10.0, f64::NAN, 3.0)]);
        match n % 4 {
            0 => f.bodies[0].position = [f64::NAN, 0.0, 0.0],
            1 => f.bodies[0].rotation = [f64::NAN; 9],
            2 => f.bodies.clear(),
            _ => {}
        }
        c.add_frame(&f);
        if n % 10 == 0 {
            let p = c.progress();
            assert!(p.steps.iter().all(|s| !s.is_done()));
            for s in &p.steps {
                let _ = s.to_string();
                assert!((0.0..=1.0).contains(&s.fraction()), "{s}");
            }
        }
    }
    let p = c.progress();
    assert_eq!(p.frames_without_target, 150);
    assert_eq!(p.frames_used, 50);
    assert_eq!(p.points_ignored, 150, "three bad markers in each of the 50 frames with a target");
    assert!(p.steps.iter().all(|s| s.state == StepState::Missing), "{:?}", p.steps);
    assert!(c.finish().is_err());
}
