//! # fingertrack-core
//!
//! The hand model and the mathematics of fingertrack, free of I/O: names of the hand's parts,
//! the device file, the DIP/PIP coupling, forward and inverse kinematics of long fingers and the
//! thumb, the calibrated hand profile, calibration from recorded motions, marker identification
//! and the per-frame tracker. Method: docs/method.md (after Hillebrand et al.,
//! "Inverse Kinematic Infrared Optical Finger Tracking").
//!
//! Units: millimetres and radians inside; degrees only at the output boundary.

// `!(x > 0.0)` is used on purpose: it is also true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod anatomy;
pub mod assign;
pub mod bvh;
pub mod calibrate;
pub mod coupling;
pub mod device;
pub mod fit_check;
pub mod gl;
pub mod long_finger;
pub mod motion;
pub mod openxr;
pub mod output;
pub mod profile;
pub mod rigid;
pub mod thumb;
pub mod tracker;

/// Phalanx proportions and per-finger DIP/PIP coupling: the tip hold and the curl of the
/// calibration (their modules live in [`calibrate`]).
pub mod proportions {
    pub use crate::calibrate::props::*;
}
/// The contact calibration: tip presses and pinches (their modules live in [`calibrate`]).
pub mod contact {
    pub use crate::calibrate::contact::*;
}

pub use anatomy::{Finger, MarkerSite, Side};
pub use coupling::{Coupling, CouplingLaw};
pub use rigid::RigidTransform;
