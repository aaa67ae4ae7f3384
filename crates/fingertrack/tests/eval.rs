//! `fingertrack eval` from the command line: simulate → calibrate → track → eval on the defaults,
//! the report's files, bad input, the figures and the suite.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fingertrack"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-eval-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("runs")
}

fn ok(o: &Output, what: &str) {
    assert!(o.status.success(), "{what} failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// Every `href="…"` and `src="…"` of a page names a non-empty file beside it, and the page holds
/// no http(s) URL (it must open without a network).
fn check_page(dir: &Path, page: &str) -> usize {
    let html = std::fs::read_to_string(dir.join(page)).unwrap();
    assert!(!html.contains("http://") && !html.contains("https://"), "{page} refers to the network");
    let mut refs = 0;
    for attr in ["href=\"", "src=\""] {
        for piece in html.split(attr).skip(1) {
            let target = &piece[..piece.find('"').unwrap()];
            let len = dir.join(target).metadata().map(|m| m.len()).unwrap_or(0);
            assert!(len > 0, "{page} refers to {target}, which is missing or empty");
            refs += 1;
        }
    }
    refs
}

fn pipeline(d: &Path) {
    ok(&run(bin().args(["simulate", "--out"]).arg(d).args(["--seed", "5", "--duration", "6"])), "simulate");
    ok(&run(bin().args(["calibrate", "--device"]).arg(d.join("device.toml")).arg("--input").arg(d.join("calib.dtrack")).arg("--out").arg(d.join("profile.toml"))), "calibrate");
    ok(
        &run(bin()
            .args(["track", "--device"])
            .arg(d.join("device.toml"))
            .arg("--profile")
            .arg(d.join("profile.toml"))
            .arg("--input")
            .arg(d.join("track.dtrack"))
            .arg("--output")
            .arg(d.join("result.jsonl"))),
        "track",
    );
}

/// simulate → calibrate → track → eval on the defaults (6 s, one marker per slot, noise
/// 0.25 mm): every frame matched, the figures in eval.json agree with the printed table and
/// with what the tracker is known to reach (README: 1.69 mm RMS long fingers with 6 slots),
/// and the report's page refers only to files that exist.
#[test]
fn simulate_calibrate_track_eval_on_defaults() {
    let d = tmpdir("pipeline");
    pipeline(&d);
    let report = d.join("report");
    let o = run(bin().args(["eval", "--truth"]).arg(d.join("truth.jsonl")).arg("--result").arg(d.join("result.jsonl")).arg("--report").arg(&report));
    ok(&o, "eval");
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("frames: 360 truth, 360 result, 360 matched, 0 missing, 0 extra"), "{table}");
    // eval.json goes into the report directory by default.
    let v: Value = serde_json::from_str(&std::fs::read_to_string(report.join("eval.json")).unwrap()).unwrap();
    assert_eq!(v["schema"], "fingertrack-eval/1");
    assert_eq!(v["frames"]["matched"], 360);
    assert_eq!(v["inputs"]["truth"]["rejected"], 0);
    let s = &v["summary"];
    let long = s["long_joints"]["rms_mm"].as_f64().unwrap();
    let thumb = s["thumb_joints"]["rms_mm"].as_f64().unwrap();
    assert!(long > 0.3 && long < 3.0, "long-finger joints {long} mm RMS");
    assert!(thumb > 0.1 && thumb < 2.0, "thumb joints {thumb} mm RMS");
    assert!(s["coverage"].as_f64().unwrap() > 0.97);
    assert_eq!(s["identification_errors"], 0);
    let index = &v["hands"][0]["fingers"]["index"];
    let tip = &index["joints"]["tip"];
    assert!(tip["rms_mm"].as_f64().unwrap() <= tip["p95_mm"].as_f64().unwrap().max(tip["max_mm"].as_f64().unwrap()));
    assert!(tip["p95_mm"].as_f64().unwrap() <= tip["max_mm"].as_f64().unwrap());
    assert!(index["angles"]["dip"]["rms_deg"].as_f64().is_some());
    assert_eq!(index["coverage"]["truth"], 360);
    // The printed summary carries the same long-finger figure.
    assert!(table.contains(&format!("long-finger joints {long:.2} mm RMS")), "{table}");
    // The report: a page with inline plots and links to each plot's own file.
    let refs = check_page(&report, "index.html");
    assert!(refs >= 3, "{refs} files referenced");
    for f in ["error_over_time_0.svg", "error_distribution_0.svg", "error_vs_flexion_0.svg"] {
        let svg = std::fs::read_to_string(report.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{f}");
    }

    // The same result compared with itself: identical figures side by side; --out elsewhere.
    let out = d.join("self.json");
    let o = run(bin()
        .args(["eval", "--truth"])
        .arg(d.join("truth.jsonl"))
        .arg("--result")
        .arg(d.join("result.jsonl"))
        .arg("--out")
        .arg(&out)
        .arg("--compare")
        .arg(format!("again={}", d.join("result.jsonl").display())));
    ok(&o, "eval --compare");
    let w: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(w["compare"]["again"]["summary"], w["summary"]);
    // The truth against itself: no error at all.
    let o = run(bin().args(["eval", "--truth"]).arg(d.join("truth.jsonl")).arg("--result").arg(d.join("truth.jsonl")).arg("--out").arg(d.join("t.json")));
    ok(&o, "eval truth vs truth");
    let t: Value = serde_json::from_str(&std::fs::read_to_string(d.join("t.json")).unwrap()).unwrap();
    assert_eq!(t["summary"]["tips"]["max_mm"], 0.0);
    assert_eq!(t["summary"]["coverage"], 1.0);
    let _ = std::fs::remove_dir_all(&d);
}

/// Bad lines are reported and counted, the rest is judged; unusable arguments and files end
/// with a one-line reason and a non-zero status.
#[test]
fn bad_input_is_reported_and_counted() {
    let d = tmpdir("bad");
    let good = r#"{"frame":1,"hands":[{"name":"right","side":"right","tracked":true,"fingers":{"index":{"state":"measured","joints":{"mcp":[0,0,0],"pip":[40,0,0],"dip":[65,0,0],"tip":[85,0,0]}}}}]}"#;
    std::fs::write(d.join("truth.jsonl"), format!("{good}\n")).unwrap();
    std::fs::write(d.join("result.jsonl"), format!("garbage\n{}\n", good.replace("[85,0,0]", "[85,0,1]"))).unwrap();
    let o = run(bin().args(["eval", "--truth"]).arg(d.join("truth.jsonl")).arg("--result").arg(d.join("result.jsonl")).arg("--out").arg(d.join("e.json")));
    ok(&o, "eval with a bad line");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1 of 2 lines rejected") && err.contains("line 1: not JSON"), "{err}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(d.join("e.json")).unwrap()).unwrap();
    assert_eq!(v["inputs"]["result"]["rejected"], 1);
    assert_eq!(v["hands"][0]["fingers"]["index"]["joints"]["tip"]["max_mm"], 1.0);

    for (args, expect) in [
        (vec!["eval", "--truth", "/nonexistent/t.jsonl", "--result", "/nonexistent/r.jsonl"], "cannot read truth"),
        (vec!["eval", "--truth", d.join("result.jsonl").to_str().unwrap(), "--result", d.join("truth.jsonl").to_str().unwrap(), "--compare", "nofile"], "expected NAME=FILE"),
    ] {
        let o = run(bin().args(&args));
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(expect), "{args:?}: {e}");
    }
    // A file of nothing usable.
    std::fs::write(d.join("empty.jsonl"), "nonsense\n").unwrap();
    let o = run(bin().args(["eval", "--truth"]).arg(d.join("empty.jsonl")).arg("--result").arg(d.join("result.jsonl")));
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("no usable frames"));
    // Without --truth clap refuses.
    assert!(!run(bin().args(["eval", "--result", "x.jsonl"])).status.success());
    let _ = std::fs::remove_dir_all(&d);
}

