//! The subcommand `eval`: judge a result file against a truth file (`fingertrack eval --truth
//! TRUTH.jsonl --result RESULT.jsonl`), draw the paper's figures (`eval figures`), or run the
//! whole evaluation on a simulated session (`eval suite`). The work is done by `fingertrack-eval`;
//! the evaluator reads only the two JSONL files.

use crate::{CliError, Result, err};
use clap::{Args, Subcommand};
use fingertrack_eval::budget::budget_table;
use fingertrack_eval::evaluate::{EvalOptions, evaluate};
use fingertrack_eval::jsonl::{FrameRecord, read_jsonl};
use fingertrack_eval::pipeline::{model_hand_for, scenario_hand_for};
use fingertrack_eval::report::{Comparison, Input, Report, comparison_table, eval_json, table, write_report};
use fingertrack_eval::suite::{SuiteSettings, hand_description, run_suite};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub command: Option<EvalCommand>,
    /// Ground truth (JSON Lines, docs/output.md), e.g. the truth.jsonl of `fingertrack simulate`.
    #[arg(long, required = true)]
    pub truth: Option<PathBuf>,
    /// Tracking result to judge (JSON Lines), e.g. from `fingertrack track --output result.jsonl`.
    #[arg(long, required = true)]
    pub result: Option<PathBuf>,
    /// Write an HTML report (index.html and its SVG plots) into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Also write the figures as JSON into this file (with --report they are written to
    /// eval.json in its directory anyway). Without either, nothing is written: the table goes to
    /// stdout.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Another result against the same truth, shown beside (repeatable), e.g. glove=glove.jsonl.
    #[arg(long, value_name = "NAME=FILE")]
    pub compare: Vec<String>,
    /// A result tip closer to another finger's true tip than to its own by more than this (mm) is an identification error.
    #[arg(long, default_value_t = 5.0)]
    pub id_margin_mm: f64,
}

