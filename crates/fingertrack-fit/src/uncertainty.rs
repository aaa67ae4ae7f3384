//! Statistical standard deviations of fitted centres and plane normals, from the fits' residuals.

use crate::{Circle3, symmetric_eigen3};
use glam::{DMat3, DVec3};

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// σ / √λ_min of a centre's 3×3 normal matrix `m` (the worst direction); infinite when the
/// smallest eigenvalue is not positive or is below 1e-9 of the largest (a direction the points
/// constrain a billion times less is taken as not constrained at all).
fn sd_from_normal_matrix(m: DMat3, sigma: f64) -> f64 {
    if !(m.is_finite() && sigma.is_finite()) {
        return f64::INFINITY;
    }
    let (values, _) = symmetric_eigen3(m);
    let smallest = values[0];
    if smallest > 1e-9 * values[2].max(1e-300) && smallest > 0.0 { sigma / smallest.sqrt() } else { f64::INFINITY }
}

/// Standard deviation (mm) of a fitted circle's centre, the worst direction: points `pts` on
/// the circle `c`, residual scale `sigma`. The in-plane directions from the centre to each point
/// constrain the centre with the radius profiled out, the plane fit its out-of-plane position.
/// Infinite when the points do not determine it (fewer than 3, all in one direction).
pub fn circle_centre_sd(pts: &[DVec3], c: &Circle3, sigma: f64) -> f64 {
    let n = c.normal.normalize_or_zero();
    let mut m = DMat3::ZERO;
    let mut b = DVec3::ZERO;
    let mut count = 0.0;
    for p in pts {
        let d = *p - c.center;
        let u = (d - n * n.dot(d)).normalize_or_zero();
        m += outer(u, u);
        b += u;
        count += 1.0;
    }
    if count < 3.0 {
        return f64::INFINITY;
    }
    let m = m - outer(b, b) / count + outer(n, n) * count;
    sd_from_normal_matrix(m, sigma)
}

/// Standard deviation (mm) of the common centre of concentric spheres fitted to `sets`, each set
/// with its own radius (profiled out), the worst direction; residual scale `sigma`.
pub fn sphere_centre_sd(sets: &[&[DVec3]], centre: DVec3, sigma: f64) -> f64 {
    let mut m = DMat3::ZERO;
    for set in sets {
        if set.is_empty() {
            continue;
        }
        let mut b = DVec3::ZERO;
        for p in *set {
            let u = (*p - centre).normalize_or_zero();
            m += outer(u, u);
            b += u;
        }
        m -= outer(b, b) / set.len() as f64;
    }
    sd_from_normal_matrix(m, sigma)
}

/// Statistical standard deviation (radians) of a fitted arc's plane normal: the out-of-plane
/// scatter `plane_rms` over the square root of the samples times the arc's smaller in-plane
/// spread (the normal tilts most easily about the arc's long chord). Samples are taken as
/// independent, so this is a lower bound when the errors are correlated in time.
pub fn plane_normal_sd(pts: &[DVec3], c: &Circle3) -> f64 {
    let n = pts.len() as f64;
    let mean = pts.iter().sum::<DVec3>() / n;
    let mut m = DMat3::ZERO;
    for p in pts {
        let d = *p - mean;
        let d = d - c.normal * c.normal.dot(d);
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let (values, _) = symmetric_eigen3(m / n);
    // values ascending: [≈0 (the normal), smaller in-plane, larger in-plane].
    let spread = values[1].max(0.0).sqrt();
    if spread > 0.0 { c.plane_rms / (n.sqrt() * spread) } else { f64::INFINITY }
}
