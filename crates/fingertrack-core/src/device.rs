//! The device file (docs/device.md): what is strapped on which hand, and the time-slot schedule.
//!
//! ```
//! let device = fingertrack_core::device::DeviceConfig::from_toml_str(r#"
//! [[hand]]
//! name = "right"
//! side = "right"
//! target = 0
//! fingers = ["thumb", "index", "middle", "ring", "little"]
//! tip_offset_mm = 6.0
//! thumb_nail_mm = [10.0, 7.0]
//! slots = [["thumb_tip"], ["thumb_nail"], ["index"], ["middle"], ["ring"], ["little"]]
//! slot_phase = 0
//! "#).unwrap();
//! assert_eq!(device.hands[0].slot_of_frame(7), 1); // (7 + 0) mod 6
//! ```

use crate::anatomy::{Finger, MarkerSite, Side};
use serde::Deserialize;
use std::fmt;

/// Everything the tracker is told about the hands before it sees data.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceConfig {
    pub hands: Vec<HandDevice>,
    /// The tracking system's frame rate (Hz), top-level key `frame_rate_hz` (optional): the
    /// nominal rate announced by the LSL output.
    pub frame_rate_hz: Option<f64>,
    /// How a live stream of another mocap system (QTM, NatNet) is converted (`[stream]`).
    pub stream: StreamSettings,
}

/// The optional `[stream]` table: units and up axis of a QTM or NatNet stream, overriding each
/// protocol's default (QTM: mm; NatNet: metres; both: the room kept as sent).
///
/// ```toml
/// [stream]
/// up_axis = "y"     # the stream's room is y-up: turn it to z-up (x kept, y → z, z → −y)
/// unit_mm = 1000.0  # one stream length unit in mm
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StreamSettings {
    /// `Some(true)`: the stream is y-up and is turned to z-up; `Some(false)`: kept as sent.
    pub y_up: Option<bool>,
    /// One length unit of the stream in mm.
    pub unit_mm: Option<f64>,
}

/// One tracked hand: its target, its fingers, its markers and their time slots.
#[derive(Clone, Debug, PartialEq)]
pub struct HandDevice {
    pub name: String,
    pub side: Side,
    /// Id of the hand target in the `6d` lines.
    pub target: u32,
    /// Tracked fingers, in interface order.
    pub fingers: Vec<Finger>,
    /// Every tip marker's centre lies this far ahead of the finger tip on the outer phalanx axis (mm).
    pub tip_offset_mm: f64,
    /// Thumb nail marker: `[along the outer phalanx from the IP joint, above its axis]` (mm).
    pub thumb_nail_mm: [f64; 2],
    /// The time-division schedule: frame `fr n` lights `slots[(n + slot_phase) mod len]`.
    pub slots: Vec<Vec<MarkerSite>>,
    pub slot_phase: u64,
    /// The hand's rigid body by its name in a QTM or NatNet stream (`rigid_body`); without it,
    /// the body whose index (QTM) or streaming id (NatNet) equals `target`.
    pub rigid_body: Option<String>,
    /// Labelled markers of a QTM or NatNet stream taken as this hand's marker points
    /// (`labelled_markers = { index = "R_IndexTip", … }`), by marker.
    pub labelled_markers: Vec<(MarkerSite, String)>,
}

impl HandDevice {
    /// The markers this hand wears, in interface order.
    pub fn markers(&self) -> Vec<MarkerSite> {
        let mut m: Vec<MarkerSite> = self.slots.iter().flatten().copied().collect();
        m.sort();
        m
    }

    pub fn has_finger(&self, finger: Finger) -> bool {
        self.fingers.contains(&finger)
    }

    /// Index of the slot lit in frame `fr n`.
    pub fn slot_of_frame(&self, frame: u64) -> usize {
        slot_of_frame(frame, self.slot_phase, self.slots.len())
    }

    /// Markers lit in frame `fr n`.
    pub fn lit_markers(&self, frame: u64) -> &[MarkerSite] {
        &self.slots[self.slot_of_frame(frame)]
    }

