//! The tracker on every recorded take (testdata/leap-motion) under one marker per slot, three
//! slots of two and passive markers, with the profile made from each take's skeleton.

use fingertrack_eval::real_motion::{RMS_RATIO_BOUND, run_all, table};
use std::path::PathBuf;

fn takes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/leap-motion")
}

/// The requirement for real motion: on every take and schedule, no tip more than 25 mm off, no
/// real point dropped as a ghost (the takes have none), no point given to the wrong hand, and
/// the long-finger tip RMS within 1.5× of the same take resampled with no gaps. Not met by
/// the tracker yet (docs/accuracy.md, "Real motion (Leap Motion takes)").
#[test]
#[ignore = "requirement not met: 14 of 30 rows fail (194 tips over 25 mm off, predicted over the gaps between slots on the fastest motions; 2 real points dropped; 2 cross-hand on three-claps); docs/accuracy.md"]
fn real_motion_never_drops_a_point_nor_strays_requirement_not_met_yet() {
    let rows = run_all(&takes(), &mut |_| {}).unwrap();
    assert_eq!(rows.len(), 30, "ten takes × three schedules");
    let failing: Vec<String> = rows
        .iter()
        .filter(|r| !(r.recorded.gross == 0 && r.recorded.ghosts == 0 && r.recorded.cross_hand == 0 && r.rms_ratio() <= RMS_RATIO_BOUND))
        .map(|r| format!("{} / {}", r.take, r.schedule))
        .collect();
    assert!(failing.is_empty(), "{} rows fail:\n{}\n{}", failing.len(), failing.join("\n"), table(&rows));
}
