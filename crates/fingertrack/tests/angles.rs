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
        let worst: f64 = words[5].trim_end_matches(',').parse().unwrap();
        let zero = if name.ends_with("no-zero-pose") { "hand_frame" } else { "flat_hand" };
        assert_eq!(words[8], zero, "{name}: every line's angles_zero");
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
fn every_angle_target_on_realistic_hands_pip_dip_requirement_not_met_yet() {
    for (name, r) in target_sessions() {
        assert!(r[0].abs() <= 2.0 && r[1] <= 4.0, "{name}: MCP flexion bias {:.2}°, RMS {:.2}° (targets 2°, 4°)", r[0], r[1]);
        assert!(r[2].abs() <= 2.0 && r[3] <= 4.0, "{name}: MCP abduction bias {:.2}°, RMS {:.2}° (targets 2°, 4°)", r[2], r[3]);
        assert!(r[4] <= 3.0 && r[5] <= 3.0, "{name}: PIP RMS {:.2}°, DIP RMS {:.2}° (target 3°)", r[4], r[5]);
    }
}

/// One fast-flick session (`fingertrack simulate --hand realistic --routine flick --speed 2`,
/// seed 7) of `side`, with or without the flat-hand hold (and then every calibration step):
/// per long finger the MCP flexion error (result − truth, degrees) of every frame the finger was
/// measured in, the hand lines' `angles_zero` values, `track`'s stderr and the eval report.
struct Flick {
    errors: Vec<(String, Vec<f64>)>,
    zeros: Vec<String>,
    track_stderr: String,
    eval: Value,
    eval_stdout: String,
}

