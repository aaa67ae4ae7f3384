//! The C3D reader against files written by an independent writer: the `c3d` package from PyPI,
//! driven by tests/write_c3d.py (installed by the test itself: fingertrack-testkit). The expected points
//! are the script's documented formula, computed here again.

use fingertrack_import::*;
use glam::DVec3;
use proptest::prelude::*;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;


const LABELS: [&str; 5] = ["hand_top", "hand_left", "hand_right", "index_tip", "thumb_tip"];
const BASE: [[f64; 3]; 5] = [
    [100.25, 200.5, 300.75],
    [60.0, 230.25, 290.5],
    [64.5, 198.0, -292.25],
    [150.75, 260.0, 330.0],
    [-120.5, 250.25, 310.5],
];

/// Point `i` of frame `f` as the script writes it; `None` where it writes a missing point.
fn expected(f: usize, i: usize) -> Option<DVec3> {
    if (f, i) == (0, 3) || (f, i) == (2, 4) {
        return None;
    }
    let ff = f as f64;
    let mut p = DVec3::from_array(BASE[i]) + DVec3::new(3.5 * ff, -1.25 * ff, 0.75 * ff);
    if i >= 3 {
        p.x += 0.5 * ff * i as f64;
    }
    Some(p)
}

/// Runs the Python writer once per test binary; the directory with float.c3d and int.c3d.
fn files() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("fingertrack-c3d-test-{}", std::process::id()));
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/write_c3d.py");
        let py = fingertrack_testkit::oracles::install("c3d-bvhio", &["c3d==0.6.0", "bvhio==1.5.4", "numpy>=1.24"]);
        let out = py.command().arg(&script).arg(&dir).output().unwrap_or_else(|e| panic!("cannot run {} for the C3D tests ({e})", py.python));
        assert!(out.status.success(), "the independent C3D writer failed:\n{}", String::from_utf8_lossy(&out.stderr));
        dir
    })
}

fn read_all(bytes: Vec<u8>) -> (C3dInfo, Vec<TakeFrame>) {
    let mut r = C3dReader::new(Cursor::new(bytes)).unwrap();
    let mut frames = Vec::new();
    let mut f = TakeFrame::default();
    while r.read_frame(&mut f).unwrap() {
        frames.push(f.clone());
    }
    (r.info().clone(), frames)
}

#[test]
fn float_and_integer_files_read_exactly_the_written_points() {
    for (name, scale) in [("float.c3d", -1.0), ("int.c3d", 0.25)] {
        let (info, frames) = read_all(std::fs::read(files().join(name)).unwrap());
        assert_eq!(info.labels, LABELS, "{name}");
        assert_eq!(info.scale, scale, "{name}");
        assert_eq!(info.is_float(), scale < 0.0);
        assert_eq!((info.rate_hz, info.first_frame, info.frames), (120.0, 5, 4), "{name}");
        assert_eq!(info.analog_per_frame, 4, "{name}: 2 channels x 2 samples");
        assert_eq!(frames.len(), 4);
        for (f, frame) in frames.iter().enumerate() {
            assert_eq!(frame.number, 5 + f as u64);
            assert_eq!(frame.time, (4 + f) as f64 / 120.0);
            for i in 0..5 {
                assert_eq!(frame.positions[i], expected(f, i), "{name}: frame {f}, point {i}");
            }
        }
    }
}

