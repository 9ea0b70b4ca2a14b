//! AdamW with warm restarts (Loshchilov & Hutter, "Decoupled Weight Decay
//! Regularization", 2019), as the paper trained MANN.
//!
//! Within a cycle of `T_i` epochs the schedule multiplier is
//! `η = ½(1 + cos(π·T_cur/T_i))`, with `T_cur` counted in fractional epochs
//! (per batch); cycles start at `first_cycle_epochs` and grow by
//! `cycle_mult`. The step is `θ ← θ − η·(lr·m̂/(√v̂ + ε) + λ·θ)` with the
//! normalised weight decay `λ = λ_norm·√(1 / (batches_per_epoch·T_i))`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamWrConfig {
    pub learning_rate: f32,
    /// λ_norm, normalised by the number of batches in a cycle (see module docs).
    pub weight_decay: f32,
    pub first_cycle_epochs: f32,
    pub cycle_mult: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
}

impl Default for AdamWrConfig {
    /// The paper's settings.
    fn default() -> Self {
        Self {
            learning_rate: 1e-4,
            weight_decay: 2.5e-3,
            first_cycle_epochs: 10.0,
            cycle_mult: 2.0,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

impl AdamWrConfig {
    /// (η, T_i) at a fractional epoch.
    pub fn schedule(&self, epoch: f64) -> (f32, f32) {
        let (mut start, mut len) = (0.0f64, self.first_cycle_epochs.max(1e-3) as f64);
        while epoch >= start + len {
            start += len;
            len *= self.cycle_mult.max(1.0) as f64;
        }
        let eta = 0.5 * (1.0 + (std::f64::consts::PI * (epoch - start) / len).cos());
        (eta as f32, len as f32)
    }
}

/// First and second moments for every trainable tensor, and the step count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamState {
    pub step: u64,
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
}

impl AdamState {
    pub fn new(sizes: &[usize]) -> Self {
        Self {
            step: 0,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// One AdamW step over all tensors; `eta` and `decay` from the schedule.
    pub fn update(&mut self, cfg: &AdamWrConfig, eta: f32, decay: f32, params: &mut [&mut Vec<f32>], grads: &[&[f32]]) {
        let step = self.begin(cfg, eta, decay);
        for (i, (p, g)) in params.iter_mut().zip(grads).enumerate() {
            self.apply(&step, i, p, &[g]);
        }
    }

    /// Counts a step and returns its constants; then every tensor is updated
    /// once, by [`Self::apply`] or by a kernel that applies [`AdamStep`]
    /// itself (the fused expert-weight update).
    pub fn begin(&mut self, cfg: &AdamWrConfig, eta: f32, decay: f32) -> AdamStep {
        self.step += 1;
        let t = self.step as i32;
        AdamStep {
            beta1: cfg.beta1,
            beta2: cfg.beta2,
            c1: 1.0 / (1.0 - cfg.beta1.powi(t)),
            c2: 1.0 / (1.0 - cfg.beta2.powi(t)),
            epsilon: cfg.epsilon,
            lr: cfg.learning_rate,
            eta,
            decay,
        }
    }

    /// Updates tensor `i` with the sum of the gradient `parts` (one per
    /// worker), in parallel over chunks.
    pub fn apply(&mut self, step: &AdamStep, i: usize, p: &mut [f32], parts: &[&[f32]]) {
        use rayon::prelude::*;
        // 16 k elements per task: big enough to amortise scheduling,
        // small enough to split the 22 MB of expert weights over both cores.
        const CHUNK: usize = 1 << 14;
        let (m, v) = (&mut self.m[i], &mut self.v[i]);
        p.par_chunks_mut(CHUNK).zip(m.par_chunks_mut(CHUNK)).zip(v.par_chunks_mut(CHUNK)).enumerate().for_each(
            |(j, ((p, m), v))| {
                let at = j * CHUNK..j * CHUNK + p.len();
                let pmv = p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut());
                // One and two parts (one or two threads) are the common cases;
                // written out so the loops vectorise.
                match parts {
                    [g] => pmv.zip(&g[at]).for_each(|(((p, m), v), &g)| step.element(p, g, m, v)),
                    [g0, g1] => pmv
                        .zip(&g0[at.clone()])
                        .zip(&g1[at])
                        .for_each(|((((p, m), v), &a), &b)| step.element(p, a + b, m, v)),
                    _ => pmv.enumerate().for_each(|(e, ((p, m), v))| {
                        let g = parts.iter().map(|g| g[at.start + e]).sum();
                        step.element(p, g, m, v)
                    }),
                }
            },
        );
    }

    /// The moments of tensor `i`, for a kernel that updates it itself.
    pub fn moments_mut(&mut self, i: usize) -> (&mut [f32], &mut [f32]) {
        (&mut self.m[i], &mut self.v[i])
    }
}

/// The constants of one AdamW step (bias corrections of step `t`, schedule
/// multiplier and decay).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamStep {
    pub beta1: f32,
    pub beta2: f32,
    pub c1: f32,
    pub c2: f32,
    pub epsilon: f32,
    pub lr: f32,
    pub eta: f32,
    pub decay: f32,
}

impl AdamStep {
    /// One parameter's update; vector kernels repeat these operations in
    /// this order (no fused multiply-adds), so both give the same bits.
    #[inline]
    pub fn element(&self, p: &mut f32, g: f32, m: &mut f32, v: &mut f32) {
        *m = self.beta1 * *m + (1.0 - self.beta1) * g;
        *v = self.beta2 * *v + (1.0 - self.beta2) * g * g;
        let step = self.lr * (*m * self.c1) / ((*v * self.c2).sqrt() + self.epsilon) + self.decay * *p;
        *p -= self.eta * step;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warm_restarts_follow_doubling_cycles() {
        let c = AdamWrConfig::default();
        assert_eq!(c.schedule(0.0), (1.0, 10.0));
        assert!((c.schedule(5.0).0 - 0.5).abs() < 1e-6);
        assert!(c.schedule(9.99).0 < 1e-3);
        // Restart at 10 with a cycle of 20, then at 30 with 40.
        assert_eq!(c.schedule(10.0), (1.0, 20.0));
        assert!((c.schedule(20.0).0 - 0.5).abs() < 1e-6);
        assert_eq!(c.schedule(30.0), (1.0, 40.0));
    }

    #[test]
    fn adam_moves_against_the_gradient_and_decays() {
        let c = AdamWrConfig { weight_decay: 0.0, ..Default::default() };
        let mut s = AdamState::new(&[2]);
        let mut p = vec![1.0f32, -1.0];
        s.update(&c, 1.0, 0.0, &mut [&mut p], &[&[0.5, -2.0]]);
        // The first Adam step is lr·sign(g).
        assert!((p[0] - (1.0 - 1e-4)).abs() < 1e-7 && (p[1] - (-1.0 + 1e-4)).abs() < 1e-7, "{p:?}");
        let mut q = vec![2.0f32];
        let mut s = AdamState::new(&[1]);
        s.update(&c, 1.0, 0.1, &mut [&mut q], &[&[0.0]]);
        assert!((q[0] - 1.8).abs() < 1e-6, "decoupled decay shrinks the weight: {q:?}");
    }
}