fn flick(test: &str, side: &str, hold: bool) -> Flick {
    let dir = tmpdir("angles-flick", &format!("{test}-{side}-{hold}"));
    let sim = dir.join("sim");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let run = |args: &[String]| {
        let out = bin().args(args).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        out
    };
    let mut args: Vec<String> = ["simulate", "--hand", "realistic", "--routine", "flick", "--speed", "2", "--seed", "7", "--side", side, "--out"].map(String::from).to_vec();
    args.push(s(&sim));
    if hold {
        args.extend(["--calibration-flat-s", "2", "--calibration", "all"].map(String::from));
    }
    run(&args);
    let (device, profile, result) = (s(&sim.join("device.toml")), s(&dir.join("profile.toml")), s(&dir.join("result.jsonl")));
    run(&["calibrate".into(), "--device".into(), device.clone(), "--input".into(), s(&sim.join("calib.dtrack")), "--out".into(), profile.clone()]);
    let track = run(&["track".into(), "--device".into(), device, "--profile".into(), profile, "--input".into(), s(&sim.join("track.dtrack")), "--output".into(), result.clone()]);
    let eval_out = run(&["eval".into(), "--truth".into(), s(&sim.join("truth.jsonl")), "--result".into(), result.clone(), "--out".into(), s(&dir.join("eval.json"))]);
    let lines = |p: &Path| -> Vec<Value> { std::fs::read_to_string(p).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect() };
    let truth: std::collections::HashMap<u64, Value> = lines(&sim.join("truth.jsonl")).into_iter().map(|v| (v["frame"].as_u64().unwrap(), v)).collect();
    let mut errors: Vec<(String, Vec<f64>)> = ["index", "middle", "ring", "little"].iter().map(|f| (f.to_string(), Vec::new())).collect();
    let mut zeros = Vec::new();
    for r in lines(Path::new(&result)) {
        let t = &truth[&r["frame"].as_u64().unwrap()];
        let (rh, th) = (&r["hands"][0], &t["hands"][0]);
        assert_eq!(th["angles_zero"], "flat_hand", "the truth's zero is the simulated flat hand");
        if rh["tracked"] != true {
            continue;
        }
        let z = rh["angles_zero"].as_str().unwrap().to_string();
        if !zeros.contains(&z) {
            zeros.push(z);
        }
        for (f, e) in &mut errors {
            let rf = &rh["fingers"][f.as_str()];
            if rf["state"] == "measured" {
                e.push(rf["angles_deg"]["mcp_flexion"].as_f64().unwrap() - th["fingers"][f.as_str()]["angles_deg"]["mcp_flexion"].as_f64().unwrap());
            }
        }
    }
    let eval = serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    Flick { errors, zeros, track_stderr: String::from_utf8_lossy(&track.stderr).into(), eval, eval_stdout: String::from_utf8_lossy(&eval_out.stdout).into() }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The zero of MCP flexion on a fast flick, right and left. With the flat-hand hold the
/// measured zero pose is the truth's zero: the bias of the measured frames is within the 2°
/// target on every finger (the 34–43° of a zero taken from the hand frame would fail it). Without
/// the hold no zero is measured, and that is never silent: every line says `angles_zero`
/// `hand_frame`, `track` warns and `eval` marks the angles as not comparable; the bias is then
/// the sprawl's flexion (asserted above 10°, so that the test sees the two zeros differ).
#[test]
fn flick_mcp_flexion_has_the_measured_zero_and_says_so_without_one() {
    for side in ["right", "left"] {
        let with = flick("zero", side, true);
        assert_eq!(with.zeros, ["flat_hand"], "{side}: the hold measured the zero");
        assert!(!with.track_stderr.contains("no measured zero pose"), "{side}: {}", with.track_stderr);
        assert_eq!(with.eval["hands"][0]["angles_zero"]["comparable"], true, "{side}");
        for (f, e) in &with.errors {
            println!("{side} flick, zero pose measured, {f}: MCP flexion bias {:.2}° over {} measured frames", mean(e), e.len());
            assert!(e.len() > 100, "{side} {f}: only {} measured frames", e.len());
            assert!(mean(e).abs() <= 2.0, "{side} {f}: MCP flexion bias {:.2}° with a measured zero pose (target 2°)", mean(e));
        }
        let without = flick("zero", side, false);
        assert_eq!(without.zeros, ["hand_frame"], "{side}: every line says the zero was not measured");
        assert!(without.track_stderr.contains("no measured zero pose") && without.track_stderr.contains("hand_frame"), "{side}: track warns: {}", without.track_stderr);
        assert_eq!(without.eval["hands"][0]["angles_zero"]["comparable"], false, "{side}");
        assert!(without.eval_stdout.contains("no measured zero"), "{side}: eval says so: {}", without.eval_stdout);
        for (f, e) in &without.errors {
            println!("{side} flick, no zero pose, {f}: MCP flexion bias {:.2}° over {} measured frames (angles_zero hand_frame)", mean(e), e.len());
            assert!(mean(e) > 10.0, "{side} {f}: {:.2}°", mean(e));
        }
    }
}

/// Every MCP flexion target on the same flicks with the hold and every step, over every frame
/// the result answered (measured and predicted): |bias| ≤ 2°, RMS ≤ 4°.
#[test]
#[ignore = "requirement not met: on a fast flick the ring and little fingers' MCP flexion is up to 3.1° biased and 12.3° RMS off over the predicted frames (docs/accuracy.md, Joint angles)"]
fn flick_mcp_flexion_targets_on_every_answered_frame_requirement_not_met_yet() {
    let mut missed = Vec::new();
    for side in ["right", "left"] {
        let with = flick("targets", side, true);
        for f in ["index", "middle", "ring", "little"] {
            let a = &with.eval["hands"][0]["fingers"][f]["angles"]["mcp_flexion"];
            let (bias, rms) = (a["mean_deg"].as_f64().unwrap(), a["rms_deg"].as_f64().unwrap());
            println!("{side} flick {f}: MCP flexion bias {bias:.2}°, RMS {rms:.2}° over every answered frame");
            if !(bias.abs() <= 2.0 && rms <= 4.0) {
                missed.push(format!("{side} {f}: MCP flexion bias {bias:.2}°, RMS {rms:.2}°"));
            }
        }
    }
    assert!(missed.is_empty(), "targets 2°, 4° missed: {}", missed.join("; "));
}
