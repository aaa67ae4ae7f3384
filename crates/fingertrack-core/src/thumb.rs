//! Forward and inverse kinematics of the thumb: docs/method.md, "Thumb inverse kinematics", after the
//! paper's section 2.2.2.
//!
//! The thumb is a planar chain CMC → MCP → IP → tip with the metacarpal, proximal and distal
//! bones. Two markers: T1 on the tip (on the outer axis, `tip_offset` ahead of the finger end) and
//! T2 on the nail (`along` mm from the IP along the outer axis, `above` mm above it on the nail
//! side, in the bending plane). With the plane normal n oriented so that the nail side of the outer
//! phalanx is `v = n × a` (a = outer axis), flexion turns a bone toward −v, i.e. about −n.

use crate::long_finger::IkError;
use crate::rigid::rotate_about;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The calibrated geometry of a thumb (hand coordinates, mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThumbGeometry {
    /// Base joint (CMC) centre.
    pub cmc: DVec3,
    /// Metacarpal, proximal, distal lengths (the distal to the finger end).
    pub lengths: [f64; 3],
    /// Tip marker centre ahead of the finger end along the outer axis.
    pub tip_offset: f64,
    /// Nail marker: along the outer axis from the IP, above the axis on the nail side.
    pub nail: [f64; 2],
    /// Unit bending-plane normal used until a frame defines the plane (the calibrated plane). With
    /// a twist: the straight thumb's plane (through CMC and both markers), the IP hinge's axis at rest.
    pub plane_normal: DVec3,
    /// Twist (radians) of the IP hinge against the MCP hinge about the proximal phalanx: the IP
    /// hinge is the MCP hinge turned by this about the proximal direction (MCP → IP), right-hand
    /// rule. 0 is the paper's planar thumb (and the value of every profile that does not measure it).
    #[serde(default)]
    pub ip_twist: f64,
}

impl ThumbGeometry {
    /// The angle between T1 − T2 and the outer axis, on the nail side: atan(above / (distal + tip_offset − along)).
    pub fn nail_angle(&self) -> f64 {
        self.nail[1].atan2(self.lengths[2] + self.tip_offset - self.nail[0])
    }

    /// Distance between the two markers implied by the geometry.
    pub fn marker_separation(&self) -> f64 {
        (self.lengths[2] + self.tip_offset - self.nail[0]).hypot(self.nail[1])
    }

    /// Distal length implied by a measured marker separation: √(s² − above²) + along − tip_offset.
    pub fn distal_from_separation(separation: f64, tip_offset: f64, nail: [f64; 2]) -> Option<f64> {
        let sq = separation * separation - nail[1] * nail[1];
        if !(sq > 0.0) {
            return None;
        }
        Some(sq.sqrt() + nail[0] - tip_offset)
    }

    /// CMC-to-tip-marker distance of the straight thumb.
    pub fn straight_distance(&self) -> f64 {
        self.lengths.iter().sum::<f64>() + self.tip_offset
    }
}

/// The angles of a planar thumb (with the plane and metacarpal direction they are measured in), for
/// forward kinematics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbAngles {
    /// Unit bending-plane normal (orientation: nail side = n × outer axis).
    pub plane_normal: DVec3,
    /// Unit direction of the metacarpal (CMC → MCP), in the plane.
    pub metacarpal_direction: DVec3,
    /// MCP flexion (radians, positive toward the palm).
    pub mcp: f64,
    /// IP flexion (radians).
    pub ip: f64,
}

/// Everything known about the thumb in one frame (hand coordinates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThumbPose {
    pub cmc: DVec3,
    pub mcp: DVec3,
    pub ip: DVec3,
    /// The finger end.
    pub tip: DVec3,
    pub tip_marker: DVec3,
    pub nail_marker: DVec3,
    /// Unit outer (distal phalanx) axis, IP toward tip.
    pub outer_direction: DVec3,
    /// Unit nail-side normal of the outer phalanx (v = n × a).
    pub nail_direction: DVec3,
    /// Unit axis of the IP hinge (n with v = n × a): the bending plane's normal of a planar thumb.
    pub plane_normal: DVec3,
    /// MCP and IP flexion, radians.
    pub mcp_angle: f64,
    pub ip_angle: f64,
}

/// What the thumb inverse kinematics had to assume.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ThumbFlags {
    /// CMC and the two markers were (nearly) collinear: the last good plane was kept.
    pub plane_kept: bool,
    /// |IP − CMC| exceeded metacarpal + proximal: the thumb was solved straight.
    pub beyond_straight: bool,
    /// |IP − CMC| was shorter than the links allow: solved at the fold limit.
    pub beyond_fold: bool,
    /// The sign-continuous plane gave an impossible thumb and its mirror image a plausible one,
    /// which was taken (the plane normal's sign changed this frame).
    pub mirrored: bool,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThumbSolution {
    pub pose: ThumbPose,
    pub flags: ThumbFlags,
    /// Measured marker separation minus the calibrated one (mm): a large value means a wrong marker.
    pub separation_error: f64,
    /// How far (mm) the IP from the markers lay beyond the links' reach (0 within it).
    pub reach_excess: f64,
}

