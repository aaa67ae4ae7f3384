//! The evaluator against hand-made truth/result pairs whose errors are known by construction.

use fingertrack_core::Finger;
use fingertrack_eval::evaluate::{EvalOptions, evaluate};
use fingertrack_eval::jsonl::{State, read_jsonl};
use serde_json::{Value, json};

/// A right hand in frame `k`: straight fingers along x from MCPs 19 mm apart in y, moving along z
/// with the frame, each finger's joints 40, 25, 20 mm apart; angles vary with k.
fn hand(k: u64, shift: [f64; 3], state: &str) -> Value {
    let mut fingers = serde_json::Map::new();
    let z = k as f64 * 0.5;
    for (i, name) in ["thumb", "index", "middle", "ring", "little"].iter().enumerate() {
        let y = 30.0 - 19.0 * i as f64;
        let xs = [0.0, 40.0, 65.0, 85.0];
        let p = |x: f64| json!([x + shift[0], y + shift[1], z + shift[2]]);
        let (joints, angles) = if i == 0 {
            (
                json!({"cmc": p(xs[0]), "mcp": p(xs[1]), "ip": p(xs[2]), "tip": p(xs[3])}),
                json!({"mcp": 10.0 + k as f64, "ip": 5.0}),
            )
        } else {
            (
                json!({"mcp": p(xs[0]), "pip": p(xs[1]), "dip": p(xs[2]), "tip": p(xs[3])}),
                json!({"mcp_flexion": 20.0, "mcp_abduction": 2.0, "pip": 30.0 + k as f64, "dip": 15.0}),
            )
        };
        fingers.insert(name.to_string(), json!({"state": state, "joints": joints, "angles_deg": angles}));
    }
    json!({"name": "right", "side": "right", "tracked": true, "fingers": fingers})
}

fn frame(k: u64, hands: Vec<Value>) -> String {
    json!({"frame": 100 + k, "ts": 36000.0 + k as f64 / 60.0, "hands": hands}).to_string()
}

fn lines(v: impl IntoIterator<Item = String>) -> String {
    v.into_iter().map(|l| l + "\n").collect()
}

fn truth(n: u64) -> String {
    lines((0..n).map(|k| frame(k, vec![hand(k, [0.0; 3], "measured")])))
}

#[test]
fn a_constant_one_millimetre_offset_gives_one_millimetre_everywhere() {
    let (t, _) = read_jsonl(&truth(50));
    // 1 mm along a diagonal: (0.6, 0.8, 0) has length 1.
    let (r, _) = read_jsonl(&lines((0..50).map(|k| frame(k, vec![hand(k, [0.6, 0.8, 0.0], "measured")]))));
    let e = evaluate(&t, &r, &EvalOptions::default());
    assert_eq!((e.frames.truth, e.frames.matched, e.frames.missing, e.frames.extra), (50, 50, 0, 0));
    let h = &e.hands[0];
    assert_eq!(h.fingers.len(), 5);
    for f in &h.fingers {
        for j in 0..4 {
            let s = f.joint_stats(j).unwrap();
            assert_eq!(s.n, 50);
            for v in [s.mean, s.rms, s.p95, s.max] {
                assert!((v - 1.0).abs() < 1e-9, "{} joint {j}: {s:?}", f.finger);
            }
        }
        // Same angles: no angle error.
        for k in 0..if f.finger == Finger::Thumb { 2 } else { 4 } {
            assert_eq!(f.angle_stats(k).unwrap().max, 0.0);
        }
        assert_eq!(f.coverage.fraction(), Some(1.0));
        assert_eq!(f.id_errors, 0);
    }
    let s = e.summary();
    assert!((s.long.unwrap().rms - 1.0).abs() < 1e-9 && (s.tip.unwrap().rms - 1.0).abs() < 1e-9);
}

