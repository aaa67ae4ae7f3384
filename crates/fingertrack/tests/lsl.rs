//! `--output lsl:NAME` checked by a real consumer: a pylsl inlet (pylsl 1.18.6 from PyPI, whose
//! wheel also ships the liblsl that fingertrack loads; installed by the test, fingertrack-testkit)
//! resolves the demo's stream, reads its description and pulls its samples
//! (`tests/lsl_inlet.py`); they must equal the demo's JSON Lines and their time stamps the
//! documented mapping of the DTrack frame times.


use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-lsl-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn pylsl() -> fingertrack_testkit::oracles::Oracles {
    fingertrack_testkit::oracles::install("lsl", &["pylsl==1.18.6"])
}

/// The channel labels, units and types the stream must announce, written out from the
/// documented layout (docs/lsl.md).
fn expected_channels() -> Vec<(String, &'static str, &'static str)> {
    let mut v = vec![("hand_tracked".to_string(), "Tracked", "boolean")];
    let fingers: [(&str, [&str; 4], &[&str]); 5] = [
        ("thumb", ["cmc", "mcp", "ip", "tip"], &["mcp", "ip"]),
        ("index", ["mcp", "pip", "dip", "tip"], &["mcp_flexion", "mcp_abduction", "pip", "dip"]),
        ("middle", ["mcp", "pip", "dip", "tip"], &["mcp_flexion", "mcp_abduction", "pip", "dip"]),
        ("ring", ["mcp", "pip", "dip", "tip"], &["mcp_flexion", "mcp_abduction", "pip", "dip"]),
        ("little", ["mcp", "pip", "dip", "tip"], &["mcp_flexion", "mcp_abduction", "pip", "dip"]),
    ];
    for (f, joints, angles) in fingers {
        for j in joints {
            for (a, t) in [("x", "PositionX"), ("y", "PositionY"), ("z", "PositionZ")] {
                v.push((format!("{f}_{j}_{a}"), t, "millimeters"));
            }
        }
        for a in angles {
            v.push((format!("{f}_{a}_deg"), "Angle", "degrees"));
        }
        v.push((format!("{f}_confidence"), "Confidence", "normalized"));
        v.push((format!("{f}_state"), "State", "code"));
    }
    v
}

/// A JSONL line's value for a channel label (None: NaN expected).
fn expected_value(line: &Value, label: &str) -> Option<f64> {
    let hand = &line["hands"][0];
    let tracked = hand["tracked"].as_bool().unwrap();
    if label == "hand_tracked" {
        return Some(if tracked { 1.0 } else { 0.0 });
    }
    let (finger, rest) = label.split_once('_').unwrap();
    let f = &hand["fingers"][finger];
    match rest {
        "confidence" => Some(if tracked { f["confidence"].as_f64().unwrap() } else { 0.0 }),
        "state" => Some(match f["state"].as_str() {
            Some("measured") if tracked => 2.0,
            Some("predicted") if tracked => 1.0,
            _ => 0.0,
        }),
        _ if !tracked || f.get("joints").is_none() => None,
        r => match r.strip_suffix("_deg") {
            Some(angle) => f["angles_deg"][angle].as_f64(),
            None => {
                let (joint, axis) = r.rsplit_once('_').unwrap();
                f["joints"][joint][["x", "y", "z"].iter().position(|a| *a == axis).unwrap()].as_f64()
            }
        },
    }
}

