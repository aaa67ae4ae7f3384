//! `--input qtm:HOST[:PORT]` and `--input natnet:SERVER[:PORT]`: live frames from another mocap
//! system's server (`fingertrack-mocap`), fed into the same [`Pipeline`] as DTrack datagrams.

use crate::live::Pipeline;
use crate::udp::POLL;
use crate::{CliError, Result, err};
use fingertrack_core::device::DeviceConfig;
use fingertrack_dtrack::Frame;
use fingertrack_mocap::natnet_client::{NatNetClient, NatNetConfig};
use fingertrack_mocap::qtm_client::QtmClient;
use fingertrack_mocap::{HandBinding, MocapSource, StreamMapping, UpAxis};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A `--input` naming a mocap server.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MocapInput {
    /// `qtm:HOST[:PORT]` (default port 22223, QTM's little-endian RT port).
    Qtm { host: String, port: u16 },
    /// `natnet:SERVER[:PORT]` (default command port 1510; frames by multicast on 239.255.42.99,
    /// data port 1511, or unicast to the same socket).
    NatNet { host: String, port: u16 },
}

impl MocapInput {
    /// `Some` when `input` has a mocap prefix (`qtm:`), with the parsed address or its error.
    pub fn parse(input: &str) -> Option<Result<MocapInput>> {
        if let Some(rest) = input.strip_prefix("natnet:") {
            return Some(host_port(input, rest, fingertrack_mocap::natnet::COMMAND_PORT).map(|(host, port)| MocapInput::NatNet { host, port }));
        }
        let rest = input.strip_prefix("qtm:")?;
        Some(host_port(input, rest, fingertrack_mocap::qtm::DEFAULT_PORT).map(|(host, port)| MocapInput::Qtm { host, port }))
    }

    /// The input as given, normalised.
    pub fn name(&self) -> String {
        match self {
            MocapInput::Qtm { host, port } => format!("qtm:{host}:{port}"),
            MocapInput::NatNet { host, port } => format!("natnet:{host}:{port}"),
        }
    }

    /// The client, with the device's rigid-body names and labelled markers and its `[stream]`
    /// units and axes (QTM: mm; NatNet: metres; the room as sent).
    pub fn open(&self, device: &DeviceConfig) -> Box<dyn MocapSource + Send> {
        match self {
            MocapInput::Qtm { host, port } => Box::new(QtmClient::new(host, *port, mapping(device, 1.0))),
            MocapInput::NatNet { host, port } => Box::new(NatNetClient::new(NatNetConfig::motive(host, *port), mapping(device, 1000.0))),
        }
    }
}

/// `HOST`, `HOST:PORT`, `[IPv6]` or `[IPv6]:PORT`.
fn host_port(input: &str, s: &str, default: u16) -> Result<(String, u16)> {
    let bad = || CliError(format!("--input {input:?}: expected HOST or HOST:PORT"));
    if let Some(v6) = s.strip_prefix('[') {
        let (host, after) = v6.split_once(']').ok_or_else(bad)?;
        let port = match after.strip_prefix(':') {
            Some(p) => p.parse().map_err(|_| bad())?,
            None if after.is_empty() => default,
            None => return Err(bad()),
        };
        return Ok((host.to_string(), port));
    }
    let (host, port) = match s.rsplit_once(':') {
        Some((h, p)) => (h, p.parse::<u16>().map_err(|_| bad())?),
        None => (s, default),
    };
    if host.is_empty() || host.contains(':') || port == 0 {
        return Err(bad());
    }
    Ok((host.to_string(), port))
}

/// What to take from the stream for this device.
pub fn mapping(device: &DeviceConfig, default_unit_mm: f64) -> StreamMapping {
    StreamMapping {
        hands: device
            .hands
            .iter()
            .map(|h| HandBinding { target: h.target, rigid_body: h.rigid_body.clone(), labelled: h.labelled_markers.iter().map(|(_, l)| l.clone()).collect() })
            .collect(),
        up: if device.stream.y_up == Some(true) { UpAxis::YToZ } else { UpAxis::AsSent },
        unit_mm: device.stream.unit_mm.unwrap_or(default_unit_mm),
    }
}

