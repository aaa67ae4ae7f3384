//! The TSV reader's header and row rules, and the conversion on hand-computed cases.

use fingertrack_import::*;
use glam::{DMat3, DVec3};

fn tsv(text: &str) -> Result<QualisysTsv<&[u8]>, ImportError> {
    QualisysTsv::new(text.as_bytes())
}

fn read_err(r: &mut QualisysTsv<&[u8]>) -> RowError {
    let mut f = TakeFrame::default();
    match r.read_frame(&mut f) {
        Err(ImportError::Row(e)) => e,
        other => panic!("expected a row error, got {other:?}"),
    }
}

const HEAD: &str = "NO_OF_FRAMES\t3\r\nNO_OF_MARKERS\t2\r\nFREQUENCY\t50\r\nMARKER_NAMES\ta\tb\r\n";

#[test]
fn header_is_parsed_and_columns_found_by_name() {
    // Columns in another order than MARKER_NAMES, an extra column, CR LF, a trailing tab.
    let text = format!("{HEAD}Frame\tTime\tb X\tb Y\tb Z\textra\ta X\ta Y\ta Z\t\r\n3\t0.04\t4\t5\t6\tjunk\t1\t2\t3\t\r\n");
    let mut r = tsv(&text).unwrap();
    assert_eq!(r.header().frames, Some(3));
    assert_eq!(r.header().frequency_hz, Some(50.0));
    assert_eq!(r.labels(), ["a", "b"]);
    assert_eq!(r.declared_frames(), Some(3));
    let mut f = TakeFrame::default();
    assert!(r.read_frame(&mut f).unwrap());
    assert_eq!((f.number, f.time), (3, 0.04));
    assert_eq!(f.positions, [Some(DVec3::new(1.0, 2.0, 3.0)), Some(DVec3::new(4.0, 5.0, 6.0))]);
    assert!(!r.read_frame(&mut f).unwrap());
}

#[test]
fn rows_without_a_column_header_are_read_positionally() {
    // Only X Y Z per marker: frames count from 1, time from FREQUENCY.
    let text = format!("{HEAD}1\t2\t3\tNaN\tnan\tNAN\n1.5\t2\t3\t4\t5\t6\n");
    let mut r = tsv(&text).unwrap();
    let mut f = TakeFrame::default();
    assert!(r.read_frame(&mut f).unwrap());
    assert_eq!((f.number, f.time, f.positions[1]), (1, 0.0, None));
    assert!(r.read_frame(&mut f).unwrap());
    assert_eq!((f.number, f.time), (2, 0.02));
    // Frame and Time then the triples.
    let text = format!("{HEAD}17\t0.5\t1\t2\t3\t4\t5\t6\n");
    let mut r = tsv(&text).unwrap();
    assert!(r.read_frame(&mut f).unwrap());
    assert_eq!((f.number, f.time), (17, 0.5));
    // Anything else is not a layout.
    let e = tsv(&format!("{HEAD}1\t2\t3\t4\n")).err().unwrap().to_string();
    assert!(e.contains("4 fields") && e.contains("must have 8") && e.contains("or 6"), "{e}");
}

#[test]
fn unusable_headers_are_rejected_with_the_reason() {
    let e = tsv("NO_OF_FRAMES\t3\nFrame\tTime\n").err().unwrap().to_string();
    assert!(e.contains("no MARKER_NAMES"), "{e}");
    let e = tsv("NO_OF_MARKERS\t3\nMARKER_NAMES\ta\tb\nFrame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\n").err().unwrap().to_string();
    assert_eq!(e, "NO_OF_MARKERS is 3 but MARKER_NAMES lists 2 names");
    let e = tsv("MARKER_NAMES\ta\tb\nFrame\tTime\ta X\ta Y\ta Z\tb X\tb Z\n").err().unwrap().to_string();
    assert!(e.contains("no column \"b Y\"") && e.contains("line 2"), "{e}");
    let e = tsv("FREQUENCY\tfast\nMARKER_NAMES\ta\n").err().unwrap().to_string();
    assert_eq!(e, "header line 1: FREQUENCY \"fast\" is not a frequency in Hz");
    let e = tsv("MARKER_NAMES\ta\ta\n").err().unwrap().to_string();
    assert!(e.contains("\"a\" twice"), "{e}");
    // Header only: a take without frames.
    let mut r = tsv("MARKER_NAMES\ta\n").unwrap();
    assert!(!r.read_frame(&mut TakeFrame::default()).unwrap());
}

