//! Checks of a crate's source layout, read from its `src/` directory: the graph of its top-level
//! modules (which module's code names which other's) and its circles, long files, and files
//! without a module doc.
//!
//! A top-level module is `src/NAME.rs` together with everything under `src/NAME/`. Module `A`
//! uses module `B` when code in `A` names a path `crate::B…`, or `super::…` that climbs out of `A`
//! to `B…`; a root item re-exported by `lib.rs` (`pub use B::Item`, or an inline
//! `pub mod alias { pub use crate::B::… }`) counts as `B`. Comments and string literals are not
//! code. `use super::…` inside an inline module (a file's `mod tests`) is read as if it were the
//! file's own, which can only add an edge the file already has or one to itself.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// One use of a module by another, with where it was seen.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Edge {
    pub from: String,
    pub to: String,
    /// The first place seen, `path:line` relative to the crate's `src/`.
    pub at: String,
}

/// The top-level modules of a crate and the uses between them.
#[derive(Clone, Debug, Default)]
pub struct ModuleGraph {
    pub modules: BTreeSet<String>,
    /// By `(from, to)`: the first place seen.
    pub edges: BTreeMap<(String, String), String>,
}

/// A set of modules that reach each other (a strongly connected component of two or more), with
/// the edges between them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Circle {
    pub modules: Vec<String>,
    pub edges: Vec<Edge>,
}

impl fmt::Display for Circle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "import circle among {}:", self.modules.join(", "))?;
        for e in &self.edges {
            write!(f, "\n  {} uses {} ({})", e.from, e.to, e.at)?;
        }
        Ok(())
    }
}

/// Every `.rs` file under `dir`, sorted.
pub fn rust_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)? {
            let p = entry?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// `text` with comments and the contents of string and character literals blanked (line breaks
/// kept, so line numbers stay).
pub fn code_only(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('"') || next == Some('#')) && (i == 0 || !(b[i - 1].is_alphanumeric() || b[i - 1] == '_')) {
            // Raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            for _ in i..=j {
                out.push(' ');
            }
            i = j + 1;
            while i < b.len() {
                if b[i] == '"' && (0..hashes).all(|h| b.get(i + 1 + h) == Some(&'#')) {
                    for _ in 0..=hashes {
                        out.push(' ');
                    }
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(b[i]));
                i += 1;
            }
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < b.len() {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' && (next == Some('\\') && b.get(i + 3) == Some(&'\'') || b.get(i + 2) == Some(&'\'')) {
            // A character literal ('x', '\n'); a lifetime ('a) is left alone.
            let end = if next == Some('\\') { i + 3 } else { i + 2 };
            for _ in i..=end {
                out.push(' ');
            }
            i = end + 1;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The first path segments named at `s` (after `crate::` or `super::`): one identifier, or the
/// first segment of each entry of a `{…}` group.
fn first_segments(s: &str) -> Vec<String> {
    let s = s.trim_start();
    if let Some(group) = s.strip_prefix('{') {
        let mut out = Vec::new();
        let mut depth = 0;
        let mut entry_start = true;
        let mut chars = group.char_indices().peekable();
        while let Some((k, c)) = chars.next() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => break,
                '}' => depth -= 1,
                ',' if depth == 0 => entry_start = true,
                c if entry_start && depth == 0 && is_ident(c) => {
                    let id: String = group[k..].chars().take_while(|c| is_ident(*c)).collect();
                    for _ in 1..id.chars().count() {
                        chars.next();
                    }
                    out.push(id);
                    entry_start = false;
                }
                c if !c.is_whitespace() => entry_start = false,
                _ => {}
            }
        }
        out
    } else {
        let id: String = s.chars().take_while(|c| is_ident(*c)).collect();
        if id.is_empty() { Vec::new() } else { vec![id] }
    }
}

/// The top-level module a file of `src/` belongs to (`None` for `lib.rs` and `main.rs`), and its
/// depth below the crate root (1 for `src/a.rs` and `src/a/mod.rs`, 2 for `src/a/b.rs`, …).
fn module_of(src: &Path, file: &Path) -> Option<(String, usize)> {
    let rel = file.strip_prefix(src).ok()?;
    let parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let first = parts.first()?;
    if parts.len() == 1 {
        let stem = first.strip_suffix(".rs")?;
        return (stem != "lib" && stem != "main").then(|| (stem.to_string(), 1));
    }
    let depth = if parts.last().is_some_and(|p| p == "mod.rs") { parts.len() - 1 } else { parts.len() };
    Some((first.clone(), depth))
}

