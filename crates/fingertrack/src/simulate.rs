//! `fingertrack simulate`: the simulated session's options, from flags and/or a scenario file
//! (`--scenario FILE.toml`, the keys of [`fingertrack_sim::spec`]; flags override the file), and
//! the command that writes `calib.dtrack`, `track.dtrack`, `device.toml`, `truth.jsonl`. The
//! same options ([`ScenarioArgs`]) drive `fingertrack demo`.

use crate::{CliError, Result, err};
use clap::Args;
use fingertrack_sim::{CalibrationSteps, Scenario, ScenarioSpec, SlotsSpec, SpecError};
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SimulateArgs {
    /// Directory to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Two hands in one stream (right = target 0, left = target 1); also writes calib-left.dtrack.
    #[arg(long)]
    pub two_hands: bool,
    /// A recorded take (e.g. testdata/leap-motion/three-claps.jsonl) instead of simulated motion:
    /// its hands, time stamps and gaps, with a target on the palm and markers on the skeleton;
    /// writes track.dtrack, device.toml, truth.jsonl and profile.toml (made from the skeleton's
    /// bone lengths, no calibration). Takes --slots, --slot-phase, --seed, the noise flags,
    /// --tip-offset-mm and --nail-mm.
    #[arg(long, value_name = "TAKE.jsonl")]
    pub motion: Option<PathBuf>,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// The simulated session. Every option is also a key of a scenario file (`-` written `_`).
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// Scenario file (TOML) with these options as keys (e.g. `rate = 120`, `nail_mm = [10, 7]`);
    /// flags given as well override its values.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// Random seed: the same seed gives the same session [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// "model" (follows the paper's model exactly), "realistic" (published phalanx lengths, own
    /// DIP/PIP coupling, converging flexion planes, twisted thumb) or "realistic-strapped"
    /// (realistic, and each tip marker at its own offset around the nominal one, each finger with
    /// its own tip radius).
    #[arg(long, value_name = "model|realistic|realistic-strapped")]
    pub hand: Option<String>,
    /// What the tracked hand does: free, pinch, fist, crossing, mixed, point, grasp, flick.
    #[arg(long, value_name = "ROUTINE")]
    pub routine: Option<String>,
    /// Speed factor of the routine (2 = twice as fast) [default: 1].
    #[arg(long)]
    pub speed: Option<f64>,
    /// Frame rate of the simulated tracking system (Hz) [default: 60].
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Seconds of tracking [default: 20].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Seconds of the calibration motion (4/7 finger sprawl, 3/7 thumb circling) [default: 14].
    #[arg(long)]
    pub calibration_s: Option<f64>,
    /// Calibration steps after that motion: "paper" (none: the paper's calibration) or "all"
    /// (thumb bending 5 s, DIP hold and curl 40 s, contact 27 s); the --calibration-*-s flags
    /// below override single steps; over a scenario file it sets all three keys.
    #[arg(long, value_name = "paper|all")]
    pub calibration: Option<String>,
    /// Seconds of an optional third calibration phase after it: the thumb bends at its MCP
    /// (0–50°) with its base still, so that calibrate measures the metacarpal and proximal
    /// links separately (0 = none)
    #[arg(long)]
    pub calibration_thumb_bend_s: Option<f64>,
    /// Seconds of an optional fourth calibration phase after the thumb bend: first each long
    /// finger in turn bends its DIP (0–70°) with its middle phalanx held straight, then all long
    /// fingers curl (PIP 0–110°) with the MCPs still, so that calibrate measures each finger's
    /// phalanx proportions and DIP/PIP coupling (0 = none)
    #[arg(long)]
    pub calibration_curl_s: Option<f64>,
    /// Seconds of an optional last calibration phase, the contact step: the straight long fingers'
    /// pads, then the thumb's, on a table, tilted about the pads up to 20°, then the thumb pinching
    /// the index and the middle finger pad to pad, so that calibrate measures every marker offset
    /// and tip radius (0 = none).
    #[arg(long)]
    pub calibration_contact_s: Option<f64>,
    /// Seconds of an optional flat-hand hold before the sprawl: the hand flat on the table,
    /// fingers straight and together, thumb at rest, still, so that calibrate measures the zero
    /// pose of the JSONL angles (docs/output.md) (0 = none)
    #[arg(long)]
    pub calibration_flat_s: Option<f64>,
    /// "right" or "left" [default: right].
    #[arg(long)]
    pub side: Option<String>,
    /// Hand size relative to the adult mean [default: 1].
    #[arg(long)]
    pub scale: Option<f64>,
    /// Marker noise per axis (mm) [default: 0.25].
    #[arg(long)]
    pub noise: Option<f64>,
    /// Hand target position noise per axis (mm) [default: 0.1].
    #[arg(long)]
    pub target_noise_mm: Option<f64>,
    /// Hand target rotation noise, RMS angle (degrees) [default: 0.03].
    #[arg(long)]
    pub target_noise_deg: Option<f64>,
    /// Time-slot schedule: slots separated by ';', markers by ',' (e.g. "thumb_tip,thumb_nail;index,middle;ring,little").
    /// Default: one marker per slot. "passive": every marker in one slot.
    #[arg(long)]
    pub slots: Option<String>,
    /// Frame `fr n` lights slot (n + slot_phase) mod len [default: 0].
    #[arg(long)]
    pub slot_phase: Option<u64>,
    /// Tip marker centre ahead of the finger end (mm) [default: 6].
    #[arg(long)]
    pub tip_offset_mm: Option<f64>,
    /// Thumb nail marker: along the outer phalanx from the IP, above its axis (mm) [default: 10,7].
    #[arg(long, value_name = "ALONG,ABOVE")]
    pub nail_mm: Option<String>,
    /// Keep the hand target at one place (no room motion of the hand).
    #[arg(long)]
    pub still: bool,
    /// Fault preset: "none" or "adverse" (5 % lost datagrams, 3 % occluded markers, ghosts in 5 %
    /// of frames, a 0.5 s occlusion of the middle tip, target missing in 1 %) [default: none].
    #[arg(long, value_name = "none|adverse")]
    pub faults: Option<String>,
    /// Fraction of datagrams lost (overrides the preset's).
    #[arg(long)]
    pub drop: Option<f64>,
    /// Fraction of lit markers occluded (overrides the preset's).
    #[arg(long)]
    pub occlude: Option<f64>,
    /// Fraction of frames with 1–2 ghost points (overrides the preset's).
    #[arg(long)]
    pub ghosts: Option<f64>,
    /// Fraction of frames without the hand target's 6d body (overrides the preset's).
    #[arg(long)]
    pub target_missing: Option<f64>,
}