#[test]
fn malformed_rows_name_line_and_column_and_the_reader_goes_on() {
    let cols = "Frame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\n";
    let rows = "1\t0\t1\t2\t3\t4\t5\t6\n\
                2\t0.02\t1\t2\t3\t4\tnan\t6\n\
                3\t0.04\t1\t2\t3\t4\t5\n\
                x\t0.06\t1\t2\t3\t4\t5\t6\n\
                5\t0.08\t1\t2\tinf\t4\t5\t6\n\
                6\t0.1\t1\t2\t3\t4\t5\t6\n";
    let text = format!("{HEAD}{cols}{rows}");
    let mut r = tsv(&text).unwrap();
    let mut f = TakeFrame::default();
    assert!(r.read_frame(&mut f).unwrap());
    let e = read_err(&mut r);
    assert_eq!(e.to_string(), "line 7, column 7 (b Y): missing while the marker's other coordinates are present");
    let e = read_err(&mut r);
    assert_eq!(e.to_string(), "line 8: 7 fields, expected 8");
    let e = read_err(&mut r);
    assert_eq!(e.to_string(), "line 9, column 1 (Frame): \"x\" is not a frame number");
    let e = read_err(&mut r);
    assert_eq!(e.to_string(), "line 10, column 5 (a Z): \"inf\" is not a number");
    assert!(r.read_frame(&mut f).unwrap());
    assert_eq!(f.number, 6);
    assert!(!r.read_frame(&mut f).unwrap());

    // Skipping: the same four rows counted, their messages kept, the good rows read.
    let mut r = tsv(&text).unwrap();
    r.set_skip_bad_rows(true);
    let mut numbers = Vec::new();
    while r.read_frame(&mut f).unwrap() {
        numbers.push(f.number);
    }
    assert_eq!(numbers, [1, 6]);
    assert_eq!(r.rows_rejected(), 4);
    let lines: Vec<u64> = r.drain_row_errors().iter().map(|e| e.line).collect();
    assert_eq!(lines, [7, 8, 9, 10]);
    assert!(r.drain_row_errors().is_empty());
}

#[test]
fn non_utf8_and_overlong_lines_are_bad_rows_not_panics() {
    let mut bytes = format!("{HEAD}1\t0\t1\t2\t3\t4\t5\t6\n").into_bytes();
    bytes.extend_from_slice(b"2\t0.02\t\xff\xfe\t2\t3\t4\t5\t6\n");
    bytes.extend(std::iter::repeat_n(b'1', fingertrack_import::qualisys::MAX_LINE_LEN + 10));
    bytes.extend_from_slice(b"\n3\t0.04\t1\t2\t3\t4\t5\t6\n");
    let mut r = QualisysTsv::new(&bytes[..]).unwrap();
    r.set_skip_bad_rows(true);
    let mut f = TakeFrame::default();
    let mut numbers = Vec::new();
    while r.read_frame(&mut f).unwrap() {
        numbers.push(f.number);
    }
    assert_eq!(numbers, [1, 3]);
    let errors: Vec<String> = r.drain_row_errors().iter().map(|e| e.to_string()).collect();
    assert_eq!(errors.len(), 2);
    assert!(errors[0].starts_with("line 6: not UTF-8"), "{errors:?}");
    assert!(errors[1].starts_with("line 7: longer than"), "{errors:?}");
}

/// A take in memory: markers a, b, c (target) and f1, f2 (fingers).
struct Memory {
    labels: Vec<String>,
    frames: std::vec::IntoIter<TakeFrame>,
}

impl TakeReader for Memory {
    fn labels(&self) -> &[String] {
        &self.labels
    }
    fn rate_hz(&self) -> Option<f64> {
        None
    }
    fn declared_frames(&self) -> Option<u64> {
        None
    }
    fn read_frame(&mut self, frame: &mut TakeFrame) -> Result<bool, ImportError> {
        match self.frames.next() {
            Some(f) => {
                *frame = f;
                Ok(true)
            }
            None => Ok(false),
        }
    }
    fn rows_rejected(&self) -> u64 {
        0
    }
    fn drain_row_errors(&mut self) -> Vec<RowError> {
        Vec::new()
    }
}

