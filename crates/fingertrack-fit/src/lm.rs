//! The Levenberg–Marquardt drivers: one for the geometric circle/sphere refinements (manifold
//! steps, Cholesky solves), and [`levenberg_marquardt`] within a feasible set (box bounds, a
//! ball) for models with per-sample state and for searches with numeric Jacobians.

use crate::dense::{invert, normal_equations, solve};
use crate::linalg::cholesky_solve;
use crate::{FitError, not_above};

/// Upper bound on accepted steps; good starts converge in well under 20.
const MAX_ITERATIONS: usize = 200;
/// Converged when no parameter moves by more than this (problems are solved in coordinates
/// scaled to unit spread, so this is relative to the size of the data).
const STEP_TOL: f64 = 1e-12;
/// Converged when an accepted step lowers the cost by less than this fraction.
const COST_TOL: f64 = 1e-15;

/// Minimises a sum of squared residuals by Levenberg–Marquardt with Marquardt's diagonal
/// scaling.
///
/// * `normal_eq(state, jtj, jtr)` fills the Gauss–Newton normal matrix `JᵀJ` (row-major,
///   `n×n`) and the vector `Jᵀr` for the `n` local step parameters at `state` and returns the
///   cost `Σ r²`;
/// * `cost(state)` returns `Σ r²` alone;
/// * `apply(state, δ)` returns the state moved by the local step `δ` (this allows manifold
///   parameters such as unit normals).
///
/// Returns the final state and its cost. Errors: `NonFinite` when the starting cost is not
/// finite, `NoConvergence` when the iteration budget runs out.
pub fn minimize<S>(
    start: S,
    n: usize,
    mut normal_eq: impl FnMut(&S, &mut [f64], &mut [f64]) -> f64,
    mut cost: impl FnMut(&S) -> f64,
    mut apply: impl FnMut(&S, &[f64]) -> S,
) -> Result<(S, f64), FitError> {
    let mut state = start;
    let mut jtj = vec![0.0; n * n];
    let mut jtr = vec![0.0; n];
    let mut f = normal_eq(&state, &mut jtj, &mut jtr);
    if !f.is_finite() {
        return Err(FitError::NonFinite);
    }
    let mut lambda = 1e-4;
    let mut a = vec![0.0; n * n];
    let mut rhs = vec![0.0; n];
    for _ in 0..MAX_ITERATIONS {
        if f == 0.0 {
            return Ok((state, f));
        }
        let max_diag = (0..n).map(|i| jtj[i * n + i]).fold(0.0, f64::max);
        if not_above(max_diag, 0.0) || !max_diag.is_finite() {
            // Zero Jacobian: nothing can be improved.
            return Ok((state, f));
        }
        loop {
            a.copy_from_slice(&jtj);
            for i in 0..n {
                a[i * n + i] += lambda * jtj[i * n + i].max(1e-9 * max_diag);
                rhs[i] = -jtr[i];
            }
            let step = cholesky_solve(&a, &rhs, 0.0);
            if let Some(delta) = step {
                let candidate = apply(&state, &delta);
                let fc = cost(&candidate);
                if fc.is_finite() && fc < f {
                    let decrease = (f - fc) / f;
                    state = candidate;
                    f = normal_eq(&state, &mut jtj, &mut jtr);
                    lambda = (lambda * 0.1).max(1e-12);
                    let max_step = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
                    if max_step <= STEP_TOL || decrease <= COST_TOL {
                        return Ok((state, f));
                    }
                    break;
                }
            }
            lambda *= 10.0;
            if lambda > 1e16 {
                // Even tiny gradient steps do not lower the cost: a minimum to working precision.
                return Ok((state, f));
            }
        }
    }
    Err(FitError::NoConvergence)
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
}

