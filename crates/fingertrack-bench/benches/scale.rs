//! Scale: N hands in one stream (N targets, one hand each, 5 fingers, 3 slots of two markers),
//! processed by one `Tracker` on one core. Measures `process` frames/s for growing N and finds
//! the largest N that keeps up with 300 Hz (doubling, then bisection).
//!
//! For comparison it prints what one single-hand tracker per hand would give (N × the cost of
//! one hand): the bound for an assignment partitioned per hand.
//! `cargo bench -p fingertrack-bench --bench scale`.

use fingertrack_bench::files::three_slots;
use fingertrack_bench::scale;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::Frame;
use fingertrack_sim::{Scenario, simulate};
use std::hint::black_box;
use std::time::Instant;

const RATE_HZ: f64 = 300.0;
const MAX_HANDS: usize = 1000;
/// Frames of the single-hand stream the N-hand streams are built from.
const BASE_FRAMES: usize = 240;

struct Base {
    device: fingertrack_core::device::HandDevice,
    profile: fingertrack_core::profile::HandProfile,
    frames: Vec<Frame>,
}

/// The `i`-th frame of an endless back-and-forth replay (0, 1, …, n−1, n−2, …, 1, 0, 1, …): the
/// motion stays continuous, so every marker stays within the tracker's gate of its last position.
fn ping_pong(frames: &[Frame], i: usize) -> &Frame {
    let period = 2 * (frames.len() - 1);
    let k = i % period;
    &frames[if k < frames.len() { k } else { period - k }]
}

/// Frames per second of `process` with `n` hands: warm-up over 30 frames, then at least
/// 0.3 s (and at least 3 frames), replayed back and forth.
fn frames_per_second(base: &Base, n: usize) -> f64 {
    let (device, profile) = scale::devices(&base.device, &base.profile, n);
    let frames = scale::frames(&base.frames, base.device.target, n);
    let mut tracker = Tracker::new(&device, &profile, TrackerSettings::default()).expect("N copies of a calibrated hand");
    let mut out = tracker.new_result();
    for f in frames.iter().take(30) {
        tracker.process(f, &mut out);
    }
    let start = Instant::now();
    let mut count = 0usize;
    while count < 3 || start.elapsed().as_secs_f64() < 0.3 {
        tracker.process(black_box(ping_pong(&frames, 30 + count)), &mut out);
        count += 1;
    }
    let fps = count as f64 / start.elapsed().as_secs_f64();
    assert_eq!(tracker.stats().ghosts, 0, "hands on the grid never take each other's markers");
    fps
}

fn main() {
    let s = Scenario { tracking_s: BASE_FRAMES as f64 / 120.0, slots: three_slots(), ..Scenario::default() };
    let sim = simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let (profile, _) = fingertrack_core::calibrate::calibrate(&device.hands[0], &sim.calibration).unwrap();
    let base = Base { device: device.hands[0].clone(), profile, frames: sim.tracking };

    println!("N hands in one stream (one Tracker, one core), 5 fingers, 3 slots of two markers; {RATE_HZ} Hz needed");
    println!("{:>6} {:>14} {:>14} {:>10}", "hands", "frames/s", "µs per frame", "keeps up");
    let mut results = Vec::new();
    let mut measure = |n: usize| {
        let fps = frames_per_second(&base, n);
        println!("{n:>6} {fps:>14.0} {:>14.1} {:>10}", 1e6 / fps, if fps >= RATE_HZ { "yes" } else { "no" });
        results.push((n, fps));
        fps
    };
    let one = measure(1);
    let (mut good, mut bad) = (1, None);
    let mut n = 2;
    while n <= MAX_HANDS {
        if measure(n) >= RATE_HZ {
            good = n;
        } else {
            bad = Some(n);
            break;
        }
        n = if n == MAX_HANDS { MAX_HANDS + 1 } else { (n * 2).min(MAX_HANDS) };
    }
    if let Some(mut hi) = bad {
        while hi - good > 1 && (hi - good) * 20 > good {
            let mid = (good + hi) / 2;
            if measure(mid) >= RATE_HZ { good = mid } else { hi = mid }
        }
        println!("largest N at {RATE_HZ} Hz: {good} hands (next measured, {hi}, does not keep up)");
    } else {
        println!("largest N at {RATE_HZ} Hz: all {MAX_HANDS} hands keep up");
    }
    println!(
        "one single-hand tracker: {one:.0} frames/s; per-hand partitioned assignment would bound N at ≈ {:.0} hands at {RATE_HZ} Hz",
        one / RATE_HZ
    );
    // Growth exponent of the cost per frame over each doubling of N.
    let doublings: Vec<(usize, f64)> = results.iter().copied().filter(|(n, _)| n.is_power_of_two()).collect();
    let growth: Vec<String> =
        doublings.windows(2).map(|w| format!("{}→{}: N^{:.2}", w[0].0, w[1].0, (w[0].1 / w[1].1).ln() / (w[1].0 as f64 / w[0].0 as f64).ln())).collect();
    println!("cost per frame grows, per doubling of N, as {}", growth.join(", "));
}
