//! What an evaluation says: the printed table, `eval.json` and the HTML report.
//!
//! ## `eval.json` (schema `fingertrack-eval/1`)
//! ```text
//! { "schema": "fingertrack-eval/1",
//!   "options": {"id_margin_mm": 5.0},
//!   "inputs": {"truth": INPUT, "result": INPUT},      INPUT = {"path", "lines", "frames", "rejected", "duplicates", "messages": [..]}
//!   "frames": {"truth", "result", "matched", "missing", "extra"},
//!   "unknown_hands": n,                               result hand entries whose name the truth lacks
//!   "summary": SUMMARY,
//!   "hands": [{"name", "frames": {"truth", "tracked", "untracked", "absent"},
//!              "fingers": {"index": {
//!                  "joints": {"mcp": POS, "pip": POS, "dip": POS, "tip": POS},   (thumb: cmc, mcp, ip, tip)
//!                  "moving_joints": POS,                                         PIP, DIP, tip (thumb MCP, IP, tip)
//!                  "tip_by_state": {"measured": POS, "predicted": POS, "lost": POS},
//!                  "angles": {"mcp_flexion": ANG, "mcp_abduction": ANG, "pip": ANG, "dip": ANG},   (thumb: mcp, ip)
//!                  "coverage": {"truth", "answered", "measured", "predicted", "lost", "absent", "fraction"},
//!                  "identification": {"errors": n, "matched": {"middle": n, ..}}}, ..}}],
//!   "compare": {"NAME": {"path", "frames": {..}, "summary": SUMMARY}, ..} }
//! POS = {"n", "mean_mm", "rms_mm", "p95_mm", "max_mm"} or null (nothing to judge)
//! ANG = {"n", "mean_deg", "rms_deg", "p95_deg", "max_deg"} or null (mean = signed bias)
//! SUMMARY = {"long_joints": POS, "thumb_joints": POS, "tips": POS, "long_flexion": ANG,
//!            "long_abduction": ANG, "thumb_angles": ANG, "coverage": fraction or null, "identification_errors": n}
//! ```
//! Statistics follow [`crate::evaluate`](mod@crate::evaluate)'s rules.

use crate::evaluate::{Coverage, Evaluation, FingerEval, HandEval, Stats, Summary};
use crate::jsonl::{ReadStats, State, angle_names, joint_names};
use crate::svg::{Kind, PALETTE, Plot, Series, bar_chart, esc, histogram_steps};
use fingertrack_core::Finger;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The schema name written into `eval.json`.
pub const SCHEMA: &str = "fingertrack-eval/1";

/// A file that was read, for the record.
#[derive(Clone, Debug, PartialEq)]
pub struct Input {
    pub path: String,
    pub stats: ReadStats,
}

/// Another result judged against the same truth (a peer, the glove, another setting).
#[derive(Clone, Debug)]
pub struct Comparison {
    pub name: String,
    pub input: Input,
    pub evaluation: Evaluation,
}

/// An SVG figure of the report, also written as its own file.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File name inside the report directory (`*.svg`).
    pub file: String,
    pub svg: String,
    pub caption: String,
}

/// A further section of the report (the paper's figures, the error budget, …).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Section {
    pub title: String,
    /// HTML body (tables, text); must not refer to anything outside the report.
    pub html: String,
    pub figures: Vec<Figure>,
}

/// Everything the report shows.
#[derive(Clone, Debug)]
pub struct Report {
    pub title: String,
    pub truth: Input,
    pub result: Input,
    pub evaluation: Evaluation,
    pub compare: Vec<Comparison>,
    pub sections: Vec<Section>,
}

fn pos(s: Option<Stats>) -> Value {
    match s {
        Some(s) => json!({"n": s.n, "mean_mm": r4(s.mean), "rms_mm": r4(s.rms), "p95_mm": r4(s.p95), "max_mm": r4(s.max)}),
        None => Value::Null,
    }
}

