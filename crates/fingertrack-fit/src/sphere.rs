//! Spheres (and the shared radial-distance refinement also used for 2-D circles).

use glam::DVec3;

use crate::dense::cholesky_solve;
use crate::linalg::{hyper_fit, kasa_fit};
use crate::{
    DEGENERACY_RATIO, FitError, check_finite, covariance_eigenvalues3, exceeds, lm, not_above, to3,
};

/// Radii beyond this many data spreads mean the points are too flat to determine a centre.
pub(crate) const MAX_RADIUS_RATIO: f64 = 1e6;

/// A sphere fitted to points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre (mm).
    pub center: DVec3,
    /// Radius (mm).
    pub radius: f64,
    /// RMS geometric residual `| |p − center| − radius |` (mm).
    pub rms: f64,
}

/// Least-squares sphere: minimises the sum of squared geometric distances
/// `Σ (|pᵢ − center| − radius)²`.
///
/// Starts from the algebraic hyper fit (falling back to the linear Kåsa fit if that has no
/// real solution) on the centred, scaled data and refines by Levenberg–Marquardt. Works on
/// partial caps; on a 60° cap (points within 30° of the cap's axis) with 0.25 mm noise the
/// centre is good to about a millimetre.
///
/// # Errors
/// * [`FitError::TooFewPoints`] for fewer than 4 points;
/// * [`FitError::NonFinite`] for NaN or infinite coordinates;
/// * [`FitError::Degenerate`] if the points coincide, are coplanar (smallest covariance
///   eigenvalue at most [`DEGENERACY_RATIO`](crate::DEGENERACY_RATIO) times the largest: a circle
///   lies on infinitely many spheres), or are so flat that the radius exceeds 10⁶ times their
///   spread;
/// * [`FitError::NoConvergence`] if the refinement does not converge.
pub fn fit_sphere(points: &[DVec3]) -> Result<Sphere, FitError> {
    if points.len() < 4 {
        return Err(FitError::TooFewPoints {
            needed: 4,
            got: points.len(),
        });
    }
    check_finite(points, DVec3::is_finite)?;
    let (c, s) = crate::centroid_scale3(points)?;
    let pts: Vec<[f64; 3]> = points.iter().map(|p| to3((*p - c) / s)).collect();
    let lam = covariance_eigenvalues3(&pts);
    if not_above(lam[0], DEGENERACY_RATIO * lam[2]) {
        return Err(FitError::Degenerate(
            "points are coplanar: the sphere is undetermined",
        ));
    }
    let (c0, r0) = hyper_fit::<3, 5>(&pts)
        .or_else(|| kasa_fit::<3>(&pts))
        .ok_or(FitError::Degenerate("points do not determine a sphere"))?;
    let (cc, radii, cost) = refine_concentric::<3>(&[&pts], c0, &[r0])?;
    let sphere = Sphere {
        center: c + s * DVec3::from_array(cc),
        radius: s * radii[0],
        rms: s * (cost / points.len() as f64).sqrt(),
    };
    if sphere.center.is_finite() && sphere.radius.is_finite() && sphere.rms.is_finite() {
        Ok(sphere)
    } else {
        Err(FitError::NonFinite)
    }
}

/// Several point sets on concentric spheres: one shared centre, one radius per set.
/// Minimises `Σⱼ Σᵢ (|pⱼᵢ − center| − rⱼ)²` over all points of all sets.
///
/// Used for the thumb: the tip and nail markers of a straight thumb circled about its base
/// lie on two spheres around the CMC. The start is a joint linear fit
/// (`2 c·p + kⱼ = |p|²`), refined by Levenberg–Marquardt.
///
/// Returns `(center, radii, rms)`: the centre (mm), the radius of each set in input order
/// (mm), and the RMS geometric residual over all points (mm).
///
/// # Errors
/// * [`FitError::TooFewPoints`] if `sets` is empty (`needed: 4`), a set is empty
///   (`needed: 1, got: 0`), or there are fewer points in total than unknowns plus one
///   (`needed: 4 + (sets − 1)`);
/// * [`FitError::NonFinite`] for NaN or infinite coordinates;
/// * [`FitError::Degenerate`] if all points coincide, or the sets do not determine a common
///   centre (every set lies in a plane and the planes are parallel, e.g. coaxial circles), or
///   the radius exceeds 10⁶ times the data spread;
/// * [`FitError::NoConvergence`] if the refinement does not converge.
pub fn fit_concentric_spheres(sets: &[&[DVec3]]) -> Result<(DVec3, Vec<f64>, f64), FitError> {
    if sets.is_empty() {
        return Err(FitError::TooFewPoints { needed: 4, got: 0 });
    }
    if sets.iter().any(|s| s.is_empty()) {
        return Err(FitError::TooFewPoints { needed: 1, got: 0 });
    }
    let m = sets.len();
    let total: usize = sets.iter().map(|s| s.len()).sum();
    if total < 3 + m + 1 {
        return Err(FitError::TooFewPoints {
            needed: 3 + m + 1,
            got: total,
        });
    }
    for set in sets {
        check_finite(set, DVec3::is_finite)?;
    }
    let all: Vec<DVec3> = sets.iter().flat_map(|s| s.iter().copied()).collect();
    let (c, s) = crate::centroid_scale3(&all)?;
    let norm: Vec<Vec<[f64; 3]>> = sets
        .iter()
        .map(|set| set.iter().map(|p| to3((*p - c) / s)).collect())
        .collect();
    let refs: Vec<&[[f64; 3]]> = norm.iter().map(|v| v.as_slice()).collect();
    let (c0, r0) = joint_linear_start(&refs).ok_or(FitError::Degenerate(
        "the point sets do not determine a common centre (e.g. all lie in parallel planes)",
    ))?;
    let (cc, radii, cost) = refine_concentric::<3>(&refs, c0, &r0)?;
    let centre = c + s * DVec3::from_array(cc);
    let radii: Vec<f64> = radii.iter().map(|r| s * r).collect();
    let rms = s * (cost / total as f64).sqrt();
    if centre.is_finite() && rms.is_finite() && radii.iter().all(|r| r.is_finite()) {
        Ok((centre, radii, rms))
    } else {
        Err(FitError::NonFinite)
    }
}

