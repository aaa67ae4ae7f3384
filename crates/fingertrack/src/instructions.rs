//! The calibration's instructions and advice in words: what the user does for each step and what
//! to change when repeating it, from the step's name and the codes and numbers the calibration gives.

use fingertrack_core::calibrate::progress::{FINGER_CURL, FINGER_SPRAWL, FINGER_TIP_HOLD, PINCH, THUMB_BENDING, THUMB_CIRCLING, TIP_PRESS};
use fingertrack_core::calibrate::zero_pose::ZERO_POSE;
use fingertrack_core::calibrate::{Advice, Instruction, StepOutcome, StepState, Words};

/// The words of a step's motion; `target_deg` is its arc or cone target where it has one.
pub fn motion(step: &str, target_deg: Option<f64>) -> String {
    match step {
        FINGER_SPRAWL => format!(
            "spread the fingers wide and, keeping them straight, move them up and down from the knuckles several times (each through {:.0}° or more)",
            target_deg.unwrap_or(60.0)
        ),
        THUMB_CIRCLING => format!(
            "keep the thumb straight and circle it about its base several times, wide (a cone of {:.0}° or more), the long fingers still",
            target_deg.unwrap_or(30.0)
        ),
        THUMB_BENDING => "after the circling, bend the thumb at its middle joint (MCP, 0–50°) several times with its base still, the tip joint nearly straight".to_string(),
        FINGER_TIP_HOLD => "one finger at a time, hold its middle phalanx straight with the other hand and bend only its tip, 0–70°, a few times".to_string(),
        FINGER_CURL => "curl all fingers at the middle and end joints, knuckles still, 0–110° (a full hook fist), slowly, several times".to_string(),
        TIP_PRESS => "hand flat on the table, fingers straight and together; keeping the pads on the table, raise the knuckles so the fingers tilt up to 20° and back, four times; then the thumb's pad the same way".to_string(),
        PINCH => "in the air, the thumb's pad against the pad of the straight index (bent at its knuckle only), held 2 s with a little rolling, three times; then the middle finger".to_string(),
        ZERO_POSE => "start the recording with the hand flat on the table, fingers straight and together, still for 2 s".to_string(),
        other => format!("do the {other} motion (docs/calibration.md)"),
    }
}

/// What to say for a step's instruction.
pub fn say(s: &StepOutcome) -> String {
    let target = match &s.instruction {
        Instruction::Motion { target_deg } => *target_deg,
        _ => None,
    };
    let motion = motion(s.step, target);
    match &s.instruction {
        Instruction::Motion { .. } => motion,
        Instruction::Refine => format!("not yet well determined; to refine it, record it longer or wider: {motion}"),
        Instruction::AfterThumbCircling => format!("first the thumb circling; then {motion}"),
        Instruction::Repeat(advice) => format!("{motion}; to repeat: {}", advice.iter().map(|a| advise(s, a)).collect::<Vec<_>>().join("; ")),
    }
}

/// What to say for one piece of a step's advice (what to change when repeating it).
pub fn advise(s: &StepOutcome, a: &Advice) -> String {
    match a {
        Advice::Rejected => match &s.state {
            StepState::Rejected(why) => why.clone(),
            _ => format!("repeat the {} motion (docs/calibration.md)", s.step),
        },
        Advice::NoPress { finger } => format!("no press of the {finger} found: keep its pad on the table while the hand tilts the straight finger up to 20° and back"),
        Advice::PressBent { finger, bent, total } => {
            format!("the {finger} was bent at its middle or end joint during its press ({bent} of {total} samples): keep it straight while it tilts")
        }
        Advice::PressFewSamples { finger, samples, needed } => {
            format!("the {finger}'s press has only {samples} usable samples (need {needed}): tilt it four times, about 1 s up and 1 s down")
        }
        Advice::PressTiltSmall { finger, tilt_deg, needed_deg } => format!("the {finger} was tilted through only {tilt_deg:.0}° (need {needed_deg:.0}°): tilt the fingers up to 20°"),
        Advice::PressOffTable { finger, rms_mm, limit_mm } => {
            format!("the {finger}'s press is {rms_mm:.1} mm RMS off the table (limit {limit_mm}): keep the pad on one spot without sliding, the finger straight")
        }
        Advice::NoThumb => "the hand has no thumb: without pinches the tip radii cannot be told from the table's height".to_string(),
        Advice::NoThumbPress => "no usable thumb press: the pinch needs it; press the straight thumb's pad on the table, tilted up to 20° and back".to_string(),
        Advice::NoPinch => "no thumb–finger pinch found: pinch the thumb to the straight index pad to pad, held 2 s, three times".to_string(),
        Advice::PinchBent { finger, pip_deg, max_deg } => {
            format!("the {finger} was bent by about {pip_deg:.0}° at its middle joint during the pinch (modelled up to {max_deg:.0}°): keep it straight (bent at its knuckle only)")
        }
        Advice::RadiiUndetermined => "the radii are not determined: press the thumb and pinch it to the straight index".to_string(),
        Advice::TipImprecise { finger, radius_sd_mm, offset_sd_mm, limit_mm } => format!(
            "the {finger}'s radius and offset are not well determined (± {radius_sd_mm:.2}, ± {offset_sd_mm:.2} mm; limit {limit_mm} mm): repeat its press, tilted up to 20°, four times"
        ),
        Advice::TipImplausible { finger, radius_mm, offset_mm } => {
            format!("the {finger}'s radius {radius_mm:.1} mm and offset {offset_mm:.1} mm are implausible: repeat its press without sliding, the finger straight")
        }
    }
}

