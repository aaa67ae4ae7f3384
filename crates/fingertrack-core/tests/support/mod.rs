//! The demo's simulated session, shared by the tests that check the tracker on it.

use fingertrack_sim::{HandKind, Realism, Routine, Scenario};

/// The demo's session (`fingertrack demo --fast --seed N [--calibration-thumb-bend-s S]`): a fully
/// realistic hand, the mixed routine (free motion, pinches, fists, crossing fingers), 60 Hz, 20 s,
/// one marker per slot, `thumb_bend_s` seconds of the thumb-bending step in the calibration.
pub fn demo_session(seed: u64, thumb_bend_s: f64) -> Scenario {
    Scenario {
        seed,
        hand: HandKind::Realistic(Realism::FULL),
        routine: Routine::Mixed,
        rate_hz: 60.0,
        tracking_s: 20.0,
        calibration_thumb_bend_s: thumb_bend_s,
        ..Scenario::default()
    }
}
