//! Realistic hands: anatomy the paper's model does not follow, with its own forward kinematics.
//!
//! [`realistic_hand`](crate::hand::realistic_hand) starts from the layout of [`model_hand`](crate::hand::model_hand) (MCP row, thumb CMC, target
//! mounting, spread: drawn from the same generator in the same order) and then departs from the
//! model in four independent ways, each switchable by [`Realism`] so that the cost of each model
//! assumption can be measured on its own:
//!
//! - **lengths**: every phalanx drawn on its own from published adult radiograph statistics
//!   (Buryanov & Kotiuk 2010, [`LONG_BONES_MM`], [`THUMB_BONES_MM`]) plus the published soft tip
//!   beyond the distal bone, times the scenario's size scale; the thumb's metacarpal (46.2 mm)
//!   is then ≈ 1.5 × its proximal (31.6 mm) instead of the model's equal links.
//! - **coupling**: the DIP follows the PIP by its own law, `DIP = k·max(0, PIP − p₀)`
//!   ([`DipCoupling`]), with k and p₀ drawn per finger and per hand: the DIP stays passively
//!   straight while the PIP bends up to p₀, then follows at k, the classic DIP ≈ ⅔·PIP of
//!   animation and biomechanics (Rijpkema & Girard 1991) varied by hand and finger. The measured
//!   error of predicting the DIP from the PIP is 5.9–13.7° MAE and the linear coupling fails when
//!   the DIP is passively extended (Roda-Sales et al., PeerJ 2022); the coupling ratio does not
//!   differ between fingers on average (Appl Bionics Biomech 2019:2839648). The motions still
//!   choose the PIP; the anatomy replaces the DIP (see [`SimHand::realise`](crate::hand::SimHand::realise)).
//! - **planes**: each hinge (MCP flexion, PIP, DIP) is tilted about the long axis of the bone
//!   before it, toward the middle finger ([`FingerAnatomy::tilt_deg`]), so a flexing finger leaves
//!   the plane the model assumes and the fingers converge toward the middle one in a fist (the
//!   clinical observation that flexed fingers point toward the scaphoid). The size, 3° per finger
//!   away from the middle at every hinge (index 3°, middle 0°, ring 3°, little 6°) ± 1° SD, is an
//!   assumption of this simulator (hand-facts.md gives no number).
//! - **thumb**: besides its unequal links, the thumb is not planar: the IP hinge is twisted about
//!   the proximal phalanx against the MCP hinge by [`ThumbAnatomy::twist_deg`] (12° ± 4° SD, an
//!   assumption: the thumb's long-axis rotation during opposition has no number in
//!   hand-facts.md), so the tip, the nail and the CMC are not in one plane once the thumb bends.
//!
//! The truth the simulator reports is always the true joints of this anatomy; the markers sit on
//! the true geometry (the tip marker `tip_offset` ahead of the finger end along the true outer
//! phalanx, the nail marker on the true distal segment's nail side).

use fingertrack_core::long_finger::{LongFingerAngles, LongFingerGeometry, LongFingerPose};
use fingertrack_core::rigid::rotate_about;
use fingertrack_core::thumb::{ThumbAngles, ThumbGeometry, ThumbPose};
use glam::DVec3;

/// Adult phalanx bone lengths (mm), mean and SD, of index, middle, ring, little: proximal,
/// middle, distal. Buryanov & Kotiuk, "Proportions of hand segments", Int J Morphol 28(3):755
/// (2010), radiographs of 66 adults aged 19–78 (hand-facts.md B 2c).
pub const LONG_BONES_MM: [[(f64, f64); 3]; 4] = [
    [(39.8, 4.9), (22.4, 2.5), (15.8, 2.3)],
    [(44.6, 3.8), (26.3, 3.0), (17.4, 1.9)],
    [(41.4, 3.9), (25.7, 3.3), (17.3, 2.2)],
    [(32.7, 2.8), (18.1, 2.5), (16.0, 2.5)],
];
/// Soft tissue beyond the distal bone (mm) of index, middle, ring, little (same source; no SD
/// published: added as a constant times the size scale).
pub const LONG_SOFT_TIP_MM: [f64; 4] = [3.8, 4.0, 4.0, 3.7];
/// Thumb bone lengths (mm), mean and SD: metacarpal, proximal, distal (same source).
pub const THUMB_BONES_MM: [(f64, f64); 3] = [(46.2, 3.9), (31.6, 3.1), (21.7, 1.6)];
/// Soft tissue beyond the thumb's distal bone (mm, same source).
pub const THUMB_SOFT_TIP_MM: f64 = 5.7;

