//! The thumb search of the simulated pinches: a thumb configuration that puts the thumb's end,
//! outer phalanx and tip marker where a pinch wants them.

use crate::hand::SimHand;
use crate::key_pose::ThumbKey;
use fingertrack_core::thumb::ThumbAngles;
use fingertrack_fit::{Damping, LmOptions, StepSolve, levenberg_marquardt};
use glam::DVec3;

/// Bounds of the thumb search (radians).
const THUMB_MCP_RANGE: (f64, f64) = (0.0, 55.0 * std::f64::consts::PI / 180.0);
const THUMB_IP_RANGE: (f64, f64) = (-10.0 * std::f64::consts::PI / 180.0, 80.0 * std::f64::consts::PI / 180.0);
const THUMB_MAX_ROTATION: f64 = 75.0 * std::f64::consts::PI / 180.0;
/// The rotation vector's components have no box of their own (the ball bounds them).
const ROTATION_FREE: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);
/// Weights of the thumb search's orientation (mm per unit of direction error) and rotation (mm/rad) residuals.
const ORIENTATION_WEIGHT_MM: f64 = 4.0;
const ROTATION_WEIGHT_MM: f64 = 3.0;

/// What a pinching thumb should reach (hand coordinates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbGoal {
    /// Where the thumb's finger end should be.
    pub tip: DVec3,
    /// The wanted outer (distal phalanx) direction and nail side (unit vectors).
    pub outer: DVec3,
    pub nail_side: DVec3,
    /// The marker of the finger pinched, and how far (mm) the thumb tip marker should be from it.
    pub partner_marker: DVec3,
    pub marker_band_mm: (f64, f64),
}

