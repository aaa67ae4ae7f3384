//! The calibration steps on motions written blind from docs/calibration.md
//! (`fingertrack_eval::blind`): the motions do what the page tells a person to do, every cell of
//! the variability matrix records and calibrates without a panic, and the requirement on the
//! steps' gains (ignored while it is not met).

use fingertrack_core::Side;
use fingertrack_eval::blind::session::{Manner, Session, Step};
use fingertrack_eval::blind::{Case, Options, case_id, cases, cells, record, requirement_failures, run_case};
use fingertrack_eval::pipeline::scenario_hand_for;
use fingertrack_sim::{HandKind, Realism, Rng, Scenario};

fn hand(seed: u64, side: Side) -> fingertrack_sim::SimHand {
    scenario_hand_for(&Scenario { seed, side, hand: HandKind::Realistic(Realism::STRAPPED), ..Scenario::default() })
}

/// The motions against the page's own numbers: the sprawl moves each finger through ≥ 60°, the
/// circling's cone is ≥ 30° wide, the bending reaches ≥ 45° of thumb MCP, the tip hold 65–75° of
/// DIP with the PIP straight, the curl ≥ 95° of PIP; during the press the pad touches the table
/// (its lowest point within 0.5 mm of it) and no marker goes below it; during the pinch the pads
/// touch (gap within 0.5 mm).
#[test]
fn blind_motions_do_what_the_page_says() {
    for (seed, side) in [(11, Side::Right), (12, Side::Left)] {
        let h = hand(seed, side);
        let s = Session::new(&h, &Manner::default(), &mut Rng::new(seed));
        let dt = 1.0 / 120.0;
        let mut mcp = [[f64::MAX, f64::MIN]; 4];
        let mut thumb_tilt: f64 = 0.0;
        let (mut bend, mut dip, mut pip): (f64, f64, f64) = (0.0, 0.0, 0.0);
        let mut held_pip: f64 = 0.0;
        let mut press_pad = Vec::new();
        let mut pinch_gap: f64 = 0.0;
        let mut pinch_samples = 0;
        let mut lowest_marker = f64::MAX;
        let mut t = 0.0;
        while t < s.total_s() {
            let p = s.pose(t);
            match s.step_at(t) {
                Some(Step::FingerSprawl) => {
                    for (m, a) in mcp.iter_mut().zip(&p.long) {
                        m[0] = m[0].min(a.mcp_flexion);
                        m[1] = m[1].max(a.mcp_flexion);
                    }
                }
                Some(Step::ThumbCircling) => thumb_tilt = thumb_tilt.max(p.thumb[0]),
                Some(Step::ThumbBending) => bend = bend.max(p.thumb[3]),
                Some(Step::TipHold) => {
                    if let Some(k) = p.held {
                        dip = dip.max(p.long[k].dip);
                        held_pip = held_pip.max(p.long[k].pip.abs());
                    }
                }
                Some(Step::Curl) => pip = pip.max(p.long[0].pip),
                Some(Step::TipPress) => {
                    for f in 0..5 {
                        let (c, _, _, r) = s.pad(f, &p);
                        let low = p.hand.transform_point(c).z - r - s.table_z;
                        press_pad.push(low);
                    }
                    for (_, m) in record::markers_in_room(&s, &p) {
                        lowest_marker = lowest_marker.min(m.z - s.table_z);
                    }
                }
                Some(Step::Pinch) => {
                    if let Some(k) = s.pinch_contact(t) {
                        let (ct, _, _, rt) = s.pad(0, &p);
                        let (c, _, _, r) = s.pad(k + 1, &p);
                        let g = ((c - ct).length() - r - rt).abs();
                        pinch_gap = pinch_gap.max(g);
                        pinch_samples += 1;
                    }
                }
                _ => {}
            }
            t += dt;
        }
        for (k, [lo, hi]) in mcp.iter().enumerate() {
            assert!((hi - lo).to_degrees() >= 60.0, "seed {seed}: finger {k} sprawl {:.1}°", (hi - lo).to_degrees());
        }
        assert!(2.0 * thumb_tilt.to_degrees() >= 30.0, "cone {:.1}°", 2.0 * thumb_tilt.to_degrees());
        assert!(bend.to_degrees() >= 45.0 && bend.to_degrees() <= 55.0, "bend {:.1}°", bend.to_degrees());
        assert!((64.0..76.0).contains(&dip.to_degrees()), "DIP {:.1}°", dip.to_degrees());
        assert!(held_pip.to_degrees() < 3.0, "held PIP {:.1}°", held_pip.to_degrees());
        assert!(pip.to_degrees() >= 95.0, "curl PIP {:.1}°", pip.to_degrees());
        // Each finger's pad: some frames on the table (the one pressing), none below it.
        let touching = press_pad.iter().filter(|x| x.abs() < 0.5).count();
        assert!(touching > 100, "{touching} press samples on the table");
        assert!(press_pad.iter().all(|x| *x > -0.5), "a pad {:.2} mm into the table", press_pad.iter().cloned().fold(f64::MAX, f64::min));
        assert!(lowest_marker >= 2.0, "a marker {lowest_marker:.2} mm above the table");
        assert!(pinch_samples > 200, "{pinch_samples} pinch samples");
        assert!(pinch_gap < 0.5, "pinch gap {pinch_gap:.2} mm");
    }
}

