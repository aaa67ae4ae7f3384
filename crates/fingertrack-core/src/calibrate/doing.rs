//! What the hand is doing now: the step whose signature the latest second of the samples shows,
//! for the live guide to name it, and whether the calibration can use it.
//!
//! The signatures, in the target's coordinates (the hand's own frame, so moving the whole hand
//! is no motion): a marker *moves* when it spans [`MIN_MOTION_MM`] or more in the window; a long
//! finger's marker is *inside* when it lies more than 3 mm inside the sphere of its sprawl arc
//! (a straight finger's marker stays on it), *deep* when more than [`props::CURL_DEPTH`] · R
//! inside. Then, in this order:
//! - the window inside the contact step (from its first press to where a tip hold or curl begins
//!   after its last press, [`StepCuts`]): the tip press or pinch;
//! - long fingers moving, one of them inside and none deep: that finger's tip hold;
//! - long fingers moving, two or more inside, one of them deep or every moving one inside: the
//!   finger curl;
//! - long fingers moving, none inside (or no arcs fitted yet): the finger sprawl;
//! - the long fingers still, the thumb moving: the thumb circling, or its bending once the
//!   bending is found in the thumb's samples;
//! - nothing moving: holding still (no step);
//! - anything else: a motion that is no step's.

use super::*;

/// What the latest second of the samples shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Doing {
    /// The step recognised (a [`StepOutcome::step`] name), `None` for no step's motion.
    pub step: Option<&'static str>,
    /// In plain words, e.g. "the finger tip hold (index)", "holding still" (no step).
    pub what: String,
    /// The finger doing it, for a step done one finger at a time (the tip hold).
    pub finger: Option<Finger>,
}

impl Doing {
    fn none(what: &str) -> Doing {
        Doing { step: None, what: what.to_string(), finger: None }
    }

    fn step(step: &'static str, what: String) -> Doing {
        Doing { step: Some(step), what, finger: None }
    }

    /// Why the fit cannot use the step yet, while it is in progress: the finger's own tip hold
    /// (or the first finger's curl) the fit refused, with its reason; a part's problem (an arc off
    /// its circle); the contact step's first advice. `None` when nothing stands in its way but more
    /// of the motion.
    fn not_yet(&self, s: &StepOutcome, words: &dyn Words) -> Option<String> {
        if let Some(p) = s.parts.iter().find_map(|p| p.problem.clone()) {
            return Some(p);
        }
        match (&s.fit, self.step) {
            (Some(StepFit::Proportions(fingers)), Some(FINGER_TIP_HOLD)) => {
                let f = fingers.iter().find(|p| Some(p.finger) == self.finger)?;
                f.hold.as_ref().err().map(|why| format!("the {}'s {why}", f.finger))
            }
            (Some(StepFit::Proportions(fingers)), Some(FINGER_CURL)) => fingers.iter().find_map(|p| match (&p.hold, &p.curl) {
                (Err(_), _) => Some(format!("the {}'s curl needs its tip hold first", p.finger)),
                (Ok(_), Err(why)) => Some(format!("the {}'s {why}", p.finger)),
                _ => None,
            }),
            (Some(StepFit::Contact(_)), Some(TIP_PRESS | PINCH)) => s.advice().first().map(|a| words.advice(s, a)),
            _ => None,
        }
    }

    /// Whether the calibration can use what the hand is doing, in plain words, from the step's
    /// status in `steps` (the same progress): well determined, in progress, not usable yet and
    /// why (what the fit refused so far, [`Doing::usable_with`] in `words`), cannot be used and
    /// why (rejected), or not found yet.
    pub fn usable(&self, steps: &[StepOutcome]) -> String {
        self.usable_with(steps, &Codes)
    }

    /// [`Doing::usable`] with the advice in `words`.
    pub fn usable_with(&self, steps: &[StepOutcome], words: &dyn Words) -> String {
        let Some(step) = self.step else { return "no step's motion, nothing is fitted from it".to_string() };
        let Some(s) = steps.iter().find(|s| s.step == step) else { return "not a step of this hand's calibration: not used".to_string() };
        match &s.state {
            StepState::Done => "usable: well determined".to_string(),
            StepState::InProgress(_) => match self.not_yet(s, words) {
                Some(why) => format!("not usable yet: {why}"),
                None => "usable: in progress".to_string(),
            },
            StepState::Rejected(why) => format!("cannot be used: {why}"),
            StepState::Missing => match step {
                FINGER_CURL | FINGER_TIP_HOLD => "not found in the samples yet: it is used once the sprawl is done and the step stands out from it (keep the knuckles still)".to_string(),
                TIP_PRESS | PINCH => "not found in the samples yet: it is used once its presses are recognised".to_string(),
                _ => "not found in the samples yet".to_string(),
            },
        }
    }
}

