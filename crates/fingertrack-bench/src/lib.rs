//! # fingertrack-bench
//!
//! Benchmarks of fingertrack (`cargo bench -p fingertrack-bench`; results and commands in the
//! workspace's `BENCHMARKS.md`), and what they need:
//!
//! - [`fixture`]: identical inputs for every solver — a simulated model-conforming hand,
//!   calibrated by fingertrack, with labelled markers and ground truth in hand coordinates.
//! - [`solvers`]: fingertrack's closed-form inverse kinematics and two peers on the same chains:
//!   the `k` crate's Jacobian solver and FABRIK ([`fabrik`], written here from the algorithm).
//! - [`scale`]: one stream of N hands (N targets) for the scale benchmark.
//! - [`files`]: simulated recordings written once into the target directory.
//!
//! This crate is not a default member of the workspace: the peers pull nalgebra, and
//! `cargo test --release` at the top should stay cheap.

pub mod fabrik;
pub mod files;
pub mod fixture;
pub mod scale;
pub mod solvers;
