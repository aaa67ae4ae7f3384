//! The calibration steps measured on motions written blind: a calibration session written from
//! docs/calibration.md alone, by someone who did not read the calibration code or the
//! simulator's own calibration motions ([`session`]), recorded as DTrack frames ([`record`]) on
//! the simulator's realistic hands, and a variability matrix over how a person does it
//! ([`cells`]). Each case is calibrated through the public library API twice — with the
//! required motion only (the session's frames up to the end of the thumb circling) and with every
//! step — and both profiles track the same tracked recording against its truth.
//!
//! `cargo run --release -p fingertrack-eval --example blind_steps -- --out DIR` writes the table
//! (docs/calibration.md, "Measured on blind motions").

pub mod record;
pub mod session;

use crate::pipeline::{device_of, scenario_hand_for, settings_for, track_sim, truth_jsonl};
use crate::steps::summarise;
use fingertrack_core::Side;
use fingertrack_core::calibrate::{StepState, calibrate};
use fingertrack_core::profile::Profile;
use fingertrack_sim::{HandKind, Realism, Rng, Scenario, simulate_hand};
use serde_json::{Value, json};
use session::{Manner, Session, Step};
use std::fmt::Write as _;

/// One cell of the variability matrix: a way of doing the session.
#[derive(Clone, Debug)]
pub struct Cell {
    pub name: &'static str,
    pub description: &'static str,
    pub manner: Manner,
}

/// The variability matrix: the page followed to the letter, then one departure per cell.
pub fn cells() -> Vec<Cell> {
    let d = Manner::default;
    vec![
        Cell { name: "as-written", description: "every step as the page says, in its order, short transitions", manner: d() },
        Cell { name: "spread-relaxed", description: "the spread relaxes after the sprawl", manner: Manner { spread_relaxed: true, ..d() } },
        Cell { name: "others-relaxed", description: "fingers not held rest at PIP 12–30° during the tip hold", manner: Manner { others_relaxed: true, ..d() } },
        Cell { name: "rests", description: "rests of 0.5–3 s between steps", manner: Manner { rests_s: Some((0.5, 3.0)), ..d() } },
        Cell { name: "repeated", description: "the tip hold done twice", manner: Manner { repeat: Some(Step::TipHold), rests_s: Some((0.5, 1.0)), ..d() } },
        Cell {
            name: "reordered",
            description: "optional steps as press, pinch, tip hold, curl, thumb bending",
            manner: Manner { order: vec![Step::TipPress, Step::Pinch, Step::TipHold, Step::Curl, Step::ThumbBending], ..d() },
        },
        Cell { name: "room-moves", description: "the hand travels 15–40 cm and turns by up to 40° between steps", manner: Manner { room_moves: true, ..d() } },
        Cell { name: "fast", description: "every step 1.5× faster", manner: Manner { pace: 1.5, ..d() } },
        Cell { name: "slow", description: "every step 1.5× slower", manner: Manner { pace: 1.0 / 1.5, ..d() } },
    ]
}

/// One session of the matrix: a cell, a seed, a hand side, six slots or passive markers.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    pub cell: &'static str,
    pub seed: u64,
    pub side: Side,
    pub passive: bool,
}

/// The default cases: every cell on each seed, the first seed a right hand with six slots, the
/// second a left hand with passive markers (and so on alternating); `full` runs every seed with
/// both hands and both schedules.
pub fn cases(cells: &[Cell], seeds: &[u64], full: bool) -> Vec<Case> {
    let mut out = Vec::new();
    for c in cells {
        for (i, &seed) in seeds.iter().enumerate() {
            if full {
                for side in [Side::Right, Side::Left] {
                    for passive in [false, true] {
                        out.push(Case { cell: c.name, seed, side, passive });
                    }
                }
            } else {
                let (side, passive) = if i % 2 == 0 { (Side::Right, false) } else { (Side::Left, true) };
                out.push(Case { cell: c.name, seed, side, passive });
            }
        }
    }
    out
}