#[test]
fn rms_percentile_and_max_of_known_errors() {
    // Error 3 mm in 19 frames and 4 mm in 1: RMS = √((19·9 + 16)/20) = √9.35, p95 (19th of 20) = 3, max 4.
    let (t, _) = read_jsonl(&truth(20));
    let (r, _) = read_jsonl(&lines((0..20).map(|k| frame(k, vec![hand(k, [0.0, 0.0, if k == 7 { 4.0 } else { 3.0 }], "measured")]))));
    let e = evaluate(&t, &r, &EvalOptions::default());
    let s = e.hands[0].finger(Finger::Ring).unwrap().joint_stats(3).unwrap();
    assert!((s.rms - 9.35f64.sqrt()).abs() < 1e-9, "{s:?}");
    assert_eq!((s.p95, s.max), (3.0, 4.0));
}

#[test]
fn angle_errors_are_signed_and_wrapped() {
    let t = lines([frame(0, vec![hand(0, [0.0; 3], "measured")])]);
    let mut r: Value = serde_json::from_str(&frame(0, vec![hand(0, [0.0; 3], "measured")])).unwrap();
    let index = &mut r["hands"][0]["fingers"]["index"]["angles_deg"];
    index["mcp_flexion"] = json!(17.5); // truth 20: −2.5
    index["mcp_abduction"] = json!(363.0); // truth 2: +361, +1 after wrapping
    let (t, _) = read_jsonl(&t);
    let (r, _) = read_jsonl(&(r.to_string() + "\n"));
    let e = evaluate(&t, &r, &EvalOptions::default());
    let f = e.hands[0].finger(Finger::Index).unwrap();
    assert!((f.angle_stats(0).unwrap().mean + 2.5).abs() < 1e-9);
    let abd = f.angle_stats(1).unwrap();
    assert!((abd.mean - 1.0).abs() < 1e-9, "{abd:?}");
}

#[test]
fn a_swapped_finger_is_an_identification_error() {
    let (t, _) = read_jsonl(&truth(10));
    // In frames 3..6 the result's index and middle are swapped.
    let result = lines((0..10).map(|k| {
        let mut h = hand(k, [0.0; 3], "measured");
        if (3..6).contains(&k) {
            let f = h["fingers"].as_object_mut().unwrap();
            let index = f["index"].clone();
            let middle = f["middle"].clone();
            f.insert("index".into(), middle);
            f.insert("middle".into(), index);
        }
        frame(k, vec![h])
    }));
    let (r, _) = read_jsonl(&result);
    let e = evaluate(&t, &r, &EvalOptions::default());
    let h = &e.hands[0];
    let index = h.finger(Finger::Index).unwrap();
    let middle = h.finger(Finger::Middle).unwrap();
    assert_eq!((index.id_errors, middle.id_errors), (3, 3));
    assert_eq!(index.confused_with[Finger::Middle.index()], 3);
    assert_eq!(middle.confused_with[Finger::Index.index()], 3);
    assert_eq!(h.finger(Finger::Ring).unwrap().id_errors, 0);
    assert_eq!(e.summary().id_errors, 6);
    // The swapped frames' errors are the 19 mm between the fingers, kept in the statistics.
    assert!((index.joint_stats(3).unwrap().max - 19.0).abs() < 1e-9);
    let flagged: Vec<u64> = index.samples.iter().filter(|s| s.misidentified).map(|s| s.frame).collect();
    assert_eq!(flagged, vec![103, 104, 105]);
}

#[test]
fn touching_tips_are_not_swaps() {
    // Result index tip 4 mm off toward the middle finger (19 mm away): closer to its own truth.
    let (t, _) = read_jsonl(&truth(1));
    let mut r: Value = serde_json::from_str(&frame(0, vec![hand(0, [0.0; 3], "measured")])).unwrap();
    r["hands"][0]["fingers"]["index"]["joints"]["tip"] = json!([85.0, 11.0 - 4.0, 0.0]);
    let (r, _) = read_jsonl(&(r.to_string() + "\n"));
    let e = evaluate(&t, &r, &EvalOptions::default());
    assert_eq!(e.summary().id_errors, 0);
    // With the tip 16 mm off (3 mm from the middle's) it is one: 3 + 5 < 16.
    let (t2, _) = read_jsonl(&truth(1));
    let mut r2: Value = serde_json::from_str(&frame(0, vec![hand(0, [0.0; 3], "measured")])).unwrap();
    r2["hands"][0]["fingers"]["index"]["joints"]["tip"] = json!([85.0, 11.0 - 16.0, 0.0]);
    let (r2, _) = read_jsonl(&(r2.to_string() + "\n"));
    assert_eq!(evaluate(&t2, &r2, &EvalOptions::default()).summary().id_errors, 1);
}