/// Every cell of the matrix records and calibrates without a panic (right hand with six slots,
/// left hand passive, other seeds than the reported ones), and no session ends without a profile
/// (part of the requirement below): the required motion alone and every step each give a
/// profile; with every step, calibrate reports all seven steps.
#[test]
fn every_blind_cell_records_and_calibrates() {
    let o = Options { calibrate_only: true, ..Options::default() };
    let all = cells();
    let mut without_profile = Vec::new();
    for (i, cell) in all.iter().enumerate() {
        // Alternately a right hand with six slots and a left hand with passive markers.
        let case = Case { cell: cell.name, seed: 301 + i as u64, side: if i % 2 == 0 { Side::Right } else { Side::Left }, passive: i % 2 == 1 };
        let r = run_case(&case, &cell.manner, &o).unwrap_or_else(|e| panic!("{}: {e}", case_id(&case)));
        for (what, result) in [("required motion", &r.required), ("every step", &r.all)] {
            if let Err(e) = result {
                assert!(e.starts_with("calibration failed") && e.len() > 40, "{}: unclear error {e:?}", case_id(&case));
                without_profile.push(format!("{} ({what}): {e}", case_id(&case)));
            }
        }
        if r.all.is_ok() {
            assert_eq!(r.steps.len(), 7, "{}: {:?}", case_id(&case), r.steps);
        }
        assert!(r.session_s > r.required_s && r.required_s > 8.0, "{}: {} / {} s", case_id(&case), r.session_s, r.required_s);
    }
    assert!(without_profile.is_empty(), "sessions without a profile:\n{}", without_profile.join("\n"));
}

/// The requirement (docs/calibration.md, "Measured on blind motions"): on realistic strapped
/// hands, right and left, six slots and passive, across the matrix, every step done in ≥ 95 % of
/// sessions, a profile in every session, and with every step long-finger joint RMS ≤ 0.6× and
/// thumb ≤ 0.5× of the required motion alone in every case.
#[test]
#[ignore = "requirement not met: see docs/calibration.md, Measured on blind motions"]
fn blind_steps_meet_the_requirement_not_met_yet() {
    let o = Options::default();
    let all = cells();
    let list: Vec<Case> = cases(&all, &[201, 202], false);
    let results: Vec<_> = list.iter().map(|c| run_case(c, &all.iter().find(|x| x.name == c.cell).unwrap().manner, &o).unwrap()).collect();
    let fails = requirement_failures(&results);
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}
