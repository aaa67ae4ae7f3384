//! `--input qtm:HOST[:PORT]` end to end: a simulated session served by the emulated QTM server
//! (its hand target as the second of two 6D bodies, named in the device file; the finger points
//! as unlabelled markers) is tracked live into `gl` datagrams byte for byte as tracking the same
//! recording offline gives them, and `--record` keeps frames that replay identically. The same
//! session from an emulated Motive (NatNet 3.1, metres, quaternions) tracks within 0.01 mm of
//! the offline result (32-bit quaternions do not carry the recording's rotation exactly).

#[path = "../../fingertrack-mocap/tests/support/natnet_server.rs"]
mod natnet_server;
#[path = "../../fingertrack-mocap/tests/support/qtm_server.rs"]
mod qtm_server;
mod support;

use fingertrack_dtrack::{Frame, parse_datagram};
use qtm_server::{QtmFrame, Script};
use std::path::Path;
use std::process::Command;
use support::{bin, datagrams, tmpdir};

fn frames(path: &Path) -> Vec<Frame> {
    datagrams(path)
        .iter()
        .map(|d| {
            let mut f = Frame::default();
            parse_datagram(d, &mut f).unwrap();
            f
        })
        .collect()
}

fn f32s<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

/// simulate + calibrate into `d`; the target id of the device.
fn session(d: &Path) -> u32 {
    run_ok(bin().args(["simulate", "--out"]).arg(d).args(["--seed", "5", "--duration", "3", "--slots", "passive"]));
    run_ok(bin().args(["calibrate", "--device"]).arg(d.join("device.toml")).arg("--input").arg(d.join("calib.dtrack")).arg("--out").arg(d.join("profile.toml")));
    let device = std::fs::read_to_string(d.join("device.toml")).unwrap();
    let target: u32 = device.lines().find_map(|l| l.trim().strip_prefix("target = ")).expect("the device has a target").parse().unwrap();
    let named = device.replacen(&format!("target = {target}"), &format!("target = {target}\nrigid_body = \"right hand\""), 1);
    std::fs::write(d.join("named-device.toml"), named).unwrap();
    target
}

fn offline_gl(d: &Path) -> Vec<Vec<u8>> {
    let offline = d.join("offline.gl.dtrack");
    run_ok(bin().args(["track", "--device"]).arg(d.join("device.toml")).arg("--profile").arg(d.join("profile.toml")).arg("--input").arg(d.join("track.dtrack")).arg("--output").arg(&offline));
    datagrams(&offline)
}

/// `track` of the session's named device and profile from the live `input`, for `count`
/// datagrams, into `live.gl.dtrack` (`more` adds arguments): its stderr and the `gl` datagrams.
fn track_live(d: &Path, input: &str, count: usize, more: impl FnOnce(&mut Command) -> &mut Command) -> (String, Vec<Vec<u8>>) {
    let live = d.join("live.gl.dtrack");
    let mut cmd = bin();
    cmd.args(["track", "--device"]).arg(d.join("named-device.toml")).arg("--profile").arg(d.join("profile.toml")).arg("--input").arg(input).arg("--output").arg(&live);
    cmd.arg("--max-datagrams").arg(count.to_string());
    let stderr = run_ok(more(&mut cmd));
    (stderr, datagrams(&live))
}

