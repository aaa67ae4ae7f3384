//! `fingertrack export bvh`: the BVH read back by a small reader written here
//! from the format's definition and by bvhio (PyPI, an independent parser, `tests/bvh_check.py`)
//! gives the JSONL joints within 0.5 mm; gaps hold the last pose.

#[path = "support/tracked_take.rs"]
mod tracked_take;

use fingertrack::export::{BvhArgs, export_bvh};
use fingertrack::run::parse_slots;
use fingertrack_core::Finger;
use fingertrack_core::output::FrameResult;
use fingertrack_core::tracker::TrackerSettings;
use fingertrack_sim::Scenario;
use glam::{DMat3, DVec3};
use std::path::{Path, PathBuf};


fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-bvh-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A tracked take with gaps: the index without joints in frames 40..50, the hand not tracked in
/// frame 100. Writes result.jsonl and profile.toml into `dir`.
fn tracked_take(dir: &Path) -> Vec<FrameResult> {
    let s = Scenario { seed: 81, tracking_s: 3.0, slots: parse_slots("thumb_tip,index,ring;thumb_nail,middle,little").unwrap(), ..Scenario::default() };
    let (profile, results) = tracked_take::tracked_take(dir, &s, TrackerSettings::default(), |i, r| {
        if (40..50).contains(&i) {
            r.hands[0].fingers.iter_mut().filter(|f| f.finger == Finger::Index).for_each(|f| f.has_joints = false);
        }
        if i == 100 {
            r.hands[0].tracked = false;
        }
    });
    std::fs::write(dir.join("profile.toml"), profile.to_toml_string()).unwrap();
    results
}

fn args(dir: &Path, axes: &str) -> BvhArgs {
    BvhArgs { input: dir.join("result.jsonl"), profile: dir.join("profile.toml"), out: dir.join(format!("hand-{axes}.bvh")), hand: None, axes: axes.into(), rate: None }
}

// ---- a minimal BVH reader, from the format's definition ----

struct Joint {
    name: String,
    parent: Option<usize>,
    offset: DVec3,
    channels: Vec<String>,
    end_site: Option<DVec3>,
}

struct Bvh {
    joints: Vec<Joint>,
    frame_time: f64,
    frames: Vec<Vec<f64>>,
}

fn read_bvh(text: &str) -> Bvh {
    let mut tokens = text.split_whitespace().peekable();
    let mut joints: Vec<Joint> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    let mut in_end_site = false;
    let num = |t: Option<&str>| t.unwrap().parse::<f64>().unwrap();
    assert_eq!(tokens.next(), Some("HIERARCHY"));
    loop {
        match tokens.next().unwrap() {
            "ROOT" | "JOINT" => {
                let name = tokens.next().unwrap().to_string();
                joints.push(Joint { name, parent: stack.last().copied(), offset: DVec3::ZERO, channels: Vec::new(), end_site: None });
            }
            "End" => {
                assert_eq!(tokens.next(), Some("Site"));
                in_end_site = true;
            }
            "{" => {
                if !in_end_site {
                    stack.push(joints.len() - 1);
                }
            }
            "}" => {
                if in_end_site {
                    in_end_site = false;
                } else {
                    stack.pop();
                }
            }
            "OFFSET" => {
                let v = DVec3::new(num(tokens.next()), num(tokens.next()), num(tokens.next()));
                let j = joints.last_mut().unwrap();
                if in_end_site { j.end_site = Some(v) } else { j.offset = v }
            }
            "CHANNELS" => {
                let n: usize = tokens.next().unwrap().parse().unwrap();
                let j = joints.last_mut().unwrap();
                j.channels = (0..n).map(|_| tokens.next().unwrap().to_string()).collect();
            }
            "MOTION" => break,
            t => panic!("unexpected token {t}"),
        }
    }
    assert_eq!(tokens.next(), Some("Frames:"));
    let n: usize = tokens.next().unwrap().parse().unwrap();
    assert_eq!((tokens.next(), tokens.next()), (Some("Frame"), Some("Time:")));
    let frame_time = num(tokens.next());
    let per_frame: usize = joints.iter().map(|j| j.channels.len()).sum();
    let values: Vec<f64> = tokens.map(|t| t.parse().unwrap()).collect();
    assert_eq!(values.len(), n * per_frame, "{n} frames of {per_frame} channels");
    Bvh { joints, frame_time, frames: values.chunks(per_frame).map(<[f64]>::to_vec).collect() }
}

