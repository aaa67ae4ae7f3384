//! The one outcome every calibration step gives: where it stands, its frames, its parts' figures,
//! what it fitted and applied. [`Calibrator::finish`]'s report and [`Calibrator::progress`] (the
//! live guide) read the same [`StepOutcome`]s.

use super::*;

/// Name of the finger-sprawl step (the paper's calibration motion, long fingers).
pub const FINGER_SPRAWL: &str = "finger sprawl";
/// Name of the thumb-circling step (the paper's calibration motion, thumb).
pub const THUMB_CIRCLING: &str = "thumb circling";
/// Name of the optional thumb-bending step ([`fit_thumb_links`]).
pub const THUMB_BENDING: &str = "thumb bending";
/// Name of the optional tip-hold step (the DIP hold of [`crate::proportions`]).
pub const FINGER_TIP_HOLD: &str = "finger tip hold";
/// Name of the optional curl step ([`props::fit_curl`]).
pub const FINGER_CURL: &str = "finger curl";
/// Name of the optional press step of the contact calibration ([`crate::contact`]).
pub const TIP_PRESS: &str = "tip press";
/// Name of the optional pinch step of the contact calibration ([`crate::contact`]).
pub const PINCH: &str = "pinch";

pub(crate) const HOLD_DETERMINES: &str = "each long finger's outer phalanx + marker offset (with the curl: its phalanx proportions)";
pub(crate) const CURL_DETERMINES: &str = "each long finger's proximal and middle lengths and its own DIP/PIP coupling (else φ and the paper's)";
pub(crate) const PRESS_DETERMINES: &str = "each finger's tip radius + marker offset, against the table";
pub(crate) const PINCH_DETERMINES: &str = "the tip radii and so the marker offsets (else the nominal offset and default radii)";

/// Where a calibration step stands.
#[derive(Clone, Debug, PartialEq)]
pub enum StepState {
    /// Nothing of the step is in the samples yet.
    Missing,
    /// Partly covered: the fraction (0–1) of the way to well determined.
    InProgress(f64),
    /// Well determined: every part reached its targets and passed the checks.
    Done,
    /// The samples fail a check; the reason says what went wrong and what to repeat.
    Rejected(String),
}

/// One measured part of a step: a finger's arc, the thumb's cone, the hand's spread.
#[derive(Clone, Debug, PartialEq)]
pub struct StepPart {
    /// What it is about: a finger name (`index`, `thumb`), `spread`, `IP joint`.
    pub label: String,
    /// Samples of the part's marker(s) so far, and how many are needed.
    pub samples: usize,
    pub needed_samples: usize,
    /// Coverage so far and the target, in `unit` (degrees of arc or cone; the spread's conditioning).
    pub covered: f64,
    pub needed: f64,
    pub unit: &'static str,
    /// RMS residual of the fit (mm), when there is a fit.
    pub rms_mm: Option<f64>,
    /// Standard deviation of the fitted joint centre (mm) and its target, when there is one.
    pub centre_sd_mm: Option<f64>,
    pub max_centre_sd_mm: Option<f64>,
    /// Fraction (0–1) of the way to well determined: the smallest of samples / needed,
    /// covered / needed and target SD / SD.
    pub fraction: f64,
    /// Why the part fails a check (the step is then rejected).
    pub problem: Option<String>,
}

impl StepPart {
    /// True when the part reached every target and has no problem.
    pub fn is_done(&self) -> bool {
        self.fraction >= 1.0 && self.problem.is_none()
    }
}

/// What a step fitted, typed, as [`Calibrator::finish`] applied it to the profile (the numbers
/// behind [`StepOutcome::result`] and [`StepOutcome::details`]).
#[derive(Clone, Debug, PartialEq)]
pub enum StepFit {
    /// The thumb bending: the metacarpal and proximal links, applied.
    ThumbLinks(ThumbLinks),
    /// The tip hold and the curl, fitted together per long finger: each finger's hold, curl and
    /// the lengths and coupling the profile got. Both steps' outcomes carry it.
    Proportions(Vec<props::FingerProportions>),
    /// The press and the pinch, fitted together: per finger the press, pinch, tip radius and
    /// marker offset, and what was applied. Both steps' outcomes carry it.
    Contact(contact::ContactFit),
    /// The flat-hand hold: the measured zero pose.
    ZeroPose(crate::angles::ZeroPose),
}

