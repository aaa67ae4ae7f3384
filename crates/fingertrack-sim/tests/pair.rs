//! Two hands in one stream: calibrated one at a time, then tracked together side by side, close
//! at times but never touching, every marker labelled with the hand whose truth it matches.

use fingertrack_core::MarkerSite;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::FrameResult;
use fingertrack_core::{RigidTransform, Side};
use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
use fingertrack_sim::{PointLabel, Routine, Scenario, Simulation, simulate, simulate_pair, write_files};
use glam::DVec3;
use std::sync::OnceLock;

fn scenario(seed: u64) -> Scenario {
    Scenario { seed, calibration_s: 3.0, tracking_s: 20.0, ..Scenario::default().passive().noiseless() }
}

fn pair() -> &'static Simulation {
    static SIM: OnceLock<Simulation> = OnceLock::new();
    SIM.get_or_init(|| simulate_pair(&scenario(41)))
}

fn pos(frame: &Frame, k: usize) -> DVec3 {
    DVec3::from_array(frame.markers[k].position)
}

/// Where the truth puts a marker of a hand (room): the tip marker ahead of the tip along the outer
/// phalanx, the nail marker above the thumb's outer axis (scenario defaults 6 mm, [10, 7] mm).
fn expected(truth: &FrameResult, hand: usize, name: MarkerSite) -> DVec3 {
    let h = &truth.hands[hand];
    let f = h.fingers.iter().find(|f| f.finger == name.finger()).unwrap();
    let r = h.hand_pose.rotation;
    let outer = r * f.outer_frame.x_axis;
    match name {
        MarkerSite::ThumbNail => f.joints[2] + outer * 10.0 - r * f.outer_frame.z_axis * 7.0,
        _ => f.joints[3] + outer * 6.0,
    }
}

#[test]
fn each_hand_is_calibrated_alone_then_both_are_tracked_together() {
    let sim = pair();
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let hands: Vec<(&str, Side, u32)> = device.hands.iter().map(|h| (h.name.as_str(), h.side, h.target)).collect();
    assert_eq!(hands, [("right", Side::Right, 0), ("left", Side::Left, 1)]);
    assert_eq!(sim.hands.len(), 2);
    assert_eq!(sim.hand, sim.hands[0]);
    // The right hand is the one `simulate` draws from the same seed.
    assert_eq!(sim.hands[0], simulate(&Scenario { tracking_s: 0.1, ..scenario(41) }).hand);
    assert_eq!(sim.calibrations.len(), 2);
    assert_eq!(sim.calibration, sim.calibrations[0].frames);
    assert_eq!(sim.calibration_labels, sim.calibrations[0].labels);
    assert_eq!(sim.calibration_truth, sim.calibrations[0].truth);
    for (k, cal) in sim.calibrations.iter().enumerate() {
        assert_eq!(cal.frames.len(), 360);
        for (((f, l), t), target) in cal.frames.iter().zip(&cal.labels).zip(&cal.truth).zip(&cal.target_truth) {
            // Only that hand's target and markers.
            assert_eq!(f.bodies.iter().map(|b| b.id).collect::<Vec<_>>(), [k as u32]);
            assert_eq!(f.bodies_calibrated, Some(2));
            assert_eq!(l.len(), 6);
            assert!(l.iter().all(|l| l.hand() == Some(k)));
            assert_eq!((t.hands.len(), t.hands[0].id), (1, k as u32));
            let hand_pose = target.compose(&sim.hands[k].mounting);
            assert!((hand_pose.translation - t.hands[0].hand_pose.translation).length() < 1e-9);
        }
    }
    // One session: the counter and the clock run on from calibration to calibration to tracking.
    let all: Vec<&Frame> = sim.calibrations[0].frames.iter().chain(&sim.calibrations[1].frames).chain(&sim.tracking).collect();
    for (i, f) in all.iter().enumerate() {
        assert_eq!(f.number, 1000 + i as u64);
        assert!((f.ts.unwrap() - (36000.0 + i as f64 / 120.0)).abs() < 1e-9);
    }
    // Tracking: both targets, all twelve markers shuffled together, truth for both hands.
    let mut first_hands = [0; 2];
    for ((f, l), t) in sim.tracking.iter().zip(&sim.tracking_labels).zip(&sim.truth) {
        assert_eq!(f.bodies.iter().map(|b| b.id).collect::<Vec<_>>(), [0, 1]);
        assert_eq!(l.len(), 12);
        for hand in 0..2 {
            let mut names: Vec<MarkerSite> = l.iter().filter(|x| x.hand() == Some(hand)).map(|x| x.marker().unwrap()).collect();
            names.sort();
            assert_eq!(names, MarkerSite::ALL);
        }
        first_hands[l[0].hand().unwrap()] += 1;
        assert_eq!(t.hands.iter().map(|h| (h.id, h.side)).collect::<Vec<_>>(), [(0, Side::Right), (1, Side::Left)]);
        // The reported bodies are the truth's targets (noiseless).
        for (b, (h, hand)) in f.bodies.iter().zip(t.hands.iter().zip(&sim.hands)) {
            let target = RigidTransform::from_dtrack(b.position, b.rotation);
            assert!((target.compose(&hand.mounting).translation - h.hand_pose.translation).length() < 1e-3);
        }
    }
    assert!(first_hands[0] > 500 && first_hands[1] > 500, "shuffled across hands: {first_hands:?}");
    assert_eq!(sim.target_truth.len(), sim.calibration.len() + sim.tracking.len());
}

