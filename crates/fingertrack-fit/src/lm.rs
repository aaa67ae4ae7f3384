//! The one Levenberg–Marquardt driver, [`levenberg_marquardt_on`], over an [`LmProblem`] (how a
//! point is linearised and how a step moves it) with [`LmRules`] (damping, step solve, stop
//! rule). Two forms of it: [`levenberg_marquardt`] within a feasible set (box bounds, a ball) for
//! models with per-sample state and for searches with numeric Jacobians, and [`minimize`] for the
//! geometric circle/sphere refinements (manifold steps, Cholesky solves).

use std::marker::PhantomData;

use crate::dense::{cholesky_solve, invert_in_place, normal_equations, solve_in_place};
use crate::{FitError, not_above};

/// A least-squares problem for [`levenberg_marquardt_on`], in `n` local step parameters.
pub trait LmProblem {
    /// A point of the parameter space, with whatever the problem keeps about it.
    type Point;
    /// Fills the Gauss–Newton normal matrix `JᵀJ` (row-major, `n×n`) and the vector `Jᵀr` at
    /// `point` and returns the cost `Σ r²` there.
    fn linearise(&mut self, point: &Self::Point, jtj: &mut [f64], jtr: &mut [f64]) -> f64;
    /// `point` moved by the local step `δ` (a retraction for manifold parameters such as unit
    /// normals, a projection onto a feasible set), with the cost `Σ r²` there.
    fn moved(&mut self, point: &Self::Point, delta: &[f64]) -> (Self::Point, f64);
}

/// When [`levenberg_marquardt_on`] counts an accepted step (from cost `f` down to `f′`, by `δ`)
/// as the last one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Convergence {
    /// When `f − f′ < relative · max(f, 1e-12)` (0: never).
    Decrease(f64),
    /// When `(f − f′)/f ≤ relative` or no component of `δ` exceeds `step` in absolute value.
    RatioOrStep {
        /// The relative decrease bound.
        relative: f64,
        /// The step-size bound.
        step: f64,
    },
}

/// The rules of [`levenberg_marquardt_on`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmRules {
    /// The damping factor λ at the start.
    pub lambda: f64,
    /// On an accepted step λ becomes `max(λ·.0, .1)`; on a refused trial λ ×10.
    pub lambda_down: (f64, f64),
    /// The driver stops when λ grows beyond this (∞: never).
    pub max_lambda: f64,
    /// How λ damps the diagonal.
    pub damping: Damping,
    /// How the damped system is solved.
    pub solve: StepSolve,
    /// At most this many accepted steps.
    pub max_steps: usize,
    /// At most this many trials for one step; when none of them lowers the cost, the driver stops.
    pub max_trials: usize,
    /// When an accepted step is the last.
    pub convergence: Convergence,
}

/// Why [`levenberg_marquardt_on`] stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LmStop {
    /// The cost at the start is not finite.
    NonFiniteStart,
    /// The cost is zero, or `JᵀJ` has no positive finite diagonal (nothing can be improved).
    Exact,
    /// An accepted step met [`LmRules::convergence`].
    Converged,
    /// No trial lowered the cost within the trial budget or λ ceiling: a minimum to working
    /// precision.
    NoDecrease,
    /// The step budget ran out.
    Budget,
}

/// The result of [`levenberg_marquardt_on`].
#[derive(Clone, Debug, PartialEq)]
pub struct LmRun<P> {
    /// The point at the lowest cost found.
    pub point: P,
    /// Its cost `Σ r²` (as [`LmProblem::linearise`] gives it).
    pub cost: f64,
    /// The number of accepted steps.
    pub steps: usize,
    /// Why it stopped.
    pub stop: LmStop,
}