fn ang(s: Option<Stats>) -> Value {
    match s {
        Some(s) => json!({"n": s.n, "mean_deg": r4(s.mean), "rms_deg": r4(s.rms), "p95_deg": r4(s.p95), "max_deg": r4(s.max)}),
        None => Value::Null,
    }
}

fn r4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn input_json(i: &Input) -> Value {
    json!({"path": i.path, "lines": i.stats.lines, "frames": i.stats.frames, "rejected": i.stats.rejected,
           "duplicates": i.stats.duplicates, "messages": i.stats.messages})
}

fn summary_json(s: &Summary) -> Value {
    json!({"long_joints": pos(s.long), "thumb_joints": pos(s.thumb), "tips": pos(s.tip), "long_flexion": ang(s.flexion),
           "long_abduction": ang(s.abduction), "thumb_angles": ang(s.thumb_angles), "coverage": s.coverage.map(r4),
           "identification_errors": s.id_errors})
}

fn frames_json(e: &Evaluation) -> Value {
    let f = e.frames;
    json!({"truth": f.truth, "result": f.result, "matched": f.matched, "missing": f.missing, "extra": f.extra})
}

fn finger_json(f: &FingerEval) -> Value {
    let names = joint_names(f.finger);
    let mut joints = serde_json::Map::new();
    for (j, n) in names.iter().enumerate() {
        joints.insert(n.to_string(), pos(f.joint_stats(j)));
    }
    let mut angles = serde_json::Map::new();
    for (k, n) in angle_names(f.finger).iter().enumerate() {
        angles.insert(n.to_string(), ang(f.angle_stats(k)));
    }
    let mut matched = serde_json::Map::new();
    for g in Finger::ALL {
        if f.confused_with[g.index()] > 0 {
            matched.insert(g.name().to_string(), json!(f.confused_with[g.index()]));
        }
    }
    let c = f.coverage;
    json!({
        "joints": joints,
        "moving_joints": pos(f.moving_stats()),
        "tip_by_state": {"measured": pos(f.tip_stats_in(State::Measured)), "predicted": pos(f.tip_stats_in(State::Predicted)), "lost": pos(f.tip_stats_in(State::Lost))},
        "angles": angles,
        "coverage": {"truth": c.truth, "answered": c.answered, "measured": c.measured, "predicted": c.predicted, "lost": c.lost, "absent": c.absent, "fraction": c.fraction().map(r4)},
        "identification": {"errors": f.id_errors, "matched": matched},
    })
}

/// `eval.json` (see the module's schema).
pub fn eval_json(truth: &Input, result: &Input, e: &Evaluation, compare: &[Comparison]) -> Value {
    let hands: Vec<Value> = e
        .hands
        .iter()
        .map(|h| {
            let mut fingers = serde_json::Map::new();
            for f in &h.fingers {
                fingers.insert(f.finger.name().to_string(), finger_json(f));
            }
            json!({"name": h.name, "frames": {"truth": h.frames_truth, "tracked": h.frames_tracked, "untracked": h.frames_untracked, "absent": h.frames_absent}, "angles_zero": {"truth": h.angles_zero.truth, "result": h.angles_zero.result, "comparable": h.angles_zero.mismatch().is_none()}, "fingers": fingers})
        })
        .collect();
    let mut cmp = serde_json::Map::new();
    for c in compare {
        cmp.insert(c.name.clone(), json!({"path": c.input.path, "frames": frames_json(&c.evaluation), "summary": summary_json(&c.evaluation.summary())}));
    }
    json!({
        "schema": SCHEMA,
        "options": {"id_margin_mm": e.options.id_margin_mm},
        "inputs": {"truth": input_json(truth), "result": input_json(result)},
        "frames": frames_json(e),
        "unknown_hands": e.unknown_hands,
        "summary": summary_json(&e.summary()),
        "hands": hands,
        "compare": cmp,
    })
}

fn f2(s: Option<Stats>, pick: impl Fn(Stats) -> f64) -> String {
    s.map(|s| format!("{:.2}", pick(s))).unwrap_or_else(|| "—".into())
}

