//! The confidence of a solved finger: the probability that its tip lies within 10 mm of the truth, from the evidence the tracker has.

use super::model::HandState;
use super::settings::{CONFIDENCE_RADIUS_MM, SURPRISE_MEMORY_S, SURPRISE_NOISE_MM, TrackerSettings};
use crate::anatomy::MarkerSite;
use crate::long_finger::LongFingerSolution;
use crate::thumb::ThumbSolution;
use glam::DVec3;

/// Confidence of a finger kept at its last estimate after its inverse kinematics failed.
pub(super) const AFTER_IK_FAILURE: f64 = 0.25;

/// How fast (mm/s) a hand's markers moved in ways their predictions did not foresee: each
/// measurement of a tracked marker gives its innovation (the distance from the prediction it was
/// gated and solved with, less [`SURPRISE_NOISE_MM`]) divided by the time it was predicted over.
/// Per marker the last such speed is kept; for the hand the largest, fading with
/// [`SURPRISE_MEMORY_S`]. A prediction's expected error is that speed times its age.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Surprise {
    marker: [f64; 6],
    hand: f64,
    time: f64,
    /// The evidence each finger's confidence was computed from when it was last solved.
    evidence: [ConfidenceEvidence; 5],
}

impl Surprise {
    /// A tracked marker measured `innovation_mm` from its prediction over `age_s`.
    pub(super) fn observe(&mut self, marker: MarkerSite, innovation_mm: f64, age_s: f64, now: f64) {
        if !(age_s > 0.0 && innovation_mm.is_finite()) {
            return;
        }
        let u = (innovation_mm - SURPRISE_NOISE_MM).max(0.0) / age_s;
        self.marker[marker.index()] = u;
        self.hand = self.hand_at(now).max(u);
        self.time = now;
    }

    fn hand_at(&self, now: f64) -> f64 {
        self.hand * (-(now - self.time).max(0.0) / SURPRISE_MEMORY_S).exp()
    }

    /// The unexplained speed (mm/s) a prediction of `marker` at `now` is judged by.
    pub(super) fn speed(&self, marker: MarkerSite, now: f64) -> f64 {
        self.marker[marker.index()].max(self.hand_at(now))
    }
}

/// Expected RMS error (mm) of a marker predicted over `age` s: the floor, the hand's unexplained
/// speed times the age, and `spread_mm` (how far the predictions it was blended from disagree).
pub(super) fn prediction_rms_mm(h: &HandState, marker: MarkerSite, age: f64, now: f64, spread_mm: f64, settings: &TrackerSettings) -> f64 {
    let floor = settings.prediction_floor_mm * 3f64.sqrt();
    let drift = h.surprise.speed(marker, now) * age;
    (floor * floor + drift * drift + spread_mm * spread_mm).sqrt()
}

/// What a solved finger's confidence is computed from: the evidence the tracker has in the frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ConfidenceEvidence {
    /// Every marker of the finger measured in this frame.
    pub measured: bool,
    /// Expected error (mm, RMS radius) of the predicted marker(s): the floor, the hand's
    /// unexplained speed times the age, the predictions' disagreement (0 when measured).
    pub expected_error_mm: f64,
    /// Time (s) since the finger's marker (the older of a thumb's two) was last measured.
    pub age_s: f64,
    /// How far (mm) the predicted marker(s) stand from their last measurement (the larger of a
    /// thumb's two; 0 when measured): the distance the prediction carried the finger.
    pub extrapolation_mm: f64,
    /// A predicted marker was lit, found no point, and an unclaimed point lay in its reach.
    pub missed_near: bool,
    /// The assignment of one of its markers was ambiguous (a swap about as plausible).
    pub ambiguous: bool,
    /// The solution met a model limit (beyond the fold, farther than the straight finger; a
    /// thumb's markers off their separation).
    pub at_limit: bool,
    /// A thumb with one of its two markers measured and the other predicted.
    pub one_thumb_marker: bool,
    /// A measured marker's point was taken beyond its tight statistical gate (the wide or the
    /// physiological gate).
    pub beyond_tight_gate: bool,
}

/// Number of terms of the confidence's logistic model ([`ConfidenceEvidence::terms`]).
pub const CONFIDENCE_TERMS: usize = 10;

/// Weights of the confidence's logistic model: confidence = 1 / (1 + exp(−w · terms)), the
/// terms of [`ConfidenceEvidence::terms`].
/// Why these values: fitted by maximum likelihood (ridge 1 on the logit scale) on our simulator's
/// realistic sessions (seeds 101–103, routines fist, flick, mixed and free at speeds 1 and 2,
/// three schedules, with and without a 40 ms dropout: 507 192 reports, every one of the tracker as
/// it is, predictions with an expected error above 43 mm reported `lost` and so not among them;
/// `cargo run --release -p fingertrack-eval --example fit_confidence`), never on the recorded
/// takes, which check it (docs/accuracy.md, "Confidence"). The weight of `missed_near` is 0: none
/// of the training reports (nor of the evaluation's simulations) had it, so the fit has nothing
/// to weigh it by (the ridge holds it at 0).
pub const CONFIDENCE_WEIGHTS: [f64; CONFIDENCE_TERMS] = [5.602, 1.235, -1.33, -1.745, -0.218, -6.231, 1.666, 0.0, 3.033, -0.59];

