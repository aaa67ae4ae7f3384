//! Realistic hands: lengths from the published statistics, a coupling that is not the paper's,
//! flexion planes that converge, a twisted thumb with unequal links, determinism, and core's
//! calibration still working on them (`cargo test --release -p fingertrack-sim --test realistic
//! -- --nocapture` prints the calibration and tracking figures).

use fingertrack_core::calibrate::calibrate;
use fingertrack_core::coupling::Coupling;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::LongFingerDegrees;
use fingertrack_core::long_finger::{LongFingerAngles, coupled_pip};
use fingertrack_core::thumb::ThumbAngles;
use fingertrack_core::tracker::{Tracker, TrackerSettings};
use fingertrack_core::{Finger, Side};
use fingertrack_sim::anatomy::{LONG_BONES_MM, LONG_SOFT_TIP_MM, THUMB_BONES_MM, THUMB_SOFT_TIP_MM, tilted_forward, twisted_thumb_forward};
use fingertrack_sim::{FingerAnatomy, HandKind, Realism, Rng, Routine, Scenario, SimHand, ThumbAnatomy, model_hand, realistic_hand, simulate};
use glam::DVec3;

fn realistic(seed: u64, side: Side) -> SimHand {
    realistic_hand(side, 1.0, 6.0, [10.0, 7.0], Realism::FULL, &mut Rng::new(seed))
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn phalanx_lengths_follow_buryanov_and_kotiuk() {
    let n = 4000;
    let hands: Vec<SimHand> = (0..n).map(|k| realistic(k as u64, if k % 2 == 0 { Side::Right } else { Side::Left })).collect();
    let se_tol = 4.0;
    for (i, finger) in Finger::LONG.into_iter().enumerate() {
        for (j, (mean, sd)) in LONG_BONES_MM[i].into_iter().enumerate() {
            // The distal phalanx carries the soft tip (a constant) on top of the bone.
            let soft = if j == 2 { LONG_SOFT_TIP_MM[i] } else { 0.0 };
            let xs: Vec<f64> = hands.iter().map(|h| h.long_finger(finger).unwrap().lengths[j] - soft).collect();
            let (m, s) = mean_sd(&xs);
            let se_mean = sd / (n as f64).sqrt();
            let se_sd = sd / (2.0 * n as f64).sqrt();
            assert!((m - mean).abs() < se_tol * se_mean, "{finger} bone {j}: mean {m:.3} vs {mean} (SE {se_mean:.3})");
            assert!((s - sd).abs() < se_tol * se_sd + 0.002 * sd, "{finger} bone {j}: SD {s:.3} vs {sd} (SE {se_sd:.3})");
        }
    }
    let thumbs: Vec<[f64; 3]> = hands.iter().map(|h| h.thumb.unwrap().lengths).collect();
    for (j, (mean, sd)) in THUMB_BONES_MM.into_iter().enumerate() {
        let soft = if j == 2 { THUMB_SOFT_TIP_MM } else { 0.0 };
        let (m, s) = mean_sd(&thumbs.iter().map(|l| l[j] - soft).collect::<Vec<_>>());
        assert!((m - mean).abs() < se_tol * sd / (n as f64).sqrt(), "thumb bone {j}: mean {m:.3} vs {mean}");
        assert!((s - sd).abs() < se_tol * sd / (2.0 * n as f64).sqrt() + 0.002 * sd, "thumb bone {j}: SD {s:.3} vs {sd}");
    }
    // The thumb's metacarpal and proximal differ: 46.2 / 31.6 = 1.46 on average, never equal.
    let ratio = mean_sd(&thumbs.iter().map(|l| l[0] / l[1]).collect::<Vec<_>>()).0;
    assert!((ratio - 46.2 / 31.6).abs() < 0.03, "metacarpal / proximal {ratio:.3}");
    assert!(thumbs.iter().all(|l| l[0] != l[1]));
    // Not Fibonacci: the index's proximal / middle ratio is 39.8 / 22.4 = 1.78 on average.
    let pm = mean_sd(&hands.iter().map(|h| h.long_finger(Finger::Index).unwrap().lengths).map(|l| l[0] / l[1]).collect::<Vec<_>>()).0;
    assert!((pm - 1.78).abs() < 0.05 && (pm - fingertrack_sim::hand::PHI).abs() > 0.1, "index P/M {pm:.3}");
    // Scale scales every segment.
    let small = realistic_hand(Side::Right, 0.8, 6.0, [10.0, 7.0], Realism::FULL, &mut Rng::new(3));
    let one = realistic(3, Side::Right);
    for ((_, a), (_, b)) in small.long_fingers.iter().zip(&one.long_fingers) {
        for j in 0..3 {
            assert!((a.lengths[j] / b.lengths[j] - 0.8).abs() < 1e-12);
        }
    }
}

/// The paper's DIP for a PIP on this geometry: the inverse of `coupled_pip` (bisection).
fn paper_dip(geom: &fingertrack_core::long_finger::LongFingerGeometry, pip: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, pip);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if coupled_pip(geom, &Coupling::Paper, mid) < pip {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn the_coupling_is_not_the_papers() {
    let s = Scenario { seed: 5, hand: HandKind::Realistic(Realism::FULL), calibration_s: 0.5, tracking_s: 20.0, ..Scenario::default().noiseless() };
    let sim = simulate(&s);
    let anatomy = sim.hand.anatomy.clone().unwrap();
    let (mut sq, mut n, mut passive) = (0.0, 0usize, 0usize);
    for truth in sim.truth.iter().step_by(4) {
        for f in truth.hands[0].fingers.iter().filter(|f| f.finger != Finger::Thumb) {
            let k = sim.hand.long_position(f.finger).unwrap();
            let LongFingerDegrees { pip, dip, .. } = f.angles_deg.long_finger().expect("a long finger");
            // The truth follows the hand's own law: DIP = k · max(0, PIP − p₀).
            let c = anatomy.long[k].coupling.unwrap();
            let expected = (c.ratio * (pip - c.passive_pip.to_degrees()).max(0.0)).min(85.0);
            assert!((dip - expected).abs() < 1e-9, "{} DIP {dip} vs {expected}", f.finger);
            if pip > 1.0 {
                let paper = paper_dip(&sim.hand.long_fingers[k].1, pip.to_radians()).to_degrees();
                sq += (dip - paper).powi(2);
                n += 1;
            }
            if pip > 5.0 && dip == 0.0 {
                passive += 1;
            }
        }
    }
    let rms = (sq / n as f64).sqrt();
    eprintln!("realistic DIP vs the paper's coupling for the same PIP: RMS {rms:.1}° over {n} finger-frames; {passive} with the DIP passively straight");
    assert!(rms > 5.0, "the coupling differs from the paper's measurably: RMS {rms:.2}°");
    assert!(passive > 20, "DIP passively straight while the PIP bends: {passive}");
    // The drawn k and p₀ vary between fingers and hands.
    let ks: Vec<f64> = (0..200).flat_map(|seed| realistic(seed, Side::Right).anatomy.unwrap().long.into_iter().map(|f| f.coupling.unwrap().ratio)).collect();
    let (m, sd) = mean_sd(&ks);
    assert!((m - 2.0 / 3.0).abs() < 0.02 && (0.08..0.14).contains(&sd), "k {m:.3} ± {sd:.3}");
}

/// The unit normal of the plane through three points.
fn plane_normal(a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    (b - a).cross(c - a).normalize()
}

#[test]
fn flexion_planes_converge_toward_the_middle_finger() {
    let curl = |mcp: f64, pip: f64| LongFingerAngles { mcp_flexion: mcp.to_radians(), mcp_abduction: 0.0, pip: pip.to_radians(), dip: 0.0 };
    let (rest, fist) = (curl(10.0, 20.0), curl(85.0, 100.0));
    for side in [Side::Right, Side::Left] {
        let hand = realistic(11, side);
        let model = model_hand(side, 1.0, 6.0, [10.0, 7.0], &mut Rng::new(11));
        let (ii, li) = (hand.long_position(Finger::Index).unwrap(), hand.long_position(Finger::Little).unwrap());
        let between = |h: &SimHand, a: &LongFingerAngles| {
            let (p, q) = (h.long_pose(ii, a), h.long_pose(li, a));
            plane_normal(p.mcp, p.pip, p.tip).angle_between(plane_normal(q.mcp, q.pip, q.tip)).to_degrees()
        };
        // The model: one plane per finger whatever the flexion, so the angle stays.
        let (m_rest, m_fist) = (between(&model, &rest), between(&model, &fist));
        assert!((m_rest - m_fist).abs() < 1e-6, "model {m_rest} vs {m_fist}");
        // Realistic: the tilted hinges turn the planes as the fingers flex.
        let (r_rest, r_fist) = (between(&hand, &rest), between(&hand, &fist));
        eprintln!("{side}: index–little bending planes {r_rest:.1}° apart at rest, {r_fist:.1}° in a fist (model {m_rest:.1}° both)");
        // At rest the tilted MCP hinges alone part the planes (index 3°, little 6° toward the
        // middle, ± 1°: about 9° more than the model's); in the fist the tilted PIP and DIP
        // hinges turn them further.
        assert!(r_rest > m_rest + 4.0, "realistic {r_rest} vs model {m_rest}");
        assert!(r_fist > r_rest + 1.0, "realistic {r_rest} at rest vs {r_fist} in a fist");
        // Converging: flexed, index and little move toward the middle finger (the DIP in a fist,
        // the tip half curled; a fist curls the tip back under the MCP, where the tilts cancel).
        let half = curl(45.0, 45.0);
        for (k, finger) in [(ii, Finger::Index), (li, Finger::Little)] {
            let anatomy = hand.anatomy.as_ref().unwrap().long[k];
            let (p, h) = (hand.long_pose(k, &fist), hand.long_pose(k, &half));
            let (dip, tip) = ((p.dip - p.mcp).dot(anatomy.toward_middle), (h.tip - h.mcp).dot(anatomy.toward_middle));
            eprintln!("{side} {finger}: toward the middle finger, DIP in a fist {dip:.1} mm, tip half curled {tip:.1} mm");
            assert!(dip > 1.0 && tip > 1.5, "{side} {finger}: DIP {dip:.1} mm, tip {tip:.1} mm");
            let (q, g) = (model.long_pose(k, &fist), model.long_pose(k, &half));
            assert!((q.dip - q.mcp).dot(anatomy.toward_middle).abs() < 1e-9 && (g.tip - g.mcp).dot(anatomy.toward_middle).abs() < 1e-9);
        }
    }
}

#[test]
fn a_tilted_hinge_moves_the_tip_sideways_by_l_sin_theta_sin_tau() {
    // One tilted MCP hinge, straight finger: tip = MCP + L (cos θ e1 + sin θ (−u cos τ + s sin τ)),
    // s the direction toward the middle: lateral L sin θ sin τ, dorsal −L sin θ cos τ.
    let hand = realistic(2, Side::Right);
    let (_, geom) = hand.long_fingers[0];
    let toward_middle = -geom.thumbward;
    let tau: f64 = 7.0;
    let anatomy = FingerAnatomy {
        coupling: None,
        tilt_deg: [tau, 0.0, 0.0],
        toward_middle,
        drawn_coupling: hand.anatomy.as_ref().unwrap().long[0].drawn_coupling,
        drawn_tilt_deg: [tau, 0.0, 0.0],
    };
    let theta: f64 = 40.0;
    let p = tilted_forward(&geom, &anatomy, &LongFingerAngles { mcp_flexion: theta.to_radians(), ..Default::default() });
    let l = geom.length();
    let v = p.tip - geom.mcp;
    let (st, ct, sa, ca) = (theta.to_radians().sin(), theta.to_radians().cos(), tau.to_radians().sin(), tau.to_radians().cos());
    assert!((v.dot(toward_middle) - l * st * sa).abs() < 1e-9);
    assert!((v.dot(geom.up) + l * st * ca).abs() < 1e-9);
    assert!((v.dot(geom.neutral) - l * ct).abs() < 1e-9);
    assert!((p.marker - p.tip - p.outer_direction * geom.tip_offset).length() < 1e-12);
    // Zero tilts give core's chain.
    let flat = FingerAnatomy { tilt_deg: [0.0; 3], ..anatomy };
    let a = LongFingerAngles { mcp_flexion: 0.5, mcp_abduction: 0.1, pip: 0.9, dip: 0.4 };
    let (x, y) = (tilted_forward(&geom, &flat, &a), fingertrack_core::long_finger::forward(&geom, &a));
    for (u, w) in [(x.pip, y.pip), (x.dip, y.dip), (x.tip, y.tip), (x.marker, y.marker), (x.outer_palmar, y.outer_palmar)] {
        assert!((u - w).length() < 1e-12, "{u} {w}");
    }
}

#[test]
fn the_thumb_is_twisted_and_its_links_differ() {
    let hand = realistic(4, Side::Right);
    let geom = hand.thumb.unwrap();
    let rest = hand.thumb_rest.unwrap();
    let twist = hand.anatomy.as_ref().unwrap().thumb.twist_deg;
    assert!((4.0..=20.0).contains(&twist), "twist {twist}");
    assert!((geom.lengths[0] - geom.lengths[1]).abs() > 1.0, "{:?}", geom.lengths);
    let ip: f64 = 50.0;
    let cfg = ThumbAngles { mcp: 30f64.to_radians(), ip: ip.to_radians(), ..rest };
    let p = hand.thumb_pose(&cfg).unwrap();
    // CMC, MCP and IP span the MCP's plane; the tip leaves it by distal · sin(IP) · sin(twist).
    let n = plane_normal(p.cmc, p.mcp, p.ip);
    let off = (p.tip - p.ip).dot(n).abs();
    let expected = geom.lengths[2] * ip.to_radians().sin() * twist.to_radians().sin();
    assert!((off - expected).abs() < 1e-9, "{off} vs {expected}");
    // The model's planar thumb keeps every point in one plane.
    let planar = twisted_thumb_forward(&geom, &ThumbAnatomy { twist_deg: 0.0, drawn_twist_deg: twist }, &cfg);
    assert!((planar.tip - planar.ip).dot(plane_normal(planar.cmc, planar.mcp, planar.ip)).abs() < 1e-9);
    let core = fingertrack_core::thumb::forward(&geom, &cfg);
    assert!((core.tip - planar.tip).length() < 1e-12 && (core.nail_marker - planar.nail_marker).length() < 1e-12);
    // The straight thumb's nail is where the model puts it (the twist shows only when bent).
    let straight = hand.thumb_pose(&rest).unwrap();
    let model_straight = fingertrack_core::thumb::forward(&geom, &rest);
    assert!((straight.nail_marker - model_straight.nail_marker).length() < 1e-12);
    // Markers on the true geometry: the tip marker ahead along the outer axis, the nail marker at
    // [along, above] from the IP on the nail side.
    assert!((p.tip_marker - p.tip - p.outer_direction * geom.tip_offset).length() < 1e-12);
    assert!((p.nail_marker - p.ip - p.outer_direction * geom.nail[0] - p.nail_direction * geom.nail[1]).length() < 1e-12);
}

#[test]
fn realism_switches_are_independent_and_the_sim_is_deterministic() {
    let full = realistic(8, Side::Left);
    let none = realistic_hand(Side::Left, 1.0, 6.0, [10.0, 7.0], Realism::NONE, &mut Rng::new(8));
    let model = model_hand(Side::Left, 1.0, 6.0, [10.0, 7.0], &mut Rng::new(8));
    // Realism::NONE is the model hand's geometry (same layout draws).
    assert_eq!(none.long_fingers, model.long_fingers);
    assert_eq!(none.thumb, model.thumb);
    let lengths_only = realistic_hand(Side::Left, 1.0, 6.0, [10.0, 7.0], Realism { lengths: true, ..Realism::NONE }, &mut Rng::new(8));
    for ((_, a), (_, b)) in lengths_only.long_fingers.iter().zip(&full.long_fingers) {
        assert_eq!(a.lengths, b.lengths);
    }
    let a = lengths_only.anatomy.unwrap();
    let b = full.anatomy.unwrap();
    assert!(a.long.iter().all(|f| f.coupling.is_none() && f.tilt_deg == [0.0; 3]));
    assert_eq!(a.long.iter().map(|f| f.drawn_coupling).collect::<Vec<_>>(), b.long.iter().map(|f| f.coupling.unwrap()).collect::<Vec<_>>());

    let s = Scenario { seed: 21, hand: HandKind::Realistic(Realism::FULL), routine: Routine::Mixed, calibration_s: 2.0, tracking_s: 4.0, ..Scenario::default() };
    let (x, y) = (simulate(&s), simulate(&s));
    assert_eq!(x.tracking, y.tracking);
    assert_eq!(x.truth, y.truth);
    assert_eq!(x.calibration, y.calibration);
    let z = simulate(&Scenario { seed: 22, ..s.clone() });
    assert_ne!(x.truth, z.truth);
    // The realistic truth is not the model hand's.
    let m = simulate(&Scenario { hand: HandKind::Model, ..s });
    assert_ne!(m.truth[100].hands[0].fingers, x.truth[100].hands[0].fingers);
}

/// Core's calibration and tracking on realistic hands: they work, less accurately than on model
/// hands. The figures are printed.
#[test]
fn core_calibrates_and_tracks_realistic_hands() {
    for (seed, side) in [(1, Side::Right), (2, Side::Left), (3, Side::Right)] {
        // The paper's schedule (one marker per slot): identification by time slot.
        let s = Scenario { seed, side, hand: HandKind::Realistic(Realism::FULL), tracking_s: 10.0, ..Scenario::default() };
        let sim = simulate(&s);
        let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
        let (profile, _report) = calibrate(&device.hands[0], &sim.calibration).expect("calibration succeeds on a realistic hand");
        let (mut worst_mcp, mut worst_r): (f64, f64) = (0.0, 0.0);
        for (finger, truth) in &sim.hand.long_fingers {
            let got = profile.long_finger(*finger).unwrap();
            let e_mcp = (profile.hand_in_target.transform_point(got.geometry.mcp) - sim.hand.mounting.transform_point(truth.mcp)).length();
            let e_r = (got.geometry.straight_distance() - truth.straight_distance()).abs();
            worst_mcp = worst_mcp.max(e_mcp);
            worst_r = worst_r.max(e_r);
        }
        let thumb = profile.thumb.unwrap();
        let true_thumb = sim.hand.thumb.unwrap();
        let e_cmc = (profile.hand_in_target.transform_point(thumb.geometry.cmc) - sim.hand.mounting.transform_point(true_thumb.cmc)).length();
        let links = thumb.geometry.lengths;
        assert!(worst_mcp < 3.0 && worst_r < 1.5, "seed {seed}: MCP {worst_mcp:.2} mm, R {worst_r:.2} mm");

        let profile_file = fingertrack_core::profile::Profile { hands: vec![profile] };
        let mut tracker = Tracker::new(&device, &profile_file, TrackerSettings::default()).unwrap();
        let mut result = tracker.new_result();
        let (mut long_sq, mut long_n, mut thumb_sq, mut thumb_n) = (0.0, 0usize, 0.0, 0usize);
        for (frame, truth) in sim.tracking.iter().zip(&sim.truth) {
            tracker.process(frame, &mut result);
            for f in result.hands[0].fingers.iter().filter(|f| f.has_joints) {
                let t = truth.hands[0].fingers.iter().find(|t| t.finger == f.finger).unwrap();
                for j in 1..4 {
                    let e2 = (f.joints[j] - t.joints[j]).length_squared();
                    if f.finger == Finger::Thumb {
                        thumb_sq += e2;
                        thumb_n += 1;
                    } else {
                        long_sq += e2;
                        long_n += 1;
                    }
                }
            }
        }
        let (long_rms, thumb_rms) = ((long_sq / long_n as f64).sqrt(), (thumb_sq / thumb_n as f64).sqrt());
        eprintln!(
            "seed {seed} {side}: calibration worst MCP {worst_mcp:.2} mm, worst R {worst_r:.2} mm, thumb CMC {e_cmc:.2} mm, thumb links {:.1}/{:.1} (true {:.1}/{:.1}); tracking RMS long fingers (PIP, DIP, tip) {long_rms:.2} mm, thumb (MCP, IP, tip) {thumb_rms:.2} mm",
            links[0], links[1], true_thumb.lengths[0], true_thumb.lengths[1]
        );
        // A few mm: the model's assumptions cost that much on a realistic hand (the thumb most:
        // its equal links put the MCP ~8 mm off), but no marker is lost or swapped.
        assert!(long_rms.is_finite() && long_rms < 6.0 && thumb_rms < 8.0, "seed {seed}: {long_rms} {thumb_rms}");
    }
}
