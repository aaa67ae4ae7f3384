//! The QTM RT client against an emulated QTM server (tests/support/qtm_server.rs), checked by
//! Qualisys's own Python client `qtm-rt` (PyPI, pinned, installed by this test): the real client
//! must receive exactly the bodies and markers the server sent, and our client must read the same
//! stream into the same frames. Then the fault cases: truncated packets, wrong sizes, unknown
//! packet types and versions, a server that disappears.

#[path = "support/qtm_server.rs"]
mod qtm_server;

use fingertrack_dtrack::Frame;
use fingertrack_mocap::qtm_client::QtmClient;
use fingertrack_mocap::{HandBinding, MocapSource, StreamMapping, UpAxis};
use qtm_server::{QtmFrame, Script, Step};
use serde_json::Value;
use std::time::{Duration, Instant};

const QTM_RT: (&str, &str) = ("qtm-rt", "3.1.0");

/// 30 frames at 100 Hz from frame 1000, frame 1010 missing: a rigid body "right hand" turning
/// about z and moving, a "wand" tracked in even frames only, four labelled markers (thumb_tip
/// missing every third frame), 0–3 unlabelled markers.
fn script() -> Script {
    let mut frames = Vec::new();
    for k in 0..31u32 {
        if k == 10 {
            continue;
        }
        let a = (3.0 * k as f32).to_radians();
        let (s, c) = a.sin_cos();
        let hand = ([100.0 + k as f32, -50.25, 900.125 + 0.5 * k as f32], [c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0]);
        let wand = (k % 2 == 0).then_some(([-300.0, 10.0 * k as f32, 1.5], [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0]));
        let labelled = vec![
            Some([110.0 + k as f32, -40.0, 905.0]),
            Some([180.5, -45.125 - k as f32, 880.0]),
            (k % 3 != 0).then_some([150.0, 20.0 + 0.25 * k as f32, 870.0]),
            Some([0.1 * k as f32, 300.0, 1200.0]),
        ];
        let unlabelled = (0..k % 4).map(|j| ([200.0 + j as f32, -10.0 * j as f32, 850.0 + k as f32 * 0.001], 100 + j)).collect();
        frames.push(QtmFrame { number: 1000 + k, timestamp_us: 5_000_000 + 10_000 * k as i64, bodies: vec![Some(hand), wand], labelled, unlabelled });
    }
    Script {
        bodies: vec!["right hand".into(), "wand".into()],
        labels: vec!["hand_top".into(), "index_tip".into(), "thumb_tip".into(), "elbow".into()],
        axis_upwards: "+Z".into(),
        frames,
        ..Script::default()
    }
}

const CLIENT: &str = r#"
import asyncio, json, math, sys
import xml.etree.ElementTree as ET
import qtm_rt

port, wanted = int(sys.argv[1]), int(sys.argv[2])

def num(v):
    return None if math.isnan(v) else v

async def main():
    conn = await qtm_rt.connect("127.0.0.1", port=port, version="1.25", timeout=5)
    if conn is None:
        sys.exit("qtm_rt could not connect")
    version = (await conn.qtm_version()).decode()
    root = ET.fromstring(await conn.get_parameters(parameters=["3d", "6d"]))
    bodies = [b.findtext("Name") for b in root.find("The_6D").iter("Body")]
    labels = [l.findtext("Name") for l in root.find("The_3D").iter("Label")]
    frames = []
    done = asyncio.get_running_loop().create_future()
    def on_packet(p):
        _, six = p.get_6d()
        _, three = p.get_3d_markers()
        _, free = p.get_3d_markers_no_label()
        frames.append({
            "frame": p.framenumber,
            "timestamp": p.timestamp,
            "6d": [[[num(v) for v in pos], [num(v) for v in rot.matrix]] for pos, rot in six],
            "3d": [[num(m.x), num(m.y), num(m.z)] for m in three],
            "3dnolabels": [[m.x, m.y, m.z, m.id] for m in free],
        })
        if len(frames) >= wanted and not done.done():
            done.set_result(True)
    await conn.stream_frames(components=["6d", "3d", "3dnolabels"], on_packet=on_packet)
    await asyncio.wait_for(done, 20)
    await conn.stream_frames_stop()
    conn.disconnect()
    print(json.dumps({"version": version, "bodies": bodies, "labels": labels, "frames": frames[:wanted]}))

asyncio.run(main())
"#;

