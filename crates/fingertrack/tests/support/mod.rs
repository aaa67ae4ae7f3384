//! Helpers shared by the tests that run the `fingertrack` binary against loopback UDP
//! (`live.rs`, `calibrate_live.rs`, `hostile.rs`, `files.rs`, `mocap_input.rs`). Each test file
//! uses only some of them.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fingertrack"))
}

/// `fingertrack track` with the device file and profile in `d`, reading `input` (a recording or
/// `udp:ADDR:PORT`); the caller adds the outputs.
pub fn track_command(d: &Path, input: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = bin();
    c.args(["track", "--device"]).arg(d.join("device.toml")).arg("--profile").arg(d.join("profile.toml")).arg("--input").arg(input);
    c
}

/// A fresh, empty directory `fingertrack-<suite>-<pid>-<name>` under the system's temp dir.
pub fn tmpdir(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fingertrack-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A free UDP port on 127.0.0.1 (bound and released; the OS does not hand it out again at once).
pub fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Starts `cmd` with its stderr piped and read line by line on a thread (stdout as the caller
/// set it up).
pub fn spawn(cmd: &mut Command) -> (Child, mpsc::Receiver<String>) {
    let mut child = cmd.stderr(Stdio::piped()).spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(|l| l.ok()) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx)
}

/// Ctrl-C for a child.
pub fn sigint(child: &Child) {
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
}

/// `fingertrack simulate` (passive markers, `duration_s` of tracking) and `fingertrack calibrate`
/// into `d`: device.toml, calib.dtrack, track.dtrack, truth.jsonl and profile.toml.
pub fn simulated_session(d: &Path, seed: u64, duration_s: f64) {
    let o = bin()
        .args(["simulate", "--out"])
        .arg(d)
        .args(["--seed", &seed.to_string(), "--duration", &duration_s.to_string(), "--slots", "passive"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .args(["calibrate", "--device"])
        .arg(d.join("device.toml"))
        .arg("--input")
        .arg(d.join("calib.dtrack"))
        .arg("--out")
        .arg(d.join("profile.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The datagrams of a recording, in order.
pub fn datagrams(path: &Path) -> Vec<Vec<u8>> {
    let mut r = fingertrack_dtrack::RecordingReader::new(BufReader::new(std::fs::File::open(path).unwrap()));
    let mut out = Vec::new();
    while let Some(d) = r.next_datagram().unwrap() {
        out.push(d.to_vec());
    }
    out
}
