//! Smooth, seeded signals the motions are made of: sums of a few sinusoids, smooth windows and a
//! periodic open–close cycle that really reaches both of its ends.

use crate::rng::Rng;
use std::f64::consts::TAU;

/// A sum of sinusoids `Σ aₖ·sin(2π fₖ t + φₖ)` with `Σ aₖ = 1`, so that its value stays in
/// [−1, 1]. Infinitely smooth.
#[derive(Clone, Debug, PartialEq)]
pub struct Wave {
    /// (amplitude, angular frequency rad/s, phase rad).
    terms: Vec<(f64, f64, f64)>,
}

impl Wave {
    /// `n` terms with frequencies uniform in [`f_lo`, `f_hi`] Hz, random phases and random
    /// relative amplitudes (normalised to sum 1).
    pub fn random(rng: &mut Rng, n: usize, f_lo: f64, f_hi: f64) -> Wave {
        let mut terms: Vec<(f64, f64, f64)> =
            (0..n.max(1)).map(|_| (rng.range(0.5, 1.0), TAU * rng.range(f_lo, f_hi), rng.range(0.0, TAU))).collect();
        let sum: f64 = terms.iter().map(|t| t.0).sum();
        for t in &mut terms {
            t.0 /= sum;
        }
        Wave { terms }
    }

    /// The zero signal.
    pub fn zero() -> Wave {
        Wave { terms: Vec::new() }
    }

    /// Value at time `t` (seconds), in [−1, 1].
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        self.terms.iter().map(|&(a, w, p)| a * (w * t + p).sin()).sum()
    }

    /// Time derivative at `t` (1/s).
    pub fn derivative(&self, t: f64) -> f64 {
        self.terms.iter().map(|&(a, w, p)| a * w * (w * t + p).cos()).sum()
    }

    /// The largest frequency of its terms (Hz).
    pub fn max_frequency_hz(&self) -> f64 {
        self.terms.iter().map(|t| t.1 / TAU).fold(0.0, f64::max)
    }

    /// `value` mapped from [−1, 1] onto [lo, hi].
    #[inline]
    pub fn between(&self, t: f64, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * 0.5 * (1.0 + self.value(t))
    }
}

/// Quintic smoothstep on [0, 1] (clamped outside): 0 and 1 with zero first and second derivatives
/// at both ends.
#[inline]
pub fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    // Clamped again: rounding can put the polynomial an ulp outside [0, 1] near the ends.
    (x * x * x * (x * (6.0 * x - 15.0) + 10.0)).clamp(0.0, 1.0)
}

/// A smooth window: 0 before `t0` and after `t1`, 1 between `t0 + ramp` and `t1 − ramp`, quintic
/// ramps in between (so a motion multiplied by it starts and stops at rest).
#[inline]
pub fn window(t: f64, t0: f64, t1: f64, ramp: f64) -> f64 {
    if ramp <= 0.0 {
        return if (t0..=t1).contains(&t) { 1.0 } else { 0.0 };
    }
    smoothstep((t - t0) / ramp).min(smoothstep((t1 - t) / ramp))
}

/// A periodic open–close cycle in [0, 1] whose phase advances at a gently varying rate: the value
/// is `smoothstep((1 − cos θ)/2)`, so it dwells at 0 (open) and 1 (closed) and reaches both
/// exactly once per cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct Cycle {
    /// Mean cycle frequency, Hz.
    pub frequency_hz: f64,
    /// Initial phase, rad.
    pub phase: f64,
    /// Relative rate modulation (0 = constant rate; must be < 1).
    pub warp: f64,
    /// Frequency of the rate modulation, Hz.
    pub warp_hz: f64,
    /// Phase of the rate modulation, rad.
    pub warp_phase: f64,
}

impl Cycle {
    /// A cycle of mean frequency in [`f_lo`, `f_hi`] Hz with a random phase and ±25 % rate changes.
    pub fn random(rng: &mut Rng, f_lo: f64, f_hi: f64) -> Cycle {
        Cycle {
            frequency_hz: rng.range(f_lo, f_hi),
            phase: rng.range(0.0, TAU),
            warp: 0.25,
            warp_hz: rng.range(0.05, 0.1),
            warp_phase: rng.range(0.0, TAU),
        }
    }

    /// The phase θ(t) = φ + 2πf·∫(1 + w·sin(2π f_w s + φ_w)) ds.
    pub fn theta(&self, t: f64) -> f64 {
        let ww = TAU * self.warp_hz;
        let integral = t + self.warp * (self.warp_phase.cos() - (ww * t + self.warp_phase).cos()) / ww;
        self.phase + TAU * self.frequency_hz * integral
    }

    /// Value in [0, 1] at time `t`.
    pub fn value(&self, t: f64) -> f64 {
        smoothstep(0.5 * (1.0 - self.theta(t).cos()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wave_is_bounded_and_its_derivative_matches_finite_differences() {
        let mut r = Rng::new(1);
        let w = Wave::random(&mut r, 3, 0.1, 1.0);
        let h = 1e-6;
        for i in 0..2000 {
            let t = i as f64 * 0.01;
            assert!(w.value(t).abs() <= 1.0 + 1e-12);
            let fd = (w.value(t + h) - w.value(t - h)) / (2.0 * h);
            assert!((fd - w.derivative(t)).abs() < 1e-6);
        }
        assert!(w.max_frequency_hz() <= 1.0 && w.max_frequency_hz() >= 0.1);
        // Amplitudes sum to one: the bound is attained in the limit, and a 3-term wave over 200 s
        // comes within 15 % of it.
        let peak = (0..200_000).map(|i| w.value(i as f64 * 0.001).abs()).fold(0.0, f64::max);
        assert!(peak > 0.85, "{peak}");
    }

    #[test]
    fn smoothstep_and_window_values() {
        assert_eq!(smoothstep(0.0), 0.0);
        assert_eq!(smoothstep(1.0), 1.0);
        assert_eq!(smoothstep(0.5), 0.5);
        assert_eq!(smoothstep(-3.0), 0.0);
        // 6x⁵ − 15x⁴ + 10x³ at x = 0.25: 0.005859375 − 0.05859375 + 0.15625 = 0.103515625.
        assert!((smoothstep(0.25) - 0.103515625).abs() < 1e-15);
        assert_eq!(window(5.0, 0.0, 10.0, 1.0), 1.0);
        assert_eq!(window(0.0, 0.0, 10.0, 1.0), 0.0);
        assert_eq!(window(10.0, 0.0, 10.0, 1.0), 0.0);
        assert!((window(9.5, 0.0, 10.0, 1.0) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn cycle_reaches_both_ends_every_period() {
        let mut r = Rng::new(2);
        let c = Cycle::random(&mut r, 0.15, 0.22);
        // θ advances by 2π·f·T on average: count closings (value > 0.999) and openings (< 0.001).
        let (mut closed, mut open, mut state) = (0, 0, 0);
        for i in 0..20_000 {
            let v = c.value(i as f64 * 0.001);
            assert!((0.0..=1.0).contains(&v));
            if v > 0.999 && state != 1 {
                closed += 1;
                state = 1;
            } else if v < 0.001 && state != -1 {
                open += 1;
                state = -1;
            }
        }
        // 20 s at 0.15–0.22 Hz (±25 % rate): 2–5 cycles.
        assert!((2..=6).contains(&closed) && (2..=6).contains(&open), "{closed} {open}");
        // θ' = 2πf(1 + w sin(...)) > 0: the phase never runs backwards.
        for i in 0..2000 {
            let t = i as f64 * 0.01;
            assert!(c.theta(t + 0.01) > c.theta(t));
        }
    }
}