/// Draws are clamped to this many SD, far enough out not to change the SD measurably (a normal
/// truncated at ±4 SD keeps 99.9 % of its SD) while keeping every bone positive.
pub const LENGTH_CLAMP_SD: f64 = 4.0;

/// The DIP/PIP coupling of a realistic finger: mean and SD of k (Rijpkema & Girard's ⅔, varied
/// by 0.12 between hands and fingers, which with p₀ spans the 5.9–13.7° MAE that Roda-Sales et
/// al. 2022 measured for a single linear law) and the range of the passive PIP p₀ (degrees).
pub const DIP_RATIO: (f64, f64) = (2.0 / 3.0, 0.12);
pub const DIP_RATIO_RANGE: (f64, f64) = (0.35, 1.0);
pub const PASSIVE_PIP_DEG: (f64, f64) = (5.0, 25.0);
/// The DIP never flexes beyond this (degrees; active DIP range 80–90°, hand-facts.md B 2b).
pub const MAX_REALISTIC_DIP_DEG: f64 = 85.0;

/// Hinge tilt toward the middle finger per finger away from it (degrees) and its SD.
pub const TILT_PER_FINGER_DEG: f64 = 3.0;
pub const TILT_SD_DEG: f64 = 1.0;
/// Twist of the thumb's IP hinge against its MCP hinge (degrees): mean and SD.
pub const THUMB_TWIST_DEG: (f64, f64) = (12.0, 4.0);

/// Which of the model's assumptions a realistic hand breaks. [`Realism::FULL`] breaks all of them
/// (`fingertrack simulate --hand realistic`); [`Realism::NONE`] gives the model hand itself.
/// Every property is drawn whether or not it is used, so switching one never changes another.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Realism {
    /// Phalanx lengths drawn from the published statistics (else the model's Fibonacci split).
    pub lengths: bool,
    /// The anatomy's own DIP/PIP coupling (else the paper's coupling).
    pub coupling: bool,
    /// Hinges tilted toward the middle finger (else one flexion plane per finger, common up vector).
    pub planes: bool,
    /// A twisted thumb with published, unequal link lengths (else planar with equal links).
    pub thumb: bool,
    /// Each tip marker at its own offset ahead of the finger end (a strap is never placed exactly
    /// where the device file says) and each finger with its own tip radius ([`MarkerAnatomy`]);
    /// else every marker at the device's nominal offset and every radius the per-finger default.
    /// Not part of [`Realism::FULL`] (which measures the paper model's assumptions and keeps its
    /// recordings); [`Realism::STRAPPED`] adds it.
    pub markers: bool,
}

impl Realism {
    pub const FULL: Realism = Realism { lengths: true, coupling: true, planes: true, thumb: true, markers: false };
    pub const NONE: Realism = Realism { lengths: false, coupling: false, planes: false, thumb: false, markers: false };
    /// [`Realism::FULL`] with true per-finger marker offsets and tip radii
    /// (`fingertrack simulate --hand realistic-strapped`).
    pub const STRAPPED: Realism = Realism { markers: true, ..Realism::FULL };
}

