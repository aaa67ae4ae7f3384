//! Every command in the README's and docs' code blocks is a real command: each `fingertrack …`
//! line (and `cargo run --release -- …`) names existing subcommands and flags, a line without
//! placeholders parses as a whole, and the cheap ones run end to end, in document order, in a
//! temporary directory per document (with `testdata/` beside them): simulate, calibrate, track a
//! recording, import, export, eval of a result, `demo --fast`. A command runs when the files it
//! reads exist there; the README's simulated path must run completely.

use clap::Command;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn documents() -> Vec<PathBuf> {
    let mut docs = vec![root().join("README.md")];
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    pages.sort();
    docs.extend(pages);
    docs
}

/// The logical lines (continuations joined, comments dropped) of the code blocks without a
/// language or marked as a shell, with their line numbers and whether a comment says the
/// command fails (`# fails: …`, a documented error).
fn code_lines(text: &str) -> Vec<(usize, String, bool)> {
    let mut out = Vec::new();
    let mut in_block = false;
    let mut shell = false;
    let mut pending: Option<(usize, String, bool)> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if let Some(lang) = t.strip_prefix("```") {
            in_block = !in_block;
            shell = in_block && matches!(lang.trim(), "" | "sh" | "bash" | "shell" | "console");
            continue;
        }
        if !(in_block && shell) {
            continue;
        }
        let mut l = t.to_string();
        let mut fails = false;
        if let Some(c) = l.find(" #") {
            fails = l[c..].trim_start_matches([' ', '#']).starts_with("fails");
            l.truncate(c);
        }
        let continued = l.trim_end().ends_with('\\');
        let l = l.trim_end().trim_end_matches('\\').trim().to_string();
        let (n, mut acc, failing) = pending.take().unwrap_or((i + 1, String::new(), false));
        let fails = fails || failing;
        if !acc.is_empty() {
            acc.push(' ');
        }
        acc.push_str(&l);
        if continued {
            pending = Some((n, acc, fails));
        } else if !acc.is_empty() {
            out.push((n, acc, fails));
        }
    }
    out
}

/// Shell-like words: spaces separate, double or single quotes group.
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quote: Option<char> = None;
    let mut any = false;
    for ch in line.chars() {
        match (quote, ch) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), c) => cur.push(c),
            (None, '"' | '\'') => {
                quote = Some(ch);
                any = true;
            }
            (None, c) if c.is_whitespace() => {
                if !cur.is_empty() || any {
                    out.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            (None, c) => cur.push(c),
        }
    }
    if !cur.is_empty() || any {
        out.push(cur);
    }
    out
}

/// The `fingertrack` arguments of a line, if it runs fingertrack.
fn fingertrack_args(line: &str) -> Option<Vec<String>> {
    let w = words(line);
    if w.first().map(String::as_str) == Some("fingertrack") && w.len() > 1 {
        return Some(w[1..].to_vec());
    }
    if w.len() > 4 && w[0] == "cargo" && w[1] == "run" {
        let dashes = w.iter().position(|x| x == "--")?;
        // Another package's binary or an example is not the fingertrack command.
        if w[..dashes].iter().any(|x| x == "--example") || w[..dashes].windows(2).any(|p| p[0] == "-p" && p[1] != "fingertrack") {
            return None;
        }
        return Some(w[dashes + 1..].to_vec());
    }
    None
}

/// A word that stands for something the reader fills in.
fn is_placeholder(w: &str) -> bool {
    w.contains('…') || w.contains("...") || w.starts_with('[') || w.ends_with(']') || w.contains('|') || w.contains('<') || {
        let caps = w.chars().filter(|c| c.is_ascii_uppercase()).count();
        caps >= 2 && w.chars().filter(|c| c.is_ascii_alphabetic()).all(|c| c.is_ascii_uppercase() || "dtrackomljsnbvhxz".contains(c))
    }
}

/// Checks the subcommands and flags; `Err` says what is wrong.
fn check_names(cmd: &Command, args: &[String]) -> Result<(), String> {
    let mut c = cmd.clone();
    let mut path = String::from("fingertrack");
    let mut i = 0;
    while i < args.len() {
        let a = &args[i];
        if let Some(sub) = c.find_subcommand(a) {
            path = format!("{path} {a}");
            c = sub.clone();
            i += 1;
            continue;
        }
        break;
    }
    if c.has_subcommands() && !c.is_args_conflicts_with_subcommands_set() && i == 0 {
        return Err(format!("`{}`: no such subcommand", args.first().cloned().unwrap_or_default()));
    }
    for a in &args[i..] {
        let a = a.trim_start_matches('[').trim_end_matches(']');
        let Some(flag) = a.strip_prefix("--") else { continue };
        let flag = flag.split('=').next().unwrap_or(flag);
        if flag.is_empty() || flag == "help" {
            continue;
        }
        let known = c.get_arguments().any(|arg| {
            arg.get_long() == Some(flag) || arg.get_all_aliases().is_some_and(|al| al.contains(&flag))
        });
        if !known {
            return Err(format!("`{path}` has no --{flag}"));
        }
    }
    Ok(())
}

