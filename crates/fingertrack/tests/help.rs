//! The help tells the truth: every option of every command has help; the defaults `--help`
//! shows are the ones the command runs with (checked against the scenario each command builds
//! and against what the demo itself prints); one flag name means one thing in every command; old
//! spellings still parse without being shown; `eval` writes no file it was not asked for.

use clap::Command;
use fingertrack::run::{ScenarioArgs, command, scenario};
use std::process::Command as Process;

fn bin() -> Process {
    Process::new(env!("CARGO_BIN_EXE_fingertrack"))
}

/// Every command and subcommand with its path, e.g. `["eval", "suite"]`.
fn commands() -> Vec<(String, Command)> {
    fn walk(prefix: &str, c: &Command, out: &mut Vec<(String, Command)>) {
        for s in c.get_subcommands() {
            let name = if prefix.is_empty() { s.get_name().to_string() } else { format!("{prefix} {}", s.get_name()) };
            out.push((name.clone(), s.clone()));
            walk(&name, s, out);
        }
    }
    let mut root = command();
    root.build();
    let mut out = Vec::new();
    walk("", &root, &mut out);
    out
}

fn help_of(a: &clap::Arg) -> String {
    a.get_long_help().or(a.get_help()).map(|h| h.to_string()).unwrap_or_default()
}

/// The text of `[default: X]` in a help entry, if any.
fn shown_default(help: &str) -> Option<String> {
    let start = help.rfind("[default: ")? + "[default: ".len();
    Some(help[start..].split(']').next()?.to_string())
}

#[test]
fn every_option_of_every_command_has_help() {
    let mut empty = Vec::new();
    let mut count = 0;
    for (name, c) in commands() {
        if c.get_about().is_none_or(|a| a.to_string().trim().is_empty()) && name != "help" && !name.ends_with(" help") {
            empty.push(format!("{name}: no description"));
        }
        for a in c.get_arguments() {
            let id = a.get_id().as_str();
            if id == "help" || id == "version" || a.is_hide_set() {
                continue;
            }
            count += 1;
            if help_of(a).trim().is_empty() {
                empty.push(format!("{name} --{}", a.get_long().unwrap_or(id)));
            }
        }
    }
    assert!(count > 100, "only {count} options found");
    assert!(empty.is_empty(), "options without help: {empty:?}");
}

/// The scenario options of `simulate` and `demo`: every default written into the help is the
/// value of the scenario the command builds when the option is not given.
#[test]
fn scenario_defaults_in_the_help_are_the_ones_used() {
    for (cmd, s) in [
        ("simulate", scenario(&ScenarioArgs::default()).unwrap()),
        ("demo", scenario(&fingertrack::demo::demo_options(&ScenarioArgs::default())).unwrap()),
    ] {
        let secs = |v: f64| if v > 0.0 { format!("{v}") } else { "0 = none".into() };
        let expected: Vec<(&str, String)> = vec![
            ("seed", s.seed.to_string()),
            ("hand", s.hand.name().into()),
            ("routine", s.routine.name().into()),
            ("speed", s.speed.to_string()),
            ("rate", s.rate_hz.to_string()),
            ("duration", s.tracking_s.to_string()),
            ("calibration_s", s.calibration_s.to_string()),
            ("calibration", s.calibration_steps().unwrap().name().into()),
            ("calibration_thumb_bend_s", secs(s.calibration_thumb_bend_s)),
            ("calibration_curl_s", secs(s.calibration_curl_s)),
            ("calibration_contact_s", secs(s.calibration_contact_s)),
            ("calibration_flat_s", secs(s.calibration_flat_s)),
            ("side", s.side.to_string()),
            ("scale", s.scale.to_string()),
            ("noise", s.marker_noise_mm.to_string()),
            ("target_noise_mm", s.target_noise_mm.to_string()),
            ("target_noise_deg", s.target_noise_deg.to_string()),
            ("slot_phase", s.slot_phase.to_string()),
            ("tip_offset_mm", s.tip_offset_mm.to_string()),
            ("nail_mm", format!("{},{}", s.thumb_nail_mm[0], s.thumb_nail_mm[1])),
            ("faults", if s.faults.is_none() { "none".into() } else { "adverse".into() }),
        ];
        let c = commands().into_iter().find(|(n, _)| n == cmd).unwrap().1;
        for (id, value) in expected {
            let a = c.get_arguments().find(|a| a.get_id().as_str() == id).unwrap_or_else(|| panic!("{cmd}: no --{id}"));
            let help = help_of(a);
            assert_eq!(shown_default(&help).as_deref(), Some(value.as_str()), "{cmd} --{id}: help says {help:?}, the command uses {value}");
        }
        // The demo's and simulate's defaults differ where the demo chooses its own.
        if cmd == "demo" {
            assert_eq!((s.hand.name(), s.routine.name()), ("realistic-strapped", "mixed"));
        }
    }
}

