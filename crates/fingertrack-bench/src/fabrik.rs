//! FABRIK (Forward And Backward Reaching Inverse Kinematics), written here from the algorithm's
//! description: a chain of joints p0 … pn with fixed segment lengths; the backward pass puts the
//! end on the target and walks to the base, placing each joint on the line to its successor at the
//! segment length; the forward pass pins the base and walks back out. Repeat until the end is within
//! a tolerance of the target. An unreachable target straightens the chain toward it.
//!
//! Every step is an affine combination of two joints, so a chain that starts in a plane holding
//! the base and the target stays in it: [`Fabrik::solve`] projects the start pose into the plane
//! it is given and the solution is planar with no further work.

use glam::DVec3;

/// A chain of `N` segments (`N + 1` joints) and its current pose (the warm start of the next solve).
#[derive(Clone, Debug, PartialEq)]
pub struct Fabrik<const N: usize> {
    pub lengths: [f64; N],
    /// Joints p0 (base) … pN (end effector).
    pub joints: [DVec3; N],
    pub end: DVec3,
    /// Stop when the end is this close to the target (mm).
    pub tolerance: f64,
    pub max_iterations: u32,
}

/// What a solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FabrikReport {
    pub iterations: u32,
    /// Final distance of the end effector from the target (mm).
    pub residual: f64,
    /// The target was beyond the chain's reach: the chain was straightened toward it.
    pub unreachable: bool,
}

impl<const N: usize> Fabrik<N> {
    /// A chain in a given pose: `joints[0]` is the base, `end` the end effector. The segment
    /// lengths are the distances of that pose.
    pub fn from_pose(joints: [DVec3; N], end: DVec3, tolerance: f64, max_iterations: u32) -> Self {
        let mut lengths = [0.0; N];
        for i in 0..N {
            let next = if i + 1 < N { joints[i + 1] } else { end };
            lengths[i] = (next - joints[i]).length();
        }
        Fabrik { lengths, joints, end, tolerance, max_iterations }
    }

    fn point(&self, i: usize) -> DVec3 {
        if i < N { self.joints[i] } else { self.end }
    }

    fn set_point(&mut self, i: usize, p: DVec3) {
        if i < N {
            self.joints[i] = p;
        } else {
            self.end = p;
        }
    }

    /// Moves the end effector to `target` with the base fixed at `base`. With `plane_normal`
    /// (unit), the current pose is first projected into the plane through `base` with that normal
    /// (the target should lie in it). A (nearly) collinear start pose cannot bend in FABRIK; it is
    /// the caller's job to start from a bent pose.
    pub fn solve(&mut self, base: DVec3, target: DVec3, plane_normal: Option<DVec3>) -> FabrikReport {
        if let Some(n) = plane_normal {
            for i in 0..=N {
                let p = self.point(i);
                self.set_point(i, p - n * (p - base).dot(n));
            }
        }
        self.joints[0] = base;
        let reach: f64 = self.lengths.iter().sum();
        let to_target = target - base;
        if to_target.length() >= reach {
            let dir = to_target.normalize_or_zero();
            let mut p = base;
            for i in 0..N {
                p += dir * self.lengths[i];
                self.set_point(i + 1, p);
            }
            return FabrikReport { iterations: 0, residual: (self.end - target).length(), unreachable: true };
        }
        let mut iterations = 0;
        let mut residual = (self.end - target).length();
        while residual > self.tolerance && iterations < self.max_iterations {
            // Backward: end on the target, walk to the base.
            self.set_point(N, target);
            for i in (0..N).rev() {
                let next = self.point(i + 1);
                let p = self.point(i);
                let dir = (p - next).normalize_or_zero();
                self.set_point(i, next + dir * self.lengths[i]);
            }
            // Forward: base back in place, walk out.
            self.set_point(0, base);
            for i in 0..N {
                let p = self.point(i);
                let next = self.point(i + 1);
                let dir = (next - p).normalize_or_zero();
                self.set_point(i + 1, p + dir * self.lengths[i]);
            }
            residual = (self.end - target).length();
            iterations += 1;
        }
        FabrikReport { iterations, residual, unreachable: false }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> Fabrik<3> {
        // A bent planar chain in the x-z plane: segments 40, 25, 21 mm.
        let p0 = DVec3::ZERO;
        let p1 = DVec3::new(40.0, 0.0, 0.0);
        let p2 = p1 + DVec3::new(25.0 * 0.3f64.cos(), 0.0, -25.0 * 0.3f64.sin());
        let end = p2 + DVec3::new(21.0 * 0.6f64.cos(), 0.0, -21.0 * 0.6f64.sin());
        Fabrik::from_pose([p0, p1, p2], end, 1e-6, 100)
    }

    fn segment_lengths(c: &Fabrik<3>) -> [f64; 3] {
        [(c.joints[1] - c.joints[0]).length(), (c.joints[2] - c.joints[1]).length(), (c.end - c.joints[2]).length()]
    }

    #[test]
    fn reaches_a_reachable_target_and_keeps_the_lengths() {
        let mut c = chain();
        for (got, want) in c.lengths.into_iter().zip([40.0, 25.0, 21.0]) {
            assert!((got - want).abs() < 1e-12);
        }
        let target = DVec3::new(55.0, 0.0, -40.0);
        let r = c.solve(DVec3::ZERO, target, Some(DVec3::Y));
        assert!(!r.unreachable && r.residual <= 1e-6, "{r:?}");
        assert!((c.end - target).length() <= 1e-6);
        for (got, want) in segment_lengths(&c).into_iter().zip([40.0, 25.0, 21.0]) {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
        // Planar: every joint stays in y = 0.
        assert!(c.joints.iter().chain([&c.end]).all(|p| p.y.abs() < 1e-12));
    }

    #[test]
    fn an_unreachable_target_straightens_the_chain_toward_it() {
        let mut c = chain();
        let target = DVec3::new(0.0, 0.0, 200.0);
        let r = c.solve(DVec3::ZERO, target, None);
        assert!(r.unreachable);
        assert!((c.end - DVec3::new(0.0, 0.0, 86.0)).length() < 1e-12);
        assert!((r.residual - 114.0).abs() < 1e-9);
        assert!((c.joints[2] - DVec3::new(0.0, 0.0, 65.0)).length() < 1e-12);
    }

    #[test]
    fn the_plane_projection_moves_an_out_of_plane_pose_into_the_plane() {
        let mut c = chain();
        // Solve in the plane x = z (normal (1, 0, -1)/√2) with a target in it.
        let n = DVec3::new(1.0, 0.0, -1.0).normalize();
        let target = DVec3::new(30.0, 40.0, 30.0);
        let r = c.solve(DVec3::ZERO, target, Some(n));
        assert!(r.residual <= 1e-6, "{r:?}");
        assert!(c.joints.iter().chain([&c.end]).all(|p| p.dot(n).abs() < 1e-9));
    }
}
