//! The hard routines do what they claim, checked on the simulated frames and truth: pinches bring
//! the pads together, fists curl the tips behind the MCPs, crossing swaps index and middle, and
//! the mix goes through all of them smoothly, every joint within its range and the coupling kept.

use fingertrack_core::output::{FingerResult, FrameResult};
use fingertrack_core::{CouplingLaw, Finger, MarkerSite, Side};
use fingertrack_dtrack::Frame;
use fingertrack_sim::routine::{MIXED_SEGMENT_S, Motion};
use fingertrack_sim::{PointLabel, Routine, Scenario, Simulation, simulate};
use glam::DVec3;

const RATE: f64 = 120.0;

fn sim(seed: u64, side: Side, routine: Routine, tracking_s: f64) -> Simulation {
    simulate(&Scenario { seed, side, routine, calibration_s: 0.5, tracking_s, ..Scenario::default().noiseless().passive() })
}

/// The motion the simulation used for its (first) hand: the routine's, from the same streams.
fn motion(s: &Simulation, seed: u64, routine: Routine) -> Motion {
    Motion::new(routine, &s.hand, seed, 0)
}

fn marker(frame: &Frame, labels: &[PointLabel], name: MarkerSite) -> DVec3 {
    let i = labels.iter().position(|l| *l == PointLabel::Marker { hand: 0, name }).expect("passive: every marker in every frame");
    DVec3::from_array(frame.markers[i].position)
}

/// A marker in hand coordinates (through the truth's hand pose).
fn marker_in_hand(s: &Simulation, k: usize, name: MarkerSite) -> DVec3 {
    s.truth[k].hands[0].hand_pose.inverse_transform_point(marker(&s.tracking[k], &s.tracking_labels[k], name))
}

fn finger(truth: &FrameResult, f: Finger) -> &FingerResult {
    truth.hands[0].fingers.iter().find(|r| r.finger == f).unwrap()
}

fn frame_at(t: f64) -> usize {
    (t * RATE).round() as usize
}

/// Every joint within hand-facts.md's ranges (the crossing's abduction excepted), the paper's
/// coupling exact, finger tips never faster than 2.5 m/s.
fn check_ranges_coupling_and_speed(s: &Simulation, max_abduction_off_deg: f64) {
    for (k, t) in s.truth.iter().enumerate() {
        for f in &t.hands[0].fingers {
            if let Some(a) = f.angles_deg.thumb() {
                assert!((0.0 - 1e-9..=55.0 + 1e-9).contains(&a.mcp), "thumb MCP {}", a.mcp);
                assert!((-10.0 - 1e-9..=80.0 + 1e-9).contains(&a.ip), "thumb IP {}", a.ip);
                continue;
            }
            let a = f.angles_deg.long_finger().expect("a long finger");
            assert!((-20.0..=90.0).contains(&a.mcp_flexion), "{} MCP {}", f.finger, a.mcp_flexion);
            assert!((a.mcp_abduction - s.hand.spread_of(f.finger)).abs() <= max_abduction_off_deg + 1e-9, "{} abduction {}", f.finger, a.mcp_abduction);
            assert!((0.0..=110.0 + 1e-9).contains(&a.pip) && (0.0..=70.0 + 1e-9).contains(&a.dip), "{} PIP {} DIP {}", f.finger, a.pip, a.dip);
            // PIP = q(d)·DIP with d from the marker distance (the model's coupling).
            let g = s.hand.long_finger(f.finger).unwrap();
            let m = marker_in_hand(s, k, f.finger.tip_marker());
            let d = (m - g.mcp).length() / g.straight_distance();
            assert!((a.pip - s.hand.coupling.pip_per_dip(d.min(1.0)) * a.dip).abs() < 1e-6, "{} coupling", f.finger);
        }
    }
    for w in s.truth.windows(2) {
        for (a, b) in w[0].hands[0].fingers.iter().zip(&w[1].hands[0].fingers) {
            let v = (b.joints[3] - a.joints[3]).length() * RATE / 1000.0;
            assert!(v < 2.5, "{} tip at {v} m/s at frame {}", a.finger, w[1].frame);
        }
    }
}