#[test]
fn a_c3d_take_converts_to_a_moving_target_and_unlabelled_points() {
    let conv = Conversion {
        target_markers: LABELS[..3].iter().map(|s| s.to_string()).collect(),
        finger_markers: vec![("index_tip".into(), "index".into()), ("thumb_tip".into(), "thumb_tip".into())],
        body_id: 1,
        ts_offset_s: 3600.0,
        ..Conversion::default()
    };
    let take = convert_file(&files().join("int.c3d"), TakeFormat::C3d, &conv).unwrap();
    assert_eq!(take.summary.counts.frames, 4);
    assert_eq!(take.summary.counts.finger_missing, [1, 1]);
    assert_eq!(take.summary.counts.target_lost, 0);
    let b0 = take.frames[0].frame.body(1).unwrap();
    for (f, c) in take.frames.iter().enumerate() {
        assert_eq!(c.frame.number, 5 + f as u64);
        assert!((c.frame.ts.unwrap() - (3600.0 + (4 + f) as f64 / 120.0)).abs() < 1e-9);
        // The target only translates, by (3.5, -1.25, 0.75) mm a frame.
        let b = c.frame.body(1).unwrap();
        for k in 0..9 {
            assert!((b.rotation[k] - b0.rotation[k]).abs() < 1e-9);
        }
        let step = DVec3::from_array(b.position) - DVec3::from_array(b0.position);
        assert!((step - f as f64 * DVec3::new(3.5, -1.25, 0.75)).length() < 1e-9);
        assert!(c.target.unwrap().rms_mm < 1e-9 && b.quality > 1.0 - 1e-9);
        // The origin is the target markers' centroid.
        let centroid = (0..3).map(|i| expected(f, i).unwrap()).sum::<DVec3>() / 3.0;
        assert!((DVec3::from_array(b.position) - centroid).length() < 1e-9);
        // Seen finger points, each the labelled input.
        let seen = [3, 4].iter().filter(|&&i| expected(f, i).is_some()).count();
        assert_eq!(c.frame.markers.len(), seen);
        for (n, m) in c.frame.markers.iter().enumerate() {
            let i = if c.label(&conv, n) == Some("index") { 3 } else { 4 };
            assert_eq!(Some(DVec3::from_array(m.position)), expected(f, i));
        }
    }
}

#[test]
fn other_processor_types_and_damaged_files_give_clear_errors() {
    let good = std::fs::read(files().join("int.c3d")).unwrap();
    let param_start = (good[0] as usize - 1) * 512;
    for (ty, word) in [(85u8, "DEC"), (86, "MIPS")] {
        let mut b = good.clone();
        b[param_start + 3] = ty;
        let e = C3dReader::new(Cursor::new(b)).err().expect("rejected").to_string();
        assert!(e.contains(word) && e.contains("Intel"), "{e}");
    }
    let mut b = good.clone();
    b[1] = 0x51;
    let e = C3dReader::new(Cursor::new(b)).err().unwrap().to_string();
    assert!(e.contains("not a C3D file"), "{e}");
    let e = C3dReader::new(Cursor::new(good[..300].to_vec())).err().unwrap().to_string();
    assert!(e.contains("shorter than its 512-byte header"), "{e}");

    // Cut inside the third frame: two frames, then one error naming the frame, then the end.
    let data = 512 * (C3dReader::new(Cursor::new(good.clone())).unwrap().info().data_start_block as usize - 1);
    let frame_bytes = (4 * 5 + 4) * 2;
    let mut r = C3dReader::new(Cursor::new(good[..data + 2 * frame_bytes + 10].to_vec())).unwrap();
    let mut f = TakeFrame::default();
    assert!(r.read_frame(&mut f).unwrap() && r.read_frame(&mut f).unwrap());
    match r.read_frame(&mut f) {
        Err(ImportError::Row(e)) => assert_eq!(e.to_string(), "frame 3: the file ends inside frame 3 of the 4 it declares (10 of its 48 bytes)"),
        other => panic!("expected a frame error, got {other:?}"),
    }
    assert!(!r.read_frame(&mut f).unwrap());
    // Skipping: counted instead.
    let mut r = C3dReader::new(Cursor::new(good[..data + 2 * frame_bytes + 10].to_vec())).unwrap();
    r.set_skip_bad_rows(true);
    let mut n = 0;
    while r.read_frame(&mut f).unwrap() {
        n += 1;
    }
    assert_eq!((n, r.rows_rejected(), r.drain_row_errors().len()), (2, 1, 1));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    /// Whatever bytes are damaged or cut off, the reader returns values or errors, never panics.
    #[test]
    fn damaged_files_never_panic(
        edits in proptest::collection::vec((0usize..3072, any::<u8>()), 0..12),
        cut in 0usize..3500,
    ) {
        let mut b = std::fs::read(files().join(if cut % 2 == 0 { "int.c3d" } else { "float.c3d" })).unwrap();
        for (at, v) in edits {
            if at < b.len() {
                b[at] = v;
            }
        }
        b.truncate(cut.max(1));
        if let Ok(mut r) = C3dReader::new(Cursor::new(b)) {
            let mut f = TakeFrame::default();
            let mut n = 0;
            while let Ok(true) = r.read_frame(&mut f) {
                n += 1;
                prop_assert!(n <= 70_000);
                prop_assert_eq!(f.positions.len(), r.labels().len());
            }
        }
    }
}
