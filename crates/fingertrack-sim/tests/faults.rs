//! Injected faults: each at its asked-for rate, each visible where it should be, and none of them
//! touching the motion, the noise, the order or the ids of what remains (checked against the same
//! seed without faults).

use fingertrack_core::MarkerSite;
use fingertrack_dtrack::Frame;
use fingertrack_sim::simulate::GHOST_ID_BASE;
use fingertrack_sim::{Faults, Occlusion, PointLabel, Routine, Scenario, Simulation, simulate, simulate_pair};
use glam::DVec3;
use std::collections::HashMap;

fn scenario(faults: Faults) -> Scenario {
    Scenario { seed: 31, routine: Routine::Mixed, calibration_s: 2.0, tracking_s: 20.0, faults, ..Scenario::default().passive() }
}

fn by_number(sim: &Simulation) -> HashMap<u64, usize> {
    sim.tracking.iter().enumerate().map(|(k, f)| (f.number, k)).collect()
}

/// Asserts `x` (a count out of `n`) is within 4 standard deviations of the rate `p`.
fn assert_rate(what: &str, x: usize, n: usize, p: f64) {
    let (mean, sd) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
    assert!((x as f64 - mean).abs() <= 4.0 * sd + 1.0, "{what}: {x} of {n}, expected {mean:.1} ± {sd:.1}");
}

fn marker_position(frame: &Frame, k: usize) -> DVec3 {
    DVec3::from_array(frame.markers[k].position)
}

#[test]
fn adverse_faults_have_their_rates_and_leave_everything_else_alone() {
    let clean = simulate(&scenario(Faults::default()));
    let faulty = simulate(&scenario(Faults::adverse()));
    let n = clean.tracking.len();
    assert_eq!(clean.fault_log, Default::default());
    let log = faulty.fault_log;

    // Lost datagrams: gaps in the counter, with truth and labels dropped alike.
    assert_eq!(faulty.tracking.len(), faulty.truth.len());
    assert_eq!(faulty.tracking.len(), faulty.tracking_labels.len());
    assert_eq!(faulty.target_truth.len(), faulty.calibration.len() + faulty.tracking.len());
    assert_eq!(faulty.tracking.len() + log.datagrams_lost, n);
    assert_rate("datagrams lost", log.datagrams_lost, n, 0.05);
    assert!(faulty.tracking.windows(2).any(|w| w[1].number > w[0].number + 1));
    assert!(faulty.tracking.windows(2).all(|w| w[1].number > w[0].number));

    let clean_k = by_number(&clean);
    let (mut occluded, mut hidden, mut lit, mut ghosts, mut ghost_frames, mut missing) = (0, 0, 0, 0, 0, 0);
    let mut ghost_ids = Vec::new();
    for ((frame, labels), truth) in faulty.tracking.iter().zip(&faulty.tracking_labels).zip(&faulty.truth) {
        let k = clean_k[&frame.number];
        let (cf, cl) = (&clean.tracking[k], &clean.tracking_labels[k]);
        // The motion is the same: the truth of the frame is the clean one.
        assert_eq!(truth, &clean.truth[k]);
        assert_eq!(frame.ts, cf.ts);
        assert_eq!(labels.len(), frame.markers.len());
        // Markers: the clean frame's, some left out, in the same order, same ids, same noise.
        let real: Vec<usize> = (0..labels.len()).filter(|i| !labels[*i].is_ghost()).collect();
        let mut j = 0;
        for i in &real {
            while cf.markers[j].id != frame.markers[*i].id {
                j += 1;
            }
            assert_eq!((cf.markers[j], cl[j]), (frame.markers[*i], labels[*i]));
        }
        let t = truth.ts.unwrap() - clean.truth[0].ts.unwrap();
        let middle_hidden = (5.0..5.5).contains(&t);
        let has_middle = labels.contains(&PointLabel::Marker { hand: 0, name: MarkerSite::Middle });
        if middle_hidden {
            assert!(!has_middle, "the middle tip is hidden at {t} s");
            hidden += 1;
        }
        lit += cf.markers.len() - usize::from(middle_hidden);
        occluded += cf.markers.len() - usize::from(middle_hidden) - real.len();
        // Ghosts: unlabelled points within 120 mm of the ghost centre of the hand.
        let centre = truth.hands[0].hand_pose.transform_point(DVec3::new(40.0, 0.0, 0.0));
        let g: Vec<usize> = (0..labels.len()).filter(|i| labels[*i].is_ghost()).collect();
        assert!(g.len() <= 2);
        for i in &g {
            assert!((marker_position(frame, *i) - centre).length() <= 120.0 + 1e-9);
            ghost_ids.push(frame.markers[*i].id);
        }
        ghosts += g.len();
        ghost_frames += usize::from(!g.is_empty());
        // The target left out: the markers are still there.
        if frame.bodies.is_empty() {
            missing += 1;
            assert!(!real.is_empty());
        } else {
            assert_eq!(frame.bodies, cf.bodies);
        }
        assert_eq!(frame.bodies_calibrated, Some(1));
    }
    assert_rate("markers occluded", occluded, lit, 0.03);
    assert_rate("ghost frames", ghost_frames, faulty.tracking.len(), 0.05);
    assert!(ghosts > ghost_frames && ghosts < 2 * ghost_frames, "1 or 2 ghosts a frame: {ghosts} in {ghost_frames}");
    assert_rate("targets missing", missing, faulty.tracking.len(), 0.01);
    assert!(missing > 0);
    // 0.5 s at 120 Hz, less the lost ones.
    assert!((50..=60).contains(&hidden), "{hidden}");
    ghost_ids.sort();
    let count = ghost_ids.len();
    ghost_ids.dedup();
    assert_eq!(ghost_ids.len(), count);
    assert!(ghost_ids.iter().all(|id| *id >= GHOST_ID_BASE));
    // The log says what happened.
    assert_eq!(
        (log.markers_occluded, log.markers_hidden, log.ghost_points, log.ghost_frames, log.targets_missing),
        (occluded, hidden, ghosts, ghost_frames, missing)
    );
    // The calibration is never touched.
    assert_eq!(faulty.calibration, clean.calibration);
    assert_eq!(faulty.calibration_labels, clean.calibration_labels);
}