/// One calibration step's outcome, the same shape for every step: what it determines, where it
/// stands, the frames found for it, its parts' figures, what it fitted, what to do.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutcome {
    /// The step's name ([`FINGER_SPRAWL`], [`THUMB_CIRCLING`], [`THUMB_BENDING`], …).
    pub step: &'static str,
    /// Required steps must be done for a profile; optional ones refine it.
    pub required: bool,
    pub state: StepState,
    /// What the step determines in the hand model.
    pub determines: String,
    /// What the user does for this step (or to complete or repeat it), as a code with its
    /// numbers: the words are the user interface's.
    pub instruction: Instruction,
    /// The values fitted from the samples so far (when there is a fit), e.g. lengths.
    pub result: Option<String>,
    pub parts: Vec<StepPart>,
    /// More lines for the offline report ([`CalibrationReport`]'s display, below the step's
    /// line): per finger what the fit measured (frames, values with their SDs), what was applied
    /// and what to repeat. Empty for the steps whose line says it all.
    pub details: Vec<String>,
    /// The first and last frame of the step's own motion, once the fit found them.
    pub frames: Option<(u64, u64)>,
    /// What the fit determined (for the optional steps, once [`Calibrator::finish`] or a progress
    /// call fitted them on the hand frame); `None` when nothing of the step was fitted.
    pub fit: Option<StepFit>,
}

impl StepOutcome {
    /// An optional step not yet found in the motion: missing, with nothing fitted.
    pub fn missing(step: &'static str, determines: impl Into<String>) -> StepOutcome {
        StepOutcome {
            step,
            required: false,
            state: StepState::Missing,
            determines: determines.into(),
            instruction: Instruction::Motion { target_deg: None },
            result: None,
            parts: Vec::new(),
            details: Vec::new(),
            frames: None,
            fit: None,
        }
    }

    /// True when the step is well determined.
    pub fn is_done(&self) -> bool {
        self.state == StepState::Done
    }

    /// How far the step is (0–1): 0 missing or rejected, 1 done.
    pub fn fraction(&self) -> f64 {
        match self.state {
            StepState::Missing | StepState::Rejected(_) => 0.0,
            StepState::InProgress(f) => f,
            StepState::Done => 1.0,
        }
    }

    /// The step's name for the command line: `finger-sprawl`, `thumb-circling`, `thumb-bending`.
    pub fn key(&self) -> String {
        self.step.replace(' ', "-")
    }

    /// The state in words: `missing`, `42 %`, `done`, `rejected`.
    pub fn state_text(&self) -> String {
        match &self.state {
            StepState::Missing => "missing".to_string(),
            StepState::InProgress(f) => format!("{:.0} %", 100.0 * f),
            StepState::Done => "done".to_string(),
            StepState::Rejected(_) => "rejected".to_string(),
        }
    }

    /// The parts' figures, e.g. `index 42/60° 120 samples rms 0.21 MCP ±0.31 mm`.
    pub fn parts_text(&self) -> String {
        let mut out = Vec::new();
        for p in &self.parts {
            let mut s = if !(p.needed > 0.0) {
                p.label.clone()
            } else if p.unit == "°" {
                format!("{} {:.0}/{:.0}°", p.label, p.covered, p.needed)
            } else {
                format!("{} {:.3}/{:.3}{}", p.label, p.covered, p.needed, p.unit)
            };
            if p.needed_samples > 0 && p.samples < p.needed_samples {
                s += &format!(" {}/{} samples", p.samples, p.needed_samples);
            }
            if let Some(rms) = p.rms_mm {
                s += &format!(" rms {rms:.2}");
            }
            if let Some(sd) = p.centre_sd_mm {
                if sd.is_finite() { s += &format!(" ±{sd:.2} mm") } else { s += " ±∞" }
            }
            if p.is_done() {
                s += " ✓";
            }
            out.push(s);
        }
        out.join(", ")
    }
}

/// What a step asks the user to do, as a code and numbers (the words are the user interface's).
#[derive(Clone, Debug, PartialEq)]
pub enum Instruction {
    /// Do the step's motion ([`StepOutcome::step`] names it); `target_deg`, when the step has one,
    /// is the arc or cone each part is to reach.
    Motion { target_deg: Option<f64> },
    /// The step is applied but not yet well determined: record its motion longer or wider.
    Refine,
    /// The step is measured against another that is not fitted yet (the thumb bending against the
    /// circling): that one first, then this motion.
    AfterThumbCircling,
    /// Do the motion again; the fit's advice says what to change.
    Repeat(Vec<Advice>),
}

