//! `fingertrack calibrate --live`: a guided calibration on a live DTrack stream.
//!
//! Every datagram goes to one [`Calibrator`] per hand of the device; every half second of
//! stream time (the datagrams' `ts`, or 30 frames without one) the calibrators' progress
//! ([`Calibrator::progress`]) is computed and shown: which step to do now with a short
//! instruction, one progress line per step (redrawn in place on a terminal; one line per change
//! of state or per 10 % otherwise), a message when a step is well determined and what comes next.
//! The run stops by itself when every selected step (`--steps`; the required ones by default) is
//! done for every hand, or on Ctrl-C / `--timeout`; then the profile is written (when the
//! required steps allow one) and the final report printed. Because progress is evaluated on
//! stream time, where it stops depends only on the datagrams, never on the machine's speed.

use crate::run::{CalibrateArgs, load_device};
use crate::signal::{StopFlag, stop_on_signals};
use crate::sink::{Delivery, FileSink};
use crate::source::{Admit, Consumer, DatagramSource, End, Flow, FrameGate, SourceStats};
use crate::udp::open_input;
use crate::{CliError, Result, err};
use fingertrack_core::calibrate::progress::{FINGER_CURL, FINGER_SPRAWL, FINGER_TIP_HOLD, THUMB_BENDING};
use fingertrack_core::calibrate::{Calibrator, CalibrationProgress, StepState, StepOutcome};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_dtrack::Frame;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{IsTerminal, Write};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// Stream time between two progress evaluations (s).
pub const EVALUATE_EVERY_S: f64 = 0.5;
/// Frames between two evaluations when the datagrams carry no time stamp.
pub const EVALUATE_EVERY_FRAMES: u64 = 30;
/// After this long with datagrams but no hand target, the hint about the target id is printed.
const NO_TARGET_HINT_AFTER: Duration = Duration::from_secs(2);
/// While no datagram arrives, a reminder this often.
const WAITING_REMINDER: Duration = Duration::from_secs(10);

/// Which steps the live guide asks for: the required ones always, plus these optional ones.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum StepChoice {
    /// Only the required steps (the default).
    Required,
    /// Every step, optional ones included.
    All,
    /// The required steps and these (keys as [`StepOutcome::key`], e.g. `thumb-bending`).
    These(BTreeSet<String>),
}

impl StepChoice {
    /// Parses `--steps`: `required`, `all`, or a comma list of step keys, checked against the
    /// steps the device's hands have (`known`).
    pub fn parse(s: &str, known: &[String]) -> Result<StepChoice> {
        match s.trim() {
            "required" | "" => return Ok(StepChoice::Required),
            "all" => return Ok(StepChoice::All),
            _ => {}
        }
        let mut set = BTreeSet::new();
        for name in s.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            let key = name.replace(' ', "-");
            if !known.contains(&key) {
                return err(format!("--steps: unknown step {name:?}; the steps are {} (or \"required\", \"all\")", known.join(", ")));
            }
            set.insert(key);
        }
        Ok(StepChoice::These(set))
    }

    /// True when the guide waits for this step.
    pub fn includes(&self, step: &StepOutcome) -> bool {
        step.required
            || match self {
                StepChoice::Required => false,
                StepChoice::All => true,
                StepChoice::These(set) => set.contains(&step.key()),
            }
    }
}

/// Why the live calibration ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// Every selected step was done for every hand.
    Done,
    Signal,
    Timeout,
    /// `--max-datagrams` reached.
    MaxDatagrams,
}

/// The guide's terminal output: events (instructions, step done, hints) scroll; the progress
/// lines are redrawn in place on a terminal, or printed when they change enough otherwise.
struct Display {
    tty: bool,
    /// Lines of the progress block currently on the terminal (tty).
    block: usize,
    /// Per progress line: the last coarse state printed (not a tty).
    printed: BTreeMap<String, String>,
}

impl Display {
    fn new(tty: bool) -> Display {
        Display { tty, block: 0, printed: BTreeMap::new() }
    }

