//! The contact step through the command line: `simulate --hand realistic-strapped
//! --calibration-contact-s`, `calibrate`, `track --output out.dtrack`; the `gl` output carries the
//! calibrated tip radii. (The contact step's accuracy is tested in
//! `fingertrack-core/tests/calibration_contact.rs`.)

use fingertrack_core::Finger;
use fingertrack_core::profile::Profile;
use std::process::Command;

const ONE_PER_SLOT: &str = "thumb_tip;thumb_nail;index;middle;ring;little";

/// The calibrated tip radius of a finger.
fn tip_radius(profile: &Profile, f: Finger) -> f64 {
    let h = &profile.hands[0];
    match f {
        Finger::Thumb => h.thumb.unwrap().tip_radius,
        _ => h.long_finger(f).unwrap().tip_radius,
    }
}

/// Through the command line: `simulate --hand realistic-strapped --calibration-contact-s`,
/// `calibrate`, `track --output out.dtrack`; every `gl` finger's radius is the calibrated one
/// (read from the written profile), not the default.
#[test]
fn gl_radius_is_the_calibrated_radius() {
    let dir = std::env::temp_dir().join(format!("fingertrack-test-{}-contact-gl", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_fingertrack");
    let run = |args: &[&str]| {
        let o = Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let d = |f: &str| dir.join(f).to_string_lossy().into_owned();
    run(&["simulate", "--out", &d(""), "--seed", "46", "--hand", "realistic-strapped", "--rate", "60", "--duration", "2", "--calibration-contact-s", "27", "--slots", ONE_PER_SLOT]);
    let log = run(&["calibrate", "--verbose", "--device", &d("device.toml"), "--input", &d("calib.dtrack"), "--out", &d("profile.toml")]);
    assert!(log.contains("contact: frames"), "{log}");
    run(&["track", "--device", &d("device.toml"), "--profile", &d("profile.toml"), "--input", &d("track.dtrack"), "--output", &d("out.dtrack")]);
    let profile = Profile::from_toml_str(&std::fs::read_to_string(d("profile.toml")).unwrap()).unwrap();
    let radii: Vec<f64> = Finger::ALL.iter().map(|f| tip_radius(&profile, *f)).collect();
    assert!(Finger::ALL.iter().zip(&radii).any(|(f, r)| *r != f.default_tip_radius_mm()), "{radii:?}");
    let bytes = std::fs::read(d("out.dtrack")).unwrap();
    let mut reader = fingertrack_dtrack::RecordingReader::new(std::io::BufReader::new(&bytes[..]));
    let mut seen = 0;
    while let Some(dg) = reader.next_datagram().unwrap() {
        let gl = fingertrack_dtrack::parse_gl_datagram(dg).unwrap();
        for hand in &gl.hands {
            for (k, finger) in hand.fingers.iter().take(hand.wire_finger_count()).enumerate() {
                if finger.radius == 0.0 {
                    // A finger without joints in this frame (not yet acquired) is written as zeros.
                    continue;
                }
                // Written with a fixed number of decimals.
                assert!((finger.radius - radii[k]).abs() < 1e-3, "gl radius {} vs profile {}", finger.radius, radii[k]);
                seen += 1;
            }
        }
    }
    assert!(seen > 100, "{seen} gl fingers");
    let _ = std::fs::remove_dir_all(&dir);
}
