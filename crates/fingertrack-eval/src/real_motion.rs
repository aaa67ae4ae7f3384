//! The tracker on real recorded motion: every Leap Motion take (testdata/leap-motion) turned
//! into a session ([`fingertrack_sim::leap`]) under a schedule, tracked with the default
//! tracker, and judged against the take's skeleton.
//!
//! The profile of every run is made from the skeleton's own bone lengths and joint positions
//! ([`fingertrack_sim::leap::skeleton_profile`]), not calibrated: the figures measure
//! identification, prediction and robustness under real motion, not calibration.
//!
//! ## What a row counts
//! - **tip errors > 25 mm**: (frame, finger) pairs, over every hand, whose result has joints and
//!   whose tip is more than [`GROSS_MM`] from the skeleton's tip, whatever the finger's state.
//! - **no joints**: (frame, finger) pairs of the truth for which the result has no joints.
//! - **ghosts**: the tracker's own count of points it dropped as ghosts (`TrackStats::ghosts`).
//!   The takes have no ghosts, so every one is a real marker dropped.
//! - **cross-hand**: points the tracker gave to a hand other than the one that wears the marker
//!   (its point assignments against the true labels).
//! - **long-finger tip RMS**: over every answered (frame, long finger) pair; beside it the RMS of
//!   the same take resampled at its nominal rate with no gaps
//!   ([`fingertrack_sim::leap::resample_without_gaps`]), same schedule and seed, and their ratio.
//! - **confidence when > 25 mm off**: the largest confidence the tracker reported for a finger
//!   whose tip was more than 25 mm off, and how many such reports were above 0.3.
//!
//! The errors are computed here from the tracker's result against the converter's truth, hand by
//! hand (device index) and finger by finger; the evaluator of [`crate::evaluate`] is not used
//! because its records carry no confidence.

use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::FrameResult;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::{Finger, MarkerSite};
use fingertrack_sim::leap::{LeapFrame, MotionOptions, MotionSession, convert, nominal_rate_hz, read_take, resample_without_gaps};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A tip farther than this from the truth (mm) is a gross error.
pub const GROSS_MM: f64 = 25.0;

/// The requirement's bound on the ratio of a take's long-finger tip RMS to the gap-free one's.
pub const RMS_RATIO_BOUND: f64 = 1.5;

/// The three schedules every take is tracked with: name and slots.
pub fn schedules() -> Vec<(&'static str, Vec<Vec<MarkerSite>>)> {
    use MarkerSite::*;
    vec![
        ("one per slot", MarkerSite::ALL.iter().map(|m| vec![*m]).collect()),
        ("three slots of two", vec![vec![ThumbTip, ThumbNail], vec![Index, Middle], vec![Ring, Little]]),
        ("passive", vec![MarkerSite::ALL.to_vec()]),
    ]
}

/// What tracking one session gave.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Judged {
    pub frames: usize,
    /// (frame, finger) pairs the truth has.
    pub truth_fingers: usize,
    /// ... for which the result had no joints.
    pub no_joints: usize,
    pub gross: usize,
    pub ghosts: u64,
    pub cross_hand: usize,
    pub long_tip_rms_mm: f64,
    /// Largest confidence of a finger more than [`GROSS_MM`] off (0 when none was).
    pub gross_max_confidence: f64,
    /// Reports of a finger more than [`GROSS_MM`] off with a confidence above 0.3.
    pub gross_above_0_3: usize,
}

/// Tracks a session with the tracker's defaults at the session's nominal rate and judges it.
pub fn track_and_judge(s: &MotionSession) -> Result<Judged, String> {
    let device = DeviceConfig::from_toml_str(&s.device_toml).map_err(|e| format!("device file: {e}"))?;
    let settings = TrackerSettings { frame_rate_hz: s.rate_hz, ..TrackerSettings::default() };
    let mut tracker = Tracker::new(&device, &s.profile, settings).map_err(|e| e.to_string())?;
    let mut out = tracker.new_result();
    let mut j = Judged { frames: s.tracking.len(), ..Judged::default() };
    let (mut sq, mut n_long) = (0.0, 0usize);
    for ((frame, labels), truth) in s.tracking.iter().zip(&s.labels).zip(&s.truth) {
        tracker.process(frame, &mut out);
        for a in tracker.assignments() {
            if labels.get(a.point).and_then(|l| l.hand()).is_some_and(|h| h != a.hand) {
                j.cross_hand += 1;
            }
        }
        judge_frame(truth, &out, &mut j, &mut sq, &mut n_long);
    }
    j.ghosts = tracker.stats().ghosts;
    j.long_tip_rms_mm = if n_long > 0 { (sq / n_long as f64).sqrt() } else { f64::NAN };
    Ok(j)
}

