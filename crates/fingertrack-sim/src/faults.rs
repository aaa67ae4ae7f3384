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
