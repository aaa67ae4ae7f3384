//! Identical inputs for every solver: a simulated model-conforming hand, calibrated by
//! fingertrack's own calibration, and per tracking frame the labelled markers and the true joints,
//! all in the calibrated hand coordinates (identification excluded).

use fingertrack_core::calibrate::calibrate;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::HandProfile;
use fingertrack_core::{Finger, MarkerSite, RigidTransform};
use fingertrack_sim::{Scenario, simulate};
use glam::DVec3;

/// One frame of labelled input and its ground truth, hand coordinates (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandFrame {
    /// Marker positions by [`MarkerSite::index`] (`None`: not lit in this frame).
    pub markers: [Option<DVec3>; 6],
    /// True joints by [`Finger::index`]: long fingers MCP, PIP, DIP, tip; thumb CMC, MCP, IP, tip.
    pub truth: [[DVec3; 4]; 5],
}

impl HandFrame {
    /// The marker of a name (NaN if it was not lit: fixtures built by [`HandFixture::new`] light all).
    pub fn marker(&self, m: MarkerSite) -> DVec3 {
        self.markers[m.index()].unwrap_or(DVec3::NAN)
    }
}

/// A calibrated hand and its labelled tracking frames.
#[derive(Clone, Debug)]
pub struct HandFixture {
    pub device: DeviceConfig,
    /// fingertrack's calibration of the simulated hand, with the device's tip offset (as the tracker uses it).
    pub profile: HandProfile,
    pub frames: Vec<HandFrame>,
}

impl HandFixture {
    /// Simulates `seconds` of free motion of a model-conforming right hand with passive markers
    /// (every marker in every frame), 120 Hz, the simulator's default noise (markers 0.25 mm,
    /// target 0.1 mm / 0.03°), calibrates it from its calibration motion, and expresses markers
    /// and truth in the calibrated hand frame (reported target pose ∘ calibrated hand frame).
    pub fn new(seed: u64, seconds: f64) -> HandFixture {
        Self::from_scenario(&Scenario { seed, tracking_s: seconds, ..Scenario::default() }.passive())
    }

    /// The same from any scenario whose schedule is passive (one slot of every marker).
    pub fn from_scenario(scenario: &Scenario) -> HandFixture {
        assert_eq!(scenario.slots.len(), 1, "the solver fixture needs every marker in every frame");
        let sim = simulate(scenario);
        let device = DeviceConfig::from_toml_str(&sim.device_toml).expect("simulated device file");
        let hand = &device.hands[0];
        let (mut profile, _report) = calibrate(hand, &sim.calibration).expect("the simulated calibration motion calibrates");
        for lf in &mut profile.long_fingers {
            lf.geometry.tip_offset = hand.tip_offset_mm;
        }
        let mut frames = Vec::with_capacity(sim.tracking.len());
        for ((frame, labels), truth) in sim.tracking.iter().zip(&sim.tracking_labels).zip(&sim.truth) {
            let Some(body) = frame.body(hand.target) else { continue };
            let hand_pose = RigidTransform::from_dtrack(body.position, body.rotation).compose(&profile.hand_in_target);
            let mut markers = [None; 6];
            for (m, label) in frame.markers.iter().zip(labels) {
                if let Some(name) = label.marker() {
                    markers[name.index()] = Some(hand_pose.inverse_transform_point(DVec3::from_array(m.position)));
                }
            }
            let mut joints = [[DVec3::NAN; 4]; 5];
            for f in &truth.hands[0].fingers {
                joints[f.finger.index()] = f.joints.map(|j| hand_pose.inverse_transform_point(j));
            }
            frames.push(HandFrame { markers, truth: joints });
        }
        HandFixture { device, profile, frames }
    }

    /// The calibrated geometry of a long finger (index 0..4 = index..little).
    pub fn long_geometry(&self, long_index: usize) -> &fingertrack_core::long_finger::LongFingerGeometry {
        let finger = Finger::LONG[long_index];
        &self.profile.long_finger(finger).expect("all five fingers are calibrated").geometry
    }

    /// The calibrated thumb geometry.
    pub fn thumb_geometry(&self) -> &fingertrack_core::thumb::ThumbGeometry {
        &self.profile.thumb.as_ref().expect("the thumb is calibrated").geometry
    }
}
