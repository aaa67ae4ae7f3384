//! # fingertrack-core
//!
//! The hand model and the mathematics of fingertrack, free of I/O: names of the hand's parts,
//! the device file, the DIP/PIP coupling, forward and inverse kinematics of long fingers and the
//! thumb, the calibrated hand profile, calibration from recorded motions, marker identification
//! and the per-frame tracker. Method: docs/method.md (after Hillebrand et al.,
//! "Inverse Kinematic Infrared Optical Finger Tracking").
//!
//! Units: millimetres and radians inside; degrees only at the output boundary.
//!
//! ## From a datagram to a `gl` line
//!
//! A [`device::DeviceConfig`] says what is strapped on the hand, a [`profile::Profile`] is the
//! calibrated hand (written by `fingertrack calibrate`); a [`tracker::Tracker`] turns each parsed
//! DTrack frame into a [`output::FrameResult`], and [`gl::gl_hand`] gives the DTrack finger
//! tracking (`gl`) form of each hand. Here a right index finger of phalanges 45, 25 and 20 mm with
//! its marker 6 mm beyond the finger tip is held straight along the hand's x axis: the marker is
//! 96 mm from the MCP, the tip sphere (radius 8 mm) is centred 82 mm from it, the DIP 70 mm.
//!
//! ```
//! use fingertrack_core::device::DeviceConfig;
//! use fingertrack_core::gl::{gl_hand, rebuild_finger};
//! use fingertrack_core::profile::Profile;
//! use fingertrack_core::tracker::{Tracker, TrackerSettings};
//! use fingertrack_dtrack::{Frame, parse_datagram, parse_gl_datagram, write_gl_datagram};
//!
//! let device = DeviceConfig::from_toml_str(r#"
//!     [[hand]]
//!     name = "right"
//!     side = "right"
//!     target = 0
//!     fingers = ["index"]
//!     slots = [["index"]]
//! "#).unwrap();
//! // The hand frame coincides with the target's (an identity [hand.frame]).
//! let profile = Profile::from_toml_str(r#"
//!     format = "fingertrack-profile"
//!     version = 1
//!     [[hand]]
//!     name = "right"
//!     side = "right"
//!     target = 0
//!     up_conditioning = 1.0
//!     [hand.coupling]
//!     law = "paper"
//!     [hand.frame]
//!     origin_mm = [0.0, 0.0, 0.0]
//!     x = [1.0, 0.0, 0.0]
//!     y = [0.0, 1.0, 0.0]
//!     z = [0.0, 0.0, 1.0]
//!     [[hand.finger]]
//!     name = "index"
//!     mcp_mm = [0.0, 0.0, 0.0]
//!     up = [0.0, 0.0, 1.0]
//!     neutral = [1.0, 0.0, 0.0]
//!     lengths_mm = [45.0, 25.0, 20.0]
//!     tip_offset_mm = 6.0
//!     tip_radius_mm = 8.0
//!     straight_distance_mm = 96.0
//!     [hand.finger.quality]
//!     samples = 100
//!     arc_deg = 90.0
//!     rms_mm = 0.3
//! "#).unwrap();
//!
//! // DTrack datagrams at 60 Hz: the hand target at (100, 200, 300) mm, unrotated, and the index
//! // marker 96 mm ahead of it along x. A new marker track is reported from its second
//! // measurement on (a single stray point never moves a finger), so three frames are sent.
//! let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).unwrap();
//! let mut result = tracker.new_result();
//! let mut frame = Frame::default();
//! for n in 1..=3 {
//!     let datagram = format!(
//!         "fr {n}\nts {:.6}\n6d 1 [0 1.000][100 200 300 0 0 0][1 0 0 0 1 0 0 0 1]\n3d 1 [1 1.000][196 200 300]\n",
//!         n as f64 / 60.0
//!     );
//!     parse_datagram(datagram.as_bytes(), &mut frame).unwrap();
//!     tracker.process(&frame, &mut result);
//! }
//!
//! let hands: Vec<_> = result.hands.iter().filter(|h| h.tracked).map(gl_hand).collect();
//! let mut line = Vec::new();
//! write_gl_datagram(&mut line, result.frame, result.ts, 1, &hands);
//! let text = String::from_utf8(line.clone()).unwrap();
//! assert!(text.contains("gl 1 [0 "), "{text}");
//!
//! // Read back as a DTrack client would: five fingers (untracked ones have zero length), the
//! // index tip sphere 82 mm out on x, and its chain rebuilt by the clients' rule back to the MCP.
//! let gl = parse_gl_datagram(&line).unwrap();
//! let hand = &gl.hands[0];
//! assert_eq!((hand.finger_count, hand.position), (5, [100.0, 200.0, 300.0]));
//! let index = &hand.fingers[1];
//! let near = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 0.01);
//! assert!(near(index.tip, [82.0, 0.0, 0.0]), "{:?}", index.tip);
//! let [mcp, pip, dip, _centre] = rebuild_finger(index);
//! assert!(near(dip.to_array(), [70.0, 0.0, 0.0]) && near(pip.to_array(), [45.0, 0.0, 0.0]), "{dip} {pip}");
//! assert!(near(mcp.to_array(), [0.0, 0.0, 0.0]), "{mcp}");
//! ```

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
