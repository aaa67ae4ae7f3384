//! The everyday routines do what they claim: pointing straightens the index and curls the rest,
//! grasps wrap cylinders (tighter for thinner ones), flicks are fast, the speed factor speeds up
//! every routine, on model and realistic hands.

use fingertrack_core::output::{FingerAngles, FrameResult, LongFingerDegrees};
use fingertrack_core::{Finger, Side};
use fingertrack_core::long_finger::coupled_pip;
use fingertrack_sim::gesture::{FINGER_HALF_THICKNESS_MM, cylinder_wrap};
use fingertrack_sim::motion::max_dip;
use fingertrack_sim::routine::Motion;
use fingertrack_sim::{HandKind, Realism, Routine, Scenario, Simulation, simulate};

const RATE: f64 = 120.0;

fn sim(seed: u64, routine: Routine, hand: HandKind, tracking_s: f64) -> Simulation {
    simulate(&Scenario { seed, routine, hand, side: Side::Right, calibration_s: 0.5, tracking_s, ..Scenario::default().noiseless().passive() })
}

fn finger_angles(t: &FrameResult, f: Finger) -> FingerAngles {
    t.hands[0].fingers.iter().find(|r| r.finger == f).unwrap().angles_deg
}

fn angles(t: &FrameResult, f: Finger) -> LongFingerDegrees {
    finger_angles(t, f).long_finger().expect("a long finger")
}

fn frame_at(t: f64) -> usize {
    (t * RATE).round() as usize
}

const KINDS: [HandKind; 2] = [HandKind::Model, HandKind::Realistic(Realism::FULL)];

#[test]
fn cylinder_wrap_matches_the_chord_geometry() {
    // Hand-computed: lengths 45/27/22 mm around a 45 mm cylinder, R = 22.5 + 8 = 30.5 mm; the
    // turns 2·asin(l/2R) are 95.07°, 52.55°, 42.27°: MCP 47.54° + 10°, PIP 73.81°, DIP 47.41°.
    assert_eq!(FINGER_HALF_THICKNESS_MM, 8.0);
    let w = cylinder_wrap([45.0, 27.0, 22.0], 22.5).map(f64::to_degrees);
    for (got, want) in w.iter().zip([57.536, 73.808, 47.412]) {
        assert!((got - want).abs() < 1e-3, "{w:?}");
    }
    // A 20 mm cylinder: the proximal chord cannot fit (45 > 2R = 36): the limits 85/110/80 hold.
    let w = cylinder_wrap([45.0, 27.0, 22.0], 10.0).map(f64::to_degrees);
    for (got, want) in w.iter().zip([85.0, 110.0, 80.0]) {
        assert!((got - want).abs() < 1e-9, "{w:?}");
    }
}

#[test]
fn pointing_straightens_the_index_and_curls_the_rest() {
    for kind in KINDS {
        let s = sim(3, Routine::Point, kind, 12.0);
        let Motion::Point(m) = Motion::new(Routine::Point, &s.hand, 3, 0) else { unreachable!() };
        for rep in 0..3 {
            let k = frame_at(m.excursion.hold_centre(rep));
            let t = &s.truth[k];
            let index = angles(t, Finger::Index);
            assert!((-5.0 - 1e-9..=10.0 + 1e-9).contains(&index.mcp_flexion) && index.pip < 1e-9 && index.dip < 1e-9, "{kind:?} index {index:?}");
            for f in [Finger::Middle, Finger::Ring, Finger::Little] {
                let a = angles(t, f);
                assert!(a.mcp_flexion > 70.0 && a.pip > 80.0, "{kind:?} {f} {a:?}");
            }
            // The index tip is far out, the others' tips curled back near their MCPs.
            let hand = &t.hands[0];
            let reach = |f: Finger| {
                let r = hand.fingers.iter().find(|r| r.finger == f).unwrap();
                (r.joints[3] - r.joints[0]).length()
            };
            assert!(reach(Finger::Index) > 0.95 * s.hand.long_finger(Finger::Index).unwrap().length());
            assert!(reach(Finger::Middle) < 0.6 * s.hand.long_finger(Finger::Middle).unwrap().length());
        }
    }
}

