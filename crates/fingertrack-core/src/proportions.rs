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

use crate::calibrate::{CalibrationLimits, median_of};
use crate::coupling::{Coupling, CouplingLaw};
use crate::long_finger::{LongFingerGeometry, PHI};
use fingertrack_fit as fit;
use glam::{DVec2, DVec3};

/// A sample deeper inside its sphere than this fraction of R belongs to a curl, not a DIP hold
/// (a 70° DIP hold pulls the marker in by at most ~0.16 R; a 100° PIP curl by ~0.35 R).
pub const CURL_DEPTH: f64 = 0.2;
/// A DIP hold's inside samples are one cluster with no gap longer than this (frames; 1.25 s at
/// 120 Hz): between its cycles the tip passes the straight position in well under a second.
pub const HOLD_GAP_FRAMES: u64 = 150;
/// Smallest DIP arc (degrees) the DIP-hold circle must cover.
pub const MIN_DIP_HOLD_ARC_DEG: f64 = 30.0;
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
/// The rule (like [`crate::calibrate::thumb_bend_start`]): fit the straight finger's circle to the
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
        let delta = (4.0 * 1.4826 * median_of(&mut dev)).max(1.0);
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


/// One long finger's samples after the step's start, split into the DIP hold and the curl.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepSamples {
    /// Hand coordinates, frame order.
    pub hold: Vec<(u64, DVec3)>,
    pub curl: Vec<(u64, DVec3)>,
}

/// Splits a finger's samples after the step's start (hand coordinates) by their depth inside the
/// sphere of radius `radius` about `mcp`: the curl begins where the marker last left the sphere
/// (residual above −`delta`/4) before its first sample deeper than [`CURL_DEPTH`] · R; the DIP hold is
/// the largest cluster of samples more than `delta` inside before that (no gap over
/// [`HOLD_GAP_FRAMES`]), from its first to its last sample.
pub fn split_steps(samples: &[(u64, DVec3)], mcp: DVec3, radius: f64, delta: f64) -> StepSamples {
    let r: Vec<f64> = samples.iter().map(|s| (s.1 - mcp).length() - radius).collect();
    let curl_from = match r.iter().position(|&x| x < -CURL_DEPTH * radius) {
        Some(deep) => (0..deep).rev().find(|&i| r[i] > -0.25 * delta).map_or(0, |i| i + 1),
        None => samples.len(),
    };
    let inside: Vec<usize> = (0..curl_from).filter(|&i| r[i] < -delta).collect();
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
    StepSamples { hold, curl: samples[curl_from..].to_vec() }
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
pub fn fit_dip_hold(geometry: &LongFingerGeometry, samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Result<DipHold, String> {
    let n = samples.len();
    if n < limits.min_samples {
        return Err(format!("DIP hold: {n} samples (need {}): bend only the finger tip, the middle phalanx held straight, several times", limits.min_samples));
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
        let Some(inv) = invert(jtj) else { break };
        let step = [inv[0][0] * jte[0] + inv[0][1] * jte[1], inv[1][0] * jte[0] + inv[1][1] * jte[1]];
        psi -= step[0];
        rho -= step[1];
        if step[0].abs() < 1e-12 && step[1].abs() < 1e-9 {
            break;
        }
    }
    let (jtj, _, rss) = eval(psi, rho);
    let cov = invert(jtj).ok_or("DIP hold: the circle is undetermined: bend the finger tip further")?;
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

/// What the curl measured on one finger, with L3' from its DIP hold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurlFit {
    pub first_frame: u64,
    pub last_frame: u64,
    pub samples: usize,
    /// Proximal, middle, distal (joint to joint, the distal to the finger end; mm) and their SDs.
    pub lengths: [f64; 3],
    pub length_sd: [f64; 3],
    /// The MCP's constant flexion during the curl (degrees) and its SD.
    pub mcp_flexion_deg: f64,
    pub mcp_flexion_sd_deg: f64,
    /// DIP = ratio · max(0, PIP − onset): ratio, onset (degrees) and their SDs (the onset's is 0
    /// when the fit put it at 0, no onset, and held it there).
    pub ratio: f64,
    pub ratio_sd: f64,
    pub onset_deg: f64,
    pub onset_sd_deg: f64,
    /// The DIP's limit in the curl (degrees: the DIP stops there while the PIP goes on), when
    /// at least [`MIN_LIMIT_SAMPLES`] samples reached it, and its SD (NaN without a limit).
    pub dip_limit_deg: Option<f64>,
    pub dip_limit_sd_deg: f64,
    /// The largest PIP angle the fit placed a sample at (degrees).
    pub max_pip_deg: f64,
    /// RMS distance of the samples from the fitted path in the bending plane (mm).
    pub rms_mm: f64,
    /// The finger's own coupling for the tracker ([`quadratic_from_law`]), `None` when the law is
    /// undetermined (SD of k above [`MAX_RATIO_SD`] and of its DIP above [`MAX_LAW_DIP_SD_DEG`])
    /// or it fails validation.
    pub coupling: Option<Coupling>,
    /// Largest DIP difference (degrees) between `coupling` and the fitted onset law (with its DIP
    /// limit) over PIP 0–100°; 0 when the chosen law is the coupling itself.
    pub coupling_dip_error_deg: f64,
    /// The DIP law chosen by BIC ([`CurlLaw`]); `lengths`, the MCP flexion, `rms_mm`,
    /// `max_pip_deg` and `coupling` are those of its fit (`ratio`, `onset_deg` and the DIP limit
    /// always describe the onset law's).
    pub law: CurlLaw,
    /// The candidates, in the order onset, paper, constant, quadratic, paper model (`None`: the fit
    /// failed, its coupling was invalid, or for the paper model, no DIP hold SD was given).
    pub laws: [Option<LawFit>; 5],
}

/// The DIP laws the curl fit chooses from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurlLaw {
    /// DIP = min(k·max(0, PIP − p₀), limit), turned into a quadratic q(d) for the tracker.
    Onset,
    /// The paper's PIP = (0.23 + 1.73·d + 1.5·d²)·DIP, no free parameter.
    Paper,
    /// PIP = ratio·DIP, the ratio free.
    Constant,
    /// PIP = (c0 + c1·d + c2·d²)·DIP, all three free.
    Quadratic,
    /// The paper's whole model: the paper's law and φ proportions of L (no length free; its
    /// outer phalanx checked against the DIP hold's). Chosen, the finger keeps the paper model.
    PaperModel,
}

impl CurlLaw {
    /// The law's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            CurlLaw::Onset => "onset",
            CurlLaw::Paper => "paper",
            CurlLaw::Constant => "constant-ratio",
            CurlLaw::Quadratic => "quadratic",
            CurlLaw::PaperModel => "paper model (φ split)",
        }
    }
}

