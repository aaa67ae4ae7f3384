//! Phalanx proportions and per-finger coupling from the optional DIP-hold and curl calibration
//! step, end to end on simulated realistic hands: the simulator's phase 4
//! (`calibration_curl_s`), found in the recording by `calibrate` itself, fitted and applied.
//! Seeds 41–48 were not used while tuning the first fit (tuned on the unit tests' synthetic
//! fingers only); the 110° curl and the DIP limit were chosen on
//! them (seeds 43–48) and checked on seeds 51–62, see docs/method.md.

use fingertrack_eval::accuracy::Accuracy;
use fingertrack_core::device::parse_slot_schedule;
use fingertrack_core::calibrate::calibrate;
use fingertrack_core::coupling::Coupling;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::long_finger::fibonacci_lengths;
use fingertrack_core::profile::{HandProfile, Profile};
use fingertrack_core::proportions::law_dip;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{CalibrationPhase, HandKind, Realism, Scenario, Simulation, simulate};

const ONE_PER_SLOT: &str = "thumb_tip;thumb_nail;index;middle;ring;little";
const CURL_S: f64 = 40.0;

fn scenario(seed: u64, hand: HandKind, passive: bool) -> Scenario {
    let s = Scenario { seed, hand, tracking_s: 12.0, slots: parse_slot_schedule(ONE_PER_SLOT).unwrap(), ..Scenario::default() };
    if passive { s.passive() } else { s }
}

fn calibrated(sim: &Simulation) -> (DeviceConfig, HandProfile, fingertrack_core::calibrate::CalibrationReport) {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let (profile, report) = calibrate(&device.hands[0], &sim.calibration).expect("calibration succeeds");
    (device, profile, report)
}

fn track(sim: &Simulation, device: &DeviceConfig, hand: &HandProfile) -> Accuracy {
    let profile = Profile { hands: vec![hand.clone()] };
    let mut tracker = Tracker::new(device, &profile, TrackerSettings::default()).unwrap();
    let mut result = tracker.new_result();
    let mut acc = Accuracy::default();
    for (frame, truth) in sim.tracking.iter().zip(&sim.truth) {
        tracker.process(frame, &mut result);
        acc.add(truth, &result);
    }
    acc
}

/// Without the step (the paper's calibration motion only) the profile is the paper model's: φ
/// proportions of each finger's length, no per-finger coupling, the step reported as not found;
/// with it the sprawl's fits are unchanged (the same base joints and lengths L to 0.05 mm: the
/// step's frames are cut off before the arc fits).
#[test]
fn without_the_step_the_profile_is_the_paper_model() {
    for seed in [41u64, 42] {
        let plain = scenario(seed, HandKind::Realistic(Realism::FULL), false);
        let sim = simulate(&plain);
        let (_, hand, report) = calibrated(&sim);
        assert_eq!(report.proportions(), None, "seed {seed}");
        for lf in &hand.long_fingers {
            assert_eq!(lf.coupling, None);
            assert_eq!(lf.geometry.lengths, fibonacci_lengths(lf.geometry.length()), "seed {seed} {}", lf.finger);
        }
        let sim_curl = simulate(&Scenario { calibration_curl_s: CURL_S, ..plain });
        let (_, with, report) = calibrated(&sim_curl);
        assert!(report.proportions().is_some(), "seed {seed}: {report}");
        for (a, b) in hand.long_fingers.iter().zip(&with.long_fingers) {
            assert!((a.geometry.length() - b.geometry.length()).abs() < 0.05, "seed {seed} {}: L {} vs {}", a.finger, a.geometry.length(), b.geometry.length());
            assert!((a.geometry.mcp - b.geometry.mcp).length() < 0.05, "seed {seed} {}", a.finger);
        }
    }
}

/// The paper-model profile of the same calibration: φ split, the hand's (paper) coupling.
fn paper_model(hand: &HandProfile) -> HandProfile {
    let mut h = hand.clone();
    for lf in &mut h.long_fingers {
        lf.geometry.lengths = fibonacci_lengths(lf.geometry.length());
        lf.coupling = None;
    }
    h
}

