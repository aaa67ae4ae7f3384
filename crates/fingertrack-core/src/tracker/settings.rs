//! Tracker settings, the tuned constants of identification and prediction, and run counters.

use crate::anatomy::Finger;
use crate::motion::{MotionSettings, OneEuroSettings};
use std::fmt;

/// Settings of the tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerSettings {
    /// Largest distance (mm) between a point and a marker's prediction for them to be matched.
    pub gate_mm: f64,
    /// Largest distance between a point and a marker's prediction in units of the prediction's
    /// uncertainty (σ, at least [`TrackerSettings::prediction_floor_mm`]).
    pub gate_sigma: f64,
    /// Smallest uncertainty (mm, 1 σ) given to a prediction: what the motion model cannot know.
    pub prediction_floor_mm: f64,
    /// Slack (mm) beyond a finger's straight reach for a point to still be that finger's marker.
    pub reach_slack_mm: f64,
    /// A finger not measured for longer than this (s) is `lost`.
    pub lost_after_s: f64,
    /// Frame rate (Hz) assumed for streams without `ts`/`ts2` (time from the frame counter).
    pub frame_rate_hz: f64,
    /// Trust the device's `slot_phase` strictly: never re-lock.
    pub strict_phase: bool,
    /// The marker motion model.
    pub motion: MotionSettings,
    /// Random acceleration density (mm²/s³) with which a thumb marker's prediction uncertainty,
    /// and so its identification gate, grows between measurements (the thumb swings about its
    /// base faster than the motion model assumes: fast pinches); the prediction itself is the
    /// motion model's. See [`THUMB_GATE_ACCELERATION_DENSITY`].
    pub thumb_gate_acceleration_density: f64,
    /// Random acceleration density (mm²/s³) of a long finger's *wide* gate: a tracked long-finger
    /// marker that took no point within its own gate may still take a point within this wider one
    /// when the point is uncontested (no other lit marker could take it), the only such point, and
    /// inside the finger's reach. See [`LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY`].
    pub long_finger_wide_gate_acceleration_density: f64,
    /// Finger tip speed (mm/s, in the hand frame) at which a tracked marker's physiological gate
    /// grows with the time since it was last measured: a marker that took no point may take one
    /// beyond its statistical gate but within this distance per second of its prediction (plus
    /// the floor's gate) and inside the finger's anatomical reach, when no other marker claims the
    /// point. See [`FINGER_SPEED_MM_S`].
    pub finger_speed_mm_s: f64,
    /// Optional smoothing of every marker before the inverse kinematics (off: raw).
    pub smoothing: Option<OneEuroSettings>,
    /// Between updates, hold each marker's last measurement instead of predicting its motion (the
    /// baseline the motion model is measured against).
    pub hold_last: bool,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        TrackerSettings {
            // Why 60: a hard cap above the 20–40 mm a fast finger moves between two of its six-slot
            // measurements, so that in practice the σ gate decides.
            gate_mm: 60.0,
            // Why 6: a correctly predicted point lies beyond 6 σ in 3-D with odds of about 10⁻⁷.
            gate_sigma: 6.0,
            // Why 3: marker noise (0.4 mm) plus the skin motion and acceleration the Kalman model
            // cannot see within a frame.
            prediction_floor_mm: 3.0,
            // Why 15: tip radius, marker offset and the calibrated lengths' error, with room.
            reach_slack_mm: 15.0,
            // Why 0.150: the longest gap of a six-slot schedule at 60 Hz (100 ms) plus one lost datagram.
            lost_after_s: 0.150,
            // Why 60: DTrack's default output rate.
            frame_rate_hz: 60.0,
            strict_phase: false,
            motion: MotionSettings::default(),
            thumb_gate_acceleration_density: THUMB_GATE_ACCELERATION_DENSITY,
            long_finger_wide_gate_acceleration_density: LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY,
            finger_speed_mm_s: FINGER_SPEED_MM_S,
            smoothing: None,
            hold_last: false,
        }
    }
}

