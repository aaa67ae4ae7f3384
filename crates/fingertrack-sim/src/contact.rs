//! The optional contact calibration phase: finger pads pressed on a table, then
//! thumb–finger pinches, so that a calibration can measure each tip marker's true offset and each
//! finger's tip radius (docs/method.md "Marker offset and tip radius").
//!
//! Geometry (hand or room coordinates alike): finger end E, outer phalanx unit direction a (DIP →
//! end), marker M = E + o·a, tip sphere centre C = E − r·a with radius r.
//!
//! The motions follow docs/calibration.md ("The tip press and the pinch, exactly"):
//!
//! - **Long-finger press** ([`ContactStep::PressLong`]): the four long fingers straight (PIP = DIP
//!   = 0), their pads on a flat table (room plane n·x = d, slightly tilted), tilted about their pads
//!   from lying flat up to [`ContactMotion::tilt_max`] and back four times. The hand's pose follows
//!   the middle finger (its pad rolling without slipping: C moves r·Δtilt along the heading); each
//!   other finger's MCP flexion is solved per frame so that its tip sphere touches the table too
//!   (n·C = d + r).
//! - **Thumb press** ([`ContactStep::Press`] of the thumb): the thumb straight (MCP = IP = 0), its pad
//!   on the table, tilted the same way; the long fingers curled off the table.
//! - **Pinch** ([`ContactStep::Pinch`]), index then middle, three times each: the finger straight,
//!   flexed at its MCP, the thumb's pad against its pad with the two tip spheres touching
//!   (|C_thumb − C_finger| = r_thumb + r_finger) while the thumb rolls a little (its MCP and IP
//!   ±4°); the finger's MCP flexion is solved per frame so that the spheres touch exactly. Each
//!   repetition: the thumb comes in from the rest pose (a quarter of it), holds, goes back (a
//!   quarter); the hand still in the room.
//!
//! The tilt stops 1° before a marker (radius [`MARKER_RADIUS_MM`], the device's offset ahead of
//! the finger end) would touch the table, and at 20°.
//!
//! The step comes last in the calibration, its sub-steps one after the other, each starting and
//! ending at the calibration's rest pose (long fingers straight at the swing centre, thumb at
//! rest), so that every marker moves continuously in hand coordinates.

use crate::hand::SimHand;
use crate::motion::HandAngles;
use crate::rng::Rng;
use crate::routine::{ThumbGoal, ThumbKey, solve_thumb};
use fingertrack_core::long_finger::LongFingerAngles;
use fingertrack_core::thumb::ThumbAngles;
use fingertrack_core::{Finger, RigidTransform};
use glam::{DMat3, DVec3};
use std::f64::consts::TAU;

/// One sub-step of the contact phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactStep {
    /// The four long fingers' pads together on the table, tilted.
    PressLong,
    /// The finger's pad pressed on the table and tilted (the thumb).
    Press(Finger),
    /// The thumb's pad against this long finger's pad.
    Pinch(Finger),
}

/// A solved pinch: the thumb key and the partner's MCP flexion at which the spheres touch.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pinch {
    thumb: ThumbKey,
    flexion: f64,
    roll_phase: f64,
}

/// The contact phase of one hand (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactMotion {
    pub duration_s: f64,
    /// The sub-steps in order, with their start times (s from the phase's start) and durations.
    pub steps: Vec<(ContactStep, f64, f64)>,
    /// The table: unit normal (room, pointing up toward the hand) and offset d (n·x = d).
    pub table_normal: DVec3,
    pub table_d: f64,
    /// Per press (the long fingers', then the thumb's): the pressing finger's heading on the
    /// table (room, ⟂ the normal; the thumb's 35–60° from the long fingers') and where on the
    /// table it presses (within ±40 mm of a common point).
    pub press_places: Vec<(DVec3, DVec3)>,
    /// Largest outer-phalanx tilt of a press (rad): 20°, less where a marker would touch the
    /// table; the long fingers' and the thumb's.
    pub tilt_max: [f64; 2],
    /// Room pose of the hand (hand → room) during the pinches.
    pub pinch_hand_pose: RigidTransform,
    base: HandAngles,
    pinches: Vec<Option<Pinch>>,
}

