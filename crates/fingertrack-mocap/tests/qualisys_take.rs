//! The real Qualisys take served live through the emulated QTM server gives the same tracking
//! result as importing the file offline.
//!
//! Offline: the take is imported as `fingertrack import qualisys` does it (hand-back markers →
//! target body 0, the five tips → unlabelled `3d` points; `fingertrack_import::import_file`) and
//! the DTrack recording is read back. Live: the emulated server sends, per frame, what QTM would:
//! the target pose as the 6D body "hand_back" (32-bit floats), every labelled marker of the take
//! in the 3D component and the tip points in 3DNoLabels; our client reads it with a device that
//! names the rigid body. Frames and tracker results must be equal, frame for frame (QTM's 6D
//! component carries no quality; the tracker only asks whether a body is tracked).
//!
//! The take ships in the repository (`testdata/qualisys-hand/`, BSD-3, with its license).

#[path = "support/qtm_server.rs"]
mod qtm_server;

use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
use fingertrack_import::{QualisysTsv, TakeFormat, TakeFrame, TakeReader, convert_file, import_file};
use fingertrack_mocap::qtm_client::QtmClient;
use fingertrack_mocap::{HandBinding, MocapSource, StreamMapping, UpAxis};
use fingertrack_testkit::qualisys_hand;
use qtm_server::{QtmFrame, Script};
use std::time::{Duration, Instant};

fn f32s<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

#[test]
fn the_real_take_served_live_tracks_as_the_offline_import() {
    let path = qualisys_hand::take();
    // Offline: the import's DTrack recording, read back.
    let mut recording = Vec::new();
    import_file(&path, TakeFormat::QualisysTsv, &qualisys_hand::conversion(), true, &mut recording, None, &mut |_| {}).expect("the take imports");
    let mut reader = RecordingReader::new(recording.as_slice());
    let mut offline = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        let mut f = Frame::default();
        parse_datagram(d, &mut f).expect("the import writes good datagrams");
        offline.push(f);
    }
    assert_eq!(offline.len(), 6000);

    // Live: what QTM would send for the same take.
    let mut tsv = QualisysTsv::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap())).unwrap();
    let labels = tsv.labels().to_vec();
    let mut row = TakeFrame::default();
    let mut frames = Vec::new();
    for f in &offline {
        assert!(tsv.read_frame(&mut row).unwrap());
        assert_eq!(row.number, f.number);
        frames.push(QtmFrame {
            number: f.number as u32,
            timestamp_us: (f.ts.unwrap() * 1e6).round() as i64,
            bodies: vec![f.body(0).map(|b| (f32s(b.position), f32s(b.rotation)))],
            labelled: row.positions.iter().map(|p| p.map(|p| f32s(p.to_array()))).collect(),
            unlabelled: f.markers.iter().map(|m| (f32s(m.position), m.id)).collect(),
        });
    }
    let server = qtm_server::start(Script { bodies: vec!["hand_back".into()], labels, axis_upwards: "+Z".into(), frames, ..Script::default() });
    let device = qualisys_hand::device(Some("hand_back"));
    let hand = &device.hands[0];
    let mapping = StreamMapping {
        hands: vec![HandBinding { target: hand.target, rigid_body: hand.rigid_body.clone(), labelled: vec![] }],
        up: UpAxis::AsSent,
        unit_mm: 1.0,
    };
    let mut client = QtmClient::new("127.0.0.1", server.port, mapping);
    let mut live = Vec::new();
    let mut frame = Frame::default();
    let start = Instant::now();
    while live.len() < offline.len() && start.elapsed() < Duration::from_secs(60) {
        if client.poll(&mut frame, Duration::from_millis(100)).is_some() {
            live.push(frame.clone());
        }
    }
    assert_eq!(live.len(), offline.len(), "{}", client.stats().summary());
    for (l, o) in live.iter().zip(&offline) {
        let mut o = o.clone();
        for b in &mut o.bodies {
            b.quality = 1.0;
        }
        assert_eq!(l, &o, "frame {}", o.number);
    }

    // The same tracking result, frame for frame.
    let profile = qualisys_hand::profile_from_labelled_tips(&convert_file(&path, TakeFormat::QualisysTsv, &qualisys_hand::conversion()).unwrap());
    let mut a = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let mut b = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
    let (mut ra, mut rb) = (a.new_result(), b.new_result());
    let mut assigned = 0usize;
    for (l, o) in live.iter().zip(&offline) {
        a.process(o, &mut ra);
        b.process(l, &mut rb);
        assert_eq!(ra, rb, "frame {}", o.number);
        assert_eq!(a.assignments(), b.assignments(), "frame {}", o.number);
        assigned += a.assignments().len();
    }
    assert_eq!(a.stats(), b.stats());
    assert!(assigned > 25_000, "the take is tracked: {assigned} tip markers identified");
    eprintln!("qualisys take live through QTM RT = offline import: {} frames, {assigned} tip markers identified; {}", live.len(), client.stats().summary());
}
