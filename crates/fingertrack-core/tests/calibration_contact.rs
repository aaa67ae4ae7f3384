//! The contact step end to end (the paper's two open problems, marker offset and
//! tip radius): realistic hands whose tip markers sit at their own offsets (±1.5 mm around the
//! device's nominal 6 mm) and whose tips have their own radii, recorded with the simulator's
//! contact phase (pads pressed on a table, then thumb–finger pinches) at its default noise; the
//! calibrator finds the step by itself, fits every offset and radius, and the profile carries them
//! into the JSONL tip and the `gl` radius.

use fingertrack_eval::accuracy::Accuracy;
use fingertrack_core::calibrate::calibrate_device;
use fingertrack_core::device::parse_slot_schedule;
use fingertrack_core::calibrate::calibrate as core_calibrate;
use fingertrack_core::calibrate::TIP_PRESS;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::Finger;
use fingertrack_sim::{HandKind, Realism, Scenario, Simulation, simulate};

const ONE_PER_SLOT: &str = "thumb_tip;thumb_nail;index;middle;ring;little";
const CONTACT_S: f64 = 27.0;

fn scenario_of(seed: u64, contact_s: f64, realism: Realism) -> Scenario {
    Scenario {
        seed,
        hand: HandKind::Realistic(realism),
        rate_hz: 60.0,
        tracking_s: 12.0,
        calibration_contact_s: contact_s,
        slots: parse_slot_schedule(ONE_PER_SLOT).unwrap(),
        ..Scenario::default()
    }
}

fn calibrate(sim: &Simulation) -> (DeviceConfig, Profile) {
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_device(&device, &sim.calibration).expect("calibration succeeds").0;
    (device, profile)
}

fn track(sim: &Simulation, device: &DeviceConfig, profile: &Profile) -> Accuracy {
    Accuracy::of_tracking(device, profile, &sim.tracking, &sim.truth).unwrap()
}

/// (offset, radius) of a finger in a profile.
fn tip_of(profile: &Profile, f: Finger) -> (f64, f64, f64) {
    let h = &profile.hands[0];
    match f {
        Finger::Thumb => {
            let t = h.thumb.unwrap();
            (t.geometry.tip_offset, t.tip_radius, t.geometry.lengths[2])
        }
        _ => {
            let l = h.long_finger(f).unwrap();
            (l.geometry.tip_offset, l.tip_radius, l.geometry.lengths[2])
        }
    }
}

