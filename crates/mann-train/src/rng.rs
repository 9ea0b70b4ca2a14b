//! The trainer's random source: the `splitmix` crate's SplitMix64 with the
//! distributions training draws (uniform, normal, index, shuffle).

/// A small deterministic generator ([`splitmix`]): training must be exactly
/// reproducible from a seed, including after `--resume`, so its whole state
/// is one `u64` that goes into the checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rng {
    pub state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self { state: seed ^ 0x6A09_E667_F3BC_C909 }
    }
    pub fn next_u64(&mut self) -> u64 {
        splitmix::next(&mut self.state)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f32 {
        splitmix::unit(self.next_u64())
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f32 {
        let u = 1.0 - self.uniform(); // (0, 1]: the logarithm stays finite
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }
    /// Uniform integer in 0..n.
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 11) as u128 * n as u128) >> 53) as usize
    }
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}
