//! A small Levenberg–Marquardt driver for the geometric refinements.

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
pub(crate) fn minimize<S>(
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
