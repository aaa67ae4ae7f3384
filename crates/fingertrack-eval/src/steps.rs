//! Before and after the extra calibration steps: the paper's
//! calibration motion alone against every optional step, on the same hands and the same tracked
//! motion.
//!
//! **A fair comparison.** The simulator records a session's calibration first and its tracking
//! after it, in one session clock: the hand's path through the room, the marker noise stream
//! and the time slot of each frame run on through the calibration into the tracking. A longer
//! calibration (86 s with every step against the paper's 14 s) would therefore move the tracked
//! take. So every session here is recorded **once, with every step**
//! ([`Scenario::with_all_calibration_steps`]); the paper's calibration is that recording's first
//! [`Scenario::paper_calibration_frames`] frames — the sprawl and the thumb circling, frame for
//! frame what a session recorded with the paper's motion alone holds, because the optional phases
//! only follow it — and the whole recording is the calibration with every step. Both profiles
//! then track the very same tracking frames against the very same truth.

use crate::budget::{BudgetRow, COLUMNS, Column, Replacement, pool};
use crate::evaluate::{EvalOptions, Summary, evaluate};
use crate::jsonl::read_jsonl;
use crate::pipeline::{HandSource, device_of, settings_for, simulate_with, track_sim, truth_jsonl};
use fingertrack_core::calibrate::{CalibrationReport, calibrate};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_dtrack::Frame;
use fingertrack_sim::{CalibrationSteps, Scenario, Simulation};
use std::fmt::Write as _;

/// The seeds of the comparison: never used while any calibration step was tuned (the steps'
/// own tests use seeds 1–8 and 41–48).
pub const UNSEEN_SEEDS: [u64; 6] = [101, 102, 103, 104, 105, 106];

/// One calibration of a session and its tracking result.
#[derive(Clone, Debug)]
pub struct Take {
    pub steps: CalibrationSteps,
    pub profile: Profile,
    pub reports: Vec<CalibrationReport>,
    /// The tracking frames tracked with this profile, as JSON Lines.
    pub result_jsonl: Vec<u8>,
}

/// One session recorded with every calibration step, calibrated both ways, tracked both ways.
#[derive(Clone, Debug)]
pub struct StepsRun {
    /// The session as recorded (every optional step in its calibration).
    pub sim: Simulation,
    pub device: DeviceConfig,
    pub truth_jsonl: Vec<u8>,
    /// The paper's calibration ([`CalibrationSteps::Paper`]), then every step ([`CalibrationSteps::All`]).
    pub takes: [Take; 2],
}

impl StepsRun {
    pub fn paper(&self) -> &Take {
        &self.takes[0]
    }

    pub fn all(&self) -> &Take {
        &self.takes[1]
    }
}

/// The calibration recording of each hand that a preset's calibration sees in a session
/// recorded with every step: [`CalibrationSteps::Paper`] its first
/// [`Scenario::paper_calibration_frames`] frames, [`CalibrationSteps::All`] all of it.
pub fn calibration_take<'a>(s: &Scenario, sim: &'a Simulation, steps: CalibrationSteps) -> Vec<&'a [Frame]> {
    sim.calibrations
        .iter()
        .map(|c| match steps {
            CalibrationSteps::Paper => &c.frames[..s.paper_calibration_frames().min(c.frames.len())],
            CalibrationSteps::All => &c.frames[..],
        })
        .collect()
}

/// Records the scenario's session with every calibration step ([`Scenario::with_all_calibration_steps`],
/// whatever optional phases `s` has), calibrates it with the paper's motion alone and with every
/// step, `adjust`s each profile (the error budget's replacements; `|_, _| {}` for none) and
/// tracks the same tracking frames with both.
pub fn run_both(s: &Scenario, hand: &HandSource, adjust: &dyn Fn(&Simulation, &mut Profile)) -> Result<StepsRun, String> {
    let recorded = s.clone().with_all_calibration_steps();
    let sim = simulate_with(&recorded, hand);
    let device = device_of(&sim)?;
    let take = |steps: CalibrationSteps| -> Result<Take, String> {
        let mut hands = Vec::new();
        let mut reports = Vec::new();
        for (hd, frames) in device.hands.iter().zip(calibration_take(&recorded, &sim, steps)) {
            let (p, r) = calibrate(hd, frames).map_err(|e| format!("hand {:?}, {} calibration: {e}", hd.name, steps))?;
            hands.push(p);
            reports.push(r);
        }
        let mut profile = Profile { hands };
        adjust(&sim, &mut profile);
        let result_jsonl = track_sim(&sim, &device, &profile, settings_for(&recorded))?;
        Ok(Take { steps, profile, reports, result_jsonl })
    };
    let takes = [take(CalibrationSteps::Paper)?, take(CalibrationSteps::All)?];
    let truth_jsonl = truth_jsonl(&sim);
    Ok(StepsRun { sim, device, truth_jsonl, takes })
}

