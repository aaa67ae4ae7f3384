//! fingertrack's live service: DTrack datagrams in, tracked hands out to every sink, one
//! datagram at a time. The `fingertrack` command is a thin layer over it.
//!
//! One datagram from the socket to the `gl` line (docs/architecture.md):
//! [`udp`] opens the socket → [`source`] receives it ([`source::DatagramSource`]) and counts what
//! is cut → [`live`] records, parses (through `fingertrack-dtrack`), passes the frame-counter gate
//! and tracks it (`fingertrack-core`'s `Tracker`) → [`sink`] writes the `gl` datagram and the
//! other outputs.
//!
//! - [`source`]: where DTrack datagrams come from (a UDP socket, a recording as fast as possible
//!   or paced, the simulator's stream), the counters of what was rejected, the frame-counter gate.
//! - [`live`]: the per-datagram path (parse → track → every sink) and its status and summary.
//! - [`sink`]: where results go (JSON Lines and DTrack `gl` files, `gl` over UDP, the browser
//!   viewer, LSL), chosen by the form of `--output`.
//! - [`udp`], [`viewer`], [`http`], [`queue`], [`latency`], [`signal`], [`lsl`]: sockets, the
//!   viewer server (page + WebSocket, its limited HTTP request reader), the drop-oldest queue for
//!   slow consumers, latency percentiles, Ctrl-C, the Lab Streaming Layer outlet.
//! - [`mocap`]: live input from QTM (`qtm:HOST[:PORT]`) and NatNet servers, through
//!   `fingertrack-mocap`, into the same pipeline.

pub mod http;
pub mod latency;
pub mod live;
pub mod lsl;
pub mod mocap;
pub mod queue;
pub mod signal;
pub mod sink;
pub mod source;
pub mod udp;
pub mod viewer;

/// An error for the user: one line, no backtrace.
#[derive(Debug)]
pub struct CliError(pub String);

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CliError {}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError(e.to_string())
    }
}

pub type Result<T> = std::result::Result<T, CliError>;

/// Builds an error with context.
pub fn err<T>(msg: impl Into<String>) -> Result<T> {
    Err(CliError(msg.into()))
}
