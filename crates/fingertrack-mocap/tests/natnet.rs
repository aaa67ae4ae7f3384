//! The NatNet client against an emulated Motive (tests/support/natnet_server.rs) speaking NatNet
//! 2.10, 3.1 (Motive 2.x) and 4.0 / 4.1 (Motive 3.x), checked by a real NatNet client from PyPI
//! (`natnet`, pinned, installed by this test): it must receive exactly the rigid bodies and
//! markers the server sent, and our client must read the same stream into the same frames. Then
//! the fault cases: wrong sizes, truncated frames, unknown versions, lost and reordered
//! datagrams, a server that disappears.

#[path = "support/natnet_server.rs"]
mod natnet_server;

use fingertrack_dtrack::Frame;
use fingertrack_mocap::map::quaternion_to_rotation;
use fingertrack_mocap::natnet::Version;
use fingertrack_mocap::natnet_client::{NatNetClient, NatNetConfig};
use fingertrack_mocap::{HandBinding, MocapSource, StreamMapping, UpAxis};
use natnet_server::{NnBody, NnFrame, Script, Step};
use serde_json::Value;
use std::time::{Duration, Instant};

const NATNET: (&str, &str) = ("natnet", "0.3.0");

fn script(version: (u8, u8)) -> Script {
    let mut frames = Vec::new();
    for k in 0..25i32 {
        let a = (4.0 * k as f32).to_radians();
        let (s, c) = (a / 2.0).sin_cos();
        let hand = NnBody { id: 7, position: [0.1 + 0.001 * k as f32, 1.25, -0.5], orientation: [0.0, s, 0.0, c], tracked: k % 5 != 4 };
        let wand = NnBody { id: 2, position: [-0.3, 0.9, 0.01 * k as f32], orientation: [0.0, 0.0, 0.0, 1.0], tracked: true };
        let sets = vec![vec![[0.11, 1.2 + 0.001 * k as f32, -0.45], [0.07, 1.19, -0.47 - 0.0005 * k as f32], [0.1, 1.3, -0.5]]];
        let unlabelled = (0..(k % 4)).map(|j| (50_001 + j, [0.2 + 0.01 * j as f32, 1.1, -0.4 + 0.001 * k as f32])).collect();
        let labelled = vec![(7 << 16 | 1, sets[0][0], 0u16), (7 << 16 | 2, sets[0][1], 0u16)];
        frames.push(NnFrame { number: 500 + k, timestamp: 12.5 + k as f64 / 120.0, marker_sets: sets, unlabelled, labelled, bodies: vec![wand, hand] });
    }
    Script {
        version,
        rigid_bodies: vec![("Wand".into(), 2), ("RightHand".into(), 7)],
        marker_sets: vec![("RightHand".into(), vec!["IndexTip".into(), "ThumbTip".into(), "Top".into()])],
        frames,
        ..Script::default()
    }
}

const CLIENT: &str = r#"
import json, sys, time
from natnet import NatNetClient

port, wanted = int(sys.argv[1]), int(sys.argv[2])
multicast = len(sys.argv) > 3
frames, descriptions = [], []
if multicast:
    c = NatNetClient(server_ip_address="127.0.0.1", local_ip_address="127.0.0.1", command_port=port, multicast_address=sys.argv[3], data_port=int(sys.argv[4]), use_multicast=True)
else:
    c = NatNetClient(server_ip_address="127.0.0.1", local_ip_address="127.0.0.1", command_port=port, use_multicast=False)
c.on_data_frame_received_event.handlers.append(frames.append)
c.on_data_description_received_event.handlers.append(descriptions.append)
c.connect(5)
c.request_modeldef()
c.run_async()
deadline = time.time() + 20
while (len(frames) < wanted or not descriptions) and time.time() < deadline:
    time.sleep(0.01)
info = c.server_info
c.shutdown()
d = descriptions[0]
print("RESULT " + json.dumps({
    "application": info.application_name,
    "version": str(info.nat_net_protocol_version),
    "rigid_bodies": [[b.name, b.id_num] for b in d.rigid_bodies],
    "marker_sets": [[m.name, list(m.marker_names)] for m in d.marker_sets],
    "frames": [{
        "frame": f.prefix.frame_number,
        "timestamp": f.suffix.timestamp,
        "marker_sets": [[m.model_name, [list(p) for p in m.marker_pos_list]] for m in f.marker_sets],
        "other": [list(p) for p in f.unlabeled_marker_pos],
        "bodies": [[b.id_num, list(b.pos), list(b.rot), b.tracking_valid] for b in f.rigid_bodies],
        "labelled": [[m.id_num, list(m.pos), m.param] for m in f.labeled_markers],
    } for f in frames[:wanted]],
}))
"#;

