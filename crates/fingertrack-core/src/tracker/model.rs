//! The tracking model (device, profile and what is derived from them once) and the per-frame state that borrows it.

use super::phase::PhaseLock;
use super::predict::AngleHistory;
use super::settings::{PREDICTION_MSE_PRIOR, TrackerSettings};
use super::SetupError;
use crate::device::{DeviceConfig, HandDevice};
use crate::long_finger::{self, LongFingerIkSeed};
use crate::motion::{MarkerTrack, OneEuro};
use crate::output::FingerResult;
use crate::profile::{HandProfile, Profile};
use crate::rigid::RigidTransform;
use crate::thumb::ThumbIkSeed;
use glam::DVec3;

/// Everything the tracker knows before the first frame, immutable while tracking: the settings
/// and, per hand, its device entry, its calibrated profile and what follows from them. The
/// per-frame path only ever gets `&TrackerModel` (as Pinocchio's `Model` beside its `Data`).
#[derive(Clone, Debug)]
pub struct TrackerModel {
    pub(super) settings: TrackerSettings,
    pub(super) hands: Vec<HandModel>,
}

/// One hand's model.
#[derive(Clone, Debug)]
pub struct HandModel {
    pub(super) device: HandDevice,
    pub(super) profile: HandProfile,
    /// Which long-finger profile each long finger uses (index into profile.long_fingers).
    pub(super) long_index: [Option<usize>; 4],
    /// Per long finger: the smallest MCP-to-marker distance the coupled chain reaches (fully folded).
    pub(super) fold_reach: [f64; 4],
    /// A sphere (hand coordinates) holding every point any of the hand's markers can reach.
    pub(super) reach_centre: DVec3,
    pub(super) reach_radius: f64,
}

impl TrackerModel {
    /// Pairs each hand of the device with its profile (matched by hand name).
    pub fn new(device: &DeviceConfig, profile: &Profile, settings: TrackerSettings) -> Result<TrackerModel, SetupError> {
        if !(settings.frame_rate_hz > 0.0) || !(settings.lost_after_s >= 0.0) || !(settings.gate_mm > 0.0) || !(settings.gate_sigma > 0.0) {
            return Err(SetupError(format!(
                "tracker settings out of range: frame rate {} Hz, lost after {} s, gate {} mm / {} σ (all must be positive)",
                settings.frame_rate_hz, settings.lost_after_s, settings.gate_mm, settings.gate_sigma
            )));
        }
        let mut hands = Vec::new();
        for hd in &device.hands {
            let hp = profile.hand(&hd.name).ok_or_else(|| {
                SetupError(format!(
                    "the profile has no hand named {:?} (it has {}): calibrate this device first",
                    hd.name,
                    profile.hands.iter().map(|h| format!("{:?}", h.name)).collect::<Vec<_>>().join(", ")
                ))
            })?;
            if hp.side != hd.side {
                return Err(SetupError(format!("hand {:?}: the device says {} but the profile was calibrated as {}", hd.name, hd.side, hp.side)));
            }
            let mut long_index = [None; 4];
            for f in &hd.fingers {
                match f.long_index() {
                    Some(li) => {
                        let k = hp.long_fingers.iter().position(|p| p.finger == *f).ok_or_else(|| {
                            SetupError(format!("hand {:?}: the profile has no calibration for the {f}: calibrate again with it", hd.name))
                        })?;
                        long_index[li] = Some(k);
                    }
                    None => {
                        if hp.thumb.is_none() {
                            return Err(SetupError(format!("hand {:?}: the profile has no calibration for the thumb", hd.name)));
                        }
                    }
                }
            }
            // The profile's marker offsets are used: the device's nominal one at calibration
            // time, or each finger's own, measured by the contact step (with the distal length
            // changed so that distal + offset stays what the calibration measured).
            let profile = hp.clone();
            let mut fold_reach = [0.0; 4];
            let mut bases: Vec<(DVec3, f64)> = Vec::new();
            for lf in &profile.long_fingers {
                if let Some(li) = lf.finger.long_index() {
                    fold_reach[li] = long_finger::fold_distance(&lf.geometry, &lf.coupling_or(profile.coupling));
                    bases.push((lf.geometry.mcp, lf.geometry.straight_distance()));
                }
            }
            if let Some(t) = &profile.thumb {
                bases.push((t.geometry.cmc, t.geometry.straight_distance()));
            }
            let reach_centre = bases.iter().map(|b| b.0).sum::<DVec3>() / bases.len().max(1) as f64;
            let reach_radius = bases.iter().map(|(c, r)| (*c - reach_centre).length() + r).fold(0.0, f64::max) + settings.reach_slack_mm;
            hands.push(HandModel { device: hd.clone(), profile, long_index, fold_reach, reach_centre, reach_radius });
        }
        Ok(TrackerModel { settings, hands })
    }

