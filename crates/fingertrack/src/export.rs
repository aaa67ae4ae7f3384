//! `fingertrack export bvh`: a tracked result (JSON Lines) as a BVH hand skeleton that Blender
//! and other animation tools import. The skeleton and its maths: [`fingertrack_core::bvh`].
//!
//! One BVH frame per line of the result. A line that cannot be read, a frame without the hand or
//! with the hand not tracked holds the last pose; a finger without joints holds its last pose
//! (see the module above). Lines that could not be read are reported with their numbers and
//! counted in the summary.

use crate::run::load_profile;
use crate::{CliError, Result, err};
use clap::{Args, Subcommand};
use fingertrack_core::bvh::{BvhStats, BvhWriter};
use fingertrack_core::openxr::RoomAxes;
use fingertrack_core::output::{FingerAngles, FingerResult, FingerState, LongFingerDegrees, ThumbDegrees, joint_names};
use fingertrack_core::Finger;
use glam::DVec3;
use serde_json::Value;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ExportArgs {
    #[command(subcommand)]
    pub format: ExportFormat,
}

#[derive(Subcommand, Debug)]
pub enum ExportFormat {
    /// A BVH skeleton of one hand (bone lengths from the profile), one frame per result line.
    Bvh(BvhArgs),
    /// A flat table: one row per frame and hand (or, with --long, one row per value).
    Csv(crate::flat::CsvArgs),
    /// Labelled C3D points (mm), one per hand, finger and joint.
    C3d(crate::flat::C3dArgs),
}

#[derive(Args, Debug, Clone)]
pub struct BvhArgs {
    /// Result JSON Lines written by `fingertrack track` (or a simulator truth file).
    #[arg(long)]
    pub input: PathBuf,
    /// The hand profile the result was tracked with.
    #[arg(long)]
    pub profile: PathBuf,
    /// BVH file to write (millimetres, degrees, Y up).
    #[arg(long)]
    pub out: PathBuf,
    /// The hand to export, by its name (needed when the profile has several).
    #[arg(long)]
    pub hand: Option<String>,
    /// The room's up axis: "z-up" (DTrack's usual room) or "y-up". The BVH is written Y-up.
    #[arg(long, default_value = "z-up")]
    pub axes: String,
    /// Frame rate of the result (Hz; default: from its time stamps, else 60).
    #[arg(long)]
    pub rate: Option<f64>,
}

/// What an export did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExportSummary {
    pub stats: BvhStats,
    /// Line numbers (1-based) that could not be read.
    pub unreadable_lines: Vec<usize>,
    pub frame_time_s: f64,
}

pub fn run(a: &ExportArgs) -> Result<()> {
    match &a.format {
        ExportFormat::Bvh(b) => export_bvh(b).map(|_| ()),
        ExportFormat::Csv(c) => crate::flat::export_csv(c).map(|_| ()),
        ExportFormat::C3d(c) => crate::flat::export_c3d(c).map(|_| ()),
    }
}

