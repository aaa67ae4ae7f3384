//! Simulated recordings for the file benchmarks, written once into a directory and reused.

use fingertrack_core::MarkerSite;
use fingertrack_dtrack::write_frame;
use fingertrack_sim::{Scenario, simulate};
use std::path::{Path, PathBuf};

/// The schedule of the track benchmark: three slots of two markers.
pub fn three_slots() -> Vec<Vec<MarkerSite>> {
    use MarkerSite::*;
    vec![vec![ThumbTip, ThumbNail], vec![Index, Middle], vec![Ring, Little]]
}

/// Paths of one simulated session on disk.
#[derive(Clone, Debug)]
pub struct SessionFiles {
    pub device: PathBuf,
    pub calibration: PathBuf,
    pub tracking: PathBuf,
    pub tracking_frames: usize,
}

/// Simulates `frames` tracking frames of one right hand at 120 Hz with the given schedule
/// (seed 1, default noise) into `dir` (`device.toml`, `calib.dtrack`, `track.dtrack`), unless a
/// previous run left them there with the same frame count (a `frames` stamp file says so).
pub fn session(dir: &Path, frames: usize, slots: Vec<Vec<MarkerSite>>) -> std::io::Result<SessionFiles> {
    let files = SessionFiles {
        device: dir.join("device.toml"),
        calibration: dir.join("calib.dtrack"),
        tracking: dir.join("track.dtrack"),
        tracking_frames: frames,
    };
    let stamp = dir.join("frames");
    let wanted = format!("{frames} {slots:?}\n");
    if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str()) && files.tracking.exists() {
        return Ok(files);
    }
    std::fs::create_dir_all(dir)?;
    let rate = 120.0;
    let s = Scenario { rate_hz: rate, tracking_s: frames as f64 / rate, slots, ..Scenario::default() };
    let sim = simulate(&s);
    assert_eq!(sim.tracking.len(), frames, "tracking_s gives the frame count");
    std::fs::write(&files.device, &sim.device_toml)?;
    for (path, list) in [(&files.calibration, &sim.calibration), (&files.tracking, &sim.tracking)] {
        let mut buf = Vec::with_capacity(1 << 20);
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        for f in list {
            buf.clear();
            write_frame(&mut buf, f);
            std::io::Write::write_all(&mut out, &buf)?;
        }
        std::io::Write::flush(&mut out)?;
    }
    std::fs::write(&stamp, wanted)?;
    Ok(files)
}
