//! DTrack clients (issue 7, item 4): what a DTrackSDK program, the Unity or the Unreal plugin
//! reads from fingertrack's `gl` stream for 3-, 4- and 5-finger devices and for two hands:
//! `glcal`, the hand count, ids, sides, `nf`, and the joints rebuilt by the clients' rule
//! (docs/clients.md) against the JSONL joints.

use fingertrack::run::calibrate_frames;
use fingertrack::sink::{Delivery, SinkSpec, Sinks};
use fingertrack_core::calibrate::calibrate;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::gl::rebuild_finger;
use fingertrack_core::output::FrameResult;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::{Finger, Side};
use fingertrack_dtrack::{GlDatagram, RecordingReader, parse_gl_datagram};
use fingertrack_sim::{Scenario, Simulation, simulate, simulate_hand, simulate_pair};
use glam::{DMat3, DVec3};
use std::path::PathBuf;

fn scenario(seed: u64) -> Scenario {
    Scenario { seed, tracking_s: 3.0, ..Scenario::default().passive() }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-clients-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Tracks the simulation through the real sinks into a `.dtrack` gl file; returns the results
/// and the datagrams read back.
fn track_to_gl(sim: &Simulation, device: &DeviceConfig, profile: &Profile, name: &str) -> (Vec<FrameResult>, Vec<GlDatagram>) {
    let dir = temp_dir(name);
    let path = dir.join("out.dtrack");
    let mut tracker = Tracker::new(device, profile, TrackerSettings::default()).unwrap();
    let mut sinks = Sinks::open(&[SinkSpec::GlFile(path.clone())], device.hands.len() as u32, Delivery::Blocking).unwrap();
    let mut result = tracker.new_result();
    let mut results = Vec::new();
    for frame in &sim.tracking {
        tracker.process(frame, &mut result);
        sinks.write(&result, Some(frame)).unwrap();
        results.push(result.clone());
    }
    sinks.finish().unwrap();
    let mut reader = RecordingReader::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut datagrams = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        datagrams.push(parse_gl_datagram(d).unwrap());
    }
    let _ = std::fs::remove_dir_all(&dir);
    (results, datagrams)
}

/// Rebuilds every finger of every hand from `gl` and compares with the JSONL joints (room);
/// returns the worst error (mm) and checks nf and the zero fingers beyond the device's.
fn check_rebuild(results: &[FrameResult], datagrams: &[GlDatagram], calibrated: u32, nf: u8) -> f64 {
    assert_eq!(results.len(), datagrams.len(), "one gl datagram per frame");
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    for (r, g) in results.iter().zip(datagrams) {
        assert_eq!(g.frame, r.frame);
        assert_eq!(g.calibrated_hands, Some(calibrated), "glcal = the device's hands, every datagram");
        let tracked: Vec<_> = r.hands.iter().filter(|h| h.tracked).collect();
        assert_eq!(g.hands.len(), tracked.len(), "gl N = hands tracked in this frame");
        for (hand, gh) in tracked.iter().zip(&g.hands) {
            assert_eq!(gh.id, hand.id);
            assert_eq!(gh.right, hand.side == Side::Right);
            assert_eq!(gh.finger_count, nf);
            let rot = DMat3::from_cols_array(&gh.rotation);
            let pos = DVec3::from_array(gh.position);
            for f in hand.fingers.iter().filter(|f| f.has_joints) {
                let slot = f.finger.index();
                assert!(slot < nf as usize, "{} sent beyond nf {nf}", f.finger);
                let gf = &gh.fingers[slot];
                let [root, mid, outer_root, centre] = rebuild_finger(gf);
                let tip = centre + DMat3::from_cols_array(&gf.rotation).x_axis * gf.radius;
                for (rebuilt, jsonl) in [root, mid, outer_root, tip].iter().zip(f.joints) {
                    let e = (rot * *rebuilt + pos - jsonl).length();
                    worst = worst.max(e);
                    compared += 1;
                }
            }
            // Fingers the device does not have are zero-length fingers (the clients' 5-finger rigs).
            for slot in 0..nf as usize {
                if !hand.fingers.iter().any(|f| f.finger.index() == slot) {
                    let gf = &gh.fingers[slot];
                    assert_eq!((gf.outer, gf.middle, gf.inner, gf.radius), (0.0, 0.0, 0.0, 0.0), "finger {slot} absent from the device");
                }
            }
        }
    }
    assert!(compared > 1000, "only {compared} joints compared");
    worst
}

