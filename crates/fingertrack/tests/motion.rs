//! `fingertrack simulate --motion TAKE.jsonl`: a recorded take as a session that `track` and
//! `eval` take as they are, and the flags a take decides itself refused.

use std::path::PathBuf;
use std::process::Command;

fn fingertrack(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fingertrack")).args(args).output().unwrap()
}

fn take(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/leap-motion").join(format!("{name}.jsonl")).display().to_string()
}

#[test]
fn a_take_becomes_files_that_track_and_eval_read() {
    let dir = std::env::temp_dir().join(format!("fingertrack-motion-{}", std::process::id()));
    let out = dir.display().to_string();
    let o = fingertrack(&["simulate", "--motion", &take("flapping"), "--out", &out, "--slots", "passive", "--noise", "0"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("328 frames, hands right and left") && said.contains("from the skeleton's bone lengths"), "{said}");
    for f in ["track.dtrack", "device.toml", "truth.jsonl", "profile.toml"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    assert!(!dir.join("calib.dtrack").exists());
    let result = dir.join("result.jsonl").display().to_string();
    let p = |f: &str| dir.join(f).display().to_string();
    let o = fingertrack(&["track", "--device", &p("device.toml"), "--profile", &p("profile.toml"), "--input", &p("track.dtrack"), "--output", &result]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = fingertrack(&["eval", "--truth", &p("truth.jsonl"), "--result", &result]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("328 truth, 328 result, 328 matched"), "{table}");
    assert!(table.contains("hand \"left\"") && table.contains("hand \"right\""), "{table}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flags_the_take_decides_are_refused() {
    let dir = std::env::temp_dir().join(format!("fingertrack-motion-refused-{}", std::process::id()));
    let o = fingertrack(&["simulate", "--motion", &take("brian"), "--out", &dir.display().to_string(), "--rate", "120", "--two-hands"]);
    assert!(!o.status.success());
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("--two-hands, --rate cannot be used with --motion"), "{said}");
    assert!(!dir.exists());
    let o = fingertrack(&["simulate", "--motion", "no-such-take.jsonl", "--out", &dir.display().to_string()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot read take no-such-take.jsonl"));
}