#[test]
fn pinches_bring_the_thumb_pad_onto_the_index_and_middle_pads() {
    for (seed, side) in [(1, Side::Right), (2, Side::Left), (3, Side::Right)] {
        let s = sim(seed, side, Routine::Pinch, 12.0);
        let Motion::Pinch(m) = motion(&s, seed, Routine::Pinch) else { unreachable!() };
        let mut partners = Vec::new();
        for rep in 0.. {
            let k = frame_at(m.excursion.hold_centre(rep));
            if k >= s.truth.len() {
                break;
            }
            let partner = m.partner(rep);
            partners.push(partner);
            let (thumb, other) = (finger(&s.truth[k], Finger::Thumb), finger(&s.truth[k], partner));
            let ends = (thumb.joints[3] - other.joints[3]).length();
            assert!((15.0..=20.0).contains(&ends), "seed {seed} pinch {rep} with {partner}: finger ends {ends} mm apart");
            let markers = (marker_in_hand(&s, k, MarkerSite::ThumbTip) - marker_in_hand(&s, k, partner.tip_marker())).length();
            assert!((15.0..=25.0).contains(&markers), "seed {seed} pinch {rep} with {partner}: markers {markers} mm apart");
            // The thumb end lies on the palmar side of the partner's end.
            let r = s.truth[k].hands[0].hand_pose.rotation;
            let palmar = (thumb.joints[3] - other.joints[3]).normalize().dot(r * other.outer_frame.z_axis);
            assert!(palmar > 0.9, "seed {seed} pinch {rep}: thumb end off the palmar side ({palmar})");
        }
        assert!(partners.len() >= 4, "{partners:?}");
        assert!(partners.contains(&Finger::Index) && partners.contains(&Finger::Middle));
        // On the way the thumb markers never come closer than ~15 mm to the index or middle marker.
        for k in 0..s.tracking.len() {
            for a in [MarkerSite::ThumbTip, MarkerSite::ThumbNail] {
                for b in [MarkerSite::Index, MarkerSite::Middle] {
                    let d = (marker_in_hand(&s, k, a) - marker_in_hand(&s, k, b)).length();
                    assert!(d > 14.0, "seed {seed} frame {k}: {a:?}–{b:?} {d} mm");
                }
            }
        }
        check_ranges_coupling_and_speed(&s, 10.0);
    }
}

#[test]
fn fists_curl_every_tip_behind_its_mcp_and_open_again() {
    for (seed, side) in [(4, Side::Right), (5, Side::Left)] {
        let s = sim(seed, side, Routine::Fist, 12.0);
        let Motion::Fist(m) = motion(&s, seed, Routine::Fist) else { unreachable!() };
        let mut fists = 0;
        for rep in 0.. {
            let (closed, open) = (frame_at(m.excursion.hold_centre(rep) + 0.15), frame_at(rep as f64 * m.excursion.period() + 0.5 * m.excursion.open_s));
            if closed >= s.truth.len() {
                break;
            }
            for (f, g) in &s.hand.long_fingers {
                let tip = finger(&s.truth[closed], *f).tip_hand;
                let ahead = (tip - g.mcp).dot(g.neutral);
                assert!(ahead < -5.0, "seed {seed} fist {rep}: {f} tip {ahead} mm ahead of its MCP");
                let tip = finger(&s.truth[open], *f).tip_hand;
                assert!((tip - g.mcp).dot(g.neutral) > 0.9 * g.length(), "seed {seed} rep {rep}: {f} not open");
            }
            let thumb = finger(&s.truth[closed], Finger::Thumb).angles_deg.thumb().expect("the thumb's angles");
            assert!(thumb.mcp >= 45.0 - 1e-9 && thumb.ip >= 55.0 - 1e-9, "thumb folded: {thumb:?}");
            fists += 1;
        }
        assert!(fists >= 4, "{fists} fists in 12 s");
        // In a fist the fingers close up: abduction 0.3 × the spread.
        check_ranges_coupling_and_speed(&s, 12.0);
    }
}

