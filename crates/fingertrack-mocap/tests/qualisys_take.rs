//! The real Qualisys take served live through the emulated QTM server gives the same tracking
//! result as importing the file offline.
//!
//! Offline: the take is imported as `fingertrack import qualisys` does it (hand-back markers →
//! target body 0, the five tips → unlabelled `3d` points; `fingertrack_import::import_file`) and
//! the DTrack recording is read back. Live: the emulated server sends, per frame, what QTM would:
//! the target pose as the 6D body "hand_back" (32-bit floats), every labelled marker of the take
//! in the 3D component and the tip points in 3DNoLabels; our client reads it with a device that
//! names the rigid body. Frames and tracker results must be equal, frame for frame (QTM's 6D
//! component carries no quality; the tracker only asks whether a body is tracked).
//!
//! The take ships in the repository (`testdata/qualisys-hand/`, BSD-3, with its license).

#[path = "support/qtm_server.rs"]
mod qtm_server;

use fingertrack_core::anatomy::{Finger, MarkerSite, Side};
use fingertrack_core::coupling::Coupling;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::long_finger::{LongFingerGeometry, fibonacci_lengths};
use fingertrack_core::profile::{FitQuality, HandProfile, LongFingerProfile, Profile, ThumbProfile};
use fingertrack_core::rigid::RigidTransform;
use fingertrack_core::thumb::ThumbGeometry;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
use fingertrack_import::{Conversion, ImportedTake, QualisysTsv, TakeFormat, TakeFrame, TakeReader, convert_file, import_file};
use fingertrack_mocap::qtm_client::QtmClient;
use fingertrack_mocap::{HandBinding, MocapSource, StreamMapping, UpAxis};
use glam::DVec3;
use qtm_server::{QtmFrame, Script};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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
rigid_body = "hand_back"
fingers = ["thumb", "index", "middle", "ring", "little"]
tip_offset_mm = 6.0
slots = [["thumb_tip", "index", "middle", "ring", "little"]]
"#;

fn take() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/qualisys-hand/recording.tsv")
}

fn conversion() -> Conversion {
    Conversion {
        target_markers: vec!["hand_top".into(), "hand_left".into(), "hand_right".into()],
        finger_markers: TIPS.iter().map(|(label, m)| (label.to_string(), m.name().to_string())).collect(),
        body_id: 0,
        seed: 7,
        ..Conversion::default()
    }
}

/// A profile in target coordinates from the labelled tips (as the identification test on this
/// take builds it: the take has no calibration motion).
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
        geometry: ThumbGeometry { cmc: means[0] - thumb_dir * 0.85 * straight, lengths, tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: thumb_dir.cross(up).normalize() },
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

fn f32s<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

#[test]
fn the_real_take_served_live_tracks_as_the_offline_import() {
    let path = take();
    // Offline: the import's DTrack recording, read back.
    let mut recording = Vec::new();
    import_file(&path, TakeFormat::QualisysTsv, &conversion(), true, &mut recording, None, &mut |_| {}).expect("the take imports");
    let mut reader = RecordingReader::new(recording.as_slice());
    let mut offline = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        let mut f = Frame::default();
        parse_datagram(d, &mut f).expect("the import writes good datagrams");
        offline.push(f);
    }
    assert_eq!(offline.len(), 6000);

    // Live: what QTM would send for the same take.
    let mut tsv = QualisysTsv::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap())).unwrap();
    let labels = tsv.labels().to_vec();
    let mut row = TakeFrame::default();
    let mut frames = Vec::new();
    for f in &offline {
        assert!(tsv.read_frame(&mut row).unwrap());
        assert_eq!(row.number, f.number);
        frames.push(QtmFrame {
            number: f.number as u32,
            timestamp_us: (f.ts.unwrap() * 1e6).round() as i64,
            bodies: vec![f.body(0).map(|b| (f32s(b.position), f32s(b.rotation)))],
            labelled: row.positions.iter().map(|p| p.map(|p| f32s(p.to_array()))).collect(),
            unlabelled: f.markers.iter().map(|m| (f32s(m.position), m.id)).collect(),
        });
    }
    let server = qtm_server::start(Script { bodies: vec!["hand_back".into()], labels, axis_upwards: "+Z".into(), frames, ..Script::default() });
    let device = DeviceConfig::from_toml_str(DEVICE).unwrap();
    let hand = &device.hands[0];
    let mapping = StreamMapping {
        hands: vec![HandBinding { target: hand.target, rigid_body: hand.rigid_body.clone(), labelled: vec![] }],
        up: UpAxis::AsSent,
        unit_mm: 1.0,
    };
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping);
    let mut live = Vec::new();
    let mut frame = Frame::default();
    let start = Instant::now();
    while live.len() < offline.len() && start.elapsed() < Duration::from_secs(60) {
        if client.poll(&mut frame, Duration::from_millis(100)).is_some() {
            live.push(frame.clone());
        }
    }
    assert_eq!(live.len(), offline.len(), "{}", client.stats().summary());
    for (l, o) in live.iter().zip(&offline) {
        let mut o = o.clone();
        for b in &mut o.bodies {
            b.quality = 1.0;
        }
        assert_eq!(l, &o, "frame {}", o.number);
    }

    // The same tracking result, frame for frame.
    let profile = profile_from_labelled_tips(&convert_file(&path, TakeFormat::QualisysTsv, &conversion()).unwrap());
    let mut a = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut b = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let (mut ra, mut rb) = (a.new_result(), b.new_result());
    let mut assigned = 0usize;
    for (l, o) in live.iter().zip(&offline) {
        a.process(o, &mut ra);
        b.process(l, &mut rb);
        assert_eq!(ra, rb, "frame {}", o.number);
        assert_eq!(a.assignments(), b.assignments(), "frame {}", o.number);
        assigned += a.assignments().len();
    }
    assert_eq!(a.stats(), b.stats());
    assert!(assigned > 25_000, "the take is tracked: {assigned} tip markers identified");
    eprintln!("qualisys take live through QTM RT = offline import: {} frames, {assigned} tip markers identified; {}", live.len(), client.stats().summary());
}
