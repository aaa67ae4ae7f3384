//! Command-line options of the tracker (identification, prediction, smoothing), shared by every
//! command that tracks.

use crate::{CliError, Result};
use clap::Args;
use fingertrack_core::motion::OneEuroSettings;
use fingertrack_core::tracker::TrackerSettings;

#[derive(Args, Debug, Clone)]
pub struct TrackingArgs {
    /// A finger not measured for this long (ms) is reported `lost`; its marker is then
    /// re-identified from the hand's geometry.
    #[arg(long, allow_negative_numbers = true, default_value_t = 150.0)]
    pub lost_after_ms: f64,
    /// Trust the device file's slot_phase strictly (by default a wrong or drifting phase is
    /// detected from the data and re-locked, with a warning).
    #[arg(long)]
    pub strict_phase: bool,
    /// Frame rate (Hz) of the tracking system, for streams without ts/ts2 time stamps (time from
    /// the frame counter).
    #[arg(long = "rate", alias = "rate-hz", value_name = "HZ", allow_negative_numbers = true, default_value_t = 60.0)]
    pub rate_hz: f64,
    /// Between a marker's updates: "motion" (Kalman prediction) or "hold" (its last position).
    #[arg(long, default_value = "motion")]
    pub prediction: String,
    /// Smooth every marker with a One Euro filter before the inverse kinematics (off by default:
    /// raw output). Costs latency: about 1/(2π·min cut-off) at rest, see docs/identification.md.
    #[arg(long)]
    pub smooth: bool,
    /// One Euro cut-off frequency at rest (Hz).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    pub smooth_min_cutoff_hz: f64,
    /// One Euro speed coefficient (Hz per mm/s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.02)]
    pub smooth_beta: f64,
}

impl TrackingArgs {
    /// The tracker settings these options give, with `gate_mm` from the caller.
    pub fn settings(&self, gate_mm: f64) -> Result<TrackerSettings> {
        let positive = |v: f64, what: &str| if v.is_finite() && v > 0.0 { Ok(v) } else { Err(CliError(format!("{what} must be a positive number, not {v}"))) };
        let hold_last = match self.prediction.as_str() {
            "motion" => false,
            "hold" => true,
            other => return Err(CliError(format!("--prediction {other:?}: use \"motion\" or \"hold\""))),
        };
        let smoothing = if self.smooth {
            Some(OneEuroSettings {
                min_cutoff_hz: positive(self.smooth_min_cutoff_hz, "--smooth-min-cutoff-hz")?,
                beta: if self.smooth_beta.is_finite() && self.smooth_beta >= 0.0 {
                    self.smooth_beta
                } else {
                    return Err(CliError(format!("--smooth-beta must be zero or positive, not {}", self.smooth_beta)));
                },
                ..OneEuroSettings::default()
            })
        } else {
            None
        };
        Ok(TrackerSettings {
            gate_mm: positive(gate_mm, "--gate-mm")?,
            lost_after_s: positive(self.lost_after_ms, "--lost-after-ms")? / 1000.0,
            frame_rate_hz: positive(self.rate_hz, "--rate")?,
            strict_phase: self.strict_phase,
            hold_last,
            smoothing,
            ..TrackerSettings::default()
        })
    }
}