#[derive(Subcommand, Debug)]
pub enum EvalCommand {
    /// Draw the paper's Figures 3, 5 and 6 (SVG, with an index.html) from fingertrack's own code.
    Figures {
        /// Directory to write into (the SVG figures and index.html).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Seed of the simulated calibration of Figure 6.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Simulate, calibrate, track, simulate a data glove, evaluate, run the error budget, draw the figures, write the report.
    Suite(SuiteArgs),
    /// Track every recorded take of a directory (the Leap Motion takes) under one marker per
    /// slot, three slots of two and passive markers, with the profile made from each take's
    /// skeleton; print the table and write it to DIR/real-motion.md.
    RealMotion {
        /// Directory of takes (*.jsonl, docs/simulate.md).
        #[arg(long, value_name = "DIR", default_value = "testdata/leap-motion")]
        data: PathBuf,
        /// Directory to write real-motion.md into (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Directory to write into (sim/, profile.toml, result.jsonl, glove.jsonl, eval.json, index.html, *.svg).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Random seed of the main simulated session (the same seed gives the same session).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frame rate of the simulated tracking system (Hz).
    #[arg(long, value_name = "HZ", default_value_t = 60.0)]
    pub rate: f64,
    /// Seconds of tracked motion.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// What the tracked hand does, as in `simulate --routine` (free, pinch, fist, crossing, mixed, point, grasp, flick).
    #[arg(long, default_value = "free")]
    pub routine: String,
    /// Time-slot schedule as in `simulate --slots` (default one marker per slot; "passive").
    #[arg(long)]
    pub slots: Option<String>,
    /// Marker noise per axis (mm).
    #[arg(long, default_value_t = 0.25)]
    pub noise: f64,
    /// The simulated hand: "realistic" (published lengths, own DIP law, tilted hinges, twisted
    /// thumb; the budget then measures what each model assumption costs), "realistic-strapped"
    /// (realistic, and each tip marker at its own offset, each finger with its own tip radius) or
    /// "model" (the paper's assumptions exactly).
    #[arg(long, default_value = "realistic", value_name = "model|realistic|realistic-strapped")]
    pub hand: String,
    /// The calibration of the main run (result.jsonl, profile.toml): "paper" (the paper's
    /// calibration motion) or "all" (every calibration step after it).
    #[arg(long, default_value = "paper", value_name = "paper|all")]
    pub calibration: String,
    /// Seeds of the comparison of the paper's calibration motion against every calibration step
    /// (same hands, same tracked frames; none used while tuning a step), comma-separated.
    #[arg(long, default_value = "101,102,103,104,105,106")]
    pub steps_seeds: String,
    /// Skip that comparison (the budget is then run once, on the session as --calibration records it).
    #[arg(long)]
    pub no_steps: bool,
    /// Seeds of the error budget, comma-separated.
    #[arg(long, default_value = "1,2,3")]
    pub budget_seeds: String,
    /// Skip the error budget.
    #[arg(long)]
    pub no_budget: bool,
    /// Further results against the suite's truth (repeatable), e.g. k=peers/k.jsonl.
    #[arg(long, value_name = "NAME=FILE")]
    pub compare: Vec<String>,
}

pub fn run(a: &EvalArgs) -> Result<()> {
    match &a.command {
        Some(EvalCommand::Figures { out, seed }) => figures(out, *seed),
        Some(EvalCommand::Suite(s)) => suite(s),
        Some(EvalCommand::RealMotion { data, out }) => real_motion(data, out),
        None => eval(a),
    }
}

fn parse_compare(specs: &[String]) -> Result<Vec<(String, PathBuf)>> {
    specs
        .iter()
        .map(|s| match s.split_once('=') {
            Some((name, path)) if !name.is_empty() && !path.is_empty() => Ok((name.to_string(), PathBuf::from(path))),
            _ => err(format!("--compare {s:?}: expected NAME=FILE")),
        })
        .collect()
}

fn read(path: &Path, what: &str) -> Result<(Vec<FrameRecord>, Input)> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError(format!("cannot read {what} {}: {e}", path.display())))?;
    let (frames, stats) = read_jsonl(&text);
    if stats.rejected > 0 || stats.duplicates > 0 {
        eprintln!("{}: {} of {} lines rejected, {} duplicate frames", path.display(), stats.rejected, stats.lines, stats.duplicates);
        for m in &stats.messages {
            eprintln!("  {m}");
        }
    }
    if frames.is_empty() {
        return err(format!("{what} {}: no usable frames", path.display()));
    }
    Ok((frames, Input { path: path.display().to_string(), stats }))
}

fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    let mut text = serde_json::to_string_pretty(v).map_err(|e| CliError(e.to_string()))?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| CliError(format!("cannot write {}: {e}", path.display())))
}

fn eval(a: &EvalArgs) -> Result<()> {
    let (Some(truth_path), Some(result_path)) = (&a.truth, &a.result) else {
        return err("eval needs --truth and --result");
    };
    if !(a.id_margin_mm.is_finite() && a.id_margin_mm >= 0.0) {
        return err("--id-margin-mm must be a non-negative number");
    }
    let compare_specs = parse_compare(&a.compare)?;
    let (truth, truth_in) = read(truth_path, "truth")?;
    let (result, result_in) = read(result_path, "result")?;
    let options = EvalOptions { id_margin_mm: a.id_margin_mm };
    let evaluation = evaluate(&truth, &result, &options);
    let mut compare = Vec::new();
    for (name, path) in compare_specs {
        let (frames, input) = read(&path, "compared result")?;
        compare.push(Comparison { name, evaluation: evaluate(&truth, &frames, &options), input });
    }
    print!("{}", table(&evaluation));
    if !compare.is_empty() {
        print!("{}", comparison_table("result", &evaluation, &compare));
    }
    let out = a.out.clone().or_else(|| a.report.as_ref().map(|d| d.join("eval.json")));
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir).map_err(|e| CliError(format!("cannot create {}: {e}", dir.display())))?;
    }
    if let Some(out) = &out {
        write_json(out, &eval_json(&truth_in, &result_in, &evaluation, &compare))?;
        eprintln!("figures written to {}", out.display());
    }
    if let Some(dir) = &a.report {
        let report = Report { title: format!("fingertrack evaluation of {}", result_path.display()), truth: truth_in, result: result_in, evaluation, compare, sections: Vec::new() };
        write_report(dir, &report).map_err(|e| CliError(format!("cannot write the report into {}: {e}", dir.display())))?;
        eprintln!("report written to {}", dir.join("index.html").display());
    }
    Ok(())
}