    fn show(&mut self, events: &[String], lines: &[(String, String, String)]) {
        let mut err = std::io::stderr().lock();
        let mut out = String::new();
        if self.tty {
            if self.block > 0 {
                // Up to the block's first line, then clear to the end of the screen.
                out += &format!("\x1b[{}F\x1b[J", self.block);
            }
            for e in events {
                out += e;
                out.push('\n');
            }
            // Each line cut to the terminal's width, so that it takes one row and the block can
            // be redrawn by moving up as many rows as it has lines.
            let width = terminal_width().saturating_sub(1).max(20);
            for (_, _, text) in lines {
                out.extend(text.chars().take(width));
                out.push('\n');
            }
            self.block = lines.len();
        } else {
            for e in events {
                out += e;
                out.push('\n');
            }
            for (key, coarse, text) in lines {
                if self.printed.get(key) != Some(coarse) {
                    self.printed.insert(key.clone(), coarse.clone());
                    out += text;
                    out.push('\n');
                }
            }
        }
        let _ = err.write_all(out.as_bytes());
        let _ = err.flush();
    }

    /// Prints a message below the block (which is not redrawn after it).
    fn message(&mut self, text: &str) {
        self.block = 0;
        eprintln!("{text}");
    }
}

/// Columns of the terminal on stderr (80 when it cannot be asked).
fn terminal_width() -> usize {
    match terminal_size::terminal_size_of(std::io::stderr()) {
        Some((terminal_size::Width(w), _)) if w > 0 => usize::from(w),
        _ => 80,
    }
}

/// One hand's calibration with what the guide last told about it.
struct HandRun {
    calibrator: Calibrator,
    last: Option<CalibrationProgress>,
    hinted_no_target: bool,
    /// Steps announced well determined: the guide does not send the user back to them when
    /// their figures dip for a while (e.g. the first bending samples count as circling until
    /// the bending is recognised). Stopping still needs every selected step done at that moment.
    announced: BTreeSet<&'static str>,
    /// What the hand was seen doing at the last evaluation, and what the guide last said about it
    /// (said once it is seen at two evaluations in a row).
    doing: Option<String>,
    doing_said: Option<String>,
}

