//! `fingertrack simulate` with its options: the four files with the new options, a scenario file
//! with flags over it, two hands, and clear one-line errors naming the bad flag or key.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fingertrack"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-simulate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn simulate(dir: &Path, args: &[&str]) -> Output {
    bin().args(["simulate", "--out"]).arg(dir).args(args).output().expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

fn datagrams(text: &str) -> usize {
    text.lines().filter(|l| l.starts_with("fr ")).count()
}

/// The `3d` counts of a recording's datagrams.
fn marker_counts(text: &str) -> Vec<usize> {
    text.lines().filter_map(|l| l.strip_prefix("3d ")).map(|l| l.split_whitespace().next().unwrap().parse().unwrap()).collect()
}

#[test]
fn writes_the_four_files_with_the_new_options() {
    let d = tmpdir("options");
    let o = simulate(
        &d,
        &[
            "--hand", "realistic", "--routine", "grasp", "--speed", "1.5", "--rate", "100", "--duration", "3", "--calibration-s", "7",
            "--noise", "0", "--target-noise-mm", "0", "--target-noise-deg", "0", "--slots", "thumb_tip,thumb_nail;index,middle;ring,little",
            "--slot-phase", "1", "--tip-offset-mm", "5.5", "--nail-mm", "9,6.5", "--side", "left", "--scale", "0.9", "--seed", "12", "--still",
        ],
    );
    assert!(o.status.success(), "simulate failed: {}", stderr(&o));
    let device = read(&d, "device.toml");
    assert!(device.contains("side = \"left\""), "{device}");
    assert!(device.contains("tip_offset_mm = 5.5") && device.contains("thumb_nail_mm = [9.0, 6.5]"), "{device}");
    assert!(device.contains("slots = [[\"thumb_tip\", \"thumb_nail\"], [\"index\", \"middle\"], [\"ring\", \"little\"]]"), "{device}");
    assert!(device.contains("slot_phase = 1"), "{device}");
    let (calib, track, truth) = (read(&d, "calib.dtrack"), read(&d, "track.dtrack"), read(&d, "truth.jsonl"));
    assert_eq!(datagrams(&calib), 700, "7 s at 100 Hz");
    assert_eq!(datagrams(&track), 300, "3 s at 100 Hz");
    assert_eq!(truth.lines().count(), 300);
    // Three slots of two markers: every datagram reports two.
    assert!(marker_counts(&track).iter().all(|&n| n == 2));
    // Still: the target's position never changes, and no noise: the `6d` lines repeat exactly.
    let bodies: Vec<&str> = track.lines().filter(|l| l.starts_with("6d ")).collect();
    assert!(bodies.windows(2).all(|w| w[0] == w[1]));
    // Every joint of every finger, left hand.
    let first = truth.lines().next().unwrap();
    assert!(first.contains("\"side\":\"left\"") && first.contains("\"cmc\"") && first.contains("\"little\""), "{first}");
    // The same options give the same files; another seed other ones.
    let e = tmpdir("options-again");
    let args = ["--hand", "realistic", "--routine", "grasp", "--duration", "1", "--calibration-s", "2", "--seed", "12"];
    assert!(simulate(&e, &args).status.success());
    let once = read(&e, "truth.jsonl");
    assert!(simulate(&e, &args).status.success());
    assert_eq!(read(&e, "truth.jsonl"), once);
    let mut other = args.to_vec();
    let last = other.len() - 1;
    other[last] = "13";
    assert!(simulate(&e, &other).status.success());
    assert_ne!(read(&e, "truth.jsonl"), once);
}

