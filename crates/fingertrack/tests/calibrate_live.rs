//! `fingertrack calibrate --live` on loopback: a simulated calibration motion (fingertrack-sim)
//! replayed over UDP to the binary, which guides through the steps and stops by itself when they
//! are well determined; the profile it writes is the offline `calibrate` of the frames up to
//! where it stopped. Also: the optional thumb-bending step on request, the no-target hint,
//! Ctrl-C and --timeout, bad datagrams counted.

use fingertrack_core::profile::Profile;
use fingertrack_dtrack::{Frame, RecordingReader, write_frame};
use fingertrack_sim::{HandKind, Realism, Scenario, simulate};
use std::io::BufReader;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod support;
use support::{bin, free_udp_port, sigint};

fn tmpdir(name: &str) -> PathBuf {
    support::tmpdir("calibrate-live", name)
}

/// Starts `fingertrack` with stderr read line by line on a thread (stdout null).
fn spawn(cmd: &mut Command) -> (Child, mpsc::Receiver<String>) {
    support::spawn(cmd.stdout(Stdio::null()))
}

fn datagram(frame: &Frame) -> Vec<u8> {
    let mut out = Vec::new();
    write_frame(&mut out, frame);
    out
}

fn wait_for(rx: &mpsc::Receiver<String>, what: &str, seen: &mut Vec<String>) {
    let deadline = Instant::now() + Duration::from_secs(300);
    while Instant::now() < deadline {
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(100)) {
            let hit = line.contains(what);
            seen.push(line);
            if hit {
                return;
            }
        }
    }
    panic!("no {what:?} on stderr; got {seen:#?}");
}

/// Waits (at most 300 s: the every-step replay re-fits the curl on each progress check) for the child to end by itself; SIGINT and a failure if it does not.
fn wait_exit(child: &mut Child) -> ExitStatus {
    let deadline = Instant::now() + Duration::from_secs(300);
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    sigint(child);
    let _ = child.wait();
    panic!("calibrate --live did not stop by itself");
}

/// The receive queue (bytes) of the UDP socket bound to 127.0.0.1:`port`, from the kernel's
/// socket table (`/proc/net/udp`, Linux); `None` when there is no such socket (the receiver has
/// stopped) or no table.
fn receive_queue(port: u16) -> Option<u64> {
    let table = std::fs::read_to_string("/proc/net/udp").ok()?;
    let local = format!("0100007F:{port:04X}");
    table.lines().skip(1).find_map(|line| {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if *fields.get(1)? != local {
            return None;
        }
        u64::from_str_radix(fields.get(4)?.split(':').nth(1)?, 16).ok()
    })
}

