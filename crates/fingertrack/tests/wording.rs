//! Code, comments, names, flags and docs say what is, not how it came about: no issue numbers in
//! the repository's crates, docs, README or CI script.

use fingertrack_testkit::structure::issue_references;
use std::path::PathBuf;

#[test]
fn no_issue_numbers_in_code_or_docs() {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let hits = issue_references(&[root.join("crates"), root.join("docs")], &[root.join("README.md"), root.join(".ci/run")]).unwrap();
    // The one exception: the adverse fault preset's earlier name (the word and 3, quoted) is still
    // accepted as a `--faults` value, and tested, so that existing scripts keep working.
    let earlier_name = format!("\"{}3\"", "issue");
    let unexplained: Vec<String> = hits
        .iter()
        .filter(|(_, _, line)| !line.contains(&earlier_name))
        .map(|(path, n, line)| format!("{}:{n}: {}", path.strip_prefix(&root).unwrap_or(path).display(), line.trim()))
        .collect();
    assert!(unexplained.is_empty(), "issue numbers:\n{}", unexplained.join("\n"));
    // The scan reads the tree: the accepted old value is found where it is parsed.
    assert!(hits.iter().any(|(path, _, _)| path.ends_with("fingertrack-sim/src/spec.rs")), "{hits:?}");
}