/// One DIP law's curl fit, for the model selection: L1 and the MCP flexion always free, the law's
/// own parameters as [`CurlLaw`] says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawFit {
    pub law: CurlLaw,
    /// Largest DIP difference (degrees, PIP 0–100°) between `coupling` and the fitted law with
    /// its DIP limit (0 without a limit: the coupling is the law).
    pub law_error_deg: f64,
    /// Free parameters (L1, MCP flexion and the law's).
    pub params: usize,
    /// Sum of squared normal distances from the fitted path (mm²).
    pub rss_mm2: f64,
    /// χ² = RSS/σ², σ² the smallest RSS/(n − p) of the candidates.
    pub chi2: f64,
    /// χ² + p·ln n; the smallest is chosen.
    pub bic: f64,
    /// Proximal and middle lengths fitted with this law (mm).
    pub lengths: [f64; 2],
    /// The DIP limit fitted with it (degrees), when it lowered the BIC.
    pub dip_limit_deg: Option<f64>,
    /// The DIP hold's χ² term, ((L3'_φ − L3')/SD)², for [`CurlLaw::PaperModel`] (0 otherwise:
    /// the others use the hold's L3').
    pub hold_chi2: f64,
    /// The tracker's coupling for this law (for the onset law: its quadratic, `None` when
    /// undetermined).
    pub coupling: Option<Coupling>,
}

/// The onset-linear DIP law: DIP = ratio · max(0, PIP − onset) (radians).
fn onset_dip(ratio: f64, onset: f64, pip: f64) -> f64 {
    ratio * (pip - onset).max(0.0)
}

/// The curl's DIP law: the onset-linear law up to the DIP's limit, DIP = min(k·max(0, PIP − p₀),
/// limit) (radians; `limit` = ∞ for none).
fn limited_dip(ratio: f64, onset: f64, limit: f64, pip: f64) -> f64 {
    onset_dip(ratio, onset, pip).min(limit)
}

/// One law's fit: its report, θ, the PIP angles, the Jacobian rows and the free parameters.
type LawSolution = (LawFit, Theta, Vec<f64>, Vec<Theta>, Vec<usize>);

/// Parameters of the curl path models: θ = [L1, γ, k, p₀, DIP limit, –] for the onset law,
/// [L1, γ, c0, c1, c2, DIP limit] for the tracker's coupling family.
const CURL_PARAMS: usize = 6;
type Theta = [f64; CURL_PARAMS];

/// In-plane marker of the curl model (x distal, y toward the palm) and its derivatives.
struct CurlModel {
    l3: f64,
    s: f64,
}

impl CurlModel {
    /// θ = [L1, γ, k, p₀, DIP limit]; returns m(β), ∂m/∂β, ∂m/∂θ.
    fn eval(&self, th: &Theta, beta: f64) -> (DVec2, DVec2, [DVec2; CURL_PARAMS]) {
        let [l1, g, k, p0, limit, _] = *th;
        let l2 = self.s - l1;
        let on = beta > p0;
        let free = onset_dip(k, p0, beta);
        let held = free >= limit;
        let alpha = free.min(limit);
        let u = |a: f64| DVec2::new(a.cos(), a.sin());
        let du = |a: f64| DVec2::new(-a.sin(), a.cos());
        let (a1, a2, a3) = (g, g + beta, g + beta + alpha);
        let m = u(a1) * l1 + u(a2) * l2 + u(a3) * self.l3;
        let dalpha_dbeta = if on && !held { k } else { 0.0 };
        let dbeta = du(a2) * l2 + du(a3) * self.l3 * (1.0 + dalpha_dbeta);
        let d_l1 = u(a1) - u(a2);
        let d_g = du(a1) * l1 + du(a2) * l2 + du(a3) * self.l3;
        let (d_k, d_p0, d_limit) = if held {
            (DVec2::ZERO, DVec2::ZERO, du(a3) * self.l3)
        } else {
            let d_p0 = if on { du(a3) * (-self.l3 * k) } else { DVec2::ZERO };
            (du(a3) * self.l3 * (beta - p0).max(0.0), d_p0, DVec2::ZERO)
        };
        (m, dbeta, [d_l1, d_g, d_k, d_p0, d_limit, DVec2::ZERO])
    }
}

/// One point of a curl path model at a PIP angle β: the in-plane marker m(β), ∂m/∂β and ∂m/∂θ.
type PathPoint = (DVec2, DVec2, [DVec2; CURL_PARAMS]);

/// A curl path model: the in-plane marker path for parameters θ (five of them, some possibly fixed).
trait PathModel {
    /// The path at θ, as a function of the PIP angle.
    fn path(&self, th: &Theta) -> impl Fn(f64) -> PathPoint;

    /// Signed normal residuals, their Jacobian rows and the PIP angles at θ (each sample's PIP the
    /// nearest path point: a grid search, or Gauss–Newton from the last one when `warm`).
    fn residuals(&self, th: &Theta, pts: &[DVec2], betas: &mut [f64], warm: bool) -> (Vec<f64>, Vec<Theta>) {
        let path = self.path(th);
        let mut e = Vec::with_capacity(pts.len());
        let mut j = Vec::with_capacity(pts.len());
        for (p, b) in pts.iter().zip(betas.iter_mut()) {
            *b = nearest_on_path(&path, *p, warm.then_some(*b));
            let (m, t, dm) = path(*b);
            let n = DVec2::new(-t.y, t.x).normalize_or_zero();
            e.push(n.dot(*p - m));
            j.push(dm.map(|d| -n.dot(d)));
        }
        (e, j)
    }
}