/// A JSON number the real client printed from a 32-bit float, as that float (the JSON text is
/// Python's shortest round-trip form of it).
fn f(v: &Value) -> Option<f32> {
    v.as_f64().map(|x| x as f32)
}

fn mapping() -> StreamMapping {
    StreamMapping {
        hands: vec![HandBinding { target: 0, rigid_body: Some("right hand".into()), labelled: vec!["index_tip".into(), "thumb_tip".into()] }],
        up: UpAxis::AsSent,
        unit_mm: 1.0,
    }
}

/// Reads `n` frames (or gives up after `limit`).
fn read_frames(client: &mut QtmClient, n: usize, limit: Duration) -> Vec<Frame> {
    let start = Instant::now();
    let mut frames = Vec::new();
    let mut frame = Frame::default();
    while frames.len() < n && start.elapsed() < limit {
        if client.poll(&mut frame, Duration::from_millis(100)).is_some() {
            frames.push(frame.clone());
        }
    }
    frames
}

fn mm(v: f64) -> f64 {
    (v * 1e3).round() / 1e3 + 0.0
}

fn close(ours: f64, real: f64, resolution: f64) {
    let real = f64::from(real as f32);
    let rounded = (real / resolution).round() * resolution + 0.0;
    assert!((ours - rounded).abs() <= resolution * 1e-6 && (ours - real).abs() <= resolution / 2.0 + 1e-12, "{ours} vs the real client's {real}");
}

#[test]
fn the_real_qtm_rt_client_and_ours_receive_what_the_server_sent() {
    let script = script();
    let n = script.frames.len();
    let server = qtm_server::start(script.clone());
    let dir = fingertrack_testkit::oracles::install(QTM_RT.0, &[&format!("{}=={}", QTM_RT.0, QTM_RT.1)]);
    let out = dir.run(CLIENT, &[server.port.to_string(), n.to_string()]);
    let got: Value = serde_json::from_str(&out).expect("the client prints JSON");

    // 1. The real client against what the server sent.
    assert!(got["version"].as_str().unwrap().contains("emulated"));
    assert_eq!(got["bodies"], serde_json::json!(["right hand", "wand"]));
    assert_eq!(got["labels"], serde_json::json!(["hand_top", "index_tip", "thumb_tip", "elbow"]));
    let real = got["frames"].as_array().unwrap();
    assert_eq!(real.len(), n);
    for (r, sent) in real.iter().zip(&script.frames) {
        assert_eq!(r["frame"].as_u64(), Some(u64::from(sent.number)));
        assert_eq!(r["timestamp"].as_i64(), Some(sent.timestamp_us));
        let six = r["6d"].as_array().unwrap();
        assert_eq!(six.len(), sent.bodies.len());
        for (b, s) in six.iter().zip(&sent.bodies) {
            let vals: Vec<Option<f32>> = b[0].as_array().unwrap().iter().chain(b[1].as_array().unwrap()).map(f).collect();
            match s {
                Some((p, rot)) => {
                    let want: Vec<Option<f32>> = p.iter().chain(rot).map(|&v| Some(v)).collect();
                    assert_eq!(vals, want, "frame {}", sent.number);
                }
                None => assert!(vals.iter().all(Option::is_none), "an untracked body is NaN"),
            }
        }
        let three = r["3d"].as_array().unwrap();
        assert_eq!(three.len(), sent.labelled.len());
        for (m, s) in three.iter().zip(&sent.labelled) {
            let vals: Vec<Option<f32>> = m.as_array().unwrap().iter().map(f).collect();
            assert_eq!(vals, s.map(|p| p.map(Some).to_vec()).unwrap_or(vec![None; 3]));
        }
        let free = r["3dnolabels"].as_array().unwrap();
        let want: Vec<(Vec<f32>, u64)> = sent.unlabelled.iter().map(|(p, id)| (p.to_vec(), u64::from(*id))).collect();
        let vals: Vec<(Vec<f32>, u64)> = free.iter().map(|m| ((0..3).map(|i| f(&m[i]).unwrap()).collect(), m[3].as_u64().unwrap())).collect();
        assert_eq!(vals, want);
    }

    // 2. Our client on the same server: the same frames as the real client received, with the
    // hand's body by name as target 0, the two labelled markers the device maps, the unlabelled
    // markers, at 1 µm / 1e-6.
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping());
    let ours = read_frames(&mut client, n, Duration::from_secs(20));
    assert_eq!(ours.len(), n, "{}", client.stats().summary());
    assert_eq!(client.version(), Some("1.25"));
    for (o, r) in ours.iter().zip(real) {
        assert_eq!(o.number, r["frame"].as_u64().unwrap());
        assert_eq!(o.ts, Some(r["timestamp"].as_i64().unwrap() as f64 / 1e6));
        let hand = &r["6d"][0];
        assert_eq!(o.bodies.len(), 1, "only the device's hand body");
        let b = &o.bodies[0];
        assert_eq!(b.id, 0);
        for i in 0..3 {
            close(b.position[i], hand[0][i].as_f64().unwrap(), 1e-3);
        }
        for i in 0..9 {
            close(b.rotation[i], hand[1][i].as_f64().unwrap(), 1e-6);
        }
        let mut want: Vec<[f64; 3]> = Vec::new();
        for label in [1, 2] {
            let m = &r["3d"][label];
            if let (Some(x), Some(y), Some(z)) = (f(&m[0]), f(&m[1]), f(&m[2])) {
                want.push([x, y, z].map(f64::from));
            }
        }
        for m in r["3dnolabels"].as_array().unwrap() {
            want.push([0, 1, 2].map(|i| f64::from(f(&m[i]).unwrap())));
        }
        assert_eq!(o.markers.len(), want.len(), "frame {}", o.number);
        for (m, w) in o.markers.iter().zip(&want) {
            assert_eq!(m.position, w.map(mm));
        }
    }
    let s = client.stats();
    assert_eq!((s.frames, s.dropped, s.out_of_order, s.rejected), (n as u64, 1, 0, 0), "frame 1010 is missing from the stream");
}