/// Default of [`TrackerSettings::thumb_gate_acceleration_density`] (mm²/s³). With the motion
/// model's 10⁴ mm²/s³ a thumb tip marker predicted over the 100 ms between its measurements with
/// six time slots had σ ≈ 4 mm where fast pinches put it 20–40 mm off: the real point fell outside
/// the 6 σ gate, was dropped as a ghost and the thumb lost for a dozen frames. 10⁵ gives σ ≈ 7 mm
/// there (gate ≈ 40 mm); with passive markers (17 ms) the 3 mm floor still dominates. Only the
/// gate: a motion model with 10⁵ predicts slow thumbs worse (its velocity follows the noise).
pub const THUMB_GATE_ACCELERATION_DENSITY: f64 = 1.0e5;

/// Default of [`TrackerSettings::long_finger_wide_gate_acceleration_density`] (mm²/s³). With six
/// time slots a long finger's marker is measured every 100 ms at 60 Hz; a fist starting right
/// after its measurement puts it 25–40 mm off its prediction (σ ≈ 4–5 mm, gate ≈ 25–30 mm): the
/// real point was dropped as a ghost and the finger lost for about 20 frames. 10⁵ gives σ ≈ 6.7 mm
/// over 100 ms (gate ≈ 40 mm), more where the motion model and the synergy disagree. Only for a
/// point no other marker could take: where markers meet (a crossing, a fist with three slots),
/// every marker keeps its own tight gate.
pub const LONG_FINGER_WIDE_GATE_ACCELERATION_DENSITY: f64 = 1.0e5;


/// Default of [`TrackerSettings::finger_speed_mm_s`] (mm/s): the largest real tip speed in the
/// palm frame over the recorded Leap Motion takes (their README: median 36, p90 228, p99 811,
/// p99.9 2 555, max 5 751 mm/s), rounded up. Not tuned on a routine: the gate must hold every
/// real motion (at the p99.9 speed 268 real points of the takes were still dropped), and it is
/// bounded by the finger's reach, so a wide radius costs nothing where one finger alone can reach.
pub const FINGER_SPEED_MM_S: f64 = 5800.0;

/// A point taken in a physiological gate must be this many times nearer (squared distance
/// relative to each gate) to its marker than to any other open marker, and to its marker than
/// any other open point.
/// Why 4: twice as near in distance, so that only a clear winner takes a point no tight gate held.
pub(super) const REACH_CONTEST_MARGIN: f64 = 4.0;

/// Largest distance (mm) between a point and a marker's prediction moved by the hand's common
/// displacement for the two to be matched ([`super::TrackerState::take_by_common_shift`]).
/// Why 10: fingers moving together differ by a few mm in a frame; 10 mm is half a finger's width.
pub(super) const SHIFT_TOLERANCE_MM: f64 = 10.0;

/// Largest distance (mm) between a marker's displacement from its prediction and the mean
/// displacement of the markers of its kind (long fingers, thumb) it contested with, for a contest
/// to be matched by its layout
/// ([`super::TrackerState::take_in_order`]).
/// Why 30: on the recorded takes the markers of a contest differ from their mean displacement
/// by up to 30 mm (one at 43) while moving 20–100 mm; the simulator's adverse faults (passive,
/// realistic hand, seed 4) gave one contest of two wrong points at 33 mm, which the faults test
/// forbids (docs/method.md).
pub(super) const ORDER_SHIFT_TOLERANCE_MM: f64 = 30.0;

// Tuned constants. Each says in one line why it has its value.

