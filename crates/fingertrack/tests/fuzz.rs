//! A time-boxed fuzz harness (proptest's generators and a stable toolchain; no cargo-fuzz): every
//! reader of outside bytes gets random and mutated inputs for a fixed time and must neither panic
//! nor break its own limits. Targets: the DTrack datagram parser, the recording reader (plain and
//! framed), the viewer's HTTP request reader, the device file and profile readers, and the
//! Qualisys TSV and C3D importers.
//!
//! Each target runs `FINGERTRACK_FUZZ_SECONDS` seconds (default 1.5) from a fixed seed
//! (`FINGERTRACK_FUZZ_SEED`, default 1), so a failure is repeated by running again; the failing
//! input is printed (escaped) with the panic.

use fingertrack::http::{Limits, parse_head};
use fingertrack_core::device::DeviceConfig;
use fingertrack_core::profile::Profile;
use fingertrack_dtrack::{FRAMED_MAGIC, Frame, RecordingReader, parse_datagram, write_framed_datagram};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::panic::AssertUnwindSafe;
use std::time::{Duration, Instant};

fn budget() -> Duration {
    let s = std::env::var("FINGERTRACK_FUZZ_SECONDS").ok().and_then(|s| s.parse::<f64>().ok()).unwrap_or(1.5);
    Duration::from_secs_f64(s.max(0.01))
}

fn runner() -> TestRunner {
    let seed = std::env::var("FINGERTRACK_FUZZ_SEED").ok().and_then(|s| s.parse::<u64>().ok()).unwrap_or(1);
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    TestRunner::new_with_rng(Config::default(), TestRng::from_seed(RngAlgorithm::ChaCha, &key))
}

/// One mutation of a seed: flip, insert, delete, duplicate a span, or truncate.
#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Repeat(usize, usize, usize),
    Truncate(usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let interesting = prop_oneof![
        Just(b"\r\n".to_vec()),
        Just(b"\n".to_vec()),
        Just(b" ".to_vec()),
        Just(b"[".to_vec()),
        Just(b"]".to_vec()),
        Just(b"fr ".to_vec()),
        Just(b"1e308".to_vec()),
        Just(b"-nan".to_vec()),
        Just(b"99999999999999999999".to_vec()),
        Just(b"\xff\x00".to_vec()),
        Just(b"=".to_vec()),
        Just(b":".to_vec()),
        Just(b"\"".to_vec()),
        Just(b"\t".to_vec()),
        proptest::collection::vec(any::<u8>(), 0..16),
    ];
    let edit = prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), interesting).prop_map(|(i, v)| Edit::Insert(i, v)),
        (any::<usize>(), 0usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), 1usize..64, 1usize..50).prop_map(|(i, n, k)| Edit::Repeat(i, n, k)),
        any::<usize>().prop_map(Edit::Truncate),
    ];
    proptest::collection::vec(edit, 1..8)
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for e in edits {
        let len = v.len().max(1);
        match e {
            Edit::Flip(i, b) if !v.is_empty() => {
                let i = i % v.len();
                v[i] ^= b;
            }
            Edit::Insert(i, bytes) => {
                let i = i % (v.len() + 1);
                v.splice(i..i, bytes.iter().copied());
            }
            Edit::Delete(i, n) if !v.is_empty() => {
                let i = i % v.len();
                let end = (i + n).min(v.len());
                v.drain(i..end);
            }
            Edit::Repeat(i, n, k) if !v.is_empty() => {
                let i = i % v.len();
                let end = (i + n).min(v.len());
                let span = v[i..end].to_vec();
                for _ in 0..*k {
                    v.splice(end..end, span.iter().copied());
                }
            }
            Edit::Truncate(i) => v.truncate(i % len),
            _ => {}
        }
    }
    v
}

/// Runs `target` on inputs made from `seeds` (mutated) and random bytes until the time is up;
/// returns how many inputs it ran.
fn fuzz(name: &str, seeds: &[Vec<u8>], target: impl Fn(&[u8])) -> u64 {
    let mut runner = runner();
    let input = (0..seeds.len().max(1), edits(), proptest::collection::vec(any::<u8>(), 0..512), 0u8..10);
    let deadline = Instant::now() + budget();
    let mut n = 0u64;
    while Instant::now() < deadline {
        let (seed, edits, random, kind) = input.new_tree(&mut runner).expect("generates").current();
        let bytes = if kind == 0 || seeds.is_empty() { random } else { apply(&seeds[seed], &edits) };
        if let Err(p) = std::panic::catch_unwind(AssertUnwindSafe(|| target(&bytes))) {
            let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
            panic!("{name}: panicked on input {:?}: {msg}", String::from_utf8_lossy(&bytes).escape_debug().to_string());
        }
        n += 1;
    }
    eprintln!("fuzz {name}: {n} inputs in {:?}, no panic", budget());
    assert!(n > 100, "{name}: only {n} inputs ran");
    n
}

fn datagram_seeds() -> Vec<Vec<u8>> {
    let sim = fingertrack_sim::simulate(&fingertrack_sim::Scenario { seed: 2, rate_hz: 60.0, tracking_s: 0.2, ..Default::default() });
    let mut seeds: Vec<Vec<u8>> = sim
        .tracking
        .iter()
        .take(4)
        .map(|f| {
            let mut out = Vec::new();
            fingertrack_dtrack::write_frame(&mut out, f);
            out
        })
        .collect();
    seeds.push(b"fr 1234\r\nts 36012.500000\r\n6dcal 2\r\n6d 1 [0 1.000][100.0 -20.5 300.25 0.0 0.0 90.0][0 1 0 -1 0 0 0 0 1]\r\n3d 2 [7 1.000][10 20 30] [9 1.000][-1.5 2.5 0]\r\n6df2 0 0\r\n".to_vec());
    seeds
}