/// The command line's base scenario: the simulator's defaults at 60 Hz, 20 s of tracking.
pub fn base_scenario() -> Scenario {
    Scenario { seed: 1, rate_hz: 60.0, tracking_s: 20.0, ..Scenario::default() }
}

/// Parses `--nail-mm A,B`.
fn parse_nail(s: &str) -> Result<[f64; 2]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let nums: Option<Vec<f64>> = parts.iter().map(|p| p.parse::<f64>().ok()).collect();
    match nums.as_deref() {
        Some([a, b]) => Ok([*a, *b]),
        _ => err(format!("--nail-mm {s:?}: expected two numbers ALONG,ABOVE in mm (e.g. 10,7)")),
    }
}

impl ScenarioArgs {
    /// The `--calibration` preset, if given.
    pub fn calibration_steps(&self) -> Result<Option<CalibrationSteps>> {
        self.calibration
            .as_deref()
            .map(|name| CalibrationSteps::from_name(name).ok_or_else(|| CliError(format!("--calibration {name:?}: expected \"paper\" or \"all\""))))
            .transpose()
    }

    /// The flags as a spec (only the ones given). `--calibration` gives the three optional
    /// phases' durations wherever their own flag is not given.
    pub fn flags(&self) -> Result<ScenarioSpec> {
        let preset = self.calibration_steps()?.map(CalibrationSteps::optional_s);
        let step = |own: Option<f64>, k: usize| own.or(preset.map(|p| p[k]));
        Ok(ScenarioSpec {
            seed: self.seed,
            hand: self.hand.clone(),
            routine: self.routine.clone(),
            speed: self.speed,
            rate: self.rate,
            duration: self.duration,
            calibration_s: self.calibration_s,
            calibration_thumb_bend_s: step(self.calibration_thumb_bend_s, 0),
            calibration_curl_s: step(self.calibration_curl_s, 1),
            calibration_contact_s: step(self.calibration_contact_s, 2),
            calibration_flat_s: self.calibration_flat_s,
            side: self.side.clone(),
            scale: self.scale,
            noise: self.noise,
            target_noise_mm: self.target_noise_mm,
            target_noise_deg: self.target_noise_deg,
            slots: self.slots.clone().map(SlotsSpec::Text),
            slot_phase: self.slot_phase,
            tip_offset_mm: self.tip_offset_mm,
            nail_mm: self.nail_mm.as_deref().map(parse_nail).transpose()?,
            room_motion: self.still.then_some(false),
            faults: self.faults.clone(),
            drop: self.drop,
            occlude: self.occlude,
            ghosts: self.ghosts,
            target_missing: self.target_missing,
            two_hands: None,
        })
    }

