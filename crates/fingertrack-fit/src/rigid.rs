//! Best-fit rigid transform between labelled point sets (Horn's quaternion method).

use glam::{DMat3, DQuat, DVec3};

use crate::{
    DEGENERACY_RATIO, FitError, check_finite, covariance_eigenvalues3, not_above, quat_to_mat,
    symmetric_eigen4, to3,
};

/// A rigid transform `p ↦ rotation · p + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidFit {
    /// Proper rotation (orthonormal, determinant +1).
    pub rotation: DMat3,
    /// Translation (mm).
    pub translation: DVec3,
    /// RMS of `|rotation · fromᵢ + translation − toᵢ|` over the pairs (mm).
    pub rms: f64,
}

impl RigidFit {
    /// Applies the transform to a point.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// The rotation as a unit quaternion.
    pub fn rotation_quat(&self) -> DQuat {
        DQuat::from_mat3(&self.rotation).normalize()
    }
}

/// Best-fit rigid transform with `to[i] ≈ rotation · from[i] + translation`: minimises
/// `Σ |rotation · fromᵢ + translation − toᵢ|²` over proper rotations and translations.
///
/// Horn's closed form: after removing both centroids the optimal rotation's unit quaternion
/// is the eigenvector of the largest eigenvalue of a symmetric 4×4 matrix built from the
/// cross-covariance `Σ fromᵢ toᵢᵀ` ([`symmetric_eigen4`]); the translation maps the centroids
/// onto each other. The rotation is always proper (det +1), also when `to` is a mirror image
/// of `from`: then the best proper rotation is returned and `rms` shows the misfit.
///
/// Used to turn three or more labelled markers on the back of the hand into a 6-DOF pose.
///
/// # Errors
/// * [`FitError::Degenerate`] if `from` and `to` differ in length, either set's points
///   coincide or are collinear (a rotation about their line would be free), or the optimal
///   rotation is not unique;
/// * [`FitError::TooFewPoints`] for fewer than 3 pairs;
/// * [`FitError::NonFinite`] for NaN or infinite coordinates.
pub fn fit_rigid(from: &[DVec3], to: &[DVec3]) -> Result<RigidFit, FitError> {
    if from.len() != to.len() {
        return Err(FitError::Degenerate(
            "`from` and `to` have different lengths",
        ));
    }
    if from.len() < 3 {
        return Err(FitError::TooFewPoints {
            needed: 3,
            got: from.len(),
        });
    }
    check_finite(from, DVec3::is_finite)?;
    check_finite(to, DVec3::is_finite)?;
    let (ca, sa) = crate::centroid_scale3(from)?;
    let (cb, sb) = crate::centroid_scale3(to)?;
    let a: Vec<DVec3> = from.iter().map(|p| (*p - ca) / sa).collect();
    let b: Vec<DVec3> = to.iter().map(|p| (*p - cb) / sb).collect();
    for (set, what) in [
        (&a, "`from` points are collinear"),
        (&b, "`to` points are collinear"),
    ] {
        let pts: Vec<[f64; 3]> = set.iter().map(|p| to3(*p)).collect();
        let lam = covariance_eigenvalues3(&pts);
        if not_above(lam[1], DEGENERACY_RATIO * lam[2]) {
            return Err(FitError::Degenerate(what));
        }
    }
    // Cross-covariance S[i][j] = Σ aᵢ bⱼ (scaling does not change the optimal rotation).
    let mut s = [[0.0; 3]; 3];
    for (p, q) in a.iter().zip(&b) {
        let (p, q) = (p.to_array(), q.to_array());
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += p[i] * q[j];
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    // Σ bᵢ·(R aᵢ) = qᵀ N q for the unit quaternion q = (w, x, y, z) of R.
    let n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (lam, vecs) = symmetric_eigen4(n);
    let spread = lam[3].abs().max(lam[0].abs());
    if not_above(lam[3] - lam[2], 1e-12 * spread) {
        return Err(FitError::Degenerate("the best rotation is not unique"));
    }
    let rotation = quat_to_mat(vecs[3]);
    let translation = cb - rotation * ca;
    let sum2: f64 = from
        .iter()
        .zip(to)
        .map(|(p, q)| (rotation * *p + translation - *q).length_squared())
        .sum();
    let rms = (sum2 / from.len() as f64).sqrt();
    if rotation.is_finite() && translation.is_finite() && rms.is_finite() {
        Ok(RigidFit {
            rotation,
            translation,
            rms,
        })
    } else {
        Err(FitError::NonFinite)
    }
}
