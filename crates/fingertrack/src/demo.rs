//! `fingertrack demo`: simulate a hand, calibrate it from its simulated calibration motion, then
//! track its free motion in real time through the live [`Pipeline`] (the simulated datagrams are
//! parsed like any input), serve the viewer and report the error against the simulator's truth,
//! live and at the end. `--fast` tracks as fast as possible without a viewer.

use fingertrack_eval::accuracy::Accuracy;
use crate::live::Pipeline;
use crate::source::{Consumer, DatagramSource, Flow, SourceStats};
use crate::run::{ScenarioArgs, calibrate_frames_reporting, scenario};
use crate::sink::{Delivery, FILE_QUEUE, SinkSpec, Sinks};
use crate::signal::{StopFlag, stop_on_signals};
use crate::viewer::{Viewer, ViewerConfig};
use crate::{CliError, Result};
use clap::Args;
use fingertrack_core::Finger;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::frame_datagrams;
use fingertrack_core::output::FrameResult;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// The viewer's default port.
pub const DEFAULT_PORT: u16 = 8080;

#[derive(Args, Debug)]
pub struct DemoArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Keep the simulated recordings, profile and results in this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Track as fast as possible and print the accuracy table (no viewer, no waiting).
    #[arg(long)]
    pub fast: bool,
    /// Viewer port (default 8080, or a free one if 8080 is taken; 0 picks a free one).
    #[arg(long)]
    pub port: Option<u16>,
    /// Address to serve the viewer on (0.0.0.0 to let other machines watch).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Do not serve the viewer (still real time, still printing).
    #[arg(long)]
    pub no_viewer: bool,
    /// More outputs, as for `track` (e.g. udp:127.0.0.1:5000 to feed a DTrack client).
    #[arg(long = "output")]
    pub outputs: Vec<String>,
    /// A web origin besides the viewer page's own allowed to open its WebSocket, e.g.
    /// http://mylab-pc:8080 when other machines use that name (repeatable). Without it only the
    /// page itself, loaded from an IP address or localhost, can read the stream.
    #[arg(long = "allow-origin")]
    pub allow_origins: Vec<String>,
    /// Print the full calibration report (every step's fits per finger) instead of the short table.
    #[arg(long, short)]
    pub verbose: bool,
}

/// Starts the demo's viewer: the port asked for, or 8080 falling back to a free port.
fn start_viewer(a: &DemoArgs) -> Result<Viewer> {
    let config = ViewerConfig::with_origins(&a.allow_origins)?;
    match a.port {
        Some(port) => Viewer::start_with(SocketAddr::new(a.bind, port), config),
        None => Viewer::start_with(SocketAddr::new(a.bind, DEFAULT_PORT), config.clone()).or_else(|e| {
            eprintln!("{e}\nviewer: using a free port instead");
            Viewer::start_with(SocketAddr::new(a.bind, 0), config)
        }),
    }
}

fn rms_json(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map(|x| format!("{x:.3}")).unwrap_or_else(|| "null".into())
}

/// The demo's own defaults over the options given: a realistic strapped hand (not the model the
/// tracker assumes: published proportions, own DIP law, tilted hinges, twisted unequal-link
/// thumb, own marker offsets and tip radii) doing the varied routine (free motion, pinches, a
/// fist, crossing fingers), calibrated with every calibration step. A scenario file's keys are
/// kept (only what neither the flags nor a file say gets the demo's default).
pub fn demo_options(given: &ScenarioArgs) -> ScenarioArgs {
    let mut args = given.clone();
    if args.scenario.is_none() {
        args.hand.get_or_insert_with(|| "realistic-strapped".into());
        args.routine.get_or_insert_with(|| "mixed".into());
        args.calibration.get_or_insert_with(|| "all".into());
    }
    args
}

