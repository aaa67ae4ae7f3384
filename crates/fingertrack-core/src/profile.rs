//! The hand profile (docs/profile.md): the immutable, calibrated model of one user's hands,
//! written by `fingertrack calibrate` and read by `fingertrack track`.
//!
//! The profile is a versioned TOML file. Geometry is stored in the hand coordinate system
//! (origin index MCP, x distal, z dorsal, y = z × x), and `hand_in_target` (the file's `[hand.frame]`)
//! places that system in the hand target's coordinates, so the file does not depend on how the target was strapped on.

use crate::anatomy::{Finger, Side};
use crate::angles::{self, AnglesZero, MetacarpalFrame, ZeroPose};
use crate::coupling::Coupling;
use crate::long_finger::LongFingerGeometry;
use crate::output::{FingerAngles, LongFingerDegrees, ThumbDegrees};
use crate::rigid::RigidTransform;
use crate::thumb::ThumbGeometry;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The newest profile format version this build writes: 3 for a profile with a thumb's measured
/// IP twist ([`ThumbGeometry::ip_twist`]), 2 for one with a measured zero pose
/// ([`HandProfile::zero_pose`]), else 1 (version 1 holds everything else). Older versions are
/// read and upgraded.
pub const PROFILE_VERSION: u32 = 3;
/// Largest IP twist (degrees) a profile may hold.
pub const MAX_IP_TWIST_DEG: f64 = 45.0;
const FORMAT: &str = "fingertrack-profile";

/// Calibration quality of one finger.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FitQuality {
    /// Marker samples used by the fit.
    pub samples: usize,
    /// Angle covered by the samples (degrees): the flexion arc of a long finger, the cone of the thumb.
    pub arc_deg: f64,
    /// RMS geometric residual of the fit (mm).
    pub rms_mm: f64,
}

/// One calibrated long finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LongFingerProfile {
    pub finger: Finger,
    pub geometry: LongFingerGeometry,
    /// Finger-tip sphere radius (mm) for the DTrack `gl` output.
    pub tip_radius: f64,
    pub quality: FitQuality,
    /// The finger's own DIP/PIP coupling (from the calibration's DIP hold and curl); `None`:
    /// the hand's [`HandProfile::coupling`]. Look it up with [`LongFingerProfile::coupling_or`].
    pub coupling: Option<Coupling>,
}

impl LongFingerProfile {
    /// The coupling the tracker uses for this finger: its own, else the hand's.
    pub fn coupling_or(&self, hand: Coupling) -> Coupling {
        self.coupling.unwrap_or(hand)
    }
}

/// The calibrated thumb.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbProfile {
    pub geometry: ThumbGeometry,
    pub tip_radius: f64,
    pub quality: FitQuality,
}

/// One calibrated hand.
#[derive(Clone, Debug, PartialEq)]
pub struct HandProfile {
    pub name: String,
    pub side: Side,
    /// Target id in the `6d` lines at calibration time.
    pub target: u32,
    /// The hand coordinate system in target coordinates (hand → target); `[hand.frame]` in the file.
    pub hand_in_target: RigidTransform,
    pub coupling: Coupling,
    /// Calibrated long fingers, in interface order.
    pub long_fingers: Vec<LongFingerProfile>,
    pub thumb: Option<ThumbProfile>,
    /// How well the common up vector was determined (0: fingers parallel, undetermined; 1: ideal).
    pub up_conditioning: f64,
    /// The zero pose of the JSON Lines angles, measured in calibration (flat hand, fingers
    /// straight and together); `None`: not measured, the angles use the fallback of
    /// [`crate::angles::MetacarpalFrame::fallback`].
    pub zero_pose: Option<ZeroPose>,
}

impl HandProfile {
    pub fn long_finger(&self, finger: Finger) -> Option<&LongFingerProfile> {
        self.long_fingers.iter().find(|f| f.finger == finger)
    }

    /// The fingers the profile covers, in interface order.
    pub fn fingers(&self) -> Vec<Finger> {
        let mut v: Vec<Finger> = self.long_fingers.iter().map(|f| f.finger).collect();
        if self.thumb.is_some() {
            v.insert(0, Finger::Thumb);
        }
        v
    }

