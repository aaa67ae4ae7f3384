#![cfg(test)]
//! Tests of the tip hold and the curl.

use super::props::*;
use super::*;
use crate::long_finger::{LongFingerAngles, forward};

fn noise(state: &mut u64) -> f64 {
    // Sum of four uniforms: ≈ normal with SD 0.25 mm.
    let mut u = 0.0;
    for _ in 0..4 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        u += (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
    }
    u * 0.25 * 3f64.sqrt()
}

fn finger() -> LongFingerGeometry {
    LongFingerGeometry::new(DVec3::new(0.0, 0.0, -10.0), DVec3::Z, DVec3::X, 1.0, [44.0, 27.0, 21.0], 6.0)
}

/// Hand-computed: the quadratic family contains a constant ratio, so an onset at 0 (DIP = k·PIP
/// exactly) is fitted as q = 1/k with no DIP error; and the weighted fit of a real onset law stays
/// within a few degrees of it.
#[test]
fn quadratic_from_onset_by_hand() {
    match quadratic_from_onset(44.0, 27.0, 27.0, 0.5, 0.0) {
        Coupling::Quadratic { c0, c1, c2 } => {
            assert!((c0 - 2.0).abs() < 1e-6 && c1.abs() < 1e-6 && c2.abs() < 1e-6, "{c0} {c1} {c2}");
        }
        other => panic!("{other:?}"),
    }
    let q = quadratic_from_onset(44.0, 27.0, 27.0, 0.7, 15f64.to_radians());
    q.validate().unwrap();
    let e = onset_law_error_deg(&q, 44.0, 27.0, 27.0, 0.7, 15f64.to_radians());
    assert!(e < 7.0, "{e}");
    let paper = onset_law_error_deg(&Coupling::Paper, 44.0, 27.0, 27.0, 0.7, 15f64.to_radians());
    assert!(e < paper, "{e} vs paper {paper}");
    // law_dip inverts a constant ratio exactly.
    let d = law_dip(&Coupling::Constant { ratio: 2.0 }, 44.0, 27.0, 27.0, 1.0);
    assert!((d - 0.5).abs() < 1e-9, "{d}");
}

