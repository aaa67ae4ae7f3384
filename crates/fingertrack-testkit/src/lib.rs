//! Test support shared by fingertrack's crates (a dev-dependency only).
//!
//! [`oracles`]: independent Python programs from PyPI (C3D and BVH readers, pandas, pylsl, the
//! real QTM and NatNet clients) that the tests install themselves, pinned, into the build's
//! target directory — never into the user's Python.
//!
//! [`server_thread`]: the thread of an emulated server (QTM, Motive), stopped when dropped.
//!
//! [`structure`]: the layout checks of a crate's sources (module circles, long files, module docs).
//!
//! `qualisys_hand` (feature `qualisys-hand`): the real Qualisys take in `testdata/`, its
//! device, import settings and the profile built from its labelled tips.

pub mod oracles;
pub mod server_thread;
pub mod structure;
#[cfg(feature = "qualisys-hand")]
pub mod qualisys_hand;