/// A fraction as the tables print it: `97.5 %`, or `—` for none.
fn percent(fraction: Option<f64>) -> String {
    fraction.map(|c| format!("{:.1} %", 100.0 * c)).unwrap_or_else(|| "—".into())
}

/// The cells of a statistics row in the tables, text and HTML alike: the count, and each
/// statistic with 2 decimals (`—` when there is nothing to judge).
struct StatCells {
    n: usize,
    mean: String,
    rms: String,
    p95: String,
    max: String,
}

impl StatCells {
    fn of(s: Option<Stats>) -> StatCells {
        StatCells { n: s.map(|s| s.n).unwrap_or(0), mean: f2(s, |s| s.mean), rms: f2(s, |s| s.rms), p95: f2(s, |s| s.p95), max: f2(s, |s| s.max) }
    }
}

/// Every angle row of a hand's table: the finger, the angle's name and its statistics.
fn angle_rows(h: &HandEval) -> impl Iterator<Item = (Finger, &'static str, StatCells)> + '_ {
    h.fingers.iter().flat_map(|fe| angle_names(fe.finger).iter().enumerate().map(move |(k, name)| (fe.finger, *name, StatCells::of(fe.angle_stats(k)))))
}

/// A finger's coverage counts in the tables' order: truth, answered, measured, predicted, lost,
/// absent.
fn coverage_counts(c: &Coverage) -> [usize; 6] {
    [c.truth, c.answered, c.measured, c.predicted, c.lost, c.absent]
}

/// The RMS cells of a summary (long joints, thumb joints, tips, long flexion, abduction, thumb
/// angles), as the summary tables print them.
fn summary_rms_cells(s: &Summary) -> [String; 6] {
    [s.long, s.thumb, s.tip, s.flexion, s.abduction, s.thumb_angles].map(|x| f2(x, |x| x.rms))
}

/// The printed tables: frames, position errors per finger and joint, angle errors, coverage and
/// identification.
pub fn table(e: &Evaluation) -> String {
    let mut o = String::new();
    let f = e.frames;
    let _ = writeln!(o, "frames: {} truth, {} result, {} matched, {} missing, {} extra", f.truth, f.result, f.matched, f.missing, f.extra);
    if e.unknown_hands > 0 {
        let _ = writeln!(o, "result hand entries not in the truth: {}", e.unknown_hands);
    }
    for h in &e.hands {
        let _ = writeln!(
            o,
            "hand {:?}: {} truth frames, {} tracked, {} not tracked, {} absent",
            h.name, h.frames_truth, h.frames_tracked, h.frames_untracked, h.frames_absent
        );
        let _ = writeln!(o, "  position error (mm)   {:>6} {:>7} {:>7} {:>7}", "n", "RMS", "p95", "max");
        for fe in &h.fingers {
            for (j, name) in joint_names(fe.finger).iter().enumerate() {
                let c = StatCells::of(fe.joint_stats(j));
                let _ = writeln!(o, "  {:<8} {:<12} {:>6} {:>7} {:>7} {:>7}", fe.finger.name(), name, c.n, c.rms, c.p95, c.max);
            }
        }
        if let Some(why) = h.angles_zero.mismatch() {
            let _ = writeln!(o, "  angles: {why}");
        }
        let _ = writeln!(o, "  angle error (deg)     {:>6} {:>7} {:>7} {:>7} {:>7}", "n", "mean", "RMS", "p95", "max");
        for (finger, name, c) in angle_rows(h) {
            let _ = writeln!(o, "  {:<8} {:<13} {:>5} {:>7} {:>7} {:>7} {:>7}", finger.name(), name, c.n, c.mean, c.rms, c.p95, c.max);
        }
        let _ = writeln!(o, "  coverage              truth answered measured predicted  lost absent  id errors");
        for fe in &h.fingers {
            let [truth, answered, measured, predicted, lost, absent] = coverage_counts(&fe.coverage);
            let _ = writeln!(o, "  {:<8} {truth:>18} {answered:>8} {measured:>8} {predicted:>9} {lost:>5} {absent:>6} {:>10}", fe.finger.name(), fe.id_errors);
        }
    }
    let s = e.summary();
    let [long, thumb, tip, flexion, abduction, thumb_angles] = summary_rms_cells(&s);
    let _ = writeln!(
        o,
        "summary: long-finger joints {long} mm RMS, thumb joints {thumb} mm RMS, tips {tip} mm RMS (max {}); long flexion angles {flexion}° RMS, abduction {abduction}°, thumb {thumb_angles}°; coverage {}; identification errors {}",
        f2(s.tip, |s| s.max),
        percent(s.coverage),
        s.id_errors
    );
    for h in e.hands.iter().filter(|h| h.angles_zero.mismatch().is_some()) {
        let _ = writeln!(o, "warning: hand {:?}: its angles have no measured zero (angles_zero {}), so its flexion figures include the zero's offset", h.name, h.angles_zero.result.join("/"));
    }
    o
}

/// One line per compared result: its summary beside the main one.
pub fn comparison_table(main_name: &str, e: &Evaluation, compare: &[Comparison]) -> String {
    let mut o = String::from("result                     long joints mm  thumb joints mm  tips mm   long flexion °  abduction °  thumb angles °  coverage\n");
    let mut row = |name: &str, s: Summary| {
        let [long, thumb, tip, flexion, abduction, thumb_angles] = summary_rms_cells(&s);
        let _ = writeln!(o, "{name:<26} {long:>14} {thumb:>16} {tip:>8} {flexion:>16} {abduction:>12} {thumb_angles:>15} {:>9}", percent(s.coverage));
    };
    row(main_name, e.summary());
    for c in compare {
        row(&c.name, c.evaluation.summary());
    }
    o
}

/// Every `step`-th point, at most about `max` of them, keeping the largest value of each run (so
/// that spikes stay visible).
fn thin(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max {
        return points.to_vec();
    }
    let k = points.len().div_ceil(max);
    points.chunks(k).map(|c| *c.iter().max_by(|a, b| a.1.total_cmp(&b.1)).expect("non-empty chunk")).collect()
}

fn finger_color(f: Finger) -> &'static str {
    PALETTE[f.index()]
}