/// Reads the module graph of the crate whose sources are in `src`.
pub fn module_graph(src: &Path) -> std::io::Result<ModuleGraph> {
    let files = rust_files(src)?;
    let mut g = ModuleGraph::default();
    for f in &files {
        if let Some((m, _)) = module_of(src, f) {
            g.modules.insert(m);
        }
    }
    // Root names that stand for a module: re-exported items and inline alias modules of lib.rs.
    let mut root_names: BTreeMap<String, String> = BTreeMap::new();
    let lib = src.join("lib.rs");
    if lib.exists() {
        let code = code_only(&std::fs::read_to_string(&lib)?);
        let mut rest = code.as_str();
        while let Some(k) = rest.find("pub use ") {
            rest = &rest[k + 8..];
            let path = rest.trim_start().trim_start_matches("crate::");
            let m: String = path.chars().take_while(|c| is_ident(*c)).collect();
            if g.modules.contains(&m) {
                let after = &path[m.len()..];
                if let Some(items) = after.strip_prefix("::") {
                    for item in first_segments(items) {
                        root_names.entry(item).or_insert_with(|| m.clone());
                    }
                    // `as` renames: `Item as Alias`.
                    let group_end = items.find(';').unwrap_or(items.len());
                    let words: Vec<&str> = items[..group_end].split(|c: char| !is_ident(c)).filter(|w| !w.is_empty()).collect();
                    for w in words.windows(3).filter(|w| w[1] == "as") {
                        root_names.entry(w[2].to_string()).or_insert_with(|| m.clone());
                    }
                }
            }
        }
        let mut rest = code.as_str();
        while let Some(k) = rest.find("pub mod ") {
            rest = &rest[k + 8..];
            let name: String = rest.chars().take_while(|c| is_ident(*c)).collect();
            let after = rest[name.len()..].trim_start();
            if let Some(body) = after.strip_prefix('{')
                && let Some(p) = body.find("crate::")
                && let Some(end) = body.find('}')
                && p < end
            {
                let target: String = body[p + 7..].chars().take_while(|c| is_ident(*c)).collect();
                if g.modules.contains(&target) {
                    root_names.insert(name, target);
                }
            }
        }
    }
    let resolve = |seg: &str| -> Option<String> {
        if g.modules.contains(seg) {
            Some(seg.to_string())
        } else {
            root_names.get(seg).cloned()
        }
    };
    let mut edges = BTreeMap::new();
    for f in &files {
        let Some((from, depth)) = module_of(src, f) else { continue };
        let code = code_only(&std::fs::read_to_string(f)?);
        let rel = f.strip_prefix(src).unwrap_or(f).display().to_string();
        for (n, line) in code.lines().enumerate() {
            let mut targets = Vec::new();
            let mut k = 0;
            while k < line.len() {
                let rest = &line[k..];
                let preceded = line[..k].chars().next_back().is_some_and(is_ident);
                if !preceded && rest.starts_with("crate::") {
                    targets.extend(first_segments(&rest[7..]));
                    k += 7;
                } else if !preceded && rest.starts_with("super::") {
                    let mut levels = 0;
                    let mut r = rest;
                    while let Some(t) = r.strip_prefix("super::") {
                        levels += 1;
                        r = t;
                    }
                    if levels >= depth {
                        targets.extend(first_segments(r));
                    }
                    k += 7 * levels;
                } else {
                    k += rest.chars().next().map_or(1, char::len_utf8);
                }
            }
            for t in targets.iter().filter_map(|t| resolve(t)) {
                if t != from {
                    edges.entry((from.clone(), t)).or_insert_with(|| format!("{rel}:{}", n + 1));
                }
            }
        }
    }
    g.edges = edges;
    Ok(g)
}

