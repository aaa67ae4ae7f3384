//! The DIP/PIP coupling law of a long finger.
//!
//! docs/method.md ("Conventions"): **β = q(d)·α**, PIP = q · DIP, where α is the DIP angle (outer–middle),
//! β the PIP angle (middle–inner) and d the MCP-to-marker distance relative to the calibrated
//! straight-finger distance. The paper's quadratic q = 0.23 + 1.73·d + 1.5·d² is the default.
//!
//! A finger's own law from the calibration's curl may instead be an onset law, stated the other
//! way round: DIP = min(k·max(0, PIP − p₀), limit), the DIP still until the PIP passes its onset
//! p₀ ([`OnsetLaw`]; no q(d) can say "DIP = 0 while the PIP bends", so the IK solves it in the PIP).

use serde::{Deserialize, Serialize};

/// A coupling law: how much the PIP bends per unit of DIP bend, as a function of the relative
/// marker distance `d` ∈ [0, 1].
pub trait CouplingLaw {
    /// q(d) = PIP / DIP. Must be positive and finite on [0, 1]. An onset law has none (NaN):
    /// callers take [`CouplingLaw::onset_law`] first.
    fn pip_per_dip(&self, d: f64) -> f64;

    /// The law as DIP of PIP when it is an onset law; `None` for a q(d) law.
    fn onset_law(&self) -> Option<OnsetLaw> {
        None
    }
}

/// DIP = min(ratio·max(0, PIP − onset), limit) (radians; `limit` = ∞ for none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnsetLaw {
    pub ratio: f64,
    pub onset: f64,
    pub limit: f64,
}

impl OnsetLaw {
    /// The DIP angle at a PIP angle (radians).
    #[inline]
    pub fn dip(&self, pip: f64) -> f64 {
        (self.ratio * (pip - self.onset).max(0.0)).min(self.limit)
    }

    /// dDIP/dPIP at a PIP angle (the right-hand slope at the onset and at the limit's start).
    #[inline]
    pub fn slope(&self, pip: f64) -> f64 {
        if pip >= self.onset && self.ratio * (pip - self.onset) < self.limit { self.ratio } else { 0.0 }
    }

    /// The smallest PIP angle at which the DIP reaches `dip` (radians; `dip` ≤ 0: 0).
    pub fn pip_at(&self, dip: f64) -> f64 {
        if dip <= 0.0 { 0.0 } else { self.onset + dip.min(self.limit) / self.ratio }
    }

    /// The PIP angle at which PIP + DIP = π (the fold), at most π.
    pub fn fold_pip(&self) -> f64 {
        let pi = std::f64::consts::PI;
        if self.onset >= pi {
            return pi;
        }
        let free = (pi + self.ratio * self.onset) / (1.0 + self.ratio);
        if self.ratio * (free - self.onset) <= self.limit { free } else { (pi - self.limit).max(self.onset) }
    }
}

/// The paper's quadratic, q = 0.23 + 1.73·d + 1.5·d² (Hillebrand et al., section 2.2.1).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PaperQuadratic;

impl CouplingLaw for PaperQuadratic {
    #[inline]
    fn pip_per_dip(&self, d: f64) -> f64 {
        0.23 + 1.73 * d + 1.5 * d * d
    }
}

/// A constant ratio PIP = k · DIP (the classic animation rule DIP = ⅔·PIP is k = 1.5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstantRatio(pub f64);

impl CouplingLaw for ConstantRatio {
    #[inline]
    fn pip_per_dip(&self, _d: f64) -> f64 {
        self.0
    }
}

/// The coupling as stored in a hand profile: one of the laws above, or a general quadratic
/// (a family containing both, for per-user fits).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum Coupling {
    /// q = 0.23 + 1.73·d + 1.5·d².
    #[default]
    Paper,
    /// q = ratio.
    Constant { ratio: f64 },
    /// q = c0 + c1·d + c2·d².
    Quadratic { c0: f64, c1: f64, c2: f64 },
    /// DIP = min(ratio·max(0, PIP − onset), limit) ([`OnsetLaw`]; angles in degrees, no limit
    /// when `limit_deg` is absent).
    Onset {
        ratio: f64,
        onset_deg: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        limit_deg: Option<f64>,
    },
}

impl CouplingLaw for Coupling {
    #[inline]
    fn pip_per_dip(&self, d: f64) -> f64 {
        match *self {
            Coupling::Paper => PaperQuadratic.pip_per_dip(d),
            Coupling::Constant { ratio } => ratio,
            Coupling::Quadratic { c0, c1, c2 } => c0 + c1 * d + c2 * d * d,
            Coupling::Onset { .. } => f64::NAN,
        }
    }

