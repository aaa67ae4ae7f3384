//! A simulated forward-kinematic data glove on the same motion as the truth: the paper's claim
//! (optical inverse kinematics beats angle-sensor gloves on fingertip position) in numbers.
//!
//! The glove has one angle sensor per joint — long fingers: MCP flexion, MCP abduction, PIP, DIP;
//! thumb: two at the CMC (flexion in the thumb's plane, abduction out of it), the thumb's roll
//! about its metacarpal, MCP, IP. Each reading is `(1 + gain)·θ + bias + noise`, with a gain
//! error and a bias drawn once per sensor and session (what calibration leaves) and noise drawn
//! per sample. Joint positions follow by forward kinematics from the **true** base joints (MCP,
//! CMC) and the **true** hand pose — the glove is given a perfect wrist tracker and the user's true
//! knuckle positions, so every error comes from its angles and segment lengths.
//!
//! Segment lengths: [`GloveLengths::Nominal`] (default) splits the user's true finger length by
//! adult mean proportions (Buryanov & Kotiuk 2010, hand-facts.md B 2c: bone lengths, the soft tip
//! added to the distal one), as a glove calibrated to the user's hand size would;
//! [`GloveLengths::True`] gives it the true lengths.
//!
//! Default figures ([`GloveModel::cyberglove`]): bias SD 5°, gain SD 5 %, noise SD 1°. Heinrich
//! et al. 2024 (hand-facts.md A) report a CyberGlove III's joint-angle error below 10° for most
//! joints with the best per-subject calibration and 5–10° worse across subjects: 5° of bias, 5 %
//! of a 40° bend and 1° of noise make about 5.5° RMS, inside the best case.

use fingertrack_core::long_finger::{LongFingerAngles, LongFingerGeometry, forward as long_forward};
use fingertrack_core::output::{FingerAngles, FingerLengths, FingerResult, FingerState, FrameResult, ThumbDegrees};
use fingertrack_core::rigid::rotate_about;
use fingertrack_core::thumb::{ThumbAngles, ThumbGeometry, forward as thumb_forward};
use fingertrack_core::{Finger, RigidTransform};
use fingertrack_sim::{Rng, SimHand, Simulation};
use glam::DMat3;

/// Where the glove's segment lengths come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GloveLengths {
    /// The user's true finger length split by adult mean proportions.
    Nominal,
    /// The true segment lengths.
    True,
}

/// The glove's sensor errors (degrees; gain as a fraction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GloveModel {
    pub bias_sd_deg: f64,
    pub gain_sd: f64,
    pub noise_sd_deg: f64,
    pub lengths: GloveLengths,
}

impl GloveModel {
    /// A calibrated CyberGlove-type glove (see the module docs for the figures' source).
    pub fn cyberglove() -> GloveModel {
        GloveModel { bias_sd_deg: 5.0, gain_sd: 0.05, noise_sd_deg: 1.0, lengths: GloveLengths::Nominal }
    }

    /// A perfect glove (no sensor error, true lengths): forward kinematics gives the truth back.
    pub fn perfect() -> GloveModel {
        GloveModel { bias_sd_deg: 0.0, gain_sd: 0.0, noise_sd_deg: 0.0, lengths: GloveLengths::True }
    }
}

/// Adult mean segment lengths (mm, Buryanov & Kotiuk 2010): proximal, middle, distal + soft tip
/// of index, middle, ring, little; the thumb's metacarpal, proximal, distal + soft tip.
pub const MEAN_SEGMENTS_MM: [[f64; 3]; 5] =
    [[46.2, 31.6, 21.7 + 5.7], [39.8, 22.4, 15.8 + 3.8], [44.6, 26.3, 17.4 + 4.0], [41.4, 25.7, 17.3 + 4.0], [32.7, 18.1, 16.0 + 3.7]];

/// `total` split by the mean proportions of a finger.
pub fn nominal_lengths(finger: Finger, total: f64) -> [f64; 3] {
    let m = MEAN_SEGMENTS_MM[finger.index()];
    let s: f64 = m.iter().sum();
    m.map(|x| x * total / s)
}

/// One angle sensor: gain and bias fixed for the session.
#[derive(Clone, Copy, Debug)]
struct Sensor {
    gain: f64,
    bias: f64,
}

