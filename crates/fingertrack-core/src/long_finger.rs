//! Forward and inverse kinematics of a long finger (index, middle, ring, little): docs/method.md,
//! "Long-finger inverse kinematics", after the paper's section 2.2.1.
//!
//! All positions are in the hand coordinate system (mm). A finger bends in a plane through its
//! MCP B spanned by the in-plane forward direction e1 and the dorsal "up" vector u; inside it
//! `dir(θ) = cos θ·e1 − sin θ·u`, so a positive angle is flexion (toward the palm) and a negative
//! MCP angle is hyperextension. Chain: PIP = B + L1·dir(γ), DIP = PIP + L2·dir(γ+β),
//! tip = DIP + L3·dir(γ+β+α), marker = tip + t·dir(γ+β+α) (placement (b) of the paper's Figure 5).
//!
//! Angles: γ MCP flexion, β PIP, α DIP, all radians inside the crate; the abduction is the angle
//! of e1 about u from the calibrated neutral direction, **positive toward the thumb** on either hand.

use crate::coupling::{CouplingLaw, OnsetLaw};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Littler's ratio φ of adjacent phalanges (published; docs/method.md "Constants").
pub const PHI: f64 = 1.618_033_988_749_895;

/// Splits a finger length L into proximal, middle, distal with proximal = φ·middle = φ²·distal.
pub fn fibonacci_lengths(total: f64) -> [f64; 3] {
    let distal = total / (1.0 + PHI + PHI * PHI);
    [distal * PHI * PHI, distal * PHI, distal]
}

/// The calibrated, immutable geometry of one long finger (hand coordinates, mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LongFingerGeometry {
    /// Base joint (MCP) centre.
    pub mcp: DVec3,
    /// Unit dorsal vector that every bending plane of this finger contains.
    pub up: DVec3,
    /// Unit direction of zero abduction, perpendicular to `up`, pointing distally.
    pub neutral: DVec3,
    /// Unit direction perpendicular to `up` and `neutral`, toward the thumb side.
    pub thumbward: DVec3,
    /// Proximal, middle, distal phalanx lengths (joint centre to joint centre, the distal one to the finger end).
    pub lengths: [f64; 3],
    /// Marker centre ahead of the finger end along the outer phalanx axis.
    pub tip_offset: f64,
}

impl LongFingerGeometry {
    /// Builds the geometry, deriving `thumbward` from the side sign (+1 right hand, −1 left):
    /// `thumbward = sign · up × neutral` (for a right hand y = z × x points to the thumb).
    pub fn new(mcp: DVec3, up: DVec3, neutral: DVec3, thumbward_sign: f64, lengths: [f64; 3], tip_offset: f64) -> Self {
        let up = up.normalize();
        let neutral = (neutral - up * up.dot(neutral)).normalize();
        let thumbward = up.cross(neutral) * thumbward_sign.signum();
        LongFingerGeometry { mcp, up, neutral, thumbward, lengths, tip_offset }
    }

    /// L = proximal + middle + distal.
    pub fn length(&self) -> f64 {
        self.lengths.iter().sum()
    }

    /// R = L + tip offset: the MCP-to-marker distance of the straight finger (the calibration circle's radius).
    pub fn straight_distance(&self) -> f64 {
        self.length() + self.tip_offset
    }

    /// The in-plane forward direction e1 for an abduction angle.
    pub fn forward_direction(&self, abduction: f64) -> DVec3 {
        let (s, c) = abduction.sin_cos();
        self.neutral * c + self.thumbward * s
    }

    /// dir(θ) in the plane of e1.
    #[inline]
    pub fn dir(&self, e1: DVec3, theta: f64) -> DVec3 {
        let (s, c) = theta.sin_cos();
        e1 * c - self.up * s
    }
}

/// Joint angles of a long finger (radians; flexion positive).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LongFingerAngles {
    pub mcp_flexion: f64,
    pub mcp_abduction: f64,
    pub pip: f64,
    pub dip: f64,
}

impl LongFingerAngles {
    /// The same joints in degrees.
    pub fn to_degrees(&self) -> crate::output::LongFingerDegrees {
        crate::output::LongFingerDegrees {
            mcp_flexion: self.mcp_flexion.to_degrees(),
            mcp_abduction: self.mcp_abduction.to_degrees(),
            pip: self.pip.to_degrees(),
            dip: self.dip.to_degrees(),
        }
    }
}

/// Everything known about a long finger in one frame (hand coordinates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LongFingerPose {
    pub mcp: DVec3,
    pub pip: DVec3,
    pub dip: DVec3,
    /// The finger end (not the marker).
    pub tip: DVec3,
    /// The marker centre implied by the pose.
    pub marker: DVec3,
    pub angles: LongFingerAngles,
    /// In-plane forward direction e1 of the bending plane.
    pub forward: DVec3,
    /// Unit direction of the outer phalanx (DIP toward tip).
    pub outer_direction: DVec3,
    /// Unit normal of the outer phalanx toward the palm (away from the nail), in the bending plane.
    pub outer_palmar: DVec3,
}

