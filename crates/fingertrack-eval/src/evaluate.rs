//! The evaluator: a result file against a truth file, both JSON Lines of docs/output.md.
//!
//! It knows nothing of the tracker: it sees only what [`crate::jsonl`] read.
//!
//! ## Rules
//! - **Frames** are matched by their `frame` number; **hands** by `name`. Truth frames without a
//!   result are *missing*; result frames not in the truth are *extra* (both counted).
//! - **Position error** of a joint: the distance between the result's and the truth's joint (mm),
//!   for every finger that has joints in both, whatever its state (a predicted or lost finger with
//!   joints is judged like a measured one; per-state figures are reported beside).
//! - **Statistics** ([`Stats`]): n, mean, RMS = √(mean of squares), the 95th percentile by the
//!   nearest-rank rule (the ⌈0.95·n⌉-th smallest |value|) and the largest |value|.
//! - **Angle error**: result − truth in degrees, wrapped to (−180°, 180°]; mean (the bias), RMS,
//!   95th percentile and maximum of its magnitude. Long fingers: MCP flexion and abduction, PIP,
//!   DIP; thumb: MCP, IP. An angle missing on either side is not judged.
//! - **Coverage** per finger: truth frames in which the finger has joints; of those, frames whose
//!   result has joints for it (*answered*) and the result's state (*measured*, *predicted*,
//!   *lost*), or *absent* (no result frame, hand not tracked or not in it, finger not in it).
//! - **Identification error**: a result finger whose tip lies closer to the true tip of another
//!   finger of the same hand than to its own true tip by more than a margin
//!   ([`EvalOptions::id_margin_mm`], 5 mm by default: fingertips that touch in a pinch are not
//!   swaps). Counted per finger with the finger it matched; its position errors are kept in the
//!   statistics (a swap is a real error).

use crate::jsonl::{FrameRecord, HandRecord, State};
use fingertrack_core::Finger;
use std::collections::HashMap;

/// Options of an evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalOptions {
    /// How much closer (mm) a result tip must be to another finger's true tip than to its own to
    /// count as an identification error.
    pub id_margin_mm: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { id_margin_mm: 5.0 }
    }
}

/// Summary statistics of a set of values (see the module rules).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    pub n: usize,
    pub mean: f64,
    pub rms: f64,
    pub p95: f64,
    pub max: f64,
}

impl Stats {
    /// The statistics of the values; `None` when there are none.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Stats> {
        let mut abs: Vec<f64> = Vec::new();
        let (mut sum, mut sq) = (0.0, 0.0);
        for v in values {
            sum += v;
            sq += v * v;
            abs.push(v.abs());
        }
        let n = abs.len();
        if n == 0 {
            return None;
        }
        abs.sort_by(f64::total_cmp);
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
        Some(Stats { n, mean: sum / n as f64, rms: (sq / n as f64).sqrt(), p95: abs[rank - 1], max: abs[n - 1] })
    }
}

/// One judged frame of one finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub frame: u64,
    /// Seconds since the first truth frame (from `ts`; from frame numbers ÷ 1 when the truth has no `ts`).
    pub t: f64,
    pub state: State,
    /// Position error (mm) of each joint, root to tip.
    pub errors: [f64; 4],
    /// Angle errors (degrees) in the order of [`crate::jsonl::angle_names`].
    pub angle_errors: [Option<f64>; 4],
    /// The true bend (degrees): MCP flexion + PIP + DIP of a long finger, MCP + IP of the thumb.
    pub flexion_deg: Option<f64>,
    /// This frame's result finger matched another finger's truth (identification error).
    pub misidentified: bool,
}

/// Coverage counts of one finger (see the module rules).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Coverage {
    pub truth: usize,
    pub answered: usize,
    pub measured: usize,
    pub predicted: usize,
    pub lost: usize,
    pub absent: usize,
}

impl Coverage {
    /// answered / truth.
    pub fn fraction(&self) -> Option<f64> {
        (self.truth > 0).then(|| self.answered as f64 / self.truth as f64)
    }
}

/// Everything judged of one finger.
#[derive(Clone, Debug, PartialEq)]
pub struct FingerEval {
    pub finger: Finger,
    pub samples: Vec<Sample>,
    pub coverage: Coverage,
    pub id_errors: usize,
    /// Identification errors by the finger matched instead ([`Finger::index`]).
    pub confused_with: [usize; 5],
}

