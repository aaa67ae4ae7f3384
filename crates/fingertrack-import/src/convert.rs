//! Labelled takes → DTrack frames: a 6-DOF hand target from labelled markers, the finger markers
//! as unlabelled `3d` points.

use crate::take::{ImportError, TakeFrame, TakeReader};
use fingertrack_dtrack::{Body, Frame, Marker};
use fingertrack_fit::{SplitMix64, fit_rigid};
use glam::{DMat3, DVec3};
use std::fmt;

/// What to take from a labelled take and how to write it.
#[derive(Clone, Debug, PartialEq)]
pub struct Conversion {
    /// File labels of the markers of the rigid hand target (three or more). The first two
    /// define the target's axes (see [`TargetGeometry`]).
    pub target_markers: Vec<String>,
    /// Finger markers: `(label in the file, label written to the labels list)`. Each becomes an
    /// unlabelled `3d` point; the second string is what [`ConvertedFrame::label`] reports for
    /// it (usually a fingertrack marker name: `thumb_tip`, `thumb_nail`, `index`, …).
    pub finger_markers: Vec<(String, String)>,
    /// Id of the target in the `6d` line.
    pub body_id: u32,
    /// Seed of the shuffle of the `3d` points.
    pub seed: u64,
    /// Added to the file's time to give `ts` (seconds); the sum wraps at midnight (86 400 s) as
    /// DTrack's `ts` does.
    pub ts_offset_s: f64,
    /// A target fit with a larger RMS (mm) is not written (the target counts as lost):
    /// mislabelled target markers give such fits. Default: no limit.
    pub max_target_rms_mm: f64,
}

impl Default for Conversion {
    fn default() -> Self {
        Conversion {
            target_markers: Vec::new(),
            finger_markers: Vec::new(),
            body_id: 0,
            seed: 1,
            ts_offset_s: 0.0,
            max_target_rms_mm: f64::INFINITY,
        }
    }
}

/// Where the conversion's markers are in a take's label list.
#[derive(Clone, Debug, PartialEq)]
struct Columns {
    target: Vec<usize>,
    fingers: Vec<usize>,
}

impl Conversion {
    /// Checks the options against the take's labels: three or more target markers, every label
    /// present in the file, no label used twice, output labels non-empty without whitespace
    /// (they go into a tab-separated file).
    fn columns(&self, labels: &[String]) -> Result<Columns, ImportError> {
        let opt = |m: String| ImportError::Options(m);
        if self.target_markers.len() < 3 {
            return Err(opt(format!(
                "the hand target needs three or more markers, {} given",
                self.target_markers.len()
            )));
        }
        let find = |label: &str, role: &str| {
            labels.iter().position(|l| l == label).ok_or_else(|| {
                opt(format!(
                    "{role} {label:?} is not a marker label of the file (labels: {})",
                    labels.join(", ")
                ))
            })
        };
        let mut used: Vec<&str> = Vec::new();
        fn check_twice<'a>(used: &mut Vec<&'a str>, label: &'a str) -> Result<(), ImportError> {
            if used.contains(&label) {
                return Err(ImportError::Options(format!("marker {label:?} is used twice")));
            }
            used.push(label);
            Ok(())
        }
        let mut target = Vec::new();
        for l in &self.target_markers {
            check_twice(&mut used, l)?;
            target.push(find(l, "target marker")?);
        }
        let mut fingers = Vec::new();
        let mut names: Vec<&str> = Vec::new();
        for (l, name) in &self.finger_markers {
            check_twice(&mut used, l)?;
            fingers.push(find(l, "finger marker")?);
            if name.is_empty() || name.chars().any(char::is_whitespace) {
                return Err(opt(format!("finger marker {l:?}: label {name:?} must be non-empty without spaces or tabs")));
            }
            if names.contains(&name.as_str()) {
                return Err(opt(format!("label {name:?} is given to two finger markers")));
            }
            names.push(name);
        }
        if !(self.ts_offset_s.is_finite()) {
            return Err(opt("the time offset must be a finite number of seconds".into()));
        }
        if self.max_target_rms_mm.is_nan() || self.max_target_rms_mm <= 0.0 {
            return Err(opt("the largest target fit RMS must be a positive number of mm".into()));
        }
        Ok(Columns { target, fingers })
    }
}

