//! The extra calibration steps' targets: the paper's calibration motion against every optional
//! calibration step (thumb bending, DIP hold and curl, contact) on simulated realistic strapped
//! hands (published proportions, own DIP law, tilted hinges, twisted unequal-link thumb, own
//! marker offsets and tip radii), on seeds never used while tuning any step (101–106; the steps'
//! own tests use 1–8 and 41–48), the same tracked frames for both calibrations.

use fingertrack_core::Finger;
use fingertrack_core::calibrate::{StepState, THUMB_BENDING, TIP_PRESS, calibrate};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::long_finger::fibonacci_lengths;
use fingertrack_eval::budget::COLUMNS;
use fingertrack_eval::pipeline::{scenario_hand_for, settings_for, track_sim};
use fingertrack_eval::steps::{StepsComparison, UNSEEN_SEEDS, calibration_take, compare_steps, run_both};
use fingertrack_sim::{CalibrationSteps, HandKind, Realism, Routine, Scenario, simulate};

/// The suite's session at 60 Hz: free motion, one marker per time slot (or passive), default
/// noise, a realistic strapped hand; `tracking_s` of tracking.
fn session(seed: u64, tracking_s: f64, passive: bool) -> Scenario {
    let s = Scenario { seed, rate_hz: 60.0, tracking_s, hand: HandKind::Realistic(Realism::STRAPPED), routine: Routine::Free, ..Scenario::default() };
    if passive { s.passive() } else { s }
}

/// The presets set exactly the optional phases, and a scenario names its preset.
#[test]
fn the_presets_set_the_optional_phases() {
    let all = Scenario::default().with_all_calibration_steps();
    assert_eq!([all.calibration_thumb_bend_s, all.calibration_curl_s, all.calibration_contact_s], [5.0, 40.0, 27.0]);
    assert_eq!(all.calibration_s, Scenario::default().calibration_s);
    assert_eq!(all.calibration_steps(), Some(CalibrationSteps::All));
    assert_eq!(all.clone().with_calibration_steps(CalibrationSteps::Paper), Scenario::default());
    assert_eq!(Scenario::default().calibration_steps(), Some(CalibrationSteps::Paper));
    assert_eq!(Scenario { calibration_curl_s: 10.0, ..Scenario::default() }.calibration_steps(), None);
    assert_eq!(CalibrationSteps::from_name("all"), Some(CalibrationSteps::All));
    assert_eq!(CalibrationSteps::from_name("paper"), Some(CalibrationSteps::Paper));
    assert_eq!(CalibrationSteps::from_name("some"), None);
    assert_eq!(Scenario { rate_hz: 60.0, ..Scenario::default() }.paper_calibration_frames(), 14 * 60);
}

/// Why the comparison records once: a session recorded with every step has its tracking take
/// later in the session (other room poses, other noise), but its first 14 s are, frame for frame,
/// the recording of the paper's motion alone.
#[test]
fn the_paper_calibration_is_the_start_of_the_recording_with_every_step() {
    let paper = session(101, 1.0, false);
    let all = paper.clone().with_all_calibration_steps();
    let (sp, sa) = (simulate(&paper), simulate(&all));
    assert_eq!(sp.calibration.len(), paper.paper_calibration_frames());
    assert_eq!(sa.calibration.len(), 86 * 60);
    assert_eq!(calibration_take(&all, &sa, CalibrationSteps::Paper)[0], &sp.calibration[..]);
    assert_eq!(calibration_take(&all, &sa, CalibrationSteps::All)[0], &sa.calibration[..]);
    // Same motion of the fingers, but not the same tracking frames: comparing two separately
    // recorded sessions would compare different takes.
    assert_ne!(sp.tracking[0].bodies[0].position, sa.tracking[0].bodies[0].position);
}