fn fault_script(plans: Vec<Vec<Step>>) -> Script {
    Script { plans, ..script() }
}

fn frames(range: std::ops::Range<usize>) -> Vec<Step> {
    range.map(Step::Frame).collect()
}

#[test]
fn a_packet_whose_component_sizes_do_not_fit_is_rejected_and_the_stream_goes_on() {
    let s = script();
    // A 3D component claiming 5 markers but carrying 4, inside a well-framed data packet.
    let mut bad = qtm_server::data_packet(&s.frames[0], &["3d".into()]);
    let count_at = 8 + 16 + 8;
    bad[count_at] = 5;
    // A data packet cut short inside its component (the packet size field says so).
    let good = qtm_server::data_packet(&s.frames[1], &["6d".into()]);
    let cut = qtm_server::packet(3, &good[8..good.len() - 20]);
    let mut plan = frames(0..3);
    plan.push(Step::Raw(bad));
    plan.push(Step::Raw(cut));
    plan.extend(frames(3..6));
    let server = qtm_server::start(fault_script(vec![plan]));
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping());
    let got = read_frames(&mut client, 6, Duration::from_secs(10));
    assert_eq!(got.iter().map(|f| f.number).collect::<Vec<_>>(), vec![1000, 1001, 1002, 1003, 1004, 1005]);
    let st = client.stats();
    assert_eq!(st.rejected, 2, "{}", st.summary());
    assert_eq!(st.reasons.get("packet: component size does not fit its count"), Some(&1));
    assert_eq!(st.reasons.get("packet: truncated"), Some(&1));
    assert_eq!(st.reconnects, 0, "a well-framed bad packet needs no reconnect");
}

#[test]
fn a_broken_size_field_or_unknown_packet_type_reconnects_with_back_off() {
    let mut plan1 = frames(0..2);
    plan1.push(Step::Raw(vec![3, 0, 0, 0, 3, 0, 0, 0])); // size 3 < header
    let mut plan2 = frames(2..4);
    plan2.push(Step::Raw(qtm_server::packet(77, b"?"))); // no such packet type
    let server = qtm_server::start(fault_script(vec![plan1, plan2, frames(4..8)]));
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping());
    let t0 = Instant::now();
    let got = read_frames(&mut client, 8, Duration::from_secs(20));
    let numbers: Vec<u64> = got.iter().map(|f| f.number).collect();
    // Each new connection plays from where its plan starts; numbers stay increasing.
    assert_eq!(numbers, vec![1000, 1001, 1002, 1003, 1004, 1005, 1006, 1007]);
    let st = client.stats();
    assert_eq!((st.rejected, st.reconnects), (2, 2), "{}", st.summary());
    assert_eq!(st.reasons.get("packet: bad packet size"), Some(&1));
    assert_eq!(st.reasons.get("packet: unknown packet type"), Some(&1));
    // Back-off: at least 250 ms before each reconnect (each connection that got through starts
    // the back-off anew).
    assert!(t0.elapsed() >= Duration::from_millis(500), "{:?}", t0.elapsed());
}