/// The evaluation's own figures: error over time, error distribution, error against flexion.
pub fn evaluation_figures(e: &Evaluation) -> Vec<Figure> {
    let mut figs = Vec::new();
    let unit = if e.time_in_seconds { "time (s)" } else { "frame" };
    for (hi, h) in e.hands.iter().enumerate() {
        let tag = if e.hands.len() > 1 { format!(" ({})", h.name) } else { String::new() };
        let mut over_time = Plot::new(format!("Tip position error over time{tag}"), unit, "tip error (mm)");
        for f in &h.fingers {
            let pts: Vec<(f64, f64)> = f.samples.iter().map(|s| (s.t, s.errors[3])).collect();
            over_time.series.push(Series::new(f.finger.name(), finger_color(f.finger), Kind::Line, thin(&pts, 1200)));
        }
        over_time.width = 900.0;
        figs.push(Figure {
            file: format!("error_over_time_{hi}.svg"),
            svg: over_time.to_svg(),
            caption: format!("Distance of each finger's tip from its true tip, per frame{tag} (long runs shown by their largest value)."),
        });

        let all: Vec<f64> = h.fingers.iter().flat_map(|f| f.samples.iter().flat_map(|s| s.errors[1..].iter().copied())).collect();
        let mut sorted = all.clone();
        sorted.sort_by(f64::total_cmp);
        let hi_edge = sorted.get(((sorted.len() as f64 * 0.99) as usize).min(sorted.len().saturating_sub(1))).copied().unwrap_or(1.0).max(0.1);
        let mut dist = Plot::new(format!("Distribution of joint position errors{tag}"), "error (mm)", "fraction of joint samples");
        for f in &h.fingers {
            let v: Vec<f64> = f.samples.iter().flat_map(|s| s.errors[1..].iter().copied()).collect();
            dist.series.push(Series::new(f.finger.name(), finger_color(f.finger), Kind::Line, histogram_steps(&v, 0.0, hi_edge * 1.05, 40)));
        }
        figs.push(Figure {
            file: format!("error_distribution_{hi}.svg"),
            svg: dist.to_svg(),
            caption: format!(
                "Histogram of the errors of the joints the markers move (PIP, DIP, tip; thumb MCP, IP, tip){tag}; the axis ends at the 99th percentile ({hi_edge:.2} mm)."
            ),
        });

        let mut flex = Plot::new(format!("Tip error against finger flexion{tag}"), "true flexion: MCP + PIP + DIP (thumb MCP + IP), degrees", "tip error (mm)");
        for f in &h.fingers {
            let pts: Vec<(f64, f64)> = f.samples.iter().filter_map(|s| Some((s.flexion_deg?, s.errors[3]))).collect();
            let step = pts.len().div_ceil(600).max(1);
            flex.series.push(Series::new(f.finger.name(), finger_color(f.finger), Kind::Points, pts.into_iter().step_by(step).collect()));
        }
        // RMS per 10° bin over the long fingers.
        let mut bins: std::collections::BTreeMap<i64, (f64, usize)> = Default::default();
        for f in h.fingers.iter().filter(|f| f.finger != Finger::Thumb) {
            for s in &f.samples {
                if let Some(b) = s.flexion_deg {
                    let e = bins.entry((b / 10.0).floor() as i64).or_default();
                    e.0 += s.errors[3] * s.errors[3];
                    e.1 += 1;
                }
            }
        }
        let line: Vec<(f64, f64)> = bins.iter().filter(|(_, v)| v.1 >= 5).map(|(k, v)| (*k as f64 * 10.0 + 5.0, (v.0 / v.1 as f64).sqrt())).collect();
        flex.series.push(Series::new("long fingers, RMS per 10°", "black", Kind::Line, line));
        figs.push(Figure {
            file: format!("error_vs_flexion_{hi}.svg"),
            svg: flex.to_svg(),
            caption: format!("Tip error against the true bend of the finger{tag}; the line is the RMS of the long fingers per 10° of bend."),
        });
    }
    figs
}

