//! The compiled part of the `fingertrack` Python package (`fingertrack._fingertrack`). The
//! Python layer (`python/fingertrack/__init__.py`) turns the raw buffers returned here into numpy
//! arrays and documents the API (`__init__.pyi` holds the types).
//!
//! Everything long (reading and tracking a recording, calibrating, simulating) runs with the GIL
//! released. Errors are Python exceptions (`ValueError` for bad input, `OSError` for files);
//! nothing here panics on input.

use fingertrack_core::Finger;
use fingertrack_core::calibrate::CalibrationReport as CoreReport;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::{FingerState, FrameResult, write_jsonl};
use fingertrack_core::profile::Profile as CoreProfile;
use fingertrack_core::tracker::{Tracker as CoreTracker, TrackerSettings};
use fingertrack_dtrack::{Frame, parse_datagram};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict};
use std::path::{Path, PathBuf};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn read_text(path: &Path) -> PyResult<String> {
    std::fs::read_to_string(path).map_err(|e| PyOSError::new_err(format!("cannot read {}: {e}", path.display())))
}

/// A device file: the hands, their targets, fingers and time slots.
#[pyclass(module = "fingertrack", frozen)]
#[derive(Clone)]
struct Device {
    inner: DeviceConfig,
}

#[pymethods]
impl Device {
    /// Reads a device file (TOML).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Device> {
        let text = read_text(&path)?;
        DeviceConfig::from_toml_str(&text).map(|inner| Device { inner }).map_err(|e| value_error(format!("{}: {e}", path.display())))
    }

    /// Parses a device file's text.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Device> {
        DeviceConfig::from_toml_str(text).map(|inner| Device { inner }).map_err(value_error)
    }

    /// The hands' names, in the file's order.
    #[getter]
    fn hands(&self) -> Vec<String> {
        self.inner.hands.iter().map(|h| h.name.clone()).collect()
    }

    /// The tracking system's frame rate (Hz), if the file gives `frame_rate_hz`.
    #[getter]
    fn frame_rate_hz(&self) -> Option<f64> {
        self.inner.frame_rate_hz
    }

    fn __repr__(&self) -> String {
        format!("Device(hands={:?})", self.hands())
    }
}

/// A hand profile: the calibrated geometry of each hand.
#[pyclass(module = "fingertrack", frozen)]
#[derive(Clone)]
struct Profile {
    inner: CoreProfile,
}

#[pymethods]
impl Profile {
    /// Reads a profile file (TOML, as written by `fingertrack calibrate`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Profile> {
        let text = read_text(&path)?;
        CoreProfile::from_toml_str(&text).map(|inner| Profile { inner }).map_err(|e| value_error(format!("{}: {e}", path.display())))
    }

    /// Parses a profile's text.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Profile> {
        CoreProfile::from_toml_str(text).map(|inner| Profile { inner }).map_err(value_error)
    }

    /// The profile as TOML text.
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// Writes the profile to a file.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.to_toml_string()).map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", path.display())))
    }

    /// The calibrated hands' names.
    #[getter]
    fn hands(&self) -> Vec<String> {
        self.inner.hands.iter().map(|h| h.name.clone()).collect()
    }

    fn __repr__(&self) -> String {
        format!("Profile(hands={:?})", self.hands())
    }
}

/// The quality report of one hand's calibration.
#[pyclass(module = "fingertrack", frozen, get_all)]
struct CalibrationReport {
    hand: String,
    frames_used: usize,
    frames_without_target: usize,
    points_ignored: usize,
    up_conditioning: f64,
    /// Per finger: finger, samples, arc_deg, rms_mm, radius_mm, length_mm, plane_tilt_deg.
    fingers: Vec<Py<PyDict>>,
    /// The report as `fingertrack calibrate` prints it (also `str(report)`).
    text: String,
}

#[pymethods]
impl CalibrationReport {
    fn __str__(&self) -> String {
        self.text.clone()
    }

    fn __repr__(&self) -> String {
        format!("CalibrationReport(hand={:?}, frames_used={}, fingers={})", self.hand, self.frames_used, self.fingers.len())
    }
}

fn report_to_py(py: Python<'_>, r: &CoreReport) -> PyResult<CalibrationReport> {
    let mut fingers = Vec::new();
    for f in &r.fingers {
        let d = PyDict::new(py);
        d.set_item("finger", f.finger.name())?;
        d.set_item("samples", f.quality.samples)?;
        d.set_item("arc_deg", f.quality.arc_deg)?;
        d.set_item("rms_mm", f.quality.rms_mm)?;
        d.set_item("radius_mm", f.radius_mm)?;
        d.set_item("length_mm", f.length_mm)?;
        d.set_item("plane_tilt_deg", f.plane_tilt_deg)?;
        fingers.push(d.unbind());
    }
    Ok(CalibrationReport {
        hand: r.hand.clone(),
        frames_used: r.frames_used,
        frames_without_target: r.frames_without_target,
        points_ignored: r.points_ignored,
        up_conditioning: r.up_conditioning,
        fingers,
        text: r.to_string(),
    })
}

