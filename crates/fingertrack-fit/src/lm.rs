//! The Levenberg–Marquardt drivers: one for the geometric circle/sphere refinements (manifold
//! steps, Cholesky solves), one within box bounds for path models with per-sample state.

use crate::dense::{invert, normal_equations};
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

/// Levenberg–Marquardt within box bounds, for models whose residuals carry their own per-sample
/// state `S` (e.g. each sample's nearest point on a path, re-found from the last one).
///
/// * `residuals(θ, state, warm)` returns the residuals and their Jacobian rows at `θ`, updating
///   `state` (`warm`: start from the state's values instead of searching afresh);
/// * `warm_start` is passed to the first evaluation (every trial step is warm);
/// * a parameter whose bounds are equal is held fixed; every step is clamped into the bounds;
/// * a parameter the residuals do not see gets a damping floor (1e-9 of the largest diagonal of
///   `JᵀJ`) and stays where it is.
///
/// At most 60 accepted steps and 8 damping increases (×10, ×0.3 on success) per step; it stops
/// when a step lowers the cost by less than 1e-10 of it. Returns `θ`, the state and the cost.
pub fn minimize_bounded<const N: usize, S: Clone>(
    start: [f64; N],
    bounds: &[(f64, f64); N],
    state: S,
    warm_start: bool,
    mut residuals: impl FnMut(&[f64; N], &mut S, bool) -> (Vec<f64>, Vec<[f64; N]>),
) -> ([f64; N], S, f64) {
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
    let mut lambda = 1e-3;
    for _ in 0..60 {
        let (h, g) = normal_equations(&e, &j);
        let mut improved = false;
        for _ in 0..8 {
            let mut hd = h;
            let floor = 1e-9 * (0..N).map(|a| h[a][a]).fold(1e-12, f64::max);
            for (a, row) in hd.iter_mut().enumerate() {
                row[a] += lambda * h[a][a].max(floor) + if h[a][a] < floor { floor } else { 0.0 };
            }
            let Some(inv) = invert(hd) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = th;
            for a in 0..N {
                let step: f64 = (0..N).map(|b| inv[a][b] * g[b]).sum();
                trial[a] = (th[a] - step).clamp(bounds[a].0, bounds[a].1);
            }
            let mut ts = st.clone();
            let (te, mut tj) = residuals(&trial, &mut ts, true);
            hold(&mut tj);
            let tc: f64 = te.iter().map(|x| x * x).sum();
            if tc < cost {
                let done = (cost - tc) < 1e-10 * cost.max(1e-12);
                th = trial;
                st = ts;
                e = te;
                j = tj;
                cost = tc;
                lambda = (lambda * 0.3).max(1e-9);
                improved = !done;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (th, st, cost)
}
