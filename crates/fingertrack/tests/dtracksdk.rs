//! A.R.T.'s own client library reads our live `gl` stream: a small C++ driver of ours
//! (`tests/dtracksdk/gl_client.cpp`), compiled at run time against the DTrackSDK sources (C++,
//! A.R.T.'s, not part of this repository), receives `fingertrack track --replay-speed 1 --output
//! udp:127.0.0.1:PORT` and `fingertrack demo --output udp:…` over loopback and prints what the
//! SDK parsed and the joints rebuilt by the rule of A.R.T.'s finger-tracking example. For every
//! frame it received, the rebuilt joints, turned into the room by the hand pose the SDK parsed,
//! must be our JSONL joints within 0.01 mm; the index root must be the hand origin; the little
//! finger's root must lie on the +y side; `lr`, `nf`, `qu` and the hand id must be those sent.
//!
//! A.R.T.'s own `example_fingertracking` program, built unmodified from the SDK, receives one of
//! the streams too and must print the driver's joints.
//!
//! The SDK is found through `FINGERTRACK_DTRACKSDK` (its directory, holding `include/` and
//! `src/`) or at `../shared/vendor/DTrackSDK` relative to the repository root. Without it or
//! without `g++` the tests print one line and pass; with `FINGERTRACK_DTRACKSDK_REQUIRED=1` (set
//! by `.ci/run`) that is a failure.

mod support;

use fingertrack::run::calibrate_frames;
use fingertrack_core::calibrate::calibrate;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::{Finger, Side};
use fingertrack_dtrack::{GlDatagram, RecordingReader, parse_gl_datagram};
use fingertrack_sim::{Faults, HandKind, Realism, Routine, Scenario, Simulation, simulate, simulate_hand, simulate_pair, write_files};
use glam::{DMat3, DVec3};
use serde_json::Value;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use support::{bin, tmpdir};

/// The requirement: every rebuilt joint within this distance of the JSONL joint (mm).
const JOINT_TOLERANCE_MM: f64 = 0.01;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The SDK's directory, or why it cannot be used.
fn sdk_dir() -> Result<PathBuf, String> {
    let dir = match std::env::var_os("FINGERTRACK_DTRACKSDK") {
        Some(d) => PathBuf::from(d),
        None => repo_root().join("../shared/vendor/DTrackSDK"),
    };
    if !dir.join("include/DTrackSDK.hpp").is_file() || !dir.join("src/DTrackSDK.cpp").is_file() {
        return Err(format!("no DTrackSDK at {} (set FINGERTRACK_DTRACKSDK to the SDK's directory)", dir.display()));
    }
    match Command::new("g++").arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status() {
        Ok(s) if s.success() => Ok(dir),
        _ => Err("no g++ on PATH (install g++ to build the DTrackSDK client)".into()),
    }
}

/// The programs built against the SDK: our driver, and A.R.T.'s own finger-tracking example
/// (`examples/example_fingertracking.cpp`, unmodified).
struct Programs {
    driver: PathBuf,
    example: PathBuf,
}

fn g_plus_plus(dir: &Path, args: &[&std::ffi::OsStr]) -> Result<(), String> {
    let out = Command::new("g++").current_dir(dir).args(args).output().map_err(|e| format!("cannot run g++: {e}"))?;
    assert!(out.status.success(), "g++ failed building against the DTrackSDK:\n{}", String::from_utf8_lossy(&out.stderr));
    Ok(())
}