/// The evaluator's summary of a result against a truth (both JSON Lines).
pub fn summarise(truth_jsonl: &[u8], result_jsonl: &[u8]) -> Summary {
    let (truth, _) = read_jsonl(&String::from_utf8_lossy(truth_jsonl));
    let (result, _) = read_jsonl(&String::from_utf8_lossy(result_jsonl));
    evaluate(&truth, &result, &EvalOptions::default()).summary()
}

/// One calibration over the seeds: each seed's summary and the pooled one (RMS = root of the
/// mean square over the seeds, as in the budget).
#[derive(Clone, Debug, PartialEq)]
pub struct StepsRow {
    pub steps: CalibrationSteps,
    pub per_seed: Vec<Summary>,
    pub summary: Summary,
}

/// The paper's calibration against every step on the same seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct StepsComparison {
    pub seeds: Vec<u64>,
    /// The paper's calibration, then every step.
    pub rows: [StepsRow; 2],
}

/// The columns of the comparison: (name, value of a summary), the budget's columns.
pub fn columns() -> &'static [Column] {
    &COLUMNS
}

/// The relative change `(after − before) / before` in percent (negative: better).
pub fn change_percent(before: f64, after: f64) -> f64 {
    100.0 * (after - before) / before
}

impl StepsComparison {
    pub fn paper(&self) -> &StepsRow {
        &self.rows[0]
    }

    pub fn all(&self) -> &StepsRow {
        &self.rows[1]
    }

    /// The pooled change of a column in percent ([`change_percent`] of the pooled RMS values).
    pub fn change(&self, column: fn(&Summary) -> f64) -> f64 {
        change_percent(column(&self.paper().summary), column(&self.all().summary))
    }

    /// The printed table: per column the pooled RMS with the paper's calibration and with every
    /// step and the change, then the same per seed.
    pub fn table(&self) -> String {
        let mut o = format!("{:<22}", "calibration");
        for (c, _) in columns() {
            let _ = write!(o, " {c:>16}");
        }
        o.push('\n');
        let line = |o: &mut String, label: &str, s: &Summary| {
            let _ = write!(o, "{label:<22}");
            for (_, f) in columns() {
                let _ = write!(o, " {:>16.3}", f(s));
            }
            o.push('\n');
        };
        line(&mut o, &format!("paper, seeds {}", seed_list(&self.seeds)), &self.paper().summary);
        line(&mut o, "all steps", &self.all().summary);
        let _ = write!(o, "{:<22}", "change");
        for (_, f) in columns() {
            let _ = write!(o, " {:>15.1}%", self.change(*f));
        }
        o.push('\n');
        for (k, seed) in self.seeds.iter().enumerate() {
            line(&mut o, &format!("  seed {seed} paper"), &self.paper().per_seed[k]);
            line(&mut o, &format!("  seed {seed} all steps"), &self.all().per_seed[k]);
        }
        o
    }

    /// The same as an HTML table.
    pub fn html(&self) -> String {
        let mut o = String::from("<table><tr><th>calibration</th>");
        for (c, _) in columns() {
            let _ = write!(o, "<th>{c} RMS</th>");
        }
        o.push_str("</tr>");
        let line = |o: &mut String, label: &str, s: &Summary, strong: bool| {
            let _ = write!(o, "<tr><td>{label}</td>");
            for (_, f) in columns() {
                if strong {
                    let _ = write!(o, "<td><b>{:.3}</b></td>", f(s));
                } else {
                    let _ = write!(o, "<td>{:.3}</td>", f(s));
                }
            }
            o.push_str("</tr>");
        };
        line(&mut o, &format!("the paper's calibration motion, pooled over seeds {}", seed_list(&self.seeds)), &self.paper().summary, true);
        line(&mut o, "every calibration step, pooled", &self.all().summary, true);
        o.push_str("<tr><td>change</td>");
        for (_, f) in columns() {
            let _ = write!(o, "<td>{:+.1} %</td>", self.change(*f));
        }
        o.push_str("</tr>");
        for (k, seed) in self.seeds.iter().enumerate() {
            line(&mut o, &format!("seed {seed}: paper"), &self.paper().per_seed[k], false);
            line(&mut o, &format!("seed {seed}: every step"), &self.all().per_seed[k], false);
        }
        o.push_str("</table>");
        o
    }