impl Sensor {
    fn draw(model: &GloveModel, rng: &mut Rng) -> Sensor {
        Sensor { gain: 1.0 + rng.normal_clamped(0.0, model.gain_sd, 3.0), bias: rng.normal_clamped(0.0, model.bias_sd_deg, 3.0).to_radians() }
    }
    /// A reading (radians) of a true angle (radians).
    fn read(&self, truth: f64, noise_sd_deg: f64, rng: &mut Rng) -> f64 {
        self.gain * truth + self.bias + rng.normal(0.0, noise_sd_deg).to_radians()
    }
}

/// The glove on one hand: its sensors and lengths.
struct HandGlove {
    long: Vec<(Finger, LongFingerGeometry, [Sensor; 4])>,
    thumb: Option<(ThumbGeometry, [Sensor; 5])>,
}

impl HandGlove {
    fn new(hand: &SimHand, model: &GloveModel, rng: &mut Rng) -> HandGlove {
        let long = hand
            .long_fingers
            .iter()
            .map(|(f, g)| {
                let lengths = match model.lengths {
                    GloveLengths::True => g.lengths,
                    GloveLengths::Nominal => nominal_lengths(*f, g.length()),
                };
                (*f, LongFingerGeometry { lengths, ..*g }, [(); 4].map(|_| Sensor::draw(model, rng)))
            })
            .collect();
        let thumb = hand.thumb.map(|t| {
            let lengths = match model.lengths {
                GloveLengths::True => t.lengths,
                GloveLengths::Nominal => nominal_lengths(Finger::Thumb, t.lengths.iter().sum()),
            };
            (ThumbGeometry { lengths, ..t }, [(); 5].map(|_| Sensor::draw(model, rng)))
        });
        HandGlove { long, thumb }
    }
}

/// The glove's readings turned into joints, for every truth frame of the simulation (same frame
/// numbers and times, every finger `measured`; angles are the glove's readings, lengths its own).
/// Deterministic in `seed`.
pub fn glove_results(sim: &Simulation, model: &GloveModel, seed: u64) -> Vec<FrameResult> {
    let mut rng = Rng::stream(seed, 900);
    let gloves: Vec<HandGlove> = sim.hands.iter().map(|h| HandGlove::new(h, model, &mut rng)).collect();
    let mut out = Vec::with_capacity(sim.truth.len());
    for truth in &sim.truth {
        let mut frame = truth.clone();
        for (hand, glove) in frame.hands.iter_mut().zip(&gloves) {
            let pose = hand.hand_pose;
            for f in hand.fingers.iter_mut().filter(|f| f.has_joints) {
                if f.finger == Finger::Thumb {
                    if let Some((geom, sensors)) = &glove.thumb {
                        glove_thumb(f, &pose, geom, sensors, model, &mut rng);
                    }
                } else if let Some((_, geom, sensors)) = glove.long.iter().find(|(g, _, _)| *g == f.finger) {
                    glove_long(f, &pose, geom, sensors, model, &mut rng);
                }
            }
        }
        out.push(frame);
    }
    out
}

fn glove_long(f: &mut FingerResult, pose: &RigidTransform, geom: &LongFingerGeometry, s: &[Sensor; 4], model: &GloveModel, rng: &mut Rng) {
    let a = f.angles_deg.long_finger().unwrap_or_default();
    let t = [a.mcp_flexion, a.mcp_abduction, a.pip, a.dip].map(f64::to_radians);
    let read = |k: usize, rng: &mut Rng| s[k].read(t[k], model.noise_sd_deg, rng);
    let angles = LongFingerAngles { mcp_flexion: read(0, rng), mcp_abduction: read(1, rng), pip: read(2, rng), dip: read(3, rng) };
    let p = long_forward(geom, &angles);
    f.joints = [p.mcp, p.pip, p.dip, p.tip].map(|j| pose.transform_point(j));
    f.angles_deg = FingerAngles::LongFinger(angles.to_degrees());
    f.lengths = FingerLengths::LongFinger(geom.lengths.into());
    f.state = FingerState::Measured;
}

