//! Hard motions for checking marker identification: pinches, fists, crossing fingers,
//! and a mix of them with free motion. Each is a smooth function of time built from key poses of
//! the hand, blended by smooth windows; long fingers always follow the hand's coupling exactly
//! (PIP = `coupled_pip(DIP)`), so the model's inverse kinematics can in principle recover them.

pub use crate::gesture::{FlickMotion, GRASP_DIAMETERS_MM, GraspMotion, PointMotion};
use crate::hand::SimHand;
use crate::motion::{FreeMotion, HandAngles, MAX_PIP_DEG, max_dip};
use crate::rng::Rng;
use crate::signal::smoothstep;
pub use crate::thumb_search::{ThumbGoal, solve_thumb};
pub use crate::key_pose::{Excursion, FingerKey, KeyPose, ThumbKey, blend_angles};
use crate::key_pose::{KEY_VARIANTS, key_of, lerp, long_angles, spread};
use fingertrack_core::long_finger::{LongFingerAngles, LongFingerGeometry};
use fingertrack_core::Finger;
use glam::DVec3;

/// What the hand does while it is tracked.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Routine {
    /// [`FreeMotion`]: open–close cycles with every finger curling on its own.
    #[default]
    Free,
    /// [`PinchMotion`]: the thumb tip pad touches the index tip pad, then the middle's, in turn.
    Pinch,
    /// [`FistMotion`]: all fingers curl fully into a fist and open again.
    Fist,
    /// [`CrossingMotion`]: index and middle cross over each other and back.
    Crossing,
    /// [`MixedMotion`]: free, pinch, fist and crossing segments in turn.
    Mixed,
    /// [`PointMotion`]: the index points (straight), the other fingers curl.
    Point,
    /// [`GraspMotion`]: the fingers wrap cylinders of a few diameters.
    Grasp,
    /// [`FlickMotion`]: curled fingers flick straight fast, one after the other.
    Flick,
}

impl Routine {
    pub const ALL: [Routine; 8] =
        [Routine::Free, Routine::Pinch, Routine::Fist, Routine::Crossing, Routine::Mixed, Routine::Point, Routine::Grasp, Routine::Flick];

    pub fn name(self) -> &'static str {
        match self {
            Routine::Free => "free",
            Routine::Pinch => "pinch",
            Routine::Fist => "fist",
            Routine::Crossing => "crossing",
            Routine::Mixed => "mixed",
            Routine::Point => "point",
            Routine::Grasp => "grasp",
            Routine::Flick => "flick",
        }
    }

    pub fn from_name(name: &str) -> Option<Routine> {
        Routine::ALL.into_iter().find(|r| r.name() == name)
    }
}

impl std::fmt::Display for Routine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A routine made concrete for one hand: its joint angles as a function of time (s from the start
/// of tracking).
// Built once per hand and session: the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    Free(FreeMotion),
    Pinch(PinchMotion),
    Fist(FistMotion),
    Crossing(CrossingMotion),
    Mixed(MixedMotion),
    Point(PointMotion),
    Grasp(GraspMotion),
    Flick(FlickMotion),
}

/// RNG stream numbers (added to a hand's stream base) of the routines' motions. The free motion
/// keeps stream 3, the one it has always used.
const FREE_STREAM: u64 = 3;
const PINCH_STREAM: u64 = 11;
const FIST_STREAM: u64 = 12;
const CROSSING_STREAM: u64 = 13;
const POINT_STREAM: u64 = 14;
const GRASP_STREAM: u64 = 15;
const FLICK_STREAM: u64 = 16;

