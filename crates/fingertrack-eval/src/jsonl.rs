//! Reading result and truth files: JSON Lines of docs/output.md.
//!
//! The reader knows only the file format, not the tracker. Each line is one frame object; a line
//! that is not valid JSON or breaks the schema (no `frame`, a joint that is not three finite
//! numbers, an unknown state, an unknown finger name) is rejected whole, with its line number and
//! the reason, and the file goes on. Blank lines are skipped. A frame number seen before keeps its
//! first line; the later ones are counted as duplicates. Fields the schema does not name are
//! ignored (docs/output.md: more fields may be added).

use fingertrack_core::Finger;
use glam::DVec3;
use serde_json::Value;

/// How a finger's estimate came about (docs/output.md `state`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    Measured,
    Predicted,
    Lost,
}

impl State {
    pub fn name(self) -> &'static str {
        match self {
            State::Measured => "measured",
            State::Predicted => "predicted",
            State::Lost => "lost",
        }
    }
    fn from_name(s: &str) -> Option<State> {
        [State::Measured, State::Predicted, State::Lost].into_iter().find(|x| x.name() == s)
    }
}

/// Joint names of a finger, root to tip, as the schema spells them.
pub fn joint_names(finger: Finger) -> [&'static str; 4] {
    match finger {
        Finger::Thumb => ["cmc", "mcp", "ip", "tip"],
        _ => ["mcp", "pip", "dip", "tip"],
    }
}

/// Angle names of a finger as the schema spells them.
pub fn angle_names(finger: Finger) -> &'static [&'static str] {
    match finger {
        Finger::Thumb => &["mcp", "ip"],
        _ => &["mcp_flexion", "mcp_abduction", "pip", "dip"],
    }
}

/// One finger of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerRecord {
    pub state: State,
    /// Joints root to tip ([`joint_names`]), mm; `None` when the line has no `joints`.
    pub joints: Option<[DVec3; 4]>,
    /// Angles in the order of [`angle_names`] (degrees); `None` for an angle the line lacks.
    /// A long finger: `[mcp_flexion, mcp_abduction, pip, dip]`; the thumb: `[mcp, ip, None, None]`.
    /// Kept positional so that the evaluator's per-angle statistics loop over [`angle_names`].
    pub angles: [Option<f64>; 4],
}

/// One hand of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct HandRecord {
    pub name: String,
    pub side: String,
    pub tracked: bool,
    /// The hand's `angles_zero` (`flat_hand`, `hand_frame`); `None` when the line has none.
    pub angles_zero: Option<String>,
    /// By [`Finger::index`]; `None` when the finger is absent from the line.
    pub fingers: [Option<FingerRecord>; 5],
}

/// One frame (one line).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRecord {
    pub frame: u64,
    pub ts: Option<f64>,
    pub hands: Vec<HandRecord>,
}

/// What reading a file found, for the report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadStats {
    /// Non-blank lines.
    pub lines: usize,
    pub frames: usize,
    /// Lines rejected (not JSON or not the schema).
    pub rejected: usize,
    /// Lines whose frame number came earlier in the file (the first is kept).
    pub duplicates: usize,
    /// The first rejections, "line N: reason" (at most [`MAX_MESSAGES`]).
    pub messages: Vec<String>,
}

/// How many rejection messages are kept (all are counted).
pub const MAX_MESSAGES: usize = 20;

/// Reads a JSON Lines text. Never fails: bad lines are counted in the stats.
pub fn read_jsonl(text: &str) -> (Vec<FrameRecord>, ReadStats) {
    let mut stats = ReadStats::default();
    let mut frames = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        stats.lines += 1;
        match parse_line(line) {
            Ok(f) => {
                if seen.insert(f.frame) {
                    frames.push(f);
                } else {
                    stats.duplicates += 1;
                    if stats.messages.len() < MAX_MESSAGES {
                        stats.messages.push(format!("line {}: frame {} repeated (the first is kept)", i + 1, f.frame));
                    }
                }
            }
            Err(e) => {
                stats.rejected += 1;
                if stats.messages.len() < MAX_MESSAGES {
                    stats.messages.push(format!("line {}: {e}", i + 1));
                }
            }
        }
    }
    stats.frames = frames.len();
    (frames, stats)
}

/// Parses one line (one frame object).
pub fn parse_line(line: &str) -> Result<FrameRecord, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| format!("not JSON: {e}"))?;
    let obj = v.as_object().ok_or("not a JSON object")?;
    let frame = obj.get("frame").ok_or("no \"frame\"")?.as_u64().ok_or("\"frame\" is not a non-negative integer")?;
    let ts = match obj.get("ts") {
        None | Some(Value::Null) => None,
        Some(t) => Some(t.as_f64().filter(|t| t.is_finite()).ok_or("\"ts\" is not a number")?),
    };
    let hands_v = obj.get("hands").ok_or("no \"hands\"")?.as_array().ok_or("\"hands\" is not an array")?;
    let mut hands = Vec::with_capacity(hands_v.len());
    for (h, hv) in hands_v.iter().enumerate() {
        hands.push(parse_hand(hv).map_err(|e| format!("hands[{h}]: {e}"))?);
    }
    Ok(FrameRecord { frame, ts, hands })
}

