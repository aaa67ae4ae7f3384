//! From a mocap stream's bodies and markers to the DTrack frame the tracker reads.
//!
//! - Each hand of the device gets one `6d` body, with the hand's `target` id: the stream's rigid
//!   body with the hand's `rigid_body` name, or, without a name, the body whose index (QTM: order
//!   in the 6D parameters, from 0) or streaming id (NatNet) equals `target`.
//! - Unlabelled markers become `3d` points as they come; labelled markers become `3d` points
//!   only when a hand's `labelled_markers` names them (the tracker still identifies every point
//!   itself).
//! - Positions are scaled to mm (`unit_mm`: NatNet sends metres, QTM mm) and, for a y-up room,
//!   turned to z-up (x kept, y-up becomes z, z becomes −y); rotations get the same change of
//!   axes. Then every value is rounded to the resolution of DTrack's ASCII stream (1 µm for
//!   positions, 1e-6 for rotation elements), so that a live stream and its `--record`ing give the
//!   tracker the very same numbers.

use fingertrack_dtrack::{Body, Frame, Marker};

/// The room's up axis as the stream sends it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum UpAxis {
    /// Kept as sent (z-up rooms, or whatever the system sends).
    #[default]
    AsSent,
    /// The stream is y-up; frames are turned to z-up.
    YToZ,
}

/// One hand of the device, as the stream must provide it.
#[derive(Clone, Debug, PartialEq)]
pub struct HandBinding {
    /// The `6d` body id the tracker expects (the device's `target`).
    pub target: u32,
    /// The hand's rigid body by its name in the mocap system; `None`: by index/id = `target`.
    pub rigid_body: Option<String>,
    /// Labelled markers (by their name in the mocap system) that become `3d` points.
    pub labelled: Vec<String>,
}

/// What to take from a stream and how to convert it.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamMapping {
    /// The hands.
    pub hands: Vec<HandBinding>,
    /// The room's up axis as sent.
    pub up: UpAxis,
    /// One length unit of the stream in mm.
    pub unit_mm: f64,
}

/// Rounds a position (mm) to 1 µm, as DTrack's ASCII stream carries it (`-0` becomes `0`).
pub fn round_mm(v: f64) -> f64 {
    (v * 1e3).round() / 1e3 + 0.0
}

/// Rounds a rotation element to 1e-6, as DTrack's ASCII stream carries it.
pub fn round_rot(v: f64) -> f64 {
    (v * 1e6).round() / 1e6 + 0.0
}

impl StreamMapping {
    /// A stream position in room mm (scaled, axes changed, rounded).
    pub fn position(&self, p: [f64; 3]) -> [f64; 3] {
        let s = self.unit_mm;
        let [x, y, z] = [p[0] * s, p[1] * s, p[2] * s];
        let q = match self.up {
            UpAxis::AsSent => [x, y, z],
            UpAxis::YToZ => [x, -z, y],
        };
        q.map(round_mm)
    }

    /// A body → room rotation, 9 elements column by column, in the converted room (rounded).
    pub fn rotation(&self, r: [f64; 9]) -> [f64; 9] {
        let mut out = r;
        if self.up == UpAxis::YToZ {
            // Room change A = (x, y, z) → (x, −z, y) applied to each column.
            for c in 0..3 {
                let (x, y, z) = (r[3 * c], r[3 * c + 1], r[3 * c + 2]);
                out[3 * c] = x;
                out[3 * c + 1] = -z;
                out[3 * c + 2] = y;
            }
        }
        out.map(round_rot)
    }

    /// The hand bound to a stream body with this name and index/id, if any: its target id.
    pub fn target_of(&self, name: Option<&str>, index_or_id: u32) -> Option<u32> {
        self.hands.iter().find_map(|h| match &h.rigid_body {
            Some(n) => (Some(n.as_str()) == name).then_some(h.target),
            None => (index_or_id == h.target).then_some(h.target),
        })
    }

    /// True when some hand takes the labelled marker of that name.
    pub fn takes_label(&self, label: &str) -> bool {
        self.hands.iter().any(|h| h.labelled.iter().any(|l| l == label))
    }

    /// True when some hand takes the labelled marker `label` of the marker set `set`, named as
    /// `label` or `set:label`.
    pub fn takes_label_in(&self, set: &str, label: &str) -> bool {
        self.hands.iter().flat_map(|h| &h.labelled).any(|l| {
            l == label || l.strip_prefix(set).and_then(|r| r.strip_prefix(':')) == Some(label)
        })
    }