/// Reads every usable frame of a recording; counts the datagrams that were not.
fn read_recording(path: &Path) -> Result<(Vec<Frame>, u64), String> {
    let (frames, stats) = fingertrack::source::read_all(path).map_err(|e| e.to_string())?;
    Ok((frames, stats.datagrams_rejected))
}

/// calibrate(device, recording) -> (Profile, [CalibrationReport])
#[pyfunction]
fn calibrate(py: Python<'_>, device: &Device, recording: PathBuf) -> PyResult<(Profile, Vec<CalibrationReport>)> {
    let dev = device.inner.clone();
    let result = py.detach(move || -> Result<_, String> {
        let (frames, _) = read_recording(&recording)?;
        if frames.is_empty() {
            return Err(format!("{}: no usable datagrams", recording.display()));
        }
        let mut hands = Vec::new();
        let mut reports = Vec::new();
        for hand in &dev.hands {
            let (p, r) = fingertrack_core::calibrate::calibrate(hand, &frames).map_err(|e| format!("hand {:?}: {e}", hand.name))?;
            hands.push(p);
            reports.push(r);
        }
        Ok((CoreProfile { hands }, reports))
    });
    let (profile, reports) = result.map_err(value_error)?;
    let reports = reports.iter().map(|r| report_to_py(py, r)).collect::<PyResult<Vec<_>>>()?;
    Ok((Profile { inner: profile }, reports))
}

/// Per hand, the columns of a tracked recording (flat, row-major; see `_track`).
#[derive(Default)]
struct HandColumns {
    tracked: Vec<u8>,
    joints: Vec<f64>,
    angles: Vec<f64>,
    states: Vec<i8>,
    confidence: Vec<f64>,
}

fn state_code(s: FingerState) -> i8 {
    match s {
        FingerState::Measured => 2,
        FingerState::Predicted => 1,
        FingerState::Lost => 0,
    }
}

impl HandColumns {
    fn push(&mut self, hand: Option<&fingertrack_core::output::HandResult>) {
        let tracked = hand.filter(|h| h.tracked);
        self.tracked.push(u8::from(tracked.is_some()));
        for f in Finger::ALL {
            let r = tracked.and_then(|h| h.fingers.iter().find(|r| r.finger == f));
            let with_joints = r.filter(|r| r.has_joints);
            for k in 0..4 {
                match with_joints {
                    Some(r) => self.joints.extend(r.joints[k].to_array()),
                    None => self.joints.extend([f64::NAN; 3]),
                }
            }
            let n_angles = fingertrack_core::output::angle_names(f).len();
            for k in 0..4 {
                self.angles.push(match with_joints {
                    Some(r) if k < n_angles => r.anatomical_deg.named().nth(k).map_or(f64::NAN, |(_, a)| a),
                    _ => f64::NAN,
                });
            }
            self.states.push(match (tracked, r) {
                (None, _) => -1,
                (Some(_), None) => -2,
                (Some(_), Some(r)) => state_code(r.state),
            });
            self.confidence.push(r.map_or(0.0, |r| r.confidence));
        }
    }
}

fn bytes_of<T: Copy>(v: &[T]) -> &[u8] {
    // SAFETY: plain numeric values (u8, i8, u64, f64) viewed as their bytes.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

/// _track(device, profile, recording, frame_rate_hz=None) -> dict: the raw columns (bytearrays,
/// so that the numpy arrays over them are writable) that `fingertrack.track` turns into arrays.
#[pyfunction]
#[pyo3(signature = (device, profile, recording, frame_rate_hz=None))]
fn _track<'py>(py: Python<'py>, device: &Device, profile: &Profile, recording: PathBuf, frame_rate_hz: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
    let mut settings = TrackerSettings::default();
    if let Some(r) = frame_rate_hz.or(device.inner.frame_rate_hz) {
        settings.frame_rate_hz = r;
    }
    let mut tracker = CoreTracker::new(&device.inner, &profile.inner, settings).map_err(value_error)?;
    let names: Vec<String> = device.inner.hands.iter().map(|h| h.name.clone()).collect();
    let out = py.detach(move || -> Result<_, String> {
        let mut src = fingertrack::source::DatagramSource::recording(&recording, None).map_err(|e| e.to_string())?;
        let mut stats = fingertrack::source::SourceStats::default();
        let mut frame = Frame::default();
        let mut result = tracker.new_result();
        let (mut frames, mut ts) = (Vec::new(), Vec::new());
        let mut hands: Vec<HandColumns> = names.iter().map(|_| HandColumns::default()).collect();
        while src.next_frame(&mut stats, &mut frame).map_err(|e| e.to_string())? {
            tracker.process(&frame, &mut result);
            frames.push(result.frame);
            ts.push(result.ts.unwrap_or(f64::NAN));
            for (name, cols) in names.iter().zip(&mut hands) {
                cols.push(result.hands.iter().find(|h| &h.name == name));
            }
        }
        Ok((frames, ts, hands, stats.datagrams_rejected))
    });
    let (frames, ts, hands, rejected) = out.map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("n", frames.len())?;
    d.set_item("frames", PyByteArray::new(py, bytes_of(&frames)))?;
    d.set_item("ts", PyByteArray::new(py, bytes_of(&ts)))?;
    d.set_item("rejected", rejected)?;
    let per_hand = PyDict::new(py);
    for (name, c) in device.inner.hands.iter().map(|h| &h.name).zip(&hands) {
        let h = PyDict::new(py);
        h.set_item("tracked", PyByteArray::new(py, &c.tracked))?;
        h.set_item("joints", PyByteArray::new(py, bytes_of(&c.joints)))?;
        h.set_item("angles", PyByteArray::new(py, bytes_of(&c.angles)))?;
        h.set_item("states", PyByteArray::new(py, bytes_of(&c.states)))?;
        h.set_item("confidence", PyByteArray::new(py, bytes_of(&c.confidence)))?;
        per_hand.set_item(name, h)?;
    }
    d.set_item("hands", per_hand)?;
    Ok(d)
}