/// Levenberg–Marquardt: minimises the problem's `Σ r²` in `n` local step parameters from
/// `start`.
///
/// Each step solves the damped normal equations `(JᵀJ + damping)·δ = −Jᵀr` and moves the point
/// by `δ` ([`LmProblem::moved`]); the step is accepted when the new cost is finite and strictly
/// lower. A damped system the step solve finds singular counts as a refused trial, like a step
/// that does not lower the cost. It stops at a non-finite start cost, a zero cost or zero
/// Jacobian, the convergence rule, a trial budget without a decrease, or the step budget.
pub fn levenberg_marquardt_on<P: LmProblem>(problem: &mut P, start: P::Point, n: usize, rules: &LmRules) -> LmRun<P::Point> {
    let mut point = start;
    let mut jtj = vec![0.0; n * n];
    let mut jtr = vec![0.0; n];
    let mut f = problem.linearise(&point, &mut jtj, &mut jtr);
    let mut steps = 0;
    let done = |point, cost, steps, stop| LmRun { point, cost, steps, stop };
    if !f.is_finite() {
        return done(point, f, steps, LmStop::NonFiniteStart);
    }
    let mut lambda = rules.lambda;
    let mut a = vec![0.0; n * n];
    while steps < rules.max_steps {
        let max_diag = (0..n).map(|i| jtj[i * n + i]).fold(0.0, f64::max);
        if f == 0.0 || not_above(max_diag, 0.0) || !max_diag.is_finite() {
            return done(point, f, steps, LmStop::Exact);
        }
        let mut trials = 0;
        loop {
            if trials == rules.max_trials {
                return done(point, f, steps, LmStop::NoDecrease);
            }
            trials += 1;
            a.copy_from_slice(&jtj);
            damp(&mut a, n, lambda, rules.damping);
            if let Some(delta) = step(&mut a, &jtr, n, rules.solve) {
                let (candidate, fc) = problem.moved(&point, &delta);
                if fc.is_finite() && fc < f {
                    let last = match rules.convergence {
                        Convergence::Decrease(relative) => (f - fc) < relative * f.max(1e-12),
                        Convergence::RatioOrStep { relative, step } => {
                            let max_step = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
                            max_step <= step || (f - fc) / f <= relative
                        }
                    };
                    point = candidate;
                    f = problem.linearise(&point, &mut jtj, &mut jtr);
                    lambda = (lambda * rules.lambda_down.0).max(rules.lambda_down.1);
                    steps += 1;
                    if last {
                        return done(point, f, steps, LmStop::Converged);
                    }
                    break;
                }
            }
            lambda *= 10.0;
            if lambda > rules.max_lambda {
                return done(point, f, steps, LmStop::NoDecrease);
            }
        }
    }
    done(point, f, steps, LmStop::Budget)
}

/// The rules of [`minimize`]: start λ 1e-4 (×0.1 down to 1e-12 on an accepted step), damping
/// [`Damping::Marquardt`] at 1e-9, Cholesky solves, at most 200 steps, trials until λ exceeds
/// 1e16, converged below a relative decrease of 1e-15 or a step of 1e-12 (problems are solved in
/// coordinates scaled to unit spread, so this is relative to the size of the data).
pub const MINIMIZE_RULES: LmRules = LmRules {
    lambda: 1e-4,
    lambda_down: (0.1, 1e-12),
    max_lambda: 1e16,
    damping: Damping::Marquardt(1e-9),
    solve: StepSolve::Cholesky,
    max_steps: 200,
    max_trials: usize::MAX,
    convergence: Convergence::RatioOrStep { relative: 1e-15, step: 1e-12 },
};

/// A problem given by closures (see [`minimize`]).
struct Closures<S, N, C, A> {
    normal_eq: N,
    cost: C,
    apply: A,
    point: PhantomData<fn(S) -> S>,
}

impl<S, N, C, A> LmProblem for Closures<S, N, C, A>
where
    N: FnMut(&S, &mut [f64], &mut [f64]) -> f64,
    C: FnMut(&S) -> f64,
    A: FnMut(&S, &[f64]) -> S,
{
    type Point = S;
    fn linearise(&mut self, point: &S, jtj: &mut [f64], jtr: &mut [f64]) -> f64 {
        (self.normal_eq)(point, jtj, jtr)
    }
    fn moved(&mut self, point: &S, delta: &[f64]) -> (S, f64) {
        let candidate = (self.apply)(point, delta);
        let cost = (self.cost)(&candidate);
        (candidate, cost)
    }
}

