//! The layout of core's sources: no import circles between its top-level modules, no file over
//! 800 lines, a module doc at the top of every file.

use fingertrack_testkit::structure::{files_without_module_doc, long_files, module_graph};
use std::path::Path;

/// The longest a source file of core may be (lines).
const MAX_FILE_LINES: usize = 800;

fn src() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/src"))
}

#[test]
fn no_import_circles_between_cores_modules() {
    let g = module_graph(src()).unwrap();
    // The graph is read, not empty: the tracker uses the kinematics.
    assert!(g.edges.contains_key(&("tracker".to_string(), "long_finger".to_string())), "{:?}", g.edges);
    let circles = g.circles();
    assert!(circles.is_empty(), "{}", circles.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n"));
}

#[test]
fn no_file_of_core_is_over_800_lines() {
    let long = long_files(src(), MAX_FILE_LINES).unwrap();
    assert!(long.is_empty(), "over {MAX_FILE_LINES} lines: {long:?}");
}

#[test]
fn every_file_of_core_says_its_job_in_a_module_doc() {
    let missing = files_without_module_doc(src()).unwrap();
    assert!(missing.is_empty(), "no `//!` module doc on the first line: {missing:?}");
}