    /// The scenario file (if any) with the flags over it, each checked on its own so that an
    /// error names where the bad value came from: `--flag: …` or `FILE: key: …`.
    pub fn spec(&self) -> Result<ScenarioSpec> {
        let flags = self.flags()?;
        flags.apply(base_scenario()).map_err(|e: SpecError| CliError(format!("{}: {}", e.flag(), e.message)))?;
        let Some(path) = &self.scenario else { return Ok(flags) };
        let text = std::fs::read_to_string(path).map_err(|e| CliError(format!("cannot read scenario file {}: {e}", path.display())))?;
        let file = ScenarioSpec::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))?;
        file.apply(base_scenario()).map_err(|e| CliError(format!("{}: {e}", path.display())))?;
        Ok(file.merged(flags))
    }
}

/// The scenario of one tracked hand (`fingertrack demo`): a file asking for two hands is refused.
pub fn scenario(a: &ScenarioArgs) -> Result<Scenario> {
    let spec = a.spec()?;
    if spec.two_hands() {
        return err("two_hands: this command tracks one hand (two hands: fingertrack simulate --two-hands)");
    }
    spec.apply(base_scenario()).map_err(|e| CliError(e.to_string()))
}

/// The scenario's calibration motion in words: the paper's motion and each optional step with
/// its seconds.
pub fn calibration_words(s: &Scenario) -> String {
    let mut parts = Vec::new();
    if s.calibration_flat_s > 0.0 {
        parts.push(format!("flat-hand hold {} s", s.calibration_flat_s));
    }
    parts.push(format!("sprawl and thumb circling {} s", s.calibration_s));
    for (what, secs) in [("thumb bending", s.calibration_thumb_bend_s), ("DIP hold and curl", s.calibration_curl_s), ("contact", s.calibration_contact_s)] {
        if secs > 0.0 {
            parts.push(format!("{what} {secs} s"));
        }
    }
    let name = match s.calibration_steps() {
        Some(CalibrationSteps::Paper) => "the paper's: ",
        Some(CalibrationSteps::All) => "all steps: ",
        None => "",
    };
    format!("{name}{}", parts.join(", "))
}

