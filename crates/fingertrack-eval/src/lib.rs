//! # fingertrack-eval
//!
//! How good is fingertrack? This crate judges tracking results against ground truth and writes
//! what it finds for users and reviewers (docs/accuracy.md shows the figures and the commands):
//!
//! - [`jsonl`]: reads result and truth files (JSON Lines of docs/output.md); bad lines are
//!   counted with their reason, never fatal.
//! - [`evaluate`](mod@evaluate): the evaluator, independent of the tracker: per finger and joint RMS, 95th
//!   percentile and maximum position error, joint angle errors, coverage, identification errors.
//! - [`report`]: the printed table, `eval.json` (schema in the module) and a self-contained HTML
//!   report with inline SVG plots ([`svg`], our own plotting).
//! - [`figures`]: the paper's Figures 3, 5 and 6 drawn from fingertrack's own kinematics and a
//!   simulated calibration.
//! - [`glove`]: a simulated forward-kinematic data glove (angle sensors with bias, gain error and
//!   noise) on the same motion as the truth: the paper's claim, quantified.
//! - [`pipeline`]: simulate → calibrate → track in one process (the suite and the budget use it).
//! - [`budget`]: the error budget: what each model assumption costs, on model or realistic hands
//!   (each deviation of a realistic hand removed in turn, or the truth put into the profile).
//! - [`real_motion`]: the tracker on real recorded motion (the Leap Motion takes), with the
//!   profile made from their skeletons.
//! - [`accuracy`]: joint RMS errors of a result against the truth of the same frames, accumulated
//!   in process (the demo's report and the accuracy tests of `fingertrack-core`).
//! - [`steps`]: the paper's calibration motion against every optional calibration step, on the
//!   same hands and the same tracked frames (the comparison and both budgets).
//!
//! Everything the tracker is judged by goes through the JSONL text: in-process runs write their
//! results with the same writer as `fingertrack track` and read them back with [`jsonl`].

pub mod accuracy;
pub mod blind;
pub mod budget;
pub mod evaluate;
pub mod figures;
pub mod glove;
pub mod pipeline;
pub mod real_motion;
pub mod jsonl;
pub mod report;
pub mod steps;
pub mod suite;
pub mod svg;

pub use evaluate::{EvalOptions, Evaluation, Stats, Summary, evaluate};
pub use jsonl::{FrameRecord, ReadStats, read_jsonl};
