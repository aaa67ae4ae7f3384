//! The tracker on every recorded take (testdata/leap-motion) under one marker per slot, three
//! slots of two and passive markers, with the profile made from each take's skeleton.

use fingertrack_eval::real_motion::{Bin, RMS_RATIO_BOUND, Row, SIM_SEED, reliability_of, reliability_table, run_all, run_sims, table};
use std::path::PathBuf;

fn takes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/leap-motion")
}

/// The requirement for real motion: on every take and schedule, no tip more than 25 mm off, no
/// real point dropped as a ghost (the takes have none), no point given to the wrong hand, and
/// the long-finger tip RMS within 1.5× of the same take resampled with no gaps. Not met by
/// the tracker yet (docs/accuracy.md, "Real motion (Leap Motion takes)").
#[test]
#[ignore = "requirement not met: 14 of 30 rows fail (153 tips over 25 mm off: 130 predictions at the onset of fast motion, 21 other predictions during a gap, 2 wrong assignments; 2 cross-hand on three-claps; RMS ratio 1.63 on confidence2 three slots of two); docs/accuracy.md"]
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

/// The same requirement on our realistic simulations at speed 2 (fast fists and flicks, seed 1,
/// calibrated by the paper's motion), under the three schedules, as recorded and with dropouts
/// of 20, 40 and 80 ms of the whole stream during the fastest long-finger motion: no tip more than
/// 25 mm off, no real point dropped as a ghost, the long-finger tip RMS within 1.5× of the same
/// session with no dropout. Not met by the tracker yet (docs/accuracy.md, "Realistic simulations
/// at speed 2 with dropouts").
#[test]
#[ignore = "requirement not met: 18 of 24 rows fail (166 tips over 25 mm: 162 predictions at the onset of fast motion, mostly flicks with one marker per slot, 4 wrong assignments in a passive fist after a 40 ms dropout; 84 real points dropped on passive fists with 40 and 80 ms dropouts and passive flicks faster than the corpus); docs/accuracy.md"]
fn realistic_fast_motion_with_dropouts_never_drops_a_point_nor_strays_requirement_not_met_yet() {
    let rows = run_sims(SIM_SEED, &mut || {}).unwrap();
    assert_eq!(rows.len(), 2 * 3 * 4, "two routines × three schedules × (no dropout and three dropouts)");
    let failing: Vec<String> = rows.iter().filter(|r| !r.meets_requirement()).map(|r| format!("{} / {}", r.take, r.schedule)).collect();
    assert!(failing.is_empty(), "{} rows fail:\n{}\n{}", failing.len(), failing.join("\n"), table(&rows));
}

/// The bins of a set of rows whose share of tips within 10 mm is not their mean confidence
/// within 0.05 + 3 binomial standard errors, with the table.
fn uncalibrated_bins(rows: &[Row]) -> Vec<String> {
    let bins = reliability_of(rows);
    let mut v: Vec<String> = bins
        .iter()
        .enumerate()
        .filter(|(_, b)| !b.calibrated())
        .map(|(k, b): (usize, &Bin)| format!("bin {k}: {} reports at mean {:.3}, {:.1} % within 10 mm", b.reports, b.mean_confidence(), 100.0 * b.observed()))
        .collect();
    if !v.is_empty() {
        v.push(reliability_table(&bins));
    }
    v
}

/// Reports more than 25 mm off at a confidence above 0.3, summed over rows.
fn gross_above_0_3(rows: &[Row]) -> usize {
    rows.iter().map(|r| r.recorded.gross_above_0_3).sum()
}

/// The confidence is the probability that the tip is within 10 mm, on the recorded takes (never
/// used to fit it or choose its form): calibrated in every bin, and no finger 25 mm off reported
/// above 0.3.
#[test]
#[ignore = "requirement not met: every bin is calibrated, but 153 reports more than 25 mm off are above 0.3 (onsets of fast motion over the slot gaps); docs/accuracy.md"]
fn the_confidence_is_calibrated_on_the_recorded_takes_requirement_not_met_yet() {
    let rows = run_all(&takes(), &mut |_| {}).unwrap();
    let mut f = uncalibrated_bins(&rows);
    let gross = gross_above_0_3(&rows);
    if gross > 0 {
        f.push(format!("{gross} reports more than 25 mm off at a confidence above 0.3"));
    }
    assert!(f.is_empty(), "{}", f.join("\n"));
}

/// On the realistic simulations at speed 2 with dropouts (seed 1, not among the seeds the
/// confidence was fitted on) every reliability bin's share of tips within 10 mm is its mean
/// confidence within 0.05 + 3 binomial standard errors.
#[test]
fn the_confidence_is_calibrated_on_realistic_fast_motion() {
    let rows = run_sims(SIM_SEED, &mut || {}).unwrap();
    let bins = reliability_of(&rows);
    assert!(bins.iter().map(|b| b.reports).sum::<usize>() > 50_000, "the sessions answer most (frame, finger) pairs");
    assert!(bins[..9].iter().map(|b| b.reports).sum::<usize>() > 1_000, "the dropouts and slots give predictions across the bins");
    let f = uncalibrated_bins(&rows);
    assert!(f.is_empty(), "{}", f.join("\n"));
}

/// No finger more than 25 mm off is reported above 0.3 on the same simulations.
#[test]
#[ignore = "requirement not met: 166 reports more than 25 mm off are above 0.3 (predictions that stand still at the onset of a flick or fist; the evidence cannot tell them from the 97 % that are right); docs/accuracy.md"]
fn no_finger_25_mm_off_is_reported_above_0_3_on_realistic_fast_motion_requirement_not_met_yet() {
    let rows = run_sims(SIM_SEED, &mut || {}).unwrap();
    assert_eq!(gross_above_0_3(&rows), 0, "{}", table(&rows));
}
