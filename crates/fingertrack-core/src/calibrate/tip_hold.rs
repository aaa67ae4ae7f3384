//! The tip hold (DIP hold): each long finger's outer phalanx + marker offset; where the hold and curl start.
//!
//! Phalanx proportions and per-finger DIP/PIP coupling from two optional calibration motions,
//! recorded after the paper's sprawl and thumb circling:
//!
//! - **DIP hold** (the hand-therapy "blocking" exercise): one long finger at a time, its middle
//!   phalanx held straight by the other hand, bends only its DIP. The MCP and the PIP stand still,
//!   so the marker traces a circle about the DIP: its radius is L3' = distal + marker offset
//!   ([`fit_dip_hold`]).
//! - **Curl** (hook fist): all long fingers curl their PIP as far as they go (0 → ~110°, the top
//!   of the range determines the split most) with the DIP following each finger's own law, the
//!   MCPs still. With L3' fixed, a least-squares fit of the marker path in the
//!   finger's bending plane gives the proximal length L1 (the middle one is L2 = R − L3' − L1, R the
//!   sprawl's straight distance), the MCP's constant flexion and the coupling
//!   DIP = min(k·max(0, PIP − p₀), limit), the limit only when the DIP clearly stops ([`fit_curl`]); each sample's PIP angle is a nuisance parameter
//!   (nearest point on the model path). The tip path alone does not separate L2 from L3' (they trade
//!   against the coupling ratio), which is why the DIP hold comes first.
//!
//! The fitted onset-linear law is turned into the tracker's coupling family, the quadratic
//! q(d) = PIP/DIP ([`Coupling::Quadratic`], which contains the paper's law and a constant ratio),
//! by a least-squares fit weighted to the DIP angle ([`quadratic_from_onset`]). The onset family
//! does not contain the paper's law, so the curl is also fitted with laws of the tracker's own
//! family — the paper's, a constant ratio, a free quadratic and (after a DIP hold) the paper's
//! whole model with φ proportions — each with its own lengths and MCP flexion, and the law is
//! chosen by BIC ([`CurlLaw`], [`CurlFit::laws`]; docs/method.md, "Phalanx proportions").
//!
//! Both steps are found in the recording by themselves ([`curl_step_start`], [`split_steps`]): after
//! the sprawl a straight finger's marker stays on the sphere of radius R about its MCP; a DIP hold
//! pulls it a little inside (up to ~10 mm), a curl far inside (more than [`CURL_DEPTH`] · R). Every
//! fit reports its values and their standard deviations (from the fit's covariance scaled by the
//! residual variance, samples taken as independent: a lower bound when errors are correlated in
//! time); above the documented limits the finger keeps φ proportions and the hand's coupling, and
//! the report says why and what to repeat.

use super::*;
use glam::DVec2;

/// A sample deeper inside its sphere than this fraction of R belongs to a curl, not a DIP hold
/// (a 70° DIP hold pulls the marker in by at most ~0.16 R; a 100° PIP curl by ~0.35 R).
pub const CURL_DEPTH: f64 = 0.2;
/// A DIP hold's inside samples are one cluster with no gap longer than this (frames; 1.25 s at
/// 120 Hz): between its cycles the tip passes the straight position in well under a second.
pub const HOLD_GAP_FRAMES: u64 = 150;
/// Smallest DIP arc (degrees) the DIP-hold circle must cover.
pub const MIN_DIP_HOLD_ARC_DEG: f64 = 30.0;
/// Fewest samples of a finger's marker while its tip is bent that a DIP hold is fitted on.
///
/// The hold's constrained fit has two parameters (the DIP's direction and L3'), and whether it is
/// used is decided by L3''s standard deviation ([`MAX_OUTER_SD_MM`]), estimated from the residuals
/// with n − 2 degrees of freedom. With 13 of them the estimated SD is, with 95 % confidence, at
/// least 1/1.5 of the true one (χ²₀.₀₅,₁₃ / 13 = 0.45 = 1/1.5²): a hold shown determined is
/// determined to within 1.5× its target. Fewer samples make the SD itself unreliable.
///
/// In time this is the marker's sample rate: with six time slots at 60 Hz each marker is seen
/// 10 times a second, so 1.5 s of tip bending (about 3 s of the hold: the tip spends about half
/// of a hold near straight); with passive markers at 60 Hz a quarter of a second.
pub const MIN_HOLD_SAMPLES: usize = 15;