/// Bar charts of the main result and the compared ones (positions and angles).
pub fn comparison_figures(main_name: &str, e: &Evaluation, compare: &[Comparison]) -> Vec<Figure> {
    let mut rows: Vec<(String, Summary)> = vec![(main_name.to_string(), e.summary())];
    rows.extend(compare.iter().map(|c| (c.name.clone(), c.evaluation.summary())));
    let color = |i: usize| PALETTE[(i + 1) % PALETTE.len()].to_string();
    let positions: Vec<(String, String, Vec<Option<f64>>)> = rows
        .iter()
        .enumerate()
        .map(|(i, (n, s))| (n.clone(), color(i), vec![s.long.map(|s| s.rms), s.thumb.map(|s| s.rms), s.tip.map(|s| s.rms)]))
        .collect();
    let angles: Vec<(String, String, Vec<Option<f64>>)> = rows
        .iter()
        .enumerate()
        .map(|(i, (n, s))| (n.clone(), color(i), vec![s.flexion.map(|s| s.rms), s.abduction.map(|s| s.rms), s.thumb_angles.map(|s| s.rms)]))
        .collect();
    vec![
        Figure {
            file: "compare_positions.svg".into(),
            svg: bar_chart(
                "Joint position error, RMS",
                "mm",
                &["long fingers: PIP, DIP, tip".into(), "thumb: MCP, IP, tip".into(), "every tip".into()],
                &positions,
            ),
            caption: "RMS position error of each result against the same truth.".into(),
        },
        Figure {
            file: "compare_angles.svg".into(),
            svg: bar_chart(
                "Joint angle error, RMS",
                "degrees",
                &["long flexion: MCP, PIP, DIP".into(), "long MCP abduction".into(), "thumb MCP, IP".into()],
                &angles,
            ),
            caption: "RMS angle error of each result against the same truth (a result without angles has no bar).".into(),
        },
    ]
}

/// Cells as `<td>` elements, one after the other.
fn tds(cells: &[&str]) -> String {
    cells.iter().map(|c| format!("<td>{c}</td>")).collect()
}