/// Compiles the SDK and both programs once per test run, into `target/…/dtracksdk/`.
fn build() -> Result<Programs, String> {
    let sdk = sdk_dir()?;
    let out_dir = Path::new(env!("CARGO_BIN_EXE_fingertrack")).parent().unwrap().join("dtracksdk");
    std::fs::create_dir_all(&out_dir).map_err(|e| format!("cannot create {}: {e}", out_dir.display()))?;
    let mut sources: Vec<PathBuf> = std::fs::read_dir(sdk.join("src"))
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "cpp"))
        .collect();
    sources.sort();
    let include = sdk.join("include");
    let common = ["-O1", "-std=c++11", "-I"].map(std::ffi::OsStr::new);
    // The SDK's objects once (g++ -c writes NAME.o into the working directory), then two links.
    let mut args: Vec<&std::ffi::OsStr> = common.to_vec();
    args.push(include.as_os_str());
    args.push("-c".as_ref());
    args.extend(sources.iter().map(|p| p.as_os_str()));
    g_plus_plus(&out_dir, &args)?;
    let objects: Vec<PathBuf> = sources.iter().map(|p| out_dir.join(p.file_stem().unwrap()).with_extension("o")).collect();
    let driver_src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/dtracksdk/gl_client.cpp");
    let example_src = sdk.join("examples/example_fingertracking.cpp");
    let (driver, example) = (out_dir.join("gl_client"), out_dir.join("example_fingertracking"));
    for (src, exe) in [(&driver_src, &driver), (&example_src, &example)] {
        let mut args: Vec<&std::ffi::OsStr> = common.to_vec();
        args.push(include.as_os_str());
        args.push(src.as_os_str());
        args.extend(objects.iter().map(|p| p.as_os_str()));
        args.push("-o".as_ref());
        args.push(exe.as_os_str());
        g_plus_plus(&out_dir, &args)?;
    }
    Ok(Programs { driver, example })
}

fn programs() -> Option<&'static Programs> {
    static BUILT: OnceLock<Result<Programs, String>> = OnceLock::new();
    match BUILT.get_or_init(build) {
        Ok(p) => Some(p),
        Err(why) => {
            assert!(std::env::var("FINGERTRACK_DTRACKSDK_REQUIRED").as_deref() != Ok("1"), "FINGERTRACK_DTRACKSDK_REQUIRED=1 but {why}");
            static SAID: std::sync::Once = std::sync::Once::new();
            SAID.call_once(|| eprintln!("skipped: the DTrackSDK client tests ({why}; FINGERTRACK_DTRACKSDK_REQUIRED=1 makes this a failure)"));
            None
        }
    }
}

/// Our driver, built against the SDK (None: the SDK or g++ is missing, said once).
fn client() -> Option<&'static Path> {
    programs().map(|p| p.driver.as_path())
}

/// What the SDK delivered: one JSON object per frame.
struct Received {
    frames: Vec<Value>,
    errors: Vec<String>,
}

/// A child process that is stopped when this goes out of scope (also when a test fails).
struct Stopped(std::process::Child);

impl Drop for Stopped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the SDK client on a free port, runs `sender` (given that port) to the end, then waits
/// for the client to finish (it stops 2 s after the last datagram).
fn receive_from(client: &Path, sender: impl FnOnce(u16)) -> Received {
    let mut child = Stopped(Command::new(client).args(["0", "2000", "300"]).stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap());
    let mut lines = BufReader::new(child.0.stdout.take().unwrap()).lines();
    let first: Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    let port = first["listening"].as_u64().expect("the client prints its port first") as u16;
    let reader = std::thread::spawn(move || lines.map_while(|l| l.ok()).collect::<Vec<String>>());
    sender(port);
    let lines = reader.join().unwrap();
    assert!(child.0.wait().unwrap().success());
    let mut r = Received { frames: Vec::new(), errors: Vec::new() };
    for l in &lines {
        let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("client line {l:?}: {e}"));
        if v.get("frame").is_some() {
            r.frames.push(v);
        } else if let Some(e) = v.get("error") {
            r.errors.push(e.to_string());
        } else {
            assert_eq!(v["errors"].as_u64(), Some(r.errors.len() as u64), "{l}");
        }
    }
    r
}

