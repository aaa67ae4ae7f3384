//! Jacobi eigen-decomposition of symmetric matrices, and the algebraic circle/sphere fits built
//! on it (their linear solves are [`crate::dense`]'s).
//!
//! Index loops are used on purpose: they read like the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::not_above;

/// Eigen-decomposition of the symmetric part of an `N×N` matrix by cyclic Jacobi rotations.
///
/// Returns `(values, vectors)` with the eigenvalues ascending and `vectors[k]` the unit
/// eigenvector of `values[k]`. The number of sweeps is bounded, so NaN input terminates (and
/// yields NaN output).
pub(crate) fn jacobi_eigen<const N: usize>(m: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    let mut a = [[0.0; N]; N];
    let mut v = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            a[i][j] = 0.5 * (m[i][j] + m[j][i]);
        }
        v[i][i] = 1.0;
    }
    for sweep in 0..100 {
        let mut off = 0.0;
        for p in 0..N {
            for q in p + 1..N {
                off += a[p][q] * a[p][q];
            }
        }
        if off == 0.0 || !off.is_finite() {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                // Once converging, an element that no longer changes either diagonal entry in
                // floating point is set to zero outright.
                let g = 100.0 * apq.abs();
                if sweep > 3
                    && a[p][p].abs() + g == a[p][p].abs()
                    && a[q][q].abs() + g == a[q][q].abs()
                {
                    a[p][q] = 0.0;
                    a[q][p] = 0.0;
                    continue;
                }
                // Rotation in the (p, q) plane that annihilates a[p][q]: with
                // θ = (a_qq − a_pp) / (2 a_pq), t = tan φ is the smaller root of t² + 2θt − 1 = 0.
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // a ← a·J (columns p, q), then a ← Jᵀ·a (rows p, q).
                for k in 0..N {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                a[p][q] = 0.0;
                a[q][p] = 0.0;
                for k in 0..N {
                    let (vkp, vkq) = (v[k][p], v[k][q]);
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order = [0usize; N];
    for (i, o) in order.iter_mut().enumerate() {
        *o = i;
    }
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let mut values = [0.0; N];
    let mut vectors = [[0.0; N]; N];
    for (k, &i) in order.iter().enumerate() {
        values[k] = a[i][i];
        for r in 0..N {
            vectors[k][r] = v[r][i];
        }
    }
    (values, vectors)
}

/// Converts the algebraic parameters `A = (a, b₁..b_D, d)` of `a|p|² + b·p + d = 0` into a
/// centre and radius. `None` when `a` is (numerically) zero — a line or plane — or the radius is
/// imaginary.
fn algebraic_to_geometric<const D: usize>(coef: &[f64]) -> Option<([f64; D], f64)> {
    let a = coef[0];
    let norm = coef.iter().map(|c| c * c).sum::<f64>().sqrt();
    if not_above(a.abs(), 1e-12 * norm) {
        return None;
    }
    let mut centre = [0.0; D];
    let mut b2 = 0.0;
    for j in 0..D {
        centre[j] = -coef[1 + j] / (2.0 * a);
        b2 += coef[1 + j] * coef[1 + j];
    }
    let r2 = (b2 - 4.0 * a * coef[D + 1]) / (4.0 * a * a);
    (r2 > 0.0 && r2.is_finite()).then(|| (centre, r2.sqrt()))
}

/// Hyper-accurate algebraic circle (`D = 2`) or sphere (`D = 3`) fit; `K` must be `D + 2`.
///
/// The points must already be centred on their centroid (and should be scaled to unit RMS
/// spread). Minimises `AᵀMA` subject to `AᵀNA = 1`, where `M` is the moment matrix of the rows
/// `(|p|², p, 1)` and `N` the hyper constraint matrix (twice Taubin's minus Pratt's), which for
/// centred data is `N = [[8 z̄, 0, 2], [0, I, 0], [2, 0, 0]]` with `z̄` the mean of `|p|²`.
/// The solution is the generalised eigenvector `M A = η N A` with the smallest positive `η`,
/// computed via the symmetric problem `(Y N⁻¹ Y) A* = η A*`, `Y = M^{1/2}`, `A = Y⁻¹ A*`.
/// When `M` is (numerically) singular the data are exact and `A` is its null vector.
pub(crate) fn hyper_fit<const D: usize, const K: usize>(
    pts: &[[f64; D]],
) -> Option<([f64; D], f64)> {
    debug_assert_eq!(K, D + 2);
    let n = pts.len() as f64;
    let mut m = [[0.0; K]; K];
    for p in pts {
        let mut row = [0.0; K];
        row[0] = p.iter().map(|x| x * x).sum();
        row[1..=D].copy_from_slice(p);
        row[K - 1] = 1.0;
        for i in 0..K {
            for j in 0..K {
                m[i][j] += row[i] * row[j] / n;
            }
        }
    }
    let zbar = m[0][K - 1];
    let (lam, vecs) = jacobi_eigen(m);
    let lmax = lam[K - 1];
    if not_above(lmax, 0.0) || !lmax.is_finite() {
        return None;
    }
    if lam[0] <= 1e-12 * lmax {
        return algebraic_to_geometric::<D>(&vecs[0]);
    }
    // N⁻¹ for centred data: [[0, 0, ½], [0, I, 0], [½, 0, −2 z̄]].
    let mut ninv = [[0.0; K]; K];
    ninv[0][K - 1] = 0.5;
    ninv[K - 1][0] = 0.5;
    ninv[K - 1][K - 1] = -2.0 * zbar;
    for j in 1..=D {
        ninv[j][j] = 1.0;
    }
    let mut y = [[0.0; K]; K];
    let mut yinv = [[0.0; K]; K];
    for k in 0..K {
        let s = lam[k].sqrt();
        for i in 0..K {
            for j in 0..K {
                let vv = vecs[k][i] * vecs[k][j];
                y[i][j] += s * vv;
                yinv[i][j] += vv / s;
            }
        }
    }
    let mut w = [[0.0; K]; K];
    for i in 0..K {
        for j in 0..K {
            let mut s = 0.0;
            for k in 0..K {
                for l in 0..K {
                    s += y[i][k] * ninv[k][l] * y[l][j];
                }
            }
            w[i][j] = s;
        }
    }
    let (eta, evecs) = jacobi_eigen(w);
    let k = (0..K).find(|&k| eta[k] > 0.0)?;
    let mut coef = [0.0; K];
    for i in 0..K {
        for j in 0..K {
            coef[i] += yinv[i][j] * evecs[k][j];
        }
    }
    algebraic_to_geometric::<D>(&coef)
}

/// Simple linear (Kåsa) circle/sphere fit: minimises `Σ (|p − c|² − r²)²`, linear in
/// `(c, r² − |c|²)`. Biased towards small radii on short arcs; used only as a fallback start
/// (and as a comparison in the tests). Points should be centred and scaled.
pub(crate) fn kasa_fit<const D: usize>(pts: &[[f64; D]]) -> Option<([f64; D], f64)> {
    // Unknowns x = (c₁..c_D, k) with 2 c·p + k = |p|², k = r² − |c|².
    let n = D + 1;
    let mut ata = vec![0.0; n * n];
    let mut atb = vec![0.0; n];
    for p in pts {
        let mut row = vec![0.0; n];
        for j in 0..D {
            row[j] = 2.0 * p[j];
        }
        row[D] = 1.0;
        let z: f64 = p.iter().map(|x| x * x).sum();
        for i in 0..n {
            atb[i] += row[i] * z;
            for j in 0..n {
                ata[i * n + j] += row[i] * row[j];
            }
        }
    }
    let x = crate::dense::cholesky_solve(&ata, &atb)?;
    let mut c = [0.0; D];
    c.copy_from_slice(&x[..D]);
    let r2 = x[D] + c.iter().map(|v| v * v).sum::<f64>();
    (r2 > 0.0 && r2.is_finite()).then(|| (c, r2.sqrt()))
}
