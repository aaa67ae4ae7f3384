//! The per-frame hot path does not touch the heap once warm: parse a datagram into a reused
//! `Frame`, `Tracker::process` into a reused `FrameResult` (identify + solve), write its `gl`
//! datagram and its JSON line into reused buffers. A counting global allocator (this test binary
//! only) counts the allocations of this thread over 1000 frames after a warm-up of 400.

use fingertrack_core::device::DeviceConfig;
use fingertrack_core::gl::gl_hand;
use fingertrack_core::output::write_jsonl;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::MarkerSite;
use fingertrack_dtrack::{Frame, GlHand, parse_datagram, write_frame, write_gl_datagram};
use fingertrack_sim::{Scenario, simulate};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct CountingAllocator;

thread_local! {
    /// Allocations of this thread while counting (`None`: not counting).
    static ALLOCATIONS: Cell<Option<u64>> = const { Cell::new(None) };
}

fn note_allocation() {
    let _ = ALLOCATIONS.try_with(|c| {
        if let Some(n) = c.get() {
            c.set(Some(n + 1));
        }
    });
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Runs `f`, returning how many allocations this thread made in it.
fn allocations_in(f: impl FnOnce()) -> u64 {
    ALLOCATIONS.with(|c| c.set(Some(0)));
    f();
    ALLOCATIONS.with(|c| c.replace(None)).unwrap_or(0)
}

const WARM_UP: usize = 400;
const COUNTED: usize = 1000;

/// Allocations over `COUNTED` frames of the whole per-frame path after `WARM_UP` frames, and the
/// markers identified in the counted frames (so that the path did real work).
fn hot_path_allocations(slots: Vec<Vec<MarkerSite>>) -> (u64, u64) {
    let s = Scenario { tracking_s: (WARM_UP + COUNTED) as f64 / 120.0, slots, ..Scenario::default() };
    let sim = simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let (profile, _) = fingertrack_core::calibrate::calibrate(&device.hands[0], &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &Profile { hands: vec![profile] }, TrackerSettings::default()).unwrap();
    let datagrams: Vec<Vec<u8>> = sim
        .tracking
        .iter()
        .map(|f| {
            let mut d = Vec::new();
            write_frame(&mut d, f);
            d
        })
        .collect();
    assert_eq!(datagrams.len(), WARM_UP + COUNTED);

    let mut frame = Frame::default();
    let mut result = tracker.new_result();
    let mut gl_hands: Vec<GlHand> = Vec::new();
    let (mut gl, mut jsonl) = (Vec::new(), Vec::new());
    let mut step = |d: &[u8], tracker: &mut Tracker| {
        parse_datagram(d, &mut frame).expect("simulated datagrams parse");
        tracker.process(&frame, &mut result);
        gl_hands.clear();
        gl_hands.extend(result.hands.iter().filter(|h| h.tracked).map(gl_hand));
        gl.clear();
        write_gl_datagram(&mut gl, result.frame, result.ts, 1, &gl_hands);
        jsonl.clear();
        write_jsonl(&mut jsonl, &result);
        assert!(gl.starts_with(b"fr ") && jsonl.ends_with(b"\n"));
    };
    for d in &datagrams[..WARM_UP] {
        step(d, &mut tracker);
    }
    let identified_before = tracker.stats().identified;
    let allocations = allocations_in(|| {
        for d in &datagrams[WARM_UP..] {
            step(d, &mut tracker);
        }
    });
    (allocations, tracker.stats().identified - identified_before)
}

#[test]
fn the_counter_sees_allocations() {
    let n = allocations_in(|| {
        let v: Vec<u64> = std::hint::black_box((0..100).collect());
        assert_eq!(v.len(), 100);
    });
    assert!(n >= 1, "{n}");
}

#[test]
fn passive_markers_hot_path_does_not_allocate() {
    let (allocations, identified) = hot_path_allocations(vec![MarkerSite::ALL.to_vec()]);
    assert_eq!(identified, (6 * COUNTED) as u64, "every marker of every counted frame identified");
    assert_eq!(allocations, 0, "allocations in {COUNTED} warm frames (parse, identify, solve, gl, JSONL)");
}

#[test]
fn time_slotted_hot_path_does_not_allocate() {
    use MarkerSite::*;
    let (allocations, identified) = hot_path_allocations(vec![vec![ThumbTip, ThumbNail], vec![Index, Middle], vec![Ring, Little]]);
    assert_eq!(identified, (2 * COUNTED) as u64, "both lit markers of every counted frame identified");
    assert_eq!(allocations, 0, "allocations in {COUNTED} warm frames (parse, identify, solve, gl, JSONL)");
}
