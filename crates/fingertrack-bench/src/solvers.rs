//! Three solvers of one calibrated hand on identical inputs (labelled markers in hand
//! coordinates, the same calibrated bases and lengths): fingertrack's closed-form method, the `k`
//! crate's Jacobian solver and [`crate::fabrik`]. Each returns the joints the ground truth is
//! compared with: PIP, DIP, tip of a long finger; MCP, IP, tip of the thumb.

use crate::fabrik::Fabrik;
use crate::fixture::{HandFixture, HandFrame};
use fingertrack_core::coupling::Coupling;
use fingertrack_core::long_finger::{self, LongFingerAngles, LongFingerGeometry, LongFingerIkSeed};
use fingertrack_core::thumb::{self, ThumbAngles, ThumbGeometry, ThumbIkSeed};
use fingertrack_core::{Finger, MarkerSite};
use glam::{DMat3, DQuat, DVec3};
use k::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// A hand solver: one finger at a time, state carried between frames (warm starts, planes).
pub trait HandSolver {
    /// Short name for tables.
    fn name(&self) -> &'static str;
    /// PIP, DIP, tip of long finger `long_index` (0 index … 3 little) from its marker.
    fn long_finger(&mut self, long_index: usize, marker: DVec3) -> [DVec3; 3];
    /// MCP, IP, tip of the thumb from its tip and nail markers.
    fn thumb(&mut self, tip: DVec3, nail: DVec3) -> [DVec3; 3];
    /// Solves that did not converge or failed so far (the solver then returns its last pose).
    fn failures(&self) -> u64;

    /// All five fingers of a frame; joints by [`Finger::index`].
    fn hand(&mut self, frame: &HandFrame) -> [[DVec3; 3]; 5] {
        let mut out = [[DVec3::ZERO; 3]; 5];
        out[0] = self.thumb(frame.marker(MarkerSite::ThumbTip), frame.marker(MarkerSite::ThumbNail));
        for (li, finger) in Finger::LONG.iter().enumerate() {
            out[finger.index()] = self.long_finger(li, frame.marker(finger.tip_marker()));
        }
        out
    }
}

/// fingertrack's own inverse kinematics (core `long_finger::inverse`, `thumb::inverse`).
#[derive(Clone, Debug)]
pub struct Fingertrack {
    long: [LongFingerGeometry; 4],
    thumb: ThumbGeometry,
    coupling: Coupling,
    long_ik_seeds: [LongFingerIkSeed; 4],
    thumb_ik_seed: ThumbIkSeed,
    last_long: [[DVec3; 3]; 4],
    last_thumb: [DVec3; 3],
    failures: u64,
}

impl Fingertrack {
    pub fn new(fixture: &HandFixture) -> Self {
        Fingertrack {
            long: std::array::from_fn(|i| *fixture.long_geometry(i)),
            thumb: *fixture.thumb_geometry(),
            coupling: fixture.profile.coupling,
            long_ik_seeds: [LongFingerIkSeed::default(); 4],
            thumb_ik_seed: ThumbIkSeed::default(),
            last_long: [[DVec3::ZERO; 3]; 4],
            last_thumb: [DVec3::ZERO; 3],
            failures: 0,
        }
    }
}

impl Fingertrack {
    /// The same with the thumb's IP hinge twisted by `degrees` against its MCP hinge (the twisted
    /// thumb's inverse kinematics, for its cost beside the planar one's).
    pub fn with_thumb_twist(fixture: &HandFixture, degrees: f64) -> Self {
        let mut s = Fingertrack::new(fixture);
        s.thumb.ip_twist = degrees.to_radians();
        s
    }
}

impl HandSolver for Fingertrack {
    fn name(&self) -> &'static str {
        "fingertrack"
    }

    fn long_finger(&mut self, li: usize, marker: DVec3) -> [DVec3; 3] {
        match long_finger::inverse(&self.long[li], &self.coupling, marker, &mut self.long_ik_seeds[li]) {
            Ok(s) => self.last_long[li] = [s.pose.pip, s.pose.dip, s.pose.tip],
            Err(_) => self.failures += 1,
        }
        self.last_long[li]
    }

    fn thumb(&mut self, tip: DVec3, nail: DVec3) -> [DVec3; 3] {
        match thumb::inverse(&self.thumb, tip, nail, &mut self.thumb_ik_seed) {
            Ok(s) => self.last_thumb = [s.pose.mcp, s.pose.ip, s.pose.tip],
            Err(_) => self.failures += 1,
        }
        self.last_thumb
    }

    fn failures(&self) -> u64 {
        self.failures
    }
}

