//! The Levenberg–Marquardt driver against problems whose minimisers are known by hand.

use crate::*;

/// Options with a generous step budget and no early stop, for convergence tests.
fn patient<const N: usize>() -> LmOptions<N> {
    LmOptions { max_steps: 500, min_relative_decrease: 0.0, ..LmOptions::new() }
}

/// Rosenbrock's function (1 − x)² + 100 (y − x²)² as the residuals (10 (y − x²), 1 − x): its one
/// minimum is (1, 1) with cost 0, reached from the classic start (−1.2, 1) along the curved valley.
#[test]
fn rosenbrock_from_the_classic_start_reaches_one_one() {
    let rosenbrock = |th: &[f64; 2], _: &mut (), _: bool| {
        let (x, y) = (th[0], th[1]);
        (vec![10.0 * (y - x * x), 1.0 - x], vec![[-20.0 * x, 10.0], [-1.0, 0.0]])
    };
    for (damping, solve) in [(Damping::Floored(1e-9), StepSolve::Inverse), (Damping::Shifted(1e-9), StepSolve::Elimination)] {
        let options = LmOptions { damping, solve, ..patient() };
        let r = levenberg_marquardt([-1.2, 1.0], (), false, &options, rosenbrock);
        assert!((r.theta[0] - 1.0).abs() < 1e-6 && (r.theta[1] - 1.0).abs() < 1e-6, "{damping:?}: {:?}", r.theta);
        assert!(r.cost < 1e-12, "{}", r.cost);
        assert!(r.steps > 5, "the valley takes several steps: {}", r.steps);
    }
}

/// y = a·exp(b·t) through exact samples of a = 2, b = −0.5: the minimiser is (2, −0.5), cost 0.
#[test]
fn an_exponential_fit_recovers_its_parameters() {
    let t: Vec<f64> = (0..8).map(|i| i as f64 * 0.5).collect();
    let y: Vec<f64> = t.iter().map(|t| 2.0 * (-0.5 * t).exp()).collect();
    let model = |th: &[f64; 2], _: &mut (), _: bool| {
        let e = t.iter().zip(&y).map(|(t, y)| th[0] * (th[1] * t).exp() - y).collect();
        let j = t.iter().map(|t| [(th[1] * t).exp(), th[0] * t * (th[1] * t).exp()]).collect();
        (e, j)
    };
    let r = levenberg_marquardt([1.0, 0.0], (), false, &patient(), model);
    assert!((r.theta[0] - 2.0).abs() < 1e-9 && (r.theta[1] + 0.5).abs() < 1e-9, "{:?}", r.theta);
}

/// Nearest point of the unit ball to c = (3, 4, 0) is c/|c| = (0.6, 0.8, 0), at cost (5 − 1)² = 16;
/// the fourth parameter wants 2 but its box ends at 1.5 (cost 0.25 more).
#[test]
fn the_ball_and_the_box_hold_an_optimum_on_their_boundary() {
    let c = [3.0, 4.0, 0.0, 2.0];
    let distance = |th: &[f64; 4], _: &mut (), _: bool| {
        let e = (0..4).map(|k| th[k] - c[k]).collect();
        let j = (0..4).map(|k| std::array::from_fn(|a| if a == k { 1.0 } else { 0.0 })).collect();
        (e, j)
    };
    let mut bounds = [(f64::NEG_INFINITY, f64::INFINITY); 4];
    bounds[3] = (-1.5, 1.5);
    let options = LmOptions { bounds, ball: Some((0, 1.0)), ..patient() };
    let r = levenberg_marquardt([0.0; 4], (), false, &options, distance);
    let want = [0.6, 0.8, 0.0, 1.5];
    for (got, want) in r.theta.iter().zip(want) {
        assert!((got - want).abs() < 1e-12, "{:?}", r.theta);
    }
    assert!((r.cost - 16.25).abs() < 1e-9, "{}", r.cost);
    // Without the ball the first three reach c itself.
    let r = levenberg_marquardt([0.0; 4], (), false, &LmOptions { ball: None, ..options }, distance);
    assert!((r.theta[0] - 3.0).abs() < 1e-9 && (r.theta[1] - 4.0).abs() < 1e-9 && r.theta[3] == 1.5, "{:?}", r.theta);
}

/// One step of r = x − 3 from 0 (JᵀJ = 1, Jᵀr = −3) with λ = 1e-3 and the shifted damping
/// λ(1 + 0): δ = 3 / 1.001. The step budget of one stops there.
#[test]
fn one_step_is_the_damped_gauss_newton_step() {
    let line = |th: &[f64; 1], _: &mut (), _: bool| (vec![th[0] - 3.0], vec![[1.0]]);
    for solve in [StepSolve::Elimination, StepSolve::Inverse] {
        let options = LmOptions { damping: Damping::Shifted(0.0), solve, max_steps: 1, ..LmOptions::new() };
        let r = levenberg_marquardt([0.0], (), false, &options, line);
        assert_eq!(r.steps, 1);
        assert!((r.theta[0] - 3.0 / 1.001).abs() < 1e-14, "{solve:?}: {}", r.theta[0]);
    }
}

