//! The motions: the calibration of docs/method.md ("User-specific calibration"), free motion for
//! tracking, and the hand target's path through the room. All are smooth functions of time built
//! from seeded sinusoids (0.1–1 Hz) and smooth windows.

use crate::hand::SimHand;
use crate::rng::Rng;
use crate::signal::{Cycle, Wave, window};
use fingertrack_core::coupling::{Coupling, CouplingLaw};
use fingertrack_core::RigidTransform;
use fingertrack_core::long_finger::{LongFingerAngles, LongFingerGeometry, coupled_pip};
use fingertrack_core::rigid::rotate_about;
use fingertrack_core::thumb::ThumbAngles;
use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::TAU;

/// The joint configuration of every finger of a hand at one instant (hand coordinates).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HandAngles {
    /// Parallel to [`SimHand::long_fingers`]; radians.
    pub long: Vec<LongFingerAngles>,
    pub thumb: Option<ThumbAngles>,
}

/// Which part of the calibration a frame belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationPhase {
    /// Straight, spread long fingers swing up and down about their MCPs; the straight thumb is still.
    Sprawl,
    /// Long fingers straight and still; the straight thumb circles about its CMC.
    ThumbCircle,
    /// Optional: long fingers and the thumb's base still; the thumb bends at its
    /// MCP between 0 and 50°, the IP nearly straight.
    ThumbBend,
    /// Optional DIP hold and curl, part a: one long finger at a time bends only its DIP (0…70°)
    /// while its middle phalanx is held straight (the hand-therapy "blocking" exercise); the
    /// finger's own DIP law is overridden by the hold. MCPs still, the other fingers straight.
    DipHold,
    /// Optional DIP hold and curl, part b: all long fingers curl (hook fist) PIP 0…110° with the DIP
    /// following each finger's own law, MCPs still.
    Curl,
    /// Optional contact step, last: finger pads pressed on a table, then thumb–finger
    /// pinches ([`crate::contact::ContactMotion`]).
    Contact,
}

/// Rotation of a (unit) vector by a rotation vector ω (axis ω/|ω|, angle |ω|).
pub(crate) fn rotate_by(v: DVec3, omega: DVec3) -> DVec3 {
    let angle = omega.length();
    if angle < 1e-15 { v } else { rotate_about(v, omega / angle, angle) }
}

/// The calibration motion: phase 1 (4/7 of the time, 8 s of the default 14 s) the straight long
/// fingers at their spread abduction swing their MCP flexion between −25° and +60° at ~0.5 Hz,
/// slightly out of phase with each other, while the straight thumb rests; phase 2 the straight long
/// fingers are held still at the swing's centre (17.5°) and the straight thumb's metacarpal
/// direction runs 2.3–2.8 times around a cone of 25–30° half-angle about its rest direction, its
/// plane normal carried along by the smallest rotation (the nail keeps facing the same way). Each
/// phase starts and ends at rest (smooth 0.6–0.8 s ramps of the amplitudes).
///
/// An optional phase 3 ([`CalibrationMotion::with_thumb_bend`], `bend_s` seconds after the
/// circling, 0 by default): the long fingers stay still, the thumb's metacarpal rests at its rest
/// direction and plane, and its MCP flexion runs 25°·(1 − cos 2πf τ) (0…50°, a whole number of cycles at
/// about 0.4–0.5 Hz, starting and ending at 0), the IP held at 5–12°.
///
/// An optional phase 4 ([`CalibrationMotion::with_curl`], `curl_s` seconds after phase 3, 0 by
/// default), MCPs still at the swing's centre throughout, thumb at rest: (a) in its first half
/// ([`CalibrationPhase::DipHold`]) each long finger in turn (index first, an equal share each)
/// bends only its DIP by 35°·(1 − cos 2πf τ) (0…[`HOLD_DIP_DEG`] = 70°, whole cycles at about 0.5–0.7 Hz) with its
/// PIP held at 0 — the hold overrides a realistic finger's DIP law ([`CalibrationMotion::dip_held`])
/// — the other fingers straight; (b) in its second half ([`CalibrationPhase::Curl`]) every long
/// finger's PIP runs 55°·(1 − cos 2πf τ) (0…[`CURL_PIP_DEG`] = 110°, whole cycles at about 0.2–0.3 Hz) with the DIP
/// coupled by the hand's law (a realistic hand replaces it by its own).
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationMotion {
    /// Duration of phase 1 and of phases 1 + 2, s.
    pub sprawl_s: f64,
    pub duration_s: f64,
    /// Duration of the optional phase 3 (after `duration_s`), s; 0 = none.
    pub bend_s: f64,
    /// Phase 3: MCP bending frequency (Hz) and the IP angle held (rad).
    pub bend_hz: f64,
    pub bend_ip: f64,
    /// Duration of the optional phase 4 (after phase 3), s; 0 = none. Its first half is the DIP
    /// hold (one finger after the other), its second the curl.
    pub curl_s: f64,
    /// Phase 4: DIP-hold and curl frequencies (Hz).
    pub hold_hz: f64,
    pub curl_hz: f64,
    /// Swing centre and amplitude of the MCP flexion (rad), frequency (Hz), per-finger phases.
    pub flexion_center: f64,
    pub flexion_amplitude: f64,
    pub swing_hz: f64,
    pub swing_phase: Vec<f64>,
    /// Cone half-angle (rad), number of turns, starting azimuth.
    pub cone_half_angle: f64,
    pub turns: f64,
    pub azimuth0: f64,
    spread: Vec<f64>,
}

