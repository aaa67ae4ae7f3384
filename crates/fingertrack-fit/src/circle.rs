//! Circles in the plane and in space, and the angular coverage of an arc.

use std::f64::consts::TAU;

use glam::{DVec2, DVec3};

use crate::linalg::{hyper_fit, jacobi_eigen, kasa_fit};
use crate::sphere::{MAX_RADIUS_RATIO, refine_concentric};
use crate::{DEGENERACY_RATIO, FitError, check_finite, exceeds, fit_plane, lm, not_above};

/// A circle fitted to 2-D points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle2 {
    /// Centre (mm).
    pub center: DVec2,
    /// Radius (mm).
    pub radius: f64,
    /// RMS geometric residual `| |p − center| − radius |` (mm).
    pub rms: f64,
}

/// Least-squares circle in the plane: minimises the sum of squared geometric distances
/// `Σ (|pᵢ − center| − radius)²`.
///
/// The start is the algebraic hyper fit of Al-Sharadqa & Chernov on the centred, scaled
/// data (essentially unbiased on partial arcs, unlike the Kåsa fit, which shrinks the radius
/// on short arcs); it is refined by Levenberg–Marquardt on the geometric distances.
///
/// # Errors
/// * [`FitError::TooFewPoints`] for fewer than 3 points;
/// * [`FitError::NonFinite`] for NaN or infinite coordinates;
/// * [`FitError::Degenerate`] if the points coincide, are collinear (smaller covariance
///   eigenvalue at most [`DEGENERACY_RATIO`](crate::DEGENERACY_RATIO) times the larger), or lie so
///   close to a line that the radius exceeds 10⁶ times their spread;
/// * [`FitError::NoConvergence`] if the refinement does not converge.
pub fn fit_circle_2d(points: &[DVec2]) -> Result<Circle2, FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: points.len(),
        });
    }
    check_finite(points, DVec2::is_finite)?;
    let n = points.len() as f64;
    let c = points.iter().copied().sum::<DVec2>() / n;
    let s2 = points
        .iter()
        .map(|p| (*p - c).length_squared())
        .sum::<f64>()
        / n;
    let s = crate::finite_scale(c.is_finite(), c.abs().max_element(), s2)?;
    let pts: Vec<[f64; 2]> = points.iter().map(|p| ((*p - c) / s).to_array()).collect();
    let mut cov = [[0.0; 2]; 2];
    for p in &pts {
        cov[0][0] += p[0] * p[0];
        cov[0][1] += p[0] * p[1];
        cov[1][0] += p[1] * p[0];
        cov[1][1] += p[1] * p[1];
    }
    let lam = jacobi_eigen(cov).0;
    if not_above(lam[0], DEGENERACY_RATIO * lam[1]) {
        return Err(FitError::Degenerate(
            "points are collinear: the circle is undetermined",
        ));
    }
    let (c0, r0) = hyper_fit::<2, 4>(&pts)
        .or_else(|| kasa_fit::<2>(&pts))
        .ok_or(FitError::Degenerate(
            "points are collinear: the circle is undetermined",
        ))?;
    let (cc, radii, cost) = refine_concentric::<2>(&[&pts], c0, &[r0])?;
    let circle = Circle2 {
        center: c + s * DVec2::from_array(cc),
        radius: s * radii[0],
        rms: s * (cost / n).sqrt(),
    };
    if circle.center.is_finite() && circle.radius.is_finite() && circle.rms.is_finite() {
        Ok(circle)
    } else {
        Err(FitError::NonFinite)
    }
}

/// A circle in space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle3 {
    /// Centre (mm).
    pub center: DVec3,
    /// Unit normal of the circle's plane. Its sign is arbitrary (it follows the plane fit).
    pub normal: DVec3,
    /// Radius (mm).
    pub radius: f64,
    /// RMS 3-D distance from the points to the circle (mm): with `h` the out-of-plane
    /// distance and `ρ` the in-plane distance from the centre, the distance is `√(h² + (ρ − r)²)`.
    pub rms: f64,
    /// RMS out-of-plane distance `h` (mm).
    pub plane_rms: f64,
    /// Angular extent covered by the points around the centre, in degrees: 360 minus the
    /// largest angular gap between them (see [`arc_coverage_deg`]).
    pub arc_deg: f64,
}

