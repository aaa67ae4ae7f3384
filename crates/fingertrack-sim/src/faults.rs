//! Faults of a real tracking system, injected into the tracking frames: lost datagrams, occluded
//! markers, ghost points, a marker hidden for a while, a missing hand target.

use fingertrack_core::MarkerSite;

/// Which faults to inject into the tracking frames (the calibration stays clean). Fractions are
/// probabilities per frame (per marker for `marker_occlusion`, per hand target for
/// `target_missing`), each decided independently. `Faults::default()` injects nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct Faults {
    /// Fraction of datagrams not emitted at all: a gap in the frame counter. Their truth and
    /// labels are dropped too, so `tracking`, `truth` and `tracking_labels` stay one-to-one.
    pub datagram_loss: f64,
    /// Fraction of the lit markers not reported (each independently, in every frame).
    pub marker_occlusion: f64,
    /// Fraction of frames with 1 or 2 extra points, uniformly in a ball of `ghost_radius_mm`
    /// around a hand ([`GHOST_CENTRE_MM`] in hand coordinates), labelled `PointLabel::Ghost`.
    pub ghost_frames: f64,
    pub ghost_radius_mm: f64,
    /// Markers never reported during an interval of the tracking.
    pub occlusions: Vec<Occlusion>,
    /// Fraction of frames in which a hand target's `6d` body is left out (each hand
    /// independently); its `3d` markers are still reported.
    pub target_missing: f64,
}

/// The ghost ball's centre in hand coordinates (mm): 40 mm distal of the hand origin (the index
/// MCP), over the proximal phalanges.
pub const GHOST_CENTRE_MM: [f64; 3] = [40.0, 0.0, 0.0];

/// A marker hidden for a while: hand `hand` (device index) never reports `marker` from `start_s`
/// (seconds after the first tracking frame) for `duration_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occlusion {
    pub hand: usize,
    pub marker: MarkerSite,
    pub start_s: f64,
    pub duration_s: f64,
}

impl Occlusion {
    /// Whether the marker is hidden at `t` seconds after the first tracking frame.
    pub fn hides(&self, hand: usize, marker: MarkerSite, t: f64) -> bool {
        self.hand == hand && self.marker == marker && t >= self.start_s && t < self.start_s + self.duration_s
    }
}

impl Default for Faults {
    fn default() -> Self {
        Faults { datagram_loss: 0.0, marker_occlusion: 0.0, ghost_frames: 0.0, ghost_radius_mm: 120.0, occlusions: Vec::new(), target_missing: 0.0 }
    }
}

impl Faults {
    /// Adverse capture conditions (the preset `"adverse"`): 5 % of datagrams lost, 3 % of markers occluded, ghost
    /// points in 5 % of frames within 12 cm of the hand, the middle tip of the first hand hidden
    /// for 0.5 s from 5 s on, the target missing in 1 % of frames.
    pub fn adverse() -> Faults {
        Faults {
            datagram_loss: 0.05,
            marker_occlusion: 0.03,
            ghost_frames: 0.05,
            ghost_radius_mm: 120.0,
            occlusions: vec![Occlusion { hand: 0, marker: MarkerSite::Middle, start_s: 5.0, duration_s: 0.5 }],
            target_missing: 0.01,
        }
    }

    /// True when nothing is injected.
    pub fn is_none(&self) -> bool {
        self.datagram_loss <= 0.0 && self.marker_occlusion <= 0.0 && self.ghost_frames <= 0.0 && self.occlusions.is_empty() && self.target_missing <= 0.0
    }
}

/// What the injected faults did to a simulation's tracking frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultLog {
    /// Datagrams not emitted.
    pub datagrams_lost: usize,
    /// Markers not reported by `marker_occlusion`, in the emitted frames.
    pub markers_occluded: usize,
    /// Markers not reported because an [`Occlusion`] hid them, in the emitted frames.
    pub markers_hidden: usize,
    /// Emitted frames with ghost points, and the ghost points in them.
    pub ghost_frames: usize,
    pub ghost_points: usize,
    /// Hand target bodies left out of emitted frames.
    pub targets_missing: usize,
}

