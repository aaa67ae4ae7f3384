//! `fingertrack track` and `fingertrack view`: a recording or live UDP input through the
//! [`Pipeline`] into the sinks.

use crate::live::{LiveSummary, Pipeline};
use crate::source::DatagramSource;
use crate::run::{load_device, load_profile};
use crate::sink::{Delivery, FILE_QUEUE, SinkSpec, Sinks};
use crate::signal::{StopFlag, stop_on_signals};
use crate::udp::{open_input, receive_buffer_bytes, resolve};
use crate::viewer::ViewerConfig;
use crate::paths::refuse_clobbering;
use crate::{CliError, Result, err};
use clap::Args;
use fingertrack_core::openxr::RoomAxes;
use fingertrack_core::tracker::Tracker;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct TrackArgs {
    /// Device file (TOML): what is strapped on which hand, and the time-slot schedule (docs/device.md).
    #[arg(long, value_name = "FILE.toml")]
    pub device: PathBuf,
    /// Hand profile written by `fingertrack calibrate` (docs/profile.md).
    #[arg(long, value_name = "FILE.toml")]
    pub profile: PathBuf,
    /// A recording (.dtrack), or udp:ADDR:PORT to listen for DTrack datagrams (udp:0.0.0.0:5000
    /// on every interface; a multicast group address such as udp:239.0.0.1:5000 joins the group),
    /// or qtm:HOST[:PORT] / natnet:SERVER[:PORT] to stream from Qualisys Track Manager or
    /// OptiTrack Motive (docs/sources.md).
    #[arg(long)]
    pub input: String,
    /// Output, repeatable: a path ending in .jsonl (joints), .openxr.jsonl (the 26 OpenXR hand
    /// joints) or .dtrack (DTrack gl datagrams), udp:HOST:PORT (a gl datagram per frame, unicast
    /// or multicast), ws:ADDR:PORT (the browser viewer), lsl:NAME (Lab Streaming Layer, a
    /// stream per hand).
    #[arg(long = "output")]
    pub outputs: Vec<String>,
    /// The room's up axis, for OpenXR joints (OpenXR is Y-up, metres): "z-up" (DTrack's usual
    /// room) or "y-up".
    #[arg(long, default_value = "z-up")]
    pub openxr_axes: String,
    /// Also stream the OpenXR joints to the viewer's WebSocket (`{"type":"openxr",…}` messages).
    #[arg(long)]
    pub viewer_openxr: bool,
    /// Gate (mm) between a point and a marker's last position.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    pub gate_mm: f64,
    /// Replay a recording at this speed (1.0 = real time, by its time stamps; 4 = four times
    /// faster) into the live sinks. Without it a recording is tracked as fast as possible.
    #[arg(long, value_name = "FACTOR", allow_negative_numbers = true)]
    pub replay_speed: Option<f64>,
    /// Keep the raw input datagrams in this .dtrack file (for replay).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Viewer (ws: outputs): a web origin besides the page's own allowed to open the WebSocket,
    /// e.g. http://mylab-pc:8080 when other machines use that name (repeatable). Without it only
    /// the page itself, loaded from an IP address or localhost, can read the stream.
    #[arg(long = "allow-origin")]
    pub allow_origins: Vec<String>,
    /// Stop after this many input datagrams (live input; default: until Ctrl-C).
    #[arg(long)]
    pub max_datagrams: Option<u64>,
    #[command(flatten)]
    pub tracking: crate::settings::TrackingArgs,
}

#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    #[command(flatten)]
    pub track: TrackArgs,
    /// Port of the viewer page.
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to serve the viewer on (0.0.0.0 to let other machines watch).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
}

enum Input {
    Recording(PathBuf),
    Udp(SocketAddr),
    Mocap(crate::mocap::MocapInput),
}

/// `fingertrack view`: `track` with the viewer on `--bind:--port` added to the outputs.
pub fn view(a: &ViewArgs) -> Result<LiveSummary> {
    let mut t = a.track.clone();
    t.outputs.push(format!("ws:{}", SocketAddr::new(a.bind, a.port)));
    track(&t)
}

