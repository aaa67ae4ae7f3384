//! Simulated hands: geometry in hand coordinates, how the target is strapped on, and the
//! parameters the calibration motions need.

use crate::anatomy::{
    Anatomy, DIP_RATIO, DIP_RATIO_RANGE, DipCoupling, FingerAnatomy, HandKind, LENGTH_CLAMP_SD, LONG_BONES_MM, LONG_SOFT_TIP_MM, MARKER_OFFSET_SPREAD_MM, MarkerAnatomy, PASSIVE_PIP_DEG,
    Realism, THUMB_BONES_MM, THUMB_SOFT_TIP_MM, THUMB_TWIST_DEG, TILT_PER_FINGER_DEG, TILT_SD_DEG, TIP_RADIUS_MM, TIP_RADIUS_SD_MM, ThumbAnatomy, tilted_forward, twisted_thumb_forward,
};
use crate::rng::Rng;
use fingertrack_core::coupling::Coupling;
use fingertrack_core::long_finger::{LongFingerAngles, LongFingerPose, forward as long_forward};
use fingertrack_core::thumb::{ThumbPose, forward as thumb_forward};
pub use fingertrack_core::long_finger::{PHI, fibonacci_lengths};
use fingertrack_core::long_finger::LongFingerGeometry;
use fingertrack_core::rigid::rotate_about;
use fingertrack_core::thumb::{ThumbAngles, ThumbGeometry};
use fingertrack_core::{Finger, MarkerSite, RigidTransform, Side};
use glam::{DMat3, DVec3};

/// A simulated hand. Everything is in the hand coordinate system of docs/method.md (origin index MCP,
/// x distal, z dorsal, y = z × x: toward the thumb of a right hand, the little finger of a left).
#[derive(Clone, Debug, PartialEq)]
pub struct SimHand {
    /// Hand name (the device file's `name`).
    pub name: String,
    pub side: Side,
    /// Id of the hand target in the `6d` lines.
    pub target_id: u32,
    /// Hand frame → target frame: how the target is strapped on.
    pub mounting: RigidTransform,
    /// The long fingers in interface order, hand coordinates.
    pub long_fingers: Vec<(Finger, LongFingerGeometry)>,
    pub thumb: Option<ThumbGeometry>,
    /// The DIP/PIP coupling the motions use (PIP = coupled_pip(DIP)); a model hand follows it, a
    /// realistic one replaces the DIP by its own law ([`SimHand::realise`]).
    pub coupling: Coupling,
    /// Abduction (degrees, positive toward the thumb) of index, middle, ring, little during the
    /// calibration sprawl; the free motion varies the abduction ±10° around it.
    pub spread_deg: [f64; 4],
    /// The straight thumb at rest (mcp = ip = 0): the calibration holds it there during the
    /// long-finger sprawl and circles its metacarpal direction around this one.
    pub thumb_rest: Option<ThumbAngles>,
    /// MCP flexion (degrees) the straight long fingers are held at while the thumb circles (and
    /// the centre of the calibration swing).
    pub calibration_flexion_deg: f64,
    /// How a realistic hand departs from the model (`None`: the model hand, whose kinematics are
    /// core's `long_finger::forward` and `thumb::forward` exactly). See [`crate::anatomy`].
    pub anatomy: Option<Anatomy>,
}

impl SimHand {
    /// The markers this hand wears, in interface order.
    pub fn markers(&self) -> Vec<MarkerSite> {
        let mut m = Vec::new();
        if self.thumb.is_some() {
            m.push(MarkerSite::ThumbTip);
            m.push(MarkerSite::ThumbNail);
        }
        m.extend(self.long_fingers.iter().map(|(f, _)| f.tip_marker()));
        m.sort();
        m
    }

    /// The fingers this hand has, in interface order.
    pub fn fingers(&self) -> Vec<Finger> {
        let mut f: Vec<Finger> = self.long_fingers.iter().map(|(f, _)| *f).collect();
        if self.thumb.is_some() {
            f.push(Finger::Thumb);
        }
        f.sort();
        f
    }

    /// Where a long finger is in [`SimHand::long_fingers`].
    pub fn long_position(&self, finger: Finger) -> Option<usize> {
        self.long_fingers.iter().position(|(f, _)| *f == finger)
    }