/// The fewest hold samples under `limits` ([`MIN_HOLD_SAMPLES`], or fewer when the limits ask
/// for fewer samples of every fit).
pub fn min_hold_samples(limits: &CalibrationLimits) -> usize {
    MIN_HOLD_SAMPLES.min(limits.min_samples)
}

/// Largest standard deviation (mm) of L3' from the DIP hold for it to be used.
pub const MAX_OUTER_SD_MM: f64 = 0.6;
/// Largest standard deviation (mm) of the proximal and middle lengths from the curl.
pub const MAX_PHALANX_SD_MM: f64 = 1.0;
/// Largest DIP onset p₀ (degrees) the curl fit considers: in a hook fist the DIP follows the PIP
/// early (the classic DIP ≈ ⅔·PIP has no onset at all); a late onset (p₀ ≈ 70°, the DIP nearly
/// straight in a fist) fits a noisy tip path almost as well by trading the proximal against the
/// middle length, and is excluded by this bound.
pub const MAX_ONSET_DEG: f64 = 45.0;
/// The curl fit's DIP limit ranges from this (degrees; hand-facts.md: active DIP flexion 80–90°,
/// AAOS means 63–72°) ...
pub const MIN_DIP_LIMIT_DEG: f64 = 40.0;
/// ... to this, which stands for none (the DIP follows the PIP through the whole curl).
pub const NO_DIP_LIMIT_DEG: f64 = 150.0;
/// The DIP limit is fitted when at least this many curl samples reach it, otherwise there is none.
pub const MIN_LIMIT_SAMPLES: usize = 10;
/// ... and used when it lowers the curl fit's χ² by more than this (a 3 σ improvement).
pub const LIMIT_CHI2: f64 = 9.0;
/// Two curl fits (from different starts) whose proximal lengths differ by more than this (mm) and
/// whose costs are statistically indistinguishable make the split undetermined.
pub const AMBIGUOUS_SPLIT_MM: f64 = 2.0;
/// Largest standard deviation of the fitted coupling ratio k for the finger's own coupling to be
/// used, unless the DIP the law predicts is determined anyway ([`MAX_LAW_DIP_SD_DEG`]).
pub const MAX_RATIO_SD: f64 = 0.3;
/// The finger's own coupling is also used when the SD of the DIP its law predicts stays below
/// this (degrees) over PIP 0–100° (a poorly seen onset trades k against p₀ along a valley in
/// which the DIP barely changes).
pub const MAX_LAW_DIP_SD_DEG: f64 = 5.0;
/// The curl must bend the PIP at least this far (degrees, fitted) to determine the proportions.
pub const MIN_CURL_PIP_DEG: f64 = 60.0;