/// What the inverse kinematics had to assume in a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LongFingerFlags {
    /// The marker was farther than the straight distance: solved as a straight finger (d clamped to 1).
    pub beyond_straight: bool,
    /// The marker was closer to the MCP than the coupled chain can fold: solved at the fold limit.
    pub beyond_fold: bool,
    /// The marker lay (nearly) on the up axis through the MCP: the last good bending plane was kept.
    pub plane_kept: bool,
    /// The marker lay within [`PLANE_BLEND_MM`] of the up axis through the MCP, where its azimuth
    /// is ill-conditioned: the bending plane was pulled toward the last one.
    pub plane_blended: bool,
}

/// Below this distance (mm) of the marker from the up axis through the MCP, the bending plane is
/// blended with the last one, in proportion to how far inside it the marker lies: there a 0.5 mm
/// marker error turns the plane by several degrees (a fist curls the tip under the knuckle), and
/// the plane's azimuth is the MCP abduction.
pub const PLANE_BLEND_MM: f64 = 15.0;

/// Inverse-kinematic result of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LongFingerSolution {
    pub pose: LongFingerPose,
    pub flags: LongFingerFlags,
    /// d = marker distance / straight distance, after clamping to ≤ 1.
    pub relative_distance: f64,
    /// |dα/dD| in degrees per mm: how much a 1 mm distance error moves the DIP angle. Large near
    /// a straight finger, where the paper's Figure 5 slope argument says angles are ill-conditioned.
    pub dip_sensitivity_deg_per_mm: f64,
}

/// The inverse kinematics' memory of one long finger, carried from frame to frame as the seed of the
/// next solve (not the measured/predicted/lost `FingerState` of the output).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LongFingerIkSeed {
    /// The last well-defined in-plane forward direction (None before the first good frame).
    pub last_forward: Option<DVec3>,
    /// The last DIP angle solved (a warm start for the next frame's root).
    pub last_dip: Option<f64>,
}

/// Why a frame could not be solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IkError {
    /// A coordinate was NaN or infinite.
    NonFinite,
    /// The marker coincides with the base joint (or the geometry has no length).
    ImpossibleGeometry,
}

impl std::fmt::Display for IkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IkError::NonFinite => f.write_str("marker position is not finite"),
            IkError::ImpossibleGeometry => f.write_str("marker position is impossible for this finger (at its base joint)"),
        }
    }
}

impl std::error::Error for IkError {}

/// Forward kinematics: joints from angles.
pub fn forward(geom: &LongFingerGeometry, angles: &LongFingerAngles) -> LongFingerPose {
    let e1 = geom.forward_direction(angles.mcp_abduction);
    pose_in_plane(geom, e1, angles)
}

fn pose_in_plane(geom: &LongFingerGeometry, e1: DVec3, angles: &LongFingerAngles) -> LongFingerPose {
    let pip = angles.pip.sin_cos();
    let dip = angles.dip.sin_cos();
    pose_from_trig(geom, e1, angles, pip, sum_sin_cos(pip, dip))
}

/// sin/cos of a + b from those of a and b.
#[inline]
fn sum_sin_cos((sa, ca): (f64, f64), (sb, cb): (f64, f64)) -> (f64, f64) {
    (sa * cb + ca * sb, ca * cb - sa * sb)
}

/// The pose from the angles with the sines and cosines of the PIP and of PIP + DIP already known
/// (the inverse has them from its root): one `sin_cos` (the MCP flexion) instead of three.
fn pose_from_trig(geom: &LongFingerGeometry, e1: DVec3, angles: &LongFingerAngles, pip_sc: (f64, f64), pip_dip_sc: (f64, f64)) -> LongFingerPose {
    pose_from_trig_all(geom, e1, angles, angles.mcp_flexion.sin_cos(), pip_sc, pip_dip_sc)
}

/// As [`pose_from_trig`] with the MCP flexion's sine and cosine known too.
fn pose_from_trig_all(
    geom: &LongFingerGeometry,
    e1: DVec3,
    angles: &LongFingerAngles,
    g: (f64, f64),
    pip_sc: (f64, f64),
    pip_dip_sc: (f64, f64),
) -> LongFingerPose {
    let [l1, l2, l3] = geom.lengths;
    let dir = |(s, c): (f64, f64)| e1 * c - geom.up * s;
    let pip = geom.mcp + dir(g) * l1;
    let dip = pip + dir(sum_sin_cos(g, pip_sc)) * l2;
    let (so, co) = sum_sin_cos(g, pip_dip_sc);
    let outer = e1 * co - geom.up * so;
    let tip = dip + outer * l3;
    LongFingerPose {
        mcp: geom.mcp,
        pip,
        dip,
        tip,
        marker: tip + outer * geom.tip_offset,
        angles: *angles,
        forward: e1,
        outer_direction: outer,
        // dir(θ + π/2) = −sin θ·e1 − cos θ·u.
        outer_palmar: -(e1 * so) - geom.up * co,
    }
}