    /// The geometry of a long finger.
    pub fn long_finger(&self, finger: Finger) -> Option<&LongFingerGeometry> {
        self.long_fingers.iter().find(|(f, _)| *f == finger).map(|(_, g)| g)
    }

    /// The spread abduction (degrees) of a long finger (0 for a finger outside index..little).
    pub fn spread_of(&self, finger: Finger) -> f64 {
        finger.long_index().map(|i| self.spread_deg[i]).unwrap_or(0.0)
    }

    /// The hand target's origin in hand coordinates.
    pub fn target_origin(&self) -> DVec3 {
        self.mounting.inverse().translation
    }

    /// The true joint angles of long finger `k` (index into [`SimHand::long_fingers`]) for the
    /// angles a motion asks for. A model hand follows them as given; a realistic hand with its own
    /// coupling keeps the PIP the motion chose (the motions couple it to their DIP by the paper's
    /// law) and replaces the DIP by its [`DipCoupling`](crate::anatomy::DipCoupling).
    pub fn realise(&self, k: usize, angles: &LongFingerAngles) -> LongFingerAngles {
        match self.anatomy.as_ref().and_then(|a| a.long.get(k)).and_then(|f| f.coupling) {
            Some(c) => LongFingerAngles { dip: c.dip(angles.pip), ..*angles },
            None => *angles,
        }
    }

    /// Forward kinematics of long finger `k` (index into [`SimHand::long_fingers`]) for the
    /// angles a motion asks for: [`SimHand::realise`], then core's chain (model hand) or the
    /// tilted chain of [`tilted_forward`]. `pose.angles` are the true angles.
    pub fn long_pose(&self, k: usize, angles: &LongFingerAngles) -> LongFingerPose {
        let geom = &self.long_fingers[k].1;
        match self.anatomy.as_ref().and_then(|a| a.long.get(k)) {
            Some(anatomy) => tilted_forward(geom, anatomy, &self.realise(k, angles)),
            None => long_forward(geom, angles),
        }
    }

    /// As [`SimHand::long_pose`] with the angles exactly as given, the finger's own DIP law not
    /// applied: a DIP moved or held from outside (the calibration's DIP hold, phase 4a).
    pub fn long_pose_as_given(&self, k: usize, angles: &LongFingerAngles) -> LongFingerPose {
        let geom = &self.long_fingers[k].1;
        match self.anatomy.as_ref().and_then(|a| a.long.get(k)) {
            Some(anatomy) => tilted_forward(geom, anatomy, angles),
            None => long_forward(geom, angles),
        }
    }

    /// The true tip-sphere radius (mm) of a finger: the drawn one of a realistic hand with
    /// [`Realism::markers`](crate::Realism::markers), else the per-finger default.
    pub fn tip_radius(&self, finger: Finger) -> f64 {
        match &self.anatomy {
            Some(a) if a.realism.markers => a.markers.tip_radius_mm[finger.index()],
            _ => finger.default_tip_radius_mm(),
        }
    }

    /// The true tip-marker offset (mm) of a finger (its geometry's `tip_offset`).
    pub fn tip_offset(&self, finger: Finger) -> Option<f64> {
        match finger {
            Finger::Thumb => self.thumb.as_ref().map(|t| t.tip_offset),
            f => self.long_finger(f).map(|g| g.tip_offset),
        }
    }

    /// Forward kinematics of the thumb (`None` for a hand without one): core's planar chain
    /// (model hand) or the twisted chain of [`twisted_thumb_forward`].
    pub fn thumb_pose(&self, cfg: &ThumbAngles) -> Option<ThumbPose> {
        let geom = self.thumb.as_ref()?;
        Some(match &self.anatomy {
            Some(a) => twisted_thumb_forward(geom, &a.thumb, cfg),
            None => thumb_forward(geom, cfg),
        })
    }
}

/// Adult mean total lengths L = proximal + middle + distal (mm) of index, middle, ring, little.
pub const MEAN_FINGER_LENGTH_MM: [f64; 4] = [78.0, 86.0, 82.0, 66.0];
/// Adult thumb links (mm): metacarpal = proximal (the paper's equal links), distal.
pub const MEAN_THUMB_LINK_MM: f64 = 40.0;
pub const MEAN_THUMB_DISTAL_MM: f64 = 25.0;
/// The calibration sprawl's abduction (degrees) of index, middle, ring, little.
pub const DEFAULT_SPREAD_DEG: [f64; 4] = [8.0, 0.0, -6.0, -14.0];

