//! SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA
//! 2014; Vigna's splitmix64.c): a 64-bit state advanced by the golden-ratio increment and mixed
//! into each output. It seeds the simulator's xoshiro256** and shuffles imported markers; one
//! definition, so that every seeded stream in fingertrack is the same on every platform.

/// One step of SplitMix64: advances `state` and returns the next output.
#[inline]
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A SplitMix64 generator: [`splitmix64`] on its own state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose state is `seed` (the first output is that of `seed + 0x9E37…7C15`).
    pub const fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        splitmix64(&mut self.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeds 0 and 1234567: the first outputs of Vigna's splitmix64.c as published in the test
    /// vectors of independent ports (seed 0: 16294208416658607535 = 0xE220A8397B1DCDAF,
    /// 7960286522194355700, 487617019471545679; seed 1234567: 6457827717110365317,
    /// 3203168211198807973, 9817491932198370423).
    #[test]
    fn seeds_zero_and_1234567_match_the_reference_outputs() {
        let mut s = 0u64;
        let got: Vec<u64> = (0..4).map(|_| splitmix64(&mut s)).collect();
        assert_eq!(got[..3], [16294208416658607535, 7960286522194355700, 487617019471545679]);
        assert_eq!(got, [0xE220_A839_7B1D_CDAF, 0x6E78_9E6A_A1B9_65F4, 0x06C4_5D18_8009_454F, 0xF88B_B8A8_724C_81EC]);
        let mut rng = SplitMix64::new(1_234_567);
        let got: Vec<u64> = (0..3).map(|_| rng.next_u64()).collect();
        assert_eq!(got, [6457827717110365317, 3203168211198807973, 9817491932198370423]);
    }

    /// Seed 1477776061723855037: the reference values the `rand_xoshiro` crate (rust-random/rngs,
    /// rand_xoshiro/src/splitmix64.rs, test `reference`) took from Vigna's splitmix64.c; the first
    /// twelve of its fifty.
    #[test]
    fn a_published_seed_matches_the_reference_outputs() {
        let mut rng = SplitMix64::new(1_477_776_061_723_855_037);
        let expected: [u64; 12] = [
            1985237415132408290,
            2979275885539914483,
            13511426838097143398,
            8488337342461049707,
            15141737807933549159,
            17093170987380407015,
            16389528042912955399,
            13177319091862933652,
            10841969400225389492,
            17094824097954834098,
            3336622647361835228,
            9678412372263018368,
        ];
        for e in expected {
            assert_eq!(rng.next_u64(), e);
        }
        // The free function and the generator are one stream.
        let (mut a, mut b) = (SplitMix64::new(99), 99u64);
        assert!((0..100).all(|_| a.next_u64() == splitmix64(&mut b)));
    }
}
