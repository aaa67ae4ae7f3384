//! The peer solvers' joints as JSON Lines (docs/output.md), for `fingertrack eval --compare`:
//!
//! ```text
//! cargo run --release -p fingertrack-bench --example peers -- --out peers [--seed 1] [--rate 60] [--duration 20] [--hand model|realistic]
//! fingertrack eval --truth peers/truth.jsonl --result peers/fingertrack-ik.jsonl \
//!     --compare k=peers/k.jsonl --compare fabrik=peers/fabrik.jsonl --report peers/report
//! ```
//!
//! The session is the one `fingertrack eval suite` simulates with the same seed, rate,
//! duration and hand (`--hand`, model by default), but with passive markers (the peers need every marker in every frame; the motion and
//! the truth do not depend on the schedule), calibrated by fingertrack; each solver gets the
//! labelled markers in the calibrated hand frame (identification excluded, as in
//! BENCHMARKS.md §1). Written: `truth.jsonl`, `fingertrack-ik.jsonl`, `k.jsonl`, `fabrik.jsonl`
//! (joints only: the peers give no anatomical angles).

use fingertrack_bench::fixture::HandFixture;
use fingertrack_bench::solvers::{FabrikSolver, Fingertrack, HandSolver, KJacobian};
use fingertrack_core::output::write_jsonl;
use fingertrack_core::{Finger, RigidTransform};
use fingertrack_sim::{HandKind, Scenario, simulate};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::PathBuf;

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(out) = arg(&args, "--out").map(PathBuf::from) else {
        eprintln!("usage: peers --out DIR [--seed N] [--rate HZ] [--duration S] [--hand model|realistic]");
        std::process::exit(2);
    };
    let num = |name: &str, default: f64| arg(&args, name).map(|v| v.parse::<f64>().unwrap_or_else(|_| panic!("{name}: not a number"))).unwrap_or(default);
    let hand_name = arg(&args, "--hand").unwrap_or_else(|| "model".into());
    let Some(hand) = HandKind::from_name(&hand_name) else {
        eprintln!("--hand {hand_name:?}: expected \"model\" or \"realistic\"");
        std::process::exit(2);
    };
    let s = Scenario { seed: num("--seed", 1.0) as u64, rate_hz: num("--rate", 60.0), tracking_s: num("--duration", 20.0), hand, ..Scenario::default() }.passive();
    std::fs::create_dir_all(&out).expect("output directory");
    let fx = HandFixture::from_scenario(&s);
    let sim = simulate(&s);
    let target = fx.device.hands[0].target;
    let mut truth = Vec::new();
    for t in &sim.truth {
        write_jsonl(&mut truth, t);
    }
    std::fs::write(out.join("truth.jsonl"), truth).expect("write truth.jsonl");
    let mut solvers: Vec<(&str, Box<dyn HandSolver>)> =
        vec![("fingertrack-ik", Box::new(Fingertrack::new(&fx))), ("k", Box::new(KJacobian::new(&fx))), ("fabrik", Box::new(FabrikSolver::new(&fx)))];
    let bases: [DVec3; 5] = Finger::ALL.map(|f| match f {
        Finger::Thumb => fx.thumb_geometry().cmc,
        f => fx.long_geometry(f.long_index().expect("long finger")).mcp,
    });
    for (name, solver) in &mut solvers {
        let mut text = String::new();
        let mut k = 0;
        for (frame, t) in sim.tracking.iter().zip(&sim.truth) {
            let Some(body) = frame.body(target) else { continue };
            let pose = RigidTransform::from_dtrack(body.position, body.rotation).compose(&fx.profile.hand_in_target);
            let got = solver.hand(&fx.frames[k]);
            k += 1;
            let _ = write!(text, "{{\"frame\":{},\"ts\":{:.6},\"hands\":[{{\"name\":\"{}\",\"side\":\"{}\",\"tracked\":true,\"fingers\":{{", frame.number, t.ts.unwrap_or(0.0), fx.profile.name, fx.profile.side.name());
            for (i, f) in Finger::ALL.iter().enumerate() {
                let names = fingertrack_core::output::joint_names(*f);
                let joints = [bases[i], got[i][0], got[i][1], got[i][2]].map(|j| pose.transform_point(j));
                let _ = write!(text, "{}\"{}\":{{\"state\":\"measured\",\"joints\":{{", if i > 0 { "," } else { "" }, f.name());
                for (n, (jn, p)) in names.iter().zip(joints).enumerate() {
                    let _ = write!(text, "{}\"{jn}\":[{:.3},{:.3},{:.3}]", if n > 0 { "," } else { "" }, p.x, p.y, p.z);
                }
                text.push_str("}}");
            }
            text.push_str("}}]}\n");
        }
        std::fs::write(out.join(format!("{name}.jsonl")), text).expect("write results");
        eprintln!("{name}: {} frames, {} solves not converged", k, solver.failures());
    }
    eprintln!("written to {}", out.display());
}
