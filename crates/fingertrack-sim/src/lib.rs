//! # fingertrack-sim
//!
//! Simulated hands (the paper's model, or realistic ones), motions and tracker output with ground truth, for testing and evaluating
//! fingertrack without a tracking system. Deterministic: a [`Scenario`] (with its seed) names one
//! session forever, on every platform (own xoshiro256** generator, no `rand`).
//!
//! A session is what a user with an A.R.T. DTrack finger tracker would record: a rigid hand target
//! on the back of the hand (`6d`) and one active marker per finger tip plus one on the thumb nail
//! (`3d`, unlabelled, lit by a time-division schedule), first during the calibration motions of
//! docs/method.md, then during a tracked [`Routine`] (free motion by default; pinches, fists, crossing
//! fingers or a mix for checking marker identification), optionally with [`Faults`] (lost
//! datagrams, occluded markers, ghost points, a hidden marker, a missing target). [`simulate()`]
//! returns the DTrack frames, the device file, the true label of every `3d` entry and the
//! noiseless truth of every joint in the JSONL schema (docs/output.md); [`simulate_pair`] does
//! the same for a right and a left hand in one stream; [`write_files`] writes what
//! `fingertrack simulate` produces (docs/output.md).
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
//!
//! // Hard motions with adverse faults, and two hands in one stream.
//! use fingertrack_sim::{Faults, PointLabel, Routine, simulate_pair};
//! let s = Scenario { routine: Routine::Mixed, faults: Faults::adverse(), calibration_s: 1.0, tracking_s: 2.0, ..Scenario::default() };
//! let pair = simulate_pair(&s);
//! assert_eq!(pair.calibrations.len(), 2);
//! assert_eq!(pair.tracking.len() + pair.fault_log.datagrams_lost, 240);
//! let labels = &pair.tracking_labels[0];
//! assert!(labels.iter().all(|l| matches!(l, PointLabel::Marker { hand: 0 | 1, .. } | PointLabel::Ghost)));
//! ```
//!
//! ## Decisions
//! - **The hand** ([`model_hand`]) follows the paper's model exactly (Fibonacci phalanges, one up
//!   vector, the paper's coupling, a planar equal-link thumb) and its coordinate system is exactly
//!   the one docs/method.md's calibration defines (origin index MCP, z = the common up vector, y along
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
//! - **One stream per concern**: the RNG streams are numbered (hand `1`, calibration `2`, free
//!   motion `3`, room `4`, noise `5`, order `6`, a second hand `100 + k`, every further concern
//!   its own number), so that a routine, a fault or a second hand never moves the numbers of
//!   the others; a fingerprint test checks that a seed gives the same session on every run.
//! - **Labels** ([`PointLabel`]): per `3d` entry `Marker { hand, name }` (hand = index in the
//!   device file) or `Ghost`.
//! - **Routines** ([`Routine`], [`routine`]): smooth key-pose excursions (open → key pose → hold →
//!   open), a few variants in turn; the long fingers always follow the coupling exactly. Pinch
//!   solves the thumb by a small Levenberg–Marquardt search (positions realistic, the pads'
//!   orientation not: the model's planar thumb cannot pronate); crossing turns index and middle
//!   beyond the normal abduction range on purpose; the mix runs free, pinch, fist, crossing for
//!   6 s each with 1 s blends. Motion time starts at the first tracking frame.
//! - **Faults** ([`Faults`]) touch the tracking frames only and come from their own streams
//!   (`7` loss, `8` occlusion, `9` ghosts, `10` target missing), a fixed number of draws per
//!   frame, hand and lit marker: the same seed with and without faults gives the same motion,
//!   noise, order and marker ids for the frames that remain; one fault rate never moves another.
//!   Lost datagrams leave a gap in the counter and drop their truth, labels and target truth, so
//!   all stay one-to-one. Ghost ids count from [`GHOST_ID_BASE`](crate::simulate::GHOST_ID_BASE). Faults never change
//!   the truth. [`FaultLog`] counts what was done.
//! - **Two hands** ([`simulate_pair`]): right = index 0 / target 0 (the hand `simulate` draws),
//!   left = index 1 / target 1; each calibrated alone (right, then left, frame counter and time
//!   running on), then tracked together ([`PairMotion`]: side by side, thumbs facing, the closest
//!   markers 30–150 mm apart following a slow cycle). `calibration*` fields = the first hand's,
//!   [`Simulation::calibrations`] = every hand's; `write_files` adds `calib-<name>.dtrack` for
//!   each further hand. The `6dcal` count is the number of hands.
//! - **Realistic hands** ([`Scenario::hand`] = [`HandKind::Realistic`], [`realistic_hand`],
//!   [`anatomy`]): the layout of [`model_hand`] drawn identically from hand stream `1`, then the
//!   departures from the model drawn from the same stream after it (published phalanx lengths, an
//!   own DIP law, hinges tilted toward the middle finger, a twisted thumb with unequal links),
//!   each switchable by [`Realism`] without changing the others' draws. Their kinematics are the
//!   sim's own ([`SimHand::long_pose`], [`SimHand::thumb_pose`]); a model hand (`anatomy: None`)
//!   keeps core's exactly. The motions still choose MCP, abduction and a coupled PIP; a realistic
//!   hand replaces the DIP by its law ([`SimHand::realise`]), so truth angles and joints are the
//!   anatomy's, not the motion's DIP. The pinch search and crossing solve use the hand's own
//!   kinematics.
//! - **Markers as strapped** ([`Realism::markers`], [`Realism::STRAPPED`], `--hand
//!   realistic-strapped`): each tip marker at its own offset within ±1.5 mm of the nominal and
//!   each finger its own tip radius, drawn after every other property (so `Realism::FULL` hands
//!   and recordings are unchanged); the truth's tip radius is the true one.
//! - **Contact calibration phase** ([`contact`], [`Scenario::calibration_contact_s`], default 0 =
//!   none, recordings byte-identical): after every other calibration phase, each finger's pad
//!   pressed on a table and rocked, then thumb–finger pinches with the tip spheres touching;
//!   its own stream `23`.
//! - **More routines**: [`Routine::Point`], [`Routine::Grasp`], [`Routine::Flick`] ([`gesture`]),
//!   streams `14`–`16`; the mix stays free, pinch, fist, crossing.
//! - **Speed**: [`Scenario::speed`] scales the routine's time (1 by default, an exact no-op); the
//!   calibration and the room motion keep their pace.
//! - **Scenario files** ([`spec`]): every key optional, applied over a base scenario, each value
//!   checked with an error naming its key; `fingertrack simulate` maps its flags onto the same keys.
//! - **Recorded motion** ([`leap`]): a real Leap Motion take (testdata/leap-motion) as a session,
//!   its own time stamps and gaps kept, with the skeleton as truth and a profile made from the
//!   skeleton's bone lengths ([`convert`], [`write_motion_files`], `fingertrack simulate --motion`).
//! - **Speed of the generator**: the motions' coupled PIP is core's `coupled_pip` stopped once its
//!   bisection no longer moves ([`motion::coupled_pip_fast`], the same bits): one minute of
//!   five-finger data at 120 Hz in ~0.16 s (`cargo bench -p fingertrack-sim --bench simulate`).