fn glove_thumb(f: &mut FingerResult, pose: &RigidTransform, geom: &ThumbGeometry, s: &[Sensor; 5], model: &GloveModel, rng: &mut Rng) {
    // The true configuration, from the truth's joints and outer-phalanx frame (hand coordinates):
    // metacarpal direction CMC → MCP; plane normal n = a × v = palmar × a (the frame's 2nd column).
    let cmc = pose.inverse_transform_point(f.joints[0]);
    let mcp = pose.inverse_transform_point(f.joints[1]);
    let m = (mcp - cmc).normalize();
    let n = f.outer_frame.y_axis.normalize();
    let lateral = n.cross(m);
    let a = f.angles_deg.thumb().unwrap_or_default();
    let [mcp_t, ip_t] = [a.mcp.to_radians(), a.ip.to_radians()];
    // Sensor readings: the CMC's two angles and the roll are errors about the true direction
    // (their true value is measured from the truth itself, so only the error matters).
    let e_flex = s[0].read(0.0, model.noise_sd_deg, rng);
    let e_abd = s[1].read(0.0, model.noise_sd_deg, rng);
    let e_roll = s[2].read(0.0, model.noise_sd_deg, rng);
    let mcp_r = s[3].read(mcp_t, model.noise_sd_deg, rng);
    let ip_r = s[4].read(ip_t, model.noise_sd_deg, rng);
    let m2 = rotate_about(rotate_about(m, n, e_flex), lateral, e_abd);
    let n2 = rotate_about(rotate_about(n, n, e_flex), lateral, e_abd);
    let n2 = rotate_about(n2, m2, e_roll);
    let cfg = ThumbAngles { plane_normal: n2, metacarpal_direction: m2, mcp: mcp_r, ip: ip_r };
    let p = thumb_forward(&ThumbGeometry { plane_normal: n2, ..*geom }, &cfg);
    f.joints = [p.cmc, p.mcp, p.ip, p.tip].map(|j| pose.transform_point(j));
    f.angles_deg = FingerAngles::Thumb(ThumbDegrees { mcp: mcp_r.to_degrees(), ip: ip_r.to_degrees() });
    f.lengths = FingerLengths::Thumb(geom.lengths.into());
    let palmar = -p.nail_direction;
    f.outer_frame = DMat3::from_cols(p.outer_direction, palmar.cross(p.outer_direction), palmar);
    f.tip_hand = p.tip;
    f.state = FingerState::Measured;
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_sim::{Scenario, simulate};

    #[test]
    fn nominal_lengths_keep_the_total_and_the_mean_proportions() {
        let l = nominal_lengths(Finger::Index, 78.0);
        assert!((l.iter().sum::<f64>() - 78.0).abs() < 1e-12);
        // Index: 39.8 / 22.4 proximal / middle.
        assert!((l[0] / l[1] - 39.8 / 22.4).abs() < 1e-12);
    }

    /// A perfect glove gives the truth back (the forward kinematics and the thumb configuration
    /// recovered from the truth are right); the CyberGlove-type one misses the tips by millimetres.
    #[test]
    fn a_perfect_glove_is_the_truth_and_a_real_one_is_not() {
        let sim = simulate(&Scenario { tracking_s: 2.0, calibration_s: 1.0, ..Scenario::default() });
        let perfect = glove_results(&sim, &GloveModel::perfect(), 1);
        let mut worst: f64 = 0.0;
        for (g, t) in perfect.iter().zip(&sim.truth) {
            for (gf, tf) in g.hands[0].fingers.iter().zip(&t.hands[0].fingers) {
                for (a, b) in gf.joints.iter().zip(&tf.joints) {
                    worst = worst.max((*a - *b).length());
                }
            }
        }
        assert!(worst < 1e-6, "perfect glove off by {worst} mm");
        let real = glove_results(&sim, &GloveModel::cyberglove(), 1);
        let (mut sq, mut n) = (0.0, 0);
        for (g, t) in real.iter().zip(&sim.truth) {
            for (gf, tf) in g.hands[0].fingers.iter().zip(&t.hands[0].fingers) {
                sq += (gf.joints[3] - tf.joints[3]).length_squared();
                n += 1;
            }
        }
        let rms = (sq / n as f64).sqrt();
        // 5° of bias on ~80 mm fingers moves the tip by several mm.
        assert!(rms > 3.0 && rms < 30.0, "glove tip RMS {rms} mm");
        // Same seed, same glove.
        assert_eq!(real, glove_results(&sim, &GloveModel::cyberglove(), 1));
    }
}
