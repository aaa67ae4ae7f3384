//! Marker identification on a real take: the Qualisys recording in testdata/qualisys-hand (7 cameras, 100 Hz,
//! real dropouts and noise), turned into a DTrack stream with the labels removed (hand-back
//! markers → rigid target, the five tip markers → unlabelled `3d` points, one slot). The
//! requirement: at least 99.5 % of the tip markers must go to the right finger.
//!
//! The take has no calibration motion, so the test builds the profile identification needs from
//! the take's labelled tips (the mean tip of each finger in target coordinates sets each finger's
//! direction and reach); the tracker itself never sees a label.

use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_import::{ImportedTake, TakeFormat, convert_file};
use fingertrack_testkit::qualisys_hand;

fn import() -> ImportedTake {
    convert_file(&qualisys_hand::take(), TakeFormat::QualisysTsv, &qualisys_hand::conversion()).expect("the Qualisys take in testdata/ converts")
}

#[test]
fn the_real_take_is_identified_without_its_labels() {
    let take = import();
    assert_eq!(take.frames.len(), 6000);
    let profile = qualisys_hand::profile_from_labelled_tips(&take);
    let device = qualisys_hand::device(None);
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut out = tracker.new_result();
    let (mut total, mut right, mut wrong) = (0u64, 0u64, 0u64);
    let mut per_finger = [[0u64; 3]; 5]; // total, right, wrong
    for f in &take.frames {
        tracker.process(&f.frame, &mut out);
        assert_eq!(out.frame, f.frame.number);
        for (i, &k) in f.finger_order.iter().enumerate() {
            let truth = qualisys_hand::TIPS[k].1;
            total += 1;
            per_finger[k][0] += 1;
            match tracker.assignments().iter().find(|a| a.point == i) {
                Some(a) if a.marker == truth => {
                    right += 1;
                    per_finger[k][1] += 1;
                }
                Some(_) => {
                    wrong += 1;
                    per_finger[k][2] += 1;
                }
                None => {}
            }
        }
    }
    let share = right as f64 / total as f64;
    eprintln!("qualisys take: {right} of {total} tip markers to the right finger ({:.3} %), {wrong} to a wrong one", 100.0 * share);
    for (k, (label, _)) in qualisys_hand::TIPS.iter().enumerate() {
        let [t, r, w] = per_finger[k];
        eprintln!("  {label:<11} {r:>5} of {t:>5} right, {w} wrong");
    }
    eprintln!("{}", tracker.stats());
    assert!(share >= 0.995, "{:.3} % identified right", 100.0 * share);
}