fn run_ok(cmd: &mut Command) {
    let out = cmd.stdout(Stdio::null()).output().unwrap();
    assert!(out.status.success(), "{cmd:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
}

/// The inputs of one `track` run: a simulated session written as files, and its profile (the
/// directory is removed afterwards).
struct Session {
    dir: PathBuf,
    device: DeviceConfig,
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn session(name: &str, sim: &Simulation) -> Session {
    let dir = tmpdir("dtracksdk", name);
    write_files(sim, &dir).unwrap();
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = if device.hands.len() == 1 {
        calibrate_frames(&device, &sim.calibration).unwrap()
    } else {
        Profile { hands: device.hands.iter().zip(&sim.calibrations).map(|(h, c)| calibrate(h, &c.frames).unwrap().0).collect() }
    };
    std::fs::write(dir.join("profile.toml"), profile.to_toml_string()).unwrap();
    Session { dir, device }
}

fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn read_gl(path: &Path) -> Vec<GlDatagram> {
    let mut reader = RecordingReader::new(BufReader::new(std::fs::File::open(path).unwrap()));
    let mut out = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        out.push(parse_gl_datagram(d).unwrap());
    }
    out
}

/// `fingertrack track --replay-speed 1` from the session's recording to the SDK client (and to a JSONL
/// file and a `.dtrack` copy of what was sent).
fn track_live(client: &Path, s: &Session) -> (Received, Vec<Value>, Vec<GlDatagram>) {
    track_live_also_to(client, s, &[])
}

/// [`track_live`], sending to `also` (more `--output` values) as well.
fn track_live_also_to(client: &Path, s: &Session, also: &[String]) -> (Received, Vec<Value>, Vec<GlDatagram>) {
    let d = &s.dir;
    let received = receive_from(client, |port| {
        run_ok(
            bin()
                .arg("track")
                .args(also.iter().flat_map(|o| ["--output", o.as_str()]))
                .arg("--device")
                .arg(d.join("device.toml"))
                .arg("--profile")
                .arg(d.join("profile.toml"))
                .arg("--input")
                .arg(d.join("track.dtrack"))
                .args(["--replay-speed", "1", "--output", &format!("udp:127.0.0.1:{port}"), "--output"])
                .arg(d.join("out.jsonl"))
                .arg("--output")
                .arg(d.join("sent.dtrack")),
        );
    });
    (received, read_jsonl(&d.join("out.jsonl")), read_gl(&d.join("sent.dtrack")))
}

fn vec3(v: &Value) -> DVec3 {
    let a: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    DVec3::new(a[0], a[1], a[2])
}

fn mat3(v: &Value) -> DMat3 {
    let a: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    DMat3::from_cols_array(&a.try_into().unwrap())
}

/// The worst figures of one case.
#[derive(Debug, Default)]
struct Check {
    frames: usize,
    joints: usize,
    worst_mm: f64,
    worst_index_root_mm: f64,
    worst_held_mm: f64,
    held_compared: usize,
    states: HashMap<String, usize>,
    hands_not_tracked: usize,
}

/// The hand-coordinate joints (root, middle, outer, tip) the SDK client rebuilt for one finger.
fn sdk_joints(f: &Value) -> [DVec3; 4] {
    let centre = vec3(&f["loc"]);
    let tip = centre + mat3(&f["rot"]).x_axis * f["radius"].as_f64().unwrap();
    [vec3(&f["root"]), vec3(&f["middle"]), vec3(&f["outer"]), tip]
}

/// Checks every frame the SDK received against the JSONL and the datagrams sent.
fn check(name: &str, device: &DeviceConfig, received: &Received, jsonl: &[Value], sent: &[GlDatagram]) -> Check {
    assert!(received.errors.is_empty(), "{name}: the SDK reported {:?}", received.errors);
    let by_frame: HashMap<u64, usize> = jsonl.iter().enumerate().map(|(i, v)| (v["frame"].as_u64().unwrap(), i)).collect();
    assert_eq!(sent.len(), jsonl.len(), "{name}: one datagram sent per JSONL frame");
    let mut c = Check { frames: received.frames.len(), ..Check::default() };
    // Every frame received is checked; the SDK keeps only the newest queued datagram, so a loaded
    // machine may make it skip some (a parse error would show in `errors`): at least half arrive.
    assert!(c.frames * 2 >= jsonl.len(), "{name}: the SDK received only {} of {} frames", c.frames, jsonl.len());
    // Per hand and finger slot, the last estimate in hand coordinates (what a lost finger holds).
    let mut held: HashMap<(usize, usize), [DVec3; 4]> = HashMap::new();
    let mut next_jsonl = 0;
    for frame in &received.frames {
        let number = frame["frame"].as_u64().unwrap();
        let at = *by_frame.get(&number).unwrap_or_else(|| panic!("{name}: the SDK received frame {number}, not in the JSONL"));
        // Walk the JSONL up to this frame, keeping the held estimates up to date.
        while next_jsonl < at {
            update_held(&mut held, device, &jsonl[next_jsonl], &sent[next_jsonl]);
            next_jsonl += 1;
        }
        let (j, g) = (&jsonl[at], &sent[at]);
        assert_eq!(g.frame, number);
        let hands = frame["hands"].as_array().unwrap();
        assert_eq!(frame["nhand"].as_u64(), Some(device.hands.len() as u64), "{name}: the SDK's hand count is glcal");
        for (hi, hd) in device.hands.iter().enumerate() {
            let sh = &hands[hi];
            let jh = &j["hands"][hi];
            assert_eq!(sh["id"].as_u64(), Some(hi as u64), "{name}: hand id");
            if !jh["tracked"].as_bool().unwrap() {
                // Left out of the gl line: the SDK reports it not tracked (qu −1).
                assert!(!sh["tracked"].as_bool().unwrap() && sh["qu"].as_f64().unwrap() < 0.0, "{name} frame {number}: {sh}");
                c.hands_not_tracked += 1;
                continue;
            }
            let gh = g.hands.iter().find(|h| h.id as usize == hi).expect("a tracked hand is sent");
            assert!(sh["tracked"].as_bool().unwrap(), "{name} frame {number}: a tracked hand");
            assert!((sh["qu"].as_f64().unwrap() - gh.quality).abs() < 1e-9 && gh.quality > 0.0, "{name}: qu {} sent {}", sh["qu"], gh.quality);
            assert_eq!(sh["lr"].as_u64(), Some(u64::from(hd.side == Side::Right)), "{name}: lr");
            let nf = if hd.fingers == [Finger::Thumb, Finger::Index, Finger::Middle] { 3 } else { 5 };
            assert_eq!(sh["nf"].as_u64(), Some(nf), "{name}: nf");
            let fingers = sh["fingers"].as_array().unwrap();
            assert_eq!(fingers.len() as u64, nf);
            let (rot, pos) = (mat3(&sh["rot"]), vec3(&sh["loc"]));
            // Fingers the device does not have: zero-length fingers at the hand origin.
            for (slot, sf) in fingers.iter().enumerate() {
                if !hd.fingers.iter().any(|f| f.index() == slot) {
                    let zero = sdk_joints(sf).iter().all(|p| p.length() < 1e-9) && sf["lengths"].as_array().unwrap().iter().all(|l| l.as_f64() == Some(0.0));
                    assert!(zero && sf["radius"].as_f64() == Some(0.0), "{name} frame {number}: finger {slot} is not on the device: {sf}");
                }
            }
            for f in &hd.fingers {
                let slot = f.index();
                let jf = &jh["fingers"][f.name()];
                let state = jf["state"].as_str().unwrap().to_string();
                let rebuilt = sdk_joints(&fingers[slot]);
                if let Some(joints) = jf.get("joints") {
                    let names = fingertrack_core::output::joint_names(*f);
                    for (r, n) in rebuilt.iter().zip(names) {
                        let e = (rot * *r + pos - vec3(&joints[n])).length();
                        assert!(e < JOINT_TOLERANCE_MM, "{name} frame {number} {f} {n} ({state}): rebuilt {e:.4} mm from the JSONL");
                        c.worst_mm = c.worst_mm.max(e);
                        c.joints += 1;
                    }
                    if *f == Finger::Index {
                        c.worst_index_root_mm = c.worst_index_root_mm.max(rebuilt[0].length());
                        assert!(rebuilt[0].length() < JOINT_TOLERANCE_MM, "{name} frame {number}: index root at {} (hand origin)", rebuilt[0]);
                    }
                    if *f == Finger::Little {
                        assert!(rebuilt[0].y > 0.0, "{name} frame {number}: little root {} not on the +y side", rebuilt[0]);
                    }
                } else if let Some(h) = held.get(&(hi, slot)) {
                    // Lost: the last estimate, held in hand coordinates.
                    for (r, e) in rebuilt.iter().zip(h) {
                        let d = (*r - *e).length();
                        assert!(d < JOINT_TOLERANCE_MM, "{name} frame {number} {f} ({state}): {d:.4} mm from its last estimate");
                        c.worst_held_mm = c.worst_held_mm.max(d);
                    }
                    c.held_compared += 1;
                } else {
                    // Never estimated yet: a zero-length finger at the hand origin.
                    let sf = &fingers[slot];
                    assert!(rebuilt.iter().all(|p| p.length() < 1e-9) && sf["lengths"].as_array().unwrap().iter().all(|l| l.as_f64() == Some(0.0)), "{name}: {sf}");
                }
                *c.states.entry(state).or_default() += 1;
            }
        }
    }
    eprintln!(
        "{name}: the DTrackSDK received {} of {} frames; {} joints compared, worst {:.4} mm; index root worst {:.4} mm from the hand origin; {} lost fingers, worst {:.4} mm from their held estimate; finger states {:?}; hands not tracked {}",
        c.frames,
        jsonl.len(),
        c.joints,
        c.worst_mm,
        c.worst_index_root_mm,
        c.held_compared,
        c.worst_held_mm,
        c.states,
        c.hands_not_tracked
    );
    assert!(c.joints > 0, "{name}: nothing compared");
    c
}

/// Remembers, per finger with joints in this frame, its joints in hand coordinates (the hand
/// pose as sent in this frame's datagram).
fn update_held(held: &mut HashMap<(usize, usize), [DVec3; 4]>, device: &DeviceConfig, j: &Value, g: &GlDatagram) {
    for (hi, hd) in device.hands.iter().enumerate() {
        let Some(gh) = g.hands.iter().find(|h| h.id as usize == hi) else { continue };
        let (rot, pos) = (DMat3::from_cols_array(&gh.rotation), DVec3::from_array(gh.position));
        for f in &hd.fingers {
            if let Some(joints) = j["hands"][hi]["fingers"][f.name()].get("joints") {
                let names = fingertrack_core::output::joint_names(*f);
                held.insert((hi, f.index()), names.map(|n| rot.transpose() * (vec3(&joints[n]) - pos)));
            }
        }
    }
}

fn one_hand(seed: u64, side: Side, passive: bool) -> Scenario {
    let s = Scenario { seed, side, tracking_s: 3.0, ..Scenario::default() };
    if passive { s.passive() } else { s }
}

#[test]
fn right_hand_six_slots() {
    let Some(client) = client() else { return };
    let s = session("right", &simulate(&one_hand(71, Side::Right, false)));
    let (r, j, g) = track_live(client, &s);
    let c = check("right hand, six slots", &s.device, &r, &j, &g);
    assert!(c.states.get("predicted").copied().unwrap_or(0) > 0, "six slots: predicted fingers between their slots");
}

#[test]
fn left_hand_passive() {
    let Some(client) = client() else { return };
    let s = session("left", &simulate(&one_hand(72, Side::Left, true)));
    let (r, j, g) = track_live(client, &s);
    check("left hand, passive markers", &s.device, &r, &j, &g);
}

/// The realistic hand (published phalanx lengths, its own DIP/PIP coupling, converging flexion
/// planes, a twisted thumb) through the mixed routine (free motion, pinches, fists, crossings).
#[test]
fn left_realistic_hand_mixed_motion_six_slots() {
    let Some(client) = client() else { return };
    let sc = Scenario { hand: HandKind::Realistic(Realism::FULL), routine: Routine::Mixed, ..one_hand(77, Side::Left, false) };
    let s = session("left-realistic", &simulate(&sc));
    let (r, j, g) = track_live(client, &s);
    check("left realistic hand, mixed motion, six slots", &s.device, &r, &j, &g);
}

#[test]
fn two_hands_in_one_stream() {
    let Some(client) = client() else { return };
    let s = session("pair", &simulate_pair(&Scenario { seed: 73, tracking_s: 3.0, calibration_s: 3.0, ..Scenario::default().passive() }));
    assert_eq!(s.device.hands.len(), 2);
    let (r, j, g) = track_live(client, &s);
    check("two hands (right id 0, left id 1), passive markers", &s.device, &r, &j, &g);
}

#[test]
fn three_finger_device() {
    let Some(client) = client() else { return };
    let base = simulate(&Scenario { tracking_s: 0.1, ..one_hand(74, Side::Right, true) });
    let mut hand = base.hand.clone();
    hand.long_fingers.retain(|(f, _)| matches!(f, Finger::Index | Finger::Middle));
    // Two flexion planes only: spread apart so that the calibration's common up vector is determined.
    hand.spread_deg[0] = 15.0;
    hand.spread_deg[1] = -10.0;
    let sc = Scenario { slots: vec![hand.markers()], ..one_hand(74, Side::Right, true) };
    let s = session("three", &simulate_hand(&sc, hand));
    assert_eq!(s.device.hands[0].fingers, [Finger::Thumb, Finger::Index, Finger::Middle]);
    let (r, j, g) = track_live(client, &s);
    check("3-finger device (nf 3), passive markers", &s.device, &r, &j, &g);
}

/// A 4-finger device (no little finger): DTrack has no `nf 4`, so it goes out as `nf 5` with the
/// little finger a zero-length finger at the hand origin.
#[test]
fn four_finger_device_with_a_zero_little_finger() {
    let Some(client) = client() else { return };
    let base = simulate(&Scenario { tracking_s: 0.1, ..one_hand(79, Side::Right, true) });
    let mut hand = base.hand.clone();
    hand.long_fingers.retain(|(f, _)| *f != Finger::Little);
    let sc = Scenario { slots: vec![hand.markers()], ..one_hand(79, Side::Right, true) };
    let s = session("four", &simulate_hand(&sc, hand));
    assert_eq!(s.device.hands[0].fingers.len(), 4);
    let (r, j, g) = track_live(client, &s);
    check("4-finger device (nf 5, zero little finger), passive markers", &s.device, &r, &j, &g);
}

/// Lost datagrams, occluded markers (a 0.5 s occlusion of the middle tip: lost), ghosts and a
/// missing hand target (the hand not tracked): every finger state and a hand left out of `gl`.
#[test]
fn every_finger_state_and_a_hand_not_tracked() {
    let Some(client) = client() else { return };
    let sc = Scenario { faults: Faults::adverse(), tracking_s: 4.0, ..one_hand(75, Side::Right, false) };
    let s = session("faults", &simulate(&sc));
    let (r, j, g) = track_live(client, &s);
    let c = check("right hand, six slots, faults (lost datagrams, occlusions, ghosts, target missing)", &s.device, &r, &j, &g);
    for state in ["measured", "predicted", "lost"] {
        assert!(c.states.get(state).copied().unwrap_or(0) > 0, "no {state} finger among the frames received: {:?}", c.states);
    }
    assert!(c.held_compared > 0, "no lost finger with a held estimate was received");
    assert!(c.hands_not_tracked > 0, "no frame with the hand target missing was received");
}

/// The demo's own stream (`fingertrack demo --output udp:…`, real time).
#[test]
fn demo_stream() {
    let Some(client) = client() else { return };
    let dir = tmpdir("dtracksdk", "demo");
    let out = dir.join("demo");
    let r = receive_from(client, |port| {
        run_ok(
            bin()
                .args(["demo", "--no-viewer", "--duration", "3", "--calibration", "paper", "--seed", "76", "--output", &format!("udp:127.0.0.1:{port}"), "--out"])
                .arg(&out),
        );
    });
    let device = DeviceConfig::from_toml_str(&std::fs::read_to_string(out.join("device.toml")).unwrap()).unwrap();
    check("demo (realistic-strapped right hand, six slots)", &device, &r, &read_jsonl(&out.join("result.jsonl")), &read_gl(&out.join("result.gl.dtrack")));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A.R.T.'s finger-tracking example itself (`example_fingertracking.cpp`, built unmodified from
/// the SDK) receives the same stream as our driver: every joint it prints (hand coordinates, 3
/// decimals) is our driver's within the print's rounding, 0.0005 mm. So the driver's rule is the
/// example's, and the example's joints are the JSONL's (the driver's are, see the other tests).
#[test]
fn the_sdks_own_example_rebuilds_the_same_joints() {
    let Some(p) = programs() else { return };
    let s = session("example", &simulate(&one_hand(78, Side::Right, false)));
    let mut example = Stopped(Command::new(&p.example).arg("0").stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap());
    let mut lines = BufReader::new(example.0.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let port: u16 = first.rsplit(' ').next().and_then(|p| p.parse().ok()).unwrap_or_else(|| panic!("example: {first:?}"));
    let reader = std::thread::spawn(move || lines.map_while(|l| l.ok()).collect::<Vec<String>>());
    let (received, jsonl, _) = track_live_also_to(p.driver.as_path(), &s, &[format!("udp:127.0.0.1:{port}")]);
    // The example stops after 1000 receive attempts (1 s timeout each): stop our child now.
    drop(example);
    let printed = reader.join().unwrap();

    // The example's lines: "frame F …", "hand H qu Q lr right nf N loc …", "   finger J tip loc x y z",
    // "outer loc x y z rot …", "middle loc …", "root loc …".
    let numbers = |l: &str, after: &str| -> Vec<f64> {
        let rest = &l[l.find(after).unwrap() + after.len()..];
        rest.split_whitespace().map_while(|t| t.parse().ok()).collect()
    };
    let mut points: HashMap<(u64, u64, u64), [DVec3; 4]> = HashMap::new();
    let (mut frame, mut hand, mut finger) = (0u64, 0u64, 0u64);
    for l in &printed {
        let t = l.trim_start();
        assert!(!t.starts_with("--- error"), "the example reported: {t}");
        let word: Vec<&str> = t.split_whitespace().collect();
        match word.first().copied() {
            Some("frame") => frame = word[1].parse().unwrap(),
            Some("hand") if word.get(2) == Some(&"qu") => {
                hand = word[1].parse().unwrap();
                assert_eq!((word[5], word[6], word[7]), ("right", "nf", "5"), "{t}");
            }
            Some("finger") => {
                finger = word[1].parse().unwrap();
                let v = numbers(t, "tip loc ");
                points.entry((frame, hand, finger)).or_insert([DVec3::ZERO; 4])[0] = DVec3::new(v[0], v[1], v[2]);
            }
            Some(k @ ("outer" | "middle" | "root")) => {
                let v = numbers(t, "loc ");
                let i = match k {
                    "outer" => 1,
                    "middle" => 2,
                    _ => 3,
                };
                points.get_mut(&(frame, hand, finger)).unwrap()[i] = DVec3::new(v[0], v[1], v[2]);
            }
            _ => {}
        }
    }
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for f in &received.frames {
        let number = f["frame"].as_u64().unwrap();
        for (h, sh) in f["hands"].as_array().unwrap().iter().enumerate() {
            for (j, sf) in sh["fingers"].as_array().unwrap().iter().enumerate() {
                let Some(ours) = points.get(&(number, h as u64, j as u64)) else { continue };
                let driver = [vec3(&sf["loc"]), vec3(&sf["outer"]), vec3(&sf["middle"]), vec3(&sf["root"])];
                for (a, b) in ours.iter().zip(driver) {
                    let d = (*a - b).abs().max_element();
                    worst = worst.max(d);
                    assert!(d <= 0.000_51, "frame {number} finger {j}: the example prints {a}, the driver {b}");
                }
                compared += 1;
            }
        }
    }
    // The example's own index root: the hand origin (where the finger has an estimate).
    let index_root = points.iter().filter(|(k, p)| k.2 == 1 && p[0] != DVec3::ZERO).map(|(_, p)| p[3].length()).fold(0.0, f64::max);
    assert!(index_root < JOINT_TOLERANCE_MM, "the example prints an index root {index_root} mm from the hand origin");
    let frames = points.keys().map(|k| k.0).collect::<std::collections::HashSet<_>>().len();
    eprintln!(
        "A.R.T.'s example_fingertracking: {frames} of {} frames printed; {compared} fingers compared with the driver, worst coordinate {worst:.4} mm apart (it prints 3 decimals); its index root at most {index_root:.4} mm from the hand origin",
        jsonl.len()
    );
    assert!(frames * 2 >= jsonl.len() && compared * 2 >= received.frames.len() * 5, "{frames} frames, {compared} fingers");
}