#[test]
fn every_marker_is_where_its_own_hand_puts_it() {
    let sim = pair();
    let mut checked = 0;
    // The left hand's calibration (its truth holds that hand alone).
    for ((f, l), t) in sim.calibrations[1].frames.iter().zip(&sim.calibrations[1].labels).zip(&sim.calibrations[1].truth) {
        for (k, label) in l.iter().enumerate() {
            assert!((pos(f, k) - expected(t, 0, label.marker().unwrap())).length() < 1e-9);
        }
    }
    for ((f, l), t) in sim.tracking.iter().zip(&sim.tracking_labels).zip(&sim.truth) {
        for (k, label) in l.iter().enumerate() {
            let PointLabel::Marker { hand, name } = *label else { panic!("no ghosts without faults") };
            let own = (pos(f, k) - expected(t, hand, name)).length();
            assert!(own < 1e-9, "{name:?} of hand {hand}: {own} mm off");
            checked += 1;
        }
    }
    assert_eq!(checked, 12 * sim.tracking.len());
}

/// The closest distance between a marker of hand 0 and one of hand 1 in each tracking frame.
fn inter_hand_gaps(sim: &Simulation) -> Vec<f64> {
    sim.tracking
        .iter()
        .zip(&sim.tracking_labels)
        .map(|(f, l)| {
            let mut d = f64::MAX;
            for (i, a) in l.iter().enumerate() {
                for (j, b) in l.iter().enumerate() {
                    if a.hand() == Some(0) && b.hand() == Some(1) {
                        d = d.min((pos(f, i) - pos(f, j)).length());
                    }
                }
            }
            d
        })
        .collect()
}

#[test]
fn the_hands_come_within_20_to_60_mm_but_never_touch() {
    for (seed, routine) in [(41, Routine::Free), (42, Routine::Mixed), (43, Routine::Pinch)] {
        let sim = if seed == 41 { pair().clone() } else { simulate_pair(&Scenario { routine, ..scenario(seed) }) };
        let gaps = inter_hand_gaps(&sim);
        let min = gaps.iter().copied().fold(f64::MAX, f64::min);
        let close = gaps.iter().filter(|g| (20.0..=60.0).contains(*g)).count();
        assert!(min >= 15.0, "seed {seed}: hands {min} mm apart");
        assert!(close >= 120, "seed {seed}: {close} frames with the hands 20–60 mm apart");
        // Several separate approaches, and far apart in between.
        let approaches = gaps.windows(2).filter(|w| w[0] > 60.0 && w[1] <= 60.0).count();
        assert!(approaches >= 2, "seed {seed}: {approaches} approaches");
        assert!(gaps.iter().any(|g| *g > 120.0));
        // Side by side: the right hand on the user's right of the left hand, both backs up.
        for t in &sim.truth {
            let (r, l) = (&t.hands[0].hand_pose, &t.hands[1].hand_pose);
            let sideways = r.rotation.y_axis; // right hand: y toward its thumb, i.e. toward the left hand
            assert!((l.translation - r.translation).dot(sideways) > 40.0);
            assert!(r.rotation.z_axis.z > 0.5 && l.rotation.z_axis.z > 0.5);
        }
    }
}

#[test]
fn write_files_writes_one_calibration_file_per_hand() {
    let sim = simulate_pair(&Scenario { seed: 44, calibration_s: 1.0, tracking_s: 0.5, ..Scenario::default() });
    let dir = std::env::temp_dir().join(format!("fingertrack-sim-pair-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    write_files(&sim, &dir).unwrap();
    for (file, frames) in [("calib.dtrack", &sim.calibrations[0].frames), ("calib-left.dtrack", &sim.calibrations[1].frames), ("track.dtrack", &sim.tracking)] {
        let bytes = std::fs::read(dir.join(file)).unwrap();
        let mut reader = RecordingReader::new(&bytes[..]);
        let mut frame = Frame::default();
        let mut k = 0;
        while let Some(datagram) = reader.next_datagram().unwrap() {
            assert!(parse_datagram(datagram, &mut frame).unwrap().is_clean());
            assert_eq!((frame.number, frame.bodies.len(), frame.markers.len()), (frames[k].number, frames[k].bodies.len(), frames[k].markers.len()));
            k += 1;
        }
        assert_eq!(k, frames.len(), "{file}");
    }
    let device = std::fs::read_to_string(dir.join("device.toml")).unwrap();
    assert_eq!(DeviceConfig::from_toml_str(&device).unwrap().hands.len(), 2);
    let truth = std::fs::read_to_string(dir.join("truth.jsonl")).unwrap();
    assert_eq!(truth.lines().count(), sim.truth.len());
    assert!(truth.lines().all(|l| l.contains("\"right\"") && l.contains("\"left\"")));
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(fingertrack_sim::simulate::calibration_file_for("l e/ft"), "calib-l_e_ft.dtrack");
}