/// Quality written for a target pose whose rigid fit has RMS `rms_mm`: `1 / (1 + rms_mm)`, so
/// 1 for a perfect fit, 0.5 at 1 mm, towards 0 for worse fits; always in (0, 1].
pub fn quality_from_rms(rms_mm: f64) -> f64 {
    1.0 / (1.0 + rms_mm.max(0.0))
}

/// The hand target's markers in its own coordinates (mm), in [`Conversion::target_markers`]
/// order.
///
/// The local frame: origin at the markers' centroid, +x toward the first marker, +z normal to
/// the plane of the first two markers' directions from the centroid (`x × (m₂ − c)`), +y = z × x.
/// For the Qualisys take with `--target hand_top,hand_left,hand_right`: +x toward `hand_top`,
/// +z out of the plane of the three markers. The tracker does not care where the target's axes
/// are (calibration finds the hand in target coordinates); they only have to stay fixed.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetGeometry {
    /// Local coordinates of each target marker.
    pub local: Vec<DVec3>,
    /// Number of frames (with every target marker seen) that the geometry was estimated from.
    pub frames_used: u64,
}

/// The markers `room` expressed in the local frame they define (see [`TargetGeometry`]), or
/// `None` when the first two directions from the centroid are (nearly) parallel.
fn local_coordinates(room: &[DVec3], out: &mut Vec<DVec3>) -> bool {
    out.clear();
    if room.len() < 3 || !room.iter().all(|p| p.is_finite()) {
        return false;
    }
    let c = room.iter().copied().sum::<DVec3>() / room.len() as f64;
    let a = room[0] - c;
    let b = room[1] - c;
    let n = a.cross(b);
    let scale = a.length() * b.length();
    if scale.is_nan() || scale <= 0.0 || n.length() <= 1e-6 * scale {
        return false;
    }
    if !(c.is_finite() && scale.is_finite() && n.is_finite()) {
        // Coordinates so large (e.g. 1e308, a "not seen" placeholder) that their sums overflow.
        return false;
    }
    let x = a.normalize();
    let z = n.normalize();
    let y = z.cross(x);
    out.extend(room.iter().map(|p| {
        let d = *p - c;
        DVec3::new(d.dot(x), d.dot(y), d.dot(z))
    }));
    if !out.iter().all(|p| p.is_finite()) {
        out.clear();
        return false;
    }
    true
}

/// Median of the per-frame target geometry, coordinate by coordinate, then centred again.
/// Keeps at most [`TargetGeometryEstimator::MAX_FRAMES`] frames.
#[derive(Clone, Debug, Default)]
pub struct TargetGeometryEstimator {
    markers: usize,
    /// Local coordinates, `markers` points per frame.
    samples: Vec<DVec3>,
    frames: u64,
    scratch: Vec<DVec3>,
}

impl TargetGeometryEstimator {
    /// Frames kept for the median (the first ones with every target marker seen): 20 000, i.e.
    /// 200 s at 100 Hz, about 1.4 MB for three markers.
    pub const MAX_FRAMES: u64 = 20_000;

    /// An estimator for `markers` target markers.
    pub fn new(markers: usize) -> Self {
        TargetGeometryEstimator { markers, ..Self::default() }
    }

    /// Adds one frame's target markers (room coordinates, all seen); returns `false` (and keeps
    /// nothing) when they are degenerate or the frame limit is reached.
    pub fn add(&mut self, room: &[DVec3]) -> bool {
        if room.len() != self.markers || self.frames >= Self::MAX_FRAMES {
            return false;
        }
        let mut local = std::mem::take(&mut self.scratch);
        let ok = local_coordinates(room, &mut local);
        if ok {
            self.samples.extend_from_slice(&local);
            self.frames += 1;
        }
        self.scratch = local;
        ok
    }