/// `demo --help`'s defaults against what the demo prints about the session it runs.
#[test]
fn the_demo_runs_what_its_help_shows() {
    let o = bin().args(["demo", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout).into_owned();
    // Entries start with a line indented by at most six spaces and a dash.
    let mut entries: Vec<String> = Vec::new();
    for line in help.lines() {
        let indent = line.len() - line.trim_start().len();
        if line.trim_start().starts_with('-') && indent <= 6 {
            entries.push(String::new());
        }
        if let Some(e) = entries.last_mut() {
            e.push(' ');
            e.push_str(line.trim());
        }
    }
    let default_of = |flag: &str| {
        let entry = entries.iter().find(|e| e.trim_start().starts_with(&format!("{flag} <"))).unwrap_or_else(|| panic!("{flag} not in demo --help"));
        shown_default(entry).unwrap_or_else(|| panic!("{flag}: no default shown in {entry:?}"))
    };
    let (hand, routine, rate, duration) = (default_of("--hand"), default_of("--routine"), default_of("--rate"), default_of("--duration"));
    let calibration = default_of("--calibration");
    // A short run of the same defaults (only the duration shortened) prints its session first.
    let o = bin().args(["demo", "--fast", "--duration", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let first = err.lines().next().unwrap();
    assert!(first.contains(&format!("a simulated {hand} right hand")), "{first} (help: --hand {hand})");
    assert!(first.contains(&format!("the {routine} routine at {rate} Hz")), "{first} (help: --routine {routine}, --rate {rate})");
    assert_eq!(duration, "20");
    assert_eq!(calibration, "all");
    assert!(err.contains("all steps: sprawl and thumb circling 14 s, thumb bending 5 s, DIP hold and curl 40 s, contact 27 s"), "{err}");
}

/// One name, one meaning: `--rate` is a frame rate in Hz wherever it appears, replay speed is
/// `--replay-speed`; the devices and profiles are TOML files everywhere.
#[test]
fn one_flag_name_means_one_thing() {
    let mut seen = 0;
    for (name, c) in commands() {
        for a in c.get_arguments() {
            let help = help_of(a);
            match a.get_long() {
                Some("rate") => {
                    seen += 1;
                    assert!(help.contains("Hz") && !help.to_lowercase().contains("speed"), "{name} --rate: {help}");
                }
                Some("replay-speed") => assert!(name == "track" || name == "view", "{name} --replay-speed"),
                Some("device" | "profile") => {
                    let v = a.get_value_names().map(|v| v.iter().map(|s| s.to_string()).collect::<Vec<_>>());
                    assert!(v.as_deref() == Some(&["FILE.toml".to_string()][..]) || name.starts_with("export") || name.starts_with("eval"), "{name} --{:?}: {v:?}", a.get_long());
                }
                _ => {}
            }
            if let Some(faults) = a.get_long().filter(|l| *l == "faults") {
                assert!(!help.contains("issue"), "{name} --{faults}: {help}");
            }
        }
    }
    assert!(seen >= 5, "--rate found in {seen} commands");
}

/// Old spellings still work without being shown: `--rate-hz` (now `--rate`) and the fault
/// preset's former name.
#[test]
fn old_spellings_are_hidden_aliases() {
    let d = std::env::temp_dir().join(format!("fingertrack-help-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let ok = |args: &[&str]| {
        let o = bin().args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let sim = d.join("sim");
    let sim = sim.to_str().unwrap();
    let err = ok(&["simulate", "--out", sim, "--faults", "issue3", "--duration", "2", "--calibration-s", "4", "--slots", "passive"]);
    assert!(err.contains("faults:"), "{err}");
    ok(&["simulate", "--out", sim, "--faults", "adverse", "--duration", "2", "--calibration-s", "4", "--slots", "passive"]);
    let profile = d.join("profile.toml");
    ok(&["calibrate", "--device", &format!("{sim}/device.toml"), "--input", &format!("{sim}/calib.dtrack"), "--out", profile.to_str().unwrap()]);
    for rate in ["--rate", "--rate-hz"] {
        ok(&["track", "--device", &format!("{sim}/device.toml"), "--profile", profile.to_str().unwrap(), "--input", &format!("{sim}/track.dtrack"), rate, "100", "--output", d.join("r.jsonl").to_str().unwrap()]);
    }
    let help = String::from_utf8_lossy(&bin().args(["track", "--help"]).output().unwrap().stdout).into_owned();
    assert!(!help.contains("rate-hz") && help.contains("--replay-speed"), "{help}");

    // eval prints its table and writes nothing unless asked.
    let cwd = d.join("cwd");
    std::fs::create_dir_all(&cwd).unwrap();
    let o = bin()
        .current_dir(&cwd)
        .args(["eval", "--truth", &format!("{sim}/truth.jsonl"), "--result", d.join("r.jsonl").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!o.stdout.is_empty());
    assert_eq!(std::fs::read_dir(&cwd).unwrap().count(), 0, "eval wrote into the working directory");
    let _ = std::fs::remove_dir_all(&d);
}

/// Concise terminal output: the demo's viewer address is on its first line and the calibration
/// is a short table before tracking starts; `--verbose` gives every step's fits, and no Rust
/// debug formatting reaches the user in either.
#[test]
fn the_demo_shows_its_viewer_first_and_a_short_calibration_report() {
    let o = bin().args(["demo", "--duration", "1", "--port", "0"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert!(lines[0].contains("open http://127.0.0.1:") && lines[0].contains("in a browser"), "{}", lines[0]);
    let before_tracking = lines.iter().position(|l| l.starts_with("2. tracking")).expect("tracking");
    assert!(before_tracking <= 14, "{before_tracking} lines before tracking:\n{err}");
    assert!(err.contains("steps: finger sprawl ✓") && err.contains("details: --verbose"), "{err}");
    let verbose = bin().args(["demo", "--fast", "--duration", "1", "--verbose"]).output().unwrap();
    let full = String::from_utf8_lossy(&verbose.stderr).into_owned();
    assert!(verbose.status.success(), "{full}");
    assert!(full.contains("DIP law:") && full.contains("coupling: PIP = "), "{full}");
    for text in [&err, &full] {
        for debug in ["Constant {", "Quadratic {", "Some(", "None", "ratio: "] {
            assert!(!text.contains(debug), "{debug:?} in:\n{text}");
        }
    }
}

/// An output that is the input (which would be truncated) or two outputs into one file are
/// refused before anything is written; the input is left as it was.
#[test]
fn an_output_that_is_the_input_is_refused() {
    let d = std::env::temp_dir().join(format!("fingertrack-paths-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let o = bin().args(["simulate", "--duration", "1", "--calibration-s", "4", "--slots", "passive", "--out"]).arg(&d).output().unwrap();
    assert!(o.status.success());
    let o = bin().args(["calibrate", "--device"]).arg(d.join("device.toml")).arg("--input").arg(d.join("calib.dtrack")).arg("--out").arg(d.join("p.toml")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let input = d.join("track.dtrack");
    let before = std::fs::read(&input).unwrap();
    let track = |outputs: &[String]| {
        let mut c = bin();
        c.args(["track", "--device"]).arg(d.join("device.toml")).arg("--profile").arg(d.join("p.toml")).arg("--input").arg(&input);
        for o in outputs {
            c.arg("--output").arg(o);
        }
        c.output().unwrap()
    };
    let same_as_input = format!("{}/./track.dtrack", d.display());
    let o = track(&[same_as_input]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("is the same file as --input") && err.lines().count() == 1, "{err}");
    let twice = d.join("r.jsonl").display().to_string();
    let o = track(&[twice.clone(), format!("{}/./r.jsonl", d.display())]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("is the same file as --output"), "{err}");
    assert_eq!(std::fs::read(&input).unwrap(), before, "the input was touched");
    assert!(!d.join("r.jsonl").exists());
    let _ = std::fs::remove_dir_all(&d);
}