    /// True when the schedule lights the thumb's nail marker (needed to calibrate and solve the thumb).
    pub fn has_thumb_nail(&self) -> bool {
        self.slots.iter().flatten().any(|m| *m == MarkerSite::ThumbNail)
    }

    /// True when one slot holds every marker: passive markers, all visible every frame.
    pub fn is_passive(&self) -> bool {
        self.slots.len() == 1
    }
}

/// A device file that cannot be used, with the key that is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceError {
    pub key: String,
    pub message: String,
}

impl fmt::Display for DeviceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "device file: {}: {}", self.key, self.message)
    }
}

impl std::error::Error for DeviceError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDevice {
    frame_rate_hz: Option<f64>,
    hand: Option<Vec<RawHand>>,
    stream: Option<RawStream>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStream {
    up_axis: Option<String>,
    unit_mm: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHand {
    name: String,
    side: String,
    target: i64,
    fingers: Vec<String>,
    tip_offset_mm: Option<f64>,
    thumb_nail_mm: Option<Vec<f64>>,
    slots: Vec<Vec<String>>,
    slot_phase: Option<i64>,
    rigid_body: Option<String>,
    labelled_markers: Option<std::collections::BTreeMap<String, String>>,
}

fn err(key: impl Into<String>, message: impl Into<String>) -> DeviceError {
    DeviceError { key: key.into(), message: message.into() }
}

impl DeviceConfig {
    /// Parse and validate a device file. Every problem names its key, e.g.
    /// `hand[0].fingers[2]: unknown finger "pinky" (expected thumb, index, middle, ring or little)`.
    pub fn from_toml_str(text: &str) -> Result<DeviceConfig, DeviceError> {
        let raw: RawDevice = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let key = match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].lines().count().max(1);
                    format!("line {line}")
                }
                None => "file".to_string(),
            };
            err(key, msg)
        })?;
        let raw_hands = raw.hand.ok_or_else(|| err("hand", "no [[hand]] table: the file must describe at least one hand"))?;
        if raw_hands.is_empty() {
            return Err(err("hand", "no [[hand]] table: the file must describe at least one hand"));
        }
        let mut hands = Vec::with_capacity(raw_hands.len());
        for (i, h) in raw_hands.into_iter().enumerate() {
            hands.push(validate_hand(i, h)?);
        }
        for i in 0..hands.len() {
            for j in 0..i {
                if hands[i].name == hands[j].name {
                    return Err(err(format!("hand[{i}].name"), format!("duplicate hand name {:?} (also hand[{j}])", hands[i].name)));
                }
                if hands[i].rigid_body.is_some() && hands[i].rigid_body == hands[j].rigid_body {
                    return Err(err(
                        format!("hand[{i}].rigid_body"),
                        format!("duplicate rigid body {:?} (also used by hand[{j}] {:?})", hands[i].rigid_body.as_deref().unwrap_or(""), hands[j].name),
                    ));
                }
                if hands[i].target == hands[j].target {
                    return Err(err(
                        format!("hand[{i}].target"),
                        format!("duplicate target {} (also used by hand[{j}] {:?})", hands[i].target, hands[j].name),
                    ));
                }
            }
        }
        if let Some(r) = raw.frame_rate_hz
            && !(r.is_finite() && r > 0.0 && r <= 10_000.0)
        {
            return Err(err("frame_rate_hz", format!("{r} is not a frame rate (above 0, at most 10000 Hz)")));
        }
        let stream = match raw.stream {
            None => StreamSettings::default(),
            Some(r) => StreamSettings {
                y_up: match r.up_axis.as_deref() {
                    None => None,
                    Some("y") => Some(true),
                    Some("z") => Some(false),
                    Some(other) => return Err(err("stream.up_axis", format!("{other:?} is not an up axis (expected \"y\" or \"z\")"))),
                },
                unit_mm: match r.unit_mm {
                    None => None,
                    Some(u) if u.is_finite() && u > 0.0 => Some(u),
                    Some(u) => return Err(err("stream.unit_mm", format!("{u} is not a length in mm (above 0)"))),
                },
            },
        };
        Ok(DeviceConfig { hands, frame_rate_hz: raw.frame_rate_hz, stream })
    }

    /// The hand with this name.
    pub fn hand(&self, name: &str) -> Option<&HandDevice> {
        self.hands.iter().find(|h| h.name == name)
    }
}