pub fn demo(a: &DemoArgs) -> Result<()> {
    // A wrong --allow-origin is an error at once, also where no viewer is served.
    let viewer_config = ViewerConfig::with_origins(&a.allow_origins)?;
    let args = demo_options(&a.scenario);
    let s = scenario(&args)?;
    let mut specs = a.outputs.iter().map(|s| SinkSpec::parse(s)).collect::<Result<Vec<_>>>()?;
    let realtime = !a.fast;
    // The viewer first, so that its address is on the first lines.
    let viewer = if realtime && !a.no_viewer { Some(start_viewer(a)?) } else { None };
    if let Some(v) = &viewer {
        eprintln!("fingertrack demo: open {} in a browser (the hand appears once it is calibrated)", v.url());
    }
    eprintln!(
        "fingertrack demo: a simulated {} {} hand, {} s of the {} routine at {} Hz, {} time slot(s), marker noise {} mm",
        s.hand.name(),
        s.side,
        s.tracking_s,
        s.routine,
        s.rate_hz,
        s.slots.len(),
        s.marker_noise_mm
    );
    let sim = fingertrack_sim::simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).map_err(|e| CliError(format!("simulated device: {e}")))?;
    eprintln!("\n1. calibration ({} frames; {})", sim.calibration.len(), crate::simulate::calibration_words(&s));
    let profile = calibrate_frames_reporting(&device, &sim.calibration, a.verbose)?;
    if let Some(dir) = &a.out {
        fingertrack_sim::write_files(&sim, dir).map_err(|e| CliError(format!("cannot write into {}: {e}", dir.display())))?;
        std::fs::write(dir.join("profile.toml"), profile.to_toml_string())?;
        specs.push(SinkSpec::Jsonl(dir.join("result.jsonl")));
        specs.push(SinkSpec::GlFile(dir.join("result.gl.dtrack")));
    }
    let tracker = Tracker::new(&device, &profile, TrackerSettings::default()).map_err(|e| CliError(e.to_string()))?;
    let delivery = if realtime { Delivery::Live { queue_frames: FILE_QUEUE } } else { Delivery::Blocking };
    let mut sinks = Sinks::open_with(&specs, 1, delivery, &viewer_config)?;
    sinks.set_openxr(&profile, fingertrack_core::openxr::RoomAxes::ZUp, false);
    sinks.describe_hands(&device, device.frame_rate_hz.or(Some(s.rate_hz)))?;
    if let Some(v) = viewer {
        sinks.add_viewer(v);
    }
    eprintln!(
        "\n2. tracking ({} frames{})",
        sim.tracking.len(),
        if realtime { format!(", real time: {:.0} s", s.tracking_s) } else { ", as fast as possible".into() }
    );
    for v in sinks.viewers() {
        eprintln!("   viewer: open {} in a browser to watch the hand and its error", v.url());
    }
    // The simulated datagrams, as a tracking system would send them.
    let datagrams: Vec<Vec<u8>> = frame_datagrams(&sim.tracking[..sim.truth.len().min(sim.tracking.len())]);
    let mut source = DatagramSource::simulated("simulated stream", datagrams, realtime.then_some(s.rate_hz));
    let stop: StopFlag = stop_on_signals(StopFlag::default());
    let start = Instant::now();
    let mut run = DemoRun {
        p: Pipeline::new(tracker, sinks, source.name()),
        truth: &sim.truth,
        next: 0,
        total: Accuracy::default(),
        window: Accuracy::default(),
        realtime,
        start,
        last_report: start,
        duration_s: s.tracking_s,
    };
    source.run(&mut run, &stop)?;
    let DemoRun { p, total, .. } = run;
    let stopped = stop.load(Ordering::Relaxed);
    let summary = p.finish()?;
    if stopped {
        eprintln!("stopped (signal)");
    }
    eprintln!("{}", summary.stats);
    eprintln!(
        "latency from arrival to every sink{}: {}",
        if realtime {
            format!(
                " (the viewer included, one frame every 1/{} s with the thread asleep in between; `cargo bench -p fingertrack-live --bench live` measures the gl path alone, frames back to back)",
                s.rate_hz
            )
        } else {
            String::new()
        },
        summary.latency.summary()
    );
    let sinks = summary.sinks.summary();
    if !sinks.is_empty() {
        eprintln!("{sinks}");
    }
    eprintln!("\n3. accuracy against the simulator's ground truth");
    eprint!("{}", total.table());
    println!(
        "demo: {} frames tracked in {:.3} s ({:.0} frames/s); long-finger joint RMS {:.2} mm, thumb {:.2} mm",
        summary.stats.frames,
        summary.seconds,
        summary.stats.frames as f64 / summary.seconds.max(1e-9),
        total.long_finger_rms().unwrap_or(f64::NAN),
        total.rms_over(&[Finger::Thumb], &[1, 2, 3]).unwrap_or(f64::NAN)
    );
    if let Some(dir) = &a.out {
        eprintln!("files in {}: calib.dtrack track.dtrack device.toml truth.jsonl profile.toml result.jsonl result.gl.dtrack", dir.display());
    }
    Ok(())
}