/// Copies the client's counters into the pipeline's input counters and prints its messages.
/// `seen` is the count of problems already copied (the reasons are copied only when it changes).
fn report(p: &mut Pipeline, src: &mut dyn MocapSource, seen: &mut u64) {
    for m in src.take_messages() {
        eprintln!("{m}");
    }
    let s = src.stats();
    p.input.datagrams = s.packets;
    p.input.datagrams_rejected = s.rejected;
    let problems = s.rejected + s.connection_failures + s.dropped + s.out_of_order + s.reconnects + s.restarts;
    if problems == *seen {
        return;
    }
    *seen = problems;
    p.input.reasons = s.reasons.clone();
    for (what, n) in [("frames lost (frame-number gaps)", s.dropped), ("frames out of order (skipped)", s.out_of_order), ("reconnects", s.reconnects)] {
        if n > 0 {
            p.input.reasons.insert(what.to_string(), n);
        }
    }
}

/// Reads frames from `src` until `stop` is set or `max_frames` were tracked; each frame is
/// recorded (as a DTrack datagram, when `record`), tracked and sent to the sinks before the next
/// one is read. Connection problems never end the run: the client reconnects with back-off.
pub fn run(p: &mut Pipeline, src: &mut dyn MocapSource, stop: &AtomicBool, max_frames: Option<u64>, record: bool) -> Result<()> {
    let mut frames = 0u64;
    let mut datagram = Vec::new();
    let mut seen = 0;
    while !stop.load(Ordering::Relaxed) && max_frames.is_none_or(|m| frames < m) {
        if let Some(arrival) = src.poll(p.frame_mut(), POLL) {
            frames += 1;
            if record {
                datagram.clear();
                fingertrack_dtrack::write_frame(&mut datagram, p.frame());
                p.record(&datagram)?;
            }
            p.track(arrival)?;
        }
        report(p, src, &mut seen);
        p.tick(Instant::now());
    }
    seen = u64::MAX;
    report(p, src, &mut seen);
    Ok(())
}

/// For `calibrate --live`: a thread that reads `input` and sends each frame as a DTrack datagram
/// to a local UDP port, which the live calibration then listens on. Stops when the returned
/// flag is set.
pub fn bridge(input: &MocapInput, device: &DeviceConfig) -> Result<(SocketAddr, Arc<AtomicBool>, std::thread::JoinHandle<()>)> {
    let probe = UdpSocket::bind("127.0.0.1:0").map_err(|e| CliError(format!("local bridge for {}: {e}", input.name())))?;
    let addr = probe.local_addr()?;
    drop(probe);
    let out = UdpSocket::bind("127.0.0.1:0").map_err(|e| CliError(format!("local bridge for {}: {e}", input.name())))?;
    let done = Arc::new(AtomicBool::new(false));
    let flag = done.clone();
    let mut src = input.open(device);
    eprintln!("reading {} (frames passed on as DTrack datagrams to udp:{addr})", input.name());
    let thread = std::thread::spawn(move || {
        let mut frame = Frame::default();
        let mut datagram = Vec::new();
        while !flag.load(Ordering::Relaxed) {
            if src.poll(&mut frame, POLL).is_some() {
                datagram.clear();
                fingertrack_dtrack::write_frame(&mut datagram, &frame);
                let _ = out.send_to(&datagram, addr);
            }
            for m in src.take_messages() {
                eprintln!("{m}");
            }
        }
        eprintln!("{}: {}", src.name(), src.stats().summary());
    });
    Ok((addr, done, thread))
}

/// Rejects options that only make sense for DTrack's UDP input or recordings.
pub fn check_args(input: &MocapInput, rate: Option<f64>) -> Result<()> {
    if rate.is_some() {
        return err(format!("--rate paces a recording; {} arrives at its own rate", input.name()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_hosts_and_ports() {
        assert_eq!(MocapInput::parse("qtm:10.0.0.5").unwrap().unwrap(), MocapInput::Qtm { host: "10.0.0.5".into(), port: 22223 });
        assert_eq!(MocapInput::parse("qtm:qtm-pc:22222").unwrap().unwrap(), MocapInput::Qtm { host: "qtm-pc".into(), port: 22222 });
        assert_eq!(MocapInput::parse("qtm:[::1]:5").unwrap().unwrap(), MocapInput::Qtm { host: "::1".into(), port: 5 });
        assert!(MocapInput::parse("qtm:").unwrap().is_err());
        assert!(MocapInput::parse("qtm:host:port").unwrap().is_err());
        assert!(MocapInput::parse("qtm:host:0").unwrap().is_err());
        assert_eq!(MocapInput::parse("natnet:motive-pc").unwrap().unwrap(), MocapInput::NatNet { host: "motive-pc".into(), port: 1510 });
        assert!(MocapInput::parse("udp:0.0.0.0:5000").is_none());
        assert!(MocapInput::parse("take.dtrack").is_none());
    }
}
