//! `fingertrack export csv` and `fingertrack export c3d`: a tracked result (JSON Lines) as a flat
//! table for pandas, R or a spreadsheet, or as labelled C3D points for biomechanics software.
//!
//! **CSV, wide** (the default): one row per result line and hand, with the columns
//! `frame,ts,hand,side,tracked` and then, per finger that appears anywhere in the input (in the
//! order thumb, index, middle, ring, little): `<finger>_state`, `<finger>_confidence`, the joint
//! coordinates `<finger>_<joint>_x|y|z` (mm, room coordinates; long fingers mcp, pip, dip, tip,
//! the thumb cmc, mcp, ip, tip) and the angles `<finger>_<angle>_deg` (long fingers mcp_flexion,
//! mcp_abduction, pip, dip; the thumb mcp, ip). A cell without a value (a hand not tracked, a
//! finger not in this hand or without joints, no time stamp) is empty. Numbers are written as
//! the shortest decimal that reads back as the same double, so they equal the JSONL's.
//!
//! **CSV, long** (`--long`): one row per value, with the columns
//! `frame,ts,hand,finger,state,confidence,joint,axis,value`: `axis` is `x`, `y` or `z` for a
//! joint position (mm), `flexion_deg` or `abduction_deg` for an angle (the MCP's two, the PIP's,
//! DIP's and thumb IP's flexion). A finger without joints gives one row with empty `joint`,
//! `axis` and `value` (its state and confidence are still there); a hand not tracked gives one
//! row with only `frame`, `ts` and `hand`.
//!
//! **C3D**: one point per hand, finger and joint, labelled `<hand>_<finger>_<joint>` (e.g.
//! `right_index_pip`), in millimetres (`POINT:UNITS` "mm"), 32-bit floats, one C3D frame per
//! result line; the frame rate is `--rate` or the median interval of the time stamps. A joint
//! without a value in a line is an invalid point (residual −1). Layout: [`fingertrack_import::c3d_write`].
//!
//! Lines that cannot be read are reported with their numbers (the first five) and counted in the
//! summary; in CSV they give no row, in C3D a frame without valid points (the time axis stays).

use crate::{CliError, Result, err};
use clap::Args;
use fingertrack_core::Finger;
use fingertrack_core::output::{angle_names, joint_names};
use fingertrack_import::C3dLayout;
use glam::DVec3;
use serde_json::Value;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args, Debug, Clone)]
pub struct CsvArgs {
    /// Result JSON Lines written by `fingertrack track` (or a simulator truth file).
    #[arg(long)]
    pub input: PathBuf,
    /// CSV file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Tidy long format: one row per value (frame, ts, hand, finger, state, confidence, joint, axis, value).
    #[arg(long)]
    pub long: bool,
}

#[derive(Args, Debug, Clone)]
pub struct C3dArgs {
    /// Result JSON Lines written by `fingertrack track` (or a simulator truth file).
    #[arg(long)]
    pub input: PathBuf,
    /// C3D file to write (points in mm).
    #[arg(long)]
    pub out: PathBuf,
    /// Frame rate of the result in Hz (default: from its time stamps).
    #[arg(long)]
    pub rate: Option<f64>,
}

/// One finger of one line.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatFinger {
    pub finger: Finger,
    pub state: String,
    pub confidence: f64,
    /// Joints root to tip ([`joint_names`]) and angles ([`angle_names`]), when the finger has them.
    pub joints: Option<([DVec3; 4], Vec<f64>)>,
}

/// One hand of one line.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatHand {
    pub name: String,
    pub side: String,
    pub tracked: bool,
    pub fingers: Vec<FlatFinger>,
}

/// One result line.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatLine {
    pub frame: u64,
    pub ts: Option<f64>,
    pub hands: Vec<FlatHand>,
}

fn number(v: &Value, what: &str) -> std::result::Result<f64, String> {
    v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| format!("{what} is not a number"))
}

