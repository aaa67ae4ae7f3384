//! The per-frame hot path does not touch the heap once warm: the live pipeline itself
//! ([`Pipeline::handle`], as `track --input udp:` runs it) parses a datagram into its reused
//! frame, checks its frame counter, `Tracker::process` identifies and solves into a reused result,
//! and [`fingertrack_live::sink::Sinks::write`] sends the `gl` datagram over UDP and hands the JSON line
//! and the `gl` datagram to two live file sinks (their writer threads, a drop-oldest queue). A
//! counting global allocator (this test binary only) counts the allocations of this thread over
//! 1000 frames after a warm-up of 400.

use fingertrack_live::live::Pipeline;
use fingertrack_live::sink::{Delivery, FILE_QUEUE, SinkSpec, Sinks};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::MarkerSite;
use fingertrack_dtrack::frame_datagrams;
use fingertrack_sim::{Scenario, simulate};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::net::UdpSocket;
use std::time::{Duration, Instant};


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
/// markers identified in the counted frames (so that the path did real work). The datagrams come
/// 1 ms apart, as live input does (a writer thread that keeps up within 64 frames needs no new
/// buffer).
fn hot_path_allocations(name: &str, slots: Vec<Vec<MarkerSite>>) -> (u64, u64) {
    let s = Scenario { tracking_s: (WARM_UP + COUNTED) as f64 / 120.0, slots, ..Scenario::default() };
    let sim = simulate(&s);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let (profile, _) = fingertrack_core::calibrate::calibrate(&device.hands[0], &sim.calibration).unwrap();
    let tracker = Tracker::new(&device, &Profile { hands: vec![profile] }, TrackerSettings::default()).unwrap();
    let datagrams: Vec<Vec<u8>> = frame_datagrams(&sim.tracking);
    assert_eq!(datagrams.len(), WARM_UP + COUNTED);
    let dir = std::env::temp_dir().join(format!("fingertrack-alloc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let gl_rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let specs = [SinkSpec::Udp(gl_rx.local_addr().unwrap()), SinkSpec::Jsonl(dir.join("out.jsonl")), SinkSpec::GlFile(dir.join("out.dtrack"))];
    let sinks = Sinks::open(&specs, 1, Delivery::Live { queue_frames: FILE_QUEUE }).unwrap();
    let mut p = Pipeline::new(tracker, sinks, "alloc test");
    let step = |p: &mut Pipeline, d: &[u8]| {
        assert!(p.handle(d, Instant::now()).unwrap(), "every simulated datagram is tracked");
        std::thread::sleep(Duration::from_millis(1));
    };
    for d in &datagrams[..WARM_UP] {
        step(&mut p, d);
    }
    let identified_before = p.stats().identified;
    let allocations = allocations_in(|| {
        for d in &datagrams[WARM_UP..] {
            step(&mut p, d);
        }
    });
    let identified = p.stats().identified - identified_before;
    let summary = p.finish().unwrap();
    assert_eq!(summary.sinks.dropped(), 0, "nothing dropped: {}", summary.sinks.summary());
    assert_eq!(summary.sinks.udp[0].1.sent, datagrams.len() as u64);
    // The files got every frame: one JSON line and one gl datagram each.
    let jsonl = std::fs::read_to_string(dir.join("out.jsonl")).unwrap();
    assert_eq!(jsonl.lines().count(), datagrams.len());
    let gl = std::fs::read_to_string(dir.join("out.dtrack")).unwrap();
    assert_eq!(gl.lines().filter(|l| l.starts_with("fr ")).count(), datagrams.len());
    (allocations, identified)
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
    let (allocations, identified) = hot_path_allocations("passive", vec![MarkerSite::ALL.to_vec()]);
    assert_eq!(identified, (6 * COUNTED) as u64, "every marker of every counted frame identified");
    assert_eq!(allocations, 0, "allocations in {COUNTED} warm frames (parse, counter, identify, solve, gl over UDP, JSONL and gl files)");
}

#[test]
fn time_slotted_hot_path_does_not_allocate() {
    use MarkerSite::*;
    let (allocations, identified) = hot_path_allocations("slots", vec![vec![ThumbTip, ThumbNail], vec![Index, Middle], vec![Ring, Little]]);
    assert_eq!(identified, (2 * COUNTED) as u64, "both lit markers of every counted frame identified");
    assert_eq!(allocations, 0, "allocations in {COUNTED} warm frames (parse, counter, identify, solve, gl over UDP, JSONL and gl files)");
}