/// Settings of the whole run.
#[derive(Clone, Debug)]
pub struct Options {
    pub rate_hz: f64,
    pub tracking_s: f64,
    /// Skip the tracking (only record and calibrate).
    pub calibrate_only: bool,
    /// Write each case's files here (a directory per case: `device.toml`, `calibration.dtrack`
    /// with every step, `calibration-required.dtrack`, `tracking.dtrack`, `truth.jsonl`), to
    /// repeat any case with `fingertrack calibrate` / `track` / `eval`.
    pub recordings: Option<std::path::PathBuf>,
}

impl Default for Options {
    fn default() -> Self {
        Options { rate_hz: 60.0, tracking_s: 10.0, calibrate_only: false, recordings: None }
    }
}

/// What became of one case.
#[derive(Clone, Debug)]
pub struct CaseResult {
    pub case: Case,
    pub session_s: f64,
    pub required_s: f64,
    /// Per step of the calibration with every step: its name and state as calibrate reports it.
    pub steps: Vec<(String, StepState)>,
    /// Required motion only: the profile, or calibrate's error.
    pub required: Result<(), String>,
    /// Every step.
    pub all: Result<(), String>,
    /// Joint RMS (mm) of the long fingers (PIP, DIP, tip) and of the thumb (MCP, IP, tip):
    /// [required only, every step].
    pub long_mm: [Option<f64>; 2],
    pub thumb_mm: [Option<f64>; 2],
}

impl CaseResult {
    pub fn step_done(&self, name: &str) -> bool {
        self.steps.iter().any(|(n, s)| n == name && *s == StepState::Done)
    }

    pub fn ratio(v: [Option<f64>; 2]) -> Option<f64> {
        Some(v[1]? / v[0]?)
    }
}

fn scenario(case: &Case, o: &Options) -> Scenario {
    let s = Scenario {
        seed: case.seed,
        rate_hz: o.rate_hz,
        side: case.side,
        calibration_s: 1.0,
        tracking_s: o.tracking_s,
        hand: HandKind::Realistic(Realism::STRAPPED),
        ..Scenario::default()
    };
    if case.passive { s.passive() } else { s }
}

