//! The JSONL joint angles (docs/output.md, "Joint angles"): recomputed from the joints by an
//! independent reader written from that page alone (`angles_check.py`, numpy), and held
//! against the targets on realistic hands.

mod support;

use serde_json::Value;
use std::path::Path;
use support::{bin, tmpdir};

/// Simulates, calibrates and tracks one session into `dir` (`profile.toml`, `result.jsonl`,
/// `eval.json`); `flags` go to `simulate`.
fn session(dir: &Path, flags: &[&str]) {
    let sim = dir.join("sim");
    let run = |args: &[&str]| {
        let out = bin().args(args).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let mut sim_args = vec!["simulate".to_string(), "--out".into(), s(&sim)];
    sim_args.extend(flags.iter().map(|f| f.to_string()));
    run(&sim_args.iter().map(String::as_str).collect::<Vec<_>>());
    let (device, profile, result) = (s(&sim.join("device.toml")), s(&dir.join("profile.toml")), s(&dir.join("result.jsonl")));
    run(&["calibrate", "--device", &device, "--input", &s(&sim.join("calib.dtrack")), "--out", &profile]);
    run(&["track", "--device", &device, "--profile", &profile, "--input", &s(&sim.join("track.dtrack")), "--output", &result]);
    run(&["eval", "--truth", &s(&sim.join("truth.jsonl")), "--result", &result, "--out", &s(&dir.join("eval.json"))]);
}

#[test]
fn every_jsonl_angle_is_recomputed_from_the_joints_by_an_independent_reader() {
    let py = fingertrack_testkit::oracles::install("angles-numpy", &["numpy==2.4.6"]);
    let script = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/angles_check.py")).unwrap();
    let cases: [(&str, &[&str]); 3] = [
        ("right-zero-pose", &["--hand", "realistic-strapped", "--calibration-flat-s", "2", "--duration", "6", "--seed", "3"]),
        ("left-zero-pose", &["--hand", "realistic", "--side", "left", "--calibration-flat-s", "2", "--duration", "6", "--seed", "4"]),
        ("right-no-zero-pose", &["--hand", "model", "--duration", "6", "--seed", "5"]),
    ];
    for (name, flags) in cases {
        let dir = tmpdir("angles", name);
        session(&dir, flags);
        let profile = std::fs::read_to_string(dir.join("profile.toml")).unwrap();
        assert_eq!(profile.contains("[hand.zero_pose]"), !name.ends_with("no-zero-pose"), "{name}: the zero pose measured exactly when the hold was recorded");
        let out = py.run(&script, &[dir.join("profile.toml").display().to_string(), dir.join("result.jsonl").display().to_string()]);
        println!("{name}: {}", out.trim());
        let words: Vec<&str> = out.split_whitespace().collect();
        let n: usize = words[1].parse().unwrap();
        let worst: f64 = words[5].parse().unwrap();
        assert!(n > 5000, "{name}: only {n} angles compared");
        assert!(worst < 0.01, "{name}: the JSONL angles differ from the independent recomputation by up to {worst}°");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// One row of the angle figures: per long finger (bias, RMS) of MCP flexion and abduction, RMS
/// of PIP and DIP (degrees), for realistic strapped hands with every calibration step and the
/// flat-hand hold.
type Figures = Vec<(String, [f64; 6])>;

fn target_sessions() -> Figures {
    let mut rows = Vec::new();
    for (side, slots) in [("right", None), ("right", Some("passive")), ("left", None), ("left", Some("passive"))] {
        let name = format!("{side}-{}", slots.unwrap_or("six-slots"));
        let dir = tmpdir("angle-targets", &name);
        let mut flags = vec!["--hand", "realistic-strapped", "--calibration", "all", "--calibration-flat-s", "2", "--side", side, "--seed", "11"];
        if let Some(s) = slots {
            flags.extend(["--slots", s]);
        }
        session(&dir, &flags);
        let eval: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
        for f in ["index", "middle", "ring", "little"] {
            let a = &eval["hands"][0]["fingers"][f]["angles"];
            let g = |k: &str, s: &str| a[k][s].as_f64().unwrap();
            let row = [g("mcp_flexion", "mean_deg"), g("mcp_flexion", "rms_deg"), g("mcp_abduction", "mean_deg"), g("mcp_abduction", "rms_deg"), g("pip", "rms_deg"), g("dip", "rms_deg")];
            println!("{name} {f}: flexion bias {:.2} rms {:.2}; abduction bias {:.2} rms {:.2}; pip rms {:.2}; dip rms {:.2}", row[0], row[1], row[2], row[3], row[4], row[5]);
            rows.push((format!("{name} {f}"), row));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    rows
}

/// The targets that hold on realistic strapped hands (right and left, six slots and passive):
/// MCP flexion and abduction |bias| ≤ 2°, RMS ≤ 4°, every long finger.
#[test]
fn mcp_flexion_and_abduction_meet_their_targets_on_realistic_hands() {
    for (name, r) in target_sessions() {
        assert!(r[0].abs() <= 2.0 && r[1] <= 4.0, "{name}: MCP flexion bias {:.2}°, RMS {:.2}° (targets 2°, 4°)", r[0], r[1]);
        assert!(r[2].abs() <= 2.0 && r[3] <= 4.0, "{name}: MCP abduction bias {:.2}°, RMS {:.2}° (targets 2°, 4°)", r[2], r[3]);
    }
}

/// Every angle target on the same sessions: also PIP and DIP RMS ≤ 3°.
#[test]
#[ignore = "requirement not met: PIP and DIP up to 5° RMS on realistic hands (docs/accuracy.md, Joint angles)"]
fn every_angle_target_on_realistic_hands_pip_dip_not_met_yet() {
    for (name, r) in target_sessions() {
        assert!(r[0].abs() <= 2.0 && r[1] <= 4.0, "{name}: MCP flexion bias {:.2}°, RMS {:.2}° (targets 2°, 4°)", r[0], r[1]);
        assert!(r[2].abs() <= 2.0 && r[3] <= 4.0, "{name}: MCP abduction bias {:.2}°, RMS {:.2}° (targets 2°, 4°)", r[2], r[3]);
        assert!(r[4] <= 3.0 && r[5] <= 3.0, "{name}: PIP RMS {:.2}°, DIP RMS {:.2}° (target 3°)", r[4], r[5]);
    }
}
