//! The slot phase lock: which time slot each frame lights, learnt from the data when the device's phase is wrong.

use super::TrackerState;
use super::identify::prior_cost;
use super::model::TrackerModel;
use super::settings::PRIOR_GATE;
use crate::device::HandDevice;

/// Learns the slot phase from the data.
#[derive(Clone, Debug, Default)]
pub(super) struct PhaseLock {
    /// Added to the device's `slot_phase`.
    pub(super) offset: u64,
    /// Running mean cost per candidate offset (relative to the current phase).
    scores: Vec<f64>,
    frames: u64,
}

impl PhaseLock {
    pub(super) fn new(device: &HandDevice) -> PhaseLock {
        PhaseLock { offset: 0, scores: vec![0.0; device.slots.len()], frames: 0 }
    }

    /// The slot of the device's schedule that frame `fr frame` lights: the device's own
    /// [`HandDevice::slot_of_frame`], shifted by what the lock learnt. The one place the
    /// tracker turns a frame number into a slot.
    pub(super) fn slot_of_frame(&self, device: &HandDevice, frame: u64) -> usize {
        device.slot_of_frame(frame.wrapping_add(self.offset))
    }

    /// The phase in use: the slot lit in frame 0.
    pub(super) fn phase(&self, device: &HandDevice) -> u64 {
        self.slot_of_frame(device, 0) as u64
    }
}

impl TrackerState {
    /// Scores every candidate phase of a hand's schedule on this frame and re-locks when another
    /// explains the points clearly better.
    pub(super) fn update_phase_lock(&mut self, model: &TrackerModel, hi: usize, frame_number: u64) {
        let (m, h) = (&model.hands[hi], &mut self.hands[hi]);
        let len = m.device.slots.len();
        let from = self.candidates.partition_point(|&(c, _)| c < hi);
        let to = self.candidates.partition_point(|&(c, _)| c <= hi);
        if len < 2 || h.target_pose.is_none() || from == to {
            return;
        }
        let window = (8 * len) as f64;
        let alpha = 1.0 / window;
        let cap = PRIOR_GATE;
        let slack = model.settings.reach_slack_mm;
        for k in 0..len {
            let slot = &m.device.slots[h.phase.slot_of_frame(&m.device, frame_number.wrapping_add(k as u64))];
            let mut total = 0.0;
            for &(_, pi) in &self.candidates[from..to] {
                let p = h.hand_pose.inverse_transform_point(self.points_room[pi]);
                let best = slot.iter().filter_map(|&marker| prior_cost(m, marker, p, slack)).fold(cap, f64::min);
                total += best;
            }
            h.phase.scores[k] += alpha * (total - h.phase.scores[k]);
        }
        h.phase.frames += 1;
        if (h.phase.frames as f64) < window {
            return;
        }
        let (best, best_score) = h.phase.scores.iter().copied().enumerate().fold((0, f64::INFINITY), |a, (k, s)| if s < a.1 { (k, s) } else { a });
        let current = h.phase.scores[0];
        if best != 0 && best_score < 0.5 * current && current > 1.0 {
            let old = h.phase.phase(&m.device);
            h.phase.offset = (h.phase.offset + best as u64) % len as u64;
            let new = h.phase.phase(&m.device);
            h.phase.scores.iter_mut().for_each(|s| *s = 0.0);
            h.phase.frames = 0;
            for mem in &mut h.markers {
                mem.track.active = false;
            }
            self.stats.phase_relocks += 1;
            self.warning = Some(format!(
                "hand {:?}, frame {frame_number}: the markers fit slot phase {new}, not {old} (device restarted or wrong slot_phase?): re-locked; set slot_phase = {new} in the device file, or --strict-phase to forbid this",
                m.device.name
            ));
        }
    }
}
