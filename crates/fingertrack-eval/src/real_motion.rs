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
//! - **reliability**: every answered (frame, finger) pair binned by its reported confidence (ten
//!   bins of 0.1), with the share whose tip was within [`RELIABLE_MM`] of the truth: a confidence
//!   that is the probability of being within 10 mm has each bin's share inside the bin.
//!
//! The errors are computed here from the tracker's result against the converter's truth, hand by
//! hand (device index) and finger by finger; the evaluator of [`crate::evaluate`] is not used
//! because its records carry no confidence.

use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::FrameResult;
use fingertrack_core::profile::Profile;
use fingertrack_core::output::FingerState;
use fingertrack_core::tracker::{CONFIDENCE_TERMS, ConfidenceEvidence, Tracker, TrackerSettings};
use fingertrack_core::{Finger, MarkerSite};
use fingertrack_dtrack::Frame;
use fingertrack_sim::faults::{dropout_frames, fastest_finger_motion, retain_frames};
use fingertrack_sim::leap::{LeapFrame, MotionOptions, MotionSession, convert, nominal_rate_hz, read_take, resample_without_gaps};
use fingertrack_sim::{HandKind, PointLabel, Routine, Scenario, simulate};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A tip farther than this from the truth (mm) is a gross error.
pub const GROSS_MM: f64 = 25.0;

/// The distance (mm) the reliability table's shares are counted within.
pub const RELIABLE_MM: f64 = 10.0;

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
    /// Per confidence bin ([0, 0.1), …, [0.9, 1.0]): answered (frame, finger) pairs, those
    /// within [`RELIABLE_MM`] of the truth, and the sum of their confidences.
    pub reliability: [Bin; 10],
    /// The tip errors over [`GROSS_MM`], by cause ([`Cause`]).
    pub causes: [CauseTally; Cause::COUNT],
}

/// Why a reported tip was more than [`GROSS_MM`] off: the frame's class, decided from the
/// tracker's own evidence (its state, the age of the prediction) against the truth (the point's
/// true label, the true tip's motion in the hand frame since the marker was last measured).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    /// Measured from a point of the other hand.
    TwoHandContest,
    /// Measured from a point of another finger (or slot) of its own hand.
    WrongAssignment,
    /// Measured from its own marker(s), the inverse kinematics placing the tip badly (a thumb
    /// with one marker measured among them).
    MeasuredPlacedBadly,
    /// Predicted while the finger moved more than [`GROSS_MM`] since its marker was last
    /// measured and the prediction followed less than half of that: a prediction lagging a real
    /// acceleration.
    FastMotionOnset,
    /// Predicted during a gap otherwise: the prediction itself went astray.
    PredictionDuringGap,
}

impl Cause {
    pub const COUNT: usize = 5;
    pub const ALL: [Cause; Cause::COUNT] = [Cause::TwoHandContest, Cause::WrongAssignment, Cause::MeasuredPlacedBadly, Cause::FastMotionOnset, Cause::PredictionDuringGap];

    pub fn name(self) -> &'static str {
        match self {
            Cause::TwoHandContest => "two-hand contest (a point of the other hand)",
            Cause::WrongAssignment => "wrong assignment (another finger's point)",
            Cause::MeasuredPlacedBadly => "measured marker placed badly by the IK",
            Cause::FastMotionOnset => "onset of fast motion (prediction lagging)",
            Cause::PredictionDuringGap => "prediction during a gap (astray otherwise)",
        }
    }
}

/// The gross errors of one [`Cause`]: how many, the confidence they were reported at, the age of
/// the prediction, and how far the true tip had moved (hand frame) since the marker was last measured.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CauseTally {
    pub count: usize,
    pub above_0_3: usize,
    pub confidence_sum: f64,
    pub confidence_max: f64,
    pub age_sum_s: f64,
    pub truth_moved_sum_mm: f64,
    pub error_sum_mm: f64,
    /// Of them, the thumb's.
    pub thumb: usize,
}

impl CauseTally {
    fn add(&mut self, confidence: f64, age_s: f64, truth_moved_mm: f64, error_mm: f64, thumb: bool) {
        self.count += 1;
        self.above_0_3 += usize::from(confidence > 0.3);
        self.confidence_sum += confidence;
        self.confidence_max = self.confidence_max.max(confidence);
        self.age_sum_s += age_s;
        self.truth_moved_sum_mm += truth_moved_mm;
        self.error_sum_mm += error_mm;
        self.thumb += usize::from(thumb);
    }

