//! Least-squares fits for fingertrack's per-user calibration.
//!
//! The calibration data are fingertip marker positions in millimetres, expressed in the
//! coordinates of the rigid target on the back of the hand:
//!
//! * a straight long finger swung about its base joint (MCP) traces a **partial circular arc**
//!   (typically 40°–120°, radius 60–110 mm); [`fit_circle_3d`] recovers the joint centre, the
//!   flexion-plane normal and the radius;
//! * the normals of all flexion planes contain the hand's up vector, which
//!   [`common_perpendicular`] recovers;
//! * the straight thumb circled about its base traces part of a **sphere cap**;
//!   [`fit_sphere`] / [`fit_concentric_spheres`] recover the base (CMC) and the radii;
//! * three or more labelled markers give a 6-DOF pose via [`fit_rigid`].
//!
//! # Method
//!
//! Circle and sphere fits start from the algebraic *hyper* fit (Al-Sharadqa & Chernov), which,
//! unlike the simple linear (Kåsa) fit, has no essential bias on short arcs; they are then
//! refined by Levenberg–Marquardt on the geometric (orthogonal) distances, which is the
//! maximum-likelihood estimate for isotropic Gaussian noise. All computations use `f64`, and the
//! data are centred on their centroid and scaled to unit RMS spread before any moments are
//! formed, so coordinates far from the origin (~1000 mm) lose no precision.
//!
//! # Errors
//!
//! Every fit returns a [`FitError`] rather than panicking or returning NaN: too few points,
//! non-finite input, degenerate configurations (coincident, collinear or coplanar points, as
//! applicable) and failures of the iterative refinement to converge. Degeneracy of point
//! clouds is judged by eigenvalue ratios of the covariance matrix against
//! [`DEGENERACY_RATIO`].
//!
//! # Example
//!
//! ```
//! use glam::DVec3;
//! use fingertrack_fit::fit_circle_3d;
//!
//! // A fingertip marker swung through 60° about a joint at (900, 40, -20) mm.
//! let joint = DVec3::new(900.0, 40.0, -20.0);
//! let pts: Vec<DVec3> = (0..50)
//!     .map(|i| {
//!         let a = (i as f64 / 49.0 * 60.0).to_radians();
//!         joint + 85.0 * DVec3::new(a.cos(), 0.0, a.sin())
//!     })
//!     .collect();
//! let arc = fit_circle_3d(&pts)?;
//! assert!((arc.center - joint).length() < 1e-6);
//! assert!((arc.radius - 85.0).abs() < 1e-6);
//! assert!(arc.normal.y.abs() > 0.999_999);
//! assert!((arc.arc_deg - 60.0).abs() < 1e-6);
//! # Ok::<(), fingertrack_fit::FitError>(())
//! ```
#![warn(missing_docs)]

use glam::{DMat3, DQuat, DVec3};

mod circle;
mod dense;
mod linalg;
mod lm;
mod uncertainty;
mod plane;
mod robust;
mod rigid;
mod sphere;
mod splitmix;

#[cfg(test)]
mod dense_tests;
#[cfg(test)]
mod lm_tests;
#[cfg(test)]
mod tests;

pub use dense::{PIVOT_TOLERANCE, invert, is_zero_pivot, invert_rows, median, normal_equations, solve};
pub use lm::{
    Convergence, Damping, LmOptions, LmProblem, LmResult, LmRules, LmRun, LmStop, MINIMIZE_RULES, StepSolve, levenberg_marquardt,
    levenberg_marquardt_on, minimize, minimize_bounded,
};
pub use uncertainty::{circle_centre_sd, plane_normal_sd, sphere_centre_sd};
pub use circle::{Circle2, Circle3, arc_coverage_deg, fit_circle_2d, fit_circle_3d};
pub use plane::{CommonPerpendicular, Plane, common_perpendicular, fit_plane};
pub use robust::{MAD_TO_SD, mad_outlier_tolerance, median_absolute_deviation, robust_sd};
pub use rigid::{RigidFit, fit_rigid};
pub use sphere::{Sphere, fit_concentric_spheres, fit_sphere};
pub use splitmix::{SplitMix64, splitmix64};

/// Threshold on covariance-eigenvalue ratios below which a point cloud counts as degenerate.
///
/// A set is *collinear* when the second-largest eigenvalue of its covariance is at most
/// `DEGENERACY_RATIO` times the largest, and *coplanar* when the smallest is. Eigenvalues are
/// variances, so `1e-10` means a spread ratio of `1e-5`: e.g. points spread over 100 mm that
/// leave a line by less than 1 µm are treated as collinear.
pub const DEGENERACY_RATIO: f64 = 1e-10;

/// Why a fit could not produce a result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FitError {
    /// Fewer points (or point pairs, or normals) than the fit needs.
    TooFewPoints {
        /// Minimum number required.
        needed: usize,
        /// Number supplied.
        got: usize,
    },
    /// The input contains NaN or infinite coordinates, or a computation overflowed.
    NonFinite,
    /// The configuration does not determine the fitted quantity; the message says why
    /// (e.g. "points are collinear").
    Degenerate(&'static str),
    /// The iterative geometric refinement did not converge within its iteration budget.
    NoConvergence,
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitError::TooFewPoints { needed, got } => {
                write!(f, "too few points: needed at least {needed}, got {got}")
            }
            FitError::NonFinite => write!(f, "input contains NaN or infinite values"),
            FitError::Degenerate(why) => write!(f, "degenerate input: {why}"),
            FitError::NoConvergence => write!(f, "geometric refinement did not converge"),
        }
    }
}