impl Motion {
    /// The motion of `routine` for `hand`, drawn from the seed's streams `stream_base + k`.
    pub fn new(routine: Routine, hand: &SimHand, seed: u64, stream_base: u64) -> Motion {
        let rng = |k: u64| Rng::stream(seed, stream_base + k);
        match routine {
            Routine::Free => Motion::Free(FreeMotion::new(hand, &mut rng(FREE_STREAM))),
            Routine::Pinch => Motion::Pinch(PinchMotion::new(hand, &mut rng(PINCH_STREAM))),
            Routine::Fist => Motion::Fist(FistMotion::new(hand, &mut rng(FIST_STREAM))),
            Routine::Crossing => Motion::Crossing(CrossingMotion::new(hand, &mut rng(CROSSING_STREAM))),
            Routine::Mixed => Motion::Mixed(MixedMotion {
                free: FreeMotion::new(hand, &mut rng(FREE_STREAM)),
                pinch: PinchMotion::new(hand, &mut rng(PINCH_STREAM)),
                fist: FistMotion::new(hand, &mut rng(FIST_STREAM)),
                crossing: CrossingMotion::new(hand, &mut rng(CROSSING_STREAM)),
                segment_s: MIXED_SEGMENT_S,
                transition_s: MIXED_TRANSITION_S,
            }),
            Routine::Point => Motion::Point(PointMotion::new(hand, &mut rng(POINT_STREAM))),
            Routine::Grasp => Motion::Grasp(GraspMotion::new(hand, &mut rng(GRASP_STREAM))),
            Routine::Flick => Motion::Flick(FlickMotion::new(hand, &mut rng(FLICK_STREAM))),
        }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        match self {
            Motion::Free(m) => m.angles(hand, t),
            Motion::Pinch(m) => m.angles(hand, t),
            Motion::Fist(m) => m.angles(hand, t),
            Motion::Crossing(m) => m.angles(hand, t),
            Motion::Mixed(m) => m.angles(hand, t),
            Motion::Point(m) => m.angles(hand, t),
            Motion::Grasp(m) => m.angles(hand, t),
            Motion::Flick(m) => m.angles(hand, t),
        }
    }
}


/// Pinching: from a relaxed open hand the thumb tip pad meets the pad of the index tip, then of
/// the middle tip, and so on in turn (2.4–2.8 s a pinch, held 0.5–0.7 s). At the hold the finger
/// ends are 15–20 mm apart (the two pads' thickness), the thumb end on the palmar side of the
/// other finger's end, the thumb tip marker 15–25 mm from the other finger's marker. The thumb
/// comes by an approach pose 25 mm farther out on the palmar side and leads the finger, so that
/// the markers of thumb and partner stay at least ~15 mm apart on the way. While the thumb
/// pinches the index, the other fingers are loosely extended; pinching the middle, the index is
/// lifted out of the way. The thumb's configuration at each pinch is found by a numeric search
/// ([`solve_thumb`]) within MCP 0…55°, IP −10…80° and a rotation of at most 75° of its rest
/// direction at the CMC (hand-facts.md B 2b: CMC palmar abduction up to 45–70°, radial 60°).
///
/// Only the positions are realistic, not the pads' orientation: the search asks for the thumb's
/// outer phalanx parallel to the partner's with the pads facing, but the model's planar thumb
/// cannot turn that far within the rotation limit (a real thumb pronates in opposition), so it
/// reaches the spot with its pad turned away by ~45–90°. The markers, which are all a tracker
/// sees, are where a pinch puts them.
#[derive(Clone, Debug, PartialEq)]
pub struct PinchMotion {
    pub excursion: Excursion,
    pub open: KeyPose,
    /// The pinch poses, used in turn (even: index, odd: middle).
    pub pinches: Vec<KeyPose>,
    /// Per pinch, the pose the thumb comes by: the same fingers, the thumb end
    /// [`APPROACH_MM`] farther out on the palmar side.
    pub approaches: Vec<KeyPose>,
    /// The finger each pinch pose meets.
    pub partners: Vec<Finger>,
    /// The finger-end distance each pinch pose was solved for (mm).
    pub distances_mm: Vec<f64>,
}

/// How far (mm) beyond the pinch distance the thumb's approach pose lies.
pub const APPROACH_MM: f64 = 25.0;