/// The command line's words for the calibration: [`say`] and [`advise`].
pub struct English;

impl Words for English {
    fn instruction(&self, step: &StepOutcome) -> String {
        say(step)
    }
    fn advice(&self, step: &StepOutcome, advice: &Advice) -> String {
        advise(step, advice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_core::anatomy::Finger;

    fn status(step: &'static str, instruction: Instruction) -> StepOutcome {
        StepOutcome { step, required: false, state: StepState::Missing, determines: String::new(), instruction, result: None, parts: Vec::new(), details: Vec::new(), frames: None, fit: None }
    }

    /// The numbers the calibration gives are the ones said; each code has its own words.
    #[test]
    fn words_carry_the_codes_numbers() {
        assert!(say(&status(FINGER_SPRAWL, Instruction::Motion { target_deg: Some(75.0) })).contains("each through 75° or more"));
        assert!(say(&status(THUMB_CIRCLING, Instruction::Motion { target_deg: Some(30.0) })).contains("a cone of 30° or more"));
        assert!(say(&status(THUMB_BENDING, Instruction::AfterThumbCircling)).starts_with("first the thumb circling; then after the circling, bend"));
        assert!(say(&status(THUMB_BENDING, Instruction::Refine)).starts_with("not yet well determined"));
        let s = say(&status(TIP_PRESS, Instruction::Repeat(vec![Advice::NoPress { finger: Finger::Ring }, Advice::PressTiltSmall { finger: Finger::Index, tilt_deg: 8.4, needed_deg: 12.0 }])));
        assert!(
            s.ends_with("; to repeat: no press of the ring found: keep its pad on the table while the hand tilts the straight finger up to 20° and back; the index was tilted through only 8° (need 12°): tilt the fingers up to 20°"),
            "{s}"
        );
    }

    /// Each piece of advice says its numbers at the precision the calibration documents: SDs to
    /// 0.01 mm, RMS and radii to 0.1 mm, angles to 1°, limits as configured.
    #[test]
    fn advice_words_carry_their_numbers() {
        let st = status(TIP_PRESS, Instruction::Refine);
        let say_it = |a: Advice| advise(&st, &a);
        assert_eq!(
            say_it(Advice::PressOffTable { finger: Finger::Middle, rms_mm: 2.349, limit_mm: 1.5 }),
            "the middle's press is 2.3 mm RMS off the table (limit 1.5): keep the pad on one spot without sliding, the finger straight"
        );
        assert_eq!(
            say_it(Advice::TipImprecise { finger: Finger::Thumb, radius_sd_mm: 0.614, offset_sd_mm: 0.705, limit_mm: 0.5 }),
            "the thumb's radius and offset are not well determined (± 0.61, ± 0.70 mm; limit 0.5 mm): repeat its press, tilted up to 20°, four times"
        );
        assert_eq!(say_it(Advice::PressBent { finger: Finger::Little, bent: 31, total: 40 }), "the little was bent at its middle or end joint during its press (31 of 40 samples): keep it straight while it tilts");
        assert_eq!(
            say_it(Advice::PinchBent { finger: Finger::Index, pip_deg: 39.6, max_deg: 30.0 }),
            "the index was bent by about 40° at its middle joint during the pinch (modelled up to 30°): keep it straight (bent at its knuckle only)"
        );
        // A rejected step's advice is its rejection's reason.
        let mut rejected = status(ZERO_POSE, Instruction::Repeat(vec![Advice::Rejected]));
        rejected.state = StepState::Rejected("the palm faced 20° away: start flat".into());
        assert_eq!(say(&rejected), format!("{}; to repeat: the palm faced 20° away: start flat", motion(ZERO_POSE, None)));
    }
}