impl std::error::Error for FitError {}

/// Symmetric 3×3 eigen-decomposition by cyclic Jacobi rotations.
///
/// Returns the eigenvalues in ascending order and a matrix whose columns are the matching unit
/// eigenvectors (`vectors.col(k)` belongs to `values[k]`). The columns form a right-handed
/// orthonormal set (determinant +1). Only the symmetric part `(m + mᵀ)/2` of the input is used.
/// Accuracy: `‖A v − λ v‖` is at the level of rounding relative to `‖A‖`.
///
/// This function does not fail; if `m` contains NaN or infinities the output contains them
/// too (the iteration count is bounded, so it always returns).
pub fn symmetric_eigen3(m: DMat3) -> ([f64; 3], DMat3) {
    // glam matrices are column-major; for a symmetric matrix rows and columns agree, and the
    // symmetrisation inside `jacobi_eigen` makes the orientation irrelevant.
    let a = [
        m.x_axis.to_array(),
        m.y_axis.to_array(),
        m.z_axis.to_array(),
    ];
    let (values, vecs) = linalg::jacobi_eigen(a);
    let mut cols = vecs.map(DVec3::from_array);
    if cols[0].cross(cols[1]).dot(cols[2]) < 0.0 {
        cols[2] = -cols[2];
    }
    (values, DMat3::from_cols(cols[0], cols[1], cols[2]))
}

/// Symmetric 4×4 eigen-decomposition by cyclic Jacobi rotations; the matrix is given as rows
/// (`m[row][col]`).
///
/// Returns the eigenvalues in ascending order and the eigenvectors **as an array of vectors**:
/// `vectors[k]` is the unit eigenvector of `values[k]` (so `vectors[k][i]` is its `i`-th
/// component, i.e. the layout is `result[col][row]` of the eigenvector matrix). The vectors are
/// orthonormal; their signs are arbitrary. Only the symmetric part `(m + mᵀ)/2` is used.
///
/// This function does not fail; NaN or infinite input propagates to the output.
pub fn symmetric_eigen4(m: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    linalg::jacobi_eigen(m)
}

// ---------------------------------------------------------------------------------------------
// Shared helpers.

/// Checks that every point has finite coordinates.
fn check_finite<P: Copy>(points: &[P], finite: impl Fn(P) -> bool) -> Result<(), FitError> {
    if points.iter().all(|&p| finite(p)) {
        Ok(())
    } else {
        Err(FitError::NonFinite)
    }
}

/// Centroid and RMS distance from it (the scale used to normalise the data).
/// Errors: `Degenerate` when all points coincide, `NonFinite` on overflow.
fn centroid_scale3(points: &[DVec3]) -> Result<(DVec3, f64), FitError> {
    let n = points.len() as f64;
    let c = points.iter().copied().sum::<DVec3>() / n;
    let s2 = points
        .iter()
        .map(|p| (*p - c).length_squared())
        .sum::<f64>()
        / n;
    finite_scale(c.is_finite(), c.abs().max_element(), s2).map(|s| (c, s))
}

/// Validates the RMS spread `sqrt(s2)` of points whose centroid has largest absolute
/// coordinate `magnitude`.
fn finite_scale(centre_finite: bool, magnitude: f64, s2: f64) -> Result<f64, FitError> {
    if !centre_finite || !s2.is_finite() {
        return Err(FitError::NonFinite);
    }
    let s = s2.sqrt();
    // A spread this small relative to the coordinates is pure rounding noise.
    if not_above(s, 1e-12 * magnitude) || !(1.0 / s).is_finite() {
        return Err(FitError::Degenerate("all points coincide"));
    }
    Ok(s)
}

/// Eigenvalues (ascending) of the covariance of already-centred points.
fn covariance_eigenvalues3(points: &[[f64; 3]]) -> [f64; 3] {
    let mut c = [[0.0; 3]; 3];
    for p in points {
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] += p[i] * p[j];
            }
        }
    }
    linalg::jacobi_eigen(c).0
}

fn to3(p: DVec3) -> [f64; 3] {
    p.to_array()
}

/// Rotation matrix from a (not necessarily normalised) quaternion `(w, x, y, z)`.
fn quat_to_mat(q: [f64; 4]) -> DMat3 {
    DMat3::from_quat(DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize())
}

/// `true` unless `a > b`; in particular `true` when either is NaN. Used for NaN-safe
/// rejection tests ("reject unless clearly above the threshold").
fn not_above(a: f64, b: f64) -> bool {
    a.partial_cmp(&b) != Some(std::cmp::Ordering::Greater)
}

/// `true` unless `a <= b`; in particular `true` when either is NaN.
fn exceeds(a: f64, b: f64) -> bool {
    !matches!(
        a.partial_cmp(&b),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}
