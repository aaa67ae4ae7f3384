//! The `.openxr.jsonl` output against independent expectations: OpenXR's joint
//! list, our JSONL joints (×0.001 after the room-to-OpenXR axis change), OpenXR's axis convention
//! checked against the bones and the JSONL angles, the validity flags per finger state, unit
//! quaternions, and the Y-up option as one proper rotation of everything.

use fingertrack::run::{calibrate_frames, parse_slots};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::openxr::{OpenXrHands, RoomAxes};
use fingertrack_core::output::write_jsonl;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{Scenario, simulate};
use glam::{DMat3, DQuat, DVec3};
use serde_json::Value;
use std::process::Command;

/// XR_EXT_hand_tracking's XrHandJointEXT, in order (XR_HAND_JOINT_<NAME>_EXT, lower case).
// A copy of core's joint names on purpose: the oracle is written from the extension, not read from the code it checks.
const OPENXR_JOINTS: [&str; 26] = [
    "palm",
    "wrist",
    "thumb_metacarpal",
    "thumb_proximal",
    "thumb_distal",
    "thumb_tip",
    "index_metacarpal",
    "index_proximal",
    "index_intermediate",
    "index_distal",
    "index_tip",
    "middle_metacarpal",
    "middle_proximal",
    "middle_intermediate",
    "middle_distal",
    "middle_tip",
    "ring_metacarpal",
    "ring_proximal",
    "ring_intermediate",
    "ring_distal",
    "ring_tip",
    "little_metacarpal",
    "little_proximal",
    "little_intermediate",
    "little_distal",
    "little_tip",
];

/// Our JSONL joint → OpenXR joint (the joint names the bone that starts at it).
fn openxr_name(finger: &str, joint: &str) -> String {
    let j = match (finger, joint) {
        ("thumb", "cmc") => "metacarpal",
        ("thumb", "mcp") | (_, "mcp") => "proximal",
        ("thumb", "ip") => "distal",
        (_, "pip") => "intermediate",
        (_, "dip") => "distal",
        (_, "tip") => "tip",
        _ => panic!("{finger} {joint}"),
    };
    format!("{finger}_{j}")
}

fn v3(v: &Value) -> DVec3 {
    let a: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    DVec3::new(a[0], a[1], a[2])
}

fn quat(v: &Value) -> DQuat {
    let a: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    DQuat::from_xyzw(a[0], a[1], a[2], a[3])
}

/// A Z-up room seen from OpenXR: (x, y, z) → (x, z, −y).
fn z_up_to_openxr(p: DVec3) -> DVec3 {
    DVec3::new(p.x, p.z, -p.y)
}

struct Counts {
    measured: usize,
    predicted: usize,
    lost: usize,
    not_tracked: usize,
}