/// `fingertrack track`.
pub fn track(a: &TrackArgs) -> Result<LiveSummary> {
    // Arguments first (cheap), then files and sockets.
    if a.outputs.is_empty() {
        return err("track needs at least one --output (a .jsonl or .dtrack path, udp:HOST:PORT or ws:ADDR:PORT)");
    }
    let specs = a.outputs.iter().map(|s| SinkSpec::parse(s)).collect::<Result<Vec<_>>>()?;
    let input = match (a.input.strip_prefix("udp:"), crate::mocap::MocapInput::parse(&a.input)) {
        (_, Some(m)) => Input::Mocap(m?),
        (Some(addr), None) => Input::Udp(resolve("input udp:", addr)?),
        (None, None) => Input::Recording(PathBuf::from(&a.input)),
    };
    if let Input::Mocap(m) = &input {
        crate::mocap::check_args(m, a.replay_speed)?;
    }
    if let Some(rate) = a.replay_speed {
        if matches!(input, Input::Udp(_)) {
            return err("--replay-speed paces a recording; live udp: input arrives at its own rate");
        }
        if !(rate.is_finite() && rate > 0.0 && rate <= 1000.0) {
            return err("--replay-speed must be a speed factor above 0 (1.0 = real time)");
        }
    }
    if a.record.is_some() && matches!(input, Input::Recording(_)) {
        return err("--record keeps live udp: input; a recording is already recorded");
    }
    let viewer_config = ViewerConfig::with_origins(&a.allow_origins)?;
    let mut outputs: Vec<(String, PathBuf)> = specs.iter().filter_map(|s| s.path()).map(|p| ("--output".to_string(), p.to_path_buf())).collect();
    if let Some(r) = &a.record {
        outputs.push(("--record".into(), r.clone()));
    }
    let mut inputs = vec![("--device".to_string(), a.device.clone()), ("--profile".to_string(), a.profile.clone())];
    if let Input::Recording(p) = &input {
        inputs.push(("--input".into(), p.clone()));
    }
    refuse_clobbering(&outputs, &inputs)?;
    let openxr_axes = RoomAxes::from_name(&a.openxr_axes).ok_or_else(|| CliError(format!("--openxr-axes {:?}: use \"z-up\" or \"y-up\"", a.openxr_axes)))?;
    let settings = a.tracking.settings(a.gate_mm)?;
    let device = load_device(&a.device)?;
    let profile = load_profile(&a.profile)?;
    for hd in &device.hands {
        if let Some(hp) = profile.hand(&hd.name)
            && hp.target != hd.target
        {
            return err(format!(
                "hand {:?}: {} was calibrated with target {} but {} says target {}: the hand's frame belongs to its target; calibrate again, or if it is the same target renumbered in DTrack, set target = {} in the profile",
                hd.name,
                a.profile.display(),
                hp.target,
                a.device.display(),
                hd.target,
                hd.target
            ));
        }
    }
    for hp in profile.hands.iter().filter(|h| h.angles_zero() == fingertrack_core::angles::AnglesZero::HandFrame) {
        eprintln!(
            "warning: hand {:?}: {} has no measured zero pose, so its angles_deg read 0 in the hand frame, not with the hand flat (JSONL \"angles_zero\": \"hand_frame\"); calibrate with the flat-hand hold at the start (docs/calibration.md)",
            hp.name,
            a.profile.display()
        );
    }
    let tracker = Tracker::new(&device, &profile, settings).map_err(|e| CliError(format!("{}: {e}", a.profile.display())))?;
    let live = matches!(input, Input::Udp(_) | Input::Mocap(_)) || a.replay_speed.is_some();
    let delivery = if live { Delivery::Live { queue_frames: FILE_QUEUE } } else { Delivery::Blocking };
    let mut sinks = Sinks::open_with(&specs, device.hands.len() as u32, delivery, &viewer_config)?;
    sinks.set_openxr(&profile, openxr_axes, a.viewer_openxr);
    sinks.describe_hands(&device, device.frame_rate_hz)?;
    for v in sinks.viewers() {
        eprintln!("viewer: open {} in a browser", v.url());
    }
    let stop: StopFlag = stop_on_signals(StopFlag::default());
    let summary = match input {
        Input::Udp(addr) => {
            let socket = open_input(addr)?;
            let name = format!("udp:{addr}");
            let mut p = Pipeline::new(tracker, sinks, &name);
            p.print_status = true;
            if let Some(path) = &a.record {
                p.record_to(path)?;
            }
            let local = socket.local_addr().map(|l| l.to_string()).unwrap_or_else(|_| addr.to_string());
            let buffer = receive_buffer_bytes(&socket).map(|b| format!(", receive buffer {} KiB", b / 1024)).unwrap_or_default();
            eprintln!("listening for DTrack datagrams on udp:{local}{buffer}; Ctrl-C ends with the summary");
            DatagramSource::udp(socket, &name).with_max_datagrams(a.max_datagrams).run(&mut p, &stop)?;
            p.finish()?
        }
        Input::Mocap(m) => {
            let mut src = m.open(&device);
            let mut p = Pipeline::new(tracker, sinks, &m.name());
            p.print_status = true;
            if let Some(path) = &a.record {
                p.record_to(path)?;
            }
            eprintln!("reading {}; Ctrl-C ends with the summary", m.name());
            crate::mocap::run(&mut p, src.as_mut(), &stop, a.max_datagrams, a.record.is_some())?;
            p.finish()?
        }
        Input::Recording(path) => {
            if !path.exists() {
                return err(format!("cannot open recording {}: no such file", path.display()));
            }
            let mut source = DatagramSource::recording(&path, Some(StopFlag::clone(&stop)))?.paced(a.replay_speed);
            let mut p = Pipeline::new(tracker, sinks, source.name());
            p.print_status = a.replay_speed.is_some();
            source.run(&mut p, &stop)?;
            p.finish()?
        }
    };
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!("stopped (signal)");
    }
    eprint!("{}", summary.text());
    if let Some((code, e)) = summary.error() {
        crate::set_exit_status(code);
        return Err(e);
    }
    Ok(summary)
}