fn run_ok(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn qtm_input_tracks_as_the_recording_does_offline() {
    let d = tmpdir("mocap", "qtm");
    let target = session(&d);

    let recorded = frames(&d.join("track.dtrack"));
    let served: Vec<QtmFrame> = recorded
        .iter()
        .map(|f| QtmFrame {
            number: f.number as u32,
            timestamp_us: (f.ts.unwrap_or(0.0) * 1e6).round() as i64,
            bodies: vec![Some(([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])), f.body(target).map(|b| (f32s(b.position), f32s(b.rotation)))],
            labelled: vec![],
            unlabelled: f.markers.iter().map(|m| (f32s(m.position), m.id)).collect(),
        })
        .collect();
    let server = qtm_server::start(Script { bodies: vec!["wand".into(), "right hand".into()], axis_upwards: "+Z".into(), frames: served, ..Script::default() });

    let a = offline_gl(&d);
    let (stderr, b) = track_live(&d, &format!("qtm:127.0.0.1:{}", server.port), recorded.len(), |c| c.arg("--record").arg(d.join("rec.dtrack")));
    assert!(stderr.contains("connected (RT protocol 1.25); 6D bodies: wand, right hand"), "{stderr}");
    assert_eq!(a.len(), recorded.len());
    assert_eq!(a, b, "live gl datagrams equal the offline ones");
    // The recording holds the frames as tracked: the same as the session's, body quality aside
    // (QTM's 6D carries none).
    let mut want = recorded.clone();
    for f in &mut want {
        f.bodies.retain(|b| b.id == target);
        for b in &mut f.bodies {
            b.quality = 1.0;
        }
        for m in &mut f.markers {
            m.quality = 1.0;
        }
    }
    let mut got = frames(&d.join("rec.dtrack"));
    for f in &mut got {
        f.bodies_calibrated = None;
    }
    for f in &mut want {
        f.bodies_calibrated = None;
        f.ts2 = None;
    }
    assert_eq!(got, want);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn natnet_input_tracks_within_a_hundredth_of_a_millimetre_of_the_recording() {
    let d = tmpdir("mocap", "natnet");
    let target = session(&d);
    let recorded = frames(&d.join("track.dtrack"));
    let served: Vec<natnet_server::NnFrame> = recorded
        .iter()
        .map(|f| {
            let bodies = f
                .body(target)
                .map(|b| {
                    let m = glam::DMat3::from_cols_array(&b.rotation);
                    let q = glam::DQuat::from_mat3(&m).normalize();
                    natnet_server::NnBody { id: 4, position: b.position.map(|v| (v / 1000.0) as f32), orientation: [q.x, q.y, q.z, q.w].map(|v| v as f32), tracked: true }
                })
                .into_iter()
                .collect();
            natnet_server::NnFrame {
                number: f.number as i32,
                timestamp: f.ts.unwrap_or(0.0),
                marker_sets: vec![],
                unlabelled: f.markers.iter().map(|m| (m.id as i32 & 0xffff, m.position.map(|v| (v / 1000.0) as f32))).collect(),
                labelled: vec![],
                bodies,
            }
        })
        .collect();
    let server = natnet_server::start(natnet_server::Script { version: (3, 1), rigid_bodies: vec![("right hand".into(), 4)], frames: served, ..Default::default() });
    let a = offline_gl(&d);
    let (stderr, b) = track_live(&d, &format!("natnet:127.0.0.1:{}", server.port), recorded.len(), |c| c);
    assert!(stderr.contains("streaming NatNet 3.1") && stderr.contains("right hand (id 4)"), "{stderr}");
    assert_eq!(a.len(), b.len());
    let mut tracked = 0;
    for (x, y) in a.iter().zip(&b) {
        let (x, y) = (fingertrack_dtrack::parse_gl_datagram(x).unwrap(), fingertrack_dtrack::parse_gl_datagram(y).unwrap());
        assert_eq!((x.frame, x.hands.len()), (y.frame, y.hands.len()));
        for (h, k) in x.hands.iter().zip(&y.hands) {
            assert_eq!(h.quality >= 0.0, k.quality >= 0.0, "frame {}", x.frame);
            tracked += usize::from(h.quality >= 0.0);
            for i in 0..3 {
                assert!((h.position[i] - k.position[i]).abs() <= 0.01, "frame {}", x.frame);
            }
            for (f, g) in h.fingers.iter().zip(&k.fingers) {
                for i in 0..3 {
                    assert!((f.tip[i] - g.tip[i]).abs() <= 0.01, "frame {}: {:?} vs {:?}", x.frame, f.tip, g.tip);
                }
            }
        }
    }
    assert!(tracked > a.len() / 2, "the hand is tracked: {tracked} of {}", a.len());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn calibrate_live_reads_qtm() {
    let d = tmpdir("mocap", "calibrate");
    let target = session(&d);
    let calib = frames(&d.join("calib.dtrack"));
    let served: Vec<QtmFrame> = calib
        .iter()
        .map(|f| QtmFrame {
            number: f.number as u32,
            timestamp_us: (f.ts.unwrap_or(0.0) * 1e6).round() as i64,
            bodies: vec![f.body(target).map(|b| (f32s(b.position), f32s(b.rotation)))],
            labelled: vec![],
            unlabelled: f.markers.iter().map(|m| (f32s(m.position), m.id)).collect(),
        })
        .collect();
    // The stream starts after a pause (the live calibration opens its socket first), then plays
    // the calibration motion at about 1 kHz.
    let mut plan = vec![qtm_server::Step::Sleep(std::time::Duration::from_millis(700))];
    plan.extend((0..served.len()).map(qtm_server::Step::Frame));
    let n = served.len();
    let server = qtm_server::start(Script {
        bodies: vec!["right hand".into()],
        axis_upwards: "+Z".into(),
        frames: served,
        plans: vec![plan],
        pace: Some(std::time::Duration::from_millis(1)),
        ..Script::default()
    });
    let out = d.join("live-profile.toml");
    let stderr = run_ok(
        bin()
            .args(["calibrate", "--live", "--device"])
            .arg(d.join("named-device.toml"))
            .arg("--input")
            .arg(format!("qtm:127.0.0.1:{}", server.port))
            .arg("--out")
            .arg(&out)
            .args(["--timeout", "30", "--max-datagrams"])
            .arg(n.to_string()),
    );
    assert!(stderr.contains("connected (RT protocol 1.25)"), "{stderr}");
    let profile = fingertrack_core::profile::Profile::from_toml_str(&std::fs::read_to_string(&out).expect("a profile is written")).unwrap();
    assert_eq!(profile.hands[0].name, "right");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn mocap_input_errors_are_clear() {
    let d = tmpdir("mocap", "errors");
    let o = bin().args(["track", "--device", "x.toml", "--profile", "p.toml", "--input", "qtm:host:port", "--output", "o.jsonl"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected HOST or HOST:PORT"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin().args(["calibrate", "--device", "x.toml", "--input", "qtm:127.0.0.1", "--out"]).arg(d.join("p.toml")).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("live input needs --live"), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&d);
}