/// The files a command reads (that must exist for it to run).
fn inputs(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    for (i, a) in args.iter().enumerate() {
        if matches!(a.as_str(), "--device" | "--profile" | "--input" | "--truth" | "--result" | "--scenario")
            && let Some(v) = args.get(i + 1)
        {
            out.push(v.clone());
        }
    }
    if args.first().map(String::as_str) == Some("import")
        && let Some(f) = args.get(2)
    {
        out.push(f.clone());
    }
    out
}

/// Whether a command is cheap and self-contained enough to run here.
fn runnable(args: &[String]) -> bool {
    let live = args.iter().any(|a| a.starts_with("udp:") || a.starts_with("ws:") || a == "--live" || a == "--replay-speed");
    let first = args.first().map(String::as_str).unwrap_or("");
    let second = args.get(1).map(String::as_str).unwrap_or("");
    !live
        && match first {
            "simulate" | "calibrate" | "track" | "import" | "export" => true,
            "eval" => second.starts_with("--"),
            "demo" => args.iter().any(|a| a == "--fast"),
            _ => false,
        }
}

fn link_testdata(dir: &Path) {
    let target = root().join("testdata");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&target, dir.join("testdata")).unwrap();
    #[cfg(not(unix))]
    {
        let dst = dir.join("testdata").join("qualisys-hand");
        std::fs::create_dir_all(&dst).unwrap();
        for f in ["recording.tsv", "LICENSE", "README.md"] {
            std::fs::copy(target.join("qualisys-hand").join(f), dst.join(f)).unwrap();
        }
    }
}

#[test]
fn every_documented_command_exists_and_the_cheap_ones_run() {
    let cmd = fingertrack::run::command();
    // The checker itself finds a wrong subcommand and a wrong flag.
    let w = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
    assert!(check_names(&cmd, &w("tracks --device d.toml")).is_err());
    assert!(check_names(&cmd, &w("track --devices d.toml")).is_err());
    assert!(check_names(&cmd, &w("eval suite --rate-hz 5")).is_err());
    assert!(check_names(&cmd, &w("track --rate-hz 5 --device d.toml")).is_ok(), "a hidden alias is a flag");
    let mut problems = Vec::new();
    let mut ran = 0;
    let mut checked = 0;
    let mut ran_in_readme = Vec::new();
    for doc in documents() {
        let name = doc.strip_prefix(root()).unwrap_or(&doc).display().to_string();
        let text = std::fs::read_to_string(&doc).unwrap();
        let dir = std::env::temp_dir().join(format!("fingertrack-doc-{}-{}", std::process::id(), doc.file_stem().unwrap().to_string_lossy()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        link_testdata(&dir);
        for (line_no, line, fails) in code_lines(&text) {
            let Some(args) = fingertrack_args(&line) else { continue };
            checked += 1;
            let at = format!("{name}:{line_no}: {line}");
            if let Err(e) = check_names(&cmd, &args) {
                problems.push(format!("{at}\n    {e}"));
                continue;
            }
            if args.iter().any(|a| is_placeholder(a)) {
                continue;
            }
            let mut full = vec!["fingertrack".to_string()];
            full.extend(args.iter().cloned());
            if let Err(e) = cmd.clone().try_get_matches_from(&full) {
                problems.push(format!("{at}\n    does not parse: {}", e.to_string().lines().next().unwrap_or_default()));
                continue;
            }
            if !runnable(&args) || !inputs(&args).iter().all(|f| dir.join(f).exists()) {
                continue;
            }
            let o = std::process::Command::new(env!("CARGO_BIN_EXE_fingertrack")).args(&args).current_dir(&dir).output().unwrap();
            if fails {
                let err = String::from_utf8_lossy(&o.stderr);
                if o.status.success() || !err.lines().last().is_some_and(|l| l.starts_with("fingertrack: error: ")) {
                    problems.push(format!("{at}\n    documented to fail with a one-line reason, but: {err}"));
                }
            } else if !o.status.success() {
                problems.push(format!("{at}\n    failed: {}", String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or_default()));
            } else {
                ran += 1;
                if name == "README.md" {
                    ran_in_readme.push(args[0].clone());
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    eprintln!("{checked} documented commands checked, {ran} run; README ran: {ran_in_readme:?}");
    assert!(checked > 30, "only {checked} commands found");
    assert!(problems.is_empty(), "{} documented commands are wrong:\n{}", problems.len(), problems.join("\n"));
    for sub in ["simulate", "calibrate", "track", "import", "export"] {
        assert!(ran_in_readme.iter().any(|s| s == sub), "the README's `fingertrack {sub}` did not run: {ran_in_readme:?}");
    }
}
