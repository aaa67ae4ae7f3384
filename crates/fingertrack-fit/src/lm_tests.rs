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
