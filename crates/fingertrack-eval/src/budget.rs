//! The error budget: how many millimetres and degrees each model assumption costs.
//!
//! The baseline is a plain run (simulate → calibrate → track → evaluate). Each further row
//! replaces one assumption by the truth and runs again on the same seeds; the difference to the
//! baseline is what that assumption costs. Rows:
//!
//! | row | what is replaced by the truth |
//! |---|---|
//! | `lengths` | the calibrated long-finger phalanx lengths (Littler's ratio of the calibrated L) → the true lengths |
//! | `coupling` | the profile's coupling law (the paper's) → the hand's own |
//! | `thumb_links` | the thumb's equal metacarpal/proximal links (and its distal) → the true ones |
//! | `up` | the common calibrated up vector and neutral directions (planar bending) → each finger's true ones |
//! | `calibration` | every calibrated quantity (MCPs, CMC, directions, lengths) → the truth |
//! | `marker_noise` | marker noise → 0 |
//! | `target_noise` | target noise → 0 |
//! | `slots` | the time-slot schedule → passive markers (every marker every frame) |
//! | `all` | all of the above at once: what is left is the method itself |
//!
//! Truth quantities are mapped into the calibrated hand frame by `profile.frame⁻¹ ∘ mounting`
//! (hand → target → calibrated hand). On today's model-conforming hands the first four rows
//! replace an assumption by itself (the model hand *is* Fibonacci, coupled by the paper's law,
//! equal-linked and planar), so they measure only the calibration's error in that quantity; on
//! realistic hands (a [`HandSource`] that draws them) the same rows measure the assumptions.

use crate::evaluate::{EvalOptions, Stats, Summary, evaluate};
use crate::jsonl::read_jsonl;
use crate::pipeline::{HandSource, run};
use fingertrack_core::MarkerName;
use fingertrack_core::long_finger::LongFingerGeometry;
use fingertrack_core::profile::Profile;
use fingertrack_sim::{Scenario, Simulation};
use std::fmt::Write as _;

/// One replacement of the budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Replacement {
    Baseline,
    Lengths,
    Coupling,
    ThumbLinks,
    Up,
    Calibration,
    MarkerNoise,
    TargetNoise,
    Slots,
    All,
}

impl Replacement {
    pub const ALL: [Replacement; 10] = [
        Replacement::Baseline,
        Replacement::Lengths,
        Replacement::Coupling,
        Replacement::ThumbLinks,
        Replacement::Up,
        Replacement::Calibration,
        Replacement::MarkerNoise,
        Replacement::TargetNoise,
        Replacement::Slots,
        Replacement::All,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Replacement::Baseline => "baseline",
            Replacement::Lengths => "lengths",
            Replacement::Coupling => "coupling",
            Replacement::ThumbLinks => "thumb_links",
            Replacement::Up => "up",
            Replacement::Calibration => "calibration",
            Replacement::MarkerNoise => "marker_noise",
            Replacement::TargetNoise => "target_noise",
            Replacement::Slots => "slots",
            Replacement::All => "all",
        }
    }

    pub fn description(self) -> &'static str {
        match self {
            Replacement::Baseline => "as calibrated and simulated",
            Replacement::Lengths => "Fibonacci phalanx lengths → true lengths",
            Replacement::Coupling => "paper's coupling → the hand's coupling",
            Replacement::ThumbLinks => "equal thumb links → true thumb lengths",
            Replacement::Up => "common up vector (planar bending) → each finger's true up and neutral",
            Replacement::Calibration => "whole calibration → true geometry",
            Replacement::MarkerNoise => "marker noise → 0",
            Replacement::TargetNoise => "target noise → 0",
            Replacement::Slots => "time slots → passive markers",
            Replacement::All => "all of the above",
        }
    }

    fn scenario(self, s: &Scenario) -> Scenario {
        let mut s = s.clone();
        if matches!(self, Replacement::MarkerNoise | Replacement::All) {
            s.marker_noise_mm = 0.0;
        }
        if matches!(self, Replacement::TargetNoise | Replacement::All) {
            s.target_noise_mm = 0.0;
            s.target_noise_deg = 0.0;
        }
        if matches!(self, Replacement::Slots | Replacement::All) {
            s.slots = vec![MarkerName::ALL.to_vec()];
        }
        s
    }

    /// Puts the replaced truth into the calibrated profile.
    fn adjust(self, sim: &Simulation, profile: &mut Profile) {
        let all = matches!(self, Replacement::All | Replacement::Calibration);
        for (hp, hand) in profile.hands.iter_mut().zip(&sim.hands) {
            let to_cal = hp.frame.inverse().compose(&hand.mounting);
            if matches!(self, Replacement::Coupling | Replacement::All) {
                hp.coupling = hand.coupling;
            }
            for lf in &mut hp.long_fingers {
                let Some(truth) = hand.long_finger(lf.finger) else { continue };
                let g = &mut lf.geometry;
                if matches!(self, Replacement::Lengths) || all {
                    g.lengths = truth.lengths;
                }
                if matches!(self, Replacement::Up) || all {
                    let sign = truth.thumbward.dot(truth.up.cross(truth.neutral)).signum();
                    *g = LongFingerGeometry::new(g.mcp, to_cal.transform_vector(truth.up), to_cal.transform_vector(truth.neutral), sign, g.lengths, g.tip_offset);
                }
                if all {
                    g.mcp = to_cal.transform_point(truth.mcp);
                }
            }
            if let (Some(tp), Some(truth)) = (hp.thumb.as_mut(), hand.thumb.as_ref()) {
                if matches!(self, Replacement::ThumbLinks) || all {
                    tp.geometry.lengths = truth.lengths;
                }
                if all {
                    tp.geometry.cmc = to_cal.transform_point(truth.cmc);
                    tp.geometry.plane_normal = to_cal.transform_vector(truth.plane_normal);
                }
            }
        }
    }
}

