//! A small deterministic random source (the `splitmix` crate's SplitMix64,
//! with the draws a take makes) and smooth noise, so a take depends on its
//! seed alone, on every platform.

/// SplitMix64 ([`splitmix`]): fast, and good enough for choosing a dog's next move.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ splitmix::GAMMA)
    }

    /// An independent stream for item `index` of a seed (clip `index` of a corpus).
    pub fn derive(seed: u64, index: u64) -> Self {
        let mut r = Rng::new(seed.wrapping_add(index.wrapping_mul(0xD1B5_4A32_D192_ED03)));
        r.next_u64();
        r
    }

    pub fn next_u64(&mut self) -> u64 {
        splitmix::next(&mut self.0)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        splitmix::unit(self.next_u64())
    }

    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    pub fn chance(&mut self, p: f32) -> bool {
        self.unit() < p
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f32 {
        let u = self.unit().max(1e-7);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }

    /// Index drawn with probability proportional to `weights` (all zero: uniform).
    pub fn pick(&mut self, weights: &[f32]) -> usize {
        let total: f32 = weights.iter().map(|w| w.max(0.0)).sum();
        if total <= 0.0 {
            return ((self.unit() * weights.len() as f32) as usize).min(weights.len().saturating_sub(1));
        }
        let mut x = self.unit() * total;
        for (i, w) in weights.iter().enumerate() {
            x -= w.max(0.0);
            if x < 0.0 {
                return i;
            }
        }
        weights.len() - 1
    }
}

/// A smooth random signal in about [-1, 1]: cosine-interpolated values at
/// knots `period_s` apart, for weight shifts, gaze and curvature.
#[derive(Debug, Clone)]
pub struct SmoothNoise {
    period_s: f32,
    t: f32,
    a: f32,
    b: f32,
}

impl SmoothNoise {
    pub fn new(rng: &mut Rng, period_s: f32) -> Self {
        SmoothNoise { period_s, t: 0.0, a: rng.range(-1.0, 1.0), b: rng.range(-1.0, 1.0) }
    }

    pub fn step(&mut self, rng: &mut Rng, dt: f32) -> f32 {
        self.t += dt / self.period_s;
        while self.t >= 1.0 {
            self.t -= 1.0;
            self.a = self.b;
            self.b = rng.range(-1.0, 1.0);
        }
        let s = 0.5 - 0.5 * (std::f32::consts::PI * self.t).cos();
        self.a + (self.b - self.a) * s
    }
}
