//! Python test oracles: independent readers and writers from PyPI (the `c3d` package writes the C3D
//! files the importer reads; `bvhio` reads the BVH files `export bvh` writes). The tests install
//! them themselves, pinned, with `python3 -m pip install --target` into the build's target
//! directory (`target/py-oracles/python<major>.<minor>/`), once: later runs reuse the directory.
//! A lock file beside it keeps two test binaries from installing at the same time. Nothing is
//! installed into the user's Python. Needs Python 3 with pip and access to PyPI on the first run.
//! `FINGERTRACK_PYTHON` names another interpreter than `python3`.
//!
//! Included by the tests that need it (`#[path = …] mod python_oracles;`).
#![allow(dead_code)]

use std::fs::OpenOptions;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime};

/// What the tests install: the two oracles at the versions the tests were written against, and
/// numpy (which `c3d` needs) at any version with a wheel for the interpreter.
pub const PACKAGES: [&str; 3] = ["c3d==0.6.0", "bvhio==1.5.4", "numpy>=1.24"];

/// A Python interpreter that finds the oracles.
pub struct Oracles {
    pub python: String,
    pub site: PathBuf,
}

impl Oracles {
    /// `python` with `PYTHONPATH` set to the oracles' directory.
    pub fn command(&self) -> Command {
        let mut c = Command::new(&self.python);
        let mut paths = vec![self.site.clone()];
        if let Some(old) = std::env::var_os("PYTHONPATH") {
            paths.extend(std::env::split_paths(&old));
        }
        c.env("PYTHONPATH", std::env::join_paths(paths).expect("PYTHONPATH"));
        c
    }
}

/// The oracles, installed on first use in this process (and on disk, once per target directory).
/// Panics with what to do when Python, pip or the network is missing.
pub fn oracles() -> &'static Oracles {
    static ORACLES: OnceLock<Oracles> = OnceLock::new();
    ORACLES.get_or_init(|| {
        let python = std::env::var("FINGERTRACK_PYTHON").unwrap_or_else(|_| "python3".into());
        let version = Command::new(&python)
            .args(["-c", "import sys; print('%d.%d' % sys.version_info[:2])"])
            .output()
            .unwrap_or_else(|e| panic!("the Python test oracles need Python 3: cannot run {python} ({e}); set FINGERTRACK_PYTHON to another interpreter"));
        assert!(version.status.success(), "{python} does not run: {}", String::from_utf8_lossy(&version.stderr));
        let version = String::from_utf8_lossy(&version.stdout).trim().to_string();
        let root = target_dir().join("py-oracles");
        std::fs::create_dir_all(&root).unwrap_or_else(|e| panic!("cannot create {}: {e}", root.display()));
        let site = root.join(format!("python{version}"));
        install(&python, &site);
        Oracles { python, site }
    })
}

/// The target directory of the running test binary (`…/target/release/deps/NAME` → `…/target`).
fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    exe.ancestors().nth(3).map(Path::to_path_buf).unwrap_or_else(std::env::temp_dir)
}

/// The file that marks a finished installation and lists what it holds.
fn stamp(site: &Path) -> PathBuf {
    site.join("fingertrack-oracles.txt")
}

fn installed(site: &Path) -> bool {
    std::fs::read_to_string(stamp(site)).is_ok_and(|s| s == PACKAGES.join("\n"))
}

struct Lock(PathBuf);

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Takes `PATH` (created exclusively); waits for another holder up to ten minutes, and breaks a
/// lock older than that (its holder died).
fn lock(path: PathBuf) -> Lock {
    let start = Instant::now();
    loop {
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(_) => return Lock(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let age = std::fs::metadata(&path)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| SystemTime::now().duration_since(t).ok())
                    .unwrap_or_default();
                if age > Duration::from_secs(600) {
                    let _ = std::fs::remove_file(&path);
                } else if start.elapsed() > Duration::from_secs(900) {
                    panic!("{} is held by another test for 15 minutes; remove it if no test runs", path.display());
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            Err(e) => panic!("cannot create the lock {}: {e}", path.display()),
        }
    }
}

fn install(python: &str, site: &Path) {
    if installed(site) {
        return;
    }
    let _lock = lock(site.with_extension("lock"));
    if installed(site) {
        return;
    }
    let staging = site.with_extension(format!("partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    eprintln!("installing the Python test oracles ({}) into {}", PACKAGES.join(", "), site.display());
    let out = Command::new(python)
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-warn-script-location", "--target"])
        .arg(&staging)
        .args(PACKAGES)
        .env("PIP_ROOT_USER_ACTION", "ignore")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python} -m pip ({e})"));
    assert!(
        out.status.success(),
        "installing the Python test oracles failed ({python} -m pip install --target {} {}); they need pip \
         (`{python} -m ensurepip`, or Debian's python3-pip) and access to PyPI:\n{}",
        staging.display(),
        PACKAGES.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(stamp(&staging), PACKAGES.join("\n")).expect("write the oracles' stamp");
    let _ = std::fs::remove_dir_all(site);
    std::fs::rename(&staging, site).unwrap_or_else(|e| panic!("cannot move {} to {}: {e}", staging.display(), site.display()));
}