/// Spread of a true tip-marker offset around the device's nominal one (mm): uniform in ± this.
pub const MARKER_OFFSET_SPREAD_MM: f64 = 1.5;
/// Mean tip radius (mm) of thumb, index, middle, ring, little (times the size scale) and its SD.
/// hand-facts.md has no pad size; these are half the typical dorsopalmar thickness of an adult
/// distal pad (thumb ~20 mm, index/middle ~16 mm, ring ~15 mm, little ~14 mm), the same values
/// as core's per-finger defaults, with an assumed 0.8 mm SD between hands (clamped to 2 SD).
pub const TIP_RADIUS_MM: [f64; 5] = [10.0, 8.0, 8.0, 7.5, 7.0];
pub const TIP_RADIUS_SD_MM: f64 = 0.8;

/// Where the tip markers really sit and how round the finger tips really are (drawn for every
/// realistic hand, used when [`Realism::markers`] is on). In [`Finger::ALL`] order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerAnatomy {
    /// True offset of each tip marker ahead of the finger end along the outer phalanx (mm).
    pub tip_offset_mm: [f64; 5],
    /// True tip-sphere radius of each finger (mm).
    pub tip_radius_mm: [f64; 5],
}

impl Default for Realism {
    fn default() -> Self {
        Realism::FULL
    }
}

/// What kind of hand a scenario simulates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum HandKind {
    /// [`model_hand`](crate::hand::model_hand): the paper's model exactly.
    #[default]
    Model,
    /// [`realistic_hand`](crate::hand::realistic_hand) with these departures from the model.
    Realistic(Realism),
}

impl HandKind {
    /// `"model"`, `"realistic-strapped"` (any [`Realism`] with true marker placement) or
    /// `"realistic"` (any other [`Realism`]).
    pub fn name(self) -> &'static str {
        match self {
            HandKind::Model => "model",
            HandKind::Realistic(r) if r.markers => "realistic-strapped",
            HandKind::Realistic(_) => "realistic",
        }
    }

    /// `"model"` → `Model`, `"realistic"` → `Realistic(Realism::FULL)`, `"realistic-strapped"` →
    /// `Realistic(Realism::STRAPPED)` (true per-finger marker offsets and tip radii as well).
    pub fn from_name(name: &str) -> Option<HandKind> {
        match name {
            "model" => Some(HandKind::Model),
            "realistic" => Some(HandKind::Realistic(Realism::FULL)),
            "realistic-strapped" => Some(HandKind::Realistic(Realism::STRAPPED)),
            _ => None,
        }
    }
}

/// A realistic finger's DIP law: `DIP = ratio · max(0, PIP − passive_pip)`, at most
/// [`MAX_REALISTIC_DIP_DEG`] (angles in radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DipCoupling {
    pub ratio: f64,
    pub passive_pip: f64,
}

impl DipCoupling {
    /// The DIP angle for a PIP angle (radians).
    pub fn dip(&self, pip: f64) -> f64 {
        (self.ratio * (pip - self.passive_pip).max(0.0)).min(MAX_REALISTIC_DIP_DEG.to_radians())
    }
}

/// How one long finger departs from the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerAnatomy {
    /// The finger's own DIP law (`None`: the motion's DIP, i.e. the paper's coupling, is kept).
    pub coupling: Option<DipCoupling>,
    /// Tilt (degrees) of the MCP-flexion, PIP and DIP hinges about the long axis of the bone
    /// before each, positive toward the middle finger (0 for a planar finger).
    pub tilt_deg: [f64; 3],
    /// Unit direction "toward the middle finger" across the hand (±thumbward; the middle finger
    /// itself uses the side away from the thumb).
    pub toward_middle: DVec3,
    /// The drawn values whether used or not (for reports): k, p₀ (degrees), tilts.
    pub drawn_coupling: DipCoupling,
    pub drawn_tilt_deg: [f64; 3],
}

/// How the thumb departs from the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbAnatomy {
    /// Twist (degrees) of the IP hinge against the MCP hinge, about the proximal phalanx
    /// (right-hand rule about the distal direction on a right hand, mirrored on a left one).
    /// Zero for a planar thumb.
    pub twist_deg: f64,
    pub drawn_twist_deg: f64,
}