/// Share of a press in the phase's time relative to a finger's pinches.
const PRESS_WEIGHT: f64 = 1.0;
/// Tilts per press and repetitions per pinch.
const TILTS: f64 = 4.0;
const PINCH_REPETITIONS: f64 = 3.0;
/// Smoothstep on [0, 1].
fn smooth(w: f64) -> f64 {
    w * w * (3.0 - 2.0 * w)
}

/// The marker's radius (mm) the tilt keeps off the table.
pub const MARKER_RADIUS_MM: f64 = 2.5;
/// Thumb roll during a pinch hold (rad, MCP and IP).
const PINCH_ROLL: f64 = 4.0 * std::f64::consts::PI / 180.0;

impl ContactMotion {
    /// A contact phase of `duration_s` seconds for `hand`, starting from `base` (the calibration's
    /// rest pose), random draws from `rng`: table tilt up to 8°, a random heading.
    pub fn new(hand: &SimHand, base: HandAngles, duration_s: f64, rng: &mut Rng) -> ContactMotion {
        let tilt = rng.range(0.0, 8.0).to_radians();
        let az = rng.range(0.0, TAU);
        let table_normal = DVec3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos());
        let table_d = table_normal.dot(DVec3::new(0.0, 0.0, 850.0));
        let h = rng.unit_vector();
        let heading = (h - table_normal * table_normal.dot(h)).try_normalize().unwrap_or(table_normal.any_orthonormal_vector());
        let across = table_normal.cross(heading);
        // 20°, or 1° before the marker of a pressed finger touches: r − (r + o)·sin(tilt) ≥ marker radius.
        let limit = |f: Finger| {
            let (r, o) = (hand.tip_radius(f), hand.tip_offset(f).unwrap_or(6.0));
            ((r - MARKER_RADIUS_MM) / (r + o)).clamp(0.0, 1.0).asin() - 1f64.to_radians()
        };
        let long_limit = hand.long_fingers.iter().map(|(f, _)| limit(*f)).fold(20f64.to_radians(), f64::min);
        let tilt_max = [long_limit.max(12f64.to_radians()), limit(Finger::Thumb).clamp(12f64.to_radians(), 20f64.to_radians())];
        let hand_rotation = DMat3::from_rotation_z(rng.range(0.0, TAU));
        let pinch_hand_pose = RigidTransform::new(hand_rotation, DVec3::new(0.0, 0.0, 1000.0));
        let mut motion =
            ContactMotion { duration_s, steps: Vec::new(), table_normal, table_d, press_places: Vec::new(), tilt_max, pinch_hand_pose, base, pinches: Vec::new() };
        motion.pinches = hand
            .long_fingers
            .iter()
            .map(|(f, _)| {
                if !matches!(f, Finger::Index | Finger::Middle) {
                    return None;
                }
                let flexion = rng.range(40.0, 50.0).to_radians();
                let roll_phase = rng.range(0.0, TAU);
                // Flexed further when the thumb cannot meet the finger where it first tries.
                [flexion, 55f64.to_radians(), 65f64.to_radians(), 75f64.to_radians()]
                    .into_iter()
                    .find_map(|phi| motion.solve_pinch(hand, *f, phi))
                    .map(|(thumb, flexion)| Pinch { thumb, flexion, roll_phase })
            })
            .collect();
        let mut order = Vec::new();
        if !hand.long_fingers.is_empty() {
            order.push(ContactStep::PressLong);
        }
        if hand.thumb_rest.is_some() {
            order.push(ContactStep::Press(Finger::Thumb));
        }
        let thumb_turn = rng.range(35.0, 60.0).to_radians() * if rng.range(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
        // The thumb's pad goes down within 2 cm (along and across) of where the middle finger's was.
        let common = table_normal * table_d + heading * rng.range(-40.0, 40.0) + across * rng.range(-40.0, 40.0);
        motion.press_places = order
            .iter()
            .map(|s| {
                let turn = if *s == ContactStep::PressLong { 0.0 } else { thumb_turn };
                let h = heading * turn.cos() + across * turn.sin();
                let place = if *s == ContactStep::PressLong { common } else { common + heading * rng.range(-20.0, 20.0) + across * rng.range(-20.0, 20.0) };
                (h, place)
            })
            .collect();
        order.extend(hand.long_fingers.iter().zip(&motion.pinches).filter(|(_, p)| p.is_some()).map(|((f, _), _)| ContactStep::Pinch(*f)));
        let weight = |s: &ContactStep| if matches!(s, ContactStep::Pinch(_)) { 1.0 } else { PRESS_WEIGHT };
        let total: f64 = order.iter().map(weight).sum();
        let mut t = 0.0;
        for s in order {
            let d = duration_s * weight(&s) / total;
            motion.steps.push((s, t, d));
            t += d;
        }
        // The long fingers tilt by different amounts (each flexes at its MCP to keep its pad
        // down): lower the middle finger's tilt until every marker clears the table by the
        // marker's radius and 1° of tilt.
        if let Some(&(_, start, d)) = motion.steps.iter().find(|x| x.0 == ContactStep::PressLong) {
            let top = start + d / (2.0 * TILTS);
            for _ in 0..40 {
                let (angles, pose) = motion.at(hand, top);
                let clear = hand.long_fingers.iter().enumerate().all(|(k, (f, _))| {
                    let p = hand.long_pose(k, &angles.long[k]);
                    let a = pose.rotation * p.outer_direction;
                    let tilt = (-motion.table_normal.dot(a)).asin();
                    tilt <= limit(*f).min(20f64.to_radians()) + 1e-9
                });
                if clear || motion.tilt_max[0] <= 10f64.to_radians() {
                    break;
                }
                motion.tilt_max[0] -= 0.5f64.to_radians();
            }
        }
        motion
    }

