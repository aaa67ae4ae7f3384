//! The converter of recorded Leap Motion takes (testdata/leap-motion) into tracker sessions:
//! its geometry against positions computed here from the take's JSON, its timing against the
//! take's time stamps, two hands, and a round trip through the tracker.

use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::{Finger, MarkerSite, RigidTransform, Side};
use fingertrack_sim::PointLabel;
use fingertrack_sim::leap::{MotionOptions, convert, nominal_rate_hz, read_take, resample_without_gaps, write_motion_files};
use glam::{DMat3, DVec3};
use serde_json::Value;
use std::path::PathBuf;

fn take_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/leap-motion").join(format!("{name}.jsonl"))
}

fn take_text(name: &str) -> String {
    std::fs::read_to_string(take_path(name)).unwrap()
}

fn passive() -> Vec<Vec<MarkerSite>> {
    vec![MarkerSite::ALL.to_vec()]
}

fn v3(v: &Value) -> DVec3 {
    DVec3::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap())
}

/// Leap (x right, y up, z toward the user) to the z-up room, the device 1 m above the floor,
/// written out here independently of the converter.
fn room(v: &Value) -> DVec3 {
    let p = v3(v);
    DVec3::new(p.x, -p.z, p.y + 1000.0)
}

fn marker_of(frame: &fingertrack_dtrack::Frame, labels: &[PointLabel], hand: usize, name: MarkerSite) -> DVec3 {
    let k = labels.iter().position(|l| *l == PointLabel::Marker { hand, name }).unwrap_or_else(|| panic!("{name:?} of hand {hand} not lit"));
    DVec3::from_array(frame.markers[k].position)
}

/// The first frame of a take: the target on the palm frame at the default mounting, each tip
/// marker 6 mm ahead of the tip along DIP → tip, the nail marker 10 mm along the thumb's outer
/// phalanx from the IP (Leap's `dip`) and 7 mm off its axis, the truth joints the take's joints.
#[test]
fn a_frame_becomes_the_target_pose_and_marker_positions_computed_by_hand() {
    let text = take_text("HandSplay-110fps");
    let first: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let hand = &first["hands"][0];
    assert_eq!(hand["side"], "right");
    let frames = read_take(&text).unwrap();
    let s = convert(&frames, &MotionOptions { slots: passive(), ..MotionOptions::default() }.noiseless()).unwrap();
    let (frame, labels, truth) = (&s.tracking[0], &s.labels[0], &s.truth[0]);

    // The palm frame by hand: z = −normal, x = direction without its z part, y = z × x.
    let n = {
        let v = v3(&hand["palm_normal"]);
        DVec3::new(v.x, -v.z, v.y)
    };
    let d = {
        let v = v3(&hand["direction"]);
        DVec3::new(v.x, -v.z, v.y)
    };
    let z = -n.normalize();
    let x = (d - z * z.dot(d)).normalize();
    let y = z.cross(x);
    let palm_origin = room(&hand["palm_position"]);
    // The target: 25 mm dorsal, 10 mm proximal, turned 15° about z.
    let expected_position = palm_origin + x * -10.0 + z * 25.0;
    let (c, si) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
    let expected_rotation = DMat3::from_cols(x * c + y * si, -x * si + y * c, z);
    assert_eq!(frame.bodies.len(), 1);
    let body = &frame.bodies[0];
    assert_eq!(body.id, 0);
    assert!((DVec3::from_array(body.position) - expected_position).length() < 1e-9, "{:?} vs {expected_position}", body.position);
    let rot = DMat3::from_cols_array(&body.rotation);
    for k in 0..3 {
        assert!((rot.col(k) - expected_rotation.col(k)).length() < 1e-9, "column {k}: {rot} vs {expected_rotation}");
    }

    // Tip markers and the truth joints.
    assert_eq!(frame.markers.len(), 6, "passive: every marker lit");
    for (f, name) in Finger::ALL.iter().zip(["thumb", "index", "middle", "ring", "little"]) {
        let j = &hand["fingers"][name];
        let (dip, tip) = (room(&j["dip"]), room(&j["tip"]));
        let expected = tip + (tip - dip).normalize() * 6.0;
        let got = marker_of(frame, labels, 0, f.tip_marker());
        assert!((got - expected).length() < 1e-9, "{name}: {got} vs {expected}");
        let t = truth.hands[0].fingers.iter().find(|r| r.finger == *f).unwrap();
        for (k, key) in ["mcp", "pip", "dip", "tip"].iter().enumerate() {
            assert!((t.joints[k] - room(&j[key])).length() < 1e-9, "{name} {key}");
        }
        // The truth's hand-frame tip is its room tip seen from the truth's hand pose.
        assert!((truth.hands[0].hand_pose.transform_point(t.tip_hand) - tip).length() < 1e-9);
    }
    // The nail marker: 10 mm along the outer phalanx from the IP, 7 mm off its axis.
    let j = &hand["fingers"]["thumb"];
    let (ip, tip) = (room(&j["dip"]), room(&j["tip"]));
    let a = (tip - ip).normalize();
    let nail = marker_of(frame, labels, 0, MarkerSite::ThumbNail) - ip;
    assert!((nail.dot(a) - 10.0).abs() < 1e-9, "along {}", nail.dot(a));
    assert!(((nail - a * nail.dot(a)).length() - 7.0).abs() < 1e-9, "above {}", (nail - a * nail.dot(a)).length());

    // The profile places the hand frame at the mean index MCP of the palm frame: in this frame,
    // target ∘ profile frame must put the index MCP within the skeleton's scatter of its mean.
    let hp = &s.profile.hands[0];
    let hand_pose = RigidTransform::new(expected_rotation, expected_position).compose(&hp.hand_in_target);
    let index_mcp = room(&hand["fingers"]["index"]["mcp"]);
    assert!(hand_pose.translation.distance(index_mcp) < 0.5, "{}", hand_pose.translation.distance(index_mcp));
    // Its bone lengths are the skeleton's (fixed per person in Leap's model).
    let g = &hp.long_finger(Finger::Index).unwrap().geometry;
    let jx = &hand["fingers"]["index"];
    let lengths = [("mcp", "pip"), ("pip", "dip"), ("dip", "tip")].map(|(p, q)| room(&jx[p]).distance(room(&jx[q])));
    for (k, (got, want)) in g.lengths.iter().zip(lengths).enumerate() {
        assert!((got - want).abs() < 0.05, "{k}: {got} vs {want}");
    }
}