fn figures(out: &Path, seed: u64) -> Result<()> {
    let s = fingertrack_sim::Scenario { seed, tracking_s: 0.1, ..fingertrack_sim::Scenario::default() };
    let section = fingertrack_eval::figures::figures_section(&s, &model_hand_for).map_err(CliError)?;
    std::fs::create_dir_all(out).map_err(|e| CliError(format!("cannot create {}: {e}", out.display())))?;
    let mut html = String::from("<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>The paper's figures</title></head><body>");
    html.push_str(&format!("<h1>{}</h1>{}", section.title, section.html));
    for f in &section.figures {
        std::fs::write(out.join(&f.file), &f.svg).map_err(|e| CliError(format!("cannot write {}: {e}", f.file)))?;
        html.push_str(&format!("<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>", f.file, f.file, fingertrack_eval::svg::esc(&f.caption)));
    }
    html.push_str("</body></html>\n");
    std::fs::write(out.join("index.html"), html)?;
    eprintln!("{} figures written to {}", section.figures.len(), out.display());
    Ok(())
}

fn real_motion(data: &Path, out: &Path) -> Result<()> {
    use fingertrack_eval::real_motion::{run_all, schedules, table, takes_in};
    let takes = takes_in(data).map_err(CliError)?;
    let progress = Progress::new("real-motion runs", takes.len() * schedules().len());
    let rows = run_all(data, &mut |_| progress.step()).map_err(CliError)?;
    progress.finish();
    let sims = Progress::new("realistic simulations", fingertrack_eval::real_motion::SIM_ROUTINES.len() * schedules().len());
    let sim_rows = fingertrack_eval::real_motion::run_sims(fingertrack_eval::real_motion::SIM_SEED, &mut || sims.step()).map_err(CliError)?;
    sims.finish();
    let text = format!(
        "# Real motion (Leap Motion takes)\n\nEvery take of {} tracked with the default tracker; the profile of each take is made from its skeleton's own bone lengths and joint positions (no calibration).\n\n{}\n# Realistic simulations at speed 2 with dropouts\n\nRealistic hands (seed {}), fast fists and flicks (`fingertrack simulate --hand realistic --routine fist|flick --speed 2 --duration 6`), calibrated by the paper's motion; each as recorded and with a dropout of the whole stream of 20, 40 and 80 ms during its fastest long-finger motion. The comparison RMS is the same session with no dropout.\n\n{}",
        data.display(),
        table(&rows),
        fingertrack_eval::real_motion::SIM_SEED,
        table(&sim_rows)
    );
    std::fs::create_dir_all(out).map_err(|e| CliError(format!("cannot create {}: {e}", out.display())))?;
    let path = out.join("real-motion.md");
    std::fs::write(&path, &text).map_err(|e| CliError(format!("cannot write {}: {e}", path.display())))?;
    println!("{text}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn parse_seeds(flag: &str, text: &str) -> Result<Vec<u64>> {
    text.split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| x.trim().parse::<u64>().map_err(|_| CliError(format!("{flag} {text:?}: expected numbers separated by commas"))))
        .collect()
}