/// One line's hand: `Ok(None)` when the hand is absent or not tracked.
fn read_hand(v: &Value, name: &str) -> std::result::Result<(Option<f64>, Option<Vec<FingerResult>>), String> {
    let ts = v.get("ts").and_then(Value::as_f64);
    let hands = v.get("hands").and_then(Value::as_array).ok_or("no \"hands\" array")?;
    let Some(hand) = hands.iter().find(|h| h.get("name").and_then(Value::as_str) == Some(name)) else { return Ok((ts, None)) };
    if hand.get("tracked").and_then(Value::as_bool) != Some(true) {
        return Ok((ts, None));
    }
    let fingers = hand.get("fingers").and_then(Value::as_object).ok_or("hand without a \"fingers\" object")?;
    let mut out = Vec::with_capacity(5);
    for (fname, fv) in fingers {
        let finger = Finger::from_name(fname).ok_or_else(|| format!("unknown finger {fname:?}"))?;
        let mut r = FingerResult::empty(finger);
        r.state = match fv.get("state").and_then(Value::as_str) {
            Some("measured") => FingerState::Measured,
            Some("predicted") => FingerState::Predicted,
            Some("lost") => FingerState::Lost,
            other => return Err(format!("{fname}: state {other:?} is not measured, predicted or lost")),
        };
        if let Some(joints) = fv.get("joints") {
            for (k, jn) in joint_names(finger).iter().enumerate() {
                let p = joints.get(jn).and_then(Value::as_array).ok_or_else(|| format!("{fname}: joint {jn} missing"))?;
                let c: Vec<f64> = p.iter().filter_map(Value::as_f64).collect();
                if c.len() != 3 || !c.iter().all(|x| x.is_finite()) {
                    return Err(format!("{fname}: joint {jn} is not three numbers"));
                }
                r.joints[k] = DVec3::new(c[0], c[1], c[2]);
            }
            r.has_joints = true;
            let angle = |name: &str| fv.get("angles_deg").and_then(|a| a.get(name)).and_then(Value::as_f64).unwrap_or(0.0);
            r.angles_deg = match finger {
                Finger::Thumb => FingerAngles::Thumb(ThumbDegrees { mcp: angle("mcp"), ip: angle("ip") }),
                _ => FingerAngles::LongFinger(LongFingerDegrees { mcp_flexion: angle("mcp_flexion"), mcp_abduction: angle("mcp_abduction"), pip: angle("pip"), dip: angle("dip") }),
            };
        }
        out.push(r);
    }
    Ok((ts, Some(out)))
}

/// `fingertrack export bvh`.
pub fn export_bvh(a: &BvhArgs) -> Result<ExportSummary> {
    let axes = RoomAxes::from_name(&a.axes).ok_or_else(|| CliError(format!("--axes {:?}: use \"z-up\" or \"y-up\"", a.axes)))?;
    if let Some(r) = a.rate
        && !(r.is_finite() && r > 0.0 && r <= 10_000.0)
    {
        return err("--rate must be a frame rate in Hz above 0");
    }
    let profile = load_profile(&a.profile)?;
    let hand = match &a.hand {
        Some(n) => profile.hand(n).ok_or_else(|| {
            CliError(format!("--hand {n:?}: not in {} (it has {})", a.profile.display(), profile.hands.iter().map(|h| format!("{:?}", h.name)).collect::<Vec<_>>().join(", ")))
        })?,
        None if profile.hands.len() == 1 => &profile.hands[0],
        None => {
            return err(format!(
                "{} holds {} hands: choose one with --hand ({})",
                a.profile.display(),
                profile.hands.len(),
                profile.hands.iter().map(|h| h.name.as_str()).collect::<Vec<_>>().join(", ")
            ));
        }
    };
    let text = std::fs::read_to_string(&a.input).map_err(|e| CliError(format!("cannot read {}: {e}", a.input.display())))?;
    let mut writer = BvhWriter::new(hand, axes);
    let mut summary = ExportSummary::default();
    let mut times = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let parsed = serde_json::from_str::<Value>(line).map_err(|e| e.to_string()).and_then(|v| read_hand(&v, &hand.name));
        match parsed {
            Ok((ts, fingers)) => {
                times.extend(ts);
                writer.add_frame(fingers.as_deref());
            }
            Err(e) => {
                summary.unreadable_lines.push(i + 1);
                if summary.unreadable_lines.len() <= 5 {
                    eprintln!("warning: {} line {}: {e}; the last pose is held", a.input.display(), i + 1);
                }
                writer.add_frame(None);
            }
        }
    }
    if writer.stats.frames == 0 {
        return err(format!("{}: no result lines", a.input.display()));
    }
    if summary.unreadable_lines.len() as u64 == writer.stats.frames as u64 {
        return err(format!(
            "{}: none of its {} lines is a tracked result (export reads the JSON Lines of `track --output FILE.jsonl`, not a recording); nothing written",
            a.input.display(),
            writer.stats.frames
        ));
    }
    summary.frame_time_s = match a.rate {
        Some(r) => 1.0 / r,
        None => frame_time(&times).unwrap_or(1.0 / 60.0),
    };
    let bvh = writer.finish(summary.frame_time_s);
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| CliError(format!("cannot create {}: {e}", dir.display())))?;
    }
    std::fs::write(&a.out, bvh).map_err(|e| CliError(format!("cannot write {}: {e}", a.out.display())))?;
    summary.stats = writer.stats;
    let s = &summary.stats;
    eprintln!(
        "wrote {}: {} frames of hand {:?} ({} joints, mm, Y up), frame time {:.6} s",
        a.out.display(),
        s.frames,
        hand.name,
        writer.joint_names().len(),
        summary.frame_time_s
    );
    let held: Vec<String> = writer.fingers().iter().filter(|f| s.finger_held[f.index()] > 0).map(|f| format!("{f} {}", s.finger_held[f.index()])).collect();
    eprintln!(
        "poses held: hand {} frames (not tracked or too few joints); fingers without joints: {}; {} unreadable lines; worst hand fit {:.3} mm",
        s.root_held,
        if held.is_empty() { "none".into() } else { held.join(", ") },
        summary.unreadable_lines.len(),
        s.worst_fit_mm
    );
    if s.poor_fit > 0 {
        eprintln!(
            "warning: in {} frames the fixed joints (MCPs, CMC) sit up to {:.1} mm from the profile's: was {} tracked with {}?",
            s.poor_fit,
            s.worst_fit_mm,
            a.input.display(),
            a.profile.display()
        );
    }
    Ok(summary)
}