/// World positions of every joint and End Site in one frame: `(name, position)`; an End Site is
/// named `<joint>/end`. Rotation channels compose in the order listed (R = R1·R2·R3).
fn pose(bvh: &Bvh, frame: usize) -> Vec<(String, DVec3)> {
    let mut world: Vec<(DMat3, DVec3)> = Vec::new();
    let mut out = Vec::new();
    let mut k = 0;
    for j in &bvh.joints {
        let mut position = j.offset;
        let mut rotation = DMat3::IDENTITY;
        for c in &j.channels {
            let v = bvh.frames[frame][k];
            k += 1;
            match c.as_str() {
                "Xposition" => position.x = v,
                "Yposition" => position.y = v,
                "Zposition" => position.z = v,
                "Xrotation" => rotation *= DMat3::from_rotation_x(v.to_radians()),
                "Yrotation" => rotation *= DMat3::from_rotation_y(v.to_radians()),
                "Zrotation" => rotation *= DMat3::from_rotation_z(v.to_radians()),
                other => panic!("channel {other}"),
            }
        }
        let (r, p) = match j.parent {
            Some(i) => (world[i].0 * rotation, world[i].0 * position + world[i].1),
            None => (rotation, position),
        };
        world.push((r, p));
        out.push((j.name.clone(), p));
        if let Some(e) = j.end_site {
            out.push((format!("{}/end", j.name), r * e + p));
        }
    }
    out
}

fn room_to_file(p: DVec3, axes: &str) -> DVec3 {
    if axes == "z-up" { DVec3::new(p.x, p.z, -p.y) } else { p }
}

/// The JSONL joint a BVH joint stands for: `index_pip` → the index's pip; `index_dip/end` → tip.
fn expected(r: &FrameResult, name: &str) -> Option<DVec3> {
    let (finger, joint) = name.split_once('_')?;
    let f = r.hands[0].fingers.iter().find(|f| f.finger.name() == finger && f.has_joints)?;
    let names = fingertrack_core::output::joint_names(f.finger);
    let k = if joint.ends_with("/end") { 3 } else { names.iter().position(|n| *n == joint)? };
    Some(f.joints[k])
}