/// Reads one result line (interfaces: the `track` JSON Lines).
pub fn read_line(line: &str) -> std::result::Result<FlatLine, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| e.to_string())?;
    let frame = v.get("frame").and_then(Value::as_u64).ok_or("no \"frame\" number")?;
    let ts = match v.get("ts") {
        None | Some(Value::Null) => None,
        Some(t) => Some(number(t, "\"ts\"")?),
    };
    let mut hands = Vec::new();
    for h in v.get("hands").and_then(Value::as_array).ok_or("no \"hands\" array")? {
        let name = h.get("name").and_then(Value::as_str).ok_or("a hand without a \"name\"")?.to_string();
        let side = h.get("side").and_then(Value::as_str).unwrap_or("").to_string();
        let tracked = h.get("tracked").and_then(Value::as_bool).ok_or_else(|| format!("hand {name:?}: no \"tracked\" flag"))?;
        let mut fingers = Vec::new();
        if tracked {
            let fo = h.get("fingers").and_then(Value::as_object).ok_or_else(|| format!("hand {name:?}: no \"fingers\" object"))?;
            for (fname, fv) in fo {
                let finger = Finger::from_name(fname).ok_or_else(|| format!("hand {name:?}: unknown finger {fname:?}"))?;
                let state = match fv.get("state").and_then(Value::as_str) {
                    Some(s @ ("measured" | "predicted" | "lost")) => s.to_string(),
                    other => return Err(format!("{fname}: state {other:?} is not measured, predicted or lost")),
                };
                let confidence = number(fv.get("confidence").unwrap_or(&Value::Null), &format!("{fname}: confidence"))?;
                let joints = match fv.get("joints") {
                    None => None,
                    Some(jv) => {
                        let mut j = [DVec3::ZERO; 4];
                        for (k, jn) in joint_names(finger).iter().enumerate() {
                            let p = jv.get(jn).and_then(Value::as_array).ok_or_else(|| format!("{fname}: joint {jn} missing"))?;
                            let c: Vec<f64> = p.iter().filter_map(Value::as_f64).filter(|x| x.is_finite()).collect();
                            if c.len() != 3 || p.len() != 3 {
                                return Err(format!("{fname}: joint {jn} is not three numbers"));
                            }
                            j[k] = DVec3::new(c[0], c[1], c[2]);
                        }
                        let av = fv.get("angles_deg").ok_or_else(|| format!("{fname}: joints without \"angles_deg\""))?;
                        let angles = angle_names(finger)
                            .iter()
                            .map(|an| number(av.get(an).unwrap_or(&Value::Null), &format!("{fname}: angle {an}")))
                            .collect::<std::result::Result<Vec<_>, _>>()?;
                        Some((j, angles))
                    }
                };
                fingers.push(FlatFinger { finger, state, confidence, joints });
            }
            fingers.sort_by_key(|f| f.finger.index());
        }
        hands.push(FlatHand { name, side, tracked, fingers });
    }
    Ok(FlatLine { frame, ts, hands })
}

/// The readable lines of a result file and the numbers (1-based) of those that were not.
pub struct ResultFile {
    pub lines: Vec<FlatLine>,
    pub unreadable: Vec<usize>,
    /// Every non-blank line in file order: its index in `lines`, or `None` when unreadable.
    pub order: Vec<Option<usize>>,
}

/// Reads a whole result file, warning about the first five unreadable lines.
pub fn read_result_file(path: &Path) -> Result<ResultFile> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError(format!("cannot read {}: {e}", path.display())))?;
    let mut file = ResultFile { lines: Vec::new(), unreadable: Vec::new(), order: Vec::new() };
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match read_line(line) {
            Ok(l) => {
                file.order.push(Some(file.lines.len()));
                file.lines.push(l);
            }
            Err(e) => {
                file.order.push(None);
                file.unreadable.push(i + 1);
                if file.unreadable.len() <= 5 {
                    eprintln!("warning: {} line {}: {e} (line skipped, counted)", path.display(), i + 1);
                }
            }
        }
    }
    if file.lines.is_empty() {
        return err(format!("{}: no readable result lines", path.display()));
    }
    Ok(file)
}

/// The output must not be the input (it would be truncated before being read).
fn check_paths(input: &Path, out: &Path) -> Result<()> {
    let same = match (std::fs::canonicalize(input), std::fs::canonicalize(out)) {
        (Ok(a), Ok(b)) => a == b,
        _ => input == out,
    };
    if same {
        return err(format!("--out {} is the input file: choose another name", out.display()));
    }
    Ok(())
}

fn create(out: &Path) -> Result<std::io::BufWriter<std::fs::File>> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| CliError(format!("cannot create {}: {e}", dir.display())))?;
    }
    let f = std::fs::File::create(out).map_err(|e| CliError(format!("cannot create {}: {e}", out.display())))?;
    Ok(std::io::BufWriter::with_capacity(1 << 16, f))
}