/// The DIP hold (150 samples) and the curl (600 samples, the Fisher analysis's case) on a
/// model-conforming finger with an onset law, 0.25 mm noise:
/// L3' to 0.3 mm, the proximal and middle lengths to 0.6 mm (5 % of 27 mm is 1.35 mm), the ratio
/// to 0.1; missing parts fall back and say what to repeat.
#[test]
fn hold_and_curl_recover_proportions_and_coupling() {
    let g = finger();
    let limits = CalibrationLimits::default();
    let mut st = 7u64;
    let flex = 15f64.to_radians();
    let (k, p0) = (0.62, 12f64.to_radians());
    let mut jitter = |p: DVec3| p + DVec3::new(noise(&mut st), noise(&mut st), noise(&mut st));
    let hold: Vec<(u64, DVec3)> = (0..150)
        .map(|i| {
            let dip = 30f64.to_radians() * (1.0 - (i as f64 * 0.08).cos());
            (i, jitter(forward(&g, &LongFingerAngles { mcp_flexion: flex, dip, ..Default::default() }).marker))
        })
        .collect();
    let curl: Vec<(u64, DVec3)> = (0..600)
        .map(|i| {
            let pip = 50f64.to_radians() * (1.0 - (i as f64 * 0.025).cos());
            let a = LongFingerAngles { mcp_flexion: flex, pip, dip: onset_dip(k, p0, pip), ..Default::default() };
            (1000 + i, jitter(forward(&g, &a).marker))
        })
        .collect();
    let mut guess = LongFingerGeometry { lengths: crate::long_finger::fibonacci_lengths(92.0), ..g };
    let h = fit_dip_hold(&guess, &hold, &limits).unwrap();
    assert!((h.outer_mm - 27.0).abs() < 0.3, "{h:?}");
    assert!(h.outer_sd_mm > 0.0 && h.outer_sd_mm < 0.3, "{h:?}");
    assert!(h.dip_mismatch_mm.abs() < 1.5, "{h:?}");
    let c = fit_curl(&guess, h.outer_mm, &curl, &limits).unwrap();
    assert!((c.lengths[0] - 44.0).abs() < 0.6 && (c.lengths[1] - 27.0).abs() < 0.6, "{c:?}");
    assert!((c.lengths[2] - 21.0).abs() < 0.3, "{c:?}");
    assert!((c.ratio - k).abs() < 0.1, "{c:?}");
    assert!((c.mcp_flexion_deg - 15.0).abs() < 1.0, "{c:?}");
    assert!(c.length_sd[0] > 0.0 && c.length_sd[0] < 0.6, "{c:?}");
    assert!(c.max_pip_deg > 95.0 && c.coupling.is_some(), "{c:?}");
    // A 12° onset to PIP 100° is, at this noise, a constant ratio for the tip path (Δχ² < 1):
    // the selection takes either, the lengths the same.
    assert!(matches!(c.law, CurlLaw::Onset | CurlLaw::Constant), "{:?}", c.laws);
    // The DIP (at most 55° here) never stops: no limit.
    assert_eq!(c.dip_limit_deg, None, "{c:?}");
    // End to end through the split: the hold, a gap on the sphere, the curl.
    let mut all = hold.clone();
    all.extend(curl.iter().copied());
    let fp = fit_finger(crate::anatomy::Finger::Middle, &mut guess, &all, 1.0, &limits);
    assert!(fp.hold.is_ok() && fp.curl.is_ok(), "{fp:?}");
    assert!((guess.lengths[1] - 27.0).abs() < 0.6, "{:?}", guess.lengths);
    // Only a curl: nothing applied, and the report says what to repeat.
    let mut only = LongFingerGeometry { lengths: crate::long_finger::fibonacci_lengths(92.0), ..g };
    let fp = fit_finger(crate::anatomy::Finger::Middle, &mut only, &curl, 1.0, &limits);
    assert!(fp.hold.as_ref().unwrap_err().contains("bend each finger tip"), "{fp:?}");
    assert!(fp.curl.is_err() && fp.coupling.is_none());
    assert_eq!(only.lengths, crate::long_finger::fibonacci_lengths(92.0));
}

/// A DIP hold and a curl to PIP 110° of a finger with `lengths` whose DIP follows `law`
/// (PIP = q(d)·DIP), 0.25 mm noise; returns the finger's fit from φ-split starting lengths.
fn law_finger(lengths: [f64; 3], law: Coupling, seed: u64) -> (LongFingerGeometry, FingerProportions) {
    let g = LongFingerGeometry { lengths, ..finger() };
    let limits = CalibrationLimits::default();
    let mut st = seed;
    let flex = 15f64.to_radians();
    let l3 = lengths[2] + g.tip_offset;
    let mut jitter = |p: DVec3| p + DVec3::new(noise(&mut st), noise(&mut st), noise(&mut st));
    let mut all: Vec<(u64, DVec3)> = (0..150)
        .map(|i| {
            let dip = 30f64.to_radians() * (1.0 - (i as f64 * 0.08).cos());
            (i, jitter(forward(&g, &LongFingerAngles { mcp_flexion: flex, dip, ..Default::default() }).marker))
        })
        .collect();
    // Parametrised by the DIP as the simulator does (PIP = the coupled PIP of each DIP), to the
    // DIP whose PIP is 110° or 70° (the simulator's DIP cap), whichever comes first.
    let (mut lo, mut hi) = (0.0, 2.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if crate::long_finger::coupled_pip(&g, &law, mid) < 110f64.to_radians() { lo = mid } else { hi = mid }
    }
    let _ = l3;
    let top = lo.min(70f64.to_radians());
    all.extend((0..600).map(|i| {
        let dip = 0.5 * top * (1.0 - (i as f64 * 0.025).cos());
        let pip = crate::long_finger::coupled_pip(&g, &law, dip);
        (1000 + i, jitter(forward(&g, &LongFingerAngles { mcp_flexion: flex, pip, dip, ..Default::default() }).marker))
    }));
    let mut guess = LongFingerGeometry { lengths: crate::long_finger::fibonacci_lengths(g.length()), ..g };
    let fp = fit_finger(crate::anatomy::Finger::Middle, &mut guess, &all, 1.0, &limits);
    (guess, fp)
}

