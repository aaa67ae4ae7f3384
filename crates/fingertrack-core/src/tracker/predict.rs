//! Where an unmeasured marker stands: its motion model, its arc about the thumb's base, and the synergy of the other fingers.

use super::model::{HandModel, HandState, MarkerMemory};
use super::settings::{ACQUIRE_UPDATES, PREDICTION_MSE_RATE, SYNERGY_FROM_S, SYNERGY_FULL_S, TrackerSettings};
use crate::anatomy::{Finger, MarkerSite};
use crate::long_finger;
use crate::motion::{MarkerTrack, MotionSettings};
use glam::{DQuat, DVec3};

/// first in ring order.
#[derive(Clone, Copy, Debug)]
pub(super) struct AngleHistory {
    entries: [(f64, [f64; 4]); 32],
    len: usize,
    head: usize,
}

impl Default for AngleHistory {
    fn default() -> Self {
        AngleHistory { entries: [(0.0, [0.0; 4]); 32], len: 0, head: 0 }
    }
}

impl AngleHistory {
    fn get(&self, k: usize) -> (f64, [f64; 4]) {
        self.entries[(self.head + k) % self.entries.len()]
    }

    pub(super) fn push(&mut self, time: f64, angles: [f64; 4]) {
        if self.len > 0 && time <= self.get(self.len - 1).0 {
            // Time ran backward (a reset): start over.
            self.len = 0;
            self.head = 0;
        }
        let n = self.entries.len();
        if self.len < n {
            self.entries[(self.head + self.len) % n] = (time, angles);
            self.len += 1;
        } else {
            self.entries[self.head] = (time, angles);
            self.head = (self.head + 1) % n;
        }
    }

    fn latest(&self) -> Option<(f64, [f64; 4])> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// The angles at `time`, interpolated between the measurements around it (None outside them).
    fn at(&self, time: f64) -> Option<[f64; 4]> {
        for k in (0..self.len).rev() {
            let (t1, a1) = self.get(k);
            if t1 == time {
                return Some(a1);
            }
            if t1 < time {
                let (t2, a2) = (k + 1 < self.len).then(|| self.get(k + 1))?;
                let w = (time - t1) / (t2 - t1);
                return Some(std::array::from_fn(|i| a1[i] + w * (a2[i] - a1[i])));
            }
        }
        None
    }
}

/// A long finger's marker reappeared at `z` after a gap: how far off were the motion model's
/// and the synergy's predictions of it?
pub(super) fn score_predictors(m: &HandModel, h: &mut HandState, marker: MarkerSite, z: DVec3, now: f64, settings: &TrackerSettings) {
    let Some(li) = marker.finger().long_index() else { return };
    let mem = &h.markers[marker.index()];
    if !mem.track.active || now - mem.track.time <= SYNERGY_FROM_S {
        return;
    }
    let Some(k) = m.long_index[li] else { return };
    let geom = m.profile.long_fingers[k].geometry;
    let Some(synergy) = synergy_marker(h, li, &geom, mem.track.time) else { return };
    let motion = predict_marker(&mem.track, now, &settings.motion, marker_pivot(m, marker)).0;
    for (mse, e) in h.prediction_mse.iter_mut().zip([(motion - z).length_squared(), (synergy - z).length_squared()]) {
        *mse += PREDICTION_MSE_RATE * (e - *mse);
    }
}

/// Where a long finger's marker stands this frame ([`marker_estimate_by`], predicted straight).
pub(super) fn marker_estimate(mem: &mut MarkerMemory, pivot: Option<(DVec3, f64)>, now: f64, settings: &TrackerSettings) -> Option<(DVec3, f64)> {
    marker_estimate_by(mem, pivot, now, settings)
}

/// The thumb's base (hand coordinates) for a thumb marker, about which its prediction swings.
pub(super) fn thumb_pivot(model: &HandModel, m: MarkerSite) -> Option<(DVec3, f64)> {
    let g = &model.profile.thumb.as_ref()?.geometry;
    let reach = match m {
        MarkerSite::ThumbTip => g.straight_distance(),
        MarkerSite::ThumbNail => (g.lengths[0] + g.lengths[1] + g.nail[0]).hypot(g.nail[1]),
        _ => return None,
    };
    Some((g.cmc, reach))
}

/// The pivot a marker's prediction swings about and its reach: the thumb's markers about the
/// CMC ([`thumb_pivot`]), a long finger's about its MCP with the straight finger's marker
/// distance (a flexing finger's tip moves on a curve about the MCP; a straight extrapolation runs
/// off it along the tangent).
pub(super) fn marker_pivot(model: &HandModel, m: MarkerSite) -> Option<(DVec3, f64)> {
    match m.finger().long_index() {
        Some(li) => {
            let g = &model.profile.long_fingers[model.long_index[li]?].geometry;
            Some((g.mcp, g.straight_distance()))
        }
        None => thumb_pivot(model, m),
    }
}