/// Extra normalised cost of identifying a marker from the reach geometry rather than its track.
/// Why 9: a 3 σ miss of a live track still beats any reach-geometry guess, so tracks win ties.
pub(super) const PRIOR_PENALTY: f64 = 9.0;
/// Largest normalised reach-geometry cost (besides the penalty) for a marker without a track.
/// Why 16: 4 σ off the flexion plane (or the thumb's expected distance), beyond which no real finger lies.
pub(super) const PRIOR_GATE: f64 = 16.0;
/// Spread of a long-finger marker about its neutral flexion plane (mm).
/// Why 12: MCP abduction (±20° at ~90 mm reach, up to ~30 mm) read as a 2–3 σ excursion.
pub(super) const PLANE_SIGMA_MM: f64 = 12.0;
/// Spread of a thumb marker's distance from its expected distance to the CMC (mm).
/// Why 20: thumb flexion moves the CMC-to-marker distance by a few centimetres over its range.
pub(super) const THUMB_DISTANCE_SIGMA_MM: f64 = 20.0;
/// Spread of a thumb marker about the calibrated thumb plane (mm).
/// Why 25: opposition swings the thumb out of its circling plane more than a long finger leaves its own.
pub(super) const THUMB_PLANE_SIGMA_MM: f64 = 25.0;
/// Largest deviation (mm) of the thumb markers' distance from their separation.
/// Why 10: marker noise and skin motion stay within a few mm; 10 mm apart is another point.
pub(super) const THUMB_PAIR_TOLERANCE_MM: f64 = 10.0;
/// Swapped assignments within this normalised cost of the chosen one are ambiguous.
/// Why 1: one unit of d²/σ² is a 1 σ difference, which the data cannot tell apart.
pub(super) const AMBIGUITY_MARGIN: f64 = 1.0;
/// A track with fewer measurements than this is tentative: a point may still be given to it by
/// the reach geometry alone (restarting it), so that a wrong first guess — one finger's marker
/// reappearing before its neighbour's — is corrected when the neighbour's marker shows up.
/// Why 10: enough updates for a neighbour hidden at the first guess to show up, few enough to settle within a second.
pub(super) const CONFIRM_UPDATES: u32 = 10;
/// A thumb pair is looked for among points this close (mm) to the markers' separation.
/// Why 6: about twice the marker noise and skin motion of two markers on one phalanx.
pub(super) const THUMB_PAIR_FIND_MM: f64 = 6.0;
/// A thumb pair's labelling lies at most this far (degrees) outside the thumb's range of motion.
/// Why 20: calibrated ranges are a few degrees narrow; beyond 20° the pair is not a thumb.
pub(super) const THUMB_PAIR_IMPLAUSIBLE_DEG: f64 = 20.0;
/// A thumb marker row pays this extra for any other point than its own of the pair.
/// Why 4: a 2 σ penalty: the pair is strong evidence but a clearly better track still wins.
pub(super) const THUMB_PAIR_MISS: f64 = 4.0;
/// The swapped thumb labelling must be this much (degrees outside the range of motion) more
/// plausible to be taken.
/// Why 5: above the calibrated range's own uncertainty, so noise never flips the labels.
pub(super) const THUMB_LABEL_MARGIN_DEG: f64 = 5.0;
/// Cost of leaving a marker with a live track unassigned, above the gate's gate_sigma²: the same
/// for every tracked marker however uncertain its prediction (an uncertain marker must not claim
/// points more eagerly than a sharp one), with room for the spread and anatomy terms.
/// Why 8: the spread term (3·ln σ²/σ_floor²) and the weighted anatomy term stay below it in practice.
pub(super) const UNASSIGNED_EXTRA: f64 = 8.0;
/// Two unconfirmed long-finger markers whose points are out of side-by-side order by more than
/// this (mm) are swapped.
/// Why 3: above the marker noise, far below the ~19 mm between neighbouring fingers.
pub(super) const ORDER_MARGIN_MM: f64 = 3.0;
/// Measurements a new track needs before its finger is reported again.
/// Why 2: a single point (a reflection near a lost finger) never moves a finger.
pub(super) const ACQUIRE_UPDATES: u32 = 2;
/// Weight of the reach-geometry cost in the cost of a tracked marker.
/// Why 0.25: a tie-breaker that never outweighs a clear prediction (a crossing keeps its identities).
pub(super) const ANATOMY_WEIGHT: f64 = 0.25;
/// A time step beyond this (s), or backward, drops the tracks.
/// Why 10: far beyond any real gap in a stream; such a jump is a restarted tracker or a joined recording.
pub(super) const TIME_JUMP_S: f64 = 10.0;
/// A track younger than this (s) may be relabelled by the geometry.
/// Why 1: long enough for every slot of a schedule to light many times, short enough to never touch a settled track.
pub(super) const YOUNG_TRACK_S: f64 = 1.0;
/// Running-mean reach-geometry advantage of the swapped labelling that relabels a pair.
/// Why 2: twice the ambiguity margin, so a relabel needs a clear preference, not a tie.
pub(super) const RELABEL_EVIDENCE: f64 = 2.0;
/// Frames of evidence a relabel needs.
/// Why 8: a sustained vote over several frames, not one noisy frame.
pub(super) const RELABEL_FRAMES: u32 = 8;
/// The synergy prediction takes over from the motion model between these ages (s) of a long
/// finger's last measurement: fingers bend together, so over a long gap the other fingers'
/// bending since then says more than a velocity extrapolated from before the gap.
/// Why 0.04: below it (two frames at 60 Hz) the motion model's extrapolation is still better.
pub(super) const SYNERGY_FROM_S: f64 = 0.04;
/// Age (s) at which the synergy prediction is fully in.
/// Why 0.10: the gap of a six-slot schedule at 60 Hz, where straight extrapolation already fails on fists.
pub(super) const SYNERGY_FULL_S: f64 = 0.10;
/// Variance (per axis, mm²) added to a long-finger marker's gate per mm² of disagreement between
/// its motion model's and its synergy's prediction: where the two disagree the finger is moving in
/// a way its own history cannot tell (a fist closing fast), so the gate, centred on their blend,
/// widens to hold both.
/// Why 0.25: a 6 σ gate then spans 3× the disagreement, holding both predictions with margin.
pub(super) const GATE_DISAGREEMENT_WEIGHT: f64 = 0.25;
/// Starting values of the predictors' running mean squared errors (mm²: motion model, synergy).
/// Why [25, 12.5]: the synergy trusted twice as much over long gaps until the hand shows otherwise.
pub(super) const PREDICTION_MSE_PRIOR: [f64; 2] = [25.0, 12.5];
/// The weight of a new score in the predictors' running mean squared errors.
/// Why 0.05: a memory of about 20 reappearances, steady against single outliers.
pub(super) const PREDICTION_MSE_RATE: f64 = 0.05;

