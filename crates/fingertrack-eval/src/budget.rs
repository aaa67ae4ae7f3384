//! The error budget: how many millimetres and degrees each model assumption costs.
//!
//! The baseline is a plain run (simulate → calibrate → track → evaluate). Each further row
//! changes one thing and runs again on the same seeds; the difference to the baseline, seed by
//! seed, is what that thing costs (reported as the mean over the seeds ± their SD).
//!
//! **The rule.** An assumption of the model is measured by removing the hand's departure from it
//! where core's model cannot hold the truth: the *hand* is drawn again without that one deviation
//! ([`Realism`] with the feature off, every other property drawn identically), so the row is
//! "the hand without that deviation" and the difference is exactly what the assumption costs.
//! Where core can hold the truth exactly (lengths, the thumb's links, the up and neutral
//! directions, every calibrated position) the truth is put into the calibrated profile instead.
//! Rows of the first kind (`hand_*`, `model_hand`) leave a model hand unchanged (it has no
//! deviation to remove): they are only in [`Replacement::REALISTIC`].
//!
//! | row | what changes |
//! |---|---|
//! | `hand_lengths` | the hand's published phalanx lengths → the model's Fibonacci split (Littler's ratio) |
//! | `hand_coupling` | the hand's own DIP law → the paper's coupling |
//! | `hand_planes` | hinges tilted toward the middle finger → planar bending under one up vector |
//! | `hand_thumb` | the twisted thumb with unequal links → the planar equal-link thumb |
//! | `hand_markers` | (strapped hands) the hand's own marker offsets and tip radii → the device's nominal offset and the default radii |
//! | `model_hand` | all of them at once: the model hand |
//! | `lengths` | the calibrated long-finger phalanx lengths (Littler's ratio of the calibrated L) → the true lengths |
//! | `coupling` | the profile's coupling law (the paper's, or the curl step's per finger) → the hand's own (model hands only: a realistic DIP law is none of core's) |
//! | `thumb_links` | the thumb's equal metacarpal/proximal links (and its distal) → the true ones |
//! | `markers` | (strapped hands) the profile's marker offsets and tip radii → the true ones (the distal phalanx + offset as calibrated) |
//! | `up` | the common calibrated up vector and neutral directions → each finger's true ones |
//! | `calibration` | every calibrated quantity (MCPs, CMC, directions, lengths, marker offsets, tip radii) → the truth |
//! | `marker_noise` | marker noise → 0 |
//! | `target_noise` | target noise → 0 |
//! | `slots` | the time-slot schedule → passive markers (every marker every frame) |
//! | `all` | all of the above at once (on a realistic hand: the model hand too): what is left is the method itself |
//!
//! Truth quantities are mapped into the calibrated hand frame by `profile.hand_in_target⁻¹ ∘ mounting`
//! (hand → target → calibrated hand). On model-conforming hands the profile rows `lengths`,
//! `coupling`, `thumb_links` and `up` replace an assumption by itself (the model hand *is*
//! Fibonacci, coupled by the paper's law, equal-linked and planar), so they measure only the
//! calibration's error in that quantity; on realistic hands `lengths` and `thumb_links` give the
//! profile the true lengths of the deviating hand.

use crate::evaluate::{EvalOptions, Stats, Summary, evaluate};
use crate::jsonl::read_jsonl;
use crate::pipeline::{HandSource, run};
use fingertrack_core::MarkerSite;
use fingertrack_core::long_finger::LongFingerGeometry;
use fingertrack_core::profile::Profile;
use fingertrack_sim::{HandKind, Realism, Scenario, Simulation};
use std::fmt::Write as _;

/// One replacement of the budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Replacement {
    Baseline,
    HandLengths,
    HandCoupling,
    HandPlanes,
    HandThumb,
    HandMarkers,
    ModelHand,
    Lengths,
    Coupling,
    ThumbLinks,
    Markers,
    Up,
    Calibration,
    MarkerNoise,
    TargetNoise,
    Slots,
    All,
}

impl Replacement {
    /// The rows that change the profile or the measurement (from `thumb_links` on), the same on
    /// every kind of hand and last in every list.
    const MEASUREMENT: [Replacement; 7] = [
        Replacement::ThumbLinks,
        Replacement::Up,
        Replacement::Calibration,
        Replacement::MarkerNoise,
        Replacement::TargetNoise,
        Replacement::Slots,
        Replacement::All,
    ];

