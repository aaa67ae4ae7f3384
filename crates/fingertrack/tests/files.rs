//! Outputs never destroy an input: an `--output`, `--record` or `--out` naming an input, the
//! device file or the profile (directly, through `./`, a symlink or a hard link) is refused with
//! a message and exit status 2, and the input is left byte for byte as it was. A profile is
//! replaced atomically and the previous one kept as `.bak`.

use std::path::{Path, PathBuf};
use std::process::Output;

mod support;
use support::bin;

fn prepare(name: &str) -> PathBuf {
    let d = support::tmpdir("files", name);
    support::simulated_session(&d, 3, 2.0);
    d
}

fn calibrate(d: &Path, input: &Path, out: &Path) -> Output {
    bin().args(["calibrate", "--device"]).arg(d.join("device.toml")).arg("--input").arg(input).arg("--out").arg(out).output().unwrap()
}

fn track(d: &Path, args: &[&std::ffi::OsStr]) -> Output {
    bin().args(["track", "--device"]).arg(d.join("device.toml")).arg("--profile").arg(d.join("profile.toml")).args(args).output().unwrap()
}

fn refused(o: &Output, what: &str) {
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {e}");
    assert!(e.contains("is the same file as") && e.contains("refusing to overwrite an input"), "{what}: {e}");
}

/// Every file of `d` with its bytes, to compare before and after.
fn snapshot(d: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_file()).map(|p| (p.clone(), std::fs::read(&p).unwrap())).collect();
    v.sort();
    v
}

#[test]
fn track_refuses_an_output_that_is_its_input_device_or_profile() {
    let d = prepare("track");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("track.dtrack"), d.join("link.dtrack")).unwrap();
        std::fs::hard_link(d.join("device.toml"), d.join("hard.jsonl")).unwrap();
    }
    let before = snapshot(&d);
    let input = d.join("track.dtrack");
    let dotted = d.join(".").join("track.dtrack");
    let cases: Vec<(&str, Vec<&std::ffi::OsStr>)> = vec![
        ("output = input", vec!["--input".as_ref(), input.as_os_str(), "--output".as_ref(), input.as_os_str()]),
        ("output = ./input", vec!["--input".as_ref(), input.as_os_str(), "--output".as_ref(), dotted.as_os_str()]),
    ];
    for (what, args) in &cases {
        refused(&track(&d, args), what);
    }
    #[cfg(unix)]
    {
        let link = d.join("link.dtrack");
        refused(&track(&d, &["--input".as_ref(), input.as_os_str(), "--output".as_ref(), link.as_os_str()]), "output = symlink to input");
        let hard = d.join("hard.jsonl");
        refused(&track(&d, &["--input".as_ref(), input.as_os_str(), "--output".as_ref(), hard.as_os_str()]), "output = hard link to the device file");
    }
    // --record naming the profile (live input: refused before the socket is opened).
    let profile = d.join("profile.toml");
    let o = track(&d, &["--input".as_ref(), "udp:127.0.0.1:0".as_ref(), "--output".as_ref(), d.join("x.jsonl").as_os_str(), "--record".as_ref(), profile.as_os_str()]);
    refused(&o, "--record = profile");
    // Two outputs naming one file.
    let a = d.join("a.jsonl");
    let o = track(&d, &["--input".as_ref(), input.as_os_str(), "--output".as_ref(), a.as_os_str(), "--output".as_ref(), d.join("./a.jsonl").as_os_str()]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("choose different paths"));
    assert_eq!(snapshot(&d), before, "no file was touched");
}

#[test]
fn calibrate_refuses_an_out_that_is_its_input_or_device_and_keeps_a_backup() {
    let d = prepare("calibrate");
    let before = snapshot(&d);
    refused(&calibrate(&d, &d.join("calib.dtrack"), &d.join("calib.dtrack")), "--out = input");
    refused(&calibrate(&d, &d.join("calib.dtrack"), &d.join("device.toml")), "--out = device");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("device.toml"), d.join("dev-link.toml")).unwrap();
        refused(&calibrate(&d, &d.join("calib.dtrack"), &d.join("dev-link.toml")), "--out = symlink to device");
        std::fs::remove_file(d.join("dev-link.toml")).unwrap();
    }
    assert_eq!(snapshot(&d), before, "no file was touched");
    // Calibrating again replaces the profile and keeps the previous one.
    let old = std::fs::read(d.join("profile.toml")).unwrap();
    std::fs::write(d.join("profile.toml"), [&old[..], b"# edited\n"].concat()).unwrap();
    let o = calibrate(&d, &d.join("calib.dtrack"), &d.join("profile.toml"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("previous one kept as"), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(d.join("profile.toml.bak")).unwrap(), [&old[..], b"# edited\n"].concat());
    assert_eq!(std::fs::read(d.join("profile.toml")).unwrap(), old, "the same calibration gives the same profile");
    // No temporary file is left beside it.
    assert!(std::fs::read_dir(&d).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains(".tmp-")));
}

/// Wrong arguments and mismatched files get a message naming the problem and exit status 2.
#[test]
fn mismatched_files_and_negative_numbers_get_clear_messages() {
    let d = prepare("messages");
    let input = d.join("track.dtrack");
    let out = d.join("out.jsonl");
    // A negative gate is a value, not an unknown flag.
    let o = track(&d, &["--input".as_ref(), input.as_os_str(), "--output".as_ref(), out.as_os_str(), "--gate-mm".as_ref(), "-5".as_ref()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--gate-mm must be a positive number, not -5"), "{e}");
    // A profile calibrated with another target than the device file's.
    let profile = std::fs::read_to_string(d.join("profile.toml")).unwrap();
    assert!(profile.contains("target = 0"), "{profile}");
    std::fs::write(d.join("other.toml"), profile.replacen("target = 0", "target = 7", 1)).unwrap();
    let o = bin()
        .args(["track", "--device"])
        .arg(d.join("device.toml"))
        .arg("--profile")
        .arg(d.join("other.toml"))
        .arg("--input")
        .arg(&input)
        .arg("--output")
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("was calibrated with target 7 but") && e.contains("says target 0"), "{e}");
    // export bvh of a recording (not a result): an error, nothing written.
    let bvh = d.join("x.bvh");
    let o = bin().args(["export", "bvh", "--input"]).arg(&input).arg("--profile").arg(d.join("profile.toml")).arg("--out").arg(&bvh).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("is a tracked result") && !bvh.exists(), "{e}");
}

/// A device file whose `slot_phase` does not match the stream: `calibrate` names the schedule
/// (and the phase that fits) instead of asking for the motion again.
#[test]
fn a_wrong_slot_phase_is_named_as_the_cause() {
    let d = support::tmpdir("files", "phase");
    let o = bin().args(["simulate", "--out"]).arg(&d).args(["--seed", "3", "--duration", "2"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let device = std::fs::read_to_string(d.join("device.toml")).unwrap();
    assert!(device.contains("slot_phase = 0") && device.matches("],").count() >= 2, "a time-slotted schedule: {device}");
    std::fs::write(d.join("device.toml"), device.replacen("slot_phase = 0", "slot_phase = 2", 1)).unwrap();
    let o = calibrate(&d, &d.join("calib.dtrack"), &d.join("profile.toml"));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{e}");
    assert!(e.contains("the slot schedule does not match the stream: with slot_phase = 0 the calibration fits, the device file says slot_phase = 2"), "{e}");
    assert!(!d.join("profile.toml").exists(), "no profile written");
}