/// The tracking frame at which a long finger's tip moves fastest relative to its hand, and that
/// speed (mm/s): over consecutive frames of `truth` (a simulation's, every hand; frame time from
/// `ts`), the tip's displacement in its hand's frame over the time between them. `None` with
/// fewer than two timed frames.
pub fn fastest_finger_motion(truth: &[fingertrack_core::output::FrameResult]) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (i, w) in truth.windows(2).enumerate() {
        let (Some(t0), Some(t1)) = (w[0].ts, w[1].ts) else { continue };
        let dt = t1 - t0;
        if dt.is_nan() || dt <= 0.0 {
            continue;
        }
        for (h0, h1) in w[0].hands.iter().zip(&w[1].hands).filter(|(a, b)| a.tracked && b.tracked && a.id == b.id) {
            for (f0, f1) in h0.fingers.iter().zip(&h1.fingers).filter(|(a, b)| a.has_joints && b.has_joints && a.finger != fingertrack_core::Finger::Thumb) {
                let v = (h1.hand_pose.inverse_transform_point(f1.joints[3]) - h0.hand_pose.inverse_transform_point(f0.joints[3])).length() / dt;
                if best.is_none_or(|(_, b)| v > b) {
                    best = Some((i + 1, v));
                }
            }
        }
    }
    best
}

/// A dropout of the whole stream: removes the tracking datagrams whose truth time (`ts`) lies in
/// [`start_s`, `start_s + duration_s`), with their truth, labels and target poses, as
/// `datagram_loss` does for single datagrams (gaps in the frame counter). Returns how many were
/// removed (also added to the fault log's `datagrams_lost`).
pub fn drop_out(sim: &mut crate::Simulation, start_s: f64, duration_s: f64) -> usize {
    let keep: Vec<bool> = sim.truth.iter().map(|t| t.ts.is_none_or(|ts| !(ts >= start_s && ts < start_s + duration_s))).collect();
    let removed = keep.iter().filter(|k| !**k).count();
    let offset = sim.target_truth.len().saturating_sub(sim.tracking.len());
    let kept = |i: usize| keep.get(i).copied().unwrap_or(true);
    retain_indexed(&mut sim.tracking, kept);
    retain_indexed(&mut sim.truth, kept);
    retain_indexed(&mut sim.tracking_labels, kept);
    retain_indexed(&mut sim.target_truth, |i| i < offset || kept(i - offset));
    sim.fault_log.datagrams_lost += removed;
    removed
}

fn retain_indexed<T>(v: &mut Vec<T>, keep: impl Fn(usize) -> bool) {
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        keep(i - 1)
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Routine, Scenario, simulate};

    /// A 40 ms dropout at 120 Hz removes the datagrams of its 40 ms (4 or 5 of them, by where the
    /// frame times fall), with their truth and labels, and leaves one gap of about 50 ms.
    #[test]
    fn a_dropout_removes_the_datagrams_of_its_interval() {
        let s = Scenario { tracking_s: 1.0, calibration_s: 2.0, routine: Routine::Flick, speed: 2.0, ..Scenario::default() };
        let mut sim = simulate(&s);
        let (i, speed) = fastest_finger_motion(&sim.truth).unwrap();
        assert!(speed > 100.0, "a flick at speed 2 moves its tips fast ({speed:.0} mm/s)");
        let t = sim.truth[i].ts.unwrap();
        let (n, targets) = (sim.tracking.len(), sim.target_truth.len());
        let removed = drop_out(&mut sim, t - 0.02, 0.04);
        assert!((4..=5).contains(&removed), "{removed}");
        assert_eq!((sim.tracking.len(), sim.truth.len(), sim.tracking_labels.len(), sim.target_truth.len()), (n - removed, n - removed, n - removed, targets - removed));
        let longest = sim.truth.windows(2).map(|w| w[1].ts.unwrap() - w[0].ts.unwrap()).fold(0.0, f64::max);
        assert!((longest - (removed + 1) as f64 / 120.0).abs() < 1e-6, "{longest}");
        assert!(sim.truth.iter().all(|f| !(f.ts.unwrap() >= t - 0.02 && f.ts.unwrap() < t + 0.02)));
    }
}