impl ModuleGraph {
    /// The circles: strongly connected components of two or more modules (Tarjan), in name order.
    pub fn circles(&self) -> Vec<Circle> {
        let names: Vec<&String> = self.modules.iter().collect();
        let index_of: BTreeMap<&String, usize> = names.iter().enumerate().map(|(i, n)| (*n, i)).collect();
        let mut adj = vec![Vec::new(); names.len()];
        for (from, to) in self.edges.keys() {
            if let (Some(&a), Some(&b)) = (index_of.get(from), index_of.get(to)) {
                adj[a].push(b);
            }
        }
        struct Tarjan<'a> {
            adj: &'a [Vec<usize>],
            index: Vec<Option<usize>>,
            low: Vec<usize>,
            on_stack: Vec<bool>,
            stack: Vec<usize>,
            next: usize,
            out: Vec<Vec<usize>>,
        }
        impl Tarjan<'_> {
            fn visit(&mut self, v: usize) {
                self.index[v] = Some(self.next);
                self.low[v] = self.next;
                self.next += 1;
                self.stack.push(v);
                self.on_stack[v] = true;
                for k in 0..self.adj[v].len() {
                    let w = self.adj[v][k];
                    match self.index[w] {
                        None => {
                            self.visit(w);
                            self.low[v] = self.low[v].min(self.low[w]);
                        }
                        Some(iw) if self.on_stack[w] => self.low[v] = self.low[v].min(iw),
                        Some(_) => {}
                    }
                }
                if Some(self.low[v]) == self.index[v] {
                    let mut comp = Vec::new();
                    while let Some(w) = self.stack.pop() {
                        self.on_stack[w] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    if comp.len() > 1 {
                        comp.sort();
                        self.out.push(comp);
                    }
                }
            }
        }
        let n = names.len();
        let mut t = Tarjan { adj: &adj, index: vec![None; n], low: vec![0; n], on_stack: vec![false; n], stack: Vec::new(), next: 0, out: Vec::new() };
        for v in 0..n {
            if t.index[v].is_none() {
                t.visit(v);
            }
        }
        let mut circles: Vec<Circle> = t
            .out
            .into_iter()
            .map(|comp| {
                let members: BTreeSet<&String> = comp.iter().map(|&i| names[i]).collect();
                let edges = self
                    .edges
                    .iter()
                    .filter(|((a, b), _)| members.contains(a) && members.contains(b))
                    .map(|((a, b), at)| Edge { from: a.clone(), to: b.clone(), at: at.clone() })
                    .collect();
                Circle { modules: members.into_iter().cloned().collect(), edges }
            })
            .collect();
        circles.sort_by(|a, b| a.modules.cmp(&b.modules));
        circles
    }
}

/// The files under `dir` with more than `max_lines` lines, with their line counts.
pub fn long_files(dir: &Path, max_lines: usize) -> std::io::Result<Vec<(PathBuf, usize)>> {
    let mut out = Vec::new();
    for f in rust_files(dir)? {
        let n = std::fs::read_to_string(&f)?.lines().count();
        if n > max_lines {
            out.push((f, n));
        }
    }
    Ok(out)
}

/// The files under `dir` whose first line (after inner attributes such as `#![cfg(test)]`) is not
/// a module doc (`//!` and some words).
pub fn files_without_module_doc(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for f in rust_files(dir)? {
        let text = std::fs::read_to_string(&f)?;
        if !text.lines().find(|l| !l.starts_with("#![")).is_some_and(|l| l.starts_with("//!") && l.len() > 4) {
            out.push(f);
        }
    }
    Ok(out)
}

/// Every `issue N` (also `issue #N`, `Issue N`) in the text files under `dirs` and in `files`:
/// `(path, line number, line)`. Text files are those ending in `.rs`, `.md`, `.toml`, `.py`,
/// `.js`, `.html`, `.sh` or named `run`; `target` directories are skipped.
pub fn issue_references(dirs: &[PathBuf], files: &[PathBuf]) -> std::io::Result<Vec<(PathBuf, usize, String)>> {
    let text_file = |p: &Path| {
        p.extension().and_then(|e| e.to_str()).is_some_and(|e| ["rs", "md", "toml", "py", "js", "html", "sh"].contains(&e)) || p.file_name().is_some_and(|n| n == "run")
    };
    let mut all: Vec<PathBuf> = files.to_vec();
    let mut stack: Vec<PathBuf> = dirs.to_vec();
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)? {
            let p = entry?.path();
            if p.is_dir() {
                if !p.file_name().is_some_and(|n| n == "target" || n == "node_modules") {
                    stack.push(p);
                }
            } else if text_file(&p) {
                all.push(p);
            }
        }
    }
    all.sort();
    let mut out = Vec::new();
    for f in all {
        let Ok(text) = std::fs::read_to_string(&f) else { continue };
        for (n, line) in text.lines().enumerate() {
            if has_issue_number(line) {
                out.push((f.clone(), n + 1, line.to_string()));
            }
        }
    }
    Ok(out)
}