fn parse_hand(v: &Value) -> Result<HandRecord, String> {
    let obj = v.as_object().ok_or("not an object")?;
    let name = obj.get("name").and_then(Value::as_str).ok_or("no \"name\" string")?.to_string();
    let side = obj.get("side").and_then(Value::as_str).unwrap_or("").to_string();
    let tracked = match obj.get("tracked") {
        None => true,
        Some(t) => t.as_bool().ok_or("\"tracked\" is not true/false")?,
    };
    let angles_zero = match obj.get("angles_zero") {
        None => None,
        Some(z) => Some(z.as_str().ok_or("\"angles_zero\" is not a string")?.to_string()),
    };
    let mut fingers = [None; 5];
    if let Some(fv) = obj.get("fingers") {
        let fo = fv.as_object().ok_or("\"fingers\" is not an object")?;
        for (key, f) in fo {
            let finger = Finger::from_name(key).ok_or_else(|| format!("unknown finger {key:?}"))?;
            fingers[finger.index()] = Some(parse_finger(finger, f).map_err(|e| format!("{key}: {e}"))?);
        }
    }
    Ok(HandRecord { name, side, tracked, angles_zero, fingers })
}

fn parse_finger(finger: Finger, v: &Value) -> Result<FingerRecord, String> {
    let obj = v.as_object().ok_or("not an object")?;
    let state_s = obj.get("state").and_then(Value::as_str).ok_or("no \"state\" string")?;
    let state = State::from_name(state_s).ok_or_else(|| format!("unknown state {state_s:?}"))?;
    let joints = match obj.get("joints") {
        None => None,
        Some(jv) => {
            let jo = jv.as_object().ok_or("\"joints\" is not an object")?;
            let mut out = [DVec3::ZERO; 4];
            for (k, name) in joint_names(finger).iter().enumerate() {
                let p = jo.get(*name).ok_or_else(|| format!("joints: no {name:?}"))?;
                out[k] = vec3(p).ok_or_else(|| format!("joints.{name}: expected [x, y, z] of finite numbers"))?;
            }
            Some(out)
        }
    };
    let mut angles = [None; 4];
    if let Some(av) = obj.get("angles_deg") {
        let ao = av.as_object().ok_or("\"angles_deg\" is not an object")?;
        for (k, name) in angle_names(finger).iter().enumerate() {
            if let Some(a) = ao.get(*name) {
                angles[k] = Some(a.as_f64().filter(|a| a.is_finite()).ok_or_else(|| format!("angles_deg.{name}: not a number"))?);
            }
        }
    }
    Ok(FingerRecord { state, joints, angles })
}

fn vec3(v: &Value) -> Option<DVec3> {
    let a = v.as_array()?;
    if a.len() != 3 {
        return None;
    }
    let p = DVec3::new(a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?);
    p.is_finite().then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_interface_example() {
        let line = r#"{"frame": 1234, "ts": 36012.5, "hands": [{"name": "right", "side": "right", "tracked": true,
            "fingers": {"index": {"state": "measured", "joints": {"mcp": [1, 2, 3], "pip": [4, 5, 6], "dip": [7, 8, 9], "tip": [10, 11, 12.5]},
              "angles_deg": {"mcp_flexion": 10, "mcp_abduction": -2, "pip": 30, "dip": 20}, "lengths_mm": {"proximal": 40}},
              "thumb": {"state": "lost"}}}]}"#
            .replace('\n', " ");
        let f = parse_line(&line).unwrap();
        assert_eq!(f.frame, 1234);
        assert_eq!(f.ts, Some(36012.5));
        let h = &f.hands[0];
        assert_eq!((h.name.as_str(), h.side.as_str(), h.tracked), ("right", "right", true));
        let index = h.fingers[1].unwrap();
        assert_eq!(index.state, State::Measured);
        assert_eq!(index.joints.unwrap()[3], DVec3::new(10.0, 11.0, 12.5));
        assert_eq!(index.angles, [Some(10.0), Some(-2.0), Some(30.0), Some(20.0)]);
        let thumb = h.fingers[0].unwrap();
        assert_eq!((thumb.state, thumb.joints), (State::Lost, None));
        assert!(h.fingers[2].is_none());
    }

    #[test]
    fn bad_lines_are_counted_with_their_reason_and_the_file_goes_on() {
        let text = concat!(
            "{\"frame\":1,\"hands\":[]}\n",
            "not json\n",
            "\n",
            "{\"frame\":2,\"hands\":[{\"name\":\"r\",\"fingers\":{\"index\":{\"state\":\"measured\",\"joints\":{\"mcp\":[0,0,0],\"pip\":[0,0],\"dip\":[0,0,0],\"tip\":[0,0,0]}}}}]}\n",
            "{\"frame\":3,\"hands\":[{\"name\":\"r\",\"fingers\":{\"pinky\":{\"state\":\"measured\"}}}]}\n",
            "{\"frame\":4,\"hands\":[{\"name\":\"r\",\"fingers\":{\"index\":{\"state\":\"guessed\"}}}]}\n",
            "{\"hands\":[]}\n",
            "{\"frame\":1,\"hands\":[]}\n",
            "{\"frame\":5,\"hands\":[]}\n",
        );
        let (frames, stats) = read_jsonl(text);
        assert_eq!(frames.iter().map(|f| f.frame).collect::<Vec<_>>(), vec![1, 5]);
        assert_eq!((stats.lines, stats.frames, stats.rejected, stats.duplicates), (8, 2, 5, 1));
        let m = stats.messages.join("\n");
        assert!(m.contains("line 2: not JSON"), "{m}");
        assert!(m.contains("line 4: hands[0]: index: joints.pip: expected [x, y, z]"), "{m}");
        assert!(m.contains("line 5: hands[0]: unknown finger \"pinky\""), "{m}");
        assert!(m.contains("line 6: hands[0]: index: unknown state \"guessed\""), "{m}");
        assert!(m.contains("line 7: no \"frame\""), "{m}");
        assert!(m.contains("line 8: frame 1 repeated"), "{m}");
    }
}
