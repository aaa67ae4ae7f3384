//! A simulated take calibrated and tracked frame by frame, its results written as
//! `result.jsonl` (tests of the exporters).

use fingertrack::run::calibrate_frames;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::{FrameResult, write_jsonl};
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_sim::{Scenario, simulate};
use std::path::Path;

/// Simulates `scenario`, calibrates on its calibration motion, tracks its tracking frames with
/// `settings`, lets `edit(i, result)` change frame `i`'s result (gaps, more hands), and writes the
/// results to `dir/result.jsonl`. Returns the profile and the results.
pub fn tracked_take(dir: &Path, scenario: &Scenario, settings: TrackerSettings, mut edit: impl FnMut(usize, &mut FrameResult)) -> (Profile, Vec<FrameResult>) {
    let sim = simulate(scenario);
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = calibrate_frames(&device, &sim.calibration).unwrap();
    let mut tracker = Tracker::new(&device, &profile, settings).unwrap();
    let mut result = tracker.new_result();
    let mut results = Vec::new();
    let mut jsonl = Vec::new();
    for (i, frame) in sim.tracking.iter().enumerate() {
        tracker.process(frame, &mut result);
        let mut r = result.clone();
        edit(i, &mut r);
        write_jsonl(&mut jsonl, &r);
        results.push(r);
    }
    std::fs::write(dir.join("result.jsonl"), jsonl).unwrap();
    (profile, results)
}