/// A marker track's prediction at `now` and its variance: on its arc about `pivot` when given
/// ([`MarkerTrack::predict_about`]), else straight.
pub(super) fn predict_marker(track: &MarkerTrack, now: f64, motion: &MotionSettings, pivot: Option<(DVec3, f64)>) -> (DVec3, f64) {
    match pivot {
        Some((c, reach)) => track.predict_about(now, motion, c, reach),
        None => track.predict(now, motion),
    }
}

/// Where a marker stands this frame: its position for the inverse kinematics and its age (s since
/// measured; 0 when measured now), or None when lost; a thumb marker is predicted on its arc about
/// `pivot` (the CMC, with the marker's reach).
pub(super) fn marker_estimate_by(mem: &mut MarkerMemory, pivot: Option<(DVec3, f64)>, now: f64, settings: &TrackerSettings) -> Option<(DVec3, f64)> {
    if mem.updates < ACQUIRE_UPDATES {
        // A track's first point may be a reflection: a finger is (re-)acquired on the second.
        mem.smoother.reset();
        return None;
    }
    let (p, age) = match mem.seen {
        Some(z) => (z, 0.0),
        None if mem.track.active && now - mem.track.time <= settings.lost_after_s => {
            let p = if settings.hold_last { mem.last_seen } else { predict_marker(&mem.track, now, &settings.motion, pivot).0 };
            (p, now - mem.track.time)
        }
        None => {
            mem.smoother.reset();
            return None;
        }
    };
    let p = match &settings.smoothing {
        Some(s) => mem.smoother.filter(p, now, s),
        None => p,
    };
    Some((p, age))
}

/// Where a long finger's marker would be if it had bent, since its last measurement at `since`,
/// as much as the hand's other long fingers bent meanwhile (mean change of their MCP flexion, PIP
/// and DIP; its own abduction kept). None when no other finger was measured since.
fn synergy_marker(h: &HandState, li: usize, geom: &long_finger::LongFingerGeometry, since: f64) -> Option<DVec3> {
    let (t0, own) = h.angle_history[li].latest()?;
    if (t0 - since).abs() > 1e-9 {
        return None;
    }
    let mut change = [0.0; 4];
    let mut n = 0.0;
    for (k, other) in h.angle_history.iter().enumerate() {
        if k == li {
            continue;
        }
        if let (Some(before), Some((t, now))) = (other.at(since), other.latest())
            && t > since
        {
            for i in [0, 2, 3] {
                change[i] += now[i] - before[i];
            }
            n += 1.0;
        }
    }
    if n == 0.0 {
        return None;
    }
    let angles = long_finger::LongFingerAngles {
        mcp_flexion: own[0] + change[0] / n,
        mcp_abduction: own[1],
        pip: (own[2] + change[2] / n).max(0.0),
        dip: (own[3] + change[3] / n).max(0.0),
    };
    Some(long_finger::forward(geom, &angles).marker)
}

/// A long finger's marker predicted at `now` from its motion model's prediction `motion`, blended
/// with the synergy's ([`synergy_marker`]): ramped in with the age of the marker's last
/// measurement (from [`SYNERGY_FROM_S`], fully at [`SYNERGY_FULL_S`]) and weighted by how well each
/// predicted this hand so far. Also the squared distance (mm²) between the two predictions. None
/// when the marker is too recent or no other finger was measured since.
pub(super) fn synergy_blend(m: &HandModel, h: &HandState, li: usize, motion: DVec3, now: f64) -> Option<(DVec3, f64)> {
    let since = h.markers[Finger::LONG[li].tip_marker().index()].track.time;
    let age = now - since;
    if age <= SYNERGY_FROM_S {
        return None;
    }
    let geom = &m.profile.long_fingers[m.long_index[li]?].geometry;
    let synergy = synergy_marker(h, li, geom, since)?;
    let ramp = ((age - SYNERGY_FROM_S) / (SYNERGY_FULL_S - SYNERGY_FROM_S)).clamp(0.0, 1.0);
    let [motion_mse, synergy_mse] = h.prediction_mse;
    Some((motion.lerp(synergy, ramp * motion_mse / (motion_mse + synergy_mse)), (synergy - motion).length_squared()))
}


/// The part of a thumb marker's innovation that its partner, predicted over `stale_age` (s), has
/// missed too, as a rotation about the thumb's base `cmc`: the rotation taking the marker's
/// prediction for this frame to its measurement, scaled down by (stale_age / horizon)² (an
/// unknown acceleration's error grows with the square of the horizon: the partner measured one
/// frame ago takes almost none of an innovation gathered over six). None when the marker was
/// not measured with a live track, or either point is at the base.
pub(super) fn thumb_swing(m: &MarkerMemory, cmc: DVec3, stale_age: f64) -> Option<DQuat> {
    let ((before, horizon), z) = m.prior.zip(m.seen)?;
    let q = DQuat::from_rotation_arc((before - cmc).try_normalize()?, (z - cmc).try_normalize()?);
    let w = (stale_age / horizon).clamp(0.0, 1.0);
    Some(DQuat::IDENTITY.slerp(q, w * w))
}