/// Every frame is kept at its own time stamp; the counter steps by round(Δt · rate) (at least
/// one), so each gap of the take is a jump of the counter; and the gap-free resampling has none.
#[test]
fn the_takes_own_time_stamps_and_gaps_are_kept() {
    let text = take_text("confidence2");
    let t_us: Vec<i64> = text.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()["t_us"].as_i64().unwrap()).collect();
    let frames = read_take(&text).unwrap();
    let s = convert(&frames, &MotionOptions::default()).unwrap();
    assert_eq!(s.tracking.len(), t_us.len());
    // The nominal rate: 1 / the median interval.
    let mut dts: Vec<i64> = t_us.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_unstable();
    let rate = 1e6 / dts[dts.len() / 2] as f64;
    assert!((s.rate_hz - rate).abs() < 1e-9);
    let mut jumps = 0;
    for (k, f) in s.tracking.iter().enumerate() {
        let ts = f.ts.unwrap() - fingertrack_sim::simulate::TS_ORIGIN;
        assert!((ts - (t_us[k] - t_us[0]) as f64 / 1e6).abs() < 1e-6, "frame {k}");
        if k > 0 {
            let dt = (t_us[k] - t_us[k - 1]) as f64 / 1e6;
            let step = f.number - s.tracking[k - 1].number;
            assert_eq!(step, ((dt * rate).round() as u64).max(1), "frame {k}: Δt {dt}");
            if dt > 1.5 / rate {
                assert!(step >= 2);
                jumps += 1;
            }
        }
    }
    // The take's README: its longest interval is 37 ms (over three nominal frames at 94 Hz).
    assert!(jumps > 0 && jumps == s.gaps, "{jumps} vs {}", s.gaps);
    assert!((s.longest_interval_s - 0.037387).abs() < 1e-6, "{}", s.longest_interval_s);
    assert!(s.tracking.windows(2).any(|w| w[1].number - w[0].number >= 3));

    let even = convert(&resample_without_gaps(&frames, nominal_rate_hz(&frames)), &MotionOptions::default()).unwrap();
    assert_eq!(even.gaps, 0);
    assert!(even.tracking.windows(2).all(|w| w[1].number - w[0].number == 1));
    assert!((even.tracking.len() as f64 - (t_us[t_us.len() - 1] - t_us[0]) as f64 / 1e6 * rate).abs() <= 1.0);
}

