//! simulate → calibrate → track in one process, as `fingertrack simulate | calibrate | track`
//! would do it, with the truth and the result as JSON Lines text.
//!
//! **Which hand**: every run takes a [`HandSource`], the function that draws the simulated hand
//! from a scenario. [`scenario_hand_for`] draws the scenario's own kind ([`Scenario::hand`]: the
//! model hand or a realistic one with its [`Realism`](fingertrack_sim::Realism), the very hand
//! `fingertrack_sim::simulate` draws), so the error budget can switch one realistic feature off
//! by changing the scenario; [`model_hand_for`] always draws the model-conforming hand.

use fingertrack_core::calibrate::{CalibrationReport, calibrate};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::write_jsonl;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{Rng, Scenario, SimHand, Simulation, model_hand, simulate_hand};

/// Draws the simulated hand of a scenario.
pub type HandSource = dyn Fn(&Scenario) -> SimHand;

/// The model-conforming hand `fingertrack_sim::simulate` draws from the scenario (its side,
/// scale, offsets and seed, the hand's own random stream).
pub fn model_hand_for(s: &Scenario) -> SimHand {
    model_hand(s.side, s.scale, s.tip_offset_mm, s.thumb_nail_mm, &mut Rng::stream(s.seed, 1))
}

/// The hand of the scenario's kind ([`Scenario::hand`]) that `fingertrack_sim::simulate` draws
/// (same side, scale, offsets and hand stream).
pub fn scenario_hand_for(s: &Scenario) -> SimHand {
    s.hand.draw(s.side, s.scale, s.tip_offset_mm, s.thumb_nail_mm, &mut Rng::stream(s.seed, 1))
}

/// Simulates a scenario with the hand a source draws.
pub fn simulate_with(s: &Scenario, hand: &HandSource) -> Simulation {
    simulate_hand(s, hand(s))
}

/// The device file of a simulation, parsed.
pub fn device_of(sim: &Simulation) -> Result<DeviceConfig, String> {
    DeviceConfig::from_toml_str(&sim.device_toml).map_err(|e| format!("simulated device file: {e}"))
}

/// Calibrates every hand of the simulation from its own calibration recording.
pub fn calibrate_sim(sim: &Simulation, device: &DeviceConfig) -> Result<(Profile, Vec<CalibrationReport>), String> {
    let mut hands = Vec::new();
    let mut reports = Vec::new();
    for (hand, cal) in device.hands.iter().zip(&sim.calibrations) {
        let (p, r) = calibrate(hand, &cal.frames).map_err(|e| format!("hand {:?}: {e}", hand.name))?;
        hands.push(p);
        reports.push(r);
    }
    Ok((Profile { hands }, reports))
}

/// Tracks the simulation's tracking frames; the result as JSON Lines (the `track` writer).
pub fn track_sim(sim: &Simulation, device: &DeviceConfig, profile: &Profile, settings: TrackerSettings) -> Result<Vec<u8>, String> {
    let mut tracker = Tracker::new(device, profile, settings).map_err(|e| e.to_string())?;
    let mut result = tracker.new_result();
    let mut out = Vec::with_capacity(1800 * sim.tracking.len());
    for frame in &sim.tracking {
        tracker.process(frame, &mut result);
        write_jsonl(&mut out, &result);
    }
    Ok(out)
}

/// The truth of the tracking frames as JSON Lines (what `fingertrack simulate` writes as `truth.jsonl`).
pub fn truth_jsonl(sim: &Simulation) -> Vec<u8> {
    let mut out = Vec::with_capacity(1800 * sim.truth.len());
    for r in &sim.truth {
        write_jsonl(&mut out, r);
    }
    out
}

/// The tracker's settings for a scenario (its frame rate; everything else the defaults).
pub fn settings_for(s: &Scenario) -> TrackerSettings {
    TrackerSettings { frame_rate_hz: s.rate_hz, ..TrackerSettings::default() }
}

/// One whole run.
#[derive(Clone, Debug)]
pub struct Run {
    pub sim: Simulation,
    pub device: DeviceConfig,
    pub profile: Profile,
    pub truth_jsonl: Vec<u8>,
    pub result_jsonl: Vec<u8>,
}

/// simulate → calibrate → (`adjust` the profile) → track. `adjust` lets the error budget put
/// parts of the truth into the calibrated profile; pass `|_, _| {}` for a plain run.
pub fn run(s: &Scenario, hand: &HandSource, adjust: &dyn Fn(&Simulation, &mut Profile)) -> Result<Run, String> {
    let sim = simulate_with(s, hand);
    let device = device_of(&sim)?;
    let (mut profile, _) = calibrate_sim(&sim, &device)?;
    adjust(&sim, &mut profile);
    let result_jsonl = track_sim(&sim, &device, &profile, settings_for(s))?;
    let truth_jsonl = truth_jsonl(&sim);
    Ok(Run { sim, device, profile, truth_jsonl, result_jsonl })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_hand_source_is_the_simulators_own_hand() {
        let s = Scenario { seed: 7, tracking_s: 0.5, calibration_s: 1.0, ..Scenario::default() };
        assert_eq!(simulate_with(&s, &model_hand_for), fingertrack_sim::simulate(&s));
        assert_eq!(simulate_with(&s, &scenario_hand_for), fingertrack_sim::simulate(&s));
    }

    #[test]
    fn the_scenario_hand_source_draws_the_scenarios_kind() {
        use fingertrack_sim::{HandKind, Realism};
        let s = Scenario { seed: 3, tracking_s: 0.5, calibration_s: 1.0, hand: HandKind::Realistic(Realism::FULL), ..Scenario::default() };
        let sim = simulate_with(&s, &scenario_hand_for);
        assert_eq!(sim, fingertrack_sim::simulate(&s));
        assert_eq!(sim.hand.anatomy.as_ref().map(|a| a.realism), Some(Realism::FULL));
        // A realistic thumb has the published, unequal links (metacarpal ≈ 1.5 × proximal).
        let t = sim.hand.thumb.unwrap();
        assert!(t.lengths[0] > 1.1 * t.lengths[1], "{:?}", t.lengths);
        // The model source ignores the kind.
        assert_eq!(simulate_with(&s, &model_hand_for).hand.anatomy, None);
    }
}