/// A long finger's marker more than this inside its sprawl sphere is bent (mm).
const INSIDE_MM: f64 = 3.0;

impl Calibrator {
    /// What the hand does in the last second of the frames so far (what
    /// [`CalibrationProgress::doing`] holds, without the fits of the later steps).
    pub fn doing_now(&self) -> Doing {
        let (labelled, _) = self.labelled_samples();
        let (steps, cuts) = self.base_steps(&labelled, &StepTargets::default());
        self.doing(&labelled, &cuts, &steps)
    }

    /// What the hand does in the last second of `labelled` (target coordinates), `cuts` where
    /// the later steps start, `base` the statuses of the steps measured on the samples directly.
    pub(crate) fn doing(&self, labelled: &Labelled, cuts: &StepCuts, base: &[StepOutcome]) -> Doing {
        let samples = &labelled.0;
        let Some(last) = samples.iter().filter_map(|v| v.last().map(|x| x.0)).max() else { return Doing::none("no markers seen yet") };
        let from = last.saturating_sub(self.frames_per_s().round().max(1.0) as u64);
        let recent = |m: usize| -> Vec<DVec3> { samples[m].iter().filter(|x| x.0 >= from).map(|x| x.1).collect() };
        if cuts.contact_start().is_some_and(|c| from >= c) && cuts.in_contact(last) {
            return Doing::step(TIP_PRESS, "the tip press or the pinch".to_string());
        }
        let long: Vec<Finger> = self.hand.fingers.iter().copied().filter(|f| *f != Finger::Thumb).collect();
        let moving: Vec<Finger> = long.iter().copied().filter(|f| motion_extent_mm(&recent(f.tip_marker().index())) >= MIN_MOTION_MM).collect();
        let thumb_moving = self.hand.has_finger(Finger::Thumb) && motion_extent_mm(&recent(MarkerSite::ThumbTip.index())) >= MIN_MOTION_MM;
        if moving.is_empty() {
            if thumb_moving {
                // The bending once it is found in the thumb's samples (its own signature).
                let bending = base.iter().any(|s| s.step == THUMB_BENDING && s.state != StepState::Missing);
                return if bending {
                    Doing::step(THUMB_BENDING, "the thumb bending".to_string())
                } else {
                    Doing::step(THUMB_CIRCLING, "the thumb circling".to_string())
                };
            }
            return Doing::none("holding still");
        }
        // The arcs so far, on the samples before the later steps (as the fit takes them).
        let mut before = samples.clone();
        before.iter_mut().for_each(|s| s.retain(|x| !cuts.in_contact(x.0)));
        let gap = self.frames_per_s().round().max(1.0) as u64;
        let Ok((arcs, _)) = fit_sprawl_arcs(&self.hand, &before, cuts.curl_cut, gap, &self.limits) else {
            return Doing::step(FINGER_SPRAWL, "the finger sprawl (moving the long fingers)".to_string());
        };
        let mut inside = Vec::new();
        let mut deep = 0;
        for (f, c, _, _) in &arcs {
            if !moving.contains(f) {
                continue;
            }
            let depth = recent(f.tip_marker().index()).iter().map(|p| (*p - c.center).length() - c.radius).fold(f64::INFINITY, f64::min);
            if depth < -props::CURL_DEPTH * c.radius {
                deep += 1;
            }
            if depth < -INSIDE_MM {
                inside.push(*f);
            }
        }
        match (deep, inside.as_slice()) {
            (_, [f]) if deep == 0 => Doing { finger: Some(*f), ..Doing::step(FINGER_TIP_HOLD, format!("the finger tip hold ({f})")) },
            (_, []) => Doing::step(FINGER_SPRAWL, "the finger sprawl".to_string()),
            (d, [_, _, ..]) if d >= 1 || inside.len() == moving.len() => Doing::step(FINGER_CURL, "the finger curl".to_string()),
            _ => Doing::none("bending a finger deep, or some of the fingers only"),
        }
    }
}