/// The guided live calibration: listens on `addr`, writes the profile to `a.out`.
pub fn calibrate_live(a: &CalibrateArgs, addr: SocketAddr) -> Result<()> {
    if let Some(t) = a.timeout
        && !(t.is_finite() && t > 0.0)
    {
        return err("--timeout must be a number of seconds above 0");
    }
    let mut outputs = vec![("--out".to_string(), a.out.clone())];
    if let Some(r) = &a.record {
        outputs.push(("--record".into(), r.clone()));
    }
    crate::paths::refuse_clobbering(&outputs, &[("--device".into(), a.device.clone())])?;
    let device = load_device(&a.device)?;
    let known = step_keys(&device);
    let choice = StepChoice::parse(a.steps.as_deref().unwrap_or("required"), &known)?;
    let record = match &a.record {
        Some(p) => {
            let mut sink = FileSink::create_labelled(p, Delivery::Blocking, &format!("--record {}", p.display()))?;
            sink.write(fingertrack_dtrack::FRAMED_MAGIC);
            Some(sink)
        }
        None => None,
    };
    let socket = open_input(addr)?;
    let stop: StopFlag = stop_on_signals(StopFlag::default());
    let source = format!("udp:{addr}");
    let local = socket.local_addr().map(|l| l.to_string()).unwrap_or_else(|_| addr.to_string());
    let hands: Vec<HandRun> = device.hands.iter().map(|h| HandRun { calibrator: Calibrator::new(h), last: None, hinted_no_target: false, announced: BTreeSet::new(), doing: None, doing_said: None }).collect();
    let multi = hands.len() > 1;
    let display = Display::new(std::io::stderr().is_terminal());

    eprintln!("listening for DTrack datagrams on udp:{local}; Ctrl-C ends (the profile is written when the required steps are done)");
    for h in &hands {
        let plan = h.calibrator.progress();
        let who = if multi { format!("hand {:?}: ", h.calibrator.hand().name) } else { String::new() };
        eprintln!("{who}calibration steps, in this order:");
        for (i, s) in plan.steps.iter().enumerate() {
            let kind = if s.required {
                "required".to_string()
            } else if choice.includes(s) {
                "optional, asked for".to_string()
            } else {
                format!("optional, add it with --steps {}", s.key())
            };
            eprintln!("  {}. {} ({kind}): {}; determines {}", i + 1, s.step, crate::instructions::say(s), s.determines);
        }
    }

    let started = Instant::now();
    let mut run = LiveCalibration {
        hands,
        choice,
        display,
        multi,
        source: source.clone(),
        local,
        stats: SourceStats::default(),
        gate: FrameGate::default(),
        frame: Frame::default(),
        record,
        record_buf: Vec::new(),
        first_datagram: None,
        last_datagram: started,
        last_reminder: started,
        last_eval: None,
        pending: false,
        bodies_seen: BTreeSet::new(),
        last_frame_number: None,
    };
    let timeout = a.timeout.map(Duration::from_secs_f64);
    let end = DatagramSource::udp(socket, &source).with_max_datagrams(a.max_datagrams).with_timeout(timeout).run(&mut run, &stop)?;
    let reason = match end {
        End::Consumer => StopReason::Done,
        End::Timeout => StopReason::Timeout,
        End::MaxDatagrams => StopReason::MaxDatagrams,
        End::Signal | End::Exhausted => StopReason::Signal,
    };
    let LiveCalibration { hands, choice, mut display, multi, mut stats, mut record, first_datagram, last_datagram, bodies_seen, last_frame_number, pending, .. } = run;
    let mut hands = hands;
    if pending && reason != StopReason::Done {
        evaluate(&mut hands, &choice, &mut display, multi);
    }
    display.message("");
    stats.counter.finish();
    let at = last_frame_number.map(|n| format!(" at frame {n}")).unwrap_or_default();
    let stream = first_datagram.map(|f| last_datagram.duration_since(f).as_secs_f64()).unwrap_or(0.0);
    match reason {
        StopReason::Done => eprintln!(
            "stopped{at}: every {} step is well determined ({} datagrams, {stream:.1} s)",
            if matches!(choice, StepChoice::Required) { "required" } else { "selected" },
            stats.datagrams
        ),
        StopReason::Signal => eprintln!("stopped (signal){at}"),
        StopReason::Timeout => eprintln!("stopped (--timeout){at}"),
        StopReason::MaxDatagrams => eprintln!("stopped (--max-datagrams){at}"),
    }
    eprintln!("input: {}", stats.summary());
    let mut record_failed = None;
    if let Some(r) = &mut record {
        match r.finish() {
            Ok(()) => eprintln!("recorded the raw input to {}", r.path().display()),
            Err(e) => {
                eprintln!("{e}");
                record_failed = Some(e);
            }
        }
    }

    // The profile from everything received, and the report.
    let mut profiles = Vec::new();
    let mut failures = Vec::new();
    for h in hands {
        let name = h.calibrator.hand().name.clone();
        let progress = h.calibrator.progress();
        let no_target = (h.calibrator.frames_used() == 0).then(|| no_target_hint(&h.calibrator, &bodies_seen, stats.datagrams));
        match h.calibrator.finish() {
            Ok((profile, report)) => {
                eprint!("{}", report.full_with(&crate::instructions::English));
                profiles.push(profile);
            }
            Err(e) => {
                eprintln!("hand {name:?}: the steps so far:");
                for s in &progress.steps {
                    eprintln!("    {}", s.line(&crate::instructions::English));
                }
                if let Some(hint) = no_target {
                    eprintln!("{hint}");
                }
                failures.push(format!("hand {name:?}: {e}"));
            }
        }
    }
    if !failures.is_empty() {
        return err(format!("{}; no profile written", failures.join("; ")));
    }
    let profile = Profile { hands: profiles };
    crate::run::write_profile(&a.out, &profile)?;
    if let Some(e) = record_failed {
        // The profile is written; the exit status says the recording failed.
        crate::set_exit_status(4);
        return Err(CliError(format!("failed: {e}")));
    }
    Ok(())
}