/// Finds a thumb configuration that reaches a [`ThumbGoal`], preferring small rotations of the
/// rest direction: a damped Gauss–Newton (Levenberg–Marquardt) search with a numeric Jacobian
/// over the rotation vector at the CMC, the MCP and the IP angle, from a few starts, projected
/// onto the bounds after every step ([`fingertrack_fit::levenberg_marquardt`]). Residuals: the finger-end position (mm), 4 mm × each
/// direction error, 3 mm/rad × the rotation, 3 × how far the tip-marker distance leaves its
/// band. Returns the configuration and its remaining finger-end distance to the goal (mm).
///
/// The thumb is the hand's own (its kinematics: [`SimHand::thumb_pose`]); a hand without a thumb
/// gets the rest key back, at an infinite distance.
pub fn solve_thumb(hand: &SimHand, rest: &ThumbAngles, goal: &ThumbGoal) -> (ThumbKey, f64) {
    if hand.thumb.is_none() {
        return (ThumbKey::default(), f64::INFINITY);
    }
    const N: usize = 5;
    let unpack = |x: &[f64; N]| ThumbKey { omega: DVec3::new(x[0], x[1], x[2]), mcp: x[3], ip: x[4] };
    let residual = |x: &[f64; N]| -> [f64; THUMB_RESIDUALS] { thumb_residual(hand, rest, goal, &unpack(x)) };
    let options = LmOptions {
        lambda: 1e-2,
        damping: Damping::Shifted(1e-9),
        solve: StepSolve::Elimination,
        bounds: [ROTATION_FREE, ROTATION_FREE, ROTATION_FREE, THUMB_MCP_RANGE, THUMB_IP_RANGE],
        ball: Some((0, THUMB_MAX_ROTATION)),
        max_steps: 200,
        max_trials: 10,
        min_relative_decrease: 0.0,
    };
    // Residuals and their numeric Jacobian (central differences).
    let evaluate = |x: &[f64; N], _: &mut (), _warm: bool| {
        let r = residual(x);
        let mut jac = vec![[0.0; N]; THUMB_RESIDUALS];
        for j in 0..N {
            let h = 1e-6;
            let (mut xp, mut xm) = (*x, *x);
            xp[j] += h;
            xm[j] -= h;
            let (rp, rm) = (residual(&xp), residual(&xm));
            for (i, row) in jac.iter_mut().enumerate() {
                row[j] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        (r.to_vec(), jac)
    };
    // A few starts: straight, half flexed, and flexed with the thumb turned toward the palm.
    let starts = [[0.0, 0.0, 0.0, 0.3, 0.3], [0.0, 0.0, 0.0, 0.6, 0.8], [0.3, -0.3, 0.0, 0.4, 0.5], [-0.3, 0.3, 0.0, 0.4, 0.0], [0.0, 0.0, 0.5, 0.5, 0.5]];
    let mut best: Option<([f64; N], f64)> = None;
    for start in starts {
        let found = levenberg_marquardt(start, (), false, &options, evaluate);
        if best.is_none_or(|(_, bc)| found.cost < bc) {
            best = Some((found.theta, found.cost));
        }
    }
    let (x, _) = best.expect("at least one start");
    let key = unpack(&x);
    let reached = (thumb_of(hand, &key.configuration(rest)).tip - goal.tip).length();
    (key, reached)
}

const THUMB_RESIDUALS: usize = 13;

/// The thumb pose of a hand known to have a thumb.
fn thumb_of(hand: &SimHand, cfg: &ThumbAngles) -> fingertrack_core::thumb::ThumbPose {
    hand.thumb_pose(cfg).unwrap_or_default()
}

/// The weighted residuals of [`solve_thumb`] for one configuration.
fn thumb_residual(hand: &SimHand, rest: &ThumbAngles, goal: &ThumbGoal, k: &ThumbKey) -> [f64; THUMB_RESIDUALS] {
    let p = thumb_of(hand, &k.configuration(rest));
    let e = p.tip - goal.tip;
    let v = (p.nail_direction - goal.nail_side) * ORIENTATION_WEIGHT_MM;
    let a = (p.outer_direction - goal.outer) * ORIENTATION_WEIGHT_MM;
    let o = k.omega * ROTATION_WEIGHT_MM;
    let d = (p.tip_marker - goal.partner_marker).length();
    let band = (goal.marker_band_mm.0 - d).max(0.0) + (d - goal.marker_band_mm.1).max(0.0);
    [e.x, e.y, e.z, v.x, v.y, v.z, a.x, a.y, a.z, o.x, o.y, o.z, band * 3.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::model_hand;
    use crate::rng::Rng;
    use fingertrack_core::Side;

    #[test]
    fn thumb_search_finds_a_configuration_it_was_given() {
        let hand = model_hand(Side::Right, 1.0, 6.0, [10.0, 7.0], &mut Rng::new(12));
        let (geom, rest) = (hand.thumb.unwrap(), hand.thumb_rest.unwrap());
        let thumb_forward = fingertrack_core::thumb::forward;
        let mut rng = Rng::new(13);
        for _ in 0..10 {
            // A reachable goal: forward kinematics of a random configuration inside the bounds.
            let key = ThumbKey { omega: rng.unit_vector() * rng.range(0.0, 0.8), mcp: rng.range(0.1, 0.9), ip: rng.range(0.0, 1.2) };
            let p = thumb_forward(&geom, &key.configuration(&rest));
            let goal = ThumbGoal { tip: p.tip, outer: p.outer_direction, nail_side: p.nail_direction, partner_marker: p.tip_marker + DVec3::X * 20.0, marker_band_mm: (16.0, 24.0) };
            let (found, reached) = solve_thumb(&hand, &rest, &goal);
            let q = thumb_forward(&geom, &found.configuration(&rest));
            assert_eq!((q.tip - p.tip).length(), reached);
            // The search ends at least as low as the configuration that made the goal (which
            // pays only for its rotation), and so near it: within 1.5 mm of the finger end.
            let cost = |k: &ThumbKey| thumb_residual(&hand, &rest, &goal, k).iter().map(|r| r * r).sum::<f64>();
            assert!(cost(&found) <= cost(&key) + 1e-9, "{} > {}", cost(&found), cost(&key));
            assert!(reached < 1.5, "{reached} mm");
        }
    }
}