/// Where the optional DIP-hold/curl step starts in one long finger's marker samples (target
/// coordinates, in frame order), or `None`.
///
/// The rule: fit the straight finger's circle to the
/// samples before the current cut (at first the first third of them, which the sprawl begins), and
/// call a sample *inside* when it lies more than δ = max(1 mm, 4 × 1.4826 × MAD of the straight
/// samples' residuals) inside the circle's sphere. The step starts at the first inside sample that
/// begins a dense run (at least 5 of it and the next 9 samples inside), moved back to where the
/// marker left the sphere (residual above −δ/2); repeated until the cut stays (at most 5 times). Fewer than max(8, `min_samples`/3)
/// inside samples: no step, and the sprawl fit uses every sample as before.
pub fn curl_step_start(samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Option<u64> {
    if samples.len() < 3 * limits.min_samples.max(3) {
        return None;
    }
    let mut cut: Option<u64> = None;
    let first_third = samples[samples.len() / 3].0;
    for _ in 0..5 {
        let end = cut.unwrap_or(first_third);
        let before: Vec<DVec3> = samples.iter().filter(|s| s.0 < end).map(|s| s.1).collect();
        if before.len() < limits.min_samples {
            return cut;
        }
        let c = fit::fit_circle_3d(&before).ok()?;
        let residual = |p: DVec3| (p - c.center).length() - c.radius;
        let mut straight: Vec<f64> = before.iter().map(|p| residual(*p)).collect();
        let median = median_of(&mut straight);
        let mut dev: Vec<f64> = straight.iter().map(|e| (e - median).abs()).collect();
        let delta = fit::mad_outlier_tolerance(median_of(&mut dev));
        let r: Vec<f64> = samples.iter().map(|s| residual(s.1) - median).collect();
        let inside: Vec<usize> = (0..samples.len()).filter(|&i| r[i] < -delta).collect();
        if inside.len() < (limits.min_samples / 3).max(8) {
            return cut;
        }
        // The first inside sample that begins a dense run (at least 5 of the next 10 samples
        // inside): isolated noise does not start the step, a DIP hold's first cycle does.
        let is_inside: Vec<bool> = r.iter().map(|x| *x < -delta).collect();
        let Some(mut start) = inside.iter().copied().find(|&i| is_inside[i..(i + 10).min(r.len())].iter().filter(|b| **b).count() >= 5) else { return cut };
        while start > 0 && r[start - 1] < -0.5 * delta {
            start -= 1;
        }
        let frame = samples[start].0;
        if cut == Some(frame) {
            break;
        }
        cut = Some(frame);
    }
    cut
}


/// Where a long finger's own motion inside its straight sphere begins after frame `after` (its
/// marker's samples in target coordinates, frame order), or `None`.
///
/// The sphere is the circle fitted to its samples before `reference_end` (the straight finger's),
/// δ as in [`curl_step_start`]. The tip hold and the curl bend the finger and straighten it again,
/// several times: their signature is an *excursion* — the marker leaving the sphere (residual
/// above −δ/2), going more than [`EXCURSION_MM`] inside and coming back onto it — followed by
/// another one within [`HOLD_GAP_FRAMES`]. A finger moving once from one posture to another (the
/// fingers opening after the thumb's press, relaxing during a pinch) makes no excursion, and a
/// finger resting bent makes none either. The motion starts where its first excursion leaves
/// the sphere.
pub fn later_motion_start(samples: &[(u64, DVec3)], reference_end: u64, after: u64, limits: &CalibrationLimits) -> Option<u64> {
    let reference: Vec<DVec3> = samples.iter().filter(|s| s.0 < reference_end).map(|s| s.1).collect();
    if reference.len() < limits.min_samples {
        return None;
    }
    let c = fit::fit_circle_3d(&reference).ok()?;
    let residual = |p: DVec3| (p - c.center).length() - c.radius;
    let mut straight: Vec<f64> = reference.iter().map(|p| residual(*p)).collect();
    let median = median_of(&mut straight);
    let mut dev: Vec<f64> = straight.iter().map(|e| (e - median).abs()).collect();
    let delta = (4.0 * 1.4826 * median_of(&mut dev)).max(1.0);
    let later: Vec<(u64, DVec3)> = samples.iter().copied().filter(|s| s.0 > after).collect();
    let r: Vec<f64> = later.iter().map(|s| residual(s.1) - median).collect();
    let excursions = excursions(&later, &r, delta);
    excursions.windows(2).find(|w| w[1].0.saturating_sub(w[0].1) <= HOLD_GAP_FRAMES).map(|w| w[0].0)
}

/// How far (mm) inside its sphere a marker must go for an excursion ([`later_motion_start`]):
/// a tip bent through 30° or more pulls it in by several mm, marker noise and drift by a fraction.
pub const EXCURSION_MM: f64 = 3.0;

/// The excursions of a marker inside its sphere: (first frame, last frame) of each run of
/// samples that leaves the sphere (residual `r` above −`delta`/2 before it), goes more than
/// [`EXCURSION_MM`] (and δ) inside and comes back onto the sphere; in frame order.
fn excursions(samples: &[(u64, DVec3)], r: &[f64], delta: f64) -> Vec<(u64, u64)> {
    let on = |x: f64| x > -0.5 * delta;
    let depth = EXCURSION_MM.max(delta);
    let mut out = Vec::new();
    let mut i = 0;
    while i < r.len() {
        // On the sphere at i, leaving it at i + 1.
        if !(on(r[i]) && i + 1 < r.len() && !on(r[i + 1])) {
            i += 1;
            continue;
        }
        let Some(back) = (i + 1..r.len()).find(|&k| on(r[k])) else { break };
        if r[i + 1..back].iter().any(|x| *x < -depth) {
            out.push((samples[i].0, samples[back].0));
        }
        i = back;
    }
    out
}

/// One long finger's samples after the step's start, split into the DIP hold and the curl (the
/// curl up to where its deep samples end, [`curl_end`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepSamples {
    /// Hand coordinates, frame order.
    pub hold: Vec<(u64, DVec3)>,
    pub curl: Vec<(u64, DVec3)>,
}

