//! More everyday motions: pointing, grasping cylinders, fast flicks. Like the routines of
//! [`crate::routine`], each is a repeated excursion between key poses ([`Excursion`]), a few
//! variants in turn, the long fingers' PIP coupled to the key's DIP by the hand's coupling (a
//! realistic hand then replaces the DIP by its own law, [`SimHand::realise`]).

use crate::hand::SimHand;
use crate::motion::{HandAngles, MAX_PIP_DEG, max_dip};
use crate::rng::Rng;
use crate::key_pose::{Excursion, FingerKey, KEY_VARIANTS, KeyPose, ThumbKey, key_of, spread};
use fingertrack_core::Finger;
use fingertrack_core::long_finger::{LongFingerGeometry, coupled_pip};
use glam::DVec3;

/// The DIP whose coupled PIP is `pip` (radians; bisection, the coupled PIP grows with the DIP),
/// at most the hand's [`max_dip`]: how a key pose asks for a PIP.
pub fn dip_for_pip(hand: &SimHand, geom: &LongFingerGeometry, pip: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, max_dip(hand, geom));
    if pip <= 0.0 {
        return 0.0;
    }
    if coupled_pip(geom, &hand.coupling, hi) <= pip {
        return hi;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if coupled_pip(geom, &hand.coupling, mid) < pip {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The largest DIP per finger position (index … little); a hand without that finger uses half
/// the PIP limit.
fn dip_limits(hand: &SimHand) -> [f64; 4] {
    Finger::LONG.map(|f| hand.long_finger(f).map(|g| max_dip(hand, g)).unwrap_or(MAX_PIP_DEG.to_radians() / 2.0))
}

/// The thumb's rest direction turned toward the palm (hand −z) by `angle` (radians), as a
/// rotation vector; mirror-correct on either side.
fn toward_palm(hand: &SimHand, angle: f64) -> DVec3 {
    match hand.thumb_rest.as_ref() {
        Some(rest) => rest.metacarpal_direction.cross(-DVec3::Z).normalize_or_zero() * angle,
        None => DVec3::ZERO,
    }
}

/// Pointing: from a relaxed open hand the index straightens and points (MCP flexion −5…10°, DIP
/// 0, abduction its spread ± 4°) while middle, ring and little curl as in a fist (MCP 75–85°, the
/// deepest DIP the PIP limit allows) and the thumb folds over them (MCP 40–50°, IP 35–50°, turned
/// 20° toward the palm); held 0.8–1.2 s, then open again; 2.6–3.4 s a point, four variants.
#[derive(Clone, Debug, PartialEq)]
pub struct PointMotion {
    pub excursion: Excursion,
    pub open: KeyPose,
    pub points: Vec<KeyPose>,
}

impl PointMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> PointMotion {
        let s = spread(hand);
        let excursion = Excursion { open_s: rng.range(0.4, 0.6), go_s: rng.range(0.7, 0.8), hold_s: rng.range(0.8, 1.2), back_s: rng.range(0.7, 0.8) };
        let open = KeyPose {
            long: [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(10.0, 20.0).to_radians(), abduction: s[i], dip: rng.range(3.0, 8.0).to_radians() }),
            thumb: ThumbKey { omega: DVec3::ZERO, mcp: 5f64.to_radians(), ip: 5f64.to_radians() },
        };
        let dip_max = dip_limits(hand);
        let points = (0..KEY_VARIANTS)
            .map(|_| {
                let mut long = [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(75.0, 85.0).to_radians(), abduction: 0.3 * s[i], dip: dip_max[i] });
                long[0] = FingerKey { flexion: rng.range(-5.0, 10.0).to_radians(), abduction: s[0] + rng.range(-4.0, 4.0).to_radians(), dip: 0.0 };
                let thumb = ThumbKey { omega: toward_palm(hand, 20f64.to_radians()), mcp: rng.range(40.0, 50.0).to_radians(), ip: rng.range(35.0, 50.0).to_radians() };
                KeyPose { long, thumb }
            })
            .collect();
        PointMotion { excursion, open, points }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let (rep, w) = self.excursion.at(t);
        self.open.blend(key_of(&self.points, rep), w).angles(hand)
    }
}

/// Cylinder diameters (mm) [`GraspMotion`] grasps in turn: a broom handle to a large bottle.
pub const GRASP_DIAMETERS_MM: [f64; 4] = [25.0, 35.0, 50.0, 70.0];
/// Half the palmar–dorsal thickness of a finger (mm): the bone axis lies this far from the
/// cylinder's surface (an assumption of this simulator).
pub const FINGER_HALF_THICKNESS_MM: f64 = 8.0;
/// The MCP flexes this much more than the wrap of the proximal phalanx alone (degrees): the
/// cylinder lies in the palm, proximal of the MCPs.
pub const GRASP_MCP_EXTRA_DEG: f64 = 10.0;