#[test]
fn one_fault_never_moves_another() {
    let loss = Faults { datagram_loss: 0.1, ..Faults::default() };
    let a = simulate(&scenario(loss.clone()));
    let b = simulate(&scenario(Faults { ghost_frames: 0.3, marker_occlusion: 0.2, target_missing: 0.1, ..loss }));
    let numbers = |s: &Simulation| s.tracking.iter().map(|f| f.number).collect::<Vec<_>>();
    assert_eq!(numbers(&a), numbers(&b));
    let c = simulate(&scenario(Faults { ghost_frames: 0.3, ..Faults::default() }));
    let d = simulate(&scenario(Faults { ghost_frames: 0.3, marker_occlusion: 0.2, ..Faults::default() }));
    // The same ghosts (id, frame, position); their place in the list may differ where occluded
    // markers shortened it.
    let ghost_positions = |s: &Simulation| {
        let mut g: Vec<(u32, u64, [f64; 3])> = s
            .tracking
            .iter()
            .zip(&s.tracking_labels)
            .flat_map(|(f, l)| f.markers.iter().zip(l).filter(|(_, l)| l.is_ghost()).map(|(m, _)| (m.id, f.number, m.position)).collect::<Vec<_>>())
            .collect();
        g.sort_by_key(|x| x.0);
        g
    };
    let (gc, gd) = (ghost_positions(&c), ghost_positions(&d));
    assert!(gc.len() > 500, "{}", gc.len());
    assert!(gc == gd, "ghosts differ ({} vs {})", gc.len(), gd.len());
}

#[test]
fn an_occlusion_hides_one_marker_of_one_hand_for_its_interval() {
    let faults = Faults { occlusions: vec![Occlusion { hand: 1, marker: MarkerSite::Index, start_s: 1.0, duration_s: 0.25 }], ..Faults::default() };
    let s = Scenario { seed: 3, calibration_s: 1.0, tracking_s: 2.0, faults, ..Scenario::default().passive() };
    let sim = simulate_pair(&s);
    let t0 = sim.tracking[0].ts.unwrap();
    let mut hidden = 0;
    for (f, l) in sim.tracking.iter().zip(&sim.tracking_labels) {
        let t = f.ts.unwrap() - t0;
        assert_eq!(l.len(), 12 - usize::from((1.0..1.25).contains(&t)), "at {t} s");
        assert!(l.contains(&PointLabel::Marker { hand: 0, name: MarkerSite::Index }));
        if !l.contains(&PointLabel::Marker { hand: 1, name: MarkerSite::Index }) {
            assert!((1.0 - 1e-9..1.25).contains(&t));
            hidden += 1;
        }
    }
    assert_eq!(hidden, 30);
    assert_eq!(sim.fault_log.markers_hidden, 30);
}
