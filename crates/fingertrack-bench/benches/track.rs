//! The whole `track` path, file to file, against `wc -w` over the same files in the same run.
//!
//! A 100 000-frame recording (one right hand, 5 fingers, 3 slots of two markers, 120 Hz) is
//! simulated once into the target directory; `fingertrack calibrate` makes its profile; then
//! `fingertrack track --input track.dtrack --output out.dtrack` (the CLI's own code path, called
//! in-process through `fingertrack::run`) and `wc -w track.dtrack out.dtrack` (a child process:
//! the cost of merely touching every byte read and written) run alternately, five times each.
//! The ratio of the medians is the figure. Last, peak memory: `track` in a child process on the
//! 10 000- and the 100 000-frame recording, its VmHWM from /proc.
//!
//! `cargo bench -p fingertrack-bench --bench track`.

use clap::Parser;
use fingertrack::run::{Cli, run};
use fingertrack_bench::files::{SessionFiles, session, three_slots};
use fingertrack_fit::median;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const CHILD: &str = "FINGERTRACK_BENCH_TRACK_CHILD";
const ROUNDS: usize = 5;

fn cli(args: &[&str]) -> Cli {
    Cli::parse_from(std::iter::once("fingertrack").chain(args.iter().copied()))
}

fn s(p: &Path) -> &str {
    p.to_str().expect("target paths are UTF-8")
}

fn track(files: &SessionFiles, profile: &Path, output: &Path) {
    run(cli(&["track", "--device", s(&files.device), "--profile", s(profile), "--input", s(&files.tracking), "--output", s(output)])).expect("track runs");
}

/// In the child: run `track` on the files named in the environment and print the peak resident set.
fn child(spec: &str) {
    let parts: Vec<&str> = spec.split('\n').collect();
    let [device, profile, input, output] = parts[..] else { panic!("child spec: device, profile, input, output") };
    run(cli(&["track", "--device", device, "--profile", profile, "--input", input, "--output", output])).expect("track runs");
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let hwm = status.lines().find(|l| l.starts_with("VmHWM:")).unwrap_or("VmHWM: unknown");
    println!("{hwm}");
}

fn peak_memory_kb(files: &SessionFiles, profile: &Path, output: &Path) -> Option<u64> {
    let spec = [s(&files.device), s(profile), s(&files.tracking), s(output)].join("\n");
    let out = Command::new(std::env::current_exe().ok()?).env(CHILD, spec).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() {
    if let Ok(spec) = std::env::var(CHILD) {
        child(&spec);
        return;
    }
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fingertrack-bench");
    let t0 = Instant::now();
    let big = session(&root.join("track-100k"), 100_000, three_slots()).expect("write the 100 000-frame recording");
    let small = session(&root.join("track-10k"), 10_000, three_slots()).expect("write the 10 000-frame recording");
    eprintln!("recordings ready in {:.1} s (simulated once, then reused)", t0.elapsed().as_secs_f64());

    let profile = root.join("track-100k/profile.toml");
    run(cli(&["calibrate", "--device", s(&big.device), "--input", s(&big.calibration), "--out", s(&profile)])).expect("calibrate");
    let output = root.join("track-100k/out.dtrack");

    // Warm the page cache and write the output once.
    track(&big, &profile, &output);
    let (mut t_track, mut t_wc) = (Vec::new(), Vec::new());
    let mut words = String::new();
    for _ in 0..ROUNDS {
        let start = Instant::now();
        track(&big, &profile, &output);
        t_track.push(start.elapsed().as_secs_f64());
        let start = Instant::now();
        let wc = Command::new("wc").arg("-w").arg(&big.tracking).arg(&output).output().expect("wc runs");
        t_wc.push(start.elapsed().as_secs_f64());
        assert!(wc.status.success(), "wc -w failed");
        words = String::from_utf8_lossy(&wc.stdout).lines().last().unwrap_or("").trim().to_string();
    }
    let in_bytes = std::fs::metadata(&big.tracking).map(|m| m.len()).unwrap_or(0);
    let out_bytes = std::fs::metadata(&output).map(|m| m.len()).unwrap_or(0);
    // The medians sort the times in place: [0] is then the fastest round.
    let (tt, tw) = (median(&mut t_track), median(&mut t_wc));
    let frames = big.tracking_frames as f64;
    println!("\ntrack path: {} frames, input {:.1} MB, gl output {:.1} MB ({:.2}× the input); wc -w counts {words}", big.tracking_frames, in_bytes as f64 / 1e6, out_bytes as f64 / 1e6, out_bytes as f64 / in_bytes.max(1) as f64);
    println!("  fingertrack track (file → .dtrack gl): median {:.3} s of {ROUNDS} (min {:.3} s): {:.0} frames/s, {:.0} MB/s read+written", tt, t_track[0], frames / tt, (in_bytes + out_bytes) as f64 / 1e6 / tt);
    println!("  wc -w input output:                    median {:.3} s of {ROUNDS} (min {:.3} s)", tw, t_wc[0]);
    println!("  ratio track / wc -w: {:.2}×", tt / tw);

    let small_profile = profile.clone();
    let small_out = root.join("track-10k/out.dtrack");
    match (peak_memory_kb(&small, &small_profile, &small_out), peak_memory_kb(&big, &profile, &output)) {
        (Some(a), Some(b)) => println!("  peak memory (VmHWM) of track: {a} kB for {} frames, {b} kB for {} frames", small.tracking_frames, big.tracking_frames),
        _ => println!("  peak memory: could not be read from /proc"),
    }
}