/// One row of the budget: figures averaged over the seeds (RMS values: root of the mean square).
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetRow {
    pub replacement: Replacement,
    pub summary: Summary,
}

/// Runs the budget on the given seeds (the scenario's seed is replaced by each).
pub fn error_budget(s: &Scenario, hand: &HandSource, seeds: &[u64], rows: &[Replacement]) -> Result<Vec<BudgetRow>, String> {
    let mut out = Vec::new();
    for r in rows {
        let mut summaries = Vec::new();
        for seed in seeds {
            let sc = Replacement::scenario(*r, &Scenario { seed: *seed, ..s.clone() });
            let run = run(&sc, hand, &|sim, p| r.adjust(sim, p))?;
            let (truth, _) = read_jsonl(&String::from_utf8_lossy(&run.truth_jsonl));
            let (result, _) = read_jsonl(&String::from_utf8_lossy(&run.result_jsonl));
            summaries.push(evaluate(&truth, &result, &EvalOptions::default()).summary());
        }
        out.push(BudgetRow { replacement: *r, summary: pool(&summaries) });
    }
    Ok(out)
}

/// Pools summaries of equal-weight runs: RMS as the root of the mean square, max as the max,
/// mean and p95 as means.
fn pool(s: &[Summary]) -> Summary {
    let pick = |f: &dyn Fn(&Summary) -> Option<Stats>| -> Option<Stats> {
        let v: Vec<Stats> = s.iter().filter_map(f).collect();
        if v.is_empty() {
            return None;
        }
        let k = v.len() as f64;
        Some(Stats {
            n: v.iter().map(|x| x.n).sum(),
            mean: v.iter().map(|x| x.mean).sum::<f64>() / k,
            rms: (v.iter().map(|x| x.rms * x.rms).sum::<f64>() / k).sqrt(),
            p95: v.iter().map(|x| x.p95).sum::<f64>() / k,
            max: v.iter().map(|x| x.max).fold(0.0, f64::max),
        })
    };
    Summary {
        long: pick(&|x| x.long),
        thumb: pick(&|x| x.thumb),
        tip: pick(&|x| x.tip),
        flexion: pick(&|x| x.flexion),
        abduction: pick(&|x| x.abduction),
        thumb_angles: pick(&|x| x.thumb_angles),
        coverage: Some(s.iter().filter_map(|x| x.coverage).sum::<f64>() / s.len().max(1) as f64),
        id_errors: s.iter().map(|x| x.id_errors).sum(),
    }
}