#[test]
fn crossing_swaps_index_and_middle_along_the_hand() {
    for (seed, side) in [(6, Side::Right), (7, Side::Left), (8, Side::Right)] {
        let s = sim(seed, side, Routine::Crossing, 12.0);
        let Motion::Crossing(m) = motion(&s, seed, Routine::Crossing) else { unreachable!() };
        // Thumbward coordinate: +y on a right hand, −y on a left hand.
        let thumbward = |p: DVec3| p.y * side.thumbward_sign();
        let mut crossings = 0;
        for rep in 0.. {
            let start = (rep as f64 * m.excursion.period()) as usize;
            let (open, crossed) = (frame_at(rep as f64 * m.excursion.period() + 0.5 * m.excursion.open_s), frame_at(m.excursion.hold_centre(rep)));
            if crossed >= s.truth.len() {
                break;
            }
            let (i0, m0) = (marker_in_hand(&s, open, MarkerSite::Index), marker_in_hand(&s, open, MarkerSite::Middle));
            assert!(thumbward(i0) > thumbward(m0) + 10.0, "seed {seed} rep {rep}: not apart before crossing");
            let (i1, m1) = (marker_in_hand(&s, crossed, MarkerSite::Index), marker_in_hand(&s, crossed, MarkerSite::Middle));
            assert!(thumbward(i1) < thumbward(m1) - 10.0, "seed {seed} rep {rep}: index {} middle {} not swapped", thumbward(i1), thumbward(m1));
            // The closest approach on the way in.
            let closest = (open..=crossed)
                .map(|k| (marker_in_hand(&s, k, MarkerSite::Index) - marker_in_hand(&s, k, MarkerSite::Middle)).length())
                .fold(f64::MAX, f64::min);
            assert!((10.0..=15.0).contains(&closest), "seed {seed} rep {rep}: closest {closest} mm (start {start})");
            crossings += 1;
        }
        assert!(crossings >= 3, "{crossings}");
        // The crossing turns index and middle beyond the normal abduction range, up to 30°.
        check_ranges_coupling_and_speed(&s, 30.0);
    }
}

#[test]
fn mixed_goes_through_every_routine_smoothly() {
    let seed = 9;
    let s = sim(seed, Side::Right, Routine::Mixed, 4.0 * MIXED_SEGMENT_S);
    let Motion::Mixed(m) = motion(&s, seed, Routine::Mixed) else { unreachable!() };
    assert_eq!((0..4).map(fingertrack_sim::MixedMotion::segment_routine).collect::<Vec<_>>(), [Routine::Free, Routine::Pinch, Routine::Fist, Routine::Crossing]);
    let seg = |k: usize| frame_at(k as f64 * MIXED_SEGMENT_S + 0.5 * m.transition_s)..frame_at((k + 1) as f64 * MIXED_SEGMENT_S - 0.5 * m.transition_s);
    // Pinch segment: the thumb end comes within 20 mm of the index or middle end.
    let pinch = seg(1)
        .map(|k| {
            let t = finger(&s.truth[k], Finger::Thumb).joints[3];
            [Finger::Index, Finger::Middle].map(|f| (finger(&s.truth[k], f).joints[3] - t).length()).into_iter().fold(f64::MAX, f64::min)
        })
        .fold(f64::MAX, f64::min);
    assert!((15.0..=20.0).contains(&pinch), "pinch {pinch}");
    // Fist segment: some frame has every long tip behind its MCP.
    let fist = seg(2).any(|k| s.hand.long_fingers.iter().all(|(f, g)| (finger(&s.truth[k], *f).tip_hand - g.mcp).dot(g.neutral) < 0.0));
    assert!(fist);
    // Crossing segment: the index marker ends on the far side of the middle's.
    let swapped = seg(3).any(|k| marker_in_hand(&s, k, MarkerSite::Index).y < marker_in_hand(&s, k, MarkerSite::Middle).y - 10.0);
    assert!(swapped);
    // Nothing of that anywhere in the free segment.
    assert!(seg(0).all(|k| marker_in_hand(&s, k, MarkerSite::Index).y > marker_in_hand(&s, k, MarkerSite::Middle).y));
    // Smooth transitions: no joint angle changes by more than 3° from one frame to the next
    // (360°/s; the thumb's IP sweeps 70–90° in 0.8 s approaching a pinch).
    for w in s.truth.windows(2) {
        for (a, b) in w[0].hands[0].fingers.iter().zip(&w[1].hands[0].fingers) {
            for ((_, x), (_, y)) in a.angles_deg.named().zip(b.angles_deg.named()) {
                assert!((x - y).abs() < 3.0, "{} jumps {x} → {y} at frame {}", a.finger, w[1].frame);
            }
        }
    }
    check_ranges_coupling_and_speed(&s, 30.0);
}

#[test]
fn routines_are_deterministic_and_differ() {
    let a = sim(10, Side::Right, Routine::Pinch, 2.0);
    let b = sim(10, Side::Right, Routine::Pinch, 2.0);
    assert_eq!(a.truth, b.truth);
    assert_eq!(a.tracking, b.tracking);
    // The routine changes the motion only: hand, calibration, noise and order streams stay.
    let c = sim(10, Side::Right, Routine::Fist, 2.0);
    assert_eq!(a.hand, c.hand);
    assert_eq!(a.calibration, c.calibration);
    assert_eq!(a.tracking_labels, c.tracking_labels);
    assert_ne!(a.truth, c.truth);
    for r in Routine::ALL {
        assert_eq!(Routine::from_name(r.name()), Some(r));
    }
}