    /// The sub-step at time `tau` (s from the phase's start), with the time into it and its
    /// duration.
    pub fn step_at(&self, tau: f64) -> Option<(ContactStep, f64, f64)> {
        let k = self.steps.iter().rposition(|(_, start, _)| tau >= *start)?;
        let (s, start, d) = self.steps[k];
        Some((s, (tau - start).min(d), d))
    }

    /// The long finger's angles for a straight finger at `flexion`.
    fn straight(&self, k: usize, flexion: f64) -> LongFingerAngles {
        LongFingerAngles { mcp_flexion: flexion, mcp_abduction: self.base.long[k].mcp_abduction, pip: 0.0, dip: 0.0 }
    }

    /// The partner's sphere centre for a straight finger at `flexion` (hand coordinates).
    fn finger_centre(&self, hand: &SimHand, k: usize, flexion: f64) -> (DVec3, DVec3) {
        let f = hand.long_fingers[k].0;
        let p = hand.long_pose(k, &self.straight(k, flexion));
        (p.tip - p.outer_direction * hand.tip_radius(f), p.outer_palmar)
    }

    fn thumb_centre(hand: &SimHand, rest: &ThumbAngles, key: &ThumbKey) -> Option<DVec3> {
        let p = hand.thumb_pose(&key.configuration(rest))?;
        Some(p.tip - p.outer_direction * hand.tip_radius(Finger::Thumb))
    }

    /// The MCP flexion of long finger `k` near `start` at which its tip sphere touches the
    /// thumb's (Newton on the centre distance, numeric derivative); `None` if it does not converge.
    fn contact_flexion(&self, hand: &SimHand, k: usize, thumb_centre: DVec3, start: f64) -> Option<f64> {
        let want = hand.tip_radius(Finger::Thumb) + hand.tip_radius(hand.long_fingers[k].0);
        let g = |phi: f64| (self.finger_centre(hand, k, phi).0 - thumb_centre).length() - want;
        let mut phi = start;
        for _ in 0..30 {
            let v = g(phi);
            if v.abs() < 1e-9 {
                return Some(phi);
            }
            let h = 1e-6;
            let slope = (g(phi + h) - g(phi - h)) / (2.0 * h);
            if slope.is_nan() || slope.abs() <= 1e-6 {
                return None;
            }
            phi -= (v / slope).clamp(-0.2, 0.2);
        }
        (g(phi).abs() < 1e-6).then_some(phi)
    }

