//! The subcommands.

//! The live commands live in their own modules: `track`/`view` in [`crate::track`], `demo` in
//! [`crate::demo`].

pub use crate::demo::DemoArgs;
pub use crate::simulate::{ScenarioArgs, SimulateArgs, scenario};
pub use crate::track::{TrackArgs, ViewArgs};

use crate::source::read_all;
use crate::{CliError, Result, err};
use clap::{Args, Parser, Subcommand};

use fingertrack_core::MarkerSite;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_dtrack::Frame;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "fingertrack", version, about = "Inverse-kinematic optical finger tracking: DTrack markers in, hand skeletons out")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulate a hand, calibrate it, track it and report the accuracy (no hardware needed).
    Demo(DemoArgs),
    /// Calibrate from a recording of the calibration motion; writes a hand profile.
    Calibrate(CalibrateArgs),
    /// Track a recording or live UDP input; writes JSON Lines, DTrack gl (files or UDP) and/or serves the viewer.
    Track(TrackArgs),
    /// Track and serve the browser viewer (`track` with `--output ws:127.0.0.1:8080`).
    View(ViewArgs),
    /// Write a simulated recording: calib.dtrack, track.dtrack, device.toml, truth.jsonl.
    Simulate(SimulateArgs),
    /// Convert a labelled take of another mocap system (Qualisys TSV, C3D) to a DTrack recording.
    Import(crate::import::ImportArgs),
    /// Judge a result against ground truth (errors, angles, coverage, identification; report), draw the paper's figures, or run the whole evaluation.
    Eval(crate::eval::EvalArgs),
    /// Export a tracked result to another format (bvh: a hand skeleton for Blender and animation tools).
    Export(crate::export::ExportArgs),
}

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Device file (TOML): what is strapped on which hand, and the time-slot schedule (docs/device.md).
    #[arg(long, value_name = "FILE.toml")]
    pub device: PathBuf,
    /// Recording (.dtrack) of the calibration motion, or with --live udp:ADDR:PORT to listen for
    /// DTrack datagrams (a multicast group address joins the group), or qtm:HOST[:PORT] /
    /// natnet:SERVER[:PORT] to stream from Qualisys Track Manager or OptiTrack Motive.
    #[arg(long)]
    pub input: String,
    /// Hand profile to write (TOML, docs/profile.md).
    #[arg(long, value_name = "FILE.toml")]
    pub out: PathBuf,
    /// Guide the user through the steps on a live stream (--input udp:ADDR:PORT): progress per
    /// step, stops by itself when every selected step is well determined.
    #[arg(long)]
    pub live: bool,
    /// Live: the steps to wait for: "required" (default), "all", or a comma list of
    /// thumb-bending, finger-tip-hold, finger-curl, tip-press, pinch (the required steps are
    /// always included).
    #[arg(long)]
    pub steps: Option<String>,
    /// Live: stop after this many seconds even if steps are missing (the profile is written when
    /// the required steps allow one).
    #[arg(long)]
    pub timeout: Option<f64>,
    /// Live: keep the raw input datagrams in this .dtrack file (for an offline calibrate later).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Live: stop after this many input datagrams.
    #[arg(long)]
    pub max_datagrams: Option<u64>,
    /// Print the full calibration report, every step's fits per finger (without it a short table;
    /// --live always prints the full report at its end).
    #[arg(long, short)]
    pub verbose: bool,
}

/// The command line as `fingertrack` parses it: [`Cli`] with the defaults of the scenario options
/// that differ between `simulate` and `demo` written into their help, taken from the scenario
/// each command runs when they are not given (so that `--help` shows what the command does).
pub fn command() -> clap::Command {
    use clap::CommandFactory;
    let simulate = crate::simulate::scenario(&ScenarioArgs::default()).expect("the default scenario");
    let demo = crate::simulate::scenario(&crate::demo::demo_options(&ScenarioArgs::default())).expect("the demo's scenario");
    Cli::command().mut_subcommand("simulate", |c| with_scenario_defaults(c, &simulate)).mut_subcommand("demo", |c| with_scenario_defaults(c, &demo))
}

/// Parses the process's arguments with [`command`] (exits with clap's message on an error).
pub fn parse() -> Cli {
    use clap::FromArgMatches;
    Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit())
}

/// The scenario options whose default depends on the command, with that default in `s`.
pub fn scenario_defaults(s: &fingertrack_sim::Scenario) -> Vec<(&'static str, String)> {
    let secs = |v: f64| if v > 0.0 { format!("{v}") } else { "0 = none".to_string() };
    vec![
        ("hand", s.hand.name().to_string()),
        ("routine", s.routine.name().to_string()),
        ("calibration", s.calibration_steps().map_or_else(|| "none of the presets".to_string(), |c| c.name().to_string())),
        ("calibration_thumb_bend_s", secs(s.calibration_thumb_bend_s)),
        ("calibration_curl_s", secs(s.calibration_curl_s)),
        ("calibration_contact_s", secs(s.calibration_contact_s)),
    ]
}

