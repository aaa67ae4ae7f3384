//! The real Qualisys take (testdata/qualisys-hand/recording.tsv) converted to a DTrack
//! recording, read back with the dtrack crate and checked against the TSV parsed here
//! independently (plain `split('\t')`).

use fingertrack_dtrack::{Frame, RecordingReader, parse_datagram};
use fingertrack_import::*;
use glam::DVec3;
use std::path::{Path, PathBuf};

fn recording() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/qualisys-hand/recording.tsv")
}

const TARGET: [&str; 3] = ["hand_top", "hand_left", "hand_right"];
const FINGERS: [(&str, &str); 6] = [
    ("thumb_tip", "thumb_tip"),
    ("thumb_middle", "thumb_nail"),
    ("index_tip", "index"),
    ("middle_tip", "middle"),
    ("ring_tip", "ring"),
    ("little_tip", "little"),
];

fn conversion(seed: u64) -> Conversion {
    Conversion {
        target_markers: TARGET.iter().map(|s| s.to_string()).collect(),
        finger_markers: FINGERS.iter().map(|(f, l)| (f.to_string(), l.to_string())).collect(),
        body_id: 3,
        seed,
        ..Conversion::default()
    }
}

/// The TSV parsed the simple way: per data row, frame, time and each named marker.
struct Plain {
    names: Vec<String>,
    rows: Vec<(u64, f64, Vec<Option<DVec3>>)>,
}

impl Plain {
    fn read(path: &Path) -> Plain {
        let text = std::fs::read_to_string(path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let names_line = lines.iter().find(|l| l.starts_with("MARKER_NAMES\t")).unwrap();
        let names: Vec<String> = names_line.trim_end().split('\t').skip(1).map(str::to_string).collect();
        let header = lines.iter().position(|l| l.starts_with("Frame\t")).unwrap();
        let rows = lines[header + 1..]
            .iter()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let f: Vec<&str> = l.trim_end().split('\t').collect();
                let pos = (0..names.len())
                    .map(|i| {
                        let v: Vec<f64> = (0..3).map(|k| f[2 + 3 * i + k].parse::<f64>().unwrap()).collect();
                        (!v[0].is_nan()).then(|| DVec3::new(v[0], v[1], v[2]))
                    })
                    .collect();
                (f[0].parse().unwrap(), f[1].parse().unwrap(), pos)
            })
            .collect();
        Plain { names, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.names.iter().position(|n| n == name).unwrap()
    }
}

fn read_back(bytes: &[u8]) -> Vec<Frame> {
    let mut reader = RecordingReader::new(bytes);
    let mut frames = Vec::new();
    while let Some(d) = reader.next_datagram().unwrap() {
        let mut f = Frame::default();
        let report = parse_datagram(d, &mut f).expect("datagram parses");
        assert!(report.is_clean(), "unclean datagram {:?}", String::from_utf8_lossy(d));
        frames.push(f);
    }
    frames
}

fn import(path: &Path, conv: &Conversion) -> (Vec<u8>, String, ImportSummary, Vec<RowError>) {
    let mut out = Vec::new();
    let mut labels = Vec::new();
    let mut bad = Vec::new();
    let summary = import_file(path, TakeFormat::QualisysTsv, conv, true, &mut out, Some(&mut labels), &mut |e| bad.push(e.clone())).unwrap();
    (out, String::from_utf8(labels).unwrap(), summary, bad)
}

