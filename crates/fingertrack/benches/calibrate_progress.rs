//! What the live guide (`calibrate --live`) pays per progress evaluation: `Calibrator::progress`
//! over a whole 14 s calibration (the paper's motion, 60 Hz, six slots and passive; the most it
//! holds for these steps), beside `Calibrator::finish` on the same frames (which computes the step list
//! too); and over a whole 86 s calibration with every step (thumb bending 5 s, tip hold and curl
//! 40 s, press and pinch 27 s; a realistic strapped hand), where progress runs the whole fit of
//! `finish` once a later step is found. The guide evaluates every 0.5 s of stream time.
//!
//! ```text
//! cargo bench -p fingertrack --bench calibrate_progress
//! ```

use divan::{Bencher, black_box};
use fingertrack_core::calibrate::Calibrator;
use fingertrack_core::device::DeviceConfig;
use fingertrack_sim::{HandKind, Realism, Scenario, simulate};
use std::sync::LazyLock;

struct Session {
    device: DeviceConfig,
    calibrator: Calibrator,
}

static SESSION: LazyLock<Session> = LazyLock::new(|| session(Scenario { seed: 1, rate_hz: 60.0, tracking_s: 0.1, ..Scenario::default() }));
static EVERY_STEP: LazyLock<Session> = LazyLock::new(|| session(every_step()));
static EVERY_STEP_PASSIVE: LazyLock<Session> = LazyLock::new(|| session(every_step().passive()));
static PASSIVE: LazyLock<Session> = LazyLock::new(|| session(Scenario { seed: 1, rate_hz: 60.0, tracking_s: 0.1, ..Scenario::default() }.passive()));

fn every_step() -> Scenario {
    Scenario {
        seed: 1,
        rate_hz: 60.0,
        tracking_s: 0.1,
        calibration_thumb_bend_s: 5.0,
        calibration_curl_s: 40.0,
        calibration_contact_s: 27.0,
        hand: HandKind::Realistic(Realism::STRAPPED),
        ..Scenario::default()
    }
}

fn session(scenario: Scenario) -> Session {
    let sim = simulate(&scenario);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let mut calibrator = Calibrator::new(&device.hands[0]);
    for f in &sim.calibration {
        calibrator.add_frame(f);
    }
    Session { device, calibrator }
}

fn main() {
    divan::main();
}

/// One progress evaluation with the whole calibration's samples (840 frames).
#[divan::bench(sample_count = 20)]
fn progress_of_14s(b: Bencher) {
    let s = &*SESSION;
    b.bench_local(|| black_box(&s.calibrator).progress().steps.len());
}

/// The same with passive markers (every marker in every frame: 6× the samples, and the slot's
/// tracks told apart by geometry).
#[divan::bench(sample_count = 20)]
fn progress_of_14s_passive(b: Bencher) {
    let s = &*PASSIVE;
    b.bench_local(|| black_box(&s.calibrator).progress().steps.len());
}

/// Feeding the 840 frames and finishing (fits, profile, report with the step list).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn add_frames_and_finish_14s(b: Bencher) {
    let s = &*SESSION;
    let sim = simulate(&Scenario { seed: 1, rate_hz: 60.0, tracking_s: 0.1, ..Scenario::default() });
    b.bench_local(|| {
        let mut c = Calibrator::new(&s.device.hands[0]);
        for f in &sim.calibration {
            c.add_frame(black_box(f));
        }
        c.finish().map(|(p, _)| p.up_conditioning).unwrap_or(f64::NAN)
    });
}

/// One progress evaluation at the end of a calibration with every step (5160 frames, six slots;
/// the tip-hold and curl fits reused after the first, as in the live guide during the contact step).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn progress_of_86s_every_step(b: Bencher) {
    let s = &*EVERY_STEP;
    b.bench_local(|| black_box(&s.calibrator).progress().steps.len());
}

/// The same with passive markers.
#[divan::bench(sample_count = 10, sample_size = 1)]
fn progress_of_86s_every_step_passive(b: Bencher) {
    let s = &*EVERY_STEP_PASSIVE;
    b.bench_local(|| black_box(&s.calibrator).progress().steps.len());
}

/// Feeding the 5160 frames of every step and finishing: what the first progress evaluation
/// after a change of the tip-hold/curl samples costs on top of the feeding (later ones reuse
/// the unchanged fits).
#[divan::bench(sample_count = 5, sample_size = 1)]
fn add_frames_and_finish_86s_every_step(b: Bencher) {
    let s = &*EVERY_STEP;
    let sim = simulate(&every_step());
    b.bench_local(|| {
        let mut c = Calibrator::new(&s.device.hands[0]);
        for f in &sim.calibration {
            c.add_frame(black_box(f));
        }
        c.finish().map(|(p, _)| p.up_conditioning).unwrap_or(f64::NAN)
    });
}