/// The live tracker: one DTrack datagram in, the frame's result out.
#[pyclass(module = "fingertrack")]
struct Tracker {
    tracker: CoreTracker,
    frame: Frame,
    result: FrameResult,
    buf: Vec<u8>,
    rejected: u64,
    lines_rejected: u64,
}

#[pymethods]
impl Tracker {
    #[new]
    #[pyo3(signature = (device, profile, frame_rate_hz=None))]
    fn new(device: &Device, profile: &Profile, frame_rate_hz: Option<f64>) -> PyResult<Tracker> {
        let mut settings = TrackerSettings::default();
        if let Some(r) = frame_rate_hz.or(device.inner.frame_rate_hz) {
            settings.frame_rate_hz = r;
        }
        let tracker = CoreTracker::new(&device.inner, &profile.inner, settings).map_err(value_error)?;
        let result = tracker.new_result();
        Ok(Tracker { tracker, frame: Frame::default(), result, buf: Vec::with_capacity(4096), rejected: 0, lines_rejected: 0 })
    }

    /// The frame's result as one JSON object (the `track` JSON Lines format); `ValueError` for a
    /// datagram that cannot be parsed (counted in `rejected`, the tracker goes on). Lines of a
    /// datagram that do not parse are skipped and counted in `lines_rejected`.
    fn process_json(&mut self, datagram: &[u8]) -> PyResult<String> {
        match parse_datagram(datagram, &mut self.frame) {
            Ok(report) => self.lines_rejected += u64::from(report.lines_rejected),
            Err(e) => {
                self.rejected += 1;
                return Err(value_error(format!("datagram rejected: {e}")));
            }
        }
        self.tracker.process(&self.frame, &mut self.result);
        self.buf.clear();
        write_jsonl(&mut self.buf, &self.result);
        Ok(String::from_utf8_lossy(self.buf.strip_suffix(b"\n").unwrap_or(&self.buf)).into_owned())
    }

    /// Datagrams rejected so far.
    #[getter]
    fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Lines of accepted datagrams skipped so far because they did not parse.
    #[getter]
    fn lines_rejected(&self) -> u64 {
        self.lines_rejected
    }
}

/// simulate(out_dir, seed=1, duration_s=20.0, rate_hz=120.0, calibration_s=14.0) -> dict of paths
#[pyfunction]
#[pyo3(signature = (out_dir, seed=1, duration_s=20.0, rate_hz=120.0, calibration_s=14.0))]
fn simulate(py: Python<'_>, out_dir: PathBuf, seed: u64, duration_s: f64, rate_hz: f64, calibration_s: f64) -> PyResult<Py<PyDict>> {
    if !(rate_hz.is_finite() && (10.0..=1000.0).contains(&rate_hz)) {
        return Err(value_error(format!("rate_hz {rate_hz}: must be 10 to 1000")));
    }
    let seconds = |x: f64| x.is_finite() && x > 0.0 && x <= 3600.0;
    if !(seconds(duration_s) && seconds(calibration_s)) {
        return Err(value_error("duration_s and calibration_s must be above 0 and at most 3600"));
    }
    let s = fingertrack_sim::Scenario { seed, tracking_s: duration_s, rate_hz, calibration_s, ..fingertrack_sim::Scenario::default() };
    let dir = out_dir.clone();
    py.detach(move || fingertrack_sim::write_files(&fingertrack_sim::simulate(&s), &dir))
        .map_err(|e| PyOSError::new_err(format!("cannot write into {}: {e}", out_dir.display())))?;
    let d = PyDict::new(py);
    for (key, file) in [
        ("device", fingertrack_sim::simulate::DEVICE_FILE),
        ("calibration", fingertrack_sim::simulate::CALIBRATION_FILE),
        ("tracking", fingertrack_sim::simulate::TRACKING_FILE),
        ("truth", fingertrack_sim::simulate::TRUTH_FILE),
    ] {
        d.set_item(key, out_dir.join(file).to_string_lossy().into_owned())?;
    }
    Ok(d.unbind())
}

#[pymodule]
fn _fingertrack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Device>()?;
    m.add_class::<Profile>()?;
    m.add_class::<CalibrationReport>()?;
    m.add_class::<Tracker>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(_track, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