fn rms(s: Option<Stats>) -> f64 {
    s.map(|s| s.rms).unwrap_or(f64::NAN)
}

/// A column of the budget tables: its name and its value of a summary.
type Column = (&'static str, fn(&Summary) -> f64);

/// The columns of the budget tables.
const COLUMNS: [Column; 6] = [
    ("long joints mm", |s| rms(s.long)),
    ("thumb joints mm", |s| rms(s.thumb)),
    ("tips mm", |s| rms(s.tip)),
    ("long flexion °", |s| rms(s.flexion)),
    ("abduction °", |s| rms(s.abduction)),
    ("thumb angles °", |s| rms(s.thumb_angles)),
];

/// The printed table: RMS per row and, in brackets, baseline − row (what the assumption costs).
pub fn budget_table(rows: &[BudgetRow]) -> String {
    let mut o = format!("{:<14}", "replaced");
    for (c, _) in COLUMNS {
        let _ = write!(o, " {c:>22}");
    }
    o.push('\n');
    let base = rows.iter().find(|r| r.replacement == Replacement::Baseline).map(|r| r.summary);
    for r in rows {
        let _ = write!(o, "{:<14}", r.replacement.name());
        for (_, f) in COLUMNS {
            let v = f(&r.summary);
            match base {
                Some(b) if r.replacement != Replacement::Baseline => {
                    let _ = write!(o, " {:>12.3} ({:>+7.3})", v, f(&b) - v);
                }
                _ => {
                    let _ = write!(o, " {v:>22.3}");
                }
            }
        }
        o.push('\n');
    }
    o
}

/// The same as an HTML table with the descriptions.
pub fn budget_html(rows: &[BudgetRow], seeds: &[u64]) -> String {
    let mut o = String::from("<table><tr><th>replaced by the truth</th>");
    for (c, _) in COLUMNS {
        let _ = write!(o, "<th>{c} RMS</th>");
    }
    o.push_str("</tr>");
    let base = rows.iter().find(|r| r.replacement == Replacement::Baseline).map(|r| r.summary);
    for r in rows {
        let _ = write!(o, "<tr><td>{}: {}</td>", r.replacement.name(), r.replacement.description());
        for (_, f) in COLUMNS {
            let v = f(&r.summary);
            match base {
                Some(b) if r.replacement != Replacement::Baseline => {
                    let _ = write!(o, "<td>{v:.3} ({:+.3})</td>", f(&b) - v);
                }
                _ => {
                    let _ = write!(o, "<td>{v:.3}</td>");
                }
            }
        }
        o.push_str("</tr>");
    }
    let _ = write!(
        o,
        "</table><p>In brackets: baseline − row, what the replaced assumption costs (positive: the truth helps). RMS over seeds {seeds:?} (root of the mean square).</p>"
    );
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::model_hand_for;

    /// The replacements reach the profile: with the whole calibration replaced the profile holds
    /// the truth (mapped into the calibrated frame), so the long-finger straight distances equal
    /// the true ones.
    #[test]
    fn the_calibration_row_puts_the_truth_into_the_profile() {
        let s = Scenario { tracking_s: 0.5, ..Scenario::default() };
        let r = run(&s, &model_hand_for, &|sim, p| Replacement::Calibration.adjust(sim, p)).unwrap();
        let hp = &r.profile.hands[0];
        for (f, truth) in &r.sim.hand.long_fingers {
            let g = hp.long_finger(*f).unwrap().geometry;
            assert_eq!(g.lengths, truth.lengths);
            // The MCP in target coordinates is the true one.
            let e = (hp.frame.transform_point(g.mcp) - r.sim.hand.mounting.transform_point(truth.mcp)).length();
            assert!(e < 1e-9, "{f}: {e}");
            let e_up = hp.frame.transform_vector(g.up).angle_between(r.sim.hand.mounting.transform_vector(truth.up));
            assert!(e_up < 1e-9);
        }
    }
}