#[test]
fn bvh_gives_the_jsonl_joints_back_and_holds_gaps() {
    let dir = temp_dir("main");
    let results = tracked_take(&dir);
    for axes in ["z-up", "y-up"] {
        let a = args(&dir, axes);
        let summary = export_bvh(&a).unwrap();
        let bvh = read_bvh(&std::fs::read_to_string(&a.out).unwrap());
        assert_eq!(bvh.frames.len(), results.len(), "one BVH frame per result line");
        assert!((bvh.frame_time - 1.0 / Scenario::default().rate_hz).abs() < 1e-6, "frame time from the ts: {}", bvh.frame_time);
        let names: Vec<&str> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names[..4], ["hand", "thumb_cmc", "thumb_mcp", "thumb_ip"]);
        assert_eq!(names.len(), 16);
        assert!(bvh.joints[1..].iter().all(|j| j.channels == ["Zrotation", "Xrotation", "Yrotation"]));
        assert_eq!(bvh.joints[0].channels[..3], ["Xposition", "Yposition", "Zposition"]);
        // Bone lengths are the profile's: the index chain's offsets and End Site.
        let profile = fingertrack_core::profile::Profile::from_toml_str(&std::fs::read_to_string(dir.join("profile.toml")).unwrap()).unwrap();
        let lengths = profile.hands[0].long_finger(Finger::Index).unwrap().geometry.lengths;
        let idx = names.iter().position(|n| *n == "index_mcp").unwrap();
        let got = [bvh.joints[idx + 1].offset.length(), bvh.joints[idx + 2].offset.length(), bvh.joints[idx + 2].end_site.unwrap().length()];
        for (g, l) in got.iter().zip(lengths) {
            assert!((g - l).abs() < 1e-3, "{got:?} vs {lengths:?}");
        }
        let mut worst: f64 = 0.0;
        let mut compared = 0;
        for (i, r) in results.iter().enumerate() {
            // The root needs three fingers' fixed joints (MCPs, CMC); otherwise the pose is held.
            if !r.hands[0].tracked || r.hands[0].fingers.iter().filter(|f| f.has_joints).count() < 3 {
                continue;
            }
            for (name, p) in pose(&bvh, i) {
                if let Some(e) = expected(r, &name) {
                    let err = (p - room_to_file(e, axes)).length();
                    worst = worst.max(err);
                    compared += 1;
                }
            }
        }
        eprintln!("{axes}: {compared} joints compared, worst {worst:.4} mm; {:?}", summary.stats);
        assert!(compared > 4000);
        assert!(worst < 0.5, "{worst} mm");
        // Holds: the index's rotations through its gap, everything in the frame without the hand.
        let index_channels = |f: usize| bvh.frames[f][6 + 9..6 + 18].to_vec();
        for f in 40..50 {
            assert_eq!(index_channels(f), index_channels(39), "frame {f}: the index holds its pose");
        }
        assert_ne!(index_channels(50), index_channels(39));
        assert_eq!(bvh.frames[100], bvh.frames[99], "hand not tracked: the whole pose is held");
        let few = results.iter().filter(|r| r.hands[0].tracked && r.hands[0].fingers.iter().filter(|f| f.has_joints).count() < 3).count();
        assert_eq!(summary.stats.root_held, 1 + few as u64);
        assert!(summary.stats.finger_held[Finger::Index.index()] >= 11);
        assert!(summary.stats.worst_fit_mm < 0.01, "the hand pose fits the profile: {}", summary.stats.worst_fit_mm);

        // The independent parser.
        let py = fingertrack_testkit::oracles::install("c3d-bvhio", &["c3d==0.6.0", "bvhio==1.5.4", "numpy>=1.24"]);
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bvh_check.py");
        let o = py
            .command()
            .arg(&script)
            .arg(&a.out)
            .arg(&a.input)
            .arg("right")
            .arg(axes)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {} ({e})", py.python));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "bvh_check.py failed: {out} {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        eprintln!("{axes}: bvhio {v}");
        assert_eq!(v["frames"].as_u64(), Some(results.len() as u64));
        assert!(v["compared"].as_u64().unwrap() > 4000);
        assert!(v["max_error_mm"].as_f64().unwrap() < 0.5, "bvhio: {v}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A line that is not a result is reported and holds the pose (one frame per line stays true);
/// a profile with two hands needs `--hand`; a wrong `--axes` is refused.
#[test]
fn unreadable_lines_hold_and_bad_arguments_are_refused() {
    let dir = temp_dir("bad");
    tracked_take(&dir);
    let text = std::fs::read_to_string(dir.join("result.jsonl")).unwrap();
    let mut lines: Vec<&str> = text.lines().take(60).collect();
    lines.insert(30, "{\"frame\": 12, \"hands\": 7}");
    lines.insert(31, "not json");
    std::fs::write(dir.join("result.jsonl"), lines.join("\n") + "\n").unwrap();
    let a = args(&dir, "z-up");
    let summary = export_bvh(&a).unwrap();
    assert_eq!(summary.unreadable_lines, [31, 32]);
    let bvh = read_bvh(&std::fs::read_to_string(&a.out).unwrap());
    assert_eq!(bvh.frames.len(), 62);
    assert_eq!(bvh.frames[30], bvh.frames[29]);
    assert_eq!(bvh.frames[31], bvh.frames[29]);

    let e = export_bvh(&BvhArgs { axes: "x-up".into(), ..a.clone() }).unwrap_err().0;
    assert!(e.contains("--axes"), "{e}");
    let e = export_bvh(&BvhArgs { hand: Some("left".into()), ..a.clone() }).unwrap_err().0;
    assert!(e.contains("--hand \"left\"") && e.contains("\"right\""), "{e}");
    // Two hands in the profile: the user must choose.
    let profile = std::fs::read_to_string(dir.join("profile.toml")).unwrap();
    let hand = &profile[profile.find("[[hand]]").unwrap()..];
    std::fs::write(dir.join("two.toml"), format!("{profile}\n{}", hand.replacen("name = \"right\"", "name = \"other\"", 1))).unwrap();
    let e = export_bvh(&BvhArgs { profile: dir.join("two.toml"), ..a.clone() }).unwrap_err().0;
    assert!(e.contains("--hand") && e.contains("right, other"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
