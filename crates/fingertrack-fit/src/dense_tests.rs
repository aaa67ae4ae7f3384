//! The dense numerics against hand-computed values.

use crate::*;
use glam::DVec3;

#[test]
fn solve_matches_a_hand_solved_system() {
    // 2x + y − z = 8, −3x − y + 2z = −11, −2x + y + 2z = −3: x = 2, y = 3, z = −1.
    let x = solve([[2.0, 1.0, -1.0], [-3.0, -1.0, 2.0], [-2.0, 1.0, 2.0]], [8.0, -11.0, -3.0]).unwrap();
    for (got, want) in x.iter().zip([2.0, 3.0, -1.0]) {
        assert!((got - want).abs() < 1e-12, "{x:?}");
    }
    // Rank one: the second row is twice the first.
    assert!(solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 2.0]).is_none());
    // A zero first pivot needs the row swap: y = 1, x = 2.
    assert_eq!(solve([[0.0, 1.0], [1.0, 0.0]], [1.0, 2.0]), Some([2.0, 1.0]));
    assert!(solve([[f64::NAN, 0.0], [0.0, 1.0]], [1.0, 1.0]).is_none());
}

#[test]
fn inverse_matches_hand_computed_inverses() {
    // [[4, 7], [2, 6]]⁻¹ = 1/10 · [[6, −7], [−2, 4]].
    let inv = invert([[4.0, 7.0], [2.0, 6.0]]).unwrap();
    let want = [[0.6, -0.7], [-0.2, 0.4]];
    for i in 0..2 {
        for k in 0..2 {
            assert!((inv[i][k] - want[i][k]).abs() < 1e-15, "{inv:?}");
        }
    }
    // The symmetric tridiagonal [[2, −1, 0], [−1, 2, −1], [0, −1, 2]]: inverse 1/4 · [[3, 2, 1], [2, 4, 2], [1, 2, 3]].
    let m = vec![vec![2.0, -1.0, 0.0], vec![-1.0, 2.0, -1.0], vec![0.0, -1.0, 2.0]];
    let inv = invert_rows(&m).unwrap();
    let want = [[0.75, 0.5, 0.25], [0.5, 1.0, 0.5], [0.25, 0.5, 0.75]];
    for i in 0..3 {
        for k in 0..3 {
            assert!((inv[i][k] - want[i][k]).abs() < 1e-15, "{inv:?}");
        }
    }
    assert_eq!(invert_rows(&[vec![1.0, 2.0]]), None, "not square");
    assert_eq!(invert_rows(&[]), Some(vec![]));
}

/// The one singularity rule: a pivot at most PIVOT_TOLERANCE of the largest entry is zero, for
/// the inverse and the solve alike; just above it the matrix is regular.
#[test]
fn one_singularity_rule_for_inverse_and_solve() {
    let below = [[1.0, 0.0], [0.0, 0.5 * PIVOT_TOLERANCE]];
    assert!(invert(below).is_none());
    assert!(solve(below, [1.0, 1.0]).is_none());
    assert!(invert_rows(&[vec![1.0, 0.0], vec![0.0, 0.5 * PIVOT_TOLERANCE]]).is_none());
    let above = [[1.0, 0.0], [0.0, 2.0 * PIVOT_TOLERANCE]];
    let inv = invert(above).unwrap();
    assert!((inv[1][1] * 2.0 * PIVOT_TOLERANCE - 1.0).abs() < 1e-12);
    assert!(solve(above, [1.0, 1.0]).is_some());
    // The rule is relative: the same shape scaled by 1e-200 is as regular.
    let tiny = [[1e-200, 0.0], [0.0, 2e-200 * PIVOT_TOLERANCE]];
    assert!(invert(tiny).is_some() && solve(tiny, [1.0, 1.0]).is_some());
}

/// Every solve (elimination, inverse, Cholesky) under the one rule, on hand-computed cases.
/// [[4, 2], [2, 1]] is singular: its second pivot is 1 − 2·2/4 = 0. [[1, 1], [1, 1 + 2⁻³⁰]] is
/// near-singular but regular: its second pivot is 2⁻³⁰ ≈ 9.3e-10, above 1e-14 of its largest
/// entry, and with b = (2, 2 + 2⁻³⁰) the solution is x = (1, 1) exactly, the inverse
/// 2³⁰·[[1 + 2⁻³⁰, −1], [−1, 1]]. With 2⁻⁵⁰ ≈ 8.9e-16 instead, the pivot is below the rule:
/// singular for every solve.
#[test]
fn singular_and_near_singular_for_every_solve() {
    use crate::dense::cholesky_solve;
    let singular = [[4.0, 2.0], [2.0, 1.0]];
    assert!(solve(singular, [1.0, 1.0]).is_none());
    assert!(invert(singular).is_none());
    assert!(cholesky_solve(singular.as_flattened(), &[1.0, 1.0]).is_none());
    let e = 2f64.powi(-30);
    let near = [[1.0, 1.0], [1.0, 1.0 + e]];
    assert!(!is_zero_pivot(e, 1.0 + e) && is_zero_pivot(2f64.powi(-50), 1.0));
    assert_eq!(solve(near, [2.0, 2.0 + e]), Some([1.0, 1.0]));
    assert_eq!(cholesky_solve(near.as_flattened(), &[2.0, 2.0 + e]), Some(vec![1.0, 1.0]));
    let inv = invert(near).unwrap();
    let want = [[(1.0 + e) / e, -1.0 / e], [-1.0 / e, 1.0 / e]];
    for i in 0..2 {
        for k in 0..2 {
            assert!((inv[i][k] - want[i][k]).abs() <= 1e-9 * want[i][k].abs(), "{inv:?}");
        }
    }
    let below = [[1.0, 1.0], [1.0, 1.0 + 2f64.powi(-50)]];
    assert!(solve(below, [2.0, 2.0]).is_none());
    assert!(invert(below).is_none());
    assert!(cholesky_solve(below.as_flattened(), &[2.0, 2.0]).is_none());
    // Cholesky also needs positive pivots: −I is regular for elimination but not positive definite.
    let negative = [[-1.0, 0.0], [0.0, -1.0]];
    assert_eq!(solve(negative, [1.0, 2.0]), Some([-1.0, -2.0]));
    assert!(cholesky_solve(negative.as_flattened(), &[1.0, 2.0]).is_none());
    assert!(cholesky_solve(&[f64::NAN], &[1.0]).is_none() && cholesky_solve(&[f64::INFINITY], &[1.0]).is_none());
}

