//! The whole evaluation in one call (`fingertrack eval suite`): simulate a session, calibrate and
//! track it, simulate the data glove on the same motion, evaluate both (and any further results
//! given, e.g. the peers of `fingertrack-bench`), run the error budget, draw the paper's figures,
//! and write the files and the report.

use crate::budget::{BudgetRow, Replacement, budget_html, budget_json, error_budget};
use crate::evaluate::{EvalOptions, evaluate};
use crate::figures::figures_section;
use crate::glove::{GloveModel, glove_results};
use crate::jsonl::read_jsonl;
use crate::pipeline::{HandSource, run};
use crate::report::{Comparison, Input, Report, Section, eval_json, write_report};
use crate::steps::{StepsComparison, UNSEEN_SEEDS, compare_steps, error_budgets};
use fingertrack_core::output::write_jsonl;
use fingertrack_sim::{HandKind, Scenario, write_files};
use std::path::{Path, PathBuf};

/// What the suite does.
#[derive(Clone, Debug)]
pub struct SuiteSettings {
    pub scenario: Scenario,
    /// Seeds of the error budget (the scenario's seed is used for everything else).
    pub budget_seeds: Vec<u64>,
    /// Budget rows (by default [`Replacement::rows_for`] the scenario's kind of hand; empty: no budget).
    pub budget_rows: Vec<Replacement>,
    pub glove: GloveModel,
    /// Further results against the same truth: (name, JSONL path).
    pub compare: Vec<(String, PathBuf)>,
    /// Seeds of the comparison of the paper's calibration motion against every calibration step
    /// ([`crate::steps`]; by default [`UNSEEN_SEEDS`]). Empty: no comparison, and the budget is
    /// run on the scenario as it is; otherwise the budget is run twice on sessions recorded with
    /// every step, before (the paper's calibration) and after (every step).
    pub steps_seeds: Vec<u64>,
}

impl SuiteSettings {
    /// The defaults for a scenario: budget seeds 1, 2, 3, the budget rows of its kind of hand, the
    /// CyberGlove-type glove, nothing to compare.
    pub fn new(scenario: Scenario) -> SuiteSettings {
        let budget_rows = Replacement::rows_for(scenario.hand);
        SuiteSettings { scenario, budget_seeds: vec![1, 2, 3], budget_rows, glove: GloveModel::cyberglove(), compare: Vec::new(), steps_seeds: UNSEEN_SEEDS.to_vec() }
    }
}

/// What the suite found.
#[derive(Clone, Debug)]
pub struct SuiteOutput {
    pub report: Report,
    /// The error budget: with the steps comparison, before (the paper's calibration).
    pub budget: Vec<BudgetRow>,
    /// With the steps comparison: the error budget after (every calibration step), on the same sessions.
    pub budget_after: Vec<BudgetRow>,
    /// The paper's calibration against every step ([`SuiteSettings::steps_seeds`]).
    pub steps: Option<StepsComparison>,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

fn read_input(path: &Path) -> Result<(Vec<crate::jsonl::FrameRecord>, Input), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let (frames, stats) = read_jsonl(&text);
    Ok((frames, Input { path: path.display().to_string(), stats }))
}

/// A scenario's hand in words, for titles and reports.
pub fn hand_description(kind: HandKind) -> String {
    match kind {
        HandKind::Model => "model-conforming hand (the paper's assumptions)".into(),
        HandKind::Realistic(r) if r == fingertrack_sim::Realism::FULL => {
            "realistic hand (published phalanx lengths, own DIP law, hinges tilted toward the middle finger, twisted thumb with unequal links)".into()
        }
        HandKind::Realistic(r) if r == fingertrack_sim::Realism::STRAPPED => {
            "realistic strapped hand (published phalanx lengths, own DIP law, hinges tilted toward the middle finger, twisted thumb with unequal links, each tip marker at its own offset and each finger with its own tip radius)".into()
        }
        HandKind::Realistic(r) => format!(
            "realistic hand (lengths {}, coupling {}, planes {}, thumb {})",
            on(r.lengths),
            on(r.coupling),
            on(r.planes),
            on(r.thumb)
        ),
    }
}

/// The scenario's calibration motion in words.
pub fn calibration_description(s: &Scenario) -> String {
    match s.calibration_steps() {
        Some(fingertrack_sim::CalibrationSteps::Paper) => "the paper's motion".into(),
        Some(fingertrack_sim::CalibrationSteps::All) => "every step".into(),
        None => format!(
            "the paper's motion, thumb bending {} s, DIP hold and curl {} s, contact {} s",
            s.calibration_thumb_bend_s, s.calibration_curl_s, s.calibration_contact_s
        ),
    }
}

