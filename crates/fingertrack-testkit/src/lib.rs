//! Test support shared by fingertrack's crates (a dev-dependency only).
//!
//! [`oracles`]: independent Python programs from PyPI (C3D and BVH readers, pandas, pylsl, the
//! real QTM and NatNet clients) that the tests install themselves, pinned, into the build's
//! target directory — never into the user's Python.

pub mod oracles;