impl FingerEval {
    fn new(finger: Finger) -> Self {
        FingerEval { finger, samples: Vec::new(), coverage: Coverage::default(), id_errors: 0, confused_with: [0; 5] }
    }

    /// Position error of joint `j` (0 root … 3 tip).
    pub fn joint_stats(&self, j: usize) -> Option<Stats> {
        Stats::of(self.samples.iter().map(|s| s.errors[j]))
    }

    /// Position error over the three joints the markers move (PIP, DIP, tip; thumb MCP, IP, tip).
    pub fn moving_stats(&self) -> Option<Stats> {
        Stats::of(self.samples.iter().flat_map(|s| s.errors[1..].iter().copied()))
    }

    /// Angle error of angle `k` ([`crate::jsonl::angle_names`] order).
    pub fn angle_stats(&self, k: usize) -> Option<Stats> {
        Stats::of(self.samples.iter().filter_map(|s| s.angle_errors[k]))
    }

    /// Tip error of the frames in a state.
    pub fn tip_stats_in(&self, state: State) -> Option<Stats> {
        Stats::of(self.samples.iter().filter(|s| s.state == state).map(|s| s.errors[3]))
    }
}

/// Everything judged of one hand.
#[derive(Clone, Debug, PartialEq)]
pub struct HandEval {
    pub name: String,
    /// Fingers the truth has, in interface order.
    pub fingers: Vec<FingerEval>,
    /// Truth frames of this hand.
    pub frames_truth: usize,
    /// ... in which the result tracked it.
    pub frames_tracked: usize,
    /// ... in which the result said `tracked: false`.
    pub frames_untracked: usize,
    /// ... in which the result had no such frame or no such hand.
    pub frames_absent: usize,
    /// The `angles_zero` values of the truth's and of the result's tracked lines of this hand
    /// (each value once, in order of appearance): the long-finger angles compare like with like
    /// only when both are `flat_hand`.
    pub angles_zero: AnglesZeroSeen,
}

/// The `angles_zero` values seen in a hand's lines (docs/output.md, "Joint angles").
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AnglesZeroSeen {
    pub truth: Vec<String>,
    pub result: Vec<String>,
}

impl AnglesZeroSeen {
    fn note(seen: &mut Vec<String>, value: Option<&String>) {
        let v = value.cloned().unwrap_or_else(|| "unstated".to_string());
        if !seen.contains(&v) {
            seen.push(v);
        }
    }

    /// Why the long-finger angles of this hand do not compare against the truth's, if they do
    /// not: the two state different zeros (lines without `angles_zero` state none).
    pub fn mismatch(&self) -> Option<String> {
        let stated = |v: &[String]| v.iter().filter(|x| *x != "unstated").cloned().collect::<Vec<_>>();
        let (t, r) = (stated(&self.truth), stated(&self.result));
        if t.is_empty() || r.is_empty() || t == r {
            return None;
        }
        Some(format!(
            "the result's angles_zero is {} and the truth's {}: MCP flexion and abduction are read against different zeros (a profile without a measured zero pose reads them against the hand frame; record the flat-hand hold at the start of the calibration)",
            self.result.join("/"),
            self.truth.join("/")
        ))
    }
}

impl HandEval {
    pub fn finger(&self, f: Finger) -> Option<&FingerEval> {
        self.fingers.iter().find(|x| x.finger == f)
    }
}

/// Frame counts of an evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameCoverage {
    pub truth: usize,
    pub result: usize,
    pub matched: usize,
    /// Truth frames without a result frame.
    pub missing: usize,
    /// Result frames that are not in the truth.
    pub extra: usize,
}

/// The figures most tables need, over every hand.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// PIP, DIP, tip of the long fingers (mm).
    pub long: Option<Stats>,
    /// MCP, IP, tip of the thumb (mm).
    pub thumb: Option<Stats>,
    /// Every finger's tip (mm).
    pub tip: Option<Stats>,
    /// MCP flexion, PIP and DIP of the long fingers (degrees).
    pub flexion: Option<Stats>,
    /// MCP abduction of the long fingers (degrees).
    pub abduction: Option<Stats>,
    /// Thumb MCP and IP (degrees).
    pub thumb_angles: Option<Stats>,
    /// Answered / truth over every finger.
    pub coverage: Option<f64>,
    pub id_errors: usize,
}