/// The inverse kinematics' memory of the thumb, carried from frame to frame as the seed of the next
/// solve: the last good plane normal (sign-continuous). Not the output's `FingerState`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThumbIkSeed {
    pub last_normal: Option<DVec3>,
}

/// Signed flexion from bone direction `from` to `to`, about −n (positive toward the palm).
#[inline]
fn flexion(from: DVec3, to: DVec3, n: DVec3) -> f64 {
    (-n).dot(from.cross(to)).atan2(from.dot(to))
}

/// Forward kinematics: joints and markers from a configuration. `cfg.plane_normal` is the straight
/// thumb's plane; with a twist the MCP hinge is that normal turned back about the metacarpal by it
/// and the IP hinge the MCP hinge turned about the proximal phalanx by it (module docs).
pub fn forward(geom: &ThumbGeometry, cfg: &ThumbAngles) -> ThumbPose {
    let n = cfg.plane_normal.normalize();
    let m = (cfg.metacarpal_direction - n * n.dot(cfg.metacarpal_direction)).normalize();
    let [lmc, lpp, _] = geom.lengths;
    let t = geom.ip_twist;
    let n1 = if t == 0.0 { n } else { rotate_about(n, m, -t) };
    let mcp = geom.cmc + m * lmc;
    let p = rotate_about(m, -n1, cfg.mcp);
    let ip = mcp + p * lpp;
    let n2 = if t == 0.0 { n1 } else { rotate_about(n1, p, t) };
    let a = rotate_about(p, -n2, cfg.ip);
    ThumbPose::from_chain(geom, mcp, ip, a, n2, cfg.mcp, cfg.ip)
}

impl ThumbPose {
    /// The pose of a thumb chain whose CMC is `geom.cmc`: MCP and IP joints, unit outer axis `a`
    /// (IP → tip) and the IP hinge's unit axis `ip_hinge` (⊥ a); the finger end `distal` ahead of
    /// the IP, the tip marker `tip_offset` beyond it, the nail marker at the geometry's nail
    /// offsets on the nail side v = ip_hinge × a. Every thumb chain (planar, twisted, the
    /// simulator's own anatomy) ends in this one assembly.
    #[inline(always)]
    pub fn from_chain(geom: &ThumbGeometry, mcp: DVec3, ip: DVec3, a: DVec3, ip_hinge: DVec3, mcp_angle: f64, ip_angle: f64) -> ThumbPose {
        let v = ip_hinge.cross(a);
        let tip = ip + a * geom.lengths[2];
        ThumbPose {
            cmc: geom.cmc,
            mcp,
            ip,
            tip,
            tip_marker: tip + a * geom.tip_offset,
            nail_marker: ip + a * geom.nail[0] + v * geom.nail[1],
            outer_direction: a,
            nail_direction: v,
            plane_normal: ip_hinge,
            mcp_angle,
            ip_angle,
        }
    }
}

/// The IP joint from the two thumb markers alone (docs/method.md thumb steps 1–2, which do not use the
/// metacarpal and proximal lengths): the bending plane through CMC, tip and nail marker, the outer
/// axis at the nail angle from T1 − T2 in it, and the IP `distal + tip_offset` behind the tip
/// marker. `None` for non-finite markers, coincident markers or markers in line with the CMC.
pub fn ip_from_markers(geom: &ThumbGeometry, tip_marker: DVec3, nail_marker: DVec3) -> Option<DVec3> {
    if !tip_marker.is_finite() || !nail_marker.is_finite() {
        return None;
    }
    let (c1, c2) = (tip_marker - geom.cmc, nail_marker - geom.cmc);
    let cross = c1.cross(c2);
    if !(cross.length() > 0.02 * c1.length() * c2.length()) {
        return None;
    }
    let mut n = cross.normalize();
    if n.dot(geom.plane_normal) < 0.0 {
        n = -n;
    }
    let w = tip_marker - nail_marker;
    let w_hat = (w - n * n.dot(w)).try_normalize()?;
    let a = rotate_about(w_hat, n, geom.nail_angle());
    Some(tip_marker - a * (geom.lengths[2] + geom.tip_offset))
}

/// The thumb's range of motion (degrees) for [`range_violation_deg`]: hand-facts.md's MCP −10…60°
/// and IP −20…90°, each with 5° of slack for noise and hands beyond the published means.
pub const MCP_RANGE_DEG: (f64, f64) = (-15.0, 70.0);
pub const IP_RANGE_DEG: (f64, f64) = (-25.0, 95.0);

/// How far a solution's bending plane may be less plausible (degrees outside the range of motion
/// plus mm beyond the links' reach) than its mirror image before the mirror image is taken instead
/// of the sign-continuous plane. 10 was chosen, not measured against other values (docs/method.md
/// "Constants").
pub const MIRROR_MARGIN: f64 = 10.0;