/// The flags given that a recorded take decides itself.
fn flags_not_for_motion(a: &SimulateArgs) -> Vec<&'static str> {
    let s = &a.scenario;
    let given = [
        ("--two-hands", a.two_hands),
        ("--hand", s.hand.is_some()),
        ("--routine", s.routine.is_some()),
        ("--speed", s.speed.is_some()),
        ("--rate", s.rate.is_some()),
        ("--duration", s.duration.is_some()),
        ("--calibration-s", s.calibration_s.is_some()),
        ("--calibration", s.calibration.is_some()),
        ("--calibration-thumb-bend-s", s.calibration_thumb_bend_s.is_some()),
        ("--calibration-curl-s", s.calibration_curl_s.is_some()),
        ("--calibration-contact-s", s.calibration_contact_s.is_some()),
        ("--calibration-flat-s", s.calibration_flat_s.is_some()),
        ("--side", s.side.is_some()),
        ("--scale", s.scale.is_some()),
        ("--still", s.still),
        ("--faults", s.faults.is_some()),
        ("--drop", s.drop.is_some()),
        ("--occlude", s.occlude.is_some()),
        ("--ghosts", s.ghosts.is_some()),
        ("--target-missing", s.target_missing.is_some()),
        ("--scenario", s.scenario.is_some()),
    ];
    given.iter().filter(|(_, g)| *g).map(|(f, _)| *f).collect()
}

/// `fingertrack simulate --motion TAKE.jsonl`.
fn simulate_motion(a: &SimulateArgs, take: &std::path::Path) -> Result<()> {
    let refused = flags_not_for_motion(a);
    if !refused.is_empty() {
        return err(format!("{} cannot be used with --motion: the take gives the motion, its hands, rate and time", refused.join(", ")));
    }
    let s = scenario(&a.scenario)?;
    let text = std::fs::read_to_string(take).map_err(|e| CliError(format!("cannot read take {}: {e}", take.display())))?;
    let frames = fingertrack_sim::read_take(&text).map_err(|e| CliError(format!("{}: {e}", take.display())))?;
    let options = fingertrack_sim::MotionOptions {
        seed: s.seed,
        slots: s.slots.clone(),
        slot_phase: s.slot_phase,
        marker_noise_mm: s.marker_noise_mm,
        target_noise_mm: s.target_noise_mm,
        target_noise_deg: s.target_noise_deg,
        tip_offset_mm: s.tip_offset_mm,
        thumb_nail_mm: s.thumb_nail_mm,
        ..fingertrack_sim::MotionOptions::default()
    };
    let session = fingertrack_sim::convert(&frames, &options).map_err(|e| CliError(format!("{}: {e}", take.display())))?;
    use fingertrack_sim::simulate::{DEVICE_FILE, TRACKING_FILE, TRUTH_FILE};
    let take_file = take.canonicalize().ok();
    for name in [TRACKING_FILE, DEVICE_FILE, TRUTH_FILE, fingertrack_sim::leap::PROFILE_FILE] {
        let target = a.out.join(name);
        if take_file.is_some() && target.canonicalize().ok() == take_file {
            return err(format!("--out {}: writing {name} there would overwrite the take {}", a.out.display(), take.display()));
        }
    }
    fingertrack_sim::write_motion_files(&session, &a.out).map_err(|e| CliError(format!("cannot write into {}: {e}", a.out.display())))?;
    let sides: Vec<&str> = session.sides.iter().map(|s| s.name()).collect();
    eprintln!(
        "{}: {} frames, hands {}, nominal {:.1} Hz, {} gaps (longest interval {:.1} ms), {} slot(s): wrote track.dtrack, device.toml, truth.jsonl, profile.toml (from the skeleton's bone lengths) to {}",
        take.display(),
        session.tracking.len(),
        sides.join(" and "),
        session.rate_hz,
        session.gaps,
        session.longest_interval_s * 1e3,
        options.slots.len(),
        a.out.display()
    );
    eprintln!("track it with: fingertrack track --device {0}/device.toml --profile {0}/profile.toml --input {0}/track.dtrack --output result.jsonl", a.out.display());
    Ok(())
}