fn evaluation_html(e: &Evaluation) -> String {
    let mut o = String::new();
    let f = e.frames;
    let _ = write!(
        o,
        "<p>Frames: {} truth, {} result, {} matched, <b>{} missing</b>, {} extra.{}</p>",
        f.truth,
        f.result,
        f.matched,
        f.missing,
        f.extra,
        if e.unknown_hands > 0 { format!(" Result hand entries not in the truth: {}.", e.unknown_hands) } else { String::new() }
    );
    for h in &e.hands {
        let _ = write!(
            o,
            "<h3>Hand {}</h3><p>{} truth frames: tracked in {}, not tracked in {}, absent from {}.</p>",
            esc(&h.name),
            h.frames_truth,
            h.frames_tracked,
            h.frames_untracked,
            h.frames_absent
        );
        o.push_str("<table><tr><th>finger</th><th>joint</th><th>n</th><th>RMS mm</th><th>p95 mm</th><th>max mm</th></tr>");
        for fe in &h.fingers {
            for (j, name) in joint_names(fe.finger).iter().enumerate() {
                let c = StatCells::of(fe.joint_stats(j));
                let _ = write!(o, "<tr><td>{}</td><td>{}</td><td>{}</td>{}</tr>", fe.finger.name(), name, c.n, tds(&[&c.rms, &c.p95, &c.max]));
            }
            for state in [State::Measured, State::Predicted] {
                let s = fe.tip_stats_in(state);
                if s.is_some() {
                    let c = StatCells::of(s);
                    let _ = write!(o, "<tr class=sub><td></td><td>tip, {}</td><td>{}</td>{}</tr>", state.name(), c.n, tds(&[&c.rms, &c.p95, &c.max]));
                }
            }
        }
        o.push_str("</table>");
        o.push_str("<table><tr><th>finger</th><th>angle</th><th>n</th><th>mean (bias) °</th><th>RMS °</th><th>p95 °</th><th>max °</th></tr>");
        for (finger, name, c) in angle_rows(h) {
            let _ = write!(o, "<tr><td>{}</td><td>{}</td><td>{}</td>{}</tr>", finger.name(), name, c.n, tds(&[&c.mean, &c.rms, &c.p95, &c.max]));
        }
        o.push_str("</table>");
        o.push_str("<table><tr><th>finger</th><th>truth frames</th><th>answered</th><th>measured</th><th>predicted</th><th>lost</th><th>absent</th><th>coverage</th><th>identification errors</th></tr>");
        for fe in &h.fingers {
            let matched: Vec<String> =
                Finger::ALL.iter().filter(|g| fe.confused_with[g.index()] > 0).map(|g| format!("{} × {}", fe.confused_with[g.index()], g.name())).collect();
            let counts: String = coverage_counts(&fe.coverage).iter().map(|n| format!("<td>{n}</td>")).collect();
            let _ = write!(
                o,
                "<tr><td>{}</td>{counts}<td>{}</td><td>{}{}</td></tr>",
                fe.finger.name(),
                percent(fe.coverage.fraction()),
                fe.id_errors,
                if matched.is_empty() { String::new() } else { format!(" ({})", matched.join(", ")) }
            );
        }
        o.push_str("</table>");
    }
    o
}

fn summary_rows_html(main_name: &str, e: &Evaluation, compare: &[Comparison]) -> String {
    let mut o = String::from(
        "<table><tr><th>result</th><th>long joints RMS mm</th><th>thumb joints RMS mm</th><th>tips RMS mm</th><th>tips max mm</th><th>long flexion RMS °</th><th>abduction RMS °</th><th>thumb angles RMS °</th><th>coverage</th><th>id errors</th></tr>",
    );
    let mut row = |name: &str, s: Summary| {
        let [long, thumb, tip, flexion, abduction, thumb_angles] = summary_rms_cells(&s);
        let tip_max = f2(s.tip, |s| s.max);
        let _ = write!(
            o,
            "<tr><td>{}</td>{}<td>{}</td><td>{}</td></tr>",
            esc(name),
            tds(&[&long, &thumb, &tip, &tip_max, &flexion, &abduction, &thumb_angles]),
            percent(s.coverage),
            s.id_errors
        );
    };
    row(main_name, e.summary());
    for c in compare {
        row(&c.name, c.evaluation.summary());
    }
    o.push_str("</table>");
    o
}