/// How far (degrees) MCP and IP flexion fall outside the thumb's range of motion
/// ([`MCP_RANGE_DEG`], [`IP_RANGE_DEG`]), summed; 0 inside it.
pub fn range_violation_deg(mcp_deg: f64, ip_deg: f64) -> f64 {
    let outside = |v: f64, (lo, hi): (f64, f64)| (lo - v).max(0.0) + (v - hi).max(0.0);
    outside(mcp_deg, MCP_RANGE_DEG) + outside(ip_deg, IP_RANGE_DEG)
}

/// How implausible a solution is: its joint angles' distance outside the range of motion
/// (degrees) plus how far (mm) its IP lay beyond the links' reach (straight or fold limit).
pub fn implausibility(s: &ThumbSolution) -> f64 {
    range_violation_deg(s.pose.mcp_angle.to_degrees(), s.pose.ip_angle.to_degrees()) + s.reach_excess
}

/// Inverse kinematics from the two thumb markers (docs/method.md thumb steps 1–3).
///
/// The plane through CMC, T1 and T2 fixes the normal only up to its sign, and the sign decides on
/// which side of T1 − T2 the outer axis (and so the IP) lies: the two signs give mirror-image
/// thumbs. The sign is kept continuous with the last frame's ([`ThumbIkSeed`]; the calibrated
/// plane at first), except when that thumb is anatomically impossible (joint angles outside the
/// range of motion, the IP out of the links' reach: [`implausibility`]) and its mirror image is
/// plausible by [`MIRROR_MARGIN`] more: then the mirror image is taken
/// ([`ThumbFlags::mirrored`]). Without this a single bad frame (a marker predicted across a
/// collinear CMC–T1–T2 in a fast pinch) could latch the wrong sign for good.
pub fn inverse(geom: &ThumbGeometry, tip_marker: DVec3, nail_marker: DVec3, state: &mut ThumbIkSeed) -> Result<ThumbSolution, IkError> {
    solve(geom, tip_marker, nail_marker, state, true)
}

/// [`inverse`] with the plane normal's sign from continuity alone (docs/method.md's rule before the
/// mirror check): for judging a labelling of the two markers, where a swapped labelling must not
/// be rescued by its mirror image.
pub fn inverse_sign_continuous(geom: &ThumbGeometry, tip_marker: DVec3, nail_marker: DVec3, state: &mut ThumbIkSeed) -> Result<ThumbSolution, IkError> {
    solve(geom, tip_marker, nail_marker, state, false)
}

#[inline(always)]
fn solve(geom: &ThumbGeometry, tip_marker: DVec3, nail_marker: DVec3, state: &mut ThumbIkSeed, mirror: bool) -> Result<ThumbSolution, IkError> {
    if !tip_marker.is_finite() || !nail_marker.is_finite() {
        return Err(IkError::NonFinite);
    }
    if (tip_marker - nail_marker).length() < 1e-6 {
        return Err(IkError::ImpossibleGeometry);
    }
    // Step 1: the plane through CMC, T1 and T2, its normal's sign continuous.
    let reference = state.last_normal.unwrap_or(geom.plane_normal);
    let c1 = tip_marker - geom.cmc;
    let c2 = nail_marker - geom.cmc;
    let cross = c1.cross(c2);
    let denom = c1.length() * c2.length();
    let (n, plane_kept) = if denom > 0.0 && cross.length() > 0.02 * denom {
        let n = cross.normalize();
        (if n.dot(reference) < 0.0 { -n } else { n }, false)
    } else {
        (reference, true)
    };
    let mut s = solve_in_plane(geom, tip_marker, nail_marker, n)?;
    // Rare: only a thumb outside its range or reach is solved a second time.
    if mirror && (s.reach_excess > 0.0 || !plausible_angles(s.pose.mcp_angle, s.pose.ip_angle)) {
        let own = implausibility(&s);
        if own > MIRROR_MARGIN
            && let Ok(mut m) = mirror_solution(geom, tip_marker, nail_marker, -n)
            && implausibility(&m) + MIRROR_MARGIN < own
        {
            m.flags.mirrored = true;
            s = m;
        }
    }
    s.flags.plane_kept = plane_kept;
    state.last_normal = Some(s.pose.plane_normal);
    Ok(s)
}

/// Whether both flexion angles (radians) lie inside the range of motion.
#[inline(always)]
fn plausible_angles(mcp: f64, ip: f64) -> bool {
    const D: f64 = std::f64::consts::PI / 180.0;
    (MCP_RANGE_DEG.0 * D..=MCP_RANGE_DEG.1 * D).contains(&mcp) && (IP_RANGE_DEG.0 * D..=IP_RANGE_DEG.1 * D).contains(&ip)
}

/// The mirror image's solution, kept out of line (the rare path).
#[inline(never)]
fn mirror_solution(geom: &ThumbGeometry, tip_marker: DVec3, nail_marker: DVec3, n: DVec3) -> Result<ThumbSolution, IkError> {
    solve_in_plane(geom, tip_marker, nail_marker, n)
}