/// One marker per slot: each hand's lit marker is `slots[fr mod 6]`; three slots of two light
/// pairs; every marker of the take's hands is labelled with its own hand.
#[test]
fn the_schedule_lights_the_slot_of_the_frame_counter() {
    let frames = read_take(&take_text("three-claps")).unwrap();
    let one = MotionOptions::default();
    let s = convert(&frames, &one).unwrap();
    for ((f, labels), truth) in s.tracking.iter().zip(&s.labels).zip(&s.truth) {
        let slot = &one.slots[(f.number % 6) as usize];
        assert_eq!(labels.len(), truth.hands.len());
        for l in labels {
            assert!(slot.contains(&l.marker().unwrap()));
        }
    }
    let pairs = vec![vec![MarkerSite::ThumbTip, MarkerSite::ThumbNail], vec![MarkerSite::Index, MarkerSite::Middle], vec![MarkerSite::Ring, MarkerSite::Little]];
    let s = convert(&frames, &MotionOptions { slots: pairs.clone(), slot_phase: 1, ..MotionOptions::default() }).unwrap();
    for (f, labels) in s.tracking.iter().zip(&s.labels) {
        let slot = &pairs[((f.number + 1) % 3) as usize];
        assert_eq!(labels.len(), 2 * f.bodies.len());
        assert!(labels.iter().all(|l| slot.contains(&l.marker().unwrap())));
    }
}

/// The two-hand takes: a right (target 0) and a left (target 1) hand in the device file, the
/// profile and the truth; both targets and all twelve markers in the frames with both hands.
#[test]
fn two_hand_takes_give_both_hands() {
    let text = take_text("three-claps");
    let frames = read_take(&text).unwrap();
    let s = convert(&frames, &MotionOptions { slots: passive(), ..MotionOptions::default() }.noiseless()).unwrap();
    let device = DeviceConfig::from_toml_str(&s.device_toml).unwrap();
    assert_eq!(device.hands.iter().map(|h| (h.name.as_str(), h.side, h.target)).collect::<Vec<_>>(), [("right", Side::Right, 0), ("left", Side::Left, 1)]);
    assert_eq!(s.sides, [Side::Right, Side::Left]);
    assert_eq!(s.profile.hands.len(), 2);
    let mut both = 0;
    for (k, line) in text.lines().enumerate() {
        let v: Value = serde_json::from_str(line).unwrap();
        let hands = v["hands"].as_array().unwrap();
        let f = &s.tracking[k];
        assert_eq!(f.bodies.len(), hands.len());
        assert_eq!(f.markers.len(), 6 * hands.len());
        assert_eq!(s.truth[k].hands.len(), hands.len());
        for h in hands {
            let index = if h["side"] == "right" { 0 } else { 1 };
            let th = s.truth[k].hands.iter().find(|t| t.id == index).unwrap();
            assert_eq!(th.name, if index == 0 { "right" } else { "left" });
            let tip = room(&h["fingers"]["index"]["tip"]);
            assert!((th.fingers[1].joints[3] - tip).length() < 1e-9);
            let dip = room(&h["fingers"]["index"]["dip"]);
            let marker = marker_of(f, &s.labels[k], index as usize, MarkerSite::Index);
            assert!((marker - (tip + (tip - dip).normalize() * 6.0)).length() < 1e-9);
        }
        both += usize::from(hands.len() == 2);
    }
    assert!(both > 300, "{both} frames with both hands");
}

