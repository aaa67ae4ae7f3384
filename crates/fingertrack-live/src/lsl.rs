//! `--output lsl:NAME`: the tracked hands as Lab Streaming Layer (LSL) streams, one per hand,
//! through the real liblsl, loaded at run time.
//!
//! **Streams**: per hand of the device file a stream named `NAME-<hand>` (e.g.
//! `fingertrack-right`), content type `MoCap`, float32 channels, source id
//! `fingertrack:NAME:<hand>`, nominal rate the device file's `frame_rate_hz` (irregular, 0, when
//! the file has none). One sample per input frame, pushed at once. Channels ([`channels`]):
//! `hand_tracked` (1 or 0), then per finger of the hand in interface order `<finger>_<joint>_x`,
//! `_y`, `_z` (mm, room coordinates), `<finger>_<angle>_deg` (degrees), `<finger>_confidence`
//! (0 to 1) and `<finger>_state` (2 measured, 1 predicted, 0 lost). A finger without an estimate
//! has NaN joints and angles; a hand not tracked NaN for all of its fingers' joints and angles,
//! confidence 0 and state 0.
//!
//! **Metadata** (the stream's `desc`, after the XDF MoCap meta-data conventions):
//! `channels/channel` with `label`, `marker` (`<finger>_<joint>` for positions), `object` (the
//! hand's name), `type` (`PositionX|Y|Z`, `Confidence`, and for the values the convention has no
//! type for: `Angle`, `State`, `Tracked`) and `unit` (`millimeters`, `degrees`, `normalized`,
//! `code`, `boolean`); `hand` with `name`, `side`, `target` and `fingers`; `acquisition` with
//! `manufacturer`, `model` and `compensated_lag` 0; `timing` describing the clock mapping below.
//!
//! **Time stamps**: an input frame with a DTrack time stamp `ts` (s) is stamped
//! `ts + offset` on the LSL clock, with `offset = lsl_local_clock() − ts` taken when the first
//! stamped frame is pushed (so the first frame gets its push time and the spacing of the stamps
//! is exactly DTrack's). When a mapped stamp strays more than [`REANCHOR_S`] from the LSL clock
//! (DTrack restarted, the input jumped, or the clocks drifted that far) the offset is taken anew
//! and the re-anchoring counted. A frame without `ts` is stamped with the LSL clock at its push.
//! The mapping's error against the true LSL time of the camera exposure is the first frame's
//! latency (transport, parsing, solving: not compensated) plus the drift between DTrack's and
//! this computer's clock since the offset was taken.
//!
//! **liblsl**: looked up at `--output lsl:` time, in this order: the file named by
//! `FINGERTRACK_LIBLSL`, the file named by `PYLSL_LIB` (pylsl's own variable), `liblsl.so.2` /
//! `liblsl.so` (`liblsl.dylib` on macOS) on the system's library path, and the copy inside an
//! installed pylsl package (`pip install pylsl` ships one; found with `python3`, pylsl is not
//! imported). Without it the run stops with a message saying how to get it.

use crate::{Result, err};
use fingertrack_core::Finger;
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::output::{FingerState, FrameResult, HandResult, angle_names, joint_names};
use std::ffi::{CString, c_char, c_int, c_void};
use std::path::PathBuf;

/// A mapped stamp further than this from the LSL clock (s) takes the offset anew.
pub const REANCHOR_S: f64 = 0.5;

/// Seconds of samples an outlet keeps for a slow inlet.
const MAX_BUFFERED_S: i32 = 60;

/// liblsl's `cft_float32`.
const CF_FLOAT32: c_int = 1;

/// What one channel holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    pub label: String,
    /// `<finger>_<joint>` for positions, empty otherwise.
    pub marker: String,
    pub kind: &'static str,
    pub unit: &'static str,
}