/// Splits a finger's samples after the step's start (hand coordinates) by their depth inside the
/// sphere of radius `radius` about `mcp`: the curl begins where the marker last left the sphere
/// (residual above −`delta`/4) before its first sample deeper than [`CURL_DEPTH`] · R; the DIP hold is
/// the largest cluster of samples more than `delta` inside before that and not still
/// ([`STILL_FRAMES`]; no gap over [`HOLD_GAP_FRAMES`]), from its first to its last sample.
pub fn split_steps(samples: &[(u64, DVec3)], mcp: DVec3, radius: f64, delta: f64) -> StepSamples {
    let r: Vec<f64> = samples.iter().map(|s| (s.1 - mcp).length() - radius).collect();
    let curl_from = match r.iter().position(|&x| x < -CURL_DEPTH * radius) {
        Some(deep) => (0..deep).rev().find(|&i| r[i] > -0.25 * delta).map_or(0, |i| i + 1),
        None => samples.len(),
    };
    // A finger held still inside its sphere (relaxed, bent a little, while another finger does
    // its hold) is no DIP hold: only the samples that move count.
    let inside: Vec<usize> = (0..curl_from).filter(|&i| r[i] < -delta && !still_at(samples, i)).collect();
    // The finger's own hold: the largest cluster of inside samples, split where no sample is
    // inside for more than [`HOLD_GAP_FRAMES`] frames (other fingers' holds, stray samples).
    let mut best: Option<(usize, usize)> = None;
    let mut from = 0;
    for w in 0..inside.len() {
        let last = w + 1 == inside.len() || samples[inside[w + 1]].0 - samples[inside[w]].0 > HOLD_GAP_FRAMES;
        if last {
            if best.is_none_or(|(a, b)| w - from > b - a) {
                best = Some((from, w));
            }
            from = w + 1;
        }
    }
    let hold = match best {
        Some((a, b)) if b - a + 1 >= 8 => samples[inside[a]..=inside[b]].to_vec(),
        _ => Vec::new(),
    };
    StepSamples { hold, curl: samples[curl_from..curl_end(&r, samples, curl_from, radius, delta)].to_vec() }
}

/// A DIP hold whose plain circle fit is more than this far off its samples (mm RMS; a held
/// finger's is a few tenths) is fitted on the samples on its circle alone.
pub const TRIM_ABOVE_RMS_MM: f64 = 1.0;

/// A marker whose samples within this many frames of a sample span less than [`STILL_MM`] is
/// still there (0.375 s at 120 Hz: a DIP bend moves the tip by tens of mm in that time).
pub const STILL_FRAMES: u64 = 45;
/// See [`STILL_FRAMES`] (mm).
pub const STILL_MM: f64 = 5.0;