#[test]
fn faults_and_two_hands() {
    let d = tmpdir("faults");
    let o = simulate(&d, &["--faults", "adverse", "--drop", "0.2", "--ghosts", "0", "--duration", "5", "--calibration-s", "2", "--slots", "passive"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let track = read(&d, "track.dtrack");
    // 300 frames at 60 Hz, 20 % lost (binomial SD ≈ 7 frames).
    let n = datagrams(&track);
    assert!((200..=280).contains(&n), "{n} datagrams kept");
    assert_eq!(read(&d, "truth.jsonl").lines().count(), n);
    assert!(stderr(&o).contains("datagrams lost") && stderr(&o).contains(" 0 ghost points"), "{}", stderr(&o));
    // Occlusions at 3 %: some passive frames report fewer than 6 markers, none more (no ghosts).
    let counts = marker_counts(&track);
    assert!(counts.iter().all(|&c| c <= 6) && counts.iter().any(|&c| c < 6));

    let p = tmpdir("pair");
    let o = simulate(&p, &["--two-hands", "--duration", "2", "--calibration-s", "2", "--hand", "realistic"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read(&p, "device.toml").matches("[[hand]]").count(), 2);
    assert_eq!(datagrams(&read(&p, "calib-left.dtrack")), 120);
    assert!(read(&p, "truth.jsonl").lines().next().unwrap().contains("\"name\":\"left\""));
}

#[test]
fn a_scenario_file_with_flags_over_it() {
    let d = tmpdir("file");
    let file = d.join("scenario.toml");
    std::fs::write(&file, "seed = 4\nrate = 120\nduration = 2\ncalibration_s = 2\nroutine = \"flick\"\nslots = [[\"thumb_tip\", \"thumb_nail\", \"index\"], [\"middle\", \"ring\", \"little\"]]\nnail_mm = [11.0, 6.0]\n").unwrap();
    let o = simulate(&d, &["--scenario", file.to_str().unwrap(), "--rate", "90"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The flag's rate (90 Hz) over the file's 120; the file's durations, schedule and nail.
    assert_eq!(datagrams(&read(&d, "track.dtrack")), 180);
    assert_eq!(datagrams(&read(&d, "calib.dtrack")), 180);
    let device = read(&d, "device.toml");
    assert!(device.contains("thumb_nail_mm = [11.0, 6.0]") && device.contains("[\"middle\", \"ring\", \"little\"]"), "{device}");
    assert!(stderr(&o).contains("routine flick"), "{}", stderr(&o));
    // A file asking for two hands.
    std::fs::write(&file, "two_hands = true\nduration = 1\ncalibration_s = 1\n").unwrap();
    let o = simulate(&d, &["--scenario", file.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read(&d, "device.toml").matches("[[hand]]").count(), 2);
}

#[test]
fn bad_values_are_rejected_with_the_flag_or_key_named() {
    let d = tmpdir("bad");
    for (args, says) in [
        (vec!["--hand", "robot"], "--hand: \"robot\" is not a hand kind"),
        (vec!["--routine", "juggle"], "--routine: \"juggle\" is not a routine"),
        (vec!["--speed", "0"], "--speed: 0 is out of range"),
        (vec!["--rate", "5"], "--rate: 5 is out of range"),
        (vec!["--target-noise-deg", "9"], "--target-noise-deg: 9 is out of range"),
        (vec!["--nail-mm", "10"], "--nail-mm \"10\": expected two numbers"),
        (vec!["--faults", "many"], "--faults: \"many\" is not a fault preset"),
        (vec!["--drop", "1.5"], "--drop: 1.5 is not a fraction"),
        (vec!["--slots", "index;pinky"], "--slots: unknown marker \"pinky\""),
        (vec!["--side", "middle"], "--side: \"middle\" is not a side"),
        (vec!["--scale", "3"], "--scale: 3 is out of range"),
    ] {
        let o = simulate(&d, &args);
        assert!(!o.status.success(), "{args:?} accepted");
        let e = stderr(&o);
        assert!(e.contains(says), "{args:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    }
    let file = d.join("bad.toml");
    for (text, says) in [
        ("rate = 120\nspeeed = 2\n", "speeed: line 2: unknown field"),
        ("rate = \"fast\"\n", "rate: line 1:"),
        ("routine = \"point\"\ntip_offset_mm = 99\n", "tip_offset_mm: 99 is out of range"),
    ] {
        std::fs::write(&file, text).unwrap();
        let o = simulate(&d, &["--scenario", file.to_str().unwrap()]);
        assert!(!o.status.success(), "{text:?} accepted");
        let e = stderr(&o);
        assert!(e.contains("bad.toml") && e.contains(says), "{text:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    }
    let o = simulate(&d, &["--scenario", d.join("missing.toml").to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("cannot read scenario file"), "{}", stderr(&o));
}