    /// As JSON: the seeds, per calibration the pooled and per-seed RMS of every column, and the
    /// pooled change in percent.
    pub fn json(&self) -> serde_json::Value {
        let num = |x: f64| if x.is_finite() { serde_json::json!(x) } else { serde_json::Value::Null };
        let figures = |s: &Summary| -> serde_json::Value { columns().iter().map(|(c, f)| (c.to_string(), num(f(s)))).collect::<serde_json::Map<_, _>>().into() };
        let row = |r: &StepsRow| serde_json::json!({ "calibration": r.steps.name(), "rms": figures(&r.summary), "per_seed": r.per_seed.iter().map(figures).collect::<Vec<_>>() });
        let change: serde_json::Map<_, _> = columns().iter().map(|(c, f)| (c.to_string(), num(self.change(*f)))).collect();
        serde_json::json!({ "seeds": self.seeds, "paper": row(self.paper()), "all": row(self.all()), "change_percent": change })
    }
}

fn seed_list(seeds: &[u64]) -> String {
    match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) if seeds.len() > 2 && seeds.windows(2).all(|w| w[1] == w[0] + 1) => format!("{a}–{b}"),
        _ => seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", "),
    }
}

/// Runs [`run_both`] on each seed (the scenario's seed replaced) and evaluates both takes.
pub fn compare_steps(s: &Scenario, hand: &HandSource, seeds: &[u64]) -> Result<StepsComparison, String> {
    let mut per = [Vec::new(), Vec::new()];
    for seed in seeds {
        let r = run_both(&Scenario { seed: *seed, ..s.clone() }, hand, &|_, _| {})?;
        for (k, t) in r.takes.iter().enumerate() {
            per[k].push(summarise(&r.truth_jsonl, &t.result_jsonl));
        }
    }
    let [paper, all] = per;
    Ok(StepsComparison {
        seeds: seeds.to_vec(),
        rows: [
            StepsRow { steps: CalibrationSteps::Paper, summary: pool(&paper), per_seed: paper },
            StepsRow { steps: CalibrationSteps::All, summary: pool(&all), per_seed: all },
        ],
    })
}

/// The error budget before (the paper's calibration) and after (every step) on the same
/// sessions: each row and seed is recorded once with every step ([`run_both`]) and both profiles
/// get the row's replacement. Returns (before, after).
pub fn error_budgets(s: &Scenario, hand: &HandSource, seeds: &[u64], rows: &[Replacement]) -> Result<(Vec<BudgetRow>, Vec<BudgetRow>), String> {
    let mut before = Vec::new();
    let mut after = Vec::new();
    for r in rows {
        let mut per = [Vec::new(), Vec::new()];
        for seed in seeds {
            let sc = r.scenario(&Scenario { seed: *seed, ..s.clone() });
            let run = run_both(&sc, hand, &|sim, p| r.adjust(sim, p))?;
            for (k, t) in run.takes.iter().enumerate() {
                per[k].push(summarise(&run.truth_jsonl, &t.result_jsonl));
            }
        }
        let [p, a] = per;
        before.push(BudgetRow { replacement: *r, summary: pool(&p), per_seed: p });
        after.push(BudgetRow { replacement: *r, summary: pool(&a), per_seed: a });
    }
    Ok((before, after))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_change_is_relative_to_the_paper_calibration() {
        assert!((change_percent(4.0, 1.0) + 75.0).abs() < 1e-12);
        assert!((change_percent(2.0, 3.0) - 50.0).abs() < 1e-12);
        assert_eq!(seed_list(&[101, 102, 103]), "101–103");
        assert_eq!(seed_list(&[1, 3]), "1, 3");
    }
}
