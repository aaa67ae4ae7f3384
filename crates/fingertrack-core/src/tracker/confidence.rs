//! The confidence of a solved finger: the probability that its tip lies within 10 mm of the truth, from the evidence the tracker has.

use super::model::HandState;
use super::settings::{CONFIDENCE_RADIUS_MM, MISSED_NEAR_CONFIDENCE, ONE_THUMB_MARKER_CONFIDENCE, PREDICTED_CONFIDENCE, SURPRISE_MEMORY_S, SURPRISE_NOISE_MM, TrackerSettings};
use crate::anatomy::MarkerSite;
use crate::long_finger::LongFingerSolution;
use crate::thumb::ThumbSolution;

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

/// The error function (Abramowitz & Stegun 7.1.26, |error| < 1.5·10⁻⁷).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0 - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592) * t * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

/// Probability that a 3-D isotropic Gaussian error of RMS radius `rms_mm` lies within
/// [`super::settings::CONFIDENCE_RADIUS_MM`] (the Maxwell distribution's CDF).
pub(super) fn within_radius(rms_mm: f64) -> f64 {
    if !(rms_mm > 0.0) {
        return 1.0;
    }
    let x = CONFIDENCE_RADIUS_MM / (rms_mm / 3f64.sqrt());
    (erf(x / std::f64::consts::SQRT_2) - (2.0 / std::f64::consts::PI).sqrt() * x * (-0.5 * x * x).exp()).clamp(0.0, 1.0)
}

/// Expected RMS error (mm) of a marker predicted over `age` s: the floor, the hand's unexplained
/// speed times the age, and `spread_mm` (how far the predictions it was blended from disagree).
pub(super) fn prediction_rms_mm(h: &HandState, marker: MarkerSite, age: f64, now: f64, spread_mm: f64, settings: &TrackerSettings) -> f64 {
    let floor = settings.prediction_floor_mm * 3f64.sqrt();
    let drift = h.surprise.speed(marker, now) * age;
    (floor * floor + drift * drift + spread_mm * spread_mm).sqrt()
}

/// Confidence of a finger from its markers: 1 when all are measured; a prediction's is
/// [`PREDICTED_CONFIDENCE`] times the probability that it lies within
/// [`CONFIDENCE_RADIUS_MM`] by its expected error ([`prediction_rms_mm`]); a marker whose
/// prediction likely lost it (`missed_near`) at most [`MISSED_NEAR_CONFIDENCE`].
fn evidence_confidence(rms_mm: f64, missed_near: bool) -> f64 {
    let c = PREDICTED_CONFIDENCE * within_radius(rms_mm);
    if missed_near { c.min(MISSED_NEAR_CONFIDENCE) } else { c }
}

/// Confidence of a long finger whose tip marker is `age` s old (0: measured), `spread_mm` the
/// disagreement of the predictions it was blended from, `ambiguous` its assignment's.
#[allow(clippy::too_many_arguments)]
pub(super) fn long_finger_confidence(h: &HandState, marker: MarkerSite, age: f64, now: f64, spread_mm: f64, settings: &TrackerSettings, ambiguous: bool, s: &LongFingerSolution) -> f64 {
    let mut confidence = if age == 0.0 {
        1.0
    } else {
        evidence_confidence(prediction_rms_mm(h, marker, age, now, spread_mm, settings), h.markers[marker.index()].missed_near)
    };
    if ambiguous {
        confidence *= 0.5;
    }
    if s.flags.beyond_fold || s.flags.beyond_straight && s.relative_distance > 1.05 {
        confidence *= 0.5;
    }
    confidence
}

/// Confidence of a thumb whose tip and nail markers are `tip_age` and `nail_age` s old.
pub(super) fn thumb_confidence(h: &HandState, tip_age: f64, nail_age: f64, now: f64, settings: &TrackerSettings, ambiguous: bool, s: &ThumbSolution) -> f64 {
    let (ti, ni) = (MarkerSite::ThumbTip.index(), MarkerSite::ThumbNail.index());
    // One marker measured: it pins the outer phalanx, the other only turns it.
    let fresh_factor = if tip_age == 0.0 || nail_age == 0.0 { 0.5 } else { 1.0 };
    let rms = |site: MarkerSite, age: f64| if age == 0.0 { 0.0 } else { fresh_factor * prediction_rms_mm(h, site, age, now, 0.0, settings) };
    let rms_mm = rms(MarkerSite::ThumbTip, tip_age).max(rms(MarkerSite::ThumbNail, nail_age));
    let missed = h.markers[ti].missed_near && tip_age > 0.0 || h.markers[ni].missed_near && nail_age > 0.0;
    let mut confidence = match (tip_age == 0.0, nail_age == 0.0) {
        (true, true) => 1.0,
        (true, false) | (false, true) => ONE_THUMB_MARKER_CONFIDENCE * evidence_confidence(rms_mm, missed) / PREDICTED_CONFIDENCE,
        (false, false) => evidence_confidence(rms_mm, missed),
    };
    if ambiguous {
        confidence *= 0.5;
    }
    if s.separation_error.abs() > 5.0 || s.flags.beyond_fold {
        confidence *= 0.5;
    }
    confidence
}

#[cfg(test)]
mod tests {
    /// A prediction's confidence is the probability that an isotropic 3-D Gaussian error of the given
    /// RMS radius lies within 10 mm: the chi distribution with three degrees of freedom, whose CDF at
    /// 1, 2 and 3 σ per axis is that of χ²(3) at 1, 4 and 9 (0.198748, 0.738536, 0.970709, the
    /// published table values).
    #[test]
    fn the_confidence_of_a_prediction_is_the_chi_distribution_with_three_degrees_of_freedom() {
        let rms_for_sigma_per_axis = |k: f64| 10.0 / k * 3f64.sqrt();
        for (k, p) in [(1.0, 0.198_748), (2.0, 0.738_536), (3.0, 0.970_709)] {
            let got = super::within_radius(rms_for_sigma_per_axis(k));
            assert!((got - p).abs() < 1e-5, "{k} σ: {got} against {p}");
        }
        assert_eq!(super::within_radius(0.0), 1.0);
    }
}