fn f(v: &Value) -> f32 {
    v.as_f64().expect("a number") as f32
}

fn v3(v: &Value) -> [f32; 3] {
    [f(&v[0]), f(&v[1]), f(&v[2])]
}

fn mapping() -> StreamMapping {
    StreamMapping { hands: vec![HandBinding { target: 0, rigid_body: Some("RightHand".into()), labelled: vec!["IndexTip".into()] }], up: UpAxis::AsSent, unit_mm: 1000.0 }
}

fn client(port: u16) -> NatNetClient {
    NatNetClient::new(NatNetConfig { server: format!("127.0.0.1:{port}"), local_port: 0, multicast: None }, mapping())
}

fn read_frames(c: &mut NatNetClient, n: usize, limit: Duration) -> Vec<Frame> {
    let start = Instant::now();
    let mut frames = Vec::new();
    let mut frame = Frame::default();
    while frames.len() < n && start.elapsed() < limit {
        if c.poll(&mut frame, Duration::from_millis(50)).is_some() {
            frames.push(frame.clone());
        }
    }
    frames
}

fn mm(metres: f32) -> f64 {
    (f64::from(metres) * 1e6).round() / 1e3 + 0.0
}

fn check_version(version: (u8, u8)) {
    check(version, None);
}

/// The real client, then ours, on the emulated Motive; `multicast`: frames to that group and
/// port (our client joins it and binds the port).
fn check(version: (u8, u8), multicast: Option<std::net::SocketAddrV4>) {
    let script = Script { multicast: multicast.map(std::net::SocketAddr::V4), ..script(version) };
    let n = script.frames.len();
    let dir = fingertrack_testkit::oracles::install(NATNET.0, &[&format!("{}=={}", NATNET.0, NATNET.1)]);
    let server = natnet_server::start(script.clone());
    let mut args = vec![server.port.to_string(), n.to_string()];
    if let Some(m) = multicast {
        args.extend([m.ip().to_string(), m.port().to_string()]);
    }
    let out = dir.run(CLIENT, &args);
    let line = out.lines().find_map(|l| l.strip_prefix("RESULT ")).unwrap_or_else(|| panic!("no result from the client:\n{out}"));
    let got: Value = serde_json::from_str(line).unwrap();
    let v = format!("{}.{}", version.0, version.1);

    // 1. The real client.
    assert_eq!(got["application"], "Motive");
    assert!(got["version"].as_str().unwrap().starts_with(&v), "{}", got["version"]);
    assert_eq!(got["rigid_bodies"], serde_json::json!([["Wand", 2], ["RightHand", 7]]), "NatNet {v}");
    assert_eq!(got["marker_sets"], serde_json::json!([["RightHand", ["IndexTip", "ThumbTip", "Top"]]]));
    let real = got["frames"].as_array().unwrap();
    assert_eq!(real.len(), n, "NatNet {v}");
    for (r, sent) in real.iter().zip(&script.frames) {
        assert_eq!(r["frame"].as_i64(), Some(i64::from(sent.number)));
        if version.0 >= 3 {
            // (Before 3.0 the frame ends with a software-latency float this client does not
            // read, so its suffix fields are shifted; the bodies and markers come before.)
            // (JSON numbers are read back here to within an ulp.)
            assert!((r["timestamp"].as_f64().unwrap() - sent.timestamp).abs() < 1e-12, "{} vs {}", r["timestamp"], sent.timestamp);
        }
        let sets = r["marker_sets"].as_array().unwrap();
        assert_eq!(sets[0][0], "RightHand");
        let pos: Vec<[f32; 3]> = sets[0][1].as_array().unwrap().iter().map(v3).collect();
        assert_eq!(pos, sent.marker_sets[0]);
        let bodies = r["bodies"].as_array().unwrap();
        assert_eq!(bodies.len(), sent.bodies.len());
        for (b, s) in bodies.iter().zip(&sent.bodies) {
            assert_eq!(b[0].as_i64(), Some(i64::from(s.id)));
            assert_eq!(v3(&b[1]), s.position);
            assert_eq!([0, 1, 2, 3].map(|i| f(&b[2][i])), s.orientation);
            if version >= (2, 6) {
                assert_eq!(b[3].as_bool(), Some(s.tracked));
            }
        }
        let other: Vec<[f32; 3]> = r["other"].as_array().unwrap().iter().map(v3).collect();
        let labelled: Vec<(i64, [f32; 3])> = r["labelled"].as_array().unwrap().iter().map(|m| (m[0].as_i64().unwrap(), v3(&m[1]))).collect();
        let mut want_labelled: Vec<(i64, [f32; 3])> = sent.labelled.iter().map(|(id, p, _)| (i64::from(*id), *p)).collect();
        if version.0 >= 3 {
            assert!(other.is_empty());
            want_labelled.extend(sent.unlabelled.iter().map(|(id, p)| (i64::from(*id), *p)));
        } else {
            assert_eq!(other, sent.unlabelled.iter().map(|(_, p)| *p).collect::<Vec<_>>());
        }
        assert_eq!(labelled, want_labelled);
    }

    // 2. Our client on the same server: the hand body by name → target 0 (mm, rotation from the
    // quaternion), the labelled IndexTip by name, the unlabelled markers.
    let mut c = match multicast {
        None => client(server.port),
        Some(m) => NatNetClient::new(NatNetConfig { server: format!("127.0.0.1:{}", server.port), local_port: m.port(), multicast: Some(*m.ip()) }, mapping()),
    };
    let ours = read_frames(&mut c, n, Duration::from_secs(20));
    assert_eq!(ours.len(), n, "NatNet {v}: {}", c.stats().summary());
    assert_eq!(c.version(), Some(Version(version.0, version.1)));
    for (o, r) in ours.iter().zip(real) {
        assert_eq!(o.number, r["frame"].as_u64().unwrap());
        let sent = script.frames.iter().find(|s| u64::from(s.number as u32) == o.number).unwrap();
        let want_ts = if version >= (2, 7) { sent.timestamp } else { f64::from(sent.timestamp as f32) };
        assert_eq!(o.ts, Some((want_ts * 1e6).round() / 1e6));
        let hand = real_body(r, 7);
        if hand[3].as_bool() == Some(false) {
            assert!(o.bodies.is_empty(), "an untracked body is left out");
        } else {
            assert_eq!(o.bodies.len(), 1);
            let b = &o.bodies[0];
            assert_eq!(b.id, 0);
            assert_eq!(b.position, v3(&hand[1]).map(mm));
            let q = [0, 1, 2, 3].map(|i| f64::from(f(&hand[2][i])));
            let rot = quaternion_to_rotation(q).unwrap();
            for i in 0..9 {
                assert!((b.rotation[i] - rot[i]).abs() <= 5e-7 + 1e-12, "{:?} vs {rot:?}", b.rotation);
            }
        }
        let mut want = vec![v3(&r["marker_sets"][0][1][0]).map(mm)];
        if version.0 >= 3 {
            for m in r["labelled"].as_array().unwrap().iter().filter(|m| m[0].as_i64().unwrap() >> 16 == 0) {
                want.push(v3(&m[1]).map(mm));
            }
        } else {
            want.extend(r["other"].as_array().unwrap().iter().map(|p| v3(p).map(mm)));
        }
        let got: Vec<[f64; 3]> = o.markers.iter().map(|m| m.position).collect();
        assert_eq!(got, want, "NatNet {v} frame {}", o.number);
    }
    let s = c.stats();
    assert_eq!((s.rejected, s.dropped, s.out_of_order), (0, 0, 0), "{}", s.summary());
}