/// Squared MCP-to-marker distance of the coupled chain (β = q·α) and its derivative in α.
#[inline]
fn chain_distance_sq(k: &ChainConstants, q: f64, alpha: f64) -> (f64, f64) {
    let e = chain_eval(k, q, alpha);
    (e.f, e.df)
}

/// The coupled chain at DIP angle α: f = |MCP → marker|², its first and second derivatives in α,
/// and the sines and cosines of α and β = q·α they were made of.
struct ChainEval {
    f: f64,
    df: f64,
    d2f: f64,
    dip_sc: (f64, f64),
    pip_sc: (f64, f64),
}

#[inline]
fn chain_eval(k: &ChainConstants, q: f64, alpha: f64) -> ChainEval {
    let (sb, cb) = (q * alpha).sin_cos();
    let (sa, ca) = alpha.sin_cos();
    // sin/cos of α + β by the addition theorems: one sin_cos fewer.
    let (sab, cab) = sum_sin_cos((sa, ca), (sb, cb));
    ChainEval {
        f: k.s0 + k.k12 * cb + k.k23 * ca + k.k13 * cab,
        df: -k.k12 * q * sb - k.k23 * sa - k.k13 * (1.0 + q) * sab,
        d2f: -k.k12 * q * q * cb - k.k23 * ca - k.k13 * (1.0 + q) * (1.0 + q) * cab,
        dip_sc: (sa, ca),
        pip_sc: (sb, cb),
    }
}

struct ChainConstants {
    l1: f64,
    l2: f64,
    l3: f64,
    s0: f64,
    k12: f64,
    k23: f64,
    k13: f64,
}

impl ChainConstants {
    fn new(geom: &LongFingerGeometry) -> Self {
        let [l1, l2, l3d] = geom.lengths;
        let l3 = l3d + geom.tip_offset;
        ChainConstants { l1, l2, l3, s0: l1 * l1 + l2 * l2 + l3 * l3, k12: 2.0 * l1 * l2, k23: 2.0 * l2 * l3, k13: 2.0 * l1 * l3 }
    }
}

/// Solves |chain(α)|² = target_sq for α in [0, α_hi], the chain distance decreasing strictly there.
/// Safeguarded Halley iteration (falls back to bisection when a step leaves the bracket).
fn solve_dip(k: &ChainConstants, q: f64, target_sq: f64, alpha_hi: f64, r_sq: f64, warm: Option<f64>) -> DipRoot {
    // Start: the last frame's root when there is one (fingers move little between frames), else
    // the small-angle expansion cos x ≈ 1 − x²/2, which gives |P|² ≈ R² − α²·K.
    let kk = 0.5 * (k.k12 * q * q + k.k23 + k.k13 * (1.0 + q) * (1.0 + q));
    let mut alpha = match warm {
        Some(a) if a > 0.0 && a < alpha_hi => a,
        _ => ((r_sq - target_sq) / kk).max(0.0).sqrt().min(alpha_hi),
    };
    let (mut lo, mut hi) = (0.0, alpha_hi);
    for _ in 0..60 {
        let ChainEval { f, df, d2f, dip_sc, pip_sc } = chain_eval(k, q, alpha);
        let g = f - target_sq;
        if g > 0.0 {
            lo = alpha;
        } else {
            hi = alpha;
        }
        // Halley's step (cubic convergence), from f'' which the same sines and cosines give.
        let step = if df < 0.0 {
            let denom = 2.0 * df * df - g * d2f;
            if denom > 0.0 { 2.0 * g * df / denom } else { g / df }
        } else {
            f64::NAN
        };
        // Converged: after a step below 1e-4 rad the updated root is off by about (1e-4)³ ≈ 1e-12
        // rad (checked before the bracket, which a converged step may touch). The sines and
        // cosines at the root follow from those just computed by the angle-difference formulas,
        // to fourth order in the step (exact to rounding).
        if step.abs() <= 1e-4 {
            let root = alpha - step;
            if !(root > 0.0 && root < alpha_hi) {
                return DipRoot::at(root.clamp(0.0, alpha_hi), q);
            }
            let shift = |(s, c): (f64, f64), d: f64| {
                let (sd, cd) = (d - d * d * d / 6.0, 1.0 - d * d / 2.0 + d * d * d * d / 24.0);
                (s * cd - c * sd, c * cd + s * sd)
            };
            return DipRoot { alpha: root, dip_sc: shift(dip_sc, step), pip_sc: shift(pip_sc, q * step) };
        }
        let mut next = alpha - step;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - alpha).abs() < 1e-14 || hi - lo < 1e-14 {
            return DipRoot::at(next, q);
        }
        alpha = next;
    }
    DipRoot::at(alpha, q)
}