/// The median interval between successive time stamps (s), if there are any.
fn frame_time(ts: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = ts.windows(2).map(|w| w[1] - w[0]).filter(|d| d.is_finite() && *d > 0.0).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_time_is_the_median_interval() {
        assert_eq!(frame_time(&[1.0, 1.5, 2.0, 4.0, 4.5]), Some(0.5));
        assert_eq!(frame_time(&[3.0]), None);
    }

    #[test]
    fn reads_a_result_line() {
        let line = r#"{"frame":1,"ts":2.5,"hands":[{"name":"right","side":"right","tracked":true,"fingers":{"thumb":{"state":"lost","confidence":0.000},"index":{"state":"measured","confidence":1.000,"joints":{"mcp":[1,2,3],"pip":[4,5,6],"dip":[7,8,9],"tip":[10,11,12]},"angles_deg":{"mcp_flexion":10,"mcp_abduction":-2,"pip":30,"dip":20},"lengths_mm":{}}}}]}"#;
        let v: Value = serde_json::from_str(line).unwrap();
        let (ts, fingers) = read_hand(&v, "right").unwrap();
        assert_eq!(ts, Some(2.5));
        let f = fingers.unwrap();
        assert_eq!(f.len(), 2);
        let index = f.iter().find(|f| f.finger == Finger::Index).unwrap();
        assert!(index.has_joints && index.state == FingerState::Measured);
        assert_eq!(index.joints[3], DVec3::new(10.0, 11.0, 12.0));
        assert_eq!(index.angles_deg, FingerAngles::LongFinger(LongFingerDegrees { mcp_flexion: 10.0, mcp_abduction: -2.0, pip: 30.0, dip: 20.0 }));
        assert!(!f.iter().find(|f| f.finger == Finger::Thumb).unwrap().has_joints);
        assert_eq!(read_hand(&v, "left").unwrap().1, None, "hand not in the line");
        let bad: Value = serde_json::from_str(&line.replace("[7,8,9]", "[7,8]")).unwrap();
        assert!(read_hand(&bad, "right").unwrap_err().contains("dip"));
    }
}
