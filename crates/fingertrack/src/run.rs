//! The subcommands.

use crate::accuracy::Accuracy;
use crate::sink::{SinkSpec, Sinks};
use crate::source::{RecordingSource, read_all};
use crate::{CliError, Result, err};
use clap::{Args, Parser, Subcommand};

use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{TrackStats, Tracker, TrackerSettings};
use fingertrack_core::{Finger, MarkerName};
use fingertrack_dtrack::Frame;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// Track a recording with a calibrated profile; writes JSON Lines and/or DTrack gl files.
    Track(TrackArgs),
    /// Write a simulated recording: calib.dtrack, track.dtrack, device.toml, truth.jsonl.
    Simulate(SimulateArgs),
    /// Convert a labelled take of another mocap system (Qualisys TSV, C3D) to a DTrack recording.
    Import(crate::import::ImportArgs),
}

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// Device file (TOML): what is strapped on which hand.
    #[arg(long)]
    pub device: PathBuf,
    /// Recording (.dtrack) of the calibration motion.
    #[arg(long)]
    pub input: PathBuf,
    /// Hand profile to write (TOML).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct TrackArgs {
    #[arg(long)]
    pub device: PathBuf,
    /// Hand profile written by `fingertrack calibrate`.
    #[arg(long)]
    pub profile: PathBuf,
    /// Recording (.dtrack).
    #[arg(long)]
    pub input: String,
    /// Output: a path ending in .jsonl (joints) or .dtrack (DTrack gl datagrams). Repeatable.
    #[arg(long = "output", required = true)]
    pub outputs: Vec<String>,
    /// Gate (mm) between a point and a marker's last position.
    #[arg(long, default_value_t = 60.0)]
    pub gate_mm: f64,
    #[command(flatten)]
    pub tracking: crate::settings::TrackingArgs,
}

#[derive(Args, Debug, Clone)]
pub struct SimulateArgs {
    /// Directory to write into.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Tracker frame rate (Hz).
    #[arg(long, default_value_t = 60.0)]
    pub rate: f64,
    /// Seconds of free motion to track.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// "right" or "left".
    #[arg(long, default_value = "right")]
    pub side: String,
    /// Time-slot schedule: slots separated by ';', markers by ',' (e.g. "thumb_tip,thumb_nail;index,middle;ring,little").
    /// Default: one marker per slot. "passive": every marker in one slot.
    #[arg(long)]
    pub slots: Option<String>,
    /// Marker noise per axis (mm).
    #[arg(long, default_value_t = 0.25)]
    pub noise: f64,
}

#[derive(Args, Debug)]
pub struct DemoArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Keep the simulated recordings, profile and results in this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Calibrate(a) => calibrate(&a),
        Command::Track(a) => track(&a).map(|_| ()),
        Command::Simulate(a) => simulate(&a),
        Command::Demo(a) => demo(&a),
        Command::Import(a) => crate::import::run(&a),
    }
}

pub fn load_device(path: &Path) -> Result<DeviceConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError(format!("cannot read device file {}: {e}", path.display())))?;
    DeviceConfig::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

pub fn load_profile(path: &Path) -> Result<Profile> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError(format!("cannot read profile {}: {e}", path.display())))?;
    Profile::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

/// Calibrates every hand of the device from the frames; prints the quality reports.
pub fn calibrate_frames(device: &DeviceConfig, frames: &[Frame]) -> Result<Profile> {
    let mut hands = Vec::new();
    for hand in &device.hands {
        let (profile, report) = fingertrack_core::calibrate::calibrate(hand, frames).map_err(|e| CliError(format!("hand {:?}: {e}", hand.name)))?;
        eprint!("{report}");
        hands.push(profile);
    }
    Ok(Profile { hands })
}

fn calibrate(a: &CalibrateArgs) -> Result<()> {
    let device = load_device(&a.device)?;
    let (frames, stats) = read_all(&a.input)?;
    eprintln!("calibration recording: {}", stats.summary());
    if frames.is_empty() {
        return err(format!("{}: no usable datagrams", a.input.display()));
    }
    let profile = calibrate_frames(&device, &frames)?;
    std::fs::write(&a.out, profile.to_toml_string()).map_err(|e| CliError(format!("cannot write {}: {e}", a.out.display())))?;
    eprintln!("profile written to {}", a.out.display());
    Ok(())
}

/// Result of a tracking run.
pub struct TrackSummary {
    pub stats: TrackStats,
    pub datagrams: u64,
    pub rejected: u64,
}

fn track(a: &TrackArgs) -> Result<TrackSummary> {
    // Arguments first (cheap), then files.
    let specs = a.outputs.iter().map(|s| SinkSpec::parse(s)).collect::<Result<Vec<_>>>()?;
    if a.input.starts_with("udp:") {
        return err("live UDP input is not in this version yet; track a recording (.dtrack)");
    }
    let settings = a.tracking.settings(a.gate_mm)?;
    let device = load_device(&a.device)?;
    let profile = load_profile(&a.profile)?;
    let mut tracker = Tracker::new(&device, &profile, settings).map_err(|e| CliError(format!("{}: {e}", a.profile.display())))?;
    let mut sinks = Sinks::open(&specs, device.hands.len() as u32)?;
    let mut source = RecordingSource::open(Path::new(&a.input))?;
    let mut frame = Frame::default();
    let mut result = tracker.new_result();
    let start = Instant::now();
    let mut last_progress = Instant::now();
    while source.next_frame(&mut frame)? {
        tracker.process(&frame, &mut result);
        sinks.write(&result)?;
        if let Some(w) = tracker.take_warning() {
            eprintln!("warning: {w}");
        }
        if last_progress.elapsed().as_secs_f64() >= 1.0 {
            last_progress = Instant::now();
            let pct = if source.total_bytes > 0 { 100.0 * source.bytes_read() as f64 / source.total_bytes as f64 } else { 0.0 };
            eprintln!("  {pct:5.1} %  {} frames", tracker.stats().frames);
        }
    }
    sinks.finish()?;
    let secs = start.elapsed().as_secs_f64();
    let stats = tracker.stats().clone();
    eprintln!("input: {}", source.stats.summary());
    eprintln!("tracking: {stats}");
    eprintln!("{} frames in {:.2} s ({:.0} frames/s)", stats.frames, secs, stats.frames as f64 / secs.max(1e-9));
    Ok(TrackSummary { stats, datagrams: source.stats.datagrams, rejected: source.stats.datagrams_rejected })
}