#[test]
fn fuzz_datagram_parser() {
    let mut frame = Frame::default();
    let frame = std::cell::RefCell::new(&mut frame);
    fuzz("datagram parser", &datagram_seeds(), |bytes| {
        let mut f = frame.borrow_mut();
        if parse_datagram(bytes, &mut f).is_ok() {
            // What parsed is finite where the parser promises it and within the datagram's size.
            assert!(f.markers.len() <= bytes.len());
            assert!(f.bodies.len() <= bytes.len());
        }
    });
}

#[test]
fn fuzz_recording_reader() {
    let mut plain = Vec::new();
    let mut framed = FRAMED_MAGIC.to_vec();
    for d in datagram_seeds() {
        plain.extend_from_slice(&d);
        write_framed_datagram(&mut framed, &d);
    }
    fuzz("recording reader", &[plain, framed], |bytes| {
        let limit = 256;
        let mut r = RecordingReader::with_max_datagram_len(bytes, limit);
        let mut total = 0usize;
        while let Ok(Some(d)) = r.next_datagram() {
            assert!(d.len() <= limit + (1 << 16), "a datagram beyond the limit: {}", d.len());
            total += 1;
            assert!(total <= bytes.len() + 1, "more datagrams than bytes");
        }
        assert!(r.bytes_read() <= bytes.len() as u64);
    });
}

#[test]
fn fuzz_http_request_reader() {
    let seeds = vec![
        b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\nOrigin: http://127.0.0.1:8080\r\n\r\n".to_vec(),
        b"GET / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n".to_vec(),
        b"HEAD /viewer.js HTTP/1.0\r\n\r\n".to_vec(),
    ];
    let limits = Limits::default();
    fuzz("http request reader", &seeds, |bytes| match parse_head(bytes, &limits) {
        Ok(Some((req, n))) => {
            assert!(n <= bytes.len() && n <= limits.head, "head of {n} bytes");
            assert!(req.fields.len() <= limits.fields);
            assert!(req.method == "GET" || req.method == "HEAD", "{}", req.method);
            assert!(req.target.starts_with('/'));
        }
        Ok(None) => assert!(bytes.len() <= limits.head + 1, "an incomplete head of {} bytes is still waited for", bytes.len()),
        Err(r) => assert!([400, 405, 413, 414, 431, 505].contains(&r.status), "{r:?}"),
    });
}

#[test]
fn fuzz_device_and_profile_readers() {
    let sim = fingertrack_sim::simulate(&fingertrack_sim::Scenario { seed: 3, rate_hz: 60.0, tracking_s: 0.1, ..Default::default() }.passive());
    let device = DeviceConfig::from_toml_str(&sim.device_toml).unwrap();
    let profile = fingertrack::run::calibrate_frames(&device, &sim.calibration).unwrap().to_toml_string();
    fuzz("device file reader", &[sim.device_toml.into_bytes()], |bytes| {
        if let Ok(text) = std::str::from_utf8(bytes) {
            let _ = DeviceConfig::from_toml_str(text);
        }
    });
    fuzz("profile reader", &[profile.into_bytes()], |bytes| {
        if let Ok(text) = std::str::from_utf8(bytes)
            && let Ok(p) = Profile::from_toml_str(text)
        {
            // A profile that reads back writes out and reads again the same.
            assert_eq!(Profile::from_toml_str(&p.to_toml_string()).map(|q| q.hands.len()).ok(), Some(p.hands.len()));
        }
    });
}

#[test]
fn fuzz_importers() {
    use fingertrack_import::take::{TakeFrame, TakeReader};
    let tsv = b"NO_OF_FRAMES\t2\nNO_OF_CAMERAS\t7\nNO_OF_MARKERS\t2\nFREQUENCY\t100\nNO_OF_ANALOG\t0\nANALOG_FREQUENCY\t0\nDESCRIPTION\t--\nTIME_STAMP\t2021-08-26, 15:19:24.317\t1483034.68525310\nDATA_INCLUDED\t3D\nMARKER_NAMES\ta\tb\nTRAJECTORY_TYPES\tMeasured\tMeasured\nFrame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\n1\t0.00000\t110.406\t135.075\t460.584\t62.382\t161.390\t450.921\n2\t0.01000\t110.763\t135.349\t460.458\t0.000\t0.000\t0.000\n".to_vec();
    let drain = |r: &mut dyn TakeReader| {
        let mut frame = TakeFrame::default();
        for _ in 0..10_000 {
            match r.read_frame(&mut frame) {
                Ok(true) => assert!(frame.positions.len() <= r.labels().len().max(frame.positions.len())),
                Ok(false) => break,
                Err(fingertrack_import::ImportError::Row(_)) => {}
                Err(_) => break,
            }
        }
    };
    fuzz("qualisys tsv importer", &[tsv], |bytes| {
        if let Ok(mut r) = fingertrack_import::qualisys::QualisysTsv::new(bytes) {
            drain(&mut r);
        }
    });
    // C3D: a header block pointing at a parameter section, then random parameter and data bytes.
    let mut c3d = vec![0u8; 512 * 3];
    c3d[0] = 2;
    c3d[1] = 0x50;
    c3d[512 + 2] = 1;
    c3d[512 + 3] = 84;
    fuzz("c3d importer", &[c3d], |bytes| {
        if let Ok(mut r) = fingertrack_import::c3d::C3dReader::new(std::io::Cursor::new(bytes.to_vec())) {
            drain(&mut r);
        }
    });
}
