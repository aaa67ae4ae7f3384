//! The long fingers through fast motion with six time slots (one marker per slot at 60 Hz, so
//! each long finger's marker is measured every sixth frame and predicted in between). A fist
//! starting right after a finger's measurement put its marker 25–40 mm off the prediction, beyond
//! the 6 σ gate (σ ≈ 4 mm over 100 ms): the real point was dropped as a ghost, the track expired
//! before the next measurement and the finger was lost for about 20 frames each time (3–4 times
//! per finger and seed on the realistic hand's mixed routine). A long-finger marker that took no
//! point now takes an uncontested point within a wide gate (centred on the motion model's and the
//! synergy's blend), while markers that could claim the same point keep their tight gates.

use fingertrack_eval::accuracy::Accuracy;
use fingertrack_core::calibrate::calibrate_device;
use fingertrack_core::Finger;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{Simulation, simulate};

mod support;
use support::demo_session;

/// One tracked session, against the simulator's labels and truth.
#[derive(Debug, Default)]
struct Run {
    /// Joint RMS (mm) of the long fingers and of the thumb.
    long_rms: f64,
    thumb_rms: f64,
    /// Per long finger: real points of its marker given to no marker (dropped as ghosts), given
    /// to another marker, and the frames the finger was lost.
    dropped: [u64; 4],
    wrong: [u64; 4],
    lost: [u64; 4],
}

fn run(sim: &Simulation) -> Run {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile: Profile = calibrate_device(&device, &sim.calibration).expect("calibration succeeds").0;
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut acc = Accuracy::default();
    let mut r = Run::default();
    for ((frame, truth), labels) in sim.tracking.iter().zip(&sim.truth).zip(&sim.tracking_labels) {
        tracker.process(frame, &mut result);
        acc.add(truth, &result);
        for (point, label) in labels.iter().enumerate() {
            let Some(name) = label.marker() else { continue };
            let Some(li) = name.finger().long_index() else { continue };
            match tracker.assignments().iter().find(|a| a.point == point) {
                None => r.dropped[li] += 1,
                Some(a) if a.marker != name => r.wrong[li] += 1,
                Some(_) => {}
            }
        }
    }
    for (li, f) in Finger::LONG.iter().enumerate() {
        r.lost[li] = tracker.stats().lost[f.index()];
    }
    r.long_rms = acc.long_finger_rms().unwrap();
    r.thumb_rms = acc.thumb_rms().unwrap();
    r
}

/// Seeds 1–4 (5–8 checked alike): with six slots no real long-finger point is dropped as a ghost
/// or given to another finger's marker (before: 2–4 dropped per finger and seed), each long finger
/// is lost only at the take's start, until its second point (before: 24–61 frames; the start alone
/// takes 6–11 with six slots), and the long fingers' joint RMS over seeds 1–4 is within 1.3× the
/// same sessions' with passive markers (1.36× before, 1.26× now).
#[test]
fn fast_fists_keep_the_long_fingers_identified_with_six_slots() {
    let (mut slotted_sum, mut passive_sum) = (0.0, 0.0);
    for seed in 1..=8u64 {
        let s = run(&simulate(&demo_session(seed, 5.0)));
        let p = run(&simulate(&demo_session(seed, 5.0).passive()));
        eprintln!(
            "seed {seed}: six slots long-finger RMS {:.2} mm, thumb {:.2} mm; real points dropped {:?}, to another marker {:?}, lost frames {:?} (index, middle, ring, little) | passive long {:.2} mm, thumb {:.2} mm",
            s.long_rms, s.thumb_rms, s.dropped, s.wrong, s.lost, p.long_rms, p.thumb_rms
        );
        assert_eq!(s.dropped, [0; 4], "seed {seed}: real long-finger points dropped as ghosts");
        assert_eq!(s.wrong, [0; 4], "seed {seed}: long-finger points given to another marker");
        assert!(s.lost.iter().all(|&l| l <= 12), "seed {seed}: long fingers lost in {:?} frames", s.lost);
        if seed <= 4 {
            slotted_sum += s.long_rms;
            passive_sum += p.long_rms;
        }
    }
    let ratio = slotted_sum / passive_sum;
    eprintln!("long-finger RMS, seeds 1–4: six slots {:.2} mm, passive {:.2} mm ({ratio:.2}×)", slotted_sum / 4.0, passive_sum / 4.0);
    assert!(ratio < 1.3, "six slots {ratio:.2}× the passive long-finger RMS");
}