/// The PIP range every path model covers (radians).
const PATH_PIP: (f64, f64) = (-0.05, 2.8);

/// The PIP angle of the path point nearest `p`: a grid search, or Gauss–Newton from `warm`.
fn nearest_on_path(path: &impl Fn(f64) -> PathPoint, p: DVec2, warm: Option<f64>) -> f64 {
    let (lo, hi) = PATH_PIP;
    let mut beta = match warm {
        Some(b) => b,
        None => {
            let mut best = (f64::MAX, 0.0);
            for i in 0..=180 {
                let b = lo + (hi - lo) * i as f64 / 180.0;
                let d = (path(b).0 - p).length_squared();
                if d < best.0 {
                    best = (d, b);
                }
            }
            best.1
        }
    };
    for _ in 0..6 {
        let (m, t, _) = path(beta);
        let tt = t.length_squared();
        if tt < 1e-12 {
            break;
        }
        let step = (p - m).dot(t) / tt;
        beta = (beta + step.clamp(-0.2, 0.2)).clamp(lo, hi);
        if step.abs() < 1e-10 {
            break;
        }
    }
    beta
}

impl PathModel for CurlModel {
    fn path(&self, th: &Theta) -> impl Fn(f64) -> PathPoint {
        let th = *th;
        move |b| self.eval(&th, b)
    }
}

/// The curl path with the tracker's own coupling family as the DIP law: PIP = q(d)·DIP,
/// q(d) = c0 + c1·d + c2·d², d the MCP-to-marker distance over R (as the tracker's IK uses it).
/// θ = [L1, γ, c0, c1, c2]; the DIP of each PIP is the law's root, tabulated over [`PATH_PIP`]
/// with its derivatives by implicit differentiation (cubic Hermite in the PIP between nodes).
struct CouplingModel {
    l3: f64,
    s: f64,
}

/// Node spacing of the coupling model's DIP table (radians).
const TABLE_STEP: f64 = 0.01;

/// One node of the DIP table: α, dα/dβ, ∂α/∂L1, ∂α/∂c.
#[derive(Clone, Copy, Default)]
struct LawNode {
    alpha: f64,
    slope: f64,
    d_l1: f64,
    d_c: [f64; 3],
}

impl CouplingModel {
    /// The law's DIP at PIP β (`guess` a start) and its derivatives: Newton on
    /// h(α) = q(d(β, α))·α − β.
    fn node(&self, th: &Theta, beta: f64, guess: f64) -> LawNode {
        let [l1, _, c0, c1, c2, _] = *th;
        let l2 = self.s - l1;
        let r = self.s + self.l3;
        let u = |a: f64| DVec2::new(a.cos(), a.sin());
        let du = |a: f64| DVec2::new(-a.sin(), a.cos());
        if beta <= 0.0 {
            let q = c0 + c1 + c2;
            return LawNode { alpha: beta / q, slope: 1.0 / q, d_l1: 0.0, d_c: [-beta / (q * q); 3] };
        }
        // d and its partials at (β, α).
        let dist = |alpha: f64| {
            let v = u(0.0) * l1 + u(beta) * l2 + u(beta + alpha) * self.l3;
            let len = v.length().max(1e-9);
            let d = len / r;
            let k = 1.0 / (len * r);
            let d_alpha = v.dot(du(beta + alpha) * self.l3) * k;
            let d_beta = v.dot(du(beta) * l2 + du(beta + alpha) * self.l3) * k;
            let d_l1 = v.dot(u(0.0) - u(beta)) * k;
            if d >= 1.0 { (1.0, 0.0, 0.0, 0.0) } else { (d, d_alpha, d_beta, d_l1) }
        };
        let hmax = 2.6;
        let mut alpha = guess.clamp(0.0, hmax);
        for _ in 0..20 {
            let (d, d_alpha, _, _) = dist(alpha);
            let q = c0 + c1 * d + c2 * d * d;
            let h = q * alpha - beta;
            let h_alpha = (c1 + 2.0 * c2 * d) * d_alpha * alpha + q;
            if !(h_alpha > 1e-6) {
                break;
            }
            let step = h / h_alpha;
            alpha = (alpha - step.clamp(-0.3, 0.3)).clamp(0.0, hmax);
            if step.abs() < 1e-12 {
                break;
            }
        }
        let (d, d_alpha, d_beta, d_l1) = dist(alpha);
        let q = c0 + c1 * d + c2 * d * d;
        let dq = c1 + 2.0 * c2 * d;
        let h_alpha = (dq * d_alpha * alpha + q).max(1e-6);
        LawNode {
            alpha,
            slope: -(dq * d_beta * alpha - 1.0) / h_alpha,
            d_l1: -dq * d_l1 * alpha / h_alpha,
            d_c: [-alpha / h_alpha, -d * alpha / h_alpha, -d * d * alpha / h_alpha],
        }
    }

    fn table(&self, th: &Theta) -> Vec<LawNode> {
        let (lo, hi) = PATH_PIP;
        let count = ((hi - lo) / TABLE_STEP).ceil() as usize + 1;
        let mut out: Vec<LawNode> = Vec::with_capacity(count);
        for i in 0..count {
            let beta = lo + i as f64 * TABLE_STEP;
            let guess = out.last().map_or(0.0, |n| n.alpha + n.slope * TABLE_STEP);
            out.push(self.node(th, beta, guess));
        }
        out
    }
}