/// Parses a `--slots` schedule.
pub fn parse_slots(s: &str) -> Result<Vec<Vec<MarkerName>>> {
    if s == "passive" {
        return Ok(vec![MarkerName::ALL.to_vec()]);
    }
    let mut slots = Vec::new();
    for slot in s.split(';') {
        let mut v = Vec::new();
        for name in slot.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            v.push(MarkerName::from_name(name).ok_or_else(|| CliError(format!("--slots: unknown marker {name:?}")))?);
        }
        if v.is_empty() {
            return err(format!("--slots {s:?}: empty slot"));
        }
        slots.push(v);
    }
    Ok(slots)
}

pub fn scenario(a: &ScenarioArgs) -> Result<fingertrack_sim::Scenario> {
    let mut s = fingertrack_sim::Scenario { seed: a.seed, ..Default::default() };
    if !(a.rate.is_finite() && (10.0..=1000.0).contains(&a.rate)) {
        return err("--rate must be between 10 and 1000 Hz");
    }
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 3600.0) {
        return err("--duration must be between 0 and 3600 s");
    }
    if !(a.noise.is_finite() && a.noise >= 0.0 && a.noise < 10.0) {
        return err("--noise must be between 0 and 10 mm");
    }
    s.rate_hz = a.rate;
    s.tracking_s = a.duration;
    s.marker_noise_mm = a.noise;
    s.side = match a.side.as_str() {
        "right" => fingertrack_core::Side::Right,
        "left" => fingertrack_core::Side::Left,
        other => return err(format!("--side {other:?}: expected right or left")),
    };
    if let Some(slots) = &a.slots {
        s.slots = parse_slots(slots)?;
    }
    Ok(s)
}

fn simulate(a: &SimulateArgs) -> Result<()> {
    let s = scenario(&a.scenario)?;
    let sim = fingertrack_sim::simulate(&s);
    fingertrack_sim::write_files(&sim, &a.out).map_err(|e| CliError(format!("cannot write into {}: {e}", a.out.display())))?;
    eprintln!(
        "wrote {} calibration and {} tracking frames to {} (calib.dtrack, track.dtrack, device.toml, truth.jsonl)",
        sim.calibration.len(),
        sim.tracking.len(),
        a.out.display()
    );
    Ok(())
}

fn demo(a: &DemoArgs) -> Result<()> {
    let s = scenario(&a.scenario)?;
    eprintln!(
        "fingertrack demo: a simulated {} hand, {} s of free motion at {} Hz, {} time slot(s), marker noise {} mm",
        s.side, s.tracking_s, s.rate_hz, s.slots.len(), s.marker_noise_mm
    );
    let sim = fingertrack_sim::simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).map_err(|e| CliError(format!("simulated device: {e}")))?;
    eprintln!("\n1. calibration ({} frames of the calibration motion)", sim.calibration.len());
    let profile = calibrate_frames(&device, &sim.calibration)?;
    eprintln!("\n2. tracking ({} frames)", sim.tracking.len());
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).map_err(|e| CliError(e.to_string()))?;
    let mut result = tracker.new_result();
    let mut accuracy = Accuracy::default();
    let mut sinks = match &a.out {
        Some(dir) => {
            fingertrack_sim::write_files(&sim, dir).map_err(|e| CliError(format!("cannot write into {}: {e}", dir.display())))?;
            std::fs::write(dir.join("profile.toml"), profile.to_toml_string())?;
            Some(Sinks::open(&[SinkSpec::Jsonl(dir.join("result.jsonl")), SinkSpec::GlFile(dir.join("result.gl.dtrack"))], 1)?)
        }
        None => None,
    };
    let start = Instant::now();
    for (frame, truth) in sim.tracking.iter().zip(&sim.truth) {
        tracker.process(frame, &mut result);
        accuracy.add(truth, &result);
        if let Some(s) = sinks.as_mut() {
            s.write(&result)?;
        }
    }
    if let Some(s) = sinks.as_mut() {
        s.finish()?;
    }
    let secs = start.elapsed().as_secs_f64();
    eprintln!("{}", tracker.stats());
    eprintln!("\n3. accuracy against the simulator's ground truth");
    eprint!("{}", accuracy.table());
    println!(
        "demo: {} frames tracked in {:.3} s ({:.0} frames/s); long-finger joint RMS {:.2} mm, thumb {:.2} mm",
        tracker.stats().frames,
        secs,
        tracker.stats().frames as f64 / secs.max(1e-9),
        accuracy.long_finger_rms().unwrap_or(f64::NAN),
        accuracy.rms_over(&[Finger::Thumb], &[1, 2, 3]).unwrap_or(f64::NAN)
    );
    if let Some(dir) = &a.out {
        eprintln!("files in {}: calib.dtrack track.dtrack device.toml truth.jsonl profile.toml result.jsonl result.gl.dtrack", dir.display());
    }
    Ok(())
}