    /// The rows on model-conforming hands.
    pub const MODEL: [Replacement; 10] =
        Replacement::followed_by_measurement([Replacement::Baseline, Replacement::Lengths, Replacement::Coupling]);

    /// The rows on realistic hands: the hand's deviations from the model removed one at a time
    /// (`hand_*`, `model_hand`), then the profile and measurement rows as on model hands.
    pub const REALISTIC: [Replacement; 14] = Replacement::followed_by_measurement([
        Replacement::Baseline,
        Replacement::HandLengths,
        Replacement::HandCoupling,
        Replacement::HandPlanes,
        Replacement::HandThumb,
        Replacement::ModelHand,
        Replacement::Lengths,
    ]);

    /// `head` and then [`Self::MEASUREMENT`] (`L` must be `H + 7`: checked when the constant is
    /// built).
    const fn followed_by_measurement<const H: usize, const L: usize>(head: [Replacement; H]) -> [Replacement; L] {
        assert!(H + Self::MEASUREMENT.len() == L, "row list length");
        let mut rows = [Replacement::Baseline; L];
        let mut i = 0;
        while i < L {
            rows[i] = if i < H { head[i] } else { Self::MEASUREMENT[i - H] };
            i += 1;
        }
        rows
    }

    /// The default rows for a kind of hand: a realistic hand with its own marker offsets and tip
    /// radii ([`Realism::markers`], "realistic-strapped") gets [`Replacement::HandMarkers`] after
    /// `hand_thumb` and [`Replacement::Markers`] after `thumb_links` as well.
    pub fn rows_for(kind: HandKind) -> Vec<Replacement> {
        match kind {
            HandKind::Model => Replacement::MODEL.to_vec(),
            HandKind::Realistic(r) if r.markers => {
                let mut rows = Vec::with_capacity(Replacement::REALISTIC.len() + 2);
                for row in Replacement::REALISTIC {
                    rows.push(row);
                    match row {
                        Replacement::HandThumb => rows.push(Replacement::HandMarkers),
                        Replacement::ThumbLinks => rows.push(Replacement::Markers),
                        _ => {}
                    }
                }
                rows
            }
            HandKind::Realistic(_) => Replacement::REALISTIC.to_vec(),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Replacement::Baseline => "baseline",
            Replacement::HandLengths => "hand_lengths",
            Replacement::HandCoupling => "hand_coupling",
            Replacement::HandPlanes => "hand_planes",
            Replacement::HandThumb => "hand_thumb",
            Replacement::HandMarkers => "hand_markers",
            Replacement::ModelHand => "model_hand",
            Replacement::Lengths => "lengths",
            Replacement::Coupling => "coupling",
            Replacement::ThumbLinks => "thumb_links",
            Replacement::Markers => "markers",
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
            Replacement::HandLengths => "the hand with Fibonacci phalanges (its published lengths removed)",
            Replacement::HandCoupling => "the hand with the paper's coupling (its own DIP law removed)",
            Replacement::HandPlanes => "the hand bending in planes (its tilted hinges removed)",
            Replacement::HandThumb => "the hand with a planar equal-link thumb (twist and unequal links removed)",
            Replacement::HandMarkers => "the hand with the device's nominal marker offsets and default tip radii (its own removed)",
            Replacement::ModelHand => "the model hand (all four deviations removed)",
            Replacement::Lengths => "Fibonacci phalanx lengths → true lengths in the profile",
            Replacement::Coupling => "paper's coupling → the hand's coupling",
            Replacement::ThumbLinks => "equal thumb links → true thumb lengths in the profile",
            Replacement::Markers => "marker offsets and tip radii → the true ones in the profile",
            Replacement::Up => "common up vector (planar bending) → each finger's true up and neutral",
            Replacement::Calibration => "whole calibration → true geometry",
            Replacement::MarkerNoise => "marker noise → 0",
            Replacement::TargetNoise => "target noise → 0",
            Replacement::Slots => "time slots → passive markers",
            Replacement::All => "all of the above",
        }
    }

    /// The scenario of this row: the hand's kind with one deviation removed, no noise, passive
    /// markers. A model hand's kind is never changed.
    pub fn scenario(self, s: &Scenario) -> Scenario {
        let mut s = s.clone();
        if let HandKind::Realistic(r) = &mut s.hand {
            match self {
                Replacement::HandLengths => r.lengths = false,
                Replacement::HandCoupling => r.coupling = false,
                Replacement::HandPlanes => r.planes = false,
                Replacement::HandThumb => r.thumb = false,
                Replacement::HandMarkers => r.markers = false,
                Replacement::ModelHand | Replacement::All => *r = Realism::NONE,
                _ => {}
            }
        }
        if matches!(self, Replacement::MarkerNoise | Replacement::All) {
            s.marker_noise_mm = 0.0;
        }
        if matches!(self, Replacement::TargetNoise | Replacement::All) {
            s.target_noise_mm = 0.0;
            s.target_noise_deg = 0.0;
        }
        if matches!(self, Replacement::Slots | Replacement::All) {
            s.slots = vec![MarkerSite::ALL.to_vec()];
        }
        s
    }

