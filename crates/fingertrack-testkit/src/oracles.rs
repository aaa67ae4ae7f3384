//! Python test oracles, installed by the tests themselves.
//!
//! [`install`] runs `python3 -m pip install --target target/python-oracles/<name>-py<X.Y> <pins>`
//! once per target directory: later runs reuse the directory (a stamp file lists what it holds,
//! so changed pins install again). The install goes into a staging directory that is renamed into
//! place when complete, under a lock file, so test binaries running at the same time neither
//! install over each other nor see a half-installed package. Needs Python 3 with pip and access
//! to PyPI on the first run; `FINGERTRACK_PYTHON` names another interpreter than `python3`.

use std::fs::OpenOptions;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant, SystemTime};

/// The Python interpreter: `FINGERTRACK_PYTHON`, else `python3`.
pub fn python() -> String {
    std::env::var("FINGERTRACK_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// An interpreter and the directory that holds the installed oracles.
#[derive(Clone, Debug)]
pub struct Oracles {
    pub python: String,
    pub site: PathBuf,
}

impl Oracles {
    /// The interpreter with `PYTHONPATH` = the oracles' directory, then any `PYTHONPATH` already set.
    pub fn command(&self) -> Command {
        let mut c = Command::new(&self.python);
        let mut paths = vec![self.site.clone()];
        if let Some(old) = std::env::var_os("PYTHONPATH") {
            paths.extend(std::env::split_paths(&old));
        }
        c.env("PYTHONPATH", std::env::join_paths(paths).expect("PYTHONPATH")).env("PYTHONDONTWRITEBYTECODE", "1");
        c
    }

    /// Runs `script` (Python source, `-c`) with `args`; its standard output. Panics with both
    /// outputs when it fails.
    pub fn run(&self, script: &str, args: &[String]) -> String {
        let out = self.command().arg("-c").arg(script).args(args).output().unwrap_or_else(|e| panic!("cannot run {}: {e}", self.python));
        assert!(
            out.status.success(),
            "the Python oracle failed:\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).expect("the oracle prints UTF-8")
    }
}

/// The oracles `pins` (pip requirement strings, e.g. `"c3d==0.6.0"`) under the name `name`,
/// installed on first use. Panics with what to do when Python, pip or PyPI is missing.
pub fn install(name: &str, pins: &[&str]) -> Oracles {
    let python = python();
    let version = Command::new(&python)
        .args(["-c", "import sys; print('%d.%d' % sys.version_info[:2])"])
        .output()
        .unwrap_or_else(|e| panic!("the Python test oracles need Python 3: cannot run {python} ({e}); set FINGERTRACK_PYTHON to another interpreter"));
    assert!(version.status.success(), "{python} does not run: {}", String::from_utf8_lossy(&version.stderr));
    let version = String::from_utf8_lossy(&version.stdout).trim().to_string();
    let root = target_dir().join("python-oracles");
    std::fs::create_dir_all(&root).unwrap_or_else(|e| panic!("cannot create {}: {e}", root.display()));
    let site = root.join(format!("{name}-py{version}"));
    let want = pins.join("\n");
    if !installed(&site, &want) {
        let _lock = Lock::take(site.with_extension("lock"));
        if !installed(&site, &want) {
            pip_install(&python, &site, pins);
        }
    }
    Oracles { python, site }
}

/// The target directory: `CARGO_TARGET_DIR`, else the one holding the running test binary
/// (`…/target/release/deps/NAME` → `…/target`).
fn target_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("CARGO_TARGET_DIR") {
        return PathBuf::from(d);
    }
    let exe = std::env::current_exe().expect("the test binary's path");
    exe.ancestors().nth(3).map(Path::to_path_buf).unwrap_or_else(std::env::temp_dir)
}

/// The file that marks a finished installation and lists what it holds.
fn stamp(site: &Path) -> PathBuf {
    site.join("fingertrack-oracles.txt")
}

fn installed(site: &Path, want: &str) -> bool {
    std::fs::read_to_string(stamp(site)).is_ok_and(|s| s == want)
}

/// A lock file, created exclusively and removed on drop.
struct Lock(PathBuf);

impl Lock {
    /// Waits for another holder up to 15 minutes; breaks a lock older than 10 (its holder died).
    fn take(path: PathBuf) -> Lock {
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
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn pip_install(python: &str, site: &Path, pins: &[&str]) {
    let staging = site.with_extension(format!("partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    eprintln!("installing the Python test oracles ({}) into {}", pins.join(", "), site.display());
    let out = Command::new(python)
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-warn-script-location", "--no-warn-conflicts", "--no-input", "--target"])
        .arg(&staging)
        .args(pins)
        .env("PIP_ROOT_USER_ACTION", "ignore")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python} -m pip ({e}): install Python 3 with pip"));
    assert!(
        out.status.success(),
        "installing the Python test oracles failed ({python} -m pip install --target {} {}); they need pip \
         (`{python} -m ensurepip`, or Debian's python3-pip) and access to PyPI:\n{}",
        staging.display(),
        pins.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(stamp(&staging), pins.join("\n")).expect("write the oracles' stamp");
    let _ = std::fs::remove_dir_all(site);
    std::fs::rename(&staging, site).unwrap_or_else(|e| panic!("cannot move {} to {}: {e}", staging.display(), site.display()));
}