/// One `k` chain and where its tip lies on its last link.
struct KChain {
    chain: k::SerialChain<f64>,
    /// tip = last joint + (end − last joint) · tip_fraction (the end link runs to the marker).
    tip_fraction: f64,
}

/// The `k` crate's Jacobian solver (position-only target, damped pseudo-inverse of the 3×4
/// Jacobian, joint limits clamped), warm-started from the previous frame.
pub struct KJacobian {
    long: Vec<KChain>,
    thumb: KChain,
    solver: k::JacobianIkSolver<f64>,
    constraints: k::Constraints,
    failures: u64,
}

fn isometry(rotation: DMat3, translation: DVec3) -> Isometry3<f64> {
    let q = DQuat::from_mat3(&rotation);
    Isometry3::from_parts(
        Translation3::new(translation.x, translation.y, translation.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

fn revolute(name: &str, axis: k::nalgebra::Unit<Vector3<f64>>, along_x: f64, limits_deg: (f64, f64)) -> k::Node<f64> {
    k::NodeBuilder::new()
        .name(name)
        .translation(Translation3::new(along_x, 0.0, 0.0))
        .joint_type(k::JointType::Rotational { axis })
        .limits(Some(k::joint::Range::new(limits_deg.0.to_radians(), limits_deg.1.to_radians())))
        .into_node()
}

fn link(nodes: &[k::Node<f64>]) {
    for w in nodes.windows(2) {
        w[1].set_parent(&w[0]);
    }
}

fn vec3(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// Joint limits of the peers' long fingers (degrees): MCP abduction, MCP flexion, PIP, DIP.
pub const LONG_LIMITS_DEG: [(f64, f64); 4] = [(-35.0, 35.0), (-30.0, 90.0), (0.0, 110.0), (-10.0, 90.0)];
/// Joint limits of the `k` thumb (degrees): CMC out of plane, CMC in plane, MCP, IP.
pub const THUMB_LIMITS_DEG: [(f64, f64); 4] = [(-45.0, 45.0), (-45.0, 45.0), (-15.0, 70.0), (-25.0, 95.0)];

/// The thumb's reference frame for the peers: at the CMC, z the calibrated plane normal, x toward
/// the first frame's tip marker (in the plane).
fn thumb_base(g: &ThumbGeometry, first: &HandFrame) -> DMat3 {
    let n = g.plane_normal.normalize();
    let to_tip = first.marker(MarkerSite::ThumbTip) - g.cmc;
    let x = (to_tip - n * n.dot(to_tip)).normalize();
    DMat3::from_cols(x, n.cross(x), n)
}

impl KJacobian {
    /// Chains with the fixture's calibrated bases and lengths: a long finger is MCP abduction
    /// (about up), MCP flexion, PIP, DIP (about the finger's y), then a fixed link of
    /// distal + tip offset to the marker; the thumb is two CMC joints (out of / in the calibrated
    /// plane), MCP, IP, then a fixed link to the tip marker. Start pose: slightly bent.
    pub fn new(fixture: &HandFixture) -> Self {
        let mut long = Vec::new();
        for li in 0..4 {
            let g = fixture.long_geometry(li);
            let base = DMat3::from_cols(g.neutral, g.up.cross(g.neutral), g.up);
            let [l1, l2, l3] = g.lengths;
            let nodes = [
                k::NodeBuilder::new()
                    .name("mcp_abduction")
                    .origin(isometry(base, g.mcp))
                    .joint_type(k::JointType::Rotational { axis: Vector3::z_axis() })
                    .limits(Some(k::joint::Range::new(LONG_LIMITS_DEG[0].0.to_radians(), LONG_LIMITS_DEG[0].1.to_radians())))
                    .into_node(),
                revolute("mcp_flexion", Vector3::y_axis(), 0.0, LONG_LIMITS_DEG[1]),
                revolute("pip", Vector3::y_axis(), l1, LONG_LIMITS_DEG[2]),
                revolute("dip", Vector3::y_axis(), l2, LONG_LIMITS_DEG[3]),
                k::NodeBuilder::new().name("marker").translation(Translation3::new(l3 + g.tip_offset, 0.0, 0.0)).into_node(),
            ];
            link(&nodes);
            let chain = k::SerialChain::new_unchecked(k::Chain::from_root(nodes[0].clone()));
            chain.set_joint_positions_clamped(&[0.0, 0.3, 0.3, 0.2]);
            long.push(KChain { chain, tip_fraction: l3 / (l3 + g.tip_offset) });
        }
        let g = fixture.thumb_geometry();
        let [lmc, lpp, ld] = g.lengths;
        let minus_z = -Vector3::z_axis();
        let nodes = [
            k::NodeBuilder::new()
                .name("cmc_out_of_plane")
                .origin(isometry(thumb_base(g, &fixture.frames[0]), g.cmc))
                .joint_type(k::JointType::Rotational { axis: Vector3::y_axis() })
                .limits(Some(k::joint::Range::new(THUMB_LIMITS_DEG[0].0.to_radians(), THUMB_LIMITS_DEG[0].1.to_radians())))
                .into_node(),
            revolute("cmc_in_plane", minus_z, 0.0, THUMB_LIMITS_DEG[1]),
            revolute("mcp", minus_z, lmc, THUMB_LIMITS_DEG[2]),
            revolute("ip", minus_z, lpp, THUMB_LIMITS_DEG[3]),
            k::NodeBuilder::new().name("tip_marker").translation(Translation3::new(ld + g.tip_offset, 0.0, 0.0)).into_node(),
        ];
        link(&nodes);
        let chain = k::SerialChain::new_unchecked(k::Chain::from_root(nodes[0].clone()));
        chain.set_joint_positions_clamped(&[0.0, 0.0, 0.2, 0.2]);
        let thumb = KChain { chain, tip_fraction: ld / (ld + g.tip_offset) };
        let constraints = k::Constraints { rotation_x: false, rotation_y: false, rotation_z: false, ..Default::default() };
        KJacobian { long, thumb, solver: k::JacobianIkSolver::new(0.01, 0.01, 0.5, 100), constraints, failures: 0 }
    }

    fn solve(&mut self, which: Option<usize>, target: DVec3) -> [DVec3; 3] {
        let c = match which {
            Some(li) => &self.long[li],
            None => &self.thumb,
        };
        let goal = Isometry3::translation(target.x, target.y, target.z);
        if k::InverseKinematicsSolver::solve_with_constraints(&self.solver, &c.chain, &goal, &self.constraints).is_err() {
            self.failures += 1;
        }
        // Nodes: base joint, second base joint, middle joint, outer joint, end (marker).
        let t = c.chain.update_transforms();
        let (j1, j2, end) = (vec3(&t[2].translation.vector), vec3(&t[3].translation.vector), vec3(&t[4].translation.vector));
        [j1, j2, j2 + (end - j2) * c.tip_fraction]
    }
}

impl HandSolver for KJacobian {
    fn name(&self) -> &'static str {
        "k Jacobian"
    }

    fn long_finger(&mut self, li: usize, marker: DVec3) -> [DVec3; 3] {
        self.solve(Some(li), marker)
    }

    /// Only the tip marker: a single end effector's position is what the solver takes.
    fn thumb(&mut self, tip: DVec3, _nail: DVec3) -> [DVec3; 3] {
        self.solve(None, tip)
    }

    fn failures(&self) -> u64 {
        self.failures
    }
}

/// FABRIK on the calibrated chains, warm-started from the previous frame. Long fingers are
/// constrained to their bending plane (the plane through the MCP holding the up vector and the
/// marker, as in the paper); the thumb to the plane through the CMC and both markers. No joint
/// angle limits and no coupling: the remaining redundancy is resolved by the warm start.
#[derive(Clone, Debug)]
pub struct FabrikSolver {
    long: [Fabrik<3>; 4],
    long_geom: [LongFingerGeometry; 4],
    long_normal: [DVec3; 4],
    thumb: Fabrik<3>,
    thumb_geom: ThumbGeometry,
    thumb_normal: DVec3,
    failures: u64,
}

/// Tolerance (mm) and iteration cap of the FABRIK peer: 0.01 mm is far below marker noise, so the
/// peer is timed at an accuracy no user would notice; the cap bounds a pose that does not converge.
pub const FABRIK_TOLERANCE_MM: f64 = 0.01;
pub const FABRIK_MAX_ITERATIONS: u32 = 1000;

impl FabrikSolver {
    /// Chains in a slightly bent start pose (long fingers: MCP 17°, PIP 17°, DIP 11°; thumb MCP,
    /// IP 11°, pointing at the first frame's tip marker).
    pub fn new(fixture: &HandFixture) -> Self {
        let long_geom: [LongFingerGeometry; 4] = std::array::from_fn(|i| *fixture.long_geometry(i));
        let long = long_geom.map(|g| {
            let p = long_finger::forward(&g, &LongFingerAngles { mcp_flexion: 0.3, mcp_abduction: 0.0, pip: 0.3, dip: 0.2 });
            Fabrik::from_pose([p.mcp, p.pip, p.dip], p.marker, FABRIK_TOLERANCE_MM, FABRIK_MAX_ITERATIONS)
        });
        let thumb_geom = *fixture.thumb_geometry();
        let base = thumb_base(&thumb_geom, &fixture.frames[0]);
        let cfg = ThumbAngles { plane_normal: base.z_axis, metacarpal_direction: base.x_axis, mcp: 0.2, ip: 0.2 };
        let p = thumb::forward(&thumb_geom, &cfg);
        let thumb = Fabrik::from_pose([p.cmc, p.mcp, p.ip], p.tip_marker, FABRIK_TOLERANCE_MM, FABRIK_MAX_ITERATIONS);
        FabrikSolver {
            long,
            long_normal: long_geom.map(|g| g.up.cross(g.neutral)),
            long_geom,
            thumb,
            thumb_normal: base.z_axis,
            thumb_geom,
            failures: 0,
        }
    }
}

impl HandSolver for FabrikSolver {
    fn name(&self) -> &'static str {
        "FABRIK"
    }

    fn long_finger(&mut self, li: usize, marker: DVec3) -> [DVec3; 3] {
        let g = &self.long_geom[li];
        let n = g.up.cross(marker - g.mcp);
        if n.length() > 1e-6 {
            let n = n.normalize();
            self.long_normal[li] = if n.dot(self.long_normal[li]) < 0.0 { -n } else { n };
        }
        let c = &mut self.long[li];
        let report = c.solve(g.mcp, marker, Some(self.long_normal[li]));
        if report.residual > 1.0 && !report.unreachable {
            self.failures += 1;
        }
        let f = g.lengths[2] / (g.lengths[2] + g.tip_offset);
        [c.joints[1], c.joints[2], c.joints[2] + (c.end - c.joints[2]) * f]
    }

    fn thumb(&mut self, tip: DVec3, nail: DVec3) -> [DVec3; 3] {
        let g = &self.thumb_geom;
        let n = (tip - g.cmc).cross(nail - g.cmc);
        if n.length() > 1e-6 {
            let n = n.normalize();
            self.thumb_normal = if n.dot(self.thumb_normal) < 0.0 { -n } else { n };
        }
        let report = self.thumb.solve(g.cmc, tip, Some(self.thumb_normal));
        if report.residual > 1.0 && !report.unreachable {
            self.failures += 1;
        }
        let c = &self.thumb;
        let f = g.lengths[2] / (g.lengths[2] + g.tip_offset);
        [c.joints[1], c.joints[2], c.joints[2] + (c.end - c.joints[2]) * f]
    }

    fn failures(&self) -> u64 {
        self.failures
    }
}

/// Joint errors of a solver over a fixture (mm).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointErrors {
    /// RMS over PIP, DIP, tip of the four long fingers, all frames.
    pub long_rms: f64,
    pub long_max: f64,
    /// RMS over MCP, IP, tip of the thumb, all frames.
    pub thumb_rms: f64,
    pub thumb_max: f64,
    pub failures: u64,
}

/// Runs a solver over every frame of the fixture, in order, and compares with the truth.
pub fn joint_errors(solver: &mut dyn HandSolver, fixture: &HandFixture) -> JointErrors {
    let (mut long_sq, mut long_n, mut long_max) = (0.0, 0usize, 0.0f64);
    let (mut thumb_sq, mut thumb_n, mut thumb_max) = (0.0, 0usize, 0.0f64);
    let before = solver.failures();
    for frame in &fixture.frames {
        let got = solver.hand(frame);
        for finger in Finger::ALL {
            let i = finger.index();
            for (g, t) in got[i].iter().zip(&frame.truth[i][1..]) {
                let e = (*g - *t).length();
                if finger == Finger::Thumb {
                    thumb_sq += e * e;
                    thumb_n += 1;
                    thumb_max = thumb_max.max(e);
                } else {
                    long_sq += e * e;
                    long_n += 1;
                    long_max = long_max.max(e);
                }
            }
        }
    }
    JointErrors {
        long_rms: (long_sq / long_n.max(1) as f64).sqrt(),
        long_max,
        thumb_rms: (thumb_sq / thumb_n.max(1) as f64).sqrt(),
        thumb_max,
        failures: solver.failures() - before,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_sim::Scenario;

    fn fixture() -> HandFixture {
        HandFixture::from_scenario(&Scenario { seed: 3, tracking_s: 2.0, ..Scenario::default() }.passive().noiseless())
    }

    /// Every solver's chain has the calibrated segment lengths, and a converged peer puts the
    /// marker implied by its outer phalanx on the measured marker.
    #[test]
    fn solvers_keep_the_calibrated_chain_and_reach_the_markers() {
        let fx = fixture();
        let mut solvers: Vec<Box<dyn HandSolver>> = vec![Box::new(Fingertrack::new(&fx)), Box::new(KJacobian::new(&fx)), Box::new(FabrikSolver::new(&fx))];
        for s in &mut solvers {
            for frame in fx.frames.iter().step_by(10) {
                let got = s.hand(frame);
                for (li, finger) in Finger::LONG.iter().enumerate() {
                    let g = fx.long_geometry(li);
                    let [pip, dip, tip] = got[finger.index()];
                    let [l1, l2, l3] = g.lengths;
                    assert!(((pip - g.mcp).length() - l1).abs() < 1e-6, "{} {finger}: proximal", s.name());
                    assert!(((dip - pip).length() - l2).abs() < 1e-6, "{} {finger}: middle", s.name());
                    assert!(((tip - dip).length() - l3).abs() < 1e-6, "{} {finger}: distal", s.name());
                    let implied = dip + (tip - dip) * ((l3 + g.tip_offset) / l3);
                    let marker = frame.marker(finger.tip_marker());
                    // 0.1 mm: fingertrack's bending plane is blended with the last one when the
                    // marker is within 15 mm of the up axis (stability over exactness there).
                    assert!((implied - marker).length() < 0.1, "{} {finger}: marker missed by {}", s.name(), (implied - marker).length());
                }
                let g = fx.thumb_geometry();
                let [mcp, ip, tip] = got[0];
                assert!(((mcp - g.cmc).length() - g.lengths[0]).abs() < 1e-6, "{} thumb metacarpal", s.name());
                assert!(((ip - mcp).length() - g.lengths[1]).abs() < 1e-6, "{} thumb proximal", s.name());
                assert!(((tip - ip).length() - g.lengths[2]).abs() < 1e-6, "{} thumb distal", s.name());
            }
        }
    }

    /// On a noiseless model-conforming hand fingertrack's joints are within the calibration's
    /// error (README: MCPs within 0.4 mm): well under 1.5 mm RMS.
    #[test]
    fn fingertrack_is_accurate_on_a_model_conforming_hand() {
        let fx = fixture();
        let e = joint_errors(&mut Fingertrack::new(&fx), &fx);
        assert!(e.long_rms < 1.5 && e.thumb_rms < 1.5, "{e:?}");
        assert_eq!(e.failures, 0);
    }
}