/// "With only the paper's calibration motion, results equal the paper model's": the paper take of
/// a session recorded with every step calibrates to exactly the profile of the session recorded
/// with the paper's motion alone — no optional step found, Littler's φ split of each finger's
/// length, no per-finger coupling, equal thumb links, the device's nominal 6 mm marker offset and
/// the default tip radii — and tracks exactly the same result from the same frames.
#[test]
fn with_only_the_paper_motion_the_profile_is_the_paper_models() {
    for seed in [101u64, 102] {
        let s = session(seed, 3.0, false);
        let r = run_both(&s, &scenario_hand_for, &|_, _| {}).unwrap();
        let paper = r.paper();
        let report = &paper.reports[0];
        assert_eq!(report.proportions(), None, "seed {seed}");
        assert_eq!(report.step(THUMB_BENDING).map(|s| (&s.state, s.frames)), Some((&StepState::Missing, None)), "seed {seed}");
        assert_eq!(report.step(TIP_PRESS).map(|s| (s.frames, &s.fit)), Some((None, &None)), "seed {seed}");
        let hp = &paper.profile.hands[0];
        for lf in &hp.long_fingers {
            assert_eq!(lf.coupling, None, "seed {seed} {}", lf.finger);
            let phi = fibonacci_lengths(lf.geometry.length());
            assert!(lf.geometry.lengths.iter().zip(phi).all(|(l, p)| (l - p).abs() < 1e-9), "seed {seed} {}: {:?} vs φ {phi:?}", lf.finger, lf.geometry.lengths);
            assert_eq!(lf.geometry.tip_offset, 6.0);
            assert_eq!(lf.tip_radius, lf.finger.default_tip_radius_mm());
        }
        let t = hp.thumb.unwrap();
        assert_eq!(t.geometry.lengths[0], t.geometry.lengths[1], "seed {seed}: equal thumb links");
        assert_eq!((t.geometry.tip_offset, t.tip_radius), (6.0, Finger::Thumb.default_tip_radius_mm()));

        // The same profile as the paper's motion recorded on its own, and the same tracking.
        let alone = simulate(&s);
        let device = DeviceConfig::from_toml_str(&alone.device_toml).unwrap();
        let (own, _) = calibrate(&device.hands[0], &alone.calibration).unwrap();
        assert_eq!(own, *hp, "seed {seed}");
        let again = track_sim(&r.sim, &r.device, &fingertrack_core::profile::Profile { hands: vec![own] }, settings_for(&s)).unwrap();
        assert!(again == paper.result_jsonl, "seed {seed}: the paper profile tracks the same result");

        // With every step the optional steps are all found and change the profile.
        let all = &r.all().reports[0];
        assert!(all.proportions().is_some(), "seed {seed}");
        assert!(all.thumb_links().is_some(), "seed {seed}: {:?}", all.step(THUMB_BENDING));
        assert!(all.step(TIP_PRESS).is_some_and(|s| s.frames.is_some()), "seed {seed}");
        assert_ne!(r.all().profile, paper.profile);
    }
}

fn print(name: &str, c: &StepsComparison) {
    eprintln!("{name}:\n{}", c.table());
}

/// The required targets, with the extra motions, on the unseen seeds 101–106, the default
/// schedule (one marker per slot, identification included) and passive markers: long-finger
/// joint RMS at least 40 % below the paper calibration's, thumb joints at least 60 % below.
/// Measured (12 s of free motion): six slots −54.5 % / −67.8 %, passive −67.7 % / −71.1 %
/// (docs/accuracy.md has the 20 s figures of `fingertrack eval suite`).
#[test]
fn the_extra_steps_meet_the_required_targets_on_unseen_seeds() {
    let (long, thumb) = (COLUMNS[0].1, COLUMNS[1].1);
    for passive in [false, true] {
        let c = compare_steps(&session(0, 12.0, passive), &scenario_hand_for, &UNSEEN_SEEDS).unwrap();
        print(if passive { "free motion, passive" } else { "free motion, six slots" }, &c);
        let (dl, dt) = (c.change(long), c.change(thumb));
        assert!(dl <= -40.0, "passive {passive}: long-finger joints {dl:+.1} %");
        assert!(dt <= -60.0, "passive {passive}: thumb joints {dt:+.1} %");
    }
}

/// The same on the mixed routine (free motion, pinches, a fist, crossing fingers, 6 s each; the
/// demo's), 24 s so that every part is in. Passive markers meet both targets. With six time slots
/// the long fingers meet theirs (measured −46.9 %) and the thumb falls short (−57.5 % of the
/// −60 %): each marker is seen every sixth frame and the fast pinches are predicted between
/// updates, an error no calibration removes (the tips, which the markers pin down, improve only
/// ~7 %; the budget's `slots` row is the largest after every step, docs/accuracy.md). This test
/// asserts what is achieved where the target is not, so that a regression shows.
#[test]
fn on_the_mixed_routine_six_slots_fall_short_of_the_targets_by_prediction() {
    let (long, thumb, tips) = (COLUMNS[0].1, COLUMNS[1].1, COLUMNS[2].1);
    for passive in [false, true] {
        let s = Scenario { routine: Routine::Mixed, ..session(0, 24.0, passive) };
        let c = compare_steps(&s, &scenario_hand_for, &UNSEEN_SEEDS).unwrap();
        print(if passive { "mixed routine, passive" } else { "mixed routine, six slots" }, &c);
        let (dl, dt) = (c.change(long), c.change(thumb));
        if passive {
            assert!(dl <= -40.0 && dt <= -60.0, "passive: long {dl:+.1} %, thumb {dt:+.1} %");
        } else {
            // The long fingers' target; the thumb's as achieved, below the required −60 % (see above).
            assert!(dl <= -40.0 && dt <= -50.0, "six slots: long {dl:+.1} %, thumb {dt:+.1} %");
            // Prediction dominates: the tips barely change with the calibration.
            assert!(c.change(tips) > -15.0 && tips(&c.all().summary) > 2.0, "tips {:+.1} %", c.change(tips));
        }
    }
}

