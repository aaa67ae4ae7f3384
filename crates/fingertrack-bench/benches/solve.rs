//! Finger solves, identification excluded: fingertrack's closed form against the `k` crate's
//! Jacobian solver and FABRIK on identical inputs (the same labelled markers of a simulated
//! model-conforming hand, the same calibrated bases and lengths), frame after frame so that every
//! solver keeps its warm start.
//!
//! First a table from one pass per solver: the joint error against the simulator's truth beside
//! the mean time per solve and the ratio to fingertrack; then divan's statistics of the same
//! solves. `cargo bench -p fingertrack-bench --bench solve`.

use divan::Bencher;
use divan::black_box;
use fingertrack_bench::fixture::HandFixture;
use fingertrack_bench::solvers::{FabrikSolver, Fingertrack, HandSolver, KJacobian, joint_errors};
use fingertrack_core::MarkerSite;
use std::sync::LazyLock;
use std::time::Instant;

/// 20 s of free motion at 120 Hz (2400 frames), seed 1.
static FIXTURE: LazyLock<HandFixture> = LazyLock::new(|| HandFixture::new(1, 20.0));

#[derive(Clone, Copy, PartialEq)]
enum Work {
    Index,
    Thumb,
    Hand,
}

/// One solve of `work` on frame `i` (cycling through the fixture).
fn solve_once(s: &mut dyn HandSolver, fx: &HandFixture, work: Work, i: usize) -> f64 {
    let f = &fx.frames[i % fx.frames.len()];
    match work {
        Work::Index => s.long_finger(0, black_box(f.marker(MarkerSite::Index)))[2].x,
        Work::Thumb => s.thumb(black_box(f.marker(MarkerSite::ThumbTip)), black_box(f.marker(MarkerSite::ThumbNail)))[2].x,
        Work::Hand => s.hand(black_box(f))[4][2].x,
    }
}

/// Mean seconds per solve: the best of `rounds` passes over every frame, in order.
fn time_per_solve(make: &dyn Fn() -> Box<dyn HandSolver>, fx: &HandFixture, work: Work, rounds: usize) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let mut s = make();
        let mut sink = 0.0;
        let start = Instant::now();
        for i in 0..fx.frames.len() {
            sink += solve_once(s.as_mut(), fx, work, i);
        }
        best = best.min(start.elapsed().as_secs_f64() / fx.frames.len() as f64);
        black_box(sink);
    }
    best
}

fn summary() {
    let fx = &*FIXTURE;
    type Make = Box<dyn Fn() -> Box<dyn HandSolver>>;
    let makers: [(&str, Make); 3] = [
        ("fingertrack", Box::new(|| Box::new(Fingertrack::new(&FIXTURE)))),
        ("k Jacobian", Box::new(|| Box::new(KJacobian::new(&FIXTURE)))),
        ("FABRIK", Box::new(|| Box::new(FabrikSolver::new(&FIXTURE)))),
    ];
    println!("Finger solves on {} frames of a simulated model-conforming right hand (120 Hz, passive markers,", fx.frames.len());
    println!("marker noise 0.25 mm, target noise 0.1 mm / 0.03°), calibrated by fingertrack; identification excluded.");
    println!("Joint error against the truth: RMS (max) over PIP, DIP, tip (long fingers) and MCP, IP, tip (thumb).\n");
    println!(
        "{:<12} {:>18} {:>18} {:>9} | {:>12} {:>8} | {:>12} {:>8} | {:>12} {:>8}",
        "solver", "long err mm", "thumb err mm", "failures", "index", "ratio", "thumb", "ratio", "5-finger hand", "ratio"
    );
    let mut base = [0.0; 3];
    for (name, make) in &makers {
        let mut s = make();
        let e = joint_errors(s.as_mut(), fx);
        let times = [Work::Index, Work::Thumb, Work::Hand].map(|w| time_per_solve(make.as_ref(), fx, w, if *name == "k Jacobian" { 2 } else { 20 }));
        if *name == "fingertrack" {
            base = times;
        }
        let cell = |t: f64, b: f64| format!("{:>9.3} µs {:>7.1}×", t * 1e6, t / b);
        println!(
            "{:<12} {:>8.3} ({:>7.2}) {:>8.3} ({:>7.2}) {:>9} | {} | {} | {}",
            name,
            e.long_rms,
            e.long_max,
            e.thumb_rms,
            e.thumb_max,
            e.failures,
            cell(times[0], base[0]),
            cell(times[1], base[1]),
            cell(times[2], base[2])
        );
    }
    println!("(time: mean per solve, best of several passes over all frames in order; ratio: to fingertrack in this run)\n");
    // The twisted thumb's solve (a profile with a measured IP twist) against the planar one, same run.
    let twisted = [Work::Thumb, Work::Hand].map(|w| time_per_solve(&|| Box::new(Fingertrack::with_thumb_twist(&FIXTURE, 12.0)), fx, w, 20));
    println!(
        "fingertrack with the thumb's IP hinge twisted 12°: thumb {:.3} µs ({:.2}× the planar thumb's), 5-finger hand {:.3} µs ({:.2}×)\n",
        twisted[0] * 1e6,
        twisted[0] / base[1],
        twisted[1] * 1e6,
        twisted[1] / base[2]
    );
}

fn main() {
    summary();
    divan::main();
}

/// Every divan bench makes 2400 solves (samples × sample size): one pass over the fixture's frames.
fn bench_solver(b: Bencher, mut s: Box<dyn HandSolver>, work: Work) {
    let fx = &*FIXTURE;
    let mut i = 0;
    b.bench_local(|| {
        i += 1;
        solve_once(s.as_mut(), fx, work, i)
    });
}

/// The three solvers' divan benchmarks of one kind of solve, in a module of that name.
/// An optional third name adds fingertrack's solve with a thumb whose IP hinge is twisted 12°.
macro_rules! solver_benches {
    ($name:ident, $work:expr $(, $twisted:ident)?) => {
        mod $name {
            use super::*;

            #[divan::bench(sample_count = 100, sample_size = 24)]
            fn fingertrack(b: Bencher) {
                bench_solver(b, Box::new(Fingertrack::new(&FIXTURE)), $work);
            }
            $(
            #[divan::bench(sample_count = 100, sample_size = 24)]
            fn $twisted(b: Bencher) {
                bench_solver(b, Box::new(Fingertrack::with_thumb_twist(&FIXTURE, 12.0)), $work);
            }
            )?

            #[divan::bench(sample_count = 24, sample_size = 100)]
            fn k_jacobian(b: Bencher) {
                bench_solver(b, Box::new(KJacobian::new(&FIXTURE)), $work);
            }

            #[divan::bench(sample_count = 100, sample_size = 24)]
            fn fabrik(b: Bencher) {
                bench_solver(b, Box::new(FabrikSolver::new(&FIXTURE)), $work);
            }
        }
    };
}

solver_benches!(index_finger, Work::Index);
solver_benches!(thumb, Work::Thumb, fingertrack_twisted);
solver_benches!(hand, Work::Hand, fingertrack_twisted_thumb);
