//! The `fingertrack` command: a thin layer over the library crates.
//!
//! - [`source`]: where DTrack datagrams come from (one [`source::DatagramSource`]: a UDP socket,
//!   a recording as fast as possible or paced, the demo's simulated stream), with counters of
//!   what was rejected and the frame-counter gate.
//! - [`sink`]: where results go (JSON Lines and DTrack `gl` files, `gl` over UDP, the browser
//!   viewer), chosen by the form of `--output`.
//! - [`live`]: the per-datagram path (parse → track → every sink), fed by a `DatagramSource`.
//! - [`udp`], [`viewer`], [`http`], [`queue`], [`latency`], [`signal`]: sockets, the viewer server
//!   (page + WebSocket, its limited HTTP request reader), the drop-oldest queue for slow consumers,
//!   latency percentiles, Ctrl-C.
//! - [`paths`]: outputs never overwrite inputs; profiles replaced atomically.
//! - [`mocap`]: live input from QTM (`qtm:HOST[:PORT]`) and NatNet servers, through `fingertrack-mocap`.
//! - [`calibrate`]: `calibrate` from a recording; [`calibrate_live`]: `calibrate --live`, the
//!   guided calibration on a live stream.
//! - [`run`]: the command line and its dispatch; `track`/`view` in [`track`], `demo` in [`demo`],
//!   `simulate` (and the simulated session's options) in [`simulate`].
//! - [`settings`]: the tracker's command-line options.
//! - [`import`]: the subcommand `import` (Qualisys TSV, C3D → DTrack recording).
//! - [`eval`]: the subcommand `eval` (evaluator, report, the paper's figures, the suite; in `fingertrack-eval`).
//! - [`export`]: the subcommand `export` (a result as a BVH hand skeleton, a CSV table or C3D points; the last two in [`flat`]).

pub mod calibrate;
pub mod calibrate_live;
pub mod demo;
pub mod eval;
pub mod export;
pub mod flat;
pub mod http;
pub mod import;
pub mod instructions;
pub mod latency;
pub mod live;
pub mod lsl;
pub mod mocap;
pub mod paths;
pub mod queue;
pub mod run;
pub mod settings;
pub mod signal;
pub mod simulate;
pub mod sink;
pub mod source;
pub mod track;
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

static EXIT_STATUS: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(2);

/// Sets the exit status the command ends with when it returns an error (2 unless set: a usage or
/// input error; 3–5 an output failed, see [`live::LiveSummary::error`]).
pub fn set_exit_status(code: i32) {
    EXIT_STATUS.store(code, std::sync::atomic::Ordering::Relaxed);
}

/// The exit status for an error returned by [`run::run`].
pub fn exit_status() -> i32 {
    EXIT_STATUS.load(std::sync::atomic::Ordering::Relaxed)
}

/// Builds an error with context.
pub fn err<T>(msg: impl Into<String>) -> Result<T> {
    Err(CliError(msg.into()))
}
