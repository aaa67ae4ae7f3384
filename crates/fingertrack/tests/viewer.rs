//! The viewer in a real browser: Debian's chromium, headless, driven by playwright-core from npm
//! (`tests/browser`, installed by `npm ci`; `.ci/run` installs both). The page connects, receives
//! N frames, the joint positions it draws equal the JSONL's, and the canvas is not blank; a
//! screenshot goes to `target/viewer.png` (and to `docs/viewer.png` with
//! `FINGERTRACK_UPDATE_SCREENSHOT=1`).
//!
//! Required when `FINGERTRACK_BROWSER_TEST=1` (CI); elsewhere skipped with a message when
//! chromium, node or the npm packages are missing.

use fingertrack::run::calibrate_frames;
use fingertrack::sink::{Delivery, SinkSpec, Sinks};
use fingertrack::viewer::ViewerConfig;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::write_jsonl;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn browser_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/browser")
}

fn chromium() -> PathBuf {
    std::env::var_os("FINGERTRACK_CHROMIUM").map(PathBuf::from).unwrap_or_else(|| "/usr/bin/chromium".into())
}

/// What is missing to run the browser test, if anything.
fn missing() -> Vec<String> {
    let mut m = Vec::new();
    if !chromium().exists() {
        m.push(format!("{} (apt-get install chromium)", chromium().display()));
    }
    if Command::new("node").arg("--version").output().map(|o| !o.status.success()).unwrap_or(true) {
        m.push("node".into());
    }
    if !browser_dir().join("node_modules/playwright-core").exists() {
        m.push(format!("{}/node_modules/playwright-core (npm ci there)", browser_dir().display()));
    }
    m
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"))
}

#[test]
fn the_page_draws_what_the_jsonl_says() {
    let missing = missing();
    if !missing.is_empty() {
        let required = std::env::var("FINGERTRACK_BROWSER_TEST").is_ok_and(|v| v == "1");
        assert!(!required, "FINGERTRACK_BROWSER_TEST=1 but the browser test cannot run; missing: {}", missing.join(", "));
        eprintln!("SKIPPED browser test (set FINGERTRACK_BROWSER_TEST=1 to require it); missing: {}", missing.join(", "));
        return;
    }
    // A tracked simulated session: 2 s at 60 Hz, passive markers, a 3-slot schedule would leave
    // predicted fingers; passive keeps every finger measured so every joint is compared.
    let sim = fingertrack_sim::simulate(&fingertrack_sim::Scenario { seed: 4, rate_hz: 60.0, tracking_s: 2.0, ..Default::default() }.passive());
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut results = Vec::new();
    let mut jsonl = Vec::new();
    for f in &sim.tracking {
        tracker.process(f, &mut result);
        write_jsonl(&mut jsonl, &result);
        results.push(result.clone());
    }
    let n = results.len();
    let dir = std::env::temp_dir().join(format!("fingertrack-viewer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let jsonl_path = dir.join("result.jsonl");
    std::fs::write(&jsonl_path, &jsonl).unwrap();

    // Every frame forwarded (no display-rate limit), so that the page can be checked frame by frame.
    let every = ViewerConfig { display_rate_hz: 0.0, ..ViewerConfig::default() };
    let mut sinks = Sinks::open_with(&[SinkSpec::Viewer("127.0.0.1:0".parse().unwrap())], 1, Delivery::Live { queue_frames: 64 }, &every).unwrap();
    let url = sinks.viewers()[0].url();
    let mut shots = vec![target_dir().join("viewer.png")];
    if std::env::var("FINGERTRACK_UPDATE_SCREENSHOT").is_ok_and(|v| v == "1") {
        shots.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/viewer.png"));
    }
    let mut node = Command::new("node")
        .arg(browser_dir().join("viewer.mjs"))
        .arg(&url)
        .arg(&jsonl_path)
        .arg(n.to_string())
        .args(&shots)
        .current_dir(browser_dir())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("node starts");
    let connected = sinks.viewers()[0].wait_for_clients(1, Duration::from_secs(60));
    if !connected {
        let _ = node.kill();
        let o = node.wait_with_output().unwrap();
        panic!("the page never connected:\n{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    }
    // About real time (60 Hz would be 2 s; 4 ms a frame keeps the test short), with the typed
    // messages the demo sends, carrying this run's real figures, so the screenshot shows a full page.
    let mut total = fingertrack_eval::accuracy::Accuracy::default();
    let mut window = fingertrack_eval::accuracy::Accuracy::default();
    let mut latency = fingertrack::latency::LatencyHistogram::default();
    for (i, ((r, f), truth)) in results.iter().zip(&sim.tracking).zip(&sim.truth).enumerate() {
        let t = Instant::now();
        sinks.write(r, Some(f)).unwrap();
        latency.add(t.elapsed());
        total.add(truth, r);
        window.add(truth, r);
        if i % 60 == 59 {
            let unix_ms = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_millis();
            let (p50, p99) = (latency.quantile_us(0.5).unwrap(), latency.quantile_us(0.99).unwrap());
            sinks.publish(format!(
                "{{\"type\":\"status\",\"unix_ms\":{unix_ms},\"elapsed_s\":{:.3},\"frames\":{},\"rate_hz\":60.00,\"rejected\":0,\"dropped\":0,\"latency_us\":{{\"p50\":{p50},\"p99\":{p99},\"max\":0}}}}",
                i as f64 / 60.0,
                i + 1
            ));
            sinks.publish(format!(
                "{{\"type\":\"demo\",\"frame\":{},\"elapsed_s\":{:.3},\"duration_s\":2,\"window_s\":1,\"long_rms_mm\":{:.3},\"thumb_rms_mm\":{:.3},\"total_long_rms_mm\":{:.3},\"total_thumb_rms_mm\":{:.3}}}",
                r.frame,
                (i + 1) as f64 / 60.0,
                window.long_finger_rms().unwrap(),
                window.thumb_rms().unwrap(),
                total.long_finger_rms().unwrap(),
                total.thumb_rms().unwrap()
            ));
            window = fingertrack_eval::accuracy::Accuracy::default();
        }
        std::thread::sleep(Duration::from_millis(4));
    }
    let deadline = Instant::now() + Duration::from_secs(120);
    while node.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    if node.try_wait().unwrap().is_none() {
        let _ = node.kill();
    }
    let o = node.wait_with_output().unwrap();
    let report = sinks.finish().unwrap();
    let out = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    eprintln!("{out}");
    assert!(o.status.success(), "browser test failed:\n{out}");
    assert!(out.contains(&format!("viewer test: {n} frames")), "{out}");
    assert_eq!(report.viewers[0].1.dropped, 0, "no frame dropped for one browser at this rate");
    assert!(shots[0].metadata().unwrap().len() > 10_000, "screenshot written");
}