/// The channels of a hand's stream with these fingers (see the module docs).
pub fn channels(fingers: &[Finger]) -> Vec<Channel> {
    let c = |label: String, marker: String, kind, unit| Channel { label, marker, kind, unit };
    let mut out = vec![c("hand_tracked".into(), String::new(), "Tracked", "boolean")];
    for &f in fingers {
        let n = f.name();
        for j in joint_names(f) {
            for (axis, kind) in [("x", "PositionX"), ("y", "PositionY"), ("z", "PositionZ")] {
                out.push(c(format!("{n}_{j}_{axis}"), format!("{n}_{j}"), kind, "millimeters"));
            }
        }
        for a in angle_names(f) {
            out.push(c(format!("{n}_{a}_deg"), String::new(), "Angle", "degrees"));
        }
        out.push(c(format!("{n}_confidence"), String::new(), "Confidence", "normalized"));
        out.push(c(format!("{n}_state"), String::new(), "State", "code"));
    }
    out
}

/// The state channel's code.
pub fn state_code(s: FingerState) -> f32 {
    match s {
        FingerState::Measured => 2.0,
        FingerState::Predicted => 1.0,
        FingerState::Lost => 0.0,
    }
}

/// Fills `sample` (resized to the channel count) from a hand's result, in [`channels`] order.
pub fn fill_sample(sample: &mut Vec<f32>, fingers: &[Finger], hand: Option<&HandResult>) {
    sample.clear();
    let tracked = hand.filter(|h| h.tracked);
    sample.push(if tracked.is_some() { 1.0 } else { 0.0 });
    for &f in fingers {
        let r = tracked.and_then(|h| h.fingers.iter().find(|r| r.finger == f));
        let with_joints = r.filter(|r| r.has_joints);
        for k in 0..4 {
            match with_joints {
                Some(r) => sample.extend(r.joints[k].to_array().map(|v| v as f32)),
                None => sample.extend([f32::NAN; 3]),
            }
        }
        for k in 0..angle_names(f).len() {
            sample.push(with_joints.and_then(|r| r.anatomical_deg.named().nth(k)).map_or(f32::NAN, |(_, a)| a as f32));
        }
        sample.push(r.map_or(0.0, |r| r.confidence as f32));
        sample.push(r.map_or(0.0, |r| state_code(r.state)));
    }
}

/// DTrack frame time → LSL clock (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClockMapping {
    /// LSL time − DTrack time, once taken.
    pub offset: Option<f64>,
    /// Times the offset was taken anew after the first.
    pub reanchored: u64,
}

impl ClockMapping {
    /// The LSL time stamp of a frame with DTrack time `ts`, pushed at LSL time `now`.
    pub fn stamp(&mut self, ts: Option<f64>, now: f64) -> f64 {
        let Some(ts) = ts.filter(|t| t.is_finite()) else { return now };
        match self.offset {
            Some(o) if (ts + o - now).abs() <= REANCHOR_S => ts + o,
            previous => {
                if previous.is_some() {
                    self.reanchored += 1;
                }
                self.offset = Some(now - ts);
                now
            }
        }
    }
}

type CreateStreaminfo = unsafe extern "C" fn(*const c_char, *const c_char, i32, f64, c_int, *const c_char) -> *mut c_void;
type GetDesc = unsafe extern "C" fn(*mut c_void) -> *mut c_void;
type AppendChild = unsafe extern "C" fn(*mut c_void, *const c_char) -> *mut c_void;
type AppendChildValue = unsafe extern "C" fn(*mut c_void, *const c_char, *const c_char) -> *mut c_void;
type CreateOutlet = unsafe extern "C" fn(*mut c_void, i32, i32) -> *mut c_void;
type PushSampleFtp = unsafe extern "C" fn(*mut c_void, *const f32, f64, i32) -> i32;
type LocalClock = unsafe extern "C" fn() -> f64;
type Destroy = unsafe extern "C" fn(*mut c_void);
type LibraryVersion = unsafe extern "C" fn() -> i32;

/// The liblsl functions used, from a library loaded once and kept for the process's life
/// (liblsl runs its own threads; it is never unloaded).
pub struct Liblsl {
    pub path: String,
    pub version: i32,
    create_streaminfo: CreateStreaminfo,
    get_desc: GetDesc,
    append_child: AppendChild,
    append_child_value: AppendChildValue,
    create_outlet: CreateOutlet,
    push_sample_ftp: PushSampleFtp,
    local_clock: LocalClock,
    destroy_outlet: Destroy,
    destroy_streaminfo: Destroy,
}

// SAFETY: liblsl's functions are thread-safe C functions; the struct holds only their addresses.
unsafe impl Send for Liblsl {}
unsafe impl Sync for Liblsl {}

