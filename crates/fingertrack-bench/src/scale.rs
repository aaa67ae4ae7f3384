//! N hands in one stream: copies of one calibrated hand, each with its own target id, placed on
//! a grid far enough apart that no marker is within reach of another hand.

use fingertrack_core::device::{DeviceConfig, HandDevice};
use fingertrack_core::profile::{HandProfile, Profile};
use fingertrack_dtrack::{Body, Frame, Marker};

/// Distance between neighbouring hands on the grid (mm): several hand lengths.
pub const SPACING_MM: f64 = 600.0;
/// Hands per grid row.
pub const ROW: usize = 32;

/// The grid offset of hand `k` (mm).
pub fn offset(k: usize) -> [f64; 3] {
    [(k % ROW) as f64 * SPACING_MM, (k / ROW) as f64 * SPACING_MM, 0.0]
}

/// A device and profile of `n` hands named `hand0` … with targets 0 … n−1, copies of `device`/`profile`.
pub fn devices(device: &HandDevice, profile: &HandProfile, n: usize) -> (DeviceConfig, Profile) {
    let mut hands = Vec::with_capacity(n);
    let mut profiles = Vec::with_capacity(n);
    for k in 0..n {
        let name = format!("hand{k}");
        hands.push(HandDevice { name: name.clone(), target: k as u32, ..device.clone() });
        profiles.push(HandProfile { name, target: k as u32, ..profile.clone() });
    }
    (DeviceConfig { hands, frame_rate_hz: None, stream: Default::default() }, Profile { hands: profiles })
}

/// The frames of one hand (target `target`) repeated for `n` hands at their grid offsets: body k
/// gets id k, every marker of hand k moves with it; marker ids stay unique.
pub fn frames(base: &[Frame], target: u32, n: usize) -> Vec<Frame> {
    base.iter()
        .map(|f| {
            let mut out = Frame { bodies: Vec::with_capacity(n), markers: Vec::with_capacity(n * f.markers.len()), ..f.clone() };
            let Some(body) = f.body(target) else { return out };
            for k in 0..n {
                let o = offset(k);
                let shift = |p: [f64; 3]| [p[0] + o[0], p[1] + o[1], p[2] + o[2]];
                out.bodies.push(Body { id: k as u32, position: shift(body.position), ..*body });
                for (j, m) in f.markers.iter().enumerate() {
                    out.markers.push(Marker { id: (k * f.markers.len() + j + 1) as u32, position: shift(m.position), ..*m });
                }
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_core::tracker::{Tracker, TrackerSettings};
    use fingertrack_core::output::FingerState;
    use fingertrack_sim::{Scenario, simulate};

    #[test]
    fn every_copy_tracks_like_the_original() {
        let s = Scenario { tracking_s: 1.0, calibration_s: 14.0, ..Scenario::default() }.passive();
        let sim = simulate(&s);
        let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
        let (profile, _) = fingertrack_core::calibrate::calibrate(&device.hands[0], &sim.calibration).unwrap();
        let (dev3, prof3) = devices(&device.hands[0], &profile, 3);
        let frames3 = frames(&sim.tracking, device.hands[0].target, 3);
        assert_eq!(frames3[0].bodies.len(), 3);
        assert_eq!(frames3[0].markers.len(), 3 * sim.tracking[0].markers.len());
        let mut one = Tracker::new(&device, &Profile { hands: vec![profile] }, TrackerSettings::default()).unwrap();
        let mut three = Tracker::new(&dev3, &prof3, TrackerSettings::default()).unwrap();
        let (mut r1, mut r3) = (one.new_result(), three.new_result());
        for (f1, f3) in sim.tracking.iter().zip(&frames3) {
            one.process(f1, &mut r1);
            three.process(f3, &mut r3);
            for k in 0..3 {
                let o = glam::DVec3::from_array(offset(k));
                for (a, b) in r1.hands[0].fingers.iter().zip(&r3.hands[k].fingers) {
                    assert_eq!(a.state, b.state);
                    if a.state != FingerState::Lost {
                        // Same joints, moved by the hand's grid offset.
                        assert!((a.joints[3] + o - b.joints[3]).length() < 1e-6, "hand {k} {:?}", a.finger);
                    }
                }
            }
        }
        assert_eq!(three.stats().ghosts, 0);
        assert_eq!(three.stats().identified, 3 * one.stats().identified);
    }
}