/// Confidence is the probability that the finger's tip lies within this distance (mm) of the truth.
/// Why 10: the distance the reliability table of docs/accuracy.md counts within.
pub(super) const CONFIDENCE_RADIUS_MM: f64 = 10.0;
/// Confidence of a prediction whose expected error is nil: what a measurement has and a
/// prediction, which can always have missed a sudden turn, has not.
/// Why 0.8: a prediction stays below a measurement however sure; the scale of the previous fixed 0.8.
pub(super) const PREDICTED_CONFIDENCE: f64 = 0.8;
/// Confidence of a thumb with one of its two markers measured and the other predicted perfectly.
/// Why 0.9: the measured marker pins the outer phalanx; only its turn about that marker is predicted.
pub(super) const ONE_THUMB_MARKER_CONFIDENCE: f64 = 0.9;
/// Largest confidence of a prediction whose marker was lit and found no point while an
/// unclaimed point lay in its physiological gate: the evidence says the prediction lost it.
/// Why 0.1: if the unclaimed point is its marker's, the prediction is off by more than its gate (≥ 18 mm).
pub(super) const MISSED_NEAR_CONFIDENCE: f64 = 0.1;
/// A predicted long finger whose expected RMS tip error (the one its confidence is computed
/// from) exceeds this (mm) is reported `lost` (no joints) until its marker is measured again; its
/// track goes on, for identification. (Not the thumb: with one of its markers measured its
/// prediction stays close while the hand's long fingers surprise theirs, and the expected error
/// follows the hand's surprise: in a simulated fast flick it withheld thumb predictions 0.6 mm
/// off.)
/// Why 43: a 3-D Gaussian error of this RMS radius lies within 25 mm (a gross error) with
/// probability 0.2: such a prediction is four times as likely to be grossly off as not.
pub(super) const UNREPORTED_PREDICTION_RMS_MM: f64 = 43.0;
/// Innovation (mm) a measurement may have from marker noise and the floor alone, not counted as
/// unexplained motion ([`super::confidence::Surprise`]).
/// Why 1: a few times the 0.25 mm per-axis marker noise of the simulator and of the recorded takes' conversion.
pub(super) const SURPRISE_NOISE_MM: f64 = 1.0;
/// Time (s) over which a hand's unexplained speed fades ([`super::confidence::Surprise`]).
/// Why 0.25: a fast gesture (a flick, a clap) lasts a few hundred ms; the evidence outlives it a little.
pub(super) const SURPRISE_MEMORY_S: f64 = 0.25;