fn validate_hand(i: usize, h: RawHand) -> Result<HandDevice, DeviceError> {
    let k = |key: &str| format!("hand[{i}].{key}");
    if h.name.trim().is_empty() {
        return Err(err(k("name"), "must not be empty"));
    }
    let side = match h.side.as_str() {
        "right" => Side::Right,
        "left" => Side::Left,
        other => return Err(err(k("side"), format!("{other:?} is not a side (expected \"right\" or \"left\")"))),
    };
    let target = u32::try_from(h.target).map_err(|_| err(k("target"), format!("{} is not a body id (0 or more)", h.target)))?;
    let mut fingers = Vec::new();
    for (j, name) in h.fingers.iter().enumerate() {
        let f = Finger::from_name(name).ok_or_else(|| {
            err(format!("hand[{i}].fingers[{j}]"), format!("unknown finger {name:?} (expected thumb, index, middle, ring or little)"))
        })?;
        if fingers.contains(&f) {
            return Err(err(format!("hand[{i}].fingers[{j}]"), format!("finger {name:?} listed twice")));
        }
        fingers.push(f);
    }
    if fingers.is_empty() {
        return Err(err(k("fingers"), "no fingers listed"));
    }
    fingers.sort();
    let tip_offset_mm = h.tip_offset_mm.unwrap_or(6.0);
    if !tip_offset_mm.is_finite() || !(0.0..=30.0).contains(&tip_offset_mm) {
        return Err(err(k("tip_offset_mm"), format!("{tip_offset_mm} mm is not a plausible marker offset (0 to 30 mm)")));
    }
    let thumb_nail_mm = match h.thumb_nail_mm {
        None => [10.0, 7.0],
        Some(v) => {
            if v.len() != 2 {
                return Err(err(k("thumb_nail_mm"), format!("expected [along, above], got {} numbers", v.len())));
            }
            if v.iter().any(|x| !x.is_finite()) || v[0] < 0.0 || v[1] <= 0.0 || v[0] > 40.0 || v[1] > 30.0 {
                return Err(err(
                    k("thumb_nail_mm"),
                    format!("[{}, {}] is not a plausible nail marker placement (along 0–40 mm, above 0–30 mm, above > 0)", v[0], v[1]),
                ));
            }
            [v[0], v[1]]
        }
    };
    if h.slots.is_empty() {
        return Err(err(k("slots"), "the schedule has no slots"));
    }
    let mut slots = Vec::with_capacity(h.slots.len());
    let mut seen: Vec<MarkerSite> = Vec::new();
    for (s, slot) in h.slots.iter().enumerate() {
        if slot.is_empty() {
            return Err(err(format!("hand[{i}].slots[{s}]"), "empty slot (every slot must light at least one marker)"));
        }
        let mut markers = Vec::with_capacity(slot.len());
        for (j, name) in slot.iter().enumerate() {
            let key = format!("hand[{i}].slots[{s}][{j}]");
            let m = MarkerSite::from_name(name).ok_or_else(|| {
                err(key.clone(), format!("unknown marker {name:?} (expected thumb_tip, thumb_nail, index, middle, ring or little)"))
            })?;
            if !fingers.contains(&m.finger()) {
                return Err(err(key, format!("marker {name:?} belongs to the {} but that finger is not in `fingers`", m.finger())));
            }
            if seen.contains(&m) {
                return Err(err(key, format!("marker {name:?} appears more than once in the schedule")));
            }
            seen.push(m);
            markers.push(m);
        }
        slots.push(markers);
    }
    for f in &fingers {
        for m in required_markers(*f) {
            if !seen.contains(&m) {
                return Err(err(k("slots"), format!("marker {:?} of the {} is missing from the schedule", m.name(), f)));
            }
        }
    }
    let slot_phase = match h.slot_phase {
        None => 0,
        Some(p) if p >= 0 => p as u64,
        Some(p) => return Err(err(k("slot_phase"), format!("{p} is negative"))),
    };
    if let Some(name) = &h.rigid_body
        && name.trim().is_empty()
    {
        return Err(err(k("rigid_body"), "must not be empty"));
    }
    let mut labelled_markers = Vec::new();
    for (marker, label) in h.labelled_markers.unwrap_or_default() {
        let key = format!("hand[{i}].labelled_markers.{marker}");
        let m = MarkerSite::from_name(&marker)
            .ok_or_else(|| err(key.clone(), format!("unknown marker {marker:?} (expected thumb_tip, thumb_nail, index, middle, ring or little)")))?;
        if !seen.contains(&m) {
            return Err(err(key, format!("marker {marker:?} is not in this hand's schedule")));
        }
        if label.trim().is_empty() {
            return Err(err(key, "the label must not be empty"));
        }
        labelled_markers.push((m, label));
    }
    Ok(HandDevice { name: h.name, side, target, fingers, tip_offset_mm, thumb_nail_mm, slots, slot_phase, rigid_body: h.rigid_body, labelled_markers })
}

