//! How fast the simulator writes a session: one minute of 5-finger tracking at 120 Hz (7200
//! frames, no calibration part), model and realistic hands, free motion and the mix, with and
//! without the adverse faults ([`Faults::adverse`]). `cargo bench -p fingertrack-sim --bench simulate`.

use fingertrack_sim::{Faults, HandKind, Realism, Routine, Scenario, simulate};

fn main() {
    divan::main();
}

fn minute(hand: HandKind, routine: Routine, faults: Faults) -> Scenario {
    Scenario { rate_hz: 120.0, calibration_s: 0.0, tracking_s: 60.0, hand, routine, faults, ..Scenario::default() }
}

#[divan::bench(sample_count = 10)]
fn model_free_minute() -> usize {
    simulate(divan::black_box(&minute(HandKind::Model, Routine::Free, Faults::default()))).tracking.len()
}

#[divan::bench(sample_count = 10)]
fn realistic_free_minute() -> usize {
    simulate(divan::black_box(&minute(HandKind::Realistic(Realism::FULL), Routine::Free, Faults::default()))).tracking.len()
}

#[divan::bench(sample_count = 10)]
fn realistic_mixed_adverse_minute() -> usize {
    simulate(divan::black_box(&minute(HandKind::Realistic(Realism::FULL), Routine::Mixed, Faults::adverse()))).tracking.len()
}

/// The calibration part too: the default 14 s calibration plus a minute of tracking.
#[divan::bench(sample_count = 10)]
fn realistic_session_with_calibration() -> usize {
    let s = Scenario { calibration_s: 14.0, ..minute(HandKind::Realistic(Realism::FULL), Routine::Free, Faults::default()) };
    simulate(divan::black_box(&s)).tracking.len()
}