impl CalibrationMotion {
    pub fn new(hand: &SimHand, duration_s: f64, rng: &mut Rng) -> CalibrationMotion {
        let swing_hz = rng.range(0.45, 0.55);
        let phase0 = rng.range(0.0, TAU);
        let swing_phase = hand.long_fingers.iter().map(|_| phase0 + rng.normal_clamped(0.0, 0.2, 2.0)).collect();
        CalibrationMotion {
            sprawl_s: duration_s * 4.0 / 7.0,
            duration_s,
            flexion_center: hand.calibration_flexion_deg.to_radians(),
            flexion_amplitude: 42.5f64.to_radians(),
            swing_hz,
            swing_phase,
            cone_half_angle: rng.range(25.0, 30.0).to_radians(),
            turns: rng.range(2.3, 2.8),
            azimuth0: rng.range(0.0, TAU),
            spread: hand.long_fingers.iter().map(|(f, _)| hand.spread_of(*f).to_radians()).collect(),
            bend_s: 0.0,
            bend_hz: 0.0,
            bend_ip: 0.0,
            curl_s: 0.0,
            hold_hz: 0.0,
            curl_hz: 0.0,
        }
    }

    /// Adds phase 4, the DIP hold and the curl, of `curl_s` seconds in all (0 = none). Its random
    /// draws come after the other phases', so those stay the same.
    pub fn with_curl(mut self, curl_s: f64, rng: &mut Rng) -> CalibrationMotion {
        self.hold_hz = rng.range(0.5, 0.7);
        self.curl_hz = rng.range(0.2, 0.3);
        self.curl_s = curl_s.max(0.0);
        self
    }

    /// Start of phase 4 (s).
    fn curl_start(&self) -> f64 {
        self.duration_s + self.bend_s
    }

    /// Where in phase 4 the time `t` lies: `Some((Some(k), τ, T))` in the DIP hold of long finger
    /// `k` (τ into its share T), `Some((None, τ, T))` in the curl, `None` outside phase 4.
    fn curl_part(&self, n_long: usize, t: f64) -> Option<(Option<usize>, f64, f64)> {
        if self.curl_s <= 0.0 || t < self.curl_start() {
            return None;
        }
        let tau = (t - self.curl_start()).min(self.curl_s);
        let hold_s = 0.5 * self.curl_s;
        if tau < hold_s && n_long > 0 {
            let share = hold_s / n_long as f64;
            let k = ((tau / share) as usize).min(n_long - 1);
            return Some((Some(k), tau - k as f64 * share, share));
        }
        Some((None, tau - hold_s, self.curl_s - hold_s))
    }

    /// The long finger (index into [`SimHand::long_fingers`]) whose middle phalanx is held at time
    /// `t` (phase 4a): its DIP is the motion's, not its own law's.
    pub fn dip_held(&self, n_long: usize, t: f64) -> Option<usize> {
        self.curl_part(n_long, t).and_then(|p| p.0)
    }

    /// Adds phase 3, the thumb MCP bending, of `bend_s` seconds (0 = none). Its random draws
    /// come after phase 1 and 2's, so those stay the same.
    pub fn with_thumb_bend(mut self, bend_s: f64, rng: &mut Rng) -> CalibrationMotion {
        self.bend_hz = rng.range(0.4, 0.5);
        self.bend_ip = rng.range(5.0, 12.0).to_radians();
        self.bend_s = bend_s.max(0.0);
        self
    }

    /// Total duration of the calibration, s (phases 1–4).
    pub fn total_s(&self) -> f64 {
        self.duration_s + self.bend_s + self.curl_s
    }

    pub fn phase(&self, t: f64) -> CalibrationPhase {
        if self.curl_s > 0.0 && t >= self.curl_start() {
            let hold = t - self.curl_start() < 0.5 * self.curl_s;
            return if hold { CalibrationPhase::DipHold } else { CalibrationPhase::Curl };
        }
        if t < self.sprawl_s {
            CalibrationPhase::Sprawl
        } else if self.bend_s > 0.0 && t >= self.duration_s {
            CalibrationPhase::ThumbBend
        } else {
            CalibrationPhase::ThumbCircle
        }
    }

