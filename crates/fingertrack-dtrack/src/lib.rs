//! The A.R.T. DTrack ASCII measurement stream, as a pure wire format.
//!
//! DTrack sends one UDP datagram per camera frame, in ASCII lines (`fr`, `ts`, `6d`, `3d`, ...).
//! This crate reads those datagrams into a reusable [`Frame`], writes them back
//! ([`write_frame`], for simulators, importers and tests), splits recording files into datagrams
//! ([`RecordingReader`]) and writes and reads the finger-tracking output line `gl`
//! ([`write_gl_datagram`], [`parse_gl_datagram`]).
//!
//! - Units: mm and degrees, `f64` everywhere. Rotation matrices are 9 numbers column by column
//!   (body → room).
//! - Readers never panic, whatever the bytes: a datagram without its leading `fr` line is an
//!   error ([`DatagramError`]); any other line that does not parse is skipped as a whole and
//!   reported in a [`ParseReport`], and the rest of the datagram is still read.
//! - Writers follow the clients' constraints: CR LF after every line including the last, exactly
//!   one space between numbers, fixed-point numbers without exponents, no leading zeros, no `-0`.
//! - No I/O beyond `std::io::BufRead` for recordings, no allocation per datagram once the
//!   buffers have grown (reuse one [`Frame`] and one output `Vec`), no dependencies.
//!
//! # Example
//!
//! ```
//! use fingertrack_dtrack::{Frame, GlHand, parse_datagram, parse_gl_datagram, write_frame, write_gl_datagram};
//!
//! // A datagram as DTrack2 sends it: Euler angles after x y z in the 6d line are ignored.
//! let datagram = b"fr 1234\r\nts 36012.500000\r\n6dcal 2\r\n\
//!     6d 1 [0 1.000][100.0 -20.5 300.25 0.0 0.0 90.0][0 1 0 -1 0 0 0 0 1]\r\n\
//!     3d 2 [7 1.000][10 20 30] [9 1.000][-1.5 2.5 0]\r\n\
//!     6df2 0 0\r\n";
//! let mut frame = Frame::default();
//! let report = parse_datagram(datagram, &mut frame).expect("begins with fr");
//! assert_eq!(frame.number, 1234);
//! assert_eq!(frame.time(), Some(36012.5));
//! assert_eq!(frame.body(0).unwrap().position, [100.0, -20.5, 300.25]);
//! assert_eq!(frame.body(0).unwrap().rotation[1], 1.0); // first column is (0, 1, 0)
//! assert_eq!(frame.markers[1].position, [-1.5, 2.5, 0.0]);
//! assert_eq!(report.lines_ignored, 1); // 6df2 is not read here
//! assert!(report.is_clean());
//!
//! // Write it back and read it again.
//! let mut out = Vec::new();
//! write_frame(&mut out, &frame);
//! assert!(out.starts_with(b"fr 1234\r\nts 36012.500000\r\n6dcal 2\r\n6d 1 [0 1.000][100.000 -20.500 300.250]["));
//! let mut again = Frame::default();
//! parse_datagram(&out, &mut again).unwrap();
//! assert_eq!(again, frame);
//!
//! // A finger-tracking datagram with one right hand of three fingers.
//! let hand = GlHand { id: 0, quality: 1.0, right: true, finger_count: 3, ..GlHand::default() };
//! out.clear();
//! write_gl_datagram(&mut out, 1234, Some(36012.5), 1, &[hand]);
//! let gl = parse_gl_datagram(&out).unwrap();
//! assert_eq!((gl.frame, gl.calibrated_hands, gl.hands.len()), (1234, Some(1), 1));
//! ```
//!
//! The protocol facts are in docs/input.md (input lines) and docs/clients.md (`gl`); see the item docs for every reader and
//! emitter rule.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod frame;
pub mod gl;
pub mod number;
pub mod parse;
pub mod recording;
pub mod write;

pub use frame::*;
pub use gl::*;
pub use number::*;
pub use parse::*;
pub use recording::*;
pub use write::*;