    /// The median geometry. Errors when no frame was added.
    pub fn estimate(&self) -> Result<TargetGeometry, ImportError> {
        if self.frames == 0 {
            return Err(ImportError::Options(
                "no frame sees every target marker (in a usable, non-collinear position): cannot define the hand target".into(),
            ));
        }
        let n = self.frames as usize;
        let mut column = Vec::with_capacity(n);
        let mut local = Vec::with_capacity(self.markers);
        for m in 0..self.markers {
            let mut p = [0.0; 3];
            for (k, v) in p.iter_mut().enumerate() {
                column.clear();
                column.extend((0..n).map(|f| self.samples[f * self.markers + m][k]));
                *v = median(&mut column);
            }
            local.push(DVec3::from_array(p));
        }
        let c = local.iter().copied().sum::<DVec3>() / local.len() as f64;
        for p in &mut local {
            *p -= c;
        }
        Ok(TargetGeometry { local, frames_used: self.frames })
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// First pass over a take: the target geometry from every frame that sees all target markers
/// (median, see [`TargetGeometryEstimator`]). Row errors are returned (a reader told to skip bad
/// rows skips them).
pub fn estimate_target_geometry(take: &mut dyn TakeReader, conversion: &Conversion) -> Result<TargetGeometry, ImportError> {
    let cols = conversion.columns(take.labels())?;
    let mut est = TargetGeometryEstimator::new(cols.target.len());
    let mut frame = TakeFrame::default();
    let mut room = Vec::with_capacity(cols.target.len());
    // Frames seeing every target marker, usable or not.
    let mut together = 0u64;
    while take.read_frame(&mut frame)? {
        room.clear();
        room.extend(cols.target.iter().filter_map(|&i| frame.positions.get(i).copied().flatten()));
        if room.len() == cols.target.len() {
            together += 1;
            est.add(&room);
            if est.frames >= TargetGeometryEstimator::MAX_FRAMES {
                break;
            }
        }
    }
    if est.frames == 0 {
        let names = conversion.target_markers.join(", ");
        return Err(ImportError::Options(if together == 0 {
            format!("no frame sees every target marker ({names}) with finite coordinates: cannot define the hand target")
        } else {
            format!(
                "the target markers {names} are seen together in {together} frames but never at usable positions (coordinates too large to be real, e.g. 1e308, or in a line): cannot define the hand target"
            )
        }));
    }
    est.estimate()
}

/// The hand target's pose in one frame: `room = rotation · local + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetPose {
    /// Target → room rotation.
    pub rotation: DMat3,
    /// Target origin in the room, mm.
    pub translation: DVec3,
    /// RMS residual of the rigid fit over the markers used, mm.
    pub rms_mm: f64,
    /// Number of target markers seen and used.
    pub markers_used: usize,
}

impl TargetPose {
    /// A room point in target coordinates.
    pub fn to_target(&self, room: DVec3) -> DVec3 {
        self.rotation.transpose() * (room - self.translation)
    }

    /// A target point in room coordinates.
    pub fn to_room(&self, local: DVec3) -> DVec3 {
        self.rotation * local + self.translation
    }
}

/// Why a frame has no target body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TargetStatus {
    /// The target was fitted and written.
    Tracked,
    /// Fewer than three target markers were seen (`seen` of them).
    TooFewMarkers {
        /// Target markers seen.
        seen: usize,
    },
    /// The seen markers were degenerate (collinear) for the fit.
    FitFailed,
    /// The fit's RMS exceeded [`Conversion::max_target_rms_mm`].
    RmsTooLarge,
}

/// One converted frame: the DTrack frame to write plus what a test may compare it with.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConvertedFrame {
    /// The DTrack frame: `fr` from the file's frame number, `ts` from its time, `6d` with the
    /// target when tracked, `3d` with the seen finger markers in shuffled order, ids 1, 2, … in
    /// that order, quality 1.
    pub frame: Frame,
    /// For each `3d` entry, in order: its index in [`Conversion::finger_markers`]. Marker
    /// identification must not see this; it is the right answer to test it against.
    pub finger_order: Vec<usize>,
    /// The target's pose when tracked (also when rejected for its RMS).
    pub target: Option<TargetPose>,
    /// Whether the target was written.
    pub target_status: Option<TargetStatus>,
    /// Labelled finger positions in [`Conversion::finger_markers`] order (`None`: not seen).
    pub fingers: Vec<Option<DVec3>>,
}

impl ConvertedFrame {
    /// Label (the second string of [`Conversion::finger_markers`]) of the `3d` entry `i`.
    pub fn label<'a>(&self, conversion: &'a Conversion, i: usize) -> Option<&'a str> {
        let k = *self.finger_order.get(i)?;
        conversion.finger_markers.get(k).map(|(_, name)| name.as_str())
    }
}