    /// Puts the replaced truth into the calibrated profile.
    pub(crate) fn adjust(self, sim: &Simulation, profile: &mut Profile) {
        let all = matches!(self, Replacement::All | Replacement::Calibration);
        for (hp, hand) in profile.hands.iter_mut().zip(&sim.hands) {
            let to_cal = hp.hand_in_target.inverse().compose(&hand.mounting);
            if matches!(self, Replacement::Coupling | Replacement::All) {
                hp.coupling = hand.coupling;
            }
            for lf in &mut hp.long_fingers {
                let Some(truth) = hand.long_finger(lf.finger) else { continue };
                if matches!(self, Replacement::Coupling | Replacement::All) {
                    // The hand's own law is the common one just set (a model hand's): no
                    // finger keeps a coupling of its own fitted by the curl step.
                    lf.coupling = None;
                }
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
                if matches!(self, Replacement::Markers) || all {
                    if !all {
                        // The straight marker distance the calibration measured stays: the
                        // distal phalanx takes what the offset gives up (as the contact step does).
                        g.lengths[2] += g.tip_offset - truth.tip_offset;
                    }
                    g.tip_offset = truth.tip_offset;
                    lf.tip_radius = hand.tip_radius(lf.finger);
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
                if matches!(self, Replacement::Markers) || all {
                    if !all {
                        tp.geometry.lengths[2] += tp.geometry.tip_offset - truth.tip_offset;
                    }
                    tp.geometry.tip_offset = truth.tip_offset;
                    tp.tip_radius = hand.tip_radius(fingertrack_core::Finger::Thumb);
                }
            }
        }
    }
}

/// One row of the budget: the figures of each seed and pooled over the seeds (RMS values: root
/// of the mean square).
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetRow {
    pub replacement: Replacement,
    pub summary: Summary,
    /// One summary per seed, in the order of the seeds.
    pub per_seed: Vec<Summary>,
}

/// Runs the budget on the given seeds (the scenario's seed is replaced by each). The hand source
/// should draw the scenario's kind ([`crate::pipeline::scenario_hand_for`]) for the `hand_*` rows
/// to change the hand.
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
        out.push(BudgetRow { replacement: *r, summary: pool(&summaries), per_seed: summaries });
    }
    Ok(out)
}

