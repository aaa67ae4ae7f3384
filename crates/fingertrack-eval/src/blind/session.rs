//! A calibration session as a person does it, written from docs/calibration.md ("The steps, in
//! order") alone: every step as the page tells the user to do it, with human timing, imperfect
//! fingers, tremor and transitions. Joint angles and the hand's pose in the room over time; the
//! recorder ([`super::record`]) turns them into DTrack frames.
//!
//! Nothing here comes from the calibration code or the simulator's own calibration motions: the
//! numbers are this module's reading of the page and of hand anatomy (hand-facts.md: ranges of
//! motion, inter-finger spread).

use fingertrack_core::RigidTransform;
use fingertrack_core::long_finger::LongFingerAngles;
use fingertrack_core::rigid::rotate_about;
use fingertrack_core::thumb::ThumbAngles;
use fingertrack_sim::{Rng, SimHand};
use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::TAU;

/// The seven steps of docs/calibration.md, in the page's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Step {
    FingerSprawl,
    ThumbCircling,
    ThumbBending,
    TipHold,
    Curl,
    TipPress,
    Pinch,
}

impl Step {
    pub const ALL: [Step; 7] = [Step::FingerSprawl, Step::ThumbCircling, Step::ThumbBending, Step::TipHold, Step::Curl, Step::TipPress, Step::Pinch];
    /// The optional steps in the page's order.
    pub const OPTIONAL: [Step; 5] = [Step::ThumbBending, Step::TipHold, Step::Curl, Step::TipPress, Step::Pinch];

    /// The step's name as docs/calibration.md writes it.
    pub fn name(self) -> &'static str {
        match self {
            Step::FingerSprawl => "finger sprawl",
            Step::ThumbCircling => "thumb circling",
            Step::ThumbBending => "thumb bending",
            Step::TipHold => "finger tip hold",
            Step::Curl => "finger curl",
            Step::TipPress => "tip press",
            Step::Pinch => "pinch",
        }
    }
}

/// How one person does the session: the variability matrix's knobs.
#[derive(Clone, Debug, PartialEq)]
pub struct Manner {
    /// After the sprawl the fingers drift back to a natural, narrow spread.
    pub spread_relaxed: bool,
    /// During the tip hold the fingers not held rest relaxed (PIP 12–30°), not straight.
    pub others_relaxed: bool,
    /// Rests between steps (s), drawn per gap in this range; `None`: only the transitions.
    pub rests_s: Option<(f64, f64)>,
    /// This optional step is done twice in a row (with a rest between).
    pub repeat: Option<Step>,
    /// The optional steps in this order (default the page's order).
    pub order: Vec<Step>,
    /// The hand travels through the room (tens of cm, tens of degrees) between steps.
    pub room_moves: bool,
    /// Pace: 1 normal, > 1 faster (every period divided by it), < 1 slower.
    pub pace: f64,
    /// Which optional steps are done at all (the required two always are).
    pub optional: Vec<Step>,
}

impl Default for Manner {
    fn default() -> Self {
        Manner { spread_relaxed: false, others_relaxed: false, rests_s: None, repeat: None, order: Step::OPTIONAL.to_vec(), room_moves: false, pace: 1.0, optional: Step::OPTIONAL.to_vec() }
    }
}

/// What a hand is doing at one instant: true joint angles (the DIP as the finger really has it)
/// and the hand frame → room.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub long: [LongFingerAngles; 4],
    /// Thumb: metacarpal tilt away from its rest direction (radians) and the direction of the
    /// tilt (radians about the rest direction), roll about the metacarpal, MCP and IP flexion.
    pub thumb: [f64; 5],
    pub hand: RigidTransform,
    /// The long finger the other hand holds (tip hold): its tremor is damped.
    pub held: Option<usize>,
}

/// A segment of the session's timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub t0: f64,
    pub t1: f64,
    /// The step this segment performs (`None`: a transition or a rest).
    pub step: Option<Step>,
    kind: Kind,
}

#[derive(Clone, Debug, PartialEq)]
enum Kind {
    /// Blend from the pose at the end of the previous segment to the start of the next.
    Blend,
    /// Stay relaxed where the hand is.
    Rest,
    Sprawl { cycles: usize, lo: f64, hi: f64, lag: [f64; 4], straight_pip: [f64; 4] },
    Circle { circles: usize, cone: f64, flex: f64 },
    Bend { bends: usize, max_mcp: f64 },
    Hold { bends: usize, max_dip: f64, others_pip: [f64; 4] },
    Curl { cycles: usize, max_pip: f64, mcp: f64 },
    Press { order: Vec<usize>, rocks: usize, table: DVec3, heading: f64 },
    Pinch { fingers: Vec<usize>, flex: [f64; 2] },
}