#[test]
fn openxr_joints_match_the_jsonl_and_the_openxr_conventions() {
    // Two time slots: fingers alternate between measured and predicted.
    let s = Scenario { seed: 71, tracking_s: 4.0, slots: parse_slots("thumb_tip,index,ring;thumb_nail,middle,little").unwrap(), ..Scenario::default() };
    let mut sim = simulate(&s);
    // The index marker hidden for 0.75 s (the finger goes lost), the target for 5 frames.
    for i in 60..105 {
        let labels = &sim.tracking_labels[i];
        let frame = &mut sim.tracking[i];
        let keep: Vec<bool> = labels.iter().map(|l| l.marker() != Some(fingertrack_core::MarkerSite::Index)).collect();
        let mut k = 0;
        frame.markers.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }
    for i in 150..155 {
        sim.tracking[i].bodies.clear();
    }
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut z_up = OpenXrHands::new(&profile, RoomAxes::ZUp);
    let mut y_up = OpenXrHands::new(&profile, RoomAxes::YUp);
    let mut counts = Counts { measured: 0, predicted: 0, lost: 0, not_tracked: 0 };
    let (mut worst_pos, mut worst_z, mut worst_y) = (0.0f64, 0.0f64, 0.0f64);
    for frame in &sim.tracking {
        tracker.process(frame, &mut result);
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        write_jsonl(&mut a, &result);
        z_up.write_jsonl(&mut b, &result);
        y_up.write_jsonl(&mut c, &result);
        assert_eq!(*b.last().unwrap(), b'\n');
        let jsonl: Value = serde_json::from_slice(&a).unwrap();
        let xr: Value = serde_json::from_slice(&b).unwrap();
        let xr_y: Value = serde_json::from_slice(&c).unwrap();
        assert_eq!(xr["frame"], jsonl["frame"]);
        assert_eq!(xr["axes"], "z-up");
        let hand = &jsonl["hands"][0];
        let xh = &xr["hands"][0];
        let joints = xh["joints"].as_array().unwrap();
        let names: Vec<&str> = joints.iter().map(|j| j["joint"].as_str().unwrap()).collect();
        assert_eq!(names, OPENXR_JOINTS, "joint order and names");
        let by_name = |n: &str| joints.iter().find(|j| j["joint"] == n).unwrap();
        let joints_y = xr_y["hands"][0]["joints"].as_array().unwrap();
        assert_eq!(xh["active"], hand["tracked"]);
        if hand["tracked"] == false {
            counts.not_tracked += 1;
            assert!(joints.iter().all(|j| j["flags"] == 0 && j["source"] == "invalid"));
            continue;
        }
        let hand_pose = &result.hands[0].hand_pose;
        let dorsal = z_up_to_openxr(hand_pose.rotation.z_axis);
        // Every valid joint: unit quaternion, positive radius; the Y-up output is the same joint
        // turned by one proper rotation.
        let axis_change = DMat3::from_cols(DVec3::X, -DVec3::Z, DVec3::Y);
        for (j, jy) in joints.iter().zip(joints_y) {
            let q = quat(&j["orientation"]);
            if j["flags"] != 0 {
                assert!((q.length() - 1.0).abs() < 1e-6, "{j}");
                assert!(j["radius"].as_f64().unwrap() > 0.004);
                let qy = quat(&jy["orientation"]);
                let rz = DMat3::from_quat(q);
                let ry = DMat3::from_quat(qy.normalize());
                assert!(rz.abs_diff_eq(axis_change * ry, 1e-6), "{j} vs {jy}");
                assert!((v3(&j["position"]) - axis_change * v3(&jy["position"])).length() < 1e-9);
            }
        }
        // Derived joints: valid, not tracked, from the profile.
        for n in ["palm", "wrist", "index_metacarpal", "middle_metacarpal", "ring_metacarpal", "little_metacarpal"] {
            let j = by_name(n);
            assert_eq!((j["flags"].as_u64(), j["source"].as_str()), (Some(3), Some("profile")), "{n}");
            let y = quat(&j["orientation"]) * DVec3::Y;
            assert!(y.dot(dorsal) > 0.99, "{n}: +Y out of the back of the hand");
        }
        for f in ["index", "middle", "ring", "little"] {
            if by_name(&format!("{f}_proximal"))["flags"] == 0 {
                continue; // a lost finger: its MCP is not given
            }
            let base = v3(&by_name(&format!("{f}_metacarpal"))["position"]);
            let mcp = v3(&by_name(&format!("{f}_proximal"))["position"]);
            let z = quat(&by_name(&format!("{f}_metacarpal"))["orientation"]) * DVec3::Z;
            assert!((z + (mcp - base).normalize()).length() < 1e-4, "{f} metacarpal: −Z toward the MCP: z {z} base {base} mcp {mcp} frame {}", jsonl["frame"]);
            let length = (mcp - base).length();
            assert!((0.04..0.09).contains(&length), "{f} metacarpal {length} m");
        }
        let middle_known = by_name("middle_proximal")["flags"] != 0;
        let palm = v3(&by_name("palm")["position"]);
        let mid = (v3(&by_name("middle_metacarpal")["position"]) + v3(&by_name("middle_proximal")["position"])) * 0.5;
        assert!(!middle_known || (palm - mid).length() < 3e-6, "palm at the middle of the middle metacarpal: {} m off", (palm - mid).length());
        let wrist = by_name("wrist");
        let wz = quat(&wrist["orientation"]) * DVec3::Z;
        assert!(!middle_known || (wz + (v3(&by_name("middle_proximal")["position"]) - v3(&wrist["position"])).normalize()).length() < 1e-4);

        for (fname, f) in hand["fingers"].as_object().unwrap() {
            let state = f["state"].as_str().unwrap();
            // Root to tip (a JSON object's keys carry no order).
            let order: [&str; 4] = if fname == "thumb" { ["cmc", "mcp", "ip", "tip"] } else { ["mcp", "pip", "dip", "tip"] };
            let ours: Vec<(&str, DVec3)> = f.get("joints").map(|js| order.iter().map(|k| (*k, v3(&js[*k]))).collect()).unwrap_or_default();
            let expected_flags = match state {
                "measured" => 15,
                "predicted" => 3,
                _ => 0,
            };
            match state {
                "measured" => counts.measured += 1,
                "predicted" => counts.predicted += 1,
                _ => counts.lost += 1,
            }
            if ours.is_empty() || state == "lost" {
                for (k, _) in [("mcp", 0), ("tip", 0)] {
                    let n = openxr_name(fname, if fname == "thumb" && k == "mcp" { "cmc" } else { k });
                    assert_eq!(by_name(&n)["flags"], 0, "{n} of a {state} finger is invalid");
                }
                continue;
            }
            // Positions: our joints × 0.001 after the axis change.
            let mut chain = Vec::new();
            for (k, p) in &ours {
                let j = by_name(&openxr_name(fname, k));
                assert_eq!(j["flags"], expected_flags, "{fname} {k} {state}");
                assert_eq!(j["source"], state);
                let e = (v3(&j["position"]) - z_up_to_openxr(*p) * 0.001).length();
                worst_pos = worst_pos.max(e);
                assert!(e < 2e-6, "{fname} {k}: {e} m");
                chain.push((v3(&j["position"]), quat(&j["orientation"])));
            }
            // +Z along the bone away from the tip: the bone joint → next joint is −Z; the tip has
            // the distal bone's frame.
            for k in 0..4 {
                let bone = if k < 3 { chain[k + 1].0 - chain[k].0 } else { chain[3].0 - chain[2].0 };
                let z = chain[k].1 * DVec3::Z;
                let e = (z + bone.normalize()).length();
                worst_z = worst_z.max(e);
                assert!(e < 1e-3, "{fname} joint {k}: +Z {z} vs bone {bone}");
            }
            // +Y out of the back of the finger: the next bone bends toward −Y by the angle between
            // the two bones of the JSONL joints, flexion (the JSONL angle's sign, docs/output.md)
            // toward the palm, and stays in the Y–Z plane (X is the bending axis).
            let angles = &f["angles_deg"];
            let signs = if fname == "thumb" { [angles["mcp"].as_f64().unwrap(), angles["ip"].as_f64().unwrap()] } else { [angles["pip"].as_f64().unwrap(), angles["dip"].as_f64().unwrap()] };
            let bones: Vec<DVec3> = (0..3).map(|b| (ours[b + 1].1 - ours[b].1).normalize()).collect();
            let next_angles: Vec<f64> = (0..2).map(|b| bones[b].angle_between(bones[b + 1]).to_degrees() * if signs[b] < 0.0 { -1.0 } else { 1.0 }).collect();
            for (k, angle) in next_angles.iter().enumerate() {
                let next_bone = (chain[k + 2].0 - chain[k + 1].0).normalize();
                let (y, x) = (chain[k].1 * DVec3::Y, chain[k].1 * DVec3::X);
                let e = (y.dot(next_bone) + angle.to_radians().sin()).abs();
                worst_y = worst_y.max(e);
                assert!(e < 2e-3, "{fname} joint {k}: Y·next bone {} vs −sin({angle}°)", y.dot(next_bone));
                assert!(x.dot(next_bone).abs() < 2e-3, "{fname} joint {k}: the next bone leaves the bending plane");
            }
        }
    }
    eprintln!(
        "openxr: {} measured, {} predicted, {} lost finger-frames, {} frames without the target; worst position {:.2e} m, +Z {:.1e}, +Y {:.1e}",
        counts.measured, counts.predicted, counts.lost, counts.not_tracked, worst_pos, worst_z, worst_y
    );
    assert!(counts.measured > 500 && counts.predicted > 300 && counts.lost > 10 && counts.not_tracked == 5);
}