impl PathModel for CouplingModel {
    fn path(&self, th: &Theta) -> impl Fn(f64) -> PathPoint {
        let table = self.table(th);
        let [l1, g, .., limit] = *th;
        let (l2, l3) = (self.s - l1, self.l3);
        move |beta| {
            let x = ((beta - PATH_PIP.0) / TABLE_STEP).max(0.0);
            let i = (x.floor() as usize).min(table.len() - 2);
            let t = (x - i as f64).min(1.0);
            let (a, b) = (table[i], table[i + 1]);
            // Cubic Hermite for α and its slope, linear for the parameter derivatives.
            let (h00, h10, h01, h11) = ((1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t), t * (1.0 - t) * (1.0 - t), t * t * (3.0 - 2.0 * t), t * t * (t - 1.0));
            let free = h00 * a.alpha + h10 * TABLE_STEP * a.slope + h01 * b.alpha + h11 * TABLE_STEP * b.slope;
            let (d00, d10, d01, d11) = (6.0 * t * t - 6.0 * t, 3.0 * t * t - 4.0 * t + 1.0, 6.0 * t - 6.0 * t * t, 3.0 * t * t - 2.0 * t);
            // Past the DIP limit the DIP stays there while the PIP goes on.
            let held = free >= limit;
            let alpha = free.min(limit);
            let slope = if held { 0.0 } else { (d00 * a.alpha + d01 * b.alpha) / TABLE_STEP + d10 * a.slope + d11 * b.slope };
            let on = if held { 0.0 } else { 1.0 };
            let lerp = |x: f64, y: f64| on * (x + (y - x) * t);
            let u = |a: f64| DVec2::new(a.cos(), a.sin());
            let du = |a: f64| DVec2::new(-a.sin(), a.cos());
            let (a1, a2, a3) = (g, g + beta, g + beta + alpha);
            let m = u(a1) * l1 + u(a2) * l2 + u(a3) * l3;
            let dbeta = du(a2) * l2 + du(a3) * l3 * (1.0 + slope);
            let d_l1 = u(a1) - u(a2) + du(a3) * l3 * lerp(a.d_l1, b.d_l1);
            let d_g = du(a1) * l1 + du(a2) * l2 + du(a3) * l3;
            let d_c = |k: usize| du(a3) * l3 * lerp(a.d_c[k], b.d_c[k]);
            let d_limit = if held { du(a3) * l3 } else { DVec2::ZERO };
            (m, dbeta, [d_l1, d_g, d_c(0), d_c(1), d_c(2), d_limit])
        }
    }
}

