//! Key poses of the hand (each finger's and the thumb's free angles) and the smooth excursions
//! between them that the simulator's routines and gestures are built from.

use crate::hand::SimHand;
use crate::motion::{HandAngles, coupled_pip_fast, rotate_by};
use crate::signal::smoothstep;
use fingertrack_core::long_finger::{LongFingerAngles, LongFingerGeometry};
use fingertrack_core::thumb::ThumbAngles;
use glam::DVec3;

/// How many different pinch, fist and crossing poses a motion cycles through.
pub(crate) const KEY_VARIANTS: usize = 4;

/// One long finger's free angles (radians); the PIP follows from the DIP by the coupling.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerKey {
    pub flexion: f64,
    pub abduction: f64,
    pub dip: f64,
}

/// The thumb as a rotation of its rest configuration (rotation vector ω, hand coordinates,
/// radians) plus its MCP and IP flexion (radians).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThumbKey {
    pub omega: DVec3,
    pub mcp: f64,
    pub ip: f64,
}

impl ThumbKey {
    pub fn configuration(&self, rest: &ThumbAngles) -> ThumbAngles {
        ThumbAngles {
            plane_normal: rotate_by(rest.plane_normal, self.omega),
            metacarpal_direction: rotate_by(rest.metacarpal_direction, self.omega),
            mcp: self.mcp,
            ip: self.ip,
        }
    }
}

/// A key pose of the hand: index, middle, ring, little (in that order, whether the hand has them
/// or not) and the thumb.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KeyPose {
    pub long: [FingerKey; 4],
    pub thumb: ThumbKey,
}

pub(crate) fn lerp(a: f64, b: f64, w: f64) -> f64 {
    a + (b - a) * w
}

impl KeyPose {
    /// Linear blend of the free angles (w = 0: self, 1: other).
    pub fn blend(&self, other: &KeyPose, w: f64) -> KeyPose {
        let mut out = *self;
        for (o, (a, b)) in out.long.iter_mut().zip(self.long.iter().zip(&other.long)) {
            *o = FingerKey { flexion: lerp(a.flexion, b.flexion, w), abduction: lerp(a.abduction, b.abduction, w), dip: lerp(a.dip, b.dip, w) };
        }
        out.thumb = ThumbKey {
            omega: self.thumb.omega.lerp(other.thumb.omega, w),
            mcp: lerp(self.thumb.mcp, other.thumb.mcp, w),
            ip: lerp(self.thumb.ip, other.thumb.ip, w),
        };
        out
    }

    /// The joint angles of this pose on a hand (coupled PIPs).
    pub fn angles(&self, hand: &SimHand) -> HandAngles {
        let long = hand
            .long_fingers
            .iter()
            .map(|(f, geom)| long_angles(hand, geom, &self.long[f.long_index().unwrap_or(0)]))
            .collect();
        HandAngles { long, thumb: hand.thumb_rest.as_ref().map(|rest| self.thumb.configuration(rest)) }
    }
}

pub(crate) fn long_angles(hand: &SimHand, geom: &LongFingerGeometry, k: &FingerKey) -> LongFingerAngles {
    LongFingerAngles { mcp_flexion: k.flexion, mcp_abduction: k.abduction, pip: coupled_pip_fast(geom, &hand.coupling, k.dip), dip: k.dip }
}

/// Blends two configurations of the same hand: MCP flexion, abduction and DIP linearly (the PIP
/// coupled again), the thumb's directions normalised-linearly, its angles linearly.
pub fn blend_angles(hand: &SimHand, a: &HandAngles, b: &HandAngles, w: f64) -> HandAngles {
    let long = hand
        .long_fingers
        .iter()
        .zip(a.long.iter().zip(&b.long))
        .map(|((_, geom), (x, y))| {
            let k = FingerKey {
                flexion: lerp(x.mcp_flexion, y.mcp_flexion, w),
                abduction: lerp(x.mcp_abduction, y.mcp_abduction, w),
                dip: lerp(x.dip, y.dip, w),
            };
            long_angles(hand, geom, &k)
        })
        .collect();
    let thumb = match (&a.thumb, &b.thumb) {
        (Some(x), Some(y)) => {
            let m = x.metacarpal_direction.lerp(y.metacarpal_direction, w).normalize();
            let n = x.plane_normal.lerp(y.plane_normal, w);
            let n = (n - m * m.dot(n)).normalize();
            Some(ThumbAngles { plane_normal: n, metacarpal_direction: m, mcp: lerp(x.mcp, y.mcp, w), ip: lerp(x.ip, y.ip, w) })
        }
        (x, _) => *x,
    };
    HandAngles { long, thumb }
}

/// A repeated excursion from an open pose to a key pose and back: `open_s` at the open pose,
/// `go_s` to the key pose (quintic ramp), `hold_s` there, `back_s` back. Returns the repetition
/// number and the blend weight at time `t` (any real t; repetition 0 starts at t = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Excursion {
    pub open_s: f64,
    pub go_s: f64,
    pub hold_s: f64,
    pub back_s: f64,
}

impl Excursion {
    pub fn period(&self) -> f64 {
        self.open_s + self.go_s + self.hold_s + self.back_s
    }

    pub fn at(&self, t: f64) -> (i64, f64) {
        let p = self.period();
        let rep = (t / p).floor();
        let u = t - rep * p;
        let w = if u < self.open_s {
            0.0
        } else if u < self.open_s + self.go_s {
            smoothstep((u - self.open_s) / self.go_s)
        } else if u < self.open_s + self.go_s + self.hold_s {
            1.0
        } else {
            1.0 - smoothstep((u - self.open_s - self.go_s - self.hold_s) / self.back_s)
        };
        (rep as i64, w)
    }

    /// How far (0…1, smoothed) time `t` is through the open phase of its repetition; 1 after it.
    pub fn open_progress(&self, t: f64) -> f64 {
        let rep = (t / self.period()).floor();
        smoothstep((t - rep * self.period()) / self.open_s)
    }

    /// The middle of the hold of repetition `rep`.
    pub fn hold_centre(&self, rep: i64) -> f64 {
        rep as f64 * self.period() + self.open_s + self.go_s + 0.5 * self.hold_s
    }
}

pub(crate) fn key_of(keys: &[KeyPose], rep: i64) -> &KeyPose {
    &keys[rep.rem_euclid(keys.len() as i64) as usize]
}

pub(crate) fn spread(hand: &SimHand) -> [f64; 4] {
    hand.spread_deg.map(f64::to_radians)
}