#[test]
fn real_take_converts_to_a_dtrack_recording_that_matches_the_labelled_input() {
    let path = recording();
    let plain = Plain::read(&path);
    let conv = conversion(1);
    let (out, labels, summary, bad) = import(&path, &conv);
    assert!(bad.is_empty() && summary.rows_rejected == 0);
    assert_eq!(summary.declared_frames, Some(6000));
    let frames = read_back(&out);
    assert_eq!(frames.len(), 6000);
    assert_eq!(summary.counts.frames, 6000);
    assert_eq!(plain.rows.len(), 6000);

    // The target geometry: its pairwise distances are the medians of the measured ones.
    let t: Vec<usize> = TARGET.iter().map(|n| plain.col(n)).collect();
    let g = &summary.geometry.local;
    assert_eq!(summary.geometry.frames_used, 6000);
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        let mut d: Vec<f64> = plain.rows.iter().map(|r| r.2[t[a]].unwrap().distance(r.2[t[b]].unwrap())).collect();
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        assert!((g[a].distance(g[b]) - median).abs() < 0.05, "target distance {a}-{b}: {} vs median {median}", g[a].distance(g[b]));
    }

    let label_lines: Vec<&str> = labels.lines().skip(1).collect();
    assert_eq!(label_lines.len(), 6000);
    let mut worst_point = 0.0f64;
    let mut worst_rms = 0.0f64;
    let mut rms_sum = 0.0;
    let mut first_labels = std::collections::BTreeSet::new();
    for ((frame, (number, time, pos)), label_line) in frames.iter().zip(&plain.rows).zip(&label_lines) {
        assert_eq!(frame.number, *number);
        assert!((frame.ts.unwrap() - time).abs() < 1e-6);
        // The target: every marker seen in this take, the pose maps the geometry onto them.
        let body = frame.body(3).expect("target in every frame of this take");
        let r = glam::DMat3::from_cols_array(&body.rotation);
        let p = DVec3::from_array(body.position);
        let sum2: f64 = (0..3).map(|k| (r * g[k] + p - pos[t[k]].unwrap()).length_squared()).sum();
        let rms = (sum2 / 3.0).sqrt();
        worst_rms = worst_rms.max(rms);
        rms_sum += rms;
        // No rigid pose fits better than the markers' own distance errors allow: with
        // |eᵢ| + |eⱼ| ≤ √6 · rms, rms ≥ (largest distance error) / √6.
        let dev = [(0, 1), (0, 2), (1, 2)]
            .iter()
            .map(|&(a, b)| (pos[t[a]].unwrap().distance(pos[t[b]].unwrap()) - g[a].distance(g[b])).abs())
            .fold(0.0, f64::max);
        assert!(rms >= dev / 6f64.sqrt() - 1e-3, "frame {number}: rms {rms} below the bound {}", dev / 6f64.sqrt());
        // Quality 1/(1 + rms): the residual recomputed from the written pose agrees.
        assert!((1.0 / body.quality - 1.0 - rms).abs() < 3e-3, "frame {number}: quality {} vs rms {rms}", body.quality);
        // The 3d points: exactly the seen finger markers, each one equal to the labelled input
        // marker its label names.
        let seen: Vec<(&str, DVec3)> = FINGERS.iter().filter_map(|(f, l)| pos[plain.col(f)].map(|p| (*l, p))).collect();
        assert_eq!(frame.markers.len(), seen.len(), "frame {number}");
        let names: Vec<&str> = label_line.split('\t').collect();
        assert_eq!(names[0], number.to_string());
        assert_eq!(names.len() - 1, seen.len());
        for (i, m) in frame.markers.iter().enumerate() {
            assert_eq!(m.id, i as u32 + 1);
            let q = DVec3::from_array(m.position);
            let (nearest, d) = seen.iter().map(|(l, p)| (*l, p.distance(q))).min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            assert!(d < 1e-3, "frame {number}: point {i} is {d} mm from every labelled marker");
            assert_eq!(names[i + 1], nearest, "frame {number}: label of point {i}");
            worst_point = worst_point.max(d);
        }
        if !frame.markers.is_empty() {
            first_labels.insert(names[1].to_string());
        }
    }
    // Hand-back distances vary by about 0.1 mm (standard deviation) in this take, at worst by
    // 1.07 mm (hand_left–hand_right, computed with numpy): the fit residual is of that order.
    let mean_rms = rms_sum / 6000.0;
    assert!(mean_rms < 0.1 && worst_rms < 0.6, "target residual mean {mean_rms} mm, largest {worst_rms} mm");
    assert!((summary.counts.target_rms_mean_mm().unwrap() - mean_rms).abs() < 1e-3);
    eprintln!("target fit residual: mean {mean_rms:.4} mm, largest {worst_rms:.4} mm");
    assert!((summary.counts.target_rms_max_mm - worst_rms).abs() < 2e-3);
    assert!(worst_point <= 0.87e-3);
    // Shuffled: every label comes first in some frame.
    assert_eq!(first_labels.len(), FINGERS.len(), "{first_labels:?}");

    // Missing counts: counted here independently, and the README's percentages.
    for (k, (f, _)) in FINGERS.iter().enumerate() {
        let missing = plain.rows.iter().filter(|r| r.2[plain.col(f)].is_none()).count() as u64;
        assert_eq!(summary.counts.finger_missing[k], missing, "{f}");
    }
    let pct = |k: usize| 100.0 * summary.counts.finger_missing[k] as f64 / 6000.0;
    assert!((7.5..9.0).contains(&pct(0)), "thumb tip missing {} %", pct(0)); // "about 8 %"
    assert!((pct(3) - 1.3).abs() < 0.05, "middle missing {} %", pct(3)); // "1.3 %"
    assert!((pct(4) - 0.7).abs() < 0.05, "ring missing {} %", pct(4)); // "0.7 %"
    assert_eq!(summary.counts.target_lost, 0);
    assert_eq!(summary.counts.target_missing, [0, 0, 0]);
}

