//! `fingertrack import` as a user meets it: the real Qualisys take and a C3D file written by an
//! independent writer (the `c3d` package from PyPI) turned into DTrack recordings.

use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};


fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fingertrack"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-import-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn recording() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/qualisys-hand/recording.tsv")
}

fn read_frames(path: &Path) -> Vec<Frame> {
    let bytes = std::fs::read(path).unwrap();
    let mut reader = RecordingReader::new(&bytes[..]);
    let mut frames = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        let mut f = Frame::default();
        assert!(parse_datagram(d, &mut f).unwrap().is_clean());
        frames.push(f);
    }
    frames
}

const MARKERS: &str = "thumb_tip=thumb_tip,thumb_nail=thumb_middle,index=index_tip,middle=middle_tip,ring=ring_tip,little=little_tip";

#[test]
fn qualisys_take_imports_with_labels_file_and_summary() {
    let d = tmpdir("qualisys");
    let o = bin()
        .args(["import", "qualisys"])
        .arg(recording())
        .args(["--target", "hand_top,hand_left,hand_right", "--markers", MARKERS, "--body-id", "2", "--seed", "5"])
        .arg("--out")
        .arg(d.join("rec.dtrack"))
        .arg("--labels")
        .arg(d.join("labels.tsv"))
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("frames written: 6000"), "{err}");
    assert!(err.contains("target lost: 0"), "{err}");
    assert!(err.contains("thumb_tip=thumb_tip 493 (8.22 %)"), "{err}");
    assert!(err.contains("middle=middle_tip 78 (1.30 %)") && err.contains("ring=ring_tip 42 (0.70 %)"), "{err}");
    assert!(err.contains("rows rejected: 0"), "{err}");

    let frames = read_frames(&d.join("rec.dtrack"));
    assert_eq!(frames.len(), 6000);
    // Compare with the TSV, parsed here: row k is frame k + 1; the labels file names each point.
    let text = std::fs::read_to_string(recording()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let names: Vec<&str> = lines.iter().find(|l| l.starts_with("MARKER_NAMES")).unwrap().split('\t').skip(1).collect();
    let first = lines.iter().position(|l| l.starts_with("Frame\t")).unwrap() + 1;
    let label_text = std::fs::read_to_string(d.join("labels.tsv")).unwrap();
    let label_lines: Vec<&str> = label_text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(label_lines.len(), 6000);
    let file_label = |name: &str| MARKERS.split(',').find_map(|m| m.strip_prefix(&format!("{name}="))).unwrap();
    for (k, frame) in frames.iter().enumerate().step_by(13) {
        let row: Vec<f64> = lines[first + k].split('\t').map(|v| v.trim().parse().unwrap()).collect();
        assert_eq!(frame.number, row[0] as u64);
        assert!(frame.body(2).is_some_and(|b| b.quality > 0.5));
        let labels: Vec<&str> = label_lines[k].split('\t').collect();
        assert_eq!(labels[0], frame.number.to_string());
        assert_eq!(labels.len() - 1, frame.markers.len());
        for (m, name) in frame.markers.iter().zip(&labels[1..]) {
            let col = names.iter().position(|n| *n == file_label(name)).unwrap();
            for axis in 0..3 {
                assert!((m.position[axis] - row[2 + 3 * col + axis]).abs() <= 5e-4, "frame {}: {name}", frame.number);
            }
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn c3d_from_an_independent_writer_imports() {
    let d = tmpdir("c3d");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fingertrack-import/tests/write_c3d.py");
    let py = fingertrack_testkit::oracles::install("c3d-bvhio", &["c3d==0.6.0", "bvhio==1.5.4", "numpy>=1.24"]);
    let o = py.command().arg(&script).arg(&d).output().unwrap_or_else(|e| panic!("cannot run {}: {e}", py.python));
    assert!(o.status.success(), "the independent C3D writer failed:\n{}", stderr(&o));
    let o = bin()
        .args(["import", "c3d"])
        .arg(d.join("float.c3d"))
        .args(["--target", "hand_top,hand_left,hand_right", "--markers", "index=index_tip,thumb_tip=thumb_tip", "--ts-offset", "10"])
        .arg("--out")
        .arg(d.join("rec.dtrack"))
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("frames written: 4") && err.contains("index=index_tip 1 (25.00 %)"), "{err}");
    let frames = read_frames(&d.join("rec.dtrack"));
    assert_eq!(frames.iter().map(|f| f.number).collect::<Vec<_>>(), [5, 6, 7, 8]);
    // Frame 5 is at (5 − 1) / 120 s, plus the offset.
    assert_eq!(frames[0].ts, Some(10.033333));
    // Missing: index_tip in the first frame, thumb_tip in the third (the script's choice).
    assert_eq!(frames.iter().map(|f| f.markers.len()).collect::<Vec<_>>(), [1, 2, 1, 2]);
    // The target (the script's three points, translated by (3.5, −1.25, 0.75) mm a frame) at
    // their centroid.
    let c0 = [(100.25 + 60.0 + 64.5) / 3.0, (200.5 + 230.25 + 198.0) / 3.0, (300.75 + 290.5 - 292.25) / 3.0];
    for (f, frame) in frames.iter().enumerate() {
        let b = frame.body(0).unwrap();
        let step = [3.5, -1.25, 0.75];
        for k in 0..3 {
            assert!((b.position[k] - (c0[k] + f as f64 * step[k])).abs() <= 5e-4, "frame {f}: {:?}", b.position);
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn unusable_arguments_and_files_fail_with_one_line() {
    let d = tmpdir("errors");
    let run = |args: &[&str], file: &Path| {
        let o = bin().args(["import", "qualisys"]).arg(file).args(args).arg("--out").arg(d.join("x.dtrack")).output().unwrap();
        assert!(!o.status.success());
        let e = stderr(&o);
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        e
    };
    let rec = recording();
    let e = run(&["--target", "hand_top,hand_left,hand_right", "--markers", "index_tip=index"], &rec);
    assert!(e.contains("(index=index_tip?)"), "{e}");
    let e = run(&["--target", "hand_top,hand_left", "--markers", "index=index_tip"], &rec);
    assert!(e.contains("three or more markers, 2 given"), "{e}");
    let e = run(&["--target", "hand_top,hand_left,hand_right", "--markers", "index"], &rec);
    assert!(e.contains("expected NAME=LABEL"), "{e}");
    let e = run(&["--target", "hand_top,hand_left,hand_right", "--markers", "index=index_tip"], &d.join("missing.tsv"));
    assert!(e.contains("cannot open") && e.contains("missing.tsv"), "{e}");
    // --strict stops at a malformed row, naming line and column.
    let bad = d.join("bad.tsv");
    std::fs::write(&bad, "MARKER_NAMES\ta\tb\tc\nFrame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\tc X\tc Y\tc Z\n1\t0\t0\t0\t0\t30\t0\t0\t0\t40\tx\n").unwrap();
    let o = bin().args(["import", "qualisys"]).arg(&bad).args(["--target", "a,b,c", "--markers", "index=a", "--strict"]).arg("--out").arg(d.join("y.dtrack")).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("marker \"a\" is used twice"), "{}", stderr(&o));
    std::fs::write(&bad, "MARKER_NAMES\ta\tb\tc\td\nFrame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\tc X\tc Y\tc Z\td X\td Y\td Z\n1\t0\t0\t0\t0\t30\t0\t0\t0\t40\tx\t1\t2\t3\n").unwrap();
    let o = bin().args(["import", "qualisys"]).arg(&bad).args(["--target", "a,b,c", "--markers", "index=d", "--strict"]).arg("--out").arg(d.join("y.dtrack")).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("line 3, column 11 (c Z): \"x\" is not a number"), "{}", stderr(&o));
    // Without --strict the row is skipped and reported; the take then has no target frame.
    let o = bin().args(["import", "qualisys"]).arg(&bad).args(["--target", "a,b,c", "--markers", "index=d"]).arg("--out").arg(d.join("y.dtrack")).output().unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no frame sees every target marker (a, b, c)"), "{}", stderr(&o));
    // Target markers at 1e308 in every frame (finite, but no place in a room): refused in one line
    // naming them, nothing written.
    let mut huge = String::from("MARKER_NAMES\ta\tb\tc\td\nFrame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\tc X\tc Y\tc Z\td X\td Y\td Z\n");
    for i in 1..=20 {
        huge.push_str(&format!("{i}\t{}\t1e308\t1e308\t1e308\t1e308\t-1e308\t1e308\t1e308\t1e308\t-1e308\t10\t20\t30\n", i as f64 / 100.0));
    }
    let huge_path = d.join("huge.tsv");
    std::fs::write(&huge_path, huge).unwrap();
    let e = run(&["--target", "a,b,c", "--markers", "index=d"], &huge_path);
    assert!(e.contains("the target markers a, b, c are seen together in 20 frames but never at usable positions"), "{e}");
    assert!(!d.join("x.dtrack").exists(), "nothing written");
    std::fs::remove_dir_all(&d).unwrap();
}

/// Import leads somewhere: the device file for the take is written beside the recording (and
/// never over an existing one), `calibrate` reads it, and on this take — which has no
/// calibration motion — says that no finger sprawl was found and what to record.
#[test]
fn import_writes_the_device_file_and_calibrate_names_the_missing_sprawl() {
    let d = tmpdir("device");
    let rec = d.join("take.dtrack");
    let import = |side: &str| {
        bin()
            .args(["import", "qualisys"])
            .arg(recording())
            .args(["--target", "hand_top,hand_left,hand_right", "--markers", MARKERS, "--body-id", "3", "--side", side])
            .arg("--out")
            .arg(&rec)
            .output()
            .unwrap()
    };
    let o = import("right");
    assert!(o.status.success(), "{}", stderr(&o));
    let device_path = d.join("take.device.toml");
    let text = std::fs::read_to_string(&device_path).unwrap();
    let device = fingertrack_core::device::DeviceConfig::from_toml_str(&text).unwrap();
    let h = &device.hands[0];
    assert_eq!((h.name.as_str(), h.side, h.target), ("right", fingertrack_core::Side::Right, 3));
    assert_eq!(h.fingers.len(), 5);
    assert!(h.is_passive() && h.has_thumb_nail(), "{text}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("device file written to"), "{}", String::from_utf8_lossy(&o.stdout));

    // Again with another side: the existing file is kept, and the user is told.
    let o = import("left");
    assert!(o.status.success());
    assert!(stderr(&o).contains("exists and differs") && stderr(&o).contains("kept"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&device_path).unwrap(), text);

    let o = bin().args(["calibrate", "--device"]).arg(&device_path).arg("--input").arg(&rec).arg("--out").arg(d.join("p.toml")).output().unwrap();
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(err.contains("no finger sprawl found") && err.contains("move them up and down from the knuckles"), "{err}");
    assert!(!err.contains("samples of its marker"), "{err}");
    assert!(!d.join("p.toml").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

/// A profile that does not fit the stream is said so, loud: the real Qualisys take tracked with a
/// simulated hand's profile (another hand) warns that most points are ghosts and fingers are never
/// measured, names the likely causes, and says it again in the summary; the same for a paced
/// (live) replay. The simulated hand tracked with its own profile gives no such warning.
#[test]
fn a_profile_that_does_not_fit_the_stream_is_warned_about() {
    let d = tmpdir("misfit");
    let rec = d.join("take.dtrack");
    let o = bin()
        .args(["import", "qualisys"])
        .arg(recording())
        .args(["--target", "hand_top,hand_left,hand_right", "--markers", "thumb_tip=thumb_tip,index=index_tip,middle=middle_tip,ring=ring_tip,little=little_tip"])
        .arg("--out")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let sim = d.join("sim");
    let o = bin().args(["simulate", "--slots", "passive", "--duration", "6", "--out"]).arg(&sim).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let profile = d.join("sim-profile.toml");
    let o = bin().args(["calibrate", "--device"]).arg(sim.join("device.toml")).arg("--input").arg(sim.join("calib.dtrack")).arg("--out").arg(&profile).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let track = |device: &Path, input: &Path, extra: &[&str]| {
        let o = bin()
            .arg("track")
            .arg("--device")
            .arg(device)
            .arg("--profile")
            .arg(&profile)
            .arg("--input")
            .arg(input)
            .args(extra)
            .arg("--output")
            .arg(d.join("out.jsonl"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    for extra in [&[][..], &["--replay-speed", "50"][..]] {
        let err = track(&d.join("take.device.toml"), &rec, extra);
        let warning = err.lines().find(|l| l.starts_with("warning: THE PROFILE DOES NOT FIT THIS STREAM")).unwrap_or_else(|| panic!("{extra:?}: no warning in {err}"));
        assert!(warning.contains("% of the points near the hand") && warning.contains("went to no finger (ghosts)"), "{warning}");
        assert!(warning.contains("not measured for 5 s while the hand target was seen") && warning.contains("index"), "{warning}");
        for cause in ["the profile is of another hand", "wrong target or fingers", "slot schedule"] {
            assert!(warning.contains(cause), "{cause}: {warning}");
        }
        assert!(err.contains("warning: the profile did not fit this stream ("), "{err}");
    }
    // The fitting case: quiet.
    let err = track(&sim.join("device.toml"), &sim.join("track.dtrack"), &[]);
    assert!(!err.contains("does not fit") && !err.contains("did not fit"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}
