//! The `fingertrack` command: a thin layer over the library crates.
//!
//! - The live service is the crate `fingertrack-live` (its modules are re-exported here under
//!   their names): [`source`] (where DTrack datagrams come from: one [`source::DatagramSource`]
//!   for a UDP socket, a recording as fast as possible or paced, the demo's simulated stream),
//!   [`live`] (the per-datagram path: parse → track → every sink), [`sink`] (JSON Lines and
//!   DTrack `gl` files, `gl` over UDP, the browser viewer, LSL), [`udp`], [`viewer`], [`http`],
//!   [`queue`], [`latency`], [`signal`], [`lsl`], and [`mocap`] (live input from QTM and NatNet).
//! - [`paths`]: outputs never overwrite inputs; profiles replaced atomically.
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
pub mod import;
pub mod instructions;
pub mod paths;
pub mod run;
pub mod settings;
pub mod simulate;
pub mod track;

pub use fingertrack_live::{CliError, Result, err};
pub use fingertrack_live::{http, latency, live, lsl, mocap, queue, signal, sink, source, udp, viewer};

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