/// A circle in space, fitted to points sampled on (part of) it.
///
/// Steps: total-least-squares plane ([`fit_plane`]); points projected into it; 2-D circle fit
/// ([`fit_circle_2d`]: hyper fit + geometric refinement); back to 3-D. Finally a joint
/// Levenberg–Marquardt refinement of centre (3), normal (2) and radius (1) minimises the sum
/// of squared **3-D distances** from the points to the circle, `Σ (hᵢ² + (ρᵢ − r)²)`.
///
/// In calibration the points are a fingertip marker swung about its MCP: `center` is the
/// joint, `radius` the straight-finger marker distance, `normal` the flexion-plane normal.
///
/// # Errors
/// * [`FitError::TooFewPoints`] for fewer than 3 points;
/// * [`FitError::NonFinite`] for NaN or infinite coordinates;
/// * [`FitError::Degenerate`] if the points coincide or are (nearly) collinear (see
///   [`fit_plane`] and [`fit_circle_2d`]);
/// * [`FitError::NoConvergence`] if a refinement does not converge.
///
/// A short arc is not an error; check [`arc_deg`](Circle3::arc_deg).
pub fn fit_circle_3d(points: &[DVec3]) -> Result<Circle3, FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: points.len(),
        });
    }
    check_finite(points, DVec3::is_finite)?;
    let plane = fit_plane(points)?;
    let origin = plane.point;
    let (_, s) = crate::centroid_scale3(points)?;
    let pts: Vec<DVec3> = points.iter().map(|p| (*p - origin) / s).collect();
    let (t1, t2) = plane.normal.any_orthonormal_pair();
    let flat: Vec<DVec2> = pts
        .iter()
        .map(|p| DVec2::new(p.dot(t1), p.dot(t2)))
        .collect();
    let c2 = fit_circle_2d(&flat)?;

    let start = CircleState {
        c: t1 * c2.center.x + t2 * c2.center.y,
        n: plane.normal,
        r: c2.radius,
    };
    let (fit, _) = refine_circle3(&pts, start)?;
    if exceeds(fit.r.abs(), MAX_RADIUS_RATIO)
        || exceeds(fit.c.abs().max_element(), MAX_RADIUS_RATIO)
    {
        return Err(FitError::Degenerate(
            "points are too close to a line: the radius is undetermined",
        ));
    }

    // Residuals, in normalised units.
    let (u1, u2) = fit.n.any_orthonormal_pair();
    let mut sum_h2 = 0.0;
    let mut sum_d2 = 0.0;
    let mut angles = Vec::with_capacity(pts.len());
    for p in &pts {
        let w = *p - fit.c;
        let h = w.dot(fit.n);
        let q = w - h * fit.n;
        let rho = q.length();
        sum_h2 += h * h;
        sum_d2 += h * h + (rho - fit.r.abs()).powi(2);
        angles.push(q.dot(u2).atan2(q.dot(u1)));
    }
    let n = pts.len() as f64;
    let circle = Circle3 {
        center: origin + s * fit.c,
        normal: fit.n,
        radius: s * fit.r.abs(),
        rms: s * (sum_d2 / n).sqrt(),
        plane_rms: s * (sum_h2 / n).sqrt(),
        arc_deg: arc_coverage_deg(&mut angles),
    };
    let finite = circle.center.is_finite()
        && circle.normal.is_finite()
        && circle.radius.is_finite()
        && circle.rms.is_finite()
        && circle.plane_rms.is_finite();
    if finite {
        Ok(circle)
    } else {
        Err(FitError::NonFinite)
    }
}

/// Parameters of a circle in space during refinement (normalised coordinates).
#[derive(Clone, Copy, Debug)]
struct CircleState {
    c: DVec3,
    n: DVec3,
    r: f64,
}