    /// The anatomical angle reference of a long finger ([`MetacarpalFrame`]): from the zero pose
    /// when it has one for this finger, else [`MetacarpalFrame::fallback`] from its neutral
    /// direction.
    pub fn metacarpal_frame(&self, finger: Finger) -> Option<MetacarpalFrame> {
        if let Some(z) = &self.zero_pose
            && let Some((_, d)) = z.directions.iter().find(|(f, _)| *f == finger)
        {
            return MetacarpalFrame::new(*d, z.volar);
        }
        MetacarpalFrame::fallback(self.long_finger(finger)?.geometry.neutral)
    }

    /// What the long fingers' anatomical angles read 0 against: the measured zero pose when it
    /// has a direction for every long finger of the profile, else the hand frame (the fallback).
    pub fn angles_zero(&self) -> AnglesZero {
        match &self.zero_pose {
            Some(z) if self.long_fingers.iter().all(|f| z.directions.iter().any(|(g, _)| *g == f.finger)) => AnglesZero::FlatHand,
            _ => AnglesZero::HandFrame,
        }
    }

    /// The thumb's flexion reference: −`plane_normal` of its calibrated bending plane (the axis
    /// about which flexion toward the palm is a positive rotation).
    pub fn thumb_flexion_reference(&self) -> Option<DVec3> {
        self.thumb.map(|t| -t.geometry.plane_normal)
    }

    /// A long finger's anatomical angles ([`angles::long_finger_deg`] with
    /// [`HandProfile::metacarpal_frame`]) from its joints (hand coordinates); zeros for a finger
    /// the profile does not have.
    pub fn long_finger_anatomical_deg(&self, finger: Finger, joints: &[DVec3; 4]) -> FingerAngles {
        let [mcp_flexion, mcp_abduction, pip, dip] = match self.metacarpal_frame(finger) {
            Some(frame) => angles::long_finger_deg(&frame, self.side, joints),
            None => [0.0; 4],
        };
        FingerAngles::LongFinger(LongFingerDegrees { mcp_flexion, mcp_abduction, pip, dip })
    }

    /// The thumb's anatomical angles ([`angles::thumb_deg`] with
    /// [`HandProfile::thumb_flexion_reference`]) from its joints (hand coordinates); zeros for a
    /// profile without a thumb.
    pub fn thumb_anatomical_deg(&self, joints: &[DVec3; 4]) -> FingerAngles {
        let [mcp, ip] = match self.thumb_flexion_reference() {
            Some(k) => angles::thumb_deg(k, joints),
            None => [0.0; 2],
        };
        FingerAngles::Thumb(ThumbDegrees { mcp, ip })
    }
}

/// A profile file: one or more hands.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub hands: Vec<HandProfile>,
}

/// A profile file that cannot be used.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileError(pub String);

impl fmt::Display for ProfileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "profile: {}", self.0)
    }
}

impl std::error::Error for ProfileError {}

