//! Scenario files: the keys of `fingertrack simulate --scenario FILE.toml` (and of its flags,
//! which use the same names with `-` for `_`). Every key is optional; a [`ScenarioSpec`] applies
//! its keys over a base [`Scenario`], each checked, and a bad value is rejected with a
//! [`SpecError`] that names the key.
//!
//! ```toml
//! seed = 7
//! hand = "realistic"        # "model" | "realistic" | "realistic-strapped" (own marker offsets, tip radii)
//! routine = "grasp"         # free pinch fist crossing mixed point grasp flick
//! speed = 1.5               # routine speed factor
//! rate = 120                # Hz
//! duration = 30             # s of tracking
//! calibration_s = 14
//! calibration_thumb_bend_s = 0
//! calibration_curl_s = 0    # DIP hold + finger curl after the thumb bend (phalanx proportions)
//! calibration_contact_s = 0  # s of the contact step (pads pressed on a table, pinches), last
//! calibration_flat_s = 0     # s of the flat-hand hold before the sprawl (the angles' zero pose)
//! side = "left"             # "right" | "left"
//! scale = 0.9               # hand size relative to the adult mean
//! noise = 0.25              # marker noise per axis, mm
//! target_noise_mm = 0.1
//! target_noise_deg = 0.03
//! slots = "thumb_tip,thumb_nail;index,middle;ring,little"   # or [["thumb_tip"], …] or "passive"
//! slot_phase = 0
//! tip_offset_mm = 6.0
//! nail_mm = [10.0, 7.0]
//! room_motion = true
//! faults = "adverse"        # "none" | "adverse"; the rates below override the preset's
//! drop = 0.05               # lost datagrams (fraction of frames)
//! occlude = 0.03            # occluded markers (fraction of lit markers)
//! ghosts = 0.05             # frames with ghost points
//! target_missing = 0.01     # frames without the hand target
//! two_hands = false
//! ```

use crate::anatomy::HandKind;
use crate::faults::Faults;
use crate::routine::Routine;
use crate::simulate::Scenario;
use fingertrack_core::device::{SlotScheduleError, parse_slot_schedule, slot_schedule_from_names};
use fingertrack_core::{MarkerSite, Side};
use serde::Deserialize;

/// A bad key or value: which key, and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpecError {
    /// The key as written in a scenario file (`target_noise_mm`); empty when the file itself does
    /// not parse.
    pub key: String,
    pub message: String,
}

impl SpecError {
    fn new(key: &str, message: impl Into<String>) -> SpecError {
        SpecError { key: key.to_string(), message: message.into() }
    }

    /// The key as a command-line flag (`--target-noise-mm`).
    pub fn flag(&self) -> String {
        format!("--{}", self.key.replace('_', "-"))
    }
}

impl std::fmt::Display for SpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.key.is_empty() { f.write_str(&self.message) } else { write!(f, "{}: {}", self.key, self.message) }
    }
}

impl std::error::Error for SpecError {}

/// A time-slot schedule as written: the command line's text form (`"a,b;c"`, or `"passive"`)
/// or a TOML array of arrays of marker names.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum SlotsSpec {
    Text(String),
    Lists(Vec<Vec<String>>),
}

impl SlotsSpec {
    /// The schedule (read by [`parse_slot_schedule`] and [`slot_schedule_from_names`]; a marker
    /// may be in it once only), or a message naming what is wrong.
    pub fn schedule(&self) -> Result<Vec<Vec<MarkerSite>>, String> {
        let slots = match self {
            SlotsSpec::Text(t) => parse_slot_schedule(t.trim()),
            SlotsSpec::Lists(l) => slot_schedule_from_names(l),
        }
        .map_err(|e| match e {
            SlotScheduleError::UnknownMarker(name) => format!("unknown marker {name:?} (expected {})", MarkerSite::ALL.map(|m| m.name()).join(", ")),
            SlotScheduleError::EmptySlot => e.to_string(),
        })?;
        for (k, m) in slots.iter().flatten().enumerate() {
            if slots.iter().flatten().take(k).any(|x| x == m) {
                return Err(format!("marker {:?} is in the schedule twice", m.name()));
            }
        }
        if slots.is_empty() {
            return Err("no slots".into());
        }
        Ok(slots)
    }
}