/// Fits the curl of one finger: `samples` in hand coordinates, `geometry` the sprawl's (its MCP,
/// up vector and straight distance R), `outer` = L3' from the DIP hold.
pub fn fit_curl(geometry: &LongFingerGeometry, outer: f64, samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Result<CurlFit, String> {
    fit_curl_given(geometry, outer, None, samples, limits)
}

/// [`fit_curl`] after the finger's DIP hold: the candidates include the paper's whole model
/// ([`CurlLaw::PaperModel`]), its outer phalanx weighed against the hold's L3' and SD.
pub fn fit_curl_after_hold(geometry: &LongFingerGeometry, hold: &DipHold, samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Result<CurlFit, String> {
    fit_curl_given(geometry, hold.outer_mm, Some(hold.outer_sd_mm), samples, limits)
}

fn fit_curl_given(geometry: &LongFingerGeometry, outer: f64, outer_sd_mm: Option<f64>, samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Result<CurlFit, String> {
    let n = samples.len();
    if n < limits.min_samples {
        return Err(format!("curl: {n} samples (need {}): curl the fingers (middle and end joints, knuckles still) several times", limits.min_samples));
    }
    // The curl's own plane through the MCP (a real finger's PIP and DIP hinges need not be
    // parallel to its MCP's, so the curl's plane can differ from the sprawl's): the least-squares
    // plane through the MCP; in it the direction nearest the sprawl's up vector, and e1 across.
    let mut scatter = glam::DMat3::ZERO;
    for s in samples {
        let l = s.1 - geometry.mcp;
        scatter += glam::DMat3::from_cols(l * l.x, l * l.y, l * l.z);
    }
    let (_, vectors) = fit::symmetric_eigen3(scatter);
    let normal = vectors.x_axis;
    let up = (geometry.up - normal * normal.dot(geometry.up)).normalize_or_zero();
    let mean = samples.iter().map(|s| s.1 - geometry.mcp).sum::<DVec3>();
    let e1 = (mean - up * up.dot(mean) - normal * normal.dot(mean)).normalize_or_zero();
    if e1 == DVec3::ZERO || up == DVec3::ZERO {
        return Err("curl: no bending plane: curl the fingers with the knuckles still".into());
    }
    let pts: Vec<DVec2> = samples.iter().map(|s| {
        let l = s.1 - geometry.mcp;
        DVec2::new(l.dot(e1), -l.dot(up))
    }).collect();
    let r = geometry.straight_distance();
    let model = CurlModel { l3: outer, s: r - outer };
    // Start: φ split, the straight samples' flexion, the classic ⅔ ratio, 15° onset.
    let mut straight: Vec<f64> = pts.iter().filter(|p| p.length() > r - 1.5).map(|p| p.y.atan2(p.x)).collect();
    let g0 = if straight.is_empty() { 0.0 } else { median_of(&mut straight) };
    let no_limit = NO_DIP_LIMIT_DEG.to_radians();
    let free = (MIN_DIP_LIMIT_DEG.to_radians(), no_limit);
    // Several starts (the L1/coupling valley has local minima): proximal fractions of L1 + L2 and
    // onsets, each with the DIP following the PIP throughout (limit fixed at none) and with a
    // fitted DIP limit; the best of each kind.
    type Minimum = (Theta, Vec<f64>, f64);
    let (mut best_free, mut best_limited): (Option<Minimum>, Option<Minimum>) = (None, None);
    let mut minima: Vec<(Theta, f64)> = Vec::new();
    let held = |th: &Theta, betas: &[f64]| betas.iter().filter(|b| onset_dip(th[2], th[3], **b) >= th[4]).count();
    let unused = (0.0, 0.0);
    for frac in [0.5, 0.58, 0.66, 0.74] {
        for onset in [5.0, 20.0] {
            for limit in [None, Some(75f64.to_radians())] {
                let bounds = [(0.3 * model.s, 0.85 * model.s), (-1.0, 1.5), (0.05, 2.5), (0.0, MAX_ONSET_DEG.to_radians()), limit.map_or((no_limit, no_limit), |_| free), unused];
                let start = [model.s * frac, g0, 2.0 / 3.0, f64::to_radians(onset), limit.unwrap_or(no_limit), 0.0];
                let (th, betas, cost) = levenberg_marquardt(&model, start, &bounds, &pts);
                minima.push((th, cost));
                // A DIP limit that too few samples reach is none.
                let slot = if limit.is_some() && held(&th, &betas) >= MIN_LIMIT_SAMPLES { &mut best_limited } else { &mut best_free };
                if slot.as_ref().is_none_or(|b| cost < b.2) {
                    *slot = Some((th, betas, cost));
                }
            }
        }
    }
    // The limit is used only when it fits clearly better (Δχ² > [`LIMIT_CHI2`]) than none.
    let (best, limited) = match (best_free, best_limited) {
        (Some(f), Some(l)) if l.2 < f.2 - LIMIT_CHI2 * f.2 / (n as f64 - 4.0).max(1.0) => (Some(l), true),
        (Some(f), _) => (Some(f), false),
        (None, l) => (l.clone(), l.is_some()),
    };
    let Some((mut th, mut betas, mut cost)) = best else { return Err("curl: no fit".into()) };
    if !limited {
        th[4] = no_limit;
    }
    let n_params = if limited { 5 } else { 4 };
    // A different split that fits as well (cost within 4 σ² of the best, Δχ² < 4) means the
    // motion did not determine it, whatever the local SD says.
    let s2_best = cost / (n as f64 - n_params as f64).max(1.0);
    // The onset law's own checks: its failure is the curl's only if the onset law is chosen.
    let mut onset_err: Option<String> = None;
    if let Some((other, _)) = minima.iter().find(|(o, c)| *c < cost + 4.0 * s2_best && (o[0] - th[0]).abs() > AMBIGUOUS_SPLIT_MM) {
        onset_err = Some(format!(
            "curl: proximal/middle split ambiguous (proximal {:.1} or {:.1} mm fit equally well): curl the fingers further and more slowly, several times",
            th[0], other[0]
        ));
    }
    let (e, mut j) = model.residuals(&th, &pts, &mut betas, true);
    cost = e.iter().map(|x| x * x).sum();
    // A fresh nearest-point search (the warm starts could stick on a wrong branch), then the covariance.
    let (e2, j2) = model.residuals(&th, &pts, &mut betas, false);
    let c2: f64 = e2.iter().map(|x| x * x).sum();
    if c2 < cost {
        (j, cost) = (j2, c2);
    }
    let s2 = cost / (n as f64 - n_params as f64).max(1.0);
    let rms_mm = (cost / n as f64).sqrt();
    let max_pip = betas.iter().copied().fold(f64::MIN, f64::max);
    // The covariance of the parameters that are free at the solution: an onset at 0 (no onset, the
    // law's natural end) is held there (its SD reported as 0), a DIP limit only when fitted. (An
    // onset at [`MAX_ONSET_DEG`] stays free: that bound is a choice, and the SDs should show how
    // far the split trades against a late onset.)
    let onset_at_bound = th[3] <= 1e-9;
    let active: Vec<usize> = (0..5).filter(|&a| (a != 3 || !onset_at_bound) && (a != 4 || limited)).collect();
    let mut h = vec![vec![0.0; active.len()]; active.len()];
    for row in &j {
        for (x, &a) in active.iter().enumerate() {
            for (y, &b) in active.iter().enumerate() {
                h[x][y] += row[a] * row[b];
            }
        }
    }
    let cov = invert_dyn(h).unwrap_or_else(|| {
        onset_err.get_or_insert("curl: the proportions are undetermined: curl the fingers further".into());
        vec![vec![f64::NAN; active.len()]; active.len()]
    });
    let mut sd = [0.0, 0.0, 0.0, 0.0, f64::NAN, f64::NAN];
    for (x, &a) in active.iter().enumerate() {
        sd[a] = (s2 * cov[x][x]).max(0.0).sqrt();
    }
    // How well the law's DIP is determined over PIP 0–100° (k and p₀ trade against each other
    // when the onset is poorly seen, the DIP they predict need not): the largest SD (degrees).
    let law_dip_sd_deg = {
        let at = |a: usize| active.iter().position(|&x| x == a);
        (0..=20)
            .map(|i| {
                let b = (5.0 * i as f64).to_radians();
                let held = onset_dip(th[2], th[3], b) >= th[4];
                let on = b > th[3] && !held;
                let grad = [(2, if on { b - th[3] } else { 0.0 }), (3, if on { -th[2] } else { 0.0 }), (4, if held { 1.0 } else { 0.0 })];
                let mut var = 0.0;
                for (a, ga) in grad {
                    for (c, gc) in grad {
                        if let (Some(x), Some(y)) = (at(a), at(c)) {
                            var += ga * gc * s2 * cov[x][y];
                        }
                    }
                }
                var.max(0.0).sqrt().to_degrees()
            })
            .fold(0.0, f64::max)
    };
    let [l1, g, k, p0, limit, _] = th;
    let lengths = [l1, model.s - l1, outer - geometry.tip_offset];
    let length_sd = [sd[0], sd[0], 0.0];
    if lengths.iter().any(|l| !(*l > 3.0)) {
        onset_err.get_or_insert(format!("curl: implausible lengths {:.1}/{:.1}/{:.1} mm: curl the fingers with the knuckles still", lengths[0], lengths[1], lengths[2]));
    }
    if !(sd[0] <= MAX_PHALANX_SD_MM) {
        onset_err.get_or_insert(format!(
            "curl: proximal/middle split undetermined (SD {:.2} mm > {MAX_PHALANX_SD_MM} mm; fit {:.1}/{:.1} mm, rms {rms_mm:.2} mm): curl the fingers further and more slowly",
            sd[0], lengths[0], lengths[1]
        ));
    }
    let (coupling, coupling_dip_error_deg) = if sd[2] <= MAX_RATIO_SD || law_dip_sd_deg <= MAX_LAW_DIP_SD_DEG {
        let q = quadratic_from_law(lengths[0], lengths[1], outer, k, p0, limit);
        match q.validate() {
            Ok(()) => (Some(q), law_error_deg(&q, lengths[0], lengths[1], outer, k, p0, limit)),
            Err(_) => (None, f64::NAN),
        }
    } else {
        (None, f64::NAN)
    };
    // Model selection over the DIP laws: the onset law above and the tracker's coupling family
    // with the paper's law, a constant ratio and a free quadratic, each with its own L1 and MCP
    // flexion, by BIC.
    let onset_coupling = coupling;
    let onset = LawFit {
        law: CurlLaw::Onset,
        law_error_deg: coupling_dip_error_deg,
        params: n_params,
        rss_mm2: cost,
        chi2: f64::NAN,
        bic: f64::NAN,
        lengths: [lengths[0], lengths[1]],
        dip_limit_deg: limited.then(|| limit.to_degrees()),
        hold_chi2: 0.0,
        coupling: onset_coupling,
    };
    let coupling_model = CouplingModel { l3: outer, s: model.s };
    let l1_bounds = (0.3 * model.s, 0.85 * model.s);
    let phi_l1 = model.s * PHI / (1.0 + PHI);
    let ln_n = (n as f64).ln();
    // One law of the coupling family: without a DIP limit and with one (used when at least
    // [`MIN_LIMIT_SAMPLES`] samples reach it and it lowers the BIC).
    // `l1_fixed`: the proximal length held (the φ split).
    let fit_law = |law: CurlLaw, coupling_model: &CouplingModel, c: [f64; 3], free_c: [bool; 3], l1_fixed: Option<f64>| -> Option<LawSolution> {
        let c_bounds = [(-5.0, 10.0), (-20.0, 20.0), (-20.0, 20.0)];
        let mut bounds = [l1_fixed.map_or(l1_bounds, |x| (x, x)), (-1.0, 1.5), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (no_limit, no_limit)];
        let (l1, phi_l1) = l1_fixed.map_or((l1, phi_l1), |x| (x, x));
        for a in 0..3 {
            bounds[2 + a] = if free_c[a] { c_bounds[a] } else { (c[a], c[a]) };
        }
        // (θ, PIP angles, RSS, Jacobian, DIP limit fitted)
        type Variant = (Theta, Vec<f64>, f64, Vec<Theta>, bool);
        let mut candidates: Vec<Variant> = Vec::new();
        for limited in [false, true] {
            let mut best: Option<(Theta, Vec<f64>, f64)> = None;
            // Without a limit from the onset fit's L1 and from φ (the onset law can sit in a false
            // split), with one from the best fit without it (the progress re-runs this fit).
            let starts = if limited {
                bounds[5] = free;
                vec![(candidates.first().map_or(l1, |f| f.0[0]), 75f64.to_radians())]
            } else if (phi_l1 - l1).abs() > 1.0 {
                vec![(l1, no_limit), (phi_l1, no_limit)]
            } else {
                vec![(l1, no_limit)]
            };
            for (l1_start, lim) in starts {
                let (t, b, cst) = levenberg_marquardt_from(coupling_model, [l1_start, g, c[0], c[1], c[2], lim], &bounds, &pts, Some(&betas));
                if best.as_ref().is_none_or(|x| cst < x.2) {
                    best = Some((t, b, cst));
                }
            }
            let Some((t, mut b, _)) = best else { continue };
            // The final cost and Jacobian (PIP angles from the fit's).
            let (e, j) = coupling_model.residuals(&t, &pts, &mut b, true);
            let rss: f64 = e.iter().map(|x| x * x).sum();
            if !rss.is_finite() || (limited && j.iter().filter(|r| r[5] != 0.0).count() < MIN_LIMIT_SAMPLES) {
                continue;
            }
            candidates.push((t, b, rss, j, limited));
        }
        let base = 2 + free_c.iter().filter(|f| **f).count();
        let s2 = candidates.iter().map(|x| x.2).fold(f64::INFINITY, f64::min) / (n as f64 - base as f64 - 1.0).max(1.0);
        let (t, b, rss, j, limited) = candidates.into_iter().min_by(|x, y| (x.2 / s2 + x.4 as u8 as f64 * ln_n).total_cmp(&(y.2 / s2 + y.4 as u8 as f64 * ln_n)))?;
        let q = match law {
            CurlLaw::Paper => Coupling::Paper,
            CurlLaw::Constant => Coupling::Constant { ratio: t[2] },
            _ => Coupling::Quadratic { c0: t[2], c1: t[3], c2: t[4] },
        };
        q.validate().ok()?;
        let mut active = if l1_fixed.is_some() { vec![1] } else { vec![0, 1] };
        active.extend((0..3).filter(|&a| free_c[a]).map(|a| a + 2));
        if limited {
            active.push(5);
        }
        // Held at a DIP limit: the tracker's family cannot stop the DIP, so a fitted law becomes
        // the closer of itself and its quadratic with the limit. The paper's law stays itself
        // (exact below the limit: a hand that follows it, as the model hand does, meets the limit
        // only in the curl, whose PIP goes on past it).
        let (q, law_error) = if limited && law != CurlLaw::Paper { coupling_with_limit(q, t[0], coupling_model.s - t[0], coupling_model.l3, t[5]) } else { (q, 0.0) };
        let fit = LawFit {
            law,
            law_error_deg: law_error,
            params: active.len(),
            rss_mm2: rss,
            chi2: f64::NAN,
            bic: f64::NAN,
            lengths: [t[0], coupling_model.s - t[0]],
            dip_limit_deg: limited.then(|| t[5].to_degrees()),
            hold_chi2: 0.0,
            coupling: Some(q),
        };
        Some((fit, t, b, j, active))
    };
    let paper = [0.23, 1.73, 1.5];
    let mut fitted = vec![
        fit_law(CurlLaw::Paper, &coupling_model, paper, [false; 3], None),
        fit_law(CurlLaw::Constant, &coupling_model, [1.0 / k.max(0.1), 0.0, 0.0], [true, false, false], None),
        fit_law(CurlLaw::Quadratic, &coupling_model, paper, [true; 3], None),
    ];
    // The paper's model itself (φ split of L, the paper's law): its L3' against the DIP hold's
    // adds the hold's χ² term ((L3'_φ − L3')/SD)².
    let phi = crate::long_finger::fibonacci_lengths(r - geometry.tip_offset);
    let phi_l3 = phi[2] + geometry.tip_offset;
    fitted.push(outer_sd_mm.and_then(|sd| {
        let phi_model = CouplingModel { l3: phi_l3, s: r - phi_l3 };
        let mut f = fit_law(CurlLaw::PaperModel, &phi_model, paper, [false; 3], Some(phi[0]))?;
        f.0.hold_chi2 = ((phi_l3 - outer) / sd.max(1e-6)).powi(2);
        // The paper model keeps the paper's coupling (its DIP limit, if any, only reported).
        f.0.coupling = None;
        f.0.law_error_deg = 0.0;
        Some(f)
    }));
    let mut laws = [Some(onset), None, None, None, None];
    for (slot, f) in laws[1..].iter_mut().zip(&fitted) {
        *slot = f.as_ref().map(|x| x.0);
    }
    // χ² against the noise of the best fit (σ² = smallest RSS/(n − p)), BIC = χ² + p·ln n.
    let s2_laws = laws.iter().flatten().map(|l| l.rss_mm2 / (n as f64 - l.params as f64).max(1.0)).fold(f64::INFINITY, f64::min);
    for l in laws.iter_mut().flatten() {
        l.chi2 = l.rss_mm2 / s2_laws + l.hold_chi2;
        l.bic = l.chi2 + l.params as f64 * (n as f64).ln();
    }
    let chosen = laws.iter().flatten().min_by(|a, b| a.bic.total_cmp(&b.bic)).map_or(CurlLaw::Onset, |l| l.law);
    let (mut lengths, mut length_sd, mut mcp, mut mcp_sd, mut rms_mm, mut max_pip, mut coupling, mut coupling_dip_error_deg) =
        (lengths, length_sd, g, sd[1], rms_mm, max_pip, onset_coupling, coupling_dip_error_deg);
    if chosen != CurlLaw::Onset
        && let Some((fit, t, b, j, active)) = fitted.iter_mut().flatten().find(|f| f.0.law == chosen)
    {
        // The SDs of the chosen law's own fit: L1, γ, its free coefficients and its DIP limit.
        let active = active.clone();
        let mut h = vec![vec![0.0; active.len()]; active.len()];
        for row in j.iter() {
            for (x, &a) in active.iter().enumerate() {
                for (y, &c) in active.iter().enumerate() {
                    h[x][y] += row[a] * row[c];
                }
            }
        }
        let s2c = fit.rss_mm2 / (n as f64 - fit.params as f64).max(1.0);
        let Some(cov) = invert_dyn(h) else { return Err("curl: the proportions are undetermined: curl the fingers further".into()) };
        let sd_of = |a: usize| active.iter().position(|&x| x == a).map_or(0.0, |x| (s2c * cov[x][x]).max(0.0).sqrt());
        let sd_l1 = sd_of(0);
        lengths = if chosen == CurlLaw::PaperModel { phi } else { [t[0], model.s - t[0], outer - geometry.tip_offset] };
        length_sd = [sd_l1, sd_l1, 0.0];
        mcp = t[1];
        mcp_sd = sd_of(1);
        rms_mm = (fit.rss_mm2 / n as f64).sqrt();
        max_pip = b.iter().copied().fold(f64::MIN, f64::max);
        coupling = fit.coupling;
        coupling_dip_error_deg = fit.law_error_deg;
        if lengths.iter().any(|l| !(*l > 3.0)) || sd_l1 > MAX_PHALANX_SD_MM {
            return Err(format!(
                "curl: proximal/middle split undetermined with the {} law (SD {sd_l1:.2} mm; fit {:.1}/{:.1} mm): curl the fingers further and more slowly",
                chosen.name(), lengths[0], lengths[1]
            ));
        }
    }
    if chosen == CurlLaw::Onset
        && let Some(e) = onset_err
    {
        return Err(e);
    }
    if rms_mm > limits.max_rms_mm {
        return Err(format!("curl: the marker is {rms_mm:.1} mm RMS off the fitted finger path (limit {}): keep the knuckles still while curling", limits.max_rms_mm));
    }
    if max_pip.to_degrees() < MIN_CURL_PIP_DEG {
        return Err(format!("curl: the middle joint bent only {:.0}° (need {MIN_CURL_PIP_DEG:.0}°): curl the fingers further", max_pip.to_degrees()));
    }
    Ok(CurlFit {
        first_frame: samples[0].0,
        last_frame: samples[n - 1].0,
        samples: n,
        lengths,
        length_sd,
        mcp_flexion_deg: mcp.to_degrees(),
        mcp_flexion_sd_deg: mcp_sd.to_degrees(),
        ratio: k,
        ratio_sd: sd[2],
        onset_deg: p0.to_degrees(),
        onset_sd_deg: sd[3].to_degrees(),
        dip_limit_deg: limited.then(|| limit.to_degrees()),
        dip_limit_sd_deg: sd[4].to_degrees(),
        max_pip_deg: max_pip.to_degrees(),
        rms_mm,
        coupling,
        coupling_dip_error_deg,
        law: chosen,
        laws,
    })
}

/// Levenberg–Marquardt on a curl path model from `start`, each step's PIP angles re-found from the
/// last ones; a parameter whose bounds are equal is held fixed. Returns the parameters, the PIP
/// angles and the cost.
fn levenberg_marquardt(model: &impl PathModel, start: Theta, bounds: &[(f64, f64); CURL_PARAMS], pts: &[DVec2]) -> (Theta, Vec<f64>, f64) {
    levenberg_marquardt_from(model, start, bounds, pts, None)
}

/// [`levenberg_marquardt`] with the samples' PIP angles started from `warm` (another law's fit of
/// the same curl) instead of a grid search.
fn levenberg_marquardt_from(model: &impl PathModel, start: Theta, bounds: &[(f64, f64); CURL_PARAMS], pts: &[DVec2], warm: Option<&[f64]>) -> (Theta, Vec<f64>, f64) {
    let fixed: [bool; CURL_PARAMS] = std::array::from_fn(|a| bounds[a].0 == bounds[a].1);
    let hold = |j: &mut Vec<Theta>| {
        for row in j.iter_mut() {
            for a in 0..CURL_PARAMS {
                if fixed[a] {
                    row[a] = 0.0;
                }
            }
        }
    };
    let mut th = start;
    let mut betas = warm.map_or_else(|| vec![0.0; pts.len()], <[f64]>::to_vec);
    let (mut e, mut j) = model.residuals(&th, pts, &mut betas, warm.is_some());
    hold(&mut j);
    let mut cost: f64 = e.iter().map(|x| x * x).sum();
    let mut lambda = 1e-3;
    for _ in 0..60 {
        let (h, g) = normal_equations(&e, &j);
        let mut improved = false;
        for _ in 0..8 {
            let mut hd = h;
            // A parameter the samples do not see (a DIP limit no sample reaches) gets a damping
            // floor and stays where it is.
            let floor = 1e-9 * (0..CURL_PARAMS).map(|a| h[a][a]).fold(1e-12, f64::max);
            for (a, row) in hd.iter_mut().enumerate() {
                row[a] += lambda * h[a][a].max(floor) + if h[a][a] < floor { floor } else { 0.0 };
            }
            let Some(inv) = invert(hd) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = th;
            for a in 0..CURL_PARAMS {
                let step: f64 = (0..CURL_PARAMS).map(|b| inv[a][b] * g[b]).sum();
                trial[a] = (th[a] - step).clamp(bounds[a].0, bounds[a].1);
            }
            let mut tb = betas.clone();
            let (te, mut tj) = model.residuals(&trial, pts, &mut tb, true);
            hold(&mut tj);
            let tc: f64 = te.iter().map(|x| x * x).sum();
            if tc < cost {
                let done = (cost - tc) < 1e-10 * cost.max(1e-12);
                th = trial;
                betas = tb;
                e = te;
                j = tj;
                cost = tc;
                lambda = (lambda * 0.3).max(1e-9);
                improved = !done;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (th, betas, cost)
}

fn normal_equations<const N: usize>(e: &[f64], j: &[[f64; N]]) -> ([[f64; N]; N], [f64; N]) {
    let mut h = [[0.0; N]; N];
    let mut g = [0.0; N];
    for (ei, ji) in e.iter().zip(j) {
        for a in 0..N {
            g[a] += ji[a] * ei;
            for b in 0..N {
                h[a][b] += ji[a] * ji[b];
            }
        }
    }
    (h, g)
}

/// [`invert`] for a matrix whose size is known only at run time.
fn invert_dyn(m: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    match m.len() {
        1 => invert::<1>(std::array::from_fn(|i| std::array::from_fn(|k| m[i][k]))).map(|a| a.iter().map(|r| r.to_vec()).collect()),
        2 => invert::<2>(std::array::from_fn(|i| std::array::from_fn(|k| m[i][k]))).map(|a| a.iter().map(|r| r.to_vec()).collect()),
        3 => invert::<3>(std::array::from_fn(|i| std::array::from_fn(|k| m[i][k]))).map(|a| a.iter().map(|r| r.to_vec()).collect()),
        4 => invert::<4>(std::array::from_fn(|i| std::array::from_fn(|k| m[i][k]))).map(|a| a.iter().map(|r| r.to_vec()).collect()),
        5 => invert::<5>(std::array::from_fn(|i| std::array::from_fn(|k| m[i][k]))).map(|a| a.iter().map(|r| r.to_vec()).collect()),
        6 => invert::<6>(std::array::from_fn(|i| std::array::from_fn(|k| m[i][k]))).map(|a| a.iter().map(|r| r.to_vec()).collect()),
        _ => None,
    }
}

/// Inverse of a small matrix by Gauss–Jordan elimination with partial pivoting (`None` if singular).
fn invert<const N: usize>(m: [[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut a = m;
    let mut inv = [[0.0; N]; N];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let scale = m.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
    for c in 0..N {
        let p = (c..N).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))?;
        if !(a[p][c].abs() > 1e-14 * scale) {
            return None;
        }
        a.swap(c, p);
        inv.swap(c, p);
        let d = a[c][c];
        for k in 0..N {
            a[c][k] /= d;
            inv[c][k] /= d;
        }
        for r in 0..N {
            if r != c {
                let f = a[r][c];
                if f != 0.0 {
                    for k in 0..N {
                        a[r][k] -= f * a[c][k];
                        inv[r][k] -= f * inv[c][k];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// Relative MCP-to-marker distance d of a chain with the MCP straight (in-plane; `l3` = L3').
fn relative_distance(l1: f64, l2: f64, l3: f64, pip: f64, dip: f64) -> f64 {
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
fn quadratic_for_dip(l1: f64, l2: f64, l3: f64, dip_of: impl Fn(f64) -> f64) -> Option<Coupling> {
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
    let inv = invert(ata)?;
    let c: Vec<f64> = (0..3).map(|a| (0..3).map(|b| inv[a][b] * atb[b]).sum()).collect();
    Some(Coupling::Quadratic { c0: c[0], c1: c[1], c2: c[2] })
}

/// The DIP angle (radians) a coupling law gives with a PIP angle on a finger with the MCP straight:
/// the α with q(d(PIP, α))·α = PIP, by bisection over α ∈ [0, 120°] (the smallest root).
pub fn law_dip(coupling: &impl CouplingLaw, l1: f64, l2: f64, l3: f64, pip: f64) -> f64 {
    if pip <= 0.0 {
        return 0.0;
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

#[cfg(test)]
mod tests {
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
}