    pub fn merge(&mut self, o: &CauseTally) {
        self.count += o.count;
        self.above_0_3 += o.above_0_3;
        self.confidence_sum += o.confidence_sum;
        self.confidence_max = self.confidence_max.max(o.confidence_max);
        self.age_sum_s += o.age_sum_s;
        self.truth_moved_sum_mm += o.truth_moved_sum_mm;
        self.error_sum_mm += o.error_sum_mm;
        self.thumb += o.thumb;
    }
}

/// One bin of a reliability table: reports, those within [`RELIABLE_MM`], the sum of their confidences.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Bin {
    pub reports: usize,
    pub within: usize,
    pub confidence_sum: f64,
}

impl Bin {
    pub fn add(&mut self, confidence: f64, within: bool) {
        self.reports += 1;
        self.within += usize::from(within);
        self.confidence_sum += confidence;
    }

    pub fn merge(&mut self, o: &Bin) {
        self.reports += o.reports;
        self.within += o.within;
        self.confidence_sum += o.confidence_sum;
    }

    /// The share of reports within [`RELIABLE_MM`].
    pub fn observed(&self) -> f64 {
        self.within as f64 / self.reports as f64
    }

    /// The mean reported confidence.
    pub fn mean_confidence(&self) -> f64 {
        self.confidence_sum / self.reports as f64
    }

    /// Whether the share within [`RELIABLE_MM`] matches the mean confidence: within
    /// [`CALIBRATION_TOLERANCE`] plus three binomial standard errors of that confidence at the
    /// bin's count (true for an empty bin).
    pub fn calibrated(&self) -> bool {
        if self.reports == 0 {
            return true;
        }
        let c = self.mean_confidence();
        (self.observed() - c).abs() <= CALIBRATION_TOLERANCE + 3.0 * (c * (1.0 - c) / self.reports as f64).sqrt()
    }
}

/// How far a bin's share within [`RELIABLE_MM`] may be from its mean confidence beyond three
/// binomial standard errors (the model's tolerance).
pub const CALIBRATION_TOLERANCE: f64 = 0.05;

/// The reliability bin of a confidence: [0, 0.1) → 0, …, [0.9, 1] → 9.
pub fn bin_of(confidence: f64) -> usize {
    ((confidence * 10.0).floor().max(0.0) as usize).min(9)
}

/// The reliability bins of rows, summed.
pub fn reliability_of(rows: &[Row]) -> [Bin; 10] {
    let mut bins = [Bin::default(); 10];
    for r in rows {
        for (b, x) in bins.iter_mut().zip(&r.recorded.reliability) {
            b.merge(x);
        }
    }
    bins
}

/// Tracks a session with the tracker's defaults at the session's nominal rate and judges it.
pub fn track_and_judge(s: &MotionSession) -> Result<Judged, String> {
    judge_tracking(&s.device_toml, &s.profile, s.rate_hz, &s.tracking, &s.labels, &s.truth)
}

/// Tracks `tracking` (true point labels `labels`, truth `truth`, one per frame) with the tracker's
/// defaults at `rate_hz` and judges it.
pub fn judge_tracking(device_toml: &str, profile: &Profile, rate_hz: f64, tracking: &[Frame], labels: &[Vec<PointLabel>], truth: &[FrameResult]) -> Result<Judged, String> {
    let device = DeviceConfig::from_toml_str(device_toml).map_err(|e| format!("device file: {e}"))?;
    let settings = TrackerSettings { frame_rate_hz: rate_hz, ..TrackerSettings::default() };
    let mut tracker = Tracker::new(&device, profile, settings).map_err(|e| e.to_string())?;
    let mut out = tracker.new_result();
    let mut j = Judged { frames: tracking.len(), ..Judged::default() };
    let (mut sq, mut n_long) = (0.0, 0usize);
    let mut history = TruthHistory::default();
    for ((frame, labels), truth) in tracking.iter().zip(labels).zip(truth) {
        tracker.process(frame, &mut out);
        for a in tracker.assignments() {
            if labels.get(a.point).and_then(|l| l.hand()).is_some_and(|h| h != a.hand) {
                j.cross_hand += 1;
            }
        }
        history.push(truth);
        judge_frame(truth, &out, &mut j, &mut sq, &mut n_long, &|hand, finger, error_mm, confidence, tally: &mut [CauseTally; Cause::COUNT]| {
            let hi = out.hands.iter().position(|h| h.id == hand).unwrap_or(usize::MAX);
            let evidence = tracker.confidence_evidence(hi, finger).unwrap_or_default();
            let state = out.hands.get(hi).and_then(|h| h.fingers.iter().find(|f| f.finger == finger)).map(|f| f.state);
            let age = if state == Some(FingerState::Measured) { 0.0 } else { evidence.age_s };
            let now = truth.ts.unwrap_or(0.0);
            let moved = history.moved_since(hand, finger, now - age).unwrap_or(0.0);
            let taken: Vec<(MarkerSite, Option<PointLabel>)> =
                tracker.assignments().iter().filter(|a| a.hand == hi && a.marker.finger() == finger).map(|a| (a.marker, labels.get(a.point).copied())).collect();
            let cause = cause_of(state == Some(FingerState::Measured), hi, &taken, moved, evidence.extrapolation_mm);
            tally[cause as usize].add(confidence, age, moved, error_mm, finger == Finger::Thumb);
        });
    }
    j.ghosts = tracker.stats().ghosts;
    j.long_tip_rms_mm = if n_long > 0 { (sq / n_long as f64).sqrt() } else { f64::NAN };
    Ok(j)
}