impl PinchMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> PinchMotion {
        let s = spread(hand);
        let excursion = Excursion { open_s: rng.range(0.4, 0.5), go_s: rng.range(0.75, 0.85), hold_s: rng.range(0.5, 0.7), back_s: rng.range(0.75, 0.85) };
        let relaxed = |rng: &mut Rng, i: usize| FingerKey {
            flexion: rng.range(10.0, 20.0).to_radians(),
            abduction: s[i],
            dip: rng.range(3.0, 8.0).to_radians(),
        };
        let open = KeyPose {
            long: [0, 1, 2, 3].map(|i| relaxed(rng, i)),
            thumb: ThumbKey { omega: DVec3::ZERO, mcp: 5f64.to_radians(), ip: 5f64.to_radians() },
        };
        let (mut pinches, mut approaches, mut partners, mut distances_mm) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for v in 0..KEY_VARIANTS {
            let partner = if v % 2 == 0 || hand.long_finger(Finger::Middle).is_none() { Finger::Index } else { Finger::Middle };
            let mut key = KeyPose {
                long: [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(15.0, 25.0).to_radians(), abduction: s[i], dip: rng.range(5.0, 10.0).to_radians() }),
                ..open
            };
            let li = partner.long_index().unwrap_or(0);
            key.long[li] = FingerKey {
                flexion: rng.range(30.0, 42.0).to_radians(),
                abduction: s[li] + rng.range(2.0, 5.0).to_radians(),
                dip: rng.range(8.0, 16.0).to_radians(),
            };
            if partner == Finger::Middle {
                key.long[0] = FingerKey { flexion: rng.range(-12.0, -5.0).to_radians(), abduction: s[0] + 4f64.to_radians(), dip: 0.0 };
            }
            let distance = rng.range(16.0, 19.0);
            if let (Some(_), Some(rest), Some(fk)) = (hand.thumb.as_ref(), hand.thumb_rest.as_ref(), hand.long_position(partner)) {
                let fgeom = &hand.long_fingers[fk].1;
                let p = hand.long_pose(fk, &long_angles(hand, fgeom, &key.long[li]));
                // The thumb end lies `distance` palmar of the partner's end; its nail faces away.
                let goal = ThumbGoal {
                    tip: p.tip + p.outer_palmar * distance,
                    outer: p.outer_direction,
                    nail_side: p.outer_palmar,
                    partner_marker: p.marker,
                    marker_band_mm: PINCH_MARKER_BAND_MM,
                };
                key.thumb = solve_thumb(hand, rest, &goal).0;
                let mut before = key;
                let goal = ThumbGoal {
                    tip: p.tip + p.outer_palmar * (distance + APPROACH_MM),
                    marker_band_mm: (PINCH_MARKER_BAND_MM.0 + APPROACH_MM, PINCH_MARKER_BAND_MM.1 + APPROACH_MM),
                    ..goal
                };
                before.thumb = solve_thumb(hand, rest, &goal).0;
                approaches.push(before);
            } else {
                approaches.push(key);
            }
            pinches.push(key);
            partners.push(partner);
            distances_mm.push(distance);
        }
        PinchMotion { excursion, open, approaches, pinches, partners, distances_mm }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let (rep, w) = self.excursion.at(t);
        // A quadratic Bézier (de Casteljau) from the open pose by way of the approach pose to the
        // pinch: the thumb arrives from the palmar side of the partner's pad.
        let (via, to) = (key_of(&self.approaches, rep), key_of(&self.pinches, rep));
        let path = |w: f64| self.open.blend(via, w).blend(&via.blend(to, w), w);
        let mut pose = path(w);
        // The thumb leads (√w): it is in place below the pad before the finger comes down onto
        // it, and leaves after the finger has lifted, never passing through the finger.
        pose.thumb = path(w.sqrt()).thumb;
        pose.angles(hand)
    }

    /// The finger the thumb pinches in repetition `rep`.
    pub fn partner(&self, rep: i64) -> Finger {
        self.partners[rep.rem_euclid(self.partners.len() as i64) as usize]
    }
}

/// The thumb tip marker is kept this far (mm) from the marker of the finger it pinches (inside
/// the 15–25 mm of a real pad-to-pad pinch).
const PINCH_MARKER_BAND_MM: (f64, f64) = (16.0, 24.0);

/// Fists: from an open, straight hand all fingers curl fully (MCP 80–88°, the largest DIP that
/// keeps the coupled PIP ≤ 110°, so every long tip ends behind its MCP) and the thumb folds (MCP
/// 45–55°, IP 55–70°), held 0.4–0.6 s, and open again; 2.4–2.9 s a fist. The fingers close one
/// after the other, 50 ms apart from index to little.
#[derive(Clone, Debug, PartialEq)]
pub struct FistMotion {
    pub excursion: Excursion,
    pub open: KeyPose,
    pub fists: Vec<KeyPose>,
    /// Delay of each long finger (index … little) behind the shared timing, s.
    pub lag_s: [f64; 4],
}