/// `eval figures`: the paper's three figures as SVG and a page that shows them.
#[test]
fn figures_are_written() {
    let d = tmpdir("figures");
    ok(&run(bin().args(["eval", "figures", "--out"]).arg(&d)), "eval figures");
    for f in ["fig3_coupling.svg", "fig3_angles.svg", "fig5_placements.svg", "fig6_side.svg", "fig6_top.svg"] {
        assert!(d.join(f).metadata().unwrap().len() > 1000, "{f}");
    }
    assert_eq!(check_page(&d, "index.html"), 5);
    let page = std::fs::read_to_string(d.join("index.html")).unwrap();
    assert!(page.contains("(a) on the nail: the distance first grows"), "the nail placement's ambiguity is stated");
    let _ = std::fs::remove_dir_all(&d);
}

/// `eval suite`: everything in one directory, the report complete (glove, budget, figures), on
/// realistic hands by default.
#[test]
fn the_suite_writes_a_complete_report() {
    let d = tmpdir("suite");
    let o = run(bin().args(["eval", "suite", "--out"]).arg(&d).args(["--duration", "4", "--budget-seeds", "1"]));
    ok(&o, "eval suite");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("data glove (simulated)") && out.contains("error budget") && out.contains("marker_noise"), "{out}");
    for f in ["result.jsonl", "glove.jsonl", "profile.toml", "eval.json", "sim/truth.jsonl", "sim/device.toml"] {
        assert!(d.join(f).metadata().unwrap().len() > 0, "{f}");
    }
    let refs = check_page(&d, "index.html");
    assert_eq!(refs, 10, "2 comparison, 3 evaluation and 5 paper figures");
    let page = std::fs::read_to_string(d.join("index.html")).unwrap();
    for section in ["Comparison", "The data glove", "Error budget", "Figure 6a"] {
        assert!(page.contains(section), "{section} missing");
    }
    let v: Value = serde_json::from_str(&std::fs::read_to_string(d.join("eval.json")).unwrap()).unwrap();
    let glove = v["compare"]["data glove (simulated)"]["summary"]["tips"]["rms_mm"].as_f64().unwrap();
    let ours = v["summary"]["tips"]["rms_mm"].as_f64().unwrap();
    // The paper's claim: the optical method's tips are better than a glove's.
    assert!(glove > 2.0 * ours, "glove {glove} mm vs fingertrack {ours} mm");
    // Realistic hands by default, and the report says so.
    assert!(out.contains("simulated hand: realistic hand"), "{out}");
    assert_eq!(v["simulated_hand"]["kind"], "realistic");
    assert_eq!(v["simulated_hand"]["realism"]["planes"], true);
    assert!(page.contains("realistic hand"), "the report names the hand");
    // The budget on realistic hands: each deviation removed in turn, written to budget.json.
    let b: Value = serde_json::from_str(&std::fs::read_to_string(d.join("budget.json")).unwrap()).unwrap();
    let names: Vec<&str> = b["rows"].as_array().unwrap().iter().map(|r| r["row"].as_str().unwrap()).collect();
    assert_eq!(names[..6], ["baseline", "hand_lengths", "hand_coupling", "hand_planes", "hand_thumb", "model_hand"]);
    assert_eq!(b["seeds"], serde_json::json!([1]));
    // The model hand is tracked better than the realistic one: the deviations cost millimetres.
    let model_cost = b["rows"][5]["cost"]["long joints mm"]["mean"].as_f64().unwrap();
    assert!(model_cost > 0.5, "the model hand's long joints are only {model_cost} mm better");
    let _ = std::fs::remove_dir_all(&d);
}

/// `eval suite --hand model`: the model-conforming hand and its budget rows; a bad `--hand` is
/// refused with its reason.
#[test]
fn the_suite_runs_on_model_hands_on_request() {
    let d = tmpdir("suite-model");
    let o = run(bin().args(["eval", "suite", "--out"]).arg(&d).args(["--duration", "2", "--budget-seeds", "1", "--hand", "model"]));
    ok(&o, "eval suite --hand model");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("simulated hand: model-conforming hand"), "{out}");
    assert!(!out.contains("hand_coupling") && out.contains("\ncoupling"), "{out}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(d.join("eval.json")).unwrap()).unwrap();
    assert_eq!(v["simulated_hand"]["kind"], "model");
    let o = run(bin().args(["eval", "suite", "--out"]).arg(&d).args(["--hand", "robot"]));
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--hand \"robot\": expected \"model\" or \"realistic\""), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&d);
}
