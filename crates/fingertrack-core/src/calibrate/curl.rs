//! The curl: each long finger's proximal/middle split and its own DIP/PIP law, chosen by BIC.

use super::*;
use super::props::*;
use crate::coupling::Coupling;
use crate::long_finger::PHI;
use glam::DVec2;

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
pub(crate) fn onset_dip(ratio: f64, onset: f64, pip: f64) -> f64 {
    ratio * (pip - onset).max(0.0)
}

/// The curl's DIP law: the onset-linear law up to the DIP's limit, DIP = min(k·max(0, PIP − p₀),
/// limit) (radians; `limit` = ∞ for none).
pub(crate) fn limited_dip(ratio: f64, onset: f64, limit: f64, pip: f64) -> f64 {
    onset_dip(ratio, onset, pip).min(limit)
}

/// One law's fit: its report, θ, the PIP angles, the Jacobian rows and the free parameters.
pub(crate) type LawSolution = (LawFit, Theta, Vec<f64>, Vec<Theta>, Vec<usize>);

/// Parameters of the curl path models: θ = [L1, γ, k, p₀, DIP limit, –] for the onset law,
/// [L1, γ, c0, c1, c2, DIP limit] for the tracker's coupling family.
pub(crate) const CURL_PARAMS: usize = 6;
pub(crate) type Theta = [f64; CURL_PARAMS];

/// In-plane marker of the curl model (x distal, y toward the palm) and its derivatives.
pub(crate) struct CurlModel {
    l3: f64,
    s: f64,
}

impl CurlModel {
    /// θ = [L1, γ, k, p₀, DIP limit]; returns m(β), ∂m/∂β, ∂m/∂θ.
    pub(crate) fn eval(&self, th: &Theta, beta: f64) -> (DVec2, DVec2, [DVec2; CURL_PARAMS]) {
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
pub(crate) type PathPoint = (DVec2, DVec2, [DVec2; CURL_PARAMS]);

/// A curl path model: the in-plane marker path for parameters θ (five of them, some possibly fixed).
pub(crate) trait PathModel {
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
pub(crate) const PATH_PIP: (f64, f64) = (-0.05, 2.8);

/// The PIP angle of the path point nearest `p`: a grid search, or Gauss–Newton from `warm`.
pub(crate) fn nearest_on_path(path: &impl Fn(f64) -> PathPoint, p: DVec2, warm: Option<f64>) -> f64 {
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
pub(crate) struct CouplingModel {
    l3: f64,
    s: f64,
}

/// Node spacing of the coupling model's DIP table (radians).
pub(crate) const TABLE_STEP: f64 = 0.01;

/// One node of the DIP table: α, dα/dβ, ∂α/∂L1, ∂α/∂c.
#[derive(Clone, Copy, Default)]
pub(crate) struct LawNode {
    alpha: f64,
    slope: f64,
    d_l1: f64,
    d_c: [f64; 3],
}

impl CouplingModel {
    /// The law's DIP at PIP β (`guess` a start) and its derivatives: Newton on
    /// h(α) = q(d(β, α))·α − β.
    pub(crate) fn node(&self, th: &Theta, beta: f64, guess: f64) -> LawNode {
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

    pub(crate) fn table(&self, th: &Theta) -> Vec<LawNode> {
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

pub(crate) fn fit_curl_given(geometry: &LongFingerGeometry, outer: f64, outer_sd_mm: Option<f64>, samples: &[(u64, DVec3)], limits: &CalibrationLimits) -> Result<CurlFit, String> {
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
    let cov = fit::invert_rows(&h).unwrap_or_else(|| {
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
        let Some(cov) = fit::invert_rows(&h) else { return Err("curl: the proportions are undetermined: curl the fingers further".into()) };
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
pub(crate) fn levenberg_marquardt(model: &impl PathModel, start: Theta, bounds: &[(f64, f64); CURL_PARAMS], pts: &[DVec2]) -> (Theta, Vec<f64>, f64) {
    levenberg_marquardt_from(model, start, bounds, pts, None)
}

/// [`levenberg_marquardt`] with the samples' PIP angles started from `warm` (another law's fit of
/// the same curl) instead of a grid search ([`fit::minimize_bounded`]).
pub(crate) fn levenberg_marquardt_from(model: &impl PathModel, start: Theta, bounds: &[(f64, f64); CURL_PARAMS], pts: &[DVec2], warm: Option<&[f64]>) -> (Theta, Vec<f64>, f64) {
    let betas = warm.map_or_else(|| vec![0.0; pts.len()], <[f64]>::to_vec);
    fit::minimize_bounded(start, bounds, betas, warm.is_some(), |th, betas, warm| model.residuals(th, pts, betas, warm))
}