/// Joint geometric refinement of a 3-D circle. Each point contributes two residuals, the
/// out-of-plane distance `h = (p − c)·n` and the in-plane radial error `ρ − r` with
/// `ρ = |(p − c) − h n|`; their squares sum to the squared 3-D distance to the circle.
/// The normal is updated on the sphere through a local basis `(t₁, t₂)` of its tangent plane.
fn refine_circle3(pts: &[DVec3], start: CircleState) -> Result<(CircleState, f64), FitError> {
    // In-plane unit radial direction and distance (an arbitrary tangent if p is on the axis).
    let radial = |q: DVec3, t1: DVec3| -> (DVec3, f64) {
        let rho = q.length();
        if rho > 0.0 { (q / rho, rho) } else { (t1, 0.0) }
    };
    let cost = |st: &CircleState| -> f64 {
        pts.iter()
            .map(|p| {
                let w = *p - st.c;
                let h = w.dot(st.n);
                let rho = (w - h * st.n).length();
                h * h + (rho - st.r).powi(2)
            })
            .sum()
    };
    let normal_eq = |st: &CircleState, jtj: &mut [f64], jtr: &mut [f64]| -> f64 {
        jtj.iter_mut().for_each(|v| *v = 0.0);
        jtr.iter_mut().for_each(|v| *v = 0.0);
        let (t1, t2) = st.n.any_orthonormal_pair();
        let mut f = 0.0;
        let mut accumulate = |g: &[f64; 6], r: f64| {
            for a in 0..6 {
                jtr[a] += g[a] * r;
                for b in 0..6 {
                    jtj[a * 6 + b] += g[a] * g[b];
                }
            }
        };
        for p in pts {
            let w = *p - st.c;
            let h = w.dot(st.n);
            let (e, rho) = radial(w - h * st.n, t1);
            let dr = rho - st.r;
            f += h * h + dr * dr;
            // Parameters: δc (3), δα, δβ (normal tilt along t₁, t₂), δr.
            // ∂h/∂c = −n, ∂h/∂α = w·t₁, ∂h/∂β = w·t₂.
            let gh = [-st.n.x, -st.n.y, -st.n.z, w.dot(t1), w.dot(t2), 0.0];
            // ∂ρ/∂c = −e, ∂ρ/∂α = −h e·t₁, ∂ρ/∂β = −h e·t₂, ∂(ρ − r)/∂r = −1.
            let gr = [-e.x, -e.y, -e.z, -h * e.dot(t1), -h * e.dot(t2), -1.0];
            accumulate(&gh, h);
            accumulate(&gr, dr);
        }
        f
    };
    let apply = |st: &CircleState, d: &[f64]| -> CircleState {
        let (t1, t2) = st.n.any_orthonormal_pair();
        CircleState {
            c: st.c + DVec3::new(d[0], d[1], d[2]),
            n: (st.n + d[3] * t1 + d[4] * t2).normalize(),
            r: st.r + d[5],
        }
    };
    lm::minimize(start, 6, normal_eq, cost, apply)
}

/// Angular coverage in degrees of a set of angles (radians, any range): 360 minus the largest
/// circular gap between consecutive angles.
///
/// E.g. angles spanning 10°…50° give 40; angles 350° and 10° give 20 (the arc wraps around);
/// a single angle (or all equal) gives 0; an empty slice gives 0.
///
/// The slice is modified: finite angles are wrapped into `[0, 2π)` and the whole slice is
/// sorted ascending (by `f64::total_cmp`). Non-finite entries are ignored by the computation
/// (they sort to the ends).
pub fn arc_coverage_deg(angles: &mut [f64]) -> f64 {
    for a in angles.iter_mut() {
        if a.is_finite() {
            let mut w = a.rem_euclid(TAU);
            if w >= TAU {
                w -= TAU;
            }
            *a = w;
        }
    }
    angles.sort_by(f64::total_cmp);
    let finite: Vec<f64> = angles.iter().copied().filter(|a| a.is_finite()).collect();
    let (Some(&first), Some(&last)) = (finite.first(), finite.last()) else {
        return 0.0;
    };
    let mut max_gap = first + TAU - last;
    for pair in finite.windows(2) {
        max_gap = max_gap.max(pair[1] - pair[0]);
    }
    (360.0 - max_gap.to_degrees()).clamp(0.0, 360.0)
}