/// Why a slot schedule written as text could not be read ([`parse_slot_schedule`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SlotScheduleError {
    /// A name that is not a marker site.
    UnknownMarker(String),
    /// A slot that lights no marker.
    EmptySlot,
}

impl fmt::Display for SlotScheduleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SlotScheduleError::UnknownMarker(name) => write!(f, "unknown marker {name:?}"),
            SlotScheduleError::EmptySlot => f.write_str("empty slot"),
        }
    }
}

impl std::error::Error for SlotScheduleError {}

/// The slot lit in frame `fr n` of a schedule of `slot_count` slots started at `slot_phase`:
/// `(n + slot_phase) mod slot_count` (the sum wraps).
pub fn slot_of_frame(frame: u64, slot_phase: u64, slot_count: usize) -> usize {
    (frame.wrapping_add(slot_phase) % slot_count as u64) as usize
}

/// Reads a slot schedule written on one line: slots separated by `;`, the marker sites of a slot
/// by `,` (`"thumb_tip,thumb_nail;index,middle;ring,little"`), or `passive` for one slot holding
/// every marker site.
pub fn parse_slot_schedule(s: &str) -> Result<Vec<Vec<MarkerSite>>, SlotScheduleError> {
    if s == "passive" {
        return Ok(vec![MarkerSite::ALL.to_vec()]);
    }
    slot_schedule_from_names(s.split(';').map(|slot| slot.split(',').map(str::trim).filter(|n| !n.is_empty())))
}

/// Reads a slot schedule given as the marker-site names of each slot, in order.
pub fn slot_schedule_from_names<N: AsRef<str>>(
    slots: impl IntoIterator<Item = impl IntoIterator<Item = N>>,
) -> Result<Vec<Vec<MarkerSite>>, SlotScheduleError> {
    let mut schedule = Vec::new();
    for slot in slots {
        let mut v = Vec::new();
        for name in slot {
            let name = name.as_ref();
            v.push(MarkerSite::from_name(name).ok_or_else(|| SlotScheduleError::UnknownMarker(name.to_string()))?);
        }
        if v.is_empty() {
            return Err(SlotScheduleError::EmptySlot);
        }
        schedule.push(v);
    }
    Ok(schedule)
}

