//! # fingertrack-sim
//!
//! Simulated hands, motions and tracker output with ground truth, for testing and evaluating
//! fingertrack without a tracking system. Deterministic: a [`Scenario`] (with its seed) names one
//! session forever, on every platform (own xoshiro256** generator, no `rand`).
//!
//! A session is what a user with an A.R.T. DTrack finger tracker would record: a rigid hand target
//! on the back of the hand (`6d`) and one active marker per finger tip plus one on the thumb nail
//! (`3d`, unlabelled, lit by a time-division schedule), first during the calibration motions of
//! model.md, then during free motion. [`simulate`] returns the DTrack frames, the device file and
//! the noiseless truth of every joint in the JSONL schema (interfaces.md §5); [`write_files`]
//! writes what `fingertrack simulate` produces (interfaces.md §7).
//!
//! ```
//! use fingertrack_sim::{Scenario, simulate};
//! let sim = simulate(&Scenario { tracking_s: 1.0, calibration_s: 2.0, ..Scenario::default() });
//! assert_eq!(sim.calibration.len(), 240);
//! assert_eq!(sim.tracking.len(), 120);
//! assert_eq!(sim.tracking[0].number, 1240); // the counter continues the calibration's
//! assert_eq!(sim.calibration[0].markers.len(), 1); // one marker per slot
//! let index = &sim.truth[0].hands[0].fingers[1];
//! assert_eq!(index.finger, fingertrack_core::Finger::Index);
//! ```
//!
//! ## Decisions
//! - **The hand** ([`model_hand`]) follows the paper's model exactly (Fibonacci phalanges, one up
//!   vector, the paper's coupling, a planar equal-link thumb) and its coordinate system is exactly
//!   the one model.md's calibration defines (origin index MCP, z = the common up vector, y along
//!   the MCP row), so a perfect calibration recovers `hand_pose` of the truth.
//! - **Truth angles**: abduction is relative to each finger's geometric neutral direction
//!   (`LongFingerGeometry::neutral`), not to the calibration sprawl; the sprawl is at
//!   [`SimHand::spread_deg`]. A calibration that takes the sprawl direction as neutral reports
//!   abduction offset by the spread.
//! - **Frames**: the calibration starts at `first_frame`, the tracking recording continues the
//!   counter and the time (`ts` = 36000 + t) of the same session. One `6d` body (quality 1), a
//!   `6dcal 1` line, and the `3d` markers lit in that frame (`slots[(fr + slot_phase) mod len]`),
//!   shuffled, with running ids from 1 (a new id for every report, as DTrack gives to a marker
//!   that reappears), quality 1. [`Simulation::calibration_labels`] / [`Simulation::tracking_labels`]
//!   give the true name of each `3d` entry.
//! - **Truth** finger states are all `measured` with confidence 1, whether or not the finger's
//!   marker was lit in that frame; `tip` is the finger end, `outer_frame`, `tip_hand` in hand
//!   coordinates, tip radius the per-finger default.
//! - **Noise** streams are separate from the motion streams: changing a noise level never changes
//!   the motion, the schedule, the shuffling or the ids.

pub mod faults;
pub mod hand;
pub mod motion;
pub mod rng;
pub mod routine;
pub mod signal;
pub mod simulate;

pub use faults::{FaultLog, Faults, Occlusion};
pub use hand::{SimHand, fibonacci_lengths, model_hand};
pub use motion::{CalibrationMotion, CalibrationPhase, FreeMotion, HandAngles, PairMotion, RoomMotion};
pub use rng::Rng;
pub use routine::{CrossingMotion, FistMotion, MixedMotion, Motion, PinchMotion, Routine};
pub use simulate::{HandCalibration, PointLabel, Scenario, Simulation, simulate, simulate_hand, simulate_pair, write_files};
