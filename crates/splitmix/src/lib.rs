//! `splitmix`: SplitMix64 (Steele, Lea & Flood 2014), the project's one
//! deterministic random generator: its whole state is one `u64`, so a run
//! depends on its seed alone, on every platform. The weights of
//! `mann_core::MannParameters::random`, the trainer's shuffles, masks and
//! initial weights (`mann_train::Rng`) and the synthesiser's takes
//! (`quadruped_synth::rng::Rng`) all step it; each of those keeps its own
//! seeding and distributions on top.
//!
//! ```
//! let mut state = 7;
//! let u = splitmix::unit(splitmix::next(&mut state));
//! assert!((0.0..1.0).contains(&u));
//! ```

/// The generator's increment (2⁶⁴ / φ, odd); also what some seeds are mixed with.
pub const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// Advances `state` by one step and returns the step's output.
#[inline]
pub fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(GAMMA);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// An output's top 24 bits as a float uniform in [0, 1) (every value exact).
#[inline]
pub fn unit(bits: u64) -> f32 {
    (bits >> 40) as f32 / (1u64 << 24) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_sequence() {
        // SplitMix64 from state 0 (the published test vector).
        let mut s = 0;
        assert_eq!([next(&mut s), next(&mut s)], [0xE220_A839_7B1D_CDAF, 0x6E78_9E6A_A1B9_65F4]);
        assert_eq!(unit(u64::MAX), 1.0 - 1.0 / (1u64 << 24) as f32);
        assert_eq!(unit(0), 0.0);
    }
}
