//! The packet codecs never panic, whatever the bytes: valid packets of the emulated servers,
//! mutated (bytes flipped, cut, extended), and plain random bytes, through every reader and every
//! NatNet version.

#[path = "support/natnet_server.rs"]
mod natnet_server;
#[path = "support/qtm_server.rs"]
mod qtm_server;

use fingertrack_mocap::natnet::{self, FrameData, Version};
use fingertrack_mocap::qtm::{self, DataPacket};
use proptest::prelude::*;

fn qtm_packet() -> Vec<u8> {
    let f = qtm_server::QtmFrame {
        number: 3,
        timestamp_us: 99,
        bodies: vec![Some(([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])), None],
        labelled: vec![Some([4.0, 5.0, 6.0]), None],
        unlabelled: vec![([7.0, 8.0, 9.0], 4)],
    };
    qtm_server::data_packet(&f, &["6d".into(), "3d".into(), "3dnolabels".into()])
}

fn natnet_script(version: (u8, u8)) -> natnet_server::Script {
    natnet_server::Script {
        version,
        rigid_bodies: vec![("hand".into(), 1)],
        marker_sets: vec![("hand".into(), vec!["a".into(), "b".into()])],
        frames: vec![natnet_server::NnFrame {
            number: 5,
            timestamp: 1.5,
            marker_sets: vec![vec![[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]],
            unlabelled: vec![(9, [1.0, 1.0, 1.0])],
            labelled: vec![(1 << 16 | 1, [0.1, 0.2, 0.3], 0)],
            bodies: vec![natnet_server::NnBody { id: 1, position: [0.0; 3], orientation: [0.0, 0.0, 0.0, 1.0], tracked: true }],
        }],
        ..Default::default()
    }
}

const VERSIONS: [(u8, u8); 7] = [(2, 5), (2, 10), (3, 0), (3, 1), (4, 0), (4, 1), (4, 2)];

fn all_natnet(bytes: &[u8]) {
    let mut out = FrameData::default();
    for v in VERSIONS {
        let v = Version(v.0, v.1);
        let _ = natnet::parse_frame(bytes, v, &mut out);
        let _ = natnet::parse_descriptions(bytes, v);
    }
    let _ = natnet::parse_server_info(bytes);
    let _ = natnet::message(bytes);
}

fn all_qtm(bytes: &[u8]) {
    let mut p = DataPacket::default();
    let _ = qtm::parse_data(bytes, &mut p);
    let _ = qtm::header(bytes);
    let _ = qtm::parse_parameters(&String::from_utf8_lossy(bytes));
}

#[test]
fn the_emulated_servers_packets_read_back() {
    let mut p = DataPacket::default();
    let packet = qtm_packet();
    qtm::parse_data(&packet[8..], &mut p).unwrap();
    assert_eq!((p.frame, p.bodies.as_ref().unwrap().len(), p.unlabelled.as_ref().unwrap().len()), (3, 2, 1));
    for v in VERSIONS {
        let s = natnet_script(v);
        let m = natnet_server::frame(&s, &s.frames[0]);
        let (id, payload) = natnet::message(&m).unwrap();
        assert_eq!(id, natnet::id::FRAME_OF_DATA);
        let mut out = FrameData::default();
        natnet::parse_frame(payload, Version(v.0, v.1), &mut out).unwrap_or_else(|e| panic!("NatNet {v:?}: {e}"));
        assert_eq!((out.number, out.bodies.len(), out.timestamp), (5, 1, if v >= (2, 7) { 1.5 } else { 1.5f32 as f64 }));
        let d = natnet_server::model_def(&s);
        let names = natnet::parse_descriptions(&d[4..], Version(v.0, v.1)).unwrap();
        assert_eq!(names.body_name(1), Some("hand"), "NatNet {v:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn mutated_packets_never_panic(at in 0usize..400, byte in any::<u8>(), cut in 0usize..400, v in 0usize..VERSIONS.len(), extra in proptest::collection::vec(any::<u8>(), 0..16)) {
        let mut q = qtm_packet()[8..].to_vec();
        let i = at % q.len();
        q[i] = byte;
        q.truncate(cut.max(1));
        q.extend_from_slice(&extra);
        all_qtm(&q);
        let s = natnet_script(VERSIONS[v]);
        for mut m in [natnet_server::frame(&s, &s.frames[0])[4..].to_vec(), natnet_server::model_def(&s)[4..].to_vec(), natnet_server::server_info(VERSIONS[v])[4..].to_vec()] {
            let i = at % m.len();
            m[i] = byte;
            m.truncate(cut.max(1));
            m.extend_from_slice(&extra);
            all_natnet(&m);
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        all_qtm(&bytes);
        all_natnet(&bytes);
    }
}
