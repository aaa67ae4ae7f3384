//! Where the thumb's joint error comes from, on the blind sessions' realistic strapped hands: the
//! profile calibrated with every step, then the simulator's truth put into it one quantity at a
//! time (links, CMC, bending-plane normal, distal + offset, marker offset, all of them), and the
//! same hand with its IP hinge untwisted (`--untwisted`). Per joint (MCP, IP, tip) RMS in mm, and the thumb's
//! figure (MCP, IP and tip together) against the required motion alone.
//!
//! ```text
//! cargo run --release -p fingertrack-eval --example thumb_error -- [--seeds 201,202] [--cells as-written,rests] [--full] [--untwisted]
//! ```

use fingertrack_core::Finger;
use fingertrack_core::calibrate::calibrate;
use fingertrack_core::profile::{HandProfile, Profile};
use fingertrack_eval::blind::session::Session;
use fingertrack_eval::blind::{Case, case_id, cases, cells, record};
use fingertrack_eval::evaluate::{EvalOptions, evaluate};
use fingertrack_eval::jsonl::read_jsonl;
use fingertrack_eval::pipeline::{device_of, scenario_hand_for, settings_for, track_sim, truth_jsonl};
use fingertrack_sim::{HandKind, Realism, Rng, Scenario, SimHand, Simulation, simulate_hand};

fn scenario(case: &Case) -> Scenario {
    let s = Scenario { seed: case.seed, rate_hz: 60.0, side: case.side, calibration_s: 1.0, tracking_s: 10.0, hand: HandKind::Realistic(Realism::STRAPPED), ..Scenario::default() };
    if case.passive { s.passive() } else { s }
}

/// Thumb joint RMS (mm): MCP, IP, tip, and the three together.
fn thumb_rms(sim: &Simulation, s: &Scenario, profile: &HandProfile) -> Result<[f64; 4], String> {
    let device = device_of(sim)?;
    let result = track_sim(sim, &device, &Profile { hands: vec![profile.clone()] }, settings_for(s))?;
    let (truth, _) = read_jsonl(&String::from_utf8_lossy(&truth_jsonl(sim)));
    let (res, _) = read_jsonl(&String::from_utf8_lossy(&result));
    let ev = evaluate(&truth, &res, &EvalOptions::default());
    let th = ev.hands[0].finger(Finger::Thumb).ok_or("no thumb")?;
    let j = |k: usize| th.joint_stats(k).map_or(f64::NAN, |x| x.rms);
    Ok([j(1), j(2), j(3), th.moving_stats().map_or(f64::NAN, |x| x.rms)])
}

type Adjust = fn(&SimHand, &mut HandProfile);