fn real_body(r: &Value, id: i64) -> &Value {
    r["bodies"].as_array().unwrap().iter().find(|b| b[0].as_i64() == Some(id)).unwrap()
}

#[test]
fn natnet_2_10_as_older_motive_sends_it() {
    check_version((2, 10));
}

#[test]
fn natnet_3_1_as_motive_2_sends_it() {
    check_version((3, 1));
}

#[test]
fn natnet_4_0_as_motive_3_0_sends_it() {
    check_version((4, 0));
}

#[test]
fn natnet_4_1_as_motive_3_1_sends_it() {
    check_version((4, 1));
}

/// Multicast (Motive's default), inside a network namespace of its own with multicast on its
/// loopback only: the test re-runs itself under `unshare --net`; skipped with a message where
/// that is not allowed.
#[test]
fn natnet_3_1_multicast_in_a_network_namespace_of_our_own() {
    if std::env::var_os("FINGERTRACK_IN_NETNS").is_some() {
        check((3, 1), Some("239.255.42.99:15111".parse().unwrap()));
        println!("multicast ok: the natnet client and ours read NatNet 3.1 from group 239.255.42.99:15111");
        return;
    }
    // Installed out here: the namespace has no network beyond its loopback.
    fingertrack_testkit::oracles::install(NATNET.0, &[&format!("{}=={}", NATNET.0, NATNET.1)]);
    let exe = std::env::current_exe().unwrap();
    let script = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" --exact natnet_3_1_multicast_in_a_network_namespace_of_our_own --nocapture --test-threads 1";
    let o = match std::process::Command::new("unshare").args(["--net", "--", "sh", "-c", script]).arg(&exe).env("FINGERTRACK_IN_NETNS", "1").output() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("SKIPPED NatNet multicast test: cannot run unshare ({e})");
            return;
        }
    };
    let out = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    if !o.status.success() && (out.contains("Operation not permitted") || out.contains("unshare failed")) {
        eprintln!("SKIPPED NatNet multicast test: no permission to create a network namespace here:\n{out}");
        return;
    }
    assert!(o.status.success() && out.contains("multicast ok"), "{out}");
    eprintln!("{}", out.lines().find(|l| l.contains("multicast ok")).unwrap_or_default());
}