/// Whether `line` holds `issue` followed by an optional space or `#` and a digit (any case).
fn has_issue_number(line: &str) -> bool {
    let lower = line.to_ascii_lowercase();
    let b = lower.as_bytes();
    lower.match_indices("issue").any(|(k, _)| {
        if k > 0 && b[k - 1].is_ascii_alphabetic() {
            return false;
        }
        let mut j = k + 5;
        if matches!(b.get(j), Some(b' ' | b'#')) {
            j += 1;
        }
        if b.get(j) == Some(&b'#') {
            j += 1;
        }
        b.get(j).is_some_and(u8::is_ascii_digit)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue_numbers_are_found_in_any_spelling_and_nothing_else() {
        // Spelt apart here, so that this file holds no reference itself.
        let w = "issue";
        for hit in [format!("see {w} 16"), format!("Is{} #3", &w[2..]), format!("({w}3)"), format!("{}#12", w.to_uppercase())] {
            assert!(has_issue_number(&hit), "{hit}");
        }
        for miss in ["an issue of 3 mm", "issues 4", "issue", "tissue 4"] {
            assert!(!has_issue_number(miss), "{miss}");
        }
    }

    fn scratch(files: &[(&str, &str)]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("fingertrack-structure-{}-{}", std::process::id(), files.len()));
        let _ = std::fs::remove_dir_all(&dir);
        for (path, text) in files {
            let p = dir.join(path);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        dir
    }

    #[test]
    fn a_circle_through_a_re_export_and_a_submodule_is_found_and_comments_are_not_code() {
        let src = scratch(&[
            ("lib.rs", "pub mod a;\npub mod b;\npub mod c;\npub use b::{Thing, Other as Renamed};\n"),
            ("a.rs", "//! A.\nuse crate::Thing;\n// use crate::c::X;\nconst S: &str = \"crate::c::Y\";\n"),
            ("b.rs", "//! B.\nmod inner;\n"),
            ("b/inner.rs", "//! Inner.\nuse super::super::{a::Item, c};\nuse super::Local;\n"),
            ("c.rs", "//! C.\n"),
        ]);
        let g = module_graph(&src).unwrap();
        assert_eq!(g.edges.keys().cloned().collect::<Vec<_>>(), [("a".into(), "b".into()), ("b".into(), "a".into()), ("b".into(), "c".into())]);
        let circles = g.circles();
        assert_eq!(circles.len(), 1);
        assert_eq!(circles[0].modules, ["a", "b"]);
        assert_eq!(circles[0].edges[0].at, "a.rs:2");
        assert_eq!(circles[0].edges[1].at, format!("b{}inner.rs:2", std::path::MAIN_SEPARATOR));
        let _ = std::fs::remove_dir_all(&src);
    }

    #[test]
    fn a_chain_without_a_way_back_is_no_circle() {
        let src = scratch(&[
            ("lib.rs", "pub mod a;\npub mod b;\npub mod c;\n"),
            ("a.rs", "use crate::b::X;\n"),
            ("b.rs", "fn f() { let c = '\"'; }\n"),
            ("c.rs", "#![cfg(test)]\n//! Tests of a.\n"),
        ]);
        let g = module_graph(&src).unwrap();
        assert_eq!(g.edges.len(), 1);
        assert!(g.circles().is_empty());
        let missing = files_without_module_doc(&src).unwrap();
        assert_eq!(missing.iter().map(|p| p.file_name().unwrap().to_str().unwrap()).collect::<Vec<_>>(), ["a.rs", "b.rs", "lib.rs"]);
        let _ = std::fs::remove_dir_all(&src);
    }
}