#[test]
fn grasps_wrap_thinner_cylinders_tighter() {
    for kind in KINDS {
        let s = sim(4, Routine::Grasp, kind, 14.0);
        let Motion::Grasp(m) = Motion::new(Routine::Grasp, &s.hand, 4, 0) else { unreachable!() };
        let mut pips = Vec::new();
        for rep in 0..4 {
            let k = frame_at(m.excursion.hold_centre(rep));
            let t = &s.truth[k];
            let d = m.diameter(rep);
            for (finger, geom) in &s.hand.long_fingers {
                let a = angles(t, *finger);
                let [mcp, pip, _] = cylinder_wrap(geom.lengths, 0.5 * d).map(f64::to_degrees);
                // The deepest PIP the motions' coupling reaches (the DIP at most 70°).
                let limit = coupled_pip(geom, &s.hand.coupling, max_dip(&s.hand, geom)).to_degrees();
                let pip = pip.min(limit);
                // The wrap's MCP and PIP are reached (the PIP by way of the coupled DIP, to 0.1°).
                assert!((a.mcp_flexion - mcp).abs() < 1e-6, "{kind:?} {finger} {d} mm: MCP {} vs {mcp}", a.mcp_flexion);
                assert!((a.pip - pip).abs() < 0.1, "{kind:?} {finger} {d} mm: PIP {} vs {pip}", a.pip);
            }
            pips.push(angles(t, Finger::Middle).pip);
        }
        // Diameters 25, 35, 50, 70 mm: the PIP opens as the cylinder grows (the two thinnest
        // may both be at the PIP limit).
        assert!(pips.windows(2).all(|w| w[0] >= w[1] - 1e-9) && pips[1] > pips[2] && pips[2] > pips[3] && pips[0] > pips[3] + 20.0, "{kind:?} {pips:?}");
    }
}

/// The fastest PIP angular speed (degrees per second) over a simulation's truth.
fn fastest_pip(s: &Simulation) -> f64 {
    let mut fastest: f64 = 0.0;
    for w in s.truth.windows(2) {
        for f in Finger::LONG {
            fastest = fastest.max((angles(&w[1], f).pip - angles(&w[0], f).pip).abs() * RATE);
        }
    }
    fastest
}

#[test]
fn flicks_are_fast_and_the_speed_factor_speeds_every_routine_up() {
    for kind in KINDS {
        let flick = fastest_pip(&sim(5, Routine::Flick, kind, 6.0));
        let free = fastest_pip(&sim(5, Routine::Free, kind, 6.0));
        eprintln!("{kind:?}: fastest PIP {flick:.0}°/s flicking, {free:.0}°/s in free motion");
        assert!(flick > 1000.0 && free < 400.0, "{kind:?}: flick {flick}, free {free}");
    }
    // Speed 2: frame k shows the routine's pose at 2·k/rate, which speed 1 shows at frame 2k.
    for routine in Routine::ALL {
        let base = Scenario { seed: 6, routine, hand: HandKind::Realistic(Realism::FULL), calibration_s: 0.5, tracking_s: 4.0, ..Scenario::default() };
        let slow = simulate(&base);
        let fast = simulate(&Scenario { speed: 2.0, tracking_s: 2.0, ..base });
        for k in (0..fast.truth.len()).step_by(7) {
            for f in Finger::ALL {
                let (a, b) = (finger_angles(&fast.truth[k], f), finger_angles(&slow.truth[2 * k], f));
                for ((_, x), (_, y)) in a.named().zip(b.named()) {
                    assert!((x - y).abs() < 1e-9, "{routine} frame {k} {f}: {a:?} vs {b:?}");
                }
            }
        }
    }
}