/// The demo's tracking: the pipeline, and the error of each tracked frame against the truth of
/// its datagram, over the run and (printed and sent to the viewers every second, in real time)
/// over the last second.
struct DemoRun<'a> {
    p: Pipeline,
    truth: &'a [FrameResult],
    /// The index of the next datagram (and of its truth).
    next: usize,
    total: Accuracy,
    window: Accuracy,
    realtime: bool,
    start: Instant,
    last_report: Instant,
    duration_s: f64,
}

impl Consumer for DemoRun<'_> {
    fn input_stats(&mut self) -> &mut SourceStats {
        self.p.input_stats()
    }

    fn datagram(&mut self, datagram: &[u8], received: Instant) -> Result<bool> {
        self.next += 1;
        self.p.datagram(datagram, received)
    }

    fn stream_time(&self) -> Option<f64> {
        self.p.stream_time()
    }

    fn use_frame(&mut self, arrival: Instant) -> Result<Flow> {
        if !self.p.admit(arrival)? {
            return Ok(Flow::Continue);
        }
        let p = &mut self.p;
        let truth = &self.truth[self.next - 1];
        self.total.add(truth, p.result());
        self.window.add(truth, p.result());
        let now = Instant::now();
        if self.realtime && now.duration_since(self.last_report) >= Duration::from_secs(1) {
            self.last_report = now;
            p.tick(now);
            let t = now.duration_since(self.start).as_secs_f64();
            let (window, total) = (&self.window, &self.total);
            p.sinks().publish(format!(
                "{{\"type\":\"demo\",\"frame\":{},\"elapsed_s\":{t:.3},\"duration_s\":{:.3},\"window_s\":1,\"long_rms_mm\":{},\"thumb_rms_mm\":{},\"total_long_rms_mm\":{},\"total_thumb_rms_mm\":{}}}",
                p.result().frame,
                self.duration_s,
                rms_json(window.long_finger_rms()),
                rms_json(window.thumb_rms()),
                rms_json(total.long_finger_rms()),
                rms_json(total.thumb_rms())
            ));
            let browsers: usize = p.sinks().viewers().iter().map(Viewer::clients).sum();
            eprintln!(
                "  {t:5.1} s  error against truth, last second: long fingers {:.2} mm RMS, thumb {:.2} mm RMS; latency {}{}",
                window.long_finger_rms().unwrap_or(f64::NAN),
                window.thumb_rms().unwrap_or(f64::NAN),
                p.latency().summary(),
                if p.sinks().viewers().is_empty() { String::new() } else { format!("; {browsers} browser(s)") }
            );
            self.window = Accuracy::default();
        }
        Ok(Flow::Continue)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_sim::{CalibrationSteps, HandKind, Realism, Routine};

    /// By default the demo is a realistic strapped hand doing the mixed routine, calibrated with
    /// every step; flags given win, and a scenario file is left to say what it says.
    #[test]
    fn the_demo_defaults_to_every_step_on_a_strapped_hand() {
        let s = scenario(&demo_options(&ScenarioArgs::default())).unwrap();
        assert_eq!(s.hand, HandKind::Realistic(Realism::STRAPPED));
        assert_eq!(s.routine, Routine::Mixed);
        assert_eq!(s.calibration_steps(), Some(CalibrationSteps::All));
        let given = ScenarioArgs { calibration: Some("paper".into()), hand: Some("model".into()), ..ScenarioArgs::default() };
        let s = scenario(&demo_options(&given)).unwrap();
        assert_eq!((s.hand, s.calibration_steps()), (HandKind::Model, Some(CalibrationSteps::Paper)));
        let one = ScenarioArgs { calibration_contact_s: Some(0.0), ..ScenarioArgs::default() };
        let s = scenario(&demo_options(&one)).unwrap();
        assert_eq!([s.calibration_thumb_bend_s, s.calibration_curl_s, s.calibration_contact_s], [5.0, 40.0, 0.0]);
        let file = ScenarioArgs { scenario: Some("x.toml".into()), ..ScenarioArgs::default() };
        assert_eq!(demo_options(&file).calibration, None);
    }
}
