//! What the calibration accepts (limits) and when a step counts as well determined (targets).

use super::*;

/// Limits the calibration checks against. The defaults follow docs/method.md and the requirement: at
/// least 40° of arc, enough samples, spread fingers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationLimits {
    pub min_samples: usize,
    pub min_arc_deg: f64,
    pub max_rms_mm: f64,
    /// Minimum conditioning of the common up vector (second-smallest/largest eigenvalue of Σ n nᵀ).
    pub min_up_conditioning: f64,
    pub min_thumb_cone_deg: f64,
    /// A long finger gets its own bending plane (the plane of its calibration arc) only if the
    /// statistical uncertainty of that plane's normal is at most this (degrees); otherwise it
    /// keeps the hand's common up vector. See [`finger_plane_up`].
    pub max_plane_normal_sd_deg: f64,
    /// A finger's own up vector farther than this (degrees) from the common one is not believed
    /// (no finger's flexion plane converges that much; the arc was not a clean hinge motion): the
    /// finger keeps the common up vector.
    pub max_plane_tilt_deg: f64,
    /// Points farther than this from the target are not considered (other hands, reflections).
    pub max_reach_mm: f64,
}

impl Default for CalibrationLimits {
    fn default() -> Self {
        CalibrationLimits {
            min_samples: 30,
            min_arc_deg: 40.0,
            max_rms_mm: 3.0,
            min_up_conditioning: 0.01,
            min_thumb_cone_deg: 15.0,
            max_plane_normal_sd_deg: 0.5,
            max_plane_tilt_deg: 15.0,
            max_reach_mm: 300.0,
        }
    }
}

/// When a step counts as well determined (beyond the minima of [`CalibrationLimits`], which
/// decide whether a step can be used at all).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTargets {
    /// Each long finger's flexion arc in the sprawl (degrees).
    pub sprawl_arc_deg: f64,
    /// Largest standard deviation of a fitted MCP (long fingers) or CMC (thumb), mm.
    pub max_centre_sd_mm: f64,
    /// The straight thumb's cone (degrees, full opening).
    pub thumb_cone_deg: f64,
    /// The IP joint's arc about the MCP in the thumb-bending step (degrees).
    pub thumb_bend_arc_deg: f64,
    /// Largest standard deviation of the thumb's MCP fitted in the thumb-bending step, mm (the
    /// default, 1.5 mm, puts two SDs within the 3 mm the thumb links are to be measured to).
    pub max_thumb_mcp_sd_mm: f64,
    /// Smallest σ (mm) used for a centre's standard deviation: about a tracker's marker noise.
    pub noise_floor_mm: f64,
    /// Each long finger's DIP arc in the tip hold (degrees; the fit needs
    /// [`props::MIN_DIP_HOLD_ARC_DEG`]).
    pub tip_hold_arc_deg: f64,
    /// Each finger's pitch range in the press (degrees; the fit needs
    /// [`ContactLimits::min_pitch_range_deg`]).
    pub press_pitch_deg: f64,
}

impl Default for StepTargets {
    fn default() -> Self {
        StepTargets {
            sprawl_arc_deg: 60.0,
            max_centre_sd_mm: 0.5,
            thumb_cone_deg: 30.0,
            thumb_bend_arc_deg: 35.0,
            max_thumb_mcp_sd_mm: 1.5,
            noise_floor_mm: 0.2,
            tip_hold_arc_deg: 40.0,
            press_pitch_deg: 20.0,
        }
    }
}

/// How far (mm) a marker must have moved — the largest distance of its samples from their mean —
/// before its arc or cone is measured: a still marker's samples fit any tiny circle or sphere.
pub const MIN_MOTION_MM: f64 = 10.0;

/// The largest distance (mm) of the points from their mean; 0 for none.
pub fn motion_extent_mm(pts: &[DVec3]) -> f64 {
    if pts.is_empty() {
        return 0.0;
    }
    let mean = pts.iter().sum::<DVec3>() / pts.len() as f64;
    let d = pts.iter().map(|p| p.distance(mean)).fold(0.0, f64::max);
    if d.is_finite() { d } else { 0.0 }
}