#[test]
fn missing_frames_and_lost_fingers_reduce_coverage() {
    let (t, _) = read_jsonl(&truth(40));
    // Every 4th frame missing from the result; in frames 1 and 2 the thumb is lost without joints;
    // frame 5 has the hand untracked; one extra frame not in the truth.
    let mut result: Vec<String> = Vec::new();
    for k in (0..40).filter(|k| k % 4 != 0) {
        let mut h = hand(k, [0.0; 3], if k % 2 == 0 { "predicted" } else { "measured" });
        if k == 1 || k == 2 {
            h["fingers"]["thumb"] = json!({"state": "lost"});
        }
        if k == 5 {
            h = json!({"name": "right", "side": "right", "tracked": false, "fingers": {}});
        }
        result.push(frame(k, vec![h]));
    }
    result.push(frame(99, vec![hand(99, [0.0; 3], "measured")]));
    let (r, stats) = read_jsonl(&lines(result));
    assert_eq!(stats.rejected, 0);
    let e = evaluate(&t, &r, &EvalOptions::default());
    assert_eq!((e.frames.truth, e.frames.result, e.frames.matched, e.frames.missing, e.frames.extra), (40, 31, 30, 10, 1));
    let h = &e.hands[0];
    assert_eq!((h.frames_truth, h.frames_tracked, h.frames_untracked, h.frames_absent), (40, 29, 1, 10));
    let thumb = h.finger(Finger::Thumb).unwrap().coverage;
    // 40 truth frames: 10 missing + 1 untracked absent; 29 tracked, of which 2 lost without joints.
    assert_eq!((thumb.truth, thumb.answered, thumb.absent, thumb.lost), (40, 27, 11, 2));
    assert!((thumb.fraction().unwrap() - 27.0 / 40.0).abs() < 1e-12);
    let index = h.finger(Finger::Index).unwrap();
    assert_eq!((index.coverage.answered, index.coverage.measured, index.coverage.predicted), (29, 19, 10));
    // Per-state statistics split the samples.
    assert_eq!(index.tip_stats_in(State::Predicted).unwrap().n, 10);
    let s = e.summary();
    assert!((s.coverage.unwrap() - (27.0 + 4.0 * 29.0) / 200.0).abs() < 1e-12);
}

#[test]
fn hands_are_matched_by_name_not_order() {
    // Two hands: the result lists them in the other order and names one the truth does not have.
    let t = lines([frame(0, vec![hand(0, [0.0; 3], "measured"), {
        let mut l = hand(0, [500.0, 0.0, 0.0], "measured");
        l["name"] = json!("left");
        l
    }])]);
    let r = lines([frame(0, vec![
        {
            let mut l = hand(0, [500.0, 0.0, 1.0], "measured");
            l["name"] = json!("left");
            l
        },
        hand(0, [0.0, 0.0, 2.0], "measured"),
        {
            let mut x = hand(0, [0.0; 3], "measured");
            x["name"] = json!("third");
            x
        },
    ])]);
    let (t, _) = read_jsonl(&t);
    let (r, _) = read_jsonl(&r);
    let e = evaluate(&t, &r, &EvalOptions::default());
    assert_eq!(e.hands.iter().map(|h| h.name.as_str()).collect::<Vec<_>>(), vec!["right", "left"]);
    assert!((e.hands[0].finger(Finger::Index).unwrap().joint_stats(3).unwrap().max - 2.0).abs() < 1e-9);
    assert!((e.hands[1].finger(Finger::Index).unwrap().joint_stats(3).unwrap().max - 1.0).abs() < 1e-9);
    assert_eq!(e.unknown_hands, 1);
}