/// True when the marker is still around sample `i` ([`STILL_FRAMES`], [`STILL_MM`]).
fn still_at(samples: &[(u64, DVec3)], i: usize) -> bool {
    let (f, p) = samples[i];
    let near = |s: &&(u64, DVec3)| s.0.abs_diff(f) <= STILL_FRAMES;
    let before = samples[..i].iter().rev().take_while(near);
    let after = samples[i + 1..].iter().take_while(near);
    let mut n = 0;
    let mut spread = 0.0f64;
    for s in before.chain(after) {
        n += 1;
        spread = spread.max((s.1 - p).length());
    }
    n >= 2 && 2.0 * spread < STILL_MM
}

/// The curl's deep samples are one cluster with no gap longer than this (frames; 3.75 s at
/// 120 Hz): between slow curls a finger spends a few seconds shallower than [`CURL_DEPTH`] · R.
pub const CURL_GAP_FRAMES: u64 = 3 * HOLD_GAP_FRAMES;

/// Where the curl ends (exclusive index): its deep samples (more than [`CURL_DEPTH`] · R inside
/// the sphere) are one cluster with no gap over [`CURL_GAP_FRAMES`]; the curl ends when
/// the marker is back on the sphere after the cluster's last deep sample (what follows — the
/// hand moving to the table, the presses, the pinches — is no curl).
fn curl_end(r: &[f64], samples: &[(u64, DVec3)], from: usize, radius: f64, delta: f64) -> usize {
    let mut last_deep: Option<usize> = None;
    for i in from..samples.len() {
        if r[i] < -CURL_DEPTH * radius {
            if let Some(l) = last_deep
                && samples[i].0 - samples[l].0 > CURL_GAP_FRAMES
            {
                break;
            }
            last_deep = Some(i);
        }
    }
    let Some(l) = last_deep else { return samples.len() };
    (l + 1..samples.len()).find(|&i| r[i] > -0.25 * delta).map_or(samples.len(), |i| i + 1)
}

/// What the DIP hold measured on one finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DipHold {
    pub first_frame: u64,
    pub last_frame: u64,
    pub samples: usize,
    /// L3' = distal + marker offset: the circle's radius (mm), and its SD.
    pub outer_mm: f64,
    pub outer_sd_mm: f64,
    /// The DIP centre (hand coordinates; on the straight finger's ray, R − L3' from the MCP), and
    /// how far the unconstrained circle's centre lies off that distance (mm): near 0 when the PIP
    /// was held straight.
    pub dip: DVec3,
    pub dip_mismatch_mm: f64,
    pub arc_deg: f64,
    pub rms_mm: f64,
}