fn library_names() -> &'static [&'static str] {
    if cfg!(target_os = "macos") { &["liblsl.2.dylib", "liblsl.dylib"] } else { &["liblsl.so.2", "liblsl.so"] }
}

/// Where liblsl may be, in the order tried, with what each candidate is (without pylsl's copy,
/// see [`pylsl_candidates`]).
fn candidates() -> Vec<(String, String)> {
    let mut c = Vec::new();
    for var in ["FINGERTRACK_LIBLSL", "PYLSL_LIB"] {
        if let Ok(p) = std::env::var(var)
            && !p.is_empty()
        {
            c.push((p, format!("${var}")));
        }
    }
    for n in library_names() {
        c.push((n.to_string(), "the system's library path".into()));
    }
    c
}

/// The copy of liblsl inside an installed pylsl package, if any.
fn pylsl_candidates() -> Vec<(String, String)> {
    let Some(dir) = pylsl_lib_dir() else { return Vec::new() };
    library_names()
        .iter()
        .rev()
        .map(|n| dir.join(n))
        .filter(|p| p.exists())
        .map(|p| (p.display().to_string(), "the installed pylsl package".to_string()))
        .collect()
}

/// The `lib` directory of an installed pylsl, found without importing it.
fn pylsl_lib_dir() -> Option<PathBuf> {
    let python = std::env::var("FINGERTRACK_PYTHON").unwrap_or_else(|_| "python3".into());
    let code = "import importlib.util as u, os\ns = u.find_spec('pylsl')\nprint(os.path.join(os.path.dirname(s.origin), 'lib') if s and s.origin else '')";
    let out = std::process::Command::new(python).args(["-c", code]).stderr(std::process::Stdio::null()).output().ok()?;
    let dir = String::from_utf8_lossy(&out.stdout).trim().to_string();
    (out.status.success() && !dir.is_empty()).then(|| PathBuf::from(dir))
}