/// Steps 2–3 for a given oriented plane normal `n` (unit); with a twist, then
/// [`twisted_refinement`] from there.
#[inline(always)]
fn solve_in_plane(geom: &ThumbGeometry, tip_marker: DVec3, nail_marker: DVec3, n: DVec3) -> Result<ThumbSolution, IkError> {
    let w = tip_marker - nail_marker;
    // Step 2: the outer axis a, at the nail angle from T1 − T2, and the IP.
    let wp = w - n * n.dot(w);
    let w_hat = if wp.length() > 1e-9 { wp.normalize() } else { return Err(IkError::ImpossibleGeometry) };
    let (a, ip) = outer_axis(geom, tip_marker, w_hat, n);
    // Step 3: the MCP where the metacarpal and proximal spheres meet in the plane, knuckle side.
    let (mcp, ip, flags, reach_excess) = mcp_in_plane(geom, ip, n)?;
    let m_dir = (mcp - geom.cmc).normalize();
    let p_dir = (ip - mcp).normalize();
    let planar = ThumbSolution {
        pose: ThumbPose {
            cmc: geom.cmc,
            mcp,
            ip,
            tip: ip + a * geom.lengths[2],
            tip_marker,
            nail_marker,
            outer_direction: a,
            nail_direction: n.cross(a),
            plane_normal: n,
            mcp_angle: flexion(m_dir, p_dir, n),
            ip_angle: flexion(p_dir, a, n),
        },
        flags,
        separation_error: w.length() - geom.marker_separation(),
        reach_excess,
    };
    if geom.ip_twist == 0.0 { Ok(planar) } else { Ok(twisted_refinement(geom, planar, w_hat)) }
}

/// The outer axis at the nail angle from `w_hat` (unit, ⊥ `n`) about `n`, and the IP
/// `distal + tip_offset` behind the tip marker.
#[inline(always)]
fn outer_axis(geom: &ThumbGeometry, tip_marker: DVec3, w_hat: DVec3, n: DVec3) -> (DVec3, DVec3) {
    // Rotated by the nail angle about n (w_hat ⊥ n): cos·w + sin·(n × w), the sine and cosine
    // straight from the nail offsets.
    let ld = geom.lengths[2];
    let (along_axis, above) = (ld + geom.tip_offset - geom.nail[0], geom.nail[1]);
    let hyp = (along_axis * along_axis + above * above).sqrt();
    let a = if hyp > 0.0 { w_hat * (along_axis / hyp) + n.cross(w_hat) * (above / hyp) } else { w_hat };
    (a, tip_marker - a * (ld + geom.tip_offset))
}

/// The MCP where the metacarpal and proximal spheres meet in the plane through the CMC with normal
/// `n` (unit), on the knuckle side of the chord CMC → IP; at the straight or fold limit the IP moved
/// to where the proximal link ends. (MCP, IP, flags, reach excess).
#[inline(always)]
fn mcp_in_plane(geom: &ThumbGeometry, ip: DVec3, n: DVec3) -> Result<(DVec3, DVec3, ThumbFlags, f64), IkError> {
    let [lmc, lpp, _] = geom.lengths;
    let mut flags = ThumbFlags::default();
    let chord = ip - geom.cmc;
    let chord_in = chord - n * n.dot(chord);
    let dist = chord_in.length();
    if dist < 1e-9 {
        return Err(IkError::ImpossibleGeometry);
    }
    let c_hat = chord_in / dist;
    let dorsal = n.cross(c_hat);
    let mut reach_excess = 0.0;
    let mcp = if dist >= lmc + lpp {
        flags.beyond_straight = dist > lmc + lpp;
        reach_excess = dist - (lmc + lpp);
        geom.cmc + c_hat * lmc
    } else if dist <= (lmc - lpp).abs() {
        flags.beyond_fold = true;
        reach_excess = (lmc - lpp).abs() - dist;
        geom.cmc + dorsal * lmc
    } else {
        let x = (dist * dist + lmc * lmc - lpp * lpp) / (2.0 * dist);
        let h = (lmc * lmc - x * x).max(0.0).sqrt();
        geom.cmc + c_hat * x + dorsal * h
    };
    // At the limits the measured IP is out of the links' reach: keep the link lengths (the
    // chain stays rebuildable from its angles) and put the IP where the proximal link ends.
    let ip = if flags.beyond_straight || flags.beyond_fold { mcp + (ip - mcp).normalize_or(c_hat) * lpp } else { ip };
    Ok((mcp, ip, flags, reach_excess))
}

/// Largest number of chain evaluations of [`twisted_refinement`]; it stops earlier once a step
/// turns the IP hinge by less than [`TWIST_TOLERANCE`] (radians).
pub const TWIST_ROUNDS: usize = 6;
pub const TWIST_TOLERANCE: f64 = 1e-9;