/// Sends the datagrams to the port as fast as the receiver takes them: before every eighth
/// datagram it waits while the receiver's socket holds more than a quarter of a default receive
/// buffer (the kernel drops what does not fit, and a receiver evaluating the whole fit falls
/// behind any fixed pace on a loaded machine). Where the kernel's socket table cannot be read, it
/// sends one datagram a millisecond.
fn send_all(port: u16, datagrams: &[Vec<u8>]) {
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let buffer: u64 = std::fs::read_to_string("/proc/sys/net/core/rmem_default").ok().and_then(|t| t.trim().parse().ok()).unwrap_or(212_992);
    let table = receive_queue(port).is_some();
    for (i, d) in datagrams.iter().enumerate() {
        if !table {
            std::thread::sleep(Duration::from_millis(1));
        } else if i % 8 == 0 {
            // The receiver may have stopped (its socket gone: no queue): then nothing waits.
            let deadline = Instant::now() + Duration::from_secs(120);
            while receive_queue(port).is_some_and(|q| q > buffer / 4) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        // The receiver may have stopped already (that is what is tested): ignore refusals.
        let _ = tx.send_to(d, ("127.0.0.1", port));
    }
}

fn live_command(d: &Path, port: u16, extra: &[&str]) -> Command {
    let mut c = bin();
    c.args(["calibrate", "--live", "--device"])
        .arg(d.join("device.toml"))
        .arg("--input")
        .arg(format!("udp:127.0.0.1:{port}"))
        .arg("--out")
        .arg(d.join("live.toml"))
        .arg("--record")
        .arg(d.join("rec.dtrack"))
        .args(extra);
    c
}

/// Runs a live calibration over the datagrams; returns its stderr, exit status and the frame it
/// said it stopped at.
fn run_live(d: &Path, datagrams: &[Vec<u8>], extra: &[&str]) -> (String, ExitStatus, Option<u64>) {
    let port = free_udp_port();
    let (mut child, lines) = spawn(&mut live_command(d, port, extra));
    let mut seen = Vec::new();
    wait_for(&lines, "listening for DTrack datagrams", &mut seen);
    send_all(port, datagrams);
    let status = wait_exit(&mut child);
    seen.extend(lines.iter());
    let stderr = seen.join("\n");
    let stop = stderr.lines().find_map(|l| l.strip_prefix("stopped at frame ")).and_then(|r| r.split(':').next()).and_then(|n| n.parse().ok());
    (stderr, status, stop)
}

/// The offline `calibrate` of `frames` (written as a recording); its profile.
fn offline(d: &Path, name: &str, frames: &[&Frame]) -> Profile {
    let path = d.join(format!("{name}.dtrack"));
    let bytes: Vec<u8> = frames.iter().flat_map(|f| datagram(f)).collect();
    std::fs::write(&path, bytes).unwrap();
    let out = d.join(format!("{name}.toml"));
    let o = bin().args(["calibrate", "--device"]).arg(d.join("device.toml")).arg("--input").arg(&path).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    load(&out)
}

fn load(path: &Path) -> Profile {
    Profile::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Every number of two profiles within `tol` (mm; the rotations' entries too).
fn assert_profiles_close(a: &Profile, b: &Profile, tol: f64) {
    assert_eq!(a.hands.len(), b.hands.len());
    for (x, y) in a.hands.iter().zip(&b.hands) {
        let fx: [f64; 12] = [x.hand_in_target.rotation.to_cols_array().as_slice(), x.hand_in_target.translation.to_array().as_slice()].concat().try_into().unwrap();
        let fy: [f64; 12] = [y.hand_in_target.rotation.to_cols_array().as_slice(), y.hand_in_target.translation.to_array().as_slice()].concat().try_into().unwrap();
        for (u, v) in fx.iter().zip(&fy) {
            assert!((u - v).abs() <= tol, "hand frame {fx:?} vs {fy:?}");
        }
        assert_eq!(x.long_fingers.len(), y.long_fingers.len());
        for (f, g) in x.long_fingers.iter().zip(&y.long_fingers) {
            assert_eq!(f.finger, g.finger);
            assert!(f.geometry.mcp.distance(g.geometry.mcp) <= tol, "{:?} MCP {} vs {}", f.finger, f.geometry.mcp, g.geometry.mcp);
            for (l, m) in f.geometry.lengths.iter().zip(&g.geometry.lengths) {
                assert!((l - m).abs() <= tol, "{:?} lengths {:?} vs {:?}", f.finger, f.geometry.lengths, g.geometry.lengths);
            }
        }
        let (t, u) = (x.thumb.as_ref().unwrap(), y.thumb.as_ref().unwrap());
        assert!(t.geometry.cmc.distance(u.geometry.cmc) <= tol, "CMC {} vs {}", t.geometry.cmc, u.geometry.cmc);
        for (l, m) in t.geometry.lengths.iter().zip(&u.geometry.lengths) {
            assert!((l - m).abs() <= tol, "thumb lengths {:?} vs {:?}", t.geometry.lengths, u.geometry.lengths);
        }
    }
}

/// Six time slots (the paper's schedule), the default 14 s calibration, then 3 s of free motion
/// as trailing frames that must never reach the calibration; three bad datagrams among them.
/// The live guide walks through the sprawl and the circling, stops by itself before the
/// calibration motion ends, and its profile is the offline calibration of the frames up to the
/// frame it stopped at (and of its own recording of the raw input).
#[test]
fn stops_by_itself_when_the_required_steps_are_done_and_matches_offline() {
    let d = tmpdir("required");
    let s = Scenario { seed: 7, rate_hz: 60.0, tracking_s: 3.0, ..Scenario::default() };
    let sim = simulate(&s);
    std::fs::write(d.join("device.toml"), &sim.device_toml).unwrap();
    let mut datagrams: Vec<Vec<u8>> = sim.calibration.iter().chain(&sim.tracking).map(datagram).collect();
    for (i, bad) in [&b"hello\r\n"[..], b"fr -3\r\n3d 0\r\n", &[0xff, 0x00, 0x17]].into_iter().enumerate() {
        datagrams.insert(50 + 100 * i, bad.to_vec());
    }
    let (stderr, status, stop) = run_live(&d, &datagrams, &[]);
    assert!(status.success(), "exit {status:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let stop = stop.unwrap_or_else(|| panic!("no 'stopped at frame' line: {stderr}"));
    let last_calibration = sim.calibration.last().unwrap().number;
    eprintln!("six slots: stopped at frame {stop}, {} of {} calibration frames", stop + 1 - sim.calibration[0].number, sim.calibration.len());
    assert!(stop < last_calibration, "stopped at {stop}, the calibration motion ends at {last_calibration}: {stderr}");
    // Progress mentions each step, tells when it is done and what comes next.
    for needle in [
        "now: finger sprawl",
        "✓ finger sprawl is well determined",
        "next: thumb circling",
        "✓ thumb circling is well determined",
        "every required step is done",
        "thumb bending (optional, add it with --steps thumb-bending)",
        "3 rejected",
    ] {
        assert!(stderr.contains(needle), "no {needle:?} in {stderr}");
    }
    // Progress lines per step (not a terminal: one per change), their percentages increasing.
    let sprawl: Vec<&str> = stderr.lines().filter(|l| l.trim_start().starts_with("finger sprawl ") && l.contains('[')).collect();
    assert!(sprawl.len() >= 3, "{sprawl:#?}");
    // The final report lists the steps.
    assert!(stderr.contains("steps found in the recording:"), "{stderr}");
    // The same profile as offline, from the frames up to the stop.
    let live = load(&d.join("live.toml"));
    let used: Vec<&Frame> = sim.calibration.iter().chain(&sim.tracking).filter(|f| f.number <= stop).collect();
    let reference = offline(&d, "upto", &used);
    assert_profiles_close(&live, &reference, 1e-9);
    // Its own recording holds exactly what it used: the same profile again.
    let o = bin()
        .args(["calibrate", "--device"])
        .arg(d.join("device.toml"))
        .arg("--input")
        .arg(d.join("rec.dtrack"))
        .arg("--out")
        .arg(d.join("rec.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_profiles_close(&live, &load(&d.join("rec.toml")), 1e-9);
    // The recording is framed: every datagram comes back as it was, the three bad ones too
    // (two without an `fr` line, one with `fr -3`).
    let mut r = RecordingReader::new(BufReader::new(std::fs::File::open(d.join("rec.dtrack")).unwrap()));
    let mut recorded = 0;
    while r.next_datagram().unwrap().is_some() {
        recorded += 1;
    }
    assert!(r.is_framed());
    assert_eq!(recorded, used.len() + 3, "the good datagrams up to the stop and the three bad ones");
    let raw = std::fs::read(d.join("rec.dtrack")).unwrap();
    assert!(raw.windows(5).any(|w| w == b"hello") && raw.windows(3).any(|w| w == [0xff, 0x00, 0x17]), "bad datagrams recorded as received");
}

/// Passive markers with the thumb-bending step at the end of the motion: with only the required
/// steps the guide stops before the bending starts; with `--steps thumb-bending` it waits for it,
/// and the profile has the two thumb links measured (unequal), equal to the offline calibration.
#[test]
fn waits_for_the_optional_thumb_bending_step_when_asked() {
    let d = tmpdir("bending");
    // A realistic hand: its thumb's metacarpal is about 1.5× the proximal (the model hand's are equal).
    let s = Scenario { seed: 3, rate_hz: 60.0, tracking_s: 2.0, calibration_thumb_bend_s: 5.0, hand: HandKind::Realistic(Realism::FULL), ..Scenario::default() }.passive();
    let sim = simulate(&s);
    std::fs::write(d.join("device.toml"), &sim.device_toml).unwrap();
    let datagrams: Vec<Vec<u8>> = sim.calibration.iter().chain(&sim.tracking).map(datagram).collect();
    let first = sim.calibration[0].number;
    let bend_starts = first + (14.0 * 60.0) as u64;
    let last_calibration = sim.calibration.last().unwrap().number;

    let (stderr, status, stop) = run_live(&d, &datagrams, &[]);
    assert!(status.success(), "{stderr}");
    let stop = stop.unwrap();
    eprintln!("passive, required steps: stopped at frame {stop} (bending from {bend_starts})");
    assert!(stop < bend_starts, "{stop} ≥ {bend_starts}: {stderr}");

    let (stderr, status, stop) = run_live(&d, &datagrams, &["--steps", "thumb-bending"]);
    assert!(status.success(), "{stderr}");
    let stop = stop.unwrap();
    eprintln!("passive, with thumb bending: stopped at frame {stop} (bending {bend_starts}–{last_calibration})");
    assert!(stop > bend_starts && stop < last_calibration, "{stop}: {stderr}");
    for needle in ["next: thumb bending", "✓ thumb bending is well determined", "every selected step is done", "applied"] {
        assert!(stderr.contains(needle), "no {needle:?} in {stderr}");
    }
    let live = load(&d.join("live.toml"));
    let thumb = live.hands[0].thumb.as_ref().unwrap();
    let [metacarpal, proximal, _] = thumb.geometry.lengths;
    let truth = sim.hand.thumb.unwrap().lengths;
    eprintln!("thumb links: metacarpal {metacarpal:.1} mm, proximal {proximal:.1} mm; simulated {:.1}, {:.1} mm", truth[0], truth[1]);
    assert!((metacarpal - proximal).abs() > 5.0, "links measured, not split equally: {:?}", thumb.geometry.lengths);
    assert!((metacarpal - truth[0]).abs() < 3.0 && (proximal - truth[1]).abs() < 3.0, "{:?} vs {truth:?}", thumb.geometry.lengths);
    let used: Vec<&Frame> = sim.calibration.iter().filter(|f| f.number <= stop).collect();
    assert_profiles_close(&live, &offline(&d, "upto", &used), 1e-9);
}

/// A device naming the wrong target id: a hint with the id it expects and the ids that come;
/// Ctrl-C ends it with the steps so far and a one-line reason, no profile; bad datagrams counted.
#[test]
fn no_target_gives_a_hint_and_ctrl_c_ends_without_a_profile() {
    let d = tmpdir("target");
    let s = Scenario { seed: 4, rate_hz: 60.0, tracking_s: 0.5, calibration_s: 4.0, ..Scenario::default() };
    let sim = simulate(&s);
    assert!(sim.device_toml.contains("target = 0"), "{}", sim.device_toml);
    std::fs::write(d.join("device.toml"), sim.device_toml.replace("target = 0", "target = 5")).unwrap();
    let port = free_udp_port();
    let (mut child, lines) = spawn(&mut live_command(&d, port, &[]));
    let mut seen = Vec::new();
    wait_for(&lines, "listening for DTrack datagrams", &mut seen);
    let mut datagrams: Vec<Vec<u8>> = sim.calibration.iter().map(datagram).collect();
    datagrams.insert(10, b"6d 1 [0 1.0][1 2]\r\n".to_vec());
    send_all(port, &datagrams);
    wait_for(&lines, "hint:", &mut seen);
    let hint = seen.last().unwrap().clone();
    assert!(hint.contains("6d body id 5") && hint.contains("bodies seen: 0"), "{hint}");
    sigint(&child);
    let status = child.wait().unwrap();
    seen.extend(lines.iter());
    let stderr = seen.join("\n");
    assert!(!status.success(), "{stderr}");
    assert!(stderr.contains("stopped (signal)"), "{stderr}");
    assert!(stderr.contains(&format!("{} datagrams read, 1 rejected", datagrams.len())), "{stderr}");
    assert!(stderr.contains("never seen") && stderr.contains("no profile written"), "{stderr}");
    assert!(stderr.contains("finger sprawl: missing"), "{stderr}");
    assert!(!d.join("live.toml").exists());
}

/// Only the sprawl arrives: --timeout ends the run; the steps so far say the circling is
/// missing and what to do; no profile. Wrong combinations of arguments get a one-line reason.
#[test]
fn timeout_with_a_step_missing_and_argument_errors() {
    let d = tmpdir("timeout");
    let s = Scenario { seed: 5, rate_hz: 60.0, tracking_s: 0.5, ..Scenario::default() };
    let sim = simulate(&s);
    std::fs::write(d.join("device.toml"), &sim.device_toml).unwrap();
    let sprawl: Vec<Vec<u8>> = sim.calibration.iter().take(8 * 60).map(datagram).collect();
    let port = free_udp_port();
    let (mut child, lines) = spawn(&mut live_command(&d, port, &["--timeout", "3"]));
    let mut seen = Vec::new();
    wait_for(&lines, "listening for DTrack datagrams", &mut seen);
    send_all(port, &sprawl);
    let status = wait_exit(&mut child);
    seen.extend(lines.iter());
    let stderr = seen.join("\n");
    assert!(!status.success(), "{stderr}");
    assert!(stderr.contains("stopped (--timeout)"), "{stderr}");
    assert!(stderr.contains("✓ finger sprawl is well determined"), "{stderr}");
    assert!(stderr.contains("thumb circling: missing") || stderr.contains("thumb circling: 0 %"), "{stderr}");
    assert!(stderr.contains("no profile written"), "{stderr}");

    let run = |args: &[&str]| {
        let o = bin().arg("calibrate").arg("--device").arg(d.join("device.toml")).args(args).arg("--out").arg(d.join("x.toml")).output().unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    assert!(run(&["--live", "--input", "calib.dtrack"]).contains("--live listens"));
    assert!(run(&["--input", "udp:127.0.0.1:9"]).contains("needs --live"));
    assert!(run(&["--input", "calib.dtrack", "--timeout", "3"]).contains("are for --live"));
    let e = run(&["--live", "--input", "udp:127.0.0.1:0", "--steps", "fist"]);
    assert!(e.contains("unknown step \"fist\"") && e.contains("thumb-bending"), "{e}");
}

/// Two hands in one stream, calibrated one after the other (right, then left): the lines carry
/// each hand's name, the guide waits for both and stops by itself, before the left hand's motion
/// ends; the two-hand profile equals the offline calibration up to there.
#[test]
fn two_hands_are_guided_until_both_are_done() {
    let d = tmpdir("pair");
    let s = Scenario { seed: 2, rate_hz: 60.0, tracking_s: 1.0, ..Scenario::default() };
    let sim = fingertrack_sim::simulate_pair(&s);
    std::fs::write(d.join("device.toml"), &sim.device_toml).unwrap();
    // One session: the right hand's calibration, then the left's, then both tracked.
    assert_eq!(sim.calibrations.len(), 2);
    let calibration: Vec<&Frame> = sim.calibrations.iter().flat_map(|c| &c.frames).collect();
    let datagrams: Vec<Vec<u8>> = calibration.iter().copied().chain(&sim.tracking).map(datagram).collect();
    let (stderr, status, stop) = run_live(&d, &datagrams, &[]);
    assert!(status.success(), "{stderr}");
    let stop = stop.unwrap();
    let last = calibration.last().unwrap().number;
    let left_starts = sim.calibrations[1].frames[0].number;
    eprintln!("two hands: stopped at frame {stop} (left hand's calibration from {left_starts} to {last})");
    assert!(stop > left_starts && stop < last, "{stop}: {stderr}");
    for needle in ["hand \"right\": ✓ thumb circling is well determined", "hand \"left\": ✓ thumb circling is well determined", "hand \"left\": now: finger sprawl"] {
        assert!(stderr.contains(needle), "no {needle:?} in {stderr}");
    }
    let live = load(&d.join("live.toml"));
    assert_eq!(live.hands.iter().map(|h| h.name.as_str()).collect::<Vec<_>>(), ["right", "left"]);
    let used: Vec<&Frame> = calibration.iter().copied().filter(|f| f.number <= stop).collect();
    assert_profiles_close(&live, &offline(&d, "upto", &used), 1e-9);
}

/// Every calibration step, the optional ones included, in one session (passive markers, a realistic hand strapped with its own
/// marker offsets and tip radii): sprawl 0–8 s, circling 8–14 s, thumb bending 14–19 s, tip
/// hold 19–39 s, curl 39–59 s, press and pinch 59–86 s. With `--steps all` the guide walks
/// through them in order and stops by itself after the pinch is well determined, before the
/// recording ends; its profile is the offline calibration of the frames up to the stop and has
/// what the optional steps measure: phalanx proportions that are not φ's, each long finger's own
/// coupling, tip radii off the default ones, and marker offsets and tip radii within 1 mm of the
/// simulated ones. With `--steps required` it stops right after the circling, as without the later steps.
#[test]
fn guides_through_every_step_and_stops_after_the_last() {
    let d = tmpdir("all");
    let s = Scenario {
        seed: 1,
        rate_hz: 60.0,
        tracking_s: 1.0,
        // The durations of docs/calibration.md, "How long: a session in 75 s" (flat hold aside):
        // 14 s sprawl and circling, 5 s bending, 16 s tip hold + 16 s curl, 20 s press and pinch.
        calibration_thumb_bend_s: 5.0,
        calibration_curl_s: 32.0,
        calibration_contact_s: 20.0,
        hand: HandKind::Realistic(Realism::STRAPPED),
        ..Scenario::default()
    }
    .passive();
    let sim = simulate(&s);
    std::fs::write(d.join("device.toml"), &sim.device_toml).unwrap();
    let datagrams: Vec<Vec<u8>> = sim.calibration.iter().chain(&sim.tracking).map(datagram).collect();
    let first = sim.calibration[0].number;
    let at = |seconds: f64| first + (seconds * 60.0) as u64;
    let last_calibration = sim.calibration.last().unwrap().number;

    let port = free_udp_port();
    let (mut child, lines) = spawn(&mut live_command(&d, port, &["--steps", "all"]));
    let mut seen = Vec::new();
    wait_for(&lines, "listening for DTrack datagrams", &mut seen);
    send_all(port, &datagrams);
    let status = wait_exit(&mut child);
    seen.extend(lines.iter());
    let stderr = seen.join("\n");
    assert!(status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let stop: u64 = stderr.lines().find_map(|l| l.strip_prefix("stopped at frame ")).and_then(|r| r.split(':').next()).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{stderr}"));
    eprintln!("all steps: stopped at frame {stop} (contact step {}–{last_calibration})", at(51.0));
    assert!(stop > at(51.0) && stop < last_calibration, "{stop}: {stderr}");
    // In order, each announced with its instruction and then as well determined.
    let mut from = 0;
    for needle in [
        "now: finger sprawl",
        "✓ finger sprawl is well determined",
        "next: thumb circling",
        "next: thumb bending",
        "next: finger tip hold — one finger at a time, hold its middle phalanx straight",
        "✓ finger tip hold is well determined → outer phalanx + marker offset",
        "next: finger curl — curl all fingers",
        "✓ finger curl is well determined → phalanges",
        "next: tip press — hand flat on the table, fingers straight and together",
        "✓ tip press is well determined",
        "next: pinch — in the air, the thumb's pad against the pad of the straight index",
        "✓ pinch is well determined",
        "every selected step is done",
    ] {
        let Some(i) = stderr[from..].find(needle) else { panic!("no {needle:?} after byte {from} in {stderr}") };
        from += i + needle.len();
    }
    assert!(!stderr.contains("moving on:"), "{stderr}");
    // What the hand is doing, named by each step's signature in the samples, in order, and
    // whether it can be used.
    let mut from = 0;
    for needle in [
        "you seem to be doing the finger sprawl: usable",
        "you seem to be doing the thumb circling: usable",
        "you seem to be doing the thumb bending: usable",
        "you seem to be doing the finger tip hold (index): usable",
        "you seem to be doing the finger curl: usable",
        "you seem to be doing the tip press or the pinch: usable",
    ] {
        let Some(i) = stderr[from..].find(needle) else { panic!("no {needle:?} after byte {from} in {stderr}") };
        from += i + needle.len();
    }
    // The final report: every step done, in the recorded order.
    let report = &stderr[stderr.find("steps found in the recording:").expect("report")..];
    let mut from = 0;
    for step in ["finger sprawl: done", "thumb circling: done", "thumb bending (optional): done", "finger tip hold (optional): done", "finger curl (optional): done", "tip press (optional): done", "pinch (optional): done"] {
        let Some(i) = report[from..].find(step) else { panic!("no {step:?} in order in {report}") };
        from += i + step.len();
    }
    // The live profile is the offline calibration of the frames up to the stop.
    let live = load(&d.join("live.toml"));
    let used: Vec<&Frame> = sim.calibration.iter().filter(|f| f.number <= stop).collect();
    let reference = offline(&d, "upto", &used);
    assert_profiles_close(&live, &reference, 1e-9);
    let (h, r) = (&live.hands[0], &reference.hands[0]);
    let phi = fingertrack_core::long_finger::PHI;
    for (f, g) in h.long_fingers.iter().zip(&r.long_fingers) {
        let [l1, l2, l3] = f.geometry.lengths;
        eprintln!("  {:<6} lengths {l1:.1}/{l2:.1}/{l3:.1} mm (ratios {:.2}, {:.2}; φ {phi:.3}), coupling {:?}", f.finger, l1 / l2, l2 / l3, f.coupling);
        assert!((l1 / l2 - phi).abs() > 0.01 || (l2 / l3 - phi).abs() > 0.01, "{:?}: φ lengths {:?}", f.finger, f.geometry.lengths);
        assert!(f.coupling.is_some(), "{:?}: no coupling of its own", f.finger);
        assert_eq!(f.coupling, g.coupling);
        assert!((f.geometry.tip_offset - g.geometry.tip_offset).abs() < 1e-9 && (f.tip_radius - g.tip_radius).abs() < 1e-9);
    }
    for finger in fingertrack_core::Finger::ALL {
        let (o, radius) = match finger {
            fingertrack_core::Finger::Thumb => (h.thumb.unwrap().geometry.tip_offset, h.thumb.unwrap().tip_radius),
            _ => (h.long_finger(finger).unwrap().geometry.tip_offset, h.long_finger(finger).unwrap().tip_radius),
        };
        let (true_o, true_r) = (sim.hand.tip_offset(finger).unwrap(), sim.hand.tip_radius(finger));
        eprintln!("  {finger:<6} offset {o:.2} mm (true {true_o:.2}, nominal 6), radius {radius:.2} mm (true {true_r:.2}, default {})", finger.default_tip_radius_mm());
        // A fitted offset within two SDs of the nominal keeps the nominal (docs/method.md, the
        // contact step), so the offset is held to the truth only; the radius has no such rule.
        assert!(radius != finger.default_tip_radius_mm(), "{finger}: default radius kept");
        assert!((o - true_o).abs() < 1.0 && (radius - true_r).abs() < 1.0, "{finger}: offset {o:.2} vs {true_o:.2}, radius {radius:.2} vs {true_r:.2}");
    }

    // Only the required steps: it stops right after the circling, before the thumb bending.
    let (stderr, status, stop) = run_live(&d, &datagrams, &[]);
    assert!(status.success(), "{stderr}");
    let stop = stop.unwrap();
    eprintln!("all steps recorded, required asked: stopped at frame {stop} (bending from {})", at(14.0));
    assert!(stop > at(8.0) && stop < at(14.0), "{stop}: {stderr}");
    assert!(stderr.contains("finger curl (optional, add it with --steps finger-curl)"), "{stderr}");
}

/// The frame counter is watched as `track` watches it: frames lost on the way are counted, a
/// stray far jump is an outlier (counted, not a restart); and Ctrl-C first uses the datagrams
/// already received: every datagram sent while the process was stopped is read.
#[test]
#[cfg(target_os = "linux")]
fn counter_gaps_and_outliers_are_counted_and_ctrl_c_drains_the_socket() {
    let d = tmpdir("counter");
    let s = Scenario { seed: 6, rate_hz: 60.0, tracking_s: 0.5, ..Scenario::default() };
    let sim = simulate(&s);
    std::fs::write(d.join("device.toml"), &sim.device_toml).unwrap();
    let frames: Vec<&Frame> = sim.calibration.iter().take(300).collect();
    assert!(frames.windows(2).all(|w| w[1].number == w[0].number + 1), "consecutive frame numbers");
    // Frames 100 to 104 lost on the way; one stray counter among the rest.
    let mut datagrams: Vec<Vec<u8>> = frames.iter().enumerate().filter(|(i, _)| !(100..105).contains(i)).map(|(_, f)| datagram(f)).collect();
    let mut stray = frames[150].clone();
    stray.number = 999_999_999;
    datagrams.insert(150, datagram(&stray));
    let port = free_udp_port();
    let (mut child, lines) = spawn(&mut live_command(&d, port, &[]));
    let mut seen = Vec::new();
    wait_for(&lines, "listening for DTrack datagrams", &mut seen);
    let pid = child.id() as libc::pid_t;
    // SAFETY: stopping, interrupting and continuing our own child.
    unsafe {
        assert_eq!(libc::kill(pid, libc::SIGSTOP), 0);
    }
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    for dg in &datagrams {
        tx.send_to(dg, ("127.0.0.1", port)).unwrap();
    }
    // SAFETY: as above.
    unsafe {
        assert_eq!(libc::kill(pid, libc::SIGINT), 0);
        assert_eq!(libc::kill(pid, libc::SIGCONT), 0);
    }
    let _ = wait_exit(&mut child);
    seen.extend(lines.iter());
    let stderr = seen.join("\n");
    assert!(stderr.contains("stopped (signal)"), "{stderr}");
    let input = stderr.lines().find(|l| l.starts_with("input: ")).unwrap_or_else(|| panic!("{stderr}"));
    for needle in [
        format!("{} datagrams read, 0 rejected", datagrams.len()),
        " 0 dropped by the kernel".to_string(),
        ", 5 frames missing in the counter".to_string(),
        ", 1 counter outliers skipped, 0 counter restarts".to_string(),
    ] {
        assert!(input.contains(&needle), "no {needle:?} in {input:?}:\n{stderr}");
    }
}
