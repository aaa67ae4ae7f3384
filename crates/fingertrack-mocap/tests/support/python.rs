//! Real Python clients of the mocap protocols, installed by the tests themselves (pinned
//! versions, `pip install --target` under `target/python-oracles/`; concurrent test processes
//! each install into a directory of their own and the first complete one is renamed into
//! place, so no half-installed package is ever used).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python interpreter: `FINGERTRACK_PYTHON` or `python3`.
pub fn python() -> String {
    std::env::var("FINGERTRACK_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"),
    }
}

/// The directory holding `package==version`, installed on first use.
pub fn installed(package: &str, version: &str) -> PathBuf {
    // One install at a time within this test process (other processes: see the module doc).
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let root = target_dir().join("python-oracles");
    let dir = root.join(format!("{package}-{version}"));
    if dir.join(".complete").is_file() {
        return dir;
    }
    std::fs::create_dir_all(&root).expect("create target/python-oracles");
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let tmp = root.join(format!(".{package}-{version}.{}.{nanos}", std::process::id()));
    let out = Command::new(python())
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-input", "--target"])
        .arg(&tmp)
        .arg(format!("{package}=={version}"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run {} to install the real client {package}=={version} ({e}): install Python 3 with pip", python()));
    assert!(
        out.status.success(),
        "installing the real client {package}=={version} from PyPI failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(tmp.join(".complete"), b"").unwrap();
    if std::fs::rename(&tmp, &dir).is_err() {
        // Another test process was first: use its copy.
        let _ = std::fs::remove_dir_all(&tmp);
    }
    assert!(dir.join(".complete").is_file(), "{} was not installed", dir.display());
    dir
}

/// Runs a Python script with `path` on PYTHONPATH; its stdout.
pub fn run(path: &Path, script: &str, args: &[String]) -> String {
    let out = Command::new(python())
        .env("PYTHONPATH", path)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python()));
    assert!(out.status.success(), "the Python client failed:\n{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("the client prints UTF-8")
}