/// [`law_finger`]'s curl alone, fitted with the true L3' (a fixed law's path is rigid: an L3'
/// 0.2 mm off, as a DIP hold gives, costs it ~0.25 mm RMS, see docs/method.md).
fn law_curl(lengths: [f64; 3], law: Coupling, seed: u64) -> CurlFit {
    let g = LongFingerGeometry { lengths, ..finger() };
    let mut st = seed;
    let (mut lo, mut hi) = (0.0, 2.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if crate::long_finger::coupled_pip(&g, &law, mid) < 110f64.to_radians() { lo = mid } else { hi = mid }
    }
    let top = lo.min(70f64.to_radians());
    let curl: Vec<(u64, DVec3)> = (0..600)
        .map(|i| {
            let dip = 0.5 * top * (1.0 - (i as f64 * 0.025).cos());
            let pip = crate::long_finger::coupled_pip(&g, &law, dip);
            let p = forward(&g, &LongFingerAngles { mcp_flexion: 0.26, pip, dip, ..Default::default() }).marker;
            (i, p + DVec3::new(noise(&mut st), noise(&mut st), noise(&mut st)))
        })
        .collect();
    let guess = LongFingerGeometry { lengths: crate::long_finger::fibonacci_lengths(g.length()), ..g };
    fit_curl(&guess, lengths[2] + g.tip_offset, &curl, &CalibrationLimits::default()).unwrap()
}

/// The curl's model selection (BIC), given L3': a finger that follows the paper's coupling
/// exactly with its own (non-φ) lengths gets the paper's law and the lengths fitted with it
/// (to 0.6 mm), not the onset law's approximation (which finds a false split); a constant ratio
/// (the classic DIP = ⅔·PIP) is found as one; each candidate's χ² is reported.
#[test]
fn curl_chooses_the_law_the_finger_follows() {
    let c = law_curl([44.0, 27.0, 21.0], Coupling::Paper, 5);
    assert_eq!(c.law, CurlLaw::Paper, "{c:?}");
    assert_eq!(c.coupling, Some(Coupling::Paper));
    assert!((c.lengths[0] - 44.0).abs() < 0.6 && (c.lengths[1] - 27.0).abs() < 0.6, "{c:?}");
    let law = |l: CurlLaw| c.laws.iter().flatten().find(|x| x.law == l).copied().unwrap();
    // χ² of the true law ≈ n (600); the onset law's clearly above it.
    assert!(law(CurlLaw::Paper).chi2 < 1.2 * 600.0, "{:?}", c.laws);
    assert!(law(CurlLaw::Onset).chi2 > law(CurlLaw::Paper).chi2 + 50.0, "{:?}", c.laws);
    // No DIP hold given: no paper-model candidate.
    assert!(c.laws[4].is_none());

    let c = law_curl([44.0, 27.0, 21.0], Coupling::Constant { ratio: 1.5 }, 9);
    assert_eq!(c.law, CurlLaw::Constant, "{c:?}");
    match c.coupling {
        Some(Coupling::Constant { ratio }) => assert!((ratio - 1.5).abs() < 0.05, "{ratio}"),
        other => panic!("{other:?}"),
    }
    assert!((c.lengths[0] - 44.0).abs() < 0.6 && (c.lengths[1] - 27.0).abs() < 0.6, "{c:?}");
}

