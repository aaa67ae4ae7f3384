//! One measurement frame of the input stream (`fr`, `ts`, `ts2`, `6dcal`, `6d`, `3d`).

/// One DTrack measurement datagram, as read by [`parse_datagram`](crate::parse_datagram) or
/// written by [`write_frame`](crate::write_frame). Units mm and degrees.
///
/// Reuse one `Frame` for every datagram: [`Frame::clear`] keeps the capacity of its vectors, so
/// once they have grown to the largest frame no more allocation happens.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Frame counter at the sync frequency (`fr`).
    pub number: u64,
    /// Camera-flash time in seconds since 00:00 UTC, µs resolution (`ts`); wraps at midnight.
    pub ts: Option<f64>,
    /// Extended timestamp (`ts2`).
    pub ts2: Option<Ts2>,
    /// Number of calibrated bodies (`6dcal`).
    pub bodies_calibrated: Option<u32>,
    /// Tracked bodies (`6d`), in line order.
    pub bodies: Vec<Body>,
    /// Single markers not belonging to a body (`3d`), in line order.
    pub markers: Vec<Marker>,
}

/// The extended timestamp line `ts2 <unix s> <µs> <latency µs>`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ts2 {
    /// Whole seconds since the Unix epoch.
    pub seconds: u64,
    /// Microseconds within that second.
    pub micros: u32,
    /// Latency from exposure to sending, µs.
    pub latency_us: u64,
}

/// A standard 6-DOF body of a `6d` line: `[id qu][x y z][b0 … b8]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Body id, counted from 0.
    pub id: u32,
    /// Quality; `< 0` means not tracked (such bodies are kept by the reader).
    pub quality: f64,
    /// Position in room coordinates, mm.
    pub position: [f64; 3],
    /// Rotation matrix body → room, column by column: `rotation[0..3]` is the first column.
    pub rotation: [f64; 9],
}

impl Body {
    /// `quality >= 0`: DTrack marks bodies that are not tracked with a negative quality.
    pub fn is_tracked(&self) -> bool {
        self.quality >= 0.0
    }

    /// Matrix element at `row`, `col` (0-based) of the column-major [`Body::rotation`].
    /// Indices above 2 are clamped to 2.
    pub fn rot(&self, row: usize, col: usize) -> f64 {
        self.rotation[col.min(2) * 3 + row.min(2)]
    }
}

/// A single marker of a `3d` line: `[id qu][x y z]`. Its id is DTrack's tracking id, not a
/// finger label.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    /// DTrack's marker id (starts at 1, kept while DTrack follows the marker).
    pub id: u32,
    /// Quality.
    pub quality: f64,
    /// Position in room coordinates, mm.
    pub position: [f64; 3],
}

impl Frame {
    /// An empty frame (same as `Frame::default()`).
    pub fn new() -> Self {
        Self::default()
    }

    /// Reset every field, keeping the capacity of `bodies` and `markers`.
    pub fn clear(&mut self) {
        self.number = 0;
        self.ts = None;
        self.ts2 = None;
        self.bodies_calibrated = None;
        self.bodies.clear();
        self.markers.clear();
    }

    /// The frame's time in seconds: `ts2` as `seconds + micros / 1e6` if present, else `ts`.
    ///
    /// Note that the two differ in epoch: `ts2` counts from the Unix epoch, `ts` from the last
    /// midnight UTC. Use differences between frames of one stream, not absolute values.
    pub fn time(&self) -> Option<f64> {
        match self.ts2 {
            Some(t) => Some(t.seconds as f64 + f64::from(t.micros) / 1e6),
            None => self.ts,
        }
    }

    /// The first body with that id.
    pub fn body(&self, id: u32) -> Option<&Body> {
        self.bodies.iter().find(|b| b.id == id)
    }
}