impl FistMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> FistMotion {
        let s = spread(hand);
        let excursion = Excursion { open_s: rng.range(0.4, 0.6), go_s: rng.range(0.7, 0.9), hold_s: rng.range(0.4, 0.6), back_s: rng.range(0.7, 0.9) };
        let open = KeyPose {
            long: [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(0.0, 10.0).to_radians(), abduction: s[i], dip: 0.0 }),
            thumb: ThumbKey::default(),
        };
        // The deepest DIP per finger position (a hand without that finger uses the index's limit).
        let dip_max: [f64; 4] = Finger::LONG.map(|f| hand.long_finger(f).map(|g| max_dip(hand, g)).unwrap_or(MAX_PIP_DEG.to_radians() / 2.0));
        let fists = (0..KEY_VARIANTS)
            .map(|_| KeyPose {
                long: [0, 1, 2, 3].map(|i| FingerKey {
                    flexion: rng.range(80.0, 88.0).to_radians(),
                    abduction: 0.3 * s[i],
                    dip: dip_max[i],
                }),
                thumb: ThumbKey { omega: DVec3::ZERO, mcp: rng.range(45.0, 55.0).to_radians(), ip: rng.range(55.0, 70.0).to_radians() },
            })
            .collect();
        FistMotion { excursion, open, fists, lag_s: [0.0, 0.05, 0.1, 0.15] }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let mut pose = {
            let (rep, w) = self.excursion.at(t);
            self.open.blend(key_of(&self.fists, rep), w)
        };
        for (i, lag) in self.lag_s.iter().enumerate() {
            let (rep, w) = self.excursion.at(t - lag);
            pose.long[i] = self.open.blend(key_of(&self.fists, rep), w).long[i];
        }
        pose.angles(hand)
    }
}

/// Crossing fingers: index and middle turn toward each other (abduction beyond the normal range,
/// up to ~25° each, on purpose) at different MCP flexion, so that the middle passes over the back
/// of the index: their tip markers pass 11–14 mm from each other and end on swapped sides along
/// the hand's y (the index at least 10 mm farther from the thumb than the middle), held 0.4–0.6 s,
/// and uncross; 2.6–3.1 s a crossing. Ring and little stay loosely flexed, the thumb near rest.
/// The flexion difference is solved (bisection) so that the closest approach of the two markers
/// is the drawn distance. Four crossings with different flexions take turns; the hand changes
/// from one's open pose to the next's while open.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossingMotion {
    pub excursion: Excursion,
    pub open: Vec<KeyPose>,
    pub crossed: Vec<KeyPose>,
    /// The closest marker distance each crossing was solved for (mm).
    pub distances_mm: Vec<f64>,
}

impl CrossingMotion {
    pub fn new(hand: &SimHand, rng: &mut Rng) -> CrossingMotion {
        let s = spread(hand);
        let excursion = Excursion { open_s: rng.range(0.4, 0.6), go_s: rng.range(0.8, 1.0), hold_s: rng.range(0.4, 0.6), back_s: rng.range(0.8, 1.0) };
        let (mut open, mut crossed, mut distances_mm) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..KEY_VARIANTS {
            let mut key = KeyPose {
                long: [0, 1, 2, 3].map(|i| FingerKey { flexion: rng.range(20.0, 30.0).to_radians(), abduction: s[i], dip: rng.range(5.0, 12.0).to_radians() }),
                thumb: ThumbKey { omega: DVec3::ZERO, mcp: 10f64.to_radians(), ip: 10f64.to_radians() },
            };
            let index_flexion = rng.range(28.0, 36.0).to_radians();
            key.long[0] = FingerKey { flexion: index_flexion, abduction: s[0], dip: rng.range(5.0, 10.0).to_radians() };
            key.long[1] = FingerKey { flexion: index_flexion, abduction: s[1], dip: rng.range(0.0, 5.0).to_radians() };
            let distance = rng.range(11.5, 14.0);
            let mut cross = key;
            if let (Some(gi), Some(gm)) = (hand.long_finger(Finger::Index), hand.long_finger(Finger::Middle)) {
                let (open_key, cross_key) = solve_crossing(hand, gi, gm, key, distance);
                key = open_key;
                cross = cross_key;
            }
            open.push(key);
            crossed.push(cross);
            distances_mm.push(distance);
        }
        CrossingMotion { excursion, open, crossed, distances_mm }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let (rep, w) = self.excursion.at(t);
        // The open poses differ between repetitions: change over while open.
        let open = key_of(&self.open, rep - 1).blend(key_of(&self.open, rep), self.excursion.open_progress(t));
        open.blend(key_of(&self.crossed, rep), w).angles(hand)
    }
}

