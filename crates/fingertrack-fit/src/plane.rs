//! Total-least-squares plane and the common perpendicular of a set of normals.

use glam::{DMat3, DVec3};

use crate::{DEGENERACY_RATIO, FitError, check_finite, not_above, symmetric_eigen3};

/// A plane fitted to points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// A point on the plane: the centroid of the data (mm).
    pub point: DVec3,
    /// Unit normal. Its sign is arbitrary (not oriented by the data).
    pub normal: DVec3,
    /// RMS orthogonal distance of the points from the plane (mm).
    pub rms: f64,
}

impl Plane {
    /// Signed distance of `p` from the plane along `normal` (mm).
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        (p - self.point).dot(self.normal)
    }
}

/// Total-least-squares plane: minimises the sum of squared **orthogonal** distances
/// `Σ ((pᵢ − point)·normal)²`.
///
/// The plane passes through the centroid; its normal is the eigenvector of the smallest
/// eigenvalue of the (centred) scatter matrix.
///
/// # Errors
/// * [`FitError::TooFewPoints`] for fewer than 3 points;
/// * [`FitError::NonFinite`] if any coordinate is NaN or infinite;
/// * [`FitError::Degenerate`] if all points coincide, or they are (nearly) collinear: the
///   second-smallest scatter eigenvalue is at most [`DEGENERACY_RATIO`](crate::DEGENERACY_RATIO)
///   times the largest, so the normal is undetermined.
pub fn fit_plane(points: &[DVec3]) -> Result<Plane, FitError> {
    if points.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: points.len(),
        });
    }
    check_finite(points, DVec3::is_finite)?;
    let (c, s) = crate::centroid_scale3(points)?;
    // Scatter of the normalised points (unit RMS spread).
    let mut m = DMat3::ZERO;
    for p in points {
        let d = (*p - c) / s;
        m += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let (lam, vecs) = symmetric_eigen3(m);
    if not_above(lam[1], DEGENERACY_RATIO * lam[2]) {
        return Err(FitError::Degenerate(
            "points are collinear: the plane is undetermined",
        ));
    }
    let normal = vecs.x_axis.normalize();
    let n = points.len() as f64;
    let rms = (points
        .iter()
        .map(|p| ((*p - c).dot(normal)).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let plane = Plane {
        point: c,
        normal,
        rms,
    };
    if c.is_finite() && normal.is_finite() && rms.is_finite() {
        Ok(plane)
    } else {
        Err(FitError::NonFinite)
    }
}

/// Result of [`common_perpendicular`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommonPerpendicular {
    /// Unit vector most nearly perpendicular to all normals. Its sign is arbitrary.
    pub direction: DVec3,
    /// RMS of `direction · nᵢ` over the (normalised) normals: 0 when it is exactly
    /// perpendicular to all of them (dimensionless, ≈ the RMS angle error in radians).
    pub residual: f64,
    /// Second-smallest eigenvalue divided by the largest eigenvalue of `Σ nᵢ nᵢᵀ` (between 0
    /// and 1). Near 0 the normals are (nearly) parallel and `direction` is undetermined within
    /// the plane perpendicular to them; spread normals give values well above 0.
    pub conditioning: f64,
}

/// The unit vector most nearly perpendicular to all given normals: minimises
/// `Σ (d·nᵢ)²` over unit `d`, i.e. the eigenvector of the smallest eigenvalue of `Σ nᵢ nᵢᵀ`.
///
/// In calibration the normals are the flexion-plane normals of the long fingers and the
/// result is the hand's up vector (whose sign the caller fixes). Each normal is normalised
/// before use, so their lengths do not weight the fit.
///
/// Parallel normals do **not** raise an error: check
/// [`conditioning`](CommonPerpendicular::conditioning).
///
/// # Errors
/// * [`FitError::TooFewPoints`] for fewer than 2 normals;
/// * [`FitError::NonFinite`] if a normal has a NaN or infinite component;
/// * [`FitError::Degenerate`] if a normal has zero length.
pub fn common_perpendicular(normals: &[DVec3]) -> Result<CommonPerpendicular, FitError> {
    if normals.len() < 2 {
        return Err(FitError::TooFewPoints {
            needed: 2,
            got: normals.len(),
        });
    }
    check_finite(normals, DVec3::is_finite)?;
    let mut unit = Vec::with_capacity(normals.len());
    for n in normals {
        // Scale first so that huge or tiny (but finite) vectors normalise safely.
        let m = n.abs().max_element();
        if not_above(m, 0.0) {
            return Err(FitError::Degenerate("a normal has zero length"));
        }
        let u = (*n / m).normalize();
        if !u.is_finite() {
            return Err(FitError::Degenerate("a normal has zero length"));
        }
        unit.push(u);
    }
    let mut m = DMat3::ZERO;
    for u in &unit {
        m += DMat3::from_cols(*u * u.x, *u * u.y, *u * u.z);
    }
    let (lam, vecs) = symmetric_eigen3(m);
    let direction = vecs.x_axis.normalize();
    let k = unit.len() as f64;
    let residual = (unit.iter().map(|u| u.dot(direction).powi(2)).sum::<f64>() / k).sqrt();
    let conditioning = (lam[1] / lam[2]).clamp(0.0, 1.0);
    if direction.is_finite() && residual.is_finite() && conditioning.is_finite() {
        Ok(CommonPerpendicular {
            direction,
            residual,
            conditioning,
        })
    } else {
        Err(FitError::NonFinite)
    }
}