#[test]
fn bad_datagrams_are_rejected_and_counted_lost_and_late_frames_too() {
    let s = script((3, 1));
    let good = natnet_server::frame(&s, &s.frames[3]);
    let mut wrong_size = good.clone();
    wrong_size[2] = wrong_size[2].wrapping_add(1); // the size field no longer matches
    let mut cut = good[4..good.len() - 60].to_vec();
    let cut = {
        let m = natnet_server::message(7, &cut);
        cut.clear();
        m
    };
    let plan = vec![
        Step::Frame(0),
        Step::Frame(1),
        Step::Raw(wrong_size),
        Step::Raw(cut),
        Step::Raw(vec![7, 0]),
        Step::Raw(natnet_server::message(77, b"?")),
        Step::Frame(3), // 2 is late
        Step::Frame(2),
        Step::Frame(6), // 4 and 5 lost
        Step::Frame(7),
    ];
    let server = natnet_server::start(Script { plans: vec![plan], ..s });
    let mut c = client(server.port);
    let got = read_frames(&mut c, 5, Duration::from_secs(5));
    assert_eq!(got.iter().map(|f| f.number).collect::<Vec<_>>(), vec![500, 501, 503, 506, 507]);
    let st = c.stats();
    assert_eq!((st.rejected, st.out_of_order, st.dropped), (4, 1, 3), "{}", st.summary());
    assert_eq!(st.reasons.get("packet: size field does not match the datagram"), Some(&2));
    assert_eq!(st.reasons.get("packet: truncated"), Some(&1));
    assert_eq!(st.reasons.get("packet: unknown message id"), Some(&1));
}

#[test]
fn an_unknown_natnet_version_is_refused_and_asked_again_with_back_off() {
    let server = natnet_server::start(script((9, 0)));
    let mut c = client(server.port);
    let got = read_frames(&mut c, 1, Duration::from_millis(1300));
    assert!(got.is_empty());
    let refused = c.stats().reasons.get("packet: unknown NatNet version").copied().unwrap_or(0);
    // Asked at 0, 0.25, 0.75 s (back-off 250 ms doubling): 3 answers in 1.3 s, not dozens.
    assert!((2..=4).contains(&refused), "{}", c.stats().summary());
}

#[test]
fn a_server_that_disappears_is_asked_again_and_counted() {
    let s = script((4, 1));
    let mut first: Vec<Step> = (0..3).map(Step::Frame).collect();
    first.push(Step::Vanish(Duration::from_secs(4)));
    let second: Vec<Step> = (3..6).map(Step::Frame).collect();
    let server = natnet_server::start(Script { plans: vec![first, second], ..s });
    let mut c = client(server.port);
    let got = read_frames(&mut c, 6, Duration::from_secs(15));
    assert_eq!(got.iter().map(|f| f.number).collect::<Vec<_>>(), vec![500, 501, 502, 503, 504, 505]);
    let st = c.stats();
    assert_eq!(st.reconnects, 1, "{}", st.summary());
    assert_eq!(st.reasons.get("connection: server silent"), Some(&1));
}
