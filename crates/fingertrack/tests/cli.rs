//! The command line as a user meets it: simulate → calibrate → track, bad files, bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fingertrack"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn simulate_into(dir: &Path, extra: &[&str]) {
    let o = run(bin().args(["simulate", "--out"]).arg(dir).args(["--seed", "3", "--duration", "4"]).args(extra));
    assert!(o.status.success(), "simulate failed: {}", stderr(&o));
    for f in ["calib.dtrack", "track.dtrack", "device.toml", "truth.jsonl"] {
        assert!(dir.join(f).metadata().unwrap().len() > 0, "{f} missing");
    }
}

/// `fingertrack calibrate` with files in `d`.
fn calibrate(d: &Path, device: &str, input: &str, out: &str) -> Output {
    run(bin().args(["calibrate", "--device"]).arg(d.join(device)).arg("--input").arg(d.join(input)).arg("--out").arg(d.join(out)))
}

/// `fingertrack track` with files in `d` and the given outputs.
fn track(d: &Path, profile: &str, input: &str, outputs: &[&str]) -> Output {
    let mut cmd = bin();
    cmd.args(["track", "--device"]).arg(d.join("device.toml")).arg("--profile").arg(d.join(profile)).arg("--input").arg(d.join(input));
    for o in outputs {
        cmd.arg("--output").arg(d.join(o));
    }
    run(&mut cmd)
}

fn count_datagrams(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().filter(|l| l.starts_with("fr ")).count()
}

#[test]
fn simulate_calibrate_track_from_the_command_line() {
    let d = tmpdir("e2e");
    simulate_into(&d, &["--slots", "passive"]);
    let o = calibrate(&d, "device.toml", "calib.dtrack", "profile.toml");
    assert!(o.status.success(), "calibrate failed: {}", stderr(&o));
    let report = stderr(&o);
    assert!(report.contains("index") && report.contains("arc"), "quality report: {report}");
    let o = track(&d, "profile.toml", "track.dtrack", &["out.jsonl", "out.dtrack"]);
    assert!(o.status.success(), "track failed: {}", stderr(&o));
    let n = count_datagrams(&d.join("track.dtrack"));
    let jsonl = std::fs::read_to_string(d.join("out.jsonl")).unwrap();
    assert_eq!(jsonl.lines().count(), n, "one JSONL line per frame");
    assert!(jsonl.lines().all(|l| l.starts_with("{\"frame\":") && l.ends_with('}')));
    assert_eq!(count_datagrams(&d.join("out.dtrack")), n, "one gl datagram per frame");
    let gl = std::fs::read(d.join("out.dtrack")).unwrap();
    assert!(gl.windows(4).any(|w| w == b"gl 1"), "gl lines written");
    assert!(stderr(&o).contains("frames"), "summary printed");
}

#[test]
fn bad_files_give_one_line_reasons_and_nonzero_exit() {
    let d = tmpdir("bad");
    simulate_into(&d, &[]);
    let device = std::fs::read_to_string(d.join("device.toml")).unwrap();
    std::fs::write(d.join("bad-device.toml"), device.replace("\"little\"]", "\"pinky\"]")).unwrap();
    let o = calibrate(&d, "bad-device.toml", "calib.dtrack", "p.toml");
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("fingers[") && e.contains("pinky"), "{e}");
    assert!(!d.join("p.toml").exists(), "no profile on failure");
    // A calibration from the free-motion recording fails with advice instead of a bad profile.
    let o = calibrate(&d, "device.toml", "missing.dtrack", "p.toml");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.dtrack"));
    let o = track(&d, "device.toml", "track.dtrack", &["o.txt"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains(".jsonl or .dtrack"), "{}", stderr(&o));
    // Tracker options out of range name the option.
    for (flag, value, says) in [("--prediction", "sideways", "--prediction"), ("--lost-after-ms", "0", "--lost-after-ms"), ("--gate-mm", "nan", "--gate-mm")] {
        let mut cmd = bin();
        cmd.args(["track", "--device"]).arg(d.join("device.toml")).arg("--profile").arg(d.join("p.toml"));
        cmd.arg("--input").arg(d.join("track.dtrack")).arg("--output").arg(d.join("o.jsonl")).arg(format!("{flag}={value}"));
        let o = run(&mut cmd);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        assert!(stderr(&o).contains(says), "{flag} {value}: {}", stderr(&o));
    }
}

/// Malformed input is reported and skipped; tracking continues; nothing panics.
#[test]
fn malformed_recording_is_reported_and_tracking_goes_on() {
    let d = tmpdir("malformed");
    simulate_into(&d, &["--slots", "passive"]);
    let o = calibrate(&d, "device.toml", "calib.dtrack", "profile.toml");
    assert!(o.status.success(), "{}", stderr(&o));
    let good = std::fs::read(d.join("track.dtrack")).unwrap();
    let text = String::from_utf8(good).unwrap();
    let datagrams: Vec<&str> = text.split_inclusive("\r\n").collect::<String>().leak().split("fr ").filter(|s| !s.is_empty()).collect();
    let mut bad = Vec::new();
    bad.extend_from_slice(b"garbage before the first frame\r\n");
    for (i, dg) in datagrams.iter().enumerate() {
        let mut dg = format!("fr {dg}");
        match i {
            5 => dg = dg.replace("3d ", "3d 99 "),                    // wrong count
            6 => dg = dg.replacen("][", "] [1 2", 1),                   // truncated / broken block
            7 => dg = dg.replacen("1.000", "nan", 1),                   // NaN
            8 => dg.push_str(&format!("3d {}\r\n", "x".repeat(100_000))), // a 100 kB line
            9 => dg = dg.replace("6d 1", "6d 0").replace("[0 1.000]", ""), // target missing
            10 => dg.push_str("\u{1}\u{2}\u{3}\r\n"),                    // binary junk line
            11 => dg = dg.replacen("fr ", "fr -", 1),                    // bad frame counter
            _ => {}
        }
        bad.extend_from_slice(dg.as_bytes());
    }
    bad.extend_from_slice(&[0xff, 0xfe, 0x00, 0x17, b'\n']);
    std::fs::write(d.join("bad.dtrack"), &bad).unwrap();
    let o = track(&d, "profile.toml", "bad.dtrack", &["bad.jsonl"]);
    let e = stderr(&o);
    assert!(o.status.success(), "track must survive bad input: {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains("warning:"), "problems reported: {e}");
    assert!(e.contains("rejected"), "summary counts rejections: {e}");
    let lines = std::fs::read_to_string(d.join("bad.jsonl")).unwrap().lines().count();
    // Every datagram but the one with a bad fr line (and the leading garbage) gives a line.
    assert_eq!(lines, datagrams.len() - 1, "{e}");
}