/// A hand that follows the paper's model exactly: Fibonacci phalanges (proximal = φ·middle =
/// φ²·distal), one common up vector (hand z) for every finger, the paper's coupling, a planar
/// thumb with equal metacarpal and proximal links.
///
/// Sizes are adult means (hand-facts.md B 2c/2d; L index 78, middle 86, ring 82, little 66 mm,
/// thumb links 40 mm, thumb distal 25 mm) times `scale`, each varied by ~2 % (SD) with `rng`.
/// The MCPs are laid out anatomically (≈ 18–19 mm apart, slightly proximal and lower toward the
/// little finger), then the whole hand is turned about z so that the frame is exactly the one
/// docs/method.md's calibration defines: origin at the index MCP, y from the little-finger MCP toward the
/// index MCP (right hand; the reverse on a left hand) perpendicular to z. The fingers' neutral
/// directions are therefore a few degrees off x, as on a real hand. The thumb CMC lies ~45 mm
/// proximal, ~27 mm thumbward and ~20 mm palmar of the index MCP; its rest direction points
/// distally, thumbward and a little palmar with the nail facing dorsal–radial. The target sits
/// ~22 mm above the back of the hand (32 mm above the MCP centres), 40 mm proximal of the MCPs
/// over the middle of the metacarpals, strapped on at a random rotation.
pub fn model_hand(side: Side, scale: f64, tip_offset_mm: f64, thumb_nail_mm: [f64; 2], rng: &mut Rng) -> SimHand {
    let s = scale;
    let jitter = |rng: &mut Rng, sd: f64| {
        DVec3::new(rng.normal_clamped(0.0, sd, 2.0), rng.normal_clamped(0.0, sd, 2.0), rng.normal_clamped(0.0, sd, 2.0))
    };

    // Anatomical layout of a right hand (x distal, z dorsal, y toward the thumb).
    let mcp_anat = [
        DVec3::ZERO,
        DVec3::new(-1.0, -19.0, -1.5) * s + jitter(rng, 0.5),
        DVec3::new(-3.5, -37.5, -3.5) * s + jitter(rng, 0.5),
        DVec3::new(-6.0, -54.0, -6.5) * s + jitter(rng, 0.5),
    ];
    // Turn about z so that the little MCP lies on the −y axis (docs/method.md's frame definition).
    let little = mcp_anat[3];
    let psi = (little.x / little.y).atan();
    let turn = DMat3::from_rotation_z(psi);
    let mirror = |v: DVec3| match side {
        Side::Right => v,
        Side::Left => DVec3::new(v.x, -v.y, v.z),
    };
    let place = |v: DVec3| mirror(turn * v);

    let mut long_fingers = Vec::with_capacity(4);
    for (i, finger) in Finger::LONG.into_iter().enumerate() {
        let len = MEAN_FINGER_LENGTH_MM[i] * s * (1.0 + rng.normal_clamped(0.0, 0.02, 2.0));
        let neutral_anat = DVec3::new(1.0, rng.normal_clamped(0.0, 0.7f64.to_radians(), 2.0), 0.0);
        let geom = LongFingerGeometry::new(
            place(mcp_anat[i]),
            DVec3::Z,
            place(neutral_anat),
            side.thumbward_sign(),
            fibonacci_lengths(len),
            tip_offset_mm,
        );
        long_fingers.push((finger, geom));
    }
    let mut spread_deg = DEFAULT_SPREAD_DEG;
    for a in &mut spread_deg {
        *a += rng.normal_clamped(0.0, 1.0, 2.0);
    }

    // Thumb.
    let link = MEAN_THUMB_LINK_MM * s * (1.0 + rng.normal_clamped(0.0, 0.02, 2.0));
    let distal = MEAN_THUMB_DISTAL_MM * s * (1.0 + rng.normal_clamped(0.0, 0.03, 2.0));
    // The thumb is placed in the hand frame directly (docs/method.md's frame, after the turn above).
    let cmc = mirror(DVec3::new(-45.0, 27.0, -20.0) * s + jitter(rng, 1.0));
    let tilt = rng.unit_vector() * rng.normal_clamped(0.0, 2f64.to_radians(), 2.0);
    let a0_anat = DVec3::new(0.80, 0.50, -0.30).normalize();
    let a0_anat = rotate_about(a0_anat, tilt.normalize_or(DVec3::Z), tilt.length());
    let v_hint = DVec3::new(0.0, 0.7, 0.6);
    let v0_anat = (v_hint - a0_anat * a0_anat.dot(v_hint)).normalize();
    let a0 = mirror(a0_anat);
    let v0 = mirror(v0_anat);
    // Nail side v = n × a, so n = a × v (orthonormal a, v).
    let n0 = a0.cross(v0).normalize();
    let thumb = ThumbGeometry { cmc, lengths: [link, link, distal], tip_offset: tip_offset_mm, nail: thumb_nail_mm, plane_normal: n0, ip_twist: 0.0 };
    let thumb_rest = ThumbAngles { plane_normal: n0, metacarpal_direction: a0, mcp: 0.0, ip: 0.0 };

    // Target: over the middle of the metacarpals, above the back of the hand, random rotation.
    let origin = mirror(DVec3::new(-40.0, -27.0, 32.0) * s);
    let rotation = rng.rotation();
    let mounting = RigidTransform::new(rotation, -(rotation * origin));

    SimHand {
        name: side.name().to_string(),
        side,
        target_id: 0,
        mounting,
        long_fingers,
        thumb: Some(thumb),
        coupling: Coupling::Paper,
        spread_deg,
        thumb_rest: Some(thumb_rest),
        calibration_flexion_deg: 17.5,
        anatomy: None,
    }
}


