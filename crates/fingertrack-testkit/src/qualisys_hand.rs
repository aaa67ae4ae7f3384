//! The real Qualisys take in `testdata/qualisys-hand` (7 cameras, 100 Hz, BSD-3): where it is,
//! how its markers become a DTrack stream, its device, and the profile built from its labelled
//! tips (the take has no calibration motion).

use fingertrack_core::anatomy::{Finger, MarkerSite, Side};
use fingertrack_core::coupling::Coupling;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::long_finger::{LongFingerGeometry, fibonacci_lengths};
use fingertrack_core::profile::{FitQuality, HandProfile, LongFingerProfile, Profile, ThumbProfile};
use fingertrack_core::rigid::RigidTransform;
use fingertrack_core::thumb::ThumbGeometry;
use fingertrack_import::{Conversion, ImportedTake};
use glam::DVec3;
use std::path::{Path, PathBuf};

/// The take's tip labels and the marker site each one is.
pub const TIPS: [(&str, MarkerSite); 5] = [
    ("thumb_tip", MarkerSite::ThumbTip),
    ("index_tip", MarkerSite::Index),
    ("middle_tip", MarkerSite::Middle),
    ("ring_tip", MarkerSite::Ring),
    ("little_tip", MarkerSite::Little),
];

/// The take's TSV file.
pub fn take() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/qualisys-hand/recording.tsv")
}

/// How the take is imported: the three hand-back markers → target body 0, the five tips →
/// unlabelled `3d` points ([`TIPS`]), shuffled with seed 7.
pub fn conversion() -> Conversion {
    Conversion {
        target_markers: vec!["hand_top".into(), "hand_left".into(), "hand_right".into()],
        finger_markers: TIPS.iter().map(|(label, m)| (label.to_string(), m.name().to_string())).collect(),
        body_id: 0,
        seed: 7,
        ..Conversion::default()
    }
}

/// The take's device: one right hand on target 0 with five fingers, tip offset 6 mm, every
/// marker in one slot; `rigid_body` names the target as a live stream calls it.
pub fn device(rigid_body: Option<&str>) -> DeviceConfig {
    let rigid_body = rigid_body.map(|name| format!("rigid_body = {name:?}\n")).unwrap_or_default();
    DeviceConfig::from_toml_str(&format!(
        "[[hand]]\nname = \"right\"\nside = \"right\"\ntarget = 0\n{rigid_body}fingers = [\"thumb\", \"index\", \"middle\", \"ring\", \"little\"]\n\
         tip_offset_mm = 6.0\nslots = [[\"thumb_tip\", \"index\", \"middle\", \"ring\", \"little\"]]\n"
    ))
    .expect("the take's device parses")
}

/// A profile in target coordinates from the labelled tips: each long finger points from the
/// hand-back centre (the target origin) toward its mean tip; its MCP sits 75 mm behind the mean
/// tip and its straight reach covers every observed tip + 5 mm. The up vector is the normal of the
/// fan of the long fingers' mean-tip directions (index × little, the widest pair), oriented so
/// that up × index direction points to the thumb (a right hand). The thumb's CMC sits so that its
/// mean tip is at 85 % of its straight reach, in the thumb plane spanned by its direction and the
/// up vector.
pub fn profile_from_labelled_tips(take: &ImportedTake) -> Profile {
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
    let mut up = means[1].cross(means[4]).normalize();
    if up.cross(means[1].normalize()).dot(means[0] - means[1]) < 0.0 {
        up = -up;
    }
    let mut long_fingers = Vec::new();
    for (k, finger) in [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little].into_iter().enumerate() {
        let dir = (means[k + 1] - up * means[k + 1].dot(up)).normalize();
        let mcp = means[k + 1] - dir * 75.0;
        let reach = clouds[k + 1].iter().map(|p| (*p - mcp).length()).fold(0.0, f64::max) + 5.0;
        let geometry = LongFingerGeometry::new(mcp, up, dir, Side::Right.thumbward_sign(), fibonacci_lengths(reach - 6.0), 6.0);
        long_fingers.push(LongFingerProfile { finger, geometry, tip_radius: finger.default_tip_radius_mm(), quality: FitQuality::default(), coupling: None });
    }
    let lengths = [45.0, 35.0, 30.0];
    let straight: f64 = lengths.iter().sum::<f64>() + 6.0;
    let thumb_dir = means[0].normalize();
    let thumb = ThumbProfile {
        geometry: ThumbGeometry { cmc: means[0] - thumb_dir * 0.85 * straight, lengths, tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: thumb_dir.cross(up).normalize(), ip_twist: 0.0 },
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
            zero_pose: None,
        }],
    }
}