/// Counts over a conversion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConversionCounts {
    /// Frames converted.
    pub frames: u64,
    /// Frames without a target body (any reason).
    pub target_lost: u64,
    /// Of those: fewer than three target markers seen.
    pub target_too_few_markers: u64,
    /// Of those: degenerate marker positions.
    pub target_fit_failed: u64,
    /// Of those: fit RMS above the limit.
    pub target_rms_too_large: u64,
    /// Frames in which each target marker was missing, in [`Conversion::target_markers`] order.
    pub target_missing: Vec<u64>,
    /// Frames in which each finger marker was missing, in [`Conversion::finger_markers`] order.
    pub finger_missing: Vec<u64>,
    /// Largest target fit RMS (mm) over the written targets.
    pub target_rms_max_mm: f64,
    /// Sum of the target fit RMS over the written targets (for the mean).
    pub target_rms_sum_mm: f64,
}

impl ConversionCounts {
    /// Mean target fit RMS over the frames with a target (mm).
    pub fn target_rms_mean_mm(&self) -> Option<f64> {
        let n = self.frames - self.target_lost;
        (n > 0).then(|| self.target_rms_sum_mm / n as f64)
    }

    /// A multi-line summary naming every marker of `conversion`.
    pub fn summary(&self, conversion: &Conversion) -> String {
        ConversionSummary { counts: self, conversion }.to_string()
    }
}

struct ConversionSummary<'a> {
    counts: &'a ConversionCounts,
    conversion: &'a Conversion,
}

impl fmt::Display for ConversionSummary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = self.counts;
        let pct = |n: u64| if c.frames > 0 { 100.0 * n as f64 / c.frames as f64 } else { 0.0 };
        writeln!(f, "frames written: {}", c.frames)?;
        write!(f, "target lost: {} ({:.2} %)", c.target_lost, pct(c.target_lost))?;
        writeln!(
            f,
            " — fewer than 3 markers {}, degenerate {}, fit RMS over limit {}",
            c.target_too_few_markers, c.target_fit_failed, c.target_rms_too_large
        )?;
        if let Some(mean) = c.target_rms_mean_mm() {
            writeln!(f, "target fit RMS: mean {:.3} mm, max {:.3} mm", mean, c.target_rms_max_mm)?;
        }
        write!(f, "target markers missing:")?;
        for (name, n) in self.conversion.target_markers.iter().zip(&c.target_missing) {
            write!(f, " {name} {n} ({:.2} %)", pct(*n))?;
        }
        writeln!(f)?;
        write!(f, "finger markers missing:")?;
        for ((file, name), n) in self.conversion.finger_markers.iter().zip(&c.finger_missing) {
            write!(f, " {name}={file} {n} ({:.2} %)", pct(*n))?;
        }
        writeln!(f)
    }
}