#[test]
fn a_pylsl_inlet_receives_the_demos_stream_with_its_values_and_time_stamps() {
    let py = pylsl();
    let dir = temp_dir("demo");
    let name = format!("ft-test-{}", std::process::id());
    let stream = format!("{name}-right");
    let inlet = py.command()
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/lsl_inlet.py"))
        .args([&stream, "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // liblsl found the way a user gets it: pylsl installed, found through python3.
    let demo = Command::new(env!("CARGO_BIN_EXE_fingertrack"))
        .env("PYTHONPATH", &py.site)
        .env_remove("FINGERTRACK_LIBLSL")
        .env_remove("PYLSL_LIB")
        .args(["demo", "--duration", "4", "--no-viewer", "--out"])
        .arg(&dir)
        .args(["--output", &format!("lsl:{name}")])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&demo.stderr).into_owned();
    let received = inlet.wait_with_output().unwrap();
    assert!(demo.status.success(), "demo failed: {said}");
    let out = String::from_utf8_lossy(&received.stdout);
    assert!(received.status.success(), "the pylsl inlet failed: {out}\n{}", String::from_utf8_lossy(&received.stderr));
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert!(said.contains(&format!("stream \"{stream}\" (MoCap, 89 float32 channels, 60 Hz)")), "{said}");

    // The stream's info and description.
    assert_eq!(v["name"], stream.as_str());
    assert_eq!(v["type"], "MoCap");
    assert_eq!(v["channel_count"], 89);
    assert_eq!(v["nominal_srate"], 60.0, "the demo's frame rate");
    assert_eq!(v["channel_format"], 1, "cf_float32");
    assert_eq!(v["source_id"], format!("fingertrack:{name}:right").as_str());
    assert_eq!(v["hand"]["side"], "right");
    assert_eq!(v["hand"]["fingers"], "thumb index middle ring little");
    let channels = v["channels"].as_array().unwrap();
    let expected = expected_channels();
    assert_eq!(channels.len(), expected.len());
    for (c, (label, kind, unit)) in channels.iter().zip(&expected) {
        assert_eq!((c["label"].as_str(), c["type"].as_str(), c["unit"].as_str(), c["object"].as_str()), (Some(label.as_str()), Some(*kind), Some(*unit), Some("right")));
        if *kind == "PositionX" {
            assert_eq!(c["marker"].as_str(), label.strip_suffix("_x"));
        }
    }

    // The samples against the JSON Lines the demo wrote.
    let lines: Vec<Value> = std::fs::read_to_string(dir.join("result.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let offset: f64 = said
        .lines()
        .find_map(|l| l.split("clock offset ").nth(1))
        .and_then(|r| r.split(" s,").next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no clock offset in the summary: {said}"));
    let samples = v["samples"].as_array().unwrap();
    assert!(samples.len() * 2 >= lines.len(), "the inlet got {} of {} samples", samples.len(), lines.len());
    let mut matched = Vec::new();
    let (mut compared, mut worst) = (0usize, 0.0f64);
    let (mut worst_ts, mut worst_latency, mut earliest) = (0.0f64, f64::MIN, f64::MAX);
    for s in samples {
        let s = s.as_array().unwrap();
        let (stamp, received_at) = (s[0].as_f64().unwrap(), s[1].as_f64().unwrap());
        // ts + offset = stamp: find the line.
        let (i, line) = lines
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1["ts"].as_f64().unwrap() + offset - stamp).abs().total_cmp(&(b.1["ts"].as_f64().unwrap() + offset - stamp).abs()))
            .unwrap();
        worst_ts = worst_ts.max((line["ts"].as_f64().unwrap() + offset - stamp).abs());
        worst_latency = worst_latency.max(received_at - stamp);
        earliest = earliest.min(received_at - stamp);
        matched.push(i);
        for (k, (label, ..)) in expected.iter().enumerate() {
            let got = s[2 + k].as_f64();
            let want = expected_value(line, label);
            compared += 1;
            match (got, want) {
                (None, None) => {}
                (Some(g), Some(w)) => {
                    // The JSONL rounds to 3 decimals, LSL carries float32 of the double.
                    let e = (g - w).abs();
                    worst = worst.max(e);
                    assert!(e <= 0.0005 + w.abs() * 1.2e-7, "line {i} {label}: LSL {g}, JSONL {w}");
                }
                _ => panic!("line {i} {label}: LSL {got:?}, JSONL {want:?}"),
            }
        }
    }
    eprintln!(
        "pylsl: {} of {} samples, {compared} values, largest difference {worst:.6} (JSONL's 3 decimals), stamps within {worst_ts:.2e} s of ts + offset, receipt − stamp {earliest:.6} to {worst_latency:.6} s",
        samples.len(),
        lines.len()
    );
    assert!(matched.windows(2).all(|w| w[1] == w[0] + 1), "once connected, every frame arrives, in order: {matched:?}");
    assert_eq!(*matched.last().unwrap(), lines.len() - 1, "the last frame arrives");
    // The stamps are ts + offset exactly (to the 6 decimals of ts and of the printed offset) …
    assert!(worst_ts < 2e-6, "stamps vs ts + offset: {worst_ts}");
    // … and the offset puts them at the moment the frames were pushed: the stated mapping error
    // (the first frame's push delay and pacing jitter) is below 50 ms, receipt follows within 250 ms.
    assert!(earliest > -0.05 && worst_latency < 0.25, "receipt − stamp {earliest} to {worst_latency} s");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_liblsl_the_output_is_refused_with_how_to_get_it() {
    let dir = temp_dir("missing");
    let o = Command::new(env!("CARGO_BIN_EXE_fingertrack"))
        .env("FINGERTRACK_LIBLSL", dir.join("no-liblsl.so"))
        .env("FINGERTRACK_PYTHON", dir.join("no-python"))
        .env("LD_LIBRARY_PATH", &dir)
        .env_remove("PYLSL_LIB")
        .args(["demo", "--fast", "--duration", "1", "--output", "lsl:x"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{said}");
    assert!(said.contains("needs liblsl") && said.contains("no-liblsl.so ($FINGERTRACK_LIBLSL)") && said.contains("pip install pylsl"), "{said}");
    assert!(!said.contains("panicked"), "{said}");

    // A file that is not liblsl is named as such.
    let fake = dir.join("fake.so");
    std::fs::write(&fake, b"not a library").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_fingertrack"))
        .env("FINGERTRACK_LIBLSL", &fake)
        .env("FINGERTRACK_PYTHON", dir.join("no-python"))
        .env_remove("PYLSL_LIB")
        .env("LD_LIBRARY_PATH", &dir)
        .args(["demo", "--fast", "--duration", "1", "--output", "lsl:x"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && said.contains("fake.so ($FINGERTRACK_LIBLSL)"), "{said}");
    let o = Command::new(env!("CARGO_BIN_EXE_fingertrack")).args(["demo", "--fast", "--duration", "1", "--output", "lsl:"]).output().unwrap();
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && said.contains("needs a stream name"), "{said}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// docs/lsl.md's example as written: its recorder script, then the demo command it shows.
#[test]
fn the_docs_example_records_the_demo() {
    let py = pylsl();
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/lsl.md")).unwrap();
    let script = doc.split("```python\n").nth(1).and_then(|s| s.split("```").next()).unwrap();
    let command = doc.lines().find(|l| l.starts_with("cargo run --release -- demo")).unwrap();
    let args: Vec<&str> = command.trim_start_matches("cargo run --release -- ").split_whitespace().collect();
    let dir = temp_dir("docs");
    std::fs::write(dir.join("record_lsl.py"), script).unwrap();
    let recorder = py.command().arg("record_lsl.py").current_dir(&dir).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let demo = Command::new(env!("CARGO_BIN_EXE_fingertrack")).env("PYTHONPATH", &py.site).args(&args).output().unwrap();
    assert!(demo.status.success(), "{}", String::from_utf8_lossy(&demo.stderr));
    let out = recorder.wait_with_output().unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(said.contains("recording fingertrack-right 89 channels at 60.0 Hz"), "{said}");
    let samples: usize = said.lines().find_map(|l| l.split(" samples;").next().filter(|_| l.contains(" samples;"))).and_then(|n| n.parse().ok()).unwrap();
    assert!(samples > 300 && samples <= 600, "{said}");
    let csv = std::fs::read_to_string(dir.join("hand.csv")).unwrap();
    assert_eq!(csv.lines().count(), samples + 1);
    assert!(csv.starts_with("lsl_time,hand_tracked,thumb_cmc_x,"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `track` announces the device file's `frame_rate_hz` as the nominal rate (irregular without
/// it), and `FINGERTRACK_LIBLSL` names the library.
#[test]
fn track_announces_the_device_files_frame_rate() {
    use fingertrack::run::calibrate_frames;
    use fingertrack_core::device::DeviceConfig;
    let py = pylsl();
    let liblsl = py.site.join("pylsl/lib/liblsl.so");
    assert!(liblsl.exists(), "pylsl's wheel ships {}", liblsl.display());
    let dir = temp_dir("track");
    let s = fingertrack_sim::Scenario { seed: 4, tracking_s: 1.0, ..fingertrack_sim::Scenario::default() };
    let sim = fingertrack_sim::simulate(&s);
    fingertrack_sim::write_files(&sim, &dir).unwrap();
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    std::fs::write(dir.join("profile.toml"), calibrate_frames(&device, &sim.calibration).unwrap().to_toml_string()).unwrap();
    std::fs::write(dir.join("rated.toml"), format!("frame_rate_hz = 120.0\n{}", sim.device_toml)).unwrap();
    for (device_file, announced) in [("rated.toml", "120 Hz"), ("device.toml", "irregular rate: no frame_rate_hz in the device file")] {
        let o = Command::new(env!("CARGO_BIN_EXE_fingertrack"))
            .env("FINGERTRACK_LIBLSL", &liblsl)
            .current_dir(&dir)
            .args(["track", "--device", device_file, "--profile", "profile.toml", "--input", "track.dtrack"])
            .args(["--output", &format!("lsl:ft-track-{}", std::process::id())])
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{said}");
        assert!(said.contains(&format!("(MoCap, 89 float32 channels, {announced}) via liblsl 1.18 ({})", liblsl.display())), "{said}");
        assert!(said.contains(&format!("{} samples to each of 1 stream(s)", sim.tracking.len())), "{said}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