/// Minimises a sum of squared residuals in `n` local step parameters by
/// [`levenberg_marquardt_on`] with [`MINIMIZE_RULES`].
///
/// * `normal_eq(state, jtj, jtr)` fills the Gauss–Newton normal matrix `JᵀJ` (row-major,
///   `n×n`) and the vector `Jᵀr` for the `n` local step parameters at `state` and returns the
///   cost `Σ r²`;
/// * `cost(state)` returns `Σ r²` alone;
/// * `apply(state, δ)` returns the state moved by the local step `δ` (this allows manifold
///   parameters such as unit normals).
///
/// Returns the final state and its cost. Errors: `NonFinite` when the starting cost is not
/// finite, `NoConvergence` when the step budget runs out.
pub fn minimize<S>(
    start: S,
    n: usize,
    normal_eq: impl FnMut(&S, &mut [f64], &mut [f64]) -> f64,
    cost: impl FnMut(&S) -> f64,
    apply: impl FnMut(&S, &[f64]) -> S,
) -> Result<(S, f64), FitError> {
    let run = levenberg_marquardt_on(&mut Closures { normal_eq, cost, apply, point: PhantomData }, start, n, &MINIMIZE_RULES);
    match run.stop {
        LmStop::NonFiniteStart => Err(FitError::NonFinite),
        LmStop::Budget => Err(FitError::NoConvergence),
        _ => Ok((run.point, run.cost)),
    }
}

/// How the damping term is added to the diagonal of `JᵀJ` (`h_kk`) in [`levenberg_marquardt`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// `λ·(h_kk + shift)`: Marquardt's scaling, shifted so that a parameter the residuals do not
    /// see is still damped.
    Shifted(f64),
    /// `λ·max(h_kk, floor)`, plus `floor` itself where `h_kk < floor`, with
    /// `floor = relative · max(largest h_kk, 1e-12)`: Marquardt's scaling with a floor relative to
    /// the problem's own scale, so that a parameter the residuals do not see stays where it is.
    Floored(f64),
    /// `λ·max(h_kk, relative · largest h_kk)`: Marquardt's scaling with a floor relative to the
    /// problem's own scale, so that the damped system stays positive definite.
    Marquardt(f64),
}

/// How the damped normal equations `A·δ = −Jᵀr` are solved for the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepSolve {
    /// Gaussian elimination ([`crate::solve`]).
    Elimination,
    /// The inverse `A⁻¹` ([`crate::invert`]), `δ = −A⁻¹·Jᵀr`.
    Inverse,
    /// Cholesky factorisation (a damped system that is not positive definite is singular, as is
    /// one with a pivot at most [`crate::PIVOT_TOLERANCE`] of its largest entry).
    Cholesky,
}

/// The options of [`levenberg_marquardt`]: start λ, damping, feasible set and step budget.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmOptions<const N: usize> {
    /// The damping factor λ at the start (×0.3 on an accepted step, down to 1e-9; ×10 on a
    /// refused one).
    pub lambda: f64,
    /// How λ damps the diagonal.
    pub damping: Damping,
    /// How the damped system is solved.
    pub solve: StepSolve,
    /// Box bounds per parameter (`(-∞, ∞)` for none); every trial point is clamped into them, and
    /// a parameter whose bounds are equal is held fixed (its Jacobian column is zeroed).
    pub bounds: [(f64, f64); N],
    /// A ball: the three parameters from index `.0` on (a rotation vector, say) are scaled back
    /// onto the radius `.1` when a trial point lies outside it (before the box clamp); ignored
    /// when there are not three parameters from `.0` on.
    pub ball: Option<(usize, f64)>,
    /// At most this many accepted steps.
    pub max_steps: usize,
    /// At most this many trials (λ ×10 after each refused one) for one step; when none of them
    /// lowers the cost, the driver stops.
    pub max_trials: usize,
    /// It also stops after an accepted step that lowers the cost by less than this fraction of it
    /// (0: never).
    pub min_relative_decrease: f64,
}

impl<const N: usize> LmOptions<N> {
    /// Unbounded: start λ 1e-3, [`Damping::Floored`] at 1e-9, solved by the inverse, 60 steps of
    /// at most 8 trials, stopping below a relative decrease of 1e-10.
    pub fn new() -> Self {
        LmOptions {
            lambda: 1e-3,
            damping: Damping::Floored(1e-9),
            solve: StepSolve::Inverse,
            bounds: [(f64::NEG_INFINITY, f64::INFINITY); N],
            ball: None,
            max_steps: 60,
            max_trials: 8,
            min_relative_decrease: 1e-10,
        }
    }
}