impl Instruction {
    /// The instruction as a code, for logs and for callers without their own words:
    /// `motion 60°`, `refine`, `after thumb circling`, `repeat: no-press ring; …`.
    pub fn code(&self) -> String {
        match self {
            Instruction::Motion { target_deg: Some(t) } => format!("motion {t:.0}°"),
            Instruction::Motion { target_deg: None } => "motion".to_string(),
            Instruction::Refine => "refine".to_string(),
            Instruction::AfterThumbCircling => "after thumb circling".to_string(),
            Instruction::Repeat(advice) => format!("repeat: {}", advice.iter().map(Advice::code).collect::<Vec<_>>().join("; ")),
        }
    }
}

/// What a step's fit asks the user to change when the motion is repeated, as a code with the
/// numbers it needs (mm, degrees); the words are the user interface's ([`Words::advice`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Advice {
    /// The step's rejection ([`StepState::Rejected`]) says what went wrong and what to do.
    Rejected,
    /// No press of the finger was found in the contact step.
    NoPress { finger: Finger },
    /// Most of the finger's press samples (`bent` of `total`) were bent at its middle or end joint.
    PressBent { finger: Finger, bent: usize, total: usize },
    /// The finger's press has `samples` usable samples, `needed` are needed.
    PressFewSamples { finger: Finger, samples: usize, needed: usize },
    /// The finger was tilted through `tilt_deg` during its press, `needed_deg` are needed.
    PressTiltSmall { finger: Finger, tilt_deg: f64, needed_deg: f64 },
    /// The finger's press is `rms_mm` off the table's plane, above `limit_mm`.
    PressOffTable { finger: Finger, rms_mm: f64, limit_mm: f64 },
    /// The hand has no thumb, so there are no pinches to tell the tip radii from the table's height.
    NoThumb,
    /// No usable press of the thumb, which the pinch needs.
    NoThumbPress,
    /// No thumb–finger pinch was found.
    NoPinch,
    /// The finger was bent by about `pip_deg` at its middle joint during its pinch, above the
    /// modelled `max_deg`.
    PinchBent { finger: Finger, pip_deg: f64, max_deg: f64 },
    /// The presses and pinches do not determine the tip radii.
    RadiiUndetermined,
    /// The finger's radius and marker offset have SDs `radius_sd_mm`, `offset_sd_mm`, above `limit_mm`.
    TipImprecise { finger: Finger, radius_sd_mm: f64, offset_sd_mm: f64, limit_mm: f64 },
    /// The finger's fitted radius and marker offset are outside their plausible ranges.
    TipImplausible { finger: Finger, radius_mm: f64, offset_mm: f64 },
}

impl Advice {
    /// The advice as a code with its numbers, for logs and for callers without their own words:
    /// `no-press ring`, `press-tilt ring 8/12°`, `tip-imprecise index ±0.61 ±0.70/0.5 mm`.
    pub fn code(&self) -> String {
        match self {
            Advice::Rejected => "see rejection".to_string(),
            Advice::NoPress { finger } => format!("no-press {finger}"),
            Advice::PressBent { finger, bent, total } => format!("press-bent {finger} {bent}/{total}"),
            Advice::PressFewSamples { finger, samples, needed } => format!("press-samples {finger} {samples}/{needed}"),
            Advice::PressTiltSmall { finger, tilt_deg, needed_deg } => format!("press-tilt {finger} {tilt_deg:.0}/{needed_deg:.0}°"),
            Advice::PressOffTable { finger, rms_mm, limit_mm } => format!("press-rms {finger} {rms_mm:.1}/{limit_mm} mm"),
            Advice::NoThumb => "no-thumb".to_string(),
            Advice::NoThumbPress => "no-thumb-press".to_string(),
            Advice::NoPinch => "no-pinch".to_string(),
            Advice::PinchBent { finger, pip_deg, max_deg } => format!("pinch-bent {finger} {pip_deg:.0}/{max_deg:.0}°"),
            Advice::RadiiUndetermined => "radii-undetermined".to_string(),
            Advice::TipImprecise { finger, radius_sd_mm, offset_sd_mm, limit_mm } => format!("tip-imprecise {finger} ±{radius_sd_mm:.2} ±{offset_sd_mm:.2}/{limit_mm} mm"),
            Advice::TipImplausible { finger, radius_mm, offset_mm } => format!("tip-implausible {finger} r {radius_mm:.1} o {offset_mm:.1} mm"),
        }
    }
}

/// Words for the calibration's instructions and advice: the user interface's.
pub trait Words {
    /// What to say for a step's instruction.
    fn instruction(&self, step: &StepOutcome) -> String;
    /// What to say for one piece of a step's advice.
    fn advice(&self, step: &StepOutcome, advice: &Advice) -> String;
}

/// The codes themselves as words ([`instruction_code`], [`Advice::code`]): for logs and for
/// callers that bring no words.
pub struct Codes;