/// Everything a realistic hand does that the model's kinematics cannot express.
#[derive(Clone, Debug, PartialEq)]
pub struct Anatomy {
    pub realism: Realism,
    /// Parallel to [`SimHand::long_fingers`](crate::hand::SimHand::long_fingers).
    pub long: Vec<FingerAnatomy>,
    pub thumb: ThumbAnatomy,
    /// The drawn marker offsets and tip radii (whether used or not: see [`Realism::markers`]).
    pub markers: MarkerAnatomy,
}

/// Forward kinematics of a long finger with tilted hinges: the chain of [`fingertrack_core`]'s
/// `long_finger::forward` (same angles, same meaning: MCP flexion about the hinge across the
/// finger, PIP and DIP relative to the bone before), except that each hinge axis is turned about
/// the bone before it by its tilt, toward `toward_middle`. With zero tilts it is the model's chain.
/// `angles` are used as given (apply the DIP law first: [`SimHand::realise`](crate::hand::SimHand::realise)).
pub fn tilted_forward(geom: &LongFingerGeometry, anatomy: &FingerAnatomy, angles: &LongFingerAngles) -> LongFingerPose {
    let e1 = geom.forward_direction(angles.mcp_abduction);
    let (mut bone, mut dorsal) = (e1, geom.up);
    // The lateral axis d × b is thumbward on a right hand; a positive tilt moves the flexing bone
    // toward +lateral, so the sign makes "positive" mean toward the middle finger.
    let sign = if dorsal.cross(bone).dot(anatomy.toward_middle) >= 0.0 { 1.0 } else { -1.0 };
    let mut at = geom.mcp;
    let mut joints = [geom.mcp; 3];
    for (k, (theta, length)) in [angles.mcp_flexion, angles.pip, angles.dip].into_iter().zip(geom.lengths).enumerate() {
        let lateral = dorsal.cross(bone);
        let (s, c) = (sign * anatomy.tilt_deg[k].to_radians()).sin_cos();
        let hinge = lateral * c + dorsal * s;
        bone = rotate_about(bone, hinge, theta);
        dorsal = rotate_about(dorsal, hinge, theta);
        at += bone * length;
        joints[k] = at;
    }
    LongFingerPose {
        mcp: geom.mcp,
        pip: joints[0],
        dip: joints[1],
        tip: joints[2],
        marker: joints[2] + bone * geom.tip_offset,
        angles: *angles,
        forward: e1,
        outer_direction: bone,
        outer_palmar: -dorsal,
    }
}

/// Forward kinematics of a twisted thumb: core's planar thumb chain (`thumb::forward`), except
/// that the IP hinge is turned against the MCP hinge about the proximal phalanx by `twist_deg`.
/// The configuration's plane normal is the straight thumb's distal one (the nail side at rest is
/// the model's), so the twist only shows once the thumb bends.
pub fn twisted_thumb_forward(geom: &ThumbGeometry, anatomy: &ThumbAnatomy, cfg: &ThumbAngles) -> ThumbPose {
    let n0 = cfg.plane_normal.normalize();
    let m = (cfg.metacarpal_direction - n0 * n0.dot(cfg.metacarpal_direction)).normalize();
    let t = anatomy.twist_deg.to_radians();
    let [lmc, lpp, _] = geom.lengths;
    // The MCP hinge: the rest normal turned back by the twist (the IP hinge turns it forward again).
    let n1 = rotate_about(n0, m, -t);
    let mcp = geom.cmc + m * lmc;
    let p = rotate_about(m, -n1, cfg.mcp);
    let ip = mcp + p * lpp;
    let n2 = rotate_about(n1, p, t);
    let a = rotate_about(p, -n2, cfg.ip);
    // The finger end and the markers on the outer phalanx as core places them on any chain.
    ThumbPose::from_chain(geom, mcp, ip, a, n2, cfg.mcp, cfg.ip)
}