// ---- file schema ----

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileV1 {
    format: String,
    version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    note: Option<String>,
    hand: Vec<HandV1>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct HandV1 {
    name: String,
    side: Side,
    target: u32,
    coupling: Coupling,
    up_conditioning: f64,
    frame: FrameV1,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    thumb: Option<ThumbV1>,
    #[serde(default)]
    finger: Vec<FingerV1>,
    /// Version 2: the measured zero pose of the angles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    zero_pose: Option<ZeroPoseV2>,
}

/// The zero pose (hand coordinates): the palmar normal of the metacarpal frames and each long
/// finger's proximal-phalanx direction in the flat hand.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ZeroPoseV2 {
    volar: [f64; 3],
    #[serde(default)]
    finger: Vec<ZeroFingerV2>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ZeroFingerV2 {
    name: Finger,
    direction: [f64; 3],
}

/// The hand frame in target coordinates: its origin and its three axes.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameV1 {
    origin_mm: [f64; 3],
    x: [f64; 3],
    y: [f64; 3],
    z: [f64; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FingerV1 {
    name: Finger,
    /// Hand coordinates.
    mcp_mm: [f64; 3],
    up: [f64; 3],
    neutral: [f64; 3],
    /// proximal, middle, distal
    lengths_mm: [f64; 3],
    tip_offset_mm: f64,
    tip_radius_mm: f64,
    /// Straight-finger MCP-to-marker distance (informative; equals the lengths plus the offset).
    straight_distance_mm: f64,
    quality: FitQuality,
    /// The finger's own coupling (optional; absent when the finger uses the hand's, and in profiles
    /// written without the DIP-hold and curl step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    coupling: Option<Coupling>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThumbV1 {
    cmc_mm: [f64; 3],
    /// metacarpal, proximal, distal
    lengths_mm: [f64; 3],
    tip_offset_mm: f64,
    nail_mm: [f64; 2],
    plane_normal: [f64; 3],
    /// Version 3: the IP hinge's twist against the MCP hinge (degrees), when measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ip_twist_deg: Option<f64>,
    tip_radius_mm: f64,
    quality: FitQuality,
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

fn check_finite(what: &str, vals: &[f64]) -> Result<(), ProfileError> {
    if vals.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(ProfileError(format!("{what}: a number is not finite"))) }
}

fn unit(what: &str, a: [f64; 3]) -> Result<DVec3, ProfileError> {
    check_finite(what, &a)?;
    let v = v3(a);
    let n = v.length();
    if (n - 1.0).abs() > 1e-3 {
        return Err(ProfileError(format!("{what}: {a:?} is not a unit vector (length {n:.6})")));
    }
    Ok(v / n)
}

fn positive_lengths(what: &str, l: [f64; 3]) -> Result<(), ProfileError> {
    check_finite(what, &l)?;
    if l.iter().any(|x| !(*x > 0.0 && *x < 200.0)) {
        return Err(ProfileError(format!("{what}: lengths {l:?} mm are not plausible (each 0 to 200 mm)")));
    }
    Ok(())
}

impl Profile {
    /// Reads a profile, checking its format, version and every value.
    pub fn from_toml_str(text: &str) -> Result<Profile, ProfileError> {
        #[derive(Deserialize)]
        struct Header {
            format: Option<String>,
            version: Option<u32>,
        }
        let header: Header = toml::from_str(text).map_err(|e| ProfileError(e.message().to_string()))?;
        if header.format.as_deref() != Some(FORMAT) {
            return Err(ProfileError(format!("not a fingertrack profile (expected format = \"{FORMAT}\")")));
        }
        match header.version {
            Some(1..=3) => {}
            Some(v) => {
                return Err(ProfileError(format!(
                    "profile version {v} is newer than this fingertrack understands (up to {PROFILE_VERSION}); upgrade fingertrack"
                )));
            }
            None => return Err(ProfileError("missing `version`".into())),
        }
        let file: FileV1 = toml::from_str(text).map_err(|e| ProfileError(e.to_string().trim().to_string()))?;
        let mut hands = Vec::new();
        for h in file.hand {
            hands.push(hand_from_v1(h)?);
        }
        if hands.is_empty() {
            return Err(ProfileError("no [[hand]] in the profile".into()));
        }
        Ok(Profile { hands })
    }

    /// Writes the profile as TOML (current version).
    pub fn to_toml_string(&self) -> String {
        // The oldest version that holds what the hands have (3: a thumb's measured IP twist; 2: a
        // zero pose; else 1), so that builds before a version still read every profile without it.
        let version = if self.hands.iter().any(|h| h.thumb.is_some_and(|t| t.geometry.ip_twist != 0.0)) {
            3
        } else if self.hands.iter().any(|h| h.zero_pose.is_some()) {
            2
        } else {
            1
        };
        let file = FileV1 {
            format: FORMAT.into(),
            version,
            note: Some("written by fingertrack calibrate; geometry in hand coordinates (mm), frame in target coordinates".into()),
            hand: self.hands.iter().map(hand_to_v1).collect(),
        };
        toml::to_string(&file).unwrap_or_else(|e| format!("# could not serialise the profile: {e}\n"))
    }

    pub fn hand(&self, name: &str) -> Option<&HandProfile> {
        self.hands.iter().find(|h| h.name == name)
    }
}

fn hand_to_v1(h: &HandProfile) -> HandV1 {
    let r = h.hand_in_target.rotation;
    HandV1 {
        name: h.name.clone(),
        side: h.side,
        target: h.target,
        coupling: h.coupling,
        up_conditioning: h.up_conditioning,
        frame: FrameV1 {
            origin_mm: h.hand_in_target.translation.to_array(),
            x: r.x_axis.to_array(),
            y: r.y_axis.to_array(),
            z: r.z_axis.to_array(),
        },
        zero_pose: h.zero_pose.as_ref().map(|z| ZeroPoseV2 {
            volar: z.volar.to_array(),
            finger: z.directions.iter().map(|(f, d)| ZeroFingerV2 { name: *f, direction: d.to_array() }).collect(),
        }),
        thumb: h.thumb.map(|t| ThumbV1 {
            cmc_mm: t.geometry.cmc.to_array(),
            lengths_mm: t.geometry.lengths,
            tip_offset_mm: t.geometry.tip_offset,
            nail_mm: t.geometry.nail,
            plane_normal: t.geometry.plane_normal.to_array(),
            ip_twist_deg: (t.geometry.ip_twist != 0.0).then(|| t.geometry.ip_twist.to_degrees()),
            tip_radius_mm: t.tip_radius,
            quality: t.quality,
        }),
        finger: h
            .long_fingers
            .iter()
            .map(|f| FingerV1 {
                name: f.finger,
                mcp_mm: f.geometry.mcp.to_array(),
                up: f.geometry.up.to_array(),
                neutral: f.geometry.neutral.to_array(),
                lengths_mm: f.geometry.lengths,
                tip_offset_mm: f.geometry.tip_offset,
                tip_radius_mm: f.tip_radius,
                straight_distance_mm: f.geometry.straight_distance(),
                quality: f.quality,
                coupling: f.coupling,
            })
            .collect(),
    }
}

fn hand_from_v1(h: HandV1) -> Result<HandProfile, ProfileError> {
    let ctx = |s: &str| format!("hand {:?}: {s}", h.name);
    let x = unit(&ctx("frame.x"), h.frame.x)?;
    let y = unit(&ctx("frame.y"), h.frame.y)?;
    let z = unit(&ctx("frame.z"), h.frame.z)?;
    check_finite(&ctx("frame.origin_mm"), &h.frame.origin_mm)?;
    let frame = RigidTransform::new(DMat3::from_cols(x, y, z), v3(h.frame.origin_mm));
    if !frame.is_proper(1e-3) {
        return Err(ProfileError(ctx("frame: x, y, z are not a right-handed orthonormal set")));
    }
    h.coupling.validate().map_err(|e| ProfileError(ctx(&e)))?;
    let sign = h.side.thumbward_sign();
    let mut long_fingers = Vec::new();
    for f in &h.finger {
        let c = |s: &str| ctx(&format!("finger {}: {s}", f.name));
        if f.name == Finger::Thumb {
            return Err(ProfileError(c("the thumb belongs in [hand.thumb], not [[hand.finger]]")));
        }
        if long_fingers.iter().any(|g: &LongFingerProfile| g.finger == f.name) {
            return Err(ProfileError(c("listed twice")));
        }
        check_finite(&c("mcp_mm"), &f.mcp_mm)?;
        positive_lengths(&c("lengths_mm"), f.lengths_mm)?;
        check_finite(&c("tip_offset_mm"), &[f.tip_offset_mm, f.tip_radius_mm])?;
        let up = unit(&c("up"), f.up)?;
        let neutral = unit(&c("neutral"), f.neutral)?;
        if let Some(coupling) = f.coupling {
            coupling.validate().map_err(|e| ProfileError(c(&format!("coupling: {e}"))))?;
        }
        long_fingers.push(LongFingerProfile {
            finger: f.name,
            geometry: LongFingerGeometry::new(v3(f.mcp_mm), up, neutral, sign, f.lengths_mm, f.tip_offset_mm),
            tip_radius: f.tip_radius_mm,
            quality: f.quality,
            coupling: f.coupling,
        });
    }
    long_fingers.sort_by_key(|f| f.finger);
    let thumb = match h.thumb {
        None => None,
        Some(t) => {
            let c = |s: &str| ctx(&format!("thumb: {s}"));
            check_finite(&c("cmc_mm"), &t.cmc_mm)?;
            positive_lengths(&c("lengths_mm"), t.lengths_mm)?;
            check_finite(&c("offsets"), &[t.tip_offset_mm, t.nail_mm[0], t.nail_mm[1], t.tip_radius_mm])?;
            Some(ThumbProfile {
                geometry: ThumbGeometry {
                    cmc: v3(t.cmc_mm),
                    lengths: t.lengths_mm,
                    tip_offset: t.tip_offset_mm,
                    nail: t.nail_mm,
                    plane_normal: unit(&c("plane_normal"), t.plane_normal)?,
                    ip_twist: match t.ip_twist_deg {
                        None => 0.0,
                        Some(d) if d.is_finite() && d.abs() <= MAX_IP_TWIST_DEG => d.to_radians(),
                        Some(d) => return Err(ProfileError(c(&format!("ip_twist_deg {d} is not a twist within ±{MAX_IP_TWIST_DEG}°")))),
                    },
                },
                tip_radius: t.tip_radius_mm,
                quality: t.quality,
            })
        }
    };
    let zero_pose = match h.zero_pose {
        None => None,
        Some(z) => {
            let c = |s: &str| ctx(&format!("zero_pose: {s}"));
            let volar = unit(&c("volar"), z.volar)?;
            let mut directions: Vec<(Finger, DVec3)> = Vec::new();
            for f in &z.finger {
                if f.name == Finger::Thumb || directions.iter().any(|(g, _)| *g == f.name) {
                    return Err(ProfileError(c(&format!("finger {}: not a long finger, or listed twice", f.name))));
                }
                let d = unit(&c(&format!("finger {}: direction", f.name)), f.direction)?;
                if d.dot(volar).abs() > 0.87 {
                    return Err(ProfileError(c(&format!("finger {}: direction is more than 60° out of the plane perpendicular to volar", f.name))));
                }
                directions.push((f.name, d));
            }
            directions.sort_by_key(|(f, _)| *f);
            Some(ZeroPose { volar, directions })
        }
    };
    Ok(HandProfile {
        name: h.name,
        side: h.side,
        target: h.target,
        hand_in_target: frame,
        coupling: h.coupling,
        long_fingers,
        thumb,
        up_conditioning: h.up_conditioning,
        zero_pose,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample() -> Profile {
        let frame = RigidTransform::new(DMat3::from_rotation_z(0.4) * DMat3::from_rotation_x(2.0), DVec3::new(30.0, -10.0, -25.0));
        let g = LongFingerGeometry::new(DVec3::new(-2.0, -19.0, -0.5), DVec3::Z, DVec3::X, 1.0, [45.0, 28.0, 17.0], 6.0);
        Profile {
            hands: vec![HandProfile {
                name: "right".into(),
                side: Side::Right,
                target: 0,
                hand_in_target: frame,
                coupling: Coupling::Paper,
                long_fingers: vec![LongFingerProfile { finger: Finger::Middle, geometry: g, tip_radius: 8.0, quality: FitQuality { samples: 480, arc_deg: 85.0, rms_mm: 0.26 }, coupling: None }],
                thumb: Some(ThumbProfile {
                    geometry: ThumbGeometry { cmc: DVec3::new(-45.0, 28.0, -20.0), lengths: [40.0, 40.0, 25.0], tip_offset: 6.0, nail: [10.0, 7.0], plane_normal: DVec3::new(0.0, 0.6, 0.8), ip_twist: 0.0 },
                    tip_radius: 10.0,
                    quality: FitQuality { samples: 360, arc_deg: 55.0, rms_mm: 0.3 },
                }),
                up_conditioning: 0.4,
                zero_pose: None,
            }],
        }
    }

    #[test]
    fn a_zero_pose_round_trips_as_version_2_and_is_checked() {
        let mut p = sample();
        let text = p.to_toml_string();
        assert!(text.contains("version = 1") && !text.contains("zero_pose"), "without a zero pose the file stays version 1");
        let d = DVec3::new(0.99, 0.1, 0.0).normalize();
        p.hands[0].zero_pose = Some(ZeroPose { volar: -DVec3::Z, directions: vec![(Finger::Middle, d)] });
        let text = p.to_toml_string();
        assert!(text.contains("version = 2") && text.contains("[hand.zero_pose]"), "{text}");
        let back = Profile::from_toml_str(&text).unwrap();
        let z = back.hands[0].zero_pose.as_ref().unwrap();
        assert!((z.volar + DVec3::Z).length() < 1e-12 && (z.directions[0].1 - d).length() < 1e-12);
        assert_eq!(z.directions[0].0, Finger::Middle);
        let bad: Vec<&str> = text.lines().map(|l| if l.starts_with("volar") { "volar = [0.0, 0.0, -2.0]" } else { l }).collect();
        let e = Profile::from_toml_str(&bad.join("\n")).unwrap_err();
        assert!(e.0.contains("zero_pose"), "{e}");
        let e = Profile::from_toml_str(&text.replace("version = 2", "version = 4")).unwrap_err();
        assert!(e.0.contains("newer"), "{e}");
    }

    /// A thumb's measured IP twist is written in degrees as version 3 and read back; without one
    /// the file keeps its older version and reads as the planar thumb (twist 0); a twist that is
    /// not a number within the limit is refused with its key.
    #[test]
    fn a_thumb_twist_round_trips_as_version_3_and_is_checked() {
        let mut p = sample();
        let text = p.to_toml_string();
        assert!(text.contains("version = 1") && !text.contains("ip_twist_deg"), "{text}");
        assert_eq!(Profile::from_toml_str(&text).unwrap().hands[0].thumb.unwrap().geometry.ip_twist, 0.0);
        p.hands[0].thumb.as_mut().unwrap().geometry.ip_twist = 12.5f64.to_radians();
        let text = p.to_toml_string();
        assert!(text.contains("version = 3") && text.contains("ip_twist_deg = 12.5"), "{text}");
        let back = Profile::from_toml_str(&text).unwrap();
        assert!((back.hands[0].thumb.unwrap().geometry.ip_twist.to_degrees() - 12.5).abs() < 1e-12);
        let e = Profile::from_toml_str(&text.replace("ip_twist_deg = 12.5", "ip_twist_deg = 80.0")).unwrap_err();
        assert!(e.0.contains("ip_twist_deg"), "{e}");
    }

    #[test]
    fn round_trips_through_toml() {
        let p = sample();
        let text = p.to_toml_string();
        assert!(text.contains("format = \"fingertrack-profile\""), "{text}");
        assert!(text.contains("version = 1"));
        let back = Profile::from_toml_str(&text).unwrap();
        let (a, b) = (&p.hands[0], &back.hands[0]);
        assert_eq!(a.name, b.name);
        assert_eq!(a.long_fingers[0].geometry.lengths, b.long_fingers[0].geometry.lengths);
        assert!(a.hand_in_target.rotation.abs_diff_eq(b.hand_in_target.rotation, 1e-12));
        assert!((a.long_fingers[0].geometry.thumbward - b.long_fingers[0].geometry.thumbward).length() < 1e-12);
        assert_eq!(a.thumb, b.thumb);
    }

    #[test]
    fn rejects_wrong_files_with_a_reason() {
        let text = sample().to_toml_string();
        let e = Profile::from_toml_str(&text.replace("version = 1", "version = 9")).unwrap_err();
        assert!(e.0.contains("newer"), "{e}");
        let e = Profile::from_toml_str("[[hand]]\nname = \"x\"").unwrap_err();
        assert!(e.0.contains("not a fingertrack profile"), "{e}");
        let e = Profile::from_toml_str(&text.replace("lengths_mm = [45.0", "lengths_mm = [-45.0")).unwrap_err();
        assert!(e.0.contains("lengths"), "{e}");
        let e = Profile::from_toml_str(&text.replace("law = \"paper\"", "law = \"constant\"\nratio = 0.0")).unwrap_err();
        assert!(e.0.contains("positive"), "{e}");
    }

    /// A profile as the first release wrote it (version 1, before per-finger planes and measured
    /// thumb links, which need no new fields: `up` per finger and the thumb's three `lengths_mm`
    /// were already there) still loads, with the common up vector and the equal thumb links it holds.
    #[test]
    fn loads_a_version_1_profile() {
        let v1 = r#"format = "fingertrack-profile"
version = 1
note = "written by fingertrack calibrate; geometry in hand coordinates (mm), frame in target coordinates"

[[hand]]
name = "right"
side = "right"
target = 0
up_conditioning = 0.05

[hand.coupling]
law = "paper"

[hand.frame]
origin_mm = [30.0, -10.0, -25.0]
x = [1.0, 0.0, 0.0]
y = [0.0, 1.0, 0.0]
z = [0.0, 0.0, 1.0]

[hand.thumb]
cmc_mm = [-45.0, 28.0, -20.0]
lengths_mm = [36.0, 36.0, 26.0]
tip_offset_mm = 6.0
nail_mm = [10.0, 7.0]
plane_normal = [0.0, 0.6, 0.8]
tip_radius_mm = 10.0

[hand.thumb.quality]
samples = 360
arc_deg = 55.0
rms_mm = 0.3

[[hand.finger]]
name = "index"
mcp_mm = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
neutral = [1.0, 0.0, 0.0]
lengths_mm = [37.0, 23.0, 14.0]
tip_offset_mm = 6.0
tip_radius_mm = 8.0
straight_distance_mm = 80.0

[hand.finger.quality]
samples = 480
arc_deg = 85.0
rms_mm = 0.26
"#;
        let p = Profile::from_toml_str(v1).unwrap();
        let h = &p.hands[0];
        let index = h.long_finger(Finger::Index).unwrap();
        assert_eq!(index.geometry.up, DVec3::Z);
        assert_eq!(index.geometry.lengths, [37.0, 23.0, 14.0]);
        // Right hand: thumbward = z × x = +y.
        assert!(index.geometry.thumbward.abs_diff_eq(DVec3::Y, 1e-15));
        let t = h.thumb.unwrap();
        assert_eq!(t.geometry.lengths, [36.0, 36.0, 26.0]);
        assert_eq!(t.geometry.plane_normal, DVec3::new(0.0, 0.6, 0.8));
        assert_eq!(h.hand_in_target.translation, DVec3::new(30.0, -10.0, -25.0));
        assert_eq!(h.coupling, Coupling::Paper);
        // No per-finger coupling key: the finger uses the hand's.
        assert_eq!(index.coupling, None);
        assert_eq!(index.coupling_or(h.coupling), Coupling::Paper);
        // Written back it is still version 1 and reads back the same.
        let again = Profile::from_toml_str(&p.to_toml_string()).unwrap();
        assert_eq!(again, p);
    }

    /// Per-finger up vectors (each long finger's own bending plane) and unequal thumb links survive
    /// a round trip.
    #[test]
    fn per_finger_planes_and_thumb_links_round_trip() {
        let mut p = sample();
        let tilt = 3.0f64.to_radians();
        let up = DVec3::new(0.0, -tilt.sin(), tilt.cos());
        let g = p.hands[0].long_fingers[0].geometry;
        p.hands[0].long_fingers[0].geometry = LongFingerGeometry::new(g.mcp, up, DVec3::X, 1.0, g.lengths, g.tip_offset);
        if let Some(t) = p.hands[0].thumb.as_mut() {
            t.geometry.lengths = [44.0, 27.5, 26.0];
        }
        let back = Profile::from_toml_str(&p.to_toml_string()).unwrap();
        assert!((back.hands[0].long_fingers[0].geometry.up.angle_between(DVec3::Z) - tilt).abs() < 1e-9);
        assert_eq!(back.hands[0].thumb.unwrap().geometry.lengths, [44.0, 27.5, 26.0]);
    }

    /// A finger's own DIP/PIP coupling round-trips as an optional key, is validated on
    /// reading, and a finger without it writes no key (so older readers still read such files).
    #[test]
    fn per_finger_coupling_round_trips() {
        let mut p = sample();
        let plain = p.to_toml_string();
        assert!(!plain.contains("[hand.finger.coupling]"), "{plain}");
        let q = Coupling::Quadratic { c0: 0.9, c1: 0.4, c2: 1.1 };
        p.hands[0].long_fingers[0].coupling = Some(q);
        let text = p.to_toml_string();
        assert!(text.contains("[hand.finger.coupling]"), "{text}");
        let back = Profile::from_toml_str(&text).unwrap();
        assert_eq!(back.hands[0].long_fingers[0].coupling, Some(q));
        assert_eq!(back.hands[0].long_fingers[0].coupling_or(Coupling::Paper), q);
        let bad = text.replace("c0 = 0.9", "c0 = -3.0");
        let e = Profile::from_toml_str(&bad).unwrap_err();
        assert!(e.0.contains("finger middle: coupling"), "{e}");
        // An onset law, with and without its DIP limit.
        for q in [Coupling::Onset { ratio: 0.6, onset_deg: 18.0, limit_deg: Some(80.0) }, Coupling::Onset { ratio: 0.6, onset_deg: 18.0, limit_deg: None }] {
            p.hands[0].long_fingers[0].coupling = Some(q);
            let text = p.to_toml_string();
            assert!(text.contains("law = \"onset\"") && text.contains("onset_deg = 18.0"), "{text}");
            assert_eq!(Profile::from_toml_str(&text).unwrap().hands[0].long_fingers[0].coupling, Some(q));
        }
        let e = Profile::from_toml_str(&p.to_toml_string().replace("onset_deg = 18.0", "onset_deg = 120.0")).unwrap_err();
        assert!(e.0.contains("finger middle: coupling") && e.0.contains("onset"), "{e}");
    }
}