/// The live calibration as a [`DatagramSource`] feeds it: each datagram recorded (when asked),
/// parsed, passed through the frame-counter gate to every hand's calibrator; the progress shown
/// every [`EVALUATE_EVERY_S`] of stream time and when the stream pauses.
struct LiveCalibration {
    hands: Vec<HandRun>,
    choice: StepChoice,
    display: Display,
    multi: bool,
    source: String,
    /// The socket's local address, for the waiting reminder.
    local: String,
    stats: SourceStats,
    gate: FrameGate,
    frame: Frame,
    record: Option<FileSink>,
    record_buf: Vec<u8>,
    first_datagram: Option<Instant>,
    last_datagram: Instant,
    last_reminder: Instant,
    /// Stream time and frame number of the last evaluation.
    last_eval: Option<(Option<f64>, u64)>,
    /// Frames came in since the last evaluation.
    pending: bool,
    bodies_seen: BTreeSet<u32>,
    last_frame_number: Option<u64>,
}

impl LiveCalibration {
    /// Evaluates the progress now; Stop when every selected step of every hand is done.
    fn evaluate(&mut self) -> Flow {
        self.pending = false;
        if evaluate(&mut self.hands, &self.choice, &mut self.display, self.multi) { Flow::Stop } else { Flow::Continue }
    }
}

impl Consumer for LiveCalibration {
    fn input_stats(&mut self) -> &mut SourceStats {
        &mut self.stats
    }

    fn datagram(&mut self, datagram: &[u8], received: Instant) -> Result<bool> {
        self.first_datagram.get_or_insert(received);
        self.last_datagram = received;
        if let Some(r) = &mut self.record {
            self.record_buf.clear();
            fingertrack_dtrack::write_framed_datagram(&mut self.record_buf, datagram);
            r.write(&self.record_buf);
        }
        Ok(self.stats.parse(&self.source, datagram, &mut self.frame))
    }

    fn stream_time(&self) -> Option<f64> {
        self.frame.time()
    }

    fn use_frame(&mut self, arrival: Instant) -> Result<Flow> {
        let restart = match self.gate.check(&mut self.stats.counter, &self.frame, arrival) {
            Admit::Now => None,
            Admit::Held => return Ok(Flow::Continue),
            Admit::Restart(held, _) => Some(held),
        };
        for f in restart.iter().chain([&self.frame]) {
            for b in &f.bodies {
                self.bodies_seen.insert(b.id);
            }
            for h in &mut self.hands {
                h.calibrator.add_frame(f);
            }
        }
        let frame = &self.frame;
        self.last_frame_number = Some(frame.number);
        self.pending = true;
        // Stream time; frame numbers when there is none (or it is not a number). A clock that
        // goes back (midnight) evaluates at once and starts over.
        let time = frame.time().filter(|t| t.is_finite());
        let due = match (self.last_eval, time) {
            (None, _) => true,
            (Some((Some(t0), _)), Some(t)) => t - t0 >= EVALUATE_EVERY_S || t < t0,
            (Some((_, n0)), _) => frame.number.abs_diff(n0) >= EVALUATE_EVERY_FRAMES,
        };
        if !due {
            return Ok(Flow::Continue);
        }
        self.last_eval = Some((time, frame.number));
        Ok(self.evaluate())
    }

    fn idle(&mut self, now: Instant) -> Result<Flow> {
        // The stream paused: show what came in since the last evaluation.
        let flow = if self.pending { self.evaluate() } else { Flow::Continue };
        if now.duration_since(self.last_datagram) >= WAITING_REMINDER && now.duration_since(self.last_reminder) >= WAITING_REMINDER {
            self.last_reminder = now;
            let what = if self.first_datagram.is_some() { "no datagram for 10 s" } else { "no datagram yet" };
            self.display.message(&format!("waiting for DTrack datagrams on udp:{} ({what}): is DTrack sending to this address and port?", self.local));
        }
        Ok(flow)
    }