/// Pools summaries of equal-weight runs: RMS as the root of the mean square, max as the max,
/// mean and p95 as means.
pub(crate) fn pool(s: &[Summary]) -> Summary {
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
pub type Column = (&'static str, fn(&Summary) -> f64);

/// The columns of the budget tables (RMS of each).
pub const COLUMNS: [Column; 6] = [
    ("long joints mm", |s| rms(s.long)),
    ("thumb joints mm", |s| rms(s.thumb)),
    ("tips mm", |s| rms(s.tip)),
    ("long flexion °", |s| rms(s.flexion)),
    ("abduction °", |s| rms(s.abduction)),
    ("thumb angles °", |s| rms(s.thumb_angles)),
];

/// What a row costs in one column: the mean over the seeds of baseline − row (paired by seed)
/// and the sample SD of those differences (0 for one seed). Positive: the change helps, so the
/// assumption (or the noise, or the schedule) costs that much.
pub fn cost(base: &BudgetRow, row: &BudgetRow, column: fn(&Summary) -> f64) -> (f64, f64) {
    let d: Vec<f64> = base.per_seed.iter().zip(&row.per_seed).map(|(b, r)| column(b) - column(r)).collect();
    if d.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = if d.len() > 1 { (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (mean, sd)
}

/// The printed table: pooled RMS per row and, in brackets, what the row's change is worth
/// (baseline − row, mean ± SD over the seeds).
pub fn budget_table(rows: &[BudgetRow]) -> String {
    let mut o = format!("{:<14}", "replaced");
    for (c, _) in COLUMNS {
        let _ = write!(o, " {c:>26}");
    }
    o.push('\n');
    let base = rows.iter().find(|r| r.replacement == Replacement::Baseline);
    for r in rows {
        let _ = write!(o, "{:<14}", r.replacement.name());
        for (_, f) in COLUMNS {
            let v = f(&r.summary);
            match base {
                Some(b) if r.replacement != Replacement::Baseline => {
                    let (m, sd) = cost(b, r, f);
                    let _ = write!(o, " {:>8.3} ({:>+7.3} ±{:>6.3})", v, m, sd);
                }
                _ => {
                    let _ = write!(o, " {v:>26.3}");
                }
            }
        }
        o.push('\n');
    }
    o
}

/// The same as an HTML table with the descriptions.
pub fn budget_html(rows: &[BudgetRow], seeds: &[u64]) -> String {
    let mut o = String::from("<table><tr><th>row</th>");
    for (c, _) in COLUMNS {
        let _ = write!(o, "<th>{c} RMS</th>");
    }
    o.push_str("</tr>");
    let base = rows.iter().find(|r| r.replacement == Replacement::Baseline);
    for r in rows {
        let _ = write!(o, "<tr><td>{}: {}</td>", r.replacement.name(), r.replacement.description());
        for (_, f) in COLUMNS {
            let v = f(&r.summary);
            match base {
                Some(b) if r.replacement != Replacement::Baseline => {
                    let (m, sd) = cost(b, r, f);
                    let _ = write!(o, "<td>{v:.3} ({m:+.3} ± {sd:.3})</td>");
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
        "</table><p>In brackets: baseline − row, what the removed deviation or the replaced assumption costs (positive: removing it helps), mean ± SD over seeds {seeds:?}, paired by seed. The values: RMS over those seeds (root of the mean square).</p>"
    );
    o
}

/// The budget as JSON: per row its name, description, pooled RMS per column and the cost (mean,
/// SD) per column.
pub fn budget_json(rows: &[BudgetRow], seeds: &[u64]) -> serde_json::Value {
    let base = rows.iter().find(|r| r.replacement == Replacement::Baseline);
    let num = |x: f64| if x.is_finite() { serde_json::json!(x) } else { serde_json::Value::Null };
    let list: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let mut rms = serde_json::Map::new();
            let mut costs = serde_json::Map::new();
            for (c, f) in COLUMNS {
                rms.insert(c.to_string(), num(f(&r.summary)));
                if let Some(b) = base {
                    let (m, sd) = cost(b, r, f);
                    costs.insert(c.to_string(), serde_json::json!({ "mean": num(m), "sd": num(sd) }));
                }
            }
            serde_json::json!({ "row": r.replacement.name(), "description": r.replacement.description(), "rms": rms, "cost": costs })
        })
        .collect();
    serde_json::json!({ "seeds": seeds, "rows": list })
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
            let e = (hp.hand_in_target.transform_point(g.mcp) - r.sim.hand.mounting.transform_point(truth.mcp)).length();
            assert!(e < 1e-9, "{f}: {e}");
            let e_up = hp.hand_in_target.transform_vector(g.up).angle_between(r.sim.hand.mounting.transform_vector(truth.up));
            assert!(e_up < 1e-9);
        }
    }

    /// Each `hand_*` row draws the same realistic hand without exactly one deviation: the removed
    /// feature takes the model's value, every other property stays what the full hand drew. A
    /// model hand is never changed.
    #[test]
    fn the_hand_rows_remove_one_deviation_each() {
        use crate::pipeline::scenario_hand_for;
        use fingertrack_sim::fibonacci_lengths;
        let s = Scenario { seed: 4, hand: HandKind::Realistic(Realism::FULL), ..Scenario::default() };
        let full = scenario_hand_for(&s);
        let hand = |r: Replacement| scenario_hand_for(&r.scenario(&s));
        let anatomy = |h: &fingertrack_sim::SimHand| h.anatomy.clone().unwrap();
        let phi = (1.0 + 5f64.sqrt()) / 2.0;

        let fib = hand(Replacement::HandLengths);
        for ((_, g), (_, gf)) in fib.long_fingers.iter().zip(&full.long_fingers) {
            let [p, m, d] = g.lengths;
            assert!((p / m - phi).abs() < 1e-12 && (m / d - phi).abs() < 1e-12, "{:?}", g.lengths);
            assert!((gf.lengths[0] / gf.lengths[1] - phi).abs() > 1e-3, "the full hand's lengths are not Fibonacci");
            assert_eq!(g.mcp, gf.mcp);
            assert!((fibonacci_lengths(g.length())[2] - d).abs() < 1e-12);
        }
        assert_eq!(fib.thumb, full.thumb);
        assert_eq!(anatomy(&fib).long, anatomy(&full).long);

        let coupled = anatomy(&hand(Replacement::HandCoupling));
        for (a, af) in coupled.long.iter().zip(&anatomy(&full).long) {
            assert_eq!(a.coupling, None);
            assert_eq!(af.coupling, Some(af.drawn_coupling));
            assert_eq!((a.tilt_deg, a.drawn_coupling), (af.tilt_deg, af.drawn_coupling));
        }

        let planar = hand(Replacement::HandPlanes);
        for (a, af) in anatomy(&planar).long.iter().zip(&anatomy(&full).long) {
            assert_eq!(a.tilt_deg, [0.0; 3]);
            assert!(af.tilt_deg.iter().any(|t| t.abs() > 0.5), "{:?}", af.tilt_deg);
            assert_eq!(a.coupling, af.coupling);
        }
        assert_eq!(planar.long_fingers, full.long_fingers);

        let thumb = hand(Replacement::HandThumb);
        let (t, tf) = (thumb.thumb.unwrap(), full.thumb.unwrap());
        assert_eq!(t.lengths[0], t.lengths[1]);
        assert!(tf.lengths[0] > 1.1 * tf.lengths[1], "{:?}", tf.lengths);
        assert_eq!(anatomy(&thumb).thumb.twist_deg, 0.0);
        assert!(anatomy(&full).thumb.twist_deg.abs() > 1.0);
        assert_eq!(thumb.long_fingers, full.long_fingers);

        // The model hand row: no deviation left, same layout.
        let model = hand(Replacement::ModelHand);
        assert_eq!(model.long_fingers.iter().map(|(_, g)| g.mcp).collect::<Vec<_>>(), full.long_fingers.iter().map(|(_, g)| g.mcp).collect::<Vec<_>>());
        assert_eq!(anatomy(&model).realism, Realism::NONE);
        assert_eq!(Replacement::All.scenario(&s).hand, HandKind::Realistic(Realism::NONE));

        // On a model hand the hand rows change nothing.
        let m = Scenario { seed: 4, ..Scenario::default() };
        for r in [Replacement::HandLengths, Replacement::HandCoupling, Replacement::HandPlanes, Replacement::HandThumb, Replacement::ModelHand] {
            assert_eq!(r.scenario(&m), m, "{}", r.name());
        }
    }

    /// A strapped hand gets the two marker rows; `hand_markers` draws it with the nominal offset
    /// and default radii (nothing else changed); the `markers` row puts the true offsets and
    /// radii into a profile calibrated with every step and keeps each distal + offset, and the
    /// `all` row leaves no per-finger coupling of the curl step.
    #[test]
    fn the_marker_rows_change_the_markers_only() {
        use crate::pipeline::scenario_hand_for;
        use fingertrack_core::Finger;
        let strapped = HandKind::Realistic(Realism::STRAPPED);
        let rows = Replacement::rows_for(strapped);
        let at = |r: Replacement| rows.iter().position(|x| *x == r).unwrap();
        assert_eq!(at(Replacement::HandMarkers), at(Replacement::HandThumb) + 1);
        assert_eq!(at(Replacement::Markers), at(Replacement::ThumbLinks) + 1);
        assert_eq!(rows.len(), Replacement::REALISTIC.len() + 2);
        assert!(!Replacement::rows_for(HandKind::Realistic(Realism::FULL)).contains(&Replacement::Markers));

        let s = Scenario { seed: 5, rate_hz: 60.0, tracking_s: 0.5, hand: strapped, ..Scenario::default() }.with_all_calibration_steps();
        let full = scenario_hand_for(&s);
        let nominal = scenario_hand_for(&Replacement::HandMarkers.scenario(&s));
        assert_eq!(nominal.long_fingers.iter().map(|(_, g)| g.lengths).collect::<Vec<_>>(), full.long_fingers.iter().map(|(_, g)| g.lengths).collect::<Vec<_>>());
        assert!(nominal.long_fingers.iter().all(|(_, g)| g.tip_offset == 6.0));
        assert!(full.long_fingers.iter().any(|(_, g)| (g.tip_offset - 6.0).abs() > 0.1));
        assert!(Finger::ALL.iter().all(|f| nominal.tip_radius(*f) == f.default_tip_radius_mm()));

        let r = run(&s, &scenario_hand_for, &|_, _| {}).unwrap();
        let mut p = r.profile.clone();
        Replacement::Markers.adjust(&r.sim, &mut p);
        for (before, after) in r.profile.hands[0].long_fingers.iter().zip(&p.hands[0].long_fingers) {
            let truth = r.sim.hand.long_finger(after.finger).unwrap();
            assert_eq!((after.geometry.tip_offset, after.tip_radius), (truth.tip_offset, r.sim.hand.tip_radius(after.finger)));
            let reach = |g: &LongFingerGeometry| g.lengths[2] + g.tip_offset;
            assert!((reach(&after.geometry) - reach(&before.geometry)).abs() < 1e-9, "{}", after.finger);
            assert_eq!(after.geometry.lengths[..2], before.geometry.lengths[..2]);
        }
        assert!(r.profile.hands[0].long_fingers.iter().any(|lf| lf.coupling.is_some()), "the curl step fitted a coupling");
        let mut p = r.profile.clone();
        Replacement::All.adjust(&r.sim, &mut p);
        assert!(p.hands[0].long_fingers.iter().all(|lf| lf.coupling.is_none()));
    }

    fn summary_with_long_rms(rms: f64) -> Summary {
        let stats = Stats { n: 1, mean: rms, rms, p95: rms, max: rms };
        Summary { long: Some(stats), thumb: None, tip: None, flexion: None, abduction: None, thumb_angles: None, coverage: Some(1.0), id_errors: 0 }
    }

    /// The cost is paired by seed: differences 1, 2, 3 → mean 2, sample SD 1; pooled RMS is the
    /// root of the mean square (√((4 + 16 + 36)/3) = √(56/3)).
    #[test]
    fn cost_is_the_paired_mean_and_sample_sd_over_seeds() {
        let row = |r: Replacement, v: [f64; 3]| {
            let per_seed: Vec<Summary> = v.iter().map(|x| summary_with_long_rms(*x)).collect();
            BudgetRow { replacement: r, summary: pool(&per_seed), per_seed }
        };
        let base = row(Replacement::Baseline, [2.0, 4.0, 6.0]);
        let other = row(Replacement::Slots, [1.0, 2.0, 3.0]);
        let (m, sd) = cost(&base, &other, COLUMNS[0].1);
        assert!((m - 2.0).abs() < 1e-12 && (sd - 1.0).abs() < 1e-12, "{m} {sd}");
        assert!((rms(base.summary.long) - (56.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // A column without values is NaN, written as null.
        assert!(cost(&base, &other, COLUMNS[1].1).0.is_nan());
        let j = budget_json(&[base, other], &[1, 2, 3]);
        assert_eq!(j["rows"][1]["row"], "slots");
        assert!((j["rows"][1]["cost"]["long joints mm"]["mean"].as_f64().unwrap() - 2.0).abs() < 1e-12);
        assert!(j["rows"][1]["cost"]["thumb joints mm"]["mean"].is_null());
    }

    /// A short budget on realistic hands: the deviations from the model cost millimetres (the
    /// model hand is tracked better than the realistic one), and with every deviation, every
    /// noise and the schedule removed and the true calibration what is left is the method alone
    /// (hundredths of a millimetre, the zero-noise pipeline's figure).
    #[test]
    fn a_short_realistic_budget_separates_the_model_from_the_method() {
        use crate::pipeline::scenario_hand_for;
        let s = Scenario { rate_hz: 60.0, tracking_s: 3.0, hand: HandKind::Realistic(Realism::FULL), ..Scenario::default() };
        let rows = error_budget(&s, &scenario_hand_for, &[1, 2], &[Replacement::Baseline, Replacement::ModelHand, Replacement::All]).unwrap();
        assert_eq!(rows.len(), 3);
        assert!(rows.iter().all(|r| r.per_seed.len() == 2));
        let long = |k: usize| rms(rows[k].summary.long);
        let thumb = |k: usize| rms(rows[k].summary.thumb);
        assert!(long(0) > 1.5 * long(1), "realistic {} mm vs model hand {} mm", long(0), long(1));
        assert!(thumb(0) > 1.5 * thumb(1), "realistic thumb {} mm vs model hand {} mm", thumb(0), thumb(1));
        assert!(long(2) < 0.1 && thumb(2) < 0.01, "all removed: {} / {} mm", long(2), thumb(2));
        let (m, sd) = cost(&rows[0], &rows[1], COLUMNS[0].1);
        assert!(m > 0.0 && sd >= 0.0);
        let table = budget_table(&rows);
        assert!(table.contains("model_hand") && table.contains("±"), "{table}");
    }
}
