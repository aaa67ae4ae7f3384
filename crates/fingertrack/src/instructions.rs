//! The calibration's instructions in words: what the user does for each step, from the step's
//! name and the instruction code and numbers the calibration gives.

use fingertrack_core::calibrate::progress::{FINGER_CURL, FINGER_SPRAWL, FINGER_TIP_HOLD, PINCH, THUMB_BENDING, THUMB_CIRCLING, TIP_PRESS};
use fingertrack_core::calibrate::zero_pose::ZERO_POSE;
use fingertrack_core::calibrate::{Instruction, StepOutcome};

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
        Instruction::Repeat(advice) => format!("{motion}; to repeat: {}", advice.join("; ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_core::calibrate::StepState;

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
        let s = say(&status(TIP_PRESS, Instruction::Repeat(vec!["press the index longer".into(), "tilt the ring".into()])));
        assert!(s.ends_with("; to repeat: press the index longer; tilt the ring"), "{s}");
    }
}