/// A whole evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    pub options: EvalOptions,
    pub frames: FrameCoverage,
    pub hands: Vec<HandEval>,
    /// Hand entries of the result whose name the truth does not have (over all matched frames).
    pub unknown_hands: usize,
    /// True when `t` of the samples is in seconds (the truth has `ts`), false when in frames.
    pub time_in_seconds: bool,
}

impl Evaluation {
    /// The summary over every hand.
    pub fn summary(&self) -> Summary {
        let fingers = || self.hands.iter().flat_map(|h| h.fingers.iter());
        let samples = |long: bool| fingers().filter(move |f| (f.finger != Finger::Thumb) == long).flat_map(|f| f.samples.iter());
        let (mut truth, mut answered) = (0, 0);
        for f in fingers() {
            truth += f.coverage.truth;
            answered += f.coverage.answered;
        }
        Summary {
            long: Stats::of(samples(true).flat_map(|s| s.errors[1..].iter().copied())),
            thumb: Stats::of(samples(false).flat_map(|s| s.errors[1..].iter().copied())),
            tip: Stats::of(fingers().flat_map(|f| f.samples.iter()).map(|s| s.errors[3])),
            flexion: Stats::of(samples(true).flat_map(|s| [s.angle_errors[0], s.angle_errors[2], s.angle_errors[3]]).flatten()),
            abduction: Stats::of(samples(true).filter_map(|s| s.angle_errors[1])),
            thumb_angles: Stats::of(samples(false).flat_map(|s| [s.angle_errors[0], s.angle_errors[1]]).flatten()),
            coverage: (truth > 0).then(|| answered as f64 / truth as f64),
            id_errors: fingers().map(|f| f.id_errors).sum(),
        }
    }
}

fn wrap_deg(a: f64) -> f64 {
    let w = (a + 180.0).rem_euclid(360.0) - 180.0;
    if w == -180.0 { 180.0 } else { w }
}

fn bend(finger: Finger, angles: &[Option<f64>; 4]) -> Option<f64> {
    match finger {
        Finger::Thumb => Some(angles[0]? + angles[1]?),
        _ => Some(angles[0]? + angles[2]? + angles[3]?),
    }
}

/// Evaluates a result against the truth (see the module rules).
pub fn evaluate(truth: &[FrameRecord], result: &[FrameRecord], options: &EvalOptions) -> Evaluation {
    let by_frame: HashMap<u64, &FrameRecord> = result.iter().map(|f| (f.frame, f)).collect();
    let truth_frames: std::collections::HashSet<u64> = truth.iter().map(|f| f.frame).collect();
    let time_in_seconds = !truth.is_empty() && truth.iter().all(|f| f.ts.is_some());
    let t0 = truth.first().map(|f| if time_in_seconds { f.ts.unwrap_or(0.0) } else { f.frame as f64 }).unwrap_or(0.0);
    let mut ev = Evaluation {
        options: *options,
        frames: FrameCoverage { truth: truth.len(), result: result.len(), ..Default::default() },
        hands: Vec::new(),
        unknown_hands: 0,
        time_in_seconds,
    };
    ev.frames.extra = result.iter().filter(|f| !truth_frames.contains(&f.frame)).count();
    for tf in truth {
        let rf = by_frame.get(&tf.frame).copied();
        if rf.is_some() {
            ev.frames.matched += 1;
        } else {
            ev.frames.missing += 1;
        }
        if let Some(rf) = rf {
            ev.unknown_hands += rf.hands.iter().filter(|rh| !tf.hands.iter().any(|th| th.name == rh.name)).count();
        }
        let t = if time_in_seconds { tf.ts.unwrap_or(0.0) } else { tf.frame as f64 } - t0;
        for th in tf.hands.iter().filter(|h| h.tracked) {
            let hi = match ev.hands.iter().position(|h| h.name == th.name) {
                Some(i) => i,
                None => {
                    ev.hands.push(HandEval { name: th.name.clone(), fingers: Vec::new(), frames_truth: 0, frames_tracked: 0, frames_untracked: 0, frames_absent: 0, angles_zero: AnglesZeroSeen::default() });
                    ev.hands.len() - 1
                }
            };
            let rh: Option<&HandRecord> = rf.and_then(|rf| rf.hands.iter().find(|h| h.name == th.name));
            let he = &mut ev.hands[hi];
            he.frames_truth += 1;
            match rh {
                None => he.frames_absent += 1,
                Some(h) if !h.tracked => he.frames_untracked += 1,
                Some(_) => he.frames_tracked += 1,
            }
            let rh = rh.filter(|h| h.tracked);
            AnglesZeroSeen::note(&mut he.angles_zero.truth, th.angles_zero.as_ref());
            if let Some(h) = rh {
                AnglesZeroSeen::note(&mut he.angles_zero.result, h.angles_zero.as_ref());
            }
            judge_hand(he, th, rh, tf.frame, t, options);
        }
    }
    ev
}