/// Fitted radius and offset within 1 mm of the truth for every finger, several seeds, one marker
/// per slot at 60 Hz and passive markers, on fully realistic strapped hands and on hands that
/// follow the model except for their markers, and within 3 reported SDs of it; every finger
/// applied on the realistic hands, and on the model hands every finger whose reported SDs are
/// within the 0.5 mm that applying needs (4 of their 20 fingers are not: the little fingers of
/// seeds 51, 52 and 54 and the index of seed 52 report 0.50–0.68 mm, their radii resting on the
/// table's tilt across the hand, and keep the nominal offset and default radius); in the
/// profile what was applied, else the nominal; the tip error of the tracking take (JSONL `tip`
/// against the true finger end) with the step against without it (the nominal offset), printed,
/// lower for every seed; everything the earlier steps measure unchanged by the step (distal +
/// offset kept).
#[test]
fn contact_step_measures_offsets_and_radii_and_lowers_the_tip_error() {
    let markers_only = Realism { markers: true, ..Realism::NONE };
    for (realism, name, cases) in [
        (Realism::STRAPPED, "realistic", [(41u64, false), (42, false), (43, false), (44, true)]),
        (markers_only, "markers only", [(51, false), (52, false), (53, false), (54, true)]),
    ] {
    let (mut before_sum, mut after_sum, mut worst_r, mut worst_o, mut runs) = (0.0, 0.0, 0.0f64, 0.0f64, 0.0);
    for (seed, passive) in cases {
        let mut with = scenario_of(seed, CONTACT_S, realism);
        let mut plain = scenario_of(seed, 0.0, realism);
        if passive {
            with = with.passive();
            plain = plain.passive();
        }
        let (sim, sim_plain) = (simulate(&with), simulate(&plain));
        let (device, profile) = calibrate(&sim);
        let (_, profile_plain) = calibrate(&sim_plain);
        let report = core_calibrate(&device.hands[0], &sim.calibration).unwrap().1;
        let Some(fit) = report.contact() else { panic!("seed {seed}: contact step not fitted:\n{report}") };
        eprint!("{name} seed {seed}{}:\n{report}", if passive { " passive" } else { "" });
        for f in Finger::ALL {
            let (o, r, distal) = tip_of(&profile, f);
            let (o_plain, r_plain, distal_plain) = tip_of(&profile_plain, f);
            let (true_o, true_r) = (sim.hand.tip_offset(f).unwrap(), sim.hand.tip_radius(f));
            let tip = fit.tips.iter().find(|t| t.finger == f).unwrap_or_else(|| panic!("seed {seed}: no fit for the {f}"));
            let (fit_r, fit_o) = (tip.radius_mm, tip.measured_offset_mm);
            eprintln!(
                "  {f:<6}: true o {true_o:.2} r {true_r:.2}; fitted o {fit_o:.2} ± {:.2} r {fit_r:.2} ± {:.2} mm{}",
                tip.offset_sd_mm,
                tip.radius_sd_mm,
                if tip.applied { "" } else { ", not applied" }
            );
            assert!((fit_r - true_r).abs() < 1.0, "seed {seed} {f}: radius {fit_r:.2} vs {true_r:.2}");
            assert!((fit_o - true_o).abs() < 1.0, "seed {seed} {f}: offset {fit_o:.2} vs {true_o:.2}");
            assert!((fit_r - true_r).abs() <= 3.0 * tip.radius_sd_mm && (fit_o - true_o).abs() <= 3.0 * tip.offset_sd_mm, "seed {seed} {f}: error beyond 3 reported SDs");
            let precise = tip.radius_sd_mm <= 0.5 && tip.offset_sd_mm <= 0.5;
            assert!(tip.applied == precise && (tip.applied || name == "markers only"), "seed {seed} {f}: applied {} with SDs {:.2}, {:.2}\n{report}", tip.applied, tip.radius_sd_mm, tip.offset_sd_mm);
            if tip.applied {
                assert_eq!((o, r), (tip.offset_mm, tip.radius_mm), "seed {seed} {f}");
            } else {
                assert_eq!((o, r), (6.0, f.default_tip_radius_mm()), "seed {seed} {f}");
            }
            worst_r = worst_r.max((fit_r - true_r).abs());
            worst_o = worst_o.max((fit_o - true_o).abs());
            // Without the step: the nominal offset and the default radius.
            assert_eq!((o_plain, r_plain), (6.0, f.default_tip_radius_mm()), "seed {seed} {f}");
            // distal + offset is what the sprawl / circling measured: the step keeps it (the fits
            // before the step lose the few frames between the step's detected and true start).
            assert!((distal + o - distal_plain - o_plain).abs() < 0.05, "seed {seed} {f}: {} vs {}", distal + o, distal_plain + o_plain);
        }
        // The earlier steps see the frames they saw without the contact phase (less the few
        // between the step's detected and true start): the same geometry within 0.1 mm / 0.05°,
        // the thumb's CMC (whose circling ends right before the step) within 0.25 mm.
        let (h, hp) = (&profile.hands[0], &profile_plain.hands[0]);
        assert!((h.hand_in_target.translation - hp.hand_in_target.translation).length() < 0.1, "seed {seed}");
        assert!(h.hand_in_target.rotation.z_axis.angle_between(hp.hand_in_target.rotation.z_axis).to_degrees() < 0.05, "seed {seed}");
        for (a, b) in h.long_fingers.iter().zip(&hp.long_fingers) {
            assert!((a.geometry.mcp - b.geometry.mcp).length() < 0.1, "seed {seed} {}: MCP moved {:.3} mm", a.finger, (a.geometry.mcp - b.geometry.mcp).length());
            assert!((a.geometry.length() + a.geometry.tip_offset - b.geometry.length() - b.geometry.tip_offset).abs() < 0.05, "seed {seed} {}", a.finger);
        }
        let cmc_moved = (h.thumb.unwrap().geometry.cmc - hp.thumb.unwrap().geometry.cmc).length();
        assert!(cmc_moved < 0.25, "seed {seed}: thumb CMC moved {cmc_moved:.3} mm");
        // The same tracking take with both profiles.
        let tip_rms = |p: &Profile| {
            let acc = track(&sim, &device, p);
            let v: Vec<f64> = Finger::ALL.iter().map(|f| acc.rms(*f, 3).unwrap()).collect();
            (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
        };
        let (before, after) = (tip_rms(&profile_plain), tip_rms(&profile));
        eprintln!("{name} seed {seed}: tip RMS nominal offset {before:.3} mm, contact step {after:.3} mm");
        assert!(after < before, "{name} seed {seed}: tip RMS {after:.3} mm with the step vs {before:.3} mm without");
        before_sum += before;
        after_sum += after;
        runs += 1.0;
    }
    let (before, after) = (before_sum / runs, after_sum / runs);
    eprintln!("{name}: mean tip RMS without the step {before:.3} mm, with it {after:.3} mm; worst radius error {worst_r:.2} mm, offset {worst_o:.2} mm");
    assert!(after < before, "{name}: mean tip RMS {after:.3} mm with the step vs {before:.3} mm without");
    }
}

/// Without the contact phase the calibration is what it was: the report says the step is not in
/// the recording and how to add it, every offset is the device's, every radius the default.
#[test]
fn without_the_step_nothing_changes() {
    let sim = simulate(&Scenario { seed: 45, rate_hz: 60.0, tracking_s: 1.0, ..Scenario::default() });
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let (profile, report) = core_calibrate(&device.hands[0], &sim.calibration).unwrap();
    assert_eq!(report.step(TIP_PRESS).map(|s| (s.frames, &s.fit)), Some((None, &None)));
    assert!(report.to_string().contains("contact: not in the recording"), "{report}");
    for f in &profile.long_fingers {
        assert_eq!((f.geometry.tip_offset, f.tip_radius), (6.0, f.finger.default_tip_radius_mm()));
    }
    let t = profile.thumb.unwrap();
    assert_eq!((t.geometry.tip_offset, t.tip_radius), (6.0, 10.0));
}

/// No false contact step in recordings without one: model and realistic hands, one marker per
/// slot and passive, with and without the thumb-bending step, a moving and a still hand target,
/// several seeds, default and short (3 s) calibrations.
#[test]
fn recordings_without_the_step_never_show_one() {
    let mut checked = 0;
    for seed in 60..68u64 {
        for (hand, passive, bend, still, calibration_s) in [
            (HandKind::Model, false, 0.0, false, 14.0),
            (HandKind::Realistic(Realism::FULL), true, 0.0, false, 14.0),
            (HandKind::Realistic(Realism::STRAPPED), false, 5.0, false, 3.0),
            (HandKind::Model, true, 0.0, true, 14.0),
        ] {
            let mut s = Scenario { seed, hand, rate_hz: 60.0, tracking_s: 0.2, calibration_s, calibration_thumb_bend_s: bend, room_motion: !still, slots: parse_slot_schedule(ONE_PER_SLOT).unwrap(), ..Scenario::default() };
            if passive {
                s = s.passive();
            }
            let sim = simulate(&s);
            let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
            if let Ok((_, report)) = core_calibrate(&device.hands[0], &sim.calibration) {
                assert_eq!(report.step(TIP_PRESS).map(|s| (s.frames, &s.fit)), Some((None, &None)), "seed {seed} {hand:?}:\n{report}");
                checked += 1;
            }
        }
    }
    assert!(checked >= 28, "{checked} calibrations checked");
}