/// The marker of a long finger: the hand's own kinematics when the finger is the hand's, else the
/// model's chain on `geom`.
fn long_marker(hand: &SimHand, geom: &LongFingerGeometry, finger: Finger, a: &LongFingerAngles) -> DVec3 {
    match hand.long_position(finger) {
        Some(k) => hand.long_pose(k, a).marker,
        None => fingertrack_core::long_finger::forward(geom, a).marker,
    }
}

/// Closest approach of the index and middle markers along the blend from `open` to `cross` (which
/// differ in the abductions only), and how far the index marker ends beyond the middle's on the
/// side away from the thumb (mm).
pub fn crossing_path(hand: &SimHand, gi: &LongFingerGeometry, gm: &LongFingerGeometry, open: &KeyPose, cross: &KeyPose) -> (f64, f64) {
    // Only the abductions change along the way: the coupled PIPs are found once.
    let (ai, am) = (long_angles(hand, gi, &open.long[0]), long_angles(hand, gm, &open.long[1]));
    let markers = |w: f64| {
        let (mut a, mut b) = (ai, am);
        a.mcp_abduction = lerp(open.long[0].abduction, cross.long[0].abduction, w);
        b.mcp_abduction = lerp(open.long[1].abduction, cross.long[1].abduction, w);
        (long_marker(hand, gi, Finger::Index, &a), long_marker(hand, gm, Finger::Middle, &b))
    };
    let mut closest = f64::MAX;
    for j in 0..=200 {
        let (mi, mm) = markers(j as f64 / 200.0);
        closest = closest.min((mi - mm).length());
    }
    let (mi, mm) = markers(1.0);
    (closest, (mm - mi).dot(gi.thumbward))
}