impl<const N: usize> Default for LmOptions<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// The result of [`levenberg_marquardt`].
#[derive(Clone, Debug, PartialEq)]
pub struct LmResult<const N: usize, S> {
    /// The parameters at the lowest cost found.
    pub theta: [f64; N],
    /// The per-sample state there.
    pub state: S,
    /// The cost `Σ r²` there.
    pub cost: f64,
    /// The number of accepted steps.
    pub steps: usize,
}

/// Levenberg–Marquardt for `N` parameters within a feasible set (box bounds, optionally a ball),
/// for models whose residuals may carry their own per-sample state `S` (e.g. each sample's
/// nearest point on a path, re-found from the last one; `()` for none).
///
/// * `residuals(θ, state, warm)` returns the residuals and their Jacobian rows at `θ`, updating
///   `state` (`warm`: start from the state's values instead of searching afresh);
/// * `warm_start` is passed to the first evaluation (every trial is warm);
/// * each step solves `(JᵀJ + damping)·δ = −Jᵀr`, moves to `θ + δ`, projects onto the ball and
///   clamps into the bounds, and is accepted when the cost is strictly lower.
///
/// It is [`levenberg_marquardt_on`] with λ ×0.3 down to 1e-9 on an accepted step, no λ ceiling
/// and [`Convergence::Decrease`] at [`LmOptions::min_relative_decrease`]. A damped system that is
/// singular (by [`crate::PIVOT_TOLERANCE`], for every step solve) counts as a refused
/// trial (λ ×10), like a step that does not lower the cost.
///
/// Never fails: with a non-finite cost at the start, the start comes back.
pub fn levenberg_marquardt<const N: usize, S: Clone>(
    start: [f64; N],
    state: S,
    warm_start: bool,
    options: &LmOptions<N>,
    residuals: impl FnMut(&[f64; N], &mut S, bool) -> (Vec<f64>, Vec<[f64; N]>),
) -> LmResult<N, S> {
    let mut problem = Feasible { options, state: PhantomData, fixed: std::array::from_fn(|a| options.bounds[a].0 == options.bounds[a].1), residuals };
    let first = problem.evaluate(start, state, warm_start);
    let rules = LmRules {
        lambda: options.lambda,
        lambda_down: (0.3, 1e-9),
        max_lambda: f64::INFINITY,
        damping: options.damping,
        solve: options.solve,
        max_steps: options.max_steps,
        max_trials: options.max_trials,
        convergence: Convergence::Decrease(options.min_relative_decrease),
    };
    let run = levenberg_marquardt_on(&mut problem, first, N, &rules);
    LmResult { theta: run.point.theta, state: run.point.state, cost: run.cost, steps: run.steps }
}

/// The problem of [`levenberg_marquardt`]: residuals within a feasible set.
struct Feasible<'a, const N: usize, S, F> {
    options: &'a LmOptions<N>,
    state: PhantomData<fn(S) -> S>,
    /// Parameters whose bounds are equal (their Jacobian columns are zeroed).
    fixed: [bool; N],
    residuals: F,
}

/// A point of [`Feasible`]: parameters, per-sample state, and the residuals there.
struct Evaluated<const N: usize, S> {
    theta: [f64; N],
    state: S,
    e: Vec<f64>,
    j: Vec<[f64; N]>,
    cost: f64,
}

impl<const N: usize, S, F> Feasible<'_, N, S, F>
where
    F: FnMut(&[f64; N], &mut S, bool) -> (Vec<f64>, Vec<[f64; N]>),
{
    fn evaluate(&mut self, theta: [f64; N], mut state: S, warm: bool) -> Evaluated<N, S> {
        let (e, mut j) = (self.residuals)(&theta, &mut state, warm);
        for row in j.iter_mut() {
            for (x, &fixed) in row.iter_mut().zip(&self.fixed) {
                if fixed {
                    *x = 0.0;
                }
            }
        }
        let cost = e.iter().map(|x| x * x).sum();
        Evaluated { theta, state, e, j, cost }
    }
}