impl Words for Codes {
    fn instruction(&self, step: &StepOutcome) -> String {
        instruction_code(step)
    }
    fn advice(&self, _step: &StepOutcome, advice: &Advice) -> String {
        advice.code()
    }
}

/// The instruction as its code ([`Instruction::code`]), with the step's name and where the
/// motion is described: the words when the caller brings none.
pub fn instruction_code(s: &StepOutcome) -> String {
    format!("{} ({}, docs/calibration.md)", s.instruction.code(), s.key())
}

impl StepOutcome {
    /// The advice the step's fit gives beyond its instruction (the contact step's, per finger,
    /// once fitted): the report lists it below the step's details.
    pub fn advice(&self) -> &[Advice] {
        match (&self.fit, self.step) {
            (Some(StepFit::Contact(c)), TIP_PRESS) => &c.advice,
            _ => &[],
        }
    }

    /// One line: name, state, parts; then what it determined or what to do, in `words`.
    pub fn line(&self, words: &dyn Words) -> String {
        let mut s = String::new();
        let _ = self.write_line(&mut s, words);
        s
    }

    fn write_line(&self, f: &mut impl fmt::Write, words: &dyn Words) -> fmt::Result {
        let kind = if self.required { "" } else { " (optional)" };
        write!(f, "{}{kind}: {}", self.step, self.state_text())?;
        let parts = self.parts_text();
        if !parts.is_empty() {
            write!(f, " — {parts}")?;
        }
        match (&self.state, &self.result) {
            (StepState::Done, Some(r)) => write!(f, " → {r}"),
            (StepState::Done, None) => write!(f, " → {}", self.determines),
            (StepState::Rejected(why), _) => write!(f, "; {why}"),
            (StepState::Missing, _) => write!(f, " (determines {}): {}", self.determines, words.instruction(self)),
            (StepState::InProgress(_), Some(r)) => write!(f, " → so far {r}; {}", words.instruction(self)),
            (StepState::InProgress(_), None) => write!(f, "; {}", words.instruction(self)),
        }
    }
}

impl fmt::Display for StepOutcome {
    /// [`StepOutcome::line`] with the instruction as its code.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_line(f, &Codes)
    }
}

/// What a calibration has so far: the input counters and every step's status, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationProgress {
    pub hand: String,
    pub frames_used: usize,
    pub frames_without_target: usize,
    pub points_ignored: usize,
    pub steps: Vec<StepOutcome>,
    /// What the latest second of the samples shows the hand doing ([`super::Doing`]).
    pub doing: super::Doing,
}

impl CalibrationProgress {
    /// True when every required step is done.
    pub fn required_done(&self) -> bool {
        self.steps.iter().filter(|s| s.required).all(StepOutcome::is_done)
    }

    /// The step of that name, if the hand has it.
    pub fn step(&self, name: &str) -> Option<&StepOutcome> {
        self.steps.iter().find(|s| s.step == name)
    }
}

pub(crate) fn ratio(have: f64, need: f64) -> f64 {
    if !(need > 0.0) {
        return 1.0;
    }
    if !have.is_finite() {
        return 0.0;
    }
    (have / need).clamp(0.0, 1.0)
}

/// The step's state from its parts: rejected if one has a problem, done if all are, missing
/// when none has samples, else in progress by the parts' mean fraction.
pub(crate) fn state_of(parts: &[StepPart]) -> StepState {
    if let Some(p) = parts.iter().find_map(|p| p.problem.clone()) {
        return StepState::Rejected(p);
    }
    if !parts.is_empty() && parts.iter().all(StepPart::is_done) {
        return StepState::Done;
    }
    if parts.iter().all(|p| p.samples == 0 && p.fraction == 0.0) {
        return StepState::Missing;
    }
    let mean = parts.iter().map(|p| p.fraction).sum::<f64>() / parts.len().max(1) as f64;
    StepState::InProgress(mean.clamp(0.0, 1.0).min(0.999))
}

pub(crate) fn part(label: impl Into<String>, samples: usize, needed_samples: usize, needed: f64, unit: &'static str, max_sd: Option<f64>) -> StepPart {
    StepPart { label: label.into(), samples, needed_samples, covered: 0.0, needed, unit, rms_mm: None, centre_sd_mm: None, max_centre_sd_mm: max_sd, fraction: 0.0, problem: None }
}

/// In progress (at most 99.9 %) or done from the parts, but never missing once `found`.
pub(crate) fn found_state(parts: &[StepPart], found: bool) -> StepState {
    match state_of(parts) {
        StepState::Missing if found => StepState::InProgress(0.0),
        s => s,
    }
}