fn main() {
    let mut seeds = vec![201u64, 202];
    let mut only: Option<Vec<String>> = None;
    let mut full = false;
    let mut both = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().expect("--seeds needs a value").split(',').map(|x| x.trim().parse().expect("seed")).collect(),
            "--cells" => only = Some(args.next().expect("--cells needs a value").split(',').map(str::to_string).collect()),
            "--full" => full = true,
            "--untwisted" => both = true,
            other => panic!("unknown argument {other}"),
        }
    }
    let mut all_cells = cells();
    if let Some(n) = &only {
        all_cells.retain(|c| n.iter().any(|x| x == c.name));
    }
    let variants: Vec<(&str, Adjust)> = vec![
        ("as calibrated", |_, _| {}),
        ("true links", |h, p| {
            let (t, g) = (h.thumb.unwrap(), &mut p.thumb.as_mut().unwrap().geometry);
            g.lengths[0] = t.lengths[0];
            g.lengths[1] = t.lengths[1];
        }),
        ("true CMC", |h, p| {
            let c = p.hand_in_target.inverse().compose(&h.mounting).transform_point(h.thumb.unwrap().cmc);
            p.thumb.as_mut().unwrap().geometry.cmc = c;
        }),
        ("true normal", |h, p| {
            let n = p.hand_in_target.inverse().compose(&h.mounting).transform_vector(h.thumb.unwrap().plane_normal);
            p.thumb.as_mut().unwrap().geometry.plane_normal = n;
        }),
        ("true distal+offset", |h, p| {
            let (t, g) = (h.thumb.unwrap(), &mut p.thumb.as_mut().unwrap().geometry);
            g.lengths[2] = t.lengths[2] + t.tip_offset - g.tip_offset;
        }),
        ("true offset (d+o kept)", |h, p| {
            let (t, g) = (h.thumb.unwrap(), &mut p.thumb.as_mut().unwrap().geometry);
            g.lengths[2] += g.tip_offset - t.tip_offset;
            g.tip_offset = t.tip_offset;
        }),
        ("true twist", |h, p| {
            p.thumb.as_mut().unwrap().geometry.ip_twist = h.anatomy.as_ref().unwrap().thumb.twist_deg.to_radians();
        }),
        ("true twist + links", |h, p| {
            let (t, g) = (h.thumb.unwrap(), &mut p.thumb.as_mut().unwrap().geometry);
            g.lengths[0] = t.lengths[0];
            g.lengths[1] = t.lengths[1];
            g.ip_twist = h.anatomy.as_ref().unwrap().thumb.twist_deg.to_radians();
        }),
        ("true geometry and twist", |h, p| {
            let x = p.hand_in_target.inverse().compose(&h.mounting);
            let t = h.thumb.unwrap();
            let g = &mut p.thumb.as_mut().unwrap().geometry;
            *g = fingertrack_core::thumb::ThumbGeometry { cmc: x.transform_point(t.cmc), plane_normal: x.transform_vector(t.plane_normal), ip_twist: h.anatomy.as_ref().unwrap().thumb.twist_deg.to_radians(), ..t };
        }),
        ("true geometry", |h, p| {
            let x = p.hand_in_target.inverse().compose(&h.mounting);
            let t = h.thumb.unwrap();
            let g = &mut p.thumb.as_mut().unwrap().geometry;
            *g = fingertrack_core::thumb::ThumbGeometry { cmc: x.transform_point(t.cmc), plane_normal: x.transform_vector(t.plane_normal), ..t };
        }),
    ];
    println!("| case | variant | MCP | IP | tip | thumb | × required |");
    println!("|---|---|---|---|---|---|---|");
    for case in cases(&all_cells, &seeds, full) {
        let manner = &all_cells.iter().find(|c| c.name == case.cell).unwrap().manner;
        let s = scenario(&case);
        for untwist in [false, true] {
            if untwist && !both {
                continue;
            }
            let mut hand = scenario_hand_for(&s);
            if untwist {
                hand.anatomy.as_mut().unwrap().thumb.twist_deg = 0.0;
            }
            let twist = hand.anatomy.as_ref().unwrap().thumb.twist_deg;
            let session = Session::new(&hand, manner, &mut Rng::stream(case.seed, 7001));
            let rec = record::record(&session, &s, &mut Rng::stream(case.seed, 7002));
            let sim = simulate_hand(&s, hand.clone());
            let device = device_of(&sim).unwrap();
            let hd = &device.hands[0];
            let req = match calibrate(hd, &rec.frames[..rec.required_frames]) {
                Ok((p, _)) => p,
                Err(e) => {
                    println!("| {} | required: {e} |", case_id(&case));
                    continue;
                }
            };
            let rq = thumb_rms(&sim, &s, &req).unwrap();
            let base = rq[3];
            let label = if untwist { "untwisted" } else { "twisted" };
            let rl = req.thumb.as_ref().unwrap().geometry.lengths;
            println!("| {} ({label} {twist:.1}°) | required only (metacarpal + proximal {:.1} mm) | {:.2} | {:.2} | {:.2} | {:.2} | 1.00 |", case_id(&case), rl[0] + rl[1], rq[0], rq[1], rq[2], base);
            let all = match calibrate(hd, &rec.frames) {
                Ok((p, _)) => p,
                Err(e) => {
                    println!("| {} | every step: {e} |", case_id(&case));
                    continue;
                }
            };
            let g = all.thumb.as_ref().unwrap().geometry;
            let t = hand.thumb.unwrap();
            println!(
                "|  | profile: links {:.1}/{:.1}/{:.1} off {:.2} twist {:.1}°; truth {:.1}/{:.1}/{:.1} off {:.2} twist {:.1}°; CMC {:.2} mm off |  |  |  |  |  |",
                g.lengths[0],
                g.lengths[1],
                g.lengths[2],
                g.tip_offset,
                g.ip_twist.to_degrees(),
                t.lengths[0],
                t.lengths[1],
                t.lengths[2],
                t.tip_offset,
                twist,
                (g.cmc - all.hand_in_target.inverse().compose(&hand.mounting).transform_point(t.cmc)).length()
            );
            for (name, f) in &variants {
                let mut p = all.clone();
                f(&hand, &mut p);
                let r = thumb_rms(&sim, &s, &p).unwrap();
                println!("|  | {name} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |", r[0], r[1], r[2], r[3], r[3] / base);
            }
        }
    }
}