/// Linear least squares for `2 c·p + kⱼ = |p|²` over all sets (`kⱼ = rⱼ² − |c|²`); the normal
/// equations are solved by Cholesky under the one singularity rule ([`crate::PIVOT_TOLERANCE`]), so a configuration that
/// does not fix the centre gives `None`.
fn joint_linear_start(sets: &[&[[f64; 3]]]) -> Option<([f64; 3], Vec<f64>)> {
    let m = sets.len();
    let n = 3 + m;
    let mut ata = vec![0.0; n * n];
    let mut atb = vec![0.0; n];
    let mut row = vec![0.0; n];
    for (j, set) in sets.iter().enumerate() {
        for p in set.iter() {
            row.iter_mut().for_each(|x| *x = 0.0);
            row[..3].copy_from_slice(&[2.0 * p[0], 2.0 * p[1], 2.0 * p[2]]);
            row[3 + j] = 1.0;
            let z = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
            for a in 0..n {
                atb[a] += row[a] * z;
                for b in 0..n {
                    ata[a * n + b] += row[a] * row[b];
                }
            }
        }
    }
    let x = cholesky_solve(&ata, &atb)?;
    let c = [x[0], x[1], x[2]];
    let c2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    let mut radii = Vec::with_capacity(m);
    for k in &x[3..] {
        let r2 = k + c2;
        if not_above(r2, 0.0) {
            return None;
        }
        radii.push(r2.sqrt());
    }
    Some((c, radii))
}

/// Geometric refinement of concentric circles (`D = 2`) or spheres (`D = 3`): minimises
/// `Σⱼ Σᵢ (|pⱼᵢ − c| − rⱼ)²` by Levenberg–Marquardt. Works in the caller's (normalised)
/// coordinates; returns the centre, the radii and the final cost.
pub(crate) fn refine_concentric<const D: usize>(
    sets: &[&[[f64; D]]],
    centre: [f64; D],
    radii: &[f64],
) -> Result<([f64; D], Vec<f64>, f64), FitError> {
    debug_assert!(D <= 3);
    let m = sets.len();
    let n = D + m;
    let mut start = Vec::with_capacity(n);
    start.extend_from_slice(&centre);
    start.extend_from_slice(radii);

    // Radial unit vector and distance of p from c (an arbitrary axis if p == c).
    let radial = |p: &[f64; D], c: &[f64]| -> ([f64; D], f64) {
        let mut d = [0.0; D];
        let mut len2 = 0.0;
        for k in 0..D {
            d[k] = p[k] - c[k];
            len2 += d[k] * d[k];
        }
        let len = len2.sqrt();
        if len > 0.0 {
            d.iter_mut().for_each(|x| *x /= len);
        } else {
            d = [0.0; D];
            d[0] = 1.0;
        }
        (d, len)
    };
    let cost = |x: &Vec<f64>| -> f64 {
        let mut f = 0.0;
        for (j, set) in sets.iter().enumerate() {
            for p in set.iter() {
                let r = radial(p, &x[..D]).1 - x[D + j];
                f += r * r;
            }
        }
        f
    };
    let normal_eq = |x: &Vec<f64>, jtj: &mut [f64], jtr: &mut [f64]| -> f64 {
        jtj.iter_mut().for_each(|v| *v = 0.0);
        jtr.iter_mut().for_each(|v| *v = 0.0);
        let mut f = 0.0;
        for (j, set) in sets.iter().enumerate() {
            for p in set.iter() {
                let (u, len) = radial(p, &x[..D]);
                let r = len - x[D + j];
                f += r * r;
                // Residual gradient: ∂r/∂c = −u, ∂r/∂rⱼ = −1.
                let mut g = [0.0; 4];
                for k in 0..D {
                    g[k] = -u[k];
                }
                g[D] = -1.0;
                let idx = |k: usize| if k < D { k } else { D + j };
                for a in 0..=D {
                    jtr[idx(a)] += g[a] * r;
                    for b in 0..=D {
                        jtj[idx(a) * n + idx(b)] += g[a] * g[b];
                    }
                }
            }
        }
        f
    };
    let apply =
        |x: &Vec<f64>, d: &[f64]| -> Vec<f64> { x.iter().zip(d).map(|(a, b)| a + b).collect() };
    let (x, f) = lm::minimize(start, n, normal_eq, cost, apply)?;
    let mut c = [0.0; D];
    c.copy_from_slice(&x[..D]);
    let radii: Vec<f64> = x[D..].to_vec();
    if radii.iter().any(|r| exceeds(r.abs(), MAX_RADIUS_RATIO))
        || c.iter().any(|v| exceeds(v.abs(), MAX_RADIUS_RATIO))
    {
        return Err(FitError::Degenerate(
            "points are too flat: the radius is undetermined",
        ));
    }
    // Distances are non-negative, so replacing r by |r| never raises the cost.
    let radii = radii.iter().map(|r| r.abs()).collect();
    Ok((c, radii, f))
}