/// Every key of a scenario file, all optional (see the module docs for their meaning).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub seed: Option<u64>,
    pub hand: Option<String>,
    pub routine: Option<String>,
    pub speed: Option<f64>,
    pub rate: Option<f64>,
    pub duration: Option<f64>,
    pub calibration_s: Option<f64>,
    pub calibration_thumb_bend_s: Option<f64>,
    pub calibration_curl_s: Option<f64>,
    pub calibration_contact_s: Option<f64>,
    pub calibration_flat_s: Option<f64>,
    pub side: Option<String>,
    pub scale: Option<f64>,
    pub noise: Option<f64>,
    pub target_noise_mm: Option<f64>,
    pub target_noise_deg: Option<f64>,
    pub slots: Option<SlotsSpec>,
    pub slot_phase: Option<u64>,
    pub tip_offset_mm: Option<f64>,
    pub nail_mm: Option<[f64; 2]>,
    pub room_motion: Option<bool>,
    pub faults: Option<String>,
    pub drop: Option<f64>,
    pub occlude: Option<f64>,
    pub ghosts: Option<f64>,
    pub target_missing: Option<f64>,
    pub two_hands: Option<bool>,
}

/// Checks a number against a range, naming the key.
fn in_range(key: &str, v: f64, lo: f64, hi: f64, unit: &str, lo_open: bool) -> Result<f64, SpecError> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        Ok(v)
    } else {
        let open = if lo_open { "above" } else { "from" };
        Err(SpecError::new(key, format!("{v} is out of range (expected {open} {lo} to {hi}{unit})")))
    }
}

fn fraction(key: &str, v: f64) -> Result<f64, SpecError> {
    if v.is_finite() && (0.0..1.0).contains(&v) { Ok(v) } else { Err(SpecError::new(key, format!("{v} is not a fraction in [0, 1)"))) }
}