/// `fingertrack simulate`.
pub fn simulate(a: &SimulateArgs) -> Result<()> {
    if let Some(take) = &a.motion {
        return simulate_motion(a, take);
    }
    let spec = a.scenario.spec()?;
    let two_hands = a.two_hands || spec.two_hands();
    let s = spec.apply(base_scenario()).map_err(|e| CliError(e.to_string()))?;
    let sim = if two_hands { fingertrack_sim::simulate_pair(&s) } else { fingertrack_sim::simulate(&s) };
    fingertrack_sim::write_files(&sim, &a.out).map_err(|e| CliError(format!("cannot write into {}: {e}", a.out.display())))?;
    let log = sim.fault_log;
    eprintln!(
        "{} {} hand(s), routine {} at speed {}, {} Hz, {} slot(s), calibration {}: wrote {} calibration and {} tracking frames to {} (calib.dtrack, track.dtrack, device.toml, truth.jsonl{})",
        sim.hands.len(),
        s.hand.name(),
        s.routine,
        s.speed,
        s.rate_hz,
        s.slots.len(),
        calibration_words(&s),
        sim.calibration.len(),
        sim.tracking.len(),
        a.out.display(),
        if two_hands { ", calib-left.dtrack" } else { "" }
    );
    if !s.faults.is_none() {
        eprintln!(
            "faults: {} datagrams lost, {} markers occluded, {} hidden, {} ghost points in {} frames, {} targets missing",
            log.datagrams_lost, log.markers_occluded, log.markers_hidden, log.ghost_points, log.ghost_frames, log.targets_missing
        );
    }
    Ok(())
}

/// Parses a `--slots` schedule ([`fingertrack_core::device::parse_slot_schedule`]).
pub fn parse_slots(s: &str) -> Result<Vec<Vec<fingertrack_core::MarkerSite>>> {
    use fingertrack_core::device::{SlotScheduleError, parse_slot_schedule};
    parse_slot_schedule(s).map_err(|e| match e {
        SlotScheduleError::UnknownMarker(_) => CliError(format!("--slots: {e}")),
        SlotScheduleError::EmptySlot => CliError(format!("--slots {s:?}: {e}")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(calibration: Option<&str>, curl: Option<f64>) -> ScenarioArgs {
        ScenarioArgs { calibration: calibration.map(String::from), calibration_curl_s: curl, ..ScenarioArgs::default() }
    }

    /// `--calibration all` gives every optional phase its preset seconds, a single step's own
    /// flag overrides it, `paper` sets none, and a bad name is refused with the choices.
    #[test]
    fn the_calibration_preset_sets_the_optional_phases() {
        let s = scenario(&args(Some("all"), None)).unwrap();
        assert_eq!([s.calibration_thumb_bend_s, s.calibration_curl_s, s.calibration_contact_s], [5.0, 40.0, 27.0]);
        assert_eq!(calibration_words(&s), "all steps: sprawl and thumb circling 14 s, thumb bending 5 s, DIP hold and curl 40 s, contact 27 s");
        let s = scenario(&args(Some("all"), Some(0.0))).unwrap();
        assert_eq!([s.calibration_thumb_bend_s, s.calibration_curl_s, s.calibration_contact_s], [5.0, 0.0, 27.0]);
        assert_eq!(calibration_words(&s), "sprawl and thumb circling 14 s, thumb bending 5 s, contact 27 s");
        let s = scenario(&args(Some("paper"), None)).unwrap();
        assert_eq!(s.calibration_steps(), Some(CalibrationSteps::Paper));
        assert_eq!(scenario(&args(None, None)).unwrap().calibration_steps(), Some(CalibrationSteps::Paper));
        let e = scenario(&args(Some("most"), None)).unwrap_err();
        assert!(e.0.contains("--calibration \"most\": expected \"paper\" or \"all\""), "{}", e.0);
    }
}
