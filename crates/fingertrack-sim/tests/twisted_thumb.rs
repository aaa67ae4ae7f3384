//! Core's twisted thumb against the simulator's own twisted thumb chain (`anatomy.rs`, which
//! turns its hinges in its own order): the same joints from the same angles, and core's inverse
//! kinematics with the hand's twist recovering the simulator's joints from its two markers, on
//! right and left realistic hands over the thumb's range of motion.

use fingertrack_core::Side;
use fingertrack_core::thumb::{ThumbAngles, ThumbGeometry, ThumbIkSeed, forward, inverse};
use fingertrack_sim::{Realism, Rng, realistic_hand};

#[test]
fn core_twisted_thumb_is_the_simulators_and_its_inverse_recovers_it() {
    let mut worst_planar = 0.0f64;
    for seed in 1..=6u64 {
        for side in [Side::Right, Side::Left] {
            let hand = realistic_hand(side, 1.0, 6.0, [10.0, 7.0], Realism::FULL, &mut Rng::new(seed));
            let twist = hand.anatomy.as_ref().unwrap().thumb.twist_deg;
            assert!(twist.abs() > 3.0, "seed {seed}: twist {twist}");
            let sim_geometry = hand.thumb.unwrap();
            let core = ThumbGeometry { ip_twist: twist.to_radians(), ..sim_geometry };
            let rest = hand.thumb_rest.unwrap();
            let mut seed_state = ThumbIkSeed::default();
            let mut planar_state = ThumbIkSeed::default();
            for mcp in [0.0, 10.0, 25.0, 40.0, 55.0] {
                for ip in [-10.0, 0.0, 20.0, 45.0, 70.0] {
                    let cfg = ThumbAngles { mcp: f64::to_radians(mcp), ip: f64::to_radians(ip), ..rest };
                    let sim = hand.thumb_pose(&cfg).unwrap();
                    let ours = forward(&core, &cfg);
                    for (a, b) in [(ours.mcp, sim.mcp), (ours.ip, sim.ip), (ours.tip, sim.tip), (ours.tip_marker, sim.tip_marker), (ours.nail_marker, sim.nail_marker)] {
                        assert!((a - b).length() < 1e-9, "seed {seed} {side:?} MCP {mcp}° IP {ip}°: {a} vs {b}");
                    }
                    let s = inverse(&core, sim.tip_marker, sim.nail_marker, &mut seed_state).unwrap();
                    // At MCP 0° the MCP is where the two links' spheres just touch: an IP off by
                    // ε moves it by about √(2·link·ε), so 1e-3 mm there is an IP within 1e-8 mm.
                    for (a, b, joint) in [(s.pose.mcp, sim.mcp, "MCP"), (s.pose.ip, sim.ip, "IP"), (s.pose.tip, sim.tip, "tip")] {
                        assert!((a - b).length() < if mcp == 0.0 && joint == "MCP" { 1e-3 } else { 1e-6 }, "seed {seed} {side:?} MCP {mcp}° IP {ip}°: {joint} {:.2e} mm off", (a - b).length());
                    }
                    let p = inverse(&sim_geometry, sim.tip_marker, sim.nail_marker, &mut planar_state).unwrap();
                    worst_planar = worst_planar.max((p.pose.mcp - sim.mcp).length());
                }
            }
        }
    }
    // The planar model on the same markers: the MCP several millimetres off somewhere.
    assert!(worst_planar > 2.0, "planar thumb's worst MCP error {worst_planar:.2} mm");
    eprintln!("planar thumb on twisted hands: worst MCP error {worst_planar:.2} mm (twisted model: < 1e-6 mm, 1e-3 mm at MCP 0°)");
}