fn with_scenario_defaults(c: clap::Command, s: &fingertrack_sim::Scenario) -> clap::Command {
    scenario_defaults(s).into_iter().fold(c, |c, (id, value)| {
        c.mut_arg(id, |a| {
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            a.help(format!("{} [default: {value}]", help.trim_end_matches('.')))
        })
    })
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Calibrate(a) => calibrate(&a),
        Command::Track(a) => crate::track::track(&a).map(|_| ()),
        Command::View(a) => crate::track::view(&a).map(|_| ()),
        Command::Simulate(a) => crate::simulate::simulate(&a),
        Command::Demo(a) => crate::demo::demo(&a),
        Command::Import(a) => crate::import::run(&a),
        Command::Eval(a) => crate::eval::run(&a),
        Command::Export(a) => crate::export::run(&a),
    }
}

pub fn load_device(path: &Path) -> Result<DeviceConfig> {
    let text = crate::paths::read_text_capped(path, "device file")?;
    DeviceConfig::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

pub fn load_profile(path: &Path) -> Result<Profile> {
    let text = crate::paths::read_text_capped(path, "profile")?;
    Profile::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

/// Calibrates every hand of the device from the frames; prints the short quality reports.
pub fn calibrate_frames(device: &DeviceConfig, frames: &[Frame]) -> Result<Profile> {
    calibrate_frames_reporting(device, frames, false)
}

/// [`calibrate_frames`], printing the full reports (every step's fits) when `verbose`.
pub fn calibrate_frames_reporting(device: &DeviceConfig, frames: &[Frame], verbose: bool) -> Result<Profile> {
    let mut hands = Vec::new();
    for hand in &device.hands {
        let (profile, report) = fingertrack_core::calibrate::calibrate(hand, frames).map_err(|e| CliError(format!("hand {:?}: {e}", hand.name)))?;
        if verbose {
            eprint!("{}", report.full_with(&crate::instructions::say));
        } else {
            eprint!("{}", report.summary_with(&crate::instructions::say));
        }
        hands.push(profile);
    }
    Ok(Profile { hands })
}

fn calibrate(a: &CalibrateArgs) -> Result<()> {
    if let Some(m) = crate::mocap::MocapInput::parse(&a.input) {
        let m = m?;
        if !a.live {
            return err(format!("--input {}: live input needs --live (the guided calibration)", a.input));
        }
        let (addr, done, thread) = crate::mocap::bridge(&m, &load_device(&a.device)?)?;
        let result = crate::calibrate_live::calibrate_live(a, addr);
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = thread.join();
        return result;
    }
    if let Some(addr) = a.input.strip_prefix("udp:") {
        if !a.live {
            return err(format!("--input {}: live input needs --live (the guided calibration)", a.input));
        }
        let addr = crate::udp::resolve("--input udp:", addr)?;
        return crate::calibrate_live::calibrate_live(a, addr);
    }
    if a.live {
        return err(format!("--live listens for DTrack datagrams: use --input udp:ADDR:PORT, not {:?}", a.input));
    }
    if a.steps.is_some() || a.timeout.is_some() || a.record.is_some() || a.max_datagrams.is_some() {
        return err("--steps, --timeout, --record and --max-datagrams are for --live; a recording is calibrated from all its frames");
    }
    let input = PathBuf::from(&a.input);
    crate::paths::refuse_clobbering(&[("--out".into(), a.out.clone())], &[("--input".into(), input.clone()), ("--device".into(), a.device.clone())])?;
    let device = load_device(&a.device)?;
    let (frames, stats) = read_all(&input)?;
    eprintln!("calibration recording: {}", stats.summary());
    if frames.is_empty() {
        return err(format!("{}: no usable datagrams", input.display()));
    }
    let profile = calibrate_frames_reporting(&device, &frames, a.verbose)?;
    write_profile(&a.out, &profile)?;
    Ok(())
}

/// Writes a profile atomically, keeping the previous one as `.bak`; says so on stderr.
pub fn write_profile(path: &Path, profile: &Profile) -> Result<()> {
    match crate::paths::write_atomically(path, profile.to_toml_string().as_bytes())? {
        Some(bak) => eprintln!("profile written to {} (the previous one kept as {})", path.display(), bak.display()),
        None => eprintln!("profile written to {}", path.display()),
    }
    Ok(())
}

/// Parses a `--slots` schedule.
pub fn parse_slots(s: &str) -> Result<Vec<Vec<MarkerSite>>> {
    if s == "passive" {
        return Ok(vec![MarkerSite::ALL.to_vec()]);
    }
    let mut slots = Vec::new();
    for slot in s.split(';') {
        let mut v = Vec::new();
        for name in slot.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            v.push(MarkerSite::from_name(name).ok_or_else(|| CliError(format!("--slots: unknown marker {name:?}")))?);
        }
        if v.is_empty() {
            return err(format!("--slots {s:?}: empty slot"));
        }
        slots.push(v);
    }
    Ok(slots)
}