/// A device with thumb, index and middle only (the commercial 3-finger tracker): `nf 3`, the
/// three fingers in the order thumb, index, middle, rebuilt by the clients' rule to the JSONL.
#[test]
fn three_finger_device_sends_nf_3() {
    let base = simulate(&Scenario { tracking_s: 0.1, ..scenario(61) });
    let mut hand = base.hand.clone();
    hand.long_fingers.retain(|(f, _)| matches!(f, Finger::Index | Finger::Middle));
    // Two flexion planes only: the calibration motion spreads them well apart (index toward the
    // thumb, middle away) so that the common up vector is determined.
    hand.spread_deg[0] = 15.0;
    hand.spread_deg[1] = -10.0;
    // Passive markers: one slot holding the markers this hand wears.
    let s = Scenario { slots: vec![hand.markers()], ..scenario(61) };
    let sim = simulate_hand(&s, hand);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    assert_eq!(device.hands[0].fingers, [Finger::Thumb, Finger::Index, Finger::Middle]);
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let (results, datagrams) = track_to_gl(&sim, &device, &profile, "three");
    let worst = check_rebuild(&results, &datagrams, 1, 3);
    eprintln!("3-finger device: worst gl rebuild error {worst:.4} mm");
    assert!(worst < 0.2, "{worst} mm");
    // The wire itself says nf 3: `[0 q 1 3]`.
    let g = &datagrams[datagrams.len() / 2];
    assert_eq!(g.hands[0].wire_finger_count(), 3);
}

/// A device with four fingers (thumb, index, middle, ring): DTrack has no `nf 4`, so it goes out
/// as `nf 5` with the little finger a zero-length finger.
#[test]
fn four_finger_device_sends_nf_5_with_a_zero_little_finger() {
    let base = simulate(&Scenario { tracking_s: 0.1, ..scenario(62) });
    let mut hand = base.hand.clone();
    hand.long_fingers.retain(|(f, _)| *f != Finger::Little);
    // Passive markers: one slot holding the markers this hand wears.
    let s = Scenario { slots: vec![hand.markers()], ..scenario(62) };
    let sim = simulate_hand(&s, hand);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    assert_eq!(device.hands[0].fingers.len(), 4);
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let (results, datagrams) = track_to_gl(&sim, &device, &profile, "four");
    let worst = check_rebuild(&results, &datagrams, 1, 5);
    eprintln!("4-finger device: worst gl rebuild error {worst:.4} mm");
    assert!(worst < 0.2, "{worst} mm");
}

/// Two hands in one stream: `glcal 2` in every datagram, one `gl` hand per tracked hand with
/// its id (device order) and side, both rebuilt to the JSONL.
#[test]
fn two_hands_send_glcal_2_with_ids_and_sides() {
    let sim = simulate_pair(&Scenario { calibration_s: 3.0, ..scenario(63) });
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let hands = device
        .hands
        .iter()
        .zip(&sim.calibrations)
        .map(|(h, c)| calibrate(h, &c.frames).unwrap().0)
        .collect();
    let profile = Profile { hands };
    let (results, datagrams) = track_to_gl(&sim, &device, &profile, "pair");
    let worst = check_rebuild(&results, &datagrams, 2, 5);
    eprintln!("two hands: worst gl rebuild error {worst:.4} mm");
    assert!(worst < 0.2, "{worst} mm");
    let both = datagrams.iter().filter(|g| g.hands.len() == 2).count();
    assert!(both > datagrams.len() * 9 / 10, "both hands in {both} of {} datagrams", datagrams.len());
    let g = datagrams.iter().find(|g| g.hands.len() == 2).unwrap();
    assert_eq!((g.hands[0].id, g.hands[0].right, g.hands[1].id, g.hands[1].right), (0, true, 1, false));
}