/// A finger that is the paper's model (φ lengths, the paper's coupling): the selection keeps
/// the paper model, so the profile is exactly the φ split of L and the hand's coupling.
#[test]
fn curl_keeps_the_paper_model_on_a_model_finger() {
    let phi = crate::long_finger::fibonacci_lengths(92.0);
    let (g, fp) = law_finger(phi, Coupling::Paper, 13);
    let c = fp.curl.as_ref().unwrap();
    assert_eq!(c.law, CurlLaw::PaperModel, "{:?}", c.laws);
    assert_eq!(fp.coupling, None);
    let again = crate::long_finger::fibonacci_lengths(g.length());
    assert!(g.lengths.iter().zip(again).all(|(a, b)| (a - b).abs() < 1e-9), "{:?}", g.lengths);
    assert!((g.length() - 92.0).abs() < 1e-9);
}

/// A hook fist to PIP 110° whose DIP stops at its limit (80°, reached from PIP ~89° on with
/// k = 0.95, p₀ = 5°): the limit is fitted (to 3°) and the lengths stay as good as without one;
/// the same law without the limit in the model would bend the path wrongly at the top.
#[test]
fn curl_with_a_dip_limit_recovers_it() {
    let g = finger();
    let limits = CalibrationLimits::default();
    let mut st = 11u64;
    let (k, p0, stop) = (0.95, 5f64.to_radians(), 80f64.to_radians());
    let curl: Vec<(u64, DVec3)> = (0..600)
        .map(|i| {
            let pip = 55f64.to_radians() * (1.0 - (i as f64 * 0.025).cos());
            let a = LongFingerAngles { mcp_flexion: 0.2, pip, dip: onset_dip(k, p0, pip).min(stop), ..Default::default() };
            let p = forward(&g, &a).marker;
            (i, p + DVec3::new(noise(&mut st), noise(&mut st), noise(&mut st)))
        })
        .collect();
    let c = fit_curl(&g, 27.0, &curl, &limits).unwrap();
    assert!((c.lengths[0] - 44.0).abs() < 0.6 && (c.lengths[1] - 27.0).abs() < 0.6, "{c:?}");
    assert!((c.dip_limit_deg.unwrap() - 80.0).abs() < 3.0, "{c:?}");
    assert!(c.dip_limit_sd_deg > 0.0 && c.dip_limit_sd_deg < 2.0, "{c:?}");
    assert!((c.ratio - k).abs() < 0.1, "{c:?}");
    // The tracker's coupling follows the held DIP: at PIP 100° within 5° of 80°.
    let q = c.coupling.unwrap();
    let d = law_dip(&q, 44.0, 27.0, 27.0, 100f64.to_radians()).to_degrees();
    assert!((d - 80.0).abs() < 5.0, "{d}");
}

/// A straight finger swinging about its MCP has no step; the same followed by dipping inside
/// the sphere has one, starting where the marker leaves it.
#[test]
fn step_start_is_where_the_marker_leaves_the_sphere() {
    let g = finger();
    let limits = CalibrationLimits::default();
    let mut st = 3u64;
    let mut samples: Vec<(u64, DVec3)> = (0..600)
        .map(|i| {
            let flex = (17.5 + 42.5 * (i as f64 * 0.03).sin()).to_radians();
            let p = forward(&g, &LongFingerAngles { mcp_flexion: flex, ..Default::default() }).marker;
            (i, p + DVec3::new(noise(&mut st), noise(&mut st), noise(&mut st)))
        })
        .collect();
    assert_eq!(curl_step_start(&samples, &limits), None);
    for i in 600..900u64 {
        let pip = 50f64.to_radians() * (1.0 - ((i - 600) as f64 * 0.05).cos());
        let p = forward(&g, &LongFingerAngles { mcp_flexion: 0.3, pip, dip: 0.5 * pip, ..Default::default() }).marker;
        samples.push((i, p));
    }
    let start = curl_step_start(&samples, &limits).unwrap();
    assert!((600..620).contains(&start), "{start}");
}
