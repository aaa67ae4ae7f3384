//! The stream's edges and the calibration: DTrack datagram parsing (frames/s and MB/s), `gl` and
//! JSONL writing, and calibrating from a recorded calibration motion (8 s long-finger sprawl +
//! 6 s thumb circling). `cargo bench -p fingertrack-bench --bench io`.

use divan::counter::{BytesCount, ItemsCount};
use divan::{Bencher, black_box};
use fingertrack_bench::files::three_slots;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::gl::gl_hand;
use fingertrack_core::output::{FrameResult, write_jsonl};
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::{Frame, GlHand, frame_datagrams, parse_datagram, write_gl_datagram};
use fingertrack_sim::{Scenario, Simulation, simulate};
use std::sync::LazyLock;

/// One right hand, 3 slots of two markers, 120 Hz: 14 s calibration, 20 s (2400 frames) tracking.
struct Session {
    sim: Simulation,
    device: DeviceConfig,
    /// The tracking frames as datagrams.
    datagrams: Vec<Vec<u8>>,
    /// fingertrack's results of the tracking frames.
    results: Vec<FrameResult>,
}

static SESSION: LazyLock<Session> = LazyLock::new(|| {
    let sim = simulate(&Scenario { tracking_s: 20.0, slots: three_slots(), ..Scenario::default() });
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let datagrams = frame_datagrams(&sim.tracking);
    let (profile, _) = fingertrack_core::calibrate::calibrate(&device.hands[0], &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &Profile { hands: vec![profile] }, TrackerSettings::default()).unwrap();
    let mut r = tracker.new_result();
    let results = sim
        .tracking
        .iter()
        .map(|f| {
            tracker.process(f, &mut r);
            r.clone()
        })
        .collect();
    Session { sim, device, datagrams, results }
});

fn main() {
    divan::main();
}

fn write_gl(buf: &mut Vec<u8>, hands: &mut Vec<GlHand>, r: &FrameResult) {
    hands.clear();
    hands.extend(r.hands.iter().filter(|h| h.tracked).map(gl_hand));
    write_gl_datagram(buf, r.frame, r.ts, 1, hands);
}

/// Every tracking datagram once per iteration (2400 datagrams), into one reused frame.
#[divan::bench]
fn parse_datagrams(b: Bencher) {
    let s = &*SESSION;
    let bytes: usize = s.datagrams.iter().map(Vec::len).sum();
    let mut frame = Frame::default();
    b.counter(BytesCount::new(bytes)).counter(ItemsCount::new(s.datagrams.len())).bench_local(|| {
        for d in &s.datagrams {
            let _ = black_box(parse_datagram(black_box(d), &mut frame));
        }
        frame.number
    });
}

/// The `gl` datagram of every result (one 5-finger hand), into one reused buffer.
#[divan::bench]
fn write_gl_datagrams(b: Bencher) {
    let s = &*SESSION;
    let (mut buf, mut hands) = (Vec::with_capacity(1 << 10), Vec::new());
    let bytes: usize = s.results.iter().map(|r| {
        buf.clear();
        write_gl(&mut buf, &mut hands, r);
        buf.len()
    }).sum();
    b.counter(BytesCount::new(bytes)).counter(ItemsCount::new(s.results.len())).bench_local(|| {
        for r in &s.results {
            buf.clear();
            write_gl(&mut buf, &mut hands, black_box(r));
        }
        buf.len()
    });
}

/// The JSON line of every result, into one reused buffer.
#[divan::bench]
fn write_jsonl_lines(b: Bencher) {
    let s = &*SESSION;
    let mut buf = Vec::with_capacity(1 << 12);
    let bytes: usize = s.results.iter().map(|r| {
        buf.clear();
        write_jsonl(&mut buf, r);
        buf.len()
    }).sum();
    b.counter(BytesCount::new(bytes)).counter(ItemsCount::new(s.results.len())).bench_local(|| {
        for r in &s.results {
            buf.clear();
            write_jsonl(&mut buf, black_box(r));
        }
        buf.len()
    });
}

/// Calibrating one hand from its 14 s calibration recording (1680 frames at 120 Hz, 3 slots):
/// 8 s of long-finger sprawl, then 6 s of thumb circling.
#[divan::bench(sample_count = 10, sample_size = 1)]
fn calibrate_8s_sprawl(b: Bencher) {
    let s = &*SESSION;
    b.counter(ItemsCount::new(s.sim.calibration.len())).bench_local(|| {
        fingertrack_core::calibrate::calibrate(&s.device.hands[0], black_box(&s.sim.calibration)).map(|(p, _)| p.up_conditioning).unwrap_or(f64::NAN)
    });
}