fn judge_frame(truth: &FrameResult, result: &FrameResult, j: &mut Judged, sq: &mut f64, n_long: &mut usize) {
    for th in &truth.hands {
        let rh = result.hands.iter().find(|h| h.id == th.id && h.tracked);
        for tf in th.fingers.iter().filter(|f| f.has_joints) {
            j.truth_fingers += 1;
            let Some(rf) = rh.and_then(|h| h.fingers.iter().find(|f| f.finger == tf.finger)).filter(|f| f.has_joints) else {
                j.no_joints += 1;
                continue;
            };
            let e = (rf.joints[3] - tf.joints[3]).length();
            if e > GROSS_MM {
                j.gross += 1;
                j.gross_max_confidence = j.gross_max_confidence.max(rf.confidence);
                if rf.confidence > 0.3 {
                    j.gross_above_0_3 += 1;
                }
            }
            if tf.finger != Finger::Thumb {
                *sq += e * e;
                *n_long += 1;
            }
        }
    }
}

/// One take under one schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub take: String,
    pub schedule: &'static str,
    pub hands: usize,
    pub rate_hz: f64,
    pub gaps: usize,
    pub longest_interval_ms: f64,
    pub recorded: Judged,
    pub gap_free: Judged,
}

impl Row {
    /// Long-finger tip RMS of the take ÷ that of the gap-free take.
    pub fn rms_ratio(&self) -> f64 {
        self.recorded.long_tip_rms_mm / self.gap_free.long_tip_rms_mm
    }

    /// Whether the row meets the requirement: no tip error over 25 mm, no real point dropped, no
    /// cross-hand assignment, tip RMS within 1.5× of the gap-free take's.
    pub fn meets_requirement(&self) -> bool {
        self.recorded.gross == 0 && self.recorded.ghosts == 0 && self.recorded.cross_hand == 0 && self.rms_ratio() <= RMS_RATIO_BOUND
    }
}

/// Runs one take (already read) under one schedule, with the default options otherwise.
pub fn run_take(take: &str, frames: &[LeapFrame], schedule: (&'static str, Vec<Vec<MarkerSite>>)) -> Result<Row, String> {
    let options = MotionOptions { slots: schedule.1, ..MotionOptions::default() };
    let recorded = convert(frames, &options)?;
    let gap_free = convert(&resample_without_gaps(frames, nominal_rate_hz(frames)), &options)?;
    Ok(Row {
        take: take.to_string(),
        schedule: schedule.0,
        hands: recorded.sides.len(),
        rate_hz: recorded.rate_hz,
        gaps: recorded.gaps,
        longest_interval_ms: recorded.longest_interval_s * 1e3,
        recorded: track_and_judge(&recorded)?,
        gap_free: track_and_judge(&gap_free)?,
    })
}

/// The takes of a directory (`*.jsonl`, sorted by name).
pub fn takes_in(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    let mut v: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "jsonl")).collect();
    v.sort();
    if v.is_empty() {
        return Err(format!("no takes (*.jsonl) in {}", dir.display()));
    }
    Ok(v)
}

/// Every take of a directory under every schedule; `progress` is called after each row.
pub fn run_all(dir: &Path, progress: &mut dyn FnMut(&Row)) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for path in takes_in(dir)? {
        let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let frames = read_take(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let take = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        for schedule in schedules() {
            let row = run_take(&take, &frames, schedule)?;
            progress(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// The rows as a Markdown table, with a totals line.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| take | schedule | hands | frames | gaps (longest ms) | tip errors > 25 mm | no joints | ghosts (real points dropped) | cross-hand | long-finger tip RMS mm | gap-free RMS mm | ratio | max confidence > 25 mm off | > 25 mm off at confidence > 0.3 |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let j = &r.recorded;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} ({:.0}) | {} | {} | {} | {} | {:.1} | {:.1} | {:.2} | {:.2} | {} |",
            r.take,
            r.schedule,
            r.hands,
            j.frames,
            r.gaps,
            r.longest_interval_ms,
            j.gross,
            j.no_joints,
            j.ghosts,
            j.cross_hand,
            j.long_tip_rms_mm,
            r.gap_free.long_tip_rms_mm,
            r.rms_ratio(),
            j.gross_max_confidence,
            j.gross_above_0_3
        );
    }
    let sum = |f: &dyn Fn(&Row) -> u64| rows.iter().map(f).sum::<u64>();
    let _ = writeln!(
        s,
        "| **all** | | | {} | {} | {} | {} | {} | {} | | | max {:.2} | {:.2} | {} |",
        sum(&|r| r.recorded.frames as u64),
        sum(&|r| r.gaps as u64),
        sum(&|r| r.recorded.gross as u64),
        sum(&|r| r.recorded.no_joints as u64),
        sum(&|r| r.recorded.ghosts),
        sum(&|r| r.recorded.cross_hand as u64),
        rows.iter().map(Row::rms_ratio).fold(0.0, f64::max),
        rows.iter().map(|r| r.recorded.gross_max_confidence).fold(0.0, f64::max),
        sum(&|r| r.recorded.gross_above_0_3 as u64),
    );
    let met = rows.iter().filter(|r| r.meets_requirement()).count();
    let _ = writeln!(s, "\nRows meeting the requirement (0 tip errors > 25 mm, 0 real points dropped, 0 cross-hand, RMS ratio ≤ 1.5): {met} of {}.", rows.len());
    s
}