/// The cause of a tip error over [`GROSS_MM`] of a finger of hand `hand` (device index):
/// `measured` its state, `taken` the markers of the finger that took a point in the frame with
/// the point's true label, `moved_mm` how far the true tip moved in the hand frame since the
/// marker was last measured, `extrapolation_mm` how far the prediction carried it.
pub fn cause_of(measured: bool, hand: usize, taken: &[(MarkerSite, Option<PointLabel>)], moved_mm: f64, extrapolation_mm: f64) -> Cause {
    if measured {
        let mut cause = Cause::MeasuredPlacedBadly;
        for (marker, label) in taken {
            match *label {
                Some(PointLabel::Marker { hand: h, name }) if h == hand && name == *marker => {}
                Some(PointLabel::Marker { hand: h, .. }) if h != hand => return Cause::TwoHandContest,
                _ => cause = Cause::WrongAssignment,
            }
        }
        cause
    } else if moved_mm > GROSS_MM && extrapolation_mm < 0.5 * moved_mm {
        Cause::FastMotionOnset
    } else {
        Cause::PredictionDuringGap
    }
}

/// The true tips of one frame in their hands' frames: (hand id, finger, tip).
type TruthTips = Vec<(u32, Finger, glam::DVec3)>;

/// The true tips in their hand's frame over the last second, with their times.
#[derive(Default)]
struct TruthHistory {
    frames: std::collections::VecDeque<(f64, TruthTips)>,
}

impl TruthHistory {
    fn push(&mut self, truth: &FrameResult) {
        let Some(t) = truth.ts else { return };
        let tips = truth
            .hands
            .iter()
            .flat_map(|h| h.fingers.iter().filter(|f| f.has_joints).map(move |f| (h.id, f.finger, h.hand_pose.inverse_transform_point(f.joints[3]))))
            .collect();
        self.frames.push_back((t, tips));
        while self.frames.front().is_some_and(|(t0, _)| t - t0 > 1.0) {
            self.frames.pop_front();
        }
    }

    /// How far (mm) the true tip moved in the hand frame from the last frame at or before `since` to now.
    fn moved_since(&self, hand: u32, finger: Finger, since: f64) -> Option<f64> {
        let tip = |tips: &TruthTips| tips.iter().find(|(h, f, _)| *h == hand && *f == finger).map(|x| x.2);
        let now = tip(&self.frames.back()?.1)?;
        let then = self.frames.iter().rev().find(|(t, _)| *t <= since + 1e-6).and_then(|(_, tips)| tip(tips))?;
        Some((now - then).length())
    }
}

type ClassifyGross<'a> = dyn Fn(u32, Finger, f64, f64, &mut [CauseTally; Cause::COUNT]) + 'a;