/// The command line: `--output FILE.openxr.jsonl` beside a `.jsonl`, one line per frame each,
/// `--openxr-axes y-up` keeps the room's axes; a wrong axes value is refused with a reason.
#[test]
fn track_writes_openxr_jsonl() {
    let dir = std::env::temp_dir().join(format!("fingertrack-openxr-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let sim = simulate(&Scenario { seed: 72, tracking_s: 1.0, ..Scenario::default().passive() });
    fingertrack_sim::write_files(&sim, &dir).unwrap();
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    std::fs::write(dir.join("profile.toml"), calibrate_frames(&device, &sim.calibration).unwrap().to_toml_string()).unwrap();
    let bin = env!("CARGO_BIN_EXE_fingertrack");
    let run = |axes: &str| {
        Command::new(bin)
            .args(["track", "--device"])
            .arg(dir.join("device.toml"))
            .arg("--profile")
            .arg(dir.join("profile.toml"))
            .arg("--input")
            .arg(dir.join("track.dtrack"))
            .arg("--output")
            .arg(dir.join("r.jsonl"))
            .arg("--output")
            .arg(dir.join("r.openxr.jsonl"))
            .args(["--openxr-axes", axes])
            .output()
            .unwrap()
    };
    let o = run("y-up");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let jsonl = std::fs::read_to_string(dir.join("r.jsonl")).unwrap();
    let xr = std::fs::read_to_string(dir.join("r.openxr.jsonl")).unwrap();
    assert_eq!(xr.lines().count(), jsonl.lines().count());
    assert_eq!(xr.lines().count(), sim.tracking.len());
    let (a, b): (Value, Value) = (serde_json::from_str(jsonl.lines().nth(30).unwrap()).unwrap(), serde_json::from_str(xr.lines().nth(30).unwrap()).unwrap());
    assert_eq!(b["axes"], "y-up");
    let tip = v3(&a["hands"][0]["fingers"]["middle"]["joints"]["tip"]) * 0.001;
    let xr_tip = b["hands"][0]["joints"].as_array().unwrap().iter().find(|j| j["joint"] == "middle_tip").unwrap();
    assert!((v3(&xr_tip["position"]) - tip).length() < 2e-6, "y-up room: positions are the room's, in metres");
    let o = run("x-up");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--openxr-axes") && err.contains("z-up"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// With `set_openxr(…, to_viewers = true)` (`--viewer-openxr`) every frame on the viewer's
/// WebSocket is followed by its OpenXR object, typed `"openxr"`, equal to the file's line.
#[test]
fn viewer_gets_the_openxr_objects_on_request() {
    use fingertrack::sink::{Delivery, SinkSpec, Sinks};
    use std::time::Duration;
    let sim = simulate(&Scenario { seed: 73, tracking_s: 0.5, ..Scenario::default().passive() });
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    // Every message forwarded (no display-rate coalescing), so that each frame can be compared.
    let every = fingertrack::viewer::ViewerConfig { display_rate_hz: 0.0, ..fingertrack::viewer::ViewerConfig::default() };
    let mut sinks = Sinks::open_with(&[SinkSpec::Viewer("127.0.0.1:0".parse().unwrap())], 1, Delivery::Live { queue_frames: 256 }, &every).unwrap();
    sinks.set_openxr(&profile, RoomAxes::ZUp, true);
    let addr = sinks.viewers()[0].local_addr();
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    assert!(sinks.viewers()[0].wait_for_clients(1, Duration::from_secs(10)));
    let mut result = tracker.new_result();
    let mut files = OpenXrHands::new(&profile, RoomAxes::ZUp);
    let mut expected = Vec::new();
    for frame in &sim.tracking {
        tracker.process(frame, &mut result);
        sinks.write(&result, None).unwrap();
        let mut line = Vec::new();
        files.write_jsonl(&mut line, &result);
        expected.push(String::from_utf8(line).unwrap());
    }
    for e in &expected {
        let frame_msg = ws.read().unwrap();
        assert!(!frame_msg.to_text().unwrap().contains("\"type\""), "the frame's JSONL object first");
        let msg = ws.read().unwrap();
        let text = msg.to_text().unwrap();
        let body = text.strip_prefix("{\"type\":\"openxr\",").unwrap_or_else(|| panic!("{text}"));
        assert_eq!(format!("{{{body}\n"), *e);
    }
    sinks.finish().unwrap();
}