/// Fits the DIP-hold circle of one finger (`samples` in hand coordinates).
///
/// When the plain circle is more than [`TRIM_ABOVE_RMS_MM`] RMS off the samples (the finger
/// relaxing or being taken hold of at the hold's ends, its PIP not straight), it is fitted on the
/// samples on its circle alone ([`super::sprawl::trim_off_circle`]).
pub fn fit_dip_hold(geometry: &LongFingerGeometry, samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Result<DipHold, String> {
    let plain: Vec<DVec3> = samples.iter().map(|s| s.1).collect();
    let trimmed;
    let samples = match fit::fit_circle_3d(&plain) {
        Ok(c) if c.rms > TRIM_ABOVE_RMS_MM => {
            trimmed = super::sprawl::trim_off_circle(samples.to_vec());
            &trimmed[..]
        }
        _ => samples,
    };
    let n = samples.len();
    if n < min_hold_samples(limits) {
        return Err(format!("DIP hold: {n} samples (need {}): bend only the finger tip, the middle phalanx held straight, several times", min_hold_samples(limits)));
    }
    let pts: Vec<DVec3> = samples.iter().map(|s| s.1).collect();
    let c = fit::fit_circle_3d(&pts).map_err(|e| format!("DIP hold: circle fit failed ({e}): bend only the finger tip"))?;
    if c.arc_deg < MIN_DIP_HOLD_ARC_DEG {
        return Err(format!("DIP hold: the tip bent through only {:.0}° (need {MIN_DIP_HOLD_ARC_DEG:.0}°): bend the finger tip further", c.arc_deg));
    }
    if c.rms > limits.max_rms_mm {
        return Err(format!("DIP hold: the marker is {:.1} mm RMS off a circle (limit {}): hold the middle phalanx still", c.rms, limits.max_rms_mm));
    }
    // Constrained refinement in the circle's plane: with the PIP straight the DIP lies on the ray
    // from the MCP through the straight marker, R − L3' from the MCP, so the centre is
    // M + (R − ρ)·w(ψ): two parameters (ψ, ρ) instead of three, which a 60–70° arc needs.
    let r = geometry.straight_distance();
    let u = c.normal.any_orthonormal_vector();
    let v = c.normal.cross(u);
    let to2 = |p: DVec3| DVec2::new((p - c.center).dot(u), (p - c.center).dot(v));
    let q: Vec<DVec2> = pts.iter().map(|p| to2(*p)).collect();
    let m = to2(geometry.mcp);
    let c0 = -m;
    let (mut psi, mut rho) = (c0.y.atan2(c0.x), c.radius);
    let eval = |psi: f64, rho: f64| {
        let w = DVec2::new(psi.cos(), psi.sin());
        let dw = DVec2::new(-psi.sin(), psi.cos());
        let centre = m + w * (r - rho);
        let mut jtj = [[0.0; 2]; 2];
        let mut jte = [0.0; 2];
        let mut rss = 0.0;
        for p in &q {
            let d = *p - centre;
            let len = d.length().max(1e-9);
            let n = d / len;
            let e = len - rho;
            let j = [-n.dot(dw) * (r - rho), n.dot(w) - 1.0];
            rss += e * e;
            for a in 0..2 {
                jte[a] += j[a] * e;
                for b in 0..2 {
                    jtj[a][b] += j[a] * j[b];
                }
            }
        }
        (jtj, jte, rss)
    };
    for _ in 0..30 {
        let (jtj, jte, _) = eval(psi, rho);
        let Some(inv) = fit::invert(jtj) else { break };
        let step = [inv[0][0] * jte[0] + inv[0][1] * jte[1], inv[1][0] * jte[0] + inv[1][1] * jte[1]];
        psi -= step[0];
        rho -= step[1];
        if step[0].abs() < 1e-12 && step[1].abs() < 1e-9 {
            break;
        }
    }
    let (jtj, _, rss) = eval(psi, rho);
    let cov = fit::invert(jtj).ok_or("DIP hold: the circle is undetermined: bend the finger tip further")?;
    let s2 = rss / (n as f64 - 2.0).max(1.0);
    let outer_sd_mm = (s2 * cov[1][1]).max(0.0).sqrt();
    let w = DVec2::new(psi.cos(), psi.sin()) * (r - rho) + m;
    let centre = c.center + u * w.x + v * w.y;
    let outer = rho;
    if !(outer.is_finite() && outer > geometry.tip_offset + 5.0 && outer < 0.6 * r) {
        return Err(format!("DIP hold: implausible outer phalanx + marker offset {outer:.1} mm (straight distance {r:.1} mm): bend only the finger tip"));
    }
    if outer_sd_mm > MAX_OUTER_SD_MM {
        return Err(format!("DIP hold: outer length undetermined (SD {outer_sd_mm:.2} mm > {MAX_OUTER_SD_MM} mm): bend the finger tip further and more often"));
    }
    Ok(DipHold {
        first_frame: samples[0].0,
        last_frame: samples[n - 1].0,
        samples: n,
        outer_mm: outer,
        outer_sd_mm,
        dip: centre,
        dip_mismatch_mm: (c.center - geometry.mcp).length() - (r - c.radius),
        arc_deg: c.arc_deg,
        rms_mm: (rss / n as f64).sqrt(),
    })
}