fn suite(a: &SuiteArgs) -> Result<()> {
    if !(a.rate.is_finite() && (10.0..=1000.0).contains(&a.rate)) {
        return err("--rate must be between 10 and 1000 Hz");
    }
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 3600.0) {
        return err("--duration must be between 0 and 3600 s");
    }
    if !(a.noise.is_finite() && (0.0..10.0).contains(&a.noise)) {
        return err("--noise must be between 0 and 10 mm");
    }
    let Some(hand) = fingertrack_sim::HandKind::from_name(&a.hand) else {
        return err(format!("--hand {:?}: expected \"model\" or \"realistic\" (or \"realistic-strapped\")", a.hand));
    };
    let Some(routine) = fingertrack_sim::Routine::from_name(&a.routine) else {
        return err(format!("--routine {:?}: expected one of {}", a.routine, fingertrack_sim::Routine::ALL.map(|r| r.name()).join(", ")));
    };
    let Some(steps) = fingertrack_sim::CalibrationSteps::from_name(&a.calibration) else {
        return err(format!("--calibration {:?}: expected \"paper\" or \"all\"", a.calibration));
    };
    let mut s = fingertrack_sim::Scenario { seed: a.seed, rate_hz: a.rate, tracking_s: a.duration, marker_noise_mm: a.noise, hand, routine, ..Default::default() }
        .with_calibration_steps(steps);
    if let Some(slots) = &a.slots {
        s.slots = crate::run::parse_slots(slots)?;
    }
    let mut settings = SuiteSettings::new(s);
    settings.compare = parse_compare(&a.compare)?;
    settings.budget_seeds = parse_seeds("--budget-seeds", &a.budget_seeds)?;
    settings.steps_seeds = if a.no_steps { Vec::new() } else { parse_seeds("--steps-seeds", &a.steps_seeds)? };
    if !a.no_steps && settings.steps_seeds.is_empty() {
        return err("--steps-seeds: at least one seed (or --no-steps)");
    }
    if a.no_budget {
        settings.budget_rows.clear();
    } else if settings.budget_seeds.is_empty() {
        return err("--budget-seeds: at least one seed");
    }
    // Every session the suite runs draws its hand once: that is the progress to show.
    let baseline = usize::from(!settings.budget_rows.is_empty());
    let expected = 1 + settings.steps_seeds.len() + (settings.budget_rows.len() + baseline) * settings.budget_seeds.len();
    let progress = std::rc::Rc::new(Progress::new("eval suite", expected));
    let counter = progress.clone();
    let counting_hand = move |s: &fingertrack_sim::Scenario| {
        counter.step();
        scenario_hand_for(s)
    };
    let out = run_suite(&a.out, &settings, &counting_hand);
    progress.finish();
    let out = out.map_err(CliError)?;
    let r = &out.report;
    println!("simulated hand: {}", hand_description(hand));
    print!("{}", table(&r.evaluation));
    print!("{}", comparison_table("fingertrack", &r.evaluation, &r.compare));
    if let Some(c) = &out.steps {
        println!("the paper's calibration motion against every calibration step (same hands, same tracked frames; RMS pooled over seeds {:?}, change in %):", c.seeds);
        print!("{}", c.table());
    }
    if !out.budget.is_empty() {
        let (before, after) = if out.budget_after.is_empty() { ("", "") } else { (", before: the paper's calibration", "after: every calibration step") };
        println!("error budget{before} (RMS; in brackets baseline − row, what the assumption costs, mean ± SD over seeds {:?}):", settings.budget_seeds);
        print!("{}", budget_table(&out.budget));
        if !out.budget_after.is_empty() {
            println!("error budget, {after}, on the same sessions:");
            print!("{}", budget_table(&out.budget_after));
        }
    }
    eprintln!("report written to {}", a.out.join("index.html").display());
    Ok(())
}

/// A progress line on stderr for long work: rewritten in place on a terminal, one line every few
/// steps otherwise (a log keeps a record without thousands of lines).
struct Progress {
    what: &'static str,
    expected: usize,
    done: std::cell::Cell<usize>,
    start: std::time::Instant,
    terminal: bool,
}

impl Progress {
    fn new(what: &'static str, expected: usize) -> Progress {
        use std::io::IsTerminal;
        let p = Progress { what, expected: expected.max(1), done: std::cell::Cell::new(0), start: std::time::Instant::now(), terminal: std::io::stderr().is_terminal() };
        eprintln!("{what}: about {} simulated sessions (simulate, calibrate, track each); this takes a few minutes", p.expected);
        p
    }

    fn step(&self) {
        let done = self.done.get() + 1;
        self.done.set(done);
        let line = format!("{}: session {done} of about {} ({:.0} s)", self.what, self.expected, self.start.elapsed().as_secs_f64());
        if self.terminal {
            eprint!("\r{line}   ");
        } else if done == 1 || done.is_multiple_of(5) {
            eprintln!("{line}");
        }
    }

    fn finish(&self) {
        if self.terminal {
            eprintln!();
        }
        eprintln!("{}: {} sessions in {:.0} s", self.what, self.done.get(), self.start.elapsed().as_secs_f64());
    }
}
