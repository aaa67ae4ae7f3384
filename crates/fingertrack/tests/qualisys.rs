//! Marker identification on a real take: the Qualisys recording in testdata/qualisys-hand (7 cameras, 100 Hz,
//! real dropouts and noise), turned into a DTrack stream with the labels removed (hand-back
//! markers → rigid target, the five tip markers → unlabelled `3d` points, one slot). The
//! requirement: at least 99.5 % of the tip markers must go to the right finger.
//!
//! The take has no calibration motion, so the test builds the profile identification needs from
//! the take's labelled tips (the mean tip of each finger in target coordinates sets each finger's
//! direction and reach); the tracker itself never sees a label.

use fingertrack_core::anatomy::{Finger, MarkerSite, Side};
use fingertrack_core::coupling::Coupling;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::long_finger::{LongFingerGeometry, fibonacci_lengths};
use fingertrack_core::profile::{FitQuality, HandProfile, LongFingerProfile, Profile, ThumbProfile};
use fingertrack_core::rigid::RigidTransform;
use fingertrack_core::thumb::ThumbGeometry;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_import::{Conversion, ImportedTake, TakeFormat, convert_file};
use glam::DVec3;
use std::path::Path;


const TIPS: [(&str, MarkerSite); 5] = [
    ("thumb_tip", MarkerSite::ThumbTip),
    ("index_tip", MarkerSite::Index),
    ("middle_tip", MarkerSite::Middle),
    ("ring_tip", MarkerSite::Ring),
    ("little_tip", MarkerSite::Little),
];

const DEVICE: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 0
fingers = ["thumb", "index", "middle", "ring", "little"]
tip_offset_mm = 6.0
slots = [["thumb_tip", "index", "middle", "ring", "little"]]
"#;

fn import() -> ImportedTake {
    let conversion = Conversion {
        target_markers: vec!["hand_top".into(), "hand_left".into(), "hand_right".into()],
        finger_markers: TIPS.iter().map(|(label, m)| (label.to_string(), m.name().to_string())).collect(),
        body_id: 0,
        seed: 7,
        ..Conversion::default()
    };
    let take = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/qualisys-hand/recording.tsv");
    convert_file(&take, TakeFormat::QualisysTsv, &conversion).expect("the Qualisys take in testdata/ converts")
}

/// A profile in target coordinates from the labelled tips: each long finger points from the
/// hand-back centre (the target origin) toward its mean tip; its MCP sits 75 mm behind the mean
/// tip and its straight reach covers every observed tip + 5 mm. The up vector is the normal of the
/// fan of the long fingers' mean-tip directions (index × little), oriented so that up × index direction points to the thumb
/// (a right hand). The thumb's CMC sits so that its mean tip is at 85 % of its straight reach, in
/// the thumb plane spanned by its direction and the up vector.
fn profile_from_labelled_tips(take: &ImportedTake) -> Profile {
    let mut clouds: Vec<Vec<DVec3>> = vec![Vec::new(); 5];
    for f in &take.frames {
        let Some(pose) = &f.target else { continue };
        for (k, p) in f.fingers.iter().enumerate() {
            if let Some(p) = p {
                clouds[k].push(pose.to_target(*p));
            }
        }
    }
    let mean = |c: &Vec<DVec3>| c.iter().copied().sum::<DVec3>() / c.len() as f64;
    let means: Vec<DVec3> = clouds.iter().map(mean).collect();
    // Plane of the four long-finger mean tips through the origin: the normal is the smallest
    // principal direction of their second moments.
    // The normal of the fan of the long fingers' directions: index × little (the widest pair).
    let mut up = means[1].cross(means[4]).normalize();
    let index_dir = means[1].normalize();
    if up.cross(index_dir).dot(means[0] - means[1]) < 0.0 {
        up = -up;
    }
    let mut long_fingers = Vec::new();
    for (k, finger) in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little].into_iter().enumerate() {
        let c = &clouds[k + 1];
        let dir = (means[k + 1] - up * means[k + 1].dot(up)).normalize();
        let mcp = means[k + 1] - dir * 75.0;
        let reach = c.iter().map(|p| (*p - mcp).length()).fold(0.0, f64::max) + 5.0;
        let geometry = LongFingerGeometry::new(mcp, up, dir, Side::Right.thumbward_sign(), fibonacci_lengths(reach - 6.0), 6.0);
        long_fingers.push(LongFingerProfile { finger, geometry, tip_radius: finger.default_tip_radius_mm(), quality: FitQuality::default(), coupling: None });
    }
    let lengths = [45.0, 35.0, 30.0];
    let straight: f64 = lengths.iter().sum::<f64>() + 6.0;
    let thumb_dir = means[0].normalize();
    let cmc = means[0] - thumb_dir * 0.85 * straight;
    let thumb = ThumbProfile {
        geometry: ThumbGeometry { cmc, lengths, tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: thumb_dir.cross(up).normalize() },
        tip_radius: Finger::Thumb.default_tip_radius_mm(),
        quality: FitQuality::default(),
    };
    Profile {
        hands: vec![HandProfile {
            name: "right".into(),
            side: Side::Right,
            target: 0,
            hand_in_target: RigidTransform::IDENTITY,
            coupling: Coupling::Paper,
            long_fingers,
            thumb: Some(thumb),
            up_conditioning: 1.0,
        }],
    }
}

#[test]
fn the_real_take_is_identified_without_its_labels() {
    let take = import();
    assert_eq!(take.frames.len(), 6000);
    let profile = profile_from_labelled_tips(&take);
    let device = DeviceConfig::from_toml_str(DEVICE).unwrap();
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut out = tracker.new_result();
    let (mut total, mut right, mut wrong) = (0u64, 0u64, 0u64);
    let mut per_finger = [[0u64; 3]; 5]; // total, right, wrong
    for f in &take.frames {
        tracker.process(&f.frame, &mut out);
        assert_eq!(out.frame, f.frame.number);
        for (i, &k) in f.finger_order.iter().enumerate() {
            let truth = TIPS[k].1;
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
    for (k, (label, _)) in TIPS.iter().enumerate() {
        let [t, r, w] = per_finger[k];
        eprintln!("  {label:<11} {r:>5} of {t:>5} right, {w} wrong");
    }
    eprintln!("{}", tracker.stats());
    assert!(share >= 0.995, "{:.3} % identified right", 100.0 * share);
}