    fn after_receive(&mut self, _now: Instant, _draining: bool) -> Result<Flow> {
        // No target: a hint naming the id the device file expects and the ids that do come.
        if let Some(first) = self.first_datagram
            && first.elapsed() >= NO_TARGET_HINT_AFTER
        {
            for h in &mut self.hands {
                if h.calibrator.frames_used() == 0 && !h.hinted_no_target {
                    h.hinted_no_target = true;
                    self.display.message(&no_target_hint(&h.calibrator, &self.bodies_seen, self.stats.datagrams));
                }
            }
        }
        Ok(Flow::Continue)
    }
}

/// The step keys the device's hands have (for `--steps`).
pub fn step_keys(device: &DeviceConfig) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    for h in &device.hands {
        for s in Calibrator::new(h).progress().steps {
            if !keys.contains(&s.key()) {
                keys.push(s.key());
            }
        }
    }
    keys
}

fn no_target_hint(c: &Calibrator, bodies: &BTreeSet<u32>, datagrams: u64) -> String {
    let hand = c.hand();
    let seen = if bodies.is_empty() {
        "no 6d bodies at all: is the hand target defined in DTrack and its 6d output on?".to_string()
    } else {
        format!("bodies seen: {}", bodies.iter().map(u32::to_string).collect::<Vec<_>>().join(", "))
    };
    format!(
        "hint: hand {:?}: the hand target (6d body id {}) is not in the {datagrams} datagrams so far ({seen}); if the target is in view, check `target` in the device file and that DTrack outputs that body",
        hand.name, hand.target
    )
}