/// A CSV field: quoted when it holds a comma, quote or line break.
fn field(out: &mut String, s: &str) {
    if s.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

fn num(out: &mut String, v: f64) {
    let _ = write!(out, "{v}");
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// What an export wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlatSummary {
    /// Rows (CSV, without the header) or frames (C3D) written.
    pub rows: usize,
    /// Columns (CSV) or points (C3D).
    pub columns: usize,
    /// Line numbers (1-based) that could not be read.
    pub unreadable_lines: Vec<usize>,
    /// C3D: the frame rate written.
    pub rate_hz: f64,
}

/// The (long-format) joint and axis of an angle.
fn angle_joint_axis(finger: Finger, angle: &str) -> (&'static str, &'static str) {
    match (finger, angle) {
        (Finger::Thumb, "mcp") => ("mcp", "flexion_deg"),
        (_, "mcp_flexion") => ("mcp", "flexion_deg"),
        (_, "mcp_abduction") => ("mcp", "abduction_deg"),
        (_, "pip") => ("pip", "flexion_deg"),
        (_, "dip") => ("dip", "flexion_deg"),
        _ => ("ip", "flexion_deg"),
    }
}

/// `fingertrack export csv`.
pub fn export_csv(a: &CsvArgs) -> Result<FlatSummary> {
    check_paths(&a.input, &a.out)?;
    let file = read_result_file(&a.input)?;
    let fingers: Vec<Finger> =
        Finger::ALL.into_iter().filter(|f| file.lines.iter().any(|l| l.hands.iter().any(|h| h.fingers.iter().any(|x| x.finger == *f)))).collect();
    let mut w = create(&a.out)?;
    let mut summary = FlatSummary { unreadable_lines: file.unreadable.clone(), ..FlatSummary::default() };
    let mut row = String::with_capacity(4096);
    let io = |e: std::io::Error| CliError(format!("writing {}: {e}", a.out.display()));
    if a.long {
        let header = "frame,ts,hand,finger,state,confidence,joint,axis,value";
        summary.columns = header.split(',').count();
        writeln!(w, "{header}").map_err(io)?;
        for l in &file.lines {
            for h in &l.hands {
                let start = |row: &mut String| {
                    row.clear();
                    let _ = write!(row, "{},", l.frame);
                    if let Some(t) = l.ts {
                        num(row, t);
                    }
                    row.push(',');
                    field(row, &h.name);
                };
                if !h.tracked {
                    start(&mut row);
                    row.push_str(",,,,,,\n");
                    w.write_all(row.as_bytes()).map_err(io)?;
                    summary.rows += 1;
                    continue;
                }
                for f in &h.fingers {
                    let finger_start = |row: &mut String| {
                        start(row);
                        let _ = write!(row, ",{},{},", f.finger.name(), f.state);
                        num(row, f.confidence);
                        row.push(',');
                    };
                    let Some((joints, angles)) = &f.joints else {
                        finger_start(&mut row);
                        row.push_str(",,\n");
                        w.write_all(row.as_bytes()).map_err(io)?;
                        summary.rows += 1;
                        continue;
                    };
                    for (jn, p) in joint_names(f.finger).iter().zip(joints) {
                        for (axis, v) in AXES.iter().zip(p.to_array()) {
                            finger_start(&mut row);
                            let _ = write!(row, "{jn},{axis},");
                            num(&mut row, v);
                            row.push('\n');
                            w.write_all(row.as_bytes()).map_err(io)?;
                            summary.rows += 1;
                        }
                    }
                    for (an, v) in angle_names(f.finger).iter().zip(angles) {
                        let (joint, axis) = angle_joint_axis(f.finger, an);
                        finger_start(&mut row);
                        let _ = write!(row, "{joint},{axis},");
                        num(&mut row, *v);
                        row.push('\n');
                        w.write_all(row.as_bytes()).map_err(io)?;
                        summary.rows += 1;
                    }
                }
            }
        }
    } else {
        let mut header = String::from("frame,ts,hand,side,tracked");
        for f in &fingers {
            let n = f.name();
            let _ = write!(header, ",{n}_state,{n}_confidence");
            for jn in joint_names(*f) {
                for axis in AXES {
                    let _ = write!(header, ",{n}_{jn}_{axis}");
                }
            }
            for an in angle_names(*f) {
                let _ = write!(header, ",{n}_{an}_deg");
            }
        }
        summary.columns = header.split(',').count();
        writeln!(w, "{header}").map_err(io)?;
        for l in &file.lines {
            for h in &l.hands {
                row.clear();
                let _ = write!(row, "{},", l.frame);
                if let Some(t) = l.ts {
                    num(&mut row, t);
                }
                row.push(',');
                field(&mut row, &h.name);
                row.push(',');
                field(&mut row, &h.side);
                row.push_str(if h.tracked { ",true" } else { ",false" });
                for f in &fingers {
                    let cells = 2 + 12 + angle_names(*f).len();
                    match h.fingers.iter().find(|x| x.finger == *f) {
                        None => (0..cells).for_each(|_| row.push(',')),
                        Some(x) => {
                            let _ = write!(row, ",{},", x.state);
                            num(&mut row, x.confidence);
                            match &x.joints {
                                None => (0..cells - 2).for_each(|_| row.push(',')),
                                Some((joints, angles)) => {
                                    for v in joints.iter().flat_map(|p| p.to_array()).chain(angles.iter().copied()) {
                                        row.push(',');
                                        num(&mut row, v);
                                    }
                                }
                            }
                        }
                    }
                }
                row.push('\n');
                w.write_all(row.as_bytes()).map_err(io)?;
                summary.rows += 1;
            }
        }
    }
    w.flush().map_err(io)?;
    eprintln!(
        "wrote {}: {} rows × {} columns ({} format, mm and degrees), {} unreadable lines",
        a.out.display(),
        summary.rows,
        summary.columns,
        if a.long { "long" } else { "wide" },
        summary.unreadable_lines.len()
    );
    Ok(summary)
}

/// The frame interval (s) from the time stamps, if there are any: the mean of the intervals
/// within 10 % of the median one (lost frames and pauses left out; the mean cancels the rounding
/// of the stamps to microseconds, which the median alone would keep).
pub fn frame_time(ts: &[f64]) -> Option<f64> {
    let d: Vec<f64> = ts.windows(2).map(|w| w[1] - w[0]).filter(|d| d.is_finite() && *d > 0.0).collect();
    if d.is_empty() {
        return None;
    }
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let near: Vec<f64> = d.into_iter().filter(|x| (x - median).abs() <= 0.1 * median).collect();
    Some(near.iter().sum::<f64>() / near.len() as f64)
}

/// `fingertrack export c3d`.
pub fn export_c3d(a: &C3dArgs) -> Result<FlatSummary> {
    if let Some(r) = a.rate
        && !(r.is_finite() && r > 0.0 && r <= 100_000.0)
    {
        return err("--rate must be a frame rate in Hz above 0");
    }
    check_paths(&a.input, &a.out)?;
    let file = read_result_file(&a.input)?;
    // Points: every (hand, finger) seen with joints or listed, in order of first appearance of
    // the hand and interface order of the fingers.
    let mut hands: Vec<(String, String, Vec<Finger>)> = Vec::new();
    for l in &file.lines {
        for h in &l.hands {
            let i = match hands.iter().position(|(n, ..)| *n == h.name) {
                Some(i) => i,
                None => {
                    hands.push((h.name.clone(), h.side.clone(), Vec::new()));
                    hands.len() - 1
                }
            };
            for f in &h.fingers {
                if !hands[i].2.contains(&f.finger) {
                    hands[i].2.push(f.finger);
                }
            }
        }
    }
    let mut points: Vec<(usize, Finger, usize)> = Vec::new();
    for (hi, (_, _, fingers)) in hands.iter_mut().enumerate() {
        fingers.sort_by_key(|f| f.index());
        for f in fingers.iter() {
            points.extend((0..4).map(|k| (hi, *f, k)));
        }
    }
    if points.is_empty() {
        return err(format!("{}: no hand has a finger in any line, nothing to write", a.input.display()));
    }
    let rate_hz = match a.rate {
        Some(r) => r,
        None => {
            let ts: Vec<f64> = file.lines.iter().filter_map(|l| l.ts).collect();
            match frame_time(&ts) {
                Some(dt) => 1.0 / dt,
                None => return err(format!("{}: no time stamps to take the frame rate from; give it with --rate", a.input.display())),
            }
        }
    };
    let joint_label = |(hi, f, k): (usize, Finger, usize)| format!("{}_{}_{}", hands[hi].0, f.name(), joint_names(f)[k]);
    let layout = C3dLayout {
        labels: points.iter().map(|p| joint_label(*p)).collect(),
        descriptions: points.iter().map(|&(hi, f, k)| format!("{} hand {:?}: {} {}", hands[hi].1, hands[hi].0, f.name(), joint_names(f)[k])).collect(),
        rate_hz,
        frames: file.order.len() as u64,
        units: "mm".into(),
    };
    let mut buf = layout.header().map_err(|e| CliError(format!("{}: {e}", a.out.display())))?;
    let mut w = create(&a.out)?;
    let io = |e: std::io::Error| CliError(format!("writing {}: {e}", a.out.display()));
    w.write_all(&buf).map_err(io)?;
    // Unreadable lines become frames without valid points, in their place.
    let mut values: Vec<Option<DVec3>> = vec![None; points.len()];
    for entry in &file.order {
        values.iter_mut().for_each(|v| *v = None);
        if let Some(l) = entry.map(|i| &file.lines[i]) {
            for (v, &(hi, f, k)) in values.iter_mut().zip(&points) {
                *v = l
                    .hands
                    .iter()
                    .find(|h| h.name == hands[hi].0 && h.tracked)
                    .and_then(|h| h.fingers.iter().find(|x| x.finger == f))
                    .and_then(|x| x.joints.as_ref())
                    .map(|(j, _)| j[k]);
            }
        }
        buf.clear();
        layout.frame(&mut buf, &values);
        w.write_all(&buf).map_err(io)?;
    }
    let written = file.order.len();
    w.write_all(&layout.padding()).map_err(io)?;
    w.flush().map_err(io)?;
    eprintln!(
        "wrote {}: {} frames × {} points ({} hand(s), mm) at {:.4} Hz, {} unreadable lines (frames without points)",
        a.out.display(),
        written,
        points.len(),
        hands.len(),
        rate_hz,
        file.unreadable.len()
    );
    Ok(FlatSummary { rows: written, columns: points.len(), unreadable_lines: file.unreadable, rate_hz })
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINE: &str = r#"{"frame":7,"ts":2.5,"hands":[{"name":"right","side":"right","tracked":true,"fingers":{"thumb":{"state":"lost","confidence":0.000},"index":{"state":"measured","confidence":0.875,"joints":{"mcp":[1,2,3],"pip":[4,5,6],"dip":[7,8,9],"tip":[10,11,12.125]},"angles_deg":{"mcp_flexion":10,"mcp_abduction":-2,"pip":30,"dip":20},"lengths_mm":{}}}},{"name":"left","side":"left","tracked":false,"fingers":{}}]}"#;

    #[test]
    fn reads_a_line_with_its_hands_and_fingers() {
        let l = read_line(LINE).unwrap();
        assert_eq!((l.frame, l.ts, l.hands.len()), (7, Some(2.5), 2));
        let right = &l.hands[0];
        assert_eq!(right.fingers.iter().map(|f| f.finger).collect::<Vec<_>>(), [Finger::Thumb, Finger::Index]);
        assert_eq!(right.fingers[0].joints, None);
        let (j, angles) = right.fingers[1].joints.as_ref().unwrap();
        assert_eq!(j[3], DVec3::new(10.0, 11.0, 12.125));
        assert_eq!(angles, &[10.0, -2.0, 30.0, 20.0]);
        assert!(!l.hands[1].tracked);
        for bad in [LINE.replace("[7,8,9]", "[7,8]"), LINE.replace("\"pip\":30,", ""), LINE.replace("\"lost\"", "\"gone\""), "{}".into(), "nonsense".into()] {
            assert!(read_line(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn frame_time_averages_the_regular_intervals() {
        // 120 Hz stamps rounded to microseconds, one frame lost, one pause.
        let mut ts: Vec<f64> = (0..200).filter(|&i| i != 50).map(|i| (f64::from(i) / 120.0 * 1e6).round() / 1e6).collect();
        ts.push(ts[ts.len() - 1] + 3.0);
        let dt = frame_time(&ts).unwrap();
        assert!((1.0 / dt - 120.0).abs() < 1e-3, "{}", 1.0 / dt);
        assert_eq!(frame_time(&[1.0]), None);
    }

    #[test]
    fn csv_fields_with_commas_are_quoted() {
        let mut s = String::new();
        field(&mut s, "a,\"b\"");
        assert_eq!(s, "\"a,\"\"b\"\"\"");
    }
}