#[cfg(unix)]
fn open_library(path: &str) -> std::result::Result<*mut c_void, String> {
    let c = CString::new(path).map_err(|_| "a NUL in the path".to_string())?;
    // SAFETY: dlopen with a valid C string; the handle is checked.
    let h = unsafe { libc::dlopen(c.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
    if h.is_null() {
        // SAFETY: dlerror returns a C string owned by libc, or null.
        let e = unsafe { libc::dlerror() };
        let msg = if e.is_null() { "cannot be loaded".into() } else { unsafe { std::ffi::CStr::from_ptr(e) }.to_string_lossy().into_owned() };
        return Err(msg);
    }
    Ok(h)
}

#[cfg(not(unix))]
fn open_library(_path: &str) -> std::result::Result<*mut c_void, String> {
    Err("loading liblsl is implemented for Linux and macOS only".into())
}

#[cfg(unix)]
fn close_library(handle: *mut c_void) {
    // SAFETY: a handle from dlopen whose symbols were not kept.
    unsafe { libc::dlclose(handle) };
}

#[cfg(not(unix))]
fn close_library(_handle: *mut c_void) {}

#[cfg(unix)]
fn symbol(handle: *mut c_void, name: &str) -> Option<*mut c_void> {
    let c = CString::new(name).ok()?;
    // SAFETY: dlsym on a handle from dlopen with a valid C string.
    let p = unsafe { libc::dlsym(handle, c.as_ptr()) };
    (!p.is_null()).then_some(p)
}

#[cfg(not(unix))]
fn symbol(_handle: *mut c_void, _name: &str) -> Option<*mut c_void> {
    None
}

impl Liblsl {
    /// Loads liblsl from the first candidate that works ([`candidates`]).
    pub fn load() -> Result<Liblsl> {
        let mut tried = Vec::new();
        for (path, from) in candidates().into_iter().chain(std::iter::once_with(pylsl_candidates).flatten()) {
            match open_library(&path).and_then(|h| Liblsl::resolve(h, &path).inspect_err(|_| close_library(h))) {
                Ok(lib) => return Ok(lib),
                Err(e) => tried.push(format!("  {path} ({from}): {e}")),
            }
        }
        if !tried.iter().any(|t| t.contains("pylsl package")) {
            tried.push("  no installed pylsl package found through python3".into());
        }
        err(format!(
            "--output lsl: needs liblsl, the Lab Streaming Layer library, and none could be loaded:\n{}\n\
             Install it, e.g. `python3 -m pip install pylsl` (its wheel ships liblsl, found here through python3), \
             or set FINGERTRACK_LIBLSL=/path/to/liblsl.so",
            tried.join("\n")
        ))
    }

    fn resolve(h: *mut c_void, path: &str) -> std::result::Result<Liblsl, String> {
        let get = |name: &str| symbol(h, name).ok_or_else(|| format!("has no {name}: not liblsl?"));
        // SAFETY: each address is liblsl's function of that name, with the C signature declared
        // in lsl_c.h, which the types above restate.
        unsafe {
            let version: LibraryVersion = std::mem::transmute::<*mut c_void, LibraryVersion>(get("lsl_library_version")?);
            let lib = Liblsl {
                path: path.to_string(),
                version: version(),
                create_streaminfo: std::mem::transmute::<*mut c_void, CreateStreaminfo>(get("lsl_create_streaminfo")?),
                get_desc: std::mem::transmute::<*mut c_void, GetDesc>(get("lsl_get_desc")?),
                append_child: std::mem::transmute::<*mut c_void, AppendChild>(get("lsl_append_child")?),
                append_child_value: std::mem::transmute::<*mut c_void, AppendChildValue>(get("lsl_append_child_value")?),
                create_outlet: std::mem::transmute::<*mut c_void, CreateOutlet>(get("lsl_create_outlet")?),
                push_sample_ftp: std::mem::transmute::<*mut c_void, PushSampleFtp>(get("lsl_push_sample_ftp")?),
                local_clock: std::mem::transmute::<*mut c_void, LocalClock>(get("lsl_local_clock")?),
                destroy_outlet: std::mem::transmute::<*mut c_void, Destroy>(get("lsl_destroy_outlet")?),
                destroy_streaminfo: std::mem::transmute::<*mut c_void, Destroy>(get("lsl_destroy_streaminfo")?),
            };
            if lib.version < 110 {
                return Err(format!("is liblsl {}.{}; 1.10 or later is needed", lib.version / 100, lib.version % 100));
            }
            Ok(lib)
        }
    }

    /// The LSL clock (s).
    pub fn local_clock(&self) -> f64 {
        // SAFETY: no arguments, returns a double.
        unsafe { (self.local_clock)() }
    }
}

fn cstr(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// One hand's outlet.
struct HandStream {
    hand: String,
    fingers: Vec<Finger>,
    outlet: *mut c_void,
    name: String,
}

/// The LSL streams of one `--output lsl:NAME`.
pub struct LslOutput {
    name: String,
    lib: Liblsl,
    streams: Vec<HandStream>,
    mapping: ClockMapping,
    sample: Vec<f32>,
    samples: u64,
    push_errors: u64,
}

// SAFETY: the outlets are used from one thread at a time (the sinks' owner); liblsl outlets may
// be moved between threads.
unsafe impl Send for LslOutput {}

impl LslOutput {
    /// Loads liblsl (the streams are created by [`LslOutput::describe`]).
    pub fn open(name: &str) -> Result<LslOutput> {
        if name.is_empty() {
            return err("output lsl:NAME needs a stream name, e.g. lsl:fingertrack");
        }
        let lib = Liblsl::load()?;
        Ok(LslOutput { name: name.to_string(), lib, streams: Vec::new(), mapping: ClockMapping::default(), sample: Vec::new(), samples: 0, push_errors: 0 })
    }

    /// Creates one outlet per hand of the device file, announced at `nominal_rate_hz` (0 when
    /// unknown: irregular).
    pub fn describe(&mut self, device: &DeviceConfig, nominal_rate_hz: Option<f64>) -> Result<()> {
        if !self.streams.is_empty() {
            return Ok(());
        }
        let rate = nominal_rate_hz.filter(|r| r.is_finite() && *r > 0.0).unwrap_or(0.0);
        for h in &device.hands {
            let stream_name = format!("{}-{}", self.name, h.name);
            let chans = channels(&h.fingers);
            let source_id = format!("fingertrack:{}:{}", self.name, h.name);
            let l = &self.lib;
            // SAFETY: liblsl calls with valid C strings; every returned handle is checked.
            let outlet = unsafe {
                let info = (l.create_streaminfo)(cstr(&stream_name).as_ptr(), c"MoCap".as_ptr(), chans.len() as i32, rate, CF_FLOAT32, cstr(&source_id).as_ptr());
                if info.is_null() {
                    return err(format!("lsl: liblsl could not describe stream {stream_name:?}"));
                }
                let desc = (l.get_desc)(info);
                let child = |parent: *mut c_void, name: &str| (l.append_child)(parent, cstr(name).as_ptr());
                let value = |parent: *mut c_void, name: &str, v: &str| {
                    (l.append_child_value)(parent, cstr(name).as_ptr(), cstr(v).as_ptr());
                };
                let xml_channels = child(desc, "channels");
                for ch in &chans {
                    let c = child(xml_channels, "channel");
                    value(c, "label", &ch.label);
                    if !ch.marker.is_empty() {
                        value(c, "marker", &ch.marker);
                    }
                    value(c, "object", &h.name);
                    value(c, "type", ch.kind);
                    value(c, "unit", ch.unit);
                }
                let hand = child(desc, "hand");
                value(hand, "name", &h.name);
                value(hand, "side", h.side.name());
                value(hand, "target", &h.target.to_string());
                value(hand, "fingers", &h.fingers.iter().map(|f| f.name()).collect::<Vec<_>>().join(" "));
                let acq = child(desc, "acquisition");
                value(acq, "manufacturer", "fingertrack");
                value(acq, "model", concat!("fingertrack ", env!("CARGO_PKG_VERSION"), " hand model (inverse kinematics on optical markers)"));
                value(acq, "compensated_lag", "0");
                let timing = child(desc, "timing");
                value(timing, "source", "DTrack frame time stamp (ts)");
                value(timing, "mapping", "ts + offset; offset = LSL clock - ts at the first stamped frame, taken anew when off by more than 0.5 s");
                value(timing, "state_codes", "2 measured, 1 predicted, 0 lost");
                let outlet = (l.create_outlet)(info, 0, MAX_BUFFERED_S);
                // The outlet keeps its own copy of the description.
                (l.destroy_streaminfo)(info);
                outlet
            };
            if outlet.is_null() {
                return err(format!("lsl: liblsl could not open an outlet for stream {stream_name:?}"));
            }
            eprintln!(
                "output lsl:{}: stream {stream_name:?} (MoCap, {} float32 channels, {}) via liblsl {}.{} ({})",
                self.name,
                chans.len(),
                if rate > 0.0 { format!("{rate} Hz") } else { "irregular rate: no frame_rate_hz in the device file".into() },
                self.lib.version / 100,
                self.lib.version % 100,
                self.lib.path
            );
            self.streams.push(HandStream { hand: h.name.clone(), fingers: h.fingers.clone(), outlet, name: stream_name });
        }
        Ok(())
    }

    /// Pushes one sample per hand stream.
    pub fn push(&mut self, result: &FrameResult) -> Result<()> {
        if self.streams.is_empty() {
            return err("an lsl: output needs the device's hands (Sinks::describe_hands was not called)");
        }
        let now = self.lib.local_clock();
        let stamp = self.mapping.stamp(result.ts, now);
        for s in &self.streams {
            fill_sample(&mut self.sample, &s.fingers, result.hands.iter().find(|h| h.name == s.hand));
            // SAFETY: the outlet is live and the sample has exactly its channel count.
            let e = unsafe { (self.lib.push_sample_ftp)(s.outlet, self.sample.as_ptr(), stamp, 1) };
            if e != 0 {
                self.push_errors += 1;
                if self.push_errors <= 5 {
                    eprintln!("warning: output lsl:{}: liblsl error {e} pushing to {:?} (counted; streaming goes on)", self.name, s.name);
                }
            }
        }
        self.samples += 1;
        Ok(())
    }

    /// The summary line.
    pub fn summary(&self) -> String {
        format!(
            "output lsl:{}: {} samples to each of {} stream(s), clock offset {}, re-anchored {} times, {} push errors",
            self.name,
            self.samples,
            self.streams.len(),
            self.mapping.offset.map_or("not taken (no time stamps)".into(), |o| format!("{o:.6} s")),
            self.mapping.reanchored,
            self.push_errors
        )
    }
}

impl Drop for LslOutput {
    fn drop(&mut self) {
        for s in &self.streams {
            // SAFETY: each outlet was created by liblsl and is destroyed once.
            unsafe { (self.lib.destroy_outlet)(s.outlet) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fingertrack_core::Side;
    use fingertrack_core::output::{FingerAngles, FingerResult, LongFingerDegrees};
    use fingertrack_core::rigid::RigidTransform;
    use glam::DVec3;

    #[test]
    fn channels_of_a_hand() {
        let ch = channels(&Finger::ALL);
        assert_eq!(ch.len(), 1 + (12 + 2 + 2) + 4 * (12 + 4 + 2));
        assert_eq!(ch[1].label, "thumb_cmc_x");
        assert_eq!((ch[1].kind, ch[1].unit, ch[1].marker.as_str()), ("PositionX", "millimeters", "thumb_cmc"));
        assert_eq!(ch[13].label, "thumb_mcp_deg");
        assert_eq!(ch[15].label, "thumb_confidence");
        assert_eq!(ch[16].label, "thumb_state");
        assert_eq!(ch[17].label, "index_mcp_x");
        assert_eq!(ch.last().unwrap().label, "little_state");
    }

    #[test]
    fn samples_follow_the_channels() {
        let fingers = [Finger::Thumb, Finger::Index];
        let mut index = FingerResult::empty(Finger::Index);
        index.state = FingerState::Predicted;
        index.has_joints = true;
        index.confidence = 0.5;
        index.joints = [DVec3::new(1.0, 2.0, 3.0), DVec3::new(4.0, 5.0, 6.0), DVec3::new(7.0, 8.0, 9.0), DVec3::new(10.0, 11.0, 12.5)];
        index.anatomical_deg = FingerAngles::LongFinger(LongFingerDegrees { mcp_flexion: 10.0, mcp_abduction: -2.0, pip: 30.0, dip: 20.0 });
        let hand = HandResult { name: "right".into(), side: Side::Right, id: 0, tracked: true, hand_pose: RigidTransform::IDENTITY, fingers: vec![FingerResult::empty(Finger::Thumb), index], angles_zero: fingertrack_core::output::AnglesZero::FlatHand };
        let mut s = Vec::new();
        fill_sample(&mut s, &fingers, Some(&hand));
        assert_eq!(s.len(), channels(&fingers).len());
        assert_eq!(s[0], 1.0);
        assert!(s[1..15].iter().all(|v| v.is_nan()), "thumb without joints: NaN");
        assert_eq!(&s[15..17], &[0.0, 0.0]);
        assert_eq!(&s[17..29], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.5]);
        assert_eq!(&s[29..35], &[10.0, -2.0, 30.0, 20.0, 0.5, 1.0]);
        let not_tracked = HandResult { tracked: false, ..hand };
        fill_sample(&mut s, &fingers, Some(&not_tracked));
        assert_eq!(s[0], 0.0);
        assert_eq!(&s[33..35], &[0.0, 0.0]);
        fill_sample(&mut s, &fingers, None);
        assert_eq!(s.len(), 35);
    }

    #[test]
    fn the_clock_mapping_keeps_dtracks_spacing_and_reanchors_on_jumps() {
        let mut m = ClockMapping::default();
        assert_eq!(m.stamp(Some(100.0), 5000.0), 5000.0);
        assert_eq!(m.offset, Some(4900.0));
        // Later frames keep DTrack's spacing whatever the push time's jitter.
        assert_eq!(m.stamp(Some(100.25), 5000.31), 5000.25);
        assert_eq!(m.stamp(Some(100.5), 5000.5), 5000.5);
        assert_eq!(m.reanchored, 0);
        // DTrack restarted: ts jumps back.
        assert_eq!(m.stamp(Some(3.0), 5001.0), 5001.0);
        assert_eq!(m.reanchored, 1);
        assert_eq!(m.stamp(None, 5002.0), 5002.0, "no ts: the push time");
        assert_eq!(m.stamp(Some(f64::NAN), 5003.0), 5003.0);
        assert_eq!(m.reanchored, 1);
    }

    #[test]
    fn a_missing_library_is_a_clear_error() {
        let e = open_library("/nonexistent/liblsl.so").unwrap_err();
        assert!(!e.is_empty());
    }
}