impl ConfidenceEvidence {
    /// The terms of the logistic model: 1; measured; when predicted, ln(expected error / 10 mm),
    /// the age (s), ln(age / 10 ms), ln(1 + extrapolation / 10 mm) and extrapolation / 10 mm;
    /// then missed near, one thumb marker, beyond the tight gate (1 or 0).
    pub fn terms(&self) -> [f64; CONFIDENCE_TERMS] {
        let predicted = if self.measured { 0.0 } else { 1.0 };
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        let ext = self.extrapolation_mm.max(0.0) / CONFIDENCE_RADIUS_MM;
        [
            1.0,
            b(self.measured),
            predicted * (self.expected_error_mm.max(1e-3) / CONFIDENCE_RADIUS_MM).ln(),
            predicted * self.age_s,
            predicted * (self.age_s.max(1e-3) / 0.01).ln(),
            predicted * ext.ln_1p(),
            predicted * ext,
            b(self.missed_near),
            b(self.one_thumb_marker),
            b(self.beyond_tight_gate),
        ]
    }

    /// The confidence: the probability that the tip lies within [`CONFIDENCE_RADIUS_MM`] of the
    /// truth, by the logistic model of [`CONFIDENCE_WEIGHTS`] ([`Self::confidence_with`]).
    pub fn confidence(&self) -> f64 {
        self.confidence_with(&CONFIDENCE_WEIGHTS)
    }

    /// The confidence by the logistic model of weights `w`. An ambiguous assignment and a solution
    /// at a model limit are kept in the evidence but not weighed: no training session had either,
    /// so the fit has nothing to weigh them by (docs/accuracy.md, "Confidence").
    pub fn confidence_with(&self, w: &[f64; CONFIDENCE_TERMS]) -> f64 {
        let z: f64 = self.terms().iter().zip(w).map(|(t, w)| t * w).sum();
        1.0 / (1.0 + (-z).exp())
    }
}

/// Confidence of a long finger whose tip marker is `age` s old (0: measured), `spread_mm` the
/// disagreement of the predictions it was blended from, `ambiguous` its assignment's.
#[allow(clippy::too_many_arguments)]
pub(super) fn long_finger_confidence(h: &mut HandState, marker: MarkerSite, age: f64, now: f64, spread_mm: f64, settings: &TrackerSettings, ambiguous: bool, s: &LongFingerSolution) -> f64 {
    let m = &h.markers[marker.index()];
    let e = ConfidenceEvidence {
        measured: age == 0.0,
        expected_error_mm: if age == 0.0 { 0.0 } else { prediction_rms_mm(h, marker, age, now, spread_mm, settings) },
        age_s: age,
        extrapolation_mm: if age == 0.0 { 0.0 } else { (s.pose.marker - m.last_seen).length() },
        missed_near: age > 0.0 && m.missed_near,
        ambiguous,
        at_limit: s.flags.beyond_fold || s.flags.beyond_straight && s.relative_distance > 1.05,
        one_thumb_marker: false,
        beyond_tight_gate: age == 0.0 && (m.wide_gated || m.reach_gated),
    };
    h.surprise.evidence[marker.finger().index()] = e;
    e.confidence()
}

/// Confidence of a thumb whose tip and nail markers are `tip_age` and `nail_age` s old.
pub(super) fn thumb_confidence(h: &mut HandState, tip_age: f64, nail_age: f64, now: f64, settings: &TrackerSettings, ambiguous: bool, s: &ThumbSolution) -> f64 {
    let (ti, ni) = (MarkerSite::ThumbTip.index(), MarkerSite::ThumbNail.index());
    // One marker measured: it pins the outer phalanx, the other only turns it.
    let fresh_factor = if tip_age == 0.0 || nail_age == 0.0 { 0.5 } else { 1.0 };
    let rms = |site: MarkerSite, age: f64| if age == 0.0 { 0.0 } else { fresh_factor * prediction_rms_mm(h, site, age, now, 0.0, settings) };
    let rms_mm = rms(MarkerSite::ThumbTip, tip_age).max(rms(MarkerSite::ThumbNail, nail_age));
    let (tm, nm) = (&h.markers[ti], &h.markers[ni]);
    let both = tip_age == 0.0 && nail_age == 0.0;
    let e = ConfidenceEvidence {
        measured: both,
        expected_error_mm: rms_mm,
        age_s: tip_age.max(nail_age),
        extrapolation_mm: {
            let off = |age: f64, p: DVec3, last: DVec3| if age == 0.0 { 0.0 } else { (p - last).length() };
            off(tip_age, s.pose.tip_marker, tm.last_seen).max(off(nail_age, s.pose.nail_marker, nm.last_seen))
        },
        missed_near: tm.missed_near && tip_age > 0.0 || nm.missed_near && nail_age > 0.0,
        ambiguous,
        at_limit: s.separation_error.abs() > 5.0 || s.flags.beyond_fold,
        one_thumb_marker: (tip_age == 0.0) != (nail_age == 0.0),
        beyond_tight_gate: tip_age == 0.0 && (tm.wide_gated || tm.reach_gated) || nail_age == 0.0 && (nm.wide_gated || nm.reach_gated),
    };
    h.surprise.evidence[crate::anatomy::Finger::Thumb.index()] = e;
    e.confidence()
}

impl super::Tracker {
    /// The evidence the confidence of finger `finger` of hand `hand` (device index) was computed
    /// from when it was last solved (in the last frame, for a finger reported `measured` or
    /// `predicted` in it). For fitting and checking the confidence model; None for a hand that
    /// does not exist.
    pub fn confidence_evidence(&self, hand: usize, finger: crate::anatomy::Finger) -> Option<ConfidenceEvidence> {
        self.state.hands.get(hand).map(|h| h.surprise.evidence[finger.index()])
    }
}