/// The markers a finger needs in the schedule: its tip marker. The thumb's nail marker is
/// optional: without it the thumb's tip marker is identified and counted, but the thumb cannot
/// be calibrated or solved (its kinematics need both markers), so it is reported `lost`.
pub fn required_markers(finger: Finger) -> Vec<MarkerSite> {
    vec![finger.tip_marker()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[[hand]]
name = "right"
side = "right"
target = 0
fingers = ["thumb", "index", "middle", "ring", "little"]
tip_offset_mm = 6.0
thumb_nail_mm = [10.0, 7.0]
slots = [["thumb_tip"], ["thumb_nail"], ["index"], ["middle"], ["ring"], ["little"]]
slot_phase = 0
"#;

    #[test]
    fn reads_the_interface_example() {
        let d = DeviceConfig::from_toml_str(GOOD).unwrap();
        let h = &d.hands[0];
        assert_eq!(h.side, Side::Right);
        assert_eq!(h.fingers.len(), 5);
        assert_eq!(h.slots.len(), 6);
        assert_eq!(h.lit_markers(2), &[MarkerSite::Index]);
        assert_eq!(h.lit_markers(6), &[MarkerSite::ThumbTip]);
        assert_eq!(h.thumb_nail_mm, [10.0, 7.0]);
        assert!(!h.is_passive());
    }

    #[test]
    fn slot_phase_shifts_the_schedule() {
        let d = DeviceConfig::from_toml_str(&GOOD.replace("slot_phase = 0", "slot_phase = 4")).unwrap();
        // frame 0 lights slots[(0 + 4) mod 6] = ring
        assert_eq!(d.hands[0].lit_markers(0), &[MarkerSite::Ring]);
        assert_eq!(d.hands[0].lit_markers(4), &[MarkerSite::Index]); // (4 + 4) mod 6 = 2
    }

    #[test]
    fn the_frame_rate_is_optional_and_checked() {
        assert_eq!(DeviceConfig::from_toml_str(GOOD).unwrap().frame_rate_hz, None);
        let with = |r: &str| DeviceConfig::from_toml_str(&format!("frame_rate_hz = {r}\n{GOOD}"));
        assert_eq!(with("300.0").unwrap().frame_rate_hz, Some(300.0));
        assert_eq!(with("0.0").unwrap_err().key, "frame_rate_hz");
        assert_eq!(with("-60.0").unwrap_err().key, "frame_rate_hz");
    }

    fn error_of(text: &str) -> DeviceError {
        DeviceConfig::from_toml_str(text).unwrap_err()
    }

    #[test]
    fn rejects_unknown_finger_naming_the_key() {
        let e = error_of(&GOOD.replace("\"ring\", \"little\"]\ntip", "\"ring\", \"pinky\"]\ntip"));
        assert_eq!(e.key, "hand[0].fingers[4]");
        assert!(e.message.contains("pinky"), "{e}");
    }

    #[test]
    fn the_thumb_nail_marker_is_optional() {
        let d = DeviceConfig::from_toml_str(&GOOD.replace("[\"thumb_nail\"], ", "")).unwrap();
        assert!(!d.hands[0].has_thumb_nail());
        assert_eq!(d.hands[0].slots.len(), 5);
        assert!(DeviceConfig::from_toml_str(GOOD).unwrap().hands[0].has_thumb_nail());
        let e = error_of(&GOOD.replace("[\"thumb_tip\"], ", ""));
        assert!(e.message.contains("thumb_tip"), "{e}");
    }

    #[test]
    fn rejects_marker_missing_from_schedule() {
        let e = error_of(&GOOD.replace(", [\"little\"]]", "]"));
        assert_eq!(e.key, "hand[0].slots");
        assert!(e.message.contains("little"), "{e}");
    }

    #[test]
    fn rejects_marker_of_an_untracked_finger() {
        let text = GOOD.replace("\"thumb\", \"index\", \"middle\", \"ring\", \"little\"", "\"thumb\", \"index\", \"middle\", \"ring\"");
        let e = error_of(&text);
        assert_eq!(e.key, "hand[0].slots[5][0]");
    }

    #[test]
    fn rejects_duplicate_target_and_name() {
        let two = format!("{GOOD}{}", GOOD.replace("name = \"right\"", "name = \"left\"").replace("side = \"right\"", "side = \"left\""));
        let e = error_of(&two);
        assert_eq!(e.key, "hand[1].target");
        let two = format!("{GOOD}{}", GOOD.replace("target = 0", "target = 1"));
        let e = error_of(&two);
        assert_eq!(e.key, "hand[1].name");
        let ok = format!("{GOOD}{}", GOOD.replace("target = 0", "target = 1").replace("name = \"right\"", "name = \"left\""));
        assert_eq!(DeviceConfig::from_toml_str(&ok).unwrap().hands.len(), 2);
    }

    #[test]
    fn rejects_unknown_keys_and_bad_values() {
        let e = error_of(&GOOD.replace("slot_phase = 0", "slot_phase = 0\ncolour = 3"));
        assert!(e.message.contains("colour"), "{e}");
        let e = error_of(&GOOD.replace("side = \"right\"", "side = \"up\""));
        assert_eq!(e.key, "hand[0].side");
        let e = error_of(&GOOD.replace("tip_offset_mm = 6.0", "tip_offset_mm = -1.0"));
        assert_eq!(e.key, "hand[0].tip_offset_mm");
        let e = error_of(&GOOD.replace("thumb_nail_mm = [10.0, 7.0]", "thumb_nail_mm = [10.0]"));
        assert_eq!(e.key, "hand[0].thumb_nail_mm");
        let e = error_of(&GOOD.replace("[\"thumb_nail\"]", "[\"thumb_nail\", \"index\"]"));
        assert_eq!(e.key, "hand[0].slots[2][0]"); // the second "index"
        let e = error_of("");
        assert_eq!(e.key, "hand");
        let e = error_of("[[hand]]\nname = 3");
        assert!(e.key.starts_with("line"), "{e}");
    }

    #[test]
    fn mocap_stream_keys_are_optional() {
        let d = DeviceConfig::from_toml_str(GOOD).unwrap();
        assert_eq!((d.hands[0].rigid_body.as_deref(), d.hands[0].labelled_markers.len()), (None, 0));
        assert_eq!(d.stream, StreamSettings::default());
        let text = GOOD.replace("target = 0", "target = 0\nrigid_body = \"RightHand\"\nlabelled_markers = { index = \"R_IndexTip\" }")
            + "[stream]\nup_axis = \"y\"\nunit_mm = 1000.0\n";
        let d = DeviceConfig::from_toml_str(&text).unwrap();
        assert_eq!(d.hands[0].rigid_body.as_deref(), Some("RightHand"));
        assert_eq!(d.hands[0].labelled_markers, vec![(MarkerSite::Index, "R_IndexTip".to_string())]);
        assert_eq!(d.stream, StreamSettings { y_up: Some(true), unit_mm: Some(1000.0) });
        let e = error_of(&text.replace("up_axis = \"y\"", "up_axis = \"x\""));
        assert_eq!(e.key, "stream.up_axis");
        let e = error_of(&text.replace("unit_mm = 1000.0", "unit_mm = 0.0"));
        assert_eq!(e.key, "stream.unit_mm");
        let e = error_of(&text.replace("index = ", "pinky = "));
        assert_eq!(e.key, "hand[0].labelled_markers.pinky");
        let e = error_of(&text.replace("\"RightHand\"", "\" \""));
        assert_eq!(e.key, "hand[0].rigid_body");
        let left = GOOD.replace("name = \"right\"", "name = \"left\"").replace("side = \"right\"", "side = \"left\"").replace("target = 0", "target = 1\nrigid_body = \"RightHand\"");
        let e = error_of(&format!("{}{left}", GOOD.replace("target = 0", "target = 0\nrigid_body = \"RightHand\"")));
        assert_eq!(e.key, "hand[1].rigid_body");
    }

    #[test]
    fn passive_schedule() {
        let text = GOOD.replace(
            "slots = [[\"thumb_tip\"], [\"thumb_nail\"], [\"index\"], [\"middle\"], [\"ring\"], [\"little\"]]",
            "slots = [[\"thumb_tip\", \"thumb_nail\", \"index\", \"middle\", \"ring\", \"little\"]]",
        );
        let d = DeviceConfig::from_toml_str(&text).unwrap();
        assert!(d.hands[0].is_passive());
        assert_eq!(d.hands[0].lit_markers(12345).len(), 6);
    }
}
