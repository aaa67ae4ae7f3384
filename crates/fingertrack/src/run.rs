//! The command line and its dispatch: the subcommands' arguments and which module runs each.
//! `calibrate` is in [`crate::calibrate`] (and [`crate::calibrate_live`]), `track`/`view` in
//! [`crate::track`], `demo` in [`crate::demo`], `simulate` in [`crate::simulate`].

pub use crate::calibrate::{CalibrateArgs, calibrate_frames, calibrate_frames_reporting, write_profile};
pub use crate::demo::DemoArgs;
pub use crate::paths::{load_device, load_profile};
pub use crate::simulate::{ScenarioArgs, SimulateArgs, parse_slots, scenario};
pub use crate::track::{TrackArgs, ViewArgs};

use crate::Result;
use clap::{Parser, Subcommand};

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
        Command::Calibrate(a) => crate::calibrate::calibrate(&a),
        Command::Track(a) => crate::track::track(&a).map(|_| ()),
        Command::View(a) => crate::track::view(&a).map(|_| ()),
        Command::Simulate(a) => crate::simulate::simulate(&a),
        Command::Demo(a) => crate::demo::demo(&a),
        Command::Import(a) => crate::import::run(&a),
        Command::Eval(a) => crate::eval::run(&a),
        Command::Export(a) => crate::export::run(&a),
    }
}