/// One person's whole session on one hand.
#[derive(Clone, Debug)]
pub struct Session {
    pub hand: SimHand,
    pub segments: Vec<Segment>,
    /// Per step instance, the room pose the hand is held at (room moves change it).
    places: Vec<RigidTransform>,
    spread: [f64; 4],
    relaxed_spread: [f64; 4],
    spread_relaxed: bool,
    pace: f64,
    tremor: Tremor,
    /// End of the required motion (sprawl and circling) in session time (s).
    pub required_end_s: f64,
    /// The press's table height (room z, mm).
    pub table_z: f64,
}

/// Physiological tremor (8–12 Hz, a fraction of a degree) and slow drift (< 0.5 Hz) of every joint
/// and of the hand.
#[derive(Clone, Debug)]
struct Tremor {
    joint: Vec<[(f64, f64, f64); 3]>,
    hand: [(f64, f64, f64); 6],
}

impl Tremor {
    fn new(rng: &mut Rng) -> Tremor {
        let mut wave = |lo: f64, hi: f64, amp: f64| (rng.range(lo, hi), rng.range(0.0, TAU), amp * rng.range(0.6, 1.2));
        let joint = (0..14).map(|_| [wave(8.0, 12.0, 0.15f64.to_radians()), wave(0.1, 0.4, 0.8f64.to_radians()), wave(0.5, 1.5, 0.3f64.to_radians())]).collect();
        let hand = [wave(0.1, 0.3, 3.0), wave(0.1, 0.3, 3.0), wave(0.1, 0.3, 3.0), wave(8.0, 11.0, 0.1), wave(0.1, 0.3, 1.0f64.to_radians()), wave(0.1, 0.3, 1.0f64.to_radians())];
        Tremor { joint, hand }
    }

    fn joint(&self, j: usize, t: f64) -> f64 {
        self.joint[j].iter().map(|(f, p, a)| a * (TAU * f * t + p).sin()).sum()
    }

    fn hand_at(&self, t: f64) -> (DVec3, DVec3) {
        let v = |i: usize| self.hand[i].2 * (TAU * self.hand[i].0 * t + self.hand[i].1).sin();
        (DVec3::new(v(0) + v(3), v(1), v(2)), DVec3::new(v(4), v(5), 0.0))
    }
}

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// 0 → 1 → 0 over one cycle, smooth at both ends.
fn bump(x: f64) -> f64 {
    0.5 - 0.5 * (TAU * x).cos()
}

fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The room pose of a hand held in the air: palm down, fingers along room +x, dorsal up (room z).
fn in_air(at: DVec3, yaw: f64, pitch: f64, roll: f64) -> RigidTransform {
    let r = DMat3::from_rotation_z(yaw) * DMat3::from_rotation_y(pitch) * DMat3::from_rotation_x(roll);
    RigidTransform::new(r, at)
}

fn lerp_rigid(a: &RigidTransform, b: &RigidTransform, w: f64) -> RigidTransform {
    let qa = DQuat::from_mat3(&a.rotation);
    let qb = DQuat::from_mat3(&b.rotation);
    RigidTransform::new(DMat3::from_quat(qa.slerp(qb, w)), a.translation.lerp(b.translation, w))
}

fn lerp_pose(a: &Pose, b: &Pose, w: f64) -> Pose {
    let mut p = *a;
    for k in 0..4 {
        let (x, y) = (a.long[k], b.long[k]);
        p.long[k] = LongFingerAngles {
            mcp_flexion: x.mcp_flexion + (y.mcp_flexion - x.mcp_flexion) * w,
            mcp_abduction: x.mcp_abduction + (y.mcp_abduction - x.mcp_abduction) * w,
            pip: x.pip + (y.pip - x.pip) * w,
            dip: x.dip + (y.dip - x.dip) * w,
        };
    }
    for i in 0..5 {
        p.thumb[i] = a.thumb[i] + (b.thumb[i] - a.thumb[i]) * w;
    }
    p.hand = lerp_rigid(&a.hand, &b.hand, w);
    p
}