/// The written files: track.dtrack parses back to the same frames, and the device and profile
/// files read back (the profile says where it comes from).
#[test]
fn the_session_files_read_back() {
    let frames = read_take(&take_text("flapping")).unwrap();
    let s = convert(&frames, &MotionOptions::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("fingertrack-leap-files-{}", std::process::id()));
    write_motion_files(&s, &dir).unwrap();
    let profile_text = std::fs::read_to_string(dir.join("profile.toml")).unwrap();
    assert!(profile_text.starts_with("# Made by fingertrack-sim from the skeleton"));
    let profile = Profile::from_toml_str(&profile_text).unwrap();
    assert_eq!(profile.hands.len(), 2);
    for (a, b) in profile.hands.iter().zip(&s.profile.hands) {
        assert!((a.hand_in_target.translation - b.hand_in_target.translation).length() < 1e-3);
        assert!((a.long_fingers[0].geometry.lengths[0] - b.long_fingers[0].geometry.lengths[0]).abs() < 1e-3);
    }
    DeviceConfig::from_toml_str(&std::fs::read_to_string(dir.join("device.toml")).unwrap()).unwrap();
    let dtrack = std::fs::read(dir.join("track.dtrack")).unwrap();
    let mut reader = fingertrack_dtrack::RecordingReader::new(&dtrack[..]);
    let mut back = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        let mut f = fingertrack_dtrack::Frame::default();
        fingertrack_dtrack::parse_datagram(d, &mut f).unwrap();
        back.push(f);
    }
    assert_eq!(back.len(), s.tracking.len());
    for (a, b) in back.iter().zip(&s.tracking) {
        assert_eq!((a.number, a.bodies.len(), a.markers.len()), (b.number, b.bodies.len(), b.markers.len()));
        assert!((a.ts.unwrap() - b.ts.unwrap()).abs() < 1e-6);
    }
    let truth = std::fs::read_to_string(dir.join("truth.jsonl")).unwrap();
    assert_eq!(truth.lines().count(), frames.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Tracking a converted take with every marker in every frame and no noise gives tips near the
/// truth: every tip the tracker answers within 2 mm, at least 99 % of (frame, finger) answered.
/// The takes here are those whose motion stays within the tracker's reach (docs/accuracy.md,
/// "Real motion": on the others the tracker drops real points even so).
#[test]
fn tracking_a_noiseless_take_with_every_marker_lit_gives_the_skeletons_tips() {
    for take in ["HandSplay-110fps", "rollAndPitchWithEntry", "flapping", "three-claps"] {
        let frames = read_take(&take_text(take)).unwrap();
        let s = convert(&frames, &MotionOptions { slots: passive(), ..MotionOptions::default() }.noiseless()).unwrap();
        let device = DeviceConfig::from_toml_str(&s.device_toml).unwrap();
        let mut tracker = Tracker::new(&device, &s.profile, TrackerSettings { frame_rate_hz: s.rate_hz, ..TrackerSettings::default() }).unwrap();
        let mut out = tracker.new_result();
        let (mut truth_fingers, mut answered, mut worst) = (0, 0, 0.0f64);
        for (f, truth) in s.tracking.iter().zip(&s.truth) {
            tracker.process(f, &mut out);
            for th in &truth.hands {
                let rh = out.hands.iter().find(|h| h.id == th.id).unwrap();
                for tf in &th.fingers {
                    truth_fingers += 1;
                    let rf = rh.fingers.iter().find(|r| r.finger == tf.finger).unwrap();
                    if rh.tracked && rf.has_joints {
                        answered += 1;
                        worst = worst.max((rf.joints[3] - tf.joints[3]).length());
                    }
                }
            }
        }
        assert!(worst <= 2.0, "{take}: worst tip error {worst:.2} mm");
        assert!(answered as f64 >= 0.99 * truth_fingers as f64, "{take}: {answered} of {truth_fingers} answered");
        assert_eq!(tracker.stats().ghosts, 0, "{take}");
    }
}

/// Bad takes are refused with the line that is wrong.
#[test]
fn bad_takes_are_refused_with_their_line() {
    assert!(read_take("").unwrap_err().contains("at least two frames"));
    let good = take_text("brian");
    let mut lines: Vec<&str> = good.lines().take(3).collect();
    lines[1] = "{\"t_us\": 1, \"hands\": []}";
    assert!(read_take(&lines.join("\n")).unwrap_err().starts_with("line 2: time stamp"));
    lines[1] = "{\"t_us\": ";
    assert!(read_take(&lines.join("\n")).unwrap_err().starts_with("line 2:"));
}
