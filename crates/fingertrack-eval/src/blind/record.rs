//! A [`Session`] as DTrack frames: the hand target's `6d` body and the lit markers' `3d` points,
//! with the device file's time slots, marker and target noise, shuffled lines and a new marker id
//! for every report, as a DTrack system delivers them.

use super::session::{Pose, Session};
use fingertrack_core::{MarkerSite, RigidTransform};
use fingertrack_dtrack::{Body, Frame, Marker};
use fingertrack_sim::{Rng, Scenario};
use glam::{DMat3, DVec3};

/// How the session is recorded: the scenario's rate, schedule and noise (its hand and motion
/// settings are not used).
pub struct Recording {
    pub frames: Vec<Frame>,
    /// Per frame, the session time (s).
    pub times: Vec<f64>,
    /// Frames of the required motion alone: the sprawl, the circling and the moment after it.
    pub required_frames: usize,
}

/// Every marker's room position in a pose.
pub fn markers_in_room(session: &Session, pose: &Pose) -> Vec<(MarkerSite, DVec3)> {
    let hand = &session.hand;
    let mut out = Vec::with_capacity(6);
    for (k, (finger, _)) in hand.long_fingers.iter().enumerate() {
        let p = hand.long_pose_as_given(k, &pose.long[k]);
        out.push((finger.tip_marker(), pose.hand.transform_point(p.marker)));
    }
    if let Some(cfg) = session.thumb_configuration(&pose.thumb)
        && let Some(t) = hand.thumb_pose(&cfg)
    {
        out.push((MarkerSite::ThumbTip, pose.hand.transform_point(t.tip_marker)));
        out.push((MarkerSite::ThumbNail, pose.hand.transform_point(t.nail_marker)));
    }
    out
}

/// Records a session at the scenario's rate with its slots and noise; `rng` draws the noise,
/// the line order and nothing else.
pub fn record(session: &Session, s: &Scenario, rng: &mut Rng) -> Recording {
    let n = (session.total_s() * s.rate_hz).floor() as usize;
    let mut frames = Vec::with_capacity(n);
    let mut times = Vec::with_capacity(n);
    let mut id = 1u32;
    let required_end = session.required_end_s + 0.5;
    let mut required_frames = 0;
    for i in 0..n {
        let t = i as f64 / s.rate_hz;
        let number = s.first_frame + i as u64;
        let pose = session.pose(t);
        let target = pose.hand.compose(&session.hand.mounting.inverse());
        let noisy = RigidTransform::new(
            target.rotation * small_rotation(rng, s.target_noise_deg.to_radians()),
            target.translation + rng.gauss_vec(s.target_noise_mm),
        );
        let r = noisy.rotation;
        let body = Body {
            id: session.hand.target_id,
            quality: 1.0,
            position: noisy.translation.to_array(),
            rotation: [r.x_axis.x, r.x_axis.y, r.x_axis.z, r.y_axis.x, r.y_axis.y, r.y_axis.z, r.z_axis.x, r.z_axis.y, r.z_axis.z],
        };
        let lit = s.lit_markers(number);
        let mut markers: Vec<Marker> = markers_in_room(session, &pose)
            .into_iter()
            .filter(|(m, _)| lit.contains(m))
            .map(|(_, p)| {
                let q = p + rng.gauss_vec(s.marker_noise_mm);
                id += 1;
                Marker { id: id - 1, quality: 1.0, position: q.to_array() }
            })
            .collect();
        rng.shuffle(&mut markers);
        frames.push(Frame { number, ts: Some(36000.0 + t), ts2: None, bodies_calibrated: Some(1), bodies: vec![body], markers });
        times.push(t);
        if t <= required_end {
            required_frames = i + 1;
        }
    }
    Recording { frames, times, required_frames }
}

fn small_rotation(rng: &mut Rng, rms: f64) -> DMat3 {
    let v = rng.gauss_vec(rms / 3f64.sqrt());
    if v.length() == 0.0 { DMat3::IDENTITY } else { DMat3::from_axis_angle(v.normalize(), v.length()) }
}
