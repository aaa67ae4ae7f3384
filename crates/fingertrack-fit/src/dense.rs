//! Small dense linear algebra for the calibration's least-squares steps: inverses, solves (by
//! elimination and by Cholesky factorisation) and the normal equations, with one singularity
//! rule ([`PIVOT_TOLERANCE`], [`is_zero_pivot`]) for all of them.
//!
//! Index loops are used on purpose: they read like the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

/// The singularity rule of every dense inverse and solve here: a matrix counts as singular when a
/// pivot of its elimination (with partial pivoting: the largest candidate of its column; in a
/// Cholesky factorisation: the diagonal of the remaining block) is not larger than
/// `PIVOT_TOLERANCE` times the largest absolute entry of the original matrix (or is NaN).
/// At 1e-14 the rule only refuses what f64 elimination cannot tell from zero (about 45 ulp of the
/// largest entry), so a badly conditioned but regular system is still solved; the callers judge
/// conditioning themselves (standard deviations from the inverse).
pub const PIVOT_TOLERANCE: f64 = 1e-14;

/// The rule itself: `true` when `pivot` is not larger than [`PIVOT_TOLERANCE`] times `scale` (the
/// largest absolute entry of the matrix) in absolute value, or is NaN.
#[inline]
pub fn is_zero_pivot(pivot: f64, scale: f64) -> bool {
    crate::not_above(pivot.abs(), PIVOT_TOLERANCE * scale)
}

/// Largest absolute entry of a row-major `n×n` matrix.
fn scale_of(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |s, x| s.max(x.abs()))
}

/// The pivot row of column `c` for partial pivoting (the row at or below `c` with the largest
/// entry in that column); `None` when that pivot is zero by [`is_zero_pivot`].
fn pivot_row(a: &[f64], n: usize, c: usize, scale: f64) -> Option<usize> {
    let p = (c..n).max_by(|&x, &y| a[x * n + c].abs().total_cmp(&a[y * n + c].abs()))?;
    (!is_zero_pivot(a[p * n + c], scale)).then_some(p)
}

/// Inverts the row-major `n×n` matrix `a` in place into `inv` by Gauss–Jordan elimination with
/// partial pivoting; `false` when it is singular by [`PIVOT_TOLERANCE`] (`a` is then spoiled).
fn gauss_jordan(a: &mut [f64], inv: &mut [f64], n: usize) -> bool {
    let scale = scale_of(a);
    for (i, v) in inv.iter_mut().enumerate() {
        *v = if i / n == i % n { 1.0 } else { 0.0 };
    }
    for c in 0..n {
        let Some(p) = pivot_row(a, n, c, scale) else { return false };
        if p != c {
            for k in 0..n {
                a.swap(c * n + k, p * n + k);
                inv.swap(c * n + k, p * n + k);
            }
        }
        let d = a[c * n + c];
        for k in 0..n {
            a[c * n + k] /= d;
            inv[c * n + k] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = a[r * n + c];
                if f != 0.0 {
                    for k in 0..n {
                        a[r * n + k] -= f * a[c * n + k];
                        inv[r * n + k] -= f * inv[c * n + k];
                    }
                }
            }
        }
    }
    true
}

/// Inverse of a square matrix (`m[row][col]`) by Gauss–Jordan elimination with partial pivoting;
/// `None` when singular by [`PIVOT_TOLERANCE`].
pub fn invert<const N: usize>(m: [[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut a: Vec<f64> = m.iter().flatten().copied().collect();
    let mut inv = vec![0.0; N * N];
    gauss_jordan(&mut a, &mut inv, N).then(|| std::array::from_fn(|i| std::array::from_fn(|k| inv[i * N + k])))
}

/// [`invert`] for a matrix whose size is known only at run time (rows of equal length; `None`
/// also when it is not square).
pub fn invert_rows(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    if m.iter().any(|r| r.len() != n) {
        return None;
    }
    let mut a: Vec<f64> = m.iter().flatten().copied().collect();
    let mut inv = vec![0.0; n * n];
    gauss_jordan(&mut a, &mut inv, n).then(|| inv.chunks(n.max(1)).take(n).map(<[f64]>::to_vec).collect())
}

/// Solves `a·x = b` by Gaussian elimination with partial pivoting and back substitution; `None`
/// when `a` is singular by [`PIVOT_TOLERANCE`] or the solution is not finite.
pub fn solve<const N: usize>(a: [[f64; N]; N], b: [f64; N]) -> Option<[f64; N]> {
    let mut a: Vec<f64> = a.iter().flatten().copied().collect();
    let mut b = b;
    solve_in_place(&mut a, &mut b, N).then_some(b)
}

/// [`solve`] for the row-major `n×n` matrix `a` (spoiled) with `b` (overwritten by `x`);
/// `false` when `a` is singular by [`PIVOT_TOLERANCE`] or the solution is not finite.
pub(crate) fn solve_in_place(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    let scale = scale_of(a);
    for col in 0..n {
        let Some(pivot) = pivot_row(a, n, col, scale) else { return false };
        if pivot != col {
            for k in 0..n {
                a.swap(col * n + k, pivot * n + k);
            }
            b.swap(col, pivot);
        }
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            for k in col..n {
                a[row * n + k] -= f * a[col * n + k];
            }
            b[row] -= f * b[col];
        }
    }
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row * n + k] * b[k]).sum();
        b[row] = (b[row] - s) / a[row * n + row];
    }
    b.iter().all(|v| v.is_finite())
}

/// Solves `a·x = b` for a symmetric positive definite `a` (row-major, `n×n` with `n = b.len()`)
/// by Cholesky factorisation; `None` when a pivot is not positive (`a` is not positive definite)
/// or is zero by [`is_zero_pivot`], or the solution is not finite.
pub(crate) fn cholesky_solve(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    debug_assert_eq!(a.len(), n * n);
    let scale = scale_of(a);
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if crate::not_above(d, 0.0) || is_zero_pivot(d, scale) {
            return None;
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / d;
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * y[k];
        }
        y[i] = s / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= l[k * n + i] * x[k];
        }
        x[i] = s / l[i * n + i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The inverse of the row-major `n×n` matrix `a` (spoiled) into `inv`, row-major; `false` when
/// singular by [`PIVOT_TOLERANCE`].
pub(crate) fn invert_in_place(a: &mut [f64], inv: &mut [f64], n: usize) -> bool {
    gauss_jordan(a, inv, n)
}

/// The Gauss–Newton normal equations of residuals `e` with Jacobian rows `j`: `(JᵀJ, Jᵀe)`.
pub fn normal_equations<const N: usize>(e: &[f64], j: &[[f64; N]]) -> ([[f64; N]; N], [f64; N]) {
    let mut h = [[0.0; N]; N];
    let mut g = [0.0; N];
    for (ei, ji) in e.iter().zip(j) {
        for a in 0..N {
            g[a] += ji[a] * ei;
            for b in 0..N {
                h[a][b] += ji[a] * ji[b];
            }
        }
    }
    (h, g)
}

/// The median (upper middle) of `v`, sorted in place; 0 for none.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
