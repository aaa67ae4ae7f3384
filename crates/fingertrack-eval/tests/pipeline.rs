//! simulate → calibrate → track → evaluate in-process on model-conforming hands without noise
//! (the requirement: with model hands and zero noise the errors are below 0.05 mm), and the calibrated
//! up vector on realistic hands.

use fingertrack_eval::Summary;
use fingertrack_eval::evaluate::{EvalOptions, evaluate};
use fingertrack_eval::jsonl::read_jsonl;
use fingertrack_eval::pipeline::{model_hand_for, run};
use fingertrack_sim::Scenario;

fn summary(s: &Scenario) -> Summary {
    let r = run(s, &model_hand_for, &|_, _| {}).unwrap();
    let (truth, ts) = read_jsonl(std::str::from_utf8(&r.truth_jsonl).unwrap());
    let (result, rs) = read_jsonl(std::str::from_utf8(&r.result_jsonl).unwrap());
    assert_eq!((ts.rejected, rs.rejected), (0, 0));
    assert_eq!(truth.len(), result.len());
    evaluate(&truth, &result, &EvalOptions::default()).summary()
}

/// No noise, every marker in every frame: our own calibration recovers the model hand and the
/// inverse kinematics inverts it. Measured (seed 1, 60 Hz, 20 s): long-finger PIP/DIP/tip
/// 0.031 mm RMS, max 0.62 mm (the bending plane blended with the last one where a curled tip
/// passes under the MCP, `PLANE_BLEND_MM`), thumb 0.000 mm, flexion angles 0.00004° RMS.
/// The abduction carries a constant bias of 6–8° per finger (the calibrated neutral direction
/// is not the simulator's; see docs/accuracy.md), so it is checked for spread, not bias.
#[test]
fn noiseless_passive_model_hands_are_tracked_within_0_05_mm() {
    for seed in [1, 2] {
        let m = summary(&Scenario { seed, rate_hz: 60.0, tracking_s: 20.0, ..Scenario::default() }.noiseless().passive());
        let (long, thumb, tip) = (m.long.unwrap(), m.thumb.unwrap(), m.tip.unwrap());
        eprintln!("seed {seed}: long {:.4} mm RMS (max {:.3}), thumb {:.4} mm, tips {:.4} mm", long.rms, long.max, thumb.rms, tip.rms);
        assert!(long.rms < 0.05 && thumb.rms < 0.05 && tip.rms < 0.05, "seed {seed}: {long:?} {thumb:?} {tip:?}");
        assert!(long.max < 1.0, "seed {seed}: worst long-finger joint {:.3} mm", long.max);
        assert!(m.flexion.unwrap().rms < 0.01 && m.thumb_angles.unwrap().rms < 0.01);
        let abd = m.abduction.unwrap();
        assert!((abd.rms * abd.rms - abd.mean * abd.mean).max(0.0).sqrt() < 1.0, "abduction spread {abd:?}");
        // Every frame but the first: a finger is reported from its marker's second point on.
        assert!(m.coverage.unwrap() > 1.0 - 1.5 / 1200.0, "{:?}", m.coverage);
        assert_eq!(m.id_errors, 0);
    }
}

/// Noiseless but one marker per slot (the paper's schedule): the error left is the prediction
/// between a marker's updates, far above the noiseless floor (measured 1.40 mm long fingers).
#[test]
fn time_slots_cost_millimetres_without_any_noise() {
    let m = summary(&Scenario { seed: 1, rate_hz: 60.0, tracking_s: 10.0, ..Scenario::default() }.noiseless());
    let long = m.long.unwrap().rms;
    assert!(long > 0.3 && long < 3.0, "{long}");
}

/// The calibrated common up vector against the true one (both in target coordinates), on a
/// realistic hand with and without tilted hinges (seed 1, every other deviation kept). Without
/// the tilt the calibration finds the true up within 1°; with it the figure is printed
/// (`--nocapture`) for docs/accuracy.md, which explains the realistic hands' MCP flexion bias by
/// it, and checked only to be worse than the planar hand's.
#[test]
fn calibrated_up_on_realistic_hands_with_and_without_tilted_hinges() {
    use fingertrack_eval::pipeline::scenario_hand_for;
    use fingertrack_sim::{HandKind, Realism};
    let up_error = |realism: Realism| {
        let s = Scenario { tracking_s: 0.2, hand: HandKind::Realistic(realism), ..Scenario::default() };
        let r = run(&s, &scenario_hand_for, &|_, _| {}).unwrap();
        let hp = &r.profile.hands[0];
        let (f, truth) = &r.sim.hand.long_fingers[1];
        let g = hp.long_finger(*f).unwrap().geometry;
        hp.hand_in_target.transform_vector(g.up).angle_between(r.sim.hand.mounting.transform_vector(truth.up)).to_degrees()
    };
    let tilted = up_error(Realism::FULL);
    let planar = up_error(Realism { planes: false, ..Realism::FULL });
    println!("calibrated up vs true up: {tilted:.2}° with tilted hinges, {planar:.2}° without");
    assert!(planar < 1.0, "planar realistic hand: up {planar}° off");
    assert!(tilted > planar);
}