#[test]
fn normal_equations_and_median_by_hand() {
    // Rows (1, 0), (1, 1), (1, 2) with residuals 1, 2, 4: JᵀJ = [[3, 3], [3, 5]], Jᵀe = (7, 10).
    let (h, g) = normal_equations(&[1.0, 2.0, 4.0], &[[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]]);
    assert_eq!(h, [[3.0, 3.0], [3.0, 5.0]]);
    assert_eq!(g, [7.0, 10.0]);
    assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
    assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 3.0, "upper middle");
    assert_eq!(median(&mut []), 0.0);
}

/// Fitting a line y = a + b·x to (−1, −1), (0, 1), (1, 3) within bounds: unbounded it finds a = 1,
/// b = 2 exactly; with b held at 1.5 (equal bounds) the best a is mean(y − 1.5 x) = 1; with
/// a ≤ 0.5 (Σx = 0, so a and b do not interact) the best is a = 0.5, b = 2.
#[test]
fn bounded_lm_finds_hand_computed_minima() {
    let data = [(-1.0, -1.0), (0.0, 1.0), (1.0, 3.0)];
    let residuals = |th: &[f64; 2], calls: &mut usize, _warm: bool| {
        *calls += 1;
        let e: Vec<f64> = data.iter().map(|(x, y)| th[0] + th[1] * x - y).collect();
        let j: Vec<[f64; 2]> = data.iter().map(|(x, _)| [1.0, *x]).collect();
        (e, j)
    };
    let free = [(-10.0, 10.0), (-10.0, 10.0)];
    let (th, calls, cost) = minimize_bounded([0.0, 0.0], &free, 0usize, false, residuals);
    assert!((th[0] - 1.0).abs() < 1e-9 && (th[1] - 2.0).abs() < 1e-9 && cost < 1e-15, "{th:?} {cost}");
    assert!(calls > 1);
    let (th, _, _) = minimize_bounded([0.0, 1.5], &[(-10.0, 10.0), (1.5, 1.5)], 0usize, false, residuals);
    assert!((th[0] - 1.0).abs() < 1e-9 && th[1] == 1.5, "{th:?}");
    let (th, _, cost) = minimize_bounded([0.0, 0.0], &[(-10.0, 0.5), (-10.0, 10.0)], 0usize, false, residuals);
    assert!((th[0] - 0.5).abs() < 1e-9 && (th[1] - 2.0).abs() < 1e-9, "{th:?}");
    // Every residual is a − 1 = −0.5: cost 0.75.
    assert!((cost - 0.75).abs() < 1e-9, "{cost}");
}

/// The centre SDs against hand-computed values: a full circle of n points, radius r:
/// Σ u uᵀ − b bᵀ/n = n/2 in the plane (b = 0), n along the normal, so SD = σ √(2/n); a
/// sphere's centre from points spread evenly over it (± on three axes): Σ u uᵀ = n/3 I.
#[test]
fn centre_sd_matches_hand_computed_values() {
    let n = 360;
    let pts: Vec<DVec3> = (0..n)
        .map(|i| {
            let a = (i as f64).to_radians();
            DVec3::new(50.0 * a.cos(), 50.0 * a.sin(), 0.0)
        })
        .collect();
    let c = fit_circle_3d(&pts).unwrap();
    let sd = circle_centre_sd(&pts, &c, 0.3);
    assert!((sd - 0.3 * (2.0 / n as f64).sqrt()).abs() < 1e-9, "{sd}");
    let axes = [DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z];
    let sphere: Vec<DVec3> = (0..60).map(|i| axes[i % 6] * 40.0).collect();
    let sd = sphere_centre_sd(&[&sphere], DVec3::ZERO, 0.3);
    assert!((sd - 0.3 / (60.0f64 / 3.0).sqrt()).abs() < 1e-9, "{sd}");
    // All points in one direction: nothing determines the centre along it.
    let line: Vec<DVec3> = (0..10).map(|_| DVec3::X * 40.0).collect();
    assert_eq!(sphere_centre_sd(&[&line], DVec3::ZERO, 0.3), f64::INFINITY);
}

/// A plane normal's SD: points at (±s, 0, 0) and (0, ±s, 0) (four of each, equal numbers)
/// have in-plane variances s²/2 on both axes, so SD = plane_rms / (√n · s/√2).
#[test]
fn plane_normal_sd_by_hand() {
    let s = 40.0;
    let pts: Vec<DVec3> = (0..16).map(|i| [DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y][i % 4] * s).collect();
    let c = Circle3 { center: DVec3::ZERO, normal: DVec3::Z, radius: s, rms: 0.1, plane_rms: 0.1, arc_deg: 360.0 };
    let sd = plane_normal_sd(&pts, &c);
    assert!((sd - 0.1 / (4.0 * s / 2f64.sqrt())).abs() < 1e-12, "{sd}");
}