impl<const N: usize, S: Clone, F> LmProblem for Feasible<'_, N, S, F>
where
    F: FnMut(&[f64; N], &mut S, bool) -> (Vec<f64>, Vec<[f64; N]>),
{
    type Point = Evaluated<N, S>;
    fn linearise(&mut self, point: &Self::Point, jtj: &mut [f64], jtr: &mut [f64]) -> f64 {
        let (h, g) = normal_equations(&point.e, &point.j);
        jtj.copy_from_slice(h.as_flattened());
        jtr.copy_from_slice(&g);
        point.cost
    }
    fn moved(&mut self, point: &Self::Point, delta: &[f64]) -> (Self::Point, f64) {
        let mut trial = point.theta;
        for a in 0..N {
            trial[a] += delta[a];
        }
        if let Some(w) = self.options.ball.and_then(|(first, radius)| Some((trial.get_mut(first..first + 3)?, radius))) {
            project_onto_ball(w.0, w.1);
        }
        for (x, &(low, high)) in trial.iter_mut().zip(&self.options.bounds) {
            *x = x.clamp(low, high);
        }
        let next = self.evaluate(trial, point.state.clone(), true);
        let cost = next.cost;
        (next, cost)
    }
}

/// Adds the damping term to the diagonal of the row-major `n×n` matrix `a` (a copy of `JᵀJ`).
fn damp(a: &mut [f64], n: usize, lambda: f64, damping: Damping) {
    let diagonal = |a: &[f64]| (0..n).map(|k| a[k * n + k]).collect::<Vec<f64>>();
    match damping {
        Damping::Shifted(shift) => {
            for k in 0..n {
                a[k * n + k] += lambda * (a[k * n + k] + shift);
            }
        }
        Damping::Floored(relative) => {
            let h = diagonal(a);
            let floor = relative * h.iter().copied().fold(1e-12, f64::max);
            for (k, &hk) in h.iter().enumerate() {
                a[k * n + k] += lambda * hk.max(floor) + if hk < floor { floor } else { 0.0 };
            }
        }
        Damping::Marquardt(relative) => {
            let h = diagonal(a);
            let floor = relative * h.iter().copied().fold(0.0, f64::max);
            for (k, &hk) in h.iter().enumerate() {
                a[k * n + k] += lambda * hk.max(floor);
            }
        }
    }
}

/// The step `δ` of the damped row-major `n×n` system `a·δ = −g` (`a` is spoiled); `None` when
/// `a` is singular.
fn step(a: &mut [f64], g: &[f64], n: usize, how: StepSolve) -> Option<Vec<f64>> {
    match how {
        StepSolve::Elimination => {
            let mut x: Vec<f64> = g.iter().map(|v| -v).collect();
            solve_in_place(a, &mut x, n).then_some(x)
        }
        StepSolve::Inverse => {
            let mut inv = vec![0.0; n * n];
            if !invert_in_place(a, &mut inv, n) {
                return None;
            }
            // −(A⁻¹g): θ + δ is then θ − A⁻¹g to the last bit.
            Some((0..n).map(|r| -(0..n).map(|c| inv[r * n + c] * g[c]).sum::<f64>()).collect())
        }
        StepSolve::Cholesky => {
            let rhs: Vec<f64> = g.iter().map(|v| -v).collect();
            cholesky_solve(a, &rhs)
        }
    }
}

/// Scales the 3-vector `w` back onto the sphere of `radius` when it lies outside.
fn project_onto_ball(w: &mut [f64], radius: f64) {
    let v = glam::DVec3::new(w[0], w[1], w[2]);
    let l = v.length();
    if l > radius {
        let v = v * (radius / l);
        (w[0], w[1], w[2]) = (v.x, v.y, v.z);
    }
}

/// Levenberg–Marquardt within box bounds, for models whose residuals carry their own per-sample
/// state `S`: [`levenberg_marquardt`] with [`LmOptions::new`] and these `bounds`.
///
/// At most 60 accepted steps and 8 damping increases (×10, ×0.3 on success) per step; it stops
/// when a step lowers the cost by less than 1e-10 of it. Returns `θ`, the state and the cost.
pub fn minimize_bounded<const N: usize, S: Clone>(
    start: [f64; N],
    bounds: &[(f64, f64); N],
    state: S,
    warm_start: bool,
    residuals: impl FnMut(&[f64; N], &mut S, bool) -> (Vec<f64>, Vec<[f64; N]>),
) -> ([f64; N], S, f64) {
    let options = LmOptions { bounds: *bounds, ..LmOptions::new() };
    let r = levenberg_marquardt(start, state, warm_start, &options, residuals);
    (r.theta, r.state, r.cost)
}