fn judge_frame(truth: &FrameResult, result: &FrameResult, j: &mut Judged, sq: &mut f64, n_long: &mut usize, classify: &ClassifyGross) {
    for th in &truth.hands {
        let rh = result.hands.iter().find(|h| h.id == th.id && h.tracked);
        for tf in th.fingers.iter().filter(|f| f.has_joints) {
            j.truth_fingers += 1;
            let Some(rf) = rh.and_then(|h| h.fingers.iter().find(|f| f.finger == tf.finger)).filter(|f| f.has_joints) else {
                j.no_joints += 1;
                continue;
            };
            let e = (rf.joints[3] - tf.joints[3]).length();
            j.reliability[bin_of(rf.confidence)].add(rf.confidence, e <= RELIABLE_MM);
            if e > GROSS_MM {
                j.gross += 1;
                j.gross_max_confidence = j.gross_max_confidence.max(rf.confidence);
                if rf.confidence > 0.3 {
                    j.gross_above_0_3 += 1;
                }
                classify(th.id, tf.finger, e, rf.confidence, &mut j.causes);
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

/// A dropout of the whole stream of a simulation: removes the tracking datagrams whose truth time
/// lies in [`start_s`, `start_s + duration_s`) ([`dropout_frames`]), with their truth, labels
/// and target poses; returns how many (also added to the fault log's `datagrams_lost`).
pub fn drop_out(sim: &mut fingertrack_sim::Simulation, start_s: f64, duration_s: f64) -> usize {
    let keep = dropout_frames(&sim.truth, start_s, duration_s);
    let removed = keep.iter().filter(|k| !**k).count();
    let offset = sim.target_truth.len().saturating_sub(sim.tracking.len());
    retain_frames(&mut sim.tracking, &keep, 0);
    retain_frames(&mut sim.truth, &keep, 0);
    retain_frames(&mut sim.tracking_labels, &keep, 0);
    retain_frames(&mut sim.target_truth, &keep, offset);
    sim.fault_log.datagrams_lost += removed;
    removed
}

/// The routines of the realistic simulations at speed 2: fast fists and flicks.
pub const SIM_ROUTINES: [Routine; 2] = [Routine::Fist, Routine::Flick];

/// The dropouts (ms) injected into each realistic simulation during its fastest motion.
pub const DROPOUTS_MS: [f64; 3] = [20.0, 40.0, 80.0];

/// The seed of the realistic simulations of the evaluation (none of them used to fit anything).
pub const SIM_SEED: u64 = 1;

/// A realistic simulated session at speed 2 (`fingertrack simulate --seed SEED --hand realistic
/// --routine ROUTINE --speed 2 --duration 6`), under a schedule.
pub fn sim_scenario(routine: Routine, slots: Vec<Vec<MarkerSite>>, seed: u64) -> Scenario {
    Scenario { seed, hand: HandKind::from_name("realistic").unwrap_or(HandKind::Model), routine, speed: 2.0, tracking_s: 6.0, slots, ..Scenario::default() }
}

/// Gaps (frame intervals over 1.5 nominal ones) and the longest frame interval (s) of a tracking.
fn gaps_of(truth: &[FrameResult], rate_hz: f64) -> (usize, f64) {
    let dts: Vec<f64> = truth.windows(2).filter_map(|w| Some(w[1].ts? - w[0].ts?)).collect();
    (dts.iter().filter(|d| **d > 1.5 / rate_hz).count(), dts.iter().copied().fold(0.0, f64::max))
}

/// One realistic simulation under one schedule: simulated, calibrated (the paper's motion) and
/// tracked as recorded (row "no dropout"), then tracked again with each dropout of
/// [`DROPOUTS_MS`] (the stream's datagrams removed, [`drop_out`]) starting half its length before
/// the frame of the fastest long-finger motion ([`fastest_finger_motion`]); each dropout row's
/// comparison run is the same session with no dropout.
pub fn run_sim(routine: Routine, schedule: (&'static str, Vec<Vec<MarkerSite>>), seed: u64) -> Result<Vec<Row>, String> {
    let scenario = sim_scenario(routine, schedule.1, seed);
    let sim = simulate(&scenario);
    let device = crate::pipeline::device_of(&sim)?;
    let (profile, _) = crate::pipeline::calibrate_sim(&sim, &device)?;
    let judge = |sim: &fingertrack_sim::Simulation| judge_tracking(&sim.device_toml, &profile, scenario.rate_hz, &sim.tracking, &sim.tracking_labels, &sim.truth);
    let clean = judge(&sim)?;
    let (fastest, _) = fastest_finger_motion(&sim.truth).ok_or("the simulation has no timed frames")?;
    let t_fast = sim.truth[fastest].ts.unwrap_or(0.0);
    let row = |name: String, sim: &fingertrack_sim::Simulation, recorded: Judged| {
        let (gaps, longest) = gaps_of(&sim.truth, scenario.rate_hz);
        Row { take: name, schedule: schedule.0, hands: 1, rate_hz: scenario.rate_hz, gaps, longest_interval_ms: longest * 1e3, recorded, gap_free: clean }
    };
    let mut rows = vec![row(format!("realistic {routine} ×2, seed {seed}, no dropout"), &sim, clean)];
    for ms in DROPOUTS_MS {
        let mut dropped = sim.clone();
        drop_out(&mut dropped, t_fast - 0.5e-3 * ms, 1e-3 * ms);
        let judged = judge(&dropped)?;
        rows.push(row(format!("realistic {routine} ×2, seed {seed}, {ms:.0} ms dropout"), &dropped, judged));
    }
    Ok(rows)
}

/// Every realistic simulation ([`SIM_ROUTINES`]) under every schedule, with and without each
/// dropout; `progress` is called after each simulation.
pub fn run_sims(seed: u64, progress: &mut dyn FnMut()) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for routine in SIM_ROUTINES {
        for schedule in schedules() {
            rows.extend(run_sim(routine, schedule, seed)?);
            progress();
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
    s.push_str(&causes_table(rows));
    s.push_str(&reliability_table(&reliability_of(rows)));
    s
}

/// The tip errors over [`GROSS_MM`] of rows by cause ([`Cause`]), with the confidence they were
/// reported at, the mean age of the prediction and how far the true tip had moved since the
/// marker was last measured.
pub fn causes_table(rows: &[Row]) -> String {
    let mut s = format!(
        "\nTip errors > {GROSS_MM} mm by cause (all rows): the confidence they were reported at, the age of the prediction, how far the true tip moved in the hand frame since its marker was last measured.\n\n| cause | tips > 25 mm | of them thumb | at confidence > 0.3 | mean / max confidence | mean age ms | mean true motion since measured mm | mean error mm |\n|---|---|---|---|---|---|---|---|\n"
    );
    for c in Cause::ALL {
        let mut t = CauseTally::default();
        for r in rows {
            t.merge(&r.recorded.causes[c as usize]);
        }
        let n = t.count.max(1) as f64;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.2} / {:.2} | {:.0} | {:.0} | {:.0} |",
            c.name(),
            t.count,
            t.thumb,
            t.above_0_3,
            t.confidence_sum / n,
            t.confidence_max,
            1e3 * t.age_sum_s / n,
            t.truth_moved_sum_mm / n,
            t.error_sum_mm / n
        );
    }
    s
}

/// The reliability table of confidence bins: reports per bin, their mean confidence, the share
/// within [`RELIABLE_MM`], and whether the two match ([`Bin::calibrated`]).
pub fn reliability_table(bins: &[Bin; 10]) -> String {
    let mut s = format!(
        "\nReliability of the reported confidence (all rows, every answered finger and frame): share of tips within {RELIABLE_MM} mm per confidence bin, against the bin's mean confidence (calibrated: within {CALIBRATION_TOLERANCE} + 3 binomial standard errors).\n\n| confidence | reports | mean confidence | within {RELIABLE_MM} mm | calibrated |\n|---|---|---|---|---|\n"
    );
    for (k, b) in bins.iter().enumerate() {
        let (mean, share) = if b.reports > 0 { (format!("{:.3}", b.mean_confidence()), format!("{:.1} %", 100.0 * b.observed())) } else { ("–".into(), "–".into()) };
        let _ = writeln!(s, "| {:.1}–{:.1} | {} | {mean} | {share} | {} |", k as f64 / 10.0, (k + 1) as f64 / 10.0, b.reports, if b.calibrated() { "yes" } else { "**no**" });
    }
    s
}

/// One (frame, finger) report for fitting the confidence model: its evidence and its tip's
/// distance (mm) from the truth.
pub type Sample = (ConfidenceEvidence, f64);

/// Tracks a simulation and collects a [`Sample`] for every finger reported measured or predicted.
pub fn confidence_samples(sim: &fingertrack_sim::Simulation, profile: &Profile, rate_hz: f64, out: &mut Vec<Sample>) -> Result<(), String> {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).map_err(|e| format!("device file: {e}"))?;
    let settings = TrackerSettings { frame_rate_hz: rate_hz, ..TrackerSettings::default() };
    let mut tracker = Tracker::new(&device, profile, settings).map_err(|e| e.to_string())?;
    let mut result = tracker.new_result();
    for (frame, truth) in sim.tracking.iter().zip(&sim.truth) {
        tracker.process(frame, &mut result);
        for (hi, rh) in result.hands.iter().enumerate().filter(|(_, h)| h.tracked) {
            let Some(th) = truth.hands.iter().find(|h| h.id == rh.id) else { continue };
            for rf in rh.fingers.iter().filter(|f| f.has_joints && f.state != FingerState::Lost) {
                let (Some(tf), Some(e)) = (th.fingers.iter().find(|f| f.finger == rf.finger && f.has_joints), tracker.confidence_evidence(hi, rf.finger)) else { continue };
                out.push((e, (rf.joints[3] - tf.joints[3]).length()));
            }
        }
    }
    Ok(())
}

/// The training sessions of the confidence model: realistic hands, seeds 101–103, routines fist,
/// flick, mixed and free at speeds 1 and 2, the three schedules, each as recorded and with a
/// 40 ms dropout during its fastest motion. None of them is a session of the evaluation.
pub fn training_samples(progress: &mut dyn FnMut()) -> Result<Vec<Sample>, String> {
    samples_of(&[101, 102, 103], &[Routine::Fist, Routine::Flick, Routine::Mixed, Routine::Free], &[1.0, 2.0], &[0.0, 40.0], progress)
}

/// Samples of realistic sessions ([`sim_scenario`] at each seed, routine and speed, under the
/// three schedules), each tracked as recorded (dropout 0) or with each dropout (ms) starting
/// half its length before its fastest motion; `progress` after each session.
pub fn samples_of(seeds: &[u64], routines: &[Routine], speeds: &[f64], dropouts_ms: &[f64], progress: &mut dyn FnMut()) -> Result<Vec<Sample>, String> {
    let mut out = Vec::new();
    for &seed in seeds {
        for &routine in routines {
            for &speed in speeds {
                for schedule in schedules() {
                    let scenario = Scenario { speed, ..sim_scenario(routine, schedule.1, seed) };
                    let sim = simulate(&scenario);
                    let device = crate::pipeline::device_of(&sim)?;
                    let (profile, _) = crate::pipeline::calibrate_sim(&sim, &device)?;
                    let (fastest, _) = fastest_finger_motion(&sim.truth).ok_or("the simulation has no timed frames")?;
                    let t = sim.truth[fastest].ts.unwrap_or(0.0);
                    for &ms in dropouts_ms {
                        if ms > 0.0 {
                            let mut dropped = sim.clone();
                            drop_out(&mut dropped, t - 0.5e-3 * ms, 1e-3 * ms);
                            confidence_samples(&dropped, &profile, scenario.rate_hz, &mut out)?;
                        } else {
                            confidence_samples(&sim, &profile, scenario.rate_hz, &mut out)?;
                        }
                    }
                    progress();
                }
            }
        }
    }
    Ok(out)
}

/// Maximum-likelihood weights of the logistic model P(within) = 1 / (1 + exp(−w · terms)) by
/// Newton's method (iteratively reweighted least squares), with a ridge of 1 on every weight but
/// the constant's (a Gaussian prior of SD 1 on the logit scale, so that a term seen rarely or
/// always with one outcome gets a finite weight).
pub fn fit_confidence(samples: &[Sample]) -> [f64; CONFIDENCE_TERMS] {
    const N: usize = CONFIDENCE_TERMS;
    let mut w = [0.0; N];
    for _ in 0..50 {
        let mut g = [0.0; N];
        let mut h = [[0.0; N]; N];
        for (e, error_mm) in samples {
            let y = *error_mm <= RELIABLE_MM;
            let x = e.terms();
            let z: f64 = x.iter().zip(&w).map(|(a, b)| a * b).sum();
            let p = 1.0 / (1.0 + (-z).exp());
            let r = if y { 1.0 } else { 0.0 } - p;
            let v = (p * (1.0 - p)).max(1e-12);
            for i in 0..N {
                g[i] += r * x[i];
                for k in 0..N {
                    h[i][k] += v * x[i] * x[k];
                }
            }
        }
        for i in 1..N {
            h[i][i] += 1.0;
            g[i] -= w[i];
        }
        h[0][0] += 1e-9;
        let step = solve_linear(h, g);
        let mut largest: f64 = 0.0;
        for i in 0..N {
            w[i] += step[i];
            largest = largest.max(step[i].abs());
        }
        if largest < 1e-9 {
            break;
        }
    }
    w
}

/// Solves `a x = b` by Gaussian elimination with partial pivoting (a symmetric positive definite `a`).
fn solve_linear<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> [f64; N] {
    for c in 0..N {
        let p = (c..N).max_by(|&i, &k| a[i][c].abs().total_cmp(&a[k][c].abs())).unwrap_or(c);
        a.swap(c, p);
        b.swap(c, p);
        if a[c][c].abs() < 1e-300 {
            continue;
        }
        let (pivot, pb) = (a[c], b[c]);
        for (row, br) in a.iter_mut().zip(b.iter_mut()).skip(c + 1) {
            let f = row[c] / pivot[c];
            for (x, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                *x -= f * p;
            }
            *br -= f * pb;
        }
    }
    let mut x = [0.0; N];
    for c in (0..N).rev() {
        let s: f64 = (c + 1..N).map(|k| a[c][k] * x[k]).sum();
        x[c] = if a[c][c].abs() < 1e-300 { 0.0 } else { (b[c] - s) / a[c][c] };
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples drawn from a known logistic model (every term varied, by deterministic
    /// low-discrepancy sequences) give back its probabilities (mean difference under 0.01, largest
    /// under 0.08, at the extremes of the terms), and the
    /// weights of the well-scaled terms within 25 % (the ridge pulls a term of small values, such
    /// as the age in seconds, toward 0).
    #[test]
    fn the_confidence_fit_recovers_the_weights_of_a_known_logistic_model() {
        let truth: [f64; CONFIDENCE_TERMS] = [3.0, 2.0, -1.0, -8.0, -0.3, -1.5, 0.5, -1.5, 1.0, -0.5];
        let frac = |k: usize, a: f64| (k as f64 * a) % 1.0;
        let mut samples = Vec::new();
        let mut u = 0.5f64;
        for k in 0..60_000 {
            let e = ConfidenceEvidence {
                measured: k % 4 == 0,
                expected_error_mm: 2.0 + 40.0 * frac(k, 0.618_034),
                age_s: if k % 4 == 0 { 0.0 } else { 0.005 + 0.15 * frac(k, 0.414_214) },
                extrapolation_mm: if k % 4 == 0 { 0.0 } else { 50.0 * frac(k, 0.732_051) },
                missed_near: k % 7 == 1,
                one_thumb_marker: k % 5 == 2,
                beyond_tight_gate: k % 4 == 0 && k % 3 == 0,
                ..ConfidenceEvidence::default()
            };
            let z: f64 = e.terms().iter().zip(&truth).map(|(t, w)| t * w).sum();
            let p = 1.0 / (1.0 + (-z).exp());
            u = (u + 0.754_877_666) % 1.0;
            samples.push((e, if u < p { 0.0 } else { 20.0 }));
        }
        let w = fit_confidence(&samples);
        for (k, want) in truth.iter().enumerate().filter(|(k, _)| *k != 3) {
            assert!((w[k] - want).abs() < 0.25 * want.abs().max(1.0), "weight {k}: {} against {want}", w[k]);
        }
        let diffs: Vec<f64> = samples.iter().map(|(e, _)| (e.confidence_with(&w) - e.confidence_with(&truth)).abs()).collect();
        let (mean, worst) = (diffs.iter().sum::<f64>() / diffs.len() as f64, diffs.iter().copied().fold(0.0, f64::max));
        assert!(mean < 0.01 && worst < 0.08, "probability difference: mean {mean}, largest {worst}");
    }

    /// A 40 ms dropout at 120 Hz removes the datagrams of its 40 ms (4 or 5 of them, by where the
    /// frame times fall), with their truth, labels and target poses, and leaves one gap of
    /// (removed + 1) frame intervals.
    #[test]
    fn a_dropout_removes_the_datagrams_of_its_interval() {
        let s = Scenario { tracking_s: 1.0, calibration_s: 2.0, routine: Routine::Flick, speed: 2.0, ..Scenario::default() };
        let mut sim = simulate(&s);
        let (i, speed) = fastest_finger_motion(&sim.truth).unwrap();
        assert!(speed > 100.0, "a flick at speed 2 moves its tips fast ({speed:.0} mm/s)");
        let t = sim.truth[i].ts.unwrap();
        let (n, targets) = (sim.tracking.len(), sim.target_truth.len());
        let removed = drop_out(&mut sim, t - 0.02, 0.04);
        assert!((4..=5).contains(&removed), "{removed}");
        assert_eq!((sim.tracking.len(), sim.truth.len(), sim.tracking_labels.len(), sim.target_truth.len()), (n - removed, n - removed, n - removed, targets - removed));
        assert!(sim.tracking.iter().zip(&sim.truth).all(|(f, r)| f.number == r.frame), "frames and truth stay one-to-one");
        let longest = sim.truth.windows(2).map(|w| w[1].ts.unwrap() - w[0].ts.unwrap()).fold(0.0, f64::max);
        assert!((longest - (removed + 1) as f64 / 120.0).abs() < 1e-6, "{longest}");
        assert!(sim.truth.iter().all(|f| !(f.ts.unwrap() >= t - 0.02 && f.ts.unwrap() < t + 0.02)));
    }

    /// A measured finger's gross error is a two-hand contest when one of its points is the other
    /// hand's, a wrong assignment when another finger's (or a ghost), else the inverse
    /// kinematics'; a predicted one's is the onset of fast motion when the true tip moved more
    /// than 25 mm since measured and the prediction carried it less than half as far.
    #[test]
    fn a_gross_error_is_given_its_cause() {
        use MarkerSite::*;
        let own = [(Ring, Some(PointLabel::Marker { hand: 1, name: Ring }))];
        assert_eq!(cause_of(true, 1, &own, 0.0, 0.0), Cause::MeasuredPlacedBadly);
        assert_eq!(cause_of(true, 1, &[(Ring, Some(PointLabel::Marker { hand: 0, name: Ring }))], 0.0, 0.0), Cause::TwoHandContest);
        assert_eq!(cause_of(true, 1, &[(Ring, Some(PointLabel::Marker { hand: 1, name: Little }))], 0.0, 0.0), Cause::WrongAssignment);
        assert_eq!(cause_of(true, 1, &[(Ring, Some(PointLabel::Ghost))], 0.0, 0.0), Cause::WrongAssignment);
        assert_eq!(cause_of(false, 1, &[], 40.0, 19.0), Cause::FastMotionOnset);
        assert_eq!(cause_of(false, 1, &[], 40.0, 21.0), Cause::PredictionDuringGap);
        assert_eq!(cause_of(false, 1, &[], 20.0, 0.0), Cause::PredictionDuringGap);
    }

    /// The true tip's motion is taken in the hand frame: a tip carried by the hand (both moved
    /// 30 mm along x) has not moved; one that moved 3-4-0 mm against a still hand moved 5 mm,
    /// counted from the last frame at or before the time asked.
    #[test]
    fn the_true_motion_since_measured_is_in_the_hand_frame() {
        use fingertrack_core::rigid::RigidTransform;
        let frame = |t: f64, hand_x: f64, tip: glam::DVec3| {
            let mut f = FrameResult { frame: 0, ts: Some(t), hands: vec![fingertrack_core::output::HandResult {
                name: "r".into(),
                side: fingertrack_core::Side::Right,
                id: 0,
                tracked: true,
                hand_pose: RigidTransform { translation: glam::DVec3::new(hand_x, 0.0, 0.0), ..RigidTransform::IDENTITY },
                angles_zero: fingertrack_core::output::AnglesZero::FlatHand,
                fingers: vec![fingertrack_core::output::FingerResult::empty(Finger::Index)],
            }] };
            f.hands[0].fingers[0].has_joints = true;
            f.hands[0].fingers[0].joints[3] = tip;
            f
        };
        let mut h = TruthHistory::default();
        h.push(&frame(0.0, 0.0, glam::DVec3::new(100.0, 0.0, 0.0)));
        h.push(&frame(0.01, 30.0, glam::DVec3::new(130.0, 0.0, 0.0)));
        assert!(h.moved_since(0, Finger::Index, 0.0).unwrap() < 1e-9);
        h.push(&frame(0.02, 30.0, glam::DVec3::new(133.0, 4.0, 0.0)));
        assert!((h.moved_since(0, Finger::Index, 0.015).unwrap() - 5.0).abs() < 1e-9);
        assert!((h.moved_since(0, Finger::Index, 0.0).unwrap() - 5.0).abs() < 1e-9);
        assert_eq!(h.moved_since(0, Finger::Middle, 0.0), None);
    }

    /// A bin is calibrated when its share is its mean confidence within 0.05 + 3 standard errors:
    /// 100 reports at 0.8 allow 0.05 + 3 · 0.04 = 0.17.
    #[test]
    fn a_bin_is_calibrated_within_the_tolerance_and_three_standard_errors() {
        let bin = |within: usize| {
            let mut b = Bin::default();
            for k in 0..100 {
                b.add(0.8, k < within);
            }
            b
        };
        assert!(bin(80).calibrated() && bin(96).calibrated() && bin(64).calibrated());
        assert!(!bin(98).calibrated() && !bin(62).calibrated());
    }
}