    /// Solves a pinch of `finger`: the thumb's end sent to r_thumb + r_finger palmar of the
    /// finger's sphere centre at MCP flexion `flexion` ([`solve_thumb`]), then the finger's first
    /// MCP flexion, flexing from the rest pose, at which the spheres touch. `None` when the
    /// thumb cannot get in the way of the finger; [`ContactMotion::new`] then tries the finger
    /// flexed to 55, 65 and 75° before leaving that pinch out (the sim's thumb, which cannot
    /// pronate, does not reach every finger of every hand).
    fn solve_pinch(&self, hand: &SimHand, finger: Finger, flexion: f64) -> Option<(ThumbKey, f64)> {
        let rest = hand.thumb_rest.as_ref()?;
        let k = hand.long_position(finger)?;
        let p = hand.long_pose(k, &self.straight(k, flexion));
        let (centre, palmar) = self.finger_centre(hand, k, flexion);
        let rt = hand.tip_radius(Finger::Thumb);
        let thumb_centre = centre + palmar * (rt + hand.tip_radius(finger));
        let goal = ThumbGoal {
            tip: thumb_centre + p.outer_direction * rt,
            outer: p.outer_direction,
            nail_side: palmar,
            partner_marker: p.marker,
            marker_band_mm: (10.0, 40.0),
        };
        let (thumb, _) = solve_thumb(hand, rest, &goal);
        let c = Self::thumb_centre(hand, rest, &thumb)?;
        // The finger comes down onto the thumb: the first touch when flexing from the rest pose.
        let want = rt + hand.tip_radius(finger);
        let g = |phi: f64| (self.finger_centre(hand, k, phi).0 - c).length() - want;
        let from = self.base.long[k].mcp_flexion;
        let step = 0.5f64.to_radians();
        let mut lo = from;
        while lo < 100f64.to_radians() {
            let hi = lo + step;
            if g(lo) > 0.0 && g(hi) <= 0.0 {
                let phi = self.contact_flexion(hand, k, c, 0.5 * (lo + hi))?;
                // A touch, not a graze: the finger reaches well into the thumb beyond it.
                return (g(phi + 5f64.to_radians()) < -2.0).then_some((thumb, phi));
            }
            lo = hi;
        }
        None
    }

    /// The hand's room pose (hand → room) that puts the pressed finger's outer phalanx at tilt
    /// `theta` on its heading, its tip sphere on the table where it rolled to: `end`, `outer`
    /// and `palmar` are its finger end, outer direction and palmar direction in hand coordinates.
    fn press_pose(&self, hand: &SimHand, step: ContactStep, finger: Finger, theta: f64, (end, outer, palmar): (DVec3, DVec3, DVec3)) -> RigidTransform {
        let r = hand.tip_radius(finger);
        let k = self.steps.iter().position(|x| x.0 == step).unwrap_or(0);
        let (h, place) = self.press_places.get(k).copied().unwrap_or((self.table_normal.any_orthonormal_vector(), self.table_normal * self.table_d));
        let n = self.table_normal;
        let (s, c) = theta.sin_cos();
        let a_room = h * c - n * s;
        let p_room = -(h * s + n * c);
        let palmar = (palmar - outer * outer.dot(palmar)).normalize();
        let from = DMat3::from_cols(outer, palmar, outer.cross(palmar));
        let to = DMat3::from_cols(a_room, p_room, a_room.cross(p_room));
        let rotation = to * from.transpose();
        let contact = place + h * (r * theta);
        let centre_room = contact + n * r;
        let centre_hand = end - outer * r;
        RigidTransform::new(rotation, centre_room - rotation * centre_hand)
    }