impl HandKind {
    /// Draws a hand of this kind.
    pub fn draw(self, side: Side, scale: f64, tip_offset_mm: f64, thumb_nail_mm: [f64; 2], rng: &mut Rng) -> SimHand {
        match self {
            HandKind::Model => model_hand(side, scale, tip_offset_mm, thumb_nail_mm, rng),
            HandKind::Realistic(r) => realistic_hand(side, scale, tip_offset_mm, thumb_nail_mm, r, rng),
        }
    }
}

/// A realistic hand (see [`crate::anatomy`]): the layout of [`model_hand`] drawn from `rng`, then
/// per phalanx a length N(mean, SD) of [`LONG_BONES_MM`] / [`THUMB_BONES_MM`] clamped to
/// ±[`LENGTH_CLAMP_SD`] (independently per segment, as hand-facts.md advises for test hands,
/// though real segments correlate with hand size), the soft tip added to the distal bone, all times
/// `scale`; per finger k ~ N([`DIP_RATIO`]) clamped to [`DIP_RATIO_RANGE`], p₀ uniform in
/// [`PASSIVE_PIP_DEG`], tilts [`TILT_PER_FINGER_DEG`] × steps from the middle + N(0,
/// [`TILT_SD_DEG`]) clamped to 2 SD; thumb twist N([`THUMB_TWIST_DEG`]) clamped to 2 SD. Where
/// `realism` switches a property off the model's value is used instead.
pub fn realistic_hand(side: Side, scale: f64, tip_offset_mm: f64, thumb_nail_mm: [f64; 2], realism: Realism, rng: &mut Rng) -> SimHand {
    let mut hand = model_hand(side, scale, tip_offset_mm, thumb_nail_mm, rng);
    let mut long = Vec::with_capacity(hand.long_fingers.len());
    for (finger, geom) in hand.long_fingers.iter_mut() {
        let i = finger.long_index().unwrap_or(0);
        let mut lengths = [0.0; 3];
        for (l, (mean, sd)) in lengths.iter_mut().zip(LONG_BONES_MM[i]) {
            *l = rng.normal_clamped(mean, sd, LENGTH_CLAMP_SD) * scale;
        }
        lengths[2] += LONG_SOFT_TIP_MM[i] * scale;
        let ratio = rng.normal(DIP_RATIO.0, DIP_RATIO.1).clamp(DIP_RATIO_RANGE.0, DIP_RATIO_RANGE.1);
        let passive_pip = rng.range(PASSIVE_PIP_DEG.0, PASSIVE_PIP_DEG.1).to_radians();
        let steps = [1.0, 0.0, 1.0, 2.0][i];
        let tilts = [0, 1, 2].map(|_| steps * TILT_PER_FINGER_DEG + rng.normal_clamped(0.0, TILT_SD_DEG, 2.0));
        if realism.lengths {
            geom.lengths = lengths;
        }
        let toward_middle = if *finger == Finger::Index || *finger == Finger::Middle { -geom.thumbward } else { geom.thumbward };
        let drawn_coupling = DipCoupling { ratio, passive_pip };
        long.push(FingerAnatomy {
            coupling: realism.coupling.then_some(drawn_coupling),
            tilt_deg: if realism.planes { tilts } else { [0.0; 3] },
            toward_middle,
            drawn_coupling,
            drawn_tilt_deg: tilts,
        });
    }
    let mirror = match side {
        Side::Right => 1.0,
        Side::Left => -1.0,
    };
    let mut thumb_lengths = [0.0; 3];
    for (l, (mean, sd)) in thumb_lengths.iter_mut().zip(THUMB_BONES_MM) {
        *l = rng.normal_clamped(mean, sd, LENGTH_CLAMP_SD) * scale;
    }
    thumb_lengths[2] += THUMB_SOFT_TIP_MM * scale;
    let twist = mirror * rng.normal_clamped(THUMB_TWIST_DEG.0, THUMB_TWIST_DEG.1, 2.0);
    if realism.thumb
        && let Some(t) = hand.thumb.as_mut()
    {
        t.lengths = thumb_lengths;
    }
    let thumb = ThumbAnatomy { twist_deg: if realism.thumb { twist } else { 0.0 }, drawn_twist_deg: twist };
    // Drawn after everything else, so that the other properties keep their draws.
    let mut markers = MarkerAnatomy { tip_offset_mm: [tip_offset_mm; 5], tip_radius_mm: [0.0; 5] };
    for f in Finger::ALL {
        markers.tip_offset_mm[f.index()] = tip_offset_mm + rng.range(-MARKER_OFFSET_SPREAD_MM, MARKER_OFFSET_SPREAD_MM);
        markers.tip_radius_mm[f.index()] = rng.normal_clamped(TIP_RADIUS_MM[f.index()], TIP_RADIUS_SD_MM, 2.0) * scale;
    }
    if realism.markers {
        for (finger, geom) in hand.long_fingers.iter_mut() {
            geom.tip_offset = markers.tip_offset_mm[finger.index()];
        }
        if let Some(t) = hand.thumb.as_mut() {
            t.tip_offset = markers.tip_offset_mm[Finger::Thumb.index()];
        }
    }
    hand.anatomy = Some(Anatomy { realism, long, thumb, markers });
    hand
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand(side: Side, seed: u64) -> SimHand {
        model_hand(side, 1.0, 6.0, [10.0, 7.0], &mut Rng::new(seed))
    }

    #[test]
    fn fibonacci_split_by_hand() {
        // L = d(1 + φ + φ²) = 2φ² d (since 1 + φ = φ²): d = 78 / (2·2.618034) = 14.8967.
        let [p, m, d] = fibonacci_lengths(78.0);
        assert!((d - 14.896_73).abs() < 1e-4, "{d}");
        assert!((p / m - PHI).abs() < 1e-12 && (m / d - PHI).abs() < 1e-12);
        assert!((p + m + d - 78.0).abs() < 1e-12);
    }

    #[test]
    fn model_hand_follows_the_model_and_adult_sizes() {
        for (side, seed) in [(Side::Right, 1), (Side::Left, 2), (Side::Right, 3)] {
            let h = hand(side, seed);
            assert_eq!(h.long_fingers.iter().map(|f| f.0).collect::<Vec<_>>(), Finger::LONG.to_vec());
            for (i, (_, g)) in h.long_fingers.iter().enumerate() {
                let [p, m, d] = g.lengths;
                assert!((p / m - PHI).abs() < 1e-12 && (m / d - PHI).abs() < 1e-12);
                assert_eq!(g.up, DVec3::Z);
                assert!(g.neutral.dot(DVec3::Z).abs() < 1e-15);
                // Within 2 SD (4 %) of the adult mean.
                assert!((g.length() / MEAN_FINGER_LENGTH_MM[i] - 1.0).abs() <= 0.04 + 1e-12);
                assert!((g.straight_distance() - g.length() - 6.0).abs() < 1e-12);
                // Fingers point distally (within a few degrees of x).
                assert!(g.neutral.x > 15f64.to_radians().cos());
                // Thumbward is +y on a right hand, −y on a left hand.
                assert!((g.thumbward.y - side.thumbward_sign()).abs() < 0.05);
            }
            let mcps: Vec<DVec3> = h.long_fingers.iter().map(|f| f.1.mcp).collect();
            assert_eq!(mcps[0], DVec3::ZERO);
            for w in mcps.windows(2) {
                let gap = (w[1] - w[0]).length();
                assert!((16.0..22.0).contains(&gap), "MCP spacing {gap}");
                // Toward the little finger: away from the thumb, and lower.
                assert!((w[1] - w[0]).y * side.thumbward_sign() < 0.0);
                assert!(w[1].z < w[0].z);
            }
            // docs/method.md's frame rebuilt from the geometry is this very frame: z = up, y from the
            // little MCP toward the index MCP on a right hand (the reverse on a left hand).
            let across = mcps[3] - mcps[0];
            let y = -(across - DVec3::Z * across.z).normalize() * side.thumbward_sign();
            assert!((y - DVec3::Y).length() < 1e-12, "{y}");

            let t = h.thumb.unwrap();
            assert_eq!(t.lengths[0], t.lengths[1]);
            assert!((t.lengths[0] / 40.0 - 1.0).abs() <= 0.04 + 1e-12);
            assert!((t.lengths[2] / 25.0 - 1.0).abs() <= 0.06 + 1e-12);
            assert!((-50.0..-38.0).contains(&t.cmc.x), "{}", t.cmc);
            assert!((20.0..34.0).contains(&(t.cmc.y * side.thumbward_sign())), "{}", t.cmc);
            assert!((-25.0..-15.0).contains(&t.cmc.z), "{}", t.cmc);
            let rest = h.thumb_rest.unwrap();
            assert!((rest.plane_normal.length() - 1.0).abs() < 1e-12);
            assert!(rest.plane_normal.dot(rest.metacarpal_direction).abs() < 1e-12);
            assert_eq!(rest.plane_normal, t.plane_normal);
            // At rest the straight thumb points distally and thumbward; its nail side faces the
            // thumb side and the back of the hand, so that flexion turns it toward the palm.
            let a = rest.metacarpal_direction;
            let v = rest.plane_normal.cross(a);
            assert!(a.x > 0.5 && a.y * side.thumbward_sign() > 0.3);
            assert!(v.z > 0.4 && v.y * side.thumbward_sign() > 0.4, "{v}");

            // The target: proximal of the MCPs, above the back of the hand, properly rotated.
            assert!(h.mounting.is_proper(1e-12));
            let o = h.target_origin();
            assert!(o.x < -20.0 && o.z > 25.0, "{o}");
            assert_eq!(h.markers().len(), 6);
            assert_eq!(h.fingers(), Finger::ALL.to_vec());
        }
    }

    #[test]
    fn left_hand_mirrors_the_right_hand_layout() {
        // Same seed: same random draws, so the left hand is the right hand mirrored in y
        // (except the mounting rotation, which is random either way).
        let r = hand(Side::Right, 9);
        let l = hand(Side::Left, 9);
        for ((_, gr), (_, gl)) in r.long_fingers.iter().zip(&l.long_fingers) {
            assert!((gr.mcp * DVec3::new(1.0, -1.0, 1.0) - gl.mcp).length() < 1e-12);
            assert!((gr.neutral * DVec3::new(1.0, -1.0, 1.0) - gl.neutral).length() < 1e-12);
            assert!((gr.thumbward * DVec3::new(1.0, -1.0, 1.0) - gl.thumbward).length() < 1e-12);
            assert_eq!(gr.lengths, gl.lengths);
        }
        let (tr, tl) = (r.thumb.unwrap(), l.thumb.unwrap());
        assert!((tr.cmc * DVec3::new(1.0, -1.0, 1.0) - tl.cmc).length() < 1e-12);
        // The plane normal is a pseudo-vector: mirrored and negated.
        assert!((tr.plane_normal * DVec3::new(-1.0, 1.0, -1.0) - tl.plane_normal).length() < 1e-12);
    }

    #[test]
    fn scale_scales_sizes() {
        let a = model_hand(Side::Right, 1.0, 6.0, [10.0, 7.0], &mut Rng::new(4));
        let b = model_hand(Side::Right, 0.8, 6.0, [10.0, 7.0], &mut Rng::new(4));
        for ((_, ga), (_, gb)) in a.long_fingers.iter().zip(&b.long_fingers) {
            assert!((gb.length() / ga.length() - 0.8).abs() < 1e-12);
        }
        assert!((b.thumb.unwrap().lengths[2] / a.thumb.unwrap().lengths[2] - 0.8).abs() < 1e-12);
    }
}