/// The MCP of a thumb whose IP and IP hinge `n2` (unit) are known: on the proximal link's sphere
/// about the IP and in the IP hinge's plane through the IP (the proximal phalanx ⊥ n₂), on the
/// metacarpal's sphere about the CMC (which lies `h` off that plane), knuckle side; at the
/// straight or fold limit as [`mcp_in_plane`]. (MCP, IP, flags, reach excess).
#[inline(always)]
fn mcp_off_plane(geom: &ThumbGeometry, ip: DVec3, n2: DVec3) -> Option<(DVec3, DVec3, ThumbFlags, f64)> {
    let [lmc, lpp, _] = geom.lengths;
    let h = n2.dot(geom.cmc - ip);
    let rho_sq = lmc * lmc - h * h;
    if !(rho_sq > 0.0) {
        return None;
    }
    let rho = rho_sq.sqrt();
    let foot = geom.cmc - n2 * h;
    let chord = ip - foot;
    let dist = chord.length();
    if dist < 1e-9 {
        return None;
    }
    let c_hat = chord / dist;
    let dorsal = n2.cross(c_hat);
    let mut flags = ThumbFlags::default();
    let mut reach_excess = 0.0;
    let mcp = if dist >= rho + lpp {
        flags.beyond_straight = dist > rho + lpp;
        reach_excess = dist - (rho + lpp);
        foot + c_hat * rho
    } else if dist <= (rho - lpp).abs() {
        flags.beyond_fold = true;
        reach_excess = (rho - lpp).abs() - dist;
        foot + dorsal * rho
    } else {
        let x = (dist * dist + rho_sq - lpp * lpp) / (2.0 * dist);
        foot + c_hat * x + dorsal * (rho_sq - x * x).max(0.0).sqrt()
    };
    let ip = if flags.beyond_straight || flags.beyond_fold { mcp + (ip - mcp).normalize_or(c_hat) * lpp } else { ip };
    Some((mcp, ip, flags, reach_excess))
}