/// The wrap of a finger around a cylinder of radius `radius` (mm): MCP flexion, PIP, DIP
/// (radians) when each phalanx is a chord of the circle of radius `radius` +
/// [`FINGER_HALF_THICKNESS_MM`] on which its joints lie (each chord of length l turns the chain by
/// 2·asin(l / 2R); a joint bends by the mean of the turns of its two bones, the MCP by half the
/// first plus [`GRASP_MCP_EXTRA_DEG`]), limited to MCP 85°, PIP 110°, DIP 80°.
pub fn cylinder_wrap(lengths: [f64; 3], radius: f64) -> [f64; 3] {
    let r = radius + FINGER_HALF_THICKNESS_MM;
    let turn = |l: f64| 2.0 * (l / (2.0 * r)).min(1.0).asin();
    let [p1, p2, p3] = lengths.map(turn);
    [
        (0.5 * p1 + GRASP_MCP_EXTRA_DEG.to_radians()).min(85f64.to_radians()),
        (0.5 * (p1 + p2)).min(110f64.to_radians()),
        (0.5 * (p2 + p3)).min(80f64.to_radians()),
    ]
}

/// Grasping cylinders: from a relaxed open hand the long fingers wrap a cylinder of one of
/// [`GRASP_DIAMETERS_MM`] in turn ([`cylinder_wrap`] on each finger's own lengths, the PIP asked
/// for through [`dip_for_pip`], abduction 0.3 × spread), the thumb wraps the other side (MCP
/// 20–35°, IP 15–35°, turned 30° toward the palm); held 0.6–0.9 s, then open; 2.5–3.1 s a grasp.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspMotion {
    pub excursion: Excursion,
    pub open: KeyPose,
    pub grasps: Vec<KeyPose>,
    /// The cylinder diameter (mm) of each grasp pose.
    pub diameters_mm: Vec<f64>,
}

impl GraspMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> GraspMotion {
        let s = spread(hand);
        let excursion = Excursion { open_s: rng.range(0.4, 0.6), go_s: rng.range(0.7, 0.8), hold_s: rng.range(0.6, 0.9), back_s: rng.range(0.7, 0.8) };
        let open = KeyPose {
            long: [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(0.0, 10.0).to_radians(), abduction: s[i], dip: rng.range(0.0, 5.0).to_radians() }),
            thumb: ThumbKey::default(),
        };
        let mut grasps = Vec::new();
        for diameter in GRASP_DIAMETERS_MM {
            let mut long = [FingerKey::default(); 4];
            for (i, (key, finger)) in long.iter_mut().zip(Finger::LONG).enumerate() {
                let Some(geom) = hand.long_finger(finger) else { continue };
                let [flexion, pip, _] = cylinder_wrap(geom.lengths, 0.5 * diameter);
                *key = FingerKey { flexion, abduction: 0.3 * s[i], dip: dip_for_pip(hand, geom, pip) };
            }
            let thumb = ThumbKey { omega: toward_palm(hand, 30f64.to_radians()), mcp: rng.range(20.0, 35.0).to_radians(), ip: rng.range(15.0, 35.0).to_radians() };
            grasps.push(KeyPose { long, thumb });
        }
        GraspMotion { excursion, open, grasps, diameters_mm: GRASP_DIAMETERS_MM.to_vec() }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let (rep, w) = self.excursion.at(t);
        self.open.blend(key_of(&self.grasps, rep), w).angles(hand)
    }

    /// The cylinder of repetition `rep` (mm).
    pub fn diameter(&self, rep: i64) -> f64 {
        self.diameters_mm[rep.rem_euclid(self.diameters_mm.len() as i64) as usize]
    }
}

/// Fast flicks: the hand rests curled (MCP 55–70°, DIP 60–80 % of its limit, the thumb holding
/// them: MCP 30°, IP 30°) and one finger after the other (index, middle, ring, little) flicks
/// straight (MCP −10…0°, PIP = DIP = 0) in 50–80 ms, stays 0.15–0.25 s and curls back in
/// 0.4–0.5 s; 1.1–1.6 s a flick. The flick's PIP speed reaches 2000–3000°/s (a quintic ramp peaks at
/// 1.875 × the mean speed), far beyond the other routines: the test of prediction between
/// time-slot updates.
#[derive(Clone, Debug, PartialEq)]
pub struct FlickMotion {
    pub excursion: Excursion,
    pub curled: KeyPose,
    pub flicks: Vec<KeyPose>,
    /// The finger each flick pose straightens.
    pub fingers: Vec<Finger>,
}

impl FlickMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> FlickMotion {
        let s = spread(hand);
        let excursion = Excursion { open_s: rng.range(0.5, 0.7), go_s: rng.range(0.05, 0.08), hold_s: rng.range(0.15, 0.25), back_s: rng.range(0.4, 0.5) };
        let dip_max = dip_limits(hand);
        let curled = KeyPose {
            long: [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(55.0, 70.0).to_radians(), abduction: 0.5 * s[i], dip: rng.range(0.6, 0.8) * dip_max[i] }),
            thumb: ThumbKey { omega: toward_palm(hand, 15f64.to_radians()), mcp: 30f64.to_radians(), ip: 30f64.to_radians() },
        };
        let mut flicks = Vec::new();
        let mut fingers = Vec::new();
        for (i, finger) in Finger::LONG.into_iter().enumerate() {
            let mut key = curled;
            key.long[i] = FingerKey { flexion: rng.range(-10.0, 0.0).to_radians(), abduction: s[i], dip: 0.0 };
            flicks.push(key);
            fingers.push(finger);
        }
        FlickMotion { excursion, curled, flicks, fingers }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let (rep, w) = self.excursion.at(t);
        self.curled.blend(key_of(&self.flicks, rep), w).angles(hand)
    }
}
