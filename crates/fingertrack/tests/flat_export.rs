//! `fingertrack export csv` and `export c3d`, read back by readers we did not write: pandas
//! (CSV, wide and long), the `c3d` package (0.6.0) and ezc3d (C3D), driven by
//! `tests/flat_check.py`, which compares every value with the result JSON Lines. The oracles are
//! installed by the test itself (pinned, fingertrack-testkit).


#[path = "support/tracked_take.rs"]
mod tracked_take;

use fingertrack::run::parse_slots;
use fingertrack_core::output::FrameResult;
use fingertrack_core::tracker::TrackerSettings;
use fingertrack_core::{Finger, Side};
use fingertrack_sim::Scenario;
use glam::DVec3;
use std::path::{Path, PathBuf};
use std::process::Command;

const PINS: &[&str] = &["numpy==2.4.6", "pandas==3.1.2", "c3d==0.6.0", "ezc3d==1.7.2"];

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-flat-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fingertrack"))
}

/// A tracked right hand at 120 Hz and a second hand "left, 2" (a comma in its name, joints moved
/// by 200 mm), with gaps: the right index without joints in frames 40..50, the right hand not
/// tracked in frame 100, the left hand not tracked in frames 0..10. Writes result.jsonl.
fn two_hand_take(dir: &Path) -> Vec<FrameResult> {
    let s = Scenario { seed: 19, tracking_s: 1.5, rate_hz: 120.0, slots: parse_slots("thumb_tip,index,ring;thumb_nail,middle,little").unwrap(), ..Scenario::default() };
    let settings = TrackerSettings { frame_rate_hz: 120.0, ..TrackerSettings::default() };
    tracked_take::tracked_take(dir, &s, settings, |i, r| {
        if (40..50).contains(&i) {
            r.hands[0].fingers.iter_mut().filter(|f| f.finger == Finger::Index).for_each(|f| f.has_joints = false);
        }
        let mut left = r.hands[0].clone();
        left.name = "left, 2".into();
        left.side = Side::Left;
        left.id = 1;
        left.tracked = i >= 10;
        left.fingers.retain(|f| f.finger != Finger::Ring);
        for f in &mut left.fingers {
            f.joints.iter_mut().for_each(|j| *j += DVec3::new(200.0, 0.0, 0.0));
        }
        r.hands.push(left);
        if i == 100 {
            r.hands[0].tracked = false;
        }
    })
    .1
}

fn run_ok(args: &[&str]) -> String {
    let o = bin().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "fingertrack {args:?} failed: {stderr}");
    stderr
}