impl Session {
    /// The session of one person (`rng` draws the person's own way of doing it) on `hand`.
    pub fn new(hand: &SimHand, manner: &Manner, rng: &mut Rng) -> Session {
        let pace = manner.pace;
        // "Spread the fingers wide": 60–85 % of the maximal inter-finger angles (hand-facts.md
        // B 2b: index–middle 17°, middle–ring 14°, ring–little 32°), the middle finger as it is.
        let w = rng.range(0.6, 0.85);
        let spread = [17.0 * w, 0.0, -14.0 * w, -(14.0 + 32.0) * w * 0.8].map(|a: f64| deg(a + rng.range(-1.5, 1.5)));
        let relaxed_spread = [deg(rng.range(1.0, 4.0)), 0.0, deg(-rng.range(1.0, 4.0)), deg(-rng.range(4.0, 9.0))];
        let home = in_air(DVec3::new(rng.range(-100.0, 100.0), rng.range(-100.0, 100.0), rng.range(1050.0, 1250.0)), deg(rng.range(-20.0, 20.0)), deg(rng.range(-10.0, 10.0)), deg(rng.range(-10.0, 10.0)));
        let mut s = Session {
            hand: hand.clone(),
            segments: Vec::new(),
            places: Vec::new(),
            spread,
            relaxed_spread,
            spread_relaxed: manner.spread_relaxed,
            pace,
            tremor: Tremor::new(rng),
            required_end_s: 0.0,
            table_z: home.translation.z - rng.range(250.0, 350.0),
        };
        let mut t = 0.0;
        let mut place = home;
        // A moment of stillness before the first step, as a person gets ready.
        s.push(&mut t, 0.8, None, Kind::Rest, place);
        let mut steps = vec![Step::FingerSprawl, Step::ThumbCircling];
        for st in &manner.order {
            if manner.optional.contains(st) {
                steps.push(*st);
                if manner.repeat == Some(*st) {
                    steps.push(*st);
                }
            }
        }
        for (i, st) in steps.iter().enumerate() {
            if i > 0 {
                let transition = rng.range(0.6, 1.0) / pace;
                if manner.room_moves {
                    let d = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-0.4, 0.4)).normalize() * rng.range(150.0, 400.0);
                    let mut to = home.translation + d;
                    to.z = to.z.max(s.table_z + 200.0);
                    place = in_air(to, deg(rng.range(-40.0, 40.0)), deg(rng.range(-25.0, 25.0)), deg(rng.range(-30.0, 30.0)));
                    s.push(&mut t, transition + rng.range(0.8, 1.5), None, Kind::Blend, place);
                } else {
                    s.push(&mut t, transition, None, Kind::Blend, place);
                }
                if let Some((lo, hi)) = manner.rests_s {
                    s.push(&mut t, rng.range(lo, hi), None, Kind::Rest, place);
                    s.push(&mut t, 0.5 / pace, None, Kind::Blend, place);
                }
            }
            let kind = match st {
                Step::FingerSprawl => Kind::Sprawl {
                    cycles: 5,
                    lo: deg(-rng.range(15.0, 25.0)),
                    hi: deg(rng.range(48.0, 60.0)),
                    lag: [0.0, 0.02, 0.04, 0.07].map(|l| l + rng.range(0.0, 0.03)),
                    straight_pip: [0; 4].map(|_| deg(rng.range(2.0, 7.0))),
                },
                Step::ThumbCircling => Kind::Circle { circles: 4, cone: deg(rng.range(20.0, 28.0)), flex: deg(rng.range(2.0, 8.0)) },
                Step::ThumbBending => Kind::Bend { bends: 5, max_mcp: deg(rng.range(45.0, 55.0)) },
                Step::TipHold => Kind::Hold {
                    bends: 3,
                    max_dip: deg(rng.range(65.0, 75.0)),
                    others_pip: [0; 4].map(|_| deg(if manner.others_relaxed { rng.range(12.0, 30.0) } else { rng.range(2.0, 6.0) })),
                },
                Step::Curl => Kind::Curl { cycles: 4, max_pip: deg(rng.range(98.0, 108.0)), mcp: deg(rng.range(5.0, 15.0)) },
                Step::TipPress => Kind::Press { order: vec![1, 2, 3, 4, 0], rocks: 3, table: DVec3::new(place.translation.x + 60.0, place.translation.y, s.table_z), heading: deg(rng.range(-15.0, 15.0)) },
                Step::Pinch => Kind::Pinch { fingers: vec![0, 1, 2, 3], flex: [deg(rng.range(30.0, 40.0)), deg(rng.range(35.0, 50.0))] },
            };
            let duration = s.duration(&kind, rng);
            s.push(&mut t, duration, Some(*st), kind, place);
            if *st == Step::ThumbCircling && s.required_end_s == 0.0 {
                s.required_end_s = t;
            }
        }
        s.push(&mut t, 0.8 / pace, None, Kind::Blend, place);
        s.push(&mut t, 1.0, None, Kind::Rest, place);
        s
    }

    fn push(&mut self, t: &mut f64, d: f64, step: Option<Step>, kind: Kind, place: RigidTransform) {
        self.segments.push(Segment { t0: *t, t1: *t + d, step, kind });
        self.places.push(place);
        *t += d;
    }

    /// Seconds a step takes at this person's pace.
    fn duration(&self, kind: &Kind, rng: &mut Rng) -> f64 {
        let p = self.pace;
        match kind {
            Kind::Sprawl { cycles, .. } => *cycles as f64 * rng.range(1.6, 2.0) / p,
            Kind::Circle { circles, .. } => *circles as f64 * rng.range(2.2, 2.8) / p,
            Kind::Bend { bends, .. } => *bends as f64 * rng.range(1.4, 1.8) / p,
            Kind::Hold { bends, .. } => 4.0 * (*bends as f64 * rng.range(1.2, 1.5) + 1.0) / p,
            Kind::Curl { cycles, .. } => *cycles as f64 * rng.range(2.8, 3.4) / p,
            Kind::Press { order, rocks, .. } => order.len() as f64 * (*rocks as f64 * rng.range(1.1, 1.4) + 1.6) / p,
            Kind::Pinch { fingers, .. } => fingers.len() as f64 * rng.range(3.2, 3.8) / p,
            Kind::Blend | Kind::Rest => 0.0,
        }
    }

    /// Session length (s).
    pub fn total_s(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.t1)
    }

    /// The step being done at time `t`, if any.
    pub fn step_at(&self, t: f64) -> Option<Step> {
        self.segments.iter().find(|s| t >= s.t0 && t < s.t1).and_then(|s| s.step)
    }

    /// During the pinch, the long finger (0 = index) whose pad the thumb's touches at `t`.
    pub fn pinch_contact(&self, t: f64) -> Option<usize> {
        let seg = self.segments.iter().find(|s| t >= s.t0 && t < s.t1)?;
        let Kind::Pinch { fingers, .. } = &seg.kind else { return None };
        let u = (t - seg.t0) / (seg.t1 - seg.t0);
        let n = fingers.len() as f64;
        let j = ((u * n) as usize).min(fingers.len() - 1);
        let v = u * n - j as f64;
        (0.27..0.78).contains(&v).then_some(fingers[j])
    }

    /// The hand's pose at session time `t` (s), tremor included.
    pub fn pose(&self, t: f64) -> Pose {
        let i = self.segments.iter().position(|s| t < s.t1).unwrap_or(self.segments.len() - 1);
        let mut p = self.pose_in(i, t, 0);
        for k in 0..4 {
            let damp = if p.held == Some(k) { 0.3 } else { 1.0 };
            let a = &mut p.long[k];
            a.mcp_flexion += self.tremor.joint(3 * k, t) * damp;
            a.pip += self.tremor.joint(3 * k + 1, t) * 0.7 * damp;
            a.dip += self.tremor.joint(3 * k + 2, t) * 0.5;
        }
        p.thumb[3] += self.tremor.joint(12, t);
        p.thumb[4] += self.tremor.joint(13, t) * 0.7;
        let (dx, dr) = self.tremor.hand_at(t);
        let r = DMat3::from_rotation_x(dr.x) * DMat3::from_rotation_y(dr.y);
        // Contact steps: the pad is on the table or on the other pad, so the hand does not drift.
        let contact = matches!(self.segments[i].kind, Kind::Press { .. } | Kind::Pinch { .. });
        if contact {
            // Pressed on the table or on the other pad: the joints' tremor is held down.
            let still = self.pose_in(i, t, 0);
            for j in 3..5 {
                p.thumb[j] = still.thumb[j] + (p.thumb[j] - still.thumb[j]) * 0.3;
            }
            for k in 0..4 {
                let a = &mut p.long[k];
                let q = still.long[k];
                a.mcp_flexion = q.mcp_flexion + (a.mcp_flexion - q.mcp_flexion) * 0.3;
                a.pip = q.pip + (a.pip - q.pip) * 0.3;
                a.dip = q.dip + (a.dip - q.dip) * 0.3;
            }
        } else {
            p.hand = RigidTransform::new(p.hand.rotation * r, p.hand.translation + dx);
        }
        p
    }

    /// The pose of segment `i` at `t` (no tremor). `depth` stops blends from recursing forever.
    fn pose_in(&self, i: usize, t: f64, depth: usize) -> Pose {
        let seg = &self.segments[i];
        let place = self.places[i];
        let u = ((t - seg.t0) / (seg.t1 - seg.t0).max(1e-9)).clamp(0.0, 1.0);
        let h = &self.hand;
        let spread = if self.spread_relaxed && !matches!(seg.kind, Kind::Sprawl { .. }) { self.relaxed_spread } else { self.spread };
        let relaxed = |k: usize, mcp: f64, pip: f64| self.real(k, LongFingerAngles { mcp_flexion: mcp, mcp_abduction: spread[k], pip, dip: 0.0 });
        let rest_thumb = [0.0, 0.0, 0.0, deg(8.0), deg(10.0)];
        match &seg.kind {
            Kind::Blend | Kind::Rest if depth > 1 => Pose { long: [0, 1, 2, 3].map(|k| relaxed(k, deg(15.0), deg(15.0))), thumb: rest_thumb, hand: place, held: None },
            Kind::Blend => {
                let a = if i > 0 { self.pose_in(i - 1, self.segments[i - 1].t1, depth + 1) } else { self.pose_in(i, t, depth + 2) };
                let b = if i + 1 < self.segments.len() { self.pose_in(i + 1, self.segments[i + 1].t0, depth + 1) } else { a };
                lerp_pose(&a, &b, smooth(u))
            }
            Kind::Rest => {
                // Relaxed: where the previous step left it, eased toward a loose open hand.
                let a = if i > 0 { self.pose_in(i - 1, self.segments[i - 1].t1, depth + 1) } else { self.pose_in(i, t, depth + 2) };
                let loose = Pose { long: [0, 1, 2, 3].map(|k| relaxed(k, deg(15.0), deg(15.0))), thumb: rest_thumb, hand: a.hand, held: None };
                let mut p = lerp_pose(&a, &loose, smooth(((t - seg.t0) / 0.6).min(1.0)) * 0.5);
                p.hand = place;
                if i > 0 && matches!(self.segments[i - 1].kind, Kind::Press { .. } | Kind::Pinch { .. }) {
                    p.hand = a.hand;
                }
                p
            }
            Kind::Sprawl { cycles, lo, hi, lag, straight_pip } => {
                let n = *cycles as f64;
                let long = [0, 1, 2, 3].map(|k| {
                    let x = (u * n - lag[k]).max(0.0);
                    // Up first (hyperextension) then down: start from a mid pose.
                    let mid = 0.5 * (lo + hi);
                    let amp = 0.5 * (hi - lo) * if k == 3 { 0.92 } else { 1.0 };
                    let mcp = mid + amp * (TAU * x).sin() * smooth(u * n * 2.0) * smooth((n - u * n) * 2.0);
                    relaxed(k, mcp, straight_pip[k])
                });
                Pose { long, thumb: [0.0, 0.0, 0.0, deg(5.0), deg(6.0)], hand: place, held: None }
            }
            Kind::Circle { circles, cone, flex } => {
                let n = *circles as f64;
                let ramp = smooth(u * n * 3.0) * smooth((n - u * n) * 3.0);
                let az = TAU * u * n;
                let cone_now = cone * ramp * (1.0 + 0.08 * (TAU * u * n * 0.5).sin());
                let long = [0, 1, 2, 3].map(|k| relaxed(k, deg(12.0), deg(4.0)));
                Pose { long, thumb: [cone_now, az, 0.0, *flex, flex * 1.2], hand: place, held: None }
            }
            Kind::Bend { bends, max_mcp } => {
                let n = *bends as f64;
                let mcp = max_mcp * bump(u * n);
                let long = [0, 1, 2, 3].map(|k| relaxed(k, deg(12.0), deg(4.0)));
                Pose { long, thumb: [deg(1.0), 0.0, 0.0, mcp, deg(4.0) + 0.08 * mcp], hand: place, held: None }
            }
            Kind::Hold { bends, max_dip, others_pip } => {
                // Four fingers in turn; each: 0.5 s to take hold, the bends, 0.5 s to let go.
                let per = 1.0 / 4.0;
                let f = ((u / per) as usize).min(3);
                let v = (u - f as f64 * per) / per;
                let dur = (seg.t1 - seg.t0) * per;
                let (a, b) = (0.5 / dur.max(1.0), 1.0 - 0.5 / dur.max(1.0));
                let w = ((v - a) / (b - a)).clamp(0.0, 1.0);
                let long = [0, 1, 2, 3].map(|k| {
                    if k == f {
                        // Middle phalanx held straight by the other hand; only the tip bends.
                        let dip = max_dip * bump(w * *bends as f64);
                        LongFingerAngles { mcp_flexion: deg(10.0), mcp_abduction: spread[k], pip: deg(1.0), dip }
                    } else {
                        relaxed(k, deg(12.0), others_pip[k])
                    }
                });
                Pose { long, thumb: rest_thumb, hand: place, held: Some(f) }
            }
            Kind::Curl { cycles, max_pip, mcp } => {
                let n = *cycles as f64;
                let long = [0, 1, 2, 3].map(|k| relaxed(k, *mcp, deg(3.0) + (max_pip - deg(3.0)) * bump(u * n - 0.02 * k as f64)));
                Pose { long, thumb: rest_thumb, hand: place, held: None }
            }
            Kind::Press { order, rocks, table, heading } => self.press(u, order, *rocks, *table, *heading, &spread),
            Kind::Pinch { fingers, flex } => self.pinch(u, fingers, *flex, &spread, place),
        }
        .clamped(h)
    }

    /// The finger's true angles: its own DIP for the PIP asked (the anatomy's law).
    fn real(&self, k: usize, a: LongFingerAngles) -> LongFingerAngles {
        let mut r = self.hand.realise(k, &a);
        if self.hand.anatomy.is_none() {
            // A model hand: the DIP the paper's coupling gives about ⅔ of the PIP.
            r.dip = a.pip * 2.0 / 3.0;
        }
        r
    }

    /// The thumb's configuration for pose angles `[tilt, direction, roll, mcp, ip]`.
    pub fn thumb_configuration(&self, th: &[f64; 5]) -> Option<ThumbAngles> {
        let rest = self.hand.thumb_rest?;
        let a0 = rest.metacarpal_direction;
        let n0 = rest.plane_normal;
        let v0 = n0.cross(a0);
        let axis = n0 * th[1].cos() + v0 * th[1].sin();
        let a = rotate_about(a0, axis, th[0]);
        let n = rotate_about(rotate_about(n0, axis, th[0]), a, th[2]);
        Some(ThumbAngles { plane_normal: n, metacarpal_direction: a, mcp: th[3], ip: th[4] })
    }

    /// Pad sphere of a finger in hand coordinates: centre, outer direction, dorsal direction of
    /// the outer phalanx, radius. Finger 0 = thumb, 1–4 = index..little.
    pub fn pad(&self, finger: usize, p: &Pose) -> (DVec3, DVec3, DVec3, f64) {
        use fingertrack_core::Finger;
        if finger == 0 {
            let cfg = self.thumb_configuration(&p.thumb).expect("thumb");
            let pose = self.hand.thumb_pose(&cfg).expect("thumb");
            let r = self.hand.tip_radius(Finger::Thumb);
            (pose.tip - pose.outer_direction * r, pose.outer_direction, pose.nail_direction, r)
        } else {
            let k = finger - 1;
            let pose = self.hand.long_pose_as_given(k, &p.long[k]);
            let r = self.hand.tip_radius(self.hand.long_fingers[k].0);
            (pose.tip - pose.outer_direction * r, pose.outer_direction, -pose.outer_palmar, r)
        }
    }

    pub fn marker_offset(&self, finger: usize) -> f64 {
        if finger == 0 { self.hand.thumb.map_or(6.0, |t| t.tip_offset) } else { self.hand.long_fingers[finger - 1].1.tip_offset }
    }

    /// The tip press: for each finger in `order` (1–4 long, 0 thumb) the hand comes down until the
    /// pad touches the table, rocks the pad from flat to as steep as the marker allows (the marker
    /// sits ahead of the finger end and must stay above the table), and lifts off.
    fn press(&self, u: f64, order: &[usize], rocks: usize, table: DVec3, heading: f64, spread: &[f64; 4]) -> Pose {
        let n = order.len() as f64;
        let j = ((u * n) as usize).min(order.len() - 1);
        let v = u * n - j as f64;
        let share = 1.0 / (rocks as f64 * 1.25 + 1.6);
        let up_t = 1.0 - 0.6 * share;
        let p = self.press_one(order[j], v, rocks, table, heading, spread);
        if v > up_t && j + 1 < order.len() {
            // Lifting off, the hand turns to the next finger.
            let next = self.press_one(order[j + 1], 0.0, rocks, table, heading, spread);
            return lerp_pose(&p, &next, smooth((v - up_t) / (1.0 - up_t)));
        }
        p
    }

    /// One finger's press at `v` (0–1) of its share: 0.6 s coming down, the rocks, 0.6 s lifting.
    fn press_one(&self, finger: usize, v: f64, rocks: usize, table: DVec3, heading: f64, spread: &[f64; 4]) -> Pose {
        use fingertrack_core::Finger;
        let r = self.hand.tip_radius(if finger == 0 { Finger::Thumb } else { self.hand.long_fingers[finger - 1].0 });
        let s = r + self.marker_offset(finger);
        // Steepest pitch with the marker centre ≥ 2.5 mm above the table.
        let steep = ((r - 2.5) / s).clamp(0.0, 1.0).asin().min(deg(60.0)) - deg(1.0);
        let flat = deg(2.0);
        let share = 1.0 / (rocks as f64 * 1.25 + 1.6);
        let (down, up_t) = (0.6 * share, 1.0 - 0.6 * share);
        let w = ((v - down) / (up_t - down)).clamp(0.0, 1.0);
        // Flat → steep → flat, `rocks` times.
        let beta = flat + (steep - flat) * bump(w * rocks as f64);
        // The hand stays about level (5° nose down): the pressing finger bends by the pitch, the
        // other long fingers are lifted off the table, the thumb held away from it.
        let theta = (beta - deg(10.0)).max(0.0);
        let mut p = Pose {
            long: [0, 1, 2, 3].map(|k| {
                let (mcp, pip) = if finger == 0 {
                    (deg(70.0), deg(95.0))
                } else if k + 1 == finger {
                    (0.5 * theta, 0.5 * theta)
                } else {
                    (deg(-25.0), deg(5.0))
                };
                self.real(k, LongFingerAngles { mcp_flexion: mcp, mcp_abduction: spread[k], pip, dip: 0.0 })
            }),
            thumb: if finger == 0 { [deg(10.0), std::f64::consts::PI, 0.0, deg(10.0), deg(10.0)] } else { [deg(35.0), self.thumb_dorsal_direction(deg(35.0)), 0.0, deg(5.0), deg(5.0)] },
            hand: RigidTransform::IDENTITY,
            held: None,
        };
        let (c, a, up, _) = self.pad(finger, &p);
        let lift = 40.0 * (1.0 - smooth(v / down)) + 40.0 * smooth((v - up_t) / (1.0 - up_t));
        let hdir = DVec3::new(heading.cos(), heading.sin(), 0.0);
        // Hand rotation mapping the outer phalanx frame (a, up) onto the room's, pitched by
        // `beta` and rolled by `roll` about the phalanx.
        let frame = |x: DVec3, y: DVec3| {
            let y = (y - x * x.dot(y)).normalize();
            DMat3::from_cols(x, y, x.cross(y))
        };
        let rotation = |beta: f64, roll: f64| {
            let a_r = hdir * beta.cos() - DVec3::Z * beta.sin();
            let up_r = rotate_about(hdir * beta.sin() + DVec3::Z * beta.cos(), a_r, roll);
            frame(a_r, up_r) * frame(a, up).transpose()
        };
        // The hand rolls about the pressing phalanx as far as keeps every other pad highest off
        // the table (judged at the steepest pitch, where the hand is lowest).
        let others: Vec<(DVec3, f64)> = (0..5).filter(|f| *f != finger).map(|f| self.pad(f, &p)).map(|(x, _, _, rr)| (x, rr)).collect();
        let limit = if finger == 0 { 150.0 } else { 40.0 };
        let mut best = (f64::MIN, 0.0);
        for i in -15..=15 {
            let roll = deg(limit * i as f64 / 15.0);
            let rot = rotation(steep, roll);
            let clearance = others.iter().map(|(x, rr)| (rot * (*x - c)).z - rr).fold(f64::MAX, f64::min);
            // Prefer small rolls among near-equal clearances.
            let score = clearance.min(15.0) - 0.01 * (i as f64).abs();
            if score > best.0 {
                best = (score, roll);
            }
        }
        let rot = rotation(beta, best.1);
        // The pad rolls on the table as it is rocked (its centre moves by r per radian).
        let centre = table + DVec3::Z * (r + lift) + hdir * (2.0 * (v - 0.5) + r * (beta - flat));
        p.hand = RigidTransform::new(rot, centre - rot * c);
        p
    }

    /// The direction (pose angle 1) in which tilting the thumb by `tilt` raises its tip most
    /// toward the back of the hand.
    fn thumb_dorsal_direction(&self, tilt: f64) -> f64 {
        let mut best = (f64::MIN, 0.0);
        for i in 0..24 {
            let phi = TAU * i as f64 / 24.0;
            if let Some(cfg) = self.thumb_configuration(&[tilt, phi, 0.0, 0.0, 0.0])
                && let Some(t) = self.hand.thumb_pose(&cfg)
                && t.tip.z > best.0
            {
                best = (t.tip.z, phi);
            }
        }
        best.1
    }

    /// The pinch: the thumb's pad against each long finger's pad in turn, rolled a little. The
    /// finger takes a pinch pose; the thumb is solved to touch it (pads facing).
    fn pinch(&self, u: f64, fingers: &[usize], flex: [f64; 2], spread: &[f64; 4], place: RigidTransform) -> Pose {
        let n = fingers.len() as f64;
        let j = ((u * n) as usize).min(fingers.len() - 1);
        let v = u * n - j as f64;
        let p = self.pinch_one(fingers[j], v, flex, spread, place);
        if v > 0.8 && j + 1 < fingers.len() {
            let next = self.pinch_one(fingers[j + 1], 0.0, flex, spread, place);
            return lerp_pose(&p, &next, smooth((v - 0.8) / 0.2));
        }
        p
    }

    /// One pinch at `v` (0–1): 0–0.25 closing, 0.25–0.8 touching and rolling, 0.8–1 opening.
    fn pinch_one(&self, k: usize, v: f64, flex: [f64; 2], spread: &[f64; 4], place: RigidTransform) -> Pose {
        let roll = if (0.25..0.8).contains(&v) { (TAU * (v - 0.25) / 0.55).sin() } else { 0.0 };
        let extra = [deg(8.0), deg(12.0), deg(18.0), deg(28.0)][k];
        let long = [0, 1, 2, 3].map(|i| {
            let (mcp, pip) = if i == k { (flex[0] + extra + deg(4.0) * roll, flex[1] + extra * 0.5 - deg(3.0) * roll) } else { (deg(20.0), deg(25.0)) };
            self.real(i, LongFingerAngles { mcp_flexion: mcp, mcp_abduction: if i == k { deg(4.0) + deg(2.0) * roll } else { spread[i] * 0.5 }, pip, dip: 0.0 })
        });
        let mut p = Pose { long, thumb: [deg(35.0), std::f64::consts::PI * 0.9, 0.0, deg(25.0), deg(15.0)], hand: place, held: None };
        if roll != 0.0 {
            // Start from the unrolled pinch, so that the thumb rolls from one contact smoothly.
            p.thumb = self.pinch_one(k, 0.25, flex, spread, place).thumb;
            self.solve_thumb(&mut p, k + 1, deg(5.0) * roll, false);
        } else {
            self.solve_thumb(&mut p, k + 1, 0.0, true);
        }
        let open = if v < 0.25 { 1.0 - smooth(v / 0.25) } else if v > 0.8 { smooth((v - 0.8) / 0.2) } else { 0.0 };
        if open > 0.0 {
            let mut away = p;
            away.thumb[0] *= 0.75;
            away.thumb[3] *= 0.6;
            p = lerp_pose(&p, &away, open);
        }
        p
    }

    /// Solves the thumb's five angles so that its pad touches finger `f`'s (distance of the pad
    /// centres = sum of radii) with the pads facing each other; `roll` turns the thumb's contact
    /// a little. Small Levenberg–Marquardt on forward kinematics. Returns the gap left (mm).
    #[allow(clippy::needless_range_loop)] // small dense matrices, indexed as in the maths
    fn solve_thumb(&self, p: &mut Pose, f: usize, roll: f64, search: bool) -> f64 {
        let target = self.pad(f, p);
        let residual = |th: &[f64; 5]| -> [f64; 5] {
            let q = Pose { thumb: *th, ..*p };
            let (c, a, up, r) = self.pad(0, &q);
            let d = target.0 - c;
            let dist = d.length();
            let n = d / dist.max(1e-9);
            // Pads face: the contact direction leaves each pad on its palmar side, a little ahead.
            let want_t = (-up * 0.85 + a * 0.3).normalize();
            let want_f = (-target.2 * 0.85 + target.1 * 0.3).normalize();
            let e1 = n - want_t;
            let e2 = -n - want_f;
            [(dist - (r + target.3)) * 100.0, e1.length() * 2.0, e2.length() * 2.0, (th[2] - roll) * 2.0, (th[4] - deg(15.0)) * 0.5]
        };
        let cost = |r: &[f64; 5]| r.iter().map(|v| v * v).sum::<f64>();
        // A coarse search for the start, then Levenberg–Marquardt.
        let mut x = p.thumb;
        let mut r = residual(&x);
        for ti in (1..=6).filter(|_| search) {
            for di in 0..12 {
                for mi in 0..3 {
                    let y = [deg(10.0 * ti as f64), TAU * di as f64 / 12.0, roll, deg(20.0 * mi as f64), deg(15.0)];
                    let ry = residual(&y);
                    if cost(&ry) < cost(&r) {
                        x = y;
                        r = ry;
                    }
                }
            }
        }
        let mut lambda = 1e-2;
        for _ in 0..80 {
            let mut jac = [[0.0; 5]; 5];
            for c in 0..5 {
                let mut y = x;
                y[c] += 1e-6;
                let ry = residual(&y);
                for i in 0..5 {
                    jac[i][c] = (ry[i] - r[i]) / 1e-6;
                }
            }
            let mut jtj = [[0.0; 5]; 5];
            let mut jtr = [0.0; 5];
            for a in 0..5 {
                for b in 0..5 {
                    jtj[a][b] = (0..5).map(|i| jac[i][a] * jac[i][b]).sum();
                }
                jtr[a] = (0..5).map(|i| jac[i][a] * r[i]).sum();
            }
            for a in 0..5 {
                jtj[a][a] *= 1.0 + lambda;
                jtj[a][a] += 1e-9;
            }
            let Some(step) = solve5(jtj, jtr) else { break };
            let mut y = x;
            for c in 0..5 {
                y[c] -= step[c];
            }
            y[0] = y[0].clamp(0.0, deg(60.0));
            y[3] = y[3].clamp(deg(-10.0), deg(60.0));
            y[4] = y[4].clamp(deg(-10.0), deg(80.0));
            let ry = residual(&y);
            if cost(&ry) < cost(&r) {
                x = y;
                r = ry;
                lambda *= 0.3;
                if cost(&r) < 1e-10 {
                    break;
                }
            } else {
                lambda *= 10.0;
            }
        }
        p.thumb = x;
        r[0] / 100.0
    }
}