    /// The metacarpal direction and plane normal of the circling thumb, or the bending one.
    fn thumb_at(&self, rest: &ThumbAngles, t: f64) -> ThumbAngles {
        if self.curl_s > 0.0 && t >= self.curl_start() {
            return *rest;
        }
        if self.bend_s > 0.0 && t >= self.duration_s {
            let tau = (t - self.duration_s).min(self.bend_s);
            // Whole cycles only (at least one), so the bending ends at MCP 0.
            let cycles = (self.bend_s * self.bend_hz).round().max(1.0);
            let mcp = 25f64.to_radians() * (1.0 - (TAU * cycles * tau / self.bend_s).cos());
            let ramp = (0.5f64).min(self.bend_s / 4.0);
            let ip = self.bend_ip * window(tau, 0.0, self.bend_s, ramp);
            return ThumbAngles { mcp, ip, ..*rest };
        }
        let circle_s = self.duration_s - self.sprawl_s;
        let tau = t - self.sprawl_s;
        if tau <= 0.0 || circle_s <= 0.0 {
            return *rest;
        }
        let ramp = (0.8f64).min(circle_s / 4.0);
        let theta = self.cone_half_angle * window(tau, 0.0, circle_s, ramp);
        let az = self.azimuth0 + TAU * self.turns * tau / circle_s;
        let a0 = rest.metacarpal_direction;
        let n0 = rest.plane_normal;
        let v0 = n0.cross(a0);
        let (s, c) = az.sin_cos();
        let e = n0 * c + v0 * s;
        // Smallest rotation taking a0 toward e by θ: axis a0 × e (unit, since e ⟂ a0).
        let axis = a0.cross(e);
        ThumbAngles {
            plane_normal: rotate_about(n0, axis, theta),
            metacarpal_direction: rotate_about(a0, axis, theta),
            mcp: 0.0,
            ip: 0.0,
        }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let sprawl_ramp = (0.6f64).min(self.sprawl_s / 4.0);
        let w = window(t, 0.0, self.sprawl_s, sprawl_ramp);
        let mut long: Vec<LongFingerAngles> = (0..hand.long_fingers.len())
            .map(|i| LongFingerAngles {
                mcp_flexion: self.flexion_center + self.flexion_amplitude * w * (TAU * self.swing_hz * t + self.swing_phase[i]).sin(),
                mcp_abduction: self.spread[i],
                pip: 0.0,
                dip: 0.0,
            })
            .collect();
        if let Some((held, tau, share)) = self.curl_part(long.len(), t) {
            match held {
                Some(k) => {
                    let cycles = (share * self.hold_hz).round().max(1.0);
                    long[k].dip = HOLD_DIP_DEG.to_radians() * 0.5 * (1.0 - (TAU * cycles * tau / share).cos());
                }
                None => {
                    let cycles = (share * self.curl_hz).round().max(1.0);
                    let pip = 0.5 * CURL_PIP_DEG.to_radians() * (1.0 - (TAU * cycles * tau / share).cos());
                    for (a, (_, geom)) in long.iter_mut().zip(&hand.long_fingers) {
                        a.pip = pip;
                        a.dip = curl_dip(hand, geom, pip);
                    }
                }
            }
        }
        HandAngles { long, thumb: hand.thumb_rest.as_ref().map(|rest| self.thumb_at(rest, t)) }
    }
}

/// Per-long-finger free-motion signals.
#[derive(Clone, Debug, PartialEq)]
struct FingerSignals {
    curl: Wave,
    open_flexion: Wave,
    fist_flexion: Wave,
    abduction: Wave,
    spread: f64,
    dip_max: f64,
}

/// Free motion for tracking. A shared open–close cycle g(t) ∈ [0, 1] (0.15–0.22 Hz) reaches a flat
/// hand (g = 0: every long finger straight, DIP = PIP = 0) and a fist (g = 1) once per cycle; in
/// between each finger curls on its own, c = g + 0.9·g(1 − g)·u(t). Per long finger: DIP = c·DIP_max
/// (DIP_max ≤ 70°, lowered if needed so that the coupled PIP stays ≤ 110°), PIP = coupled_pip(DIP)
/// (the hand follows the model exactly), MCP flexion = (1 − c)·(10 ± 30°) + c·(75 ± 10°) (so
/// −20…85°; in a fist the tips curl behind the MCPs), abduction = spread ± 10°. Thumb: MCP 0…50°,
/// IP −10…70° (half following g, half on their own), metacarpal direction and plane turned together
/// by a wandering rotation of up to ±15° about two axes across the thumb and ±8° of twist.
#[derive(Clone, Debug, PartialEq)]
pub struct FreeMotion {
    pub grip: Cycle,
    fingers: Vec<FingerSignals>,
    thumb_mcp: Wave,
    thumb_ip: Wave,
    thumb_swing: [Wave; 3],
}