fn on(b: bool) -> &'static str {
    if b { "realistic" } else { "model" }
}

/// Runs the suite and writes into `dir`: `sim/` (what `fingertrack simulate` writes), `profile.toml`,
/// `result.jsonl`, `glove.jsonl`, `eval.json`, `budget.json` (unless there is no budget; with the
/// steps comparison its rows are the budget before — the paper's calibration — and its `after`
/// the budget after, every step), `steps.json` (the steps comparison, [`StepsComparison::json`],
/// unless [`SuiteSettings::steps_seeds`] is empty) and the report (`index.html` and its `.svg` files). The hand source should be
/// [`crate::pipeline::scenario_hand_for`] (the scenario's kind of hand, as `fingertrack simulate`
/// draws it) for the budget's `hand_*` rows to change the hand.
pub fn run_suite(dir: &Path, settings: &SuiteSettings, hand: &HandSource) -> Result<SuiteOutput, String> {
    let io = |e: std::io::Error| format!("cannot write into {}: {e}", dir.display());
    std::fs::create_dir_all(dir).map_err(io)?;
    let s = &settings.scenario;
    let r = run(s, hand, &|_, _| {})?;
    let sim_dir = dir.join("sim");
    write_files(&r.sim, &sim_dir).map_err(io)?;
    let mut files = vec![sim_dir.clone()];
    let write = |name: &str, bytes: &[u8], files: &mut Vec<PathBuf>| -> Result<PathBuf, String> {
        let p = dir.join(name);
        std::fs::write(&p, bytes).map_err(io)?;
        files.push(p.clone());
        Ok(p)
    };
    write("profile.toml", r.profile.to_toml_string().as_bytes(), &mut files)?;
    let result_path = write("result.jsonl", &r.result_jsonl, &mut files)?;
    let mut glove_bytes = Vec::new();
    for f in glove_results(&r.sim, &settings.glove, s.seed) {
        write_jsonl(&mut glove_bytes, &f);
    }
    let glove_path = write("glove.jsonl", &glove_bytes, &mut files)?;
    let truth_path = sim_dir.join(fingertrack_sim::simulate::TRUTH_FILE);

    let (truth, truth_in) = read_input(&truth_path)?;
    let (result, result_in) = read_input(&result_path)?;
    let options = EvalOptions::default();
    let evaluation = evaluate(&truth, &result, &options);
    let mut compare = Vec::new();
    let mut inputs = vec![("data glove (simulated)".to_string(), glove_path)];
    inputs.extend(settings.compare.iter().cloned());
    for (name, path) in inputs {
        let (frames, input) = read_input(&path)?;
        compare.push(Comparison { name, evaluation: evaluate(&truth, &frames, &options), input });
    }

    let mut sections = Vec::new();
    let g = settings.glove;
    sections.push(Section {
        title: "The data glove".into(),
        html: format!(
            "<p>A forward-kinematic data glove simulated on the same motion: one angle sensor per joint (long fingers MCP flexion and abduction, PIP, DIP; thumb CMC ×2, roll, MCP, IP), each reading (1 + gain)·θ + bias + noise with bias SD {:.1}°, gain SD {:.0} %, noise SD {:.1}° (a calibrated CyberGlove-type glove: best per-subject calibration below 10° for most joints, Heinrich et al. 2024). Segment lengths: the true finger length split by adult mean proportions (Buryanov &amp; Kotiuk 2010). The glove is given the true hand pose and the true MCP/CMC positions: its errors come from its angles, its lengths and (on a realistic hand) its planar kinematic model only. See the comparison above.</p>",
            g.bias_sd_deg,
            100.0 * g.gain_sd,
            g.noise_sd_deg
        ),
        figures: Vec::new(),
    });
    let with_steps = !settings.steps_seeds.is_empty();
    let steps = if with_steps { Some(compare_steps(s, hand, &settings.steps_seeds)?) } else { None };
    if let Some(c) = &steps {
        sections.push(Section {
            title: "Beyond the paper: calibrated proportions, thumb, markers".into(),
            html: format!(
                "<p>The same hands and the same tracked frames calibrated two ways: with the paper's calibration motion alone (finger sprawl and thumb circling: Littler's φ proportions, the paper's coupling, equal thumb links, the device's nominal marker offset) and with every optional calibration step after it (thumb bending {} s: the thumb's links; DIP hold and curl {} s: each finger's phalanx proportions and coupling; contact {} s: marker offsets and tip radii). Each session is recorded once with every step; the paper's calibration is its first {} s (sprawl and circling, frame for frame the recording of the paper's motion alone), so the tracking take is the same for both. Seeds {:?}, none used while tuning a step. {} RMS pooled over the seeds; change = (every step − paper) / paper.</p>{}",
                fingertrack_sim::CalibrationSteps::THUMB_BEND_S,
                fingertrack_sim::CalibrationSteps::CURL_S,
                fingertrack_sim::CalibrationSteps::CONTACT_S,
                s.calibration_s,
                c.seeds,
                crate::svg::esc(&hand_description(s.hand)),
                c.html()
            ),
            figures: Vec::new(),
        });
    }
    let (budget, budget_after) = match (settings.budget_rows.is_empty(), with_steps) {
        (true, _) => (Vec::new(), Vec::new()),
        (false, false) => (error_budget(s, hand, &settings.budget_seeds, &settings.budget_rows)?, Vec::new()),
        (false, true) => error_budgets(s, hand, &settings.budget_seeds, &settings.budget_rows)?,
    };
    if !budget.is_empty() {
        let intro = format!(
            "<p>Each row reruns simulate → calibrate → track with one thing changed on the same seeds. {}</p>",
            match s.hand {
                HandKind::Model => "On model-conforming hands the hand follows every assumption, so the profile rows measure only the calibration's error in that quantity (run with a realistic hand for what the assumptions cost).",
                HandKind::Realistic(_) => "On this realistic hand the <code>hand_*</code> rows draw the same hand without one deviation from the model (where core's model cannot take the truth, the hand is made to follow the model for that one feature), so their difference is what that model assumption costs; the profile rows put the truth into the calibrated profile where core can hold it exactly.",
            }
        );
        let html = if budget_after.is_empty() {
            format!("{intro}{}", budget_html(&budget, &settings.budget_seeds))
        } else {
            format!(
                "{intro}<p>Every session is recorded with every calibration step; the two budgets track the same frames.</p><h3>Before: the paper's calibration motion</h3>{}<h3>After: every calibration step</h3>{}",
                budget_html(&budget, &settings.budget_seeds),
                budget_html(&budget_after, &settings.budget_seeds)
            )
        };
        sections.push(Section { title: "Error budget".into(), html, figures: Vec::new() });
    }
    sections.push(figures_section(s, hand)?);

    let report = Report {
        title: format!(
            "fingertrack evaluation: {}, seed {}, {} Hz, {} s of the {} routine, {} slot(s), marker noise {} mm, calibration: {}",
            hand_description(s.hand),
            s.seed,
            s.rate_hz,
            s.tracking_s,
            s.routine,
            s.slots.len(),
            s.marker_noise_mm,
            calibration_description(s)
        ),
        truth: truth_in,
        result: result_in,
        evaluation,
        compare,
        sections,
    };
    let mut json = eval_json(&report.truth, &report.result, &report.evaluation, &report.compare);
    if let Some(o) = json.as_object_mut() {
        let realism = match s.hand {
            HandKind::Model => serde_json::Value::Null,
            HandKind::Realistic(r) => serde_json::json!({ "lengths": r.lengths, "coupling": r.coupling, "planes": r.planes, "thumb": r.thumb, "markers": r.markers }),
        };
        o.insert("simulated_hand".into(), serde_json::json!({ "kind": s.hand.name(), "realism": realism, "description": hand_description(s.hand) }));
    }
    let mut text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
    text.push('\n');
    write("eval.json", text.as_bytes(), &mut files)?;
    if let Some(c) = &steps {
        let mut text = serde_json::to_string_pretty(&c.json()).map_err(|e| e.to_string())?;
        text.push('\n');
        write("steps.json", text.as_bytes(), &mut files)?;
    }
    if !budget.is_empty() {
        let mut json = budget_json(&budget, &settings.budget_seeds);
        if let (false, Some(o)) = (budget_after.is_empty(), json.as_object_mut()) {
            o.insert("calibration".into(), serde_json::json!("paper"));
            o.insert("after".into(), budget_json(&budget_after, &settings.budget_seeds));
            if let Some(a) = o.get_mut("after").and_then(|a| a.as_object_mut()) {
                a.insert("calibration".into(), serde_json::json!("all"));
            }
        }
        let mut text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
        text.push('\n');
        write("budget.json", text.as_bytes(), &mut files)?;
    }
    files.extend(write_report(dir, &report).map_err(io)?);
    Ok(SuiteOutput { report, budget, budget_after, steps, files })
}