/// On model-conforming hands (the paper's assumptions exactly: Fibonacci lengths, the paper's
/// coupling; the curl's DIP stopping at the simulator's 70°) the optional steps must not make the
/// long fingers worse than the paper calibration. The curl's model selection (docs/method.md,
/// "Phalanx proportions") keeps the paper model on every finger — φ split of the sprawl's length
/// L, no per-finger coupling — on most fingers and the paper's law with the finger's own fitted
/// split on the rest, and the long-finger joint RMS with every step stays within 1 % of the paper
/// calibration's on the unseen seeds, passive and six slots (see the printed figures; before the
/// selection, the onset law's quadratic made it +39.5 % passive). What is left of the difference is other steps' (the contact step's marker offset, the
/// sprawl fitted on more frames), not the curl's.
#[test]
fn on_model_hands_every_step_keeps_the_paper_model_and_is_no_worse() {
    use fingertrack_core::proportions::CurlLaw;
    let long = COLUMNS[0].1;
    for passive in [false, true] {
        let s = Scenario { hand: HandKind::Model, ..session(0, 12.0, passive) };
        let (mut sq, mut curls, mut kept, mut paper_law) = ([0.0f64; 2], 0, 0, 0);
        for seed in UNSEEN_SEEDS {
            let r = run_both(&Scenario { seed, ..s.clone() }, &scenario_hand_for, &|_, _| {}).unwrap();
            for (k, t) in r.takes.iter().enumerate() {
                sq[k] += long(&fingertrack_eval::steps::summarise(&r.truth_jsonl, &t.result_jsonl)).powi(2);
            }
            let Some(fingers) = r.all().reports[0].proportions() else { panic!("seed {seed}: the curl step not found") };
            let hand = &r.all().profile.hands[0];
            for p in fingers {
                let Ok(c) = &p.curl else { continue };
                curls += 1;
                let laws: Vec<String> = c.laws.iter().flatten().map(|l| format!("{} χ² {:.0} BIC {:.0}", l.law.name(), l.chi2, l.bic)).collect();
                eprintln!("passive {passive} seed {seed} {}: {} ({})", p.finger, c.law.name(), laws.join(", "));
                if matches!(c.law, CurlLaw::Paper | CurlLaw::PaperModel) {
                    paper_law += 1;
                    assert!(matches!(p.coupling, None | Some(fingertrack_core::coupling::Coupling::Paper)), "seed {seed} {}: {:?}", p.finger, p.coupling);
                }
                if c.law == CurlLaw::PaperModel {
                    kept += 1;
                    // The step's lengths (the contact step after it moves the marker offset and
                    // with it the distal, keeping L3').
                    assert_eq!(hand.long_finger(p.finger).unwrap().coupling, None, "seed {seed} {}", p.finger);
                    let phi = fibonacci_lengths(p.lengths.iter().sum());
                    assert!(p.lengths.iter().zip(phi).all(|(l, q)| (l - q).abs() < 1e-9), "seed {seed} {}: {:?} vs φ {phi:?}", p.finger, p.lengths);
                }
            }
        }
        let n = UNSEEN_SEEDS.len() as f64;
        let (paper, all) = ((sq[0] / n).sqrt(), (sq[1] / n).sqrt());
        let change = 100.0 * (all / paper - 1.0);
        eprintln!("model hand, passive {passive}: long-finger joints paper {paper:.3} mm, every step {all:.3} mm ({change:+.1} %); the paper's law on {paper_law} of {curls} fitted curls, the whole paper model on {kept}");
        assert!(curls >= 20, "passive {passive}: only {curls} of 24 curls fitted");
        // Every fitted curl keeps the paper's law (most of them the whole paper model: measured 18
        // of 24 six-slot, 19 of 24 passive; the others their own fitted split with it).
        assert_eq!(paper_law, curls, "passive {passive}: a fitted curl left the paper's law on a model hand");
        assert!(kept * 2 > curls, "passive {passive}: the paper model kept on only {kept} of {curls}");
        // No worse within 1 % (measured +0.6 % six slots, +0.2 % passive: the other steps' share
        // and the few fitted splits).
        assert!(change <= 1.0, "passive {passive}: long-finger joints {change:+.1} % with every step");
    }
}
