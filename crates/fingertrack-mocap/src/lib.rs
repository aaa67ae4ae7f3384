//! Live input from the motion-capture systems labs already own, as DTrack frames.
//!
//! - [`qtm`]: the Qualisys Track Manager real-time protocol (TCP, binary little-endian packets):
//!   the pure packet codec, and [`qtm_client::QtmClient`], the client with its connection,
//!   version negotiation, XML parameters and streaming of `6D`, `3D` and `3DNoLabels`.
//! - [`natnet`]: OptiTrack's NatNet (Motive), UDP: the pure message codecs for NatNet 2.x, 3.x and
//!   4.x, and [`natnet_client::NatNetClient`], the client with its connect, server info, model
//!   definitions (names → ids) and frames by multicast or unicast.
//! - [`map`]: what of a stream becomes the frame the tracker reads: the hand's rigid body by its
//!   name in that system (or by index/id), labelled markers taken by name, unlabelled markers as
//!   they come, units and up axis converted, values at DTrack's resolution (1 µm, 1e-6).
//! - [`reconnect`]: the clients' one reconnect policy (back-off, reconnect count).
//! - [`stats`]: what a client received, rejected, lost to gaps or got out of order, and how
//!   often it reconnected.
//!
//! The codecs never panic and never allocate per packet once their buffers have grown; the
//! clients never panic either: a bad packet is counted by reason and skipped, a connection that
//! breaks is reopened with back-off.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod map;
pub mod natnet;
pub mod natnet_client;
pub mod qtm;
pub mod qtm_client;
pub mod reconnect;
pub mod stats;

pub use map::{HandBinding, StreamMapping, UpAxis};
pub use stats::StreamStats;

use fingertrack_dtrack::Frame;
use std::time::{Duration, Instant};

/// A live source of frames from another mocap system.
pub trait MocapSource {
    /// Waits at most about `wait` for the next frame and writes it into `frame`; returns when
    /// its packet had arrived, or `None` when no frame came (the connection is being opened or
    /// reopened, the server sends nothing, or packets were rejected: see [`MocapSource::stats`]).
    fn poll(&mut self, frame: &mut Frame, wait: Duration) -> Option<Instant>;
    /// The source's name and counters.
    fn log(&self) -> &SourceLog;
    /// The same, for taking the messages.
    fn log_mut(&mut self) -> &mut SourceLog;
    /// The counters so far.
    fn stats(&self) -> &StreamStats {
        &self.log().stats
    }
    /// Messages for the user since the last call (connections, mapping, the first rejections).
    fn take_messages(&mut self) -> Vec<String> {
        self.log_mut().stats.take_messages()
    }
    /// The source as given (`qtm:HOST:PORT`, `natnet:SERVER:PORT`).
    fn name(&self) -> &str {
        &self.log().name
    }
}

/// What every [`MocapSource`] keeps about itself.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceLog {
    /// The source as given (`qtm:HOST:PORT`, `natnet:SERVER:PORT`).
    pub name: String,
    /// Its counters and messages.
    pub stats: StreamStats,
}