/// Each long finger's proximal, middle and distal within 5 % of the simulated ones with passive
/// markers (8 % with one marker per slot, see below), on fully realistic hands and on hands
/// realistic in lengths and coupling only, default noise (0.25 mm), 120 Hz, a 40 s step; the fitted coupling's DIP-from-PIP error over PIP 0–100°
/// printed against the paper's and bounded; the long-finger joint RMS with the step against the
/// paper model printed and required to drop.
#[test]
fn curl_step_measures_proportions_and_lowers_the_error() {
    let lengths_coupling = HandKind::Realistic(Realism { lengths: true, coupling: true, ..Realism::NONE });
    let full = HandKind::Realistic(Realism::FULL);
    let (mut worst, mut before_sum, mut after_sum, mut runs) = ([0.0f64; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
    let (mut fit_err_sum, mut paper_err_sum, mut n_err) = (0.0, 0.0, 0.0);
    let (mut fallbacks, mut coupling_fallbacks) = (0, 0);
    let mut cases = vec![(43u64, full, false), (44, full, true), (45, lengths_coupling, false), (46, lengths_coupling, true), (47, full, false), (48, lengths_coupling, true)];
    // Other seeds on request (docs/method.md's check): PROPORTIONS_SEEDS=51,52,… (even seeds fully
    // realistic, odd ones lengths+coupling), one marker per slot or, with PROPORTIONS_PASSIVE=1, passive.
    if let Ok(list) = std::env::var("PROPORTIONS_SEEDS") {
        let passive = std::env::var("PROPORTIONS_PASSIVE").is_ok();
        cases = list.split(',').map(|x| x.trim().parse::<u64>().expect("PROPORTIONS_SEEDS: comma-separated seeds")).map(|s| (s, if s % 2 == 0 { full } else { lengths_coupling }, passive)).collect();
    }
    for (seed, kind, passive) in cases {
        let name = if kind == full { "full" } else { "lengths+coupling" };
        let slots = if passive { "passive" } else { "6-slot" };
        let sim = simulate(&Scenario { calibration_curl_s: CURL_S, ..scenario(seed, kind, passive) });
        assert!(sim.calibration_phases.contains(&CalibrationPhase::DipHold) && sim.calibration_phases.contains(&CalibrationPhase::Curl));
        let (device, hand, report) = calibrated(&sim);
        let Some(fingers) = report.proportions() else { panic!("seed {seed}: step not found\n{report}") };
        let anatomy = sim.hand.anatomy.as_ref().unwrap();
        for (k, (finger, truth)) in sim.hand.long_fingers.iter().enumerate() {
            let lf = hand.long_finger(*finger).unwrap();
            let p = fingers.iter().find(|p| p.finger == *finger).unwrap();
            if !(p.hold.is_ok() && p.curl.is_ok()) {
                // One marker per slot may leave a part undetermined (the fallback says why); passive may not.
                eprintln!("{name} {slots} seed {seed} {finger:<6}: fell back: {:?} / {:?}", p.hold.as_ref().err(), p.curl.as_ref().err());
                assert!(!passive, "seed {seed} {finger}: {report}");
                fallbacks += 1;
                continue;
            }
            let got = lf.geometry.lengths;
            let rel: Vec<f64> = (0..3).map(|i| (got[i] / truth.lengths[i] - 1.0) * 100.0).collect();
            let c = p.curl.as_ref().unwrap();
            eprintln!(
                "{name} {slots} seed {seed} {finger:<6}: true {:.1}/{:.1}/{:.1}, fitted {:.1}/{:.1}/{:.1} mm ({:+.1}/{:+.1}/{:+.1} %), SD {:.2}/{:.2}; {} law; onset k {:.2} (true {:.2}) ± {:.2}, p0 {:.0}° (true {:.0}°)",
                truth.lengths[0], truth.lengths[1], truth.lengths[2], got[0], got[1], got[2], rel[0], rel[1], rel[2], c.length_sd[0], p.hold.as_ref().unwrap().outer_sd_mm, c.law.name(),
                c.ratio, anatomy.long[k].drawn_coupling.ratio, c.ratio_sd, c.onset_deg, anatomy.long[k].drawn_coupling.passive_pip.to_degrees()
            );
            for r in &rel {
                worst[passive as usize] = worst[passive as usize].max(r.abs());
            }
            // The coupling against the simulator's own law, as DIP from PIP over 0–100°.
            let law = anatomy.long[k].drawn_coupling;
            let l3 = truth.lengths[2] + truth.tip_offset;
            let err = |cpl: &Coupling| {
                let e: Vec<f64> = (0..=100).map(|d| {
                    let pip = (d as f64).to_radians();
                    (law_dip(cpl, truth.lengths[0], truth.lengths[1], l3, pip) - law.dip(pip)).to_degrees()
                }).collect();
                ((e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt(), e.iter().fold(0.0f64, |m, x| m.max(x.abs())))
            };
            let Some(own) = lf.coupling else {
                // An undetermined law keeps the hand's coupling, and the report says so (one
                // marker per slot only: passive may not).
                eprintln!("    coupling: undetermined (k ± {:.2}), the hand's kept", c.ratio_sd);
                assert!(!passive && c.coupling.is_none() && c.ratio_sd > fingertrack_core::proportions::MAX_RATIO_SD, "seed {seed} {finger}: {c:?}");
                coupling_fallbacks += 1;
                continue;
            };
            let ((fit_rms, fit_max), (paper_rms, paper_max)) = (err(&own), err(&Coupling::Paper));
            eprintln!("    coupling DIP error over PIP 0–100°: fitted rms {fit_rms:.1}° max {fit_max:.1}°, paper rms {paper_rms:.1}° max {paper_max:.1}°");
            assert!(fit_rms < 15.0 && fit_rms < paper_rms, "seed {seed} {finger}: fitted coupling DIP rms {fit_rms:.1}° (paper {paper_rms:.1}°)");
            fit_err_sum += fit_rms;
            paper_err_sum += paper_rms;
            n_err += 1.0;
        }
        let before = track(&sim, &device, &paper_model(&hand)).long_finger_rms().unwrap();
        let after = track(&sim, &device, &hand).long_finger_rms().unwrap();
        eprintln!("{name} {slots} seed {seed}: long-finger joint RMS paper model {before:.3} mm, with the step {after:.3} mm ({:+.0} %)", 100.0 * (after / before - 1.0));
        let i = passive as usize;
        before_sum[i] += before;
        after_sum[i] += after;
        runs[i] += 1.0;
    }
    eprintln!("worst phalanx error 6-slot {:.2} %, passive {:.2} %; mean coupling DIP rms fitted {:.1}°, paper {:.1}°", worst[0], worst[1], fit_err_sum / n_err, paper_err_sum / n_err);
    for (i, slots) in ["6-slot", "passive"].iter().enumerate().filter(|(i, _)| runs[*i] > 0.0) {
        let (b, a) = (before_sum[i] / runs[i], after_sum[i] / runs[i]);
        eprintln!("{slots}: mean long-finger joint RMS paper model {b:.3} mm, with the step {a:.3} mm ({:+.0} %)", 100.0 * (a / b - 1.0));
        assert!(a < 0.85 * b, "{slots}: {a:.3} mm with the step vs {b:.3} mm");
    }
    // Passive (every marker every frame): within the required 5 % (2.5 % measured). One marker per
    // slot sees each marker in a sixth of the frames (~85 samples per finger's 5 s DIP hold, L3' SD
    // ~0.3 mm, which the middle phalanx takes in full; ~390 curl samples, L1 SD 0.2–0.6 mm), and
    // the curl's proximal/middle split then has a second, nearly as good minimum with a late DIP
    // onset (seeds 45 and 47: −6.0 % and −7.1 %): the bound there is 8 %, see docs/method.md.
    assert!(worst[1] < 5.0, "passive: a phalanx is {:.2} % off", worst[1]);
    assert!(worst[0] < 8.0, "6-slot: a phalanx is {:.2} % off", worst[0]);
    assert!(fallbacks <= 2, "{fallbacks} fingers fell back");
    assert!(coupling_fallbacks <= 1, "{coupling_fallbacks} fingers kept the hand's coupling");
    assert!(fit_err_sum < paper_err_sum, "the fitted couplings are no better than the paper's");
}

/// The curl fit alone on the simulator's own (tilted, fully realistic) finger chains, noiseless,
/// given the true L3': proximal and middle recovered to 0.05 mm (the fit's model is exact for the
/// curl's mean plane; a 3–6° hinge tilt does not bias it).
#[test]
fn curl_fit_is_exact_on_noiseless_realistic_fingers() {
    use fingertrack_core::calibrate::CalibrationLimits;
    use fingertrack_core::long_finger::LongFingerAngles;
    use fingertrack_core::proportions::fit_curl;
    let sim = simulate(&Scenario { calibration_curl_s: CURL_S, ..scenario(43, HandKind::Realistic(Realism::FULL), false) });
    let h = &sim.hand;
    for (k, (finger, g)) in h.long_fingers.iter().enumerate() {
        let law = h.anatomy.as_ref().unwrap().long[k].drawn_coupling;
        let samples: Vec<(u64, glam::DVec3)> = (0..300).map(|i| {
            let pip = 50f64.to_radians() * (1.0 - (i as f64 * 0.05).cos());
            let a = LongFingerAngles { mcp_flexion: 17.5f64.to_radians(), mcp_abduction: h.spread_of(*finger).to_radians(), pip, dip: 0.0 };
            (i as u64, h.long_pose(k, &a).marker)
        }).collect();
        let c = fit_curl(g, g.lengths[2] + g.tip_offset, &samples, &CalibrationLimits::default()).unwrap();
        eprintln!("{finger}: true {:.3?} fitted {:.3?}; k {:.3} (true {:.3}), p0 {:.1}° (true {:.1}°)", g.lengths, c.lengths, c.ratio, law.ratio, c.onset_deg, law.passive_pip.to_degrees());
        assert!((c.lengths[0] - g.lengths[0]).abs() < 0.05 && (c.lengths[1] - g.lengths[1]).abs() < 0.05, "{finger}: {c:?}");
        assert!((c.ratio - law.ratio).abs() < 0.01, "{finger}: {c:?}");
    }
}


