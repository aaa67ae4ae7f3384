//! The layout of the simulator's sources: import circles between its top-level modules.

use fingertrack_testkit::structure::module_graph;
use std::path::Path;

/// No top-level module of the simulator imports, through others, one that imports it.
#[test]
fn no_import_circles_in_the_simulator() {
    let g = module_graph(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/src"))).unwrap();
    // The graph is read, not empty: the simulation uses the hand, the gestures their key poses.
    assert!(g.edges.contains_key(&("simulate".to_string(), "hand".to_string())), "{:?}", g.edges);
    assert!(g.edges.contains_key(&("gesture".to_string(), "key_pose".to_string())), "{:?}", g.edges);
    let circles: Vec<String> = g.circles().iter().map(ToString::to_string).collect();
    assert!(circles.is_empty(), "{}", circles.join("\n"));
}