/// Records, calibrates (required only and every step) and, unless `calibrate_only`, tracks one
/// case. An `Err` is a failure of the harness itself (a device file it cannot read); a failed
/// calibration is part of the result.
pub fn run_case(case: &Case, manner: &Manner, o: &Options) -> Result<CaseResult, String> {
    let s = scenario(case, o);
    let hand = scenario_hand_for(&s);
    // The page's durations for the tip hold and the curl depend on the device's time slots.
    let manner = &Manner { six_slots: !case.passive, ..manner.clone() };
    let session = Session::new(&hand, manner, &mut Rng::stream(case.seed, 7001));
    let rec = record::record(&session, &s, &mut Rng::stream(case.seed, 7002));
    let sim = simulate_hand(&Scenario { tracking_s: if o.calibrate_only { 0.1 } else { o.tracking_s }, ..s.clone() }, hand);
    let device = device_of(&sim)?;
    let hd = &device.hands[0];
    if let Some(dir) = &o.recordings {
        write_case(&dir.join(case_slug(case)), &sim, &rec).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let required = calibrate(hd, &rec.frames[..rec.required_frames]);
    let all = calibrate(hd, &rec.frames);
    let steps = match &all {
        Ok((_, report)) => report.steps.iter().map(|st| (st.step.to_string(), st.state.clone())).collect(),
        Err(_) => Vec::new(),
    };
    let mut long_mm = [None, None];
    let mut thumb_mm = [None, None];
    if !o.calibrate_only {
        let truth = truth_jsonl(&sim);
        for (k, r) in [&required, &all].into_iter().enumerate() {
            if let Ok((p, _)) = r {
                let profile = Profile { hands: vec![p.clone()] };
                let result = track_sim(&sim, &device, &profile, settings_for(&s))?;
                let sum = summarise(&truth, &result);
                long_mm[k] = sum.long.map(|x| x.rms);
                thumb_mm[k] = sum.thumb.map(|x| x.rms);
            }
        }
    }
    Ok(CaseResult {
        case: case.clone(),
        session_s: session.total_s(),
        required_s: rec.required_frames as f64 / o.rate_hz,
        steps,
        required: required.map(|_| ()).map_err(|e| e.to_string()),
        all: all.map(|_| ()).map_err(|e| e.to_string()),
        long_mm,
        thumb_mm,
    })
}

/// Bounds of the requirement: every step done in at least this fraction of sessions.
pub const MIN_DONE_FRACTION: f64 = 0.95;
/// With every step, long-finger joint RMS at most this times the required-only one.
pub const MAX_LONG_RATIO: f64 = 0.6;
/// With every step, thumb joint RMS at most this times the required-only one.
pub const MAX_THUMB_RATIO: f64 = 0.5;

/// Where the results miss the requirement (empty: met).
pub fn requirement_failures(results: &[CaseResult]) -> Vec<String> {
    let mut out = Vec::new();
    let n = results.len() as f64;
    for st in Step::ALL {
        let done = results.iter().filter(|r| r.step_done(st.name())).count();
        if (done as f64) < MIN_DONE_FRACTION * n {
            out.push(format!("{} done in {done} of {} sessions (need ≥ {:.0} %)", st.name(), results.len(), 100.0 * MIN_DONE_FRACTION));
        }
    }
    for r in results {
        let id = case_id(&r.case);
        if let Err(e) = &r.all {
            out.push(format!("{id}: no profile with every step: {e}"));
        }
        if let Err(e) = &r.required {
            out.push(format!("{id}: no profile from the required motion: {e}"));
        }
        match (CaseResult::ratio(r.long_mm), CaseResult::ratio(r.thumb_mm)) {
            (Some(l), Some(t)) => {
                if l > MAX_LONG_RATIO {
                    out.push(format!("{id}: long fingers {l:.2}× of required-only (need ≤ {MAX_LONG_RATIO})"));
                }
                if t > MAX_THUMB_RATIO {
                    out.push(format!("{id}: thumb {t:.2}× of required-only (need ≤ {MAX_THUMB_RATIO})"));
                }
            }
            _ => out.push(format!("{id}: no error ratio (a calibration failed or the tracking was not run)")),
        }
    }
    out
}

/// A case's directory name.
pub fn case_slug(c: &Case) -> String {
    format!("{}-{}-{}-{}", c.cell, c.seed, side_name(c.side), if c.passive { "passive" } else { "six" })
}

fn write_case(dir: &std::path::Path, sim: &fingertrack_sim::Simulation, rec: &record::Recording) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let frames = |f: &[fingertrack_dtrack::Frame]| {
        let mut buf = Vec::new();
        for x in f {
            fingertrack_dtrack::write_frame(&mut buf, x);
        }
        buf
    };
    std::fs::write(dir.join("device.toml"), &sim.device_toml)?;
    std::fs::write(dir.join("calibration.dtrack"), frames(&rec.frames))?;
    std::fs::write(dir.join("calibration-required.dtrack"), frames(&rec.frames[..rec.required_frames]))?;
    std::fs::write(dir.join("tracking.dtrack"), frames(&sim.tracking))?;
    std::fs::write(dir.join("truth.jsonl"), truth_jsonl(sim))
}

pub fn case_id(c: &Case) -> String {
    format!("{} seed {} {} {}", c.cell, c.seed, side_name(c.side), if c.passive { "passive" } else { "six slots" })
}

fn side_name(s: Side) -> &'static str {
    match s {
        Side::Right => "right",
        _ => "left",
    }
}

/// A step state as one table cell.
pub fn state_cell(s: &StepState) -> String {
    match s {
        StepState::Done => "✓".into(),
        StepState::Missing => "–".into(),
        StepState::InProgress(f) => format!("… {:.0} %", 100.0 * f),
        StepState::Rejected(_) => "✗".into(),
    }
}

fn mm(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.2}"))
}

fn ratio(v: [Option<f64>; 2]) -> String {
    CaseResult::ratio(v).map_or("–".into(), |x| format!("{x:.2}"))
}