fn memory(frames: Vec<TakeFrame>) -> Memory {
    Memory { labels: ["a", "b", "c", "f1", "f2"].map(String::from).to_vec(), frames: frames.into_iter() }
}

fn conversion() -> Conversion {
    Conversion {
        target_markers: ["a", "b", "c"].map(String::from).to_vec(),
        finger_markers: vec![("f1".into(), "index".into()), ("f2".into(), "middle".into())],
        ..Conversion::default()
    }
}

/// A right triangle a=(0,0,0), b=(30,0,0), c=(0,40,0) and two finger points, moved rigidly.
fn triangle(r: DMat3, t: DVec3, number: u64) -> TakeFrame {
    let pts = [[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [0.0, 40.0, 0.0], [10.0, 10.0, 20.0], [-5.0, 60.0, 3.0]];
    TakeFrame { number, time: number as f64 * 0.01, positions: pts.iter().map(|p| Some(r * DVec3::from_array(*p) + t)).collect() }
}

#[test]
fn target_geometry_is_centred_with_x_toward_the_first_marker() {
    let mut take = memory(vec![triangle(DMat3::IDENTITY, DVec3::ZERO, 1)]);
    let g = estimate_target_geometry(&mut take, &conversion()).unwrap();
    // Centroid (10, 40/3, 0); a − c = (−10, −40/3, 0), length 50/3.
    let l = &g.local;
    assert!((l[0] - DVec3::new(50.0 / 3.0, 0.0, 0.0)).length() < 1e-12, "{l:?}");
    assert!(((l[0] - l[1]).length() - 30.0).abs() < 1e-12 && ((l[0] - l[2]).length() - 40.0).abs() < 1e-12);
    assert!(((l[1] - l[2]).length() - 50.0).abs() < 1e-12);
    assert!(l.iter().all(|p| p.z.abs() < 1e-12));
    assert!(l.iter().copied().sum::<DVec3>().length() < 1e-12);
    // x = (a − centroid)/|…| = (−0.6, −0.8, 0); b − centroid = (20, −40/3, 0);
    // z ∥ x × (b − centroid) = (0, 0, 8 + 16) → +z; y = z × x = (0.8, −0.6, 0);
    // so b's local y = (b − centroid) · y = 16 + 8 = 24.
    assert!((l[1].y - 24.0).abs() < 1e-12, "{:?}", l[1]);
}

#[test]
fn pose_follows_a_known_rigid_motion_and_the_target_is_lost_below_three_markers() {
    let r90 = DMat3::from_rotation_z(90f64.to_radians());
    let t = DVec3::new(10.0, 20.0, 30.0);
    let mut second = triangle(r90, t, 2);
    second.positions[3] = None; // f1 not seen
    let mut third = triangle(DMat3::IDENTITY, DVec3::ZERO, 3);
    third.positions[1] = None; // two target markers left
    let frames = vec![triangle(DMat3::IDENTITY, DVec3::ZERO, 1), second, third];
    let conv = conversion();
    let geometry = estimate_target_geometry(&mut memory(frames.clone()), &conv).unwrap();
    assert_eq!(geometry.frames_used, 2);
    let mut c = Converter::new(conv.clone(), memory(vec![]).labels(), geometry).unwrap();
    let mut out = Vec::new();
    for f in &frames {
        let mut o = ConvertedFrame::default();
        c.convert(f, &mut o);
        out.push(o);
    }
    let b1 = out[0].frame.bodies[0];
    let b2 = out[1].frame.bodies[0];
    let (r1, r2) = (DMat3::from_cols_array(&b1.rotation), DMat3::from_cols_array(&b2.rotation));
    // The second pose is the first turned by 90° about z and moved by t.
    assert!((r2 * r1.transpose() - r90).abs_diff_eq(DMat3::ZERO, 1e-12));
    assert!((DVec3::from_array(b2.position) - (r90 * DVec3::from_array(b1.position) + t)).length() < 1e-9);
    assert_eq!(b1.id, 0);
    assert!((b1.quality - 1.0).abs() < 1e-12);
    // Centroid of the triangle in the room: the body origin.
    assert!((DVec3::from_array(b1.position) - DVec3::new(10.0, 40.0 / 3.0, 0.0)).length() < 1e-12);
    assert_eq!(out[1].frame.markers.len(), 1);
    assert_eq!(out[1].label(&conv, 0), Some("middle"));
    assert!((DVec3::from_array(out[1].frame.markers[0].position) - (r90 * DVec3::new(-5.0, 60.0, 3.0) + t)).length() < 1e-12);
    assert!(out[2].frame.bodies.is_empty());
    assert_eq!(out[2].target_status, Some(TargetStatus::TooFewMarkers { seen: 2 }));
    assert_eq!(out[2].frame.markers.len(), 2);
    let k = c.counts();
    assert_eq!((k.frames, k.target_lost, k.target_too_few_markers), (3, 1, 1));
    assert_eq!((k.target_missing.clone(), k.finger_missing.clone()), (vec![0, 1, 0], vec![1, 0]));
    assert_eq!((out[0].frame.number, out[1].frame.ts), (1, Some(0.02)));
}

#[test]
fn a_displaced_target_marker_gives_a_residual_quality_and_the_rms_limit() {
    // Four target markers of a square; one corner measured d = 2 mm off in z. A rigid motion
    // moves the corners' z by translation and tilts, which span every pattern but the saddle
    // (+1, −1, +1, −1); (0, 0, d, 0) projects onto the saddle as d/4 per corner: to first order
    // the best fit leaves 0.5 mm at every corner, rms 0.5 mm.
    let labels = ["a", "b", "c", "d"].map(String::from).to_vec();
    let sq = [[0.0, 0.0, 0.0], [40.0, 0.0, 0.0], [40.0, 40.0, 0.0], [0.0, 40.0, 0.0]];
    let frame = |dz: f64| TakeFrame {
        number: 1,
        time: 0.0,
        positions: sq.iter().enumerate().map(|(i, p)| Some(DVec3::from_array(*p) + DVec3::Z * if i == 2 { dz } else { 0.0 })).collect(),
    };
    let conv = Conversion { target_markers: labels.clone(), max_target_rms_mm: 0.8, ..Conversion::default() };
    let mut est = TargetGeometryEstimator::new(4);
    assert!(est.add(&frame(0.0).positions.iter().map(|p| p.unwrap()).collect::<Vec<_>>()));
    let mut c = Converter::new(conv.clone(), &labels, est.estimate().unwrap()).unwrap();
    let mut o = ConvertedFrame::default();
    c.convert(&frame(2.0), &mut o);
    let pose = o.target.unwrap();
    let rms = ((0..4).map(|k| (pose.to_room(c.geometry().local[k]) - frame(2.0).positions[k].unwrap()).length_squared()).sum::<f64>() / 4.0).sqrt();
    assert!((pose.rms_mm - rms).abs() < 1e-9);
    assert!((rms - 0.5).abs() < 1e-3, "rms {rms}");
    assert!((o.frame.bodies[0].quality - 1.0 / (1.0 + rms)).abs() < 1e-12);
    c.convert(&frame(4.0), &mut o); // rms 1 mm > 0.8: not written
    assert!(o.frame.bodies.is_empty() && o.target_status == Some(TargetStatus::RmsTooLarge));
    assert_eq!(c.counts().target_rms_too_large, 1);
    assert_eq!(quality_from_rms(0.0), 1.0);
    assert_eq!(quality_from_rms(1.0), 0.5);
}

#[test]
fn conversion_options_that_do_not_fit_the_file_are_rejected() {
    let labels = ["a", "b", "c", "f1", "f2"].map(String::from).to_vec();
    let g = || TargetGeometry { local: vec![DVec3::X, DVec3::Y, DVec3::Z], frames_used: 1 };
    let err = |conv: Conversion| Converter::new(conv, &labels, g()).err().unwrap().to_string();
    let mut c = conversion();
    c.target_markers.pop();
    assert_eq!(err(c), "the hand target needs three or more markers, 2 given");
    let mut c = conversion();
    c.finger_markers[0].0 = "nope".into();
    assert_eq!(err(c), "finger marker \"nope\" is not a marker label of the file (labels: a, b, c, f1, f2)");
    let mut c = conversion();
    c.finger_markers[0].0 = "a".into();
    assert_eq!(err(c), "marker \"a\" is used twice");
    let mut c = conversion();
    c.finger_markers[1].1 = "index".into();
    assert_eq!(err(c), "label \"index\" is given to two finger markers");
    let mut c = conversion();
    c.finger_markers[1].1 = "two words".into();
    assert!(err(c).contains("without spaces"));
}