/// Solves a 5×5 system by Gaussian elimination with partial pivoting.
#[allow(clippy::needless_range_loop)]
fn solve5(mut a: [[f64; 5]; 5], mut b: [f64; 5]) -> Option<[f64; 5]> {
    for c in 0..5 {
        let piv = (c..5).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[piv][c].abs() < 1e-14 {
            return None;
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for i in c + 1..5 {
            let f = a[i][c] / a[c][c];
            for k in c..5 {
                a[i][k] -= f * a[c][k];
            }
            b[i] -= f * b[c];
        }
    }
    let mut x = [0.0; 5];
    for c in (0..5).rev() {
        x[c] = (b[c] - (c + 1..5).map(|k| a[c][k] * x[k]).sum::<f64>()) / a[c][c];
    }
    Some(x)
}

impl Pose {
    /// Joint angles kept inside the hand's range of motion (hand-facts.md B 2b).
    fn clamped(mut self, _h: &SimHand) -> Pose {
        for a in &mut self.long {
            a.mcp_flexion = a.mcp_flexion.clamp(deg(-30.0), deg(90.0));
            a.pip = a.pip.clamp(deg(-5.0), deg(110.0));
            a.dip = a.dip.clamp(deg(-10.0), deg(90.0));
        }
        self
    }
}
