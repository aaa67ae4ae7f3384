//! Installs pinned Python packages (test oracles) for a test binary, once per machine: `python3 -m
//! pip install --target target/tmp/python-oracles/<name>` under an exclusive lock, so that test
//! binaries running at the same time do not install over each other (`mod oracles;`).
//! Used by the tests of the flat exports and the LSL outlet.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The Python interpreter (`FINGERTRACK_PYTHON`, else `python3`).
pub fn python() -> String {
    std::env::var("FINGERTRACK_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Holds an exclusive `flock` on a file while alive.
struct Lock(std::fs::File);

impl Lock {
    fn take(path: &std::path::Path) -> Lock {
        use std::os::fd::AsRawFd;
        let f = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(path).unwrap();
        // SAFETY: flock on a descriptor we own; released when the file is closed.
        assert_eq!(unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX) }, 0, "flock {}", path.display());
        Lock(f)
    }
}

/// The directory to put on `PYTHONPATH` for `pins` (e.g. `["c3d==0.6.0"]`), installed on first
/// use. Panics with pip's message when the install fails (no Python, no network).
pub fn install(name: &str, pins: &[&str]) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("python-oracles");
    std::fs::create_dir_all(&root).unwrap();
    let dir = root.join(name);
    let marker = dir.join(".installed");
    let want = pins.join(" ");
    let _lock = Lock::take(&root.join(format!("{name}.lock")));
    if std::fs::read_to_string(&marker).is_ok_and(|m| m == want) {
        return dir;
    }
    let _ = std::fs::remove_dir_all(&dir);
    let python = python();
    let out = Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-warn-script-location", "--no-warn-conflicts", "--root-user-action=ignore", "--no-input", "--target"])
        .arg(&dir)
        .args(pins)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python} to install the test oracles {want} ({e}): install Python 3 with pip"));
    assert!(
        out.status.success(),
        "`{python} -m pip install --target {} {want}` failed (PyPI needed for the test oracles):\n{}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(&marker, &want).unwrap();
    dir
}

/// A `python3` command with `PYTHONPATH` set to the oracles' directory.
pub fn command(oracles: &std::path::Path) -> Command {
    let mut c = Command::new(python());
    c.env("PYTHONPATH", oracles).env("PYTHONDONTWRITEBYTECODE", "1");
    c
}