/// The markdown table of the results: one row per case, then how often each step was done, the
/// reasons calibrate gave, and the requirement's verdict.
pub fn markdown(results: &[CaseResult], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Command: `{command}`\n");
    let short = ["sprawl", "circling", "bending", "tip hold", "curl", "press", "pinch"];
    let _ = writeln!(s, "| case | session s | {} | profile req/all | long mm req → all (×) | thumb mm req → all (×) |", short.join(" | "));
    let _ = writeln!(s, "|---|---|{}---|---|---|", "---|".repeat(7));
    for r in results {
        let states: Vec<String> = Step::ALL
            .iter()
            .map(|st| r.steps.iter().find(|(n, _)| n == st.name()).map_or("–".into(), |(_, x)| state_cell(x)))
            .collect();
        let prof = |x: &Result<(), String>| if x.is_ok() { "yes" } else { "**no**" };
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {}/{} | {} → {} ({}) | {} → {} ({}) |",
            case_id(&r.case),
            r.session_s,
            states.join(" | "),
            prof(&r.required),
            prof(&r.all),
            mm(r.long_mm[0]),
            mm(r.long_mm[1]),
            ratio(r.long_mm),
            mm(r.thumb_mm[0]),
            mm(r.thumb_mm[1]),
            ratio(r.thumb_mm),
        );
    }
    let _ = writeln!(s, "\n(✓ done, … in progress, ✗ rejected, – missing)\n");
    let _ = writeln!(s, "Steps done: {}", Step::ALL.iter().map(|st| format!("{} {}/{}", st.name(), results.iter().filter(|r| r.step_done(st.name())).count(), results.len())).collect::<Vec<_>>().join(", "));
    let _ = writeln!(s, "\nWhat calibrate said (every step):\n");
    let mut reasons: Vec<(String, usize)> = Vec::new();
    for r in results {
        let mut msgs: Vec<String> = r.steps.iter().filter_map(|(n, st)| if let StepState::Rejected(m) = st { Some(format!("{n} rejected: {m}")) } else { None }).collect();
        for (n, st) in &r.steps {
            if let StepState::InProgress(f) = st {
                msgs.push(format!("{n} in progress ({:.0} %)", 100.0 * f));
            }
        }
        if let Err(e) = &r.all {
            msgs.push(format!("no profile: {e}"));
        }
        for m in msgs {
            match reasons.iter_mut().find(|(x, _)| *x == m) {
                Some(e) => e.1 += 1,
                None => reasons.push((m, 1)),
            }
        }
    }
    for (m, n) in &reasons {
        let _ = writeln!(s, "- ({n}×) {m}");
    }
    let fails = requirement_failures(results);
    let _ = writeln!(s, "\nRequirement (every step done in ≥ 95 % of sessions, a profile in every session, long ≤ 0.6×, thumb ≤ 0.5× in every case): {}", if fails.is_empty() { "met".to_string() } else { format!("**not met** ({} findings)", fails.len()) });
    s
}

/// The results as JSON.
pub fn json(results: &[CaseResult], command: &str) -> Value {
    let rows: Vec<Value> = results
        .iter()
        .map(|r| {
            json!({
                "cell": r.case.cell,
                "seed": r.case.seed,
                "side": side_name(r.case.side),
                "slots": if r.case.passive { "passive" } else { "six" },
                "session_s": r.session_s,
                "required_s": r.required_s,
                "steps": r.steps.iter().map(|(n, st)| json!({"step": n, "state": match st {
                    StepState::Done => json!("done"),
                    StepState::Missing => json!("missing"),
                    StepState::InProgress(f) => json!({"in_progress": f}),
                    StepState::Rejected(m) => json!({"rejected": m}),
                }})).collect::<Vec<_>>(),
                "profile_required": r.required.as_ref().err().map_or(json!(true), |e| json!({"error": e})),
                "profile_all": r.all.as_ref().err().map_or(json!(true), |e| json!({"error": e})),
                "long_rms_mm": {"required": r.long_mm[0], "all": r.long_mm[1], "ratio": CaseResult::ratio(r.long_mm)},
                "thumb_rms_mm": {"required": r.thumb_mm[0], "all": r.thumb_mm[1], "ratio": CaseResult::ratio(r.thumb_mm)},
            })
        })
        .collect();
    json!({"command": command, "cases": rows, "requirement_failures": requirement_failures(results)})
}
