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

/// A dropout of the whole stream: which tracking frames to keep (false for those whose truth
/// time `ts` lies in [`start_s`, `start_s + duration_s`)), one per frame of `truth`. Remove the
/// others from every per-frame list of a simulation with [`retain_frames`], as `datagram_loss`
/// does for single datagrams (gaps in the frame counter).
pub fn dropout_frames(truth: &[fingertrack_core::output::FrameResult], start_s: f64, duration_s: f64) -> Vec<bool> {
    truth.iter().map(|t| t.ts.is_none_or(|ts| ts < start_s || ts >= start_s + duration_s)).collect()
}

/// Keeps the entries of a per-frame list whose frame `keep` keeps; the first `offset` entries
/// (e.g. the calibration frames' target poses before the tracking frames') are kept, and so are
/// entries beyond `keep`'s length.
pub fn retain_frames<T>(v: &mut Vec<T>, keep: &[bool], offset: usize) {
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        i - 1 < offset || keep.get(i - 1 - offset).copied().unwrap_or(true)
    });
}
