//! A small, seeded, portable random number generator: xoshiro256** (Blackman & Vigna) seeded
//! through splitmix64, with Box–Muller Gaussians. No dependency, identical streams on every
//! platform, so a seed names one simulation forever.

pub use fingertrack_fit::splitmix64;
use glam::{DMat3, DQuat, DVec3};

/// xoshiro256** with a cached second Box–Muller deviate.
#[derive(Clone, Debug, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Rng {
    /// A generator whose state is four splitmix64 outputs of `seed` (never the all-zero state).
    pub fn new(seed: u64) -> Rng {
        let mut sm = seed;
        let s = [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)];
        Rng::from_state(s)
    }

    /// A generator with this raw state (an all-zero state is replaced by `Rng::new(0)`'s).
    pub fn from_state(s: [u64; 4]) -> Rng {
        if s == [0; 4] {
            return Rng::new(0);
        }
        Rng { s, spare: None }
    }

    /// An independent stream derived from `seed` and a stream number (for separate concerns
    /// such as motion and noise, so that changing one never shifts the other).
    pub fn stream(seed: u64, stream: u64) -> Rng {
        let mut sm = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mixed = splitmix64(&mut sm);
        Rng::new(mixed ^ stream)
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1), 53 bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n) (n > 0), without modulo bias (Lemire's multiply-and-reject).
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "Rng::below(0)");
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u128::from(self.next_u64()) * u128::from(n);
            if (m as u64) >= threshold {
                return (m >> 64) as u64;
            }
        }
    }

    /// Standard normal deviate (Box–Muller, both deviates used).
    pub fn gauss(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// Normal deviate with this mean and standard deviation.
    #[inline]
    pub fn normal(&mut self, mean: f64, sd: f64) -> f64 {
        mean + sd * self.gauss()
    }

    /// Normal deviate clamped to ±`limit` standard deviations (for sizes that must stay plausible).
    pub fn normal_clamped(&mut self, mean: f64, sd: f64, limit: f64) -> f64 {
        mean + sd * self.gauss().clamp(-limit, limit)
    }

    /// A vector of three independent normal deviates with this standard deviation.
    pub fn gauss_vec(&mut self, sd: f64) -> DVec3 {
        DVec3::new(self.gauss(), self.gauss(), self.gauss()) * sd
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vector(&mut self) -> DVec3 {
        loop {
            let v = self.gauss_vec(1.0);
            let l = v.length();
            if l > 1e-6 {
                return v / l;
            }
        }
    }

    /// A uniformly distributed rotation (a normalised 4-D Gaussian quaternion).
    pub fn rotation(&mut self) -> DMat3 {
        loop {
            let q = DQuat::from_xyzw(self.gauss(), self.gauss(), self.gauss(), self.gauss());
            let l = q.length();
            if l > 1e-6 {
                return DMat3::from_quat(q / l);
            }
        }
    }

    /// Fisher–Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xoshiro256starstar_matches_the_reference_implementation() {
        // From state {1, 2, 3, 4}: the values rand_xoshiro pins against xoshiro256starstar.c.
        let mut r = Rng::from_state([1, 2, 3, 4]);
        let expected = [
            11520u64,
            0,
            1509978240,
            1215971899390074240,
            1216172134540287360,
            607988272756665600,
            16172922978634559625,
            8476171486693032832,
            10595114339597558777,
            2904607092377533576,
        ];
        for e in expected {
            assert_eq!(r.next_u64(), e);
        }
    }

    #[test]
    fn gaussian_moments() {
        let mut r = Rng::new(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.gauss()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        // Standard errors: mean 1/√n ≈ 0.0022, variance √(2/n) ≈ 0.0032, kurtosis √(24/n) ≈ 0.011.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
        assert!((kurt - 3.0).abs() < 0.06, "{kurt}");
        // P(|z| > 2) = 4.55 %.
        let tail = xs.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!((tail - 0.0455).abs() < 0.003, "{tail}");
    }

    #[test]
    fn uniform_and_below_are_in_range_and_unbiased() {
        let mut r = Rng::new(3);
        let mut counts = [0usize; 6];
        for _ in 0..60_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            counts[r.below(6) as usize] += 1;
        }
        // Expected 10 000 each, SD ≈ 91.
        for c in counts {
            assert!((c as f64 - 10_000.0).abs() < 500.0, "{counts:?}");
        }
    }

    #[test]
    fn shuffle_is_a_permutation_and_moves_things() {
        let mut r = Rng::new(11);
        let mut v: Vec<u32> = (0..50).collect();
        r.shuffle(&mut v);
        let mut sorted = v.clone();
        sorted.sort();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
        assert_ne!(v, sorted);
    }

    #[test]
    fn rotations_are_proper_and_spread_over_the_sphere() {
        let mut r = Rng::new(5);
        let mut mean_x = DVec3::ZERO;
        for _ in 0..2000 {
            let m = r.rotation();
            assert!((m.determinant() - 1.0).abs() < 1e-12);
            assert!(((m.transpose() * m) - DMat3::IDENTITY).abs().to_cols_array().iter().all(|e| *e < 1e-12));
            mean_x += m.x_axis;
        }
        // A uniform rotation sends x anywhere: the mean image tends to zero (SD per axis ≈ 0.013).
        assert!((mean_x / 2000.0).length() < 0.06, "{mean_x}");
    }

    #[test]
    fn streams_differ() {
        let a: Vec<u64> = {
            let mut r = Rng::stream(1, 1);
            (0..4).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::stream(1, 2);
            (0..4).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = Rng::stream(1, 1);
            (0..4).map(|_| r.next_u64()).collect()
        };
        assert_ne!(a, b);
        assert_eq!(a, c);
    }
}