pub mod anatomy;
pub mod contact;
pub mod faults;
pub mod gesture;
pub mod hand;
pub mod leap;
pub mod motion;
pub mod rng;
pub mod key_pose;
pub mod routine;
mod thumb_search;
pub mod signal;
pub mod simulate;
pub mod spec;
pub mod truth_angles;

pub use anatomy::{Anatomy, DipCoupling, FingerAnatomy, HandKind, MarkerAnatomy, Realism, ThumbAnatomy};
pub use contact::{ContactMotion, ContactStep};
pub use faults::{FaultLog, Faults, Occlusion};
pub use leap::{LeapFrame, LeapHand, MotionOptions, MotionSession, convert, read_take, resample_without_gaps, write_motion_files};
pub use hand::{SimHand, fibonacci_lengths, model_hand, realistic_hand};
pub use motion::{CalibrationMotion, CalibrationPhase, FreeMotion, HandAngles, PairMotion, RoomMotion};
pub use rng::Rng;
pub use routine::{CrossingMotion, FistMotion, FlickMotion, GraspMotion, MixedMotion, Motion, PinchMotion, PointMotion, Routine};
pub use spec::{ScenarioSpec, SlotsSpec, SpecError};
pub use simulate::{CalibrationSteps, HandCalibration, PointLabel, Scenario, Simulation, simulate, simulate_hand, simulate_pair, write_files};