/// The chain of an onset law at PIP angle β: f = |MCP → marker|², df/dβ, and the sines and
/// cosines of the DIP α = law(β) and of β.
fn onset_chain(k: &ChainConstants, law: &OnsetLaw, beta: f64) -> (f64, f64, (f64, f64), (f64, f64)) {
    let alpha = law.dip(beta);
    let slope = law.slope(beta);
    let (sb, cb) = beta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let (sab, cab) = sum_sin_cos((sa, ca), (sb, cb));
    let f = k.s0 + k.k12 * cb + k.k23 * ca + k.k13 * cab;
    let df = -k.k12 * sb - k.k23 * slope * sa - k.k13 * (1.0 + slope) * sab;
    (f, df, (sa, ca), (sb, cb))
}

/// Solves |chain(β)|² = target_sq for the PIP β in [0, β_hi] under an onset law (the chain
/// distance falls strictly there): Newton steps kept inside the bracket, bisection otherwise.
/// Returns β, the DIP α and their sines and cosines.
fn solve_onset(k: &ChainConstants, law: &OnsetLaw, target_sq: f64, beta_hi: f64) -> (f64, f64, (f64, f64), (f64, f64)) {
    let (mut lo, mut hi) = (0.0, beta_hi);
    let mut beta = 0.5 * beta_hi;
    for _ in 0..100 {
        let (f, df, ..) = onset_chain(k, law, beta);
        let g = f - target_sq;
        if g > 0.0 { lo = beta } else { hi = beta }
        let mut next = if df < 0.0 { beta - g / df } else { f64::NAN };
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        let done = (next - beta).abs() < 1e-13 || hi - lo < 1e-13;
        beta = next;
        if done {
            break;
        }
    }
    let (_, _, dip_sc, pip_sc) = onset_chain(k, law, beta);
    (beta, law.dip(beta), dip_sc, pip_sc)
}

/// The DIP angle α solved, with the sines and cosines of α and of the PIP β = q·α.
struct DipRoot {
    alpha: f64,
    dip_sc: (f64, f64),
    pip_sc: (f64, f64),
}

impl DipRoot {
    fn at(alpha: f64, q: f64) -> DipRoot {
        DipRoot { alpha, dip_sc: alpha.sin_cos(), pip_sc: (q * alpha).sin_cos() }
    }
}

/// The PIP angle that the coupling law gives together with a DIP angle, for a hand that follows
/// the model exactly: the fixed point β = q(d(α, β))·α (found by bisection; used to generate
/// model-conforming poses, independently of [`inverse`]).
pub fn coupled_pip(geom: &LongFingerGeometry, coupling: &impl CouplingLaw, dip: f64) -> f64 {
    if dip <= 0.0 {
        return 0.0;
    }
    if let Some(law) = coupling.onset_law() {
        return law.pip_at(dip);
    }
    let k = ChainConstants::new(geom);
    let r = geom.straight_distance();
    let qmax = (0..=100).map(|i| coupling.pip_per_dip(i as f64 / 100.0)).fold(0.0, f64::max) * 1.01;
    let h = |b: f64| {
        let d2 = k.s0 + k.k12 * b.cos() + k.k23 * dip.cos() + k.k13 * (dip + b).cos();
        let d = (d2.max(0.0).sqrt() / r).min(1.0);
        b - coupling.pip_per_dip(d) * dip
    };
    bisect_rising(h, 0.0, qmax * dip, 200)
}