/// Core's [`coupled_pip`] with its bisection stopped once the bracket no longer changes
/// (after ~60 of its 200 halvings): the same number to the last bit, about three times faster.
/// The simulator evaluates it for every finger of every frame.
pub fn coupled_pip_fast(geom: &LongFingerGeometry, coupling: &Coupling, dip: f64) -> f64 {
    if dip <= 0.0 {
        return 0.0;
    }
    // The chain constants and the residual exactly as core writes them.
    let [l1, l2, l3d] = geom.lengths;
    let l3 = l3d + geom.tip_offset;
    let (s0, k12, k23, k13) = (l1 * l1 + l2 * l2 + l3 * l3, 2.0 * l1 * l2, 2.0 * l2 * l3, 2.0 * l1 * l3);
    let r = geom.straight_distance();
    let qmax = (0..=100).map(|i| coupling.pip_per_dip(i as f64 / 100.0)).fold(0.0, f64::max) * 1.01;
    let k23_cos_dip = k23 * dip.cos();
    let h = |b: f64| {
        let d2 = s0 + k12 * b.cos() + k23_cos_dip + k13 * (dip + b).cos();
        let d = (d2.max(0.0).sqrt() / r).min(1.0);
        b - coupling.pip_per_dip(d) * dip
    };
    let (mut lo, mut hi) = (0.0, qmax * dip);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let (l0, h0) = (lo, hi);
        if h(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if lo == l0 && hi == h0 {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The DIP (radians, at most [`MAX_DIP_DEG`]) whose PIP coupled by the hand's law is `pip`: the
/// curl's DIP on a model hand (bisection; a realistic hand replaces it by its own law).
fn curl_dip(hand: &SimHand, geom: &LongFingerGeometry, pip: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, MAX_DIP_DEG.to_radians());
    if pip <= 0.0 {
        return 0.0;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if coupled_pip_fast(geom, &hand.coupling, mid) < pip {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The DIP angle the calibration's DIP hold reaches (degrees; blocked DIP flexion, hand-facts.md:
/// active DIP range 80–90°).
pub const HOLD_DIP_DEG: f64 = 70.0;

/// The PIP angle the calibration's curl reaches (degrees): a hook fist with the finger tips pressed
/// into the fingers' base crease, the MCPs straight, bends the PIPs to their active limit —
/// AAOS means 102–108° by finger, "averaging about 110°" in a clinical examination text (see
/// docs/method.md, "Phalanx proportions").
pub const CURL_PIP_DEG: f64 = 110.0;

/// Upper limit of the free motion's PIP angle.
pub const MAX_PIP_DEG: f64 = 110.0;
/// Upper limit of the free motion's DIP angle.
pub const MAX_DIP_DEG: f64 = 70.0;

/// The largest DIP angle (radians, a multiple of 0.5°, at most [`MAX_DIP_DEG`]) such that every
/// smaller one keeps the coupled PIP at most [`MAX_PIP_DEG`].
pub fn max_dip(hand: &SimHand, geom: &LongFingerGeometry) -> f64 {
    let mut dip_max = 0.0;
    for k in 1..=(2.0 * MAX_DIP_DEG) as u32 {
        let dip = (k as f64 * 0.5).to_radians();
        if coupled_pip(geom, &hand.coupling, dip) > MAX_PIP_DEG.to_radians() {
            break;
        }
        dip_max = dip;
    }
    dip_max
}

impl FreeMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> FreeMotion {
        let grip = Cycle::random(rng, 0.15, 0.22);
        let fingers = hand
            .long_fingers
            .iter()
            .map(|(f, geom)| {
                let dip_max = max_dip(hand, geom);
                FingerSignals {
                    curl: Wave::random(rng, 2, 0.15, 0.5),
                    open_flexion: Wave::random(rng, 3, 0.1, 0.6),
                    fist_flexion: Wave::random(rng, 2, 0.1, 0.4),
                    abduction: Wave::random(rng, 2, 0.1, 0.5),
                    spread: hand.spread_of(*f).to_radians(),
                    dip_max,
                }
            })
            .collect();
        FreeMotion {
            grip,
            fingers,
            thumb_mcp: Wave::random(rng, 2, 0.1, 0.5),
            thumb_ip: Wave::random(rng, 2, 0.1, 0.5),
            thumb_swing: [Wave::random(rng, 2, 0.1, 0.4), Wave::random(rng, 2, 0.1, 0.4), Wave::random(rng, 2, 0.1, 0.3)],
        }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let g = self.grip.value(t);
        let long = hand
            .long_fingers
            .iter()
            .zip(&self.fingers)
            .map(|((_, geom), s)| {
                let c = g + 0.9 * g * (1.0 - g) * s.curl.value(t);
                let dip = c * s.dip_max;
                let pip = coupled_pip_fast(geom, &hand.coupling, dip);
                let open = (10.0 + 30.0 * s.open_flexion.value(t)).to_radians();
                let fist = (75.0 + 10.0 * s.fist_flexion.value(t)).to_radians();
                LongFingerAngles {
                    mcp_flexion: (1.0 - c) * open + c * fist,
                    mcp_abduction: s.spread + 10f64.to_radians() * s.abduction.value(t),
                    pip,
                    dip,
                }
            })
            .collect();
        let thumb = hand.thumb_rest.as_ref().map(|rest| {
            let a0 = rest.metacarpal_direction;
            let n0 = rest.plane_normal;
            let v0 = n0.cross(a0);
            let omega = n0 * (15f64.to_radians() * self.thumb_swing[0].value(t))
                + v0 * (15f64.to_radians() * self.thumb_swing[1].value(t))
                + a0 * (8f64.to_radians() * self.thumb_swing[2].value(t));
            let cm = 0.5 * g + 0.25 * (1.0 + self.thumb_mcp.value(t));
            let ci = 0.5 * g + 0.25 * (1.0 + self.thumb_ip.value(t));
            ThumbAngles {
                plane_normal: rotate_by(n0, omega),
                metacarpal_direction: rotate_by(a0, omega),
                mcp: (50.0 * cm).to_radians(),
                ip: (-10.0 + 80.0 * ci).to_radians(),
            }
        });
        HandAngles { long, thumb }
    }
}

/// The hand target's path through the room: a base pose (target at (0, 0, 1000) mm, the hand's
/// back facing up, x along a random heading), translation wandering within ±150 mm (x, y) and
/// ±100 mm (z), rotation wandering by a rotation vector of up to 0.35 rad per room axis (at most
/// ~35° in all), 0.08–0.3 Hz. Fixed at the base pose when `moving` is false.
#[derive(Clone, Debug, PartialEq)]
pub struct RoomMotion {
    pub base: RigidTransform,
    pub moving: bool,
    translation: [Wave; 3],
    translation_amplitude: [f64; 3],
    rotation: [Wave; 3],
    rotation_amplitude: f64,
}

impl RoomMotion {
    pub fn new(hand: &SimHand, moving: bool, rng: &mut Rng) -> RoomMotion {
        let heading = rng.range(0.0, TAU);
        let hand_base = DMat3::from_rotation_z(heading);
        // Target → room = (hand → room) ∘ (target → hand).
        let rotation = hand_base * hand.mounting.rotation.transpose();
        let base = RigidTransform::new(rotation, DVec3::new(0.0, 0.0, 1000.0));
        let mut wave = || Wave::random(rng, 2, 0.08, 0.3);
        RoomMotion {
            base,
            moving,
            translation: [wave(), wave(), wave()],
            translation_amplitude: [150.0, 150.0, 100.0],
            rotation: [wave(), wave(), wave()],
            rotation_amplitude: 0.35,
        }
    }

    /// Target → room at time `t`.
    pub fn target_pose(&self, t: f64) -> RigidTransform {
        if !self.moving {
            return self.base;
        }
        let d = DVec3::new(
            self.translation_amplitude[0] * self.translation[0].value(t),
            self.translation_amplitude[1] * self.translation[1].value(t),
            self.translation_amplitude[2] * self.translation[2].value(t),
        );
        let omega = DVec3::new(self.rotation[0].value(t), self.rotation[1].value(t), self.rotation[2].value(t)) * self.rotation_amplitude;
        let wander = DMat3::from_quat(DQuat::from_scaled_axis(omega));
        RigidTransform::new(wander * self.base.rotation, self.base.translation + d)
    }
}

/// Two hands of one user held side by side in front of them, palms down, fingers forward: the
/// right hand (index 0) on the user's right, the left hand (index 1) on their left, so that the
/// thumbs face each other. The pair wanders through the room around (0, 0, 1000) mm (±100 mm
/// forward and sideways, ±80 mm up and down, 0.08–0.3 Hz) at a random heading, each hand turning
/// on its own by a rotation vector of up to 0.25 rad per room axis; the gap between them follows
/// an open–close cycle (0.1–0.15 Hz): the closest pair of markers of the two hands is
/// `gap_mm.0` apart when the cycle closes (30 mm) and `gap_mm.1` (150 mm) when it opens. The
/// sideways offset that gives this gap is solved per frame from the hands' configurations
/// (bisection), never letting the hands' markers or joints overlap sideways.
#[derive(Clone, Debug, PartialEq)]
pub struct PairMotion {
    pub heading: f64,
    pub gap: Cycle,
    pub gap_mm: (f64, f64),
    centre: [Wave; 3],
    centre_amplitude: [f64; 3],
    turn: [[Wave; 3]; 2],
    turn_amplitude: f64,
}

impl PairMotion {
    pub fn new(rng: &mut Rng) -> PairMotion {
        let heading = rng.range(0.0, TAU);
        let gap = Cycle::random(rng, 0.1, 0.15);
        let mut wave = || Wave::random(rng, 2, 0.08, 0.3);
        let centre = [wave(), wave(), wave()];
        let turn = [[wave(), wave(), wave()], [wave(), wave(), wave()]];
        PairMotion { heading, gap, gap_mm: (30.0, 150.0), centre, centre_amplitude: [100.0, 100.0, 80.0], turn, turn_amplitude: 0.25 }
    }

    /// The wanted distance (mm) between the closest markers of the two hands at `t`.
    pub fn gap_at(&self, t: f64) -> f64 {
        self.gap_mm.0 + (self.gap_mm.1 - self.gap_mm.0) * self.gap.value(t)
    }

    /// The sideways unit vector of the pair (room coordinates): from the right hand toward the left.
    pub fn sideways(&self) -> DVec3 {
        DMat3::from_rotation_z(self.heading) * DVec3::Y
    }

    /// Hand → room of both hands at `t`, given each hand's markers and its markers plus joints
    /// (hand coordinates).
    pub fn hand_poses(&self, t: f64, markers: [&[DVec3]; 2], points: [&[DVec3]; 2]) -> [RigidTransform; 2] {
        let base = DMat3::from_rotation_z(self.heading);
        let c = DVec3::new(0.0, 0.0, 1000.0)
            + base * DVec3::new(
                self.centre_amplitude[0] * self.centre[0].value(t),
                self.centre_amplitude[1] * self.centre[1].value(t),
                self.centre_amplitude[2] * self.centre[2].value(t),
            );
        let rotation = |k: usize| {
            let w = DVec3::new(self.turn[k][0].value(t), self.turn[k][1].value(t), self.turn[k][2].value(t)) * self.turn_amplitude;
            DMat3::from_quat(DQuat::from_scaled_axis(w)) * base
        };
        let r = [rotation(0), rotation(1)];
        let y = self.sideways();
        // Room positions with both hand origins at the centre; the right hand then moves by −Δ/2·y,
        // the left by +Δ/2·y.
        let room = |k: usize, ps: &[DVec3]| ps.iter().map(|p| r[k] * *p + c).collect::<Vec<_>>();
        let (right_m, left_m) = (room(0, markers[0]), room(1, markers[1]));
        let (right_p, left_p) = (room(0, points[0]), room(1, points[1]));
        let reach_right = right_p.iter().map(|p| p.dot(y)).fold(f64::MIN, f64::max);
        let reach_left = left_p.iter().map(|p| p.dot(y)).fold(f64::MAX, f64::min);
        let delta0 = reach_right - reach_left;
        let closest = |delta: f64| {
            let mut d = f64::MAX;
            for a in &right_m {
                for b in &left_m {
                    d = d.min((*b - *a + y * delta).length());
                }
            }
            d
        };
        let want = self.gap_at(t);
        let (mut lo, mut hi) = (delta0, delta0 + want);
        if closest(lo) >= want {
            hi = lo;
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if closest(mid) < want {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        [RigidTransform::new(r[0], c - y * (0.5 * hi)), RigidTransform::new(r[1], c + y * (0.5 * hi))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::model_hand;
    use fingertrack_core::CouplingLaw;
    use fingertrack_core::Side;
    use fingertrack_core::long_finger::forward;

    fn hand() -> SimHand {
        model_hand(Side::Right, 1.0, 6.0, [10.0, 7.0], &mut Rng::new(21))
    }

    #[test]
    fn calibration_swing_covers_the_range_in_phase_one_only() {
        let h = hand();
        let m = CalibrationMotion::new(&h, 14.0, &mut Rng::new(3));
        assert!((m.sprawl_s - 8.0).abs() < 1e-12);
        for i in 0..4 {
            let (mut lo, mut hi) = (f64::MAX, f64::MIN);
            let mut crossings = 0;
            let mut prev = None;
            for k in 0..(8.0 * 240.0) as usize {
                let t = k as f64 / 240.0;
                let a = m.angles(&h, t).long[i];
                assert_eq!((a.pip, a.dip), (0.0, 0.0));
                assert!((a.mcp_abduction - h.spread_deg[i].to_radians()).abs() < 1e-15);
                lo = lo.min(a.mcp_flexion);
                hi = hi.max(a.mcp_flexion);
                let above = a.mcp_flexion > m.flexion_center;
                if prev.is_some_and(|p| p != above) {
                    crossings += 1;
                }
                prev = Some(above);
            }
            assert!(lo.to_degrees() < -23.0 && lo.to_degrees() >= -25.0 - 1e-9, "{}", lo.to_degrees());
            assert!(hi.to_degrees() > 58.0 && hi.to_degrees() <= 60.0 + 1e-9, "{}", hi.to_degrees());
            // ~0.5 Hz for 8 s: 4 swings, 8 crossings of the centre (±1 at the windowed ends).
            assert!((6..=10).contains(&crossings), "{crossings}");
        }
        // Phase 2: fingers still at the centre; the thumb straight.
        for k in 0..100 {
            let t = 8.0 + k as f64 * 0.06;
            let a = m.angles(&h, t);
            for f in &a.long {
                assert!((f.mcp_flexion - m.flexion_center).abs() < 1e-15);
            }
            let th = a.thumb.unwrap();
            assert_eq!((th.mcp, th.ip), (0.0, 0.0));
        }
    }

    #[test]
    fn thumb_circles_a_cone_with_the_nail_facing_one_way() {
        let h = hand();
        let m = CalibrationMotion::new(&h, 14.0, &mut Rng::new(4));
        let rest = h.thumb_rest.unwrap();
        let (a0, n0) = (rest.metacarpal_direction, rest.plane_normal);
        let v0 = n0.cross(a0);
        let mut max_cone: f64 = 0.0;
        let mut unwrapped = 0.0;
        let mut prev_az: Option<f64> = None;
        for k in 0..=(6.0 * 600.0) as usize {
            let t = 8.0 + k as f64 / 600.0;
            let th = m.angles(&h, t).thumb.unwrap();
            let a = th.metacarpal_direction;
            assert!((a.length() - 1.0).abs() < 1e-12 && th.plane_normal.dot(a).abs() < 1e-12);
            let cone = a.dot(a0).clamp(-1.0, 1.0).acos();
            max_cone = max_cone.max(cone);
            // The nail side stays within the cone angle of its rest direction.
            assert!(th.plane_normal.cross(a).dot(v0) > (cone + 1e-9).cos() - 1e-12);
            if cone > 5f64.to_radians() {
                let az = a.dot(v0).atan2(a.dot(n0));
                if let Some(p) = prev_az {
                    let mut d: f64 = az - p;
                    d = (d + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI;
                    unwrapped += d;
                }
                prev_az = Some(az);
            }
        }
        assert!((25.0..=30.0).contains(&max_cone.to_degrees()), "{}", max_cone.to_degrees());
        // 2.3–2.8 turns in all, of which the ramps (cone < 5°) take a little.
        let turns = unwrapped.abs() / TAU;
        assert!((1.9..2.9).contains(&turns), "{turns}");
    }

    /// Phase 3 bends only the thumb's MCP, through 0…50° and back to 0, its base at rest; without
    /// it phases 1–2 are unchanged (same draws) and no frame is in phase 3.
    #[test]
    fn thumb_bend_phase_bends_only_the_mcp() {
        let h = hand();
        let plain = CalibrationMotion::new(&h, 14.0, &mut Rng::new(7));
        let mut rng = Rng::new(7);
        let bend = CalibrationMotion::new(&h, 14.0, &mut rng).with_thumb_bend(4.0, &mut rng);
        assert_eq!(plain.total_s(), 14.0);
        assert_eq!(bend.total_s(), 18.0);
        assert_eq!(plain.phase(16.0), CalibrationPhase::ThumbCircle);
        for k in 0..1400 {
            let t = k as f64 * 0.01;
            assert_eq!(plain.angles(&h, t), bend.angles(&h, t), "t {t}");
        }
        let rest = h.thumb_rest.unwrap();
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for k in 0..=400 {
            let t = 14.0 + k as f64 * 0.01;
            assert_eq!(bend.phase(t), CalibrationPhase::ThumbBend);
            let a = bend.angles(&h, t);
            for f in &a.long {
                assert!((f.mcp_flexion - bend.flexion_center).abs() < 1e-15);
            }
            let th = a.thumb.unwrap();
            assert_eq!((th.metacarpal_direction, th.plane_normal), (rest.metacarpal_direction, rest.plane_normal));
            assert!((0.0..=12.0 + 1e-9).contains(&th.ip.to_degrees()));
            lo = lo.min(th.mcp.to_degrees());
            hi = hi.max(th.mcp.to_degrees());
        }
        assert!(lo.abs() < 1e-9 && hi > 49.0 && hi <= 50.0 + 1e-9, "{lo} {hi}");
        let end = bend.angles(&h, 18.0).thumb.unwrap();
        assert!(end.mcp.abs() < 1e-9 && end.ip.abs() < 1e-9);
    }

    /// Phase 4: in its first half each long finger in turn bends only its DIP 0…70° (PIP 0, the
    /// hold overriding the law), the others straight; in its second half every PIP runs 0…100°
    /// with the DIP coupled; the MCPs stay at the swing's centre and the thumb at rest; phases 1–3
    /// are unchanged by it.
    #[test]
    fn curl_phase_holds_each_dip_then_curls() {
        let h = hand();
        let n = h.long_fingers.len();
        let mut rng = Rng::new(9);
        let plain = CalibrationMotion::new(&h, 14.0, &mut rng).with_thumb_bend(4.0, &mut rng);
        let mut rng = Rng::new(9);
        let curl = CalibrationMotion::new(&h, 14.0, &mut rng).with_thumb_bend(4.0, &mut rng).with_curl(16.0, &mut rng);
        assert_eq!(curl.total_s(), 34.0);
        for k in 0..1800 {
            let t = k as f64 * 0.01;
            assert_eq!(plain.angles(&h, t), curl.angles(&h, t), "t {t}");
            assert_eq!(curl.dip_held(n, t), None);
        }
        let mut dip_hi = vec![0.0f64; n];
        let mut pip_hi = 0.0f64;
        for k in 0..=1600 {
            let t = 18.0 + k as f64 * 0.01;
            let a = curl.angles(&h, t);
            assert_eq!(a.thumb, h.thumb_rest);
            for f in &a.long {
                assert!((f.mcp_flexion - curl.flexion_center).abs() < 1e-15);
            }
            if t < 26.0 {
                assert_eq!(curl.phase(t), CalibrationPhase::DipHold);
                let held = curl.dip_held(n, t).unwrap();
                assert_eq!(held, (((t - 18.0) / 2.0) as usize).min(n - 1), "t {t}");
                for (i, f) in a.long.iter().enumerate() {
                    assert_eq!(f.pip, 0.0);
                    if i == held {
                        dip_hi[i] = dip_hi[i].max(f.dip.to_degrees());
                    } else {
                        assert_eq!(f.dip, 0.0);
                    }
                }
            } else if t > 26.0 {
                assert_eq!(curl.phase(t), CalibrationPhase::Curl);
                assert_eq!(curl.dip_held(n, t), None);
                let pip = a.long[0].pip;
                assert!(a.long.iter().all(|f| f.pip == pip && f.dip >= 0.0 && f.dip < pip.max(1e-9) + 1e-12));
                pip_hi = pip_hi.max(pip.to_degrees());
            }
        }
        assert!(dip_hi.iter().all(|d| *d > 69.0 && *d <= 70.0 + 1e-9), "{dip_hi:?}");
        assert!(pip_hi > CURL_PIP_DEG - 1.0 && pip_hi <= CURL_PIP_DEG + 1e-9, "{pip_hi}");
    }

    #[test]
    fn free_motion_ranges_fists_and_flat_hands() {
        let h = hand();
        let m = FreeMotion::new(&h, &mut Rng::new(5));
        let (mut fists, mut flats) = (0, 0);
        let mut prev = 0;
        let mut range = [[f64::MAX, f64::MIN]; 4];
        for k in 0..(20 * 120) {
            let t = k as f64 / 120.0;
            let a = m.angles(&h, t);
            let mut all_behind = true;
            let mut all_straight = true;
            for (i, (f, geom)) in h.long_fingers.iter().enumerate() {
                let l = a.long[i];
                let deg = [l.mcp_flexion, l.mcp_abduction, l.pip, l.dip].map(f64::to_degrees);
                assert!((-20.0 - 1e-9..=85.0 + 1e-9).contains(&deg[0]), "{f} flexion {}", deg[0]);
                assert!((deg[1] - h.spread_deg[i]).abs() <= 10.0 + 1e-9);
                assert!((0.0..=MAX_PIP_DEG + 1e-9).contains(&deg[2]), "{f} pip {}", deg[2]);
                assert!((0.0..=MAX_DIP_DEG + 1e-9).contains(&deg[3]), "{f} dip {}", deg[3]);
                for (r, d) in range.iter_mut().zip(deg) {
                    r[0] = r[0].min(d);
                    r[1] = r[1].max(d);
                }
                // The coupling holds: PIP = q(d)·DIP with d from the marker distance.
                let p = forward(geom, &l);
                let d = (p.marker - geom.mcp).length() / geom.straight_distance();
                assert!((l.pip - h.coupling.pip_per_dip(d.min(1.0)) * l.dip).abs() < 1e-9);
                all_behind &= (p.tip - geom.mcp).dot(geom.neutral) < 0.0;
                all_straight &= deg[3] < 1.0;
            }
            let state = if all_behind {
                1
            } else if all_straight {
                -1
            } else {
                0
            };
            if state != 0 && state != prev {
                if state == 1 {
                    fists += 1
                } else {
                    flats += 1
                }
                prev = state;
            }
            let th = a.thumb.unwrap();
            assert!((0.0..=50.0 + 1e-9).contains(&th.mcp.to_degrees()));
            assert!((-10.0 - 1e-9..=70.0 + 1e-9).contains(&th.ip.to_degrees()));
            let rest = h.thumb_rest.unwrap();
            assert!(th.metacarpal_direction.dot(rest.metacarpal_direction) > 23f64.to_radians().cos());
        }
        assert!(fists >= 2 && flats >= 2, "fists {fists}, flat hands {flats}");
        // The ranges are used, not just allowed.
        assert!(range[0][0] < -5.0 && range[0][1] > 80.0, "{:?}", range[0]);
        assert!(range[3][1] > 60.0 && range[2][1] > 80.0, "{range:?}");
    }

    #[test]
    fn the_fast_coupled_pip_is_cores_to_the_last_bit() {
        let mut rng = Rng::new(17);
        for k in 0..2000 {
            let h = crate::hand::model_hand(fingertrack_core::Side::Right, rng.range(0.7, 1.3), rng.range(0.0, 12.0), [10.0, 7.0], &mut rng);
            let geom = &h.long_fingers[k % 4].1;
            let coupling = [Coupling::Paper, Coupling::Constant { ratio: 1.5 }, Coupling::Quadratic { c0: 0.5, c1: 1.0, c2: 0.8 }][k % 3];
            let dip = if k % 50 == 0 { 0.0 } else { rng.range(-0.1, 1.4) };
            assert_eq!(coupled_pip_fast(geom, &coupling, dip).to_bits(), coupled_pip(geom, &coupling, dip).to_bits(), "dip {dip}");
        }
    }

    #[test]
    fn room_motion_stays_in_its_box_and_is_fixed_when_asked() {
        let h = hand();
        let moving = RoomMotion::new(&h, true, &mut Rng::new(6));
        let still = RoomMotion::new(&h, false, &mut Rng::new(6));
        let mut max_angle: f64 = 0.0;
        for k in 0..3000 {
            let t = k as f64 * 0.02;
            let p = moving.target_pose(t);
            assert!(p.is_proper(1e-9));
            let d = p.translation - DVec3::new(0.0, 0.0, 1000.0);
            assert!(d.x.abs() <= 150.0 && d.y.abs() <= 150.0 && d.z.abs() <= 100.0);
            let rel = p.rotation * moving.base.rotation.transpose();
            let angle = ((rel.x_axis.x + rel.y_axis.y + rel.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
            assert!(angle.to_degrees() <= 0.35f64.to_degrees() * 3f64.sqrt() + 1e-9);
            max_angle = max_angle.max(angle);
            assert_eq!(still.target_pose(t), still.base);
        }
        assert!(max_angle.to_degrees() > 15.0, "{}", max_angle.to_degrees());
        // The base pose puts the back of the hand up: hand z in room coordinates is room z.
        let hand_pose = moving.base.compose(&h.mounting);
        assert!((hand_pose.rotation.z_axis - DVec3::Z).length() < 1e-12);
    }
}