impl ScenarioSpec {
    /// Reads a scenario file. Unknown keys and values of the wrong type are errors naming the
    /// key and line (one line of text).
    pub fn from_toml_str(text: &str) -> Result<ScenarioSpec, SpecError> {
        toml::from_str(text).map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            // The key of the line the error points into (at the key or at its value).
            let key = e
                .span()
                .map(|s| {
                    let at = s.start.min(text.len());
                    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
                    let end = text[at..].find('\n').map_or(text.len(), |i| at + i);
                    text[start..end].split('=').next().unwrap_or("").trim().to_string()
                })
                .filter(|k| !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or_default();
            let message = e.message().replace('\n', " ");
            let message = match line {
                Some(l) => format!("line {l}: {message}"),
                None => message,
            };
            SpecError { key, message }
        })
    }

    /// `self` with every key that `over` sets replaced by `over`'s (flags over a file).
    pub fn merged(self, over: ScenarioSpec) -> ScenarioSpec {
        macro_rules! pick {
            ($($f:ident),*) => { ScenarioSpec { $($f: over.$f.or(self.$f)),* } };
        }
        pick!(
            seed, hand, routine, speed, rate, duration, calibration_s, calibration_thumb_bend_s, calibration_curl_s, calibration_contact_s, calibration_flat_s, side, scale, noise, target_noise_mm, target_noise_deg, slots, slot_phase,
            tip_offset_mm, nail_mm, room_motion, faults, drop, occlude, ghosts, target_missing, two_hands
        )
    }

    /// Whether two hands are asked for (`two_hands`, default false).
    pub fn two_hands(&self) -> bool {
        self.two_hands.unwrap_or(false)
    }

    /// `base` with every key set here applied, each checked: rate 10–1000 Hz, duration up to
    /// 3600 s, calibration 1–600 s, thumb bending and contact step 0–600 s each, speed up to 10, scale 0.5–2, noises 0–10 mm and 0–5°, tip
    /// offset 0–30 mm, nail marker 0–40 mm along and 0–20 mm above (not both 0), fault rates in
    /// [0, 1). The first bad key is the error.
    pub fn apply(&self, base: Scenario) -> Result<Scenario, SpecError> {
        let mut s = base;
        if let Some(v) = self.seed {
            s.seed = v;
        }
        if let Some(v) = &self.hand {
            s.hand = HandKind::from_name(v).ok_or_else(|| SpecError::new("hand", format!("{v:?} is not a hand kind (expected model, realistic or realistic-strapped)")))?;
        }
        if let Some(v) = &self.routine {
            s.routine = Routine::from_name(v).ok_or_else(|| {
                SpecError::new("routine", format!("{v:?} is not a routine (expected {})", Routine::ALL.map(|r| r.name()).join(", ")))
            })?;
        }
        if let Some(v) = self.speed {
            s.speed = in_range("speed", v, 0.0, 10.0, "", true)?;
        }
        if let Some(v) = self.rate {
            s.rate_hz = in_range("rate", v, 10.0, 1000.0, " Hz", false)?;
        }
        if let Some(v) = self.duration {
            s.tracking_s = in_range("duration", v, 0.0, 3600.0, " s", true)?;
        }
        if let Some(v) = self.calibration_s {
            s.calibration_s = in_range("calibration_s", v, 1.0, 600.0, " s", false)?;
        }
        if let Some(v) = self.calibration_thumb_bend_s {
            s.calibration_thumb_bend_s = in_range("calibration_thumb_bend_s", v, 0.0, 600.0, " s", false)?;
        }
        if let Some(v) = self.calibration_curl_s {
            s.calibration_curl_s = in_range("calibration_curl_s", v, 0.0, 600.0, " s", false)?;
        }
        if let Some(v) = self.calibration_contact_s {
            s.calibration_contact_s = in_range("calibration_contact_s", v, 0.0, 600.0, " s", false)?;
        }
        if let Some(v) = self.calibration_flat_s {
            s.calibration_flat_s = in_range("calibration_flat_s", v, 0.0, 60.0, " s", false)?;
        }
        if let Some(v) = &self.side {
            s.side = match v.as_str() {
                "right" => Side::Right,
                "left" => Side::Left,
                other => return Err(SpecError::new("side", format!("{other:?} is not a side (expected right or left)"))),
            };
        }
        if let Some(v) = self.scale {
            s.scale = in_range("scale", v, 0.5, 2.0, "", false)?;
        }
        if let Some(v) = self.noise {
            s.marker_noise_mm = in_range("noise", v, 0.0, 10.0, " mm", false)?;
        }
        if let Some(v) = self.target_noise_mm {
            s.target_noise_mm = in_range("target_noise_mm", v, 0.0, 10.0, " mm", false)?;
        }
        if let Some(v) = self.target_noise_deg {
            s.target_noise_deg = in_range("target_noise_deg", v, 0.0, 5.0, "°", false)?;
        }
        if let Some(v) = &self.slots {
            s.slots = v.schedule().map_err(|m| SpecError::new("slots", m))?;
        }
        if let Some(v) = self.slot_phase {
            s.slot_phase = v;
        }
        if let Some(v) = self.tip_offset_mm {
            s.tip_offset_mm = in_range("tip_offset_mm", v, 0.0, 30.0, " mm", false)?;
        }
        if let Some([along, above]) = self.nail_mm {
            in_range("nail_mm", along, 0.0, 40.0, " mm along", false)?;
            in_range("nail_mm", above, 0.0, 20.0, " mm above", false)?;
            if along == 0.0 && above == 0.0 {
                return Err(SpecError::new("nail_mm", "[0, 0] puts the nail marker on the IP joint's axis: give it an offset"));
            }
            s.thumb_nail_mm = [along, above];
        }
        if let Some(v) = self.room_motion {
            s.room_motion = v;
        }
        if let Some(v) = &self.faults {
            s.faults = match v.as_str() {
                "none" => Faults::default(),
                // "issue3": the preset's former name, still read.
                "adverse" | "issue3" => Faults::adverse(),
                other => return Err(SpecError::new("faults", format!("{other:?} is not a fault preset (expected none or adverse)"))),
            };
        }
        if let Some(v) = self.drop {
            s.faults.datagram_loss = fraction("drop", v)?;
        }
        if let Some(v) = self.occlude {
            s.faults.marker_occlusion = fraction("occlude", v)?;
        }
        if let Some(v) = self.ghosts {
            s.faults.ghost_frames = fraction("ghosts", v)?;
        }
        if let Some(v) = self.target_missing {
            s.faults.target_missing = fraction("target_missing", v)?;
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_sets_what_it_names_and_flags_win() {
        let file = ScenarioSpec::from_toml_str(
            "seed = 9\nhand = \"realistic\"\nroutine = \"grasp\"\nrate = 200\nnail_mm = [9.0, 6.5]\nfaults = \"adverse\"\ndrop = 0.1\nslots = [[\"thumb_tip\", \"index\"], [\"thumb_nail\", \"middle\", \"ring\", \"little\"]]\n",
        )
        .unwrap();
        let flags = ScenarioSpec { rate: Some(90.0), ..ScenarioSpec::default() };
        let s = file.clone().merged(flags).apply(Scenario::default()).unwrap();
        assert_eq!(s.seed, 9);
        assert_eq!(s.rate_hz, 90.0);
        assert_eq!(s.routine, Routine::Grasp);
        assert!(matches!(s.hand, HandKind::Realistic(_)));
        assert_eq!(s.thumb_nail_mm, [9.0, 6.5]);
        assert_eq!(s.slots.len(), 2);
        assert_eq!(s.slots[0], vec![MarkerSite::ThumbTip, MarkerSite::Index]);
        // The preset, then the rate that overrides it.
        assert_eq!(s.faults.datagram_loss, 0.1);
        assert_eq!(s.faults.marker_occlusion, Faults::adverse().marker_occlusion);
        // Unset keys keep the base.
        assert_eq!(s.tip_offset_mm, Scenario::default().tip_offset_mm);
        assert_eq!(file.apply(Scenario::default()).unwrap().rate_hz, 200.0);
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        let e = ScenarioSpec::from_toml_str("seed = 1\nspeeed = 2\n").unwrap_err();
        assert_eq!(e.key, "speeed");
        assert!(e.message.contains("line 2") && e.message.contains("unknown field"), "{e}");
        let e = ScenarioSpec::from_toml_str("rate = \"fast\"\n").unwrap_err();
        assert_eq!(e.key, "rate", "{e}");
        let bad = |spec: ScenarioSpec| spec.apply(Scenario::default()).unwrap_err();
        assert_eq!(bad(ScenarioSpec { rate: Some(5.0), ..Default::default() }).key, "rate");
        assert_eq!(bad(ScenarioSpec { speed: Some(0.0), ..Default::default() }).key, "speed");
        assert_eq!(bad(ScenarioSpec { hand: Some("robot".into()), ..Default::default() }).flag(), "--hand");
        let e = bad(ScenarioSpec { routine: Some("juggle".into()), ..Default::default() });
        assert!(e.message.contains("flick"), "{e}");
        assert_eq!(bad(ScenarioSpec { drop: Some(1.0), ..Default::default() }).key, "drop");
        assert_eq!(bad(ScenarioSpec { calibration_curl_s: Some(-1.0), ..Default::default() }).flag(), "--calibration-curl-s");
        let curl = ScenarioSpec::from_toml_str("calibration_curl_s = 40
").unwrap().apply(Scenario::default()).unwrap();
        assert_eq!(curl.calibration_curl_s, 40.0);
        assert_eq!(bad(ScenarioSpec { target_noise_deg: Some(f64::NAN), ..Default::default() }).flag(), "--target-noise-deg");
        let e = bad(ScenarioSpec { slots: Some(SlotsSpec::Text("index;index".into())), ..Default::default() });
        assert!(e.key == "slots" && e.message.contains("twice"), "{e}");
        let e = bad(ScenarioSpec { slots: Some(SlotsSpec::Text("index;pinky".into())), ..Default::default() });
        assert!(e.message.contains("pinky"), "{e}");
        assert_eq!(bad(ScenarioSpec { nail_mm: Some([0.0, 0.0]), ..Default::default() }).key, "nail_mm");
    }
}