    #[inline]
    fn onset_law(&self) -> Option<OnsetLaw> {
        match *self {
            Coupling::Onset { ratio, onset_deg, limit_deg } => {
                Some(OnsetLaw { ratio, onset: onset_deg.to_radians(), limit: limit_deg.map_or(f64::INFINITY, f64::to_radians) })
            }
            _ => None,
        }
    }
}

impl std::fmt::Display for Coupling {
    /// In words and numbers, e.g. `PIP = 1.309 · DIP (constant ratio)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Coupling::Paper => write!(f, "the paper's, PIP = q(d) · DIP with q(d) = 0.23 + 1.73·d + 1.5·d²"),
            Coupling::Constant { ratio } => write!(f, "PIP = {ratio:.3} · DIP (constant ratio)"),
            Coupling::Quadratic { c0, c1, c2 } => write!(f, "PIP = q(d) · DIP with q(d) = {c0:.3} + {c1:.3}·d + {c2:.3}·d²"),
            Coupling::Onset { ratio, onset_deg, limit_deg: None } => write!(f, "DIP = {ratio:.3} · (PIP − {onset_deg:.1}°), 0 below (onset law)"),
            Coupling::Onset { ratio, onset_deg, limit_deg: Some(l) } => write!(f, "DIP = {ratio:.3} · (PIP − {onset_deg:.1}°), 0 below, at most {l:.1}° (onset law)"),
        }
    }
}

impl Coupling {
    /// Checks that q is positive and finite over d ∈ [0, 1] (sampled densely; a quadratic has at
    /// most one extremum, which is checked too).
    pub fn validate(&self) -> Result<(), String> {
        if let Coupling::Onset { ratio, onset_deg, limit_deg } = *self {
            if !(ratio.is_finite() && ratio > 0.0 && ratio <= 10.0) {
                return Err(format!("onset law ratio {ratio}: it must be above 0 and at most 10"));
            }
            if !(onset_deg.is_finite() && (0.0..=90.0).contains(&onset_deg)) {
                return Err(format!("onset law onset {onset_deg}°: it must be 0–90°"));
            }
            if let Some(l) = limit_deg
                && !(l.is_finite() && l > 0.0 && l <= 180.0)
            {
                return Err(format!("onset law DIP limit {l}°: it must be above 0 and at most 180°"));
            }
            return Ok(());
        }
        let mut ds: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
        if let Coupling::Quadratic { c1, c2, .. } = *self
            && c2 != 0.0
        {
            let vertex = -c1 / (2.0 * c2);
            if (0.0..=1.0).contains(&vertex) {
                ds.push(vertex);
            }
        }
        for d in ds {
            let q = self.pip_per_dip(d);
            if !q.is_finite() || q <= 0.0 {
                return Err(format!("coupling gives PIP/DIP = {q} at d = {d:.2}; it must be positive"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_quadratic_values() {
        // Hand-computed: q(0) = 0.23, q(1) = 0.23 + 1.73 + 1.5 = 3.46, q(0.5) = 0.23 + 0.865 + 0.375.
        assert!((Coupling::Paper.pip_per_dip(0.0) - 0.23).abs() < 1e-12);
        assert!((Coupling::Paper.pip_per_dip(1.0) - 3.46).abs() < 1e-12);
        assert!((Coupling::Paper.pip_per_dip(0.5) - 1.47).abs() < 1e-12);
        // The DTrack2 manual's example (d ≈ 0.74): this reading predicts PIP/DIP ≈ 2.3 (docs/method.md).
        let q = Coupling::Paper.pip_per_dip(0.74);
        assert!((q - 2.33).abs() < 0.01, "{q}");
    }

    #[test]
    fn quadratic_family_contains_both() {
        let paper = Coupling::Quadratic { c0: 0.23, c1: 1.73, c2: 1.5 };
        let constant = Coupling::Quadratic { c0: 1.5, c1: 0.0, c2: 0.0 };
        for i in 0..=10 {
            let d = i as f64 / 10.0;
            assert_eq!(paper.pip_per_dip(d), Coupling::Paper.pip_per_dip(d));
            assert_eq!(constant.pip_per_dip(d), ConstantRatio(1.5).pip_per_dip(d));
        }
    }

    #[test]
    fn validation_rejects_non_positive_laws() {
        assert!(Coupling::Paper.validate().is_ok());
        assert!(Coupling::Constant { ratio: 0.0 }.validate().is_err());
        assert!(Coupling::Quadratic { c0: 1.0, c1: -4.0, c2: 4.0 }.validate().is_err()); // q(0.5) = 0
        assert!(Coupling::Constant { ratio: f64::NAN }.validate().is_err());
    }
}