    pub fn settings(&self) -> &TrackerSettings {
        &self.settings
    }

    /// The profiles in use, in device order.
    pub fn profiles(&self) -> impl Iterator<Item = &HandProfile> {
        self.hands.iter().map(|h| &h.profile)
    }
}

/// One marker's identification state.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct MarkerMemory {
    pub(super) track: MarkerTrack,
    /// The last measurement (hand coordinates).
    pub(super) last_seen: DVec3,
    /// Measurements since the track (re)started, and the time it (re)started.
    pub(super) updates: u32,
    pub(super) started: f64,
    /// This frame's measurement (hand coordinates), if the marker was seen.
    pub(super) seen: Option<DVec3>,
    /// A thumb marker: the track's prediction for this frame before the measurement was folded in
    /// and its horizon (s since the previous measurement); None when not seen or the track
    /// (re)started here. With `seen`, this frame's innovation ([`super::predict::thumb_swing`]).
    pub(super) prior: Option<(DVec3, f64)>,
    /// This frame's assignment was ambiguous.
    pub(super) ambiguous: bool,
    /// This frame's point was taken within the wide gate (by the prediction, not the reach geometry).
    pub(super) wide_gated: bool,
    /// This frame's point was taken within the physiological gate only.
    pub(super) reach_gated: bool,
    /// Since its last measurement the marker was lit, found no point, and a point no marker took
    /// lay inside its physiological gate and reach: its prediction has likely lost it.
    pub(super) missed_near: bool,
    pub(super) smoother: OneEuro,
}

/// One hand's tracking state, changed by every frame.
#[derive(Clone, Debug)]
pub(super) struct HandState {
    pub(super) markers: [MarkerMemory; 6],
    pub(super) long_ik_seeds: [LongFingerIkSeed; 4],
    pub(super) thumb_ik_seed: ThumbIkSeed,
    /// The last frame's solution per finger (hand coordinates), reused when IK fails or the finger is lost.
    pub(super) last_result: [Option<FingerResult>; 5],
    /// Index of this hand in its group this frame.
    pub(super) local: usize,
    /// This frame: the group's points (local columns) found as the thumb's tip and nail pair.
    pub(super) thumb_pair: Option<(usize, usize)>,
    /// This frame: target → room and hand → room.
    pub(super) target_pose: Option<RigidTransform>,
    pub(super) hand_pose: RigidTransform,
    pub(super) phase: PhaseLock,
    /// Per long finger, its recently measured joint angles (for the synergy prediction).
    pub(super) angle_history: [AngleHistory; 4],
    /// Running mean squared error (mm²) of the motion model's and of the synergy's prediction of
    /// a long finger's marker, scored when the marker reappears after more than
    /// [`super::settings::SYNERGY_FROM_S`]: the two are weighted by it.
    pub(super) prediction_mse: [f64; 2],
    /// Per pair of long fingers (index into [`super::identify::LONG_PAIRS`]): running evidence
    /// that their two tracks carry each other's markers, and how many frames it holds.
    pub(super) swap_evidence: [(f64, u32); 6],
    /// How fast (mm/s) the hand's markers recently moved in ways their predictions did not
    /// foresee ([`super::confidence::Surprise`]): the evidence a prediction's confidence rests on.
    pub(super) surprise: super::confidence::Surprise,
}

impl HandState {
    /// The state of a hand before its first frame.
    pub(super) fn new(model: &HandModel) -> HandState {
        HandState {
            markers: [MarkerMemory::default(); 6],
            long_ik_seeds: [LongFingerIkSeed::default(); 4],
            thumb_ik_seed: ThumbIkSeed::default(),
            last_result: [None; 5],
            local: 0,
            thumb_pair: None,
            swap_evidence: [(0.0, 0); 6],
            angle_history: [AngleHistory::default(); 4],
            prediction_mse: PREDICTION_MSE_PRIOR,
            surprise: super::confidence::Surprise::default(),
            target_pose: None,
            hand_pose: RigidTransform::IDENTITY,
            phase: PhaseLock::new(&model.device),
        }
    }
}
