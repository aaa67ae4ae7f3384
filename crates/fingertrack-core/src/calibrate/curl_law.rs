//! The coupling laws of a fitted curl turned into the tracker's family, and one finger's whole proportion fit.

use super::*;
use super::props::*;
use crate::coupling::{Coupling, CouplingLaw};
use crate::long_finger::PHI;
use glam::DVec2;

/// Relative MCP-to-marker distance d of a chain with the MCP straight (in-plane; `l3` = L3').
pub(crate) fn relative_distance(l1: f64, l2: f64, l3: f64, pip: f64, dip: f64) -> f64 {
    let u = |a: f64| DVec2::new(a.cos(), a.sin());
    (u(0.0) * l1 + u(pip) * l2 + u(pip + dip) * l3).length() / (l1 + l2 + l3)
}

/// The quadratic q(d) = PIP/DIP closest to the onset law DIP = k·max(0, PIP − p₀) (radians) on a
/// finger with proximal `l1`, middle `l2` and outer-plus-offset `l3`: PIP from the onset to 100° in
/// 0.5° steps where the DIP exceeds 1°, each weighted by |∂DIP/∂q| = DIP²/PIP (so the fit is
/// least squares in the DIP angle), solved as a 3 × 3 linear least-squares problem.
pub fn quadratic_from_onset(l1: f64, l2: f64, l3: f64, k: f64, p0: f64) -> Coupling {
    quadratic_from_law(l1, l2, l3, k, p0, f64::INFINITY)
}

/// [`quadratic_from_onset`] for the onset law held at a DIP limit (radians; ∞ for none):
/// DIP = min(k·max(0, PIP − p₀), limit).
pub fn quadratic_from_law(l1: f64, l2: f64, l3: f64, k: f64, p0: f64, limit: f64) -> Coupling {
    quadratic_for_dip(l1, l2, l3, |pip| limited_dip(k, p0, limit, pip)).unwrap_or(Coupling::Constant { ratio: 1.0 / k.max(1e-3) })
}