/// How the damped normal equations `A·δ = −Jᵀr` are solved for the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepSolve {
    /// Gaussian elimination ([`crate::solve`]).
    Elimination,
    /// The inverse `A⁻¹` ([`crate::invert`]), `δ = −A⁻¹·Jᵀr`.
    Inverse,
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
/// The one singularity rule: a damped system that is singular by [`crate::PIVOT_TOLERANCE`]
/// counts as a refused trial (λ ×10), like a step that does not lower the cost.
///
/// Never fails: with a non-finite cost no trial is accepted and the start comes back.
pub fn levenberg_marquardt<const N: usize, S: Clone>(
    start: [f64; N],
    state: S,
    warm_start: bool,
    options: &LmOptions<N>,
    mut residuals: impl FnMut(&[f64; N], &mut S, bool) -> (Vec<f64>, Vec<[f64; N]>),
) -> LmResult<N, S> {
    let bounds = &options.bounds;
    let fixed: [bool; N] = std::array::from_fn(|a| bounds[a].0 == bounds[a].1);
    let hold = |j: &mut Vec<[f64; N]>| {
        for row in j.iter_mut() {
            for a in 0..N {
                if fixed[a] {
                    row[a] = 0.0;
                }
            }
        }
    };
    let mut th = start;
    let mut st = state;
    let (mut e, mut j) = residuals(&th, &mut st, warm_start);
    hold(&mut j);
    let mut cost: f64 = e.iter().map(|x| x * x).sum();
    let mut lambda = options.lambda;
    let mut steps = 0;
    while steps < options.max_steps {
        let (h, g) = normal_equations(&e, &j);
        let mut improved = false;
        for _ in 0..options.max_trials {
            let mut hd = h;
            damp(&mut hd, &h, lambda, options.damping);
            let Some(delta) = step(hd, &g, options.solve) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = th;
            for a in 0..N {
                trial[a] += delta[a];
            }
            if let Some(w) = options.ball.and_then(|(first, radius)| Some((trial.get_mut(first..first + 3)?, radius))) {
                project_onto_ball(w.0, w.1);
            }
            for a in 0..N {
                trial[a] = trial[a].clamp(bounds[a].0, bounds[a].1);
            }
            let mut ts = st.clone();
            let (te, mut tj) = residuals(&trial, &mut ts, true);
            hold(&mut tj);
            let tc: f64 = te.iter().map(|x| x * x).sum();
            if tc < cost {
                let done = (cost - tc) < options.min_relative_decrease * cost.max(1e-12);
                th = trial;
                st = ts;
                e = te;
                j = tj;
                cost = tc;
                lambda = (lambda * 0.3).max(1e-9);
                steps += 1;
                improved = !done;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    LmResult { theta: th, state: st, cost, steps }
}

/// Adds the damping term to the diagonal of `hd` (a copy of `h`).
fn damp<const N: usize>(hd: &mut [[f64; N]; N], h: &[[f64; N]; N], lambda: f64, damping: Damping) {
    match damping {
        Damping::Shifted(shift) => {
            for (k, row) in hd.iter_mut().enumerate() {
                row[k] += lambda * (row[k] + shift);
            }
        }
        Damping::Floored(relative) => {
            let floor = relative * (0..N).map(|a| h[a][a]).fold(1e-12, f64::max);
            for (a, row) in hd.iter_mut().enumerate() {
                row[a] += lambda * h[a][a].max(floor) + if h[a][a] < floor { floor } else { 0.0 };
            }
        }
    }
}

/// The step `δ` of the damped system `a·δ = −g`; `None` when `a` is singular.
fn step<const N: usize>(a: [[f64; N]; N], g: &[f64; N], how: StepSolve) -> Option<[f64; N]> {
    match how {
        StepSolve::Elimination => solve(a, g.map(|v| -v)),
        StepSolve::Inverse => {
            let inv = invert(a)?;
            // −(A⁻¹g): θ + δ is then θ − A⁻¹g to the last bit.
            Some(std::array::from_fn(|a| -(0..N).map(|b| inv[a][b] * g[b]).sum::<f64>()))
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