/// The twisted thumb from the planar solution. The two markers fix the outer phalanx up to its
/// roll ψ about T1 − T2, i.e. the IP hinge n₂(ψ) (the planar solution's normal turned about
/// T1 − T2 by ψ). For a ψ: the outer axis and IP from n₂ (step 2); the MCP on both links' spheres
/// with the proximal phalanx ⊥ n₂ ([`mcp_off_plane`]); the MCP hinge n₁ = n₂ turned back about
/// the proximal direction p by the twist; and the residual n₁ · (MCP − CMC)/metacarpal, zero when
/// the metacarpal lies in the MCP hinge's plane as it must. Its root in ψ: a Newton step from the
/// planar ψ = 0 with the residual's slope there (the CMC's lever about T1 − T2), then secant steps
/// (at most [`TWIST_ROUNDS`] evaluations in all); MCP flexion is then measured about −n₁, IP
/// flexion about −n₂. Where no root is found (a chain out of reach) the planar solution stays.
#[inline(never)]
fn twisted_refinement(geom: &ThumbGeometry, planar: ThumbSolution, w_hat: DVec3) -> ThumbSolution {
    let (st, ct) = geom.ip_twist.sin_cos();
    let n0 = planar.pose.plane_normal;
    let tip_marker = planar.pose.tip_marker;
    let residual = |n2: DVec3, p: DVec3, mcp: DVec3| -> f64 { (n2 * ct - p.cross(n2) * st).dot((mcp - geom.cmc).normalize()) };
    let chain = |psi: f64| {
        let n2 = rotate_about(n0, w_hat, psi);
        let (a, ip) = outer_axis(geom, tip_marker, w_hat, n2);
        let (mcp, ip, flags, reach_excess) = mcp_off_plane(geom, ip, n2)?;
        Some((n2, a, mcp, ip, flags, reach_excess))
    };
    // ψ = 0 is the planar solution itself.
    let p0 = (planar.pose.ip - planar.pose.mcp).normalize();
    let f0 = residual(n0, p0, planar.pose.mcp);
    // d(residual)/dψ at ψ = 0: turning n₂ about T1 − T2 moves the CMC off the IP hinge's plane by
    // (ŵ × n₂)·(CMC − IP) per radian, the metacarpal's share of it over its length.
    let slope0 = -(w_hat.cross(n0)).dot(geom.cmc - planar.pose.ip) * ct / geom.lengths[0];
    if !(slope0.abs() > 1e-9) || !f0.is_finite() {
        return planar;
    }
    let (mut x0, mut f_prev) = (0.0, f0);
    let mut x = (-f0 / slope0).clamp(-0.5, 0.5);
    let mut last = None;
    for _ in 0..TWIST_ROUNDS {
        let Some(c) = chain(x) else { break };
        let f = residual(c.0, (c.3 - c.2).normalize(), c.2);
        last = Some(c);
        let slope = (f - f_prev) / (x - x0);
        if !(slope.abs() > 1e-12) || !f.is_finite() {
            break;
        }
        let step = (-f / slope).clamp(-0.5, 0.5);
        (x0, f_prev) = (x, f);
        x += step;
        if step.abs() < TWIST_TOLERANCE {
            break;
        }
    }
    let Some((n2, a, mcp, ip, flags, reach_excess)) = last else { return planar };
    let p = (ip - mcp).normalize();
    let m = (mcp - geom.cmc).normalize();
    let n1 = n2 * ct - p.cross(n2) * st;
    let pose = ThumbPose {
        mcp_angle: flexion(m, p, n1),
        ip_angle: flexion(p, a, n2),
        tip_marker,
        nail_marker: planar.pose.nail_marker,
        ..ThumbPose::from_chain(geom, mcp, ip, a, n2, 0.0, 0.0)
    };
    ThumbSolution { pose, flags, reach_excess, ..planar }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn geometry(link: f64, distal: f64) -> ThumbGeometry {
        ThumbGeometry {
            cmc: DVec3::new(-45.0, 25.0, -20.0),
            lengths: [link, link, distal],
            tip_offset: 6.0,
            nail: [10.0, 7.0],
            plane_normal: DVec3::new(0.2, -0.3, 0.9).normalize(),
            ip_twist: 0.0,
        }
    }

    #[test]
    fn straight_thumb_by_hand() {
        let g = ThumbGeometry { cmc: DVec3::ZERO, lengths: [40.0, 40.0, 25.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::Z, ip_twist: 0.0 };
        let cfg = ThumbAngles { plane_normal: DVec3::Z, metacarpal_direction: DVec3::X, mcp: 0.0, ip: 0.0 };
        let p = forward(&g, &cfg);
        assert!((p.ip - DVec3::new(80.0, 0.0, 0.0)).length() < 1e-12);
        assert!((p.tip_marker - DVec3::new(111.0, 0.0, 0.0)).length() < 1e-12);
        // nail side v = n × a = z × x = y
        assert!((p.nail_marker - DVec3::new(90.0, 7.0, 0.0)).length() < 1e-12);
        assert!((g.marker_separation() - (21.0f64).hypot(7.0)).abs() < 1e-12);
        let d = ThumbGeometry::distal_from_separation(g.marker_separation(), 6.0, [10.0, 7.0]).unwrap();
        assert!((d - 25.0).abs() < 1e-12);
        // Flexion turns toward −v (the palm): a 90° IP points the distal bone along −y.
        let p = forward(&g, &ThumbAngles { ip: std::f64::consts::FRAC_PI_2, ..cfg });
        assert!((p.tip - DVec3::new(80.0, -25.0, 0.0)).length() < 1e-12);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// forward ∘ inverse = identity for a planar thumb with equal links (the paper's model),
        /// MCP 0…55°, IP −15…80° (hand-facts.md ranges; MCP hyperextension is outside the knuckle-side rule).
        #[test]
        fn inverse_recovers_planar_equal_link_thumbs(
            link in 30.0f64..50.0,
            distal in 18.0f64..30.0,
            mcp_deg in 0.0f64..55.0,
            ip_deg in -15.0f64..80.0,
            nx in -0.5f64..0.5, ny in -0.5f64..0.5,
            mx in 0.3f64..1.0, my in -0.8f64..0.8,
        ) {
            let g = geometry(link, distal);
            let n = DVec3::new(nx, ny, 1.0).normalize();
            let cfg = ThumbAngles { plane_normal: n, metacarpal_direction: DVec3::new(mx, my, 0.3), mcp: mcp_deg.to_radians(), ip: ip_deg.to_radians() };
            let truth = forward(&g, &cfg);
            // Start from the true plane's neighbourhood, as after calibration.
            let mut st = ThumbIkSeed { last_normal: Some((n + DVec3::new(0.1, 0.0, 0.0)).normalize()) };
            let s = inverse(&g, truth.tip_marker, truth.nail_marker, &mut st).unwrap();
            for (a, b, name) in [(s.pose.mcp, truth.mcp, "mcp"), (s.pose.ip, truth.ip, "ip"), (s.pose.tip, truth.tip, "tip")] {
                prop_assert!((a - b).length() < 1e-6, "{}: {} vs {} ({:?})", name, a, b, s.flags);
            }
            prop_assert!((s.pose.mcp_angle - cfg.mcp).abs() < 1e-6);
            prop_assert!((s.pose.ip_angle - cfg.ip).abs() < 1e-6);
            prop_assert!(s.separation_error.abs() < 1e-9);
            prop_assert!(!s.flags.mirrored && s.reach_excess == 0.0);
        }

        /// Started from the wrong sign of the plane normal (a latched flip), unequal links as on
        /// real thumbs: the result is either the true thumb or, when its mirror image is
        /// anatomically possible too, that mirror image (same plane, opposite normal); never a
        /// thumb more than the margin outside the range of motion, since the true thumb is one of
        /// the two candidates and lies inside it.
        #[test]
        fn a_wrong_plane_sign_never_gives_an_impossible_thumb(
            mc in 38.0f64..50.0, pp in 24.0f64..34.0,
            distal in 20.0f64..28.0,
            mcp_deg in 0.0f64..55.0,
            ip_deg in -10.0f64..80.0,
            nx in -0.5f64..0.5, ny in -0.5f64..0.5,
            mx in 0.3f64..1.0, my in -0.8f64..0.8,
        ) {
            let g = ThumbGeometry { lengths: [mc, pp, distal], ..geometry(40.0, distal) };
            let n = DVec3::new(nx, ny, 1.0).normalize();
            let cfg = ThumbAngles { plane_normal: n, metacarpal_direction: DVec3::new(mx, my, 0.3), mcp: mcp_deg.to_radians(), ip: ip_deg.to_radians() };
            let truth = forward(&g, &cfg);
            let mut st = ThumbIkSeed { last_normal: Some(-n) };
            let s = inverse(&g, truth.tip_marker, truth.nail_marker, &mut st).unwrap();
            let recovered = (s.pose.ip - truth.ip).length() < 1e-6 && (s.pose.mcp - truth.mcp).length() < 1e-6;
            prop_assert!(recovered || s.pose.plane_normal.dot(n) < -0.999, "{:?}", s.flags);
            prop_assert!(implausibility(&s) <= MIRROR_MARGIN, "{} {:?}", implausibility(&s), s.flags);
            prop_assert_eq!(st.last_normal, Some(s.pose.plane_normal));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// forward ∘ inverse = identity for a thumb with a twisted IP hinge (±25°) and unequal
        /// links, MCP 0…55°, IP −15…80°: the joints to 1e-6 mm, both angles to 1e-6 rad, and the
        /// IP hinge the pose reports is the forward chain's.
        #[test]
        fn inverse_recovers_twisted_thumbs(
            mc in 38.0f64..50.0, pp in 24.0f64..38.0,
            distal in 20.0f64..30.0,
            twist_deg in -25.0f64..25.0,
            mcp_deg in 0.0f64..55.0,
            ip_deg in -15.0f64..80.0,
            nx in -0.5f64..0.5, ny in -0.5f64..0.5,
            mx in 0.3f64..1.0, my in -0.8f64..0.8,
        ) {
            let g = ThumbGeometry { lengths: [mc, pp, distal], ip_twist: twist_deg.to_radians(), ..geometry(40.0, distal) };
            let n = DVec3::new(nx, ny, 1.0).normalize();
            let cfg = ThumbAngles { plane_normal: n, metacarpal_direction: DVec3::new(mx, my, 0.3), mcp: mcp_deg.to_radians(), ip: ip_deg.to_radians() };
            let truth = forward(&g, &cfg);
            let mut st = ThumbIkSeed { last_normal: Some((n + DVec3::new(0.1, 0.0, 0.0)).normalize()) };
            let s = inverse(&g, truth.tip_marker, truth.nail_marker, &mut st).unwrap();
            for (a, b, name) in [(s.pose.mcp, truth.mcp, "mcp"), (s.pose.ip, truth.ip, "ip"), (s.pose.tip, truth.tip, "tip")] {
                prop_assert!((a - b).length() < 1e-6, "{}: {} vs {} ({:?})", name, a, b, s.flags);
            }
            prop_assert!((s.pose.mcp_angle - cfg.mcp).abs() < 1e-6 && (s.pose.ip_angle - cfg.ip).abs() < 1e-6);
            prop_assert!((s.pose.plane_normal - truth.plane_normal).length() < 1e-6);
            prop_assert!(!s.flags.mirrored && s.reach_excess == 0.0);
        }
    }

    /// The twisted chain by hand: CMC, MCP and IP span the MCP hinge's plane, and the finger end
    /// leaves it by distal · sin(IP) · sin(twist) (the outer phalanx turns about the IP hinge,
    /// tilted by the twist out of that plane's normal); the straight thumb is the planar one.
    #[test]
    fn the_twisted_chain_leaves_the_mcp_plane_by_hand() {
        let planar = ThumbGeometry { cmc: DVec3::ZERO, lengths: [45.0, 30.0, 25.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::Z, ip_twist: 0.0 };
        let twisted = ThumbGeometry { ip_twist: 12f64.to_radians(), ..planar };
        let rest = ThumbAngles { plane_normal: DVec3::Z, metacarpal_direction: DVec3::X, mcp: 0.0, ip: 0.0 };
        let (a, b) = (forward(&twisted, &rest), forward(&planar, &rest));
        assert!((a.ip - b.ip).length() < 1e-12 && (a.nail_marker - b.nail_marker).length() < 1e-12);
        let cfg = ThumbAngles { mcp: 30f64.to_radians(), ip: 50f64.to_radians(), ..rest };
        let p = forward(&twisted, &cfg);
        let n1 = (p.mcp - p.cmc).cross(p.ip - p.mcp).normalize();
        let off = (p.tip - p.ip).dot(n1).abs();
        assert!((off - 25.0 * 50f64.to_radians().sin() * 12f64.to_radians().sin()).abs() < 1e-9, "{off}");
        // The planar inverse puts this IP off the truth; the twisted one does not.
        let mut st = ThumbIkSeed::default();
        let flat = inverse(&planar, p.tip_marker, p.nail_marker, &mut st).unwrap();
        let mut st = ThumbIkSeed::default();
        let s = inverse(&twisted, p.tip_marker, p.nail_marker, &mut st).unwrap();
        assert!((flat.pose.mcp - p.mcp).length() > 1.0, "{}", (flat.pose.mcp - p.mcp).length());
        assert!((s.pose.mcp - p.mcp).length() < 1e-6 && (s.pose.ip - p.ip).length() < 1e-6);
    }

    /// A thumb in a pinch (MCP 50°, IP 40°, metacarpal 45 mm, proximal 28 mm) whose tracking
    /// state holds the wrong plane sign. Worked by hand in the plane (CMC at the origin, x along
    /// the metacarpal, flexion toward −y, z = n): MCP (45, 0); IP = MCP + 28·(cos 50°, −sin 50°) =
    /// (63.00, −21.45); outer axis at −90° → a = (0, −1); tip marker = IP + 31·a = (63.00, −52.45);
    /// nail = IP + 10·a + 7·(n × a) = IP + (0, −10) + (7, 0) = (70.00, −31.45). The mirror image
    /// across the line T1T2 puts the IP at (81.60, −27.65), 86.16 mm from the CMC against 66.55:
    /// 13.16 mm beyond the links' reach (73 mm), so the mirror rule takes the true side.
    #[test]
    fn a_latched_wrong_sign_is_mirrored_back_in_a_pinch() {
        let g = ThumbGeometry { cmc: DVec3::ZERO, lengths: [45.0, 28.0, 25.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::Z, ip_twist: 0.0 };
        let cfg = ThumbAngles { plane_normal: DVec3::Z, metacarpal_direction: DVec3::X, mcp: 50f64.to_radians(), ip: 40f64.to_radians() };
        let p = forward(&g, &cfg);
        let (c, sn) = (50f64.to_radians().cos(), 50f64.to_radians().sin());
        let ip = DVec3::new(45.0 + 28.0 * c, -28.0 * sn, 0.0);
        assert!((p.ip - ip).length() < 1e-9);
        assert!((p.tip_marker - (ip + DVec3::new(0.0, -31.0, 0.0))).length() < 1e-9);
        assert!((p.nail_marker - (ip + DVec3::new(7.0, -10.0, 0.0))).length() < 1e-9);
        // The wrong side alone: the IP beyond the reach, the joint angles impossible.
        let wrong = solve_in_plane(&g, p.tip_marker, p.nail_marker, -DVec3::Z).unwrap();
        assert!(wrong.flags.beyond_straight && (wrong.reach_excess - (81.598f64.hypot(27.649) - 73.0)).abs() < 0.01, "{:?} {}", wrong.flags, wrong.reach_excess);
        assert!(implausibility(&wrong) > MIRROR_MARGIN);
        // By continuity alone (the labelling check's rule) the wrong side stays.
        let mut st = ThumbIkSeed { last_normal: Some(-DVec3::Z) };
        let s = inverse_sign_continuous(&g, p.tip_marker, p.nail_marker, &mut st).unwrap();
        assert_eq!(s, wrong);
        assert_eq!(st.last_normal, Some(-DVec3::Z));
        let s = inverse(&g, p.tip_marker, p.nail_marker, &mut st).unwrap();
        assert!(s.flags.mirrored && !s.flags.beyond_straight);
        assert!((s.pose.ip - ip).length() < 1e-9 && (s.pose.mcp - DVec3::new(45.0, 0.0, 0.0)).length() < 1e-9);
        assert!((s.pose.mcp_angle.to_degrees() - 50.0).abs() < 1e-9 && (s.pose.ip_angle.to_degrees() - 40.0).abs() < 1e-9);
        // The state now holds the true sign: the next frame is solved without mirroring.
        assert_eq!(st.last_normal, Some(DVec3::Z));
        let s = inverse(&g, p.tip_marker, p.nail_marker, &mut st).unwrap();
        assert!(!s.flags.mirrored && (s.pose.ip - ip).length() < 1e-9);
    }

    #[test]
    fn range_of_motion_by_hand() {
        assert_eq!(range_violation_deg(30.0, 40.0), 0.0);
        assert_eq!(range_violation_deg(-20.0, 40.0), 5.0);
        assert_eq!(range_violation_deg(80.0, -110.0), 10.0 + 85.0);
    }

    #[test]
    fn collinear_markers_keep_the_last_plane() {
        let g = geometry(40.0, 25.0);
        // Markers on a line through the CMC: no plane.
        let dir = DVec3::new(1.0, 0.2, 0.1).normalize();
        let mut st = ThumbIkSeed { last_normal: Some(g.plane_normal) };
        let s = inverse(&g, g.cmc + dir * 110.0, g.cmc + dir * 90.0, &mut st).unwrap();
        assert!(s.flags.plane_kept);
        assert_eq!(s.pose.plane_normal, g.plane_normal);
        assert!(s.pose.ip.is_finite() && s.pose.mcp.is_finite());
    }

    #[test]
    fn bad_markers_give_errors() {
        let g = geometry(40.0, 25.0);
        let mut st = ThumbIkSeed::default();
        assert_eq!(inverse(&g, DVec3::NAN, DVec3::ZERO, &mut st), Err(IkError::NonFinite));
        assert_eq!(inverse(&g, DVec3::ONE, DVec3::ONE, &mut st), Err(IkError::ImpossibleGeometry));
    }
}