/// The tracker's coupling for a law of its own family that the curl found held at a DIP limit
/// (radians): the law itself, or its weighted least-squares quadratic of DIP = min(law, limit)
/// (as [`quadratic_from_law`]), whichever has the smaller RMS DIP difference over PIP 0–100°
/// from the law with its limit (the law itself is exact below the limit, so a limit reached only
/// at the top keeps it); returns it and its largest difference there (degrees).
pub fn coupling_with_limit(law: Coupling, l1: f64, l2: f64, l3: f64, limit: f64) -> (Coupling, f64) {
    let target = |pip: f64| law_dip(&law, l1, l2, l3, pip).min(limit);
    let diffs = |q: &Coupling| -> Vec<f64> { (0..=100).map(|i| {
        let pip = (i as f64).to_radians();
        (law_dip(q, l1, l2, l3, pip) - target(pip)).abs().to_degrees()
    }).collect() };
    let rms = |d: &[f64]| (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    let max = |d: &[f64]| d.iter().copied().fold(0.0, f64::max);
    let own = diffs(&law);
    match quadratic_for_dip(l1, l2, l3, target).filter(|q| q.validate().is_ok()) {
        Some(q) => {
            let d = diffs(&q);
            if rms(&d) < rms(&own) { (q, max(&d)) } else { (law, max(&own)) }
        }
        None => (law, max(&own)),
    }
}

/// The quadratic q(d) = PIP/DIP closest to a DIP law `dip_of(PIP)` (radians) in the DIP angle:
/// PIP 0–100° in 0.5° steps where the DIP exceeds 1°, weighted by (DIP²/PIP)².
pub(crate) fn quadratic_for_dip(l1: f64, l2: f64, l3: f64, dip_of: impl Fn(f64) -> f64) -> Option<Coupling> {
    let mut ata = [[0.0; 3]; 3];
    let mut atb = [0.0; 3];
    for i in 0..=200 {
        let pip = (i as f64 * 0.5).to_radians();
        let dip = dip_of(pip);
        if dip < 1f64.to_radians() {
            continue;
        }
        let d = relative_distance(l1, l2, l3, pip, dip);
        let w = (dip * dip / pip).powi(2);
        let row = [1.0, d, d * d];
        let q = pip / dip;
        for a in 0..3 {
            atb[a] += w * row[a] * q;
            for b in 0..3 {
                ata[a][b] += w * row[a] * row[b];
            }
        }
    }
    let inv = fit::invert(ata)?;
    let c: Vec<f64> = (0..3).map(|a| (0..3).map(|b| inv[a][b] * atb[b]).sum()).collect();
    Some(Coupling::Quadratic { c0: c[0], c1: c[1], c2: c[2] })
}

/// The DIP angle (radians) a coupling law gives with a PIP angle on a finger with the MCP straight:
/// the α with q(d(PIP, α))·α = PIP, by bisection over α ∈ [0, 120°] (the smallest root); an
/// onset law's own DIP of the PIP.
pub fn law_dip(coupling: &impl CouplingLaw, l1: f64, l2: f64, l3: f64, pip: f64) -> f64 {
    if pip <= 0.0 {
        return 0.0;
    }
    if let Some(law) = coupling.onset_law() {
        return law.dip(pip);
    }
    let h = |a: f64| coupling.pip_per_dip(relative_distance(l1, l2, l3, pip, a).min(1.0)) * a - pip;
    // First sign change on a grid, then bisection.
    let steps = 240;
    let hi_max = 120f64.to_radians();
    let mut lo = 0.0;
    let mut hi = hi_max;
    for i in 1..=steps {
        let a = hi_max * i as f64 / steps as f64;
        if h(a) >= 0.0 {
            hi = a;
            break;
        }
        lo = a;
    }
    crate::long_finger::bisect_rising(h, lo, hi, 60)
}

/// Largest |DIP| difference (degrees) between a coupling law and the onset law over PIP 0–100° (1° steps).
pub fn onset_law_error_deg(coupling: &impl CouplingLaw, l1: f64, l2: f64, l3: f64, k: f64, p0: f64) -> f64 {
    law_error_deg(coupling, l1, l2, l3, k, p0, f64::INFINITY)
}

/// [`onset_law_error_deg`] against the onset law held at a DIP limit (radians; ∞ for none).
pub fn law_error_deg(coupling: &impl CouplingLaw, l1: f64, l2: f64, l3: f64, k: f64, p0: f64, limit: f64) -> f64 {
    (0..=100)
        .map(|i| {
            let pip = (i as f64).to_radians();
            (law_dip(coupling, l1, l2, l3, pip) - limited_dip(k, p0, limit, pip)).abs().to_degrees()
        })
        .fold(0.0, f64::max)
}

/// What became of the DIP-hold/curl step for one long finger.
#[derive(Clone, Debug, PartialEq)]
pub struct FingerProportions {
    pub finger: crate::anatomy::Finger,
    pub hold: Result<DipHold, String>,
    pub curl: Result<CurlFit, String>,
    /// The lengths the profile got (the φ split when nothing was applied).
    pub lengths: [f64; 3],
    /// The finger's own coupling when applied (`None`: the hand's, the paper's).
    pub coupling: Option<Coupling>,
}

/// The DIP-hold/curl step for one finger: `after` its samples from the step's start (hand
/// coordinates), `delta` the inside threshold (mm). Sets the geometry's lengths (and returns the
/// finger's own coupling) from what the fits determined: both parts → L1, L2, L3' − offset and the
/// fitted coupling; the DIP hold alone → the distal, the rest split by φ; otherwise unchanged.
pub fn fit_finger(
    finger: crate::anatomy::Finger,
    geometry: &mut LongFingerGeometry,
    after: &[(u64, DVec3)],
    delta: f64,
    limits: &CalibrationLimits,
) -> FingerProportions {
    let parts = split_steps(after, geometry.mcp, geometry.straight_distance(), delta);
    let missing = |what: &str, how: &str| format!("{what}: not in the recording ({how})");
    let hold = if parts.hold.is_empty() {
        Err(missing("DIP hold", "bend each finger tip alone, its middle phalanx held straight by the other hand, 0–70° several times"))
    } else {
        fit_dip_hold(geometry, &parts.hold, limits)
    };
    let curl = match (&hold, parts.curl.is_empty()) {
        (_, true) => Err(missing("curl", "curl all fingers at the middle and end joints as far as they go (~110°, the tips into the fingers' base crease), knuckles still, slowly several times")),
        (Err(_), false) => Err("curl: found but not fitted: it needs the DIP hold's outer length".to_string()),
        (Ok(h), false) => fit_curl_after_hold(geometry, h, &parts.curl, limits),
    };
    let r = geometry.straight_distance();
    let t = geometry.tip_offset;
    let mut coupling = None;
    match (&hold, &curl) {
        (Ok(_), Ok(c)) => {
            geometry.lengths = c.lengths;
            coupling = c.coupling;
        }
        (Ok(h), Err(_)) => {
            let s = r - h.outer_mm;
            geometry.lengths = [s * PHI / (1.0 + PHI), s / (1.0 + PHI), h.outer_mm - t];
        }
        _ => {}
    }
    FingerProportions { finger, hold, curl, lengths: geometry.lengths, coupling }
}

// --- Progress helpers (for the guided calibration's step list, `calibrate::progress`) ---

/// A rough PIP angle (degrees) the curl samples so far reached, for the guide's progress before
/// [`fit_curl`] can fit them: the smallest MCP-to-marker distance of the `samples` (hand
/// coordinates) relative to the straight distance R, turned into the PIP angle of a chain with
/// the MCP straight, L3' = `outer`, the rest split by φ and DIP = ⅔·PIP (the classic relation),
/// by bisection over 0–100° (where that distance falls monotonically). 0 when there are no samples. Only a guide: the fit's own
/// [`CurlFit::max_pip_deg`] replaces it once the curl is fitted.
pub fn curl_pip_estimate_deg(geometry: &LongFingerGeometry, outer: f64, samples: &[(u64, DVec3)]) -> f64 {
    let r = geometry.straight_distance();
    let d_min = samples.iter().map(|s| (s.1 - geometry.mcp).length() / r).fold(f64::INFINITY, f64::min);
    if !(d_min.is_finite() && r > outer && outer > 0.0) {
        return 0.0;
    }
    let rest = r - outer;
    let (l1, l2) = (rest * PHI / (1.0 + PHI), rest / (1.0 + PHI));
    let d = |pip: f64| relative_distance(l1, l2, outer, pip, 2.0 / 3.0 * pip);
    let (mut lo, mut hi) = (0.0f64, 100f64.to_radians());
    if d_min >= d(lo) {
        return 0.0;
    }
    if d_min <= d(hi) {
        return hi.to_degrees();
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if d(mid) > d_min { lo = mid } else { hi = mid }
    }
    (0.5 * (lo + hi)).to_degrees()
}
