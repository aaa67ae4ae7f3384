//! Test support shared by fingertrack's crates (a dev-dependency only).
//!
//! [`oracles`]: independent Python programs from PyPI (C3D and BVH readers, pandas, pylsl, the
//! real QTM and NatNet clients) that the tests install themselves, pinned, into the build's
//! target directory — never into the user's Python.
//!
//! [`structure`]: the layout checks of a crate's sources (module circles, long files, module docs).

pub mod oracles;
pub mod structure;