/// Abductions (both fingers turned toward each other by the same angle: the smallest, in 0.5°
/// steps, that swaps the markers by ≥ 10 mm) and the middle's MCP flexion relative to the
/// index's (golden-section search for the closest possible approach, then bisection on the
/// branch where the middle is less flexed for the closest approach = `distance`; the closest
/// possible one if `distance` is below it).
pub fn solve_crossing(hand: &SimHand, gi: &LongFingerGeometry, gm: &LongFingerGeometry, open: KeyPose, distance: f64) -> (KeyPose, KeyPose) {
    let with = |turn: f64, lift: f64| {
        let mut o = open;
        o.long[1].flexion = open.long[0].flexion - lift;
        let mut c = o;
        c.long[0].abduction = open.long[0].abduction - turn;
        c.long[1].abduction = open.long[1].abduction + turn;
        (o, c)
    };
    let path = |turn: f64, lift: f64| {
        let (o, c) = with(turn, lift);
        crossing_path(hand, gi, gm, &o, &c)
    };
    let closest_lift = |turn: f64| {
        let (mut a, mut b) = (-25f64.to_radians(), 25f64.to_radians());
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..30 {
            let (x1, x2) = (b - g * (b - a), a + g * (b - a));
            if path(turn, x1).0 < path(turn, x2).0 {
                b = x2;
            } else {
                a = x1;
            }
        }
        0.5 * (a + b)
    };
    let mut turn = 8f64.to_radians();
    let mut lift0 = closest_lift(turn);
    while turn < 30f64.to_radians() && path(turn, lift0).1 < 10.0 {
        turn += 0.5f64.to_radians();
        lift0 = closest_lift(turn);
    }
    let (mut lo, mut hi) = (lift0, lift0 + 25f64.to_radians());
    if path(turn, lo).0 >= distance {
        hi = lo;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if path(turn, mid).0 < distance {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    with(turn, hi)
}

/// Segment length and blend time of [`MixedMotion`] (s).
pub const MIXED_SEGMENT_S: f64 = 6.0;
pub const MIXED_TRANSITION_S: f64 = 1.0;

/// Free motion, pinches, fists and crossings in turn, `segment_s` each (each segment's motion
/// starts from its own time 0), with smooth `transition_s` blends centred on the boundaries.
#[derive(Clone, Debug, PartialEq)]
pub struct MixedMotion {
    pub free: FreeMotion,
    pub pinch: PinchMotion,
    pub fist: FistMotion,
    pub crossing: CrossingMotion,
    pub segment_s: f64,
    pub transition_s: f64,
}

impl MixedMotion {
    /// The routine of segment `k` (0: free, 1: pinch, 2: fist, 3: crossing, 4: free, …).
    pub fn segment_routine(k: i64) -> Routine {
        [Routine::Free, Routine::Pinch, Routine::Fist, Routine::Crossing][k.rem_euclid(4) as usize]
    }

    /// The segment that time `t` lies in.
    pub fn segment(&self, t: f64) -> i64 {
        (t / self.segment_s).floor() as i64
    }

    fn segment_angles(&self, hand: &SimHand, k: i64, t: f64) -> HandAngles {
        let local = t - k as f64 * self.segment_s;
        match Self::segment_routine(k) {
            Routine::Pinch => self.pinch.angles(hand, local),
            Routine::Fist => self.fist.angles(hand, local),
            Routine::Crossing => self.crossing.angles(hand, local),
            _ => self.free.angles(hand, local),
        }
    }

    pub fn angles(&self, hand: &SimHand, t: f64) -> HandAngles {
        let k = self.segment(t);
        let here = self.segment_angles(hand, k, t);
        let half = 0.5 * self.transition_s;
        let into = t - k as f64 * self.segment_s;
        if into < half && k > 0 {
            let prev = self.segment_angles(hand, k - 1, t);
            blend_angles(hand, &prev, &here, smoothstep(0.5 + into / self.transition_s))
        } else if self.segment_s - into < half {
            let next = self.segment_angles(hand, k + 1, t);
            blend_angles(hand, &here, &next, smoothstep((into - (self.segment_s - half)) / self.transition_s))
        } else {
            here
        }
    }
}

/// Where a hand's markers are (hand coordinates) in a configuration, in `MarkerSite::ALL`
/// order (`None` for a marker the hand does not wear), and its joints (CMC, MCP, IP, tip of the
/// thumb; MCP, PIP, DIP, tip of each long finger).
pub fn hand_points(hand: &SimHand, angles: &HandAngles) -> ([Option<DVec3>; 6], Vec<DVec3>) {
    use fingertrack_core::MarkerSite;
    let mut markers = [None; 6];
    let mut joints = Vec::with_capacity(20);
    if let Some(p) = angles.thumb.as_ref().and_then(|cfg| hand.thumb_pose(cfg)) {
        markers[MarkerSite::ThumbTip.index()] = Some(p.tip_marker);
        markers[MarkerSite::ThumbNail.index()] = Some(p.nail_marker);
        joints.extend([p.cmc, p.mcp, p.ip, p.tip]);
    }
    for (k, ((finger, _), a)) in hand.long_fingers.iter().zip(&angles.long).enumerate() {
        let p = hand.long_pose(k, a);
        markers[finger.tip_marker().index()] = Some(p.marker);
        joints.extend([p.mcp, p.pip, p.dip, p.tip]);
    }
    (markers, joints)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn excursions_go_open_key_hold_and_back() {
        let e = Excursion { open_s: 0.5, go_s: 1.0, hold_s: 0.5, back_s: 1.0 };
        assert_eq!(e.period(), 3.0);
        assert_eq!(e.at(0.25), (0, 0.0));
        assert_eq!(e.at(1.0), (0, 0.5));
        assert_eq!(e.at(1.75), (0, 1.0));
        assert_eq!(e.at(2.5), (0, 0.5));
        assert_eq!(e.at(3.25), (1, 0.0));
        assert_eq!(e.at(-2.0), (-1, 0.5));
        assert_eq!(e.hold_centre(1), 4.75);
        assert_eq!(e.open_progress(3.25), 0.5);
        assert_eq!(e.open_progress(4.0), 1.0);
    }
}