    /// The rigid-body names the hands ask for that are not among `available` (for a message).
    pub fn missing_bodies(&self, available: &[String]) -> Vec<String> {
        self.hands.iter().filter_map(|h| h.rigid_body.as_ref()).filter(|n| !available.contains(n)).cloned().collect()
    }

    /// The labelled-marker names the hands ask for that are not among `available`.
    pub fn missing_labels(&self, available: &[String]) -> Vec<String> {
        self.hands.iter().flat_map(|h| h.labelled.iter()).filter(|n| !available.contains(n)).cloned().collect()
    }

    /// Adds a tracked body (stream units, rotation column by column) as the `6d` body `target`.
    pub fn push_body(&self, frame: &mut Frame, target: u32, position: [f64; 3], rotation: [f64; 9]) {
        frame.bodies.push(Body { id: target, quality: 1.0, position: self.position(position), rotation: self.rotation(rotation) });
    }

    /// Adds a marker (stream units) as a `3d` point.
    pub fn push_marker(&self, frame: &mut Frame, id: u32, position: [f64; 3]) {
        frame.markers.push(Marker { id, quality: 1.0, position: self.position(position) });
    }
}

/// The rotation matrix (column by column) of a unit quaternion `(x, y, z, w)`; the quaternion is
/// normalised first. `None` when it is zero or not finite.
pub fn quaternion_to_rotation(q: [f64; 4]) -> Option<[f64; 9]> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(n.is_finite() && n > 1e-9) {
        return None;
    }
    let [x, y, z, w] = q.map(|v| v / n);
    // Columns of the rotation matrix of (w, x, y, z).
    Some([
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y + w * z),
        2.0 * (x * z - w * y),
        2.0 * (x * y - w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z + w * x),
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        1.0 - 2.0 * (x * x + y * y),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapping(up: UpAxis, unit_mm: f64) -> StreamMapping {
        StreamMapping { hands: vec![HandBinding { target: 3, rigid_body: Some("hand".into()), labelled: vec!["tip".into()] }], up, unit_mm }
    }

    #[test]
    fn metres_y_up_become_mm_z_up() {
        let m = mapping(UpAxis::YToZ, 1000.0);
        // 1 m along y-up's up axis is 1000 mm along z; 2 m toward the viewer (+z) is −2000 mm y.
        assert_eq!(m.position([0.5, 1.0, 2.0]), [500.0, -2000.0, 1000.0]);
        // A body turned 90° about the up axis: y-up's rotation about +y maps x → −z.
        let about_y = [0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0];
        // In z-up that is a rotation about +z mapping x → +y: columns (0 1 0), (−1 0 0), (0 0 1)
        // after the room change of each column.
        assert_eq!(m.rotation(about_y), [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn values_get_dtracks_resolution() {
        let m = mapping(UpAxis::AsSent, 1.0);
        assert_eq!(m.position([1.00049, -0.0004, 123.4565001]), [1.0, 0.0, 123.457]);
        assert!(m.position([-0.0004, 0.0, 0.0])[0].is_sign_positive());
    }

    #[test]
    fn bodies_bind_by_name_or_index() {
        let m = mapping(UpAxis::AsSent, 1.0);
        assert_eq!(m.target_of(Some("hand"), 0), Some(3));
        assert_eq!(m.target_of(Some("other"), 3), None);
        let by_index = StreamMapping { hands: vec![HandBinding { target: 1, rigid_body: None, labelled: vec![] }], ..m.clone() };
        assert_eq!(by_index.target_of(Some("x"), 1), Some(1));
        assert_eq!(by_index.target_of(None, 0), None);
        assert!(m.takes_label("tip") && !m.takes_label("elbow"));
        let set = StreamMapping { hands: vec![HandBinding { target: 1, rigid_body: None, labelled: vec!["Hand:tip".into()] }], ..m.clone() };
        assert!(set.takes_label_in("Hand", "tip") && !set.takes_label_in("Other", "tip") && m.takes_label_in("Any", "tip"));
        assert_eq!(m.missing_bodies(&["x".into()]), vec!["hand".to_string()]);
    }

    #[test]
    fn quaternions_give_rotation_columns() {
        // 90° about z: (0, 0, sin 45°, cos 45°) maps x → y.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let r = quaternion_to_rotation([0.0, 0.0, s, s]).unwrap();
        let want = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        for (a, b) in r.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{r:?}");
        }
        assert_eq!(quaternion_to_rotation([0.0; 4]), None);
        assert_eq!(quaternion_to_rotation([f64::NAN, 0.0, 0.0, 1.0]), None);
    }
}