#[test]
fn csv_and_c3d_read_back_by_pandas_c3d_and_ezc3d_equal_the_jsonl() {
    let dir = temp_dir("roundtrip");
    let results = two_hand_take(&dir);
    let input = dir.join("result.jsonl");
    let (wide, long, c3d) = (dir.join("wide.csv"), dir.join("long.csv"), dir.join("hands.c3d"));
    let p = |p: &Path| p.to_str().unwrap().to_string();
    run_ok(&["export", "csv", "--input", &p(&input), "--out", &p(&wide)]);
    run_ok(&["export", "csv", "--long", "--input", &p(&input), "--out", &p(&long)]);
    let said = run_ok(&["export", "c3d", "--input", &p(&input), "--out", &p(&dir.join("inferred.c3d"))]);
    assert!(said.contains("at 120.000"), "the rate comes from the time stamps (rounded to microseconds): {said}");
    run_ok(&["export", "c3d", "--input", &p(&input), "--out", &p(&c3d), "--rate", "120"]);

    // Counts expected from the results themselves (not from the files).
    let hand_rows: usize = results.iter().map(|r| r.hands.len()).sum();
    let value_rows: usize = results
        .iter()
        .flat_map(|r| r.hands.iter().filter(|h| h.tracked))
        .flat_map(|h| h.fingers.iter().filter(|f| f.has_joints))
        .map(|f| 12 + if f.finger == Finger::Thumb { 2 } else { 4 })
        .sum();
    let points = 5 * 4 + 4 * 4;

    let oracles = fingertrack_testkit::oracles::install("flat-export", PINS);
    let o = oracles.command()
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/flat_check.py"))
        .args([&input, &wide, &long, &c3d])
        .arg("120")
        .arg("ezc3d")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "flat_check.py failed: {out}\n{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    eprintln!("{v}");
    let w = &v["wide"];
    assert_eq!(w["rows"].as_u64(), Some(hand_rows as u64), "pandas: one row per frame and hand");
    let columns = 5 + (2 + 12 + 2) + 4 * (2 + 12 + 4);
    assert_eq!(w["values"].as_u64(), Some((hand_rows * columns) as u64), "every cell compared");
    assert_eq!(w["mismatch_count"].as_u64(), Some(0), "pandas, wide: {w}");
    let l = &v["long"];
    assert_eq!(l["value_rows"].as_u64(), Some(value_rows as u64), "pandas, long: one row per value");
    assert_eq!(l["expected_value_rows"].as_u64(), Some(value_rows as u64));
    assert_eq!(l["mismatch_count"].as_u64(), Some(0), "pandas, long: {l}");
    for reader in ["c3d", "ezc3d"] {
        let c = &v[reader];
        assert_eq!(c["labels_equal"], true, "{reader}: {c}");
        assert_eq!(c["points"].as_u64(), Some(points), "{reader}");
        assert_eq!(c["frames"].as_u64(), Some(results.len() as u64), "{reader}");
        assert_eq!(c["rate_equal"], true, "{reader}: {c}");
        assert_eq!(c["units"], "mm", "{reader}");
        assert_eq!(c["values"].as_u64(), Some(results.len() as u64 * points), "{reader}");
        assert_eq!(c["mismatch_count"].as_u64(), Some(0), "{reader}: every point equals the JSONL's as float32: {c}");
        assert!(c["max_abs_error_mm"].as_f64().unwrap() < 1e-3, "{reader}: {c}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unreadable_lines_are_counted_and_bad_arguments_refused() {
    let dir = temp_dir("bad");
    let input = dir.join("result.jsonl");
    let good = r#"{"frame":1,"ts":0.010000,"hands":[{"name":"right","side":"right","tracked":true,"fingers":{"index":{"state":"measured","confidence":1.000,"joints":{"mcp":[1,2,3],"pip":[4,5,6],"dip":[7,8,9],"tip":[10,11,12]},"angles_deg":{"mcp_flexion":1,"mcp_abduction":2,"pip":3,"dip":4},"lengths_mm":{}}}}]}"#;
    let text = format!("{good}\nnot json\n\n{}\n{}\n", good.replace("\"frame\":1,\"ts\":0.010000", "\"frame\":2,\"ts\":0.020000"), good.replace("[4,5,6]", "[4,5]"));
    std::fs::write(&input, text).unwrap();
    let p = |p: &Path| p.to_str().unwrap().to_string();
    let csv = dir.join("out.csv");
    let said = run_ok(&["export", "csv", "--input", &p(&input), "--out", &p(&csv)]);
    assert!(said.contains("line 2") && said.contains("line 5") && said.contains("2 unreadable lines"), "{said}");
    let table = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(table.lines().count(), 3, "header and the two readable lines: {table}");
    assert!(table.lines().nth(1).unwrap().starts_with("1,0.01,right,right,true,measured,1,1,2,3,4,5,6,7,8,9,10,11,12,1,2,3,4"), "{table}");

    // C3D: the unreadable lines stay frames (without valid points), so the time axis holds.
    let c3d = dir.join("out.c3d");
    let said = run_ok(&["export", "c3d", "--input", &p(&input), "--out", &p(&c3d)]);
    assert!(said.contains("4 frames") && said.contains("2 unreadable lines"), "{said}");
    let mut reader = fingertrack_import::C3dReader::new(std::fs::File::open(&c3d).unwrap()).unwrap();
    assert_eq!(reader.info().labels, ["right_index_mcp", "right_index_pip", "right_index_dip", "right_index_tip"]);
    assert_eq!(reader.info().rate_hz, 100.0);
    let mut frame = fingertrack_import::TakeFrame::default();
    let mut seen = Vec::new();
    use fingertrack_import::TakeReader;
    while reader.read_frame(&mut frame).unwrap() {
        seen.push(frame.positions[1]);
    }
    assert_eq!(seen, [Some(DVec3::new(4.0, 5.0, 6.0)), None, Some(DVec3::new(4.0, 5.0, 6.0)), None]);

    // Refusals, each with its reason; the input is never overwritten.
    for (args, says) in [
        (vec!["export", "csv", "--input", &p(&input), "--out", &p(&input)], "is the input file"),
        (vec!["export", "c3d", "--input", &p(&input), "--out", &p(&dir.join("x.c3d")), "--rate", "0"], "--rate"),
        (vec!["export", "csv", "--input", &p(&dir.join("missing.jsonl")), "--out", &p(&csv)], "cannot read"),
    ] {
        let o = bin().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && stderr.contains(says), "{args:?}: {stderr}");
    }
    std::fs::write(dir.join("none.jsonl"), "garbage\n").unwrap();
    let o = bin().args(["export", "c3d", "--input", &p(&dir.join("none.jsonl")), "--out", &p(&dir.join("y.c3d"))]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("no readable result lines"));
    let o = bin().args(["export", "c3d", "--input", &p(&input.with_file_name("nots.jsonl")), "--out", &p(&dir.join("y.c3d"))]).output();
    assert!(!o.unwrap().status.success());
    assert!(std::fs::read_to_string(&input).unwrap().starts_with(good), "the input is untouched");
    let _ = std::fs::remove_dir_all(&dir);
}