/// A parameter the residuals do not see: without a shift its damped row is zero, the system is
/// singular (the one rule, PIVOT_TOLERANCE), every trial is refused and the start comes back; the
/// floored damping keeps it where it is while the other parameter reaches its minimum 3.
#[test]
fn a_singular_damped_system_is_a_refused_trial() {
    let blind = |th: &[f64; 2], calls: &mut usize, _: bool| {
        *calls += 1;
        (vec![th[0] - 3.0], vec![[1.0, 0.0]])
    };
    let options = LmOptions { damping: Damping::Shifted(0.0), ..LmOptions::new() };
    let r = levenberg_marquardt([0.0, 7.0], 0usize, false, &options, blind);
    assert_eq!((r.theta, r.steps, r.state), ([0.0, 7.0], 0, 1), "only the start was evaluated");
    let r = levenberg_marquardt([0.0, 7.0], 0usize, false, &patient(), blind);
    assert!((r.theta[0] - 3.0).abs() < 1e-9 && r.theta[1] == 7.0, "{:?}", r.theta);
}

/// The relative-decrease stop on r = x − 3 from 0 with λ = 1 and the shifted damping λ(1 + 0):
/// the first step halves the error (x = 1.5), lowering the cost by 3/4; the next (λ = 0.3) lowers
/// it by 1 − (0.3/1.3)² ≈ 0.95. A threshold of 0.8 stops after the first step, one of 0.7 does not.
#[test]
fn the_relative_decrease_stop_and_a_non_finite_start() {
    let line = |th: &[f64; 1], _: &mut (), _: bool| (vec![th[0] - 3.0], vec![[1.0]]);
    let options = LmOptions { lambda: 1.0, damping: Damping::Shifted(0.0), ..patient() };
    let stopping = levenberg_marquardt([0.0], (), false, &LmOptions { min_relative_decrease: 0.8, ..options }, line);
    assert_eq!((stopping.theta, stopping.steps), ([1.5], 1));
    assert_eq!(stopping.cost, 2.25);
    let going_on = levenberg_marquardt([0.0], (), false, &LmOptions { min_relative_decrease: 0.7, ..options }, line);
    assert!(going_on.steps > 2 && (going_on.theta[0] - 3.0).abs() < 1e-9, "{going_on:?}");
    let nan = |_: &[f64; 1], _: &mut (), _: bool| (vec![f64::NAN], vec![[1.0]]);
    let r = levenberg_marquardt([5.0], (), false, &patient(), nan);
    assert_eq!((r.theta, r.steps), ([5.0], 0));
}

/// A circle through three points by [`minimize`] (flat steps on centre and radius, Cholesky
/// solves): through (0, 0), (4, 0) and (0, 2) the circle has centre (2, 1) (the midpoints'
/// perpendiculars x = 2 and y = 1 meet there) and radius √5, at cost 0.
#[test]
fn minimize_puts_a_circle_through_three_points() {
    let pts = [[0.0, 0.0], [4.0, 0.0], [0.0, 2.0]];
    let residual = |x: &[f64; 3], p: &[f64; 2]| ((p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2)).sqrt() - x[2];
    let cost = |x: &[f64; 3]| pts.iter().map(|p| residual(x, p).powi(2)).sum::<f64>();
    let normal_eq = |x: &[f64; 3], jtj: &mut [f64], jtr: &mut [f64]| {
        jtj.fill(0.0);
        jtr.fill(0.0);
        for p in &pts {
            let d = ((p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2)).sqrt();
            let g = [(x[0] - p[0]) / d, (x[1] - p[1]) / d, -1.0];
            let r = residual(x, p);
            for a in 0..3 {
                jtr[a] += g[a] * r;
                for b in 0..3 {
                    jtj[a * 3 + b] += g[a] * g[b];
                }
            }
        }
        cost(x)
    };
    let apply = |x: &[f64; 3], d: &[f64]| [x[0] + d[0], x[1] + d[1], x[2] + d[2]];
    let (x, f) = minimize([1.0, 0.5, 1.0], 3, normal_eq, cost, apply).unwrap();
    assert!((x[0] - 2.0).abs() < 1e-9 && (x[1] - 1.0).abs() < 1e-9, "{x:?}");
    assert!((x[2] - 5f64.sqrt()).abs() < 1e-9 && f < 1e-18, "{x:?} {f}");
}

/// The fits that refine by [`minimize`] on hand-computed shapes: the sphere through (0, 0, 0),
/// (2, 0, 0), (0, 4, 0), (0, 0, 6) has centre (1, 2, 3) (the midplanes x = 1, y = 2, z = 3) and
/// radius √14; the 3-D circle through (3, 0, 5), (0, 3, 5), (−3, 0, 5) has centre (0, 0, 5),
/// normal ±z and radius 3 (a manifold step on the unit normal).
#[test]
fn the_refined_fits_go_through_three_and_four_points() {
    let pts = [DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.0, 4.0, 0.0), DVec3::new(0.0, 0.0, 6.0)];
    let s = fit_sphere(&pts).unwrap();
    assert!((s.center - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-9, "{:?}", s.center);
    assert!((s.radius - 14f64.sqrt()).abs() < 1e-9, "{}", s.radius);
    let pts = [DVec3::new(3.0, 0.0, 5.0), DVec3::new(0.0, 3.0, 5.0), DVec3::new(-3.0, 0.0, 5.0)];
    let c = fit_circle_3d(&pts).unwrap();
    assert!((c.center - DVec3::new(0.0, 0.0, 5.0)).length() < 1e-9, "{:?}", c.center);
    assert!((c.normal.z.abs() - 1.0).abs() < 1e-12 && (c.radius - 3.0).abs() < 1e-9, "{c:?}");
}

