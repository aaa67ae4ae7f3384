//! Names of the hand's parts as the interfaces spell them: fingers, markers and sides.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A digit of the hand, in the order of every interface: thumb, index, middle, ring, little.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Finger {
    Thumb,
    Index,
    Middle,
    Ring,
    Little,
}

impl Finger {
    /// All five, in interface order.
    pub const ALL: [Finger; 5] = [Finger::Thumb, Finger::Index, Finger::Middle, Finger::Ring, Finger::Little];
    /// The four long fingers, in interface order.
    pub const LONG: [Finger; 4] = [Finger::Index, Finger::Middle, Finger::Ring, Finger::Little];

    /// Position in [`Finger::ALL`] (thumb 0 … little 4).
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }

    /// Position among the long fingers (index 0 … little 3); `None` for the thumb.
    pub fn long_index(self) -> Option<usize> {
        match self {
            Finger::Thumb => None,
            f => Some(f as usize - 1),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Finger::Thumb => "thumb",
            Finger::Index => "index",
            Finger::Middle => "middle",
            Finger::Ring => "ring",
            Finger::Little => "little",
        }
    }

    pub fn from_name(name: &str) -> Option<Finger> {
        Finger::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The tip marker of this finger.
    pub fn tip_marker(self) -> MarkerSite {
        match self {
            Finger::Thumb => MarkerSite::ThumbTip,
            Finger::Index => MarkerSite::Index,
            Finger::Middle => MarkerSite::Middle,
            Finger::Ring => MarkerSite::Ring,
            Finger::Little => MarkerSite::Little,
        }
    }

    /// A plausible finger-tip radius (mm) used until it is calibrated: half the typical thickness of
    /// the distal pad. It sets the DTrack `gl` tip-sphere centre and radius.
    pub fn default_tip_radius_mm(self) -> f64 {
        match self {
            Finger::Thumb => 10.0,
            Finger::Index => 8.0,
            Finger::Middle => 8.0,
            Finger::Ring => 7.5,
            Finger::Little => 7.0,
        }
    }
}

impl fmt::Display for Finger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A marker site: the place on a finger where a marker is strapped, one per finger tip and a second
/// on the thumb nail. (An unlabelled measured point is a `Marker`; identification gives it a site.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerSite {
    ThumbTip,
    ThumbNail,
    Index,
    Middle,
    Ring,
    Little,
}

impl MarkerSite {
    /// All six, in interface order.
    pub const ALL: [MarkerSite; 6] = [
        MarkerSite::ThumbTip,
        MarkerSite::ThumbNail,
        MarkerSite::Index,
        MarkerSite::Middle,
        MarkerSite::Ring,
        MarkerSite::Little,
    ];

    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            MarkerSite::ThumbTip => "thumb_tip",
            MarkerSite::ThumbNail => "thumb_nail",
            MarkerSite::Index => "index",
            MarkerSite::Middle => "middle",
            MarkerSite::Ring => "ring",
            MarkerSite::Little => "little",
        }
    }

    pub fn from_name(name: &str) -> Option<MarkerSite> {
        MarkerSite::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The finger the marker sits on.
    pub fn finger(self) -> Finger {
        match self {
            MarkerSite::ThumbTip | MarkerSite::ThumbNail => Finger::Thumb,
            MarkerSite::Index => Finger::Index,
            MarkerSite::Middle => Finger::Middle,
            MarkerSite::Ring => Finger::Ring,
            MarkerSite::Little => Finger::Little,
        }
    }
}

impl fmt::Display for MarkerSite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// +1 for a right hand, −1 for a left hand: the sign of the thumb side along the hand frame's y
    /// axis (docs/method.md: y = z × x points toward the thumb of a right hand, the little finger of a left).
    pub fn thumbward_sign(self) -> f64 {
        match self {
            Side::Right => 1.0,
            Side::Left => -1.0,
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
