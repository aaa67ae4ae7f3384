//! A seed names one session: a fingerprint of every number the simulator produces is the same on
//! every run.

use fingertrack_core::output::FrameResult;
use fingertrack_dtrack::Frame;
use fingertrack_core::Side;
use fingertrack_sim::{PointLabel, Scenario, Simulation, simulate};

/// FNV-1a over 64-bit words.
struct Fingerprint(u64);

impl Fingerprint {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01B3);
        }
    }
    fn f(&mut self, x: f64) {
        self.word(x.to_bits());
    }
    fn fs(&mut self, xs: &[f64]) {
        xs.iter().for_each(|x| self.f(*x));
    }
    fn frame(&mut self, f: &Frame) {
        self.word(f.number);
        self.f(f.ts.unwrap_or(f64::NAN));
        self.word(f.bodies_calibrated.map_or(u64::MAX, u64::from));
        self.word(f.bodies.len() as u64);
        for b in &f.bodies {
            self.word(u64::from(b.id));
            self.f(b.quality);
            self.fs(&b.position);
            self.fs(&b.rotation);
        }
        self.word(f.markers.len() as u64);
        for m in &f.markers {
            self.word(u64::from(m.id));
            self.f(m.quality);
            self.fs(&m.position);
        }
    }
    fn truth(&mut self, r: &FrameResult) {
        self.word(r.frame);
        self.f(r.ts.unwrap_or(f64::NAN));
        for h in &r.hands {
            h.name.bytes().for_each(|b| self.word(u64::from(b)));
            self.word(h.side as u64);
            self.word(u64::from(h.id));
            self.word(u64::from(h.tracked));
            self.fs(&h.hand_pose.rotation.to_cols_array());
            self.fs(&h.hand_pose.translation.to_array());
            for f in &h.fingers {
                self.word(f.finger as u64);
                self.word(f.state as u64);
                self.word(u64::from(f.has_joints));
                f.joints.iter().for_each(|j| self.fs(&j.to_array()));
                // Four angle words per finger (the thumb's two, then two zeros) and three lengths.
                let mut angles = [0.0; 4];
                angles.iter_mut().zip(f.angles_deg.named()).for_each(|(slot, (_, a))| *slot = a);
                self.fs(&angles);
                self.fs(&f.lengths.named().map(|(_, l)| l).collect::<Vec<_>>());
                self.f(f.confidence);
                self.fs(&f.outer_frame.to_cols_array());
                self.fs(&f.tip_hand.to_array());
                self.f(f.tip_radius);
            }
        }
    }
}

/// A label as one word: the marker name (default settings: one hand, no ghosts).
fn label_word(l: &PointLabel) -> u64 {
    match l {
        PointLabel::Marker { hand: 0, name } => name.index() as u64,
        other => panic!("default settings gave {other:?}"),
    }
}

fn fingerprint(sim: &Simulation) -> u64 {
    let mut p = Fingerprint(0xCBF2_9CE4_8422_2325);
    sim.device_toml.bytes().for_each(|b| p.word(u64::from(b)));
    for (frames, labels) in [(&sim.calibration, &sim.calibration_labels), (&sim.tracking, &sim.tracking_labels)] {
        assert_eq!(frames.len(), labels.len());
        for (f, l) in frames.iter().zip(labels) {
            p.frame(f);
            l.iter().for_each(|l| p.word(label_word(l)));
        }
    }
    sim.calibration_truth.iter().chain(&sim.truth).for_each(|r| p.truth(r));
    sim.calibration_phases.iter().for_each(|ph| p.word(*ph as u64));
    for t in &sim.target_truth {
        p.fs(&t.rotation.to_cols_array());
        p.fs(&t.translation.to_array());
    }
    p.0
}

#[test]
fn a_seed_reproduces_its_session_exactly() {
    let other = Scenario { seed: 5, side: Side::Left, slot_phase: 3, calibration_s: 7.0, tracking_s: 6.0, ..Scenario::default().passive() };
    for s in [Scenario::default(), other] {
        let a = fingerprint(&simulate(&s));
        let b = fingerprint(&simulate(&s));
        assert_eq!(a, b, "seed {}: {a:#018x} vs {b:#018x}", s.seed);
        let shifted = fingerprint(&simulate(&Scenario { seed: s.seed + 1, ..s.clone() }));
        assert_ne!(a, shifted, "another seed, another session");
    }
}