/// The root of `h` in `[lo, hi]` by bisection, for `h(lo) < 0 ≤ h(hi)` (`iterations` halvings).
pub(crate) fn bisect_rising(h: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, iterations: usize) -> f64 {
    for _ in 0..iterations {
        let mid = 0.5 * (lo + hi);
        if h(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The smallest MCP-to-marker distance of the coupled chain: the finger folded as far as the
/// coupling allows (the DIP at π/(1 + q)), searched over the relative distance d.
pub fn fold_distance(geom: &LongFingerGeometry, coupling: &impl CouplingLaw) -> f64 {
    let k = ChainConstants::new(geom);
    let r = geom.straight_distance();
    if let Some(law) = coupling.onset_law() {
        // The chain falls strictly up to the fold: its distance there.
        let (f, ..) = onset_chain(&k, &law, law.fold_pip());
        return f.max(0.0).sqrt().min(r);
    }
    let mut least = r;
    for i in 0..=100 {
        let q = coupling.pip_per_dip(i as f64 / 100.0);
        let (sq, _) = chain_distance_sq(&k, q, PI / (1.0 + q));
        least = least.min(sq.max(0.0).sqrt());
    }
    least
}

/// Inverse kinematics: the pose of a finger from its marker (docs/method.md steps 1–6).
pub fn inverse(
    geom: &LongFingerGeometry,
    coupling: &impl CouplingLaw,
    marker: DVec3,
    state: &mut LongFingerIkSeed,
) -> Result<LongFingerSolution, IkError> {
    if !marker.is_finite() {
        return Err(IkError::NonFinite);
    }
    let r = geom.straight_distance();
    let l = marker - geom.mcp;
    let dist = l.length();
    if !(r > 0.0) || dist < 1e-9 * r.max(1.0) {
        return Err(IkError::ImpossibleGeometry);
    }
    let mut flags = LongFingerFlags::default();

    // Step 2: bending plane through l and u, e1 oriented distally.
    let along_up = l.dot(geom.up);
    let perp = l - geom.up * along_up;
    let perp_len = perp.length();
    let e1 = if perp_len > 5e-3 * dist {
        let mut e1 = perp / perp_len;
        if e1.dot(geom.neutral) < 0.0 {
            e1 = -e1;
        }
        if perp_len < PLANE_BLEND_MM {
            let last = state.last_forward.unwrap_or(geom.neutral);
            let blended = e1 * perp_len + last * (PLANE_BLEND_MM - perp_len);
            let blended = blended - geom.up * blended.dot(geom.up);
            if blended.length() > 1e-9 {
                e1 = blended.normalize();
                flags.plane_blended = true;
            }
        }
        state.last_forward = Some(e1);
        e1
    } else {
        flags.plane_kept = true;
        state.last_forward.unwrap_or(geom.neutral)
    };

    // Step 1: relative distance.
    let mut d = dist / r;
    if d >= 1.0 {
        flags.beyond_straight = d > 1.0;
        d = 1.0;
    }

    // Steps 3–4: coupling and the 1-D root for α.
    let k = ChainConstants::new(geom);
    if let Some(law) = coupling.onset_law() {
        return Ok(inverse_onset(geom, &k, &law, l, e1, along_up, d, r, flags, state));
    }
    let q = coupling.pip_per_dip(d);
    let alpha_hi = PI / (1.0 + q);
    let r_sq = r * r;
    let target_sq = (d * r) * (d * r);
    // At the fold α + β = π, so cos(α + β) = −1 and cos β = −cos α: one cosine.
    // (Skipped when the target is beyond what any fold could reach, cos ≤ 1.)
    let fold_bound = k.s0 - k.k13 + (k.k23 - k.k12).abs();
    let fold_sq = if target_sq > fold_bound { f64::NEG_INFINITY } else { k.s0 - k.k13 + (k.k23 - k.k12) * alpha_hi.cos() };
    let root = if d >= 1.0 {
        DipRoot { alpha: 0.0, dip_sc: (0.0, 1.0), pip_sc: (0.0, 1.0) }
    } else if target_sq <= fold_sq {
        flags.beyond_fold = true;
        DipRoot::at(alpha_hi, q)
    } else {
        solve_dip(&k, q, target_sq, alpha_hi, r_sq, state.last_dip)
    };
    let alpha = root.alpha;
    let beta = q * alpha;
    state.last_dip = Some(alpha);

    // Step 5: MCP flexion from the marker's direction in the plane.
    // γ = θ_marker − θ_chain, the angle from the chain's in-plane direction (at γ = 0) to the
    // marker's: its sine and cosine come from the two vectors directly (one atan2 for the angle,
    // no sin_cos for the pose), wrapped to (−π, π] by atan2.
    let ((sb, cb), (sa, ca)) = (root.pip_sc, root.dip_sc);
    let (sab, cab) = sum_sin_cos((sa, ca), (sb, cb));
    let (mx, my) = (l.dot(e1), -along_up);
    let (cx, cy) = (k.l1 + k.l2 * cb + k.l3 * cab, k.l2 * sb + k.l3 * sab);
    let (sin_g, cos_g) = (my * cx - mx * cy, mx * cx + my * cy);
    let norm = (sin_g * sin_g + cos_g * cos_g).sqrt();
    let gamma_sc = if norm > 0.0 { (sin_g / norm, cos_g / norm) } else { (0.0, 1.0) };
    let gamma = sin_g.atan2(cos_g);
    let abduction = e1.dot(geom.thumbward).atan2(e1.dot(geom.neutral));

    let angles = LongFingerAngles { mcp_flexion: gamma, mcp_abduction: abduction, pip: beta, dip: alpha };
    let pose = pose_from_trig_all(geom, e1, &angles, gamma_sc, (sb, cb), (sab, cab));

    let df = -k.k12 * q * sb - k.k23 * sa - k.k13 * (1.0 + q) * sab;
    // dD/dα = f'/(2D); sensitivity = 1/|dD/dα| (degrees per mm), capped where the slope vanishes.
    let slope = (df / (2.0 * (d * r).max(1e-9))).abs();
    let dip_sensitivity_deg_per_mm = if slope > 1e-6 { (1.0 / slope).to_degrees() } else { 1e6 };
    Ok(LongFingerSolution { pose, flags, relative_distance: d, dip_sensitivity_deg_per_mm })
}

/// Steps 3–6 of [`inverse`] under an onset law: the PIP β solved in the chain (the DIP its law of
/// β), then the MCP flexion as for a q(d) law.
#[allow(clippy::too_many_arguments)]
fn inverse_onset(
    geom: &LongFingerGeometry,
    k: &ChainConstants,
    law: &OnsetLaw,
    l: DVec3,
    e1: DVec3,
    along_up: f64,
    d: f64,
    r: f64,
    mut flags: LongFingerFlags,
    state: &mut LongFingerIkSeed,
) -> LongFingerSolution {
    let beta_hi = law.fold_pip();
    let target_sq = (d * r) * (d * r);
    let (fold_sq, ..) = onset_chain(k, law, beta_hi);
    let (beta, alpha, (sa, ca), (sb, cb)) = if d >= 1.0 {
        (0.0, 0.0, (0.0, 1.0), (0.0, 1.0))
    } else if target_sq <= fold_sq {
        flags.beyond_fold = true;
        let (_, _, dip_sc, pip_sc) = onset_chain(k, law, beta_hi);
        (beta_hi, law.dip(beta_hi), dip_sc, pip_sc)
    } else {
        solve_onset(k, law, target_sq, beta_hi)
    };
    state.last_dip = Some(alpha);
    let (sab, cab) = sum_sin_cos((sa, ca), (sb, cb));
    let (mx, my) = (l.dot(e1), -along_up);
    let (cx, cy) = (k.l1 + k.l2 * cb + k.l3 * cab, k.l2 * sb + k.l3 * sab);
    let (sin_g, cos_g) = (my * cx - mx * cy, mx * cx + my * cy);
    let norm = (sin_g * sin_g + cos_g * cos_g).sqrt();
    let gamma_sc = if norm > 0.0 { (sin_g / norm, cos_g / norm) } else { (0.0, 1.0) };
    let gamma = sin_g.atan2(cos_g);
    let abduction = e1.dot(geom.thumbward).atan2(e1.dot(geom.neutral));
    let angles = LongFingerAngles { mcp_flexion: gamma, mcp_abduction: abduction, pip: beta, dip: alpha };
    let pose = pose_from_trig_all(geom, e1, &angles, gamma_sc, (sb, cb), (sab, cab));
    // dD/dα = (dD/dβ)/(dα/dβ); below the onset (and at the limit) the DIP does not move with the
    // marker: 0 degrees per mm.
    let (_, df, ..) = onset_chain(k, law, beta);
    let slope = law.slope(beta);
    let dd_dbeta = (df / (2.0 * (d * r).max(1e-9))).abs();
    let dip_sensitivity_deg_per_mm = if slope == 0.0 { 0.0 } else if dd_dbeta > 1e-6 * slope { (slope / dd_dbeta).to_degrees() } else { 1e6 };
    LongFingerSolution { pose, flags, relative_distance: d, dip_sensitivity_deg_per_mm }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigid::wrap_angle;
    use crate::coupling::{ConstantRatio, Coupling};
    use proptest::prelude::*;

    fn geometry(len: f64, abd_tilt: f64) -> LongFingerGeometry {
        let up = DVec3::new(0.05, -0.02, 1.0).normalize();
        let neutral = DVec3::new(1.0, abd_tilt, 0.0);
        LongFingerGeometry::new(DVec3::new(-3.0, 20.0, 1.5), up, neutral, 1.0, fibonacci_lengths(len), 6.0)
    }

    #[test]
    fn straight_finger_by_hand() {
        let g = LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, 1.0, [40.0, 25.0, 15.0], 6.0);
        let p = forward(&g, &LongFingerAngles::default());
        assert!((p.pip - DVec3::new(40.0, 0.0, 0.0)).length() < 1e-12);
        assert!((p.marker - DVec3::new(86.0, 0.0, 0.0)).length() < 1e-12);
        // A 90° MCP flexion points the whole straight finger down (−z, toward the palm).
        let p = forward(&g, &LongFingerAngles { mcp_flexion: PI / 2.0, ..Default::default() });
        assert!((p.tip - DVec3::new(0.0, 0.0, -80.0)).length() < 1e-12);
        // Positive abduction of a right hand turns toward +y (the thumb).
        let p = forward(&g, &LongFingerAngles { mcp_abduction: 0.1, ..Default::default() });
        assert!(p.tip.y > 0.0);
        // PIP 90° with MCP 0: the middle and outer phalanx hang down from the PIP.
        let p = forward(&g, &LongFingerAngles { pip: PI / 2.0, ..Default::default() });
        assert!((p.dip - DVec3::new(40.0, 0.0, -25.0)).length() < 1e-12);
        assert!((p.outer_palmar - DVec3::new(-1.0, 0.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn fold_distance_by_hand() {
        // q = 1: folded at DIP = PIP = 90°: the middle phalanx hangs down 25 mm from the PIP at
        // 40 mm, the outer phalanx plus tip offset (21 mm) points back: marker at (19, −25).
        let g = LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, 1.0, [40.0, 25.0, 15.0], 6.0);
        let d = fold_distance(&g, &Coupling::Constant { ratio: 1.0 });
        assert!((d - (19.0f64 * 19.0 + 25.0 * 25.0).sqrt()).abs() < 1e-9, "{d}");
        // The inverse agrees: just outside it solves, just inside it is at the fold limit.
        let c = Coupling::Constant { ratio: 1.0 };
        let dir = DVec3::new(1.0, 0.0, -1.0).normalize();
        let outside = inverse(&g, &c, dir * (d + 0.5), &mut LongFingerIkSeed::default()).unwrap();
        let inside = inverse(&g, &c, dir * (d - 0.5), &mut LongFingerIkSeed::default()).unwrap();
        assert!(!outside.flags.beyond_fold && inside.flags.beyond_fold);
    }

    #[test]
    fn left_hand_abduction_turns_the_other_way() {
        let g = LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, -1.0, [40.0, 25.0, 15.0], 6.0);
        let p = forward(&g, &LongFingerAngles { mcp_abduction: 0.1, ..Default::default() });
        assert!(p.tip.y < 0.0);
    }

    #[test]
    fn inverse_of_a_straight_marker_is_straight() {
        let g = geometry(80.0, 0.0);
        let m = g.mcp + g.neutral * g.straight_distance();
        let s = inverse(&g, &Coupling::Paper, m, &mut LongFingerIkSeed::default()).unwrap();
        // d = 1 − ε in floating point: the ill-conditioned end, so angles only to ~1e-6.
        assert!(s.pose.angles.dip.abs() < 1e-6 && s.pose.angles.pip.abs() < 1e-6);
        assert!(s.pose.angles.mcp_flexion.abs() < 1e-6);
        assert!((s.pose.tip - (g.mcp + g.neutral * 80.0)).length() < 1e-6);
        // Farther than reachable: clamped to straight, pointing at the marker.
        let far = g.mcp + (g.neutral - g.up * 0.2).normalize() * (g.straight_distance() + 5.0);
        let s = inverse(&g, &Coupling::Paper, far, &mut LongFingerIkSeed::default()).unwrap();
        assert!(s.flags.beyond_straight);
        assert!((s.pose.angles.mcp_flexion - 0.2f64.atan()).abs() < 1e-12);
    }

    #[test]
    fn degenerate_inputs_give_errors_not_panics() {
        let g = geometry(80.0, 0.0);
        let mut st = LongFingerIkSeed::default();
        assert_eq!(inverse(&g, &Coupling::Paper, DVec3::new(f64::NAN, 0.0, 0.0), &mut st), Err(IkError::NonFinite));
        assert_eq!(inverse(&g, &Coupling::Paper, g.mcp, &mut st), Err(IkError::ImpossibleGeometry));
        // Marker too close to fold: solved at the fold limit, flagged.
        let s = inverse(&g, &Coupling::Paper, g.mcp + g.neutral * 5.0, &mut st).unwrap();
        assert!(s.flags.beyond_fold);
        assert!(s.pose.tip.is_finite());
    }

    #[test]
    fn plane_kept_when_marker_on_the_up_axis() {
        let g = geometry(80.0, 0.1);
        let mut st = LongFingerIkSeed::default();
        let truth = forward(&g, &LongFingerAngles { mcp_flexion: 1.2, mcp_abduction: 0.15, pip: 0.8, dip: 0.4 });
        inverse(&g, &Coupling::Paper, truth.marker, &mut st).unwrap();
        let kept = st.last_forward.unwrap();
        let below = g.mcp - g.up * 50.0;
        let s = inverse(&g, &Coupling::Paper, below, &mut st).unwrap();
        assert!(s.flags.plane_kept);
        assert!((s.pose.forward - kept).length() < 1e-15);
    }

    #[test]
    fn sensitivity_grows_toward_a_straight_finger() {
        let g = geometry(80.0, 0.0);
        let mut st = LongFingerIkSeed::default();
        let bent = forward(&g, &LongFingerAngles { dip: 0.6, pip: coupled_pip(&g, &Coupling::Paper, 0.6), ..Default::default() });
        let near = forward(&g, &LongFingerAngles { dip: 0.05, pip: coupled_pip(&g, &Coupling::Paper, 0.05), ..Default::default() });
        let s_bent = inverse(&g, &Coupling::Paper, bent.marker, &mut st).unwrap().dip_sensitivity_deg_per_mm;
        let s_near = inverse(&g, &Coupling::Paper, near.marker, &mut st).unwrap().dip_sensitivity_deg_per_mm;
        assert!(s_near > 3.0 * s_bent, "{s_near} vs {s_bent}");
    }

    fn round_trip(g: &LongFingerGeometry, coupling: &impl CouplingLaw, flex: f64, abd: f64, dip: f64) {
        let pip = coupled_pip(g, coupling, dip);
        let truth = forward(g, &LongFingerAngles { mcp_flexion: flex, mcp_abduction: abd, pip, dip });
        // As in continuous tracking, the last good plane is known (it is kept when the marker lies
        // on the up axis through the MCP, where the plane is undefined).
        let mut st = LongFingerIkSeed { last_forward: Some(truth.forward), ..Default::default() };
        let s = inverse(g, coupling, truth.marker, &mut st).unwrap();
        for (a, b, name) in [
            (s.pose.pip, truth.pip, "pip"),
            (s.pose.dip, truth.dip, "dip"),
            (s.pose.tip, truth.tip, "tip"),
            (s.pose.marker, truth.marker, "marker"),
        ] {
            assert!((a - b).length() < 1e-6, "{name}: {a} vs {b} (flex {flex}, abd {abd}, dip {dip})");
        }
        assert!((s.pose.angles.dip - dip).abs() < 1e-7);
        assert!((s.pose.angles.pip - pip).abs() < 1e-7);
        assert!((wrap_angle(s.pose.angles.mcp_flexion - flex)).abs() < 1e-7);
        assert!((s.pose.angles.mcp_abduction - abd).abs() < 1e-9);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// forward ∘ inverse = identity over the ranges of motion (hand-facts.md: MCP −45…90°, PIP 0…100°,
        /// DIP 0…80°, abduction ±20°), hyperextension and fists whose tips pass behind the MCP included.
        #[test]
        fn inverse_recovers_model_conforming_poses(
            len in 55.0f64..100.0,
            tilt in -0.2f64..0.2,
            flex_deg in -45.0f64..100.0,
            abd_deg in -20.0f64..20.0,
            dip_deg in 0.0f64..75.0,
        ) {
            let g = geometry(len, tilt);
            let pip = coupled_pip(&g, &Coupling::Paper, dip_deg.to_radians());
            prop_assume!(pip.to_degrees() <= 110.0);
            round_trip(&g, &Coupling::Paper, flex_deg.to_radians(), abd_deg.to_radians(), dip_deg.to_radians());
        }

        #[test]
        fn inverse_recovers_constant_ratio_poses(
            flex_deg in -30.0f64..90.0,
            dip_deg in 0.0f64..60.0,
        ) {
            let g = geometry(75.0, 0.05);
            round_trip(&g, &ConstantRatio(1.5), flex_deg.to_radians(), 0.1, dip_deg.to_radians());
        }
    }

    #[test]
    fn fist_with_the_tip_behind_the_mcp() {
        let g = geometry(80.0, 0.0);
        let dip = 70f64.to_radians();
        let pip = coupled_pip(&g, &Coupling::Paper, dip);
        let truth = forward(&g, &LongFingerAngles { mcp_flexion: 90f64.to_radians(), mcp_abduction: 0.0, pip, dip });
        assert!((truth.marker - g.mcp).dot(g.neutral) < 0.0, "the tip must be behind the MCP in this pose");
        round_trip(&g, &Coupling::Paper, 90f64.to_radians(), 0.05, dip);
    }

    #[test]
    fn an_onset_law_is_inverted_exactly() {
        // A finger posed by forward kinematics with DIP = 0.6·max(0, PIP − 20°), at most 70°:
        // the inverse gives back the PIP, the DIP and the MCP flexion, below the onset (DIP 0
        // while the PIP bends) and on the slope.
        let g = geometry(88.0, 0.0);
        let c = Coupling::Onset { ratio: 0.6, onset_deg: 20.0, limit_deg: Some(70.0) };
        assert!(c.validate().is_ok());
        let law = c.onset_law().unwrap();
        for (flex, pip) in [(10.0, 12.0), (-5.0, 35.0), (30.0, 80.0), (0.0, 110.0)] {
            let (flex, pip) = (f64::to_radians(flex), f64::to_radians(pip));
            let truth = forward(&g, &LongFingerAngles { mcp_flexion: flex, mcp_abduction: 0.0, pip, dip: law.dip(pip) });
            let mut st = LongFingerIkSeed::default();
            let s = inverse(&g, &c, truth.marker, &mut st).unwrap();
            let a = s.pose.angles;
            assert!((a.pip - pip).abs() < 1e-9 && (a.dip - law.dip(pip)).abs() < 1e-9 && (a.mcp_flexion - flex).abs() < 1e-9, "{a:?} vs pip {pip}");
            assert!((s.pose.marker - truth.marker).length() < 1e-8);
        }
        assert_eq!(coupled_pip(&g, &c, 30f64.to_radians()), 20f64.to_radians() + 30f64.to_radians() / 0.6);
        // The fold: PIP + DIP = π at PIP = (180° + 0.6·20°)/1.6 = 120° (DIP 60°, below its limit).
        assert!((law.fold_pip() - 120f64.to_radians()).abs() < 1e-12, "{}", law.fold_pip().to_degrees());
        let folded = forward(&g, &LongFingerAngles { mcp_flexion: 0.0, mcp_abduction: 0.0, pip: law.fold_pip(), dip: law.dip(law.fold_pip()) });
        assert!((fold_distance(&g, &c) - (folded.marker - g.mcp).length()).abs() < 1e-9);
    }

    #[test]
    fn coupled_pip_satisfies_the_law() {
        let g = geometry(80.0, 0.0);
        for dip_deg in [1.0, 10.0, 30.0, 60.0] {
            let dip = f64::to_radians(dip_deg);
            let pip = coupled_pip(&g, &Coupling::Paper, dip);
            let p = forward(&g, &LongFingerAngles { pip, dip, ..Default::default() });
            let d = (p.marker - g.mcp).length() / g.straight_distance();
            assert!((pip - Coupling::Paper.pip_per_dip(d) * dip).abs() < 1e-12);
        }
    }
}
