//! Rigid transforms (rotation + translation), the pose type of targets and hand frames.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// A proper rigid transform: `p ↦ rotation · p + translation`. The rotation's columns are the
/// moving frame's axes expressed in the fixed frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RigidTransform {
    pub rotation: DMat3,
    pub translation: DVec3,
}

impl Default for RigidTransform {
    fn default() -> Self {
        RigidTransform::IDENTITY
    }
}

impl RigidTransform {
    pub const IDENTITY: RigidTransform = RigidTransform { rotation: DMat3::IDENTITY, translation: DVec3::ZERO };

    pub fn new(rotation: DMat3, translation: DVec3) -> RigidTransform {
        RigidTransform { rotation, translation }
    }

    /// From DTrack's 9 rotation numbers (column by column) and a position.
    pub fn from_dtrack(position: [f64; 3], rotation: [f64; 9]) -> RigidTransform {
        RigidTransform { rotation: DMat3::from_cols_array(&rotation), translation: DVec3::from_array(position) }
    }

    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    #[inline]
    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    /// The inverse map, `rotationᵀ · (p − translation)` (valid for orthonormal rotations).
    #[inline]
    pub fn inverse_transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation.transpose() * (p - self.translation)
    }

    #[inline]
    pub fn inverse_transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation.transpose() * v
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &RigidTransform) -> RigidTransform {
        RigidTransform { rotation: self.rotation * other.rotation, translation: self.transform_point(other.translation) }
    }

    pub fn inverse(&self) -> RigidTransform {
        let rt = self.rotation.transpose();
        RigidTransform { rotation: rt, translation: -(rt * self.translation) }
    }

    /// True when the rotation is orthonormal with determinant +1 within `tol`, and all finite.
    pub fn is_proper(&self, tol: f64) -> bool {
        let r = self.rotation;
        let should_be_identity = r.transpose() * r;
        let mut worst: f64 = 0.0;
        for (c, e) in [should_be_identity.x_axis, should_be_identity.y_axis, should_be_identity.z_axis]
            .iter()
            .zip([DVec3::X, DVec3::Y, DVec3::Z])
        {
            worst = worst.max((*c - e).abs().max_element());
        }
        self.translation.is_finite() && r.is_finite() && worst <= tol && (r.determinant() - 1.0).abs() <= tol
    }
}

/// Rotation of `v` about the unit axis `k` by `angle` (Rodrigues).
#[inline]
pub fn rotate_about(v: DVec3, k: DVec3, angle: f64) -> DVec3 {
    let (s, c) = angle.sin_cos();
    v * c + k.cross(v) * s + k * (k.dot(v) * (1.0 - c))
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_undoes_transform() {
        let r = DMat3::from_rotation_z(0.3) * DMat3::from_rotation_x(-1.1);
        let t = RigidTransform::new(r, DVec3::new(100.0, -20.0, 1500.0));
        let p = DVec3::new(3.0, 4.0, 5.0);
        let back = t.inverse_transform_point(t.transform_point(p));
        assert!((back - p).length() < 1e-12);
        let q = t.inverse().transform_point(t.transform_point(p));
        assert!((q - p).length() < 1e-12);
        assert!(t.is_proper(1e-12));
        // DTrack columns: rotation about z by 90° maps x to y: first column (0, 1, 0).
        let d = RigidTransform::from_dtrack([0.0; 3], [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert!((d.transform_vector(DVec3::X) - DVec3::Y).length() < 1e-15);
    }

    #[test]
    fn rodrigues_quarter_turn() {
        let v = rotate_about(DVec3::X, DVec3::Z, std::f64::consts::FRAC_PI_2);
        assert!((v - DVec3::Y).length() < 1e-15);
        assert!((wrap_angle(3.5 * std::f64::consts::PI) + 0.5 * std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(wrap_angle(std::f64::consts::PI), std::f64::consts::PI);
    }
}
