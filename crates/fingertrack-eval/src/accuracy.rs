//! Joint position errors of tracking results against ground truth (the same `FrameResult`s), for
//! the demo's report and the end-to-end tests. The full evaluator is [`crate::evaluate`].

use fingertrack_core::Finger;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::FrameResult;
use fingertrack_core::profile::Profile;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_dtrack::Frame;

/// Accumulated squared errors per finger and joint (joints 1..=3: PIP, DIP, tip or thumb MCP, IP, tip).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Accuracy {
    sum_sq: [[f64; 4]; 5],
    count: [[u64; 4]; 5],
    /// Frames whose number matched between result and truth.
    pub frames: u64,
}

impl Accuracy {
    /// Tracks `frames` with a new tracker (default settings) and accumulates each result's error
    /// against the truth of the same index (a simulation's `tracking` and `truth`).
    pub fn of_tracking(device: &DeviceConfig, profile: &Profile, frames: &[Frame], truth: &[FrameResult]) -> Result<Accuracy, String> {
        let mut tracker = Tracker::new(device, profile, TrackerSettings::default()).map_err(|e| e.to_string())?;
        let mut result = tracker.new_result();
        let mut acc = Accuracy::default();
        for (frame, t) in frames.iter().zip(truth) {
            tracker.process(frame, &mut result);
            acc.add(t, &result);
        }
        Ok(acc)
    }

    /// Adds one frame (matched by the hands' order and the fingers' names).
    pub fn add(&mut self, truth: &FrameResult, result: &FrameResult) {
        if truth.frame != result.frame {
            return;
        }
        self.frames += 1;
        for (t, r) in truth.hands.iter().zip(&result.hands) {
            if !t.tracked || !r.tracked {
                continue;
            }
            for rf in r.fingers.iter().filter(|f| f.has_joints) {
                if let Some(tf) = t.fingers.iter().find(|f| f.finger == rf.finger && f.has_joints) {
                    let i = rf.finger.index();
                    for j in 0..4 {
                        self.sum_sq[i][j] += (rf.joints[j] - tf.joints[j]).length_squared();
                        self.count[i][j] += 1;
                    }
                }
            }
        }
    }

    /// RMS error (mm) of one joint of one finger.
    pub fn rms(&self, finger: Finger, joint: usize) -> Option<f64> {
        let (s, n) = (self.sum_sq[finger.index()][joint], self.count[finger.index()][joint]);
        (n > 0).then(|| (s / n as f64).sqrt())
    }

    /// RMS over the given joints of the given fingers (mm).
    pub fn rms_over(&self, fingers: &[Finger], joints: &[usize]) -> Option<f64> {
        let (mut s, mut n) = (0.0, 0u64);
        for f in fingers {
            for &j in joints {
                s += self.sum_sq[f.index()][j];
                n += self.count[f.index()][j];
            }
        }
        (n > 0).then(|| (s / n as f64).sqrt())
    }

    /// RMS of PIP, DIP and tip over the long fingers.
    pub fn long_finger_rms(&self) -> Option<f64> {
        self.rms_over(&Finger::LONG, &[1, 2, 3])
    }

    /// RMS of the thumb's MCP, IP and tip.
    pub fn thumb_rms(&self) -> Option<f64> {
        self.rms_over(&[Finger::Thumb], &[1, 2, 3])
    }

    /// A small table: finger, then RMS of each joint after the base.
    pub fn table(&self) -> String {
        let mut s = String::from("  finger   joint RMS error (mm):  pip/mcp   dip/ip      tip\n");
        for f in Finger::ALL {
            if self.count[f.index()][3] == 0 {
                continue;
            }
            let e = |j| self.rms(f, j).unwrap_or(f64::NAN);
            s += &format!("  {:<8} {:>29.3} {:>8.3} {:>8.3}\n", f.name(), e(1), e(2), e(3));
        }
        if let (Some(l), t) = (self.long_finger_rms(), self.thumb_rms()) {
            s += &format!("  long fingers (PIP, DIP, tip): {l:.3} mm RMS");
            if let Some(t) = t {
                s += &format!("; thumb (MCP, IP, tip): {t:.3} mm RMS");
            }
            s.push('\n');
        }
        s
    }
}
