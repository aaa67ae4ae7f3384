//! The layout of the simulator's sources: import circles between its top-level modules.

use fingertrack_testkit::structure::module_graph;
use std::path::Path;

/// The requirement is no import circle at all; one is known and stands: `routine` re-exports and
/// dispatches to `gesture`'s point, grasp and flick motions, and `gesture` builds on `routine`'s
/// key poses and excursions. Any other circle fails here.
#[test]
fn no_import_circles_in_the_simulator_but_gesture_routine_requirement_not_met() {
    let g = module_graph(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/src"))).unwrap();
    // The graph is read, not empty: the simulation uses the hand.
    assert!(g.edges.contains_key(&("simulate".to_string(), "hand".to_string())), "{:?}", g.edges);
    let circles = g.circles();
    let others: Vec<String> = circles.iter().filter(|c| c.modules != ["gesture", "routine"]).map(ToString::to_string).collect();
    assert!(others.is_empty(), "{}", others.join("\n"));
    for c in &circles {
        eprintln!("requirement not met: {c}");
    }
}