#[test]
fn shuffle_is_deterministic_per_seed_and_differs_between_seeds() {
    let path = recording();
    let (a, la, _, _) = import(&path, &conversion(7));
    let (b, lb, _, _) = import(&path, &conversion(7));
    let (c, lc, _, _) = import(&path, &conversion(8));
    assert!(a == b && la == lb);
    assert!(a != c && la != lc);
    // Same points, other order: the sorted point lists agree frame by frame.
    let sorted = |f: &Frame| {
        let mut v: Vec<[u64; 3]> = f.markers.iter().map(|m| m.position.map(f64::to_bits)).collect();
        v.sort();
        v
    };
    for (x, y) in read_back(&a).iter().zip(&read_back(&c)) {
        assert_eq!(sorted(x), sorted(y));
        assert_eq!(x.bodies, y.bodies);
    }
}

#[test]
fn bad_rows_and_target_dropouts_in_a_copy_of_the_take_are_counted() {
    let text = std::fs::read_to_string(recording()).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let header = lines.iter().position(|l| l.starts_with("Frame\t")).unwrap();
    // Frame 10 (line header+11): a word instead of a number in hand_top Y (field 4).
    let mut f: Vec<String> = lines[header + 10].split('\t').map(str::to_string).collect();
    f[3] = "oops".into();
    lines[header + 10] = f.join("\t");
    // Frame 20: a field short.
    let mut f: Vec<&str> = lines[header + 20].split('\t').collect();
    f.pop();
    lines[header + 20] = f.join("\t");
    // Frames 30, 31, 32: hand_left unseen (two target markers left).
    for n in [30, 31, 32] {
        let mut f: Vec<String> = lines[header + n].split('\t').map(str::to_string).collect();
        for v in &mut f[5..8] {
            *v = "nan".into();
        }
        lines[header + n] = f.join("\t");
    }
    let dir = std::env::temp_dir().join(format!("fingertrack-import-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("damaged.tsv");
    std::fs::write(&path, lines.join("\r\n")).unwrap();

    let (out, _, summary, bad) = import(&path, &conversion(1));
    assert_eq!(summary.rows_rejected, 2);
    assert_eq!(bad.len(), 2);
    let line = (header + 11) as u64;
    assert_eq!((bad[0].line, bad[0].column, bad[0].column_name.as_deref()), (line, Some(4), Some("hand_top Y")));
    assert_eq!(bad[0].to_string(), format!("line {line}, column 4 (hand_top Y): \"oops\" is not a number"));
    assert_eq!(bad[1].line, (header + 21) as u64);
    assert!(bad[1].message.contains("fields, expected"), "{}", bad[1]);
    let frames = read_back(&out);
    assert_eq!(frames.len(), 5998);
    assert!(!frames.iter().any(|f| f.number == 10 || f.number == 20));
    assert_eq!(summary.counts.target_lost, 3);
    assert_eq!(summary.counts.target_too_few_markers, 3);
    assert_eq!(summary.counts.target_missing, [0, 3, 0]);
    for f in &frames {
        assert_eq!(f.bodies.is_empty(), (30..=32).contains(&f.number), "frame {}", f.number);
    }

    // Strict: the first bad row ends the import with its message.
    let mut sink = Vec::new();
    let e = import_file(&path, TakeFormat::QualisysTsv, &conversion(1), false, &mut sink, None, &mut |_| {}).unwrap_err();
    assert!(e.to_string().starts_with(&format!("line {line}, column 4 (hand_top Y)")), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn labelled_take_gives_poses_and_finger_positions_in_target_coordinates() {
    let conv = conversion(1);
    let take = convert_file(&recording(), TakeFormat::QualisysTsv, &conv).unwrap();
    assert_eq!(take.frames.len(), 6000);
    let plain = Plain::read(&recording());
    // The index tip in target coordinates, back in the room, is the input marker.
    let idx = plain.col("index_tip");
    for (f, row) in take.frames.iter().zip(&plain.rows).step_by(97) {
        let pose = f.target.unwrap();
        let tip = f.fingers[2].unwrap();
        assert_eq!(Some(tip), row.2[idx]);
        let local = pose.to_target(tip);
        assert!((pose.to_room(local) - tip).length() < 1e-9);
    }
    // The take barely bends its fingers: the index tip stays within a few cm of its mean in
    // target coordinates, whereas it moves by decimetres in the room.
    let local: Vec<DVec3> = take.frames.iter().map(|f| f.target.unwrap().to_target(f.fingers[2].unwrap())).collect();
    let room: Vec<DVec3> = take.frames.iter().map(|f| f.fingers[2].unwrap()).collect();
    let spread = |v: &[DVec3]| {
        let m = v.iter().copied().sum::<DVec3>() / v.len() as f64;
        (v.iter().map(|p| p.distance_squared(m)).sum::<f64>() / v.len() as f64).sqrt()
    };
    assert!(spread(&local) < 0.25 * spread(&room), "local {} room {}", spread(&local), spread(&room));
}