fn judge_hand(he: &mut HandEval, th: &HandRecord, rh: Option<&HandRecord>, frame: u64, t: f64, options: &EvalOptions) {
    for finger in Finger::ALL {
        let Some(tfr) = th.fingers[finger.index()] else { continue };
        let Some(tj) = tfr.joints else { continue };
        if !he.fingers.iter().any(|f| f.finger == finger) {
            he.fingers.push(FingerEval::new(finger));
            he.fingers.sort_by_key(|f| f.finger);
        }
        let fe = he.fingers.iter_mut().find(|f| f.finger == finger).expect("just added");
        fe.coverage.truth += 1;
        let Some(rfr) = rh.and_then(|h| h.fingers[finger.index()]) else {
            fe.coverage.absent += 1;
            continue;
        };
        match rfr.state {
            State::Measured => fe.coverage.measured += 1,
            State::Predicted => fe.coverage.predicted += 1,
            State::Lost => fe.coverage.lost += 1,
        }
        let Some(rj) = rfr.joints else { continue };
        fe.coverage.answered += 1;
        let errors = [0, 1, 2, 3].map(|j| (rj[j] - tj[j]).length());
        let mut angle_errors = [None; 4];
        for (k, e) in angle_errors.iter_mut().enumerate() {
            if let (Some(r), Some(t)) = (rfr.angles[k], tfr.angles[k]) {
                *e = Some(wrap_deg(r - t));
            }
        }
        // Identification: the result tip against every other finger's true tip.
        let own = errors[3];
        let mut best: Option<(Finger, f64)> = None;
        for other in Finger::ALL.into_iter().filter(|g| *g != finger) {
            if let Some(oj) = th.fingers[other.index()].and_then(|f| f.joints) {
                let d = (rj[3] - oj[3]).length();
                if best.is_none_or(|(_, b)| d < b) {
                    best = Some((other, d));
                }
            }
        }
        let misidentified = matches!(best, Some((_, d)) if d + options.id_margin_mm < own);
        if misidentified && let Some((g, _)) = best {
            fe.id_errors += 1;
            fe.confused_with[g.index()] += 1;
        }
        fe.samples.push(Sample { frame, t, state: rfr.state, errors, angle_errors, flexion_deg: bend(finger, &tfr.angles), misidentified });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_by_hand() {
        // 1..=20: mean 10.5, RMS √(Σk²/20) = √(2870/20) = √143.5, p95 = the 19th value, max 20.
        let s = Stats::of((1..=20).map(f64::from)).unwrap();
        assert_eq!(s.n, 20);
        assert!((s.mean - 10.5).abs() < 1e-12);
        assert!((s.rms - 143.5f64.sqrt()).abs() < 1e-12);
        assert_eq!((s.p95, s.max), (19.0, 20.0));
        // Signed values: the mean keeps the sign, p95 and max are of magnitudes.
        let s = Stats::of([-3.0, 1.0]).unwrap();
        assert_eq!((s.mean, s.max, s.p95), (-1.0, 3.0, 3.0));
        assert!((s.rms - 5f64.sqrt()).abs() < 1e-12);
        assert!(Stats::of(std::iter::empty()).is_none());
    }

    #[test]
    fn angles_wrap() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-190.0), 170.0);
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(-5.0), -5.0);
    }
}