/// The unit vector along t = (3, 4, 0), stepped on the sphere's tangent plane and retracted by
/// normalising: the residual n × t (|t| sin of the angle between them) vanishes only at ±t/|t|,
/// and from a start in t's half-space the minimiser is t/|t| = (0.6, 0.8, 0), cost 0. With the
/// tangent basis (t₁, t₂), ∂(n × t)/∂α = t₁ × t and ∂(n × t)/∂β = t₂ × t.
struct AlongVector(DVec3);

impl LmProblem for AlongVector {
    type Point = DVec3;
    fn linearise(&mut self, n: &DVec3, jtj: &mut [f64], jtr: &mut [f64]) -> f64 {
        let (t1, t2) = n.any_orthonormal_pair();
        let (g1, g2, r) = (t1.cross(self.0), t2.cross(self.0), n.cross(self.0));
        jtj.copy_from_slice(&[g1.dot(g1), g1.dot(g2), g2.dot(g1), g2.dot(g2)]);
        jtr.copy_from_slice(&[g1.dot(r), g2.dot(r)]);
        r.length_squared()
    }
    fn moved(&mut self, n: &DVec3, d: &[f64]) -> (DVec3, f64) {
        let (t1, t2) = n.any_orthonormal_pair();
        let m = (*n + d[0] * t1 + d[1] * t2).normalize();
        (m, m.cross(self.0).length_squared())
    }
}

#[test]
fn a_manifold_step_reaches_the_direction_of_a_vector() {
    let start = DVec3::new(1.0, 0.0, 1.0).normalize();
    let run = levenberg_marquardt_on(&mut AlongVector(DVec3::new(3.0, 4.0, 0.0)), start, 2, &MINIMIZE_RULES);
    assert!((run.point - DVec3::new(0.6, 0.8, 0.0)).length() < 1e-12, "{run:?}");
    assert!(run.cost < 1e-24 && (run.point.length() - 1.0).abs() < 1e-15, "{run:?}");
    assert!(run.steps > 1, "from 45° away it takes several steps: {run:?}");
}

/// One step of r = x − 3 from 0 (JᵀJ = 1, Jᵀr = −3) under [`MINIMIZE_RULES`]: Marquardt's damping
/// λ·max(1, 1e-9) with λ = 1e-4 and a Cholesky solve give δ = 3 / 1.0001; a budget of one step
/// ends there with [`LmStop::Budget`], which [`minimize`] reports as `NoConvergence`.
#[test]
fn one_cholesky_step_and_the_stop_reasons() {
    struct Line;
    impl LmProblem for Line {
        type Point = f64;
        fn linearise(&mut self, x: &f64, jtj: &mut [f64], jtr: &mut [f64]) -> f64 {
            jtj[0] = 1.0;
            jtr[0] = x - 3.0;
            (x - 3.0).powi(2)
        }
        fn moved(&mut self, x: &f64, d: &[f64]) -> (f64, f64) {
            (x + d[0], (x + d[0] - 3.0).powi(2))
        }
    }
    let one = LmRules { max_steps: 1, ..MINIMIZE_RULES };
    let run = levenberg_marquardt_on(&mut Line, 0.0, 1, &one);
    assert_eq!((run.steps, run.stop), (1, LmStop::Budget));
    assert!((run.point - 3.0 / 1.0001).abs() < 1e-14, "{}", run.point);
    let run = levenberg_marquardt_on(&mut Line, 0.0, 1, &MINIMIZE_RULES);
    assert!((run.point - 3.0).abs() < 1e-12, "{run:?}");
    // At the minimum itself the cost is zero: no step is tried.
    let run = levenberg_marquardt_on(&mut Line, 3.0, 1, &MINIMIZE_RULES);
    assert_eq!((run.point, run.steps, run.stop), (3.0, 0, LmStop::Exact));
    // minimize: a budget that runs out and a non-finite start are errors.
    let normal_eq = |x: &f64, jtj: &mut [f64], jtr: &mut [f64]| Line.linearise(x, jtj, jtr);
    let cost = |x: &f64| (x - 3.0).powi(2);
    let apply = |x: &f64, d: &[f64]| x + d[0];
    assert_eq!(minimize(f64::NAN, 1, normal_eq, cost, apply), Err(FitError::NonFinite));
    let far = minimize(0.0, 1, normal_eq, cost, apply).unwrap();
    assert!((far.0 - 3.0).abs() < 1e-12 && far.1 < 1e-24, "{far:?}");
}
