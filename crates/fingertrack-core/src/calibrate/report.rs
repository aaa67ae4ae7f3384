//! What a calibration found, per finger and per step, for the user to read, and why it failed.

use super::*;

/// Why a calibration failed, and what the user should do about it.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationError {
    pub finger: Option<Finger>,
    pub message: String,
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.finger {
            Some(finger) => write!(f, "calibration failed for the {finger}: {}", self.message),
            None => write!(f, "calibration failed: {}", self.message),
        }
    }
}

impl std::error::Error for CalibrationError {}

pub(crate) fn fail(finger: Option<Finger>, message: impl Into<String>) -> CalibrationError {
    CalibrationError { finger, message: message.into() }
}

/// What a calibration found, per finger, for the user to read.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationReport {
    pub hand: String,
    pub frames_used: usize,
    pub frames_without_target: usize,
    pub points_ignored: usize,
    pub up_conditioning: f64,
    pub fingers: Vec<FingerReport>,
    /// Every calibration step's outcome in order, as [`Calibrator::progress`] sees the whole
    /// recording, with what [`Calibrator::finish`] did with the optional ones: found or not, its
    /// frames, what each determined and how well ([`StepOutcome::fit`]), what to repeat.
    pub steps: Vec<StepOutcome>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FingerReport {
    pub finger: Finger,
    pub quality: FitQuality,
    /// Long fingers: L = proximal + middle + distal. Thumb: metacarpal + proximal + distal.
    pub length_mm: f64,
    /// Long fingers: the straight MCP-to-marker distance R. Thumb: the tip marker's sphere radius.
    pub radius_mm: f64,
    /// Long fingers: the angle (degrees) between the finger's own up vector and the hand's common
    /// one, `None` when the finger keeps the common one (its arc did not determine its plane well
    /// enough, see [`CalibrationLimits::max_plane_normal_sd_deg`]). Thumb: `None`.
    pub plane_tilt_deg: Option<f64>,
}

impl CalibrationReport {
    /// The outcome of the step of that name ([`FINGER_SPRAWL`], …), if the hand has it.
    pub fn step(&self, name: &str) -> Option<&StepOutcome> {
        self.steps.iter().find(|s| s.step == name)
    }

    /// The thumb bending's links, when they were applied.
    pub fn thumb_links(&self) -> Option<&ThumbLinks> {
        match self.step(THUMB_BENDING)?.fit.as_ref()? {
            StepFit::ThumbLinks(links) => Some(links),
            _ => None,
        }
    }

    /// The tip hold and curl's fit per long finger, when the step was found.
    pub fn proportions(&self) -> Option<&[props::FingerProportions]> {
        match self.step(FINGER_TIP_HOLD)?.fit.as_ref()? {
            StepFit::Proportions(fingers) => Some(fingers),
            _ => None,
        }
    }

    /// The press and pinch's fit, when the contact step was found and fitted.
    pub fn contact(&self) -> Option<&contact::ContactFit> {
        match self.step(TIP_PRESS)?.fit.as_ref()? {
            StepFit::Contact(c) => Some(c),
            _ => None,
        }
    }

    /// The short report: one table row per finger and one line of steps, plus what to repeat
    /// for a step that failed. The full report is the [`fmt::Display`] form (codes for words).
    pub fn summary(&self) -> String {
        self.summary_with(&Codes)
    }

    /// [`CalibrationReport::summary`] with the instructions in `words`.
    pub fn summary_with(&self, words: &dyn Words) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "hand {:?}: {} frames used ({} without the target)", self.hand, self.frames_used, self.frames_without_target);
        let _ = writeln!(s, "  finger   samples   arc/cone°   rms mm   length mm");
        for r in &self.fingers {
            let _ = writeln!(s, "  {:<8} {:>7}   {:>9.1}   {:>6.2}   {:>9.1}", r.finger.name(), r.quality.samples, r.quality.arc_deg, r.quality.rms_mm, r.length_mm);
        }
        let marks: Vec<String> = self
            .steps
            .iter()
            .map(|st| {
                let mark = match &st.state {
                    StepState::Done => "✓",
                    StepState::Missing => "–",
                    StepState::InProgress(_) => "…",
                    StepState::Rejected(_) => "✗",
                };
                format!("{} {mark}", st.step)
            })
            .collect();
        let _ = writeln!(s, "  steps: {}  (✓ done, – not recorded, … partly, ✗ rejected; details: --verbose)", marks.join(", "));
        for st in &self.steps {
            match &st.state {
                StepState::Rejected(why) => {
                    let _ = writeln!(s, "  {} rejected: {why}", st.step);
                }
                StepState::InProgress(_) if st.required => {
                    let _ = writeln!(s, "  {} incomplete: {}", st.step, words.instruction(st));
                }
                _ => {}
            }
        }
        s
    }
}

impl fmt::Display for CalibrationReport {
    /// The full report ([`CalibrationReport::full_with`]) with the instructions as codes.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_full(f, &Codes)
    }
}

impl CalibrationReport {
    /// The full report: every finger's fit and every step's line, details and advice, the
    /// instructions and advice in `words`.
    pub fn full_with(&self, words: &dyn Words) -> String {
        let mut s = String::new();
        let _ = self.write_full(&mut s, words);
        s
    }

    fn write_full(&self, f: &mut impl fmt::Write, words: &dyn Words) -> fmt::Result {
        writeln!(
            f,
            "hand {:?}: {} frames used, {} without the target, {} points ignored; up vector conditioning {:.3}",
            self.hand, self.frames_used, self.frames_without_target, self.points_ignored, self.up_conditioning
        )?;
        writeln!(f, "  finger   samples   arc/cone°   rms mm   radius mm   length mm   plane tilt°")?;
        for r in &self.fingers {
            let tilt = match (r.finger, r.plane_tilt_deg) {
                (Finger::Thumb, _) => "-".to_string(),
                (_, Some(t)) => format!("{t:.1}"),
                (_, None) => "common".to_string(),
            };
            writeln!(
                f,
                "  {:<8} {:>7}   {:>9.1}   {:>6.3}   {:>9.2}   {:>9.2}   {:>11}",
                r.finger.name(),
                r.quality.samples,
                r.quality.arc_deg,
                r.quality.rms_mm,
                r.radius_mm,
                r.length_mm,
                tilt
            )?;
        }
        writeln!(f, "  steps found in the recording:")?;
        for step in &self.steps {
            writeln!(f, "    {}", step.line(words))?;
            for line in &step.details {
                writeln!(f, "      {line}")?;
            }
            for a in step.advice() {
                writeln!(f, "      to repeat: {}", words.advice(step, a))?;
            }
        }
        Ok(())
    }
}