/// Uniform in `0..n` (n > 0) from one SplitMix64 output, by the multiply-shift map (bias below
/// 2⁻⁶⁰ for small n).
fn below(rng: &mut SplitMix64, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

/// Converts take frames to DTrack frames; see [`Conversion`] and [`ConvertedFrame`].
///
/// Per frame: the seen target markers (three or more) are fitted rigidly
/// ([`fingertrack_fit::fit_rigid`]) from their [`TargetGeometry`] coordinates to the room; the
/// pose goes into the `6d` line as body [`Conversion::body_id`] with quality
/// [`quality_from_rms`]. The seen finger markers go into the `3d` line in an order shuffled by
/// Fisher–Yates with the seeded generator, ids 1, 2, … in written order, quality 1.
pub struct Converter {
    conversion: Conversion,
    cols: Columns,
    geometry: TargetGeometry,
    rng: SplitMix64,
    counts: ConversionCounts,
    from: Vec<DVec3>,
    to: Vec<DVec3>,
}

impl Converter {
    /// A converter for a take with these marker `labels`, with the target `geometry` from
    /// [`estimate_target_geometry`] (or [`TargetGeometryEstimator`]).
    pub fn new(conversion: Conversion, labels: &[String], geometry: TargetGeometry) -> Result<Self, ImportError> {
        let cols = conversion.columns(labels)?;
        if geometry.local.len() != cols.target.len() {
            return Err(ImportError::Options(format!(
                "target geometry has {} markers, the conversion names {}",
                geometry.local.len(),
                cols.target.len()
            )));
        }
        let counts = ConversionCounts {
            target_missing: vec![0; cols.target.len()],
            finger_missing: vec![0; cols.fingers.len()],
            ..ConversionCounts::default()
        };
        Ok(Converter {
            rng: SplitMix64::new(conversion.seed),
            conversion,
            cols,
            geometry,
            counts,
            from: Vec::new(),
            to: Vec::new(),
        })
    }

    /// The conversion options.
    pub fn conversion(&self) -> &Conversion {
        &self.conversion
    }

    /// The target geometry in use.
    pub fn geometry(&self) -> &TargetGeometry {
        &self.geometry
    }

    /// Counts so far.
    pub fn counts(&self) -> &ConversionCounts {
        &self.counts
    }

    /// Converts one take frame into `out` (cleared first, capacity kept).
    pub fn convert(&mut self, take: &TakeFrame, out: &mut ConvertedFrame) {
        let at = |i: usize| take.positions.get(i).copied().flatten();
        out.frame.clear();
        out.finger_order.clear();
        out.fingers.clear();
        out.target = None;
        out.frame.number = take.number;
        let ts = (take.time + self.conversion.ts_offset_s).rem_euclid(86_400.0);
        out.frame.ts = ts.is_finite().then_some(ts);
        self.counts.frames += 1;

        self.from.clear();
        self.to.clear();
        for (k, &i) in self.cols.target.iter().enumerate() {
            match at(i) {
                Some(p) => {
                    self.from.push(self.geometry.local[k]);
                    self.to.push(p);
                }
                None => self.counts.target_missing[k] += 1,
            }
        }
        let status = if self.to.len() < 3 {
            TargetStatus::TooFewMarkers { seen: self.to.len() }
        } else {
            match fit_rigid(&self.from, &self.to) {
                Err(_) => TargetStatus::FitFailed,
                Ok(fit) => {
                    out.target = Some(TargetPose {
                        rotation: fit.rotation,
                        translation: fit.translation,
                        rms_mm: fit.rms,
                        markers_used: self.to.len(),
                    });
                    if fit.rms > self.conversion.max_target_rms_mm {
                        TargetStatus::RmsTooLarge
                    } else {
                        out.frame.bodies.push(Body {
                            id: self.conversion.body_id,
                            quality: quality_from_rms(fit.rms),
                            position: fit.translation.to_array(),
                            rotation: fit.rotation.to_cols_array(),
                        });
                        self.counts.target_rms_max_mm = self.counts.target_rms_max_mm.max(fit.rms);
                        self.counts.target_rms_sum_mm += fit.rms;
                        TargetStatus::Tracked
                    }
                }
            }
        };
        match status {
            TargetStatus::Tracked => {}
            TargetStatus::TooFewMarkers { .. } => self.counts.target_too_few_markers += 1,
            TargetStatus::FitFailed => self.counts.target_fit_failed += 1,
            TargetStatus::RmsTooLarge => self.counts.target_rms_too_large += 1,
        }
        if status != TargetStatus::Tracked {
            self.counts.target_lost += 1;
        }
        out.target_status = Some(status);

        for (k, &i) in self.cols.fingers.iter().enumerate() {
            let p = at(i);
            out.fingers.push(p);
            match p {
                Some(_) => out.finger_order.push(k),
                None => self.counts.finger_missing[k] += 1,
            }
        }
        for j in (1..out.finger_order.len()).rev() {
            let r = below(&mut self.rng, j + 1);
            out.finger_order.swap(j, r);
        }
        for (n, &k) in out.finger_order.iter().enumerate() {
            let p = out.fingers[k].unwrap_or_default();
            out.frame.markers.push(Marker { id: n as u32 + 1, quality: 1.0, position: p.to_array() });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Placeholder coordinates (1e308, whose sums overflow) and non-finite ones define no target;
    /// a real triangle does, keeping its side lengths (30, 40, 50 mm).
    #[test]
    fn target_frames_at_unusable_coordinates_are_refused() {
        let mut est = TargetGeometryEstimator::new(3);
        let huge = [DVec3::splat(1e308), DVec3::new(1e308, -1e308, 1e308), DVec3::new(1e308, 1e308, -1e308)];
        assert!(!est.add(&huge));
        assert!(!est.add(&[DVec3::ZERO, DVec3::new(f64::NAN, 0.0, 0.0), DVec3::Y]));
        assert!(est.estimate().is_err());
        assert!(est.add(&[DVec3::ZERO, DVec3::new(30.0, 0.0, 0.0), DVec3::new(0.0, 40.0, 0.0)]));
        let g = est.estimate().unwrap();
        assert!(g.local.iter().all(|p| p.is_finite()));
        assert!((g.local[0].distance(g.local[1]) - 30.0).abs() < 1e-9);
        assert!((g.local[1].distance(g.local[2]) - 50.0).abs() < 1e-9);
    }
}