/// Counters of a tracking run, for the end summary.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackStats {
    pub frames: u64,
    /// Frames in which a hand's target was missing, not tracked (quality < 0) or invalid, summed over hands.
    pub target_missing: u64,
    /// Targets whose rotation was not a rotation matrix (counted in `target_missing` too).
    pub target_invalid: u64,
    /// Marker observations given to a finger.
    pub identified: u64,
    /// Points that no lit marker took (reflections, other objects, unknown markers).
    pub ghosts: u64,
    /// Points with NaN or infinite coordinates (dropped).
    pub non_finite_points: u64,
    /// Points of frames in which no hand's target was usable (they cannot be identified).
    pub points_without_target: u64,
    /// Frames in which a finger's inverse kinematics failed (impossible geometry); the finger kept its last estimate.
    pub ik_failures: u64,
    /// Assigned markers whose nearest point went to another marker (a nearest-neighbour tracker would have swapped).
    pub swaps_avoided: u64,
    /// Marker pairs whose swapped assignment was about as plausible (confidence halved).
    pub ambiguous: u64,
    /// Thumb markers dropped because the pair's distance was impossible.
    pub thumb_pair_rejections: u64,
    /// Times the slot phase was re-locked from the data.
    pub phase_relocks: u64,
    /// Unconfirmed markers relabelled: pairs of young tracks swapped because the hand's geometry
    /// consistently preferred the other labelling, or put back into the fingers' side-by-side order.
    pub relabels: u64,
    /// Times the stream's time ran backward or jumped (all tracks dropped).
    pub time_resets: u64,
    /// Long-finger points taken within the wide gate (uncontested, beyond the marker's own gate:
    /// [`TrackerSettings::long_finger_wide_gate_acceleration_density`]).
    pub wide_gate: u64,
    /// Points taken within a marker's physiological gate (beyond its statistical gates, inside
    /// its finger's reach, won in the contest of what those gates left:
    /// [`TrackerSettings::finger_speed_mm_s`]).
    pub physiological_gate: u64,
    /// Points taken by the common displacement of a hand's markers that took no point
    /// (their points moved together beyond their gates).
    pub common_shift: u64,
    /// Per finger (interface order): frames measured, predicted, lost, summed over hands.
    pub measured: [u64; 5],
    pub predicted: [u64; 5],
    pub lost: [u64; 5],
    /// Warnings that the profile does not fit the stream ([`crate::fit_check`]).
    pub misfit_warnings: u64,
}

impl fmt::Display for TrackStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} frames; target missing {} (invalid {}); {} markers identified, {} ghost points, {} points without a target, {} non-finite points, {} IK failures",
            self.frames,
            self.target_missing,
            self.target_invalid,
            self.identified,
            self.ghosts,
            self.points_without_target,
            self.non_finite_points,
            self.ik_failures
        )?;
        writeln!(
            f,
            "identification: {} swaps avoided, {} ambiguous pairs, {} young tracks relabelled, {} thumb pairs rejected, {} long-finger points in the wide gate, {} in the physiological gate, {} by a common shift, {} phase re-locks, {} time resets",
            self.swaps_avoided, self.ambiguous, self.relabels, self.thumb_pair_rejections, self.wide_gate, self.physiological_gate, self.common_shift, self.phase_relocks, self.time_resets
        )?;
        write!(f, "  finger    measured  predicted       lost")?;
        for finger in Finger::ALL {
            let i = finger.index();
            if self.measured[i] + self.predicted[i] + self.lost[i] > 0 {
                write!(f, "\n  {:<8} {:>9} {:>10} {:>10}", finger.name(), self.measured[i], self.predicted[i], self.lost[i])?;
            }
        }
        if self.misfit_warnings > 0 {
            write!(
                f,
                "\nwarning: the profile did not fit this stream ({} warning(s) above). {}.",
                self.misfit_warnings,
                crate::fit_check::CAUSES
            )?;
        }
        Ok(())
    }
}