    /// The hand's angles and its pose in the room (hand → room) at `tau` seconds into the phase.
    pub fn at(&self, hand: &SimHand, tau: f64) -> (HandAngles, RigidTransform) {
        let mut angles = self.base.clone();
        let Some((step, t, d)) = self.step_at(tau) else { return (angles, self.pinch_hand_pose) };
        match step {
            ContactStep::PressLong => {
                let Some(kref) = hand.long_position(Finger::Middle).or((!hand.long_fingers.is_empty()).then_some(0)) else { return (angles, self.pinch_hand_pose) };
                let theta = self.tilt_max[0] * 0.5 * (1.0 - (TAU * TILTS * t / d).cos());
                for k in 0..hand.long_fingers.len() {
                    angles.long[k] = self.straight(k, self.base.long[k].mcp_flexion);
                }
                let p = hand.long_pose(kref, &angles.long[kref]);
                let pose = self.press_pose(hand, step, hand.long_fingers[kref].0, theta, (p.tip, p.outer_direction, p.outer_palmar));
                // Every other finger flexes at its MCP until its pad touches the table too.
                let n = self.table_normal;
                for k in (0..hand.long_fingers.len()).filter(|k| *k != kref) {
                    let f = hand.long_fingers[k].0;
                    let r = hand.tip_radius(f);
                    let g = |phi: f64| {
                        let q = hand.long_pose(k, &self.straight(k, phi));
                        n.dot(pose.transform_point(q.tip - q.outer_direction * r)) - self.table_d - r
                    };
                    let mut phi = self.base.long[k].mcp_flexion;
                    for _ in 0..30 {
                        let v = g(phi);
                        if v.abs() < 1e-10 {
                            break;
                        }
                        let slope = (g(phi + 1e-6) - g(phi - 1e-6)) / 2e-6;
                        if slope.is_nan() || slope.abs() <= 1e-9 {
                            break;
                        }
                        phi -= (v / slope).clamp(-0.2, 0.2);
                    }
                    angles.long[k] = self.straight(k, phi);
                }
                (angles, pose)
            }
            ContactStep::Press(finger) => {
                // The first and last 15 % straighten the thumb and curl the long fingers (and
                // back), the tilts come between them.
                let ramp = 0.15 * d;
                let w = smooth((t / ramp).min((d - t) / ramp).clamp(0.0, 1.0));
                let u = ((t - ramp) / (d - 2.0 * ramp)).clamp(0.0, 1.0);
                let theta = self.tilt_max[1] * 0.5 * (1.0 - (TAU * TILTS * u).cos());
                let Some(rest) = hand.thumb_rest.as_ref() else { return (angles, self.pinch_hand_pose) };
                // The thumb straight; the long fingers curled off the table.
                let at_rest = angles.thumb.unwrap_or(*rest);
                let straight = ThumbAngles { mcp: at_rest.mcp * (1.0 - w), ip: at_rest.ip * (1.0 - w), ..at_rest };
                angles.thumb = Some(straight);
                for (k, a) in angles.long.iter_mut().enumerate().take(hand.long_fingers.len()) {
                    let b = self.base.long[k];
                    *a = LongFingerAngles {
                        mcp_flexion: b.mcp_flexion + (50f64.to_radians() - b.mcp_flexion) * w,
                        mcp_abduction: b.mcp_abduction,
                        pip: b.pip + (70f64.to_radians() - b.pip) * w,
                        dip: b.dip + (45f64.to_radians() - b.dip) * w,
                    };
                }
                let Some(p) = hand.thumb_pose(&straight) else { return (angles, self.pinch_hand_pose) };
                let pose = self.press_pose(hand, step, finger, theta, (p.tip, p.outer_direction, -p.nail_direction));
                (angles, pose)
            }
            ContactStep::Pinch(finger) => {
                let (Some(k), Some(rest)) = (hand.long_position(finger), hand.thumb_rest.as_ref()) else { return (angles, self.pinch_hand_pose) };
                let Some(pinch) = self.pinches[k] else { return (angles, self.pinch_hand_pose) };
                // Three repetitions, each a cycle of its own.
                let d = d / PINCH_REPETITIONS;
                let t = t % d;
                let (q1, q3) = (0.25 * d, 0.75 * d);
                let base_flexion = self.base.long[k].mcp_flexion;
                let (thumb, flexion) = if t < q1 || t > q3 {
                    let w = if t < q1 { t / q1 } else { (d - t) / (d - q3) };
                    let w = w * w * (3.0 - 2.0 * w);
                    let key = ThumbKey {
                        omega: pinch.thumb.omega * w,
                        mcp: pinch.thumb.mcp * w,
                        ip: pinch.thumb.ip * w,
                    };
                    (key, base_flexion + (pinch.flexion - base_flexion) * w)
                } else {
                    let u = TAU * (t - q1) / (q3 - q1);
                    let key = ThumbKey {
                        mcp: pinch.thumb.mcp + PINCH_ROLL * u.sin(),
                        ip: (pinch.thumb.ip + PINCH_ROLL * (u + pinch.roll_phase).sin() * (u * 0.5).sin()),
                        ..pinch.thumb
                    };
                    let flexion = Self::thumb_centre(hand, rest, &key)
                        .and_then(|c| self.contact_flexion(hand, k, c, pinch.flexion))
                        .unwrap_or(pinch.flexion);
                    (key, flexion)
                };
                angles.thumb = Some(thumb.configuration(rest));
                angles.long[k] = self.straight(k, flexion);
                (angles, self.pinch_hand_pose)
            }
        }
    }
}