/// An SVG for inlining into HTML: without the XML namespace attribute (HTML puts `<svg>` into
/// the SVG namespace itself), so that the page holds no URL at all.
fn inline_svg(svg: &str) -> String {
    svg.replacen(r#" xmlns="http://www.w3.org/2000/svg""#, "", 1)
}

fn figure_html(f: &Figure) -> String {
    format!("<figure>{}<figcaption>{} <a href=\"{}\">{}</a></figcaption></figure>", inline_svg(&f.svg), esc(&f.caption), esc(&f.file), esc(&f.file))
}

fn input_html(name: &str, i: &Input) -> String {
    let mut o = format!(
        "<li>{name}: <code>{}</code>: {} lines, {} frames, {} rejected, {} duplicates",
        esc(&i.path),
        i.stats.lines,
        i.stats.frames,
        i.stats.rejected,
        i.stats.duplicates
    );
    if !i.stats.messages.is_empty() {
        o.push_str("<ul>");
        for m in &i.stats.messages {
            let _ = write!(o, "<li>{}</li>", esc(m));
        }
        o.push_str("</ul>");
    }
    o.push_str("</li>");
    o
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}\
td:first-child,th:first-child{text-align:left}tr.sub td{color:#666;font-size:90%}figure{margin:1.5em 0}\
figcaption{font-size:90%;color:#444}code{background:#f4f4f4}";

/// Writes `index.html` and every figure as its own `.svg` file into `dir` (created if missing);
/// returns the paths written. The page inlines every plot and links to each file; it loads
/// nothing from anywhere.
pub fn write_report(dir: &Path, r: &Report) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut html = String::new();
    let _ = write!(html, "<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>{}</title><style>{STYLE}</style></head><body>", esc(&r.title));
    let _ = write!(html, "<h1>{}</h1><ul>{}{}", esc(&r.title), input_html("truth", &r.truth), input_html("result", &r.result));
    for c in &r.compare {
        html.push_str(&input_html(&format!("compared: {}", esc(&c.name)), &c.input));
    }
    html.push_str("</ul>");
    html.push_str("<h2>Summary</h2>");
    html.push_str(&summary_rows_html("result", &r.evaluation, &r.compare));
    html.push_str(
        "<p>Rules: frames matched by number, hands by name; position error = distance between result and true joint; \
         p95 by the nearest-rank rule; angle error = result − truth wrapped to ±180°; identification error = a result tip \
         closer to another finger's true tip than to its own by more than the margin (",
    );
    let _ = write!(html, "{} mm).</p>", r.evaluation.options.id_margin_mm);
    let mut figures: Vec<Figure> = Vec::new();
    if !r.compare.is_empty() {
        html.push_str("<h2>Comparison</h2>");
        for f in comparison_figures("result", &r.evaluation, &r.compare) {
            html.push_str(&figure_html(&f));
            figures.push(f);
        }
    }
    html.push_str("<h2>Errors of the result</h2>");
    html.push_str(&evaluation_html(&r.evaluation));
    for f in evaluation_figures(&r.evaluation) {
        html.push_str(&figure_html(&f));
        figures.push(f);
    }
    for s in &r.sections {
        let _ = write!(html, "<h2>{}</h2>{}", esc(&s.title), s.html);
        for f in &s.figures {
            html.push_str(&figure_html(f));
            figures.push(f.clone());
        }
    }
    html.push_str("</body></html>\n");
    let mut written = Vec::new();
    for f in &figures {
        let p = dir.join(&f.file);
        std::fs::write(&p, &f.svg)?;
        written.push(p);
    }
    let index = dir.join("index.html");
    std::fs::write(&index, html)?;
    written.push(index);
    Ok(written)
}