#[test]
fn a_server_that_disappears_is_reconnected_and_counted() {
    let mut plan1 = frames(0..3);
    plan1.push(Step::Close);
    let server = qtm_server::start(fault_script(vec![plan1, frames(3..6)]));
    let port = server.port;
    let mut client = QtmClient::new("127.0.0.1", port, mapping());
    let got = read_frames(&mut client, 6, Duration::from_secs(10));
    assert_eq!(got.len(), 6);
    assert_eq!(client.stats().reconnects, 1);
    assert_eq!(client.stats().reasons.get("connection: server closed the connection"), Some(&1));
    // Then the server goes away for good: attempts fail, are counted, back off; no panic.
    drop(server);
    let mut frame = Frame::default();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1500) {
        assert!(client.poll(&mut frame, Duration::from_millis(50)).is_none());
    }
    let st = client.stats();
    let refused = st.reasons.get("connection: cannot connect").copied().unwrap_or(0);
    assert!((2..=6).contains(&refused), "attempts back off: {refused} in 1.5 s\n{}", st.summary());
}

#[test]
fn unknown_protocol_versions_are_refused_and_an_older_one_is_negotiated() {
    let server = qtm_server::start(Script { versions: vec!["9.99".into()], ..script() });
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping());
    let got = read_frames(&mut client, 1, Duration::from_millis(800));
    assert!(got.is_empty());
    assert!(client.stats().reasons.get("connection: unknown protocol version").copied().unwrap_or(0) >= 1, "{}", client.stats().summary());
    drop(server);

    let server = qtm_server::start(Script { versions: vec!["1.21".into()], ..script() });
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping());
    let got = read_frames(&mut client, 3, Duration::from_secs(5));
    assert_eq!(got.len(), 3);
    assert_eq!(client.version(), Some("1.21"));
}

#[test]
fn a_body_name_that_qtm_does_not_have_is_reported_and_gives_no_target() {
    let server = qtm_server::start(script());
    let mut m = mapping();
    m.hands[0].rigid_body = Some("left hand".into());
    let mut client = QtmClient::new("127.0.0.1", server.port, m);
    let got = read_frames(&mut client, 2, Duration::from_secs(5));
    assert!(got.iter().all(|f| f.bodies.is_empty()));
    let messages = client.take_messages().join("\n");
    assert!(messages.contains("\"left hand\" is not among QTM's 6D bodies (\"right hand\", \"wand\")"), "{messages}");
}

#[test]
fn a_y_up_room_in_metres_is_converted_as_the_device_says() {
    let server = qtm_server::start(script());
    let m = StreamMapping { up: UpAxis::YToZ, unit_mm: 1000.0, ..mapping() };
    let mut client = QtmClient::new("127.0.0.1", server.port, m);
    let got = read_frames(&mut client, 1, Duration::from_secs(5));
    // Sent (100, −50.25, 900.125) "metres", y-up → (100, −900.125, −50.25) m → mm.
    assert_eq!(got[0].bodies[0].position, [100_000.0, -900_125.0, -50_250.0]);
}

#[test]
fn a_new_measurement_starts_the_frame_numbers_again() {
    let mut s = script();
    // The first five frames again, numbered from 1 as a new QTM measurement numbers them.
    let again: Vec<QtmFrame> = s.frames[..5].iter().enumerate().map(|(k, f)| QtmFrame { number: 1 + k as u32, ..f.clone() }).collect();
    let first_again = s.frames.len();
    s.frames.extend(again);
    let mut plan = frames(0..5);
    plan.push(Step::Raw(qtm_server::packet(6, &[3]))); // event: capture started
    plan.extend(frames(first_again..first_again + 5));
    let server = qtm_server::start(Script { plans: vec![plan], ..s });
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping());
    let got = read_frames(&mut client, 10, Duration::from_secs(5));
    assert_eq!(got.iter().map(|f| f.number).collect::<Vec<_>>(), vec![1000, 1001, 1002, 1003, 1004, 1, 2, 3, 4, 5]);
    // The event made the client ask for the parameters again; their answer is read, not rejected.
    let mut frame = Frame::default();
    let _ = client.poll(&mut frame, Duration::from_millis(300));
    let st = client.stats();
    assert_eq!((st.restarts, st.out_of_order, st.rejected), (1, 0, 0), "{}", st.summary());
}
