//! `fingertrack calibrate` from a recording: every hand of the device calibrated from all its
//! frames ([`fingertrack_core::calibrate`]), the reports printed, the profile written. The guided
//! calibration on a live stream (`--live`) is [`crate::calibrate_live`].

use crate::source::read_all;
use crate::{CliError, Result, err};
use clap::Args;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_dtrack::Frame;
use std::path::{Path, PathBuf};

use crate::paths::load_device;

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
            eprint!("{}", report.full_with(&crate::instructions::English));
        } else {
            eprint!("{}", report.summary_with(&crate::instructions::English));
        }
        hands.push(profile);
    }
    Ok(Profile { hands })
}

/// Runs `fingertrack calibrate`: `--live` goes to [`crate::calibrate_live`], a recording is
/// calibrated here.
pub fn calibrate(a: &CalibrateArgs) -> Result<()> {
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