/// The step to do now: the first selected one not yet announced well determined, unless the
/// user has moved on to a later one (a later selected step of those that end the samples of
/// the earlier ones, [`cuts_earlier`], is started and not done either): then that one. A step
/// left behind comes back when the later ones are done (with a note that repeating it needs a
/// new session).
fn current_step(p: &CalibrationProgress, choice: &StepChoice, announced: &BTreeSet<&'static str>) -> Option<&'static str> {
    let selected: Vec<&StepOutcome> = p.steps.iter().filter(|s| choice.includes(s)).collect();
    let pending = |s: &StepOutcome| !s.is_done() && !announced.contains(s.step);
    let started = |s: &StepOutcome| pending(s) && cuts_earlier(s) && s.state != StepState::Missing;
    (0..selected.len()).find(|&i| pending(selected[i]) && !selected[i + 1..].iter().any(|t| started(t))).map(|i| selected[i].step)
}

/// True when a later selected step that ends the samples of `step` ([`ends_samples_of`]) is
/// already started or done, so doing `step` again now adds nothing to it.
fn recorded_after(p: &CalibrationProgress, choice: &StepChoice, step: &str) -> bool {
    let selected: Vec<&StepOutcome> = p.steps.iter().filter(|s| choice.includes(s)).collect();
    let Some(i) = selected.iter().position(|s| s.step == step) else { return false };
    selected[i + 1..].iter().any(|t| t.state != StepState::Missing && ends_samples_of(t.step, step))
}

/// True when step `later`, once found, ends the samples of step `earlier`: the tip hold and the
/// curl end the sprawl's (its fit uses the frames before them), the curl ends the tip hold's.
/// The press and pinch end none (their frames are left out of the other fits), and the thumb's
/// steps are found anywhere.
fn ends_samples_of(later: &str, earlier: &str) -> bool {
    matches!((later, earlier), (FINGER_TIP_HOLD | FINGER_CURL, FINGER_SPRAWL) | (FINGER_CURL, FINGER_TIP_HOLD))
}

/// The steps whose start ends the samples of the steps before them (the tip hold, the curl,
/// the press, the pinch): the user may move on to them with an earlier step unfinished. The
/// required steps and the thumb bending are not (the thumb's markers move during the sprawl,
/// so its circling shows progress early).
fn cuts_earlier(s: &StepOutcome) -> bool {
    !s.required && s.step != THUMB_BENDING
}

/// What the hand seems to be doing and whether the calibration can use it, in plain words,
/// (said again only when it changes).
fn doing_line(p: &CalibrationProgress) -> String {
    let usable = p.doing.usable_with(&p.steps, &crate::instructions::English);
    match p.doing.step {
        Some(_) => format!("you seem to be doing {}: {usable}", p.doing.what),
        None => format!("the hand is {}: {usable}", p.doing.what),
    }
}

/// Computes every hand's progress, tells what changed, redraws the lines; true when every
/// selected step of every hand is done.
fn evaluate(hands: &mut [HandRun], choice: &StepChoice, display: &mut Display, multi: bool) -> bool {
    let mut events = Vec::new();
    let mut lines = Vec::new();
    let mut all_done = true;
    for h in hands.iter_mut() {
        let progress = h.calibrator.progress();
        let who = if multi { format!("hand {:?}: ", progress.hand) } else { String::new() };
        let selected: Vec<&StepOutcome> = progress.steps.iter().filter(|s| choice.includes(s)).collect();
        let before = h.last.as_ref().map(|p| current_step(p, choice, &h.announced));
        for s in &selected {
            let old = h.last.as_ref().and_then(|p| p.step(s.step));
            let was_rejected = old.map(|o| matches!(o.state, StepState::Rejected(_))).unwrap_or(false);
            if s.is_done() && !h.announced.contains(s.step) {
                h.announced.insert(s.step);
                let what = s.result.clone().unwrap_or_else(|| s.determines.clone());
                events.push(format!("{who}✓ {} is well determined → {what}", s.step));
            }
            if let StepState::Rejected(why) = &s.state
                && !was_rejected
            {
                events.push(format!("{who}✗ {}: {why}", s.step));
            }
        }
        let now = current_step(&progress, choice, &h.announced);
        if before != Some(now) {
            // A step the user moved on from before it was well determined.
            if let Some(Some(old)) = before
                && !h.announced.contains(old)
                && let Some(s) = progress.step(old)
                && !s.is_done()
            {
                events.push(format!("{who}moving on: {} is not well determined ({}); {}", s.step, s.state_text(), s.parts_text()));
            }
            match now {
                Some(step) => {
                    if let Some(s) = progress.step(step) {
                        if before.is_some() && recorded_after(&progress, choice, step) {
                            events.push(format!(
                                "{who}{} is not well determined ({}) and later steps are recorded after it: to repeat it, start the calibration again; Ctrl-C writes the profile with what is determined now",
                                s.step,
                                s.state_text()
                            ));
                        } else {
                            let word = if before.is_none() { "now" } else { "next" };
                            events.push(format!("{who}{word}: {} — {}", s.step, crate::instructions::say(s)));
                        }
                    }
                }
                None => {
                    let unsettled: Vec<&str> = selected.iter().filter(|s| !s.is_done()).map(|s| s.step).collect();
                    if unsettled.is_empty() {
                        events.push(format!("{who}every {} step is done", if matches!(choice, StepChoice::Required) { "required" } else { "selected" }));
                    } else {
                        events.push(format!("{who}every step was well determined; waiting for {} to settle again (keep still)", unsettled.join(", ")));
                    }
                }
            }
        }
        for s in &selected {
            let bar_len = 20usize;
            let filled = ((s.fraction() * bar_len as f64).round() as usize).min(bar_len);
            let bar = format!("[{}{}]", "#".repeat(filled), ".".repeat(bar_len - filled));
            let text = format!("  {who}{:<16} {bar} {:>8}  {}", s.step, s.state_text(), s.parts_text());
            let coarse = match &s.state {
                StepState::InProgress(f) => format!("{:.0}", (f * 10.0).floor()),
                other => format!("{other:?}").chars().take(12).collect(),
            };
            lines.push((format!("{who}{}", s.step), coarse, text));
        }
        // Which step the hand seems to be doing, and whether it can be used.
        let doing = doing_line(&progress);
        if h.doing.as_ref() == Some(&doing) && h.doing_said.as_ref() != Some(&doing) {
            events.push(format!("{who}{doing}"));
            h.doing_said = Some(doing.clone());
        }
        h.doing = Some(doing);
        if let Some(said) = &h.doing_said {
            lines.push((format!("{who}doing"), said.clone(), format!("  {who}{said}")));
        }
        all_done &= selected.iter().all(|s| s.is_done());
        h.last = Some(progress);
    }
    display.show(&events, &lines);
    all_done
}
